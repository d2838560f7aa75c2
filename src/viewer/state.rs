//! The viewer's state without a window: takes a prepared scene's defaults and the user's edits
//! (camera orbit, light, per-pane method and display mode), produces render jobs for the
//! worker and, from the frames that come back, the pixels each pane shows and its error
//! numbers against the reference pane. Everything here is plain values, testable headless.

use crate::metrics::{self, Metrics};
use crate::pipeline::{Frame, FrameParams, Method, MethodSpec, RenderOptions};
use crate::scene::{Camera, Light, LightShape};
use glam::Vec3;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Most panes side by side.
pub const MAX_PANES: usize = 4;

/// What a pane shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Display {
    /// The shaded image (sRGB).
    Shaded,
    /// The first light's V-buffer (channel mean) as grey.
    VBuffer,
    /// Signed V-buffer error against the reference pane, blue–white–red ±0.25 (the report's
    /// scale), over a faint grey copy of the image.
    SignedError,
    /// |error| against the reference pane as a heat map (black → red → yellow → white, 0..0.25).
    AbsError,
}

impl Display {
    pub const ALL: [Display; 4] = [Display::Shaded, Display::VBuffer, Display::SignedError, Display::AbsError];
    pub fn label(self) -> &'static str {
        match self {
            Display::Shaded => "shaded",
            Display::VBuffer => "V-buffer",
            Display::SignedError => "signed error",
            Display::AbsError => "|error|",
        }
    }
    pub fn next(self) -> Display {
        let i = Display::ALL.iter().position(|d| *d == self).unwrap_or(0);
        Display::ALL[(i + 1) % Display::ALL.len()]
    }
    /// Parses `shaded`, `vbuffer`, `error` (signed) or `abs-error`.
    pub fn parse(s: &str) -> std::result::Result<Display, String> {
        match s.trim() {
            "shaded" => Ok(Display::Shaded),
            "vbuffer" | "v-buffer" => Ok(Display::VBuffer),
            "error" | "signed-error" => Ok(Display::SignedError),
            "abs-error" => Ok(Display::AbsError),
            other => Err(format!("unknown display '{other}': expected shaded, vbuffer, error or abs-error")),
        }
    }
    pub fn is_error(self) -> bool {
        matches!(self, Display::SignedError | Display::AbsError)
    }
}

/// Methods offered in a pane's menu (any [`MethodSpec`] string may be typed as well).
pub const METHOD_CHOICES: [&str; 12] = [
    "hard",
    "ssv",
    "ssv+8bit",
    "ssv-tex:32:quad",
    "ssv-tex:16:bilinear",
    "ssv-dc:256",
    "sm",
    "pcf:16",
    "pcss",
    "rt:256",
    "rt:1024",
    "accum:64",
];

/// A camera orbiting a target point: yaw about +Y, pitch above the horizon, distance.
#[derive(Clone, Debug, PartialEq)]
pub struct Orbit {
    pub target: Vec3,
    /// Radians; 0 looks along −Z (eye on +Z).
    pub yaw: f32,
    /// Radians, in (−π/2, π/2).
    pub pitch: f32,
    pub distance: f32,
}

const PITCH_LIMIT: f32 = 1.55;

impl Orbit {
    /// The orbit through a scene camera's eye and target.
    pub fn from_camera(c: &Camera) -> Orbit {
        let d = c.eye - c.target;
        let distance = d.length().max(1e-3);
        let pitch = (d.y / distance).clamp(-1.0, 1.0).asin().clamp(-PITCH_LIMIT, PITCH_LIMIT);
        let yaw = d.x.atan2(d.z);
        Orbit { target: c.target, yaw, pitch, distance }
    }
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(cp * sy, sp, cp * cy)
    }
    /// Rotates by a drag of `dx`, `dy` screen pixels.
    pub fn rotate(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * 0.01;
        self.pitch = (self.pitch + dy * 0.01).clamp(-PITCH_LIMIT, PITCH_LIMIT);
    }
    /// Moves the target in the view plane by a drag of `dx`, `dy` pixels of an image
    /// `height` pixels tall with vertical field of view `fov_y` degrees.
    pub fn pan(&mut self, dx: f32, dy: f32, height: f32, fov_y: f32) {
        let basis = Basis::new(self.eye(), self.target, Vec3::Y);
        let per_pixel = 2.0 * self.distance * (fov_y.to_radians() * 0.5).tan() / height.max(1.0);
        self.target += (-dx * basis.right + dy * basis.up) * per_pixel;
    }
    /// Zooms by `steps` (positive: closer); one step is 10%.
    pub fn zoom(&mut self, steps: f32) {
        self.distance = (self.distance * 0.9f32.powf(steps)).clamp(1e-2, 1e4);
    }
}

/// A camera's orthonormal basis, as [`crate::raster::View`] builds it.
#[derive(Clone, Copy, Debug)]
pub struct Basis {
    pub eye: Vec3,
    pub forward: Vec3,
    pub right: Vec3,
    pub up: Vec3,
}

impl Basis {
    pub fn new(eye: Vec3, target: Vec3, up: Vec3) -> Basis {
        let forward = (target - eye).normalize();
        let right = forward.cross(up).normalize();
        Basis { eye, forward, right, up: right.cross(forward) }
    }
}

/// Continuous pixel coordinates (the top-left corner of pixel (0,0) at (0,0)) of a world point,
/// or `None` behind the eye. The same projection as the rasterizer's.
pub fn project(c: &Camera, p: Vec3) -> Option<(f32, f32)> {
    let b = Basis::new(c.eye, c.target, c.up);
    let q = p - b.eye;
    let z = q.dot(b.forward);
    if z <= 1e-6 {
        return None;
    }
    let ty = (c.fov_y.to_radians() * 0.5).tan();
    let tx = ty * c.width as f32 / c.height as f32;
    let x = q.dot(b.right) / (z * tx);
    let y = q.dot(b.up) / (z * ty);
    Some(((x + 1.0) * 0.5 * c.width as f32, (1.0 - y) * 0.5 * c.height as f32))
}

/// The ray through continuous pixel coordinates `(px, py)`: origin and (unnormalized) direction.
pub fn pixel_ray(c: &Camera, px: f32, py: f32) -> (Vec3, Vec3) {
    let b = Basis::new(c.eye, c.target, c.up);
    let ty = (c.fov_y.to_radians() * 0.5).tan();
    let tx = ty * c.width as f32 / c.height as f32;
    let x = (px / c.width as f32 * 2.0 - 1.0) * tx;
    let y = (1.0 - py / c.height as f32 * 2.0) * ty;
    (b.eye, b.forward + x * b.right + y * b.up)
}

/// The light's outline (rect corners, or a circle of 16 points for a sphere, in the horizontal
/// plane through its centre) in world space.
pub fn light_outline(l: &Light) -> Vec<Vec3> {
    match l.shape {
        LightShape::Rect { u, v } => {
            let (hu, hv) = (u * 0.5, v * 0.5);
            vec![l.center - hu - hv, l.center + hu - hv, l.center + hu + hv, l.center - hu + hv]
        }
        LightShape::Sphere { radius } => (0..16)
            .map(|i| {
                let a = i as f32 / 16.0 * std::f32::consts::TAU;
                l.center + radius * Vec3::new(a.cos(), 0.0, a.sin())
            })
            .collect(),
    }
}

/// The light's size as one number: a rect's `|u|`, a sphere's radius.
pub fn light_size(l: &Light) -> f32 {
    match l.shape {
        LightShape::Rect { u, .. } => u.length(),
        LightShape::Sphere { radius } => radius,
    }
}

/// Sets the light's size: a rect's `|u|` (v scaled by the same factor), a sphere's radius.
pub fn set_light_size(l: &mut Light, size: f32) {
    let size = size.max(1e-3);
    match &mut l.shape {
        LightShape::Rect { u, v } => {
            let k = size / u.length().max(1e-9);
            *u *= k;
            *v *= k;
        }
        LightShape::Sphere { radius } => *radius = size,
    }
}

/// Turns a light into a sphere (radius: half the rect's mean side) or a rect (a square of the
/// sphere's diameter emitting downwards, `u × v = −Y`). Textures stay on rects only.
pub fn set_light_sphere(l: &mut Light, sphere: bool) {
    match (&l.shape, sphere) {
        (LightShape::Rect { u, v }, true) => {
            l.shape = LightShape::Sphere { radius: ((u.length() + v.length()) * 0.25).max(1e-3) };
            l.texture = None;
            l.video = None;
        }
        (LightShape::Sphere { radius }, false) => {
            let d = 2.0 * radius;
            l.shape = LightShape::Rect { u: Vec3::new(d, 0.0, 0.0), v: Vec3::new(0.0, 0.0, d) };
        }
        _ => {}
    }
}

/// The sample counts a progressive reference pane renders in turn while the view is still:
/// ×4 steps from 1 up to the method's own count (the last rung). Each rung is a whole frame with
/// that many samples (the renderer has no way to add samples to a frame), so the total work is
/// at most 4/3 of the last rung's.
pub fn ladder(target: u32) -> Vec<u32> {
    let mut v = Vec::new();
    let mut n = 1;
    while n < target {
        v.push(n);
        n *= 4;
    }
    v.push(target.max(1));
    v
}

/// A method that refines progressively, with its full sample count.
/// (Not ssv-dc: its cost is in the wedges, not the samples, so it renders at once.)
pub fn progressive_target(m: &Method) -> Option<u32> {
    m.samples().filter(|_| matches!(m, Method::Rt { .. } | Method::Accum { .. }))
}

/// One render the worker is asked for.
#[derive(Clone, Debug)]
pub struct Job {
    pub pane: usize,
    /// Increases with every job the state makes.
    pub id: u64,
    /// The view (camera, lights, resolution) generation it renders.
    pub view: u64,
    pub spec: MethodSpec,
    /// Samples of this rung for a progressive pane.
    pub samples: Option<u32>,
    pub params: FrameParams,
    pub options: RenderOptions,
}

/// A finished job.
#[derive(Clone, Debug)]
pub struct JobResult {
    pub pane: usize,
    pub id: u64,
    pub view: u64,
    pub spec: MethodSpec,
    pub samples: Option<u32>,
    pub frame: std::result::Result<Arc<Frame>, String>,
    /// Wall time of `Renderer::render`.
    pub elapsed: Duration,
}

/// One pane: its settings, the newest frame it has, and what it is waiting for.
#[derive(Clone, Debug)]
pub struct Pane {
    pub spec: MethodSpec,
    pub display: Display,
    /// The newest frame shown, with the view generation and samples it was rendered for.
    pub frame: Option<Arc<Frame>>,
    pub frame_view: u64,
    pub frame_samples: Option<u32>,
    /// The method the shown frame was rendered with (the pane's until its method changes).
    pub frame_spec: Option<MethodSpec>,
    /// Wall time of the shown frame's render.
    pub frame_time: Duration,
    /// The last job made for this pane (id, view, samples) and whether its result is in.
    pub requested: Option<(u64, u64, Option<u32>)>,
    pub in_flight: bool,
    pub error: Option<String>,
    /// Frames this pane has received (for tests and the status line).
    pub frames_received: u64,
}

impl Pane {
    pub fn new(spec: MethodSpec) -> Pane {
        Pane {
            spec,
            display: Display::Shaded,
            frame: None,
            frame_view: 0,
            frame_samples: None,
            frame_spec: None,
            frame_time: Duration::ZERO,
            requested: None,
            in_flight: false,
            error: None,
            frames_received: 0,
        }
    }
    /// The method string of the pane (`ssv`, `rt:256`, `ssv+8bit`, ...).
    pub fn label(&self) -> String {
        self.spec.label()
    }
}

/// Startup settings.
#[derive(Clone, Debug)]
pub struct ViewOptions {
    /// Methods of the panes, left to right.
    pub methods: Vec<MethodSpec>,
    /// Render resolution as a fraction of the scene camera's (0.1..=2).
    pub scale: f32,
    /// Display modes of the panes, left to right (missing ones: shaded).
    pub displays: Vec<Display>,
    /// Start with the overlays on (silhouette edges, shadow quad and wedge outlines).
    pub overlays: bool,
}

impl Default for ViewOptions {
    fn default() -> Self {
        ViewOptions {
            methods: vec![MethodSpec::parse("ssv").expect("valid"), MethodSpec::parse("rt:256").expect("valid")],
            scale: 1.0,
            displays: Vec::new(),
            overlays: false,
        }
    }
}

/// The whole viewer state for one scene.
#[derive(Clone, Debug)]
pub struct ViewState {
    /// The scene's own frame parameters (what reset returns to).
    pub base: FrameParams,
    pub orbit: Orbit,
    pub lights: Vec<Light>,
    /// The light the sliders and the gizmo edit.
    pub selected_light: usize,
    pub time: f64,
    pub scale: f32,
    pub panes: Vec<Pane>,
    /// The pane the others' errors are measured against.
    pub reference: usize,
    /// Increases whenever camera, lights, time or resolution change.
    pub view: u64,
    next_id: u64,
    /// Results dropped because a newer job for the pane had been made (stale frames).
    pub dropped: u64,
    /// When the view last changed, and how long it must then stay still before a progressive
    /// pane starts (so that a drag's fast frames do not share the cores with the reference).
    pub changed_at: Instant,
    pub settle: Duration,
}

impl ViewState {
    pub fn new(base: FrameParams, opts: &ViewOptions) -> ViewState {
        let mut methods = opts.methods.clone();
        methods.truncate(MAX_PANES);
        if methods.is_empty() {
            methods = ViewOptions::default().methods;
        }
        let mut panes: Vec<Pane> = methods.into_iter().map(Pane::new).collect();
        for (p, d) in panes.iter_mut().zip(&opts.displays) {
            p.display = *d;
        }
        let reference = panes.iter().rposition(|p| progressive_target(&p.spec.method).is_some()).unwrap_or(panes.len() - 1);
        ViewState {
            orbit: Orbit::from_camera(&base.camera),
            lights: base.lights.clone(),
            selected_light: 0,
            time: base.time,
            base,
            scale: opts.scale.clamp(0.1, 2.0),
            panes,
            reference,
            view: 1,
            next_id: 1,
            dropped: 0,
            changed_at: Instant::now(),
            settle: Duration::from_millis(150),
        }
    }

    /// Marks the view as changed (every pane re-renders, progressive panes from their first rung).
    pub fn touch(&mut self) {
        self.view += 1;
        self.changed_at = Instant::now();
    }

    /// The camera of the current view at the render resolution.
    pub fn camera(&self) -> Camera {
        let b = &self.base.camera;
        let (w, h) = self.resolution();
        Camera { eye: self.orbit.eye(), target: self.orbit.target, up: Vec3::Y, width: w, height: h, ..b.clone() }
    }

    /// Render resolution: the scene camera's size times the scale, at least 16×16.
    pub fn resolution(&self) -> (u32, u32) {
        let b = &self.base.camera;
        let s = |x: u32| ((x as f32 * self.scale).round() as u32).clamp(16, crate::scene::MAX_IMAGE_SIDE);
        (s(b.width), s(b.height))
    }

    /// The frame parameters of the current view.
    pub fn params(&self) -> FrameParams {
        FrameParams { camera: self.camera(), lights: self.lights.clone(), time: self.time }
    }

    /// Back to the scene's camera and lights.
    pub fn reset(&mut self) {
        self.orbit = Orbit::from_camera(&self.base.camera);
        self.lights = self.base.lights.clone();
        self.time = self.base.time;
        self.touch();
    }

    /// Sets a pane's method; the pane re-renders.
    pub fn set_method(&mut self, pane: usize, spec: MethodSpec) {
        if let Some(p) = self.panes.get_mut(pane)
            && p.spec != spec
        {
            p.spec = spec;
            p.requested = None;
            p.error = None;
        }
    }

    pub fn set_display(&mut self, pane: usize, d: Display) {
        if let Some(p) = self.panes.get_mut(pane) {
            p.display = d;
        }
    }

    /// Adds a pane (a copy of the last one's method), up to [`MAX_PANES`].
    pub fn add_pane(&mut self) {
        if self.panes.len() < MAX_PANES {
            let spec = self.panes.last().map(|p| p.spec.clone()).unwrap_or_else(|| MethodSpec::parse("ssv").expect("valid"));
            self.panes.push(Pane::new(spec));
        }
    }

    /// Removes the last pane (one is always left).
    pub fn remove_pane(&mut self) {
        if self.panes.len() > 1 {
            self.panes.pop();
            self.reference = self.reference.min(self.panes.len() - 1);
        }
    }

    /// The light being edited.
    pub fn light_mut(&mut self) -> Option<&mut Light> {
        let i = self.selected_light;
        self.lights.get_mut(i)
    }

    /// What pane `i` should be showing now: (view, samples) — the next rung of a progressive
    /// pane whose last frame is of the current view, else its first rung.
    fn wanted(&self, i: usize) -> (u64, Option<u32>) {
        let p = &self.panes[i];
        match progressive_target(&p.spec.method) {
            None => (self.view, None),
            Some(target) => {
                let rungs = ladder(target);
                let current = p.frame.is_some() && p.frame_view == self.view && p.error.is_none() && p.frame_spec.as_ref() == Some(&p.spec);
                let next = match (current, p.frame_samples) {
                    (true, Some(s)) => rungs.iter().copied().find(|&r| r > s).unwrap_or(s),
                    _ => rungs[0],
                };
                (self.view, Some(next))
            }
        }
    }

    /// Whether pane `i` shows the frame it wants (the last rung for a progressive pane).
    pub fn pane_done(&self, i: usize) -> bool {
        let p = &self.panes[i];
        if p.error.is_some() && p.requested.is_some_and(|r| r.1 == self.view) && !p.in_flight {
            return true;
        }
        let (view, samples) = self.wanted(i);
        p.frame.is_some() && p.frame_spec.as_ref() == Some(&p.spec) && p.frame_view == view && p.frame_samples == samples && !p.in_flight
    }

    /// No pane waits for a frame.
    pub fn idle(&self) -> bool {
        (0..self.panes.len()).all(|i| self.pane_done(i))
    }

    /// Whether a pane that does not refine progressively still waits for its frame.
    pub fn fast_panes_busy(&self) -> bool {
        (0..self.panes.len()).any(|i| progressive_target(&self.panes[i].spec.method).is_none() && !self.pane_done(i))
    }

    /// New jobs for the panes whose wanted frame is neither shown nor requested. A pane with a
    /// job in flight gets a newer one only when the view or method changed (the worker then
    /// drops the older pending job); the next rung of a progressive pane waits for the last,
    /// and a progressive pane waits until the other panes show the current view and the view
    /// has been still for `settle`.
    pub fn jobs(&mut self) -> Vec<Job> {
        let mut out = Vec::new();
        let params = self.params();
        let hold = self.fast_panes_busy() || self.changed_at.elapsed() < self.settle;
        for i in 0..self.panes.len() {
            if self.pane_done(i) {
                continue;
            }
            // A progressive pane waits for the others and for the view to be still: while the
            // view moves, the fast panes get the cores; the reference refines after.
            if hold && progressive_target(&self.panes[i].spec.method).is_some() {
                continue;
            }
            let (view, samples) = self.wanted(i);
            let p = &self.panes[i];
            if p.requested.is_some_and(|r| r.1 == view && r.2 == samples) {
                continue;
            }
            // Errors for this view are final until something changes.
            if p.error.is_some() && p.requested.is_some_and(|r| r.1 == view) {
                continue;
            }
            let method = samples.map_or(p.spec.method.clone(), |n| p.spec.method.with_samples(n));
            let options = RenderOptions { method, vbuffer_bits: p.spec.vbuffer_bits, ..RenderOptions::default() };
            let id = self.next_id;
            self.next_id += 1;
            let p = &mut self.panes[i];
            p.requested = Some((id, view, samples));
            p.in_flight = true;
            out.push(Job { pane: i, id, view, spec: p.spec.clone(), samples, params: params.clone(), options });
        }
        out
    }

    /// Takes a finished job. A result older than the pane's last job is dropped, except that it
    /// is still shown when it is of the pane's method and newer than what the pane shows (a
    /// moving view then keeps updating rather than waiting for a still one).
    pub fn accept(&mut self, r: JobResult) {
        let Some(p) = self.panes.get_mut(r.pane) else { return };
        let latest = p.requested.is_some_and(|q| q.0 == r.id);
        if latest {
            p.in_flight = false;
        }
        if r.spec != p.spec {
            self.dropped += 1;
            return;
        }
        match r.frame {
            Ok(frame) => {
                // Never replace a frame of a newer view (or a later rung of the same view) of
                // the pane's method; a frame of its old method is always replaced.
                let same_spec = p.frame_spec.as_ref() == Some(&r.spec);
                let newer =
                    !same_spec || r.view > p.frame_view || (r.view == p.frame_view && r.samples >= p.frame_samples) || p.frame.is_none();
                if !newer {
                    self.dropped += 1;
                    return;
                }
                {
                    p.frame = Some(frame);
                    p.frame_view = r.view;
                    p.frame_samples = r.samples;
                    p.frame_spec = Some(r.spec);
                    p.frame_time = r.elapsed;
                    p.frames_received += 1;
                    p.error = None;
                }
            }
            Err(e) => {
                if latest {
                    p.error = Some(e);
                }
            }
        }
    }

    /// Error metrics of pane `i` against the reference pane, when both show frames of the same
    /// view and size (`None` otherwise, or for the reference itself).
    pub fn metrics(&self, i: usize) -> Option<Metrics> {
        if i == self.reference {
            return None;
        }
        let (a, b) = (self.panes.get(i)?, self.panes.get(self.reference)?);
        let (fa, fb) = (a.frame.as_ref()?, b.frame.as_ref()?);
        if a.frame_view != b.frame_view || fa.width != fb.width || fa.height != fb.height {
            return None;
        }
        let (va, vb) = (vbuffer_mean(fa)?, vbuffer_mean(fb)?);
        Some(metrics::compare(&vb, &va, &fb.receiver))
    }
}

/// The first light's V-buffer, channel mean (what the report measures), or `None` without lights.
pub fn vbuffer_mean(f: &Frame) -> Option<Vec<f32>> {
    f.vbuffers.first().map(|v| v.iter().map(|c| (c.x + c.y + c.z) / 3.0).collect())
}

/// The error scale of the error displays (the report's).
pub const ERROR_SCALE: f32 = crate::report::heatmap::ERROR_SCALE;

/// |error| in [0, scale] to black → red → yellow → white.
pub fn heat(e: f32, scale: f32) -> [u8; 3] {
    let t = if e.is_nan() { 1.0 } else { (e.abs() / scale).clamp(0.0, 1.0) } * 3.0;
    let c = |x: f32| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    [c(t), c(t - 1.0), c(t - 2.0)]
}

/// The RGBA pixels (row-major, `width × height × 4`) pane `i` shows in its display mode;
/// `None` without a frame, or for an error mode whose reference frame does not match.
pub fn pane_pixels(state: &ViewState, i: usize) -> Option<(u32, u32, Vec<u8>)> {
    let p = state.panes.get(i)?;
    let f = p.frame.as_ref()?;
    let (w, h) = (f.width, f.height);
    let mut px = Vec::with_capacity((w * h * 4) as usize);
    match p.display {
        Display::Shaded => {
            for c in &f.color {
                px.extend_from_slice(&[
                    crate::output::linear_to_srgb8(c.x),
                    crate::output::linear_to_srgb8(c.y),
                    crate::output::linear_to_srgb8(c.z),
                    255,
                ]);
            }
        }
        Display::VBuffer => {
            for v in vbuffer_mean(f).unwrap_or_else(|| vec![1.0; (w * h) as usize]) {
                let g = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
                px.extend_from_slice(&[g, g, g, 255]);
            }
        }
        Display::SignedError | Display::AbsError => {
            let r = state.panes.get(state.reference)?;
            let rf = r.frame.as_ref()?;
            if r.frame_view != p.frame_view || rf.width != w || rf.height != h {
                return None;
            }
            let (tv, rv) = (vbuffer_mean(f)?, vbuffer_mean(rf)?);
            for k in 0..(w * h) as usize {
                if !rf.receiver[k] {
                    let g = crate::report::heatmap::NO_SURFACE;
                    px.extend_from_slice(&[g[0], g[1], g[2], 255]);
                    continue;
                }
                let e = tv[k] - rv[k];
                let c = if p.display == Display::SignedError {
                    crate::report::heatmap::diverging(e, ERROR_SCALE)
                } else {
                    heat(e, ERROR_SCALE)
                };
                // Over a faint grey copy of the image: where the error is 0 the scene shows.
                let lum = crate::output::linear_to_srgb8((f.color[k].x + f.color[k].y + f.color[k].z) / 3.0) as f32;
                let mix = |a: u8| (a as f32 * 0.8 + lum * 0.2).round() as u8;
                px.extend_from_slice(&[mix(c[0]), mix(c[1]), mix(c[2]), 255]);
            }
        }
    }
    Some((w, h, px))
}

/// Per-stage times of a frame, merged by stage name, in order, in milliseconds.
pub fn stage_times(f: &Frame) -> Vec<(String, f64)> {
    let mut out: Vec<(String, f64)> = Vec::new();
    for (name, d) in &f.stats.times {
        let ms = d.as_secs_f64() * 1e3;
        match out.iter_mut().find(|e| &e.0 == name) {
            Some(e) => e.1 += ms,
            None => out.push((name.clone(), ms)),
        }
    }
    out
}

/// A report with the reference V-buffer, the receiver mask and each method's V-buffer.
pub type ViewReport = (crate::report::Report, Vec<f32>, Vec<bool>, Vec<Vec<f32>>);

/// The comparison report of the current view, as `penumbra compare` writes it: the reference
/// pane's frame is the reference, every other pane with a frame of the same view one method
/// (one run: its frame's own time). Returns the report and what [`crate::report::write_all`]
/// takes besides it: the reference V-buffer, the receiver mask and each method's V-buffer.
pub fn report(state: &ViewState, scene_name: &str) -> Option<ViewReport> {
    use crate::report::{MethodResult, Report, StatsSummary, file_stem};
    let r = state.panes.get(state.reference)?;
    let rf = r.frame.as_ref()?;
    let ref_v = vbuffer_mean(rf)?;
    let ref_lum = metrics::luminance(&rf.color);
    let setup = |f: &Frame| {
        let v: Vec<f64> =
            f.stats.times.iter().filter(|(n, _)| n == "setup" || n == "prepare").map(|(_, d)| d.as_secs_f64() * 1e3).collect();
        (!v.is_empty()).then(|| v.iter().sum())
    };
    let (mut methods, mut vs) = (Vec::new(), Vec::new());
    for (i, p) in state.panes.iter().enumerate() {
        let Some(f) = p.frame.as_ref() else { continue };
        if i == state.reference || p.frame_view != r.frame_view || f.width != rf.width || f.height != rf.height {
            continue;
        }
        let v = vbuffer_mean(f)?;
        let name = p.frame_spec.as_ref().unwrap_or(&p.spec).label();
        let ms = p.frame_time.as_secs_f64() * 1e3;
        methods.push(MethodResult {
            method: name.split(':').next().unwrap_or("").to_string(),
            samples: progressive_target(&p.spec.method).and(p.frame_samples),
            median_ms: ms,
            min_ms: ms,
            setup_ms: setup(f),
            times_ms: vec![ms],
            vbuffer: metrics::compare(&ref_v, &v, &rf.receiver),
            image: metrics::compare(&ref_lum, &metrics::luminance(&f.color), &rf.receiver),
            stats: StatsSummary::of(f),
            v_png: format!("{}_v.png", file_stem(&name)),
            err_png: format!("{}_err.png", file_stem(&name)),
            name,
        });
        vs.push(v);
    }
    let ref_name = match (progressive_target(&r.spec.method), r.frame_samples) {
        (Some(_), Some(n)) => r.spec.method.with_samples(n).label(),
        _ => r.spec.label(),
    };
    let report = Report {
        machine: crate::report::Machine::current(),
        scene: format!("{scene_name} (viewer: camera and lights as shown)"),
        width: rf.width,
        height: rf.height,
        runs: 1,
        reference_v_png: format!("reference_{}_v.png", file_stem(&ref_name)),
        reference: ref_name,
        reference_ms: r.frame_time.as_secs_f64() * 1e3,
        reference_setup_ms: setup(rf),
        reference_cached: None,
        error_scale: ERROR_SCALE,
        methods,
    };
    Some((report, ref_v, rf.receiver.clone(), vs))
}

/// What the algorithm overlays draw (the paper's Figure 6), in world space: the silhouette
/// edges of the casters seen from a light's centre, and their hard shadow quads' outlines (each
/// edge's endpoints extended away from the light centre by `reach`).
#[derive(Clone, Debug, Default)]
pub struct Overlay {
    pub silhouette: Vec<[Vec3; 2]>,
    pub quad_sides: Vec<[Vec3; 2]>,
    /// The wedges' side edges: from each edge endpoint away from the two points of the light
    /// that the wedge's front and back planes touch (§3.1, without the moved vertex).
    pub wedge_sides: Vec<[Vec3; 2]>,
}

/// The overlay of light `li` for a frame, from the prepared scene's (cached) adjacency.
pub fn overlay(renderer: &crate::pipeline::Renderer, p: &FrameParams, li: usize) -> Overlay {
    let Some(light) = p.lights.get(li) else { return Overlay::default() };
    let scene = renderer.scene();
    let adjacency = renderer.caster_adjacency();
    let sil = crate::silhouette::find(scene, adjacency, light.center, p.camera.eye);
    let bounds = scene.bounds();
    let reach = bounds.diagonal().max(1.0) * 2.0;
    let mut o = Overlay::default();
    // Quad sides of at most ~300 edges (every k-th), so the image stays visible under them.
    let step = sil.edges.len().div_ceil(300).max(1);
    for (k, e) in sil.edges.iter().enumerate() {
        o.silhouette.push([e.e0, e.e1]);
        if k % step != 0 {
            continue;
        }
        // To the bottom of the scene (the ground, where there is one), else `reach`.
        let ray = |v: Vec3, from: Vec3| {
            let d = (v - from).normalize_or_zero();
            let t = if d.y < -1e-6 { ((bounds.min.y - v.y) / d.y).clamp(0.0, reach) } else { reach };
            [v, v + d * t]
        };
        for v in [e.e0, e.e1] {
            o.quad_sides.push(ray(v, light.center));
        }
        // The light points extreme on either side of the plane through the edge and the light
        // centre: the front and back planes of the wedge touch the light there.
        let n = (e.e0 - light.center).cross(e.e1 - light.center).normalize_or_zero();
        let (front, back) = match light.shape {
            LightShape::Sphere { radius } => (light.center + n * radius, light.center - n * radius),
            LightShape::Rect { u, v } => {
                let corners = [-0.5f32, 0.5].into_iter().flat_map(|a| [-0.5f32, 0.5].map(|b| light.center + u * a + v * b));
                let (mut hi, mut lo) = (light.center, light.center);
                for c in corners {
                    if (c - light.center).dot(n) > (hi - light.center).dot(n) {
                        hi = c;
                    }
                    if (c - light.center).dot(n) < (lo - light.center).dot(n) {
                        lo = c;
                    }
                }
                (hi, lo)
            }
        };
        for v in [e.e0, e.e1] {
            o.wedge_sides.push(ray(v, front));
            o.wedge_sides.push(ray(v, back));
        }
    }
    o
}

/// A world segment clipped to the camera's near plane and projected to continuous pixels.
pub fn project_segment(c: &Camera, a: Vec3, b: Vec3) -> Option<[(f32, f32); 2]> {
    let basis = Basis::new(c.eye, c.target, c.up);
    let near = c.near.max(1e-3);
    let (za, zb) = ((a - c.eye).dot(basis.forward), (b - c.eye).dot(basis.forward));
    if za < near && zb < near {
        return None;
    }
    let cut = |p: Vec3, zp: f32, q: Vec3, zq: f32| if zp < near { q + (p - q) * ((zq - near) / (zq - zp)) } else { p };
    let (a2, b2) = (cut(a, za, b, zb), cut(b, zb, a, za));
    Some([project(c, a2)?, project(c, b2)?])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orbit_round_trips_the_scene_camera() {
        let c = Camera::default();
        let o = Orbit::from_camera(&c);
        assert!((o.eye() - c.eye).length() < 1e-4, "{:?} vs {:?}", o.eye(), c.eye);
    }

    #[test]
    fn project_and_pixel_ray_agree() {
        let c = Camera { width: 320, height: 200, ..Camera::default() };
        let p = Vec3::new(0.3, 0.2, -0.5);
        let (x, y) = project(&c, p).unwrap();
        let (o, d) = pixel_ray(&c, x, y);
        let t = (p - o).dot(d) / d.length_squared();
        assert!((o + t * d - p).length() < 1e-4);
        // The target is at the image centre.
        let (cx, cy) = project(&c, c.target).unwrap();
        assert!((cx - 160.0).abs() < 1e-3 && (cy - 100.0).abs() < 1e-3);
    }

    #[test]
    fn ladder_ends_at_the_target() {
        assert_eq!(ladder(256), vec![1, 4, 16, 64, 256]);
        assert_eq!(ladder(100), vec![1, 4, 16, 64, 100]);
        assert_eq!(ladder(1), vec![1]);
    }
}
