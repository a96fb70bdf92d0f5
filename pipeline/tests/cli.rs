//! The real `corridor` binary: exit codes, `--print-default-config`, config files and flags.

use std::path::PathBuf;
use std::process::Command;

fn corridor() -> Command {
    Command::new(env!("CARGO_BIN_EXE_corridor"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("corridor-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn good_log(path: &std::path::Path) {
    use polars::prelude::*;
    let n = 2400;
    let ts: Vec<i64> = (0..n).map(|i| 1_700_000_000_000_000 + i as i64 * 50_000).collect();
    let v: Vec<f64> = (0..n).map(|i| { let t = i as f64 / 20.0; if t < 30.0 { 20.0 } else if t < 50.0 { 20.0 - 0.8 * (t - 30.0) } else { 4.0 } }).collect();
    let mut df = df!("vehicle_id" => vec!["a"; n], "trip_id" => vec!["1"; n], "ts_us" => ts, "speed_mps" => v).unwrap();
    corridor_pipeline::io::write_parquet(path, &mut df, &Default::default()).unwrap();
}

#[test]
fn exit_codes_and_config() {
    let dir = tmp("exit");
    // Default config round trip: printed TOML parses back as a config file.
    let out = corridor().args(["stats", "--print-default-config"]).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("cutoff_hz = 1.0") && text.contains("speed_col = \"speed_mps\""), "{text}");
    std::fs::write(dir.join("c.toml"), &text).unwrap();

    good_log(&dir.join("in/good.parquet"));
    let run = |extra: &[&str]| {
        let mut c = corridor();
        c.args(["stats", "-q", "--config"]).arg(dir.join("c.toml")).arg(dir.join("in")).arg("--out").arg(dir.join("out")).args(extra);
        c.output().unwrap()
    };
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.join("out/deceleration_stats.parquet").exists());
    assert!(dir.join("out/dmu.svg").exists());

    std::fs::write(dir.join("in/bad.parquet"), b"PAR1 not really").unwrap();
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.parquet") && err.contains("not a readable Parquet file"), "{err}");
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("out/manifest.json")).unwrap()).unwrap();
    assert_eq!(m["inputs_rejected"], 1);
    assert_eq!(run(&["--strict"]).status.code(), Some(2));

    // Unknown keys in the config file are usage errors; so are bad flags.
    std::fs::write(dir.join("c.toml"), "[filter]\ncutoff_hz = 2.0\n").unwrap();
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("c.toml"));
    assert_eq!(corridor().args(["stats", "--speed-unit", "furlongs"]).output().unwrap().status.code(), Some(2));

    // Precedence: defaults < config file < flags; the settings used land in the manifest.
    std::fs::remove_file(dir.join("in/bad.parquet")).unwrap();
    std::fs::write(dir.join("c.toml"), "[chapter3.filter]\ncutoff_hz = 2.0\n[chapter3.detect]\ntrim_fraction = 0.2\n").unwrap();
    let o = run(&["--cutoff-hz", "1.5"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("out/manifest.json")).unwrap()).unwrap();
    assert_eq!(m["settings"]["chapter3"]["filter"]["cutoff_hz"], 1.5);
    assert_eq!(m["settings"]["chapter3"]["detect"]["trim_fraction"], 0.2);
    assert_eq!(m["settings"]["chapter3"]["filter"]["order"], 2);
}

#[test]
fn inspect_parquet() {
    let dir = tmp("inspect");
    good_log(&dir.join("a.parquet"));
    let o = corridor().arg("inspect").arg(dir.join("a.parquet")).output().unwrap();
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.contains("speed_mps: f64"), "{text}");
    assert!(text.contains("a/1: 2400 samples, ") && text.contains("median rate 20.000 Hz"), "{text}");
}
