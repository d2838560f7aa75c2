//! The shadow volume methods as [`Visibility`] types: takes a frame's G-buffer and the casters'
//! adjacency, produces one light's V-buffer by the paper's two passes — silhouettes from the
//! light centre (§3.1) → hard shadow quads into the V-buffer (pass 1, §3.2.1) → penumbra wedges
//! (§3.1) → their coverage added (pass 2, §3.2.2, exact or through a 4D coverage texture,
//! §3.3, with a float or the §4.2 8-bit V-buffer) → clamp.
//!
//! [`HardShadows`] stops after pass 1; [`SoftShadowVolumes`] runs both and keeps the coverage
//! textures it built (per light size and texture), so a prepared scene rebuilds one only when
//! the light's size or its video frame changes.

use crate::coverage::texture::{CoverageTexture, Filter, Sampling};
use crate::error::{Error, Result};
use crate::pass2::{self, Emitter, Kernel, LightFrame};
use crate::raster::tiles::TiledBuffer;
use crate::scene::{LightShape, LightTexture, Scene};
use crate::visibility::{FrameContext, Plan, Stats, Visibility, light_texture, texture_mean};
use crate::{pass1, resolve, silhouette};
use glam::Vec3;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// How pass 2 gets an edge's coverage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CoverageMode {
    /// Exact clipping (rect) or disk (sphere) coverage; a textured light uses a 32² quadrilinear
    /// coverage texture (its texels are the lights).
    Exact,
    /// An `n`² × `n`² coverage texture looked up with `filter` (§3.3).
    Texture { n: u32, filter: Filter },
}

/// Hard shadow volumes from the light centre (pass 1 only).
#[derive(Clone, Copy, Debug, Default)]
pub struct HardShadows;

/// Soft shadow volumes: both passes.
pub struct SoftShadowVolumes {
    pub coverage: CoverageMode,
    /// V-buffer precision of pass 2: 32 (f32) or 8 (§4.2: 6 bits of levels + 2 overflow bits).
    pub vbuffer_bits: u8,
    pub kernel: Kernel,
    textures: Mutex<TextureCache>,
}

impl SoftShadowVolumes {
    pub fn new(coverage: CoverageMode, vbuffer_bits: u8, kernel: Kernel) -> Self {
        SoftShadowVolumes { coverage, vbuffer_bits, kernel, textures: Mutex::new(TextureCache::default()) }
    }
    /// The texture size and filter used for a light, if any.
    fn texture_mode(&self, textured: bool) -> Option<(u32, Filter)> {
        match self.coverage {
            CoverageMode::Texture { n, filter } => Some((n, filter)),
            CoverageMode::Exact if textured => Some((32, Filter::Quadrilinear)),
            CoverageMode::Exact => None,
        }
    }
}

/// Coverage textures already built, keyed by (n, light half sizes, texture identity): a video
/// frame that repeats, or a still light over many frames, is not rebuilt.
#[derive(Default)]
struct TextureCache {
    entries: Vec<(usize, [u32; 2], usize, Arc<CoverageTexture>)>,
    builds: usize,
}

impl TextureCache {
    fn get(&mut self, n: usize, frame: &LightFrame, tex: Option<&Arc<LightTexture>>) -> (Arc<CoverageTexture>, bool) {
        let key_tex = tex.map_or(0, |t| Arc::as_ptr(t) as usize);
        let hs = [frame.hu.to_bits(), frame.hv.to_bits()];
        if let Some(e) = self.entries.iter().find(|e| e.0 == n && e.1 == hs && e.2 == key_tex) {
            return (e.3.clone(), false);
        }
        // Node sampling (samples on the light border and corners): clipped endpoints nearly
        // always lie on the border, where texel-centre samples would need clamping (helper
        // measurements: quadrilinear n = 32 max 1.5e-2 → 1e-7 for endpoints on the border).
        // A light texture above MAX_LIGHT_TEXELS per side is box-filtered down first (the paper
        // builds its coverage textures from a small image, §3.3): the build costs grow with the
        // texels, the coverage of a region changes only where an edge cuts a merged texel.
        let small = tex.and_then(|t| downsample(t, MAX_LIGHT_TEXELS));
        let src = small.as_ref().or(tex.map(|t| &**t));
        let t = Arc::new(CoverageTexture::build_sampled(n, frame.hu, frame.hv, src, Sampling::Nodes));
        self.builds += 1;
        if self.entries.len() >= 8 {
            self.entries.remove(0);
        }
        self.entries.push((n, hs, key_tex, t.clone()));
        (t, true)
    }
}

/// Largest light texture side the coverage texture is built from (bigger ones are box-filtered
/// to it): 1024² took 12 s to build, 128² takes ~0.2 s (2-core VM).
pub const MAX_LIGHT_TEXELS: u32 = 128;

/// `t` resampled to at most `max` texels per side by area-weighted box filtering (each output
/// texel is the mean radiance of the input area it covers, so the light's total emission is
/// kept exactly up to rounding); `None` when it is small enough already.
pub fn downsample(t: &LightTexture, max: u32) -> Option<LightTexture> {
    if t.width <= max && t.height <= max {
        return None;
    }
    let (w, h) = (t.width.min(max), t.height.min(max));
    // Separable: 1D weights of input texel k in output texel i (coverage of [i, i+1)·n/m).
    let weights = |n: u32, m: u32| -> Vec<Vec<(usize, f64)>> {
        let s = n as f64 / m as f64;
        (0..m)
            .map(|i| {
                let (a, b) = (i as f64 * s, (i + 1) as f64 * s);
                (a.floor() as usize..(b.ceil() as usize).min(n as usize))
                    .map(|k| (k, ((k + 1) as f64).min(b) - (k as f64).max(a)))
                    .filter(|&(_, wt)| wt > 0.0)
                    .map(|(k, wt)| (k, wt / s))
                    .collect()
            })
            .collect()
    };
    let (wx, wy) = (weights(t.width, w), weights(t.height, h));
    let mut texels = Vec::with_capacity((w * h) as usize);
    for ry in &wy {
        for rx in &wx {
            let mut c = glam::DVec3::ZERO;
            for &(y, fy) in ry {
                for &(x, fx) in rx {
                    c += t.texels[y * t.width as usize + x].as_dvec3() * (fx * fy);
                }
            }
            texels.push(c.as_vec3());
        }
    }
    Some(LightTexture { width: w, height: h, texels })
}

/// Silhouettes and pass 1 of light `li`: the V-buffer holding `1 − H`, the quads, the light;
/// `None` when the light's silhouette is empty and the eye is in no volume (all lit).
pub(crate) fn hard_pass(ctx: &FrameContext, li: usize, stats: &mut Stats) -> Option<(TiledBuffer<f32>, Vec<pass1::ShadowQuad>)> {
    let light = &ctx.scene.lights[li];
    let t = Instant::now();
    let sil = silhouette::find(ctx.scene, ctx.adjacency, light.center, ctx.view.eye);
    stats.silhouette_edges += sil.edges.len();
    stats.eye_volume_count += sil.eye_count as i64;
    stats.time("silhouettes", t.elapsed());
    if sil.edges.is_empty() && sil.eye_count == 0 {
        return None;
    }
    let quads: Vec<pass1::ShadowQuad> = sil.edges.iter().map(|e| pass1::ShadowQuad::new(e, light.center)).collect();
    let t = Instant::now();
    let mut v = TiledBuffer::new(ctx.view.width, ctx.view.height, 1.0 - sil.eye_count as f32);
    let tested = pass1::render(&quads, ctx.view, ctx.gbuf, ctx.tile_bounds, &mut v, ctx.sequential);
    stats.pixels_pass1 += tested;
    stats.time("pass1", t.elapsed());
    // Depth read + V read/write per tested pixel (§5.2 style accounting).
    stats.shadow_bandwidth_bytes += tested * 12;
    Some((v, quads))
}

fn all_lit(ctx: &FrameContext) -> Vec<Vec3> {
    vec![Vec3::ONE; ctx.receiver.len()]
}

impl Visibility for HardShadows {
    fn needs_adjacency(&self) -> bool {
        true
    }
    fn plan_light(&self, scene: &Scene, i: usize, p: &mut Plan) {
        plan_volumes(p, scene, i);
        p.buffers.push((format!("light {i}: V-buffer (f32, 1 channel)"), crate::pipeline::padded_pixels(&scene.camera) * 4));
        p.left_out.push(format!("light {i}: RGB V-buffer (uncoloured light: colour applied in shading)"));
        p.left_out.push(format!("light {i}: wedges and pass 2 (hard shadows only)"));
    }
    fn light(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<Vec<Vec3>> {
        Ok(match hard_pass(ctx, li, stats) {
            None => all_lit(ctx),
            Some((v, _)) => resolve::scalar_to_rgb(&v, ctx.receiver),
        })
    }
}

/// `rect` or `sphere`, as the plans name a light.
pub(crate) fn shape_name(l: &crate::scene::Light) -> &'static str {
    match l.shape {
        LightShape::Rect { .. } => "rect",
        LightShape::Sphere { .. } => "sphere",
    }
}

pub(crate) fn plan_volumes(p: &mut Plan, scene: &Scene, i: usize) {
    let shape = shape_name(&scene.lights[i]);
    p.stages.push((format!("light {i}: silhouettes"), format!("{shape} light, from its centre")));
    p.stages.push((format!("light {i}: pass 1"), "hard shadow quads into the V-buffer (z-pass + eye count)".into()));
}

fn resolve_8bit(v: &mut TiledBuffer<f32>, pen: &TiledBuffer<[u8; 2]>) {
    for (v, q) in v.data.iter_mut().zip(&pen.data) {
        *v += (q[0] as f32 - q[1] as f32) / pass2::LEVELS_8BIT;
    }
}

/// Pass-2 counters and its §5.2 bandwidth: a depth read per tested pixel, a V-buffer read and
/// write (of `v_bytes`) per coverage evaluation.
fn count_pass2(stats: &mut Stats, c: pass2::Pass2Counts, v_bytes: u64) {
    stats.pixels_pass2 += c.pixels_tested;
    stats.pixel_wedge_evaluations += c.evaluations;
    stats.shadow_bandwidth_bytes += c.pixels_tested * 4 + c.evaluations * 2 * v_bytes;
}

impl Visibility for SoftShadowVolumes {
    fn needs_adjacency(&self) -> bool {
        true
    }
    fn plan_light(&self, scene: &Scene, i: usize, p: &mut Plan) {
        let l = &scene.lights[i];
        let shape = shape_name(&scene.lights[i]);
        let textured = l.texture.is_some() || l.video.is_some();
        let channels = if textured { 3 } else { 1 };
        plan_volumes(p, scene, i);
        p.stages.push((format!("light {i}: wedges"), format!("one per silhouette edge, {shape} light")));
        match self.texture_mode(textured) {
            Some((n, f)) => {
                let n = n as u64;
                let what = if l.video.is_some() { "rebuilt when the video frame changes" } else { "built once" };
                p.stages.push((format!("light {i}: coverage texture"), format!("{n}² subtextures of {n}², {channels} channel(s), {what}")));
                p.buffers.push((format!("light {i}: coverage texture {n}^4 x {channels} f32"), n.pow(4) * 4 * channels));
                p.stages.push((
                    format!("light {i}: pass 2"),
                    format!("wedges, coverage texture, {} filtering", format!("{f:?}").to_lowercase()),
                ));
            }
            None => {
                p.stages.push((
                    format!("light {i}: pass 2"),
                    format!("wedges, exact {} coverage", if shape == "rect" { "clipping" } else { "disk" }),
                ));
                p.left_out.push(format!("light {i}: coverage texture (untextured light, exact coverage)"));
            }
        }
        let px = crate::pipeline::padded_pixels(&scene.camera);
        if self.vbuffer_bits == 8 {
            p.buffers.push((format!("light {i}: V-buffer (f32 umbra count) + 2 x 8-bit penumbra channels"), px * 6));
        } else {
            p.buffers
                .push((format!("light {i}: V-buffer (f32, {channels} channel{})", if channels > 1 { "s" } else { "" }), px * 4 * channels));
        }
        if channels == 1 {
            p.left_out.push(format!("light {i}: RGB V-buffer (uncoloured light: colour applied in shading)"));
        }
    }
    fn light(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<Vec<Vec3>> {
        let light = &ctx.scene.lights[li];
        let Some((mut v, quads)) = hard_pass(ctx, li, stats) else { return Ok(all_lit(ctx)) };
        let (view, gbuf, tb, seq) = (ctx.view, ctx.gbuf, ctx.tile_bounds, ctx.sequential);
        let emitter = match &light.shape {
            LightShape::Rect { u, v: lv } => Emitter::Rect(LightFrame::rect(light.center, *u, *lv)),
            LightShape::Sphere { radius } => Emitter::Sphere { c: light.center, r: *radius },
        };
        let t = Instant::now();
        let wedges = pass2::build_wedges(&quads, &emitter);
        stats.wedges += wedges.len();
        stats.wedge_fallback_planes += wedges.iter().map(|w| w.missing as usize).sum::<usize>();
        stats.time("wedges", t.elapsed());
        let texture = light_texture(light, ctx.frame_time);
        let vb = if self.vbuffer_bits == 8 { 2 } else { 4 };
        let Some((n, filter)) = self.texture_mode(texture.is_some()) else {
            let t = Instant::now();
            let cov = pass2::Exact(emitter, self.kernel);
            let c = if self.vbuffer_bits == 8 {
                // §4.2: 6 bits of penumbra levels + 2 overflow bits per channel; additive and
                // subtractive contributions in separate channels, subtracted at the end.
                let mut pen = TiledBuffer::new(view.width, view.height, [0u8; 2]);
                let c = pass2::render(&wedges, &cov, view, gbuf, tb, &mut pen, pass2::accumulate_8bit, seq);
                resolve_8bit(&mut v, &pen);
                c
            } else {
                pass2::render(&wedges, &cov, view, gbuf, tb, &mut v, |v, w, c| *v += w * c, seq)
            };
            stats.time("pass2", t.elapsed());
            count_pass2(stats, c, vb);
            return Ok(resolve::scalar_to_rgb(&v, ctx.receiver));
        };
        let Emitter::Rect(frame) = emitter else {
            return Err(Error::invalid(format!("light {li}: coverage textures need a rect light (a sphere light uses exact coverage)")));
        };
        if texture.is_some() && self.vbuffer_bits == 8 {
            return Err(Error::invalid(format!("light {li}: the 8-bit V-buffer holds one channel; textured lights need 32 bits")));
        }
        let t = Instant::now();
        let (tex, built) =
            self.textures.lock().map_err(|_| Error::invalid("coverage texture cache poisoned"))?.get(n as usize, &frame, texture.as_ref());
        if built {
            stats.time("setup", t.elapsed());
        }
        stats.coverage_texture_bytes += tex.memory_bytes() as u64;
        let cov = pass2::Textured { frame, tex: &tex, filter, light_tex: texture.as_deref() };
        let t = Instant::now();
        if let Some(lt) = texture.as_deref() {
            let mut rgb = TiledBuffer { grid: v.grid, data: v.data.iter().map(|&x| Vec3::splat(x)).collect() };
            let c = pass2::render(&wedges, &cov, view, gbuf, tb, &mut rgb, |v, w, c| *v += Vec3::from(c) * w, seq);
            stats.time("pass2", t.elapsed());
            count_pass2(stats, c, 12);
            // A channel the texture does not emit has nothing to occlude: V = 1 there (the
            // reference's convention), not 1 − H.
            let dark = texture_mean(lt).cmple(Vec3::ZERO);
            return Ok(rgb
                .to_row_major()
                .iter()
                .zip(ctx.receiver)
                .map(|(v, &r)| if r { Vec3::select(dark, Vec3::ONE, v.clamp(Vec3::ZERO, Vec3::ONE)) } else { Vec3::ONE })
                .collect());
        }
        let c = if self.vbuffer_bits == 8 {
            let mut pen = TiledBuffer::new(view.width, view.height, [0u8; 2]);
            let c = pass2::render(&wedges, &cov, view, gbuf, tb, &mut pen, |v, w, c| pass2::accumulate_8bit(v, w, c[0]), seq);
            resolve_8bit(&mut v, &pen);
            c
        } else {
            pass2::render(&wedges, &cov, view, gbuf, tb, &mut v, |v, w, c| *v += w * c[0], seq)
        };
        stats.time("pass2", t.elapsed());
        count_pass2(stats, c, vb);
        Ok(resolve::scalar_to_rgb(&v, ctx.receiver))
    }
}
