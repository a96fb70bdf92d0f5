//! Golden totals of `corridor simulate` for every vehicle preset on the VECTO Urban Delivery and
//! Long Haul cycles (issue 3 "done when"). Expected files: `tests/cases/simulate-<preset>-<cycle>/
//! expected/summary.csv` (`key,value`, 6 significant digits); `GOLDEN_BLESS=1` rewrites them.

use corridor_pipeline::commands::simulate::{Args, run};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// 6 significant digits, so the file is readable and stable.
fn round6(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = 6 - 1 - x.abs().log10().floor() as i32;
    if digits > 0 { format!("{:.*}", digits as usize, x) } else { format!("{:.0}", (x / 10f64.powi(-digits)).round() * 10f64.powi(-digits)) }
}

fn check_case(preset: &str, cycle: &str) -> Result<(), String> {
    let case = root().join("tests/cases").join(format!("simulate-{preset}-{cycle}"));
    let out = std::env::temp_dir().join(format!("corridor-golden-simulate-{preset}-{cycle}-{}", std::process::id()));
    let args = Args {
        cycle: root().join(format!("sample-data/cycles/vecto/{cycle}.vdri")),
        vehicle: preset.to_string(),
        mass_kg: None,
        out: out.clone(),
        ds_m: 1.0,
        decel_mps2: 0.5,
    };
    let code = run(args, &corridor_pipeline::cli::Global { quiet: true }).map_err(|e| format!("{e:#}"))?;
    if code != 0 {
        return Err(format!("exit code {code}"));
    }
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    // the output contract
    for k in ["distance_m", "time_s", "fuel_g", "fuel_l_per_100km"] {
        assert!(summary[k].is_number(), "{preset} {cycle}: summary.json lacks {k}");
    }
    let energy = summary["energy_j"].as_object().unwrap();
    for k in ["traction", "air", "rolling", "grade", "braking", "engine_drag", "gearbox", "axle", "idle", "gear_change"] {
        assert!(energy[k].is_number(), "{preset} {cycle}: energy_j lacks {k}");
    }
    let df = corridor_pipeline::io::read_parquet(&out.join("trajectory.parquet")).unwrap();
    let names: Vec<String> = df.get_column_names().iter().map(|s| s.to_string()).collect();
    assert_eq!(names, corridor_schemas_names(), "{preset} {cycle}: trajectory columns");
    let mut csv = String::from("key,value\n");
    for k in ["distance_m", "time_s", "fuel_g", "fuel_l_per_100km", "n_gear_changes"] {
        csv += &format!("{k},{}\n", round6(summary[k].as_f64().unwrap()));
    }
    let mut keys: Vec<&String> = energy.keys().filter(|k| *k != "balance_residual").collect();
    keys.sort();
    for k in keys {
        csv += &format!("energy_j.{k},{}\n", round6(energy[k].as_f64().unwrap()));
    }
    std::fs::remove_dir_all(&out).ok();
    let expected_path = case.join("expected/summary.csv");
    if std::env::var_os("GOLDEN_BLESS").is_some() {
        std::fs::create_dir_all(expected_path.parent().unwrap()).unwrap();
        std::fs::write(&expected_path, &csv).unwrap();
    }
    let want = std::fs::read_to_string(&expected_path).map_err(|e| format!("{}: {e} (run with GOLDEN_BLESS=1)", expected_path.display()))?;
    if want != csv {
        let mut diff = format!("{}: golden mismatch (GOLDEN_BLESS=1 rewrites)\n", expected_path.display());
        for (a, b) in want.lines().zip(csv.lines()) {
            if a != b {
                diff += &format!("  expected {a}\n  got      {b}\n");
            }
        }
        return Err(diff);
    }
    Ok(())
}

fn corridor_schemas_names() -> Vec<String> {
    [
        "s_m", "t_s", "v_mps", "v_target_mps", "grade", "alt_m", "gear", "mode", "engine_speed_rpm", "t_fw_nm",
        "f_traction_n", "f_brake_n", "fuel_g",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

#[test]
fn simulate_totals_per_preset_on_urban_delivery_and_long_haul() {
    let mut failures = Vec::new();
    for preset in corridor_optimizer::vehicle::PRESETS {
        for cycle in ["UrbanDelivery", "LongHaul"] {
            if let Err(e) = check_case(preset, cycle) {
                failures.push(e);
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn round6_is_six_significant_digits() {
    assert_eq!(round6(123456.78), "123457");
    assert_eq!(round6(1.23456789), "1.23457");
    assert_eq!(round6(-0.000123456789), "-0.000123457");
    assert_eq!(round6(12345678.0), "12345700");
}
