//! The force model of thesis chapter 4 (eqs. 4.1–4.10), with kinetic energy K(s) as the state and
//! position s as the independent variable:
//!
//! dK/ds = F_t + F_b + F_w(s, K) + F_g(s)                       (4.1)
//! F_w   = F_a(K) + F_r(s),  F_a = −ρ A_f c_d K / m,  F_r = −m g c_r cos α   (4.2–4.4)
//! F_g   = −m g sin α                                           (4.5)
//! 0 ≤ F_t ≤ F_t,max(K) = min(F_t,max, P_max √(m / 2K))          (4.6a, 4.8)
//! F_b,max ≤ F_b ≤ 0                                            (4.6b)
//! F_b = F_br + F_bl,  F_br,max(K) = −P_br,max √(m / 2K) ≤ F_br ≤ 0   (4.9–4.10)
//!
//! Forces are signed along the direction of travel (resistances negative). Braking limits are
//! stored as positive magnitudes (`f_b_max_n`, `p_rb_max_w`) and applied with a minus sign.
//! Road slope enters as the grade (rise over run); α = atan(grade).

use serde::{Deserialize, Serialize};

/// Parameters of the chapter 4 point-mass model; defaults are Table 4.1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ForceModel {
    /// Vehicle mass m, kg.
    pub mass_kg: f64,
    /// Maximum tractive power P_max, W.
    pub p_max_w: f64,
    /// Maximum tractive force F_t,max, N.
    pub f_t_max_n: f64,
    /// Maximum braking force magnitude |F_b,max|, N.
    pub f_b_max_n: f64,
    /// Air drag coefficient c_d.
    pub cd: f64,
    /// Air density ρ, kg/m³.
    pub rho_kg_m3: f64,
    /// Frontal area A_f, m².
    pub af_m2: f64,
    /// Rolling resistance coefficient c_r.
    pub cr: f64,
    /// Gravitational acceleration g, m/s².
    pub g_mps2: f64,
    /// Ratio of regeneration γ_r (stored / converted braking energy).
    pub gamma_r: f64,
    /// Maximum regenerative braking power |P_br,max|, W.
    pub p_rb_max_w: f64,
}

impl Default for ForceModel {
    /// Table 4.1 of the thesis.
    fn default() -> Self {
        ForceModel {
            mass_kg: 26_000.0,
            p_max_w: 250_000.0,
            f_t_max_n: 25_000.0,
            f_b_max_n: 100_000.0,
            cd: 0.5,
            rho_kg_m3: 1.3,
            af_m2: 10.0,
            cr: 0.006,
            g_mps2: crate::G_MPS2,
            gamma_r: 0.7,
            p_rb_max_w: 100_000.0,
        }
    }
}

/// Rolling and gravitational force of one grade ([`ForceModel::slope_forces`]), N.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlopeForces {
    /// F_r = −m g c_r cos α (4.4).
    pub rolling_n: f64,
    /// F_g = −m g sin α (4.5).
    pub grade_n: f64,
}

impl ForceModel {
    /// Checks every parameter for its physical domain.
    pub fn validate(&self) -> crate::Result<()> {
        let positive = [
            ("mass_kg", self.mass_kg),
            ("p_max_w", self.p_max_w),
            ("f_t_max_n", self.f_t_max_n),
            ("f_b_max_n", self.f_b_max_n),
            ("g_mps2", self.g_mps2),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::Error::invalid(name, format!("must be finite and > 0, got {v}")));
            }
        }
        let non_negative = [
            ("cd", self.cd),
            ("rho_kg_m3", self.rho_kg_m3),
            ("af_m2", self.af_m2),
            ("cr", self.cr),
            ("p_rb_max_w", self.p_rb_max_w),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(crate::Error::invalid(name, format!("must be finite and >= 0, got {v}")));
            }
        }
        if !(0.0..=1.0).contains(&self.gamma_r) {
            return Err(crate::Error::invalid("gamma_r", format!("must be in [0, 1], got {}", self.gamma_r)));
        }
        Ok(())
    }

    /// Kinetic energy K = m v² / 2 (3.1), J.
    #[inline]
    pub fn kinetic_energy(&self, v_mps: f64) -> f64 {
        0.5 * self.mass_kg * v_mps * v_mps
    }

    /// Speed from kinetic energy, v = √(2K/m), m/s (K clamped at 0).
    #[inline]
    pub fn speed(&self, k_j: f64) -> f64 {
        (2.0 * k_j.max(0.0) / self.mass_kg).sqrt()
    }

    /// The ρ A_f c_d / m factor of the air force, so that F_a = −air_coeff · K (4.3), 1/m.
    #[inline]
    pub fn air_coeff(&self) -> f64 {
        self.rho_kg_m3 * self.af_m2 * self.cd / self.mass_kg
    }

    /// Air force F_a(K) = −ρ A_f c_d K / m (4.3), N.
    #[inline]
    pub fn air_force(&self, k_j: f64) -> f64 {
        -self.air_coeff() * k_j
    }

    /// Rolling force F_r = −m g c_r cos α (4.4), N.
    #[inline]
    pub fn rolling_force(&self, grade: f64) -> f64 {
        let alpha = grade.atan();
        -self.mass_kg * self.g_mps2 * self.cr * alpha.cos()
    }

    /// Gravitational force F_g = −m g sin α (4.5), N.
    #[inline]
    pub fn grade_force(&self, grade: f64) -> f64 {
        let alpha = grade.atan();
        -self.mass_kg * self.g_mps2 * alpha.sin()
    }

    /// The forces of the road on a grade, rolling (4.4) and gravity (4.5), computed once for
    /// all the evaluations of [`ForceModel::environment_force_on`] on it (the arctangent, sine
    /// and cosine were two thirds of the optimisers' time when taken per evaluation).
    #[inline]
    pub fn slope_forces(&self, grade: f64) -> SlopeForces {
        SlopeForces { rolling_n: self.rolling_force(grade), grade_n: self.grade_force(grade) }
    }

    /// F_w + F_g on a grade whose [`SlopeForces`] are given: bit for bit
    /// [`ForceModel::environment_force`] on that grade, N.
    #[inline]
    pub fn environment_force_on(&self, k_j: f64, slope: SlopeForces) -> f64 {
        self.air_force(k_j) + slope.rolling_n + slope.grade_n
    }

    /// F_w + F_g: every force that is not controlled (4.2 + 4.5), N.
    #[inline]
    pub fn environment_force(&self, k_j: f64, grade: f64) -> f64 {
        self.environment_force_on(k_j, self.slope_forces(grade))
    }

    /// Maximum tractive force F_t,max(K) = min(F_t,max, P_max √(m/2K)) (4.8), N.
    #[inline]
    pub fn max_tractive_force(&self, k_j: f64) -> f64 {
        if k_j <= 0.0 {
            return self.f_t_max_n;
        }
        self.f_t_max_n.min(self.p_max_w * (self.mass_kg / (2.0 * k_j)).sqrt())
    }

    /// Maximum regenerative braking force magnitude P_br,max √(m/2K) (4.10), N, capped by the
    /// total braking force limit.
    #[inline]
    pub fn max_regen_force(&self, k_j: f64) -> f64 {
        if k_j <= 0.0 {
            return self.f_b_max_n;
        }
        self.f_b_max_n.min(self.p_rb_max_w * (self.mass_kg / (2.0 * k_j)).sqrt())
    }

    /// Steady-state time weight that makes speed `v_mps` optimal, β = ρ A_f c_d v³ (4.14), W.
    #[inline]
    pub fn beta_for_speed(&self, v_mps: f64) -> f64 {
        self.rho_kg_m3 * self.af_m2 * self.cd * v_mps.powi(3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The optimisers take the slope's forces once per interval; the results must not move by a
    /// bit (golden files, and bisections that branch on the last digit).
    #[test]
    fn slope_forces_give_the_environment_force_bit_for_bit() {
        let f = ForceModel::default();
        for g in [-0.087, -0.031, -1e-4, 0.0, 2.5e-3, 0.048, 0.12] {
            let s = f.slope_forces(g);
            assert_eq!(s.rolling_n.to_bits(), f.rolling_force(g).to_bits());
            assert_eq!(s.grade_n.to_bits(), f.grade_force(g).to_bits());
            for k in [0.0, 1.0, 3.7e5, 8.1e6] {
                let direct = f.air_force(k) + f.rolling_force(g) + f.grade_force(g);
                assert_eq!(f.environment_force_on(k, s).to_bits(), direct.to_bits(), "grade {g}, K {k}");
                assert_eq!(f.environment_force(k, g).to_bits(), direct.to_bits());
            }
        }
    }

    #[test]
    fn table_4_1_defaults_validate() {
        ForceModel::default().validate().unwrap();
    }

    #[test]
    fn air_force_matches_half_rho_a_cd_v2() {
        let m = ForceModel::default();
        let v = 20.0;
        let k = m.kinetic_energy(v);
        let expect = -0.5 * 1.3 * 10.0 * 0.5 * v * v;
        assert!((m.air_force(k) - expect).abs() < 1e-9);
        assert!((m.speed(k) - v).abs() < 1e-12);
    }

    #[test]
    fn tractive_force_is_power_limited_above_corner_speed() {
        let m = ForceModel::default();
        // corner speed P/F = 10 m/s
        assert_eq!(m.max_tractive_force(m.kinetic_energy(5.0)), 25_000.0);
        let f = m.max_tractive_force(m.kinetic_energy(20.0));
        assert!((f - 12_500.0).abs() < 1e-6);
    }

    #[test]
    fn beta_makes_speed_stationary() {
        // d/dK [air_coeff K + β √(m/2) K^{-1/2}] = 0 at K(v)  (4.13)
        let m = ForceModel::default();
        let v = 15.0;
        let beta = m.beta_for_speed(v);
        let k = m.kinetic_energy(v);
        let d = m.air_coeff() - beta * (m.mass_kg / 2.0).sqrt() * 0.5 * k.powf(-1.5);
        assert!(d.abs() < 1e-12, "{d}");
    }
}
