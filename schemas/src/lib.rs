//! `corridor-schemas`: every table that crosses a stage boundary, declared once — name, version
//! and columns with type, unit and meaning. The pipeline derives its Polars schemas and input
//! validation from these declarations, and `schemas/TABLES.md` is generated from them (a test
//! keeps it current: `GOLDEN_BLESS=1 cargo test -p corridor-schemas` rewrites it).

#![forbid(unsafe_code)]

/// Logical column type (mapped to Arrow/Polars types by the pipeline).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DType {
    Utf8,
    Bool,
    Int32,
    Int64,
    UInt32,
    UInt64,
    Float64,
}

impl DType {
    /// Name as shown in TABLES.md.
    pub fn name(self) -> &'static str {
        match self {
            DType::Utf8 => "utf8",
            DType::Bool => "bool",
            DType::Int32 => "int32",
            DType::Int64 => "int64",
            DType::UInt32 => "uint32",
            DType::UInt64 => "uint64",
            DType::Float64 => "float64",
        }
    }
}

/// One column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    pub name: &'static str,
    pub dtype: DType,
    /// SI unit (or "-" for dimensionless, "" for labels).
    pub unit: &'static str,
    pub doc: &'static str,
}

/// One table: a file name stem, a version bumped on any incompatible change, and its columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Table {
    pub name: &'static str,
    pub version: u32,
    pub doc: &'static str,
    pub columns: &'static [Column],
}

impl Table {
    /// The column of that name.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.name == name)
    }
    /// Column names in order.
    pub fn names(&self) -> Vec<&'static str> {
        self.columns.iter().map(|c| c.name).collect()
    }
}

const fn col(name: &'static str, dtype: DType, unit: &'static str, doc: &'static str) -> Column {
    Column { name, dtype, unit, doc }
}

use DType::*;

/// Parquet key-value metadata key holding the settings JSON.
pub const META_SETTINGS: &str = "corridor.settings";
/// Key holding `<table>/<version>`.
pub const META_SCHEMA: &str = "corridor.schema";
/// Key holding the digest of the inputs.
pub const META_INPUT_DIGEST: &str = "corridor.input_digest";
/// Key holding the tool version.
pub const META_TOOL_VERSION: &str = "corridor.version";

/// Default fleet-log columns (input).
pub const FLEET_LOG: Table = Table {
    name: "fleet_log",
    version: 1,
    doc: "Fleet speed log (input). Names and units are settings; these are the defaults.",
    columns: &[
        col("vehicle_id", Utf8, "", "Vehicle identifier (or a hive partition `vehicle_id=…`)."),
        col("trip_id", Utf8, "", "Trip identifier; optional: without it a trip ends at a gap > 10 min."),
        col("ts_us", Int64, "µs", "Sample time, µs since the Unix epoch, UTC."),
        col("speed_mps", Float64, "m/s", "Vehicle speed (Float32 accepted)."),
    ],
};

/// Reference cycle (input or output of `corridor corridor`): rows as in VECTO `.vdri`.
pub const REFERENCE_CYCLE: Table = Table {
    name: "reference_cycle",
    version: 1,
    doc: "Reference cycle v_r(s) (thesis 3.2). Row i holds from s_m[i] to the next row; a row with v_ref_mps = 0 is a stop at that point (the truck then drives on at the next positive target speed). Sparse rows (VECTO style) or a uniform grid.",
    columns: &[
        col("s_m", Float64, "m", "Distance from the start, strictly increasing."),
        col("v_ref_mps", Float64, "m/s", "Target speed; 0 at a stop."),
        col("grade", Float64, "-", "Road grade tan α (rise over run), holds to the next row."),
        col("alt_m", Float64, "m", "Altitude; null or NaN everywhere: integrated from the grade."),
        col("stop_s", Float64, "s", "Standing time at a stop (0 elsewhere)."),
    ],
};

/// Driving corridor (output of `corridor corridor`, input of the optimisers).
pub const CORRIDOR: Table = Table {
    name: "corridor",
    version: 1,
    doc: "Driving corridor v_lo(s) ≤ v ≤ v_hi(s) on a uniform distance grid (thesis 3.3.1, eq. 3.3).",
    columns: &[
        col("s_m", Float64, "m", "Distance from the start, uniform grid."),
        col("v_ref_mps", Float64, "m/s", "Reference speed v_r(s); 0 at stops."),
        col("v_lo_mps", Float64, "m/s", "Lower bound v_lo(s)."),
        col("v_hi_mps", Float64, "m/s", "Upper bound v_hi(s)."),
        col("grade", Float64, "-", "Road grade tan α over [s, s + ds)."),
        col("alt_m", Float64, "m", "Altitude."),
        col("section", UInt32, "", "Stop-to-stop section index (a stop ends its section)."),
    ],
};

/// Every table in the project, in flow order (for TABLES.md).
pub fn all_tables() -> Vec<&'static Table> {
    vec![&FLEET_LOG, &REFERENCE_CYCLE, &CORRIDOR]
}

/// Renders TABLES.md.
pub fn tables_markdown() -> String {
    let mut out = String::from("# Tables\n\nGenerated from `schemas/src/lib.rs` (do not edit; `GOLDEN_BLESS=1 cargo test -p corridor-schemas` rewrites it).\n");
    for t in all_tables() {
        out.push_str(&format!("\n## `{}` (version {})\n\n{}\n\n| column | type | unit | meaning |\n|---|---|---|---|\n", t.name, t.version, t.doc));
        for c in t.columns {
            out.push_str(&format!("| `{}` | {} | {} | {} |\n", c.name, c.dtype.name(), c.unit, c.doc));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_md_is_current() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("TABLES.md");
        let want = tables_markdown();
        if std::env::var_os("GOLDEN_BLESS").is_some() {
            std::fs::write(&path, &want).unwrap();
        }
        let have = std::fs::read_to_string(&path).unwrap_or_default();
        assert_eq!(have, want, "schemas/TABLES.md is stale: run GOLDEN_BLESS=1 cargo test -p corridor-schemas");
    }

    #[test]
    fn column_names_are_unique_per_table() {
        for t in all_tables() {
            let mut names = t.names();
            names.sort();
            names.dedup();
            assert_eq!(names.len(), t.columns.len(), "duplicate column in {}", t.name);
        }
    }
}
