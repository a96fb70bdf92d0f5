//! Reference cycles v_r(s) (thesis section 3.2): a piecewise-constant target speed over
//! distance with stops, plus road gradient and altitude.
//!
//! OWNER: corridor helper — parsing of VECTO `.vdri` (byte-order mark, sparse rows, stop times),
//! resampling to a distance grid and altitude from the gradient live here.

use serde::{Deserialize, Serialize};

/// A reference cycle on a distance grid. All vectors have the same length; entry i describes
/// the road at `s_m[i]`, and `v_ref_mps[i]` holds from `s_m[i]` up to `s_m[i + 1]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ReferenceCycle {
    /// Name (file stem) for reports.
    pub name: String,
    /// Distance from the start, m, strictly increasing.
    pub s_m: Vec<f64>,
    /// Target speed, m/s (0 at stops).
    pub v_ref_mps: Vec<f64>,
    /// Road grade, rise over run (dimensionless; VECTO gives percent, divide by 100).
    pub grade: Vec<f64>,
    /// Altitude, m, integrated from the grade when the source has none.
    pub alt_m: Vec<f64>,
    /// Stop duration at this point, s (0 where the vehicle does not stop).
    pub stop_s: Vec<f64>,
}
