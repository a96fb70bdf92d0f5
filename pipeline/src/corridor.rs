//! Stage `corridor` on disk: the `corridor` table ([`corridor_schemas::CORRIDOR`]) written from
//! and read back into [`corridor_optimizer::corridor::Corridor`], the figure of the corridor
//! against distance (thesis figure 3.5: reference, corridor, altitude), a plain-text account
//! of the statistics fallbacks and corridor issues, and a reader of the
//! `deceleration_stats` table into a [`DecelTable`].
//!
//! Flow: reference cycle + `deceleration_stats` + vehicle ─► `build_corridor`
//! (thesis 3.3.1, see `corridor_optimizer::corridor`) ─► `corridor.parquet`, `corridor.svg`.

use crate::cycle::{f64_column_required, table_metadata};
use crate::plot::{Figure, Panel, Series};
use crate::{Error, Result};
use corridor_optimizer::corridor::{Corridor, CorridorBuild, RateSource};
use corridor_optimizer::mps_to_kmh;
use corridor_optimizer::stats::{DecelBin, DecelTable};
use corridor_schemas::CORRIDOR;
use polars::prelude::*;
use std::path::Path;

/// The `corridor` table of a corridor.
pub fn corridor_frame(c: &Corridor) -> Result<DataFrame> {
    let f = |name: &str, v: &Vec<f64>| Column::new(name.into(), v.as_slice());
    let cols = vec![
        f("s_m", &c.s_m),
        f("v_ref_mps", &c.v_ref_mps),
        f("v_lo_mps", &c.v_lo_mps),
        f("v_hi_mps", &c.v_hi_mps),
        f("grade", &c.grade),
        f("alt_m", &c.alt_m),
        Column::new("section".into(), c.section.as_slice()),
    ];
    debug_assert_eq!(cols.iter().map(|c| c.name().as_str()).collect::<Vec<_>>(), CORRIDOR.names());
    DataFrame::new_infer_height(cols).map_err(|e| Error::Other(format!("corridor frame: {e}")))
}

/// Writes `corridor.parquet` (atomic) with the settings JSON in the metadata.
pub fn write_corridor(path: &Path, c: &Corridor, settings_json: String) -> Result<()> {
    let mut df = corridor_frame(c)?;
    crate::io::write_parquet(path, &mut df, &table_metadata(&CORRIDOR, settings_json))
}

/// Reads a `corridor` table (for the optimisers).
pub fn read_corridor(path: &Path) -> Result<Corridor> {
    let df = crate::io::read_parquet(path)?;
    let g = |name: &str| f64_column_required(&df, name, path);
    let section = f64_column_required(&df, "section", path)?.into_iter().map(|x| x as u32).collect();
    let c = Corridor {
        s_m: g("s_m")?,
        v_ref_mps: g("v_ref_mps")?,
        v_lo_mps: g("v_lo_mps")?,
        v_hi_mps: g("v_hi_mps")?,
        grade: g("grade")?,
        alt_m: g("alt_m")?,
        section,
    };
    if c.len() < 2 || c.s_m.windows(2).any(|w| w[1] <= w[0]) {
        return Err(Error::Rejected { path: path.into(), reason: "s_m must have at least two strictly increasing values".into() });
    }
    Ok(c)
}

/// Reads deceleration statistics: a `deceleration_stats.parquet` written by `corridor stats`
/// (through [`crate::stats_table::read_decel_table`], binning from its metadata), or a `.csv`
/// file with the header `bin1,bin2,count,dmu_mps2,sigma_mps2` (lines starting with `#` are
/// comments; bins of 5 km/h up to 90 km/h) for hand-made tables and fixtures.
pub fn read_decel_stats(path: &Path) -> Result<DecelTable> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
        return read_decel_stats_csv(path);
    }
    crate::stats_table::read_decel_table(path)
}

fn read_decel_stats_csv(path: &Path) -> Result<DecelTable> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let bad = |line: usize, why: String| Error::Rejected { path: path.into(), reason: format!("line {line}: {why}") };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (hl, header) = lines.next().ok_or_else(|| bad(1, "empty file".into()))?;
    if header.replace(' ', "") != "bin1,bin2,count,dmu_mps2,sigma_mps2" {
        return Err(bad(hl, format!("header `{header}`, expected `bin1,bin2,count,dmu_mps2,sigma_mps2`")));
    }
    let mut bins = Vec::new();
    for (line, l) in lines {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != 5 {
            return Err(bad(line, format!("{} fields, expected 5", f.len())));
        }
        let int = |i: usize| f[i].parse::<u64>().map_err(|_| bad(line, format!("`{}` is not a whole number", f[i])));
        let num = |i: usize| f[i].parse::<f64>().map_err(|_| bad(line, format!("`{}` is not a number", f[i])));
        bins.push(DecelBin { bin1: int(0)? as u32, bin2: int(1)? as u32, count: int(2)?, dmu_mps2: num(3)?, sigma_mps2: num(4)? });
    }
    Ok(DecelTable { bin_width_kmh: 5.0, top_kmh: 90.0, bins })
}

/// Keeps the points of a polyline that a plot needs: the ends and every point whose removal
/// would move the line by more than `tol_y` at that x (greedy, in order). A 1 m corridor of a
/// 28 km cycle has 28 000 points, mostly on straight lines.
pub fn simplify(x: &[f64], y: &[f64], tol_y: f64) -> (Vec<f64>, Vec<f64>) {
    let n = x.len().min(y.len());
    if n <= 2 {
        return (x[..n].to_vec(), y[..n].to_vec());
    }
    let (mut ox, mut oy) = (vec![x[0]], vec![y[0]]);
    let mut anchor = 0usize;
    for k in 1..n - 1 {
        // can the segment anchor → k+1 stand in for every point anchor+1 ..= k ?
        let (x0, y0, x1, y1) = (x[anchor], y[anchor], x[k + 1], y[k + 1]);
        let ok = (anchor + 1..=k).all(|j| {
            let t = (x[j] - x0) / (x1 - x0);
            (y0 + t * (y1 - y0) - y[j]).abs() <= tol_y
        });
        if !ok {
            ox.push(x[k]);
            oy.push(y[k]);
            anchor = k;
        }
    }
    ox.push(x[n - 1]);
    oy.push(y[n - 1]);
    (ox, oy)
}

/// Figure 3.5: reference speed (solid) and corridor (dashed) in km/h over distance in km, and
/// the altitude below.
pub fn corridor_figure(title: &str, c: &Corridor) -> Figure {
    let x_km: Vec<f64> = c.s_m.iter().map(|s| s / 1000.0).collect();
    let kmh = |v: &[f64]| v.iter().map(|&x| mps_to_kmh(x)).collect::<Vec<_>>();
    let line = |label: &str, y: Vec<f64>, color: &str, tol: f64| {
        let (xs, ys) = simplify(&x_km, &y, tol);
        Series::new(label, xs, ys, color)
    };
    let speed = Panel {
        y_label: "speed [km/h]".into(),
        series: vec![
            line("reference", kmh(&c.v_ref_mps), "#222", 1e-6),
            line("upper bound", kmh(&c.v_hi_mps), "#c0392b", 0.05).dashed(),
            line("lower bound", kmh(&c.v_lo_mps), "#2471a3", 0.05).dashed(),
        ],
        ..Default::default()
    };
    let alt = Panel {
        y_label: "altitude [m]".into(),
        series: vec![line("altitude", c.alt_m.clone(), "#5d6d7e", 0.05)],
        ..Default::default()
    };
    Figure { title: title.into(), x_label: "distance [km]".into(), panels: vec![speed, alt], width: 1100.0, panel_height: 260.0 }
}

/// Human-readable account of a build: drops, fallbacks (each), issues (each).
pub fn describe_build(b: &CorridorBuild) -> Vec<String> {
    let c = &b.corridor;
    let mut out = vec![format!(
        "corridor: {} points, ds = {} m, {:.3} km, {} sections, {} drops ({} stops), {} fallbacks, {} issues",
        c.len(),
        c.ds_m(),
        (c.s_m[c.len() - 1] - c.s_m[0]) / 1000.0,
        c.n_sections(),
        b.drops.len(),
        b.drops.iter().filter(|d| d.stop).count(),
        b.fallbacks.len(),
        b.issues.len()
    )];
    for f in &b.fallbacks {
        let used = match &f.used {
            RateSource::Table => "the pair itself".to_string(),
            RateSource::Nearest { bin1, bin2, bin_distance } => {
                format!("nearest pair ({bin1}, {bin2}) at bin distance {bin_distance}")
            }
            RateSource::Default => "the configured default".to_string(),
        };
        out.push(format!(
            "fallback at s = {:.0} m: drop {:.1} → {:.1} km/h, bins ({}, {}) {:?}; used {used}: dµ = {:.3} m/s², Σ = {:.3} m/s²",
            f.s_m,
            mps_to_kmh(f.v1_mps),
            mps_to_kmh(f.v2_mps),
            f.bin1,
            f.bin2,
            f.reason,
            f.dmu_mps2,
            f.sigma_mps2
        ));
    }
    for i in &b.issues {
        out.push(format!(
            "issue {:?} from s = {:.0} m to {:.0} m (worst at {:.0} m, {:.2} km/h short): {}",
            i.kind,
            i.s_from_m,
            i.s_to_m,
            i.worst_s_m,
            mps_to_kmh(i.worst_shortfall_mps),
            i.detail
        ));
    }
    out
}

/// Caps a corridor's lower bound at the reachable speed
/// ([`corridor_optimizer::corridor::cap_lower_bound_to_reach`]) and describes what it did in
/// one line (`None` where nothing was capped): `label` names the corridor, e.g. `corridor (4
/// km/h, 1)`. The optimisers call this before solving unless asked to keep the bound as built.
pub fn cap_lower_bound(c: &mut Corridor, force: &corridor_optimizer::force::ForceModel, label: &str) -> Option<String> {
    let capped = corridor_optimizer::corridor::cap_lower_bound_to_reach(c, force);
    let worst = capped.iter().max_by(|a, b| a.worst_shortfall_mps.total_cmp(&b.worst_shortfall_mps))?;
    let stretches = capped.iter().map(|i| format!("{:.0}–{:.0} m", i.s_from_m, i.s_to_m)).collect::<Vec<_>>().join(", ");
    Some(format!(
        "{label}: v_lo capped on {} stretch(es) ({stretches}), by up to {:.2} km/h at {:.0} m ({})",
        capped.len(),
        mps_to_kmh(worst.worst_shortfall_mps),
        worst.worst_s_m,
        worst.detail
    ))
}

/// The metadata value describing how the optimisers treated the lower bound.
pub fn lower_bound_policy(keep: bool) -> String {
    if keep {
        "as built".to_string()
    } else {
        format!(
            "capped {:.1} km/h under the fastest reachable speed where it lies above it",
            mps_to_kmh(corridor_optimizer::corridor::REACH_MARGIN_MPS)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_stats_fixture_reads() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/cases/corridor-fixture/deceleration_stats.csv");
        let t = read_decel_stats(&p).unwrap();
        assert_eq!(t.bins.len(), 132);
        assert_eq!(t.get(2, 0).unwrap().count, 26);
        assert!(t.get(7, 3).unwrap().sigma_mps2.is_nan());
        assert!(t.get(10, 5).is_none());
    }

    /// The optimisers' capping line names the corridor, the stretch and the worst cap, and is
    /// absent where nothing is capped (a flat road); the policy text follows the margin.
    #[test]
    fn capping_is_described_once_per_corridor_and_only_where_it_caps() {
        use corridor_optimizer::corridor::{CorridorSettings, build_corridor};
        use corridor_optimizer::cycle::ReferenceCycle;
        let f = corridor_optimizer::force::ForceModel::default();
        // a constant 80 km/h without stops has no drops: no statistics needed
        let t = DecelTable { bin_width_kmh: 5.0, top_kmh: 90.0, bins: vec![] };
        let built = |text: &str| {
            let cyc = ReferenceCycle::from_vdri(&format!("<s>,<v>,<grad>,<stop>\n{text}"), "t").unwrap();
            build_corridor(&cyc, &t, &f, &CorridorSettings::default()).unwrap().corridor
        };
        let mut flat = built("0,80,0,0\n3000,80,0,0\n");
        let before = flat.clone();
        assert_eq!(cap_lower_bound(&mut flat, &f, "flat"), None);
        assert_eq!(flat, before);
        let mut climb = built("0,80,0,0\n1000,80,6,0\n2000,80,0,0\n3500,80,0,0\n");
        let line = cap_lower_bound(&mut climb, &f, "corridor (4 km/h, 1)").unwrap();
        assert!(line.starts_with("corridor (4 km/h, 1): v_lo capped on 1 stretch(es) ("), "{line}");
        assert!(climb.v_lo_mps.iter().zip(&built("0,80,0,0\n1000,80,6,0\n2000,80,0,0\n3500,80,0,0\n").v_lo_mps).any(|(a, b)| a < b));
        assert_eq!(lower_bound_policy(true), "as built");
        assert!(lower_bound_policy(false).starts_with("capped 0.1 km/h under"), "{}", lower_bound_policy(false));
    }

    #[test]
    fn simplify_keeps_corners_and_drops_collinear_points() {
        let x: Vec<f64> = (0..=100).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|&v| if v < 50.0 { v } else { 100.0 - v }).collect();
        let (sx, sy) = simplify(&x, &y, 1e-9);
        assert_eq!(sx, vec![0.0, 50.0, 100.0]);
        assert_eq!(sy, vec![0.0, 50.0, 0.0]);
        // a step keeps both sides of the step
        let y: Vec<f64> = x.iter().map(|&v| if v < 30.0 { 1.0 } else { 2.0 }).collect();
        let (sx, _) = simplify(&x, &y, 1e-9);
        assert_eq!(sx, vec![0.0, 29.0, 30.0, 100.0]);
    }

    #[test]
    fn corridor_table_roundtrip_and_stats_reader() {
        let c = Corridor {
            s_m: vec![0.0, 1.0, 2.0],
            v_ref_mps: vec![0.0, 5.0, 0.0],
            v_lo_mps: vec![0.0, 1.0, 0.0],
            v_hi_mps: vec![0.0, 6.0, 0.0],
            grade: vec![0.0, 0.01, 0.0],
            alt_m: vec![0.0, 0.0, 0.01],
            section: vec![0, 0, 0],
        };
        let dir = std::env::temp_dir().join(format!("corridor-cor-{}", std::process::id()));
        let path = dir.join("corridor.parquet");
        write_corridor(&path, &c, "{}".into()).unwrap();
        assert_eq!(read_corridor(&path).unwrap(), c);
        let df = crate::io::read_parquet(&path).unwrap();
        assert_eq!(df.get_column_names().iter().map(|c| c.as_str()).collect::<Vec<_>>(), CORRIDOR.names());

        std::fs::remove_dir_all(&dir).unwrap();
    }
}
