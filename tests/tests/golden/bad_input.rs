//! Bad input never kills a batch and is never skipped silently: each case below is run in a
//! batch next to a good file; the bad file gets a clear message naming it and the reason, lands
//! in the manifest, and the good file is still used (exit 3; `--strict` → 2, nothing written).

use super::fixtures::*;
use super::util::*;
use corridor_pipeline::commands::stats::{run_stats, StatsConfig, StatsOutcome};
use corridor_pipeline::io::write_parquet;
use corridor_pipeline::manifest::{InputEntry, InputStatus};
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Runs a batch of `good.parquet` + the bad file made by `make`; returns the outcome and the
/// bad file's manifest entry (also checked in manifest.json on disk).
fn batch(name: &str, make: impl FnOnce(&Path)) -> (StatsOutcome, InputEntry, PathBuf) {
    let dir = tmp(&format!("bad-{name}"));
    let (ts, v) = good_trace();
    write_log(&dir.join("in/good.parquet"), "good", "1", &ts, &v);
    let bad = dir.join(format!("in/{name}.parquet"));
    make(&bad);
    let out = dir.join("out");
    let o = run_stats(&StatsConfig::new(vec![dir.join("in").display().to_string()], &out)).unwrap();
    let good = o.manifest.entry(&dir.join("in/good.parquet").display().to_string()).expect("good entry").clone();
    assert_eq!(good.status, InputStatus::Ok, "{good:?}");
    assert_eq!(good.counts.decelerations_kept, 1, "the good file is still used");
    let entry = o.manifest.entry(&bad.display().to_string()).expect("bad file in the manifest").clone();
    let on_disk: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let disk_entry = on_disk["inputs"].as_array().unwrap().iter().find(|e| e["path"] == bad.display().to_string()).unwrap().clone();
    assert_eq!(disk_entry["status"], serde_json::to_value(entry.status).unwrap());
    (o, entry, bad)
}

/// A rejected file: exit 3, manifest reason contains `reason`, a stderr message names the file.
fn assert_rejected(o: &StatsOutcome, e: &InputEntry, bad: &Path, reason: &str) {
    assert_eq!(e.status, InputStatus::Rejected, "{e:?}");
    let r = e.reason.as_deref().unwrap_or_default();
    assert!(r.contains(reason), "reason {r:?} lacks {reason:?}");
    assert_eq!(o.exit_code, 3);
    let msg = format!("rejected: {}: {r}", bad.display());
    assert!(o.messages.contains(&msg), "{:?} lacks {msg:?}", o.messages);
}

/// A used file with a warning containing `warning`: exit 0.
fn assert_warned(o: &StatsOutcome, e: &InputEntry, bad: &Path, warning: &str) {
    assert_eq!(e.status, InputStatus::Ok, "{e:?}");
    assert!(e.reason.is_none());
    let w = e.warnings.iter().find(|w| w.contains(warning)).unwrap_or_else(|| panic!("{:?} lacks {warning:?}", e.warnings));
    assert_eq!(o.exit_code, 0);
    assert!(o.messages.contains(&format!("warning: {}: {w}", bad.display())), "{:?}", o.messages);
}

fn good_bytes() -> Vec<u8> {
    let dir = tmp("good-bytes");
    let (ts, v) = good_trace();
    write_log(&dir.join("g.parquet"), "x", "1", &ts, &v);
    std::fs::read(dir.join("g.parquet")).unwrap()
}

#[test]
fn truncated_parquet() {
    let (o, e, bad) = batch("truncated", |p| {
        let b = good_bytes();
        std::fs::write(p, &b[..b.len() / 2]).unwrap();
    });
    assert_rejected(&o, &e, &bad, "not a readable Parquet file (truncated or corrupt?)");
}

#[test]
fn corrupt_parquet() {
    let (o, e, bad) = batch("corrupt", |p| {
        let mut b = good_bytes();
        // Keep the footer intact, scramble the column chunks.
        let n = b.len();
        for x in &mut b[4..n / 2] {
            *x = x.wrapping_mul(31).wrapping_add(7);
        }
        std::fs::write(p, &b).unwrap();
    });
    assert_eq!(e.status, InputStatus::Rejected, "{e:?}");
    assert!(e.reason.as_deref().unwrap().contains("corrupt"), "{e:?}");
    assert_eq!(o.exit_code, 3);
}

#[test]
fn not_parquet_at_all() {
    let (o, e, bad) = batch("text", |p| std::fs::write(p, "t_s,v_kmh\n0,0\n").unwrap());
    assert_rejected(&o, &e, &bad, "not a readable Parquet file");
}

#[test]
fn missing_column() {
    let (o, e, bad) = batch("missing", |p| {
        let mut df = df!("ts_us" => [1i64, 2], "speed_kmh" => [1.0f64, 2.0]).unwrap();
        write_parquet(p, &mut df, &BTreeMap::new()).unwrap();
    });
    assert_rejected(&o, &e, &bad, "missing speed column `speed_mps`; the file has columns: ts_us, speed_kmh");
}

#[test]
fn mistyped_column() {
    let (o, e, bad) = batch("mistyped", |p| {
        let mut df = df!("ts_us" => [1i64, 2], "speed_mps" => ["1.0", "2.0"]).unwrap();
        write_parquet(p, &mut df, &BTreeMap::new()).unwrap();
    });
    assert_rejected(&o, &e, &bad, "column `speed_mps` has type str, expected Float32 or Float64");
    let (o, e, bad) = batch("mistyped-time", |p| {
        let mut df = df!("ts_us" => ["a", "b"], "speed_mps" => [1.0f64, 2.0]).unwrap();
        write_parquet(p, &mut df, &BTreeMap::new()).unwrap();
    });
    assert_rejected(&o, &e, &bad, "column `ts_us` has type str, expected an integer");
}

#[test]
fn empty_file() {
    let (o, e, bad) = batch("empty", |p| write_log(p, "e", "1", &[], &[]));
    assert_rejected(&o, &e, &bad, "empty file: no rows");
}

#[test]
fn one_sample_trip() {
    let (o, e, bad) = batch("one-sample", |p| write_log(p, "v", "1", &[T0_US], &[3.0]));
    assert_rejected(&o, &e, &bad, "trip v/1 unusable: no segment of at least 10 s");
    assert_eq!(e.counts.samples, 1);
    assert_eq!(e.counts.segments_dropped, 1);
}

fn with_bad_speeds(p: &Path, every: usize, value: f64) {
    let (ts, mut v) = good_trace();
    for x in v.iter_mut().step_by(every) {
        *x = value;
    }
    write_log(p, "v", "1", &ts, &v);
}

#[test]
fn nan_speeds() {
    let (o, e, bad) = batch("nan-some", |p| with_bad_speeds(p, 97, f64::NAN));
    assert_warned(&o, &e, &bad, "invalid samples dropped (25 NaN or null");
    assert_eq!(e.counts.samples_invalid, 25);
    let (o, e, bad) = batch("nan-all", |p| with_bad_speeds(p, 1, f64::NAN));
    assert_rejected(&o, &e, &bad, "all 2400 samples invalid (2400 NaN or infinite");
}

#[test]
fn negative_speeds() {
    let (o, e, bad) = batch("neg-some", |p| with_bad_speeds(p, 100, -1.0));
    assert_warned(&o, &e, &bad, "24 negative");
    let (o, e, bad) = batch("neg-all", |p| with_bad_speeds(p, 1, -0.5));
    assert_rejected(&o, &e, &bad, "2400 negative");
}

#[test]
fn too_fast_speeds() {
    let (o, e, bad) = batch("fast-some", |p| with_bad_speeds(p, 100, 61.0));
    assert_warned(&o, &e, &bad, "24 above 60 m/s");
    let (o, e, bad) = batch("fast-all", |p| with_bad_speeds(p, 1, 70.0));
    assert_rejected(&o, &e, &bad, "2400 above 60 m/s");
}

#[test]
fn duplicated_timestamps() {
    let (o, e, bad) = batch("dups", |p| {
        let (mut ts, v) = good_trace();
        for k in (1..ts.len()).step_by(50) {
            ts[k] = ts[k - 1];
        }
        write_log(p, "v", "1", &ts, &v);
    });
    assert_warned(&o, &e, &bad, "48 samples with a duplicated timestamp dropped (first kept)");
    assert_eq!(e.counts.samples_duplicate_ts, 48);
    assert_eq!(e.counts.decelerations_kept, 1);
}

#[test]
fn backwards_timestamps() {
    let (o, e, bad) = batch("backwards", |p| {
        let (mut ts, mut v) = good_trace();
        for k in (10..ts.len()).step_by(200) {
            ts.swap(k, k + 1);
            v.swap(k, k + 1);
        }
        write_log(p, "v", "1", &ts, &v);
    });
    assert_warned(&o, &e, &bad, "12 samples out of time order (sorted)");
    assert_eq!(e.counts.samples_out_of_order, 12);
    assert_eq!(e.counts.decelerations_kept, 1);
}

#[test]
fn strict_makes_a_rejection_fatal() {
    let dir = tmp("strict");
    let (ts, v) = good_trace();
    write_log(&dir.join("in/good.parquet"), "good", "1", &ts, &v);
    write_log(&dir.join("in/empty.parquet"), "e", "1", &[], &[]);
    let mut c = StatsConfig::new(vec![dir.join("in").display().to_string()], dir.join("out"));
    c.strict = true;
    c.emit_filtered = true;
    let o = run_stats(&c).unwrap();
    assert_eq!(o.exit_code, 2);
    assert!(o.messages.iter().any(|m| m.contains("empty file")));
    assert!(!dir.join("out").exists(), "nothing is written under --strict");
    c.inputs = vec![dir.join("in/good.parquet").display().to_string()];
    assert_eq!(run_stats(&c).unwrap().exit_code, 0);
    let mut names: Vec<String> = std::fs::read_dir(dir.join("out")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names, ["deceleration_stats.parquet", "decelerations.parquet", "dmu.svg", "filtered.parquet", "manifest.json", "sigma.svg"], "exactly the outputs, no temp files");
}

#[test]
fn usage_errors() {
    let dir = tmp("usage");
    let e = run_stats(&StatsConfig::new(vec![dir.join("nope").display().to_string()], dir.join("out"))).unwrap_err();
    assert!(e.to_string().contains("does not exist"), "{e}");
    let e = run_stats(&StatsConfig::new(vec![format!("{}/*.parquet", dir.display())], dir.join("out"))).unwrap_err();
    assert!(e.to_string().contains("holds no .parquet"), "{e}");
    let mut c = StatsConfig::new(vec![dir.display().to_string()], dir.join("out"));
    c.settings.chapter3.detect.trim_fraction = 0.6;
    assert!(run_stats(&c).unwrap_err().to_string().contains("trim_fraction"));
}

/// MCAP files go through the same manifest and exit-code path: a broken file and a recording
/// without a speed topic are rejected with a reason, next to a good Parquet file.
#[test]
fn bad_mcap_files_are_rejected_in_the_manifest() {
    let dir = tmp("bad-mcap");
    let (ts, v) = good_trace();
    write_log(&dir.join("good.parquet"), "good", "1", &ts, &v);
    let foreign = root().join("sample-data/mcap/foreign");
    let inputs = vec![
        dir.join("good.parquet").display().to_string(),
        foreign.join("chunk_not_closed.mcap").display().to_string(),
        foreign.join("compressed.mcap").display().to_string(),
    ];
    let o = run_stats(&StatsConfig::new(inputs.clone(), dir.join("out"))).unwrap();
    assert_eq!(o.exit_code, 3);
    assert_eq!(o.manifest.inputs_ok, 1);
    for p in &inputs[1..] {
        let e = o.manifest.entry(p).unwrap();
        assert_eq!((e.status, e.format.as_str()), (InputStatus::Rejected, "mcap"), "{e:?}");
        let r = e.reason.as_deref().unwrap();
        assert!(!r.is_empty());
        assert!(o.messages.iter().any(|m| m.starts_with("rejected: ") && m.contains(p.as_str())), "{:?}", o.messages);
    }
    assert_eq!(o.table.total_count(), 1);
}
