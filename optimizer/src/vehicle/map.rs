//! Engine fuel map ṁ_f(ω, T_fw) (thesis eq. 5.7) from scattered VECTO `.vmap` points, and
//! piecewise-linear curves (full-load, drag).
//!
//! VECTO fuel maps are measured on engine-speed rows: at each speed a set of torques from the
//! motored (drag) point up to full load. The map is triangulated strip by strip: between two
//! neighbouring speed rows the two sorted torque polylines are zipped into triangles, so the
//! triangulated region is exactly the area between the map's own drag and full-load polylines.
//! (A Delaunay triangulation of the convex hull would silently extrapolate across every concave
//! part of the full-load curve.) Inside a triangle the fuel flow is the barycentric (linear)
//! interpolation of its three corners, so every map point is reproduced exactly and a query
//! outside the triangulated region returns `None` — the map is never extrapolated.
//!
//! The motored point of each row (fuel 0 at negative torque) is re-anchored on the fitted drag
//! line T_fw = −T_d(ω) (5.6), so that coasting with gear (5.9) costs exactly zero fuel at the
//! model's own lower torque bound; the fired points (fuel > 0) are kept as measured.

use serde::{Deserialize, Serialize};

/// A piecewise-linear curve y(x) through points with strictly increasing x.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

impl Curve {
    /// Builds a curve; x must be strictly increasing and have at least two points.
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> crate::Result<Curve> {
        if x.len() != y.len() || x.len() < 2 {
            return Err(crate::Error::invalid("curve", format!("needs >= 2 points of (x, y), got {}", x.len())));
        }
        if x.windows(2).any(|w| !(w[1] > w[0])) {
            return Err(crate::Error::invalid("curve", "x must be strictly increasing"));
        }
        Ok(Curve { x, y })
    }

    /// First and last x.
    pub fn range(&self) -> (f64, f64) {
        (self.x[0], *self.x.last().unwrap())
    }

    /// Linear interpolation; `None` outside [x0, xn] (beyond a relative tolerance of 1e-9).
    pub fn eval(&self, x: f64) -> Option<f64> {
        let (lo, hi) = self.range();
        let tol = 1e-9 * (hi - lo);
        if !(x >= lo - tol && x <= hi + tol) {
            return None;
        }
        let x = x.clamp(lo, hi);
        let i = match self.x.partition_point(|&xi| xi <= x) {
            0 => 0,
            n if n >= self.x.len() => self.x.len() - 2,
            n => n - 1,
        };
        let t = (x - self.x[i]) / (self.x[i + 1] - self.x[i]);
        Some(self.y[i] + t * (self.y[i + 1] - self.y[i]))
    }
}

/// One speed row of the fuel map: torques strictly increasing, fuel flows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Row {
    omega_radps: f64,
    torque_nm: Vec<f64>,
    fuel_gps: Vec<f64>,
}

/// Triangulated fuel map over (ω rad/s, T_fw N·m) → g/s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FuelMap {
    rows: Vec<Row>,
    /// Per strip (between row i and i+1): triangles as ((row, idx) × 3).
    strips: Vec<Vec<[(u8, u16); 3]>>,
}

/// A raw map point: engine speed rad/s, flywheel torque N·m, fuel g/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapPoint {
    pub omega_radps: f64,
    pub torque_nm: f64,
    pub fuel_gps: f64,
}

impl FuelMap {
    /// Triangulates map points grouped into speed rows. `drag_nm(ω)` is the fitted drag torque
    /// T_d(ω) (positive); each row's motored point is replaced by (ω, −T_d(ω), 0), points below
    /// −T_d(ω) are dropped. Errors when fewer than two rows with two points remain.
    pub fn new(points: &[MapPoint], drag_nm: impl Fn(f64) -> f64, source: &str) -> crate::Result<FuelMap> {
        let mut pts: Vec<MapPoint> = points.to_vec();
        if pts.iter().any(|p| !(p.omega_radps.is_finite() && p.torque_nm.is_finite() && p.fuel_gps.is_finite())) {
            return Err(crate::Error::invalid(source, "fuel map has non-finite values"));
        }
        pts.sort_by(|a, b| a.omega_radps.total_cmp(&b.omega_radps).then(a.torque_nm.total_cmp(&b.torque_nm)));
        let mut rows: Vec<Row> = Vec::new();
        let mut i = 0;
        while i < pts.len() {
            let w = pts[i].omega_radps;
            let mut j = i;
            while j < pts.len() && (pts[j].omega_radps - w).abs() <= 1e-9 * w.abs().max(1.0) {
                j += 1;
            }
            let lower = -drag_nm(w);
            let mut torque = vec![lower];
            let mut fuel = vec![0.0];
            for p in &pts[i..j] {
                let motored = p.fuel_gps == 0.0 && p.torque_nm < 0.0;
                if motored || p.torque_nm <= lower + 1e-9 {
                    continue;
                }
                if p.torque_nm <= *torque.last().unwrap() {
                    return Err(crate::Error::invalid(source, format!("duplicate torque {} N·m at {:.1} rad/s", p.torque_nm, w)));
                }
                torque.push(p.torque_nm);
                fuel.push(p.fuel_gps);
            }
            if torque.len() >= 2 {
                rows.push(Row { omega_radps: w, torque_nm: torque, fuel_gps: fuel });
            }
            i = j;
        }
        if rows.len() < 2 {
            return Err(crate::Error::invalid(source, "fuel map needs at least two engine-speed rows"));
        }
        if rows.len() > 255 || rows.iter().any(|r| r.torque_nm.len() > u16::MAX as usize) {
            return Err(crate::Error::invalid(source, "fuel map too large"));
        }
        let mut strips = Vec::with_capacity(rows.len() - 1);
        for r in 0..rows.len() - 1 {
            strips.push(zip_strip(&rows[r], &rows[r + 1], r as u8));
        }
        Ok(FuelMap { rows, strips })
    }

    /// Speed range of the map, rad/s.
    pub fn speed_range_radps(&self) -> (f64, f64) {
        (self.rows[0].omega_radps, self.rows.last().unwrap().omega_radps)
    }

    /// The map's upper edge (highest torque, linear between rows) at ω; `None` outside.
    pub fn max_torque_nm(&self, omega: f64) -> Option<f64> {
        let (r, t) = self.strip_of(omega)?;
        let a = *self.rows[r].torque_nm.last().unwrap();
        let b = *self.rows[r + 1].torque_nm.last().unwrap();
        Some(a + t * (b - a))
    }

    /// The map's lower edge at ω (−T_d(ω) by construction); `None` outside.
    pub fn min_torque_nm(&self, omega: f64) -> Option<f64> {
        let (r, t) = self.strip_of(omega)?;
        let a = self.rows[r].torque_nm[0];
        let b = self.rows[r + 1].torque_nm[0];
        Some(a + t * (b - a))
    }

    /// Strip index and fraction of ω within it.
    fn strip_of(&self, omega: f64) -> Option<(usize, f64)> {
        let (lo, hi) = self.speed_range_radps();
        let tol = 1e-9 * (hi - lo);
        if !(omega >= lo - tol && omega <= hi + tol) {
            return None;
        }
        let w = omega.clamp(lo, hi);
        let n = self.rows.partition_point(|r| r.omega_radps <= w);
        let r = n.saturating_sub(1).min(self.rows.len() - 2);
        let (a, b) = (self.rows[r].omega_radps, self.rows[r + 1].omega_radps);
        Some((r, (w - a) / (b - a)))
    }

    fn corner(&self, c: (u8, u16)) -> (f64, f64, f64) {
        let row = &self.rows[c.0 as usize];
        (row.omega_radps, row.torque_nm[c.1 as usize], row.fuel_gps[c.1 as usize])
    }

    /// Fuel flow at (ω, T_fw), g/s, by barycentric interpolation in the triangle that contains
    /// the point; `None` outside the triangulated map.
    pub fn fuel_gps(&self, omega: f64, torque: f64) -> Option<f64> {
        if !torque.is_finite() {
            return None;
        }
        let (r, _) = self.strip_of(omega)?;
        let (lo, hi) = self.speed_range_radps();
        let w = omega.clamp(lo, hi);
        // scale ω to a torque-like range so the barycentric tolerance is isotropic
        let tri = &self.strips[r];
        let mut best: Option<(f64, f64)> = None; // (min barycentric, value)
        for t in tri {
            let (x1, y1, f1) = self.corner(t[0]);
            let (x2, y2, f2) = self.corner(t[1]);
            let (x3, y3, f3) = self.corner(t[2]);
            let det = (y2 - y3) * (x1 - x3) + (x3 - x2) * (y1 - y3);
            let l1 = ((y2 - y3) * (w - x3) + (x3 - x2) * (torque - y3)) / det;
            let l2 = ((y3 - y1) * (w - x3) + (x1 - x3) * (torque - y3)) / det;
            let l3 = 1.0 - l1 - l2;
            let m = l1.min(l2).min(l3);
            if m >= 0.0 {
                return Some((l1 * f1 + l2 * f2 + l3 * f3).max(0.0));
            }
            if best.is_none_or(|(bm, _)| m > bm) {
                best = Some((m, (l1 * f1 + l2 * f2 + l3 * f3).max(0.0)));
            }
        }
        // rounding at a shared edge or on the boundary: accept a 1e-9 barycentric slack
        match best {
            Some((m, v)) if m >= -1e-9 => Some(v),
            _ => None,
        }
    }

    /// Every stored point (ω, T, fuel) — the measured fired points and the re-anchored motored
    /// points — for tests and reports.
    pub fn points(&self) -> Vec<MapPoint> {
        self.rows
            .iter()
            .flat_map(|r| {
                r.torque_nm.iter().zip(&r.fuel_gps).map(move |(&t, &f)| MapPoint { omega_radps: r.omega_radps, torque_nm: t, fuel_gps: f })
            })
            .collect()
    }
}

/// Zips two sorted torque polylines at two engine speeds into triangles: from the bottom edge
/// (a0, b0) up, advance on the row whose next point is lower in normalised torque (position
/// within the row's own torque span), which keeps triangles well shaped.
fn zip_strip(a: &Row, b: &Row, ra: u8) -> Vec<[(u8, u16); 3]> {
    let rb = ra + 1;
    let norm = |row: &Row, i: usize| {
        let lo = row.torque_nm[0];
        let hi = *row.torque_nm.last().unwrap();
        (row.torque_nm[i] - lo) / (hi - lo)
    };
    let (na, nb) = (a.torque_nm.len(), b.torque_nm.len());
    let (mut i, mut j) = (0usize, 0usize);
    let mut out = Vec::with_capacity(na + nb);
    while i + 1 < na || j + 1 < nb {
        let advance_a = if i + 1 >= na {
            false
        } else if j + 1 >= nb {
            true
        } else {
            norm(a, i + 1) <= norm(b, j + 1)
        };
        if advance_a {
            out.push([(ra, i as u16), (ra, (i + 1) as u16), (rb, j as u16)]);
            i += 1;
        } else {
            out.push([(ra, i as u16), (rb, j as u16), (rb, (j + 1) as u16)]);
            j += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy() -> FuelMap {
        let p = |w: f64, t: f64, f: f64| MapPoint { omega_radps: w, torque_nm: t, fuel_gps: f };
        let pts = vec![
            p(100.0, -100.0, 0.0),
            p(100.0, 0.0, 1.0),
            p(100.0, 500.0, 5.0),
            p(200.0, -150.0, 0.0),
            p(200.0, 0.0, 2.0),
            p(200.0, 300.0, 4.0),
            p(200.0, 800.0, 9.0),
        ];
        FuelMap::new(&pts, |w| 50.0 + 0.5 * w, "toy").unwrap()
    }

    #[test]
    fn reproduces_points_and_refuses_outside() {
        let m = toy();
        for p in m.points() {
            let f = m.fuel_gps(p.omega_radps, p.torque_nm).unwrap();
            assert!((f - p.fuel_gps).abs() < 1e-12, "{p:?} -> {f}");
        }
        assert_eq!(m.fuel_gps(99.0, 0.0), None);
        assert_eq!(m.fuel_gps(201.0, 0.0), None);
        assert_eq!(m.fuel_gps(100.0, 501.0), None);
        assert_eq!(m.fuel_gps(150.0, 651.0), None); // above the upper edge (500 + 800)/2
        assert!(m.fuel_gps(150.0, 649.0).is_some());
        assert_eq!(m.fuel_gps(100.0, -101.0), None);
        // motored point re-anchored at −T_d(100) = −100
        assert_eq!(m.fuel_gps(100.0, -100.0), Some(0.0));
    }

    #[test]
    fn linear_inside_triangle() {
        let m = toy();
        // on row 200 halfway between 0 (2 g/s) and 300 (4 g/s)
        assert!((m.fuel_gps(200.0, 150.0).unwrap() - 3.0).abs() < 1e-12);
    }

    #[test]
    fn curve_interpolates_and_refuses_outside() {
        let c = Curve::new(vec![0.0, 1.0, 3.0], vec![0.0, 2.0, 0.0]).unwrap();
        assert_eq!(c.eval(0.5), Some(1.0));
        assert_eq!(c.eval(2.0), Some(1.0));
        assert_eq!(c.eval(3.0), Some(0.0));
        assert_eq!(c.eval(3.1), None);
        assert!(Curve::new(vec![0.0, 0.0], vec![1.0, 2.0]).is_err());
    }
}
