
//! `corridor optimize highway`: the look-ahead highway controller of thesis chapter 6 on a road
//! (AAC2016 Södertälje–Norrköping by default), with the cruise-control and eco-roll baselines.
//!
//! Outputs in `--out DIR`:
//! - `summary.json`: `time_limit_s`, `controllers` (per controller: `name`, `fuel_l_per_10km`,
//!   `fuel_g`, `trip_time_s`, `margin_s`, `v_max_kmh`, `sections` {neutral, full_power}, status),
//!   the plan's status, iterations and cruise speed, settings, timings.
//! - `trajectory.parquet`: per step and controller (`controller`, `s_m`, `t_s`, `speed_mps`,
//!   `v_ref_mps`, `alt_m`, `gear`, `mode`, `f_wheel_n`, `f_brake_n`, `fuel_g` cumulative).
//! - `sections.csv`: `start_m,end_m,kind` of the pre-computation (plus hill and speeds).
//! - `highway.svg`: speed (controller, plan, baselines) and altitude over distance, neutral
//!   sections green, full power red (figures 6.5, 6.6).

use anyhow::Context as _;
use corridor_optimizer::heuristic::control::{self, Baseline, BaselineSettings, ControllerSettings, Run};
use corridor_optimizer::heuristic::{self, PrecomputeSettings, Road, SectionKind};
use corridor_optimizer::{kmh_to_mps, mps_to_kmh};
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Road CSV `s_m,slope_rad,alt_m` (slope of the segment ending at s_m).
    #[arg(long, default_value = "sample-data/roads/aac2016/sodertalje_norrkoping_road.csv")]
    pub road: PathBuf,
    /// Vehicle preset name or TOML file (`aac2016`: the chapter 6 benchmark truck).
    #[arg(long, default_value = "aac2016")]
    pub vehicle: String,
    /// Total mass, kg (default: the preset's; the benchmark is 40000).
    #[arg(long)]
    pub mass_kg: Option<f64>,
    /// Mass the pre-computation assumes, kg (default: --mass-kg); tests robustness to a wrong mass.
    #[arg(long)]
    pub plan_mass_kg: Option<f64>,
    /// Required mean speed, km/h; the time limit is distance / this.
    #[arg(long, default_value_t = 80.0)]
    pub vmean_kmh: f64,
    /// Speed limit, km/h.
    #[arg(long, default_value_t = 91.0)]
    pub vmax_kmh: f64,
    /// Lowest speed before a downhill, km/h.
    #[arg(long, default_value_t = 45.0)]
    pub vmin_kmh: f64,
    /// The engine burns nothing in neutral (the benchmark's engine) instead of idle fuel.
    #[arg(long)]
    pub neutral_engine_off: bool,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
}

fn run_json(r: &Run, n_neutral: usize, n_fp: usize) -> serde_json::Value {
    serde_json::json!({
        "name": r.name,
        "fuel_l_per_10km": r.fuel_l_per_10km,
        "fuel_g": r.fuel_g,
        "trip_time_s": r.trip_time_s,
        "margin_s": r.margin_s(),
        "v_max_kmh": mps_to_kmh(r.v_max_mps),
        "v_set_kmh": r.v_set_mps.map(mps_to_kmh),
        "sections": { "neutral": n_neutral, "full_power": n_fp },
        "n_gear_changes": r.n_gear_changes,
        "brake_energy_j": r.brake_energy_j,
        "status": r.status,
        "in_time": r.margin_s() >= 0.0,
    })
}

/// Runs the command.
pub fn run(args: Args, g: &crate::cli::Global) -> anyhow::Result<i32> {
    let text = std::fs::read_to_string(&args.road).with_context(|| format!("reading road {}", args.road.display()))?;
    let road = Road::parse_csv(&text, &args.road.display().to_string())?;
    let mut veh = super::load_vehicle(&args.vehicle)?;
    if let Some(m) = args.mass_kg {
        anyhow::ensure!(m > 0.0, "--mass-kg must be positive");
        veh = veh.with_mass(m);
    }
    let plan_veh = match args.plan_mass_kg {
        Some(m) => veh.clone().with_mass(m),
        None => veh.clone(),
    };
    let pset = PrecomputeSettings { v_mean_kmh: args.vmean_kmh, v_max_kmh: args.vmax_kmh, v_min_kmh: args.vmin_kmh, ..Default::default() };
    let cset = ControllerSettings { v_max_kmh: args.vmax_kmh, neutral_engine_off: args.neutral_engine_off, ..Default::default() };
    let bset = BaselineSettings::default();
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let say = |m: String| {
        if !g.quiet {
            eprintln!("{m}");
        }
    };
    say(format!("road {:.1} km, {} , mass {:.0} kg", road.length_m() / 1000.0, veh.name, veh.powertrain.as_ref().map(|p| p.mass_kg).unwrap_or(f64::NAN)));
    // Closed-loop time calibration (a safety net): the pre-computation takes its trip time from a
    // simulation of this controller on the plan's truck, so with --plan-mass-kg equal to
    // --mass-kg the closed loop finishes about 5 s ahead of the limit in the first round. When it
    // finishes late by Δ (a plan for another mass), the plan is recomputed for a limit Δ + 2 s
    // tighter (at most `CALIBRATION_ROUNDS` times); the first run in time, else the least late,
    // is kept.
    const CALIBRATION_ROUNDS: usize = 3;
    let time_limit_s = road.length_m() / kmh_to_mps(args.vmean_kmh);
    let (mut t_pre, mut t_loop) = (0.0, 0.0);
    let mut best: Option<(heuristic::Plan, control::Run)> = None;
    let mut target_s = time_limit_s;
    let mut calibration = Vec::new();
    for round in 0..=CALIBRATION_ROUNDS {
        let mut p = pset.clone();
        p.v_mean_kmh = mps_to_kmh(road.length_m() / target_s);
        let t0 = Instant::now();
        let plan = heuristic::precompute_for(&plan_veh, &road, &p, &cset)?;
        t_pre += t0.elapsed().as_secs_f64();
        say(format!("pre-computation (round {round}, target {target_s:.1} s): {:?}, v = {:.2} km/h, {} sections", plan.status, mps_to_kmh(plan.v_cruise_mps), plan.sections.len()));
        let t1 = Instant::now();
        let la = control::run_lookahead(&plan, &veh, &road, &cset)?;
        t_loop += t1.elapsed().as_secs_f64();
        let margin = time_limit_s - la.trip_time_s;
        say(format!("look-ahead: {:.3} l/10 km, T = {:.1} s (margin to the limit {margin:.1} s)", la.fuel_l_per_10km, la.trip_time_s));
        calibration.push(serde_json::json!({ "round": round, "target_s": target_s, "trip_time_s": la.trip_time_s, "margin_s": margin, "fuel_l_per_10km": la.fuel_l_per_10km }));
        let better = match &best {
            None => true,
            Some((_, b)) => {
                let mb = time_limit_s - b.trip_time_s;
                (margin >= 0.0 && mb < 0.0) || (margin < 0.0 && mb < 0.0 && margin > mb)
            }
        };
        if better {
            best = Some((plan, la));
        }
        if margin >= 0.0 {
            break;
        }
        target_s -= -margin + 2.0;
    }
    let (plan, mut la) = best.expect("at least one round");
    // report against the real limit, not the calibrated plan's tighter one
    la.time_limit_s = time_limit_s;
    if let control::RunStatus::Finished { margin_s } = &mut la.status {
        *margin_s = time_limit_s - la.trip_time_s;
    }
    let pset = plan.settings.clone();
    let t2 = Instant::now();
    let cc = control::run_baseline(Baseline::Cruise, &veh, &road, args.vmean_kmh, &cset, &bset)?;
    let eco = control::run_baseline(Baseline::EcoRoll, &veh, &road, args.vmean_kmh, &cset, &bset)?;
    let t_base = t2.elapsed().as_secs_f64();
    say(format!("cruise: {:.3} l/10 km, eco-roll: {:.3} l/10 km ({:.2} s)", cc.fuel_l_per_10km, eco.fuel_l_per_10km, t_base));
    let (nn, nf) = plan.counts();
    let summary = serde_json::json!({
        "time_limit_s": time_limit_s,
        "distance_m": road.length_m(),
        "vehicle": veh.name,
        "mass_kg": veh.powertrain.as_ref().map(|p| p.mass_kg),
        "plan_mass_kg": plan_veh.powertrain.as_ref().map(|p| p.mass_kg),
        "plan": {
            "status": plan.status,
            "v_cruise_kmh": mps_to_kmh(plan.v_cruise_mps),
            "trip_time_s": plan.trip_time_s,
            "margin_s": plan.margin_s(),
            "history_kmh_margin_s": plan.history,
            "closed_loop_calibration": calibration,
        },
        "controllers": [
            run_json(&la, nn, nf),
            run_json(&cc, 0, 0),
            run_json(&eco, eco.n_neutral, 0),
        ],
        "timing_s": { "precompute": t_pre, "closed_loop": t_loop, "baselines_with_search": t_base },
        "settings": { "precompute": pset, "controller": cset, "baseline": bset },
        "engine_note": "VECTO generic 12.7 l engine map (not the benchmark's Simulink engine); thesis result 2.85 l/10 km",
    });
    crate::io::write_json(&args.out.join("summary.json"), &summary)?;

    // sections
    let mut csv = String::from("start_m,end_m,kind,hill_start_m,hill_end_m,centre_m,crossing_m,v_low_kmh,v_peak_kmh,limited_by_v_max,limited_by_v_min\n");
    for x in &plan.sections {
        csv.push_str(&format!(
            "{:.1},{:.1},{},{:.1},{:.1},{:.1},{:.1},{:.2},{:.2},{},{}\n",
            x.start_m,
            x.end_m,
            x.kind.as_str(),
            x.hill_start_m,
            x.hill_end_m,
            x.centre_m,
            x.crossing_m,
            mps_to_kmh(x.v_low_mps),
            mps_to_kmh(x.v_peak_mps),
            x.limited_by_v_max,
            x.limited_by_v_min
        ));
    }
    crate::io::write_text(&args.out.join("sections.csv"), &csv)?;

    // trajectory
    let mut name = Vec::new();
    let (mut s, mut t, mut v, mut vr, mut alt, mut fw, mut fb, mut fuel) = (vec![], vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    let (mut gear, mut mode) = (Vec::<u32>::new(), Vec::<&str>::new());
    for r in [&la, &cc, &eco] {
        let tj = &r.trajectory;
        for i in 0..tj.s_m.len() {
            name.push(r.name.as_str());
            s.push(tj.s_m[i]);
            t.push(tj.t_s[i]);
            v.push(tj.v_mps[i]);
            vr.push(tj.v_ref_mps[i]);
            alt.push(road.alt_at(tj.s_m[i]));
            gear.push(tj.gear[i]);
            mode.push(tj.mode[i].as_str());
            fw.push(tj.f_wheel_n[i]);
            fb.push(tj.f_brake_n[i]);
            fuel.push(tj.fuel_g[i]);
        }
    }
    let mut df = DataFrame::new_infer_height(vec![
        Column::new("controller".into(), name),
        Column::new("s_m".into(), s),
        Column::new("t_s".into(), t),
        Column::new("speed_mps".into(), v),
        Column::new("v_ref_mps".into(), vr),
        Column::new("alt_m".into(), alt),
        Column::new("gear".into(), gear),
        Column::new("mode".into(), mode),
        Column::new("f_wheel_n".into(), fw),
        Column::new("f_brake_n".into(), fb),
        Column::new("fuel_g".into(), fuel),
    ])?;
    let mut meta = BTreeMap::new();
    meta.insert("corridor.settings".to_string(), serde_json::to_string(&summary["settings"])?);
    meta.insert("corridor.schema".to_string(), "highway_trajectory/1".to_string());
    meta.insert("corridor.version".to_string(), env!("CARGO_PKG_VERSION").to_string());
    crate::io::write_parquet(&args.out.join("trajectory.parquet"), &mut df, &meta)?;

    // figure 6.5 / 6.6
    use crate::plot::{Figure, Panel, Series, Span};
    let spans: Vec<Span> = plan
        .sections
        .iter()
        .map(|x| Span { x0: x.start_m / 1000.0, x1: x.end_m / 1000.0, color: if x.kind == SectionKind::Neutral { "#2ca02c".into() } else { "#d62728".into() } })
        .collect();
    let km = |tj: &Vec<f64>| tj.iter().map(|x| x / 1000.0).collect::<Vec<_>>();
    let kmh = |tj: &Vec<f64>| tj.iter().map(|x| mps_to_kmh(*x)).collect::<Vec<_>>();
    let thin = |r: &Run| {
        let k = (r.trajectory.s_m.len() / 4000).max(1);
        let s: Vec<f64> = r.trajectory.s_m.iter().step_by(k).cloned().collect();
        let v: Vec<f64> = r.trajectory.v_mps.iter().step_by(k).cloned().collect();
        (s, v)
    };
    let (ls, lv) = thin(&la);
    let (cs, cv) = thin(&cc);
    let (es, ev) = thin(&eco);
    let fig = Figure {
        title: format!("Look-ahead highway controller (thesis ch. 6): {}, {:.0} kg; green: neutral, red: full power", veh.name, veh.powertrain.as_ref().map(|p| p.mass_kg).unwrap_or(0.0)),
        x_label: "position [km]".into(),
        panels: vec![
            Panel {
                y_label: "speed [km/h]".into(),
                series: vec![
                    Series::new("pre-computed", km(&plan.s_m), kmh(&plan.v_mps), "#444").dashed(),
                    Series::new(format!("look-ahead {:.2} l/10km", la.fuel_l_per_10km), km(&ls), kmh(&lv), "#1f77b4"),
                    Series::new(format!("cruise {:.2} l/10km", cc.fuel_l_per_10km), km(&cs), kmh(&cv), "#ff7f0e"),
                    Series::new(format!("eco-roll {:.2} l/10km", eco.fuel_l_per_10km), km(&es), kmh(&ev), "#9467bd"),
                ],
                spans: spans.clone(),
                y_range: None,
            },
            Panel {
                y_label: "altitude [m]".into(),
                series: vec![Series::new("altitude", km(&road.s_m), road.alt_m.clone(), "#1f77b4")],
                spans,
                y_range: None,
            },
        ],
        width: 1200.0,
        panel_height: 300.0,
    };
    crate::io::write_text(&args.out.join("highway.svg"), &fig.to_svg())?;
    say(format!("wrote {}", args.out.display()));
    Ok(if la.margin_s() >= 0.0 { 0 } else { 3 })
}
