//! Readers for the VECTO component files used by the presets: `.vmap` fuel map, `.vfld`
//! full-load and drag curves, `.vtlm` transmission loss maps (CSV with a header line, optional
//! UTF-8 byte-order mark) and the JSON `.vgbx`, `.vveh`, `.veng` (with byte-order mark).
//!
//! Units are converted on reading: engine speed 1/min → rad/s, fuel g/h → g/s; torques stay N·m.

use super::map::{Curve, MapPoint};

/// rpm → rad/s.
pub fn rpm_to_radps(rpm: f64) -> f64 {
    rpm * std::f64::consts::PI / 30.0
}

/// rad/s → rpm.
pub fn radps_to_rpm(w: f64) -> f64 {
    w * 30.0 / std::f64::consts::PI
}

fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

fn parse_err(source: &str, line: usize, why: impl Into<String>) -> crate::Error {
    crate::Error::Parse { source_name: source.to_string(), line, why: why.into() }
}

/// Numeric CSV rows after the header line; at least `min_cols` numeric leading columns, empty
/// trailing fields ignored. Returns (line number, values).
fn numeric_rows(text: &str, source: &str, min_cols: usize) -> crate::Result<Vec<(usize, Vec<f64>)>> {
    let mut out = Vec::new();
    for (i, line) in strip_bom(text).lines().enumerate() {
        let line = line.trim();
        if i == 0 || line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut vals = Vec::new();
        for field in line.split(',') {
            let f = field.trim();
            if f.is_empty() {
                continue;
            }
            vals.push(f.parse::<f64>().map_err(|_| parse_err(source, i + 1, format!("not a number: `{f}`")))?);
        }
        if vals.len() < min_cols {
            return Err(parse_err(source, i + 1, format!("expected at least {min_cols} columns, got {}", vals.len())));
        }
        out.push((i + 1, vals));
    }
    if out.is_empty() {
        return Err(parse_err(source, 1, "no data rows"));
    }
    Ok(out)
}

/// `.vmap`: `engine speed [1/min], torque [Nm], fuel consumption [g/h]`.
pub fn read_vmap(text: &str, source: &str) -> crate::Result<Vec<MapPoint>> {
    numeric_rows(text, source, 3)?
        .into_iter()
        .map(|(line, v)| {
            if v[2] < 0.0 {
                return Err(parse_err(source, line, "negative fuel consumption"));
            }
            Ok(MapPoint { omega_radps: rpm_to_radps(v[0]), torque_nm: v[1], fuel_gps: v[2] / 3600.0 })
        })
        .collect()
}

/// `.vfld`: `n [1/min], Mfull [Nm], Mdrag [Nm], PT1 [s]`. Returns the full-load curve over ω
/// (rad/s) and the drag points (ω, T_d) with T_d = −Mdrag > 0.
pub fn read_vfld(text: &str, source: &str) -> crate::Result<(Curve, Vec<(f64, f64)>)> {
    let rows = numeric_rows(text, source, 3)?;
    let w: Vec<f64> = rows.iter().map(|(_, v)| rpm_to_radps(v[0])).collect();
    let full: Vec<f64> = rows.iter().map(|(_, v)| v[1]).collect();
    let drag: Vec<(f64, f64)> = rows.iter().map(|(_, v)| (rpm_to_radps(v[0]), -v[2])).collect();
    let curve = Curve::new(w, full).map_err(|e| parse_err(source, 2, e.to_string()))?;
    Ok((curve, drag))
}

/// `.vtlm`: `Input Speed [rpm], Input Torque [Nm], Torque Loss [Nm] (, Eff)`. Returns
/// (ω rad/s, T_in N·m, T_loss N·m).
pub fn read_vtlm(text: &str, source: &str) -> crate::Result<Vec<(f64, f64, f64)>> {
    Ok(numeric_rows(text, source, 3)?.into_iter().map(|(_, v)| (rpm_to_radps(v[0]), v[1], v[2])).collect())
}

/// Parses a VECTO JSON component file (`.vgbx`, `.vveh`, `.veng`) and returns its `Body`.
pub fn read_json_body(text: &str, source: &str) -> crate::Result<serde_json::Value> {
    let v: serde_json::Value =
        serde_json::from_str(strip_bom(text)).map_err(|e| parse_err(source, e.line(), e.to_string()))?;
    v.get("Body").cloned().ok_or_else(|| parse_err(source, 1, "no `Body` object"))
}

/// A number field of a JSON object.
pub fn json_f64(v: &serde_json::Value, key: &str, source: &str) -> crate::Result<f64> {
    v.get(key).and_then(|x| x.as_f64()).ok_or_else(|| parse_err(source, 1, format!("missing number `{key}`")))
}

/// A string field of a JSON object.
pub fn json_str<'a>(v: &'a serde_json::Value, key: &str, source: &str) -> crate::Result<&'a str> {
    v.get(key).and_then(|x| x.as_str()).ok_or_else(|| parse_err(source, 1, format!("missing string `{key}`")))
}

/// The gears of a `.vgbx`: entry 0 is the axle (ratio = final drive, its loss map), then the
/// engaged gears from 1st up. Returns (ratio, loss-map file name) per entry.
pub fn vgbx_gears(body: &serde_json::Value, source: &str) -> crate::Result<Vec<(f64, String)>> {
    let gears = body.get("Gears").and_then(|g| g.as_array()).ok_or_else(|| parse_err(source, 1, "missing `Gears`"))?;
    if gears.len() < 2 {
        return Err(parse_err(source, 1, "`Gears` needs the axle and at least one gear"));
    }
    gears.iter().map(|g| Ok((json_f64(g, "Ratio", source)?, json_str(g, "LossMap", source)?.to_string()))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_with_bom_and_trailing_field() {
        let t = "\u{feff}a,b,c,d\n0,-350,8.98,\n100,50,2.5,0.9\n";
        let r = read_vtlm(t, "x").unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].1, -350.0);
        assert!((r[1].0 - rpm_to_radps(100.0)).abs() < 1e-12);
    }

    #[test]
    fn bad_number_names_line() {
        let err = read_vmap("h\n1,2,3\n1,x,3\n", "m.vmap").unwrap_err().to_string();
        assert!(err.contains("m.vmap: line 3"), "{err}");
    }
}
