//! Hand-written SVG figures (no plotting dependency): stacked line-chart panels sharing an x axis,
//! shaded x-spans (e.g. neutral stretches), and heat maps (thesis figures 3.3–3.5, 4.2, 5.7, 6.5).
//! SVG is plain text, so figures are stable across machines and open in any browser.

use std::fmt::Write as _;

/// One polyline.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// CSS colour.
    pub color: String,
    /// Dashed line.
    pub dashed: bool,
    /// Draw as step function (value holds until the next x).
    pub step: bool,
}

impl Series {
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, color: impl Into<String>) -> Self {
        Series { label: label.into(), x, y, color: color.into(), dashed: false, step: false }
    }
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
    pub fn step(mut self) -> Self {
        self.step = true;
        self
    }
}

/// A shaded span over x (e.g. "neutral" between x0 and x1).
#[derive(Debug, Clone)]
pub struct Span {
    pub x0: f64,
    pub x1: f64,
    pub color: String,
}

/// One panel of a figure.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    pub y_label: String,
    pub series: Vec<Series>,
    pub spans: Vec<Span>,
    /// Fixed y range; auto when `None`.
    pub y_range: Option<(f64, f64)>,
}

/// Stacked panels sharing one x axis.
#[derive(Debug, Clone, Default)]
pub struct Figure {
    pub title: String,
    pub x_label: String,
    pub panels: Vec<Panel>,
    /// Width in px (default 1000).
    pub width: f64,
    /// Height of one panel in px (default 260).
    pub panel_height: f64,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// "Nice" tick positions covering [lo, hi].
pub fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * step {
        out.push(if t.abs() < 1e-12 * step { 0.0 } else { t });
        t += step;
    }
    out
}

fn fmt_tick(v: f64) -> String {
    if v.abs() >= 1000.0 || v.fract().abs() < 1e-9 {
        format!("{v:.0}")
    } else if (v * 10.0).fract().abs() < 1e-9 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

fn finite_range(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (lo <= hi).then_some((lo, hi))
}

impl Figure {
    /// Renders the figure as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        let width = if self.width > 0.0 { self.width } else { 1000.0 };
        let ph = if self.panel_height > 0.0 { self.panel_height } else { 260.0 };
        // the legend sits right of the plot at ml + pw + 35: widen the margin for long labels
        // (about 7 px per character at font-size 12) instead of clipping them
        let longest = self.panels.iter().flat_map(|p| p.series.iter().map(|s| s.label.chars().count())).max().unwrap_or(0);
        let mr = (45.0 + 7.0 * longest as f64).min(0.45 * width).max(170.0);
        let (ml, mt, mb, gap) = (70.0, 40.0, 50.0, 30.0);
        let n = self.panels.len().max(1) as f64;
        let height = mt + mb + n * ph + (n - 1.0) * gap;
        let pw = width - ml - mr;
        let (x_lo, x_hi) = finite_range(self.panels.iter().flat_map(|p| p.series.iter().flat_map(|s| s.x.iter().copied())))
            .unwrap_or((0.0, 1.0));
        let x_hi = if x_hi > x_lo { x_hi } else { x_lo + 1.0 };
        let sx = |x: f64| ml + (x - x_lo) / (x_hi - x_lo) * pw;
        let mut svg = String::new();
        let _ = writeln!(svg, r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="12">"#);
        let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(svg, r#"<text x="{}" y="22" font-size="15" text-anchor="middle">{}</text>"#, width / 2.0, esc(&self.title));
        for (i, panel) in self.panels.iter().enumerate() {
            let top = mt + i as f64 * (ph + gap);
            let (y_lo, y_hi) = panel.y_range.or_else(|| {
                finite_range(panel.series.iter().flat_map(|s| s.y.iter().copied())).map(|(lo, hi)| {
                    let pad = ((hi - lo) * 0.05).max(1e-9);
                    (lo - pad, hi + pad)
                })
            }).unwrap_or((0.0, 1.0));
            let y_hi = if y_hi > y_lo { y_hi } else { y_lo + 1.0 };
            let sy = |y: f64| top + ph - (y - y_lo) / (y_hi - y_lo) * ph;
            for span in &panel.spans {
                let (a, b) = (sx(span.x0.max(x_lo)), sx(span.x1.min(x_hi)));
                if b > a {
                    let _ = writeln!(svg, r#"<rect x="{a:.2}" y="{top:.2}" width="{:.2}" height="{ph:.2}" fill="{}" fill-opacity="0.25"/>"#, b - a, span.color);
                }
            }
            let _ = writeln!(svg, r##"<rect x="{ml}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="#333"/>"##);
            for t in ticks(y_lo, y_hi, 5) {
                let y = sy(t);
                let _ = writeln!(svg, r##"<line x1="{ml}" x2="{:.2}" y1="{y:.2}" y2="{y:.2}" stroke="#ddd"/><text x="{}" y="{:.2}" text-anchor="end">{}</text>"##, ml + pw, ml - 6.0, y + 4.0, fmt_tick(t));
            }
            for t in ticks(x_lo, x_hi, 8) {
                let x = sx(t);
                let _ = writeln!(svg, r##"<line x1="{x:.2}" x2="{x:.2}" y1="{top}" y2="{:.2}" stroke="#eee"/>"##, top + ph);
                if i + 1 == self.panels.len() {
                    let _ = writeln!(svg, r#"<text x="{x:.2}" y="{:.2}" text-anchor="middle">{}</text>"#, top + ph + 16.0, fmt_tick(t));
                }
            }
            let _ = writeln!(svg, r#"<text transform="translate(16,{:.2}) rotate(-90)" text-anchor="middle">{}</text>"#, top + ph / 2.0, esc(&panel.y_label));
            for (j, s) in panel.series.iter().enumerate() {
                let mut d = String::new();
                let mut pen_up = true;
                for k in 0..s.x.len().min(s.y.len()) {
                    let (x, y) = (s.x[k], s.y[k]);
                    if !(x.is_finite() && y.is_finite()) {
                        pen_up = true;
                        continue;
                    }
                    let (px, py) = (sx(x), sy(y.clamp(y_lo, y_hi)));
                    if pen_up {
                        let _ = write!(d, "M{px:.2},{py:.2}");
                        pen_up = false;
                    } else {
                        if s.step {
                            let _ = write!(d, "H{px:.2}");
                        }
                        let _ = write!(d, "L{px:.2},{py:.2}");
                    }
                }
                let dash = if s.dashed { r#" stroke-dasharray="6,4""# } else { "" };
                let _ = writeln!(svg, r#"<path d="{d}" fill="none" stroke="{}" stroke-width="1.4"{dash}/>"#, s.color);
                let ly = top + 14.0 + j as f64 * 16.0;
                let _ = writeln!(svg, r#"<line x1="{:.2}" x2="{:.2}" y1="{ly:.2}" y2="{ly:.2}" stroke="{}" stroke-width="2"{dash}/><text x="{:.2}" y="{:.2}">{}</text>"#, ml + pw + 10.0, ml + pw + 30.0, s.color, ml + pw + 35.0, ly + 4.0, esc(&s.label));
            }
        }
        let _ = writeln!(svg, r#"<text x="{:.2}" y="{:.2}" text-anchor="middle">{}</text>"#, ml + pw / 2.0, height - 12.0, esc(&self.x_label));
        svg.push_str("</svg>\n");
        svg
    }
}

/// A heat map over a grid of cells (e.g. dµ over start/end speed bins, thesis figures 3.3/3.4).
#[derive(Debug, Clone)]
pub struct HeatMap {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Cell edges along x (len = nx + 1).
    pub x_edges: Vec<f64>,
    /// Cell edges along y (len = ny + 1).
    pub y_edges: Vec<f64>,
    /// values[iy][ix]; NaN cells are drawn empty.
    pub values: Vec<Vec<f64>>,
    /// Unit shown on the colour bar.
    pub unit: String,
}

/// Viridis-like colour ramp for t in [0, 1].
fn ramp(t: f64) -> String {
    const STOPS: [(f64, f64, f64); 5] = [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (253.0, 231.0, 37.0)];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let c = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    format!("rgb({},{},{})", c(a.0, b.0), c(a.1, b.1), c(a.2, b.2))
}

impl HeatMap {
    /// Renders the heat map with a colour bar and the value printed in each cell.
    pub fn to_svg(&self) -> String {
        let (w, h, ml, mt, mb, mr) = (760.0, 640.0, 70.0, 40.0, 50.0, 110.0);
        let (pw, ph) = (w - ml - mr, h - mt - mb);
        let (x0, x1) = (self.x_edges[0], *self.x_edges.last().unwrap_or(&1.0));
        let (y0, y1) = (self.y_edges[0], *self.y_edges.last().unwrap_or(&1.0));
        let sx = |x: f64| ml + (x - x0) / (x1 - x0) * pw;
        let sy = |y: f64| mt + ph - (y - y0) / (y1 - y0) * ph;
        let (lo, hi) = finite_range(self.values.iter().flatten().copied()).unwrap_or((0.0, 1.0));
        let span = if hi > lo { hi - lo } else { 1.0 };
        let mut svg = String::new();
        let _ = writeln!(svg, r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11">"#);
        let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/><text x="{}" y="22" font-size="15" text-anchor="middle">{}</text>"#, w / 2.0, esc(&self.title));
        for (iy, row) in self.values.iter().enumerate() {
            for (ix, v) in row.iter().enumerate() {
                if !v.is_finite() || ix + 1 >= self.x_edges.len() || iy + 1 >= self.y_edges.len() {
                    continue;
                }
                let (a, b) = (sx(self.x_edges[ix]), sx(self.x_edges[ix + 1]));
                let (c, d) = (sy(self.y_edges[iy + 1]), sy(self.y_edges[iy]));
                let t = (v - lo) / span;
                let fg = if t > 0.6 { "black" } else { "white" };
                let _ = writeln!(svg, r#"<rect x="{a:.1}" y="{c:.1}" width="{:.1}" height="{:.1}" fill="{}"/><text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="8" fill="{fg}">{v:.2}</text>"#, b - a, d - c, ramp(t), (a + b) / 2.0, (c + d) / 2.0 + 3.0);
            }
        }
        let _ = writeln!(svg, r##"<rect x="{ml}" y="{mt}" width="{pw}" height="{ph}" fill="none" stroke="#333"/>"##);
        for t in ticks(x0, x1, 9) {
            let _ = writeln!(svg, r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#, sx(t), mt + ph + 15.0, fmt_tick(t));
        }
        for t in ticks(y0, y1, 9) {
            let _ = writeln!(svg, r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#, ml - 5.0, sy(t) + 4.0, fmt_tick(t));
        }
        let _ = writeln!(svg, r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#, ml + pw / 2.0, h - 12.0, esc(&self.x_label));
        let _ = writeln!(svg, r#"<text transform="translate(16,{:.1}) rotate(-90)" text-anchor="middle">{}</text>"#, mt + ph / 2.0, esc(&self.y_label));
        let bx = ml + pw + 25.0;
        for k in 0..50 {
            let t = k as f64 / 49.0;
            let y = mt + ph - (k as f64 + 1.0) / 50.0 * ph;
            let _ = writeln!(svg, r#"<rect x="{bx:.1}" y="{y:.1}" width="18" height="{:.1}" fill="{}"/>"#, ph / 50.0 + 0.5, ramp(t));
        }
        let _ = writeln!(svg, r#"<text x="{:.1}" y="{:.1}">{}</text><text x="{:.1}" y="{:.1}">{}</text><text x="{:.1}" y="{:.1}">{}</text>"#, bx + 22.0, mt + 10.0, fmt_tick(hi), bx + 22.0, mt + ph, fmt_tick(lo), bx, mt - 8.0, esc(&self.unit));
        svg.push_str("</svg>\n");
        svg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice_and_cover_range() {
        assert_eq!(ticks(0.0, 100.0, 5), vec![0.0, 20.0, 40.0, 60.0, 80.0, 100.0]);
        let t = ticks(0.3, 2.7, 5);
        assert_eq!(t, vec![0.5, 1.0, 1.5, 2.0, 2.5]);
    }

    #[test]
    fn figure_renders_all_series_and_spans() {
        let fig = Figure {
            title: "t".into(),
            x_label: "s [m]".into(),
            panels: vec![Panel {
                y_label: "v".into(),
                series: vec![Series::new("a", vec![0.0, 1.0], vec![0.0, 1.0], "red"), Series::new("b", vec![0.0, 1.0], vec![1.0, 0.0], "blue").dashed()],
                spans: vec![Span { x0: 0.2, x1: 0.4, color: "green".into() }],
                y_range: None,
            }],
            ..Default::default()
        };
        let svg = fig.to_svg();
        assert_eq!(svg.matches("<path").count(), 2);
        assert!(svg.contains("fill=\"green\""));
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    }
}
