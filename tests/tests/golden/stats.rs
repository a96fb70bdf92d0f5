//! `corridor stats` end to end: golden tables on the recorded hd-time cycles, merge equals
//! all-at-once, and the same log in different layouts (hive, globs, units, types) gives the
//! same statistics.

use super::fixtures::*;
use super::util::*;
use corridor_pipeline::commands::stats::{run_stats, StatsConfig};
use corridor_pipeline::io::{read_parquet, read_parquet_metadata, write_parquet};
use corridor_pipeline::manifest::InputStatus;
use polars::prelude::*;
use std::collections::BTreeMap;

fn cfg(inputs: Vec<String>, out: &std::path::Path) -> StatsConfig {
    StatsConfig::new(inputs, out)
}

/// Golden case `hd-time`: every recorded cycle as a fleet log, default settings.
#[test]
fn golden_hd_time() {
    let dir = tmp("golden-hd");
    let logs = dir.join("logs");
    hd_time_logs(&logs);
    let out = dir.join("out");
    let mut c = cfg(vec![logs.display().to_string()], &out);
    c.emit_filtered = true;
    let o = run_stats(&c).unwrap();
    assert_eq!(o.exit_code, 0, "{:?}", o.messages);
    assert!(o.table.total_count() > 100, "{}", o.table.total_count());
    let stats = read_parquet(&out.join("deceleration_stats.parquet")).unwrap();
    golden(
        "hd-time",
        "deceleration_stats.csv",
        &csv(&stats, &["bin1", "bin2", "v1_lo_kmh", "v1_hi_kmh", "v2_lo_kmh", "v2_hi_kmh", "count", "dmu_mps2", "sigma_mps2", "min_rate_mps2", "max_rate_mps2"], 6),
    );
    let dec = read_parquet(&out.join("decelerations.parquet")).unwrap();
    golden(
        "hd-time",
        "decelerations.csv",
        &csv(&dec, &["vehicle_id", "trip_id", "t_start_us", "t_end_us", "v1_mps", "v2_mps", "rate_mps2", "bin1", "bin2", "is_stop"], 6),
    );
    // The manifest accounts for every input, counts add up, metadata is there.
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    golden("hd-time", "manifest_counts.json", &(serde_json::to_string_pretty(&m["totals"]).unwrap() + "\n"));
    assert_eq!(o.manifest.inputs.len(), hd_time_cycles().len());
    assert_eq!(o.manifest.totals.decelerations_kept, dec.height() as u64);
    assert_eq!(o.table.total_count(), dec.height() as u64);
    for f in ["decelerations.parquet", "deceleration_stats.parquet", "filtered.parquet"] {
        let md = read_parquet_metadata(&out.join(f)).unwrap();
        let settings: serde_json::Value = serde_json::from_str(&md["corridor.settings"]).unwrap();
        assert_eq!(settings["chapter3"]["filter"]["cutoff_hz"], 1.0, "{f}");
        assert!(md["corridor.input_digest"].starts_with("fnv1a64:"), "{f}");
        assert!(md["corridor.schema"].ends_with("/1"), "{f}");
    }
    for f in ["dmu.svg", "sigma.svg"] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("<rect"), "{f}");
    }
    // sample-data/stats/deceleration_stats.parquet (read by later stages) is this table.
    let committed = root().join("sample-data/stats/deceleration_stats.parquet");
    // (Rewritten only when the table changed: its digest metadata names temp paths and mtimes.)
    let current = corridor_pipeline::stats_table::read_stats(&committed).ok().map(|s| s.table);
    if std::env::var_os("GOLDEN_BLESS").is_some() && current.as_ref() != Some(&o.table) {
        std::fs::create_dir_all(committed.parent().unwrap()).unwrap();
        std::fs::copy(out.join("deceleration_stats.parquet"), &committed).unwrap();
    }
    let stored = corridor_pipeline::stats_table::read_stats(&committed).unwrap().table;
    assert_eq!(stored, o.table, "{} is stale: run GOLDEN_BLESS=1 cargo test --workspace --locked --test golden", committed.display());
    let decel = corridor_pipeline::stats_table::read_decel_table(&committed).unwrap();
    let fresh = o.table.to_decel_table();
    assert_eq!(decel.bins.len(), fresh.bins.len());
    for (a, b) in decel.bins.iter().zip(&fresh.bins) {
        assert_eq!((a.bin1, a.bin2, a.count, a.dmu_mps2), (b.bin1, b.bin2, b.count, b.dmu_mps2));
        assert!(a.sigma_mps2 == b.sigma_mps2 || (a.sigma_mps2.is_nan() && b.sigma_mps2.is_nan() && a.count < 2));
    }
    assert_eq!((decel.bin_width_kmh, decel.top_kmh), (5.0, 90.0));
    let filtered = read_parquet(&out.join("filtered.parquet")).unwrap();
    assert_eq!(filtered.height() as u64, o.manifest.totals.detail.segment.samples_out);
    // 1 Hz cycles are used unfiltered (speed_filtered = speed), 10 Hz ones are filtered.
    let flag = filtered.column("filtered").unwrap().bool().unwrap().clone();
    let raw = filtered.column("speed_mps").unwrap().f64().unwrap().clone();
    let low = filtered.column("speed_filtered_mps").unwrap().f64().unwrap().clone();
    let (mut same_unfiltered, mut n_unfiltered, mut differ_filtered) = (0, 0, 0);
    for i in 0..filtered.height() {
        let (f, a, b) = (flag.get(i).unwrap(), raw.get(i).unwrap(), low.get(i).unwrap());
        if f {
            differ_filtered += usize::from((a - b).abs() > 1e-6);
        } else {
            n_unfiltered += 1;
            same_unfiltered += usize::from(a == b);
        }
    }
    assert!(n_unfiltered > 0 && same_unfiltered == n_unfiltered);
    assert!(differ_filtered > 1000, "{differ_filtered}");
    assert_eq!(o.manifest.totals.segments_unfiltered, 12);
}

/// Golden case `sample-fleet`: `corridor stats` straight on the committed real logs of
/// `sample-data/fleet/` (12 recorded hd-time cycles, see its README) — the Parquet folder is
/// compared with the golden CSV files, and every MCAP folder (json, protobuf, ROS 2 cdr, ROS 1)
/// must render to the same text.
#[test]
fn golden_sample_fleet() {
    let dir = tmp("golden-sample-fleet");
    let stats_cols = ["bin1", "bin2", "v1_lo_kmh", "v1_hi_kmh", "v2_lo_kmh", "v2_hi_kmh", "count", "dmu_mps2", "sigma_mps2", "min_rate_mps2", "max_rate_mps2"];
    let dec_cols = ["vehicle_id", "trip_id", "t_start_us", "t_end_us", "t_trim_start_us", "t_trim_end_us", "v1_mps", "v2_mps", "rate_mps2", "bin1", "bin2", "is_stop"];
    let mut want: Option<(String, String, String)> = None;
    for variant in ["parquet", "mcap-json", "mcap-protobuf", "mcap-cdr", "mcap-ros1"] {
        let input = root().join("sample-data/fleet").join(variant);
        let out = dir.join(variant);
        let o = run_stats(&cfg(vec![input.display().to_string()], &out)).unwrap();
        assert_eq!(o.exit_code, 0, "{variant}: {:?}", o.messages);
        assert_eq!(o.manifest.inputs.len(), 12, "{variant}");
        let stats = csv(&read_parquet(&out.join("deceleration_stats.parquet")).unwrap(), &stats_cols, 6);
        let dec = csv(&read_parquet(&out.join("decelerations.parquet")).unwrap(), &dec_cols, 6);
        let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
        let counts = serde_json::to_string_pretty(&m["totals"]).unwrap() + "\n";
        match &want {
            None => {
                assert!(o.table.total_count() > 50, "{}", o.table.total_count());
                golden("sample-fleet", "deceleration_stats.csv", &stats);
                golden("sample-fleet", "decelerations.csv", &dec);
                golden("sample-fleet", "manifest_counts.json", &counts);
                want = Some((stats, dec, counts));
            }
            Some((s, d, c)) => {
                assert!(&stats == s, "{variant}: deceleration_stats differ from parquet:\n{}", diff(s, &stats));
                assert!(&dec == d, "{variant}: decelerations differ from parquet:\n{}", diff(d, &dec));
                assert!(&counts == c, "{variant}: manifest totals differ from parquet:\n{}", diff(c, &counts));
            }
        }
    }
}

/// Per-file tables merged with `--merge` equal the table of one run over all files.
#[test]
fn merge_equals_all_at_once() {
    let dir = tmp("merge");
    let logs = hd_time_logs(&dir.join("logs"));
    let all = run_stats(&cfg(vec![dir.join("logs").display().to_string()], &dir.join("all"))).unwrap();
    let mut parts = Vec::new();
    for (k, chunk) in logs.chunks(5).enumerate() {
        let out = dir.join(format!("part{k}"));
        run_stats(&cfg(chunk.iter().map(|p| p.display().to_string()).collect(), &out)).unwrap();
        parts.push(out);
    }
    let mut c = cfg(Vec::new(), &dir.join("merged"));
    c.merge = parts.clone();
    let merged = run_stats(&c).unwrap();
    assert_eq!(merged.exit_code, 0);
    let (a, b) = (all.table, merged.table);
    assert_eq!(a.len(), b.len());
    for ((k1, s1), (k2, s2)) in a.iter().zip(b.iter()) {
        assert_eq!(k1, k2);
        assert_eq!(s1.count, s2.count);
        assert!((s1.mean - s2.mean).abs() <= 1e-12 * s1.mean.abs().max(1.0), "{k1:?}");
        assert!((s1.m2 - s2.m2).abs() <= 1e-10 * s1.m2.abs().max(1.0), "{k1:?}");
        assert_eq!((s1.min, s1.max), (s2.min, s2.max));
    }
    // Merging tables made with other settings is refused with a clear message.
    let mut other = cfg(vec![logs[0].display().to_string()], &dir.join("other"));
    other.settings.chapter3.filter.cutoff_hz = 0.5;
    run_stats(&other).unwrap();
    let mut c = cfg(Vec::new(), &dir.join("bad-merge"));
    c.merge = vec![parts[0].clone(), dir.join("other")];
    let err = run_stats(&c).unwrap_err().to_string();
    assert!(err.contains("different chapter 3 settings"), "{err}");
    assert!(!dir.join("bad-merge/deceleration_stats.parquet").exists());
}

/// One trace written in many layouts: every reader path gives the same statistics.
#[test]
fn layouts_units_and_types_agree() {
    let dir = tmp("layouts");
    let (ts, v) = good_trace();
    // Reference: default columns.
    write_log(&dir.join("ref/a.parquet"), "truck-1", "t1", &ts, &v);
    let reference = run_stats(&cfg(vec![dir.join("ref").display().to_string()], &dir.join("out-ref"))).unwrap();
    assert_eq!(reference.table.total_count(), 1, "{:?}", reference.manifest.totals);
    let n = ts.len();
    let md = BTreeMap::new();
    // Hive partitions, no vehicle or trip column, time as Int64 ms, speed as Float32 km/h.
    let mut df = df!(
        "time_ms" => ts.iter().map(|t| t / 1000).collect::<Vec<i64>>(),
        "v_kmh" => v.iter().map(|x| (x * 3.6) as f32).collect::<Vec<f32>>()
    )
    .unwrap();
    write_parquet(&dir.join("hive/vehicle_id=truck-1/date=2023-11-14/part-0.parquet"), &mut df, &md).unwrap();
    let mut c = cfg(vec![dir.join("hive").display().to_string()], &dir.join("out-hive"));
    c.settings.parquet.time_col = "time_ms".into();
    c.settings.parquet.time_unit = corridor_pipeline::ingest::parquet::IntTimeUnit::Ms;
    c.settings.parquet.speed_col = "v_kmh".into();
    c.settings.parquet.speed_unit = corridor_pipeline::ingest::parquet::SpeedUnit::Kmh;
    let hive = run_stats(&c).unwrap();
    assert_eq!(hive.exit_code, 0, "{:?}", hive.messages);
    assert_eq!(hive.manifest.totals.trips, 1);
    // Arrow timestamp (ns) and float-second time columns, found by a glob.
    let tsn = Series::new("ts".into(), ts.iter().map(|t| t * 1000).collect::<Vec<i64>>()).cast(&DataType::Datetime(TimeUnit::Nanoseconds, None)).unwrap();
    let mut df = DataFrame::new_infer_height(vec![tsn.into(), Series::new("speed_mps".into(), v.clone()).into(), Series::new("vehicle_id".into(), vec!["truck-1"; n]).into()]).unwrap();
    write_parquet(&dir.join("glob/x-ns.parquet"), &mut df, &md).unwrap();
    let mut df = df!("ts" => ts.iter().map(|t| *t as f64 / 1e6).collect::<Vec<f64>>(), "speed_mps" => v.clone(), "vehicle_id" => vec!["truck-1"; n]).unwrap();
    write_parquet(&dir.join("glob/y-float.parquet"), &mut df, &md).unwrap();
    for file in ["x-ns", "y-float"] {
        let mut c = cfg(vec![format!("{}/{file}*.parq*", dir.join("glob").display())], &dir.join(format!("out-{file}")));
        c.settings.parquet.time_col = "ts".into();
        let o = run_stats(&c).unwrap();
        assert_eq!(o.manifest.inputs.len(), 1);
        assert_eq!(o.exit_code, 0, "{file}: {:?}", o.messages);
        compare_tables(&reference.table, &o.table, 1e-6, file);
    }
    compare_tables(&reference.table, &hive.table, 1e-5, "hive");
    let dec = read_parquet(&dir.join("out-hive/decelerations.parquet")).unwrap();
    assert_eq!(dec.column("vehicle_id").unwrap().str().unwrap().get(0), Some("truck-1"));
}

fn compare_tables(a: &corridor_pipeline::aggregate::StatsTable, b: &corridor_pipeline::aggregate::StatsTable, tol: f64, what: &str) {
    let ka: Vec<_> = a.iter().map(|(k, s)| (k, s.count)).collect();
    let kb: Vec<_> = b.iter().map(|(k, s)| (k, s.count)).collect();
    assert_eq!(ka, kb, "{what}");
    for ((_, s1), (_, s2)) in a.iter().zip(b.iter()) {
        assert!((s1.mean - s2.mean).abs() < tol, "{what}: {} vs {}", s1.mean, s2.mean);
    }
}

/// Without a trip column a vehicle's samples split into trips at gaps > 10 min.
#[test]
fn trips_split_at_long_gaps() {
    let dir = tmp("gaps");
    let (ts, v) = good_trace();
    let shift = 11 * 60 * 1_000_000 + ts.last().unwrap() - ts[0];
    let ts2: Vec<i64> = ts.iter().chain(ts.iter().map(|t| t + shift).collect::<Vec<_>>().iter()).copied().collect();
    let v2: Vec<f64> = v.iter().chain(v.iter()).copied().collect();
    let mut df = df!("vehicle_id" => vec!["truck-9"; ts2.len()], "ts_us" => ts2, "speed_mps" => v2).unwrap();
    write_parquet(&dir.join("in/a.parquet"), &mut df, &BTreeMap::new()).unwrap();
    let o = run_stats(&cfg(vec![dir.join("in/a.parquet").display().to_string()], &dir.join("out"))).unwrap();
    assert_eq!(o.manifest.inputs[0].status, InputStatus::Ok);
    assert_eq!(o.manifest.totals.trips, 2);
    assert_eq!(o.table.total_count(), 2);
}

/// Running twice with the output inside the input tree does not read the outputs as logs.
#[test]
fn outputs_inside_the_input_tree_are_not_inputs() {
    let dir = tmp("out-inside");
    let (ts, v) = good_trace();
    write_log(&dir.join("logs/a.parquet"), "a", "1", &ts, &v);
    let c = cfg(vec![dir.join("logs").display().to_string()], &dir.join("logs/stats"));
    for _ in 0..2 {
        let o = run_stats(&c).unwrap();
        assert_eq!((o.exit_code, o.manifest.inputs.len()), (0, 1), "{:?}", o.messages);
    }
}
