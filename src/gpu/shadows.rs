//! GPU shadow passes: takes a frame's [`FrameContext`] (G-buffer, tile bounds, adjacency) and a
//! light, produces the light's V-buffer like [`crate::volumes`] does — silhouettes, shadow quads,
//! wedges and their tile bins on the CPU, then pass 1 (`shaders/pass1.wgsl`) and pass 2
//! (`shaders/pass2.wgsl`) as compute shaders over the receiver points, read back and clamped.

use super::{Gpu, context, csr};
use crate::coverage::Emitter;
use crate::coverage::texture::{CoverageTexture, Filter, Sampling};
use crate::error::{Error, Result};
use crate::raster::tiles::{Bins, TILE, TILE_PIXELS, TileGrid, TiledBuffer, padded_pixels};
use crate::raster::{View, receiver_point};
use crate::scene::{Aabb, Scene};
use crate::visibility::{FrameContext, Plan, Stats, Visibility};
use crate::volumes::{CoverageSource, FrontEnd, LightVolumes, VolumeMethod, count_pass2, enclosed_light};
use crate::{pass1, pass2, resolve};
use glam::Vec3;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The shadow volume methods on the GPU: `hard` (pass 1), `ssv` (both passes, exact coverage;
/// a textured light through a 32² quadrilinear coverage texture, as on the CPU) and
/// `ssv-tex:N:FILTER`, with a 32-bit or an 8-bit (§4.2) V-buffer. The front end (silhouettes,
/// quads, wedges, coverage textures) is the CPU's ([`crate::volumes::FrontEnd`]); this type
/// runs passes 1 and 2.
pub struct GpuShadows {
    front: FrontEnd,
    /// Coverage textures uploaded: the front end's table (kept alive, so its address is its
    /// identity) and its GPU copy.
    uploads: Mutex<Vec<(Arc<CoverageTexture>, Arc<wgpu::Buffer>)>>,
}

/// GPU time of each shadow pass of one light (timestamp queries; `None` where the adapter has
/// none), and the CPU time of what stays on the CPU.
#[derive(Clone, Copy, Debug, Default)]
pub struct PassTimes {
    /// The front end on the CPU: silhouettes, quads, wedges, coverage texture (when built).
    pub silhouettes: Duration,
    /// Shader records, binning and upload.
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
    /// The side test's anchor ([`pass1::ShadowQuad::anchor`], the edge's `e0`) and, in `w`,
    /// whether the eye is on the quad's positive side.
    anchor_eye: [f32; 4],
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
    /// The side test's anchor ([`pass1::ShadowQuad::anchor`]).
    anchor: [f32; 4],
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
    /// The GPU executor of a shadow volume method (see [`VolumeMethod`]).
    pub fn new(method: VolumeMethod) -> GpuShadows {
        GpuShadows { front: FrontEnd::new(method), uploads: Mutex::new(Vec::new()) }
    }

    /// The GPU copy of the front end's coverage texture `ct`, uploaded on first use.
    fn upload(&self, gpu: &Gpu, ct: &Arc<CoverageTexture>) -> Result<Arc<wgpu::Buffer>> {
        let mut cache = self.uploads.lock().map_err(|_| Error::invalid("GPU coverage texture cache poisoned"))?;
        if let Some(e) = cache.iter().find(|e| Arc::ptr_eq(&e.0, ct)) {
            return Ok(e.1.clone());
        }
        let buf = Arc::new(gpu.storage("coverage texture", bytemuck::cast_slice(ct.data())));
        if cache.len() >= 8 {
            cache.remove(0);
        }
        cache.push((ct.clone(), buf.clone()));
        Ok(buf)
    }

    /// Light `li`'s V-buffer (row-major, clamped, 1 off receivers) and the time per pass.
    pub fn run(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<(Vec<Vec3>, PassTimes)> {
        let mut times = PassTimes::default();
        if let Some(e) = self.front.method.unsupported(&ctx.scene.lights[li], li) {
            return Err(Error::invalid(e));
        }
        if let Some(v) = enclosed_light(ctx, li, stats) {
            return Ok((v, times));
        }
        let gpu = context()?;
        let t = Instant::now();
        let limit = gpu.device.limits().max_storage_buffer_binding_size;
        let vol = self.front.prepare(ctx, li, stats, limit)?;
        times.silhouettes = t.elapsed();
        let Some(vol) = vol else { return Ok((vec![Vec3::ONE; ctx.receiver.len()], times)) };
        let t = Instant::now();
        let (view, grid) = (ctx.view, TileGrid::new(ctx.view.width, ctx.view.height));
        let (qg, qbins) = quad_records(&vol, view, ctx.tile_bounds, &grid);
        let points = receiver_points(ctx, &grid);
        let wedge_data = vol.coverage.is_some().then(|| wedge_records(&vol, view, ctx.tile_bounds, &grid, ctx.sequential));
        let method = self.front.method;
        let mut p2 = pass2_params(&method, &vol, &grid, view);
        let table = match &vol.coverage {
            Some(CoverageSource::Texture { table, .. }) => Some((table.clone(), self.upload(gpu, table)?)),
            _ => None,
        };
        let start = vec![1.0 - vol.eye_count as f32; grid.tile_count() * TILE_PIXELS];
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
        if vol.coverage.is_some() {
            let vb = method.vbuffer_value_bytes(p2.channels as usize);
            count_pass2(stats, counts[2] as u64, counts[3] as u64, vb);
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
            return Ok((resolve::rgb_to_rgb(&rgb, ctx.receiver, vol.dark), times));
        }
        let vb = TiledBuffer { grid, data: v };
        Ok((resolve::scalar_to_rgb(&vb, ctx.receiver), times))
    }
}

/// Pass 1's quads as the shader reads them, and their tile lists (the CPU's [`pass1::bin`]).
fn quad_records(vol: &LightVolumes, view: &View, tile_bounds: &[Option<Aabb>], grid: &TileGrid) -> (Vec<QuadG>, Bins) {
    let quads = &vol.quads;
    let (setups, qbins) = pass1::bin(quads, view, tile_bounds, grid)
        .unwrap_or_else(|| (vec![None; quads.len()], Bins { lists: vec![Vec::new(); grid.tile_count()] }));
    let qg = quads
        .iter()
        .zip(&setups)
        .map(|(q, s)| match s {
            None => QuadG::default(),
            Some(s) => QuadG {
                n_delta: v4(q.n, s.delta),
                anchor_eye: v4(q.anchor(), if s.eye_positive { 1.0 } else { 0.0 }),
                ea: s.edges.map(|e| e.a),
                eb: s.edges.map(|e| e.b),
                ec: s.edges.map(|e| e.c),
                ties: std::array::from_fn(|k| s.tie_pos[k] as u32 | (s.tie_neg[k] as u32) << 1),
                rect: [s.rect.x0, s.rect.y0, s.rect.x1, s.rect.y1],
            },
        })
        .collect();
    (qg, qbins)
}

/// Receiver points, tile-major, exactly as the CPU passes compute them.
fn receiver_points(ctx: &FrameContext, grid: &TileGrid) -> Vec<[f32; 4]> {
    let mut points = vec![[0.0f32; 4]; grid.tile_count() * TILE_PIXELS];
    for ti in 0..grid.tile_count() {
        let c = grid.coord(ti);
        let g = ctx.gbuf.pixels.tile(ti);
        for y in c.y0..c.y1 {
            for x in c.x0..c.x1 {
                let gp = g[c.local(x, y)];
                if gp.is_hit() {
                    points[ti * TILE_PIXELS + c.local(x, y)] = v4(receiver_point(ctx.view, x, y, gp.t), 1.0);
                }
            }
        }
    }
    points
}

/// Pass 2's wedges as the shader reads them, and their tile lists (the CPU's [`pass2::bin`]).
fn wedge_records(vol: &LightVolumes, view: &View, tile_bounds: &[Option<Aabb>], grid: &TileGrid, seq: bool) -> (Vec<WedgeG>, Bins) {
    let wedges = &vol.wedges;
    let (rects, wbins) = pass2::bin(wedges, view, tile_bounds, grid, seq)
        .unwrap_or_else(|| (vec![None; wedges.len()], Bins { lists: vec![Vec::new(); grid.tile_count()] }));
    let wg = wedges
        .iter()
        .zip(&rects)
        .map(|(w, r)| match r {
            None => WedgeG::default(),
            Some(r) => {
                let pe = crate::coverage::packet::PacketEdge::new(w.e0l, w.e1l);
                WedgeG {
                    planes: w.planes.map(|p| p.to_array()),
                    n_mult: v4(w.quad.n, w.quad.mult as f32),
                    anchor: v4(w.quad.anchor(), 0.0),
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
    (wg, wbins)
}

/// Pass 2's uniform: image and tile sizes, the emitter, the coverage kind and its texture.
fn pass2_params(method: &VolumeMethod, vol: &LightVolumes, grid: &TileGrid, view: &View) -> Params2 {
    let mut p2 = Params2 {
        width: view.width,
        height: view.height,
        tiles_x: grid.tiles_x,
        bits8: (method.vbuffer_bits == 8) as u32,
        channels: 1,
        tex_n: 1,
        ..Default::default()
    };
    match vol.emitter {
        Emitter::Rect(f) => {
            p2.kind = if method.kernel == crate::pass2::Kernel::Packet { 3 } else { 0 };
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
    if let Some(CoverageSource::Texture { table, filter, .. }) = &vol.coverage {
        p2.kind = 2;
        p2.tex_n = table.n() as u32;
        p2.channels = table.channels() as u32;
        p2.tex_filter = match filter {
            Filter::Nearest => 0,
            Filter::Bilinear => 1,
            Filter::Quadrilinear => 2,
        };
        p2.sampling = match table.sampling() {
            Sampling::Centres => 0,
            Sampling::Nodes => 1,
        };
    }
    p2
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
        self.front.plan_light(scene, i, p, " (GPU)");
        let px = padded_pixels(scene.camera.width, scene.camera.height);
        p.buffers.push((format!("light {i}: receiver points (GPU, vec4 f32)"), px * 16));
    }
    fn light(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<Vec<Vec3>> {
        self.run(ctx, li, stats).map(|r| r.0)
    }
}

#[allow(dead_code)]
const _: () = assert!(TILE == 16, "the shaders' workgroups are 16x16 tiles");
