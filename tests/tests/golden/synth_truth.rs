//! Ground truth of the synthetic fleet is recovered by `corridor stats` (issue 2, "Done when"):
//! where a bin pair holds ≥ 1000 decelerations, dµ within 3 % and Σ within 10 % of the
//! generator's table — raw deviations, no allowance for sampling error.
//!
//! The VECTO mission cycles spread a fleet's decelerations over ~100 bin pairs, so ≥ 1000 in one
//! pair needs thousands of vehicle-hours. The checks here drive the pattern cycle
//! `sample-data/cycles/synthetic/DecelPatterns.vdri` instead (60→30, 60→stop, 45→20, 45→10 km/h
//! repeated), which puts ~11 decelerations per vehicle-hour into each of the bin pairs (11,5),
//! (11,0), (8,3), (8,1).
//!
//! - `synthetic_ground_truth_is_recovered` (`#[ignore]`, minutes): 160 vehicle-hours → ≥ 1000
//!   decelerations in each of the four pairs, compared with the generator's dµ/Σ (3 %/10 %) and
//!   with the moments of the rates actually drawn for those pairs (the measurement error alone).
//! - `small_pattern_fleet_recovers_the_drawn_rates`, `small_vecto_fleet_recovers_the_drawn_rates`
//!   (always, seconds): compared with the moments drawn for the same bin pairs, where sampling
//!   error cancels — the pattern cycle, and the VECTO cycles with traffic slow-downs.

use corridor_pipeline::cli::Global;
use corridor_pipeline::commands::stats::{StatsConfig, run_stats};
use corridor_pipeline::commands::synth_fleet::{Args, run};
use corridor_pipeline::fleetlog::FleetFormat;
use corridor_pipeline::ingest::mcap::write::McapCompression;
use corridor_pipeline::stats_table::read_decel_table;
use corridor_pipeline::synth::truth_dmu_sigma;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn sample(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample-data").join(p)
}

fn synth(out: &Path, vehicles: u32, hours: f64, cycles: PathBuf, traffic_per_km: f64) {
    let args = Args {
        vehicles,
        hours,
        rate_hz: 20.0,
        seed: 11,
        format: FleetFormat::Parquet,
        out: out.to_path_buf(),
        cycles,
        noise_mps: 0.02,
        dropout_prob: 0.002,
        duplicate_prob: 0.001,
        traffic_per_km,
        mcap_compression: McapCompression::Zstd,
    };
    assert_eq!(run(args, &Global { quiet: true }).unwrap(), 0);
}

/// One bin pair: measured by `corridor stats`, drawn by the generator, and the generator's truth.
#[derive(Debug, Clone, Copy)]
struct Pair {
    bin1: u32,
    bin2: u32,
    count: u64,
    dmu: f64,
    sigma: f64,
    drawn_count: u64,
    drawn_mean: f64,
    drawn_std: f64,
    truth_mu: f64,
    truth_sigma: f64,
}

impl Pair {
    fn line(&self) -> String {
        let pct = |a: f64, b: f64| 100.0 * (a / b - 1.0);
        format!(
            "({:2},{:2}) n={:5} drawn={:5}  dmu={:.4} truth={:.4} ({:+5.2} %) drawn={:.4} ({:+5.2} %)  sigma={:.4} truth={:.4} ({:+5.2} %) drawn={:.4} ({:+5.2} %)",
            self.bin1,
            self.bin2,
            self.count,
            self.drawn_count,
            self.dmu,
            self.truth_mu,
            pct(self.dmu, self.truth_mu),
            self.drawn_mean,
            pct(self.dmu, self.drawn_mean),
            self.sigma,
            self.truth_sigma,
            pct(self.sigma, self.truth_sigma),
            self.drawn_std,
            pct(self.sigma, self.drawn_std),
        )
    }
}

/// Runs `corridor stats` on the synthetic logs in `dir/logs` and joins its table with
/// `truth.parquet` (generator truth and drawn moments per bin pair).
fn measure(dir: &Path) -> Vec<Pair> {
    let out = dir.join("stats");
    // The vehicle partitions only: truth.parquet next to them is not a fleet log.
    let mut cfg = StatsConfig::new(vec![dir.join("logs/vehicle_id=*").to_string_lossy().into_owned()], &out);
    cfg.quiet = true;
    let outcome = run_stats(&cfg).unwrap();
    assert_eq!(outcome.exit_code, 0, "{:?}", outcome.messages);
    let truth = corridor_pipeline::io::read_parquet(&dir.join("logs/truth.parquet")).unwrap();
    let col = |c: &str| truth.column(c).unwrap().as_materialized_series().clone();
    let (b1, b2, n, m, s) = (col("bin1"), col("bin2"), col("drawn_count"), col("drawn_mean_mps2"), col("drawn_std_mps2"));
    let (b1, b2, n, m, s) = (b1.u32().unwrap(), b2.u32().unwrap(), n.u64().unwrap(), m.f64().unwrap(), s.f64().unwrap());
    let mut drawn = BTreeMap::new();
    for i in 0..truth.height() {
        drawn.insert((b1.get(i).unwrap(), b2.get(i).unwrap()), (n.get(i).unwrap(), m.get(i).unwrap(), s.get(i).unwrap()));
    }
    let table = read_decel_table(&out.join("deceleration_stats.parquet")).unwrap();
    table
        .bins
        .iter()
        .map(|b| {
            let (truth_mu, truth_sigma) = truth_dmu_sigma(b.bin1, b.bin2);
            let (drawn_count, drawn_mean, drawn_std) = drawn.get(&(b.bin1, b.bin2)).copied().unwrap_or((0, f64::NAN, f64::NAN));
            Pair { bin1: b.bin1, bin2: b.bin2, count: b.count, dmu: b.dmu_mps2, sigma: b.sigma_mps2, drawn_count, drawn_mean, drawn_std, truth_mu, truth_sigma }
        })
        .collect()
}

/// The bar on every pair with ≥ 1000 decelerations: |dµ/µ − 1| ≤ 3 %, |Σ/σ − 1| ≤ 10 %
/// against the generator's truth. Returns the number of pairs checked.
fn check_truth(pairs: &[Pair]) -> usize {
    let big: Vec<&Pair> = pairs.iter().filter(|p| p.count >= 1000).collect();
    let report: String = big.iter().map(|p| p.line() + "\n").collect();
    eprintln!("bin pairs with >= 1000 decelerations:\n{report}");
    for p in &big {
        assert!((p.dmu / p.truth_mu - 1.0).abs() <= 0.03, "dmu off by more than 3 %:\n{}", p.line());
        assert!((p.sigma / p.truth_sigma - 1.0).abs() <= 0.10, "sigma off by more than 10 %:\n{}", p.line());
    }
    big.len()
}

/// Against the moments of the rates drawn for the same bin pair (sampling error cancels, what
/// is left is the measurement): pairs with ≥ `min_count` decelerations, counts equal within
/// `count_tol`, |dµ/mean − 1| ≤ `mu_tol`, |Σ/std − 1| ≤ `sd_tol`. Returns the pairs checked.
fn check_drawn(pairs: &[Pair], min_count: u64, count_tol: f64, mu_tol: f64, sd_tol: f64) -> usize {
    let sel: Vec<&Pair> = pairs.iter().filter(|p| p.count >= min_count).collect();
    let report: String = sel.iter().map(|p| p.line() + "\n").collect();
    eprintln!("bin pairs with >= {min_count} decelerations:\n{report}");
    for p in &sel {
        assert!((p.count as f64 / p.drawn_count as f64 - 1.0).abs() <= count_tol, "count differs from the drawn count:\n{}", p.line());
        assert!((p.dmu / p.drawn_mean - 1.0).abs() <= mu_tol, "dmu differs from the drawn mean:\n{}", p.line());
        assert!((p.sigma / p.drawn_std - 1.0).abs() <= sd_tol, "sigma differs from the drawn std:\n{}", p.line());
    }
    sel.len()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("corridor-tests-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Small pattern fleet (8 vehicle-hours, ~90 decelerations per pair): the measured moments
/// equal those of the rates drawn for the same events (count exact to 1 %, dµ to 1 %, Σ to 5 %).
#[test]
fn small_pattern_fleet_recovers_the_drawn_rates() {
    let dir = tmp("synth-pattern-small");
    synth(&dir.join("logs"), 4, 2.0, sample("cycles/synthetic/DecelPatterns.vdri"), 0.0);
    let pairs = measure(&dir);
    let checked = check_drawn(&pairs, 50, 0.01, 0.01, 0.05);
    assert_eq!(checked, 4, "the four pattern pairs");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Small VECTO fleet with traffic slow-downs (20 vehicle-hours, the busiest pairs hold 15–30):
/// against the drawn moments of the same pairs, the bar (3 %, 10 %); counts within 10 %
/// (an event whose filtered v1 or v2 lands across a bin edge changes pair).
#[test]
fn small_vecto_fleet_recovers_the_drawn_rates() {
    let dir = tmp("synth-small");
    synth(&dir.join("logs"), 10, 2.0, sample("cycles/vecto"), 0.4);
    assert!(dir.join("logs/truth.parquet").exists() && dir.join("logs/truth.csv").exists());
    let pairs = measure(&dir);
    let checked = check_drawn(&pairs, 15, 0.1, 0.03, 0.10);
    assert!(checked >= 3, "only {checked} bins with >= 15 decelerations");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The check: 160 vehicle-hours on the pattern cycle (11.5 M samples, ~1550
/// decelerations in each of the four pairs), raw deviations from the generator's dµ/Σ within
/// 3 %/10 %. Run: `cargo test --workspace --locked -- --ignored --nocapture synthetic_ground_truth`
/// (~3 min in debug on 2 busy cores).
#[test]
#[ignore = "160 vehicle-hours (minutes in debug); run with --ignored"]
fn synthetic_ground_truth_is_recovered() {
    let dir = tmp("synth-pattern-large");
    synth(&dir.join("logs"), 40, 4.0, sample("cycles/synthetic/DecelPatterns.vdri"), 0.0);
    let pairs = measure(&dir);
    let all: String = pairs.iter().map(|p| p.line() + "\n").collect();
    eprintln!("all bin pairs:\n{all}");
    let checked = check_truth(&pairs);
    assert!(checked >= 4, "only {checked} bin pairs with >= 1000 decelerations");
    check_drawn(&pairs, 1000, 0.01, 0.01, 0.05);
    let _ = std::fs::remove_dir_all(&dir);
}
