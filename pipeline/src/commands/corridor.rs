//! `corridor corridor`: builds the driving corridor of a reference cycle from deceleration
//! statistics (thesis 3.3.1) and writes `DIR/corridor.parquet`, `DIR/corridor.svg` (figure 3.5)
//! and `DIR/corridor_report.json` (drops with their rates, every statistics fallback, every
//! issue). Fallbacks and issues are also printed on stderr.

use anyhow::Context as _;
use corridor_optimizer::corridor::{CorridorSettings, build_corridor};
use corridor_optimizer::force::ForceModel;
use std::path::PathBuf;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Reference cycle: VECTO distance cycle (.vdri/.csv, `<s>,<v>,<grad>,<stop>`) or a Parquet
    /// `reference_cycle` table.
    #[arg(long, value_name = "FILE")]
    pub cycle: PathBuf,
    /// Deceleration statistics (`deceleration_stats.parquet` from `corridor stats`).
    #[arg(long, value_name = "FILE")]
    pub stats: PathBuf,
    /// Vehicle preset or TOML file; its force model (mass, power, force limits, resistances)
    /// bounds the acceleration after rises and is used to check the corridor.
    #[arg(long, value_name = "PRESET", default_value = "thesis-ch4")]
    pub vehicle: String,
    /// Corridor settings as TOML (fields of CorridorSettings); the flags below override it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Allowed deviation v∆ from a constant reference speed, km/h [default: 4; thesis benchmark 1].
    #[arg(long, value_name = "KMH")]
    pub dv: Option<f64>,
    /// Allowed standard deviations nΣ from the mean deceleration [default: 1; benchmark 0.5].
    #[arg(long, value_name = "N")]
    pub nsigma: Option<f64>,
    /// Fraction of maximum tractive power for the lower bound after a rise [default: 1.0
    /// (chapter 4); chapter 5 uses 0.6].
    #[arg(long, value_name = "F")]
    pub accel_power_fraction: Option<f64>,
    /// Speed both bounds are pinned to at stops, km/h [default: 0; chapter 5 uses 10].
    #[arg(long, value_name = "V")]
    pub stop_speed_kmh: Option<f64>,
    /// Grid step of the corridor, m [default: 1, exact for VECTO cycles; chapter 5 DP uses 10].
    #[arg(long, value_name = "M")]
    pub ds: Option<f64>,
    /// Lower v_lo to what full power reaches where the truck cannot follow it (climbs), and
    /// report each repaired stretch [default: off, unfollowable stretches are only reported].
    #[arg(long)]
    pub repair_lower_bound: bool,
    /// Cap v_lo 0.1 km/h under the fastest speed full power from v_hi reaches, wherever it lies
    /// above it (a climb too long for any run-up), as `optimize pmp` and `optimize mpc` do by
    /// default; each capped stretch is a `LowerCapped` issue. Unlike `--repair-lower-bound` it
    /// leaves every climb a run-up takes as built [default: off, the corridor as built].
    #[arg(long)]
    pub cap_lower_bound: bool,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// The force model of a preset. `thesis-ch4` is Table 4.1 (ForceModel::default()); every other
/// preset or file goes through the vehicle loader.
fn force_model(preset: &str) -> anyhow::Result<ForceModel> {
    if preset == "thesis-ch4" {
        return Ok(ForceModel::default());
    }
    Ok(super::load_vehicle(preset)?.force)
}

/// Settings from the config file (if any) with the flags applied, validated.
fn settings(a: &Args) -> anyhow::Result<CorridorSettings> {
    let mut s = match &a.config {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            toml::from_str(&text).with_context(|| format!("{}: not a corridor settings TOML", p.display()))?
        }
        None => CorridorSettings::default(),
    };
    if let Some(v) = a.dv {
        s.dv_kmh = v;
    }
    if let Some(v) = a.nsigma {
        s.nsigma = v;
    }
    if let Some(v) = a.accel_power_fraction {
        s.accel_power_fraction = v;
    }
    if let Some(v) = a.stop_speed_kmh {
        s.stop_speed_kmh = v;
    }
    if let Some(v) = a.ds {
        s.ds_m = v;
    }
    if a.repair_lower_bound {
        s.repair_lower_bound = true;
    }
    s.validate()?;
    Ok(s)
}

/// Runs the command.
pub fn run(args: Args, g: &crate::cli::Global) -> anyhow::Result<i32> {
    let st = settings(&args)?;
    let force = force_model(&args.vehicle)?;
    let cycle = super::read_cycle(&args.cycle)?;
    let stats = super::read_stats(&args.stats)?;
    let mut build = build_corridor(&cycle, &stats, &force, &st)?;
    if args.cap_lower_bound {
        let capped = corridor_optimizer::corridor::cap_lower_bound_to_reach(&mut build.corridor, &force);
        build.issues.extend(capped);
    }
    let settings_json = serde_json::json!({
        "corridor": &st,
        "lower_bound": crate::corridor::lower_bound_policy(!args.cap_lower_bound),
        "cycle": args.cycle.display().to_string(),
        "stats": args.stats.display().to_string(),
        "vehicle": &args.vehicle,
        "force_model": &force,
    })
    .to_string();
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    crate::corridor::write_corridor(&args.out.join("corridor.parquet"), &build.corridor, settings_json)?;
    let title = format!(
        "{}: corridor v∆ = {} km/h, nΣ = {} ({}, {} % power after rises)",
        cycle.name,
        st.dv_kmh,
        st.nsigma,
        args.vehicle,
        100.0 * st.accel_power_fraction
    );
    crate::io::write_text(&args.out.join("corridor.svg"), &crate::corridor::corridor_figure(&title, &build.corridor).to_svg())?;
    let report = serde_json::json!({
        "cycle": &cycle.name,
        "settings": &st,
        "n_points": build.corridor.len(),
        "drops": &build.drops,
        "fallbacks": &build.fallbacks,
        "issues": &build.issues,
        "lower_bound_capped": args.cap_lower_bound,
    });
    crate::io::write_json(&args.out.join("corridor_report.json"), &report)?;
    // fallbacks and issues are always printed: they change what the corridor means
    let lines = crate::corridor::describe_build(&build);
    for (i, l) in lines.iter().enumerate() {
        if i > 0 || !g.quiet {
            eprintln!("{l}");
        }
    }
    if !g.quiet {
        eprintln!("wrote {}/corridor.parquet, corridor.svg, corridor_report.json", args.out.display());
    }
    Ok(0)
}
