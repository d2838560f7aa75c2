//! The compare report's error-vs-time chart: takes one (median time, V-buffer MAE) point per
//! method, produces a log-log scatter plot as a PNG drawn with tiny-skia (axes with decade tick
//! values, each point labelled with its method name, a title and a legend of method families),
//! with text from a real font ([`super::text`]: egui's Ubuntu Light), in mixed case.

use super::text::{draw_text, line_height, text_width};
use crate::error::{Error, Result};
use std::path::Path;
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

/// One method on the chart.
#[derive(Clone, Debug)]
pub struct ChartPoint {
    pub label: String,
    /// Median time (ms), > 0.
    pub x: f64,
    /// V-buffer MAE (values ≤ 0 are drawn on the bottom axis).
    pub y: f64,
}

const W: u32 = 880;
const H: u32 = 600;
const LEFT: f32 = 96.0;
const RIGHT: f32 = 200.0; // legend column
const TOP: f32 = 56.0;
const BOTTOM: f32 = 72.0;
/// Text size, pixels per em.
const PX: f32 = 15.0;

/// Colour of a method family (by label prefix).
pub fn family_color(label: &str) -> (Color, &'static str) {
    let f = label.split([':', '@']).next().unwrap_or("");
    match f {
        "hard" => (Color::from_rgba8(110, 110, 110, 255), "hard"),
        "ssv" => (Color::from_rgba8(214, 39, 40, 255), "ssv"),
        "rt" => (Color::from_rgba8(31, 119, 180, 255), "rt:N"),
        "accum" => (Color::from_rgba8(44, 160, 44, 255), "accum:N"),
        "ssv-dc" => (Color::from_rgba8(255, 127, 14, 255), "ssv-dc:N"),
        "sm" => (Color::from_rgba8(140, 86, 75, 255), "sm"),
        "pcf" => (Color::from_rgba8(227, 119, 194, 255), "pcf:K"),
        "pcss" => (Color::from_rgba8(23, 190, 207, 255), "pcss:B:F"),
        _ => (Color::from_rgba8(148, 103, 189, 255), "other"),
    }
}

/// Decade-aligned log10 range `[lo, hi]` covering `values` (positive ones), at least one decade.
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| *v > 0.0 && v.is_finite()) {
        lo = lo.min(v.log10());
        hi = hi.max(v.log10());
    }
    if !lo.is_finite() {
        return (-1.0, 0.0);
    }
    let (mut lo, mut hi) = (lo.floor(), hi.ceil());
    if hi <= lo {
        hi = lo + 1.0;
    }
    if hi - lo > 12.0 {
        lo = hi - 12.0;
    }
    (lo, hi)
}

/// Tick label of `10^e`.
fn decade_label(e: i32) -> String {
    match e {
        -3..=-1 => format!("{}", 10f64.powi(e)),
        0..=4 => format!("{}", 10i64.pow(e as u32)),
        _ => format!("1e{e}"),
    }
}

fn stroke_line(pm: &mut Pixmap, x0: f32, y0: f32, x1: f32, y1: f32, width: f32, color: Color) {
    let mut pb = PathBuilder::new();
    pb.move_to(x0, y0);
    pb.line_to(x1, y1);
    if let Some(path) = pb.finish() {
        let mut paint = Paint::default();
        paint.set_color(color);
        paint.anti_alias = true;
        let stroke = Stroke { width, ..Stroke::default() };
        pm.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
    }
}

fn fill_circle(pm: &mut Pixmap, x: f32, y: f32, r: f32, color: Color) {
    if let Some(path) = PathBuilder::from_circle(x, y, r) {
        let mut paint = Paint::default();
        paint.set_color(color);
        paint.anti_alias = true;
        pm.fill_path(&path, &paint, FillRule::Winding, Transform::identity(), None);
    }
}

#[derive(Clone, Copy)]
struct Box2 {
    x0: f32,
    y0: f32,
    x1: f32,
    y1: f32,
}

impl Box2 {
    fn overlaps(&self, o: &Box2) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
}

/// Draws the chart.
pub fn draw(points: &[ChartPoint], title: &str, x_label: &str, y_label: &str) -> Pixmap {
    let mut pm = Pixmap::new(W, H).expect("chart size");
    pm.fill(Color::WHITE);
    let black = Color::BLACK;
    let grid = Color::from_rgba8(225, 225, 225, 255);
    let (px0, px1) = (LEFT, W as f32 - RIGHT);
    let (py0, py1) = (TOP, H as f32 - BOTTOM); // top, bottom
    let (xlo, xhi) = log_range(points.iter().map(|p| p.x));
    let (ylo, yhi) = log_range(points.iter().map(|p| p.y));
    let sx = |v: f64| px0 + ((v.log10() - xlo) / (xhi - xlo)) as f32 * (px1 - px0);
    let sy = |v: f64| {
        if v > 0.0 { py1 - ((v.log10() - ylo) / (yhi - ylo)) as f32 * (py1 - py0) } else { py1 }
    };

    // Grid (minor at 2..9, major at decades) and tick labels.
    let th = line_height(PX);
    for e in xlo as i32..=xhi as i32 {
        let base = 10f64.powi(e);
        for k in 1..10 {
            let v = base * k as f64;
            if v.log10() > xhi + 1e-9 {
                break;
            }
            let x = sx(v);
            stroke_line(&mut pm, x, py0, x, py1, if k == 1 { 1.0 } else { 0.5 }, grid);
            stroke_line(&mut pm, x, py1, x, py1 + if k == 1 { 8.0 } else { 4.0 }, 1.0, black);
        }
        let l = decade_label(e);
        draw_text(&mut pm, &l, sx(base) - text_width(&l, PX) / 2.0, py1 + 12.0, PX, black);
    }
    for e in ylo as i32..=yhi as i32 {
        let base = 10f64.powi(e);
        for k in 1..10 {
            let v = base * k as f64;
            if v.log10() > yhi + 1e-9 {
                break;
            }
            let y = sy(v);
            stroke_line(&mut pm, px0, y, px1, y, if k == 1 { 1.0 } else { 0.5 }, grid);
            stroke_line(&mut pm, px0 - if k == 1 { 8.0 } else { 4.0 }, y, px0, y, 1.0, black);
        }
        let l = decade_label(e);
        draw_text(&mut pm, &l, px0 - 12.0 - text_width(&l, PX), sy(base) - th / 2.0, PX, black);
    }
    // Axes.
    stroke_line(&mut pm, px0, py1, px1, py1, 2.0, black);
    stroke_line(&mut pm, px0, py0, px0, py1, 2.0, black);
    // Title and axis labels.
    draw_text(&mut pm, title, (W as f32 - text_width(title, PX)) / 2.0, 14.0, PX, black);
    draw_text(&mut pm, x_label, (px0 + px1 - text_width(x_label, PX)) / 2.0, py1 + 40.0, PX, black);
    draw_text(&mut pm, y_label, 8.0, TOP - th - 10.0, PX, black);

    // Points, then labels placed to avoid each other and the points.
    let mut taken: Vec<Box2> = Vec::new();
    let pos: Vec<(f32, f32)> = points.iter().map(|p| (sx(p.x), sy(p.y))).collect();
    for &(x, y) in &pos {
        taken.push(Box2 { x0: x - 5.0, y0: y - 5.0, x1: x + 5.0, y1: y + 5.0 });
    }
    for (p, &(x, y)) in points.iter().zip(&pos) {
        let (c, _) = family_color(&p.label);
        fill_circle(&mut pm, x, y, 5.0, c);
    }
    for (p, &(x, y)) in points.iter().zip(&pos) {
        let tw = text_width(&p.label, PX);
        let candidates = [
            (x + 9.0, y - th / 2.0),
            (x + 9.0, y - th - 6.0),
            (x + 9.0, y + 6.0),
            (x - 9.0 - tw, y - th / 2.0),
            (x - tw / 2.0, y - th - 10.0),
            (x - tw / 2.0, y + 10.0),
            (x + 9.0, y - 2.0 * th - 8.0),
            (x + 9.0, y + th + 8.0),
        ];
        let fits = |b: &Box2| b.x0 >= 0.0 && b.x1 <= px1 + 4.0 && b.y0 >= TOP - 4.0 && b.y1 <= py1 + 4.0;
        let boxes: Vec<Box2> =
            candidates.iter().map(|&(lx, ly)| Box2 { x0: lx - 1.0, y0: ly - 1.0, x1: lx + tw + 1.0, y1: ly + th + 1.0 }).collect();
        let pick =
            boxes.iter().position(|b| fits(b) && !taken.iter().any(|t| t.overlaps(b))).or_else(|| boxes.iter().position(fits)).unwrap_or(0);
        let b = boxes[pick];
        taken.push(b);
        draw_text(&mut pm, &p.label, b.x0 + 1.0, b.y0 + 1.0, PX, Color::from_rgba8(30, 30, 30, 255));
    }

    // Legend: families present, in a column right of the plot.
    let mut fams: Vec<(Color, &str)> = Vec::new();
    for p in points {
        let f = family_color(&p.label);
        if !fams.iter().any(|(_, n)| *n == f.1) {
            fams.push(f);
        }
    }
    let lx = px1 + 24.0;
    let mut ly = py0 + 4.0;
    draw_text(&mut pm, "Methods", lx, ly, PX, black);
    ly += th + 12.0;
    for (c, name) in fams {
        fill_circle(&mut pm, lx + 6.0, ly + th / 2.0, 5.0, c);
        draw_text(&mut pm, name, lx + 18.0, ly, PX, black);
        ly += th + 10.0;
    }
    pm
}

/// Draws the chart and writes it as PNG.
pub fn write(path: &Path, points: &[ChartPoint], title: &str, x_label: &str, y_label: &str) -> Result<()> {
    let pm = draw(points, title, x_label, y_label);
    let bytes = pm.encode_png().map_err(|e| Error::invalid_in(path, format!("cannot encode PNG: {e}")))?;
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_labels() {
        assert_eq!(log_range([3.0, 250.0].into_iter()), (0.0, 3.0));
        assert_eq!(log_range([5.0].into_iter()), (0.0, 1.0));
        assert_eq!(log_range([0.0].into_iter()), (-1.0, 0.0));
        assert_eq!(decade_label(-2), "0.01");
        assert_eq!(decade_label(3), "1000");
        assert_eq!(decade_label(-4), "1e-4");
        assert_eq!(decade_label(-3), "0.001");
    }

    #[test]
    fn draws_points() {
        let pts = vec![
            ChartPoint { label: "ssv".into(), x: 40.0, y: 0.004 },
            ChartPoint { label: "rt:16".into(), x: 100.0, y: 0.02 },
            ChartPoint { label: "accum:256".into(), x: 3000.0, y: 0.001 },
        ];
        let pm = draw(&pts, "TITLE", "X", "Y");
        // The ssv point is drawn in its family colour somewhere.
        let red = pm.pixels().iter().filter(|p| p.red() > 200 && p.green() < 60 && p.blue() < 60).count();
        assert!(red > 20, "{red}");
    }
}
