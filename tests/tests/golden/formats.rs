//! The same real logs (sample-data/fleet, made by `corridor convert` from the recorded
//! heavy-duty cycles) as Parquet and as each MCAP encoding read back to identical traces.

use corridor_pipeline::ingest::Trace;
use corridor_pipeline::ingest::mcap::{McapOptions, read_mcap};
use std::path::{Path, PathBuf};

fn fleet_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample-data/fleet")
}

/// Reads a single-trip fleet-log Parquet file with the default columns.
fn parquet_trace(path: &Path) -> Trace {
    let df = corridor_pipeline::io::read_parquet(path).unwrap();
    let s = |c: &str| df.column(c).unwrap().as_materialized_series().clone();
    let veh = s("vehicle_id");
    let trip = s("trip_id");
    let veh = veh.str().unwrap();
    let trip = trip.str().unwrap();
    assert!((0..veh.len()).all(|i| veh.get(i) == veh.get(0) && trip.get(i) == trip.get(0)), "{}: one trip per file", path.display());
    Trace {
        vehicle_id: veh.get(0).unwrap().to_string(),
        trip_id: trip.get(0).unwrap().to_string(),
        ts_us: s("ts_us").i64().unwrap().into_no_null_iter().collect(),
        speed_mps: s("speed_mps").f64().unwrap().into_no_null_iter().collect(),
    }
}

fn stems(dir: &Path, ext: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn parquet_and_every_mcap_encoding_hold_the_same_traces() {
    let fleet = fleet_dir();
    let cycles = stems(&fleet.join("parquet"), "parquet");
    assert!(cycles.len() >= 10, "sample-data/fleet/parquet has {} files", cycles.len());
    for variant in ["mcap-json", "mcap-protobuf", "mcap-cdr", "mcap-ros1"] {
        assert_eq!(stems(&fleet.join(variant), "mcap"), cycles, "{variant}: same cycles as parquet");
    }
    for c in &cycles {
        let want = parquet_trace(&fleet.join("parquet").join(format!("{c}.parquet")));
        assert!(want.ts_us.len() > 100);
        for variant in ["mcap-json", "mcap-protobuf", "mcap-cdr", "mcap-ros1"] {
            // No topic or field given: the reader finds the speed topic and its natural field.
            let got = read_mcap(&fleet.join(variant).join(format!("{c}.mcap")), &McapOptions::default()).unwrap();
            assert_eq!(got.len(), 1);
            assert_eq!(got[0], want, "{variant}/{c}");
        }
    }
}

/// `corridor stats` on each folder gives the same deceleration table as on the Parquet logs.
#[test]
fn parquet_and_every_mcap_encoding_give_identical_statistics() {
    use corridor_pipeline::commands::stats::{StatsConfig, run_stats};
    use corridor_pipeline::stats_table::read_decel_table;
    let fleet = fleet_dir();
    let tmp = std::env::temp_dir().join(format!("corridor-tests-{}-formats", std::process::id()));
    let mut tables = Vec::new();
    for variant in ["parquet", "mcap-json", "mcap-protobuf", "mcap-cdr", "mcap-ros1"] {
        let out = tmp.join(variant);
        let cfg = StatsConfig::new(vec![fleet.join(variant).to_string_lossy().into_owned()], &out);
        let outcome = run_stats(&cfg).unwrap();
        assert_eq!(outcome.exit_code, 0, "{variant}: {:?}", outcome.messages);
        let mut t = read_decel_table(&out.join("deceleration_stats.parquet")).unwrap();
        t.bins.sort_by_key(|b| (b.bin1, b.bin2));
        tables.push((variant, t));
    }
    let (_, want) = &tables[0];
    assert!(want.bins.iter().map(|b| b.count).sum::<u64>() > 50, "too few decelerations: {want:?}");
    // Bit-identical (Σ is NaN for single-deceleration bins, so compare bit patterns, not `==`).
    let key = |t: &corridor_optimizer::stats::DecelTable| -> Vec<(u32, u32, u64, u64, u64)> {
        t.bins.iter().map(|b| (b.bin1, b.bin2, b.count, b.dmu_mps2.to_bits(), b.sigma_mps2.to_bits())).collect()
    };
    for (variant, got) in &tables[1..] {
        assert_eq!((got.bin_width_kmh, got.top_kmh), (want.bin_width_kmh, want.top_kmh), "{variant}: binning");
        assert_eq!(key(got), key(want), "{variant} differs from parquet");
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
