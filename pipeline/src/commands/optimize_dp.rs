//! `corridor optimize dp`: the chapter 5 scenario study (thesis table 5.2, figures 5.7, 5.8).
//! For each scenario `dv:nsigma:neutral` it builds the chapter 5 corridor, solves the
//! fuel-optimal DP at the benchmark's trip time and writes, under `--out DIR`:
//!
//! - `savings.parquet` / `savings.md`: one row per scenario (table `dp_savings`);
//! - `<dv>_<nsigma>_<neutral|gear>/corridor.parquet`, `trajectory.parquet` (table
//!   `dp_trajectory`) and `trajectory.svg` (figure 5.7).
//!
//! The logic lives in [`crate::study_dp`] and `corridor_optimizer::dp`.

use crate::study_dp::{self, Scenario, ScenarioResult, StudyInputs, StudySettings};
use anyhow::Context;
use corridor_optimizer::dp::{DpSettings, DpStatus, Mode};
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Reference cycle: VECTO `.vdri` distance cycle or a `reference_cycle` Parquet table.
    #[arg(long)]
    pub cycle: PathBuf,
    /// Deceleration statistics (`deceleration_stats.parquet` of `corridor stats`).
    #[arg(long)]
    pub stats: PathBuf,
    /// Vehicle preset name (thesis-ch5, vecto-40t-longhaul, vecto-12t-delivery) or a TOML file;
    /// it needs a powertrain.
    #[arg(long, default_value = "thesis-ch5")]
    pub vehicle: String,
    /// Scenarios `dv_kmh:nsigma:neutral(yes|no)`, comma separated. Default: thesis table 5.2.
    #[arg(long, default_value = "1:0.1:no,2:1:no,4:1:no,2:1:yes,4:1:yes")]
    pub scenarios: String,
    /// The benchmark scenario: solved with `--beta`; every other scenario gets its β from a
    /// root search so that its trip time equals the benchmark's.
    #[arg(long, default_value = "1:0.1:no")]
    pub benchmark: String,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Time weight β of the benchmark, g/s (objective Σ m_f + β t, eq. 5.17).
    #[arg(long, default_value_t = 1.0)]
    pub beta: f64,
    /// Stage length ∆s, m (thesis 10).
    #[arg(long, default_value_t = 10.0)]
    pub ds_m: f64,
    /// Speed grid step ∆v, m/s (thesis 0.1).
    #[arg(long, default_value_t = 0.1)]
    pub dv_mps: f64,
    /// Stop speed of the chapter 5 corridor, km/h (thesis 10: starts and stops at 10 km/h).
    #[arg(long, default_value_t = 10.0)]
    pub stop_speed_kmh: f64,
    /// Fraction of maximum power for the lower bound after a rise (thesis chapter 5: 0.6).
    #[arg(long, default_value_t = 0.6)]
    pub accel_power_fraction: f64,
    /// Keep the chapter 5 lower bound where even full power cannot follow it (by default it is
    /// lowered to the full-power envelope there, the corridor builder's `repair_lower_bound`:
    /// Urban Delivery asks 84 km/h on a 4.3 % climb, ≈ 335 kW for the 250 kW truck).
    #[arg(long)]
    pub no_repair_lower_bound: bool,
    /// Equal trip time tolerance, % (issue: 0.1).
    #[arg(long, default_value_t = 0.1)]
    pub time_tol_pct: f64,
    /// Largest number of DP solves in one β search.
    #[arg(long, default_value_t = 40)]
    pub max_beta_iter: usize,
    /// Optional TOML file with `DpSettings` fields (ds_m, dv_mps, beta_gps, allow_gear_coasting,
    /// allow_gear_change, max_gear_step, end_speed_mps, parallel); flags given explicitly
    /// override it only where they differ from their defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Do not write the per-scenario SVG figures.
    #[arg(long)]
    pub no_svg: bool,
}

fn dp_settings(a: &Args) -> anyhow::Result<DpSettings> {
    let mut s = match &a.config {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            toml::from_str::<DpSettings>(&text).with_context(|| format!("{}: not a DpSettings TOML", p.display()))?
        }
        None => DpSettings::default(),
    };
    let d = DpSettings::default();
    if a.beta != d.beta_gps || a.config.is_none() {
        s.beta_gps = a.beta;
    }
    if a.ds_m != d.ds_m || a.config.is_none() {
        s.ds_m = a.ds_m;
    }
    if a.dv_mps != d.dv_mps || a.config.is_none() {
        s.dv_mps = a.dv_mps;
    }
    s.validate()?;
    Ok(s)
}

/// Runs the command.
pub fn run(a: Args, g: &crate::cli::Global) -> anyhow::Result<i32> {
    let scenarios = Scenario::parse_list(&a.scenarios).map_err(anyhow::Error::msg)?;
    if scenarios.is_empty() {
        anyhow::bail!("--scenarios is empty");
    }
    let benchmark = Scenario::parse(&a.benchmark).map_err(anyhow::Error::msg)?;
    if !(a.time_tol_pct.is_finite() && a.time_tol_pct > 0.0) {
        anyhow::bail!("--time-tol-pct must be > 0, got {}", a.time_tol_pct);
    }
    let settings = StudySettings {
        dp: dp_settings(&a)?,
        scenarios,
        benchmark,
        time_rel_tol: a.time_tol_pct / 100.0,
        max_beta_iter: a.max_beta_iter.max(1),
        stop_speed_kmh: a.stop_speed_kmh,
        accel_power_fraction: a.accel_power_fraction,
        repair_lower_bound: !a.no_repair_lower_bound,
    };
    let cycle = super::read_cycle(&a.cycle)?;
    let stats = super::read_stats(&a.stats)?;
    let vehicle = super::load_vehicle(&a.vehicle)?;
    let inputs = StudyInputs { cycle: &cycle, stats: &stats, vehicle: &vehicle };
    let n_total = settings.scenarios.len() + usize::from(!settings.scenarios.contains(&settings.benchmark));
    let bar = if g.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(n_total as u64) };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} dp [{bar:30}] {pos}/{len} scenarios {elapsed} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message(settings.benchmark.label());
    let t0 = std::time::Instant::now();
    let results = study_dp::run_study(&inputs, &settings, |r| {
        bar.inc(1);
        bar.set_message(format!("{}: {} in {:.1} s", r.scenario.label(), r.solution.status.as_str(), r.solve_time_s));
    })?;
    bar.finish_and_clear();
    let study_time_s = t0.elapsed().as_secs_f64();

    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let settings_json = serde_json::to_string(&serde_json::json!({
        "study": &settings,
        "cycle": a.cycle.display().to_string(),
        "stats": a.stats.display().to_string(),
        "vehicle": &a.vehicle,
    }))?;
    let bench = results.iter().find(|r| r.benchmark);
    let density = vehicle.powertrain.as_ref().map_or(0.832, |p| p.fuel_density_kg_per_l);
    let mut rows = Vec::new();
    for r in &results {
        let dir = a.out.join(r.scenario.dir_name());
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        crate::corridor::write_corridor(&dir.join("corridor.parquet"), &r.corridor, settings_json.clone())?;
        let mut df = study_dp::trajectory_frame(&r.solution.trajectory)?;
        crate::io::write_parquet(&dir.join("trajectory.parquet"), &mut df, &metadata(&corridor_schemas::DP_TRAJECTORY, &settings_json))?;
        if !a.no_svg && r.solution.status == DpStatus::Solved {
            let title = format!("{} — {} (fuel {:.0} g, {:.0} s)", cycle.name, r.scenario.label(), r.solution.fuel_g, r.solution.trip_time_s);
            let other = bench.filter(|b| !r.benchmark && b.solution.status == DpStatus::Solved).map(|b| &b.solution);
            crate::io::write_text(&dir.join("trajectory.svg"), &study_dp::trajectory_svg(&title, &r.corridor, &r.solution, other))?;
        }
        let sim = if r.solution.status == DpStatus::Solved { study_dp::simulate_solution(&vehicle, &r.corridor, &r.solution).ok() } else { None };
        rows.push(Row::new(r, sim, density));
    }
    let mut df = savings_frame(&rows)?;
    crate::io::write_parquet(&a.out.join("savings.parquet"), &mut df, &metadata(&corridor_schemas::DP_SAVINGS, &settings_json))?;
    crate::io::write_text(&a.out.join("savings.md"), &savings_markdown(&cycle.name, &vehicle.name, &settings, &rows, study_time_s))?;
    if !g.quiet {
        eprint!("{}", savings_markdown(&cycle.name, &vehicle.name, &settings, &rows, study_time_s));
        eprintln!("peak memory: {}", peak_memory().map_or("n/a".into(), |kb| format!("{:.0} MB", kb as f64 / 1024.0)));
        eprintln!("wrote {}", a.out.display());
    }
    let all_ok = rows.iter().all(|r| r.status == "solved");
    Ok(if all_ok { 0 } else { 3 })
}

fn metadata(table: &corridor_schemas::Table, settings_json: &str) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert(corridor_schemas::META_SETTINGS.to_string(), settings_json.to_string());
    m.insert(corridor_schemas::META_SCHEMA.to_string(), format!("{}/{}", table.name, table.version));
    m.insert(corridor_schemas::META_TOOL_VERSION.to_string(), env!("CARGO_PKG_VERSION").to_string());
    m
}

/// Peak resident memory of this process (VmHWM), kB (Linux only).
pub fn peak_memory() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines().find(|l| l.starts_with("VmHWM:"))?.split_whitespace().nth(1)?.parse().ok()
}

/// One row of the savings table.
#[derive(Debug, Clone)]
pub struct Row {
    pub scenario: Scenario,
    pub benchmark: bool,
    pub status: &'static str,
    pub infeasible_at_m: f64,
    pub fuel_g: f64,
    pub fuel_l_per_100km: f64,
    pub trip_time_s: f64,
    pub distance_m: f64,
    pub beta: f64,
    pub beta_iterations: u32,
    pub time_error_pct: f64,
    pub savings_pct: f64,
    pub dp_cost: f64,
    pub neutral_share: f64,
    pub gear_coast_share: f64,
    pub gear_changes: u32,
    pub solve_time_s: f64,
    pub n_states: u64,
    /// Forward simulator: fuel, g, and energy flows, J (NaN when not simulated).
    pub sim_fuel_g: f64,
    pub energy: [(&'static str, f64); 12],
}

impl Row {
    pub fn new(r: &ScenarioResult, sim: Option<corridor_optimizer::sim::SimResult>, density: f64) -> Row {
        let s = &r.solution;
        let solved = s.status == DpStatus::Solved;
        let nan = f64::NAN;
        let e = sim.as_ref().map(|x| x.totals.energy_j);
        let ev = |f: fn(&corridor_optimizer::sim::EnergyJ) -> f64| e.as_ref().map_or(nan, f);
        Row {
            scenario: r.scenario,
            benchmark: r.benchmark,
            status: study_dp::row_status(r),
            infeasible_at_m: match s.status {
                DpStatus::Infeasible { at_s_m } => at_s_m,
                _ => nan,
            },
            fuel_g: if solved { s.fuel_g } else { nan },
            fuel_l_per_100km: if solved { study_dp::l_per_100km(s.fuel_g, s.distance_m, density) } else { nan },
            trip_time_s: if solved { s.trip_time_s } else { nan },
            distance_m: s.distance_m,
            beta: s.beta_gps,
            beta_iterations: r.calibration.as_ref().map_or(1, |c| c.iterations as u32),
            time_error_pct: r.calibration.as_ref().map_or(0.0, |c| 100.0 * c.time_error_rel),
            savings_pct: r.savings_pct,
            dp_cost: if solved { s.dp_cost } else { nan },
            neutral_share: s.distance_share(Mode::CoastNeutral),
            gear_coast_share: s.distance_share(Mode::CoastGear),
            gear_changes: s.gear_changes() as u32,
            solve_time_s: r.solve_time_s,
            n_states: s.n_states as u64,
            sim_fuel_g: sim.as_ref().map_or(nan, |x| x.totals.fuel_g),
            energy: [
                ("traction", ev(|e| e.traction)),
                ("air", ev(|e| e.air)),
                ("rolling", ev(|e| e.rolling)),
                ("grade", ev(|e| e.grade)),
                ("braking", ev(|e| e.braking)),
                ("engine_drag", ev(|e| e.engine_drag)),
                ("gearbox", ev(|e| e.gearbox)),
                ("axle", ev(|e| e.axle)),
                ("idle", ev(|e| e.idle)),
                ("gear_change", ev(|e| e.gear_change)),
                ("fuel", ev(|e| e.fuel)),
                ("combustion", ev(|e| e.combustion)),
            ],
        }
    }
}

/// The `dp_savings` table.
pub fn savings_frame(rows: &[Row]) -> anyhow::Result<DataFrame> {
    let f = |g: fn(&Row) -> f64| rows.iter().map(g).collect::<Vec<f64>>();
    let mut df = df!(
        "dv_kmh" => f(|r| r.scenario.dv_kmh),
        "nsigma" => f(|r| r.scenario.nsigma),
        "neutral" => rows.iter().map(|r| r.scenario.neutral).collect::<Vec<bool>>(),
        "benchmark" => rows.iter().map(|r| r.benchmark).collect::<Vec<bool>>(),
        "status" => rows.iter().map(|r| r.status).collect::<Vec<&str>>(),
        "infeasible_at_m" => f(|r| r.infeasible_at_m),
        "fuel_g" => f(|r| r.fuel_g),
        "fuel_l_per_100km" => f(|r| r.fuel_l_per_100km),
        "trip_time_s" => f(|r| r.trip_time_s),
        "distance_m" => f(|r| r.distance_m),
        "beta" => f(|r| r.beta),
        "beta_iterations" => rows.iter().map(|r| r.beta_iterations).collect::<Vec<u32>>(),
        "time_error_pct" => f(|r| r.time_error_pct),
        "savings_pct" => f(|r| r.savings_pct),
        "dp_cost" => f(|r| r.dp_cost),
        "neutral_share" => f(|r| r.neutral_share),
        "gear_coast_share" => f(|r| r.gear_coast_share),
        "gear_changes" => rows.iter().map(|r| r.gear_changes).collect::<Vec<u32>>(),
        "solve_time_s" => f(|r| r.solve_time_s),
        "n_states" => rows.iter().map(|r| r.n_states).collect::<Vec<u64>>(),
        "sim_fuel_g" => f(|r| r.sim_fuel_g),
    )?;
    for k in 0..12 {
        let name = format!("energy_{}_j", rows.first().map_or("", |r| r.energy[k].0));
        let col = Column::new(name.into(), rows.iter().map(|r| r.energy[k].1).collect::<Vec<f64>>());
        df.with_column(col)?;
    }
    Ok(df)
}

/// `savings.md`: table 5.2 with the thesis's numbers beside ours, and figure 5.8 as a table.
pub fn savings_markdown(cycle: &str, vehicle: &str, st: &StudySettings, rows: &[Row], study_time_s: f64) -> String {
    use std::fmt::Write as _;
    let mut md = String::new();
    let _ = writeln!(md, "# DP fuel savings at equal trip time — {cycle}, {vehicle}\n");
    let _ = writeln!(
        md,
        "Thesis chapter 5, table 5.2. Grid ∆s = {} m, ∆v = {} m/s; benchmark {} with β = {} g/s; other rows with β from a root search on the trip time (tolerance {} %). Stops at {} km/h, lower bound after rises at {:.0} % power{}.\n",
        st.dp.ds_m,
        st.dp.dv_mps,
        st.benchmark.label(),
        st.dp.beta_gps,
        100.0 * st.time_rel_tol,
        st.stop_speed_kmh,
        100.0 * st.accel_power_fraction,
        if st.repair_lower_bound { ", lowered to the full-power envelope where full power cannot follow it" } else { "" }
    );
    let _ = writeln!(md, "| v∆ km/h | nΣ | neutral | status | fuel g | l/100 km | trip time s | time err % | β g/s | β solves | savings % | thesis % | neutral share | gear-coast share | gear changes | solve s |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let thesis = study_dp::TABLE_5_2.iter().position(|s| *s == r.scenario).map_or("–".to_string(), |i| format!("{:.1}", study_dp::THESIS_SAVINGS_PCT[i]));
        let _ = writeln!(
            md,
            "| {} | {} | {} | {}{} | {:.1} | {:.2} | {:.1} | {:.3} | {:.3} | {} | {:.1} | {} | {:.3} | {:.3} | {} | {:.1} |",
            r.scenario.dv_kmh,
            r.scenario.nsigma,
            if r.scenario.neutral { "yes" } else { "no" },
            if r.infeasible_at_m.is_finite() { format!("{} at {:.0} m", r.status, r.infeasible_at_m) } else { r.status.to_string() },
            if r.benchmark { " (benchmark)" } else { "" },
            r.fuel_g,
            r.fuel_l_per_100km,
            r.trip_time_s,
            r.time_error_pct,
            r.beta,
            r.beta_iterations,
            r.savings_pct,
            thesis,
            r.neutral_share,
            r.gear_coast_share,
            r.gear_changes,
            r.solve_time_s
        );
    }
    let _ = writeln!(md, "\n## Energy flows from the forward simulator (figure 5.8), MJ\n");
    let _ = write!(md, "| v∆ | nΣ | neutral | sim fuel g |");
    let names: Vec<&str> = rows.first().map_or(Vec::new(), |r| r.energy.iter().map(|e| e.0).collect());
    for n in &names {
        let _ = write!(md, " {n} |");
    }
    let _ = writeln!(md);
    let _ = writeln!(md, "|---|---|---|---|{}", "---|".repeat(names.len()));
    for r in rows {
        let _ = write!(md, "| {} | {} | {} | {:.1} |", r.scenario.dv_kmh, r.scenario.nsigma, if r.scenario.neutral { "yes" } else { "no" }, r.sim_fuel_g);
        for e in &r.energy {
            let _ = write!(md, " {:.2} |", e.1 / 1e6);
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(md, "\nWhole study: {study_time_s:.1} s.");
    md
}
