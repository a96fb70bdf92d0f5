use super::control::*;
use super::*;

fn truck() -> Vehicle {
    Vehicle::load("aac2016").unwrap()
}

/// Flat, a downhill of `len` m at `grade`, flat.
fn downhill(len: f64, grade: f64) -> Road {
    Road::from_segments(12.0, &[(6000.0, 0.0), (len, grade), (8000.0, 0.0)]).unwrap()
}

#[test]
fn flat_road_meets_the_window_in_one_iteration() {
    let road = Road::from_segments(12.0, &[(10_000.0, 0.0)]).unwrap();
    let plan = precompute(&truck(), &road, &PrecomputeSettings::default()).unwrap();
    assert_eq!(plan.status, PlanStatus::Converged { iterations: 1 });
    assert!(plan.sections.is_empty());
    assert!((0.0 - 1e-6..=10.0).contains(&plan.margin_s()), "{}", plan.margin_s());
    assert!((mps_to_kmh(plan.v_cruise_mps) - 80.0).abs() < 1e-9);
}

#[test]
fn single_downhill_gives_one_symmetric_neutral_section() {
    let road = downhill(600.0, -0.02);
    let set = PrecomputeSettings { max_iterations: 1, ..Default::default() };
    let plan = precompute(&truck(), &road, &set).unwrap();
    assert_eq!(plan.sections.len(), 1, "{:?}", plan.sections.iter().map(|x| (x.kind, x.start_m, x.end_m)).collect::<Vec<_>>());
    let sec = &plan.sections[0];
    assert_eq!(sec.kind, SectionKind::Neutral);
    assert!(!sec.limited_by_v_max && !sec.limited_by_v_min);
    let v = plan.v_cruise_mps;
    // starts before the hill, ends after it, below v before and above v after the crossing
    assert!(sec.start_m < 6000.0 && sec.end_m > 6600.0);
    let (up, down) = (sec.v_peak_mps - v, v - sec.v_low_mps);
    assert!(up > 0.3 && down > 0.3, "{up} {down}");
    assert!((up - down).abs() < 0.25 * up.max(down), "not symmetric: +{up} −{down} m/s");
    // crossing at the energy centre, which for a constant-grade hill is its middle (±1 step)
    assert!((sec.crossing_m - sec.centre_m).abs() < 1e-9 && (sec.centre_m - 6300.0).abs() < 12.0, "{}", sec.centre_m);
    // profile speeds before the centre are below v, after it above v (until the hill end)
    for (s, vv) in sec.s_m.iter().zip(&sec.v_mps) {
        if *s > sec.start_m + 50.0 && *s < 6000.0 {
            assert!(*vv < v, "at {s}: {vv}");
        }
        if *s > sec.centre_m + 50.0 && *s < 6600.0 {
            assert!(*vv > v, "at {s}: {vv}");
        }
    }
}

#[test]
fn long_steep_downhill_is_asymmetric_and_peaks_below_the_limit() {
    let road = downhill(700.0, -0.035);
    let set = PrecomputeSettings { max_iterations: 1, ..Default::default() };
    let plan = precompute(&truck(), &road, &set).unwrap();
    let sec = plan.sections.iter().find(|x| x.kind == SectionKind::Neutral).expect("a neutral section");
    let v_top = kmh_to_mps(set.v_max_kmh - set.peak_below_limit_kmh);
    assert!(sec.limited_by_v_max && !sec.limited_by_v_min);
    assert!(sec.crossing_m > sec.centre_m + 10.0, "crossing {} centre {}", sec.crossing_m, sec.centre_m);
    assert!(sec.v_peak_mps <= v_top + 1e-6, "peak {} km/h", mps_to_kmh(sec.v_peak_mps));
    assert!(sec.v_peak_mps >= v_top - kmh_to_mps(0.5), "peak {} km/h", mps_to_kmh(sec.v_peak_mps));
    let v = plan.v_cruise_mps;
    assert!(sec.v_peak_mps - v < v - sec.v_low_mps || (sec.v_peak_mps - v) > 0.0);
    assert!(sec.v_low_mps >= kmh_to_mps(set.v_min_kmh) - 1e-6);
}

#[test]
fn road_csv_parses_and_rejects_bad_input() {
    let r = Road::parse_csv("# c\ns_m,slope_rad,alt_m\n12,0.01,35.12\n24,0.0,35.12\n", "x").unwrap();
    assert_eq!(r.s_m, vec![0.0, 12.0, 24.0]);
    assert!((r.alt_m[0] - (35.12 - 12.0 * 0.01f64.sin())).abs() < 1e-12);
    assert!((r.grade[0] - 0.01f64.tan()).abs() < 1e-15 && r.grade[1] == 0.0);
    assert_eq!(r.segment_at(5.0), 0);
    assert_eq!(r.segment_at(13.0), 1);
    assert!(Road::parse_csv("s_m,slope_rad,alt_m\n12,0.01,1\n10,0,1\n", "x").is_err());
    assert!(Road::parse_csv("a,b,c\n12,0.01,1\n24,0,1\n", "x").is_err());
    assert!(Road::parse_csv("s_m,slope_rad,alt_m\n12,zz,1\n24,0,1\n", "x").is_err());
}

#[test]
fn closed_loop_on_a_hilly_synthetic_road_finishes_in_time_below_the_limit() {
    let road = Road::from_segments(12.0, &[(4000.0, 0.0), (1500.0, 0.03), (6000.0, 0.0), (2000.0, -0.03), (10000.0, 0.0)]).unwrap();
    let veh = truck();
    let plan = precompute(&veh, &road, &PrecomputeSettings::default()).unwrap();
    assert!(plan.sections.iter().any(|x| x.kind == SectionKind::Neutral));
    assert!(plan.sections.iter().any(|x| x.kind == SectionKind::FullPower));
    let cs = ControllerSettings::default();
    let run = run_lookahead(&plan, &veh, &road, &cs).unwrap();
    assert!(matches!(run.status, RunStatus::Finished { .. }));
    assert!(run.margin_s() >= 0.0, "late by {}", -run.margin_s());
    assert!(run.v_max_mps <= kmh_to_mps(91.0), "{}", mps_to_kmh(run.v_max_mps));
    // a heavier truck than planned still finishes, or the margin says by how much it missed
    let heavy = truck().with_mass(48_000.0);
    let run2 = run_lookahead(&plan, &heavy, &road, &cs).unwrap();
    assert!(matches!(run2.status, RunStatus::Finished { .. }));
    assert!(run2.fuel_g > run.fuel_g);
    let base = run_baseline(Baseline::Cruise, &veh, &road, 80.0, &cs, &BaselineSettings::default()).unwrap();
    assert!((0.0..=10.0).contains(&base.margin_s()), "{}", base.margin_s());
    let eco = run_baseline(Baseline::EcoRoll, &veh, &road, 80.0, &cs, &BaselineSettings::default()).unwrap();
    assert!((0.0..=10.0).contains(&eco.margin_s()), "{}", eco.margin_s());
    assert!(eco.n_neutral >= 1);
}

#[test]
fn crest_keeps_the_climb_and_the_coast_split_where_the_profiles_meet() {
    // a 3 % climb straight into a 3 % descent: at 40 t the climb needs full power (F_env > F_max)
    // and the descent a neutral section; their computed extents overlap over the crest
    let road = Road::from_segments(12.0, &[(6000.0, 0.0), (800.0, 0.03), (800.0, -0.03), (8000.0, 0.0)]).unwrap();
    let set = PrecomputeSettings { max_iterations: 1, ..Default::default() };
    let plan = precompute(&truck(), &road, &set).unwrap();
    let fp: Vec<_> = plan.sections.iter().filter(|x| x.kind == SectionKind::FullPower).collect();
    let nt: Vec<_> = plan.sections.iter().filter(|x| x.kind == SectionKind::Neutral).collect();
    assert_eq!((fp.len(), nt.len()), (1, 1), "{:?}", plan.sections.iter().map(|x| (x.kind, x.start_m, x.end_m)).collect::<Vec<_>>());
    let (f, n) = (fp[0], nt[0]);
    // split, not dropped: the climb hands over to the coast at one point on the climb's side of
    // the crest, and the reference speed is continuous there
    assert!(f.start_m < 6000.0 && n.end_m > 7600.0);
    assert_eq!(f.end_m, n.start_m);
    assert!(f.end_m > 6000.0 && f.end_m < 6800.0 + 1.0, "switch at {}", f.end_m);
    let (va, vb) = (*f.v_mps.last().unwrap(), n.v_mps[0]);
    assert!((va - vb).abs() < kmh_to_mps(0.5), "jump {} → {} km/h", mps_to_kmh(va), mps_to_kmh(vb));
    // and the plan's time is what the controller does with it (same truck): in the window
    let run = run_lookahead(&plan, &truck(), &road, &ControllerSettings { kt_n_per_m: 0.0, ..Default::default() }).unwrap();
    assert!((run.trip_time_s - plan.trip_time_s).abs() < 1e-6, "{} vs {}", run.trip_time_s, plan.trip_time_s);
}

#[test]
fn short_hill_section_ends_after_its_hill_and_full_power_never_brakes() {
    // a 12 m bump classified as uphill at 40 t (its profile hardly leaves v), then 6 km flat
    // before a real climb and a descent
    let road = Road::from_segments(12.0, &[(5000.0, 0.0), (12.0, 0.02), (6000.0, 0.0), (1500.0, 0.03), (4000.0, 0.0), (1500.0, -0.035), (8000.0, 0.0)]).unwrap();
    let veh = truck();
    let plan = precompute(&veh, &road, &PrecomputeSettings::default()).unwrap();
    for x in &plan.sections {
        if x.hill_start_m < 5100.0 && x.hill_end_m > 4900.0 {
            assert!(x.end_m < 6000.0, "bump section runs to {} m", x.end_m);
        }
        assert!(x.end_m > x.start_m, "empty section at {}", x.start_m);
    }
    let run = run_lookahead(&plan, &veh, &road, &ControllerSettings::default()).unwrap();
    let tj = &run.trajectory;
    let n = (0..tj.s_m.len()).filter(|&i| tj.mode[i] == DriveMode::FullPower && tj.f_brake_n[i] > 0.0).count();
    assert_eq!(n, 0, "{n} steps of full power against the brake");
    assert!(run.margin_s() >= 0.0, "late by {}", -run.margin_s());
}

fn aac_road() -> Road {
    let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../sample-data/roads/aac2016/sodertalje_norrkoping_road.csv");
    Road::parse_csv(&std::fs::read_to_string(p).unwrap(), p).unwrap()
}

/// The AAC2016 study (long: `cargo test -p corridor-optimizer aac2016 -- --ignored --nocapture`):
/// prints fuel and times at 25, 40, 60 t and checks the done-when conditions at each
/// (within the time limit, ≤ 91 km/h, less fuel than cruise control and eco-roll).
#[test]
#[ignore]
fn aac2016_study() {
    let road = aac_road();
    assert!((road.length_m() - 118_900.0).abs() < 200.0, "{}", road.length_m());
    let mut failures = Vec::new();
    for mass in [40_000.0, 25_000.0, 60_000.0] {
        let veh = truck().with_mass(mass);
        let t0 = std::time::Instant::now();
        let plan = precompute(&veh, &road, &PrecomputeSettings::default()).unwrap();
        let t_pre = t0.elapsed().as_secs_f64();
        let cs = ControllerSettings::default();
        let t1 = std::time::Instant::now();
        let la = run_lookahead(&plan, &veh, &road, &cs).unwrap();
        let t_loop = t1.elapsed().as_secs_f64();
        let cc = run_baseline(Baseline::Cruise, &veh, &road, 80.0, &cs, &BaselineSettings::default()).unwrap();
        let eco = run_baseline(Baseline::EcoRoll, &veh, &road, 80.0, &cs, &BaselineSettings::default()).unwrap();
        let (nn, nf) = plan.counts();
        let v_low = la.trajectory.v_mps.iter().cloned().fold(f64::INFINITY, f64::min);
        println!("  lookahead lowest speed {:.2} km/h, {} gear changes", mps_to_kmh(v_low), la.n_gear_changes);
        println!(
            "{mass} kg: {:?} plan {:?} v={:.2} km/h sections n={nn} fp={nf} pre {t_pre:.3} s loop {t_loop:.3} s\n  lookahead {:.4} l/10km T={:.1} margin {:.1} vmax {:.2}\n  cruise {:.4} l/10km margin {:.1} vset {:.2} vmax {:.2}\n  eco {:.4} l/10km margin {:.1} vset {:.2} vmax {:.2}",
            la.status,
            plan.status,
            mps_to_kmh(plan.v_cruise_mps),
            la.fuel_l_per_10km,
            la.trip_time_s,
            la.margin_s(),
            mps_to_kmh(la.v_max_mps),
            cc.fuel_l_per_10km,
            cc.margin_s(),
            mps_to_kmh(cc.v_set_mps.unwrap()),
            mps_to_kmh(cc.v_max_mps),
            eco.fuel_l_per_10km,
            eco.margin_s(),
            mps_to_kmh(eco.v_set_mps.unwrap()),
            mps_to_kmh(eco.v_max_mps),
        );
        let ok = la.margin_s() >= 0.0 && la.v_max_mps <= kmh_to_mps(91.0) && la.fuel_g < cc.fuel_g && la.fuel_g < eco.fuel_g;
        if !ok {
            failures.push(mass);
        }
    }
    assert!(failures.is_empty(), "the done-when conditions fail at {failures:?} kg");
}

