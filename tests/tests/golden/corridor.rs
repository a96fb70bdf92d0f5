//! Golden corridors: the VECTO Urban Delivery cycle through `corridor corridor` for the
//! thesis settings (v∆, nΣ) = (4 km/h, 1) and (1 km/h, 0.5) (sections 4.5.1–4.5.2), chapter 4
//! truck (Table 4.1), full power after rises, stops at 0, 1 m grid.
//!
//! The statistics are `sample-data/stats/deceleration_stats.parquet` (from `corridor stats` on
//! the sample-data fleet logs); a third case uses the synthetic fixture
//! `tests/cases/corridor-fixture/deceleration_stats.csv` to pin the fallbacks.
//!
//! Each case `tests/cases/corridor-urban-*/` holds `case.toml` (cycle, stats, settings) and
//! `expected/`: `corridor.csv` (every 10th grid point, speeds in km/h to 1e-3), `drops.csv`
//! (every drop: position, speeds, bins, rates, where the rates came from), `fallbacks.csv` and
//! `issues.csv`. `GOLDEN_BLESS=1 cargo test --workspace --locked --test golden` rewrites them.

use corridor_pipeline::cli::Global;
use corridor_pipeline::commands::corridor::{Args, run};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Compares `actual` with the expected file, or rewrites it under `GOLDEN_BLESS`; on a mismatch
/// panics with the first differing lines side by side.
fn check_golden(expected: &Path, actual: &str) {
    if std::env::var_os("GOLDEN_BLESS").is_some() {
        std::fs::create_dir_all(expected.parent().unwrap()).unwrap();
        std::fs::write(expected, actual).unwrap();
        return;
    }
    let want = std::fs::read_to_string(expected)
        .unwrap_or_else(|e| panic!("{}: {e} (run GOLDEN_BLESS=1 cargo test --workspace --locked --test golden)", expected.display()));
    if want == actual {
        return;
    }
    let (w, a): (Vec<_>, Vec<_>) = (want.lines().collect(), actual.lines().collect());
    let mut diff = String::new();
    let mut shown = 0;
    for i in 0..w.len().max(a.len()) {
        let (x, y) = (w.get(i).copied().unwrap_or("<none>"), a.get(i).copied().unwrap_or("<none>"));
        if x != y {
            diff.push_str(&format!("line {}:\n  expected: {x}\n  actual:   {y}\n", i + 1));
            shown += 1;
            if shown == 12 {
                break;
            }
        }
    }
    panic!(
        "{} differs ({} expected lines, {} actual):\n{diff}(GOLDEN_BLESS=1 cargo test --workspace --locked --test golden rewrites it)",
        expected.display(),
        w.len(),
        a.len()
    );
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    cycle: String,
    stats: String,
    vehicle: String,
    dv_kmh: f64,
    nsigma: f64,
    accel_power_fraction: f64,
    stop_speed_kmh: f64,
    ds_m: f64,
}

fn r3(x: f64) -> String {
    let v = (x * 1000.0).round() / 1000.0;
    format!("{}", if v == 0.0 { 0.0 } else { v })
}

fn run_case(name: &str) {
    let dir = root().join("tests/cases").join(name);
    let case: Case = toml::from_str(&std::fs::read_to_string(dir.join("case.toml")).unwrap()).unwrap();
    let out = std::env::temp_dir().join(format!("corridor-golden-{name}-{}", std::process::id()));
    let args = Args {
        cycle: root().join(&case.cycle),
        stats: root().join(&case.stats),
        vehicle: case.vehicle.clone(),
        config: None,
        dv: Some(case.dv_kmh),
        nsigma: Some(case.nsigma),
        accel_power_fraction: Some(case.accel_power_fraction),
        stop_speed_kmh: Some(case.stop_speed_kmh),
        ds: Some(case.ds_m),
        repair_lower_bound: false,
        cap_lower_bound: false,
        out: out.clone(),
    };
    assert_eq!(run(args, &Global { quiet: true }).unwrap(), 0);
    let c = corridor_pipeline::corridor::read_corridor(&out.join("corridor.parquet")).unwrap();
    assert!(std::fs::read_to_string(out.join("corridor.svg")).unwrap().starts_with("<svg"));
    let kmh = corridor_optimizer::mps_to_kmh;
    let mut csv = String::from("s_m,v_ref_kmh,v_lo_kmh,v_hi_kmh,grade,alt_m,section\n");
    for k in (0..c.len()).step_by(10) {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            r3(c.s_m[k]),
            r3(kmh(c.v_ref_mps[k])),
            r3(kmh(c.v_lo_mps[k])),
            r3(kmh(c.v_hi_mps[k])),
            (c.grade[k] * 1e6).round() / 1e6,
            r3(c.alt_m[k]),
            c.section[k]
        ));
    }
    check_golden(&dir.join("expected/corridor.csv"), &csv);

    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("corridor_report.json")).unwrap()).unwrap();
    let num = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let source = |v: &serde_json::Value| match v["kind"].as_str().unwrap() {
        "nearest" => format!("nearest({};{})", v["bin1"], v["bin2"]),
        other => other.to_string(),
    };
    let mut drops = String::from("s_m,v1_kmh,v2_kmh,bin1,bin2,stop,dmu_mps2,sigma_mps2,a_hi_mps2,a_lo_mps2,source\n");
    for d in report["drops"].as_array().unwrap() {
        let r = &d["rates"];
        drops.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{}\n",
            r3(num(d, "s_m")),
            r3(kmh(num(d, "v1_mps"))),
            r3(kmh(num(d, "v2_mps"))),
            d["bin1"],
            d["bin2"],
            d["stop"],
            r3(num(r, "dmu_mps2")),
            r3(num(r, "sigma_mps2")),
            r3(num(r, "a_hi_mps2")),
            r3(num(r, "a_lo_mps2")),
            source(&r["source"])
        ));
    }
    check_golden(&dir.join("expected/drops.csv"), &drops);
    let mut fb = String::from("s_m,bin1,bin2,reason,used,dmu_mps2,sigma_mps2\n");
    for f in report["fallbacks"].as_array().unwrap() {
        fb.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            r3(num(f, "s_m")),
            f["bin1"],
            f["bin2"],
            f["reason"]["kind"].as_str().unwrap(),
            source(&f["used"]),
            r3(num(f, "dmu_mps2")),
            r3(num(f, "sigma_mps2"))
        ));
    }
    check_golden(&dir.join("expected/fallbacks.csv"), &fb);
    let mut issues = String::from("kind,s_from_m,s_to_m,worst_s_m,worst_shortfall_kmh\n");
    for i in report["issues"].as_array().unwrap() {
        issues.push_str(&format!(
            "{},{},{},{},{}\n",
            i["kind"].as_str().unwrap(),
            r3(num(i, "s_from_m")),
            r3(num(i, "s_to_m")),
            r3(num(i, "worst_s_m")),
            r3(kmh(num(i, "worst_shortfall_mps")))
        ));
    }
    check_golden(&dir.join("expected/issues.csv"), &issues);
    // the corridor itself is consistent: v_lo ≤ v_hi, stops pinned
    for k in 0..c.len() {
        assert!(c.v_lo_mps[k] <= c.v_hi_mps[k] + 1e-9, "s = {}", c.s_m[k]);
        if c.v_ref_mps[k] == 0.0 {
            assert_eq!((c.v_lo_mps[k], c.v_hi_mps[k]), (0.0, 0.0));
        }
    }
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn corridor_urban_dv4_n1() {
    run_case("corridor-urban-dv4-n1");
}

#[test]
fn corridor_urban_dv1_n05() {
    run_case("corridor-urban-dv1-n0.5");
}

/// The synthetic fixture table misses some pairs and has one with a single sample, so this case
/// pins the fallback rules (nearest pair, then default) and their report.
#[test]
fn corridor_urban_fixture_dv4_n1() {
    run_case("corridor-urban-fixture-dv4-n1");
}
