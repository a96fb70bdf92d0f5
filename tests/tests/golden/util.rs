//! Shared helpers of the golden tests: workspace paths, temp dirs, CSV rendering of tables,
//! and the golden comparison with a bless mode (`GOLDEN_BLESS=1`) and a readable diff.

use polars::prelude::*;
use std::path::{Path, PathBuf};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// A fresh temp directory for one test.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("corridor-tests-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Renders selected columns of a DataFrame as CSV text: floats rounded to `decimals`, rows
/// sorted by their rendered text (so the comparison does not depend on row order).
pub fn csv(df: &DataFrame, cols: &[&str], decimals: usize) -> String {
    let series: Vec<Series> = cols.iter().map(|c| df.column(c).unwrap_or_else(|_| panic!("no column {c}")).as_materialized_series().clone()).collect();
    let mut rows = Vec::with_capacity(df.height());
    for i in 0..df.height() {
        let cells: Vec<String> = series
            .iter()
            .map(|s| match s.get(i).unwrap() {
                AnyValue::Float64(v) => fmt_f(v, decimals),
                AnyValue::Float32(v) => fmt_f(v as f64, decimals),
                AnyValue::Null => "null".into(),
                AnyValue::String(v) => v.to_string(),
                AnyValue::StringOwned(v) => v.to_string(),
                other => other.to_string(),
            })
            .collect();
        rows.push(cells.join(","));
    }
    rows.sort();
    let mut out = cols.join(",");
    out.push('\n');
    for r in rows {
        out.push_str(&r);
        out.push('\n');
    }
    out
}

fn fmt_f(v: f64, decimals: usize) -> String {
    if v.is_nan() {
        return "NaN".into();
    }
    let s = format!("{v:.decimals$}");
    // -0.000 and 0.000 are the same number.
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') { s.trim_start_matches('-').to_string() } else { s }
}

/// Line diff (LCS) of two texts, `-` expected, `+` got, with up to `ctx` lines of context.
pub fn diff(expected: &str, got: &str) -> String {
    let a: Vec<&str> = expected.lines().collect();
    let b: Vec<&str> = got.lines().collect();
    let (n, m) = (a.len(), b.len());
    let mut l = vec![vec![0u32; m + 1]; n + 1];
    for i in (0..n).rev() {
        for j in (0..m).rev() {
            l[i][j] = if a[i] == b[j] { l[i + 1][j + 1] + 1 } else { l[i + 1][j].max(l[i][j + 1]) };
        }
    }
    let (mut i, mut j, mut out, mut shown) = (0, 0, String::new(), 0);
    while (i < n || j < m) && shown < 60 {
        if i < n && j < m && a[i] == b[j] {
            i += 1;
            j += 1;
        } else if j < m && (i == n || l[i][j + 1] >= l[i + 1][j]) {
            out.push_str(&format!("+ {} (line {})\n", b[j], j + 1));
            j += 1;
            shown += 1;
        } else {
            out.push_str(&format!("- {} (line {})\n", a[i], i + 1));
            i += 1;
            shown += 1;
        }
    }
    if shown == 60 {
        out.push_str("… (diff truncated)\n");
    }
    out
}

/// Compares `got` with `tests/cases/<case>/expected/<name>`; `GOLDEN_BLESS=1` rewrites it.
pub fn golden(case: &str, name: &str, got: &str) {
    let path = root().join("tests/cases").join(case).join("expected").join(name);
    if std::env::var_os("GOLDEN_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|_| panic!("{} is missing: run GOLDEN_BLESS=1 cargo test --workspace --locked --test golden", path.display()));
    if want != got {
        panic!(
            "golden file {} differs (- expected, + got); if the change is intended, run GOLDEN_BLESS=1 cargo test --workspace --locked --test golden\n{}",
            path.display(),
            diff(&want, got)
        );
    }
}

#[test]
fn diff_shows_changed_lines() {
    let d = diff("a\nb\nc\n", "a\nx\nc\n");
    assert_eq!(d, "+ x (line 2)\n- b (line 2)\n");
    assert_eq!(diff("a\n", "a\n"), "");
}

#[test]
fn csv_sorts_rows_and_rounds() {
    let df = df!("k" => ["b", "a"], "v" => [1.23456f64, -0.00001]).unwrap();
    assert_eq!(csv(&df, &["k", "v"], 3), "k,v\na,0.000\nb,1.235\n");
}
