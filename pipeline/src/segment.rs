//! Segment stage: one trip's raw speed samples → uniformly sampled segments (DESIGN.md
//! "Chapter 3 semantics", point 1; thesis §3.3: the fleet signal is a 20 Hz speed log).
//!
//! Where it sits: `ingest` → **segment** → [`crate::filter`] → [`crate::detect`] →
//! [`crate::aggregate`]; [`crate::chapter3::process_trace`] chains them per trip.
//!
//! Input: a [`Trace`] (samples in input order). Output: `Vec<`[`Segment`]`>` plus
//! [`SegmentCounts`] for the manifest. The rules, in the order they are applied:
//!
//! 1. **Invalid samples are dropped and counted** (not the whole trace): a speed that is NaN or
//!    ±∞ ([`SegmentCounts::invalid_non_finite`]), negative ([`SegmentCounts::invalid_negative`];
//!    `-0.0` is not negative) or above [`SegmentSettings::max_speed_mps`] (60 m/s by default,
//!    [`SegmentCounts::invalid_too_fast`]). The caller decides whether a trace with nothing
//!    usable left is rejected (see [`SegmentCounts::samples_used`]). Dropping happens before
//!    de-duplication, so of two samples with the same timestamp where the first is NaN, the
//!    second (valid) one is kept. A dropped sample leaves a hole in time that is either bridged
//!    by the linear resampling or, if long enough, splits the trip like any other gap.
//! 2. **Stable sort by time.** [`SegmentCounts::out_of_order`] counts the valid samples whose
//!    timestamp is earlier than that of the valid sample before them in input order (one count
//!    per backwards step). Already sorted input is not re-sorted (O(n) check).
//! 3. **Duplicates:** of samples with equal timestamps the first in input order is kept; the
//!    others are counted in [`SegmentCounts::duplicates`].
//! 4. **Gaps:** the trip's median sampling interval `m` is the median of the positive time
//!    steps (numpy convention: mean of the two middle values for an even count). The trip is
//!    split wherever a step is strictly longer than `max(min_gap_s, gap_factor · m)`
//!    (defaults 1 s and 5; [`SegmentCounts::gaps`]).
//! 5. **Resampling:** each piece is resampled linearly onto the uniform grid
//!    `t0 + k·dt`, `k = 0 ..= floor((t_last − t0)/dt)`, where `t0` is its first sample and `dt`
//!    the piece's own median step. The grid never extrapolates past the last sample.
//! 6. **Short pieces** whose resampled duration `(n − 1)·dt` is below `min_segment_s` (10 s)
//!    are dropped and counted ([`SegmentCounts::dropped_short`]; a single isolated sample is
//!    such a piece).
//! 7. **Irregular pieces** whose grid would hold more than [`MAX_GRID_EXPANSION`] (10) times
//!    as many samples as the piece has raw samples (bursts of samples microseconds apart make
//!    the median step tiny) are dropped and counted ([`SegmentCounts::dropped_irregular`]),
//!    which bounds memory by the raw data. Ordinary dropouts (bridged holes shorter than the
//!    gap threshold) stay far below that factor.
//!
//! Cost: O(n) for sorted input (a few linear passes and one O(n) median selection), O(n log n)
//! when a sort is needed; already uniform pieces are copied, not interpolated.

use serde::{Deserialize, Serialize};

use crate::ingest::Trace;
use crate::{Error, Result};

/// A piece whose uniform grid would exceed this many times its raw sample count is dropped
/// as irregular (rule 7 of the module docs).
pub const MAX_GRID_EXPANSION: usize = 10;

/// Settings of the segment stage (DESIGN.md point 1). Defaults are the documented values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentSettings {
    /// Lower bound of the gap threshold, s (default 1.0).
    pub min_gap_s: f64,
    /// A gap is a step longer than `gap_factor` × the trip's median sampling interval
    /// (and longer than `min_gap_s`); default 5.0.
    pub gap_factor: f64,
    /// Resampled segments shorter than this are dropped and counted, s (default 10.0).
    pub min_segment_s: f64,
    /// Samples faster than this are invalid (dropped and counted), m/s (default 60.0).
    pub max_speed_mps: f64,
}

impl Default for SegmentSettings {
    fn default() -> Self {
        Self { min_gap_s: 1.0, gap_factor: 5.0, min_segment_s: 10.0, max_speed_mps: 60.0 }
    }
}

impl SegmentSettings {
    /// Checks that every value is finite and in range (gap and duration ≥ 0, factor > 0,
    /// maximum speed > 0).
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &str, v: f64, req: &str| {
            Err(Error::Usage(format!("segment.{name} must be {req}, got {v}")))
        };
        if !(self.min_gap_s.is_finite() && self.min_gap_s >= 0.0) {
            return bad("min_gap_s", self.min_gap_s, "finite and >= 0");
        }
        if !(self.gap_factor.is_finite() && self.gap_factor > 0.0) {
            return bad("gap_factor", self.gap_factor, "finite and > 0");
        }
        if !(self.min_segment_s.is_finite() && self.min_segment_s >= 0.0) {
            return bad("min_segment_s", self.min_segment_s, "finite and >= 0");
        }
        if !(self.max_speed_mps.is_finite() && self.max_speed_mps > 0.0) {
            return bad("max_speed_mps", self.max_speed_mps, "finite and > 0");
        }
        Ok(())
    }
}

/// One uniformly sampled piece of a trip.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Vehicle identifier (copied from the trace).
    pub vehicle_id: String,
    /// Trip identifier (copied from the trace).
    pub trip_id: String,
    /// Time of sample 0, µs since the Unix epoch (UTC); equals a raw sample's timestamp.
    pub t0_us: i64,
    /// Sampling interval, s (the piece's median raw step), > 0.
    pub dt_s: f64,
    /// Resampled speed, m/s, at `t0 + i·dt`.
    pub speed_mps: Vec<f64>,
}

impl Segment {
    /// Timestamp of sample `i`, µs (rounded to the nearest µs).
    pub fn ts_us(&self, i: usize) -> i64 {
        self.ts_at_us(i as f64)
    }

    /// Timestamp of a fractional sample position, µs (rounded to the nearest µs).
    pub fn ts_at_us(&self, pos: f64) -> i64 {
        self.t0_us.saturating_add(self.offset_us(pos).round() as i64)
    }

    /// Time of (fractional) sample position `i` relative to `t0_us`, µs, unrounded.
    pub fn offset_us(&self, i: f64) -> f64 {
        i * self.dt_s * 1e6
    }

    /// Sampling rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        1.0 / self.dt_s
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.speed_mps.len()
    }

    /// Whether the segment has no samples (never true for stage output).
    pub fn is_empty(&self) -> bool {
        self.speed_mps.is_empty()
    }

    /// Duration `(len − 1)·dt`, s.
    pub fn duration_s(&self) -> f64 {
        self.len().saturating_sub(1) as f64 * self.dt_s
    }
}

/// What the segment stage did to one or more traces (mergeable with `+=`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentCounts {
    /// Raw samples in.
    pub samples_in: u64,
    /// Samples dropped because the speed was NaN or infinite.
    pub invalid_non_finite: u64,
    /// Samples dropped because the speed was negative.
    pub invalid_negative: u64,
    /// Samples dropped because the speed exceeded `max_speed_mps`.
    pub invalid_too_fast: u64,
    /// Valid samples with an earlier timestamp than the valid sample before them.
    pub out_of_order: u64,
    /// Valid samples dropped because an earlier sample (input order) had the same timestamp.
    pub duplicates: u64,
    /// Splits at time gaps.
    pub gaps: u64,
    /// Segments kept.
    pub segments: u64,
    /// Pieces dropped as shorter than `min_segment_s`.
    pub dropped_short: u64,
    /// Raw (valid, de-duplicated) samples inside dropped short pieces.
    pub dropped_short_samples: u64,
    /// Pieces dropped because their timing is too irregular for a uniform grid (rule 7).
    pub dropped_irregular: u64,
    /// Raw samples inside dropped irregular pieces.
    pub dropped_irregular_samples: u64,
    /// Resampled samples in the kept segments.
    pub samples_out: u64,
}

impl SegmentCounts {
    /// All invalid samples.
    pub fn invalid(&self) -> u64 {
        self.invalid_non_finite + self.invalid_negative + self.invalid_too_fast
    }

    /// Raw samples that ended up in a kept segment.
    pub fn samples_used(&self) -> u64 {
        self.samples_in - self.invalid() - self.duplicates - self.dropped_short_samples - self.dropped_irregular_samples
    }
}

impl std::ops::AddAssign<&SegmentCounts> for SegmentCounts {
    fn add_assign(&mut self, o: &SegmentCounts) {
        self.samples_in += o.samples_in;
        self.invalid_non_finite += o.invalid_non_finite;
        self.invalid_negative += o.invalid_negative;
        self.invalid_too_fast += o.invalid_too_fast;
        self.out_of_order += o.out_of_order;
        self.duplicates += o.duplicates;
        self.gaps += o.gaps;
        self.segments += o.segments;
        self.dropped_short += o.dropped_short;
        self.dropped_short_samples += o.dropped_short_samples;
        self.dropped_irregular += o.dropped_irregular;
        self.dropped_irregular_samples += o.dropped_irregular_samples;
        self.samples_out += o.samples_out;
    }
}

impl std::ops::AddAssign for SegmentCounts {
    fn add_assign(&mut self, o: SegmentCounts) {
        *self += &o;
    }
}

/// Median of a non-empty slice (numpy convention: mean of the two middle values for an even
/// length); reorders the slice. O(n).
pub(crate) fn median_in_place(v: &mut [i64]) -> f64 {
    debug_assert!(!v.is_empty());
    let n = v.len();
    let k = n / 2;
    let (lower, mid, _) = v.select_nth_unstable(k);
    let mid = *mid;
    if n % 2 == 1 {
        mid as f64
    } else {
        let below = lower.iter().copied().max().unwrap_or(mid);
        0.5 * (below as f64 + mid as f64)
    }
}

/// Median step of sorted, strictly increasing times, µs (None with < 2 samples).
fn median_step_us(ts: &[i64], scratch: &mut Vec<i64>) -> Option<f64> {
    if ts.len() < 2 {
        return None;
    }
    // Uniform steps (clean logs): the median is that step; no copy, no selection.
    let d0 = ts[1].saturating_sub(ts[0]);
    if ts.windows(2).all(|w| w[1].saturating_sub(w[0]) == d0) {
        return Some(d0 as f64);
    }
    scratch.clear();
    scratch.extend(ts.windows(2).map(|w| w[1].saturating_sub(w[0])));
    Some(median_in_place(scratch))
}

/// Splits one trip into uniformly resampled segments (module docs give the rules).
///
/// Errors only when `trace.ts_us` and `trace.speed_mps` differ in length (an ingest bug) or
/// the settings are invalid. A trace with nothing usable returns no segments and counts that
/// say why.
pub fn segment_trace(trace: &Trace, settings: &SegmentSettings) -> Result<(Vec<Segment>, SegmentCounts)> {
    settings.validate()?;
    if trace.ts_us.len() != trace.speed_mps.len() {
        return Err(Error::Other(format!(
            "trace {}/{}: {} timestamps but {} speeds",
            trace.vehicle_id,
            trace.trip_id,
            trace.ts_us.len(),
            trace.speed_mps.len()
        )));
    }
    let n_in = trace.ts_us.len();
    let mut counts = SegmentCounts { samples_in: n_in as u64, ..Default::default() };

    // 1. drop invalid samples, 2. count backwards steps among valid ones.
    let mut ts: Vec<i64> = Vec::with_capacity(n_in);
    let mut vs: Vec<f64> = Vec::with_capacity(n_in);
    let mut last = i64::MIN;
    for (&t, &v) in trace.ts_us.iter().zip(&trace.speed_mps) {
        if !(v >= 0.0 && v <= settings.max_speed_mps) {
            if !v.is_finite() {
                counts.invalid_non_finite += 1;
            } else if v < 0.0 {
                counts.invalid_negative += 1;
            } else {
                counts.invalid_too_fast += 1;
            }
            continue;
        }
        counts.out_of_order += u64::from(t < last);
        last = t;
        ts.push(t);
        vs.push(v);
    }
    if counts.out_of_order > 0 {
        // stable: equal timestamps keep their input order
        let mut order: Vec<u32> = (0..ts.len() as u32).collect();
        order.sort_by_key(|&i| ts[i as usize]);
        let (ts0, vs0) = (std::mem::take(&mut ts), std::mem::take(&mut vs));
        ts = order.iter().map(|&i| ts0[i as usize]).collect();
        vs = order.iter().map(|&i| vs0[i as usize]).collect();
    }
    // 3. keep the first of equal timestamps.
    let mut w = 0;
    for r in 0..ts.len() {
        if w > 0 && ts[r] == ts[w - 1] {
            continue;
        }
        ts[w] = ts[r];
        vs[w] = vs[r];
        w += 1;
    }
    counts.duplicates = (ts.len() - w) as u64;
    ts.truncate(w);
    vs.truncate(w);

    let mut scratch = Vec::new();
    let mut out = Vec::new();
    let Some(trip_median_us) = median_step_us(&ts, &mut scratch) else {
        if !ts.is_empty() {
            counts.dropped_short += 1;
            counts.dropped_short_samples += ts.len() as u64;
        }
        return Ok((out, counts));
    };
    // 4. split at gaps.
    let threshold_us = (settings.min_gap_s * 1e6).max(settings.gap_factor * trip_median_us);
    let mut bounds = vec![0];
    bounds.extend((1..ts.len()).filter(|&i| ts[i].saturating_sub(ts[i - 1]) as f64 > threshold_us));
    bounds.push(ts.len());
    counts.gaps = (bounds.len() - 2) as u64;
    let single = bounds.len() == 2;
    for b in bounds.windows(2) {
        let (start, end) = (b[0], b[1]);
        let (pts, pvs) = (&ts[start..end], &vs[start..end]);
        let dt_us = if single { Some(trip_median_us) } else { median_step_us(pts, &mut scratch) };
        let resampled = match dt_us {
            Some(dt_us) => resample_piece(pts, pvs, dt_us, settings.min_segment_s),
            None => Piece::Short,
        };
        match resampled {
            Piece::Grid(speed_mps) => {
                let dt_us = dt_us.expect("a grid has a step");
                counts.segments += 1;
                counts.samples_out += speed_mps.len() as u64;
                out.push(Segment {
                    vehicle_id: trace.vehicle_id.clone(),
                    trip_id: trace.trip_id.clone(),
                    t0_us: pts[0],
                    dt_s: dt_us / 1e6,
                    speed_mps,
                });
            }
            Piece::Short => {
                counts.dropped_short += 1;
                counts.dropped_short_samples += (end - start) as u64;
            }
            Piece::Irregular => {
                counts.dropped_irregular += 1;
                counts.dropped_irregular_samples += (end - start) as u64;
            }
        }
    }
    Ok((out, counts))
}

/// What became of one gap-free piece.
enum Piece {
    Grid(Vec<f64>),
    Short,
    Irregular,
}

/// 5.–6.: resamples one gap-free piece (strictly increasing times, ≥ 2 samples) onto the grid
/// `t0 + k·dt_us` (rules 5–7).
fn resample_piece(ts: &[i64], vs: &[f64], dt_us: f64, min_segment_s: f64) -> Piece {
    let t0 = ts[0];
    let span_us = ts[ts.len() - 1].saturating_sub(t0) as f64;
    let n_f = (span_us / dt_us).floor() + 1.0;
    if (n_f - 1.0) * (dt_us / 1e6) < min_segment_s {
        return Piece::Short;
    }
    if n_f > (MAX_GRID_EXPANSION * ts.len()) as f64 {
        return Piece::Irregular;
    }
    let n = n_f as usize;
    // already uniform (the common case for clean logs): the grid is the samples
    if n == ts.len() && dt_us.fract() == 0.0 {
        let d = dt_us as i64;
        if ts.windows(2).all(|w| w[1].saturating_sub(w[0]) == d) {
            return Piece::Grid(vs.to_vec());
        }
    }
    let mut speed = Vec::with_capacity(n);
    let mut j = 0; // ts[j] - t0 <= t < ts[j+1] - t0
    for k in 0..n {
        let t = k as f64 * dt_us;
        while j + 1 < ts.len() && (ts[j + 1].saturating_sub(t0) as f64) <= t {
            j += 1;
        }
        if j + 1 == ts.len() {
            speed.push(vs[j]);
            continue;
        }
        let ta = ts[j].saturating_sub(t0) as f64;
        let tb = ts[j + 1].saturating_sub(t0) as f64;
        let w = (t - ta) / (tb - ta);
        speed.push(vs[j] + w * (vs[j + 1] - vs[j]));
    }
    Piece::Grid(speed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(ts_us: Vec<i64>, speed_mps: Vec<f64>) -> Trace {
        Trace { vehicle_id: "v".into(), trip_id: "t".into(), ts_us, speed_mps }
    }

    fn uniform(n: usize, dt_us: i64, f: impl Fn(usize) -> f64) -> Trace {
        trace((0..n).map(|i| 1_000_000 + i as i64 * dt_us).collect(), (0..n).map(f).collect())
    }

    #[test]
    fn uniform_input_passes_through_unchanged() {
        let tr = uniform(400, 50_000, |i| (i as f64 * 0.1).sin() + 10.0);
        let (segs, c) = segment_trace(&tr, &SegmentSettings::default()).unwrap();
        assert_eq!(segs.len(), 1);
        let s = &segs[0];
        assert_eq!(s.t0_us, 1_000_000);
        assert_eq!(s.dt_s, 0.05);
        assert_eq!(s.speed_mps, tr.speed_mps);
        assert_eq!(s.ts_us(399), 1_000_000 + 399 * 50_000);
        assert_eq!(c.samples_in, 400);
        assert_eq!(c.samples_out, 400);
        assert_eq!(c.samples_used(), 400);
        assert_eq!((c.out_of_order, c.duplicates, c.gaps, c.dropped_short, c.invalid()), (0, 0, 0, 0, 0));
    }

    #[test]
    fn median_is_numpy_median() {
        assert_eq!(median_in_place(&mut [3, 1, 2]), 2.0);
        assert_eq!(median_in_place(&mut [4, 1, 3, 2]), 2.5);
        assert_eq!(median_in_place(&mut [7]), 7.0);
        assert_eq!(median_in_place(&mut [50_000, 50_000, 49_000, 51_000, 50_000, 90_000]), 50_000.0);
    }

    #[test]
    fn jittered_samples_are_interpolated_linearly() {
        // A linear speed ramp sampled with jitter: linear resampling reproduces it exactly
        // (up to rounding) on the median grid.
        let n = 600;
        let ts: Vec<i64> = (0..n).map(|i| i as i64 * 100_000 + if i % 3 == 1 { 7_000 } else { 0 }).collect();
        let vs: Vec<f64> = ts.iter().map(|&t| 2.0 + 0.5 * t as f64 / 1e6).collect();
        let (segs, _) = segment_trace(&trace(ts, vs), &SegmentSettings::default()).unwrap();
        assert_eq!(segs.len(), 1);
        let s = &segs[0];
        // steps are 107 ms, 93 ms, 100 ms in turn: the median is 100 ms
        assert_eq!(s.dt_s, 0.1);
        for (i, v) in s.speed_mps.iter().enumerate() {
            let t_s = (s.ts_us(i) - s.t0_us) as f64 / 1e6;
            assert!((v - (2.0 + 0.5 * t_s)).abs() < 1e-12, "{i}: {v}");
        }
        assert_eq!(s.len(), n);
    }

    #[test]
    fn out_of_order_and_duplicates_are_counted_first_kept() {
        // input order: t = 0, 2, 1, 3, 3(second copy), 4, ... (dt = 50 ms)
        let dt = 50_000;
        let mut ts: Vec<i64> = vec![0, 2 * dt, dt, 3 * dt, 3 * dt];
        let mut vs: Vec<f64> = vec![0.0, 2.0 * 0.1, 0.1, 3.0 * 0.1, 9.9];
        for i in 4..400 {
            ts.push(i * dt);
            vs.push(i as f64 * 0.1);
        }
        // a backwards duplicate: sample at 10·dt again, much later in input order
        ts.push(10 * dt);
        vs.push(55.5);
        let (segs, c) = segment_trace(&trace(ts, vs), &SegmentSettings::default()).unwrap();
        assert_eq!(c.out_of_order, 2);
        assert_eq!(c.duplicates, 2);
        assert_eq!(segs.len(), 1);
        let s = &segs[0].speed_mps;
        assert_eq!(s.len(), 400);
        for (i, v) in s.iter().enumerate() {
            assert_eq!(*v, i as f64 * 0.1, "sample {i}");
        }
        assert_eq!(c.invalid(), 0);
    }

    #[test]
    fn invalid_samples_are_dropped_and_counted() {
        let mut tr = uniform(400, 50_000, |_| 10.0);
        tr.speed_mps[5] = f64::NAN;
        tr.speed_mps[6] = f64::INFINITY;
        tr.speed_mps[7] = -0.5;
        tr.speed_mps[8] = 61.0;
        tr.speed_mps[200] = -0.0; // not negative
        let (segs, c) = segment_trace(&tr, &SegmentSettings::default()).unwrap();
        assert_eq!((c.invalid_non_finite, c.invalid_negative, c.invalid_too_fast), (2, 1, 1));
        assert_eq!(c.invalid(), 4);
        // the 250 ms hole is below the 1 s gap: bridged by interpolation
        assert_eq!(segs.len(), 1);
        assert_eq!(segs[0].len(), 400);
        for (i, &v) in segs[0].speed_mps.iter().enumerate() {
            assert_eq!(v, if i == 200 { 0.0 } else { 10.0 }, "{i}");
        }
        assert_eq!(c.samples_used(), 396);
    }

    #[test]
    fn gaps_split_and_short_pieces_are_dropped() {
        let dt = 50_000i64;
        let mut ts = Vec::new();
        // piece A: 20 s; gap 1.2 s (> max(1 s, 5·50 ms)); piece B: 5 s; gap 2 s; piece C: 12 s
        let mut t = 0;
        for (dur_s, gap_us) in [(20.0, 1_200_000), (5.0, 2_000_000), (12.0, 0)] {
            let n = (dur_s * 20.0) as i64 + 1;
            for _ in 0..n {
                ts.push(t);
                t += dt;
            }
            t += gap_us - dt;
        }
        let vs = vec![5.0; ts.len()];
        let (segs, c) = segment_trace(&trace(ts, vs), &SegmentSettings::default()).unwrap();
        assert_eq!(c.gaps, 2);
        assert_eq!(c.segments, 2);
        assert_eq!(c.dropped_short, 1);
        assert_eq!(c.dropped_short_samples, 101);
        assert_eq!(segs.len(), 2);
        assert!((segs[0].duration_s() - 20.0).abs() < 1e-9);
        assert!((segs[1].duration_s() - 12.0).abs() < 1e-9);
        assert_eq!(segs[1].t0_us, (20 * 1_000_000 + 1_200_000) + 5_000_000 + 2_000_000);
    }

    #[test]
    fn gap_threshold_scales_with_median_interval() {
        // 1 Hz log: steps of 1 s; a 4 s step is not a gap (threshold 5 s), a 6 s step is.
        let mut ts: Vec<i64> = (0..30).map(|i| i * 1_000_000).collect();
        let last = *ts.last().unwrap();
        ts.extend((0..30).map(|i| last + 4_000_000 + i * 1_000_000));
        let last = *ts.last().unwrap();
        ts.extend((0..30).map(|i| last + 6_000_000 + i * 1_000_000));
        let vs = vec![1.0; ts.len()];
        let (segs, c) = segment_trace(&trace(ts, vs), &SegmentSettings::default()).unwrap();
        assert_eq!(c.gaps, 1);
        assert_eq!(segs.len(), 2);
        assert_eq!(segs[0].dt_s, 1.0);
        // the bridged 4 s hole is resampled at 1 s
        assert_eq!(segs[0].len(), 29 + 4 + 29 + 1);
    }

    #[test]
    fn degenerate_traces() {
        let s = SegmentSettings::default();
        let (segs, c) = segment_trace(&trace(vec![], vec![]), &s).unwrap();
        assert!(segs.is_empty());
        assert_eq!(c, SegmentCounts::default());
        let (segs, c) = segment_trace(&trace(vec![5], vec![1.0]), &s).unwrap();
        assert!(segs.is_empty());
        assert_eq!((c.dropped_short, c.dropped_short_samples, c.samples_used()), (1, 1, 0));
        let (segs, c) = segment_trace(&trace(vec![5, 5, 5], vec![f64::NAN, 1.0, 2.0]), &s).unwrap();
        assert!(segs.is_empty());
        assert_eq!((c.invalid_non_finite, c.duplicates, c.dropped_short), (1, 1, 1));
        assert!(segment_trace(&trace(vec![1, 2], vec![1.0]), &s).is_err());
        let bad = SegmentSettings { gap_factor: 0.0, ..s };
        assert!(bad.validate().is_err());
    }

    proptest::proptest! {
        #[test]
        fn shuffled_input_gives_the_same_segments(
            steps in proptest::collection::vec(
                proptest::prop_oneof![20 => 1i64..200_000, 1 => 1_000_000i64..3_000_000], 2..600),
            speeds in proptest::collection::vec(0.0f64..40.0, 600),
            swaps in proptest::collection::vec((0usize..600, 0usize..600), 0..50),
        ) {
            let mut ts = vec![0i64];
            for s in &steps { ts.push(ts.last().unwrap() + s); }
            let vs = speeds[..ts.len()].to_vec();
            let st = SegmentSettings { min_segment_s: 1.0, ..Default::default() };
            let (sorted_segs, sorted_c) = segment_trace(&trace(ts.clone(), vs.clone()), &st).unwrap();
            let (mut ts2, mut vs2) = (ts.clone(), vs.clone());
            for &(i, j) in &swaps {
                let (i, j) = (i % ts.len(), j % ts.len());
                ts2.swap(i, j);
                vs2.swap(i, j);
            }
            let (segs, c) = segment_trace(&trace(ts2.clone(), vs2), &st).unwrap();
            proptest::prop_assert_eq!(&segs, &sorted_segs);
            let backwards = ts2.windows(2).filter(|w| w[1] < w[0]).count() as u64;
            proptest::prop_assert_eq!(c.out_of_order, backwards);
            proptest::prop_assert_eq!(c.duplicates, 0);
            proptest::prop_assert_eq!(SegmentCounts { out_of_order: 0, ..c }, sorted_c);
            let (lo, hi) = vs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
            for seg in &segs {
                proptest::prop_assert!(seg.dt_s > 0.0);
                proptest::prop_assert!(seg.duration_s() >= st.min_segment_s);
                proptest::prop_assert!(ts.contains(&seg.t0_us));
                proptest::prop_assert!(seg.ts_us(seg.len() - 1) <= *ts.last().unwrap());
                // linear interpolation stays inside the raw range
                proptest::prop_assert!(seg.speed_mps.iter().all(|&v| v >= lo && v <= hi));
            }
            proptest::prop_assert_eq!(c.segments + c.dropped_short, c.gaps + 1);
        }
    }

    #[test]
    fn bursts_with_a_tiny_median_step_are_dropped_as_irregular() {
        // pairs of samples 1 µs apart every 100 ms: the median step is 1 µs, the grid would
        // hold 100 000 samples per raw pair
        let ts: Vec<i64> = (0..400).map(|i| (i / 2) * 100_000 + (i % 2)).collect();
        let vs = vec![5.0; ts.len()];
        let (segs, c) = segment_trace(&trace(ts, vs), &SegmentSettings::default()).unwrap();
        assert!(segs.is_empty());
        assert_eq!((c.dropped_irregular, c.dropped_irregular_samples, c.samples_used()), (1, 400, 0));
        // extreme timestamps do not overflow (two samples: their step is the median, no gap)
        let (segs, c) = segment_trace(&trace(vec![i64::MIN, i64::MAX], vec![1.0, 1.0]), &SegmentSettings::default()).unwrap();
        assert_eq!((c.samples_in, c.gaps, segs.len()), (2, 0, 1));
        assert_eq!(segs[0].t0_us, i64::MIN);
        assert!(segs[0].ts_us(1) > i64::MIN);
    }

    #[test]
    fn counts_merge() {
        let a = SegmentCounts { samples_in: 3, duplicates: 1, ..Default::default() };
        let mut b = SegmentCounts { samples_in: 4, gaps: 2, ..Default::default() };
        b += a;
        assert_eq!((b.samples_in, b.duplicates, b.gaps), (7, 1, 2));
    }

    #[test]
    fn settings_serde_defaults_and_unknown_fields() {
        let s: SegmentSettings = serde_json::from_str(r#"{"min_gap_s": 2.0}"#).unwrap();
        assert_eq!(s, SegmentSettings { min_gap_s: 2.0, ..Default::default() });
        assert!(serde_json::from_str::<SegmentSettings>(r#"{"gap": 2.0}"#).is_err());
    }
}
