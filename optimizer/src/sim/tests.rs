use super::*;
use crate::vehicle::Vehicle;

fn vdri(name: &str) -> ReferenceCycle {
    let path = format!("{}/../sample-data/cycles/vecto/{name}.vdri", env!("CARGO_MANIFEST_DIR"));
    ReferenceCycle::from_vdri_file(std::path::Path::new(&path)).unwrap()
}

const CYCLES: &[&str] = &["UrbanDelivery", "LongHaul", "RegionalDelivery", "MunicipalUtility", "Construction"];

#[test]
fn energy_balance_closes_on_every_vecto_cycle_for_every_preset() {
    let settings = SimSettings::default();
    for cycle in CYCLES {
        let plan = reference_plan(&vdri(cycle), &settings).unwrap();
        for preset in crate::vehicle::PRESETS {
            let v = Vehicle::load(preset).unwrap();
            let r = simulate(&v, &plan, &settings).unwrap();
            let t = &r.totals;
            let e = &t.energy_j;
            eprintln!(
                "{cycle:>17} {preset:>19}: {:?} {:.0} m {:.0} s fuel {:.0} g {:.2} l/100km shifts {} above target {:.2} m/s rel.res {:.1e}",
                r.status, t.distance_m, t.time_s, t.fuel_g, t.fuel_l_per_100km, t.n_gear_changes, t.max_speed_above_target_mps,
                e.relative_residual()
            );
            assert_eq!(r.status, SimStatus::Completed, "{cycle} {preset}");
            assert!(e.relative_residual() < 1e-6, "{cycle} {preset}: {e:?}");
            assert!((t.distance_m - (plan.s_m.last().unwrap() - plan.s_m[0])).abs() < 1e-6);
            // every loss is a loss
            for (n, x) in [("air", e.air), ("rolling", e.rolling), ("braking", e.braking), ("engine_drag", e.engine_drag),
                ("gearbox", e.gearbox), ("axle", e.axle), ("idle", e.idle), ("gear_change", e.gear_change), ("clutch", e.clutch)] {
                assert!(x >= 0.0, "{cycle} {preset}: {n} = {x}");
            }
            // the trip ends where it started in kinetic terms (at rest, engine idling)
            assert!(e.kinetic.abs() < 1e-6 * e.traction, "{cycle} {preset}: Δkinetic {}", e.kinetic);
            if v.powertrain.is_some() {
                assert!(t.fuel_g > 0.0 && e.combustion > 0.0, "{cycle} {preset}: engine efficiency must be < 1");
                assert_eq!(t.off_map_steps, 0);
            }
        }
    }
}

#[test]
fn force_model_cruise_matches_closed_form() {
    let v = Vehicle::load("thesis-ch4").unwrap();
    let f = &v.force;
    let speed = 20.0;
    let n = 1001;
    let plan = SpeedPlan {
        s_m: (0..n).map(|i| i as f64).collect(),
        v_mps: vec![speed; n],
        grade: vec![0.0; n],
        stop_s: vec![0.0; n],
        gear: None,
    };
    let r = simulate(&v, &plan, &SimSettings::default()).unwrap();
    let e = &r.totals.energy_j;
    let air = 0.5 * f.rho_kg_m3 * f.af_m2 * f.cd * speed * speed * 1000.0;
    let roll = f.mass_kg * f.g_mps2 * f.cr * 1000.0;
    assert!((e.air - air).abs() < 1e-6 * air, "{} vs {air}", e.air);
    assert!((e.rolling - roll).abs() < 1e-6 * roll);
    assert!((e.traction - air - roll).abs() < 1e-6 * (air + roll));
    assert!((r.totals.time_s - 50.0).abs() < 1e-9);
    assert_eq!(e.braking, 0.0);
}

#[test]
fn powertrain_cruise_matches_fuel_map() {
    let v = Vehicle::load("thesis-ch5").unwrap();
    let p = v.powertrain.as_ref().unwrap();
    let speed = 80.0 / 3.6;
    let grade = 0.01;
    let n = 2001;
    let plan = SpeedPlan {
        s_m: (0..n).map(|i| i as f64).collect(),
        v_mps: vec![speed; n],
        grade: vec![grade; n],
        stop_s: vec![0.0; n],
        gear: Some(vec![14; n]),
    };
    let r = simulate(&v, &plan, &SimSettings::default()).unwrap();
    let w = p.engine_speed_radps(14, speed);
    let t_w = -p.env_force_n(speed, grade) * p.wheel_radius_m();
    let t_fw = p.flywheel_torque_for_wheel_nm(14, w, t_w);
    let time = 2000.0 / speed;
    let fuel = p.fuel_rate_gps(w, t_fw).unwrap() * time;
    assert_eq!(r.totals.n_gear_changes, 0);
    assert!((r.totals.time_s - time).abs() < 1e-9);
    assert!((r.totals.fuel_g - fuel).abs() < 1e-9 * fuel, "{} vs {fuel}", r.totals.fuel_g);
    let e = &r.totals.energy_j;
    let t_gb = p.gearbox_loss_nm(14, w, t_fw);
    let dtheta = 2000.0 * p.total_ratio(14) / p.wheel_radius_m();
    assert!((e.gearbox - t_gb * dtheta).abs() < 1e-9 * e.gearbox);
    assert!((e.traction - t_fw * dtheta).abs() < 1e-9 * e.traction);
    assert!(e.relative_residual() < 1e-12);
}

#[test]
fn planned_downshift_costs_5_13_fuel_and_a_shift_phase() {
    let v = Vehicle::load("thesis-ch5").unwrap();
    let p = v.powertrain.as_ref().unwrap();
    let speed = 60.0 / 3.6;
    let n = 501;
    let mut gear = vec![13; n];
    for g in gear.iter_mut().skip(100) {
        *g = 12;
    }
    let plan = SpeedPlan {
        s_m: (0..n).map(|i| i as f64).collect(),
        v_mps: vec![speed; n],
        grade: vec![0.0; n],
        stop_s: vec![0.0; n],
        gear: Some(gear),
    };
    let r = simulate(&v, &plan, &SimSettings::default()).unwrap();
    assert_eq!(r.totals.n_gear_changes, 1);
    let tr = &r.trajectory;
    let w1 = tr.engine_speed_radps[99];
    let w2 = p.engine_speed_radps(12, tr.v_mps[100]);
    assert!((r.totals.gear_change_fuel_g - p.gear_change_fuel_g(w1, w2)).abs() < 1e-12);
    // shift phase: no fuel for τ_g, then back to the target
    let shift: Vec<usize> = (0..n).filter(|&k| tr.mode[k] == Mode::Shift).collect();
    assert!(!shift.is_empty());
    let dur = tr.t_s[*shift.last().unwrap() + 1] - tr.t_s[shift[0]];
    assert!(dur >= p.shift_time_s() && dur < p.shift_time_s() + 0.1, "{dur}");
    for &k in &shift {
        assert_eq!(tr.fuel_g[k + 1], tr.fuel_g[k]);
    }
    assert!(r.totals.energy_j.relative_residual() < 1e-9);
}

#[test]
fn reference_driver_follows_the_cycle() {
    let c = vdri("UrbanDelivery");
    let settings = SimSettings::default();
    let plan = reference_plan(&c, &settings).unwrap();
    // stops pinned with their times
    let total_stop: f64 = c.stop_s.iter().sum();
    assert!((plan.stop_s.iter().sum::<f64>() - total_stop).abs() < 1e-9);
    for (i, &st) in c.stop_s.iter().enumerate() {
        if st > 0.0 {
            let k = plan.s_m.iter().position(|&s| (s - c.s_m[i]).abs() <= 0.5).unwrap();
            assert_eq!(plan.v_mps[k], 0.0);
        }
    }
    // the envelope decelerates at the set rate: v² falls by at most 2 a ds per step
    for k in 0..plan.s_m.len() - 1 {
        let dv2 = plan.v_mps[k] * plan.v_mps[k] - plan.v_mps[k + 1] * plan.v_mps[k + 1];
        assert!(dv2 <= 2.0 * 0.5 * (plan.s_m[k + 1] - plan.s_m[k]) + 1e-9, "at {}", plan.s_m[k]);
    }
    let v = Vehicle::load("vecto-12t-delivery").unwrap();
    let r = simulate(&v, &plan, &settings).unwrap();
    let tr = &r.trajectory;
    // never above the target (it brakes to it), and close to it most of the way
    for k in 0..tr.v_mps.len() {
        assert!(tr.v_mps[k] <= tr.v_target_mps[k] + 1e-6, "at {}: {} > {}", tr.s_m[k], tr.v_mps[k], tr.v_target_mps[k]);
    }
    // "full power to the target": below the target in gear, the engine gives full torque
    let p = v.powertrain.as_ref().unwrap();
    let mut below = 0;
    for k in 0..tr.v_mps.len() - 1 {
        if tr.mode[k] == Mode::Gear && tr.v_mps[k + 1] < tr.v_target_mps[k + 1] - 1e-6 {
            let w = p.engine_speed_radps(tr.gear[k] as usize, 0.5 * (tr.v_mps[k] + tr.v_mps[k + 1]));
            // (the step's speed-dependent terms come from 3 fixed-point passes: 1 % slack)
            assert!(tr.t_fw_nm[k] >= 0.99 * p.max_flywheel_torque_nm(w), "at {}: {} < {}", tr.s_m[k], tr.t_fw_nm[k], p.max_flywheel_torque_nm(w));
            below += 1;
        }
    }
    assert!(below > 100);
    // the time includes every stop
    assert!(r.totals.time_s > total_stop + c.s_m.last().unwrap() / (c.v_ref_mps.iter().cloned().fold(0.0, f64::max)));
    // gears: engine speed within the limits whenever a gear is engaged with the clutch closed
    for k in 0..tr.v_mps.len() {
        if tr.mode[k] == Mode::Gear {
            assert!(tr.engine_speed_radps[k] >= p.min_speed_radps() * 0.95 && tr.engine_speed_radps[k] <= p.max_speed_radps() * 1.05);
        }
    }
}

#[test]
fn decel_table_rule_uses_bins_and_fallback() {
    use crate::stats::{DecelBin, DecelTable};
    let table = DecelTable {
        bin_width_kmh: 5.0,
        top_kmh: 90.0,
        bins: vec![DecelBin { bin1: 10, bin2: 0, count: 5, dmu_mps2: 0.8, sigma_mps2: 0.1 }],
    };
    let r = DecelRule::Table { table, fallback_mps2: 0.4 };
    assert_eq!(r.rate_mps2(52.0 / 3.6, 0.0), 0.8);
    assert_eq!(r.rate_mps2(30.0 / 3.6, 0.0), 0.4);
}

#[test]
fn bad_plans_are_rejected() {
    let v = Vehicle::load("thesis-ch5").unwrap();
    let plan = SpeedPlan { s_m: vec![0.0, 0.0], v_mps: vec![0.0; 2], grade: vec![0.0; 2], stop_s: vec![0.0; 2], gear: None };
    assert!(simulate(&v, &plan, &SimSettings::default()).is_err());
    let plan = SpeedPlan { s_m: vec![0.0, 1.0], v_mps: vec![0.0; 2], grade: vec![0.0; 2], stop_s: vec![0.0; 2], gear: Some(vec![15, 15]) };
    assert!(simulate(&v, &plan, &SimSettings::default()).is_err());
    let s = SimSettings { ds_m: 0.0, ..Default::default() };
    assert!(s.validate().is_err());
}

/// Prints a trajectory window: `SIM_DUMP=cycle,preset,from_m,to_m cargo test -p corridor-optimizer dump -- --ignored --nocapture`.
#[test]
#[ignore]
fn dump() {
    let spec = std::env::var("SIM_DUMP").unwrap_or("UrbanDelivery,thesis-ch5,0,100".into());
    let f: Vec<&str> = spec.split(',').collect();
    let settings = SimSettings::default();
    let plan = reference_plan(&vdri(f[0]), &settings).unwrap();
    let v = Vehicle::load(f[1]).unwrap();
    let r = simulate(&v, &plan, &settings).unwrap();
    let (a, b): (f64, f64) = (f[2].parse().unwrap(), f[3].parse().unwrap());
    let tr = &r.trajectory;
    for k in 0..tr.s_m.len() {
        if tr.s_m[k] >= a && tr.s_m[k] <= b {
            println!(
                "{:7.0} t {:7.1} v {:6.2} tgt {:6.2} gr {:+.4} g {:2} {:?} w {:6.1} T {:8.1} F {:8.0} Fb {:7.0} fuel {:.2}",
                tr.s_m[k], tr.t_s[k], tr.v_mps[k], tr.v_target_mps[k], tr.grade[k], tr.gear[k], tr.mode[k],
                tr.engine_speed_radps[k], tr.t_fw_nm[k], tr.f_traction_n[k], tr.f_brake_n[k], tr.fuel_g[k]
            );
        }
    }
    println!("{:?}", r.status);
}

/// Writes the golden `summary.csv` files of `tests/tests/golden/simulate.rs` from the simulator
/// directly (same numbers and format as `corridor simulate`'s summary.json, 6 significant
/// digits): `GOLDEN_BLESS=1 cargo test -p corridor-optimizer bless_simulate_goldens -- --ignored`.
#[test]
#[ignore]
fn bless_simulate_goldens() {
    fn round6(x: f64) -> String {
        if x == 0.0 || !x.is_finite() {
            return format!("{x}");
        }
        let digits = 6 - 1 - x.abs().log10().floor() as i32;
        if digits > 0 { format!("{:.*}", digits as usize, x) } else { format!("{:.0}", (x / 10f64.powi(-digits)).round() * 10f64.powi(-digits)) }
    }
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let settings = SimSettings::default();
    for preset in crate::vehicle::PRESETS {
        for cycle in ["UrbanDelivery", "LongHaul"] {
            let plan = reference_plan(&vdri(cycle), &settings).unwrap();
            let r = simulate(&Vehicle::load(preset).unwrap(), &plan, &settings).unwrap();
            let t = &r.totals;
            let e = &t.energy_j;
            let mut csv = String::from("key,value\n");
            for (k, v) in [("distance_m", t.distance_m), ("time_s", t.time_s), ("fuel_g", t.fuel_g), ("fuel_l_per_100km", t.fuel_l_per_100km), ("n_gear_changes", t.n_gear_changes as f64)] {
                csv += &format!("{k},{}\n", round6(v));
            }
            let mut en = [
                ("traction", e.traction), ("air", e.air), ("rolling", e.rolling), ("grade", e.grade), ("braking", e.braking),
                ("engine_drag", e.engine_drag), ("gearbox", e.gearbox), ("axle", e.axle), ("idle", e.idle),
                ("gear_change", e.gear_change), ("clutch", e.clutch), ("kinetic", e.kinetic), ("fuel", e.fuel), ("combustion", e.combustion),
            ];
            en.sort_by(|a, b| a.0.cmp(b.0));
            for (k, v) in en {
                csv += &format!("energy_j.{k},{}\n", round6(v));
            }
            println!("{preset} {cycle}: {:.2} l/100km, {:.0} s, {} shifts", t.fuel_l_per_100km, t.time_s, t.n_gear_changes);
            if std::env::var_os("GOLDEN_BLESS").is_some() {
                let dir = root.join(format!("tests/cases/simulate-{preset}-{cycle}/expected"));
                std::fs::create_dir_all(&dir).unwrap();
                std::fs::write(dir.join("summary.csv"), csv).unwrap();
            }
        }
    }
}
