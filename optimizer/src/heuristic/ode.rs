//! Adaptive Dormand–Prince 5(4) integrator (the method of Matlab's `ode45`, which the thesis
//! uses in section 6.3.1) for a two-state system y = (v, t) over distance x; the step may be
//! negative (backward integration).

/// Butcher tableau of Dormand & Prince (1980), RK5(4)7M.
const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
    [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
    [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
];
/// 5th-order weights (= last row of A, FSAL).
const B5: [f64; 7] = [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0];
/// B5 − B4 (error estimate weights).
const E: [f64; 7] = [71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0];

pub type Y = [f64; 2];

/// Tolerances of [`integrate`].
#[derive(Debug, Clone, Copy)]
pub struct Tol {
    pub rtol: f64,
    pub atol: f64,
}

/// Integrates y' = f(x, y) from `x0` towards `x1` (either direction). After every accepted step
/// `on_step(x, y)` is called; returning `false` stops the integration there. Returns the last
/// (x, y), whether `on_step` stopped it, and the step size to try next.
pub fn integrate(f: &dyn Fn(f64, &Y) -> Y, x0: f64, x1: f64, y0: Y, h0: f64, tol: Tol, on_step: &mut dyn FnMut(f64, &Y) -> bool) -> (f64, Y, bool, f64) {
    let dir = if x1 >= x0 { 1.0 } else { -1.0 };
    let span = (x1 - x0).abs();
    let mut x = x0;
    let mut y = y0;
    let mut h = h0.abs().min(span).max(1e-9 * span.max(1.0));
    if span == 0.0 {
        return (x, y, false, h0);
    }
    let mut k = [[0.0; 2]; 7];
    k[0] = f(x, &y);
    let mut n_fail = 0;
    loop {
        let rem = (x1 - x) * dir;
        if rem <= 1e-12 * span.max(1.0) {
            return (x1, y, false, h);
        }
        let last = h >= rem;
        let hs = if last { rem } else { h } * dir;
        for i in 1..7 {
            let mut yi = y;
            for (j, kj) in k.iter().enumerate().take(i) {
                yi[0] += hs * A[i][j] * kj[0];
                yi[1] += hs * A[i][j] * kj[1];
            }
            k[i] = f(x + C[i] * hs, &yi);
        }
        let mut yn = y;
        let mut err: f64 = 0.0;
        for c in 0..2 {
            let mut d = 0.0;
            for i in 0..7 {
                yn[c] += hs * B5[i] * k[i][c];
                d += hs * E[i] * k[i][c];
            }
            let sc = tol.atol + tol.rtol * y[c].abs().max(yn[c].abs());
            err = err.max((d / sc).abs());
        }
        if err <= 1.0 || !err.is_finite() && n_fail > 30 {
            x = if last { x1 } else { x + hs };
            y = yn;
            k[0] = k[6];
            n_fail = 0;
            let fac = if err == 0.0 { 5.0 } else { (0.9 * err.powf(-0.2)).clamp(0.2, 5.0) };
            let h_used = hs.abs();
            h = h_used * fac;
            if !on_step(x, &y) {
                return (x, y, true, h);
            }
            if last {
                return (x, y, false, h.max(h_used));
            }
        } else {
            n_fail += 1;
            h = hs.abs() * if err.is_finite() { (0.9 * err.powf(-0.2)).clamp(0.1, 0.9) } else { 0.1 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponential_decay_matches_closed_form_both_directions() {
        // v' = -v, t' = 1 from x = 0 to 3, and back
        let f = |_x: f64, y: &Y| [-y[0], 1.0];
        let tol = Tol { rtol: 1e-9, atol: 1e-12 };
        let mut n = 0;
        let (x, y, stopped, _) = integrate(&f, 0.0, 3.0, [1.0, 0.0], 0.1, tol, &mut |_, _| {
            n += 1;
            true
        });
        assert!(!stopped && x == 3.0);
        assert!((y[0] - (-3.0f64).exp()).abs() < 1e-9, "{}", y[0]);
        assert!((y[1] - 3.0).abs() < 1e-12);
        assert!(n > 3 && n < 200, "{n} steps");
        let (_, yb, _, _) = integrate(&f, 3.0, 0.0, y, 0.1, tol, &mut |_, _| true);
        assert!((yb[0] - 1.0).abs() < 1e-8 && yb[1].abs() < 1e-9, "{yb:?}");
    }

    #[test]
    fn on_step_can_stop_early() {
        let f = |_x: f64, _y: &Y| [1.0, 0.0];
        let tol = Tol { rtol: 1e-6, atol: 1e-9 };
        let (x, y, stopped, _) = integrate(&f, 0.0, 10.0, [0.0, 0.0], 0.5, tol, &mut |_, y| y[0] < 2.0);
        assert!(stopped && x >= 2.0 && x < 10.0 && (y[0] - x).abs() < 1e-12);
    }
}
