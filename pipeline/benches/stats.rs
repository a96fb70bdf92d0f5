//! Benchmark of `corridor stats` end to end against a bare polars scan of the same columns
//! (issue 2, point 9). Run: `cargo bench -p corridor-pipeline --bench stats [-- VEHICLES HOURS]`.
//!
//! Data: a fixed-seed synthetic fleet, one Parquet file per vehicle-hour at 20 Hz with the
//! default columns (`vehicle_id`, `trip_id`, `ts_us`, `speed_mps`): cruising with small
//! fluctuations, decelerations between random target speeds, accelerations, stops. Both
//! measurements read the same files; each is repeated and the best run is reported, as
//! samples per second, with their ratio (end-to-end / bare scan).

use corridor_pipeline::commands::stats::{run_stats, StatsConfig};
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// xorshift64*: small, fixed-seed, good enough for test signals.
struct Rng(u64);
impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn synth_trip(rng: &mut Rng, n: usize) -> Vec<f64> {
    let mut v = Vec::with_capacity(n);
    let (mut speed, mut target): (f64, f64) = (0.0, 15.0);
    let mut hold = 0usize;
    for _ in 0..n {
        if hold == 0 && (speed - target).abs() < 0.05 {
            hold = 200 + (rng.next_f64() * 2400.0) as usize;
        }
        if hold > 0 {
            hold -= 1;
            if hold == 0 {
                target = if rng.next_f64() < 0.15 { 0.0 } else { 2.0 + rng.next_f64() * 23.0 };
            }
        }
        let rate = if target < speed { 0.3 + 0.9 * rng.next_f64() } else { 0.4 };
        let step = rate / 20.0;
        speed = if target < speed { (speed - step).max(target) } else { (speed + step).min(target) };
        let noise = 0.02 * (rng.next_f64() - 0.5);
        v.push((speed + noise).max(0.0));
    }
    v
}

fn write_fleet(dir: &Path, vehicles: usize, hours: usize) -> usize {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let n = hours * 3600 * 20;
    let mut total = 0;
    for k in 0..vehicles {
        let vid = format!("truck-{k:03}");
        let speed = synth_trip(&mut rng, n);
        let ts: Vec<i64> = (0..n as i64).map(|i| 1_700_000_000_000_000 + i * 50_000).collect();
        let mut df = df!("vehicle_id" => vec![vid.as_str(); n], "trip_id" => vec!["t1"; n], "ts_us" => ts, "speed_mps" => speed).unwrap();
        corridor_pipeline::io::write_parquet(&dir.join(format!("{vid}.parquet")), &mut df, &BTreeMap::new()).unwrap();
        total += n;
    }
    total
}

fn best_of<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..reps {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    (best, last.unwrap())
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let vehicles: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(24);
    let hours: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(2);
    let dir = std::env::temp_dir().join(format!("corridor-bench-stats-{vehicles}x{hours}"));
    let _ = std::fs::remove_dir_all(&dir);
    let samples = write_fleet(&dir.join("logs"), vehicles, hours);
    let bytes: u64 = std::fs::read_dir(dir.join("logs")).unwrap().map(|e| e.unwrap().metadata().unwrap().len()).sum();
    let threads = rayon::current_num_threads();
    println!("fleet: {vehicles} vehicles x {hours} h at 20 Hz = {samples} samples, {:.1} MB Parquet; {threads} threads", bytes as f64 / 1e6);

    let glob = format!("{}/*.parquet", dir.join("logs").display());
    let (t_scan, rows) = best_of(3, || {
        let lf = LazyFrame::scan_parquet(PlRefPath::new(glob.as_str()), ScanArgsParquet::default()).unwrap();
        lf.select([col("vehicle_id"), col("trip_id"), col("ts_us"), col("speed_mps")]).collect().unwrap().height()
    });
    assert_eq!(rows, samples);
    let files: Vec<_> = std::fs::read_dir(dir.join("logs")).unwrap().map(|e| e.unwrap().path()).collect();
    let st = corridor_pipeline::ingest::parquet::ParquetSettings::default();
    let (t_ingest, n_ingest) = best_of(3, || {
        use rayon::prelude::*;
        files.par_iter().map(|p| corridor_pipeline::ingest::parquet::read_parquet_traces_with(p, &st, false).unwrap().traces[0].ts_us.len()).sum::<usize>()
    });
    assert_eq!(n_ingest, samples);
    // Stage breakdown on traces already in memory (all threads, as in the run).
    let traces: Vec<corridor_pipeline::ingest::Trace> = {
        use rayon::prelude::*;
        files.par_iter().flat_map(|p| corridor_pipeline::ingest::parquet::read_parquet_traces_with(p, &st, false).unwrap().traces).collect()
    };
    let ch3 = corridor_pipeline::chapter3::Chapter3Settings::default();
    let (t_segment, segments) = best_of(3, || {
        use rayon::prelude::*;
        traces.par_iter().flat_map(|t| corridor_pipeline::segment::segment_trace(t, &ch3.segment).unwrap().0).collect::<Vec<_>>()
    });
    let (t_filter, filtered) = best_of(3, || {
        use rayon::prelude::*;
        segments
            .par_iter()
            .map(|s| match corridor_pipeline::filter::filter_segment(s, &ch3.filter).unwrap() {
                corridor_pipeline::filter::FilterOutcome::Filtered(v) => v,
                _ => s.speed_mps.clone(),
            })
            .collect::<Vec<_>>()
    });
    let (t_detect, n_detect) = best_of(3, || {
        use rayon::prelude::*;
        segments
            .par_iter()
            .zip(&filtered)
            .map(|(s, f)| {
                let (mut out, mut counts) = (Vec::new(), corridor_pipeline::detect::DetectCounts::default());
                corridor_pipeline::detect::detect_segment(s, f, &ch3.detect, &mut out, &mut counts);
                out.len()
            })
            .sum::<usize>()
    });
    let (t_chapter3, _) = best_of(3, || {
        use rayon::prelude::*;
        traces.par_iter().map(|t| corridor_pipeline::chapter3::process_trace(t, &ch3, false).unwrap().decelerations.len()).sum::<usize>()
    });
    drop((traces, segments, filtered));
    let cfg = StatsConfig::new(vec![dir.join("logs").display().to_string()], dir.join("out"));
    let (t_stats, outcome) = best_of(3, || run_stats(&cfg).unwrap());
    assert_eq!(outcome.exit_code, 0);
    let scan_rate = samples as f64 / t_scan;
    let stats_rate = samples as f64 / t_stats;
    println!("bare polars scan (4 columns, collect): {t_scan:.3} s  {:.2} M samples/s", scan_rate / 1e6);
    println!("ingest only (read_parquet_traces):     {t_ingest:.3} s  {:.2} M samples/s", samples as f64 / t_ingest / 1e6);
    let stage = |name: &str, t: f64| println!("  {name:<37}{t:.3} s  {:.2} M samples/s", samples as f64 / t / 1e6);
    stage("stage: segment + resample", t_segment);
    stage("stage: filtfilt", t_filter);
    stage(&format!("stage: detect ({n_detect} decelerations)"), t_detect);
    stage("chapter 3 per trip (process_trace)", t_chapter3);
    println!(
        "corridor stats end to end:             {t_stats:.3} s  {:.2} M samples/s  ({} decelerations)",
        stats_rate / 1e6,
        outcome.table.total_count()
    );
    println!("ratio end-to-end / bare scan: {:.2}", stats_rate / scan_rate);
    let _ = std::fs::remove_dir_all(&dir);
}
