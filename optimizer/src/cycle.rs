//! Reference cycles v_r(s) (thesis section 3.2): a piecewise-constant target speed over
//! distance with stops, plus road gradient and altitude. This is the input of the corridor
//! builder ([`crate::corridor::build_corridor`], section 3.3.1, eq. 3.3).
//!
//! Sources:
//! - VECTO distance cycles (`.vdri`, [`ReferenceCycle::from_vdri`]): a header line naming the
//!   columns `<s>,<v>,<grad>,<stop>` (m, km/h, %, s; other columns are ignored, the order is
//!   taken from the header), an optional UTF-8 byte-order mark, `#` comment lines, sparse rows.
//! - The Parquet `reference_cycle` table (read in `corridor-pipeline`, handed over through
//!   [`ReferenceCycle::from_rows`]).
//!
//! # Row semantics (the contract of this type)
//!
//! Row i describes the road from `s_m[i]` up to `s_m[i + 1]`: its target speed and its grade
//! *hold* until the next row (VECTO's sparse rows). A row with `v_ref_mps == 0` is a **stop**:
//! the vehicle stands still *at the point* `s_m[i]` for `stop_s[i]` seconds and then drives on
//! at the next positive target speed of the cycle (VECTO Municipal Utility has runs of stop rows
//! a few metres apart: between them the truck drives at the target speed that follows the run).
//! A positive speed with a positive stop time is rejected (VECTO requires v = 0 at stops).
//! [`ReferenceCycle::speed_after_mps`] gives the speed that holds on (s_i, s_{i+1}).
//!
//! # Resampling ([`ReferenceCycle::resample`])
//!
//! Onto the uniform grid s_k = s_0 + k·ds, k = 0..=N, N = round((s_end − s_0)/ds). Every grid
//! point takes the target speed that holds there; a stop is snapped to the nearest grid point
//! (stops that snap onto the same point are merged, their stop times added); the grid point of
//! a stop gets v = 0. VECTO rows lie on whole metres, so the default grid of 1 m
//! ([`DEFAULT_DS_M`]) keeps every stop and every speed change at its exact position; coarser
//! grids (the chapter 5 DP uses 10 m) move a change by at most ds/2. Resampling a cycle onto its
//! own grid returns it unchanged.
//!
//! # Altitude from the gradient
//!
//! VECTO gives the grade in percent, 100·tan α (rise over run); this type stores tan α. With
//! the grade constant over each row, the altitude is linear within a row and the trapezoid rule
//! over the row ends is exact: alt(s_{i+1}) = alt(s_i) + sin(atan(grade_i))·(s_{i+1} − s_i)
//! (s is distance along the road, so the rise uses sin α), starting at 0 m. A resampled grid
//! point's grade is the mean slope of its step [s_k, s_{k+1}), i.e. the grade whose rise over
//! ds equals the altitude change, so grade and altitude stay consistent on any grid. A source
//! that gives the altitude (Parquet `alt_m`) keeps it; the altitude is interpolated linearly.

use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// Default resampling step, m: VECTO rows lie on whole metres, so 1 m keeps them exact.
pub const DEFAULT_DS_M: f64 = 1.0;

/// A reference cycle (see the module docs for the row semantics). All vectors have the same
/// length; entry i describes the road at `s_m[i]`, and `v_ref_mps[i]` holds from `s_m[i]` up to
/// `s_m[i + 1]`, except at a stop (v = 0), which is a point.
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

/// Rise over a distance `ds_m` along the road at grade `grade` (tan α), m.
#[inline]
fn rise_m(grade: f64, ds_m: f64) -> f64 {
    grade.atan().sin() * ds_m
}

/// Grade (tan α) whose rise over `ds_m` along the road is `rise_m`.
#[inline]
fn grade_of_rise(rise_m: f64, ds_m: f64) -> f64 {
    (rise_m / ds_m).clamp(-1.0, 1.0).asin().tan()
}

/// Altitudes at the row points from a grade that holds over each row (exact for a step grade).
pub fn altitude_from_grade(s_m: &[f64], grade: &[f64]) -> Vec<f64> {
    let mut alt = Vec::with_capacity(s_m.len());
    let mut h = 0.0;
    for i in 0..s_m.len() {
        if i > 0 {
            h += rise_m(grade[i - 1], s_m[i] - s_m[i - 1]);
        }
        alt.push(h);
    }
    alt
}

impl ReferenceCycle {
    /// Parses a VECTO distance cycle (`.vdri` text). `name` is used in errors and reports.
    ///
    /// The header must name `<s>` and `<v>`; `<grad>` (default 0) and `<stop>` (default 0) are
    /// optional. Fails on a missing column, a bad number, a non-increasing distance, a negative
    /// speed or stop time, a positive speed with a stop time, or fewer than two rows.
    pub fn from_vdri(text: &str, name: &str) -> Result<ReferenceCycle> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let perr = |line: usize, why: String| Error::Parse { source_name: name.to_string(), line, why };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (hline, header) = lines.next().ok_or_else(|| perr(1, "empty file: no header line".into()))?;
        let cols: Vec<String> = header.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
        let find = |key: &str| cols.iter().position(|c| c == key);
        let is = find("<s>").ok_or_else(|| {
            perr(hline, format!("no distance column `<s>` in header `{header}` (time-based cycles are not reference cycles)"))
        })?;
        let iv = find("<v>").ok_or_else(|| perr(hline, format!("no speed column `<v>` in header `{header}`")))?;
        let ig = find("<grad>");
        let ist = find("<stop>");
        let (mut s_m, mut v_ref_mps, mut grade, mut stop_s) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (line, l) in lines {
            let fields: Vec<&str> = l.split(',').map(str::trim).collect();
            let num = |idx: usize, what: &str| -> Result<f64> {
                let f = fields
                    .get(idx)
                    .ok_or_else(|| perr(line, format!("{} fields, no column {what}", fields.len())))?;
                let v: f64 = f.parse().map_err(|_| perr(line, format!("{what}: `{f}` is not a number")))?;
                if !v.is_finite() {
                    return Err(perr(line, format!("{what}: `{f}` is not finite")));
                }
                Ok(v)
            };
            let s = num(is, "<s>")?;
            let v_kmh = num(iv, "<v>")?;
            let g = match ig {
                Some(i) => num(i, "<grad>")? / 100.0,
                None => 0.0,
            };
            let st = match ist {
                Some(i) => num(i, "<stop>")?,
                None => 0.0,
            };
            s_m.push(s);
            v_ref_mps.push(crate::kmh_to_mps(v_kmh));
            grade.push(g);
            stop_s.push(st);
            Self::check_row(&s_m, &v_ref_mps, &stop_s).map_err(|why| perr(line, why))?;
        }
        if s_m.len() < 2 {
            return Err(perr(hline, format!("{} data rows; a cycle needs at least two", s_m.len())));
        }
        let alt_m = altitude_from_grade(&s_m, &grade);
        Ok(ReferenceCycle { name: name.to_string(), s_m, v_ref_mps, grade, alt_m, stop_s })
    }

    /// Reads and parses a `.vdri` file; the name is the file stem.
    pub fn from_vdri_file(path: &std::path::Path) -> Result<ReferenceCycle> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| Error::Io { path: path.display().to_string(), source })?;
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        Self::from_vdri(&text, &name)
    }

    /// Builds a cycle from rows in the same semantics as `.vdri` (for the Parquet
    /// `reference_cycle` table). `alt_m = None` (or all NaN) integrates the altitude from the
    /// grade. Validates like [`ReferenceCycle::from_vdri`]; errors name the row (1-based).
    pub fn from_rows(
        name: &str,
        s_m: Vec<f64>,
        v_ref_mps: Vec<f64>,
        grade: Vec<f64>,
        alt_m: Option<Vec<f64>>,
        stop_s: Vec<f64>,
    ) -> Result<ReferenceCycle> {
        let n = s_m.len();
        let lens = [v_ref_mps.len(), grade.len(), stop_s.len(), alt_m.as_ref().map_or(n, Vec::len)];
        if lens.iter().any(|&l| l != n) {
            return Err(Error::invalid(format!("reference cycle `{name}`"), format!("column lengths differ: s_m {n}, others {lens:?}")));
        }
        let alt_m = match alt_m {
            Some(a) if a.iter().any(|x| !x.is_nan()) => a,
            _ => altitude_from_grade(&s_m, &grade),
        };
        let c = ReferenceCycle { name: name.to_string(), s_m, v_ref_mps, grade, alt_m, stop_s };
        c.validate()?;
        Ok(c)
    }

    /// Checks the last row against the previous ones; `Err(why)`.
    fn check_row(s_m: &[f64], v: &[f64], stop: &[f64]) -> std::result::Result<(), String> {
        let i = s_m.len() - 1;
        if !s_m[i].is_finite() || !v[i].is_finite() || !stop[i].is_finite() {
            return Err("non-finite value".into());
        }
        if i > 0 && s_m[i] <= s_m[i - 1] {
            return Err(format!("distance {} m does not increase (previous row {} m)", s_m[i], s_m[i - 1]));
        }
        if v[i] < 0.0 {
            return Err(format!("negative target speed {} m/s", v[i]));
        }
        if stop[i] < 0.0 {
            return Err(format!("negative stop time {} s", stop[i]));
        }
        if stop[i] > 0.0 && v[i] > 0.0 {
            return Err(format!("stop time {} s with target speed {} km/h (a stop needs v = 0)", stop[i], crate::mps_to_kmh(v[i])));
        }
        Ok(())
    }

    /// Checks lengths, finiteness, increasing distance, non-negative speeds and stop times,
    /// and that stops have v = 0. Errors name the row (0-based index).
    pub fn validate(&self) -> Result<()> {
        let n = self.s_m.len();
        let what = || format!("reference cycle `{}`", self.name);
        if [self.v_ref_mps.len(), self.grade.len(), self.alt_m.len(), self.stop_s.len()].iter().any(|&l| l != n) {
            return Err(Error::invalid(what(), "column lengths differ"));
        }
        if n < 2 {
            return Err(Error::invalid(what(), format!("{n} rows; a cycle needs at least two")));
        }
        for i in 0..n {
            Self::check_row(&self.s_m[..=i], &self.v_ref_mps[..=i], &self.stop_s[..=i])
                .map_err(|why| Error::invalid(what(), format!("row {i} (s = {} m): {why}", self.s_m[i])))?;
            if !self.grade[i].is_finite() || !self.alt_m[i].is_finite() {
                return Err(Error::invalid(what(), format!("row {i} (s = {} m): non-finite grade or altitude", self.s_m[i])));
            }
        }
        Ok(())
    }

    /// Number of rows (grid points after resampling).
    pub fn len(&self) -> usize {
        self.s_m.len()
    }

    /// True when the cycle has no rows.
    pub fn is_empty(&self) -> bool {
        self.s_m.is_empty()
    }

    /// Length of the cycle, m.
    pub fn distance_m(&self) -> f64 {
        match (self.s_m.first(), self.s_m.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// True when row i is a stop (v = 0).
    #[inline]
    pub fn is_stop(&self, i: usize) -> bool {
        self.v_ref_mps[i] == 0.0
    }

    /// Row indices of the stops, in order (the start and the end included when they are stops).
    pub fn stop_indices(&self) -> Vec<usize> {
        (0..self.len()).filter(|&i| self.is_stop(i)).collect()
    }

    /// Number of stops.
    pub fn n_stops(&self) -> usize {
        self.v_ref_mps.iter().filter(|&&v| v == 0.0).count()
    }

    /// Total standing time at stops, s.
    pub fn total_stop_s(&self) -> f64 {
        self.stop_s.iter().sum()
    }

    /// The target speed that holds on the open interval (s_i, s_{i+1}): v_i, or after a stop
    /// the next positive target speed (0 when none follows, i.e. at the final stop).
    pub fn speed_after_mps(&self, i: usize) -> f64 {
        self.v_ref_mps[i..].iter().copied().find(|&v| v > 0.0).unwrap_or(0.0)
    }

    /// Index of the row that holds at distance `s` (the last row with s_m ≤ s; 0 before the start).
    pub fn row_at(&self, s: f64) -> usize {
        self.s_m.partition_point(|&x| x <= s).saturating_sub(1)
    }

    /// Altitude at distance `s`, m (linear within a row, constant outside the cycle).
    pub fn altitude_at(&self, s: f64) -> f64 {
        let n = self.len();
        if s <= self.s_m[0] {
            return self.alt_m[0];
        }
        if s >= self.s_m[n - 1] {
            return self.alt_m[n - 1];
        }
        let i = self.row_at(s);
        let t = (s - self.s_m[i]) / (self.s_m[i + 1] - self.s_m[i]);
        self.alt_m[i] + t * (self.alt_m[i + 1] - self.alt_m[i])
    }

    /// True when the rows lie on the uniform grid s_0 + k·ds (to 1e-9·ds).
    pub fn is_on_grid(&self, ds_m: f64) -> bool {
        let s0 = self.s_m[0];
        self.s_m.iter().enumerate().all(|(k, &s)| (s - s0 - k as f64 * ds_m).abs() <= 1e-9 * ds_m.max(1.0))
    }

    /// Resamples onto the uniform grid of step `ds_m` (module docs: stops snap to the nearest
    /// grid point, speeds hold, altitude interpolated, grade = mean slope of each step).
    pub fn resample(&self, ds_m: f64) -> Result<ReferenceCycle> {
        if !(ds_m.is_finite() && ds_m > 0.0) {
            return Err(Error::invalid("ds_m", format!("must be finite and > 0, got {ds_m}")));
        }
        self.validate()?;
        let s0 = self.s_m[0];
        let n_steps = (self.distance_m() / ds_m).round() as usize;
        if n_steps < 1 {
            return Err(Error::invalid(
                "ds_m",
                format!("{ds_m} m is longer than the cycle `{}` ({} m)", self.name, self.distance_m()),
            ));
        }
        let n = n_steps + 1;
        let s_m: Vec<f64> = (0..n).map(|k| s0 + k as f64 * ds_m).collect();
        let mut v_ref_mps = Vec::with_capacity(n);
        for &s in &s_m {
            // speed that holds at s (a stop row's point value is replaced below)
            let i = self.row_at(s + 1e-9 * ds_m);
            v_ref_mps.push(if self.is_stop(i) { self.speed_after_mps(i) } else { self.v_ref_mps[i] });
        }
        let mut stop_s = vec![0.0; n];
        let mut is_stop = vec![false; n];
        for i in self.stop_indices() {
            let k = (((self.s_m[i] - s0) / ds_m).round() as usize).min(n - 1);
            is_stop[k] = true;
            stop_s[k] += self.stop_s[i];
        }
        for k in 0..n {
            if is_stop[k] {
                v_ref_mps[k] = 0.0;
            }
        }
        let alt_m: Vec<f64> = s_m.iter().map(|&s| self.altitude_at(s)).collect();
        let mut grade: Vec<f64> = (0..n - 1).map(|k| grade_of_rise(alt_m[k + 1] - alt_m[k], ds_m)).collect();
        grade.push(self.grade[self.len() - 1]);
        Ok(ReferenceCycle { name: self.name.clone(), s_m, v_ref_mps, grade, alt_m, stop_s })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = "\u{feff}<s>,<v>,<grad>,<stop>\n0,0,0,2\n10,36,1,0\n30,18,-2,0\n50,0,0,5\n";

    #[test]
    fn parses_bom_units_and_stops() {
        let c = ReferenceCycle::from_vdri(TINY, "tiny").unwrap();
        assert_eq!(c.s_m, vec![0.0, 10.0, 30.0, 50.0]);
        assert_eq!(c.v_ref_mps, vec![0.0, 10.0, 5.0, 0.0]);
        assert_eq!(c.grade, vec![0.0, 0.01, -0.02, 0.0]);
        assert_eq!(c.stop_s, vec![2.0, 0.0, 0.0, 5.0]);
        assert_eq!(c.n_stops(), 2);
        // altitude: 0 over the first row, +sin(atan .01)·20, −sin(atan .02)·20
        let h2 = (0.01f64).atan().sin() * 20.0;
        let h3 = h2 - (0.02f64).atan().sin() * 20.0;
        assert!((c.alt_m[2] - h2).abs() < 1e-12 && (c.alt_m[3] - h3).abs() < 1e-12, "{:?}", c.alt_m);
    }

    #[test]
    fn header_order_and_extra_columns_are_respected() {
        let c = ReferenceCycle::from_vdri("<v>,<s>,<Aux_x>,<stop>\n0,0,1,3\n36,5,1,0\n0,9,1,1\n", "x").unwrap();
        assert_eq!(c.s_m, vec![0.0, 5.0, 9.0]);
        assert_eq!(c.v_ref_mps, vec![0.0, 10.0, 0.0]);
        assert_eq!(c.grade, vec![0.0; 3]);
    }

    #[test]
    fn bad_input_names_the_line() {
        for (text, line, frag) in [
            ("<s>,<v>\n0,10\n0,20\n", 3, "does not increase"),
            ("<s>,<v>\n0,10\n5,x\n", 3, "not a number"),
            ("<s>,<v>,<grad>,<stop>\n0,10,0,0\n5,10,0,3\n", 3, "stop time"),
            ("<s>,<v>\n0,-1\n5,2\n", 2, "negative"),
            ("<t>,<v>\n0,1\n", 1, "no distance column"),
            ("<s>,<v>\n0,10\n", 1, "at least two"),
        ] {
            match ReferenceCycle::from_vdri(text, "bad") {
                Err(Error::Parse { line: l, why, .. }) => {
                    assert_eq!(l, line, "{text:?}: {why}");
                    assert!(why.contains(frag), "{text:?}: {why}");
                }
                other => panic!("{text:?}: expected a parse error, got {other:?}"),
            }
        }
    }

    #[test]
    fn resample_holds_speeds_and_pins_stops() {
        let c = ReferenceCycle::from_vdri(TINY, "tiny").unwrap();
        let r = c.resample(1.0).unwrap();
        assert_eq!(r.len(), 51);
        assert_eq!(r.v_ref_mps[0], 0.0); // start stop
        assert_eq!(r.stop_s[0], 2.0);
        // after the start stop the next positive speed holds (36 km/h) although row 0 says 0
        assert!(r.v_ref_mps[1..30].iter().all(|&v| v == 10.0));
        assert!(r.v_ref_mps[30..50].iter().all(|&v| v == 5.0));
        assert_eq!(r.v_ref_mps[50], 0.0);
        assert_eq!(r.stop_s[50], 5.0);
        assert_eq!(r.n_stops(), 2);
        assert!((r.total_stop_s() - c.total_stop_s()).abs() < 1e-12);
        // altitude at the rows is exact, grade consistent with altitude steps
        for (i, &s) in c.s_m.iter().enumerate() {
            assert!((r.alt_m[s as usize] - c.alt_m[i]).abs() < 1e-12);
        }
        for k in 0..50 {
            let rise = r.alt_m[k + 1] - r.alt_m[k];
            assert!((rise - rise_m(r.grade[k], 1.0)).abs() < 1e-12);
        }
        assert!((r.grade[15] - 0.01).abs() < 1e-12 && (r.grade[35] + 0.02).abs() < 1e-12);
        // idempotent on its own grid
        assert_eq!(r.resample(1.0).unwrap(), r);
        assert!(r.is_on_grid(1.0));
    }

    #[test]
    fn resample_merges_stops_on_one_grid_point_and_rounds_the_end() {
        let c = ReferenceCycle::from_vdri("<s>,<v>,<grad>,<stop>\n0,0,0,1\n3,0,0,2\n4,20,0,0\n26,0,0,4\n", "m").unwrap();
        let r = c.resample(10.0).unwrap();
        assert_eq!(r.s_m, vec![0.0, 10.0, 20.0, 30.0]);
        assert_eq!(r.stop_s, vec![3.0, 0.0, 0.0, 4.0]);
        assert_eq!(r.n_stops(), 2);
        assert!(r.v_ref_mps[1] > 0.0 && r.v_ref_mps[2] > 0.0);
        assert!(c.resample(0.0).is_err() && c.resample(100.0).is_err());
    }

    #[test]
    fn consecutive_stops_drive_at_the_next_positive_speed() {
        let c = ReferenceCycle::from_vdri("<s>,<v>,<grad>,<stop>\n0,0,0,1\n10,0,0,2\n20,0,0,2\n30,10.8,0,0\n40,0,0,1\n", "m").unwrap();
        assert_eq!(c.speed_after_mps(0), 3.0);
        assert_eq!(c.speed_after_mps(1), 3.0);
        let r = c.resample(1.0).unwrap();
        assert_eq!(r.n_stops(), 4);
        assert!(r.v_ref_mps[11..20].iter().all(|&v| (v - 3.0).abs() < 1e-12));
    }

    fn vecto_dir() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample-data/cycles/vecto")
    }

    /// Every VECTO cycle in sample-data parses; distances increase; the stops and total stop
    /// time equal a plain count over the file's lines; resampling to 1 m keeps them and puts
    /// each stop at its own metre; the altitude closes with the grade.
    #[test]
    fn every_vecto_cycle_parses_and_resamples() {
        let mut files: Vec<_> = std::fs::read_dir(vecto_dir())
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "vdri"))
            .collect();
        files.sort();
        assert_eq!(files.len(), 5, "{files:?}");
        for path in files {
            let text = std::fs::read_to_string(&path).unwrap();
            let c = ReferenceCycle::from_vdri_file(&path).unwrap();
            // independent count over the raw lines
            let rows: Vec<Vec<f64>> = text
                .lines()
                .skip(1)
                .filter(|l| !l.trim().is_empty())
                .map(|l| l.split(',').map(|f| f.trim().parse().unwrap()).collect())
                .collect();
            let stops = rows.iter().filter(|r| r[1] == 0.0).count();
            let stop_time: f64 = rows.iter().map(|r| r[3]).sum();
            assert_eq!(c.len(), rows.len(), "{}", c.name);
            assert_eq!(c.n_stops(), stops, "{}", c.name);
            assert!((c.total_stop_s() - stop_time).abs() < 1e-9, "{}", c.name);
            assert!(c.s_m.windows(2).all(|w| w[1] > w[0]), "{}", c.name);
            assert_eq!(c.distance_m(), rows.last().unwrap()[0] - rows[0][0]);
            assert!(c.is_stop(0) && c.is_stop(c.len() - 1), "{}: VECTO cycles start and end with a stop", c.name);
            let r = c.resample(1.0).unwrap();
            assert_eq!(r.n_stops(), stops, "{}", c.name);
            assert!((r.total_stop_s() - stop_time).abs() < 1e-9);
            assert_eq!(r.len() as f64, c.distance_m() + 1.0);
            for i in c.stop_indices() {
                let k = (c.s_m[i] - c.s_m[0]) as usize;
                assert_eq!((r.v_ref_mps[k], r.stop_s[k]), (0.0, c.stop_s[i]), "{} at {} m", c.name, c.s_m[i]);
            }
            let rise: f64 = (0..c.len() - 1).map(|i| rise_m(c.grade[i], c.s_m[i + 1] - c.s_m[i])).sum();
            assert!((r.alt_m[r.len() - 1] - rise).abs() < 1e-6, "{}", c.name);
            // a 10 m grid keeps every stop unless two lie within 10 m (merged, time added)
            let r10 = c.resample(10.0).unwrap();
            assert!((r10.total_stop_s() - stop_time).abs() < 1e-9);
            let mut snapped: Vec<i64> =
                rows.iter().filter(|r| r[1] == 0.0).map(|r| ((r[0] - rows[0][0]) / 10.0).round() as i64).collect();
            snapped.dedup();
            assert_eq!(r10.n_stops(), snapped.len(), "{}", c.name);
        }
    }

    #[test]
    fn urban_delivery_has_its_27_stops() {
        // 27 rows with v = 0 in UrbanDelivery.vdri (start, 25 stops on the way, end)
        let c = ReferenceCycle::from_vdri_file(&vecto_dir().join("UrbanDelivery.vdri")).unwrap();
        assert_eq!(c.n_stops(), 27);
        assert_eq!(c.name, "UrbanDelivery");
        assert_eq!(c.distance_m(), 27816.0);
    }
}
