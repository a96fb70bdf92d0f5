//! Deceleration statistics as the optimiser sees them: dµ(v1, v2) and Σ(v1, v2) per speed-bin
//! pair (thesis eqs. 3.4, 3.5). The pipeline computes them from fleet logs and hands them over
//! as this plain table; the corridor builder looks rates up here.

use serde::{Deserialize, Serialize};

/// One populated (bin1, bin2) pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecelBin {
    /// Index of the start-speed bin: [bin1·w, (bin1+1)·w) km/h.
    pub bin1: u32,
    /// Index of the end-speed bin.
    pub bin2: u32,
    /// Number of decelerations.
    pub count: u64,
    /// Mean deceleration rate dµ, m/s², positive.
    pub dmu_mps2: f64,
    /// Sample standard deviation Σ (ddof 1), m/s²; NaN when count < 2.
    pub sigma_mps2: f64,
}

/// The dµ/Σ table over speed-bin pairs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecelTable {
    /// Bin width, km/h (thesis: 5).
    pub bin_width_kmh: f64,
    /// Speeds at or above this fall into the top bin, km/h (thesis: 90).
    pub top_kmh: f64,
    /// Populated pairs, any order.
    pub bins: Vec<DecelBin>,
}

impl DecelTable {
    /// Number of bins over [0, top).
    pub fn n_bins(&self) -> u32 {
        (self.top_kmh / self.bin_width_kmh).round() as u32
    }

    /// The bin index of a speed in m/s (speeds ≥ top fall in the top bin, negatives in bin 0).
    pub fn bin_of_mps(&self, v_mps: f64) -> u32 {
        let v_kmh = crate::mps_to_kmh(v_mps).max(0.0);
        ((v_kmh / self.bin_width_kmh).floor() as u32).min(self.n_bins().saturating_sub(1))
    }

    /// The populated pair (bin1, bin2), if any.
    pub fn get(&self, bin1: u32, bin2: u32) -> Option<&DecelBin> {
        self.bins.iter().find(|b| b.bin1 == bin1 && b.bin2 == bin2)
    }
}

/// The sample hd-time deceleration statistics for the crate's tests: the CSV twin (stats golden
/// case, 6 decimals) of `sample-data/stats/deceleration_stats.parquet`, which this crate cannot
/// read (no polars).
#[cfg(test)]
pub(crate) fn sample_decel_table() -> DecelTable {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let text = std::fs::read_to_string(root.join("tests/cases/hd-time/expected/deceleration_stats.csv")).unwrap();
    let bins = text
        .lines()
        .skip(1)
        .filter(|l| !l.is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            DecelBin { bin1: f[0].parse().unwrap(), bin2: f[1].parse().unwrap(), count: f[6].parse().unwrap(), dmu_mps2: f[7].parse().unwrap(), sigma_mps2: f[8].parse().unwrap_or(f64::NAN) }
        })
        .collect();
    DecelTable { bin_width_kmh: 5.0, top_kmh: 90.0, bins }
}
