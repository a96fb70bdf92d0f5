//! `corridor optimize highway` on the real AAC2016 road (issue 7): the output contract of
//! `summary.json`, and at the benchmark's 40 t the look-ahead controller finishes within the time
//! limit, stays below v_max and burns less fuel than both baselines. (25 t and 60 t:
//! `cargo test -p corridor-optimizer -- --ignored aac2016_study`.)

use corridor_pipeline::commands::optimize_highway::{Args, run};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn aac2016_40t_contract_and_savings() {
    let out = std::env::temp_dir().join(format!("corridor-golden-highway-{}", std::process::id()));
    let args = Args {
        road: root().join("sample-data/roads/aac2016/sodertalje_norrkoping_road.csv"),
        vehicle: "aac2016".into(),
        mass_kg: Some(40_000.0),
        plan_mass_kg: None,
        vmean_kmh: 80.0,
        vmax_kmh: 91.0,
        vmin_kmh: 45.0,
        neutral_engine_off: false,
        out: out.clone(),
    };
    let code = run(args, &corridor_pipeline::cli::Global { quiet: true }).unwrap();
    assert_eq!(code, 0);
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let limit = s["time_limit_s"].as_f64().expect("time_limit_s");
    // 118.86 km at 80 km/h
    assert!((limit - 118_860.0 / (80.0 / 3.6)).abs() < 30.0, "time limit {limit}");
    let ctrls = s["controllers"].as_array().expect("controllers");
    let mut fuel = std::collections::BTreeMap::new();
    for c in ctrls {
        let name = c["name"].as_str().unwrap().to_string();
        for k in ["fuel_l_per_10km", "fuel_g", "trip_time_s", "v_max_kmh"] {
            assert!(c[k].is_number(), "{name}: no {k}");
        }
        assert!(c["sections"].is_object(), "{name}: no sections");
        let t = c["trip_time_s"].as_f64().unwrap();
        assert!(t <= limit + 1e-6, "{name}: {t} s over the limit {limit} s");
        assert!(c["v_max_kmh"].as_f64().unwrap() <= 91.0 + 1e-9, "{name} exceeds 91 km/h");
        fuel.insert(name, c["fuel_l_per_10km"].as_f64().unwrap());
    }
    let la = fuel["lookahead"];
    for (name, f) in &fuel {
        if name != "lookahead" {
            assert!(la < *f, "look-ahead {la} l/10 km not below {name} {f}");
        }
        // plausible heavy-truck highway consumption, l/10 km
        assert!((1.0..6.0).contains(f), "{name}: {f} l/10 km");
    }
    for f in ["trajectory.parquet", "sections.csv", "highway.svg"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    std::fs::remove_dir_all(&out).ok();
}
