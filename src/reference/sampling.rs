//! Light sample sets shared by the ray-traced ([`super::rt`]) and accumulated ([`super::accum`])
//! references: takes a [`Light`] (and, for spheres, the receiver point), produces stratified points
//! on the light with per-sample RGB weights, plus the small deterministic PRNG both use.
//!
//! Definitions (the V-buffer these references produce is the *visible fraction of the light*):
//! * **Rect** (`center`, full edge vectors `u`, `v`): uniform over the rectangle's area,
//!   stratified jittered on an `nu × nv` grid with `nu·nv = N` (the factor pair of `N` closest to
//!   square, the larger factor along the longer edge).
//! * **Textured rect** (`light.texture`): texel `(i, j)` (column `i` along `+u` starting at the
//!   `-u/2` edge, row `j` along `+v` starting at the `-v/2` edge) is a small rectangular light of
//!   radiance `L(i, j)`. The stratified unit-square samples are warped by the piecewise-constant
//!   2D distribution proportional to texel luminance (marginal over rows, conditional over
//!   columns), so bright texels get more samples; each sample carries weight
//!   `w_c = L_c / lum` and `V_c = Σ visible·w_c / Σ w_c` (self-normalized: an unoccluded point
//!   gets exactly 1; a channel that is black over the whole texture gets V = 1; a channel the
//!   texture emits but none of the pixel's samples carries gets the unweighted visible fraction,
//!   [`normalize`]).
//! * **Sphere** (`center`, `radius`): the visible fraction of the disk of the same radius through
//!   the centre, perpendicular to `center - p` (the sphere's "projected disk" as seen from `p`),
//!   sampled uniformly by area with the stratified concentric (Shirley–Chiu) mapping. The frame of
//!   the disk is [`sphere_disk_frame`]; the lead's sphere-light SSV uses the same definition.
//!   (The exact silhouette of the sphere from `p` is a slightly smaller, nearer circle; they
//!   differ by O(r²/d²).)

use crate::scene::{Light, LightShape, LightTexture};
use glam::Vec3;

/// splitmix64 (Steele, Lea & Flood 2014): a tiny, well-mixed 64-bit generator.
#[derive(Clone, Copy, Debug)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    #[inline]
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1) with 24 bits of precision.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }
}

/// The fixed seed of every reference sample set.
pub const SEED: u64 = 0x7065_6E75_6D62_7261; // "penumbra"

/// The per-pixel seed: a hash of (x, y, light index, [`SEED`]). Independent of thread count.
#[inline]
pub fn pixel_seed(x: u32, y: u32, light_index: usize, seed: u64) -> u64 {
    let mut h = SplitMix64::new(seed ^ ((light_index as u64).wrapping_mul(0xD6E8_FEB8_6659_FD93)));
    let a = h.next_u64();
    let mut h2 = SplitMix64::new(a ^ (((y as u64) << 32) | x as u64));
    h2.next_u64()
}

/// The factor pair `(a, b)` of `n` closest to square, `a ≤ b`, `a·b = n` (`n ≥ 1`).
pub fn strata(n: u32) -> (u32, u32) {
    let n = n.max(1);
    let mut a = (n as f64).sqrt() as u32;
    while a > 1 && !n.is_multiple_of(a) {
        a -= 1;
    }
    let a = a.max(1);
    (a, n / a)
}

/// Stratified jittered samples of the unit square: strata `nu × nv`, stratum `(i, j)` in
/// row-major order (`j` outer), one uniform jitter each from `rng`. Calls `f(s, t)` per sample.
#[inline]
pub fn for_each_stratified(nu: u32, nv: u32, rng: &mut SplitMix64, mut f: impl FnMut(f32, f32)) {
    let (iu, iv) = (1.0 / nu as f32, 1.0 / nv as f32);
    for j in 0..nv {
        for i in 0..nu {
            let s = ((i as f32 + rng.next_f32()) * iu).min(ONE_MINUS);
            let t = ((j as f32 + rng.next_f32()) * iv).min(ONE_MINUS);
            f(s, t);
        }
    }
}

const ONE_MINUS: f32 = 1.0 - f32::EPSILON / 2.0;

/// Shirley–Chiu concentric map of the unit square onto the unit disk (area-preserving, so
/// stratification of the square carries over to the disk).
#[inline]
pub fn concentric_disk(s: f32, t: f32) -> (f32, f32) {
    let a = 2.0 * s - 1.0;
    let b = 2.0 * t - 1.0;
    if a == 0.0 && b == 0.0 {
        return (0.0, 0.0);
    }
    let (r, phi) = if a.abs() > b.abs() {
        (a, std::f32::consts::FRAC_PI_4 * (b / a))
    } else {
        (b, std::f32::consts::FRAC_PI_2 - std::f32::consts::FRAC_PI_4 * (a / b))
    };
    (r * phi.cos(), r * phi.sin())
}

/// The orthonormal frame `(e1, e2)` of a sphere light's disk seen from `p`: both perpendicular
/// to `center - p`. Deterministic in `(center, p)`. If `p` is at the centre, any frame.
#[inline]
pub fn sphere_disk_frame(center: Vec3, p: Vec3) -> (Vec3, Vec3) {
    let w = (center - p).normalize_or(Vec3::Y);
    w.any_orthonormal_pair()
}

/// Rec. 709 luminance of linear RGB (negative channels count as 0).
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    let c = c.max(Vec3::ZERO);
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Piecewise-constant 2D distribution over texels, proportional to luminance.
#[derive(Clone, Debug)]
pub struct TextureDistribution {
    width: u32,
    height: u32,
    /// `height + 1` entries, 0 … 1.
    marginal: Vec<f32>,
    /// Per row, `width + 1` entries, 0 … 1.
    conditional: Vec<f32>,
    /// Per texel, `L / lum` (0 for black texels, which are never sampled).
    weight: Vec<Vec3>,
    /// False when the whole texture is black (all weights 0: V = 1 everywhere).
    pub lit: bool,
}

impl TextureDistribution {
    pub fn new(tex: &LightTexture) -> Self {
        let (w, h) = (tex.width as usize, tex.height as usize);
        let lum: Vec<f64> = tex.texels.iter().map(|&c| luminance(c) as f64).collect();
        let weight = tex.texels.iter().zip(&lum).map(|(&c, &l)| if l > 0.0 { c.max(Vec3::ZERO) / l as f32 } else { Vec3::ZERO }).collect();
        let mut conditional = Vec::with_capacity(h * (w + 1));
        let mut row_sums = Vec::with_capacity(h);
        for j in 0..h {
            let row = &lum[j * w..(j + 1) * w];
            let sum: f64 = row.iter().sum();
            row_sums.push(sum);
            let mut acc = 0.0;
            conditional.push(0.0);
            for (i, &l) in row.iter().enumerate() {
                acc += l;
                conditional.push(if sum > 0.0 { (acc / sum) as f32 } else { (i + 1) as f32 / w as f32 });
            }
            *conditional.last_mut().unwrap() = 1.0;
        }
        let total: f64 = row_sums.iter().sum();
        let mut marginal = Vec::with_capacity(h + 1);
        marginal.push(0.0);
        let mut acc = 0.0;
        for (j, &s) in row_sums.iter().enumerate() {
            acc += s;
            marginal.push(if total > 0.0 { (acc / total) as f32 } else { (j + 1) as f32 / h as f32 });
        }
        *marginal.last_mut().unwrap() = 1.0;
        TextureDistribution { width: tex.width, height: tex.height, marginal, conditional, weight, lit: total > 0.0 }
    }

    /// Finds `k` with `cdf[k] <= x < cdf[k+1]` skipping empty bins; returns (k, remainder in bin).
    #[inline]
    fn invert(cdf: &[f32], x: f32) -> (usize, f32) {
        let n = cdf.len() - 1;
        // partition_point: first index with cdf > x; the bin is that minus one.
        let k = cdf.partition_point(|&c| c <= x).clamp(1, n) - 1;
        let (lo, hi) = (cdf[k], cdf[k + 1]);
        let r = if hi > lo { ((x - lo) / (hi - lo)).clamp(0.0, ONE_MINUS) } else { 0.5 };
        (k, r)
    }

    /// Warps a unit-square sample to texture coordinates in [0,1)² and the texel's weight.
    #[inline]
    pub fn warp(&self, s: f32, t: f32) -> (f32, f32, Vec3) {
        let (j, rt) = Self::invert(&self.marginal, t);
        let w = self.width as usize;
        let row = &self.conditional[j * (w + 1)..(j + 1) * (w + 1)];
        let (i, rs) = Self::invert(row, s);
        let x = (i as f32 + rs) / self.width as f32;
        let y = (j as f32 + rt) / self.height as f32;
        (x, y, self.weight[j * w + i])
    }
}

/// Maps unit-square samples to points on one light.
#[derive(Clone, Debug)]
pub enum LightSampler {
    Rect {
        center: Vec3,
        u: Vec3,
        v: Vec3,
        /// `|u| >= |v|`: the larger stratum factor goes along `u`.
        u_longer: bool,
        texture: Option<TextureDistribution>,
    },
    Sphere {
        center: Vec3,
        radius: f32,
    },
}

impl LightSampler {
    pub fn new(light: &Light) -> Self {
        match &light.shape {
            LightShape::Rect { u, v } => LightSampler::Rect {
                center: light.center,
                u: *u,
                v: *v,
                u_longer: u.length_squared() >= v.length_squared(),
                texture: light.texture.as_deref().map(TextureDistribution::new),
            },
            LightShape::Sphere { radius } => LightSampler::Sphere { center: light.center, radius: *radius },
        }
    }

    /// The stratum grid `(n_s, n_t)` for `n` samples: `n_s` strata along `s`, `n_t` along `t`.
    pub fn grid(&self, n: u32) -> (u32, u32) {
        let (a, b) = strata(n);
        match self {
            LightSampler::Rect { u_longer: true, .. } => (b, a),
            LightSampler::Rect { u_longer: false, .. } => (a, b),
            LightSampler::Sphere { .. } => (b, a),
        }
    }

    /// A point on the light for unit-square sample `(s, t)` as seen from receiver point `p`
    /// (only spheres depend on `p`), and its RGB weight (ONE for untextured lights).
    #[inline]
    pub fn sample(&self, p: Vec3, s: f32, t: f32) -> (Vec3, Vec3) {
        match self {
            LightSampler::Rect { center, u, v, texture: None, .. } => (*center + *u * (s - 0.5) + *v * (t - 0.5), Vec3::ONE),
            LightSampler::Rect { center, u, v, texture: Some(tex), .. } => {
                if !tex.lit {
                    return (*center + *u * (s - 0.5) + *v * (t - 0.5), Vec3::ZERO);
                }
                let (x, y, w) = tex.warp(s, t);
                (*center + *u * (x - 0.5) + *v * (y - 0.5), w)
            }
            LightSampler::Sphere { center, radius } => {
                let (e1, e2) = sphere_disk_frame(*center, p);
                let (a, b) = concentric_disk(s, t);
                (*center + (e1 * a + e2 * b) * *radius, Vec3::ONE)
            }
        }
    }
}

/// `Σ vis·w / Σ w` per channel: the visible fraction of the sampled radiance. A channel whose
/// sampled weights sum to 0 gets `visible`, the unweighted fraction of the samples that are
/// visible (0 in umbra, 1 in full light: a textured light's samples can all land on texels
/// without, say, blue, and the pixel is still in umbra or lit), except a `dark` channel, one
/// the light does not emit at all ([`Light::dark_channels`]), which gets 1 (nothing to shadow,
/// as the shadow volume methods have it).
#[inline]
pub fn normalize(sum_visible: Vec3, sum_weight: Vec3, visible: f32, dark: glam::BVec3) -> Vec3 {
    let f = |a: f32, b: f32, d: bool| {
        if b > 0.0 {
            (a / b).clamp(0.0, 1.0)
        } else if d {
            1.0
        } else {
            visible.clamp(0.0, 1.0)
        }
    };
    Vec3::new(f(sum_visible.x, sum_weight.x, dark.x), f(sum_visible.y, sum_weight.y, dark.y), f(sum_visible.z, sum_weight.z, dark.z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn strata_pairs() {
        assert_eq!(strata(1), (1, 1));
        assert_eq!(strata(16), (4, 4));
        assert_eq!(strata(64), (8, 8));
        assert_eq!(strata(128), (8, 16));
        assert_eq!(strata(12), (3, 4));
        assert_eq!(strata(13), (1, 13));
        assert_eq!(strata(4096), (64, 64));
    }

    #[test]
    fn stratified_covers_each_stratum_once() {
        let mut rng = SplitMix64::new(1);
        let mut seen = [0u32; 12];
        for_each_stratified(4, 3, &mut rng, |s, t| {
            assert!((0.0..1.0).contains(&s) && (0.0..1.0).contains(&t));
            seen[(t * 3.0) as usize * 4 + (s * 4.0) as usize] += 1;
        });
        assert!(seen.iter().all(|&c| c == 1));
    }

    #[test]
    fn concentric_stays_in_disk_and_preserves_area() {
        let mut rng = SplitMix64::new(2);
        let mut inner = 0;
        let n = 10000;
        for _ in 0..n {
            let (a, b) = concentric_disk(rng.next_f32(), rng.next_f32());
            let r2 = a * a + b * b;
            assert!(r2 <= 1.0 + 1e-5);
            if r2 < 0.25 {
                inner += 1;
            }
        }
        // Area fraction of radius 1/2 is 1/4.
        assert!((inner as f64 / n as f64 - 0.25).abs() < 0.02, "{inner}");
    }

    #[test]
    fn texture_warp_prefers_bright_texels() {
        // 2x1 texture: left texel 3x brighter than the right one.
        let tex = LightTexture { width: 2, height: 1, texels: vec![Vec3::splat(3.0), Vec3::splat(1.0)] };
        let d = TextureDistribution::new(&tex);
        let mut left = 0;
        let mut rng = SplitMix64::new(3);
        for _ in 0..4000 {
            let (x, _, w) = d.warp(rng.next_f32(), rng.next_f32());
            assert!((w - Vec3::ONE).abs().max_element() < 1e-5, "grey texel weight {w}");
            if x < 0.5 {
                left += 1;
            }
        }
        assert!((left as f64 / 4000.0 - 0.75).abs() < 0.03);
        let mut light = Light::rect(Vec3::ZERO, Vec3::X, Vec3::Z);
        light.texture = Some(Arc::new(tex));
        let s = LightSampler::new(&light);
        let (p, _) = s.sample(Vec3::Y, 0.1, 0.5);
        assert!(p.x < 0.0, "first texel is at the -u/2 edge: {p}");
    }

    #[test]
    fn pixel_seeds_differ() {
        let a = pixel_seed(0, 0, 0, SEED);
        assert_ne!(a, pixel_seed(1, 0, 0, SEED));
        assert_ne!(a, pixel_seed(0, 1, 0, SEED));
        assert_ne!(a, pixel_seed(0, 0, 1, SEED));
    }
}
