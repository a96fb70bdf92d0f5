//! MPC closed loop (thesis 4.4) on real inputs: the VECTO Urban Delivery cycle with the corridor
//! built from the sample fleet statistics (v∆ = 4 km/h, nΣ = 1, section 4.5.2).

use crate::util::root;
use corridor_optimizer::corridor::{build_corridor, Corridor, CorridorSettings};
use corridor_optimizer::cycle::ReferenceCycle;
use corridor_optimizer::force::ForceModel;
use corridor_optimizer::mpc::{run_closed_loop, MpcSettings};

fn urban_delivery_corridor(m: &ForceModel) -> Corridor {
    let cycle = ReferenceCycle::from_vdri_file(&root().join("sample-data/cycles/vecto/UrbanDelivery.vdri")).unwrap();
    let table = corridor_pipeline::stats_table::read_decel_table(&root().join("sample-data/stats/deceleration_stats.parquet")).unwrap();
    let build = build_corridor(&cycle, &table, m, &CorridorSettings::chapter4(4.0, 1.0).unwrap()).unwrap();
    for i in &build.issues {
        eprintln!("corridor issue: {:?} {:.0}-{:.0} m", i.kind, i.s_from_m, i.s_to_m);
    }
    build.corridor
}

/// The first `len_m` metres of a corridor, ending at a stop.
fn stretch(c: &Corridor, len_m: f64) -> Corridor {
    let mut end = c.s_m.iter().position(|&s| s >= len_m).unwrap_or(c.len() - 1);
    while end + 1 < c.len() && c.v_hi_mps[end] > 0.0 {
        end += 1;
    }
    c.select(&(0..=end).collect::<Vec<usize>>())
}

fn check(c: &Corridor, regen: bool, plant_mass: f64, plant_cr: f64) {
    let m = ForceModel::default();
    let mut plant = m.clone();
    plant.mass_kg *= plant_mass;
    plant.cr *= plant_cr;
    let st = MpcSettings { horizon_m: 1000.0, regen, beta_w: m.beta_for_speed(50.0 / 3.6), ..MpcSettings::default() };
    let run = run_closed_loop(c, &m, &plant, &st, &mut |_, _| {}).unwrap();
    let n_steps = run.s_m.len() - 1;
    let v = &run.violations;
    eprintln!(
        "regen {regen} mass ×{plant_mass} c_r ×{plant_cr}: {} steps, {:.2} MJ, {:.0} s, fallbacks {}, soft steps {} (planned ≤ {:.3} km/h), \
         node violations {} (max {:.2} km/h over, {:.2} km/h under, {:.0} m outside), in-step max {:.2} km/h, solve median {:.2} ms p99 {:.2} ms",
        n_steps, run.energy.net_j / 1e6, run.trip_time_s, run.fallbacks, run.soft_steps, run.slack_max_kmh,
        v.count, v.max_over_kmh, v.max_under_kmh, v.distance_m, v.max_in_step_kmh, run.solver.solve_ms_median, run.solver.solve_ms_p99
    );
    assert_eq!((run.solver.builds, run.solver.updates), (1, n_steps - 1), "update path");
    assert_eq!(run.fallbacks, 0, "every QP is solved (soft bounds)");
    assert!(run.energy.balance_residual_j().abs() < 1e-3 * run.energy.traction_j, "{:?} residual {}", run.energy, run.energy.balance_residual_j());
    // the count is what the trajectory shows
    let tol = v.tol_kmh;
    let out = |i: usize| (run.v_mps[i] - run.v_hi_mps[i]).max(run.v_lo_mps[i] - run.v_mps[i]) * 3.6;
    assert_eq!((1..run.s_m.len()).filter(|&i| out(i) > tol).count(), v.count);
    if plant_mass == 1.0 && plant_cr == 1.0 {
        // nominal: no node outside the corridor by more than 0.1 km/h; the QP's slacks, where
        // used, stay at the discretisation level of the full-power ramps after stops
        assert_eq!(v.count, 0, "{v:?}");
        assert!(run.slack_max_kmh < v.tol_kmh, "{}", run.slack_max_kmh);
    } else {
        // disturbed: the controller plans onto the bound with its nominal model, the plant's
        // kinetic energy change over the step is then off by the model error δ times the work of
        // the forces over the step (mass: all of them; c_r: the rolling force). Feedback replans
        // from the measured speed at every node, so an excursion must not exceed one step's
        // error (twice it as margin for the grade and air terms), i.e. the corridor is kept up
        // to the model error, and nothing accumulates — except below the lower bound at full
        // power (see below).
        let delta = (plant_mass - 1.0).abs().max((plant_cr - 1.0).abs());
        for i in 1..run.s_m.len() {
            if out(i) <= tol {
                continue;
            }
            let st = &run.steps[i - 1];
            let ds = run.s_m[i] - run.s_m[i - 1];
            let k_prev = m.kinetic_energy(run.v_mps[i - 1]);
            let work = (st.applied.f_t_n.abs() + st.applied.f_b_n().abs() + m.rolling_force(0.0).abs() + m.air_force(k_prev).abs()) * ds
                + plant.mass_kg * 9.81 * (run.alt_m[i] - run.alt_m[i - 1]).abs();
            let k = m.kinetic_energy(run.v_mps[i]);
            let excess = (k - m.kinetic_energy(run.v_hi_mps[i])).max(m.kinetic_energy(run.v_lo_mps[i]) - k);
            // below the nominal truck's full-power envelope (after stops) a heavier truck falls
            // behind at full power step after step: then the controller must be at full power
            let under = run.v_mps[i] < run.v_lo_mps[i];
            let full = st.command.f_t_n >= 0.98 * m.max_tractive_force(k_prev);
            assert!(
                excess <= 2.0 * delta * work || (under && full),
                "{:.0} m: {:.2} km/h ({excess:.0} J) outside, one step's model error {:.0} J",
                run.s_m[i], out(i), delta * work
            );
        }
    }
}

/// The first 4 km (205 QPs at N_H = 50): the stretch where the hard QP of 4.42 was infeasible
/// right after the stops at 1632 m and 1776 m (the corridor's lower bound is the full-power
/// envelope there). With the soft bounds and the power tangent taken in the corridor, every QP
/// is solved and no node leaves the corridor.
#[test]
fn mpc_keeps_the_corridor_on_the_first_urban_delivery_sections() {
    let m = ForceModel::default();
    let c = stretch(&urban_delivery_corridor(&m), 4000.0);
    check(&c, false, 1.0, 1.0);
    check(&c, true, 1.0, 1.0);
}

/// The whole VECTO Urban Delivery cycle (~1400 QPs per run), nominal with and without
/// regeneration, and the disturbance study (plant mass ±3 %, rolling resistance +5 %).
/// Run: cargo test --workspace --locked --test golden -- --ignored mpc::
#[test]
#[ignore = "whole cycle, ~1400 QPs per run (about a minute per run in debug)"]
fn mpc_keeps_the_corridor_on_the_whole_urban_delivery_cycle() {
    let m = ForceModel::default();
    let c = urban_delivery_corridor(&m);
    check(&c, false, 1.0, 1.05);
    check(&c, false, 1.0, 1.0);
    check(&c, true, 1.0, 1.0);
    check(&c, false, 1.03, 1.0);
    check(&c, false, 0.97, 1.0);
}

/// `optimize mpc --pmp-reference` on the dp-short stretch of Urban Delivery (3.2 km, five stops)
/// with regeneration: every run is also measured against the PMP swept over the same β, the
/// sweep is written with each run's status, and the MPC is not below the PMP (the PMP is the
/// optimum; the closed loop can only match it) nor far above it at 500 m.
#[test]
fn mpc_is_measured_against_the_pmp_when_asked() {
    use corridor_pipeline::cli::Global;
    use corridor_pipeline::commands::optimize_mpc::{run, Args};
    let out = std::env::temp_dir().join(format!("corridor-tests-{}-mpc-pmp", std::process::id()));
    let args = |pmp_reference: bool, out: std::path::PathBuf| Args {
        cycle: root().join("tests/cases/dp-short/cycle.vdri"),
        stats: root().join("sample-data/stats/deceleration_stats.parquet"),
        vehicle: "thesis-ch4".into(),
        regen: true,
        horizons: vec![500.0],
        out,
        dv_kmh: 4.0,
        nsigma: 1.0,
        beta_kmh: None,
        plant_mass_pct: 0.0,
        plant_cr_pct: 0.0,
        settings: None,
        keep_lower_bound: false,
        pmp_reference,
    };
    assert_eq!(run(args(true, out.clone()), &Global { quiet: true }).unwrap(), 0);
    let df = corridor_pipeline::io::read_parquet(&out.join("savings.parquet")).unwrap();
    let col = |name: &str| df.column(name).unwrap().f64().unwrap().get(0).unwrap();
    let (rel_pmp, rel_opt) = (col("rel_to_pmp"), col("rel_to_optimum"));
    assert!((1.0..1.05).contains(&rel_pmp), "MPC at {rel_pmp} of the PMP");
    assert!((col("pmp_energy_net_j") * rel_pmp - col("energy_net_j")).abs() < 1.0);
    assert!(rel_opt.is_finite());
    let curve = corridor_pipeline::io::read_parquet(&out.join("pmp_curve.parquet")).unwrap();
    assert_eq!(curve.height(), 7);
    for name in ["beta_w", "trip_time_s", "energy_net_j", "status", "open_sections"] {
        assert!(curve.column(name).is_ok(), "pmp_curve.parquet lacks `{name}`");
    }
    let md = std::fs::read_to_string(out.join("savings.md")).unwrap();
    assert!(md.contains("Against the PMP"), "{md}");
    // without the flag: no PMP solve, the columns are there and empty
    let plain = std::env::temp_dir().join(format!("corridor-tests-{}-mpc-plain", std::process::id()));
    assert_eq!(run(args(false, plain.clone()), &Global { quiet: true }).unwrap(), 0);
    let df = corridor_pipeline::io::read_parquet(&plain.join("savings.parquet")).unwrap();
    assert!(df.column("rel_to_pmp").unwrap().f64().unwrap().get(0).is_none_or(f64::is_nan));
    assert!(!plain.join("pmp_curve.parquet").exists());
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&plain);
}
