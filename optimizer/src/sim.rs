//! Forward simulation of a truck over distance with a closed energy balance, and the reference
//! driver that follows a reference cycle like a normal truck (issue 3, point 5).
//!
//! Where it sits: a [`SpeedPlan`] (from DP, the heuristic, or [`reference_plan`] built from a
//! [`ReferenceCycle`]) + a [`Vehicle`] → [`simulate`] → [`SimResult`] (totals and a trajectory);
//! `corridor simulate` writes them as `summary.json` and `trajectory.parquet`.
//!
//! # Dynamics (thesis 4.1, 5.1)
//!
//! Distance is the independent variable. Each step [s_k, s_k+1] holds its controls constant
//! (gear, flywheel torque T_fw or tractive force F_t, brake force F_b) and evaluates
//! speed-dependent terms (air drag, engine speed, loss planes, fuel flow) at the step's mean
//! speed (one predictor-corrector pass). The kinetic energy is updated by the work of every
//! force over the step, E_k+1 = E_k + Σ W, and the time of the step is Δt = 2Δs/(v_k + v_k+1)
//! (5.18). In gear the engine turns by Δθ = Δs γ_g γ_fd / r_w over the step whatever the speed,
//! so the flywheel work is exactly T_fw Δθ, the gearbox loss T_gb Δθ and the axle loss
//! T_ax Δs γ_fd / r_w; the wheel work is their difference. Because every term is booked with the
//! same numbers that move the state, the balance closes by construction, to rounding:
//!
//! traction = air + rolling + grade + braking + engine_drag + gearbox + axle + gear_change
//!            + clutch + Δkinetic
//!
//! with kinetic energy E = ½ (m + I_w / r_w²) v² + ½ I_e ω_e² (vehicle, wheels and engine
//! flywheel: in a gear with the clutch closed this is ½ m c_m v² of 5.1–5.2), and `grade` the
//! work against gravity m g sin α Δs, i.e. the change of potential energy.
//!
//! - `traction`: positive flywheel work of the engine, including raising the engine speed at
//!   a downshift or when engaging a gear (5.13; the fuel of that is I_e Δω²/2 / (e_ideal γ_c)).
//! - `engine_drag`: work absorbed by the unfuelled engine when the vehicle drives it (5.9).
//! - `gear_change`: rotational energy of the engine lost when a shift lowers its speed
//!   (upshift, declutch to idle).
//! - `clutch`: slip loss of the launching clutch (below the speed where gear 1 reaches ω_min
//!   the engine runs at ω_min and the clutch slips).
//! - `idle` (outside the mechanical balance): chemical energy of the fuel burnt idling — at
//!   standstill, stop times and in neutral (5.8). `fuel` is the chemical energy of all fuel,
//!   `combustion` = fuel − traction − idle is the engine's conversion loss.
//!
//! # Gear changes
//!
//! Engaging a gear while moving takes τ_g (5.1.5): from the first node after the decision the
//! new gear is engaged with no fuel (T_fw = −T_d(ω), coasting with gear, brakes if the plan
//! asks for less speed) until τ_g has elapsed (at the first node after). The engine speed jumps
//! to the new gear's speed at the decision node (5.13 cost). Declutching to neutral is
//! instantaneous; engaging gear 1 from standstill has no shift phase. [`replay`] instead
//! replays the DP's open-clutch gear change (5.1.5, 5.24; [`StepControl::OpenClutch`]): τ_g of
//! rolling with zero flywheel torque, the engine held at its speed (fuel ṁ_f(ω_1, 0) for a
//! downshift or from neutral, none for an upshift), then the clutch closes (5.13).
//!
//! # Reference driver ([`reference_plan`], [`GearRule`])
//!
//! The target speed is the reference cycle's speed, lowered before every drop and stop by a
//! constant-deceleration envelope v² = v_next² + 2 dµ Δs at the rate of [`DecelRule`] (a
//! `DecelTable` looked up at (start, end) speed bins, or a constant). The simulator follows
//! the target: if the target is above reach it drives at full torque (full power), if it needs
//! less than the fuel-cut engine drag it brakes. Stops: the vehicle brakes to 0 at the stop
//! and waits the stop time idling in neutral.
//!
//! Gear rule ([`GearRule`], when the plan gives no gear):
//! - standstill: neutral, clutch open, engine idling;
//! - start: the highest gear that gives `start_accel_mps2` (1.0) at ω_min with the torque
//!   reserve; the clutch slips (engine at ω_min, loss booked as `clutch`) until the gear
//!   reaches ω_min;
//! - moving: candidates are the gears feasible at the current speed (5.12), not above ω_max at
//!   the speed extrapolated by the last step's gain and, for a change, still within ω_min..ω_max
//!   after τ_g of rolling against the road loads. The current gear is kept while it delivers
//!   the step's wheel torque; after `min_time_in_gear_s` (3 s) it is upshifted to the highest
//!   gear that holds the current speed and reaches the target with the torque reserve
//!   (`torque_reserve`, 20 %, VECTO's TqReserve). Otherwise the highest gear that delivers with
//!   the reserve, or without it; else full power: keep the gear while it holds the speed and
//!   upshift when a higher gear gives ≥ 98 % of its wheel force (in the power-limited range all
//!   gears give about P/v), or take the highest gear within 5 % of the largest wheel force;
//! - decelerating below gear 1's ω_min speed: neutral.
//!
//! A shift that would roll the truck to a stop (steep climb) ends early: the clutch closes and
//! the step is driven in the new gear. A vehicle that rolls out before a node while arriving at
//! a stop (target < 1 m/s) creeps on to it; the missing energy is booked as traction.

use crate::cycle::ReferenceCycle;
use crate::stats::DecelTable;
use crate::vehicle::{Powertrain, Vehicle};
use serde::{Deserialize, Serialize};

/// How a step of a replayed plan is driven ([`replay`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepControl {
    /// Follow the target speed in the planned gear, as [`simulate`] does.
    Follow,
    /// Part of a gear change with open clutch, the DP's model (thesis 5.1.5, 5.3.5, 5.24):
    /// no flywheel torque, the vehicle rolls with c_m(γ_g = 0), brakes only above the target;
    /// the engine is held at its speed ω_1 at the start of the change, with fuel ṁ_f(ω_1, 0)
    /// for a downshift or when engaging from neutral and none for an upshift. The step's
    /// planned gear is the gear being engaged; the clutch closes at the next `Follow` step,
    /// where raising the engine speed to the new gear's is charged by 5.13.
    OpenClutch,
}

/// A speed (and gear) plan over distance: the simulator steps from node to node.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SpeedPlan {
    /// Node positions, m, strictly increasing.
    pub s_m: Vec<f64>,
    /// Target speed at each node, m/s (the simulator tries to arrive at node k+1 with it).
    pub v_mps: Vec<f64>,
    /// Grade of the step from node k to k+1 (last entry unused).
    pub grade: Vec<f64>,
    /// Time to wait at standstill at the node, s (only where the target speed is 0).
    pub stop_s: Vec<f64>,
    /// Gear for the step from node k (0 = neutral); `None`: chosen by the [`GearRule`].
    #[serde(default)]
    pub gear: Option<Vec<usize>>,
}

/// Deceleration rate used by the reference driver ahead of speed drops and stops.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum DecelRule {
    /// One rate for every drop, m/s² (positive).
    Constant { rate_mps2: f64 },
    /// dµ of the (start, end) speed-bin pair; pairs missing from the table use `fallback_mps2`.
    Table { table: DecelTable, fallback_mps2: f64 },
}

impl Default for DecelRule {
    /// A constant 0.5 m/s², a typical mean deceleration of heavy vehicles in city traffic.
    fn default() -> Self {
        DecelRule::Constant { rate_mps2: 0.5 }
    }
}

impl DecelRule {
    /// The deceleration rate from `v1` down to `v2`, m/s².
    pub fn rate_mps2(&self, v1_mps: f64, v2_mps: f64) -> f64 {
        match self {
            DecelRule::Constant { rate_mps2 } => *rate_mps2,
            DecelRule::Table { table, fallback_mps2 } => table
                .get(table.bin_of_mps(v1_mps), table.bin_of_mps(v2_mps))
                .map(|b| b.dmu_mps2)
                .filter(|r| r.is_finite() && *r > 0.0)
                .unwrap_or(*fallback_mps2),
        }
    }
}

/// Gear selection of the simulator when the plan gives none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GearRule {
    /// Torque reserve required of a gear to pick it (fraction of T_max), default 0.2.
    pub torque_reserve: f64,
    /// No upshift before this time after the last gear change, s (default 3).
    pub min_time_in_gear_s: f64,
    /// Acceleration the start gear must give from standstill with the reserve, m/s² (1.0).
    pub start_accel_mps2: f64,
}

impl Default for GearRule {
    fn default() -> Self {
        GearRule { torque_reserve: 0.2, min_time_in_gear_s: 3.0, start_accel_mps2: 1.0 }
    }
}

/// Settings of the simulator and the reference driver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSettings {
    /// Step of the reference driver's distance grid, m (default 1).
    pub ds_m: f64,
    /// Deceleration ahead of drops and stops (default: constant 0.5 m/s²).
    pub decel: DecelRule,
    /// Gear rule.
    pub gears: GearRule,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings { ds_m: 1.0, decel: DecelRule::default(), gears: GearRule::default() }
    }
}

impl SimSettings {
    /// Checks the settings' domains.
    pub fn validate(&self) -> crate::Result<()> {
        if !(self.ds_m.is_finite() && self.ds_m > 0.0) {
            return Err(crate::Error::invalid("ds_m", format!("must be > 0, got {}", self.ds_m)));
        }
        let r = match &self.decel {
            DecelRule::Constant { rate_mps2 } => *rate_mps2,
            DecelRule::Table { fallback_mps2, .. } => *fallback_mps2,
        };
        if !(r.is_finite() && r > 0.0) {
            return Err(crate::Error::invalid("decel", format!("rate must be > 0, got {r}")));
        }
        if !(0.0..1.0).contains(&self.gears.torque_reserve) {
            return Err(crate::Error::invalid("gears.torque_reserve", "must be in [0, 1)"));
        }
        Ok(())
    }
}

/// Energy totals over a run, J. Losses positive; `grade` and `kinetic` are signed changes of
/// potential and kinetic energy.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EnergyJ {
    pub traction: f64,
    pub air: f64,
    pub rolling: f64,
    pub grade: f64,
    pub braking: f64,
    pub engine_drag: f64,
    pub gearbox: f64,
    pub axle: f64,
    pub idle: f64,
    pub gear_change: f64,
    pub clutch: f64,
    pub kinetic: f64,
    pub fuel: f64,
    pub combustion: f64,
}

impl EnergyJ {
    /// traction − (losses + Δ potential + Δ kinetic), J: zero up to rounding.
    pub fn residual(&self) -> f64 {
        self.traction
            - (self.air
                + self.rolling
                + self.grade
                + self.braking
                + self.engine_drag
                + self.gearbox
                + self.axle
                + self.gear_change
                + self.clutch
                + self.kinetic)
    }

    /// |residual| relative to the largest energy flow of the balance.
    pub fn relative_residual(&self) -> f64 {
        let scale = [
            self.traction,
            self.air,
            self.rolling,
            self.grade.abs(),
            self.braking,
            self.engine_drag,
            self.gearbox,
            self.axle,
            self.gear_change,
            self.clutch,
            self.kinetic.abs(),
        ]
        .into_iter()
        .fold(0.0, f64::max);
        if scale == 0.0 { 0.0 } else { self.residual().abs() / scale }
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SimStatus {
    /// Reached the end of the plan.
    Completed,
    /// The truck could not keep moving (too steep for the engine) at this position.
    Stalled { at_s_m: f64 },
}

/// Totals of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimTotals {
    pub distance_m: f64,
    pub time_s: f64,
    pub fuel_g: f64,
    /// Fuel in litres per 100 km (fuel density of the preset); 0 for force-only vehicles.
    pub fuel_l_per_100km: f64,
    /// Fuel charged for raising the engine speed at gear changes (5.13), g (part of `fuel_g`).
    pub gear_change_fuel_g: f64,
    pub n_gear_changes: usize,
    pub energy_j: EnergyJ,
    /// Largest speed above the target at a node, m/s (> 0 only where the brakes saturate).
    pub max_speed_above_target_mps: f64,
    /// Steps whose operating point was outside the fuel map (a planned gear outside
    /// ω_min..ω_max); their fuel is taken at the nearest map speed.
    pub off_map_steps: usize,
}

/// Operating mode of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// Standstill or rolling in neutral, engine idling.
    Neutral,
    /// Gear engaged, clutch closed.
    Gear,
    /// Gear 1 with the launch clutch slipping.
    Launch,
    /// Within τ_g after engaging a gear: no fuel, coasting with gear ([`simulate`]); or a
    /// gear change with open clutch ([`replay`], [`StepControl::OpenClutch`]).
    Shift,
    /// Force-only vehicle (chapter 4 model).
    Force,
}

/// Per-node trajectory (entry k: state at node k and the controls of the step from k).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Trajectory {
    pub s_m: Vec<f64>,
    pub t_s: Vec<f64>,
    pub v_mps: Vec<f64>,
    pub v_target_mps: Vec<f64>,
    pub grade: Vec<f64>,
    pub alt_m: Vec<f64>,
    pub gear: Vec<u32>,
    pub mode: Vec<Mode>,
    pub engine_speed_radps: Vec<f64>,
    /// Flywheel torque (powertrain) or tractive force × r_w = 1 m (force-only), N·m.
    pub t_fw_nm: Vec<f64>,
    /// Force at the wheels from the driveline, N.
    pub f_traction_n: Vec<f64>,
    pub f_brake_n: Vec<f64>,
    /// Cumulative fuel at the node, g.
    pub fuel_g: Vec<f64>,
}

/// Result of [`simulate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimResult {
    pub status: SimStatus,
    pub totals: SimTotals,
    pub trajectory: Trajectory,
}

/// Builds the reference driver's target plan from a reference cycle: the cycle speed on a
/// uniform grid of `settings.ds_m`, stops pinned to 0 with their stop times, and a
/// constant-deceleration envelope ahead of every drop and stop (see the module docs).
///
/// Row semantics are those of [`ReferenceCycle`]: row i holds from `s_m[i]` to `s_m[i+1]`; a
/// row with zero speed is a stop at its point (snapped to the nearest grid node, stop times of
/// rows that snap together added), after which the next positive target speed holds.
pub fn reference_plan(cycle: &ReferenceCycle, settings: &SimSettings) -> crate::Result<SpeedPlan> {
    settings.validate()?;
    let n = cycle.s_m.len();
    if n < 2 || cycle.v_ref_mps.len() != n || cycle.grade.len() != n || cycle.stop_s.len() != n {
        return Err(crate::Error::invalid("cycle", "needs >= 2 points and equal-length s, v, grade, stop"));
    }
    if cycle.s_m.windows(2).any(|w| !(w[1] > w[0])) {
        return Err(crate::Error::invalid("cycle", "s_m must be strictly increasing"));
    }
    let s0 = cycle.s_m[0];
    let len = cycle.s_m[n - 1] - s0;
    let steps = (len / settings.ds_m).round().max(1.0) as usize;
    let ds = len / steps as f64;
    let s: Vec<f64> = (0..=steps).map(|k| s0 + ds * k as f64).collect();
    // Speed that holds on segment i (the `cycle` row semantics): a zero-speed row is a stop at
    // its point, after which the next positive target speed of the cycle holds.
    let seg_speed: Vec<f64> =
        (0..n).map(|i| cycle.v_ref_mps[i..].iter().copied().find(|&v| v > 0.0).unwrap_or(0.0)).collect();
    // segment of the cycle that holds at position x (x in [s_i, s_i+1))
    let seg = |x: f64| cycle.s_m.partition_point(|&si| si <= x).saturating_sub(1).min(n - 2);
    let mut v: Vec<f64> = vec![0.0; steps + 1];
    let mut grade = vec![0.0; steps + 1];
    let mut stop = vec![0.0; steps + 1];
    for k in 0..=steps {
        // arriving at node k: the lower of the segment speeds before and after it
        let after = seg_speed[seg(s[k])];
        let before = if k == 0 { after } else { seg_speed[seg(s[k] - 0.5 * ds)] };
        v[k] = before.min(after);
        if k < steps {
            grade[k] = cycle.grade[seg(s[k] + 0.5 * ds)];
        }
    }
    for i in 0..n {
        if cycle.v_ref_mps[i] == 0.0 {
            let k = (((cycle.s_m[i] - s0) / ds).round() as usize).min(steps);
            v[k] = 0.0;
            stop[k] += cycle.stop_s[i];
        }
    }
    // the trip starts and ends at rest
    v[0] = 0.0;
    v[steps] = 0.0;
    // backward deceleration envelope
    let raw = v.clone();
    let mut rate = settings.decel.rate_mps2(raw[steps.saturating_sub(1)], 0.0);
    for k in (0..steps).rev() {
        if raw[k] > raw[k + 1] + 1e-12 {
            rate = settings.decel.rate_mps2(raw[k], raw[k + 1]);
        }
        let env = (v[k + 1] * v[k + 1] + 2.0 * rate * ds).sqrt();
        v[k] = raw[k].min(env);
    }
    Ok(SpeedPlan { s_m: s, v_mps: v, grade, stop_s: stop, gear: None })
}

/// Simulates `vehicle` following `plan` (see the module docs for the model and the balance).
pub fn simulate(vehicle: &Vehicle, plan: &SpeedPlan, settings: &SimSettings) -> crate::Result<SimResult> {
    simulate_impl(vehicle, plan, None, settings)
}

/// Replays stored controls, e.g. a DP solution (thesis 5.3.6): the plan's target speeds and
/// gears (required) with, per node, how the step from it is driven (`controls`, one per plan
/// node; see [`StepControl`]). Gear changes marked [`StepControl::OpenClutch`] follow the DP's
/// open-clutch model instead of [`simulate`]'s coasting in the new gear; everything else
/// (mean-speed evaluation, energy balance, launch clutch) is that of [`simulate`].
pub fn replay(vehicle: &Vehicle, plan: &SpeedPlan, controls: &[StepControl], settings: &SimSettings) -> crate::Result<SimResult> {
    if plan.gear.is_none() {
        return Err(crate::Error::invalid("plan.gear", "a replay needs the planned gears"));
    }
    if controls.len() != plan.s_m.len() {
        return Err(crate::Error::invalid("controls", format!("needs {} entries, has {}", plan.s_m.len(), controls.len())));
    }
    if vehicle.powertrain.is_none() {
        return Err(crate::Error::invalid("vehicle", "a replay needs a powertrain"));
    }
    simulate_impl(vehicle, plan, Some(controls), settings)
}

fn simulate_impl(vehicle: &Vehicle, plan: &SpeedPlan, controls: Option<&[StepControl]>, settings: &SimSettings) -> crate::Result<SimResult> {
    settings.validate()?;
    let n = plan.s_m.len();
    if n < 2 || plan.v_mps.len() != n || plan.grade.len() != n || plan.stop_s.len() != n {
        return Err(crate::Error::invalid("plan", "needs >= 2 nodes and equal-length s, v, grade, stop"));
    }
    if plan.s_m.windows(2).any(|w| !(w[1] > w[0])) {
        return Err(crate::Error::invalid("plan", "s_m must be strictly increasing"));
    }
    if let Some(g) = &plan.gear {
        let ng = vehicle.powertrain.as_ref().map(|p| p.n_gears()).unwrap_or(0);
        if g.len() != n || g.iter().any(|&x| x > ng) {
            return Err(crate::Error::invalid("plan.gear", format!("needs {n} entries in 0..={ng}")));
        }
    }
    let mut sim = Sim::new(vehicle, plan, settings);
    sim.controls = controls;
    let status = sim.run();
    Ok(sim.finish(status))
}

struct Sim<'a> {
    veh: &'a Vehicle,
    pt: Option<&'a Powertrain>,
    plan: &'a SpeedPlan,
    rule: &'a GearRule,
    e: EnergyJ,
    traj: Trajectory,
    fuel_g: f64,
    gc_fuel_g: f64,
    n_shifts: usize,
    t: f64,
    v: f64,
    alt: f64,
    gear: usize,
    /// engine speed at the node (rad/s)
    omega: f64,
    /// remaining shift time, s (> 0: in a shift phase)
    shift_left_s: f64,
    /// time since the last gear change, s
    since_shift_s: f64,
    /// speed at the previous node
    v_prev: f64,
    /// keep the current gear for this step (retry after a shift that would stall)
    hold_gear: bool,
    deficit: f64,
    off_map_steps: usize,
    /// Replayed step controls ([`replay`]).
    controls: Option<&'a [StepControl]>,
    /// In an open-clutch gear change: engine speed at its start and whether it is a downshift
    /// (or from neutral).
    open_clutch: Option<(f64, bool)>,
}

/// Below this target speed a vehicle that rolls out before the node creeps on to it, m/s.
const CREEP_MPS: f64 = 1.0;

/// Controls and bookkeeping of one step, computed for a given mean speed.
#[derive(Debug, Clone, Copy, Default)]
struct Step {
    mode_gear: usize,
    t_fw: f64,
    f_b: f64,
    f_w: f64,
    w_fw: f64,
    w_gb: f64,
    w_ax: f64,
    w_air: f64,
    w_roll: f64,
    w_grade: f64,
    w_brake: f64,
    w_clutch: f64,
    e_next: f64,
    v_next: f64,
    fuel_gps: f64,
    omega_end: f64,
    off_map: bool,
}

/// Fuel flow at (ω, T_fw); outside the map (a planned gear beyond ω_min..ω_max) it is taken
/// at the nearest map speed and flagged.
fn fuel_at(p: &Powertrain, w: f64, t: f64) -> (f64, bool) {
    if let Some(f) = p.fuel_rate_gps(w, t) {
        return (f, false);
    }
    let (lo, hi) = p.fuel_map.speed_range_radps();
    let wc = w.clamp(lo, hi);
    let tc = t.clamp(-p.drag_torque_nm(wc), p.max_flywheel_torque_nm(wc));
    (p.fuel_rate_gps(wc, tc).unwrap_or(0.0), true)
}

impl<'a> Sim<'a> {
    fn new(veh: &'a Vehicle, plan: &'a SpeedPlan, settings: &'a SimSettings) -> Self {
        let pt = veh.powertrain.as_ref();
        let omega = pt.map(|p| p.idle_speed_radps()).unwrap_or(0.0);
        Sim {
            veh,
            pt,
            plan,
            rule: &settings.gears,
            e: EnergyJ::default(),
            traj: Trajectory::default(),
            fuel_g: 0.0,
            gc_fuel_g: 0.0,
            n_shifts: 0,
            t: 0.0,
            v: 0.0,
            alt: 0.0,
            gear: 0,
            omega,
            shift_left_s: 0.0,
            since_shift_s: f64::INFINITY,
            hold_gear: false,
            v_prev: 0.0,
            deficit: 0.0,
            off_map_steps: 0,
            controls: None,
            open_clutch: None,
        }
    }

    fn mass(&self) -> f64 {
        self.veh.force.mass_kg
    }

    /// Translational + wheel inertia, kg (the vehicle part of the kinetic energy).
    fn m_eff(&self) -> f64 {
        match self.pt {
            Some(p) => p.mass_kg() + p.wheel_inertia_kgm2 / (p.wheel_radius_m() * p.wheel_radius_m()),
            None => self.mass(),
        }
    }

    fn engine_inertia(&self) -> f64 {
        self.pt.map(|p| p.engine_inertia_kgm2).unwrap_or(0.0)
    }

    fn kinetic(&self, v: f64, omega: f64) -> f64 {
        0.5 * self.m_eff() * v * v + 0.5 * self.engine_inertia() * omega * omega
    }

    /// Books an instantaneous engine speed change at a node (5.13).
    fn set_engine_speed(&mut self, omega_new: f64) {
        let Some(p) = self.pt else { return };
        let de = 0.5 * p.engine_inertia_kgm2 * (omega_new * omega_new - self.omega * self.omega);
        if de > 0.0 {
            let g = p.gear_change_fuel_g(self.omega, omega_new);
            self.fuel_g += g;
            self.gc_fuel_g += g;
            self.e.traction += de;
        } else {
            self.e.gear_change += -de;
        }
        self.e.kinetic += de;
        self.omega = omega_new;
    }

    fn record(&mut self, k: usize, st: &Step, mode: Mode) {
        let tr = &mut self.traj;
        tr.s_m.push(self.plan.s_m[k]);
        tr.t_s.push(self.t);
        tr.v_mps.push(self.v);
        tr.v_target_mps.push(self.plan.v_mps[k]);
        tr.grade.push(self.plan.grade[k]);
        tr.alt_m.push(self.alt);
        tr.gear.push(st.mode_gear as u32);
        tr.mode.push(mode);
        tr.engine_speed_radps.push(self.omega);
        tr.t_fw_nm.push(st.t_fw);
        tr.f_traction_n.push(st.f_w);
        tr.f_brake_n.push(st.f_b);
        tr.fuel_g.push(self.fuel_g);
    }

    fn run(&mut self) -> SimStatus {
        let n = self.plan.s_m.len();
        // initial state: the plan's first speed, in the planned (or chosen) gear, no shift
        self.v = self.plan.v_mps[0].max(0.0);
        if self.v > 0.0
            && let Some(p) = self.pt
        {
            let ds = self.plan.s_m[1] - self.plan.s_m[0];
            let g = match &self.plan.gear {
                Some(g) => g[0],
                None => self.choose_gear(p, ds, self.plan.grade[0], self.plan.v_mps[1]),
            };
            self.gear = g;
            self.omega = if g == 0 { p.idle_speed_radps() } else { p.engine_speed_radps(g, self.v).max(p.min_speed_radps()) };
        }
        for k in 0..n {
            // at standstill the clutch is open and the engine idles
            if self.v == 0.0 && self.gear != 0 {
                self.gear = 0;
                self.shift_left_s = 0.0;
                if let Some(p) = self.pt {
                    self.set_engine_speed(p.idle_speed_radps());
                }
            }
            // wait at a stop
            if self.v == 0.0 && self.plan.stop_s[k] > 0.0 {
                let dt = self.plan.stop_s[k];
                self.idle(dt);
                self.t += dt;
            }
            if k + 1 == n {
                let st = Step::default();
                self.record(k, &st, if self.pt.is_some() { Mode::Neutral } else { Mode::Force });
                break;
            }
            let ds = self.plan.s_m[k + 1] - self.plan.s_m[k];
            let grade = self.plan.grade[k];
            let target = self.plan.v_mps[k + 1].max(0.0);
            let (st, mode) = match self.pt {
                None => (self.force_step(ds, grade, target), Mode::Force),
                Some(p) => {
                    let (st, mode) = self.powertrain_step(p, k, ds, grade, target);
                    if mode == Mode::Shift && !(st.e_next > 0.0) {
                        // rolling out during the shift would stop the truck: the clutch closes now
                        self.shift_left_s = 0.0;
                        self.hold_gear = true;
                        let r = self.powertrain_step(p, k, ds, grade, target);
                        self.hold_gear = false;
                        r
                    } else {
                        (st, mode)
                    }
                }
            };
            if !(st.e_next >= 0.0) || (st.v_next == 0.0 && target >= CREEP_MPS) {
                let st = Step { e_next: 0.0, ..st };
                self.record(k, &st, mode);
                return SimStatus::Stalled { at_s_m: self.plan.s_m[k] };
            }
            self.record(k, &st, mode);
            // book the step
            self.e.air += st.w_air;
            self.e.rolling += st.w_roll;
            self.e.grade += st.w_grade;
            self.e.braking += st.w_brake;
            self.e.gearbox += st.w_gb;
            self.e.axle += st.w_ax;
            self.e.clutch += st.w_clutch;
            if st.w_fw >= 0.0 {
                self.e.traction += st.w_fw;
            } else {
                self.e.engine_drag += -st.w_fw;
            }
            let e_now = self.kinetic(self.v, self.omega);
            self.e.kinetic += st.e_next - e_now;
            let v_next = st.v_next;
            let dt = if self.v + v_next > 0.0 { 2.0 * ds / (self.v + v_next) } else { 0.0 };
            if v_next == 0.0 && self.v == 0.0 {
                // could not move off: stalled
                return SimStatus::Stalled { at_s_m: self.plan.s_m[k] };
            }
            let fuel = st.fuel_gps * dt;
            if st.off_map {
                self.off_map_steps += 1;
            }
            self.fuel_g += fuel;
            if mode == Mode::Neutral {
                self.e.idle += fuel * self.pt.map(|p| p.fuel_lhv_j_per_kg).unwrap_or(0.0) / 1000.0;
            }
            self.t += dt;
            self.alt += ds * grade.atan().sin();
            self.v_prev = self.v;
            self.v = v_next;
            self.omega = st.omega_end;
            if mode == Mode::Shift {
                self.shift_left_s -= dt;
            }
            self.since_shift_s += dt;
            self.deficit = self.deficit.max(self.v - target);
        }
        SimStatus::Completed
    }

    fn idle(&mut self, dt: f64) {
        if let Some(p) = self.pt {
            let f = p.idle_fuel_rate_gps() * dt;
            self.fuel_g += f;
            self.e.idle += f * p.fuel_lhv_j_per_kg / 1000.0;
        }
    }

    /// Environmental work over a step at mean speed v_s.
    fn env_work(&self, ds: f64, grade: f64, v_s: f64) -> (f64, f64, f64) {
        let f = &self.veh.force;
        let (air, roll, gr) = match self.pt {
            Some(p) => (-p.air_force_n(v_s), -p.rolling_force_n(grade), -p.grade_force_n(grade)),
            None => (-f.air_force(f.kinetic_energy(v_s)), -f.rolling_force(grade), -f.grade_force(grade)),
        };
        (air * ds, roll * ds, gr * ds)
    }

    fn finish_step(&self, mut st: Step, e_now: f64, ds: f64, grade: f64, v_s: f64, target: f64, brake_max: f64, e_of_v: impl Fn(f64) -> f64, v_of_e: impl Fn(f64) -> f64) -> Step {
        let (w_air, w_roll, w_grade) = self.env_work(ds, grade, v_s);
        let w_wheel = st.w_fw - st.w_gb - st.w_ax - st.w_clutch;
        let mut e_next = e_now + w_wheel - w_air - w_roll - w_grade;
        // brake down to the target if above it
        let e_target = e_of_v(target);
        let mut w_brake = 0.0;
        if e_next > e_target {
            w_brake = (e_next - e_target).min(brake_max * ds);
            e_next -= w_brake;
        }
        st.w_air = w_air;
        st.w_roll = w_roll;
        st.w_grade = w_grade;
        st.w_brake = w_brake;
        st.f_b = w_brake / ds;
        st.f_w = w_wheel / ds;
        // Rolling out to a stop before the node: when arriving at (nearly) zero speed the driver
        // creeps the last bit; the missing energy is booked as traction so the state stays exact.
        let e_zero = e_of_v(0.0);
        if e_next < e_zero && target < CREEP_MPS {
            st.w_fw += e_zero - e_next;
            st.f_w = (st.w_fw - st.w_gb - st.w_ax - st.w_clutch) / ds;
            e_next = e_zero;
        }
        st.e_next = e_next;
        st.v_next = if e_next > e_zero { v_of_e(e_next) } else { 0.0 };
        if w_brake > 0.0 && e_next <= e_target {
            // braked exactly to the target
            st.v_next = target;
        }
        st
    }

    /// Chapter 4 point-mass step.
    fn force_step(&self, ds: f64, grade: f64, target: f64) -> Step {
        let f = &self.veh.force;
        let m = self.mass();
        let e_now = 0.5 * m * self.v * self.v;
        let mut v_s = 0.5 * (self.v + target);
        let mut st = Step::default();
        for _ in 0..2 {
            let (w_air, w_roll, w_grade) = self.env_work(ds, grade, v_s);
            let need = 0.5 * m * target * target - e_now + w_air + w_roll + w_grade;
            let f_max = f.max_tractive_force(f.kinetic_energy(v_s));
            let f_t = (need / ds).clamp(0.0, f_max);
            st = Step { w_fw: f_t * ds, t_fw: f_t, ..Step::default() };
            st = self.finish_step(st, e_now, ds, grade, v_s, target, f.f_b_max_n, |v| 0.5 * m * v * v, |e| (2.0 * e / m).sqrt());
            v_s = 0.5 * (self.v + st.v_next);
        }
        st
    }

    /// Speed below which gear 1 is under ω_min (launch clutch slips), m/s.
    fn launch_speed(p: &Powertrain) -> f64 {
        p.min_speed_radps() * p.wheel_radius_m() / p.total_ratio(1)
    }

    /// Chooses the gear for a step by the documented rule.
    fn choose_gear(&self, p: &Powertrain, ds: f64, grade: f64, target: f64) -> usize {
        let v = self.v;
        let r_w = p.wheel_radius_m();
        let (w_air, w_roll, w_grade) = self.env_work(ds, grade, v);
        // still launching (clutch slipping in the start gear): keep it
        if self.gear >= 1 && p.engine_speed_radps(self.gear, v) < p.min_speed_radps() && target > v {
            return self.gear;
        }
        if v < Self::launch_speed(p) {
            if target <= v {
                return 0;
            }
            // start gear: the highest gear that gives the start acceleration with the reserve
            // at ω_min (VECTO's StartAcc / StartTqReserve idea)
            let need = (w_air + w_roll + w_grade) / ds + self.m_eff() * self.rule.start_accel_mps2;
            let w = p.min_speed_radps();
            return (1..=p.n_gears())
                .rev()
                .find(|&g| p.wheel_torque_nm(g, w, (1.0 - self.rule.torque_reserve) * p.max_flywheel_torque_nm(w)) / r_w >= need)
                .unwrap_or(1);
        }
        // wheel torque to hold the current speed, and to reach the target (ignoring the c_m
        // difference between gears)
        let t_hold = (w_air + w_roll + w_grade) / ds * r_w;
        let t_w = (0.5 * self.m_eff() * (target * target - v * v) + w_air + w_roll + w_grade) / ds * r_w;
        let delivers = |g: usize, t_w: f64, reserve: f64| {
            let w = p.engine_speed_radps(g, v);
            p.flywheel_torque_for_wheel_nm(g, w, t_w) <= (1.0 - reserve) * p.max_flywheel_torque_nm(w)
        };
        // speed after a shift of τ_g rolling against the road loads: a new gear must still be
        // feasible then (or below its range, where the clutch slips)
        let decel = (w_air + w_roll + w_grade) / ds / self.m_eff();
        let v_after = (v - decel * p.shift_time_s()).max(0.0);
        let feasible: Vec<usize> = (1..=p.n_gears())
            .filter(|&g| {
                p.gear_feasible(g, v)
                    && p.engine_speed_radps(g, v + (v - self.v_prev).max(0.0)) <= p.max_speed_radps()
                    && (g == self.gear || p.engine_speed_radps(g, v_after) <= p.max_speed_radps())
                    && (g == self.gear || g == 1 || p.engine_speed_radps(g, v_after) >= p.min_speed_radps())
            })
            .collect();
        if feasible.is_empty() {
            if v_after < Self::launch_speed(p) * 1.5 {
                return 1;
            }
            // faster than the top gear allows (or a gap between gears): the top gear
            return p.n_gears();
        }
        let res = self.rule.torque_reserve;
        let cur = self.gear;
        if cur >= 1 && feasible.contains(&cur) && delivers(cur, t_w, 0.0) {
            // upshift only after the minimum time in gear, to a gear that holds the current speed
            // and reaches the target with the torque reserve
            if self.since_shift_s >= self.rule.min_time_in_gear_s
                && let Some(g) = feasible.iter().rev().copied().find(|&g| g > cur && delivers(g, t_w.max(t_hold), res))
            {
                return g;
            }
            return cur;
        }
        if let Some(g) = feasible.iter().rev().copied().find(|&g| delivers(g, t_w.max(t_hold), res)) {
            return g;
        }
        if let Some(g) = feasible.iter().rev().copied().find(|&g| delivers(g, t_w, 0.0)) {
            return g;
        }
        // full power: keep the gear while it holds the speed, upshift (after the minimum time in
        // gear) to the highest gear that gives at least 98 % of its wheel force (in the
        // power-limited range every gear gives about P/v); when the gear cannot hold the speed,
        // the highest gear within 5 % of the largest wheel force
        let force = |g: usize| {
            let w = p.engine_speed_radps(g, v);
            p.wheel_torque_nm(g, w, p.max_flywheel_torque_nm(w))
        };
        if cur >= 1 && feasible.contains(&cur) && delivers(cur, t_hold, 0.0) {
            if self.since_shift_s >= self.rule.min_time_in_gear_s
                && let Some(g) = feasible.iter().rev().copied().find(|&g| g > cur && force(g) >= 0.98 * force(cur))
            {
                return g;
            }
            return cur;
        }
        let f_best = feasible.iter().map(|&g| force(g)).fold(f64::MIN, f64::max);
        let near: Vec<usize> = feasible.iter().copied().filter(|&g| force(g) >= 0.95 * f_best).collect();
        *near.last().unwrap_or(&feasible[0])
    }

    /// A step of an open-clutch gear change ([`StepControl::OpenClutch`]).
    fn open_clutch_step(&mut self, p: &'a Powertrain, k: usize, ds: f64, grade: f64, target: f64) -> (Step, Mode) {
        let want = self.plan.gear.as_ref().map_or(self.gear, |g| g[k]);
        if self.open_clutch.is_none() {
            let down = self.gear == 0 || (want != 0 && want < self.gear);
            self.open_clutch = Some((self.omega, down));
            self.n_shifts += 1;
            self.since_shift_s = 0.0;
        }
        self.gear = want;
        self.shift_left_s = 0.0;
        let (w1, down) = self.open_clutch.unwrap_or((self.omega, false));
        let fuel = if down { fuel_at(p, w1, 0.0).0 } else { 0.0 };
        let e_now = self.kinetic(self.v, self.omega);
        let (m_eff, ie) = (self.m_eff(), p.engine_inertia_kgm2);
        let mut v_s = 0.5 * (self.v + target);
        let mut st = Step::default();
        for _ in 0..3 {
            let s = Step { mode_gear: want, omega_end: w1, fuel_gps: fuel, ..Step::default() };
            st = self.finish_step(s, e_now, ds, grade, v_s, target, p.max_brake_force_n(), |v| 0.5 * m_eff * v * v + 0.5 * ie * w1 * w1, |e| {
                (2.0 * (e - 0.5 * ie * w1 * w1).max(0.0) / m_eff).sqrt()
            });
            v_s = 0.5 * (self.v + st.v_next);
        }
        (st, Mode::Shift)
    }

    fn powertrain_step(&mut self, p: &'a Powertrain, k: usize, ds: f64, grade: f64, target: f64) -> (Step, Mode) {
        if self.controls.is_some_and(|c| c[k] == StepControl::OpenClutch) && self.v > 0.0 {
            return self.open_clutch_step(p, k, ds, grade, target);
        }
        self.open_clutch = None;
        // a shift phase ends early if the vehicle rolls out below gear 1's launch speed
        if self.shift_left_s > 0.0 && self.v < Self::launch_speed(p) {
            self.shift_left_s = 0.0;
        }
        let planned = self.plan.gear.as_ref().map(|g| g[k]);
        let want = if self.shift_left_s > 0.0 || self.hold_gear {
            self.gear
        } else {
            planned.unwrap_or_else(|| self.choose_gear(p, ds, grade, target))
        };
        // a planned gear the truck cannot use at this speed: neutral below gear 1's launch speed
        if want != self.gear {
            let moving = self.v > 0.0;
            let from_launch = self.gear == 1 && want == 1;
            if !from_launch {
                self.n_shifts += 1;
                self.since_shift_s = 0.0;
                let omega_new = if want == 0 {
                    p.idle_speed_radps()
                } else if p.engine_speed_radps(want, self.v) < p.min_speed_radps() {
                    p.min_speed_radps()
                } else {
                    p.engine_speed_radps(want, self.v)
                };
                self.set_engine_speed(omega_new);
                if want >= 1 && moving && p.engine_speed_radps(want, self.v) >= p.min_speed_radps() {
                    self.shift_left_s = p.shift_time_s();
                }
            }
            self.gear = want;
        }
        let g = self.gear;
        let mode = if g == 0 {
            Mode::Neutral
        } else if self.shift_left_s > 0.0 {
            Mode::Shift
        } else if p.engine_speed_radps(g, self.v) < p.min_speed_radps() {
            Mode::Launch
        } else {
            Mode::Gear
        };
        if mode == Mode::Gear || mode == Mode::Shift {
            // engine speed follows the vehicle
            let w = p.engine_speed_radps(g, self.v);
            if (w - self.omega).abs() > 1e-12 * w.max(1.0) {
                self.set_engine_speed(w);
            }
        }
        if mode == Mode::Launch && (self.omega - p.min_speed_radps()).abs() > 1e-12 {
            self.set_engine_speed(p.min_speed_radps());
        }
        let e_now = self.kinetic(self.v, self.omega);
        let m_eff = self.m_eff();
        let ie = p.engine_inertia_kgm2;
        let mut v_s = 0.5 * (self.v + target);
        let mut st = Step::default();
        for _ in 0..3 {
            st = match mode {
                Mode::Neutral => {
                    let w = p.idle_speed_radps();
                    let s = Step { mode_gear: 0, omega_end: w, fuel_gps: p.idle_fuel_rate_gps(), ..Step::default() };
                    self.finish_step(s, e_now, ds, grade, v_s, target, p.max_brake_force_n(), |v| 0.5 * m_eff * v * v + 0.5 * ie * w * w, |e| {
                        (2.0 * (e - 0.5 * ie * w * w).max(0.0) / m_eff).sqrt()
                    })
                }
                Mode::Launch => {
                    let w_e = p.min_speed_radps();
                    let w_in = p.engine_speed_radps(g, v_s);
                    let dtheta = ds * p.total_ratio(g) / p.wheel_radius_m();
                    let (w_air, w_roll, w_grade) = self.env_work(ds, grade, v_s);
                    let need_e = 0.5 * m_eff * target * target + 0.5 * ie * w_e * w_e - e_now + w_air + w_roll + w_grade;
                    let t_w = need_e / ds * p.wheel_radius_m();
                    let t_fw = p.flywheel_torque_for_wheel_nm(g, w_in, t_w).clamp(0.0, p.max_flywheel_torque_nm(w_e));
                    let dt = 2.0 * ds / (self.v + (2.0 * v_s - self.v).max(1e-3));
                    let w_engine = t_fw * w_e * dt;
                    let w_drive = t_fw * dtheta;
                    let t_gb = p.gearbox_loss_nm(g, w_in, t_fw);
                    let t_ax = p.axle_loss_nm(g, w_in, t_fw);
                    let s = Step {
                        mode_gear: g,
                        t_fw,
                        w_fw: w_engine,
                        w_clutch: (w_engine - w_drive).max(0.0),
                        w_gb: t_gb * dtheta,
                        w_ax: t_ax * ds * p.final_drive / p.wheel_radius_m(),
                        omega_end: w_e,
                        fuel_gps: fuel_at(p, w_e, t_fw).0,
                        ..Step::default()
                    };
                    // if the slip loss was clamped, the engine work is the drive work
                    let s = if w_engine < w_drive { Step { w_fw: w_drive, ..s } } else { s };
                    self.finish_step(s, e_now, ds, grade, v_s, target, p.max_brake_force_n(), |v| 0.5 * m_eff * v * v + 0.5 * ie * w_e * w_e, |e| {
                        (2.0 * (e - 0.5 * ie * w_e * w_e).max(0.0) / m_eff).sqrt()
                    })
                }
                _ => {
                    let w = p.engine_speed_radps(g, v_s);
                    let ratio = p.total_ratio(g);
                    let m_g = m_eff + ie * ratio * ratio / (p.wheel_radius_m() * p.wheel_radius_m());
                    let dtheta = ds * ratio / p.wheel_radius_m();
                    let t_fw = if mode == Mode::Shift {
                        -p.drag_torque_nm(w)
                    } else {
                        let (w_air, w_roll, w_grade) = self.env_work(ds, grade, v_s);
                        let need_e = 0.5 * m_g * target * target - e_now + w_air + w_roll + w_grade;
                        let t_w = need_e / ds * p.wheel_radius_m();
                        p.flywheel_torque_for_wheel_nm(g, w, t_w).clamp(-p.drag_torque_nm(w), p.max_flywheel_torque_nm(w))
                    };
                    let t_gb = p.gearbox_loss_nm(g, w, t_fw);
                    let t_ax = p.axle_loss_nm(g, w, t_fw);
                    let (fuel, off) = if mode == Mode::Shift { (0.0, false) } else { fuel_at(p, w, t_fw) };
                    let s = Step {
                        mode_gear: g,
                        t_fw,
                        w_fw: t_fw * dtheta,
                        w_gb: t_gb * dtheta,
                        w_ax: t_ax * ds * p.final_drive / p.wheel_radius_m(),
                        fuel_gps: fuel,
                        off_map: off,
                        ..Step::default()
                    };
                    let r = p.wheel_radius_m();
                    let mut s = self.finish_step(s, e_now, ds, grade, v_s, target, p.max_brake_force_n(), |v| 0.5 * m_g * v * v, |e| (2.0 * e / m_g).sqrt());
                    s.omega_end = s.v_next * ratio / r;
                    s
                }
            };
            v_s = 0.5 * (self.v + st.v_next);
        }
        (st, mode)
    }

    fn finish(self, status: SimStatus) -> SimResult {
        let mut e = self.e;
        let lhv = self.pt.map(|p| p.fuel_lhv_j_per_kg).unwrap_or(0.0);
        e.fuel = self.fuel_g * lhv / 1000.0;
        e.combustion = e.fuel - e.traction - e.idle;
        if self.pt.is_none() {
            e.combustion = 0.0;
        }
        let dist = self.traj.s_m.last().copied().unwrap_or(0.0) - self.plan.s_m[0];
        let density = self.pt.map(|p| p.fuel_density_kg_per_l).unwrap_or(0.0);
        let l100 = if dist > 0.0 && density > 0.0 { self.fuel_g / 1000.0 / density / (dist / 100_000.0) } else { 0.0 };
        SimResult {
            status,
            totals: SimTotals {
                distance_m: dist,
                time_s: self.t,
                fuel_g: self.fuel_g,
                fuel_l_per_100km: l100,
                gear_change_fuel_g: self.gc_fuel_g,
                n_gear_changes: self.n_shifts,
                energy_j: e,
                max_speed_above_target_mps: self.deficit,
                off_map_steps: self.off_map_steps,
            },
            trajectory: self.traj,
        }
    }
}

#[cfg(test)]
mod tests;
