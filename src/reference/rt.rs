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
use glam::{Vec3, Vec3A};
use obvhs::{BvhBuildParams, cwbvh::CwBvh, cwbvh::builder::build_cwbvh_from_tris, ray::Ray, triangle::Triangle};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// The occlusion structure: a CWBVH over every triangle of every mesh whose material casts
/// shadows, triangles stored in BVH leaf order.
pub struct ShadowBvh {
    bvh: Option<CwBvh>,
    /// Triangles indexed by BVH primitive slot (`tris[k]` = input triangle `primitive_indices[k]`).
    tris: Vec<Triangle>,
    /// Number of input (caster) triangles.
    pub triangles: usize,
    /// Wall time of [`build`] (gathering triangles + BVH construction).
    pub build_time: Duration,
}

impl ShadowBvh {
    /// True if the segment `origin + t·dir`, `t ∈ [tmin, tmax]`, hits a caster triangle.
    #[inline]
    pub fn occluded(&self, origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> bool {
        let Some(bvh) = &self.bvh else { return false };
        let ray = Ray::new(Vec3A::from(origin), Vec3A::from(dir), tmin, tmax);
        !bvh.ray_traverse_miss(ray, |r, id| self.tris[id].intersect(r))
    }
}

/// Builds the [`ShadowBvh`] of `scene` (its time is in [`ShadowBvh::build_time`]).
pub fn build(scene: &Scene) -> ShadowBvh {
    let start = Instant::now();
    let mut input: Vec<Triangle> = Vec::new();
    for m in scene.meshes.iter().filter(|m| m.material.casts_shadow) {
        for t in 0..m.indices.len() {
            let [a, b, c] = m.triangle(t);
            // Zero-area triangles block no ray, and obvhs' wide-BVH conversion can index out of
            // bounds on them (seen with several coincident degenerate triangles): leave them out.
            if (b - a).cross(c - a).length_squared() > 0.0 {
                input.push(Triangle { v0: a.into(), v1: b.into(), v2: c.into() });
            }
        }
    }
    let triangles = input.len();
    if input.is_empty() {
        return ShadowBvh { bvh: None, tris: Vec::new(), triangles, build_time: start.elapsed() };
    }
    // medium_build: PLOC + reinsertion, the preset obvhs recommends for traversal quality at a
    // build cost comparable to embree's.
    let bvh = build_cwbvh_from_tris(&input, BvhBuildParams::medium_build(), &mut Duration::default());
    let tris = bvh.primitive_indices.iter().map(|&i| input[i as usize]).collect();
    ShadowBvh { bvh: Some(bvh), tris, triangles, build_time: start.elapsed() }
}

/// Ray-traced V-buffer of light `light_index`: row-major `width × height`, background = 1.
///
/// Per receiver pixel, `samples` shadow rays go from `p` (= [`GBuffer::point`]) to points on the
/// light ([`LightSampler`], stratified jittered, seeded per pixel from `(x, y, light_index)`),
/// so the result is bit-identical for any thread count. Rows run in parallel with rayon unless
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
    let light = &scene.lights[light_index];
    let sampler = LightSampler::new(light);
    let (nu, nv) = sampler.grid(samples.max(1));
    let (w, h) = (gbuf.width, gbuf.height);
    let diag = scene.bounds().diagonal().max(light_extent(light)).max(1e-3);
    let mut out = vec![Vec3::ONE; w as usize * h as usize];
    let bar = progress_bar(progress, h as u64, &format!("rt:{samples}"));

    let row = |y: u32, row: &mut [Vec3]| {
        for x in 0..w {
            let Some(hit) = gbuf.hit(x, y) else { continue };
            let p = gbuf.point(view, x, y).unwrap();
            let [a, b, c] = scene.meshes[hit.mesh as usize].triangle(hit.tri as usize);
            let n = (b - a).cross(c - a).normalize_or_zero();
            // Ray origin offset (against self-intersection with the receiver's own triangle):
            //   eps = 2e-5·D + 32·ε₃₂·(‖p‖∞ + ‖p − eye‖∞)
            // with D the diagonal of the scene bounds: a scene-relative term for the depth
            // buffer's reconstruction error of p, plus a few ulps of p's coordinates and of its
            // distance from the eye (p = eye + t·d is rounded at that magnitude).
            let eps = 2e-5 * diag + 32.0 * f32::EPSILON * (p.abs().max_element() + (p - view.eye).abs().max_element());
            let mut rng = SplitMix64::new(pixel_seed(x, y, light_index, SEED));
            let (mut vis, mut wsum) = (Vec3::ZERO, Vec3::ZERO);
            for_each_stratified(nu, nv, &mut rng, |s, t| {
                let (l, wgt) = sampler.sample(p, s, t);
                wsum += wgt;
                // Offset along the geometric normal, towards the side the light sample is on.
                let side = if n.dot(l - p) >= 0.0 { eps } else { -eps };
                let o = if n == Vec3::ZERO { p + (l - p).normalize_or_zero() * eps } else { p + n * side };
                let d = l - o;
                let len = d.length();
                if len <= eps {
                    vis += wgt;
                    return;
                }
                // t = 1 is the light sample; stop eps (in distance) short of it.
                let tmax = 1.0 - eps / len;
                if !bvh.occluded(o, d, 0.0, tmax) {
                    vis += wgt;
                }
            });
            row[x as usize] = normalize(vis, wsum);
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

fn light_extent(light: &crate::scene::Light) -> f32 {
    match &light.shape {
        crate::scene::LightShape::Rect { u, v } => (*u + *v).length(),
        crate::scene::LightShape::Sphere { radius } => 2.0 * radius,
    }
}

/// An indicatif bar on stderr (hidden when `show` is false or stderr is not a terminal).
pub(crate) fn progress_bar(show: bool, len: u64, label: &str) -> indicatif::ProgressBar {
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
