//! Reading `deceleration_stats.parquet` back: into the mergeable [`StatsTable`] (for
//! `corridor stats --merge`) or into the plain [`DecelTable`] the corridor builder uses
//! (thesis eqs. 3.4, 3.5: dµ(v1, v2), Σ(v1, v2)).
//!
//! The binning (width, top) comes from the `chapter3.detect` part of the `corridor.settings`
//! key-value metadata written by `corridor stats`.

use crate::aggregate::{BinStats, StatsTable};
use crate::detect::DetectSettings;
use crate::{Error, Result};
use corridor_optimizer::stats::DecelTable;
use corridor_schemas as schemas;
use polars::prelude::*;
use std::path::Path;

/// A stats table read back with its settings and input digest.
#[derive(Debug, Clone)]
pub struct StoredStats {
    /// The table with its sufficient statistics.
    pub table: StatsTable,
    /// `corridor.settings` of the file (JSON).
    pub settings: serde_json::Value,
    /// `corridor.input_digest` of the file.
    pub digest: String,
}

/// Reads `deceleration_stats.parquet` (or a directory holding it). Errors name the file and
/// what is wrong (missing metadata or column, invalid sufficient statistics in a row).
pub fn read_stats(path: &Path) -> Result<StoredStats> {
    let file = if path.is_dir() { path.join("deceleration_stats.parquet") } else { path.to_path_buf() };
    let bad = |what: String| Error::Rejected { path: file.clone(), reason: what };
    let md = crate::io::read_parquet_metadata(&file)?;
    let text = md
        .get(schemas::META_SETTINGS)
        .ok_or_else(|| bad(format!("no `{}` metadata: not a table written by corridor stats", schemas::META_SETTINGS)))?;
    let settings: serde_json::Value = serde_json::from_str(text).map_err(|e| bad(format!("bad settings metadata: {e}")))?;
    let detect: DetectSettings = serde_json::from_value(settings["chapter3"]["detect"].clone())
        .map_err(|e| bad(format!("settings metadata without a valid chapter3.detect: {e}")))?;
    let df = crate::io::read_parquet(&file)?;
    let series = |name: &str, dt: DataType| -> Result<Series> {
        let c = df.column(name).map_err(|_| bad(format!("missing column `{name}`")))?;
        c.as_materialized_series().cast(&dt).map_err(|e| bad(format!("column `{name}`: {e}")))
    };
    let b1: Vec<Option<u32>> = series("bin1", DataType::UInt32)?.u32().map_err(|e| Error::polars(&file, e))?.iter().collect();
    let b2: Vec<Option<u32>> = series("bin2", DataType::UInt32)?.u32().map_err(|e| Error::polars(&file, e))?.iter().collect();
    let count: Vec<Option<u64>> = series("count", DataType::UInt64)?.u64().map_err(|e| Error::polars(&file, e))?.iter().collect();
    let f64s = |name: &str| -> Result<Vec<f64>> {
        let s = series(name, DataType::Float64)?;
        Ok(s.f64().map_err(|e| Error::polars(&file, e))?.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
    };
    let (mean, m2, min, max) = (f64s("dmu_mps2")?, f64s("m2_m2ps4")?, f64s("min_rate_mps2")?, f64s("max_rate_mps2")?);
    let mut table = StatsTable::new(&detect);
    for i in 0..df.height() {
        let (Some(a), Some(b), Some(n)) = (b1[i], b2[i], count[i]) else {
            return Err(bad(format!("row {i}: null bin or count")));
        };
        if a >= detect.n_bins() || b >= detect.n_bins() {
            return Err(bad(format!("row {i}: bin ({a}, {b}) outside the {} bins of the settings", detect.n_bins())));
        }
        let s = BinStats::from_parts(n, mean[i], m2[i], min[i], max[i]).map_err(|e| bad(format!("row {i} (bins {a}, {b}): {e}")))?;
        table.insert(a, b, &s);
    }
    let digest = md.get(schemas::META_INPUT_DIGEST).cloned().unwrap_or_default();
    Ok(StoredStats { table, settings, digest })
}

/// Reads `deceleration_stats.parquet` (or a directory holding it) as the table the corridor
/// builder looks rates up in.
pub fn read_decel_table(path: &Path) -> Result<DecelTable> {
    Ok(read_stats(path)?.table.to_decel_table())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[test]
    fn foreign_or_damaged_tables_are_refused_with_the_reason() {
        let d = std::env::temp_dir().join(format!("corridor-stats-table-{}", std::process::id()));
        let p = d.join("deceleration_stats.parquet");
        let mut df = df!("bin1" => [3u32], "bin2" => [0u32]).unwrap();
        crate::io::write_parquet(&p, &mut df, &BTreeMap::new()).unwrap();
        let e = read_decel_table(&d).unwrap_err().to_string();
        assert!(e.contains("not a table written by corridor stats"), "{e}");
        let md = BTreeMap::from([(schemas::META_SETTINGS.to_string(), r#"{"chapter3":{"detect":{}}}"#.to_string())]);
        crate::io::write_parquet(&p, &mut df, &md).unwrap();
        let e = read_decel_table(&p).unwrap_err().to_string();
        assert!(e.contains("missing column `count`"), "{e}");
        let mut df = df!(
            "bin1" => [3u32], "bin2" => [0u32], "count" => [2u64], "dmu_mps2" => [1.0f64],
            "m2_m2ps4" => [-1.0f64], "min_rate_mps2" => [0.5f64], "max_rate_mps2" => [1.5f64]
        )
        .unwrap();
        crate::io::write_parquet(&p, &mut df, &md).unwrap();
        let e = read_decel_table(&p).unwrap_err().to_string();
        assert!(e.contains("row 0 (bins 3, 0)"), "{e}");
        df = df!(
            "bin1" => [3u32], "bin2" => [0u32], "count" => [2u64], "dmu_mps2" => [1.0f64],
            "m2_m2ps4" => [0.5f64], "min_rate_mps2" => [0.5f64], "max_rate_mps2" => [1.5f64]
        )
        .unwrap();
        crate::io::write_parquet(&p, &mut df, &md).unwrap();
        let t = read_decel_table(&p).unwrap();
        assert_eq!((t.bin_width_kmh, t.top_kmh, t.bins.len()), (5.0, 90.0, 1));
        assert_eq!((t.bins[0].count, t.bins[0].dmu_mps2, t.bins[0].sigma_mps2), (2, 1.0, 0.5f64.sqrt()));
        std::fs::remove_dir_all(&d).unwrap();
    }
}
