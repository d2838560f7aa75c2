//! Surface colour textures: takes an encoded image (PNG or JPEG bytes, from a glTF
//! `baseColorTexture` or an OBJ `map_Kd`) and a sampler (wrap modes, magnification filter),
//! produces a [`Texture`] that the shading pass samples at a texture coordinate, in linear RGB.
//!
//! Texels stay 8-bit sRGB in memory (4 bytes each; a 2048² texture takes 16 MiB, not 48) and
//! are decoded through a 256-entry table when sampled; bilinear filtering blends the decoded
//! (linear) values. There are no mipmaps: a texture seen much smaller than its resolution
//! aliases unless the image is supersampled (`--aa`).

use crate::error::{Error, Result};
use crate::scene::MAX_IMAGE_SIDE;
use glam::{Vec2, Vec3};
use std::path::Path;
use std::sync::LazyLock;

/// How a texture coordinate outside [0, 1] maps into the image (glTF sampler `wrapS`/`wrapT`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Wrap {
    #[default]
    Repeat,
    ClampToEdge,
    MirroredRepeat,
}

/// Magnification filter (glTF sampler `magFilter`; also used when minifying: no mipmaps).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TexFilter {
    Nearest,
    #[default]
    Linear,
}

/// A colour texture: `width × height` 8-bit sRGB RGBA texels, row-major, row 0 the top row of
/// the image. Texture coordinate (0, 0) is the top-left corner of texel (0, 0), (1, 1) the
/// bottom-right corner of the last texel (glTF's convention; the OBJ loader flips `v`).
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// Where it came from, for messages and the plan.
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub texels: Vec<[u8; 4]>,
    pub wrap_s: Wrap,
    pub wrap_t: Wrap,
    pub filter: TexFilter,
}

/// sRGB code → linear value, for all 256 codes (the exact transfer function).
static SRGB_TO_LINEAR: LazyLock<[f32; 256]> = LazyLock::new(|| std::array::from_fn(|c| crate::output::srgb_to_linear(c as f32 / 255.0)));

/// Index `i` (any integer) of an axis of `n` texels under `wrap`.
#[inline]
fn wrap_index(i: i64, n: u32, wrap: Wrap) -> usize {
    let n = n as i64;
    if (0..n).contains(&i) {
        // Inside the image: every mode leaves it (and skips the divisions).
        return i as usize;
    }
    (match wrap {
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::ClampToEdge => i.clamp(0, n - 1),
        Wrap::MirroredRepeat => {
            let m = i.rem_euclid(2 * n);
            if m >= n { 2 * n - 1 - m } else { m }
        }
    }) as usize
}

/// Largest coordinate magnitude (in texels) kept before wrapping: beyond it f64 has no
/// fraction left and the `i64` conversion would saturate. Repeat and mirror are periodic, so
/// a coordinate this far out is as meaningful as any; clamp is unaffected.
const MAX_TEXEL_COORD: f64 = 1e15;

impl Texture {
    /// Decodes a PNG or JPEG (format from the bytes). `path` names it in errors; the size is
    /// read from the header and checked (1 to [`MAX_IMAGE_SIDE`] per side) before decoding.
    pub fn decode(path: &Path, bytes: &[u8]) -> Result<Texture> {
        let bad = |e: image::ImageError| Error::parse(path, format!("cannot decode texture: {e}"));
        let reader = || image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format().map_err(|e| Error::io(path, e));
        let (width, height) = reader()?.into_dimensions().map_err(bad)?;
        if width == 0 || height == 0 || width > MAX_IMAGE_SIDE || height > MAX_IMAGE_SIDE {
            return Err(Error::invalid_in(path, format!("texture size {width}x{height} must be 1..={MAX_IMAGE_SIDE} per side")));
        }
        let img = reader()?.decode().map_err(bad)?.to_rgba8();
        let (width, height) = (img.width(), img.height());
        let texels = img.pixels().map(|p| p.0).collect();
        Ok(Texture {
            name: path.display().to_string(),
            width,
            height,
            texels,
            wrap_s: Wrap::Repeat,
            wrap_t: Wrap::Repeat,
            filter: TexFilter::Linear,
        })
    }

    /// Linear RGB of texel (x, y) (indices already wrapped).
    #[inline]
    fn texel(&self, x: usize, y: usize) -> Vec3 {
        let [r, g, b, _] = self.texels[y * self.width as usize + x];
        let lut = &*SRGB_TO_LINEAR;
        Vec3::new(lut[r as usize], lut[g as usize], lut[b as usize])
    }

    /// The linear RGB colour at texture coordinate `uv` under the texture's wrap modes and
    /// filter. Non-finite coordinates give texel (0, 0)'s colour (never NaN).
    pub fn sample(&self, uv: Vec2) -> Vec3 {
        let clean = |c: f32| -> f64 {
            let c = c as f64;
            if c.is_finite() { c } else { 0.0 }
        };
        let (x, y) = (clean(uv.x) * self.width as f64, clean(uv.y) * self.height as f64);
        let (x, y) = (x.clamp(-MAX_TEXEL_COORD, MAX_TEXEL_COORD), y.clamp(-MAX_TEXEL_COORD, MAX_TEXEL_COORD));
        match self.filter {
            TexFilter::Nearest => {
                let (i, j) = (x.floor() as i64, y.floor() as i64);
                self.texel(wrap_index(i, self.width, self.wrap_s), wrap_index(j, self.height, self.wrap_t))
            }
            TexFilter::Linear => {
                // Texel centres at half-integers: blend the four around (x, y).
                let (x, y) = (x - 0.5, y - 0.5);
                let (x0, y0) = (x.floor(), y.floor());
                let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
                let (i0, j0) = (x0 as i64, y0 as i64);
                let (xa, xb) = (wrap_index(i0, self.width, self.wrap_s), wrap_index(i0 + 1, self.width, self.wrap_s));
                let (ya, yb) = (wrap_index(j0, self.height, self.wrap_t), wrap_index(j0 + 1, self.height, self.wrap_t));
                let top = self.texel(xa, ya).lerp(self.texel(xb, ya), fx);
                let bottom = self.texel(xa, yb).lerp(self.texel(xb, yb), fx);
                top.lerp(bottom, fy)
            }
        }
    }

    /// Bytes the texels take.
    pub fn bytes(&self) -> u64 {
        self.texels.len() as u64 * 4
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tex(w: u32, h: u32, texels: Vec<[u8; 4]>, wrap: Wrap, filter: TexFilter) -> Texture {
        Texture { name: "t".into(), width: w, height: h, texels, wrap_s: wrap, wrap_t: wrap, filter }
    }

    #[test]
    fn wrap_modes_follow_their_definitions() {
        for n in 1..6u32 {
            for i in -20i64..20 {
                let r = wrap_index(i, n, Wrap::Repeat);
                assert_eq!(r as i64, ((i % n as i64) + n as i64) % n as i64);
                assert_eq!(wrap_index(i, n, Wrap::ClampToEdge) as i64, i.max(0).min(n as i64 - 1));
                // Mirrored: 0..n-1 then n-1..0, period 2n (glTF / OpenGL MIRRORED_REPEAT).
                let m = wrap_index(i, n, Wrap::MirroredRepeat) as i64;
                let p = i.rem_euclid(2 * n as i64);
                assert_eq!(m, if p < n as i64 { p } else { 2 * n as i64 - 1 - p }, "n {n} i {i}");
                assert_eq!(wrap_index(-1 - i, n, Wrap::MirroredRepeat) as i64, wrap_index(i, n, Wrap::MirroredRepeat) as i64);
            }
        }
    }

    #[test]
    fn nearest_and_bilinear_samples() {
        // 2x1: black, white (sRGB 255 = linear 1).
        let t = tex(2, 1, vec![[0, 0, 0, 255], [255, 255, 255, 255]], Wrap::ClampToEdge, TexFilter::Nearest);
        assert_eq!(t.sample(Vec2::new(0.2, 0.5)), Vec3::ZERO);
        assert_eq!(t.sample(Vec2::new(0.7, 0.5)), Vec3::ONE);
        let l = Texture { filter: TexFilter::Linear, ..t.clone() };
        // Texel centres at u = 0.25 and 0.75: exact values there, linear in between (in linear
        // space), clamped outside.
        assert_eq!(l.sample(Vec2::new(0.25, 0.5)), Vec3::ZERO);
        assert_eq!(l.sample(Vec2::new(0.75, 0.5)), Vec3::ONE);
        assert!((l.sample(Vec2::new(0.5, 0.5)) - Vec3::splat(0.5)).abs().max_element() < 1e-6);
        assert!((l.sample(Vec2::new(0.375, 0.5)) - Vec3::splat(0.25)).abs().max_element() < 1e-6);
        assert_eq!(l.sample(Vec2::new(0.0, 0.5)), Vec3::ZERO);
        assert_eq!(l.sample(Vec2::new(1.0, 0.5)), Vec3::ONE);
        // Repeat blends across the edge: u = 0 is halfway between the last and first texel.
        let r = Texture { wrap_s: Wrap::Repeat, ..l.clone() };
        assert!((r.sample(Vec2::new(0.0, 0.5)) - Vec3::splat(0.5)).abs().max_element() < 1e-6);
        assert!((r.sample(Vec2::new(7.25, 3.0)) - Vec3::ZERO).abs().max_element() < 1e-6);
        // sRGB decode: code 128 is linear 0.2158605.
        let g = tex(1, 1, vec![[128, 64, 255, 0]], Wrap::Repeat, TexFilter::Linear);
        let c = g.sample(Vec2::new(0.3, 0.9));
        assert!((c.x - 0.215_860_5).abs() < 1e-6 && (c.y - 0.051_269_46).abs() < 1e-6 && c.z == 1.0, "{c}");
        // Extreme and non-finite coordinates never panic nor give NaN.
        for uv in [Vec2::NAN, Vec2::INFINITY, Vec2::NEG_INFINITY, Vec2::splat(1e30), Vec2::splat(-3e38)] {
            for t in [&t, &l, &r, &g] {
                assert!(t.sample(uv).is_finite(), "{uv}");
            }
        }
    }

    #[test]
    fn decode_checks_and_names_the_file() {
        let e = Texture::decode(Path::new("x/broken.png"), b"not an image").unwrap_err().to_string();
        assert!(e.contains("x/broken.png"), "{e}");
        let mut png = Vec::new();
        let img = image::RgbaImage::from_fn(3, 2, |x, y| image::Rgba([x as u8 * 100, y as u8 * 200, 7, 255]));
        img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).unwrap();
        let t = Texture::decode(Path::new("ok.png"), &png).unwrap();
        assert_eq!((t.width, t.height), (3, 2));
        assert_eq!(t.texels[5], [200, 200, 7, 255]);
    }
}
