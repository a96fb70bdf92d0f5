//! Chapter 3 per trip: segment → filter → detect in one call (DESIGN.md "Chapter 3
//! semantics", points 1–5; thesis §3.3). Aggregation (point 6) is left to the caller, which
//! folds [`TraceResult::decelerations`] into a [`crate::aggregate::StatsTable`] and merges the
//! tables of parallel workers.
//!
//! Where it sits: `ingest` yields [`Trace`]s; `corridor stats` calls [`process_trace`] once per
//! trip (in parallel), adds the decelerations to its statistics and the [`TraceCounts`] to the
//! manifest.
//!
//! ```ignore
//! // (run as the unit test `chapter3::tests::doc_example`, to spare a doctest binary)
//! use corridor_pipeline::chapter3::{process_trace, Chapter3Settings};
//! use corridor_pipeline::aggregate::StatsTable;
//! use corridor_pipeline::ingest::Trace;
//!
//! // 60 s at 20 Hz: cruise at 20 m/s, brake at 1 m/s² to 5 m/s, cruise, a small rise
//! let ts_us: Vec<i64> = (0..1200).map(|i| i * 50_000).collect();
//! let speed_mps: Vec<f64> = ts_us.iter().map(|&t| {
//!     let t = t as f64 / 1e6;
//!     if t < 20.0 { 19.5 + 0.025 * t } else if t < 35.0 { 20.0 - (t - 20.0) } else if t < 50.0 { 5.0 } else { 5.0 + 0.2 * (t - 50.0) }
//! }).collect();
//! let trace = Trace { vehicle_id: "truck-1".into(), trip_id: "a".into(), ts_us, speed_mps };
//! let settings = Chapter3Settings::default();
//! let result = process_trace(&trace, &settings, false).unwrap();
//! assert_eq!(result.decelerations.len(), 1);
//! assert!((result.decelerations[0].rate_mps2 - 1.0).abs() < 0.05);
//! let mut table = StatsTable::new(&settings.detect);
//! result.decelerations.iter().for_each(|d| table.add(d));
//! assert_eq!(table.total_count(), 1);
//! ```

use serde::{Deserialize, Serialize};

use crate::detect::{detect_segment, Deceleration, DetectCounts, DetectSettings};
use crate::filter::{filter_segment, FilterCounts, FilterOutcome, FilterSettings};
use crate::ingest::Trace;
use crate::segment::{segment_trace, Segment, SegmentCounts, SegmentSettings};
use crate::Result;

/// All chapter 3 settings (defaults: thesis §3.3 / DESIGN.md). Serialised into the Parquet
/// key-value metadata of the outputs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Chapter3Settings {
    /// Segmentation and resampling.
    pub segment: SegmentSettings,
    /// Low-pass filter.
    pub filter: FilterSettings,
    /// Deceleration detection and binning.
    pub detect: DetectSettings,
}

impl Chapter3Settings {
    /// Validates every part.
    pub fn validate(&self) -> Result<()> {
        self.segment.validate()?;
        self.filter.validate()?;
        self.detect.validate()
    }
}

/// Counts of all three stages for one or more traces (mergeable with `+=`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TraceCounts {
    /// Segmentation.
    pub segment: SegmentCounts,
    /// Filtering.
    pub filter: FilterCounts,
    /// Detection.
    pub detect: DetectCounts,
}

impl TraceCounts {
    /// Segments that reached detection (kept by segmentation and not dropped by the filter).
    pub fn segments_used(&self) -> u64 {
        self.filter.used()
    }

    /// All dropped segments (too short or too irregular for segmentation, or too short for the
    /// filter padding).
    pub fn segments_dropped(&self) -> u64 {
        self.segment.dropped_short + self.segment.dropped_irregular + self.filter.dropped_too_short
    }

    /// Why nothing of the trace(s) reached detection, as a sentence for the manifest; `None`
    /// when at least one segment was used.
    pub fn unusable_reason(&self, settings: &Chapter3Settings) -> Option<String> {
        if self.segments_used() > 0 {
            return None;
        }
        let s = &self.segment;
        if s.samples_in == 0 {
            return Some("no samples".into());
        }
        let invalid = s.invalid();
        if invalid == s.samples_in {
            return Some(format!(
                "all {} samples invalid ({} NaN or infinite, {} negative, {} above {} m/s)",
                s.samples_in, s.invalid_non_finite, s.invalid_negative, s.invalid_too_fast, settings.segment.max_speed_mps
            ));
        }
        if s.segments == 0 {
            return Some(format!(
                "no segment of at least {} s: {} valid samples ({} invalid, {} duplicate timestamps) in {} piece(s) \
                 split at {} gap(s): {} too short, {} too irregular to resample",
                settings.segment.min_segment_s,
                s.samples_in - invalid - s.duplicates,
                invalid,
                s.duplicates,
                s.gaps + 1,
                s.gaps,
                s.dropped_short,
                s.dropped_irregular
            ));
        }
        Some(format!(
            "all {} segment(s) too short for the order-{} filter's edge padding (need more than {} samples)",
            self.filter.dropped_too_short,
            settings.filter.order,
            3 * (settings.filter.order + 1)
        ))
    }
}

impl std::ops::AddAssign<&TraceCounts> for TraceCounts {
    fn add_assign(&mut self, o: &TraceCounts) {
        self.segment += &o.segment;
        self.filter += &o.filter;
        self.detect += &o.detect;
    }
}

impl std::ops::AddAssign for TraceCounts {
    fn add_assign(&mut self, o: TraceCounts) {
        *self += &o;
    }
}

/// A used segment with its filtered speed (for `--emit-filtered`).
#[derive(Debug, Clone, PartialEq)]
pub struct FilteredSegment {
    /// The resampled segment (`speed_mps` is the unfiltered resampled speed).
    pub segment: Segment,
    /// Filtered speed on the same grid, m/s (equal to `segment.speed_mps` when unfiltered).
    pub speed_filtered_mps: Vec<f64>,
    /// `false` when the cut-off was at or above the segment's Nyquist frequency.
    pub filtered: bool,
}

/// Result of one trace.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TraceResult {
    /// Kept decelerations in time order.
    pub decelerations: Vec<Deceleration>,
    /// What each stage did.
    pub counts: TraceCounts,
    /// The used segments with filtered speed, when asked for (`keep_filtered`); else `None`.
    pub filtered: Option<Vec<FilteredSegment>>,
}

/// Runs segment → filter → detect on one trip. `keep_filtered` also returns the used segments
/// with their filtered speed. Errors for invalid settings or a malformed trace (timestamps and
/// speeds of different length); a trace with nothing usable is not an error — its counts say
/// why (`counts.segments_used() == 0`), and the caller decides whether to reject its file.
pub fn process_trace(trace: &Trace, settings: &Chapter3Settings, keep_filtered: bool) -> Result<TraceResult> {
    settings.validate()?;
    let (segments, seg_counts) = segment_trace(trace, &settings.segment)?;
    let mut result = TraceResult {
        counts: TraceCounts { segment: seg_counts, ..Default::default() },
        filtered: keep_filtered.then(Vec::new),
        ..Default::default()
    };
    for segment in segments {
        let outcome = filter_segment(&segment, &settings.filter)?;
        result.counts.filter.record(&outcome);
        let (speed, filtered) = match outcome {
            FilterOutcome::Filtered(v) => (v, true),
            FilterOutcome::UnfilteredNyquist => (segment.speed_mps.clone(), false),
            FilterOutcome::TooShort { .. } => continue,
        };
        detect_segment(&segment, &speed, &settings.detect, &mut result.decelerations, &mut result.counts.detect);
        if let Some(f) = result.filtered.as_mut() {
            f.push(FilteredSegment { segment, speed_filtered_mps: speed, filtered });
        }
    }
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn decel_trace(rate_hz: f64, rate_mps2: f64, v1: f64, v2: f64) -> Trace {
        let dt_us = (1e6 / rate_hz) as i64;
        let ramp_s = (v1 - v2) / rate_mps2;
        let total_s = 30.0 + ramp_s + 30.0;
        let n = (total_s * rate_hz) as i64;
        let ts_us: Vec<i64> = (0..n).map(|i| 1_600_000_000_000_000 + i * dt_us).collect();
        let speed_mps = (0..n)
            .map(|i| {
                let t = i as f64 / rate_hz;
                if t < 20.0 {
                    v1 - 0.5 + 0.5 * (t / 20.0)
                } else if t < 30.0 {
                    v1
                } else if t < 30.0 + ramp_s {
                    v1 - rate_mps2 * (t - 30.0)
                } else if t < 50.0 + ramp_s {
                    v2
                } else {
                    v2 + 0.1 * (t - 50.0 - ramp_s)
                }
            })
            .collect();
        Trace { vehicle_id: "v".into(), trip_id: "t".into(), ts_us, speed_mps }
    }

    #[test]
    fn doc_example() {
        use crate::aggregate::StatsTable;
        let ts_us: Vec<i64> = (0..1200).map(|i| i * 50_000).collect();
        let speed_mps: Vec<f64> = ts_us
            .iter()
            .map(|&t| {
                let t = t as f64 / 1e6;
                if t < 20.0 {
                    19.5 + 0.025 * t
                } else if t < 35.0 {
                    20.0 - (t - 20.0)
                } else if t < 50.0 {
                    5.0
                } else {
                    5.0 + 0.2 * (t - 50.0)
                }
            })
            .collect();
        let trace = Trace { vehicle_id: "truck-1".into(), trip_id: "a".into(), ts_us, speed_mps };
        let settings = Chapter3Settings::default();
        let result = process_trace(&trace, &settings, false).unwrap();
        assert_eq!(result.decelerations.len(), 1);
        assert!((result.decelerations[0].rate_mps2 - 1.0).abs() < 0.05);
        let mut table = StatsTable::new(&settings.detect);
        result.decelerations.iter().for_each(|d| table.add(d));
        assert_eq!(table.total_count(), 1);
    }

    #[derive(serde::Deserialize)]
    struct RefCase {
        trace: RefTrace,
        counts: std::collections::BTreeMap<String, u64>,
        decelerations: Vec<RefDecel>,
    }

    #[derive(serde::Deserialize)]
    struct RefTrace {
        name: String,
        vehicle_id: String,
        trip_id: String,
        t0_us: i64,
        ts_offset_us: Vec<i64>,
        speed_q: Vec<Option<i64>>,
    }

    #[derive(serde::Deserialize)]
    struct RefDecel {
        t_start_us: i64,
        t_end_us: i64,
        t_trim_start_us: i64,
        t_trim_end_us: i64,
        v1_mps: f64,
        v2_mps: f64,
        rate_mps2: f64,
        bin1: u32,
        bin2: u32,
    }

    /// `tests/data/chapter3_vectors.json` (written by `make_chapter3_vectors.py`, an
    /// independent numpy/scipy implementation of the same rules): counts and every kept
    /// deceleration must agree; speeds and rates to 1e-9, trimmed times to ±1 µs (they are
    /// rounded from values that may differ in the last bits), the rest exactly.
    #[test]
    fn matches_numpy_reference() {
        #[derive(serde::Deserialize)]
        struct File {
            cases: Vec<RefCase>,
        }
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/chapter3_vectors.json");
        let file: File = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        assert!(file.cases.len() >= 4);
        let mut total = 0;
        for case in &file.cases {
            let t = &case.trace;
            let trace = Trace {
                vehicle_id: t.vehicle_id.clone(),
                trip_id: t.trip_id.clone(),
                ts_us: t.ts_offset_us.iter().map(|o| t.t0_us + o).collect(),
                speed_mps: t.speed_q.iter().map(|q| q.map_or(f64::NAN, |q| q as f64 / 256.0 / 3.6)).collect(),
            };
            let r = process_trace(&trace, &Chapter3Settings::default(), false).unwrap();
            let (sc, fc) = (&r.counts.segment, &r.counts.filter);
            let got = [
                ("samples_in", sc.samples_in),
                ("invalid_non_finite", sc.invalid_non_finite),
                ("invalid_negative", sc.invalid_negative),
                ("invalid_too_fast", sc.invalid_too_fast),
                ("out_of_order", sc.out_of_order),
                ("duplicates", sc.duplicates),
                ("gaps", sc.gaps),
                ("segments", sc.segments),
                ("dropped_short", sc.dropped_short),
                ("filtered", fc.filtered),
                ("unfiltered_nyquist", fc.unfiltered_nyquist),
                ("dropped_too_short", fc.dropped_too_short),
            ];
            assert_eq!(sc.dropped_irregular, 0, "{}", t.name);
            for (k, v) in got {
                assert_eq!(Some(&v), case.counts.get(k), "{}: count {k}", t.name);
            }
            assert_eq!(r.decelerations.len(), case.decelerations.len(), "{}: decelerations", t.name);
            for (i, (g, e)) in r.decelerations.iter().zip(&case.decelerations).enumerate() {
                let ctx = format!("{} deceleration {i}", t.name);
                assert_eq!((g.t_start_us, g.t_end_us, g.bin1, g.bin2), (e.t_start_us, e.t_end_us, e.bin1, e.bin2), "{ctx}");
                assert!((g.t_trim_start_us - e.t_trim_start_us).abs() <= 1, "{ctx}: {} vs {}", g.t_trim_start_us, e.t_trim_start_us);
                assert!((g.t_trim_end_us - e.t_trim_end_us).abs() <= 1, "{ctx}: {} vs {}", g.t_trim_end_us, e.t_trim_end_us);
                for (name, a, b) in [("v1", g.v1_mps, e.v1_mps), ("v2", g.v2_mps, e.v2_mps), ("rate", g.rate_mps2, e.rate_mps2)] {
                    assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{ctx}: {name} {a} vs {b}");
                }
                assert_eq!(g.is_stop, e.bin2 == 0);
            }
            total += r.decelerations.len();
        }
        assert!(total >= 30, "only {total} decelerations in the reference");
    }

    #[test]
    fn a_constant_deceleration_is_recovered_at_20_hz() {
        let tr = decel_trace(20.0, 0.6, 22.0, 4.0);
        let r = process_trace(&tr, &Chapter3Settings::default(), true).unwrap();
        assert_eq!(r.counts.unusable_reason(&Chapter3Settings::default()), None);
        assert_eq!(r.counts.segment.segments, 1);
        assert_eq!(r.counts.filter.filtered, 1);
        assert_eq!(r.decelerations.len(), 1, "{:?}", r.counts);
        let d = &r.decelerations[0];
        // the filter rounds the corners, the trimmed middle 80 % keeps the slope
        assert!((d.rate_mps2 - 0.6).abs() < 0.01, "{}", d.rate_mps2);
        assert_eq!((d.bin1, d.bin2, d.is_stop), (15, 2, false));
        let f = r.filtered.unwrap();
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].speed_filtered_mps.len(), f[0].segment.len());
        assert!(f[0].filtered);
    }

    #[test]
    fn a_1_hz_log_is_used_unfiltered_and_counted() {
        let tr = decel_trace(1.0, 0.6, 22.0, 4.0);
        let r = process_trace(&tr, &Chapter3Settings::default(), false).unwrap();
        assert_eq!(r.counts.filter.unfiltered_nyquist, 1);
        assert_eq!(r.counts.filter.filtered, 0);
        assert!(r.filtered.is_none());
        assert_eq!(r.decelerations.len(), 1);
        assert!((r.decelerations[0].rate_mps2 - 0.6).abs() < 1e-9);
    }

    #[test]
    fn nothing_usable_is_counted_not_an_error() {
        let tr = Trace { vehicle_id: "v".into(), trip_id: "t".into(), ts_us: vec![0], speed_mps: vec![f64::NAN] };
        let r = process_trace(&tr, &Chapter3Settings::default(), false).unwrap();
        assert_eq!(r.counts.segments_used(), 0);
        assert_eq!(r.counts.segment.invalid_non_finite, 1);
        let d = Chapter3Settings::default();
        assert_eq!(
            r.counts.unusable_reason(&d).unwrap(),
            "all 1 samples invalid (1 NaN or infinite, 0 negative, 0 above 60 m/s)"
        );
        let empty = process_trace(&Trace::default(), &d, false).unwrap();
        assert_eq!(empty.counts.unusable_reason(&d).unwrap(), "no samples");
        let one = Trace { ts_us: vec![7], speed_mps: vec![3.0], ..Trace::default() };
        let r1 = process_trace(&one, &d, false).unwrap();
        assert_eq!(
            r1.counts.unusable_reason(&d).unwrap(),
            "no segment of at least 10 s: 1 valid samples (0 invalid, 0 duplicate timestamps) in 1 piece(s) \
             split at 0 gap(s): 1 too short, 0 too irregular to resample"
        );
        // a 10 s segment at 0.8 Hz with a 0.1 Hz cut-off: kept by segmentation, but its
        // 9 samples are ≤ padlen 9 of an order-2 filter → dropped by the filter stage
        let tr = Trace {
            vehicle_id: "v".into(),
            trip_id: "t".into(),
            ts_us: (0..9).map(|i| i * 1_250_000).collect(),
            speed_mps: vec![3.0; 9],
        };
        let st = Chapter3Settings { filter: FilterSettings { cutoff_hz: 0.1, order: 2 }, ..Default::default() };
        let r = process_trace(&tr, &st, false).unwrap();
        assert_eq!(r.counts.segment.segments, 1);
        assert_eq!(r.counts.filter.dropped_too_short, 1);
        assert_eq!((r.counts.segments_used(), r.counts.segments_dropped()), (0, 1));
        assert_eq!(
            r.counts.unusable_reason(&st).unwrap(),
            "all 1 segment(s) too short for the order-2 filter's edge padding (need more than 9 samples)"
        );
        let mut total = TraceCounts::default();
        total += r.counts;
        total += &r.counts;
        assert_eq!(total.filter.dropped_too_short, 2);
    }

    proptest::proptest! {
        /// Garbage in (shuffled, duplicated, NaN, negative, too fast, gaps): no panic, no
        /// error, and the books balance.
        #[test]
        fn any_trace_is_processed_and_accounted_for(
            samples in proptest::collection::vec(
                (0i64..4_000_000, proptest::prop_oneof![
                    8 => 0.0f64..30.0,
                    1 => proptest::prop_oneof![Just(f64::NAN), Just(-1.0), Just(80.0), Just(f64::INFINITY)],
                ]),
                0..500),
            step_us in proptest::prop_oneof![Just(10_000i64), Just(50_000), Just(1_000_000)],
        ) {
            let trace = Trace {
                vehicle_id: "v".into(),
                trip_id: "t".into(),
                ts_us: samples.iter().map(|s| s.0 / 1000 * step_us).collect(),
                speed_mps: samples.iter().map(|s| s.1).collect(),
            };
            let st = Chapter3Settings::default();
            let r = process_trace(&trace, &st, true).unwrap();
            let c = &r.counts;
            prop_assert_eq!(c.segment.samples_in, samples.len() as u64);
            prop_assert!(c.segment.samples_used() <= c.segment.samples_in);
            prop_assert_eq!(c.segment.segments, c.filter.filtered + c.filter.unfiltered_nyquist + c.filter.dropped_too_short);
            prop_assert_eq!(c.segment.segments + c.segment.dropped_short + c.segment.dropped_irregular,
                if c.segment.samples_in == c.segment.invalid() { 0 } else { c.segment.gaps + 1 });
            prop_assert_eq!(c.detect.kept, r.decelerations.len() as u64);
            prop_assert_eq!(r.filtered.as_ref().map(|f| f.len() as u64), Some(c.segments_used()));
            prop_assert_eq!(c.unusable_reason(&st).is_none(), c.segments_used() > 0);
            for d in &r.decelerations {
                prop_assert!(d.t_start_us < d.t_end_us && d.rate_mps2 > 0.0);
                prop_assert!(d.bin1 >= d.bin2 + 2);
            }
        }
    }

    #[test]
    fn settings_toml_round_trip_and_unknown_fields() {
        let s = Chapter3Settings::default();
        let text = toml::to_string(&s).unwrap();
        let back: Chapter3Settings = toml::from_str(&text).unwrap();
        assert_eq!(back, s);
        let partial: Chapter3Settings = toml::from_str("[filter]\ncutoff_hz = 2.0\n").unwrap();
        assert_eq!(partial.filter.cutoff_hz, 2.0);
        assert_eq!(partial.filter.order, 2);
        assert_eq!(partial.detect, DetectSettings::default());
        assert!(toml::from_str::<Chapter3Settings>("[filter]\ncutof_hz = 2.0\n").is_err());
        assert!(toml::from_str::<Chapter3Settings>("[other]\n").is_err());
        let bad = Chapter3Settings { detect: DetectSettings { trim_fraction: 0.7, ..Default::default() }, ..s };
        assert!(process_trace(&Trace::default(), &bad, false).is_err());
    }
}
