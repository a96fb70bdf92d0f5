//! The MPC's spatial grid: nodes every ≤ ∆s metres with every stop of the corridor as a node,
//! corridor bounds in kinetic energy at the nodes (K_l, K_u of 4.42c) and the per-step
//! dynamics (4.35), with v_j the exact zero-order-hold convolution of the road grade along the
//! step (sub-steps of the plant's length).

use super::{env_force_n, StepDynamics};
use crate::corridor::Corridor;
use crate::force::ForceModel;

/// Speeds at or below this count as a stop in the corridor (both bounds pinned to 0), m/s.
const STOP_EPS_MPS: f64 = 1e-6;

/// The corridor as a function of s: linear interpolation of the bounds, piecewise-constant
/// reference speed and grade (entry i holds from `s_m[i]` up to `s_m[i + 1]`).
#[derive(Debug, Clone)]
pub struct CorridorLookup {
    corridor: Corridor,
}

impl CorridorLookup {
    /// Checks the corridor's shape (equal lengths, ≥ 2 points, increasing s, v_lo ≤ v_hi).
    pub fn new(corridor: &Corridor) -> crate::Result<Self> {
        let n = corridor.s_m.len();
        if n < 2 {
            return Err(crate::Error::invalid("corridor", format!("needs at least 2 points, got {n}")));
        }
        for (name, len) in [
            ("v_ref_mps", corridor.v_ref_mps.len()),
            ("v_lo_mps", corridor.v_lo_mps.len()),
            ("v_hi_mps", corridor.v_hi_mps.len()),
            ("grade", corridor.grade.len()),
        ] {
            if len != n {
                return Err(crate::Error::invalid(format!("corridor.{name}"), format!("has {len} entries, s_m has {n}")));
            }
        }
        for i in 1..n {
            if !(corridor.s_m[i] > corridor.s_m[i - 1]) {
                return Err(crate::Error::invalid("corridor.s_m", format!("not strictly increasing at index {i}")));
            }
        }
        for i in 0..n {
            let (lo, hi) = (corridor.v_lo_mps[i], corridor.v_hi_mps[i]);
            if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo <= hi + 1e-9) {
                return Err(crate::Error::invalid(
                    "corridor",
                    format!("bounds at s = {} m are not 0 ≤ v_lo ≤ v_hi: [{lo}, {hi}]", corridor.s_m[i]),
                ));
            }
        }
        Ok(CorridorLookup { corridor: corridor.clone() })
    }

    /// The corridor.
    pub fn corridor(&self) -> &Corridor {
        &self.corridor
    }

    /// First and last s, m.
    pub fn range(&self) -> (f64, f64) {
        (self.corridor.s_m[0], *self.corridor.s_m.last().unwrap())
    }

    /// Index i of the cell [s_i, s_{i+1}) holding s (clamped to the grid).
    fn cell(&self, s: f64) -> usize {
        let s_m = &self.corridor.s_m;
        match s_m.partition_point(|&x| x <= s) {
            0 => 0,
            p => (p - 1).min(s_m.len() - 2),
        }
    }

    fn lerp(&self, s: f64, y: &[f64]) -> f64 {
        let i = self.cell(s);
        let (s0, s1) = (self.corridor.s_m[i], self.corridor.s_m[i + 1]);
        let w = ((s - s0) / (s1 - s0)).clamp(0.0, 1.0);
        y[i] + w * (y[i + 1] - y[i])
    }

    /// Altitude at s (linear; 0 when the corridor has no altitude), m.
    pub fn alt_m(&self, s: f64) -> f64 {
        if self.corridor.alt_m.len() == self.corridor.s_m.len() { self.lerp(s, &self.corridor.alt_m) } else { 0.0 }
    }

    /// Lower and upper speed bounds at s, m/s, interpolated linearly in kinetic energy (v²):
    /// a constant deceleration is linear in K over distance, so the corridor's ramps into stops
    /// are exact between its grid points.
    pub fn bounds_mps(&self, s: f64) -> (f64, f64) {
        let sq = |y: &[f64]| {
            let i = self.cell(s);
            let (s0, s1) = (self.corridor.s_m[i], self.corridor.s_m[i + 1]);
            lerp_in_k(y[i], y[i + 1], ((s - s0) / (s1 - s0)).clamp(0.0, 1.0))
        };
        (sq(&self.corridor.v_lo_mps), sq(&self.corridor.v_hi_mps))
    }

    /// Grade at s (piecewise constant).
    pub fn grade(&self, s: f64) -> f64 {
        let s_m = &self.corridor.s_m;
        if s >= *s_m.last().unwrap() {
            return *self.corridor.grade.last().unwrap();
        }
        self.corridor.grade[self.cell(s)]
    }

    /// Reference speed holding at s (piecewise constant), m/s.
    pub fn v_ref_mps(&self, s: f64) -> f64 {
        self.corridor.v_ref_mps[self.cell(s)]
    }

    /// Positions of interior stops (both bounds pinned to 0); a run of zero points counts once,
    /// at its first point.
    pub fn stops_m(&self) -> Vec<f64> {
        let c = &self.corridor;
        let n = c.s_m.len();
        let mut out = Vec::new();
        let mut prev_zero = true; // the start is a node anyway
        for i in 1..n - 1 {
            let zero = c.v_hi_mps[i] <= STOP_EPS_MPS;
            if zero && !prev_zero {
                out.push(c.s_m[i]);
            }
            prev_zero = zero;
        }
        out
    }
}

/// The speed a fraction `w` of the way from speed `a` to `b` when the kinetic energy (v²) changes
/// linearly, as it does under a constant force over distance, m/s.
fn lerp_in_k(a: f64, b: f64, w: f64) -> f64 {
    (a * a + w * (b * b - a * a)).max(0.0).sqrt()
}

/// Largest gap between a bound and its chord inside a step that the grid accepts, m/s
/// (0.5 km/h).
pub const BEND_TOL_MPS: f64 = 0.5 / 3.6;

/// Inserts nodes where the corridor bends away from the chord between two nodes. The QP sees
/// the bounds only at the nodes and the plant moves roughly linearly in K between them, so where
/// v_hi between two nodes lies below their chord (linear in K) — the end of a drop, the bottom
/// of a notch such as a one-metre 10 km/h row of a VECTO cycle — or v_lo above it (the end of a
/// rise), the plant leaves the corridor inside the step (17 km/h at a notch of VECTO Municipal
/// Utility with 20 m nodes). Each pass splits every step at its corridor point of largest gap
/// when that exceeds [`BEND_TOL_MPS`]; at most 8 passes.
fn refine_at_bends(lookup: &CorridorLookup, s_m: &mut Vec<f64>) {
    let c = lookup.corridor();
    for _ in 0..8 {
        let mut add = Vec::new();
        let mut p = 0; // first corridor point not before the step's start
        for w in s_m.windows(2) {
            let (s0, s1) = (w[0], w[1]);
            let ((lo0, hi0), (lo1, hi1)) = (lookup.bounds_mps(s0), lookup.bounds_mps(s1));
            while p < c.s_m.len() && c.s_m[p] <= s0 {
                p += 1;
            }
            let mut worst = (BEND_TOL_MPS, None);
            let mut q = p;
            while q < c.s_m.len() && c.s_m[q] < s1 {
                let x = (c.s_m[q] - s0) / (s1 - s0);
                let gap = (lerp_in_k(hi0, hi1, x) - c.v_hi_mps[q]).max(c.v_lo_mps[q] - lerp_in_k(lo0, lo1, x));
                if gap > worst.0 && c.s_m[q] - s0 >= 0.5 && s1 - c.s_m[q] >= 0.5 {
                    worst = (gap, Some(c.s_m[q]));
                }
                q += 1;
            }
            if let Some(s) = worst.1 {
                add.push(s);
            }
        }
        if add.is_empty() {
            return;
        }
        s_m.extend(add);
        s_m.sort_by(|a, b| a.total_cmp(b));
    }
}

/// The MPC grid over a whole corridor.
#[derive(Debug, Clone)]
pub struct MpcGrid {
    /// Node positions, m (first and last corridor point, every stop, ≤ ∆s apart, and more
    /// where the bounds bend away from the chord between nodes, see [`BEND_TOL_MPS`]).
    pub s_m: Vec<f64>,
    /// Corridor bounds at the nodes, m/s.
    pub v_lo_mps: Vec<f64>,
    pub v_hi_mps: Vec<f64>,
    /// Reference speed holding from each node, m/s.
    pub v_ref_mps: Vec<f64>,
    /// Altitude at the nodes, m.
    pub alt_m: Vec<f64>,
    /// Bounds in kinetic energy K_l, K_u (4.42c), J.
    pub k_lo_j: Vec<f64>,
    pub k_hi_j: Vec<f64>,
    /// Node is a stop (both bounds 0).
    pub is_stop: Vec<bool>,
    /// Per step j (node j → j + 1): m g (sin α + c_r cos α) averaged over the step, N.
    pub env_n: Vec<f64>,
    /// Per step: the dynamics of (4.35) with the step's own length.
    pub dynamics: Vec<StepDynamics>,
    /// The corridor behind the grid (the plant uses its grade; violations are checked on it).
    pub lookup: CorridorLookup,
}

impl MpcGrid {
    /// Builds the grid for the controller's force model; `ds_m` is the longest step and
    /// `avg_step_m` the resolution at which the grade is averaged over a step.
    pub fn new(corridor: &Corridor, model: &ForceModel, ds_m: f64, avg_step_m: f64) -> crate::Result<Self> {
        model.validate()?;
        if !(ds_m.is_finite() && ds_m > 0.0 && avg_step_m.is_finite() && avg_step_m > 0.0) {
            return Err(crate::Error::invalid("ds_m", format!("steps must be > 0, got {ds_m} and {avg_step_m}")));
        }
        let lookup = CorridorLookup::new(corridor)?;
        let (s_first, s_last) = lookup.range();
        let mut breaks = vec![s_first];
        breaks.extend(lookup.stops_m());
        breaks.push(s_last);
        let mut s_m = vec![s_first];
        for w in breaks.windows(2) {
            let len = w[1] - w[0];
            let n = ((len / ds_m) - 1e-9).ceil().max(1.0) as usize;
            for i in 1..=n {
                s_m.push(if i == n { w[1] } else { w[0] + len * i as f64 / n as f64 });
            }
        }
        let stops = lookup.stops_m();
        refine_at_bends(&lookup, &mut s_m);
        let n_nodes = s_m.len();
        let mut grid = MpcGrid {
            v_lo_mps: Vec::with_capacity(n_nodes),
            v_hi_mps: Vec::with_capacity(n_nodes),
            v_ref_mps: Vec::with_capacity(n_nodes),
            alt_m: Vec::with_capacity(n_nodes),
            k_lo_j: Vec::with_capacity(n_nodes),
            k_hi_j: Vec::with_capacity(n_nodes),
            is_stop: Vec::with_capacity(n_nodes),
            env_n: Vec::with_capacity(n_nodes - 1),
            dynamics: Vec::with_capacity(n_nodes - 1),
            s_m,
            lookup,
        };
        for i in 0..n_nodes {
            let s = grid.s_m[i];
            let stop = stops.iter().any(|&x| x == s);
            let (mut lo, mut hi) = grid.lookup.bounds_mps(s);
            if stop {
                (lo, hi) = (0.0, 0.0);
            }
            grid.v_lo_mps.push(lo);
            grid.v_hi_mps.push(hi);
            grid.v_ref_mps.push(grid.lookup.v_ref_mps(s));
            grid.alt_m.push(grid.lookup.alt_m(s));
            grid.k_lo_j.push(model.kinetic_energy(lo));
            grid.k_hi_j.push(model.kinetic_energy(hi));
            grid.is_stop.push(stop);
        }
        for j in 0..n_nodes - 1 {
            let (s0, s1) = (grid.s_m[j], grid.s_m[j + 1]);
            let len = s1 - s0;
            let n = (len / avg_step_m).ceil().max(1.0) as usize;
            let h = len / n as f64;
            let envs: Vec<f64> = (0..n).map(|i| env_force_n(model, grid.lookup.grade(s0 + (i as f64 + 0.5) * h))).collect();
            let env = envs.iter().sum::<f64>() / n as f64;
            grid.env_n.push(env);
            let mut d = StepDynamics::new(model, len, env);
            // v_j of (4.35c) for a grade that varies inside the step: the exact convolution
            // −∫ e^{A_c (∆s − τ)} m g (sin α + c_r cos α)(τ) dτ with the grade constant on each
            // sub-step (what the plant integrates), not the uniform mean: with the mean, a stop
            // reached exactly in the QP's model is overshot by the plant by tens of J when the
            // grade changes inside the step.
            let ac = -model.air_coeff();
            if ac.abs() * len > 1e-12 {
                d.v = -envs
                    .iter()
                    .enumerate()
                    .map(|(i, e)| {
                        let (t0, t1) = (i as f64 * h, (i + 1) as f64 * h);
                        e * ((ac * (len - t0)).exp() - (ac * (len - t1)).exp()) / ac
                    })
                    .sum::<f64>();
            }
            grid.dynamics.push(d);
        }
        Ok(grid)
    }

    /// Number of nodes.
    pub fn n_nodes(&self) -> usize {
        self.s_m.len()
    }

    /// Number of steps (nodes − 1).
    pub fn n_steps(&self) -> usize {
        self.s_m.len() - 1
    }

    /// Length of step j, m.
    pub fn step_len_m(&self, j: usize) -> f64 {
        self.s_m[j + 1] - self.s_m[j]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::fixtures::flat_corridor;

    #[test]
    fn grid_has_stops_as_nodes_and_steps_at_most_ds() {
        let mut c = flat_corridor(1000.0, 15.0, 1.0);
        // a stop at 455 m (not a multiple of 20 m)
        let n = c.s_m.len();
        c.s_m[45] = 455.0;
        c.v_lo_mps[45] = 0.0;
        c.v_hi_mps[45] = 0.0;
        c.v_lo_mps[n - 1] = 0.0;
        c.v_hi_mps[n - 1] = 0.0;
        let m = ForceModel::default();
        let g = MpcGrid::new(&c, &m, 20.0, 1.0).unwrap();
        assert!(g.s_m.contains(&455.0));
        let i = g.s_m.iter().position(|&s| s == 455.0).unwrap();
        assert!(g.is_stop[i] && g.k_hi_j[i] == 0.0);
        for j in 0..g.n_steps() {
            let l = g.step_len_m(j);
            // the corridor jumps between the stops and v_lo = 14 m/s from one point to the next
            // (450–460 m, 990–1000 m), bends the grid refines: steps split there, others regular
            let near_stop = (420.0..=480.0).contains(&g.s_m[j]) || g.s_m[j] >= 960.0;
            assert!(l <= 20.0 + 1e-9 && (l > 19.0 || near_stop), "step {j} at {} has {l} m", g.s_m[j]);
        }
        assert!(g.s_m.contains(&460.0));
        assert_eq!(*g.s_m.last().unwrap(), 1000.0);
    }

    /// A one-metre notch in the upper bound between two 20 m nodes (VECTO Municipal Utility has
    /// a 10 km/h row of 1 m between 64.8 and 27.2 km/h) gets a node of its own, and afterwards
    /// no corridor point lies further from the chord between its nodes than the tolerance.
    #[test]
    fn grid_refines_where_the_bounds_bend() {
        let mut c = flat_corridor(1000.0, 15.0, 1.0);
        let i = c.s_m.iter().position(|&s| s >= 505.0).unwrap();
        let notch = c.s_m[i];
        c.v_hi_mps[i] = 3.0;
        c.v_lo_mps[i] = 2.0;
        let m = ForceModel::default();
        let g = MpcGrid::new(&c, &m, 20.0, 1.0).unwrap();
        assert!(g.s_m.contains(&notch), "no node at the notch {notch}: {:?}", &g.s_m[20..30]);
        assert!((g.v_hi_mps[g.s_m.iter().position(|&s| s == notch).unwrap()] - 3.0).abs() < 1e-9);
        for j in 0..g.n_steps() {
            let (s0, s1) = (g.s_m[j], g.s_m[j + 1]);
            for q in 0..c.s_m.len() {
                if c.s_m[q] > s0 && c.s_m[q] < s1 {
                    let x = (c.s_m[q] - s0) / (s1 - s0);
                    assert!(lerp_in_k(g.v_hi_mps[j], g.v_hi_mps[j + 1], x) - c.v_hi_mps[q] <= BEND_TOL_MPS + 1e-9);
                    assert!(c.v_lo_mps[q] - lerp_in_k(g.v_lo_mps[j], g.v_lo_mps[j + 1], x) <= BEND_TOL_MPS + 1e-9);
                }
            }
        }
        // a flat corridor needs no extra node
        let flat = MpcGrid::new(&flat_corridor(1000.0, 15.0, 1.0), &m, 20.0, 1.0).unwrap();
        assert_eq!(flat.n_nodes(), 51);
    }

    #[test]
    fn step_dynamics_are_the_exact_zoh_of_the_linear_model() {
        // dK/ds = Ac K + F − env integrated finely must equal A K + B F + v (4.34, 4.35).
        let m = ForceModel::default();
        let (k0, f, env, ds) = (2.0e6, 8_000.0, 3_000.0, 20.0);
        let d = StepDynamics::new(&m, ds, env);
        let ac = -m.air_coeff();
        let mut k = k0;
        let n = 20_000;
        let h = ds / n as f64;
        for _ in 0..n {
            let rhs = |k: f64| ac * k + f - env;
            let k1 = rhs(k);
            let k2 = rhs(k + 0.5 * h * k1);
            let k3 = rhs(k + 0.5 * h * k2);
            let k4 = rhs(k + h * k3);
            k += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        assert!((d.next(k0, f) - k).abs() < 1e-6 * k0, "{} vs {k}", d.next(k0, f));
        // closed form of 4.35 written out
        let a = (ac * ds).exp();
        let b = (a / ac) - 1.0 / ac;
        assert!((d.a - a).abs() < 1e-15);
        assert!((d.b - b).abs() < 1e-9);
        assert!((d.v - (-b * env)).abs() < 1e-6);
    }
}
