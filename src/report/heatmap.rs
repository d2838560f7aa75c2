//! Per-method images of the compare report: takes scalar V-buffers (row-major, channel mean) and
//! the receiver mask, produces PNGs: the V-buffer as grey, and the signed error
//! `test − reference` as a blue–white–red heat map with a labelled colour bar strip underneath.

use super::text;
use crate::error::{Error, Result};
use std::path::Path;

/// Error magnitude mapped to full blue / full red (errors beyond are clamped).
pub const ERROR_SCALE: f32 = 0.25;
/// Colour of pixels without a surface in the heat map.
pub const NO_SURFACE: [u8; 3] = [128, 128, 128];

/// Signed error to colour: blue (−scale) → white (0) → red (+scale).
pub fn diverging(e: f32, scale: f32) -> [u8; 3] {
    let t = if e.is_nan() { 1.0 } else { (e / scale).clamp(-1.0, 1.0) };
    let fade = ((1.0 - t.abs()) * 255.0).round() as u8;
    if t >= 0.0 { [255, fade, fade] } else { [fade, fade, 255] }
}

fn save_rgb(path: &Path, w: u32, h: u32, bytes: &[u8]) -> Result<()> {
    image::save_buffer_with_format(path, bytes, w, h, image::ColorType::Rgb8, image::ImageFormat::Png).map_err(|e| match e {
        image::ImageError::IoError(io) => Error::io(path, io),
        other => Error::invalid_in(path, format!("cannot write PNG: {other}")),
    })
}

/// V-buffer as linear grey: byte = round(255·V) (0 = fully shadowed, 255 = lit; no gamma).
pub fn write_visibility_png(path: &Path, w: u32, h: u32, v: &[f32]) -> Result<()> {
    let bytes: Vec<u8> = v
        .iter()
        .flat_map(|&x| {
            let g = (x.clamp(0.0, 1.0) * 255.0).round() as u8;
            [g, g, g]
        })
        .collect();
    save_rgb(path, w, h, &bytes)
}

/// Size (pixels per em) of the colour bar's labels: a line of them fits the 12 rows under the bar.
const LABEL_PX: f32 = 10.0;

/// Height of the colour bar strip (bar + labels) appended under a heat map of width `w`.
pub fn bar_height(w: u32) -> u32 {
    if w >= 48 { 24 } else { 8 }
}

/// Signed error heat map of `test − reference` on receiver pixels (grey elsewhere), scale
/// ±[`ERROR_SCALE`], with a colour bar strip (−scale at the left, +scale at the right) below.
pub fn write_error_png(path: &Path, w: u32, h: u32, reference: &[f32], test: &[f32], mask: &[bool]) -> Result<()> {
    let bh = bar_height(w);
    let total_h = h + bh;
    let mut bytes = vec![255u8; (w * total_h * 3) as usize];
    for i in 0..(w * h) as usize {
        let c = if mask[i] { diverging(test[i] - reference[i], ERROR_SCALE) } else { NO_SURFACE };
        bytes[i * 3..i * 3 + 3].copy_from_slice(&c);
    }
    // Colour bar: 2 white rows, 8 rows of gradient, then labels.
    for y in h + 2..(h + 10).min(total_h) {
        for x in 0..w {
            let e = ((x as f32 + 0.5) / w as f32 * 2.0 - 1.0) * ERROR_SCALE;
            let i = ((y * w + x) * 3) as usize;
            bytes[i..i + 3].copy_from_slice(&diverging(e, ERROR_SCALE));
        }
    }
    if bh >= 24 {
        let y = (h + 11) as i32;
        let lo = format!("-{ERROR_SCALE}");
        let hi = format!("+{ERROR_SCALE}");
        let (px, black) = (LABEL_PX, [0, 0, 0]);
        text::draw_text_rgb(&mut bytes, w, total_h, &lo, 1, y, px, black);
        let zw = text::text_width("0", px).round() as i32;
        text::draw_text_rgb(&mut bytes, w, total_h, "0", (w as i32 - zw) / 2, y, px, black);
        let hw = text::text_width(&hi, px).ceil() as i32;
        text::draw_text_rgb(&mut bytes, w, total_h, &hi, w as i32 - hw - 1, y, px, black);
    }
    save_rgb(path, w, total_h, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diverging_endpoints() {
        assert_eq!(diverging(0.0, 0.25), [255, 255, 255]);
        assert_eq!(diverging(0.25, 0.25), [255, 0, 0]);
        assert_eq!(diverging(-1.0, 0.25), [0, 0, 255]);
        assert_eq!(diverging(0.125, 0.25), [255, 128, 128]);
    }
}
