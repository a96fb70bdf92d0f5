//! Command-line interface: parses arguments with clap and dispatches to one module per
//! command under [`crate::commands`]. Logic never lives here.

use clap::{Parser, Subcommand};

/// Options every command accepts.
#[derive(Debug, Clone, clap::Args)]
pub struct Global {
    /// No progress bars or informational messages on stderr.
    #[arg(long, short = 'q', global = true)]
    pub quiet: bool,
}

#[derive(Debug, Parser)]
#[command(
    name = "corridor",
    version,
    about = "Driving corridors and fuel/energy-optimal speed for heavy-duty trucks, from fleet speed logs.",
    long_about = "corridor reads fleet speed logs (Parquet or MCAP), learns deceleration statistics \
(mean dµ and spread Σ per 5 km/h start and end speed), turns a reference cycle into a driving \
corridor and computes fuel- and energy-optimal ways to drive inside it (DP, PMP, MPC, look-ahead \
heuristic), reporting savings at equal trip time.\n\nExit codes: 0 success, 3 some inputs were \
rejected (see manifest.json), 2 usage or fatal error."
)]
struct Cli {
    #[command(flatten)]
    global: Global,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Deceleration statistics (dµ, Σ per speed-bin pair) from fleet logs (thesis ch. 3).
    Stats(crate::commands::stats::Args),
    /// Show what a log file holds: columns or topics/schemas, rate, duration, trips.
    Inspect(crate::commands::inspect::Args),
    /// Generate a synthetic fleet with a known deceleration table (ground truth).
    SynthFleet(crate::commands::synth_fleet::Args),
    /// Convert time-based speed traces (CSV t_s,v_kmh) into fleet logs (Parquet or MCAP).
    Convert(crate::commands::convert::Args),
    /// Build a driving corridor from a reference cycle and deceleration statistics.
    Corridor(crate::commands::corridor::Args),
    /// Forward-simulate a truck on a reference cycle with a reference driver.
    Simulate(crate::commands::simulate::Args),
    /// Optimal speed (and gear) inside corridors.
    #[command(subcommand)]
    Optimize(Optimize),
}

#[derive(Debug, Subcommand)]
enum Optimize {
    /// Fuel-optimal speed, gear and neutral coasting by dynamic programming (thesis ch. 5).
    Dp(crate::commands::optimize_dp::Args),
    /// Energy-optimal speed by Pontryagin's maximum principle (thesis 4.3).
    Pmp(crate::commands::optimize_pmp::Args),
    /// Receding-horizon MPC with a QP per step (thesis 4.4).
    Mpc(crate::commands::optimize_mpc::Args),
    /// Look-ahead highway controller (thesis ch. 6).
    Highway(crate::commands::optimize_highway::Args),
}

/// Parses `std::env::args`, runs the command and returns the exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    let g = &cli.global;
    let result = match cli.command {
        Command::Stats(a) => crate::commands::stats::run(a, g),
        Command::Inspect(a) => crate::commands::inspect::run(a, g),
        Command::SynthFleet(a) => crate::commands::synth_fleet::run(a, g),
        Command::Convert(a) => crate::commands::convert::run(a, g),
        Command::Corridor(a) => crate::commands::corridor::run(a, g),
        Command::Simulate(a) => crate::commands::simulate::run(a, g),
        Command::Optimize(Optimize::Dp(a)) => crate::commands::optimize_dp::run(a, g),
        Command::Optimize(Optimize::Pmp(a)) => crate::commands::optimize_pmp::run(a, g),
        Command::Optimize(Optimize::Mpc(a)) => crate::commands::optimize_mpc::run(a, g),
        Command::Optimize(Optimize::Highway(a)) => crate::commands::optimize_highway::run(a, g),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            2
        }
    }
}
