//! The top-level frame: takes a prepared scene ([`Renderer`]: geometry and what depends only on
//! it) and one frame's camera, lights and time ([`FrameParams`]), produces a [`Frame`] (linear
//! colour, resolved V-buffer per light, receiver mask, stats). It reads like the paper: raster
//! (depth) → shading → per light, the visibility method (for soft shadow volumes: silhouettes →
//! pass 1, hard shadow quads, §3.2.1 → wedges → pass 2, §3.2.2; see [`crate::volumes`]) →
//! resolve (Figure 3) → emitters (the visible lights drawn into the image, [`crate::emitters`]).

pub mod budget;

use crate::error::Result;
use crate::pass2::Kernel;
use crate::reference::rt::ShadowBvh;
pub use crate::scene::FrameParams;
use crate::scene::{Light, Scene};
use crate::silhouette::Adjacency;
use crate::visibility::{FrameContext, Visibility};
pub use crate::visibility::{Plan, Stats};
use glam::Vec3;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// Most samples per pixel of `ssv-dc` (its counters are kept per pixel: 4 bytes + 12 of sample
/// coordinates and weights each).
pub const MAX_DC_SAMPLES: u32 = 65536;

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
    /// Depth complexity sampling ([`crate::dc`]): per receiver the exact visibility of `rt:N`'s
    /// `samples` light samples, from the wedges of the light's potential silhouette edges.
    SsvDc { samples: u32 },
    /// Hard shadow map from the light centre, one tap ([`crate::shadowmap`]).
    Sm { map: crate::shadowmap::MapParams },
    /// The shadow map filtered with a fixed `taps`-tap percentage-closer kernel.
    Pcf { taps: u32, map: crate::shadowmap::MapParams },
    /// Percentage-closer soft shadows: `blocker` search taps, then `filter` PCF taps.
    Pcss { blocker: u32, filter: u32, map: crate::shadowmap::MapParams },
}

/// The samples of [`Method::auto`]'s `ssv-dc`.
pub const AUTO_DC_SAMPLES: u32 = 64;

impl Method {
    /// What `render --method auto` (the default) renders, and why: `ssv-dc:64` where it can run
    /// (the CPU backend, the 32-bit V-buffer), else `ssv`. Chosen from one `compare --runs 3`
    /// per shipped scene and staged model against rt:1024 (issue 22; README "Which method"):
    /// `ssv-dc:64` is `rt:64`'s 64-sample visibility (exactly on closed meshes and two-sided sheets,
    /// `crate::dc`), 1.4–27× faster than `rt:64`, at 1.3–9× `ssv`'s
    /// time (0.8× on the fire light); its image error is below `ssv`'s on 15 of 17 scenes (to
    /// 0.05× on the FlightHelmet, where `ssv`'s overlapping parts' coverage is added, and 0.15×
    /// under fig17's large light: the paper's §5.3 approximations; fig18 by 4%, its V MAE 7% above); above
    /// it on fig6 (1.5×, both under 1e-3) and the Cornell box OBJ (2.4×: its one-sided
    /// open walls, where the layer count is not the ray tracer's, `crate::dc`). The GPU backend
    /// and the 8-bit V-buffer run the soft shadow volume methods only, so there it is `ssv`.
    pub fn auto(backend: Backend, vbuffer_bits: u8) -> (Method, &'static str) {
        if backend == Backend::Gpu {
            (Method::Ssv, "the GPU backend runs the soft shadow volume methods only")
        } else if vbuffer_bits != 32 {
            (Method::Ssv, "the 8-bit V-buffer is soft shadow volumes' (paper §4.2)")
        } else {
            (
                Method::SsvDc { samples: AUTO_DC_SAMPLES },
                "rt:64's 64 light samples counted from the wedges, faster than rt:64; below ssv's error \
                 where ssv's single-silhouette and overlap approximations (paper §5.3) cost most: \
                 large lights, multi-part models",
            )
        }
    }
    /// Parses `hard`, `ssv`, `rt:N`, `accum:N`, ...; the shadow-map methods take an optional
    /// `@SIZE[bBIAS]` suffix (map side and bias in texels, as their labels write them).
    pub fn parse(s: &str) -> std::result::Result<Method, String> {
        if let Some((m, suffix)) = s.split_once('@') {
            return crate::shadowmap::parse_suffix(s, suffix).and_then(|p| match Method::parse(m)? {
                m if m.map_params().is_some() => Ok(m.with_map(p)),
                _ => Err(format!("'{s}': only sm, pcf and pcss take a shadow map size (@N)")),
            });
        }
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
            "ssv-dc" => match samples(256)? {
                n if n <= MAX_DC_SAMPLES => Ok(Method::SsvDc { samples: n }),
                _ => Err(format!("'{s}': ssv-dc takes at most {MAX_DC_SAMPLES} samples per pixel")),
            },
            "sm" if arg.is_none() => Ok(Method::Sm { map: Default::default() }),
            "pcf" => Ok(Method::Pcf { taps: crate::shadowmap::parse_taps(s, "the tap count", arg, 16)?, map: Default::default() }),
            "pcss" => {
                use crate::shadowmap::{PCSS_DEFAULT_BLOCKER, PCSS_DEFAULT_FILTER, parse_taps};
                let mut parts = arg.map(|a| a.split(':'));
                let mut next = || parts.as_mut().and_then(|p| p.next());
                let blocker = parse_taps(s, "the blocker-search tap count", next(), PCSS_DEFAULT_BLOCKER)?;
                let filter = parse_taps(s, "the filter tap count", next(), PCSS_DEFAULT_FILTER)?;
                if next().is_some() {
                    return Err(format!("'{s}': expected pcss[:B[:F]]"));
                }
                Ok(Method::Pcss { blocker, filter, map: Default::default() })
            }
            _ => Err(format!(
                "unknown method '{s}': expected hard, ssv, ssv-tex[:N[:FILTER]], ssv-dc[:N], rt[:N], accum[:N], sm, pcf[:K] or pcss[:B[:F]]"
            )),
        }
    }
    /// The shadow map options of a shadow-map method (`None` for the others).
    pub fn map_params(&self) -> Option<crate::shadowmap::MapParams> {
        match *self {
            Method::Sm { map } | Method::Pcf { map, .. } | Method::Pcss { map, .. } => Some(map),
            _ => None,
        }
    }
    /// The method with the shadow map side and bias of `--shadow-map` / `--shadow-bias` where
    /// given (unchanged if it uses no shadow map).
    pub fn with_map_options(&self, size: Option<u32>, bias: Option<f32>) -> Method {
        match self.map_params() {
            Some(p) => self.with_map(crate::shadowmap::MapParams { size: size.unwrap_or(p.size), bias: bias.unwrap_or(p.bias) }),
            None => self.clone(),
        }
    }
    /// The method with shadow map options `p` (unchanged if it uses no shadow map).
    pub fn with_map(&self, p: crate::shadowmap::MapParams) -> Method {
        match *self {
            Method::Sm { .. } => Method::Sm { map: p },
            Method::Pcf { taps, .. } => Method::Pcf { taps, map: p },
            Method::Pcss { blocker, filter, .. } => Method::Pcss { blocker, filter, map: p },
            ref m => m.clone(),
        }
    }
    /// The shadow volume method this is (passes, coverage, V-buffer bits, kernel), for either
    /// backend; `None` for the methods that are not shadow volumes (rt, accum, ssv-dc).
    pub fn volume_method(&self, vbuffer_bits: u8, kernel: Kernel) -> Option<crate::volumes::VolumeMethod> {
        use crate::volumes::{CoverageMode, VolumeMethod};
        match *self {
            Method::Hard => Some(VolumeMethod::hard()),
            Method::Ssv => Some(VolumeMethod::soft(CoverageMode::Exact, vbuffer_bits, kernel)),
            Method::SsvTex { n, filter } => Some(VolumeMethod::soft(CoverageMode::Texture { n, filter }, vbuffer_bits, kernel)),
            _ => None,
        }
    }
    /// An error naming the option for a parameter out of range (a method built directly by a
    /// library caller rather than parsed); checked before anything is estimated or allocated.
    pub fn check(&self) -> std::result::Result<(), String> {
        match self {
            Method::Sm { map } | Method::Pcf { map, .. } | Method::Pcss { map, .. } => map.check(),
            _ => Ok(()),
        }
    }
    /// Light samples per pixel of the sampling methods (rt, accum, ssv-dc); `None` for the
    /// others.
    pub fn samples(&self) -> Option<u32> {
        match *self {
            Method::Rt { samples } | Method::Accum { samples } | Method::SsvDc { samples } => Some(samples),
            _ => None,
        }
    }
    /// The same method with `n` samples (the sampling methods; the others are returned as they
    /// are).
    pub fn with_samples(&self, n: u32) -> Method {
        match self {
            Method::Rt { .. } => Method::Rt { samples: n },
            Method::Accum { .. } => Method::Accum { samples: n },
            Method::SsvDc { .. } => Method::SsvDc { samples: n },
            other => other.clone(),
        }
    }
    /// The method's [`Visibility`] implementation for these V-buffer bits and kernel.
    /// `bvh`: the prepared scene's shared BVH slot for ray-traced methods (None: a new one).
    pub fn instantiate(&self, vbuffer_bits: u8, kernel: Kernel, bvh: Option<&Arc<OnceLock<ShadowBvh>>>) -> Arc<dyn Visibility> {
        use crate::shadowmap::{Lookup, ShadowMapped};
        use crate::volumes::{CoverageMode, HardShadows, SoftShadowVolumes};
        match *self {
            Method::Hard => Arc::new(HardShadows),
            Method::Ssv => Arc::new(SoftShadowVolumes::new(CoverageMode::Exact, vbuffer_bits, kernel)),
            Method::SsvTex { n, filter } => Arc::new(SoftShadowVolumes::new(CoverageMode::Texture { n, filter }, vbuffer_bits, kernel)),
            Method::Rt { samples } => match bvh {
                Some(b) => Arc::new(crate::reference::RayTraced::with_bvh(samples, b.clone())),
                None => Arc::new(crate::reference::RayTraced::new(samples)),
            },
            Method::Accum { samples } => Arc::new(crate::reference::Accumulated { samples }),
            Method::SsvDc { samples } => match bvh {
                Some(b) => Arc::new(crate::dc::DepthComplexity::with_bvh(samples, b.clone())),
                None => Arc::new(crate::dc::DepthComplexity::new(samples)),
            },
            Method::Sm { map } => Arc::new(ShadowMapped::new(Lookup::Hard, map)),
            Method::Pcf { taps, map } => Arc::new(ShadowMapped::new(Lookup::Pcf { taps }, map)),
            Method::Pcss { blocker, filter, map } => Arc::new(ShadowMapped::new(Lookup::Pcss { blocker, filter }, map)),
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
            Method::SsvDc { samples } => format!("ssv-dc:{samples}"),
            Method::Sm { map } => crate::shadowmap::label("sm", *map),
            Method::Pcf { taps, map } => crate::shadowmap::label(&format!("pcf:{taps}"), *map),
            Method::Pcss { blocker, filter, map } => crate::shadowmap::label(&format!("pcss:{blocker}:{filter}"), *map),
        }
    }
}

/// Where a frame's depth pass and shadow passes run: the CPU rasterizer (default) or the wgpu
/// backend (`crate::gpu`, cargo feature `gpu`; see its module doc for what it covers).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Backend {
    #[default]
    Cpu,
    Gpu,
}

impl Backend {
    /// Parses `cpu` or `gpu`.
    pub fn parse(s: &str) -> std::result::Result<Backend, String> {
        match s {
            "cpu" => Ok(Backend::Cpu),
            "gpu" => Ok(Backend::Gpu),
            _ => Err(format!("unknown backend '{s}': expected cpu or gpu")),
        }
    }
    pub fn label(&self) -> &'static str {
        match self {
            Backend::Cpu => "cpu",
            Backend::Gpu => "gpu",
        }
    }
}

/// The method of `opts` on the GPU backend: a shadow volume method's GPU executor, or one
/// whose frames fail with an error saying why not (a method the GPU does not run, or a build
/// without the `gpu` feature).
fn gpu_method(opts: &RenderOptions) -> Arc<dyn Visibility> {
    let Some(vm) = opts.method.volume_method(opts.vbuffer_bits, opts.kernel) else {
        return Arc::new(Unavailable(format!(
            "--backend gpu covers the methods hard, ssv and ssv-tex; {} runs on the CPU backend only (--backend cpu)",
            opts.method.label()
        )));
    };
    #[cfg(feature = "gpu")]
    {
        Arc::new(crate::gpu::GpuShadows::new(vm))
    }
    #[cfg(not(feature = "gpu"))]
    {
        let _ = vm;
        Arc::new(Unavailable("--backend gpu: this build has no GPU backend (rebuild with `cargo build --release --features gpu`)".into()))
    }
}

/// A method that cannot run here: its plan says why, its frames fail with that error.
struct Unavailable(String);

impl Visibility for Unavailable {
    fn plan_light(&self, _: &Scene, i: usize, p: &mut Plan) {
        p.left_out.push(format!("light {i}: {}", self.0));
    }
    fn light(&self, _: &FrameContext, _: usize, _: &mut Stats) -> Result<Vec<Vec3>> {
        Err(crate::Error::invalid(self.0.clone()))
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
    /// Where the depth and shadow passes run (CPU, or the `gpu` feature's wgpu backend).
    pub backend: Backend,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            method: Method::Ssv,
            sequential: false,
            progress: false,
            vbuffer_bits: 32,
            kernel: Default::default(),
            backend: Backend::Cpu,
        }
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

/// Most samples per pixel side of [`Renderer::render_aa`] (`--aa`).
pub const MAX_AA: u32 = 8;

impl Frame {
    /// Box-filters an `n`-times supersampled frame down to its pixels (anti-aliasing): colour is
    /// the mean of the `n²` sub-pixels (linear), the V-buffer the mean over the sub-pixels that
    /// see a surface (each was resolved at its own receiver point: a shadow edge across an
    /// object edge is filtered like the object edge), a pixel is a receiver where any
    /// sub-pixel is. Stats are the supersampled frame's.
    pub fn downsample(self, n: u32) -> Frame {
        if n <= 1 {
            return self;
        }
        let (w, h) = (self.width / n, self.height / n);
        let (sw, n2) = (self.width as usize, (n * n) as f32);
        let subs = |x: u32, y: u32| (0..n).flat_map(move |j| (0..n).map(move |i| (y * n + j) as usize * sw + (x * n + i) as usize));
        let mut color = Vec::with_capacity((w * h) as usize);
        let mut receiver = Vec::with_capacity((w * h) as usize);
        let mut vbuffers = vec![Vec::with_capacity((w * h) as usize); self.vbuffers.len()];
        for y in 0..h {
            for x in 0..w {
                color.push(subs(x, y).map(|k| self.color[k]).sum::<Vec3>() / n2);
                let hits = subs(x, y).filter(|&k| self.receiver[k]).count();
                receiver.push(hits > 0);
                for (out, v) in vbuffers.iter_mut().zip(&self.vbuffers) {
                    out.push(if hits == 0 {
                        Vec3::ONE
                    } else {
                        subs(x, y).filter(|&k| self.receiver[k]).map(|k| v[k]).sum::<Vec3>() / hits as f32
                    });
                }
            }
        }
        Frame { width: w, height: h, color, vbuffers, receiver, stats: self.stats }
    }
}

/// A created method with the options it was created for: (method, V-buffer bits, kernel).
type MethodEntry = (Method, u8, Kernel, Arc<dyn Visibility>, Backend);

/// A prepared scene: the geometry and everything computed from it alone — the casters' edge
/// adjacency (built on first use by a shadow volume method), and per visibility method its own
/// precomputations (the ray tracer's BVH, the coverage textures), kept across frames. Render
/// any number of frames with other cameras, lights or times; only what changed is recomputed.
pub struct Renderer {
    /// The scene translated to its local origin ([`crate::scene::origin`]).
    scene: Scene,
    /// World position of the prepared scene's origin, and the world-space frame parameters.
    origin: Vec3,
    world: FrameParams,
    adjacency: OnceLock<Vec<Option<Adjacency>>>,
    methods: Mutex<Vec<MethodEntry>>,
    bvh: Arc<OnceLock<ShadowBvh>>,
}

impl Renderer {
    /// Prepares `scene` (validated; its geometry is shared, not copied).
    pub fn new(scene: &Scene) -> Result<Renderer> {
        scene.validate()?;
        let origin = crate::scene::origin::local_origin(&scene.bounds());
        let world = FrameParams { camera: scene.camera.clone(), lights: scene.lights.clone(), time: 0.0 };
        let scene = crate::scene::origin::rebased(scene, origin);
        Ok(Renderer { scene, origin, world, adjacency: OnceLock::new(), methods: Mutex::new(Vec::new()), bvh: Default::default() })
    }
    /// The scene as prepared: translated by `-`[`Renderer::origin`] (all of it, camera and
    /// lights too; the image is the same).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    /// The world position the prepared scene is centred on (zero for a scene near the origin).
    pub fn origin(&self) -> Vec3 {
        self.origin
    }
    /// The scene's own camera and lights at time 0, in world space.
    pub fn params(&self) -> FrameParams {
        self.world.clone()
    }
    /// The visibility method for `opts`, created on first use and kept (with its BVH or
    /// coverage textures) for later frames.
    pub fn method(&self, opts: &RenderOptions) -> Arc<dyn Visibility> {
        let mut m = self.methods.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(e) = m.iter().find(|e| e.0 == opts.method && e.1 == opts.vbuffer_bits && e.2 == opts.kernel && e.4 == opts.backend) {
            return e.3.clone();
        }
        let v = match opts.backend {
            Backend::Cpu => opts.method.instantiate(opts.vbuffer_bits, opts.kernel, Some(&self.bvh)),
            Backend::Gpu => gpu_method(opts),
        };
        m.push((opts.method.clone(), opts.vbuffer_bits, opts.kernel, v.clone(), opts.backend));
        v
    }
    /// The casters' edge adjacency (built on first call and kept, shared with the shadow volume
    /// methods): for drawing silhouettes of this scene without building it again.
    pub fn caster_adjacency(&self) -> &[Option<Adjacency>] {
        self.adjacency().0
    }
    /// The casters' adjacency, built on first call; the second value is the build time when
    /// this call built it.
    fn adjacency(&self) -> (&[Option<Adjacency>], Option<Duration>) {
        let mut built = None;
        let a = self.adjacency.get_or_init(|| {
            let t = Instant::now();
            let a = crate::silhouette::adjacency_for(&self.scene);
            built = Some(t.elapsed());
            a
        });
        (a, built)
    }
    /// This frame's scene: shared geometry, the frame's camera and lights; each light's texture
    /// is the one it shows at `time` (the video frame), which is what the references read.
    fn frame_scene(&self, p: &FrameParams) -> Scene {
        use crate::scene::origin::{camera_rebased, light_rebased};
        let lights = p.lights.iter().map(|l| Light { texture: l.texture_at(p.time), ..light_rebased(l, self.origin) }).collect();
        Scene {
            meshes: self.scene.meshes.clone(),
            camera: camera_rebased(&p.camera, self.origin),
            lights,
            ambient: self.scene.ambient,
            background: self.scene.background,
        }
    }
    /// The plan [`Renderer::render`] follows for `p` and `opts` (cheap: no rendering).
    pub fn plan(&self, p: &FrameParams, opts: &RenderOptions) -> Plan {
        plan_with(&self.frame_scene(p), &*self.method(opts))
    }
    /// [`Renderer::render`] with `n × n` samples per pixel (anti-aliasing, any method): the frame
    /// is rendered at `n` times the camera's width and height and box-filtered down
    /// ([`Frame::downsample`]). `n = 1` is `render`.
    pub fn render_aa(&self, p: &FrameParams, opts: &RenderOptions, n: u32) -> Result<Frame> {
        if !(1..=MAX_AA).contains(&n) {
            return Err(crate::error::Error::invalid(format!("--aa {n}: samples per pixel side must be 1..={MAX_AA}")));
        }
        if n == 1 {
            return self.render(p, opts);
        }
        let (w, h) = (p.camera.width as u64 * n as u64, p.camera.height as u64 * n as u64);
        if w.max(h) > crate::scene::MAX_IMAGE_SIDE as u64 {
            return Err(crate::error::Error::invalid(format!(
                "--aa {n}: the supersampled image would be {w}x{h}, over the {} pixel limit per side",
                crate::scene::MAX_IMAGE_SIDE
            )));
        }
        let mut big = p.clone();
        big.camera.width = w as u32;
        big.camera.height = h as u32;
        Ok(self.render(&big, opts)?.downsample(n))
    }

    /// Renders one frame of the prepared scene: `p`'s camera, lights and time (the video frame),
    /// with `opts`'s method, kept with its precomputations for the next frame.
    pub fn render(&self, p: &FrameParams, opts: &RenderOptions) -> Result<Frame> {
        let scene = self.frame_scene(p);
        scene.validate()?;
        if opts.vbuffer_bits != 32 && opts.vbuffer_bits != 8 {
            return Err(crate::Error::invalid(format!("vbuffer_bits = {}: must be 32 or 8", opts.vbuffer_bits)));
        }
        opts.method.check().map_err(crate::Error::invalid)?;
        budget::check(&scene, opts)?;
        let method = self.method(opts);
        render_with(self, &scene, &*method, opts)
    }
}

/// The frame, stage by stage (see the module doc).
fn render_with(r: &Renderer, scene: &Scene, method: &dyn Visibility, opts: &RenderOptions) -> Result<Frame> {
    use crate::{raster, resolve, shading};
    let seq = opts.sequential;
    let mut stats = Stats { triangles: scene.triangle_count(), ..Stats::default() };
    let view = raster::View::new(&scene.camera);

    // Raster: depth (the eye view every later stage reads).
    let t = Instant::now();
    let (gbuf, depth_px) = match opts.backend {
        #[cfg(feature = "gpu")]
        Backend::Gpu => crate::gpu::rasterize(scene, &view)?,
        _ => raster::rasterize(scene, &view, seq),
    };
    stats.pixels_depth = depth_px;
    stats.time("depth", t.elapsed());
    let receiver = gbuf.receiver_mask();

    // Shading: diffuse + specular from each light's centre, ambient.
    let t = Instant::now();
    let emission: Vec<Vec3> = scene.lights.iter().map(Light::total_emission).collect();
    let shade = shading::shade(scene, &view, &gbuf, &emission, seq);
    stats.time("shading", t.elapsed());

    let has_casters = scene.meshes.iter().any(|m| m.material.casts_shadow);
    let adjacency: &[Option<Adjacency>] = if method.needs_adjacency() && has_casters {
        let (a, built) = r.adjacency();
        if let Some(d) = built {
            stats.time("prepare", d);
        }
        a
    } else {
        &[]
    };
    let tile_bounds = gbuf.tile_bounds(&view);
    let bounds = raster::union_of(&tile_bounds);
    let ctx = FrameContext {
        scene,
        view: &view,
        gbuf: &gbuf,
        tile_bounds: &tile_bounds,
        receiver: &receiver,
        adjacency,
        sequential: seq,
        progress: opts.progress,
    };
    let mut vbuffers = Vec::with_capacity(scene.lights.len());
    for (li, light) in scene.lights.iter().enumerate() {
        let all_lit = || vec![Vec3::ONE; receiver.len()];
        if !has_casters || bounds.is_none() {
            vbuffers.push(all_lit());
            continue;
        }
        // A rect light that emits away from every receiver in view lights nothing: no passes.
        if bounds.as_ref().is_some_and(|b| emits_away(light, b)) {
            stats.lights_skipped += 1;
            vbuffers.push(all_lit());
            continue;
        }
        vbuffers.push(method.light(&ctx, li, &mut stats)?);
    }
    let t = Instant::now();
    let mut color = resolve::resolve(&shade, &vbuffers);
    stats.time("resolve", t.elapsed());

    // Emitters: the visible lights drawn over the resolved image (colour only: no V-buffer,
    // receiver or shadow pass sees them).
    if scene.lights.iter().any(|l| l.visible) {
        let t = Instant::now();
        stats.emitter_pixels = crate::emitters::draw(scene, &view, &gbuf, &mut color, seq).pixels;
        stats.time("emitters", t.elapsed());
    }
    Ok(Frame { width: view.width, height: view.height, color, vbuffers, receiver, stats })
}

/// Does a rect light emit away from everything in `bounds` (so it lights none of it)?
fn emits_away(light: &Light, bounds: &crate::scene::Aabb) -> bool {
    light.emitting_normal().is_some_and(|n| bounds.plane_range(n, -n.dot(light.center)).1 <= 0.0)
}

/// The plan `render` follows for `scene` and `opts` (cheap: no rendering).
pub fn plan(scene: &Scene, opts: &RenderOptions) -> Plan {
    let method = match opts.backend {
        Backend::Cpu => opts.method.instantiate(opts.vbuffer_bits, opts.kernel, None),
        Backend::Gpu => gpu_method(opts),
    };
    plan_with(scene, &*method)
}

fn plan_with(scene: &Scene, method: &dyn Visibility) -> Plan {
    let mut p = Plan::default();
    let (w, h) = (scene.camera.width, scene.camera.height);
    let px = crate::raster::tiles::padded_pixels(scene.camera.width, scene.camera.height);
    let casters: Vec<&crate::scene::Mesh> = scene.meshes.iter().filter(|m| m.material.casts_shadow).collect();
    p.stages.push(("depth".into(), format!("{} triangles, {}x{} in {}px tiles", scene.triangle_count(), w, h, crate::raster::tiles::TILE)));
    p.buffers.push(("G-buffer (depth f32 + mesh/triangle ids)".into(), px * 12));
    let varying: Vec<&crate::scene::Mesh> = scene.meshes.iter().filter(|m| m.has_varying_color()).collect();
    if varying.is_empty() {
        p.left_out.push("albedo buffer: no mesh has a texture or vertex colours (base colours per material)".into());
    } else {
        // Textures shared by several meshes are counted once.
        let mut textures: Vec<&crate::scene::texture::Texture> = Vec::new();
        for t in varying.iter().filter(|m| !m.uvs.is_empty()).filter_map(|m| m.material.base_color_texture.as_deref()) {
            if !textures.iter().any(|u| std::ptr::eq(*u, t)) {
                textures.push(t);
            }
        }
        let colored = varying.iter().filter(|m| !m.colors.is_empty()).count();
        p.stages.push((
            "albedo".into(),
            format!(
                "{} mesh(es) with a per-pixel base colour: {} texture(s) (bilinear or nearest, trilinear over mip levels when minified), {colored} with vertex colours",
                varying.len(),
                textures.len()
            ),
        ));
        p.buffers.push(("albedo (RGB f32)".into(), px * 12));
        p.buffers.push(("base colour textures and mip levels (8-bit sRGB RGBA)".into(), textures.iter().map(|t| t.bytes()).sum()));
    }
    p.stages.push(("shading".into(), format!("diffuse + specular from {} light centre(s), ambient", scene.lights.len())));
    p.buffers
        .push((format!("shading terms (ambient + {} x direct, RGB f32)", scene.lights.len()), px * 12 * (1 + scene.lights.len() as u64)));
    if casters.is_empty() {
        p.left_out.push("all shadow passes: no mesh casts a shadow (V = 1)".into());
    } else if method.needs_adjacency() {
        let tris: usize = casters.iter().map(|m| m.topology.len()).sum();
        p.stages.push((
            "edge adjacency".into(),
            format!("{} caster meshes, {} triangles (welded topology; once per prepared scene)", casters.len(), tris),
        ));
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
        if !bounds.is_empty() && emits_away(l, &bounds) {
            p.left_out.push(format!("light {i}: all shadow passes (it emits away from all geometry)"));
            continue;
        }
        method.plan_light(scene, i, &mut p);
    }
    p.stages.push(("resolve".into(), "clamp V to [0,1], modulate direct light, add ambient".into()));
    let visible = scene.lights.iter().filter(|l| l.visible).count();
    if visible > 0 {
        p.stages.push((
            "emitters".into(),
            format!("{visible} visible light(s) drawn as emissive geometry, per pixel in their screen box (no shadows)"),
        ));
    } else if !scene.lights.is_empty() {
        p.left_out.push("emitters: no light is visible (all hidden with visible = false)".into());
    }
    p
}

/// Render `scene` with `opts` (prepares it first: for many frames keep a [`Renderer`]).
pub fn render(scene: &Scene, opts: &RenderOptions) -> Result<Frame> {
    let r = Renderer::new(scene)?;
    r.render(&r.params(), opts)
}
