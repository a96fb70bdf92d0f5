//! Parquet fleet logs → speed [`Trace`]s, one per (vehicle_id, trip_id).
//!
//! Sits at the very start of the chapter 3 flow (thesis §3.3): fleet log files in, raw speed
//! traces out; segmentation, resampling and filtering follow in [`crate::segment`] and
//! [`crate::filter`]. Input table: `fleet_log` (see `schemas/TABLES.md`), with every column
//! name and unit a setting ([`ParquetSettings`]):
//!
//! - speed: Float32 or Float64, in m/s or km/h (`speed_unit`);
//! - time: Int64 (or another integer type) in s/ms/µs/ns (`time_unit`), an Arrow Timestamp of
//!   any unit (detected from the type), or Float32/Float64 seconds (detected from the type);
//! - vehicle: a string (or integer) column, else the hive partition `vehicle_id=…` of the
//!   path, else the file stem;
//! - trip: a string (or integer) column, else the hive partition `trip_id=…`; when there is
//!   neither, a vehicle's samples are split into trips at time gaps longer than `trip_gap_s`
//!   (default 600 s), with trip ids `auto-<first ts_us>`.
//!
//! One file is read at a time, only the needed columns; memory is bounded by the largest file.
//! The common layout — one trip per file, no null times — moves the columns into the trace
//! without copying row by row; otherwise rows are grouped by runs of equal (vehicle, trip).
//! Samples stay in input order inside a trace: the segment stage sorts them, drops NaN,
//! negative and too-fast speeds and duplicated timestamps, and counts each. A null speed is
//! handed on as NaN (so it is counted there); a row with a null time cannot be placed and is
//! dropped here, counted in [`ParquetRead::time_null`].

use super::Trace;
use crate::{Error, Result};
use polars::prelude::*;
use std::collections::HashMap;
use std::fs::File;
use std::path::Path;

/// Unit of a speed column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SpeedUnit {
    /// Metres per second.
    #[default]
    Mps,
    /// Kilometres per hour.
    Kmh,
}

impl SpeedUnit {
    /// Factor from this unit to m/s.
    pub fn to_mps(self) -> f64 {
        match self {
            SpeedUnit::Mps => 1.0,
            SpeedUnit::Kmh => 1.0 / 3.6,
        }
    }
}

/// Unit of an integer time column (Arrow Timestamps carry their own unit; floats are seconds).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IntTimeUnit {
    /// Seconds.
    S,
    /// Milliseconds.
    Ms,
    /// Microseconds.
    #[default]
    Us,
    /// Nanoseconds.
    Ns,
}

impl IntTimeUnit {
    /// Name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            IntTimeUnit::S => "s",
            IntTimeUnit::Ms => "ms",
            IntTimeUnit::Us => "us",
            IntTimeUnit::Ns => "ns",
        }
    }

    /// Converts a count in this unit to µs (ns are floored to the µs).
    pub fn to_us(self, v: i64) -> i64 {
        match self {
            IntTimeUnit::S => v.saturating_mul(1_000_000),
            IntTimeUnit::Ms => v.saturating_mul(1_000),
            IntTimeUnit::Us => v,
            IntTimeUnit::Ns => v.div_euclid(1_000),
        }
    }
}

/// How to read a Parquet fleet log. Defaults are the `fleet_log` table of `corridor-schemas`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ParquetSettings {
    /// Speed column (Float32 or Float64). Default `speed_mps`.
    pub speed_col: String,
    /// Unit of the speed column. Default `mps`.
    pub speed_unit: SpeedUnit,
    /// Time column. Default `ts_us`.
    pub time_col: String,
    /// Unit of an integer time column. Default `us`.
    pub time_unit: IntTimeUnit,
    /// Vehicle column; absent: hive partition `vehicle_id=…`, else the file stem. Default `vehicle_id`.
    pub vehicle_col: String,
    /// Trip column; absent: trips are split at gaps longer than `trip_gap_s`. Default `trip_id`.
    pub trip_col: String,
    /// Without a trip column, a trip ends at a gap longer than this, s. Default 600 (10 min).
    pub trip_gap_s: f64,
}

impl Default for ParquetSettings {
    fn default() -> Self {
        ParquetSettings {
            speed_col: "speed_mps".into(),
            speed_unit: SpeedUnit::Mps,
            time_col: "ts_us".into(),
            time_unit: IntTimeUnit::Us,
            vehicle_col: "vehicle_id".into(),
            trip_col: "trip_id".into(),
            trip_gap_s: 600.0,
        }
    }
}

impl ParquetSettings {
    /// Checks the settings (positive gap and speed limit, non-empty column names).
    pub fn validate(&self) -> Result<()> {
        for (flag, v) in [("speed_col", &self.speed_col), ("time_col", &self.time_col), ("vehicle_col", &self.vehicle_col), ("trip_col", &self.trip_col)] {
            if v.is_empty() {
                return Err(Error::Usage(format!("setting `{flag}` must not be empty")));
            }
        }
        if !(self.trip_gap_s > 0.0 && self.trip_gap_s.is_finite()) {
            return Err(Error::Usage(format!("setting `trip_gap_s` must be positive, got {}", self.trip_gap_s)));
        }
        Ok(())
    }
}

/// What one Parquet file yielded.
#[derive(Debug, Clone, Default)]
pub struct ParquetRead {
    /// Traces in order of first appearance.
    pub traces: Vec<Trace>,
    /// Rows in the file.
    pub rows: u64,
    /// Rows dropped because their time was null.
    pub time_null: u64,
    /// Whether trips came from gap splitting (no trip column).
    pub trips_from_gaps: bool,
}

fn reject(path: &Path, reason: impl Into<String>) -> Error {
    Error::Rejected { path: path.to_path_buf(), reason: reason.into() }
}

/// A polars type name for messages.
fn type_name(dt: &DataType) -> String {
    format!("{dt}")
}

/// Reads a column of labels as strings (strings, categoricals and integers accepted).
fn labels(path: &Path, df: &DataFrame, name: &str) -> Result<StringChunked> {
    let c = df.column(name).map_err(|e| Error::polars(path, e))?;
    let s = c.as_materialized_series();
    let ok = matches!(s.dtype(), DataType::String | DataType::Categorical(..) | DataType::Enum(..)) || s.dtype().is_integer();
    if !ok {
        return Err(reject(path, format!("column `{name}` has type {}, expected a string or integer", type_name(s.dtype()))));
    }
    let s = s.cast(&DataType::String).map_err(|e| Error::polars(path, e))?;
    Ok(s.str().map_err(|e| Error::polars(path, e))?.clone())
}

/// Whether every value of `ca` is the same non-null string. Per chunk, bit-equal 16-byte views
/// are equal strings (the Parquet reader gives every row of a dictionary value the same view),
/// so the common single-trip file is checked without touching the string bytes; otherwise the
/// strings are compared.
fn is_constant(ca: &StringChunked) -> bool {
    if ca.is_empty() || ca.null_count() > 0 {
        return false;
    }
    let Some(first) = ca.get(0) else { return false };
    ca.downcast_iter().all(|arr| {
        let views = arr.views();
        let Some(v0) = views.first() else { return true };
        arr.value(0) == first && (views.iter().all(|v| v == v0) || arr.values_iter().all(|x| x == first))
    })
}

/// Marks a null time in [`times_us`].
const NULL_TIME: i64 = i64::MIN;

/// Reads the time column as µs ([`NULL_TIME`] for nulls).
fn times_us(path: &Path, df: &DataFrame, name: &str, unit: IntTimeUnit) -> Result<Vec<i64>> {
    let c = df.column(name).map_err(|e| Error::polars(path, e))?;
    let s = c.as_materialized_series();
    let err = |e| Error::polars(path, e);
    match s.dtype().clone() {
        DataType::Datetime(tu, _) => {
            let phys = s.cast(&DataType::Int64).map_err(err)?;
            let ca = phys.i64().map_err(err)?;
            let f = |v: i64| match tu {
                TimeUnit::Nanoseconds => v.div_euclid(1_000),
                TimeUnit::Microseconds => v,
                TimeUnit::Milliseconds => v.saturating_mul(1_000),
            };
            Ok(ca.iter().map(|v| v.map_or(NULL_TIME, f)).collect())
        }
        DataType::Float32 | DataType::Float64 => {
            let f = s.cast(&DataType::Float64).map_err(err)?;
            let ca = f.f64().map_err(err)?;
            Ok(ca.iter().map(|v| v.filter(|x| x.is_finite()).map_or(NULL_TIME, |x| (x * 1e6).round() as i64)).collect())
        }
        dt if dt.is_integer() => {
            let i = s.cast(&DataType::Int64).map_err(err)?;
            let ca = i.i64().map_err(err)?;
            if ca.null_count() == 0 && unit == IntTimeUnit::Us {
                if let Ok(sl) = ca.cont_slice() {
                    return Ok(sl.to_vec());
                }
            }
            Ok(ca.iter().map(|v| v.map_or(NULL_TIME, |x| unit.to_us(x))).collect())
        }
        dt => Err(reject(path, format!("column `{name}` has type {}, expected an integer (read as {}), a timestamp or float seconds", type_name(&dt), unit.name()))),
    }
}

/// Reads the speed column as m/s (NaN for nulls, so the segment stage counts them).
fn speeds_mps(path: &Path, df: &DataFrame, name: &str, unit: SpeedUnit) -> Result<Vec<f64>> {
    let c = df.column(name).map_err(|e| Error::polars(path, e))?;
    let s = c.as_materialized_series();
    if !matches!(s.dtype(), DataType::Float32 | DataType::Float64) {
        return Err(reject(path, format!("column `{name}` has type {}, expected Float32 or Float64", type_name(s.dtype()))));
    }
    let f = s.cast(&DataType::Float64).map_err(|e| Error::polars(path, e))?;
    let ca = f.f64().map_err(|e| Error::polars(path, e))?;
    let k = unit.to_mps();
    if ca.null_count() == 0 && k == 1.0 {
        if let Ok(sl) = ca.cont_slice() {
            return Ok(sl.to_vec());
        }
    }
    Ok(ca.iter().map(|v| v.map_or(f64::NAN, |x| x * k)).collect())
}

/// Hive partition `key=value` pairs in the directories of `path` (outermost first).
pub fn hive_partitions(path: &Path) -> Vec<(String, String)> {
    let Some(parent) = path.parent() else { return Vec::new() };
    parent
        .components()
        .filter_map(|c| {
            let s = c.as_os_str().to_str()?;
            let (k, v) = s.split_once('=')?;
            (!k.is_empty() && !v.is_empty()).then(|| (k.to_owned(), v.to_owned()))
        })
        .collect()
}

/// Column names and types of a Parquet file (for messages and `corridor inspect`).
pub fn parquet_columns(path: &Path) -> Result<Vec<(String, DataType)>> {
    let f = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = ParquetReader::new(f);
    let schema = reader.schema().map_err(|e| reject(path, format!("not a readable Parquet file: {e}")))?;
    Ok(schema.iter().map(|(name, field)| (name.to_string(), DataType::from_arrow_field(field))).collect())
}

/// Reads one Parquet fleet log into traces, decoding its columns and row groups in parallel on
/// polars' pool. Errors are [`Error::Rejected`] (named file and reason: unreadable, missing or
/// mistyped column, empty) or I/O errors.
pub fn read_parquet_traces(path: &Path, st: &ParquetSettings) -> Result<ParquetRead> {
    read_parquet_traces_with(path, st, true)
}

/// [`read_parquet_traces`] with the choice of parallelism inside the file. When files are
/// already read in parallel (one per rayon worker), `parallel_within_file = false` is faster:
/// polars' own column/row-group parallelism on top of it nearly doubled the ingest time of a
/// 100-file fleet on 2 cores (1.45 s against 0.75–0.96 s, BENCHMARKS.md).
pub fn read_parquet_traces_with(path: &Path, st: &ParquetSettings, parallel_within_file: bool) -> Result<ParquetRead> {
    let f = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = ParquetReader::new(f);
    let schema = reader.schema().map_err(|e| reject(path, format!("not a readable Parquet file (truncated or corrupt?): {e}")))?;
    let names: Vec<String> = schema.iter_names().map(|n| n.to_string()).collect();
    let has = |n: &str| names.iter().any(|x| x == n);
    let partitions = hive_partitions(path);
    let part = |k: &str| partitions.iter().rev().find(|(pk, _)| pk == k).map(|(_, v)| v.clone());
    for (what, col) in [("speed", &st.speed_col), ("time", &st.time_col)] {
        if !has(col) {
            return Err(reject(path, format!("missing {what} column `{col}`; the file has columns: {}", names.join(", "))));
        }
    }
    let vehicle_in_file = has(&st.vehicle_col);
    let trip_in_file = has(&st.trip_col);
    let mut cols = vec![st.speed_col.clone(), st.time_col.clone()];
    if vehicle_in_file {
        cols.push(st.vehicle_col.clone());
    }
    if trip_in_file {
        cols.push(st.trip_col.clone());
    }
    let strategy = if parallel_within_file { ParallelStrategy::Auto } else { ParallelStrategy::None };
    let df = reader
        .with_columns(Some(cols))
        .read_parallel(strategy)
        .finish()
        .map_err(|e| reject(path, format!("cannot read the data (truncated or corrupt?): {e}")))?;
    let rows = df.height();
    if rows == 0 {
        return Err(reject(path, "empty file: no rows"));
    }
    let speed = speeds_mps(path, &df, &st.speed_col, st.speed_unit)?;
    let time = times_us(path, &df, &st.time_col, st.time_unit)?;
    let vehicles = if vehicle_in_file { Some(labels(path, &df, &st.vehicle_col)?) } else { None };
    let trips = if trip_in_file { Some(labels(path, &df, &st.trip_col)?) } else { None };
    let default_vehicle = part(&st.vehicle_col)
        .or_else(|| path.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_default();
    let default_trip = part(&st.trip_col);

    let null_times = time.iter().filter(|&&t| t == NULL_TIME).count();
    let constant = |c: &Option<StringChunked>| c.as_ref().is_none_or(is_constant);
    let trip_known = trips.is_some() || default_trip.is_some();
    if null_times == 0 && trip_known && constant(&vehicles) && constant(&trips) {
        // Fast path, the common layout: one trip per file, no null time — move the columns.
        let vehicle_id = vehicles.as_ref().and_then(|c| c.get(0)).map_or_else(|| default_vehicle.clone(), str::to_owned);
        let trip_id = trips.as_ref().and_then(|c| c.get(0)).map(str::to_owned).or(default_trip).unwrap_or_default();
        let traces = vec![Trace { vehicle_id, trip_id, ts_us: time, speed_mps: speed }];
        return Ok(ParquetRead { traces, rows: rows as u64, time_null: 0, trips_from_gaps: false });
    }
    let mut time_null = 0u64;
    let veh_col: Option<Vec<Option<&str>>> = vehicles.as_ref().map(|c| c.iter().collect());
    let trip_col: Option<Vec<Option<&str>>> = trips.as_ref().map(|c| c.iter().collect());
    // (vehicle, trip or None) → index into `groups`, in order of first appearance. Rows of one
    // trip usually come in runs, so the last key is checked before hashing.
    let mut index: HashMap<(String, Option<String>), usize> = HashMap::new();
    let mut groups: Vec<((String, Option<String>), Vec<i64>, Vec<f64>)> = Vec::new();
    let mut last: Option<(Option<&str>, Option<&str>, usize)> = None;
    for i in 0..rows {
        let t = time[i];
        if t == NULL_TIME {
            time_null += 1;
            continue;
        }
        let v = speed[i];
        let veh = veh_col.as_ref().and_then(|c| c[i]);
        let trip = trip_col.as_ref().and_then(|c| c[i]);
        let g = match last {
            Some((lv, lt, g)) if lv == veh && lt == trip => g,
            _ => {
                let key = (
                    veh.map_or_else(|| default_vehicle.clone(), str::to_owned),
                    trip.map(str::to_owned).or_else(|| default_trip.clone()),
                );
                let g = *index.entry(key.clone()).or_insert_with(|| {
                    groups.push((key, Vec::new(), Vec::new()));
                    groups.len() - 1
                });
                last = Some((veh, trip, g));
                g
            }
        };
        groups[g].1.push(t);
        groups[g].2.push(v);
    }
    let trips_from_gaps = trips.is_none() && default_trip.is_none();
    let gap_us = (st.trip_gap_s * 1e6).round() as i64;
    let mut traces = Vec::new();
    for ((vehicle_id, trip), ts, vs) in groups {
        match trip {
            Some(trip_id) => traces.push(Trace { vehicle_id, trip_id, ts_us: ts, speed_mps: vs }),
            None => traces.extend(split_by_gap(&vehicle_id, ts, vs, gap_us)),
        }
    }
    Ok(ParquetRead { traces, rows: rows as u64, time_null, trips_from_gaps })
}

/// Splits one vehicle's samples into trips at time gaps longer than `gap_us`. A trip is a
/// maximal time interval whose sorted samples have no gap > `gap_us`; samples keep their input
/// order inside their trip. Trip ids are `auto-<first ts_us>` (unique per vehicle).
pub fn split_by_gap(vehicle_id: &str, ts: Vec<i64>, vs: Vec<f64>, gap_us: i64) -> Vec<Trace> {
    let mut sorted = ts.clone();
    sorted.sort_unstable();
    // Start times of the trips.
    let mut starts = Vec::new();
    for (k, &t) in sorted.iter().enumerate() {
        if k == 0 || t - sorted[k - 1] > gap_us {
            starts.push(t);
        }
    }
    let mut traces: Vec<Trace> = starts
        .iter()
        .map(|s| Trace { vehicle_id: vehicle_id.to_owned(), trip_id: format!("auto-{s}"), ts_us: Vec::new(), speed_mps: Vec::new() })
        .collect();
    for (t, v) in ts.into_iter().zip(vs) {
        // The trip whose start is the last start ≤ t.
        let k = starts.partition_point(|&s| s <= t) - 1;
        traces[k].ts_us.push(t);
        traces[k].speed_mps.push(v);
    }
    traces
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gap_split_keeps_input_order_and_splits_at_long_gaps() {
        let s = 1_000_000;
        // Two trips, 11 min apart; one sample out of order inside the first.
        let ts = vec![0, 2 * s, s, 3 * s, 663 * s, 664 * s];
        let vs = vec![0.0, 2.0, 1.0, 3.0, 4.0, 5.0];
        let tr = split_by_gap("v", ts, vs, 600 * s);
        assert_eq!(tr.len(), 2);
        assert_eq!(tr[0].ts_us, vec![0, 2 * s, s, 3 * s]);
        assert_eq!(tr[0].speed_mps, vec![0.0, 2.0, 1.0, 3.0]);
        assert_eq!(tr[1].trip_id, format!("auto-{}", 663 * s));
        assert_eq!(tr[1].speed_mps, vec![4.0, 5.0]);
    }

    #[test]
    fn gap_of_exactly_the_limit_does_not_split() {
        let tr = split_by_gap("v", vec![0, 600_000_000], vec![1.0, 1.0], 600_000_000);
        assert_eq!(tr.len(), 1);
    }

    #[test]
    fn hive_partitions_from_path() {
        let p = Path::new("/data/fleet/vehicle_id=truck-7/date=2024-01-02/part-0.parquet");
        assert_eq!(hive_partitions(p), vec![("vehicle_id".into(), "truck-7".into()), ("date".into(), "2024-01-02".into())]);
    }

    #[test]
    fn time_units() {
        assert_eq!(IntTimeUnit::S.to_us(2), 2_000_000);
        assert_eq!(IntTimeUnit::Ms.to_us(2), 2_000);
        assert_eq!(IntTimeUnit::Ns.to_us(2_999), 2);
        assert_eq!(IntTimeUnit::Ns.to_us(-1), -1);
    }

    fn write(name: &str, df: &mut DataFrame) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("corridor-pq-{}", std::process::id()));
        let p = d.join(name);
        crate::io::write_parquet(&p, df, &Default::default()).unwrap();
        p
    }

    #[test]
    fn integer_ids_nulls_float32_and_timestamps() {
        let ts = Series::new("t".into(), [Some(3_000i64), None, Some(1_000), Some(2_000)])
            .cast(&DataType::Datetime(TimeUnit::Milliseconds, Some(polars::prelude::TimeZone::UTC)))
            .unwrap();
        let mut df = DataFrame::new_infer_height(vec![
            ts.into(),
            Series::new("v".into(), [Some(36.0f32), Some(1.0), None, Some(18.0)]).into(),
            Series::new("veh".into(), [7i64, 7, 7, 8]).into(),
        ])
        .unwrap();
        let p = write("a.parquet", &mut df);
        let st = ParquetSettings { time_col: "t".into(), speed_col: "v".into(), speed_unit: SpeedUnit::Kmh, vehicle_col: "veh".into(), ..Default::default() };
        let r = read_parquet_traces(&p, &st).unwrap();
        assert_eq!((r.rows, r.time_null, r.trips_from_gaps), (4, 1, true));
        assert_eq!(r.traces.len(), 2);
        let a = &r.traces[0];
        assert_eq!((a.vehicle_id.as_str(), a.trip_id.as_str()), ("7", "auto-1000000"));
        assert_eq!(a.ts_us, vec![3_000_000, 1_000_000]);
        assert!((a.speed_mps[0] - 10.0).abs() < 1e-12 && a.speed_mps[1].is_nan());
        assert_eq!(r.traces[1].vehicle_id, "8");
        assert!((r.traces[1].speed_mps[0] - 5.0).abs() < 1e-12);
    }

    #[test]
    fn constant_label_columns() {
        let long = "V0001-T0001-a-trip-name-longer-than-12-bytes";
        let ca = |v: Vec<Option<&str>>| StringChunked::from_iter_options("x".into(), v.into_iter());
        // Separately appended long strings: different views, equal strings.
        assert!(is_constant(&ca(vec![Some(long); 5])));
        assert!(is_constant(&ca(vec![Some("short"); 3])));
        assert!(!is_constant(&ca(vec![Some(long), Some(long), Some("other")])));
        assert!(!is_constant(&ca(vec![Some(long), None, Some(long)])));
        assert!(!is_constant(&ca(vec![None, None])));
        assert!(!is_constant(&ca(vec![])));
        // Several chunks: the same value, and a chunk with another value.
        let mut a = ca(vec![Some(long); 4]);
        a.append(&ca(vec![Some(long); 2])).unwrap();
        assert_eq!(a.chunks().len(), 2);
        assert!(is_constant(&a));
        a.append(&ca(vec![Some("zzz")])).unwrap();
        assert!(!is_constant(&a));
        // Read back from Parquet (dictionary-encoded, shared views).
        let n = 10_000;
        let mut df = df!("vehicle_id" => vec![long; n], "trip_id" => vec!["t1"; n], "ts_us" => (0..n as i64).collect::<Vec<_>>(), "speed_mps" => vec![1.0; n]).unwrap();
        let p = write("const.parquet", &mut df);
        let r = read_parquet_traces(&p, &ParquetSettings::default()).unwrap();
        assert_eq!(r.traces.len(), 1);
        assert_eq!((r.traces[0].vehicle_id.as_str(), r.traces[0].ts_us.len()), (long, n));
    }
}
