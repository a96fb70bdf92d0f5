//! Stop approaches with regenerative braking: friction on the lower bound (extends 4.3.4–4.3.5).
//!
//! With F_br at its limit F_br,max(K) = −P_br,max √(m/2K) (4.10), the term (γ_r − ψ) ∂F_br/∂K of
//! (4.22) does not vanish, and the thesis's analysis of partial braking (ψ = 0, 4.30–4.31) leaves
//! it out. On an arc of partial braking with regeneration at its limit, ψ = 0 and ψ' = 0 give
//!
//! µ_l − µ_u = γ_r ∂F_br,max/∂K − β √(m/(2K)³) = √m (2K)^(−3/2) (γ_r P_br,max − β),
//!
//! so where γ_r P_br,max > β (every urban speed: β = ρA_f c_d v_s³ is 6 kW at 35 km/h against
//! 70 kW), friction braking can only occur **on the lower bound** (µ_l > 0), not on the upper one
//! as (4.31a) says without the term: slower means a higher regeneration limit P/v, so the friction
//! share is least at K_l. Off the bounds no friction arc exists at all (ψ' > 0 at ψ = 0).
//!
//! The extremals into a stop therefore follow the *regeneration envelope* B(s), integrated
//! backward from K = 0 at the stop with full regeneration (0 < ψ < γ_r) and kept inside the
//! corridor: B = min(K_u, max(K_l, regen⁻¹(B(s + ds)))). Where B lies on K_l the bound falls
//! faster than regeneration can brake (friction, ψ = 0, regen at its limit); where it lies on
//! K_u the bound falls slower (partial regeneration, ψ = γ_r, 4.29a). A trajectory above B
//! would need friction off K_l later, so the optimum stays at or below it, and it reaches B
//! from a coast (ψ crossing γ_r) that leaves an anchor or a bound at its exit point. That exit
//! point is found by linking: every point of the section's trajectory is tried as the start of
//! a coast (kept below K_u) that ends where it meets the trajectory again, and the cheapest
//! such link (4.12) is taken, repeatedly, until none lowers the cost. Ahead of a step of the
//! anchor path (K_s changes with β between the benchmark's subsections, or a bound steps) a
//! link of full power up to the step's plateau (or a coast down to it), held there until the
//! trajectory reaches it, lets the switch leave the old anchor before the step, where ψ of
//! (4.22) under the old β starts to move; without it the builder starts the change at the step
//! and ψ arrives at the new plateau off its label (benchmark corridor: 14 → 6 sections
//! `approximate`). Where full power from before the step cannot reach the new plateau (a climb,
//! or a coast to the next bound first), the run-up is full power from up to 400 m before the
//! step and a coast from beyond it back onto the trajectory. Three more kinds of link place
//! what links from grid points reach only to one interval: an arc integrated *backward* from a
//! corner of K_l or K_u (or of the braking need along K_u: where holding it starts or stops
//! needing braking, or goes from needing friction to regeneration alone — full regeneration
//! passes under a stretch steeper than its limit and meets K_u there, ψ jumping up to γ_r, 4.32;
//! or a point where a free arc touches a smooth K_l from above, slowing down onto it and
//! speeding up after it, ψ jumping down there) until it crosses the trajectory (from the side
//! of the trajectory the corner itself lies on), then forward from the corner (a touch
//! exactly on the corner, the switch onto it inside an interval; where that arc never meets
//! the trajectory, the trajectory's own arc before a switch continued until it meets the arc
//! from the corner — or any free arc leaving K_l where the trajectory rides it, ψ jumping down
//! there (also where the trajectory leaves K_l up to [`MAX_LINK_M`] before a corner whose back
//! arc falls below K_l long before it): above K_sr ψ only rises through γ_r, so braking comes
//! before a coast, not after it —
//! or the arc from the corner riding K_l backward where it would fall below it; such an arc off
//! K_l is also tried where the arc back from the corner does meet the trajectory, from the
//! point where K_l first falls faster than it, and links whose gains lie within [`TIE_J`] of
//! each other are one cost, the braking-first one winning; and, with regeneration, full
//! regeneration from any earlier point of a coast that the trajectory left for full
//! regeneration, meeting the coast back from a corner of K_u: down a hill that full
//! regeneration cannot hold above K_sr, the switch must come where ψ can still fall, early
//! enough to pass under a corner of K_u the late switch touched with ψ above γ_r); the anchor
//! path held from where the trajectory leaves it downward (or from below it,
//! where full power reaches it within the interval), then a coast from any point of it back
//! onto the trajectory, up to [`HOLD_COAST_M`] long (a coast off K_u later than the one a
//! run-up's exits allow); an arc to the anchor K_s (or,
//! with regeneration, to the singular arc K_sr of 4.29b) held there until the trajectory
//! returns to it; with regeneration, K_sr held on from where the trajectory leaves it upward
//! and a coast from any point of the hold back onto it (a coast over a kilometre of descents
//! that arrives at a falling K_u with ψ above γ_r), and, from a ride of K_l below K_sr (the
//! wrong sign of 4.29c), a coast off K_l, full regeneration from any point of it, over K_sr
//! where the descent is too steep for regeneration to hold it and back onto K_sr where it
//! eases, held until the trajectory returns there; and, with regeneration, every arc kept at
//! or below B and following it from where it meets it. The same linking runs without regeneration on every section the builder
//! leaves `approximate`. In the rebuild of ψ and its check, an interval with a switch between
//! two bang arcs inside it, or where an arc meets a bound inside it, carries (4.22) on each part
//! for its fraction ([`split`], [`meet`]), and the last interval into a stop keeps its partial
//! arc (a coast meets K_u's braking curve inside it: ψ = 0, or γ_r, there closes the coast); a
//! partial arc on a bound left inside an interval holds its label up to the exit ([`leave`]),
//! and an interval that a bang arc riding a bound (full power along K_l) leaves keeps that arc,
//! so the switch is placed inside it. A stretch within the touch tolerance (2·10⁻³ of K) of a
//! bound whose closest point is a switch is a touch only if K reaches the bound there or inside
//! an interval next to it. Where the rebuild still does not close, a coast's exit into a
//! braking arc of a bound is shot off the grid on ψ ([`refine_exits`]; the intervals holding
//! the shot exit and meeting keep the shot's arc whatever their mean force; full regeneration into
//! the last metres before a stop meets the stretch of K_u that still needs friction, ψ = 0,
//! before the regenerative limit P/v catches up; where ψ cannot reach 0 on the way — or a coast
//! into full regeneration meets the fall open — the arc that touches K_u where P/v catches up,
//! and rides it by regeneration alone from there, ψ jumping up onto γ_r). An interval of
//! partial regeneration off K_u and K_sr is a switch between a coast and full regeneration
//! ([`relabel`]). Links are taken best
//! first; where that leaves a section open, [`improve`] runs again from the builder's
//! trajectory with `wide` linking: the non-overlapping set of links with the largest total gain
//! per round ([`best_schedule`] over the undominated links of every start point,
//! [`keep_link`]), corner links from anywhere inside the corridor, full power from a corner
//! held on the anchor path ([`Hold::Anchor`]), and coasts up to [`HOLD_COAST_M`] long (in a
//! broad corridor a coast off K_l over a kilometre of descents, where the links of
//! [`MAX_LINK_M`] held the singular arc K_sr of (4.29b) instead, 0.82 % above the DP). A run
//! of bang arcs that starts at a switch between two of them whose bands touch (full power to
//! a coast at ψ = 1) is shot from that switch along the arc before it, like an exit. Where a
//! section stays open, the rebuild's ψ and regimes are kept if they meet the conditions better
//! than what the builder or the links left, so the status reports what is written. The DP of
//! [`crate::energy_dp`] finds the same structure on Urban Delivery: full regeneration down to
//! K_l where v_lo steepens, friction along K_l, full regeneration again into the stop.

use super::{Built, LOWER_TOL, PathClass, Regime, Section, SectionStatus, UpperKind, interval, note};

/// The label ψ of holding K_u on interval w where that needs braking (0 with friction, γ_r by
/// regeneration alone; [`Section::upper_kind`]), `None` where it needs none or is no extremal.
fn braking_label(sec: &Section, w: usize) -> Option<f64> {
    match sec.upper_kind(w) {
        UpperKind::Braking { label } => Some(label),
        _ => None,
    }
}

/// Whether friction belongs on K_l along the whole section: γ_r P_br,max > β everywhere.
pub(super) fn friction_on_lower(sec: &Section) -> bool {
    let lim = sec.force.gamma_r * sec.force.p_rb_max_w;
    (0..sec.n()).all(|w| sec.beta.at(sec.i0 + w) < lim)
}

/// Integrates dK/ds = u(K) + F_env(K) over section interval w (RK4, steps ≤ h_max): forward from
/// K(s_w) = k0, or backward from K(s_{w+1}) = k0.
pub(super) fn integrate(sec: &Section, w: usize, k0: f64, backward: bool, u: impl Fn(f64) -> f64) -> f64 {
    let len = sec.s(w + 1) - sec.s(w);
    integrate_span(sec, w, k0, if backward { -len } else { len }, u)
}

/// Integrates dK/ds = u(K) + F_env(K) over `span` metres (negative: backward) on the grade of
/// section interval w (RK4, steps ≤ h_max), from K = k0.
fn integrate_span(sec: &Section, w: usize, k0: f64, span: f64, u: impl Fn(f64) -> f64) -> f64 {
    if span == 0.0 {
        return k0;
    }
    let nsub = (span.abs() / sec.h_max).ceil().max(1.0) as usize;
    let h = span / nsub as f64;
    let f = |k: f64| arc_rate(sec, w, k, &u);
    let mut k = k0;
    for _ in 0..nsub {
        let a1 = f(k);
        let a2 = f(k + 0.5 * h * a1);
        let a3 = f(k + 0.5 * h * a2);
        let a4 = f(k + h * a3);
        k = (k + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)).max(0.0);
    }
    k
}

/// dK/ds = u(K) + F_env(K) on the grade of section interval w (K held at 1 J or more).
fn arc_rate(sec: &Section, w: usize, k: f64, u: impl Fn(f64) -> f64) -> f64 {
    let kk = k.max(1.0);
    u(kk) + sec.force.environment_force_on(kk, sec.slopes[w])
}

/// The regeneration envelope B on the section's points (module docs).
pub(super) fn envelope(sec: &Section) -> Vec<f64> {
    let n = sec.n();
    let mut b = vec![0.0; n];
    b[n - 1] = sec.path.k_hi[n - 1];
    for w in (0..n - 1).rev() {
        let back = integrate(sec, w, b[w + 1], true, |k| -sec.force.max_regen_force(k));
        b[w] = back.max(sec.path.k_lo[w]).min(sec.path.k_hi[w]);
    }
    b
}

/// Cuts a regenerative section to the regeneration envelope and links free arcs into any
/// section the builder left open or the envelope changed, keeping the result when it is
/// cheaper (module docs); then rebuilds regimes, ψ and the status. Returns whether it changed
/// anything.
pub(super) fn improve(sec: &Section, b: &mut Built, wide: bool) -> bool {
    let n = sec.n();
    if n < 3 {
        return false;
    }
    // (4.12) per interval, with traction beyond F_t,max(K̄) or K below K_l (what the builder
    // leaves on climbs it does not take with a run-up) priced far above any saving
    let below = |w: usize, k: f64| (link_floor(sec, w) - k).max(0.0);
    let cost = |w: usize, ka: f64, kb: f64| {
        let x = interval(sec.c, sec.i0 + w, sec.i0 + w + 1, sec.slopes[w], ka, kb, sec.force, sec.beta, sec.regen);
        let (_, ft_most) = limit_range(|k| sec.force.max_tractive_force(k), ka, kb, x.kbar);
        let excess = (x.ft - ft_most - EXCESS_TOL_N).max(0.0);
        x.cost + EXCESS_PENALTY * (excess * (sec.s(w + 1) - sec.s(w)) + below(w, ka) + below(w + 1, kb))
    };
    let total = |k: &[f64]| (0..n - 1).map(|w| cost(w, k[w], k[w + 1])).sum::<f64>();
    let c0 = total(&b.k);
    let mut t = b.k.clone();
    if sec.regen && friction_on_lower(sec) {
        for (x, e) in t.iter_mut().zip(envelope(sec)) {
            *x = x.min(e);
        }
    }
    // a section the builder closed (every link, feasible) inside the envelope is an extremal
    // and is kept: the linking is for what the builder left open (measured on Urban Delivery
    // without regeneration at β of 40 km/h: linking all sections lowered one solved section's
    // cost by 1.1 kJ, 0.016 %, and made the whole-cycle solve 1.5× slower)
    // (a builder's `solved` that fails the necessary conditions is not kept as it is)
    let clipped = t.iter().zip(&b.k).any(|(a, c)| a != c);
    // (nor one whose K jumps: a step of K_s between subsections the builder took in one interval)
    let trusted = b.status == SectionStatus::Solved && verify(sec, b).is_none() && first_infeasible(sec, &b.k).is_none();
    if trusted && !clipped {
        return false;
    }
    local_links(sec, &mut t, &cost, wide);
    // a link that gains less than MIN_GAIN of the section's cost is within the grid's
    // resolution of the builder's extremal, which is kept with its closed ψ
    let c1 = total(&t);
    // (a section without a closed ψ has none to keep: any gain counts)
    let least = if trusted { MIN_GAIN } else { 1e-9 };
    if c1 >= c0 - least * c0.abs().max(1.0) {
        return false;
    }
    let changed: Vec<usize> = (0..n).filter(|&w| (t[w] - b.k[w]).abs() > 1e-9 * sec.path.k_hi[w].max(1.0)).collect();
    b.k = t;
    b.links += 1;
    if let (Some(&lo), Some(&hi)) = (changed.first(), changed.last()) {
        relabel(sec, b, lo.saturating_sub(1), hi);
        // the builder's status stands for what it built before the first change; after it, the
        // links' ψ decides
        if let SectionStatus::Approximate { at_s_m, .. } | SectionStatus::Infeasible { at_s_m } = b.status {
            if at_s_m >= sec.s(lo.saturating_sub(1)) {
                b.status = SectionStatus::Solved;
            }
        }
        // what the links could not make feasible stays reported (as the builder reports it)
        if let Some(w) = first_infeasible(sec, &b.k) {
            note(b, SectionStatus::Approximate { at_s_m: sec.s(w), residual: -1.0 });
        }
        if let Some((res, w)) = reconstruct_psi(sec, b, lo.saturating_sub(1), hi) {
            note(b, SectionStatus::Approximate { at_s_m: sec.s(w), residual: res });
        }
    }
    true
}

/// ψ rebuilt over the whole section from its final K(s), kept when it closes: regimes from the
/// mean forces ([`relabel`]), labels on partial arcs, (4.22) along runs of bang arcs, jumps
/// only on a bound with the sign of 4.32 ([`reconstruct_psi`]). This closes sections whose
/// K(s) is an extremal but whose ψ bookkeeping in the builder or the links is not — a coast
/// that leaves K_u towards a braking arc, shot for a ψ = 1 anchor; a coast that grazes K_l
/// inside a run; a junction interval labelled by ψ at its end — and gives a solved section
/// regimes that agree with its forces. Sections not feasible are left alone; where the
/// rebuild does not close, the builder's ψ and status stand. Last, a section still `solved`
/// is held to the necessary conditions ([`verify`]) and reported `approximate` where it fails.
pub(super) fn close_psi(sec: &Section, b: &mut Built) {
    let n = sec.n();
    // residual −1: the builder put K on K_l where full power fell below it; that K is feasible
    // when full power there keeps within the tolerances (K_l built by full power)
    let open = match b.status {
        SectionStatus::Solved => true,
        SectionStatus::Approximate { residual, .. } => residual != -1.0 || first_infeasible(sec, &b.k).is_none(),
        SectionStatus::Infeasible { .. } => false,
    };
    if !open {
        return;
    }
    let mut whole = Built { k: b.k.clone(), psi: vec![f64::NAN; n], regime: b.regime.clone(), links: b.links, status: SectionStatus::Solved };
    relabel(sec, &mut whole, 0, n - 1);
    let rec = reconstruct_psi(sec, &mut whole, 0, n - 1);
    if cfg!(test) && std::env::var("PMP_TRACE").is_ok() { eprintln!("close_psi: reconstruction {:?}", rec.map(|(r, w)| (r, sec.s(w)))); }
    // the rebuild's ψ and regimes, open with residual `res` at point w
    let open_rebuild = |res: f64, w: usize| Built { status: SectionStatus::Approximate { at_s_m: sec.s(w), residual: res }, ..whole.clone() };
    if rec.is_none() {
        *b = whole.clone();
    } else if let Some(refined) = refine_best(sec, &whole, |_| true) {
        *b = refined;
    } else if let (Some((res, w)), &SectionStatus::Approximate { residual, .. }) = (rec, &b.status) {
        // (open either way: the rebuild's ψ and regimes are kept where they meet the conditions
        // better than what the builder or the links left — a relabelling over the links'
        // stretch only took an interval where full power meets K_l's plateau for a coast, and
        // reported ψ 0.9 off at the launch where the whole section's rebuild is off by 0.004
        // only, in the last metres before the stop)
        if residual != -1.0 && res.abs() < residual.abs() {
            *b = open_rebuild(res, w);
        }
    }
    if b.status == SectionStatus::Solved {
        // (a K that jumps, or falls below K_l, is no solution whatever its ψ)
        if let Some(w) = first_infeasible(sec, &b.k) {
            b.status = SectionStatus::Approximate { at_s_m: sec.s(w), residual: -1.0 };
        } else if let Some((residual, w)) = verify(sec, b) {
            // a rebuild that closes only within its slack of half an interval (an exit that a
            // link from a grid point put on the grid, ψ' of 0.27 per metre in a crawl) but
            // fails the check: the exits shot off the grid, kept when the check passes
            let refined = rec.is_none().then(|| refine_best(sec, &whole, |r| r.status == SectionStatus::Solved && verify(sec, r).is_none())).flatten();
            match refined {
                Some(r) => *b = r,
                None => {
                    b.status = SectionStatus::Approximate { at_s_m: sec.s(w), residual };
                    // (a builder's `solved` that fails the check is open as much as a link's:
                    // the rebuild's ψ is kept where it meets the conditions better, by its own
                    // account and the check's — a crawl whose builder compared ψ at the grid
                    // point before a meeting inside an interval with the label after it, 0.17
                    // off at the launch, where the whole section's rebuild is 0.003 off at the
                    // stop)
                    if let Some((res, wr)) = rec {
                        let (res, wr) = match verify(sec, &whole) {
                            Some((rv, wv)) if rv.abs() > res.abs() => (rv, wv),
                            _ => (res, wr),
                        };
                        if res.abs() < residual.abs() {
                            *b = open_rebuild(res, wr);
                        }
                    }
                }
            }
        }
    }
}

/// Exit points off the grid, shot on ψ: a run of one bang arc from a partial arc whose label
/// fixes ψ at the exit (off the bounds, or on a bound whose allowed jump would leave the arc's
/// band: leaving partial power on K_u into a coast) to a partial arc on a bound that fixes ψ at
/// the meeting (entering a braking arc of K_u from a coast). Links from grid points place the
/// exit on the grid, and on short arcs near a stop (ψ' ∝ K^(−3/2)) the metre between two grid
/// points moves ψ at the meeting by 0.03–0.1. The exit is moved along the partial arc by up to
/// one interval either way to where the arc, integrated with (4.22), meets the bound with ψ at
/// its label (bisection), K between the exit and the meeting rewritten from the arc and K on
/// the bound from there. A run may also hold two bang arcs whose bands touch (a coast into full
/// regeneration): the shot switches where ψ meets the threshold, and where the meeting is open
/// (ψ may jump up onto K_u there, 4.32) the exit is shot so that the second arc meets the
/// point the grid's arc met instead (an arc that meets the bound before its switch meets it
/// too early; a root more than an interval from that point is a jump between an arc that
/// passes under the bound and one that meets it metres before, no root; where the meeting
/// jumps across the bracket onto the grid's point itself, the end of the bracket that meets
/// there is the root). A single arc into an
/// open meeting (full regeneration onto K_u before a stop) is shot where ψ would leave its
/// band before the meeting, to meet the band's edge there. Where a closed meeting's bracket
/// holds no root but a jump of the meeting point, the exit is shot to the tangent on the way
/// ([`tangent_exit`]). Full regeneration into K_u's straight fall before a stop, where a closed
/// meeting with the stretch that needs friction (ψ = 0) has no root because ψ stays above 0,
/// and a coast into full regeneration that meets that fall open, are shot to the tangent where
/// the regenerative limit P/v catches up with the fall: the last arc that meets K_u before the
/// arcs that pass under it, which rides K_u by regeneration alone from there, ψ jumping up onto
/// γ_r (4.32); meetings inside a step where an arc turns against the bound are found by
/// [`inner_meeting`]. A run may also start at a switch from another bang arc whose band
/// touches its own (full power to a coast, ψ = 1 there): its "exit" is that switch, moved along
/// the arc before it (continued past the grid's switch); the second arc of a two-arc run whose
/// start is open (full power off K_u, where ψ may jump) is shot from its switch so. Returns the
/// section with its ψ rebuilt when that closes
/// it, is feasible and costs no more than 10⁻⁴ of the section above the trajectory it replaces.
fn refine_exits(sec: &Section, b: &Built, tangent_first: bool, used_tangent: &std::cell::Cell<bool>) -> Option<Built> {
    let n = sec.n();
    let total = |k: &[f64]| section_cost(sec, k);
    let c0 = total(&b.k);
    let mut cur = b.clone();
    let mut changed = false;
    // intervals on a friction stretch of K_u after a meeting shot with ψ = 0 there: partial
    // braking, whatever the mean force says (near a stop the regenerative limit P/v rises over
    // the interval through the braking K_u needs, and `relabel` takes it for full regeneration
    // riding the bound)
    let mut friction: Vec<usize> = Vec::new();
    let hold_friction = |t: &mut Built, friction: &[usize]| {
        for &w in friction {
            if t.regime[w] == Regime::FullRegen {
                t.regime[w] = Regime::PartialBraking;
            }
        }
    };
    // the intervals that hold a shot exit or meeting inside them carry the shot's bang arc
    // (the rebuild then splits them at the exit, [`leave`], or the meeting, [`meet`]): by its
    // mean force, `relabel` takes an exit 0.18 m into a metre for partial power, and the
    // rebuild started the coast's ψ at the next grid point, 0.008 off at its meeting
    // (and the interval of a switch between two bang arcs carries the first, also where its
    // mean force is the second's: a coast that switches to full regeneration 0.01 m into a
    // metre, which the rebuild then split there instead of starting the second arc at the
    // grid point with ψ 0.002 above its band)
    let mut arcs: Vec<(usize, Regime)> = Vec::new();
    let mut switches: Vec<(usize, Regime, Regime)> = Vec::new();
    let hold_arcs = |t: &mut Built, arcs: &[(usize, Regime)], switches: &[(usize, Regime, Regime)]| {
        for &(w, r) in arcs {
            if psi_label(sec, t.regime[w]).is_some() {
                t.regime[w] = r;
            }
        }
        for &(w, r, r2) in switches {
            if t.regime[w] == r2 && w + 1 < n && t.regime[w + 1] == r2 {
                t.regime[w] = r;
            }
        }
    };
    let mut a = 1;
    while a + 2 < n {
        let r = cur.regime[a];
        // (or a run that starts at a switch from another bang arc whose band touches its own:
        // ψ at the threshold there, the switch shot along the arc before — full power off K_u
        // into a coast that meets K_u's braking arc, the grid's switch 0.9 m early for ψ)
        let th0 = band_threshold(sec, cur.regime[a - 1], r);
        let before = th0.is_finite().then_some(cur.regime[a - 1]);
        let (Some(l0), true) = (psi_label(sec, cur.regime[a - 1]).or(before.map(|_| th0)), is_bang(r)) else {
            a += 1;
            continue;
        };
        let mut e = a;
        while e < n - 1 && cur.regime[e] == r {
            e += 1;
        }
        // a second bang arc after a switch at the threshold between the two bands (a coast
        // into full regeneration before K_u): the shot switches where ψ crosses it, off the
        // grid, and the rebuild then splits that interval ([`split`])
        let sw = e;
        let (mut r2, mut th) = (r, f64::NAN);
        if e < n - 1 {
            let rb = cur.regime[e];
            th = band_threshold(sec, r, rb);
            if th.is_finite() {
                r2 = rb;
                while e < n - 1 && cur.regime[e] == rb {
                    e += 1;
                }
            }
        }
        let two = r2 != r;
        // (+1: ψ rises through the threshold into the second band)
        let dir = if two && th == psi_band(sec, r).1 { 1.0 } else { -1.0 };
        let next = a;
        a = e.max(a + 1);
        let Some(l1) = (e < n - 1).then(|| psi_label(sec, cur.regime[e])).flatten() else { continue };
        // the ends must be closed: ψ = l0 after the exit, ψ = l1 at the meeting (4.32 allows no
        // jump into the arc's band there); a run of two arcs may meet the bound open, its
        // switch then fixed by ψ and its exit by the meeting
        let (lo_b, hi_b) = psi_band(sec, r2);
        let side_a = if before.is_some() { 0.0 } else { bound_side(sec, cur.k[next], next) };
        let side_e = bound_side(sec, cur.k[e], e);
        if cfg!(test) && std::env::var("PMP_TRACE").is_ok() {
            eprintln!("refine_exits: candidate {:?}{} {}..{} sides {side_a} {side_e} labels {l0} {l1}", r, if two { format!(" → {r2:?} at ψ {th}") } else { String::new() }, sec.s(next), sec.s(e));
        }
        let closed_in = |(lo_b, hi_b): (f64, f64), l: f64, up: f64| up == 0.0 || (up > 0.0 && hi_b <= l + 1e-12) || (up < 0.0 && lo_b >= l - 1e-12);
        let closed = |l: f64, up: f64| closed_in((lo_b, hi_b), l, up);
        // the label of K_u where the arc meets it: a run labelled up to a partial arc of
        // regeneration may meet K_u a few metres before it, on a stretch that needs friction
        // (ψ = 0, closed for full regeneration: the last metres into a stop, where the
        // regenerative limit P/v catches up with K_u's deceleration)
        let upper_label = |w: usize| braking_label(sec, w.min(n - 2));
        // (ridden: an arc that meets K_u at the corner where such a stretch ends meets the
        // partial arc after it)
        // (ridden as the builder writes it: a full regeneration that passes 32 J under K_u at
        // the last point of such a stretch meets K_u where regeneration alone can follow it,
        // the meeting open)
        let meets_friction = side_e > 0.0 && (e.saturating_sub(3)..e).any(|w| tight(cur.k[w], sec.path.k_hi[w]) && tight(cur.k[w + 1], sec.path.k_hi[w + 1]) && upper_label(w) == Some(lo_b));
        let meeting_closed = closed(l1, -side_e) || meets_friction;
        // a single arc into an open meeting (ψ may jump onto the label there, 4.32) is shot
        // only where ψ leaves the arc's band before it: full regeneration off K_u into the
        // last metres before a stop, ψ' ∝ K^(−3/2) carrying it below 0 before the arc meets
        // K_u's fall; the exit is moved so that ψ meets the band's edge there
        let (edge, up_e) = if side_e > 0.0 { (lo_b, -1.0) } else { (hi_b, 1.0) };
        let to_edge = !meeting_closed && !two;
        if side_e == 0.0 || !closed_in(psi_band(sec, r), l0, side_a) || (to_edge && !edge.is_finite()) {
            // (a run of two arcs whose start is open — full power off K_u, where ψ may jump —
            // still has its second arc, from the switch)
            if two && !closed_in(psi_band(sec, r), l0, side_a) {
                a = sw;
            }
            continue;
        }
        // (the label of the meeting's interval only where the trajectory rides such a stretch:
        // an arc that meets K_u inside an interval whose mean needs a little friction, before
        // a partial arc of regeneration, meets that arc)
        let l_meet = |w: usize| if to_edge { edge } else if side_e > 0.0 && meets_friction { upper_label(w).filter(|&l| closed(l, -side_e)).unwrap_or(l1) } else { l1 };
        let bound_e = |w: usize, f: f64| if side_e > 0.0 { sec.k_hi_at(w, f) } else { sec.k_lo_at(w, f) };
        // (K where the arc before leaves: on its bound, held level off the bounds, or along the
        // bang arc before a switch)
        let anchor = |w: usize, f: f64| match (before, side_a) {
            (Some(rp), _) => {
                // (past the grid's switch, the arc before continued from it)
                let arc = |v: usize, k: f64, f: f64| integrate_span(sec, v, k, f * (sec.s(v + 1) - sec.s(v)), |y| bang_control(sec, rp, y));
                let k = if w <= next { cur.k[w] } else { (next..w).fold(cur.k[next], |k, v| arc(v, k, 1.0)) };
                arc(w, k, f)
            }
            (_, x) if x > 0.0 => sec.k_hi_at(w, f),
            (_, x) if x < 0.0 => sec.k_lo_at(w, f),
            _ => cur.k[next],
        };
        // the arc from exit x (grid offset + fraction): K at the grid points it passes, and the
        // meeting (offset + fraction, ψ there; and the interval of the switch, None for one
        // arc), or why it meets no bound ([`Miss`])
        let shot_at = |x: f64| -> Result<Shot, Miss> {
            let (mut w, mut f) = (x.floor() as usize, x - x.floor());
            let (mut k, mut p) = (anchor(w, f), l0);
            let mut pts = Vec::new();
            let (mut ra, mut switched) = (r, None);
            while w + 1 < n && w <= e + 2 {
                let len = sec.s(w + 1) - sec.s(w);
                let rem = (1.0 - f) * len;
                let nsub = (rem / sec.h_max).ceil().max(1.0) as usize;
                let h = rem / nsub as f64;
                for j in 0..nsub {
                    let r_step = ra;
                    let mut kn = integrate_span(sec, w, k, h, |y| bang_control(sec, ra, y));
                    let mut pn = p + adjoint_step(sec, w, 0.5 * (k + kn), ra, p, h);
                    // (the switch inside this step: its fraction and K there)
                    let mut sw_step: Option<(f64, f64)> = None;
                    if ra != r2 && (pn - th) * dir > 0.0 {
                        // the switch inside this step, where ψ meets the threshold
                        let t = ((th - p) / (pn - p)).clamp(0.0, 1.0);
                        let km = integrate_span(sec, w, k, t * h, |y| bang_control(sec, r, y));
                        kn = integrate_span(sec, w, km, (1.0 - t) * h, |y| bang_control(sec, r2, y));
                        pn = th + adjoint_step(sec, w, 0.5 * (km + kn), r2, th, (1.0 - t) * h);
                        (ra, switched) = (r2, Some(w));
                        sw_step = Some((t, km));
                    }
                    let fa = f + (1.0 - f) * j as f64 / nsub as f64;
                    let fb = f + (1.0 - f) * (j + 1) as f64 / nsub as f64;
                    let (ga, gb) = ((k - bound_e(w, fa)) * side_e, (kn - bound_e(w, fb)) * side_e);
                    // K and ψ a fraction t into the step (on the arc after the switch past it)
                    let along = |t: f64| match sw_step {
                        Some((ts, km)) if t > ts => {
                            let kk = integrate_span(sec, w, km, (t - ts) * h, |y| bang_control(sec, r2, y));
                            (kk, th + adjoint_step(sec, w, 0.5 * (km + kk), r2, th, (t - ts) * h))
                        }
                        _ => {
                            let kk = integrate_span(sec, w, k, t * h, |y| bang_control(sec, r_step, y));
                            (kk, p + adjoint_step(sec, w, 0.5 * (k + kk), r_step, p, t * h))
                        }
                    };
                    let gap = |t: f64| (along(t).0 - bound_e(w, fa + (fb - fa) * t)) * side_e;
                    // (or inside the step, where the arc turns against the bound between two
                    // points that lie off it: full regeneration, concave in s, against the
                    // straight fall of K_u into a stop — the arc that meets it last before it
                    // passes under is tangent to it where the regenerative limit P/v catches
                    // up with that fall, inside a metre that needs friction by its mean)
                    let crossing = if gb < 0.0 && ga < 0.0 {
                        let slope = (bound_e(w, 1.0) - bound_e(w, 0.0)) / len;
                        let rate = |y: f64, rr: Regime| arc_rate(sec, w, y, |x| bang_control(sec, rr, x));
                        let rising = (rate(k, r_step) - slope) * side_e > 0.0 && (rate(kn, ra) - slope) * side_e < 0.0;
                        rising.then(|| inner_meeting(&gap)).flatten()
                    } else {
                        None
                    };
                    if gb >= 0.0 || crossing.is_some() {
                        // (a run of two arcs meets on its second)
                        if ra != r2 {
                            return Err(Miss::Early);
                        }
                        return Ok(match crossing {
                            Some(t) => (pts, w as f64 + fa + (fb - fa) * t, along(t).1 - l_meet(w), switched),
                            None => {
                                let t = if ga < 0.0 { ga / (ga - gb) } else { 0.0 };
                                (pts, w as f64 + fa + (fb - fa) * t, p + (pn - p) * t - l_meet(w), switched)
                            }
                        });
                    }
                    if kn < sec.path.k_lo[w.min(n - 1)].min(sec.path.k_lo[(w + 1).min(n - 1)]) * (1.0 - 1e-6) - 1.0 || kn > sec.path.k_hi[w].max(sec.path.k_hi[(w + 1).min(n - 1)]) * (1.0 + 1e-6) + 1.0 {
                        return Err(Miss::Late);
                    }
                    (k, p) = (kn, pn);
                }
                w += 1;
                f = 0.0;
                pts.push((w, k));
            }
            Err(Miss::Late)
        };
        let shoot = |x: f64| shot_at(x).ok();
        // the residual of the shooting: ψ against the label at a closed meeting; at an open one
        // (two arcs, ψ free there by 4.32) where the meeting lies against the start of the
        // partial arc, the corner of the bound that the grid's arc met: an arc that no longer
        // meets the bound within the run meets it too late
        // (an arc that meets the bound on its first part, before the switch, meets it too early)
        let res = |x: f64| match shot_at(x) {
            Ok((_, _, r, _)) if meeting_closed || to_edge => Some(r),
            Ok((_, m, _, _)) => Some(m - e as f64),
            Err(_) if meeting_closed || to_edge => None,
            Err(Miss::Early) => Some(f64::NEG_INFINITY),
            Err(Miss::Late) => Some(f64::INFINITY),
        };
        // a bracket next to the grid exit, the nearer side first
        let grid = next as f64;
        let lo_x = (grid - 1.0).max(1.0);
        let hi_x = (grid + 1.0).min((e - 1) as f64);
        if cfg!(test) && std::env::var("PMP_TRACE").is_ok() {
            eprintln!("refine_exits: arc {:?} {}..{} grid exit res {:?}, at {} {:?}, at {} {:?}", r, sec.s(next), sec.s(e), res(grid), lo_x, res(lo_x), hi_x, res(hi_x));
        }
        let Some(r0) = res(grid) else { continue };
        if to_edge && r0 * up_e <= 0.5 * PSI_TOL {
            continue;
        }
        let mut bracket = None;
        for &(u, v) in &[(lo_x, grid), (grid, hi_x)] {
            if v <= u {
                continue;
            }
            let (ru, rv) = if u == grid { (Some(r0), res(v)) } else { (res(u), Some(r0)) };
            if let (Some(ru), Some(rv)) = (ru, rv) {
                if ru * rv <= 0.0 {
                    bracket = Some((u, v, ru));
                    break;
                }
            }
        }
        // (a closed meeting's bracket may hold no root but the exit where the arc starts to
        // meet the bound earlier, ψ there far from its label: a tangent, [`tangent_exit`])
        // (an open meeting's: within an interval of the corner, not where an arc that passes
        // under the bound turns into one that meets it metres before the corner)
        let root = |x: f64| res(x).is_some_and(|r| r.abs() <= if meeting_closed || to_edge { PSI_TOL } else { 1.0 });
        let fallback = || if !two && !to_edge { tangent_exit(&shoot, grid, lo_x, hi_x, e, side_e) } else { None };
        // (full regeneration into the fall of K_u before a stop, where the regenerative limit
        // P/v catches up with that fall: the arc that meets K_u last before the arcs that pass
        // under it to the stop touches it there and rides it by regeneration alone, ψ jumping
        // up onto γ_r, 4.32. It is the extremal where a closed meeting with the stretch before
        // — friction, ψ = 0 — has no root because ψ stays above 0 up to that arc, and where
        // a run of a coast into full regeneration meets K_u open: arriving earlier meets the
        // stretch that still needs friction. The exit is bisected between an arc that meets
        // K_u before the stop — or on its first arc — and one that passes under)
        let tangent_case = sec.regen && r2 == Regime::FullRegen && side_e > 0.0 && !to_edge && if two { !meeting_closed } else { meeting_closed && l1 == 0.0 };
        let stop = (n - 1) as f64 - 1e-6;
        let high = |x: f64| match shot_at(x) {
            Ok(s) => Some(s.1 < stop),
            Err(Miss::Early) => Some(true),
            Err(Miss::Late) => Some(false),
        };
        // (once per run: the fallbacks below ask again where the first try found none)
        let tangent_memo: std::cell::OnceCell<Option<(f64, Shot)>> = std::cell::OnceCell::new();
        let regen_tangent_once = || -> Option<(f64, Shot)> {
            if !tangent_case {
                return None;
            }
            let sides = [lo_x, grid, hi_x].map(|y| (y, high(y)));
            let hi_at = sides.iter().find(|x| x.1 == Some(true))?.0;
            let lo_at = sides.iter().find(|x| x.1 == Some(false))?.0;
            let u = bisect_sides(hi_at, lo_at, high)?;
            let s = shoot(u)?;
            let wm = s.1.floor() as usize;
            let psi = s.2 + l_meet(wm);
            let regen_after = wm + 2 >= n || upper_label(wm + 1).is_some_and(|l| l > 0.0);
            if cfg!(test) && std::env::var("PMP_TRACE").is_ok() {
                eprintln!("refine_exits: regen tangent exit {u:.6} meets {:.4} psi {psi:.5} regen after {regen_after}", s.1);
            }
            (psi > -PSI_TOL && psi <= sec.force.gamma_r && regen_after).then_some((u, s))
        };
        let regen_tangent = || tangent_memo.get_or_init(regen_tangent_once).clone();
        let first_tangent = if two && tangent_first { regen_tangent() } else { None };
        if first_tangent.is_some() {
            used_tangent.set(true);
        }
        let shot = if first_tangent.is_some() { first_tangent } else { match bracket {
            Some((mut u, mut v, ru)) => {
                for _ in 0..40 {
                    let m = 0.5 * (u + v);
                    match res(m) {
                        Some(rm) if rm * ru > 0.0 => u = m,
                        Some(_) => v = m,
                        None => break,
                    }
                }
                // (an open meeting's root lies between an arc that meets and one that does not:
                // the end of the bracket that meets)
                // (or the end that meets where the grid's arc met, where both ends meet: a
                // meeting that jumps across the bracket from two points late onto that point —
                // near a stop, where K_u falls almost as fast as full regeneration brakes)
                match [0.5 * (u + v), u, v].into_iter().find(|&x| shoot(x).is_some()) {
                    Some(x) if root(x) => shoot(x).map(|s| (x, s)),
                    _ => [u, v].into_iter().find(|&x| root(x)).and_then(|x| shoot(x).map(|s| (x, s))).or_else(regen_tangent).or_else(fallback),
                }
            }
            None => regen_tangent().or_else(fallback),
        } };
        let Some((x, (pts, meet, _, switched))) = shot else { continue };
        let mut t = cur.k.clone();
        let first = x.floor() as usize;
        // K on the partial arc up to the exit, on the arc to the meeting, on the bound after it
        for w in next.min(first + 1)..=first {
            t[w] = anchor(w, 0.0);
        }
        for &(w, k) in &pts {
            t[w] = k;
        }
        for w in (meet.ceil() as usize).max(first + 1)..=e.max(meet.ceil() as usize).min(n - 1) {
            t[w] = bound_e(w, 0.0);
        }
        let mut trial = Built { k: t, psi: vec![f64::NAN; n], regime: cur.regime.clone(), links: cur.links, status: SectionStatus::Solved };
        let wm = meet.floor() as usize;
        if side_e > 0.0 && upper_label(wm) == Some(0.0) && lo_b == 0.0 {
            friction.extend((wm + 1..e).filter(|&w| upper_label(w) == Some(0.0) && bound_side(sec, trial.k[w], w) > 0.0 && bound_side(sec, trial.k[w + 1], w + 1) > 0.0));
        }
        if x.fract() > 0.0 {
            arcs.push((first, before.unwrap_or(r)));
        }
        if meet.fract() > 0.0 && wm > first {
            arcs.push((wm, r2));
        }
        if let Some(ws) = switched {
            arcs.push((ws, r));
            if ws != wm {
                switches.push((ws, r, r2));
            }
        }
        relabel(sec, &mut trial, 0, n - 1);
        hold_friction(&mut trial, &friction);
        hold_arcs(&mut trial, &arcs, &switches);
        if cfg!(test) && std::env::var("PMP_TRACE3").is_ok() {
            eprintln!("refine_exits: shot exit {:.4} m meet {:.4} m", sec.s(first) + (x - first as f64) * (sec.s(first + 1) - sec.s(first)), sec.s(meet.floor() as usize) + meet.fract());
            for w in first.saturating_sub(2)..(first + 3).min(n - 1) {
                eprintln!("   s {} k {:.1} hi {:.1} {:?} {:?}", sec.s(w), trial.k[w], sec.path.k_hi[w], trial.regime[w], inside(sec, &trial.k, &trial.regime, w));
            }
        }
        cur = trial;
        changed = true;
    }
    if !changed {
        return None;
    }
    let mut out = cur;
    out.psi = vec![f64::NAN; n];
    relabel(sec, &mut out, 0, n - 1);
    hold_friction(&mut out, &friction);
    hold_arcs(&mut out, &arcs, &switches);
    let rec = reconstruct_psi(sec, &mut out, 0, n - 1);
    let closes = rec.is_none();
    let feasible = first_infeasible(sec, &out.k).is_none();
    if cfg!(test) && std::env::var("PMP_TRACE").is_ok() {
        eprintln!("refine_exits: result {:?} feasible {feasible} cost {:+.1} J", rec.map(|(r, w)| (r, sec.s(w))), total(&out.k) - c0);
        if let Some((_, w0)) = rec {
            for w in w0.saturating_sub(10)..(w0 + 3).min(n) {
                eprintln!("   s {} k {:.1} hi {:.1} psi {:.4} {:?}", sec.s(w), out.k[w], sec.path.k_hi[w], out.psi[w], out.regime[w]);
            }
        }
    }
    (closes && feasible && total(&out.k) <= c0 + 1e-4 * c0.abs()).then(|| {
        out.links += 1;
        out
    })
}

/// Where an arc crosses a bound inside a step although both its ends lie off it: `gap(t)`, the
/// arc's distance past the bound a fraction t into the step, rises at the start and falls at
/// the end (the arc turns against a straight bound); its largest value (ternary search) is on
/// or past the bound, and the crossing is the first point where it is (bisection). Returns
/// that fraction of the step.
fn inner_meeting(gap: &dyn Fn(f64) -> f64) -> Option<f64> {
    let (mut a, mut b) = (0.0, 1.0);
    for _ in 0..40 {
        let (m1, m2) = (a + (b - a) / 3.0, b - (b - a) / 3.0);
        if gap(m1) < gap(m2) { a = m1 } else { b = m2 }
    }
    let top = 0.5 * (a + b);
    if gap(top) < 0.0 {
        return None;
    }
    Some(top * bisect(|t| gap(t * top) < 0.0))
}

/// [`refine_exits`] with the runs of a coast into full regeneration that meet K_u's fall
/// open shot to the tangent where P/v catches up with the fall, and with them shot to the
/// point the grid's arc met; of the results that `accept`, the one that costs less (4.12).
/// The tangent is the extremal below the grid's resolution, but the grid's metre after the
/// meeting point may already be one that regeneration alone can hold, and meeting it there
/// can cost less on the grid: a 24 m crawl at v_s = 77.4 km/h closes both ways, the tangent
/// 110 J (1.6·10⁻⁴) dearer.
fn refine_best(sec: &Section, b: &Built, accept: impl Fn(&Built) -> bool) -> Option<Built> {
    let used = std::cell::Cell::new(false);
    let tangent = refine_exits(sec, b, true, &used).filter(|r| accept(r));
    if !used.get() {
        return tangent;
    }
    let grid = refine_exits(sec, b, false, &used).filter(|r| accept(r));
    match (tangent, grid) {
        (Some(t), Some(g)) => Some(if section_cost(sec, &g.k) < section_cost(sec, &t.k) { g } else { t }),
        (t, g) => t.or(g),
    }
}

/// The cost (4.12) of a section's trajectory K, summed over its intervals.
fn section_cost(sec: &Section, k: &[f64]) -> f64 {
    (0..sec.n() - 1).map(|w| interval(sec.c, sec.i0 + w, sec.i0 + w + 1, sec.slopes[w], k[w], k[w + 1], sec.force, sec.beta, sec.regen).cost).sum()
}

/// An arc shot by [`refine_exits`]: K at the grid points it passes, the meeting with the bound
/// (grid offset + fraction), ψ there against its label, and the interval of a switch between
/// two bang arcs.
type Shot = (Vec<(usize, f64)>, f64, f64, Option<usize>);

/// Why a shot arc meets no bound where it should: on its first arc, before the switch
/// (`Early`), or not before it leaves the corridor on the other side or the run ends (`Late`).
#[derive(Clone, Copy, Debug)]
enum Miss {
    Early,
    Late,
}

/// The exit of a coast shot to where it touches the bound it meets later (a tangent on the
/// way): no exit next to the grid's closes the meeting, and the arc from one interval over
/// meets the bound much earlier, so the arc that closes turns against the bound on the way and
/// ψ jumps there (4.32), the jump fixed by the meeting. The exit is bisected between the arc
/// that still meets where the grid's arc met and the one that meets earlier; its arc touches
/// the bound within the bisection's width. Kept only where the jump the meeting needs has the
/// sign the bound allows (up on K_u, down on K_l: ψ at the meeting short of its label on the
/// side of the bound), which the rebuild then checks ([`reconstruct_psi`] cuts such a touch).
fn tangent_exit(shoot: &dyn Fn(f64) -> Option<Shot>, grid: f64, lo_x: f64, hi_x: f64, e: usize, side: f64) -> Option<(f64, Shot)> {
    // where the arc from exit x meets the bound: where the grid's arc met it (late), metres
    // earlier (early), or neither
    let meets = |x: f64| shoot(x).and_then(|(_, m, _, _)| if m > e as f64 - 1.5 { Some(true) } else if m < e as f64 - 3.0 { Some(false) } else { None });
    if meets(grid) != Some(true) {
        return None;
    }
    let far = [hi_x, lo_x].into_iter().find(|&y| y != grid && meets(y) == Some(false))?;
    let u = bisect_sides(grid, far, meets)?;
    let s = shoot(u)?;
    (s.2 * side < 0.0).then_some((u, s))
}

/// The boundary between the points where `side` is true (at `u`) and false (at `v`), by 50
/// halvings: the last point found on the true side; `None` where `side` has no answer on the way.
fn bisect_sides(mut u: f64, mut v: f64, side: impl Fn(f64) -> Option<bool>) -> Option<f64> {
    for _ in 0..50 {
        let m = 0.5 * (u + v);
        match side(m) {
            Some(true) => u = m,
            Some(false) => v = m,
            None => return None,
        }
    }
    Some(u)
}

/// Tolerance on ψ of the reconstruction: bands, switch thresholds and closed ends (the band
/// tolerance of the necessary-condition check in the tests).
const PSI_TOL: f64 = 2e-3;

/// dψ/ds of (4.22) off the constraints on interval w at K̄ in the bang regime `r`.
fn psi_rate(sec: &Section, w: usize, kbar: f64, r: Regime, psi: f64) -> f64 {
    let gamma = if sec.regen { sec.force.gamma_r } else { 0.0 };
    let rep = match r {
        Regime::FullPower => 2.0,
        Regime::Coasting => 0.5 * (1.0 + gamma),
        Regime::FullRegen => 0.5 * gamma,
        _ => -1.0,
    };
    let (_, [_, _, _, dft, dfbr, dfbl]) = super::control_for_psi(sec.force, sec.regen, rep, kbar);
    let i = sec.i0 + w;
    let beta = 0.5 * (sec.beta.at(i) + sec.beta.at(i + 1));
    super::adjoint_rate(sec.force, sec.regen, beta, kbar, psi, [dft, dfbr, dfbl])
}

/// How near a bound K counts as on it for the rebuild of ψ (relative): a touch, a ridden
/// stretch ([`bound_side`]).
pub(super) const TOUCH_TOL: f64 = 2e-3;

/// Which bound K is on at point w (within [`TOUCH_TOL`] of it): +1 upper (ψ may jump up there,
/// 4.32), −1 lower (ψ may jump down), 0 off the bounds.
fn bound_side(sec: &Section, k: f64, w: usize) -> f64 {
    let near = |a: f64, c: f64| (a - c).abs() <= TOUCH_TOL * c.max(1.0);
    if near(k, sec.path.k_hi[w]) {
        1.0
    } else if near(k, sec.path.k_lo[w]) {
        -1.0
    } else {
        0.0
    }
}

/// The lowest K a link may take at point w: K_l within 10⁻⁶ (and 1 J).
fn link_floor(sec: &Section, w: usize) -> f64 {
    sec.path.k_lo[w] * (1.0 - 1e-6) - 1.0
}

/// ψ on a partial arc (4.3.2): 1 for partial power, γ_r for partial regeneration, 0 for
/// partial braking; `None` on a bang arc.
fn psi_label(sec: &Section, r: Regime) -> Option<f64> {
    match r {
        Regime::PartialPower => Some(1.0),
        Regime::PartialRegen => Some(if sec.regen { sec.force.gamma_r } else { 0.0 }),
        Regime::PartialBraking => Some(0.0),
        _ => None,
    }
}

/// The band of ψ in which the bang regime `r` maximises H (4.3.2).
fn psi_band(sec: &Section, r: Regime) -> (f64, f64) {
    let gamma = if sec.regen { sec.force.gamma_r } else { 0.0 };
    match r {
        Regime::FullPower => (1.0, f64::INFINITY),
        Regime::Coasting => (gamma, 1.0),
        Regime::FullRegen => (0.0, gamma),
        _ => (f64::NEG_INFINITY, 0.0),
    }
}

/// The switch threshold of ψ between two different bang regimes whose bands touch (1 between
/// full power and coasting, γ_r between coasting and full regeneration), NaN otherwise.
fn band_threshold(sec: &Section, ra: Regime, rb: Regime) -> f64 {
    if ra == rb || !is_bang(ra) || !is_bang(rb) {
        return f64::NAN;
    }
    let ((la, ha), (lb, hb)) = (psi_band(sec, ra), psi_band(sec, rb));
    if (hb - la).abs() < 1e-12 { la } else if (ha - lb).abs() < 1e-12 { ha } else { f64::NAN }
}

/// How far ψ = p lies outside the band of the bang regime `r` (0 inside it).
fn outside_band(sec: &Section, r: Regime, p: f64) -> f64 {
    let (lo, hi) = psi_band(sec, r);
    (p - hi).max(lo - p).max(0.0)
}

/// The change of ψ by (4.22) over a step h (negative: backward) on interval w at K̄ in the bang
/// regime `r` from ψ = p (Heun).
fn adjoint_step(sec: &Section, w: usize, kbar: f64, r: Regime, p: f64, h: f64) -> f64 {
    let k1 = psi_rate(sec, w, kbar, r, p);
    0.5 * h * (k1 + psi_rate(sec, w, kbar, r, p + h * k1))
}

/// The control of the bang regime `r` at K (full power, coasting, full regeneration, full
/// braking), N.
fn bang_control(sec: &Section, r: Regime, k: f64) -> f64 {
    match r {
        Regime::FullPower => sec.force.max_tractive_force(k),
        Regime::FullRegen => -sec.force.max_regen_force(k),
        Regime::FullBraking => -sec.force.f_b_max_n,
        _ => 0.0,
    }
}

/// Whether `r` is a bang regime (full power, coasting, full regeneration, full braking): no
/// label of ψ ([`psi_label`]), a band instead.
fn is_bang(r: Regime) -> bool {
    matches!(r, Regime::FullPower | Regime::Coasting | Regime::FullRegen | Regime::FullBraking)
}

/// The point in (0, 1) where `below` turns false (bisection, 40 halvings).
fn bisect(below: impl Fn(f64) -> bool) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if below(mid) { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

/// What happens inside a grid interval, for the step of (4.22) over it.
#[derive(Clone, Copy, Debug)]
enum Inside {
    /// One regime all along.
    Whole,
    /// A switch from the arc before to the arc after, a fraction θ into the interval, at K.
    Switch { before: Regime, after: Regime, th: f64, k: f64 },
    /// The interval's bang arc meets a bound a fraction θ into it and rides it from there.
    Meet { th: f64 },
    /// A partial arc on a bound goes on a fraction θ into the interval and the interval's bang
    /// arc leaves the bound there (the exit from K_u inside an interval, found by the
    /// builder's shooting on the exit point).
    Leave { th: f64 },
}

/// What happens inside interval w ([`split`], [`meet`]).
fn inside(sec: &Section, k: &[f64], regime: &[Regime], w: usize) -> Inside {
    match split(sec, k, regime, w) {
        Some((before, after, th, km)) => Inside::Switch { before, after, th, k: km },
        None => match meet(sec, k, regime, w) {
            Some(th) => Inside::Meet { th },
            None => leave(sec, k, regime, w).map_or(Inside::Whole, |th| Inside::Leave { th }),
        },
    }
}

/// Whether K = `a` lies on a bound at `c` as the builder writes it (within 10⁻⁶ of it).
fn tight(a: f64, c: f64) -> bool {
    (a - c).abs() <= 1e-6 * c.max(1.0)
}

/// Where a partial arc on a bound is left inside interval w: K(s_w) lies on its bound (as the
/// builder writes it, within 10⁻⁶), the interval carries a bang regime and K(s_{w+1}) lies off
/// the bound, above where that arc takes K(s_w) over the whole interval (for K_u; below, for
/// K_l). Returns the fraction θ of the interval still on the
/// bound (bisection: the arc from the bound at θ against K(s_{w+1})).
fn leave(sec: &Section, k: &[f64], regime: &[Regime], w: usize) -> Option<f64> {
    let n = sec.n();
    // (the partial arc may be a point of the grid only: a bang arc that meets the bound inside
    // the interval before, a crawl's full power onto K_u and a coast off it half a metre on)
    if w == 0 || w + 2 >= n || !is_bang(regime[w]) {
        return None;
    }
    let (bound, side) = if tight(k[w], sec.path.k_hi[w]) {
        (&sec.path.k_hi, 1.0)
    } else if tight(k[w], sec.path.k_lo[w]) {
        (&sec.path.k_lo, -1.0)
    } else {
        return None;
    };
    if tight(k[w + 1], bound[w + 1]) {
        return None;
    }
    let len = sec.s(w + 1) - sec.s(w);
    // > 0 while the bang arc started at θ ends short of K(s_{w+1}) (below it, for K_u)
    let short = |th: f64| {
        let kb = bound[w] + th * (bound[w + 1] - bound[w]);
        (k[w + 1] - integrate_span(sec, w, kb, (1.0 - th) * len, |x| bang_control(sec, regime[w], x))) * side
    };
    if short(0.0) <= 0.0 || short(1.0) > 0.0 {
        return None;
    }
    Some(bisect(|th| short(th) > 0.0))
}

/// A switch inside interval w: the interval carries the bang regime of the arc before it, the
/// next one another bang regime, and K(s_{w+1}) lies strictly between where the two arcs take
/// K(s_w) over the whole interval. Returns (arc before, arc after, θ, K at the switch) with θ the
/// fraction of the interval on the arc before (bisection on K(s_{w+1})).
fn split(sec: &Section, k: &[f64], regime: &[Regime], w: usize) -> Option<(Regime, Regime, f64, f64)> {
    let n = sec.n();
    if w + 2 >= n || !is_bang(regime[w]) || !is_bang(regime[w + 1]) || regime[w] == regime[w + 1] {
        return None;
    }
    split_arcs(sec, k, w, regime[w], regime[w + 1]).map(|(th, km)| (regime[w], regime[w + 1], th, km))
}

/// A switch from bang arc `ra` to bang arc `rb` inside interval w: K(s_{w+1}) strictly between
/// where the two arcs take K(s_w) over the whole interval. Returns (θ, K at the switch).
fn split_arcs(sec: &Section, k: &[f64], w: usize, ra: Regime, rb: Regime) -> Option<(f64, f64)> {
    let len = sec.s(w + 1) - sec.s(w);
    let at = |th: f64| {
        let km = integrate_span(sec, w, k[w], th * len, |x| bang_control(sec, ra, x));
        (integrate_span(sec, w, km, (1.0 - th) * len, |x| bang_control(sec, rb, x)), km)
    };
    let (k0, k1, target) = (at(0.0).0, at(1.0).0, k[w + 1]);
    let tol = 1e-9 * target.max(1.0) + 1e-6;
    if (target - k0) * (target - k1) >= 0.0 || (target - k1).abs() <= tol || (target - k0).abs() <= tol {
        return None;
    }
    let th = bisect(|th| (at(th).0 - target) * (k1 - k0) < 0.0);
    Some((th, at(th).1))
}

/// The change of ψ by (4.22) over interval w from ψ = p at its start (forward) or at its end
/// (backward), for what happens inside it (`how`, from [`inside`]).
fn interval_step(sec: &Section, k: &[f64], regime: &[Regime], w: usize, how: Inside, p: f64, forward: bool) -> f64 {
    let h = sec.s(w + 1) - sec.s(w);
    match how {
        Inside::Switch { before, after, th, k: km } => {
            let (ka, kb) = (0.5 * (k[w] + km), 0.5 * (km + k[w + 1]));
            if forward {
                let d1 = adjoint_step(sec, w, ka, before, p, th * h);
                d1 + adjoint_step(sec, w, kb, after, p + d1, (1.0 - th) * h)
            } else {
                let d1 = adjoint_step(sec, w, kb, after, p, -(1.0 - th) * h);
                d1 + adjoint_step(sec, w, ka, before, p + d1, -th * h)
            }
        }
        // a bang arc that meets a bound inside the interval and rides it from there (a partial
        // arc on the bound next): (4.22) on the arc up to the meeting point only
        Inside::Meet { th } => {
            let kb = 0.5 * (k[w] + bound_at(sec, k, w, th));
            adjoint_step(sec, w, kb, regime[w], p, if forward { th * h } else { -th * h })
        }
        // the label holds on the bound up to θ, (4.22) on the bang arc from there
        Inside::Leave { th } => {
            let ka = if bound_side(sec, k[w], w) > 0.0 { sec.path.k_hi[w] + th * (sec.path.k_hi[w + 1] - sec.path.k_hi[w]) } else { sec.path.k_lo[w] + th * (sec.path.k_lo[w + 1] - sec.path.k_lo[w]) };
            adjoint_step(sec, w, 0.5 * (ka + k[w + 1]), regime[w], p, if forward { (1.0 - th) * h } else { -(1.0 - th) * h })
        }
        Inside::Whole => adjoint_step(sec, w, 0.5 * (k[w] + k[w + 1]), regime[w], p, if forward { h } else { -h }),
    }
}

/// K on the bound that K(s_{w+1}) lies on, a fraction θ into interval w (linear between the
/// grid points).
fn bound_at(sec: &Section, k: &[f64], w: usize, th: f64) -> f64 {
    let b = if bound_side(sec, k[w + 1], w + 1) > 0.0 { &sec.path.k_hi } else { &sec.path.k_lo };
    b[w] + th * (b[w + 1] - b[w])
}

/// Where a bang arc meets a bound inside interval w: the interval carries the bang regime, K
/// leaves it off the bounds and ends on one, and the next interval is a partial arc on that
/// bound. Returns the fraction θ of the interval on the arc (bisection: the arc from K(s_w)
/// against the bound).
fn meet(sec: &Section, k: &[f64], regime: &[Regime], w: usize) -> Option<f64> {
    let n = sec.n();
    if w + 2 >= n || !is_bang(regime[w]) || psi_label(sec, regime[w + 1]).is_none() {
        return None;
    }
    let side = bound_side(sec, k[w + 1], w + 1);
    if side == 0.0 || !strictly_inside(sec, k, w, side) {
        return None;
    }
    let len = sec.s(w + 1) - sec.s(w);
    // > 0 while the arc is inside the corridor
    let inside = |th: f64| (bound_at(sec, k, w, th) - integrate_span(sec, w, k[w], th * len, |x| bang_control(sec, regime[w], x))) * side;
    if inside(1.0) > 0.0 {
        return None;
    }
    Some(bisect(|th| inside(th) > 0.0))
}

/// Whether K(s_w) lies inside the corridor off the bound on `side` (+1: K_u, −1: K_l) by more
/// than 10⁻⁶ of it — an arc that is still approaching the bound, also within the touch
/// tolerance of [`bound_side`] (a coast accelerating onto a flat K_u on a downhill is 2·10⁻⁴
/// below it one metre before the meeting).
fn strictly_inside(sec: &Section, k: &[f64], w: usize, side: f64) -> bool {
    let b = if side > 0.0 { sec.path.k_hi[w] } else { sec.path.k_lo[w] };
    (k[w] - b) * side < -1e-6 * b.max(1.0)
}

/// Keeps the worst violation beyond [`PSI_TOL`] and where it is.
fn keep_worst(worst: &mut Option<(f64, usize)>, res: f64, w: usize) {
    if res.abs() > PSI_TOL && worst.is_none_or(|(r, _)| res.abs() > r.abs()) {
        *worst = Some((res, w));
    }
}

/// ψ on the intervals `lo..hi` (and the runs of bang arcs reaching into them) after linking:
/// on partial arcs the label of the regime (1, γ_r, 0); along a run of bang arcs (full power,
/// coasting, full regeneration, full braking) the solution of (4.22). A run is split where it
/// touches a bound inside (a coast grazing K_l on its way to a braking arc): ψ may jump there
/// with the sign of 4.32, so each piece has its own solution. A piece is fixed by an end that
/// continues a partial arc off the bounds (ψ continuous there), else by an internal switch (ψ
/// at the threshold between the two regimes); a piece with neither takes the start value that
/// best meets its band and the jump signs at its ends (and, before a free piece not solved yet,
/// leaves a jump of the allowed sign into that piece's band: a coast that touches K_u where
/// full regeneration starts arrives with ψ = γ_r). Ends on a bound may jump with the sign
/// of 4.32, ends at a stop are free. Returns the worst violation beyond [`PSI_TOL`] (band,
/// switch threshold, the other closed end or the sign of a jump) and where.
fn reconstruct_psi(sec: &Section, b: &mut Built, lo: usize, hi: usize) -> Option<(f64, usize)> {
    let n = sec.n();
    let label = |r: Regime| psi_label(sec, r);
    let band = |r: Regime| psi_band(sec, r);
    let bound = |w: usize| bound_side(sec, b.k[w], w);
    let gap = |w: usize| if bound(w) > 0.0 { (b.k[w] - sec.path.k_hi[w]).abs() } else { (b.k[w] - sec.path.k_lo[w]).abs() };
    let mut worst: Option<(f64, usize)> = None;
    let mut flag = |res: f64, w: usize| keep_worst(&mut worst, res, w);
    // the violation of a jump from ψ⁻ to ψ⁺ at a point on bound `side` (0: no jump allowed)
    let jump_violation = |before: f64, after: f64, side: f64| {
        let jump = after - before;
        if side == 0.0 { jump } else { (-jump * side).max(0.0) }
    };
    let threshold = |w: usize| band_threshold(sec, b.regime[w - 1], b.regime[w]);
    let kbar = |w: usize| 0.5 * (b.k[w] + b.k[w + 1]);
    // what happens inside each interval, once (the pieces' candidates below step over it often)
    let how: Vec<Inside> = (0..n - 1).map(|w| inside(sec, &b.k, &b.regime, w)).collect();
    // ψ at grid point w for a switch whose threshold is crossed at w, or inside interval w − 1
    // when that interval is split ([`split`]): the threshold carried to w on the arc after it
    let at_switch = |w: usize| {
        let th = threshold(w);
        match how[w - 1] {
            Inside::Switch { after, th: f, k: km, .. } => {
                let h = (1.0 - f) * (sec.s(w) - sec.s(w - 1));
                th + adjoint_step(sec, w - 1, 0.5 * (km + b.k[w]), after, th, h)
            }
            _ => th,
        }
    };
    // on an interval that lies on a bound (both ends), the multiplier of (4.22) acts:
    // dψ/ds = free rate + µ_u − µ_l with µ ≥ 0, so ψ may rise above the free solution forward
    // on K_u and backward on K_l (and fall below it the other way); it is raised just enough
    // to stay in the interval's band (ψ ≥ 1 on full power riding K_l)
    let held = |w: usize, forward: bool, p: f64| {
        let side = bound(w);
        if side == 0.0 || bound(w + 1) != side || (side > 0.0) != forward {
            return p;
        }
        p.max(band(b.regime[w]).0)
    };
    // (4.22) along intervals u..v (Heun), forward from seg[0] or backward from seg[v - u]
    let fwd = |seg: &mut [f64], u: usize, from: usize, v: usize| {
        for w in from..v {
            let p = seg[w - u];
            seg[w + 1 - u] = held(w, true, p + interval_step(sec, &b.k, &b.regime, w, how[w], p, true));
        }
    };
    let bwd = |seg: &mut [f64], u: usize, from: usize| {
        for w in (u..from).rev() {
            let p = seg[w + 1 - u];
            seg[w - u] = held(w, false, p + interval_step(sec, &b.k, &b.regime, w, how[w], p, false));
        }
    };
    let mut x = 0;
    while x < n - 1 {
        let r = b.regime[x];
        if let Some(l) = label(r) {
            if x >= lo && x <= hi {
                b.psi[x] = l;
                // from one partial arc straight into another: a jump at the point between
                if let Some(l0) = (x > 0).then(|| label(b.regime[x - 1])).flatten() {
                    flag(jump_violation(l0, l, bound(x)), x);
                }
            }
            x += 1;
            continue;
        }
        let a = x;
        let mut e = x;
        while e < n - 1 && label(b.regime[e]).is_none() {
            e += 1;
        }
        x = e;
        if e < lo || a > hi {
            continue;
        }
        // ends: Some(required ψ) when closed (continuity off a bound), the jump sign otherwise
        // an end on a bound whose allowed jump (4.32) would leave the run's band is closed too
        // (leaving K_l, where ψ may only fall, into a band above the label: ψ = label)
        let close = |l: f64, side: f64, w: usize, entering: bool| {
            let (lo_b, hi_b) = band(b.regime[w]);
            let up = if entering { -side } else { side }; // +1: ψ on the run's side may only be ≥ l
            if (up > 0.0 && hi_b <= l + 1e-12) || (up < 0.0 && lo_b >= l - 1e-12) { 0.0 } else { side }
        };
        let left = if a == 0 { None } else { label(b.regime[a - 1]).map(|l| (l, close(l, bound(a), a, false))) };
        let right = if e >= n - 1 { None } else { label(b.regime[e]).map(|l| (l, close(l, bound(e), e - 1, true))) };
        // touches of a bound inside the run: one point per stretch near the bound (the closest),
        // stretches joined to the run's ends belong to those ends. Where the closest point is a
        // switch between two bang arcs, it is a touch only if K reaches the bound there or
        // inside an interval next to it (a parabola through the distances at w − 1, w, w + 1):
        // an arc that turns within 2·10⁻³ of K_u at a switch without reaching it (full power to
        // a coast just below K_u at a high β) has no jump of ψ there, the switch holds ψ at its
        // threshold
        let reaches = |w: usize, side: f64| {
            let d = |x: usize| if side > 0.0 { sec.path.k_hi[x] - b.k[x] } else { b.k[x] - sec.path.k_lo[x] };
            let tol = 1e-6 * b.k[w].max(1.0) + 1.0;
            if w == 0 || w + 1 >= n {
                return d(w) <= tol;
            }
            let (dm, d0, dp) = (d(w - 1), d(w), d(w + 1));
            let c = dm - 2.0 * d0 + dp;
            let least = if c > 0.0 { d0 - (dp - dm).powi(2) / (8.0 * c) } else { d0 };
            least.min(d0) <= tol
        };
        let mut cuts = vec![(a, 0.0)];
        let mut p = a;
        while p <= e {
            let side = bound(p);
            if side == 0.0 {
                p += 1;
                continue;
            }
            let (mut q, mut best) = (p, p);
            while q <= e && bound(q) == side {
                if gap(q) < gap(best) {
                    best = q;
                }
                q += 1;
            }
            // (a stretch joined to the run's start still holds a touch where K reaches the
            // bound at a switch further in: full power that rides just above a plateau of K_l
            // up a climb and coasts off its corner where K_l falls, ψ jumping down there)
            let inner = p == a && best > a && b.regime[best] != b.regime[best - 1] && reaches(best, side);
            // (a stretch that rides the bound — from the run's start, or for more than an
            // interval — has its touch where the arc leaves it: full power along K_l, the
            // corridor's full-power curve, coasting off its corner, also from a stop whose first
            // point lies on K_u)
            let leaves = (!inner && q <= e && (p == a || q - p >= 3)).then(|| (p + 1..q).rev().find(|&w| b.regime[w] != b.regime[w - 1] && reaches(w, side))).flatten();
            // (a bound ridden by a bang arc up to its corner, left by a switch inside the last
            // interval to a bang arc whose band does not touch the first one: full power along a
            // rising K_l into full regeneration where K_l falls; ψ jumps down there, 4.32)
            let jumps_off = (leaves.is_none() && q < e && q - p >= 3 && is_bang(b.regime[q]) && is_bang(b.regime[q - 1]) && b.regime[q] != b.regime[q - 1] && threshold(q).is_nan()).then_some(q);
            let at_best = ((p > a && (reaches(best, side) || b.regime[best] == b.regime[best - 1])) || inner) && q <= e;
            // (a stretch joined to an end of the run still holds a touch where one arc turns
            // against the bound further in, the gap rising between: a coast off K_u that passes
            // just under it again before it meets its braking curve, `refine_exits` having shot
            // the exit to that tangent)
            let tangent = || {
                let rise = |w: usize, range: std::ops::Range<usize>| range.map(gap).fold(0.0f64, f64::max) > gap(w) + 1e-4 * b.k[w].max(1.0);
                (p + 1..q.min(e + 1).saturating_sub(1))
                    .filter(|&w| gap(w) <= gap(w - 1) && gap(w) <= gap(w + 1) && reaches(w, side))
                    .filter(|&w| (p > a || rise(w, p..w)) && (q <= e || rise(w, w + 1..q.min(e + 1))))
                    .min_by(|&x, &y| gap(x).total_cmp(&gap(y)))
            };
            let cut = match (leaves, jumps_off) {
                (Some(w), _) if p > a => Some(w),
                (_, Some(w)) => Some(w),
                _ if at_best => Some(best),
                (None, _) if p == a || q > e => tangent(),
                (from_start, _) => from_start,
            };
            if let Some(w) = cut {
                cuts.push((w, side));
            }
            p = q;
        }
        cuts.push((e, 0.0));
        // ψ after each point (psi) and arriving at each cut from the piece before it (arrive)
        let mut psi = vec![f64::NAN; e + 1];
        let mut arrive = vec![f64::NAN; e + 1];
        let pieces = cuts.len() - 1;
        let end_of = |j: usize, psi: &[f64], arrive: &[f64]| {
            // (neighbour ψ, side) at the piece's left and right ends; NaN when not yet known
            let l = if j == 0 { left } else { Some((arrive[cuts[j].0], cuts[j].1)) };
            let r = if j + 1 == pieces { right } else { Some((psi[cuts[j + 1].0], cuts[j + 1].1)) };
            (l, r)
        };
        let mut done = vec![false; pieces];
        // passes: the pieces an end or a switch fixes; then free pieces next to a piece already
        // solved (in turn, so that a value known at one end travels along the run: a stop's
        // free full-power piece waits for the piece after its touch of K_l); then any
        let mut pass = 0;
        while pass < 3 {
            let mut progress = false;
            let free_pass = pass > 0;
            for j in 0..pieces {
                if done[j] {
                    continue;
                }
                if pass == 1 {
                    let (le, re) = end_of(j, &psi, &arrive);
                    if !le.is_some_and(|x| x.0.is_finite()) && !re.is_some_and(|x| x.0.is_finite()) {
                        continue;
                    }
                }
                let (u, v) = (cuts[j].0, cuts[j + 1].0);
                let mut seg = vec![f64::NAN; v - u + 1];
                let switch = (u + 1..v).find(|&w| b.regime[w] != b.regime[w - 1] && threshold(w).is_finite());
                match (j == 0, left, j + 1 == pieces, right, switch) {
                    (true, Some((l, 0.0)), ..) => {
                        seg[0] = l;
                        fwd(&mut seg, u, u, v);
                    }
                    (_, _, true, Some((l, 0.0)), _) => {
                        seg[v - u] = l;
                        bwd(&mut seg, u, v);
                    }
                    (.., Some(p)) => {
                        seg[p - u] = at_switch(p);
                        fwd(&mut seg, u, p, v);
                        bwd(&mut seg, u, p);
                    }
                    _ if !free_pass => continue,
                    _ => {
                        // free piece: the value at one end that best meets the band and the
                        // jumps — the neighbour's ψ at either end (no jump there), or a grid
                        // over the band from either end (ψ' ∝ K^(−3/2) of (4.22) near a stop
                        // makes the forward solution from the stop ill-conditioned)
                        let (le, re) = end_of(j, &psi, &arrive);
                        let mut cands: Vec<(bool, f64)> = Vec::new();
                        for (from_left, r) in [(true, b.regime[u]), (false, b.regime[v - 1])] {
                            let (l0, h0) = band(r);
                            let (lo_c, hi_c) = (l0.max(-2.0), h0.min(3.0));
                            cands.extend((0..=32).map(|i| (from_left, lo_c + (hi_c - lo_c) * i as f64 / 32.0)));
                        }
                        cands.extend(le.map(|x| (true, x.0)).filter(|x| x.1.is_finite()));
                        cands.extend(re.map(|x| (false, x.0)).filter(|x| x.1.is_finite()));
                        // (a free piece after it, not solved yet: ψ arriving at the touch
                        // between them must leave a jump of the sign 4.32 allows there into
                        // that piece's band — a coast that touches K_u at the point where full
                        // regeneration starts arrives with ψ = γ_r, not above it)
                        let next_band = (j + 1 < pieces && re.is_some_and(|x| x.0.is_nan())).then(|| (band(b.regime[v]), cuts[j + 1].1));
                        if let Some(((lo_n, hi_n), _)) = next_band {
                            cands.extend([lo_n, hi_n].into_iter().filter(|x| x.is_finite()).map(|x| (false, x)));
                        }
                        let solve = |seg: &mut [f64], (from_left, c0): (bool, f64)| {
                            if from_left {
                                seg[0] = c0;
                                fwd(seg, u, u, v);
                            } else {
                                seg[v - u] = c0;
                                bwd(seg, u, v);
                            }
                        };
                        let mut best = (f64::INFINITY, (true, f64::NAN));
                        for c in cands {
                            solve(&mut seg, c);
                            let mut worst_c = 0.0f64;
                            for w in u..v {
                                worst_c = worst_c.max(outside_band(sec, b.regime[w], seg[w - u]));
                            }
                            if let Some((nb, side)) = le.filter(|x| x.0.is_finite()) {
                                worst_c = worst_c.max(jump_violation(nb, seg[0], side).abs());
                            }
                            if let Some((nb, side)) = re.filter(|x| x.0.is_finite()) {
                                worst_c = worst_c.max(jump_violation(seg[v - u], nb, side).abs());
                            }
                            if let Some(((lo_n, hi_n), side)) = next_band {
                                let at = seg[v - u];
                                let short = if side > 0.0 { at - hi_n } else if side < 0.0 { lo_n - at } else { (lo_n - at).max(at - hi_n) };
                                worst_c = worst_c.max(short.max(0.0));
                            }
                            // (a NaN violation is never the best; the first candidate stands then)
                            if worst_c < best.0 || best.1 .1.is_nan() {
                                best = (worst_c, c);
                            }
                        }
                        solve(&mut seg, best.1);
                    }
                }
                if cfg!(test) && std::env::var("PMP_TRACE3").is_ok() {
                    eprintln!("rebuild piece {}..{} left {:?} right {:?} switch {:?} psi {:.5} -> {:.5} free_pass {}", sec.s(u), sec.s(v), left, right, switch.map(|p| sec.s(p)), seg[0], seg[v - u], free_pass);
                }
                psi[u..v].copy_from_slice(&seg[..v - u]);
                arrive[v] = seg[v - u];
                done[j] = true;
                progress = true;
            }
            if !(pass == 1 && progress) {
                pass += 1;
            }
        }
        // where a switch or a closed end lies inside its grid interval is not resolved: ψ there
        // is known only to the change of ψ over half an interval (steep within metres of a stop,
        // ψ' ∝ K^(−3/2)); a mismatch within that is the grid's, not the extremal's
        let resolved = |res: f64, p: f64, iv: usize| {
            let h = sec.s(iv + 1) - sec.s(iv);
            let slack = 0.5 * h * psi_rate(sec, iv, kbar(iv), b.regime[iv], p).abs();
            if slack.is_finite() { res.signum() * (res.abs() - slack).max(0.0) } else { res }
        };
        // checks: bands, switches, closed ends, jump signs (4.32) at the ends and the touches
        for w in a..e {
            flag(if psi[w].is_finite() { outside_band(sec, b.regime[w], psi[w]) } else { 1.0 }, w);
            // at a touch ψ may jump instead of crossing the threshold (4.32, checked below), and
            // so it may at a switch on a bound in the direction 4.32 allows there (down on K_l:
            // full power to coasting riding K_l)
            if w > a && b.regime[w] != b.regime[w - 1] && !cuts.iter().any(|c| c.0 == w) {
                let th = threshold(w);
                let down = th.is_finite() && (th - band(b.regime[w - 1]).0).abs() < 1e-12;
                let allowed = bound(w) != 0.0 && (bound(w) < 0.0) == down && th.is_finite();
                if !allowed {
                    flag(if th.is_finite() { resolved(psi[w] - at_switch(w), psi[w], w) } else { 1.0 }, w);
                }
            }
        }
        if let Some((l, side)) = left {
            flag(resolved(jump_violation(l, psi[a], side), psi[a], a), a);
        }
        if let Some((l, side)) = right {
            flag(resolved(jump_violation(arrive[e], l, side), arrive[e], e - 1), e);
        }
        for &(t, side) in &cuts[1..pieces] {
            // (a touch on the grid is as unresolved as a switch: the closest point stands for it)
            flag(resolved(jump_violation(arrive[t], psi[t], side), psi[t], t), t);
        }
        b.psi[a..e].copy_from_slice(&psi[a..e]);
    }
    worst
}

/// The necessary conditions on a section's final K, ψ and regimes, whoever wrote them: ψ at the
/// label on partial arcs, in its band on bang arcs (within [`PSI_TOL`] and half an interval's
/// change of ψ), every change of ψ over an interval that is not the one (4.22) gives there
/// (beyond 0.02) on a bound point with the sign of 4.32, partial regeneration on a bound only
/// where its multiplier has the sign of (4.29a, c) ([`wrong_sign_regen`]), and inside every arc
/// the label of the interval's mean forces ([`relabel`]). Inside
/// full-power runs and below 1 m/s (ψ' ∝ K^(−3/2) near a stop, where one step of the check
/// cannot follow (4.22)) changes are not judged. Returns the worst violation and where; used
/// to hold a section the builder calls `solved` to that claim.
pub(super) fn verify(sec: &Section, b: &Built) -> Option<(f64, usize)> {
    let n = sec.n();
    let mut worst: Option<(f64, usize)> = None;
    let mut flag = |res: f64, w: usize| keep_worst(&mut worst, res, w);
    for w in 0..n - 1 {
        let (p, r) = (b.psi[w], b.regime[w]);
        match psi_label(sec, r) {
            Some(l) => flag(p - l, w),
            None => {
                // a bang arc's band to within the change of ψ over half the interval (where a
                // switch or a closed end inside it lies is not resolved, `reconstruct_psi`)
                let (h, kbar) = (sec.s(w + 1) - sec.s(w), 0.5 * (b.k[w] + b.k[w + 1]));
                let slack = (0.5 * h * psi_rate(sec, w, kbar, r, p).abs()).min(1.0);
                flag((outside_band(sec, r, p) - slack).max(0.0), w);
            }
        }
        if !p.is_finite() {
            flag(1.0, w);
        }
        // partial power holds the anchor path, K_s clamped to the bounds (4.25–4.27): off it
        // the multiplier of the bound it rides would be negative (on K_u above K_s, µ_u =
        // (ρA_f c_d/m)((v_s/v)³ − 1) < 0 from 4.22 with ψ ≡ 1), or there is no bound to carry
        // the change of ψ at all; judged inside a partial-power arc (its junction intervals
        // hold the switch)
        if r == Regime::PartialPower && inside_arc(&b.regime, w) {
            let off = |x: usize| (b.k[x] - sec.path.k_path[x]) / sec.path.k_path[x].max(1.0);
            let dev = if off(w).abs() > off(w + 1).abs() { off(w) } else { off(w + 1) };
            flag(dev, w);
        }
    }
    if let Some((res, w)) = wrong_sign_regen(sec, b) {
        flag(res, w);
    }
    // the regimes are those of the mean forces ([`relabel`]) inside every arc: a label on a
    // stretch whose forces are another regime's is no claim about that stretch (a coast label
    // over 85 m of K_l held by regeneration, ψ in the coast's band, 0.006 off once the stretch
    // is labelled by its forces). A partial arc whose control sits at its limit is the full
    // one at the edge of its band (partial power holding K_l where K_l is the corridor's own
    // full-power curve, ψ = 1), not another regime
    let mut by_force = b.clone();
    relabel(sec, &mut by_force, 0, n - 1);
    let agree = |r: Regime, f: Regime| {
        r == f || matches!((r, f), (Regime::PartialPower, Regime::FullPower) | (Regime::PartialRegen, Regime::FullRegen) | (Regime::PartialBraking, Regime::FullBraking))
    };
    for w in 0..n - 1 {
        let (r, f) = (b.regime[w], by_force.regime[w]);
        if inside_arc(&b.regime, w) && inside_arc(&by_force.regime, w) && !agree(r, f) {
            if cfg!(test) && std::env::var("PMP_TRACE").is_ok() {
                eprintln!("verify: {r:?} labelled at {} where the forces are {f:?}", sec.s(w));
            }
            flag(1.0, w);
        }
    }
    let slow = sec.force.kinetic_energy(1.0);
    for w in 1..n - 1 {
        let (r0, r1) = (b.regime[w - 1], b.regime[w]);
        if (r0 == Regime::FullPower && r1 == Regime::FullPower) || b.k[w] < slow || b.k[w - 1] < slow {
            continue;
        }
        // a partial arc holds its label
        let step = if psi_label(sec, r0).is_some() { 0.0 } else { interval_step(sec, &b.k, &b.regime, w - 1, inside(sec, &b.k, &b.regime, w - 1), b.psi[w - 1], true) };
        // an interval the builder labels with the arc after a switch inside it (its exit from
        // full power, shot to a fraction θ of the interval, with ψ at the threshold written at
        // the interval's start): (4.22) of that arc from the threshold over the rest of it
        let at_threshold = |ra: Regime, rb: Regime, p: f64| {
            let ((la, ha), (lb, hb)) = (psi_band(sec, ra), psi_band(sec, rb));
            [la, ha].iter().any(|&x| (x == lb || x == hb) && (p - x).abs() <= PSI_TOL)
        };
        let from_switch = (w >= 2 && is_bang(b.regime[w - 2]) && is_bang(r0) && b.regime[w - 2] != r0 && at_threshold(b.regime[w - 2], r0, b.psi[w - 1]))
            .then(|| split_arcs(sec, &b.k, w - 1, b.regime[w - 2], r0))
            .flatten()
            .map(|(th, km)| {
                let h = (1.0 - th) * (sec.s(w) - sec.s(w - 1));
                b.psi[w - 1] + adjoint_step(sec, w - 1, 0.5 * (km + b.k[w]), r0, b.psi[w - 1], h)
            });
        let jump = b.psi[w] - b.psi[w - 1];
        if from_switch.is_some_and(|x| (b.psi[w] - x).abs() <= 0.02) {
            continue;
        }
        if (jump - step).abs() <= 0.02 {
            continue;
        }
        let side = [bound_side(sec, b.k[w], w), bound_side(sec, b.k[w - 1], w - 1)];
        let allowed = side.iter().any(|&x| x != 0.0 && x * jump > 0.0);
        if !allowed {
            flag(jump, w);
        }
    }
    worst
}

/// Whether interval w lies inside an arc of its regime: the intervals on both sides carry the
/// same (an arc's junction intervals hold the switch to the arc before or after).
fn inside_arc(regime: &[Regime], w: usize) -> bool {
    w > 0 && w + 1 < regime.len() - 1 && regime[w - 1] == regime[w] && regime[w + 1] == regime[w]
}

/// Partial regeneration (ψ = γ_r) riding a bound: ψ' = 0 there leaves the multiplier of
/// (4.22) with (4.29) to carry the free rate r = γ_r ρA_f c_d/m − β √(m/(2K)³): µ_l = r ≥ 0 on
/// K_l (4.29c: only at or above K_sr), µ_u = −r ≥ 0 on K_u (4.29a: at or below K_sr). A
/// multiplier of the wrong sign over a stretch is judged by how far it holds ψ off the free
/// solution, ∫ max(−r, 0) ds on K_l and ∫ max(r, 0) ds on K_u over the stretch, against the
/// tolerance of every other change of ψ ([`PSI_TOL`]; near K_sr it moves ψ by 10⁻⁵ over tens of
/// metres: the grid's junction of a regenerative ride of K_l with the friction arc after it),
/// inside the arc (its junction intervals hold a switch, as for partial power in [`verify`]).
/// Returns the worst beyond the tolerance and where.
fn wrong_sign_regen(sec: &Section, b: &Built) -> Option<(f64, usize)> {
    if !sec.regen {
        return None;
    }
    let n = sec.n();
    let mut worst: Option<(f64, usize)> = None;
    let gamma = sec.force.gamma_r;
    let mut drift = 0.0;
    for w in 0..n - 1 {
        let side = [bound_side(sec, b.k[w], w), bound_side(sec, b.k[w + 1], w + 1)];
        // (inside a partial arc: its junction intervals hold the switch to the arc before or
        // after, full power onto K_l into full regeneration off it within a metre)
        let riding = b.regime[w] == Regime::PartialRegen && inside_arc(&b.regime, w) && side[0] != 0.0 && side[0] == side[1];
        if !riding {
            drift = 0.0;
            continue;
        }
        let i = sec.i0 + w;
        let beta = 0.5 * (sec.beta.at(i) + sec.beta.at(i + 1));
        let r = super::adjoint_rate(sec.force, sec.regen, beta, 0.5 * (b.k[w] + b.k[w + 1]), gamma, [0.0; 3]);
        drift += (r * side[0]).max(0.0) * (sec.s(w + 1) - sec.s(w));
        if cfg!(test) && std::env::var("PMP_TRACE").is_ok() && drift > PSI_TOL && worst.is_none_or(|x| drift > x.0) {
            eprintln!("verify: partial regeneration on {} with a multiplier of the wrong sign up to {}: ψ held {drift:.5} off", if side[0] < 0.0 { "K_l" } else { "K_u" }, sec.s(w + 1));
        }
        keep_worst(&mut worst, drift, w);
    }
    worst
}

/// Least relative cost gain for which the linked trajectory replaces the builder's.
const MIN_GAIN: f64 = 1e-4;

/// Traction excess that counts as the integrator's error, N (the tests' feasibility limit).
const EXCESS_TOL_N: f64 = 0.5;
/// Price of traction beyond F_t,max, J per N·m, and of K below K_l, J per J (any feasible
/// trajectory is cheaper).
const EXCESS_PENALTY: f64 = 1e3;

/// How far point w of `t` (and the interval after it) is from feasible: K below K_l (J) plus
/// traction beyond F_t,max on the interval (N), each beyond its tolerance; 0 when feasible.
fn feasibility_gap(sec: &Section, t: &[f64], w: usize) -> f64 {
    // LOWER_TOL: the builder's and the DP's tolerance for the corridor builder's own full-power
    // integration of K_l (launches ride it)
    let below = (sec.path.k_lo[w] * (1.0 - LOWER_TOL) - 1.0 - t[w]).max(0.0);
    let excess = if w + 1 < sec.n() {
        let x = interval(sec.c, sec.i0 + w, sec.i0 + w + 1, sec.slopes[w], t[w], t[w + 1], sec.force, sec.beta, sec.regen);
        let ftmax = sec.force.max_tractive_force(x.kbar);
        (x.ft - ftmax - (LOWER_TOL * ftmax).max(EXCESS_TOL_N)).max(0.0)
    } else {
        0.0
    };
    below + excess
}

/// The first point of `t` that is not feasible ([`feasibility_gap`] > 0), `None` when K stays
/// above K_l and within F_t,max everywhere.
pub(super) fn first_infeasible(sec: &Section, t: &[f64]) -> Option<usize> {
    (0..sec.n()).find(|&w| feasibility_gap(sec, t, w) > 0.0)
}

/// What an arc of [`local_links`] holds once it reaches it.
#[derive(Clone, Copy)]
enum Hold {
    /// A constant level (partial power or coasting held there).
    Level(f64),
    /// The anchor path, reached from below on a partial-power interval (partial power at K_s
    /// or on a bound after full power).
    Anchor,
}

/// Stride of the run-up search (points), see `local_links`.
const RUNUP_STRIDE: usize = 8;

/// Where to look for the best start of a link's last arc among the points lo..hi (see
/// `local_links`): `gain` tried on a stride of [`RUNUP_STRIDE`] points (and at hi − 1 with
/// `with_last`), then the points within a stride of the best of those; `None` where no stride
/// point gives a link.
fn refine_around(lo: usize, hi: usize, with_last: bool, gain: impl Fn(usize) -> Option<f64>) -> Option<std::ops::Range<usize>> {
    let tries: Vec<(usize, f64)> = (lo..hi).filter(|&wc| wc % RUNUP_STRIDE == 0 || (with_last && wc + 1 == hi)).filter_map(|wc| gain(wc).map(|g| (wc, g))).collect();
    let &(w0, _) = tries.iter().max_by(|a, b| a.1.total_cmp(&b.1))?;
    Some(w0.saturating_sub(RUNUP_STRIDE - 1).max(lo)..(w0 + RUNUP_STRIDE).min(hi))
}

/// How far ahead of a step up of the anchor path a run-up may start, m (see `local_links`).
const STEP_RUNUP_M: f64 = 400.0;

/// A corner of a bound: its slope changes by more than this fraction of the larger slope
/// beside it over one point (see `local_links`).
const CORNER_BEND: f64 = 0.3;
/// Corner links are tried where the trajectory passes within this fraction of the bound's K.
const CORNER_BAND: f64 = 0.05;

/// How many points before the earliest point of a corner's back arc a switch of t is tried
/// from (see `local_links`).
const TWO_ARC_LEAD: usize = 32;

/// Longest coast after a held anchor path tried, m (see `local_links`).
const HOLD_COAST_M: f64 = 5000.0;

/// Longest link tried, m (a braking approach or a run-up; longer arcs that leave the trajectory
/// rejoin it only where the bounds force them to).
const MAX_LINK_M: f64 = 800.0;

/// Linking by entry and exit points: from every point of `t`, each free arc is integrated (kept
/// inside the corridor) until it crosses `t` again; links that lower the cost (4.12) replace `t`
/// on their stretch, the best first among those that do not overlap, until none is left.
/// (Cost, not result: a start's links are kept between rounds unless a round changed `t` over
/// the points they read, and the run-ups' coasts from a point of K_u are integrated once per
/// `t`; the trajectories are bit for bit those of recomputing everything, 8.9 times faster on
/// Regional Delivery's 7 km section 2 with regeneration, BENCHMARKS.md.)
fn local_links(sec: &Section, t: &mut [f64], cost: &impl Fn(usize, f64, f64) -> f64, wide: bool) {
    let n = sec.n();
    // the cheapest link from `we` over t (gain against t's cost `pre`, samples after we up to the
    // rejoin point exclusive); it only depends on t within MAX_LINK_M after we (HOLD_COAST_M
    // with `wide`)
    let infeasible = |t: &[f64], w: usize| feasibility_gap(sec, t, w) > 0.0;
    // t on K_l at w; two values of K equal to the links' resolution
    let on_lower = |t: &[f64], w: usize| (t[w] - sec.path.k_lo[w]).abs() <= 1e-9 * t[w].max(1.0) + 1e-6;
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-6 * b.abs().max(1.0) + 1.0;
    // the free arcs of the links: full power, coasting, full regeneration
    let full = |k: f64| bang_control(sec, Regime::FullPower, k);
    let coast = |k: f64| bang_control(sec, Regime::Coasting, k);
    let regen = |k: f64| bang_control(sec, Regime::FullRegen, k);
    // with regeneration, arcs are kept at or below the regeneration envelope B (module docs:
    // above it friction off K_l would follow): an arc that reaches B continues along it, full
    // regeneration from the point where it meets B, inside that interval
    let roof = if sec.regen && friction_on_lower(sec) { envelope(sec) } else { vec![f64::INFINITY; n] };
    // the last point of t a start's links read (see `best_link`): a link from we depends on t
    // only over we..=seen, so a round that changes t elsewhere leaves it as it is
    let seen = std::cell::Cell::new(0usize);
    let touch = |w: usize| seen.set(seen.get().max(w.min(n - 1)));
    // one arc `u` from (w0, k0) over t until it crosses t (from the side it leaves t on, or
    // `side` if given), leaves the corridor or runs out of the window of `we`: (samples after
    // w0 up to the rejoin point exclusive, the rejoin point, the arc's cost to it, closed)
    // (`hold`: the arc holds that level once it reaches it, partial power or coasting held)
    // (`reach`: the window's length, m)
    let follow_within = |t: &[f64], we: usize, w0: usize, k0: f64, mut side: f64, u: &dyn Fn(f64) -> f64, hold: Option<Hold>, reach: f64| -> (Vec<f64>, usize, f64, bool) {
        let (mut k, mut c, mut w) = (k0, 0.0, w0);
        let mut path = Vec::new();
        while w + 1 < n && sec.s(w + 1) - sec.s(we) <= reach {
            let mut kn = integrate(sec, w, k, false, u);
            match hold {
                Some(Hold::Level(l)) => kn = if k0 <= l { kn.min(l) } else { kn.max(l) },
                Some(Hold::Anchor) => {
                    let p = &sec.path.k_path;
                    if sec.path.class[w] == PathClass::PartialPower && kn > p[w + 1] && k <= p[w] * (1.0 + 1e-9) + 1e-6 {
                        kn = p[w + 1];
                    }
                }
                None => {}
            }
            let kn = kn.min(sec.path.k_hi[w + 1]).min(roof[w + 1]);
            let d = kn - t[w + 1];
            let eps = 1e-9 * sec.path.k_hi[w + 1].max(1.0) + 1e-6;
            if side == 0.0 && d.abs() > eps {
                side = d.signum();
            }
            touch(w + 1);
            if w + 2 == n || (side != 0.0 && d * side <= 0.0) || (side == 0.0 && w > w0) {
                // rejoin t at w + 1 (an arc that never left t is no link)
                c += cost(w, k, t[w + 1]);
                return (path, w + 1, c, side != 0.0);
            }
            if kn < link_floor(sec, w + 1) {
                break;
            }
            c += cost(w, k, kn);
            path.push(kn);
            k = kn;
            w += 1;
        }
        (path, w, c, false)
    };
    let follow = |t: &[f64], we: usize, w0: usize, k0: f64, side: f64, u: &dyn Fn(f64) -> f64, hold: Option<Hold>| follow_within(t, we, w0, k0, side, u, hold, MAX_LINK_M);
    // the run-ups' coasts off K_u: run-ups from different starts that reach K_u ride it alike,
    // and a coast from a point of K_u does not depend on where the run-up started, so within
    // one t the closed ones are kept per point ((rejoin point, cost); nine in ten of the
    // run-ups' coasts on a 7 km section with regeneration start there)
    let upper_coasts: std::cell::RefCell<Vec<Option<(usize, f64)>>> = std::cell::RefCell::new(vec![None; n]);
    let runup_coast = |t: &[f64], we: usize, w: usize, k: f64, reach: f64| -> Option<(usize, f64)> {
        let on_upper = k == sec.path.k_hi[w];
        if on_upper {
            if let Some((end, cc)) = upper_coasts.borrow()[w] {
                // (closed within this start's window too: every step up to the rejoin point)
                if sec.s(end) - sec.s(we) <= reach {
                    touch(end);
                    return Some((end, cc));
                }
            }
        }
        let (_, end, cc, closed) = follow_within(t, we, w, k, 1.0, &coast, None, reach);
        if closed && on_upper {
            upper_coasts.borrow_mut()[w] = Some((end, cc));
        }
        closed.then_some((end, cc))
    };
    // the points wm where arc `u` from K_l falls below it over interval wm − 1 and does not over
    // interval wm
    let tops = |u: &dyn Fn(f64) -> f64| -> Vec<usize> {
        let lo = &sec.path.k_lo;
        let holds = |w: usize| integrate(sec, w, lo[w], false, u) >= lo[w + 1] * (1.0 - 1e-9);
        (1..n - 1).filter(|&wm| !holds(wm - 1) && holds(wm)).collect()
    };
    // arc `u` integrated back from (wm, K_l) within HOLD_COAST_M while it stays under K_u (and
    // the envelope) until `stops(w, K)`: (first point, K on first..=wm, whether it stopped inside
    // interval first − 1)
    let back_from_lower = |wm: usize, u: &dyn Fn(f64) -> f64, stops: &dyn Fn(usize, f64) -> bool| -> (usize, Vec<f64>, bool) {
        let mut arc = vec![sec.path.k_lo[wm]];
        let (mut k, mut w) = (sec.path.k_lo[wm], wm);
        let mut met = false;
        while w > 0 && sec.s(wm) - sec.s(w - 1) <= HOLD_COAST_M {
            let kb = integrate(sec, w - 1, k, true, u);
            if stops(w - 1, kb) {
                met = true;
                break;
            }
            if kb > sec.path.k_hi[w - 1].min(roof[w - 1]) {
                break;
            }
            arc.push(kb);
            k = kb;
            w -= 1;
        }
        arc.reverse();
        (w, arc, met)
    };
    // tangent run-ups onto K_l at the top of a climb: where full power cannot hold K_l over one
    // interval and can over the next (point wm), the extremal run-up arrives at wm on K_l; its
    // full-power arc, integrated back from (wm, K_l) until it meets K_l again inside interval
    // ws, starts there — between two grid points, which a run-up from a grid point cannot (it
    // starts up to a stride early and coasts down onto K_l over the last metres with ψ of the
    // run-up above 1, VECTO Long Haul at 17.7 km: ψ 1.22 on a 9 m coast). Independent of t:
    // (ws, wm, K on ws + 1..wm), arcs longer than MAX_LINK_M
    // (a run-up within a link's length is refined by the single-arc links from every point;
    // offered as well, the tangent one took a climb into a stop whose extremal coasts off K_l's
    // corner, tied it in cost to 0.1 J and left ψ 0.0027 off: Urban Delivery's (2, 0.5)
    // corridor, section 22 at 27.45 km/h)
    let tangent_runups: Vec<(usize, usize, Vec<f64>)> = tops(&full)
        .into_iter()
        .filter_map(|wm| {
            let (first, mut arc, met) = back_from_lower(wm, &full, &|w, k| k <= sec.path.k_lo[w]);
            let ws = first.checked_sub(1)?;
            arc.pop(); // K at wm itself is the rejoin (K_l)
            (met && !arc.is_empty() && sec.s(wm) - sec.s(ws) > MAX_LINK_M).then_some((ws, wm, arc))
        })
        .collect();
    // tangent coasts onto K_l: where a coast from K_l falls below it over one interval and
    // rises off it over the next (point wm: a descent steepens), a coast may graze K_l at wm,
    // ψ jumping down there (4.32), in place of a coast that meets K_l a point early and holds it
    // for an interval by partial power (ψ = 1 at the meeting; VECTO Long Haul at 34.06 km with
    // regeneration: 25 N over the metre before the descent, ψ 0.755 where the coast begins).
    // The coast integrated back from (wm, K_l) while it stays inside the corridor, within
    // HOLD_COAST_M: (first point, wm, K on first..wm); a link from any point where it crosses t
    let tangent_coasts: Vec<(usize, usize, Vec<f64>)> = tops(&coast)
        .into_iter()
        .filter_map(|wm| {
            let (first, arc, _) = back_from_lower(wm, &coast, &|w, k| k < link_floor(sec, w));
            (arc.len() > 2).then_some((first, wm, arc))
        })
        .collect();
    // a link from we whose K after we is `head` up to wm − 1 and K_l from wm until t returns to
    // K_l (within HOLD_COAST_M of we): (gain, path)
    let onto_lower = |t: &[f64], pre: &[f64], we: usize, mut head: Vec<f64>, wm: usize| -> Option<(f64, Vec<f64>)> {
        let Some(end) = (wm..n).take_while(|&w| sec.s(w) - sec.s(we) <= HOLD_COAST_M).find(|&w| on_lower(t, w)) else {
            touch(n - 1);
            return None;
        };
        touch(end);
        head.extend_from_slice(&sec.path.k_lo[wm..end]);
        let mut k = t[we];
        let mut c = 0.0;
        for (x, &kn) in head.iter().chain(std::iter::once(&t[end])).enumerate() {
            c += cost(we + x, k, kn);
            k = kn;
        }
        Some((pre[end] - pre[we] - c, head))
    };
    // the links from we, and the last point of t they read
    let best_link = |t: &[f64], pre: &[f64], we: usize| -> (Vec<(f64, Vec<f64>)>, usize) {
        seen.set(we + 1);
        let mut best: Vec<(f64, Vec<f64>)> = Vec::new();
        let mut offer = |gain: f64, path: Vec<f64>| keep_link(&mut best, gain, path, wide);
        // (wide: a coast may run up to HOLD_COAST_M before it meets t again — off K_l before a
        // kilometre of descents in a broad corridor, over the stretch where t holds the
        // singular arc K_sr of 4.29b, down onto K_u where it falls)
        // (full regeneration in both: off K_l where partial regeneration stops holding it down a
        // descent, the arc rides above t's own full regeneration, which leaves K_l later after
        // friction on it, and crosses t only on its coast, VECTO Long Haul at 31.2 km: 892 m)
        for (i, u) in [&full as &dyn Fn(f64) -> f64, &coast, &regen].into_iter().enumerate() {
            let reach = if i == 2 || (wide && i == 1) { HOLD_COAST_M } else { MAX_LINK_M };
            let (path, end, c, closed) = follow_within(t, we, we, t[we], 0.0, u, None, reach);
            if closed && !path.is_empty() {
                offer(pre[end] - pre[we] - c, path);
            }
        }
        // ahead of a step of the anchor path (K_s of 4.25 where β changes between subsections,
        // or a bound): full power up to the level of the step's plateau, or coasting down to
        // it, then held there until the trajectory reaches it — the switch leaves the old
        // anchor before the step, where ψ of (4.22) under the old β starts to move
        let p = &sec.path.k_path;
        let within = |w: usize| sec.s(w) - sec.s(we) <= MAX_LINK_M;
        let step = (we + 1..n).take_while(|&w| within(w)).find(|&w| (p[w] - p[w - 1]).abs() > 1e-6 * p[w - 1].max(1.0));
        if let Some(x) = step {
            let up = p[x] > p[x - 1];
            let mut y = x;
            while y + 1 < n && within(y + 1) && (p[y + 1] - p[y]).abs() > 1e-6 * p[y].max(1.0) && (p[y + 1] > p[y]) == up {
                y += 1;
            }
            let level = p[y];
            if (level > t[we]) == up && (level - t[we]).abs() > 1e-6 * level.max(1.0) {
                let u = if up { &full as &dyn Fn(f64) -> f64 } else { &coast };
                let (path, end, c, closed) = follow(t, we, we, t[we], 0.0, u, Some(Hold::Level(level)));
                if closed && !path.is_empty() {
                    offer(pre[end] - pre[we] - c, path);
                }
            }
        }
        // back to the anchor: full power up to the anchor path's level ahead (or coasting down
        // to it), held there until the trajectory returns to it — partial power at K_s in place
        // of a dip or an overshoot of the trajectory (a coast below K_s on a climb between two
        // arcs of full power, left by a run-up)
        if we + 2 < n && step.is_none_or(|x| x > we + 1) {
            let level = p[we + 1];
            if (p[we + 2] - level).abs() <= 1e-6 * level.max(1.0) && (level - t[we]).abs() > 1e-6 * level.max(1.0) && level >= sec.path.k_lo[we + 1] && level <= sec.path.k_hi[we + 1] {
                let u = if level > t[we] { &full as &dyn Fn(f64) -> f64 } else { &coast };
                let (path, end, c, closed) = follow(t, we, we, t[we], 0.0, u, Some(Hold::Level(level)));
                if closed && !path.is_empty() {
                    offer(pre[end] - pre[we] - c, path);
                }
            }
        }
        // with regeneration, the singular arc of (4.29b): an arc to K_sr (ψ = γ_r, partial
        // regeneration holding the speed down a hill), held there until the trajectory returns
        // to it — a coast or full regeneration that passes through K_sr with ψ within a few
        // 10⁻³ of γ_r for a hundred metres is that arc not taken
        if sec.regen && we + 1 < n {
            let level = super::stabilisation_regen_energy(sec.force, sec.beta.at(sec.i0 + we + 1));
            if (level - t[we]).abs() > 1e-6 * level.max(1.0) && level > sec.path.k_lo[we + 1] && level < sec.path.k_hi[we + 1] {
                let arcs: [&dyn Fn(f64) -> f64; 2] = if level > t[we] { [&full, &coast] } else { [&regen, &coast] };
                for u in arcs {
                    let (path, end, c, closed) = follow(t, we, we, t[we], 0.0, u, Some(Hold::Level(level)));
                    if closed && !path.is_empty() {
                        offer(pre[end] - pre[we] - c, path);
                    }
                }
            }
        }
        // a run-up: full power ahead of a stretch the trajectory cannot take (K below K_l or
        // traction beyond F_t,max there), then coasting from any point of it back down onto t
        // (coasting is tried only from beyond the last infeasible point of the window; starts
        // and coasting points on a stride of RUNUP_STRIDE points, which the single-arc links
        // of the next rounds refine)
        // ahead of a step up of the anchor path the same run-up from every point within
        // STEP_RUNUP_M before the step, coasting from beyond the step (full power that cannot
        // reach the new plateau — a climb, or a coast to the next bound first — leaves the old
        // anchor early, where ψ under the old β rises above 1, and coasts where ψ has fallen
        // back to 1 under the new β; a run-up that starts at the step arrives there with ψ
        // below 1)
        // (wide: a run-up of up to HOLD_COAST_M, a motorway climb that full power takes from
        // K_l over more than MAX_LINK_M, VECTO Long Haul at 16.9–17.7 km: 830 m; only in the
        // wide linking of a section left open, as every start within 5 km of an infeasible
        // point of the builder's trajectory tries one: 2.2 times the study's CPU time otherwise)
        let runup_m = if wide { HOLD_COAST_M } else { MAX_LINK_M };
        let within_runup = |w: usize| sec.s(w) - sec.s(we) <= runup_m;
        let last_bad = if we % RUNUP_STRIDE == 0 {
            let window = (we + 1..n).take_while(|&w| within_runup(w));
            touch(window.clone().last().map_or(we + 1, |w| w + 1));
            window.filter(|&w| infeasible(t, w)).last()
        } else {
            None
        };
        let step_up = step.filter(|&x| p[x] > p[x - 1] && sec.s(x) - sec.s(we) <= STEP_RUNUP_M).map(|x| x - 1);
        if let Some(after) = last_bad.max(step_up) {
            let (mut k, mut c, mut w) = (t[we], 0.0, we);
            let mut path: Vec<f64> = Vec::new();
            let mut tries: Vec<(usize, f64)> = Vec::new(); // (coasting point, gain)
            let mut heads: Vec<(f64, f64)> = Vec::new(); // (k, c) at each w after we
            while w + 1 < n && within_runup(w + 1) {
                let kn = integrate(sec, w, k, false, full).min(sec.path.k_hi[w + 1]);
                touch(w + 1);
                if kn <= t[w + 1] || kn < link_floor(sec, w + 1) {
                    break;
                }
                c += cost(w, k, kn);
                path.push(kn);
                heads.push((kn, c));
                k = kn;
                w += 1;
                if w > after && w % RUNUP_STRIDE == 0 {
                    if let Some((end, cc)) = runup_coast(t, we, w, k, runup_m) {
                        tries.push((w, pre[end] - pre[we] - c - cc));
                    }
                }
            }
            // the best coasting point on the stride, refined to the grid around it
            if let Some(&(w0, ..)) = tries.iter().max_by(|a, b| a.1.total_cmp(&b.1)) {
                let lo_w = w0.saturating_sub(RUNUP_STRIDE - 1).max(after + 1).max(we + 1);
                for wc in lo_w..(w0 + RUNUP_STRIDE).min(we + 1 + heads.len()) {
                    let (kc, c) = heads[wc - we - 1];
                    let (tail, end, cc, closed) = follow_within(t, we, wc, kc, 1.0, &coast, None, runup_m);
                    if closed {
                        offer(pre[end] - pre[we] - c - cc, path[..wc - we].iter().chain(&tail).copied().collect());
                    }
                }
            }
        }
        // a tangent run-up (above): K_l held from where t leaves it (or from the arc's own
        // start) to the arc, its full power to the top of the climb, K_l again until t returns
        // to it (within HOLD_COAST_M of we)
        if on_lower(t, we) && we + 1 < n {
            let leaves = !on_lower(t, we + 1);
            for (ws, wm, arc) in tangent_runups.iter().filter(|x| x.0 >= we && (x.0 == we || leaves) && sec.s(x.0) - sec.s(we) <= MAX_LINK_M) {
                let head = sec.path.k_lo[we + 1..=*ws].iter().chain(arc).copied().collect();
                if let Some((gain, path)) = onto_lower(t, pre, we, head, *wm) {
                    offer(gain, path);
                }
            }
        }
        // a tangent coast (above) that crosses t inside interval we, to its touch of K_l and
        // K_l from there until t returns to it
        for (w0, wm, arc) in tangent_coasts.iter().filter(|x| x.0 <= we && we + 1 < x.1) {
            let (w0, wm) = (*w0, *wm);
            let a = |w: usize| arc[w - w0];
            let (d0, d1) = (a(we) - t[we], a(we + 1) - t[we + 1]);
            if d0 * d1 > 0.0 || same(a(we + 1), t[we + 1]) {
                continue;
            }
            if let Some((gain, path)) = onto_lower(t, pre, we, arc[we + 1 - w0..wm - w0].to_vec(), wm) {
                offer(gain, path);
            }
        }
        // the anchor path held from where t leaves it downward, then a coast from any point of
        // it back onto t (on a stride, refined around the best): t that coasts off K_u the
        // moment a run-up reaches it, where holding K_u longer and coasting later is the
        // extremal (the builder's exits lie on the run-up only)
        // (or from below it, where full power from t reaches it within the interval: a run-up
        // that meets K_u inside an interval and coasts off it there)
        let on_path = |w: usize| (t[w] - p[w]).abs() <= 1e-6 * p[w].max(1.0);
        let reaches = |w: usize| w + 1 < n && t[w] < p[w] && integrate(sec, w, t[w], false, full) >= p[w + 1];
        if we + 2 < n && (on_path(we) || reaches(we)) && sec.path.class[we] == PathClass::PartialPower && t[we + 1] < p[we + 1] * (1.0 - 1e-6) {
            let (mut c, mut w) = (0.0, we);
            let mut heads: Vec<f64> = Vec::new(); // cost of the hold up to each point after we
            while w + 2 < n && within(w + 1) && sec.path.class[w] == PathClass::PartialPower && t[w + 1] < p[w + 1] {
                touch(w + 2);
                c += cost(w, if w == we { t[we] } else { p[w] }, p[w + 1]);
                heads.push(c);
                w += 1;
            }
            // (the coast may run beside t for kilometres before it meets it on a bound: a
            // broad corridor, whose plateau held longer keeps the coast above t's)
            let tail_from = |wc: usize| {
                let (tail, end, cc, closed) = follow_within(t, we, wc, p[wc], 1.0, &coast, None, HOLD_COAST_M);
                closed.then(|| (pre[end] - pre[we] - heads[wc - we - 1] - cc, tail))
            };
            if cfg!(test) && std::env::var("PMP_TRACE3").is_ok() {
                eprintln!("hold link from {} over {} points", sec.s(we), heads.len());
            }
            for wc in refine_around(we + 1, we + 1 + heads.len(), false, |wc| tail_from(wc).map(|x| x.0)).into_iter().flatten() {
                if let Some((g, tail)) = tail_from(wc) {
                    offer(g, p[we + 1..=wc].iter().copied().chain(tail).collect());
                }
            }
        }
        // with regeneration, the singular arc K_sr of (4.29b) held on from where t leaves it
        // upward, then a coast from any point of the hold back onto t (on a stride, refined
        // around the best): t that coasts off K_sr where its descents start and arrives at a
        // falling K_u ahead with ψ above γ_r, where holding K_sr longer is the extremal
        let ksr = |w: usize| super::stabilisation_regen_energy(sec.force, sec.beta.at(sec.i0 + w));
        let at_ksr = |w: usize| (t[w] - ksr(w)).abs() <= 1e-6 * ksr(w).max(1.0);
        if sec.regen && we + 2 < n && at_ksr(we) && t[we + 1] > ksr(we + 1) * (1.0 + 1e-6) {
            let level = ksr(we);
            let reach = if wide { HOLD_COAST_M } else { MAX_LINK_M };
            let (mut c, mut w) = (0.0, we);
            let mut heads: Vec<f64> = Vec::new(); // cost of the hold up to each point after we
            while w + 2 < n && sec.s(w + 1) - sec.s(we) <= reach && ksr(w + 1) == level && level >= sec.path.k_lo[w + 1] && level <= sec.path.k_hi[w + 1] && t[w + 1] > level {
                touch(w + 2);
                c += cost(w, if w == we { t[we] } else { level }, level);
                heads.push(c);
                w += 1;
            }
            let tail_from = |wc: usize| {
                let (tail, end, cc, closed) = follow_within(t, we, wc, level, -1.0, &coast, None, reach);
                closed.then(|| (pre[end] - pre[we] - heads[wc - we - 1] - cc, tail))
            };
            for wc in refine_around(we + 1, we + 1 + heads.len(), false, |wc| tail_from(wc).map(|x| x.0)).into_iter().flatten() {
                if let Some((g, tail)) = tail_from(wc) {
                    offer(g, std::iter::repeat_n(level, wc - we).chain(tail).collect());
                }
            }
        }
        // with regeneration, from a ride of K_l below K_sr (4.29c: the multiplier there has the
        // wrong sign, the extremal leaves K_l upward), a coast off K_l, full regeneration from
        // a point of it (ψ through γ_r where K is still below K_sr, falling), over K_sr on a
        // descent that full regeneration cannot hold (ψ rising again) and back down onto K_sr
        // where the grade eases, held there until t returns to it (ψ back at γ_r: the singular
        // arc of 4.29b entered from above) — or meeting t before (on a stride of the coast's
        // points, refined around the best)
        if sec.regen && we + 2 < n && on_lower(t, we) && on_lower(t, we + 1) && sec.path.k_lo[we] < ksr(we) {
            let level = ksr(we);
            let reach = if wide { HOLD_COAST_M } else { MAX_LINK_M };
            let (mut k, mut w, mut c) = (t[we], we, 0.0);
            let (mut coast_k, mut coast_c) = (vec![k], vec![0.0]);
            while w + 1 < n && sec.s(w + 1) - sec.s(we) <= reach {
                let kn = integrate(sec, w, k, false, &coast).min(sec.path.k_hi[w + 1]);
                touch(w + 1);
                if kn < link_floor(sec, w + 1) || kn >= level || kn <= t[w + 1] {
                    break;
                }
                c += cost(w, k, kn);
                coast_k.push(kn);
                coast_c.push(c);
                k = kn;
                w += 1;
            }
            let regen_from = |wc: usize| -> Option<(f64, Vec<f64>)> {
                let (mut k, mut w, mut c) = (coast_k[wc - we], wc, coast_c[wc - we]);
                let mut path: Vec<f64> = coast_k[1..=wc - we].to_vec();
                let (mut above, mut held) = (false, false);
                while w + 1 < n && sec.s(w + 1) - sec.s(we) <= reach {
                    let mut kn = if held { level } else { integrate(sec, w, k, false, &regen) };
                    if !held && above && kn <= level {
                        kn = level;
                        held = true;
                    }
                    above |= kn > level;
                    if kn > sec.path.k_hi[w + 1] || kn < link_floor(sec, w + 1) || ksr(w + 1) != level {
                        return None;
                    }
                    touch(w + 1);
                    if kn <= t[w + 1] {
                        // rejoins t (from above) at w + 1
                        c += cost(w, k, t[w + 1]);
                        return Some((pre[w + 1] - pre[we] - c, path));
                    }
                    c += cost(w, k, kn);
                    path.push(kn);
                    k = kn;
                    w += 1;
                }
                None
            };
            for wc in refine_around(we + 1, we + coast_k.len(), true, |wc| regen_from(wc).map(|x| x.0)).into_iter().flatten() {
                if let Some((g, path)) = regen_from(wc) {
                    offer(g, path);
                }
            }
        }
        (best, seen.get())
    };
    let prefix = |t: &[f64]| {
        let mut pre = vec![0.0; n];
        for w in 0..n - 1 {
            pre[w + 1] = pre[w] + cost(w, t[w], t[w + 1]);
        }
        pre
    };
    // where a free arc touches a smooth K_l from above: one that slows down onto K_l and
    // speeds up again after it (a valley of the grade under K_l: full regeneration down a hill
    // whose lower part the regenerative limit cannot hold), a tangency the links from grid
    // points reach only to within one interval's change of K; ψ may jump down there (4.32)
    // the free arcs a corner link or a touch of K_l is made of
    let free_arcs: Vec<&dyn Fn(f64) -> f64> = if sec.regen { vec![&full, &coast, &regen] } else { vec![&full, &coast] };
    let tangent = |c: usize| {
        let kl = &sec.path.k_lo;
        let eps = |x: f64| 1e-9 * x.max(1.0);
        kl[c] > 0.0
            && free_arcs.iter().any(|u| {
                let before = integrate(sec, c - 1, kl[c], true, u);
                let after = integrate(sec, c, kl[c], false, u);
                before > kl[c - 1] + eps(kl[c - 1]) && after > kl[c + 1] + eps(kl[c + 1]) && before <= sec.path.k_hi[c - 1] && after <= sec.path.k_hi[c + 1]
            })
    };
    // corners of the bounds a free arc can touch from inside the corridor (K_l concave, K_u
    // convex at the point: a plateau's end, the start of a braking curve): (point, side)
    let corners: Vec<(usize, f64)> = (1..n - 1)
        .flat_map(|c| {
            let kink = |b: &[f64], side: f64| {
                let (s1, s2) = (b[c] - b[c - 1], b[c + 1] - b[c]);
                let bend = (s2 - s1) * side; // > 0: the bound bends away from the inside
                (bend > CORNER_BEND * s1.abs().max(s2.abs()) && bend > 1e-6 * b[c].max(1.0)).then_some((c, side))
            };
            // (and where holding K_u starts or stops needing braking, a grade change along a
            // flat K_u: a coast down onto K_u touches it where braking stops being needed, 4.32)
            let f = &sec.path.f_req_upper;
            let braking_ends = (f[c - 1] < 0.0) != (f[c] < 0.0) && kink(&sec.path.k_hi, 1.0).is_none();
            let lower = kink(&sec.path.k_lo, -1.0).or_else(|| tangent(c).then_some((c, -1.0)));
            // (and where holding K_u goes from needing friction to regeneration alone: full
            // regeneration passes under the steeper stretch before and meets K_u there, ψ
            // jumping up to γ_r at the entry, 4.32 — arriving on the friction stretch would need
            // a jump down to 0)
            let regen_starts = sec.regen && braking_label(sec, c - 1) == Some(0.0) && braking_label(sec, c).is_some_and(|l| l > 0.0);
            let upper = kink(&sec.path.k_hi, 1.0).or_else(|| (braking_ends || regen_starts).then_some((c, 1.0)));
            [lower, upper]
        })
        .flatten()
        .collect();
    if cfg!(test) && std::env::var("PMP_TRACE").is_ok() {
        eprintln!("corners: {} ({} tangent to K_l) at {:?}", corners.len(), corners.iter().filter(|&&(c, side)| side < 0.0 && tangent(c)).count(), corners.iter().filter(|&&(c, side)| side < 0.0 && tangent(c)).map(|&(c, _)| sec.s(c)).take(12).collect::<Vec<_>>());
    }
    // the arc `u` from K = k0 at sw until it meets the arc back from a corner c (K `at(p)` on
    // it from its earliest point `first` to c, `cost_to_c(p)` its cost from p to c), from the
    // side it starts on (`side`, or the side where it reaches `first` if NaN: a crossing before
    // `first` is no meeting): (K after sw up to c, cost from sw to c), the switch onto the back
    // arc inside the interval where they meet
    let onto_back = |sw: usize, k0: f64, u: &dyn Fn(f64) -> f64, c: usize, first: usize, at: &dyn Fn(usize) -> f64, cost_to_c: &dyn Fn(usize) -> f64, mut side: f64| -> Option<(Vec<f64>, f64)> {
        let (mut k, mut x, mut cu) = (k0, sw, 0.0);
        let mut path: Vec<f64> = Vec::new();
        while x < c {
            let kn = integrate(sec, x, k, false, u);
            if x + 1 >= first && side.is_nan() {
                side = (kn - at(x + 1)).signum();
                if side == 0.0 {
                    return None;
                }
            } else if x + 1 >= first && (kn - at(x + 1)) * side <= 0.0 {
                let cost = cu + cost(x, k, at(x + 1)) + cost_to_c(x + 1);
                return Some((path.into_iter().chain((x + 1..=c).map(at)).collect(), cost));
            }
            if kn > sec.path.k_hi[x + 1] || kn < link_floor(sec, x + 1) {
                return None;
            }
            cu += cost(x, k, kn);
            path.push(kn);
            k = kn;
            x += 1;
        }
        None
    };
    // t's own arc before a switch at sw (an arc of `arcs` other than `ub` that gives t on the
    // interval before sw but not after), continued from sw until it meets the arc `back` from a
    // corner c at kb (K at c − 1, c − 2, …; `back_cost` its cost from each to c): (sw, K after
    // sw up to the corner, cost from sw to the corner), the cheapest over the switches of t
    // inside the back arc's span (by its gain over t up to the corner)
    let two_arc_head = |t: &[f64], pre: &[f64], c: usize, kb: f64, back: &[f64], back_cost: &[f64], ib: usize, lower_only: bool| -> Option<(usize, Vec<f64>, f64)> {
        let first = c - back.len(); // earliest point of the back arc
        let at = |p: usize| if p == c { kb } else { back[c - 1 - p] };
        let cost_to_c = |p: usize| if p == c { 0.0 } else { back_cost[c - 1 - p] };
        let mut best: Option<(usize, Vec<f64>, f64, f64)> = None; // (sw, head, cost, gain to the corner)
        // (the switch may lie a little before the back arc's earliest point, where that arc
        // leaves the corridor: t's arc continued from it meets the back arc inside its span)
        let near_lower = |w: usize| (t[w] - sec.path.k_lo[w]).abs() <= 1e-4 * t[w].max(1.0) + 1e-6;
        // (and, further back within a link's length of the corner, every point where t leaves
        // a ride of K_l: full regeneration off a plateau's end, then a coast into a corner of
        // K_l whose back coast falls below K_l long before it — where ψ of (4.22) rises on
        // full regeneration a coast before it cannot reach γ_r at the switch, VECTO Regional
        // Delivery at 7674 m with regeneration)
        let lead = first.saturating_sub(TWO_ARC_LEAD).max(1);
        let mut leaves: Vec<usize> = (1..lead).rev().take_while(|&sw| sec.s(c) - sec.s(sw) <= MAX_LINK_M).filter(|&sw| on_lower(t, sw) && on_lower(t, sw - 1) && !on_lower(t, sw + 1)).collect();
        leaves.reverse();
        for sw in leaves.into_iter().chain(lead..c) {
            // (or any free arc leaving K_l at sw, where t rides K_l up to sw: ψ may jump down
            // there, 4.32 with h_K = +1 — full regeneration off the end of a plateau of K_l
            // where v_lo starts to fall faster than the regenerative limit can follow, coasting
            // after it to a corner of K_u ahead: above K_sr ψ only rises through γ_r, so the
            // braking comes first)
            // (`lower_only`: t at K_l to within 10⁻⁴ of it — a coast of the builder's that
            // stays a few hundred joules above a plateau of K_l to its end)
            let leaves_lower = if lower_only { near_lower(sw) && near_lower(sw - 1) } else { on_lower(t, sw) && on_lower(t, sw - 1) };
            if lower_only && !leaves_lower {
                continue;
            }
            for (ia, &ua) in free_arcs.iter().enumerate() {
                if ia == ib {
                    continue;
                }
                // (`lower_only`: only where the arc can first leave K_l — from sw − 1 it would
                // fall below it)
                if lower_only && sw >= 2 && near_lower(sw - 2) && integrate(sec, sw - 1, t[sw - 1], false, ua) >= link_floor(sec, sw) {
                    continue;
                }
                let own = !lower_only && same(integrate(sec, sw - 1, t[sw - 1], false, ua), t[sw]);
                if !(own || leaves_lower) || same(integrate(sec, sw, t[sw], false, ua), t[sw + 1]) {
                    continue;
                }
                let side = if sw >= first { (t[sw] - at(sw)).signum() } else { f64::NAN };
                if side == 0.0 {
                    continue;
                }
                if let Some((head, cost)) = onto_back(sw, t[sw], ua, c, first, &at, &cost_to_c, side) {
                    let gain = pre[c] - pre[sw] - cost;
                    if best.as_ref().is_none_or(|b| gain > b.3) {
                        best = Some((sw, head, cost, gain));
                    }
                }
            }
        }
        best.map(|(sw, head, cost, _)| (sw, head, cost))
    };
    // with regeneration, full regeneration from an earlier point of a coast of t, meeting the
    // coast back from a corner c of K_u (not stopped where it crosses t): where t coasts, then
    // regenerates (switch sw0) and touches K_u on the way to c, an earlier switch passes under
    // that touch — above K_sr ψ of (4.22) rises on full regeneration, so its switch from a
    // coast at γ_r must come where K is still low enough for ψ to fall first: (sw, K after sw
    // up to c, cost from sw to c), the cheapest over the points of t's coast before sw0
    // (`back`, `back_cost`: the coast back from c, K at c − 1, c − 2, … and its cost to c)
    let regen_under = |t: &[f64], pre: &[f64], c: usize, kb: f64, back: &[f64], back_cost: &[f64]| -> Option<(usize, Vec<f64>, f64)> {
        if back.is_empty() {
            return None;
        }
        let first = c - back.len();
        let at = |p: usize| if p == c { kb } else { back[c - 1 - p] };
        let cost_to_c = |p: usize| if p == c { 0.0 } else { back_cost[c - 1 - p] };
        let coasts_into = |x: usize| x >= 1 && same(integrate(sec, x - 1, t[x - 1], false, &coast), t[x]);
        let lo = (1..c).find(|&x| sec.s(c) - sec.s(x) <= MAX_LINK_M).unwrap_or(c);
        // (t's switch may lie inside interval sw0, off the grid: t leaves the coast there
        // downward)
        let sw0 = (lo..c.min(n - 1)).rev().find(|&x| coasts_into(x) && t[x + 1] < integrate(sec, x, t[x], false, &coast) - 1e-6 * t[x + 1].abs().max(1.0) - 1.0)?;
        let mut best: Option<(usize, Vec<f64>, f64, f64)> = None;
        // (every point of the coast up to sw0: from sw0 back while t[sw] is on the coast from
        // sw − 1)
        let candidates = std::iter::successors(Some(sw0), |&sw| (sw > lo && coasts_into(sw)).then(|| sw - 1));
        for sw in candidates {
            if let Some((head, cost)) = onto_back(sw, t[sw], &regen, c, first, &at, &cost_to_c, f64::NAN) {
                let gain = pre[c] - pre[sw] - cost;
                if best.as_ref().is_none_or(|b| gain > b.3) {
                    best = Some((sw, head, cost, gain));
                }
            }
        }
        if cfg!(test) && std::env::var("PMP_TRACE3").is_ok() {
            if let Some(b) = &best {
                eprintln!("regen under c {} sw0 {} best sw {} gain to c {:.1}", sec.s(c), sec.s(sw0), sec.s(b.0), b.3);
            }
        }
        best.map(|(sw, head, cost, _)| (sw, head, cost))
    };
    // a link through a corner: an arc integrated backward from the corner until it crosses t
    // (the switch onto it lies inside the interval where it crosses, off the grid), then an arc
    // forward from the corner until it crosses t again — a touch placed exactly on the corner,
    // which links from grid points reach only to within one interval's change of K
    let corner_links = |t: &[f64], pre: &[f64]| -> Vec<(usize, f64, Vec<f64>)> {
        let arcs = &free_arcs;
        let mut out = Vec::new();
        for &(c, side) in &corners {
            let kb = if side < 0.0 { sec.path.k_lo[c] } else { sec.path.k_hi[c] };
            let gap = (t[c] - kb) * -side; // ≥ 0: t inside the corridor at the corner
            let band = if wide { (CORNER_BAND * kb).max(sec.path.k_hi[c] - sec.path.k_lo[c]) } else { CORNER_BAND * kb };
            if gap < -1e-6 * kb.max(1.0) || gap > band.max(1.0) {
                continue;
            }
            // the arc `ub` backward from the corner until it crosses t: (the crossing's start
            // point, K at c − 1, c − 2, … on the arc, its cost from each of those to c, its cost
            // from the start); with `ride`, where it would fall below K_l it rides K_l backward
            // instead (partial power holding K_l, 4.25) until it meets t there; with `through`
            // it does not stop where it crosses t (only where it leaves the corridor)
            let back_arc = |ub: &dyn Fn(f64) -> f64, ride: bool, through: bool| {
                let (mut k, mut w, mut cb) = (kb, c, 0.0);
                let mut back: Vec<f64> = Vec::new();
                let mut back_cost: Vec<f64> = Vec::new();
                // (the corner off t — a tangency point below a coast that passes over it — is on
                // its own side of t already: an arc that crosses t within the first interval
                // back switches inside it)
                let d0 = kb - t[c];
                let (mut start, mut above) = (None, if d0.abs() > 1e-9 * kb.abs().max(1.0) + 1e-6 { d0.signum() } else { 0.0 });
                while w > 0 && sec.s(c) - sec.s(w - 1) <= MAX_LINK_M {
                    let mut kp = integrate(sec, w - 1, k, true, ub);
                    let riding = ride && kp < link_floor(sec, w - 1);
                    if riding {
                        kp = sec.path.k_lo[w - 1];
                    }
                    // the side of t the arc leaves it on (going backward), then where it crosses
                    let d = kp - t[w - 1];
                    if above == 0.0 && d.abs() > 1e-9 * kp.abs().max(1.0) + 1e-6 {
                        above = d.signum();
                    }
                    let meets = riding && t[w - 1] <= kp * (1.0 + 1e-9) + 1e-6;
                    if !through && (meets || (above != 0.0 && d * above <= 0.0)) {
                        cb += cost(w - 1, t[w - 1], k);
                        start = Some(w - 1);
                        break;
                    }
                    if kp > sec.path.k_hi[w - 1] || kp < link_floor(sec, w - 1) {
                        break;
                    }
                    cb += cost(w - 1, kp, k);
                    back.push(kp);
                    back_cost.push(cb);
                    k = kp;
                    w -= 1;
                }
                (start, back, back_cost, cb)
            };
            // K after the start up to the corner, from a back arc
            let head_of = |back: &[f64]| back.iter().rev().copied().chain([kb]).collect::<Vec<f64>>();
            for (ib, ub) in arcs.iter().enumerate() {
                let (start, back, back_cost, cb) = back_arc(*ub, false, false);
                // (an arc back from the corner that meets t on a stretch where t rides K_l may
                // also be met by a free arc leaving K_l earlier, at the point where K_l starts
                // to fall faster than it: full regeneration off a plateau of K_l, then the
                // coast back from a corner of K_u — above K_sr the braking comes first)
                // (each head with whether it brakes first, for the tie of TIE_J)
                let lower_head = if start.is_some() { two_arc_head(t, pre, c, kb, &back, &back_cost, ib, true) } else { None };
                let under = if sec.regen && side > 0.0 && ib == 1 {
                    let (_, through, through_cost, _) = back_arc(*ub, false, true);
                    regen_under(t, pre, c, kb, &through, &through_cost)
                } else {
                    None
                };
                let heads = lower_head.map(|h| (h, true)).into_iter().chain(under.map(|h| (h, false))).chain(match start {
                    Some(we) => Some((we, head_of(&back), cb)),
                    // an arc back from the corner that never meets t runs beside t's arc after
                    // a switch (full power from a coast that switched too early, arriving above
                    // the corner): t's arc before that switch, continued past it until it meets
                    // the arc from the corner, is the link (the switch inside that interval);
                    // or it falls below K_l first, which t rides before it (full power on a
                    // climb from a plateau of K_l that partial power holds for a while): the
                    // link rides K_l up to where the arc leaves it
                    None => match two_arc_head(t, pre, c, kb, &back, &back_cost, ib, false) {
                        Some(x) => Some(x),
                        None => match back_arc(*ub, true, false) {
                            (Some(we), back, _, cb) => Some((we, head_of(&back), cb)),
                            _ => None,
                        },
                    },
                }.map(|h| (h, false)));
                for ((we, head, cb), braking_first) in heads {
                    // (full power also held on the anchor path where it reaches it: a run-up
                    // that touches a corner of K_u at the foot of a climb and rejoins the
                    // partial-power arc at its top)
                    let forward = arcs.iter().map(|&uf| (uf, None)).chain(wide.then_some((&full as &dyn Fn(f64) -> f64, Some(Hold::Anchor))));
                    for (uf, hold) in forward {
                        let (tail, end, cf, closed) = follow(t, we, c, kb, side, uf, hold);
                        if !closed {
                            continue;
                        }
                        let gain = pre[end] - pre[we] - cb - cf;
                        if cfg!(test) && std::env::var("PMP_TRACE3").is_ok() {
                            eprintln!("corner link c {} side {} we {} end {} gain {:.1} closed {}", sec.s(c), side, sec.s(we), sec.s(end.min(n - 1)), gain, closed);
                        }
                        if gain > 1.0 {
                            // (gains within TIE_J of each other are one cost to the grid's
                            // resolution: the braking-first link wins the tie)
                            let bonus = if braking_first { TIE_J } else { 0.0 };
                            out.push((we, gain + bonus, head.iter().chain(&tail).copied().collect()));
                        }
                    }
                }
            }
        }
        out
    };
    // a round's candidates: the links of every start (kept between rounds where t did not change
    // over what they read) with the round's corner links merged in
    let merged = |links: &[(Vec<(f64, Vec<f64>)>, usize)], corner: Vec<(usize, f64, Vec<f64>)>| {
        let mut cand: Vec<Vec<(f64, Vec<f64>)>> = links.iter().map(|l| l.0.clone()).collect();
        for (we, gain, path) in corner {
            keep_link(&mut cand[we], gain, path, wide);
        }
        cand
    };
    let mut pre = prefix(t);
    let mut links: Vec<(Vec<(f64, Vec<f64>)>, usize)> = (0..n - 1).map(|we| best_link(t, &pre, we)).collect();
    let mut cand = merged(&links, corner_links(t, &pre));
    for _round in 0..64 {
        // the links of a round: the non-overlapping set of candidates with the largest total
        // gain (their gains add: each replaces t on its own stretch [we, end)); taking the
        // best first instead let one long link block two shorter ones that gain more together
        // (a plateau held on K_u above K_s to the foot of a climb, against the corner run-up
        // to K_u there plus the coast onto K_s: benchmark corridor, section 3)
        let mut all: Vec<(usize, usize, f64, usize)> = Vec::new(); // (we, end, gain, index)
        for (we, c) in cand.iter().enumerate() {
            for (i, (gain, p)) in c.iter().enumerate() {
                all.push((we, we + p.len() + 1, *gain, i));
            }
        }
        if all.is_empty() {
            break;
        }
        let taken_links = if wide { best_schedule(&mut all) } else { greedy_schedule(&mut all) };
        let mut taken: Vec<(usize, usize)> = Vec::new();
        for (we, end, gain, i) in taken_links {
            let p = std::mem::take(&mut cand[we][i].1);
            taken.push((we, end));
            if cfg!(test) && std::env::var("PMP_TRACE").is_ok() { eprintln!("LINK round {_round} we {} end {} gain {:.1} k0 {:.0} kmid {:.0}", sec.s(we), sec.s(end.min(n - 1)), gain, t[we], p[p.len() / 2]); }
            for (x, kv) in p.into_iter().enumerate() {
                t[we + 1 + x] = kv;
            }
        }
        // only links that read t where a taken link changed it (we + 1..end) can have changed
        pre = prefix(t);
        upper_coasts.borrow_mut().fill(None);
        for (we, l) in links.iter_mut().enumerate() {
            if taken.iter().any(|&(a, b)| a < l.1 && b > we) {
                *l = best_link(t, &pre, we);
            }
        }
        cand = merged(&links, corner_links(t, &pre));
    }
}

/// Gains of two links closer than this (J) are one cost to the resolution of the links (the
/// least gain a link must make, [`keep_link`]).
const TIE_J: f64 = 1.0;

/// Most candidate links kept per start point of [`local_links`].
const LINKS_PER_START: usize = 8;

/// Offers a link (gain, K after its start up to its rejoin point exclusive) to the candidates
/// of one start point. Kept are those that gain more than 1 J and that no other link from the
/// same point dominates (rejoining no later with at least the same gain): the scheduling of a
/// round needs the short links beside the long ones (at most [`LINKS_PER_START`], the longest
/// dropped first). Without `many`, only the link with the largest gain is kept.
fn keep_link(c: &mut Vec<(f64, Vec<f64>)>, gain: f64, path: Vec<f64>, many: bool) {
    if !many {
        if gain > 1.0 && c.first().is_none_or(|x| gain > x.0) {
            *c = vec![(gain, path)];
        }
        return;
    }
    if gain <= 1.0 || c.iter().any(|x| x.1.len() <= path.len() && x.0 >= gain) {
        return;
    }
    c.retain(|x| !(x.1.len() >= path.len() && x.0 <= gain));
    let at = c.iter().position(|x| x.1.len() > path.len()).unwrap_or(c.len());
    c.insert(at, (gain, path));
    c.truncate(LINKS_PER_START);
}

/// The links of a round taken best first: by gain, each unless it overlaps one taken before.
fn greedy_schedule(links: &mut [(usize, usize, f64, usize)]) -> Vec<(usize, usize, f64, usize)> {
    links.sort_by(|a, b| b.2.total_cmp(&a.2));
    let mut out: Vec<(usize, usize, f64, usize)> = Vec::new();
    for &l in links.iter() {
        if !out.iter().any(|&(a, b, ..)| l.0 < b && a < l.1) {
            out.push(l);
        }
    }
    out
}

/// Weighted interval scheduling: of links (start, end, gain, index) over half-open stretches
/// [start, end), the non-overlapping set with the largest total gain (sorted by end,
/// dynamic programming over the last compatible link). Returns the set in order.
fn best_schedule(links: &mut [(usize, usize, f64, usize)]) -> Vec<(usize, usize, f64, usize)> {
    links.sort_by(|a, b| a.1.cmp(&b.1).then(b.2.total_cmp(&a.2)));
    let m = links.len();
    // best[i]: the largest total over the first i links; prev[i]: links ending at or before
    // the start of link i
    let mut best = vec![0.0f64; m + 1];
    let mut prev = vec![0usize; m];
    for i in 0..m {
        prev[i] = links[..i].partition_point(|x| x.1 <= links[i].0);
        best[i + 1] = best[i].max(links[i].2 + best[prev[i]]);
    }
    let mut out = Vec::new();
    let mut i = m;
    while i > 0 {
        if best[i] > best[i - 1] {
            out.push(links[i - 1]);
            i = prev[i - 1];
        } else {
            i -= 1;
        }
    }
    out.reverse();
    out
}

/// The least and largest value of a force limit f(K) (P/v-shaped: F_t,max, F_br,max) over an
/// interval from K_a to K_b with mean K̄: a control held at the limit all along has a mean
/// between the two (K is monotone inside an interval), not necessarily f(K̄): f is convex in K
/// where P/v binds, and at low speed K changes by a large fraction over one interval.
fn limit_range(f: impl Fn(f64) -> f64, ka: f64, kb: f64, kbar: f64) -> (f64, f64) {
    let v = [f(ka), f(kb), f(kbar)];
    (v.iter().copied().fold(f64::INFINITY, f64::min), v.iter().copied().fold(0.0, f64::max))
}

/// Regimes of the intervals lo..hi from their mean controls.
fn relabel(sec: &Section, b: &mut Built, lo: usize, hi: usize) {
    let n = sec.n();
    for w in lo..(hi + 1).min(n - 1) {
        let x = interval(sec.c, sec.i0 + w, sec.i0 + w + 1, sec.slopes[w], b.k[w], b.k[w + 1], sec.force, sec.beta, sec.regen);
        let tol = 1e-3 * sec.force.f_t_max_n;
        // a control held at a K-dependent limit (P/v) has a mean within the limit's range over
        // the interval ([`limit_range`])
        let (ft_least, _) = limit_range(|k| sec.force.max_tractive_force(k), b.k[w], b.k[w + 1], x.kbar);
        let (r_least, r_most) = if sec.regen { limit_range(|k| sec.force.max_regen_force(k), b.k[w], b.k[w + 1], x.kbar) } else { (0.0, 0.0) };
        let brake = -(x.fbr + x.fbl);
        // braking at a limit along K_u (both ends on it) is a partial arc on the bound, whose
        // label is the end of the limit's band and whose multiplier carries ψ, as on any
        // braking arc of K_u: F_b,max where K_u is the braking curve that reaches a steeper
        // drop of the corridor's bound ([`super::classify_path`]), and regeneration whose mean
        // lies within the range of its P/v limit over the interval (K_u into a stop)
        let on_upper = tight(b.k[w], sec.path.k_hi[w]) && tight(b.k[w + 1], sec.path.k_hi[w + 1]);
        // (friction along K_l beyond the regenerative limit's range is partial braking on it
        // however small: a coast that meets K_l at its peak on a descent regenerative braking
        // cannot hold, where the first interval on K_l needs 8 N of friction, closes with ψ
        // jumping down to 0 there, 4.32, not at γ_r as a switch to full regeneration would)
        let on_lower = tight(b.k[w], sec.path.k_lo[w]) && tight(b.k[w + 1], sec.path.k_lo[w + 1]);
        let tol_friction = if on_lower { 1.0 } else { tol };
        b.regime[w] = if x.ft > tol {
            if x.ft >= ft_least - tol { Regime::FullPower } else { Regime::PartialPower }
        } else if brake > r_most + tol_friction {
            if brake >= sec.force.f_b_max_n - tol && !on_upper { Regime::FullBraking } else { Regime::PartialBraking }
        } else if brake > tol {
            if brake >= r_least - tol && !on_upper { Regime::FullRegen } else { Regime::PartialRegen }
        } else {
            Regime::Coasting
        };
    }
    // a junction interval — from off the bounds onto one or back, with a partial arc's force
    // only because the link meets the bound inside the interval — belongs to the bang arc it
    // closes (ψ there is that arc's, 4.32 applies at the bound point)
    let on = |w: usize| bound_side(sec, b.k[w], w) != 0.0;
    // on the anchor of a partial arc: a bound, or the stabilisation energy off the bounds
    // (K_s of 4.25 for partial power, K_sr for partial regeneration: the builder holds them
    // exactly)
    let anchored = |w: usize, r: Regime| {
        let beta = sec.beta.at(sec.i0 + w);
        let ks = match r {
            Regime::PartialPower => super::stabilisation_energy(sec.force, beta),
            Regime::PartialRegen => super::stabilisation_regen_energy(sec.force, beta),
            _ => f64::NAN,
        };
        on(w) || (b.k[w] - ks).abs() <= 1e-6 * ks
    };
    // (not the last interval into a stop: an arc that meets K_u's braking curve inside it
    // brakes along K_u from there, a partial arc whose label closes the arc before it — the
    // stop itself, where ψ is free, would close nothing)
    let into_stop = |w: usize| w + 2 == n && sec.path.k_hi[n - 1] <= 0.0;
    // partial power off its anchor at both ends of an interval is no partial arc (4.25–4.27):
    // full power switches inside it, to or from a coast, next to a junction onto the anchor
    // (full power past a step of K_s up, a metre of coasting and full power back onto it)
    // (and so is partial regeneration off K_u and K_sr, 4.29: a coast switches to full
    // regeneration inside the interval, or back, and the interval carries the arc before the
    // switch, which [`split`] splits (a coast off K_u into full regeneration that meets K_u's
    // fall into a stop, switching 1.5 m after it left K_u, in a crawl at a high β))
    for w in lo.max(1)..(hi + 1).min(n - 2) {
        if b.regime[w] == Regime::PartialPower && !anchored(w, Regime::PartialPower) && !anchored(w + 1, Regime::PartialPower) {
            b.regime[w] = Regime::FullPower;
        }
        if b.regime[w] == Regime::PartialRegen && !anchored(w, Regime::PartialRegen) && !anchored(w + 1, Regime::PartialRegen) {
            match b.regime[w + 1] {
                Regime::FullRegen => b.regime[w] = Regime::Coasting,
                Regime::Coasting => b.regime[w] = Regime::FullRegen,
                _ => {}
            }
        }
    }
    for w in lo..(hi + 1).min(n - 1) {
        if !is_bang(b.regime[w]) && !into_stop(w) && anchored(w, b.regime[w]) != anchored(w + 1, b.regime[w]) {
            let prev = (w > 0 && is_bang(b.regime[w - 1])).then(|| b.regime[w - 1]);
            let next = (w + 2 < n && is_bang(b.regime[w + 1])).then(|| b.regime[w + 1]);
            // (leaving a bound that a bang arc rode — full power along K_l, the corridor's own
            // full-power curve — the interval is a switch between that arc and the next, which
            // [`split`] places inside it)
            let rode = w > 0 && prev.is_some() && next.is_some() && on(w - 1) && on(w) && !on(w + 1);
            if let Some(r) = if anchored(w + 1, b.regime[w]) || rode { prev.or(next) } else { next.or(prev) } {
                b.regime[w] = r;
            }
        }
    }
    // a bang arc that meets a bound inside an interval whose start lies within the touch
    // tolerance of the bound (a coast accelerating onto a flat K_u on a downhill, 2·10⁻⁴ below
    // it a metre before the meeting): the interval carries that arc up to the meeting
    // ([`meet`]), not the partial arc on the bound that its mean force suggests
    for w in lo.max(1)..(hi + 1).min(n - 2) {
        let (prev, r) = (b.regime[w - 1], b.regime[w]);
        if !is_bang(prev) || is_bang(r) || psi_label(sec, b.regime[w + 1]).is_none() {
            continue;
        }
        let side = bound_side(sec, b.k[w + 1], w + 1);
        if side == 0.0 || bound_side(sec, b.k[w], w) != side || !strictly_inside(sec, &b.k, w, side) {
            continue;
        }
        b.regime[w] = prev;
        if !meet(sec, &b.k, &b.regime, w).is_some_and(|th| th > 0.0 && th < 1.0) {
            b.regime[w] = r;
        }
    }
    // one interval off the bounds between two bang arcs is below the grid's resolution: a
    // switch inside it (full power to coasting) gives it a partial arc's mean force, and it
    // belongs to the arc before the switch (ψ at its start is in that arc's band); where two
    // links of the same bang arc meet inside it (full regeneration on both sides, the joint
    // slightly off the arc) it belongs to that arc
    for w in lo.max(1)..(hi + 1).min(n - 2) {
        let (prev, next) = (b.regime[w - 1], b.regime[w + 1]);
        if on(w) || on(w + 1) || !is_bang(prev) || !is_bang(next) || b.regime[w] == prev || b.regime[w] == next {
            continue;
        }
        if prev == next || !is_bang(b.regime[w]) {
            b.regime[w] = prev;
        }
    }
    // two links of the same bang arc can also leave two intervals between them (where the
    // first meets the trajectory and where the second leaves it)
    for w in lo.max(1)..(hi + 1).min(n - 3) {
        let (prev, next) = (b.regime[w - 1], b.regime[w + 2]);
        if prev == next && is_bang(prev) && b.regime[w] != prev && b.regime[w + 1] != prev && !(w..w + 3).any(on) {
            b.regime[w] = prev;
            b.regime[w + 1] = prev;
        }
    }
    b.regime[n - 1] = b.regime[n - 2];
}

#[cfg(test)]
mod tests {
    use super::{PSI_TOL, best_schedule, greedy_schedule, keep_link, wrong_sign_regen};
    use crate::force::ForceModel;
    use crate::pmp::{Beta, Built, Regime, Section, SectionStatus, classify_path};

    /// `body` on the one section of a 3 km 2 % descent with regeneration, K_l flat at 8 m/s and
    /// K_u at 12 m/s in the middle kilometre, β of v_s (m/s).
    fn on_descent<T>(v_s: f64, body: impl FnOnce(&Section) -> T) -> T {
        let f = ForceModel::default();
        let c = crate::pmp::tests::corridor(3000.0, 1.0, 10.0, 2.0, 2.0, 2.0, |_| -0.02);
        let slopes = c.grade.iter().map(|&g| f.slope_forces(g)).collect();
        let beta = Beta::Constant(f.beta_for_speed(v_s));
        let path = classify_path(&c, 0, c.len() - 1, &f, &beta, true);
        body(&Section { c: &c, force: &f, beta: &beta, regen: true, i0: 0, path, slopes, h_max: 1.0, tol_s: 1e-3 })
    }

    /// A section's regimes are those of its mean forces inside every arc ([`super::verify`]): K_l
    /// held by regeneration down a 2 % grade at 8 m/s (3.5 kN of braking) labelled a coast, ψ
    /// in the coast's band, is no solution whatever its ψ; labelled by its forces it passes
    /// (K_sr below K_l at v_s = 5 m/s).
    #[test]
    fn a_bang_label_on_a_stretch_of_another_regime_is_no_solution() {
        on_descent(5.0, |sec| {
            let n = sec.n();
            let k: Vec<f64> = sec.path.k_lo.clone();
            let mut b = Built { k, psi: vec![sec.force.gamma_r; n], regime: vec![Regime::Coasting; n], links: 0, status: SectionStatus::Solved };
            super::relabel(sec, &mut b, 0, n - 1);
            assert!((1000..2000).all(|w| b.regime[w] == Regime::PartialRegen));
            let by_force = super::verify(sec, &b);
            for w in 1000..2000 {
                b.regime[w] = Regime::Coasting;
                b.psi[w] = 0.8;
            }
            let (res, w) = super::verify(sec, &b).expect("a coast label over a regenerative ride of K_l");
            assert!(res == 1.0 && (1001..1999).contains(&w), "{res} at {w}; by the forces {by_force:?}");
            assert!(by_force.is_none_or(|(_, w)| !(1000..2000).contains(&w)), "{by_force:?}");
        });
    }

    /// Partial regeneration held on a bound is an extremal only where its multiplier has the
    /// sign of (4.29): on K_l at or above K_sr (4.29c), on K_u at or below it (4.29a). On a 3 km
    /// 2 % descent between a flat K_l at 8 m/s and K_u at 12 m/s, a ride of either bound by
    /// partial regeneration is judged against K_sr of two β: v_s = 15 m/s puts K_sr above
    /// both bounds (v_sr = v_s γ_r^(−1/3) = 16.9 m/s), v_s = 5 m/s below both (5.6 m/s).
    #[test]
    fn partial_regeneration_on_a_bound_needs_the_multiplier_sign_of_4_29() {
        let f = ForceModel::default();
        let judge = |v_s: f64, upper: bool| {
            on_descent(v_s, |sec| {
                let n = sec.n();
                // the bound ridden over the middle kilometre, coasting elsewhere (not judged here)
                let ride = |w: usize| (1000..2000).contains(&w);
                let k: Vec<f64> = (0..n).map(|w| if upper { sec.path.k_hi[w] } else { sec.path.k_lo[w] }).collect();
                let regime = (0..n).map(|w| if ride(w) { Regime::PartialRegen } else { Regime::Coasting }).collect();
                let b = Built { k, psi: vec![f.gamma_r; n], regime, links: 0, status: SectionStatus::Solved };
                (wrong_sign_regen(sec, &b), f.speed(b.k[1500]))
            })
        };
        // the free rate r = γ_r ρA_f c_d/m − β √(m/(2K)³) at K of speed v over the kilometre
        // but its two junction intervals
        let held = |v_s: f64, v: f64| {
            let k = f.kinetic_energy(v);
            998.0 * (f.gamma_r * f.air_coeff() - f.beta_for_speed(v_s) * (f.mass_kg / (8.0 * k * k * k)).sqrt())
        };
        // below K_sr on K_l: µ_l = r < 0 over the whole kilometre, ψ held −∫ r ds off
        let (below, v) = judge(15.0, false);
        assert!((v - 8.0).abs() < 1e-9, "{v}");
        let (res, w) = below.expect("a regenerative ride of K_l below K_sr is no extremal");
        let want = -held(15.0, 8.0);
        assert!(want > 10.0 * PSI_TOL && (res - want).abs() < 1e-9 * want && w == 1998, "{res} vs {want} at {w}");
        // above K_sr on K_l, below it on K_u: the signs of (4.29c) and (4.29a)
        assert!(judge(5.0, false).0.is_none());
        let (fine, v) = judge(15.0, true);
        assert!(fine.is_none() && (v - 12.0).abs() < 1e-9, "{fine:?} at {v} m/s");
        // above K_sr on K_u: µ_u = −r < 0, ψ held ∫ r ds off
        let (res, _) = judge(5.0, true).0.expect("a regenerative ride of K_u above K_sr is no extremal");
        let want = held(5.0, 12.0);
        assert!(want > 10.0 * PSI_TOL && (res - want).abs() < 1e-9 * want, "{res} vs {want}");
    }

    /// One long link gaining 2.85 against two short ones inside it gaining 2.34 and 0.77
    /// (benchmark section 3): best first takes the long one, the schedule the pair; links that
    /// only share an end point do not overlap.
    #[test]
    fn the_best_set_of_links_beats_the_best_link_first() {
        let links = [(2166, 2608, 2.85, 0), (2165, 2168, 2.34, 0), (2528, 2608, 0.77, 0), (2608, 2700, 0.5, 0)];
        let total = |x: &[(usize, usize, f64, usize)]| x.iter().map(|l| l.2).sum::<f64>();
        let g = greedy_schedule(&mut links.clone());
        assert_eq!(g.iter().map(|l| l.0).collect::<Vec<_>>(), vec![2166, 2608]);
        let b = best_schedule(&mut links.clone());
        assert_eq!(b.iter().map(|l| (l.0, l.1)).collect::<Vec<_>>(), vec![(2165, 2168), (2528, 2608), (2608, 2700)]);
        assert!((total(&b) - 3.61).abs() < 1e-12 && total(&b) > total(&g));
        // brute force over every subset: no compatible set gains more
        let mut best = 0.0f64;
        for mask in 0u32..16 {
            let set: Vec<_> = (0..4).filter(|i| mask & (1 << i) != 0).map(|i| links[i]).collect();
            let clash = set.iter().enumerate().any(|(i, a)| set[i + 1..].iter().any(|b| a.0 < b.1 && b.0 < a.1));
            if !clash {
                best = best.max(total(&set));
            }
        }
        assert!((best - total(&b)).abs() < 1e-12);
    }

    /// Candidates from one start point: a link that rejoins no earlier and gains no more than
    /// another is dropped; without `many` only the best is kept.
    #[test]
    fn only_undominated_links_are_kept() {
        let mut c = Vec::new();
        keep_link(&mut c, 100.0, vec![0.0; 10], true);
        keep_link(&mut c, 50.0, vec![0.0; 3], true);
        keep_link(&mut c, 40.0, vec![0.0; 5], true); // longer than the 50 and gains less
        keep_link(&mut c, 0.5, vec![0.0; 1], true); // gains less than 1 J
        keep_link(&mut c, 120.0, vec![0.0; 12], true);
        assert_eq!(c.iter().map(|x| (x.0, x.1.len())).collect::<Vec<_>>(), vec![(50.0, 3), (100.0, 10), (120.0, 12)]);
        keep_link(&mut c, 110.0, vec![0.0; 2], true); // dominates all but the 120
        assert_eq!(c.iter().map(|x| (x.0, x.1.len())).collect::<Vec<_>>(), vec![(110.0, 2), (120.0, 12)]);
        let mut one = Vec::new();
        for (g, l) in [(10.0, 4), (30.0, 9), (20.0, 2)] {
            keep_link(&mut one, g, vec![0.0; l], false);
        }
        assert_eq!(one.iter().map(|x| (x.0, x.1.len())).collect::<Vec<_>>(), vec![(30.0, 9)]);
    }
}
