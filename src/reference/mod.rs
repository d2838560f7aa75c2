//! Ground-truth visibility: takes a [`Scene`], the eye-view [`GBuffer`] and a light, produces
//! reference V-buffers (visible fraction of the light, RGB, row-major, background = 1) that the
//! soft shadow volume output is measured against:
//! * [`rt`]: ray-traced, `N` stratified shadow rays per pixel through an obvhs BVH;
//! * [`accum`]: the paper's "1024-sample shadow" (§5.1): average of `N` hard shadow images;
//! * [`analytic`]: the exact answer for one convex occluder under a rect light (a test oracle);
//! * [`sampling`]: the light sample sets (and the sphere / textured-light definitions) both use.

pub mod accum;
pub mod analytic;
pub mod rt;
pub mod sampling;

use crate::pipeline::{Method, Stats};
use crate::raster::{GBuffer, View};
use crate::scene::Scene;
use glam::Vec3;
use std::time::Instant;

/// The one entry point the pipeline calls for the reference methods.
///
/// * `Method::Rt { samples }`: builds the [`rt::ShadowBvh`] (recorded as `stats.time("setup", …)`),
///   then traces (recorded as `"rt"`).
/// * `Method::Accum { samples }`: `samples` hard shadow passes (recorded as `"accum"`).
///
/// # Panics
/// For `Method::Hard` / `Method::Ssv` (not reference methods), or `light_index` out of range.
#[allow(clippy::too_many_arguments)]
pub fn visibility(
    scene: &Scene,
    view: &View,
    gbuf: &GBuffer,
    light_index: usize,
    method: &Method,
    progress: bool,
    sequential: bool,
    stats: &mut Stats,
) -> Vec<Vec3> {
    match *method {
        Method::Rt { samples } => {
            let bvh = rt::build(scene);
            stats.time("setup", bvh.build_time);
            let t = Instant::now();
            let v = rt::visibility(scene, view, gbuf, &bvh, light_index, samples, progress, sequential);
            stats.time("rt", t.elapsed());
            v
        }
        Method::Accum { samples } => {
            let t = Instant::now();
            let (v, bytes) = accum::visibility_counted(scene, view, gbuf, light_index, samples, progress, sequential);
            stats.shadow_bandwidth_bytes += bytes;
            stats.time("accum", t.elapsed());
            v
        }
        ref m => panic!("reference::visibility handles rt:N and accum:N, not '{}'", m.label()),
    }
}
