//! Truck models and presets: the chapter 4 force model ([`crate::force::ForceModel`]) and the
//! chapter 5 powertrain (eqs. 5.1–5.13, Table 5.1) with VECTO fuel map, full-load and drag
//! curves, gearbox loss planes, final drive, mass factor, idle fuel and gear-change cost.
//!
//! OWNER: vehicle helper. The signatures below are the pinned contract other modules (dp,
//! heuristic, sim, corridor) code against; bodies are filled by the owner.
//!
//! Conventions: gear 0 is neutral, gears 1..=n_gears() are engaged gears (1 = lowest, highest
//! ratio). Engine speed ω in rad/s, torques in N·m, fuel in g and g/s, grade is rise over run.

use crate::force::ForceModel;
use serde::{Deserialize, Serialize};

/// Names of the built-in presets (TOML files under `sample-data/vehicles/`, compiled in).
pub const PRESETS: &[&str] = &["thesis-ch4", "thesis-ch5", "vecto-40t-longhaul", "vecto-12t-delivery"];

/// A truck: always a force model (chapter 4, and the chassis used by the corridor builder);
/// a powertrain where the preset has one (chapter 5/6 presets).
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// Preset or file name.
    pub name: String,
    /// Point-mass force model (for powertrain presets: derived from the chassis and engine).
    pub force: ForceModel,
    /// Engine, gearbox and chassis of chapter 5; `None` for force-only presets (`thesis-ch4`).
    pub powertrain: Option<Powertrain>,
}

/// The chapter 5 powertrain model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Powertrain {
    // fields are the owner's choice
}

impl Vehicle {
    /// Loads a built-in preset by name, or a TOML file (which may name a `base` preset and
    /// override any field).
    pub fn load(_name_or_path: &str) -> crate::Result<Vehicle> {
        todo!("vehicle helper")
    }

    /// The same vehicle with a different total mass (force model and powertrain).
    pub fn with_mass(self, _mass_kg: f64) -> Vehicle {
        todo!("vehicle helper")
    }
}

impl Powertrain {
    /// Total vehicle mass m, kg.
    pub fn mass_kg(&self) -> f64 {
        todo!()
    }
    /// Wheel radius r_w, m.
    pub fn wheel_radius_m(&self) -> f64 {
        todo!()
    }
    /// Number of engaged gears (gear 0 = neutral not counted).
    pub fn n_gears(&self) -> usize {
        todo!()
    }
    /// γ_g · γ_fd of an engaged gear (gear ≥ 1).
    pub fn total_ratio(&self, _gear: usize) -> f64 {
        todo!()
    }
    /// Engine speed ω = v γ_g γ_fd / r_w for an engaged gear, rad/s.
    pub fn engine_speed_radps(&self, _gear: usize, _v_mps: f64) -> f64 {
        todo!()
    }
    /// ω_min ≤ ω ≤ ω_max (5.12) for an engaged gear; neutral is always feasible.
    pub fn gear_feasible(&self, _gear: usize, _v_mps: f64) -> bool {
        todo!()
    }
    /// Idle, minimum and maximum engine speeds, rad/s.
    pub fn idle_speed_radps(&self) -> f64 {
        todo!()
    }
    pub fn min_speed_radps(&self) -> f64 {
        todo!()
    }
    pub fn max_speed_radps(&self) -> f64 {
        todo!()
    }
    /// Maximum flywheel torque T_max(ω) (full-load curve, limited by P_max), N·m (5.5).
    pub fn max_flywheel_torque_nm(&self, _omega_radps: f64) -> f64 {
        todo!()
    }
    /// Engine drag torque T_d(ω) = d0 + d1 ω (5.6), N·m, positive; the minimum flywheel
    /// torque is −T_d(ω).
    pub fn drag_torque_nm(&self, _omega_radps: f64) -> f64 {
        todo!()
    }
    /// Fuel flow ṁ_f(ω, T_fw) (5.7), g/s; `None` outside the map (never extrapolated);
    /// 0 at T_fw = −T_d(ω) (coasting with gear, 5.9).
    pub fn fuel_rate_gps(&self, _omega_radps: f64, _t_fw_nm: f64) -> Option<f64> {
        todo!()
    }
    /// Idle fuel flow ṁ_f(ω_idle, 0) (5.8), g/s.
    pub fn idle_fuel_rate_gps(&self) -> f64 {
        todo!()
    }
    /// Gearbox loss torque T_gb(ω, T_fw) = k1 ω + k2 |T_fw| + k3 of the gear's plane (5.11),
    /// N·m at the gearbox input; 0 in neutral.
    pub fn gearbox_loss_nm(&self, _gear: usize, _omega_radps: f64, _t_fw_nm: f64) -> f64 {
        todo!()
    }
    /// Wheel torque T_w = (T_fw − T_gb) γ_g γ_fd (5.10), including axle losses if modelled, N·m.
    pub fn wheel_torque_nm(&self, _gear: usize, _omega_radps: f64, _t_fw_nm: f64) -> f64 {
        todo!()
    }
    /// Flywheel torque that gives wheel torque `t_w_nm` in `gear` at `omega` (inverse of
    /// [`Self::wheel_torque_nm`]), N·m.
    pub fn flywheel_torque_for_wheel_nm(&self, _gear: usize, _omega_radps: f64, _t_w_nm: f64) -> f64 {
        todo!()
    }
    /// Mass factor c_m (5.2); gear 0 (neutral) gives γ_g = 0.
    pub fn mass_factor(&self, _gear: usize) -> f64 {
        todo!()
    }
    /// Sum of environmental forces F_env(v, α) (5.3), N, negative when resisting.
    pub fn env_force_n(&self, _v_mps: f64, _grade: f64) -> f64 {
        todo!()
    }
    /// Fuel equivalent of raising the engine speed from ω1 to ω2: I_e (ω2² − ω1²)/2 / e with
    /// e = e_ideal γ_c (5.13), g; 0 when ω2 ≤ ω1.
    pub fn gear_change_fuel_g(&self, _omega1_radps: f64, _omega2_radps: f64) -> f64 {
        todo!()
    }
    /// Time of a gear change τ_g, s.
    pub fn shift_time_s(&self) -> f64 {
        todo!()
    }
    /// Maximum braking force magnitude, N.
    pub fn max_brake_force_n(&self) -> f64 {
        todo!()
    }
}
