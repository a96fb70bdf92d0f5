//! Benchmarks of `corridor-optimizer` (criterion; `cargo bench -p corridor-optimizer`). One module
//! per solver with its group; results are recorded in BENCHMARKS.md.

use criterion::{criterion_group, criterion_main};

mod dp;
mod highway;
mod mpc;
mod pmp;

criterion_group!(benches, dp::bench, highway::bench, mpc::bench, pmp::bench);
criterion_main!(benches);
