//! Truck models and presets: the chapter 4 force model ([`crate::force::ForceModel`]) and the
//! chapter 5 powertrain (eqs. 5.1–5.13, Table 5.1) with VECTO fuel map, full-load and drag
//! curves, gearbox loss planes, final drive, mass factor, idle fuel and gear-change cost.
//!
//! Where it sits: a preset name or TOML file → [`Vehicle::load`] → the corridor builder (force
//! model), the chapter 4 solvers (force model), DP/heuristic and [`crate::sim`] (powertrain).
//!
//! Conventions: gear 0 is neutral, gears 1..=n_gears() are engaged gears (1 = lowest, highest
//! ratio). Engine speed ω in rad/s, torques in N·m, fuel in g and g/s, grade is rise over run.
//!
//! # The powertrain model (thesis section 5.1)
//!
//! - Chassis (5.1–5.3): m c_m dv/dt = T_w / r_w + F_env(v, α) − F_b, with the mass factor
//!   c_m = (m r_w² + I_w + (γ_g γ_fd)² I_e) / (m r_w²) (5.2; neutral: γ_g = 0) and
//!   F_env = −m g cos α c_r − ½ ρ A_f c_d v² − m g sin α (5.3).
//! - Engine (5.4–5.9): −T_d(ω) ≤ T_fw ≤ T_max(ω), T_max = min(full-load curve, P_max/ω);
//!   T_d(ω) = d0 + d1 ω fitted by least squares to the `.vfld` drag curve (5.6); fuel flow from
//!   the triangulated `.vmap` ([`map::FuelMap`], never extrapolated); idle fuel ṁ_f(ω_idle, 0)
//!   (5.8); coasting in gear costs no fuel (5.9).
//! - Gearbox (5.10–5.12): T_w = (T_fw − T_gb(ω, T_fw)) γ_g γ_fd, with one loss plane
//!   T_gb = k1 ω + k2 |T_fw| + k3 (5.11) per gear group, fitted by least squares to a `.vtlm`
//!   loss map. Optionally an axle (final drive) loss plane fitted to `Axle.vtlm`, applied at the
//!   axle input (gearbox output): T_w = (T_go − T_ax(ω/γ_g, T_go)) γ_fd with T_go = (T_fw − T_gb) γ_g.
//!   Feasible gears satisfy ω_min ≤ ω ≤ ω_max (5.12).
//! - Gear changes (5.13): a shift takes τ_g; raising the engine speed from ω1 to ω2 costs
//!   I_e (ω2² − ω1²) / 2 of energy, i.e. that over e = e_ideal γ_c of fuel.
//!
//! # Gearbox loss planes
//!
//! The thesis truck (14 gears with range) uses four planes: low/high range × direct/indirect.
//! The VECTO generic data has two loss maps, `Indirect_Gear.vtlm` and `Direct_Gear.vtlm`, and no
//! range-specific data, so every preset has two planes: `direct` for the gear with ratio 1.0
//! (the gear that bypasses the countershaft) and `indirect` for every other gear, in both ranges
//! (the four thesis planes collapse to two). The fitted coefficients and residuals are in
//! [`Powertrain::planes`] and printed by [`Powertrain::fit_report`] (a test bounds every rms
//! residual by 10 % of the map's mean loss). Fits of the VECTO generic data (rms / max residual):
//!
//! | data | fit | rms | max |
//! |---|---|---|---|
//! | 40 t engine drag (.vfld, 10 pts) | T_d = 63.86 + 1.0744 ω | 15.6 N·m | 22.1 N·m |
//! | 40 t Indirect_Gear.vtlm (192) | 0.04832 ω + 0.01811 abs(T) + 6.534 | 2.16 N·m | 6.80 N·m |
//! | 40 t Direct_Gear.vtlm (192) | 0.04832 ω + 0.00471 abs(T) + 5.278 | 0.36 N·m | 1.16 N·m |
//! | 40 t Axle.vtlm (492) | 0.015 abs(T) + 40.0 | 0 | 0 |
//! | 12 t engine drag (19 pts) | T_d = 14.39 + 0.4766 ω | 1.82 N·m | 3.70 N·m |
//! | 12 t Indirect_Gear.vtlm (130) | 0.01943 ω + 0.01722 abs(T) + 3.077 | 1.33 N·m | 3.63 N·m |
//! | 12 t Direct_Gear.vtlm (117) | 0.01891 ω + 0.00462 abs(T) + 2.107 | 0.19 N·m | 0.42 N·m |
//! | 12 t Axle.vtlm (153) | 0.015 abs(T) + 40.0 | 0 | 0 |
//!
//! (ω in rad/s; the straight drag line of 5.6 is the largest approximation: the 40 t drag curve
//! is convex, −149 N·m at 560 rpm to −320 N·m at 2100 rpm.)
//!
//! # Presets (TOML in `sample-data/vehicles/`, compiled in with their data files)
//!
//! - `thesis-ch4`: Table 4.1 force model, no powertrain.
//! - `thesis-ch5`: Table 5.1 chassis; VECTO generic 12.7 l engine (40t_Long_Haul_Truck
//!   `.vmap`/`.vfld`) limited to 250 kW; the 14 ratios 13 … 0.8 of the AAC2016 benchmark truck
//!   with γ_fd = 2.92 (Table 5.1). Departures from Table 5.1 forced by the map: ω_idle = 560 rpm
//!   (the map's lowest speed, Table 5.1 says 500) and ω_max = 2100 rpm (the map's highest speed,
//!   Table 5.1 says 2400) — the map is never extrapolated. No axle losses (eq. 5.10 has none).
//! - `vecto-40t-longhaul`, `vecto-12t-delivery`: the VECTO 3.0.1 generic vehicles from their
//!   `.vveh`/`.veng`/`.vgbx`/`.vtlm` files (see the TOML files for the documented choices: mass,
//!   rolling resistance, air density).
//!
//! A TOML file may name `base = "<preset>"` and override any field (tables merge key by key).
//! Powertrain presets derive their [`ForceModel`] (mass, P_max, F_t,max in gear 1, chassis
//! resistances, no regeneration) so the corridor builder and chapter 4 solvers can use them.

pub mod fit;
pub mod map;
pub mod vecto;

use crate::force::ForceModel;
use fit::{FitError, LossPlane};
use map::{Curve, FuelMap};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Names of the built-in presets (TOML files under `sample-data/vehicles/`, compiled in).
pub const PRESETS: &[&str] = &["thesis-ch4", "thesis-ch5", "vecto-40t-longhaul", "vecto-12t-delivery"];

macro_rules! embed {
    ($($p:literal),* $(,)?) => {
        &[$(($p, include_str!(concat!("../../../sample-data/vehicles/", $p)))),*]
    };
}

/// Every preset and data file, keyed by its path under `sample-data/vehicles/`.
const EMBEDDED: &[(&str, &str)] = embed![
    "thesis-ch4.toml",
    "thesis-ch5.toml",
    "vecto-40t-longhaul.toml",
    "vecto-12t-delivery.toml",
    "vecto/vecto-3.0.1-generic/40t_Long_Haul_Truck/40t_Long_Haul_Truck.vmap",
    "vecto/vecto-3.0.1-generic/40t_Long_Haul_Truck/40t_Long_Haul_Truck.vfld",
    "vecto/vecto-3.0.1-generic/40t_Long_Haul_Truck/40t_Long_Haul_Truck.vgbx",
    "vecto/vecto-3.0.1-generic/40t_Long_Haul_Truck/40t_Long_Haul_Truck.vveh",
    "vecto/vecto-3.0.1-generic/40t_Long_Haul_Truck/40t_Long_Haul_Truck.veng",
    "vecto/vecto-3.0.1-generic/40t_Long_Haul_Truck/Indirect_Gear.vtlm",
    "vecto/vecto-3.0.1-generic/40t_Long_Haul_Truck/Direct_Gear.vtlm",
    "vecto/vecto-3.0.1-generic/40t_Long_Haul_Truck/Axle.vtlm",
    "vecto/vecto-3.0.1-generic/12t_Delivery_Truck/12t_Delivery_Truck.vmap",
    "vecto/vecto-3.0.1-generic/12t_Delivery_Truck/12t_Delivery_Truck.vfld",
    "vecto/vecto-3.0.1-generic/12t_Delivery_Truck/12t_Delivery_Truck.vgbx",
    "vecto/vecto-3.0.1-generic/12t_Delivery_Truck/12t_Delivery_Truck.vveh",
    "vecto/vecto-3.0.1-generic/12t_Delivery_Truck/12t_Delivery_Truck.veng",
    "vecto/vecto-3.0.1-generic/12t_Delivery_Truck/Indirect_Gear.vtlm",
    "vecto/vecto-3.0.1-generic/12t_Delivery_Truck/Direct_Gear.vtlm",
    "vecto/vecto-3.0.1-generic/12t_Delivery_Truck/Axle.vtlm",
];

fn embedded(key: &str) -> Option<&'static str> {
    let key = key.trim_start_matches("./");
    EMBEDDED.iter().find(|(k, _)| *k == key).map(|(_, t)| *t)
}

/// A truck: always a force model (chapter 4, and the chassis used by the corridor builder);
/// a powertrain where the preset has one (chapter 5/6 presets).
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// Preset or file name.
    pub name: String,
    /// Point-mass force model (for powertrain presets: derived from the chassis and engine).
    pub force: ForceModel,
    /// Engine, gearbox and chassis of chapter 5; `None` for force-only presets (`thesis-ch4`).
    pub powertrain: Option<Powertrain>,
}

/// A gearbox loss plane with its name (`indirect`, `direct`, ...) and source file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NamedPlane {
    pub name: String,
    pub source: String,
    pub plane: LossPlane,
}

/// The chapter 5 powertrain model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Powertrain {
    /// Total vehicle mass m, kg.
    pub mass_kg: f64,
    /// Wheel radius r_w, m.
    pub wheel_radius_m: f64,
    /// Air drag coefficient c_d (VECTO presets: c_d·A_f is given, stored as c_d with A_f = 1).
    pub cd: f64,
    /// Frontal area A_f, m².
    pub af_m2: f64,
    /// Air density ρ, kg/m³.
    pub rho_kg_m3: f64,
    /// Rolling resistance coefficient c_r.
    pub cr: f64,
    /// Gravitational acceleration g, m/s².
    pub g_mps2: f64,
    /// Moment of inertia of all wheels I_w, kg m².
    pub wheel_inertia_kgm2: f64,
    /// Maximum braking force magnitude, N.
    pub max_brake_force_n: f64,
    /// Engine moment of inertia I_e, kg m².
    pub engine_inertia_kgm2: f64,
    /// ω_idle, ω_min, ω_max, rad/s.
    pub idle_radps: f64,
    pub min_radps: f64,
    pub max_radps: f64,
    /// Power limit on the full-load curve, W (`None`: the curve as measured).
    pub p_max_w: Option<f64>,
    /// T_d(ω) = d0 + d1 ω (5.6): d0 N·m, d1 N·m/(rad/s), and the fit residuals vs the `.vfld`.
    pub drag_d0_nm: f64,
    pub drag_d1_nm_s: f64,
    pub drag_fit: FitError,
    /// Full-load curve T_full(ω) (`.vfld`), N·m over rad/s.
    pub full_load: Curve,
    /// Fuel map ṁ_f(ω, T_fw), g/s.
    pub fuel_map: FuelMap,
    /// ṁ_f(ω_idle, 0) (5.8), g/s.
    pub idle_fuel_gps: f64,
    /// Ideal specific energy e_ideal, J/kg, and average combustion efficiency γ_c (5.13).
    pub e_ideal_j_per_kg: f64,
    pub gamma_c: f64,
    /// Lower heating value of the fuel, J/kg (energy content of burnt fuel in reports).
    pub fuel_lhv_j_per_kg: f64,
    /// Fuel density, kg/l (for l/100 km).
    pub fuel_density_kg_per_l: f64,
    /// Gear ratios γ_g of gears 1..=n (index 0 = gear 1).
    pub ratios: Vec<f64>,
    /// Final drive ratio γ_fd.
    pub final_drive: f64,
    /// Time of a gear change τ_g, s.
    pub shift_time_s: f64,
    /// Gearbox loss planes (5.11).
    pub planes: Vec<NamedPlane>,
    /// Plane index of each gear (index 0 = gear 1).
    pub gear_plane: Vec<usize>,
    /// Axle loss plane at the axle input, if modelled.
    pub axle: Option<NamedPlane>,
}

// ---------------------------------------------------------------------------------------------
// Preset files

/// The `[chassis]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ChassisSpec {
    mass_kg: f64,
    wheel_radius_m: f64,
    cd: f64,
    af_m2: f64,
    rho_kg_m3: f64,
    cr: f64,
    #[serde(default = "default_g")]
    g_mps2: f64,
    wheel_inertia_kgm2: f64,
    max_brake_force_n: f64,
}

fn default_g() -> f64 {
    crate::G_MPS2
}

/// The `[engine]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct EngineSpec {
    fuel_map: String,
    full_load: String,
    #[serde(default)]
    p_max_w: Option<f64>,
    idle_rpm: f64,
    min_rpm: f64,
    max_rpm: f64,
    inertia_kgm2: f64,
    e_ideal_j_per_kg: f64,
    gamma_c: f64,
    fuel_lhv_j_per_kg: f64,
    fuel_density_kg_per_l: f64,
}

/// The `[gearbox]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct GearboxSpec {
    ratios: Vec<f64>,
    final_drive: f64,
    shift_time_s: f64,
    /// Loss maps, one plane each: `{ name, file }`.
    planes: Vec<PlaneSpec>,
    /// Plane name per gear.
    gear_plane: Vec<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlaneSpec {
    name: String,
    file: String,
}

/// The `[axle]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxleSpec {
    loss_map: String,
}

/// The `[vecto]` table: VECTO component files that supply defaults for every other table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct VectoSpec {
    vveh: String,
    veng: String,
    vgbx: String,
    /// How the total mass is taken from the `.vveh`: `"mass_max"` (gross mass, `MassMax` t) or
    /// `"curb_plus_loading"` (`CurbWeight + CurbWeightExtra + Loading`).
    #[serde(default = "default_mass_rule")]
    mass: String,
}

fn default_mass_rule() -> String {
    "mass_max".into()
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PresetSpec {
    #[serde(default)]
    base: Option<String>,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    description: Option<String>,
    #[serde(default)]
    force: Option<ForceModel>,
    /// Consumed before deserialising (see `vecto_defaults`); kept so `deny_unknown_fields`
    /// accepts the table.
    #[serde(default)]
    #[allow(dead_code)]
    vecto: Option<VectoSpec>,
    #[serde(default)]
    chassis: Option<ChassisSpec>,
    #[serde(default)]
    engine: Option<EngineSpec>,
    #[serde(default)]
    gearbox: Option<GearboxSpec>,
    #[serde(default)]
    axle: Option<AxleSpec>,
}

/// Where data file names in a preset are looked up: a directory on disk (user files) and then
/// the embedded `sample-data/vehicles/` tree.
#[derive(Debug, Clone)]
struct DataRoot {
    dir: Option<PathBuf>,
}

impl DataRoot {
    /// Reads a data file; returns (text, name for messages).
    fn read(&self, name: &str) -> crate::Result<(String, String)> {
        if let Some(dir) = &self.dir {
            let p = dir.join(name);
            if p.is_file() {
                let t = std::fs::read_to_string(&p).map_err(|e| crate::Error::Io { path: p.display().to_string(), source: e })?;
                return Ok((t, p.display().to_string()));
            }
        }
        if let Some(t) = embedded(name) {
            return Ok((t.to_string(), format!("sample-data/vehicles/{name}")));
        }
        Err(crate::Error::Io {
            path: name.to_string(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "not on disk next to the preset nor built in"),
        })
    }
}

/// Joins a file name found inside a VECTO file to that file's directory; VECTO names often use
/// spaces where the files on disk use underscores.
fn vecto_sibling(root: &DataRoot, of: &str, name: &str) -> String {
    let dir = Path::new(of).parent().map(|p| p.to_string_lossy().to_string()).unwrap_or_default();
    let join = |n: &str| if dir.is_empty() { n.to_string() } else { format!("{dir}/{n}") };
    let plain = join(name);
    if root.read(&plain).is_ok() {
        return plain;
    }
    join(&name.replace(' ', "_"))
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

fn parse_toml(text: &str, source: &str) -> crate::Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| {
        let line = e.span().map(|s| text[..s.start.min(text.len())].lines().count().max(1)).unwrap_or(0);
        crate::Error::Parse { source_name: source.to_string(), line, why: e.message().to_string() }
    })
}

/// The raw (merged) table of a preset name or file, following `base` links.
fn raw_table(name_or_path: &str, depth: usize) -> crate::Result<(toml::Table, DataRoot, String)> {
    if depth > 8 {
        return Err(crate::Error::invalid("base", "preset `base` chain longer than 8 (a cycle?)"));
    }
    let (text, source, root, display) = if let Some(t) = embedded(&format!("{name_or_path}.toml")) {
        (t.to_string(), format!("sample-data/vehicles/{name_or_path}.toml"), DataRoot { dir: None }, name_or_path.to_string())
    } else {
        let p = Path::new(name_or_path);
        if !p.is_file() {
            return Err(crate::Error::UnknownPreset { name: name_or_path.to_string(), known: PRESETS.join(", ") });
        }
        let t = std::fs::read_to_string(p).map_err(|e| crate::Error::Io { path: p.display().to_string(), source: e })?;
        let stem = p.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| name_or_path.to_string());
        (t, p.display().to_string(), DataRoot { dir: p.parent().map(Path::to_path_buf) }, stem)
    };
    let mut table = parse_toml(&text, &source)?;
    if !table.contains_key("name") {
        table.insert("name".into(), toml::Value::String(display.clone()));
    }
    if let Some(base) = table.remove("base") {
        let base = base.as_str().ok_or_else(|| crate::Error::invalid("base", "must be a preset name or file"))?.to_string();
        let (mut bt, broot, _) = raw_table(&base, depth + 1)?;
        merge(&mut bt, table);
        // data files named by the override are looked up next to it, then in the base's root
        let root = if root.dir.is_some() { root } else { broot };
        return Ok((bt, root, display));
    }
    Ok((table, root, display))
}

/// Default tables built from the VECTO component files of a `[vecto]` section.
fn vecto_defaults(v: &VectoSpec, root: &DataRoot) -> crate::Result<toml::Table> {
    use vecto::{json_f64, json_str, read_json_body, vgbx_gears};
    let (t, src) = root.read(&v.vveh)?;
    let veh = read_json_body(&t, &src)?;
    let (t, src_e) = root.read(&v.veng)?;
    let eng = read_json_body(&t, &src_e)?;
    let (t, src_g) = root.read(&v.vgbx)?;
    let gbx = read_json_body(&t, &src_g)?;

    let mass = match v.mass.as_str() {
        "mass_max" => json_f64(&veh, "MassMax", &src)? * 1000.0,
        "curb_plus_loading" => {
            json_f64(&veh, "CurbWeight", &src)? + json_f64(&veh, "CurbWeightExtra", &src).unwrap_or(0.0) + json_f64(&veh, "Loading", &src)?
        }
        other => return Err(crate::Error::invalid("vecto.mass", format!("`{other}`: expected mass_max or curb_plus_loading"))),
    };
    let axles = veh
        .get("AxleConfig")
        .and_then(|a| a.get("Axles"))
        .and_then(|a| a.as_array())
        .ok_or_else(|| crate::Error::Parse { source_name: src.clone(), line: 1, why: "missing AxleConfig.Axles".into() })?;
    // rolling resistance: the mean of the axles' RRC (the generic files give no weight shares)
    let mut rrc = 0.0;
    let mut inertia = 0.0;
    for a in axles {
        rrc += json_f64(a, "RRCISO", &src)?;
        inertia += json_f64(a, "Inertia", &src)?;
    }
    rrc /= axles.len().max(1) as f64;
    let mut chassis = toml::Table::new();
    chassis.insert("mass_kg".into(), mass.into());
    chassis.insert("wheel_radius_m".into(), (json_f64(&veh, "rdyn", &src)? / 1000.0).into());
    chassis.insert("cd".into(), 1.0.into());
    chassis.insert("af_m2".into(), json_f64(&veh, "CdA", &src)?.into());
    chassis.insert("cr".into(), rrc.into());
    chassis.insert("wheel_inertia_kgm2".into(), inertia.into());

    let mut engine = toml::Table::new();
    engine.insert("fuel_map".into(), vecto_sibling(root, &v.veng, json_str(&eng, "FuelMap", &src_e)?).into());
    engine.insert("full_load".into(), vecto_sibling(root, &v.veng, json_str(&eng, "FullLoadCurve", &src_e)?).into());
    engine.insert("idle_rpm".into(), json_f64(&eng, "IdlingSpeed", &src_e)?.into());
    engine.insert("inertia_kgm2".into(), json_f64(&eng, "Inertia", &src_e)?.into());

    let gears = vgbx_gears(&gbx, &src_g)?;
    let mut gearbox = toml::Table::new();
    gearbox.insert("final_drive".into(), gears[0].0.into());
    gearbox.insert("ratios".into(), toml::Value::Array(gears[1..].iter().map(|g| g.0.into()).collect()));
    let mut planes: Vec<(String, String)> = Vec::new();
    let mut gear_plane = Vec::new();
    for (_, lm) in &gears[1..] {
        let file = vecto_sibling(root, &v.vgbx, lm);
        let name = Path::new(lm).file_stem().map(|s| s.to_string_lossy().to_lowercase().replace([' ', '_'], "-")).unwrap_or_default();
        let name = name.trim_end_matches("-gear").to_string();
        if !planes.iter().any(|(n, _)| *n == name) {
            planes.push((name.clone(), file));
        }
        gear_plane.push(toml::Value::String(name));
    }
    gearbox.insert(
        "planes".into(),
        toml::Value::Array(
            planes
                .into_iter()
                .map(|(n, f)| {
                    let mut t = toml::Table::new();
                    t.insert("name".into(), n.into());
                    t.insert("file".into(), f.into());
                    toml::Value::Table(t)
                })
                .collect(),
        ),
    );
    gearbox.insert("gear_plane".into(), toml::Value::Array(gear_plane));
    if let Ok(ti) = json_f64(&gbx, "TracInt", &src_g) {
        gearbox.insert("shift_time_s".into(), ti.into());
    }
    let mut axle = toml::Table::new();
    axle.insert("loss_map".into(), vecto_sibling(root, &v.vgbx, &gears[0].1).into());

    let mut out = toml::Table::new();
    out.insert("chassis".into(), chassis.into());
    out.insert("engine".into(), engine.into());
    out.insert("gearbox".into(), gearbox.into());
    out.insert("axle".into(), axle.into());
    Ok(out)
}

fn spec_err(source: &str, e: impl std::fmt::Display) -> crate::Error {
    crate::Error::Parse { source_name: source.to_string(), line: 0, why: e.to_string() }
}

impl Vehicle {
    /// Loads a built-in preset by name, or a TOML file (which may name a `base` preset and
    /// override any field).
    pub fn load(name_or_path: &str) -> crate::Result<Vehicle> {
        let (mut table, root, display) = raw_table(name_or_path, 0)?;
        if let Some(vt) = table.get("vecto").cloned() {
            let vs: VectoSpec = vt.try_into().map_err(|e| spec_err(name_or_path, e))?;
            let mut defaults = vecto_defaults(&vs, &root)?;
            merge(&mut defaults, std::mem::take(&mut table));
            table = defaults;
        }
        let spec: PresetSpec = toml::Value::Table(table).try_into().map_err(|e| spec_err(name_or_path, e))?;
        let _ = (&spec.base, &spec.description);
        let name = spec.name.clone().unwrap_or(display);
        match (&spec.force, &spec.chassis) {
            (Some(f), None) => {
                f.validate()?;
                Ok(Vehicle { name, force: f.clone(), powertrain: None })
            }
            (None, Some(_)) => {
                let pt = Powertrain::from_spec(&spec, &root)?;
                let force = pt.derived_force_model();
                force.validate()?;
                Ok(Vehicle { name, force, powertrain: Some(pt) })
            }
            (Some(_), Some(_)) => Err(crate::Error::invalid(name_or_path, "a preset has either [force] or a powertrain ([chassis], [engine], [gearbox]), not both")),
            (None, None) => Err(crate::Error::invalid(name_or_path, "a preset needs [force] or [chassis]/[engine]/[gearbox]")),
        }
    }

    /// The same vehicle with a different total mass (force model and powertrain).
    pub fn with_mass(mut self, mass_kg: f64) -> Vehicle {
        self.force.mass_kg = mass_kg;
        if let Some(pt) = &mut self.powertrain {
            pt.mass_kg = mass_kg;
        }
        self
    }
}

impl Powertrain {
    fn from_spec(spec: &PresetSpec, root: &DataRoot) -> crate::Result<Powertrain> {
        let missing = |t: &str| crate::Error::invalid(t, "missing table (needed with [chassis])");
        let c = spec.chassis.as_ref().ok_or_else(|| missing("chassis"))?;
        let e = spec.engine.as_ref().ok_or_else(|| missing("engine"))?;
        let g = spec.gearbox.as_ref().ok_or_else(|| missing("gearbox"))?;

        let (t, src) = root.read(&e.full_load)?;
        let (full_load, drag_pts) = vecto::read_vfld(&t, &src)?;
        let (d0, d1, drag_fit) = fit::fit_line(&drag_pts, &src)?;
        let (t, src) = root.read(&e.fuel_map)?;
        let pts = vecto::read_vmap(&t, &src)?;
        let fuel_map = FuelMap::new(&pts, |w| d0 + d1 * w, &src)?;

        let mut planes = Vec::new();
        for p in &g.planes {
            let (t, src) = root.read(&p.file)?;
            let plane = fit::fit_plane(&vecto::read_vtlm(&t, &src)?, &src)?;
            planes.push(NamedPlane { name: p.name.clone(), source: src, plane });
        }
        let gear_plane = g
            .gear_plane
            .iter()
            .map(|n| {
                planes.iter().position(|p| p.name == *n).ok_or_else(|| crate::Error::invalid("gearbox.gear_plane", format!("unknown plane `{n}`")))
            })
            .collect::<crate::Result<Vec<_>>>()?;
        let axle = match &spec.axle {
            Some(a) => {
                let (t, src) = root.read(&a.loss_map)?;
                let plane = fit::fit_plane(&vecto::read_vtlm(&t, &src)?, &src)?;
                Some(NamedPlane { name: "axle".into(), source: src, plane })
            }
            None => None,
        };
        let rpm = vecto::rpm_to_radps;
        let mut pt = Powertrain {
            mass_kg: c.mass_kg,
            wheel_radius_m: c.wheel_radius_m,
            cd: c.cd,
            af_m2: c.af_m2,
            rho_kg_m3: c.rho_kg_m3,
            cr: c.cr,
            g_mps2: c.g_mps2,
            wheel_inertia_kgm2: c.wheel_inertia_kgm2,
            max_brake_force_n: c.max_brake_force_n,
            engine_inertia_kgm2: e.inertia_kgm2,
            idle_radps: rpm(e.idle_rpm),
            min_radps: rpm(e.min_rpm),
            max_radps: rpm(e.max_rpm),
            p_max_w: e.p_max_w,
            drag_d0_nm: d0,
            drag_d1_nm_s: d1,
            drag_fit,
            full_load,
            fuel_map,
            idle_fuel_gps: 0.0,
            e_ideal_j_per_kg: e.e_ideal_j_per_kg,
            gamma_c: e.gamma_c,
            fuel_lhv_j_per_kg: e.fuel_lhv_j_per_kg,
            fuel_density_kg_per_l: e.fuel_density_kg_per_l,
            ratios: g.ratios.clone(),
            final_drive: g.final_drive,
            shift_time_s: g.shift_time_s,
            planes,
            gear_plane,
            axle,
        };
        pt.validate()?;
        pt.idle_fuel_gps = pt.fuel_rate_gps(pt.idle_radps, 0.0).ok_or_else(|| {
            crate::Error::invalid("engine.idle_rpm", "idle speed with zero torque is outside the fuel map")
        })?;
        Ok(pt)
    }

    /// Checks every parameter for its physical domain and the speed range against the map.
    pub fn validate(&self) -> crate::Result<()> {
        let positive = [
            ("chassis.mass_kg", self.mass_kg),
            ("chassis.wheel_radius_m", self.wheel_radius_m),
            ("chassis.g_mps2", self.g_mps2),
            ("chassis.max_brake_force_n", self.max_brake_force_n),
            ("engine.idle_rpm", self.idle_radps),
            ("engine.e_ideal_j_per_kg", self.e_ideal_j_per_kg),
            ("engine.gamma_c", self.gamma_c),
            ("engine.fuel_lhv_j_per_kg", self.fuel_lhv_j_per_kg),
            ("engine.fuel_density_kg_per_l", self.fuel_density_kg_per_l),
            ("gearbox.final_drive", self.final_drive),
        ];
        for (n, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::Error::invalid(n, format!("must be finite and > 0, got {v}")));
            }
        }
        let non_negative = [
            ("chassis.cd", self.cd),
            ("chassis.af_m2", self.af_m2),
            ("chassis.rho_kg_m3", self.rho_kg_m3),
            ("chassis.cr", self.cr),
            ("chassis.wheel_inertia_kgm2", self.wheel_inertia_kgm2),
            ("engine.inertia_kgm2", self.engine_inertia_kgm2),
            ("gearbox.shift_time_s", self.shift_time_s),
        ];
        for (n, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(crate::Error::invalid(n, format!("must be finite and >= 0, got {v}")));
            }
        }
        if self.gamma_c > 1.0 {
            return Err(crate::Error::invalid("engine.gamma_c", "must be <= 1"));
        }
        if let Some(p) = self.p_max_w
            && !(p.is_finite() && p > 0.0)
        {
            return Err(crate::Error::invalid("engine.p_max_w", format!("must be > 0, got {p}")));
        }
        if self.ratios.is_empty() || self.ratios.iter().any(|r| !(r.is_finite() && *r > 0.0)) {
            return Err(crate::Error::invalid("gearbox.ratios", "needs at least one ratio, all > 0"));
        }
        if self.ratios.windows(2).any(|w| w[1] >= w[0]) {
            return Err(crate::Error::invalid("gearbox.ratios", "must decrease from gear 1 up"));
        }
        if self.gear_plane.len() != self.ratios.len() {
            return Err(crate::Error::invalid(
                "gearbox.gear_plane",
                format!("{} entries for {} gears", self.gear_plane.len(), self.ratios.len()),
            ));
        }
        let (lo, hi) = self.fuel_map.speed_range_radps();
        let (flo, fhi) = self.full_load.range();
        let tol = 1e-6;
        let rpm = vecto::radps_to_rpm;
        if !(self.min_radps < self.max_radps) {
            return Err(crate::Error::invalid("engine.min_rpm", "must be below engine.max_rpm"));
        }
        for (n, w) in [("engine.idle_rpm", self.idle_radps), ("engine.min_rpm", self.min_radps), ("engine.max_rpm", self.max_radps)] {
            if w < lo.max(flo) - tol || w > hi.min(fhi) + tol {
                return Err(crate::Error::invalid(
                    n,
                    format!(
                        "{:.1} rpm is outside the fuel map / full-load curve [{:.1}, {:.1}] rpm (never extrapolated)",
                        rpm(w),
                        rpm(lo.max(flo)),
                        rpm(hi.min(fhi))
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The chapter 4 force model of this truck: mass, P_max = max T_max(ω) ω on [ω_min, ω_max],
    /// F_t,max = the largest wheel force in gear 1 on [ω_min, ω_max], chassis resistances,
    /// braking limit, no regeneration.
    pub fn derived_force_model(&self) -> ForceModel {
        let n = 400;
        let mut p_max: f64 = 0.0;
        let mut f_max: f64 = 0.0;
        for i in 0..=n {
            let w = self.min_radps + (self.max_radps - self.min_radps) * i as f64 / n as f64;
            let t = self.max_flywheel_torque_nm(w);
            p_max = p_max.max(t * w);
            f_max = f_max.max(self.wheel_torque_nm(1, w, t) / self.wheel_radius_m);
        }
        ForceModel {
            mass_kg: self.mass_kg,
            p_max_w: p_max,
            f_t_max_n: f_max,
            f_b_max_n: self.max_brake_force_n,
            cd: self.cd,
            rho_kg_m3: self.rho_kg_m3,
            af_m2: self.af_m2,
            cr: self.cr,
            g_mps2: self.g_mps2,
            gamma_r: 0.0,
            p_rb_max_w: 0.0,
        }
    }

    /// A human-readable account of every fit (drag line, loss planes) with residuals.
    pub fn fit_report(&self) -> String {
        let mut s = format!(
            "drag T_d(ω) = {:.3} + {:.5} ω N·m: rms {:.2} N·m, max {:.2} N·m over {} points\n",
            self.drag_d0_nm, self.drag_d1_nm_s, self.drag_fit.rms_nm, self.drag_fit.max_abs_nm, self.drag_fit.n
        );
        for p in self.planes.iter().chain(self.axle.iter()) {
            let q = &p.plane;
            s += &format!(
                "{} ({}): T_loss = {:.5} ω + {:.5} |T| + {:.3} N·m: rms {:.3} N·m, max {:.3} N·m over {} points\n",
                p.name, p.source, q.k1, q.k2, q.k3, q.fit.rms_nm, q.fit.max_abs_nm, q.fit.n
            );
        }
        s
    }

    /// Total vehicle mass m, kg.
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }
    /// Wheel radius r_w, m.
    pub fn wheel_radius_m(&self) -> f64 {
        self.wheel_radius_m
    }
    /// Number of engaged gears (gear 0 = neutral not counted).
    pub fn n_gears(&self) -> usize {
        self.ratios.len()
    }
    /// γ_g of an engaged gear (gear ≥ 1); 0 for neutral.
    pub fn gear_ratio(&self, gear: usize) -> f64 {
        if gear == 0 { 0.0 } else { self.ratios[gear - 1] }
    }
    /// γ_g · γ_fd of an engaged gear (gear ≥ 1).
    pub fn total_ratio(&self, gear: usize) -> f64 {
        self.gear_ratio(gear) * self.final_drive
    }
    /// Engine speed ω = v γ_g γ_fd / r_w for an engaged gear, rad/s.
    pub fn engine_speed_radps(&self, gear: usize, v_mps: f64) -> f64 {
        v_mps * self.total_ratio(gear) / self.wheel_radius_m
    }
    /// ω_min ≤ ω ≤ ω_max (5.12) for an engaged gear; neutral is always feasible.
    pub fn gear_feasible(&self, gear: usize, v_mps: f64) -> bool {
        if gear == 0 {
            return true;
        }
        if gear > self.n_gears() {
            return false;
        }
        let w = self.engine_speed_radps(gear, v_mps);
        let tol = 1e-9 * self.max_radps;
        w >= self.min_radps - tol && w <= self.max_radps + tol
    }
    /// Idle, minimum and maximum engine speeds, rad/s.
    pub fn idle_speed_radps(&self) -> f64 {
        self.idle_radps
    }
    pub fn min_speed_radps(&self) -> f64 {
        self.min_radps
    }
    pub fn max_speed_radps(&self) -> f64 {
        self.max_radps
    }
    /// Maximum flywheel torque T_max(ω) (full-load curve, limited by P_max and by the fuel map's
    /// upper edge), N·m (5.5); 0 outside the full-load curve's speed range.
    pub fn max_flywheel_torque_nm(&self, omega_radps: f64) -> f64 {
        let (Some(fl), Some(mt)) = (self.full_load.eval(omega_radps), self.fuel_map.max_torque_nm(omega_radps)) else {
            return 0.0;
        };
        let mut t = fl.min(mt);
        if let Some(p) = self.p_max_w
            && omega_radps > 0.0
        {
            t = t.min(p / omega_radps);
        }
        t.max(0.0)
    }
    /// Engine drag torque T_d(ω) = d0 + d1 ω (5.6), N·m, positive; the minimum flywheel
    /// torque is −T_d(ω).
    pub fn drag_torque_nm(&self, omega_radps: f64) -> f64 {
        self.drag_d0_nm + self.drag_d1_nm_s * omega_radps
    }
    /// Fuel flow ṁ_f(ω, T_fw) (5.7), g/s; `None` outside the map (never extrapolated);
    /// 0 at T_fw = −T_d(ω) (coasting with gear, 5.9).
    pub fn fuel_rate_gps(&self, omega_radps: f64, t_fw_nm: f64) -> Option<f64> {
        let lo = -self.drag_torque_nm(omega_radps);
        let hi = self.max_flywheel_torque_nm(omega_radps);
        let tol = 1e-9 * (hi - lo).abs().max(1.0);
        if !(t_fw_nm >= lo - tol && t_fw_nm <= hi + tol) {
            return None;
        }
        if t_fw_nm <= lo + tol {
            return self.fuel_map.fuel_gps(omega_radps, lo).map(|_| 0.0);
        }
        self.fuel_map.fuel_gps(omega_radps, t_fw_nm.clamp(lo, hi))
    }
    /// Idle fuel flow ṁ_f(ω_idle, 0) (5.8), g/s.
    pub fn idle_fuel_rate_gps(&self) -> f64 {
        self.idle_fuel_gps
    }
    /// The loss plane of an engaged gear.
    pub fn plane(&self, gear: usize) -> &LossPlane {
        &self.planes[self.gear_plane[gear - 1]].plane
    }
    /// Gearbox loss torque T_gb(ω, T_fw) = k1 ω + k2 |T_fw| + k3 of the gear's plane (5.11),
    /// N·m at the gearbox input; 0 in neutral.
    pub fn gearbox_loss_nm(&self, gear: usize, omega_radps: f64, t_fw_nm: f64) -> f64 {
        if gear == 0 {
            return 0.0;
        }
        self.plane(gear).loss_nm(omega_radps, t_fw_nm)
    }
    /// Axle loss torque at the axle input (gearbox output), N·m; 0 in neutral or without axle.
    pub fn axle_loss_nm(&self, gear: usize, omega_radps: f64, t_fw_nm: f64) -> f64 {
        match (&self.axle, gear) {
            (None, _) | (_, 0) => 0.0,
            (Some(a), g) => {
                let t_out = (t_fw_nm - self.gearbox_loss_nm(g, omega_radps, t_fw_nm)) * self.gear_ratio(g);
                a.plane.loss_nm(omega_radps / self.gear_ratio(g), t_out)
            }
        }
    }
    /// Wheel torque T_w = (T_fw − T_gb) γ_g γ_fd (5.10), including axle losses if modelled, N·m.
    pub fn wheel_torque_nm(&self, gear: usize, omega_radps: f64, t_fw_nm: f64) -> f64 {
        if gear == 0 {
            return 0.0;
        }
        let t_out = (t_fw_nm - self.gearbox_loss_nm(gear, omega_radps, t_fw_nm)) * self.gear_ratio(gear);
        let t_ax = match &self.axle {
            Some(a) => a.plane.loss_nm(omega_radps / self.gear_ratio(gear), t_out),
            None => 0.0,
        };
        (t_out - t_ax) * self.final_drive
    }
    /// Flywheel torque that gives wheel torque `t_w_nm` in `gear` at `omega` (inverse of
    /// [`Self::wheel_torque_nm`]), N·m.
    pub fn flywheel_torque_for_wheel_nm(&self, gear: usize, omega_radps: f64, t_w_nm: f64) -> f64 {
        if gear == 0 {
            return 0.0;
        }
        let gr = self.gear_ratio(gear);
        let t_ax_out = t_w_nm / self.final_drive;
        let t_out = match &self.axle {
            Some(a) => a.plane.input_for_output(omega_radps / gr, t_ax_out),
            None => t_ax_out,
        };
        self.plane(gear).input_for_output(omega_radps, t_out / gr)
    }
    /// Mass factor c_m (5.2); gear 0 (neutral) gives γ_g = 0.
    pub fn mass_factor(&self, gear: usize) -> f64 {
        let mr2 = self.mass_kg * self.wheel_radius_m * self.wheel_radius_m;
        let g = if gear == 0 { 0.0 } else { self.total_ratio(gear) };
        (mr2 + self.wheel_inertia_kgm2 + g * g * self.engine_inertia_kgm2) / mr2
    }
    /// Rolling force −m g c_r cos α, N.
    pub fn rolling_force_n(&self, grade: f64) -> f64 {
        -self.mass_kg * self.g_mps2 * self.cr * grade.atan().cos()
    }
    /// Air force −½ ρ A_f c_d v², N.
    pub fn air_force_n(&self, v_mps: f64) -> f64 {
        -0.5 * self.rho_kg_m3 * self.af_m2 * self.cd * v_mps * v_mps
    }
    /// Gravity force −m g sin α, N.
    pub fn grade_force_n(&self, grade: f64) -> f64 {
        -self.mass_kg * self.g_mps2 * grade.atan().sin()
    }
    /// Sum of environmental forces F_env(v, α) (5.3), N, negative when resisting.
    pub fn env_force_n(&self, v_mps: f64, grade: f64) -> f64 {
        self.rolling_force_n(grade) + self.air_force_n(v_mps) + self.grade_force_n(grade)
    }
    /// Specific energy e = e_ideal γ_c of 5.13, J/kg.
    pub fn specific_energy_j_per_kg(&self) -> f64 {
        self.e_ideal_j_per_kg * self.gamma_c
    }
    /// Fuel equivalent of raising the engine speed from ω1 to ω2: I_e (ω2² − ω1²)/2 / e with
    /// e = e_ideal γ_c (5.13), g; 0 when ω2 ≤ ω1.
    pub fn gear_change_fuel_g(&self, omega1_radps: f64, omega2_radps: f64) -> f64 {
        if omega2_radps <= omega1_radps {
            return 0.0;
        }
        let de = 0.5 * self.engine_inertia_kgm2 * (omega2_radps * omega2_radps - omega1_radps * omega1_radps);
        de / self.specific_energy_j_per_kg() * 1000.0
    }
    /// Time of a gear change τ_g, s.
    pub fn shift_time_s(&self) -> f64 {
        self.shift_time_s
    }
    /// Maximum braking force magnitude, N.
    pub fn max_brake_force_n(&self) -> f64 {
        self.max_brake_force_n
    }
}

#[cfg(test)]
mod tests;
