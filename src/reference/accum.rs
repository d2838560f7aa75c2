//! The paper's reference (§5.1, "1024-sample shadow"): takes a [`Scene`], the eye-view
//! [`GBuffer`] and one light, produces the V-buffer as the (weighted) average of `N` hard shadow
//! images, one per point sample on the light, each rendered with the project's hard shadow
//! volume pass [`crate::pass1::point_light_visibility`]. Unlike [`super::rt`], the sample set is
//! global (the same `N` light points for every pixel: stratified jittered with the fixed seed
//! [`super::sampling::SEED`]), so its error shows as `N` overlapping hard shadows (banding), as
//! in the paper's Figure 14. Texture weighting as in [`super::sampling`].

use super::sampling::{LightSampler, SEED, SplitMix64, for_each_stratified, normalize};
use crate::raster::{GBuffer, View};
use crate::scene::{LightShape, Scene};
use glam::Vec3;

/// The global sample set of light `light_index`: `samples` points with RGB weights.
///
/// For a sphere light a single disk must serve every pixel; it is taken perpendicular to the
/// direction from the centre of the receivers in view (bounds centre of the G-buffer points; the
/// eye if nothing is hit) to the light centre. That matches [`super::sampling`]'s per-pixel disk
/// only approximately away from that centre.
pub fn sample_set(scene: &Scene, view: &View, gbuf: &GBuffer, light_index: usize, samples: u32) -> Vec<(Vec3, Vec3)> {
    let light = &scene.lights[light_index];
    let sampler = LightSampler::new(light);
    let (nu, nv) = sampler.grid(samples.max(1));
    let anchor = match light.shape {
        LightShape::Sphere { .. } => gbuf.receiver_bounds(view).map_or(view.eye, |b| (b.min + b.max) * 0.5),
        LightShape::Rect { .. } => light.center,
    };
    let mut rng = SplitMix64::new(SEED ^ (light_index as u64).wrapping_mul(0xA076_1D64_78BD_642F));
    let mut set = Vec::with_capacity(samples as usize);
    for_each_stratified(nu, nv, &mut rng, |s, t| set.push(sampler.sample(anchor, s, t)));
    set
}

/// Accumulated V-buffer of light `light_index`: row-major `width × height`, background = 1.
/// `V_c = Σ_k hard_k · w_kc / Σ_k w_kc` over the global sample set. Each hard shadow image is
/// parallel inside pass 1 unless `sequential`; `progress` shows a bar over the samples.
pub fn visibility(
    scene: &Scene,
    view: &View,
    gbuf: &GBuffer,
    light_index: usize,
    samples: u32,
    progress: bool,
    sequential: bool,
) -> Vec<Vec3> {
    let adjacency = crate::silhouette::adjacency_for(scene);
    let bounds = gbuf.tile_bounds(view);
    visibility_with(scene, &adjacency, &bounds, view, gbuf, light_index, samples, progress, sequential).0
}

/// [`visibility`] with the prepared adjacency and this frame's tile bounds given; also returns
/// the depth + V-buffer bytes its hard shadow passes moved (§5.2).
#[allow(clippy::too_many_arguments)]
pub fn visibility_with(
    scene: &Scene,
    adjacency: &[Option<crate::silhouette::Adjacency>],
    bounds: &[Option<crate::scene::Aabb>],
    view: &View,
    gbuf: &GBuffer,
    light_index: usize,
    samples: u32,
    progress: bool,
    sequential: bool,
) -> (Vec<Vec3>, u64) {
    let set = sample_set(scene, view, gbuf, light_index, samples);
    let mut bytes = 0u64;
    let n = gbuf.width as usize * gbuf.height as usize;
    let mut vis = vec![Vec3::ZERO; n];
    let wsum = set.iter().fold(Vec3::ZERO, |s, &(_, w)| s + w);
    // A channel the light emits but none of the samples carries gets the unweighted visible
    // fraction (`normalize`): only then is the unweighted sum kept.
    let dark = scene.lights[light_index].dark_channels();
    let mut seen = (wsum.cmple(Vec3::ZERO) & !dark).any().then(|| vec![0f32; n]);
    let bar = crate::output::progress_bar(progress, set.len() as u64, &format!("accum:{samples}"));
    for &(point, w) in &set {
        let (hard, b) = crate::pass1::point_light_visibility_with(scene, adjacency, bounds, view, gbuf, point, sequential);
        bytes += b;
        debug_assert_eq!(hard.len(), n);
        for (acc, &h) in vis.iter_mut().zip(&hard) {
            *acc += w * h;
        }
        if let Some(seen) = &mut seen {
            for (s, &h) in seen.iter_mut().zip(&hard) {
                *s += h;
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let mask = gbuf.receiver_mask();
    let count = set.len().max(1) as f32;
    let value = |(i, (&v, &m)): (usize, (&Vec3, &bool))| {
        // (Without `seen`, every channel has weight or is dark: the fraction is not read.)
        let visible = seen.as_ref().map_or(1.0, |s| s[i] / count);
        if m { normalize(v, wsum, visible, dark) } else { Vec3::ONE }
    };
    (vis.iter().zip(&mask).enumerate().map(value).collect(), bytes)
}
