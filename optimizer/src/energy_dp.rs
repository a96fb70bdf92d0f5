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

fn solve_section(c: &Corridor, i0: usize, i1: usize, force: &ForceModel, st: &EnergyDpSettings) -> (Vec<f64>, SectionStatus) {
    let dv = st.dv_mps;
    let gamma = if st.regen { force.gamma_r } else { 0.0 };
    let m = force.mass_kg;
    // node range per point
    let range = |i: usize| -> (i64, i64) {
        let lo = (c.v_lo_mps[i] / dv - 1e-9).ceil() as i64;
        let hi = (c.v_hi_mps[i].max(c.v_lo_mps[i]) / dv + 1e-9).floor() as i64;
        if hi >= lo { (lo, hi) } else { let j = (0.5 * (c.v_lo_mps[i] + c.v_hi_mps[i]) / dv).round() as i64; (j, j) }
    };
    let npts = i1 - i0 + 1;
    let ranges: Vec<(i64, i64)> = (i0..=i1).map(range).collect();
    let kin = |j: i64| 0.5 * m * (j as f64 * dv).powi(2);
    let mut cost: Vec<f64> = vec![0.0; (ranges[0].1 - ranges[0].0 + 1) as usize];
    let mut pred: Vec<Vec<u32>> = Vec::with_capacity(npts);
    pred.push(vec![u32::MAX; cost.len()]);
    let mut infeasible_at = None;
    for w in 0..npts - 1 {
        let i = i0 + w;
        let h = c.s_m[i + 1] - c.s_m[i];
        let g = c.grade[i];
        let beta = 0.5 * (st.beta.at(i) + st.beta.at(i + 1));
        let (alo, ahi) = ranges[w];
        let (blo, bhi) = ranges[w + 1];
        let nb = (bhi - blo + 1) as usize;
        let mut nc = vec![f64::INFINITY; nb];
        let mut np = vec![u32::MAX; nb];
        let fenv_max = force.environment_force(0.0, g).abs() + force.air_coeff() * kin(ahi.max(bhi));
        for (jb_off, (ncb, npb)) in nc.iter_mut().zip(np.iter_mut()).enumerate() {
            let jb = blo + jb_off as i64;
            let kb = kin(jb);
            // loose bracket of admissible predecessors in K, then exact checks
            let ka_min = kb - h * (force.f_t_max_n + fenv_max);
            let ka_max = kb + h * (force.f_b_max_n + fenv_max);
            let ja_min = ((2.0 * ka_min.max(0.0) / m).sqrt() / dv).floor() as i64;
            let ja_max = ((2.0 * ka_max.max(0.0) / m).sqrt() / dv).ceil() as i64;
            let vb = jb as f64 * dv;
            for ja in ja_min.max(alo)..=ja_max.min(ahi) {
                let ca = cost[(ja - alo) as usize];
                if !ca.is_finite() {
                    continue;
                }
                let ka = kin(ja);
                let kbar = 0.5 * (ka + kb);
                let u = (kb - ka) / h - force.environment_force(kbar, g);
                if u > force.max_tractive_force(kbar) || u < -force.f_b_max_n {
                    continue;
                }
                let va = ja as f64 * dv;
                if va + vb <= 0.0 {
                    continue;
                }
                let e = if u >= 0.0 { u } else { -gamma * (-u).min(force.max_regen_force(kbar)) };
                let total = ca + e * h + beta * 2.0 * h / (va + vb);
                if total < *ncb {
                    *ncb = total;
                    *npb = (ja - alo) as u32;
                }
            }
        }
        if nc.iter().all(|x| !x.is_finite()) && infeasible_at.is_none() {
            infeasible_at = Some(c.s_m[i + 1]);
        }
        cost = nc;
        pred.push(np);
    }
    // backtrack from the cheapest end node
    let mut ks = vec![0.0; npts];
    let (mut best, mut bj) = (f64::INFINITY, 0usize);
    for (j, &x) in cost.iter().enumerate() {
        if x < best {
            best = x;
            bj = j;
        }
    }
    if let Some(at) = infeasible_at {
        for w in 0..npts {
            ks[w] = force.kinetic_energy(c.v_lo_mps[i0 + w]);
        }
        return (ks, SectionStatus::Infeasible { at_s_m: at });
    }
    let mut j = bj;
    for w in (0..npts).rev() {
        ks[w] = kin(ranges[w].0 + j as i64);
        if w > 0 {
            j = pred[w][j] as usize;
        }
    }
    (ks, SectionStatus::Solved)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pmp::tests::{check_necessary_conditions, corridor};
    use crate::pmp::{PmpSettings, Status};

    fn compare(c: &Corridor, beta: Beta, regen: bool) -> (PmpSolution, PmpSolution) {
        let f = ForceModel::default();
        let p = pmp::solve(c, &f, &PmpSettings::new(beta.clone(), regen)).unwrap();
        let d = solve(c, &f, &EnergyDpSettings::new(beta, regen)).unwrap();
        (p, d)
    }

    fn assert_agree(p: &PmpSolution, d: &PmpSolution, what: &str) {
        let de = (p.totals.energy_net_j - d.totals.energy_net_j).abs() / d.totals.energy_net_j;
        let dt = (p.totals.trip_time_s - d.totals.trip_time_s).abs() / d.totals.trip_time_s;
        // PMP is the continuous optimum sampled on the grid: its cost cannot beat the DP's
        // optimum on that grid by more than the speed quantisation of the DP
        assert!(p.totals.cost_j >= d.totals.cost_j * (1.0 - 1e-4), "{what}: PMP cost {} below DP {}", p.totals.cost_j, d.totals.cost_j);
        assert!(de < 0.005, "{what}: energy PMP {} vs DP {} ({:.3} %)", p.totals.energy_net_j, d.totals.energy_net_j, 100.0 * de);
        assert!(dt < 0.002, "{what}: time PMP {} vs DP {} ({:.3} %)", p.totals.trip_time_s, d.totals.trip_time_s, 100.0 * dt);
    }

    #[test]
    fn dp_matches_pmp_on_a_flat_section() {
        let f = ForceModel::default();
        let c = corridor(2000.0, 2.0, 14.0, 2.0, 0.6, 0.3, |_| 0.0);
        let (p, d) = compare(&c, Beta::Constant(f.beta_for_speed(14.0)), false);
        assert_eq!(p.status, Status::Solved);
        assert_agree(&p, &d, "flat");
    }

    #[test]
    fn dp_matches_pmp_on_a_downhill_with_and_without_regen() {
        let f = ForceModel::default();
        let c = corridor(3200.0, 2.0, 15.0, 4.0, 0.6, 0.3, |s| if (1200.0..1500.0).contains(&s) { -0.03 } else { 0.0 });
        for regen in [false, true] {
            let (p, d) = compare(&c, Beta::Constant(f.beta_for_speed(15.0)), regen);
            assert_agree(&p, &d, if regen { "downhill regen" } else { "downhill" });
            check_necessary_conditions(&c, &f, &p, regen);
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
