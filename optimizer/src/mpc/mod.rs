//! Receding-horizon MPC for energy-optimal speed inside a driving corridor (thesis section 4.4,
//! study of section 4.5.2): every ∆s = 20 m a QP over the next N_H steps is solved with Clarabel
//! and only its first control is applied to the plant.
//!
//! Where it sits in the flow: `corridor::Corridor` + `force::ForceModel` → [`MpcGrid`] →
//! [`closed_loop::run_closed_loop`] → a trajectory with energy, losses, trip time and solver
//! statistics (the pipeline command `corridor optimize mpc` writes them as Parquet/Markdown/SVG).
//!
//! # The model (4.33–4.36)
//!
//! The state is the kinetic energy K, the controls per step F_j = [F_t, F_b] (4.33), or
//! [F_t, F_br, F_bl] with regenerative braking (4.44). The force model of 4.1 is linear in K
//! (dK/ds = A_c K + F_t + F_b − m g (sin α + c_r cos α), A_c = −ρ A_f c_d / m), so a zero-order
//! hold over a step of length ∆s is exact:
//!
//! ```text
//! K_{j+1} = A K_j + B F_j + v_j                                   (4.34)
//! A = e^{A_c ∆s},  B = (e^{A_c ∆s}/A_c − 1/A_c) [1 1],             (4.35a, b)
//! v_j = −(e^{A_c ∆s}/A_c − 1/A_c) m g (sin α_j + c_r cos α_j)      (4.35c)
//! t_j = ∆s √(m/2) K_j^{−1/2}                                       (4.36)
//! ```
//!
//! Only the power limits (4.8, 4.10) and the time (4.36) are nonlinear; they are expanded around
//! the reference K_r,j — the previous iterate's prediction shifted by one step (at the very first
//! step and after a fallback: full power until the reference speed is reached, clamped into the
//! corridor): second order for the time (4.37, 4.38), first order for the power limits (4.39).
//!
//! # The QP (4.41–4.45)
//!
//! ```text
//! min  Σ_{j<N_H} (Q_j K_j² + q_{1,j} K_j + q_2ᵀ F_j + p_j) − K_{N_H}      (4.42a)
//! s.t. K_{j+1} − A K_j − B F_j − v_j = 0                                  (4.42b)
//!      K_l,j ≤ K_j ≤ K_u,j,  j = 1..N_H                                    (4.42c)
//!      F_t,j ≤ a_1,j + a_2,j K_j                                           (4.41b, 4.42d)
//!      0 ≤ F_t,j ≤ F_t,max,  −F_b,max ≤ F_b,j ≤ 0                           (4.42e, f)
//!      K_0 given                                                           (4.42g)
//! Q_j = β ∆s √(m/2) 3/8 K_r^{−5/2},  q_{1,j} = −β ∆s √(m/2) 5/4 K_r^{−3/2},
//! q_2 = ∆s [1 0],  p_j = β ∆s √(m/2) 15/8 K_r^{−1/2}                       (4.43)
//! a_1 = √(m/2) P_max/2 · 3 K_r^{−1/2},  a_2 = −√(m/2) P_max/2 · K_r^{−3/2}   (4.39)
//! ```
//!
//! The residual kinetic energy K_{N_H} is credited at the horizon end (the `− K_{N_H}` term).
//! With regenerative braking (4.44, 4.45): q_2 = ∆s [1 γ_r 0] — the thesis prints
//! `[1 −γ_r 0]`, but F_br ≤ 0, so the regenerated energy −γ_r F_br ∆s is subtracted from the cost
//! only with the sign of (4.12), `F_t + γ_r F_br`, which is what is used here —,
//! −F_b,max ≤ F_br + F_bl ≤ 0 and −P_br,max √(m/8) (3 K_r^{−1/2} − K_r^{−3/2} K) ≤ F_br ≤ 0.
//! The thesis leaves F_bl ≤ 0 implicit; it is explicit here (without it F_br = −X, F_bl = +X
//! would regenerate energy out of nothing).
//!
//! Choices the thesis leaves open, made here and tested:
//! - The corridor bounds 4.42c are soft (slacks with an exact L1 penalty, [`MpcSettings::slack_penalty`]),
//!   the power tangents are taken at the reference clamped into the node's corridor and above
//!   the force-limit corner, and a step leaving a stop starts from K = 0 (details and reasons in
//!   [`qp`]): on the real-statistics corridor, whose lower bound after each stop is the
//!   full-power envelope, the hard QP was infeasible by a hair.
//! - v_j of 4.35c is the exact zero-order-hold convolution of the grade along the step
//!   ([`grid`]), not the product with the mean grade.
//! - The state bound 4.42c is imposed on K_1..K_{N_H}, not on the measured K_0 (a disturbed plant
//!   slightly outside the corridor must not make the QP infeasible).
//! - K_r is floored at the speed `k_ref_floor_mps` (K^{−1/2} is singular at a stop), and K_r,0 is
//!   the measured K_0, so the power limit of the applied control is the exact one at the step's
//!   start.
//! - Stops are nodes of the grid (both bounds 0 there); each stop-to-stop section is split into
//!   equal steps of at most ∆s, so a section's step is slightly shorter than 20 m and A, B, v_j
//!   are per step. Beyond the cycle end the horizon is padded with steps of length 0 (A = 1,
//!   B = 0, zero cost), which keeps the QP's dimensions and sparsity fixed.
//!
//! # Clarabel data updates
//!
//! The QP is built once ([`qp::MpcQp`]) with its sparsity pattern fixed (every coefficient that
//! can ever be nonzero is a structural entry, zeros included), and each step only overwrites
//! values through `update_P`, `update_q`, `update_A`, `update_b`. Clarabel refuses these updates
//! when its presolver removed rows (it does so for bounds ≥ 1e20), when structural zeros were
//! dropped (`input_sparse_dropzeros`) or when chordal decomposition changed the problem (only with
//! the `sdp` feature, which this workspace does not enable). The settings therefore are
//! `presolve_enable = false`, `input_sparse_dropzeros = false` (default), `verbose = false`, and
//! [`qp::MpcQp`] checks `is_data_update_allowed()` and counts builds and updates, so tests verify
//! that the update path is the one taken. Clarabel keeps the equilibration scaling of the first
//! build and has no warm start of the interior-point iterates; the reuse saves the setup only.
//!
//! # Plant and fallback
//!
//! Between steps the plant is the nonlinear force model ([`plant::Plant`]: RK4 with 1 m
//! sub-steps, the true power limits F_t ≤ F_t,max(K(s)) and |F_br| ≤ P_br,max/v(s) applied along
//! the step, the road grade of the corridor grid, optionally a different mass or rolling
//! resistance), not the QP's linearisation. A step whose QP ends in any status other than
//! `Solved`/`AlmostSolved` applies the documented fallback [`closed_loop::fallback_control`] —
//! a one-step dead-beat tracker of the reference speed clamped into the next node's corridor,
//! within the force limits — and is counted in the result (`fallbacks`, per-step status).

pub mod closed_loop;

pub mod grid;
pub mod plant;
pub mod qp;

pub use closed_loop::{offline_reference, run_closed_loop, ClosedLoop, SolverStats, StepRecord, StepStatus, Violations};
pub use grid::MpcGrid;
pub use plant::{EnergyBreakdown, Plant};
pub use qp::{Control, MpcQp};

use serde::{Deserialize, Serialize};

/// Settings of the MPC; defaults are the thesis's (section 4.4, 4.5.2) where it gives one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcSettings {
    /// Step length ∆s, m (thesis: 20).
    pub ds_m: f64,
    /// Prediction horizon, m; N_H = round(horizon_m / ds_m) steps (thesis study: 100–2000).
    pub horizon_m: f64,
    /// Regenerative braking variant (4.44, 4.45).
    pub regen: bool,
    /// Time weight β of (4.12), W. Default: ρ A_f c_d v³ (4.14) at 60 km/h for Table 4.1.
    pub beta_w: f64,
    /// Floor of the Taylor reference speed, m/s (K^{−1/2} is singular at standstill).
    pub k_ref_floor_mps: f64,
    /// Plant integration sub-step, m (RK4).
    pub plant_step_m: f64,
    /// Interior-point iteration limit per QP (Clarabel default 200).
    pub max_iter: u32,
    /// A node counts as a corridor violation when its speed is outside the corridor by more than
    /// this, km/h.
    pub violation_tol_kmh: f64,
    /// L1 penalty ρ of the soft corridor bounds, J of cost per J of kinetic energy outside the
    /// corridor ([`qp`] module docs); 0 = hard bounds as in the thesis's 4.42c.
    pub slack_penalty: f64,
}

impl Default for MpcSettings {
    fn default() -> Self {
        let v = 60.0 / 3.6;
        MpcSettings {
            ds_m: 20.0,
            horizon_m: 1000.0,
            regen: false,
            beta_w: 1.3 * 10.0 * 0.5 * v * v * v,
            k_ref_floor_mps: 2.0,
            plant_step_m: 1.0,
            max_iter: 200,
            violation_tol_kmh: 0.1,
            slack_penalty: qp::DEFAULT_SLACK_PENALTY,
        }
    }
}

impl MpcSettings {
    /// Checks every field's domain.
    pub fn validate(&self) -> crate::Result<()> {
        let positive = [
            ("ds_m", self.ds_m),
            ("horizon_m", self.horizon_m),
            ("k_ref_floor_mps", self.k_ref_floor_mps),
            ("plant_step_m", self.plant_step_m),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::Error::invalid(name, format!("must be finite and > 0, got {v}")));
            }
        }
        if !(self.beta_w.is_finite() && self.beta_w >= 0.0) {
            return Err(crate::Error::invalid("beta_w", format!("must be finite and >= 0, got {}", self.beta_w)));
        }
        if !(self.violation_tol_kmh.is_finite() && self.violation_tol_kmh >= 0.0) {
            return Err(crate::Error::invalid("violation_tol_kmh", format!("must be >= 0, got {}", self.violation_tol_kmh)));
        }
        if !(self.slack_penalty.is_finite() && self.slack_penalty >= 0.0) {
            return Err(crate::Error::invalid("slack_penalty", format!("must be finite and >= 0, got {}", self.slack_penalty)));
        }
        if self.horizon_m < self.ds_m {
            return Err(crate::Error::invalid(
                "horizon_m",
                format!("must be at least one step ds_m = {} m, got {}", self.ds_m, self.horizon_m),
            ));
        }
        if self.max_iter == 0 {
            return Err(crate::Error::invalid("max_iter", "must be > 0"));
        }
        Ok(())
    }

    /// Prediction horizon in steps, N_H.
    pub fn n_horizon(&self) -> usize {
        ((self.horizon_m / self.ds_m).round() as usize).max(1)
    }
}

/// The discrete dynamics of one step of length `ds_m` (4.35): K' = a·K + b·(ΣF) + v.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepDynamics {
    /// A = e^{A_c ∆s}.
    pub a: f64,
    /// The scalar of B = b·[1 1], b = (e^{A_c ∆s} − 1)/A_c (→ ∆s without air drag), m.
    pub b: f64,
    /// v_j = −b·m g (sin α + c_r cos α), J.
    pub v: f64,
}

impl StepDynamics {
    /// (4.35) for a step of `ds_m` with the environmental force `m g (sin α + c_r cos α)` =
    /// `env_n` (the grade and rolling resistance, positive uphill).
    pub fn new(model: &crate::force::ForceModel, ds_m: f64, env_n: f64) -> Self {
        let ac = -model.air_coeff();
        let a = (ac * ds_m).exp();
        // (e^{Ac ds} − 1)/Ac, with its limit ds for Ac → 0; expm1 keeps it accurate.
        let b = if ac.abs() * ds_m < 1e-12 { ds_m } else { (ac * ds_m).exp_m1() / ac };
        StepDynamics { a, b, v: -b * env_n }
    }

    /// K_{j+1} for a constant total force `f_n` over the step.
    pub fn next(&self, k_j: f64, f_n: f64) -> f64 {
        self.a * k_j + self.b * f_n + self.v
    }
}

/// m g (sin α + c_r cos α) for a grade (rise over run), N: the negative of F_r + F_g (4.4, 4.5).
pub fn env_force_n(model: &crate::force::ForceModel, grade: f64) -> f64 {
    -(model.rolling_force(grade) + model.grade_force(grade))
}

/// Corridors with known shapes for the tests and benchmarks of this module.
pub mod fixtures {
    use crate::corridor::Corridor;

    /// A flat, constant corridor v ± dv over `len_m` (10 m grid), no stops.
    pub fn flat_corridor(len_m: f64, v_mps: f64, dv_mps: f64) -> Corridor {
        let n = (len_m / 10.0) as usize + 1;
        let s_m: Vec<f64> = (0..n).map(|i| i as f64 * 10.0).collect();
        Corridor {
            v_ref_mps: vec![v_mps; n],
            v_lo_mps: vec![v_mps - dv_mps; n],
            v_hi_mps: vec![v_mps + dv_mps; n],
            grade: vec![0.0; n],
            alt_m: vec![0.0; n],
            section: vec![0; n],
            s_m,
        }
    }

    /// Stop-to-stop sections `(length_m, v_ref_mps)` on a 5 m grid with a corridor of the
    /// chapter 3 shape: v_r ± dv, the lower bound rising from each start at `a_lo` m/s² and both
    /// bounds falling into each stop at constant decelerations (upper 1.0, lower 0.3 m/s²),
    /// pinned to 0 at the stops; `grade(s)` gives the road.
    pub fn stop_corridor(sections: &[(f64, f64)], dv_mps: f64, a_lo: f64, grade: impl Fn(f64) -> f64) -> Corridor {
        let mut c = Corridor::default();
        let mut s0 = 0.0;
        for (sec, &(len, vr)) in sections.iter().enumerate() {
            let n = (len / 5.0).round() as usize;
            let first = if sec == 0 { 0 } else { 1 };
            for i in first..=n {
                let x = len * i as f64 / n as f64;
                let to_end = len - x;
                let hi = (vr + dv_mps).min((2.0 * 1.0 * to_end).sqrt());
                let lo = (vr - dv_mps).min((2.0 * a_lo * x).sqrt()).min((2.0 * 0.3 * to_end).sqrt()).max(0.0);
                let stop = i == 0 || i == n;
                c.s_m.push(s0 + x);
                c.v_ref_mps.push(if i == n { 0.0 } else { vr });
                c.v_lo_mps.push(if stop { 0.0 } else { lo });
                c.v_hi_mps.push(if i == n { 0.0 } else { hi.max(if i == 0 { vr + dv_mps } else { 0.0 }) });
                c.grade.push(grade(s0 + x));
                c.alt_m.push(0.0);
                c.section.push(sec as u32);
            }
            s0 += len;
        }
        c
    }
}
