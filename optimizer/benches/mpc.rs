//! MPC benchmarks (thesis 4.4): the per-step QP (data update + Clarabel solve) at N_H = 25 and
//! 50 steps, and a closed loop over a synthetic 3-stop, 2.9 km stretch with a hill. The
//! whole-cycle closed loop on VECTO Urban Delivery with its real-time margin is measured by the
//! CLI (`corridor optimize mpc`, columns `solve_ms_*` and the wall time in savings.md); numbers in
//! BENCHMARKS.md.

use corridor_optimizer::force::ForceModel;
use corridor_optimizer::mpc::closed_loop::initial_reference;
use corridor_optimizer::mpc::fixtures::stop_corridor;
use corridor_optimizer::mpc::qp::QpInput;
use corridor_optimizer::mpc::{run_closed_loop, MpcGrid, MpcQp, MpcSettings};
use criterion::{BenchmarkId, Criterion};

fn corridor() -> corridor_optimizer::corridor::Corridor {
    stop_corridor(&[(800.0, 50.0 / 3.6), (1500.0, 70.0 / 3.6), (600.0, 40.0 / 3.6)], 4.0 / 3.6, 0.3, |s| {
        if (1500.0..1900.0).contains(&s) {
            0.03
        } else if (1900.0..2250.0).contains(&s) {
            -0.04
        } else {
            0.0
        }
    })
}

pub fn bench(c: &mut Criterion) {
    let m = ForceModel::default();
    let cor = corridor();
    let grid = MpcGrid::new(&cor, &m, 20.0, 1.0).unwrap();
    let beta = m.beta_for_speed(15.0);
    let mut g = c.benchmark_group("mpc_step_qp");
    for regen in [false, true] {
        for n_h in [25usize, 50] {
            let mut qp = MpcQp::new(&m, n_h, regen, beta, 200).unwrap();
            // two alternating positions so that every iteration really updates the data
            let inputs: Vec<(usize, f64, Vec<f64>)> = [45usize, 50]
                .iter()
                .map(|&k| {
                    let k0 = m.kinetic_energy(grid.v_ref_mps[k]);
                    (k, k0, initial_reference(&grid, &m, k, k0, n_h, m.kinetic_energy(2.0)))
                })
                .collect();
            let mut i = 0;
            g.bench_function(BenchmarkId::new(if regen { "regen" } else { "noregen" }, n_h), |b| {
                b.iter(|| {
                    let (k, k0, kr) = &inputs[i % 2];
                    i += 1;
                    let s = qp.solve(&QpInput { grid: &grid, k_index: *k, k0_j: *k0, k_ref_j: kr }, false);
                    assert!(s.usable());
                    s.iterations
                })
            });
        }
    }
    g.finish();
    let mut g = c.benchmark_group("mpc_closed_loop_2900m");
    g.sample_size(10);
    for h in [500.0, 1000.0] {
        let st = MpcSettings { horizon_m: h, beta_w: beta, ..MpcSettings::default() };
        g.bench_function(BenchmarkId::from_parameter(h), |b| {
            b.iter(|| run_closed_loop(&cor, &m, &m, &st, &mut |_, _| {}).unwrap().energy.net_j)
        });
    }
    g.finish();
}
