//! Fuel-optimal speed, gear and neutral coasting by dynamic programming (thesis chapter 5,
//! sections 5.2–5.3).
//!
//! Where it sits in the flow: a [`Corridor`] (from `corridor::build_corridor`, chapter 5
//! settings: stops at 10 km/h, lower bound after a rise at 60 % power) and a chapter 5
//! [`Powertrain`] go in; a [`DpSolution`] comes out: the optimal trajectory (speed, gear, mode,
//! engine speed and torque, brake force, fuel) over distance, its fuel and trip time, and a
//! status. [`calibrate_beta`] finds the time weight β that gives a prescribed trip time (equal
//! trip time comparison of section 5.4).
//!
//! # Formulation (section 5.2)
//!
//! Stages every ∆s (default 10 m, the last step may be shorter) at s_k; at every stage a speed
//! grid of step ∆v (default 0.1 m/s) restricted to the corridor [v_lo(s_k), v_hi(s_k)]: the
//! bounds themselves and the multiples of ∆v between them (`stage_speeds`; a pinned stop speed
//! is one point). Session 2 used the multiples only, which narrowed the corridor by up to ∆v a
//! side and made the benchmark's ±1 km/h corridor depend on ∆v. The state
//! is x_k = (v_k, g_k) (5.15) with g = 0 for neutral. The objective is Σ m_f,k + β t_k (5.17)
//! with t_k = 2∆s/(v_k + v_k+1) (5.18). The chassis dynamics (5.1) are discretised in distance
//! on kinetic energy: ½ m c_m (v_k+1² − v_k²) = ∆s (T_w/r_w + F_env(v̄, α_k) − F_b) with the
//! operating point (engine speed for the fuel map and T_max, gearbox loss) and F_env at the
//! step's mean speed v̄ = (v_k + v_k+1)/2 (for coasting one predictor-corrector pass). This
//! departs from the thesis's Euler forward (everything at v_k) on purpose: with ω(v̄) the engine
//! turns through exactly ∆θ = ω(v̄) t_k = ∆s γ_g γ_fd / r_w, so its work is T_fw ∆θ as in the
//! forward simulator, while Euler forward under-counts the fuel of every acceleration by about
//! ∆v/(2v) of the step (measured: the forward simulator replaying the DP then needed 2.2 % more
//! fuel than the DP on the first 3.3 km of Urban Delivery; with v̄ the two agree within 0.3 %).
//!
//! # Launch model ([`DpSettings::clutch_slip`], not in the thesis)
//!
//! The thesis starts and stops at 10 km/h and treats lower speeds as out of scope (5.4). With
//! the `thesis-ch5` preset (800–2100 rpm, first gears 13, 10, 9, 7, 5) no gear spans the
//! chapter 5 lower bound after a stop (≈ 21 km/h ten metres after 10 km/h). As a real truck
//! does, a gear may then be used below ω_min with the clutch slipping: the engine runs at ω_min,
//! the flywheel torque (≥ 0: the faster engine drives the slower gearbox) reaches the wheels
//! through the gear, fuel is ṁ_f(ω_min, T_fw) and c_m excludes the engine inertia. Allowed at
//! vehicle speeds up to [`DpSettings::clutch_slip_max_mps`] (15 km/h) and with the gearbox
//! input at least at ω_idle (gear 1: any speed). A slipping step whose end speed is above the
//! gear's lock-up speed (gearbox input at ω_min) has two phases (`slip_fuel_g`): slip at ω_min
//! up to the lock-up speed, closed clutch above it with the engine at the phase's mean speed,
//! torque limited by T_max at both; it is charged raising the engine from ω_min to the gear's
//! speed by 5.13. (Session 2 held the engine at ω_min for the whole step, so its work was less
//! than the clutch delivered — energy created in every launch, in proportion to ∆s: the cause
//! of the finer grid coming out dearer.) [`DpSolution::replay_plan`] puts a node at the
//! lock-up point, so the forward simulator's launch clutch (`sim`, mode `Launch`) slips only
//! below it.
//!
//! # Transitions (sections 5.3.2–5.3.5)
//!
//! * **same gear** (5.20, 5.21): for every grid speed of the next stage at which the gear is
//!   feasible (5.12), the flywheel torque (T_fw ≥ −T_d, ≤ T_max, 5.5) and/or brake force that
//!   reaches it; fuel ṁ_f(ω, T_fw) (5.7) from the map (outside the map: infeasible).
//! * **coasting in neutral** (5.22): T_w = 0, c_m with γ_g = 0, idle fuel ṁ_f(ω_idle, 0) (5.8),
//!   brake only against overspeed (down to the top grid speed of the next stage); the cost-to-go
//!   is interpolated linearly between the two surrounding grid speeds. Neutral can be engaged
//!   from any gear at a stage; leaving it is a gear change.
//! * **coasting with gear**: T_fw = −T_d(ω), zero fuel (5.9), same interpolation.
//! * **gear change** (5.23, 5.24): τ_g of rolling with open clutch (zero flywheel torque,
//!   c_m with γ_g = 0), starting at a stage and usually ending between stages n and n+1; the
//!   cost-to-go there is the bilinear interpolation over position and speed of the four
//!   surrounding values. Fuel is what 5.24 charges: zero for an upshift ("the decrease in
//!   engine speed is used for overcoming the engine drag torque") and ṁ_f(ω_k, 0) τ_g for a
//!   downshift or when engaging from neutral (ω_k = ω_idle), plus the rotational energy
//!   I_e(ω_2² − ω_1²)/2 converted to fuel with e = e_ideal γ_c (5.13). (So an upshift is a free
//!   second of coasting with open clutch and no engine drag; the thesis charges nothing for it,
//!   and neither does this solver.) Overspeed braking applies at every stage passed and at the
//!   end of the shift (not above the grid's upper bound there). Where the grids of stages n
//!   and n+1 do not overlap at v_end (steep corridor before or after a stop) 5.23 has no value;
//!   there the residual piece to stage n+1 is evaluated exactly (same-gear drive or brake to
//!   every grid speed of n+1). The target gear is any engaged gear other
//!   than the current one. A shift that ends before the next stage interpolates with the values
//!   of its own stage k; there (and at any stage n the vehicle has already passed) only the
//!   values *without* a further gear change are used, so the recursion stays explicit.
//!
//! Infeasible states carry the large finite cost [`INFEASIBLE_COST`]; interpolation never mixes
//! a feasible and an infeasible value (a neighbour with positive weight that is infeasible makes
//! the transition infeasible), so there is no NaN or inf arithmetic anywhere.
//!
//! # Forward pass (section 5.3.6)
//!
//! The control of every state is stored. The forward pass starts from the best state of the
//! first stage and re-simulates with the stored controls. Off the grid (after coasting or a
//! gear change), the control is interpolated between the two surrounding grid speeds of the
//! same gear when both have the same kind (the target speed of a same-gear transition is
//! interpolated), otherwise the control of the nearest one is taken. When such a control is not
//! feasible at the actual state (torque limit, engine speed, or it would leave the corridor),
//! the transition is re-optimised at the actual state against the stored cost-to-go (counted in
//! [`DpSolution::n_reoptimised`]). After a gear change that ends between stages n and n+1, the
//! residual piece to stage n+1 belongs to no stored state; its transition (same gear or
//! coasting) is optimised at the actual position and speed against J_n+1. (Applying the stored
//! control of stage n over the residual distance instead was measured to drift 0.8 % from the
//! DP's cost on a shift-heavy case; re-optimising the residual brings it to < 0.1 %.)
//!
//! # Parallelism and memory
//!
//! Stages are sequential; the states of a stage are independent and are evaluated with rayon
//! (one task per grid speed, all gears). The per-speed quantities of a stage (engine speed,
//! torque limits, environmental force, end of a gear change) are computed once per state and
//! reused over all targets. Memory: two `f64` (J with and without a gear change) and one
//! 4-byte control per state.

use crate::corridor::Corridor;
use crate::vehicle::Powertrain;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Cost of an infeasible state (finite, so no inf/NaN arithmetic; far above any real cost).
pub const INFEASIBLE_COST: f64 = 1.0e12;
/// A cost at or above this is infeasible.
const FEASIBLE_LIMIT: f64 = 0.5 * INFEASIBLE_COST;
/// Relative tolerance for "on a grid point" and bound checks, m/s.
const V_TOL: f64 = 1e-9;

/// Settings of the DP; defaults are the thesis values (section 5.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DpSettings {
    /// Stage length ∆s, m (thesis: 10).
    pub ds_m: f64,
    /// Speed grid step ∆v, m/s (thesis: 0.1).
    pub dv_mps: f64,
    /// Time weight β of the objective Σ m_f + β t (5.17), g/s. The equal-trip-time study
    /// overrides it by [`calibrate_beta`].
    pub beta_gps: f64,
    /// Allow coasting in neutral (5.3.3) (thesis table 5.2: "neutral allowed").
    pub allow_neutral: bool,
    /// Allow coasting with gear (5.3.4).
    pub allow_gear_coasting: bool,
    /// Allow gear changes (5.3.5).
    pub allow_gear_change: bool,
    /// Largest gear step of one gear change (|g' − g|, any value ≥ the number of gears means
    /// any gear); engaging from neutral may go to any gear.
    pub max_gear_step: usize,
    /// Speed at the last stage, m/s; `None`: any grid speed of the corridor's last point (the
    /// chapter 5 corridors pin the end to the stop speed anyway).
    pub end_speed_mps: Option<f64>,
    /// Evaluate the states of a stage in parallel (rayon).
    pub parallel: bool,
    /// Fuel map pre-sampling for the backward pass: at every grid speed and gear (fixed ω) the
    /// fuel flow is tabulated at this many torque intervals between −T_d(ω) and T_max(ω) and
    /// interpolated linearly (the map itself is piecewise linear over its triangles, so the
    /// error is confined to the few intervals holding a kink). 0 = call the map every time.
    /// The forward pass always uses the map itself.
    pub fuel_table_points: usize,
    /// Put the corridor's bounds themselves on every stage's speed grid (next to the multiples
    /// of ∆v), so the grid spans the whole corridor whatever ∆v; see [`stage_speeds`]. `false`:
    /// the multiples only (session 2; the grid then narrows the corridor by up to ∆v a side).
    pub grid_includes_bounds: bool,
    /// Launch model (not in the thesis, see the module docs): a gear whose engine speed
    /// ω = v γ_g γ_fd / r_w is below ω_min may still drive with the clutch slipping, the engine
    /// held at ω_min, as long as the gearbox input turns at least at ω_idle (gear 1: any
    /// speed). Without it the chapter 5 corridors of Urban Delivery are infeasible after every
    /// stop with the `thesis-ch5` preset (800–2100 rpm).
    pub clutch_slip: bool,
    /// Highest vehicle speed at which the clutch may slip, m/s (default 15 km/h: the launch
    /// from, and the arrival at, the chapter 5 stop speed of 10 km/h; above it 5.12 holds
    /// strictly, so the DP cannot lug a high gear with a slipping clutch).
    pub clutch_slip_max_mps: f64,
}

impl Default for DpSettings {
    fn default() -> Self {
        DpSettings {
            ds_m: 10.0,
            dv_mps: 0.1,
            beta_gps: 1.0,
            allow_neutral: false,
            allow_gear_coasting: true,
            allow_gear_change: true,
            max_gear_step: 99,
            end_speed_mps: None,
            parallel: true,
            fuel_table_points: 256,
            grid_includes_bounds: true,
            clutch_slip: true,
            clutch_slip_max_mps: 15.0 / 3.6,
        }
    }
}

impl DpSettings {
    /// Checks every field for its domain.
    pub fn validate(&self) -> crate::Result<()> {
        let pos = [("ds_m", self.ds_m), ("dv_mps", self.dv_mps)];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::Error::invalid(name, format!("must be finite and > 0, got {v}")));
            }
        }
        if !(self.beta_gps.is_finite() && self.beta_gps >= 0.0) {
            return Err(crate::Error::invalid("beta_gps", format!("must be finite and >= 0, got {}", self.beta_gps)));
        }
        if self.dv_mps > 5.0 {
            return Err(crate::Error::invalid("dv_mps", format!("{} m/s is coarser than any corridor", self.dv_mps)));
        }
        if self.max_gear_step == 0 {
            return Err(crate::Error::invalid("max_gear_step", "must be >= 1"));
        }
        if let Some(v) = self.end_speed_mps {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::Error::invalid("end_speed_mps", format!("must be finite and > 0, got {v}")));
            }
        }
        Ok(())
    }
}

/// What the truck does from a trajectory point to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Same gear with flywheel torque above the drag torque (fuel injected, or T_fw ≥ −T_d).
    Drive,
    /// Same gear with the clutch slipping (launch model): engine at ω_min, T_fw ≥ 0.
    Launch,
    /// Same gear, no fuel and the service brake (speed reduced to a lower target).
    Brake,
    /// Coasting with gear: no fuel, engine drag (5.9).
    CoastGear,
    /// Coasting in neutral: idle fuel (5.8).
    CoastNeutral,
    /// Gear change in progress: open clutch for τ_g.
    Shift,
    /// Last point.
    End,
}

impl Mode {
    /// Lower-case name as written to `trajectory.parquet`.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Drive => "drive",
            Mode::Launch => "launch",
            Mode::Brake => "brake",
            Mode::CoastGear => "coast_gear",
            Mode::CoastNeutral => "coast_neutral",
            Mode::Shift => "shift",
            Mode::End => "end",
        }
    }
}

/// One point of the optimal trajectory; the quantities hold from this point to the next.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DpPoint {
    /// Position, m.
    pub s_m: f64,
    /// Time since the start, s.
    pub t_s: f64,
    /// Speed, m/s.
    pub v_mps: f64,
    /// Engaged gear (0 = neutral); during a shift the gear being left.
    pub gear: u8,
    /// What happens until the next point.
    pub mode: Mode,
    /// Engine speed, rad/s (ω_idle in neutral, ω of the gear being left during a shift).
    pub engine_speed_radps: f64,
    /// Flywheel torque T_fw, N·m (0 in neutral and during a shift).
    pub flywheel_torque_nm: f64,
    /// Service brake force, N (≥ 0).
    pub brake_force_n: f64,
    /// Fuel flow until the next point, g/s.
    pub fuel_rate_gps: f64,
    /// Fuel used from the start to this point, g.
    pub fuel_g: f64,
    /// Road grade the DP used from this point to the next (that of the stage it lies in).
    pub grade: f64,
}

/// Solver outcome as data (bad input is an `Err` of [`DpSolver::new`] instead).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum DpStatus {
    /// An optimal trajectory was found.
    Solved,
    /// No state of the stage at `at_s_m` can reach the end inside the corridor: the corridor
    /// cannot be followed from there (e.g. the truck cannot accelerate as the lower bound asks).
    Infeasible { at_s_m: f64 },
}

impl DpStatus {
    /// `solved`, `infeasible`.
    pub fn as_str(&self) -> &'static str {
        match self {
            DpStatus::Solved => "solved",
            DpStatus::Infeasible { .. } => "infeasible",
        }
    }
}

/// Result of one DP solve.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DpSolution {
    pub status: DpStatus,
    /// β used, g/s.
    pub beta_gps: f64,
    /// The DP's own optimal cost J_0(x_0) = Σ m_f + β t, g (INFEASIBLE_COST when infeasible).
    pub dp_cost: f64,
    /// Fuel of the forward pass, g.
    pub fuel_g: f64,
    /// Trip time of the forward pass, s.
    pub trip_time_s: f64,
    /// Distance, m.
    pub distance_m: f64,
    /// Trajectory points (stages, plus the ends of gear changes between stages).
    pub trajectory: Vec<DpPoint>,
    /// Forward-pass transitions that had to be re-optimised at the actual state (5.3.6).
    pub n_reoptimised: usize,
    /// Number of DP states (stages × speeds × gears incl. neutral).
    pub n_states: usize,
    /// Wall-clock time of the solve, s.
    pub solve_time_s: f64,
    /// Per gear index (0 = neutral: 0) the vehicle speed at which the gearbox input turns at
    /// ω_min (where a slipping clutch locks up), m/s; for [`DpSolution::replay_plan`].
    #[serde(default)]
    pub lockup_speeds: Vec<f64>,
}

impl DpSolution {
    /// Forward-pass cost Σ m_f + β t, g.
    pub fn forward_cost(&self) -> f64 {
        self.fuel_g + self.beta_gps * self.trip_time_s
    }

    /// Number of gear changes (between engaged gears, and from neutral into a gear).
    pub fn gear_changes(&self) -> usize {
        let mut n = 0;
        let mut prev: Option<&DpPoint> = None;
        for p in &self.trajectory {
            if p.mode == Mode::Shift && prev.is_none_or(|q| q.mode != Mode::Shift) {
                n += 1;
            }
            prev = Some(p);
        }
        n
    }

    /// The stored controls as a plan for the forward simulator's [`crate::sim::replay`]:
    /// nodes at the trajectory points with their speeds as targets, the DP's grade of each
    /// step, gears (during a gear change the gear being engaged) and
    /// [`crate::sim::StepControl::OpenClutch`] on the steps of a gear change.
    pub fn replay_plan(&self) -> (crate::sim::SpeedPlan, Vec<crate::sim::StepControl>) {
        use crate::sim::{SpeedPlan, StepControl};
        let pts = &self.trajectory;
        let n = pts.len();
        let mut gear = vec![0usize; n];
        let mut next_gear = pts.last().map_or(0, |p| p.gear as usize);
        for i in (0..n).rev() {
            if pts[i].mode == Mode::Shift {
                gear[i] = next_gear;
            } else if pts[i].mode == Mode::CoastNeutral {
                // the point carries the gear it leaves; its step is in neutral
                gear[i] = 0;
                next_gear = 0;
            } else {
                gear[i] = pts[i].gear as usize;
                next_gear = gear[i];
            }
        }
        let mut plan = SpeedPlan { s_m: Vec::new(), v_mps: Vec::new(), grade: Vec::new(), stop_s: Vec::new(), gear: Some(Vec::new()) };
        let mut controls = Vec::new();
        for i in 0..n {
            let p = &pts[i];
            let ctl = if p.mode == Mode::Shift { StepControl::OpenClutch } else { StepControl::Follow };
            let mut push = |s: f64, v: f64| {
                plan.s_m.push(s);
                plan.v_mps.push(v);
                plan.grade.push(p.grade);
                plan.stop_s.push(0.0);
                plan.gear.as_mut().expect("gear plan").push(gear[i]);
                controls.push(ctl);
            };
            push(p.s_m, p.v_mps);
            // A launch step whose gearbox input reaches ω_min locks the clutch on the way
            // (`slip_fuel_g`): a node at the lock-up speed (v² linear in s over the step),
            // so the simulator slips only below it and drives with the closed clutch above.
            if let (Mode::Launch, Some(q), Some(pt)) = (p.mode, pts.get(i + 1), self.lockup_speeds.get(p.gear as usize)) {
                // a hair above the lock-up speed, so that the simulator, which slips while
                // ω_in < ω_min, sees the clutch closed from this node on
                let vl = *pt * (1.0 + 1e-6);
                if vl > p.v_mps + 1e-6 && vl < q.v_mps - 1e-6 {
                    let f = (vl * vl - p.v_mps * p.v_mps) / (q.v_mps * q.v_mps - p.v_mps * p.v_mps);
                    push(p.s_m + f * (q.s_m - p.s_m), vl);
                }
            }
        }
        (plan, controls)
    }

    /// Share of the distance spent in a mode, 0..1.
    pub fn distance_share(&self, mode: Mode) -> f64 {
        if self.distance_m <= 0.0 {
            return 0.0;
        }
        // `+ 0.0`: an empty float sum is −0.0, which reports would print as "-0.000".
        let d: f64 = self.trajectory.windows(2).filter(|w| w[0].mode == mode).map(|w| w[1].s_m - w[0].s_m).sum::<f64>() + 0.0;
        d / self.distance_m
    }
}

/// A stage: position, step to the next stage, road and speed grid.
#[derive(Debug, Clone)]
struct Stage {
    s_m: f64,
    /// Distance to the next stage (0 at the last).
    d_m: f64,
    grade: f64,
    /// First (lowest) grid speed, m/s.
    v0: f64,
    /// Number of grid speeds (≥ 1).
    n: usize,
    /// The grid speeds, ascending (see [`stage_speeds`]).
    speeds: Vec<f64>,
}

impl Stage {
    fn v(&self, i: usize, _dv: f64) -> f64 {
        self.speeds[i]
    }
    fn top(&self, _dv: f64) -> f64 {
        self.speeds[self.n - 1]
    }
    /// Where a continuous speed lies on the grid: (i, w) with v = (1 − w) v_i + w v_i+1
    /// (w = 0 and i = 0 on a one-point grid); `None` outside [v_0, v_top] (beyond 1e-7 m/s).
    fn bracket(&self, v: f64) -> Option<(usize, f64)> {
        let (lo, hi) = (self.speeds[0], self.speeds[self.n - 1]);
        if v < lo - 1e-7 || v > hi + 1e-7 {
            return None;
        }
        if self.n == 1 {
            return Some((0, 0.0));
        }
        let i = (self.speeds.partition_point(|&x| x <= v).max(1) - 1).min(self.n - 2);
        let (a, b) = (self.speeds[i], self.speeds[i + 1]);
        Some((i, ((v - a) / (b - a)).clamp(0.0, 1.0)))
    }
}

/// Grid speeds of a stage with corridor [lo, hi] (section 5.2: steps of ∆v). The multiples of
/// ∆v inside the corridor, and with `bounds` the bounds themselves as the first and last grid
/// speed (a multiple closer than ∆v/100 to a bound is replaced by it). Without the bounds a
/// grid loses up to ∆v of the corridor at each side — on the benchmark's ±1 km/h corridor
/// (0.56 m/s wide) on average a fifth of its width at ∆v = 0.1 m/s and a tenth at 0.05 m/s —
/// which made the DP's optimum depend on ∆v by more than its interpolation error does. A
/// corridor narrower than any multiple: without the bounds its midpoint, with them both bounds
/// (one point when lo = hi, as at a pinned stop speed).
fn stage_speeds(lo: f64, hi: f64, dv: f64, bounds: bool) -> Vec<f64> {
    let j_lo = (lo / dv - 1e-7).ceil();
    let j_hi = (hi / dv + 1e-7).floor();
    if !bounds {
        return if j_lo <= j_hi && (lo - hi).abs() > V_TOL {
            (0..=(j_hi - j_lo) as usize).map(|i| (j_lo + i as f64) * dv).collect()
        } else {
            vec![0.5 * (lo + hi)]
        };
    }
    if hi - lo <= V_TOL {
        return vec![lo];
    }
    let gap = 0.01 * dv;
    let mut out = vec![lo];
    let mut j = j_lo;
    while j <= j_hi {
        let v = j * dv;
        if v > lo + gap && v < hi - gap {
            out.push(v);
        }
        j += 1.0;
    }
    out.push(hi);
    out
}

/// A stored control (4 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Control {
    None,
    /// Same gear to grid speed index at the next stage.
    Drive(u16),
    /// Same gear at full torque (end speed off the grid, interpolated).
    FullTorque,
    CoastNeutral,
    CoastGear,
    /// Gear change to this gear.
    Shift(u8),
}

/// A control at a continuous state (after interpolation).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Action {
    Drive { v_target: f64 },
    FullTorque,
    CoastNeutral,
    CoastGear,
    Shift { to: usize },
}

/// Where a gear change started at stage k with speed v ends.
#[derive(Debug, Clone, Copy)]
struct ShiftEnd {
    /// The shift ends in [s_n, s_n+1).
    n: usize,
    /// Fraction of the way from s_n to s_n+1.
    lambda: f64,
    v_end: f64,
    /// Speeds when passing the stages k+1..=n (after any overspeed braking) — at most a few.
    passes: [f64; 8],
    /// Time since the start of the shift at each pass, s.
    pass_t: [f64; 8],
    n_passes: usize,
}

/// One transition evaluated at a (possibly off-grid) state.
#[derive(Debug, Clone, Copy)]
struct Step {
    /// Fuel, g.
    fuel_g: f64,
    /// Time, s.
    time_s: f64,
    /// End speed, m/s.
    v_end: f64,
    omega: f64,
    t_fw: f64,
    brake_n: f64,
    mode: Mode,
}

/// The DP over a corridor for one powertrain; precomputes the stage grids at construction.
#[derive(Debug)]
pub struct DpSolver<'a> {
    pt: &'a Powertrain,
    settings: DpSettings,
    stages: Vec<Stage>,
    n_gears: usize,
    /// c_m per gear index (0 = neutral).
    cm: Vec<f64>,
    mass: f64,
    rw: f64,
    idle_fuel: f64,
    tau: f64,
    max_brake: f64,
    fuel_table: Option<FuelTable>,
}

/// Fuel flow pre-sampled over torque at every (grid speed, gear), see
/// [`DpSettings::fuel_table_points`].
#[derive(Debug)]
struct FuelTable {
    n_speeds: usize,
    /// Speed spacing of the rows (∆v/2), m/s.
    dv: f64,
    m: usize,
    /// Per row (speed index · (G+1) + gear): lowest torque, torque step; `step <= 0`: unusable.
    lo: Vec<f64>,
    step: Vec<f64>,
    vals: Vec<f64>,
}

/// Cost-to-go tables of one solve.
struct Tables {
    /// J_k(x) incl. gear changes, per stage, state index i·(G+1)+g.
    j: Vec<Vec<f64>>,
    /// J_k(x) without a gear change at stage k.
    jns: Vec<Vec<f64>>,
    u: Vec<Vec<Control>>,
}

fn lerp_at(s: &[f64], y: &[f64], x: f64) -> f64 {
    if x <= s[0] {
        return y[0];
    }
    let n = s.len();
    if x >= s[n - 1] {
        return y[n - 1];
    }
    let i = s.partition_point(|&v| v <= x) - 1;
    let w = (x - s[i]) / (s[i + 1] - s[i]);
    y[i] + w * (y[i + 1] - y[i])
}

impl<'a> DpSolver<'a> {
    /// Validates the settings and corridor and lays out the stages and speed grids.
    pub fn new(corridor: &Corridor, powertrain: &'a Powertrain, settings: DpSettings) -> crate::Result<Self> {
        settings.validate()?;
        let n = corridor.len();
        if n < 2 {
            return Err(crate::Error::invalid("corridor", format!("needs at least 2 points, has {n}")));
        }
        for (name, len) in [
            ("v_lo_mps", corridor.v_lo_mps.len()),
            ("v_hi_mps", corridor.v_hi_mps.len()),
            ("grade", corridor.grade.len()),
        ] {
            if len != n {
                return Err(crate::Error::invalid("corridor", format!("{name} has {len} values, s_m has {n}")));
            }
        }
        for i in 0..n {
            let (s, lo, hi, gr) = (corridor.s_m[i], corridor.v_lo_mps[i], corridor.v_hi_mps[i], corridor.grade[i]);
            if !(s.is_finite() && lo.is_finite() && hi.is_finite() && gr.is_finite()) {
                return Err(crate::Error::invalid("corridor", format!("non-finite value at s = {s} m (index {i})")));
            }
            if i > 0 && s <= corridor.s_m[i - 1] {
                return Err(crate::Error::invalid("corridor", format!("s_m not strictly increasing at index {i} ({s} m)")));
            }
            if lo > hi + V_TOL {
                return Err(crate::Error::invalid("corridor", format!("empty at s = {s} m: v_lo {lo} > v_hi {hi} m/s")));
            }
            if hi <= 0.0 {
                return Err(crate::Error::invalid(
                    "corridor",
                    format!("v_hi = {hi} m/s at s = {s} m; the DP needs positive speeds (chapter 5 stops at 10 km/h)"),
                ));
            }
        }
        let dv = settings.dv_mps;
        let (s0, s_end) = (corridor.s_m[0], corridor.s_m[n - 1]);
        let n_steps = ((s_end - s0) / settings.ds_m - 1e-9).ceil().max(1.0) as usize;
        let mut stages = Vec::with_capacity(n_steps + 1);
        for k in 0..=n_steps {
            let s = (s0 + k as f64 * settings.ds_m).min(s_end);
            let s = if k == n_steps { s_end } else { s };
            let lo = lerp_at(&corridor.s_m, &corridor.v_lo_mps, s).max(0.05);
            let hi = lerp_at(&corridor.s_m, &corridor.v_hi_mps, s);
            let grade = lerp_at(&corridor.s_m, &corridor.grade, s);
            let (mut lo, mut hi) = (lo.min(hi), hi);
            if k == n_steps {
                if let Some(ve) = settings.end_speed_mps {
                    if ve < lo - V_TOL || ve > hi + V_TOL {
                        return Err(crate::Error::invalid(
                            "end_speed_mps",
                            format!("{ve} m/s is outside the corridor end [{lo}, {hi}] m/s"),
                        ));
                    }
                    lo = ve;
                    hi = ve;
                }
            }
            let speeds = stage_speeds(lo, hi.max(lo), dv, settings.grid_includes_bounds);
            if speeds.len() > u16::MAX as usize {
                return Err(crate::Error::invalid("dv_mps", format!("{} grid speeds at one stage is too many", speeds.len())));
            }
            stages.push(Stage { s_m: s, d_m: 0.0, grade, v0: speeds[0], n: speeds.len(), speeds });
        }
        for k in 0..n_steps {
            stages[k].d_m = stages[k + 1].s_m - stages[k].s_m;
        }
        let n_gears = powertrain.n_gears();
        if n_gears == 0 || n_gears > 250 {
            return Err(crate::Error::invalid("powertrain", format!("{n_gears} gears")));
        }
        let cm = (0..=n_gears).map(|g| powertrain.mass_factor(g)).collect();
        let v_max = stages.iter().map(|st| st.top(dv)).fold(0.0, f64::max);
        let mut solver = DpSolver {
            fuel_table: None,
            pt: powertrain,
            n_gears,
            cm,
            mass: powertrain.mass_kg(),
            rw: powertrain.wheel_radius_m(),
            idle_fuel: powertrain.idle_fuel_rate_gps(),
            tau: powertrain.shift_time_s(),
            max_brake: powertrain.max_brake_force_n(),
            stages,
            settings,
        };
        if solver.settings.fuel_table_points > 0 {
            solver.fuel_table = Some(FuelTable::build(&solver, v_max));
        }
        Ok(solver)
    }

    /// The settings in use.
    pub fn settings(&self) -> &DpSettings {
        &self.settings
    }

    /// Number of stages.
    pub fn n_stages(&self) -> usize {
        self.stages.len()
    }

    /// Number of states (stages × grid speeds × (gears + neutral)).
    pub fn n_states(&self) -> usize {
        self.stages.iter().map(|s| s.n).sum::<usize>() * (self.n_gears + 1)
    }

    /// Stage positions and their speed grids (for tests and plots): (s_m, grid speeds).
    pub fn grid(&self) -> Vec<(f64, Vec<f64>)> {
        let dv = self.settings.dv_mps;
        self.stages.iter().map(|st| (st.s_m, (0..st.n).map(|i| st.v(i, dv)).collect())).collect()
    }

    /// Solves with the settings' β.
    pub fn solve(&self) -> DpSolution {
        self.solve_with_beta(self.settings.beta_gps)
    }

    /// Solves with time weight `beta_gps` (g/s); the grids are reused.
    pub fn solve_with_beta(&self, beta_gps: f64) -> DpSolution {
        let t0 = std::time::Instant::now();
        let beta = if beta_gps.is_finite() { beta_gps.max(0.0) } else { 0.0 };
        let tables = self.backward(beta);
        let mut sol = self.forward(&tables, beta);
        sol.solve_time_s = t0.elapsed().as_secs_f64();
        sol
    }

    fn ng(&self) -> usize {
        self.n_gears + 1
    }

    // ---------------------------------------------------------------- physics of one step

    /// Engine speed of a state (ω_idle in neutral, ω_min while the clutch slips).
    fn omega(&self, g: usize, v: f64) -> f64 {
        match g {
            0 => self.pt.idle_speed_radps(),
            _ => self.engine_point(g, v).map_or_else(|| self.pt.engine_speed_radps(g, v), |e| e.w_e),
        }
    }

    /// Operating point of engaged gear g at speed v: in 5.12's range the clutch is closed
    /// (ω_e = ω_in = v γ_g γ_fd / r_w); below ω_min with [`DpSettings::clutch_slip`] the
    /// clutch slips (ω_e = ω_min, ω_in ≥ ω_idle, or any ω_in > 0 in gear 1). `None`: the gear
    /// cannot be used at v.
    fn engine_point(&self, g: usize, v: f64) -> Option<EnginePoint> {
        if g == 0 || g > self.n_gears || !(v > 0.0) {
            return None;
        }
        let w = self.pt.engine_speed_radps(g, v);
        if self.pt.gear_feasible(g, v) {
            return Some(EnginePoint { w_e: w, slip: false });
        }
        let w_min = self.pt.min_speed_radps();
        if self.settings.clutch_slip
            && v <= self.settings.clutch_slip_max_mps + V_TOL
            && w < w_min
            && (g == 1 || w >= self.pt.idle_speed_radps() * (1.0 - 1e-9))
        {
            return Some(EnginePoint { w_e: w_min, slip: true });
        }
        None
    }

    /// Engaged gear g can be used at v (closed or slipping clutch).
    fn usable(&self, g: usize, v: f64) -> bool {
        self.engine_point(g, v).is_some()
    }

    /// Mass factor of a state: c_m(g) with the clutch closed, c_m(0) while it slips (the
    /// engine is not coupled to the wheels' speed).
    fn cm_of(&self, g: usize, ep: &EnginePoint) -> f64 {
        if ep.slip { self.cm[0] } else { self.cm[g] }
    }

    /// Per-state quantities of a same-gear step (computed once, reused over all targets).
    fn drive_ctx(&self, g: usize, v: f64, d: f64, grade: f64) -> Option<DriveCtx> {
        let ep = self.engine_point(g, v)?;
        Some(DriveCtx {
            g,
            v,
            d,
            grade,
            omega: ep.w_e,
            slip: ep.slip,
            // A slipping clutch passes torque from the faster engine to the gearbox only:
            // T_fw ≥ 0, and the engine burns fuel to hold ω_min even at T_fw = 0.
            slip_idle_rate: if ep.slip { self.pt.fuel_rate_gps(ep.w_e, 0.0)? } else { 0.0 },
            m_cm: self.mass * self.cm_of(g, &ep),
            use_table: self.fuel_table.is_some(),
        })
    }

    /// Same gear to `v_target` (5.20, 5.21): the flywheel torque or brake force that reaches
    /// it. The operating point (engine speed for the fuel map, torque limit and gearbox loss)
    /// and F_env are taken at the step's mean speed v̄ = (v_k + v_k+1)/2, so that the engine
    /// turns through exactly ∆θ = ω(v̄) t_k = ∆s γ_g γ_fd / r_w and its work is T_fw ∆θ (the
    /// same accounting as the forward simulator; Euler forward at v_k, the thesis's
    /// discretisation, under-counts the fuel of every acceleration by ≈ ∆v / 2v). While the
    /// clutch slips (state at v_k below ω_min) the engine stays at ω_min for the step, and a
    /// step that ends with the clutch closed is charged raising the engine from ω_min to the
    /// gear's speed (5.13). `Err(true)` when the torque limit is far exceeded (higher targets
    /// are out of reach too).
    fn drive_to(&self, c: &DriveCtx, v_target: f64) -> Result<Step, bool> {
        if v_target <= 0.0 {
            return Err(false);
        }
        let ep_end = self.engine_point(c.g, v_target).ok_or(false)?;
        let vm = 0.5 * (c.v + v_target);
        let w_in = self.pt.engine_speed_radps(c.g, vm);
        let w_e = if c.slip { c.omega } else { w_in };
        let f_env = self.pt.env_force_n(vm, c.grade);
        let f_req = c.m_cm * (v_target * v_target - c.v * c.v) / (2.0 * c.d) - f_env;
        let time_s = 2.0 * c.d / (c.v + v_target);
        let t_lo = if c.slip { 0.0 } else { -self.pt.drag_torque_nm(w_e) };
        let extra = if c.slip && !ep_end.slip { self.pt.gear_change_fuel_g(c.omega, ep_end.w_e) } else { 0.0 };
        let f_coast = self.pt.wheel_torque_nm(c.g, w_in, t_lo) / self.rw;
        if f_req < f_coast {
            let brake = f_coast - f_req;
            if brake > self.max_brake {
                return Err(false);
            }
            return Ok(Step {
                fuel_g: c.slip_idle_rate * time_s + extra,
                time_s,
                v_end: v_target,
                omega: c.omega,
                t_fw: t_lo,
                brake_n: brake,
                mode: Mode::Brake,
            });
        }
        let t_fw = self.pt.flywheel_torque_for_wheel_nm(c.g, w_in, f_req * self.rw);
        let t_max = if c.slip { self.slip_torque_limit(c.g, c.omega, v_target) } else { self.pt.max_flywheel_torque_nm(w_in) };
        if t_fw > t_max + 1e-9 {
            // T_max(ω(v̄)) changes with the target, so only a clear excess stops the scan
            return Err(t_fw > 1.5 * t_max + 100.0);
        }
        let t_fw = t_fw.max(t_lo);
        let table_row = if c.use_table && !c.slip { self.fuel_table.as_ref().and_then(|ft| ft.row(self.ng(), c.g, vm).map(|r| (ft, r))) } else { None };
        let fuel = if c.slip {
            self.slip_fuel_g(c.g, c.omega, c.v, v_target, time_s, t_fw)
        } else {
            match table_row {
                Some((ft, row)) => ft.fuel(row, t_fw),
                None => self.pt.fuel_rate_gps(w_e, t_fw),
            }
            .map(|r| r * time_s)
        }
        .ok_or(false)?;
        let mode = if c.slip { Mode::Launch } else { Mode::Drive };
        Ok(Step { fuel_g: fuel + extra, time_s, v_end: v_target, omega: c.omega, t_fw, brake_n: 0.0, mode })
    }

    /// Vehicle speed at which the gearbox input of gear g turns at ω_min (where a slipping
    /// clutch locks up), m/s.
    fn lockup_speed(&self, g: usize) -> f64 {
        self.pt.min_speed_radps() * self.rw / self.pt.total_ratio(g)
    }

    /// A step that starts with the clutch slipping, from v to v_end at constant flywheel
    /// torque, in two phases (constant acceleration, so time splits in proportion to speed):
    /// below the lock-up speed v_l the engine runs at ω_min (`w_slip`) and the clutch slips;
    /// above it the clutch is closed and the engine turns with the gearbox input, operating
    /// point at the phase's mean speed (v_l + v_end)/2 as in every closed-clutch step. A slipping
    /// clutch passes torque only from the faster to the slower side, so the engine's work is
    /// never less than the work T_fw ∆θ_in it delivers. (Session 2 held the engine at ω_min for
    /// the whole step: a 10 m launch from 10 to 23 km/h in gear 5 was charged 800 rpm for a
    /// mean input speed of 1300 rpm, which created energy in every launch — the more the longer
    /// the step, so the ∆s = 10 m grid came out cheaper than the 5 m grid.) Fuel, g.
    fn slip_fuel_g(&self, g: usize, w_slip: f64, v: f64, v_end: f64, time_s: f64, t_fw: f64) -> Option<f64> {
        let vl = self.lockup_speed(g);
        if v_end <= vl || v_end <= v {
            return Some(self.pt.fuel_rate_gps(w_slip, t_fw)? * time_s);
        }
        let t1 = time_s * ((vl - v).max(0.0) / (v_end - v)).min(1.0);
        let w2 = self.pt.engine_speed_radps(g, 0.5 * (vl.max(v) + v_end));
        let f1 = if t1 > 0.0 { self.pt.fuel_rate_gps(w_slip, t_fw)? * t1 } else { 0.0 };
        Some(f1 + self.pt.fuel_rate_gps(w2, t_fw)? * (time_s - t1))
    }

    /// Torque limit of a step that starts slipping and ends at v_end: T_max(ω_min) through
    /// the slip phase and T_max at the closed phase's mean engine speed (see `slip_fuel_g`).
    fn slip_torque_limit(&self, g: usize, w_slip: f64, v_end: f64) -> f64 {
        let t = self.pt.max_flywheel_torque_nm(w_slip);
        let vl = self.lockup_speed(g);
        if v_end <= vl {
            return t;
        }
        t.min(self.pt.max_flywheel_torque_nm(self.pt.engine_speed_radps(g, 0.5 * (vl + v_end))))
    }

    fn step_drive(&self, g: usize, v: f64, v_target: f64, d: f64, grade: f64) -> Option<Step> {
        let ctx = DriveCtx { use_table: false, ..self.drive_ctx(g, v, d, grade)? };
        self.drive_to(&ctx, v_target).ok()
    }

    /// Same gear at full torque T_max from v over d, operating point at the step's mean speed
    /// (one predictor-corrector pass, as in `drive_to`). A transition of its own with the
    /// cost-to-go interpolated at the end speed (as 5.22 does for coasting): where full power
    /// only just holds the corridor (a long climb), same-gear transitions to grid speeds lose
    /// up to ∆v per stage to rounding, which a narrow corridor cannot absorb.
    fn step_full_torque(&self, g: usize, v: f64, d: f64, grade: f64) -> Option<Step> {
        let ep0 = self.engine_point(g, v)?;
        let m = self.mass * self.cm_of(g, &ep0);
        let mut vm = v;
        let mut out = None;
        for _ in 0..2 {
            let w_in = self.pt.engine_speed_radps(g, vm);
            if !ep0.slip && !self.pt.gear_feasible(g, vm) {
                return None;
            }
            // the end speed of the previous pass (v itself in the first)
            let t_fw = if ep0.slip { self.slip_torque_limit(g, ep0.w_e, 2.0 * vm - v) } else { self.pt.max_flywheel_torque_nm(w_in) };
            let f = self.pt.wheel_torque_nm(g, w_in, t_fw) / self.rw + self.pt.env_force_n(vm, grade);
            let v2 = v * v + 2.0 * d * f / m;
            if v2 <= 0.0 {
                return None;
            }
            let v_end = v2.sqrt();
            let ep_end = self.engine_point(g, v_end)?;
            let extra = if ep0.slip && !ep_end.slip { self.pt.gear_change_fuel_g(ep0.w_e, ep_end.w_e) } else { 0.0 };
            let time_s = 2.0 * d / (v + v_end);
            let fuel = if ep0.slip { self.slip_fuel_g(g, ep0.w_e, v, v_end, time_s, t_fw)? } else { self.pt.fuel_rate_gps(w_in, t_fw)? * time_s };
            let mode = if ep0.slip { Mode::Launch } else { Mode::Drive };
            out = Some(Step { fuel_g: fuel + extra, time_s, v_end, omega: ep0.w_e, t_fw, brake_n: 0.0, mode });
            vm = 0.5 * (v + v_end);
        }
        out
    }

    /// Coasting in neutral (`g = 0` result) or with gear `g` over d; brakes down to `v_top`
    /// against overspeed (5.22).
    fn step_coast(&self, neutral: bool, g: usize, v: f64, d: f64, grade: f64, v_top: f64) -> Option<Step> {
        if !neutral && (g == 0 || !self.pt.gear_feasible(g, v)) {
            return None;
        }
        // One predictor-corrector pass: the forces at the step's mean speed (as in drive_to).
        let mut vm = v;
        let mut out = None;
        for _ in 0..2 {
            let (cm, f_w, omega, t_fw, rate, mode) = if neutral {
                (self.cm[0], 0.0, self.pt.idle_speed_radps(), 0.0, self.idle_fuel, Mode::CoastNeutral)
            } else {
                let omega = self.pt.engine_speed_radps(g, vm);
                let t_d = self.pt.drag_torque_nm(omega);
                (self.cm[g], self.pt.wheel_torque_nm(g, omega, -t_d) / self.rw, self.pt.engine_speed_radps(g, v), -t_d, 0.0, Mode::CoastGear)
            };
            let f = f_w + self.pt.env_force_n(vm, grade);
            let v2 = v * v + 2.0 * d * f / (self.mass * cm);
            if v2 <= 1e-6 {
                return None;
            }
            let v_free = v2.sqrt();
            let (mut v_end, mut brake_n) = (v_free, 0.0);
            if v_end > v_top + V_TOL {
                brake_n = self.mass * cm * (v2 - v_top * v_top) / (2.0 * d);
                if brake_n > self.max_brake {
                    return None;
                }
                v_end = v_top;
            }
            let time_s = 2.0 * d / (v + v_end);
            out = Some(Step { fuel_g: rate * time_s, time_s, v_end, omega, t_fw, brake_n, mode });
            vm = 0.5 * (v + v_free);
        }
        out
    }

    /// Rolls with open clutch for τ_g from stage k at speed v (5.3.5): where it ends.
    fn shift_end(&self, k: usize, v: f64) -> Option<ShiftEnd> {
        let dv = self.settings.dv_mps;
        let last = self.stages.len() - 1;
        let m_eff = self.mass * self.cm[0];
        let mut tau = self.tau;
        let mut v = v;
        let mut i = k;
        let mut passes = [0.0; 8];
        let mut pass_t = [0.0; 8];
        let mut n_passes = 0;
        loop {
            if i >= last {
                return None; // the shift would not finish before the end
            }
            let st = &self.stages[i];
            let a = self.pt.env_force_n(v, st.grade) / m_eff;
            let v2 = v * v + 2.0 * a * st.d_m;
            let (reach, v_next) = if v2 > 0.0 {
                let vn = v2.sqrt();
                (2.0 * st.d_m / (v + vn), vn)
            } else {
                (f64::MAX, 0.0)
            };
            if reach >= tau {
                // Ends inside this interval (constant force over the step: constant acceleration).
                let v_end = v + a * tau;
                if v_end <= 0.05 {
                    return None;
                }
                let x = 0.5 * (v + v_end) * tau;
                let lambda = (x / st.d_m).clamp(0.0, 1.0);
                // overspeed braking also at the end: not above the grid's upper bound there
                let top = st.top(dv) + lambda * (self.stages[i + 1].top(dv) - st.top(dv));
                let mut v_end = v_end;
                if v_end > top + V_TOL && x > 0.0 {
                    let w = 0.5 * m_eff * (v_end * v_end - top * top);
                    if w / x > self.max_brake {
                        return None;
                    }
                    v_end = top;
                }
                return Some(ShiftEnd { n: i, lambda, v_end, passes, pass_t, n_passes });
            }
            tau -= reach;
            let nx = &self.stages[i + 1];
            let mut vn = v_next;
            if vn < nx.v0 - V_TOL {
                return None;
            }
            let top = nx.top(dv);
            if vn > top + V_TOL {
                vn = top;
            }
            if n_passes == passes.len() {
                return None;
            }
            passes[n_passes] = vn;
            pass_t[n_passes] = self.tau - tau;
            n_passes += 1;
            v = vn;
            i += 1;
        }
    }

    /// A greedy full-torque launch from stage k at speed v (a pinned point): start in the gear
    /// whose full torque reaches the highest speed at the next stage, keep it while it can
    /// pull through the next step (closed or slipping clutch), then change to the gear with the
    /// largest full-torque wheel force at the speed where the change ends, rolling for τ_g with
    /// open clutch as the DP's gear change does (passes over stages recorded). Speeds above the
    /// upper bound are held at it, and the launch ends there (so at the next pinned point at
    /// the latest) or when no gear pulls. Returns (stage, speed) of every stage passed, and
    /// for a gear change also its end speed on the two stages around its end (the grids 5.23
    /// interpolates on); a stage may appear more than once.
    fn launch_envelope(&self, k: usize, v: f64) -> Vec<(usize, f64)> {
        let dv = self.settings.dv_mps;
        let last = self.stages.len() - 1;
        let full = |g: usize, v: f64, d: f64, grade: f64| self.step_full_torque(g, v, d, grade).map(|st| st.v_end);
        let best_gear = |v: f64, d: f64, grade: f64| {
            (1..=self.n_gears).filter_map(|g| full(g, v, d, grade).map(|ve| (g, ve))).max_by(|a, b| a.1.total_cmp(&b.1))
        };
        let mut out = Vec::new();
        let (mut i, mut v) = (k, v);
        let Some((mut g, _)) = best_gear(v, self.stages[i].d_m, self.stages[i].grade) else { return out };
        while i < last && out.len() < 10_000 {
            let st = &self.stages[i];
            if let Some(ve) = full(g, v, st.d_m, st.grade) {
                i += 1;
                v = ve;
            } else {
                // change gear: roll for τ_g, then the strongest gear pulls for the rest of the step
                let Some(end) = self.shift_end(i, v) else { break };
                for (j, &vp) in end.passes[..end.n_passes].iter().enumerate() {
                    out.push((i + 1 + j, vp));
                }
                let stn = &self.stages[end.n];
                let rest = (1.0 - end.lambda) * stn.d_m;
                let Some((h, ve)) = (1..=self.n_gears)
                    .filter(|&h| h != g && self.usable(h, end.v_end))
                    .filter_map(|h| {
                        if rest <= 1e-9 {
                            return Some((h, end.v_end));
                        }
                        full(h, end.v_end, rest, stn.grade).map(|ve| (h, ve))
                    })
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                else {
                    break;
                };
                // 5.23 interpolates the cost-to-go at the shift's end speed on stages n and n + 1
                // (bilinear), so that speed must lie on both grids, however fast the new gear
                // pulls over the rest of stage n
                out.push((end.n, end.v_end));
                out.push((end.n + 1, end.v_end.min(ve)));
                g = h;
                i = end.n + 1;
                v = ve;
            }
            let top = self.stages[i].top(dv);
            let at_top = v >= top - V_TOL;
            v = v.min(top);
            out.push((i, v));
            if at_top {
                break; // also at the next pinned point, whose single speed is its top
            }
        }
        out
    }

    /// Fuel of a gear change from gear `from` at speed v to `to` ending at v_end (5.24, 5.13).
    fn shift_fuel_g(&self, from: usize, v: f64, to: usize, v_end: f64) -> Option<f64> {
        if to == 0 || to == from {
            return None;
        }
        let w2 = self.engine_point(to, v_end)?.w_e;
        let w1 = if from == 0 { self.pt.idle_speed_radps() } else { self.engine_point(from, v)?.w_e };
        if from != 0 && self.settings.max_gear_step < self.n_gears && from.abs_diff(to) > self.settings.max_gear_step {
            return None;
        }
        let downshift = from == 0 || to < from;
        let run = if downshift { self.pt.fuel_rate_gps(w1, 0.0)? * self.tau } else { 0.0 };
        Some(run + self.pt.gear_change_fuel_g(w1, w2))
    }

    // ---------------------------------------------------------------- interpolation

    /// J at stage k, gear g, continuous v (linear in v, 5.22); `None` if outside the grid or a
    /// neighbour with positive weight is infeasible.
    fn interp(&self, st: &Stage, table: &[f64], g: usize, v: f64) -> Option<f64> {
        let ng = self.ng();
        let (i, w) = st.bracket(v)?;
        if st.n == 1 {
            let j = table[g];
            return (j < FEASIBLE_LIMIT).then_some(j);
        }
        let (a, b) = (table[i * ng + g], table[(i + 1) * ng + g]);
        if w < 1e-6 {
            (a < FEASIBLE_LIMIT).then_some(a)
        } else if w > 1.0 - 1e-6 {
            (b < FEASIBLE_LIMIT).then_some(b)
        } else if a < FEASIBLE_LIMIT && b < FEASIBLE_LIMIT {
            Some(a + w * (b - a))
        } else {
            None
        }
    }

    /// Bilinear cost-to-go at the end of a shift (5.23): no-shift values of stage n (already
    /// passed) and full values of stage n+1, both at v_end.
    ///
    /// Where the corridor falls or rises steeply (a stop ahead or behind) the grids of stages n
    /// and n+1 need not overlap, so no v_end lies in both and 5.23 has no value. There the
    /// residual piece from the end of the shift to stage n+1 is evaluated exactly instead: a
    /// same-gear transition (drive or brake) in the new gear to every grid speed of stage n+1
    /// against J_n+1 — the transition the forward pass optimises there anyway.
    fn interp_shift(&self, end: &ShiftEnd, to: usize, beta: f64, jns_n: &[f64], j_n1: &[f64]) -> Option<f64> {
        let lam = end.lambda;
        let (sa, sb) = (&self.stages[end.n], &self.stages[end.n + 1]);
        let a = if lam < 1.0 - 1e-9 { self.interp(sa, jns_n, to, end.v_end) } else { None };
        let b = if lam > 1e-9 { self.interp(sb, j_n1, to, end.v_end) } else { None };
        match (a, b) {
            (Some(a), Some(b)) => return Some((1.0 - lam) * a + lam * b),
            (Some(a), None) if lam <= 1e-9 => return Some(a),
            (None, Some(b)) if lam >= 1.0 - 1e-9 => return Some(b),
            _ => {}
        }
        if lam <= 1e-9 || lam >= 1.0 - 1e-9 {
            return None;
        }
        // inside the corridor at the end of the shift (grid bounds interpolated linearly)
        let dv = self.settings.dv_mps;
        let lo_end = sa.v0 + lam * (sb.v0 - sa.v0);
        let hi_end = sa.top(dv) + lam * (sb.top(dv) - sa.top(dv));
        if end.v_end < lo_end - 1e-6 || end.v_end > hi_end + 1e-6 {
            return None;
        }
        let d_res = (1.0 - lam) * sa.d_m;
        let ctx = DriveCtx { use_table: false, ..self.drive_ctx(to, end.v_end, d_res, sa.grade)? };
        let ng = self.ng();
        let mut best: Option<f64> = None;
        for jj in 0..sb.n {
            let jn = j_n1[jj * ng + to];
            if jn >= FEASIBLE_LIMIT {
                continue;
            }
            match self.drive_to(&ctx, sb.v(jj, dv)) {
                Ok(step) => {
                    let c = step.fuel_g + beta * step.time_s + jn;
                    if best.is_none_or(|b| c < b) {
                        best = Some(c);
                    }
                }
                Err(true) => break,
                Err(false) => {}
            }
        }
        best
    }

    // ---------------------------------------------------------------- Bellman at one state

    /// Best transition without a gear change from (stage k, v, g) over distance d to stage k+1.
    fn best_noshift(&self, k: usize, v: f64, g: usize, d: f64, beta: f64, j_next: &[f64]) -> (f64, Control) {
        let dv = self.settings.dv_mps;
        let st = &self.stages[k];
        let nx = &self.stages[k + 1];
        let mut best = (INFEASIBLE_COST, Control::None);
        let top = nx.top(dv);
        let ng = self.ng();
        if g == 0 && !self.settings.allow_neutral {
            return best;
        }
        if g >= 1 {
            let Some(ctx) = self.drive_ctx(g, v, d, st.grade) else { return best };
            for jj in 0..nx.n {
                let jn = j_next[jj * ng + g];
                if jn >= FEASIBLE_LIMIT {
                    continue;
                }
                match self.drive_to(&ctx, nx.v(jj, dv)) {
                    Ok(step) => {
                        let c = step.fuel_g + beta * step.time_s + jn;
                        if c < best.0 {
                            best = (c, Control::Drive(jj as u16));
                        }
                    }
                    Err(true) => break,
                    Err(false) => {}
                }
            }
            if let Some(step) = self.step_full_torque(g, v, d, st.grade) {
                if step.v_end <= top + V_TOL {
                    if let Some(jn) = self.interp(nx, j_next, g, step.v_end) {
                        let c = step.fuel_g + beta * step.time_s + jn;
                        if c < best.0 {
                            best = (c, Control::FullTorque);
                        }
                    }
                }
            }
            if self.settings.allow_gear_coasting {
                if let Some(step) = self.step_coast(false, g, v, d, st.grade, top) {
                    if let Some(jn) = self.interp(nx, j_next, g, step.v_end) {
                        let c = step.fuel_g + beta * step.time_s + jn;
                        if c < best.0 {
                            best = (c, Control::CoastGear);
                        }
                    }
                }
            }
        }
        if self.settings.allow_neutral {
            if let Some(step) = self.step_coast(true, g, v, d, st.grade, top) {
                if let Some(jn) = self.interp(nx, j_next, 0, step.v_end) {
                    let c = step.fuel_g + beta * step.time_s + jn;
                    if c < best.0 {
                        best = (c, Control::CoastNeutral);
                    }
                }
            }
        }
        best
    }

    /// Best gear change from (stage k, v, g) given where the shift ends.
    fn best_shift(&self, v: f64, g: usize, end: &ShiftEnd, beta: f64, t: &ShiftTables<'_>) -> (f64, Control) {
        let mut best = (INFEASIBLE_COST, Control::None);
        if g == 0 && !self.settings.allow_neutral {
            return best;
        }
        for to in 1..=self.n_gears {
            let Some(fuel) = self.shift_fuel_g(g, v, to, end.v_end) else { continue };
            let Some(jn) = self.interp_shift(end, to, beta, t.jns_n, t.j_n1) else { continue };
            let c = fuel + beta * self.tau + jn;
            if c < best.0 {
                best = (c, Control::Shift(to as u8));
            }
        }
        best
    }

    // ---------------------------------------------------------------- backward pass

    fn backward(&self, beta: f64) -> Tables {
        let ng = self.ng();
        let dv = self.settings.dv_mps;
        let n_st = self.stages.len();
        let mut j: Vec<Vec<f64>> = vec![Vec::new(); n_st];
        let mut jns: Vec<Vec<f64>> = vec![Vec::new(); n_st];
        let mut u: Vec<Vec<Control>> = vec![Vec::new(); n_st];
        // Last stage: J = 0 for feasible states (5.3.1, step 1).
        let last = &self.stages[n_st - 1];
        let mut jl = vec![INFEASIBLE_COST; last.n * ng];
        for i in 0..last.n {
            let v = last.v(i, dv);
            for g in 0..ng {
                let ok = if g == 0 { self.settings.allow_neutral } else { self.usable(g, v) };
                if ok {
                    jl[i * ng + g] = 0.0;
                }
            }
        }
        jns[n_st - 1] = jl.clone();
        j[n_st - 1] = jl;
        u[n_st - 1] = vec![Control::None; last.n * ng];

        for k in (0..n_st - 1).rev() {
            let st = &self.stages[k];
            let len = st.n * ng;
            // Phase 1: transitions without a gear change.
            let mut cost_ns = vec![INFEASIBLE_COST; len];
            let mut ctl_ns = vec![Control::None; len];
            {
                let j_next = &j[k + 1];
                let work = |(i, (c, u)): (usize, (&mut [f64], &mut [Control]))| {
                    let v = st.v(i, dv);
                    for g in 0..ng {
                        let (cc, uu) = self.best_noshift(k, v, g, st.d_m, beta, j_next);
                        c[g] = cc;
                        u[g] = uu;
                    }
                };
                if self.settings.parallel {
                    cost_ns.par_chunks_mut(ng).zip(ctl_ns.par_chunks_mut(ng)).enumerate().for_each(work);
                } else {
                    cost_ns.chunks_mut(ng).zip(ctl_ns.chunks_mut(ng)).enumerate().for_each(work);
                }
            }
            jns[k] = cost_ns;
            // Phase 2: gear changes, which interpolate among stages k.. (no-shift values) and
            // k+1.. (full values).
            let mut cost = jns[k].clone();
            let mut ctl = ctl_ns;
            if self.settings.allow_gear_change {
                let work = |(i, (c, u)): (usize, (&mut [f64], &mut [Control]))| {
                    let v = st.v(i, dv);
                    let Some(end) = self.shift_end(k, v) else { return };
                    let tabs = ShiftTables { jns_n: &jns[end.n], j_n1: &j[end.n + 1] };
                    for g in 0..ng {
                        let (cc, uu) = self.best_shift(v, g, &end, beta, &tabs);
                        if cc < c[g] {
                            c[g] = cc;
                            u[g] = uu;
                        }
                    }
                };
                if self.settings.parallel {
                    cost.par_chunks_mut(ng).zip(ctl.par_chunks_mut(ng)).enumerate().for_each(work);
                } else {
                    cost.chunks_mut(ng).zip(ctl.chunks_mut(ng)).enumerate().for_each(work);
                }
            }
            j[k] = cost;
            u[k] = ctl;
        }
        Tables { j, jns, u }
    }

    // ---------------------------------------------------------------- forward pass

    /// Control at a continuous state from the stored controls (5.3.6).
    fn lookup(&self, k: usize, v: f64, g: usize, table: &[Control]) -> Option<Action> {
        let dv = self.settings.dv_mps;
        let ng = self.ng();
        let st = &self.stages[k];
        let nx = self.stages.get(k + 1)?;
        let to_action = |c: Control| -> Option<Action> {
            match c {
                Control::None => None,
                Control::Drive(jj) => Some(Action::Drive { v_target: nx.v(jj as usize, dv) }),
                Control::FullTorque => Some(Action::FullTorque),
                Control::CoastNeutral => Some(Action::CoastNeutral),
                Control::CoastGear => Some(Action::CoastGear),
                Control::Shift(to) => Some(Action::Shift { to: to as usize }),
            }
        };
        let (i, w) = st.bracket(v)?;
        if st.n == 1 {
            return to_action(table[g]);
        }
        let (ca, cb) = (table[i * ng + g], table[(i + 1) * ng + g]);
        if w < 1e-6 {
            return to_action(ca);
        }
        if w > 1.0 - 1e-6 {
            return to_action(cb);
        }
        match (ca, cb) {
            (Control::Drive(a), Control::Drive(b)) => {
                let vt = (1.0 - w) * nx.v(a as usize, dv) + w * nx.v(b as usize, dv);
                Some(Action::Drive { v_target: vt })
            }
            (a, b) if a == b => to_action(a),
            (a, b) => {
                let (near, far) = if w < 0.5 { (a, b) } else { (b, a) };
                to_action(near).or_else(|| to_action(far))
            }
        }
    }

    /// Applies a non-shift action over d from stage k; checks it stays feasible and inside the
    /// next stage's grid.
    fn apply(&self, k: usize, v: f64, g: usize, d: f64, action: Action) -> Option<(Step, usize)> {
        let dv = self.settings.dv_mps;
        let st = &self.stages[k];
        let nx = &self.stages[k + 1];
        let (lo, top) = (nx.v0, nx.top(dv));
        let (step, g_next) = match action {
            Action::Drive { v_target } => {
                let step = match self.step_drive(g, v, v_target, d, st.grade) {
                    Some(s) => s,
                    None => self.step_full_torque(g, v, d, st.grade)?,
                };
                (step, g)
            }
            Action::FullTorque => (self.step_full_torque(g, v, d, st.grade)?, g),
            Action::CoastGear => (self.step_coast(false, g, v, d, st.grade, top)?, g),
            Action::CoastNeutral => (self.step_coast(true, g, v, d, st.grade, top)?, 0),
            Action::Shift { .. } => return None,
        };
        if step.v_end < lo - 1e-6 || step.v_end > top + 1e-6 {
            return None;
        }
        if g_next >= 1 && !self.usable(g_next, step.v_end) {
            return None;
        }
        Some((step, g_next))
    }

    /// Re-optimises a non-shift transition at a continuous state against the stored tables.
    fn reoptimise(&self, k: usize, v: f64, g: usize, d: f64, beta: f64, t: &Tables) -> Option<(Step, usize)> {
        let dv = self.settings.dv_mps;
        let nx = &self.stages[k + 1];
        let mut best: Option<(f64, Step, usize)> = None;
        let mut consider = |step: Option<(Step, usize)>, jn: Option<f64>| {
            if let (Some((s, gn)), Some(jn)) = (step, jn) {
                let c = s.fuel_g + beta * s.time_s + jn;
                if best.as_ref().is_none_or(|b| c < b.0) {
                    best = Some((c, s, gn));
                }
            }
        };
        if g >= 1 {
            for jj in 0..nx.n {
                let vt = nx.v(jj, dv);
                let step = self.step_drive(g, v, vt, d, self.stages[k].grade).map(|s| (s, g));
                let jn = t.j[k + 1][jj * self.ng() + g];
                consider(step, (jn < FEASIBLE_LIMIT).then_some(jn));
            }
            let step = self.apply(k, v, g, d, Action::FullTorque);
            let jn = step.and_then(|(s, _)| self.interp(nx, &t.j[k + 1], g, s.v_end));
            consider(step, jn);
            if self.settings.allow_gear_coasting {
                let step = self.apply(k, v, g, d, Action::CoastGear);
                let jn = step.and_then(|(s, _)| self.interp(nx, &t.j[k + 1], g, s.v_end));
                consider(step, jn);
            }
        }
        if self.settings.allow_neutral {
            let step = self.apply(k, v, g, d, Action::CoastNeutral);
            let jn = step.and_then(|(s, _)| self.interp(nx, &t.j[k + 1], 0, s.v_end));
            consider(step, jn);
        }
        best.map(|(_, s, gn)| (s, gn))
    }

    fn forward(&self, t: &Tables, beta: f64) -> DpSolution {
        let ng = self.ng();
        let dv = self.settings.dv_mps;
        let n_st = self.stages.len();
        let distance_m = self.stages[n_st - 1].s_m - self.stages[0].s_m;
        let mut sol = DpSolution {
            status: DpStatus::Solved,
            beta_gps: beta,
            dp_cost: INFEASIBLE_COST,
            fuel_g: 0.0,
            trip_time_s: 0.0,
            distance_m,
            trajectory: Vec::new(),
            n_reoptimised: 0,
            n_states: self.n_states(),
            solve_time_s: 0.0,
            lockup_speeds: (0..=self.n_gears)
                .map(|g| if g == 0 { 0.0 } else { self.lockup_speed(g) })
                .collect(),
        };
        // Infeasible: the last stage (from the end) at which no state reaches the end.
        if let Some(k) = (0..n_st).rev().find(|&k| t.j[k].iter().all(|&c| c >= FEASIBLE_LIMIT)) {
            sol.status = DpStatus::Infeasible { at_s_m: self.stages[k].s_m };
            return sol;
        }
        let st0 = &self.stages[0];
        let (mut best_i, mut best_c) = (0, INFEASIBLE_COST);
        for (idx, &c) in t.j[0].iter().enumerate() {
            if c < best_c {
                best_c = c;
                best_i = idx;
            }
        }
        sol.dp_cost = best_c;
        let mut v = st0.v(best_i / ng, dv);
        let mut g = best_i % ng;
        let mut k = 0;
        let mut s = st0.s_m;
        let (mut time, mut fuel) = (0.0, 0.0);
        let traj = &mut sol.trajectory;
        let push = |traj: &mut Vec<DpPoint>, s, time, v, g: usize, step: &Step, fuel| {
            traj.push(DpPoint {
                s_m: s,
                t_s: time,
                v_mps: v,
                gear: g as u8,
                mode: step.mode,
                engine_speed_radps: step.omega,
                flywheel_torque_nm: step.t_fw,
                brake_force_n: step.brake_n,
                fuel_rate_gps: if step.time_s > 0.0 { step.fuel_g / step.time_s } else { 0.0 },
                fuel_g: fuel,
                grade: 0.0,
            })
        };
        // `residual`: after a gear change that ended between stage k and k+1, at s (< s_k+1).
        let mut residual = false;
        while k < n_st - 1 {
            let d = self.stages[k + 1].s_m - s;
            // A residual piece (after a gear change ending between stages) is no stored state:
            // its transition is optimised at the actual state against J_k+1.
            let mut action = if residual { None } else { self.lookup(k, v, g, &t.u[k]) };
            // A gear change looked up at a grid neighbour may end, from the actual (off-grid)
            // speed, where neither 5.23 values it nor any transition of the residual piece
            // reaches stage n + 1: then it is re-chosen below like any control that cannot be
            // applied. (A residual under 1 m is rolled at constant speed, see below.)
            if let Some(Action::Shift { to }) = action {
                let doable = self.shift_end(k, v).is_some_and(|end| {
                    if self.interp_shift(&end, to, beta, &t.jns[end.n], &t.j[end.n + 1]).is_some() {
                        return true;
                    }
                    let d_res = (1.0 - end.lambda) * self.stages[end.n].d_m;
                    end.lambda < 1.0 - 1e-9 && (d_res < 1.0 || self.reoptimise(end.n, end.v_end, to, d_res, beta, t).is_some())
                });
                if !doable {
                    action = None;
                }
            }
            // A non-shift control that cannot be applied at the actual state, with no other
            // non-shift transition either (e.g. coasting in neutral into a stop): a gear change
            // at the actual state, against the stored tables.
            let mut pre: Option<(Step, usize)> = None;
            if !matches!(action, Some(Action::Shift { .. })) {
                pre = match action {
                    Some(a @ (Action::Drive { .. } | Action::FullTorque | Action::CoastGear | Action::CoastNeutral)) => self.apply(k, v, g, d, a),
                    _ => None,
                };
                if pre.is_none() {
                    sol.n_reoptimised += usize::from(!residual);
                    pre = self.reoptimise(k, v, g, d, beta, t);
                }
                if pre.is_none() && !residual {
                    if let Some(end) = self.shift_end(k, v) {
                        let tabs = ShiftTables { jns_n: &t.jns[end.n], j_n1: &t.j[end.n + 1] };
                        if let (_, Control::Shift(to)) = self.best_shift(v, g, &end, beta, &tabs) {
                            action = Some(Action::Shift { to: to as usize });
                        }
                    }
                }
            }
            if let (Some(Action::Shift { to }), false) = (action, residual) {
                let end = self.shift_end(k, v);
                let fuel_shift = end.and_then(|e| self.shift_fuel_g(g, v, to, e.v_end));
                if let (Some(end), Some(fs)) = (end, fuel_shift) {
                    // Points at the shift start and at every stage passed during the shift; the
                    // shift's fuel is spread evenly over τ_g.
                    let rate = fs / self.tau;
                    let shift = Step { fuel_g: rate, time_s: 1.0, v_end: 0.0, omega: self.omega(g, v), t_fw: 0.0, brake_n: 0.0, mode: Mode::Shift };
                    push(traj, s, time, v, g, &shift, fuel);
                    for p in 0..end.n_passes {
                        let tp = end.pass_t[p];
                        push(traj, self.stages[k + 1 + p].s_m, time + tp, end.passes[p], g, &shift, fuel + rate * tp);
                    }
                    let stn = &self.stages[end.n];
                    time += self.tau;
                    fuel += fs;
                    v = end.v_end;
                    g = to;
                    if end.lambda >= 1.0 - 1e-9 {
                        k = end.n + 1;
                        s = self.stages[k].s_m;
                        residual = false;
                    } else {
                        s = stn.s_m + end.lambda * stn.d_m;
                        k = end.n;
                        residual = true;
                    }
                    continue;
                }
            }
            let applied = match pre {
                Some(x) => Some(x),
                None => {
                    sol.n_reoptimised += usize::from(!residual);
                    self.reoptimise(k, v, g, d, beta, t)
                }
            };
            let Some((step, g_next)) = applied else {
                if residual && d < 1.0 {
                    // A shift that ended a few decimetres before stage k+1 off its grid: no
                    // transition reaches a grid speed over so short a distance (the backward
                    // pass interpolated there, 5.23). Roll on to the stage at constant speed.
                    time += d / v;
                    k += 1;
                    s = self.stages[k].s_m;
                    residual = false;
                    sol.n_reoptimised += 1;
                    continue;
                }
                sol.status = DpStatus::Infeasible { at_s_m: s };
                break;
            };
            push(traj, s, time, v, g, &step, fuel);
            time += step.time_s;
            fuel += step.fuel_g;
            v = step.v_end;
            g = g_next;
            k += 1;
            s = self.stages[k].s_m;
            residual = false;
        }
        let end_step = Step { fuel_g: 0.0, time_s: 0.0, v_end: v, omega: self.omega(g, v), t_fw: 0.0, brake_n: 0.0, mode: Mode::End };
        push(traj, s, time, v, g, &end_step, fuel);
        let (s0, ds) = (self.stages[0].s_m, self.settings.ds_m);
        for p in traj.iter_mut() {
            let k = (((p.s_m - s0) / ds + 1e-9).floor().max(0.0) as usize).min(n_st - 1);
            p.grade = self.stages[k].grade;
        }
        sol.fuel_g = fuel;
        sol.trip_time_s = time;
        sol
    }
}

/// Operating point of an engaged gear (see [`DpSolver::engine_point`]).
#[derive(Debug, Clone, Copy)]
struct EnginePoint {
    /// Engine speed, rad/s (ω_min while the clutch slips; the gearbox input turns at
    /// v γ_g γ_fd / r_w).
    w_e: f64,
    slip: bool,
}

#[derive(Debug, Clone, Copy)]
struct DriveCtx {
    g: usize,
    v: f64,
    d: f64,
    grade: f64,
    /// Engine speed at v_k (ω_min while slipping).
    omega: f64,
    slip: bool,
    /// Fuel flow ṁ_f(ω_min, 0) while the clutch slips (0 otherwise).
    slip_idle_rate: f64,
    m_cm: f64,
    /// Use the pre-sampled fuel table (backward pass only).
    use_table: bool,
}

impl FuelTable {
    /// Rows at the half-grid speeds j ∆v/2 (the mean speeds of same-gear transitions).
    fn build(solver: &DpSolver<'_>, v_max: f64) -> FuelTable {
        let (pt, ng, dv, m) = (solver.pt, solver.ng(), 0.5 * solver.settings.dv_mps, solver.settings.fuel_table_points);
        let n_speeds = (v_max / dv).ceil() as usize + 2;
        let mut lo = vec![0.0; n_speeds * ng];
        let mut step = vec![0.0; n_speeds * ng];
        let mut vals = vec![0.0; n_speeds * ng * (m + 1)];
        let rows: Vec<(usize, f64, f64, Vec<f64>)> = (0..n_speeds * ng)
            .into_par_iter()
            .filter_map(|row| {
                let (j, g) = (row / ng, row % ng);
                let v = j as f64 * dv;
                let ep = solver.engine_point(g, v)?;
                let w = ep.w_e;
                let a = if ep.slip { 0.0 } else { -pt.drag_torque_nm(w) };
                let b = pt.max_flywheel_torque_nm(w);
                if !(b > a) {
                    return None;
                }
                let h = (b - a) / m as f64;
                let mut out = Vec::with_capacity(m + 1);
                for i in 0..=m {
                    let t = if i == m { b } else { a + i as f64 * h };
                    out.push(pt.fuel_rate_gps(w, t)?);
                }
                Some((row, a, h, out))
            })
            .collect();
        for (row, a, h, out) in rows {
            lo[row] = a;
            step[row] = h;
            vals[row * (m + 1)..(row + 1) * (m + 1)].copy_from_slice(&out);
        }
        FuelTable { n_speeds, dv, m, lo, step, vals }
    }

    /// Row of a half-grid speed v = j ∆v/2 and gear, if tabulated.
    fn row(&self, ng: usize, g: usize, v: f64) -> Option<usize> {
        let dv = self.dv;
        let j = (v / dv).round();
        if (j * dv - v).abs() > 1e-9 || j < 0.0 || j as usize >= self.n_speeds {
            return None;
        }
        let row = j as usize * ng + g;
        (self.step[row] > 0.0).then_some(row)
    }

    fn fuel(&self, row: usize, t: f64) -> Option<f64> {
        let x = (t - self.lo[row]) / self.step[row];
        if !(x >= -1e-9 && x <= self.m as f64 + 1e-9) {
            return None;
        }
        let i = (x.floor().max(0.0) as usize).min(self.m - 1);
        let w = (x - i as f64).clamp(0.0, 1.0);
        let v = &self.vals[row * (self.m + 1) + i..];
        Some(v[0] + w * (v[1] - v[0]))
    }
}

struct ShiftTables<'t> {
    jns_n: &'t [f64],
    j_n1: &'t [f64],
}

/// Margin of [`repair_lower_bound`], m/s: room below the full-torque envelope per corridor point
/// (for the speed lost in a gear change on a climb). A constant, not ∆v, so that the repaired
/// corridor — the problem — is the same for every DP grid (a grid study compares one problem).
pub const REPAIR_MARGIN_MPS: f64 = 0.1;

/// Lowers the corridor's lower bound where this powertrain at full torque (best usable gear,
/// closed or slipping clutch, c_m and gearbox losses included) cannot follow it from the lower
/// bound of the previous point: v_lo(s_k+1) ≤ full-torque step from v_lo(s_k) −
/// [`REPAIR_MARGIN_MPS`]. The builder's
/// `repair_lower_bound` does the same with the point-mass model at P_max, which knows neither
/// the gearbox losses nor c_m; on the 4.3 % climb of Urban Delivery at 84 km/h (≈ 330 kW of
/// road load for the 250 kW truck, ≈ 245 kW at the wheels) its envelope is still out of reach.
/// Stop points (v_lo = v_hi) are left alone.
///
/// That per-step test lets the gear change freely between steps, which a launch cannot: leaving
/// a pinned point (a stop at the chapter 5 stop speed, or the start) the truck runs a low gear
/// to its top engine speed and then rolls for τ_g with the clutch open (5.3.5) before the next
/// gear pulls. So from every pinned point a greedy full-torque launch is simulated with the
/// DP's own transitions ([`launch_envelope`](DpSolver::launch_envelope)) until it reaches the
/// upper bound or the next pinned point; where a DP over just that stretch finds no way through,
/// v_lo is lowered to [`REPAIR_MARGIN_MPS`] below the launch where it lies higher (launches
/// the DP gets through on its own, with a lower gear slipping longer say, keep their bound).
/// VECTO Construction stops at 9236 m on a −5.4 % grade and its 60 %-power rise, which the
/// per-step test passes, asks more than a launch with its gear changes reaches. The per-step
/// test runs before and again after the launches. Returns the number of points lowered.
pub fn repair_lower_bound(corridor: &mut Corridor, powertrain: &Powertrain, settings: &DpSettings) -> crate::Result<usize> {
    let mut n = repair_steps(corridor, powertrain, settings)?;
    n += repair_launches(corridor, powertrain, settings)?;
    n += repair_steps(corridor, powertrain, settings)?;
    Ok(n)
}

/// The launch part of [`repair_lower_bound`].
fn repair_launches(corridor: &mut Corridor, powertrain: &Powertrain, settings: &DpSettings) -> crate::Result<usize> {
    // The launch is simulated on a copy whose lower bound does not constrain it (pinned points
    // kept), so that the shift's passes are not cut off by the very bound being repaired.
    let mut relaxed = corridor.clone();
    for k in 0..relaxed.len() {
        if relaxed.v_lo_mps[k] < relaxed.v_hi_mps[k] - V_TOL {
            relaxed.v_lo_mps[k] = relaxed.v_lo_mps[k].min(0.05);
        }
    }
    let solver = DpSolver::new(&relaxed, powertrain, DpSettings { fuel_table_points: 0, parallel: false, ..settings.clone() })?;
    if solver.stages.len() != corridor.len() || solver.stages.iter().zip(&corridor.s_m).any(|(st, s)| (st.s_m - s).abs() > 1e-6) {
        return Ok(0); // the DP's stages are not the corridor's points: nothing to map onto
    }
    // as the per-step repair, a margin independent of the grid, so that every grid solves the
    // same corridor (each stage's grid holds v_lo itself, see `grid_includes_bounds`)
    let margin = REPAIR_MARGIN_MPS;
    let mut n = 0;
    for k in 0..corridor.len().saturating_sub(1) {
        let pinned = corridor.v_lo_mps[k] >= corridor.v_hi_mps[k] - V_TOL && corridor.v_lo_mps[k] > 0.0;
        if !pinned {
            continue;
        }
        let envelope = solver.launch_envelope(k, corridor.v_lo_mps[k]);
        let Some(end) = envelope.iter().map(|&(i, _)| i).max() else { continue };
        // The greedy launch is only a sufficient path: where the DP itself gets through the
        // launch's stretch (a lower gear slipping longer, say) the bound stays as built.
        let stretch: Vec<usize> = (k..=(end + 2).min(corridor.len() - 1)).collect();
        let local = DpSolver::new(&corridor.select(&stretch), powertrain, DpSettings { parallel: false, ..settings.clone() })?;
        if local.solve().status == DpStatus::Solved {
            continue;
        }
        for (i, v) in envelope {
            let lo = (v - margin).max(0.05).min(corridor.v_hi_mps[i]);
            if corridor.v_lo_mps[i] < corridor.v_hi_mps[i] - V_TOL && corridor.v_lo_mps[i] > lo {
                corridor.v_lo_mps[i] = lo;
                n += 1;
            }
        }
    }
    Ok(n)
}

/// The per-step part of [`repair_lower_bound`].
fn repair_steps(corridor: &mut Corridor, powertrain: &Powertrain, settings: &DpSettings) -> crate::Result<usize> {
    let solver = DpSolver::new(corridor, powertrain, DpSettings { fuel_table_points: 0, ..settings.clone() })?;
    let mut n = 0;
    for k in 0..corridor.len().saturating_sub(1) {
        let (v, d, grade) = (corridor.v_lo_mps[k], corridor.s_m[k + 1] - corridor.s_m[k], corridor.grade[k]);
        if corridor.v_lo_mps[k + 1] >= corridor.v_hi_mps[k + 1] - V_TOL {
            continue;
        }
        let reach = (1..=solver.n_gears).filter_map(|g| solver.step_full_torque(g, v, d, grade)).map(|st| st.v_end).fold(f64::NAN, f64::max);
        let reach = reach - REPAIR_MARGIN_MPS;
        if reach.is_finite() && corridor.v_lo_mps[k + 1] > reach {
            corridor.v_lo_mps[k + 1] = reach.min(corridor.v_hi_mps[k + 1]).max(0.05);
            n += 1;
        }
    }
    Ok(n)
}

/// Outcome of [`calibrate_beta`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BetaCalibration {
    /// β found, g/s.
    pub beta_gps: f64,
    /// DP solves used.
    pub iterations: usize,
    /// (trip time − target) / target.
    pub time_error_rel: f64,
    /// True when |time_error_rel| ≤ the tolerance.
    pub converged: bool,
    /// When not converged with a bracket: the relative trip-time errors at the two ends of the
    /// final β bracket [β_lo, β_hi] (slower, faster). A bracket narrower than 1e-9 in ln(1+β)
    /// whose ends are both outside the tolerance is a jump of the DP's trip time (the grid
    /// optimum switches between two trajectories): no β gives the target time.
    pub bracket_errors_rel: Option<(f64, f64)>,
    /// The final bracket [β_lo, β_hi], g/s (None when no bracket was found).
    pub bracket_gps: Option<(f64, f64)>,
}

/// Finds β so that the DP's trip time equals `target_time_s` within `rel_tol` (section 5.4,
/// equal trip time). The trip time of a grid DP falls with β but is piecewise constant (the
/// optimum switches between discrete trajectories), so the search is a safeguarded bracketing
/// method: bracket the root by factors of 4 from `beta_start_gps`, then Illinois regula falsi
/// on x = ln(1 + β), with a bisection step whenever two steps did not halve the bracket (a
/// secant on a step function can stall), until the tolerance is met, the bracket has shrunk to
/// 1e-9 in x (a jump: reported in [`BetaCalibration::bracket_errors_rel`]) or `max_iter` solves
/// are used. Returns the solution closest to the target time.
pub fn calibrate_beta(
    solver: &DpSolver<'_>,
    target_time_s: f64,
    beta_start_gps: f64,
    rel_tol: f64,
    max_iter: usize,
) -> (DpSolution, BetaCalibration) {
    let count = std::cell::Cell::new(0usize);
    let eval = |beta: f64| {
        count.set(count.get() + 1);
        let s = solver.solve_with_beta(beta);
        let err = if s.status == DpStatus::Solved { (s.trip_time_s - target_time_s) / target_time_s } else { f64::NAN };
        (s, err)
    };
    let done = |s: DpSolution, err: f64, iters: usize, bracket: Option<((f64, f64), (f64, f64))>| {
        let converged = err.abs() <= rel_tol;
        let cal = BetaCalibration {
            beta_gps: s.beta_gps,
            iterations: iters,
            time_error_rel: err,
            converged,
            bracket_errors_rel: bracket.filter(|_| !converged).map(|(l, h)| (l.1, h.1)),
            bracket_gps: bracket.map(|(l, h)| (l.0, h.0)),
        };
        (s, cal)
    };
    let b0 = beta_start_gps.max(1e-3);
    let (s0, e0) = eval(b0);
    if !e0.is_finite() || e0.abs() <= rel_tol {
        return done(s0, e0, count.get(), None);
    }
    // Bracket: err(β) is decreasing; err > 0 means too slow → raise β.
    let x = |b: f64| b.ln_1p();
    let bx = |x: f64| x.exp_m1();
    let (mut lo, mut hi);
    let mut best = (s0, e0);
    if e0 > 0.0 {
        lo = (b0, e0);
        let mut b = b0;
        loop {
            b *= 4.0;
            let (s, e) = eval(b);
            if !e.is_finite() {
                return done(best.0, best.1, count.get(), None);
            }
            if e.abs() < best.1.abs() {
                best = (s, e);
            }
            if e.abs() <= rel_tol {
                return done(best.0, best.1, count.get(), None);
            }
            if e < 0.0 {
                hi = (b, e);
                break;
            }
            lo = (b, e);
            if count.get() >= max_iter || b > 1e6 {
                return done(best.0, best.1, count.get(), None);
            }
        }
    } else {
        hi = (b0, e0);
        let mut b = b0;
        loop {
            b /= 4.0;
            let bb = if b < 1e-4 { 0.0 } else { b };
            let (s, e) = eval(bb);
            if !e.is_finite() {
                return done(best.0, best.1, count.get(), None);
            }
            if e.abs() < best.1.abs() {
                best = (s, e);
            }
            if e.abs() <= rel_tol {
                return done(best.0, best.1, count.get(), None);
            }
            if e > 0.0 {
                lo = (bb, e);
                break;
            }
            hi = (bb, e);
            if count.get() >= max_iter || bb == 0.0 {
                return done(best.0, best.1, count.get(), None);
            }
        }
    }
    // Safeguarded Illinois regula falsi on x = ln(1+β): lo is too slow (e > 0), hi too fast.
    let (mut flo, mut fhi) = (lo.1, hi.1);
    let mut side = 0i32;
    let mut width_two_ago = f64::INFINITY;
    let mut width_prev = f64::INFINITY;
    while count.get() < max_iter {
        let (xl, xh) = (x(lo.0), x(hi.0));
        let width = (xh - xl).abs();
        if width < 1e-9 {
            break; // a jump of the trip time inside the bracket
        }
        let mut xm = xl - flo * (xh - xl) / (fhi - flo);
        let bisect = width > 0.5 * width_two_ago;
        if bisect || !xm.is_finite() || xm <= xl.min(xh) || xm >= xl.max(xh) {
            xm = 0.5 * (xl + xh);
        }
        width_two_ago = width_prev;
        width_prev = width;
        let bm = bx(xm);
        let (s, e) = eval(bm);
        if !e.is_finite() {
            break;
        }
        if e.abs() < best.1.abs() {
            best = (s, e);
        }
        if e.abs() <= rel_tol {
            break;
        }
        if e > 0.0 {
            lo = (bm, e);
            flo = e;
            if side == 1 {
                fhi *= 0.5;
            }
            side = 1;
        } else {
            hi = (bm, e);
            fhi = e;
            if side == -1 {
                flo *= 0.5;
            }
            side = -1;
        }
        if bisect {
            // restart the Illinois weights from the true values after a bisection
            flo = lo.1;
            fhi = hi.1;
            side = 0;
        }
    }
    done(best.0, best.1, count.get(), Some((lo, hi)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Vehicle;

    fn pt() -> Powertrain {
        Vehicle::load("thesis-ch5").expect("preset").powertrain.expect("thesis-ch5 has a powertrain")
    }

    /// Corridor on a 10 m grid from (s, lo, hi, grade) breakpoints, linear in between.
    fn corridor(len_m: f64, lo: impl Fn(f64) -> f64, hi: impl Fn(f64) -> f64, grade: impl Fn(f64) -> f64) -> Corridor {
        let n = (len_m / 10.0).round() as usize + 1;
        let s: Vec<f64> = (0..n).map(|i| i as f64 * 10.0).collect();
        Corridor {
            v_ref_mps: s.iter().map(|&x| 0.5 * (lo(x) + hi(x))).collect(),
            v_lo_mps: s.iter().map(|&x| lo(x)).collect(),
            v_hi_mps: s.iter().map(|&x| hi(x)).collect(),
            grade: s.iter().map(|&x| grade(x)).collect(),
            alt_m: vec![0.0; n],
            section: vec![0; n],
            s_m: s,
        }
    }

    fn assert_inside(c: &Corridor, sol: &DpSolution) {
        for p in &sol.trajectory {
            let lo = lerp_at(&c.s_m, &c.v_lo_mps, p.s_m);
            let hi = lerp_at(&c.s_m, &c.v_hi_mps, p.s_m);
            // Between stages the corridor is linear in s while the grid bounds are rounded to ∆v.
            assert!(p.v_mps >= lo - 1e-6 && p.v_mps <= hi + 1e-6, "left corridor at s = {} m: v = {} not in [{lo}, {hi}]", p.s_m, p.v_mps);
        }
    }

    #[test]
    fn settings_are_validated() {
        let p = pt();
        let c = corridor(100.0, |_| 10.0, |_| 12.0, |_| 0.0);
        for bad in [
            DpSettings { ds_m: -1.0, ..Default::default() },
            DpSettings { dv_mps: 0.0, ..Default::default() },
            DpSettings { beta_gps: f64::NAN, ..Default::default() },
            DpSettings { max_gear_step: 0, ..Default::default() },
        ] {
            assert!(DpSolver::new(&c, &p, bad).is_err());
        }
        let empty = corridor(100.0, |s| if s > 40.0 { 13.0 } else { 10.0 }, |_| 12.0, |_| 0.0);
        let err = DpSolver::new(&empty, &p, DpSettings::default()).unwrap_err().to_string();
        assert!(err.contains("empty at s = 50"), "{err}");
        let one = Corridor { s_m: vec![0.0], v_lo_mps: vec![1.0], v_hi_mps: vec![2.0], grade: vec![0.0], ..Default::default() };
        assert!(DpSolver::new(&one, &p, DpSettings::default()).is_err());
    }

    #[test]
    fn grid_is_restricted_to_the_corridor() {
        let p = pt();
        let c = corridor(30.0, |_| 2.7778, |s| if s < 5.0 || s > 25.0 { 2.7778 } else { 3.33 }, |_| 0.0);
        let solver = DpSolver::new(&c, &p, DpSettings::default()).unwrap();
        let grid = solver.grid();
        assert_eq!(grid.len(), 4);
        // A pinned stop speed that is no multiple of ∆v is a single grid point.
        assert_eq!(grid[0].1, vec![2.7778]);
        // The bounds themselves, and the multiples of ∆v between them.
        let speeds: Vec<f64> = grid[1].1.iter().map(|v| (v * 1e4).round() / 1e4).collect();
        assert_eq!(speeds, vec![2.7778, 2.8, 2.9, 3.0, 3.1, 3.2, 3.3, 3.33]);
        // Without the bounds (session 2's grid): the multiples only.
        let old = DpSolver::new(&c, &p, DpSettings { grid_includes_bounds: false, ..Default::default() }).unwrap().grid();
        let speeds: Vec<f64> = old[1].1.iter().map(|v| (v * 10.0).round() / 10.0).collect();
        assert_eq!(speeds, vec![2.8, 2.9, 3.0, 3.1, 3.2, 3.3]);
        // A multiple closer than ∆v/100 to a bound gives way to the bound.
        let r4 = |v: Vec<f64>| v.iter().map(|x| (x * 1e4).round() / 1e4).collect::<Vec<f64>>();
        assert_eq!(r4(stage_speeds(2.7995, 3.0, 0.1, true)), vec![2.7995, 2.9, 3.0]);
        assert_eq!(stage_speeds(2.81, 2.85, 0.1, true), vec![2.81, 2.85]);
        assert_eq!(stage_speeds(2.81, 2.85, 0.1, false), vec![2.83]);
    }

    /// Constant cruise on a flat road in a corridor pinned to one speed: the DP cost is the
    /// closed form Σ (ṁ_f(ω, T_fw) + β) ∆s / v of the best gear.
    #[test]
    fn constant_cruise_matches_closed_form() {
        let p = pt();
        let v = 20.0;
        let beta = 0.7;
        let c = corridor(500.0, |_| v, |_| v, |_| 0.0);
        let settings = DpSettings { beta_gps: beta, fuel_table_points: 0, ..Default::default() };
        let sol = DpSolver::new(&c, &p, settings).unwrap().solve();
        assert_eq!(sol.status, DpStatus::Solved);
        let f_env = p.env_force_n(v, 0.0);
        let best = (1..=p.n_gears())
            .filter(|&g| p.gear_feasible(g, v))
            .filter_map(|g| {
                let w = p.engine_speed_radps(g, v);
                let t_fw = p.flywheel_torque_for_wheel_nm(g, w, -f_env * p.wheel_radius_m());
                if t_fw > p.max_flywheel_torque_nm(w) {
                    return None;
                }
                p.fuel_rate_gps(w, t_fw)
            })
            .fold(f64::MAX, f64::min);
        let want = (best + beta) * 500.0 / v;
        assert!((sol.dp_cost - want).abs() < 1e-9 * want, "dp {} closed form {want}", sol.dp_cost);
        assert!((sol.forward_cost() - want).abs() < 1e-9 * want);
        assert!((sol.trip_time_s - 25.0).abs() < 1e-9);
        assert_eq!(sol.gear_changes(), 0);
    }

    /// Same-gear transitions only: the DP equals an exhaustive search over every speed sequence
    /// on the same grid and every (constant) gear.
    #[test]
    fn matches_exhaustive_search_same_gear() {
        let p = pt();
        let c = corridor(50.0, |s| 8.0 + 0.01 * s, |s| 10.0 + 0.01 * s, |s| if s < 25.0 { 0.02 } else { -0.01 });
        let settings = DpSettings {
            dv_mps: 0.5,
            beta_gps: 1.5,
            allow_gear_coasting: false,
            allow_gear_change: false,
            allow_neutral: false,
            fuel_table_points: 0,
            ..Default::default()
        };
        let solver = DpSolver::new(&c, &p, settings.clone()).unwrap();
        let sol = solver.solve();
        let grid = solver.grid();
        // Independent transition cost (5.14, 5.18, 5.21).
        let step_cost = |g: usize, k: usize, v: f64, vn: f64| -> Option<f64> {
            if !p.gear_feasible(g, v) || !p.gear_feasible(g, vn) {
                return None;
            }
            let grade = c.grade[k];
            // operating point and F_env at the step's mean speed (see `drive_to`)
            let vm = 0.5 * (v + vn);
            let w = p.engine_speed_radps(g, vm);
            let f = p.mass_kg() * p.mass_factor(g) * (vn * vn - v * v) / 20.0 - p.env_force_n(vm, grade);
            let t_d = p.drag_torque_nm(w);
            let f_coast = p.wheel_torque_nm(g, w, -t_d) / p.wheel_radius_m();
            let t = 20.0 / (v + vn);
            if f < f_coast {
                return (f_coast - f <= p.max_brake_force_n()).then_some(settings.beta_gps * t);
            }
            let t_fw = p.flywheel_torque_for_wheel_nm(g, w, f * p.wheel_radius_m());
            if t_fw > p.max_flywheel_torque_nm(w) + 1e-9 {
                return None;
            }
            Some((p.fuel_rate_gps(w, t_fw)? + settings.beta_gps) * t)
        };
        let mut best = f64::MAX;
        let n_st = grid.len();
        for g in 1..=p.n_gears() {
            // odometer over speed indices
            let mut idx = vec![0usize; n_st];
            'outer: loop {
                let mut cost = 0.0;
                let mut ok = true;
                for k in 0..n_st - 1 {
                    match step_cost(g, k, grid[k].1[idx[k]], grid[k + 1].1[idx[k + 1]]) {
                        Some(c) => cost += c,
                        None => {
                            ok = false;
                            break;
                        }
                    }
                }
                if ok {
                    best = best.min(cost);
                }
                for k in 0..n_st {
                    idx[k] += 1;
                    if idx[k] < grid[k].1.len() {
                        continue 'outer;
                    }
                    idx[k] = 0;
                }
                break;
            }
        }
        assert!(best < f64::MAX);
        assert!((sol.dp_cost - best).abs() < 1e-9 * best, "dp {} exhaustive {best}", sol.dp_cost);
        assert!((sol.forward_cost() - best).abs() < 1e-9 * best);
        assert_inside(&c, &sol);
    }

    /// A lower bound that asks for more acceleration than the engine has: a status naming
    /// where, not a panic.
    #[test]
    fn infeasible_corridor_reports_where() {
        let p = pt();
        let c = corridor(400.0, |s| if s < 200.0 { 5.0 } else { 22.0 }, |s| if s < 190.0 { 6.0 } else { 23.0 }, |_| 0.0);
        let sol = DpSolver::new(&c, &p, DpSettings::default()).unwrap().solve();
        match sol.status {
            DpStatus::Infeasible { at_s_m } => assert!((180.0..=200.0).contains(&at_s_m), "at {at_s_m}"),
            s => panic!("expected infeasible, got {s:?}"),
        }
        assert!(sol.trajectory.is_empty());
        assert!(sol.dp_cost.is_finite());
    }

    fn hilly(len: f64) -> Corridor {
        corridor(
            len,
            |s| if s < 600.0 { 15.0 } else { 17.0 },
            |s| if s < 600.0 { 17.5 } else { 19.5 },
            |s| 0.03 * (s / 250.0 * std::f64::consts::PI).sin(),
        )
    }

    /// With every transition type, the forward pass (stored controls, 5.3.6) reproduces the
    /// DP's own cost and never leaves the corridor.
    #[test]
    fn forward_pass_matches_dp_cost_and_stays_inside() {
        let p = pt();
        for neutral in [false, true] {
            let c = hilly(1500.0);
            let settings = DpSettings { allow_neutral: neutral, beta_gps: 2.0, ..Default::default() };
            let sol = DpSolver::new(&c, &p, settings).unwrap().solve();
            assert_eq!(sol.status, DpStatus::Solved);
            let rel = (sol.forward_cost() - sol.dp_cost).abs() / sol.dp_cost;
            assert!(rel < 0.005, "neutral {neutral}: forward {} dp {} ({rel})", sol.forward_cost(), sol.dp_cost);
            assert_inside(&c, &sol);
            // times and fuel are monotone, positions increase
            for w in sol.trajectory.windows(2) {
                assert!(w[1].s_m > w[0].s_m - 1e-9 && w[1].t_s > w[0].t_s && w[1].fuel_g >= w[0].fuel_g - 1e-12);
            }
            if neutral {
                assert!(sol.distance_share(Mode::CoastNeutral) > 0.0, "downhill stretches invite neutral coasting");
            } else {
                assert_eq!(sol.distance_share(Mode::CoastNeutral), 0.0);
            }
        }
    }

    /// Neutral coasting can only help: the optimum with it is never worse.
    #[test]
    fn neutral_never_costs_more() {
        let p = pt();
        let c = hilly(1200.0);
        let a = DpSolver::new(&c, &p, DpSettings { allow_neutral: false, ..Default::default() }).unwrap().solve();
        let b = DpSolver::new(&c, &p, DpSettings { allow_neutral: true, ..Default::default() }).unwrap().solve();
        assert!(b.dp_cost <= a.dp_cost + 1e-9, "{} > {}", b.dp_cost, a.dp_cost);
    }

    /// The pre-sampled fuel table changes the optimum by far less than the grid does.
    #[test]
    fn fuel_table_agrees_with_the_map() {
        let p = pt();
        let c = hilly(1000.0);
        let exact = DpSolver::new(&c, &p, DpSettings { allow_neutral: true, fuel_table_points: 0, ..Default::default() }).unwrap().solve();
        let table = DpSolver::new(&c, &p, DpSettings { allow_neutral: true, ..Default::default() }).unwrap().solve();
        let rel = (exact.dp_cost - table.dp_cost).abs() / exact.dp_cost;
        assert!(rel < 1e-3, "exact {} table {} ({rel})", exact.dp_cost, table.dp_cost);
    }

    #[test]
    fn parallel_equals_sequential() {
        let p = pt();
        let c = hilly(800.0);
        let s1 = DpSettings { allow_neutral: true, ..Default::default() };
        let s2 = DpSettings { parallel: false, ..s1.clone() };
        let a = DpSolver::new(&c, &p, s1).unwrap().solve();
        let b = DpSolver::new(&c, &p, s2).unwrap().solve();
        assert_eq!(a.dp_cost, b.dp_cost);
        assert_eq!(a.trajectory, b.trajectory);
    }

    /// Grid convergence on the first 3.3 km of Urban Delivery (benchmark corridor, four
    /// 10 km/h stops with launches, where session 2's launch model created energy in
    /// proportion to ∆s): halving ∆v and ∆s moves fuel and trip time < 0.5 % at a fixed β.
    /// Measured with the session 2 solver: 1144.5 g vs 1159.8 g (1.3 %, the finer grid dearer,
    /// cost 1508.3 vs 1522.8), so this fails on that defect; now 1160.1 vs 1157.9 g.
    #[test]
    fn grid_convergence_urban_delivery_stretch() {
        let p = pt();
        let c = urban_delivery_corridor(1.0, 0.1, 0.0, 3300.0);
        let base = DpSettings::default();
        let fine = DpSettings { ds_m: 5.0, dv_mps: 0.05, ..base.clone() };
        let a = DpSolver::new(&c, &p, base).unwrap().solve();
        let b = DpSolver::new(&c, &p, fine).unwrap().solve();
        assert_eq!((&a.status, &b.status), (&DpStatus::Solved, &DpStatus::Solved));
        let df = (a.fuel_g - b.fuel_g).abs() / b.fuel_g;
        let dt = (a.trip_time_s - b.trip_time_s).abs() / b.trip_time_s;
        assert!(df < 0.005 && dt < 0.005, "fuel {} vs {} ({df}), time {} vs {} ({dt})", a.fuel_g, b.fuel_g, a.trip_time_s, b.trip_time_s);
        // a finer grid holds (almost) every trajectory of the coarse one: never clearly dearer
        assert!(b.dp_cost <= a.dp_cost * (1.0 + 1e-3), "fine {} coarse {}", b.dp_cost, a.dp_cost);
    }

    /// Grid convergence on a short stretch: halving ∆v and ∆s moves fuel and time < 0.5 %.
    #[test]
    fn grid_convergence_short_stretch() {
        let p = pt();
        let c = hilly(1000.0);
        let base = DpSettings { allow_neutral: true, beta_gps: 2.0, ..Default::default() };
        let fine = DpSettings { ds_m: 5.0, dv_mps: 0.05, ..base.clone() };
        let a = DpSolver::new(&c, &p, base).unwrap().solve();
        let b = DpSolver::new(&c, &p, fine).unwrap().solve();
        let df = (a.fuel_g - b.fuel_g).abs() / b.fuel_g;
        let dt = (a.trip_time_s - b.trip_time_s).abs() / b.trip_time_s;
        assert!(df < 0.005 && dt < 0.005, "fuel {} vs {} ({df}), time {} vs {} ({dt})", a.fuel_g, b.fuel_g, a.trip_time_s, b.trip_time_s);
    }

    #[test]
    fn beta_calibration_hits_target_time() {
        let p = pt();
        let c = hilly(1500.0);
        let solver = DpSolver::new(&c, &p, DpSettings { allow_neutral: true, ..Default::default() }).unwrap();
        let slow = solver.solve_with_beta(0.0).trip_time_s;
        let fast = solver.solve_with_beta(50.0).trip_time_s;
        assert!(fast < slow);
        // A target the DP attains exactly (its trip time is piecewise constant in β, so an
        // arbitrary time between `slow` and `fast` may sit in a jump; that case is reported, see
        // `beta_calibration_reports_a_jump`).
        let target = solver.solve_with_beta(6.0).trip_time_s;
        assert!(target < slow && target > fast);
        let (sol, cal) = calibrate_beta(&solver, target, 1.0, 1e-3, 40);
        assert!(cal.converged, "{cal:?}");
        assert!((sol.trip_time_s - target).abs() <= 1e-3 * target);
        assert_eq!(cal.beta_gps, sol.beta_gps);
    }

    /// A target between two trip times the DP can produce (midway across a jump of its
    /// piecewise-constant time(β)) cannot be met: the search must say so with a bracket
    /// narrowed onto the jump, never claim convergence.
    #[test]
    fn beta_calibration_reports_a_jump() {
        let p = pt();
        let c = hilly(1500.0);
        let solver = DpSolver::new(&c, &p, DpSettings { allow_neutral: true, ..Default::default() }).unwrap();
        let (t1, t2) = (solver.solve_with_beta(1.0).trip_time_s, solver.solve_with_beta(1.0 + 1e-7).trip_time_s);
        // find a jump by bisection between β = 0 and 50 on the time
        let (mut lo, mut hi) = (0.0f64, 50.0f64);
        let (tl, th) = (solver.solve_with_beta(lo).trip_time_s, solver.solve_with_beta(hi).trip_time_s);
        let mid_t = 0.5 * (tl + th);
        for _ in 0..60 {
            let m = 0.5 * (lo + hi);
            if solver.solve_with_beta(m).trip_time_s > mid_t { lo = m } else { hi = m }
            if hi - lo < 1e-9 { break; }
        }
        let (ta, tb) = (solver.solve_with_beta(lo).trip_time_s, solver.solve_with_beta(hi).trip_time_s);
        let _ = (t1, t2);
        let target = 0.5 * (ta + tb);
        let tol = 0.25 * (ta - tb) / target;
        if tol <= 1e-12 {
            return; // no jump found (time continuous to 1e-9 in β): nothing to test
        }
        let (_, cal) = calibrate_beta(&solver, target, 1.0, tol, 80);
        assert!(!cal.converged, "{cal:?}");
        let (el, eh) = cal.bracket_errors_rel.expect("a bracket onto the jump");
        assert!(el > tol && eh < -tol, "{cal:?}");
    }

    /// The chapter 5 corridor of the whole VECTO Urban Delivery cycle, cut to [s0, s1].
    fn urban_delivery_corridor(dv_kmh: f64, nsigma: f64, s0: f64, s1: f64) -> Corridor {
        cycle_corridor("UrbanDelivery", dv_kmh, nsigma, s0, s1)
    }

    /// The study's chapter 5 corridor of a committed VECTO cycle, cut to [s0, s1].
    fn cycle_corridor(name: &str, dv_kmh: f64, nsigma: f64, s0: f64, s1: f64) -> Corridor {
        use crate::corridor::{CorridorSettings, build_corridor};
        use crate::cycle::ReferenceCycle;
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let vehicle = Vehicle::load("thesis-ch5").unwrap();
        let cycle = ReferenceCycle::from_vdri_file(&root.join(format!("sample-data/cycles/vecto/{name}.vdri"))).unwrap();
        // as the study: the lower bound lowered where full power cannot follow it
        let cs = CorridorSettings { repair_lower_bound: true, ..CorridorSettings::chapter5(dv_kmh, nsigma).unwrap() };
        let mut c = build_corridor(&cycle, &crate::stats::sample_decel_table(), &vehicle.force, &cs).unwrap().corridor;
        repair_lower_bound(&mut c, vehicle.powertrain.as_ref().unwrap(), &DpSettings::default()).unwrap();
        let keep: Vec<usize> = (0..c.len()).filter(|&i| c.s_m[i] >= s0 - 1e-9 && c.s_m[i] <= s1 + 1e-9).collect();
        c.select(&keep)
    }

    /// The forward pass re-checks a gear change it looks up at a grid neighbour: on VECTO
    /// Regional Delivery at (4, 1, neutral) the 13 → 14 upshift stored for 18.5 m/s at 7640 m,
    /// started from the actual 18.46 m/s, ends 1.6 m before the next stage below its grid, where
    /// no transition reaches it (it was reported "infeasible at 7658 m").
    #[test]
    fn forward_pass_rechecks_a_looked_up_gear_change() {
        let c = cycle_corridor("RegionalDelivery", 4.0, 1.0, 0.0, 8_000.0);
        let p = pt();
        let sol = DpSolver::new(&c, &p, DpSettings { allow_neutral: true, ..Default::default() }).unwrap().solve();
        assert_eq!(sol.status, DpStatus::Solved);
        assert_inside(&c, &sol);
    }

    /// A launch the per-step repair passes but the gearbox cannot follow: VECTO Construction
    /// stops at 9236 m on a −5.4 % grade and the 60 %-power rise of the benchmark corridor
    /// asks 64 km/h soon after; every gear that pulls from 10 km/h runs out of engine speed
    /// first, and the 1 s gear changes cost the rest. Without the launch repair the benchmark
    /// is infeasible at the stop; with it, it solves inside the (repaired) corridor, lowered
    /// only after the stop. (In session 2 the stop at 13 119 m failed the same way; the grid
    /// that holds the bounds now passes that one.)
    #[test]
    fn launch_repair_makes_a_downhill_restart_feasible() {
        use crate::corridor::{CorridorSettings, build_corridor};
        use crate::cycle::ReferenceCycle;
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let vehicle = Vehicle::load("thesis-ch5").unwrap();
        let p = vehicle.powertrain.as_ref().unwrap();
        let cycle = ReferenceCycle::from_vdri_file(&root.join("sample-data/cycles/vecto/Construction.vdri")).unwrap();
        let cs = CorridorSettings { repair_lower_bound: true, ..CorridorSettings::chapter5(1.0, 0.1).unwrap() };
        let full = build_corridor(&cycle, &crate::stats::sample_decel_table(), &vehicle.force, &cs).unwrap().corridor;
        let keep: Vec<usize> = (0..full.len()).filter(|&i| (9_100.0..=9_500.0).contains(&full.s_m[i])).collect();
        let st = DpSettings::default();
        let mut steps_only = full.select(&keep);
        repair_steps(&mut steps_only, p, &st).unwrap();
        let sol = DpSolver::new(&steps_only, p, st.clone()).unwrap().solve();
        assert!(matches!(sol.status, DpStatus::Infeasible { at_s_m } if (at_s_m - 9_240.0).abs() < 1.0), "{:?}", sol.status);
        let mut repaired = full.select(&keep);
        let n = repair_lower_bound(&mut repaired, p, &st).unwrap();
        assert!(n >= 1);
        let sol = DpSolver::new(&repaired, p, st.clone()).unwrap().solve();
        assert_eq!(sol.status, DpStatus::Solved);
        assert_inside(&repaired, &sol);
        // Lowered only just after the stop, and by less than the speed a 1 s roll with open
        // clutch can lose against a launch at full torque (≈ 1 m/s at ≈ 1 m/s²).
        for i in 0..repaired.len() {
            let lowered = steps_only.v_lo_mps[i] - repaired.v_lo_mps[i];
            assert!(lowered >= 0.0);
            if lowered > 0.0 {
                assert!((9_240.0..=9_400.0).contains(&repaired.s_m[i]) && lowered < 1.0, "lowered {lowered} m/s at {} m", repaired.s_m[i]);
            }
        }
        assert!((0..repaired.len()).any(|i| repaired.v_lo_mps[i] < steps_only.v_lo_mps[i]));
    }

    /// The launch model: the chapter 5 corridor from the 10 km/h start of Urban Delivery asks
    /// for ≈ 21 km/h ten metres later, which no gear of the 800–2100 rpm `thesis-ch5` preset
    /// spans with a closed clutch (the README's "infeasible at 1780 m"); with the slipping
    /// clutch it solves, launches with slip and never leaves the corridor.
    #[test]
    fn launch_model_makes_the_ten_kmh_start_feasible() {
        let p = pt();
        let c = urban_delivery_corridor(1.0, 0.1, 0.0, 600.0);
        let without = DpSolver::new(&c, &p, DpSettings { clutch_slip: false, ..Default::default() }).unwrap().solve();
        assert!(matches!(without.status, DpStatus::Infeasible { .. }), "{:?}", without.status);
        let with = DpSolver::new(&c, &p, DpSettings::default()).unwrap().solve();
        assert_eq!(with.status, DpStatus::Solved);
        assert!(with.distance_share(Mode::Launch) > 0.0, "the start needs the slipping clutch");
        assert_inside(&c, &with);
        // while slipping the engine runs at ω_min and the gearbox input at ≥ ω_idle
        for p_ in with.trajectory.iter().filter(|q| q.mode == Mode::Launch) {
            assert!((p_.engine_speed_radps - p.min_speed_radps()).abs() < 1e-9);
            let w_in = p.engine_speed_radps(p_.gear as usize, p_.v_mps);
            assert!(w_in < p.min_speed_radps() && (w_in >= p.idle_speed_radps() * (1.0 - 1e-9) || p_.gear == 1));
            assert!(p_.flywheel_torque_nm >= 0.0);
        }
        let rel = (with.forward_cost() - with.dp_cost).abs() / with.dp_cost;
        assert!(rel < 0.005, "forward {} dp {}", with.forward_cost(), with.dp_cost);
    }

    /// The forward simulator replaying the DP's stored controls (`sim::replay`, same
    /// open-clutch gear change) reproduces the DP's fuel and trip time within 0.5 % on real
    /// Urban Delivery stretches with stops, with and without neutral, and the DP trajectory
    /// never leaves its corridor.
    #[test]
    fn forward_simulator_replay_matches_dp_fuel_on_urban_delivery() {
        replay_check(&[(1.0, 0.1, false, 0.0, 3300.0), (4.0, 1.0, true, 0.0, 3300.0), (4.0, 1.0, false, 9000.0, 12000.0)]);
    }

    fn replay_check(cases: &[(f64, f64, bool, f64, f64)]) {
        let vehicle = Vehicle::load("thesis-ch5").unwrap();
        let p = vehicle.powertrain.clone().unwrap();
        for &(dv, ns, neutral, s0, s1) in cases {
            let c = urban_delivery_corridor(dv, ns, s0, s1);
            let sol = DpSolver::new(&c, &p, DpSettings { allow_neutral: neutral, ..Default::default() }).unwrap().solve();
            assert_eq!(sol.status, DpStatus::Solved, "{dv} {ns} {neutral} {s0}..{s1}");
            assert_inside(&c, &sol);
            let (plan, controls) = sol.replay_plan();
            let r = crate::sim::replay(&vehicle, &plan, &controls, &crate::sim::SimSettings::default()).unwrap();
            assert_eq!(r.status, crate::sim::SimStatus::Completed);
            let df = (r.totals.fuel_g - sol.fuel_g).abs() / sol.fuel_g;
            let dt = (r.totals.time_s - sol.trip_time_s).abs() / sol.trip_time_s;
            eprintln!("{dv} {ns} {neutral} {s0}..{s1}: dp fuel {:.2} g sim {:.2} g ({:.3} %), time {:.2} / {:.2} s, shifts {} / {}", sol.fuel_g, r.totals.fuel_g, 100.0 * df, sol.trip_time_s, r.totals.time_s, sol.gear_changes(), r.totals.n_gear_changes);
            assert!(df < 0.005, "{dv} {ns} {neutral}: sim fuel {} vs dp {} ({df})", r.totals.fuel_g, sol.fuel_g);
            assert!(dt < 0.005, "{dv} {ns} {neutral}: sim time {} vs dp {} ({dt})", r.totals.time_s, sol.trip_time_s);
            assert!(r.totals.n_gear_changes >= sol.gear_changes(), "every DP gear change is replayed");
            assert!(r.totals.energy_j.relative_residual() < 1e-9);
        }
    }

    /// Grid convergence on the whole Urban Delivery cycle, every table 5.2 corridor (long:
    /// `cargo test --release -p corridor-optimizer grid_convergence -- --ignored --nocapture`):
    /// halving ∆v and ∆s at a fixed β = 1 g/s moves the fuel < 0.5 %; prints the figures quoted
    /// in the README.
    #[test]
    #[ignore]
    fn grid_convergence_urban_delivery() {
        let p = pt();
        let mut worst: f64 = 0.0;
        for (dv, ns, neutral) in [(1.0, 0.1, false), (2.0, 1.0, false), (4.0, 1.0, false), (2.0, 1.0, true), (4.0, 1.0, true)] {
            let c = urban_delivery_corridor(dv, ns, 0.0, 1e9);
            let base = DpSettings { allow_neutral: neutral, ..Default::default() };
            let fine = DpSettings { ds_m: 5.0, dv_mps: 0.05, ..base.clone() };
            let a = DpSolver::new(&c, &p, base).unwrap().solve();
            let b = DpSolver::new(&c, &p, fine).unwrap().solve();
            eprintln!(
                "grid {dv} {ns} {neutral}: 10 m/0.1 m/s {:?} {:.1} g {:.1} s ({:.1} s solve); 5 m/0.05 m/s {:?} {:.1} g {:.1} s ({:.1} s solve): fuel {:+.3} % time {:+.3} %",
                a.status, a.fuel_g, a.trip_time_s, a.solve_time_s, b.status, b.fuel_g, b.trip_time_s, b.solve_time_s,
                100.0 * (a.fuel_g / b.fuel_g - 1.0), 100.0 * (a.trip_time_s / b.trip_time_s - 1.0)
            );
            assert_eq!((&a.status, &b.status), (&DpStatus::Solved, &DpStatus::Solved), "{dv} {ns} {neutral}");
            worst = worst.max((a.fuel_g / b.fuel_g - 1.0).abs());
        }
        assert!(worst < 0.005, "largest fuel change {:.3} %", 100.0 * worst);
    }

    /// The table 5.2 study on the full Urban Delivery cycle (long: run with `--ignored
    /// --nocapture`); prints the savings table quoted in the README and asserts the thesis's
    /// pattern: every scenario solved within 0.1 % of the benchmark's trip time, savings growing
    /// with v∆, neutral saving more than not at the same width.
    #[test]
    #[ignore]
    fn study_urban_delivery_table_5_2() {
        use crate::corridor::{CorridorSettings, build_corridor};
        use crate::cycle::ReferenceCycle;
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let table = crate::stats::sample_decel_table();
        let vehicle = Vehicle::load("thesis-ch5").unwrap();
        let p = vehicle.powertrain.clone().unwrap();
        let cycle = ReferenceCycle::from_vdri_file(&root.join("sample-data/cycles/vecto/UrbanDelivery.vdri")).unwrap();
        let scen = [(1.0, 0.1, false), (2.0, 1.0, false), (4.0, 1.0, false), (2.0, 1.0, true), (4.0, 1.0, true)];
        let mut bench: Option<DpSolution> = None;
        let mut savings = Vec::new();
        let t_all = std::time::Instant::now();
        for (dv, ns, neutral) in scen {
            // DP_STOP_KMH overrides the chapter 5 stop speed of 10 km/h (see README: with the
            // thesis-ch5 preset's 2100 rpm limit no gear spans the 10 km/h starts and stops).
            let stop = std::env::var("DP_STOP_KMH").ok().and_then(|v| v.parse().ok()).unwrap_or(10.0);
            let cs = CorridorSettings { stop_speed_kmh: stop, repair_lower_bound: true, ..CorridorSettings::chapter5(dv, ns).unwrap() };
            let mut c = build_corridor(&cycle, &table, &vehicle.force, &cs).unwrap().corridor;
            let nrep = repair_lower_bound(&mut c, &p, &DpSettings::default()).unwrap();
            eprintln!("  lower bound repaired at {nrep} points");
            let solver = DpSolver::new(&c, &p, DpSettings { allow_neutral: neutral, ..Default::default() }).unwrap();
            let t0 = std::time::Instant::now();
            let (sol, cal) = match &bench {
                None => (solver.solve(), None),
                Some(b) => {
                    let (s, c) = calibrate_beta(&solver, b.trip_time_s, 1.0, 1e-3, 40);
                    (s, Some(c))
                }
            };
            let el = t0.elapsed().as_secs_f64();
            if let DpStatus::Infeasible { at_s_m } = sol.status {
                for i in 0..c.len() {
                    if (c.s_m[i] - at_s_m).abs() <= 40.0 || i < 3 {
                        eprintln!("  s {} ref {:.3} lo {:.3} hi {:.3} grade {:.4}", c.s_m[i], c.v_ref_mps[i], c.v_lo_mps[i], c.v_hi_mps[i], c.grade[i]);
                    }
                }
            }
            let sav = bench.as_ref().map_or(0.0, |b| 100.0 * (1.0 - sol.fuel_g / b.fuel_g));
            if sol.status == DpStatus::Solved {
                let (plan, controls) = sol.replay_plan();
                let r = crate::sim::replay(&vehicle, &plan, &controls, &crate::sim::SimSettings::default()).unwrap();
                let l100 = sol.fuel_g / 1000.0 / p.fuel_density_kg_per_l / (sol.distance_m / 1e5);
                eprintln!(
                    "  l/100km {l100:.2}; replay fuel {:.1} g ({:+.3} %) time {:.1} s; calibration {:?}",
                    r.totals.fuel_g,
                    100.0 * (r.totals.fuel_g / sol.fuel_g - 1.0),
                    r.totals.time_s,
                    cal
                );
            }
            eprintln!(
                "dv {dv} ns {ns} neutral {neutral}: {:?} fuel {:.1} g time {:.1} s beta {:.3} iters {} terr {:.4} % savings {:.2} % neutral {:.3} gearcoast {:.3} shifts {} dp {:.1} fwd {:.1} reopt {} states {} first solve {:.2} s total {el:.1} s",
                sol.status, sol.fuel_g, sol.trip_time_s, sol.beta_gps, cal.as_ref().map_or(1, |c| c.iterations), 100.0 * cal.as_ref().map_or(0.0, |c| c.time_error_rel), sav,
                sol.distance_share(Mode::CoastNeutral), sol.distance_share(Mode::CoastGear), sol.gear_changes(), sol.dp_cost, sol.forward_cost(), sol.n_reoptimised, sol.n_states, sol.solve_time_s
            );
            assert_eq!(sol.status, DpStatus::Solved, "({dv}, {ns}, {neutral})");
            if let Some(b) = &bench {
                assert!((sol.trip_time_s / b.trip_time_s - 1.0).abs() <= 1e-3, "({dv}, {ns}, {neutral}) time {} vs {}", sol.trip_time_s, b.trip_time_s);
            }
            savings.push(sav);
            if bench.is_none() {
                bench = Some(sol);
            }
        }
        eprintln!("study {:.1} s", t_all.elapsed().as_secs_f64());
        // (1,0.1,no) (2,1,no) (4,1,no) (2,1,yes) (4,1,yes)
        assert!(savings[1] > 0.0 && savings[2] > savings[1] && savings[4] > savings[3], "{savings:?}");
        assert!(savings[3] > savings[1] && savings[4] > savings[2], "neutral saves more: {savings:?}");
    }
}



