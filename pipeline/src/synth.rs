//! Synthetic fleet with a known deceleration table (issue 2, point 6): trucks drive the VECTO
//! mission cycles with a simple driver model, and every deceleration's rate is drawn from a
//! ground-truth table N(dµ(v1, v2), Σ(v1, v2)) that is written next to the logs, so the chapter 3
//! pipeline (filter → detect → aggregate, thesis eqs. 3.1–3.5) can be checked end to end.
//!
//! Driver and vehicle (per vehicle: mass 15–40 t, rated power 250–450 kW):
//! - **Target speed**: the VECTO cycle's `<v>` (km/h) over distance, sections shorter than
//!   [`SynthSettings::min_section_m`] merged into their predecessor; the driver holds 2.5 km/h
//!   below the target so cruise speeds sit in the middle of a 5 km/h bin.
//! - **Acceleration** within the power: a = min(a_max, η·P/(m·v) − (F_roll + F_air + F_grade)/m)
//!   with a_max = 1.0 m/s², c_r = 0.006, c_d·A = 5.5 m², η = 0.9, at least 0.05 m/s² (the model
//!   truck always makes progress so uphill slow-downs never pose as decelerations).
//! - **Cruise**: the held speed plus a smooth fluctuation (two sinusoids, ≤ 0.08 m/s), faded in
//!   over 10 s after each transition so the speed stays continuous.
//! - **Deceleration**: towards the next lower target (or a stop, or a random traffic slow-down of
//!   ≥ 2 bins, [`SynthSettings::traffic_per_km`]) at a *constant* rate
//!   a = dµ(b1, b2) + Σ(b1, b2)·z, z ~ N(0, 1) drawn once per event, b1/b2 the bins of the speed
//!   at brake onset and of the end speed; braking starts so that the target is reached at the
//!   section start. Constant rate between the corners matters: the detector measures between
//!   10 % and 90 % of the drop of the *filtered* speed, and a zero-phase filter reproduces a
//!   ramp exactly away from its corners, so the detector recovers the drawn rate.
//! - **Stops**: VECTO stop time (≥ 2 s) plus 0–10 s.
//! - **Sensor**: Gaussian noise [`SynthSettings::noise_mps`] while moving, 1/256 km/h CAN
//!   quantisation, exact zeros at standstill, dropouts (runs of 1–10 missing samples), exact
//!   duplicate samples (same timestamp, as a logger re-sending).
//!
//! Ground truth ([`truth_dmu_sigma`]): with c1, c2 the bin centres in km/h,
//! dµ = 0.25 + 0.004·c1 + 0.003·(c1 − c2) m/s² and Σ = 0.02 + 0.15·dµ m/s² — smooth in both
//! speeds, between 0.33 and 0.83 m/s², σ/µ ≈ 0.2 so draws below 0.05 m/s² (redrawn) have
//! probability < 1e-6.
//!
//! Determinism: a self-written xoshiro256** generator seeded with splitmix64 from
//! (seed, vehicle index), Box–Muller normals; vehicles are independent streams, so the output
//! does not depend on thread scheduling.

use crate::{Error, Result};
use std::path::Path;

/// Synthetic fleet settings (defaults are the `corridor synth-fleet` defaults).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SynthSettings {
    /// Number of vehicles.
    pub vehicles: u32,
    /// Driving hours per vehicle.
    pub hours: f64,
    /// Logging rate, Hz.
    pub rate_hz: f64,
    /// PRNG seed.
    pub seed: u64,
    /// Sensor noise σ while moving, m/s.
    pub noise_mps: f64,
    /// Per-sample probability that a dropout (1–10 missing samples) starts.
    pub dropout_prob: f64,
    /// Per-sample probability of an exact duplicate sample.
    pub duplicate_prob: f64,
    /// Random traffic slow-downs per km of cruising above 30 km/h.
    pub traffic_per_km: f64,
    /// Target-speed sections shorter than this are merged into the previous one, m.
    pub min_section_m: f64,
    /// Driving hours per vehicle-day (one Parquet file per vehicle-day).
    pub day_hours: f64,
    /// First day, µs since the epoch (default 2024-01-01T00:00:00Z).
    pub start_us: i64,
}

impl Default for SynthSettings {
    fn default() -> Self {
        SynthSettings {
            vehicles: 10,
            hours: 1.0,
            rate_hz: 20.0,
            seed: 1,
            noise_mps: 0.02,
            dropout_prob: 0.002,
            duplicate_prob: 0.001,
            traffic_per_km: 0.4,
            min_section_m: 200.0,
            day_hours: 10.0,
            start_us: 1_704_067_200_000_000,
        }
    }
}

impl SynthSettings {
    /// Rejects settings that cannot produce a fleet.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: &str| Err(Error::Usage(format!("synth-fleet: {m}")));
        if self.vehicles == 0 {
            return bad("--vehicles must be ≥ 1");
        }
        if !(self.hours > 0.0 && self.hours.is_finite()) {
            return bad("--hours must be > 0");
        }
        if !(self.rate_hz >= 1.0 && self.rate_hz <= 1000.0) {
            return bad("--rate-hz must be in [1, 1000]");
        }
        if !(0.0..0.1).contains(&self.dropout_prob) || !(0.0..0.1).contains(&self.duplicate_prob) {
            return bad("dropout and duplicate probabilities must be in [0, 0.1)");
        }
        if !(self.noise_mps >= 0.0 && self.noise_mps < 1.0) {
            return bad("noise must be in [0, 1) m/s");
        }
        if !(self.day_hours > 0.0 && self.day_hours <= 24.0) {
            return bad("day hours must be in (0, 24]");
        }
        Ok(())
    }
}

/// Bin width and top speed of the truth table (the thesis binning), km/h.
pub const BIN_KMH: f64 = 5.0;
/// Speeds at or above this fall into the top bin, km/h.
pub const TOP_KMH: f64 = 90.0;

/// Bin index of a speed (m/s) with the thesis binning.
pub fn bin_of(v_mps: f64) -> u32 {
    let n = (TOP_KMH / BIN_KMH) as u32;
    (((v_mps * 3.6).max(0.0) / BIN_KMH).floor() as u32).min(n - 1)
}

/// Ground-truth (dµ, Σ) in m/s² for a bin pair (see the module docs).
pub fn truth_dmu_sigma(bin1: u32, bin2: u32) -> (f64, f64) {
    let c1 = (f64::from(bin1) + 0.5) * BIN_KMH;
    let c2 = (f64::from(bin2) + 0.5) * BIN_KMH;
    let mu = 0.25 + 0.004 * c1 + 0.003 * (c1 - c2);
    (mu, 0.02 + 0.15 * mu)
}

// ---------------------------------------------------------------- PRNG

/// splitmix64 step (seeding).
fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// xoshiro256** with Box–Muller normals.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
    spare: Option<f64>,
}

impl Rng {
    /// Seeds from two words (seed, stream) through splitmix64.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut x = seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03);
        Rng { s: [splitmix64(&mut x), splitmix64(&mut x), splitmix64(&mut x), splitmix64(&mut x)], spare: None }
    }
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let r = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        r
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
    /// Uniform integer in [a, b] (inclusive).
    pub fn int(&mut self, a: u32, b: u32) -> u32 {
        a + (self.uniform() * f64::from(b - a + 1)).floor().min(f64::from(b - a)) as u32
    }
    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

// ---------------------------------------------------------------- VECTO cycles

/// A distance-based VECTO mission cycle (`<s>,<v>,<grad>,<stop>`).
#[derive(Debug, Clone, PartialEq)]
pub struct VectoCycle {
    /// Cycle name (file stem).
    pub name: String,
    /// Row distance, m.
    pub s_m: Vec<f64>,
    /// Target speed from this row on, km/h.
    pub v_kmh: Vec<f64>,
    /// Road gradient, %.
    pub grade_pct: Vec<f64>,
    /// Stop time at this row, s.
    pub stop_s: Vec<f64>,
}

/// Parses a VECTO `.vdri` driving cycle (header line `<s>,<v>,<grad>,<stop>`, `#` comments).
pub fn read_vecto(path: &Path) -> Result<VectoCycle> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut c = VectoCycle { name, s_m: vec![], v_kmh: vec![], grade_pct: vec![], stop_s: vec![] };
    let bad = |line: usize, why: &str| Error::Rejected { path: path.into(), reason: format!("line {line}: {why}") };
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') || l.starts_with('<') {
            continue;
        }
        let f: Vec<f64> = l
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| bad(i + 1, "expected numbers `s,v,grad,stop`"))?;
        if f.len() < 4 {
            return Err(bad(i + 1, "expected 4 columns `s,v,grad,stop`"));
        }
        if c.s_m.last().is_some_and(|&s| f[0] < s) {
            return Err(bad(i + 1, "distance decreases"));
        }
        c.s_m.push(f[0]);
        c.v_kmh.push(f[1].max(0.0));
        c.grade_pct.push(f[2]);
        c.stop_s.push(f[3].max(0.0));
    }
    if c.s_m.len() < 2 {
        return Err(Error::Rejected { path: path.into(), reason: "fewer than 2 rows".into() });
    }
    Ok(c)
}

/// One constant-target section of the driver's plan.
#[derive(Debug, Clone, PartialEq)]
struct Section {
    s0_m: f64,
    /// Held speed, m/s (target − 2.5 km/h, or 0 for a stop).
    v_mps: f64,
    /// Stop time at the section start (only for stops), s.
    stop_s: f64,
}

/// Builds the driver's plan: constant sections, stops as zero-speed sections of zero length.
fn plan(c: &VectoCycle, min_section_m: f64) -> Vec<Section> {
    let mut out: Vec<Section> = Vec::new();
    for i in 0..c.s_m.len() {
        let stop = c.stop_s[i] > 0.0 || c.v_kmh[i] <= 0.0;
        let v = if stop { 0.0 } else { ((c.v_kmh[i] - 2.5).max(2.5)) / 3.6 };
        if stop {
            out.push(Section { s0_m: c.s_m[i], v_mps: 0.0, stop_s: c.stop_s[i].max(2.0) });
            continue;
        }
        match out.last_mut() {
            Some(last) if last.v_mps > 0.0 && (last.v_mps - v).abs() < 1e-9 => {}
            Some(last) if last.v_mps > 0.0 && c.s_m[i] - last.s0_m < min_section_m => {
                // The previous section is too short to be driven: replace its speed.
                last.v_mps = v;
            }
            _ => out.push(Section { s0_m: c.s_m[i], v_mps: v, stop_s: 0.0 }),
        }
    }
    out
}

/// One simulated vehicle.
#[derive(Debug, Clone, Copy)]
struct Truck {
    mass_kg: f64,
    power_w: f64,
}

impl Truck {
    fn accel(&self, v: f64, grade_pct: f64) -> f64 {
        let g = corridor_optimizer::G_MPS2;
        let theta = (grade_pct / 100.0).atan();
        let f_res = self.mass_kg * g * (0.006 * theta.cos() + theta.sin()) + 0.5 * 1.2 * 5.5 * v * v;
        let a = 0.9 * self.power_w / (self.mass_kg * v.max(2.0)) - f_res / self.mass_kg;
        a.clamp(0.05, 1.0)
    }
}

/// Running moments of drawn rates per bin pair (for the truth table's diagnostics).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Drawn {
    /// Number of decelerations drawn.
    pub count: u64,
    /// Sum of rates.
    pub sum: f64,
    /// Sum of squared rates.
    pub sum_sq: f64,
}

/// Drawn-rate moments, indexed `[bin1][bin2]`.
pub type DrawnTable = Vec<Vec<Drawn>>;

fn new_drawn() -> DrawnTable {
    let n = (TOP_KMH / BIN_KMH) as usize;
    vec![vec![Drawn::default(); n]; n]
}

/// One synthetic trip's samples.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthTrip {
    /// Trip identifier.
    pub trip_id: String,
    /// Sample times, µs since the epoch.
    pub ts_us: Vec<i64>,
    /// Logged speed, m/s (noisy, quantised).
    pub speed_mps: Vec<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Drive,
    Brake { v2: f64, a: f64, hold_s: f64 },
    Hold { until_s: f64 },
    Stopped { until_s: f64 },
}

/// Simulates one run of `cycle` starting at `t0_us`, at most `max_s` seconds long.
#[allow(clippy::too_many_arguments)]
fn simulate(cycle: &VectoCycle, sections: &[Section], truck: Truck, set: &SynthSettings, rng: &mut Rng, t0_us: i64, max_s: f64, drawn: &mut DrawnTable, events: &mut Vec<f64>) -> (Vec<i64>, Vec<f64>) {
    let dt = 1.0 / set.rate_hz;
    let s_end = *cycle.s_m.last().unwrap_or(&0.0);
    let (mut s, mut v, mut t) = (0.0f64, 0.0f64, 0.0f64);
    let mut sec = 0usize; // index of the current section
    let mut row = 0usize; // VECTO row for the gradient
    let mut mode = Mode::Stopped { until_s: sections.first().map_or(2.0, |x| x.stop_s) };
    if sections.first().is_some_and(|x| x.v_mps > 0.0) {
        mode = Mode::Drive;
    }
    let mut fade_t0 = 0.0f64; // time of the last transition (fluctuation fade-in)
    let (ph1, ph2) = (rng.range(0.0, 6.283), rng.range(0.0, 6.283));
    let (amp1, amp2) = (rng.range(0.02, 0.05), rng.range(0.01, 0.03));
    let mut z_next = rng.normal(); // standard normal of the next planned deceleration
    let mut traffic_v: Option<f64> = None; // traffic slow-down target while active
    let mut ts = Vec::with_capacity((max_s.min(4.0 * 3600.0) * set.rate_hz) as usize);
    let mut vs = Vec::with_capacity(ts.capacity());
    let mut dropout = 0u32;
    let mut k: i64 = 0;
    while s < s_end && t < max_s {
        while sec + 1 < sections.len() && sections[sec + 1].s0_m <= s {
            sec += 1;
            if sections[sec].v_mps == 0.0 && mode == Mode::Drive && v < 1.0 {
                // Crawled onto a stop point without a braking event: stop here.
                mode = Mode::Stopped { until_s: t + sections[sec].stop_s };
            }
        }
        while row + 1 < cycle.s_m.len() && cycle.s_m[row + 1] <= s {
            row += 1;
        }
        let v_set = traffic_v.unwrap_or(sections[sec].v_mps);
        match mode {
            Mode::Stopped { until_s } => {
                v = 0.0;
                if t >= until_s && s_end - s < 5.0 {
                    // The final stop of the cycle: the trip ends here (otherwise the driver
                    // would creep stop-and-go towards s_end until the day is over).
                    break;
                }
                if t >= until_s {
                    mode = Mode::Drive;
                    fade_t0 = t;
                    // Leave the stop point: the next section.
                    if sections[sec].v_mps == 0.0 && sec + 1 < sections.len() {
                        sec += 1;
                    }
                }
            }
            Mode::Hold { until_s } => {
                v = v_set;
                if t >= until_s {
                    traffic_v = None;
                    mode = Mode::Drive;
                    fade_t0 = t;
                }
            }
            Mode::Brake { v2, a, hold_s } => {
                v -= a * dt;
                if v <= v2 {
                    v = v2;
                    fade_t0 = t;
                    mode = if v2 == 0.0 {
                        Mode::Stopped { until_s: t + hold_s + rng.range(0.0, 10.0) }
                    } else if traffic_v.is_some() {
                        Mode::Hold { until_s: t + hold_s }
                    } else {
                        Mode::Drive
                    };
                }
            }
            Mode::Drive => {
                // Next lower target ahead: the first later section with a lower speed.
                let next = sections[sec + 1..].iter().take_while(|x| x.s0_m < s + 3000.0).find(|x| x.v_mps < v - 0.3);
                let fluct = ((t - fade_t0) / 10.0).clamp(0.0, 1.0) * (amp1 * (0.21 * t + ph1).sin() + amp2 * (0.53 * t + ph2).sin());
                let mut braking = false;
                if let Some(nx) = next {
                    let b1 = bin_of(v);
                    let b2 = bin_of(nx.v_mps);
                    let a = draw_rate(b1, b2, z_next);
                    let d = (v * v - nx.v_mps * nx.v_mps) / (2.0 * a);
                    if s + d >= nx.s0_m {
                        record(drawn, b1, b2, a);
                        events.push(a);
                        z_next = rng.normal();
                        mode = Mode::Brake { v2: nx.v_mps, a, hold_s: nx.stop_s };
                        braking = true;
                        v -= a * dt;
                    }
                }
                if !braking {
                    let cruise = v_set + fluct;
                    if v < cruise - 1e-9 {
                        v = (v + truck.accel(v, cycle.grade_pct[row]) * dt).min(cruise);
                        if v >= cruise {
                            fade_t0 = t;
                        }
                    } else if v > cruise + 0.2 {
                        // Above the held speed (target section start passed while braking towards a
                        // later, lower target): settle gently, not a deceleration event.
                        v = (v - 0.05 * dt).max(cruise);
                    } else {
                        v = cruise;
                    }
                    // Traffic slow-down: only while cruising ≥ 30 km/h, far from planned drops.
                    let far = next.is_none_or(|nx| nx.s0_m - s > 800.0);
                    if traffic_v.is_none() && far && v > 30.0 / 3.6 && (v - v_set).abs() < 0.2 && rng.uniform() < set.traffic_per_km * v * dt / 1000.0 {
                        let b1 = bin_of(v);
                        let kmax = b1.saturating_sub(1).min(10);
                        if kmax >= 2 {
                            let kk = rng.int(2, kmax);
                            let v2 = (v_set * 3.6 - BIN_KMH * f64::from(kk)) / 3.6;
                            let a = draw_rate(b1, bin_of(v2), z_next);
                            record(drawn, b1, bin_of(v2), a);
                            events.push(a);
                            z_next = rng.normal();
                            traffic_v = Some(v2);
                            mode = Mode::Brake { v2, a, hold_s: rng.range(3.0, 30.0) };
                        }
                    }
                }
            }
        }
        s += v * dt;
        t += dt;
        k += 1;
        // Sensor: noise, quantisation, dropouts, duplicates.
        if dropout > 0 {
            dropout -= 1;
            continue;
        }
        if rng.uniform() < set.dropout_prob {
            dropout = rng.int(1, 10) - 1;
            continue;
        }
        let meas = if v > 0.0 { (v + set.noise_mps * rng.normal()).max(0.0) } else { 0.0 };
        let q = (meas * 3.6 * 256.0).round() / 256.0 / 3.6;
        let ts_us = t0_us + (k as f64 * 1e6 / set.rate_hz).round() as i64;
        ts.push(ts_us);
        vs.push(q);
        if rng.uniform() < set.duplicate_prob {
            ts.push(ts_us);
            vs.push(q);
        }
    }
    (ts, vs)
}

fn draw_rate(b1: u32, b2: u32, z: f64) -> f64 {
    let (mu, sigma) = truth_dmu_sigma(b1, b2);
    // z beyond −(µ−0.05)/σ (≈ −4.8 σ at the lowest µ) is folded back: negligible for the moments.
    let a = mu + sigma * z;
    if a < 0.05 { mu - sigma * z } else { a }
}

fn record(drawn: &mut DrawnTable, b1: u32, b2: u32, a: f64) {
    let d = &mut drawn[b1 as usize][b2 as usize];
    d.count += 1;
    d.sum += a;
    d.sum_sq += a * a;
}

/// One vehicle-day of synthetic logs, as handed to the writer.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleDay {
    /// Vehicle identifier (`V0001`…).
    pub vehicle_id: String,
    /// UTC date `YYYY-MM-DD`.
    pub date: String,
    /// Trips of that day.
    pub trips: Vec<SynthTrip>,
}

/// Civil date (UTC) of µs since the epoch, `YYYY-MM-DD` (H. Hinnant's days-to-civil).
pub fn utc_date(ts_us: i64) -> String {
    let z = ts_us.div_euclid(86_400_000_000) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

/// Generates one vehicle's logs day by day, handing each day to `sink`; returns the drawn-rate
/// moments and the number of samples. Memory: one vehicle-day.
pub fn generate_vehicle(
    set: &SynthSettings,
    cycles: &[VectoCycle],
    vehicle: u32,
    mut sink: impl FnMut(VehicleDay) -> Result<()>,
) -> Result<(DrawnTable, u64)> {
    if cycles.is_empty() {
        return Err(Error::Usage("synth-fleet: no VECTO cycles".into()));
    }
    let mut rng = Rng::new(set.seed, u64::from(vehicle) + 1);
    let truck = Truck { mass_kg: rng.range(15_000.0, 40_000.0), power_w: rng.range(250e3, 450e3) };
    let plans: Vec<Vec<Section>> = cycles.iter().map(|c| plan(c, set.min_section_m)).collect();
    let vehicle_id = format!("V{:04}", vehicle + 1);
    let mut drawn = new_drawn();
    let mut left_s = set.hours * 3600.0;
    let mut day = 0i64;
    let mut trip_no = 0u32;
    let mut samples = 0u64;
    while left_s > 1.0 {
        let day0 = set.start_us + day * 86_400_000_000;
        let mut t_us = day0 + (6.0 * 3600e6 + rng.range(0.0, 2.0 * 3600e6)) as i64;
        let mut day_left = (set.day_hours * 3600.0).min(left_s);
        let mut trips = Vec::new();
        while day_left > 1.0 {
            let ci = rng.int(0, cycles.len() as u32 - 1) as usize;
            let (ts, vs) = simulate(&cycles[ci], &plans[ci], truck, set, &mut rng, t_us, day_left, &mut drawn, &mut Vec::new());
            let dur_s = match (ts.first(), ts.last()) {
                (Some(a), Some(b)) => ((b - a) as f64 * 1e-6).max(1.0),
                _ => 1.0,
            };
            day_left -= dur_s;
            left_s -= dur_s;
            trip_no += 1;
            samples += ts.len() as u64;
            t_us = ts.last().copied().unwrap_or(t_us) + (rng.range(20.0, 60.0) * 60e6) as i64;
            trips.push(SynthTrip { trip_id: format!("{vehicle_id}-T{trip_no:04}-{}", cycles[ci].name), ts_us: ts, speed_mps: vs });
        }
        sink(VehicleDay { vehicle_id: vehicle_id.clone(), date: utc_date(day0), trips })?;
        day += 1;
    }
    Ok((drawn, samples))
}

/// Adds `b` into `a`.
pub fn merge_drawn(a: &mut DrawnTable, b: &DrawnTable) {
    for (ra, rb) in a.iter_mut().zip(b) {
        for (x, y) in ra.iter_mut().zip(rb) {
            x.count += y.count;
            x.sum += y.sum;
            x.sum_sq += y.sum_sq;
        }
    }
}

/// The ground-truth table as a DataFrame: one row per (bin1, bin2) with bin1 > bin2, with the
/// generating `dmu_mps2`, `sigma_mps2` and the moments of the rates actually drawn.
pub fn truth_frame(drawn: &DrawnTable) -> Result<polars::prelude::DataFrame> {
    use polars::prelude::*;
    let n = (TOP_KMH / BIN_KMH) as u32;
    let (mut b1s, mut b2s, mut mus, mut sds, mut cnt, mut dm, mut ds) = (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    let (mut v1lo, mut v1hi, mut v2lo, mut v2hi) = (vec![], vec![], vec![], vec![]);
    for b1 in 0..n {
        for b2 in 0..b1 {
            let (mu, sd) = truth_dmu_sigma(b1, b2);
            let d = drawn[b1 as usize][b2 as usize];
            b1s.push(b1);
            b2s.push(b2);
            v1lo.push(f64::from(b1) * BIN_KMH);
            v1hi.push(f64::from(b1 + 1) * BIN_KMH);
            v2lo.push(f64::from(b2) * BIN_KMH);
            v2hi.push(f64::from(b2 + 1) * BIN_KMH);
            mus.push(mu);
            sds.push(sd);
            cnt.push(d.count);
            let c = d.count as f64;
            dm.push(if d.count > 0 { d.sum / c } else { f64::NAN });
            ds.push(if d.count > 1 { ((d.sum_sq - d.sum * d.sum / c) / (c - 1.0)).max(0.0).sqrt() } else { f64::NAN });
        }
    }
    df!(
        "bin1" => b1s, "bin2" => b2s,
        "v1_lo_kmh" => v1lo, "v1_hi_kmh" => v1hi, "v2_lo_kmh" => v2lo, "v2_hi_kmh" => v2hi,
        "dmu_mps2" => mus, "sigma_mps2" => sds,
        "drawn_count" => cnt, "drawn_mean_mps2" => dm, "drawn_std_mps2" => ds
    )
    .map_err(|e| Error::Other(format!("truth table: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cycle(path: &str) -> VectoCycle {
        read_vecto(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample-data/cycles/vecto").join(path)).unwrap()
    }

    #[test]
    fn rng_is_deterministic_and_normal() {
        let mut a = Rng::new(7, 3);
        let mut b = Rng::new(7, 3);
        assert_eq!(a.next_u64(), b.next_u64());
        assert_ne!(Rng::new(7, 4).next_u64(), Rng::new(7, 3).next_u64());
        let n = 200_000;
        let zs: Vec<f64> = (0..n).map(|_| a.normal()).collect();
        let m = zs.iter().sum::<f64>() / n as f64;
        let v = zs.iter().map(|z| (z - m) * (z - m)).sum::<f64>() / (n - 1) as f64;
        // 5-sigma bounds of the sample mean and variance.
        assert!(m.abs() < 5.0 / (n as f64).sqrt(), "mean {m}");
        assert!((v - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt(), "var {v}");
    }

    #[test]
    fn civil_dates() {
        assert_eq!(utc_date(0), "1970-01-01");
        assert_eq!(utc_date(1_704_067_200_000_000), "2024-01-01");
        assert_eq!(utc_date(1_709_164_800_000_000), "2024-02-29");
        assert_eq!(utc_date(-1), "1969-12-31");
    }

    #[test]
    fn vecto_parses_and_rejects() {
        let c = cycle("UrbanDelivery.vdri");
        assert_eq!(c.s_m[0], 0.0);
        assert!(c.stop_s.iter().filter(|&&x| x > 0.0).count() > 5);
        let dir = std::env::temp_dir().join(format!("corridor-vecto-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("bad.vdri");
        std::fs::write(&p, "<s>,<v>,<grad>,<stop>\n0,0,0,2\n10,x,0,0\n").unwrap();
        assert!(read_vecto(&p).unwrap_err().to_string().contains("line 3"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The driver brakes at exactly the drawn rate: the rate of the noiseless speed between two
    /// cruise levels equals the truth for z = 0 plus σ·z of that event.
    #[test]
    fn noiseless_decelerations_have_the_drawn_rate() {
        let set = SynthSettings { noise_mps: 0.0, dropout_prob: 0.0, duplicate_prob: 0.0, traffic_per_km: 2.0, ..Default::default() };
        let c = cycle("RegionalDelivery.vdri");
        let p = plan(&c, set.min_section_m);
        let mut drawn = new_drawn();
        let mut rng = Rng::new(3, 1);
        let mut events = Vec::new();
        let (ts, vs) = simulate(&c, &p, Truck { mass_kg: 20_000.0, power_w: 350e3 }, &set, &mut rng, 0, 3600.0, &mut drawn, &mut events);
        assert!(ts.windows(2).all(|w| w[1] > w[0]));
        assert!(vs.iter().all(|v| (0.0..25.0).contains(v)));
        // Braking runs of the noiseless (quantised) trace: consecutive steps losing > 0.15 m/s²;
        // their mean rate (last, clamped step excluded) must be one of the drawn rates.
        let dt = 1.0 / set.rate_hz;
        let mut rates = Vec::new();
        let mut i = 1;
        while i < vs.len() {
            if (vs[i - 1] - vs[i]) / dt > 0.15 {
                let start = i - 1;
                while i < vs.len() && (vs[i - 1] - vs[i]) / dt > 0.15 {
                    i += 1;
                }
                let end = i - 2; // drop the last (clamped) step
                if end > start + 40 {
                    let rate = (vs[start] - vs[end]) / ((end - start) as f64 * dt);
                    // A run can hold two back-to-back events (brake to a target, then at once
                    // towards the next lower one): keep only single ramps, whose samples stay
                    // within the quantisation (1/256 km/h ≈ 0.0011 m/s) of the straight line.
                    let max_dev = (start..=end)
                        .map(|j| (vs[j] - (vs[start] - rate * (j - start) as f64 * dt)).abs())
                        .fold(0.0f64, f64::max);
                    if max_dev < 0.003 {
                        rates.push(rate);
                    }
                }
            }
            i += 1;
        }
        let total: u64 = drawn.iter().flatten().map(|d| d.count).sum();
        assert_eq!(total as usize, events.len());
        assert!(rates.len() >= 10, "{} braking runs", rates.len());
        // Quantisation (1/256 km/h) over ≥ 2 s of braking: error < 0.001 m/s².
        for r in &rates {
            assert!(events.iter().any(|e| (e - r).abs() < 0.002), "run rate {r} not among drawn {events:?}");
        }
    }
}
