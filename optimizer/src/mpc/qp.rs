//! The QP of one MPC step (4.41–4.45) in Clarabel's form
//! `min ½ xᵀPx + qᵀx  s.t.  Ax + s = b,  s ∈ {0}^{n_eq} × ℝ₊^{n_ineq}`,
//! built once with a fixed sparsity pattern and then only updated (see the module docs of
//! [`crate::mpc`] for the presolve/zero-dropping conditions).
//!
//! Variables, in order: K_0 … K_{N_H} (scaled by [`K_SCALE_J`]), then per step j the controls
//! F_t,j, F_b,j — or F_t,j, F_br,j, F_bl,j with regeneration — scaled by [`F_SCALE_N`]. The cost
//! is scaled by [`COST_SCALE_J`]. Rows: K_0 = measured (4.42g), the N_H dynamics rows (4.42b),
//! then the inequalities: K_j ≤ K_u,j and −K_j ≤ −K_l,j for j = 1..N_H (4.42c), per step the
//! power tangent F_t − a_2 K_j ≤ a_1 (4.42d), F_t ≤ F_t,max, −F_t ≤ 0 (4.42e), and F_b ≤ 0,
//! −F_b ≤ F_b,max (4.42f) — or, with regeneration, F_br + F_bl ≤ 0, −F_br − F_bl ≤ F_b,max
//! (4.45a), F_br ≤ 0, F_bl ≤ 0 and −F_br + c K_j ≤ d, the tangent of (4.45b).
//!
//! Soft corridor bounds (not in the thesis, which does not say what happens when 4.42 is
//! infeasible): after the controls come the slacks σ_lo,j, σ_hi,j ≥ 0 of j = 1..N_H (scaled by
//! [`K_SCALE_J`]), the state bounds read K_j − σ_hi,j ≤ K_u,j and −K_j − σ_lo,j ≤ −K_l,j, and
//! the cost gains ρ Σ (σ_lo,j + σ_hi,j) — an exact L1 penalty: for ρ larger than every
//! Lagrange multiplier of the hard bounds the soft QP has the hard QP's solution whenever the
//! hard QP is feasible, and otherwise the least total excursion (in J of kinetic energy, summed
//! over the nodes: against a grossly unreachable lower bound it may run above K_u before it to
//! be less far below K_l at many nodes after it; on the real corridors the slacks are hairs,
//! see the README). With
//! ρ = 0 ([`MpcQp::set_slack_penalty`]) the slacks' coefficients in the bound rows are
//! structural zeros and the bounds are hard (the thesis's 4.42c). The last 2 N_H inequality
//! rows are −σ ≤ 0.
//!
//! The power tangents (4.39, 4.45b) are taken not at K_r,j itself but at
//! K*_j = max(K_c, clamp(K_r,j, K_l,j, K_u,j)) for j ≥ 1 and K*_0 = max(K_c, K_0): the tangent
//! of the convex P√(m/2K) lies below it everywhere (conservative), is exact at K*_j, and
//! - K_c is the corner where P_max√(m/2K) = F_t,max (10 m/s for Table 4.1; for regeneration
//!   where P_br,max√(m/2K) = F_b,max): below the corner the force limit F_t,max binds, and the
//!   tangent at K_c is ≥ F_t,max there, so the whole force-limited range is exact instead of
//!   being cut off by a steep tangent around a low reference (at K_r = 2 m/s the thesis's
//!   tangent forbids any traction above 3.5 m/s);
//! - the solution must lie in [K_l,j, K_u,j], so a reference outside the corridor is moved to
//!   the nearest bound; in particular the tangent is exact at K_l,j, where a lower bound that is
//!   the full-power envelope (after every stop) needs full power.

use super::{grid::MpcGrid, StepDynamics};
use crate::force::ForceModel;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT, ZeroConeT,
};
use std::time::Instant;

/// Kinetic energy unit of the QP variables, J (kJ keeps K, F and the cost within 1e-3..1e4).
pub const K_SCALE_J: f64 = 1e3;
/// Force unit of the QP variables, N.
pub const F_SCALE_N: f64 = 1e3;
/// Cost unit, J.
pub const COST_SCALE_J: f64 = 1e3;
/// Default L1 penalty ρ of the corridor slacks, J of cost per J of kinetic energy outside the
/// corridor. The multipliers of the hard bounds are of order 1 (1 J more kinetic energy at a
/// node costs about 1 J of traction, and β dt/dK is ~1e-2 at urban speeds), so 20 is exact
/// with a margin; much larger values (1e3) cost Clarabel accuracy and iterations.
pub const DEFAULT_SLACK_PENALTY: f64 = 20.0;

/// Kinetic energy where the power limit P √(m/2K) equals the force limit F (the corner speed
/// P/F), J.
pub fn corner_k(mass_kg: f64, power_w: f64, force_n: f64) -> f64 {
    let v = power_w / force_n;
    0.5 * mass_kg * v * v
}

/// One applied control (forces over one step), N. Braking forces are ≤ 0.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Control {
    /// Tractive force F_t ≥ 0.
    pub f_t_n: f64,
    /// Regenerative part F_br ≤ 0 (0 without regeneration).
    pub f_br_n: f64,
    /// Dissipative part F_bl ≤ 0 (all braking without regeneration).
    pub f_bl_n: f64,
}

impl Control {
    /// Total braking force F_b = F_br + F_bl (4.9), N.
    pub fn f_b_n(&self) -> f64 {
        self.f_br_n + self.f_bl_n
    }
    /// F_t + F_b, N.
    pub fn total_n(&self) -> f64 {
        self.f_t_n + self.f_b_n()
    }
}

/// Coefficients of the time of one step as a quadratic in K around K_r (4.37, 4.38):
/// t ≈ c2 K² + c1 K + c0, so Q = β c2, q_1 = β c1, p = β c0 (4.43a, b, d).
pub fn time_taylor(mass_kg: f64, ds_m: f64, k_r: f64) -> (f64, f64, f64) {
    let w = (mass_kg / 2.0).sqrt() * ds_m / 8.0;
    (w * 3.0 * k_r.powf(-2.5), -w * 10.0 * k_r.powf(-1.5), w * 15.0 * k_r.powf(-0.5))
}

/// The first-order Taylor tangent of F = P √(m/2K) around K_r (4.39): F ≈ a1 + a2 K.
pub fn power_tangent(mass_kg: f64, power_w: f64, k_r: f64) -> (f64, f64) {
    let w = (mass_kg / 2.0).sqrt() * power_w / 2.0;
    (w * 3.0 * k_r.powf(-0.5), -w * k_r.powf(-1.5))
}

/// What one QP is set up from.
#[derive(Debug, Clone, Copy)]
pub struct QpInput<'a> {
    /// The grid of the whole cycle.
    pub grid: &'a MpcGrid,
    /// Node index of the current position k.
    pub k_index: usize,
    /// Measured kinetic energy at node k (in the controller's model), J.
    pub k0_j: f64,
    /// Taylor reference K_r,j for j = 0..=N_H (node k + j; floored by the caller), J.
    pub k_ref_j: &'a [f64],
}

/// Result of one QP solve, in SI units.
#[derive(Debug, Clone)]
pub struct QpSolution {
    /// Clarabel's status.
    pub status: SolverStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Wall time of data update (or build) plus solve, ms.
    pub solve_ms: f64,
    /// Predicted K_0 … K_{N_H}, J.
    pub k_pred_j: Vec<f64>,
    /// Controls of the N_H steps.
    pub controls: Vec<Control>,
    /// Value of (4.42a) including the constants p_j and the slack penalty, J.
    pub objective_j: f64,
    /// Slacks σ_lo,j and σ_hi,j of nodes j = 1..N_H (entry j − 1), J of kinetic energy the
    /// prediction is below K_l,j / above K_u,j (0 with hard bounds, ~1e-6 J interior-point noise
    /// when unused).
    pub slack_lo_j: Vec<f64>,
    pub slack_hi_j: Vec<f64>,
}

impl QpSolution {
    /// Solved to full or reduced accuracy.
    pub fn usable(&self) -> bool {
        matches!(self.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
    }
}

/// The QP data in Clarabel form (scaled units, see [`K_SCALE_J`]).
pub struct QpMatrices {
    pub p: CscMatrix<f64>,
    pub q: Vec<f64>,
    pub a: CscMatrix<f64>,
    pub b: Vec<f64>,
    /// Σ p_j of (4.43d), J (a constant, not part of Clarabel's objective).
    pub constant_j: f64,
    pub n_eq: usize,
    pub n_ineq: usize,
}

struct Assembled {
    p: Vec<(usize, usize, f64)>,
    q: Vec<f64>,
    a: Vec<(usize, usize, f64)>,
    b: Vec<f64>,
    constant_j: f64,
}

/// Sorted CSC of `triplets` plus, for each triplet, its position in `nzval`.
fn to_csc(m: usize, n: usize, triplets: &[(usize, usize, f64)]) -> (CscMatrix<f64>, Vec<usize>) {
    let mut order: Vec<usize> = (0..triplets.len()).collect();
    order.sort_by_key(|&i| (triplets[i].1, triplets[i].0));
    let mut colptr = vec![0usize; n + 1];
    let mut rowval = Vec::with_capacity(triplets.len());
    let mut nzval = Vec::with_capacity(triplets.len());
    let mut perm = vec![0usize; triplets.len()];
    for (pos, &i) in order.iter().enumerate() {
        let (r, c, v) = triplets[i];
        debug_assert!(pos == 0 || (triplets[order[pos - 1]].1, triplets[order[pos - 1]].0) != (c, r), "duplicate entry");
        colptr[c + 1] += 1;
        rowval.push(r);
        nzval.push(v);
        perm[i] = pos;
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    (CscMatrix::new(m, n, colptr, rowval, nzval), perm)
}

/// The MPC QP with a persistent Clarabel solver.
pub struct MpcQp {
    model: ForceModel,
    n_h: usize,
    regen: bool,
    beta_w: f64,
    max_iter: u32,
    slack_penalty: f64,
    n_vars: usize,
    n_eq: usize,
    n_ineq: usize,
    p_perm: Vec<usize>,
    a_perm: Vec<usize>,
    solver: Option<DefaultSolver<f64>>,
    builds: usize,
    updates: usize,
}

impl std::fmt::Debug for MpcQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MpcQp")
            .field("n_h", &self.n_h)
            .field("regen", &self.regen)
            .field("n_vars", &self.n_vars)
            .field("n_eq", &self.n_eq)
            .field("n_ineq", &self.n_ineq)
            .field("builds", &self.builds)
            .field("updates", &self.updates)
            .finish()
    }
}

impl MpcQp {
    /// A QP over `n_h` steps for the controller's force model.
    pub fn new(model: &ForceModel, n_h: usize, regen: bool, beta_w: f64, max_iter: u32) -> crate::Result<Self> {
        model.validate()?;
        if n_h == 0 {
            return Err(crate::Error::invalid("n_h", "the horizon needs at least one step"));
        }
        let nu = if regen { 3 } else { 2 };
        let per_step_ineq = if regen { 8 } else { 5 };
        Ok(MpcQp {
            model: model.clone(),
            n_h,
            regen,
            beta_w,
            max_iter,
            slack_penalty: DEFAULT_SLACK_PENALTY,
            n_vars: n_h + 1 + nu * n_h + 2 * n_h,
            n_eq: n_h + 1,
            n_ineq: 2 * n_h + per_step_ineq * n_h + 2 * n_h,
            p_perm: Vec::new(),
            a_perm: Vec::new(),
            solver: None,
            builds: 0,
            updates: 0,
        })
    }

    /// Sets the L1 penalty ρ of the corridor slacks (J per J); 0 makes the bounds hard. Only
    /// values change, so it may be called between solves without a rebuild.
    pub fn set_slack_penalty(&mut self, rho: f64) -> crate::Result<()> {
        if !(rho.is_finite() && rho >= 0.0) {
            return Err(crate::Error::invalid("slack_penalty", format!("must be finite and >= 0, got {rho}")));
        }
        self.slack_penalty = rho;
        Ok(())
    }

    /// The L1 penalty of the corridor slacks (0 = hard bounds).
    pub fn slack_penalty(&self) -> f64 {
        self.slack_penalty
    }

    /// Horizon N_H in steps.
    pub fn n_h(&self) -> usize {
        self.n_h
    }
    /// Number of variables, equality rows and inequality rows.
    pub fn dims(&self) -> (usize, usize, usize) {
        (self.n_vars, self.n_eq, self.n_ineq)
    }
    /// How often the Clarabel solver was built from scratch.
    pub fn builds(&self) -> usize {
        self.builds
    }
    /// How often its data were updated in place (`update_P/q/A/b`).
    pub fn updates(&self) -> usize {
        self.updates
    }

    fn nu(&self) -> usize {
        if self.regen { 3 } else { 2 }
    }
    fn col_k(&self, j: usize) -> usize {
        j
    }
    fn col_u(&self, j: usize, u: usize) -> usize {
        self.n_h + 1 + j * self.nu() + u
    }
    /// σ_lo of node j (1..=N_H).
    fn col_slo(&self, j: usize) -> usize {
        self.n_h + 1 + self.n_h * self.nu() + (j - 1)
    }
    /// σ_hi of node j (1..=N_H).
    fn col_shi(&self, j: usize) -> usize {
        self.n_h + 1 + self.n_h * self.nu() + self.n_h + (j - 1)
    }

    /// Step dynamics and length of horizon step j (global step k + j; zero-length padding
    /// beyond the cycle end).
    fn step(grid: &MpcGrid, g: usize) -> (f64, StepDynamics) {
        if g < grid.n_steps() {
            (grid.step_len_m(g), grid.dynamics[g])
        } else {
            (0.0, StepDynamics { a: 1.0, b: 0.0, v: 0.0 })
        }
    }

    fn assemble(&self, inp: &QpInput<'_>) -> Assembled {
        let (ks, fs, cs) = (K_SCALE_J, F_SCALE_N, COST_SCALE_J);
        let m = &self.model;
        let grid = inp.grid;
        let n_h = self.n_h;
        let nu = self.nu();
        assert_eq!(inp.k_ref_j.len(), n_h + 1, "k_ref_j must have N_H + 1 entries");
        let node = |j: usize| (inp.k_index + j).min(grid.n_nodes() - 1);
        let mut p = Vec::with_capacity(n_h);
        let mut q = vec![0.0; self.n_vars];
        let mut a = Vec::with_capacity(n_h * (3 + nu) + 2 * n_h + 10 * n_h);
        let mut b = Vec::with_capacity(self.n_eq + self.n_ineq);
        let mut constant_j = 0.0;
        // cost (4.42a, 4.43)
        // A step that starts at a stop starts from standstill, whatever K the prediction carries
        // into the stop node (the driver brakes it away there; with soft bounds it may be > 0):
        // its dynamics, time and power rows do not depend on K_j.
        let from_stop = |j: usize| {
            let g = inp.k_index + j;
            g < grid.n_steps() && grid.is_stop[g]
        };
        for j in 0..n_h {
            let (ds, _) = Self::step(grid, inp.k_index + j);
            let (c2, c1, c0) = time_taylor(m.mass_kg, ds, inp.k_ref_j[j]);
            let w = if from_stop(j) { 0.0 } else { 1.0 };
            p.push((self.col_k(j), self.col_k(j), w * 2.0 * self.beta_w * c2 * ks * ks / cs));
            q[self.col_k(j)] = w * self.beta_w * c1 * ks / cs;
            constant_j += self.beta_w * c0;
            q[self.col_u(j, 0)] = ds * fs / cs;
            if self.regen {
                q[self.col_u(j, 1)] = m.gamma_r * ds * fs / cs;
            }
        }
        q[self.col_k(n_h)] = -ks / cs; // residual kinetic energy credited
        let soft = self.slack_penalty > 0.0;
        let rho = if soft { self.slack_penalty } else { 1.0 };
        for j in 1..=n_h {
            q[self.col_slo(j)] = rho * ks / cs;
            q[self.col_shi(j)] = rho * ks / cs;
        }
        // equality rows: K_0 given (4.42g), dynamics (4.42b)
        let mut row = 0;
        a.push((row, self.col_k(0), 1.0));
        b.push(inp.k0_j / ks);
        row += 1;
        for j in 0..n_h {
            let (_, d) = Self::step(grid, inp.k_index + j);
            a.push((row, self.col_k(j + 1), 1.0));
            a.push((row, self.col_k(j), if from_stop(j) { 0.0 } else { -d.a }));
            for u in 0..nu {
                a.push((row, self.col_u(j, u), -d.b * fs / ks));
            }
            b.push(d.v / ks);
            row += 1;
        }
        debug_assert_eq!(row, self.n_eq);
        // state bounds (4.42c) on K_1..K_NH, soft unless the penalty is 0
        let sc = if soft { -1.0 } else { 0.0 };
        for j in 1..=n_h {
            let i = node(j);
            a.push((row, self.col_k(j), 1.0));
            a.push((row, self.col_shi(j), sc));
            b.push(grid.k_hi_j[i] / ks);
            row += 1;
            a.push((row, self.col_k(j), -1.0));
            a.push((row, self.col_slo(j), sc));
            b.push(-grid.k_lo_j[i] / ks);
            row += 1;
        }
        let sq8 = (m.mass_kg / 8.0).sqrt();
        let kc_t = corner_k(m.mass_kg, m.p_max_w, m.f_t_max_n);
        let kc_r = corner_k(m.mass_kg, m.p_rb_max_w, m.f_b_max_n);
        for j in 0..n_h {
            // tangent point K*_j (module docs): the corridor of node j, never below the corner
            let kr_in = if j == 0 {
                inp.k_ref_j[0]
            } else {
                let i = node(j);
                inp.k_ref_j[j].clamp(grid.k_lo_j[i], grid.k_hi_j[i].max(grid.k_lo_j[i]))
            };
            let kr = kr_in.max(kc_t);
            let kr_b = kr_in.max(kc_r).max(1e-9);
            let (a1, a2) = power_tangent(m.mass_kg, m.p_max_w, kr);
            let wk = if from_stop(j) { 0.0 } else { 1.0 };
            // F_t − a2 K_j ≤ a1  (4.41b / 4.42d)
            a.push((row, self.col_u(j, 0), 1.0));
            a.push((row, self.col_k(j), -wk * a2 * ks / fs));
            b.push(a1 / fs);
            row += 1;
            // 0 ≤ F_t ≤ F_t,max (4.42e)
            a.push((row, self.col_u(j, 0), 1.0));
            b.push(m.f_t_max_n / fs);
            row += 1;
            a.push((row, self.col_u(j, 0), -1.0));
            b.push(0.0);
            row += 1;
            if !self.regen {
                // −F_b,max ≤ F_b ≤ 0 (4.42f)
                a.push((row, self.col_u(j, 1), 1.0));
                b.push(0.0);
                row += 1;
                a.push((row, self.col_u(j, 1), -1.0));
                b.push(m.f_b_max_n / fs);
                row += 1;
            } else {
                // −F_b,max ≤ F_br + F_bl ≤ 0 (4.45a)
                a.push((row, self.col_u(j, 1), 1.0));
                a.push((row, self.col_u(j, 2), 1.0));
                b.push(0.0);
                row += 1;
                a.push((row, self.col_u(j, 1), -1.0));
                a.push((row, self.col_u(j, 2), -1.0));
                b.push(m.f_b_max_n / fs);
                row += 1;
                // F_br ≤ 0, F_bl ≤ 0
                a.push((row, self.col_u(j, 1), 1.0));
                b.push(0.0);
                row += 1;
                a.push((row, self.col_u(j, 2), 1.0));
                b.push(0.0);
                row += 1;
                // −P_br √(m/8)(3 K_r^{-1/2} − K_r^{-3/2} K) ≤ F_br  (4.45b)
                let c = m.p_rb_max_w * sq8 * kr_b.powf(-1.5);
                let d = 3.0 * m.p_rb_max_w * sq8 * kr_b.powf(-0.5);
                a.push((row, self.col_u(j, 1), -1.0));
                a.push((row, self.col_k(j), wk * c * ks / fs));
                b.push(d / fs);
                row += 1;
            }
        }
        // σ ≥ 0
        for j in 1..=n_h {
            a.push((row, self.col_slo(j), -1.0));
            b.push(0.0);
            row += 1;
            a.push((row, self.col_shi(j), -1.0));
            b.push(0.0);
            row += 1;
        }
        debug_assert_eq!(row, self.n_eq + self.n_ineq);
        Assembled { p, q, a, b, constant_j }
    }

    /// The QP data for `inp` (for inspection and tests; the solver path uses the same assembly).
    pub fn matrices(&self, inp: &QpInput<'_>) -> QpMatrices {
        let asm = self.assemble(inp);
        let (p, _) = to_csc(self.n_vars, self.n_vars, &asm.p);
        let (a, _) = to_csc(self.n_eq + self.n_ineq, self.n_vars, &asm.a);
        QpMatrices { p, q: asm.q, a, b: asm.b, constant_j: asm.constant_j, n_eq: self.n_eq, n_ineq: self.n_ineq }
    }

    fn settings(&self) -> clarabel::solver::DefaultSettings<f64> {
        DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(self.max_iter)
            .build()
            .expect("static Clarabel settings are valid")
    }

    /// Solves the QP for `inp`: the first call builds the Clarabel solver, later calls only
    /// overwrite its values (unless `rebuild` asks for a fresh build, as a cross-check).
    pub fn solve(&mut self, inp: &QpInput<'_>, rebuild: bool) -> QpSolution {
        let t0 = Instant::now();
        let asm = self.assemble(inp);
        let cones: [SupportedConeT<f64>; 2] = [ZeroConeT(self.n_eq), NonnegativeConeT(self.n_ineq)];
        let mut reused = false;
        if !rebuild {
            if let Some(solver) = self.solver.as_mut() {
                let mut p_nz = vec![0.0; asm.p.len()];
                for (i, t) in asm.p.iter().enumerate() {
                    p_nz[self.p_perm[i]] = t.2;
                }
                let mut a_nz = vec![0.0; asm.a.len()];
                for (i, t) in asm.a.iter().enumerate() {
                    a_nz[self.a_perm[i]] = t.2;
                }
                let ok = solver.update_P(&p_nz).is_ok()
                    && solver.update_q(&asm.q).is_ok()
                    && solver.update_A(&a_nz).is_ok()
                    && solver.update_b(&asm.b).is_ok();
                // An update can only be refused when the settings allowed presolve or zero
                // dropping; they do not, so a refusal is a bug, but fall back to a build anyway.
                debug_assert!(ok, "Clarabel refused a data update");
                reused = ok;
            }
        }
        if reused {
            self.updates += 1;
        } else {
            let (p, p_perm) = to_csc(self.n_vars, self.n_vars, &asm.p);
            let (a, a_perm) = to_csc(self.n_eq + self.n_ineq, self.n_vars, &asm.a);
            let solver = DefaultSolver::new(&p, &asm.q, &a, &asm.b, &cones, self.settings())
                .expect("QP dimensions are consistent by construction");
            assert!(solver.is_data_update_allowed(), "presolve or zero dropping changed the MPC QP");
            self.p_perm = p_perm;
            self.a_perm = a_perm;
            self.solver = Some(solver);
            self.builds += 1;
        }
        let solver = self.solver.as_mut().expect("solver present");
        solver.solve();
        let solve_ms = t0.elapsed().as_secs_f64() * 1e3;
        let sol = &self.solver.as_ref().expect("solver present").solution;
        let k_pred_j = (0..=self.n_h).map(|j| sol.x[self.col_k(j)] * K_SCALE_J).collect();
        let controls = (0..self.n_h)
            .map(|j| {
                let x = |u: usize| sol.x[self.col_u(j, u)] * F_SCALE_N;
                if self.regen {
                    Control { f_t_n: x(0), f_br_n: x(1), f_bl_n: x(2) }
                } else {
                    Control { f_t_n: x(0), f_br_n: 0.0, f_bl_n: x(1) }
                }
            })
            .collect();
        let slack_lo_j = (1..=self.n_h).map(|j| sol.x[self.col_slo(j)].max(0.0) * K_SCALE_J).collect();
        let slack_hi_j = (1..=self.n_h).map(|j| sol.x[self.col_shi(j)].max(0.0) * K_SCALE_J).collect();
        QpSolution {
            status: sol.status,
            iterations: sol.iterations,
            solve_ms,
            k_pred_j,
            controls,
            objective_j: sol.obj_val * COST_SCALE_J + asm.constant_j,
            slack_lo_j,
            slack_hi_j,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::fixtures::flat_corridor;
    use crate::mpc::grid::MpcGrid;

    /// Entry (r, c) of a CSC matrix (0 when not stored).
    fn get(m: &CscMatrix<f64>, r: usize, c: usize) -> f64 {
        (m.colptr[c]..m.colptr[c + 1]).find(|&i| m.rowval[i] == r).map_or(0.0, |i| m.nzval[i])
    }

    fn graded_grid(grade: f64) -> (ForceModel, MpcGrid) {
        let mut c = flat_corridor(400.0, 15.0, 2.0);
        c.grade.iter_mut().for_each(|g| *g = grade);
        let m = ForceModel::default();
        let g = MpcGrid::new(&c, &m, 20.0, 1.0).unwrap();
        (m, g)
    }

    #[test]
    fn qp_matrices_reproduce_4_35_and_4_43() {
        let (model, grid) = graded_grid(0.02);
        let beta = 40_000.0;
        let n_h = 3;
        let qp = MpcQp::new(&model, n_h, false, beta, 200).unwrap();
        let kr: Vec<f64> = [10.0, 12.0, 14.0, 15.0].iter().map(|&v| 0.5 * 26_000.0 * v * v).collect();
        let k0 = 0.5 * 26_000.0 * 11.0 * 11.0;
        let mx = qp.matrices(&QpInput { grid: &grid, k_index: 2, k0_j: k0, k_ref_j: &kr });
        // Table 4.1 written out, independent of ForceModel
        let (m, ds, rho, af, cd, cr, g) = (26_000.0f64, 20.0f64, 1.3, 10.0, 0.5, 0.006, 9.81);
        let ac = -rho * af * cd / m;
        let a = (ac * ds).exp(); // 4.35a
        let bb = (ac * ds).exp() / ac - 1.0 / ac; // 4.35b
        let alpha = 0.02f64.atan();
        let v = -bb * m * g * (alpha.sin() + cr * alpha.cos()); // 4.35c
        let (ks, fs, cs) = (K_SCALE_J, F_SCALE_N, COST_SCALE_J);
        let rel = |x: f64, y: f64| (x - y).abs() <= 1e-9 * y.abs().max(1e-12);
        assert!(rel(get(&mx.a, 0, 0), 1.0) && rel(mx.b[0], k0 / ks));
        let nu = 2;
        for j in 0..n_h {
            let row = 1 + j;
            assert!(rel(get(&mx.a, row, j + 1), 1.0));
            assert!(rel(get(&mx.a, row, j), -a), "A at step {j}");
            for u in 0..nu {
                assert!(rel(get(&mx.a, row, n_h + 1 + j * nu + u), -bb * fs / ks), "B at step {j}");
            }
            assert!(rel(mx.b[row], v / ks), "v_j at step {j}: {} vs {}", mx.b[row] * ks, v);
            // 4.43a, b, c
            let kr5 = kr[j].powf(-2.5);
            let kr3 = kr[j].powf(-1.5);
            let qj = beta * ds * (m / 2.0).sqrt() * 3.0 / 8.0 * kr5;
            let q1 = -beta * ds * (m / 2.0).sqrt() * 5.0 / 4.0 * kr3;
            assert!(rel(get(&mx.p, j, j), 2.0 * qj * ks * ks / cs), "Q_{j}");
            assert!(rel(mx.q[j], q1 * ks / cs), "q1_{j}");
            assert!(rel(mx.q[n_h + 1 + j * nu], ds * fs / cs), "q2 F_t");
            assert_eq!(mx.q[n_h + 1 + j * nu + 1], 0.0, "q2 F_b");
        }
        assert!(rel(mx.q[n_h], -ks / cs), "residual K_N credit");
        // 4.43d summed
        let p_sum: f64 = (0..n_h).map(|j| beta * ds * (m / 2.0).sqrt() * 15.0 / 8.0 * kr[j].powf(-0.5)).sum();
        assert!(rel(mx.constant_j, p_sum));
        // 4.41b: F_t − a2 K ≤ a1 with the tangent of 4.39
        let row0 = mx.n_eq + 2 * n_h; // first power row (step 0)
        let a1 = (m / 2.0).sqrt() * 250_000.0 / 2.0 * 3.0 * kr[0].powf(-0.5);
        let a2 = -(m / 2.0).sqrt() * 250_000.0 / 2.0 * kr[0].powf(-1.5);
        assert!(rel(get(&mx.a, row0, n_h + 1), 1.0));
        assert!(rel(get(&mx.a, row0, 0), -a2 * ks / fs));
        assert!(rel(mx.b[row0], a1 / fs));
        // state bounds at node k + 1
        let khi = 0.5 * m * 17.0f64.powi(2);
        let klo = 0.5 * m * 13.0f64.powi(2);
        assert!(rel(mx.b[mx.n_eq], khi / ks) && rel(mx.b[mx.n_eq + 1], -klo / ks));
    }

    #[test]
    fn regen_cost_and_constraints_follow_4_44_and_4_45() {
        let (model, grid) = graded_grid(-0.03);
        let n_h = 2;
        let qp = MpcQp::new(&model, n_h, true, 30_000.0, 200).unwrap();
        let kr = vec![model.kinetic_energy(16.0); n_h + 1];
        let mx = qp.matrices(&QpInput { grid: &grid, k_index: 0, k0_j: kr[0], k_ref_j: &kr });
        let (ks, fs, cs) = (K_SCALE_J, F_SCALE_N, COST_SCALE_J);
        let ds = 20.0;
        let col = |j: usize, u: usize| n_h + 1 + j * 3 + u;
        assert!((mx.q[col(0, 1)] - 0.7 * ds * fs / cs).abs() < 1e-12, "regenerated energy enters with γ_r");
        assert_eq!(mx.q[col(0, 2)], 0.0);
        // last inequality row of step 0 is the regen tangent (4.45b)
        let row = mx.n_eq + 2 * n_h + 7;
        let c = 100_000.0 * (26_000.0f64 / 8.0).sqrt() * kr[0].powf(-1.5);
        let d = 3.0 * 100_000.0 * (26_000.0f64 / 8.0).sqrt() * kr[0].powf(-0.5);
        assert!((get(&mx.a, row, col(0, 1)) + 1.0).abs() < 1e-12);
        assert!((get(&mx.a, row, 0) - c * ks / fs).abs() < 1e-9 * c * ks / fs);
        assert!((mx.b[row] - d / fs).abs() < 1e-9 * d / fs);
        // at K = K_r the tangent equals P_br/v
        let v = 16.0;
        assert!(((d - c * kr[0]) - 100_000.0 / v).abs() < 1e-6);
    }

    #[test]
    fn taylor_approximations_are_exact_at_the_reference_and_of_the_stated_order() {
        let m = 26_000.0;
        let kr = 0.5 * m * 15.0f64.powi(2);
        let exact_t = |k: f64| 20.0 * (m / 2.0).sqrt() * k.powf(-0.5); // 4.36
        let (c2, c1, c0) = time_taylor(m, 20.0, kr);
        let t = |k: f64| c2 * k * k + c1 * k + c0;
        assert!((t(kr) - exact_t(kr)).abs() < 1e-12 * exact_t(kr));
        // error of a second-order expansion scales with the cube of the offset
        let e1 = (t(1.05 * kr) - exact_t(1.05 * kr)).abs();
        let e2 = (t(1.10 * kr) - exact_t(1.10 * kr)).abs();
        assert!((e2 / e1 - 8.0).abs() < 1.0, "ratio {}", e2 / e1);
        let (a1, a2) = power_tangent(m, 250_000.0, kr);
        assert!((a1 + a2 * kr - 250_000.0 / 15.0).abs() < 1e-6);
        // the tangent of the convex P√(m/2K) lies below it (a conservative power limit)
        for f in [0.5, 0.8, 1.2, 2.0] {
            let k = f * kr;
            assert!(a1 + a2 * k <= 250_000.0 * (m / (2.0 * k)).sqrt() + 1e-9);
        }
    }

    #[test]
    fn soft_bounds_are_exact_when_the_hard_qp_is_feasible() {
        // exact L1 penalty: the same solution as the hard QP, no slack used
        let (model, grid) = graded_grid(0.02);
        let n_h = 15;
        let kr: Vec<f64> = (0..=n_h).map(|j| model.kinetic_energy(14.0 + 0.1 * j as f64)).collect();
        let inp = QpInput { grid: &grid, k_index: 0, k0_j: model.kinetic_energy(14.5), k_ref_j: &kr };
        let mut hard = MpcQp::new(&model, n_h, false, 30_000.0, 200).unwrap();
        hard.set_slack_penalty(0.0).unwrap();
        let mut soft = MpcQp::new(&model, n_h, false, 30_000.0, 200).unwrap();
        let (h, s) = (hard.solve(&inp, false), soft.solve(&inp, false));
        assert!(h.usable() && s.usable());
        for (a, b) in h.k_pred_j.iter().zip(&s.k_pred_j) {
            assert!((a - b).abs() < 1e-5 * a, "K {a} vs {b}");
        }
        assert!(s.slack_lo_j.iter().chain(&s.slack_hi_j).all(|&x| x < 1.0), "{:?}", s.slack_lo_j);
        assert!((h.objective_j - s.objective_j).abs() < 1e-6 * h.objective_j.abs());
        // an unreachable lower bound: hard is infeasible, soft returns the least excursion
        let mut c = flat_corridor(400.0, 15.0, 1.0);
        for i in 0..c.s_m.len() {
            if c.s_m[i] >= 100.0 {
                (c.v_lo_mps[i], c.v_hi_mps[i]) = (25.0, 27.0);
            }
        }
        let g2 = MpcGrid::new(&c, &model, 20.0, 1.0).unwrap();
        let k0 = model.kinetic_energy(15.0);
        let kr = vec![k0; n_h + 1];
        let inp = QpInput { grid: &g2, k_index: 0, k0_j: k0, k_ref_j: &kr };
        let (h, s) = (hard.solve(&inp, false), soft.solve(&inp, false));
        assert!(!h.usable(), "{:?}", h.status);
        assert!(s.usable(), "{:?}", s.status);
        // it accelerates with full power (force-limited below 10 m/s, here the power limit)
        assert!(s.controls[0].f_t_n > 0.999 * model.max_tractive_force(k0), "{:?}", s.controls[0]);
        // slack j belongs to node j + 1; the jump at 100 m is a node (the grid also refines
        // the bend at 90 m)
        let j100 = g2.s_m.iter().position(|&x| x == 100.0).unwrap() - 1;
        assert!(s.slack_lo_j[j100] > 1e5, "{:?}", s.slack_lo_j);
        // the L1 penalty minimises the total excursion: here it pays to run above v_hi before
        // the jump (K_u slack at nodes 2–4) to be less far below v_lo at the 11 nodes after it
        let total = |x: &QpSolution| x.slack_lo_j.iter().chain(&x.slack_hi_j).sum::<f64>();
        let mut x = s.clone();
        x.slack_hi_j.iter_mut().for_each(|v| *v = 0.0);
        assert!(total(&s) > total(&x), "the upper slack is used: {:?}", s.slack_hi_j);
    }

    #[test]
    fn the_power_tangent_is_taken_in_the_corridor_and_above_the_corner() {
        let (model, grid) = graded_grid(0.0);
        let n_h = 3;
        let qp = MpcQp::new(&model, n_h, false, 30_000.0, 200).unwrap();
        // references far below the corridor [13, 17] m/s and at 2 m/s (the floor)
        let kr: Vec<f64> = [11.0, 2.0, 5.0, 20.0].iter().map(|&v| model.kinetic_energy(v)).collect();
        let mx = qp.matrices(&QpInput { grid: &grid, k_index: 0, k0_j: kr[0], k_ref_j: &kr });
        let row = |j: usize| mx.n_eq + 2 * n_h + 5 * j;
        let expect = [11.0, 13.0, 13.0, 17.0]; // K_0 as measured; clamped into the corridor
        for j in 0..n_h {
            let (a1, a2) = power_tangent(model.mass_kg, model.p_max_w, model.kinetic_energy(expect[j]));
            assert!((mx.b[row(j)] - a1 / F_SCALE_N).abs() < 1e-9 * a1, "step {j}");
            assert!((get(&mx.a, row(j), j) + a2 * K_SCALE_J / F_SCALE_N).abs() < 1e-9 * a2.abs() * 1e3, "step {j}");
            // exact at K*, conservative elsewhere
            let ks = model.kinetic_energy(expect[j]);
            assert!((a1 + a2 * ks - model.max_tractive_force(ks)).abs() < 1e-6);
        }
        // below the corner (10 m/s) the tangent at the corner is at least F_t,max: not binding
        let kc = corner_k(model.mass_kg, model.p_max_w, model.f_t_max_n);
        assert!((model.speed(kc) - 10.0).abs() < 1e-12);
        let (a1, a2) = power_tangent(model.mass_kg, model.p_max_w, kc);
        for v in [0.0, 3.0, 7.0, 10.0] {
            assert!(a1 + a2 * model.kinetic_energy(v) >= model.f_t_max_n - 1e-6);
        }
    }

    #[test]
    fn a_step_from_a_stop_starts_from_standstill() {
        let m = ForceModel::default();
        let c = crate::mpc::fixtures::stop_corridor(&[(200.0, 12.0), (200.0, 12.0)], 1.0, 0.5, |_| 0.0);
        let grid = MpcGrid::new(&c, &m, 20.0, 1.0).unwrap();
        let stop = grid.is_stop.iter().position(|&x| x).unwrap();
        let n_h = 4;
        let qp = MpcQp::new(&m, n_h, true, 30_000.0, 200).unwrap();
        let k = stop - 2;
        let kr = vec![m.kinetic_energy(5.0); n_h + 1];
        let mx = qp.matrices(&QpInput { grid: &grid, k_index: k, k0_j: kr[0], k_ref_j: &kr });
        let js = stop - k; // horizon index of the stop node
        // the dynamics row of the step leaving the stop has no K_js term, nor its time cost
        assert_eq!(get(&mx.a, 1 + js, js), 0.0);
        assert_eq!(get(&mx.a, 1 + js - 1, js - 1), -grid.dynamics[k + js - 1].a);
        assert_eq!(get(&mx.p, js, js), 0.0);
        assert_eq!(mx.q[js], 0.0);
        assert!(get(&mx.p, js - 1, js - 1) > 0.0);
    }

    #[test]
    fn a_second_solve_after_update_equals_a_fresh_build() {
        let (model, grid) = graded_grid(0.01);
        for regen in [false, true] {
            let n_h = 25;
            let mut qp = MpcQp::new(&model, n_h, regen, 30_000.0, 200).unwrap();
            let kr1 = vec![model.kinetic_energy(15.0); n_h + 1];
            let s1 = qp.solve(&QpInput { grid: &grid, k_index: 0, k0_j: kr1[0], k_ref_j: &kr1 }, false);
            assert!(s1.usable(), "{:?}", s1.status);
            // different measured state, reference and position: every value block changes
            let kr2: Vec<f64> = (0..=n_h).map(|j| model.kinetic_energy(14.0 + 0.05 * j as f64)).collect();
            let inp2 = QpInput { grid: &grid, k_index: 1, k0_j: model.kinetic_energy(14.2), k_ref_j: &kr2 };
            let s2 = qp.solve(&inp2, false);
            assert_eq!((qp.builds(), qp.updates()), (1, 1), "the second solve must take the update path");
            let mut fresh = MpcQp::new(&model, n_h, regen, 30_000.0, 200).unwrap();
            let s3 = fresh.solve(&inp2, false);
            assert_eq!(fresh.builds(), 1);
            assert!(s2.usable() && s3.usable());
            for (a, b) in s2.k_pred_j.iter().zip(&s3.k_pred_j) {
                assert!((a - b).abs() < 1e-5 * b.abs().max(1.0), "K {a} vs {b}");
            }
            // (beyond the cycle end the padded steps have B = 0 and no cost: their controls are
            // free, so only the real steps are compared)
            let real = grid.n_steps() - 1;
            for (a, b) in s2.controls.iter().zip(&s3.controls).take(real) {
                // 10 N over 20 m is 0.2 kJ of a ~1e4 kJ objective: interior-point tolerance level
                assert!((a.total_n() - b.total_n()).abs() < 10.0, "F {a:?} vs {b:?}");
            }
            assert!((s2.objective_j - s3.objective_j).abs() < 1e-6 * s3.objective_j.abs());
            // and the solution differs from the first one (the update did change the data)
            assert!((s2.k_pred_j[0] - s1.k_pred_j[0]).abs() > 1.0);
        }
    }
}
