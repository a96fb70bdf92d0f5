//! Test inputs: the recorded hd-time cycles of `sample-data/cycles/hd-time` as Parquet fleet
//! logs (one vehicle per cycle, one trip), and small synthetic traces for the bad-input cases.

use super::util::root;
use corridor_pipeline::io::write_parquet;
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// 2023-11-14T22:13:20Z, the start of every fixture trip.
pub const T0_US: i64 = 1_700_000_000_000_000;

/// One hd-time cycle: (name, t_s, v_mps).
pub fn hd_time_cycles() -> Vec<(String, Vec<f64>, Vec<f64>)> {
    let dir = root().join("sample-data/cycles/hd-time");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "csv")).collect();
    names.sort();
    names
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            let mut lines = text.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty());
            let header = lines.next().unwrap();
            let kmh = header.starts_with("t_s,v_kmh");
            assert!(kmh || header.starts_with("cycSecs,cycMps"), "{}: header {header}", p.display());
            let (mut t, mut v) = (Vec::new(), Vec::new());
            for l in lines {
                let mut f = l.split(',');
                let ts: f64 = f.next().unwrap().trim().parse().unwrap();
                let vs: f64 = f.next().unwrap().trim().parse().unwrap();
                t.push(ts);
                v.push(if kmh { vs / 3.6 } else { vs });
            }
            (p.file_stem().unwrap().to_string_lossy().into_owned(), t, v)
        })
        .collect()
}

/// Writes a fleet log with the default columns.
pub fn write_log(path: &Path, vehicle: &str, trip: &str, ts_us: &[i64], speed_mps: &[f64]) {
    let n = ts_us.len();
    let mut df = df!(
        "vehicle_id" => vec![vehicle; n],
        "trip_id" => vec![trip; n],
        "ts_us" => ts_us,
        "speed_mps" => speed_mps
    )
    .unwrap();
    write_parquet(path, &mut df, &BTreeMap::new()).unwrap();
}

/// The hd-time cycles as Parquet fleet logs `<dir>/<cycle>.parquet`; returns the paths.
pub fn hd_time_logs(dir: &Path) -> Vec<PathBuf> {
    hd_time_cycles()
        .into_iter()
        .map(|(name, t, v)| {
            let ts: Vec<i64> = t.iter().map(|t| T0_US + (t * 1e6).round() as i64).collect();
            let p = dir.join(format!("{name}.parquet"));
            write_log(&p, &name, "1", &ts, &v);
            p
        })
        .collect()
}

/// A 20 Hz, 120 s trace: cruise at 20 m/s, brake at 0.8 m/s² to 4 m/s, cruise, accelerate.
pub fn good_trace() -> (Vec<i64>, Vec<f64>) {
    let n = 120 * 20;
    let ts: Vec<i64> = (0..n).map(|i| T0_US + i as i64 * 50_000).collect();
    let v = (0..n)
        .map(|i| {
            let t = i as f64 / 20.0;
            if t < 30.0 {
                20.0
            } else if t < 50.0 {
                20.0 - 0.8 * (t - 30.0)
            } else if t < 80.0 {
                4.0
            } else {
                4.0 + 0.3 * (t - 80.0)
            }
        })
        .collect();
    (ts, v)
}
