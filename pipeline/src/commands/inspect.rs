//! `corridor inspect FILE`: what a fleet log holds, before running `corridor stats` on it.
//! Parquet: columns with types, rows, and — read with the same column settings as
//! `corridor stats` — vehicles, trips, median sampling rate and duration per trip. MCAP: topics,
//! schemas, encodings, message counts, duration and rate ([`crate::ingest::mcap::inspect_mcap`]).

use crate::ingest::parquet::{parquet_columns, read_parquet_traces, ParquetSettings};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A Parquet or MCAP file (by extension).
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    #[command(flatten)]
    pub columns: super::stats::ParquetColumnArgs,
}

/// Median of positive steps, s.
fn median_step_s(ts: &[i64]) -> Option<f64> {
    let mut sorted = ts.to_vec();
    sorted.sort_unstable();
    let mut steps: Vec<i64> = sorted.windows(2).map(|w| w[1] - w[0]).filter(|&d| d > 0).collect();
    if steps.is_empty() {
        return None;
    }
    steps.sort_unstable();
    let n = steps.len();
    let m = if n % 2 == 1 { steps[n / 2] as f64 } else { 0.5 * (steps[n / 2 - 1] + steps[n / 2]) as f64 };
    Some(m / 1e6)
}

/// The description of a Parquet fleet log.
pub fn inspect_parquet(path: &Path, st: &ParquetSettings) -> crate::Result<String> {
    let mut out = String::new();
    let cols = parquet_columns(path)?;
    let _ = writeln!(out, "{} (Parquet)", path.display());
    let _ = writeln!(out, "columns:");
    for (name, dt) in &cols {
        let _ = writeln!(out, "  {name}: {dt}");
    }
    match read_parquet_traces(path, st) {
        Err(e) => {
            let _ = writeln!(out, "not usable as a fleet log with these settings: {e}");
        }
        Ok(r) => {
            let vehicles: std::collections::BTreeSet<&str> = r.traces.iter().map(|t| t.vehicle_id.as_str()).collect();
            let samples: usize = r.traces.iter().map(|t| t.ts_us.len()).sum();
            let _ = writeln!(out, "rows: {}  ({} with a null time)", r.rows, r.time_null);
            let _ = writeln!(
                out,
                "vehicles: {}  trips: {}{}  samples: {samples}",
                vehicles.len(),
                r.traces.len(),
                if r.trips_from_gaps { format!(" (no trip column: split at gaps > {} s)", st.trip_gap_s) } else { String::new() }
            );
            let _ = writeln!(out, "trips:");
            for t in &r.traces {
                let (lo, hi) = (t.ts_us.iter().min().copied().unwrap_or(0), t.ts_us.iter().max().copied().unwrap_or(0));
                let rate = median_step_s(&t.ts_us).map_or("-".to_string(), |s| format!("{:.3} Hz", 1.0 / s));
                let vmax = t.speed_mps.iter().copied().filter(|v| v.is_finite()).fold(f64::NAN, f64::max);
                let _ = writeln!(
                    out,
                    "  {}/{}: {} samples, {:.1} s, median rate {rate}, max speed {:.1} km/h",
                    t.vehicle_id,
                    t.trip_id,
                    t.ts_us.len(),
                    (hi - lo) as f64 / 1e6,
                    vmax * 3.6
                );
            }
        }
    }
    Ok(out)
}

/// Runs the command.
pub fn run(args: Args, _g: &crate::cli::Global) -> anyhow::Result<i32> {
    let is_mcap = args.file.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    let text = if is_mcap {
        crate::ingest::mcap::inspect_mcap(&args.file)?
    } else {
        let mut st = ParquetSettings::default();
        args.columns.apply(&mut st);
        inspect_parquet(&args.file, &st)?
    };
    print!("{text}");
    Ok(0)
}
