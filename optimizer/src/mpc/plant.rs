//! The plant between MPC steps: the nonlinear chapter 4 force model (4.1–4.10) integrated with
//! RK4 over the step, not the QP's linearisation. The commanded forces are held over the step
//! (zero-order hold) but limited along it by the plant's true limits: F_t ≤ F_t,max(K(s)) (4.8)
//! and |F_br| ≤ P_br,max √(m/2K(s)) (4.10), the excess braking going to the friction brakes.
//! The grade is the corridor's own (piecewise constant on its grid). The plant may carry a
//! different mass or rolling resistance than the controller (disturbance study); it talks to
//! the controller in speed, the quantity a truck measures.

use super::grid::CorridorLookup;
use super::qp::Control;
use crate::force::ForceModel;

/// Energy flows of one step or a whole run, J (all ≥ 0 except the state changes).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct EnergyBreakdown {
    /// ∫ F_t ds, the tractive energy in.
    pub traction_j: f64,
    /// γ_r ∫ |F_br| ds, the energy stored by regenerative braking.
    pub regen_j: f64,
    /// traction − regen: the net energy the trip consumed.
    pub net_j: f64,
    /// ∫ |F_a| ds (4.3).
    pub air_j: f64,
    /// ∫ |F_r| ds (4.4).
    pub roll_j: f64,
    /// Braking losses: ∫ |F_bl| + (1 − γ_r)|F_br| ds.
    pub brake_j: f64,
    /// m g Δh, the potential energy gained.
    pub potential_j: f64,
    /// K_end − K_start, the kinetic energy gained (includes K removed at stops, see `stop_j`).
    pub kinetic_j: f64,
    /// Kinetic energy removed by the driver at a stop node when the plant arrives with speed
    /// (counted as a braking loss as well).
    pub stop_j: f64,
}

impl EnergyBreakdown {
    /// Adds another step.
    pub fn add(&mut self, o: &EnergyBreakdown) {
        self.traction_j += o.traction_j;
        self.regen_j += o.regen_j;
        self.net_j += o.net_j;
        self.air_j += o.air_j;
        self.roll_j += o.roll_j;
        self.brake_j += o.brake_j;
        self.potential_j += o.potential_j;
        self.kinetic_j += o.kinetic_j;
        self.stop_j += o.stop_j;
    }

    /// traction − (regen + air + roll + brake + potential + kinetic): 0 up to integration error.
    pub fn balance_residual_j(&self) -> f64 {
        self.traction_j - (self.regen_j + self.air_j + self.roll_j + self.brake_j + self.potential_j + self.kinetic_j)
    }
}

/// Result of advancing the plant over one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantStep {
    /// Speed at the step's end, m/s.
    pub v_end_mps: f64,
    /// Time spent, s.
    pub dt_s: f64,
    /// Energy flows of the step.
    pub energy: EnergyBreakdown,
    /// Mean applied forces over the step (after the plant's limits), N.
    pub applied: Control,
    /// Lowest and highest speed inside the step (sub-step resolution), m/s.
    pub v_min_mps: f64,
    pub v_max_mps: f64,
    /// Worst excursion outside the corridor inside the step, m/s (≥ 0), and the distance spent
    /// outside it by more than `tol`, m.
    pub worst_out_mps: f64,
    pub out_m: f64,
}

/// Speed used for the time of a stalled sub-step, m/s (a vehicle stopped between stops; the
/// corridor violation is reported separately).
const STALL_SPEED_MPS: f64 = 0.1;

/// The nonlinear plant.
#[derive(Debug, Clone)]
pub struct Plant {
    /// The plant's own force model (may differ from the controller's).
    pub model: ForceModel,
    /// RK4 sub-step, m.
    pub step_m: f64,
}

impl Plant {
    /// A plant with its force model and integration sub-step.
    pub fn new(model: ForceModel, step_m: f64) -> crate::Result<Self> {
        model.validate()?;
        if !(step_m.is_finite() && step_m > 0.0) {
            return Err(crate::Error::invalid("plant_step_m", format!("must be > 0, got {step_m}")));
        }
        Ok(Plant { model, step_m })
    }

    /// dK/ds for the held command at kinetic energy k (plant units) on `grade`, and the applied
    /// (limited) forces.
    fn rhs(&self, k: f64, cmd: &Control, grade: f64) -> (f64, Control) {
        let m = &self.model;
        let k = k.max(0.0);
        let f_t = cmd.f_t_n.clamp(0.0, m.max_tractive_force(k));
        let f_br_lim = m.max_regen_force(k);
        let f_br = cmd.f_br_n.clamp(-f_br_lim, 0.0);
        let f_bl = (cmd.f_bl_n.min(0.0) + (cmd.f_br_n.min(0.0) - f_br)).max(-m.f_b_max_n - f_br);
        let applied = Control { f_t_n: f_t, f_br_n: f_br, f_bl_n: f_bl };
        (f_t + f_br + f_bl + m.environment_force(k, grade), applied)
    }

    /// Advances from `s0` at `v0_mps` to `s1` under the held command `cmd`. `tol_mps` is the
    /// corridor tolerance for the in-step excursion bookkeeping.
    pub fn advance(&self, lookup: &CorridorLookup, s0: f64, s1: f64, v0_mps: f64, cmd: &Control, tol_mps: f64) -> PlantStep {
        let m = &self.model;
        let len = s1 - s0;
        let n = (len / self.step_m).ceil().max(1.0) as usize;
        let h = len / n as f64;
        let mut k = m.kinetic_energy(v0_mps.max(0.0));
        let k_start = k;
        let mut e = EnergyBreakdown::default();
        let mut dt = 0.0;
        let mut sum_applied = Control::default();
        let (mut v_min, mut v_max) = (v0_mps, v0_mps);
        let (mut worst, mut out_m) = (0.0f64, 0.0);
        for i in 0..n {
            let sa = s0 + i as f64 * h;
            let grade = lookup.grade(sa + 0.5 * h);
            let f = |k: f64| self.rhs(k, cmd, grade);
            let (d1, ap_a) = f(k);
            let (d2, _) = f(k + 0.5 * h * d1);
            let (d3, _) = f(k + 0.5 * h * d2);
            let (d4, _) = f(k + h * d3);
            let k_raw = k + h / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4);
            let k_new = k_raw.max(0.0);
            let (_, ap_b) = f(k_new);
            // trapezoid for the K-dependent flows, exact for the constant ones
            let ft = 0.5 * (ap_a.f_t_n + ap_b.f_t_n);
            let fbr = 0.5 * (ap_a.f_br_n + ap_b.f_br_n);
            let fbl = 0.5 * (ap_a.f_bl_n + ap_b.f_bl_n);
            let (trac, regen) = (ft * h, -m.gamma_r * fbr * h);
            let (air, roll, pot) = (m.air_coeff() * 0.5 * (k + k_new) * h, -m.rolling_force(grade) * h, -m.grade_force(grade) * h);
            let mut brake = (-fbl - (1.0 - m.gamma_r) * fbr) * h;
            if k_raw < 0.0 && brake > 0.0 {
                // the truck comes to rest inside the sub-step under braking (a plant that brakes
                // harder than the controller expects, e.g. a lighter one): the brakes then hold
                // it and dissipate only what was left, not F_b over the whole sub-step
                brake = (k + trac - regen - air - roll - pot).max(0.0);
            }
            e.traction_j += trac;
            e.regen_j += regen;
            e.brake_j += brake;
            e.air_j += air;
            e.roll_j += roll;
            e.potential_j += pot;
            sum_applied.f_t_n += ft * h;
            sum_applied.f_br_n += fbr * h;
            sum_applied.f_bl_n += fbl * h;
            let (va, vb) = (m.speed(k), m.speed(k_new));
            dt += 2.0 * h / (va + vb).max(2.0 * STALL_SPEED_MPS);
            v_min = v_min.min(vb);
            v_max = v_max.max(vb);
            let (lo, hi) = lookup.bounds_mps(sa + h);
            let out = (lo - vb).max(vb - hi).max(0.0);
            worst = worst.max(out);
            if out > tol_mps {
                out_m += h;
            }
            k = k_new;
        }
        // K may have been clamped at 0 (a stall); the balance then books the difference as kinetic.
        e.kinetic_j = k - k_start;
        // the model's residual after clamping is absorbed by the brake term only when clamped
        e.net_j = e.traction_j - e.regen_j;
        PlantStep {
            v_end_mps: m.speed(k),
            dt_s: dt,
            energy: e,
            applied: Control { f_t_n: sum_applied.f_t_n / len, f_br_n: sum_applied.f_br_n / len, f_bl_n: sum_applied.f_bl_n / len },
            v_min_mps: v_min,
            v_max_mps: v_max,
            worst_out_mps: worst,
            out_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::fixtures::flat_corridor;

    #[test]
    fn coast_down_matches_the_analytic_solution_on_a_flat_road() {
        // dK/ds = −c K − F_r  ⇒  K(s) = (K0 + F_r/c) e^{−cs} − F_r/c
        let m = ForceModel::default();
        let look = CorridorLookup::new(&flat_corridor(1000.0, 20.0, 5.0)).unwrap();
        let plant = Plant::new(m.clone(), 1.0).unwrap();
        let v0 = 20.0;
        let st = plant.advance(&look, 0.0, 200.0, v0, &Control::default(), 0.01);
        let c = m.air_coeff();
        let fr = -m.rolling_force(0.0);
        let k = (m.kinetic_energy(v0) + fr / c) * (-c * 200.0).exp() - fr / c;
        assert!((st.v_end_mps - m.speed(k)).abs() < 1e-9, "{} vs {}", st.v_end_mps, m.speed(k));
        assert!(st.energy.balance_residual_j().abs() < 1e-6 * m.kinetic_energy(v0));
        assert_eq!(st.energy.traction_j, 0.0);
    }

    #[test]
    fn power_limit_is_applied_along_the_step_and_energy_balances() {
        let m = ForceModel::default();
        let look = CorridorLookup::new(&flat_corridor(1000.0, 20.0, 5.0)).unwrap();
        let plant = Plant::new(m.clone(), 1.0).unwrap();
        // command far above the power limit at 15 m/s: applied force is P/v < 25 kN
        let st = plant.advance(&look, 0.0, 20.0, 15.0, &Control { f_t_n: 25_000.0, ..Default::default() }, 0.01);
        assert!(st.applied.f_t_n < m.p_max_w / 15.0 + 1e-6);
        assert!(st.applied.f_t_n > m.p_max_w / st.v_end_mps - 1e-6);
        assert!(st.energy.balance_residual_j().abs() < 1e-3 * st.energy.traction_j, "{:?}", st.energy);
        // regenerative command above P_br/v: the excess goes to the friction brakes
        let mut mr = m.clone();
        mr.gamma_r = 0.7;
        let plant = Plant::new(mr.clone(), 1.0).unwrap();
        let st = plant.advance(&look, 0.0, 20.0, 20.0, &Control { f_br_n: -20_000.0, ..Default::default() }, 0.01);
        assert!(st.applied.f_br_n >= -mr.p_rb_max_w / st.v_end_mps - 1e-6);
        assert!((st.applied.f_b_n() + 20_000.0).abs() < 1e-6);
        assert!(st.energy.balance_residual_j().abs() < 1e-3 * st.energy.brake_j, "{:?}", st.energy);
    }
}
