//! Golden test of `corridor optimize dp` (thesis table 5.2) on a short cycle: the first 3216 m
//! of the VECTO Urban Delivery cycle, five stops (`tests/cases/dp-short/README.md`), with the
//! sample-data statistics, all five table 5.2 scenarios. The savings table is compared as
//! rounded CSV (solve times are left out: they are not reproducible). `GOLDEN_BLESS=1` rewrites
//! `tests/cases/dp-short/expected/savings.csv`.

use corridor_pipeline::cli::Global;
use corridor_pipeline::commands::optimize_dp::{Args, run};
use polars::prelude::*;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root").to_path_buf()
}

fn f64_col(df: &DataFrame, name: &str) -> Vec<f64> {
    df.column(name).unwrap().cast(&DataType::Float64).unwrap().f64().unwrap().iter().map(|v| v.unwrap_or(f64::NAN)).collect()
}

fn compare_golden(case: &str, file: &str, got: &str) {
    let path = root().join("tests/cases").join(case).join("expected").join(file);
    if std::env::var_os("GOLDEN_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e} (run with GOLDEN_BLESS=1 to create it)", path.display()));
    if want != got {
        let mut diff = String::new();
        for (i, (w, g)) in want.lines().zip(got.lines()).enumerate() {
            if w != g {
                diff.push_str(&format!("line {}:\n  - {w}\n  + {g}\n", i + 1));
            }
        }
        if want.lines().count() != got.lines().count() {
            diff.push_str(&format!("line count: expected {}, got {}\n", want.lines().count(), got.lines().count()));
        }
        panic!("{} differs (GOLDEN_BLESS=1 rewrites it):\n{diff}", path.display());
    }
}

#[test]
fn dp_savings_short_urban_delivery() {
    let case = root().join("tests/cases/dp-short");
    let out = std::env::temp_dir().join(format!("corridor-golden-dp-{}", std::process::id()));
    let args = Args {
        cycle: case.join("cycle.vdri"),
        stats: root().join("sample-data/stats/deceleration_stats.parquet"),
        vehicle: "thesis-ch5".into(),
        scenarios: "1:0.1:no,2:1:no,4:1:no,2:1:yes,4:1:yes".into(),
        benchmark: "1:0.1:no".into(),
        out: out.clone(),
        beta: 1.0,
        ds_m: 10.0,
        dv_mps: 0.1,
        stop_speed_kmh: 10.0,
        accel_power_fraction: 0.6,
        no_repair_lower_bound: false,
        time_tol_pct: 0.1,
        max_beta_iter: 40,
        config: None,
        no_svg: false,
    };
    let code = run(args, &Global { quiet: true }).expect("optimize dp runs");
    let df = corridor_pipeline::io::read_parquet(&out.join("savings.parquet")).unwrap();
    for col in ["dv_kmh", "nsigma", "neutral", "benchmark", "fuel_g", "trip_time_s", "beta", "savings_pct", "status", "solve_time_s"] {
        assert!(df.column(col).is_ok(), "savings.parquet lacks `{col}`");
    }
    // Output contract: one directory per scenario with its corridor and trajectory.
    for dir in ["1_0.1_gear", "2_1_gear", "4_1_gear", "2_1_neutral", "4_1_neutral"] {
        for f in ["corridor.parquet", "trajectory.parquet", "trajectory.svg"] {
            assert!(out.join(dir).join(f).exists(), "{dir}/{f} missing");
        }
        let t = corridor_pipeline::io::read_parquet(&out.join(dir).join("trajectory.parquet")).unwrap();
        for col in ["s_m", "t_s", "v_mps", "gear", "mode", "fuel_g"] {
            assert!(t.column(col).is_ok(), "{dir}/trajectory.parquet lacks `{col}`");
        }
    }
    let text = |name: &str| -> Vec<String> {
        let c = df.column(name).unwrap().cast(&DataType::String).unwrap();
        c.str().unwrap().iter().map(|v| v.unwrap_or("").to_string()).collect()
    };
    let (dv, ns, neutral, bench, status) = (f64_col(&df, "dv_kmh"), f64_col(&df, "nsigma"), text("neutral"), text("benchmark"), text("status"));
    let (fuel, time, beta, sav, nshare, gch) =
        (f64_col(&df, "fuel_g"), f64_col(&df, "trip_time_s"), f64_col(&df, "beta"), f64_col(&df, "savings_pct"), f64_col(&df, "neutral_share"), f64_col(&df, "gear_changes"));
    let mut csv = String::from("dv_kmh,nsigma,neutral,benchmark,status,fuel_g,trip_time_s,beta,savings_pct,neutral_share,gear_changes\n");
    for i in 0..df.height() {
        csv.push_str(&format!(
            "{},{},{},{},{},{:.1},{:.1},{:.3},{:.2},{:.3},{}\n",
            dv[i], ns[i], neutral[i], bench[i], status[i], fuel[i], time[i], beta[i], sav[i], nshare[i] + 0.0, gch[i]
        ));
    }
    compare_golden("dp-short", "savings.csv", &csv);
    // Equal trip time: every solved row within 0.1 % of the benchmark.
    let ib = bench.iter().position(|b| b == "true").unwrap();
    assert_eq!(status[ib], "solved", "the benchmark must solve on this stretch");
    // the thesis's pattern (table 5.2), independent of the blessed numbers: savings grow with
    // v∆, and allowing neutral saves more than not at the same width
    let row = |d: f64, n: bool| (0..df.height()).find(|&i| dv[i] == d && (neutral[i] == "true") == n).unwrap();
    for n in [false, true] {
        assert!(sav[row(4.0, n)] > sav[row(2.0, n)] && sav[row(2.0, n)] > 0.0, "savings grow with v∆ (neutral {n})");
    }
    for d in [2.0, 4.0] {
        assert!(sav[row(d, true)] > sav[row(d, false)], "neutral saves more at v∆ = {d}");
    }
    let tb = time[ib];
    for i in 0..df.height() {
        if status[i] == "solved" {
            assert!((time[i] - tb).abs() <= 1e-3 * tb, "row {i}: trip time {} vs benchmark {tb}", time[i]);
        }
    }
    assert_eq!(code, if status.iter().all(|s| s == "solved") { 0 } else { 3 });
    std::fs::remove_dir_all(&out).ok();
}
