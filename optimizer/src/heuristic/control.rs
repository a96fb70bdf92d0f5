//! Online look-ahead controller (thesis 6.3.2–6.3.3) and the two baselines, run in closed loop
//! against the powertrain model.
//!
//! # Closed loop
//!
//! Distance steps of `ds_m`; each step holds the command of the driver at its start (gear,
//! flywheel torque, brake) and evaluates speed-dependent terms at the step's mean speed (one
//! predictor–corrector pass): ½ m c_m v² changes by (F_w − F_env − F_b) Δs; Δt = 2Δs/(v_k+v_k+1);
//! fuel = ṁ_f(ω, T_fw) Δt from the VECTO map ([`Powertrain::fuel_rate_gps`]). Neutral and gear
//! changes: no tractive force; the engine idles (ṁ_f(ω_idle, 0), 5.8) unless
//! `neutral_engine_off` (the benchmark model's engine burns nothing in neutral, thesis 6.3; the
//! chapter 5 engine model here does). A gear change takes `shift_pause_s` (2 s) with no tractive
//! force.
//!
//! # Look-ahead controller (6.10)
//!
//! On pre-computed sections: neutral (down to `v_min_kmh`, then tracking), or full power
//! (T_fw = T_max(ω)) except within the brake band of the limit, where it tracks (holds the
//! speed) instead of driving full power against the brake. Elsewhere the tractive
//! force is F = K_p v_err + K_t s_err + F_env(s, v) — equation 6.10 multiplied by the
//! fuel-to-force ratio r_FF = 40, so K_p = 50 · 40 = 2000 N per km/h, K_t = 1 · 40 = 40 N/m —
//! with v_err = v_ref(s) − v in km/h and s_err the distance to the goal position at the current
//! time. The goal time trajectory is the pre-computed t_ref(s) shifted so the trip ends
//! `finish_ahead_s` (5 s) before t_max, spread linearly over the distance. Brake: only when the
//! speed is within `brake_band_kmh` (2) of the limit and the truck is accelerating; the brake
//! then holds the speed.
//!
//! # Gear rule
//!
//! Neutral on neutral sections. Full power: [`Truck::full_power_gear`] (the highest gear within
//! 3 % of the largest wheel force, kept while it qualifies). Otherwise: the highest feasible gear
//! (5.12) whose full-load wheel force covers the requested force with `torque_reserve` (20 %);
//! the current gear is kept while it covers the force without reserve (downshift only when
//! needed); if no gear covers it, the full-power gear.
//!
//! # Baselines
//!
//! - `cruise`: F = K_p (v_set − v) + F_env; brakes above min(v_set + `cruise_brake_over_kmh`,
//!   v_max − brake band) (downhill speed control).
//! - `eco_roll` (VECTO eco-roll): as cruise, but declutches to neutral when the speed can be held
//!   without power (F_env(s, v) ≤ 0) and v ≥ v_set − 1 km/h; rolls freely (brakes above
//!   v_set + `eco_over_kmh`) until the speed falls below v_set − `eco_under_kmh`, then re-engages.
//!
//! v_set of each baseline is found by bisection so that the trip time is 0–`window_s` under t_max.

use super::{Plan, Road, SectionKind, Truck};
use crate::vehicle::Vehicle;
use crate::{kmh_to_mps, mps_to_kmh};
use serde::{Deserialize, Serialize};

/// Settings of the closed loop and the look-ahead controller (thesis defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSettings {
    /// K_p of 6.10 times r_FF, N per km/h (50 · 40).
    pub kp_n_per_kmh: f64,
    /// K_t of 6.10 times r_FF, N per m (1 · 40).
    pub kt_n_per_m: f64,
    /// Aim to finish this much before t_max, s (5).
    pub finish_ahead_s: f64,
    /// Brake only within this of the speed limit when accelerating, km/h (2).
    pub brake_band_kmh: f64,
    /// Speed limit, km/h (91).
    pub v_max_kmh: f64,
    /// Leave a neutral section (track instead) below this speed, km/h (45, the v_min of 6.3.1).
    pub v_min_kmh: f64,
    /// Step of the closed loop, m (4).
    pub ds_m: f64,
    /// Torque reserve of the cruise gear rule (0.2).
    pub torque_reserve: f64,
    /// Full-power gear tolerance (0.03).
    pub full_power_tolerance: f64,
    /// No tractive force during a gear change, s (2).
    pub shift_pause_s: f64,
    /// Burn nothing in neutral (the benchmark engine) instead of idle fuel (false).
    pub neutral_engine_off: bool,
}

impl Default for ControllerSettings {
    fn default() -> Self {
        ControllerSettings {
            kp_n_per_kmh: 2000.0,
            kt_n_per_m: 40.0,
            finish_ahead_s: 5.0,
            brake_band_kmh: 2.0,
            v_max_kmh: 91.0,
            v_min_kmh: 45.0,
            ds_m: 4.0,
            torque_reserve: 0.2,
            full_power_tolerance: 0.03,
            shift_pause_s: 2.0,
            neutral_engine_off: false,
        }
    }
}

impl ControllerSettings {
    pub fn validate(&self) -> crate::Result<()> {
        let ok = self.kp_n_per_kmh >= 0.0
            && self.kt_n_per_m >= 0.0
            && self.finish_ahead_s >= 0.0
            && self.brake_band_kmh >= 0.0
            && self.v_max_kmh > self.brake_band_kmh
            && self.ds_m > 0.0
            && self.ds_m <= 100.0
            && (0.0..1.0).contains(&self.torque_reserve)
            && (0.0..1.0).contains(&self.full_power_tolerance)
            && self.shift_pause_s >= 0.0;
        if ok { Ok(()) } else { Err(crate::Error::invalid("controller settings", format!("{self:?}"))) }
    }
}

/// Settings of the baselines.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaselineSettings {
    /// Cruise control brakes this far above v_set, km/h (5).
    pub cruise_brake_over_kmh: f64,
    /// Eco-roll re-engages this far below v_set, km/h (5).
    pub eco_under_kmh: f64,
    /// Eco-roll brakes this far above v_set, km/h (5).
    pub eco_over_kmh: f64,
    /// Window of t_max − T for the v_set search, s (10).
    pub window_s: f64,
    /// Bisection steps on v_set (30).
    pub max_iterations: usize,
}

impl Default for BaselineSettings {
    fn default() -> Self {
        BaselineSettings { cruise_brake_over_kmh: 5.0, eco_under_kmh: 5.0, eco_over_kmh: 5.0, window_s: 10.0, max_iterations: 30 }
    }
}

/// What the truck does over a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriveMode {
    Cruise,
    Neutral,
    FullPower,
    Shift,
}

impl DriveMode {
    pub fn as_str(self) -> &'static str {
        match self {
            DriveMode::Cruise => "cruise",
            DriveMode::Neutral => "neutral",
            DriveMode::FullPower => "full_power",
            DriveMode::Shift => "shift",
        }
    }
}

/// A driver's command for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cmd {
    Neutral,
    FullPower,
    /// Requested wheel force, N.
    Force(f64),
}

/// A controller in the loop.
pub trait Driver {
    /// Command at position `s`, speed `v`, time `t` on a segment of `grade`.
    fn command(&mut self, truck: &Truck<'_>, s: f64, v: f64, t: f64, grade: f64) -> Cmd;
    /// Brake (hold the speed) when accelerating above this speed, m/s.
    fn brake_above_mps(&self) -> f64;
    /// Reference speed at `s` (for the trajectory), m/s.
    fn v_ref(&self, s: f64) -> f64;
}

/// Outcome of a closed-loop run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum RunStatus {
    /// Finished; `margin_s` = t_max − T (negative: late by that much).
    Finished { margin_s: f64 },
    /// The truck could not keep moving.
    Stalled { at_s_m: f64 },
}

/// Per-step trajectory of a run (values at the step's end; mode and gear of the step).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RunTrajectory {
    pub s_m: Vec<f64>,
    pub t_s: Vec<f64>,
    pub v_mps: Vec<f64>,
    pub v_ref_mps: Vec<f64>,
    pub gear: Vec<u32>,
    pub mode: Vec<DriveMode>,
    pub f_wheel_n: Vec<f64>,
    pub f_brake_n: Vec<f64>,
    /// Cumulative fuel, g.
    pub fuel_g: Vec<f64>,
}

/// A closed-loop run of one controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Run {
    pub name: String,
    pub status: RunStatus,
    pub time_limit_s: f64,
    pub trip_time_s: f64,
    pub distance_m: f64,
    pub fuel_g: f64,
    pub fuel_l_per_10km: f64,
    pub v_max_mps: f64,
    /// Set speed of a baseline.
    pub v_set_mps: Option<f64>,
    pub n_gear_changes: usize,
    pub brake_energy_j: f64,
    /// Count of neutral and full-power phases driven (runs of consecutive steps).
    pub n_neutral: usize,
    pub n_full_power: usize,
    pub trajectory: RunTrajectory,
}

impl Run {
    pub fn margin_s(&self) -> f64 {
        self.time_limit_s - self.trip_time_s
    }
}

/// Cruise gear rule (see module docs).
fn cruise_gear(tr: &Truck<'_>, v: f64, f_req: f64, current: usize, reserve: f64) -> Option<usize> {
    let n = tr.p.n_gears();
    let cover = |g: usize, r: f64| tr.full_load_force_n(g, v).is_some_and(|f| f_req <= (1.0 - r) * f);
    if current > 0 && cover(current, 0.0) {
        // upshift when a higher gear covers with reserve
        if let Some(g) = (current + 1..=n).rev().find(|&g| cover(g, reserve)) {
            return Some(g);
        }
        return Some(current);
    }
    (1..=n).rev().find(|&g| cover(g, reserve)).or_else(|| tr.full_power_gear(v, current))
}

/// Runs `driver` over `road` with `vehicle` from speed `v0` (m/s).
pub fn closed_loop(name: &str, vehicle: &Vehicle, road: &Road, driver: &mut dyn Driver, set: &ControllerSettings, v0: f64, time_limit_s: f64) -> crate::Result<Run> {
    set.validate()?;
    let tr = Truck::new(vehicle, set.full_power_tolerance)?;
    let p = tr.p;
    let r_w = p.wheel_radius_m();
    let len = road.length_m();
    let n_est = (len / set.ds_m) as usize + 2;
    let mut tj = RunTrajectory::default();
    for v in [&mut tj.s_m, &mut tj.t_s, &mut tj.v_mps, &mut tj.v_ref_mps, &mut tj.f_wheel_n, &mut tj.f_brake_n, &mut tj.fuel_g] {
        v.reserve(n_est);
    }
    let (mut s, mut v, mut t, mut fuel) = (0.0f64, v0, 0.0f64, 0.0f64);
    let mut gear = cruise_gear(&tr, v0, tr.resist_n(v0, road.grade_at(0.0)), 0, set.torque_reserve).unwrap_or(0);
    let mut pause_left = 0.0f64;
    let (mut n_shift, mut e_brake, mut v_max) = (0usize, 0.0f64, v0);
    let (mut n_neutral, mut n_fp) = (0usize, 0usize);
    let mut last_mode = DriveMode::Cruise;
    tj.s_m.push(0.0);
    tj.t_s.push(0.0);
    tj.v_mps.push(v0);
    tj.v_ref_mps.push(driver.v_ref(0.0));
    tj.gear.push(gear as u32);
    tj.mode.push(DriveMode::Cruise);
    tj.f_wheel_n.push(0.0);
    tj.f_brake_n.push(0.0);
    tj.fuel_g.push(0.0);
    let brake_above = driver.brake_above_mps();
    let mut status = None;
    while s < len - 1e-9 {
        let ds = set.ds_m.min(len - s);
        let grade = road.grade_at(s + 0.5 * ds);
        let cmd = driver.command(&tr, s, v, t, grade);
        let want = match cmd {
            Cmd::Neutral => Some(0),
            Cmd::FullPower => tr.full_power_gear(v, gear),
            Cmd::Force(f) => cruise_gear(&tr, v, f, gear, set.torque_reserve),
        };
        let want = want.or_else(|| (1..=p.n_gears()).rev().find(|&g| p.gear_feasible(g, v)));
        let Some(want) = want else {
            status = Some(RunStatus::Stalled { at_s_m: s });
            break;
        };
        if want != gear {
            if want == 0 {
                pause_left = 0.0;
            } else {
                pause_left = set.shift_pause_s;
                n_shift += 1;
            }
            gear = want;
        }
        let engaged = gear > 0 && pause_left <= 0.0;
        let m = tr.m_eff(if engaged { gear } else { 0 });
        // (wheel force, flywheel torque, engine speed) at speed vv
        let traction = |vv: f64| -> (f64, f64, f64) {
            if !engaged || !p.gear_feasible(gear, vv) {
                return (0.0, 0.0, 0.0);
            }
            let w = p.engine_speed_radps(gear, vv);
            let tmax = p.max_flywheel_torque_nm(w);
            let tfw = match cmd {
                Cmd::FullPower => tmax,
                Cmd::Force(f) => p.flywheel_torque_for_wheel_nm(gear, w, f * r_w).clamp(-p.drag_torque_nm(w), tmax),
                Cmd::Neutral => 0.0,
            };
            (p.wheel_torque_nm(gear, w, tfw) / r_w, tfw, w)
        };
        let mut vm = v;
        let mut v1 = v;
        let (mut fw, mut tfw, mut w, mut fb) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..3 {
            (fw, tfw, w) = traction(vm);
            let net = fw - tr.resist_n(vm, grade);
            fb = if vm >= brake_above && net > 0.0 { net.min(p.max_brake_force_n()) } else { 0.0 };
            let e1 = 0.5 * m * v * v + (net - fb) * ds;
            v1 = (2.0 * e1 / m).max(0.0).sqrt();
            vm = 0.5 * (v + v1);
        }
        if v1 < 0.5 {
            status = Some(RunStatus::Stalled { at_s_m: s });
            break;
        }
        let dt = 2.0 * ds / (v + v1);
        let rate = if engaged && w > 0.0 {
            p.fuel_rate_gps(w, tfw).unwrap_or_else(|| p.fuel_rate_gps(w, tfw.clamp(-p.drag_torque_nm(w), p.max_flywheel_torque_nm(w))).unwrap_or(0.0))
        } else if set.neutral_engine_off {
            0.0
        } else {
            p.idle_fuel_rate_gps()
        };
        fuel += rate * dt;
        e_brake += fb * ds;
        pause_left -= dt;
        s += ds;
        t += dt;
        v = v1;
        v_max = v_max.max(v);
        let mode = if gear == 0 {
            DriveMode::Neutral
        } else if !engaged {
            DriveMode::Shift
        } else if cmd == Cmd::FullPower {
            DriveMode::FullPower
        } else {
            DriveMode::Cruise
        };
        if mode != last_mode {
            match mode {
                DriveMode::Neutral => n_neutral += 1,
                DriveMode::FullPower => n_fp += 1,
                _ => {}
            }
        }
        if mode != DriveMode::Shift {
            last_mode = mode;
        }
        tj.s_m.push(s);
        tj.t_s.push(t);
        tj.v_mps.push(v);
        tj.v_ref_mps.push(driver.v_ref(s));
        tj.gear.push(gear as u32);
        tj.mode.push(mode);
        tj.f_wheel_n.push(fw);
        tj.f_brake_n.push(fb);
        tj.fuel_g.push(fuel);
    }
    let status = status.unwrap_or(RunStatus::Finished { margin_s: time_limit_s - t });
    let density = p.fuel_density_kg_per_l;
    Ok(Run {
        name: name.to_string(),
        status,
        time_limit_s,
        trip_time_s: t,
        distance_m: s,
        fuel_g: fuel,
        fuel_l_per_10km: if s > 0.0 { fuel / 1000.0 / density / (s / 10_000.0) } else { f64::NAN },
        v_max_mps: v_max,
        v_set_mps: None,
        n_gear_changes: n_shift,
        brake_energy_j: e_brake,
        n_neutral,
        n_full_power: n_fp,
        trajectory: tj,
    })
}

/// The look-ahead controller of 6.3.2 following `plan`.
pub struct Lookahead<'p> {
    plan: &'p Plan,
    set: ControllerSettings,
    /// Goal time at each plan node.
    t_goal: Vec<f64>,
}

impl<'p> Lookahead<'p> {
    pub fn new(plan: &'p Plan, set: &ControllerSettings) -> Self {
        let s_tot = *plan.s_m.last().unwrap_or(&1.0);
        let ahead = plan.trip_time_s - (plan.time_limit_s - set.finish_ahead_s);
        let t_goal = plan.s_m.iter().zip(&plan.t_s).map(|(&s, &t)| t - ahead * s / s_tot.max(1.0)).collect();
        Lookahead { plan, set: set.clone(), t_goal }
    }
    /// Goal position at time t.
    fn s_goal(&self, t: f64) -> f64 {
        super::interp(&self.t_goal, &self.plan.s_m, t)
    }
}

impl Driver for Lookahead<'_> {
    fn command(&mut self, tr: &Truck<'_>, s: f64, v: f64, t: f64, grade: f64) -> Cmd {
        if let Some(sec) = self.plan.section_at(s) {
            return match sec.kind {
                SectionKind::Neutral if v >= kmh_to_mps(self.set.v_min_kmh) => Cmd::Neutral,
                SectionKind::Neutral => self.track(tr, s, v, t, grade),
                // full power against the brake wastes fuel: at the brake band, hold the speed
                SectionKind::FullPower if v >= self.brake_above_mps() => self.track(tr, s, v, t, grade),
                SectionKind::FullPower => Cmd::FullPower,
            };
        }
        self.track(tr, s, v, t, grade)
    }
    fn brake_above_mps(&self) -> f64 {
        kmh_to_mps(self.set.v_max_kmh - self.set.brake_band_kmh)
    }
    fn v_ref(&self, s: f64) -> f64 {
        self.plan.v_at(s)
    }
}

impl Lookahead<'_> {
    /// Equation 6.10 (in force units).
    fn track(&self, tr: &Truck<'_>, s: f64, v: f64, t: f64, grade: f64) -> Cmd {
        let v_err_kmh = mps_to_kmh(self.plan.v_at(s) - v);
        let s_err = self.s_goal(t) - s;
        Cmd::Force(self.set.kp_n_per_kmh * v_err_kmh + self.set.kt_n_per_m * s_err + tr.resist_n(v, grade))
    }
}

/// Constant-speed cruise control with downhill speed control.
pub struct Cruise {
    pub v_set_mps: f64,
    pub kp_n_per_kmh: f64,
    pub brake_above_mps: f64,
}

impl Driver for Cruise {
    fn command(&mut self, tr: &Truck<'_>, _s: f64, v: f64, _t: f64, grade: f64) -> Cmd {
        Cmd::Force(self.kp_n_per_kmh * mps_to_kmh(self.v_set_mps - v) + tr.resist_n(v, grade))
    }
    fn brake_above_mps(&self) -> f64 {
        self.brake_above_mps
    }
    fn v_ref(&self, _s: f64) -> f64 {
        self.v_set_mps
    }
}

/// Cruise control with VECTO-style eco-roll.
pub struct EcoRoll {
    pub cruise: Cruise,
    pub under_mps: f64,
    pub rolling: bool,
}

impl Driver for EcoRoll {
    fn command(&mut self, tr: &Truck<'_>, s: f64, v: f64, t: f64, grade: f64) -> Cmd {
        let vs = self.cruise.v_set_mps;
        if self.rolling && v < vs - self.under_mps {
            self.rolling = false;
        } else if !self.rolling && tr.resist_n(v, grade) <= 0.0 && v >= vs - kmh_to_mps(1.0) {
            self.rolling = true;
        }
        if self.rolling { Cmd::Neutral } else { self.cruise.command(tr, s, v, t, grade) }
    }
    fn brake_above_mps(&self) -> f64 {
        self.cruise.brake_above_mps
    }
    fn v_ref(&self, _s: f64) -> f64 {
        self.cruise.v_set_mps
    }
}

/// Runs the look-ahead controller on `road` (which may differ from the plan's) with `vehicle`
/// (whose mass may differ from the plan's).
pub fn run_lookahead(plan: &Plan, vehicle: &Vehicle, road: &Road, set: &ControllerSettings) -> crate::Result<Run> {
    let mut d = Lookahead::new(plan, set);
    let t_max = road.length_m() / kmh_to_mps(plan.settings.v_mean_kmh);
    closed_loop("lookahead", vehicle, road, &mut d, set, plan.v_at(0.0), t_max)
}

/// Which baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Baseline {
    Cruise,
    EcoRoll,
}

/// Runs a baseline with v_set found by bisection so that 0 ≤ t_max − T ≤ window.
pub fn run_baseline(kind: Baseline, vehicle: &Vehicle, road: &Road, v_mean_kmh: f64, set: &ControllerSettings, bset: &BaselineSettings) -> crate::Result<Run> {
    let t_max = road.length_m() / kmh_to_mps(v_mean_kmh);
    let v_cap = kmh_to_mps(set.v_max_kmh - set.brake_band_kmh);
    let run_at = |vs: f64| -> crate::Result<Run> {
        let cruise = Cruise { v_set_mps: vs, kp_n_per_kmh: set.kp_n_per_kmh, brake_above_mps: 0.0 };
        let (name, mut run) = match kind {
            Baseline::Cruise => {
                let mut d = Cruise { brake_above_mps: (vs + kmh_to_mps(bset.cruise_brake_over_kmh)).min(v_cap), ..cruise };
                ("cruise", closed_loop("cruise", vehicle, road, &mut d, set, vs, t_max)?)
            }
            Baseline::EcoRoll => {
                let mut d = EcoRoll { cruise: Cruise { brake_above_mps: (vs + kmh_to_mps(bset.eco_over_kmh)).min(v_cap), ..cruise }, under_mps: kmh_to_mps(bset.eco_under_kmh), rolling: false };
                ("eco_roll", closed_loop("eco_roll", vehicle, road, &mut d, set, vs, t_max)?)
            }
        };
        run.name = name.to_string();
        run.v_set_mps = Some(vs);
        Ok(run)
    };
    let in_window = |r: &Run| matches!(r.status, RunStatus::Finished { .. }) && (0.0..=bset.window_s).contains(&r.margin_s());
    let (mut lo, mut hi) = (kmh_to_mps(v_mean_kmh), v_cap);
    let first = run_at(lo)?;
    if in_window(&first) {
        return Ok(first);
    }
    let top = run_at(hi)?;
    if top.margin_s() < 0.0 || in_window(&top) {
        return Ok(top);
    }
    if first.margin_s() > bset.window_s {
        // already too early at v_mean (a long downhill road): go slower
        (lo, hi) = (kmh_to_mps(v_mean_kmh * 0.8), lo);
    }
    let mut best = top;
    for _ in 0..bset.max_iterations {
        let mid = 0.5 * (lo + hi);
        let r = run_at(mid)?;
        if in_window(&r) {
            return Ok(r);
        }
        if r.margin_s() < 0.0 {
            lo = mid;
        } else {
            hi = mid;
            best = r;
        }
    }
    Ok(best)
}
