//! The driving corridor v_lo(s) ≤ v(s) ≤ v_hi(s) (thesis section 3.3.1, eq. 3.3; chapter 4 and
//! 5 for the bound after a rise).
//!
//! OWNER: corridor helper — `build_corridor` lives here.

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
}
