//! GPU backend (cargo feature `gpu`, wgpu): takes a frame's scene and camera (depth pass) or its
//! G-buffer and a light (shadow passes), produces the same buffers as the CPU stages — the
//! G-buffer ([`rasterize`]) and one light's V-buffer ([`GpuShadows`], a
//! [`crate::visibility::Visibility`]) — so that each stage can be diffed against the CPU's.
//!
//! Design (paper §4 maps the algorithm onto 2003 hardware; this maps it onto compute shaders):
//! * **Depth** (`shaders/depth.wgsl`): a render pipeline rasterizes every triangle with the CPU
//!   rasterizer's pixel mapping, infinite reversed-Z and a Greater depth test, writing the view
//!   depth `t` and the (mesh, triangle) id; the result is read back as a [`GBuffer`](crate::raster::GBuffer), so the
//!   CPU shading reads it unchanged.
//! * **Silhouettes, shadow quads, wedges and their tile bins stay on the CPU**
//!   ([`crate::silhouette`], [`crate::pass1::bin`], [`crate::pass2::bin`]) and are uploaded as
//!   plain structs: they are per-edge work, a small fraction of a frame (bunny, 3,184 edges:
//!   silhouettes 1.3 ms, wedges + bins < 1 ms against 20 ms of CPU pass 2; see the README's
//!   GPU section for the lavapipe numbers).
//! * **Pass 1 and pass 2** (`shaders/pass1.wgsl`, `shaders/pass2.wgsl`) are compute shaders
//!   over the receiver points, one workgroup per 16×16 tile walking the tile's CPU bin list in
//!   order. This was chosen over rasterizing the quads and wedges: the per-pixel decisions are
//!   then the CPU's expressions on the same inputs (the pass-1 crossing rule with its exact tie
//!   rule, the in-wedge plane tests, the side test shared by both passes, the exact coverage
//!   kernels), and each pixel sums its own contributions in the CPU's order — no blending or
//!   atomics, hence deterministic and equal to the CPU path to f32 rounding (the shader
//!   compiler may fuse a multiply-add). The V-buffer starts at the CPU's eye count, so the eye
//!   inside a volume needs nothing else.
//! * **Resolve** (clamp, modulate the CPU's shading) runs on the CPU after the read-back.
//!
//! * **One front end.** What stays on the CPU is [`crate::volumes::FrontEnd`], the same code and
//!   coverage texture cache the CPU backend uses; [`GpuShadows`] only runs passes 1 and 2.
//!
//! Covered: `hard`, `ssv` (both rect kernels, the packet kernel's Green's-theorem form and the
//! scalar clipping), `ssv-tex:N:FILTER` (the §3.3 coverage texture, with the CPU's downsampling
//! of large light textures), rect, sphere, textured and video lights, the 32-bit and the 8-bit
//! (§4.2) V-buffer. Not covered (a clear error): `rt`, `accum`, `ssv-dc` (they run on the CPU).
//! A machine without a GPU adapter gets `no GPU adapter found: ...`.

mod depth;
mod shadows;

pub use depth::{rasterize, rasterize_timed};
pub use shadows::{GpuShadows, PassTimes};

use crate::error::{Error, Result};
use std::sync::{Arc, Mutex, OnceLock};

/// The device and the compiled pipelines, created once per process.
pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    /// Timestamp queries are available (GPU time per pass).
    pub timestamps: bool,
    depth: wgpu::RenderPipeline,
    pass1: wgpu::ComputePipeline,
    pass2_module: wgpu::ShaderModule,
    /// Pass-2 pipelines per mode (kind, 8-bit, channels, filter), compiled on first use.
    pass2: Mutex<Vec<([u32; 4], wgpu::ComputePipeline)>>,
    errors: Arc<Mutex<Vec<String>>>,
}

static GPU: OnceLock<std::result::Result<Gpu, String>> = OnceLock::new();

/// The process's GPU context, created on first use; `Err("no GPU adapter found: ...")` on a
/// machine without one (never a panic).
pub fn context() -> Result<&'static Gpu> {
    GPU.get_or_init(|| {
        std::panic::catch_unwind(Gpu::new).unwrap_or_else(|_| Err("no GPU adapter found: wgpu panicked while starting".into()))
    })
    .as_ref()
    .map_err(|e| Error::invalid(e.clone()))
}

/// Whether a GPU adapter can be opened (for tests that skip without one).
pub fn available() -> bool {
    context().is_ok()
}

impl Gpu {
    fn new() -> std::result::Result<Gpu, String> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY);
        let instance = wgpu::Instance::new(desc);
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            ..Default::default()
        }))
        .map_err(|e| {
            format!("no GPU adapter found: {e} (install a Vulkan driver, e.g. Mesa's lavapipe: apt-get install mesa-vulkan-drivers)")
        })?;
        let info = adapter.get_info();
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let features = if timestamps { wgpu::Features::TIMESTAMP_QUERY } else { wgpu::Features::empty() };
        let al = adapter.limits();
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: al.max_storage_buffer_binding_size,
            max_buffer_size: al.max_buffer_size,
            max_storage_buffers_per_shader_stage: al.max_storage_buffers_per_shader_stage.min(16),
            ..wgpu::Limits::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("penumbra"),
            required_features: features,
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| format!("no GPU adapter found: {} ({:?}) cannot open a device: {e}", info.name, info.backend))?;
        let errors: Arc<Mutex<Vec<String>>> = Arc::default();
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            sink.lock().unwrap_or_else(|p| p.into_inner()).push(e.to_string());
        }));
        let module = |name: &str, src: &str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor { label: Some(name), source: wgpu::ShaderSource::Wgsl(src.into()) })
        };
        let pass1 = compute_pipeline(
            &device,
            &module("pass1", concat!(include_str!("shaders/prelude.wgsl"), include_str!("shaders/pass1.wgsl"))),
            &[],
        );
        let pass2_module = module("pass2", concat!(include_str!("shaders/prelude.wgsl"), include_str!("shaders/pass2.wgsl")));
        let depth = depth::pipeline(&device, &module("depth", include_str!("shaders/depth.wgsl")));
        let gpu = Gpu { device, queue, info, timestamps, depth, pass1, pass2_module, pass2: Mutex::new(Vec::new()), errors };
        // The common mode compiled now, so a shader that does not build fails here.
        gpu.pass2_pipeline([0, 0, 1, 2]);
        gpu.check().map_err(|e| format!("GPU backend: the shaders do not build on {}: {e}", gpu.info.name))?;
        Ok(gpu)
    }

    /// The pass-2 pipeline for mode `[kind, 8-bit, channels, filter]` (`shaders/pass2.wgsl`'s
    /// pipeline constants).
    fn pass2_pipeline(&self, mode: [u32; 4]) -> wgpu::ComputePipeline {
        let mut cache = self.pass2.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(e) = cache.iter().find(|e| e.0 == mode) {
            return e.1.clone();
        }
        let constants = [("KIND", mode[0] as f64), ("BITS8", mode[1] as f64), ("CHANNELS", mode[2] as f64), ("TEX_FILTER", mode[3] as f64)];
        let p = compute_pipeline(&self.device, &self.pass2_module, &constants);
        cache.push((mode, p.clone()));
        p
    }

    /// Errors wgpu reported since the last check (validation, out of memory) as one error.
    fn check(&self) -> Result<()> {
        let mut e = self.errors.lock().unwrap_or_else(|p| p.into_inner());
        if e.is_empty() {
            return Ok(());
        }
        let msg = e.join("; ");
        e.clear();
        Err(Error::invalid(format!("GPU backend: {msg}")))
    }

    /// Adapter name and backend, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan)`.
    pub fn name(&self) -> String {
        format!("{} ({:?})", self.info.name, self.info.backend)
    }

    fn storage(&self, label: &str, bytes: &[u8]) -> wgpu::Buffer {
        use wgpu::util::DeviceExt;
        // wgpu rejects empty bindings: pad to 16 bytes.
        let pad = [0u8; 16];
        let contents = if bytes.len() < 16 { &pad[..] } else { bytes };
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        })
    }

    fn uniform(&self, label: &str, bytes: &[u8]) -> wgpu::Buffer {
        use wgpu::util::DeviceExt;
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: bytes,
            usage: wgpu::BufferUsages::UNIFORM,
        })
    }

    /// Maps `buf` (MAP_READ) after the submitted work and returns its bytes.
    fn read(&self, buf: &wgpu::Buffer) -> Result<Vec<u8>> {
        let slice = buf.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| Error::invalid(format!("GPU backend: {e}")))?;
        self.check()?;
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(Error::invalid(format!("GPU backend: read-back failed: {e}"))),
            Err(_) => return Err(Error::invalid("GPU backend: read-back never completed")),
        }
        let out = slice.get_mapped_range().map_err(|e| Error::invalid(format!("GPU backend: read-back failed: {e}")))?.to_vec();
        buf.unmap();
        Ok(out)
    }

    fn readback_buffer(&self, size: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: size.max(16),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }
}

fn compute_pipeline(device: &wgpu::Device, module: &wgpu::ShaderModule, constants: &[(&str, f64)]) -> wgpu::ComputePipeline {
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: None,
        layout: None,
        module,
        entry_point: Some("main"),
        compilation_options: wgpu::PipelineCompilationOptions { constants, ..Default::default() },
        cache: None,
    })
}

/// Per-tile lists as the shaders read them: `offsets` (tile count + 1) and the items.
fn csr(bins: &crate::raster::tiles::Bins) -> (Vec<u32>, Vec<u32>) {
    let mut offsets = Vec::with_capacity(bins.lists.len() + 1);
    let mut items = Vec::with_capacity(bins.entries());
    offsets.push(0);
    for l in &bins.lists {
        items.extend_from_slice(l);
        offsets.push(items.len() as u32);
    }
    (offsets, items)
}

/// Resolves the first `n` timestamps of `q` into a new read-back buffer.
fn resolve_timestamps(gpu: &Gpu, enc: &mut wgpu::CommandEncoder, q: &wgpu::QuerySet, n: u32) -> wgpu::Buffer {
    let size = 8 * n as u64;
    let resolve = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("timestamps"),
        size,
        usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    enc.resolve_query_set(q, 0..n, &resolve, 0);
    let read = gpu.readback_buffer(size);
    enc.copy_buffer_to_buffer(&resolve, 0, &read, 0, size);
    read
}

/// The durations between timestamp pairs (0, 1), (2, 3), ... of a resolved buffer.
fn read_timestamps(gpu: &Gpu, buf: &wgpu::Buffer) -> Result<Vec<std::time::Duration>> {
    let ts: Vec<u64> = bytemuck::pod_collect_to_vec(&gpu.read(buf)?);
    let period = gpu.queue.get_timestamp_period() as f64;
    Ok(ts.chunks_exact(2).map(|p| std::time::Duration::from_nanos((p[1].saturating_sub(p[0]) as f64 * period) as u64)).collect())
}
