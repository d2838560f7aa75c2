//! The shadow volume methods' front end, shared by the CPU and the GPU backends: takes a frame's
//! G-buffer and the casters' adjacency, produces per light what the two passes consume —
//! silhouettes from the light centre (§3.1) → hard shadow quads (pass 1, §3.2.1) → penumbra
//! wedges (§3.1) → the coverage source of pass 2 (§3.2.2: exact, or a 4D coverage texture,
//! §3.3, from one cache) — and the final resolve of the V-buffer (float or the §4.2 8-bit
//! mode). Also the enclosed-light rule, which every method built on shadow volumes follows
//! (these, the GPU executor, `ssv-dc` and `accum`).
//!
//! The backends differ only in who runs passes 1 and 2 ([`cpu`] here; `crate::gpu` on wgpu),
//! the model of vello_cpu's `dispatch/` (one stage interface, several executors behind it).
//! [`HardShadows`] stops after pass 1; [`SoftShadowVolumes`] runs both and keeps the coverage
//! textures it built (per light size and texture), so a prepared scene rebuilds one only when
//! the light's size or its video frame changes.

pub mod cpu;

use crate::coverage::texture::{CoverageTexture, Filter, Sampling};
use crate::coverage::{Emitter, LightFrame};
use crate::error::{Error, Result};
use crate::pass1::ShadowQuad;
use crate::pass2::{Kernel, Wedge};
use crate::raster::tiles::padded_pixels;
use crate::scene::{Light, LightTexture, Scene};
use crate::visibility::{FrameContext, Plan, Stats};
use crate::{pass2, silhouette};
use glam::Vec3;
use std::sync::{Arc, Mutex};
use std::time::Instant;

pub use cpu::{HardShadows, SoftShadowVolumes};

/// How pass 2 gets an edge's coverage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CoverageMode {
    /// Exact clipping (rect) or disk (sphere) coverage; a textured light uses a 32² quadrilinear
    /// coverage texture (its texels are the lights).
    Exact,
    /// An `n`² × `n`² coverage texture looked up with `filter` (§3.3).
    Texture { n: u32, filter: Filter },
}

/// What a shadow volume method is, whatever runs it: pass 1 only (`coverage: None`, hard
/// shadows) or both passes with a coverage mode, the V-buffer precision and pass 2's rect kernel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VolumeMethod {
    pub coverage: Option<CoverageMode>,
    /// V-buffer precision of pass 2: 32 (f32) or 8 (§4.2: 6 bits of levels + 2 overflow bits).
    pub vbuffer_bits: u8,
    pub kernel: Kernel,
}

impl VolumeMethod {
    pub fn hard() -> VolumeMethod {
        VolumeMethod { coverage: None, vbuffer_bits: 32, kernel: Kernel::default() }
    }
    pub fn soft(coverage: CoverageMode, vbuffer_bits: u8, kernel: Kernel) -> VolumeMethod {
        VolumeMethod { coverage: Some(coverage), vbuffer_bits, kernel }
    }
    pub fn is_soft(&self) -> bool {
        self.coverage.is_some()
    }
    /// The coverage texture size and filter pass 2 uses for a light (textured or not), if any.
    pub fn texture_mode(&self, textured: bool) -> Option<(u32, Filter)> {
        match self.coverage? {
            CoverageMode::Texture { n, filter } => Some((n, filter)),
            CoverageMode::Exact if textured => Some((32, Filter::Quadrilinear)),
            CoverageMode::Exact => None,
        }
    }
    /// What this method cannot do with light `li` (the error message), on either backend.
    pub fn unsupported(&self, light: &Light, li: usize) -> Option<String> {
        let textured = light.is_textured();
        self.texture_mode(textured)?;
        if light.is_sphere() {
            return Some(format!("light {li}: coverage textures need a rect light (a sphere light uses exact coverage)"));
        }
        if textured && self.vbuffer_bits == 8 {
            return Some(format!("light {li}: the 8-bit V-buffer holds one channel; textured lights need 32 bits"));
        }
        None
    }
    /// Bytes of one V-buffer value pass 2 reads and writes per coverage evaluation (§5.2).
    pub fn vbuffer_value_bytes(&self, channels: usize) -> u64 {
        if channels == 3 {
            12
        } else if self.vbuffer_bits == 8 {
            2
        } else {
            4
        }
    }
}

/// Where pass 2 gets its coverage for one light.
pub enum CoverageSource {
    /// Exact clipping (rect, with the method's kernel) or disk (sphere) coverage.
    Exact,
    /// A coverage texture (one channel, or three for a textured light) and its filter.
    Texture { frame: LightFrame, table: Arc<CoverageTexture>, filter: Filter },
}

/// One light's shadow volumes, ready for passes 1 and 2 on either backend.
pub struct LightVolumes {
    /// Shadow volumes containing the eye: pass 1 starts from `1 − eye_count`.
    pub eye_count: i32,
    pub quads: Vec<ShadowQuad>,
    pub emitter: Emitter,
    /// One per quad for the soft methods; empty for hard shadows.
    pub wedges: Vec<Wedge>,
    /// `None` for hard shadows.
    pub coverage: Option<CoverageSource>,
    /// The light's texture this frame (`None`: untextured; the V-buffer is then one channel).
    pub light_texture: Option<Arc<LightTexture>>,
    /// Channels the light's texture does not emit (V = 1 there).
    pub dark: glam::BVec3,
}

impl LightVolumes {
    /// V-buffer channels pass 2 writes: 3 for a textured light, else 1.
    pub fn channels(&self) -> usize {
        if self.light_texture.is_some() { 3 } else { 1 }
    }
}

/// The front end: the method and the one coverage texture cache both backends read.
pub struct FrontEnd {
    pub method: VolumeMethod,
    textures: Mutex<TextureCache>,
}

impl FrontEnd {
    pub fn new(method: VolumeMethod) -> FrontEnd {
        FrontEnd { method, textures: Mutex::new(TextureCache::default()) }
    }

    /// Light `li`'s shadow volumes for this frame; `None` when its silhouette is empty and the
    /// eye is in no volume (all lit). `max_texture_bytes`: the largest coverage texture the
    /// executor can hold (the GPU's binding limit; `u64::MAX` on the CPU).
    pub fn prepare(&self, ctx: &FrameContext, li: usize, stats: &mut Stats, max_texture_bytes: u64) -> Result<Option<LightVolumes>> {
        let light = &ctx.scene.lights[li];
        if let Some(e) = self.method.unsupported(light, li) {
            return Err(Error::invalid(e));
        }
        let Some((eye_count, quads)) = silhouette_quads(ctx, li, stats) else { return Ok(None) };
        let emitter = Emitter::of(light);
        let light_texture = light.texture.clone();
        let dark = light.dark_channels();
        if !self.method.is_soft() {
            return Ok(Some(LightVolumes { eye_count, quads, emitter, wedges: Vec::new(), coverage: None, light_texture, dark }));
        }
        let t = Instant::now();
        let wedges = pass2::build_wedges(&quads, &emitter);
        stats.wedges += wedges.len();
        stats.wedge_fallback_planes += wedges.iter().map(|w| w.missing as usize).sum::<usize>();
        stats.time("wedges", t.elapsed());
        let coverage = match (self.method.texture_mode(light_texture.is_some()), &emitter) {
            (None, _) => CoverageSource::Exact,
            (Some((n, filter)), Emitter::Rect(frame)) => {
                let channels = if light_texture.is_some() { 3 } else { 1 };
                let bytes = (n as u64).pow(4) * channels * 4;
                if bytes > max_texture_bytes {
                    return Err(Error::invalid(format!(
                        "--backend gpu: a {n}^4 x {channels} coverage texture is {:.0} MB, more than the adapter binds ({:.0} MB); use a smaller N",
                        bytes as f64 / 1e6,
                        max_texture_bytes as f64 / 1e6
                    )));
                }
                let t = Instant::now();
                let (table, built) = self.textures.lock().map_err(|_| Error::invalid("coverage texture cache poisoned"))?.get(
                    n as usize,
                    frame,
                    light_texture.as_ref(),
                );
                if built {
                    stats.time("setup", t.elapsed());
                }
                stats.coverage_texture_bytes += table.memory_bytes() as u64;
                CoverageSource::Texture { frame: *frame, table, filter }
            }
            (Some(_), Emitter::Sphere { .. }) => unreachable!("unsupported() rejects coverage textures for sphere lights"),
        };
        Ok(Some(LightVolumes { eye_count, quads, emitter, wedges, coverage: Some(coverage), light_texture, dark }))
    }

    /// Light `i`'s stages, buffers and left-out parts; `on` names where the passes run (""
    /// for the CPU, " (GPU)" on the GPU backend).
    pub fn plan_light(&self, scene: &Scene, i: usize, p: &mut Plan, on: &str) {
        let l = &scene.lights[i];
        if let Some(e) = self.method.unsupported(l, i) {
            p.left_out.push(format!("light {i}: {e}"));
            return;
        }
        let shape = l.shape_name();
        let textured = l.is_textured();
        let channels = if textured && self.method.is_soft() { 3 } else { 1 };
        plan_volumes(p, scene, i);
        let px = padded_pixels(scene.camera.width, scene.camera.height);
        if !self.method.is_soft() {
            p.buffers.push((format!("light {i}: V-buffer (f32, 1 channel)"), px * 4));
            p.left_out.push(format!("light {i}: RGB V-buffer (uncoloured light: colour applied in shading)"));
            p.left_out.push(format!("light {i}: wedges and pass 2 (hard shadows only)"));
            return;
        }
        p.stages.push((format!("light {i}: wedges"), format!("one per silhouette edge, {shape} light")));
        match self.method.texture_mode(textured) {
            Some((n, f)) => {
                let n = n as u64;
                let what = if l.video.is_some() { "rebuilt when the video frame changes" } else { "built once" };
                p.stages.push((format!("light {i}: coverage texture"), format!("{n}² subtextures of {n}², {channels} channel(s), {what}")));
                p.buffers.push((format!("light {i}: coverage texture {n}^4 x {channels} f32"), n.pow(4) * 4 * channels));
                p.stages.push((
                    format!("light {i}: pass 2{on}"),
                    format!("wedges, coverage texture, {} filtering", format!("{f:?}").to_lowercase()),
                ));
            }
            None => {
                p.stages.push((
                    format!("light {i}: pass 2{on}"),
                    format!("wedges, exact {} coverage", if shape == "rect" { "clipping" } else { "disk" }),
                ));
                p.left_out.push(format!("light {i}: coverage texture (untextured light, exact coverage)"));
            }
        }
        if self.method.vbuffer_bits == 8 {
            p.buffers.push((format!("light {i}: V-buffer (f32 umbra count) + 2 x 8-bit penumbra channels"), px * 6));
        } else {
            p.buffers
                .push((format!("light {i}: V-buffer (f32, {channels} channel{})", if channels > 1 { "s" } else { "" }), px * 4 * channels));
        }
        if channels == 1 {
            p.left_out.push(format!("light {i}: RGB V-buffer (uncoloured light: colour applied in shading)"));
        }
    }
}

/// Silhouettes of light `li` from its centre and their hard shadow quads, with the eye count;
/// `None` when the silhouette is empty and the eye is in no volume (all lit).
pub fn silhouette_quads(ctx: &FrameContext, li: usize, stats: &mut Stats) -> Option<(i32, Vec<ShadowQuad>)> {
    let light = &ctx.scene.lights[li];
    let t = Instant::now();
    let sil = silhouette::find(ctx.scene, ctx.adjacency, light.center, ctx.view.eye);
    stats.silhouette_edges += sil.edges.len();
    stats.eye_volume_count += sil.eye_count as i64;
    stats.time("silhouettes", t.elapsed());
    if sil.edges.is_empty() && sil.eye_count == 0 {
        return None;
    }
    let quads = sil.edges.iter().map(|e| ShadowQuad::new(e, light.center)).collect();
    Some((sil.eye_count, quads))
}

/// The enclosed-light rule of the shadow volume methods: a light whose centre is enclosed by a
/// closed caster lights nothing outside it. The methods see no silhouette from inside (every
/// triangle faces away), so they are told: with the eye outside that mesh every visible
/// receiver is outside it (or on its outer surface), V = 0 in the channels the light emits.
/// With the eye inside too, the methods run as usual (the enclosing mesh casts nothing on its
/// own inside): `None`.
pub fn enclosed_light(ctx: &FrameContext, li: usize, stats: &mut Stats) -> Option<Vec<Vec3>> {
    let light = &ctx.scene.lights[li];
    let m = silhouette::enclosing_caster(ctx.scene, light.center)?;
    if silhouette::winding_number(&ctx.scene.meshes[m], ctx.view.eye).abs() > 0.5 {
        return None;
    }
    let dark = Vec3::select(light.dark_channels(), Vec3::ONE, Vec3::ZERO);
    stats.enclosed_lights += 1;
    Some(ctx.receiver.iter().map(|&r| if r { dark } else { Vec3::ONE }).collect())
}

/// Coverage textures already built, keyed by (n, light half sizes, texture identity): a video
/// frame that repeats, or a still light over many frames, is not rebuilt. The entry holds its
/// light texture, so the identity (`Arc::ptr_eq`) cannot be reused by another texture.
#[derive(Default)]
struct TextureCache {
    entries: Vec<(usize, [u32; 2], Option<Arc<LightTexture>>, Arc<CoverageTexture>)>,
}

impl TextureCache {
    fn get(&mut self, n: usize, frame: &LightFrame, tex: Option<&Arc<LightTexture>>) -> (Arc<CoverageTexture>, bool) {
        let hs = [frame.hu.to_bits(), frame.hv.to_bits()];
        let same = |e: &Option<Arc<LightTexture>>| match (e, tex) {
            (Some(a), Some(b)) => Arc::ptr_eq(a, b),
            (None, None) => true,
            _ => false,
        };
        if let Some(e) = self.entries.iter().find(|e| e.0 == n && e.1 == hs && same(&e.2)) {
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
        if self.entries.len() >= 8 {
            self.entries.remove(0);
        }
        self.entries.push((n, hs, tex.cloned(), t.clone()));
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

/// The silhouette and pass-1 stages of light `i` in a plan (every shadow volume method).
pub fn plan_volumes(p: &mut Plan, scene: &Scene, i: usize) {
    let shape = scene.lights[i].shape_name();
    p.stages.push((format!("light {i}: silhouettes"), format!("{shape} light, from its centre")));
    p.stages.push((format!("light {i}: pass 1"), "hard shadow quads into the V-buffer (z-pass + eye count)".into()));
}

/// Pass-2 counters and its §5.2 bandwidth: a depth read per tested pixel, a V-buffer read and
/// write (of `v_bytes`) per coverage evaluation.
pub fn count_pass2(stats: &mut Stats, pixels_tested: u64, evaluations: u64, v_bytes: u64) {
    stats.pixels_pass2 += pixels_tested;
    stats.pixel_wedge_evaluations += evaluations;
    stats.shadow_bandwidth_bytes += pixels_tested * 4 + evaluations * 2 * v_bytes;
}
