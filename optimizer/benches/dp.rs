//! DP benchmarks (thesis chapter 5) on the VECTO Urban Delivery cycle with the `thesis-ch5`
//! preset at the default grid (∆s = 10 m, ∆v = 0.1 m/s):
//!
//! - `dp_urban_delivery/solve_*`: one DP solve (backward + forward pass) on the chapter 5
//!   corridor v∆ = 4 km/h, nΣ = 1, with and without neutral;
//! - `dp_urban_delivery/study_table_5_2`: the whole table 5.2 study (benchmark + four
//!   scenarios with β calibrated to the benchmark's trip time within 0.1 %).
//!
//! The statistics are the sample-data table as committed in the stats golden case
//! (`tests/cases/hd-time/expected/deceleration_stats.csv`, 6 decimals), so the benchmark needs
//! no Parquet reader. Results are recorded in BENCHMARKS.md.

use corridor_optimizer::corridor::{Corridor, CorridorSettings, build_corridor};
use corridor_optimizer::cycle::ReferenceCycle;
use corridor_optimizer::dp::{DpSettings, DpSolver, calibrate_beta};
use corridor_optimizer::stats::{DecelBin, DecelTable};
use corridor_optimizer::vehicle::Vehicle;
use criterion::Criterion;
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root")
}

/// The deceleration table from the stats golden CSV.
pub fn decel_table() -> DecelTable {
    let path = root().join("tests/cases/hd-time/expected/deceleration_stats.csv");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let idx = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    let (b1, b2, n, mu, sd) = (idx("bin1"), idx("bin2"), idx("count"), idx("dmu_mps2"), idx("sigma_mps2"));
    let bins = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            DecelBin {
                bin1: f[b1].parse().expect("bin1"),
                bin2: f[b2].parse().expect("bin2"),
                count: f[n].parse().expect("count"),
                dmu_mps2: f[mu].parse().expect("dmu"),
                sigma_mps2: f[sd].parse().unwrap_or(f64::NAN),
            }
        })
        .collect();
    DecelTable { bin_width_kmh: 5.0, top_kmh: 90.0, bins }
}

/// The chapter 5 corridor of Urban Delivery for (v∆, nΣ).
pub fn urban_delivery_corridor(vehicle: &Vehicle, dv_kmh: f64, nsigma: f64) -> Corridor {
    let cycle = ReferenceCycle::from_vdri_file(&root().join("sample-data/cycles/vecto/UrbanDelivery.vdri")).expect("cycle");
    // as `corridor optimize dp`: the lower bound lowered where full power cannot follow it
    let settings = CorridorSettings { repair_lower_bound: true, ..CorridorSettings::chapter5(dv_kmh, nsigma).expect("settings") };
    let mut c = build_corridor(&cycle, &decel_table(), &vehicle.force, &settings).expect("corridor").corridor;
    corridor_optimizer::dp::repair_lower_bound(&mut c, vehicle.powertrain.as_ref().expect("powertrain"), &DpSettings::default()).expect("repair");
    c
}

pub fn bench(c: &mut Criterion) {
    let vehicle = Vehicle::load("thesis-ch5").expect("preset");
    let pt = vehicle.powertrain.clone().expect("powertrain");
    let mut group = c.benchmark_group("dp_urban_delivery");
    group.sample_size(10);
    let wide = urban_delivery_corridor(&vehicle, 4.0, 1.0);
    for neutral in [false, true] {
        let solver = DpSolver::new(&wide, &pt, DpSettings { allow_neutral: neutral, ..Default::default() }).expect("valid");
        let name = if neutral { "solve_4_1_neutral" } else { "solve_4_1_gear" };
        group.bench_function(name, |b| b.iter(|| std::hint::black_box(solver.solve())));
    }
    let scenarios = [(1.0, 0.1, false), (2.0, 1.0, false), (4.0, 1.0, false), (2.0, 1.0, true), (4.0, 1.0, true)];
    let corridors: Vec<Corridor> = scenarios.iter().map(|&(dv, ns, _)| urban_delivery_corridor(&vehicle, dv, ns)).collect();
    group.bench_function("study_table_5_2", |b| {
        b.iter(|| {
            let bench = DpSolver::new(&corridors[0], &pt, DpSettings::default()).expect("valid").solve();
            for (k, &(_, _, neutral)) in scenarios.iter().enumerate().skip(1) {
                let solver = DpSolver::new(&corridors[k], &pt, DpSettings { allow_neutral: neutral, ..Default::default() }).expect("valid");
                std::hint::black_box(calibrate_beta(&solver, bench.trip_time_s, 1.0, 1e-3, 40));
            }
        })
    });
    group.finish();
}
