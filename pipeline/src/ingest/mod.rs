//! Ingest: fleet logs (Parquet or MCAP) normalised to speed traces per (vehicle_id, trip_id).
//!
//! OWNERS: stats helper (`parquet`, trip splitting, validation), mcap helper (`mcap`).

/// One trip's raw speed samples as read from a source, before segmentation and resampling.
/// Samples are in input order (sorting and de-duplication happen in the segment stage, which
/// counts them).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// Vehicle identifier.
    pub vehicle_id: String,
    /// Trip identifier within the vehicle.
    pub trip_id: String,
    /// Timestamps, µs since the Unix epoch (UTC).
    pub ts_us: Vec<i64>,
    /// Speed, m/s.
    pub speed_mps: Vec<f64>,
}
pub mod mcap;
