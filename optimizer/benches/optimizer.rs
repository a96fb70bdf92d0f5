//! Benchmarks of `corridor-optimizer` (criterion, `cargo bench -p corridor-optimizer`); one
//! module per solver with its group.

use criterion::{criterion_group, criterion_main};

mod dp;

criterion_group!(benches, dp::bench);
criterion_main!(benches);
