//! Aggregate stage: per (bin1, bin2) deceleration statistics with exactly mergeable sufficient
//! statistics (DESIGN.md "Chapter 3 semantics", point 6; thesis eqs. 3.4–3.5: dµ(v1, v2) is
//! the mean and Σ(v1, v2) the standard deviation of the decelerations of a bin pair; thesis
//! fig. 3.6: the stop statistics by start speed are the `bin2 = 0` column, [`StatsTable::stops`]).
//!
//! Where it sits: [`crate::detect`] → **aggregate** → `deceleration_stats.parquet` →
//! the corridor builder ([`StatsTable::to_decel_table`] gives
//! [`corridor_optimizer::stats::DecelTable`]).
//!
//! Per pair the table keeps [`BinStats`]: `count`, `mean`, `m2` (sum of squared deviations
//! from the mean), `min`, `max`. Adding one value is Welford's update; two partial statistics
//! combine with Chan et al.'s parallel formula
//! `n = na + nb, δ = µb − µa, µ = µa + δ·nb/n, M2 = M2a + M2b + δ²·na·nb/n`,
//! so tables from shards, files or earlier refreshes merge to the table over all values up to
//! floating-point reassociation ([`StatsTable::merge`]). `dµ = mean`,
//! `Σ = sqrt(M2/(n − 1))` (ddof 1; NaN for n < 2).
//!
//! Reading a table back (e.g. `corridor stats --merge`) goes through
//! [`BinStats::from_parts`] and [`StatsTable::insert`].

use std::collections::BTreeMap;

use corridor_optimizer::stats::{DecelBin, DecelTable};
use serde::{Deserialize, Serialize};

use crate::detect::{Deceleration, DetectSettings};
use crate::{Error, Result};

/// Sufficient statistics of one bin pair.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BinStats {
    /// Number of decelerations.
    pub count: u64,
    /// Mean rate, m/s² (NaN when empty).
    pub mean: f64,
    /// Sum of squared deviations from the mean, (m/s²)².
    pub m2: f64,
    /// Smallest rate, m/s² (+∞ when empty).
    pub min: f64,
    /// Largest rate, m/s² (−∞ when empty).
    pub max: f64,
}

impl Default for BinStats {
    fn default() -> Self {
        Self::new()
    }
}

impl BinStats {
    /// Empty statistics.
    pub fn new() -> Self {
        Self { count: 0, mean: f64::NAN, m2: 0.0, min: f64::INFINITY, max: f64::NEG_INFINITY }
    }

    /// Statistics as stored in a table (validated: `count ≥ 1`, finite mean, `m2 ≥ 0`,
    /// `min ≤ mean ≤ max` up to rounding).
    pub fn from_parts(count: u64, mean: f64, m2: f64, min: f64, max: f64) -> Result<Self> {
        let tol = 1e-9 * mean.abs().max(1.0);
        let ok = count >= 1
            && mean.is_finite()
            && m2.is_finite()
            && m2 >= 0.0
            && min.is_finite()
            && max.is_finite()
            && min - tol <= mean
            && mean <= max + tol
            && (count > 1 || m2 == 0.0);
        if !ok {
            return Err(Error::Other(format!(
                "inconsistent bin statistics: count {count}, mean {mean}, m2 {m2}, min {min}, max {max}"
            )));
        }
        Ok(Self { count, mean, m2, min, max })
    }

    /// Welford's update with one value.
    pub fn add(&mut self, x: f64) {
        self.count += 1;
        if self.count == 1 {
            self.mean = x;
            self.m2 = 0.0;
        } else {
            let delta = x - self.mean;
            self.mean += delta / self.count as f64;
            self.m2 += delta * (x - self.mean);
        }
        self.min = self.min.min(x);
        self.max = self.max.max(x);
    }

    /// Chan's parallel merge of another partial statistic into this one.
    pub fn merge(&mut self, o: &BinStats) {
        if o.count == 0 {
            return;
        }
        if self.count == 0 {
            *self = *o;
            return;
        }
        let (na, nb) = (self.count as f64, o.count as f64);
        let n = na + nb;
        let delta = o.mean - self.mean;
        self.mean += delta * nb / n;
        self.m2 += o.m2 + delta * delta * na * nb / n;
        self.count += o.count;
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
    }

    /// dµ: the mean rate, m/s².
    pub fn dmu_mps2(&self) -> f64 {
        self.mean
    }

    /// Sample variance (ddof 1), NaN for count < 2.
    pub fn variance(&self) -> f64 {
        if self.count < 2 { f64::NAN } else { self.m2 / (self.count - 1) as f64 }
    }

    /// Σ: the sample standard deviation (ddof 1), m/s², NaN for count < 2.
    pub fn sigma_mps2(&self) -> f64 {
        self.variance().sqrt()
    }
}

/// Deceleration statistics per (bin1, bin2), iterated in sorted (bin1, bin2) order.
#[derive(Debug, Clone, PartialEq)]
pub struct StatsTable {
    /// Bin width, km/h.
    pub bin_width_kmh: f64,
    /// Top of the binned range, km/h (speeds at or above fall in the top bin).
    pub top_kmh: f64,
    bins: BTreeMap<(u32, u32), BinStats>,
}

impl StatsTable {
    /// An empty table for the binning of `settings`.
    pub fn new(settings: &DetectSettings) -> Self {
        Self { bin_width_kmh: settings.bin_width_kmh, top_kmh: settings.top_kmh, bins: BTreeMap::new() }
    }

    /// An empty table for an explicit binning (e.g. read back from a stats file's metadata).
    pub fn with_bins(bin_width_kmh: f64, top_kmh: f64) -> Self {
        Self { bin_width_kmh, top_kmh, bins: BTreeMap::new() }
    }

    /// Adds one deceleration to its (bin1, bin2) pair.
    pub fn add(&mut self, d: &Deceleration) {
        self.add_rate(d.bin1, d.bin2, d.rate_mps2);
    }

    /// Adds one rate to a pair.
    pub fn add_rate(&mut self, bin1: u32, bin2: u32, rate_mps2: f64) {
        self.bins.entry((bin1, bin2)).or_default().add(rate_mps2);
    }

    /// Merges partial statistics into one pair (e.g. read back from a stats table).
    pub fn insert(&mut self, bin1: u32, bin2: u32, stats: &BinStats) {
        self.bins.entry((bin1, bin2)).or_default().merge(stats);
    }

    /// Merges another table (Chan's formula per pair). Errors if the binnings differ.
    pub fn merge(&mut self, other: &StatsTable) -> Result<()> {
        if self.bin_width_kmh != other.bin_width_kmh || self.top_kmh != other.top_kmh {
            return Err(Error::Other(format!(
                "cannot merge statistics with different bins: {} km/h up to {} vs {} km/h up to {}",
                self.bin_width_kmh, self.top_kmh, other.bin_width_kmh, other.top_kmh
            )));
        }
        for (&(b1, b2), s) in &other.bins {
            self.insert(b1, b2, s);
        }
        Ok(())
    }

    /// Statistics of one pair.
    pub fn get(&self, bin1: u32, bin2: u32) -> Option<&BinStats> {
        self.bins.get(&(bin1, bin2))
    }

    /// Populated pairs in sorted (bin1, bin2) order.
    pub fn iter(&self) -> impl Iterator<Item = ((u32, u32), &BinStats)> + '_ {
        self.bins.iter().map(|(k, v)| (*k, v))
    }

    /// Number of populated pairs.
    pub fn len(&self) -> usize {
        self.bins.len()
    }

    /// Whether no pair is populated.
    pub fn is_empty(&self) -> bool {
        self.bins.is_empty()
    }

    /// Total number of decelerations.
    pub fn total_count(&self) -> u64 {
        self.bins.values().map(|s| s.count).sum()
    }

    /// Stop statistics by start bin (thesis fig. 3.6): the `bin2 = 0` pairs, by `bin1`.
    pub fn stops(&self) -> impl Iterator<Item = (u32, &BinStats)> + '_ {
        self.bins.iter().filter(|((_, b2), _)| *b2 == 0).map(|((b1, _), s)| (*b1, s))
    }

    /// The dµ/Σ table the corridor builder reads (sorted by (bin1, bin2)).
    pub fn to_decel_table(&self) -> DecelTable {
        DecelTable {
            bin_width_kmh: self.bin_width_kmh,
            top_kmh: self.top_kmh,
            bins: self
                .iter()
                .map(|((bin1, bin2), s)| DecelBin {
                    bin1,
                    bin2,
                    count: s.count,
                    dmu_mps2: s.dmu_mps2(),
                    sigma_mps2: s.sigma_mps2(),
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn naive(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var.sqrt())
    }

    fn rel_close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1e-300) || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn welford_matches_two_pass() {
        let xs = [0.5, 0.7, 0.65, 1.2, 0.3, 0.9];
        let mut s = BinStats::new();
        xs.iter().for_each(|&x| s.add(x));
        let (m, sd) = naive(&xs);
        assert_eq!(s.count, 6);
        assert!(rel_close(s.dmu_mps2(), m, 1e-14));
        assert!(rel_close(s.sigma_mps2(), sd, 1e-14));
        assert_eq!((s.min, s.max), (0.3, 1.2));
        // closed form: {1, 2, 3, 4}: mean 2.5, variance 5/3
        let mut s = BinStats::new();
        [1.0, 2.0, 3.0, 4.0].iter().for_each(|&x| s.add(x));
        assert_eq!(s.mean, 2.5);
        assert!((s.variance() - 5.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn large_offsets_do_not_cancel() {
        // the naive Σx² − n·µ² formula loses everything here; Welford and Chan keep it
        let mut a = BinStats::new();
        let mut b = BinStats::new();
        [1.0, 2.0].iter().for_each(|x| a.add(1e9 + x));
        [3.0, 4.0].iter().for_each(|x| b.add(1e9 + x));
        a.merge(&b);
        assert!((a.variance() - 5.0 / 3.0).abs() < 1e-6, "{}", a.variance());
        assert_eq!(a.mean, 1e9 + 2.5);
    }

    #[test]
    fn sigma_is_nan_below_two() {
        let mut s = BinStats::new();
        assert!(s.sigma_mps2().is_nan());
        s.add(0.8);
        assert!(s.sigma_mps2().is_nan());
        assert_eq!(s.dmu_mps2(), 0.8);
        let mut t = BinStats::new();
        t.merge(&s);
        assert_eq!(t, s);
        t.merge(&BinStats::new());
        assert_eq!(t, s);
    }

    #[test]
    fn from_parts_validates() {
        assert!(BinStats::from_parts(3, 0.5, 0.1, 0.2, 0.9).is_ok());
        assert!(BinStats::from_parts(0, 0.5, 0.1, 0.2, 0.9).is_err());
        assert!(BinStats::from_parts(3, 0.5, -0.1, 0.2, 0.9).is_err());
        assert!(BinStats::from_parts(1, 0.5, 0.1, 0.5, 0.5).is_err());
        assert!(BinStats::from_parts(3, 1.5, 0.1, 0.2, 0.9).is_err());
    }

    #[test]
    fn table_orders_and_converts() {
        let mut t = StatsTable::new(&DetectSettings::default());
        t.add_rate(10, 2, 0.5);
        t.add_rate(3, 0, 0.9);
        t.add_rate(10, 2, 0.7);
        t.add_rate(10, 0, 1.1);
        let keys: Vec<_> = t.iter().map(|(k, _)| k).collect();
        assert_eq!(keys, vec![(3, 0), (10, 0), (10, 2)]);
        assert_eq!(t.total_count(), 4);
        let stops: Vec<_> = t.stops().map(|(b, s)| (b, s.count)).collect();
        assert_eq!(stops, vec![(3, 1), (10, 1)]);
        let d = t.to_decel_table();
        assert_eq!((d.bin_width_kmh, d.top_kmh, d.bins.len()), (5.0, 90.0, 3));
        let b = d.get(10, 2).unwrap();
        assert_eq!(b.count, 2);
        assert!((b.dmu_mps2 - 0.6).abs() < 1e-15);
        assert!((b.sigma_mps2 - 0.02f64.sqrt()).abs() < 1e-15);
        assert!(d.get(3, 0).unwrap().sigma_mps2.is_nan());
        let other = StatsTable::new(&DetectSettings { bin_width_kmh: 10.0, ..Default::default() });
        assert!(t.merge(&other).is_err());
        let mut same = StatsTable::with_bins(5.0, 90.0);
        same.merge(&t).unwrap();
        assert_eq!(same, t);
    }

    proptest! {
        #[test]
        fn merged_shards_equal_the_whole(
            values in prop::collection::vec((0u32..4, 0u32..3, 0.05f64..3.0), 1..300),
            shard_of in prop::collection::vec(0usize..5, 300),
        ) {
            let st = DetectSettings::default();
            let mut whole = StatsTable::new(&st);
            let mut shards: Vec<StatsTable> = (0..5).map(|_| StatsTable::new(&st)).collect();
            for (i, &(b1, b2, r)) in values.iter().enumerate() {
                whole.add_rate(b1, b2, r);
                shards[shard_of[i]].add_rate(b1, b2, r);
            }
            // merge in a tree order different from the insertion order
            let mut merged = StatsTable::new(&st);
            let (left, right) = shards.split_at(2);
            let mut r = StatsTable::new(&st);
            for s in right.iter().rev() { r.merge(s).unwrap(); }
            for s in left { merged.merge(s).unwrap(); }
            merged.merge(&r).unwrap();
            prop_assert_eq!(merged.len(), whole.len());
            for ((k, a), (k2, b)) in merged.iter().zip(whole.iter()) {
                prop_assert_eq!(k, k2);
                prop_assert_eq!(a.count, b.count);
                prop_assert!(rel_close(a.mean, b.mean, 1e-12), "{:?}: mean {} vs {}", k, a.mean, b.mean);
                if b.count >= 2 {
                    // 1e-12 relative, with an absolute floor of 1e-15 m/s² for Σ ≈ 0
                    prop_assert!((a.sigma_mps2() - b.sigma_mps2()).abs() <= 1e-12 * b.sigma_mps2() + 1e-15,
                        "{:?}: sigma {} vs {}", k, a.sigma_mps2(), b.sigma_mps2());
                } else {
                    prop_assert!(a.sigma_mps2().is_nan());
                }
                prop_assert_eq!((a.min, a.max), (b.min, b.max));
                // and both agree with the two-pass formula over the values of the pair
                let xs: Vec<f64> = values.iter().filter(|v| (v.0, v.1) == k).map(|v| v.2).collect();
                if xs.len() >= 2 {
                    let (m, sd) = naive(&xs);
                    prop_assert!(rel_close(a.mean, m, 1e-12));
                    prop_assert!((a.sigma_mps2() - sd).abs() <= 1e-10 * sd + 1e-14);
                }
            }
        }
    }
}
