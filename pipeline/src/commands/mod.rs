//! One module per CLI command; each has `Args` (clap) and `run(args, global) -> anyhow::Result<i32>`
//! returning the exit code.

pub mod convert;
pub mod corridor;
pub mod inspect;
pub mod optimize_dp;
pub mod optimize_highway;
pub mod optimize_mpc;
pub mod optimize_pmp;
pub mod simulate;
pub mod stats;
pub mod synth_fleet;
