//! `corridor-pipeline`: the stages of `corridor` and the thin CLI binary over them.
//!
//! | stage | module | input | output table |
//! |---|---|---|---|
//! | ingest | [`ingest`] | Parquet / MCAP fleet logs | speed traces per (vehicle, trip) |
//! | segment | [`segment`] | traces | uniformly resampled segments |
//! | filter | [`filter`] | segments | filtered segments (`filtered`) |
//! | detect | [`detect`] | filtered traces | `decelerations` |
//! | aggregate | [`aggregate`] | decelerations | `deceleration_stats` |
//! | synth | [`synth`] | VECTO cycles + truth table | synthetic fleet logs |
//! | cycle / corridor | [`cycle`], [`corridor`] | reference cycle + stats | `corridor` |
//! | simulate | [`simulate`] | cycle + vehicle | `trajectory`, `summary.json` |
//! | optimise | [`optimize`] | corridor + vehicle | `trajectory`, `savings` |
//!
//! [`chapter3::process_trace`] runs segment → filter → detect for one trip.
//! Parquet I/O goes through [`io`]; SVG figures through [`plot`]. Thesis chapter 3 semantics
//! are documented in each stage module.

#![forbid(unsafe_code)]

pub mod cli;
pub mod commands;
pub mod corridor;
pub mod cycle;
pub mod ingest;
pub mod error;
pub mod io;
pub mod plot;
pub mod segment;
pub mod filter;
pub mod detect;
pub mod aggregate;
pub mod chapter3;
pub mod manifest;
pub mod stats_table;

pub use error::{Error, Result};

/// Entry point of the `corridor` binary: parses arguments, runs, returns the process exit code
/// (0 all inputs used, 3 some inputs rejected, 2 usage or fatal error).
pub fn run() -> i32 {
    cli::main()
}
