//! The run manifest `DIR/manifest.json` of `corridor stats`: every input file with its status
//! (`ok` | `rejected`), the reason of a rejection, warnings, and the counts of every stage
//! (samples, trips, segments, decelerations kept and discarded by reason), plus run totals.
//!
//! It is the answer to "was every file used, and if not, why": a bad file never kills a batch
//! and is never skipped silently — it lands here with its reason, and the exit code says so
//! (0 all used, 3 some rejected).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use crate::chapter3::TraceCounts;

/// Schema tag of the manifest (`corridor.schema` style: `<name>/<version>`).
pub const MANIFEST_SCHEMA: &str = "manifest/1";

/// Status of one input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InputStatus {
    /// The file was read and its trips went into the statistics.
    Ok,
    /// The file was not used; `reason` says why.
    Rejected,
}

/// Counts of one input (or of the whole run). Every sample, segment and deceleration that does
/// not reach the statistics is counted under a named reason; `detail` holds the per-stage counts
/// of [`crate::chapter3::TraceCounts`], the other fields summarise them.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Counts {
    /// Rows (Parquet) or messages (MCAP) read.
    pub rows: u64,
    /// Rows dropped at ingest because their time was null.
    pub rows_time_null: u64,
    /// Trips (vehicle_id, trip_id).
    pub trips: u64,
    /// Trips that yielded no usable segment.
    pub trips_unused: u64,
    /// Samples handed to the chapter 3 stages.
    pub samples: u64,
    /// Samples dropped as invalid (NaN, negative, too fast; see `detail.segment`).
    pub samples_invalid: u64,
    /// Samples dropped because of a duplicated timestamp.
    pub samples_duplicate_ts: u64,
    /// Samples out of time order (sorted, kept).
    pub samples_out_of_order: u64,
    /// Segments kept by segmentation.
    pub segments: u64,
    /// Segments that reached detection.
    pub segments_used: u64,
    /// Segments dropped (shorter than `min_segment_s`, or too short for the filter padding).
    pub segments_dropped: u64,
    /// Segments used unfiltered (cut-off at or above their Nyquist frequency).
    pub segments_unfiltered: u64,
    /// Decelerations kept (in the statistics).
    pub decelerations_kept: u64,
    /// Candidates (local max → next local min) discarded, by reason.
    pub decelerations_discarded: BTreeMap<String, u64>,
    /// Per-stage counts.
    pub detail: TraceCounts,
}

impl Counts {
    /// Counts of one file (or a sum) from its parts; the summary fields are derived from `detail`.
    pub fn new(rows: u64, rows_time_null: u64, trips: u64, trips_unused: u64, detail: TraceCounts) -> Self {
        let s = &detail.segment;
        let d = &detail.detect;
        Counts {
            rows,
            rows_time_null,
            trips,
            trips_unused,
            samples: s.samples_in,
            samples_invalid: s.invalid(),
            samples_duplicate_ts: s.duplicates,
            samples_out_of_order: s.out_of_order,
            segments: s.segments,
            segments_used: detail.segments_used(),
            segments_dropped: detail.segments_dropped(),
            segments_unfiltered: detail.filter.unfiltered_nyquist,
            decelerations_kept: d.kept,
            decelerations_discarded: [("same_bin", d.same_bin), ("adjacent_bin", d.adjacent_bin), ("zero_duration", d.zero_duration)]
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
            detail,
        }
    }

    /// Adds `o` into `self`.
    pub fn add(&mut self, o: &Counts) {
        let mut detail = self.detail;
        detail += &o.detail;
        *self = Counts::new(self.rows + o.rows, self.rows_time_null + o.rows_time_null, self.trips + o.trips, self.trips_unused + o.trips_unused, detail);
    }
}

/// One input file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputEntry {
    /// Path as given or discovered.
    pub path: String,
    /// `parquet` or `mcap`.
    pub format: String,
    /// `ok` or `rejected`.
    pub status: InputStatus,
    /// Why the file was rejected (`None` when ok).
    pub reason: Option<String>,
    /// Things that did not stop the file from being used (invalid samples dropped, trips unused).
    pub warnings: Vec<String>,
    /// Counts of this file.
    pub counts: Counts,
}

/// The manifest of one `corridor stats` run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// [`MANIFEST_SCHEMA`].
    pub schema: String,
    /// Tool version.
    pub corridor_version: String,
    /// Settings used (ingest and chapter 3).
    pub settings: serde_json::Value,
    /// Digest of the inputs (see `commands::stats` for its definition).
    pub input_digest: String,
    /// For `--merge`: the merged stats directories; empty otherwise.
    pub merged_from: Vec<String>,
    /// Inputs in discovery order.
    pub inputs: Vec<InputEntry>,
    /// Sum of the counts over all inputs.
    pub totals: Counts,
    /// Number of inputs used.
    pub inputs_ok: u64,
    /// Number of inputs rejected.
    pub inputs_rejected: u64,
    /// Output files written (names inside the output directory).
    pub outputs: Vec<String>,
}

impl Manifest {
    /// The entry of a path, if any.
    pub fn entry(&self, path: &str) -> Option<&InputEntry> {
        self.inputs.iter().find(|e| e.path == path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The schema declaration in `corridor-schemas` (TABLES.md) lists exactly the serialised keys.
    #[test]
    fn entry_keys_match_the_schema() {
        let e = InputEntry {
            path: "a".into(),
            format: "parquet".into(),
            status: InputStatus::Rejected,
            reason: Some("r".into()),
            warnings: vec![],
            counts: Counts::default(),
        };
        let v = serde_json::to_value(&e).unwrap();
        let mut keys: Vec<String> = Vec::new();
        for (k, val) in v.as_object().unwrap() {
            if k == "counts" {
                keys.extend(val.as_object().unwrap().keys().map(|c| format!("counts.{c}")));
            } else {
                keys.push(k.clone());
            }
        }
        keys.sort();
        let mut want: Vec<String> = corridor_schemas::MANIFEST_INPUT.names().iter().map(|s| s.to_string()).collect();
        want.sort();
        assert_eq!(keys, want);
        assert_eq!(v["status"], "rejected");
    }

    #[test]
    fn counts_add_recomputes_the_summary() {
        let mut d = TraceCounts::default();
        d.segment.samples_in = 10;
        d.segment.invalid_negative = 2;
        d.detect.kept = 3;
        d.detect.adjacent_bin = 1;
        let mut a = Counts::new(10, 1, 1, 0, d);
        a.add(&Counts::new(5, 0, 2, 1, d));
        assert_eq!((a.rows, a.rows_time_null, a.trips, a.trips_unused), (15, 1, 3, 1));
        assert_eq!((a.samples, a.samples_invalid, a.decelerations_kept), (20, 4, 6));
        assert_eq!(a.decelerations_discarded["adjacent_bin"], 2);
    }
}
