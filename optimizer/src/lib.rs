//! `corridor-optimizer`: the pure numerics of `corridor`, free of any dataframe library.
//!
//! Where it sits in the flow (see the repository README):
//!
//! ```text
//! deceleration_stats ─► stats::DecelTable ─┐
//! reference cycle ────► cycle::ReferenceCycle ─► corridor::build_corridor ─► corridor::Corridor
//! vehicle preset ─────► vehicle::Vehicle (force model ch. 4, powertrain ch. 5) ─┘        │
//!                                                                                         ▼
//!                                  dp (ch. 5) | pmp (ch. 4.3) | mpc (ch. 4.4) | heuristic (ch. 6)
//!                                                                                         │
//!                                                     sim (forward simulation, energy balance)
//! ```
//!
//! Every module takes plain Rust inputs (vectors over distance, SI units) and returns plain
//! Rust outputs; Parquet and CLI live in `corridor-pipeline`. Equation numbers refer to
//! M. Henriksson (Held), *Energy efficient heavy-duty vehicles with a driving corridor*,
//! licentiate thesis, KTH 2017.

pub mod corridor;
pub mod cycle;
pub mod dp;
pub mod energy_dp;
pub mod error;
pub mod force;
pub mod heuristic;
pub mod mpc;
pub mod pmp;
pub mod sim;
pub mod stats;
pub mod vehicle;

pub use error::{Error, Result};

/// Gravitational acceleration used unless a preset says otherwise, m/s².
pub const G_MPS2: f64 = 9.81;

/// km/h → m/s.
#[inline]
pub fn kmh_to_mps(v_kmh: f64) -> f64 {
    v_kmh / 3.6
}

/// m/s → km/h.
#[inline]
pub fn mps_to_kmh(v_mps: f64) -> f64 {
    v_mps * 3.6
}
