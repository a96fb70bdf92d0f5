//! Ground truth of the synthetic fleet is recovered by `corridor stats` (issue 2, "Done when"):
//! where a bin pair holds ≥ 1000 decelerations, dµ within 3 % and Σ within 10 % of the
//! generator's table. The full-size check is `#[ignore]`d (run it with
//! `cargo test -p corridor-tests --release -- --ignored synthetic`); a small fleet runs always,
//! with the tolerance widened by the sampling error of its smaller bins.

use corridor_pipeline::cli::Global;
use corridor_pipeline::commands::stats::{StatsConfig, run_stats};
use corridor_pipeline::commands::synth_fleet::{Args, run};
use corridor_pipeline::fleetlog::FleetFormat;
use corridor_pipeline::ingest::mcap::write::McapCompression;
use corridor_pipeline::stats_table::read_decel_table;
use corridor_pipeline::synth::truth_dmu_sigma;
use std::path::{Path, PathBuf};

fn synth(out: &Path, vehicles: u32, hours: f64, format: FleetFormat) {
    let args = Args {
        vehicles,
        hours,
        rate_hz: 20.0,
        seed: 11,
        format,
        out: out.to_path_buf(),
        cycles: Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample-data/cycles/vecto"),
        noise_mps: 0.02,
        dropout_prob: 0.002,
        duplicate_prob: 0.001,
        traffic_per_km: 0.4,
        mcap_compression: McapCompression::Zstd,
    };
    assert_eq!(run(args, &Global { quiet: true }).unwrap(), 0);
}

/// Runs stats and checks every bin with ≥ `min_count` decelerations:
/// |dµ − µ| ≤ 3 %·µ + 4·σ/√n and |Σ − σ| ≤ 10 %·σ + 4·σ/√(2(n−1)). Returns the bins checked.
fn check(dir: &Path, min_count: u64) -> usize {
    let out: PathBuf = dir.join("stats");
    // The vehicle partitions only: truth.parquet next to them is not a fleet log.
    let mut cfg = StatsConfig::new(vec![dir.join("logs/vehicle_id=*").to_string_lossy().into_owned()], &out);
    cfg.quiet = true;
    let outcome = run_stats(&cfg).unwrap();
    assert_eq!(outcome.exit_code, 0, "{:?}", outcome.messages);
    let table = read_decel_table(&out.join("deceleration_stats.parquet")).unwrap();
    let mut checked = 0;
    let mut report = String::new();
    let mut failed = false;
    for b in table.bins.iter().filter(|b| b.count >= min_count) {
        let (mu, sigma) = truth_dmu_sigma(b.bin1, b.bin2);
        let n = b.count as f64;
        let tol_mu = 0.03 * mu + 4.0 * sigma / n.sqrt();
        let tol_sd = 0.10 * sigma + 4.0 * sigma / (2.0 * (n - 1.0)).sqrt();
        let ok = (b.dmu_mps2 - mu).abs() <= tol_mu && (b.sigma_mps2 - sigma).abs() <= tol_sd;
        failed |= !ok;
        report.push_str(&format!(
            "{} ({},{}) n={} dmu={:.4} truth={:.4} ({:+.1} %) sigma={:.4} truth={:.4} ({:+.1} %)\n",
            if ok { "ok " } else { "BAD" },
            b.bin1,
            b.bin2,
            b.count,
            b.dmu_mps2,
            mu,
            100.0 * (b.dmu_mps2 / mu - 1.0),
            b.sigma_mps2,
            sigma,
            100.0 * (b.sigma_mps2 / sigma - 1.0)
        ));
        checked += 1;
    }
    eprintln!("{report}");
    assert!(!failed, "ground truth not recovered:\n{report}");
    checked
}

#[test]
fn small_synthetic_fleet_recovers_the_truth_within_sampling_error() {
    let dir = std::env::temp_dir().join(format!("corridor-tests-{}-synth-small", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // 20 vehicle-hours: ~500 decelerations, the busiest bin pairs hold 15–30 each.
    synth(&dir.join("logs"), 10, 2.0, FleetFormat::Parquet);
    assert!(dir.join("logs/truth.parquet").exists() && dir.join("logs/truth.csv").exists());
    let checked = check(&dir, 15);
    assert!(checked >= 3, "only {checked} bins with ≥ 15 decelerations");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
#[ignore = "large synthetic fleet (minutes); run with --ignored"]
fn synthetic_ground_truth_is_recovered() {
    let dir = std::env::temp_dir().join(format!("corridor-tests-{}-synth-large", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // 1600 vehicle-hours (~40 000 decelerations; ~2.5 % of them in the busiest bin pairs).
    synth(&dir.join("logs"), 40, 40.0, FleetFormat::Parquet);
    let checked = check(&dir, 1000);
    assert!(checked >= 3, "only {checked} bins with ≥ 1000 decelerations: enlarge the fleet");
    let _ = std::fs::remove_dir_all(&dir);
}
