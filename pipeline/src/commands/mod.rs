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

use anyhow::Context;
use std::path::Path;

/// The reference cycle of the corridor-based commands (`corridor`, `optimize dp|pmp|mpc`), with
/// an error naming the file.
pub(crate) fn read_cycle(path: &Path) -> anyhow::Result<corridor_optimizer::cycle::ReferenceCycle> {
    crate::cycle::read_reference_cycle(path).with_context(|| format!("reading cycle {}", path.display()))
}

/// The deceleration statistics (Parquet or CSV) of the corridor-based commands, with an error
/// naming the file.
pub(crate) fn read_stats(path: &Path) -> anyhow::Result<corridor_optimizer::stats::DecelTable> {
    crate::corridor::read_decel_stats(path).with_context(|| format!("reading statistics {}", path.display()))
}

/// A vehicle preset or TOML file, with an error naming it.
pub(crate) fn load_vehicle(name: &str) -> anyhow::Result<corridor_optimizer::vehicle::Vehicle> {
    corridor_optimizer::vehicle::Vehicle::load(name).with_context(|| format!("loading vehicle `{name}`"))
}
