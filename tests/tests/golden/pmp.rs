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
