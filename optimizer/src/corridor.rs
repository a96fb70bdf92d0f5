//! The driving corridor v_lo(s) ≤ v(s) ≤ v_hi(s) (thesis section 3.3.1, eq. 3.3; the bound
//! after a rise from sections 3.3.1, 4.5 and 5.2).
//!
//! Where it sits: `ReferenceCycle` ([`crate::cycle`]) + deceleration statistics
//! ([`crate::stats::DecelTable`], eqs. 3.4–3.5) + a truck ([`crate::force::ForceModel`]) →
//! [`build_corridor`] → [`CorridorBuild`] (the [`Corridor`] on a uniform grid of `ds_m`, every
//! statistics fallback used, every place the truck cannot follow it). The pipeline writes it as
//! the `corridor` table; DP, PMP, MPC and the heuristic read it.
//!
//! # Construction (DESIGN.md "Corridor")
//!
//! 1. **Constant sections** (3.3): v_r − v∆ ≤ v ≤ v_r + v∆. The lower bound is floored at the
//!    stop speed (0 in chapters 3–4; 10 km/h in chapter 5, whose dynamics stop there), except
//!    where a reported stalling acceleration (below) takes it lower.
//! 2. **Stops**: both bounds are pinned to the stop speed at the stop point s_e.
//! 3. **Drops** v1 → v2 at s_e (the reference speed falls at the grid point s_e; a stop is a drop
//!    to 0): working backwards from s_e, the upper bound joins v1+v∆ to v2+v∆ (or the stop
//!    speed) at the maximum allowed deceleration a_hi = dµ(v1,v2) + nΣ·Σ(v1,v2), the lower
//!    bound joins v1−v∆ to v2−v∆ at the minimum allowed deceleration
//!    a_lo = dµ(v1,v2) − nΣ·Σ(v1,v2). A deceleration constant in time is linear in kinetic
//!    energy over distance (dK/ds = m·dv/dt, eq. 3.2):
//!    v(s)² = v_e² + 2a·(s_e − s),  K(s) = K_e + m·a·(s_e − s).
//!    Every bound is the minimum of its constant section and of all such curves of later drops,
//!    so drops in quick succession chain correctly.
//!    * **Bins**: dµ and Σ are looked up with [`DecelTable::bin_of_mps`] on the *reference*
//!      speeds v1, v2 of the change, as the thesis writes dµ(v1, v2) of the reference change;
//!      both bounds use the same pair (a stop is v2 = 0, i.e. the 0–5 km/h bin).
//!    * **Kept positive**: a_lo is floored at `min_rate_mps2` (default 0.05 m/s², about half
//!      the coast-down deceleration of a 26 t truck at 80 km/h) and capped at a_hi.
//!    * **Missing pairs**: a pair absent from the table, with fewer than `min_count`
//!      decelerations, or with a non-finite dµ/Σ uses the nearest usable pair by bin distance
//!      |Δbin1| + |Δbin2| (ties: smaller |Δbin1|, then lower bins) within
//!      `max_fallback_bin_distance`, else `default_rate_mps2` ± nΣ·`default_sigma_mps2`.
//!      Every use is returned as a [`FallbackUse`]; nothing falls back silently.
//! 4. **Rises**: the lower bound cannot jump up. From the start of a rise it follows the
//!    acceleration with `accel_power_fraction` of the maximum tractive force on the real
//!    gradient, dK/ds = f·F_t,max(K) + F_w(K, s) + F_g(s) (eqs. 4.1–4.8 with F_b = 0), integrated
//!    forward with RK4 over each grid step (grade constant over a step) until it meets the
//!    constant section. f = 1.0 in chapter 4, 0.6 in chapter 5 (section 5.2). The fraction
//!    scales the whole tractive envelope min(F_t,max, P_max/v), so below the corner speed it is
//!    also a fraction of the force limit. The upper bound steps up at the rise (figure 3.5).
//!
//! # Checks (returned as [`CorridorIssue`]s, never a panic)
//!
//! * v_lo ≤ v_hi everywhere.
//! * The truck can follow the lower bound: from v_lo(s_k), full tractive power (fraction 1) on
//!   the step's grade reaches at least v_lo(s_{k+1}) (this catches climbs that a constant section
//!   asks to hold at v_r − v∆, and a stop speed that cannot be held).
//! * The truck can stay under the upper bound: from v_hi(s_k), full braking F_b,max plus the
//!   resistances get it to at most v_hi(s_{k+1}).
//! * An acceleration from a rise that stalls — the fraction of power cannot pull away from
//!   standstill, or lets the speed fall to the stop speed, on the gradient — is reported. (An
//!   acceleration that merely slows on a climb keeps following the fraction-of-power dynamics.)
//!
//! Consecutive failing grid steps are merged into one issue with the range and the worst point;
//! for an unfollowable lower bound the worst shortfall is the speed the truck loses below v_lo
//! at full power over the stretch. With `repair_lower_bound` the lower bound is instead lowered
//! to that full-power envelope (v_lo(s_{k+1}) ≤ full-power step from v_lo(s_k)), and each
//! repaired stretch is reported as informational [`IssueKind::LowerRepaired`].

use crate::cycle::ReferenceCycle;
use crate::force::ForceModel;
use crate::stats::DecelTable;
use crate::{Error, Result, kmh_to_mps, mps_to_kmh};
use serde::{Deserialize, Serialize};

/// A corridor on a distance grid; all vectors have the same length.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Corridor {
    /// Distance, m, strictly increasing (uniform grid of the builder's `ds_m`).
    pub s_m: Vec<f64>,
    /// Reference speed v_r(s), m/s.
    pub v_ref_mps: Vec<f64>,
    /// Lower bound v_lo(s), m/s.
    pub v_lo_mps: Vec<f64>,
    /// Upper bound v_hi(s), m/s.
    pub v_hi_mps: Vec<f64>,
    /// Road grade (rise over run).
    pub grade: Vec<f64>,
    /// Altitude, m.
    pub alt_m: Vec<f64>,
    /// Stop-to-stop section index (0 for the first section).
    pub section: Vec<u32>,
}

impl Corridor {
    /// Number of grid points.
    pub fn len(&self) -> usize {
        self.s_m.len()
    }

    /// True when the corridor has no points.
    pub fn is_empty(&self) -> bool {
        self.s_m.is_empty()
    }

    /// Grid step, m (0 for fewer than two points).
    pub fn ds_m(&self) -> f64 {
        if self.len() < 2 { 0.0 } else { self.s_m[1] - self.s_m[0] }
    }

    /// The corridor of the points at `idx`, in that order, every column alike (for cutting a
    /// stretch out of a whole cycle; the caller renumbers `section` if it needs to).
    pub fn select(&self, idx: &[usize]) -> Corridor {
        let pick = |v: &[f64]| idx.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        Corridor {
            s_m: pick(&self.s_m),
            v_ref_mps: pick(&self.v_ref_mps),
            v_lo_mps: pick(&self.v_lo_mps),
            v_hi_mps: pick(&self.v_hi_mps),
            grade: pick(&self.grade),
            alt_m: pick(&self.alt_m),
            section: idx.iter().map(|&i| self.section[i]).collect(),
        }
    }

    /// The points of sections `first..=last` with the stop the first one leaves from (that point
    /// renumbered to `first`): a stop-to-stop stretch to solve on its own.
    pub fn sections(&self, first: u32, last: u32) -> Corridor {
        let starts_first = |i: usize| i + 1 < self.len() && self.section[i + 1] == first && self.section[i] + 1 == first;
        let idx: Vec<usize> = (0..self.len()).filter(|&i| (first..=last).contains(&self.section[i]) || starts_first(i)).collect();
        let mut s = self.select(&idx);
        s.section.iter_mut().for_each(|k| *k = (*k).max(first));
        s
    }

    /// Lower bound in kinetic energy K_l = m v_lo² / 2 (eq. 3.1, 4.19), J.
    pub fn k_lo_j(&self, mass_kg: f64) -> Vec<f64> {
        self.v_lo_mps.iter().map(|v| 0.5 * mass_kg * v * v).collect()
    }

    /// Upper bound in kinetic energy K_u = m v_hi² / 2 (eq. 3.1, 4.18), J.
    pub fn k_hi_j(&self, mass_kg: f64) -> Vec<f64> {
        self.v_hi_mps.iter().map(|v| 0.5 * mass_kg * v * v).collect()
    }

    /// Number of stop-to-stop sections.
    pub fn n_sections(&self) -> u32 {
        self.section.last().map_or(0, |s| s + 1)
    }

    /// Checks a corridor handed to an optimiser: equal lengths, at least two points, a uniform
    /// strictly increasing grid (to 1e-6 of the step), finite values, 0 ≤ v_lo ≤ v_hi (to 1e-9
    /// m/s), non-decreasing sections. Errors name the first bad point.
    pub fn validate(&self) -> Result<()> {
        let n = self.len();
        let what = "corridor";
        let lens = [self.v_ref_mps.len(), self.v_lo_mps.len(), self.v_hi_mps.len(), self.grade.len(), self.alt_m.len(), self.section.len()];
        if lens.iter().any(|&l| l != n) {
            return Err(Error::invalid(what, format!("column lengths differ: s_m {n}, others {lens:?}")));
        }
        if n < 2 {
            return Err(Error::invalid(what, format!("{n} points; at least two are needed")));
        }
        let ds = self.ds_m();
        if !(ds.is_finite() && ds > 0.0) {
            return Err(Error::invalid(what, format!("grid step {ds} m")));
        }
        for k in 0..n {
            let at = || format!("point {k} (s = {} m)", self.s_m[k]);
            if (self.s_m[k] - self.s_m[0] - k as f64 * ds).abs() > 1e-6 * ds {
                return Err(Error::invalid(what, format!("{}: not on the uniform grid of {ds} m", at())));
            }
            let vals = [self.v_ref_mps[k], self.v_lo_mps[k], self.v_hi_mps[k], self.grade[k], self.alt_m[k]];
            if vals.iter().any(|v| !v.is_finite()) {
                return Err(Error::invalid(what, format!("{}: non-finite value", at())));
            }
            if self.v_lo_mps[k] < 0.0 || self.v_lo_mps[k] > self.v_hi_mps[k] + 1e-9 {
                return Err(Error::invalid(
                    what,
                    format!("{}: v_lo = {} m/s, v_hi = {} m/s", at(), self.v_lo_mps[k], self.v_hi_mps[k]),
                ));
            }
            if k > 0 && self.section[k] < self.section[k - 1] {
                return Err(Error::invalid(what, format!("{}: section index decreases", at())));
            }
        }
        Ok(())
    }
}

/// Settings of the corridor builder; defaults are the chapter 4 setting (v∆, nΣ) = (4 km/h, 1)
/// with full power after rises and stops at 0 km/h on a 1 m grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CorridorSettings {
    /// Allowed deviation v∆ from a constant reference speed, km/h (thesis: 1 benchmark, 4 wide).
    pub dv_kmh: f64,
    /// Allowed number of standard deviations nΣ from the mean deceleration (thesis: 0.5, 1).
    pub nsigma: f64,
    /// Fraction of the maximum tractive power for the lower bound after a rise (ch. 4: 1.0,
    /// ch. 5: 0.6).
    pub accel_power_fraction: f64,
    /// Speed both bounds are pinned to at a stop, km/h (ch. 3–4: 0, ch. 5: 10); the lower bound
    /// never goes below it.
    pub stop_speed_kmh: f64,
    /// Grid step of the corridor, m (1 m keeps VECTO rows exact; ch. 5 DP uses 10 m).
    pub ds_m: f64,
    /// Deceleration used when no usable statistics pair is near enough, m/s².
    pub default_rate_mps2: f64,
    /// Standard deviation used with `default_rate_mps2`, m/s².
    pub default_sigma_mps2: f64,
    /// Floor of the lower-bound deceleration dµ − nΣΣ ("kept positive"), m/s².
    pub min_rate_mps2: f64,
    /// A statistics pair is usable with at least this many decelerations.
    pub min_count: u64,
    /// Largest bin distance |Δbin1| + |Δbin2| searched for a fallback pair.
    pub max_fallback_bin_distance: u32,
    /// Lower the lower bound where the truck cannot follow it (a climb it cannot hold at
    /// v_r − v∆) to what full tractive power reaches from the bound, and report each such stretch
    /// as a [`IssueKind::LowerRepaired`] issue instead of [`IssueKind::LowerNotFollowable`].
    /// Off by default (the thesis corridor, unfollowable stretches reported).
    pub repair_lower_bound: bool,
}

impl Default for CorridorSettings {
    fn default() -> Self {
        CorridorSettings {
            dv_kmh: 4.0,
            nsigma: 1.0,
            accel_power_fraction: 1.0,
            stop_speed_kmh: 0.0,
            ds_m: crate::cycle::DEFAULT_DS_M,
            default_rate_mps2: 0.5,
            default_sigma_mps2: 0.0,
            min_rate_mps2: 0.05,
            min_count: 2,
            max_fallback_bin_distance: 4,
            repair_lower_bound: false,
        }
    }
}

impl CorridorSettings {
    /// Chapter 4 corridor (full power after rises, stops at 0) with the given v∆, nΣ; validated.
    pub fn chapter4(dv_kmh: f64, nsigma: f64) -> Result<Self> {
        let s = CorridorSettings { dv_kmh, nsigma, ..Default::default() };
        s.validate()?;
        Ok(s)
    }

    /// Chapter 5 corridor (60 % power after rises, stops at 10 km/h, 10 m grid); validated.
    pub fn chapter5(dv_kmh: f64, nsigma: f64) -> Result<Self> {
        let s = CorridorSettings {
            dv_kmh,
            nsigma,
            accel_power_fraction: 0.6,
            stop_speed_kmh: 10.0,
            ds_m: 10.0,
            ..Default::default()
        };
        s.validate()?;
        Ok(s)
    }

    /// Checks every field for its domain.
    pub fn validate(&self) -> Result<()> {
        let check = |name: &str, v: f64, ok: bool, dom: &str| {
            if v.is_finite() && ok { Ok(()) } else { Err(Error::invalid(name, format!("must be finite and {dom}, got {v}"))) }
        };
        check("dv_kmh", self.dv_kmh, self.dv_kmh >= 0.0, ">= 0")?;
        check("nsigma", self.nsigma, self.nsigma >= 0.0, ">= 0")?;
        check(
            "accel_power_fraction",
            self.accel_power_fraction,
            self.accel_power_fraction > 0.0 && self.accel_power_fraction <= 1.0,
            "in (0, 1]",
        )?;
        check("stop_speed_kmh", self.stop_speed_kmh, self.stop_speed_kmh >= 0.0, ">= 0")?;
        check("ds_m", self.ds_m, self.ds_m > 0.0, "> 0")?;
        check("default_rate_mps2", self.default_rate_mps2, self.default_rate_mps2 > 0.0, "> 0")?;
        check("default_sigma_mps2", self.default_sigma_mps2, self.default_sigma_mps2 >= 0.0, ">= 0")?;
        check("min_rate_mps2", self.min_rate_mps2, self.min_rate_mps2 > 0.0, "> 0")?;
        if self.min_count < 1 {
            return Err(Error::invalid("min_count", "must be >= 1"));
        }
        Ok(())
    }
}

/// Why a statistics pair could not be used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MissingReason {
    /// The pair is not in the table.
    Absent,
    /// Fewer decelerations than `min_count`.
    TooFewSamples { count: u64 },
    /// dµ or Σ is not finite (or dµ ≤ 0).
    NotFinite,
}

/// Where the rates of a drop came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RateSource {
    /// The pair itself.
    Table,
    /// The nearest usable pair.
    Nearest { bin1: u32, bin2: u32, bin_distance: u32 },
    /// `default_rate_mps2` / `default_sigma_mps2`.
    Default,
}

/// The deceleration rates of one drop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DropRates {
    /// dµ used, m/s².
    pub dmu_mps2: f64,
    /// Σ used, m/s².
    pub sigma_mps2: f64,
    /// Upper-bound deceleration dµ + nΣΣ, m/s².
    pub a_hi_mps2: f64,
    /// Lower-bound deceleration max(dµ − nΣΣ, floor), capped at a_hi, m/s².
    pub a_lo_mps2: f64,
    /// Where dµ, Σ came from.
    pub source: RateSource,
}

/// One drop of the reference speed (v1 → v2 at s_e) and the rates used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorridorDrop {
    /// Position of the change, m.
    pub s_m: f64,
    /// Reference speed before, m/s.
    pub v1_mps: f64,
    /// Reference speed after (0 for a stop), m/s.
    pub v2_mps: f64,
    /// Bin of v1.
    pub bin1: u32,
    /// Bin of v2.
    pub bin2: u32,
    /// True for a stop.
    pub stop: bool,
    /// Rates used.
    pub rates: DropRates,
}

/// A drop whose bin pair was not usable, and what was used instead.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FallbackUse {
    /// Position of the drop, m.
    pub s_m: f64,
    /// Reference speeds of the drop, m/s.
    pub v1_mps: f64,
    pub v2_mps: f64,
    /// The requested pair.
    pub bin1: u32,
    pub bin2: u32,
    /// Why the requested pair was not used.
    pub reason: MissingReason,
    /// What was used.
    pub used: RateSource,
    /// The rates then used, m/s².
    pub dmu_mps2: f64,
    pub sigma_mps2: f64,
}

/// What is wrong with a stretch of the corridor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IssueKind {
    /// v_lo > v_hi.
    LowerAboveUpper,
    /// Full tractive power cannot keep the truck on the lower bound.
    LowerNotFollowable,
    /// Full braking cannot keep the truck under the upper bound.
    UpperNotFollowable,
    /// The acceleration after a rise at the configured power fraction stalls on the gradient.
    AccelerationStalls,
    /// The lower bound was lowered to the full-power envelope (`repair_lower_bound`); the
    /// shortfall is how much it was lowered. Informational: the corridor is followable there.
    LowerRepaired,
    /// The lower bound was capped below the fastest speed the truck can reach there at all
    /// ([`cap_lower_bound_to_reach`]: full power from v_hi, a run-up included); the shortfall is
    /// how much it was lowered. Informational.
    LowerCapped,
}

/// A stretch [s_from_m, s_to_m] of consecutive grid steps with the same problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorridorIssue {
    pub kind: IssueKind,
    /// First grid point of the stretch, m.
    pub s_from_m: f64,
    /// Last grid point of the stretch, m.
    pub s_to_m: f64,
    /// Grid point with the largest shortfall, m.
    pub worst_s_m: f64,
    /// Largest shortfall: speed excess or missing speed, m/s.
    pub worst_shortfall_mps: f64,
    /// Human-readable reason at the worst point (speeds, grade, forces).
    pub detail: String,
}

/// Result of [`build_corridor`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorridorBuild {
    /// The corridor on the grid.
    pub corridor: Corridor,
    /// Every drop with its bins and rates, in order.
    pub drops: Vec<CorridorDrop>,
    /// Every drop that did not use its own bin pair.
    pub fallbacks: Vec<FallbackUse>,
    /// Every stretch that is inconsistent or that the truck cannot follow.
    pub issues: Vec<CorridorIssue>,
    /// The settings used.
    pub settings: CorridorSettings,
}

impl CorridorBuild {
    /// True when no issue makes the corridor inconsistent or unfollowable (repairs of the lower
    /// bound are informational).
    pub fn is_feasible(&self) -> bool {
        self.issues.iter().all(|i| matches!(i.kind, IssueKind::LowerRepaired | IssueKind::LowerCapped))
    }
}

/// A usable pair: enough samples, finite positive dµ, finite Σ ≥ 0.
fn usable(b: &crate::stats::DecelBin, min_count: u64) -> std::result::Result<(), MissingReason> {
    if b.count < min_count {
        return Err(MissingReason::TooFewSamples { count: b.count });
    }
    if !(b.dmu_mps2.is_finite() && b.dmu_mps2 > 0.0 && b.sigma_mps2.is_finite() && b.sigma_mps2 >= 0.0) {
        return Err(MissingReason::NotFinite);
    }
    Ok(())
}

/// dµ, Σ and their source for the pair (bin1, bin2) with the fallback of the module docs;
/// `Err(reason)` alongside when a fallback was used.
pub fn lookup_rates(
    stats: &DecelTable,
    bin1: u32,
    bin2: u32,
    settings: &CorridorSettings,
) -> (f64, f64, RateSource, Option<MissingReason>) {
    let reason = match stats.get(bin1, bin2) {
        Some(b) => match usable(b, settings.min_count) {
            Ok(()) => return (b.dmu_mps2, b.sigma_mps2, RateSource::Table, None),
            Err(r) => r,
        },
        None => MissingReason::Absent,
    };
    let best = stats
        .bins
        .iter()
        .filter(|b| b.bin1 > b.bin2 && usable(b, settings.min_count).is_ok())
        .map(|b| {
            let d1 = b.bin1.abs_diff(bin1);
            let d = d1 + b.bin2.abs_diff(bin2);
            ((d, d1, b.bin1, b.bin2), b)
        })
        .filter(|((d, ..), _)| *d <= settings.max_fallback_bin_distance)
        .min_by_key(|(key, _)| *key);
    match best {
        Some(((d, ..), b)) => (
            b.dmu_mps2,
            b.sigma_mps2,
            RateSource::Nearest { bin1: b.bin1, bin2: b.bin2, bin_distance: d },
            Some(reason),
        ),
        None => (settings.default_rate_mps2, settings.default_sigma_mps2, RateSource::Default, Some(reason)),
    }
}

/// dK/ds at kinetic energy `k_j` on `grade` with `fraction` of the tractive envelope (4.1, 4.8).
#[inline]
fn dk_ds_traction(force: &ForceModel, k_j: f64, grade: f64, fraction: f64) -> f64 {
    let k = k_j.max(0.0);
    fraction * force.max_tractive_force(k) + force.environment_force(k, grade)
}

/// dK/ds at `k_j` on `grade` with full braking (4.1, 4.6b).
#[inline]
fn dk_ds_braking(force: &ForceModel, k_j: f64, grade: f64) -> f64 {
    let k = k_j.max(0.0);
    -force.f_b_max_n + force.environment_force(k, grade)
}

/// One RK4 step of dK/ds = f(K) over `ds_m`; K clamped at 0 (a truck at rest stays at rest).
fn rk4(f: impl Fn(f64) -> f64, k0: f64, ds_m: f64) -> f64 {
    let k1 = f(k0);
    let k2 = f(k0 + 0.5 * ds_m * k1);
    let k3 = f(k0 + 0.5 * ds_m * k2);
    let k4 = f(k0 + ds_m * k3);
    (k0 + ds_m / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)).max(0.0)
}

/// Speed after one grid step `ds_m` from `v_mps` with `fraction` of the tractive envelope on
/// `grade` (RK4 in kinetic energy), m/s.
pub fn accelerate_step(force: &ForceModel, v_mps: f64, grade: f64, fraction: f64, ds_m: f64) -> f64 {
    let k0 = force.kinetic_energy(v_mps);
    force.speed(rk4(|k| dk_ds_traction(force, k, grade, fraction), k0, ds_m))
}

/// Speed after one grid step from `v_mps` with full braking on `grade`, m/s (0 if it stops).
pub fn brake_step(force: &ForceModel, v_mps: f64, grade: f64, ds_m: f64) -> f64 {
    let k0 = force.kinetic_energy(v_mps);
    force.speed(rk4(|k| dk_ds_braking(force, k, grade), k0, ds_m))
}

/// Builds the corridor of `cycle` (module docs). Errors only for bad settings or inputs; an
/// inconsistent or unfollowable corridor is returned with its [`CorridorIssue`]s.
pub fn build_corridor(
    cycle: &ReferenceCycle,
    stats: &DecelTable,
    force: &ForceModel,
    settings: &CorridorSettings,
) -> Result<CorridorBuild> {
    settings.validate()?;
    force.validate()?;
    if !(stats.bin_width_kmh.is_finite() && stats.bin_width_kmh > 0.0 && stats.top_kmh > stats.bin_width_kmh) {
        return Err(Error::invalid(
            "deceleration table",
            format!("bin width {} km/h, top {} km/h", stats.bin_width_kmh, stats.top_kmh),
        ));
    }
    let cyc = cycle.resample(settings.ds_m)?;
    let n = cyc.len();
    let ds = settings.ds_m;
    let dv = kmh_to_mps(settings.dv_kmh);
    let v_stop = kmh_to_mps(settings.stop_speed_kmh);
    let stop: Vec<bool> = (0..n).map(|k| cyc.is_stop(k)).collect();
    // speed that holds on [s_k, s_{k+1})
    let v_hold: Vec<f64> = (0..n).map(|k| if stop[k] { cyc.speed_after_mps(k) } else { cyc.v_ref_mps[k] }).collect();

    // 1–2: constant sections and stops
    let mut hi: Vec<f64> = (0..n).map(|k| if stop[k] { v_stop } else { cyc.v_ref_mps[k] + dv }).collect();
    let base_lo: Vec<f64> =
        (0..n).map(|k| if stop[k] { v_stop } else { (cyc.v_ref_mps[k] - dv).max(v_stop) }).collect();

    // 4: rises — the lower bound follows the power-limited acceleration (forward)
    let mut lo = base_lo.clone();
    let mut stall_steps = Vec::new();
    for k in 0..n - 1 {
        if base_lo[k + 1] > lo[k] {
            let v = accelerate_step(force, lo[k], cyc.grade[k], settings.accel_power_fraction, ds);
            // stalls: cannot pull away from standstill, or falls below the stop speed
            if v <= lo[k] && v <= v_stop + 1e-9 {
                stall_steps.push((k, base_lo[k + 1] - v));
            }
            if !stop[k + 1] {
                lo[k + 1] = lo[k + 1].min(v);
            }
        }
    }

    // 3: drops — backward curves linear in kinetic energy
    let v_hi_max = hi.iter().copied().fold(0.0, f64::max);
    let v_lo_max = lo.iter().copied().fold(0.0, f64::max);
    let mut drops = Vec::new();
    let mut fallbacks = Vec::new();
    for e in 1..n {
        let (v1, v2) = (v_hold[e - 1], cyc.v_ref_mps[e]);
        if v2 >= v1 {
            continue;
        }
        let (bin1, bin2) = (stats.bin_of_mps(v1), stats.bin_of_mps(v2));
        let (dmu, sigma, source, missing) = lookup_rates(stats, bin1, bin2, settings);
        let a_hi = dmu + settings.nsigma * sigma;
        let a_lo = (dmu - settings.nsigma * sigma).max(settings.min_rate_mps2).min(a_hi);
        if let Some(reason) = missing {
            fallbacks.push(FallbackUse {
                s_m: cyc.s_m[e],
                v1_mps: v1,
                v2_mps: v2,
                bin1,
                bin2,
                reason,
                used: source.clone(),
                dmu_mps2: dmu,
                sigma_mps2: sigma,
            });
        }
        let (ve_hi, ve_lo) = if stop[e] { (v_stop, v_stop) } else { (v2 + dv, (v2 - dv).max(v_stop)) };
        let s_e = cyc.s_m[e];
        for (bound, ve, a, vmax) in [(&mut hi, ve_hi, a_hi, v_hi_max), (&mut lo, ve_lo, a_lo, v_lo_max)] {
            for j in (0..e).rev() {
                let c = (ve * ve + 2.0 * a * (s_e - cyc.s_m[j])).sqrt();
                if c < bound[j] {
                    bound[j] = c;
                }
                if c >= vmax {
                    break;
                }
            }
        }
        drops.push(CorridorDrop {
            s_m: s_e,
            v1_mps: v1,
            v2_mps: v2,
            bin1,
            bin2,
            stop: stop[e],
            rates: DropRates { dmu_mps2: dmu, sigma_mps2: sigma, a_hi_mps2: a_hi, a_lo_mps2: a_lo, source },
        });
    }

    // sections: a stop ends its section; a stop at the very start opens section 0
    let mut section = Vec::with_capacity(n);
    let mut sec = 0u32;
    for (k, &is_stop) in stop.iter().enumerate() {
        section.push(sec);
        if is_stop && k > 0 && k < n - 1 {
            sec += 1;
        }
    }

    // optional repair: the lower bound never asks more than full power delivers
    let mut repairs = Vec::new();
    if settings.repair_lower_bound {
        for k in 0..n - 1 {
            let reach = accelerate_step(force, lo[k], cyc.grade[k], 1.0, ds);
            if !stop[k + 1] && lo[k + 1] > reach {
                repairs.push((k, k + 1, lo[k + 1] - reach, format!(
                    "v_lo lowered from {:.2} to {:.2} km/h (full power on grade {:.2} %)",
                    mps_to_kmh(lo[k + 1]),
                    mps_to_kmh(reach),
                    100.0 * cyc.grade[k]
                )));
                lo[k + 1] = reach;
            }
        }
    }

    let corridor = Corridor {
        s_m: cyc.s_m.clone(),
        v_ref_mps: cyc.v_ref_mps.clone(),
        v_lo_mps: lo,
        v_hi_mps: hi,
        grade: cyc.grade.clone(),
        alt_m: cyc.alt_m.clone(),
        section,
    };
    let mut issues = check_corridor(&corridor, force, &stall_steps, settings);
    issues.extend(merge_issues(IssueKind::LowerRepaired, &corridor.s_m, repairs, 0));
    Ok(CorridorBuild { corridor, drops, fallbacks, issues, settings: settings.clone() })
}

/// Room [`cap_lower_bound_to_reach`] leaves under the fastest reachable speed, m/s (0.1 km/h):
/// a lower bound exactly on the full-power envelope from v_hi leaves one trajectory only, which
/// a solver's grid or integrator may miss by its rounding.
pub const REACH_MARGIN_MPS: f64 = 0.1 / 3.6;

/// The fastest speed the truck can have at every corridor point, m/s: full tractive power
/// (4.1–4.8 with F_b = 0, the RK4 step of the rises) from the upper bound, clipped to it,
/// R(s_0) = v_hi(s_0), R(s_{k+1}) = min(v_hi(s_{k+1}), full-power step from R(s_k)). No
/// trajectory inside the corridor is faster anywhere, so where v_lo > R no trajectory stays
/// above v_lo, whatever run-up it takes before a climb.
pub fn reachable_speed(c: &Corridor, force: &ForceModel) -> Vec<f64> {
    let n = c.len();
    let mut r = Vec::with_capacity(n);
    if n == 0 {
        return r;
    }
    r.push(c.v_hi_mps[0]);
    for k in 0..n - 1 {
        let ds = c.s_m[k + 1] - c.s_m[k];
        let next = accelerate_step(force, r[k], c.grade[k], 1.0, ds).max(0.0);
        r.push(next.min(c.v_hi_mps[k + 1]));
    }
    r
}

/// Lowers v_lo to [`REACH_MARGIN_MPS`] below the fastest reachable speed ([`reachable_speed`])
/// wherever it lies above it: a climb so long that full power from v_hi, with any run-up the
/// corridor allows, falls below v_r − v∆ (VECTO Long Haul at 81–84 km/h on its 4.8 % climb with
/// the 26 t, 250 kW truck of Table 4.1: 19.5 km/h short). There the corridor asks what no truck
/// of that power can do, and an optimiser can only report it infeasible; capped, the bound is
/// what the truck can do and the rest of the corridor is kept as built. Unlike the builder's
/// `repair_lower_bound` (full power from v_lo, step by step) it leaves alone every climb a
/// run-up can take (Urban Delivery's, Regional Delivery's), so a corridor that is feasible is
/// returned unchanged. Returns one [`IssueKind::LowerCapped`] issue per capped stretch.
pub fn cap_lower_bound_to_reach(c: &mut Corridor, force: &ForceModel) -> Vec<CorridorIssue> {
    let reach = reachable_speed(c, force);
    let mut capped = Vec::new();
    let mut after_cap = false;
    for k in 0..c.len() {
        let r = reach[k];
        // past a capped point the bound rises back at full power from the capped one (the
        // margin would otherwise make it step up by 0.1 km/h in one grid step)
        let rise = if after_cap { accelerate_step(force, c.v_lo_mps[k - 1], c.grade[k - 1], 1.0, c.s_m[k] - c.s_m[k - 1]) } else { f64::INFINITY };
        after_cap = c.v_lo_mps[k] > r + 1e-6 || c.v_lo_mps[k] > rise;
        if after_cap {
            let to = (r - REACH_MARGIN_MPS).min(rise).max(0.0).min(c.v_lo_mps[k]);
            capped.push((k, k, c.v_lo_mps[k] - to, format!(
                "v_lo capped from {:.2} to {:.2} km/h: the fastest the truck reaches here at full power from v_hi is {:.2} km/h (grade {:.2} %)",
                mps_to_kmh(c.v_lo_mps[k]),
                mps_to_kmh(to),
                mps_to_kmh(r),
                100.0 * c.grade[k]
            )));
            c.v_lo_mps[k] = to;
        }
    }
    merge_issues(IssueKind::LowerCapped, &c.s_m, capped, 1)
}

/// Collects failures (from index, to index, shortfall, detail) into issues: a failure joins the
/// previous one when `from <= previous to + adjacency` (1 for point failures, 0 for steps).
fn merge_issues(
    kind: IssueKind,
    s_m: &[f64],
    fails: Vec<(usize, usize, f64, String)>,
    adjacency: usize,
) -> Vec<CorridorIssue> {
    let mut out: Vec<CorridorIssue> = Vec::new();
    let mut last_to = 0usize;
    for (from, to, short, detail) in fails {
        match out.last_mut() {
            Some(cur) if from <= last_to + adjacency => {
                cur.s_to_m = s_m[to];
                if short > cur.worst_shortfall_mps {
                    cur.worst_shortfall_mps = short;
                    cur.worst_s_m = s_m[from];
                    cur.detail = detail;
                }
            }
            _ => out.push(CorridorIssue {
                kind: kind.clone(),
                s_from_m: s_m[from],
                s_to_m: s_m[to],
                worst_s_m: s_m[from],
                worst_shortfall_mps: short,
                detail,
            }),
        }
        last_to = to;
    }
    out
}

/// For a lower-bound stretch: drives the truck at full power from v_lo at the start of the
/// stretch and records how far below v_lo it falls at most (the worst shortfall, m/s, and
/// where) and where it is back on v_lo, so the issue says how much the corridor asks too much,
/// not only the per-step deficit.
fn full_power_deficit(c: &Corridor, force: &ForceModel, issue: &mut CorridorIssue) {
    let ds = c.ds_m();
    let k0 = ((issue.s_from_m - c.s_m[0]) / ds).round() as usize;
    let k_end = ((issue.s_to_m - c.s_m[0]) / ds).round() as usize;
    let mut v = c.v_lo_mps[k0];
    let (mut worst, mut worst_k, mut back) = (0.0f64, k0, None);
    for k in k0..c.len() - 1 {
        v = accelerate_step(force, v, c.grade[k], 1.0, ds).min(c.v_hi_mps[k + 1]);
        let deficit = c.v_lo_mps[k + 1] - v;
        if deficit > worst {
            worst = deficit;
            worst_k = k + 1;
        }
        if k + 1 >= k_end && deficit <= 0.0 {
            back = Some(c.s_m[k + 1]);
            break;
        }
        v = v.max(0.0);
    }
    if worst > issue.worst_shortfall_mps {
        issue.worst_shortfall_mps = worst;
        issue.worst_s_m = c.s_m[worst_k];
    }
    issue.detail = format!(
        "{}; at full power from v_lo at {} m the truck falls up to {:.2} km/h below v_lo (at {} m){}",
        issue.detail,
        issue.s_from_m,
        mps_to_kmh(worst),
        c.s_m[worst_k],
        match back {
            Some(s) => format!(" and is back on it at {s} m"),
            None => " and does not get back on it".to_string(),
        }
    );
}

/// The checks of the module docs on a finished corridor; `stall_steps` are (k, shortfall) of
/// acceleration steps that did not gain speed.
pub fn check_corridor(
    c: &Corridor,
    force: &ForceModel,
    stall_steps: &[(usize, f64)],
    settings: &CorridorSettings,
) -> Vec<CorridorIssue> {
    let n = c.len();
    let ds = c.ds_m();
    // relative tolerance for comparing two RK4 results of the same step
    let tol = |v: f64| 1e-9 * v.max(1.0);
    let mut issues = Vec::new();

    let crossing: Vec<_> = (0..n)
        .filter(|&k| c.v_lo_mps[k] > c.v_hi_mps[k] + tol(c.v_hi_mps[k]))
        .map(|k| {
            let d = c.v_lo_mps[k] - c.v_hi_mps[k];
            (k, k, d, format!(
                "v_lo = {:.2} km/h above v_hi = {:.2} km/h (reference {:.1} km/h)",
                mps_to_kmh(c.v_lo_mps[k]),
                mps_to_kmh(c.v_hi_mps[k]),
                mps_to_kmh(c.v_ref_mps[k])
            ))
        })
        .collect();
    issues.extend(merge_issues(IssueKind::LowerAboveUpper, &c.s_m, crossing, 1));

    let mut lower = Vec::new();
    let mut upper = Vec::new();
    for k in 0..n.saturating_sub(1) {
        let (v0, v1, g) = (c.v_lo_mps[k], c.v_lo_mps[k + 1], c.grade[k]);
        let reach = accelerate_step(force, v0, g, 1.0, ds);
        if v1 > reach + tol(v1) {
            let k0 = force.kinetic_energy(v0);
            let need = (force.kinetic_energy(v1) - k0) / ds - force.environment_force(k0, g);
            lower.push((k, k + 1, v1 - reach, format!(
                "from v_lo = {:.2} km/h to {:.2} km/h over {ds} m on grade {:.2} %: needs F_t ≈ {:.0} N, full power gives {:.0} N (reaches {:.2} km/h)",
                mps_to_kmh(v0),
                mps_to_kmh(v1),
                100.0 * g,
                need,
                force.max_tractive_force(k0),
                mps_to_kmh(reach)
            )));
        }
        let (u0, u1) = (c.v_hi_mps[k], c.v_hi_mps[k + 1]);
        let floor = brake_step(force, u0, g, ds);
        if u1 + tol(u0) < floor {
            upper.push((k, k + 1, floor - u1, format!(
                "from v_hi = {:.2} km/h to {:.2} km/h over {ds} m on grade {:.2} %: full braking ({:.0} N) only gets to {:.2} km/h",
                mps_to_kmh(u0),
                mps_to_kmh(u1),
                100.0 * g,
                force.f_b_max_n,
                mps_to_kmh(floor)
            )));
        }
    }
    let mut lower = merge_issues(IssueKind::LowerNotFollowable, &c.s_m, lower, 0);
    for issue in &mut lower {
        full_power_deficit(c, force, issue);
    }
    issues.extend(lower);
    issues.extend(merge_issues(IssueKind::UpperNotFollowable, &c.s_m, upper, 0));
    let stalls = stall_steps
        .iter()
        .map(|&(k, short)| {
            (k, k + 1, short, format!(
                "{:.0} % of full power does not accelerate the truck from {:.2} km/h on grade {:.2} %",
                100.0 * settings.accel_power_fraction,
                mps_to_kmh(c.v_lo_mps[k]),
                100.0 * c.grade[k]
            ))
        })
        .collect();
    issues.extend(merge_issues(IssueKind::AccelerationStalls, &c.s_m, stalls, 0));
    issues
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::DecelBin;
    use proptest::prelude::*;

    fn table(pairs: &[(u32, u32, u64, f64, f64)]) -> DecelTable {
        DecelTable {
            bin_width_kmh: 5.0,
            top_kmh: 90.0,
            bins: pairs
                .iter()
                .map(|&(bin1, bin2, count, dmu_mps2, sigma_mps2)| DecelBin { bin1, bin2, count, dmu_mps2, sigma_mps2 })
                .collect(),
        }
    }

    fn cycle(text: &str) -> ReferenceCycle {
        ReferenceCycle::from_vdri(&format!("<s>,<v>,<grad>,<stop>\n{text}"), "test").unwrap()
    }

    fn kmh(v: f64) -> f64 {
        kmh_to_mps(v)
    }

    #[test]
    fn settings_validate() {
        CorridorSettings::default().validate().unwrap();
        CorridorSettings::chapter5(1.0, 0.1).unwrap();
        for bad in [
            CorridorSettings { dv_kmh: -1.0, ..Default::default() },
            CorridorSettings { nsigma: f64::NAN, ..Default::default() },
            CorridorSettings { accel_power_fraction: 0.0, ..Default::default() },
            CorridorSettings { accel_power_fraction: 1.2, ..Default::default() },
            CorridorSettings { ds_m: 0.0, ..Default::default() },
            CorridorSettings { min_rate_mps2: 0.0, ..Default::default() },
            CorridorSettings { min_count: 0, ..Default::default() },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
        let toml_text = "dv_kmh = 1.0\nnsigma = 0.5\n";
        let s: CorridorSettings = toml::from_str(toml_text).unwrap();
        assert_eq!((s.dv_kmh, s.nsigma, s.ds_m), (1.0, 0.5, 1.0));
        assert!(toml::from_str::<CorridorSettings>("dv = 1.0\n").is_err(), "unknown fields are refused");
    }

    /// A drop 80 → 30 km/h at 3000 m: both bounds are straight lines in v² (kinetic energy)
    /// over s at dµ ± nΣΣ, and meet the constant sections where the closed form says.
    #[test]
    fn drop_segments_are_linear_in_kinetic_energy() {
        let c = cycle("0,80,0,0\n3000,30,0,0\n5000,30,0,0\n");
        let t = table(&[(16, 6, 40, 0.4, 0.1)]);
        let st = CorridorSettings { dv_kmh: 4.0, nsigma: 1.0, ..Default::default() };
        let b = build_corridor(&c, &t, &ForceModel::default(), &st).unwrap();
        assert!(b.fallbacks.is_empty());
        assert_eq!(b.drops.len(), 1);
        assert_eq!(b.drops[0].rates.source, RateSource::Table);
        let cor = &b.corridor;
        for (v, a, ve, vtop) in [(&cor.v_hi_mps, 0.5, kmh(34.0), kmh(84.0)), (&cor.v_lo_mps, 0.3, kmh(26.0), kmh(76.0))] {
            let len = (vtop * vtop - ve * ve) / (2.0 * a);
            let mut on_curve = 0;
            for k in 0..cor.len() {
                let s = cor.s_m[k];
                let expect = if s >= 3000.0 {
                    ve
                } else {
                    (ve * ve + 2.0 * a * (3000.0 - s)).sqrt().min(vtop)
                };
                assert!((v[k] - expect).abs() < 1e-9, "s = {s}: {} vs {expect}", v[k]);
                if s < 3000.0 && s > 3000.0 - len {
                    on_curve += 1;
                    // exactly linear in K: second difference of v² vanishes
                    if s > 3000.0 - len + 1.0 && s < 2999.0 {
                        let d2 = v[k + 1].powi(2) - 2.0 * v[k].powi(2) + v[k - 1].powi(2);
                        assert!(d2.abs() < 1e-9, "s = {s}: {d2}");
                    }
                }
            }
            assert_eq!(on_curve, len.ceil() as usize - 1 + usize::from(len.fract() == 0.0));
        }
        assert!(b.is_feasible(), "{:?}", b.issues);
    }

    #[test]
    fn stop_pins_both_bounds() {
        let c = cycle("0,0,0,2\n10,50,0,0\n1500,0,0,20\n1510,50,0,0\n3000,0,0,2\n");
        let t = table(&[(10, 0, 30, 0.6, 0.2)]);
        for stop_kmh in [0.0, 10.0] {
            let st = CorridorSettings { stop_speed_kmh: stop_kmh, ..Default::default() };
            let b = build_corridor(&c, &t, &ForceModel::default(), &st).unwrap();
            let cor = &b.corridor;
            for s in [0usize, 1500, 3000] {
                assert_eq!(cor.v_lo_mps[s], kmh(stop_kmh), "lo at {s}");
                assert_eq!(cor.v_hi_mps[s], kmh(stop_kmh), "hi at {s}");
                assert_eq!(cor.v_ref_mps[s], 0.0);
            }
            // approaching the stop, both bounds come down along their own rate
            assert!(cor.v_hi_mps[1499] > cor.v_lo_mps[1499]);
            assert!((cor.v_hi_mps[1499].powi(2) - (kmh(stop_kmh).powi(2) + 2.0 * 0.8)).abs() < 1e-9);
            assert!((cor.v_lo_mps[1499].powi(2) - (kmh(stop_kmh).powi(2) + 2.0 * 0.4)).abs() < 1e-9);
            assert!(cor.v_lo_mps.iter().all(|&v| v >= kmh(stop_kmh) - 1e-12));
            assert_eq!(cor.section[0], 0);
            assert_eq!(cor.section[1500], 0);
            assert_eq!(cor.section[1501], 1);
            assert_eq!(cor.section[3000], 1);
            assert_eq!(cor.n_sections(), 2);
            assert_eq!(b.drops.iter().filter(|d| d.stop).count(), 2);
            assert!(b.is_feasible(), "{:?}", b.issues);
        }
    }

    /// Independent check: integrate the Table 4.1 truck in time (RK4, 1 ms) at a fraction of full
    /// tractive power from standstill on a constant grade, and compare the speed at every grid
    /// point of the lower bound after the rise.
    #[test]
    fn lower_bound_after_rise_matches_time_integration() {
        let (grade, p_max, f_max, m): (f64, f64, f64, f64) = (0.02, 250_000.0, 25_000.0, 26_000.0);
        let c = cycle(&format!("0,0,{g},1\n1,80,{g},0\n4000,0,{g},1\n", g = grade * 100.0));
        let t = table(&[(16, 0, 30, 0.6, 0.1)]);
        for frac in [1.0, 0.6] {
            let st = CorridorSettings { accel_power_fraction: frac, ..Default::default() };
            let b = build_corridor(&c, &t, &ForceModel::default(), &st).unwrap();
            let cor = &b.corridor;
            // time-domain reference: dv/dt = (F_t + F_air + F_roll + F_grade) / m
            let alpha = grade.atan();
            let accel = |v: f64| {
                let ft = frac * if v > 0.0 { f_max.min(p_max / v) } else { f_max };
                let res = 0.5 * 1.3 * 10.0 * 0.5 * v * v + m * 9.81 * 0.006 * alpha.cos() + m * 9.81 * alpha.sin();
                (ft - res) / m
            };
            let dt = 1e-3;
            let (mut s, mut v) = (0.0f64, 0.0f64);
            let mut k = 1usize;
            let target = kmh(76.0);
            let mut compared = 0;
            while k < cor.len() && cor.v_lo_mps[k] < target - 1e-9 && cor.s_m[k] < 2000.0 {
                // RK4 on (s, v)
                let (s0, v0) = (s, v);
                let a1 = accel(v0);
                let a2 = accel(v0 + 0.5 * dt * a1);
                let a3 = accel(v0 + 0.5 * dt * a2);
                let a4 = accel(v0 + dt * a3);
                let (v1a, v2a, v3a) = (v0, v0 + 0.5 * dt * a1, v0 + 0.5 * dt * a2);
                let v4a = v0 + dt * a3;
                v = v0 + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
                s = s0 + dt / 6.0 * (v1a + 2.0 * v2a + 2.0 * v3a + v4a);
                while k < cor.len() && cor.s_m[k] <= s {
                    let vi = v0 + (v - v0) * (cor.s_m[k] - s0) / (s - s0);
                    assert!(
                        (cor.v_lo_mps[k] - vi).abs() < 1e-3,
                        "frac {frac}, s = {}: corridor {} vs time integration {vi}",
                        cor.s_m[k],
                        cor.v_lo_mps[k]
                    );
                    compared += 1;
                    k += 1;
                }
            }
            assert!(compared > 100, "compared only {compared} points");
            assert!(b.is_feasible(), "frac {frac}: {:?}", b.issues);
        }
    }

    #[test]
    fn fallbacks_are_reported() {
        // drop 60 → 20 km/h: pair (12, 4)
        let c = cycle("0,60,0,0\n2000,20,0,0\n3000,20,0,0\n");
        let st = CorridorSettings::default();
        let f = ForceModel::default();
        // exact pair present: no fallback
        let b = build_corridor(&c, &table(&[(12, 4, 10, 0.5, 0.1)]), &f, &st).unwrap();
        assert!(b.fallbacks.is_empty());
        // only a neighbour: nearest, reported
        let b = build_corridor(&c, &table(&[(13, 4, 10, 0.7, 0.2), (12, 1, 10, 0.1, 0.1)]), &f, &st).unwrap();
        assert_eq!(b.fallbacks.len(), 1);
        let u = &b.fallbacks[0];
        assert_eq!((u.bin1, u.bin2, u.s_m), (12, 4, 2000.0));
        assert_eq!(u.reason, MissingReason::Absent);
        assert_eq!(u.used, RateSource::Nearest { bin1: 13, bin2: 4, bin_distance: 1 });
        assert_eq!((u.dmu_mps2, u.sigma_mps2), (0.7, 0.2));
        assert!((b.drops[0].rates.a_hi_mps2 - 0.9).abs() < 1e-12);
        // too few samples in the pair itself
        let b = build_corridor(&c, &table(&[(12, 4, 1, 0.5, f64::NAN), (12, 3, 5, 0.4, 0.1)]), &f, &st).unwrap();
        assert_eq!(b.fallbacks[0].reason, MissingReason::TooFewSamples { count: 1 });
        assert_eq!(b.fallbacks[0].used, RateSource::Nearest { bin1: 12, bin2: 3, bin_distance: 1 });
        // nothing near: the default
        let b = build_corridor(&c, &table(&[]), &f, &st).unwrap();
        assert_eq!(b.fallbacks[0].used, RateSource::Default);
        assert_eq!(b.fallbacks[0].dmu_mps2, st.default_rate_mps2);
        let far = CorridorSettings { max_fallback_bin_distance: 2, ..Default::default() };
        let b = build_corridor(&c, &table(&[(16, 2, 10, 0.5, 0.1)]), &f, &far).unwrap();
        assert_eq!(b.fallbacks[0].used, RateSource::Default);
    }

    #[test]
    fn lower_rate_is_floored_and_capped() {
        let c = cycle("0,60,0,0\n2000,20,0,0\n3000,20,0,0\n");
        let b = build_corridor(&c, &table(&[(12, 4, 10, 0.3, 0.5)]), &ForceModel::default(), &CorridorSettings::default())
            .unwrap();
        assert_eq!(b.drops[0].rates.a_lo_mps2, 0.05);
        assert!((b.drops[0].rates.a_hi_mps2 - 0.8).abs() < 1e-12);
    }

    /// Full power from v_lo[k] reaches v_lo[k + 1] on every step of `range` (and the one after).
    fn followable(c: &Corridor, f: &ForceModel, range: std::ops::RangeInclusive<usize>) -> bool {
        range.clone().chain([range.end() + 1]).filter(|&k| k + 1 < c.len()).all(|k| accelerate_step(f, c.v_lo_mps[k], c.grade[k], 1.0, c.s_m[k + 1] - c.s_m[k]) >= c.v_lo_mps[k + 1] - 1e-9)
    }

    #[test]
    fn a_lower_bound_no_run_up_reaches_is_capped_and_one_a_run_up_reaches_is_kept() {
        use crate::energy_dp::{self, EnergyDpSettings};
        use crate::pmp::Beta;
        let f = ForceModel::default();
        let dp = |c: &Corridor| {
            let st = EnergyDpSettings { dv_mps: 0.05, ..EnergyDpSettings::new(Beta::Constant(f.beta_for_speed(kmh(80.0))), false) };
            energy_dp::solve(c, &f, &st).unwrap().status
        };
        // 80 km/h (v∆ = 4: 76–84 km/h) up 1 km of 6 %: from 84 km/h full power ends it far below 76
        let long = build_corridor(&cycle("0,80,0,0\n2000,80,6,0\n3000,80,0,0\n5000,80,0,0\n"), &table(&[]), &f, &CorridorSettings::default()).unwrap().corridor;
        let reach = reachable_speed(&long, &f);
        let mut c = long.clone();
        let capped = cap_lower_bound_to_reach(&mut c, &f);
        assert_eq!(capped.len(), 1, "{capped:?}");
        assert_eq!(capped[0].kind, IssueKind::LowerCapped);
        let (a, b) = (capped[0].s_from_m as usize, capped[0].s_to_m as usize);
        assert!(a > 2000 && a < 3000 && b > 3000, "{capped:?}");
        for k in 0..c.len() {
            if (a..=b).contains(&k) {
                assert!(c.v_lo_mps[k] < long.v_lo_mps[k] && c.v_lo_mps[k] <= reach[k] - REACH_MARGIN_MPS + 1e-12, "at {k} m");
            } else {
                assert_eq!(c.v_lo_mps[k], long.v_lo_mps[k], "at {k} m");
            }
        }
        // the capped bound rises back onto v_r − v∆ at full power, without a step
        assert!(followable(&c, &f, a..=b));
        assert!(capped[0].worst_shortfall_mps > kmh(10.0), "{capped:?}");
        // the direct reference finds no trajectory in the corridor as built, and one capped
        assert!(matches!(dp(&long), crate::pmp::Status::Infeasible { .. }), "{:?}", dp(&long));
        assert_eq!(dp(&c), crate::pmp::Status::Solved);
        // 100 m of 6 %: full power from v_lo cannot hold it (reported), a run-up from 84 km/h can
        let short = build_corridor(&cycle("0,80,0,0\n2000,80,6,0\n2100,80,0,0\n4000,80,0,0\n"), &table(&[]), &f, &CorridorSettings::default()).unwrap();
        assert!(short.issues.iter().any(|i| i.kind == IssueKind::LowerNotFollowable), "{:?}", short.issues);
        let mut c = short.corridor.clone();
        assert!(cap_lower_bound_to_reach(&mut c, &f).is_empty());
        assert_eq!(c, short.corridor);
        assert_eq!(dp(&c), crate::pmp::Status::Solved);
    }

    /// Urban Delivery's chapter 4 corridors have climbs a run-up takes (the benchmark's at
    /// 24 850 m is reported not followable from v_lo) and none it cannot: capping leaves them as
    /// built. Long Haul's (4, 1) asks 81 km/h up its 4.8 % climb: capped there alone.
    #[test]
    fn capping_leaves_urban_delivery_as_built_and_lowers_long_haul_on_its_long_climb() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().join("sample-data/cycles/vecto");
        let f = crate::vehicle::Vehicle::load("thesis-ch4").unwrap().force;
        let t = crate::stats::sample_decel_table();
        let built = |name: &str, dv: f64, ns: f64| build_corridor(&ReferenceCycle::from_vdri_file(&root.join(format!("{name}.vdri"))).unwrap(), &t, &f, &CorridorSettings::chapter4(dv, ns).unwrap()).unwrap();
        for (dv, ns) in [(1.0, 0.5), (4.0, 1.0), (6.0, 2.0)] {
            let b = built("UrbanDelivery", dv, ns);
            let mut c = b.corridor.clone();
            assert!(cap_lower_bound_to_reach(&mut c, &f).is_empty(), "({dv}, {ns})");
            assert_eq!(c, b.corridor);
        }
        let b = built("LongHaul", 4.0, 1.0);
        let mut c = b.corridor.clone();
        let capped = cap_lower_bound_to_reach(&mut c, &f);
        assert_eq!(capped.len(), 1, "{capped:?}");
        let i = &capped[0];
        assert!(i.s_from_m > 10_800.0 && i.s_from_m < 11_500.0 && i.s_to_m > 15_000.0 && i.s_to_m < 16_000.0, "{i:?}");
        assert!(i.worst_shortfall_mps > kmh(15.0) && i.worst_shortfall_mps < kmh(25.0), "{i:?}");
        assert!(followable(&c, &f, ((i.s_from_m - c.s_m[0]) as usize)..=((i.s_to_m - c.s_m[0]) as usize)));
    }

    #[test]
    fn inconsistent_and_unfollowable_corridors_are_reported() {
        // a 5 km/h section with a 10 km/h stop speed and v∆ = 1: v_lo > v_hi there
        let c = cycle("0,0,0,1\n10,5,0,0\n200,0,0,1\n");
        let st = CorridorSettings { dv_kmh: 1.0, stop_speed_kmh: 10.0, ..Default::default() };
        let b = build_corridor(&c, &table(&[]), &ForceModel::default(), &st).unwrap();
        let cross: Vec<_> = b.issues.iter().filter(|i| i.kind == IssueKind::LowerAboveUpper).collect();
        assert_eq!(cross.len(), 1, "{:?}", b.issues);
        assert!(cross[0].s_from_m > 0.0 && cross[0].s_to_m < 200.0 && cross[0].s_to_m > 150.0, "{:?}", cross[0]);
        // 80 km/h up a 6 % climb from 2000 to 3000 m: 250 kW cannot hold 76 km/h
        let c = cycle("0,80,0,0\n2000,80,6,0\n3000,80,0,0\n5000,80,0,0\n");
        let b = build_corridor(&c, &table(&[]), &ForceModel::default(), &CorridorSettings::default()).unwrap();
        let low: Vec<_> = b.issues.iter().filter(|i| i.kind == IssueKind::LowerNotFollowable).collect();
        assert_eq!(low.len(), 1, "{:?}", b.issues);
        assert_eq!((low[0].s_from_m, low[0].s_to_m), (2000.0, 3000.0));
        assert!(low[0].detail.contains("6.00 %"), "{}", low[0].detail);
        // the worst shortfall is the full-power speed loss over the whole climb, far more than
        // one step's deficit: at full power the truck ends the climb well below 76 km/h
        let f = ForceModel::default();
        let mut v = kmh(76.0);
        for _ in 0..1000 {
            v = accelerate_step(&f, v, 0.06, 1.0, 1.0);
        }
        assert!((low[0].worst_shortfall_mps - (kmh(76.0) - v)).abs() < 1e-9, "{:?} vs {}", low[0], kmh(76.0) - v);
        assert_eq!(low[0].worst_s_m, 3000.0);
        assert!(kmh(76.0) - v > kmh(10.0), "a 6 % climb at 250 kW costs more than 10 km/h");
        assert!(low[0].detail.contains("back on it"), "{}", low[0].detail);
        // with the repair the lower bound is the full-power envelope over the climb
        let st = CorridorSettings { repair_lower_bound: true, ..Default::default() };
        let r = build_corridor(&c, &table(&[]), &f, &st).unwrap();
        assert!(r.is_feasible(), "{:?}", r.issues);
        let rep: Vec<_> = r.issues.iter().filter(|i| i.kind == IssueKind::LowerRepaired).collect();
        assert_eq!(rep.len(), 1, "{:?}", r.issues);
        assert_eq!(rep[0].s_from_m, 2000.0);
        assert!((r.corridor.v_lo_mps[3000] - v).abs() < 1e-9);
        assert!((rep[0].worst_shortfall_mps - low[0].worst_shortfall_mps).abs() < 1e-9);
        assert!(r.corridor.v_lo_mps.iter().zip(&b.corridor.v_lo_mps).all(|(a, o)| a <= o));
        // 60 % power cannot pull away on a 12 % grade
        let c = cycle("0,0,12,1\n1,30,12,0\n500,0,0,1\n");
        let st = CorridorSettings { accel_power_fraction: 0.6, stop_speed_kmh: 10.0, ..Default::default() };
        let b = build_corridor(&c, &table(&[]), &ForceModel::default(), &st).unwrap();
        assert!(b.issues.iter().any(|i| i.kind == IssueKind::AccelerationStalls), "{:?}", b.issues);
    }

    /// Every VECTO cycle in sample-data, with the chapter 4 and chapter 5 settings and a uniform
    /// table: a valid corridor (v_lo ≤ v_hi, stops pinned), and with the repair no stretch the
    /// truck cannot follow except next to a reported stall.
    #[test]
    fn every_vecto_cycle_gives_a_valid_corridor() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample-data/cycles/vecto");
        let mut pairs = Vec::new();
        for b1 in 2..18u32 {
            for b2 in 0..b1 - 1 {
                pairs.push((b1, b2, 20u64, 0.5, 0.15));
            }
        }
        let t = table(&pairs);
        for name in ["UrbanDelivery", "LongHaul", "RegionalDelivery", "MunicipalUtility", "Construction"] {
            let c = ReferenceCycle::from_vdri_file(&dir.join(format!("{name}.vdri"))).unwrap();
            for st in [CorridorSettings::chapter4(4.0, 1.0).unwrap(), CorridorSettings::chapter5(1.0, 0.1).unwrap()] {
                let st = CorridorSettings { repair_lower_bound: true, ..st };
                let b = build_corridor(&c, &t, &ForceModel::default(), &st).unwrap();
                b.corridor.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
                assert_eq!(b.corridor.n_sections() as usize, c.resample(st.ds_m).unwrap().n_stops() - 1, "{name}");
                let stalls: Vec<_> = b.issues.iter().filter(|i| i.kind == IssueKind::AccelerationStalls).collect();
                for i in &b.issues {
                    match i.kind {
                        IssueKind::LowerRepaired | IssueKind::LowerCapped | IssueKind::AccelerationStalls => {}
                        IssueKind::LowerNotFollowable => assert!(
                            stalls.iter().any(|s| i.s_from_m >= s.s_from_m - st.ds_m && i.s_to_m <= s.s_to_m + 50.0 * st.ds_m),
                            "{name}: {i:?}"
                        ),
                        _ => panic!("{name}: {i:?}"),
                    }
                }
            }
        }
    }

    fn arb_cycle() -> impl Strategy<Value = String> {
        // rows every 20–400 m: a stop (v = 0) or a speed in 15..90 km/h, grade within ±2 %
        prop::collection::vec((20u32..400, prop::bool::weighted(0.2), 15u32..90, -20i32..20), 2..25).prop_map(|rows| {
            let mut s = 0u32;
            let mut text = String::from("0,0,0,1\n");
            for (ds, stop, v, g) in rows {
                s += ds;
                if stop {
                    text.push_str(&format!("{s},0,{},5\n", g as f64 / 10.0));
                } else {
                    text.push_str(&format!("{s},{v},{},0\n", g as f64 / 10.0));
                }
            }
            text.push_str(&format!("{},0,0,1\n", s + 50));
            text
        })
    }

    fn arb_table() -> impl Strategy<Value = DecelTable> {
        prop::collection::vec((2u32..18, 0u32..16, 1u64..50, 0.05f64..1.2, 0.0f64..0.5), 0..60).prop_map(|rows| {
            let mut bins: Vec<DecelBin> = Vec::new();
            for (b1, b2, count, dmu, sigma) in rows {
                if b2 + 2 <= b1 && !bins.iter().any(|b| b.bin1 == b1 && b.bin2 == b2) {
                    bins.push(DecelBin { bin1: b1, bin2: b2, count, dmu_mps2: dmu, sigma_mps2: sigma });
                }
            }
            DecelTable { bin_width_kmh: 5.0, top_kmh: 90.0, bins }
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        /// On any cycle with speeds ≥ 15 km/h and grades within ±2 %, the corridor is consistent
        /// (v_lo ≤ v_hi), pinned at stops, and the Table 4.1 truck can follow it.
        #[test]
        fn corridor_is_consistent_on_random_cycles(
            text in arb_cycle(),
            t in arb_table(),
            dv in 0.0f64..10.0,
            ns in 0.0f64..3.0,
            frac in 0.3f64..=1.0,
            stop10 in any::<bool>(),
            ds in prop::sample::select(vec![1.0, 2.0, 5.0, 10.0]),
        ) {
            let c = cycle(&text);
            let st = CorridorSettings {
                dv_kmh: dv,
                nsigma: ns,
                accel_power_fraction: frac,
                stop_speed_kmh: if stop10 { 10.0 } else { 0.0 },
                ds_m: ds,
                ..Default::default()
            };
            let b = build_corridor(&c, &t, &ForceModel::default(), &st).unwrap();
            let cor = &b.corridor;
            let v_stop = kmh(st.stop_speed_kmh);
            for k in 0..cor.len() {
                prop_assert!(cor.v_lo_mps[k].is_finite() && cor.v_hi_mps[k].is_finite());
                prop_assert!(cor.v_lo_mps[k] <= cor.v_hi_mps[k], "s = {}: {} > {}", cor.s_m[k], cor.v_lo_mps[k], cor.v_hi_mps[k]);
                prop_assert!(cor.v_lo_mps[k] >= v_stop - 1e-12);
                prop_assert!(cor.v_hi_mps[k] <= (cor.v_ref_mps[k] + kmh(dv)).max(v_stop) + 1e-12);
                if cor.v_ref_mps[k] == 0.0 {
                    prop_assert_eq!(cor.v_lo_mps[k], v_stop);
                    prop_assert_eq!(cor.v_hi_mps[k], v_stop);
                }
            }
            prop_assert!(b.issues.is_empty(), "{:?}", b.issues);
            prop_assert!(cor.validate().is_ok(), "{:?}", cor.validate());
            prop_assert_eq!(b.fallbacks.len(), b.drops.iter().filter(|d| d.rates.source != RateSource::Table).count());
        }
    }
}
