//! `corridor stats`: fleet logs in, deceleration statistics out (thesis §3.3, DESIGN.md
//! "Chapter 3 semantics").
//!
//! Flow: inputs ([`crate::ingest::discover_inputs`]: files, directory trees, hive partitions,
//! globs) → per file, in parallel (rayon): read ([`crate::ingest::parquet`] or
//! [`crate::ingest::mcap`]) → per trip, in parallel: [`crate::chapter3::process_trace`] →
//! per-file [`StatsTable`] → merged in input order. Files go in groups of two per worker, and
//! only the decelerations and statistics of finished files are kept (`filtered.parquet` is
//! streamed out per file), so peak memory is bounded by the largest files, not by the fleet.
//!
//! Outputs in `--out DIR` (each written atomically, Parquet with key-value metadata
//! `corridor.settings` (settings JSON), `corridor.schema`, `corridor.version`,
//! `corridor.input_digest`):
//! `decelerations.parquet`, `deceleration_stats.parquet`, `manifest.json`, `dmu.svg` and
//! `sigma.svg` (thesis figs. 3.3, 3.4), and with `--emit-filtered` `filtered.parquet`.
//!
//! **Input digest**: `fnv1a64:<16 hex digits>`, FNV-1a 64 over, for each input file in
//! discovery order, its path as given (UTF-8 bytes), a 0 byte, its size in bytes (u64 LE) and
//! its modification time in ns since the epoch (i128 LE). It identifies the set of files and
//! their versions cheaply without reading them again. For `--merge` the digest is FNV-1a 64
//! over the merged tables' digests.
//!
//! A bad file never stops the batch: it is rejected with its reason in the manifest and on
//! stderr; the exit code is 0 when every input was used, 3 when some were rejected, 2 on usage
//! or fatal errors; `--strict` turns any rejection into a fatal error (nothing written).

use crate::aggregate::{BinStats, StatsTable};
use crate::chapter3::{process_trace, Chapter3Settings, TraceCounts};
use crate::detect::Deceleration;
use crate::ingest::mcap::{McapOptions, TimeSource};
use crate::ingest::parquet::{read_parquet_traces_with, IntTimeUnit, ParquetSettings, SpeedUnit};
use crate::ingest::{discover_inputs, InputFile, InputFormat, Trace};
use crate::manifest::{Counts, InputEntry, InputStatus, Manifest, MANIFEST_SCHEMA};
use crate::plot::HeatMap;
use crate::stats_table::read_stats;
use anyhow::{bail, Context};
use corridor_schemas as schemas;
use polars::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// MCAP part of the settings (file `[mcap]` section).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct McapSettings {
    /// Topic holding the speed; unset: the only topic with a known speed message.
    pub topic: Option<String>,
    /// Field path inside the message (`speed_mps`, `twist.linear.x`); unset: the message's natural speed.
    pub field: Option<String>,
    /// Clock of the samples: `log-time` (default) or `header-stamp`.
    pub time_source: TimeSource,
    /// Unit of the speed field: `mps` (default) or `kmh`.
    pub speed_unit: SpeedUnit,
}

impl McapSettings {
    /// The reader options (`..Default` keeps this compiling if the reader gains options).
    #[allow(clippy::needless_update)]
    pub fn options(&self) -> McapOptions {
        McapOptions {
            topic: self.topic.clone(),
            field: self.field.clone(),
            time_source: self.time_source,
            speed_unit_kmh: self.speed_unit == SpeedUnit::Kmh,
            ..McapOptions::default()
        }
    }
}

/// Every setting of `corridor stats` (the TOML config file; `--print-default-config` prints it).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StatsSettings {
    /// Parquet columns and units.
    pub parquet: ParquetSettings,
    /// MCAP topic, field and clock.
    pub mcap: McapSettings,
    /// Segment, filter and detection settings (thesis defaults).
    pub chapter3: Chapter3Settings,
}

impl StatsSettings {
    /// Validates every part.
    pub fn validate(&self) -> crate::Result<()> {
        self.parquet.validate()?;
        self.chapter3.validate()
    }

    /// The defaults as commented TOML.
    pub fn default_toml() -> String {
        let body = toml::to_string(&StatsSettings::default()).unwrap_or_default().replacen(
            "[mcap]\n",
            "[mcap]\n# topic = \"/vehicle/speed\"    # unset: the only topic with a known speed message\n\
             # field = \"twist.linear.x\"    # unset: the message's natural speed\n",
            1,
        );
        format!(
            "# corridor stats settings (defaults). Pass with --config FILE; command-line flags override it.\n\
             # Unknown keys are errors. Chapter 3 values are the thesis defaults (§3.3).\n{body}"
        )
    }
}

/// Everything one `corridor stats` run needs (the library entry point [`run_stats`]).
#[derive(Debug, Clone)]
pub struct StatsConfig {
    /// Inputs: files, directories, globs (ignored with `merge`).
    pub inputs: Vec<String>,
    /// Stats directories (or `deceleration_stats.parquet` files) to merge instead of reading logs.
    pub merge: Vec<PathBuf>,
    /// Output directory.
    pub out: PathBuf,
    /// Settings.
    pub settings: StatsSettings,
    /// Also write `filtered.parquet`.
    pub emit_filtered: bool,
    /// Any rejected input is fatal (exit 2, nothing written).
    pub strict: bool,
    /// No progress bar or warnings on stderr.
    pub quiet: bool,
}

impl StatsConfig {
    /// A config with default settings.
    pub fn new(inputs: Vec<String>, out: impl Into<PathBuf>) -> Self {
        StatsConfig { inputs, merge: Vec::new(), out: out.into(), settings: StatsSettings::default(), emit_filtered: false, strict: false, quiet: true }
    }
}

/// Result of a run.
#[derive(Debug, Clone)]
pub struct StatsOutcome {
    /// 0 all inputs used, 3 some rejected, 2 strict failure.
    pub exit_code: i32,
    /// The manifest (also in `DIR/manifest.json` unless the run failed under `--strict`).
    pub manifest: Manifest,
    /// The merged statistics.
    pub table: StatsTable,
    /// Messages printed on stderr (rejections and warnings), `path: reason`.
    pub messages: Vec<String>,
}

/// The Parquet column flags of `corridor stats` and `corridor inspect`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ParquetColumnArgs {
    /// Speed column [default: speed_mps].
    #[arg(long)]
    pub speed_col: Option<String>,
    /// Speed unit [default: mps]; `stats` applies it to the MCAP field too.
    #[arg(long, value_enum)]
    pub speed_unit: Option<SpeedUnit>,
    /// Time column [default: ts_us]; Arrow timestamps and float seconds are detected from the type.
    #[arg(long)]
    pub time_col: Option<String>,
    /// Unit of an integer time column [default: us].
    #[arg(long, value_enum)]
    pub time_unit: Option<IntTimeUnit>,
    /// Vehicle column [default: vehicle_id]; absent: hive partition, else the file name.
    #[arg(long)]
    pub vehicle_col: Option<String>,
    /// Trip column [default: trip_id]; absent: a trip ends at a long time gap (`stats --trip-gap-s`).
    #[arg(long)]
    pub trip_col: Option<String>,
}

impl ParquetColumnArgs {
    /// Overrides the settings given on the command line.
    pub fn apply(&self, st: &mut ParquetSettings) {
        macro_rules! set {
            ($($f:ident),*) => {$(
                if let Some(v) = self.$f.clone() {
                    st.$f = v;
                }
            )*};
        }
        set!(speed_col, speed_unit, time_col, time_unit, vehicle_col, trip_col);
    }
}

/// `corridor stats` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "Outputs in DIR: decelerations.parquet, deceleration_stats.parquet, manifest.json, \
dmu.svg, sigma.svg (and filtered.parquet with --emit-filtered).\nExit codes: 0 all inputs used, 3 some \
rejected (see manifest.json), 2 usage or fatal error (any rejection with --strict).")]
pub struct Args {
    /// Fleet logs: Parquet or MCAP files (by extension), directory trees (hive partitions such as
    /// vehicle_id=…/date=… become columns) or glob patterns.
    #[arg(value_name = "INPUT", required_unless_present_any = ["print_default_config", "merge"])]
    pub inputs: Vec<String>,
    /// Output directory.
    #[arg(long, value_name = "DIR", required_unless_present = "print_default_config")]
    pub out: Option<PathBuf>,
    /// Merge earlier stats directories (their deceleration_stats.parquet) exactly instead of
    /// reading logs; refuses tables made with different chapter 3 settings.
    #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with = "inputs")]
    pub merge: Vec<PathBuf>,
    /// TOML settings file (see --print-default-config); flags override it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Print the default settings as TOML and exit.
    #[arg(long)]
    pub print_default_config: bool,
    #[command(flatten)]
    pub columns: ParquetColumnArgs,
    /// Without a trip column, a trip ends at a gap longer than this, s [default: 600].
    #[arg(long)]
    pub trip_gap_s: Option<f64>,
    /// MCAP topic holding the speed [default: the only topic with a known speed message].
    #[arg(long)]
    pub topic: Option<String>,
    /// MCAP field path, e.g. speed_mps or twist.linear.x [default: the message's natural speed].
    #[arg(long)]
    pub field: Option<String>,
    /// MCAP clock [default: log-time].
    #[arg(long, value_enum)]
    pub time_source: Option<TimeSource>,
    /// Low-pass cut-off, Hz [default: 1].
    #[arg(long)]
    pub cutoff_hz: Option<f64>,
    /// Butterworth order [default: 2].
    #[arg(long)]
    pub filter_order: Option<usize>,
    /// Speed bin width, km/h [default: 5].
    #[arg(long)]
    pub bin_width_kmh: Option<f64>,
    /// Speeds at or above this fall in the top bin, km/h [default: 90].
    #[arg(long)]
    pub top_kmh: Option<f64>,
    /// Fraction of the speed drop trimmed at each end [default: 0.1].
    #[arg(long)]
    pub trim_fraction: Option<f64>,
    /// Minimum bin1 − bin2 of a kept deceleration (2: a drop into the adjacent bin is not one) [default: 2].
    #[arg(long)]
    pub min_bin_gap: Option<u32>,
    /// Also write DIR/filtered.parquet (resampled and filtered speed of every used segment).
    #[arg(long)]
    pub emit_filtered: bool,
    /// Any rejected input is fatal: exit 2 and write nothing.
    #[arg(long)]
    pub strict: bool,
}

impl Args {
    /// Settings: defaults, then the config file, then the flags.
    pub fn settings(&self) -> anyhow::Result<StatsSettings> {
        let mut s = match &self.config {
            Some(p) => {
                let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read the config file", p.display()))?;
                toml::from_str::<StatsSettings>(&text).with_context(|| format!("{}: bad config file", p.display()))?
            }
            None => StatsSettings::default(),
        };
        let pq = &mut s.parquet;
        macro_rules! set {
            ($dst:expr, $src:expr) => {
                if let Some(v) = $src.clone() {
                    $dst = v;
                }
            };
        }
        self.columns.apply(pq);
        set!(s.mcap.speed_unit, self.columns.speed_unit);
        set!(pq.trip_gap_s, self.trip_gap_s);
        if self.topic.is_some() {
            s.mcap.topic = self.topic.clone();
        }
        if self.field.is_some() {
            s.mcap.field = self.field.clone();
        }
        set!(s.mcap.time_source, self.time_source);
        let c3 = &mut s.chapter3;
        set!(c3.filter.cutoff_hz, self.cutoff_hz);
        set!(c3.filter.order, self.filter_order);
        set!(c3.detect.bin_width_kmh, self.bin_width_kmh);
        set!(c3.detect.top_kmh, self.top_kmh);
        set!(c3.detect.trim_fraction, self.trim_fraction);
        set!(c3.detect.min_bin_gap, self.min_bin_gap);
        s.validate()?;
        Ok(s)
    }
}

/// Runs the command.
pub fn run(args: Args, g: &crate::cli::Global) -> anyhow::Result<i32> {
    if args.print_default_config {
        print!("{}", StatsSettings::default_toml());
        return Ok(0);
    }
    let settings = args.settings()?;
    let cfg = StatsConfig {
        inputs: args.inputs.clone(),
        merge: args.merge.clone(),
        out: args.out.clone().context("--out DIR is required")?,
        settings,
        emit_filtered: args.emit_filtered,
        strict: args.strict,
        quiet: g.quiet,
    };
    let outcome = run_stats(&cfg)?;
    if !g.quiet {
        let m = &outcome.manifest;
        eprintln!(
            "{} input(s) used, {} rejected; {} decelerations in {} bin pairs → {}",
            m.inputs_ok,
            m.inputs_rejected,
            outcome.table.total_count(),
            outcome.table.len(),
            cfg.out.display()
        );
    }
    Ok(outcome.exit_code)
}

/// What one input file gave.
struct FileResult {
    entry: InputEntry,
    decelerations: Vec<Deceleration>,
    table: StatsTable,
    filtered: Option<FilteredColumns>,
}

/// Columns of `filtered.parquet` for one file.
#[derive(Default)]
struct FilteredColumns {
    vehicle_id: Vec<String>,
    trip_id: Vec<String>,
    segment: Vec<u32>,
    ts_us: Vec<i64>,
    speed_mps: Vec<f64>,
    speed_filtered_mps: Vec<f64>,
    filtered: Vec<bool>,
}

fn format_name(f: InputFormat) -> &'static str {
    match f {
        InputFormat::Parquet => "parquet",
        InputFormat::Mcap => "mcap",
    }
}

/// Reads one file into traces: (traces, rows, rows with null time). `parallel_within_file`:
/// let polars decode the file's columns in parallel (worth it only when there are fewer files
/// in flight than threads).
fn read_traces(file: &InputFile, st: &StatsSettings, parallel_within_file: bool) -> crate::Result<(Vec<Trace>, u64, u64)> {
    match file.format {
        InputFormat::Parquet => {
            let r = read_parquet_traces_with(&file.path, &st.parquet, parallel_within_file)?;
            Ok((r.traces, r.rows, r.time_null))
        }
        InputFormat::Mcap => {
            let traces = crate::ingest::mcap::read_mcap(&file.path, &st.mcap.options())?;
            let n = traces.iter().map(|t| t.ts_us.len() as u64).sum();
            Ok((traces, n, 0))
        }
    }
}

/// The reason text of an ingest error (without the path, which the manifest entry carries).
fn reason_of(e: &crate::Error) -> String {
    match e {
        crate::Error::Rejected { reason, .. } => reason.clone(),
        crate::Error::Io { cause, .. } => format!("cannot read: {cause}"),
        crate::Error::Polars { cause, .. } => format!("cannot read: {cause}"),
        other => other.to_string(),
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned()).unwrap_or_else(|| "unknown panic".into())
}

/// Processes one input file; never fails — problems become a rejected entry.
fn process_file(file: &InputFile, st: &StatsSettings, emit_filtered: bool, parallel_within_file: bool) -> FileResult {
    let path = file.path.display().to_string();
    let mut entry = InputEntry {
        path: path.clone(),
        format: format_name(file.format).into(),
        status: InputStatus::Ok,
        reason: None,
        warnings: Vec::new(),
        counts: Counts::default(),
    };
    let empty = |mut entry: InputEntry, reason: String| {
        entry.status = InputStatus::Rejected;
        entry.reason = Some(reason);
        FileResult { entry, decelerations: Vec::new(), table: StatsTable::new(&st.chapter3.detect), filtered: None }
    };
    // A reader bug on a malformed file must not take the batch down with it.
    let read = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read_traces(file, st, parallel_within_file)));
    let (traces, rows, time_null) = match read {
        Ok(Ok(x)) => x,
        Ok(Err(e)) => return empty(entry, reason_of(&e)),
        Err(p) => return empty(entry, format!("reader failed (corrupt file?): {}", panic_text(&*p))),
    };
    if traces.is_empty() {
        let reason = if rows == 0 { "empty file: no rows".to_string() } else { format!("no usable rows: all {rows} rows have a null time") };
        entry.counts = Counts::new(rows, time_null, 0, 0, TraceCounts::default());
        return empty(entry, reason);
    }
    let results: Vec<crate::Result<crate::chapter3::TraceResult>> =
        traces.par_iter().map(|t| process_trace(t, &st.chapter3, emit_filtered)).collect();
    let mut detail = TraceCounts::default();
    let mut trips_unused = Vec::new();
    let mut decelerations = Vec::new();
    let mut table = StatsTable::new(&st.chapter3.detect);
    let mut filtered = emit_filtered.then(FilteredColumns::default);
    for (trace, r) in traces.iter().zip(results) {
        let r = match r {
            Ok(r) => r,
            Err(e) => return empty(entry, format!("trip {}/{}: {e}", trace.vehicle_id, trace.trip_id)),
        };
        detail += &r.counts;
        if let Some(reason) = r.counts.unusable_reason(&st.chapter3) {
            trips_unused.push(format!("{}/{}: {reason}", trace.vehicle_id, trace.trip_id));
        }
        for d in &r.decelerations {
            table.add(d);
        }
        decelerations.extend(r.decelerations);
        if let (Some(f), Some(segs)) = (filtered.as_mut(), r.filtered) {
            for (k, fs) in segs.into_iter().enumerate() {
                let seg = &fs.segment;
                let n = seg.len();
                f.vehicle_id.extend(std::iter::repeat_n(seg.vehicle_id.clone(), n));
                f.trip_id.extend(std::iter::repeat_n(seg.trip_id.clone(), n));
                f.segment.extend(std::iter::repeat_n(k as u32, n));
                f.ts_us.extend((0..n).map(|i| seg.ts_us(i)));
                f.speed_mps.extend_from_slice(&seg.speed_mps);
                f.speed_filtered_mps.extend_from_slice(&fs.speed_filtered_mps);
                f.filtered.extend(std::iter::repeat_n(fs.filtered, n));
            }
        }
    }
    entry.counts = Counts::new(rows, time_null, traces.len() as u64, trips_unused.len() as u64, detail);
    let c = &entry.counts;
    if trips_unused.len() == traces.len() {
        let reason = if traces.len() == 1 {
            let t = &traces[0];
            format!("trip {}/{} unusable: {}", t.vehicle_id, t.trip_id, detail.unusable_reason(&st.chapter3).unwrap_or_default())
        } else {
            format!("none of its {} trips is usable: {}", traces.len(), detail.unusable_reason(&st.chapter3).unwrap_or_default())
        };
        return empty(entry, reason);
    }
    // Problems that did not stop the file from being used.
    let w = &mut entry.warnings;
    if time_null > 0 {
        w.push(format!("{time_null} rows with a null time dropped"));
    }
    let seg = &c.detail.segment;
    if seg.invalid() > 0 {
        w.push(format!(
            "{} invalid samples dropped ({} NaN or null, {} negative, {} above {} m/s)",
            seg.invalid(),
            seg.invalid_non_finite,
            seg.invalid_negative,
            seg.invalid_too_fast,
            st.chapter3.segment.max_speed_mps
        ));
    }
    if seg.duplicates > 0 {
        w.push(format!("{} samples with a duplicated timestamp dropped (first kept)", seg.duplicates));
    }
    if seg.dropped_short + seg.dropped_irregular > 0 {
        w.push(format!(
            "{} segment(s) dropped: {} shorter than {} s, {} with timing too irregular to resample",
            seg.dropped_short + seg.dropped_irregular,
            seg.dropped_short,
            st.chapter3.segment.min_segment_s,
            seg.dropped_irregular
        ));
    }
    if seg.out_of_order > 0 {
        w.push(format!("{} samples out of time order (sorted)", seg.out_of_order));
    }
    // Unused trips are named (up to a limit, so a file of many fragments stays readable).
    const MAX_LISTED: usize = 20;
    for t in trips_unused.iter().take(MAX_LISTED) {
        w.push(format!("trip {t}"));
    }
    if trips_unused.len() > MAX_LISTED {
        w.push(format!("… and {} more unusable trips (counts.trips_unused)", trips_unused.len() - MAX_LISTED));
    }
    FileResult { entry, decelerations, table, filtered }
}

/// FNV-1a 64 (stable across platforms and releases, unlike `DefaultHasher`).
#[derive(Clone, Copy)]
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn hex(self) -> String {
        format!("fnv1a64:{:016x}", self.0)
    }
}

/// The input digest (module docs give the definition).
pub fn input_digest(files: &[PathBuf]) -> String {
    let mut h = Fnv::new();
    for p in files {
        h.write(p.to_string_lossy().as_bytes());
        h.write(&[0]);
        let md = std::fs::metadata(p).ok();
        let size = md.as_ref().map_or(0, |m| m.len());
        let mtime = md
            .and_then(|m| m.modified().ok())
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map_or(0i128, |d| d.as_nanos() as i128);
        h.write(&size.to_le_bytes());
        h.write(&mtime.to_le_bytes());
    }
    h.hex()
}

fn metadata(settings_json: &str, table: &schemas::Table, digest: &str) -> BTreeMap<String, String> {
    BTreeMap::from([
        (schemas::META_SETTINGS.to_string(), settings_json.to_string()),
        (schemas::META_SCHEMA.to_string(), format!("{}/{}", table.name, table.version)),
        (schemas::META_TOOL_VERSION.to_string(), env!("CARGO_PKG_VERSION").to_string()),
        (schemas::META_INPUT_DIGEST.to_string(), digest.to_string()),
    ])
}

/// The `deceleration_stats` table as a DataFrame (sorted by bin1, bin2).
pub fn stats_frame(table: &StatsTable) -> PolarsResult<DataFrame> {
    let w = table.bin_width_kmh;
    let rows: Vec<((u32, u32), BinStats)> = table.iter().map(|(k, s)| (k, *s)).collect();
    let lo = |b: u32| b as f64 * w;
    let hi = |b: u32| (b + 1) as f64 * w;
    df!(
        "bin1" => rows.iter().map(|r| r.0.0).collect::<Vec<u32>>(),
        "bin2" => rows.iter().map(|r| r.0.1).collect::<Vec<u32>>(),
        "v1_lo_kmh" => rows.iter().map(|r| lo(r.0.0)).collect::<Vec<f64>>(),
        "v1_hi_kmh" => rows.iter().map(|r| hi(r.0.0)).collect::<Vec<f64>>(),
        "v2_lo_kmh" => rows.iter().map(|r| lo(r.0.1)).collect::<Vec<f64>>(),
        "v2_hi_kmh" => rows.iter().map(|r| hi(r.0.1)).collect::<Vec<f64>>(),
        "count" => rows.iter().map(|r| r.1.count).collect::<Vec<u64>>(),
        "dmu_mps2" => rows.iter().map(|r| r.1.dmu_mps2()).collect::<Vec<f64>>(),
        "sigma_mps2" => rows.iter().map(|r| r.1.sigma_mps2()).collect::<Vec<f64>>(),
        "m2_m2ps4" => rows.iter().map(|r| r.1.m2).collect::<Vec<f64>>(),
        "min_rate_mps2" => rows.iter().map(|r| r.1.min).collect::<Vec<f64>>(),
        "max_rate_mps2" => rows.iter().map(|r| r.1.max).collect::<Vec<f64>>(),
        "is_stop" => rows.iter().map(|r| r.0.1 == 0).collect::<Vec<bool>>()
    )
}

fn decelerations_frame(rows: &[(Deceleration, &str)]) -> PolarsResult<DataFrame> {
    df!(
        "vehicle_id" => rows.iter().map(|r| r.0.vehicle_id.as_str()).collect::<Vec<&str>>(),
        "trip_id" => rows.iter().map(|r| r.0.trip_id.as_str()).collect::<Vec<&str>>(),
        "t_start_us" => rows.iter().map(|r| r.0.t_start_us).collect::<Vec<i64>>(),
        "t_end_us" => rows.iter().map(|r| r.0.t_end_us).collect::<Vec<i64>>(),
        "t_trim_start_us" => rows.iter().map(|r| r.0.t_trim_start_us).collect::<Vec<i64>>(),
        "t_trim_end_us" => rows.iter().map(|r| r.0.t_trim_end_us).collect::<Vec<i64>>(),
        "v1_mps" => rows.iter().map(|r| r.0.v1_mps).collect::<Vec<f64>>(),
        "v2_mps" => rows.iter().map(|r| r.0.v2_mps).collect::<Vec<f64>>(),
        "rate_mps2" => rows.iter().map(|r| r.0.rate_mps2).collect::<Vec<f64>>(),
        "bin1" => rows.iter().map(|r| r.0.bin1).collect::<Vec<u32>>(),
        "bin2" => rows.iter().map(|r| r.0.bin2).collect::<Vec<u32>>(),
        "is_stop" => rows.iter().map(|r| r.0.is_stop).collect::<Vec<bool>>(),
        "source_file" => rows.iter().map(|r| r.1).collect::<Vec<&str>>()
    )
}

fn filtered_frame(f: FilteredColumns) -> PolarsResult<DataFrame> {
    df!(
        "vehicle_id" => f.vehicle_id,
        "trip_id" => f.trip_id,
        "segment" => f.segment,
        "ts_us" => f.ts_us,
        "speed_mps" => f.speed_mps,
        "speed_filtered_mps" => f.speed_filtered_mps,
        "filtered" => f.filtered
    )
}

/// `filtered.parquet` written batch by batch into a temp file, renamed into place on commit.
struct FilteredSink {
    tmp: PathBuf,
    path: PathBuf,
    writer: polars::io::parquet::write::BatchedWriter<std::fs::File>,
}

impl FilteredSink {
    fn create(path: &Path, md: &BTreeMap<String, String>) -> anyhow::Result<Self> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
        }
        let tmp = path.with_file_name(format!("filtered.parquet.{}.tmp", std::process::id()));
        let f = std::fs::File::create(&tmp).with_context(|| format!("{}: cannot create", tmp.display()))?;
        let kv = KeyValueMetadata::from_static(md.iter().map(|(k, v)| (k.clone(), v.clone())).collect());
        let schema = filtered_frame(FilteredColumns::default())?.schema().as_ref().clone();
        let writer = ParquetWriter::new(f)
            .with_compression(ParquetCompression::Zstd(None))
            .with_key_value_metadata(Some(kv))
            .batched(&schema)
            .map_err(|e| anyhow::anyhow!("{}: cannot start the Parquet writer: {e}", tmp.display()))?;
        Ok(FilteredSink { tmp, path: path.to_path_buf(), writer })
    }

    fn write(&mut self, f: FilteredColumns) -> anyhow::Result<()> {
        let df = filtered_frame(f)?;
        if df.height() > 0 {
            self.writer.write_batch(&df).map_err(|e| anyhow::anyhow!("{}: write failed: {e}", self.tmp.display()))?;
        }
        Ok(())
    }

    fn commit(self) -> anyhow::Result<()> {
        let r = self.writer.finish();
        drop(self.writer);
        if let Err(e) = r {
            let _ = std::fs::remove_file(&self.tmp);
            bail!("{}: {e}", self.path.display());
        }
        std::fs::rename(&self.tmp, &self.path).with_context(|| format!("{}: cannot rename into place", self.path.display()))
    }

    fn abort(self) {
        drop(self.writer);
        let _ = std::fs::remove_file(&self.tmp);
    }
}

/// The dµ and Σ heat maps (thesis figs. 3.3 and 3.4) over start speed (x) and end speed (y).
pub fn heat_maps(table: &StatsTable) -> (HeatMap, HeatMap) {
    let w = table.bin_width_kmh;
    let n = (table.top_kmh / w).round() as usize;
    let edges: Vec<f64> = (0..=n).map(|k| k as f64 * w).collect();
    let mut dmu = vec![vec![f64::NAN; n]; n];
    let mut sigma = vec![vec![f64::NAN; n]; n];
    for ((b1, b2), s) in table.iter() {
        let (ix, iy) = (b1 as usize, b2 as usize);
        if ix < n && iy < n {
            dmu[iy][ix] = s.dmu_mps2();
            sigma[iy][ix] = s.sigma_mps2();
        }
    }
    let total = table.total_count();
    let mk = |title: String, values| HeatMap {
        title,
        x_label: "start speed v1 (km/h)".into(),
        y_label: "end speed v2 (km/h)".into(),
        x_edges: edges.clone(),
        y_edges: edges.clone(),
        values,
        unit: "m/s²".into(),
    };
    (
        mk(format!("Mean deceleration dµ(v1, v2), {total} decelerations (thesis fig. 3.3)"), dmu),
        mk(format!("Standard deviation Σ(v1, v2) of the deceleration (thesis fig. 3.4)"), sigma),
    )
}

fn write_stats_outputs(out: &Path, table: &StatsTable, settings_json: &str, digest: &str, outputs: &mut Vec<String>) -> anyhow::Result<()> {
    let mut df = stats_frame(table).map_err(|e| anyhow::anyhow!("building deceleration_stats: {e}"))?;
    crate::io::write_parquet(&out.join("deceleration_stats.parquet"), &mut df, &metadata(settings_json, &schemas::DECELERATION_STATS, digest))?;
    outputs.push("deceleration_stats.parquet".into());
    let (dmu, sigma) = heat_maps(table);
    crate::io::write_text(&out.join("dmu.svg"), &dmu.to_svg())?;
    crate::io::write_text(&out.join("sigma.svg"), &sigma.to_svg())?;
    outputs.push("dmu.svg".into());
    outputs.push("sigma.svg".into());
    Ok(())
}

fn progress(n: usize, quiet: bool, msg: &'static str) -> indicatif::ProgressBar {
    if quiet {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::with_draw_target(Some(n as u64), indicatif::ProgressDrawTarget::stderr());
    if let Ok(style) = indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} files, {elapsed_precise} (eta {eta})") {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(msg);
    pb
}

/// Runs `corridor stats` (or `--merge`) as configured. `Err` for usage and fatal errors (exit 2);
/// rejected inputs are part of the outcome.
pub fn run_stats(cfg: &StatsConfig) -> anyhow::Result<StatsOutcome> {
    cfg.settings.validate()?;
    if !cfg.merge.is_empty() {
        return run_merge(cfg);
    }
    let mut files = discover_inputs(&cfg.inputs)?;
    // Never read our own outputs back (`corridor stats logs --out logs/stats`, run twice).
    if let Ok(out) = cfg.out.canonicalize() {
        files.retain(|f| f.path.canonicalize().map_or(true, |p| !p.starts_with(&out)));
        if files.is_empty() {
            bail!("no input left after excluding the output directory {}", cfg.out.display());
        }
    }
    let settings_json = serde_json::to_string(&cfg.settings)?;
    let digest = input_digest(&files.iter().map(|f| f.path.clone()).collect::<Vec<_>>());
    let pb = progress(files.len(), cfg.quiet, "stats");
    let out_existed = cfg.out.exists();
    // filtered.parquet is streamed file by file (one row group per input) into a temp file, so
    // --emit-filtered does not hold the fleet's samples in memory either.
    let mut sink = if cfg.emit_filtered {
        Some(FilteredSink::create(&cfg.out.join("filtered.parquet"), &metadata(&settings_json, &schemas::FILTERED, &digest))?)
    } else {
        None
    };
    let mut table = StatsTable::new(&cfg.settings.chapter3.detect);
    let mut totals = Counts::default();
    let mut messages = Vec::new();
    let mut entries = Vec::new();
    let mut decel_rows = Vec::new();
    // Files in groups of a few per worker: results (and filtered samples) of one group at a time.
    let group = 2 * rayon::current_num_threads().max(1);
    for chunk in files.chunks(group) {
        // Parallel over files; inside a file only when there are fewer files than threads.
        let parallel_within_file = chunk.len() < rayon::current_num_threads();
        let results: Vec<FileResult> = chunk
            .par_iter()
            .map(|f| {
                let r = process_file(f, &cfg.settings, cfg.emit_filtered, parallel_within_file);
                pb.inc(1);
                r
            })
            .collect();
        for r in results {
            totals.add(&r.entry.counts);
            if let Some(reason) = &r.entry.reason {
                messages.push(format!("rejected: {}: {reason}", r.entry.path));
            }
            for w in &r.entry.warnings {
                messages.push(format!("warning: {}: {w}", r.entry.path));
            }
            if r.entry.status == InputStatus::Ok {
                table.merge(&r.table)?;
                if let (Some(s), Some(f)) = (sink.as_mut(), r.filtered) {
                    s.write(f)?;
                }
            }
            decel_rows.push((r.decelerations, r.entry.path.clone()));
            entries.push(r.entry);
        }
    }
    pb.finish_and_clear();
    for m in &messages {
        if !cfg.quiet || m.starts_with("rejected") {
            eprintln!("{m}");
        }
    }
    let rejected = entries.iter().filter(|e| e.status == InputStatus::Rejected).count() as u64;
    let mut manifest = Manifest {
        schema: MANIFEST_SCHEMA.into(),
        corridor_version: env!("CARGO_PKG_VERSION").into(),
        settings: serde_json::to_value(&cfg.settings)?,
        input_digest: digest.clone(),
        merged_from: Vec::new(),
        inputs_ok: entries.len() as u64 - rejected,
        inputs_rejected: rejected,
        inputs: entries,
        totals,
        outputs: Vec::new(),
    };
    if cfg.strict && rejected > 0 {
        if let Some(s) = sink {
            s.abort();
        }
        if !out_existed {
            let _ = std::fs::remove_dir(&cfg.out);
        }
        eprintln!("error: --strict: {rejected} input(s) rejected; nothing written");
        return Ok(StatsOutcome { exit_code: 2, manifest, table, messages });
    }
    let out = &cfg.out;
    let rows: Vec<(Deceleration, &str)> =
        decel_rows.iter().flat_map(|(ds, p)| ds.iter().map(move |d| (d.clone(), p.as_str()))).collect();
    let mut df = decelerations_frame(&rows).map_err(|e| anyhow::anyhow!("building decelerations: {e}"))?;
    crate::io::write_parquet(&out.join("decelerations.parquet"), &mut df, &metadata(&settings_json, &schemas::DECELERATIONS, &digest))?;
    manifest.outputs.push("decelerations.parquet".into());
    write_stats_outputs(out, &table, &settings_json, &digest, &mut manifest.outputs)?;
    if let Some(s) = sink {
        s.commit()?;
        manifest.outputs.push("filtered.parquet".into());
    }
    manifest.outputs.push("manifest.json".into());
    crate::io::write_json(&out.join("manifest.json"), &manifest)?;
    let exit_code = if rejected > 0 { 3 } else { 0 };
    Ok(StatsOutcome { exit_code, manifest, table, messages })
}

/// `--merge`: combines stored tables exactly (Chan's formula) after checking that every table
/// was made with the same chapter 3 settings.
fn run_merge(cfg: &StatsConfig) -> anyhow::Result<StatsOutcome> {
    let mut stored = Vec::new();
    for p in &cfg.merge {
        stored.push((p, read_stats(p)?));
    }
    let Some((first_path, first)) = stored.first() else { bail!("--merge needs at least one directory") };
    let c3 = first.settings["chapter3"].clone();
    for (p, s) in &stored[1..] {
        if s.settings["chapter3"] != c3 {
            bail!(
                "cannot merge {} with {}: they were computed with different chapter 3 settings\n  {}: {}\n  {}: {}",
                p.display(),
                first_path.display(),
                first_path.display(),
                c3,
                p.display(),
                s.settings["chapter3"]
            );
        }
    }
    let mut table = first.table.clone();
    let mut h = Fnv::new();
    for (_, s) in &stored {
        h.write(s.digest.as_bytes());
        h.write(&[0]);
    }
    for (_, s) in &stored[1..] {
        table.merge(&s.table)?;
    }
    let digest = h.hex();
    let settings = serde_json::json!({ "chapter3": c3 });
    let settings_json = settings.to_string();
    let mut manifest = Manifest {
        schema: MANIFEST_SCHEMA.into(),
        corridor_version: env!("CARGO_PKG_VERSION").into(),
        settings,
        input_digest: digest.clone(),
        merged_from: cfg.merge.iter().map(|p| p.display().to_string()).collect(),
        inputs: Vec::new(),
        totals: Counts::default(),
        inputs_ok: stored.len() as u64,
        inputs_rejected: 0,
        outputs: Vec::new(),
    };
    write_stats_outputs(&cfg.out, &table, &settings_json, &digest, &mut manifest.outputs)?;
    manifest.outputs.push("manifest.json".into());
    crate::io::write_json(&cfg.out.join("manifest.json"), &manifest)?;
    Ok(StatsOutcome { exit_code: 0, manifest, table, messages: Vec::new() })
}
