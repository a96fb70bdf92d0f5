//! The chapter 5 scenario study (thesis section 5.4, table 5.2, figures 5.7 and 5.8): for each
//! corridor width (v∆, nΣ) and neutral allowed or not, build the chapter 5 corridor (stops at
//! 10 km/h, lower bound after a rise at 60 % power), solve the fuel-optimal DP
//! ([`corridor_optimizer::dp`]) at the trip time of the benchmark (narrow corridor v∆ = 1 km/h,
//! nΣ = 0.1, no neutral) with β from a root search, re-simulate the optimal plan with the
//! forward simulator for the loss breakdown, and report savings against the benchmark.
//!
//! Inputs: a reference cycle, a `deceleration_stats` table, a vehicle preset. Outputs (written
//! by `corridor optimize dp`): `savings.parquet` / `savings.md`, and per scenario
//! `<dv>_<nsigma>_<neutral|gear>/{corridor.parquet, trajectory.parquet, trajectory.svg}`.

use corridor_optimizer::corridor::Corridor;
use corridor_optimizer::dp::{DpPoint, DpSolution, Mode};
use polars::prelude::*;

/// One scenario of the study: corridor width and whether neutral coasting is allowed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scenario {
    /// Allowed deviation v∆ from the reference speed, km/h.
    pub dv_kmh: f64,
    /// Allowed number of standard deviations nΣ of the deceleration rate.
    pub nsigma: f64,
    /// Coasting in neutral allowed.
    pub neutral: bool,
}

/// Thesis table 5.2, in its order.
pub const TABLE_5_2: [Scenario; 5] = [
    Scenario { dv_kmh: 1.0, nsigma: 0.1, neutral: false },
    Scenario { dv_kmh: 2.0, nsigma: 1.0, neutral: false },
    Scenario { dv_kmh: 4.0, nsigma: 1.0, neutral: false },
    Scenario { dv_kmh: 2.0, nsigma: 1.0, neutral: true },
    Scenario { dv_kmh: 4.0, nsigma: 1.0, neutral: true },
];

/// Fuel savings of table 5.2 in the thesis, %, same order as [`TABLE_5_2`].
pub const THESIS_SAVINGS_PCT: [f64; 5] = [0.0, 5.0, 8.0, 9.2, 12.7];

impl Scenario {
    /// Parses `dv:nsigma:neutral` with neutral `yes|no|true|false|neutral|gear`.
    pub fn parse(text: &str) -> Result<Scenario, String> {
        let parts: Vec<&str> = text.trim().split(':').collect();
        if parts.len() != 3 {
            return Err(format!("scenario `{text}`: expected dv_kmh:nsigma:neutral, e.g. 4:1:yes"));
        }
        let num = |s: &str, what: &str| -> Result<f64, String> {
            let v: f64 = s.trim().parse().map_err(|_| format!("scenario `{text}`: {what} `{s}` is not a number"))?;
            if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(format!("scenario `{text}`: {what} must be >= 0")) }
        };
        let neutral = match parts[2].trim().to_ascii_lowercase().as_str() {
            "yes" | "true" | "y" | "neutral" => true,
            "no" | "false" | "n" | "gear" => false,
            other => return Err(format!("scenario `{text}`: neutral must be yes or no, got `{other}`")),
        };
        Ok(Scenario { dv_kmh: num(parts[0], "dv_kmh")?, nsigma: num(parts[1], "nsigma")?, neutral })
    }

    /// Parses a comma-separated list.
    pub fn parse_list(text: &str) -> Result<Vec<Scenario>, String> {
        text.split(',').filter(|s| !s.trim().is_empty()).map(Scenario::parse).collect()
    }

    /// Directory name `<dv>_<nsigma>_<neutral|gear>`, e.g. `4_1_neutral`, `1_0.1_gear`.
    pub fn dir_name(&self) -> String {
        format!("{}_{}_{}", self.dv_kmh, self.nsigma, if self.neutral { "neutral" } else { "gear" })
    }

    /// `v∆ = 4 km/h, nΣ = 1, neutral` for reports.
    pub fn label(&self) -> String {
        format!("v∆ = {} km/h, nΣ = {}, {}", self.dv_kmh, self.nsigma, if self.neutral { "neutral" } else { "no neutral" })
    }
}

/// The trajectory table (`trajectory.parquet` of `corridor optimize dp`).
pub fn trajectory_frame(points: &[DpPoint]) -> PolarsResult<DataFrame> {
    let f = |g: fn(&DpPoint) -> f64| points.iter().map(g).collect::<Vec<f64>>();
    df!(
        "s_m" => f(|p| p.s_m),
        "t_s" => f(|p| p.t_s),
        "v_mps" => f(|p| p.v_mps),
        "gear" => points.iter().map(|p| p.gear as u32).collect::<Vec<u32>>(),
        "mode" => points.iter().map(|p| p.mode.as_str()).collect::<Vec<&str>>(),
        "engine_speed_rpm" => f(|p| p.engine_speed_radps * 60.0 / (2.0 * std::f64::consts::PI)),
        "engine_speed_radps" => f(|p| p.engine_speed_radps),
        "flywheel_torque_nm" => f(|p| p.flywheel_torque_nm),
        "brake_force_n" => f(|p| p.brake_force_n),
        "fuel_rate_gps" => f(|p| p.fuel_rate_gps),
        "fuel_g" => f(|p| p.fuel_g),
    )
}

/// Neutral stretches [s0, s1) of a trajectory.
pub fn neutral_spans(points: &[DpPoint]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for w in points.windows(2) {
        if w[0].mode == Mode::CoastNeutral {
            match out.last_mut() {
                Some(last) if (last.1 - w[0].s_m).abs() < 1e-6 => last.1 = w[1].s_m,
                _ => out.push((w[0].s_m, w[1].s_m)),
            }
        }
    }
    out
}

/// Figure 5.7: corridor, optimal speed (and the benchmark's) and gear over distance, neutral
/// stretches shaded.
pub fn trajectory_svg(title: &str, corridor: &Corridor, sol: &DpSolution, benchmark: Option<&DpSolution>) -> String {
    use crate::plot::{Figure, Panel, Series, Span};
    let km = |v: &[f64]| v.iter().map(|x| x / 1000.0).collect::<Vec<f64>>();
    let kmh = |v: &[f64]| v.iter().map(|x| x * 3.6).collect::<Vec<f64>>();
    let s_km = km(&corridor.s_m);
    let ts: Vec<f64> = sol.trajectory.iter().map(|p| p.s_m).collect();
    let tv: Vec<f64> = sol.trajectory.iter().map(|p| p.v_mps).collect();
    let spans: Vec<Span> =
        neutral_spans(&sol.trajectory).into_iter().map(|(a, b)| Span { x0: a / 1000.0, x1: b / 1000.0, color: "#f4a261".into() }).collect();
    let mut speed = Panel {
        y_label: "speed, km/h".into(),
        series: vec![
            Series::new("v_hi", s_km.clone(), kmh(&corridor.v_hi_mps), "#888").dashed(),
            Series::new("v_lo", s_km.clone(), kmh(&corridor.v_lo_mps), "#888").dashed(),
            Series::new("v_ref", s_km.clone(), kmh(&corridor.v_ref_mps), "#bbb").step(),
            Series::new("DP", km(&ts), kmh(&tv), "#1d3557"),
        ],
        spans: spans.clone(),
        y_range: None,
    };
    if let Some(b) = benchmark {
        let bs: Vec<f64> = b.trajectory.iter().map(|p| p.s_m).collect();
        let bv: Vec<f64> = b.trajectory.iter().map(|p| p.v_mps).collect();
        speed.series.push(Series::new("benchmark", km(&bs), kmh(&bv), "#e63946"));
    }
    let gear = Panel {
        y_label: "gear (0 = neutral)".into(),
        series: vec![Series::new("gear", km(&ts), sol.trajectory.iter().map(|p| p.gear as f64).collect(), "#2a9d8f").step()],
        spans,
        y_range: Some((0.0, 15.0)),
    };
    let alt = Panel {
        y_label: "altitude, m".into(),
        series: vec![Series::new("altitude", s_km, corridor.alt_m.clone(), "#6d597a")],
        spans: Vec::new(),
        y_range: None,
    };
    Figure { title: title.into(), x_label: "distance, km".into(), panels: vec![speed, gear, alt], width: 1200.0, panel_height: 220.0 }.to_svg()
}

/// Settings of the study (everything but the inputs); written into the outputs' metadata.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct StudySettings {
    /// DP settings (β is the benchmark's; the others are calibrated).
    pub dp: corridor_optimizer::dp::DpSettings,
    /// Scenarios, in report order.
    pub scenarios: Vec<Scenario>,
    /// The benchmark scenario (solved first, with `dp.beta_gps`).
    pub benchmark: Scenario,
    /// Equal trip time tolerance (relative; thesis: equal; issue: 0.1 %).
    pub time_rel_tol: f64,
    /// Largest number of DP solves of one β search.
    pub max_beta_iter: usize,
    /// Chapter 5 stop speed, km/h.
    pub stop_speed_kmh: f64,
    /// Chapter 5 fraction of maximum power for the lower bound after a rise.
    pub accel_power_fraction: f64,
    /// Lower the corridor's lower bound where even full power cannot follow it (the
    /// builder's `repair_lower_bound` with the point-mass model, then
    /// `corridor_optimizer::dp::repair_lower_bound` with the powertrain; Urban Delivery asks
    /// 84 km/h on a 4.3 % climb at 24.9 km, ≈ 330 kW for the 26 t truck of 250 kW).
    #[serde(default)]
    pub repair_lower_bound: bool,
}

/// Result of one scenario.
#[derive(Debug, Clone)]
pub struct ScenarioResult {
    pub scenario: Scenario,
    pub benchmark: bool,
    pub corridor: Corridor,
    pub solution: DpSolution,
    /// β search (None for the benchmark).
    pub calibration: Option<corridor_optimizer::dp::BetaCalibration>,
    /// Wall-clock time of all solves of this scenario (incl. the β search), s.
    pub solve_time_s: f64,
    /// Fuel savings against the benchmark, %.
    pub savings_pct: f64,
}

/// Inputs of the study.
pub struct StudyInputs<'a> {
    pub cycle: &'a corridor_optimizer::cycle::ReferenceCycle,
    pub stats: &'a corridor_optimizer::stats::DecelTable,
    pub vehicle: &'a corridor_optimizer::vehicle::Vehicle,
}

/// Builds the chapter 5 corridor of a scenario.
pub fn scenario_corridor(inp: &StudyInputs<'_>, sc: &Scenario, st: &StudySettings) -> crate::Result<corridor_optimizer::corridor::CorridorBuild> {
    use corridor_optimizer::corridor::{CorridorSettings, build_corridor};
    let cs = CorridorSettings {
        dv_kmh: sc.dv_kmh,
        nsigma: sc.nsigma,
        accel_power_fraction: st.accel_power_fraction,
        stop_speed_kmh: st.stop_speed_kmh,
        ds_m: st.dp.ds_m,
        repair_lower_bound: st.repair_lower_bound,
        ..CorridorSettings::default()
    };
    Ok(build_corridor(inp.cycle, inp.stats, &inp.vehicle.force, &cs)?)
}

/// Runs the study: the benchmark first (β = `settings.dp.beta_gps`), then every other scenario
/// with β calibrated to the benchmark's trip time. `progress` is called after each scenario.
pub fn run_study(inp: &StudyInputs<'_>, st: &StudySettings, mut progress: impl FnMut(&ScenarioResult)) -> crate::Result<Vec<ScenarioResult>> {
    use corridor_optimizer::dp::{DpSettings, DpSolver, DpStatus, calibrate_beta};
    let pt = inp
        .vehicle
        .powertrain
        .as_ref()
        .ok_or_else(|| crate::Error::Usage(format!("vehicle `{}` has no powertrain; the chapter 5 DP needs one (e.g. thesis-ch5)", inp.vehicle.name)))?;
    let mut order: Vec<Scenario> = vec![st.benchmark];
    order.extend(st.scenarios.iter().copied().filter(|s| *s != st.benchmark));
    let mut out: Vec<ScenarioResult> = Vec::new();
    let mut bench_time: Option<f64> = None;
    let mut bench_fuel = f64::NAN;
    for sc in order {
        let build = scenario_corridor(inp, &sc, st)?;
        let mut corridor = build.corridor;
        if st.repair_lower_bound {
            corridor_optimizer::dp::repair_lower_bound(&mut corridor, pt, &st.dp)?;
        }
        let dps = DpSettings { allow_neutral: sc.neutral, ..st.dp.clone() };
        let solver = DpSolver::new(&corridor, pt, dps)?;
        let t0 = std::time::Instant::now();
        let is_bench = sc == st.benchmark;
        let (solution, calibration) = match (is_bench, bench_time) {
            (false, Some(t)) => {
                let (s, c) = calibrate_beta(&solver, t, st.dp.beta_gps, st.time_rel_tol, st.max_beta_iter);
                (s, Some(c))
            }
            _ => (solver.solve(), None),
        };
        let solve_time_s = t0.elapsed().as_secs_f64();
        if is_bench {
            if solution.status == DpStatus::Solved {
                bench_time = Some(solution.trip_time_s);
                bench_fuel = solution.fuel_g;
            }
        }
        let savings_pct = if solution.status == DpStatus::Solved { 100.0 * (1.0 - solution.fuel_g / bench_fuel) } else { f64::NAN };
        let r = ScenarioResult { scenario: sc, benchmark: is_bench, corridor, solution, calibration, solve_time_s, savings_pct };
        progress(&r);
        out.push(r);
    }
    // Report order: the scenario list (benchmark first if it was not listed).
    let mut sorted: Vec<ScenarioResult> = Vec::new();
    if !st.scenarios.contains(&st.benchmark) {
        sorted.push(out.remove(0));
    }
    for sc in &st.scenarios {
        if let Some(i) = out.iter().position(|r| r.scenario == *sc) {
            sorted.push(out.remove(i));
        }
    }
    Ok(sorted)
}

/// Status of a row: `solved`, `infeasible`, or `time_not_matched` (β search did not reach the
/// tolerance).
pub fn row_status(r: &ScenarioResult) -> &'static str {
    use corridor_optimizer::dp::DpStatus;
    match (&r.solution.status, &r.calibration) {
        (DpStatus::Solved, Some(c)) if !c.converged => "time_not_matched",
        (s, _) => s.as_str(),
    }
}

/// Fuel in l/100 km.
pub fn l_per_100km(fuel_g: f64, distance_m: f64, density_kg_per_l: f64) -> f64 {
    if distance_m > 0.0 { fuel_g / (density_kg_per_l * 1000.0) / (distance_m / 100_000.0) } else { f64::NAN }
}

/// Re-simulates a DP trajectory with the forward simulator (for the loss breakdown of figure
/// 5.8 and the cross-check of the DP's fuel): [`corridor_optimizer::sim::replay`] of the DP's
/// stored controls ([`DpSolution::replay_plan`]: nodes at the trajectory points, target speeds,
/// gears, the DP's grades and its open-clutch gear changes).
pub fn simulate_solution(
    vehicle: &corridor_optimizer::vehicle::Vehicle,
    _corridor: &Corridor,
    sol: &DpSolution,
) -> corridor_optimizer::Result<corridor_optimizer::sim::SimResult> {
    use corridor_optimizer::sim::{SimSettings, replay};
    let (plan, controls) = sol.replay_plan();
    replay(vehicle, &plan, &controls, &SimSettings::default())
}

/// Linear interpolation of y(x) at `at` (clamped).
pub fn interp(x: &[f64], y: &[f64], at: f64) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    if at <= x[0] {
        return y[0];
    }
    let n = x.len();
    if at >= x[n - 1] {
        return y[n - 1];
    }
    let i = x.partition_point(|&v| v <= at) - 1;
    let w = (at - x[i]) / (x[i + 1] - x[i]);
    y[i] + w * (y[i + 1] - y[i])
}
