//! Look-ahead highway controller benchmarks (thesis chapter 6) on the AAC2016 road
//! Södertälje–Norrköping (118.9 km, slope every 12 m) with the `aac2016` preset:
//!
//! - `highway_aac2016/precompute/{25,40,60}t`: the whole pre-computation of 6.3.1 (sections by
//!   the ODE integrator, overlap handling, the v iteration with a simulated trip time per
//!   iteration) — the part the thesis runs before departure;
//! - `highway_aac2016/closed_loop/{25,40,60}t`: one closed-loop run of the online controller
//!   (6.10) over the whole road (29.7k steps of 4 m) — the online part.
//!
//! Results are recorded in BENCHMARKS.md.

use corridor_optimizer::heuristic::control::{ControllerSettings, run_lookahead};
use corridor_optimizer::heuristic::{PrecomputeSettings, Road, precompute};
use corridor_optimizer::vehicle::Vehicle;
use criterion::Criterion;
use std::hint::black_box;
use std::path::Path;

pub fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample-data/roads/aac2016/sodertalje_norrkoping_road.csv");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let road = Road::parse_csv(&text, &path.display().to_string()).expect("AAC2016 road");
    let set = PrecomputeSettings::default();
    let cs = ControllerSettings::default();
    let mut group = c.benchmark_group("highway_aac2016");
    group.sample_size(10);
    for t in [25u32, 40, 60] {
        let veh = Vehicle::load("aac2016").expect("preset aac2016").with_mass(f64::from(t) * 1000.0);
        group.bench_function(format!("precompute/{t}t"), |b| b.iter(|| precompute(black_box(&veh), &road, &set).expect("plan")));
        let plan = precompute(&veh, &road, &set).expect("plan");
        group.bench_function(format!("closed_loop/{t}t"), |b| b.iter(|| run_lookahead(black_box(&plan), &veh, &road, &cs).expect("run")));
    }
    group.finish();
}
