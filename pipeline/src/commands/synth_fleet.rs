//! `corridor synth-fleet`: a synthetic fleet with a known deceleration table (see
//! [`crate::synth`] for the driver, vehicle and sensor models and the truth table).
//!
//! Output: `DIR/vehicle_id=V/date=D/part.parquet` (one file per vehicle-day, hive style) or
//! `DIR/vehicle_id=V/date=D/<trip_id>.mcap` (one file per trip), plus `DIR/truth.parquet` and
//! `DIR/truth.csv` (bin1, bin2, v1/v2 bin edges, dmu_mps2, sigma_mps2 and the moments of the
//! rates actually drawn) and `DIR/synth.json` (settings, counts). Written vehicle-day by
//! vehicle-day, so the fleet size is bounded by disk, not memory. Run `corridor stats` on the
//! vehicle partitions (`'DIR/vehicle_id=*'`): `truth.parquet` is not a fleet log and would be
//! rejected (exit code 3) when `DIR` itself is given.

use crate::fleetlog::{FleetFormat, write_traces};
use crate::ingest::Trace;
use crate::ingest::mcap::write::{McapCompression, McapLayout};
use crate::synth::{self, SynthSettings};
use anyhow::Context;
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Number of vehicles.
    #[arg(long, default_value_t = 10)]
    pub vehicles: u32,
    /// Driving hours per vehicle.
    #[arg(long, default_value_t = 1.0)]
    pub hours: f64,
    /// Logging rate, Hz.
    #[arg(long, default_value_t = 20.0)]
    pub rate_hz: f64,
    /// PRNG seed (same seed, same files).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output format.
    #[arg(long, value_enum, default_value = "parquet")]
    pub format: FleetFormat,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Directory of VECTO `.vdri` cycles to drive (each trip picks one at random), or one `.vdri`
    /// file (e.g. `sample-data/cycles/synthetic/DecelPatterns.vdri`, whose few repeated
    /// deceleration patterns fill a few bin pairs fast: the ground-truth recovery check).
    #[arg(long, default_value = "sample-data/cycles/vecto")]
    pub cycles: PathBuf,
    /// Sensor noise σ while moving, m/s.
    #[arg(long, default_value_t = 0.02)]
    pub noise_mps: f64,
    /// Per-sample probability of a dropout of 1–10 samples.
    #[arg(long, default_value_t = 0.002)]
    pub dropout_prob: f64,
    /// Per-sample probability of an exact duplicate sample.
    #[arg(long, default_value_t = 0.001)]
    pub duplicate_prob: f64,
    /// Random traffic slow-downs per km of cruising above 30 km/h.
    #[arg(long, default_value_t = 0.4)]
    pub traffic_per_km: f64,
    /// MCAP chunk compression.
    #[arg(long, value_enum, default_value = "zstd")]
    pub mcap_compression: McapCompression,
}

/// Runs the command.
pub fn run(args: Args, g: &crate::cli::Global) -> anyhow::Result<i32> {
    let set = SynthSettings {
        vehicles: args.vehicles,
        hours: args.hours,
        rate_hz: args.rate_hz,
        seed: args.seed,
        noise_mps: args.noise_mps,
        dropout_prob: args.dropout_prob,
        duplicate_prob: args.duplicate_prob,
        traffic_per_km: args.traffic_per_km,
        ..SynthSettings::default()
    };
    set.validate()?;
    let mut paths: Vec<PathBuf> = if args.cycles.is_file() {
        vec![args.cycles.clone()]
    } else {
        std::fs::read_dir(&args.cycles)
            .with_context(|| format!("{}: cannot list VECTO cycles", args.cycles.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "vdri"))
            .collect()
    };
    paths.sort();
    anyhow::ensure!(!paths.is_empty(), "{}: no .vdri cycles", args.cycles.display());
    let cycles = paths.iter().map(|p| synth::read_vecto(p)).collect::<Result<Vec<_>, _>>()?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("{}: cannot create", args.out.display()))?;
    let layout = McapLayout { compression: args.mcap_compression, ..McapLayout::default() };

    let days_per_vehicle = (set.hours / set.day_hours).ceil() as u64;
    let pb = if g.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(u64::from(set.vehicles) * days_per_vehicle) };
    pb.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} vehicle-days, {msg} [{elapsed_precise}, eta {eta}]")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let samples = AtomicU64::new(0);
    let files = AtomicU64::new(0);
    // Vehicles in groups of one per thread. Not one flat `into_par_iter`: a rayon worker that
    // waits for polars' own thread pool (the Parquet writer) steals further vehicles meanwhile,
    // so a flat loop starts every vehicle at once and holds a vehicle-day of samples for each
    // (40 vehicles × 4 h: 1.1 GB peak). Grouped, at most one group's vehicle-days are in memory.
    let group = rayon::current_num_threads().max(1);
    let vehicle_ids: Vec<u32> = (0..set.vehicles).collect();
    let mut results = Vec::with_capacity(vehicle_ids.len());
    for ids in vehicle_ids.chunks(group) {
        let part = ids
            .par_iter()
            .map(|&vi| {
                synth::generate_vehicle(&set, &cycles, vi, |day| {
                    let dir = args.out.join(format!("vehicle_id={}", day.vehicle_id)).join(format!("date={}", day.date));
                    let traces: Vec<Trace> = day
                        .trips
                        .into_iter()
                        .filter(|t| !t.ts_us.is_empty())
                        .map(|t| Trace { vehicle_id: day.vehicle_id.clone(), trip_id: t.trip_id, ts_us: t.ts_us, speed_mps: t.speed_mps })
                        .collect();
                    let n: u64 = traces.iter().map(|t| t.ts_us.len() as u64).sum();
                    if args.format == FleetFormat::Parquet {
                        write_traces(&dir.join("part.parquet"), &traces, args.format, layout, &set)?;
                        files.fetch_add(1, Ordering::Relaxed);
                    } else {
                        for t in &traces {
                            write_traces(&dir.join(format!("{}.mcap", t.trip_id)), std::slice::from_ref(t), args.format, layout, &set)?;
                            files.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    let total = samples.fetch_add(n, Ordering::Relaxed) + n;
                    pb.set_message(format!("{:.1} M samples", total as f64 * 1e-6));
                    pb.inc(1);
                    Ok(())
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        results.extend(part);
    }
    pb.finish_and_clear();
    let mut drawn = results.first().map(|r| r.0.clone()).context("no vehicles")?;
    for r in &results[1..] {
        synth::merge_drawn(&mut drawn, &r.0);
    }
    let mut truth = synth::truth_frame(&drawn)?;
    crate::io::write_parquet(&args.out.join("truth.parquet"), &mut truth, &crate::fleetlog::metadata(&set))?;
    let mut csv = String::from("bin1,bin2,v1_lo_kmh,v1_hi_kmh,v2_lo_kmh,v2_hi_kmh,dmu_mps2,sigma_mps2,drawn_count,drawn_mean_mps2,drawn_std_mps2\n");
    let n = (synth::TOP_KMH / synth::BIN_KMH) as u32;
    for b1 in 0..n {
        for b2 in 0..b1 {
            let (mu, sd) = synth::truth_dmu_sigma(b1, b2);
            let d = drawn[b1 as usize][b2 as usize];
            let c = d.count as f64;
            let (m, s) = if d.count > 1 { (d.sum / c, ((d.sum_sq - d.sum * d.sum / c) / (c - 1.0)).max(0.0).sqrt()) } else { (f64::NAN, f64::NAN) };
            csv.push_str(&format!("{b1},{b2},{},{},{},{},{mu:.6},{sd:.6},{},{m:.6},{s:.6}\n", b1 * 5, b1 * 5 + 5, b2 * 5, b2 * 5 + 5, d.count));
        }
    }
    crate::io::write_text(&args.out.join("truth.csv"), &csv)?;
    let summary = serde_json::json!({
        "settings": set,
        "format": args.format,
        "samples": samples.load(Ordering::Relaxed),
        "files": files.load(Ordering::Relaxed),
        "decelerations_drawn": drawn.iter().flatten().map(|d| d.count).sum::<u64>(),
    });
    crate::io::write_json(&args.out.join("synth.json"), &summary)?;
    if !g.quiet {
        eprintln!("wrote {} samples in {} files to {}", samples.load(Ordering::Relaxed), files.load(Ordering::Relaxed), args.out.display());
    }
    Ok(0)
}
