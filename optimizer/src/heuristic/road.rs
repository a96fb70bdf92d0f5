//! A road over distance: node positions, altitude and the slope of each segment between nodes.
//! Parses the AAC2016 benchmark road (`s_m,slope_rad,alt_m`, slope every 12 m) and builds
//! synthetic roads for tests.

/// A road: nodes `s_m[0] = 0 < s_m[1] < …`, altitude at each node, grade (rise over run,
/// tan α) of each segment `[s_m[i], s_m[i+1]]` (`grade.len() == s_m.len() - 1`).
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    pub s_m: Vec<f64>,
    pub alt_m: Vec<f64>,
    pub grade: Vec<f64>,
}

impl Road {
    /// A road from segments `(length_m, grade)`, each cut into steps of at most `ds_m`.
    pub fn from_segments(ds_m: f64, segments: &[(f64, f64)]) -> crate::Result<Road> {
        if !(ds_m > 0.0) || segments.is_empty() {
            return Err(crate::Error::invalid("road segments", "need ds_m > 0 and at least one segment"));
        }
        let mut r = Road { s_m: vec![0.0], alt_m: vec![0.0], grade: vec![] };
        for &(len, g) in segments {
            if !(len > 0.0) || !g.is_finite() {
                return Err(crate::Error::invalid("road segment", format!("length {len} m, grade {g}")));
            }
            let n = (len / ds_m).ceil().max(1.0) as usize;
            let h = len / n as f64;
            for _ in 0..n {
                let s = *r.s_m.last().unwrap() + h;
                let a = *r.alt_m.last().unwrap() + h * g;
                r.s_m.push(s);
                r.alt_m.push(a);
                r.grade.push(g);
            }
        }
        Ok(r)
    }

    /// Parses `s_m,slope_rad,alt_m` CSV text (comment lines `#`, one header line). The slope
    /// at row k belongs to the segment that ends at `s_m[k]` (the file's altitude is
    /// h_0 + Σ Δs sin(slope)); a node at s = 0 is added with the altitude that implies.
    pub fn parse_csv(text: &str, source_name: &str) -> crate::Result<Road> {
        let perr = |line: usize, why: String| crate::Error::Parse { source_name: source_name.to_string(), line, why };
        let mut header_seen = false;
        let mut rows: Vec<(f64, f64, f64)> = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            if !header_seen {
                let cols: Vec<&str> = line.split(',').map(str::trim).collect();
                if cols.len() < 3 || cols[0] != "s_m" || cols[1] != "slope_rad" || cols[2] != "alt_m" {
                    return Err(perr(i + 1, format!("expected header `s_m,slope_rad,alt_m`, found `{line}`")));
                }
                header_seen = true;
                continue;
            }
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            if f.len() < 3 {
                return Err(perr(i + 1, format!("expected 3 fields, found {}", f.len())));
            }
            let num = |k: usize, name: &str| f[k].parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| perr(i + 1, format!("{name}: not a number: `{}`", f[k])));
            let (s, a, h) = (num(0, "s_m")?, num(1, "slope_rad")?, num(2, "alt_m")?);
            if let Some(&(sp, _, _)) = rows.last() {
                if !(s > sp) {
                    return Err(perr(i + 1, format!("s_m not increasing: {s} after {sp}")));
                }
            } else if !(s > 0.0) {
                return Err(perr(i + 1, format!("first s_m must be > 0, found {s}")));
            }
            if a.abs() >= 0.5 {
                return Err(perr(i + 1, format!("slope {a} rad is not a road slope")));
            }
            rows.push((s, a, h));
        }
        if rows.len() < 2 {
            return Err(perr(0, "fewer than 2 data rows".into()));
        }
        let (s1, a1, h1) = rows[0];
        let mut r = Road { s_m: vec![0.0], alt_m: vec![h1 - s1 * a1.sin()], grade: vec![] };
        for &(s, a, h) in &rows {
            r.s_m.push(s);
            r.alt_m.push(h);
            r.grade.push(a.tan());
        }
        Ok(r)
    }

    /// Total length, m.
    pub fn length_m(&self) -> f64 {
        *self.s_m.last().unwrap_or(&0.0)
    }

    /// Index of the segment containing `s` (clamped to the road).
    pub fn segment_at(&self, s: f64) -> usize {
        let n = self.grade.len();
        match self.s_m.partition_point(|&x| x <= s) {
            0 => 0,
            k => (k - 1).min(n - 1),
        }
    }

    /// Grade of the segment containing `s`.
    pub fn grade_at(&self, s: f64) -> f64 {
        self.grade[self.segment_at(s)]
    }

    /// Altitude at `s` (linear between nodes), m.
    pub fn alt_at(&self, s: f64) -> f64 {
        let i = self.segment_at(s);
        let (s0, s1) = (self.s_m[i], self.s_m[i + 1]);
        let w = ((s - s0) / (s1 - s0)).clamp(0.0, 1.0);
        self.alt_m[i] + w * (self.alt_m[i + 1] - self.alt_m[i])
    }
}
