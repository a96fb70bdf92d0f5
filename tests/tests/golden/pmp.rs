//! PMP (thesis 4.3) against its direct reference (DP on a fine speed grid, same force model,
//! corridor and cost 4.12) on the VECTO Urban Delivery cycle with the sample statistics.

use corridor_optimizer::corridor::{Corridor, CorridorSettings, build_corridor};
use corridor_optimizer::energy_dp::{self, EnergyDpSettings};
use corridor_optimizer::force::ForceModel;
use corridor_optimizer::pmp::{self, Beta, PmpSettings};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn urban_corridor(dv: f64, ns: f64) -> (Corridor, ForceModel) {
    let cycle = corridor_pipeline::cycle::read_reference_cycle(&root().join("sample-data/cycles/vecto/UrbanDelivery.vdri")).unwrap();
    let stats = corridor_pipeline::corridor::read_decel_stats(&root().join("sample-data/stats/deceleration_stats.parquet")).unwrap();
    let force = corridor_optimizer::vehicle::Vehicle::load("thesis-ch4").unwrap().force;
    let c = build_corridor(&cycle, &stats, &force, &CorridorSettings::chapter4(dv, ns).unwrap()).unwrap().corridor;
    (c, force)
}

fn agree(c: &Corridor, force: &ForceModel, beta: Beta, regen: bool) -> (f64, f64, String) {
    let p = pmp::solve(c, force, &PmpSettings::new(beta.clone(), regen)).unwrap();
    let d = energy_dp::solve(c, force, &EnergyDpSettings::new(beta, regen)).unwrap();
    let (de, dt) = p.rel_diff(&d);
    (de, dt, format!("{:?} pmp {:?} dp {:?}", p.status, p.totals, d.totals))
}

/// Urban Delivery sections 1–3 of the (4 km/h, 1) corridor at v_s = 35 and 45 km/h: PMP and the
/// direct reference agree within the 0.5 % energy and 0.2 % trip time (this was a known
/// failure at +0.95 % before the linking fixes of issue 5).
#[test]
fn pmp_matches_the_direct_reference_on_urban_delivery_sections() {
    let (c, force) = urban_corridor(4.0, 1.0);
    // sections 1–3: short urban sections with climbs and descents
    let part = c.sections(1, 3);
    for v_kmh in [35.0, 45.0] {
        let beta = Beta::Constant(force.beta_for_speed(v_kmh / 3.6));
        let (de, dt, what) = agree(&part, &force, beta, false);
        assert!(de.abs() < 0.005, "energy differs by {:.3} % at v_s = {v_kmh}: {what}", 100.0 * de);
        assert!(dt.abs() < 0.002, "trip time differs by {:.3} % at v_s = {v_kmh}: {what}", 100.0 * dt);
    }
}

/// The benchmark corridor's sections 1–3 with β per subsection. On the 3 % climb of section 3
/// the optimum holds K_s and touches K_u at the corner at the foot of the steeper climb (a
/// 4 m run-up); a plateau held on K_u above K_s to that corner costs only 0.2 kJ more (the
/// cost is flat in that trade) but runs 0.69 % faster, outside the 0.2 % trip-time tolerance
/// (session 7's known failure; the necessary conditions now reject such a plateau, and the
/// linking finds the run-up: README PMP section).
#[test]
fn benchmark_beta_per_subsection_matches_the_direct_reference() {
    let (c, force) = urban_corridor(1.0, 0.5);
    let part = c.sections(1, 3);
    let beta = Beta::from_reference(&part, &force);
    let (de, dt, what) = agree(&part, &force, beta, false);
    assert!(de.abs() < 0.005 && dt.abs() < 0.002, "{:.3} % / {:.3} %: {what}", 100.0 * de, 100.0 * dt);
}

/// The whole cycle, PMP against DP, with solve times (run by hand for BENCHMARKS.md):
/// `cargo test --workspace --locked --test golden pmp::whole_cycle -- --ignored --nocapture`.
/// Prints every row, then fails on every row outside the tolerances (energy 0.5 %,
/// trip time 0.2 %); every row is inside since friction braking with regeneration moved to K_l
/// and the benchmark's climb got its run-up (README PMP section).
#[test]
#[ignore]
fn whole_cycle() {
    let mut outside = Vec::new();
    for (dv, ns, bench) in [(1.0, 0.5, true), (4.0, 1.0, false)] {
        let (c, force) = urban_corridor(dv, ns);
        for regen in [false, true] {
            if bench && regen {
                continue;
            }
            let beta = if bench { Beta::from_reference(&c, &force) } else { Beta::Constant(force.beta_for_speed(40.0 / 3.6)) };
            let p = pmp::solve(&c, &force, &PmpSettings::new(beta.clone(), regen)).unwrap();
            let d = energy_dp::solve(&c, &force, &EnergyDpSettings::new(beta, regen)).unwrap();
            let (de, dt) = p.rel_diff(&d);
            let approx = p.sections.iter().filter(|s| s.status != pmp::SectionStatus::Solved).count();
            println!(
                "| ({dv}, {ns}) {} | {} | {:.4} MJ | {:.4} MJ | {:+.3} % | {:.1} s | {:.1} s | {:+.3} % | {:.2} s | {:.2} s | {}/{} |",
                if bench { "benchmark" } else { "β(40 km/h)" },
                if regen { "regen" } else { "no" },
                p.totals.energy_net_j / 1e6,
                d.totals.energy_net_j / 1e6,
                100.0 * de,
                p.totals.trip_time_s,
                d.totals.trip_time_s,
                100.0 * dt,
                p.solve_time_s,
                d.solve_time_s,
                p.sections.len() - approx,
                p.sections.len()
            );
            if de.abs() >= 0.005 || dt.abs() >= 0.002 {
                outside.push(format!("({dv}, {ns}) bench {bench} regen {regen}: energy {:+.3} %, time {:+.3} %", 100.0 * de, 100.0 * dt));
            }
        }
    }
    assert!(outside.is_empty(), "outside the tolerances: {outside:#?}");
}

/// `corridor optimize pmp` end to end on the short Urban Delivery cycle of `tests/cases/dp-short`
/// (five stops, 3216 m), thesis-ch4, the (4 km/h, 1) corridor with and without regeneration,
/// four runs per β sweep, 1 m steps: the output contract (files and columns the issue pins, and
/// the per-corridor `sections.csv` and `sweep.csv`), the study's invariants (every row at the
/// benchmark's trip time, savings > 0, regeneration using less net energy, the open sections
/// listed where a row is not solved), and the savings table against
/// `tests/cases/pmp-short/expected/savings.csv` (energies 1 kJ, times 0.1 s, savings 0.01 %).
#[test]
fn pmp_study_short_urban_delivery() {
    use corridor_pipeline::cli::Global;
    use corridor_pipeline::commands::optimize_pmp::{Args, run};
    use polars::prelude::*;
    let out = crate::util::tmp("pmp-short");
    let args = Args {
        cycle: root().join("tests/cases/dp-short/cycle.vdri"),
        stats: root().join("sample-data/stats/deceleration_stats.parquet"),
        vehicle: "thesis-ch4".into(),
        regen: true,
        grid: "dv=4:nsigma=1".into(),
        out: out.clone(),
        sweep: 4,
        h_max_m: 1.0,
        keep_lower_bound: false,
    };
    let code = run(args, &Global { quiet: true }).expect("optimize pmp runs");
    let df = corridor_pipeline::io::read_parquet(&out.join("savings.parquet")).unwrap();
    for col in ["dv_kmh", "nsigma", "regen", "benchmark", "energy_in_j", "energy_regen_j", "energy_net_j", "trip_time_s", "beta", "savings_pct", "status", "solve_time_s", "sections", "sections_solved", "open_sections"] {
        assert!(df.column(col).is_ok(), "savings.parquet lacks `{col}`");
    }
    assert_eq!(df.height(), 3, "benchmark + (4, 1) without and with regeneration");
    for dir in ["benchmark", "4_1_noregen", "4_1_regen"] {
        for f in ["corridor.parquet", "trajectory.parquet", "sections.csv", "sweep.csv"] {
            assert!(out.join(dir).join(f).exists(), "{dir}/{f} missing");
        }
        let t = corridor_pipeline::io::read_parquet(&out.join(dir).join("trajectory.parquet")).unwrap();
        for col in ["s_m", "t_s", "v_mps", "k_j", "psi", "regime", "f_t_n", "f_br_n", "f_bl_n", "section"] {
            assert!(t.column(col).is_ok(), "{dir}/trajectory.parquet lacks `{col}`");
        }
        // one line per stop-to-stop section (five stops: four sections), statuses known
        let sections = std::fs::read_to_string(out.join(dir).join("sections.csv")).unwrap();
        let rows: Vec<&str> = sections.lines().skip(1).collect();
        assert_eq!(rows.len(), 4, "{dir}/sections.csv:\n{sections}");
        assert!(rows.iter().all(|r| ["solved", "approximate", "infeasible"].contains(&r.split(',').nth(3).unwrap())), "{sections}");
        let sweep = std::fs::read_to_string(out.join(dir).join("sweep.csv")).unwrap();
        assert_eq!(sweep.lines().count(), if dir == "benchmark" { 2 } else { 5 }, "{dir}/sweep.csv:\n{sweep}");
    }
    for name in ["fig_4_2_energy_vs_time.svg", "savings.md"] {
        assert!(out.join(name).exists(), "{name} missing");
    }
    let f = |name: &str| -> Vec<f64> { df.column(name).unwrap().cast(&DataType::Float64).unwrap().f64().unwrap().iter().map(|v| v.unwrap_or(f64::NAN)).collect() };
    let s = |name: &str| -> Vec<String> { df.column(name).unwrap().cast(&DataType::String).unwrap().str().unwrap().iter().map(|v| v.unwrap_or("").to_string()).collect() };
    let (net, time, sav, status, open, regen, bench) = (f("energy_net_j"), f("trip_time_s"), f("savings_pct"), s("status"), s("open_sections"), s("regen"), s("benchmark"));
    let ib = bench.iter().position(|b| b == "true").unwrap();
    let row = |r: &str| (0..df.height()).find(|&i| bench[i] == "false" && regen[i] == r).unwrap();
    let (no, yes) = (row("false"), row("true"));
    for i in 0..df.height() {
        assert!((time[i] - time[ib]).abs() <= 1e-6 * time[ib], "row {i}: trip time {} against the benchmark's {}", time[i], time[ib]);
        // a row is solved exactly where it lists no open section
        assert_eq!(status[i] == "solved", open[i].is_empty(), "row {i}: status {} open sections `{}`", status[i], open[i]);
    }
    assert!(sav[no] > 0.0 && net[yes] < net[no], "savings {} %, net with regeneration {} against {} MJ", sav[no], net[yes] / 1e6, net[no] / 1e6);
    assert_eq!(code, if status.iter().all(|x| x == "solved") { 0 } else { 3 }, "exit code");
    let mut csv = String::from("dv_kmh,nsigma,regen,benchmark,status,open_sections,energy_in_kj,energy_regen_kj,energy_net_kj,trip_time_s,savings_pct\n");
    let (dv, ns, ein, ereg) = (f("dv_kmh"), f("nsigma"), f("energy_in_j"), f("energy_regen_j"));
    for i in 0..df.height() {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{:.0},{:.0},{:.0},{:.1},{:.2}\n",
            dv[i], ns[i], regen[i], bench[i], status[i], open[i], ein[i] / 1e3, ereg[i] / 1e3, net[i] / 1e3, time[i], sav[i]
        ));
    }
    crate::util::golden("pmp-short", "savings.csv", &csv);
}
