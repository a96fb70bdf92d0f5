//! PMP benchmarks (thesis 4.3) on the whole VECTO Urban Delivery cycle with the `thesis-ch4`
//! preset and the chapter 4 corridor (∆s = 1 m), beside the direct reference at the grid that
//! matches it (`energy_dp`, ∆v = 0.01 m/s; PMP and DP agree within 0.01 % in energy there):
//!
//! - `pmp_urban_delivery/pmp_4_1_beta40`: one PMP solve, corridor (4 km/h, 1), β of 40 km/h;
//! - `pmp_urban_delivery/pmp_benchmark`: the benchmark of 4.3.8 (1 km/h, 0.5, β per subsection);
//! - `pmp_urban_delivery/energy_dp_4_1_beta40`: the direct reference on the same problem.
//!
//! The whole study of 4.5.1 is timed by a release run of `corridor optimize pmp` (BENCHMARKS.md).

use crate::dp::decel_table;
use corridor_optimizer::corridor::{Corridor, CorridorSettings, build_corridor};
use corridor_optimizer::cycle::ReferenceCycle;
use corridor_optimizer::energy_dp::{self, EnergyDpSettings};
use corridor_optimizer::force::ForceModel;
use corridor_optimizer::pmp::{self, Beta, PmpSettings};
use corridor_optimizer::vehicle::Vehicle;
use criterion::Criterion;
use std::path::Path;

fn corridor(force: &ForceModel, dv_kmh: f64, nsigma: f64) -> Corridor {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root");
    let cycle = ReferenceCycle::from_vdri_file(&root.join("sample-data/cycles/vecto/UrbanDelivery.vdri")).expect("cycle");
    build_corridor(&cycle, &decel_table(), force, &CorridorSettings::chapter4(dv_kmh, nsigma).expect("settings")).expect("corridor").corridor
}

pub fn bench(c: &mut Criterion) {
    let force = Vehicle::load("thesis-ch4").expect("preset").force;
    let wide = corridor(&force, 4.0, 1.0);
    let bench_c = corridor(&force, 1.0, 0.5);
    let beta = Beta::Constant(force.beta_for_speed(40.0 / 3.6));
    let mut group = c.benchmark_group("pmp_urban_delivery");
    group.sample_size(10);
    let st = PmpSettings::new(beta.clone(), false);
    group.bench_function("pmp_4_1_beta40", |b| b.iter(|| std::hint::black_box(pmp::solve(&wide, &force, &st).expect("solve"))));
    let stb = PmpSettings::new(Beta::from_reference(&bench_c, &force), false);
    group.bench_function("pmp_benchmark", |b| b.iter(|| std::hint::black_box(pmp::solve(&bench_c, &force, &stb).expect("solve"))));
    let sd = EnergyDpSettings::new(beta, false);
    group.bench_function("energy_dp_4_1_beta40", |b| b.iter(|| std::hint::black_box(energy_dp::solve(&wide, &force, &sd).expect("solve"))));
    group.finish();
}
