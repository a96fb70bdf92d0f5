//! `corridor optimize_dp` (not yet implemented).

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the command.
pub fn run(_args: Args, _g: &crate::cli::Global) -> anyhow::Result<i32> {
    anyhow::bail!("`optimize_dp` is not implemented yet")
}
