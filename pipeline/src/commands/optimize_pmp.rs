//! `corridor optimize pmp`: the corridor study of thesis section 4.5.1 with the PMP solver of
//! [`corridor_optimizer::pmp`].
//!
//! Inputs: a reference cycle (`--cycle`, VECTO `.vdri`), deceleration statistics (`--stats`,
//! `deceleration_stats.parquet`) and a vehicle preset (`--vehicle`, its chapter 4 force model).
//! For the benchmark corridor (v∆ = 1 km/h, nΣ = 0.5, β per subsection from v_ref by 4.14,
//! section 4.3.8) and for every corridor of `--grid`, with and (`--regen`) without regenerative
//! braking, β is swept until the trip time brackets the benchmark's, and energy and losses are
//! interpolated linearly to the benchmark's trip time (figure 4.2).
//!
//! Every corridor's lower bound is first capped 0.1 km/h under the fastest speed the truck can
//! reach there (full power from v_hi, [`corridor_optimizer::corridor::cap_lower_bound_to_reach`])
//! where it lies above it: on a climb no run-up can take, the corridor of chapter 3 asks what
//! the truck cannot do and neither the PMP nor the direct reference has a feasible trajectory.
//! Urban Delivery's corridors are unchanged by it; Long Haul's and Regional Delivery's
//! benchmark corridor are not. `--keep-lower-bound` switches it off.
//!
//! Outputs under `--out DIR`:
//! * `savings.parquet` (table `pmp_savings`) and `savings.md`: one row per corridor and mode,
//!   plus the benchmark row; energy in, regenerated, net, trip time, β, savings %, losses by
//!   air, rolling and braking normalised by the benchmark's net energy (figures 4.3, 4.4).
//! * `<dv>_<nsigma>_<regen|noregen>/corridor.parquet` and `trajectory.parquet` (table
//!   `pmp_trajectory`) for the run of the sweep closest to the benchmark's trip time, and
//!   `benchmark/` for the benchmark.
//! * `<dv>_<nsigma>_<regen|noregen>/sections.csv`: the status of every stop-to-stop section of
//!   that run (where ψ does not close on an `approximate` one, and by how much), and
//!   `sweep.csv`: every run of the corridor's β sweep with its status and open sections.
//! * `fig_4_2_energy_vs_time.svg` (each corridor's sweep, the benchmark trip time) and
//!   `fig_4_5_section.svg` (speeds of one section for a few corridors with their bounds).

use anyhow::{Context, bail};
use corridor_optimizer::corridor::{Corridor, REACH_MARGIN_MPS};
use corridor_optimizer::force::ForceModel;
use corridor_optimizer::pmp::{self, Beta, PmpSettings, PmpSolution};
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Reference cycle (VECTO distance-based `.vdri`).
    #[arg(long)]
    pub cycle: PathBuf,
    /// Deceleration statistics (`deceleration_stats.parquet` from `corridor stats`).
    #[arg(long)]
    pub stats: PathBuf,
    /// Vehicle preset whose chapter 4 force model is used (Table 4.1: `thesis-ch4`).
    #[arg(long, default_value = "thesis-ch4")]
    pub vehicle: String,
    /// Also run every corridor with regenerative braking (γ_r and P_br,max of the preset);
    /// without it only the basic model (no regeneration) is run.
    #[arg(long)]
    pub regen: bool,
    /// Corridor grid as `dv=<km/h,...>:nsigma=<n,...>`.
    #[arg(long, default_value = "dv=1,2,4,6:nsigma=0.5,1,2")]
    pub grid: String,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Number of PMP solves per corridor in the β sweep (bisection on the trip time).
    #[arg(long, default_value_t = 12)]
    pub sweep: usize,
    /// Largest integration step of the PMP ODEs, m.
    #[arg(long, default_value_t = 0.5)]
    pub h_max_m: f64,
    /// Keep every corridor's lower bound as built even where the truck cannot reach it at all.
    /// By default v_lo is capped 0.1 km/h under the fastest speed full power from v_hi reaches
    /// wherever it lies above it (a climb too long for any run-up: VECTO Long Haul's 4.8 % climb
    /// asks 81 km/h of a truck that gets down to 61.5 km/h), and each capped stretch is reported
    /// on stderr, in `savings.md` and in the files' metadata; climbs a run-up can take are never
    /// touched (Urban Delivery's corridors are unchanged). Kept, such a corridor has no feasible
    /// trajectory and its sections end `approximate`.
    #[arg(long)]
    pub keep_lower_bound: bool,
}

/// Parses `dv=1,2:nsigma=0.5,1` into the list of (dv_kmh, nsigma).
pub fn parse_grid(s: &str) -> anyhow::Result<Vec<(f64, f64)>> {
    let mut dv = None;
    let mut ns = None;
    for part in s.split(':') {
        let (key, vals) = part.split_once('=').with_context(|| format!("grid part `{part}` is not key=values"))?;
        let v: Vec<f64> = vals
            .split(',')
            .map(|x| x.trim().parse::<f64>().with_context(|| format!("grid value `{x}` in `{part}` is not a number")))
            .collect::<anyhow::Result<_>>()?;
        if v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
            bail!("grid values must be finite and >= 0: `{part}`");
        }
        match key.trim() {
            "dv" => dv = Some(v),
            "nsigma" => ns = Some(v),
            k => bail!("unknown grid key `{k}` (expected dv and nsigma)"),
        }
    }
    let (dv, ns) = (dv.context("grid needs dv=...")?, ns.context("grid needs nsigma=...")?);
    Ok(dv.iter().flat_map(|&d| ns.iter().map(move |&n| (d, n))).collect())
}

/// One run of the sweep.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SweepPoint {
    pub beta: f64,
    /// Status of the run (`solved`, `approximate`, `infeasible`; for an interpolated point the
    /// two runs' statuses joined by `/` unless both are solved).
    pub status: String,
    /// Sections whose status is not `solved` (for an interpolated point: in either run).
    pub open_sections: Vec<u32>,
    pub trip_time_s: f64,
    pub energy_in_j: f64,
    pub energy_regen_j: f64,
    pub energy_net_j: f64,
    pub loss_air_j: f64,
    pub loss_roll_j: f64,
    pub loss_brake_j: f64,
}

impl SweepPoint {
    fn of(beta: f64, s: &PmpSolution) -> Self {
        let t = &s.totals;
        SweepPoint {
            beta,
            status: s.status.label().to_string(),
            open_sections: s.sections.iter().filter(|x| x.status != pmp::SectionStatus::Solved).map(|x| x.section).collect(),
            trip_time_s: t.trip_time_s,
            energy_in_j: t.energy_in_j,
            energy_regen_j: t.energy_regen_j,
            energy_net_j: t.energy_net_j,
            loss_air_j: t.loss_air_j,
            loss_roll_j: t.loss_roll_j,
            loss_brake_j: t.loss_brake_j,
        }
    }
    fn lerp(a: &Self, b: &Self, x: f64) -> Self {
        let l = |p: f64, q: f64| p + (q - p) * x;
        let mut open: Vec<u32> = a.open_sections.iter().chain(&b.open_sections).copied().collect();
        open.sort_unstable();
        open.dedup();
        SweepPoint {
            beta: l(a.beta, b.beta),
            status: if a.status == "solved" && b.status == "solved" { "solved".to_string() } else { format!("{}/{}", a.status, b.status) },
            open_sections: open,
            trip_time_s: l(a.trip_time_s, b.trip_time_s),
            energy_in_j: l(a.energy_in_j, b.energy_in_j),
            energy_regen_j: l(a.energy_regen_j, b.energy_regen_j),
            energy_net_j: l(a.energy_net_j, b.energy_net_j),
            loss_air_j: l(a.loss_air_j, b.loss_air_j),
            loss_roll_j: l(a.loss_roll_j, b.loss_roll_j),
            loss_brake_j: l(a.loss_brake_j, b.loss_brake_j),
        }
    }
}

/// Result of one corridor of the study.
#[derive(Debug, Clone)]
pub struct StudyRow {
    pub dv_kmh: f64,
    pub nsigma: f64,
    pub regen: bool,
    pub benchmark: bool,
    /// Interpolated to the benchmark's trip time (for the benchmark: itself).
    pub at_bench: SweepPoint,
    pub status: String,
    pub solve_time_s: f64,
    pub sweep: Vec<SweepPoint>,
    /// The sweep's solution closest to the benchmark's trip time.
    pub closest: PmpSolution,
    pub corridor: Corridor,
}

/// β sweep of 4.5.1: bisection on the stabilisation speed v_s (β = ρA_f c_d v_s³, 4.14) until
/// the trip time brackets `t_target`, then linear interpolation between the two runs nearest
/// to it on either side (figure 4.2).
pub fn sweep_to_time(corridor: &Corridor, force: &ForceModel, regen: bool, t_target: f64, n: usize, h_max_m: f64) -> anyhow::Result<(SweepPoint, Vec<SweepPoint>, PmpSolution, String, f64)> {
    let t0 = std::time::Instant::now();
    let run = |v: f64| -> anyhow::Result<PmpSolution> {
        let mut st = PmpSettings::new(Beta::Constant(force.beta_for_speed(v)), regen);
        st.h_max_m = h_max_m;
        Ok(pmp::solve(corridor, force, &st)?)
    };
    let (mut lo, mut hi) = (3.0f64, 40.0f64); // stabilisation speeds, m/s
    let mut pts: Vec<(f64, SweepPoint, PmpSolution)> = Vec::new();
    for it in 0..n.max(2) {
        let v = match it {
            0 => lo,
            1 => hi,
            _ => 0.5 * (lo + hi),
        };
        let sol = run(v)?;
        let p = SweepPoint::of(force.beta_for_speed(v), &sol);
        if it >= 2 {
            if p.trip_time_s > t_target { lo = v } else { hi = v }
        }
        pts.push((v, p, sol));
    }
    // status: worst of the runs used
    let below = pts.iter().filter(|x| x.1.trip_time_s <= t_target).min_by(|a, b| (t_target - a.1.trip_time_s).total_cmp(&(t_target - b.1.trip_time_s)));
    let above = pts.iter().filter(|x| x.1.trip_time_s > t_target).min_by(|a, b| (a.1.trip_time_s - t_target).total_cmp(&(b.1.trip_time_s - t_target)));
    let (at, closest, status) = match (below, above) {
        (Some(b), Some(a)) => {
            let x = (t_target - a.1.trip_time_s) / (b.1.trip_time_s - a.1.trip_time_s);
            let closest = if (a.1.trip_time_s - t_target).abs() < (t_target - b.1.trip_time_s).abs() { a.2.clone() } else { b.2.clone() };
            let at = SweepPoint::lerp(&a.1, &b.1, x);
            let st = at.status.clone();
            (at, closest, st)
        }
        _ => {
            let p = pts.iter().min_by(|a, b| (a.1.trip_time_s - t_target).abs().total_cmp(&(b.1.trip_time_s - t_target).abs())).context("empty sweep")?;
            (p.1.clone(), p.2.clone(), "time_not_bracketed".to_string())
        }
    };
    let mut sweep: Vec<SweepPoint> = pts.iter().map(|x| x.1.clone()).collect();
    sweep.sort_by(|a, b| a.beta.total_cmp(&b.beta));
    Ok((at, sweep, closest, status, t0.elapsed().as_secs_f64()))
}

fn metadata(table: &corridor_schemas::Table, settings: &serde_json::Value) -> BTreeMap<String, String> {
    let mut md = BTreeMap::new();
    md.insert(corridor_schemas::META_SETTINGS.to_string(), settings.to_string());
    md.insert(corridor_schemas::META_SCHEMA.to_string(), format!("{}/{}", table.name, table.version));
    md.insert(corridor_schemas::META_TOOL_VERSION.to_string(), env!("CARGO_PKG_VERSION").to_string());
    md
}

/// Writes a PMP trajectory (table `pmp_trajectory`).
pub fn write_trajectory(path: &Path, sol: &PmpSolution, force: &ForceModel, corridor: &Corridor, settings: &serde_json::Value) -> anyhow::Result<()> {
    let k_lo: Vec<f64> = corridor.v_lo_mps.iter().map(|&v| force.kinetic_energy(v)).collect();
    let k_hi: Vec<f64> = corridor.v_hi_mps.iter().map(|&v| force.kinetic_energy(v)).collect();
    let regime: Vec<&str> = sol.regime.iter().map(|r| r.name()).collect();
    let mut df = df!(
        "s_m" => &sol.s_m,
        "t_s" => &sol.t_s,
        "v_mps" => &sol.v_mps,
        "k_j" => &sol.k_j,
        "psi" => &sol.psi,
        "regime" => regime,
        "f_t_n" => &sol.f_t_n,
        "f_br_n" => &sol.f_br_n,
        "f_bl_n" => &sol.f_bl_n,
        "k_lo_j" => k_lo,
        "k_hi_j" => k_hi,
        "section" => &corridor.section,
    )?;
    crate::io::write_parquet(path, &mut df, &metadata(&corridor_schemas::PMP_TRAJECTORY, settings))?;
    Ok(())
}

/// Writes a corridor next to its trajectory (table `corridor`, through the corridor module).
pub fn write_corridor(path: &Path, c: &Corridor, settings: &serde_json::Value) -> anyhow::Result<()> {
    crate::corridor::write_corridor(path, c, settings.to_string())?;
    Ok(())
}

fn dir_name(dv: f64, ns: f64, regen: bool) -> String {
    format!("{}_{}_{}", trim(dv), trim(ns), if regen { "regen" } else { "noregen" })
}

fn trim(x: f64) -> String {
    let s = format!("{x}");
    s
}

/// Runs the study on an already built set of corridors (used by the command and by tests).
/// `corridors` holds (dv_kmh, nsigma, corridor); `bench` is the benchmark corridor.
pub fn study(bench: &Corridor, corridors: &[(f64, f64, Corridor)], force: &ForceModel, modes: &[bool], sweep_n: usize, h_max_m: f64, progress: &indicatif::ProgressBar) -> anyhow::Result<Vec<StudyRow>> {
    use rayon::prelude::*;
    let t0 = std::time::Instant::now();
    let bsol = pmp::solve(bench, force, &{
        let mut s = PmpSettings::new(Beta::from_reference(bench, force), false);
        s.h_max_m = h_max_m;
        s
    })?;
    let bp = SweepPoint { beta: f64::NAN, ..SweepPoint::of(0.0, &bsol) };
    let t_bench = bp.trip_time_s;
    let mut rows = vec![StudyRow {
        dv_kmh: 1.0,
        nsigma: 0.5,
        regen: false,
        benchmark: true,
        at_bench: bp.clone(),
        status: bsol.status.label().to_string(),
        solve_time_s: t0.elapsed().as_secs_f64(),
        sweep: vec![bp],
        closest: bsol,
        corridor: bench.clone(),
    }];
    progress.inc(1);
    let jobs: Vec<(f64, f64, &Corridor, bool)> = corridors.iter().flat_map(|(d, n, c)| modes.iter().map(move |&r| (*d, *n, c, r))).collect();
    let mut out: Vec<StudyRow> = jobs
        .par_iter()
        .map(|&(dv, ns, c, regen)| {
            let (at, sweep, closest, status, time) = sweep_to_time(c, force, regen, t_bench, sweep_n, h_max_m)?;
            progress.inc(1);
            Ok(StudyRow { dv_kmh: dv, nsigma: ns, regen, benchmark: false, at_bench: at, status, solve_time_s: time, sweep, closest, corridor: c.clone() })
        })
        .collect::<anyhow::Result<_>>()?;
    rows.append(&mut out);
    Ok(rows)
}

/// The savings table.
pub fn savings_frame(rows: &[StudyRow], force: &ForceModel) -> anyhow::Result<DataFrame> {
    let e_b = rows.iter().find(|r| r.benchmark).map(|r| r.at_bench.energy_net_j).context("no benchmark row")?;
    let col = |f: &dyn Fn(&StudyRow) -> f64| -> Vec<f64> { rows.iter().map(f).collect() };
    let df = df!(
        "dv_kmh" => col(&|r| r.dv_kmh),
        "nsigma" => col(&|r| r.nsigma),
        "regen" => rows.iter().map(|r| r.regen).collect::<Vec<_>>(),
        "benchmark" => rows.iter().map(|r| r.benchmark).collect::<Vec<_>>(),
        "energy_in_j" => col(&|r| r.at_bench.energy_in_j),
        "energy_regen_j" => col(&|r| r.at_bench.energy_regen_j),
        "energy_net_j" => col(&|r| r.at_bench.energy_net_j),
        "trip_time_s" => col(&|r| r.at_bench.trip_time_s),
        "beta" => col(&|r| r.at_bench.beta),
        "v_s_kmh" => col(&|r| v_s_kmh(r.at_bench.beta, force)),
        "savings_pct" => col(&|r| 100.0 * (e_b - r.at_bench.energy_net_j) / e_b),
        "loss_air_pct" => col(&|r| 100.0 * r.at_bench.loss_air_j / e_b),
        "loss_roll_pct" => col(&|r| 100.0 * r.at_bench.loss_roll_j / e_b),
        "loss_brake_pct" => col(&|r| 100.0 * r.at_bench.loss_brake_j / e_b),
        "energy_in_pct" => col(&|r| 100.0 * r.at_bench.energy_in_j / e_b),
        "status" => rows.iter().map(|r| r.status.clone()).collect::<Vec<_>>(),
        "solve_time_s" => col(&|r| r.solve_time_s),
        "sweep_runs" => rows.iter().map(|r| r.sweep.len() as u32).collect::<Vec<_>>(),
        // of the sweep's run closest to the benchmark's trip time (the one whose trajectory is written)
        "sections" => rows.iter().map(|r| r.closest.sections.len() as u32).collect::<Vec<_>>(),
        "sections_solved" => rows.iter().map(|r| solved_sections(&r.closest)).collect::<Vec<_>>(),
        // of either run interpolated to the benchmark's trip time, `;`-separated
        "open_sections" => rows.iter().map(|r| join_sections(&r.at_bench.open_sections)).collect::<Vec<_>>(),
    )?;
    Ok(df)
}

/// `sections.csv`: one line per stop-to-stop section of a solve, with its status, so that a
/// user sees which sections are `approximate` and where they are on the road.
pub fn sections_csv(sol: &PmpSolution) -> String {
    let mut s = String::from("section,s_start_m,s_end_m,status,open_at_m,residual,links,energy_in_j,energy_regen_j,energy_net_j,trip_time_s,cost_j\n");
    for x in &sol.sections {
        let t = &x.totals;
        let (status, at, res) = match x.status {
            pmp::SectionStatus::Solved => ("solved", String::new(), String::new()),
            pmp::SectionStatus::Approximate { at_s_m, residual } => ("approximate", format!("{at_s_m:.2}"), format!("{residual:.4}")),
            pmp::SectionStatus::Infeasible { at_s_m } => ("infeasible", format!("{at_s_m:.2}"), String::new()),
        };
        s.push_str(&format!(
            "{},{:.2},{:.2},{status},{at},{res},{},{:.1},{:.1},{:.1},{:.3},{:.1}\n",
            x.section,
            x.s_start_m,
            x.s_end_m,
            x.links,
            t.energy_in_j,
            t.energy_regen_j,
            t.energy_net_j,
            t.trip_time_s,
            t.cost_j
        ));
    }
    s
}

/// The stabilisation speed of β (4.14: β = ρA_f c_d v_s³), km/h.
fn v_s_kmh(beta: f64, force: &ForceModel) -> f64 {
    3.6 * (beta / force.beta_for_speed(1.0)).cbrt()
}

/// `sweep.csv`: every run of a corridor's β sweep (the points of figure 4.2), with its status
/// and its open sections (`;`-separated section indices).
pub fn sweep_csv(sweep: &[SweepPoint], force: &ForceModel) -> String {
    let mut s = String::from("beta,v_s_kmh,trip_time_s,energy_in_j,energy_regen_j,energy_net_j,status,open_sections\n");
    for p in sweep {
        let vs = if p.beta.is_finite() { format!("{:.3}", v_s_kmh(p.beta, force)) } else { String::new() };
        let beta = if p.beta.is_finite() { format!("{:.6}", p.beta) } else { String::new() };
        s.push_str(&format!("{beta},{vs},{:.3},{:.1},{:.1},{:.1},{},{}\n", p.trip_time_s, p.energy_in_j, p.energy_regen_j, p.energy_net_j, p.status, join_sections(&p.open_sections)));
    }
    s
}

fn join_sections(v: &[u32]) -> String {
    v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(";")
}

/// Sections of a solve whose ψ closed and whose necessary conditions hold (`solved`).
fn solved_sections(sol: &PmpSolution) -> u32 {
    sol.sections.iter().filter(|x| x.status == pmp::SectionStatus::Solved).count() as u32
}

/// The Markdown report.
pub fn savings_markdown(rows: &[StudyRow], force: &ForceModel, cycle_name: &str) -> String {
    let e_b = rows.iter().find(|r| r.benchmark).map(|r| r.at_bench.energy_net_j).unwrap_or(f64::NAN);
    let t_b = rows.iter().find(|r| r.benchmark).map(|r| r.at_bench.trip_time_s).unwrap_or(f64::NAN);
    let mut s = format!(
        "# PMP corridor study (thesis 4.5.1) on `{cycle_name}`\n\nBenchmark: corridor v∆ = 1 km/h, nΣ = 0.5, β per subsection from v_ref (4.14), no regeneration: \
net energy {:.2} MJ, driving time {:.1} s. Every other corridor: β swept and energy interpolated to the benchmark's trip time (fig. 4.2). \
Losses are normalised by the benchmark's net energy (figs. 4.3, 4.4). Thesis (Trosa cycle, no regeneration): 6.6 % at (4 km/h, 1).\n\n\
| v∆ km/h | nΣ | regen | energy in % | regen MJ | net MJ | trip s | v_s km/h | savings % | air % | rolling % | braking % | status | sections solved | open sections | solve s |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        e_b / 1e6,
        t_b
    );
    for r in rows {
        let p = &r.at_bench;
        let vs = if p.beta.is_finite() { format!("{:.1}", v_s_kmh(p.beta, force)) } else { "v_ref".into() };
        s.push_str(&format!(
            "| {}{} | {} | {} | {:.1} | {:.2} | {:.3} | {:.1} | {} | {:.2} | {:.1} | {:.1} | {:.1} | {} | {}/{} | {} | {:.2} |\n",
            r.dv_kmh,
            if r.benchmark { " (benchmark)" } else { "" },
            r.nsigma,
            if r.regen { "yes" } else { "no" },
            100.0 * p.energy_in_j / e_b,
            p.energy_regen_j / 1e6,
            p.energy_net_j / 1e6,
            p.trip_time_s,
            vs,
            100.0 * (e_b - p.energy_net_j) / e_b,
            100.0 * p.loss_air_j / e_b,
            100.0 * p.loss_roll_j / e_b,
            100.0 * p.loss_brake_j / e_b,
            r.status,
            solved_sections(&r.closest),
            r.closest.sections.len(),
            join_sections(&p.open_sections),
            r.solve_time_s
        ));
    }
    s
}

/// Figure 4.2: energy against trip time of every sweep, the benchmark's trip time marked.
pub fn fig_4_2(rows: &[StudyRow]) -> String {
    use crate::plot::{Figure, Panel, Series};
    let palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
    let t_b = rows.iter().find(|r| r.benchmark).map(|r| r.at_bench.trip_time_s).unwrap_or(0.0);
    let mut series = Vec::new();
    let (mut emin, mut emax) = (f64::INFINITY, f64::NEG_INFINITY);
    for (k, r) in rows.iter().filter(|r| !r.benchmark).enumerate() {
        let mut pts: Vec<&SweepPoint> = r.sweep.iter().filter(|p| (p.trip_time_s - t_b).abs() < 0.25 * t_b).collect();
        pts.sort_by(|a, b| a.trip_time_s.total_cmp(&b.trip_time_s));
        for p in &pts {
            emin = emin.min(p.energy_net_j / 1e6);
            emax = emax.max(p.energy_net_j / 1e6);
        }
        let mut s = Series::new(format!("({}, {}) {}", r.dv_kmh, r.nsigma, if r.regen { "regen" } else { "" }), pts.iter().map(|p| p.trip_time_s).collect(), pts.iter().map(|p| p.energy_net_j / 1e6).collect(), palette[k % palette.len()]);
        if r.regen {
            s = s.dashed();
        }
        series.push(s);
    }
    if let Some(b) = rows.iter().find(|r| r.benchmark) {
        let e = b.at_bench.energy_net_j / 1e6;
        emin = emin.min(e);
        emax = emax.max(e);
        series.push(Series::new("benchmark", vec![t_b - 1.0, t_b, t_b + 1.0], vec![e, e, e], "black"));
        series.push(Series::new("benchmark trip time", vec![t_b, t_b], vec![emin, emax], "#444").dashed());
    }
    Figure {
        title: "Net energy against trip time, β swept per corridor (thesis fig. 4.2)".into(),
        x_label: "trip time, s".into(),
        panels: vec![Panel { y_label: "net energy, MJ".into(), series, spans: vec![], y_range: None }],
        width: 1000.0,
        panel_height: 420.0,
    }
    .to_svg()
}

/// Figure 4.5: speed over one section for a few corridors with their bounds.
pub fn fig_4_5(rows: &[StudyRow], regen: bool, pick: &[(f64, f64)]) -> Option<String> {
    use crate::plot::{Figure, Panel, Series};
    let palette = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];
    let chosen: Vec<&StudyRow> = pick.iter().filter_map(|&(d, n)| rows.iter().find(|r| !r.benchmark && r.regen == regen && r.dv_kmh == d && r.nsigma == n)).collect();
    let first = chosen.first()?;
    // the longest section
    let secs = pmp::sections(&first.corridor);
    let &(_, i0, i1) = secs.iter().max_by(|a, b| (a.2 - a.1).cmp(&(b.2 - b.1)))?;
    let mut series = Vec::new();
    for (k, r) in chosen.iter().enumerate() {
        let x: Vec<f64> = r.closest.s_m[i0..=i1].to_vec();
        let col = palette[k % palette.len()];
        series.push(Series::new(format!("({}, {}) v", r.dv_kmh, r.nsigma), x.clone(), r.closest.v_mps[i0..=i1].iter().map(|v| v * 3.6).collect(), col));
        series.push(Series::new(format!("({}, {}) bounds", r.dv_kmh, r.nsigma), x.clone(), r.corridor.v_hi_mps[i0..=i1].iter().map(|v| v * 3.6).collect(), col).dashed());
        series.push(Series::new("", x, r.corridor.v_lo_mps[i0..=i1].iter().map(|v| v * 3.6).collect(), col).dashed());
    }
    let alt = Series::new("altitude", first.corridor.s_m[i0..=i1].to_vec(), first.corridor.alt_m[i0..=i1].to_vec(), "#555");
    Some(
        Figure {
            title: format!("Speed over the longest section, {} (thesis fig. {})", if regen { "regenerative braking" } else { "basic model" }, if regen { "4.6" } else { "4.5" }),
            x_label: "distance, m".into(),
            panels: vec![
                Panel { y_label: "speed, km/h".into(), series, spans: vec![], y_range: None },
                Panel { y_label: "altitude, m".into(), series: vec![alt], spans: vec![], y_range: None },
            ],
            width: 1100.0,
            panel_height: 300.0,
        }
        .to_svg(),
    )
}

/// Writes every output of the study.
pub fn write_outputs(out: &Path, rows: &[StudyRow], force: &ForceModel, cycle_name: &str, settings: &serde_json::Value, caps: &[String]) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    for r in rows {
        let dir = if r.benchmark { out.join("benchmark") } else { out.join(dir_name(r.dv_kmh, r.nsigma, r.regen)) };
        write_corridor(&dir.join("corridor.parquet"), &r.corridor, settings)?;
        write_trajectory(&dir.join("trajectory.parquet"), &r.closest, force, &r.corridor, settings)?;
        crate::io::write_text(&dir.join("sections.csv"), &sections_csv(&r.closest))?;
        crate::io::write_text(&dir.join("sweep.csv"), &sweep_csv(&r.sweep, force))?;
    }
    let mut df = savings_frame(rows, force)?;
    crate::io::write_parquet(&out.join("savings.parquet"), &mut df, &metadata(&corridor_schemas::PMP_SAVINGS, settings))?;
    let mut md = savings_markdown(rows, force, cycle_name);
    if !caps.is_empty() {
        md += "\n## Lower bounds capped to what the truck reaches\n\n";
        md += &format!(
            "Where full power from v_hi cannot hold v_lo (no run-up suffices), v_lo was capped {:.1} km/h under the fastest reachable speed (`--keep-lower-bound` keeps it):\n\n",
            corridor_optimizer::mps_to_kmh(REACH_MARGIN_MPS)
        );
        for c in caps {
            md += &format!("- {c}\n");
        }
    }
    crate::io::write_text(&out.join("savings.md"), &md)?;
    crate::io::write_text(&out.join("fig_4_2_energy_vs_time.svg"), &fig_4_2(rows))?;
    let pick = [(1.0, 0.5), (6.0, 0.5), (1.0, 2.0)];
    if let Some(svg) = fig_4_5(rows, false, &pick) {
        crate::io::write_text(&out.join("fig_4_5_section.svg"), &svg)?;
    }
    if let Some(svg) = fig_4_5(rows, true, &pick) {
        crate::io::write_text(&out.join("fig_4_6_section_regen.svg"), &svg)?;
    }
    Ok(())
}

/// Runs the command.
pub fn run(args: Args, g: &crate::cli::Global) -> anyhow::Result<i32> {
    let grid = parse_grid(&args.grid)?;
    if args.sweep < 3 {
        bail!("--sweep must be at least 3, got {}", args.sweep);
    }
    let (cycle_name, force, bench, corridors, caps) = load_inputs(&args, &grid)?;
    if !g.quiet {
        for c in &caps {
            eprintln!("note: {c}");
        }
    }
    let modes: Vec<bool> = if args.regen { vec![false, true] } else { vec![false] };
    let total = 1 + corridors.len() * modes.len();
    let pb = if g.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(total as u64) };
    pb.set_style(indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} corridors ({elapsed})").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()));
    pb.set_message("pmp study");
    let rows = study(&bench, &corridors, &force, &modes, args.sweep, args.h_max_m, &pb)?;
    pb.finish_and_clear();
    let settings = serde_json::json!({
        "command": "optimize pmp",
        "cycle": args.cycle.display().to_string(),
        "stats": args.stats.display().to_string(),
        "vehicle": args.vehicle,
        "force": force,
        "grid": args.grid,
        "regen_modes": modes,
        "sweep": args.sweep,
        "h_max_m": args.h_max_m,
        "benchmark": {"dv_kmh": 1.0, "nsigma": 0.5, "beta": "per subsection from v_ref (4.14)"},
        "lower_bound": crate::corridor::lower_bound_policy(args.keep_lower_bound),
        "lower_bound_capped": caps,
    });
    write_outputs(&args.out, &rows, &force, &cycle_name, &settings, &caps)?;
    if !g.quiet {
        eprintln!("wrote {} ({} corridors)", args.out.display(), rows.len());
    }
    let all_solved = rows.iter().all(|r| r.status == "solved");
    Ok(if all_solved { 0 } else { 3 })
}

/// The benchmark and the grid's corridors, and one line per corridor whose lower bound was
/// capped ([`corridor_optimizer::corridor::cap_lower_bound_to_reach`]).
type Inputs = (String, ForceModel, Corridor, Vec<(f64, f64, Corridor)>, Vec<String>);

/// Reads the cycle, statistics and vehicle and builds the benchmark and the grid's corridors,
/// capping each lower bound at the reachable speed unless `--keep-lower-bound`.
fn load_inputs(args: &Args, grid: &[(f64, f64)]) -> anyhow::Result<Inputs> {
    use corridor_optimizer::corridor::{CorridorSettings, build_corridor};
    let cycle = super::read_cycle(&args.cycle)?;
    let stats = super::read_stats(&args.stats)?;
    let vehicle = super::load_vehicle(&args.vehicle)?;
    let force = vehicle.force.clone();
    let mut caps = Vec::new();
    let mut build = |dv: f64, ns: f64| -> anyhow::Result<Corridor> {
        let st = CorridorSettings::chapter4(dv, ns)?;
        let mut c = build_corridor(&cycle, &stats, &force, &st).with_context(|| format!("building corridor ({dv} km/h, {ns})"))?.corridor;
        if !args.keep_lower_bound {
            caps.extend(crate::corridor::cap_lower_bound(&mut c, &force, &format!("corridor ({dv} km/h, {ns})")));
        }
        Ok(c)
    };
    let bench = build(1.0, 0.5)?;
    let corridors = grid.iter().map(|&(d, n)| Ok((d, n, build(d, n)?))).collect::<anyhow::Result<Vec<_>>>()?;
    Ok((cycle.name.clone(), force, bench, corridors, caps))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_parses_and_rejects() {
        let g = parse_grid("dv=1,2:nsigma=0.5,1").unwrap();
        assert_eq!(g, vec![(1.0, 0.5), (1.0, 1.0), (2.0, 0.5), (2.0, 1.0)]);
        assert!(parse_grid("dv=1").is_err());
        assert!(parse_grid("dv=a:nsigma=1").is_err());
        assert!(parse_grid("dv=1:nsigma=1:x=2").is_err());
    }
}
