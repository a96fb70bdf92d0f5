use super::*;
use proptest::prelude::*;

fn pt(name: &str) -> Powertrain {
    Vehicle::load(name).unwrap().powertrain.unwrap()
}

const POWERTRAIN_PRESETS: &[&str] = &["thesis-ch5", "vecto-40t-longhaul", "vecto-12t-delivery"];

/// The raw `.vmap` of each powertrain preset.
fn raw_map(name: &str) -> Vec<map::MapPoint> {
    let file = match name {
        "vecto-12t-delivery" => "vecto/vecto-3.0.1-generic/12t_Delivery_Truck/12t_Delivery_Truck.vmap",
        _ => "vecto/vecto-3.0.1-generic/40t_Long_Haul_Truck/40t_Long_Haul_Truck.vmap",
    };
    vecto::read_vmap(embedded(file).unwrap(), file).unwrap()
}

#[test]
fn every_preset_loads() {
    for p in PRESETS {
        let v = Vehicle::load(p).unwrap();
        assert_eq!(v.name, *p);
        v.force.validate().unwrap();
    }
    let ch4 = Vehicle::load("thesis-ch4").unwrap();
    assert!(ch4.powertrain.is_none());
    assert_eq!(ch4.force, ForceModel::default(), "thesis-ch4 is Table 4.1");
}

#[test]
fn unknown_preset_is_named() {
    let e = Vehicle::load("no-such-truck").unwrap_err().to_string();
    assert!(e.contains("no-such-truck") && e.contains("thesis-ch5"), "{e}");
}

#[test]
fn fuel_map_reproduces_every_fired_map_point() {
    for name in POWERTRAIN_PRESETS {
        let p = pt(name);
        let mut n = 0;
        for q in raw_map(name) {
            if q.fuel_gps == 0.0 && q.torque_nm < 0.0 {
                continue; // motored points: re-anchored on −T_d(ω), tested below
            }
            let f = p.fuel_map.fuel_gps(q.omega_radps, q.torque_nm).unwrap_or_else(|| panic!("{name}: {q:?} refused"));
            assert!((f - q.fuel_gps).abs() <= 1e-12 * q.fuel_gps.max(1.0), "{name}: {q:?} -> {f}");
            // through the model API wherever the point is within T_max (P_max limit of thesis-ch5)
            // (the .vfld speeds are 799.9999999 where the map says 800: allow 1e-3 N·m)
            let tmax = p.max_flywheel_torque_nm(q.omega_radps);
            if q.torque_nm <= tmax + 1e-3 {
                let g = p.fuel_rate_gps(q.omega_radps, q.torque_nm).unwrap();
                assert!((g - q.fuel_gps).abs() <= 1e-6 * q.fuel_gps.max(1.0), "{name}: {q:?} -> {g}");
                n += 1;
            } else {
                // above the full-load curve (the 12 t map reaches 1 N·m beyond its .vfld)
                assert_eq!(p.fuel_rate_gps(q.omega_radps, q.torque_nm), None, "{name}: above T_max must be refused");
            }
        }
        assert!(n > 50, "{name}: only {n} points checked");
    }
}

#[test]
fn coasting_in_gear_costs_no_fuel_and_below_drag_is_refused() {
    for name in POWERTRAIN_PRESETS {
        let p = pt(name);
        let (lo, hi) = p.fuel_map.speed_range_radps();
        for i in 0..=50 {
            let w = lo + (hi - lo) * i as f64 / 50.0;
            let td = p.drag_torque_nm(w);
            assert!(td > 0.0);
            assert_eq!(p.fuel_rate_gps(w, -td), Some(0.0), "{name} at {w}");
            assert_eq!(p.fuel_rate_gps(w, -td - 1e-3), None);
            let tmax = p.max_flywheel_torque_nm(w);
            assert!(p.fuel_rate_gps(w, tmax).is_some(), "{name}: full load at {w} rad/s");
            assert_eq!(p.fuel_rate_gps(w, tmax + 1e-3), None);
        }
        // outside the speed range
        assert_eq!(p.fuel_rate_gps(lo * 0.99, 0.0), None);
        assert_eq!(p.fuel_rate_gps(hi * 1.01, 0.0), None);
        assert_eq!(p.fuel_rate_gps(f64::NAN, 0.0), None);
    }
}

#[test]
fn thesis_ch5_is_power_limited_to_250_kw() {
    let p = pt("thesis-ch5");
    let w = vecto::rpm_to_radps(1400.0); // full load 2300 N·m = 337 kW there
    assert!((p.max_flywheel_torque_nm(w) * w - 250_000.0).abs() < 1e-6);
    assert!(p.fuel_rate_gps(w, 250_000.0 / w + 1.0).is_none());
    let w = vecto::rpm_to_radps(800.0); // 1791 N·m = 150 kW: the curve itself
    assert!((p.max_flywheel_torque_nm(w) - 1791.0).abs() < 1e-3);
    let f = Vehicle::load("thesis-ch5").unwrap().force;
    assert!((f.p_max_w - 250_000.0).abs() < 1.0, "{}", f.p_max_w);
    assert_eq!(f.mass_kg, 26_000.0);
}

#[test]
fn fits_are_reported_and_close() {
    for name in POWERTRAIN_PRESETS {
        let p = pt(name);
        let report = p.fit_report();
        eprintln!("{name}:\n{report}");
        // VECTO loss maps are nearly planar in (ω, |T|): the planes of 5.11 fit them to within
        // a few N·m (the thesis's choice of planes is justified by this)
        for pl in p.planes.iter().chain(p.axle.iter()) {
            let pts = vecto::read_vtlm(embedded(pl.source.trim_start_matches("sample-data/vehicles/")).unwrap(), "x").unwrap();
            let mean = pts.iter().map(|q| q.2).sum::<f64>() / pts.len() as f64;
            // the plane explains the measured loss map to within 10 % rms of its mean loss
            assert!(pl.plane.fit.rms_nm < 0.1 * mean, "{name} {}: rms {} mean {mean}", pl.name, pl.plane.fit.rms_nm);
            assert!(pl.plane.k2 > 0.0 && pl.plane.k2 < 0.1);
        }
        // a straight drag line (5.6) through a curved drag curve: report, bound loosely
        assert!(p.drag_fit.rms_nm < 0.1 * p.drag_torque_nm(p.max_radps), "{name}: {:?}", p.drag_fit);
    }
    let p = pt("thesis-ch5");
    assert_eq!(p.planes.len(), 2);
    assert_eq!(p.plane(13), &p.planes[1].plane, "gear 13 (ratio 1.0) is direct");
    assert_eq!(p.plane(14), &p.planes[0].plane);
    assert!(p.axle.is_none());
}

#[test]
fn vecto_presets_read_their_files() {
    let p = pt("vecto-40t-longhaul");
    assert_eq!(p.ratios, vec![14.93, 11.64, 9.02, 7.04, 5.64, 4.4, 3.39, 2.65, 2.05, 1.6, 1.28, 1.0]);
    assert_eq!(p.final_drive, 2.59);
    assert_eq!(p.mass_kg, 40_000.0);
    assert!((p.wheel_radius_m - 0.4882675).abs() < 1e-12);
    assert!((p.af_m2 * p.cd - 6.2985).abs() < 1e-12);
    assert!((p.cr - (0.00555 + 0.00628) / 2.0).abs() < 1e-12);
    assert!((p.engine_inertia_kgm2 - 5.1471).abs() < 1e-12);
    assert!((p.idle_radps - vecto::rpm_to_radps(560.0)).abs() < 1e-12);
    assert_eq!(p.plane(12), &p.planes.iter().find(|q| q.name == "direct").unwrap().plane);
    assert!(p.axle.is_some());
    let q = pt("vecto-12t-delivery");
    assert_eq!(q.ratios, vec![6.75, 3.6, 2.13, 1.39, 1.0, 0.78]);
    assert_eq!(q.final_drive, 4.0);
    assert_eq!(q.mass_kg, 11_900.0);
    assert_eq!(q.shift_time_s, 2.0);
}

#[test]
fn mass_factor_and_gear_change_closed_form() {
    let p = pt("thesis-ch5");
    let mr2 = 26_000.0 * 0.25;
    let g1 = 13.0 * 2.92;
    assert!((p.mass_factor(1) - (mr2 + 92.0 + g1 * g1 * 4.0) / mr2).abs() < 1e-12);
    assert!((p.mass_factor(0) - (mr2 + 92.0) / mr2).abs() < 1e-12);
    // 5.13: I_e (ω2² − ω1²)/2 / (48 MJ/kg · 0.45), in g
    let (w1, w2) = (100.0, 150.0);
    let expect = 4.0 * (w2 * w2 - w1 * w1) / 2.0 / (48e6 * 0.45) * 1000.0;
    assert!((p.gear_change_fuel_g(w1, w2) - expect).abs() < 1e-15);
    assert_eq!(p.gear_change_fuel_g(w2, w1), 0.0);
    assert_eq!(p.shift_time_s(), 1.0);
    // 5.12 feasibility: gear 14 at 80 km/h is ~991 rpm, gear 1 is not feasible there
    let v = 80.0 / 3.6;
    assert!(p.gear_feasible(14, v) && !p.gear_feasible(1, v) && p.gear_feasible(0, v));
    assert!((p.engine_speed_radps(14, v) - v * 0.8 * 2.92 / 0.5).abs() < 1e-12);
}

#[test]
fn env_force_matches_5_3() {
    let p = pt("thesis-ch5");
    let (v, grade) = (20.0, 0.03);
    let a = f64::atan(grade);
    let expect = -26_000.0 * 9.81 * a.cos() * 0.006 - 0.5 * 1.292 * 10.0 * 0.5 * v * v - 26_000.0 * 9.81 * a.sin();
    assert!((p.env_force_n(v, grade) - expect).abs() < 1e-9);
}

#[test]
fn override_file_with_base_and_with_mass() {
    let dir = std::env::temp_dir().join(format!("corridor-vehicle-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("heavy.toml");
    std::fs::write(&f, "base = \"thesis-ch5\"\n[chassis]\nmass_kg = 40000.0\n[gearbox]\nshift_time_s = 0.5\n").unwrap();
    let v = Vehicle::load(f.to_str().unwrap()).unwrap();
    assert_eq!(v.name, "heavy");
    let p = v.powertrain.as_ref().unwrap();
    assert_eq!(p.mass_kg, 40_000.0);
    assert_eq!(p.shift_time_s, 0.5);
    assert_eq!(p.ratios.len(), 14, "the rest comes from the base");
    assert_eq!(v.force.mass_kg, 40_000.0);

    std::fs::write(&f, "base = \"thesis-ch5\"\n[chassis]\nmas_kg = 1.0\n").unwrap();
    let e = Vehicle::load(f.to_str().unwrap()).unwrap_err().to_string();
    assert!(e.contains("mas_kg"), "unknown fields are rejected: {e}");
    std::fs::write(&f, "base = \"thesis-ch5\"\n[engine]\nmax_rpm = 2400.0\n").unwrap();
    let e = Vehicle::load(f.to_str().unwrap()).unwrap_err().to_string();
    assert!(e.contains("max_rpm") && e.contains("outside"), "{e}");
    std::fs::remove_dir_all(&dir).ok();

    let v = Vehicle::load("vecto-12t-delivery").unwrap().with_mass(8000.0);
    assert_eq!(v.force.mass_kg, 8000.0);
    assert_eq!(v.powertrain.unwrap().mass_kg(), 8000.0);
}

proptest! {
    #[test]
    fn wheel_torque_inverse_roundtrips(gear in 1usize..=14, wf in 0.0f64..1.0, tf in -1.0f64..1.0) {
        for name in POWERTRAIN_PRESETS {
            let p = pt(name);
            let gear = gear.min(p.n_gears());
            let w = p.min_radps + wf * (p.max_radps - p.min_radps);
            let t = if tf < 0.0 { -tf * p.drag_torque_nm(w) * -1.0 } else { tf * p.max_flywheel_torque_nm(w) };
            let tw = p.wheel_torque_nm(gear, w, t);
            let back = p.flywheel_torque_for_wheel_nm(gear, w, tw);
            prop_assert!((back - t).abs() < 1e-9 * (1.0 + t.abs()), "{name} g{gear} {w} {t}: {back}");
            // losses always take energy out of the driveline
            prop_assert!(tw <= t * p.total_ratio(gear) + 1e-9);
        }
    }
}
