//! Image output: takes linear RGB pixel buffers (row-major, `width * height`, (0,0) top-left),
//! produces 8-bit sRGB PNG and JPEG files and linear float32 RGB OpenEXR files (and reads EXR
//! back); the format follows the file's extension ([`write_image`]). Also the progress bar long
//! work shows on stderr.

use crate::error::{Error, Result};
use glam::Vec3;
use std::path::Path;

/// The exact sRGB transfer function (IEC 61966-2-1) of a linear value in [0, 1].
pub fn linear_to_srgb(x: f32) -> f32 {
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    if x <= 0.003_130_8 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 }
}

/// The inverse of [`linear_to_srgb`]: an sRGB-encoded value in [0, 1] to linear.
pub fn srgb_to_linear(s: f32) -> f32 {
    let s = if s.is_nan() { 0.0 } else { s.clamp(0.0, 1.0) };
    if s <= 0.040_45 { s / 12.92 } else { ((s + 0.055) / 1.055).powf(2.4) }
}

/// A linear value to an 8-bit sRGB code: clamp to [0, 1] (NaN → 0), encode, round to nearest.
pub fn linear_to_srgb8(x: f32) -> u8 {
    (linear_to_srgb(x) * 255.0).round().clamp(0.0, 255.0) as u8
}

/// Interleaved 8-bit sRGB bytes of linear RGB pixels.
fn srgb8_bytes(linear_rgb: &[Vec3]) -> Vec<u8> {
    linear_rgb.iter().flat_map(|c| [linear_to_srgb8(c.x), linear_to_srgb8(c.y), linear_to_srgb8(c.z)]).collect()
}

fn check_size(path: &Path, width: u32, height: u32, len: usize) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::invalid_in(path, format!("cannot write an empty {width}x{height} image")));
    }
    if len as u64 != width as u64 * height as u64 {
        return Err(Error::invalid_in(
            path,
            format!("pixel buffer has {len} pixels but the image is {width}x{height} = {}", width as u64 * height as u64),
        ));
    }
    Ok(())
}

/// An output image format, chosen by the file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `.png`: 8-bit sRGB, lossless.
    Png,
    /// `.jpg` / `.jpeg`: 8-bit sRGB, quality 95.
    Jpeg,
    /// `.exr`: linear float32 RGB.
    Exr,
}

/// The format `path`'s extension names (case-insensitive), or an error naming the path.
pub fn format_of(path: &Path) -> Result<Format> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("png") => Ok(Format::Png),
        Some("jpg" | "jpeg") => Ok(Format::Jpeg),
        Some("exr") => Ok(Format::Exr),
        Some(e) => Err(Error::invalid_in(path, format!("unknown image extension '.{e}': use .png, .jpg or .exr"))),
        None => Err(Error::invalid_in(path, "no file extension: use .png, .jpg or .exr")),
    }
}

/// Checks, before any work, that `path` can be written: its folder exists and it is not a
/// folder itself.
pub fn check_writable(path: &Path) -> Result<()> {
    if path.is_dir() {
        return Err(Error::invalid_in(path, "is a directory, not an image file name"));
    }
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() && !dir.is_dir() => {
            Err(Error::invalid_in(path, format!("the folder '{}' does not exist", dir.display())))
        }
        _ => Ok(()),
    }
}

/// Writes `linear_rgb` in the format of `path`'s extension ([`format_of`]).
pub fn write_image(path: &Path, width: u32, height: u32, linear_rgb: &[Vec3]) -> Result<()> {
    match format_of(path)? {
        Format::Png => write_png(path, width, height, linear_rgb),
        Format::Jpeg => write_jpeg(path, width, height, linear_rgb),
        Format::Exr => write_exr(path, width, height, linear_rgb),
    }
}

/// Writes `linear_rgb` as an 8-bit sRGB JPEG (quality 95).
pub fn write_jpeg(path: &Path, width: u32, height: u32, linear_rgb: &[Vec3]) -> Result<()> {
    check_size(path, width, height, linear_rgb.len())?;
    let bytes = srgb8_bytes(linear_rgb);
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut w, 95)
        .encode(&bytes, width, height, image::ExtendedColorType::Rgb8)
        .map_err(|e| image_error(path, e))?;
    use std::io::Write;
    w.flush().map_err(|e| Error::io(path, e))
}

/// Writes `linear_rgb` as an 8-bit sRGB PNG (values clamped to [0, 1]).
pub fn write_png(path: &Path, width: u32, height: u32, linear_rgb: &[Vec3]) -> Result<()> {
    check_size(path, width, height, linear_rgb.len())?;
    let bytes = srgb8_bytes(linear_rgb);
    image::save_buffer_with_format(path, &bytes, width, height, image::ColorType::Rgb8, image::ImageFormat::Png)
        .map_err(|e| image_error(path, e))
}

fn image_error(path: &Path, e: image::ImageError) -> Error {
    match e {
        image::ImageError::IoError(io) => Error::io(path, io),
        other => Error::invalid_in(path, format!("cannot write the image: {other}")),
    }
}

fn exr_error(path: &Path, e: exr::error::Error, reading: bool) -> Error {
    match e {
        exr::error::Error::Io(io) => Error::io(path, io),
        other if reading => Error::parse(path, format!("not a readable OpenEXR RGB image: {other}")),
        other => Error::invalid_in(path, format!("cannot write OpenEXR: {other}")),
    }
}

/// Writes `linear_rgb` as an OpenEXR file with linear float32 R, G, B channels (lossless).
pub fn write_exr(path: &Path, width: u32, height: u32, linear_rgb: &[Vec3]) -> Result<()> {
    check_size(path, width, height, linear_rgb.len())?;
    let w = width as usize;
    exr::prelude::write_rgb_file(path, w, height as usize, |x, y| {
        let c = linear_rgb[y * w + x];
        (c.x, c.y, c.z)
    })
    .map_err(|e| exr_error(path, e, false))
}

/// Reads the first RGB(A) layer of an OpenEXR file as linear float32 RGB (alpha ignored).
/// Returns `(width, height, pixels)`, pixels row-major from the top-left.
pub fn read_exr_rgb(path: &Path) -> Result<(u32, u32, Vec<Vec3>)> {
    let image = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |resolution, _channels| (resolution.width(), vec![Vec3::ZERO; resolution.width() * resolution.height()]),
        |(w, pixels): &mut (usize, Vec<Vec3>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            pixels[pos.y() * *w + pos.x()] = Vec3::new(r, g, b);
        },
    )
    .map_err(|e| exr_error(path, e, true))?;
    let size = image.layer_data.size;
    let (_, pixels) = image.layer_data.channel_data.pixels;
    Ok((size.width() as u32, size.height() as u32, pixels))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("penumbra-output-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn srgb_known_values() {
        assert_eq!(linear_to_srgb8(0.0), 0);
        assert_eq!(linear_to_srgb8(1.0), 255);
        assert_eq!(linear_to_srgb8(0.5), 188);
        assert_eq!(linear_to_srgb8(-3.0), 0);
        assert_eq!(linear_to_srgb8(7.0), 255);
        assert_eq!(linear_to_srgb8(f32::NAN), 0);
        // The linear segment: 0.002 * 12.92 * 255 = 6.59 -> 7.
        assert_eq!(linear_to_srgb8(0.002), 7);
    }

    #[test]
    fn srgb_round_trip_all_codes() {
        for code in 0..=255u8 {
            let linear = srgb_to_linear(code as f32 / 255.0);
            assert_eq!(linear_to_srgb8(linear), code, "code {code} (linear {linear})");
        }
    }

    #[test]
    fn exr_round_trip_is_bit_exact() {
        let (w, h) = (7u32, 5u32);
        let pixels: Vec<Vec3> = (0..w * h)
            .map(|i| {
                let f = i as f32;
                Vec3::new(f / 3.0, (f * 0.173).sin(), 1.0e-7 * f + 12345.678)
            })
            .collect();
        let path = temp("round_trip.exr");
        write_exr(&path, w, h, &pixels).unwrap();
        let (rw, rh, back) = read_exr_rgb(&path).unwrap();
        assert_eq!((rw, rh), (w, h));
        for (a, b) in pixels.iter().zip(&back) {
            assert_eq!(a.to_array().map(f32::to_bits), b.to_array().map(f32::to_bits));
        }
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn png_writes_srgb_bytes() {
        let path = temp("tiny.png");
        write_png(&path, 2, 1, &[Vec3::new(0.0, 0.5, 1.0), Vec3::splat(2.0)]).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (2, 1));
        assert_eq!(img.as_raw(), &vec![0, 188, 255, 255, 255, 255]);
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn errors_name_the_file() {
        let bad = Path::new("/nonexistent-dir-penumbra/x.png");
        let e = write_png(bad, 1, 1, &[Vec3::ONE]).unwrap_err().to_string();
        assert!(e.contains("x.png"), "{e}");
        let e = write_exr(Path::new("/nonexistent-dir-penumbra/y.exr"), 1, 1, &[Vec3::ONE]).unwrap_err().to_string();
        assert!(e.contains("y.exr"), "{e}");
        let e = read_exr_rgb(Path::new("/nonexistent-dir-penumbra/z.exr")).unwrap_err().to_string();
        assert!(e.contains("z.exr"), "{e}");
        let e = write_png(Path::new("w.png"), 2, 2, &[Vec3::ONE]).unwrap_err().to_string();
        assert!(e.contains("w.png") && e.contains("4"), "{e}");
    }
}

/// An indicatif bar on stderr (hidden when `show` is false or stderr is not a terminal).
pub fn progress_bar(show: bool, len: u64, label: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::with_draw_target(Some(len), indicatif::ProgressDrawTarget::stderr());
    if let Ok(style) = indicatif::ProgressStyle::with_template("{prefix} [{elapsed_precise}] {bar:40} {pos}/{len} (eta {eta})") {
        bar.set_style(style);
    }
    bar.set_prefix(label.to_string());
    bar
}
