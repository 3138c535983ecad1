//! Inline SVG charts of the report: histogram, bars, lines, a tour over task
//! positions and a heatmap. Each chart is a self-contained `<svg>` element
//! with a `<title>` on every mark for hover values; no script is needed.

use super::html::esc;
use std::fmt::Write;

const W: f64 = 640.0;
const H: f64 = 280.0;
const LEFT: f64 = 64.0;
const RIGHT: f64 = 16.0;
const TOP: f64 = 14.0;
const BOTTOM: f64 = 46.0;

/// Series colours (colour-blind safe, Okabe-Ito).
pub const PALETTE: [&str; 8] = [
    "#0072b2", "#e69f00", "#009e73", "#d55e00", "#cc79a7", "#56b4e9", "#f0e442", "#000000",
];

/// Round tick values covering `[lo, hi]`, about `n` of them.
fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    // Also a NaN bound: no ordering, no ticks to place.
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() * step;
    (0..)
        .map(|k| first + k as f64 * step)
        .take_while(|v| *v <= hi + step * 1e-9)
        .take(50)
        .collect()
}

/// A number for an axis label: short, no trailing zeros.
pub fn num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e6).contains(&a) {
        return format!("{v:.2e}");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// Data range padded so that a single value still spans an interval.
fn span(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 * (1.0 + lo.abs()) {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        return (lo - d, hi + d);
    }
    (lo, hi)
}

/// A plot area mapping data to pixels, with its axes.
struct Frame {
    x: (f64, f64),
    y: (f64, f64),
    log_y: bool,
    out: String,
}

impl Frame {
    fn new(x: (f64, f64), y: (f64, f64), log_y: bool, kind: &str) -> Self {
        let mut out = String::new();
        let _ = write!(
            out,
            r#"<svg class="chart-svg" data-kind="{kind}" viewBox="0 0 {W} {H}" width="{W}" height="{H}" xmlns="http://www.w3.org/2000/svg" role="img">"#
        );
        let (y0, y1) = if log_y {
            (y.0.max(1e-300).log10(), y.1.max(1e-300).log10())
        } else {
            y
        };
        Self {
            x,
            y: (y0, y1),
            log_y,
            out,
        }
    }

    fn px(&self, x: f64) -> f64 {
        LEFT + (x - self.x.0) / (self.x.1 - self.x.0) * (W - LEFT - RIGHT)
    }

    fn py(&self, y: f64) -> f64 {
        let y = if self.log_y { y.max(1e-300).log10() } else { y };
        H - BOTTOM - (y - self.y.0) / (self.y.1 - self.y.0) * (H - TOP - BOTTOM)
    }

    fn axes(&mut self, x_label: &str, y_label: &str, x_ticks: bool) {
        let (l, r, t, b) = (LEFT, W - RIGHT, TOP, H - BOTTOM);
        let _ = write!(
            self.out,
            r##"<rect x="{l}" y="{t}" width="{}" height="{}" fill="none" stroke="#999"/>"##,
            r - l,
            b - t
        );
        if x_ticks {
            for v in ticks(self.x.0, self.x.1, 6) {
                let x = self.px(v);
                let _ = write!(
                    self.out,
                    r##"<line x1="{x:.1}" y1="{b}" x2="{x:.1}" y2="{}" stroke="#999"/><text x="{x:.1}" y="{}" text-anchor="middle" class="tick">{}</text>"##,
                    b + 4.0,
                    b + 16.0,
                    num(v)
                );
            }
        }
        let y_values: Vec<f64> = if self.log_y {
            let (a, z) = (self.y.0.floor() as i32, self.y.1.ceil() as i32);
            (a..=z)
                .map(|e| 10f64.powi(e))
                .filter(|v| {
                    let l = v.log10();
                    l >= self.y.0 - 1e-9 && l <= self.y.1 + 1e-9
                })
                .collect()
        } else {
            ticks(self.y.0, self.y.1, 5)
        };
        for v in y_values {
            let y = self.py(v);
            let _ = write!(
                self.out,
                r##"<line x1="{}" y1="{y:.1}" x2="{r}" y2="{y:.1}" stroke="#eee"/><text x="{}" y="{:.1}" text-anchor="end" class="tick">{}</text>"##,
                l - 4.0,
                l - 6.0,
                y + 4.0,
                num(v)
            );
        }
        let _ = write!(
            self.out,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" class="label">{}</text><text transform="translate(14 {:.1}) rotate(-90)" text-anchor="middle" class="label">{}</text>"#,
            (l + r) / 2.0,
            H - 8.0,
            esc(x_label),
            (t + b) / 2.0,
            esc(y_label)
        );
    }

    fn finish(mut self) -> String {
        self.out.push_str("</svg>");
        self.out
    }
}

/// A histogram of `values` over `bins` equal bins.
pub fn histogram(values: &[f64], bins: usize, x_label: &str) -> String {
    let (lo, hi) = span(values.iter().copied());
    let bins = bins.max(1);
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for v in values.iter().filter(|v| v.is_finite()) {
        counts[(((v - lo) / width) as usize).min(bins - 1)] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let mut f = Frame::new((lo, hi), (0.0, top * 1.05), false, "histogram");
    f.axes(x_label, "count", true);
    for (k, c) in counts.iter().enumerate() {
        let (a, b) = (lo + k as f64 * width, lo + (k + 1) as f64 * width);
        let (x0, x1, y) = (f.px(a), f.px(b), f.py(*c as f64));
        let _ = write!(
            f.out,
            r#"<rect class="mark" x="{x0:.1}" y="{y:.1}" width="{:.1}" height="{:.1}" fill="{}"><title>{} to {}: {c}</title></rect>"#,
            (x1 - x0 - 1.0).max(0.5),
            (H - BOTTOM - y).max(0.0),
            PALETTE[0],
            num(a),
            num(b)
        );
    }
    f.finish()
}

/// Vertical bars, one per label; several series side by side.
pub fn bars(labels: &[String], series: &[(&str, Vec<f64>)], y_label: &str) -> String {
    let n = labels.len().max(1);
    let top = series
        .iter()
        .flat_map(|s| s.1.iter().copied())
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max);
    let bottom = series
        .iter()
        .flat_map(|s| s.1.iter().copied())
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::min);
    let top = if top > bottom { top } else { bottom + 1.0 };
    let mut f = Frame::new((0.0, n as f64), (bottom, top * 1.05), false, "bars");
    f.axes("", y_label, false);
    let group = (W - LEFT - RIGHT) / n as f64;
    let bar = (group * 0.8 / series.len().max(1) as f64).max(0.5);
    let every = n.div_ceil(40);
    for (i, label) in labels.iter().enumerate() {
        for (s, (name, values)) in series.iter().enumerate() {
            let Some(v) = values.get(i).copied().filter(|v| v.is_finite()) else {
                continue;
            };
            let x = f.px(i as f64) + group * 0.1 + s as f64 * bar;
            let (y0, y1) = (f.py(v.max(0.0)), f.py(v.min(0.0)));
            let _ = write!(
                f.out,
                r#"<rect class="mark" x="{x:.1}" y="{y0:.1}" width="{bar:.1}" height="{:.1}" fill="{}"><title>{} {}: {}</title></rect>"#,
                (y1 - y0).max(0.5),
                PALETTE[s % PALETTE.len()],
                esc(label),
                esc(name),
                num(v)
            );
        }
        if i % every == 0 {
            let x = f.px(i as f64 + 0.5);
            let _ = write!(
                f.out,
                r#"<text x="{x:.1}" y="{}" text-anchor="middle" class="tick">{}</text>"#,
                H - BOTTOM + 14.0,
                esc(&short(label, 14))
            );
        }
    }
    legend(&mut f.out, series.iter().map(|s| s.0));
    f.finish()
}

fn short(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        format!("{}…", s.chars().take(n - 1).collect::<String>())
    }
}

fn legend<'a>(out: &mut String, names: impl Iterator<Item = &'a str>) {
    let names: Vec<&str> = names.collect();
    // One series needs no legend; many would cover the plot (each mark has its title).
    if names.len() < 2 || names.len() > 8 {
        return;
    }
    for (k, name) in names.iter().enumerate() {
        let y = TOP + 12.0 + 14.0 * k as f64;
        let _ = write!(
            out,
            r#"<rect x="{}" y="{}" width="10" height="10" fill="{}"/><text x="{}" y="{y:.1}" class="tick" text-anchor="end">{}</text>"#,
            W - RIGHT - 14.0,
            y - 9.0,
            PALETTE[k % PALETTE.len()],
            W - RIGHT - 18.0,
            esc(name)
        );
    }
}

/// One named line of a line chart.
pub struct Series {
    /// Legend name.
    pub name: String,
    /// (x, y) points in x order.
    pub points: Vec<(f64, f64)>,
}

/// Lines over a shared x axis; `log_y` for magnitudes spanning decades.
pub fn lines(series: &[Series], x_label: &str, y_label: &str, log_y: bool) -> String {
    let usable = |y: &f64| y.is_finite() && (!log_y || *y > 0.0);
    let x = span(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let y = span(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)).filter(usable));
    let y = if log_y { (y.0.max(1e-300), y.1) } else { y };
    let mut f = Frame::new(x, y, log_y, "lines");
    f.axes(x_label, y_label, true);
    for (k, s) in series.iter().enumerate() {
        let mut d = String::new();
        let mut pen = false;
        for (px, py) in &s.points {
            if !usable(py) {
                pen = false;
                continue;
            }
            let _ = write!(d, "{}{:.1},{:.1}", if pen { " L" } else { " M" }, f.px(*px), f.py(*py));
            pen = true;
        }
        let _ = write!(
            f.out,
            r#"<path class="mark" d="{}" fill="none" stroke="{}" stroke-width="1.4"><title>{}</title></path>"#,
            d.trim(),
            PALETTE[k % PALETTE.len()],
            esc(&s.name)
        );
    }
    legend(&mut f.out, series.iter().map(|s| s.name.as_str()));
    f.finish()
}

/// Labelled points joined in `order` (a closed loop when `closed`): a tour drawn over task positions.
pub fn tour(points: &[(f64, f64, String)], order: &[usize], closed: bool, x_label: &str, y_label: &str) -> String {
    let mut x = span(points.iter().map(|p| p.0));
    let mut y = span(points.iter().map(|p| p.1));
    // Equal scales on both axes, so the view is not distorted.
    let (sx, sy) = ((x.1 - x.0) / (W - LEFT - RIGHT), (y.1 - y.0) / (H - TOP - BOTTOM));
    let s = sx.max(sy) * 1.1;
    let (cx, cy) = ((x.0 + x.1) / 2.0, (y.0 + y.1) / 2.0);
    x = (cx - s * (W - LEFT - RIGHT) / 2.0, cx + s * (W - LEFT - RIGHT) / 2.0);
    y = (cy - s * (H - TOP - BOTTOM) / 2.0, cy + s * (H - TOP - BOTTOM) / 2.0);
    let mut f = Frame::new(x, y, false, "tour");
    f.axes(x_label, y_label, true);
    let mut d = String::new();
    let mut path: Vec<usize> = order.to_vec();
    if closed && order.len() > 1 {
        path.push(order[0]);
    }
    for (k, &i) in path.iter().enumerate() {
        let _ = write!(
            d,
            "{}{:.1},{:.1}",
            if k == 0 { "M" } else { " L" },
            f.px(points[i].0),
            f.py(points[i].1)
        );
    }
    let _ = write!(
        f.out,
        r#"<path class="mark" d="{d}" fill="none" stroke="{}" stroke-width="1.5"><title>tour</title></path>"#,
        PALETTE[0]
    );
    for (k, &i) in order.iter().enumerate() {
        let (px, py) = (f.px(points[i].0), f.py(points[i].1));
        let fill = if k == 0 { PALETTE[3] } else { PALETTE[1] };
        let _ = write!(
            f.out,
            r#"<circle class="mark" cx="{px:.1}" cy="{py:.1}" r="4" fill="{fill}"><title>{} (position {k})</title></circle><text x="{:.1}" y="{:.1}" class="tick">{}</text>"#,
            esc(&points[i].2),
            px + 5.0,
            py - 5.0,
            esc(&points[i].2)
        );
    }
    f.finish()
}

/// A heatmap of `values[row][col]` (missing values grey), colour scale from low (light) to high (dark).
pub fn heatmap(rows: &[String], cols: &[String], values: &[Vec<Option<f64>>], unit: &str) -> String {
    let (lo, hi) = span(values.iter().flatten().flatten().copied());
    let (nr, nc) = (rows.len().max(1), cols.len().max(1));
    let size = 520.0;
    let left = 70.0;
    let top = 14.0;
    let (cw, ch) = (size / nc as f64, size / nr as f64);
    let mut out = String::new();
    let (w, h) = (left + size + 90.0, top + size + 70.0);
    let _ = write!(
        out,
        r#"<svg class="chart-svg" data-kind="heatmap" viewBox="0 0 {w} {h}" width="{w}" height="{h}" xmlns="http://www.w3.org/2000/svg" role="img">"#
    );
    for (r, row) in values.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            let (fill, text) = match v {
                Some(v) if v.is_finite() => (ramp((v - lo) / (hi - lo)), num(*v)),
                _ => ("#d0d0d0".to_string(), "none".to_string()),
            };
            let _ = write!(
                out,
                r#"<rect class="mark" x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="{fill}"><title>{} / {}: {text}</title></rect>"#,
                left + c as f64 * cw,
                top + r as f64 * ch,
                cw + 0.05,
                ch + 0.05,
                esc(&rows[r]),
                esc(&cols[c])
            );
        }
    }
    let every_r = nr.div_ceil(30);
    for (r, name) in rows.iter().enumerate().filter(|(r, _)| r % every_r == 0) {
        let _ = write!(
            out,
            r#"<text x="{}" y="{:.1}" text-anchor="end" class="tick">{}</text>"#,
            left - 4.0,
            top + (r as f64 + 0.5) * ch + 4.0,
            esc(&short(name, 10))
        );
    }
    let every_c = nc.div_ceil(30);
    for (c, name) in cols.iter().enumerate().filter(|(c, _)| c % every_c == 0) {
        let _ = write!(
            out,
            r#"<text transform="translate({:.1} {}) rotate(-60)" text-anchor="end" class="tick">{}</text>"#,
            left + (c as f64 + 0.5) * cw + 4.0,
            top + size + 8.0,
            esc(&short(name, 10))
        );
    }
    // Colour scale.
    for k in 0..20 {
        let _ = write!(
            out,
            r#"<rect x="{}" y="{:.1}" width="14" height="{:.1}" fill="{}"/>"#,
            left + size + 16.0,
            top + size - (k + 1) as f64 * size / 20.0,
            size / 20.0 + 0.5,
            ramp(k as f64 / 19.0)
        );
    }
    let _ = write!(
        out,
        r#"<text x="{}" y="{}" class="tick">{}</text><text x="{}" y="{}" class="tick">{}</text><text x="{}" y="{}" class="tick">{}</text></svg>"#,
        left + size + 34.0,
        top + size,
        num(lo),
        left + size + 34.0,
        top + 10.0,
        num(hi),
        left + size + 16.0,
        top + size + 24.0,
        esc(unit)
    );
    out
}

/// Light yellow (0) to dark blue (1).
fn ramp(t: f64) -> String {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let stops = [(255.0, 247.0, 188.0), (65.0, 182.0, 196.0), (8.0, 29.0, 88.0)];
    let (a, b, u) = if t < 0.5 {
        (stops[0], stops[1], t * 2.0)
    } else {
        (stops[1], stops[2], t * 2.0 - 1.0)
    };
    let mix = |x: f64, y: f64| (x + (y - x) * u).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        let t = ticks(0.0, 1.0, 5);
        assert_eq!(t.len(), 6);
        assert!(t
            .iter()
            .zip([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
            .all(|(a, b)| (a - b).abs() < 1e-12));
        let t = ticks(0.37, 9.2, 6);
        assert_eq!(t.first().copied(), Some(2.0));
        assert!(t.last().copied().unwrap() <= 9.2);
    }

    #[test]
    fn histogram_counts_every_value() {
        let svg = histogram(&[1.0, 1.0, 2.0, 3.0], 2, "x");
        assert!(svg.contains("1 to 2: 2"), "{svg}");
        assert!(svg.contains("2 to 3: 2"), "{svg}");
    }
}
