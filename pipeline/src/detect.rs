//! Detect stage: decelerations in a filtered speed signal, 10 % trimmed, binned (DESIGN.md
//! "Chapter 3 semantics", points 3–5; thesis §3.3: a deceleration runs from a local maximum
//! to a local minimum of the velocity, the top and bottom 10 % of the change in speed are not
//! part of it, 5 km/h bins over 0–90 km/h, a drop into the adjacent bin is not a
//! deceleration; the binned rates feed dµ(v1, v2) and Σ(v1, v2), eqs. 3.4–3.5).
//!
//! Where it sits: [`crate::filter`] → **detect** → [`crate::aggregate`]. Input: one segment's
//! grid (`t0_us`, `dt_s`) and its filtered speed. Output: `Vec<`[`Deceleration`]`>` (the
//! `decelerations` table) and [`DetectCounts`].
//!
//! Rules:
//!
//! 1. **Extrema.** The signal is collapsed into runs of equal values, each run represented by
//!    its first sample. A run is a local maximum if both neighbouring runs are lower, a local
//!    minimum if both are higher (strict). The runs containing the first and the last sample
//!    are never extrema (we cannot see the signal beyond the segment). Maxima and minima
//!    therefore alternate.
//! 2. **Decelerations.** Each local maximum (index `i`, speed `v1`) pairs with the next local
//!    minimum (index `j`, speed `v2`); `drop = v1 − v2 > 0`. `t_start_us`/`t_end_us` are the
//!    grid times of `i` and `j`.
//! 3. **Trimming.** With `f = trim_fraction` (0.1), the levels are `v_hi = v1 − f·drop` and
//!    `v_lo = v2 + f·drop`. Between a maximum and the next minimum the speed is non-increasing,
//!    so each level is crossed once ("first crossing after the maximum" and "last crossing
//!    before the minimum" are the same instant); on a plateau lying exactly at a level we take the *first*
//!    time the speed reaches the level after the maximum (the rise-time convention of control
//!    engineering, which the thesis cites), for both levels. The crossing time is interpolated
//!    linearly between the last sample above the level and the first at or below it. Then
//!    `rate_mps2 = (1 − 2f)·drop / (t(v_lo) − t(v_hi))`, positive. A non-positive or
//!    non-finite duration is discarded as [`DetectCounts::zero_duration`] (only possible for
//!    `f` near 0.5).
//! 4. **Bins.** `bin(v) = min(floor(3.6·v / bin_width_kmh), n − 1)` with
//!    `n = round(top_kmh / bin_width_kmh)` (18): speeds ≥ `top_kmh` fall in the top bin,
//!    negative speeds (filter undershoot near a stop) in bin 0 — the same rule as
//!    [`corridor_optimizer::stats::DecelTable::bin_of_mps`].
//! 5. **Keep rule.** Kept when `bin1 − bin2 ≥ min_bin_gap` (2). Otherwise discarded as
//!    [`DetectCounts::same_bin`] (`bin1 = bin2`, e.g. both above 90 km/h) or
//!    [`DetectCounts::adjacent_bin`] (`0 < bin1 − bin2 < min_bin_gap`).
//!    A stop is a kept deceleration with `bin2 = 0` (below 5 km/h).
//!
//! Cost: one pass over the segment (the trimming scans are over disjoint index ranges).

use serde::{Deserialize, Serialize};

use crate::segment::Segment;
use crate::{Error, Result};

/// Settings of the detect stage (DESIGN.md points 3–5). Defaults: thesis §3.3.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectSettings {
    /// Bin width, km/h (default 5.0).
    pub bin_width_kmh: f64,
    /// Speeds at or above this fall in the top bin, km/h (default 90.0).
    pub top_kmh: f64,
    /// Fraction of the drop trimmed at each end (default 0.1), in [0, 0.5).
    pub trim_fraction: f64,
    /// Minimum `bin1 − bin2` for a kept deceleration (default 2: adjacent bins are not a
    /// deceleration), ≥ 1.
    pub min_bin_gap: u32,
}

impl Default for DetectSettings {
    fn default() -> Self {
        Self { bin_width_kmh: 5.0, top_kmh: 90.0, trim_fraction: 0.1, min_bin_gap: 2 }
    }
}

impl DetectSettings {
    /// Checks ranges: width > 0, top ≥ width and a whole number of bins, trim in [0, 0.5),
    /// `min_bin_gap ≥ 1`.
    pub fn validate(&self) -> Result<()> {
        let w = self.bin_width_kmh;
        if !(w.is_finite() && w > 0.0) {
            return Err(Error::Usage(format!("detect.bin_width_kmh must be finite and > 0, got {w}")));
        }
        let nb = self.top_kmh / w;
        if !(self.top_kmh.is_finite() && nb >= 1.0 && (nb - nb.round()).abs() < 1e-9) {
            return Err(Error::Usage(format!(
                "detect.top_kmh must be a positive multiple of bin_width_kmh ({w}), got {}",
                self.top_kmh
            )));
        }
        if !(self.trim_fraction >= 0.0 && self.trim_fraction < 0.5) {
            return Err(Error::Usage(format!("detect.trim_fraction must be in [0, 0.5), got {}", self.trim_fraction)));
        }
        if self.min_bin_gap == 0 {
            return Err(Error::Usage("detect.min_bin_gap must be >= 1".into()));
        }
        Ok(())
    }

    /// Number of bins over [0, top).
    pub fn n_bins(&self) -> u32 {
        (self.top_kmh / self.bin_width_kmh).round() as u32
    }

    /// Bin index of a speed in m/s (rule 4 of the module docs).
    pub fn bin_of_mps(&self, v_mps: f64) -> u32 {
        let v_kmh = corridor_optimizer::mps_to_kmh(v_mps).max(0.0);
        ((v_kmh / self.bin_width_kmh).floor() as u32).min(self.n_bins().saturating_sub(1))
    }

    /// Lower edge of a bin, km/h.
    pub fn bin_lo_kmh(&self, bin: u32) -> f64 {
        bin as f64 * self.bin_width_kmh
    }

    /// Nominal upper edge of a bin, km/h (the top bin also holds every speed ≥ `top_kmh`).
    pub fn bin_hi_kmh(&self, bin: u32) -> f64 {
        (bin + 1) as f64 * self.bin_width_kmh
    }
}

/// One kept deceleration (a row of the `decelerations` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Deceleration {
    /// Vehicle identifier.
    pub vehicle_id: String,
    /// Trip identifier.
    pub trip_id: String,
    /// Time of the local maximum, µs UTC.
    pub t_start_us: i64,
    /// Time of the local minimum, µs UTC.
    pub t_end_us: i64,
    /// Time the speed crosses `v1 − f·drop`, µs UTC (rounded).
    pub t_trim_start_us: i64,
    /// Time the speed crosses `v2 + f·drop`, µs UTC (rounded).
    pub t_trim_end_us: i64,
    /// Filtered speed at the local maximum, m/s.
    pub v1_mps: f64,
    /// Filtered speed at the local minimum, m/s.
    pub v2_mps: f64,
    /// Trimmed mean deceleration `(1 − 2f)·drop / (t_trim_end − t_trim_start)`, m/s², > 0
    /// (computed from the unrounded crossing times).
    pub rate_mps2: f64,
    /// Start-speed bin.
    pub bin1: u32,
    /// End-speed bin.
    pub bin2: u32,
    /// `bin2 == 0`: a deceleration to a stop.
    pub is_stop: bool,
}

/// What the detect stage did (mergeable with `+=`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectCounts {
    /// Local maximum → next local minimum pairs examined.
    pub candidates: u64,
    /// Kept decelerations.
    pub kept: u64,
    /// Kept decelerations to a stop (`bin2 = 0`).
    pub stops: u64,
    /// Discarded: start and end in the same bin.
    pub same_bin: u64,
    /// Discarded: end bin adjacent to the start bin (`0 < bin1 − bin2 < min_bin_gap`).
    pub adjacent_bin: u64,
    /// Discarded: trimmed duration not positive and finite.
    pub zero_duration: u64,
}

impl DetectCounts {
    /// All discarded candidates.
    pub fn discarded(&self) -> u64 {
        self.same_bin + self.adjacent_bin + self.zero_duration
    }
}

impl std::ops::AddAssign<&DetectCounts> for DetectCounts {
    fn add_assign(&mut self, o: &DetectCounts) {
        self.candidates += o.candidates;
        self.kept += o.kept;
        self.stops += o.stops;
        self.same_bin += o.same_bin;
        self.adjacent_bin += o.adjacent_bin;
        self.zero_duration += o.zero_duration;
    }
}

impl std::ops::AddAssign for DetectCounts {
    fn add_assign(&mut self, o: DetectCounts) {
        *self += &o;
    }
}

/// Kind of a local extremum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Extremum {
    /// Strict local maximum.
    Max,
    /// Strict local minimum.
    Min,
}

/// Strict local extrema over interior samples (rule 1): `(index, kind)` in increasing index,
/// alternating kinds; a plateau is reported at its first sample.
pub fn local_extrema(v: &[f64]) -> Vec<(usize, Extremum)> {
    let mut out = Vec::new();
    // runs as (first index, value), walked with a window of three
    let mut prev: Option<(usize, f64)> = None; // run before `cur`
    let mut cur: Option<(usize, f64)> = None;
    for (i, &x) in v.iter().enumerate() {
        match cur {
            Some((_, c)) if c == x => continue,
            _ => {}
        }
        if let (Some((_, p)), Some((ci, c))) = (prev, cur) {
            // `cur` is complete and has neighbours on both sides; it never holds sample 0
            // (the first run has no `prev`) and is not the last run (x follows it)
            if p < c && x < c {
                out.push((ci, Extremum::Max));
            } else if p > c && x > c {
                out.push((ci, Extremum::Min));
            }
        }
        prev = cur;
        cur = Some((i, x));
    }
    out
}

/// Time (fractional sample position) at which the non-increasing `v[from..=to]` first reaches
/// `level` (≤ v[from] assumed; returns `from` when v[from] ≤ level).
fn first_crossing(v: &[f64], from: usize, to: usize, level: f64) -> f64 {
    if v[from] <= level {
        return from as f64;
    }
    for k in from + 1..=to {
        if v[k] <= level {
            let (a, b) = (v[k - 1], v[k]);
            return (k - 1) as f64 + (a - level) / (a - b);
        }
    }
    to as f64 // unreachable for level ≥ v[to]
}

/// Detects the decelerations of one segment in its filtered speed `speed_filtered_mps` (same
/// grid as `segment`; pass `&segment.speed_mps` for an unfiltered segment). Kept ones are
/// appended to `out`, every candidate is counted in `counts`.
///
/// Panics if the lengths differ; settings must be valid ([`DetectSettings::validate`]).
pub fn detect_segment(
    segment: &Segment,
    speed_filtered_mps: &[f64],
    settings: &DetectSettings,
    out: &mut Vec<Deceleration>,
    counts: &mut DetectCounts,
) {
    assert_eq!(segment.len(), speed_filtered_mps.len(), "filtered speed must be on the segment grid");
    let v = speed_filtered_mps;
    let ext = local_extrema(v);
    let f = settings.trim_fraction;
    for w in ext.windows(2) {
        let ((i, Extremum::Max), (j, Extremum::Min)) = (w[0], w[1]) else { continue };
        counts.candidates += 1;
        let (v1, v2) = (v[i], v[j]);
        let (bin1, bin2) = (settings.bin_of_mps(v1), settings.bin_of_mps(v2));
        let gap = bin1 - bin2; // v1 > v2 ⇒ bin1 ≥ bin2
        if gap == 0 {
            counts.same_bin += 1;
            continue;
        }
        if gap < settings.min_bin_gap {
            counts.adjacent_bin += 1;
            continue;
        }
        let drop = v1 - v2;
        let hi = first_crossing(v, i, j, v1 - f * drop);
        let lo = first_crossing(v, i, j, v2 + f * drop);
        let duration_s = (lo - hi) * segment.dt_s;
        let rate = (1.0 - 2.0 * f) * drop / duration_s;
        if !(duration_s > 0.0 && rate.is_finite() && rate > 0.0) {
            counts.zero_duration += 1;
            continue;
        }
        counts.kept += 1;
        let is_stop = bin2 == 0;
        counts.stops += u64::from(is_stop);
        out.push(Deceleration {
            vehicle_id: segment.vehicle_id.clone(),
            trip_id: segment.trip_id.clone(),
            t_start_us: segment.ts_us(i),
            t_end_us: segment.ts_us(j),
            t_trim_start_us: segment.ts_at_us(hi),
            t_trim_end_us: segment.ts_at_us(lo),
            v1_mps: v1,
            v2_mps: v2,
            rate_mps2: rate,
            bin1,
            bin2,
            is_stop,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use corridor_optimizer::kmh_to_mps;

    fn seg(dt_s: f64, v: Vec<f64>) -> Segment {
        Segment { vehicle_id: "veh".into(), trip_id: "trip".into(), t0_us: 1_000_000_000, dt_s, speed_mps: v }
    }

    fn run(s: &Segment) -> (Vec<Deceleration>, DetectCounts) {
        let mut out = Vec::new();
        let mut c = DetectCounts::default();
        detect_segment(s, &s.speed_mps, &DetectSettings::default(), &mut out, &mut c);
        (out, c)
    }

    /// Plateau at `v_hi`, linear ramp down at `rate` to `v_lo`, plateau, tiny rise at the end so
    /// that the last plateau is a strict minimum.
    fn ramp(dt_s: f64, v_hi: f64, v_lo: f64, rate: f64) -> Vec<f64> {
        let mut v = vec![v_hi - 0.5; 5];
        v.extend(vec![v_hi; 20]);
        let n = ((v_hi - v_lo) / rate / dt_s).round() as usize;
        v.extend((1..n).map(|k| v_hi - rate * k as f64 * dt_s));
        v.extend(vec![v_lo; 20]);
        v.push(v_lo + 0.3);
        v
    }

    #[test]
    fn extrema_are_strict_plateaus_collapse_ends_excluded() {
        use Extremum::*;
        assert_eq!(local_extrema(&[3.0, 2.0, 1.0]), vec![]);
        assert_eq!(local_extrema(&[1.0, 2.0, 1.0, 2.0]), vec![(1, Max), (2, Min)]);
        assert_eq!(local_extrema(&[1.0, 2.0, 2.0, 2.0, 1.0, 1.0, 3.0]), vec![(1, Max), (4, Min)]);
        // a plateau that is not an extremum (step)
        assert_eq!(local_extrema(&[1.0, 2.0, 2.0, 3.0, 1.0, 5.0]), vec![(3, Max), (4, Min)]);
        // a plateau touching an end is never an extremum
        assert_eq!(local_extrema(&[5.0, 5.0, 1.0, 4.0, 4.0]), vec![(2, Min)]);
        assert_eq!(local_extrema(&[]), vec![]);
        assert_eq!(local_extrema(&[2.0, 2.0, 2.0]), vec![]);
    }

    #[test]
    fn linear_ramp_gives_its_slope_and_trim_times() {
        // 72 → 18 km/h at 0.8 m/s², 20 Hz
        let (v_hi, v_lo, rate) = (20.0, 5.0, 0.8);
        let s = seg(0.05, ramp(0.05, v_hi, v_lo, rate));
        let (d, c) = run(&s);
        assert_eq!(c.candidates, 1);
        assert_eq!(d.len(), 1);
        let d = &d[0];
        assert!((d.rate_mps2 - rate).abs() < 1e-9, "{}", d.rate_mps2);
        assert_eq!((d.v1_mps, d.v2_mps), (v_hi, v_lo));
        assert_eq!((d.bin1, d.bin2, d.is_stop), (14, 3, false));
        // the maximum is the first sample of the top plateau (index 5), the minimum the first
        // sample of the bottom plateau
        assert_eq!(d.t_start_us, 1_000_000_000 + 5 * 50_000);
        let t_ramp_us = ((v_hi - v_lo) / rate * 1e6) as i64;
        let t_max = 1_000_000_000 + 24 * 50_000; // last sample of the top plateau: ramp start
        assert_eq!(d.t_end_us, t_max + t_ramp_us);
        // the crossings at 10 % and 90 % of the drop
        assert_eq!(d.t_trim_start_us, t_max + t_ramp_us / 10);
        assert_eq!(d.t_trim_end_us, t_max + 9 * t_ramp_us / 10);
    }

    #[test]
    fn trim_interpolates_between_samples() {
        // 1 Hz grid, v = 30, 20, 10, 0 (→ stop), then up: drop 30, levels 27 and 3:
        // crossings at 0.3 s and 2.7 s ⇒ rate = 24 / 2.4 = 10 m/s²
        let s = seg(1.0, vec![25.0, 30.0, 20.0, 10.0, 0.0, 1.0]);
        let (d, c) = run(&s);
        assert_eq!((c.candidates, c.kept, c.stops), (1, 1, 1));
        assert!((d[0].rate_mps2 - 10.0).abs() < 1e-12);
        assert_eq!(d[0].t_trim_start_us - d[0].t_start_us, 300_000);
        assert_eq!(d[0].t_trim_end_us - d[0].t_start_us, 2_700_000);
        assert!(d[0].is_stop);
        assert_eq!(d[0].bin2, 0);
    }

    #[test]
    fn adjacent_and_same_bin_rules() {
        let k = kmh_to_mps;
        // 52 → 47 km/h: bins 10 → 9, adjacent: discarded
        let s = seg(1.0, vec![k(40.0), k(52.0), k(47.0), k(50.0)]);
        let (d, c) = run(&s);
        assert!(d.is_empty());
        assert_eq!((c.candidates, c.adjacent_bin, c.same_bin), (1, 1, 0));
        // 54 → 51: same bin
        let (d, c) = run(&seg(1.0, vec![k(40.0), k(54.0), k(51.0), k(53.0)]));
        assert!(d.is_empty());
        assert_eq!(c.same_bin, 1);
        // 52 → 44.9: bins 10 → 8: kept
        let (d, c) = run(&seg(1.0, vec![k(40.0), k(52.0), k(44.9), k(50.0)]));
        assert_eq!((d.len(), c.kept, c.discarded()), (1, 1, 0));
        assert_eq!((d[0].bin1, d[0].bin2), (10, 8));
        // a custom rule: gap 3 required, 10 → 8 is "adjacent" now
        let mut out = Vec::new();
        let mut c = DetectCounts::default();
        let st = DetectSettings { min_bin_gap: 3, ..Default::default() };
        let s = seg(1.0, vec![k(40.0), k(52.0), k(44.9), k(50.0)]);
        detect_segment(&s, &s.speed_mps, &st, &mut out, &mut c);
        assert_eq!((out.len(), c.adjacent_bin), (0, 1));
    }

    #[test]
    fn speeds_at_or_above_top_fall_in_top_bin() {
        let st = DetectSettings::default();
        assert_eq!(st.n_bins(), 18);
        assert_eq!(st.bin_of_mps(kmh_to_mps(89.9)), 17);
        assert_eq!(st.bin_of_mps(kmh_to_mps(90.0)), 17);
        assert_eq!(st.bin_of_mps(kmh_to_mps(130.0)), 17);
        assert_eq!(st.bin_of_mps(kmh_to_mps(4.99)), 0);
        assert_eq!(st.bin_of_mps(-0.2), 0);
        assert_eq!(st.bin_of_mps(kmh_to_mps(12.0)), 2);
        let k = kmh_to_mps;
        // 110 → 95 km/h: both in the top bin ⇒ same bin
        let (d, c) = run(&seg(1.0, vec![k(100.0), k(110.0), k(95.0), k(100.0)]));
        assert!(d.is_empty());
        assert_eq!(c.same_bin, 1);
        // 110 → 60: 17 → 12, kept, rate from the real drop (not clipped at 90)
        let (d, _) = run(&seg(1.0, vec![k(100.0), k(110.0), k(60.0), k(70.0)]));
        assert_eq!((d[0].bin1, d[0].bin2), (17, 12));
        assert!((d[0].v1_mps - k(110.0)).abs() < 1e-12);
        // agrees with the optimiser's lookup
        let table = corridor_optimizer::stats::DecelTable { bin_width_kmh: 5.0, top_kmh: 90.0, bins: vec![] };
        for i in 0..2000 {
            let v = i as f64 * 0.02 - 1.0;
            assert_eq!(st.bin_of_mps(v), table.bin_of_mps(v), "{v}");
        }
        assert_eq!((st.bin_lo_kmh(3), st.bin_hi_kmh(3)), (15.0, 20.0));
    }

    #[test]
    fn several_decelerations_and_plateau_at_a_level() {
        // max at 20 (index 1), down to 10 with a plateau at exactly the upper level 19
        // (drop 10 ⇒ levels 19 and 11): the first time 19 is reached counts (index 2).
        let v = vec![15.0, 20.0, 19.0, 19.0, 19.0, 15.0, 11.0, 10.0, 16.0, 18.0, 4.0, 5.0];
        let s = seg(1.0, v);
        let (d, c) = run(&s);
        assert_eq!(c.candidates, 2);
        assert_eq!(d.len(), 2);
        assert_eq!(d[0].t_trim_start_us - s.t0_us, 2_000_000);
        assert_eq!(d[0].t_trim_end_us - s.t0_us, 6_000_000);
        assert!((d[0].rate_mps2 - 8.0 / 4.0).abs() < 1e-12);
        // second: 18 → 4 over one step, drop 14: crossings at 9.1 and 9.9 s
        assert_eq!(d[1].t_start_us - s.t0_us, 9_000_000);
        assert!((d[1].rate_mps2 - 0.8 * 14.0 / 0.8).abs() < 1e-9);
        assert_eq!((d[1].bin1, d[1].bin2, d[1].is_stop), (12, 2, false));
    }

    #[test]
    fn zero_trim_uses_the_extrema_and_plateau_after_max() {
        // f = 0: the rate is drop over the time from the *start* of the max plateau to the min
        let st = DetectSettings { trim_fraction: 0.0, ..Default::default() };
        let s = seg(1.0, vec![10.0, 20.0, 20.0, 10.0, 0.0, 2.0]);
        let mut out = Vec::new();
        let mut c = DetectCounts::default();
        detect_segment(&s, &s.speed_mps, &st, &mut out, &mut c);
        assert_eq!(out.len(), 1);
        assert!((out[0].rate_mps2 - 20.0 / 3.0).abs() < 1e-12);
    }

    proptest::proptest! {
        #[test]
        fn detections_obey_the_rules(
            v in proptest::collection::vec(0.0f64..30.0, 0..400),
            dt_s in 0.01f64..2.0,
            trim in 0.0f64..0.45,
        ) {
            let s = seg(dt_s, v);
            let st = DetectSettings { trim_fraction: trim, ..Default::default() };
            let mut out = Vec::new();
            let mut c = DetectCounts::default();
            detect_segment(&s, &s.speed_mps, &st, &mut out, &mut c);
            let n_max = local_extrema(&s.speed_mps).iter().filter(|e| e.1 == Extremum::Max).count() as u64;
            proptest::prop_assert!(c.candidates <= n_max && c.candidates + 1 >= n_max);
            proptest::prop_assert_eq!(c.candidates, c.kept + c.discarded());
            proptest::prop_assert_eq!(c.kept, out.len() as u64);
            proptest::prop_assert_eq!(c.stops, out.iter().filter(|d| d.is_stop).count() as u64);
            for d in &out {
                proptest::prop_assert!(d.rate_mps2 > 0.0 && d.rate_mps2.is_finite());
                proptest::prop_assert!(d.bin1 >= d.bin2 + st.min_bin_gap);
                proptest::prop_assert!(d.v1_mps > d.v2_mps);
                proptest::prop_assert!(d.t_start_us <= d.t_trim_start_us);
                proptest::prop_assert!(d.t_trim_start_us <= d.t_trim_end_us);
                proptest::prop_assert!(d.t_trim_end_us <= d.t_end_us);
                // the rate is at least the mean rate over the trimmed part's bounding samples
                let whole = (d.v1_mps - d.v2_mps) / ((d.t_end_us - d.t_start_us) as f64 / 1e6);
                proptest::prop_assert!(d.rate_mps2 >= (1.0 - 2.0 * trim) * whole * (1.0 - 1e-9));
            }
            for w in out.windows(2) {
                proptest::prop_assert!(w[0].t_end_us <= w[1].t_start_us);
            }
        }
    }

    #[test]
    fn settings_validation() {
        assert!(DetectSettings::default().validate().is_ok());
        for bad in [
            DetectSettings { bin_width_kmh: 0.0, ..Default::default() },
            DetectSettings { top_kmh: 92.0, ..Default::default() },
            DetectSettings { trim_fraction: 0.5, ..Default::default() },
            DetectSettings { trim_fraction: -0.1, ..Default::default() },
            DetectSettings { min_bin_gap: 0, ..Default::default() },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
