//! The per-pixel shadow-map lookups of `sm`, `pcf:K` and `pcss:B:F`: takes a [`ShadowMap`] and
//! the frame's receivers, produces the light's V-buffer (row-major, background 1).
//!
//! Every tap is a direction from the light centre; [`Tapper::blocked`] finds its texel, and
//! compares the texel's depth with the receiver's plane along the texel's centre ray, less the
//! bias (see the [module doc](super)). The soft taps of PCSS are points `q` on the light: a tap
//! looks from the light centre toward the point where the line from the receiver `p` to `q`
//! crosses the blocker depth `z` (measured along the light's axis, with `d_r` the receiver's):
//! direction `(p − c) + (q − c)·(d_r / z − 1)`. With `z` the nearest caster depth of the map,
//! those taps cover the region the light subtends (Fernando 2005's blocker search); with `z`
//! the average blocker depth `d_b` they cover the penumbra estimate `w_light·(d_r − d_b)/d_b`
//! (the PCF step). Tap patterns are rank-1 lattices ([`Lattice`]) shifted per pixel by a seeded
//! hash of the pixel, so every pixel is computed alone and the V-buffer is the same for any
//! thread count.

use super::{Lookup, ShadowMap, Stride};
use crate::raster::receiver_point;
use crate::raster::tiles::TiledBuffer;
use crate::reference::sampling::{SplitMix64, concentric_disk, normalize, pixel_seed, sphere_disk_frame};
use crate::scene::{LightShape, LightTexture};
use crate::visibility::FrameContext;
use glam::Vec3;

/// The seed of the per-pixel tap shifts (differs from the references' sample seed).
const TAP_SEED: u64 = 0x7368_6164_6f77_6d70; // "shadowmp"

/// `n` points of a rank-1 lattice in the unit square: point `i` is
/// `((i + ½)/n, ((i·g mod n) + ½)/n)` with `g` coprime to `n`, so both coordinates are
/// stratified (exactly one point per `1/n` strip); `g` is chosen near `n/φ` (the Fibonacci
/// lattice's ratio) to make the nearest two points as far apart as possible.
#[derive(Clone, Debug, PartialEq)]
pub struct Lattice {
    pub points: Vec<(f32, f32)>,
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 { a } else { gcd(b, a % b) }
}

impl Lattice {
    pub fn new(n: u32) -> Lattice {
        let n = n.max(1);
        let g = Self::generator(n);
        let points = (0..n).map(|i| ((i as f32 + 0.5) / n as f32, (((i as u64 * g as u64) % n as u64) as f32 + 0.5) / n as f32)).collect();
        Lattice { points }
    }
    /// The generator: of the `g` coprime to `n` near `n/φ`, the one whose nearest lattice point
    /// to the origin (on the torus) is farthest (for a lattice, the smallest distance between
    /// any two points).
    fn generator(n: u32) -> u32 {
        if n <= 2 {
            return 1;
        }
        let centre = (n as f64 / 1.618_033_988_749_895).round() as i64;
        let window = 16.max(n as i64 / 8);
        let mut best = (1u32, -1.0f64);
        for g in (centre - window).max(1)..=(centre + window).min(n as i64 - 1) {
            let g = g as u32;
            if gcd(g, n) != 1 {
                continue;
            }
            let mut d2 = f64::INFINITY;
            for i in 1..n {
                let x = i as f64 / n as f64;
                let y = ((i as u64 * g as u64) % n as u64) as f64 / n as f64;
                let (dx, dy) = (x.min(1.0 - x), y.min(1.0 - y));
                d2 = d2.min(dx * dx + dy * dy);
            }
            if d2 > best.1 {
                best = (g, d2);
            }
        }
        best.0
    }
    /// The points shifted by `(sx, sy)` modulo 1 (a Cranley–Patterson rotation).
    #[inline]
    pub fn shifted(&self, sx: f32, sy: f32) -> impl Iterator<Item = (f32, f32)> + '_ {
        let wrap = |v: f32| if v >= 1.0 { v - 1.0 } else { v };
        self.points.iter().map(move |&(x, y)| (wrap(x + sx), wrap(y + sy)))
    }
}

/// One receiver point, as the taps see it.
struct Receiver {
    /// `p − c` (light centre `c`).
    pl: Vec3,
    /// `|p − c|`.
    dist: f32,
    /// `normal · (p − c)` for the unit normal of the receiver's triangle (`-pl` normalized for
    /// a degenerate one): the receiver's plane is `normal · (x − c) = k`.
    k: f32,
    /// Per face slot, `normal` dotted with the face's right, up and forward axes: `normal · w`
    /// for the texel ray `w = r·a + u·b + f` is `a·nd.x + b·nd.y + nd.z`.
    nd: [Vec3; 6],
}

/// What the taps of one light share.
struct Tapper<'a> {
    map: &'a ShadowMap,
    /// Per face slot, `1 − (bias × texel size + 1e-5)`: a texel is a blocker when its depth is
    /// below the receiver's times this.
    keep: [f32; 6],
    /// The channels the light does not emit (`normalize`).
    dark: glam::BVec3,
}

impl Tapper<'_> {
    /// The blocker in direction `w` from the light centre, if any: the texel's depth along its
    /// face axis and the texel's centre ray (scaled to 1 along the axis).
    #[inline]
    fn blocked(&self, r: &Receiver, w: Vec3, stride: Stride) -> Option<(f32, usize, f32, f32)> {
        let (i, face) = self.map.face_of(w)?;
        let (idx, a, b) = face.texel(w, self.map.is_cube(), stride)?;
        let zm = face.depth(idx);
        if !zm.is_finite() {
            return None;
        }
        // The receiver's plane along the texel's centre ray `wc`, at depth `k / den`; where that
        // ray misses the plane (or meets it implausibly far: a plane seen edge-on from the
        // light), the receiver's own distance along it, `dist / |wc|`.
        let keep = 1.0 - (1.0 - self.keep[i]) * stride.s;
        let nd = r.nd[i];
        let den = a * nd.x + b * nd.y + nd.z;
        let blocked = if r.k * den > 0.0 && r.k.abs() < 4.0 * r.dist * den.abs() {
            zm * den.abs() < r.k.abs() * keep
        } else {
            zm * self.centre_ray(i, a, b).length() < r.dist * keep
        };
        blocked.then_some((zm, i, a, b))
    }
    /// The centre ray `r·a + u·b + f` of texel `(a, b)` of face slot `i`.
    #[inline]
    fn centre_ray(&self, i: usize, a: f32, b: f32) -> Vec3 {
        self.map.faces[i].as_ref().map_or(Vec3::ZERO, |f| f.r * a + f.u * b + f.f)
    }
}

/// The light's shape as the PCSS taps see it.
enum Shape {
    /// Full edge vectors and the unit normal (the depth axis).
    Rect {
        u: Vec3,
        v: Vec3,
        n: Vec3,
    },
    Sphere {
        radius: f32,
    },
}

/// The V-buffer of light `li` from its map (see the module doc).
pub(super) fn vbuffer(ctx: &FrameContext, li: usize, map: &ShadowMap, lookup: Lookup, bias: f32) -> Vec<Vec3> {
    let (w, h) = (ctx.view.width, ctx.view.height);
    if map.faces.iter().all(|f| f.is_none()) {
        return vec![Vec3::ONE; w as usize * h as usize];
    }
    let light = &ctx.scene.lights[li];
    let mut keep = [1.0f32; 6];
    for (i, f) in map.faces.iter().enumerate() {
        if let Some(f) = f {
            keep[i] = 1.0 - (bias * f.texel_tan() + 1e-5);
        }
    }
    let tapper = Tapper { map, keep, dark: light.dark_channels() };
    let shape = match light.shape {
        LightShape::Rect { u, v } => Shape::Rect { u, v, n: u.cross(v).normalize() },
        LightShape::Sphere { radius } => Shape::Sphere { radius },
    };
    let texture = light.texture.clone();
    let (blocker_taps, filter_taps) = match lookup {
        Lookup::Hard => (Lattice::new(1), Lattice::new(1)),
        Lookup::Pcf { taps } => (Lattice::new(1), Lattice::new(taps)),
        Lookup::Pcss { blocker, filter } => (Lattice::new(blocker), Lattice::new(filter)),
    };
    let c = light.center;
    let mut out = TiledBuffer::new(w, h, Vec3::ONE);
    out.for_each_tile(ctx.sequential, |tc, tile| {
        if ctx.tile_bounds[tc.index].is_none() {
            return;
        }
        let g = ctx.gbuf.pixels.tile(tc.index);
        for y in tc.y0..tc.y1 {
            for x in tc.x0..tc.x1 {
                let gp = g[tc.local(x, y)];
                if !gp.is_hit() {
                    continue;
                }
                let p = receiver_point(ctx.view, x, y, gp.t);
                let [ta, tb, tcn] = ctx.scene.meshes[gp.mesh as usize].triangle(gp.tri as usize);
                let pl = p - c;
                let dist = pl.length();
                let normal = (tb - ta).cross(tcn - ta).normalize_or(-pl.normalize_or(Vec3::Y));
                let mut nd = [Vec3::ZERO; 6];
                for (d, f) in nd.iter_mut().zip(&map.faces) {
                    if let Some(f) = f {
                        *d = Vec3::new(normal.dot(f.r), normal.dot(f.u), normal.dot(f.f));
                    }
                }
                let r = Receiver { pl, dist, k: normal.dot(pl), nd };
                let mut rng = SplitMix64::new(pixel_seed(x, y, li, TAP_SEED));
                tile[tc.local(x, y)] = match lookup {
                    Lookup::Hard => Vec3::splat(if tapper.blocked(&r, pl, Stride::ONE).is_some() { 0.0 } else { 1.0 }),
                    Lookup::Pcf { .. } => Vec3::splat(pcf(&tapper, &r, &filter_taps, &mut rng)),
                    Lookup::Pcss { .. } => pcss(&tapper, &r, c, &shape, texture.as_deref(), &blocker_taps, &filter_taps, &mut rng),
                };
            }
        }
    });
    out.to_row_major()
}

/// Fixed-kernel PCF: the taps spread over a √K × √K-texel square around the receiver's
/// direction, in the plane of its face (visible fraction of the taps).
fn pcf(t: &Tapper, r: &Receiver, taps: &Lattice, rng: &mut SplitMix64) -> f32 {
    let (e1, e2, w0, texel) = match t.map.face_of(r.pl) {
        Some((_, f)) => {
            let z = r.pl.dot(f.f);
            if !(z > 0.0) {
                return 1.0;
            }
            (f.r, f.u, r.pl / z, f.texel_tan())
        }
        // A cube face that is not built (no caster can touch it): its neighbours may still be
        // under the kernel, so spread it in a plane perpendicular to the receiver's direction.
        None => {
            let d = r.pl / r.dist.max(f32::MIN_POSITIVE);
            let (e1, e2) = d.any_orthonormal_pair();
            (e1, e2, d, 2.0 / t.map.faces.iter().flatten().next().map_or(1.0, |f| f.n as f32))
        }
    };
    let side = (taps.points.len() as f32).sqrt() * texel;
    let (sx, sy) = (rng.next_f32(), rng.next_f32());
    let mut visible = 0u32;
    for (s, q) in taps.shifted(sx, sy) {
        let w = w0 + e1 * ((s - 0.5) * side) + e2 * ((q - 0.5) * side);
        if t.blocked(r, w, Stride::ONE).is_none() {
            visible += 1;
        }
    }
    visible as f32 / taps.points.len() as f32
}

/// PCSS (see the module doc): blocker search at the map's nearest caster depth, the average
/// blocker depth, then the light-point taps at that depth; a textured light weighs each filter
/// tap by its texel (per channel, normalized as the ray tracer does).
#[allow(clippy::too_many_arguments)]
fn pcss(
    t: &Tapper,
    r: &Receiver,
    c: Vec3,
    shape: &Shape,
    texture: Option<&LightTexture>,
    blocker_taps: &Lattice,
    filter_taps: &Lattice,
    rng: &mut SplitMix64,
) -> Vec3 {
    // Depth along the light's axis, and the light point of a unit-square tap (relative to c).
    let (axis, frame) = match *shape {
        Shape::Rect { n, .. } => (n, (Vec3::ZERO, Vec3::ZERO)),
        Shape::Sphere { radius } => {
            let (e1, e2) = sphere_disk_frame(c, c + r.pl);
            (r.pl / r.dist.max(f32::MIN_POSITIVE), (e1 * radius, e2 * radius))
        }
    };
    let light_point = |s: f32, q: f32| -> Vec3 {
        match *shape {
            Shape::Rect { u, v, .. } => u * (s - 0.5) + v * (q - 0.5),
            Shape::Sphere { .. } => {
                let (a, b) = concentric_disk(s, q);
                frame.0 * a + frame.1 * b
            }
        }
    };
    let d_r = r.pl.dot(axis);
    let z_min = t.map.z_min;
    let (sx, sy, fx, fy) = (rng.next_f32(), rng.next_f32(), rng.next_f32(), rng.next_f32());
    if !(d_r > z_min && z_min > 0.0) {
        return Vec3::ONE; // nothing in the map is nearer the light than the receiver
    }
    // Blocker search over the region the light subtends at the nearest caster depth. The
    // kernels' width in tan units: the light's smaller extent times κ over the receiver's
    // distance (no more than its width on the face plane, so the stride is not too coarse).
    let texel = t.map.faces.iter().flatten().next().map_or(1.0, |f| f.texel_tan());
    let n = t.map.faces.iter().flatten().next().map_or(1, |f| f.n);
    let ext = match *shape {
        Shape::Rect { u, v, .. } => u.length().min(v.length()),
        Shape::Sphere { radius } => 2.0 * radius,
    };
    let ks = d_r / z_min - 1.0;
    // A search kernel wholly outside a single frustum finds nothing: skip its taps. `qmax`
    // bounds `|q − c|` over the light.
    let qmax = match *shape {
        Shape::Rect { u, v, .. } => 0.5 * (u.length_squared() + v.length_squared()).sqrt(),
        Shape::Sphere { radius } => radius,
    };
    if t.map.misses(r.pl, ks * qmax * 1.001) {
        return Vec3::ONE;
    }
    let stride = Stride::for_kernel(ks * ext / r.dist, blocker_taps.points.len() as u32, texel, n);
    let (mut sum, mut count) = (0.0f32, 0u32);
    for (s, q) in blocker_taps.shifted(sx, sy) {
        if let Some((zm, i, a, b)) = t.blocked(r, r.pl + light_point(s, q) * ks, stride) {
            sum += zm * t.centre_ray(i, a, b).dot(axis);
            count += 1;
        }
    }
    if count == 0 {
        return Vec3::ONE;
    }
    let d_b = sum / count as f32;
    // The penumbra estimate: filter over the light seen through the blocker depth.
    let kf = (d_r / d_b - 1.0).max(0.0);
    let stride = Stride::for_kernel(kf * ext / r.dist, filter_taps.points.len() as u32, texel, n);
    let (mut vis, mut wsum, mut seen) = (Vec3::ZERO, Vec3::ZERO, 0u32);
    for (s, q) in filter_taps.shifted(fx, fy) {
        let wgt = match texture {
            None => Vec3::ONE,
            Some(tex) => {
                let i = ((s * tex.width as f32) as usize).min(tex.width as usize - 1);
                let j = ((q * tex.height as f32) as usize).min(tex.height as usize - 1);
                tex.texels[j * tex.width as usize + i].max(Vec3::ZERO)
            }
        };
        wsum += wgt;
        if t.blocked(r, r.pl + light_point(s, q) * kf, stride).is_none() {
            vis += wgt;
            seen += 1;
        }
    }
    normalize(vis, wsum, seen as f32 / filter_taps.points.len().max(1) as f32, t.dark)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_is_stratified_along_both_axes() {
        for n in [1u32, 2, 3, 7, 16, 25, 64, 100, 256, 1000] {
            let l = Lattice::new(n);
            assert_eq!(l.points.len(), n as usize);
            for axis in 0..2 {
                let mut seen = vec![0u32; n as usize];
                for &(x, y) in &l.points {
                    let v = if axis == 0 { x } else { y };
                    assert!((0.0..1.0).contains(&v));
                    seen[(v * n as f32) as usize] += 1;
                }
                assert!(seen.iter().all(|&c| c == 1), "n = {n}, axis {axis}: {seen:?}");
            }
        }
    }

    #[test]
    fn lattice_points_are_spread() {
        // The nearest two of 16 points are at least half the spacing of a 4x4 grid apart
        // (a diagonal-line lattice, g = 1, would put them 0.088 apart).
        let l = Lattice::new(16);
        let mut d = f32::INFINITY;
        for (i, a) in l.points.iter().enumerate() {
            for b in &l.points[i + 1..] {
                let (dx, dy) = ((a.0 - b.0).abs(), (a.1 - b.1).abs());
                let (dx, dy) = (dx.min(1.0 - dx), dy.min(1.0 - dy));
                d = d.min((dx * dx + dy * dy).sqrt());
            }
        }
        assert!(d > 0.125, "nearest pair {d}");
    }

    #[test]
    fn shifted_points_stay_in_the_square() {
        let l = Lattice::new(16);
        for (x, y) in l.shifted(0.999_999, 0.5) {
            assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
        }
    }
}
