//! GPU shadow passes: takes a frame's [`FrameContext`] (G-buffer, tile bounds, adjacency) and a
//! light, produces the light's V-buffer like [`crate::volumes`] does — silhouettes, shadow quads,
//! wedges and their tile bins on the CPU, then pass 1 (`shaders/pass1.wgsl`) and pass 2
//! (`shaders/pass2.wgsl`) as compute shaders over the receiver points, read back and clamped.

use super::{Gpu, context, csr};
use crate::coverage::texture::{CoverageTexture, Filter, Sampling};
use crate::error::{Error, Result};
use crate::pass2::{Emitter, LightFrame};
use crate::pipeline::Method;
use crate::raster::receiver_point;
use crate::raster::tiles::{TILE, TILE_PIXELS, TiledBuffer};
use crate::scene::{LightShape, LightTexture, Scene};
use crate::visibility::{FrameContext, Plan, Stats, Visibility, light_texture, texture_mean};
use crate::{pass1, pass2, resolve, silhouette};
use glam::Vec3;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The shadow volume methods on the GPU: `hard` (pass 1), `ssv` (both passes, exact coverage;
/// a textured light through a 32² quadrilinear coverage texture, as on the CPU) and
/// `ssv-tex:N:FILTER`, with a 32-bit or an 8-bit (§4.2) V-buffer.
pub struct GpuShadows {
    pub method: Method,
    pub vbuffer_bits: u8,
    /// Pass 2's rect kernel: the packet kernel's Green's-theorem form (default) or the scalar
    /// polygon clipping, each the CPU kernel of that name.
    pub kernel: crate::pass2::Kernel,
    /// Coverage textures built and uploaded: (n, light half sizes, light texture identity).
    textures: Mutex<Vec<TextureEntry>>,
}

type TextureEntry = ((usize, [u32; 2], usize), Arc<CoverageTexture>, Arc<wgpu::Buffer>);

/// GPU time of each shadow pass of one light (timestamp queries; `None` where the adapter has
/// none), and the CPU time of what stays on the CPU.
#[derive(Clone, Copy, Debug, Default)]
pub struct PassTimes {
    pub silhouettes: Duration,
    /// Quad setup, wedge construction, binning and upload.
    pub setup: Duration,
    pub pass1: Option<Duration>,
    pub pass2: Option<Duration>,
    /// Submission to read-back, wall clock (both passes, transfers included).
    pub gpu_wall: Duration,
}

#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct QuadG {
    n_delta: [f32; 4],
    lc_eye: [f32; 4],
    ea: [f32; 4],
    eb: [f32; 4],
    ec: [f32; 4],
    ties: [u32; 4],
    rect: [u32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct WedgeG {
    planes: [[f32; 4]; 7],
    n_mult: [f32; 4],
    lc: [f32; 4],
    e0l: [f32; 4],
    e1l: [f32; 4],
    e0: [f32; 4],
    e1: [f32; 4],
    pe0: [f32; 4],
    pe1: [f32; 4],
    rect: [u32; 4],
}

/// A receiver point next to the light centre's line of a textured light, whose exact coverage
/// the CPU adds (`shaders/pass2.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct FallbackG {
    idx: u32,
    order: u32,
    pad: [u32; 2],
    ab: [f32; 4],
    weight: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct Params1 {
    width: u32,
    height: u32,
    tiles_x: u32,
    pad: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct Params2 {
    width: u32,
    height: u32,
    tiles_x: u32,
    kind: u32,
    bits8: u32,
    tex_n: u32,
    channels: u32,
    tex_filter: u32,
    sampling: u32,
    max_fallbacks: u32,
    pad: [u32; 6],
    lc: [f32; 4],
    u_hat: [f32; 4],
    v_hat: [f32; 4],
    n: [f32; 4],
    size: [f32; 4],
}

fn v4(v: Vec3, w: f32) -> [f32; 4] {
    [v.x, v.y, v.z, w]
}

impl GpuShadows {
    pub fn new(method: Method, vbuffer_bits: u8) -> GpuShadows {
        GpuShadows { method, vbuffer_bits, kernel: Default::default(), textures: Mutex::new(Vec::new()) }
    }

    /// The same with pass 2's rect kernel `kernel`.
    pub fn with_kernel(self, kernel: crate::pass2::Kernel) -> GpuShadows {
        GpuShadows { kernel, ..self }
    }

    /// The coverage texture size and filter for a light, if any (as [`crate::volumes`]).
    fn texture_mode(&self, textured: bool) -> Option<(u32, Filter)> {
        match self.method {
            Method::SsvTex { n, filter } => Some((n, filter)),
            Method::Ssv if textured => Some((32, Filter::Quadrilinear)),
            _ => None,
        }
    }

    /// The coverage texture of `frame` (and light texture `tex`) with its GPU copy, built and
    /// uploaded on first use.
    fn texture(
        &self,
        gpu: &Gpu,
        n: usize,
        frame: &LightFrame,
        tex: Option<&Arc<LightTexture>>,
        stats: &mut Stats,
    ) -> Result<(Arc<CoverageTexture>, Arc<wgpu::Buffer>)> {
        let key = (n, [frame.hu.to_bits(), frame.hv.to_bits()], tex.map_or(0, |t| Arc::as_ptr(t) as usize));
        let mut cache = self.textures.lock().map_err(|_| Error::invalid("GPU coverage texture cache poisoned"))?;
        if let Some(e) = cache.iter().find(|e| e.0 == key) {
            return Ok((e.1.clone(), e.2.clone()));
        }
        let channels = if tex.is_some() { 3 } else { 1 };
        let bytes = (n as u64).pow(4) * channels * 4;
        let limit = gpu.device.limits().max_storage_buffer_binding_size;
        if bytes > limit {
            return Err(Error::invalid(format!(
                "--backend gpu: a {n}^4 x {channels} coverage texture is {:.0} MB, more than the adapter binds ({:.0} MB); use a smaller N",
                bytes as f64 / 1e6,
                limit as f64 / 1e6
            )));
        }
        let t = Instant::now();
        let ct = Arc::new(CoverageTexture::build_sampled(n, frame.hu, frame.hv, tex.map(|t| &**t), Sampling::Nodes));
        let buf = Arc::new(gpu.storage("coverage texture", bytemuck::cast_slice(ct.data())));
        stats.time("setup", t.elapsed());
        if cache.len() >= 4 {
            cache.remove(0);
        }
        cache.push((key, ct.clone(), buf.clone()));
        Ok((ct, buf))
    }

    /// What the GPU path does not cover for light `li` of `scene` (an error message), if any.
    pub fn unsupported(&self, scene: &Scene, li: usize, frame_time: f64) -> Option<String> {
        let soft = match self.method {
            Method::Hard => false,
            Method::Ssv | Method::SsvTex { .. } => true,
            ref m => {
                return Some(format!(
                    "--backend gpu covers the methods hard, ssv and ssv-tex; {} runs on the CPU backend only (--backend cpu)",
                    m.label()
                ));
            }
        };
        let l = &scene.lights[li];
        let textured = light_texture(l, frame_time).is_some() || l.video.is_some();
        if soft && self.texture_mode(textured).is_some() {
            if matches!(l.shape, LightShape::Sphere { .. }) {
                return Some(format!("light {li}: coverage textures need a rect light (a sphere light uses exact coverage)"));
            }
            if textured && self.vbuffer_bits == 8 {
                return Some(format!("light {li}: the 8-bit V-buffer holds one channel; textured lights need 32 bits"));
            }
        }
        None
    }

    /// Light `li`'s V-buffer (row-major, clamped, 1 off receivers) and the time per pass.
    pub fn run(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<(Vec<Vec3>, PassTimes)> {
        if let Some(e) = self.unsupported(ctx.scene, li, ctx.frame_time) {
            return Err(Error::invalid(e));
        }
        let gpu = context()?;
        let mut times = PassTimes::default();
        let light = &ctx.scene.lights[li];
        let view = ctx.view;
        let t = Instant::now();
        let sil = silhouette::find(ctx.scene, ctx.adjacency, light.center, view.eye);
        stats.silhouette_edges += sil.edges.len();
        stats.eye_volume_count += sil.eye_count as i64;
        times.silhouettes = t.elapsed();
        stats.time("silhouettes", times.silhouettes);
        if sil.edges.is_empty() && sil.eye_count == 0 {
            return Ok((vec![Vec3::ONE; ctx.receiver.len()], times));
        }
        let t = Instant::now();
        let grid = crate::raster::tiles::TileGrid::new(view.width, view.height);
        let quads: Vec<pass1::ShadowQuad> = sil.edges.iter().map(|e| pass1::ShadowQuad::new(e, light.center)).collect();
        let (setups, qbins) = pass1::bin(&quads, view, ctx.tile_bounds, &grid)
            .unwrap_or_else(|| (vec![None; quads.len()], crate::raster::tiles::Bins { lists: vec![Vec::new(); grid.tile_count()] }));
        let qg: Vec<QuadG> = quads
            .iter()
            .zip(&setups)
            .map(|(q, s)| match s {
                None => QuadG::default(),
                Some(s) => QuadG {
                    n_delta: v4(q.n, s.delta),
                    lc_eye: v4(q.anchor(), if s.eye_positive { 1.0 } else { 0.0 }),
                    ea: s.edges.map(|e| e.a),
                    eb: s.edges.map(|e| e.b),
                    ec: s.edges.map(|e| e.c),
                    ties: std::array::from_fn(|k| s.tie_pos[k] as u32 | (s.tie_neg[k] as u32) << 1),
                    rect: [s.rect.x0, s.rect.y0, s.rect.x1, s.rect.y1],
                },
            })
            .collect();
        // Receiver points, tile-major, exactly as the CPU passes compute them.
        let mut points = vec![[0.0f32; 4]; grid.tile_count() * TILE_PIXELS];
        for ti in 0..grid.tile_count() {
            let c = grid.coord(ti);
            let g = ctx.gbuf.pixels.tile(ti);
            for y in c.y0..c.y1 {
                for x in c.x0..c.x1 {
                    let gp = g[c.local(x, y)];
                    if gp.is_hit() {
                        points[ti * TILE_PIXELS + c.local(x, y)] = v4(receiver_point(view, x, y, gp.t), 1.0);
                    }
                }
            }
        }
        let soft = self.method != Method::Hard;
        let emitter = match &light.shape {
            LightShape::Rect { u, v } => Emitter::Rect(LightFrame::rect(light.center, *u, *v)),
            LightShape::Sphere { radius } => Emitter::Sphere { c: light.center, r: *radius },
        };
        let mut wedge_data = None;
        if soft {
            let tw = Instant::now();
            let wedges = pass2::build_wedges(&quads, &emitter);
            stats.wedges += wedges.len();
            stats.wedge_fallback_planes += wedges.iter().map(|w| w.missing as usize).sum::<usize>();
            stats.time("wedges", tw.elapsed());
            let (rects, wbins) = pass2::bin(&wedges, view, ctx.tile_bounds, &grid, ctx.sequential)
                .unwrap_or_else(|| (vec![None; wedges.len()], crate::raster::tiles::Bins { lists: vec![Vec::new(); grid.tile_count()] }));
            let wg: Vec<WedgeG> = wedges
                .iter()
                .zip(&rects)
                .map(|(w, r)| match r {
                    None => WedgeG::default(),
                    Some(r) => {
                        let pe = crate::coverage::packet::PacketEdge::new(w.e0l, w.e1l);
                        WedgeG {
                            planes: w.planes.map(|p| p.to_array()),
                            n_mult: v4(w.quad.n, w.quad.mult as f32),
                            lc: v4(w.quad.anchor(), 0.0),
                            e0l: [w.e0l[0], w.e0l[1], w.e0l[2], 0.0],
                            e1l: [w.e1l[0], w.e1l[1], w.e1l[2], 0.0],
                            e0: v4(w.quad.e0, 0.0),
                            e1: v4(w.quad.e1, 0.0),
                            pe0: pe.map_or([0.0; 4], |e| [e.e0[0], e.e0[1], e.e0[2], 1.0]),
                            pe1: pe.map_or([0.0; 4], |e| [e.e1[0], e.e1[1], e.e1[2], 0.0]),
                            rect: [r.x0, r.y0, r.x1, r.y1],
                        }
                    }
                })
                .collect();
            wedge_data = Some((wg, wbins));
        }
        let mut p2 = Params2 {
            width: view.width,
            height: view.height,
            tiles_x: grid.tiles_x,
            bits8: (self.vbuffer_bits == 8) as u32,
            channels: 1,
            tex_n: 1,
            ..Default::default()
        };
        match emitter {
            Emitter::Rect(f) => {
                p2.kind = if self.kernel == crate::pass2::Kernel::Packet { 3 } else { 0 };
                (p2.lc, p2.u_hat, p2.v_hat, p2.n) = (v4(f.lc, 0.0), v4(f.u_hat, 0.0), v4(f.v_hat, 0.0), v4(f.n, 0.0));
                p2.size = [f.hu, f.hv, 0.0, f32::INFINITY];
            }
            Emitter::Sphere { c, r } => {
                // The per-point frame is built in the shader; this one only feeds `pl`, unused.
                p2.kind = 1;
                (p2.lc, p2.u_hat, p2.v_hat, p2.n) = (v4(c, 0.0), [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]);
                p2.size = [0.0, 0.0, r, f32::INFINITY];
            }
        }
        // The coverage texture, if this light's pass 2 uses one.
        let lt = light_texture(light, ctx.frame_time);
        let mut table = None;
        if let (true, Some((n, filter)), Emitter::Rect(frame)) = (soft, self.texture_mode(lt.is_some()), &emitter) {
            let (ct, buf) = self.texture(gpu, n as usize, frame, lt.as_ref(), stats)?;
            stats.coverage_texture_bytes += ct.memory_bytes() as u64;
            p2.kind = 2;
            p2.tex_n = n;
            p2.channels = ct.channels() as u32;
            p2.tex_filter = match filter {
                Filter::Nearest => 0,
                Filter::Bilinear => 1,
                Filter::Quadrilinear => 2,
            };
            p2.sampling = match ct.sampling() {
                Sampling::Centres => 0,
                Sampling::Nodes => 1,
            };
            table = Some((ct, buf));
        }
        let start = vec![1.0 - sil.eye_count as f32; grid.tile_count() * TILE_PIXELS];
        let p1 = Params1 { width: view.width, height: view.height, tiles_x: grid.tiles_x, pad: 0 };
        let mut capacity = 1u32 << 14;
        let (v, counts, gpu_times, fallbacks) = loop {
            p2.max_fallbacks = capacity;
            let pass2_in =
                wedge_data.as_ref().map(|(w, b)| Pass2In { params: &p2, wedges: &w[..], bins: b, table: table.as_ref().map(|t| &*t.1) });
            let r = dispatch(gpu, &p1, &points, &start, &qg, &qbins, pass2_in, &mut times, t)?;
            if r.1[1] <= capacity {
                break r;
            }
            capacity = r.1[1]; // more fallbacks than room: once more with room for all
        };
        stats.pixels_pass1 += counts[0] as u64;
        stats.shadow_bandwidth_bytes += counts[0] as u64 * 12;
        stats.time("setup+upload", times.setup);
        times.pass1 = gpu_times[0];
        times.pass2 = gpu_times[1];
        if let Some(d) = gpu_times[0] {
            stats.time("pass1", d);
        }
        stats.time("shadow passes (submit to read-back)", times.gpu_wall);
        if soft {
            stats.pixels_pass2 += counts[2] as u64;
            stats.pixel_wedge_evaluations += counts[3] as u64;
            let vb = if p2.channels == 3 {
                12
            } else if self.vbuffer_bits == 8 {
                2
            } else {
                4
            };
            stats.shadow_bandwidth_bytes += counts[2] as u64 * 4 + counts[3] as u64 * 2 * vb;
            if let Some(d) = gpu_times[1] {
                stats.time("pass2", d);
            }
        }
        if p2.channels == 3 {
            // Textured light: RGB V-buffer, plus the exact coverage of the fallback points (in
            // pixel, then wedge-list order: deterministic).
            let ct = &table.as_ref().expect("a textured pass 2 has a table").0;
            let mut rgb = TiledBuffer { grid, data: v.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect() };
            let mut fb = fallbacks;
            fb.sort_by_key(|f| (f.idx, f.order));
            for f in &fb {
                let c = ct.exact([f.ab[0], f.ab[1]], [f.ab[2], f.ab[3]]);
                rgb.data[f.idx as usize] += Vec3::from(c) * f.weight[0];
            }
            let lt = lt.expect("a 3-channel table comes from a light texture");
            let dark = texture_mean(&lt).cmple(Vec3::ZERO);
            let out = rgb
                .to_row_major()
                .iter()
                .zip(ctx.receiver)
                .map(|(v, &r)| if r { Vec3::select(dark, Vec3::ONE, v.clamp(Vec3::ZERO, Vec3::ONE)) } else { Vec3::ONE })
                .collect();
            return Ok((out, times));
        }
        let vb = TiledBuffer { grid, data: v };
        Ok((resolve::scalar_to_rgb(&vb, ctx.receiver), times))
    }
}

/// What pass 2 reads besides the receiver points and pass 1's V-buffer.
struct Pass2In<'a> {
    params: &'a Params2,
    wedges: &'a [WedgeG],
    bins: &'a crate::raster::tiles::Bins,
    /// The coverage texture (`None`: exact coverage).
    table: Option<&'a wgpu::Buffer>,
}

/// Uploads, runs pass 1 (and pass 2 when `soft` is given), reads the V-buffer and the counters
/// back. Returns V (tile-major; `channels` floats per pixel after pass 2), [pass-1 tested,
/// fallbacks, pass-2 tested, evaluations], the GPU times of the passes and the fallback
/// records (at most `max_fallbacks`).
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn dispatch(
    gpu: &Gpu,
    p1: &Params1,
    points: &[[f32; 4]],
    start: &[f32],
    quads: &[QuadG],
    qbins: &crate::raster::tiles::Bins,
    soft: Option<Pass2In>,
    times: &mut PassTimes,
    setup_start: Instant,
) -> Result<(Vec<f32>, [u32; 4], [Option<Duration>; 2], Vec<FallbackG>)> {
    let dev = &gpu.device;
    let pts = gpu.storage("points", bytemuck::cast_slice(points));
    let vbuf = gpu.storage("vbuffer", bytemuck::cast_slice(start));
    let groups = (p1.tiles_x, (points.len() / TILE_PIXELS) as u32 / p1.tiles_x.max(1));
    let counters: Vec<wgpu::Buffer> = (0..2).map(|_| gpu.storage("counters", &[0u8; 16])).collect();
    fn e(binding: u32, b: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
        wgpu::BindGroupEntry { binding, resource: b.as_entire_binding() }
    }
    let bind = |pipe: &wgpu::ComputePipeline,
                u: &wgpu::Buffer,
                prims: &wgpu::Buffer,
                off: &wgpu::Buffer,
                items: &wgpu::Buffer,
                cnt: &wgpu::Buffer,
                extra: &[wgpu::BindGroupEntry]| {
        let mut entries = vec![e(0, u), e(1, &pts), e(2, prims), e(3, off), e(4, items), e(5, &vbuf), e(6, cnt)];
        entries.extend_from_slice(extra);
        dev.create_bind_group(&wgpu::BindGroupDescriptor { label: None, layout: &pipe.get_bind_group_layout(0), entries: &entries })
    };
    let (qo, qi) = csr(qbins);
    let u1 = gpu.uniform("pass1 params", bytemuck::bytes_of(p1));
    let (qb, qob, qib) = (
        gpu.storage("quads", bytemuck::cast_slice(quads)),
        gpu.storage("offsets", bytemuck::cast_slice(&qo)),
        gpu.storage("items", bytemuck::cast_slice(&qi)),
    );
    let bg1 = bind(&gpu.pass1, &u1, &qb, &qob, &qib, &counters[0], &[]);
    let channels = soft.as_ref().map_or(1, |s| s.params.channels as usize);
    let vout_size = (start.len() * channels * 4) as u64;
    let vout = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("V-buffer out"),
        size: vout_size.max(16),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let max_fb = soft.as_ref().map_or(0, |s| s.params.max_fallbacks) as u64;
    let fb_size = max_fb.max(1) * std::mem::size_of::<FallbackG>() as u64;
    let fbuf = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("fallbacks"),
        size: fb_size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let dummy = gpu.storage("no coverage texture", &[0u8; 16]);
    let pass2 = soft.as_ref().map(|s| gpu.pass2_pipeline([s.params.kind, s.params.bits8, s.params.channels, s.params.tex_filter]));
    let bg2 = soft.as_ref().map(|s| {
        let (wo, wi) = csr(s.bins);
        let u2 = gpu.uniform("pass2 params", bytemuck::bytes_of(s.params));
        let (wb, wob, wib) = (
            gpu.storage("wedges", bytemuck::cast_slice(s.wedges)),
            gpu.storage("offsets", bytemuck::cast_slice(&wo)),
            gpu.storage("items", bytemuck::cast_slice(&wi)),
        );
        bind(
            pass2.as_ref().expect("pass 2 pipeline"),
            &u2,
            &wb,
            &wob,
            &wib,
            &counters[1],
            &[e(7, &vout), e(8, s.table.unwrap_or(&dummy)), e(9, &fbuf)],
        )
    });
    let queries = gpu
        .timestamps
        .then(|| dev.create_query_set(&wgpu::QuerySetDescriptor { label: Some("pass times"), ty: wgpu::QueryType::Timestamp, count: 4 }));
    let mut enc = dev.create_command_encoder(&Default::default());
    let passes: Vec<(&wgpu::ComputePipeline, &wgpu::BindGroup)> =
        std::iter::once((&gpu.pass1, &bg1)).chain(bg2.as_ref().zip(pass2.as_ref()).map(|(b, p)| (p, b))).collect();
    for (k, (pipe, bg)) in passes.iter().enumerate() {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(if k == 0 { "pass1" } else { "pass2" }),
            timestamp_writes: queries.as_ref().map(|q| wgpu::ComputePassTimestampWrites {
                query_set: q,
                beginning_of_pass_write_index: Some(2 * k as u32),
                end_of_pass_write_index: Some(2 * k as u32 + 1),
            }),
        });
        pass.set_pipeline(pipe);
        pass.set_bind_group(0, *bg, &[]);
        pass.dispatch_workgroups(groups.0, groups.1, 1);
    }
    let vread = gpu.readback_buffer(vout_size);
    enc.copy_buffer_to_buffer(if bg2.is_some() { &vout } else { &vbuf }, 0, &vread, 0, vout_size);
    let fread = bg2.as_ref().map(|_| {
        let r = gpu.readback_buffer(fb_size);
        enc.copy_buffer_to_buffer(&fbuf, 0, &r, 0, fb_size);
        r
    });
    let cread = gpu.readback_buffer(32);
    enc.copy_buffer_to_buffer(&counters[0], 0, &cread, 0, 16);
    enc.copy_buffer_to_buffer(&counters[1], 0, &cread, 16, 16);
    let tread = queries.as_ref().map(|q| super::resolve_timestamps(gpu, &mut enc, q, 2 * passes.len() as u32));
    times.setup = setup_start.elapsed();
    let t = Instant::now();
    gpu.queue.submit([enc.finish()]);
    let v: Vec<f32> = bytemuck::pod_collect_to_vec(&gpu.read(&vread)?);
    times.gpu_wall = t.elapsed();
    let c: Vec<u32> = bytemuck::pod_collect_to_vec(&gpu.read(&cread)?);
    let mut fallbacks = Vec::new();
    if let Some(r) = fread {
        let n = (c[6] as usize).min(max_fb as usize);
        if n > 0 {
            let all: Vec<FallbackG> = bytemuck::pod_collect_to_vec(&gpu.read(&r)?);
            fallbacks.extend_from_slice(&all[..n]);
        }
    }
    let mut gpu_times = [None, None];
    if let Some(r) = tread {
        for (k, d) in super::read_timestamps(gpu, &r)?.into_iter().enumerate() {
            gpu_times[k] = Some(d);
        }
    }
    Ok((v, [c[0], c[6], c[4], c[5]], gpu_times, fallbacks))
}

impl Visibility for GpuShadows {
    fn needs_adjacency(&self) -> bool {
        true
    }
    fn plan_light(&self, scene: &Scene, i: usize, p: &mut Plan) {
        if let Some(e) = self.unsupported(scene, i, 0.0) {
            p.left_out.push(format!("light {i}: {e}"));
            return;
        }
        p.stages.push((format!("light {i}: silhouettes (CPU)"), "from the light centre".into()));
        p.stages.push((format!("light {i}: pass 1 (GPU)"), "compute shader over the receiver points, CPU tile bins".into()));
        if self.method != Method::Hard {
            let l = &scene.lights[i];
            let how = match self.texture_mode(l.texture.is_some() || l.video.is_some()) {
                Some((n, f)) => format!("compute shader: in-wedge test, {n}^4 coverage texture ({f:?}), exact near the centre line"),
                None => "compute shader: in-wedge test and exact coverage".into(),
            };
            p.stages.push((format!("light {i}: wedges (CPU)"), "one per silhouette edge".into()));
            p.stages.push((format!("light {i}: pass 2 (GPU)"), how));
        }
        let px = crate::pipeline::padded_pixels(&scene.camera);
        p.buffers.push((format!("light {i}: receiver points (GPU, vec4 f32)"), px * 16));
        p.buffers.push((format!("light {i}: V-buffer (GPU, f32)"), px * 4));
    }
    fn light(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<Vec<Vec3>> {
        self.run(ctx, li, stats).map(|r| r.0)
    }
}

#[allow(dead_code)]
const _: () = assert!(TILE == 16, "the shaders' workgroups are 16x16 tiles");
