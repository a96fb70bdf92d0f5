//! `corridor convert`: time-based speed traces (CSV) → fleet logs in Parquet or an MCAP
//! encoding, one output file per input (trip_id = file stem). This is how
//! `sample-data/fleet/` is made from `sample-data/cycles/hd-time/` (see its README).

use crate::fleetlog::{FleetFormat, write_traces};
use crate::ingest::Trace;
use crate::ingest::mcap::write::{McapCompression, McapLayout};
use anyhow::{Context, bail};
use std::path::{Path, PathBuf};

/// Arguments.
#[derive(Debug, clap::Args, serde::Serialize)]
pub struct Args {
    /// Input CSV files: `t_s,v_kmh` (lines starting with `#` are comments) or the FASTSim
    /// `cycSecs,cycMps,…` header; other headers work when the first column is time in s and the
    /// second a speed whose name ends in `kmh`, `kph` or `mps`.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value = "parquet")]
    pub format: FleetFormat,
    /// Output directory; one `<stem>.parquet` / `<stem>.mcap` per input.
    #[arg(long)]
    pub out: PathBuf,
    /// Vehicle id of every output (default: the input file stem).
    #[arg(long)]
    pub vehicle_id: Option<String>,
    /// Time of t = 0, µs since the Unix epoch (default 2020-01-01T00:00:00Z).
    #[arg(long, default_value_t = 1_577_836_800_000_000)]
    pub start_us: i64,
    /// MCAP chunk compression.
    #[arg(long, value_enum, default_value = "zstd")]
    pub mcap_compression: McapCompression,
    /// MCAP: write messages outside chunks.
    #[arg(long)]
    pub mcap_unchunked: bool,
    /// MCAP: omit the summary section.
    #[arg(long)]
    pub mcap_no_summary: bool,
}

/// Reads a CSV speed trace as (t_s, speed_mps).
pub fn read_speed_csv(path: &Path) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((_, header)) = lines.next() else { bail!("{}: no header line", path.display()) };
    let cols: Vec<String> = header.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
    if cols.len() < 2 {
        bail!("{}: header `{header}` has fewer than 2 columns", path.display());
    }
    let scale = match cols[1].as_str() {
        c if c.ends_with("kmh") || c.ends_with("kph") => 1.0 / 3.6,
        c if c.ends_with("mps") => 1.0,
        _ => bail!("{}: cannot tell the speed unit of column `{}` (expected a name ending in kmh, kph or mps)", path.display(), cols[1]),
    };
    let (mut t, mut v) = (Vec::new(), Vec::new());
    for (i, line) in lines {
        let mut f = line.split(',');
        let parse = |x: Option<&str>| x.map(str::trim).and_then(|x| x.parse::<f64>().ok());
        let (Some(ti), Some(vi)) = (parse(f.next()), parse(f.next())) else {
            bail!("{}: line {}: expected numbers in the first two columns: `{line}`", path.display(), i + 1)
        };
        if !ti.is_finite() || !vi.is_finite() {
            bail!("{}: line {}: non-finite value", path.display(), i + 1);
        }
        if t.last().is_some_and(|&last| ti <= last) {
            bail!("{}: line {}: time {ti} s does not increase", path.display(), i + 1);
        }
        t.push(ti);
        v.push(vi * scale);
    }
    if t.is_empty() {
        bail!("{}: no samples", path.display());
    }
    Ok((t, v))
}

/// Runs the command.
pub fn run(args: Args, g: &crate::cli::Global) -> anyhow::Result<i32> {
    let layout = McapLayout { compression: args.mcap_compression, chunked: !args.mcap_unchunked, summary: !args.mcap_no_summary };
    std::fs::create_dir_all(&args.out).with_context(|| format!("{}: cannot create", args.out.display()))?;
    let pb = if g.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(args.inputs.len() as u64) };
    pb.set_style(indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()));
    for input in &args.inputs {
        let stem = input.file_stem().map(|s| s.to_string_lossy().into_owned()).with_context(|| format!("{}: no file name", input.display()))?;
        pb.set_message(stem.clone());
        let (t_s, speed_mps) = read_speed_csv(input)?;
        let ts_us = t_s.iter().map(|t| args.start_us + (t * 1e6).round() as i64).collect();
        let trace = Trace { vehicle_id: args.vehicle_id.clone().unwrap_or_else(|| stem.clone()), trip_id: stem.clone(), ts_us, speed_mps };
        let out = args.out.join(format!("{stem}.{}", args.format.extension()));
        write_traces(&out, &[trace], args.format, layout, &args)?;
        pb.inc(1);
    }
    pb.finish_and_clear();
    if !g.quiet {
        eprintln!("wrote {} {} file(s) to {}", args.inputs.len(), args.format.extension(), args.out.display());
    }
    Ok(0)
}
