//! Benchmarks of `corridor-optimizer` (criterion; `cargo bench -p corridor-optimizer`). One module
//! per solver; results are recorded in BENCHMARKS.md.

use criterion::{criterion_group, criterion_main};

mod mpc;

criterion_group!(benches, mpc::bench);
criterion_main!(benches);
