//! Ground-truth visibility: takes a [`Scene`], the eye-view [`GBuffer`](crate::raster::GBuffer) and a light, produces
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
pub mod tree;

use crate::error::Result;
use crate::scene::Scene;
use crate::visibility::{FrameContext, Plan, Stats, Visibility};
use glam::Vec3;
use std::sync::{Arc, OnceLock};
use std::time::Instant;

/// The ray-traced reference as a [`Visibility`] method: `samples` shadow rays per pixel. The
/// BVH is built on first use and kept for later frames of the same prepared scene.
pub struct RayTraced {
    pub samples: u32,
    bvh: Arc<OnceLock<rt::ShadowBvh>>,
}

impl RayTraced {
    pub fn new(samples: u32) -> Self {
        RayTraced { samples, bvh: Default::default() }
    }
    /// With a BVH slot shared by every ray-traced method of a prepared scene (built once).
    pub fn with_bvh(samples: u32, bvh: Arc<OnceLock<rt::ShadowBvh>>) -> Self {
        RayTraced { samples, bvh }
    }
}

impl Visibility for RayTraced {
    fn plan_light(&self, scene: &Scene, i: usize, p: &mut Plan) {
        let samples = self.samples;
        p.stages.push((format!("light {i}: ray-traced reference"), format!("{samples} shadow rays per pixel, obvhs CWBVH over casters")));
        p.buffers.push((
            format!("light {i}: V-buffer (f32 RGB)"),
            crate::raster::tiles::padded_pixels(scene.camera.width, scene.camera.height) * 12,
        ));
    }
    /// Builds the [`rt::ShadowBvh`] on first use (recorded as `stats.time("setup", …)`), then
    /// traces (recorded as `"rt"`).
    fn light(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<Vec<Vec3>> {
        let mut built = None;
        if self.bvh.get().is_none() {
            rt::check_memory(ctx.scene, rt::default_memory_budget())?;
        }
        let bvh = self.bvh.get_or_init(|| {
            let b = rt::build(ctx.scene);
            built = Some(b.build_time);
            b
        });
        if let Some(d) = built {
            stats.time("setup", d);
        }
        let t = Instant::now();
        let v = rt::visibility(ctx.scene, ctx.view, ctx.gbuf, bvh, li, self.samples, ctx.progress, ctx.sequential);
        stats.time("rt", t.elapsed());
        Ok(v)
    }
}

/// The paper's N-sample reference (§5.1) as a [`Visibility`] method: the average of `samples`
/// hard shadow images.
pub struct Accumulated {
    pub samples: u32,
}

impl Visibility for Accumulated {
    fn needs_adjacency(&self) -> bool {
        true
    }
    fn plan_light(&self, scene: &Scene, i: usize, p: &mut Plan) {
        p.stages.push((format!("light {i}: accumulated hard shadows"), format!("{} hard shadow volume passes", self.samples)));
        p.buffers.push((
            format!("light {i}: V-buffer (f32 RGB) + 1 hard pass"),
            crate::raster::tiles::padded_pixels(scene.camera.width, scene.camera.height) * 16,
        ));
    }
    /// `samples` hard shadow passes (recorded as `"accum"`).
    fn light(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<Vec<Vec3>> {
        // Hard shadow volumes from points on the light: the shadow volume methods' rule for a
        // light inside a closed caster applies.
        if let Some(v) = crate::volumes::enclosed_light(ctx, li, stats) {
            return Ok(v);
        }
        let t = Instant::now();
        let (v, bytes) = accum::visibility_with(
            ctx.scene,
            ctx.adjacency,
            ctx.tile_bounds,
            ctx.view,
            ctx.gbuf,
            li,
            self.samples,
            ctx.progress,
            ctx.sequential,
        );
        stats.shadow_bandwidth_bytes += bytes;
        stats.time("accum", t.elapsed());
        Ok(v)
    }
}
