//! The interface between the frame and the visibility methods: takes one frame's eye view (the
//! G-buffer and its per-tile receiver bounds) and the prepared geometry, and a method produces
//! one light's V-buffer (visible fraction of the light per pixel, RGB, row-major, background 1).
//!
//! Every method — hard shadow volumes, soft shadow volumes (exact or coverage texture, CPU or
//! GPU), depth complexity sampling, the ray-traced reference, accumulated hard shadows (paper
//! §5.1) — is a type implementing [`Visibility`]; the frame (`pipeline`) owns the frame, the
//! methods own their own precomputations (BVH, coverage textures). This module depends on no
//! method, so the frame and the methods do not depend on each other. The frame's scene carries
//! each light's texture as shown this frame (a video light's frame resolved once, by the frame).

use crate::error::Result;
use crate::raster::{GBuffer, View};
use crate::scene::{Aabb, Scene};
use crate::silhouette::Adjacency;
use glam::Vec3;
use std::time::Duration;

/// Counters a user tunes by, and time per pass.
#[derive(Clone, Debug, Default)]
pub struct Stats {
    pub triangles: usize,
    pub silhouette_edges: usize,
    pub wedges: usize,
    /// Wedges for which a paper plane could not be built and a looser bound was used.
    pub wedge_fallback_planes: usize,
    /// Shadow volumes containing the eye (per light, summed).
    pub eye_volume_count: i64,
    pub pixels_depth: u64,
    pub pixels_pass1: u64,
    pub pixels_pass2: u64,
    /// Receiver points tested against a wedge that were inside it (coverage evaluations).
    pub pixel_wedge_evaluations: u64,
    /// Depth complexity sampling (`ssv-dc`): wedges of the light's potential silhouette edges.
    pub potential_silhouette_wedges: usize,
    /// Depth complexity sampling: per-sample counter updates (edge updates × samples).
    pub sample_updates: u64,
    /// Depth complexity sampling: pixels whose anchor fell within rounding of an edge's plane
    /// and were decided by one counting ray per sample instead.
    pub ray_fallback_pixels: u64,
    /// Depth complexity sampling: pixels some wedge reaches that took `rt:N`'s shadow rays,
    /// the cheaper way for them ([`crate::dc::Path`]).
    pub traced_pixels: u64,
    /// Depth complexity sampling: of [`Stats::traced_pixels`], those traced because their
    /// tile's in-wedge tests reached the cost of its rays ([`crate::dc::TILE_BUDGET`]), or its
    /// bin list was too long to test within that cost (the list never built).
    pub budget_traced_pixels: u64,
    /// Bytes of depth and V-buffer read and written by the shadow passes (paper §5.2).
    pub shadow_bandwidth_bytes: u64,
    /// Lights whose shadow passes were left out (they emit away from every receiver in view).
    pub lights_skipped: usize,
    /// Lights whose centre is inside a closed caster, the eye outside it (V = 0, no passes).
    pub enclosed_lights: usize,
    /// Memory of the coverage textures used (0 for exact coverage).
    pub coverage_texture_bytes: u64,
    /// Pixels showing a visible light ([`crate::emitters`]).
    pub emitter_pixels: u64,
    /// Time per stage, in the order they ran. `setup` entries are one-off precomputations of a
    /// method (BVH build, coverage texture build) that later frames of a prepared scene reuse;
    /// `prepare` entries are geometry precomputations shared by methods (edge adjacency).
    pub times: Vec<(String, Duration)>,
}

impl Stats {
    pub fn time(&mut self, name: &str, d: Duration) {
        self.times.push((name.to_string(), d));
    }
}

/// What a render will do: the stages it runs and the buffers and precomputations it allocates,
/// each with the reason; what the scene does not need is listed as left out.
#[derive(Clone, Debug, Default)]
pub struct Plan {
    pub stages: Vec<(String, String)>,
    pub buffers: Vec<(String, u64)>,
    pub left_out: Vec<String>,
}

impl Plan {
    pub fn total_bytes(&self) -> u64 {
        self.buffers.iter().map(|b| b.1).sum()
    }
}

impl std::fmt::Display for Plan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "stages")?;
        for (i, (s, why)) in self.stages.iter().enumerate() {
            writeln!(f, "  {:>2}. {s:<28} {why}", i + 1)?;
        }
        writeln!(f, "buffers and precomputations")?;
        for (b, bytes) in &self.buffers {
            writeln!(f, "  {b:<44} {:>10.2} MB", *bytes as f64 / 1e6)?;
        }
        writeln!(f, "  {:<44} {:>10.2} MB", "total", self.total_bytes() as f64 / 1e6)?;
        if !self.left_out.is_empty() {
            writeln!(f, "left out")?;
            for l in &self.left_out {
                writeln!(f, "  - {l}")?;
            }
        }
        Ok(())
    }
}

/// One frame's eye view and the prepared geometry, as every method reads them.
pub struct FrameContext<'a> {
    /// This frame's scene (camera and lights of the frame; geometry shared with the prepared
    /// scene).
    pub scene: &'a Scene,
    pub view: &'a View,
    pub gbuf: &'a GBuffer,
    /// Per tile, the bounds of its receiver points (`None`: the tile sees no surface).
    pub tile_bounds: &'a [Option<Aabb>],
    /// Row-major: true where a surface is hit.
    pub receiver: &'a [bool],
    /// Edge adjacency of every caster mesh (empty unless [`Visibility::needs_adjacency`]).
    pub adjacency: &'a [Option<Adjacency>],
    /// The sequential gold path (no rayon) instead of rayon's current pool.
    pub sequential: bool,
    /// Show a progress bar on long work.
    pub progress: bool,
}

impl FrameContext<'_> {
    /// Runs `f` on the CPU's frame context of `scene` at its own camera (depth pass, tile
    /// bounds, receiver mask, the casters' adjacency; rayon's pool): for running one method's
    /// light pass outside a frame, as the tests and benchmarks that compare methods or backends
    /// on the same G-buffer do.
    pub fn with_cpu<R>(scene: &Scene, f: impl FnOnce(&FrameContext) -> R) -> R {
        let view = View::new(&scene.camera);
        let (gbuf, _) = crate::raster::rasterize(scene, &view, false);
        let tile_bounds = gbuf.tile_bounds(&view);
        let receiver = gbuf.receiver_mask();
        let adjacency = crate::silhouette::adjacency_for(scene);
        f(&FrameContext {
            scene,
            view: &view,
            gbuf: &gbuf,
            tile_bounds: &tile_bounds,
            receiver: &receiver,
            adjacency: &adjacency,
            sequential: false,
            progress: false,
        })
    }
}

/// A visibility method: fills one light's V-buffer for a frame.
pub trait Visibility: Send + Sync {
    /// Whether it needs the casters' edge adjacency (the shadow volume methods).
    fn needs_adjacency(&self) -> bool {
        false
    }
    /// Adds the stages, buffers and left-out parts of light `li` to `plan`.
    fn plan_light(&self, scene: &Scene, li: usize, plan: &mut Plan);
    /// V-buffer of light `li`: row-major RGB, 1 on background pixels, clamped to [0, 1].
    fn light(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<Vec<Vec3>>;
}
