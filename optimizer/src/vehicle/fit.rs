//! Linear least-squares fits used by the powertrain: the engine drag line T_d(ω) = d0 + d1 ω
//! (5.6) and the loss planes T_loss(ω, T) = k1 ω + k2 |T| + k3 (5.11) of gearbox and axle.

use serde::{Deserialize, Serialize};

/// Residuals of a fit over its data points, N·m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FitError {
    /// Number of data points.
    pub n: usize,
    /// Root-mean-square residual, N·m.
    pub rms_nm: f64,
    /// Largest absolute residual, N·m.
    pub max_abs_nm: f64,
}

impl FitError {
    fn of(residuals: impl Iterator<Item = f64>) -> FitError {
        let (mut n, mut ss, mut mx) = (0usize, 0.0, 0.0f64);
        for r in residuals {
            n += 1;
            ss += r * r;
            mx = mx.max(r.abs());
        }
        FitError { n, rms_nm: (ss / n.max(1) as f64).sqrt(), max_abs_nm: mx }
    }
}

/// A loss plane T_loss = k1 ω + k2 |T| + k3 (5.11), N·m at the component input.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LossPlane {
    /// N·m per rad/s.
    pub k1: f64,
    /// Dimensionless.
    pub k2: f64,
    /// N·m.
    pub k3: f64,
    /// Fit residuals against the loss map.
    pub fit: FitError,
}

impl LossPlane {
    /// Loss torque at input speed ω (rad/s) and input torque T (N·m), never negative.
    #[inline]
    pub fn loss_nm(&self, omega: f64, torque: f64) -> f64 {
        (self.k1 * omega + self.k2 * torque.abs() + self.k3).max(0.0)
    }

    /// Input torque T that delivers output torque `out` = T − loss(ω, T) (inverse for
    /// 0 ≤ k2 < 1 where the loss is not clamped).
    pub fn input_for_output(&self, omega: f64, out: f64) -> f64 {
        let r = out + self.k1 * omega + self.k3;
        if r >= 0.0 { r / (1.0 - self.k2) } else { r / (1.0 + self.k2) }
    }

    /// A lossless plane.
    pub fn zero() -> LossPlane {
        LossPlane { k1: 0.0, k2: 0.0, k3: 0.0, fit: FitError { n: 0, rms_nm: 0.0, max_abs_nm: 0.0 } }
    }
}

/// Least-squares plane through (ω, T, loss) points.
pub fn fit_plane(points: &[(f64, f64, f64)], what: &str) -> crate::Result<LossPlane> {
    if points.len() < 3 {
        return Err(crate::Error::invalid(what, "loss map needs at least 3 points"));
    }
    let a = nalgebra::DMatrix::from_fn(points.len(), 3, |i, j| match j {
        0 => points[i].0,
        1 => points[i].1.abs(),
        _ => 1.0,
    });
    let b = nalgebra::DVector::from_iterator(points.len(), points.iter().map(|p| p.2));
    let k = a
        .clone()
        .svd(true, true)
        .solve(&b, 1e-12)
        .map_err(|e| crate::Error::invalid(what, format!("plane fit failed: {e}")))?;
    let (k1, k2, k3) = (k[0], k[1], k[2]);
    if !(0.0..1.0).contains(&k2) {
        return Err(crate::Error::invalid(what, format!("fitted k2 = {k2} outside [0, 1)")));
    }
    let fit = FitError::of(points.iter().map(|&(w, t, l)| k1 * w + k2 * t.abs() + k3 - l));
    Ok(LossPlane { k1, k2, k3, fit })
}

/// Least-squares line y = d0 + d1 x; returns (d0, d1, residuals).
pub fn fit_line(points: &[(f64, f64)], what: &str) -> crate::Result<(f64, f64, FitError)> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return Err(crate::Error::invalid(what, "line fit needs at least 2 points"));
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= 0.0 {
        return Err(crate::Error::invalid(what, "line fit needs two distinct x"));
    }
    let d1 = sxy / sxx;
    let d0 = my - d1 * mx;
    Ok((d0, d1, FitError::of(points.iter().map(|&(x, y)| d0 + d1 * x - y))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_recovers_exact_plane() {
        let mut pts = Vec::new();
        for w in [0.0, 50.0, 100.0, 200.0] {
            for t in [-300.0, -100.0, 0.0, 400.0, 1000.0] {
                pts.push((w, t, 0.05 * w + 0.02 * f64::abs(t) + 3.0));
            }
        }
        let p = fit_plane(&pts, "t").unwrap();
        assert!((p.k1 - 0.05).abs() < 1e-10 && (p.k2 - 0.02).abs() < 1e-10 && (p.k3 - 3.0).abs() < 1e-9);
        assert!(p.fit.max_abs_nm < 1e-9);
        // inverse
        for (w, out) in [(100.0, 500.0), (100.0, -400.0), (10.0, -2.0)] {
            let t = p.input_for_output(w, out);
            assert!((t - p.loss_nm(w, t) - out).abs() < 1e-9);
        }
    }

    #[test]
    fn line_fit() {
        let (d0, d1, e) = fit_line(&[(0.0, 1.0), (1.0, 3.0), (2.0, 5.0)], "l").unwrap();
        assert!((d0 - 1.0).abs() < 1e-12 && (d1 - 2.0).abs() < 1e-12 && e.max_abs_nm < 1e-12);
    }
}
