//! The shadow volume methods on the CPU rasterizer: takes one light's [`LightVolumes`] from the
//! front end, runs pass 1 (hard shadow quads, §3.2.1, [`crate::pass1`]) and pass 2 (wedges,
//! §3.2.2, [`crate::pass2`]: exact coverage, or the §3.3 coverage texture; float or §4.2 8-bit
//! V-buffer) over the tiles, produces the resolved V-buffer.

use super::{CoverageMode, CoverageSource, FrontEnd, VolumeMethod, count_pass2, enclosed_light};
use crate::error::Result;
use crate::pass2::{self, Kernel};
use crate::raster::tiles::TiledBuffer;
use crate::scene::Scene;
use crate::visibility::{FrameContext, Plan, Stats, Visibility};
use crate::{pass1, resolve};
use glam::Vec3;
use std::time::Instant;

/// Hard shadow volumes from the light centre (pass 1 only; no precomputation to keep).
#[derive(Clone, Copy, Debug, Default)]
pub struct HardShadows;

/// Soft shadow volumes: both passes.
pub struct SoftShadowVolumes {
    front: FrontEnd,
}

impl SoftShadowVolumes {
    pub fn new(coverage: CoverageMode, vbuffer_bits: u8, kernel: Kernel) -> Self {
        SoftShadowVolumes { front: FrontEnd::new(VolumeMethod::soft(coverage, vbuffer_bits, kernel)) }
    }
}

/// Pass 1 of a light's quads: the V-buffer holding `1 − H`.
fn run_pass1(ctx: &FrameContext, eye_count: i32, quads: &[pass1::ShadowQuad], stats: &mut Stats) -> TiledBuffer<f32> {
    let t = Instant::now();
    let mut v = TiledBuffer::new(ctx.view.width, ctx.view.height, 1.0 - eye_count as f32);
    let tested = pass1::render(quads, ctx.view, ctx.gbuf, ctx.tile_bounds, &mut v, ctx.sequential);
    stats.pixels_pass1 += tested;
    stats.time("pass1", t.elapsed());
    // Depth read + V read/write per tested pixel (§5.2 style accounting).
    stats.shadow_bandwidth_bytes += tested * 12;
    v
}

/// Both passes of the front end's method on the CPU: the resolved V-buffer of light `li`.
fn run(front: &FrontEnd, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<Vec<Vec3>> {
    if let Some(v) = enclosed_light(ctx, li, stats) {
        return Ok(v);
    }
    let Some(vol) = front.prepare(ctx, li, stats, u64::MAX)? else { return Ok(vec![Vec3::ONE; ctx.receiver.len()]) };
    let mut v = run_pass1(ctx, vol.eye_count, &vol.quads, stats);
    let Some(coverage) = &vol.coverage else { return Ok(resolve::scalar_to_rgb(&v, ctx.receiver)) };
    let m = front.method;
    let (view, gbuf, tb, seq, w) = (ctx.view, ctx.gbuf, ctx.tile_bounds, ctx.sequential, &vol.wedges[..]);
    let vb = m.vbuffer_value_bytes(vol.channels());
    let t = Instant::now();
    let c = match coverage {
        CoverageSource::Exact => {
            let cov = pass2::Exact(vol.emitter, m.kernel);
            if m.vbuffer_bits == 8 {
                // §4.2: 6 bits of penumbra levels + 2 overflow bits per channel; additive and
                // subtractive contributions in separate channels, subtracted at the end.
                let mut pen = TiledBuffer::new(view.width, view.height, [0u8; 2]);
                let c = pass2::render(w, &cov, view, gbuf, tb, &mut pen, pass2::accumulate_8bit, seq);
                pass2::resolve_8bit(&mut v, &pen);
                c
            } else {
                pass2::render(w, &cov, view, gbuf, tb, &mut v, |v, w, c| *v += w * c, seq)
            }
        }
        CoverageSource::Texture { frame, table, filter, .. } => {
            let cov = pass2::Textured { frame: *frame, tex: table, filter: *filter, light_tex: vol.light_texture.as_deref() };
            if vol.light_texture.is_some() {
                let mut rgb = TiledBuffer { grid: v.grid, data: v.data.iter().map(|&x| Vec3::splat(x)).collect() };
                let c = pass2::render(w, &cov, view, gbuf, tb, &mut rgb, |v, w, c| *v += Vec3::from(c) * w, seq);
                stats.time("pass2", t.elapsed());
                count_pass2(stats, c.pixels_tested, c.evaluations, vb);
                return Ok(resolve::rgb_to_rgb(&rgb, ctx.receiver, vol.dark));
            }
            if m.vbuffer_bits == 8 {
                let mut pen = TiledBuffer::new(view.width, view.height, [0u8; 2]);
                let c = pass2::render(w, &cov, view, gbuf, tb, &mut pen, |v, w, c| pass2::accumulate_8bit(v, w, c[0]), seq);
                pass2::resolve_8bit(&mut v, &pen);
                c
            } else {
                pass2::render(w, &cov, view, gbuf, tb, &mut v, |v, w, c| *v += w * c[0], seq)
            }
        }
    };
    stats.time("pass2", t.elapsed());
    count_pass2(stats, c.pixels_tested, c.evaluations, vb);
    Ok(resolve::scalar_to_rgb(&v, ctx.receiver))
}

impl Visibility for HardShadows {
    fn needs_adjacency(&self) -> bool {
        true
    }
    fn plan_light(&self, scene: &Scene, i: usize, p: &mut Plan) {
        FrontEnd::new(VolumeMethod::hard()).plan_light(scene, i, p, "");
    }
    fn light(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<Vec<Vec3>> {
        run(&FrontEnd::new(VolumeMethod::hard()), ctx, li, stats)
    }
}

impl Visibility for SoftShadowVolumes {
    fn needs_adjacency(&self) -> bool {
        true
    }
    fn plan_light(&self, scene: &Scene, i: usize, p: &mut Plan) {
        self.front.plan_light(scene, i, p, "");
    }
    fn light(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<Vec<Vec3>> {
        run(&self.front, ctx, li, stats)
    }
}
