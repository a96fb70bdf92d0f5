//! Energy-optimal speed inside a corridor by Pontryagin's maximum principle (thesis 4.2–4.3).
//!
//! Where it sits: `corridor::Corridor` + `force::ForceModel` + β → [`solve`] → [`PmpSolution`]
//! (trajectory over distance, regime sequence with switch points, trip totals). The pipeline
//! command `corridor optimize pmp` runs it over a grid of corridors (thesis 4.5.1); the MPC
//! compares its closed loop against it; [`crate::energy_dp`] is the direct reference the tests
//! check it against.
//!
//! # Problem (4.11–4.12)
//!
//! minimise ∫ (F_t + γ_r F_br + β √(m / 2K)) ds subject to dK/ds = F_t + F_b + F_w + F_g (4.1),
//! the force limits (4.6, 4.8, 4.10) and the corridor K_l(s) ≤ K(s) ≤ K_u(s) (4.18–4.19), with
//! K = 0 at both ends of every stop-to-stop section. Without regeneration γ_r = 0.
//!
//! # Adjoint and regimes (4.15–4.22, section 4.3.2)
//!
//! H = F_t (ψ − 1) + F_br (ψ − γ_r) + F_bl ψ − β √(m/2K) + (F_w + F_g) ψ; the adjoint follows
//! dψ/ds = (1−ψ) ∂F_t/∂K + (γ_r−ψ) ∂F_br/∂K − ψ ∂F_bl/∂K − β √(m/(2K)³) + ψ ρA_f c_d/m + µ_u − µ_l
//! (4.22, with F_w' = −ρA_f c_d/m). Maximising H gives [`Regime`]: ψ > 1 full power, ψ = 1 partial
//! power, γ_r < ψ < 1 coasting, ψ = γ_r partial regeneration, 0 < ψ < γ_r full regeneration,
//! ψ = 0 partial braking, ψ < 0 full braking ([`control_for_psi`]).
//!
//! # Partial arcs (4.3.3–4.3.5)
//!
//! Partial power holds the stabilisation energy K_s of (4.25) ([`stabilisation_energy`]) when it
//! lies inside the corridor and the needed force is within [0, F_t,max]; otherwise it holds the
//! lower bound (K_s ≤ K_l, 4.27) or the upper bound (K_u ≤ K_s, 4.26). Partial (regenerative)
//! braking happens only on the upper bound (4.29a, 4.31a). Partial regeneration on the upper
//! bound is used where the needed braking force is within the regenerative limit (4.3.4).
//! [`classify_path`] applies these conditions interval by interval. Its K_u is the corridor's
//! upper bound where the truck can follow it: a drop steeper than braking at F_b,max (4.6)
//! allows is reached by braking at F_b,max ahead of it ([`braking_reach`]; the braking curves
//! of the statistics at µ + 2Σ ask for up to 150 kN on 26 t), as the direct reference's force
//! limits do.
//!
//! Note on (4.28)–(4.29): with ψ = γ_r, (4.22) gives β √(m/(2K)³) = γ_r ρA_f c_d/m, so the
//! stabilisation energy of regeneration is K_sr = K_s γ_r^(−2/3) > K_s ([`stabilisation_regen_energy`]);
//! the "+" in the printed (4.29) is a sign slip.
//!
//! # Linking (4.3.6) and jumps (4.3.7)
//!
//! A section is built left to right from *anchor arcs* (partial power at K_s, K_l or K_u, and
//! partial (regenerative) braking on K_u) joined by extremals of (4.1)+(4.22):
//!
//! * **Full-power links** leave the stop (K = 0) or an anchor in front of a climb the truck cannot
//!   hold, and rejoin the anchor path where full power reaches it again.
//! * **Coasting links** (coast, full regeneration) leave a ψ = 1 anchor at an exit point s₁ with
//!   ψ = 1 and end where ψ returns to 1 exactly on the path (downhill, fig. 4.1) or where K meets
//!   the upper bound exactly when ψ reaches the label of the braking arc there (before a stop or
//!   a speed drop). s₁ is found by bisection ("linking by entry and exit points").
//! * **Leaving the upper bound** after a braking arc, ψ may jump up (4.32: h_K = −1 for the
//!   upper bound); the jump is found by shooting on ψ(s⁺) so that the coast ends with ψ = 1 on
//!   the path.
//! * **Short sections** whose full-power start never reaches a ψ = 1 anchor are solved by
//!   shooting on the switch point from full power to coasting (equivalently on ψ(0)). Where
//!   full power meets a braking arc of K_u a metre after a launch (a crawl at a high β, ψ
//!   falling by 0.2 per metre), the switch may lie inside the interval of the meeting: the
//!   exits are shot up to the meeting itself where those on the grid leave the coast open.
//!   A run's substep in which ψ crosses γ_r is split there, and K_u is looked for on both
//!   pieces (full regeneration after the crossing would pull K back under K_u by the end).
//! * **Coasting under a short braking stretch of K_u.** Where full power meets K_u a few
//!   metres before holding it stops needing braking (a descent that eases along a flat K_u,
//!   just after a step up of it), arriving there would need ψ to jump down from ≥ 1 to the
//!   braking label, which 4.32 excludes: full power switches (ψ = 1) to a coast integrated back
//!   from the point where partial power holds K_u again, which stays within 2·10⁻³ of K_u and
//!   meets it there (`coast_under_braking`).
//! * **Exits on the full-power arc.** A stretch with ψ ≥ 1 runs from where full power starts
//!   (a stop, the foot of a climb) through the anchor it reaches; a coast may leave it anywhere,
//!   also before the anchor is reached (a 24 m crawl section where K_u is not worth reaching),
//!   and where full power would pass above the path on a downhill it switches to coasting
//!   earlier instead (K is never snapped down: that would be hidden braking).
//! * **Leaving the lower bound**, ψ may jump down (4.32, h_K = +1): where a coast from K_l only
//!   closes at once (ψ = 1 at the unstable balance K_s) or not at all, ψ(s⁺) ∈ (0, 1) is shot.
//! * **Corner touch of K_u.** A coast that meets K_u exactly where the bound stops needing
//!   braking (it rises right after) touches it; ψ may jump up there (4.32, h_K = −1), so
//!   arriving with ψ above the braking label closes the link.
//! * **Grazing K_l on the way to a braking arc.** Along a coast ψ' = c_a (ψ − (v_s/v)³) moves ψ
//!   by only a few per cent per 100 m, so a short coast cannot bring ψ from 1 to the label 0 of
//!   a friction-braking arc of K_u. When the latest exit whose coast stays above K_l still
//!   arrives with ψ too high, that coast grazes K_l: ψ jumps down at the touch point (4.32,
//!   h_K = +1) and ψ(s⁺) is shot so that it arrives with ψ = 0 (the K(s) of the coast does not
//!   depend on ψ ∈ (0, 1) without regeneration).
//!
//! On anchors ψ carries the value of the regime (1, γ_r or 0); on the constraint ψ jumps from
//! the braking label up to 1 where braking on K_u ends (a positive jump on the upper bound).
//!
//! # What is partial (stated honestly)
//!
//! * **Friction with regeneration is on K_l, and ψ of the links is not always closed**
//!   (`pmp::regen` module docs). With F_br at its limit the (γ_r − ψ) ∂F_br/∂K term of (4.22)
//!   makes friction on K_u non-optimal wherever γ_r P_br,max > β (4.31a leaves the term out)
//!   and friction on K_l optimal instead. After the builder below, every section is passed
//!   through `pmp::regen`'s linking: the trajectory is cut to the regeneration envelope into the
//!   stops (regeneration runs with γ_r P_br,max > β) and free arcs (full power, coasting, full
//!   regeneration) from every point are linked where they lower the cost (4.12). On the whole
//!   Urban Delivery cycle with regeneration the PMP is then within 0.02 % of
//!   [`crate::energy_dp`] in net energy and 0.09 % in trip time (it was +6.6 %), and the
//!   benchmark corridor's climb at 24.9 km gets its run-up. ψ along a changed stretch is
//!   rebuilt from the regimes (labels on partial arcs, (4.22) through runs of bang arcs); where
//!   it does not close within 2·10⁻³ (a band, a switch threshold, a closed end or the sign of a
//!   jump) the section is `approximate` with that residual, unless the whole-section rebuild below closes
//!   it (7 of 26 sections stayed approximate with regeneration at 35 km/h then; none since
//!   session 19). The builder does not anchor free-space partial regeneration at K_sr (4.29b);
//!   the linking of `pmp::regen` adds it: arcs onto K_sr held until the trajectory returns, and
//!   K_sr held on from where the trajectory leaves it.
//! * **Entering K_u below the label.** A link arriving on a braking arc of K_u with ψ below its
//!   label closes (ψ jumps up at the entry, 4.32 with h_K = −1); at the far end of a friction
//!   interval where K_u flattens into a regeneration arc, the arc entered is the latter.
//! * A climb the truck cannot hold at K_s is taken by the builder with full power from the last
//!   admissible point (no run-up before it); the linking of `pmp::regen` adds the run-up (a
//!   full-power arc ahead of the climb) where the builder's K would need traction beyond F_t,max.
//! * A link whose residual has no sign change is taken at the best end of its bracket and the
//!   section is reported as [`SectionStatus::Approximate`] with the residual. This is the
//!   documented fallback: the K(s) of such a link is still a feasible, continuous trajectory
//!   (no jumps of K); what is not closed is the ψ bookkeeping.
//! * **ψ rebuilt over the whole section.** Last, ψ is rebuilt over every section from its final
//!   K(s) (`pmp::regen::close_psi`): regimes from the mean forces, labels on partial arcs,
//!   (4.22) along runs of bang arcs split where they touch a bound, jumps only on a bound with
//!   the sign of 4.32; kept when it closes. This closes what the builder's bookkeeping left
//!   open (a coast leaving K_u towards a braking arc, shot for a ψ = 1 anchor; a coast grazing
//!   K_l inside a run).
//! * **`solved` is checked.** A section is `solved` only if its final K, ψ and regimes pass the
//!   necessary conditions (`pmp::regen::verify`: labels, bands, and every change of ψ that
//!   (4.22) does not give on a bound point with the sign of 4.32); a builder's `solved` that
//!   fails them is linked like an open section and reported `approximate` if it still fails.
//!   (On VECTO Municipal Utility 15 m crawl sections were "solved" at 2.3 times the direct
//!   reference's cost; a `solved` whose K jumps — a step of K_s taken in one metre — is not
//!   trusted either.) An interval with a switch inside it, or where an arc meets a bound inside
//!   it, is split for (4.22) in the rebuild and the check.
//! * **Links that place what the grid cannot** (`pmp::regen`, module docs): run-ups ahead of a
//!   step up of K_s, arcs integrated backward from a corner of a bound (a touch exactly on the
//!   corner), arcs back to the anchor held there, with regeneration arcs kept below the
//!   regeneration envelope and arcs to the singular arc K_sr of (4.29b).
//!
//! * **High β** (the study's sweep: K_s above K_u on most of a cycle, v_s up to 110 km/h).
//!   The builder's runs hold each RK4 step's control fixed (split where ψ crosses γ_r): a step
//!   across ψ = 0 blended a coast with full braking and made the shot's residual jump without a
//!   root; a run that starts below K_l meets it at once (an exit interpolated between grid
//!   points of a stretch leaving K_l); a switch within the touch tolerance of K_u is a touch only
//!   if K reaches the bound; exits from a partial arc inside an interval are checked from the
//!   exit (`Inside::Leave` in `pmp::regen`, and the builder's labelling of a shot full-power
//!   exit); and where the rebuild of ψ does not close, a coast's exit into a braking arc of K_u
//!   is shot off the grid (`pmp::regen::refine_exits`); where holding K_u starts or stops
//!   needing braking is a corner of the corner links (a coast touches K_u there).
//! * **Partial power holds the anchor path.** `verify` also rejects a partial-power arc off
//!   K_s clamped to the bounds (on K_u above K_s, µ_u < 0 by 4.22 with ψ ≡ 1): linking best
//!   first had held K_u above K_s for 366 m to the foot of a climb (0.2 kJ above the DP, 0.9 %
//!   faster) and called it `solved`. So does it partial regeneration riding a bound with the
//!   wrong multiplier sign (4.29a, c: on K_l only at or above K_sr, on K_u at or below it),
//!   judged by how far the multiplier holds ψ off the free solution over the arc: at β of
//!   10.8 km/h a "solved" section held K_u at 21 km/h by partial regeneration for 88 m into a
//!   stop, above K_sr (12.2 km/h), ψ held about 0.01 off. Where the linking leaves a section
//!   open, a wider linking
//!   is tried from the builder's trajectory and kept when it closes the section at no higher
//!   cost: each round takes the non-overlapping set of links with the largest total gain (not
//!   the best link first), corner links start from anywhere in the corridor, and full power
//!   from a corner holds the anchor path where it reaches it (a run-up that touches K_u at a
//!   corner and rejoins the partial-power arc at the top of the climb).
//! * **A coast meeting a flat bound inside an interval.** An interval whose start lies within
//!   the touch tolerance of a bound that the bang arc before it meets inside the interval
//!   carries that arc up to the meeting (a coast accelerating onto a flat K_u on a downhill).
//!
//! On the whole Urban Delivery cycle at (4 km/h, 1) every section is `solved` without
//! regeneration at β of 35 and 40 km/h, on the benchmark corridor and with β per subsection
//! (session 6; 18–19 before session 5), and with regeneration at both β (session 7; 25 in
//! session 6, 10 before session 5); at β of 55, 70 and 90 km/h every section without
//! regeneration, at 110 km/h 25 of 26; with regeneration at 70 km/h all 26, at 95 and 110 km/h
//! 20 of 26 (session 8). What is left is listed in the README ("Why sections end
//! `approximate`").
//!
//! Totals are computed from the K(s) samples on the corridor grid by [`evaluate`]: per interval
//! the mean control u = ΔK/Δs − F_env(K̄), split into traction, regeneration and friction braking,
//! and Δt = 2Δs/(v_i + v_{i+1}); the direct reference uses the same accounting.

mod regen;

use crate::corridor::Corridor;
use crate::force::{ForceModel, SlopeForces};
use serde::{Deserialize, Serialize};

/// The time weight β of (4.12), W.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Beta {
    /// One β for the whole cycle.
    Constant(f64),
    /// One β per corridor point (the benchmark of 4.3.8 sets it per subsection from v_ref).
    PerPoint(Vec<f64>),
}

impl Beta {
    /// The benchmark's β of section 4.3.8: ρ A_f c_d v_ref³ (4.14) per point, where v_ref = 0 at
    /// a stop takes the value of the nearest moving point of the same section.
    pub fn from_reference(corridor: &Corridor, force: &ForceModel) -> Beta {
        let n = corridor.len();
        let mut b: Vec<f64> = corridor.v_ref_mps.iter().map(|&v| force.beta_for_speed(v.max(0.0))).collect();
        // fill zeros from the previous moving point of the same section, then from the next one
        for i in 1..n {
            if b[i] <= 0.0 && b[i - 1] > 0.0 && corridor.section[i] == corridor.section[i - 1] {
                b[i] = b[i - 1];
            }
        }
        for i in (0..n.saturating_sub(1)).rev() {
            if b[i] <= 0.0 && b[i + 1] > 0.0 && corridor.section[i] == corridor.section[i + 1] {
                b[i] = b[i + 1];
            }
        }
        Beta::PerPoint(b)
    }

    /// β at point `i`.
    #[inline]
    pub fn at(&self, i: usize) -> f64 {
        match self {
            Beta::Constant(b) => *b,
            Beta::PerPoint(v) => v[i],
        }
    }
}

/// Settings of the PMP solver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PmpSettings {
    /// Time weight β (4.12), W.
    pub beta: Beta,
    /// Regenerative braking (4.9–4.10) with the model's γ_r; `false` sets γ_r = 0 in (4.12).
    pub regen: bool,
    /// Largest integration step of (4.1)+(4.22), m (RK4; default 0.5).
    #[serde(default = "default_h_max")]
    pub h_max_m: f64,
    /// Bisection stops when the bracket is below this, m (exit points) (default 1e-3).
    #[serde(default = "default_tol_s")]
    pub tol_s_m: f64,
}

fn default_h_max() -> f64 {
    0.5
}
fn default_tol_s() -> f64 {
    1e-3
}

impl PmpSettings {
    /// Settings with the documented defaults and the given β and regeneration switch.
    pub fn new(beta: Beta, regen: bool) -> Self {
        PmpSettings { beta, regen, h_max_m: default_h_max(), tol_s_m: default_tol_s() }
    }

    /// Checks the settings against a corridor.
    pub fn validate(&self, corridor: &Corridor) -> crate::Result<()> {
        if !(self.h_max_m.is_finite() && self.h_max_m > 0.0) {
            return Err(crate::Error::invalid("h_max_m", format!("must be > 0, got {}", self.h_max_m)));
        }
        if !(self.tol_s_m.is_finite() && self.tol_s_m > 0.0) {
            return Err(crate::Error::invalid("tol_s_m", format!("must be > 0, got {}", self.tol_s_m)));
        }
        match &self.beta {
            Beta::Constant(b) if !(b.is_finite() && *b > 0.0) => {
                return Err(crate::Error::invalid("beta", format!("must be finite and > 0, got {b}")));
            }
            Beta::PerPoint(v) if v.len() != corridor.len() => {
                return Err(crate::Error::invalid("beta", format!("{} values for {} corridor points", v.len(), corridor.len())));
            }
            Beta::PerPoint(v) => {
                if let Some(i) = v.iter().position(|b| !(b.is_finite() && *b > 0.0)) {
                    return Err(crate::Error::invalid("beta", format!("must be > 0 everywhere; {} at s = {} m", v[i], corridor.s_m[i])));
                }
            }
            _ => {}
        }
        Ok(())
    }
}

/// Validates a corridor for the chapter 4 solvers: equal lengths, strictly increasing s, finite
/// non-negative bounds.
pub fn validate_corridor(c: &Corridor) -> crate::Result<()> {
    let n = c.len();
    if n < 2 {
        return Err(crate::Error::invalid("corridor", format!("needs at least 2 points, has {n}")));
    }
    for (name, len) in [("v_ref_mps", c.v_ref_mps.len()), ("v_lo_mps", c.v_lo_mps.len()), ("v_hi_mps", c.v_hi_mps.len()), ("grade", c.grade.len()), ("section", c.section.len())] {
        if len != n {
            return Err(crate::Error::invalid("corridor", format!("{name} has {len} values, s_m has {n}")));
        }
    }
    for i in 0..n {
        if i + 1 < n && !(c.s_m[i + 1] > c.s_m[i]) {
            return Err(crate::Error::invalid("corridor", format!("s_m not strictly increasing at index {i} (s = {} m)", c.s_m[i])));
        }
        // v_hi < v_lo (a corridor issue the builder reports) is solved with v_hi := v_lo there
        if !(c.v_lo_mps[i] >= 0.0 && c.v_hi_mps[i] >= 0.0 && c.v_hi_mps[i].is_finite() && c.grade[i].is_finite()) {
            return Err(crate::Error::invalid(
                "corridor",
                format!("bounds must be finite and >= 0 at s = {} m: v_lo = {}, v_hi = {}, grade = {}", c.s_m[i], c.v_lo_mps[i], c.v_hi_mps[i], c.grade[i]),
            ));
        }
    }
    Ok(())
}

/// Regimes of section 4.3.2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Regime {
    /// ψ > 1: F_t = F_t,max(K).
    FullPower,
    /// ψ = 1: 0 ≤ F_t ≤ F_t,max, at K_s or on a bound.
    PartialPower,
    /// γ_r < ψ < 1: no force.
    Coasting,
    /// ψ = γ_r: partial regenerative braking (on the upper bound here).
    PartialRegen,
    /// 0 < ψ < γ_r: F_br = F_br,max(K).
    FullRegen,
    /// ψ = 0: friction braking beyond the regenerative limit (on the upper bound).
    PartialBraking,
    /// ψ < 0: F_b = F_b,max.
    FullBraking,
}

impl Regime {
    /// snake_case name used in tables.
    pub fn name(self) -> &'static str {
        match self {
            Regime::FullPower => "full_power",
            Regime::PartialPower => "partial_power",
            Regime::Coasting => "coasting",
            Regime::PartialRegen => "partial_regen",
            Regime::FullRegen => "full_regen",
            Regime::PartialBraking => "partial_braking",
            Regime::FullBraking => "full_braking",
        }
    }
}

/// Status of one section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum SectionStatus {
    /// Every link closed to tolerance.
    Solved,
    /// A link had no sign change in its residual; the trajectory is feasible but not an exact
    /// extremal there.
    Approximate { at_s_m: f64, residual: f64 },
    /// The corridor cannot be followed (full power falls below K_l, or braking beyond F_b,max).
    Infeasible { at_s_m: f64 },
}

/// Status of a whole solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Status {
    /// Every section solved.
    Solved,
    /// Some sections approximate (count and the first position).
    Approximate { sections: usize, first_at_s_m: f64 },
    /// At least one section infeasible (first position).
    Infeasible { at_s_m: f64 },
}

impl Status {
    /// Short label (`solved`, `approximate`, `infeasible`).
    pub fn label(&self) -> &'static str {
        match self {
            Status::Solved => "solved",
            Status::Approximate { .. } => "approximate",
            Status::Infeasible { .. } => "infeasible",
        }
    }
}

/// A change of regime at `s_m`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Switch {
    pub s_m: f64,
    pub from: Regime,
    pub to: Regime,
}

/// Totals over a trajectory (see [`evaluate`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Totals {
    /// ∫ F_t ds, J.
    pub energy_in_j: f64,
    /// γ_r ∫ |F_br| ds (0 without regeneration), J.
    pub energy_regen_j: f64,
    /// energy_in − energy_regen, J.
    pub energy_net_j: f64,
    /// Driving time (stop dwell times excluded), s.
    pub trip_time_s: f64,
    /// ∫ |F_a| ds, J.
    pub loss_air_j: f64,
    /// ∫ |F_r| ds, J.
    pub loss_roll_j: f64,
    /// Friction braking plus the unrecovered (1 − γ_r) share of regenerative braking, J.
    pub loss_brake_j: f64,
    /// Cost (4.12): energy_net + ∫ β dt, J.
    pub cost_j: f64,
    /// Largest traction excess over F_t,max(K̄) found in any interval, N (≈ 0 for a feasible run).
    pub max_traction_excess_n: f64,
    /// Largest braking beyond F_b,max (traction, regeneration and friction together) found in
    /// any interval, N (≈ 0 for a feasible run).
    #[serde(default)]
    pub max_braking_excess_n: f64,
}

/// Per-interval forces of a trajectory.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Forces {
    /// Mean traction F_t per interval (len n − 1), N.
    pub f_t_n: Vec<f64>,
    /// Mean regenerative force F_br (≤ 0), N.
    pub f_br_n: Vec<f64>,
    /// Mean friction braking F_bl (≤ 0), N.
    pub f_bl_n: Vec<f64>,
}

/// Accounting shared by PMP, the direct reference and anyone comparing against them: `k_j[i]`
/// at `s_m[i]` of the corridor points `range`.
pub fn evaluate(corridor: &Corridor, range: std::ops::Range<usize>, k_j: &[f64], force: &ForceModel, beta: &Beta, regen: bool) -> (Totals, Forces) {
    let gamma = if regen { force.gamma_r } else { 0.0 };
    let mut t = Totals::default();
    let mut f = Forces::default();
    let idx: Vec<usize> = range.collect();
    for w in 0..idx.len().saturating_sub(1) {
        let (i, j) = (idx[w], idx[w + 1]);
        let x = interval(corridor, i, j, force.slope_forces(corridor.grade[i]), k_j[w], k_j[w + 1], force, beta, regen);
        let (h, g) = (corridor.s_m[j] - corridor.s_m[i], corridor.grade[i]);
        t.max_traction_excess_n = t.max_traction_excess_n.max(x.ft - force.max_tractive_force(x.kbar));
        t.max_braking_excess_n = t.max_braking_excess_n.max(-(x.fbr + x.fbl) - force.f_b_max_n);
        t.energy_in_j += x.ft * h;
        t.energy_regen_j += gamma * (-x.fbr) * h;
        t.trip_time_s += x.dt;
        t.loss_air_j += force.air_coeff() * x.kbar * h;
        t.loss_roll_j += -force.rolling_force(g) * h;
        t.loss_brake_j += (-x.fbl + (1.0 - gamma) * (-x.fbr)) * h;
        t.cost_j += x.cost;
        f.f_t_n.push(x.ft);
        f.f_br_n.push(x.fbr);
        f.f_bl_n.push(x.fbl);
    }
    t.energy_net_j = t.energy_in_j - t.energy_regen_j;
    (t, f)
}

/// One interval of [`evaluate`]'s accounting.
struct Interval {
    ft: f64,
    fbr: f64,
    fbl: f64,
    kbar: f64,
    dt: f64,
    /// (F_t + γ_r F_br) h + β Δt, J.
    cost: f64,
}

/// Mean control of corridor interval i→j from K_a to K_b: u = ΔK/Δs − F_env(K̄), split into
/// traction, regeneration (up to its limit at K̄) and friction braking.
#[allow(clippy::too_many_arguments)]
#[inline]
fn interval(corridor: &Corridor, i: usize, j: usize, slope: SlopeForces, ka: f64, kb: f64, force: &ForceModel, beta: &Beta, regen: bool) -> Interval {
    let gamma = if regen { force.gamma_r } else { 0.0 };
    let h = corridor.s_m[j] - corridor.s_m[i];
    let (ka, kb) = (ka.max(0.0), kb.max(0.0));
    let kbar = 0.5 * (ka + kb);
    let u = (kb - ka) / h - force.environment_force_on(kbar, slope);
    let (va, vb) = (force.speed(ka), force.speed(kb));
    let dt = if va + vb > 0.0 { 2.0 * h / (va + vb) } else { f64::INFINITY };
    let b = 0.5 * (beta.at(i) + beta.at(j));
    let (ft, fbr, fbl) = if u >= 0.0 {
        (u, 0.0, 0.0)
    } else if regen {
        let r = (-u).min(force.max_regen_force(kbar));
        (0.0, -r, u + r)
    } else {
        (0.0, 0.0, u)
    };
    Interval { ft, fbr, fbl, kbar, dt, cost: (ft + gamma * fbr) * h + b * dt }
}

/// Result of one section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SectionResult {
    /// Section index (as in `Corridor::section`).
    pub section: u32,
    pub s_start_m: f64,
    pub s_end_m: f64,
    pub status: SectionStatus,
    /// Number of links (extremals between anchors) in the section.
    pub links: usize,
    pub totals: Totals,
}

/// The PMP solution on the corridor grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PmpSolution {
    /// Distance, m (the corridor grid).
    pub s_m: Vec<f64>,
    /// Kinetic energy K(s), J.
    pub k_j: Vec<f64>,
    /// Speed, m/s.
    pub v_mps: Vec<f64>,
    /// Adjoint ψ(s) (on anchors the regime's value; ψ(0⁺) of a stop may be large).
    pub psi: Vec<f64>,
    /// Regime on the interval starting at each point (the last point repeats the previous).
    pub regime: Vec<Regime>,
    /// Elapsed driving time at each point, s.
    pub t_s: Vec<f64>,
    /// Mean forces on the interval starting at each point (last repeats), N.
    pub f_t_n: Vec<f64>,
    pub f_br_n: Vec<f64>,
    pub f_bl_n: Vec<f64>,
    /// Regime changes.
    pub switches: Vec<Switch>,
    pub sections: Vec<SectionResult>,
    pub totals: Totals,
    pub status: Status,
    /// Wall time of the solve, s.
    pub solve_time_s: f64,
}

impl PmpSolution {
    /// Relative differences against a reference solution of the same problem (the direct
    /// reference of `energy_dp`): (net energy, trip time), each (self − reference) / reference.
    pub fn rel_diff(&self, reference: &PmpSolution) -> (f64, f64) {
        let (a, b) = (&self.totals, &reference.totals);
        ((a.energy_net_j - b.energy_net_j) / b.energy_net_j, (a.trip_time_s - b.trip_time_s) / b.trip_time_s)
    }
}

/// Stabilisation energy K_s of (4.25): β √(m/(2K)³) = ρ A_f c_d / m, J.
pub fn stabilisation_energy(force: &ForceModel, beta: f64) -> f64 {
    let ca = force.air_coeff();
    0.5 * (force.mass_kg * beta * beta / (ca * ca)).cbrt()
}

/// Stabilisation energy of partial regeneration K_sr (ψ = γ_r in 4.22): K_s γ_r^(−2/3), J.
pub fn stabilisation_regen_energy(force: &ForceModel, beta: f64) -> f64 {
    stabilisation_energy(force, beta) * force.gamma_r.powf(-2.0 / 3.0)
}

/// Forces of the regime given by ψ (maximiser of 4.16), with its K-derivatives, for ψ off the
/// singular values (1, γ_r, 0). Returns (F_t, F_br, F_bl, ∂F_t/∂K, ∂F_br/∂K, ∂F_bl/∂K).
pub fn control_for_psi(force: &ForceModel, regen: bool, psi: f64, k: f64) -> (Regime, [f64; 6]) {
    // (each limit and its derivative only for the regime that uses it: K^(−3/2) is a `powf`,
    // and coasting, which needs neither, is most of the builder's shooting on long descents)
    let k = k.max(1.0);
    let sq = (force.mass_kg / 2.0).sqrt();
    let gamma = if regen { force.gamma_r } else { 0.0 };
    if psi > 1.0 {
        let ftmax = force.max_tractive_force(k);
        let d_ft = if ftmax < force.f_t_max_n { -0.5 * force.p_max_w * sq * k.powf(-1.5) } else { 0.0 };
        return (Regime::FullPower, [ftmax, 0.0, 0.0, d_ft, 0.0, 0.0]);
    }
    if psi > gamma {
        return (Regime::Coasting, [0.0; 6]);
    }
    let (fbr_max, d_fbr) = if regen {
        let r = force.max_regen_force(k);
        // F_br = −P √(m/2K) → ∂F_br/∂K = +½ P √(m/2) K^(−3/2) when not capped
        (r, if r < force.f_b_max_n { 0.5 * force.p_rb_max_w * sq * k.powf(-1.5) } else { 0.0 })
    } else {
        (0.0, 0.0)
    };
    if psi > 0.0 {
        (Regime::FullRegen, [0.0, -fbr_max, 0.0, 0.0, d_fbr, 0.0])
    } else {
        // full braking: total F_b,max, the regenerative part at its limit
        (Regime::FullBraking, [0.0, -fbr_max, -(force.f_b_max_n - fbr_max), 0.0, d_fbr, -d_fbr])
    }
}

/// Right-hand side of (4.1) and (4.22) off the constraints (µ_u = µ_l = 0).
#[inline]
fn rhs(force: &ForceModel, regen: bool, beta: f64, slope: SlopeForces, k: f64, psi: f64) -> (f64, f64) {
    let (_, [ft, fbr, fbl, dft, dfbr, dfbl]) = control_for_psi(force, regen, psi, k);
    let kk = k.max(1.0);
    let dk = ft + fbr + fbl + force.environment_force_on(kk, slope);
    (dk, adjoint_rate(force, regen, beta, k, psi, [dft, dfbr, dfbl]))
}

/// [`rhs`] with the control of the regime that ψ = `rep` selects (for integration steps that
/// must not blend the forces of two arcs) and the adjoint rate at the actual ψ.
#[inline]
fn rhs_held(force: &ForceModel, regen: bool, beta: f64, slope: SlopeForces, k: f64, psi: f64, rep: f64) -> (f64, f64) {
    let (_, [ft, fbr, fbl, dft, dfbr, dfbl]) = control_for_psi(force, regen, rep, k);
    let kk = k.max(1.0);
    let dk = ft + fbr + fbl + force.environment_force_on(kk, slope);
    (dk, adjoint_rate(force, regen, beta, k, psi, [dft, dfbr, dfbl]))
}

/// dψ/ds of (4.22) off the constraints at K with the force derivatives
/// [∂F_t/∂K, ∂F_br/∂K, ∂F_bl/∂K] of the regime in force.
#[inline]
fn adjoint_rate(force: &ForceModel, regen: bool, beta: f64, k: f64, psi: f64, [dft, dfbr, dfbl]: [f64; 3]) -> f64 {
    let gamma = if regen { force.gamma_r } else { 0.0 };
    let kk = k.max(1.0);
    (1.0 - psi) * dft + (gamma - psi) * dfbr - psi * dfbl - beta * (force.mass_kg / (8.0 * kk * kk * kk)).sqrt() + psi * force.air_coeff()
}

/// Class of one grid interval of the anchor path P = clamp(K_s, K_l, K_u) (4.3.3–4.3.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathClass {
    /// Partial power holds P (ψ = 1): at K_s, K_l or K_u.
    PartialPower,
    /// P lies on K_u and needs braking within F_b,max: partial regeneration (ψ = γ_r) when the
    /// regenerative limit suffices, partial braking (ψ = 0) otherwise.
    UpperBraking { psi: f64 },
    /// Holding P needs more than F_t,max (a climb, a start from a stop).
    NeedsMorePower,
    /// Holding P needs braking off the upper bound (downhill at K_s or on K_l).
    NeedsBraking,
}

/// Whether K = `k` of the anchor path lies on the bound at `b` (within 10⁻⁹: the path is the
/// clamp of K_s, so it equals the bound there up to rounding).
fn path_on_bound(k: f64, b: f64) -> bool {
    (k - b).abs() <= 1e-9 * b.max(1.0)
}

/// Anchor path and its interval classes over points `i0..=i1` of a corridor.
pub struct Path {
    pub k_path: Vec<f64>,
    pub k_lo: Vec<f64>,
    pub k_hi: Vec<f64>,
    pub class: Vec<PathClass>,
    /// Needed force to hold K_u on each interval, N.
    pub f_req_upper: Vec<f64>,
}

/// The largest K at the start of an interval of length h (grade g) from which braking at
/// F_b,max reaches `kb` at its end: the mean control of [`interval`], u = ΔK/h − F_env(K̄) =
/// −F_b,max, solved for K_a (F_env is linear in K̄, 4.2–4.5), J.
pub fn braking_reach(force: &ForceModel, h: f64, grade: f64, kb: f64) -> f64 {
    let a = force.air_coeff();
    let r = force.rolling_force(grade) + force.grade_force(grade);
    (kb * (1.0 / h + 0.5 * a) + force.f_b_max_n - r) / (1.0 / h - 0.5 * a)
}

/// Applies the partial-arc conditions of 4.3.3–4.3.5 along a section.
pub fn classify_path(c: &Corridor, i0: usize, i1: usize, force: &ForceModel, beta: &Beta, regen: bool) -> Path {
    let n = i1 - i0 + 1;
    let k_lo: Vec<f64> = (i0..=i1).map(|i| force.kinetic_energy(c.v_lo_mps[i])).collect();
    let mut k_hi: Vec<f64> = (i0..=i1).map(|i| force.kinetic_energy(c.v_hi_mps[i]).max(force.kinetic_energy(c.v_lo_mps[i]))).collect();
    // K_u where the truck can follow it: a drop of K_u steeper than braking at F_b,max (a
    // braking curve of the statistics at µ + 2Σ, 3.9–5.8 m/s² against 100 kN on 26 t) is
    // reached by braking at F_b,max ahead of it, the largest K from which the next point's K_u
    // is still reachable over the interval (the interval means of [`evaluate`])
    for w in (0..n - 1).rev() {
        let i = i0 + w;
        let reach = braking_reach(force, c.s_m[i + 1] - c.s_m[i], c.grade[i], k_hi[w + 1]);
        k_hi[w] = k_hi[w].min(reach).max(k_lo[w]);
    }
    let k_path: Vec<f64> = (0..n).map(|w| stabilisation_energy(force, beta.at(i0 + w)).clamp(k_lo[w], k_hi[w])).collect();
    let mut class = Vec::with_capacity(n - 1);
    let mut f_req_upper = Vec::with_capacity(n - 1);
    for w in 0..n - 1 {
        let i = i0 + w;
        let h = c.s_m[i + 1] - c.s_m[i];
        let g = c.grade[i];
        let need = |ka: f64, kb: f64| (kb - ka) / h - force.environment_force(0.5 * (ka + kb), g);
        let fu = need(k_hi[w], k_hi[w + 1]);
        f_req_upper.push(fu);
        let (ka, kb) = (k_path[w], k_path[w + 1]);
        let f = need(ka, kb);
        let kbar = 0.5 * (ka + kb);
        let on_upper = path_on_bound(ka, k_hi[w]) && path_on_bound(kb, k_hi[w + 1]);
        let tol = 1e-6 * force.f_t_max_n;
        let cls = if f >= -tol && f <= force.max_tractive_force(kbar) + tol {
            PathClass::PartialPower
        } else if f > 0.0 {
            PathClass::NeedsMorePower
        } else if on_upper && kbar > 0.0 {
            let psi = if regen && -f <= force.max_regen_force(kbar) { force.gamma_r } else { 0.0 };
            PathClass::UpperBraking { psi }
        } else {
            PathClass::NeedsBraking
        };
        class.push(cls);
    }
    Path { k_path, k_lo, k_hi, class, f_req_upper }
}

/// Relative tolerance on the lower bound K_l (its full-power part is integrated by the corridor
/// builder with its own scheme), also used by the direct reference on F_t,max.
pub const LOWER_TOL: f64 = 1e-3;

/// Where a link integration stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    /// ψ came back up to 1 (at position s with K).
    PsiOne,
    /// K reached the upper bound where holding it needs braking with label ψ.
    Upper { label: f64 },
    /// K reached the upper bound where no braking is needed (full-power rejoin on K_u).
    UpperFree,
    /// ψ fell to 0 off the constraint.
    PsiZero,
    /// K fell to the lower bound.
    Lower,
    /// The end of the section.
    End,
}

/// What holding the upper bound needs on one interval ([`Section::upper_kind`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum UpperKind {
    Free,
    Braking { label: f64 },
    AboveRegenBalance,
}

/// One integrated link: samples at grid points after the start, and the event.
struct LinkRun {
    /// (grid offset w, K, ψ) at each grid point passed.
    samples: Vec<(usize, f64, f64)>,
    event: Event,
    /// Position (section offset, fraction) and state at the event.
    ev_w: usize,
    ev_s: f64,
    ev_k: f64,
    ev_psi: f64,
}

struct Section<'a> {
    c: &'a Corridor,
    force: &'a ForceModel,
    beta: &'a Beta,
    regen: bool,
    i0: usize,
    path: Path,
    /// Rolling and gravitational force of each interval's grade (`slopes[w]`: interval w).
    slopes: Vec<SlopeForces>,
    h_max: f64,
    tol_s: f64,
}

impl Section<'_> {
    fn n(&self) -> usize {
        self.path.k_path.len()
    }
    fn s(&self, w: usize) -> f64 {
        self.c.s_m[self.i0 + w]
    }
    fn lerp(v: &[f64], w: usize, frac: f64) -> f64 {
        if w + 1 >= v.len() {
            return v[v.len() - 1];
        }
        v[w] + (v[w + 1] - v[w]) * frac
    }
    fn k_hi_at(&self, w: usize, frac: f64) -> f64 {
        Self::lerp(&self.path.k_hi, w, frac)
    }
    fn k_lo_at(&self, w: usize, frac: f64) -> f64 {
        Self::lerp(&self.path.k_lo, w, frac)
    }
    fn k_path_at(&self, w: usize, frac: f64) -> f64 {
        Self::lerp(&self.path.k_path, w, frac)
    }

    /// Integrates (4.1)+(4.22) from position (w, frac) with (K, ψ). `forced_full_power`
    /// integrates K under full power only (ψ is not used) and stops when K reaches the path at a
    /// ψ = 1 anchor or the upper bound.
    fn run(&self, w0: usize, frac0: f64, k0: f64, psi0: f64, forced_full_power: bool) -> LinkRun {
        let n = self.n();
        let mut samples = Vec::new();
        let (mut k, mut psi) = (k0, psi0);
        let mut w = w0;
        let mut frac = frac0;
        let scale_k = self.path.k_hi.iter().cloned().fold(1.0, f64::max);
        let mut first = true;
        while w + 1 < n {
            let i = self.i0 + w;
            let len = self.s(w + 1) - self.s(w);
            let rem = len * (1.0 - frac);
            let nsub = (rem / self.h_max).ceil().max(1.0) as usize;
            let h = rem / nsub as f64;
            let slope = self.slopes[w];
            let beta = 0.5 * (self.beta.at(i) + self.beta.at(i + 1));
            for sub in 0..nsub {
                // one RK4 step of (4.1) and (4.22) over h from (k, p) with the control of the
                // regime that ψ = rep selects held fixed: the control switches where ψ crosses a
                // threshold, and RK4 stages on either side of a switch would blend two arcs
                let step = |k: f64, p: f64, h: f64, rep: f64| -> (f64, f64) {
                    let f = |k: f64, p: f64| -> (f64, f64) {
                        if forced_full_power {
                            let kk = k.max(1.0);
                            (self.force.max_tractive_force(kk) + self.force.environment_force_on(kk, slope), 0.0)
                        } else {
                            rhs_held(self.force, self.regen, beta, slope, k, p, rep)
                        }
                    };
                    let (a1, b1) = f(k, p);
                    let (a2, b2) = f(k + 0.5 * h * a1, p + 0.5 * h * b1);
                    let (a3, b3) = f(k + 0.5 * h * a2, p + 0.5 * h * b2);
                    let (a4, b4) = f(k + h * a3, p + h * b3);
                    ((k + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)).max(0.0), p + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4))
                };
                let (mut kn, mut pn) = step(k, psi, h, psi);
                let fr_a = frac + (1.0 - frac) * sub as f64 / nsub as f64;
                let fr_b = frac + (1.0 - frac) * (sub + 1) as f64 / nsub as f64;
                // the substep's pieces (k, ψ, fraction) at their ends: one, or two where ψ
                // crosses γ_r (coasting ↔ full regeneration), which does not end the run: the
                // step is split where it crosses (linear estimate) and goes on with the new
                // control (ψ crossing 1 or 0 ends the run at the event below). Events are
                // looked for on each piece: a coast may reach K_u before the crossing and
                // full regeneration pull K back under it by the end of the substep.
                let mut pieces = [(k, psi, fr_a), (f64::NAN, f64::NAN, f64::NAN), (f64::NAN, f64::NAN, f64::NAN)];
                let mut np = 1;
                if !forced_full_power && self.regen {
                    let gamma = self.force.gamma_r;
                    if (psi - gamma) * (pn - gamma) < 0.0 {
                        let x = ((psi - gamma) / (psi - pn)).clamp(0.0, 1.0);
                        let (km, pm) = step(k, psi, x * h, psi);
                        (kn, pn) = step(km, pm, (1.0 - x) * h, pn);
                        pieces[1] = (km, pm, fr_a + (fr_b - fr_a) * x);
                        np = 2;
                    }
                }
                pieces[np] = (kn, pn, fr_b);
                for q in 0..np {
                    let ((k, psi, fr_a), (kn, pn, fr_b)) = (pieces[q], pieces[q + 1]);
                    let first_piece = first && sub == 0 && q == 0;
                    // events, located by linear interpolation inside the piece
                    let mut best: Option<(f64, Event)> = None;
                    let mut consider = |x: f64, e: Event| {
                        if best.is_none_or(|(bx, _)| x < bx) {
                            best = Some((x, e));
                        }
                    };
                    let cross = |ga: f64, gb: f64| -> Option<f64> { (ga < 0.0 && gb >= 0.0).then(|| ga / (ga - gb)) };
                    let (hua, hub) = (k - self.k_hi_at(w, fr_a), kn - self.k_hi_at(w, fr_b));
                    if let Some(x) = cross(hua, hub).or_else(|| (first_piece && hua >= -1e-9 * scale_k && hub > hua).then_some(0.0)) {
                        consider(
                            x,
                            match self.upper_kind(w) {
                                UpperKind::Free => Event::UpperFree,
                                UpperKind::Braking { label } => Event::Upper { label },
                                // not an extremal (4.29a), but the free K_sr arc that should
                                // replace it is not linked: arrive as on a regeneration arc and
                                // let enter_upper mark the section approximate
                                UpperKind::AboveRegenBalance => Event::Upper { label: self.force.gamma_r },
                            },
                        );
                    }
                    if forced_full_power {
                        let anchor = matches!(self.path.class[w], PathClass::PartialPower | PathClass::UpperBraking { .. });
                        if anchor {
                            let (pa, pb) = (k - self.k_path_at(w, fr_a), kn - self.k_path_at(w, fr_b));
                            if let Some(x) = cross(pa, pb).or_else(|| (pa >= 0.0).then_some(0.0)) {
                                consider(x, Event::PsiOne);
                            }
                        }
                    } else {
                        if let Some(x) = cross(psi - 1.0, pn - 1.0) {
                            consider(x, Event::PsiOne);
                        }
                        if let Some(x) = cross(-psi, -pn) {
                            consider(x, Event::PsiZero);
                        }
                    }
                    // the lower bound comes from another integration of full power (the corridor
                    // builder's); a shortfall within LOWER_TOL of it is that integrator's error
                    let tol_l = |kl: f64| if forced_full_power { LOWER_TOL * kl + 1.0 } else { 1e-6 * scale_k };
                    let (kla, klb) = (self.k_lo_at(w, fr_a), self.k_lo_at(w, fr_b));
                    // (a run that starts below K_l, an exit interpolated between grid points of
                    // a stretch that leaves K_l, is below it at once: no crossing inside the step)
                    let (la, lb) = (kla - k - tol_l(kla), klb - kn - tol_l(klb));
                    if let Some(x) = cross(la, lb).or_else(|| (la >= 0.0).then_some(0.0)) {
                        consider(x, Event::Lower);
                    }
                    if let Some((x, e)) = best {
                        let fr = fr_a + (fr_b - fr_a) * x;
                        return LinkRun {
                            samples,
                            event: e,
                            ev_w: w,
                            ev_s: self.s(w) + fr * len,
                            ev_k: k + (kn - k) * x,
                            ev_psi: psi + (pn - psi) * x,
                        };
                    }
                }
                let (kla, klb) = (self.k_lo_at(w, fr_a), self.k_lo_at(w, fr_b));
                // within the tolerance, ride the lower bound where it rises (there it is the
                // builder's own full-power curve); a flat or falling K_l that full power cannot
                // hold (a climb) is not clamped, so the shortfall builds up to a Lower event
                k = if forced_full_power && klb > kla { kn.max(klb) } else { kn };
                psi = pn;
                first = false;
            }
            w += 1;
            frac = 0.0;
            samples.push((w, k, psi));
        }
        LinkRun { samples, event: Event::End, ev_w: n - 1, ev_s: self.s(n - 1), ev_k: k, ev_psi: psi }
    }

    /// What holding K_u on interval w needs (4.3.4, 4.3.5): nothing, partial regeneration
    /// (ψ = γ_r, only where K_u ≤ K_sr: 4.29a has µ_u = β √(m/(2K)³) − γ_r ρA_f c_d/m ≥ 0
    /// there), or partial braking (ψ = 0, where the regenerative limit does not suffice; 4.31a
    /// has µ_u > 0 everywhere).
    fn upper_kind(&self, w: usize) -> UpperKind {
        let fr = -self.path.f_req_upper[w];
        if fr <= 0.0 {
            return UpperKind::Free;
        }
        let kbar = 0.5 * (self.path.k_hi[w] + self.path.k_hi[w + 1]);
        if !self.regen || fr > self.force.max_regen_force(kbar) {
            return UpperKind::Braking { label: 0.0 };
        }
        let beta = 0.5 * (self.beta.at(self.i0 + w) + self.beta.at(self.i0 + w + 1));
        if kbar <= stabilisation_regen_energy(self.force, beta) * (1.0 + 1e-9) {
            UpperKind::Braking { label: self.force.gamma_r }
        } else {
            UpperKind::AboveRegenBalance
        }
    }

    /// Residual of a coasting link (positive: left too late / ψ too high).
    fn residual(&self, r: &LinkRun) -> f64 {
        let scale_k = self.path.k_hi.iter().cloned().fold(1.0, f64::max);
        let frac = ((r.ev_s - self.s(r.ev_w)) / (self.s((r.ev_w + 1).min(self.n() - 1)) - self.s(r.ev_w)).max(1e-12)).clamp(0.0, 1.0);
        match r.event {
            Event::PsiOne => (r.ev_k - self.k_path_at(r.ev_w, frac)) / scale_k,
            // arriving below the label closes too: ψ jumps up at the entry of K_u (4.32,
            // h_K = −1); the latest such exit (or the highest ψ(s⁺)) is the bracket's boundary
            Event::Upper { label } => {
                // met at the far end of its interval (a corner of K_u): the arc entered is the
                // next interval's, whose label may be higher (friction → regeneration where
                // the drop of the bound ends; a corner that needs no braking after it is the
                // corner touch of link_coast_inner)
                let next = r.ev_w + 1;
                let lab = if next + 1 < self.n() && self.s(next) - r.ev_s <= 0.05 {
                    match self.upper_kind(next) {
                        UpperKind::Braking { label: l2 } => label.max(l2),
                        UpperKind::Free => label,
                        UpperKind::AboveRegenBalance => label.max(self.force.gamma_r),
                    }
                } else {
                    label
                };
                (r.ev_psi - lab).max(0.0)
            }
            Event::UpperFree => 1.0,
            Event::PsiZero => (r.ev_k - self.k_hi_at(r.ev_w, frac)) / scale_k - 1e-12,
            Event::Lower => -1.0,
            Event::End => -1.0,
        }
    }
}

macro_rules! trace {
    ($($t:tt)*) => {
        if cfg!(test) && std::env::var("PMP_TRACE").is_ok() { eprintln!($($t)*); }
    };
}

/// Builder of one section's trajectory.
#[derive(Clone)]
struct Built {
    k: Vec<f64>,
    psi: Vec<f64>,
    regime: Vec<Regime>,
    links: usize,
    status: SectionStatus,
}

/// Keeps the worst status of a section.
fn note(b: &mut Built, st: SectionStatus) {
    let rank = |s: &SectionStatus| match s {
        SectionStatus::Solved => 0,
        SectionStatus::Approximate { .. } => 1,
        SectionStatus::Infeasible { .. } => 2,
    };
    if rank(&st) > rank(&b.status) {
        b.status = st;
    }
}

fn regime_of_psi(force: &ForceModel, regen: bool, psi: f64) -> Regime {
    control_for_psi(force, regen, psi, 1e6).0
}

/// Longest braking stretch of K_u that a full-power arc may coast under, in grid intervals.
const COAST_UNDER_MAX: usize = 20;

/// Full power from point `w0` meets K_u inside interval `m`, where holding K_u needs braking,
/// and a few intervals on (at most [`COAST_UNDER_MAX`]) partial power holds K_u again, with
/// so little braking between that a coast stays within the rebuild's touch tolerance
/// ([`regen::TOUCH_TOL`], 2·10⁻³) of K_u there: the
/// extremal coasts under K_u instead of braking on it — full power up to where it meets the
/// coast integrated backward from that anchor point a (ψ = 1 there, a switch between touching
/// bands), the coast (accelerating on the downhill that made holding K_u need braking) up to
/// a, where ψ may jump up onto K_u (4.32). Arriving on the braking stretch would need ψ to
/// jump down from ≥ 1 to γ_r or 0, which 4.32 excludes, and coasts off the full-power arc
/// before it fall far below K_u ((2, 2) section 19 at v_s of 94 km/h: to K_l, 154 kJ above
/// the DP). Returns the interval of the switch x, the anchor point a and K of the coast at
/// x + 1..=a; `None` where the stretch is longer, ends otherwise, or the coast leaves the
/// corridor or never meets the full-power arc.
fn coast_under_braking(sec: &Section, k: &[f64], w0: usize, m: usize) -> Option<(usize, usize, Vec<f64>)> {
    let n = sec.n();
    let p = &sec.path;
    let on_upper = |x: usize| path_on_bound(p.k_path[x], p.k_hi[x]);
    let a = (m + 1..(m + 1 + COAST_UNDER_MAX).min(n - 1)).find(|&x| !matches!(p.class[x], PathClass::UpperBraking { .. }))?;
    if p.class[a] != PathClass::PartialPower || !on_upper(a) || !(m..a).all(on_upper) {
        return None;
    }
    let mut kc = vec![f64::NAN; a + 1];
    kc[a] = p.k_path[a];
    for y in (w0..a).rev() {
        kc[y] = regen::integrate(sec, y, kc[y + 1], true, |_| 0.0);
        if kc[y] > p.k_hi[y] * (1.0 + 1e-9) || kc[y] < p.k_lo[y] {
            return None;
        }
        if y <= m && k[y] <= kc[y] {
            return Some((y, a, kc[y + 1..=a].to_vec()));
        }
        if p.k_hi[y] - kc[y] > regen::TOUCH_TOL * p.k_hi[y] {
            // (a coast that falls more than the touch tolerance of the rebuild under K_u:
            // holding K_u needs real braking there — a crawl into regeneration after a launch,
            // which the builder's coasts onto the braking arc link instead)
            return None;
        }
    }
    None
}

/// Solves one stop-to-stop section over corridor points i0..=i1.
fn solve_section(sec: &Section) -> Built {
    let n = sec.n();
    let force = sec.force;
    let regen = sec.regen;
    let mut b = Built { k: vec![f64::NAN; n], psi: vec![f64::NAN; n], regime: vec![Regime::Coasting; n], links: 0, status: SectionStatus::Solved };
    // where the current ψ = 1 stretch (full power or partial power) started: exits may be taken
    // from it (short sections: switching from full power straight to coasting)
    let mut exit_lo: usize = 0;
    let mut w: usize = 0; // current grid offset; b.k[w] is set and the truck is on the path or at rest
    b.k[0] = sec.path.k_path[0].min(sec.path.k_hi[0]);
    let fill_run = |b: &mut Built, run: &LinkRun, full: bool| {
        for &(ww, k, p) in &run.samples {
            b.k[ww] = k;
            // full-power links integrate K only: ψ there comes from the backward integration
            // (or is 1 at a switch to coasting)
            b.psi[ww] = if full { f64::NAN } else { p };
            b.regime[ww - 1] = if full { Regime::FullPower } else { regime_of_psi(force, regen, p) };
        }
    };
    let mut guard = 0usize;
    while w + 1 < n {
        guard += 1;
        if guard > 4 * n + 100 {
            note(&mut b, SectionStatus::Approximate { at_s_m: sec.s(w), residual: f64::NAN });
            break;
        }
        let on_path = (b.k[w] - sec.path.k_path[w]).abs() <= 1e-6 * sec.path.k_hi[w].max(1.0);
        let cls = sec.path.class[w];
        trace!("at s {} k {} path {} on_path {on_path} cls {cls:?} exit_lo {}", sec.s(w), b.k[w], sec.path.k_path[w], sec.s(exit_lo));
        if !on_path || cls == PathClass::NeedsMorePower {
            // full-power link from (w, K) until the path is reached at an anchor
            let run = sec.run(w, 0.0, b.k[w], 2.0, true);
            b.links += 1;
            if b.psi[w].is_nan() {
                b.psi[w] = 1.0;
            }
            b.regime[w] = Regime::FullPower;
            fill_run(&mut b, &run, true);
            // full power that meets K_u a few metres before holding it stops needing braking (a
            // grade change along a flat K_u after a step up of it): it switches to a coast under
            // K_u that meets it where partial power takes over ([`coast_under_braking`])
            let under = matches!(run.event, Event::Upper { .. }).then(|| coast_under_braking(sec, &b.k, w, run.ev_w)).flatten();
            if let Some((x, a, kc)) = under {
                for (y, &k) in (x + 1..=a).zip(&kc) {
                    b.k[y] = k;
                    b.psi[y] = f64::NAN;
                }
                b.regime[x] = Regime::FullPower;
                for y in x + 1..a {
                    b.regime[y] = Regime::Coasting;
                }
                b.links += 1;
                w = a;
                continue;
            }
            match run.event {
                Event::UpperFree => {
                    let entry = run.ev_w + 1;
                    w = enter_upper(sec, &mut b, &run);
                    // full power that reaches K_u and holds it keeps one ψ ≥ 1 stretch: a later
                    // coast may leave it anywhere, also on the full-power curve (a short section
                    // where K_u is never worth reaching); a braking arc on K_u starts a new one
                    if b.regime[entry.min(w)..w].iter().any(|r| matches!(r, Regime::PartialBraking | Regime::PartialRegen)) {
                        exit_lo = w;
                    }
                }
                Event::PsiOne => {
                    let we = run.ev_w + 1;
                    let len = sec.s(we.min(n - 1)) - sec.s(run.ev_w);
                    let frac = if len > 0.0 { ((run.ev_s - sec.s(run.ev_w)) / len).clamp(0.0, 1.0) } else { 0.0 };
                    let overshoot = run.ev_k - sec.k_path_at(run.ev_w, frac);
                    if overshoot > 1e-6 * sec.path.k_hi[run.ev_w].max(1.0) + 1.0 {
                        // full power passed above the path where holding it needs braking (a
                        // downhill after a rise of the bounds) and meets an anchor only from
                        // above: switch to coasting earlier on this full-power curve instead
                        // of snapping K down (bisection on the switch point)
                        if let Some((wexit, run2, res)) = link_coast(sec, &b, exit_lo.min(run.ev_w), run.ev_w, None) {
                            if res.abs() <= 1e-3 {
                                for x in wexit + 1..=run.ev_w {
                                    b.k[x] = f64::NAN;
                                }
                                fill_run(&mut b, &run2, false);
                                b.regime[wexit] = Regime::Coasting;
                                b.links += 1;
                                w = finish_link(sec, &mut b, &run2);
                                exit_lo = w;
                                continue;
                            }
                        }
                        note(&mut b, SectionStatus::Approximate { at_s_m: run.ev_s, residual: overshoot / sec.path.k_hi[run.ev_w].max(1.0) });
                    }
                    if we < n {
                        b.k[we] = sec.path.k_path[we];
                        b.regime[run.ev_w] = Regime::FullPower;
                        w = we;
                    } else {
                        w = n - 1;
                    }
                    // full power reaching the path: ψ from backward integration (set below)
                }
                Event::Upper { .. } => {
                    // full power hit the braking part of K_u before any ψ = 1 anchor: short-section
                    // case, shoot on the switch point to coasting along this full-power curve
                    let we = run.ev_w;
                    let wstart = exit_lo;
                    // exits also inside the interval where full power meets K_u, up to the
                    // meeting (a coast onto a braking arc a metre after a launch at a high β)
                    let len = sec.s((we + 1).min(n - 1)) - sec.s(we);
                    let tail = (len > 0.0 && we >= wstart).then(|| (((run.ev_s - sec.s(we)) / len).clamp(0.0, 1.0), run.ev_k));
                    let mut coast = link_coast(sec, &b, wstart, we.max(wstart), None);
                    if coast.as_ref().is_none_or(|c| c.2.abs() > 1e-3) && tail.is_some() {
                        // (only where the grid exits leave it open: the tail's exits near the
                        // meeting also reach a balance at K_s, a rejoin of no length)
                        if let Some(c) = link_coast(sec, &b, wstart, we.max(wstart), tail).filter(|c| c.2.abs() <= 1e-3) {
                            coast = Some(c);
                        }
                    }
                    match coast {
                        Some((wexit, run2, res)) => {
                            fill_run(&mut b, &run2, false);
                            b.links += 1;
                            if res.abs() > 1e-3 {
                                note(&mut b, SectionStatus::Approximate { at_s_m: sec.s(wexit), residual: res });
                            }
                            // the coast may end on the path (ψ = 1) or on K_u
                            w = finish_link(sec, &mut b, &run2);
                            exit_lo = w;
                            continue;
                        }
                        None => {
                            note(&mut b, SectionStatus::Infeasible { at_s_m: sec.s(we) });
                            w = follow_upper_fallback(sec, &mut b, we);
                        }
                    }
                }
                Event::Lower => {
                    // full power falls below K_l: a climb the truck cannot take at K_l without a
                    // run-up (not linked, module docs); K is put on K_l there (its traction
                    // excess shows in the totals) and the section is approximate, not solved
                    // (a rising K_l that full power cannot follow is infeasible outright)
                    let we = (run.ev_w + 1).min(n - 1);
                    if sec.path.k_lo[we] > sec.path.k_lo[run.ev_w] {
                        note(&mut b, SectionStatus::Infeasible { at_s_m: run.ev_s });
                    } else {
                        note(&mut b, SectionStatus::Approximate { at_s_m: run.ev_s, residual: -1.0 });
                    }
                    let we = run.ev_w + 1;
                    for x in w + 1..=we.min(n - 1) {
                        if b.k[x].is_nan() {
                            b.k[x] = sec.path.k_lo[x];
                        }
                    }
                    w = we.min(n - 1);
                }
                Event::End => {
                    w = n - 1;
                }
                Event::PsiZero => unreachable!(),
            }
            continue;
        }
        // on the path at an anchor
        match cls {
            PathClass::PartialPower => {
                b.psi[w] = 1.0;
                b.regime[w] = Regime::PartialPower;
                // find the end of this partial-power stretch
                let mut j = w;
                while j + 1 < n && sec.path.class[j] == PathClass::PartialPower {
                    j += 1;
                }
                if j + 1 >= n {
                    for x in w + 1..n {
                        b.k[x] = sec.path.k_path[x];
                        b.psi[x] = 1.0;
                        b.regime[x - 1] = Regime::PartialPower;
                    }
                    w = n - 1;
                    continue;
                }
                match sec.path.class[j] {
                    PathClass::NeedsMorePower => {
                        for x in w + 1..=j {
                            b.k[x] = sec.path.k_path[x];
                            b.psi[x] = 1.0;
                            b.regime[x - 1] = Regime::PartialPower;
                        }
                        // the next iteration starts the full-power link from here; the ψ ≥ 1
                        // stretch goes on (exits stay possible from exit_lo)
                        w = j;
                        exit_lo = exit_lo.min(w);
                    }
                    _ => {
                        // coasting link leaving this ψ = 1 stretch (exits from exit_lo..=j)
                        for x in w + 1..=j {
                            b.k[x] = sec.path.k_path[x];
                            b.psi[x] = 1.0;
                            b.regime[x - 1] = Regime::PartialPower;
                        }
                        let lo = exit_lo.min(w);
                        match link_coast(sec, &b, lo, j, None) {
                            Some((wexit, run, res)) => {
                                b.links += 1;
                                if res.abs() > 1e-3 {
                                    note(&mut b, SectionStatus::Approximate { at_s_m: sec.s(wexit), residual: res });
                                }
                                // the trajectory after the exit point is the link
                                for x in wexit + 1..=j {
                                    b.k[x] = f64::NAN;
                                }
                                fill_run(&mut b, &run, false);
                                b.regime[wexit] = Regime::Coasting;
                                w = finish_link(sec, &mut b, &run);
                                exit_lo = w;
                            }
                            None => {
                                note(&mut b, SectionStatus::Infeasible { at_s_m: sec.s(j) });
                                w = follow_upper_fallback(sec, &mut b, j);
                                exit_lo = w;
                            }
                        }
                    }
                }
            }
            PathClass::UpperBraking { psi } => {
                b.psi[w] = psi;
                b.regime[w] = if psi > 0.0 { Regime::PartialRegen } else { Regime::PartialBraking };
                let mut j = w;
                while j + 1 < n && matches!(sec.path.class[j], PathClass::UpperBraking { .. }) {
                    b.k[j + 1] = sec.path.k_path[j + 1];
                    let p = match sec.path.class[j] {
                        PathClass::UpperBraking { psi } => psi,
                        _ => 0.0,
                    };
                    b.regime[j] = if p > 0.0 { Regime::PartialRegen } else { Regime::PartialBraking };
                    b.psi[j] = p;
                    j += 1;
                }
                if j + 1 < n && sec.path.class[j] == PathClass::NeedsBraking {
                    // leave K_u with a positive jump of ψ (4.32), shooting on ψ(s⁺)
                    let w2 = leave_upper(sec, &mut b, j);
                    w = w2;
                } else {
                    w = j;
                }
                exit_lo = w;
            }
            PathClass::NeedsBraking => {
                // on the path but holding it needs braking off K_u: coast from here
                b.psi[w] = 1.0;
                match link_coast(sec, &b, exit_lo.min(w), w, None) {
                    Some((wexit, run, res)) => {
                        b.links += 1;
                        if res.abs() > 1e-3 {
                            note(&mut b, SectionStatus::Approximate { at_s_m: sec.s(wexit), residual: res });
                        }
                        for x in wexit + 1..=w {
                            b.k[x] = f64::NAN;
                        }
                        fill_run(&mut b, &run, false);
                        b.regime[wexit] = Regime::Coasting;
                        w = finish_link(sec, &mut b, &run);
                        exit_lo = w;
                    }
                    None => {
                        note(&mut b, SectionStatus::Infeasible { at_s_m: sec.s(w) });
                        w = follow_upper_fallback(sec, &mut b, w);
                        exit_lo = w;
                    }
                }
            }
            PathClass::NeedsMorePower => unreachable!(),
        }
    }
    // the last point: a stop
    b.regime[n - 1] = if n >= 2 { b.regime[n - 2] } else { Regime::Coasting };
    for x in 0..n {
        if b.k[x].is_nan() {
            b.k[x] = sec.path.k_path[x];
        }
    }
    // ψ on full-power stretches: backward integration of (4.22) from the point where they
    // rejoin an anchor (ψ = 1 there)
    backfill_full_power_psi(sec, &mut b);
    for x in 0..n {
        if b.psi[x].is_nan() {
            b.psi[x] = 1.0;
        }
    }
    b
}

/// ψ along full-power stretches by integrating (4.22) backward from ψ = 1 at their end.
fn backfill_full_power_psi(sec: &Section, b: &mut Built) {
    let n = sec.n();
    let mut x = n - 1;
    while x > 0 {
        if b.regime[x - 1] == Regime::FullPower {
            let end = x;
            // a full-power stretch ends where ψ comes down to 1 (an anchor or the switch to coasting)
            let mut psi: f64 = 1.0;
            if b.psi[end].is_nan() {
                b.psi[end] = 1.0;
            }
            // (4.22) is linear in ψ on full power: ψ = ψ_p + ν φ with ψ_p(end) = 1 and φ the
            // homogeneous solution, φ(end) = 1. Where the arc enters K_l, ψ may jump down there
            // (4.32, h_K = +1), so ψ(end⁻) = 1 + ν with the least ν ≥ 0 keeping ψ ≥ 1 on the arc
            // (above K_s, ψ' > 0 at ψ = 1 and ψ_p alone would dip below 1 before the entry).
            let mut phi: f64 = 1.0;
            let mut y = end;
            let mut arc = Vec::new();
            while y > 0 && b.regime[y - 1] == Regime::FullPower {
                let i = sec.i0 + y - 1;
                let h = sec.s(y) - sec.s(y - 1);
                let kbar = 0.5 * (b.k[y] + b.k[y - 1]).max(1.0);
                let beta = 0.5 * (sec.beta.at(i) + sec.beta.at(i + 1));
                let slope = sec.slopes[y - 1];
                let (_, d1) = rhs(sec.force, sec.regen, beta, slope, kbar, 1.0 + 1e-12);
                let (_, d2) = rhs(sec.force, sec.regen, beta, slope, kbar, 2.0);
                let a = (d2 - d1) / (1.0 - 1e-12);
                let (_, dpsi) = rhs(sec.force, sec.regen, beta, slope, kbar, psi.max(1.0 + 1e-12));
                psi -= h * dpsi;
                phi -= h * a * phi;
                y -= 1;
                arc.push((y, psi, phi));
            }
            let kl = sec.path.k_lo[end];
            let enters_lower = kl > 0.0 && (b.k[end] - kl).abs() <= 1e-6 * sec.path.k_hi[end].max(1.0) + LOWER_TOL * kl;
            let nu = if enters_lower { arc.iter().filter(|x| x.2 > 0.0).map(|&(_, p, f)| (1.0 - p) / f).fold(0.0, f64::max) } else { 0.0 };
            for &(yy, p, f) in &arc {
                b.psi[yy] = p + nu * f;
            }
            x = y;
        } else {
            x -= 1;
        }
    }
}

/// Bisection on the exit point s₁ ∈ [s(lo), s(hi)] of a coasting link leaving a ψ = 1 stretch
/// whose K is `b.k` (partial power or full power). Returns (exit offset, run, residual).
/// `tail` = (θ, K): the stretch goes on into interval `hi` up to its fraction θ, where K is
/// reached (full power meeting K_u inside that interval; K linear in between).
fn link_coast(sec: &Section, b: &Built, lo: usize, hi: usize, tail: Option<(f64, f64)>) -> Option<(usize, LinkRun, f64)> {
    let mut r = link_coast_inner(sec, b, lo, hi, tail);
    // A coast that closes only at a zero-length rejoin (ψ = 1 at once: the unstable balance at
    // K_s) or does not close at all, from a point on the lower bound: leaving K_l, ψ may jump
    // down (4.32 with h_K = +1 for the lower bound), so shoot on ψ(s⁺) ∈ (0, 1) there — at the
    // end of the stretch (where holding K_l starts to need braking) or at the exit found.
    let degenerate = |w: usize, run: &LinkRun, res: f64| res.abs() > 1e-3 || (run.event == Event::PsiOne && run.ev_s - sec.s(w) < 0.5 * (sec.s((w + 1).min(sec.n() - 1)) - sec.s(w)).max(1e-9) + 1e-6);
    if r.as_ref().is_some_and(|(w, run, res)| degenerate(*w, run, *res)) {
        let w_found = r.as_ref().map(|x| x.0).unwrap_or(hi);
        for w in [hi, w_found] {
            let kl = sec.path.k_lo[w];
            if !b.k[w].is_nan() && (b.k[w] - kl).abs() <= 1e-6 * sec.path.k_hi[w].max(1.0) + LOWER_TOL * kl && kl > 0.0 {
                if let Some((run, res)) = shoot_psi(sec, w, b.k[w], 1e-9, 1.0 - 1e-9) {
                    if res.abs() <= 1e-3 && !degenerate(w, &run, res) {
                        r = Some((w, run, res));
                        break;
                    }
                }
            }
        }
    }
    if let Some((w, run, res)) = &r {
        trace!("link_coast [{}, {}] -> exit {} ev {:?} at {} k {} psi {} res {res}", sec.s(lo), sec.s(hi), sec.s(*w), run.event, run.ev_s, run.ev_k, run.ev_psi);
    }
    r
}

fn link_coast_inner(sec: &Section, b: &Built, lo: usize, hi: usize, tail: Option<(f64, f64)>) -> Option<(usize, LinkRun, f64)> {
    // the tail's last 10⁻⁶ of an interval is left out: an exit at the meeting itself is the
    // meeting, not a coast
    let tail = tail.filter(|t| t.0 > 2e-6).map(|(th, k)| (th - 1e-6, k, th));
    let eval = |x: f64| -> (usize, LinkRun, f64) {
        // exit position x in [lo, hi] (or [lo, hi + θ] with a tail) as a continuous offset; K
        // on the stretch by interpolation
        let w = (x.floor() as usize).min(hi);
        let frac = if w == hi { tail.map_or(0.0, |t| (x - w as f64).clamp(0.0, t.0)) } else { x - w as f64 };
        let k = match tail {
            Some((_, kt, th)) if w == hi => b.k[w] + (kt - b.k[w]) * frac / th,
            _ if w == hi => b.k[w],
            _ => b.k[w] + (b.k[w + 1] - b.k[w]) * frac,
        };
        let run = sec.run(w, frac, k, 1.0 - 1e-12, false);
        let r = sec.residual(&run);
        (w, run, r)
    };
    if b.k[lo..=hi].iter().any(|k| k.is_nan()) {
        return None;
    }
    let (mut a, mut z) = (lo as f64, hi as f64 + tail.map_or(0.0, |t| t.0));
    if cfg!(test) && std::env::var("PMP_TRACE2").is_ok() {
        for x in lo..=hi {
            let (_, r, res) = eval(x as f64);
            trace!("   exit {} k {} -> {:?} at {} k {} psi {} res {res}", sec.s(x), b.k[x], r.event, r.ev_s, r.ev_k, r.ev_psi);
        }
    }
    let (wa, runa, ra) = eval(a);
    if ra > 0.0 {
        // even the earliest exit arrives with ψ too high: it may graze K_l on the way
        if ra > 1e-3 {
            if let Some(chain) = graze_lower(sec, &runa) {
                return Some((wa, chain.0, chain.1));
            }
        }
        return Some((wa, runa, ra));
    }
    let (wz, runz, rz) = eval(z);
    if rz <= 0.0 {
        return Some((wz, runz, rz));
    }
    let ds = if hi > lo { (sec.s(hi) - sec.s(lo)) / (hi - lo) as f64 } else { sec.s((hi + 1).min(sec.n() - 1)) - sec.s(hi) }.max(1e-9);
    let mut best = (wz, runz, rz);
    let mut last_a = (wa, runa, ra);
    while (z - a) * ds > sec.tol_s {
        let m = 0.5 * (a + z);
        let (wm, runm, rm) = eval(m);
        if cfg!(test) && std::env::var("PMP_TRACE2").is_ok() {
            trace!("   bisect exit {m} -> {:?} at {} k {} psi {} res {rm}", runm.event, runm.ev_s, runm.ev_k, runm.ev_psi);
        }
        if rm > 0.0 {
            z = m;
            best = (wm, runm, rm);
        } else {
            a = m;
            last_a = (wm, runm, rm);
        }
    }
    if best.2.abs() <= 1e-3 {
        return Some(best);
    }
    if last_a.2.abs() <= 1e-3 && matches!(last_a.1.event, Event::Upper { .. }) {
        return Some(last_a);
    }
    trace!("no root on [{}, {}]: late side {:?} at {} psi {} res {}; early side {:?} at {} k {} res {}", sec.s(lo), sec.s(hi), best.1.event, best.1.ev_s, best.1.ev_psi, best.2, last_a.1.event, last_a.1.ev_s, last_a.1.ev_k, last_a.2);
    // The coast touches K_u at a corner where the bound stops needing braking (it rises or
    // flattens out right after): a touch point, where ψ may jump up (4.32 with h_K = −1 for the
    // upper bound), so arriving with ψ above the braking label closes the link.
    if let Event::Upper { label } = best.1.event {
        let wn = (best.1.ev_w + 1).min(sec.n() - 1);
        if best.1.ev_psi > label && sec.s(wn) - best.1.ev_s <= 0.05 && sec.path.f_req_upper.get(wn).is_none_or(|f| *f >= 0.0) && last_a.1.event == Event::Lower {
            let (w, mut run, _) = best;
            run.event = Event::UpperFree;
            return Some((w, run, 0.0));
        }
    }
    // No continuous root: the early side falls onto K_l, the late side arrives with ψ too high.
    // The extremal grazes the lower bound and ψ jumps down there (4.32 with h_K = +1 for the
    // lower bound): shoot on ψ(s⁺) ∈ (0, ψ(s⁻)) from the touch point.
    if last_a.1.event == Event::Lower {
        if let Some(chain) = touch_lower(sec, &last_a.1) {
            return Some((last_a.0, chain.0, chain.1));
        }
        // The early side crosses K_l and a coast continued from its crossing point crosses it
        // again; the late side (the boundary exit) grazes K_l instead: the jump of ψ is at
        // its touch point, and the coast from there is the same K(s) with a lower ψ.
        if let Some(chain) = graze_lower(sec, &best.1) {
            return Some((best.0, chain.0, chain.1));
        }
    }
    Some(best)
}

/// Shooting on ψ(s⁺) ∈ (lo, hi) of a link starting at grid offset w with K = k0 (after a jump of
/// ψ where the link leaves a bound); `None` without a sign change of the residual.
fn shoot_psi(sec: &Section, w: usize, k0: f64, lo: f64, hi: f64) -> Option<(LinkRun, f64)> {
    let eval = |p: f64| {
        let run = sec.run(w, 0.0, k0, p, false);
        let r = sec.residual(&run);
        (run, r)
    };
    let (mut a, mut z) = (lo, hi);
    if cfg!(test) && std::env::var("PMP_TRACE2").is_ok() {
        for q in 0..=40 {
            let p = lo + (hi - lo) * q as f64 / 40.0;
            let (r, res) = eval(p);
            trace!("   shoot psi {p} -> {:?} at {} k {} psi {} res {res}", r.event, r.ev_s, r.ev_k, r.ev_psi);
        }
    }
    let (_, ra) = eval(a);
    let (run_z, rz) = eval(z);
    if !(ra <= 0.0 && rz > 0.0) {
        return None;
    }
    let mut best = (run_z, rz);
    let mut early: Option<(LinkRun, f64)> = None;
    for _ in 0..60 {
        let m = 0.5 * (a + z);
        let (run, r) = eval(m);
        if r > 0.0 {
            z = m;
            best = (run, r);
        } else {
            a = m;
            early = Some((run, r));
        }
        if z - a < 1e-13 {
            break;
        }
    }
    // a discontinuous residual (the late side meets another arc of K_u): the early side closes
    // when it enters K_u below the label (a positive jump at the entry, 4.32)
    if best.1.abs() > 1e-3 {
        if let Some(e) = early.filter(|e| e.1.abs() <= 1e-3 && matches!(e.0.event, Event::Upper { .. })) {
            return Some(e);
        }
    }
    Some(best)
}

/// A coast that grazes K_l at one of its grid samples and arrives on a braking arc of K_u with
/// ψ above the label: ψ jumps down at the touch point (4.32, h_K = +1 for the lower bound) and
/// the coast from there is shot on ψ(s⁺) ∈ (0, ψ(s⁻)) so that it arrives with ψ at the label.
/// Returns the merged run and its residual when the shooting closes.
fn graze_lower(sec: &Section, late: &LinkRun) -> Option<(LinkRun, f64)> {
    if !matches!(late.event, Event::Upper { .. }) {
        return None;
    }
    let gap = |&(w, k, _): &(usize, f64, f64)| (k - sec.path.k_lo[w]) / sec.path.k_lo[w].max(1.0);
    let (idx, &(w, k, psi)) = late.samples.iter().enumerate().filter(|(_, x)| x.0 + 1 < sec.n() && sec.path.k_lo[x.0] > 0.0).min_by(|a, b| gap(a.1).total_cmp(&gap(b.1)))?;
    let kl = sec.path.k_lo[w];
    if (k - kl).abs() > 1e-6 * sec.path.k_hi[w].max(1.0) + LOWER_TOL * kl {
        return None;
    }
    let (run, r) = shoot_psi(sec, w, k, 1e-9, psi.clamp(2e-9, 1.0 - 1e-9))?;
    trace!("graze_lower at {} k {k} kl {kl} psi {psi} -> {:?} at {} res {r}", sec.s(w), run.event, run.ev_s);
    if r.abs() > 1e-3 {
        return None;
    }
    let mut samples: Vec<(usize, f64, f64)> = late.samples[..=idx].to_vec();
    samples.extend(run.samples.iter().copied());
    Some((LinkRun { samples, ..run }, r))
}

/// Continues a coasting link that touches K_l at its event with a negative jump of ψ; returns
/// the merged run and its residual when the shooting on ψ(s⁺) closes.
fn touch_lower(sec: &Section, ra: &LinkRun) -> Option<(LinkRun, f64)> {
    let w = ra.ev_w;
    let len = sec.s(w + 1) - sec.s(w);
    let frac = ((ra.ev_s - sec.s(w)) / len).clamp(0.0, 1.0 - 1e-9);
    let k0 = ra.ev_k.max(sec.k_lo_at(w, frac));
    let psi_arr = ra.ev_psi;
    let eval = |p: f64| {
        let run = sec.run(w, frac, k0, p, false);
        let r = sec.residual(&run);
        (run, r)
    };
    let (mut a, mut z) = (1e-9, psi_arr.min(1.0 - 1e-9));
    let (_, rz) = eval(z);
    let (_, r0) = eval(a);
    if !(r0 <= 0.0 && rz > 0.0) {
        return None;
    }
    let mut best = None;
    let mut early: Option<(LinkRun, f64)> = None;
    for _ in 0..60 {
        let m = 0.5 * (a + z);
        let (run, r) = eval(m);
        if r > 0.0 {
            z = m;
            best = Some((run, r));
        } else {
            a = m;
            early = Some((run, r));
        }
        if z - a < 1e-12 {
            break;
        }
    }
    // as in shoot_psi: the early side of a discontinuity closes by a jump at the entry of K_u
    if best.as_ref().is_some_and(|b| b.1.abs() > 1e-3) {
        if let Some(e) = early.filter(|e| e.1.abs() <= 1e-3 && matches!(e.0.event, Event::Upper { .. })) {
            best = Some(e);
        }
    }
    let (run, r) = best?;
    let mut samples = ra.samples.clone();
    samples.extend(run.samples.iter().copied());
    Some((LinkRun { samples, ..run }, r))
}

/// After a coasting link: snap onto the path or the upper bound and return the new offset.
fn finish_link(sec: &Section, b: &mut Built, run: &LinkRun) -> usize {
    let n = sec.n();
    match run.event {
        Event::PsiOne => {
            let we = (run.ev_w + 1).min(n - 1);
            b.k[we] = sec.path.k_path[we];
            b.psi[we] = 1.0;
            b.regime[run.ev_w] = Regime::Coasting;
            we
        }
        Event::Upper { .. } | Event::UpperFree => enter_upper(sec, b, run),
        _ => {
            let we = (run.ev_w + 1).min(n - 1);
            if b.k[we].is_nan() {
                b.k[we] = run.ev_k.clamp(sec.path.k_lo[we], sec.path.k_hi[we]);
            }
            we
        }
    }
}

/// The link met K_u where braking is needed: follow K_u while braking is needed there, then
/// continue on the path or leave the bound with a jump of ψ.
fn enter_upper(sec: &Section, b: &mut Built, run: &LinkRun) -> usize {
    let n = sec.n();
    trace!("enter_upper at s {} ev {:?} k {} khi {} psi {}", run.ev_s, run.event, run.ev_k, sec.path.k_hi[(run.ev_w + 1).min(n - 1)], run.ev_psi);
    let mut w = (run.ev_w + 1).min(n - 1);
    let entry = w;
    // the interval of the entry: the regime the link arrives in (ψ → label from above)
    b.regime[run.ev_w] = regime_of_psi(sec.force, sec.regen, run.ev_psi.max(0.0) + 1e-6);
    b.k[w] = sec.path.k_hi[w];
    while w + 1 < n && sec.path.f_req_upper[w] < 0.0 {
        let p = match sec.upper_kind(w) {
            UpperKind::Braking { label } => label,
            UpperKind::AboveRegenBalance => {
                // partial regeneration on K_u > K_sr has µ_u < 0 (4.29a): feasible, not an
                // extremal; the optimum holds K_sr below the bound (4.29b, not linked yet)
                let beta = 0.5 * (sec.beta.at(sec.i0 + w) + sec.beta.at(sec.i0 + w + 1));
                let ksr = stabilisation_regen_energy(sec.force, beta);
                note(b, SectionStatus::Approximate { at_s_m: sec.s(w), residual: (sec.path.k_hi[w] - ksr) / ksr });
                sec.force.gamma_r
            }
            UpperKind::Free => break,
        };
        if w > entry && p < b.psi[w - 1] {
            // partial regeneration followed on the bound by partial braking: a negative jump
            // of ψ on K_u, which 4.32 excludes — feasible, not an extremal (the optimum leaves
            // K_u earlier with full regeneration; not linked, README "Regenerative braking")
            note(b, SectionStatus::Approximate { at_s_m: sec.s(w), residual: p - b.psi[w - 1] });
        }
        b.psi[w] = p;
        b.regime[w] = if p > 0.0 { Regime::PartialRegen } else { Regime::PartialBraking };
        w += 1;
        b.k[w] = sec.path.k_hi[w];
    }
    if w + 1 >= n {
        return n - 1;
    }
    let on_path = (b.k[w] - sec.path.k_path[w]).abs() <= 1e-6 * sec.path.k_hi[w].max(1.0);
    if on_path {
        // With regeneration, the braking arc may end where the path stays on K_u as partial
        // power (ψ = 1). The path then carries ψ up to 1 at once (a positive jump, allowed),
        // but the extremal may instead leave K_u there with ψ(s⁺) just above γ_r (also a
        // positive jump, 4.32 with h_K = −1): it coasts, falls into full regeneration and
        // enters the next drop of K_u at its regeneration arc (section 0 of Urban Delivery:
        // the DP leaves K_u at 1477 m and brakes at the 100 kW limit into the stop). Taken only
        // when that link closes; without regeneration nothing changes.
        if sec.regen && w > 0 && b.psi[w - 1] < 1.0 {
            let ((run, res, p0), early) = leave_upper_shot(sec, b, w);
            trace!("enter_upper: trial exit at s {} psi {} -> {:?} at {} psi {} res {}", sec.s(w), p0, run.event, run.ev_s, run.ev_psi, res);
            if res.abs() <= 1e-3 && matches!(run.event, Event::Upper { .. }) {
                trace!("enter_upper: leaves K_u at s {} with psi {} (on the path), closes at {} ({:?})", sec.s(w), p0, run.ev_s, run.event);
                return leave_upper_write(sec, b, w, run, res, p0);
            }
            // the early side stays below K_u into the last interval before the stop: K(end) = 0
            // is fixed there and ψ(end) free, so that link closes on the terminal condition
            if let Some((run, _, p0)) = early {
                if run.ev_w + 2 >= n && sec.path.k_hi[n - 1] <= 0.0 && matches!(run.event, Event::PsiZero | Event::End | Event::Upper { .. }) {
                    trace!("enter_upper: leaves K_u at s {} with psi {} (on the path), ends at the stop ({:?} at {})", sec.s(w), p0, run.event, run.ev_s);
                    return leave_upper_write(sec, b, w, run, 0.0, p0);
                }
            }
        }
        return w;
    }
    leave_upper(sec, b, w)
}

/// Leaves the upper bound at offset w (K = K_u) with a positive jump of ψ: shooting on
/// ψ(s⁺) ∈ (label, 1) so that the coast ends with ψ = 1 on the path.
fn leave_upper(sec: &Section, b: &mut Built, w: usize) -> usize {
    let ((run, res, p0), _) = leave_upper_shot(sec, b, w);
    leave_upper_write(sec, b, w, run, res, p0)
}

/// The shot of [`leave_upper`]: (link, residual, ψ(s⁺)), without writing anything, and the
/// early side of the bracket where the residual has no root (None where it has one).
fn leave_upper_shot(sec: &Section, b: &Built, w: usize) -> ((LinkRun, f64, f64), Option<(LinkRun, f64, f64)>) {
    let k0 = sec.path.k_hi[w];
    // ψ on the braking arc just before the exit; the jump at the exit is positive (4.32)
    let before = if w > 0 { b.psi[w - 1] } else { f64::NAN };
    let label = if before.is_nan() { 0.0 } else { before.clamp(0.0, 1.0) };
    let eval = |p: f64| {
        let run = sec.run(w, 0.0, k0 * (1.0 - 1e-12), p, false);
        let r = sec.residual(&run);
        (run, r)
    };
    let (mut a, mut z) = (label + 1e-9, 1.0 - 1e-9);
    let (run_a, ra) = eval(a);
    let (run_z, rz) = eval(z);
    let mut early_side = None;
    let (run, res, p0) = if ra > 0.0 {
        (run_a, ra, a)
    } else if rz <= 0.0 {
        (run_z, rz, z)
    } else {
        let mut best = (run_z, rz, z);
        let mut early = None;
        for _ in 0..60 {
            let m = 0.5 * (a + z);
            let (runm, rm) = eval(m);
            if rm > 0.0 {
                z = m;
                best = (runm, rm, m);
            } else {
                a = m;
                early = Some((runm, rm, m));
            }
            if z - a < 1e-12 {
                break;
            }
        }
        trace!("leave_upper_shot: bracket [{a}, {z}] early {:?} best {:?} at {} res {}", early.as_ref().map(|e| (e.0.event, e.0.ev_s, e.0.ev_psi, e.1)), best.0.event, best.0.ev_s, best.1);
        match early {
            Some(e) if best.1.abs() > 1e-3 && e.1.abs() <= 1e-3 && matches!(e.0.event, Event::Upper { .. }) => e,
            e => {
                early_side = e;
                best
            }
        }
    };
    ((run, res, p0), early_side)
}

/// Writes the link of [`leave_upper_shot`] from offset w on.
fn leave_upper_write(sec: &Section, b: &mut Built, w: usize, run: LinkRun, res: f64, p0: f64) -> usize {
    b.k[w] = sec.path.k_hi[w];
    b.links += 1;
    if res.abs() > 1e-3 {
        note(b, SectionStatus::Approximate { at_s_m: sec.s(w), residual: res });
    }
    // ψ(s⁺) after the positive jump at the exit from K_u
    b.psi[w] = p0;
    b.regime[w] = regime_of_psi(sec.force, sec.regen, run.samples.first().map_or(run.ev_psi, |x| x.2));
    for &(ww, k, p) in &run.samples {
        b.k[ww] = k;
        b.psi[ww] = p;
        b.regime[ww - 1] = regime_of_psi(sec.force, sec.regen, p);
    }
    finish_link(sec, b, &run)
}

/// Fallback when no link exists: ride the upper bound from offset w (feasible by braking).
fn follow_upper_fallback(sec: &Section, b: &mut Built, w: usize) -> usize {
    let n = sec.n();
    let mut x = w;
    while x + 1 < n {
        x += 1;
        b.k[x] = sec.path.k_hi[x].min(b.k[x - 1].max(sec.path.k_lo[x]).max(sec.path.k_path[x]));
        b.regime[x - 1] = Regime::PartialBraking;
        if (b.k[x] - sec.path.k_path[x]).abs() < 1e-6 * sec.path.k_hi[x].max(1.0) && sec.path.class.get(x).is_some_and(|c| *c == PathClass::PartialPower) {
            return x;
        }
    }
    n - 1
}

/// Stop-to-stop sections of a corridor: (section id, first index, last index). A stop ends its
/// section (`corridor::build_corridor`), so every section after the first starts at the last
/// point of the previous one — the stop it leaves from; consecutive sections share that point.
pub fn sections(c: &Corridor) -> Vec<(u32, usize, usize)> {
    let mut out = Vec::new();
    let n = c.len();
    let mut start = 0;
    for i in 1..=n {
        if i == n || c.section[i] != c.section[start] {
            let first = if start > 0 { start - 1 } else { start };
            out.push((c.section[start], first, i - 1));
            start = i;
        }
    }
    out
}

/// Solves every stop-to-stop section of `corridor` (see the module docs).
pub fn solve(corridor: &Corridor, force: &ForceModel, settings: &PmpSettings) -> crate::Result<PmpSolution> {
    force.validate()?;
    validate_corridor(corridor)?;
    settings.validate(corridor)?;
    let t0 = std::time::Instant::now();
    let n = corridor.len();
    let mut k = vec![0.0; n];
    let mut psi = vec![1.0; n];
    let mut regime = vec![Regime::Coasting; n];
    let mut secs = Vec::new();
    for (id, i0, i1) in sections(corridor) {
        if i1 == i0 {
            k[i0] = force.kinetic_energy(corridor.v_lo_mps[i0]);
            continue;
        }
        let path = classify_path(corridor, i0, i1, force, &settings.beta, settings.regen);
        let slopes = corridor.grade[i0..i1].iter().map(|&g| force.slope_forces(g)).collect();
        let sec = Section { c: corridor, force, beta: &settings.beta, regen: settings.regen, i0, path, slopes, h_max: settings.h_max_m, tol_s: settings.tol_s_m };
        let built0 = solve_section(&sec);
        let mut built = built0.clone();
        regen::improve(&sec, &mut built, false);
        regen::close_psi(&sec, &mut built);
        // where the linking best-first leaves the section open, the wider linking (the best
        // set of links per round, corner links from anywhere in the corridor) is tried from
        // the builder's trajectory and kept when it closes the section at no higher cost, or
        // leaves it open too but costs less
        let cost = |b: &Built| evaluate(corridor, i0..i1 + 1, &b.k, force, &settings.beta, settings.regen).0.cost_j;
        if built.status != SectionStatus::Solved {
            let mut alt = built0.clone();
            regen::improve(&sec, &mut alt, true);
            regen::close_psi(&sec, &mut alt);
            let (ca, cb) = (cost(&alt), cost(&built));
            trace!("wide linking: {:?} cost {ca} against {:?} {cb}", alt.status, built.status);
            let closes = alt.status == SectionStatus::Solved && ca <= cb + 1e-4 * cb.abs();
            // (a feasible trajectory beats one that is not, whatever (4.12) says: traction
            // beyond F_t,max is energy the truck does not have — a run-up that ends 20 m short
            // of a motorway climb's top costs less than the one that reaches it)
            let feasible = |b: &Built| regen::first_infeasible(&sec, &b.k).is_none();
            let (fa, fb) = (feasible(&alt), feasible(&built));
            let cheaper = matches!(alt.status, SectionStatus::Approximate { .. }) && matches!(built.status, SectionStatus::Approximate { .. }) && ca < cb && fa >= fb;
            if closes || cheaper || (fa && !fb) {
                built = alt;
            }
        }
        if built.status != SectionStatus::Solved {
            // the builder's own extremal, unlinked: a link may gain a few joules on the grid
            // yet break the conditions (a sub-interval entry into K_u that the grid cannot
            // place, taken instead by a coast whose ψ leaves its band); kept on the same terms
            let mut alt = built0;
            regen::close_psi(&sec, &mut alt);
            trace!("builder unlinked: {:?}", alt.status);
            if alt.status == SectionStatus::Solved {
                let (ca, cb) = (cost(&alt), cost(&built));
                trace!("builder unlinked: cost {ca} against {:?} {cb}", built.status);
                if ca <= cb + 1e-4 * cb.abs() {
                    built = alt;
                }
            }
        }
        k[i0..=i1].copy_from_slice(&built.k);
        psi[i0..=i1].copy_from_slice(&built.psi);
        regime[i0..=i1].copy_from_slice(&built.regime);
        let (totals, _) = evaluate(corridor, i0..i1 + 1, &built.k, force, &settings.beta, settings.regen);
        secs.push(SectionResult { section: id, s_start_m: corridor.s_m[i0], s_end_m: corridor.s_m[i1], status: built.status, links: built.links, totals });
    }
    Ok(assemble(corridor, force, &settings.beta, settings.regen, k, psi, regime, secs, t0.elapsed().as_secs_f64()))
}

/// Builds a [`PmpSolution`] from K, ψ and regimes (also used by the direct reference).
#[allow(clippy::too_many_arguments)]
pub fn assemble(corridor: &Corridor, force: &ForceModel, beta: &Beta, regen: bool, k: Vec<f64>, psi: Vec<f64>, regime: Vec<Regime>, sections: Vec<SectionResult>, solve_time_s: f64) -> PmpSolution {
    let n = corridor.len();
    let (totals, forces) = evaluate(corridor, 0..n, &k, force, beta, regen);
    let v: Vec<f64> = k.iter().map(|&x| force.speed(x)).collect();
    let mut t = vec![0.0; n];
    for i in 1..n {
        let h = corridor.s_m[i] - corridor.s_m[i - 1];
        let vs = v[i] + v[i - 1];
        t[i] = t[i - 1] + if vs > 0.0 { 2.0 * h / vs } else { 0.0 };
    }
    let last = |x: &Vec<f64>| x.last().copied().unwrap_or(0.0);
    let mut f_t = forces.f_t_n.clone();
    f_t.push(last(&forces.f_t_n));
    let mut f_br = forces.f_br_n.clone();
    f_br.push(last(&forces.f_br_n));
    let mut f_bl = forces.f_bl_n.clone();
    f_bl.push(last(&forces.f_bl_n));
    let mut switches = Vec::new();
    for i in 1..n.saturating_sub(1) {
        if regime[i] != regime[i - 1] {
            switches.push(Switch { s_m: corridor.s_m[i], from: regime[i - 1], to: regime[i] });
        }
    }
    let status = if let Some(s) = sections.iter().find_map(|s| match s.status {
        SectionStatus::Infeasible { at_s_m } => Some(at_s_m),
        _ => None,
    }) {
        Status::Infeasible { at_s_m: s }
    } else {
        let approx: Vec<f64> = sections
            .iter()
            .filter_map(|s| match s.status {
                SectionStatus::Approximate { at_s_m, .. } => Some(at_s_m),
                _ => None,
            })
            .collect();
        if approx.is_empty() { Status::Solved } else { Status::Approximate { sections: approx.len(), first_at_s_m: approx[0] } }
    };
    PmpSolution { s_m: corridor.s_m.clone(), k_j: k, v_mps: v, psi, regime, t_s: t, f_t_n: f_t, f_br_n: f_br, f_bl_n: f_bl, switches, sections, totals, status, solve_time_s }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A synthetic stop-to-stop corridor: flat or with `grade(s)`, reference `vr`, ± `dv`, a
    /// full-power lower bound at the start and decelerations `a_hi` (upper) / `a_lo` (lower)
    /// into the final stop.
    pub(crate) fn corridor(len_m: f64, ds: f64, vr: f64, dv: f64, a_hi: f64, a_lo: f64, grade: impl Fn(f64) -> f64) -> Corridor {
        let f = ForceModel::default();
        let n = (len_m / ds).round() as usize + 1;
        let s: Vec<f64> = (0..n).map(|i| i as f64 * ds).collect();
        let g: Vec<f64> = s.iter().map(|&x| grade(x)).collect();
        // full-power acceleration from rest on the real grade (the chapter 4 lower bound)
        let mut k_fp: Vec<f64> = vec![0.0; n];
        for i in 1..n {
            let mut k: f64 = k_fp[i - 1];
            let sub = 20;
            for _ in 0..sub {
                let kk = k.max(1.0);
                k = (k + ds / sub as f64 * (f.max_tractive_force(kk) + f.environment_force(kk, g[i - 1]))).max(0.0);
            }
            k_fp[i] = k;
        }
        let mut v_lo = Vec::new();
        let mut v_hi = Vec::new();
        for i in 0..n {
            let rest = len_m - s[i];
            let hi = if i == 0 || i == n - 1 { 0.0 } else { (vr + dv).min((2.0 * a_hi * rest).sqrt()) };
            let lo = if i == 0 || i == n - 1 { 0.0 } else { (vr - dv).min(f.speed(k_fp[i])).min((2.0 * a_lo * rest).sqrt()).min(hi) };
            v_lo.push(lo.max(0.0));
            v_hi.push(hi);
        }
        let mut alt = vec![0.0; n];
        for i in 1..n {
            alt[i] = alt[i - 1] + g[i - 1] * ds;
        }
        Corridor { v_ref_mps: vec![vr; n], s_m: s, v_lo_mps: v_lo, v_hi_mps: v_hi, grade: g, alt_m: alt, section: vec![0; n] }
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-12)
    }

    #[test]
    fn stabilisation_energy_inverts_4_14() {
        let f = ForceModel::default();
        for v in [5.0, 12.0, 22.0] {
            let ks = stabilisation_energy(&f, f.beta_for_speed(v));
            assert!(rel(ks, f.kinetic_energy(v)) < 1e-12);
            // (4.25): β √(m/(2K)³) = ρ A_f c_d / m at K_s
            let lhs = f.beta_for_speed(v) * (f.mass_kg / (2.0 * ks).powi(3)).sqrt();
            assert!(rel(lhs, f.air_coeff()) < 1e-12);
            let ksr = stabilisation_regen_energy(&f, f.beta_for_speed(v));
            let lhs = f.beta_for_speed(v) * (f.mass_kg / (2.0 * ksr).powi(3)).sqrt();
            assert!(rel(lhs, f.gamma_r * f.air_coeff()) < 1e-12);
        }
    }

    #[test]
    fn regimes_follow_the_hamiltonian() {
        let f = ForceModel::default();
        let k = f.kinetic_energy(15.0);
        assert_eq!(control_for_psi(&f, false, 1.2, k).0, Regime::FullPower);
        assert_eq!(control_for_psi(&f, false, 0.5, k).0, Regime::Coasting);
        assert_eq!(control_for_psi(&f, false, 0.1, k).0, Regime::Coasting);
        assert_eq!(control_for_psi(&f, false, -0.1, k).0, Regime::FullBraking);
        assert_eq!(control_for_psi(&f, true, 0.8, k).0, Regime::Coasting);
        assert_eq!(control_for_psi(&f, true, 0.5, k).0, Regime::FullRegen);
        let (_, c) = control_for_psi(&f, true, 0.5, k);
        assert!((c[1] + f.max_regen_force(k)).abs() < 1e-9);
        let (_, c) = control_for_psi(&f, true, -0.5, k);
        assert!((c[1] + c[2] + f.f_b_max_n).abs() < 1e-9, "full braking uses F_b,max in total");
        // each regime maximises H (4.16) over the admissible controls at its ψ
        for (psi, regen) in [(1.3, false), (0.6, false), (-0.2, false), (0.9, true), (0.3, true), (-0.2, true)] {
            let gamma = if regen { f.gamma_r } else { 0.0 };
            let h = |ft: f64, fbr: f64, fbl: f64| ft * (psi - 1.0) + fbr * (psi - gamma) + fbl * psi;
            let (_, c) = control_for_psi(&f, regen, psi, k);
            let best = h(c[0], c[1], c[2]);
            let rmax = if regen { f.max_regen_force(k) } else { 0.0 };
            for ft in [0.0, 0.5 * f.max_tractive_force(k), f.max_tractive_force(k)] {
                for fbr in [0.0, -0.5 * rmax, -rmax] {
                    for fbl in [0.0, -0.5 * (f.f_b_max_n - rmax), -(f.f_b_max_n - rmax)] {
                        if ft > 0.0 && (fbr < 0.0 || fbl < 0.0) {
                            continue;
                        }
                        assert!(h(ft, fbr, fbl) <= best + 1e-6, "ψ = {psi}: ({ft}, {fbr}, {fbl}) beats the regime");
                    }
                }
            }
        }
    }

    #[test]
    fn flat_section_holds_k_s() {
        let f = ForceModel::default();
        let v = 14.0;
        let beta = f.beta_for_speed(v);
        let c = corridor(3000.0, 2.0, 14.0, 2.0, 0.6, 0.3, |_| 0.0);
        let sol = solve(&c, &f, &PmpSettings::new(Beta::Constant(beta), false)).unwrap();
        assert_eq!(sol.status, Status::Solved, "{:?}", sol.sections);
        let ks = f.kinetic_energy(v);
        let held: Vec<usize> = (0..c.len() - 1).filter(|&i| sol.regime[i] == Regime::PartialPower).collect();
        assert!(held.len() as f64 * 2.0 > 1500.0, "a long partial-power arc, got {} points", held.len());
        for &i in &held {
            assert!(rel(sol.k_j[i], ks) < 1e-9, "K = K_s on the arc at s = {}", c.s_m[i]);
            assert_eq!(sol.psi[i], 1.0);
        }
        // on the arc the traction equals the resistance (4.1 with dK/ds = 0)
        let i = held[held.len() / 2];
        assert!(rel(sol.f_t_n[i], -f.environment_force(ks, 0.0)) < 1e-9);
        // sequence: full power from the stop, partial power, coasting, braking on the upper bound
        let seq: Vec<Regime> = std::iter::once(sol.regime[0]).chain(sol.switches.iter().map(|s| s.to)).collect();
        assert_eq!(seq, vec![Regime::FullPower, Regime::PartialPower, Regime::Coasting, Regime::PartialBraking], "{:?}", sol.switches);
    }

    #[test]
    fn coast_down_follows_the_closed_form() {
        // dK/ds = −c_a K − m g (c_r cos α + sin α) with F_t = F_b = 0
        let f = ForceModel::default();
        let grade = 0.01;
        let c = corridor(4000.0, 1.0, 20.0, 10.0, 2.0, 0.01, |_| grade);
        let path = classify_path(&c, 0, c.len() - 1, &f, &Beta::Constant(f.beta_for_speed(15.0)), false);
        let slopes = c.grade.iter().map(|&g| f.slope_forces(g)).collect();
        let sec = Section { c: &c, force: &f, beta: &Beta::Constant(f.beta_for_speed(15.0)), regen: false, i0: 0, path, slopes, h_max: 0.5, tol_s: 1e-3 };
        let k0 = f.kinetic_energy(25.0);
        let w0 = 500;
        let run = sec.run(w0, 0.0, k0, 0.5, false);
        let ca = f.air_coeff();
        let alpha = f64::atan(grade);
        let bb = f.mass_kg * f.g_mps2 * (f.cr * alpha.cos() + alpha.sin());
        assert!(run.samples.len() > 100);
        for &(w, k, psi) in &run.samples {
            let s = c.s_m[w] - c.s_m[w0];
            let exact = (k0 + bb / ca) * (-ca * s).exp() - bb / ca;
            assert!((k - exact).abs() < 1e-6 * k0, "s = {s}: {k} vs {exact}");
            assert!(psi < 1.0 && psi > 0.0 || run.event != Event::End);
        }
    }

    #[test]
    fn solution_coasts_along_the_closed_form() {
        let f = ForceModel::default();
        let c = corridor(2500.0, 1.0, 15.0, 3.0, 0.5, 0.2, |_| 0.0);
        let sol = solve(&c, &f, &PmpSettings::new(Beta::Constant(f.beta_for_speed(15.0)), false)).unwrap();
        let first = (0..c.len()).find(|&i| sol.regime[i] == Regime::Coasting && sol.regime[i - 1] == Regime::Coasting).unwrap();
        let ca = f.air_coeff();
        let bb = f.mass_kg * f.g_mps2 * f.cr;
        let mut checked = 0;
        for i in first..c.len() - 1 {
            if sol.regime[i] != Regime::Coasting {
                break;
            }
            let s = c.s_m[i] - c.s_m[first];
            let exact = (sol.k_j[first] + bb / ca) * (-ca * s).exp() - bb / ca;
            assert!(rel(sol.k_j[i], exact) < 1e-5, "s = {}", c.s_m[i]);
            checked += 1;
        }
        assert!(checked > 50, "coasting stretch of {checked} m");
    }

    fn downhill(s: f64) -> f64 {
        if (1200.0..1500.0).contains(&s) { -0.03 } else { 0.0 }
    }

    #[test]
    fn downhill_links_coast_to_partial_power() {
        // fig. 4.1: partial power at K_s, coasting ahead of and down the hill, partial power again
        let f = ForceModel::default();
        let c = corridor(3200.0, 1.0, 15.0, 4.0, 0.6, 0.3, downhill);
        let sol = solve(&c, &f, &PmpSettings::new(Beta::Constant(f.beta_for_speed(15.0)), false)).unwrap();
        assert_eq!(sol.status, Status::Solved, "{:?}", sol.sections);
        let seq: Vec<(Regime, f64)> = std::iter::once((sol.regime[0], 0.0)).chain(sol.switches.iter().map(|s| (s.to, s.s_m))).collect();
        let kinds: Vec<Regime> = seq.iter().map(|x| x.0).collect();
        assert_eq!(&kinds[..5], &[Regime::FullPower, Regime::PartialPower, Regime::Coasting, Regime::PartialPower, Regime::Coasting], "{seq:?}");
        let exit = seq[2].1;
        let rejoin = seq[3].1;
        assert!(exit < 1200.0 && rejoin > 1500.0, "coast starts before the hill and ends after it: {exit} → {rejoin}");
        // ψ is continuous at the rejoin (no constraint there) and 1 on the arcs
        let i = c.s_m.iter().position(|&s| s >= rejoin).unwrap();
        assert!((sol.psi[i - 1] - 1.0).abs() < 2e-3, "ψ before the rejoin {}", sol.psi[i - 1]);
        let ks = f.kinetic_energy(15.0);
        assert!(rel(sol.k_j[i + 5], ks) < 1e-9);
    }

    /// Necessary conditions along a solution: ψ = 1 on partial power, ψ jumps only where K
    /// touches a bound, up on the upper bound and down on the lower one (4.32).
    /// The change of ψ over interval `w` that (4.22) gives off the constraints in the interval's
    /// bang regime (Heun at the interval's mean K); 0 on a partial arc (ψ holds its label).
    fn adjoint_step(c: &Corridor, f: &ForceModel, beta: &Beta, regen: bool, sol: &PmpSolution, w: usize) -> f64 {
        let gamma = if regen { f.gamma_r } else { 0.0 };
        let rep = match sol.regime[w] {
            Regime::FullPower => 2.0,
            Regime::Coasting => 0.5 * (1.0 + gamma),
            Regime::FullRegen => 0.5 * gamma,
            Regime::FullBraking => -1.0,
            _ => return 0.0,
        };
        let kbar = 0.5 * (sol.k_j[w] + sol.k_j[w + 1]);
        let (_, [_, _, _, dft, dfbr, dfbl]) = control_for_psi(f, regen, rep, kbar);
        let b = 0.5 * (beta.at(w) + beta.at(w + 1));
        let rate = |psi: f64| adjoint_rate(f, regen, b, kbar, psi, [dft, dfbr, dfbl]);
        let h = c.s_m[w + 1] - c.s_m[w];
        let k1 = rate(sol.psi[w]);
        0.5 * h * (k1 + rate(sol.psi[w] + h * k1))
    }

    pub(crate) fn check_necessary_conditions(c: &Corridor, f: &ForceModel, beta: &Beta, sol: &PmpSolution, regen: bool) {
        let gamma = if regen { f.gamma_r } else { 0.0 };
        for i in 0..c.len() - 1 {
            match sol.regime[i] {
                Regime::PartialPower => assert_eq!(sol.psi[i], 1.0, "ψ at s = {}", c.s_m[i]),
                Regime::PartialRegen => assert_eq!(sol.psi[i], gamma),
                Regime::PartialBraking => assert_eq!(sol.psi[i], 0.0),
                // (the band tolerance of every bang arc: where ψ' of (4.22) is small — full power
                // from a coast into a corner of K_u, Urban Delivery section 25 with β per
                // subsection — the cost is flat in the switch point and ψ there sits 10⁻³ off 1)
                Regime::FullPower => assert!(sol.psi[i] >= 1.0 - 2e-3, "ψ = {} on full power at {}", sol.psi[i], c.s_m[i]),
                Regime::Coasting => assert!(sol.psi[i] >= gamma - 2e-3 && sol.psi[i] <= 1.0 + 2e-3, "ψ = {} coasting at {}", sol.psi[i], c.s_m[i]),
                Regime::FullRegen => assert!(sol.psi[i] >= -2e-3 && sol.psi[i] <= gamma + 2e-3, "ψ = {} on full regeneration at {}", sol.psi[i], c.s_m[i]),
                Regime::FullBraking => assert!(sol.psi[i] <= 2e-3, "ψ = {} on full braking at {}", sol.psi[i], c.s_m[i]),
            }
        }
        // partial power holds K_s of (4.25) clamped to the corridor (4.26–4.27): inside a
        // partial-power arc, K is that level at both ends of every interval (within 2·10⁻³)
        let path = |i: usize| {
            let (ku, kl) = (f.kinetic_energy(c.v_hi_mps[i]), f.kinetic_energy(c.v_lo_mps[i]));
            stabilisation_energy(f, beta.at(i)).clamp(kl, ku.max(kl))
        };
        for i in 1..c.len().saturating_sub(2) {
            if [i - 1, i, i + 1].iter().all(|&x| sol.regime[x] == Regime::PartialPower) {
                for x in [i, i + 1] {
                    let dev = (sol.k_j[x] - path(x)) / path(x).max(1.0);
                    assert!(dev.abs() <= 2e-3, "partial power at s = {} holds K {:.0} J, {:+.2} % off K_s clamped to the bounds", c.s_m[x], sol.k_j[x], 100.0 * dev);
                }
            }
        }
        for i in 1..c.len() - 1 {
            let jump = sol.psi[i] - sol.psi[i - 1];
            // inside a full-power stretch ψ is the backward integral of (4.22) itself; elsewhere
            // the smooth change over one grid step is below 0.02 — except within metres of a
            // stop, where ψ' ∝ K^(−3/2) of (4.22) is steep: a change that matches the step before
            // or after it (per metre, within 0.02) is that smooth change, not a jump
            let inside_full = sol.regime[i] == Regime::FullPower && sol.regime[i - 1] == Regime::FullPower;
            let per_m = |a: usize| (sol.psi[a] - sol.psi[a - 1]) / (c.s_m[a] - c.s_m[a - 1]);
            let h = c.s_m[i] - c.s_m[i - 1];
            let smooth = (i >= 2 && ((per_m(i - 1) - per_m(i)) * h).abs() < 0.02) || (i + 1 < c.len() && ((per_m(i + 1) - per_m(i)) * h).abs() < 0.02);
            // or the step is the one (4.22) itself gives over the interval (within 0.02)
            let step = adjoint_step(c, f, beta, regen, sol, i - 1);
            let follows_4_22 = (jump - step).abs() < 0.02;
            if jump.abs() < 0.02 || inside_full || smooth || follows_4_22 || sol.k_j[i] < f.kinetic_energy(1.0) {
                continue;
            }
            let (ku, kl) = (f.kinetic_energy(c.v_hi_mps[i]), f.kinetic_energy(c.v_lo_mps[i]));
            let near = |a: f64, b: f64| (a - b).abs() <= 2e-3 * b.max(1.0);
            let on_upper = near(sol.k_j[i], ku) || near(sol.k_j[i - 1], f.kinetic_energy(c.v_hi_mps[i - 1]));
            let on_lower = near(sol.k_j[i], kl) || near(sol.k_j[i - 1], f.kinetic_energy(c.v_lo_mps[i - 1]));
            // an arc that meets a bound inside the interval (or leaves one inside it) changes ψ
            // by (4.22) over the part of the interval off the bound only: a fraction θ ∈ [0, 1]
            // of the whole interval's step, with its sign
            let fraction = step != 0.0 && (-1e-9..=1.0 + 1e-9).contains(&(jump / step));
            let part_of_step = (on_upper || on_lower) && fraction;
            // and so does an interval holding a switch between two bang arcs, with ψ at the
            // threshold (1 or γ_r) written at the interval's start: (4.22) of the arc after the
            // switch over the rest of the interval
            let at_threshold = [1.0, f.gamma_r].iter().any(|&x| (sol.psi[i - 1] - x).abs() <= 2e-3);
            let switch_inside = i >= 2 && sol.regime[i - 2] != sol.regime[i - 1] && at_threshold && fraction;
            if part_of_step || switch_inside {
                continue;
            }
            assert!((on_upper && jump > 0.0) || (on_lower && jump < 0.0), "ψ jumps by {jump} at s = {} off a bound or with the wrong sign", c.s_m[i]);
        }
    }

    #[test]
    fn necessary_conditions_hold() {
        let f = ForceModel::default();
        for v_s in [12.0, 14.0, 16.0] {
            let c = corridor(3200.0, 1.0, 15.0, 4.0, 0.6, 0.3, downhill);
            let sol = solve(&c, &f, &PmpSettings::new(Beta::Constant(f.beta_for_speed(v_s)), false)).unwrap();
            assert_eq!(sol.status, Status::Solved, "v_s = {v_s}: {:?}", sol.sections);
            check_necessary_conditions(&c, &f, &Beta::Constant(f.beta_for_speed(v_s)), &sol, false);
        }
    }

    #[test]
    fn lower_bound_touch_jumps_psi_down() {
        // a coast that must reach the braking arc with ψ = 0 but would fall below K_l grazes
        // K_l where it starts to fall, with a negative jump of ψ there (4.32)
        let f = ForceModel::default();
        let c = corridor(3200.0, 1.0, 15.0, 4.0, 0.6, 0.3, downhill);
        let sol = solve(&c, &f, &PmpSettings::new(Beta::Constant(f.beta_for_speed(14.0)), false)).unwrap();
        let big_down = (1..c.len()).find(|&i| sol.psi[i] - sol.psi[i - 1] < -0.05).expect("a negative jump");
        let kl = f.kinetic_energy(c.v_lo_mps[big_down]);
        assert!((sol.k_j[big_down] - kl).abs() < 2e-3 * kl, "the jump is on the lower bound");
    }

    #[test]
    fn steep_downhill_brakes_on_the_upper_bound_then_jumps() {
        let f = ForceModel::default();
        let c = corridor(3500.0, 1.0, 15.0, 2.0, 0.6, 0.3, |s| if (1200.0..1800.0).contains(&s) { -0.06 } else { 0.0 });
        let sol = solve(&c, &f, &PmpSettings::new(Beta::Constant(f.beta_for_speed(15.0)), false)).unwrap();
        assert_eq!(sol.status, Status::Solved, "{:?}", sol.sections);
        let kinds: Vec<Regime> = std::iter::once(sol.regime[0]).chain(sol.switches.iter().map(|s| s.to)).collect();
        assert!(kinds.windows(3).any(|w| w == [Regime::Coasting, Regime::PartialBraking, Regime::Coasting]), "{:?}", sol.switches);
        check_necessary_conditions(&c, &f, &Beta::Constant(f.beta_for_speed(15.0)), &sol, false);
    }

    /// With regeneration, friction braking belongs on the lower bound (`pmp::regen`): a stop
    /// whose lower bound decelerates at 0.6 m/s² needs more than the 100 kW limit allows above
    /// ~6 m/s. Every interval that brakes by friction lies on K_l, the upper bound's steeper
    /// drop (1.0 m/s²) is never followed with friction, and the PMP agrees with the direct
    /// reference (energy 0.5 %, time 0.2 %). Before, friction was on K_u (4.31a without the
    /// (γ_r − ψ) ∂F_br/∂K term): +47 % net energy on Urban Delivery sections 4–7.
    #[test]
    fn regen_brakes_by_friction_only_on_the_lower_bound() {
        let f = ForceModel::default();
        let c = corridor(1500.0, 1.0, 15.0, 2.0, 1.0, 0.6, |_| 0.0);
        let (p, d) = crate::energy_dp::tests::compare(&c, Beta::Constant(f.beta_for_speed(14.0)), true);
        let mut friction_m = 0.0;
        for i in 0..c.len() - 1 {
            if p.f_bl_n[i] < -50.0 {
                friction_m += c.s_m[i + 1] - c.s_m[i];
                // on K_l at one end at least (an entry or exit interval), within 1 % at the other
                let off = |j: usize| {
                    let kl = f.kinetic_energy(c.v_lo_mps[j]);
                    (p.k_j[j] - kl).abs() / kl.max(1.0)
                };
                assert!(off(i).min(off(i + 1)) < 1e-6 && off(i).max(off(i + 1)) < 0.01, "friction off K_l at {} m: v {} vs v_lo {}", c.s_m[i], p.v_mps[i], c.v_lo_mps[i]);
            }
        }
        assert!(friction_m > 5.0, "the lower bound needs friction somewhere ({friction_m} m)");
        let (de, dt) = p.rel_diff(&d);
        assert!(de.abs() < 0.005 && dt.abs() < 0.002, "PMP vs DP: energy {:+.3} %, time {:+.3} %", 100.0 * de, 100.0 * dt);
    }

    /// Corridor `c` solved (with regeneration if `regen`) at a constant β of v_s (km/h) in steps
    /// of `h_max_m` by the PMP and by the direct reference: asserts the PMP calls it `solved` at
    /// a cost not above the DP's (within 10⁻⁴); returns the PMP's solution and the β.
    fn solved_at_most_dp_on(c: &Corridor, f: &ForceModel, vs_kmh: f64, regen: bool, h_max_m: f64) -> (PmpSolution, Beta) {
        let beta = Beta::Constant(f.beta_for_speed(vs_kmh / 3.6));
        let p = solve(c, f, &PmpSettings { h_max_m, ..PmpSettings::new(beta.clone(), regen) }).unwrap();
        let d = crate::energy_dp::solve(c, f, &crate::energy_dp::EnergyDpSettings::new(beta.clone(), regen)).unwrap();
        assert_eq!(p.status, Status::Solved, "{:?}", p.sections);
        assert!(p.totals.cost_j < d.totals.cost_j * (1.0 + 1e-4), "PMP {} against DP {}", p.totals.cost_j, d.totals.cost_j);
        (p, beta)
    }

    #[test]
    fn a_run_up_longer_than_a_link_meets_the_lower_bound_where_the_climb_eases() {
        let f = ForceModel::default();
        let c = corridor(6000.0, 1.0, 80.0 / 3.6, 4.0 / 3.6, 1.0, 0.5, |s| if (2000.0..3000.0).contains(&s) { 0.036 } else if (3000.0..3500.0).contains(&s) { 0.025 } else { 0.0 });
        let (p, beta) = solved_at_most_dp_on(&c, &f, 60.0, false, default_h_max());
        let top = c.s_m.iter().position(|&x| x >= 3000.0).unwrap();
        assert!((p.k_j[top] / f.kinetic_energy(c.v_lo_mps[top]) - 1.0).abs() < 1e-6, "on K_l at the top: {} km/h", 3.6 * p.v_mps[top]);
        for i in top - 20..top {
            assert_eq!(p.regime[i], Regime::FullPower, "full power up to the top, at {} m", c.s_m[i]);
            assert!(p.v_mps[i] > c.v_lo_mps[i], "above v_lo before the top, at {} m", c.s_m[i]);
        }
        check_necessary_conditions(&c, &f, &beta, &p, false);
    }

    /// With regeneration, 4 km of VECTO Long Haul's grades (30.8–34.8 km) in a 81–89 km/h
    /// corridor at β of 60 km/h: K_l down a descent by partial regeneration until regeneration
    /// alone cannot hold it (31.23 km), full regeneration off it (ψ jumping down from γ_r, 4.32)
    /// to the switch into a 2 km coast at γ_r, which grazes K_l where the next descent steepens
    /// (34.06 km, ψ jumping down again) and coasts on. The links held K_l by friction for 74 m
    /// before leaving it (an arc from where partial regeneration ends meets the trajectory 892 m
    /// on, beyond the 800 m of a link; full regeneration now runs up to 5 km), and the coast met
    /// K_l one point early and held it by 25 N of traction for a metre, so it had to arrive with
    /// ψ = 1 (residual 1.08, 0.14 % above the DP, as on the whole Long Haul section 2). A coast
    /// integrated back from the point where the descent steepens grazes it there.
    #[test]
    fn a_coast_after_full_regeneration_off_the_lower_bound_grazes_it_where_a_descent_steepens() {
        let f = ForceModel::default();
        let (lh, _) = crate::pmp::urban::cycle_corridor("LongHaul", 4.0, 1.0);
        let off = 30_800.0;
        let grade = |s: f64| lh.grade[lh.s_m.partition_point(|&y| y <= s + off).max(1) - 1];
        let c = corridor(4000.0, 1.0, 85.0 / 3.6, 4.0 / 3.6, 1.0, 0.5, grade);
        let (p, beta) = solved_at_most_dp_on(&c, &f, 60.0, true, 1.0);
        let at = |x: f64| c.s_m.iter().position(|&y| y >= x - off).unwrap();
        // (friction belongs on K_l only where it falls into the stop, from 34.29 km)
        for i in at(31_000.0)..at(31_300.0) {
            assert!(p.regime[i] != Regime::PartialBraking, "friction at {} m", c.s_m[i] + off);
        }
        for i in at(31_300.0)..at(34_050.0) {
            assert!(matches!(p.regime[i], Regime::FullRegen | Regime::Coasting), "{:?} at {} m", p.regime[i], c.s_m[i] + off);
        }
        check_necessary_conditions(&c, &f, &beta, &p, true);
    }

    /// VECTO Regional Delivery's (4 km/h, 1) corridor at 7.3–8.1 km with its grades, between a
    /// synthetic start from rest and stop (β of 35 km/h, regeneration): K_l's plateau at 66
    /// km/h ends at 7674 m and falls faster than full regeneration brakes, a short plateau at
    /// 62 km/h ends in a corner at 7776 m, and K_u falls to a corner at 57 km/h at 7940 m. The
    /// trajectory coasted off the plateau and switched to full regeneration into the corner of
    /// K_l; ψ of (4.22) rises on full regeneration there, so a coast before it cannot reach γ_r
    /// at the switch (residual 0.014 at 7675 m). The corner's back coast falls below K_l 45 m
    /// before it, and switches were tried only within 32 points of there; the extremal leaves
    /// the plateau on full regeneration and coasts into the corner, ψ jumping down at the touch.
    #[test]
    fn full_regeneration_off_a_plateau_of_k_l_then_a_coast_into_a_corner_of_k_l_far_behind_its_back_coast() {
        let (rd, f) = crate::pmp::urban::cycle_corridor("RegionalDelivery", 4.0, 1.0);
        let (off, lead, win, tail) = (6300.0, 1000.0, 800.0, 500.0);
        let at_rd = |x: f64| rd.s_m.partition_point(|&y| y <= x).max(1) - 1;
        let len = lead + win + tail;
        let mut c = corridor(len, 1.0, 70.0 / 3.6, 4.0 / 3.6, 1.0, 0.5, |s| rd.grade[at_rd(s + off)]);
        let (lo_end, hi_end) = (rd.v_lo_mps[at_rd(off + lead + win)], rd.v_hi_mps[at_rd(off + lead + win)]);
        for i in 0..c.s_m.len() {
            let s = c.s_m[i];
            if s >= lead && s <= lead + win {
                let j = at_rd(s + off);
                (c.v_lo_mps[i], c.v_hi_mps[i]) = (rd.v_lo_mps[j], rd.v_hi_mps[j]);
            } else if s > lead + win && i + 1 < c.s_m.len() {
                let rest = len - s;
                c.v_hi_mps[i] = hi_end.min((2.0 * 1.0 * rest).sqrt());
                c.v_lo_mps[i] = lo_end.min((2.0 * 0.5 * rest).sqrt()).min(c.v_hi_mps[i]);
            }
        }
        let (p, beta) = solved_at_most_dp_on(&c, &f, 35.0, true, 0.5);
        let at = |x: f64| c.s_m.iter().position(|&y| y >= x - off).unwrap();
        assert_eq!(p.regime[at(7680.0)], Regime::FullRegen, "no full regeneration off the plateau's end");
        assert_eq!(p.regime[at(7770.0)], Regime::Coasting, "no coast into the corner of K_l");
        check_necessary_conditions(&c, &f, &beta, &p, true);
    }

    #[test]
    fn impossible_corridor_is_reported_as_data() {
        let f = ForceModel::default();
        let mut c = corridor(1500.0, 1.0, 15.0, 1.0, 0.6, 0.3, |_| 0.0);
        // the lower bound jumps to 14 m/s right after the stop: beyond full power
        for i in 1..40 {
            c.v_lo_mps[i] = 14.0;
            c.v_hi_mps[i] = c.v_hi_mps[i].max(14.0);
        }
        let sol = solve(&c, &f, &PmpSettings::new(Beta::Constant(f.beta_for_speed(15.0)), false)).unwrap();
        assert!(matches!(sol.status, Status::Infeasible { .. }), "{:?}", sol.status);
    }

    #[test]
    fn settings_are_validated() {
        let f = ForceModel::default();
        let c = corridor(500.0, 1.0, 10.0, 1.0, 0.6, 0.3, |_| 0.0);
        assert!(solve(&c, &f, &PmpSettings::new(Beta::Constant(-1.0), false)).is_err());
        assert!(solve(&c, &f, &PmpSettings::new(Beta::PerPoint(vec![1.0; 3]), false)).is_err());
        let mut bad = c.clone();
        bad.s_m[3] = bad.s_m[2];
        assert!(solve(&bad, &f, &PmpSettings::new(Beta::Constant(1e5), false)).is_err());
    }
}

#[cfg(test)]
pub(crate) mod urban {
    //! The real VECTO Urban Delivery corridor without polars: the sample statistics as committed
    //! in the stats golden case (`tests/cases/hd-time/expected/deceleration_stats.csv`).
    use crate::corridor::{Corridor, CorridorSettings, build_corridor};
    use crate::cycle::ReferenceCycle;
    use crate::force::ForceModel;

    pub(crate) fn urban_corridor(dv: f64, ns: f64) -> (Corridor, ForceModel) {
        cycle_corridor("UrbanDelivery", dv, ns)
    }

    /// The chapter 4 corridor of a VECTO cycle of `sample-data/cycles/vecto` (thesis-ch4 truck).
    pub(crate) fn cycle_corridor(name: &str, dv: f64, ns: f64) -> (Corridor, ForceModel) {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let table = crate::stats::sample_decel_table();
        let force = crate::vehicle::Vehicle::load("thesis-ch4").unwrap().force;
        let cycle = ReferenceCycle::from_vdri_file(&root.join(format!("sample-data/cycles/vecto/{name}.vdri"))).unwrap();
        let c = build_corridor(&cycle, &table, &force, &CorridorSettings::chapter4(dv, ns).unwrap()).unwrap().corridor;
        (c, force)
    }

    /// One section of the Urban Delivery corridor (v∆, nΣ), solved alone by the PMP and by the
    /// direct reference with the β that `beta` gives for it: asserts the PMP calls it `solved`
    /// and that it passes [`crate::pmp::tests::check_necessary_conditions`]; returns both
    /// solutions for the caller's cost comparison.
    fn solved_section_and_its_reference(
        (dv, ns): (f64, f64),
        sec: u32,
        beta: impl Fn(&Corridor, &ForceModel) -> crate::pmp::Beta,
        regen: bool,
    ) -> (crate::pmp::PmpSolution, crate::pmp::PmpSolution) {
        solved_section_and_its_reference_at((dv, ns), sec, beta, regen, crate::pmp::default_h_max())
    }

    /// [`solved_section_and_its_reference`] with the PMP's integration step `h_max_m` (the
    /// study's `--h-max-m`).
    fn solved_section_and_its_reference_at(
        (dv, ns): (f64, f64),
        sec: u32,
        beta: impl Fn(&Corridor, &ForceModel) -> crate::pmp::Beta,
        regen: bool,
        h_max_m: f64,
    ) -> (crate::pmp::PmpSolution, crate::pmp::PmpSolution) {
        let (part, force, beta, p, d) = section_and_its_reference_at((dv, ns), sec, beta, regen, h_max_m);
        assert_eq!(p.sections[0].status, crate::pmp::SectionStatus::Solved, "{:?}", p.sections[0]);
        crate::pmp::tests::check_necessary_conditions(&part, &force, &beta, &p, regen);
        (p, d)
    }

    /// Section `sec` of the (dv, ns) Urban Delivery corridor alone, solved by the PMP with
    /// integration steps ≤ `h_max_m` and by the direct reference (DP at its default ∆v).
    fn section_and_its_reference_at(
        (dv, ns): (f64, f64),
        sec: u32,
        beta: impl Fn(&Corridor, &ForceModel) -> crate::pmp::Beta,
        regen: bool,
        h_max_m: f64,
    ) -> (Corridor, ForceModel, crate::pmp::Beta, crate::pmp::PmpSolution, crate::pmp::PmpSolution) {
        use crate::energy_dp::{self, EnergyDpSettings};
        use crate::pmp::{self, PmpSettings};
        let (c, force) = urban_corridor(dv, ns);
        let part = c.sections(sec, sec);
        let beta = beta(&part, &force);
        let p = pmp::solve(&part, &force, &PmpSettings { h_max_m, ..PmpSettings::new(beta.clone(), regen) }).unwrap();
        let d = energy_dp::solve(&part, &force, &EnergyDpSettings::new(beta.clone(), regen)).unwrap();
        (part, force, beta, p, d)
    }

    /// [`solved_section_and_its_reference`] at a constant β of v_s (km/h), and the PMP's cost
    /// (4.12) at most 10⁻⁴ above the DP's.
    fn solved_at_most_dp((dv, ns): (f64, f64), sec: u32, vs_kmh: f64, regen: bool) -> (crate::pmp::PmpSolution, crate::pmp::PmpSolution) {
        let (p, d) = solved_section_and_its_reference((dv, ns), sec, |_, force| crate::pmp::Beta::Constant(force.beta_for_speed(vs_kmh / 3.6)), regen);
        assert_at_most_dp(&p, &d);
        (p, d)
    }

    /// [`solved_section_and_its_reference`] at a constant β of v_s (km/h) with the study's 1 m
    /// integration step.
    fn solved_in_1_m_steps((dv, ns): (f64, f64), sec: u32, vs_kmh: f64, regen: bool) -> (crate::pmp::PmpSolution, crate::pmp::PmpSolution) {
        solved_section_and_its_reference_at((dv, ns), sec, |_, force| crate::pmp::Beta::Constant(force.beta_for_speed(vs_kmh / 3.6)), regen, 1.0)
    }

    /// [`solved_at_most_dp`] with the study's 1 m integration step.
    fn solved_at_most_dp_in_1_m_steps((dv, ns): (f64, f64), sec: u32, vs_kmh: f64, regen: bool) -> (crate::pmp::PmpSolution, crate::pmp::PmpSolution) {
        let (p, d) = solved_in_1_m_steps((dv, ns), sec, vs_kmh, regen);
        assert_at_most_dp(&p, &d);
        (p, d)
    }

    /// Section `sec` of the Urban Delivery corridor (v∆, nΣ) solved alone with regeneration at
    /// a constant β of v_s (km/h) in steps of `h_max_m`, expected `approximate`: where and by how
    /// much ψ does not close (m, residual).
    fn open_section_with_regen((dv, ns): (f64, f64), sec: u32, vs_kmh: f64, h_max_m: f64) -> (f64, f64) {
        use crate::pmp::{self, Beta, PmpSettings, SectionStatus};
        let (c, force) = urban_corridor(dv, ns);
        let part = c.sections(sec, sec);
        let beta = Beta::Constant(force.beta_for_speed(vs_kmh / 3.6));
        let p = pmp::solve(&part, &force, &PmpSettings { h_max_m, ..PmpSettings::new(beta, true) }).unwrap();
        match p.sections[0].status {
            SectionStatus::Approximate { at_s_m, residual } => (at_s_m, residual),
            ref s => panic!("expected section {sec} open, got {s:?}"),
        }
    }

    /// The PMP's cost (4.12) at most 10⁻⁴ above the direct reference's.
    fn assert_at_most_dp(p: &crate::pmp::PmpSolution, d: &crate::pmp::PmpSolution) {
        let rel = p.totals.cost_j / d.totals.cost_j - 1.0;
        assert!(rel < 1e-4, "PMP cost {:+.4} % above the DP's", 100.0 * rel);
    }

    /// Whether the solution on section `sec` of the (dv, ns) corridor has v within 10⁻³ of v_l
    /// somewhere on `range` (m), and on full regeneration there if `on_regen`.
    fn touches_lower(p: &crate::pmp::PmpSolution, (dv, ns): (f64, f64), sec: u32, range: std::ops::RangeInclusive<f64>, on_regen: bool) -> bool {
        let (c, _) = urban_corridor(dv, ns);
        let part = c.sections(sec, sec);
        (0..part.len()).filter(|&i| range.contains(&part.s_m[i])).any(|i| (p.v_mps[i] - part.v_lo_mps[i]).abs() <= 1e-3 * part.v_lo_mps[i] && (!on_regen || p.regime[i] == crate::pmp::Regime::FullRegen))
    }

    /// Real Urban Delivery sections 10–13 of the (4 km/h, 1) corridor at v_s = 35 km/h: a climb
    /// from a stop, a rise of the bounds on a downhill (full power would overshoot the path), a
    /// coast touching K_u at a corner and a 24 m crawl section that must not reach K_u. PMP and
    /// the direct reference agree section by section in cost (PMP's cost may sit below the DP's
    /// by its speed quantisation) and over the slice in energy (0.5 %) and trip time (0.2 %).
    #[test]
    fn pmp_matches_energy_dp_on_urban_delivery_sections_10_to_13() {
        use crate::energy_dp::{self, EnergyDpSettings};
        use crate::pmp::{self, Beta, PmpSettings, SectionStatus};
        let (c, force) = urban_corridor(4.0, 1.0);
        let part = c.sections(10, 13);
        let beta = Beta::Constant(force.beta_for_speed(35.0 / 3.6));
        let p = pmp::solve(&part, &force, &PmpSettings::new(beta.clone(), false)).unwrap();
        let d = energy_dp::solve(&part, &force, &EnergyDpSettings::new(beta, false)).unwrap();
        for (a, b) in p.sections.iter().zip(&d.sections) {
            let dc = (a.totals.cost_j - b.totals.cost_j) / b.totals.cost_j;
            assert!(dc < 1e-3, "section {}: PMP cost {:+.4} % above the DP's ({:?})", a.section, 100.0 * dc, a.status);
            assert!(a.totals.max_traction_excess_n < 1.0, "section {}: K jumps (traction excess {} N)", a.section, a.totals.max_traction_excess_n);
        }
        // section 10 closes every link (overshoot → earlier coast, corner touch of K_u), and the
        // necessary conditions hold along it: ψ = 1 on partial power, jumps only on a bound with
        // the sign of 4.32
        assert_eq!(p.sections[0].status, SectionStatus::Solved, "{:?}", p.sections[0]);
        let ten = part.sections(10, 10);
        let p10 = pmp::solve(&ten, &force, &PmpSettings::new(Beta::Constant(force.beta_for_speed(35.0 / 3.6)), false)).unwrap();
        crate::pmp::tests::check_necessary_conditions(&ten, &force, &Beta::Constant(force.beta_for_speed(35.0 / 3.6)), &p10, false);
        let (de, dt) = p.rel_diff(&d);
        assert!(de.abs() < 0.005, "energy {:+.3} %", 100.0 * de);
        assert!(dt.abs() < 0.002, "trip time {:+.3} %", 100.0 * dt);
    }

    /// Coasts that must reach a friction-braking arc of K_u with ψ = 0 but can only decay ψ by a
    /// few per cent on the way (ψ' = c_a (ψ − (v_s/v)³)) graze K_l, where ψ jumps down (4.32).
    /// Sections 2, 4, 6 and 7 of the (4 km/h, 1) corridor at v_s = 40 km/h were `approximate`
    /// before that touch point was shot on; now they are `solved` and satisfy the necessary
    /// conditions, with the negative jump on K_l.
    #[test]
    fn coasts_grazing_the_lower_bound_close_with_a_negative_jump() {
        use crate::pmp::{self, Beta, PmpSettings, SectionStatus};
        let (c, force) = urban_corridor(4.0, 1.0);
        for sec in [2, 4, 6, 7] {
            let part = c.sections(sec, sec);
            let p = pmp::solve(&part, &force, &PmpSettings::new(Beta::Constant(force.beta_for_speed(40.0 / 3.6)), false)).unwrap();
            assert_eq!(p.sections[0].status, SectionStatus::Solved, "section {sec}");
            crate::pmp::tests::check_necessary_conditions(&part, &force, &Beta::Constant(force.beta_for_speed(40.0 / 3.6)), &p, false);
            let down = (1..part.len()).filter(|&i| p.psi[i] - p.psi[i - 1] < -0.02).count();
            assert!(down >= 1, "section {sec}: a negative jump of ψ");
        }
    }

    /// Section 10 of the (4 km/h, 1) corridor at v_s = 40 km/h: the truck brakes on K_u at 40
    /// km/h (6144–6177 m), leaves it where K_u rises and coasts 142 m into the next braking arc
    /// of K_u (6322 m); later a coast grazes K_l (6470 m) on its way to a braking arc. The
    /// builder shot the first coast for a ψ = 1 anchor and reported `approximate` (residual
    /// 0.99 at 6180 m). ψ rebuilt over the section from its K(s) closes: the coast carries ψ
    /// from (4.22) backward from 0 at the braking arc (an extra joule there is braked away, so
    /// its value is only the time it saves), ψ jumps up leaving K_u and down at the K_l touch,
    /// both with the sign of 4.32.
    #[test]
    fn a_coast_between_two_braking_arcs_of_k_u_carries_psi_near_zero() {
        use crate::pmp::{self, Beta, PmpSettings, Regime, SectionStatus};
        let (c, force) = urban_corridor(4.0, 1.0);
        let part = c.sections(10, 10);
        let beta = Beta::Constant(force.beta_for_speed(40.0 / 3.6));
        let p = pmp::solve(&part, &force, &PmpSettings::new(beta.clone(), false)).unwrap();
        assert_eq!(p.sections[0].status, SectionStatus::Solved);
        crate::pmp::tests::check_necessary_conditions(&part, &force, &beta, &p, false);
        let at = |s: f64| part.s_m.iter().position(|&x| x >= s).unwrap();
        for s in [6200.0, 6250.0, 6300.0] {
            assert_eq!(p.regime[at(s)], Regime::Coasting, "coasting at {s} m");
            assert!(p.psi[at(s)] > 0.0 && p.psi[at(s)] < 0.1, "ψ = {} at {s} m", p.psi[at(s)]);
        }
        let down = (at(6440.0)..at(6550.0)).find(|&i| p.psi[i] - p.psi[i - 1] < -0.5).expect("a negative jump before the last braking arc");
        let kl = force.kinetic_energy(part.v_lo_mps[down]);
        assert!((p.k_j[down] - kl).abs() < 2e-3 * kl, "the jump at {} m is on K_l", part.s_m[down]);
    }

    /// A 15 m crawl section of VECTO Municipal Utility (section 8 of its (4 km/h, 1) corridor, v_ref
    /// 10 km/h, β of 35 km/h): the builder accelerated to K_u and braked it all away and called
    /// the section `solved` with ψ jumping down onto K_u — a cost 2.3 times the direct
    /// reference's. A `solved` section is now held to the necessary conditions
    /// (`pmp::regen::verify`); this one fails them, goes through the linking and ends within
    /// 2 % of the DP's cost (measured 1.08 %: the switch from full power can only sit on one
    /// of the section's 15 grid points, the DP's control inside the interval between two).
    #[test]
    fn a_solved_crawl_section_is_held_to_the_necessary_conditions() {
        use crate::energy_dp::{self, EnergyDpSettings};
        use crate::pmp::{self, Beta, PmpSettings, SectionStatus};
        let (c, force) = cycle_corridor("MunicipalUtility", 4.0, 1.0);
        let part = c.sections(8, 8);
        assert!(part.s_m[part.len() - 1] - part.s_m[0] < 20.0, "a crawl section");
        let beta = Beta::Constant(force.beta_for_speed(35.0 / 3.6));
        let p = pmp::solve(&part, &force, &PmpSettings::new(beta.clone(), false)).unwrap();
        let d = energy_dp::solve(&part, &force, &EnergyDpSettings::new(beta.clone(), false)).unwrap();
        let rel = p.totals.cost_j / d.totals.cost_j - 1.0;
        assert!(rel.abs() < 0.02, "PMP cost {} against DP {} ({:+.2} %)", p.totals.cost_j, d.totals.cost_j, 100.0 * rel);
        if p.sections[0].status == SectionStatus::Solved {
            crate::pmp::tests::check_necessary_conditions(&part, &force, &beta, &p, false);
        }
    }

    /// Section 4 of the benchmark corridor (1 km/h, 0.5; β per subsection): after a stop the
    /// reference steps from 25 to 50 km/h at 3757 m, and full power from the step cannot reach
    /// the new plateau K_s before the road falls away and a coast takes the truck to K_u. Full
    /// power that starts at the step arrives at the coast with ψ of (4.22) at 0.94, not 1; the
    /// extremal leaves the old anchor earlier (ψ rises above 1 under the old β, falls back to 1
    /// under the new one). The run-up link ahead of a step up finds it: the section is `solved`,
    /// the necessary conditions hold and the cost is the DP's (before: `approximate`, +0.064 %
    /// of the DP's cost; measured now +0.0001 %, the DP's speed grid is 0.01 m/s).
    #[test]
    fn full_power_ahead_of_a_step_of_beta_leaves_the_old_plateau_early() {
        use crate::pmp::Beta;
        let (p, d) = solved_section_and_its_reference((1.0, 0.5), 4, |part, force| Beta::from_reference(part, force), false);
        let rel = p.totals.cost_j / d.totals.cost_j - 1.0;
        assert!(rel < 1e-4, "PMP cost {:+.4} % above the DP's", 100.0 * rel);
    }

    /// Section 25 of the (4 km/h, 1) corridor with β per subsection: full power from K_u at
    /// 27516 m, a coast that must pass above the corner of K_l at 27695 m (the end of the 47 km/h
    /// plateau), then braking along K_u into the stop. Coasting from ψ = 1 cannot reach ψ = 0 at
    /// the braking arc in the 150 m left ((4.22) near K_s moves ψ by 3·10⁻⁴ per metre); the
    /// extremal touches the corner, where ψ may jump down (4.32). Links from grid points passed
    /// it 0.24 % of K above (the touch tolerance is 0.2 %) and the section was `approximate`
    /// with ψ 0.95 off at the switch; the corner link (an arc integrated backward from the
    /// corner to the trajectory) places the touch exactly: `solved`, the necessary conditions
    /// hold, and the cost is below the DP's (measured −0.019 %: the DP's 0.01 m/s speed grid).
    #[test]
    fn a_coast_touches_a_corner_of_the_lower_bound_exactly() {
        use crate::pmp::Beta;
        let (p, d) = solved_section_and_its_reference((4.0, 1.0), 25, |part, force| Beta::from_reference(part, force), false);
        let rel = p.totals.cost_j / d.totals.cost_j - 1.0;
        assert!(rel < 1e-4, "PMP cost {:+.4} % above the DP's", 100.0 * rel);
    }

    /// Section 11 of the (4 km/h, 1) corridor with β per subsection: the links left full power
    /// past K_s of 30 km/h up to 32.4 km/h and a 60 m coast back down to it, with ψ below 1 on
    /// the full power. The link back to the anchor (full power or coasting to K_s, held there
    /// until the trajectory returns to it) shortens the overshoot to where the coast closes:
    /// `solved`, the necessary conditions hold, the cost is the DP's (before: `approximate`, ψ
    /// 0.076 off at 6668 m). (Section 23 had the mirror image, a coast to 54 km/h below K_s of
    /// 59 km/h on a climb between two arcs of full power.)
    #[test]
    fn an_overshoot_of_the_anchor_is_replaced_by_partial_power() {
        use crate::pmp::Beta;
        let (p, d) = solved_section_and_its_reference((4.0, 1.0), 11, |part, force| Beta::from_reference(part, force), false);
        let rel = p.totals.cost_j / d.totals.cost_j - 1.0;
        assert!(rel < 1e-4, "PMP cost {:+.4} % above the DP's", 100.0 * rel);
    }

    /// Section 4 of the (4 km/h, 1) corridor with regeneration at β of 35 km/h: link arcs that
    /// rose above the regeneration envelope B ended in friction or in a coast leaving K_l with
    /// ψ' < 0 at ψ = γ_r (not an extremal, 4.29c). Arcs are now kept at or below B and follow it
    /// (full regeneration) from where they meet it: `solved`, the necessary conditions hold, and
    /// the cost is not above the DP's by more than 10⁻⁴ of the energy in (measured 0.7 kJ below;
    /// the section's net energy is negative, so a relative cost means nothing).
    #[test]
    fn regenerative_links_stay_below_the_regeneration_envelope() {
        use crate::pmp::Beta;
        let (p, d) = solved_section_and_its_reference((4.0, 1.0), 4, |_, force| Beta::Constant(force.beta_for_speed(35.0 / 3.6)), true);
        let over = p.totals.cost_j - d.totals.cost_j;
        assert!(over < 1e-4 * d.totals.energy_in_j, "PMP cost {over:.0} J above the DP's");
    }

    /// Section 13 of the (4 km/h, 1) corridor at β of 35 km/h, a 24 m crawl: full power from the
    /// stop, a coast that touches the corner of K_l at 7304 m, and the last metre into the stop,
    /// where the coast meets K_u's braking curve 0.8 m before the stop and brakes along it. That
    /// last interval was taken as part of the coast (its end, the stop, leaves ψ free), so the
    /// condition that closes the coast — ψ = 0 where it meets the braking arc on K_u, a jump
    /// there may only be upward (4.32) — was lost and the coast's ψ could not be fixed (ψ 0.25
    /// off). It is now a partial arc of its own: `solved` (the touch takes the downward jump),
    /// and the cost is not above the DP's (measured 0.07 % below).
    #[test]
    fn the_last_metre_into_a_stop_closes_the_coast_before_it() {
        solved_at_most_dp((4.0, 1.0), 13, 35.0, false);
    }

    /// Section 9 of the (4 km/h, 1) corridor with regeneration at β of 40 km/h (72 m): partial
    /// power along K_u, a coast up a climb, and the coast meets K_u's braking curve inside the
    /// interval 2 m before the stop (coasting alone would leave 46.9 kJ at 5927 m, K_u has
    /// 32.7 kJ), then partial regeneration along K_u. (4.22) was applied to the coast over the
    /// whole interval, and ψ missed γ_r at the meeting point by 0.0065; it now runs only to the
    /// point where the coast meets the bound (`meet`): `solved`, the necessary conditions hold,
    /// the cost is not above the DP's.
    #[test]
    fn a_coast_meeting_the_braking_curve_inside_an_interval_closes_there() {
        use crate::pmp::Beta;
        let (p, d) = solved_section_and_its_reference((4.0, 1.0), 9, |_, force| Beta::Constant(force.beta_for_speed(40.0 / 3.6)), true);
        let over = p.totals.cost_j - d.totals.cost_j;
        assert!(over < 1e-4 * d.totals.energy_in_j, "PMP cost {over:.0} J above the DP's");
    }

    /// Section 1 of the (4 km/h, 1) corridor at β of 110 km/h (132 m; K_s far above K_u, the
    /// sweep of the study reaches such β): full power to K_u (19 km/h), partial power along it,
    /// a coast from K_u that the builder's shooting leaves 0.9 m into the interval at 1608 m,
    /// and braking along K_u's braking curve into the stop. The builder's solution closes, but
    /// the check applied (4.22) of the coast to the whole exit interval (ψ 0.049 lower than the
    /// builder's 0.996 a metre on) and rejected it; the links that replaced it left ψ 0.02 off
    /// at the braking curve. The check now holds the label up to the exit inside the interval
    /// (`Inside::Leave`): `solved` with the builder's coast, the cost is the DP's (measured
    /// +0.0004 %, the DP's 0.01 m/s speed grid).
    #[test]
    fn an_exit_from_the_upper_bound_inside_an_interval_keeps_the_builders_coast() {
        solved_at_most_dp((4.0, 1.0), 1, 110.0, false);
    }

    /// Section 12 of the (4 km/h, 1) corridor at β of 110 km/h (144 m): full power along K_l
    /// (the corridor's own full-power curve from the stop) up to K_l's corner inside the interval
    /// at 7160 m, a coast down the hill onto K_u, braking along K_u into the stop. The interval
    /// where full power leaves K_l was labelled a coast (the junction rule for partial arcs), so
    /// the switch to coasting was not placed inside it and ψ arrived at the coast 0.005 above
    /// its band. Leaving a bound that a bang arc rode, the interval now keeps that arc and the
    /// switch is placed inside it (`split`): `solved`, the cost is the DP's (measured +0.0001 %).
    #[test]
    fn full_power_leaving_the_lower_bound_switches_inside_the_interval() {
        solved_at_most_dp((4.0, 1.0), 12, 110.0, false);
    }

    /// Section 23 of the (4 km/h, 1) corridor at β of 70 km/h (5.8 km): full power up the
    /// 5 % climb from the stop along K_l, on to 3.141 MJ where a coast takes over 4.8 kJ
    /// (0.15 %) below K_u = 56 km/h, and the coast rides just under K_u on the gentle downhill
    /// until it touches K_u where the bound steps up to 75 km/h, 100 m on. The switch point lay
    /// within the touch tolerance (0.2 % of K) of K_u, so it was taken as a touch where ψ may
    /// jump, and the full-power climb before it kept no switch to fix its ψ (ψ −3 to −7 on
    /// full power, `approximate`). A switch is a touch only where K reaches the bound there or
    /// inside an interval next to it: `solved`, the necessary conditions hold. (The reference
    /// is the DP on a 0.05 m/s grid, which the PMP must not exceed in cost by more than that
    /// grid's error: measured 0.034 % below it; 0.007 % below the DP on a 0.002 m/s grid.)
    #[test]
    fn a_switch_just_below_the_upper_bound_is_not_a_touch() {
        use crate::energy_dp::{self, EnergyDpSettings};
        use crate::pmp::{self, Beta, PmpSettings, SectionStatus};
        let (c, force) = urban_corridor(4.0, 1.0);
        let part = c.sections(23, 23);
        let beta = Beta::Constant(force.beta_for_speed(70.0 / 3.6));
        let p = pmp::solve(&part, &force, &PmpSettings::new(beta.clone(), false)).unwrap();
        assert_eq!(p.sections[0].status, SectionStatus::Solved, "{:?}", p.sections[0]);
        crate::pmp::tests::check_necessary_conditions(&part, &force, &beta, &p, false);
        let d = energy_dp::solve(&part, &force, &EnergyDpSettings { dv_mps: 0.05, ..EnergyDpSettings::new(beta, false) }).unwrap();
        let rel = p.totals.cost_j / d.totals.cost_j - 1.0;
        assert!(rel < 1e-4, "PMP cost {:+.4} % above the DP's", 100.0 * rel);
    }

    /// Section 9 of the (4 km/h, 1) corridor at β of 90 km/h (72 m): partial power along K_u,
    /// a coast up the hill from K_u, braking along K_u's braking curve into the stop. The coast
    /// meets the braking curve where ψ reaches 0, and the RK4 steps of the shooting blended the
    /// coast with full braking across that point: the early side of the shot lost 11 kJ in
    /// 0.12 m and passed under K_u, the residual jumped from +0.020 to −0.032 and the section
    /// was `approximate`. Each step now holds the control of the regime it starts in (split
    /// where ψ crosses γ_r, which does not end a run): `solved`, the cost is the DP's
    /// (measured +0.0016 %, the DP's 0.01 m/s speed grid).
    #[test]
    fn a_shot_coast_is_not_blended_with_the_braking_arc_it_meets() {
        solved_at_most_dp((4.0, 1.0), 9, 90.0, false);
    }

    /// Section 21 of the (4 km/h, 1) corridor at β of 110 km/h (108 m): full power from the stop,
    /// a coast from 0.7 m into the interval at 14107 m (the builder's shot) down onto K_u,
    /// braking and partial power along K_u, and a coast into K_u's braking curve. The builder
    /// labels the exit interval with the coast and writes ψ = 1 at its start; the check applied
    /// the coast's (4.22) to the whole interval (ψ 0.037 off) and the links that replaced the
    /// builder's solution left ψ 0.05 off at the last coast. The check now runs (4.22) of the
    /// coast from the switch inside the interval: `solved` with the builder's solution, the
    /// cost is the DP's (measured +0.0004 %).
    #[test]
    fn a_switch_the_builder_shot_inside_an_interval_passes_the_check() {
        solved_at_most_dp((4.0, 1.0), 21, 110.0, false);
    }

    /// Section 6 of the (4 km/h, 1) corridor at β of 90 km/h (288 m): the builder left a coast
    /// onto K_u in the middle open, so the links rebuilt the section, and their last coast left
    /// K_s on the grid at 4670 m, 0.75 m too early: it met K_u's braking curve with ψ 0.037
    /// below 0 (the coast's ψ moves 0.05 per metre near the stop). The exit is now shot off the
    /// grid along the partial arc until the coast meets the braking curve with ψ = 0
    /// (`refine_exits`): `solved`, the necessary conditions hold, the cost is not above the DP's
    /// (measured 0.012 % below it: the DP's 0.01 m/s speed grid).
    #[test]
    fn a_grid_exit_into_the_braking_curve_is_shot_off_the_grid() {
        solved_at_most_dp((4.0, 1.0), 6, 90.0, false);
    }

    /// Section 25 of the benchmark corridor (1 km/h, 0.5; β per subsection) with RK4 steps of
    /// 1 m (the study's `--h-max-m 1.0`): the climb at 24 930 m that full power cannot take at
    /// K_l without a run-up. The builder's bisection on the coast's exit converged on a stretch
    /// leaving K_l, where the exit K interpolated between grid points starts below K_l: no
    /// crossing inside a step, so no Lower event, and the coast ran 1.4 MJ under K_l to K_u
    /// 950 m on (energy 6.8 % below the DP's, infeasible, `approximate`; the benchmark of the
    /// study fell by 1.5 MJ and (1, 0.5) "saved" −0.9 %). A run that starts below K_l now meets
    /// it at once: `solved`, the necessary conditions hold, the cost is not above the DP's.
    #[test]
    fn a_run_that_starts_below_the_lower_bound_meets_it_at_once() {
        use crate::energy_dp::{self, EnergyDpSettings};
        use crate::pmp::{self, Beta, PmpSettings, SectionStatus};
        let (c, force) = urban_corridor(1.0, 0.5);
        let part = c.sections(25, 25);
        let beta = Beta::from_reference(&part, &force);
        let p = pmp::solve(&part, &force, &PmpSettings { h_max_m: 1.0, ..PmpSettings::new(beta.clone(), false) }).unwrap();
        assert_eq!(p.sections[0].status, SectionStatus::Solved, "{:?}", p.sections[0]);
        crate::pmp::tests::check_necessary_conditions(&part, &force, &beta, &p, false);
        let d = energy_dp::solve(&part, &force, &EnergyDpSettings { dv_mps: 0.05, ..EnergyDpSettings::new(beta, false) }).unwrap();
        let rel = p.totals.cost_j / d.totals.cost_j - 1.0;
        assert!(rel < 1e-4, "PMP cost {:+.4} % above the DP's", 100.0 * rel);
        assert!(p.totals.max_traction_excess_n <= 1.0, "traction excess {} N", p.totals.max_traction_excess_n);
    }

    /// Section 13 of the (1 km/h, 1) corridor at β of 94 km/h (24 m crawl): full power from the
    /// stop, and K_u = 11 km/h needs braking to be held on the 1.3 % downhill up to 7290 m, not
    /// after it. The extremal switches to coasting inside the interval at 7288 m and coasts
    /// onto K_u exactly where holding it stops needing braking (a touch, ψ may jump up, 4.32);
    /// full power reached K_u a metre early and braked 1.7 kN to hold it (+1.4 kJ, 0.1 % above
    /// the DP, `approximate` with ψ 0.9 off). Where braking on K_u starts or stops is now a
    /// corner of the corner links: `solved`, the cost is the DP's (measured 0.004 % below it).
    #[test]
    fn a_coast_touches_k_u_where_holding_it_stops_needing_braking() {
        solved_at_most_dp((1.0, 1.0), 13, 94.05, false);
    }

    /// Section 3 of the benchmark corridor (1 km/h, 0.5) with β per subsection: on the climb from
    /// 2167 m the extremal holds K_s (29.7 km/h) and touches K_u (30.7 km/h) at its corner at
    /// 2532 m, where the steeper climb starts, with a 4 m run-up. Linking best first took one
    /// long link instead (full power to K_u at 2166 m, held there 366 m: 2.85 kJ cheaper than
    /// the builder's K_s plateau without a run-up) over the run-up (0.77 kJ) plus the coast onto
    /// K_s before it (2.34 kJ), and the section was called `solved` with a plateau on K_u above
    /// K_s (µ_u < 0), 0.2 kJ above the DP and 0.88 % faster. The check now rejects that plateau
    /// and the wider linking (the best set of links per round) finds the run-up: `solved`, the
    /// DP's trip time within 0.2 % (measured: −0.001 %) at no higher cost.
    #[test]
    fn a_climb_holds_k_s_and_runs_up_to_the_corner_of_k_u() {
        use crate::pmp::Beta;
        let (p, d) = solved_section_and_its_reference((1.0, 0.5), 3, |part, force| Beta::from_reference(part, force), false);
        let rel = p.totals.cost_j / d.totals.cost_j - 1.0;
        assert!(rel < 1e-4, "PMP cost {:+.4} % above the DP's", 100.0 * rel);
        let (de, dt) = p.rel_diff(&d);
        assert!(de.abs() < 0.005 && dt.abs() < 0.002, "energy {:+.3} %, trip time {:+.3} % against the DP", 100.0 * de, 100.0 * dt);
    }

    /// Section 19 of the (4 km/h, 1) corridor at β of 110 km/h (the study's fastest swept β):
    /// coasts on downhills accelerate onto flat stretches of K_u and meet them inside an
    /// interval, 2·10⁻⁴ of K below the bound a metre before (12 598 m). That point was within
    /// the touch tolerance, so the interval was taken as the braking arc on K_u its mean force
    /// suggests and the coast's (4.22) stopped a fraction of a metre short: ψ arrived 0.005
    /// off the label and the section stayed `approximate` although its K matched the DP's
    /// (0.9 kJ below it). The interval now carries the coast up to the meeting.
    #[test]
    fn a_coast_onto_a_flat_upper_bound_meets_it_inside_the_interval() {
        solved_at_most_dp((4.0, 1.0), 19, 110.0, false);
    }

    /// Section 21 of the (1 km/h, 0.5) corridor with regeneration at β of 110 km/h: a launch on
    /// a downhill into a 10–12 km/h crawl, where holding K_u needs regenerative braking from
    /// 14108 m. Full power reaches K_u 0.26 m into the interval after 14105 m, and ψ falls by
    /// 0.2 per metre at that speed, so the coast that takes ψ from 1 to γ_r as K reaches K_u
    /// leaves full power inside that interval (14105.19 m) and meets K_u at 14106.65 m. Two
    /// things hid it: the exits were searched on the grid only, and a run's substep split where
    /// ψ crosses γ_r looked for events only at the substep's end (full regeneration after the
    /// crossing pulled K back under K_u, so the meeting was missed and the coast fell to K_l).
    #[test]
    fn a_launch_coasts_onto_a_regeneration_arc_from_inside_an_interval() {
        let (p, _) = solved_at_most_dp((1.0, 0.5), 21, 110.0, true);
        // the coast, not full power, is the regime just before the regeneration arc
        let i = p.s_m.iter().position(|&s| s >= 14106.0).unwrap();
        assert_eq!(p.regime[i], crate::pmp::Regime::Coasting, "regime at {} m", p.s_m[i]);
    }

    /// Section 4 of the (4 km/h, 1) corridor with regeneration at β of 95 km/h: a descent
    /// steepening from 1.4 % to 7.6 % into a stop. Past 3940 m full regeneration no longer holds
    /// the speed, so K rises on it into the braking curve of K_u, which ψ must reach at 0; by
    /// (4.22) ψ on that arc is still below 0.1 at 3908 m, far from the γ_r of a switch from
    /// coasting. The extremal slows down by full regeneration onto K_l where the hill steepens
    /// and touches it there (a valley of the grade under a flat K_l), ψ jumping down at the touch
    /// (4.32); the links now try such tangency points like corners of the bounds.
    #[test]
    fn full_regeneration_touches_the_lower_bound_where_the_descent_steepens() {
        let (p, _) = solved_at_most_dp((4.0, 1.0), 4, 95.0, true);
        assert!(touches_lower(&p, (4.0, 1.0), 4, 3925.0..=3950.0, true), "no touch of K_l on full regeneration at 3925–3950 m");
    }

    /// Section 25 of the (4 km/h, 1) corridor with regeneration at β of 110 km/h: full
    /// regeneration down to a falling K_u whose braking needs 400 N of friction beyond the
    /// regenerative limit for 3 m (26847–26850 m) before regeneration alone holds it (26857 m
    /// on). Arriving on the friction stretch would need ψ to jump down from 0.6 to 0 (4.32
    /// allows only up on K_u); the extremal passes under it and meets K_u where partial
    /// regeneration starts, ψ jumping up to γ_r. The links go through that point like a corner.
    #[test]
    fn full_regeneration_passes_under_a_friction_stretch_of_the_upper_bound() {
        let (p, _) = solved_at_most_dp((4.0, 1.0), 25, 110.0, true);
        let i = p.s_m.iter().position(|&s| s >= 26848.0).unwrap();
        assert_ne!(p.regime[i], crate::pmp::Regime::PartialBraking, "friction on K_u at {} m", p.s_m[i]);
    }

    /// Section 15 of the (1 km/h, 0.5) corridor with regeneration at β of 110 km/h: a drop of
    /// the corridor from 36–38 to 25–27 km/h, whose K_u brakes by friction (28 kN) from 9031 m.
    /// ψ must reach 0 there, and on full regeneration (4.22) moves it by 0.006 per metre, so a
    /// switch from coasting at γ_r is 120 m too late. The extremal touches K_l where the falling
    /// K_l is as steep as full regeneration (one metre after the plateau's end at 9008 m, under
    /// the coast that passes over the corner), ψ jumping down there. The corner link's
    /// backward arc starts on its own side of t and switches inside the first interval back.
    #[test]
    fn full_regeneration_touches_a_falling_lower_bound_below_a_coast() {
        let (p, _) = solved_at_most_dp((1.0, 0.5), 15, 110.0, true);
        assert!(touches_lower(&p, (1.0, 0.5), 15, 9008.5..=9012.0, false), "no touch of the falling K_l at 9009–9012 m");
    }

    /// Section 7 of the (4 km/h, 1) corridor with regeneration at β of 95 km/h: a descent of
    /// 4 % into a stop, K_u held by partial regeneration, then full regeneration into the last
    /// metres, where K_u brakes harder than the regenerative limit P/v until that limit catches
    /// up in the last interval. The exit from K_u is shot so that full regeneration meets the
    /// friction stretch with ψ = 0 (closed there), and that stretch keeps the label of partial
    /// braking, which the mean force over its interval (inside the range of P/v) did not give.
    #[test]
    fn full_regeneration_into_a_stop_meets_the_friction_stretch_with_psi_zero() {
        solved_at_most_dp((4.0, 1.0), 7, 95.0, true);
    }

    /// Section 13 of the (1 km/h, 0.5) corridor at β of 110 km/h: a 24 m crawl whose last coast
    /// leaves K_u at 7300 m into the braking curve of the stop, ψ falling by 0.27 per metre. The
    /// best link from the grid point 7300 m (116 J cheaper on the grid) puts the exit on the
    /// grid, and ψ then arrives at the braking curve 0.04 below 0: the rebuild of ψ closes within
    /// its slack of half an interval, the check does not. The exit is now shot off the grid
    /// there too (`refine_exits`), and the section is `solved` 10⁻⁴ of its cost above the DP.
    #[test]
    fn a_crawl_coast_exit_placed_on_the_grid_is_shot_off_it_for_the_check() {
        solved_at_most_dp((1.0, 0.5), 13, 110.0, false);
    }

    /// Section 25 of the (4 km/h, 0.5) corridor at β of 40 km/h, without regeneration: K_l is a
    /// plateau at 81 km/h over two climbs (up to 4.3 % and 5 %) that full power cannot hold it
    /// on. Twice the corridor is left above K_l before a climb and entered again on full power
    /// where the grade eases: a coast that switches to full power at ψ = 1 (24 822 m), and
    /// partial power on K_l up to where full power leaves it (27 282 m). The arcs integrated
    /// back from those entry points never meet the builder's trajectory, which switched to full
    /// power too early (24 816 m, ψ = 0.967, arriving 54 kJ above K_l and coasting the last
    /// metres onto it) or left K_l too early (106 kJ above it): the corner links now continue
    /// the trajectory's own arc past its switch until it meets the arc from the corner, and
    /// let the arc from the corner ride K_l backward until it meets the trajectory there. The
    /// section was `approximate` 3 kJ above the DP; it is now `solved` at the DP's cost.
    #[test]
    fn full_power_into_the_lower_bound_at_the_top_of_a_climb_after_a_later_switch() {
        solved_at_most_dp((4.0, 0.5), 25, 40.0, false);
    }

    /// The same climb on the (1 km/h, 0.5) corridor at β of 36 km/h: there the builder's coast
    /// of the last metres lets the arc back from the corner (24 970 m) cross the trajectory at
    /// once, and after that link the arc runs beside the trajectory's full power but leaves the
    /// corridor (below K_l) two points after the trajectory's too early switch (24 768 m). The
    /// trajectory's switches are now tried from up to 32 points before the back arc's earliest
    /// point. `approximate` (ψ 0.046 off, 2.5 kJ above the DP) before; `solved` now.
    #[test]
    fn a_later_switch_before_the_arc_back_from_the_corner_leaves_the_corridor() {
        solved_at_most_dp((1.0, 0.5), 25, 36.0, false);
    }

    /// Section 0 of the (4 km/h, 1) corridor at β of 110 km/h, without regeneration: two coasts
    /// leave K_u inside a grid interval (956.35 m and 1206.25 m, shot on ψ by `refine_exits`)
    /// towards braking arcs of K_u. By its mean force `relabel` took each exit interval for
    /// partial power, and the rebuild of ψ started the coast at the next grid point: 0.65–0.75 m
    /// late at ψ' ≈ −0.01 per metre, ψ arrived 0.003 above 0 at the second meeting, and the
    /// section stayed `approximate` (residual −0.51 from the builder's ψ). The intervals that hold
    /// a shot exit or meeting now carry the shot's arc, and the section is `solved`.
    #[test]
    fn a_coast_shot_off_the_upper_bound_inside_an_interval_keeps_that_interval() {
        solved_at_most_dp((4.0, 1.0), 0, 110.0, false);
    }

    /// Section 19 of the (2 km/h, 1) corridor at β of 69 km/h, without regeneration: after a
    /// braking arc on K_u the bounds step up, full power reaches the new K_u at 13 130 m, and
    /// the builder coasted off it at once (its exits lie on the run-up only), ψ 1.15 on the
    /// coast. Holding K_u (partial power, K_s is above it) and coasting later is the extremal:
    /// a link that holds the anchor path from where the trajectory leaves it downward and
    /// coasts from any point of it back onto the trajectory. The section was `approximate`
    /// 15 kJ (0.12 %) above the DP; it is now `solved`, 7.5 kJ below it.
    #[test]
    fn the_upper_bound_is_held_after_a_run_up_before_the_coast_leaves_it() {
        solved_at_most_dp((2.0, 1.0), 19, 69.0, false);
    }

    /// Section 25 of the broad (2 km/h, 2) corridor at β of 94 km/h, without regeneration: a
    /// launch whose full power meets K_u (87 km/h, below K_s) inside an interval at 23 780 m,
    /// where the builder coasted off it at once; the extremal holds K_u to about 24 000 m and
    /// coasts from there, above the builder's coast for 2.9 km until both brake on K_u at
    /// 26 900 m. The hold-then-coast link now starts below the anchor path where full power
    /// reaches it within the interval, and its coast may run 5 km. The section was
    /// `approximate` (a feasibility gap on the grid: residual −1) 190 kJ (0.4 %) above the DP and
    /// 1.8 % slower; it is now `solved`, 6 kJ below it.
    #[test]
    fn a_run_up_that_meets_the_upper_bound_inside_an_interval_holds_it_before_a_long_coast() {
        solved_at_most_dp((2.0, 2.0), 25, 94.0, false);
    }

    /// Section 22 of the (2 km/h, 0.5) corridor at β of 36 km/h, without regeneration: up a
    /// 5–6 % climb into the stop, full power rides 0.5–4 kJ above the K_l plateau (partial
    /// power cannot hold it there) and coasts off its corner at 17 043 m where K_l falls, to
    /// meet K_u's braking curve at 17 106 m with ψ = 0. The stretch within the touch tolerance
    /// of K_l began at the run's first point and was taken as the run's end, so the corner was
    /// no touch and the coast had to start at ψ = 1 (ψ rises on that coast: residual −1.01).
    /// A switch further into such a stretch where K reaches the bound is now a touch (ψ may
    /// jump down there, 4.32). The section is `solved` at the DP's cost.
    #[test]
    fn full_power_just_above_the_lower_bound_coasts_off_its_corner_with_a_jump() {
        solved_at_most_dp((2.0, 0.5), 22, 36.0, false);
    }

    /// K_u of the nΣ = 2 corridors falls faster than the truck can brake where the braking
    /// curves of the statistics at µ + 2Σ ask for more than F_b,max = 100 kN on 26 t: on the
    /// (1 km/h, 2) corridor of Urban Delivery in 8 sections, by up to 50.8 kN (section 25).
    /// The PMP rode those drops, braking 2.7 kN beyond F_b,max in section 19 and 13.3 kN in
    /// section 22 at v_s = 100 km/h, and section 19 at 102 km/h was `approximate` (ψ 0.89 off
    /// where the coast after the drop met K_u again). K_u is now reached by braking at F_b,max
    /// ahead of such a drop ([`crate::pmp::braking_reach`]): every interval of the anchor path's
    /// K_u can be followed, and the sections are `solved` with no braking beyond the limit.
    #[test]
    fn the_upper_bound_is_followed_only_as_fast_as_the_truck_can_brake() {
        use crate::pmp::{self, Beta};
        let (c, force) = urban_corridor(1.0, 2.0);
        let beta = Beta::Constant(force.beta_for_speed(100.0 / 3.6));
        for (_, i0, i1) in pmp::sections(&c).into_iter().filter(|x| x.2 > x.1) {
            let path = pmp::classify_path(&c, i0, i1, &force, &beta, false);
            let worst = path.f_req_upper.iter().fold(f64::INFINITY, |a, &b| a.min(b));
            assert!(worst >= -force.f_b_max_n * (1.0 + 1e-9), "section at {} m: holding K_u needs {worst:.0} N", c.s_m[i0]);
        }
        for (sec, vs) in [(19, 102.0), (22, 100.0)] {
            let (p, _) = solved_at_most_dp((1.0, 2.0), sec, vs, false);
            assert!(p.totals.max_braking_excess_n < 1.0, "section {sec}: braking {:.0} N beyond F_b,max", p.totals.max_braking_excess_n);
        }
    }

    /// Section 6 of the (4 km/h, 1) corridor with regeneration at v_s = 110 km/h: the last 2 m
    /// into the stop ride K_u with regeneration whose mean (42.1 kN) lies within the range of
    /// its P/v limit over the interval, which `relabel` called full regeneration, a bang arc:
    /// the run of the coast and the full-regeneration arc before it then reached into the stop
    /// with ψ 0.12 below that arc's band. Along K_u it is a partial arc (ψ = γ_r), which the
    /// arc meets with a jump of ψ up (4.32). Before, the section was `approximate` (the
    /// builder's residual 0.36 stood); it is now `solved` at the DP's cost.
    #[test]
    fn regeneration_along_the_upper_bound_into_a_stop_is_a_partial_arc() {
        solved_at_most_dp((4.0, 1.0), 6, 110.0, true);
    }

    /// Section 14 of the benchmark (1 km/h, 0.5, β per subsection) with the study's 1 m steps:
    /// K_s steps up from 578 to 844 kJ at 7717 m while K_l, the full-power curve, rises to 786
    /// kJ. Full power through K_u's corner at 7704 m passes the new K_s by 3 kJ, coasts a metre
    /// and switches back to full power onto it; the two intervals of those switches have
    /// partial means, and `relabel` called them partial power, 0.7 % below the anchor (the
    /// check's −0.0069 at 7717 m). Partial power off its anchor at both ends is now the
    /// full-power arc that switches inside the interval; the section is `solved` at the DP's
    /// cost (it was at 0.5 m already).
    #[test]
    fn switches_next_to_a_step_of_k_s_are_no_partial_arc() {
        let (p, d) = solved_section_and_its_reference_at((1.0, 0.5), 14, crate::pmp::Beta::from_reference, false, 1.0);
        assert_at_most_dp(&p, &d);
    }

    /// Section 11 of the (4 km/h, 1) corridor with regeneration at v_s = 110 km/h: the truck
    /// leaves partial power on K_u near 6930 m, coasts, switches to full regeneration where ψ
    /// falls to γ_r, and meets K_u at the corner at 6973 m where its drop ends (ψ free there:
    /// the jump up onto partial regeneration, 4.32). The links put the switch on the grid at
    /// 6963 m, 0.3 m before ψ reaches γ_r (0.0029 off), and the exit shooting knew one arc only.
    /// A run of two bang arcs is now shot too: the switch where ψ meets the threshold, the exit
    /// (6929.67 m) where the second arc meets the corner. The section is `solved` (0.2 J dearer
    /// than the links' trajectory).
    #[test]
    fn a_coast_into_full_regeneration_is_shot_with_its_switch_off_the_grid() {
        solved_at_most_dp((4.0, 1.0), 11, 110.0, true);
    }

    /// Section 23 of the (2 km/h, 1) corridor at v_s = 60.75 km/h (a run of the study's sweep)
    /// in 1 m steps: full power rides K_l, the corridor's full-power curve, from the run's
    /// start to K_l's corner at 17 597 m and coasts 343 m back down onto it. The stretch on K_l
    /// began at the run's start, so the corner was no touch and the coast carried ψ of the
    /// full-power arc, 1.0026 rising to 1.033 (above the coast's band; −0.033 where it met
    /// K_l). Where the arc that rode the bound leaves it is now a touch (ψ jumps down on K_l,
    /// 4.32); the section is `solved` at the DP's cost.
    #[test]
    fn full_power_along_the_lower_bound_from_a_run_start_coasts_off_its_corner_with_a_jump() {
        solved_at_most_dp_in_1_m_steps((2.0, 1.0), 23, 60.75, false);
    }

    /// Section 13 of the (4 km/h, 1) corridor with regeneration at v_s = 110 km/h, a 24 m
    /// crawl: the coast off K_u meets K_u's drop into the stop inside an interval whose mean
    /// needs a little friction (29.3 kN against 26.9 kN of regeneration at its mean speed)
    /// before the partial regeneration the trajectory rides. The exit shooting aimed at ψ = 0
    /// (that interval's label) instead of γ_r, found no root, and the check's −0.05 stood.
    /// The interval's label counts only where the trajectory rides it; the section is `solved`.
    #[test]
    fn a_coast_meeting_k_u_before_partial_regeneration_is_shot_to_its_label() {
        solved_at_most_dp((4.0, 1.0), 13, 110.0, true);
    }

    /// Section 22 of the (2 km/h, 0.5) corridor with regeneration at v_s = 44.1 km/h (a
    /// bracketing run of the study) in 1 m steps: a plateau of K_l at 55.7 km/h down a 1 %
    /// descent ends at 15 663 m, where v_l falls faster (17.9 kN) than full regeneration can
    /// brake (6.5 kN), and 34 m later a drop of K_u to 54 km/h ends in a corner. The
    /// trajectory coasted off the plateau and switched to full regeneration into the corner;
    /// above K_sr (49.7 km/h) ψ of (4.22) only rises, so that switch (ψ through γ_r downward)
    /// is no extremal, and full regeneration arrived 0.0022 above γ_r. The extremal brakes
    /// first: full regeneration off the plateau's end (ψ jumping down there, 4.32), then the
    /// coast into the corner (ψ jumping up there). Its cost is that of the coast first to 0.1 J
    /// of 76 kJ; links within 1 J of each other are a tie that the braking-first one wins.
    #[test]
    fn full_regeneration_off_the_end_of_a_plateau_of_k_l_comes_before_the_coast_into_a_corner_of_k_u() {
        let (p, _) = solved_at_most_dp_in_1_m_steps((2.0, 0.5), 22, 44.1, true);
        let at = |s: f64| p.regime[p.s_m.iter().position(|&x| x >= s).unwrap()];
        assert_eq!(at(15670.0), crate::pmp::Regime::FullRegen, "no full regeneration just after the plateau's end");
        assert_eq!(at(15692.0), crate::pmp::Regime::Coasting, "no coast into the corner of K_u");
    }

    /// Section 22 of the (1 km/h, 1) corridor with regeneration at v_s = 77.4 km/h (a run of the
    /// study's sweep) in 1 m steps: a coast down a 3.7 % descent meets K_l at its peak (14 989
    /// m), where K_l starts to fall more slowly than regeneration alone can brake, and rides it
    /// with friction. The first interval on K_l needs 8 N of friction beyond the regenerative
    /// limit, within the labels' 25 N tolerance, so it was taken as full regeneration: a switch
    /// from the coast at γ_r, which the coast reached with ψ 0.993 (residual 0.29). Friction
    /// along K_l is now partial braking however small; ψ jumps down to 0 where the coast meets
    /// K_l (4.32). `solved`, the same trajectory, 5.1 kJ below the DP.
    #[test]
    fn a_coast_onto_the_peak_of_k_l_down_a_descent_closes_on_friction_along_it() {
        let (p, _) = solved_at_most_dp_in_1_m_steps((1.0, 1.0), 22, 77.4, true);
        let at = |s: f64| p.regime[p.s_m.iter().position(|&x| x >= s).unwrap()];
        assert_eq!(at(14985.0), crate::pmp::Regime::Coasting, "no coast onto K_l's peak");
        assert_eq!(at(14989.0), crate::pmp::Regime::PartialBraking, "no friction along K_l from its peak");
    }

    /// Section 22 of the (4 km/h, 0.5) corridor with regeneration at v_s = 44.1 km/h (a
    /// bracketing run of the study) in 1 m steps: a descent of up to 4.2 % over 240 m that full
    /// regeneration cannot hold the speed on, K_u falling to 52 km/h at its foot (15 241 m). The
    /// trajectory coasted to 51 km/h and switched to full regeneration at 15 008 m, late enough
    /// to touch that corner of K_u. Above K_sr (49.7 km/h) ψ of (4.22) rises on full
    /// regeneration, so it arrived at the corner 0.0043 above γ_r and would have had to jump
    /// down there (4.32 allows only up on K_u). No link reached the extremal: a switch to full
    /// regeneration earlier on the coast moves K everywhere after it, and an arc from a point of
    /// the trajectory rejoins it only where it crosses it. The link of full regeneration from
    /// any earlier point of that coast to the coast back from the next corner of K_u (15 260 m)
    /// finds it: the coast meets K_l's plateau at 15 002 m (ψ jumping down), full regeneration
    /// rides just above it and passes under the corner, and ψ returns to γ_r before the coast
    /// that touches K_u at 15 260 m. 200 J cheaper; `solved`.
    #[test]
    fn full_regeneration_down_a_hill_above_k_sr_starts_early_enough_to_pass_under_a_corner_of_k_u() {
        let (p, _) = solved_at_most_dp_in_1_m_steps((4.0, 0.5), 22, 44.1, true);
        let (c, _) = urban_corridor(4.0, 0.5);
        let part = c.sections(22, 22);
        let i = part.s_m.iter().position(|&x| x >= 15241.0).unwrap();
        assert!(p.v_mps[i] < part.v_hi_mps[i] * (1.0 - 1e-3), "touches the corner of K_u at 15 241 m: {} of {} m/s", p.v_mps[i], part.v_hi_mps[i]);
        let j = part.s_m.iter().position(|&x| x >= 15100.0).unwrap();
        assert_eq!(p.regime[j], crate::pmp::Regime::FullRegen, "no full regeneration on the descent at 15 100 m");
    }

    /// Section 13 of the (2 km/h, 1) corridor at v_s = 77.4 km/h (a run of the study's sweep)
    /// in 1 m steps, a 24 m crawl: full power meets K_u inside the fifth metre and the exit,
    /// shot off the grid, leaves it 0.52 m after the next grid point, so the partial arc on
    /// K_u is that grid point alone. The rebuild knew an exit inside an interval only after a
    /// partial interval, and it solved the free full-power piece from the stop before the
    /// piece after K_l's touch that fixes its end (−0.059 left at the braking arc). An exit
    /// now may follow a bang arc that met the bound, and free pieces next to a solved one go
    /// first; the section is `solved` at the DP's cost.
    #[test]
    fn a_crawl_that_holds_k_u_for_half_a_metre_is_rebuilt_from_its_exit() {
        solved_at_most_dp_in_1_m_steps((2.0, 1.0), 13, 77.4, false);
    }

    /// Section 20 of the (1 km/h, 0.5) corridor with regeneration at v_s = 69.075 km/h (a run
    /// of the study's sweep) in 1 m steps: full power along K_l from the stop (K_l is the
    /// full-power curve) for 103 m, a coast off its corner, full regeneration down onto K_l
    /// where it falls (friction on K_l, ψ = 0). The stop's point lies on K_u (both bounds are
    /// 0), so the stretch on K_l began one point after the run's start and its touch was its
    /// closest point, the first metre: the coast kept ψ of the full-power arc and switched to
    /// full regeneration at ψ 0.997 instead of γ_r (residual 0.30). A stretch that rides a
    /// bound for more than an interval now has its touch where the arc leaves it; the
    /// section is `solved` at the DP's cost, as in the study's runs at 60.75–110 km/h.
    #[test]
    fn full_power_along_the_lower_bound_from_a_stop_leaves_it_with_a_jump() {
        solved_at_most_dp_in_1_m_steps((1.0, 0.5), 20, 69.075, true);
    }

    /// Section 20 of the (6 km/h, 1) corridor with regeneration at v_s = 52.425 km/h (a run of
    /// the study's sweep) in 1 m steps: full power along a rising K_l (the full-power curve) to
    /// its peak at 13 843 m, full regeneration from there down onto K_l where it falls on a
    /// 1–3 % descent, friction along it. The switch from full power to full regeneration
    /// inside the last interval on K_l has no threshold (the two bands do not touch), so ψ has
    /// to jump down there (4.32 on K_l); the rebuild had no cut at it and flagged the switch
    /// (residual 1). It is now a cut; the section is `solved`, 3.7 kJ (0.5 % of its small
    /// cost) below the DP, which follows K_l down with friction from its peak.
    #[test]
    fn full_power_along_the_lower_bound_switches_to_full_regeneration_with_a_jump() {
        solved_at_most_dp_in_1_m_steps((6.0, 1.0), 20, 52.425, true);
    }

    /// Section 19 of the (1 km/h, 2) corridor at v_s = 110.7 km/h (the study's sweep, its last
    /// section open without regeneration) in 1 m steps: partial power along K_u up to 13 319 m,
    /// a 333 m coast down to where K_u drops at 13 652 m, braking at F_b,max into the drop.
    /// ψ of the coast from the grid's exit reaches 0 fourteen metres before the braking curve
    /// (−0.051 there), earlier exits make it worse, and an exit 0.6 m later makes the coast
    /// touch K_u at 13 360 m, where it passes 308 J under it. The extremal is that touch: the
    /// exit shot to the tangent (13 319.59 m), ψ jumping up there from 0.893 to 0.939 (4.32 on
    /// K_u), the coast closing at ψ = 0 on the braking curve. The rebuild took the stretch
    /// near K_u from the exit for the exit and flagged the meeting (residual 0.050).
    #[test]
    fn a_coast_that_touches_k_u_on_its_way_to_a_braking_curve_jumps_there() {
        solved_at_most_dp_in_1_m_steps((1.0, 2.0), 19, 110.7, false);
    }

    /// Section 16 of the narrow (1 km/h, 0.5) corridor at v_s = 110 km/h with regeneration:
    /// partial regeneration along a flat K_u at 5.56 m/s up to 10 628 m, full regeneration off
    /// it into the stop at 10 644 m, meeting K_u where it falls at 10 641 m, partial
    /// regeneration along it into the stop. ψ of full regeneration falls from γ_r = 0.7 at the
    /// exit with ψ' ∝ K^(−3/2) and left the band (−0.056) a metre before the meeting, where ψ
    /// may jump up onto K_u (an open meeting, 4.32), which `refine_exits` did not shoot. The
    /// exit is now shot to where ψ meets the band's edge at the meeting (10 628.19 m, meeting
    /// at 10 639.66 m); the section is `solved`, 4.3 kJ below the DP.
    #[test]
    fn full_regeneration_into_a_stop_leaves_k_u_where_psi_meets_its_band_at_the_meeting() {
        solved_at_most_dp((1.0, 0.5), 16, 110.0, true);
    }

    /// Section 23 of the narrow (1 km/h, 0.5) corridor at v_s = 110 km/h with regeneration, the
    /// last 40 m into its stop at 22 956 m: partial power along K_u, a coast from 22 919 m,
    /// full regeneration from where ψ meets γ_r, meeting K_u where it falls into the stop at
    /// the point where regeneration alone can follow it (before it, holding K_u needs friction).
    /// The builder's arc passes 32 J under K_u a metre before that point, which `refine_exits`
    /// took for riding the friction stretch (ψ = 0 at the meeting, which no exit closes), and
    /// its switch sat 0.3 m before ψ meets γ_r (residual 0.008). The meeting is now open unless
    /// the trajectory rides the stretch as the builder writes it, an arc that meets K_u on its
    /// first part counts as meeting too early, and the shot exit (22 919.44 m) puts the meeting
    /// within an interval of the corner: `solved`, 15 kJ below the DP. Another run in the same
    /// section, whose root was where an arc passing under K_u turns into one meeting it 6 m
    /// before the corner, is no longer taken (+115 kJ).
    #[test]
    fn full_regeneration_meets_k_u_where_regeneration_alone_can_follow_it() {
        solved_at_most_dp((1.0, 0.5), 23, 110.0, true);
    }

    /// Section 19 of the (2 km/h, 2) corridor at v_s = 94.05 km/h with regeneration (a run of
    /// the study's sweep) in 1 m steps: K_u steps up by 476 kJ at 13 104 m on a 0.9 % descent,
    /// full power from there meets it at 13 128.67 m, where holding K_u needs 0.7 of
    /// regeneration for 1.3 m until the descent eases at 13 130 m and partial power holds it.
    /// Arriving on that braking stretch needs ψ to jump down from ≥ 1 to γ_r, which 4.32
    /// excludes, and every coast off the full-power arc before it fell to K_l: the builder
    /// left a 300 m coast 1.5 MJ under K_u, with a feasibility gap, 154 kJ (0.70 %) above the
    /// DP. Full power now switches to a coast that passes at most 2·10⁻³ under K_u and meets it
    /// at 13 130 m (`coast_under_braking`): `solved`, 0.4 kJ below the DP.
    #[test]
    fn full_power_coasts_under_a_short_braking_stretch_of_k_u_onto_partial_power() {
        solved_at_most_dp_in_1_m_steps((2.0, 2.0), 19, 94.05, true);
    }

    /// Section 16 of the narrow (1 km/h, 1) corridor at v_s = 94.05 km/h with regeneration (a
    /// run of the study's sweep) in 1 m steps: K_u at 20 km/h held by partial regeneration
    /// down a 1.9 % slope, then its straight fall into the stop at 10 644 m (44.9 kJ per metre).
    /// At this β (116 kW > γ_r P_br,max) ψ falls through 0 on full regeneration, and a full
    /// regeneration off K_u that meets the fall where holding it needs friction must arrive
    /// with ψ = 0 (4.32 allows no jump down onto K_u); every such arc arrives with ψ above 0,
    /// the last one (which meets it where P/v catches up with its fall, 10 642.5 m) with 0.02.
    /// That arc is the extremal: tangent to K_u there, it rides K_u by regeneration alone, ψ
    /// jumping up onto γ_r. `refine_exits` met arcs only at the grid's points and saw the
    /// arcs 1 m earlier pass under K_u to the stop; it now finds a meeting inside a step where
    /// the arc turns against the bound and shoots the exit to the tangent (10 628.43 m). Before,
    /// the section was `approximate` (ψ 0.22 off where its arc met the friction stretch at
    /// 10 641 m), 1.8 kJ below the DP; now `solved`, 3.5 kJ below, no friction in its last
    /// metres.
    #[test]
    fn full_regeneration_into_a_stop_touches_k_u_where_regeneration_alone_can_follow_its_fall() {
        use crate::pmp::Regime;
        let (p, _) = solved_at_most_dp_in_1_m_steps((1.0, 1.0), 16, 94.05, true);
        let n = p.s_m.len();
        let last = (0..n - 1).filter(|&i| p.s_m[i] >= 10_630.0).map(|i| p.regime[i]).collect::<Vec<_>>();
        assert!(last.iter().all(|r| matches!(r, Regime::FullRegen | Regime::PartialRegen)), "regeneration alone into the stop: {last:?}");
    }

    /// Section 18 of the narrow (1 km/h, 0.5) corridor at v_s = 69.075 km/h with regeneration
    /// (a run of the study's sweep) in 1 m steps: a launch along K_l, full power off it to
    /// 10 794 m, a coast, full regeneration from where ψ meets γ_r, meeting K_u where it falls
    /// at 10 920 m. The links put the switch to the coast on the grid and the one to
    /// regeneration 1.08 m after ψ meets γ_r (ψ 0.0027 below its band at 10 911 m), and
    /// `refine_exits` shot only runs that leave a partial arc. A run that starts at a switch
    /// between two bang arcs whose bands touch is now shot from that switch, along the arc
    /// before it: full power 0.6 m longer, the open meeting where the grid's was. `solved`.
    #[test]
    fn a_coast_after_full_power_is_shot_from_its_switch() {
        solved_at_most_dp_in_1_m_steps((1.0, 0.5), 18, 69.075, true);
    }

    /// Section 22 of the (1 km/h, 2) corridor at v_s = 110.7 km/h with regeneration (a run of
    /// the study's sweep) in 1 m steps: full power off K_u at 14 784 m (ψ may jump there, so
    /// the run's start is open), a coast from 14 825 m, meeting K_u's braking arc at 14 928 m
    /// with ψ = γ_r. The grid's switch sat 0.9 m early for ψ (0.0026 off at the switch). The
    /// second arc of a run whose start is open is now shot from its switch: `solved`.
    #[test]
    fn the_second_arc_of_a_run_with_an_open_start_is_shot_from_its_switch() {
        solved_at_most_dp_in_1_m_steps((1.0, 2.0), 22, 110.7, true);
    }

    /// Section 0 of the (2 km/h, 0.5) corridor at v_s = 52.425 km/h with regeneration (a run of
    /// the study's sweep): partial power holds K_l at 66 km/h down a 0.8 % slope to 352 m, where
    /// both bounds start to fall to 61–65 km/h; the truck must be at or below K_u's corner
    /// (65 km/h, 421 m). Above K_sr (v_s γ_r^(−1/3) = 59 km/h) ψ' > 0 at ψ = γ_r on a coast
    /// ((4.22): c_a (γ_r − (v_s/v)³) > 0), so ψ only rises through γ_r and braking cannot follow
    /// a coast off the bounds: the extremal leaves K_l at the plateau's end with ψ jumping down
    /// (4.32, h_K = +1) into full regeneration for 5 m, then coasts (ψ crossing γ_r upward) to
    /// K_u's corner, where ψ jumps up. The links had coasted first and braked late, from
    /// 415 m, and ψ of the coast sat 0.003 below γ_r (`approximate`); slower earlier is also
    /// cheaper there (85 J below the DP on 340–430 m, 2.0 kJ over the section, against 1.9 kJ
    /// before). A corner's two-arc link now also tries every free arc off K_l where t rides K_l.
    #[test]
    fn full_regeneration_leaves_the_end_of_a_lower_plateau_before_a_coast_to_a_corner_of_k_u() {
        let (p, _) = solved_at_most_dp((2.0, 0.5), 0, 52.425, true);
        let (c, _) = urban_corridor(2.0, 0.5);
        let part = c.sections(0, 0);
        let at = |s: f64| part.s_m.iter().position(|&x| x >= s).unwrap();
        assert!((at(352.0)..at(356.0)).all(|i| p.regime[i] == crate::pmp::Regime::FullRegen), "full regeneration off K_l at 352 m: {:?}", &p.regime[at(350.0)..at(360.0)]);
        assert!((at(362.0)..at(418.0)).all(|i| p.regime[i] == crate::pmp::Regime::Coasting), "a coast to K_u's corner: {:?}", &p.regime[at(362.0)..at(418.0)]);
    }

    /// Section 24 of the (2 km/h, 0.5) corridor at v_s = 52.425 km/h with regeneration (a run of
    /// the study's sweep): a launch, a coast that grazes K_l at 23 010 m (ψ jumps down there,
    /// 4.32) and runs down a 3–4 % slope onto K_u = 28 km/h at 23 071 m, where full regeneration
    /// along the regeneration envelope starts. Below K_sr ψ falls along the coast, and the coast
    /// must arrive with ψ = γ_r: at a touch of K_u ψ may only jump up, and full regeneration
    /// after it needs ψ ≤ γ_r. The rebuild of ψ took the coast between the two touches alone and
    /// started it at the first value inside its band (ψ 0.705 at K_u, 0.0045 above γ_r,
    /// `approximate`); a free piece now also keeps the band of the free piece after it in reach
    /// through the jump that the touch between them allows.
    #[test]
    fn a_coast_that_touches_k_u_where_full_regeneration_starts_arrives_at_gamma_r() {
        solved_at_most_dp((2.0, 0.5), 24, 52.425, true);
    }

    /// Section 25 of the (4 km/h, 1) corridor — the headline corridor — with regeneration at
    /// v_s = 60.75 km/h (a bracketing run of the study) in 1 m steps: K_l falls at 1.3 kN from
    /// 62 km/h where its partial-power stretch ends (25 110 m), ahead of a kilometre of
    /// descents of up to 4.4 %; K_sr (4.29b) is 68.4 km/h, and full regeneration (5.3 kN there)
    /// cannot hold it before the grade eases at 25 355 m. The trajectory rode K_l on by partial
    /// regeneration to 25 154 m, below K_sr, where 4.29c gives its multiplier the wrong sign
    /// (ψ 0.006 off at the entry into K_sr). A coast straight off K_l reaches K_sr on the steep
    /// stretch, where holding it would need friction (2.7 kJ dearer). The extremal coasts off
    /// K_l at the end of partial power (ψ jumping down), switches to full regeneration at γ_r
    /// while K is below K_sr (ψ falling), rises over K_sr while the grade is too steep for
    /// regeneration and enters the singular arc where it eases. The links now try full
    /// regeneration from every point of a coast off such a ride, over K_sr and back onto it;
    /// `solved`, 1.2 kJ cheaper.
    #[test]
    fn a_coast_off_k_l_below_k_sr_regenerates_over_a_steep_stretch_into_the_singular_arc() {
        let (p, _) = solved_at_most_dp_in_1_m_steps((4.0, 1.0), 25, 60.75, true);
        let (c, force) = urban_corridor(4.0, 1.0);
        let part = c.sections(25, 25);
        let at = |s: f64| part.s_m.iter().position(|&x| x >= s).unwrap();
        let i = at(25140.0);
        assert!(p.v_mps[i] > part.v_lo_mps[i] * (1.0 + 1e-3), "rides K_l below K_sr at 25 140 m");
        let v_sr = 60.75 / 3.6 * force.gamma_r.powf(-1.0 / 3.0);
        let j = at(25380.0);
        assert_eq!(p.regime[j], crate::pmp::Regime::PartialRegen, "no singular arc at 25 380 m");
        assert!((p.v_mps[j] / v_sr - 1.0).abs() < 1e-3, "{} m/s at 25 380 m, K_sr at {v_sr} m/s", p.v_mps[j]);
    }

    /// Section 25 of the (6 km/h, 1) corridor with regeneration at v_s = 60.75 km/h (a
    /// bracketing run of the study) in 1 m steps: the same descents as the (4, 1) corridor's
    /// (a_coast_off_k_l_below_k_sr_regenerates_over_a_steep_stretch_into_the_singular_arc),
    /// after which the coast from K_sr over the last kilometre arrived at K_u's fall into a
    /// 52 km/h plateau with ψ 0.712, where partial regeneration along K_u needs γ_r and 4.32
    /// allows ψ only to jump up. Holding K_sr longer and coasting later brings ψ to that
    /// meeting at γ_r: the links now hold K_sr on from where the trajectory leaves it upward
    /// and coast from any point of the hold back onto it. `solved`, 0.9 kJ cheaper.
    #[test]
    fn the_singular_arc_k_sr_is_held_long_enough_to_meet_a_falling_k_u_at_gamma_r() {
        solved_at_most_dp_in_1_m_steps((6.0, 1.0), 25, 60.75, true);
    }

    /// Section 14 of the (4 km/h, 2) corridor at v_s = 44.1 km/h with regeneration (a run of
    /// the study's sweep, not a bracketing one) in 1 m steps stays `approximate`: the links
    /// leave ψ 0.92 off, the whole section's rebuild 0.0023 off at 8367 m. An open section
    /// keeps the whole section's rebuild where it violates the conditions less, so the reported
    /// residual is within the change tolerance (0.02) of the necessary-condition check. (This
    /// test ran on section 22 of the (4 km/h, 0.5) corridor at 44.1 km/h until session 19 and
    /// on section 3 of the (2 km/h, 1) corridor at 77.4 km/h until session 16; both close now.)
    #[test]
    fn an_open_section_reports_the_rebuild_that_meets_the_conditions_best() {
        let (at_s_m, residual) = open_section_with_regen((4.0, 2.0), 14, 44.1, 1.0);
        assert!(residual.abs() < 0.02, "ψ {residual} off at {at_s_m} m");
    }

    /// Section 3 of the (2 km/h, 1) corridor at v_s = 77.4 km/h with regeneration (a run of the
    /// study's sweep) in 1 m steps: partial power on K_u at 19 km/h up a 1.8 % climb, a coast
    /// off it at 3191 m, full regeneration where ψ reaches γ_r, and K_u's fall into the stop at
    /// 3216 m met where regeneration alone can follow it (3214 m). The grid's switch into full
    /// regeneration sat 0.2 m from where ψ meets γ_r (0.004 off). Shooting the exit along K_u,
    /// the meeting jumps across the bracket from two points late (the arc runs under K_u into
    /// the last metre) onto the grid's point exactly: the end of the bracket that meets there is
    /// the root, where the shot took the bracket's middle and gave up. `solved`, 4.5 kJ below
    /// the DP.
    #[test]
    fn a_meeting_that_jumps_onto_the_grids_point_closes_the_stop_approach() {
        solved_at_most_dp_in_1_m_steps((2.0, 1.0), 3, 77.4, true);
    }

    /// Section 15 of the (1 km/h, 2) corridor at v_s = 102.375 km/h with regeneration in the
    /// default steps: the builder calls it `solved` and its ψ fails the check by 0.0066; the
    /// whole section's rebuild is 0.0038 off at 9060 m. An open section reports the ψ that
    /// meets the conditions better whoever wrote it, a builder's `solved` as much as a link's.
    /// (Until session 17 this test ran on section 9 of the same corridor, 0.17 at the launch
    /// against 0.003 at the stop; that section closes now,
    /// `a_coast_into_full_regeneration_touches_k_u_where_regeneration_alone_can_follow_its_fall`.)
    #[test]
    fn a_builders_solved_that_fails_the_check_reports_the_better_rebuild() {
        let (at_s_m, residual) = open_section_with_regen((1.0, 2.0), 15, 102.375, crate::pmp::default_h_max());
        assert!(residual.abs() < 0.005, "ψ {residual} off at {at_s_m} m");
    }

    /// Section 9 of the (1 km/h, 2) corridor at v_s = 102.375 km/h with regeneration (a run of
    /// the study's sweep) in 1 m steps, a 72 m crawl at 12 km/h: partial power on K_u up a
    /// 2.5 % climb, a coast off it, full regeneration where ψ reaches γ_r, and K_u's straight
    /// fall into the stop at 5928 m (44.4 kJ per metre). Uphill, full regeneration falls
    /// faster than K_u from 5925.8 m on; an arc that meets K_u before that point arrives where
    /// holding it needs friction (ψ = 0, no jump down onto it by 4.32), one that meets it
    /// later passes under it to the stop. The extremal touches K_u there and rides it by
    /// regeneration alone, ψ jumping up from 0.53 onto γ_r. `refine_exits` shot the run to
    /// meet the grid's point 5926 m (ψ 0.0028 above γ_r where full regeneration starts); it
    /// now also shoots the exit (5923.22 m) to that tangent, found inside a step where the arc
    /// turns against the bound, and keeps the cheaper shot that closes. `solved`; before,
    /// `approximate`.
    #[test]
    fn a_coast_into_full_regeneration_touches_k_u_where_regeneration_alone_can_follow_its_fall() {
        solved_at_most_dp_in_1_m_steps((1.0, 2.0), 9, 102.375, true);
    }

    /// The same crawl at v_s = 110.7 km/h (a run of the study's sweep), in 1 m steps: the
    /// builder's coast off K_u switches to full regeneration 1.5 m on, inside a metre whose mean
    /// force is partial regeneration, 2–3 % under K_u; `relabel` called that metre a
    /// partial arc off the bounds, which (4.29) has only on K_u or at K_sr, and the rebuild
    /// jumped ψ from 1 to γ_r there (0.3 off; the status reported the builder's 0.21 at the
    /// launch). Such a metre now carries the coast before the switch, which the rebuild splits
    /// inside it: `solved`.
    #[test]
    fn partial_regeneration_off_the_bounds_is_a_switch_between_a_coast_and_full_regeneration() {
        solved_at_most_dp_in_1_m_steps((1.0, 2.0), 9, 110.7, true);
    }

    /// Section 13 of the (2 km/h, 2) corridor at v_s = 60.75 km/h with regeneration in 1 m
    /// steps, a 24 m crawl with the same fall of K_u into its stop: the shot coast switches to
    /// full regeneration 0.01 m past 7305 m and touches K_u at 7306.26 m. The metre of the
    /// switch, by its mean force full regeneration, began the second arc at the grid point with
    /// ψ 0.0021 above γ_r; it now carries the coast, split at the switch: `solved`, its cost
    /// 0.0099 % above the DP's (tens of joules on the crawl; the bound below is the test's
    /// sanity limit, not the measurement).
    #[test]
    fn the_metre_of_a_shot_switch_carries_the_arc_before_it() {
        let (p, d) = solved_in_1_m_steps((2.0, 2.0), 13, 60.75, true);
        let rel = p.totals.cost_j / d.totals.cost_j - 1.0;
        assert!(rel.abs() < 1e-3, "PMP cost {:+.4} % against the DP's", 100.0 * rel);
    }

    /// Section 25 of the broad (6 km/h, 1) corridor at v_s = 60.75 km/h with regeneration (a
    /// run of the study's sweep), 23 136–27 816 m: K_l falls from 63 to 37 km/h over 2 km of
    /// 1–4 % descents while K_u stays at 91 km/h. The DP leaves K_l at 24 990 m and coasts
    /// 1.95 km, up to 80 km/h, onto K_u where it falls to a 52 km/h plateau. Links reached
    /// only 800 m, so the linking held the singular arc K_sr of (4.29b) (68.4 km/h, ψ = γ_r)
    /// down the descents, regenerating, and came back to K_s with a jump of ψ off the bounds:
    /// 187 kJ (0.82 %) above the DP, trip time +1.7 %. Wide linking now lets a coast run up to
    /// 5 km: 3.3 kJ below the DP. (The section stays `approximate`: the coast touches K_sr for
    /// 11 m and meets K_u 7 m before the plateau with ψ 0.012 above γ_r.)
    #[test]
    fn a_long_coast_off_k_l_over_the_descents_beats_holding_the_singular_regeneration_arc() {
        let (_, _, _, p, d) = section_and_its_reference_at((6.0, 1.0), 25, |_, force| crate::pmp::Beta::Constant(force.beta_for_speed(60.75 / 3.6)), true, 1.0);
        assert!(p.totals.max_traction_excess_n < 1.0, "K jumps: traction excess {} N", p.totals.max_traction_excess_n);
        assert_at_most_dp(&p, &d);
    }

    /// Section 3 of the (4 km/h, 1) corridor with β per subsection: the builder held K_s of the
    /// old β up to the subsection boundary at 2040 m and jumped to the new K_s in one metre
    /// (201 kN of traction against 24.5 kN), and called the section `solved`. A section whose K
    /// is not feasible is no longer trusted: the links replace the jump with full power ahead
    /// of the step (measured: no excess, cost 0.009 % below the DP's).
    #[test]
    fn a_step_of_beta_is_never_taken_as_a_jump_of_k() {
        use crate::energy_dp::{self, EnergyDpSettings};
        use crate::pmp::{self, Beta, PmpSettings};
        let (c, force) = urban_corridor(4.0, 1.0);
        let part = c.sections(3, 3);
        let beta = Beta::from_reference(&part, &force);
        let p = pmp::solve(&part, &force, &PmpSettings::new(beta.clone(), false)).unwrap();
        assert!(p.totals.max_traction_excess_n < 1.0, "K jumps: traction excess {} N ({:?})", p.totals.max_traction_excess_n, p.sections[0].status);
        let d = energy_dp::solve(&part, &force, &EnergyDpSettings::new(beta, false)).unwrap();
        let rel = p.totals.cost_j / d.totals.cost_j - 1.0;
        assert!(rel < 1e-3, "PMP cost {:+.4} % above the DP's", 100.0 * rel);
    }

    /// A full-power arc that enters K_l above K_s (where (4.22) gives ψ' > 0 at ψ = 1) ends with a
    /// negative jump of ψ at the entry (4.32), so ψ ≥ 1 all along it: sections 3, 5 and 8 of the
    /// (4 km/h, 1) corridor at v_s = 40 km/h had ψ down to 0.9985 on full power before.
    #[test]
    fn full_power_arcs_entering_the_lower_bound_keep_psi_above_one() {
        use crate::pmp::{self, Beta, PmpSettings, SectionStatus};
        let (c, force) = urban_corridor(4.0, 1.0);
        for sec in [3, 5, 8] {
            let part = c.sections(sec, sec);
            let p = pmp::solve(&part, &force, &PmpSettings::new(Beta::Constant(force.beta_for_speed(40.0 / 3.6)), false)).unwrap();
            assert_eq!(p.sections[0].status, SectionStatus::Solved, "section {sec}");
            crate::pmp::tests::check_necessary_conditions(&part, &force, &Beta::Constant(force.beta_for_speed(40.0 / 3.6)), &p, false);
            // (stricter than the check's band tolerance: these arcs had ψ 1.5·10⁻³ below 1)
            for (i, (&r, &psi)) in p.regime.iter().zip(&p.psi).enumerate().take(part.len() - 1) {
                assert!(r != crate::pmp::Regime::FullPower || psi >= 1.0 - 1e-9, "section {sec}: ψ = {psi} on full power at {}", part.s_m[i]);
            }
        }
    }

    /// The necessary conditions on every section of the (4 km/h, 1) corridor, solved one by one
    /// at v_s = 35 and 40 km/h: every section must be `solved` (since session 6) and pass
    /// [`tests::check_necessary_conditions`]. Measured: 26 of 26 solved at both, all pass. ~30 s in debug (52 solves); run with `--ignored`. Before ψ
    /// was rebuilt over whole sections (`pmp::regen::close_psi`) 18–19 were solved and 1 of 37
    /// failed the check: a steep change of ψ 2 m before a stop that the check took for a jump
    /// (it now also accepts a step that (4.22) itself gives over the interval).
    #[test]
    #[ignore = "slow in debug (52 solves, ~30 s); run with --ignored"]
    fn necessary_conditions_hold_on_every_solved_urban_delivery_section() {
        use crate::pmp::{self, Beta, PmpSettings, SectionStatus};
        let (c, force) = urban_corridor(4.0, 1.0);
        let mut failed = Vec::new();
        for vs in [35.0, 40.0] {
            let mut solved = 0;
            for sec in 0..26u32 {
                let part = c.sections(sec, sec);
                let p = pmp::solve(&part, &force, &PmpSettings::new(Beta::Constant(force.beta_for_speed(vs / 3.6)), false)).unwrap();
                if p.sections[0].status == SectionStatus::Solved {
                    solved += 1;
                    let r = std::panic::catch_unwind(|| crate::pmp::tests::check_necessary_conditions(&part, &force, &Beta::Constant(force.beta_for_speed(vs / 3.6)), &p, false));
                    if r.is_err() {
                        failed.push((vs, sec));
                    }
                }
            }
            println!("v_s = {vs} km/h: {solved} of 26 sections solved");
            assert!(solved == 26, "v_s = {vs} km/h: {solved} of 26 solved");
        }
        assert!(failed.is_empty(), "necessary conditions fail on (v_s, section) {failed:?}");
    }

    /// The necessary conditions on every `solved` section of the (4 km/h, 1) corridor with
    /// regeneration at v_s = 35 km/h, solved one by one: ψ rebuilt by `pmp::regen` after its
    /// links — labels on partial arcs, bands on bang arcs, jumps only on a bound with the sign
    /// of 4.32. ~40 s in release (26 regenerative solves); run with `--ignored`. Measured:
    /// 26 of 26 sections `solved`, all pass (10 solved and 1 failing in session 4, 22 at the
    /// end of session 5, 25 in session 6: section 22's coast up to K_u, whose ψ sat 0.007 below
    /// γ_r, now touches K_u where holding it stops needing braking — a corner link).
    #[test]
    #[ignore = "slow (26 regenerative solves, ~80 s release); run with --ignored"]
    fn necessary_conditions_hold_on_every_solved_urban_delivery_section_with_regen() {
        use crate::pmp::{self, Beta, PmpSettings, SectionStatus};
        let (c, force) = urban_corridor(4.0, 1.0);
        let mut failed = Vec::new();
        let mut solved = 0;
        for sec in 0..26u32 {
            let part = c.sections(sec, sec);
            let p = pmp::solve(&part, &force, &PmpSettings::new(Beta::Constant(force.beta_for_speed(35.0 / 3.6)), true)).unwrap();
            if p.sections[0].status == SectionStatus::Solved {
                solved += 1;
                let r = std::panic::catch_unwind(|| crate::pmp::tests::check_necessary_conditions(&part, &force, &Beta::Constant(force.beta_for_speed(35.0 / 3.6)), &p, true));
                if r.is_err() {
                    failed.push(sec);
                }
            }
        }
        println!("{solved} of 26 sections solved with regeneration; conditions fail on {failed:?}");
        assert_eq!(solved, 26, "{solved} solved");
        assert!(failed.is_empty(), "necessary conditions fail on sections {failed:?}");
    }

    /// Regeneration on real sections 4–7 of the (4 km/h, 1) corridor (a 1.7 km stretch with
    /// downhills of 2–5 %) at v_s = 35 km/h: regeneration lowers the PMP's net energy against
    /// its own no-regen run, regenerates energy, and the PMP does not undercut the direct
    /// reference's cost by more than the energy tolerance of the comparison.
    #[test]
    fn pmp_with_regen_is_consistent_on_urban_delivery_sections_4_to_7() {
        use crate::energy_dp::{self, EnergyDpSettings};
        use crate::pmp::{self, Beta, PmpSettings};
        let (c, force) = urban_corridor(4.0, 1.0);
        let part = c.sections(4, 7);
        let beta = Beta::Constant(force.beta_for_speed(35.0 / 3.6));
        let with = pmp::solve(&part, &force, &PmpSettings::new(beta.clone(), true)).unwrap();
        let without = pmp::solve(&part, &force, &PmpSettings::new(beta.clone(), false)).unwrap();
        let d = energy_dp::solve(&part, &force, &EnergyDpSettings::new(beta, true)).unwrap();
        assert!(with.totals.energy_regen_j > 0.0);
        assert!(with.totals.energy_net_j < without.totals.energy_net_j, "regen {} vs no regen {}", with.totals.energy_net_j, without.totals.energy_net_j);
        // the linked PMP trajectory is measured 0.05 % below the DP's cost here (the DP switches
        // control only at grid points and interpolates its value function; a finer speed grid
        // does not close it): far below, it would be leaving the corridor or the force limits
        assert!(with.totals.cost_j >= d.totals.cost_j * (1.0 - 5e-3), "PMP cost {} below the DP optimum {}", with.totals.cost_j, d.totals.cost_j);
        assert!(with.totals.max_traction_excess_n < 1.0, "K jumps (traction excess {} N)", with.totals.max_traction_excess_n);
    }

    /// Section 7 of the (4 km/h, 1) corridor with regeneration at v_s = 35 km/h: a 4–5 %
    /// descent into a stop where K_u first drops steeply (friction, ψ = 0) and then flattens
    /// at 19 km/h (partial regeneration, ψ = γ_r). The extremal leaves K_l with a negative jump
    /// of ψ (4.32), coasts, brakes with full regeneration below K_u and enters K_u at the corner
    /// where the drop ends, ψ jumping up to γ_r there (4.32, h_K = −1). Before, the link only
    /// knew the friction label of the drop and arrived with ψ 0.27 too high (PMP cost +540 kJ
    /// above the DP; +123 kJ after). The last 30 m, where the builder rode K_u into the final
    /// friction drop, are now linked by `pmp::regen`: K_u is left downward with ψ continuous at
    /// γ_r and full regeneration runs into the stop (the DP's path). The section is `solved`
    /// and satisfies the necessary conditions.
    #[test]
    fn regen_link_enters_the_upper_bound_at_the_corner_below_a_drop() {
        use crate::pmp::{self, Beta, PmpSettings, Regime, SectionStatus};
        let (c, force) = urban_corridor(4.0, 1.0);
        let part = c.sections(7, 7);
        let p = pmp::solve(&part, &force, &PmpSettings::new(Beta::Constant(force.beta_for_speed(35.0 / 3.6)), true)).unwrap();
        assert_eq!(p.sections[0].status, SectionStatus::Solved);
        crate::pmp::tests::check_necessary_conditions(&part, &force, &Beta::Constant(force.beta_for_speed(35.0 / 3.6)), &p, true);
        // full regeneration below K_u, then a positive jump of ψ onto a partial-regeneration arc
        let entry = (1..part.len()).find(|&i| p.regime[i - 1] == Regime::FullRegen && p.regime[i] == Regime::PartialRegen).expect("full regen → partial regen");
        assert!(p.psi[entry] - p.psi[entry - 1] > 0.02, "ψ {} → {} at {}", p.psi[entry - 1], p.psi[entry], part.s_m[entry]);
        assert!((p.k_j[entry] - force.kinetic_energy(part.v_hi_mps[entry])).abs() < 1.0, "on K_u at the entry");
    }

    /// Section 0 of the (4 km/h, 1) corridor with regeneration at v_s = 35 km/h: after a
    /// partial-regeneration arc of K_u (23 km/h, 2 % down) the bound needs traction from
    /// 1470 m and drops into the stop at 1489 m. The DP leaves K_u there, coasts 7 m and brakes
    /// at the 100 kW limit into the stop. The extremal: ψ jumps up from γ_r only slightly at
    /// the exit (4.32, h_K = −1), the coast falls into full regeneration and stays below K_u
    /// into the last interval before the stop, where K(end) = 0 is fixed and ψ(end) free.
    /// Before, the path carried ψ = 1 along K_u and the coast met the friction drop with
    /// ψ = 0.99 (approximate, PMP +2.94 % net energy, +139.1 kJ in cost above the DP). The
    /// builder's extremal is now `solved` here, but the linking of `pmp::regen` finds a link
    /// 0.03 % cheaper at 1311 m whose ψ does not close, so the section reports `approximate`.
    #[test]
    fn regen_leaves_the_upper_bound_into_full_regeneration_before_a_stop() {
        use crate::energy_dp::{self, EnergyDpSettings};
        use crate::pmp::{self, Beta, PmpSettings, Regime};
        let (c, force) = urban_corridor(4.0, 1.0);
        let part = c.sections(0, 0);
        let beta = Beta::Constant(force.beta_for_speed(35.0 / 3.6));
        let p = pmp::solve(&part, &force, &PmpSettings::new(beta.clone(), true)).unwrap();
        let from = part.s_m.iter().position(|&s| s >= 1480.0).unwrap();
        let to = part.s_m.iter().position(|&s| s >= 1496.0).unwrap();
        assert!((from..to).all(|i| p.regime[i] == Regime::FullRegen), "full regeneration into the stop: {:?}", &p.regime[from..to]);
        let d = energy_dp::solve(&part, &force, &EnergyDpSettings::new(beta, true)).unwrap();
        let (de, dt) = p.rel_diff(&d);
        assert!(de.abs() < 5e-3 && dt.abs() < 2e-3, "PMP vs DP: energy {de:+e}, time {dt:+e}");
    }

    /// The target of the issue with regeneration on the same sections: energy within 0.5 %,
    /// trip time within 0.2 %. Measured (release): PMP 1.6939 MJ net vs DP 1.6946 MJ (−0.045 %),
    /// 234.4 vs 234.5 s (−0.064 %). Before the friction arcs moved to K_l (`pmp::regen`) the
    /// PMP rode K_u with partial regeneration and braked by friction where the bound drops:
    /// 2.4926 MJ, +47.1 %.
    #[test]
    fn pmp_matches_energy_dp_with_regen_on_urban_delivery_sections_4_to_7() {
        use crate::energy_dp::{self, EnergyDpSettings};
        use crate::pmp::{self, Beta, PmpSettings};
        let (c, force) = urban_corridor(4.0, 1.0);
        let part = c.sections(4, 7);
        let beta = Beta::Constant(force.beta_for_speed(35.0 / 3.6));
        let p = pmp::solve(&part, &force, &PmpSettings::new(beta.clone(), true)).unwrap();
        let d = energy_dp::solve(&part, &force, &EnergyDpSettings::new(beta, true)).unwrap();
        let (de, dt) = p.rel_diff(&d);
        assert!(de.abs() < 0.005, "energy {:+.3} % ({} vs {} J)", 100.0 * de, p.totals.energy_net_j, d.totals.energy_net_j);
        assert!(dt.abs() < 0.002, "trip time {:+.3} %", 100.0 * dt);
    }

    /// Debug harness: PMP against the DP per section on Urban Delivery (env CYCLE = another
    /// VECTO cycle's name, CAP=1: v_lo capped at the reachable speed, DV, NS, VS km/h, REGEN,
    /// BENCH, FIRST/LAST sections, DPDV,
    /// DUMP=file.csv, PMP_TRACE, STEEP=1: only list the intervals where holding K_u needs more
    /// braking than F_b,max):
    /// `cargo test -p corridor-optimizer --lib urban::debug_sections -- --ignored --nocapture`.
    #[test]
    #[ignore = "debug harness"]
    fn debug_sections() {
        use crate::energy_dp::{self, EnergyDpSettings};
        use crate::pmp::{self, Beta, PmpSettings};
        let dv: f64 = std::env::var("DV").ok().and_then(|x| x.parse().ok()).unwrap_or(4.0);
        let ns: f64 = std::env::var("NS").ok().and_then(|x| x.parse().ok()).unwrap_or(1.0);
        let vs: f64 = std::env::var("VS").ok().and_then(|x| x.parse().ok()).unwrap_or(35.0);
        let regen = std::env::var("REGEN").is_ok();
        let name = std::env::var("CYCLE").unwrap_or_else(|_| "UrbanDelivery".into());
        let (mut c, force) = cycle_corridor(&name, dv, ns);
        if std::env::var("CAP").is_ok() {
            // CAP=1: v_lo capped at the fastest reachable speed (as `corridor optimize pmp`)
            for i in crate::corridor::cap_lower_bound_to_reach(&mut c, &force) {
                println!("CAP {:.0}-{:.0} m: {}", i.s_from_m, i.s_to_m, i.detail);
            }
        }
        let c = match (std::env::var("FIRST").ok().and_then(|x| x.parse().ok()), std::env::var("LAST").ok().and_then(|x| x.parse().ok())) {
            (Some(a), Some(b)) => c.sections(a, b),
            _ => c,
        };
        let beta = if std::env::var("BENCH").is_ok() { Beta::from_reference(&c, &force) } else { Beta::Constant(force.beta_for_speed(vs / 3.6)) };
        if std::env::var("STEEP").is_ok() {
            // STEEP=1: intervals where holding K_u needs more braking than F_b,max
            for (id, i0, i1) in pmp::sections(&c) {
                if i1 <= i0 { continue; }
                let path = pmp::classify_path(&c, i0, i1, &force, &beta, regen);
                let steep: Vec<(f64, f64)> = path.f_req_upper.iter().enumerate().filter(|(_, f)| **f < -force.f_b_max_n).map(|(w, &f)| (c.s_m[i0 + w], -f - force.f_b_max_n)).collect();
                if !steep.is_empty() {
                    println!("STEEP sec {id}: {} intervals, worst {:.0} N beyond, at {:?}", steep.len(), steep.iter().map(|x| x.1).fold(0.0, f64::max), steep.iter().map(|x| x.0).collect::<Vec<_>>());
                }
            }
            return;
        }
        let t0 = std::time::Instant::now();
        let mut st = PmpSettings::new(beta.clone(), regen);
        if let Some(h) = std::env::var("HMAX").ok().and_then(|x| x.parse().ok()) {
            st.h_max_m = h;
        }
        let p = pmp::solve(&c, &force, &st).unwrap();
        let tp = t0.elapsed().as_secs_f64();
        let cache = format!("/tmp/pmp-dpcache-{name}-{dv}-{ns}-{vs}-{regen}-{}-{}-{:?}-{:?}-{}.txt", std::env::var("CAP").is_ok(), std::env::var("BENCH").is_ok(), std::env::var("FIRST").ok(), std::env::var("LAST").ok(), std::env::var("DPDV").unwrap_or_default());
        let dpdv: f64 = std::env::var("DPDV").ok().and_then(|x| x.parse().ok()).unwrap_or(0.01);
        // DPCACHE=1 keeps the DP's K(s) in /tmp between runs of this harness
        let use_cache = std::env::var("DPCACHE").is_ok();
        let d = match std::fs::read_to_string(&cache).ok().filter(|_| use_cache).ok_or(()) {
            Ok(text) => {
                let k: Vec<f64> = text.lines().map(|l| l.parse().unwrap()).collect();
                let mut secs = Vec::new();
                for (id, i0, i1) in pmp::sections(&c) {
                    if i1 > i0 {
                        let (totals, _) = pmp::evaluate(&c, i0..i1 + 1, &k[i0..=i1], &force, &beta, regen);
                        secs.push(pmp::SectionResult { section: id, s_start_m: c.s_m[i0], s_end_m: c.s_m[i1], status: pmp::SectionStatus::Solved, links: 0, totals });
                    }
                }
                let n = c.len();
                pmp::assemble(&c, &force, &beta, regen, k, vec![f64::NAN; n], vec![pmp::Regime::Coasting; n], secs, 0.0)
            }
            Err(_) => {
                let d = energy_dp::solve(&c, &force, &EnergyDpSettings { dv_mps: dpdv, ..EnergyDpSettings::new(beta.clone(), regen) }).unwrap();
                if use_cache {
                    std::fs::write(&cache, d.k_j.iter().map(|x| format!("{x:e}\n")).collect::<String>()).unwrap();
                }
                d
            }
        };
        let td = t0.elapsed().as_secs_f64() - tp;
        for (a, b) in p.sections.iter().zip(&d.sections) {
            let de = 100.0 * (a.totals.energy_net_j - b.totals.energy_net_j) / b.totals.energy_net_j;
            let dt = 100.0 * (a.totals.trip_time_s - b.totals.trip_time_s) / b.totals.trip_time_s;
            let dc = 100.0 * (a.totals.cost_j - b.totals.cost_j) / b.totals.cost_j;
            println!("sec {:3} [{:7.0},{:7.0}] exc {:.0}/{:.0} {:?} links {} dE {de:+.3} % dT {dt:+.3} % dCost {dc:+.4} % ({:+.1} kJ)", a.section, a.s_start_m, a.s_end_m, a.totals.max_traction_excess_n, a.totals.max_braking_excess_n, a.status, a.links, (a.totals.cost_j - b.totals.cost_j) / 1e3);
        }
        for i in 0..c.len() - 1 {
            let kbar = 0.5 * (p.k_j[i] + p.k_j[i + 1]);
            if p.f_t_n[i] > force.max_tractive_force(kbar) + 1.0 {
                println!("excess at {} : {} > {} ({:?}) v {} -> {}", c.s_m[i], p.f_t_n[i], force.max_tractive_force(kbar), p.regime[i], p.v_mps[i], p.v_mps[i + 1]);
            }
        }
        if let Ok(segs) = std::env::var("SEGS") {
            // SEGS=a-b,c-d: cost of both over those stretches (m)
            for seg in segs.split(',') {
                let (a, b) = seg.split_once('-').unwrap();
                let (a, b): (f64, f64) = (a.parse().unwrap(), b.parse().unwrap());
                let i0 = c.s_m.iter().position(|&x| x >= a).unwrap();
                let i1 = c.s_m.iter().position(|&x| x >= b).unwrap();
                let (tp, _) = pmp::evaluate(&c, i0..i1 + 1, &p.k_j[i0..=i1], &force, &beta, regen);
                let (tq, _) = pmp::evaluate(&c, i0..i1 + 1, &d.k_j[i0..=i1], &force, &beta, regen);
                println!("SEG {a}-{b}: pmp {:.1} J dp {:.1} J diff {:+.1} J (K at ends pmp {:.0} {:.0} dp {:.0} {:.0})", tp.cost_j, tq.cost_j, tp.cost_j - tq.cost_j, p.k_j[i0], p.k_j[i1], d.k_j[i0], d.k_j[i1]);
            }
        }
        if std::env::var("CHECK").is_ok() {
            // CHECK=1: the tests' independent necessary conditions on every solved section
            // (each solved again alone)
            for a in p.sections.iter().filter(|a| a.status == pmp::SectionStatus::Solved) {
                let part = c.sections(a.section, a.section);
                let q = pmp::solve(&part, &force, &st).unwrap();
                let r = std::panic::catch_unwind(|| crate::pmp::tests::check_necessary_conditions(&part, &force, &beta, &q, regen));
                println!("CHECK sec {} {}", a.section, if r.is_ok() { "ok" } else { "FAILS" });
            }
        }
        let (de, dt) = p.rel_diff(&d);
        let (de, dt) = (100.0 * de, 100.0 * dt);
        for b in &d.sections { if b.status != pmp::SectionStatus::Solved { println!("DP section {} {:?}", b.section, b.status); } }
        println!("TOTAL {:?} E {:.4} vs {:.4} MJ dE {de:+.3} % T {:.1} vs {:.1} dT {dt:+.3} % times {tp:.2} s / {td:.2} s", p.status, p.totals.energy_net_j / 1e6, d.totals.energy_net_j / 1e6, p.totals.trip_time_s, d.totals.trip_time_s);
        if let Ok(dump) = std::env::var("DUMP") {
            let mut out = String::from("s,vlo,vhi,vref,grade,sec,kp,kd,psi,regp,regd,ft,fbr,fbl\n");
            for i in 0..c.len() {
                out += &format!("{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", c.s_m[i], c.v_lo_mps[i], c.v_hi_mps[i], c.v_ref_mps[i], c.grade[i], c.section[i], p.k_j[i], d.k_j[i], p.psi[i], p.regime[i].name(), d.regime[i].name(), p.f_t_n[i], p.f_br_n[i], p.f_bl_n[i]);
            }
            std::fs::write(dump, out).unwrap();
        }
    }
}
