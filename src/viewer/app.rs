//! The viewer's window contents (egui): takes user input (drags, scrolls, keys, sliders, menus,
//! dropped files) and the worker's finished frames, produces the panes side by side with their
//! images, light gizmo, colour bar, per-pass time bars and error numbers, plus the light panel,
//! help overlay and open dialog. The logic lives in [`super::state`]; this module only draws
//! it and turns input into state edits. [`ViewerApp::ui`] takes a plain `egui::Ui`, so tests
//! drive it headless (egui_kittest) the same way eframe drives the real window.

use super::state::{self, Display, Job, METHOD_CHOICES, ViewOptions, ViewState};
use super::worker::{Notify, Worker};
use crate::pipeline::{MethodSpec, Renderer};
use crate::scene::{LightShape, Scene};
use egui::{Color32, ColorImage, Key, PointerButton, Pos2, Rect, Sense, Stroke, TextureHandle, TextureOptions, Vec2};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

/// The keyboard shortcuts (the help overlay lists these).
pub const SHORTCUTS: [(&str, &str); 14] = [
    ("drag", "orbit the camera"),
    ("right / middle drag, shift+drag", "pan"),
    ("scroll", "zoom"),
    ("drag the yellow light outline", "move the light (ctrl: up/down)"),
    ("R", "reset camera and light"),
    ("D", "next display mode of the pane under the pointer"),
    ("+ / -", "add / remove a pane"),
    ("arrow keys", "orbit"),
    ("O", "open a scene or mesh (or drop a file on the window)"),
    ("S", "save a screenshot of the window (PNG)"),
    ("P", "save each pane's image (PNG)"),
    ("E", "export the comparison report of the view to penumbra-view-report/"),
    ("F1 / H", "this help"),
    ("Esc", "close help, dialogs and messages"),
];

/// Pane images: magnified with nearest-neighbour (rendered pixels stay visible for comparing),
/// minified linearly.
const PANE_TEXTURE: TextureOptions = TextureOptions { magnification: egui::TextureFilter::Nearest, ..TextureOptions::LINEAR };

/// What a pane texture shows: (pane frames received, reference frames received, reference
/// pane, display mode).
type TextureKey = (u64, u64, usize, Display);

/// What the current drag in a pane does.
#[derive(Clone, Copy, Debug, PartialEq)]
enum DragMode {
    Orbit,
    Pan,
    /// Moving the light: `true` moves it vertically.
    Light(bool),
}

/// A loaded scene with its prepared renderer and the worker rendering it.
struct Loaded {
    worker: Worker,
    name: String,
}

/// The viewer application.
pub struct ViewerApp {
    pub state: ViewState,
    loaded: Loaded,
    /// Per pane: the texture and the key of what it shows (pane frames, reference frames, display).
    textures: Vec<Option<(TextureHandle, TextureKey)>>,
    /// Error of the last open attempt, shown in the window until dismissed.
    pub load_error: Option<String>,
    pub show_help: bool,
    /// The open dialog's path text while it is open.
    pub open_dialog: Option<String>,
    /// Per pane: the method text field.
    method_text: Vec<String>,
    /// The last message (screenshot saved, ...).
    pub message: Option<String>,
    drag: Option<DragMode>,
    /// Set on the first frame: the worker's repaint hook reads it.
    ctx_slot: Arc<OnceLock<egui::Context>>,
    /// Window screenshot: where to write it, and whether to close the window after.
    screenshot: Option<(PathBuf, bool)>,
    screenshot_done: Arc<Mutex<Option<String>>>,
    /// Write a window screenshot here once every pane is idle, then close (`--screenshot`).
    pub screenshot_when_idle: Option<PathBuf>,
    /// Seconds of `time` a video light has played (advanced while `play` is on).
    pub play: bool,
    /// Algorithm overlays: the selected light's silhouette edges and shadow quad outlines.
    pub show_silhouette: bool,
    pub show_quads: bool,
    pub show_wedges: bool,
    /// The overlay for (view, light).
    overlay: Option<(u64, usize, state::Overlay)>,
}

impl ViewerApp {
    /// The viewer on `scene` (named `name` in the title bar).
    pub fn new(scene: &Scene, name: &str, opts: ViewOptions) -> crate::Result<ViewerApp> {
        let ctx_slot: Arc<OnceLock<egui::Context>> = Arc::new(OnceLock::new());
        let loaded = load(scene, name, &ctx_slot)?;
        let state = ViewState::new(loaded.worker.renderer().params(), &opts);
        let overlays = opts.overlays;
        let n = state.panes.len();
        Ok(ViewerApp {
            method_text: state.panes.iter().map(|p| p.label()).collect(),
            state,
            loaded,
            textures: vec![None; n],
            load_error: None,
            show_help: false,
            open_dialog: None,
            message: None,
            drag: None,
            ctx_slot,
            screenshot: None,
            screenshot_done: Arc::new(Mutex::new(None)),
            screenshot_when_idle: None,
            play: false,
            show_silhouette: overlays,
            show_quads: overlays,
            show_wedges: overlays,
            overlay: None,
        })
    }

    /// The name of the scene shown.
    pub fn scene_name(&self) -> &str {
        &self.loaded.name
    }

    /// The prepared renderer of the scene shown (shared by the render threads).
    pub fn renderer(&self) -> &Arc<Renderer> {
        self.loaded.worker.renderer()
    }

    /// Whether every pane shows its final frame and nothing is rendering.
    pub fn idle(&self) -> bool {
        self.state.idle() && !self.loaded.worker.busy()
    }

    /// Sends the state's new jobs to the worker and takes its finished frames.
    pub fn pump(&mut self) {
        for r in self.loaded.worker.poll() {
            self.state.accept(r);
        }
        let jobs: Vec<Job> = self.state.jobs();
        for j in jobs {
            self.loaded.worker.submit(j);
        }
    }

    /// Blocks until a finished frame arrives (or `timeout`), then pumps: for tests and the
    /// headless orbit measurement.
    pub fn wait_and_pump(&mut self, timeout: Duration) {
        if let Some(r) = self.loaded.worker.wait(timeout) {
            self.state.accept(r);
        }
        self.pump();
    }

    /// Opens a scene (`.toml`) or a mesh (`.obj`, `.gltf`, `.glb`: shown on a ground plane under
    /// a light). On failure the current scene stays and the error is kept in `load_error`.
    pub fn open(&mut self, path: &Path) {
        match load_path(path).and_then(|s| {
            let name = path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
            load(&s, &name, &self.ctx_slot)
        }) {
            Ok(loaded) => {
                self.loaded = loaded;
                let methods: Vec<MethodSpec> = self.state.panes.iter().map(|p| p.spec.clone()).collect();
                let displays: Vec<Display> = self.state.panes.iter().map(|p| p.display).collect();
                let reference = self.state.reference;
                let opts = ViewOptions { methods, scale: self.state.scale, displays, ..ViewOptions::default() };
                self.state = ViewState::new(self.loaded.worker.renderer().params(), &opts);
                self.state.reference = reference.min(self.state.panes.len() - 1);
                self.textures = vec![None; self.state.panes.len()];
                self.overlay = None;
                self.load_error = None;
                self.message = Some(format!("opened {}", path.display()));
            }
            Err(e) => self.load_error = Some(e.to_string()),
        }
    }

    /// The window contents for one frame.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        let _ = self.ctx_slot.set(ctx.clone());
        self.pump();
        self.handle_files(&ctx);
        self.handle_keys(&ctx);
        if self.play && self.state.lights.iter().any(|l| l.video.is_some()) {
            self.state.time += ctx.input(|i| i.stable_dt) as f64;
            self.state.touch();
        }

        egui::Panel::top("toolbar").show(ui, |ui| self.toolbar(ui));
        egui::Panel::left("light").resizable(false).default_size(210.0).show(ui, |ui| self.light_panel(ui));
        let status = egui::Panel::bottom("status").show(ui, |ui| self.status_bar(ui)).response.rect;
        ui.ctx().data_mut(|d| d.insert_temp(egui::Id::unique("status_rect"), status));
        egui::CentralPanel::default().show(ui, |ui| self.panes(ui));

        self.overlays(&ctx);
        self.pump();
        if !self.idle() {
            // Frames are on their way: the worker's hook repaints when one lands; this keeps
            // the spinners turning.
            ctx.request_repaint_after(Duration::from_millis(50));
        }
        if let Some(path) = self.screenshot_when_idle.clone()
            && self.idle()
            && self.screenshot.is_none()
        {
            self.screenshot_when_idle = None;
            self.request_screenshot(&ctx, path, true);
        }
        if let Some(msg) = self.screenshot_done.lock().ok().and_then(|mut m| m.take()) {
            self.message = Some(msg);
        }
    }

    fn handle_files(&mut self, ctx: &egui::Context) {
        let dropped: Vec<PathBuf> = ctx.input(|i| i.raw.dropped_files.iter().map(|f| f.path().to_path_buf()).collect());
        if let Some(p) = dropped.last() {
            self.open(p);
        }
    }

    fn handle_keys(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            if ctx.input(|i| i.key_pressed(Key::Escape)) {
                self.open_dialog = None;
            }
            return;
        }
        let pressed = |k: Key| ctx.input(|i| i.key_pressed(k));
        if pressed(Key::F1) || pressed(Key::H) {
            self.show_help = !self.show_help;
        }
        if pressed(Key::Escape) {
            self.show_help = false;
            self.open_dialog = None;
            self.load_error = None;
            self.message = None;
        }
        if pressed(Key::R) {
            self.state.reset();
        }
        if pressed(Key::Plus) || pressed(Key::Equals) {
            self.add_pane();
        }
        if pressed(Key::Minus) {
            self.remove_pane();
        }
        if pressed(Key::O) {
            self.open_dialog = Some(String::new());
        }
        if pressed(Key::D) {
            let i = self.hovered_pane(ctx).unwrap_or(0);
            if let Some(p) = self.state.panes.get(i) {
                let d = p.display.next();
                self.state.set_display(i, d);
            }
        }
        if pressed(Key::S) {
            self.request_screenshot(ctx, PathBuf::from("penumbra-view.png"), false);
        }
        if pressed(Key::P) {
            self.save_panes();
        }
        if pressed(Key::E) {
            self.export_report(Path::new("penumbra-view-report"));
        }
        let (mut dx, mut dy) = (0.0, 0.0);
        if ctx.input(|i| i.key_down(Key::ArrowLeft)) {
            dx -= 8.0;
        }
        if ctx.input(|i| i.key_down(Key::ArrowRight)) {
            dx += 8.0;
        }
        if ctx.input(|i| i.key_down(Key::ArrowUp)) {
            dy -= 8.0;
        }
        if ctx.input(|i| i.key_down(Key::ArrowDown)) {
            dy += 8.0;
        }
        if dx != 0.0 || dy != 0.0 {
            self.state.orbit.rotate(dx, dy);
            self.state.touch();
        }
    }

    fn hovered_pane(&self, ctx: &egui::Context) -> Option<usize> {
        let pos = ctx.input(|i| i.pointer.hover_pos())?;
        let rects: Vec<Rect> = ctx.data(|d| d.get_temp(egui::Id::unique("pane_rects"))).unwrap_or_default();
        rects.iter().position(|r| r.contains(pos))
    }

    fn add_pane(&mut self) {
        self.state.add_pane();
        self.sync_panes();
    }

    fn remove_pane(&mut self) {
        self.state.remove_pane();
        self.sync_panes();
    }

    fn sync_panes(&mut self) {
        let n = self.state.panes.len();
        self.textures.resize(n, None);
        self.method_text = self.state.panes.iter().map(|p| p.label()).collect();
    }

    /// Writes a PNG of the whole window (the next frame's pixels) to `path`.
    fn request_screenshot(&mut self, ctx: &egui::Context, path: PathBuf, then_close: bool) {
        self.screenshot = Some((path.clone(), then_close));
        let done = self.screenshot_done.clone();
        let ctx2 = ctx.clone();
        ctx.request_screenshot(move |img| {
            let [w, h] = img.size;
            let bytes: Vec<u8> = img.pixels.iter().flat_map(|c| c.to_array()).collect();
            let msg =
                match image::save_buffer_with_format(&path, &bytes, w as u32, h as u32, image::ColorType::Rgba8, image::ImageFormat::Png) {
                    Ok(()) => format!("saved {}", path.display()),
                    Err(e) => format!("cannot write {}: {e}", path.display()),
                };
            eprintln!("penumbra view: {msg}");
            if let Ok(mut m) = done.lock() {
                *m = Some(msg);
            }
            if then_close {
                ctx2.send_viewport_cmd(egui::ViewportCommand::Close);
            }
            ctx2.request_repaint();
        });
        ctx.request_repaint();
    }

    /// Writes each pane's image as shown (its display mode) to `penumbra-pane<i>-<method>.png`.
    pub fn save_panes(&mut self) -> Vec<PathBuf> {
        let mut saved = Vec::new();
        for i in 0..self.state.panes.len() {
            if let Some((w, h, px)) = state::pane_pixels(&self.state, i) {
                let path = PathBuf::from(format!("penumbra-pane{i}-{}.png", crate::report::file_stem(&self.state.panes[i].label())));
                match image::save_buffer_with_format(&path, &px, w, h, image::ColorType::Rgba8, image::ImageFormat::Png) {
                    Ok(()) => saved.push(path),
                    Err(e) => self.message = Some(format!("cannot write {}: {e}", path.display())),
                }
            }
        }
        if !saved.is_empty() {
            self.message = Some(format!("saved {}", saved.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")));
        }
        saved
    }

    /// Writes the `penumbra compare` report of the current view (the reference pane against the
    /// others) into `dir`; returns the path of report.md.
    pub fn export_report(&mut self, dir: &Path) -> Option<PathBuf> {
        let Some((report, ref_v, mask, vs)) = state::report(&self.state, &self.loaded.name) else {
            self.message = Some("no report yet: the reference pane has no frame".into());
            return None;
        };
        let r = std::fs::create_dir_all(dir)
            .map_err(|e| crate::Error::io(dir, e))
            .and_then(|()| crate::report::write_all(dir, &report, &ref_v, &mask, &vs));
        match r {
            Ok(()) => {
                let md = dir.join("report.md");
                self.message = Some(format!("wrote {}", md.display()));
                Some(md)
            }
            Err(e) => {
                self.message = Some(e.to_string());
                None
            }
        }
    }

    fn toolbar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.strong(format!("penumbra view — {}", self.loaded.name));
            ui.separator();
            if ui.button("Open…").on_hover_text("open a scene or mesh (O)").clicked() {
                self.open_dialog = Some(String::new());
            }
            if ui.button("Reset view").on_hover_text("camera and light back to the scene's (R)").clicked() {
                self.state.reset();
            }
            ui.separator();
            ui.label(format!("panes: {}", self.state.panes.len()));
            if ui.add_enabled(self.state.panes.len() > 1, egui::Button::new("−")).on_hover_text("remove a pane (-)").clicked() {
                self.remove_pane();
            }
            if ui.add_enabled(self.state.panes.len() < state::MAX_PANES, egui::Button::new("+")).on_hover_text("add a pane (+)").clicked() {
                self.add_pane();
            }
            ui.separator();
            let mut scale = self.state.scale;
            let (w, h) = self.state.resolution();
            if ui.add(egui::Slider::new(&mut scale, 0.25..=2.0).step_by(0.05).text(format!("resolution {w}×{h}"))).changed() {
                self.state.scale = scale;
                self.state.touch();
            }
            ui.separator();
            if ui.button("Screenshot").on_hover_text("save the window as penumbra-view.png (S)").clicked() {
                let ctx = ui.ctx().clone();
                self.request_screenshot(&ctx, PathBuf::from("penumbra-view.png"), false);
            }
            if ui.button("Save panes").on_hover_text("save each pane's image (P)").clicked() {
                self.save_panes();
            }
            if ui.button("Export report").on_hover_text("the comparison report of this view, to penumbra-view-report/ (E)").clicked() {
                self.export_report(Path::new("penumbra-view-report"));
            }
            if ui.button("Help").on_hover_text("keyboard shortcuts (F1)").clicked() {
                self.show_help = !self.show_help;
            }
        });
    }

    fn light_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Light");
        let n = self.state.lights.len();
        if n == 0 {
            ui.label("the scene has no light");
            return;
        }
        if n > 1 {
            let mut sel = self.state.selected_light;
            egui::ComboBox::from_label("light").selected_text(format!("light {sel}")).show_ui(ui, |ui| {
                for i in 0..n {
                    ui.selectable_value(&mut sel, i, format!("light {i}"));
                }
            });
            self.state.selected_light = sel.min(n - 1);
        }
        let mut changed = false;
        let Some(light) = self.state.light_mut() else { return };
        let mut sphere = matches!(light.shape, LightShape::Sphere { .. });
        ui.horizontal(|ui| {
            ui.label("kind");
            changed |= ui.radio_value(&mut sphere, false, "rect").changed();
            changed |= ui.radio_value(&mut sphere, true, "sphere").changed();
        });
        state::set_light_sphere(light, sphere);
        let mut size = state::light_size(light);
        let size_label = if sphere { "radius" } else { "size (|u|)" };
        if ui.add(egui::Slider::new(&mut size, 0.01..=4.0).logarithmic(true).text(size_label)).changed() {
            state::set_light_size(light, size);
            changed = true;
        }
        changed |= ui.add(egui::Slider::new(&mut light.intensity, 0.0..=4.0).text("intensity")).changed();
        ui.label("centre");
        for (axis, v) in ["x", "y", "z"].iter().zip([&mut light.center.x, &mut light.center.y, &mut light.center.z]) {
            changed |= ui.add(egui::Slider::new(v, -10.0..=10.0).text(*axis)).changed();
        }
        let has_video = light.video.is_some();
        if changed {
            self.state.touch();
        }
        if has_video {
            ui.checkbox(&mut self.play, "play the video light");
            ui.label(format!("t = {:.2} s", self.state.time));
        }
        ui.separator();
        ui.heading("Overlays");
        ui.checkbox(&mut self.show_silhouette, "silhouette edges");
        ui.checkbox(&mut self.show_quads, "shadow quad outlines");
        ui.checkbox(&mut self.show_wedges, "wedge outlines");
        ui.separator();
        ui.heading("Reference");
        let mut r = self.state.reference;
        egui::ComboBox::from_label("errors against").selected_text(format!("pane {} ({})", r + 1, self.state.panes[r].label())).show_ui(
            ui,
            |ui| {
                for (i, p) in self.state.panes.iter().enumerate() {
                    ui.selectable_value(&mut r, i, format!("pane {} ({})", i + 1, p.label()));
                }
            },
        );
        self.state.reference = r;
        ui.separator();
        ui.small("drag: orbit · right drag: pan · scroll: zoom · F1: help");
    }

    fn status_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let busy = !self.idle();
            if busy {
                ui.spinner();
                ui.label("rendering");
            } else {
                ui.label("idle");
            }
            ui.separator();
            ui.label(format!("stale requests dropped: {}", self.loaded.worker.dropped() + self.state.dropped));
            if let Some(m) = &self.message {
                ui.separator();
                ui.label(m);
            }
        });
    }

    fn panes(&mut self, ui: &mut egui::Ui) {
        let n = self.state.panes.len();
        let mut rects = vec![Rect::NOTHING; n];
        ui.columns(n, |cols| {
            for (i, col) in cols.iter_mut().enumerate() {
                rects[i] = self.pane(col, i);
            }
        });
        ui.ctx().data_mut(|d| d.insert_temp(egui::Id::unique("pane_rects"), rects));
    }

    /// One pane; returns the rect of its image.
    fn pane(&mut self, ui: &mut egui::Ui, i: usize) -> Rect {
        ui.push_id(i, |ui| {
            // Method: a menu of common methods and a text field for any method string; then the
            // display. One row that wraps where the pane is narrow.
            ui.horizontal_wrapped(|ui| {
                let current = self.state.panes[i].label();
                let mut chosen: Option<String> = None;
                egui::ComboBox::from_label(format!("pane {} method", i + 1)).width(96.0).selected_text(&current).show_ui(ui, |ui| {
                    for m in METHOD_CHOICES {
                        if ui.selectable_label(current == m, m).clicked() {
                            chosen = Some(m.to_string());
                        }
                    }
                });
                if let Some(m) = chosen {
                    self.method_text[i] = m.clone();
                    self.set_method_text(i, &m);
                }
                let label = ui.label("or type:");
                let r = ui.add(egui::TextEdit::singleline(&mut self.method_text[i]).desired_width(96.0)).labelled_by(label.id);
                if r.lost_focus() && ui.input(|inp| inp.key_pressed(Key::Enter)) {
                    let t = self.method_text[i].clone();
                    self.set_method_text(i, &t);
                }
                let mut d = self.state.panes[i].display;
                egui::ComboBox::from_label(format!("pane {} display", i + 1)).width(96.0).selected_text(d.label()).show_ui(ui, |ui| {
                    for m in Display::ALL {
                        ui.selectable_value(&mut d, m, m.label());
                    }
                });
                self.state.set_display(i, d);
            });
            self.pane_image(ui, i)
        })
        .inner
    }

    fn set_method_text(&mut self, i: usize, text: &str) {
        match MethodSpec::parse(text) {
            Ok(spec) => {
                self.state.set_method(i, spec);
                self.state.panes[i].error = None;
            }
            Err(e) => self.state.panes[i].error = Some(e),
        }
    }

    fn texture(&mut self, ctx: &egui::Context, i: usize) -> Option<TextureHandle> {
        let p = &self.state.panes[i];
        let r = &self.state.panes[self.state.reference];
        let key = (p.frames_received, if p.display.is_error() { r.frames_received } else { 0 }, self.state.reference, p.display);
        if let Some(Some((t, k))) = self.textures.get(i)
            && *k == key
        {
            return Some(t.clone());
        }
        let (w, h, px) = state::pane_pixels(&self.state, i)?;
        let img = ColorImage::from_rgba_unmultiplied([w as usize, h as usize], &px);
        let tex = match self.textures.get_mut(i).and_then(|t| t.take()) {
            Some((mut t, _)) => {
                t.set(img, PANE_TEXTURE);
                t
            }
            None => ctx.load_texture(format!("pane{i}"), img, PANE_TEXTURE),
        };
        self.textures[i] = Some((tex.clone(), key));
        Some(tex)
    }

    fn pane_image(&mut self, ui: &mut egui::Ui, i: usize) -> Rect {
        let (w, h) = self.state.resolution();
        let avail = ui.available_width().max(32.0);
        let size = Vec2::new(avail, avail * h as f32 / w as f32);
        let (rect, resp) = ui.allocate_exact_size(size, Sense::click_and_drag());
        let painter = ui.painter_at(rect);
        let ctx = ui.ctx().clone();
        match self.texture(&ctx, i) {
            Some(t) => {
                painter.image(t.id(), rect, Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)), Color32::WHITE);
            }
            None => {
                painter.rect_filled(rect, 0.0, Color32::from_gray(30));
                let text = if self.state.panes[i].display.is_error() && self.state.panes[i].frame.is_some() {
                    "waiting for the reference pane"
                } else {
                    "rendering…"
                };
                painter.text(rect.center(), egui::Align2::CENTER_CENTER, text, egui::FontId::proportional(14.0), Color32::LIGHT_GRAY);
            }
        }
        if self.show_silhouette || self.show_quads || self.show_wedges {
            self.draw_overlay(&painter, rect);
        }
        self.gizmo(&painter, rect);
        self.pane_input(ui, &resp, rect);

        if !self.state.pane_done(i) {
            let c = rect.right_top() + Vec2::new(-14.0, 14.0);
            painter.circle_filled(c, 9.0, Color32::from_black_alpha(160));
            let t = ui.input(|inp| inp.time) as f32;
            let a = t * 6.0;
            painter.line_segment([c, c + 7.0 * Vec2::new(a.cos(), a.sin())], Stroke::new(2.0, Color32::WHITE));
        }
        let stats = ui.scope(|ui| self.pane_numbers(ui, i)).response.rect;
        ui.ctx().data_mut(|d| {
            let v: &mut Vec<Rect> = d.get_temp_mut_or_default(egui::Id::unique("pane_stats_rects"));
            v.truncate(i);
            v.push(stats);
        });
        rect
    }

    /// A pane's numbers: method, samples, frame time, pass times, errors against the reference.
    fn pane_numbers(&self, ui: &mut egui::Ui, i: usize) {
        let p = &self.state.panes[i];
        let mut line = p.label();
        if let Some(s) = p.frame_samples {
            let target = state::progressive_target(&p.spec.method).unwrap_or(s);
            line += &format!(" · {s}/{target} samples");
        }
        if p.frame.is_some() {
            line += &format!(" · {:.1} ms", p.frame_time.as_secs_f64() * 1e3);
        }
        if i == self.state.reference {
            line += " · reference";
        }
        ui.add(egui::Label::new(line).wrap());
        if let Some(e) = &p.error {
            ui.colored_label(Color32::from_rgb(255, 110, 110), e);
        }
        if p.display.is_error() {
            colour_bar(ui, p.display);
        }
        if let Some(f) = &p.frame {
            time_bars(ui, &state::stage_times(f));
        }
        if let Some(m) = self.state.metrics(i) {
            ui.add(
                egui::Label::new(format!(
                    "vs pane {}: MAE {:.4} · penumbra MAE {:.4} · max {:.3}",
                    self.state.reference + 1,
                    m.mae,
                    m.penumbra_mae,
                    m.max_abs
                ))
                .wrap(),
            );
        }
    }

    /// Silhouette edges (orange), shadow quad sides (cyan) and wedge sides (magenta) of the
    /// selected light.
    fn draw_overlay(&mut self, painter: &egui::Painter, rect: Rect) {
        let (view, li) = (self.state.view, self.state.selected_light);
        if !self.overlay.as_ref().is_some_and(|o| o.0 == view && o.1 == li) {
            let o = state::overlay(self.loaded.worker.renderer(), &self.state.params(), li);
            self.overlay = Some((view, li, o));
        }
        let Some((_, _, o)) = &self.overlay else { return };
        let cam = self.state.camera();
        let to_screen =
            |(x, y): (f32, f32)| rect.min + Vec2::new(x / cam.width as f32 * rect.width(), y / cam.height as f32 * rect.height());
        // At most this many segments per kind (a 70k-triangle mesh has a few thousand edges).
        const MAX_LINES: usize = 20_000;
        if self.show_quads {
            for [a, b] in o.quad_sides.iter().take(MAX_LINES) {
                if let Some([p, q]) = state::project_segment(&cam, *a, *b) {
                    painter.line_segment([to_screen(p), to_screen(q)], Stroke::new(0.8, Color32::from_rgba_unmultiplied(60, 200, 240, 90)));
                }
            }
        }
        if self.show_wedges {
            for [a, b] in o.wedge_sides.iter().take(MAX_LINES) {
                if let Some([p, q]) = state::project_segment(&cam, *a, *b) {
                    painter.line_segment([to_screen(p), to_screen(q)], Stroke::new(0.8, Color32::from_rgba_unmultiplied(240, 90, 220, 90)));
                }
            }
        }
        if self.show_silhouette {
            for [a, b] in o.silhouette.iter().take(MAX_LINES) {
                if let Some([p, q]) = state::project_segment(&cam, *a, *b) {
                    painter.line_segment([to_screen(p), to_screen(q)], Stroke::new(1.2, Color32::from_rgb(255, 150, 40)));
                }
            }
        }
    }

    /// The light's outline and centre projected into a pane's image rect.
    fn gizmo(&self, painter: &egui::Painter, rect: Rect) {
        let cam = self.state.camera();
        let to_screen = |p: glam::Vec3| {
            state::project(&cam, p)
                .map(|(x, y)| rect.min + Vec2::new(x / cam.width as f32 * rect.width(), y / cam.height as f32 * rect.height()))
        };
        for (li, l) in self.state.lights.iter().enumerate() {
            let colour = if li == self.state.selected_light { Color32::YELLOW } else { Color32::from_rgb(160, 160, 60) };
            let pts: Vec<Pos2> = state::light_outline(l).into_iter().filter_map(to_screen).collect();
            for k in 0..pts.len() {
                painter.line_segment([pts[k], pts[(k + 1) % pts.len()]], Stroke::new(1.5, colour));
            }
            if let Some(c) = to_screen(l.center) {
                painter.circle_stroke(c, 5.0, Stroke::new(1.5, colour));
            }
        }
    }

    fn pane_input(&mut self, ui: &egui::Ui, resp: &egui::Response, rect: Rect) {
        let cam = self.state.camera();
        let px_scale = cam.width as f32 / rect.width().max(1.0);
        if resp.drag_started() {
            let shift = ui.input(|i| i.modifiers.shift);
            let ctrl = ui.input(|i| i.modifiers.ctrl || i.modifiers.command);
            let pos = resp.interact_pointer_pos();
            let near_light = pos.is_some_and(|pos| {
                self.state.lights.get(self.state.selected_light).and_then(|l| state::project(&cam, l.center)).is_some_and(|(x, y)| {
                    let c = rect.min + Vec2::new(x, y) / px_scale;
                    c.distance(pos) < 14.0
                })
            });
            self.drag = Some(if near_light && resp.dragged_by(PointerButton::Primary) {
                DragMode::Light(ctrl)
            } else if shift || resp.dragged_by(PointerButton::Secondary) || resp.dragged_by(PointerButton::Middle) {
                DragMode::Pan
            } else {
                DragMode::Orbit
            });
        }
        if resp.dragged() {
            let d = resp.drag_delta();
            if d != Vec2::ZERO {
                match self.drag.unwrap_or(DragMode::Orbit) {
                    DragMode::Orbit => self.state.orbit.rotate(d.x, d.y),
                    DragMode::Pan => self.state.orbit.pan(d.x * px_scale, d.y * px_scale, cam.height as f32, cam.fov_y),
                    DragMode::Light(vertical) => {
                        if let Some(pos) = resp.interact_pointer_pos() {
                            let (px, py) = ((pos.x - rect.min.x) * px_scale, (pos.y - rect.min.y) * px_scale);
                            let i = self.state.selected_light;
                            let (o, dir) = state::pixel_ray(&cam, px, py);
                            if let Some(l) = self.state.lights.get_mut(i) {
                                if vertical {
                                    l.center.y -= d.y * px_scale * 0.01 * self.state.orbit.distance / 5.0;
                                } else if dir.y.abs() > 1e-6 {
                                    // The light slides in its own horizontal plane.
                                    let t = (l.center.y - o.y) / dir.y;
                                    if t > 0.0 {
                                        let p = o + t * dir;
                                        l.center.x = p.x;
                                        l.center.z = p.z;
                                    }
                                }
                            }
                        }
                    }
                }
                self.state.touch();
            }
        }
        if resp.drag_stopped() {
            self.drag = None;
        }
        if resp.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.state.orbit.zoom(scroll / 50.0);
                self.state.touch();
            }
        }
        if resp.double_clicked() {
            self.state.reset();
        }
    }

    fn overlays(&mut self, ctx: &egui::Context) {
        if self.show_help {
            let mut open = true;
            egui::Window::new("Keyboard shortcuts").open(&mut open).collapsible(false).show(ctx, |ui| {
                egui::Grid::new("shortcuts").striped(true).show(ui, |ui| {
                    for (k, what) in SHORTCUTS {
                        ui.strong(k);
                        ui.label(what);
                        ui.end_row();
                    }
                });
            });
            self.show_help &= open;
        }
        if let Some(err) = self.load_error.clone() {
            let mut open = true;
            egui::Window::new("Cannot open").open(&mut open).collapsible(false).show(ctx, |ui| {
                ui.colored_label(Color32::from_rgb(255, 110, 110), &err);
                if ui.button("OK").clicked() {
                    self.load_error = None;
                }
            });
            if !open {
                self.load_error = None;
            }
        }
        if let Some(mut text) = self.open_dialog.take() {
            let mut open = true;
            let mut go = false;
            egui::Window::new("Open a scene or mesh").open(&mut open).collapsible(false).show(ctx, |ui| {
                ui.horizontal(|ui| {
                    let l = ui.label("path:");
                    let r = ui.add(egui::TextEdit::singleline(&mut text).desired_width(320.0)).labelled_by(l.id);
                    go |= r.lost_focus() && ui.input(|i| i.key_pressed(Key::Enter));
                    go |= ui.button("Open").clicked();
                });
                ui.small(".toml scene, or a .obj / .gltf / .glb mesh; or drop a file on the window");
                // The files next to the path typed so far, to click instead of typing.
                let dir = {
                    let p = PathBuf::from(&text);
                    if p.is_dir() {
                        p
                    } else {
                        p.parent().filter(|d| !d.as_os_str().is_empty()).map_or_else(|| PathBuf::from("."), Path::to_path_buf)
                    }
                };
                egui::ScrollArea::vertical().max_height(240.0).show(ui, |ui| {
                    for e in list_dir(&dir) {
                        let shown = e.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
                        let label = if e.is_dir() { format!("{shown}/") } else { shown };
                        if ui.selectable_label(false, label).clicked() {
                            text = e.display().to_string();
                            if !e.is_dir() {
                                go = true;
                            }
                        }
                    }
                });
            });
            if go {
                let p = PathBuf::from(text.trim());
                self.open(&p);
            } else if open {
                self.open_dialog = Some(text);
            }
        }
        let hovering = ctx.input(|i| !i.raw.hovered_files.is_empty());
        if hovering {
            let screen = ctx.content_rect();
            let painter = ctx.layer_painter(egui::LayerId::new(egui::Order::Foreground, egui::Id::unique("drop")));
            painter.rect_filled(screen, 0.0, Color32::from_black_alpha(160));
            painter.text(
                screen.center(),
                egui::Align2::CENTER_CENTER,
                "drop a scene or mesh to open it",
                egui::FontId::proportional(24.0),
                Color32::WHITE,
            );
        }
    }
}

/// Directories and scene/mesh files in `dir`, sorted (nothing if it cannot be read).
fn list_dir(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_dir()
                || matches!(
                    p.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref(),
                    Some("toml" | "obj" | "gltf" | "glb")
                )
        })
        .collect();
    v.sort();
    v.truncate(200);
    v
}

/// The colour bar of an error display, −0.25 at the left to +0.25 at the right (|error|: 0 to
/// 0.25), with its labels.
fn colour_bar(ui: &mut egui::Ui, d: Display) {
    let w = ui.available_width().clamp(60.0, 400.0);
    let (rect, _) = ui.allocate_exact_size(Vec2::new(w, 12.0), Sense::hover());
    let painter = ui.painter_at(rect);
    let steps = 64;
    for k in 0..steps {
        let t = (k as f32 + 0.5) / steps as f32;
        let c = match d {
            Display::AbsError => state::heat(t * state::ERROR_SCALE, state::ERROR_SCALE),
            _ => crate::report::heatmap::diverging((t * 2.0 - 1.0) * state::ERROR_SCALE, state::ERROR_SCALE),
        };
        let x0 = rect.min.x + rect.width() * k as f32 / steps as f32;
        let x1 = rect.min.x + rect.width() * (k + 1) as f32 / steps as f32;
        painter.rect_filled(
            Rect::from_min_max(Pos2::new(x0, rect.min.y), Pos2::new(x1 + 0.5, rect.max.y)),
            0.0,
            Color32::from_rgb(c[0], c[1], c[2]),
        );
    }
    let s = state::ERROR_SCALE;
    ui.horizontal(|ui| {
        if d == Display::AbsError {
            ui.small("|error| 0");
            ui.add_space((w - 130.0).max(0.0));
            ui.small(format!("{s}"));
        } else {
            ui.small(format!("colour bar: −{s} (too dark)"));
            ui.small("0");
            ui.small(format!("+{s} (too bright)"));
        }
    });
}

/// A horizontal stacked bar of per-stage times, with a legend.
fn time_bars(ui: &mut egui::Ui, stages: &[(String, f64)]) {
    let total: f64 = stages.iter().map(|s| s.1).sum();
    if total <= 0.0 {
        return;
    }
    let w = ui.available_width().max(60.0);
    let (rect, _) = ui.allocate_exact_size(Vec2::new(w, 10.0), Sense::hover());
    let painter = ui.painter_at(rect);
    let mut x = rect.min.x;
    let mut legend = Vec::new();
    for (k, (name, ms)) in stages.iter().enumerate() {
        let c = stage_colour(k);
        let dx = (*ms / total) as f32 * rect.width();
        painter.rect_filled(Rect::from_min_max(Pos2::new(x, rect.min.y), Pos2::new(x + dx, rect.max.y)), 0.0, c);
        x += dx;
        legend.push((c, format!("{name} {ms:.1}")));
    }
    ui.horizontal_wrapped(|ui| {
        for (c, t) in legend {
            let (r, _) = ui.allocate_exact_size(Vec2::splat(8.0), Sense::hover());
            ui.painter().rect_filled(r, 1.0, c);
            ui.small(t);
        }
    });
}

fn stage_colour(k: usize) -> Color32 {
    const C: [Color32; 8] = [
        Color32::from_rgb(90, 140, 220),
        Color32::from_rgb(120, 190, 120),
        Color32::from_rgb(220, 180, 80),
        Color32::from_rgb(220, 110, 90),
        Color32::from_rgb(180, 110, 200),
        Color32::from_rgb(90, 200, 200),
        Color32::from_rgb(200, 200, 200),
        Color32::from_rgb(150, 120, 90),
    ];
    C[k % C.len()]
}

/// A scene prepared for the viewer, with a worker whose hook repaints the window.
fn load(scene: &Scene, name: &str, ctx_slot: &Arc<OnceLock<egui::Context>>) -> crate::Result<Loaded> {
    let renderer = Arc::new(Renderer::new(scene)?);
    let slot = ctx_slot.clone();
    let notify: Notify = Arc::new(move || {
        if let Some(c) = slot.get() {
            c.request_repaint();
        }
    });
    Ok(Loaded { worker: Worker::new(renderer, notify), name: name.to_string() })
}

/// Loads a scene file, or a mesh file placed on a ground plane under a rect light with the
/// camera framing it ([`crate::scene::open::load_path`]).
pub use crate::scene::open::load_path;
