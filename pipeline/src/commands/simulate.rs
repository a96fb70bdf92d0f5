//! `corridor simulate`: forward-simulates a truck on a reference cycle with the reference driver
//! (full power to the target speed, hold, decelerate to the next lower target at dµ, brake to
//! stops; documented gear rule — see `corridor_optimizer::sim`).
//!
//! Inputs: a reference cycle (VECTO `.vdri`) and a vehicle preset or TOML file.
//! Outputs (the issue 3 contract): `DIR/summary.json` with `distance_m`, `time_s`, `fuel_g`,
//! `fuel_l_per_100km` and `energy_j` {`traction`, `air`, `rolling`, `grade`, `braking`,
//! `engine_drag`, `gearbox`, `axle`, `idle`, `gear_change`, …} (losses positive, `grade` = change
//! of potential energy), and `DIR/trajectory.parquet` (table `sim_trajectory`).

use anyhow::{Context, bail};
use corridor_optimizer::cycle::ReferenceCycle;
use corridor_optimizer::sim::{self, DecelRule, SimSettings, SimStatus};
use polars::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Reference cycle: a VECTO distance cycle `.vdri` (`<s>,<v>,<grad>,<stop>`: m, km/h, %, s).
    #[arg(long)]
    pub cycle: PathBuf,
    /// Vehicle: a built-in preset (thesis-ch4, thesis-ch5, vecto-40t-longhaul,
    /// vecto-12t-delivery) or a TOML file (may name `base = "<preset>"` and override fields).
    #[arg(long)]
    pub vehicle: String,
    /// Total vehicle mass, kg (overrides the preset's mass). Default: the preset's.
    #[arg(long)]
    pub mass_kg: Option<f64>,
    /// Output directory (created): summary.json, trajectory.parquet.
    #[arg(long)]
    pub out: PathBuf,
    /// Distance step of the simulation, m.
    #[arg(long, default_value_t = 1.0)]
    pub ds_m: f64,
    /// Deceleration rate of the reference driver ahead of speed drops and stops, m/s².
    #[arg(long, default_value_t = 0.5)]
    pub decel_mps2: f64,
}

/// `summary.json`.
#[derive(Debug, Serialize)]
pub struct Summary {
    pub cycle: String,
    pub vehicle: String,
    pub mass_kg: f64,
    pub status: String,
    pub distance_m: f64,
    pub time_s: f64,
    pub fuel_g: f64,
    pub fuel_l_per_100km: f64,
    pub gear_change_fuel_g: f64,
    pub n_gear_changes: usize,
    pub max_speed_above_target_mps: f64,
    pub off_map_steps: usize,
    /// J; losses positive; `grade` and `kinetic` are signed changes of potential and kinetic
    /// energy; `fuel` is the chemical energy of the fuel; `balance_residual` = traction − rest.
    pub energy_j: BTreeMap<String, f64>,
    pub settings: SimSettings,
}

/// Runs the simulation and returns the summary and the trajectory table.
pub fn simulate(args: &Args) -> anyhow::Result<(Summary, DataFrame)> {
    let cycle = ReferenceCycle::from_vdri_file(&args.cycle)?;
    let mut vehicle = super::load_vehicle(&args.vehicle)?;
    if let Some(m) = args.mass_kg {
        if !(m.is_finite() && m > 0.0) {
            bail!("--mass-kg must be > 0, got {m}");
        }
        vehicle = vehicle.with_mass(m);
    }
    let settings = SimSettings {
        ds_m: args.ds_m,
        decel: DecelRule::Constant { rate_mps2: args.decel_mps2 },
        ..Default::default()
    };
    let plan = sim::reference_plan(&cycle, &settings)?;
    let r = sim::simulate(&vehicle, &plan, &settings)?;
    let t = &r.totals;
    let e = &t.energy_j;
    let energy: BTreeMap<String, f64> = [
        ("traction", e.traction),
        ("air", e.air),
        ("rolling", e.rolling),
        ("grade", e.grade),
        ("braking", e.braking),
        ("engine_drag", e.engine_drag),
        ("gearbox", e.gearbox),
        ("axle", e.axle),
        ("idle", e.idle),
        ("gear_change", e.gear_change),
        ("clutch", e.clutch),
        ("kinetic", e.kinetic),
        ("fuel", e.fuel),
        ("combustion", e.combustion),
        ("balance_residual", e.residual()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    let status = match &r.status {
        SimStatus::Completed => "completed".to_string(),
        SimStatus::Stalled { at_s_m } => format!("stalled at {at_s_m:.0} m"),
    };
    let summary = Summary {
        cycle: cycle.name.clone(),
        vehicle: vehicle.name.clone(),
        mass_kg: vehicle.force.mass_kg,
        status,
        distance_m: t.distance_m,
        time_s: t.time_s,
        fuel_g: t.fuel_g,
        fuel_l_per_100km: t.fuel_l_per_100km,
        gear_change_fuel_g: t.gear_change_fuel_g,
        n_gear_changes: t.n_gear_changes,
        max_speed_above_target_mps: t.max_speed_above_target_mps,
        off_map_steps: t.off_map_steps,
        energy_j: energy,
        settings: settings.clone(),
    };
    let tr = &r.trajectory;
    let mode: Vec<String> = tr.mode.iter().map(|m| format!("{m:?}").to_lowercase()).collect();
    let rpm: Vec<f64> = tr.engine_speed_radps.iter().map(|w| w * 30.0 / std::f64::consts::PI).collect();
    let df = DataFrame::new_infer_height(vec![
        Column::new("s_m".into(), &tr.s_m),
        Column::new("t_s".into(), &tr.t_s),
        Column::new("v_mps".into(), &tr.v_mps),
        Column::new("v_target_mps".into(), &tr.v_target_mps),
        Column::new("grade".into(), &tr.grade),
        Column::new("alt_m".into(), &tr.alt_m),
        Column::new("gear".into(), &tr.gear),
        Column::new("mode".into(), mode),
        Column::new("engine_speed_rpm".into(), rpm),
        Column::new("t_fw_nm".into(), &tr.t_fw_nm),
        Column::new("f_traction_n".into(), &tr.f_traction_n),
        Column::new("f_brake_n".into(), &tr.f_brake_n),
        Column::new("fuel_g".into(), &tr.fuel_g),
    ])?;
    Ok((summary, df))
}

/// Runs the command.
pub fn run(args: Args, g: &crate::cli::Global) -> anyhow::Result<i32> {
    let (summary, mut df) = simulate(&args)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut md = BTreeMap::new();
    md.insert(corridor_schemas::META_SETTINGS.to_string(), serde_json::to_string(&serde_json::json!({
        "cycle": args.cycle.display().to_string(),
        "vehicle": args.vehicle,
        "mass_kg": summary.mass_kg,
        "sim": summary.settings,
    }))?);
    md.insert(
        corridor_schemas::META_SCHEMA.to_string(),
        format!("{}/{}", corridor_schemas::SIM_TRAJECTORY.name, corridor_schemas::SIM_TRAJECTORY.version),
    );
    md.insert(corridor_schemas::META_TOOL_VERSION.to_string(), env!("CARGO_PKG_VERSION").to_string());
    crate::io::write_parquet(&args.out.join("trajectory.parquet"), &mut df, &md)?;
    crate::io::write_json(&args.out.join("summary.json"), &summary)?;
    // the summary goes to stdout (it is the command's result), not to the quiet-able stderr
    let _ = g;
    let e = &summary.energy_j;
    println!(
        "{} on {} ({:.0} kg): {}\n  distance {:.0} m, time {:.0} s, fuel {:.0} g = {:.2} l/100 km, {} gear changes",
        summary.vehicle, summary.cycle, summary.mass_kg, summary.status, summary.distance_m, summary.time_s, summary.fuel_g,
        summary.fuel_l_per_100km, summary.n_gear_changes
    );
    println!("  energy, MJ (losses positive):");
    for k in ["fuel", "combustion", "traction", "air", "rolling", "grade", "braking", "engine_drag", "gearbox", "axle", "gear_change", "clutch", "kinetic", "idle"] {
        println!("    {k:<12} {:>10.3}", e[k] / 1e6);
    }
    println!("  balance residual {:.3e} J; wrote {}", e["balance_residual"], args.out.display());
    Ok(if summary.status == "completed" { 0 } else { 3 })
}
