//! Ray-traced ground truth: takes a [`Scene`], the eye-view [`GBuffer`] and one light, produces
//! the V-buffer (visible fraction of the light per pixel, RGB) by shooting `N` shadow rays per
//! receiver point `p` through an obvhs compressed wide BVH (CWBVH) of all shadow-casting
//! triangles, with early-out any-hit traversal. It estimates the same quantity as the paper's
//! "1024-sample shadow" (§5.1) but with an independent stratified sample set per pixel, so its
//! error is noise rather than banding. Sample sets and the sphere/texture definitions are in
//! [`super::sampling`].

use super::sampling::{LightSampler, SEED, SplitMix64, for_each_stratified, normalize, pixel_seed};
use crate::raster::{GBuffer, View};
use crate::scene::Scene;
use crate::scene::hash::FastHash;
use glam::{DVec3, Vec3, Vec3A};
use obvhs::{cwbvh::CwBvh, ray::Ray, triangle::Triangle};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// The occlusion structure: a CWBVH over every triangle of every mesh whose material casts
/// shadows (degenerate and exactly duplicated triangles left out of the rays), triangles stored
/// in BVH leaf order. The same tree serves ssv-dc's anchor count ([`crate::dc::anchor`]): each
/// slot also holds the triangle on the mesh's welded topology (which the silhouettes use), its
/// box the union of both; a slot only one of the two uses is inert for the other (a triangle
/// the rays skip is stored with three equal vertices, which no ray hits).
pub struct ShadowBvh {
    bvh: Option<CwBvh>,
    /// Triangles indexed by BVH primitive slot (`tris[k]` = input triangle `primitive_indices[k]`).
    tris: Vec<Triangle>,
    /// Per slot, the same triangle for the anchor count ([`WeldedTri`]).
    pub welded: Vec<WeldedTri>,
    /// Number of caster triangles the rays test (after removing degenerate and duplicate ones).
    pub triangles: usize,
    /// Caster triangles left out of the rays: zero area, or an exact duplicate of another one.
    pub removed: usize,
    /// Wall time of [`build`] (gathering triangles + BVH construction).
    pub build_time: Duration,
}

/// One slot's triangle on its mesh's welded topology (`positions[topology[t]]`), for ssv-dc's
/// anchor count.
#[derive(Clone, Copy, Debug)]
pub struct WeldedTri {
    pub p: [Vec3; 3],
    /// (mesh, triangle) in the scene.
    pub id: (u32, u32),
    pub two_sided: bool,
    /// Zero area in f64 (the anchor skips it).
    pub degenerate: bool,
}

impl ShadowBvh {
    /// The CWBVH (`None`: no caster triangle), its primitive slots index [`ShadowBvh::welded`].
    pub fn cwbvh(&self) -> Option<&CwBvh> {
        self.bvh.as_ref()
    }
}

impl ShadowBvh {
    /// True if the segment `origin + t·dir`, `t ∈ [tmin, tmax]`, hits a caster triangle.
    ///
    /// Candidate hits of obvhs' f32 Möller–Trumbore test are confirmed in f64 ([`hit_f64`]):
    /// f32 rounding of `t` near 0 (a ray leaving a surface) or near `tmax` cannot make a false
    /// occlusion. A hit the f32 test misses by rounding at an edge is lost (a measure-zero set).
    #[inline]
    pub fn occluded(&self, origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> bool {
        let Some(bvh) = &self.bvh else { return false };
        let ray = Ray::new(Vec3A::from(origin), Vec3A::from(dir), tmin, tmax);
        let (o, d) = (origin.as_dvec3(), dir.as_dvec3());
        !bvh.ray_traverse_miss(ray, |r, id| {
            let tri = &self.tris[id];
            let t = tri.intersect(r);
            if t.is_finite() && hit_f64(tri, o, d, tmin as f64, tmax as f64) { t } else { f32::INFINITY }
        })
    }
}

/// Möller–Trumbore in f64 on the f32 triangle and ray (whose values are exact in f64): true if
/// the ray hits the closed triangle at `t ∈ (tmin, tmax)`. The f64 rounding (~1e-16 relative) is
/// far below the f32 offsets [`offset_ray_origin`] makes.
#[inline]
pub fn hit_f64(tri: &Triangle, o: DVec3, d: DVec3, tmin: f64, tmax: f64) -> bool {
    let (v0, v1, v2) = (Vec3::from(tri.v0).as_dvec3(), Vec3::from(tri.v1).as_dvec3(), Vec3::from(tri.v2).as_dvec3());
    let (e1, e2) = (v1 - v0, v2 - v0);
    let pv = d.cross(e2);
    let det = e1.dot(pv);
    if det == 0.0 || !det.is_finite() {
        return false;
    }
    let inv = 1.0 / det;
    let s = o - v0;
    let u = s.dot(pv) * inv;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    let t = e2.dot(q) * inv;
    t > tmin && t < tmax
}

/// Bytes [`build`] needs for `triangles` caster triangles (input copy, leaf-order copy, the
/// PLOC build's working set and the compressed wide BVH; measured ~250 B per triangle with
/// obvhs 0.4; plus the welded copy for the anchor count, 48 B, and the boxes, 32 B; rounded up).
pub fn estimated_bytes(triangles: usize) -> u64 {
    triangles as u64 * 400
}

pub use crate::scene::limits::{default_memory_budget, set_memory_budget};

/// Caster triangle count the BVH would hold (before duplicate removal).
pub fn caster_triangles(scene: &Scene) -> usize {
    scene.meshes.iter().filter(|m| m.material.casts_shadow).map(|m| m.indices.len()).sum()
}

/// Refuses, with the numbers, a BVH over `budget` bytes.
pub fn check_memory(scene: &Scene, budget: u64) -> crate::error::Result<()> {
    let n = caster_triangles(scene);
    let need = estimated_bytes(n);
    if need > budget {
        return Err(crate::error::Error::invalid(format!(
            "the shadow-ray BVH over {n} caster triangles needs about {} MiB, over the memory budget of {} MiB \
             (--max-memory, default half the available memory); use fewer or simpler casters or another method",
            need >> 20,
            budget >> 20
        )));
    }
    Ok(())
}

/// Builds the [`ShadowBvh`] of `scene` (its time is in [`ShadowBvh::build_time`]).
///
/// A triangle is in the tree if the rays or the anchor count use it. The rays skip zero-area
/// triangles (f32) and exact duplicates (the same three vertex positions in any order, over
/// all meshes: they occlude the same rays). A duplicate within one mesh whose welded triangle
/// repeats the first one's with its winding (either winding on a two-sided mesh) is a copy the
/// silhouettes skip as well ([`crate::scene::weld::duplicate_triangles`]) and is left out
/// entirely: a file of many identical faces would otherwise make the PLOC build quadratic.
pub fn build(scene: &Scene) -> ShadowBvh {
    let start = Instant::now();
    let mut input: Vec<Triangle> = Vec::new();
    let mut welded: Vec<WeldedTri> = Vec::new();
    let mut boxes: Vec<obvhs::aabb::Aabb> = Vec::new();
    // Raw position key -> (mesh, welded key) of its first occurrence.
    let cap = caster_triangles(scene);
    let mut seen: std::collections::HashMap<[[u32; 3]; 3], (usize, [u32; 3]), FastHash> =
        std::collections::HashMap::with_capacity_and_hasher(cap, FastHash);
    let (mut removed, mut triangles) = (0, 0);
    for (mi, m) in scene.meshes.iter().enumerate().filter(|(_, m)| m.material.casts_shadow) {
        let two_sided = m.material.two_sided;
        for t in 0..m.indices.len() {
            let [a, b, c] = m.triangle(t);
            let topo = m.topology[t];
            let wp = topo.map(|i| m.positions[i as usize]);
            let wd = wp.map(|p| p.as_dvec3());
            let w_degenerate = (wd[1] - wd[0]).cross(wd[2] - wd[0]) == DVec3::ZERO;
            let wkey = if two_sided {
                let mut k = topo;
                k.sort_unstable();
                k
            } else {
                let r = (0..3).min_by_key(|&k| topo[k]).unwrap_or(0);
                [topo[r], topo[(r + 1) % 3], topo[(r + 2) % 3]]
            };
            // Zero-area triangles block no ray, and obvhs' wide-BVH conversion can index out of
            // bounds on them (seen with several coincident degenerate triangles): leave them out.
            let mut rays = false;
            if (b - a).cross(c - a).length_squared() > 0.0 {
                let mut key = [a, b, c].map(|p| p.to_array().map(|x| (x + 0.0).to_bits()));
                key.sort_unstable();
                match seen.entry(key) {
                    std::collections::hash_map::Entry::Vacant(e) => {
                        e.insert((mi, wkey));
                        rays = true;
                    }
                    std::collections::hash_map::Entry::Occupied(e) => {
                        if *e.get() == (mi, wkey) {
                            removed += 1;
                            continue;
                        }
                    }
                }
            }
            if !rays {
                removed += 1;
                if w_degenerate {
                    continue;
                }
            }
            triangles += rays as usize;
            let tri = if rays {
                Triangle { v0: a.into(), v1: b.into(), v2: c.into() }
            } else {
                Triangle { v0: a.into(), v1: a.into(), v2: a.into() }
            };
            let w = Triangle { v0: wp[0].into(), v1: wp[1].into(), v2: wp[2].into() };
            boxes.push(if rays { tri.aabb().union(&w.aabb()) } else { w.aabb() });
            input.push(tri);
            welded.push(WeldedTri { p: wp, id: (mi as u32, t as u32), two_sided, degenerate: w_degenerate });
        }
    }
    drop(seen);
    if input.is_empty() {
        return ShadowBvh { bvh: None, tris: Vec::new(), welded, triangles, removed, build_time: start.elapsed() };
    }
    let (bvh, _) = super::tree::build_boxes(boxes);
    let tris = bvh.primitive_indices.iter().map(|&i| input[i as usize]).collect();
    let welded = bvh.primitive_indices.iter().map(|&i| welded[i as usize]).collect();
    ShadowBvh { bvh: Some(bvh), tris, welded, triangles, removed, build_time: start.elapsed() }
}

/// The receiver point of pixel `(x, y)` on its hit triangle `[a, b, c]`, and a bound on its
/// floating-point error per component (pbrt-v4's `pError`).
///
/// The pixel ray `eye + t·d` is intersected with the triangle's plane in f64 (the f32 vertices
/// and the view's f64 basis are exact there), then rounded to f32: the error is half an ulp per
/// component, bounded by `ε₃₂/2·|p|`, plus the f64 evaluation's `2⁻⁴⁰·|p|` slack. Where the
/// plane is (nearly) parallel to the ray, or the triangle degenerate, the depth pass's point is
/// used with a bound of 64 ulps of `p` and of its distance from the eye.
pub fn receiver_point(view: &View, x: u32, y: u32, tri: [Vec3; 3], fallback: Vec3) -> (Vec3, Vec3) {
    let [a, b, c] = tri.map(|p| p.as_dvec3());
    let n = (b - a).cross(c - a);
    let d = view.ray_col(x) + view.ray_row(y) + view.forward;
    let eye = view.eye.as_dvec3();
    let den = n.dot(d);
    if den.abs() > 1e-9 * n.length() * d.length() {
        let t = n.dot(a - eye) / den;
        let p = eye + d * t;
        let p32 = p.as_vec3();
        if t > 0.0 && p32.is_finite() {
            let err = p32.abs() * (0.5 * f32::EPSILON) + p.abs().as_vec3() * 2f32.powi(-40) + Vec3::splat(f32::MIN_POSITIVE);
            return (p32, err);
        }
    }
    let err = (fallback.abs() + Vec3::splat((fallback - view.eye).abs().max_element())) * (64.0 * f32::EPSILON);
    (fallback, err)
}

/// pbrt-v4's `OffsetRayOrigin`: `p` moved along the unit normal `n` by the error box `err`
/// projected on it (`d = |n|·err`), to the side of `w`, each moved component then rounded one
/// float further away from `p`. The offset point lies on `w`'s side of the plane through the
/// exact point with normal `n`; [`offset_ray_origin_verified`] also checks it against the
/// receiver triangle's plane in f64.
#[inline]
pub fn offset_ray_origin(p: Vec3, err: Vec3, n: Vec3, w: Vec3) -> Vec3 {
    offset_ray_origin_to(p, err, n, w.dot(n) < 0.0)
}

/// [`offset_ray_origin`] with `w`'s side given: `back` where `w·n < 0`.
#[inline]
fn offset_ray_origin_to(p: Vec3, err: Vec3, n: Vec3, back: bool) -> Vec3 {
    let d = n.abs().dot(err);
    let mut offset = n * d;
    if back {
        offset = -offset;
    }
    let mut po = p + offset;
    for i in 0..3 {
        if offset[i] > 0.0 {
            po[i] = po[i].next_up();
        } else if offset[i] < 0.0 {
            po[i] = po[i].next_down();
        }
    }
    po
}

/// [`offset_ray_origin`], then checked in f64 against the plane of `tri`: while the origin is not
/// strictly on `w`'s side of it, the error box is doubled and widened by an ulp of the larger of
/// `p` and the triangle's first vertex (the error box is a bound, so the first try almost always
/// holds; a plane nearly through the origin, with `p` of tiny coordinates, needs the widening).
pub fn offset_ray_origin_verified(p: Vec3, err: Vec3, n: Vec3, w: Vec3, tri: [Vec3; 3]) -> Vec3 {
    VerifiedOrigin::new(p, err, n, tri).origin(w)
}

/// [`offset_ray_origin_verified`] for many directions `w` from one receiver point: its result
/// depends on `w` only through two signs (of `w·n` in f32, which side [`offset_ray_origin`]
/// moves to, and of `w·n₆₄` in f64, the side it is verified on), so each of the four cases is
/// computed once per point and the others are looked up — the same bits as calling it per ray.
pub struct VerifiedOrigin {
    p: Vec3,
    err: Vec3,
    n: Vec3,
    a: DVec3,
    n64: DVec3,
    memo: [Option<Vec3>; 4],
}

impl VerifiedOrigin {
    pub fn new(p: Vec3, err: Vec3, n: Vec3, tri: [Vec3; 3]) -> Self {
        let [a, b, c] = tri.map(|p| p.as_dvec3());
        VerifiedOrigin { p, err, n, a, n64: (b - a).cross(c - a), memo: [None; 4] }
    }

    /// The verified origin for a ray towards `w`.
    #[inline]
    pub fn origin(&mut self, w: Vec3) -> Vec3 {
        let back = w.dot(self.n) < 0.0;
        let front64 = w.as_dvec3().dot(self.n64) >= 0.0;
        let k = 2 * back as usize + front64 as usize;
        if let Some(o) = self.memo[k] {
            return o;
        }
        let (p, n, a, n64) = (self.p, self.n, self.a, self.n64);
        let side = if front64 { 1.0 } else { -1.0 };
        let mut e = self.err;
        let mut po = offset_ray_origin_to(p, e, n, back);
        for _ in 0..64 {
            if side * n64.dot(po.as_dvec3() - a) > 0.0 {
                break;
            }
            e = e * 2.0 + p.abs().max(a.abs().as_vec3()) * f32::EPSILON + Vec3::splat(f32::MIN_POSITIVE);
            po = offset_ray_origin_to(p, e, n, back);
        }
        self.memo[k] = Some(po);
        po
    }
}

/// The per-light part of [`visibility`]: what one pixel's `N` shadow rays need, so another
/// method may trace single pixels with exactly the rays (and the result) of `rt:N`.
pub struct PixelRays<'a> {
    scene: &'a Scene,
    view: &'a View,
    gbuf: &'a GBuffer,
    light_index: usize,
    sampler: LightSampler,
    nu: u32,
    nv: u32,
    /// The channels the light does not emit ([`normalize`]).
    dark: glam::BVec3,
}

// The light sample's own rounding is a few ulps of its coordinates; the segment stops short of
// it by a relative 2⁻²⁰ (~1e-6), far more than that, and far less than any caster gap a scene
// can meaningfully hold.
const TMAX: f32 = 1.0 - 1.0 / (1u32 << 20) as f32;

impl<'a> PixelRays<'a> {
    pub fn new(scene: &'a Scene, view: &'a View, gbuf: &'a GBuffer, light_index: usize, samples: u32) -> Self {
        let sampler = LightSampler::new(&scene.lights[light_index]);
        let (nu, nv) = sampler.grid(samples.max(1));
        let dark = scene.lights[light_index].dark_channels();
        PixelRays { scene, view, gbuf, light_index, sampler, nu, nv, dark }
    }

    /// The visible fraction at pixel `(x, y)` (`None` on background): `N` shadow rays from the
    /// receiver point ([`receiver_point`], with its error bound) to the pixel's stratified light
    /// samples, each from [`offset_ray_origin_verified`], through `bvh` (the scene's).
    pub fn pixel(&self, bvh: &ShadowBvh, x: u32, y: u32) -> Option<Vec3> {
        let hit = self.gbuf.hit(x, y)?;
        let tri = self.scene.meshes[hit.mesh as usize].triangle(hit.tri as usize);
        let (p, err) = receiver_point(self.view, x, y, tri, self.gbuf.point(self.view, x, y)?);
        let [a, b, c] = tri;
        let n = (b - a).cross(c - a).normalize_or_zero();
        let mut rng = SplitMix64::new(pixel_seed(x, y, self.light_index, SEED));
        let (mut vis, mut wsum, mut seen) = (Vec3::ZERO, Vec3::ZERO, 0u32);
        let mut origin = VerifiedOrigin::new(p, err, n, tri);
        for_each_stratified(self.nu, self.nv, &mut rng, |s, t| {
            let (l, wgt) = self.sampler.sample(p, s, t);
            wsum += wgt;
            let o = if n == Vec3::ZERO || !n.is_finite() {
                // Degenerate receiver: move along the ray by the error box instead.
                let dir = (l - p).normalize_or_zero();
                offset_ray_origin(p, err, dir, dir)
            } else {
                origin.origin(l - p)
            };
            let d = l - o;
            if d.length_squared() == 0.0 || n.dot(d) * n.dot(l - p) < 0.0 {
                // The light sample lies within the offset of p: nothing between them.
                vis += wgt;
                seen += 1;
                return;
            }
            if !bvh.occluded(o, d, 0.0, TMAX) {
                vis += wgt;
                seen += 1;
            }
        });
        Some(normalize(vis, wsum, seen as f32 / (self.nu * self.nv) as f32, self.dark))
    }
}

/// Ray-traced V-buffer of light `light_index`: row-major `width × height`, background = 1.
///
/// Per receiver pixel, `samples` shadow rays go from `p` ([`receiver_point`]: the pixel ray's
/// intersection with the hit triangle, with its error bound) to points on the light
/// ([`LightSampler`], stratified jittered, seeded per pixel from `(x, y, light_index)`), so the
/// result is bit-identical for any thread count. Each ray starts at [`offset_ray_origin_verified`]
/// (an offset of a few ulps of `p`, independent of the scene's size) and ends a relative
/// `2⁻²⁰` short of the light sample ([`PixelRays`]). Rows run in parallel with rayon unless
/// `sequential`. `progress` draws an indicatif bar over rows on stderr (hidden off a TTY).
#[allow(clippy::too_many_arguments)]
pub fn visibility(
    scene: &Scene,
    view: &View,
    gbuf: &GBuffer,
    bvh: &ShadowBvh,
    light_index: usize,
    samples: u32,
    progress: bool,
    sequential: bool,
) -> Vec<Vec3> {
    let rays = PixelRays::new(scene, view, gbuf, light_index, samples);
    let (w, h) = (gbuf.width, gbuf.height);
    let mut out = vec![Vec3::ONE; w as usize * h as usize];
    let bar = crate::output::progress_bar(progress, h as u64, &format!("rt:{samples}"));
    let row = |y: u32, row: &mut [Vec3]| {
        for x in 0..w {
            if let Some(v) = rays.pixel(bvh, x, y) {
                row[x as usize] = v;
            }
        }
        bar.inc(1);
    };
    if sequential {
        out.chunks_mut(w as usize).enumerate().for_each(|(y, r)| row(y as u32, r));
    } else {
        out.par_chunks_mut(w as usize).enumerate().for_each(|(y, r)| row(y as u32, r));
    }
    bar.finish_and_clear();
    out
}
