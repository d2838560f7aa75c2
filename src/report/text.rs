//! Chart text from a real font: takes a string, a size in pixels and a place, produces
//! anti-aliased glyphs in a tiny-skia [`Pixmap`] (or blended into an RGB byte buffer). The font
//! is egui's bundled Ubuntu Light (`epaint_default_fonts`, Ubuntu Font Licence 1.0); its glyph
//! outlines are read with `skrifa` and filled by tiny-skia, so the report needs no font files at
//! run time. No shaping: one glyph per character, advanced by its advance width (no kerning);
//! characters the font lacks are drawn as its `.notdef` box.

use skrifa::instance::{LocationRef, Size};
use skrifa::outline::{DrawSettings, OutlinePen};
use skrifa::{FontRef, MetadataProvider};
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Transform};

/// The font's bytes (TrueType).
pub const FONT: &[u8] = epaint_default_fonts::UBUNTU_LIGHT;

fn font() -> Option<FontRef<'static>> {
    FontRef::new(FONT).ok()
}

/// Ascent, descent (negative) of a line at `px` pixels per em.
fn metrics(px: f32) -> (f32, f32) {
    match font() {
        Some(f) => {
            let m = f.metrics(Size::new(px), LocationRef::default());
            (m.ascent, m.descent)
        }
        None => (0.8 * px, -0.2 * px),
    }
}

/// Height in pixels of one line at `px` pixels per em (ascent − descent).
pub fn line_height(px: f32) -> f32 {
    let (a, d) = metrics(px);
    a - d
}

/// Width in pixels of `text` at `px` pixels per em (the sum of the advances).
pub fn text_width(text: &str, px: f32) -> f32 {
    let Some(f) = font() else { return 0.0 };
    let (cmap, gm) = (f.charmap(), f.glyph_metrics(Size::new(px), LocationRef::default()));
    text.chars().map(|c| gm.advance_width(cmap.map(c).unwrap_or_default()).unwrap_or(0.0)).sum()
}

/// Outline commands into a tiny-skia path, moved to `(x, baseline)` and flipped to y-down.
struct Pen<'a> {
    pb: &'a mut PathBuilder,
    x: f32,
    y: f32,
}

impl OutlinePen for Pen<'_> {
    fn move_to(&mut self, x: f32, y: f32) {
        self.pb.move_to(self.x + x, self.y - y);
    }
    fn line_to(&mut self, x: f32, y: f32) {
        self.pb.line_to(self.x + x, self.y - y);
    }
    fn quad_to(&mut self, cx0: f32, cy0: f32, x: f32, y: f32) {
        self.pb.quad_to(self.x + cx0, self.y - cy0, self.x + x, self.y - y);
    }
    fn curve_to(&mut self, cx0: f32, cy0: f32, cx1: f32, cy1: f32, x: f32, y: f32) {
        self.pb.cubic_to(self.x + cx0, self.y - cy0, self.x + cx1, self.y - cy1, self.x + x, self.y - y);
    }
    fn close(&mut self) {
        self.pb.close();
    }
}

/// Draws `text` at `px` pixels per em with the top of its line box at `(x, y)`.
pub fn draw_text(pixmap: &mut Pixmap, text: &str, x: f32, y: f32, px: f32, color: Color) {
    let Some(f) = font() else { return };
    let size = Size::new(px);
    let (cmap, gm, outlines) = (f.charmap(), f.glyph_metrics(size, LocationRef::default()), f.outline_glyphs());
    let baseline = y + metrics(px).0;
    let mut pb = PathBuilder::new();
    let mut pen_x = x;
    for c in text.chars() {
        let gid = cmap.map(c).unwrap_or_default();
        if let Some(g) = outlines.get(gid) {
            let _ = g.draw(DrawSettings::unhinted(size, LocationRef::default()), &mut Pen { pb: &mut pb, x: pen_x, y: baseline });
        }
        pen_x += gm.advance_width(gid).unwrap_or(0.0);
    }
    if let Some(path) = pb.finish() {
        let mut paint = Paint::default();
        paint.set_color(color);
        paint.anti_alias = true;
        pixmap.fill_path(&path, &paint, FillRule::Winding, Transform::identity(), None);
    }
}

/// Draws `text` into a row-major RGB8 buffer of width `w` and height `h` (clipped at the
/// borders), blended by the glyphs' coverage, the top of its line box at `(x, y)`.
#[allow(clippy::too_many_arguments)]
pub fn draw_text_rgb(buf: &mut [u8], w: u32, h: u32, text: &str, x: i32, y: i32, px: f32, rgb: [u8; 3]) {
    let (tw, th) = (text_width(text, px).ceil() as u32 + 2, line_height(px).ceil() as u32 + 2);
    let Some(mut pm) = Pixmap::new(tw, th) else { return };
    draw_text(&mut pm, text, 1.0, 1.0, px, Color::from_rgba8(rgb[0], rgb[1], rgb[2], 255));
    for (i, p) in pm.pixels().iter().enumerate() {
        let (px_, py) = (x - 1 + (i as u32 % tw) as i32, y - 1 + (i as u32 / tw) as i32);
        if p.alpha() == 0 || px_ < 0 || py < 0 || px_ as u32 >= w || py as u32 >= h {
            continue;
        }
        let a = p.alpha() as u32;
        let k = (py as usize * w as usize + px_ as usize) * 3;
        for (c, &t) in buf[k..k + 3].iter_mut().zip(&rgb) {
            *c = ((*c as u32 * (255 - a) + t as u32 * a + 127) / 255) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ink lands inside the text's box and nowhere else; lower case is narrower than upper
    /// case (a real proportional font, not capitals for everything); the size scales the width.
    #[test]
    fn draws_inside_the_text_box() {
        assert!(font().is_some(), "the bundled font parses");
        let mut pm = Pixmap::new(120, 40).unwrap();
        draw_text(&mut pm, "Rt:64 ms", 2.0, 3.0, 16.0, Color::BLACK);
        let (w, h) = (text_width("Rt:64 ms", 16.0), line_height(16.0));
        assert!(w > 40.0 && w < 90.0 && h > 14.0 && h < 24.0, "{w} x {h}");
        let mut inked = 0;
        for (i, p) in pm.pixels().iter().enumerate() {
            let (x, y) = ((i % 120) as f32, (i / 120) as f32);
            if p.alpha() > 0 {
                inked += 1;
                assert!(x >= 1.0 && x <= 3.0 + w && y >= 2.0 && y <= 4.0 + h, "ink outside the box at {x},{y}");
            }
        }
        assert!(inked > 60, "{inked}");
        assert!(text_width("median time", 16.0) < text_width("MEDIAN TIME", 16.0));
        assert!((text_width("abc", 32.0) - 2.0 * text_width("abc", 16.0)).abs() < 1e-3);
        let mut rgb = vec![255u8; 60 * 20 * 3];
        draw_text_rgb(&mut rgb, 60, 20, "+0.25", 1, 2, 11.0, [0, 0, 0]);
        assert!(rgb.iter().any(|&c| c < 64), "dark pixels drawn");
    }
}
