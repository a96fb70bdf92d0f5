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
/// `**`; a leading dot must be matched literally), whose matching directories are walked and
/// whose matching files are taken when they have a log extension. A path that does not exist, a glob without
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
            let opts = glob::MatchOptions { require_literal_leading_dot: true, ..glob::MatchOptions::new() };
            let paths = glob::glob_with(input, opts).map_err(|e| crate::Error::Usage(format!("bad glob pattern `{input}`: {e}")))?;
            let mut matches: Vec<PathBuf> = paths.filter_map(|r| r.ok()).collect();
            matches.sort();
            for m in matches {
                // Like a directory walk, a pattern picks only log files by extension.
                if m.is_dir() || format_of(&m).is_some() {
                    add(m, &mut out)?;
                }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(p: &std::path::Path) {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, b"x").unwrap();
    }

    #[test]
    fn discovery_walks_trees_globs_and_dedups() {
        let d = std::env::temp_dir().join(format!("corridor-discover-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        for f in [
            "fleet/vehicle_id=a/date=2024-01-01/part-0.parquet",
            "fleet/vehicle_id=a/date=2024-01-02/part-0.PARQUET",
            "fleet/vehicle_id=b/date=2024-01-01/x.mcap",
            "fleet/vehicle_id=b/notes.txt",
            "fleet/.hidden/y.parquet",
            "fleet/_SUCCESS",
            "fleet/_tmp/z.parquet",
            "other/q.pq",
        ] {
            touch(&d.join(f));
        }
        let s = |p: &str| d.join(p).display().to_string();
        let files = discover_inputs(&[s("fleet"), s("fleet/vehicle_id=a/date=2024-01-01/part-0.parquet"), s("other/*.pq")]).unwrap();
        let got: Vec<(String, InputFormat)> =
            files.iter().map(|f| (f.path.strip_prefix(&d).unwrap().display().to_string(), f.format)).collect();
        assert_eq!(
            got,
            vec![
                ("fleet/vehicle_id=a/date=2024-01-01/part-0.parquet".to_string(), InputFormat::Parquet),
                ("fleet/vehicle_id=a/date=2024-01-02/part-0.PARQUET".to_string(), InputFormat::Parquet),
                ("fleet/vehicle_id=b/date=2024-01-01/x.mcap".to_string(), InputFormat::Mcap),
                ("other/q.pq".to_string(), InputFormat::Parquet),
            ]
        );
        let all = discover_inputs(&[format!("{}/fleet/**/*.parquet", d.display())]).unwrap();
        // Case-sensitive, and `*` does not match a leading dot (hidden files stay hidden).
        assert_eq!(all.len(), 2, "{all:?}");
        assert!(all[0].path.ends_with("fleet/_tmp/z.parquet"));
        let e = discover_inputs(&[s("missing")]).unwrap_err().to_string();
        assert!(e.contains("does not exist"), "{e}");
        let e = discover_inputs(&[s("fleet/vehicle_id=b/*.txt")]).unwrap_err().to_string();
        assert!(e.contains("holds no"), "{e}");
        // An explicitly named file is taken whatever its extension (it may be rejected later).
        assert_eq!(discover_inputs(&[s("fleet/vehicle_id=b/notes.txt")]).unwrap()[0].format, InputFormat::Parquet);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
