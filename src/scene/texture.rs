//! Surface colour textures: takes an encoded image (PNG or JPEG bytes, from a glTF
//! `baseColorTexture` or an OBJ `map_Kd`) and a sampler (wrap modes, magnification filter),
//! produces a [`Texture`] that the shading pass samples at a texture coordinate, in linear RGB.
//!
//! Texels stay 8-bit sRGB in memory (4 bytes each; a 2048² texture takes 16 MiB, not 48) and
//! are decoded through a 256-entry table when sampled; bilinear filtering blends the decoded
//! (linear) values. Minified textures are filtered trilinearly over a mip pyramid (box-filtered
//! in linear light, a third more memory), at the level of detail of the pixel's footprint in
//! texels ([`Texture::sample_footprint`]), unless the file's sampler asks for no mipmaps.

use crate::error::{Error, Result};
use crate::scene::MAX_IMAGE_SIDE;
use glam::{Vec2, Vec3};
use rayon::prelude::*;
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
    /// Magnification filter (and minification filter without mipmaps).
    pub filter: TexFilter,
    /// Mip levels 1, 2, … (each half the previous, down to 1 × 1), built by
    /// [`Texture::with_mipmaps`]; empty: minification samples level 0 with `filter`.
    pub mips: Vec<Mip>,
}

/// One level of a mip pyramid: 8-bit sRGB RGBA texels, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Mip {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<[u8; 4]>,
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

/// Decodes an image (format from the bytes) after reading its size from the header and checking
/// it (1 to [`MAX_IMAGE_SIDE`] per side), so an absurd size is refused before any allocation.
/// `path` names it in errors, `what` says what the image is for ("texture", "light texture").
pub fn decode_image(path: &Path, bytes: &[u8], what: &str) -> Result<image::DynamicImage> {
    let bad = |e: image::ImageError| Error::parse(path, format!("cannot decode {what}: {e}"));
    let reader = || image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format().map_err(|e| Error::io(path, e));
    let (width, height) = reader()?.into_dimensions().map_err(bad)?;
    if width == 0 || height == 0 || width > MAX_IMAGE_SIDE || height > MAX_IMAGE_SIDE {
        return Err(Error::invalid_in(path, format!("{what} size {width}x{height} must be 1..={MAX_IMAGE_SIDE} per side")));
    }
    reader()?.decode().map_err(bad)
}

impl Texture {
    /// Decodes a PNG or JPEG ([`decode_image`]) and builds its mip pyramid.
    pub fn decode(path: &Path, bytes: &[u8]) -> Result<Texture> {
        let img = decode_image(path, bytes, "texture")?.to_rgba8();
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
            mips: Vec::new(),
        }
        .with_mipmaps())
    }

    /// The texture with its mip pyramid: each level box-filters the previous one in linear
    /// light (texel `i` of a level of width `w'` averages the source texels
    /// `⌊i·w/w'⌋ .. ⌈(i+1)·w/w'⌉`, so odd sizes lose no row), re-encoded to 8-bit sRGB.
    pub fn with_mipmaps(mut self) -> Texture {
        self.mips.clear();
        let lut = &*SRGB_TO_LINEAR;
        let (mut w, mut h, mut src) = (self.width, self.height, self.texels.clone());
        while w > 1 || h > 1 {
            let (ow, oh) = ((w / 2).max(1), (h / 2).max(1));
            let range = |i: u32, n: u32, on: u32| (i * n / on) as usize..((i + 1) * n).div_ceil(on) as usize;
            // Rows in parallel (each texel on its own: the same bytes on any number of threads).
            let out: Vec<[u8; 4]> = (0..oh)
                .into_par_iter()
                .flat_map_iter(|j| {
                    let src = &src;
                    (0..ow).map(move |i| {
                        let (mut sum, mut alpha, mut k) = (Vec3::ZERO, 0u32, 0u32);
                        for y in range(j, h, oh) {
                            for x in range(i, w, ow) {
                                let [r, g, b, a] = src[y * w as usize + x];
                                sum += Vec3::new(lut[r as usize], lut[g as usize], lut[b as usize]);
                                alpha += a as u32;
                                k += 1;
                            }
                        }
                        let c = sum / k as f32;
                        let e = crate::output::linear_to_srgb8;
                        [e(c.x), e(c.y), e(c.z), ((alpha + k / 2) / k) as u8]
                    })
                })
                .collect();
            self.mips.push(Mip { width: ow, height: oh, texels: out.clone() });
            (w, h, src) = (ow, oh, out);
        }
        self
    }

    /// Level `k` (0 = the texture itself): width, height, texels.
    #[inline]
    fn level(&self, k: usize) -> (u32, u32, &[[u8; 4]]) {
        match k {
            0 => (self.width, self.height, &self.texels),
            _ => {
                let m = &self.mips[k - 1];
                (m.width, m.height, &m.texels)
            }
        }
    }

    /// The linear RGB colour at texture coordinate `uv` under the texture's wrap modes and
    /// filter, at full resolution (magnification). Non-finite coordinates give texel (0, 0)'s
    /// colour (never NaN).
    pub fn sample(&self, uv: Vec2) -> Vec3 {
        self.sample_level(0, uv, self.filter)
    }

    /// The colour at `uv` for a pixel whose neighbours (one pixel right, one pixel down) are at
    /// `uv + dx` and `uv + dy`: level 0 with `filter` where the footprint is at most a texel
    /// (or there are no mipmaps), else trilinear between the two mip levels around
    /// `log₂` of its longer side in texels. Zero differentials are magnification.
    pub fn sample_footprint(&self, uv: Vec2, dx: Vec2, dy: Vec2) -> Vec3 {
        if self.mips.is_empty() {
            return self.sample(uv);
        }
        let size = Vec2::new(self.width as f32, self.height as f32);
        let (a, b) = ((dx * size).length(), (dy * size).length());
        // NaN (a degenerate footprint: a neighbour's ray misses the plane) and +∞ (grazing) are
        // the coarsest level.
        let lod = if a.is_nan() || b.is_nan() { f32::INFINITY } else { a.max(b).log2() };
        if lod <= 0.0 {
            return self.sample(uv);
        }
        let top = self.mips.len() as f32;
        if lod >= top {
            return self.sample_level(self.mips.len(), uv, TexFilter::Linear);
        }
        let k = lod.floor();
        let (a, b) = (self.sample_level(k as usize, uv, TexFilter::Linear), self.sample_level(k as usize + 1, uv, TexFilter::Linear));
        a.lerp(b, lod - k)
    }

    fn sample_level(&self, k: usize, uv: Vec2, filter: TexFilter) -> Vec3 {
        let (w, h, texels) = self.level(k);
        let lut = &*SRGB_TO_LINEAR;
        let texel = |x: usize, y: usize| {
            let [r, g, b, _] = texels[y * w as usize + x];
            Vec3::new(lut[r as usize], lut[g as usize], lut[b as usize])
        };
        let clean = |c: f32| -> f64 {
            let c = c as f64;
            if c.is_finite() { c } else { 0.0 }
        };
        let (x, y) = (clean(uv.x) * w as f64, clean(uv.y) * h as f64);
        let (x, y) = (x.clamp(-MAX_TEXEL_COORD, MAX_TEXEL_COORD), y.clamp(-MAX_TEXEL_COORD, MAX_TEXEL_COORD));
        match filter {
            TexFilter::Nearest => {
                let (i, j) = (x.floor() as i64, y.floor() as i64);
                texel(wrap_index(i, w, self.wrap_s), wrap_index(j, h, self.wrap_t))
            }
            TexFilter::Linear => {
                // Texel centres at half-integers: blend the four around (x, y).
                let (x, y) = (x - 0.5, y - 0.5);
                let (x0, y0) = (x.floor(), y.floor());
                let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
                let (i0, j0) = (x0 as i64, y0 as i64);
                let (xa, xb) = (wrap_index(i0, w, self.wrap_s), wrap_index(i0 + 1, w, self.wrap_s));
                let (ya, yb) = (wrap_index(j0, h, self.wrap_t), wrap_index(j0 + 1, h, self.wrap_t));
                let top = texel(xa, ya).lerp(texel(xb, ya), fx);
                let bottom = texel(xa, yb).lerp(texel(xb, yb), fx);
                top.lerp(bottom, fy)
            }
        }
    }

    /// Bytes the texels take, mip levels included.
    pub fn bytes(&self) -> u64 {
        (self.texels.len() + self.mips.iter().map(|m| m.texels.len()).sum::<usize>()) as u64 * 4
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tex(w: u32, h: u32, texels: Vec<[u8; 4]>, wrap: Wrap, filter: TexFilter) -> Texture {
        Texture { name: "t".into(), width: w, height: h, texels, wrap_s: wrap, wrap_t: wrap, filter, mips: Vec::new() }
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
    fn mip_pyramid_box_filters_in_linear_light() {
        // 4×2 checker of black and white: level 1 (2×1) and level 2 (1×1) are the linear mean
        // 0.5, stored as the nearest sRGB code, 188.
        let texels = (0..8).map(|i| if (i % 4 + i / 4) % 2 == 0 { [0, 0, 0, 255] } else { [255, 255, 255, 255] }).collect();
        let t = tex(4, 2, texels, Wrap::Repeat, TexFilter::Linear).with_mipmaps();
        assert_eq!(t.mips.iter().map(|m| (m.width, m.height)).collect::<Vec<_>>(), vec![(2, 1), (1, 1)]);
        assert!(t.mips.iter().all(|m| m.texels.iter().all(|&c| c == [188, 188, 188, 255])), "{:?}", t.mips);
        // Odd sizes lose nothing: 3×1 of codes 0, 255, 255 → one texel of linear 2/3.
        let t3 = tex(3, 1, vec![[0, 0, 0, 0], [255, 255, 255, 255], [255, 255, 255, 255]], Wrap::Repeat, TexFilter::Linear).with_mipmaps();
        assert_eq!(t3.mips.len(), 1);
        let c = crate::output::linear_to_srgb8(2.0 / 3.0);
        assert_eq!(t3.mips[0].texels[0], [c, c, c, 170]);
        assert_eq!(t.bytes(), (8 + 2 + 1) * 4);
        // Footprints: zero or up to a texel → level 0 (the magnification sample); far beyond the
        // coarsest level → its colour; in between → a blend of two levels.
        let uv = Vec2::new(0.3, 0.6);
        assert_eq!(t.sample_footprint(uv, Vec2::ZERO, Vec2::ZERO), t.sample(uv));
        assert_eq!(t.sample_footprint(uv, Vec2::new(0.25, 0.0), Vec2::ZERO), t.sample(uv));
        let mean = SRGB_TO_LINEAR[188];
        for d in [Vec2::splat(10.0), Vec2::splat(f32::INFINITY), Vec2::splat(f32::NAN)] {
            assert_eq!(t.sample_footprint(uv, d, Vec2::ZERO), Vec3::splat(mean), "{d}");
        }
        // ρ = √2 texels (dx = √2/4 of the width 4) → lod 0.5: halfway between level 0 at the
        // centre of texel (0, 0) (black) and level 1 (the mean).
        let half = t.sample_footprint(Vec2::new(0.125, 0.25), Vec2::new(2f32.sqrt() / 4.0, 0.0), Vec2::ZERO);
        assert!((half - Vec3::splat(0.5 * mean)).abs().max_element() < 1e-6, "{half}");
        // ρ = 2√2 → lod 1.5: between levels 1 and 2, both the mean.
        let deep = t.sample_footprint(Vec2::new(0.125, 0.25), Vec2::new(2f32.sqrt() / 2.0, 0.0), Vec2::ZERO);
        assert!((deep - Vec3::splat(mean)).abs().max_element() < 1e-6, "{deep}");
        // Without mip levels, minification samples level 0.
        let flat = tex(4, 2, t.texels.clone(), Wrap::Repeat, TexFilter::Linear);
        assert_eq!(flat.sample_footprint(uv, Vec2::splat(10.0), Vec2::ZERO), flat.sample(uv));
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
