//! Parquet and JSON output shared by every stage: atomic writes (temp file + rename) and the
//! key-value metadata (settings, schema version, input digest) that makes every number traceable.

use crate::{Error, Result};
use polars::prelude::*;
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

/// Temp path beside `path` for an atomic write.
fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(format!(".{}.tmp", std::process::id()));
    path.with_file_name(name)
}

/// Writes `write` into a temp file beside `path`, then renames it over `path`, so a reader never
/// sees a half-written file. Creates the parent directory.
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut File) -> Result<()>) -> Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    let tmp = tmp_path(path);
    let result = (|| {
        let mut f = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        write(&mut f)?;
        f.sync_all().map_err(|e| Error::io(&tmp, e))?;
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `df` to `path` atomically (zstd) with `metadata` as Parquet file key-value metadata.
pub fn write_parquet(path: &Path, df: &mut DataFrame, metadata: &BTreeMap<String, String>) -> Result<()> {
    let kv = KeyValueMetadata::from_static(metadata.iter().map(|(k, v)| (k.clone(), v.clone())).collect());
    write_atomic(path, |f| {
        ParquetWriter::new(f)
            .with_compression(ParquetCompression::Zstd(None))
            .with_key_value_metadata(Some(kv))
            .finish(df)
            .map(|_| ())
            .map_err(|e| Error::polars(path, e))
    })
}

/// Reads a whole Parquet file.
pub fn read_parquet(path: &Path) -> Result<DataFrame> {
    let f = File::open(path).map_err(|e| Error::io(path, e))?;
    ParquetReader::new(f).finish().map_err(|e| Error::polars(path, e))
}

/// Reads the file-level key-value metadata of a Parquet file.
pub fn read_parquet_metadata(path: &Path) -> Result<BTreeMap<String, String>> {
    let f = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = ParquetReader::new(f);
    let md = reader.get_metadata().map_err(|e| Error::polars(path, e))?;
    Ok(md
        .key_value_metadata()
        .iter()
        .flatten()
        .map(|kv| (kv.key.clone(), kv.value.clone().unwrap_or_default()))
        .collect())
}

/// Writes pretty JSON atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    write_atomic(path, |f| {
        serde_json::to_writer_pretty(&mut *f, value).map_err(|e| Error::Other(format!("{}: {e}", path.display())))?;
        use std::io::Write;
        writeln!(f).map_err(|e| Error::io(path, e))
    })
}

/// Writes a text file (Markdown, SVG, CSV) atomically.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, |f| {
        use std::io::Write;
        f.write_all(text.as_bytes()).map_err(|e| Error::io(path, e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parquet_roundtrip_keeps_metadata() {
        let dir = std::env::temp_dir().join(format!("corridor-io-{}", std::process::id()));
        let path = dir.join("t.parquet");
        let mut df = df!("a" => [1.0f64, 2.0], "b" => ["x", "y"]).unwrap();
        let mut md = BTreeMap::new();
        md.insert("corridor.settings".to_string(), "{\"cutoff_hz\":1.0}".to_string());
        write_parquet(&path, &mut df, &md).unwrap();
        let back = read_parquet(&path).unwrap();
        assert_eq!(back.height(), 2);
        let md2 = read_parquet_metadata(&path).unwrap();
        assert_eq!(md2.get("corridor.settings"), md.get("corridor.settings"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
