//! Reference cycles on disk: reads VECTO `.vdri` distance cycles and the Parquet
//! `reference_cycle` table ([`corridor_schemas::REFERENCE_CYCLE`]) into
//! [`corridor_optimizer::cycle::ReferenceCycle`], and writes that table. The row semantics
//! (a row holds until the next; v = 0 is a stop point; altitude integrated from the grade) are
//! those of [`corridor_optimizer::cycle`] (thesis section 3.2).
//!
//! Flow: cycle file ─► [`read_reference_cycle`] ─► `build_corridor` (stage `corridor`).

use crate::{Error, Result};
use corridor_optimizer::cycle::ReferenceCycle;
use corridor_schemas::REFERENCE_CYCLE;
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// Reads a reference cycle by extension: `.vdri` / `.csv` (VECTO text with a `<s>,<v>,…`
/// header) or `.parquet` (`reference_cycle` table). The name is the file stem.
pub fn read_reference_cycle(path: &Path) -> Result<ReferenceCycle> {
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    match ext.as_str() {
        "parquet" | "pq" => read_reference_cycle_parquet(path),
        "vdri" | "csv" => {
            let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
            let name = stem(path);
            ReferenceCycle::from_vdri(&text, &name).map_err(|e| Error::Rejected { path: path.into(), reason: e.to_string() })
        }
        _ => Err(Error::Rejected {
            path: path.into(),
            reason: format!("unknown cycle format `.{ext}`: expected .vdri, .csv (VECTO distance cycle) or .parquet (reference_cycle)"),
        }),
    }
}

fn stem(path: &Path) -> String {
    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
}

/// One Float64 column (any numeric type is cast); `None` for nulls. Errors name the file and
/// the column, and list the columns present when it is missing.
pub fn f64_column(df: &DataFrame, name: &str, path: &Path) -> Result<Vec<Option<f64>>> {
    let col = df.column(name).map_err(|_| Error::Rejected {
        path: path.into(),
        reason: format!(
            "no column `{name}`; columns are: {}",
            df.get_column_names().iter().map(|c| c.as_str()).collect::<Vec<_>>().join(", ")
        ),
    })?;
    let cast = col.cast(&DataType::Float64).map_err(|e| Error::Rejected {
        path: path.into(),
        reason: format!("column `{name}` ({}) is not numeric: {e}", col.dtype()),
    })?;
    let ca = cast.f64().map_err(|e| Error::polars(path, e))?;
    Ok(ca.iter().collect())
}

/// Like [`f64_column`], but nulls are refused (naming the first null row).
pub fn f64_column_required(df: &DataFrame, name: &str, path: &Path) -> Result<Vec<f64>> {
    let v = f64_column(df, name, path)?;
    v.iter()
        .enumerate()
        .map(|(i, x)| x.ok_or_else(|| Error::Rejected { path: path.into(), reason: format!("column `{name}`: null in row {i}") }))
        .collect()
}

/// Reads a Parquet `reference_cycle` table. `alt_m` may be absent or all null/NaN: then the
/// altitude is integrated from the grade; `stop_s` may be absent (0), `grade` too (flat).
pub fn read_reference_cycle_parquet(path: &Path) -> Result<ReferenceCycle> {
    let df = crate::io::read_parquet(path)?;
    let has = |c: &str| df.get_column_names().iter().any(|n| n.as_str() == c);
    let s_m = f64_column_required(&df, "s_m", path)?;
    let v_ref_mps = f64_column_required(&df, "v_ref_mps", path)?;
    let grade = if has("grade") { f64_column_required(&df, "grade", path)? } else { vec![0.0; s_m.len()] };
    let stop_s = if has("stop_s") { f64_column_required(&df, "stop_s", path)? } else { vec![0.0; s_m.len()] };
    let alt_m = if has("alt_m") {
        let a = f64_column(&df, "alt_m", path)?;
        if a.iter().all(|x| x.is_none_or(f64::is_nan)) {
            None
        } else if let Some(i) = a.iter().position(|x| x.is_none()) {
            return Err(Error::Rejected { path: path.into(), reason: format!("column `alt_m`: null in row {i} (others are set)") });
        } else {
            Some(a.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
        }
    } else {
        None
    };
    ReferenceCycle::from_rows(&stem(path), s_m, v_ref_mps, grade, alt_m, stop_s)
        .map_err(|e| Error::Rejected { path: path.into(), reason: e.to_string() })
}

/// The `reference_cycle` table of a cycle.
pub fn reference_cycle_frame(c: &ReferenceCycle) -> Result<DataFrame> {
    let cols: Vec<Column> = REFERENCE_CYCLE
        .names()
        .into_iter()
        .zip([&c.s_m, &c.v_ref_mps, &c.grade, &c.alt_m, &c.stop_s])
        .map(|(name, v)| Column::new(name.into(), v.as_slice()))
        .collect();
    DataFrame::new_infer_height(cols).map_err(|e| Error::Other(format!("reference_cycle frame: {e}")))
}

/// Metadata for a table: schema `<name>/<version>`, tool version, settings JSON.
pub fn table_metadata(table: &corridor_schemas::Table, settings_json: String) -> BTreeMap<String, String> {
    let mut md = BTreeMap::new();
    md.insert(corridor_schemas::META_SCHEMA.to_string(), format!("{}/{}", table.name, table.version));
    md.insert(corridor_schemas::META_TOOL_VERSION.to_string(), env!("CARGO_PKG_VERSION").to_string());
    md.insert(corridor_schemas::META_SETTINGS.to_string(), settings_json);
    md
}

/// Writes a cycle as a Parquet `reference_cycle` table (atomic, with metadata).
pub fn write_reference_cycle(path: &Path, c: &ReferenceCycle, settings_json: String) -> Result<()> {
    let mut df = reference_cycle_frame(c)?;
    crate::io::write_parquet(path, &mut df, &table_metadata(&REFERENCE_CYCLE, settings_json))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vecto(name: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample-data/cycles/vecto").join(name)
    }

    #[test]
    fn parquet_roundtrip_keeps_the_cycle() {
        let c = read_reference_cycle(&vecto("UrbanDelivery.vdri")).unwrap();
        let dir = std::env::temp_dir().join(format!("corridor-cycle-{}", std::process::id()));
        let path = dir.join("UrbanDelivery.parquet");
        write_reference_cycle(&path, &c, "{}".into()).unwrap();
        let back = read_reference_cycle(&path).unwrap();
        assert_eq!(back, c);
        let md = crate::io::read_parquet_metadata(&path).unwrap();
        assert_eq!(md.get(corridor_schemas::META_SCHEMA).map(String::as_str), Some("reference_cycle/1"));
        // without altitude: integrated from the grade, same result
        let mut df = reference_cycle_frame(&c).unwrap();
        let _ = df.drop_in_place("alt_m").unwrap();
        crate::io::write_parquet(&path, &mut df, &BTreeMap::new()).unwrap();
        let back = read_reference_cycle(&path).unwrap();
        for (a, b) in back.alt_m.iter().zip(&c.alt_m) {
            assert!((a - b).abs() < 1e-9);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_files_are_rejected_with_the_reason() {
        let dir = std::env::temp_dir().join(format!("corridor-cycle-bad-{}", std::process::id()));
        let path = dir.join("bad.parquet");
        let mut df = df!("s_m" => [0.0, 10.0], "speed" => [1.0, 2.0]).unwrap();
        crate::io::write_parquet(&path, &mut df, &BTreeMap::new()).unwrap();
        let e = read_reference_cycle(&path).unwrap_err().to_string();
        assert!(e.contains("no column `v_ref_mps`") && e.contains("speed"), "{e}");
        let mut df = df!("s_m" => [0.0, 0.0], "v_ref_mps" => [1.0, 2.0]).unwrap();
        crate::io::write_parquet(&path, &mut df, &BTreeMap::new()).unwrap();
        let e = read_reference_cycle(&path).unwrap_err().to_string();
        assert!(e.contains("does not increase"), "{e}");
        let e = read_reference_cycle(&dir.join("x.txt")).unwrap_err().to_string();
        assert!(e.contains("unknown cycle format"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
