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
    /// A textured light uses a 32² quadrilinear coverage texture (its texels are the lights).
    Ssv,
    /// Soft shadow volumes with an `n`² × `n`² coverage texture looked up with `filter` (§3.3).
    SsvTex { n: u32, filter: crate::coverage::texture::Filter },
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
                    Ok(n) if (1..=1 << 20).contains(&n) => Ok(n),
                    _ => Err(format!("'{s}': sample count must be an integer in 1..=1048576")),
                },
            }
        };
        match name {
            "hard" if arg.is_none() => Ok(Method::Hard),
            "ssv" if arg.is_none() => Ok(Method::Ssv),
            "ssv-tex" => {
                let mut parts = arg.unwrap_or("").split(':');
                let n = match parts.next().filter(|t| !t.is_empty()) {
                    None => 32,
                    Some(t) => match t.parse::<u32>() {
                        Ok(n) if (2..=128).contains(&n) => n,
                        _ => return Err(format!("'{s}': texture size must be an integer in 2..=128")),
                    },
                };
                let filter = match parts.next() {
                    None => crate::coverage::texture::Filter::Quadrilinear,
                    Some(f) => f.parse()?,
                };
                if parts.next().is_some() {
                    return Err(format!("'{s}': expected ssv-tex[:N[:FILTER]]"));
                }
                Ok(Method::SsvTex { n, filter })
            }
            "rt" => Ok(Method::Rt { samples: samples(256)? }),
            "accum" => Ok(Method::Accum { samples: samples(256)? }),
            _ => Err(format!("unknown method '{s}': expected hard, ssv, ssv-tex[:N[:FILTER]], rt[:N] or accum[:N]")),
        }
    }
    pub fn label(&self) -> String {
        match self {
            Method::Hard => "hard".into(),
            Method::Ssv => "ssv".into(),
            Method::SsvTex { n, filter } => format!(
                "ssv-tex:{n}:{}",
                match filter {
                    crate::coverage::texture::Filter::Nearest => "nearest",
                    crate::coverage::texture::Filter::Bilinear => "bilinear",
                    crate::coverage::texture::Filter::Quadrilinear => "quad",
                }
            ),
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
        if bits == 8 && !matches!(method, Method::Ssv | Method::SsvTex { .. }) {
            return Err(format!("'{s}': the 8-bit V-buffer applies to ssv only"));
        }
        Ok(MethodSpec { method, vbuffer_bits: bits })
    }
    pub fn label(&self) -> String {
        if self.vbuffer_bits == 8 { format!("{}+8bit", self.method.label()) } else { self.method.label() }
    }
    pub fn options(&self, progress: bool) -> RenderOptions {
        RenderOptions { method: self.method.clone(), progress, vbuffer_bits: self.vbuffer_bits, ..RenderOptions::default() }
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
    /// Pass 2's exact rect coverage kernel: SIMD packets (default) or the scalar gold path.
    pub kernel: crate::pass2::Kernel,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions { method: Method::Ssv, sequential: false, progress: false, vbuffer_bits: 32, kernel: Default::default() }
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
    /// Lights whose shadow passes were left out (they emit away from every receiver in view).
    pub lights_skipped: usize,
    /// Memory of the coverage textures used (0 for exact coverage).
    pub coverage_texture_bytes: u64,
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
    p.buffers
        .push((format!("shading terms (ambient + {} x direct, RGB f32)", scene.lights.len()), px * 12 * (1 + scene.lights.len() as u64)));
    let volumes = matches!(opts.method, Method::Hard | Method::Ssv | Method::SsvTex { .. } | Method::Accum { .. });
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
    let bounds = scene.bounds();
    for (i, l) in scene.lights.iter().enumerate() {
        if casters.is_empty() {
            break;
        }
        if let LightShape::Rect { u, v } = &l.shape {
            let n = u.cross(*v).normalize();
            if !bounds.is_empty() && crate::pass1::plane_range(n, -n.dot(l.center), &bounds).1 <= 0.0 {
                p.left_out.push(format!("light {i}: all shadow passes (it emits away from all geometry)"));
                continue;
            }
        }
        let shape = match l.shape {
            LightShape::Rect { .. } => "rect",
            LightShape::Sphere { .. } => "sphere",
        };
        let textured = l.texture.is_some() || l.video.is_some();
        match &opts.method {
            Method::Hard | Method::Ssv | Method::SsvTex { .. } => {
                p.stages.push((format!("light {i}: silhouettes"), format!("{shape} light, from its centre")));
                p.stages.push((format!("light {i}: pass 1"), "hard shadow quads into the V-buffer (z-pass + eye count)".into()));
                let tex = match &opts.method {
                    Method::SsvTex { n, filter } => Some((*n as u64, format!("{filter:?}").to_lowercase())),
                    Method::Ssv if textured => Some((32, "quadrilinear".to_string())),
                    _ => None,
                };
                let channels = if textured && opts.method != Method::Hard { 3 } else { 1 };
                if opts.method == Method::Hard {
                    p.left_out.push(format!("light {i}: wedges and pass 2 (hard shadows only)"));
                } else {
                    p.stages.push((format!("light {i}: wedges"), format!("one per silhouette edge, {shape} light")));
                    match &tex {
                        Some((n, f)) => {
                            let what = if l.video.is_some() { "rebuilt when the video frame changes" } else { "built once" };
                            p.stages.push((
                                format!("light {i}: coverage texture"),
                                format!("{n}² subtextures of {n}², {channels} channel(s), {what}"),
                            ));
                            p.buffers.push((format!("light {i}: coverage texture {n}^4 x {channels} f32"), n.pow(4) * 4 * channels));
                            p.stages.push((format!("light {i}: pass 2"), format!("wedges, coverage texture, {f} filtering")));
                        }
                        None => {
                            p.stages.push((
                                format!("light {i}: pass 2"),
                                format!("wedges, exact {} coverage", if shape == "rect" { "clipping" } else { "disk" }),
                            ));
                            p.left_out.push(format!("light {i}: coverage texture (untextured light, exact coverage)"));
                        }
                    }
                }
                if opts.vbuffer_bits == 8 && opts.method != Method::Hard {
                    p.buffers.push((format!("light {i}: V-buffer (f32 umbra count) + 2 x 8-bit penumbra channels"), px * 6));
                } else {
                    p.buffers.push((
                        format!("light {i}: V-buffer (f32, {channels} channel{})", if channels > 1 { "s" } else { "" }),
                        px * 4 * channels,
                    ));
                }
                if channels == 1 {
                    p.left_out.push(format!("light {i}: RGB V-buffer (uncoloured light: colour applied in shading)"));
                }
            }
            Method::Rt { samples } => {
                p.stages.push((
                    format!("light {i}: ray-traced reference"),
                    format!("{samples} shadow rays per pixel, obvhs CWBVH over casters"),
                ));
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

fn resolve_8bit(v: &mut crate::raster::tiles::TiledBuffer<f32>, pen: &crate::raster::tiles::TiledBuffer<[u8; 2]>) {
    for (v, q) in v.data.iter_mut().zip(&pen.data) {
        *v += (q[0] as f32 - q[1] as f32) / crate::pass2::LEVELS_8BIT;
    }
}

/// Pass-2 counters and its §5.2 bandwidth: a depth read per tested pixel, a V-buffer read and
/// write (of `v_bytes`) per coverage evaluation.
fn count_pass2(stats: &mut Stats, c: crate::pass2::Pass2Counts, v_bytes: u64) {
    stats.pixels_pass2 += c.pixels_tested;
    stats.pixel_wedge_evaluations += c.evaluations;
    stats.shadow_bandwidth_bytes += c.pixels_tested * 4 + c.evaluations * 2 * v_bytes;
}

/// The texture a light shows at `frame_time` seconds: the video frame playing then, else the
/// still texture.
pub fn light_texture(light: &crate::scene::Light, frame_time: f64) -> Option<std::sync::Arc<crate::scene::LightTexture>> {
    match &light.video {
        Some(v) if !v.frames.is_empty() => {
            let i = ((frame_time * v.fps as f64).floor().max(0.0) as usize) % v.frames.len();
            Some(v.frames[i].clone())
        }
        _ => light.texture.clone(),
    }
}

/// Mean texel radiance of a light texture (what the light emits in total, per channel).
pub fn texture_mean(t: &crate::scene::LightTexture) -> Vec3 {
    t.texels.iter().copied().sum::<Vec3>() / t.texels.len().max(1) as f32
}

/// Coverage textures already built, keyed by (n, light half sizes, texture identity): a video
/// frame that repeats, or a still light over many frames, is not rebuilt.
#[derive(Default)]
pub struct TextureCache {
    entries: Vec<(usize, [u32; 2], usize, std::sync::Arc<crate::coverage::texture::CoverageTexture>)>,
    pub builds: usize,
}

fn coverage_texture(
    cache: &mut TextureCache,
    n: usize,
    frame: &crate::pass2::LightFrame,
    tex: Option<&crate::scene::LightTexture>,
) -> std::sync::Arc<crate::coverage::texture::CoverageTexture> {
    let key_tex = tex.map_or(0, |t| t as *const _ as usize);
    let hs = [frame.hu.to_bits(), frame.hv.to_bits()];
    if let Some(e) = cache.entries.iter().find(|e| e.0 == n && e.1 == hs && e.2 == key_tex) {
        return e.3.clone();
    }
    // Node sampling (samples on the light border and corners): clipped endpoints nearly always
    // lie on the border, where texel-centre samples would need clamping (helper measurements:
    // quadrilinear n = 32 max 1.5e-2 → 1e-7 for endpoints on the border).
    let t = std::sync::Arc::new(crate::coverage::texture::CoverageTexture::build_sampled(
        n,
        frame.hu,
        frame.hv,
        tex,
        crate::coverage::texture::Sampling::Nodes,
    ));
    cache.builds += 1;
    if cache.entries.len() >= 8 {
        cache.entries.remove(0);
    }
    cache.entries.push((n, hs, key_tex, t.clone()));
    t
}

/// Render `scene` with `opts`.
pub fn render(scene: &Scene, opts: &RenderOptions) -> Result<Frame> {
    render_frame(scene, opts, 0.0, &mut TextureCache::default())
}

/// Render frame `frame_time` (seconds) of an animated scene, reusing coverage textures from
/// `cache` across frames.
pub fn render_frame(scene: &Scene, opts: &RenderOptions, frame_time: f64, cache: &mut TextureCache) -> Result<Frame> {
    // The references read `light.texture`: give them this frame's video texture.
    let animated;
    let scene = if matches!(opts.method, Method::Rt { .. } | Method::Accum { .. }) && scene.lights.iter().any(|l| l.video.is_some()) {
        let mut s = scene.clone();
        for l in &mut s.lights {
            l.texture = light_texture(l, frame_time);
        }
        animated = s;
        &animated
    } else {
        scene
    };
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
    let emission: Vec<Vec3> =
        scene.lights.iter().map(|l| l.emission() * light_texture(l, frame_time).map_or(Vec3::ONE, |t| texture_mean(&t))).collect();
    let shade = shading::shade(scene, &view, &gbuf, &emission, seq);
    stats.time("shading", t.elapsed());

    let needs_volumes = matches!(opts.method, Method::Hard | Method::Ssv | Method::SsvTex { .. } | Method::Accum { .. });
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
    let bounds = raster::union_of(&tile_bounds);
    let pixels = (view.width * view.height) as u64;

    let mut vbuffers = Vec::with_capacity(scene.lights.len());
    for (li, light) in scene.lights.iter().enumerate() {
        let all_lit = || vec![Vec3::ONE; pixels as usize];
        if !has_casters || bounds.is_none() {
            vbuffers.push(all_lit());
            continue;
        }
        // A rect light that emits away from every receiver in view lights nothing: no passes.
        if let (LightShape::Rect { u, v }, Some(b)) = (&light.shape, &bounds) {
            let n = u.cross(*v).normalize();
            if crate::pass1::plane_range(n, -n.dot(light.center), b).1 <= 0.0 {
                stats.lights_skipped += 1;
                vbuffers.push(all_lit());
                continue;
            }
        }
        match &opts.method {
            Method::Hard | Method::Ssv | Method::SsvTex { .. } => {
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
                if opts.method == Method::Hard {
                    vbuffers.push(resolve::scalar_to_rgb(&v, &receiver));
                    continue;
                }
                let emitter = match &light.shape {
                    LightShape::Rect { u, v: lv } => pass2::Emitter::Rect(pass2::LightFrame::rect(light.center, *u, *lv)),
                    LightShape::Sphere { radius } => pass2::Emitter::Sphere { c: light.center, r: *radius },
                };
                let t = Instant::now();
                let wedges = pass2::build_wedges(&quads, &emitter);
                stats.wedges += wedges.len();
                stats.wedge_fallback_planes += wedges.iter().map(|w| w.missing as usize).sum::<usize>();
                stats.time("wedges", t.elapsed());
                let texture = light_texture(light, frame_time);
                let tex_mode = match (&opts.method, &texture) {
                    (Method::SsvTex { n, filter }, _) => Some((*n as usize, *filter)),
                    (_, Some(_)) => Some((32, crate::coverage::texture::Filter::Quadrilinear)),
                    _ => None,
                };
                let vb = if opts.vbuffer_bits == 8 { 2 } else { 4 };
                if let Some((n, filter)) = tex_mode {
                    let pass2::Emitter::Rect(frame) = emitter else {
                        return Err(crate::Error::invalid(format!(
                            "light {li}: coverage textures need a rect light (a sphere light uses exact coverage)"
                        )));
                    };
                    if texture.is_some() && opts.vbuffer_bits == 8 {
                        return Err(crate::Error::invalid(format!(
                            "light {li}: the 8-bit V-buffer holds one channel; textured lights need 32 bits"
                        )));
                    }
                    let t = Instant::now();
                    let tex = coverage_texture(cache, n, &frame, texture.as_deref());
                    stats.time("setup", t.elapsed());
                    stats.coverage_texture_bytes += tex.memory_bytes() as u64;
                    let cov = pass2::Textured { frame, tex: &tex, filter, light_tex: texture.as_deref() };
                    let t = Instant::now();
                    let (c, rgb) = if texture.is_some() {
                        let mut rgb = TiledBuffer { grid: v.grid, data: v.data.iter().map(|&x| Vec3::splat(x)).collect() };
                        let c = pass2::render(&wedges, &cov, &view, &gbuf, &tile_bounds, &mut rgb, |v, w, c| *v += Vec3::from(c) * w, seq);
                        (c, Some(rgb))
                    } else if opts.vbuffer_bits == 8 {
                        let mut pen = TiledBuffer::new(view.width, view.height, [0u8; 2]);
                        let c = pass2::render(
                            &wedges,
                            &cov,
                            &view,
                            &gbuf,
                            &tile_bounds,
                            &mut pen,
                            |v, w, c| pass2::accumulate_8bit(v, w, c[0]),
                            seq,
                        );
                        resolve_8bit(&mut v, &pen);
                        (c, None)
                    } else {
                        (pass2::render(&wedges, &cov, &view, &gbuf, &tile_bounds, &mut v, |v, w, c| *v += w * c[0], seq), None)
                    };
                    stats.time("pass2", t.elapsed());
                    count_pass2(&mut stats, c, if rgb.is_some() { 12 } else { vb });
                    if let Some(rgb) = rgb {
                        // A channel the texture does not emit has nothing to occlude: V = 1 there
                        // (the reference's convention), not 1 − H.
                        let dark = texture.as_deref().map_or(Vec3::ZERO, texture_mean).cmple(Vec3::ZERO);
                        vbuffers.push(
                            rgb.to_row_major()
                                .iter()
                                .zip(&receiver)
                                .map(|(v, &r)| if r { Vec3::select(dark, Vec3::ONE, v.clamp(Vec3::ZERO, Vec3::ONE)) } else { Vec3::ONE })
                                .collect(),
                        );
                        continue;
                    }
                } else {
                    let t = Instant::now();
                    let cov = pass2::Exact(emitter, opts.kernel);
                    let c = if opts.vbuffer_bits == 8 {
                        // §4.2: 6 bits of penumbra levels + 2 overflow bits per channel; additive
                        // and subtractive contributions in separate channels, subtracted at the end.
                        let mut pen = TiledBuffer::new(view.width, view.height, [0u8; 2]);
                        let c = pass2::render(&wedges, &cov, &view, &gbuf, &tile_bounds, &mut pen, pass2::accumulate_8bit, seq);
                        resolve_8bit(&mut v, &pen);
                        c
                    } else {
                        pass2::render(&wedges, &cov, &view, &gbuf, &tile_bounds, &mut v, |v, w, c| *v += w * c, seq)
                    };
                    stats.time("pass2", t.elapsed());
                    count_pass2(&mut stats, c, vb);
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
