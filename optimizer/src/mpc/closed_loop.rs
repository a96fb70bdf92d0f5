//! The receding-horizon loop (thesis 4.4): at every node solve the QP over the next N_H steps,
//! apply its first control to the nonlinear plant for one step, measure the speed, shift the
//! prediction as the next Taylor reference, repeat to the end of the cycle. Also the offline
//! direct reference of this module: the same QP over the whole cycle, re-linearised until its
//! Taylor point converges (sequential QP), played back on the same plant.

use super::grid::MpcGrid;
use super::plant::{EnergyBreakdown, Plant};
use super::qp::{MpcQp, QpInput};
use super::MpcSettings;
use crate::corridor::Corridor;
use crate::force::ForceModel;
use serde::{Deserialize, Serialize};

use super::qp::Control;

/// How one step's control was obtained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepStatus {
    /// The QP was solved.
    Solved,
    /// Solved to Clarabel's reduced accuracy.
    AlmostSolved,
    /// The QP ended with another Clarabel status (named); [`fallback_control`] was applied.
    Fallback { reason: String },
    /// Played back from a precomputed plan (offline reference).
    Planned,
}

impl StepStatus {
    /// Short label for tables: `solved`, `almost_solved`, `fallback:<status>`, `planned`.
    pub fn label(&self) -> String {
        match self {
            StepStatus::Solved => "solved".into(),
            StepStatus::AlmostSolved => "almost_solved".into(),
            StepStatus::Fallback { reason } => format!("fallback:{reason}"),
            StepStatus::Planned => "planned".into(),
        }
    }
}

/// One step of the loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Where the step starts, m.
    pub s_m: f64,
    pub status: StepStatus,
    /// Interior-point iterations (0 for a planned step).
    pub iterations: u32,
    /// QP update + solve wall time, ms.
    pub solve_ms: f64,
    /// The commanded forces (QP's first control or fallback).
    pub command: Control,
    /// Mean forces the plant applied after its own limits.
    pub applied: Control,
    /// Largest excursion outside the corridor inside the step (1 m resolution), km/h.
    pub worst_out_kmh: f64,
    /// Largest excursion outside the corridor the QP planned over its horizon through the soft
    /// bounds' slacks, km/h (0 when the hard bounds were feasible; 0 for fallback/planned steps).
    pub slack_kmh: f64,
}

/// Corridor violations of a run, at the nodes (the controller's constraint points) and inside
/// the steps (1 m resolution).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Violations {
    /// Nodes whose speed is outside the corridor by more than the tolerance.
    pub count: usize,
    /// Largest speed above v_hi at a node, km/h (0 if none).
    pub max_over_kmh: f64,
    /// Largest speed below v_lo at a node, km/h (0 if none).
    pub max_under_kmh: f64,
    /// Largest excursion inside a step (between nodes), km/h.
    pub max_in_step_kmh: f64,
    /// Distance driven outside the corridor by more than the tolerance, m.
    pub distance_m: f64,
    /// Tolerance used, km/h.
    pub tol_kmh: f64,
}

/// Solve-time and iteration statistics.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SolverStats {
    pub solve_ms_median: f64,
    pub solve_ms_p99: f64,
    pub solve_ms_max: f64,
    pub solve_ms_total: f64,
    pub iterations_median: f64,
    pub iterations_max: u32,
    /// Clarabel builds (1 per run when the update path works) and in-place updates.
    pub builds: usize,
    pub updates: usize,
}

/// A whole closed-loop (or played-back) run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoop {
    pub horizon_m: f64,
    pub n_h: usize,
    pub regen: bool,
    pub beta_w: f64,
    /// Nodes: position, time, speed (arrival speed at a stop, before the stop), bounds, reference.
    /// The run starts at the lowest speed the corridor allows at its first node (standstill
    /// for a cycle that starts with a stop).
    pub s_m: Vec<f64>,
    pub t_s: Vec<f64>,
    pub v_mps: Vec<f64>,
    pub v_lo_mps: Vec<f64>,
    pub v_hi_mps: Vec<f64>,
    pub v_ref_mps: Vec<f64>,
    pub alt_m: Vec<f64>,
    /// Per step (nodes − 1).
    pub steps: Vec<StepRecord>,
    pub energy: EnergyBreakdown,
    /// Driving time, s (stop dwell times not included).
    pub trip_time_s: f64,
    pub violations: Violations,
    /// Steps that used [`fallback_control`].
    pub fallbacks: usize,
    /// Steps whose QP needed the soft bounds (planned excursion above [`SLACK_USED_KMH`]), and
    /// the largest planned excursion, km/h. For the offline reference: nodes of the plan.
    pub soft_steps: usize,
    pub slack_max_kmh: f64,
    pub solver: SolverStats,
    /// Wall time of the whole run (QP assembly, solves, plant), s.
    pub wall_s: f64,
}

impl ClosedLoop {
    /// Real-time margin: seconds driven per second of computation.
    pub fn realtime_factor(&self) -> f64 {
        if self.wall_s > 0.0 { self.trip_time_s / self.wall_s } else { f64::INFINITY }
    }
}

/// A QP counts as having used its soft bounds when it plans an excursion above this, km/h
/// (interior-point noise in unused slacks is ~1e-6 J, far below).
pub const SLACK_USED_KMH: f64 = 0.01;

/// Largest speed excursion outside the corridor that the slacks of `sol` (QP at node k) plan,
/// km/h.
pub fn planned_excursion_kmh(grid: &MpcGrid, model: &ForceModel, k: usize, sol: &super::qp::QpSolution) -> f64 {
    let mut worst = 0.0f64;
    for (j, (lo, hi)) in sol.slack_lo_j.iter().zip(&sol.slack_hi_j).enumerate() {
        let i = (k + j + 1).min(grid.n_nodes() - 1);
        let (kl, ku) = (grid.k_lo_j[i], grid.k_hi_j[i]);
        let under = model.speed(kl) - model.speed((kl - lo).max(0.0));
        let over = model.speed(ku + hi) - model.speed(ku);
        worst = worst.max(under).max(over);
    }
    worst * 3.6
}

/// Nearest-rank percentile of unsorted data (0 for empty input).
pub fn percentile(data: &[f64], p: f64) -> f64 {
    if data.is_empty() {
        return 0.0;
    }
    let mut v = data.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let rank = ((p / 100.0) * v.len() as f64).ceil().max(1.0) as usize;
    v[rank.min(v.len()) - 1]
}

/// The first Taylor reference (thesis 4.4): from K_0 at node k, full power (ZOH model) until the
/// reference speed is reached, then the reference speed; clamped into the corridor of each node
/// and floored at `k_floor`. Length N_H + 1.
pub fn initial_reference(grid: &MpcGrid, model: &ForceModel, k: usize, k0_j: f64, n_h: usize, k_floor: f64) -> Vec<f64> {
    let mut kr = Vec::with_capacity(n_h + 1);
    let mut cur = k0_j.max(0.0);
    kr.push(cur.max(k_floor));
    for j in 0..n_h {
        let g = k + j;
        if g < grid.n_steps() {
            let d = grid.dynamics[g];
            let next = d.next(cur, model.max_tractive_force(cur));
            let target = model.kinetic_energy(grid.v_ref_mps[g]);
            let aim = if cur < target { next.min(target) } else { target };
            cur = aim.clamp(grid.k_lo_j[g + 1], grid.k_hi_j[g + 1]);
        }
        kr.push(cur.max(k_floor));
    }
    kr
}

/// The previous prediction shifted by one step (thesis 4.4: "the state prediction from the
/// previous iteration"), its last entry repeated and clamped into the corridor of the new last
/// node; K_r,0 is the measured K_0. Floored at `k_floor`.
fn shifted_reference(grid: &MpcGrid, pred: &[f64], k: usize, k0_j: f64, k_floor: f64) -> Vec<f64> {
    let n_h = pred.len() - 1;
    let last_node = (k + n_h).min(grid.n_nodes() - 1);
    let mut kr = Vec::with_capacity(n_h + 1);
    kr.push(k0_j.max(k_floor));
    for j in 1..n_h {
        kr.push(pred[j + 1].max(k_floor));
    }
    kr.push(pred[n_h].clamp(grid.k_lo_j[last_node], grid.k_hi_j[last_node]).max(k_floor));
    kr
}

/// The safe control used when a QP is not solved: a one-step dead-beat tracker, with the
/// controller's ZOH model (4.34), of the reference speed of the next node clamped into that
/// node's corridor, within the force limits at the current speed (F_t ≤ F_t,max(K_0),
/// F_b ≥ −F_b,max; with regeneration the braking goes to F_br up to P_br,max/v, the rest to F_bl).
pub fn fallback_control(grid: &MpcGrid, model: &ForceModel, k: usize, k0_j: f64, regen: bool) -> Control {
    let target = model.kinetic_energy(grid.v_ref_mps[k + 1].max(grid.v_ref_mps[k])).clamp(grid.k_lo_j[k + 1], grid.k_hi_j[k + 1]);
    track(grid, model, k, k0_j, target, regen)
}

/// The constant force that takes the ZOH model (4.34) from `k0_j` at node k to `target_j` at
/// node k + 1, within the force limits at the current speed; braking goes to F_br up to
/// P_br,max/v with regeneration, the rest to F_bl.
fn track(grid: &MpcGrid, model: &ForceModel, k: usize, k0_j: f64, target_j: f64, regen: bool) -> Control {
    let d = grid.dynamics[k];
    let f = (target_j - d.a * k0_j - d.v) / d.b;
    if f >= 0.0 {
        Control { f_t_n: f.min(model.max_tractive_force(k0_j)), ..Default::default() }
    } else {
        let f = f.max(-model.f_b_max_n);
        if regen {
            let br = f.max(-model.max_regen_force(k0_j));
            Control { f_t_n: 0.0, f_br_n: br, f_bl_n: f - br }
        } else {
            Control { f_t_n: 0.0, f_br_n: 0.0, f_bl_n: f }
        }
    }
}

/// Runs `policy(k, v_mps) -> (command, status, iterations, solve_ms)` over the whole grid on the
/// plant, with the stop handling and violation bookkeeping shared by MPC and playback.
fn drive(
    grid: &MpcGrid,
    plant: &Plant,
    tol_kmh: f64,
    mut policy: impl FnMut(usize, f64) -> (Control, StepStatus, u32, f64, f64),
    progress: &mut dyn FnMut(usize, usize),
) -> (Vec<f64>, Vec<f64>, Vec<StepRecord>, EnergyBreakdown, Violations) {
    let n = grid.n_nodes();
    let tol = tol_kmh / 3.6;
    let mut v = grid.v_lo_mps[0];
    let mut t = 0.0;
    let mut t_s = vec![0.0];
    let mut v_mps = vec![v];
    let mut steps = Vec::with_capacity(n - 1);
    let mut energy = EnergyBreakdown::default();
    let mut viol = Violations { tol_kmh, ..Default::default() };
    for k in 0..n - 1 {
        let (cmd, status, iterations, solve_ms, slack_kmh) = policy(k, v);
        let st = plant.advance(&grid.lookup, grid.s_m[k], grid.s_m[k + 1], v, &cmd, tol);
        let mut e = st.energy;
        v = st.v_end_mps;
        t += st.dt_s;
        let (lo, hi) = (grid.v_lo_mps[k + 1], grid.v_hi_mps[k + 1]);
        let out_over = v - hi;
        let out_under = lo - v;
        if out_over > tol || out_under > tol {
            viol.count += 1;
        }
        viol.max_over_kmh = viol.max_over_kmh.max(out_over.max(0.0) * 3.6);
        viol.max_under_kmh = viol.max_under_kmh.max(out_under.max(0.0) * 3.6);
        viol.max_in_step_kmh = viol.max_in_step_kmh.max(st.worst_out_mps * 3.6);
        viol.distance_m += st.out_m;
        t_s.push(t);
        v_mps.push(v);
        if grid.is_stop[k + 1] || k + 1 == n - 1 {
            // the driver stops at the stop line: what is left of K is braked away
            let k_left = plant.model.kinetic_energy(v);
            e.stop_j += k_left;
            e.brake_j += k_left;
            e.kinetic_j -= k_left;
            v = 0.0;
            if k + 1 == n - 1 && grid.v_hi_mps[k + 1] > 0.0 {
                // the cycle ends while moving: nothing is braked away
                e.stop_j -= k_left;
                e.brake_j -= k_left;
                e.kinetic_j += k_left;
                v = st.v_end_mps;
            }
        }
        energy.add(&e);
        steps.push(StepRecord { s_m: grid.s_m[k], status, iterations, solve_ms, command: cmd, applied: st.applied, worst_out_kmh: st.worst_out_mps * 3.6, slack_kmh });
        progress(k + 1, n - 1);
    }
    let _ = v;
    (t_s, v_mps, steps, energy, viol)
}

/// The [`ClosedLoop`] of a run over `grid` from what [`drive`] returned (the MPC's closed loop
/// and the replay of the offline plan alike).
#[allow(clippy::too_many_arguments)]
fn record(
    grid: &MpcGrid,
    settings: &MpcSettings,
    horizon_m: f64,
    n_h: usize,
    driven: (Vec<f64>, Vec<f64>, Vec<StepRecord>, EnergyBreakdown, Violations),
    fallbacks: usize,
    solver: SolverStats,
    t_wall: std::time::Instant,
) -> ClosedLoop {
    let (t_s, v_mps, steps, energy, violations) = driven;
    let soft_steps = steps.iter().filter(|s| s.slack_kmh > SLACK_USED_KMH).count();
    let slack_max_kmh = steps.iter().map(|s| s.slack_kmh).fold(0.0, f64::max);
    ClosedLoop {
        horizon_m,
        n_h,
        regen: settings.regen,
        beta_w: settings.beta_w,
        trip_time_s: *t_s.last().unwrap(),
        s_m: grid.s_m.clone(),
        t_s,
        v_mps,
        v_lo_mps: grid.v_lo_mps.clone(),
        v_hi_mps: grid.v_hi_mps.clone(),
        v_ref_mps: grid.v_ref_mps.clone(),
        alt_m: grid.alt_m.clone(),
        steps,
        energy,
        violations,
        fallbacks,
        soft_steps,
        slack_max_kmh,
        solver,
        wall_s: t_wall.elapsed().as_secs_f64(),
    }
}

fn solver_stats(steps: &[StepRecord], qp: Option<&MpcQp>) -> SolverStats {
    let ms: Vec<f64> = steps.iter().filter(|s| s.status != StepStatus::Planned).map(|s| s.solve_ms).collect();
    let it: Vec<f64> = steps.iter().filter(|s| s.status != StepStatus::Planned).map(|s| s.iterations as f64).collect();
    SolverStats {
        solve_ms_median: percentile(&ms, 50.0),
        solve_ms_p99: percentile(&ms, 99.0),
        solve_ms_max: ms.iter().copied().fold(0.0, f64::max),
        solve_ms_total: ms.iter().sum(),
        iterations_median: percentile(&it, 50.0),
        iterations_max: steps.iter().map(|s| s.iterations).max().unwrap_or(0),
        builds: qp.map_or(0, |q| q.builds()),
        updates: qp.map_or(0, |q| q.updates()),
    }
}

/// Closed-loop MPC over the whole corridor. `controller` is the model inside the QP, `plant_model`
/// the truck that is driven (the same for nominal runs; a few percent off for the disturbance
/// study). `progress(done, total)` is called after every step.
pub fn run_closed_loop(
    corridor: &Corridor,
    controller: &ForceModel,
    plant_model: &ForceModel,
    settings: &MpcSettings,
    progress: &mut dyn FnMut(usize, usize),
) -> crate::Result<ClosedLoop> {
    settings.validate()?;
    let t_wall = std::time::Instant::now();
    let grid = MpcGrid::new(corridor, controller, settings.ds_m, settings.plant_step_m)?;
    let plant = Plant::new(plant_model.clone(), settings.plant_step_m)?;
    let n_h = settings.n_horizon();
    let mut qp = MpcQp::new(controller, n_h, settings.regen, settings.beta_w, settings.max_iter)?;
    qp.set_slack_penalty(settings.slack_penalty)?;
    let k_floor = controller.kinetic_energy(settings.k_ref_floor_mps);
    let mut prev: Option<Vec<f64>> = None;
    let mut fallbacks = 0;
    let (t_s, v_mps, steps, energy, violations) = drive(
        &grid,
        &plant,
        settings.violation_tol_kmh,
        |k, v| {
            let k0 = controller.kinetic_energy(v);
            let kr = match &prev {
                Some(p) => shifted_reference(&grid, p, k, k0, k_floor),
                None => initial_reference(&grid, controller, k, k0, n_h, k_floor),
            };
            let sol = qp.solve(&QpInput { grid: &grid, k_index: k, k0_j: k0, k_ref_j: &kr }, false);
            if sol.usable() {
                let status = if sol.status == clarabel::solver::SolverStatus::Solved { StepStatus::Solved } else { StepStatus::AlmostSolved };
                let cmd = sol.controls[0];
                let slack = planned_excursion_kmh(&grid, controller, k, &sol);
                prev = Some(sol.k_pred_j);
                (cmd, status, sol.iterations, sol.solve_ms, slack)
            } else {
                fallbacks += 1;
                prev = None;
                let cmd = fallback_control(&grid, controller, k, k0, settings.regen);
                (cmd, StepStatus::Fallback { reason: format!("{:?}", sol.status) }, sol.iterations, sol.solve_ms, 0.0)
            }
        },
        progress,
    );
    let solver = solver_stats(&steps, Some(&qp));
    Ok(record(&grid, settings, settings.horizon_m, n_h, (t_s, v_mps, steps, energy, violations), fallbacks, solver, t_wall))
}

/// The offline direct reference of this module: the QP of 4.42 over the whole cycle (N_H = all
/// steps), re-linearised around its own solution until the Taylor point moves by less than
/// 1e-3 m/s (at most `max_rounds`), then its planned K(s) followed on the plant by a dead-beat
/// tracker (one step of the ZOH model per node).
/// `solver.builds`/`iterations` describe the last round; a round that is not solved ends the
/// iteration and is reported as a fallback count of 1 with the previous plan kept.
pub fn offline_reference(
    corridor: &Corridor,
    model: &ForceModel,
    settings: &MpcSettings,
    max_rounds: usize,
) -> crate::Result<ClosedLoop> {
    settings.validate()?;
    let t_wall = std::time::Instant::now();
    let grid = MpcGrid::new(corridor, model, settings.ds_m, settings.plant_step_m)?;
    let plant = Plant::new(model.clone(), settings.plant_step_m)?;
    let n_h = grid.n_steps();
    let mut qp = MpcQp::new(model, n_h, settings.regen, settings.beta_w, settings.max_iter)?;
    qp.set_slack_penalty(settings.slack_penalty)?;
    let k_floor = model.kinetic_energy(settings.k_ref_floor_mps);
    let k0 = model.kinetic_energy(grid.v_lo_mps[0]);
    let mut plan_slack: Vec<f64> = Vec::new();
    let mut kr = initial_reference(&grid, model, 0, k0, n_h, k_floor);
    let mut plan: Option<Vec<f64>> = None;
    let mut fallbacks = 0;
    let mut last_ms = 0.0;
    let mut last_it = 0;
    for _ in 0..max_rounds.max(1) {
        let sol = qp.solve(&QpInput { grid: &grid, k_index: 0, k0_j: k0, k_ref_j: &kr }, false);
        last_ms = sol.solve_ms;
        last_it = sol.iterations;
        if !sol.usable() {
            fallbacks = 1;
            break;
        }
        let new_kr: Vec<f64> = sol.k_pred_j.iter().map(|&k| k.max(k_floor)).collect();
        let moved = new_kr.iter().zip(&kr).map(|(a, b)| (model.speed(*a) - model.speed(*b)).abs()).fold(0.0, f64::max);
        kr = new_kr;
        kr[0] = k0.max(k_floor);
        plan_slack = (0..n_h)
            .map(|j| {
                let one = super::qp::QpSolution { slack_lo_j: vec![sol.slack_lo_j[j]], slack_hi_j: vec![sol.slack_hi_j[j]], ..sol.clone() };
                planned_excursion_kmh(&grid, model, j, &one)
            })
            .collect();
        plan = Some(sol.k_pred_j.clone());
        if moved < 1e-3 {
            break;
        }
    }
    let plan = plan.ok_or_else(|| crate::Error::invalid("corridor", "the whole-cycle QP could not be solved even once"))?;
    // Played back with a dead-beat tracker of the planned K (thesis 4.4: a pre-computed
    // trajectory needs a second controller to follow it): an open-loop replay of the forces
    // drifts, because the plant's power limit along a step is below the ZOH force at its start.
    let (t_s, v_mps, mut steps, energy, violations) = drive(
        &grid,
        &plant,
        settings.violation_tol_kmh,
        |k, v| (track(&grid, model, k, model.kinetic_energy(v), plan[k + 1], settings.regen), StepStatus::Planned, 0, 0.0, plan_slack[k]),
        &mut |_, _| {},
    );
    if let Some(s) = steps.first_mut() {
        s.iterations = last_it;
        s.solve_ms = last_ms;
    }
    let mut solver = solver_stats(&[], Some(&qp));
    solver.solve_ms_total = last_ms;
    solver.iterations_max = last_it;
    let horizon_m = grid.s_m.last().unwrap() - grid.s_m[0];
    Ok(record(&grid, settings, horizon_m, n_h, (t_s, v_mps, steps, energy, violations), fallbacks, solver, t_wall))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::fixtures::{flat_corridor, stop_corridor};

    fn settings(horizon_m: f64, beta_w: f64, regen: bool) -> MpcSettings {
        MpcSettings { horizon_m, beta_w, regen, ..MpcSettings::default() }
    }

    #[test]
    fn one_step_on_a_flat_road_at_the_stabilisation_speed_holds_it() {
        let m = ForceModel::default();
        let v = 15.0;
        let st = settings(1000.0, m.beta_for_speed(v), false);
        let grid = MpcGrid::new(&flat_corridor(3000.0, v, 2.0), &m, st.ds_m, st.plant_step_m).unwrap();
        let n_h = st.n_horizon();
        let mut qp = MpcQp::new(&m, n_h, false, st.beta_w, st.max_iter).unwrap();
        let k0 = m.kinetic_energy(v);
        let kr = vec![k0; n_h + 1];
        let sol = qp.solve(&QpInput { grid: &grid, k_index: 10, k0_j: k0, k_ref_j: &kr }, false);
        assert_eq!(sol.status, clarabel::solver::SolverStatus::Solved);
        // the first control balances air and rolling resistance (4.1 with dK/ds = 0)
        let f_eq = -(m.air_force(k0) + m.rolling_force(0.0));
        let u = sol.controls[0];
        assert!((u.total_n() - f_eq).abs() < 5.0, "F = {u:?}, equilibrium {f_eq}");
        assert!(u.f_b_n().abs() < 1.0);
        // and the nonlinear plant stays at the speed
        let plant = Plant::new(m.clone(), 1.0).unwrap();
        let step = plant.advance(&grid.lookup, grid.s_m[10], grid.s_m[11], v, &u, 0.01);
        assert!((step.v_end_mps - v).abs() < 2e-3, "v after one step {}", step.v_end_mps);
        // the prediction holds it over the horizon, except for the last steps where the
        // residual-energy credit may pay for a little speed
        for (j, k) in sol.k_pred_j.iter().enumerate().take(n_h / 2) {
            assert!((m.speed(*k) - v).abs() < 0.02, "node {j}: {}", m.speed(*k));
        }
    }

    #[test]
    fn a_higher_time_weight_speeds_up_and_a_lower_one_slows_down() {
        let m = ForceModel::default();
        let v = 15.0;
        let grid = MpcGrid::new(&flat_corridor(3000.0, v, 3.0), &m, 20.0, 1.0).unwrap();
        let k0 = m.kinetic_energy(v);
        for (v_beta, sign) in [(17.0, 1.0), (13.0, -1.0)] {
            let mut qp = MpcQp::new(&m, 50, false, m.beta_for_speed(v_beta), 200).unwrap();
            let kr = vec![k0; 51];
            let sol = qp.solve(&QpInput { grid: &grid, k_index: 0, k0_j: k0, k_ref_j: &kr }, false);
            let dv = m.speed(sol.k_pred_j[25]) - v;
            assert!(sign * dv > 0.1, "β for {v_beta} m/s moved the speed by {dv}");
        }
    }

    fn hilly_stop_corridor() -> Corridor {
        // three sections with a hill in the second
        stop_corridor(&[(800.0, 50.0 / 3.6), (1500.0, 70.0 / 3.6), (600.0, 40.0 / 3.6)], 4.0 / 3.6, 0.3, |s| {
            if (1500.0..1900.0).contains(&s) { 0.03 } else if (1900.0..2250.0).contains(&s) { -0.04 } else { 0.0 }
        })
    }

    #[test]
    fn closed_loop_keeps_the_corridor_and_reuses_the_qp() {
        let m = ForceModel::default();
        let c = hilly_stop_corridor();
        for regen in [false, true] {
            let st = settings(500.0, m.beta_for_speed(15.0), regen);
            let run = run_closed_loop(&c, &m, &m, &st, &mut |_, _| {}).unwrap();
            let n_steps = run.s_m.len() - 1;
            assert_eq!(run.steps.len(), n_steps);
            assert_eq!(run.solver.builds, 1, "one Clarabel build per run");
            assert_eq!(run.solver.updates, n_steps - 1, "every later step updates in place");
            assert_eq!(run.fallbacks, 0, "{:?}", run.steps.iter().filter(|s| s.status != StepStatus::Solved).collect::<Vec<_>>());
            assert_eq!(run.violations.count, 0, "{:?}", run.violations);
            let bad: Vec<_> = run.steps.iter().filter(|s| s.worst_out_kmh > 0.1).map(|s| (s.s_m, s.worst_out_kmh)).collect();
            assert!(run.violations.max_in_step_kmh < 1.0, "{:?} {bad:?}", run.violations);
            let e = &run.energy;
            assert!(e.balance_residual_j().abs() < 1e-3 * e.traction_j, "{e:?}");
            assert!(run.trip_time_s > 2900.0 / 20.0 && run.trip_time_s < 2900.0 / 5.0, "{}", run.trip_time_s);
            // every stop is reached at standstill
            for (i, s) in run.s_m.iter().enumerate() {
                if [800.0, 2300.0, 2900.0].contains(s) {
                    assert!(run.v_mps[i] < 0.1 / 3.6, "arrives at the stop at {s} m with {} m/s", run.v_mps[i]);
                }
            }
            if regen {
                assert!(e.regen_j > 0.0);
            } else {
                assert_eq!(e.regen_j, 0.0);
            }
        }
    }

    #[test]
    fn regeneration_lowers_the_net_energy() {
        let m = ForceModel::default();
        let c = hilly_stop_corridor();
        let no = run_closed_loop(&c, &m, &m, &settings(500.0, m.beta_for_speed(15.0), false), &mut |_, _| {}).unwrap();
        let re = run_closed_loop(&c, &m, &m, &settings(500.0, m.beta_for_speed(15.0), true), &mut |_, _| {}).unwrap();
        assert!(re.energy.net_j < no.energy.net_j, "{} vs {}", re.energy.net_j, no.energy.net_j);
    }

    #[test]
    fn a_disturbed_plant_still_keeps_the_corridor() {
        let m = ForceModel::default();
        let c = hilly_stop_corridor();
        for (mass, cr) in [(1.03, 1.0), (0.97, 1.0), (1.0, 1.05), (1.0, 0.95)] {
            let mut plant = m.clone();
            plant.mass_kg *= mass;
            plant.cr *= cr;
            let run = run_closed_loop(&c, &m, &plant, &settings(500.0, m.beta_for_speed(15.0), false), &mut |_, _| {}).unwrap();
            // Riding the upper bound into a stop, a heavier truck decelerates ~3 % less than
            // predicted: each 20 m step overshoots a little and the last one arrives at the stop
            // line with a few km/h (reported as violations, braked away by the driver). Away
            // from the stop lines the feedback keeps the corridor to a fraction of a km/h.
            let mut worst_moving = 0.0f64;
            let mut worst_stop = 0.0f64;
            for i in 1..run.s_m.len() {
                let out = (run.v_mps[i] - run.v_hi_mps[i]).max(run.v_lo_mps[i] - run.v_mps[i]).max(0.0) * 3.6;
                if run.v_hi_mps[i] == 0.0 { worst_stop = worst_stop.max(out) } else { worst_moving = worst_moving.max(out) }
            }
            assert!(worst_moving < 0.5, "mass ×{mass}, c_r ×{cr}: {worst_moving} km/h off the corridor, {:?}", run.violations);
            assert!(worst_stop < 5.0, "mass ×{mass}, c_r ×{cr}: arrives at a stop with {worst_stop} km/h");
            assert_eq!(run.fallbacks, 0, "mass ×{mass}, c_r ×{cr}");
        }
    }

    #[test]
    fn a_longer_horizon_does_not_cost_more_at_equal_beta_and_approaches_the_offline_plan() {
        let m = ForceModel::default();
        let c = hilly_stop_corridor();
        let beta = m.beta_for_speed(15.0);
        // cost of 4.12 on the plant: energy + β·time
        let cost = |r: &ClosedLoop| r.energy.net_j + beta * r.trip_time_s;
        let short = run_closed_loop(&c, &m, &m, &settings(100.0, beta, false), &mut |_, _| {}).unwrap();
        let long = run_closed_loop(&c, &m, &m, &settings(1000.0, beta, false), &mut |_, _| {}).unwrap();
        let off = offline_reference(&c, &m, &settings(1000.0, beta, false), 20).unwrap();
        assert_eq!(off.violations.count, 0, "{:?}", off.violations);
        for r in [&short, &long, &off] {
            eprintln!("h {} E {:.3} MJ T {:.1} s cost {:.3} MJ viol {:?} fb {}", r.horizon_m, r.energy.net_j / 1e6, r.trip_time_s, cost(r) / 1e6, r.violations, r.fallbacks);
        }
        assert!(cost(&long) <= cost(&short) * 1.001, "{} vs {}", cost(&long), cost(&short));
        assert!(cost(&off) <= cost(&long) * 1.002, "{} vs {}", cost(&off), cost(&long));
        assert!((cost(&long) - cost(&off)).abs() < 0.01 * cost(&off), "{} vs {}", cost(&long), cost(&off));
    }

    #[test]
    fn an_infeasible_qp_falls_back_and_is_counted() {
        // a corridor whose lower bound jumps faster than the truck can accelerate
        let m = ForceModel::default();
        let mut c = flat_corridor(2000.0, 10.0, 1.0);
        for i in 0..c.s_m.len() {
            if c.s_m[i] >= 500.0 {
                c.v_lo_mps[i] = 20.0;
                c.v_hi_mps[i] = 22.0;
                c.v_ref_mps[i] = 21.0;
            }
        }
        // with hard bounds (the thesis's 4.42c) the QP is infeasible and the fallback is used
        let hard = MpcSettings { slack_penalty: 0.0, ..settings(400.0, m.beta_for_speed(10.0), false) };
        let run = run_closed_loop(&c, &m, &m, &hard, &mut |_, _| {}).unwrap();
        assert!(run.fallbacks > 0);
        let counted = run.steps.iter().filter(|s| matches!(s.status, StepStatus::Fallback { .. })).count();
        assert_eq!(counted, run.fallbacks);
        assert!(run.violations.count > 0, "the corridor cannot be kept and that is reported");
        // the fallback drives towards the corridor with full power
        let i = run.steps.iter().position(|s| matches!(s.status, StepStatus::Fallback { .. })).unwrap();
        assert!(run.steps[i].command.f_t_n > 0.0);
        // with the soft bounds every QP is solved, the planned excursion is reported, and the
        // truck still leaves the corridor (it cannot be kept) — reported, not hidden
        let soft = run_closed_loop(&c, &m, &m, &settings(400.0, m.beta_for_speed(10.0), false), &mut |_, _| {}).unwrap();
        assert_eq!(soft.fallbacks, 0);
        assert!(soft.soft_steps > 0 && soft.slack_max_kmh > 1.0, "{} {}", soft.soft_steps, soft.slack_max_kmh);
        assert!(soft.violations.count > 0 && soft.violations.max_under_kmh > 1.0, "{:?}", soft.violations);
        // and it drives at full power towards the lower bound
        let j = soft.s_m.iter().position(|&s| s >= 480.0).unwrap();
        let full = m.max_tractive_force(m.kinetic_energy(soft.v_mps[j]));
        assert!(soft.steps[j].command.f_t_n > 0.99 * full, "{:?} vs {full}", soft.steps[j].command);
    }

    /// A climb no run-up takes (1 km of 6 % in a 76–84 km/h corridor; the truck falls far below
    /// 76 km/h even from 84): as built, the closed loop leaves the corridor there and says so;
    /// with v_lo capped at the reachable speed (`corridor::cap_lower_bound_to_reach`, what
    /// `optimize mpc` does by default) it keeps it, at full power up the climb.
    #[test]
    fn a_lower_bound_capped_to_the_reachable_speed_is_kept_where_the_one_as_built_cannot_be() {
        use crate::corridor::{CorridorSettings, build_corridor, cap_lower_bound_to_reach};
        let m = ForceModel::default();
        let cycle = crate::cycle::ReferenceCycle::from_vdri("<s>,<v>,<grad>,<stop>\n0,80,0,0\n1000,80,6,0\n2000,80,0,0\n3500,80,0,0\n", "climb").unwrap();
        let built = build_corridor(&cycle, &crate::stats::sample_decel_table(), &m, &CorridorSettings::default()).unwrap().corridor;
        let mut capped = built.clone();
        let issues = cap_lower_bound_to_reach(&mut capped, &m);
        assert_eq!(issues.len(), 1, "{issues:?}");
        let st = settings(1000.0, m.beta_for_speed(crate::kmh_to_mps(80.0)), false);
        let as_built = run_closed_loop(&built, &m, &m, &st, &mut |_, _| {}).unwrap();
        assert!(as_built.violations.count > 0 && as_built.violations.max_under_kmh > 5.0, "{:?}", as_built.violations);
        let run = run_closed_loop(&capped, &m, &m, &st, &mut |_, _| {}).unwrap();
        assert_eq!(run.fallbacks, 0);
        // capped, the truck never falls under v_lo by more than the tolerance; what is left is
        // the excursion the QP itself plans and reports (its 20 m model with the tangent power
        // limit reaches a little less up the climb than the plant, and the cap leaves 0.1 km/h)
        assert!(run.violations.max_under_kmh < run.violations.tol_kmh, "{:?}", run.violations);
        assert!(run.violations.max_over_kmh <= run.slack_max_kmh + run.violations.tol_kmh, "{:?}, slack {}", run.violations, run.slack_max_kmh);
        assert!(run.violations.count <= 1 && run.violations.distance_m < 20.0, "{:?}", run.violations);
        // up the climb, where the cap bites, the truck is at full power
        let j = run.s_m.iter().position(|&s| s >= 1500.0).unwrap();
        let full = m.max_tractive_force(m.kinetic_energy(run.v_mps[j]));
        assert!(run.steps[j].applied.f_t_n > 0.99 * full, "{:?} vs {full}", run.steps[j].applied);
    }

    #[test]
    fn percentile_is_nearest_rank() {
        let d: Vec<f64> = (1..=100).map(|x| x as f64).collect();
        assert_eq!(percentile(&d, 50.0), 50.0);
        assert_eq!(percentile(&d, 99.0), 99.0);
        assert_eq!(percentile(&d, 100.0), 100.0);
        assert_eq!(percentile(&[], 50.0), 0.0);
    }
}

#[cfg(test)]
mod cycle_tests {
    use super::*;
    use crate::stats::{DecelBin, DecelTable};

    /// Urban Delivery with a flat deceleration table (dµ = 0.6, Σ = 0.15 m/s² for every pair):
    /// the real cycle's stops, grades and speed changes without the polars-side statistics.
    fn urban_delivery(m: &ForceModel) -> Corridor {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample-data/cycles/vecto/UrbanDelivery.vdri");
        let cycle = crate::cycle::ReferenceCycle::from_vdri_file(&path).unwrap();
        let mut bins = Vec::new();
        for b1 in 0..18 {
            for b2 in 0..b1 {
                bins.push(DecelBin { bin1: b1, bin2: b2, count: 100, dmu_mps2: 0.6, sigma_mps2: 0.15 });
            }
        }
        let table = DecelTable { bin_width_kmh: 5.0, top_kmh: 90.0, bins };
        crate::corridor::build_corridor(&cycle, &table, m, &crate::corridor::CorridorSettings::chapter4(4.0, 1.0).unwrap()).unwrap().corridor
    }

    #[test]
    #[ignore = "whole cycle; KNOWN FAILURE at h = 100 m (4 violations, 0.62 km/h under v_lo, since at least 542e877); cargo test -p corridor-optimizer urban -- --ignored --nocapture"]
    fn urban_delivery_with_a_flat_table_keeps_the_corridor_for_every_horizon() {
        let m = ForceModel::default();
        let c = urban_delivery(&m);
        let beta = m.beta_for_speed(50.0 / 3.6);
        let off = offline_reference(&c, &m, &MpcSettings { beta_w: beta, ..MpcSettings::default() }, 30).unwrap();
        eprintln!("offline: E {:.3} MJ T {:.0} s viol {:?} wall {:.1} s", off.energy.net_j / 1e6, off.trip_time_s, off.violations, off.wall_s);
        for h in [100.0, 200.0, 500.0, 1000.0, 2000.0] {
            let st = MpcSettings { horizon_m: h, beta_w: beta, ..MpcSettings::default() };
            let r = run_closed_loop(&c, &m, &m, &st, &mut |_, _| {}).unwrap();
            eprintln!(
                "h {h}: E {:.3} MJ T {:.0} s cost/off {:.4} fb {} viol {:?} median {:.2} ms p99 {:.2} ms wall {:.1} s",
                r.energy.net_j / 1e6, r.trip_time_s, (r.energy.net_j + beta * r.trip_time_s) / (off.energy.net_j + beta * off.trip_time_s),
                r.fallbacks, r.violations, r.solver.solve_ms_median, r.solver.solve_ms_p99, r.wall_s
            );
            assert_eq!(r.fallbacks, 0);
            assert_eq!(r.violations.count, 0, "{:?}", r.violations);
        }
    }
}
