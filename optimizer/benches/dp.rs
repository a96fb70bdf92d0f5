//! DP benchmarks (thesis chapter 5): one solve on the VECTO Urban Delivery corridor
//! (v∆ = 4 km/h, nΣ = 1, from the sample-data statistics, chapter 5 settings) with the
//! `thesis-ch5` preset at the default grid (∆s = 10 m, ∆v = 0.1 m/s), with and without neutral.
//! The corridor is a fixture written by `corridor optimize dp` (see BENCHMARKS.md), so the
//! benchmark needs no Parquet reader. Results are recorded in BENCHMARKS.md.

use corridor_optimizer::corridor::Corridor;
use corridor_optimizer::dp::{DpSettings, DpSolver};
use corridor_optimizer::vehicle::Vehicle;
use criterion::Criterion;

/// Reads the fixture CSV `s_m,v_ref_mps,v_lo_mps,v_hi_mps,grade,alt_m,section`.
pub fn load_corridor(path: &std::path::Path) -> Corridor {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut c = Corridor::default();
    for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let f: Vec<f64> = line.split(',').map(|x| x.trim().parse().expect("number")).collect();
        c.s_m.push(f[0]);
        c.v_ref_mps.push(f[1]);
        c.v_lo_mps.push(f[2]);
        c.v_hi_mps.push(f[3]);
        c.grade.push(f[4]);
        c.alt_m.push(f[5]);
        c.section.push(f[6] as u32);
    }
    c
}

pub fn bench(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/data/urban_delivery_corridor_4_1.csv");
    let corridor = load_corridor(&path);
    let vehicle = Vehicle::load("thesis-ch5").expect("preset");
    let pt = vehicle.powertrain.expect("powertrain");
    let mut group = c.benchmark_group("dp_urban_delivery");
    group.sample_size(10);
    for neutral in [false, true] {
        let settings = DpSettings { allow_neutral: neutral, ..Default::default() };
        let solver = DpSolver::new(&corridor, &pt, settings).expect("valid");
        let name = if neutral { "solve_4_1_neutral" } else { "solve_4_1_gear" };
        group.bench_function(name, |b| b.iter(|| std::hint::black_box(solver.solve())));
    }
    group.finish();
}
