//! Look-ahead highway controller of thesis chapter 6 (the author's AAC2016 benchmark entry):
//! coast in neutral around downhills, full power around uphills, constant speed elsewhere.
//!
//! Where it sits: a [`Road`] (AAC2016 road CSV or synthetic) + a [`Vehicle`] with a powertrain
//! → [`precompute`] (section 6.3.1) → [`Plan`] (speed and time over distance, sections) →
//! [`control::run_lookahead`] (6.3.2–6.3.3, closed loop against the powertrain model) and the
//! baselines [`control::run_cruise`] / [`control::run_eco_roll`] → [`control::Run`]s;
//! `corridor optimize highway` writes them.
//!
//! # Pre-computation (6.3.1)
//!
//! F_env(s, v) below is the *resisting* force of 6.1–6.2 (rolling + air + gravity, positive
//! against motion; the powertrain's [`Powertrain::env_force_n`] with the sign flipped).
//! F_max(v) is the largest wheel force over the feasible gears at full load (computed from the
//! engine and gearbox model instead of the thesis' look-up table).
//!
//! 1. v = s_tot / t_max.
//! 2. Classify each road segment at v: uphill F_env > F_max (6.4), downhill F_env < 0 (6.5),
//!    flat otherwise (6.6). A hill is a maximal run of uphill (or downhill) segments.
//! 3. Energy centre s_c of each hill: ∫_start^s_c F = ∫_s_c^end F with F = F_env (6.7) or
//!    F_env − F_max (6.8).
//! 4. From s_c at speed v, integrate m c_m v dv/ds = F_t − F_env (5.1–5.2, in distance) with an
//!    adaptive Dormand–Prince RK5(4) ([`ode`], the method of `ode45`) backward to the point
//!    where the speed leaves v (start of the section) — neutral (F_t = 0, c_m of neutral) for
//!    downhills, full power for uphills. The section is then integrated forward from its start
//!    until the speed returns to v after the hill (its end); that forward profile is the
//!    reference. It is about symmetric around v (figure 6.3).
//! 5. Speed limit (figure 6.4): if the neutral profile from s_c would peak above
//!    v_max − `peak_below_limit_kmh`, the crossing point is moved later by bisection until the
//!    peak is just there, i.e. reached at the downhill's end. v_min (45 km/h): if the speed
//!    before a downhill would drop below v_min the crossing is moved earlier until it does not
//!    (v_min wins; the controller then brakes at the limit). Uphills: the lead-in peak is
//!    limited the same way; the uphill minimum is physics (full power), not constrained.
//! 6. Downshifts in uphills: the full-power gear (rule in [`control`]) is followed along the
//!    forward profile; each gear change sets the tractive force to zero for `shift_pause_s`
//!    (2 s, the benchmark's 0.5 s ramp down + 1 s synchronisation + 0.5 s ramp up).
//! 7. Overlaps: sections of the same kind that overlap are recomputed as one hill spanning
//!    both (thesis). Departures: a merged full-power hill whose profile runs into the speed
//!    limit (full power against the brake over the stretch between two climbs) is rejected;
//!    then, and for a neutral and a full-power section that overlap (a crest or a valley), both
//!    sections are kept and split where their profiles meet in the overlap ([`split_point`]).
//!    The thesis keeps only the more extreme of two different sections; at 40 t on the AAC2016
//!    road that dropped the full-power climb before most limited downhills, so the plan held v
//!    on grades where F_env > F_max and the truck entered the neutral section 10 km/h slow
//!    (down to 46 km/h at km 66, 14 s lost there). That rule is kept only when one section
//!    lies inside the other. A section ends after its hill as soon as the speed is back on v's
//!    side (a short hill whose profile hardly leaves v would otherwise run on to the next hill).
//! 8. Trip time T. Thesis: over the profile (constant v outside sections). Here, by default
//!    ([`PrecomputeSettings::simulate_time`]), T and the time reference t(s) come from a run of
//!    the online controller without its time term (K_t = 0) on the plan's own truck model: the
//!    ODE profiles do not see the controller's gear choice, its 2 s shift pauses outside
//!    sections, or cruise stretches the truck cannot hold, and the closed loop lost 6 s (40 t)
//!    to 32 s (60 t) against the ODE plan. Stop when 0 ≤ t_max − T ≤ 10 s; else
//!    v = (s_tot − s_dyn)/(t_target − t_dyn) with s_dyn the distance inside sections and
//!    t_dyn = T − (s_tot − s_dyn)/v (the section durations, for the ODE T). Departures:
//!    t_target = t_max − window/2 (the thesis divides by t_max itself), which aims at the middle
//!    of the window; once one v was late and one too early, a secant step inside that bracket
//!    (bisection if it falls outside the bracket's inner 80 %), since T(v) jumps where sections
//!    appear and the thesis' update then zigzags. At most 10 iterations; then the best
//!    trajectory (smallest non-negative margin, else largest margin) is kept and the status says
//!    so. If the v needed exceeds v_max − `peak_below_limit_kmh`, the status is `Infeasible`
//!    with the time missing (thesis 6.5: heavy trucks on hilly roads).
//!
//! Sections whose speed deviates less than `min_deviation_kmh` from v are dropped (they would
//! only toggle the gear; not in the thesis).

pub mod control;
pub mod ode;
pub mod road;

#[cfg(test)]
mod tests;

pub use road::Road;

use crate::vehicle::{Powertrain, Vehicle};
use crate::{kmh_to_mps, mps_to_kmh};
use ode::{Tol, Y};
use serde::{Deserialize, Serialize};

/// Settings of the pre-computation (thesis defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PrecomputeSettings {
    /// Required mean speed v_des, km/h (80); t_max = s_tot / v_des.
    pub v_mean_kmh: f64,
    /// Speed limit, km/h (91).
    pub v_max_kmh: f64,
    /// Lowest speed before a downhill, km/h (45).
    pub v_min_kmh: f64,
    /// Accepted window of t_max − T, s (10).
    pub window_s: f64,
    /// Maximum iterations on v (10).
    pub max_iterations: usize,
    /// A neutral section peaks this far below v_max ("slightly below"), km/h; equal to the
    /// controller's brake band (2).
    pub peak_below_limit_kmh: f64,
    /// Zero tractive force after each downshift in an uphill, s (2).
    pub shift_pause_s: f64,
    /// Full-power gear: the highest gear within this fraction of the largest wheel force (0.03).
    pub full_power_tolerance: f64,
    /// Sections deviating less than this from v are dropped, km/h (0.3).
    pub min_deviation_kmh: f64,
    /// Relative tolerance of the ODE integrator (1e-6).
    pub rtol: f64,
    /// Trip time T and the time reference t(s) from a simulation of the online controller
    /// (without its time term) on the plan's own truck model, instead of from the ODE profiles
    /// alone (true; see step 8 of the module docs).
    pub simulate_time: bool,
}

impl Default for PrecomputeSettings {
    fn default() -> Self {
        PrecomputeSettings {
            v_mean_kmh: 80.0,
            v_max_kmh: 91.0,
            v_min_kmh: 45.0,
            window_s: 10.0,
            max_iterations: 10,
            peak_below_limit_kmh: 2.0,
            shift_pause_s: 2.0,
            full_power_tolerance: 0.03,
            min_deviation_kmh: 0.3,
            rtol: 1e-6,
            simulate_time: true,
        }
    }
}

impl PrecomputeSettings {
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |w: &str, v: f64| Err(crate::Error::invalid(format!("heuristic setting {w}"), format!("{v}")));
        if !(self.v_mean_kmh > 0.0) {
            return bad("v_mean_kmh", self.v_mean_kmh);
        }
        if !(self.v_max_kmh - self.peak_below_limit_kmh > self.v_mean_kmh) {
            return bad("v_max_kmh (must exceed v_mean_kmh + peak_below_limit_kmh)", self.v_max_kmh);
        }
        if !(self.v_min_kmh > 0.0 && self.v_min_kmh < self.v_mean_kmh) {
            return bad("v_min_kmh", self.v_min_kmh);
        }
        if !(self.window_s > 0.0) {
            return bad("window_s", self.window_s);
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", 0.0);
        }
        if !(self.peak_below_limit_kmh >= 0.0) || !(self.shift_pause_s >= 0.0) || !(self.min_deviation_kmh >= 0.0) {
            return bad("peak_below_limit_kmh / shift_pause_s / min_deviation_kmh", f64::NAN);
        }
        if !(self.full_power_tolerance >= 0.0 && self.full_power_tolerance < 1.0) {
            return bad("full_power_tolerance", self.full_power_tolerance);
        }
        if !(self.rtol > 0.0 && self.rtol < 1e-2) {
            return bad("rtol", self.rtol);
        }
        Ok(())
    }
}

/// Kind of a pre-computed section.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SectionKind {
    /// Coasting in neutral around a downhill.
    Neutral,
    /// Full power around an uphill.
    FullPower,
}

impl SectionKind {
    pub fn as_str(self) -> &'static str {
        match self {
            SectionKind::Neutral => "neutral",
            SectionKind::FullPower => "full_power",
        }
    }
}

/// A section of coasting in neutral or full power, with its forward speed profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Section {
    pub kind: SectionKind,
    pub start_m: f64,
    pub end_m: f64,
    /// The hill (run of downhill/uphill segments) it was computed for.
    pub hill_start_m: f64,
    pub hill_end_m: f64,
    /// Energy centre s_c (6.7/6.8).
    pub centre_m: f64,
    /// Where the profile crosses v inside the hill (s_c unless limited).
    pub crossing_m: f64,
    /// Largest |v − v_c| on the profile, m/s.
    pub max_deviation_mps: f64,
    pub v_peak_mps: f64,
    pub v_low_mps: f64,
    /// The crossing was moved for the speed limit (figure 6.4).
    pub limited_by_v_max: bool,
    /// The crossing was moved for v_min.
    pub limited_by_v_min: bool,
    /// Forward profile: positions, speeds, time since the section start.
    pub s_m: Vec<f64>,
    pub v_mps: Vec<f64>,
    pub t_s: Vec<f64>,
}

impl Section {
    /// Cuts the section at `cut` (start < cut < end), keeping the part before.
    pub fn truncate_end(&mut self, cut: f64) {
        let k = self.s_m.partition_point(|&x| x < cut);
        let (v, t) = (self.v_at(cut), interp(&self.s_m, &self.t_s, cut));
        self.s_m.truncate(k);
        self.v_mps.truncate(k);
        self.t_s.truncate(k);
        self.s_m.push(cut);
        self.v_mps.push(v);
        self.t_s.push(t);
        self.end_m = cut;
        self.update_extremes();
    }
    /// Cuts the section at `cut`, keeping the part after (time restarts at 0).
    pub fn truncate_start(&mut self, cut: f64) {
        let k = self.s_m.partition_point(|&x| x <= cut);
        let (v, t0) = (self.v_at(cut), interp(&self.s_m, &self.t_s, cut));
        let mut s_m = vec![cut];
        let mut v_mps = vec![v];
        let mut t_s = vec![0.0];
        s_m.extend_from_slice(&self.s_m[k..]);
        v_mps.extend_from_slice(&self.v_mps[k..]);
        t_s.extend(self.t_s[k..].iter().map(|t| t - t0));
        (self.s_m, self.v_mps, self.t_s) = (s_m, v_mps, t_s);
        self.start_m = cut;
        self.update_extremes();
    }
    fn update_extremes(&mut self) {
        self.v_peak_mps = self.v_mps.iter().cloned().fold(0.0, f64::max);
        self.v_low_mps = self.v_mps.iter().cloned().fold(f64::INFINITY, f64::min);
    }
    pub fn duration_s(&self) -> f64 {
        *self.t_s.last().unwrap_or(&0.0)
    }
    /// Profile speed at `s` (linear).
    pub fn v_at(&self, s: f64) -> f64 {
        interp(&self.s_m, &self.v_mps, s)
    }
}

/// Status of the iteration on v.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum PlanStatus {
    /// 0 ≤ t_max − T ≤ window after `iterations`.
    Converged { iterations: usize },
    /// Not in the window after the maximum number of iterations; the best trajectory is kept.
    NotConverged { iterations: usize, margin_s: f64 },
    /// The constant speed needed exceeds v_max − peak_below_limit; `margin_s` < 0 is the
    /// time by which the plan misses t_max.
    Infeasible { iterations: usize, v_needed_kmh: f64, margin_s: f64 },
}

/// The result of the pre-computation: the reference for the online controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub status: PlanStatus,
    /// Constant speed v on flat parts, m/s.
    pub v_cruise_mps: f64,
    pub time_limit_s: f64,
    pub trip_time_s: f64,
    /// Grid (road nodes and section ends), reference speed and time.
    pub s_m: Vec<f64>,
    pub v_mps: Vec<f64>,
    pub t_s: Vec<f64>,
    pub sections: Vec<Section>,
    /// v of each iteration and its margin t_max − T, (km/h, s).
    pub history: Vec<(f64, f64)>,
    pub settings: PrecomputeSettings,
}

impl Plan {
    pub fn margin_s(&self) -> f64 {
        self.time_limit_s - self.trip_time_s
    }
    /// Reference speed at `s`.
    pub fn v_at(&self, s: f64) -> f64 {
        interp(&self.s_m, &self.v_mps, s)
    }
    /// Reference time at `s`.
    pub fn t_at(&self, s: f64) -> f64 {
        interp(&self.s_m, &self.t_s, s)
    }
    /// The section containing `s`, if any.
    pub fn section_at(&self, s: f64) -> Option<&Section> {
        let k = self.sections.partition_point(|x| x.end_m <= s);
        self.sections.get(k).filter(|x| x.start_m <= s)
    }
    /// Count of sections by kind: (neutral, full power).
    pub fn counts(&self) -> (usize, usize) {
        let n = self.sections.iter().filter(|x| x.kind == SectionKind::Neutral).count();
        (n, self.sections.len() - n)
    }
}

/// Linear interpolation on increasing `xs` (clamped).
pub fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let k = xs.partition_point(|&a| a <= x);
    if k == 0 {
        return ys[0];
    }
    if k >= xs.len() {
        return ys[xs.len() - 1];
    }
    let (x0, x1) = (xs[k - 1], xs[k]);
    let w = if x1 > x0 { (x - x0) / (x1 - x0) } else { 0.0 };
    ys[k - 1] + w * (ys[k] - ys[k - 1])
}

/// The powertrain seen by the heuristic: resisting force, full-load wheel force, gear rules.
#[derive(Debug, Clone, Copy)]
pub struct Truck<'a> {
    pub p: &'a Powertrain,
    /// Full-power gear tolerance (see [`PrecomputeSettings::full_power_tolerance`]).
    pub fp_tol: f64,
}

impl<'a> Truck<'a> {
    pub fn new(vehicle: &'a Vehicle, fp_tol: f64) -> crate::Result<Truck<'a>> {
        let p = vehicle.powertrain.as_ref().ok_or_else(|| crate::Error::invalid("vehicle", format!("preset `{}` has no powertrain (the highway controller needs one)", vehicle.name)))?;
        Ok(Truck { p, fp_tol })
    }
    /// F_env(s, v) of 6.1, resisting positive, N.
    pub fn resist_n(&self, v: f64, grade: f64) -> f64 {
        -self.p.env_force_n(v, grade)
    }
    /// Full-load wheel force in `gear` at `v`; `None` if the gear is infeasible.
    pub fn full_load_force_n(&self, gear: usize, v: f64) -> Option<f64> {
        if gear == 0 || !self.p.gear_feasible(gear, v) {
            return None;
        }
        let w = self.p.engine_speed_radps(gear, v);
        let t = self.p.max_flywheel_torque_nm(w);
        Some(self.p.wheel_torque_nm(gear, w, t) / self.p.wheel_radius_m())
    }
    /// F_max(v): the largest full-load wheel force over feasible gears (0 if none).
    pub fn f_max_n(&self, v: f64) -> f64 {
        (1..=self.p.n_gears()).filter_map(|g| self.full_load_force_n(g, v)).fold(0.0, f64::max)
    }
    /// Full-power gear rule: the highest feasible gear whose full-load wheel force is within
    /// `fp_tol` of F_max(v); the current gear is kept while it qualifies. `None`: no gear.
    pub fn full_power_gear(&self, v: f64, current: usize) -> Option<usize> {
        let fmax = self.f_max_n(v);
        let ok = |g: usize| self.full_load_force_n(g, v).is_some_and(|f| f >= (1.0 - self.fp_tol) * fmax && f > 0.0);
        if current > 0 && ok(current) {
            return Some(current);
        }
        (1..=self.p.n_gears()).rev().find(|&g| ok(g))
    }
    /// m c_m for `gear` (0 = neutral), kg.
    pub fn m_eff(&self, gear: usize) -> f64 {
        self.p.mass_kg() * self.p.mass_factor(gear)
    }
}

/// How the tractive force is set in a pass.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Drive {
    Neutral,
    FullPower,
}

/// A pass of the ODE (see [`Pre::pass`]).
struct PassOut {
    s: Vec<f64>,
    v: Vec<f64>,
    t: Vec<f64>,
    /// Where the stop condition ended it (`None`: road end or length limit).
    stop_m: Option<f64>,
}

/// Stop condition: given the previous and current (s, v), returns the interpolated stop
/// position.
type StopFn<'b> = dyn FnMut(f64, f64, f64, f64) -> Option<f64> + 'b;

struct Pre<'a> {
    truck: Truck<'a>,
    road: &'a Road,
    set: &'a PrecomputeSettings,
    tol: Tol,
}

/// How far below v_min a section's profile may dip through numerical error, m/s (0.1 km/h).
const V_MIN_SLACK_MPS: f64 = 0.1 / 3.6;

/// Longest a single pass may run, m.
const MAX_PASS_M: f64 = 30_000.0;

impl<'a> Pre<'a> {
    /// Integrates from (s0, v0) in direction `dir` (±1) under `drive`; the speed is capped at
    /// `cap` (braking) going forward; `pauses`: zero force for `shift_pause_s` after each
    /// gear change. Ends at `stop`, at the road end, or after `MAX_PASS_M`.
    fn pass(&self, drive: Drive, dir: f64, s0: f64, v0: f64, cap: f64, pauses: bool, stop: &mut StopFn<'_>) -> PassOut {
        let road = self.road;
        let tr = self.truck;
        let mut out = PassOut { s: vec![s0], v: vec![v0], t: vec![0.0], stop_m: None };
        let mut s = s0;
        let mut y: Y = [v0, 0.0];
        let mut gear = if drive == Drive::FullPower { tr.full_power_gear(v0, 0).unwrap_or(0) } else { 0 };
        let mut pause_until = f64::NEG_INFINITY;
        let mut h = 12.0;
        let len = road.length_m();
        let mut seg = if dir > 0.0 { road.segment_at(s0) } else { road.segment_at((s0 - 1e-9).max(0.0)) };
        loop {
            if (s - s0).abs() > MAX_PASS_M {
                return out;
            }
            let (a, b) = (road.s_m[seg], road.s_m[seg + 1]);
            let x1 = if dir > 0.0 { b } else { a };
            if (dir > 0.0 && s >= len - 1e-9) || (dir < 0.0 && s <= 1e-9) {
                return out;
            }
            let grade = road.grade[seg];
            let in_pause = y[1] < pause_until;
            let g_now = if in_pause { 0 } else { gear };
            let f_trac = move |v: f64| -> f64 {
                match (drive, g_now) {
                    (Drive::FullPower, g) if g > 0 => tr.full_load_force_n(g, v).unwrap_or(0.0),
                    _ => 0.0,
                }
            };
            let m = tr.m_eff(if drive == Drive::FullPower { g_now } else { 0 });
            let rhs = |_x: f64, y: &Y| -> Y {
                let v = y[0].max(0.5);
                let mut acc = (f_trac(v) - tr.resist_n(v, grade)) / m;
                if dir > 0.0 && v >= cap && acc > 0.0 {
                    acc = 0.0;
                }
                [acc / v, 1.0 / v]
            };
            let (mut sp, mut vp) = (s, y[0]);
            let mut stopped_at: Option<f64> = None;
            let mut regear = false;
            let mut stepper = |x: f64, yy: &Y| -> bool {
                let v = if dir > 0.0 { yy[0].min(cap.max(yy[0].min(cap))) } else { yy[0] };
                out.s.push(x);
                out.v.push(v);
                out.t.push(yy[1]);
                if let Some(sx) = stop(sp, vp, x, v) {
                    stopped_at = Some(sx);
                    return false;
                }
                if v < 0.5 {
                    stopped_at = None;
                    return false;
                }
                sp = x;
                vp = v;
                if drive == Drive::FullPower {
                    if in_pause && yy[1] >= pause_until {
                        regear = true;
                        return false;
                    }
                    if !in_pause {
                        let g = tr.full_power_gear(v, gear).unwrap_or(0);
                        if g != gear {
                            regear = true;
                            return false;
                        }
                    }
                }
                true
            };
            let (xe, ye, early, hn) = ode::integrate(&rhs, s, x1, y, h, self.tol, &mut stepper);
            h = hn.clamp(0.5, 50.0);
            s = xe;
            y = ye;
            if dir > 0.0 {
                y[0] = y[0].min(cap.max(v0.min(cap)));
            }
            if let Some(sx) = stopped_at {
                out.stop_m = Some(sx);
                return out;
            }
            if early && !regear {
                // speed collapsed
                return out;
            }
            if regear {
                let v = y[0];
                if y[1] >= pause_until && in_pause {
                    // pause over: engage the gear chosen for the current speed
                    gear = tr.full_power_gear(v, gear).unwrap_or(gear);
                } else {
                    let g = tr.full_power_gear(v, gear).unwrap_or(0);
                    if pauses && dir > 0.0 && gear != 0 && g != 0 {
                        pause_until = y[1] + self.set.shift_pause_s;
                    }
                    gear = g;
                }
                continue;
            }
            // segment finished
            if dir > 0.0 {
                if seg + 1 >= road.grade.len() {
                    return out;
                }
                seg += 1;
            } else {
                if seg == 0 {
                    return out;
                }
                seg -= 1;
            }
        }
    }

    fn integrand(&self, kind: SectionKind, i: usize, v: f64) -> f64 {
        let f = self.truck.resist_n(v, self.road.grade[i]);
        match kind {
            SectionKind::Neutral => f,
            SectionKind::FullPower => f - self.truck.f_max_n(v),
        }
    }

    /// Energy centre (6.7/6.8) of the hill spanning segments `i0..=i1`.
    fn centre(&self, kind: SectionKind, i0: usize, i1: usize, v: f64) -> f64 {
        let vals: Vec<f64> = (i0..=i1).map(|i| self.integrand(kind, i, v) * (self.road.s_m[i + 1] - self.road.s_m[i])).collect();
        let total: f64 = vals.iter().sum();
        let half = total / 2.0;
        let mut acc = 0.0;
        for (k, w) in vals.iter().enumerate() {
            let i = i0 + k;
            let next = acc + w;
            if (half - acc) * (half - next) <= 0.0 && *w != 0.0 {
                let frac = ((half - acc) / w).clamp(0.0, 1.0);
                return self.road.s_m[i] + frac * (self.road.s_m[i + 1] - self.road.s_m[i]);
            }
            acc = next;
        }
        0.5 * (self.road.s_m[i0] + self.road.s_m[i1 + 1])
    }

    fn drive(kind: SectionKind) -> Drive {
        match kind {
            SectionKind::Neutral => Drive::Neutral,
            SectionKind::FullPower => Drive::FullPower,
        }
    }

    /// Backward from the crossing (s_x, v): the section start and the extreme speed of the
    /// lead-in (min for neutral, max for full power).
    fn lead_in(&self, kind: SectionKind, s_x: f64, v: f64) -> (f64, f64) {
        let neutral = kind == SectionKind::Neutral;
        let mut first = true;
        let mut stop = |sp: f64, vp: f64, s: f64, vv: f64| -> Option<f64> {
            let crossed = if neutral { vp < v && vv >= v } else { vp > v && vv <= v };
            let away = if neutral { vv > v } else { vv < v };
            if first && away {
                return Some(sp);
            }
            first = false;
            if crossed {
                let w = (v - vp) / (vv - vp);
                return Some(sp + w * (s - sp));
            }
            None
        };
        let out = self.pass(Self::drive(kind), -1.0, s_x, v, f64::INFINITY, false, &mut stop);
        let ext = if neutral { out.v.iter().cloned().fold(f64::INFINITY, f64::min) } else { out.v.iter().cloned().fold(0.0, f64::max) };
        (out.stop_m.unwrap_or(*out.s.last().unwrap()), ext)
    }

    /// Forward from the crossing (s_x, v) without cap: the extreme speed of the tail (peak for
    /// neutral).
    fn tail_extreme(&self, kind: SectionKind, s_x: f64, v: f64, hill_end: f64) -> f64 {
        let neutral = kind == SectionKind::Neutral;
        let mut stop = |_sp: f64, vp: f64, s: f64, vv: f64| -> Option<f64> {
            let turning = if neutral { vv < vp } else { vv > vp };
            if s > hill_end && turning {
                return Some(s);
            }
            if (neutral && vv < v && s > hill_end) || (!neutral && vv > v && s > hill_end) {
                return Some(s);
            }
            None
        };
        let out = self.pass(Self::drive(kind), 1.0, s_x, v, f64::INFINITY, false, &mut stop);
        if neutral { out.v.iter().cloned().fold(0.0, f64::max) } else { out.v.iter().cloned().fold(f64::INFINITY, f64::min) }
    }

    /// The section for the hill on segments `i0..=i1` at cruise speed `v`.
    fn section(&self, kind: SectionKind, i0: usize, i1: usize, v: f64) -> Option<Section> {
        let (a, b) = (self.road.s_m[i0], self.road.s_m[i1 + 1]);
        let sc = self.centre(kind, i0, i1, v);
        let v_top = kmh_to_mps(self.set.v_max_kmh - self.set.peak_below_limit_kmh);
        let v_min = kmh_to_mps(self.set.v_min_kmh);
        let mut s_x = sc;
        let (mut lim_max, mut lim_min) = (false, false);
        let bisect = |lo: f64, hi: f64, ok_at_lo: bool, f: &dyn Fn(f64) -> bool| -> f64 {
            // f(x) true on one side; returns the boundary, on the `ok` side
            let (mut lo, mut hi) = (lo, hi);
            for _ in 0..30 {
                let m = 0.5 * (lo + hi);
                if f(m) == ok_at_lo { lo = m } else { hi = m }
                if hi - lo < 0.5 {
                    break;
                }
            }
            if ok_at_lo { lo } else { hi }
        };
        match kind {
            SectionKind::Neutral => {
                if self.tail_extreme(kind, s_x, v, b) > v_top {
                    lim_max = true;
                    // later crossing → lower peak; find the earliest crossing with peak ≤ v_top
                    let ok = |x: f64| self.tail_extreme(kind, x, v, b) <= v_top;
                    s_x = bisect(s_x, b, false, &ok);
                }
                if self.lead_in(kind, s_x, v).1 < v_min {
                    lim_min = true;
                    let ok = |x: f64| self.lead_in(kind, x, v).1 >= v_min;
                    s_x = bisect(a, s_x, true, &ok);
                }
            }
            SectionKind::FullPower => {
                if self.lead_in(kind, s_x, v).1 > v_top {
                    lim_max = true;
                    let ok = |x: f64| self.lead_in(kind, x, v).1 <= v_top;
                    s_x = bisect(a, s_x, true, &ok);
                }
            }
        }
        let (s0, _) = self.lead_in(kind, s_x, v);
        let neutral = kind == SectionKind::Neutral;
        let eps = 0.01;
        let mut seen = false;
        let tail_max = b + 20_000.0;
        let mut stop = |sp: f64, vp: f64, s: f64, vv: f64| -> Option<f64> {
            if s > tail_max {
                return Some(s);
            }
            if neutral && vv > v + eps || !neutral && vv < v - eps {
                seen = true;
            }
            let back = if neutral { vp > v && vv <= v } else { vp < v && vv >= v };
            if seen && back && s > s_x.min(b) {
                let w = (v - vp) / (vv - vp);
                return Some(sp + w * (s - sp));
            }
            // a short hill whose profile never got past v by more than eps: the section ends
            // after the hill as soon as the speed is back on v's side, not kilometres later
            // at the next hill (full power would otherwise run on into the speed limit)
            let on_far = if neutral { vv <= v } else { vv >= v };
            if !seen && s > b && on_far {
                return Some(s);
            }
            None
        };
        let cap = if neutral { v_top.max(v) } else { v_top.max(v) };
        let out = self.pass(Self::drive(kind), 1.0, s0, v, cap, true, &mut stop);
        let end = out.stop_m.unwrap_or(*out.s.last().unwrap());
        if end > tail_max - 1.0 {
            return None;
        }
        // trim the last sample to the crossing
        let mut s_m = out.s;
        let mut v_mps = out.v;
        let mut t_s = out.t;
        if let (Some(&sl), Some(&vl), Some(&tl)) = (s_m.last(), v_mps.last(), t_s.last())
            && sl > end
            && s_m.len() >= 2
        {
            let k = s_m.len() - 2;
            let w = ((end - s_m[k]) / (sl - s_m[k])).clamp(0.0, 1.0);
            let last = s_m.len() - 1;
            s_m[last] = end;
            v_mps[last] = v_mps[k] + w * (vl - v_mps[k]);
            t_s[last] = t_s[k] + w * (tl - t_s[k]);
        }
        if s_m.len() < 2 || !(end > s0) {
            return None;
        }
        let v_peak = v_mps.iter().cloned().fold(0.0, f64::max);
        let v_low = v_mps.iter().cloned().fold(f64::INFINITY, f64::min);
        let dev = (v_peak - v).max(v - v_low);
        if mps_to_kmh(dev) < self.set.min_deviation_kmh {
            return None;
        }
        // v_min (45 km/h) bounds every section, not only the lead-in of a downhill: a full-power
        // climb whose integrated profile collapses below it (gear hunting with shift pauses on a
        // long grade) is no usable plan; the controller cruises over that hill instead. A
        // section whose crossing was bisected onto the v_min boundary lands on v_min only up to
        // the bisection (0.5 m) and ODE tolerances: V_MIN_SLACK_MPS keeps it from vanishing
        // (which made T(v) jump by ~50 s at 40 t on the AAC2016 road).
        if v_low < v_min - V_MIN_SLACK_MPS {
            return None;
        }
        Some(Section {
            kind,
            start_m: s0,
            end_m: end,
            hill_start_m: a,
            hill_end_m: b,
            centre_m: sc,
            crossing_m: s_x,
            max_deviation_mps: dev,
            v_peak_mps: v_peak,
            v_low_mps: v_low,
            limited_by_v_max: lim_max,
            limited_by_v_min: lim_min,
            s_m,
            v_mps,
            t_s,
        })
    }

    /// Hills at cruise speed v (6.4–6.6): (kind, first segment, last segment).
    fn hills(&self, v: f64) -> Vec<(SectionKind, usize, usize)> {
        let fmax = self.truck.f_max_n(v);
        let class = |i: usize| {
            let f = self.truck.resist_n(v, self.road.grade[i]);
            if f > fmax {
                Some(SectionKind::FullPower)
            } else if f < 0.0 {
                Some(SectionKind::Neutral)
            } else {
                None
            }
        };
        let mut out = Vec::new();
        let n = self.road.grade.len();
        let mut i = 0;
        while i < n {
            if let Some(k) = class(i) {
                let mut j = i;
                while j + 1 < n && class(j + 1) == Some(k) {
                    j += 1;
                }
                out.push((k, i, j));
                i = j + 1;
            } else {
                i += 1;
            }
        }
        out
    }

    /// Sections at cruise speed v, overlaps resolved (step 7).
    fn sections(&self, v: f64) -> Vec<Section> {
        let v_top = kmh_to_mps(self.set.v_max_kmh - self.set.peak_below_limit_kmh);
        let seg_of = |s: f64| self.road.segment_at(s);
        let mut secs: Vec<(usize, usize, Section)> = self.hills(v).into_iter().filter_map(|(k, i0, i1)| self.section(k, i0, i1, v).map(|s| (i0, i1, s))).collect();
        secs.sort_by(|a, b| a.2.start_m.total_cmp(&b.2.start_m));
        let mut guard = 0;
        loop {
            guard += 1;
            let Some(k) = (0..secs.len().saturating_sub(1)).find(|&k| secs[k + 1].2.start_m < secs[k].2.end_m) else { break };
            if guard > 10_000 {
                break;
            }
            let (ka, kb) = (secs[k].2.kind, secs[k + 1].2.kind);
            if ka == kb {
                let (i0, i1) = (secs[k].0.min(secs[k + 1].0), secs[k].1.max(secs[k + 1].1));
                // A merged full-power hill spans the flat or downhill stretch between its two
                // climbs; full power there can run into the speed limit, i.e. full power against
                // the brake. Such a merge is no plan: keep the two sections, split where their
                // profiles meet (as for sections of different kinds).
                let merged = self.section(ka, i0, i1, v).filter(|m| ka == SectionKind::Neutral || m.v_peak_mps < v_top - 1e-3);
                match merged {
                    Some(m) => {
                        secs.splice(k..=k + 1, [(i0, i1, m)]);
                    }
                    None => match split_point(&secs[k].2, &secs[k + 1].2) {
                        Some(cut) => {
                            secs[k].2.truncate_end(cut);
                            secs[k + 1].2.truncate_start(cut);
                        }
                        None => {
                            secs.remove(k + 1);
                        }
                    },
                }
                secs.sort_by(|a, b| a.2.start_m.total_cmp(&b.2.start_m));
            } else if let Some(cut) = split_point(&secs[k].2, &secs[k + 1].2) {
                // A crest (full power, then neutral) or a valley (neutral, then full power): both
                // sections are needed — dropping the full-power one leaves a stretch where the
                // plan holds v although F_env > F_max. Switch where the two profiles meet.
                secs[k].2.truncate_end(cut);
                secs[k + 1].2.truncate_start(cut);
            } else {
                // one inside the other: the thesis' rule, the more extreme deviation wins
                let drop = if secs[k].2.max_deviation_mps >= secs[k + 1].2.max_deviation_mps { k + 1 } else { k };
                secs.remove(drop);
            }
        }
        let _ = seg_of;
        // a split can leave a section with nothing left of it
        secs.into_iter().map(|x| x.2).filter(|x| x.end_m > x.start_m + 1e-6).collect()
    }
}

/// Where two overlapping sections of different kinds (`a` starting first) switch: in the overlap
/// `[b.start, a.end]`, the first point where the profiles meet (sign change of v_a − v_b), else
/// the point where they are closest. `None` if `b` ends inside `a` (no clean split).
fn split_point(a: &Section, b: &Section) -> Option<f64> {
    let (lo, hi) = (b.start_m.max(a.start_m), a.end_m);
    if !(b.end_m > hi) || !(hi > lo) {
        return None;
    }
    let n = (((hi - lo) / 4.0).ceil() as usize).max(1);
    let d = |x: f64| a.v_at(x) - b.v_at(x);
    let mut best = (f64::INFINITY, lo);
    let mut prev = (lo, d(lo));
    if prev.1 == 0.0 {
        return Some(lo);
    }
    for i in 1..=n {
        let x = lo + (hi - lo) * i as f64 / n as f64;
        let dx = d(x);
        if dx.signum() != prev.1.signum() {
            let w = prev.1 / (prev.1 - dx);
            return Some(prev.0 + w * (x - prev.0));
        }
        if dx.abs() < best.0 {
            best = (dx.abs(), x);
        }
        prev = (x, dx);
    }
    if d(lo).abs() < best.0 { Some(lo) } else { Some(best.1) }
}

/// The pre-computation of section 6.3.1 on `road` for `vehicle` (which needs a powertrain),
/// simulating the online controller with default settings (speed limits, shift pause and
/// full-power rule taken from `set`).
pub fn precompute(vehicle: &Vehicle, road: &Road, set: &PrecomputeSettings) -> crate::Result<Plan> {
    let ctrl = control::ControllerSettings { v_max_kmh: set.v_max_kmh, v_min_kmh: set.v_min_kmh, shift_pause_s: set.shift_pause_s, full_power_tolerance: set.full_power_tolerance, ..Default::default() };
    precompute_for(vehicle, road, set, &ctrl)
}

/// Replaces the plan's time reference and trip time by a closed-loop run of the look-ahead
/// controller without its time term (K_t = 0) on `vehicle`. Returns `false` (plan unchanged) if
/// that run stalls.
fn simulate_time(plan: &mut Plan, vehicle: &Vehicle, road: &Road, ctrl: &control::ControllerSettings) -> crate::Result<bool> {
    let cs = control::ControllerSettings { kt_n_per_m: 0.0, ..ctrl.clone() };
    let run = control::run_lookahead(plan, vehicle, road, &cs)?;
    if !matches!(run.status, control::RunStatus::Finished { .. }) {
        return Ok(false);
    }
    let tj = &run.trajectory;
    for (t, &x) in plan.t_s.iter_mut().zip(&plan.s_m) {
        *t = interp(&tj.s_m, &tj.t_s, x);
    }
    plan.trip_time_s = run.trip_time_s;
    Ok(true)
}

/// [`precompute`] with the online controller's settings `ctrl` (used when
/// [`PrecomputeSettings::simulate_time`]).
pub fn precompute_for(vehicle: &Vehicle, road: &Road, set: &PrecomputeSettings, ctrl: &control::ControllerSettings) -> crate::Result<Plan> {
    set.validate()?;
    if road.grade.is_empty() {
        return Err(crate::Error::invalid("road", "empty"));
    }
    let truck = Truck::new(vehicle, set.full_power_tolerance)?;
    let pre = Pre { truck, road, set, tol: Tol { rtol: set.rtol, atol: 1e-6 } };
    let s_tot = road.length_m();
    let t_max = s_tot / kmh_to_mps(set.v_mean_kmh);
    let t_target = t_max - set.window_s / 2.0;
    let v_top = kmh_to_mps(set.v_max_kmh - set.peak_below_limit_kmh);
    let mut v = s_tot / t_max;
    let mut best: Option<Plan> = None;
    let mut history = Vec::new();
    let better = |m: f64, b: f64| if m >= 0.0 && b >= 0.0 { m < b } else { m > b };
    // bracket of v: (largest v found late, smallest v found too early)
    let (mut v_late, mut v_early) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut m_late, mut m_early) = (f64::NAN, f64::NAN);
    for it in 1..=set.max_iterations {
        let sections = pre.sections(v);
        let mut plan = assemble(road, v, t_max, sections, set.clone(), PlanStatus::Converged { iterations: it });
        if set.simulate_time {
            simulate_time(&mut plan, vehicle, road, ctrl)?;
        }
        let margin = plan.margin_s();
        history.push((mps_to_kmh(v), margin));
        if margin < -1e-6 && v > v_late {
            (v_late, m_late) = (v, margin);
        } else if margin > set.window_s && v < v_early {
            (v_early, m_early) = (v, margin);
        }
        let s_dyn: f64 = plan.sections.iter().map(|x| x.end_m - x.start_m).sum();
        // time outside constant-v stretches: the section durations for the ODE profiles, and
        // everything the simulation loses or gains beyond (s_tot − s_dyn)/v
        let t_dyn = plan.trip_time_s - (s_tot - s_dyn) / v;
        if best.as_ref().is_none_or(|b| better(margin, b.margin_s())) {
            best = Some(plan);
        }
        if (-1e-6..=set.window_s).contains(&margin) {
            let mut p = best.take().unwrap();
            p.status = PlanStatus::Converged { iterations: it };
            p.history = history;
            return Ok(p);
        }
        let mut v_new = if t_target - t_dyn > 0.0 { (s_tot - s_dyn) / (t_target - t_dyn) } else { f64::INFINITY };
        // The thesis' update assumes that only the constant-v stretches respond to v; sections
        // also change with v (F_max(v), limits), so it can zigzag. Once v is bracketed (one v
        // late, one too early), take the secant for the middle of the window instead, kept in
        // the inner 80 % of the bracket, else bisect (T(v) has jumps where sections appear).
        if v_late.is_finite() && v_early.is_finite() {
            let w = (set.window_s / 2.0 - m_late) / (m_early - m_late);
            let inner = 0.1..=0.9;
            v_new = if inner.contains(&w) { v_late + w * (v_early - v_late) } else { 0.5 * (v_late + v_early) };
        }
        if v_new > v_top {
            if v >= v_top - 1e-9 {
                let mut p = best.take().unwrap();
                let m = p.margin_s();
                p.status = PlanStatus::Infeasible { iterations: it, v_needed_kmh: mps_to_kmh(v_new), margin_s: m };
                p.history = history;
                return Ok(p);
            }
            v = v_top;
        } else {
            v = v_new;
        }
    }
    let mut p = best.unwrap();
    let m = p.margin_s();
    p.status = PlanStatus::NotConverged { iterations: set.max_iterations, margin_s: m };
    p.history = history;
    Ok(p)
}

/// Builds the reference speed and time over the road from v and the sections.
fn assemble(road: &Road, v: f64, t_max: f64, sections: Vec<Section>, settings: PrecomputeSettings, status: PlanStatus) -> Plan {
    let mut s: Vec<f64> = road.s_m.clone();
    for x in &sections {
        s.extend(x.s_m.iter().cloned().filter(|&p| p >= 0.0 && p <= road.length_m()));
    }
    s.sort_by(f64::total_cmp);
    s.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    let mut vv = Vec::with_capacity(s.len());
    let mut k = 0;
    for &p in &s {
        while k < sections.len() && sections[k].end_m < p {
            k += 1;
        }
        let val = match sections.get(k) {
            Some(x) if x.start_m <= p && p <= x.end_m => x.v_at(p),
            _ => v,
        };
        vv.push(val);
    }
    let mut t = vec![0.0; s.len()];
    for i in 1..s.len() {
        t[i] = t[i - 1] + 2.0 * (s[i] - s[i - 1]) / (vv[i] + vv[i - 1]).max(1e-6);
    }
    let trip = *t.last().unwrap();
    Plan { status, v_cruise_mps: v, time_limit_s: t_max, trip_time_s: trip, s_m: s, v_mps: vv, t_s: t, sections, history: vec![], settings }
}
