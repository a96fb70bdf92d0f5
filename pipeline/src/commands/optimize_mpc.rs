//! `corridor optimize mpc`: the horizon study of thesis section 4.5.2 — the receding-horizon MPC
//! of [`corridor_optimizer::mpc`] driven in closed loop over a whole reference cycle for several
//! prediction horizons, each compared with the offline optimum at the same trip time.
//!
//! Inputs: a reference cycle (VECTO `.vdri`), a deceleration-statistics table, a vehicle preset
//! (chapter 4 force model). Outputs in `--out DIR`:
//! - `savings.parquet` (table `mpc_savings`): one row per horizon;
//! - `savings.md`: energy and losses normalised by the offline optimum (thesis figures 4.7, 4.8);
//! - `h<horizon_m>_<regen|noregen>/trajectory.parquet` (table `mpc_trajectory`) per horizon;
//! - `speed_profiles.svg`: speed against distance for every horizon inside the corridor on the
//!   stretch where the horizons differ most (thesis figure 4.9);
//! - `corridor.parquet` (table `corridor`): the corridor the controller keeps (its lower bound
//!   capped at the reachable speed unless `--keep-lower-bound`, as in `optimize pmp`);
//! - `offline_curve.parquet`: the offline optimum's energy against trip time (β sweep), from
//!   which `rel_to_optimum` interpolates at each MPC run's trip time;
//! - with `--pmp-reference`, `pmp_curve.parquet`: the same sweep solved by the PMP of
//!   `optimize pmp` (thesis 4.3, the thesis's yardstick for the MPC), from which `rel_to_pmp`
//!   interpolates.

use anyhow::Context as _;
use corridor_optimizer::force::ForceModel;
use corridor_optimizer::mpc::{closed_loop::offline_reference, run_closed_loop, ClosedLoop, MpcSettings};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Reference cycle (VECTO .vdri: distance, target speed, grade, stop time).
    #[arg(long)]
    pub cycle: PathBuf,
    /// Deceleration statistics (`deceleration_stats.parquet` from `corridor stats`).
    #[arg(long)]
    pub stats: PathBuf,
    /// Vehicle preset or TOML file; its chapter 4 force model is used (Table 4.1 for `thesis-ch4`).
    #[arg(long, default_value = "thesis-ch4")]
    pub vehicle: String,
    /// Regenerative braking (thesis 4.44, 4.45) in the controller and the plant.
    #[arg(long)]
    pub regen: bool,
    /// Prediction horizons, m (each rounded to whole 20 m steps).
    #[arg(long, value_delimiter = ',', default_value = "100,200,500,1000,2000")]
    pub horizons: Vec<f64>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Corridor half-width v∆ around the reference speed, km/h (thesis 4.5.2: 4).
    #[arg(long, default_value_t = 4.0)]
    pub dv_kmh: f64,
    /// Deceleration spread nΣ, standard deviations (thesis 4.5.2: 1).
    #[arg(long, default_value_t = 1.0)]
    pub nsigma: f64,
    /// Time weight β as the speed v that is optimal on a flat road, β = ρ A_f c_d v³ (4.14), km/h.
    /// Default: the distance-weighted mean reference speed of the cycle's moving stretches.
    #[arg(long)]
    pub beta_kmh: Option<f64>,
    /// Plant mass differs from the controller's model by this, % (disturbance study; 0 = nominal).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub plant_mass_pct: f64,
    /// Plant rolling resistance differs from the model by this, % (disturbance study).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub plant_cr_pct: f64,
    /// MPC settings as TOML (fields of `MpcSettings`; the flags above override them).
    #[arg(long)]
    pub settings: Option<PathBuf>,
    /// Keep the corridor's lower bound as built even where the truck cannot reach it at all.
    /// By default v_lo is capped 0.1 km/h under the fastest speed full power from v_hi reaches
    /// wherever it lies above it (VECTO Long Haul's 4.8 % climb asks 81 km/h of a truck that
    /// gets down to 61.5 km/h), as `optimize pmp` does; each capped stretch is reported on
    /// stderr, in `savings.md` and in the files' metadata. Kept, the controller and the offline
    /// optimum both leave the corridor there and count it as violations.
    #[arg(long)]
    pub keep_lower_bound: bool,
    /// Also measure every run against the PMP of `optimize pmp` (thesis 4.3) swept over the same
    /// β as the offline optimum: `rel_to_pmp`, `pmp_energy_net_j`, `pmp_interpolated` in
    /// `savings.parquet`, `pmp_curve.parquet` (each run's status and open sections). Seven PMP
    /// solves of the whole cycle (Urban Delivery with regeneration, three horizons: the whole
    /// command 80 s with it, release).
    #[arg(long)]
    pub pmp_reference: bool,
}

/// The β of the offline sweeps, as factors of the run's β.
const BETA_FACTORS: [f64; 7] = [0.4, 0.6, 0.8, 1.0, 1.25, 1.6, 2.2];

/// One point of the PMP's sweep: trip time, net energy, β, status label, open sections.
struct PmpPoint {
    trip_time_s: f64,
    energy_net_j: f64,
    beta_w: f64,
    status: &'static str,
    open_sections: String,
}

/// The PMP ([`corridor_optimizer::pmp`]) over the corridor at each β of the sweep, sorted by
/// trip time.
fn pmp_curve(corridor: &corridor_optimizer::corridor::Corridor, model: &ForceModel, base: &MpcSettings, quiet: bool) -> anyhow::Result<Vec<PmpPoint>> {
    use corridor_optimizer::pmp::{self, Beta, PmpSettings, SectionStatus};
    let mut pts = Vec::new();
    for f in BETA_FACTORS {
        let beta_w = base.beta_w * f;
        if !quiet {
            eprintln!("PMP at β = {beta_w:.0} W ...");
        }
        let sol = pmp::solve(corridor, model, &PmpSettings::new(Beta::Constant(beta_w), base.regen)).context("PMP reference")?;
        let open: Vec<String> = sol.sections.iter().filter(|x| x.status != SectionStatus::Solved).map(|x| x.section.to_string()).collect();
        pts.push(PmpPoint { trip_time_s: sol.totals.trip_time_s, energy_net_j: sol.totals.energy_net_j, beta_w, status: sol.status.label(), open_sections: open.join(";") });
    }
    pts.sort_by(|a, b| a.trip_time_s.total_cmp(&b.trip_time_s));
    Ok(pts)
}

/// The chapter 4 force model of a vehicle preset or TOML file (`thesis-ch4`: Table 4.1).
fn force_model(name: &str) -> anyhow::Result<ForceModel> {
    Ok(super::load_vehicle(name)?.force)
}

/// Distance-weighted mean of the reference speed where it is above 1 m/s.
fn mean_moving_speed(c: &corridor_optimizer::corridor::Corridor) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..c.s_m.len().saturating_sub(1) {
        let ds = c.s_m[i + 1] - c.s_m[i];
        if c.v_ref_mps[i] > 1.0 {
            num += c.v_ref_mps[i] * ds;
            den += ds;
        }
    }
    if den > 0.0 { num / den } else { 10.0 }
}

/// (trip time, net energy) points of the offline optimum, sorted by time.
fn offline_curve(
    corridor: &corridor_optimizer::corridor::Corridor,
    model: &ForceModel,
    base: &MpcSettings,
    quiet: bool,
) -> anyhow::Result<Vec<(f64, f64, f64, ClosedLoop)>> {
    let mut pts = Vec::new();
    for f in BETA_FACTORS {
        let st = MpcSettings { beta_w: base.beta_w * f, ..base.clone() };
        if !quiet {
            eprintln!("offline optimum at β = {:.0} W ...", st.beta_w);
        }
        let r = offline_reference(corridor, model, &st, 30).context("offline reference")?;
        pts.push((r.trip_time_s, r.energy.net_j, st.beta_w, r));
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(pts)
}

/// Linear interpolation of the offline energy at trip time `t` (extrapolated from the end
/// segments outside the sweep; the caller flags that).
fn energy_at(curve: &[(f64, f64)], t: f64) -> (f64, bool) {
    let n = curve.len();
    let inside = t >= curve[0].0 && t <= curve[n - 1].0;
    let i = match curve.iter().position(|p| p.0 >= t) {
        Some(0) => 0,
        Some(i) => i - 1,
        None => n - 2,
    }
    .min(n - 2);
    let (t0, e0) = (curve[i].0, curve[i].1);
    let (t1, e1) = (curve[i + 1].0, curve[i + 1].1);
    let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    (e0 + w * (e1 - e0), inside)
}

fn metadata(schema: &str, settings_json: &str) -> BTreeMap<String, String> {
    let mut md = BTreeMap::new();
    md.insert(corridor_schemas::META_SETTINGS.to_string(), settings_json.to_string());
    md.insert(corridor_schemas::META_SCHEMA.to_string(), schema.to_string());
    md.insert(corridor_schemas::META_TOOL_VERSION.to_string(), env!("CARGO_PKG_VERSION").to_string());
    md
}

fn write_trajectory(path: &Path, r: &ClosedLoop, md: &BTreeMap<String, String>) -> anyhow::Result<()> {
    use polars::prelude::*;
    let n = r.s_m.len();
    // per-step columns are attached to the step's start node; the last node repeats nothing
    let step = |f: &dyn Fn(&corridor_optimizer::mpc::StepRecord) -> f64| -> Vec<f64> {
        let mut v: Vec<f64> = r.steps.iter().map(f).collect();
        v.push(f64::NAN);
        v
    };
    let mut status: Vec<String> = r.steps.iter().map(|s| s.status.label()).collect();
    status.push(String::new());
    let mut iters: Vec<u32> = r.steps.iter().map(|s| s.iterations).collect();
    iters.push(0);
    let mut df = df!(
        "s_m" => &r.s_m,
        "t_s" => &r.t_s,
        "v_mps" => &r.v_mps,
        "v_lo_mps" => &r.v_lo_mps,
        "v_hi_mps" => &r.v_hi_mps,
        "v_ref_mps" => &r.v_ref_mps,
        "alt_m" => &r.alt_m,
        "f_t_n" => step(&|s| s.applied.f_t_n),
        "f_b_n" => step(&|s| s.applied.f_b_n()),
        "f_br_n" => step(&|s| s.applied.f_br_n),
        "f_t_cmd_n" => step(&|s| s.command.f_t_n),
        "f_b_cmd_n" => step(&|s| s.command.f_b_n()),
        "status" => status,
        "iterations" => iters,
        "solve_ms" => step(&|s| s.solve_ms),
        "slack_kmh" => step(&|s| s.slack_kmh),
    )?;
    debug_assert_eq!(df.height(), n);
    crate::io::write_parquet(path, &mut df, md)?;
    Ok(())
}

/// One row of savings.parquet.
struct Row {
    horizon_m: f64,
    regen: bool,
    run: ClosedLoop,
    opt_energy_j: f64,
    rel: f64,
    inside: bool,
    /// The PMP's net energy at the run's trip time and whether that lies inside its sweep.
    pmp: Option<(f64, bool)>,
    /// Stop dwell time of the cycle, s (not part of `trip_time_s`, as in `optimize pmp`).
    dwell_s: f64,
}

/// Runs the command.
pub fn run(args: Args, g: &crate::cli::Global) -> anyhow::Result<i32> {
    let model = force_model(&args.vehicle)?;
    let cycle = super::read_cycle(&args.cycle)?;
    let table = super::read_stats(&args.stats)?;
    let dwell_s = cycle.total_stop_s();
    let csettings = corridor_optimizer::corridor::CorridorSettings::chapter4(args.dv_kmh, args.nsigma)?;
    let build = corridor_optimizer::corridor::build_corridor(&cycle, &table, &model, &csettings)
        .context("building the corridor")?;
    if !g.quiet {
        for line in crate::corridor::describe_build(&build) {
            eprintln!("corridor: {line}");
        }
    }
    let mut corridor = build.corridor;
    let cap = if args.keep_lower_bound { None } else { crate::corridor::cap_lower_bound(&mut corridor, &model, &format!("corridor ({} km/h, {})", args.dv_kmh, args.nsigma)) };
    if let (Some(line), false) = (&cap, g.quiet) {
        eprintln!("note: {line}");
    }
    let lower_bound = crate::corridor::lower_bound_policy(args.keep_lower_bound);
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let corridor_json = serde_json::json!({
        "corridor": csettings, "cycle": args.cycle.display().to_string(),
        "stats": args.stats.display().to_string(), "vehicle": args.vehicle,
        "lower_bound": lower_bound, "lower_bound_capped": cap,
    })
    .to_string();
    crate::corridor::write_corridor(&args.out.join("corridor.parquet"), &corridor, corridor_json)?;
    let mut base: MpcSettings = match &args.settings {
        Some(p) => toml::from_str(&std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
            .with_context(|| format!("parsing {}", p.display()))?,
        None => MpcSettings::default(),
    };
    base.regen = args.regen;
    let v_beta = args.beta_kmh.map(|v| v / 3.6).unwrap_or_else(|| mean_moving_speed(&corridor));
    base.beta_w = model.beta_for_speed(v_beta);
    base.validate()?;
    if args.horizons.is_empty() {
        anyhow::bail!("--horizons needs at least one value");
    }
    let mut plant = model.clone();
    plant.mass_kg *= 1.0 + args.plant_mass_pct / 100.0;
    plant.cr *= 1.0 + args.plant_cr_pct / 100.0;
    plant.validate().context("disturbed plant")?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;

    let curve = offline_curve(&corridor, &model, &base, g.quiet)?;
    let pmp = if args.pmp_reference { Some(pmp_curve(&corridor, &model, &base, g.quiet)?) } else { None };
    let offline_points: Vec<(f64, f64)> = curve.iter().map(|c| (c.0, c.1)).collect();
    let pmp_points: Option<Vec<(f64, f64)>> = pmp.as_ref().map(|p| p.iter().map(|x| (x.trip_time_s, x.energy_net_j)).collect());
    let tag = if args.regen { "regen" } else { "noregen" };
    let mut rows = Vec::new();
    for &h in &args.horizons {
        let st = MpcSettings { horizon_m: h, ..base.clone() };
        st.validate().with_context(|| format!("horizon {h} m"))?;
        let pb = if g.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(0) };
        pb.set_style(
            indicatif::ProgressStyle::with_template("MPC {msg} [{bar:40}] {pos}/{len} steps ({eta})")
                .expect("static template")
                .progress_chars("=> "),
        );
        pb.set_message(format!("{h} m"));
        let run = run_closed_loop(&corridor, &model, &plant, &st, &mut |done, total| {
            pb.set_length(total as u64);
            pb.set_position(done as u64);
        })
        .with_context(|| format!("closed loop with horizon {h} m"))?;
        pb.finish_and_clear();
        let (opt, inside) = energy_at(&offline_points, run.trip_time_s);
        let at_pmp = pmp_points.as_ref().map(|p| energy_at(p, run.trip_time_s));
        let settings_json = serde_json::json!({
            "mpc": st, "corridor": { "dv_kmh": args.dv_kmh, "nsigma": args.nsigma, "lower_bound": lower_bound, "lower_bound_capped": cap },
            "vehicle": args.vehicle, "controller_model": model, "plant_model": plant,
            "cycle": args.cycle.display().to_string(), "stats": args.stats.display().to_string(),
        })
        .to_string();
        let dir = args.out.join(format!("h{}_{tag}", h.round() as i64));
        write_trajectory(&dir.join("trajectory.parquet"), &run, &metadata(&format!("{}/{}", corridor_schemas::MPC_TRAJECTORY.name, corridor_schemas::MPC_TRAJECTORY.version), &settings_json))?;
        if !g.quiet {
            eprintln!(
                "horizon {h:>6} m: {:.2} MJ net, {:.0} s, {:.1} % of the offline optimum, {} fallbacks, {} violations",
                run.energy.net_j / 1e6,
                run.trip_time_s,
                100.0 * run.energy.net_j / opt,
                run.fallbacks,
                run.violations.count
            );
        }
        if let (Some((e, _)), false) = (at_pmp, g.quiet) {
            eprintln!("horizon {h:>6} m: {:.1} % of the PMP", 100.0 * run.energy.net_j / e);
        }
        rows.push(Row { horizon_m: h, regen: args.regen, opt_energy_j: opt, rel: run.energy.net_j / opt, inside, pmp: at_pmp, dwell_s, run });
    }
    let settings_json = serde_json::json!({
        "mpc": base, "corridor": { "dv_kmh": args.dv_kmh, "nsigma": args.nsigma, "lower_bound": lower_bound, "lower_bound_capped": cap }, "beta_kmh": v_beta * 3.6,
        "vehicle": args.vehicle, "plant_mass_pct": args.plant_mass_pct, "plant_cr_pct": args.plant_cr_pct,
        "offline_reference": "mpc::closed_loop::offline_reference (whole-cycle sequential QP)",
    })
    .to_string();
    write_savings(&args.out, &rows, &curve, &metadata(&format!("{}/{}", corridor_schemas::MPC_SAVINGS.name, corridor_schemas::MPC_SAVINGS.version), &settings_json))?;
    write_offline_curve(&args.out.join("offline_curve.parquet"), &curve, &metadata("mpc_offline_curve/1", &settings_json))?;
    if let Some(p) = &pmp {
        write_pmp_curve(&args.out.join("pmp_curve.parquet"), p, &metadata("mpc_pmp_curve/1", &settings_json))?;
    }
    crate::io::write_text(&args.out.join("savings.md"), &savings_md(&rows, &curve, pmp.as_deref(), &args, v_beta, cap.as_deref()))?;
    crate::io::write_text(&args.out.join("speed_profiles.svg"), &speed_svg(&rows, &curve, args.regen))?;
    let bad = rows.iter().any(|r| r.run.fallbacks > 0 || r.run.violations.count > 0);
    if bad && !g.quiet {
        eprintln!("note: some runs used fallbacks or left the corridor; see savings.md");
    }
    Ok(0)
}

fn write_savings(out: &Path, rows: &[Row], _curve: &[(f64, f64, f64, ClosedLoop)], md: &BTreeMap<String, String>) -> anyhow::Result<()> {
    use polars::prelude::*;
    let f = |g: &dyn Fn(&Row) -> f64| rows.iter().map(g).collect::<Vec<f64>>();
    let mut df = df!(
        "horizon_m" => f(&|r| r.horizon_m),
        "regen" => rows.iter().map(|r| r.regen).collect::<Vec<bool>>(),
        "energy_net_j" => f(&|r| r.run.energy.net_j),
        "energy_in_j" => f(&|r| r.run.energy.traction_j),
        "energy_regen_j" => f(&|r| r.run.energy.regen_j),
        "trip_time_s" => f(&|r| r.run.trip_time_s),
        "rel_to_optimum" => f(&|r| r.rel),
        "optimum_energy_net_j" => f(&|r| r.opt_energy_j),
        "optimum_interpolated" => rows.iter().map(|r| r.inside).collect::<Vec<bool>>(),
        "rel_to_pmp" => f(&|r| r.pmp.map_or(f64::NAN, |p| r.run.energy.net_j / p.0)),
        "pmp_energy_net_j" => f(&|r| r.pmp.map_or(f64::NAN, |p| p.0)),
        "pmp_interpolated" => rows.iter().map(|r| r.pmp.is_some_and(|p| p.1)).collect::<Vec<bool>>(),
        "loss_air_j" => f(&|r| r.run.energy.air_j),
        "loss_roll_j" => f(&|r| r.run.energy.roll_j),
        "loss_brake_j" => f(&|r| r.run.energy.brake_j),
        "beta_w" => f(&|r| r.run.beta_w),
        "n_h" => rows.iter().map(|r| r.run.n_h as u32).collect::<Vec<u32>>(),
        "solve_ms_median" => f(&|r| r.run.solver.solve_ms_median),
        "solve_ms_p99" => f(&|r| r.run.solver.solve_ms_p99),
        "solve_ms_max" => f(&|r| r.run.solver.solve_ms_max),
        "iterations_median" => f(&|r| r.run.solver.iterations_median),
        "iterations_max" => rows.iter().map(|r| r.run.solver.iterations_max).collect::<Vec<u32>>(),
        "violations" => rows.iter().map(|r| r.run.violations.count as u32).collect::<Vec<u32>>(),
        "violation_max_over_kmh" => f(&|r| r.run.violations.max_over_kmh),
        "violation_max_under_kmh" => f(&|r| r.run.violations.max_under_kmh),
        "violation_distance_m" => f(&|r| r.run.violations.distance_m),
        "fallbacks" => rows.iter().map(|r| r.run.fallbacks as u32).collect::<Vec<u32>>(),
        "soft_steps" => rows.iter().map(|r| r.run.soft_steps as u32).collect::<Vec<u32>>(),
        "slack_max_kmh" => f(&|r| r.run.slack_max_kmh),
        "violation_max_in_step_kmh" => f(&|r| r.run.violations.max_in_step_kmh),
        "dwell_time_s" => f(&|r| r.dwell_s),
        "qp_builds" => rows.iter().map(|r| r.run.solver.builds as u32).collect::<Vec<u32>>(),
        "qp_updates" => rows.iter().map(|r| r.run.solver.updates as u32).collect::<Vec<u32>>(),
        "wall_s" => f(&|r| r.run.wall_s),
        "realtime_factor" => f(&|r| r.run.realtime_factor()),
    )?;
    crate::io::write_parquet(&out.join("savings.parquet"), &mut df, md)?;
    Ok(())
}

fn write_offline_curve(path: &Path, curve: &[(f64, f64, f64, ClosedLoop)], md: &BTreeMap<String, String>) -> anyhow::Result<()> {
    use polars::prelude::*;
    let mut df = df!(
        "beta_w" => curve.iter().map(|c| c.2).collect::<Vec<f64>>(),
        "trip_time_s" => curve.iter().map(|c| c.0).collect::<Vec<f64>>(),
        "energy_net_j" => curve.iter().map(|c| c.1).collect::<Vec<f64>>(),
        "violations" => curve.iter().map(|c| c.3.violations.count as u32).collect::<Vec<u32>>(),
        "fallbacks" => curve.iter().map(|c| c.3.fallbacks as u32).collect::<Vec<u32>>(),
    )?;
    crate::io::write_parquet(path, &mut df, md)?;
    Ok(())
}

fn write_pmp_curve(path: &Path, pts: &[PmpPoint], md: &BTreeMap<String, String>) -> anyhow::Result<()> {
    use polars::prelude::*;
    let mut df = df!(
        "beta_w" => pts.iter().map(|p| p.beta_w).collect::<Vec<f64>>(),
        "trip_time_s" => pts.iter().map(|p| p.trip_time_s).collect::<Vec<f64>>(),
        "energy_net_j" => pts.iter().map(|p| p.energy_net_j).collect::<Vec<f64>>(),
        "status" => pts.iter().map(|p| p.status).collect::<Vec<&str>>(),
        "open_sections" => pts.iter().map(|p| p.open_sections.as_str()).collect::<Vec<&str>>(),
    )?;
    crate::io::write_parquet(path, &mut df, md)?;
    Ok(())
}

fn savings_md(rows: &[Row], curve: &[(f64, f64, f64, ClosedLoop)], pmp: Option<&[PmpPoint]>, args: &Args, v_beta: f64, cap: Option<&str>) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let tag = if args.regen { "with regenerative braking (figure 4.8)" } else { "without regenerative braking (figure 4.7)" };
    let _ = writeln!(s, "# MPC horizon study {tag}\n");
    let _ = writeln!(
        s,
        "Cycle `{}`, corridor v∆ = {} km/h, nΣ = {}, vehicle `{}`, β = ρA_f c_d v³ at v = {:.1} km/h. \
         Plant: mass {:+}%, c_r {:+}% relative to the controller's model.\n",
        args.cycle.display(), args.dv_kmh, args.nsigma, args.vehicle, v_beta * 3.6, args.plant_mass_pct, args.plant_cr_pct
    );
    let _ = writeln!(
        s,
        "Everything is normalised by the offline optimum's net energy at the same trip time (the offline \
         optimum is swept over β and interpolated linearly in trip time, as figure 4.2). Losses are \
         percentages of the optimum's net energy.\n"
    );
    let _ = writeln!(
        s,
        "Trip time is driving time: the cycle's stop dwell time ({:.0} s) is not included, as in `optimize pmp`. \
         Corridor bounds are soft in the QP (exact L1 penalty, used only where the hard QP is infeasible): \
         `soft steps` counts the QPs that planned an excursion, `slack` is the largest planned one. \
         Violations are measured on the plant at the 20 m nodes; `in-step` is the largest excursion between nodes \
         (1 m resolution: corridor kinks between two nodes, a discretisation effect).\n",
        rows.first().map_or(0.0, |r| r.dwell_s)
    );
    match (cap, args.keep_lower_bound) {
        (Some(line), _) => {
            let _ = writeln!(s, "Lower bound capped to what the truck reaches (full power from v_hi; `--keep-lower-bound` keeps it as built): {line}.\n");
        }
        (None, true) => {
            let _ = writeln!(s, "Lower bound as built (`--keep-lower-bound`): where no run-up reaches it, violations are the corridor's, not the controller's.\n");
        }
        (None, false) => {}
    }
    let _ = writeln!(s, "| horizon | energy net | trip time | rel. to optimum | air | rolling | braking | solve ms median / p99 / max | iterations median / max | fallbacks | soft steps, slack km/h | violations (nodes, max over/under km/h, m outside) | in-step km/h | real-time factor |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let e = &r.run.energy;
        let pct = |x: f64| 100.0 * x / r.opt_energy_j;
        let _ = writeln!(
            s,
            "| {} m | {:.2} MJ | {:.0} s | {:.1} %{} | {:.1} % | {:.1} % | {:.1} % | {:.2} / {:.2} / {:.2} | {} / {} | {} | {}, {:.3} | {}, {:.2}/{:.2}, {:.0} | {:.2} | {:.0} s/s |",
            r.horizon_m, e.net_j / 1e6, r.run.trip_time_s, 100.0 * r.rel, if r.inside { "" } else { " (extrap.)" },
            pct(e.air_j), pct(e.roll_j), pct(e.brake_j),
            r.run.solver.solve_ms_median, r.run.solver.solve_ms_p99, r.run.solver.solve_ms_max,
            r.run.solver.iterations_median, r.run.solver.iterations_max, r.run.fallbacks, r.run.soft_steps, r.run.slack_max_kmh,
            r.run.violations.count, r.run.violations.max_over_kmh, r.run.violations.max_under_kmh, r.run.violations.distance_m,
            r.run.violations.max_in_step_kmh,
            r.run.realtime_factor(),
        );
    }
    let _ = writeln!(s, "\nOffline optimum (β sweep):\n\n| β, W | trip time | energy net | air | rolling | braking |\n|---|---|---|---|---|---|");
    for c in curve {
        let e = &c.3.energy;
        let pct = |x: f64| 100.0 * x / e.net_j;
        let _ = writeln!(s, "| {:.0} | {:.0} s | {:.2} MJ | {:.1} % | {:.1} % | {:.1} % |", c.2, c.0, c.1 / 1e6, pct(e.air_j), pct(e.roll_j), pct(e.brake_j));
    }
    if let Some(p) = pmp {
        let _ = writeln!(s, "\nAgainst the PMP (`optimize pmp`'s solver, thesis 4.3, swept over the same β and interpolated at each run's trip time):\n");
        let _ = writeln!(s, "| horizon | energy net | PMP at that trip time | rel. to PMP | rel. to offline optimum |\n|---|---|---|---|---|");
        for r in rows {
            if let Some((e, inside)) = r.pmp {
                let _ = writeln!(s, "| {} m | {:.2} MJ | {:.2} MJ{} | {:.2} % | {:.2} % |", r.horizon_m, r.run.energy.net_j / 1e6, e / 1e6, if inside { "" } else { " (extrap.)" }, 100.0 * r.run.energy.net_j / e, 100.0 * r.rel);
            }
        }
        let _ = writeln!(s, "\n| β, W | trip time | PMP energy net | status | open sections |\n|---|---|---|---|---|");
        for x in p {
            let _ = writeln!(s, "| {:.0} | {:.0} s | {:.2} MJ | {} | {} |", x.beta_w, x.trip_time_s, x.energy_net_j / 1e6, x.status, x.open_sections);
        }
    }
    let _ = writeln!(
        s,
        "\nThesis (section 4.5.2, figures 4.7/4.8, Trosa cycle): a 1000 m horizon reaches the offline optimum, \
         500 m achieves most of the savings, with and without regenerative braking."
    );
    s
}

fn speed_svg(rows: &[Row], curve: &[(f64, f64, f64, ClosedLoop)], regen: bool) -> String {
    use crate::plot::{Figure, Panel, Series};
    let colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"];
    // the 4 km window where the shortest and longest horizon differ most
    let (first, last) = (&rows[0].run, &rows[rows.len() - 1].run);
    let win = 4000.0;
    let s_end = *first.s_m.last().unwrap();
    let mut best = (0.0, -1.0);
    let mut a = 0.0;
    while a + win <= s_end.max(win) {
        let d: f64 = first.s_m.iter().zip(first.v_mps.iter().zip(&last.v_mps))
            .filter(|(s, _)| **s >= a && **s <= a + win).map(|(_, (x, y))| (x - y).abs()).sum();
        if d > best.1 {
            best = (a, d);
        }
        a += 500.0;
    }
    let (a, b) = (best.0, best.0 + win);
    let cut = |r: &ClosedLoop, y: &[f64]| -> (Vec<f64>, Vec<f64>) {
        r.s_m.iter().zip(y).filter(|(s, _)| **s >= a && **s <= b).map(|(s, v)| (*s, v * 3.6)).unzip()
    };
    let mut speed = Panel { y_label: "speed, km/h".into(), ..Default::default() };
    let (x, lo) = cut(first, &first.v_lo_mps);
    let (_, hi) = cut(first, &first.v_hi_mps);
    speed.series.push(Series::new("v_lo", x.clone(), lo, "#888").dashed());
    speed.series.push(Series::new("v_hi", x, hi, "#888").dashed());
    if let Some(opt) = curve.iter().min_by(|p, q| (p.0 - first.trip_time_s).abs().total_cmp(&(q.0 - first.trip_time_s).abs())) {
        let (x, v) = cut(&opt.3, &opt.3.v_mps);
        speed.series.push(Series::new("offline optimum", x, v, "#000"));
    }
    for (i, r) in rows.iter().enumerate() {
        let (x, v) = cut(&r.run, &r.run.v_mps);
        speed.series.push(Series::new(format!("MPC {} m", r.horizon_m), x, v, colors[i % colors.len()]));
    }
    let (x, h) = cut(first, &first.alt_m);
    let alt = Panel {
        y_label: "altitude, m".into(),
        series: vec![Series::new("altitude", x, h.iter().map(|v| v / 3.6).collect(), "#555")],
        ..Default::default()
    };
    Figure {
        title: format!("MPC speed for different horizons ({}), like thesis figure 4.9", if regen { "regenerative braking" } else { "no regeneration" }),
        x_label: "distance, m".into(),
        panels: vec![speed, alt],
        ..Default::default()
    }
    .to_svg()
}
