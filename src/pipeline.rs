//! The top-level frame: takes a [`Scene`] and [`RenderOptions`], produces a [`Frame`]
//! (linear colour, resolved V-buffer per light, receiver mask, stats). It reads like the paper:
//! raster (depth) → shading → per light: silhouettes → pass 1 (hard shadow quads, §3.2.1) →
//! pass 2 (wedges, §3.2.2) → resolve (Figure 3).

use crate::error::Result;
use crate::scene::Scene;
use glam::Vec3;
use std::time::Duration;

/// Which visibility method fills the V-buffer.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// Hard shadow volumes from the light centre (pass 1 only).
    Hard,
    /// Soft shadow volumes with exact clipping coverage (the paper's software version).
    Ssv,
    /// Ray-traced reference: `samples` shadow rays per pixel (stratified on rects).
    Rt { samples: u32 },
    /// Average of `samples` hard shadow images from points on the light (§5.1).
    Accum { samples: u32 },
}

impl Method {
    /// Parses `hard`, `ssv`, `rt:N`, `accum:N`.
    pub fn parse(s: &str) -> std::result::Result<Method, String> {
        let (name, arg) = match s.split_once(':') {
            Some((a, b)) => (a, Some(b)),
            None => (s, None),
        };
        let samples = |default: u32| -> std::result::Result<u32, String> {
            match arg {
                None => Ok(default),
                Some(a) => match a.parse::<u32>() {
                    Ok(n) if n >= 1 && n <= 1 << 20 => Ok(n),
                    _ => Err(format!("'{s}': sample count must be an integer in 1..=1048576")),
                },
            }
        };
        match name {
            "hard" if arg.is_none() => Ok(Method::Hard),
            "ssv" if arg.is_none() => Ok(Method::Ssv),
            "rt" => Ok(Method::Rt { samples: samples(256)? }),
            "accum" => Ok(Method::Accum { samples: samples(256)? }),
            _ => Err(format!("unknown method '{s}': expected hard, ssv, rt[:N] or accum[:N]")),
        }
    }
    pub fn label(&self) -> String {
        match self {
            Method::Hard => "hard".into(),
            Method::Ssv => "ssv".into(),
            Method::Rt { samples } => format!("rt:{samples}"),
            Method::Accum { samples } => format!("accum:{samples}"),
        }
    }
}

/// A method together with its V-buffer precision, as the comparison report lists them:
/// `METHOD` or `METHOD+8bit` (e.g. `ssv+8bit`).
#[derive(Clone, Debug, PartialEq)]
pub struct MethodSpec {
    pub method: Method,
    pub vbuffer_bits: u8,
}

impl MethodSpec {
    pub fn parse(s: &str) -> std::result::Result<MethodSpec, String> {
        let s = s.trim();
        let (m, bits) = match s.strip_suffix("+8bit") {
            Some(m) => (m, 8),
            None => (s, 32),
        };
        let method = Method::parse(m)?;
        if bits == 8 && !matches!(method, Method::Ssv) {
            return Err(format!("'{s}': the 8-bit V-buffer applies to ssv only"));
        }
        Ok(MethodSpec { method, vbuffer_bits: bits })
    }
    pub fn label(&self) -> String {
        if self.vbuffer_bits == 8 { format!("{}+8bit", self.method.label()) } else { self.method.label() }
    }
    pub fn options(&self, progress: bool) -> RenderOptions {
        RenderOptions { method: self.method.clone(), sequential: false, progress, vbuffer_bits: self.vbuffer_bits }
    }
}

/// How to render.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    pub method: Method,
    /// `Some(1)`: the sequential gold path (no rayon). Otherwise rayon's current pool.
    pub sequential: bool,
    /// Show a progress bar on long work (reference renders).
    pub progress: bool,
    /// V-buffer precision of pass 2: 32 (f32) or 8 (§4.2: 6 bits of levels + 2 overflow bits).
    pub vbuffer_bits: u8,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions { method: Method::Ssv, sequential: false, progress: false, vbuffer_bits: 32 }
    }
}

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
    /// Bytes of depth and V-buffer read and written by the shadow passes (paper §5.2).
    pub shadow_bandwidth_bytes: u64,
    pub times: Vec<(String, Duration)>,
}

impl Stats {
    pub fn time(&mut self, name: &str, d: Duration) {
        self.times.push((name.to_string(), d));
    }
}

/// A rendered frame. All buffers are row-major, `width * height` long, pixel (0,0) top-left.
#[derive(Clone, Debug)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// Linear RGB colour.
    pub color: Vec<Vec3>,
    /// Resolved V-buffer per light (RGB; equal channels for an uncoloured light). 1.0 on
    /// background and unshadowed pixels.
    pub vbuffers: Vec<Vec<Vec3>>,
    /// True where a surface was hit (the pixels metrics are computed over).
    pub receiver: Vec<bool>,
    pub stats: Stats,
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

/// The plan `render` follows for `scene` and `opts` (cheap: no rendering).
pub fn plan(scene: &Scene, opts: &RenderOptions) -> Plan {
    use crate::raster::tiles::{TILE_PIXELS, TileGrid};
    use crate::scene::LightShape;
    let mut p = Plan::default();
    let (w, h) = (scene.camera.width, scene.camera.height);
    let px = (TileGrid::new(w, h).tile_count() * TILE_PIXELS) as u64;
    let casters: Vec<&crate::scene::Mesh> = scene.meshes.iter().filter(|m| m.material.casts_shadow).collect();
    p.stages.push(("depth".into(), format!("{} triangles, {}x{} in {}px tiles", scene.triangle_count(), w, h, crate::raster::tiles::TILE)));
    p.buffers.push(("G-buffer (depth f32 + mesh/triangle ids)".into(), px * 12));
    p.stages.push(("shading".into(), format!("diffuse + specular from {} light centre(s), ambient", scene.lights.len())));
    p.buffers.push((format!("shading terms (ambient + {} x direct, RGB f32)", scene.lights.len()), px * 12 * (1 + scene.lights.len() as u64)));
    let volumes = matches!(opts.method, Method::Hard | Method::Ssv | Method::Accum { .. });
    if casters.is_empty() {
        p.left_out.push("all shadow passes: no mesh casts a shadow (V = 1)".into());
    } else if volumes {
        let tris: usize = casters.iter().map(|m| m.topology.len()).sum();
        p.stages.push(("edge adjacency".into(), format!("{} caster meshes, {} triangles (welded topology)", casters.len(), tris)));
        p.buffers.push(("edge adjacency".into(), tris as u64 * 3 * 16));
    }
    if scene.lights.is_empty() {
        p.left_out.push("all shadow passes: no light".into());
    }
    let non_casters = scene.meshes.len() - casters.len();
    if non_casters > 0 {
        p.left_out.push(format!("{non_casters} receiver-only mesh(es): no adjacency, no silhouettes, not in any BVH"));
    }
    for (i, l) in scene.lights.iter().enumerate() {
        if casters.is_empty() {
            break;
        }
        let shape = match l.shape {
            LightShape::Rect { .. } => "rect",
            LightShape::Sphere { .. } => "sphere",
        };
        let textured = l.texture.is_some() || l.video.is_some();
        let channels = if textured && matches!(opts.method, Method::Rt { .. } | Method::Accum { .. }) { 3 } else { 1 };
        match &opts.method {
            Method::Hard | Method::Ssv => {
                p.stages.push((format!("light {i}: silhouettes"), format!("{shape} light, from its centre")));
                p.stages.push((format!("light {i}: pass 1"), "hard shadow quads into the V-buffer (z-pass + eye count)".into()));
                if opts.method == Method::Ssv {
                    p.stages.push((format!("light {i}: wedges"), format!("one per silhouette edge, {shape} light")));
                    p.stages.push((format!("light {i}: pass 2"), "wedges, exact clipping coverage".into()));
                } else {
                    p.left_out.push(format!("light {i}: wedges and pass 2 (hard shadows only)"));
                }
                p.buffers.push((format!("light {i}: V-buffer (f32, {channels} channel)"), px * 4 * channels));
                if !textured {
                    p.left_out.push(format!("light {i}: coverage texture (untextured light, exact coverage)"));
                }
            }
            Method::Rt { samples } => {
                p.stages.push((format!("light {i}: ray-traced reference"), format!("{samples} shadow rays per pixel, obvhs CWBVH over casters")));
                p.buffers.push((format!("light {i}: V-buffer (f32 RGB)"), px * 12));
            }
            Method::Accum { samples } => {
                p.stages.push((format!("light {i}: accumulated hard shadows"), format!("{samples} hard shadow volume passes")));
                p.buffers.push((format!("light {i}: V-buffer (f32 RGB) + 1 hard pass"), px * 16));
            }
        }
    }
    p.stages.push(("resolve".into(), "clamp V to [0,1], modulate direct light, add ambient".into()));
    p
}

/// Render `scene` with `opts`.
pub fn render(scene: &Scene, opts: &RenderOptions) -> Result<Frame> {
    use crate::raster::tiles::TiledBuffer;
    use crate::scene::LightShape;
    use crate::{pass1, pass2, raster, resolve, shading, silhouette};
    use std::time::Instant;

    scene.validate()?;
    if opts.vbuffer_bits != 32 && opts.vbuffer_bits != 8 {
        return Err(crate::Error::invalid(format!("vbuffer_bits = {}: must be 32 or 8", opts.vbuffer_bits)));
    }
    let seq = opts.sequential;
    let mut stats = Stats { triangles: scene.triangle_count(), ..Stats::default() };
    let view = raster::View::new(&scene.camera);

    // Raster: depth (the eye view every later stage reads).
    let t = Instant::now();
    let (gbuf, depth_px) = raster::rasterize(scene, &view, seq);
    stats.pixels_depth = depth_px;
    stats.time("depth", t.elapsed());
    let receiver = gbuf.receiver_mask();

    // Shading: diffuse + specular from each light's centre, ambient.
    let t = Instant::now();
    let shade = shading::shade(scene, &view, &gbuf, seq);
    stats.time("shading", t.elapsed());

    let needs_volumes = matches!(opts.method, Method::Hard | Method::Ssv | Method::Accum { .. });
    let has_casters = scene.meshes.iter().any(|m| m.material.casts_shadow);
    let adjacency = if needs_volumes && has_casters {
        let t = Instant::now();
        let a = silhouette::adjacency_for(scene);
        stats.time("adjacency", t.elapsed());
        a
    } else {
        Vec::new()
    };
    let tile_bounds = gbuf.tile_bounds(&view);
    let bounds = gbuf.receiver_bounds(&view);
    let pixels = (view.width * view.height) as u64;

    let mut vbuffers = Vec::with_capacity(scene.lights.len());
    for (li, light) in scene.lights.iter().enumerate() {
        let all_lit = || vec![Vec3::ONE; pixels as usize];
        if !has_casters || bounds.is_none() {
            vbuffers.push(all_lit());
            continue;
        }
        match &opts.method {
            Method::Hard | Method::Ssv => {
                let t = Instant::now();
                let sil = silhouette::find(scene, &adjacency, light.center, view.eye);
                stats.silhouette_edges += sil.edges.len();
                stats.eye_volume_count += sil.eye_count as i64;
                stats.time("silhouettes", t.elapsed());
                if sil.edges.is_empty() && sil.eye_count == 0 {
                    vbuffers.push(all_lit());
                    continue;
                }
                let quads: Vec<pass1::ShadowQuad> = sil.edges.iter().map(|e| pass1::ShadowQuad::new(e, light.center)).collect();
                let t = Instant::now();
                let mut v = TiledBuffer::new(view.width, view.height, 1.0 - sil.eye_count as f32);
                stats.pixels_pass1 += pass1::render(&quads, &view, &gbuf, &tile_bounds, &mut v, seq);
                stats.time("pass1", t.elapsed());
                // Depth read + V read/write per tested pixel (§5.2 style accounting).
                stats.shadow_bandwidth_bytes += stats.pixels_pass1 * 12;
                if opts.method == Method::Ssv {
                    let emitter = match &light.shape {
                        LightShape::Rect { u, v: lv } => pass2::Emitter::Rect(pass2::LightFrame::rect(light.center, *u, *lv)),
                        LightShape::Sphere { radius } => pass2::Emitter::Sphere { c: light.center, r: *radius },
                    };
                    let t = Instant::now();
                    let wedges = pass2::build_wedges(&quads, &emitter);
                    stats.wedges += wedges.len();
                    stats.wedge_fallback_planes += wedges.iter().map(|w| w.missing as usize).sum::<usize>();
                    stats.time("wedges", t.elapsed());
                    let t = Instant::now();
                    let c = if opts.vbuffer_bits == 8 {
                        // §4.2: 6 bits of penumbra levels + 2 overflow bits per channel; additive
                        // and subtractive contributions in separate channels, subtracted at the end.
                        let mut pen = TiledBuffer::new(view.width, view.height, [0u8; 2]);
                        let c = pass2::render(&wedges, &pass2::Exact(emitter), &view, &gbuf, &tile_bounds, &mut pen, pass2::accumulate_8bit, seq);
                        for (v, q) in v.data.iter_mut().zip(&pen.data) {
                            *v += (q[0] as f32 - q[1] as f32) / pass2::LEVELS_8BIT;
                        }
                        c
                    } else {
                        pass2::render(&wedges, &pass2::Exact(emitter), &view, &gbuf, &tile_bounds, &mut v, |v, w, c| *v += w * c, seq)
                    };
                    stats.pixels_pass2 += c.pixels_tested;
                    stats.pixel_wedge_evaluations += c.evaluations;
                    // Depth read per tested pixel, V read + write per evaluation (4 B, or 2 B in 8-bit mode).
                    let vb = if opts.vbuffer_bits == 8 { 2 } else { 4 };
                    stats.shadow_bandwidth_bytes += c.pixels_tested * 4 + c.evaluations * 2 * vb;
                    stats.time("pass2", t.elapsed());
                }
                vbuffers.push(resolve::scalar_to_rgb(&v, &receiver));
            }
            m @ (Method::Rt { .. } | Method::Accum { .. }) => {
                let v = crate::reference::visibility(scene, &view, &gbuf, li, m, opts.progress, seq, &mut stats);
                vbuffers.push(v);
            }
        }
    }
    let t = Instant::now();
    let color = resolve::resolve(&shade, &vbuffers);
    stats.time("resolve", t.elapsed());
    Ok(Frame { width: view.width, height: view.height, color, vbuffers, receiver, stats })
}
