//! Ingest: fleet logs (Parquet or MCAP) normalised to speed traces per (vehicle_id, trip_id).
//!
//! OWNERS: stats helper (`parquet`, trip splitting, validation), mcap helper (`mcap`).

/// One trip's raw speed samples as read from a source, before segmentation and resampling.
/// Samples are in input order (sorting and de-duplication happen in the segment stage, which
/// counts them).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// Vehicle identifier.
    pub vehicle_id: String,
    /// Trip identifier within the vehicle.
    pub trip_id: String,
    /// Timestamps, µs since the Unix epoch (UTC).
    pub ts_us: Vec<i64>,
    /// Speed, m/s.
    pub speed_mps: Vec<f64>,
}
pub mod mcap;
pub mod parquet;

/// Format of an input file, by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InputFormat {
    /// Apache Parquet (`.parquet`, `.pq`, or any explicitly named file that is not `.mcap`).
    Parquet,
    /// MCAP (`.mcap`).
    Mcap,
}

/// One discovered input file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputFile {
    /// Path as found (relative inputs stay relative).
    pub path: std::path::PathBuf,
    /// Format by extension.
    pub format: InputFormat,
}

fn format_of(path: &std::path::Path) -> Option<InputFormat> {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("mcap") => Some(InputFormat::Mcap),
        Some("parquet") | Some("pq") => Some(InputFormat::Parquet),
        _ => None,
    }
}

/// Whether a directory entry is hidden or a marker file (`.x`, `_SUCCESS`, `_tmp`): skipped in walks.
fn is_hidden(name: &std::ffi::OsStr) -> bool {
    name.to_str().is_some_and(|n| n.starts_with('.') || n.starts_with('_'))
}

fn walk(dir: &std::path::Path, out: &mut Vec<InputFile>) -> crate::Result<()> {
    let rd = std::fs::read_dir(dir).map_err(|e| crate::Error::io(dir, e))?;
    let mut entries: Vec<_> = rd.filter_map(|e| e.ok()).map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.file_name().is_some_and(is_hidden) {
            continue;
        }
        if p.is_dir() {
            walk(&p, out)?;
        } else if let Some(format) = format_of(&p) {
            out.push(InputFile { path: p, format });
        }
    }
    Ok(())
}

/// Expands the command-line inputs into files: a file is taken as is (`.mcap` → MCAP, else
/// Parquet); a directory is walked recursively (sorted, hidden and `_`-prefixed entries
/// skipped) for `.parquet`, `.pq` and `.mcap` files, so hive-partitioned trees
/// (`vehicle_id=…/date=…/part.parquet`) work; anything else is a glob pattern (`*`, `?`, `[…]`,
/// `**`), whose matches are handled the same way. A path that does not exist, a glob without
/// matches or an input without any log file is a usage error. Duplicates are removed (first kept).
pub fn discover_inputs(inputs: &[String]) -> crate::Result<Vec<InputFile>> {
    use std::path::{Path, PathBuf};
    let mut out = Vec::new();
    for input in inputs {
        let before = out.len();
        let p = Path::new(input);
        let add = |p: PathBuf, out: &mut Vec<InputFile>| -> crate::Result<()> {
            if p.is_dir() {
                walk(&p, out)
            } else {
                let format = format_of(&p).unwrap_or(InputFormat::Parquet);
                out.push(InputFile { path: p, format });
                Ok(())
            }
        };
        if p.exists() {
            add(p.to_path_buf(), &mut out)?;
        } else if input.contains(['*', '?', '[']) {
            let paths = glob::glob(input).map_err(|e| crate::Error::Usage(format!("bad glob pattern `{input}`: {e}")))?;
            let mut matches: Vec<PathBuf> = paths.filter_map(|r| r.ok()).collect();
            matches.sort();
            for m in matches {
                add(m, &mut out)?;
            }
        } else {
            return Err(crate::Error::Usage(format!("input `{input}` does not exist")));
        }
        if out.len() == before {
            return Err(crate::Error::Usage(format!("input `{input}` holds no .parquet, .pq or .mcap file")));
        }
    }
    let mut seen = std::collections::HashSet::new();
    out.retain(|f| seen.insert(f.path.clone()));
    Ok(out)
}
