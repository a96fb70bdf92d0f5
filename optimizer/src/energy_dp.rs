//! Direct reference for the chapter 4 problem: dynamic programming over distance on a fine
//! speed grid, with the same force model (4.1–4.10), the same corridor and the same cost (4.12)
//! as [`crate::pmp`]. Tests and benchmarks use it to check the PMP solution (energy within
//! 0.5 %, trip time within 0.2 %), and the MPC can compare against it too.
//!
//! Where it sits: `Corridor` + `ForceModel` + β → [`solve`] → [`crate::pmp::PmpSolution`]
//! (ψ is not known to a direct method and is NaN; regimes are read from the forces).
//!
//! Method: per stop-to-stop section, the states at corridor point i are the speeds
//! v = j·dv inside [v_lo(s_i), v_hi(s_i)] (at least the nearest one). A transition a → b over
//! Δs applies the constant mean control u = (K_b − K_a)/Δs − F_env(K̄) (4.1 with K̄ the mean),
//! allowed when −F_b,max ≤ u ≤ F_t,max(K̄) (4.6, 4.8). Its cost is
//! u⁺Δs − γ_r min(u⁻, F_br,max(K̄))Δs + β̄ Δt with Δt = 2Δs/(v_a + v_b) (4.11–4.12) — exactly the
//! accounting of [`crate::pmp::evaluate`], so both solvers are measured by one ruler.

use crate::corridor::Corridor;
use crate::force::ForceModel;
use crate::pmp::{self, Beta, PmpSolution, Regime, SectionResult, SectionStatus};
use serde::{Deserialize, Serialize};

/// Settings of the direct reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnergyDpSettings {
    /// Time weight β, W.
    pub beta: Beta,
    /// Regenerative braking.
    pub regen: bool,
    /// Speed grid step, m/s (default 0.01).
    #[serde(default = "default_dv")]
    pub dv_mps: f64,
}

fn default_dv() -> f64 {
    0.01
}

impl EnergyDpSettings {
    /// Defaults (dv = 0.01 m/s) with the given β and regeneration switch.
    pub fn new(beta: Beta, regen: bool) -> Self {
        EnergyDpSettings { beta, regen, dv_mps: default_dv() }
    }
}

/// Solves every section by DP (see the module docs).
pub fn solve(corridor: &Corridor, force: &ForceModel, settings: &EnergyDpSettings) -> crate::Result<PmpSolution> {
    force.validate()?;
    pmp::validate_corridor(corridor)?;
    pmp::PmpSettings::new(settings.beta.clone(), settings.regen).validate(corridor)?;
    if !(settings.dv_mps.is_finite() && settings.dv_mps > 0.0) {
        return Err(crate::Error::invalid("dv_mps", format!("must be > 0, got {}", settings.dv_mps)));
    }
    let t0 = std::time::Instant::now();
    let n = corridor.len();
    let mut k = vec![0.0; n];
    let mut secs = Vec::new();
    for (id, i0, i1) in pmp::sections(corridor) {
        if i1 == i0 {
            k[i0] = force.kinetic_energy(corridor.v_lo_mps[i0]);
            continue;
        }
        let (ks, status) = solve_section(corridor, i0, i1, force, settings);
        k[i0..=i1].copy_from_slice(&ks);
        let (totals, _) = pmp::evaluate(corridor, i0..i1 + 1, &ks, force, &settings.beta, settings.regen);
        secs.push(SectionResult { section: id, s_start_m: corridor.s_m[i0], s_end_m: corridor.s_m[i1], status, links: 0, totals });
    }
    let (_, forces) = pmp::evaluate(corridor, 0..n, &k, force, &settings.beta, settings.regen);
    let mut regime: Vec<Regime> = (0..n - 1)
        .map(|i| {
            let kbar = 0.5 * (k[i] + k[i + 1]);
            let (ft, fbr, fbl) = (forces.f_t_n[i], forces.f_br_n[i], forces.f_bl_n[i]);
            if ft > 0.0 {
                if ft >= force.max_tractive_force(kbar) * (1.0 - 1e-3) { Regime::FullPower } else { Regime::PartialPower }
            } else if fbl < 0.0 {
                Regime::PartialBraking
            } else if fbr < 0.0 {
                if -fbr >= force.max_regen_force(kbar) * (1.0 - 1e-3) { Regime::FullRegen } else { Regime::PartialRegen }
            } else {
                Regime::Coasting
            }
        })
        .collect();
    regime.push(*regime.last().unwrap_or(&Regime::Coasting));
    let psi = vec![f64::NAN; n];
    Ok(pmp::assemble(corridor, force, &settings.beta, settings.regen, k, psi, regime, secs, t0.elapsed().as_secs_f64()))
}

/// K after one step of constant control `u` from `ka` (4.1 with the mean K̄ in the air force,
/// solved for K_b); full power iterates on F_t,max(K̄).
fn step_k(force: &ForceModel, ka: f64, h: f64, g: f64, u: impl Fn(f64) -> f64) -> f64 {
    let ca = force.air_coeff();
    let frg = force.rolling_force(g) + force.grade_force(g);
    let mut kb = ka;
    for _ in 0..4 {
        let kbar = 0.5 * (ka + kb).max(0.0);
        kb = (ka * (1.0 - 0.5 * h * ca) + h * (u(kbar) + frg)) / (1.0 + 0.5 * h * ca);
    }
    kb
}

fn solve_section(c: &Corridor, i0: usize, i1: usize, force: &ForceModel, st: &EnergyDpSettings) -> (Vec<f64>, SectionStatus) {
    let dv = st.dv_mps;
    let gamma = if st.regen { force.gamma_r } else { 0.0 };
    // speed nodes per point: both bounds exactly (a full-power lower bound or a braking upper
    // bound is then followed without quantisation) and the multiples of dv between them
    //
    // the lowest node is the lowest speed from which full power still keeps the truck at or
    // above v_lo further on (backward over the climbs it cannot take at v_lo without a run-up):
    // with v_lo itself as the lowest node, states between an infeasible node and a feasible one
    // interpolate to an infinite value, and the feasible set erodes by one node per point along
    // such a climb (Urban Delivery's benchmark corridor was reported infeasible at 24913 m)
    let npts = i1 - i0 + 1;
    // (with half the tolerance on F_t,max that transitions get: the nodes on v_min then link up
    // with slack for the rounding of node speeds, and a launch along v_lo stays feasible)
    let full = |k: f64| force.max_tractive_force(k) * (1.0 + 0.5 * pmp::LOWER_TOL);
    let mut v_min = vec![0.0; npts];
    v_min[npts - 1] = c.v_lo_mps[i1];
    for w in (0..npts - 1).rev() {
        let i = i0 + w;
        let (h, g) = (c.s_m[i + 1] - c.s_m[i], c.grade[i]);
        let need = force.kinetic_energy(v_min[w + 1]);
        let (klo, khi) = (force.kinetic_energy(c.v_lo_mps[i]), force.kinetic_energy(c.v_hi_mps[i].max(c.v_lo_mps[i])));
        let reaches = |ka: f64| step_k(force, ka, h, g, full) >= need;
        v_min[w] = if reaches(klo) {
            c.v_lo_mps[i]
        } else if !reaches(khi) {
            c.v_hi_mps[i].max(c.v_lo_mps[i])
        } else {
            let (mut a, mut b) = (klo, khi);
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if reaches(m) { b = m } else { a = m }
            }
            force.speed(b)
        };
    }
    let nodes = |i: usize| -> Vec<f64> {
        let (lo, hi) = (v_min[i - i0], c.v_hi_mps[i].max(c.v_lo_mps[i]));
        let mut v = vec![lo];
        let mut j = (lo / dv).floor() as i64 + 1;
        while (j as f64) * dv < hi - 1e-9 {
            v.push(j as f64 * dv);
            j += 1;
        }
        if hi > lo + 1e-12 {
            v.push(hi);
        }
        v
    };
    let speeds: Vec<Vec<f64>> = (i0..=i1).map(nodes).collect();
    // value function J_w(v) on the nodes, backward; J_last = 0
    let mut value: Vec<Vec<f64>> = vec![Vec::new(); npts];
    value[npts - 1] = vec![0.0; speeds[npts - 1].len()];
    let interp = |vals: &[f64], sp: &[f64], v: f64| -> f64 {
        if v < sp[0] - 1e-9 || v > sp[sp.len() - 1] + 1e-9 {
            return f64::INFINITY;
        }
        let j = sp.partition_point(|&x| x < v).min(sp.len() - 1);
        if j == 0 || (sp[j] - v).abs() < 1e-12 {
            return vals[j];
        }
        let t = (v - sp[j - 1]) / (sp[j] - sp[j - 1]);
        vals[j - 1] + t * (vals[j] - vals[j - 1])
    };
    // best move from speed va at offset w: (cost incl. J_{w+1}, next speed)
    let best_move = |w: usize, va: f64, next_val: &[f64]| -> (f64, f64) {
        let i = i0 + w;
        let h = c.s_m[i + 1] - c.s_m[i];
        let g = c.grade[i];
        let slope = force.slope_forces(g);
        let beta = 0.5 * (st.beta.at(i) + st.beta.at(i + 1));
        let sp = &speeds[w + 1];
        let ka = force.kinetic_energy(va);
        let trans = |vb: f64| -> f64 {
            let kb = force.kinetic_energy(vb);
            let kbar = 0.5 * (ka + kb);
            let u = (kb - ka) / h - force.environment_force_on(kbar, slope);
            if u > force.max_tractive_force(kbar) * (1.0 + pmp::LOWER_TOL) + 1e-9 || u < -force.f_b_max_n - 1e-9 || va + vb <= 0.0 {
                return f64::INFINITY;
            }
            let e = if u >= 0.0 { u } else { -gamma * (-u).min(force.max_regen_force(kbar)) };
            e * h + beta * 2.0 * h / (va + vb)
        };
        let mut best = (f64::INFINITY, f64::NAN);
        // node targets within the loose reachable bracket
        let vmax = va.max(sp[sp.len() - 1]);
        let fenv_max = force.environment_force_on(0.0, slope).abs() + force.air_coeff() * force.kinetic_energy(vmax);
        let va_min = force.speed((ka - h * (force.f_b_max_n + fenv_max)).max(0.0));
        let va_max = force.speed(ka + h * (force.f_t_max_n + fenv_max));
        let b0 = sp.partition_point(|&v| v < va_min - 1e-9);
        let b1 = sp.partition_point(|&v| v <= va_max + 1e-9);
        for b in b0..b1 {
            let jb = next_val[b];
            if !jb.is_finite() {
                continue;
            }
            let x = trans(sp[b]) + jb;
            if x < best.0 {
                best = (x, sp[b]);
            }
        }
        // bang controls off the grid: coasting, full power, full regeneration
        let mut specials: Vec<f64> = vec![step_k(force, ka, h, g, |_| 0.0), step_k(force, ka, h, g, |k| force.max_tractive_force(k))];
        if st.regen {
            specials.push(step_k(force, ka, h, g, |k| -force.max_regen_force(k)));
        }
        for kb in specials {
            if kb < 0.0 {
                continue;
            }
            let vb = force.speed(kb);
            let jb = interp(next_val, sp, vb);
            if !jb.is_finite() {
                continue;
            }
            let x = trans(vb) + jb;
            if x < best.0 {
                best = (x, vb);
            }
        }
        best
    };
    for w in (0..npts - 1).rev() {
        let vals: Vec<f64> = speeds[w].iter().map(|&va| best_move(w, va, &value[w + 1]).0).collect();
        value[w] = vals;
    }
    let mut ks = vec![0.0; npts];
    // forward: from the cheapest start node, the best move from the exact state each step
    let j0 = (0..value[0].len()).min_by(|&a, &b| value[0][a].total_cmp(&value[0][b])).unwrap_or(0);
    if !value[0][j0].is_finite() {
        let at = (0..npts).rev().find(|&w| value[w].iter().all(|x| !x.is_finite())).map_or(c.s_m[i0], |w| c.s_m[i0 + w]);
        for w in 0..npts {
            ks[w] = force.kinetic_energy(c.v_lo_mps[i0 + w]);
        }
        return (ks, SectionStatus::Infeasible { at_s_m: at });
    }
    let mut v = speeds[0][j0];
    ks[0] = force.kinetic_energy(v);
    for w in 0..npts - 1 {
        let (x, vb) = best_move(w, v, &value[w + 1]);
        if !x.is_finite() {
            for x in w + 1..npts {
                ks[x] = force.kinetic_energy(c.v_lo_mps[i0 + x]);
            }
            return (ks, SectionStatus::Infeasible { at_s_m: c.s_m[i0 + w] });
        }
        v = vb;
        ks[w + 1] = force.kinetic_energy(v);
    }
    (ks, SectionStatus::Solved)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::pmp::tests::{check_necessary_conditions, corridor};
    use crate::pmp::{PmpSettings, Status};

    /// PMP and the direct reference on one corridor with the Table 4.1 force model.
    pub(crate) fn compare(c: &Corridor, beta: Beta, regen: bool) -> (PmpSolution, PmpSolution) {
        let f = ForceModel::default();
        let p = pmp::solve(c, &f, &PmpSettings::new(beta.clone(), regen)).unwrap();
        let d = solve(c, &f, &EnergyDpSettings::new(beta, regen)).unwrap();
        (p, d)
    }

    fn assert_agree(p: &PmpSolution, d: &PmpSolution, what: &str) {
        let (de, dt) = p.rel_diff(d);
        let (de, dt) = (de.abs(), dt.abs());
        // PMP is the continuous optimum sampled on the grid: its cost cannot beat the DP's
        // optimum on that grid by more than the speed quantisation of the DP
        assert!(p.totals.cost_j >= d.totals.cost_j * (1.0 - 5e-4), "{what}: PMP cost {} below DP {}", p.totals.cost_j, d.totals.cost_j);
        assert!(de < 0.005, "{what}: energy PMP {} vs DP {} ({:.3} %)", p.totals.energy_net_j, d.totals.energy_net_j, 100.0 * de);
        assert!(dt < 0.002, "{what}: time PMP {} vs DP {} ({:.3} %)", p.totals.trip_time_s, d.totals.trip_time_s, 100.0 * dt);
    }

    /// A motorway climb of 3.5 % over 1 km at v_r = 80 km/h (76–84 km/h) with β of 60 km/h, so
    /// that the truck rides K_l before it: full power cannot hold 76 km/h there (11.9 kN against
    /// 11.8 kN), and the run-up that can — full power from K_l on the flat up towards K_u and on
    /// up the climb — is longer than the 800 m of a link (VECTO Long Haul at 16.9–17.7 km:
    /// 830 m). With run-ups cut at 800 m the PMP was 0.21 % above the DP here in energy and
    /// 0.34 % faster (on Long Haul it held K_l for the last 20 m of the climb with 97 N more
    /// traction than the truck has); run-ups may now run 5 km, and a feasible linking beats an
    /// infeasible one whatever its cost (4.12).
    #[test]
    fn a_run_up_longer_than_a_link_takes_a_long_climb_within_the_truck_s_traction() {
        let f = ForceModel::default();
        let c = corridor(5000.0, 2.0, 80.0 / 3.6, 4.0 / 3.6, 1.0, 0.5, |s| if (2000.0..3000.0).contains(&s) { 0.035 } else { 0.0 });
        let (p, d) = compare(&c, Beta::Constant(f.beta_for_speed(60.0 / 3.6)), false);
        assert_eq!(d.status, Status::Solved);
        // (the tolerance the PMP's linking allows on F_t,max: 11.8 N at 76 km/h)
        let tol = pmp::LOWER_TOL * f.max_tractive_force(f.kinetic_energy(76.0 / 3.6));
        assert!(p.totals.max_traction_excess_n < tol, "traction {} N beyond F_t,max", p.totals.max_traction_excess_n);
        let (de, dt) = p.rel_diff(&d);
        assert!(de.abs() < 0.005 && dt.abs() < 0.002, "energy {:+.3} %, time {:+.3} %", 100.0 * de, 100.0 * dt);
    }

    #[test]
    fn dp_matches_pmp_on_a_flat_section() {
        let f = ForceModel::default();
        let c = corridor(2000.0, 2.0, 14.0, 2.0, 0.6, 0.3, |_| 0.0);
        let (p, d) = compare(&c, Beta::Constant(f.beta_for_speed(14.0)), false);
        assert_eq!(p.status, Status::Solved);
        assert_agree(&p, &d, "flat");
    }

    /// A 5 % climb of 120 m that full power cannot take at v_lo = 19 m/s (13.2 kN available
    /// against 15.4 kN needed) but can after a run-up from v_hi = 20 m/s. The DP's lowest node
    /// per point is the lowest speed from which full power stays above v_lo; with v_lo itself as
    /// the lowest node its feasible set eroded by one node per point up the climb and the
    /// section was reported infeasible (as Urban Delivery's benchmark corridor at 24913 m; this
    /// test fails that way without it). The PMP's builder has no run-up and falls below v_lo;
    /// the run-up link of `pmp::regen` (full power ahead of the climb, coasting back down after
    /// it) makes it feasible, and both solvers agree.
    #[test]
    fn dp_and_pmp_take_a_run_up_where_full_power_cannot_hold_v_lo() {
        let f = ForceModel::default();
        let mut c = corridor(2400.0, 1.0, 19.5, 0.5, 0.6, 0.3, |s| if (1400.0..1520.0).contains(&s) { 0.05 } else { 0.0 });
        // the helper caps v_lo by full power from the start; a corridor from fleet statistics
        // does not know the truck, so v_lo stays at v_ref − v∆ over the climb
        for i in 0..c.len() {
            if (1000.0..2000.0).contains(&c.s_m[i]) {
                c.v_lo_mps[i] = 19.0;
            }
        }
        let (p, d) = compare(&c, Beta::Constant(f.beta_for_speed(19.5)), false);
        assert_eq!(d.status, Status::Solved, "{:?}", d.sections);
        // within the tolerance on F_t,max that the DP's transitions get (pmp::LOWER_TOL)
        let tol = pmp::LOWER_TOL * f.f_t_max_n;
        assert!(p.totals.max_traction_excess_n < tol && d.totals.max_traction_excess_n < tol, "traction excess PMP {} / DP {} N", p.totals.max_traction_excess_n, d.totals.max_traction_excess_n);
        for (what, sol) in [("PMP", &p), ("DP", &d)] {
            let below = (0..c.len()).find(|&i| sol.k_j[i] < f.kinetic_energy(c.v_lo_mps[i]) * (1.0 - 1e-6) - 1.0);
            assert!(below.is_none(), "{what} below v_lo at {:?} m", below.map(|i| (c.s_m[i], sol.v_mps[i], c.v_lo_mps[i])));
        }
        // the run-up: near v_hi at the foot of the climb
        let foot = c.s_m.iter().position(|&s| s >= 1400.0).unwrap();
        assert!(d.v_mps[foot] > 19.8 && p.v_mps[foot] > 19.8, "DP {} / PMP {} m/s at the foot", d.v_mps[foot], p.v_mps[foot]);
        // both are optimal to 0.05 % in cost (4.12); the optimum is flat in how the run-up trades
        // energy against time (measured: cost −0.001 %, energy −0.13 %, time +0.21 %), so trip
        // time is not compared here (the whole-cycle comparison is in the golden tests)
        let dc = (p.totals.cost_j - d.totals.cost_j) / d.totals.cost_j;
        let (de, _) = p.rel_diff(&d);
        assert!(dc.abs() < 5e-4 && de.abs() < 0.005, "run-up: cost {:+.4} %, energy {:+.4} %", 100.0 * dc, 100.0 * de);
    }

    /// ~55 s in debug (fine DP grid, two modes); run with
    /// `cargo test -p corridor-optimizer --release energy_dp -- --ignored` (or in debug with patience).
    #[test]
    #[ignore = "slow in debug (~55 s); run with --ignored"]
    fn dp_matches_pmp_on_a_downhill_with_and_without_regen() {
        let f = ForceModel::default();
        let c = corridor(3200.0, 2.0, 15.0, 4.0, 0.6, 0.3, |s| if (1200.0..1500.0).contains(&s) { -0.03 } else { 0.0 });
        for regen in [false, true] {
            let (p, d) = compare(&c, Beta::Constant(f.beta_for_speed(15.0)), regen);
            assert_agree(&p, &d, if regen { "downhill regen" } else { "downhill" });
            if !regen {
                check_necessary_conditions(&c, &f, &Beta::Constant(f.beta_for_speed(15.0)), &p, regen);
            }
        }
    }

    #[test]
    fn regen_consumes_less_net_energy() {
        let f = ForceModel::default();
        let c = corridor(2000.0, 2.0, 15.0, 2.0, 0.6, 0.3, |_| 0.0);
        let beta = Beta::Constant(f.beta_for_speed(15.0));
        let a = solve(&c, &f, &EnergyDpSettings::new(beta.clone(), false)).unwrap();
        let b = solve(&c, &f, &EnergyDpSettings::new(beta, true)).unwrap();
        assert!(b.totals.cost_j < a.totals.cost_j);
        assert!(b.totals.energy_regen_j > 0.0);
    }

    #[test]
    fn energy_balance_closes() {
        // E_in − E_regen = losses (air, rolling, braking) + ΔPE between two stops
        let f = ForceModel::default();
        let c = corridor(2500.0, 2.0, 15.0, 3.0, 0.6, 0.3, |s| if s > 1000.0 { 0.01 } else { -0.005 });
        let (p, _) = compare(&c, Beta::Constant(f.beta_for_speed(15.0)), true);
        let t = p.totals;
        let dpe: f64 = (0..c.len() - 1).map(|i| -f.grade_force(c.grade[i]) * (c.s_m[i + 1] - c.s_m[i])).sum();
        let lhs = t.energy_in_j - t.energy_regen_j;
        let rhs = t.loss_air_j + t.loss_roll_j + t.loss_brake_j + dpe;
        assert!((lhs - rhs).abs() < 1e-6 * lhs.abs(), "{lhs} vs {rhs}");
    }
}
