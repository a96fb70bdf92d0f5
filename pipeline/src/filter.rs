//! Filter stage: Butterworth low-pass, zero phase, exactly as `scipy.signal` (DESIGN.md
//! "Chapter 3 semantics", point 2; thesis §3.3: "filtered with a low pass filter with cut-off
//! frequency 1 Hz").
//!
//! Where it sits: [`crate::segment`] → **filter** → [`crate::detect`]. Input: a
//! [`Segment`] (uniform grid). Output: the filtered speed on the same
//! grid ([`FilterOutcome`]), plus [`FilterCounts`].
//!
//! What is implemented, each matching scipy 1.x to 1e-9 on the committed test vectors:
//!
//! - [`butter_lowpass`]`(N, Wn)` = `scipy.signal.butter(N, Wn)` (digital, `btype='low'`,
//!   `output='ba'`): analog prototype poles `p_k = −exp(iπ(2k − N + 1)/(2N))`, pre-warping
//!   `ω = 4·tan(πWn/2)` (fs = 2), `p → ω·p`, gain `ω^N`, bilinear transform
//!   `z = (4 + p)/(4 − p)` with the N zeros at −1 and gain `k·Re(Π(4)/Π(4 − p))`, then
//!   `b = k·poly(zeros)`, `a = poly(poles)`.
//! - [`lfilter`] = `scipy.signal.lfilter(b, a, x, zi=zi)`: direct form II transposed,
//!   coefficients normalised by `a[0]`.
//! - [`lfilter_zi`] = `scipy.signal.lfilter_zi(b, a)`: the steady state of a unit step,
//!   solved in closed form (`zi[0] = ΣB / Σ(I − A)[:,0]`, then the recursion scipy documents).
//! - [`filtfilt`] = `scipy.signal.filtfilt(b, a, x)` with its defaults: odd extension by
//!   `padlen = 3·max(len(a), len(b))` samples at each end (`2·x[0] − x[padlen..1]`, …),
//!   forward pass from `zi·ext[0]`, backward pass from `zi·y[-1]`, extension cut off. Inputs of
//!   `len ≤ padlen` are rejected, as scipy does.
//!
//! Per segment ([`filter_segment`]): with `Wn = cutoff_hz / (rate/2)`,
//! - `Wn ≥ 1` (the cut-off at or above Nyquist, e.g. a 1 Hz log with a 1 Hz cut-off): the
//!   signal is already band-limited and is used **unfiltered**
//!   ([`FilterCounts::unfiltered_nyquist`]); no length requirement applies then;
//! - otherwise a segment with `len ≤ padlen` (9 samples for order 2) is **dropped**
//!   ([`FilterCounts::dropped_too_short`]);
//! - otherwise it is filtered ([`FilterCounts::filtered`]).
//!
//! ## Regenerating the test vectors
//!
//! `pipeline/tests/data/filter_vectors.json` is written by
//! `python3 pipeline/tests/data/make_filter_vectors.py` (needs `pip install scipy numpy`; a dev
//! tool only, CI just reads the JSON). The unit test `filter::tests::matches_scipy_vectors`
//! compares coefficients, `lfilter_zi` and `filtfilt` outputs to 1e-9.

use serde::{Deserialize, Serialize};

use crate::segment::Segment;
use crate::{Error, Result};

/// Settings of the filter stage. Defaults: thesis §3.3 (1 Hz), order 2 (DESIGN.md point 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterSettings {
    /// Cut-off frequency, Hz (default 1.0).
    pub cutoff_hz: f64,
    /// Butterworth order (default 2), 1..=[`MAX_ORDER`].
    pub order: usize,
}

/// Largest accepted filter order (higher orders are numerically poor in `ba` form).
pub const MAX_ORDER: usize = 8;

impl Default for FilterSettings {
    fn default() -> Self {
        Self { cutoff_hz: 1.0, order: 2 }
    }
}

impl FilterSettings {
    /// Checks the cut-off (finite, > 0) and the order (1..=MAX_ORDER).
    pub fn validate(&self) -> Result<()> {
        if !(self.cutoff_hz.is_finite() && self.cutoff_hz > 0.0) {
            return Err(Error::Usage(format!("filter.cutoff_hz must be finite and > 0, got {}", self.cutoff_hz)));
        }
        if !(1..=MAX_ORDER).contains(&self.order) {
            return Err(Error::Usage(format!("filter.order must be in 1..={MAX_ORDER}, got {}", self.order)));
        }
        Ok(())
    }

    /// Normalised cut-off `Wn = cutoff / (rate/2)` for a sampling rate in Hz.
    pub fn wn(&self, rate_hz: f64) -> f64 {
        self.cutoff_hz / (0.5 * rate_hz)
    }

    /// The filter for a sampling rate, or `None` when the cut-off is at or above Nyquist.
    pub fn design(&self, rate_hz: f64) -> Result<Option<Coefficients>> {
        self.validate()?;
        let wn = self.wn(rate_hz);
        if !wn.is_finite() || wn <= 0.0 {
            return Err(Error::Usage(format!("sampling rate must be finite and > 0, got {rate_hz} Hz")));
        }
        if wn >= 1.0 {
            return Ok(None);
        }
        butter_lowpass(self.order, wn).map(Some)
    }
}

/// Transfer-function coefficients `b` (numerator) and `a` (denominator), highest power first
/// as in scipy (`a[0] = 1` for designs from [`butter_lowpass`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coefficients {
    /// Numerator.
    pub b: Vec<f64>,
    /// Denominator.
    pub a: Vec<f64>,
}

impl Coefficients {
    /// `3·max(len(a), len(b))`, the default edge of [`filtfilt`].
    pub fn padlen(&self) -> usize {
        padlen(&self.b, &self.a)
    }

    /// [`filtfilt`] with these coefficients.
    pub fn filtfilt(&self, x: &[f64]) -> Result<Vec<f64>> {
        filtfilt(&self.b, &self.a, x)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct C64 {
    re: f64,
    im: f64,
}

impl C64 {
    fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: Self) -> Self {
        Self::new(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
    }
    fn scale(self, s: f64) -> Self {
        Self::new(self.re * s, self.im * s)
    }
    fn div(self, o: Self) -> Self {
        let d = o.re * o.re + o.im * o.im;
        Self::new((self.re * o.re + self.im * o.im) / d, (self.im * o.re - self.re * o.im) / d)
    }
}

/// Coefficients of Π(x − r) for the roots `r`, highest power first (numpy `poly`: repeated
/// convolution with `[1, −r]`).
fn poly(roots: &[C64]) -> Vec<C64> {
    let mut c = vec![C64::new(1.0, 0.0)];
    for &r in roots {
        let mut next = vec![C64::new(0.0, 0.0); c.len() + 1];
        for (i, &ci) in c.iter().enumerate() {
            next[i] = next[i].add(ci);
            next[i + 1] = next[i + 1].sub(ci.mul(r));
        }
        c = next;
    }
    c
}

/// Digital Butterworth low-pass of order `order` with normalised cut-off `wn` ∈ (0, 1)
/// (1 = Nyquist), identical in construction to `scipy.signal.butter(order, wn)`.
pub fn butter_lowpass(order: usize, wn: f64) -> Result<Coefficients> {
    if order == 0 || order > MAX_ORDER {
        return Err(Error::Usage(format!("Butterworth order must be in 1..={MAX_ORDER}, got {order}")));
    }
    if !(wn > 0.0 && wn < 1.0) {
        return Err(Error::Usage(format!("normalised cut-off must be in (0, 1), got {wn}")));
    }
    let n = order as f64;
    // analog prototype (buttap)
    let poles: Vec<C64> = (0..order)
        .map(|k| {
            let m = -(n - 1.0) + 2.0 * k as f64;
            let th = std::f64::consts::PI * m / (2.0 * n);
            // −exp(iθ); θ = 0 gives the exactly real pole −1
            C64::new(-th.cos(), -th.sin())
        })
        .collect();
    // pre-warp (fs = 2) and lp2lp_zpk
    let fs2 = 4.0;
    let warped = fs2 * (std::f64::consts::PI * wn / 2.0).tan();
    let poles: Vec<C64> = poles.iter().map(|p| p.scale(warped)).collect();
    let k_analog = warped.powi(order as i32);
    // bilinear_zpk (no finite zeros: all N digital zeros at −1)
    let four = C64::new(fs2, 0.0);
    let pz: Vec<C64> = poles.iter().map(|&p| four.add(p).div(four.sub(p))).collect();
    let denom = poles.iter().fold(C64::new(1.0, 0.0), |acc, &p| acc.mul(four.sub(p)));
    let k = k_analog * C64::new(1.0, 0.0).div(denom).re;
    let zeros = vec![C64::new(-1.0, 0.0); order];
    let b = poly(&zeros).into_iter().map(|c| k * c.re).collect();
    let a = poly(&pz).into_iter().map(|c| c.re).collect();
    Ok(Coefficients { b, a })
}

/// `3·max(len(a), len(b))`: the edge length `scipy.signal.filtfilt` uses by default.
pub fn padlen(b: &[f64], a: &[f64]) -> usize {
    3 * b.len().max(a.len())
}

/// `b` and `a` zero-padded to a common length and divided by `a[0]`.
fn normalised(b: &[f64], a: &[f64]) -> (Vec<f64>, Vec<f64>) {
    assert!(!a.is_empty() && a[0] != 0.0, "a[0] must be non-zero");
    assert!(!b.is_empty(), "b must not be empty");
    let n = b.len().max(a.len());
    let a0 = a[0];
    let mut bn: Vec<f64> = b.iter().map(|v| v / a0).collect();
    let mut an: Vec<f64> = a.iter().map(|v| v / a0).collect();
    bn.resize(n, 0.0);
    an.resize(n, 0.0);
    (bn, an)
}

/// `scipy.signal.lfilter(b, a, x, zi=zi)`: direct form II transposed. Returns the output and
/// the final state (`zi` of length `max(len(a), len(b)) − 1`; `None` = zero initial state).
///
/// Panics if `a[0] == 0`, `b` is empty, or `zi` has the wrong length.
pub fn lfilter(b: &[f64], a: &[f64], x: &[f64], zi: Option<&[f64]>) -> (Vec<f64>, Vec<f64>) {
    let (b, a) = normalised(b, a);
    let n = b.len();
    let mut z = match zi {
        Some(zi) => {
            assert_eq!(zi.len(), n - 1, "zi must have max(len(a), len(b)) - 1 elements");
            zi.to_vec()
        }
        None => vec![0.0; n - 1],
    };
    let mut y = Vec::with_capacity(x.len());
    match n {
        1 => y.extend(x.iter().map(|&xi| xi * b[0])),
        2 => df2t::<2>(&b, &a, x, &mut z, &mut y),
        3 => df2t::<3>(&b, &a, x, &mut z, &mut y),
        4 => df2t::<4>(&b, &a, x, &mut z, &mut y),
        5 => df2t::<5>(&b, &a, x, &mut z, &mut y),
        _ => df2t_dyn(&b, &a, x, &mut z, &mut y),
    }
    (y, z)
}

/// Direct form II transposed with `N` taps known at compile time (unrolled; the same
/// operations in the same order as [`df2t_dyn`], so bit-identical results).
fn df2t<const N: usize>(b: &[f64], a: &[f64], x: &[f64], z: &mut [f64], y: &mut Vec<f64>) {
    let b: [f64; N] = b.try_into().expect("N taps");
    let a: [f64; N] = a.try_into().expect("N taps");
    let mut s = [0.0; N];
    s[..N - 1].copy_from_slice(z);
    for &xi in x {
        let yi = s[0] + b[0] * xi;
        for k in 1..N - 1 {
            s[k - 1] = s[k] + xi * b[k] - yi * a[k];
        }
        s[N - 2] = xi * b[N - 1] - yi * a[N - 1];
        y.push(yi);
    }
    z.copy_from_slice(&s[..N - 1]);
}

/// Direct form II transposed, any number of taps ≥ 2 (scipy's loop).
fn df2t_dyn(b: &[f64], a: &[f64], x: &[f64], z: &mut [f64], y: &mut Vec<f64>) {
    let n = b.len();
    for &xi in x {
        let yi = z[0] + b[0] * xi;
        for k in 1..n - 1 {
            z[k - 1] = z[k] + xi * b[k] - yi * a[k];
        }
        z[n - 2] = xi * b[n - 1] - yi * a[n - 1];
        y.push(yi);
    }
}

/// `scipy.signal.lfilter_zi(b, a)`: the initial state for which a unit-step input gives a unit
/// steady-state response (`zi = A·zi + B` with `A` the transposed companion matrix of `a`,
/// `B = b[1:] − a[1:]·b[0]`), solved in closed form.
pub fn lfilter_zi(b: &[f64], a: &[f64]) -> Vec<f64> {
    let (b, a) = normalised(b, a);
    let n = b.len();
    if n == 1 {
        return Vec::new();
    }
    // (I − A)[:, 0] = [1 + a1, a2, ..., a_{n-1}]; its sum is Σa (a0 = 1).
    let sum_b: f64 = (1..n).map(|k| b[k] - a[k] * b[0]).sum();
    let sum_col: f64 = a.iter().sum();
    let mut zi = vec![0.0; n - 1];
    zi[0] = sum_b / sum_col;
    let mut asum = 1.0;
    let mut csum = 0.0;
    for k in 1..n - 1 {
        asum += a[k];
        csum += b[k] - a[k] * b[0];
        zi[k] = asum * zi[0] - csum;
    }
    zi
}

/// `scipy.signal.filtfilt(b, a, x)` with its defaults (odd extension, padlen
/// `3·max(len(a), len(b))`, `lfilter_zi` initial states). Errors when `x.len() ≤ padlen`.
pub fn filtfilt(b: &[f64], a: &[f64], x: &[f64]) -> Result<Vec<f64>> {
    let edge = padlen(b, a);
    if x.len() <= edge {
        return Err(Error::Other(format!(
            "filtfilt: the input has {} samples, it must have more than padlen = {edge}",
            x.len()
        )));
    }
    let last = x.len() - 1;
    let mut ext = Vec::with_capacity(x.len() + 2 * edge);
    ext.extend((0..edge).map(|j| 2.0 * x[0] - x[edge - j]));
    ext.extend_from_slice(x);
    ext.extend((0..edge).map(|j| 2.0 * x[last] - x[last - 1 - j]));
    let zi = lfilter_zi(b, a);
    let z0: Vec<f64> = zi.iter().map(|z| z * ext[0]).collect();
    let (mut y, _) = lfilter(b, a, &ext, Some(&z0));
    y.reverse();
    let z1: Vec<f64> = zi.iter().map(|z| z * y[0]).collect();
    let (mut y, _) = lfilter(b, a, &y, Some(&z1));
    // y is time-reversed: output sample i is y[len − 1 − edge − i]
    let out: Vec<f64> = y[edge..edge + x.len()].iter().rev().copied().collect();
    y.clear();
    Ok(out)
}

/// The per-segment decision of the filter stage (module docs).
#[derive(Debug, Clone, PartialEq)]
pub enum FilterOutcome {
    /// Filtered speed, m/s, on the segment's grid.
    Filtered(Vec<f64>),
    /// The cut-off is at or above the segment's Nyquist frequency: use the speed as it is.
    UnfilteredNyquist,
    /// Too short for the filter's edge padding: drop the segment.
    TooShort {
        /// Samples in the segment.
        len: usize,
        /// Required: more than this many.
        padlen: usize,
    },
}

/// Filters one segment or says why not (module docs). Errors only for invalid settings.
pub fn filter_segment(segment: &Segment, settings: &FilterSettings) -> Result<FilterOutcome> {
    let Some(coef) = settings.design(segment.rate_hz())? else {
        return Ok(FilterOutcome::UnfilteredNyquist);
    };
    let padlen = coef.padlen();
    if segment.len() <= padlen {
        return Ok(FilterOutcome::TooShort { len: segment.len(), padlen });
    }
    coef.filtfilt(&segment.speed_mps).map(FilterOutcome::Filtered)
}

/// What the filter stage did (mergeable with `+=`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterCounts {
    /// Segments filtered.
    pub filtered: u64,
    /// Segments used unfiltered because the cut-off is at or above their Nyquist frequency.
    pub unfiltered_nyquist: u64,
    /// Segments dropped as too short for the edge padding.
    pub dropped_too_short: u64,
}

impl FilterCounts {
    /// Counts one outcome.
    pub fn record(&mut self, outcome: &FilterOutcome) {
        match outcome {
            FilterOutcome::Filtered(_) => self.filtered += 1,
            FilterOutcome::UnfilteredNyquist => self.unfiltered_nyquist += 1,
            FilterOutcome::TooShort { .. } => self.dropped_too_short += 1,
        }
    }

    /// Segments passed on to detection (filtered or unfiltered).
    pub fn used(&self) -> u64 {
        self.filtered + self.unfiltered_nyquist
    }
}

impl std::ops::AddAssign<&FilterCounts> for FilterCounts {
    fn add_assign(&mut self, o: &FilterCounts) {
        self.filtered += o.filtered;
        self.unfiltered_nyquist += o.unfiltered_nyquist;
        self.dropped_too_short += o.dropped_too_short;
    }
}

impl std::ops::AddAssign for FilterCounts {
    fn add_assign(&mut self, o: FilterCounts) {
        *self += &o;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1.0)
    }

    #[test]
    fn first_order_closed_form() {
        // butter(1, Wn): K = tan(πWn/2); b = [K, K]/(1+K); a = [1, (K−1)/(K+1)]
        for wn in [0.05, 0.1, 0.5, 0.8] {
            let c = butter_lowpass(1, wn).unwrap();
            let k = (std::f64::consts::PI * wn / 2.0).tan();
            assert!(close(c.b[0], k / (1.0 + k), 1e-14));
            assert!(close(c.b[1], k / (1.0 + k), 1e-14));
            assert_eq!(c.a[0], 1.0);
            assert!(close(c.a[1], (k - 1.0) / (k + 1.0), 1e-14));
        }
    }

    #[test]
    fn unit_dc_gain_and_zero_nyquist_gain() {
        for order in 1..=MAX_ORDER {
            for wn in [0.02, 0.1, 0.4, 0.9] {
                let c = butter_lowpass(order, wn).unwrap();
                // the `ba` form loses precision with the order at low cut-offs (as scipy's
                // does; higher orders would want second-order sections)
                let tol = if order <= 4 { 1e-9 } else { 1e-5 };
                let dc = c.b.iter().sum::<f64>() / c.a.iter().sum::<f64>();
                assert!(close(dc, 1.0, tol), "order {order} wn {wn}: dc {dc}");
                let alt = |v: &[f64]| v.iter().enumerate().map(|(i, x)| if i % 2 == 0 { *x } else { -*x }).sum::<f64>();
                assert!(alt(&c.b).abs() < 1e-12, "order {order} wn {wn}");
            }
        }
    }

    #[test]
    fn constant_input_is_a_fixed_point() {
        let c = FilterSettings::default().design(20.0).unwrap().unwrap();
        let x = vec![13.5; 50];
        let y = c.filtfilt(&x).unwrap();
        assert!(y.iter().all(|v| (v - 13.5).abs() < 1e-12));
        // ... and a linear ramp away from the edge transients (zero phase: no delay)
        let x: Vec<f64> = (0..300).map(|i| 3.0 + 0.01 * i as f64).collect();
        let y = c.filtfilt(&x).unwrap();
        for i in 100..200 {
            assert!((x[i] - y[i]).abs() < 1e-9, "{i}: {} {}", x[i], y[i]);
        }
    }

    #[test]
    fn zero_phase_gain_is_the_squared_butterworth_magnitude() {
        // digital Butterworth via the bilinear transform:
        // |H(e^{jω})|² = 1 / (1 + (tan(ω/2) / tan(ωc/2))^{2N}); filtfilt applies it twice with
        // no phase shift, so a sinusoid keeps its phase and is scaled by |H|²
        let fs = 20.0;
        for order in 1..=4 {
            let c = butter_lowpass(order, 0.1).unwrap();
            for f_hz in [0.3, 1.0, 2.5] {
                let n = 4000;
                let w = 2.0 * std::f64::consts::PI * f_hz / fs;
                let x: Vec<f64> = (0..n).map(|i| (w * i as f64 + 0.4).sin()).collect();
                let y = c.filtfilt(&x).unwrap();
                let r = (w / 2.0).tan() / (std::f64::consts::PI * 0.1 / 2.0).tan();
                let gain = 1.0 / (1.0 + r.powi(2 * order as i32));
                for i in 1000..3000 {
                    assert!((y[i] - gain * x[i]).abs() < 1e-9, "order {order} f {f_hz}: {i}: {} vs {}", y[i], gain * x[i]);
                }
            }
        }
    }

    #[test]
    fn nyquist_and_short_segments() {
        let seg = |rate_hz: f64, n: usize| Segment {
            vehicle_id: "v".into(),
            trip_id: "t".into(),
            t0_us: 0,
            dt_s: 1.0 / rate_hz,
            speed_mps: vec![1.0; n],
        };
        let s = FilterSettings::default();
        assert_eq!(filter_segment(&seg(1.0, 30), &s).unwrap(), FilterOutcome::UnfilteredNyquist);
        assert_eq!(filter_segment(&seg(2.0, 30), &s).unwrap(), FilterOutcome::UnfilteredNyquist);
        assert_eq!(filter_segment(&seg(20.0, 9), &s).unwrap(), FilterOutcome::TooShort { len: 9, padlen: 9 });
        assert!(matches!(filter_segment(&seg(20.0, 10), &s).unwrap(), FilterOutcome::Filtered(v) if v.len() == 10));
        assert!(filtfilt(&[1.0], &[1.0], &[1.0, 2.0, 3.0]).is_err());
        assert!(FilterSettings { order: 0, ..s }.validate().is_err());
        assert!(FilterSettings { cutoff_hz: f64::NAN, ..s }.validate().is_err());
        let mut c = FilterCounts::default();
        c.record(&FilterOutcome::UnfilteredNyquist);
        c += FilterCounts { filtered: 2, ..Default::default() };
        assert_eq!((c.used(), c.dropped_too_short), (3, 0));
    }

    #[test]
    fn unrolled_and_generic_loops_are_bit_identical() {
        let x: Vec<f64> = (0..300).map(|i| ((i * 37) % 101) as f64 * 0.3).collect();
        for order in 1..=4 {
            let c = butter_lowpass(order, 0.13).unwrap();
            let zi = lfilter_zi(&c.b, &c.a);
            let (y, zf) = lfilter(&c.b, &c.a, &x, Some(&zi));
            let (mut y2, mut z2) = (Vec::new(), zi.clone());
            df2t_dyn(&c.b, &c.a, &x, &mut z2, &mut y2);
            assert_eq!(y, y2);
            assert_eq!(zf, z2);
        }
    }

    #[test]
    fn lfilter_zi_is_the_step_steady_state() {
        for order in 1..=4 {
            let c = butter_lowpass(order, 0.1).unwrap();
            let zi = lfilter_zi(&c.b, &c.a);
            let (y, zf) = lfilter(&c.b, &c.a, &[1.0; 20], Some(&zi));
            assert!(y.iter().all(|v| (v - 1.0).abs() < 1e-12), "order {order}: {y:?}");
            for (a, b) in zi.iter().zip(&zf) {
                assert!((a - b).abs() < 1e-12);
            }
        }
    }

    #[derive(Deserialize)]
    struct Vectors {
        cases: Vec<Case>,
    }

    #[derive(Deserialize)]
    struct Case {
        name: String,
        order: usize,
        wn: f64,
        b: Vec<f64>,
        a: Vec<f64>,
        zi: Vec<f64>,
        x: Vec<f64>,
        y: Vec<f64>,
    }

    #[test]
    fn matches_scipy_vectors() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/filter_vectors.json");
        let text = std::fs::read_to_string(path).expect("read filter vectors");
        let v: Vectors = serde_json::from_str(&text).expect("parse filter vectors");
        assert!(v.cases.len() >= 40, "only {} cases", v.cases.len());
        let tol = 1e-9;
        for case in &v.cases {
            let c = butter_lowpass(case.order, case.wn).unwrap();
            assert_eq!(c.b.len(), case.b.len(), "{}", case.name);
            for (i, (g, e)) in c.b.iter().zip(&case.b).chain(c.a.iter().zip(&case.a)).enumerate() {
                assert!(close(*g, *e, tol), "{}: coefficient {i}: {g} vs scipy {e}", case.name);
            }
            // use scipy's own coefficients for the filter comparisons so that a coefficient
            // error and a filter error are reported separately
            let zi = lfilter_zi(&case.b, &case.a);
            for (g, e) in zi.iter().zip(&case.zi) {
                assert!(close(*g, *e, tol), "{}: zi {g} vs scipy {e}", case.name);
            }
            let y = filtfilt(&case.b, &case.a, &case.x).unwrap();
            assert_eq!(y.len(), case.y.len());
            for (i, (g, e)) in y.iter().zip(&case.y).enumerate() {
                assert!(close(*g, *e, tol), "{}: y[{i}] = {g} vs scipy {e}", case.name);
            }
            // and end to end with our own coefficients
            let y = c.filtfilt(&case.x).unwrap();
            for (i, (g, e)) in y.iter().zip(&case.y).enumerate() {
                assert!(close(*g, *e, tol), "{}: own coefficients: y[{i}] = {g} vs scipy {e}", case.name);
            }
        }
    }

    proptest! {
        #[test]
        fn filtfilt_is_linear(
            xs in prop::collection::vec(-30.0f64..30.0, 10..200),
            ys_seed in prop::collection::vec(-30.0f64..30.0, 200),
            alpha in -3.0f64..3.0,
            beta in -3.0f64..3.0,
            order in 1usize..=4,
            wn in 0.02f64..0.9,
        ) {
            let c = butter_lowpass(order, wn).unwrap();
            prop_assume!(xs.len() > c.padlen());
            let ys = &ys_seed[..xs.len()];
            let mix: Vec<f64> = xs.iter().zip(ys).map(|(x, y)| alpha * x + beta * y).collect();
            let fx = c.filtfilt(&xs).unwrap();
            let fy = c.filtfilt(ys).unwrap();
            let fm = c.filtfilt(&mix).unwrap();
            for i in 0..xs.len() {
                let expect = alpha * fx[i] + beta * fy[i];
                prop_assert!((fm[i] - expect).abs() <= 1e-9 * 30.0 * 7.0, "i {}: {} vs {}", i, fm[i], expect);
            }
        }
    }
}
