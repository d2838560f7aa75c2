//! `penumbra view`: the side-by-side comparison viewer. Takes a scene (file or the built-in
//! default), prepares it once ([`crate::pipeline::Renderer`]) and produces a window of panes,
//! each rendering the shared camera and lights with its own method and display mode, re-rendered
//! off the UI thread on every camera or light change (geometry work is never redone).
//!
//! [`state`] is the window-free logic (camera, lights, panes, jobs, frames, error images),
//! [`worker`] renders jobs on background threads, [`app`] draws the egui window and turns input
//! into state edits; [`run`] opens the real window with eframe (wgpu).

pub mod app;
pub mod state;
pub mod worker;

pub use app::ViewerApp;
pub use state::{Display, ViewOptions, ViewState};

use crate::error::{Error, Result};
use crate::scene::Scene;
use std::path::PathBuf;
use std::time::{Duration, Instant};

struct EframeApp(ViewerApp);

impl eframe::App for EframeApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.0.ui(ui);
    }
}

/// Opens the viewer window on `scene` (named `name`); returns when the window is closed.
/// `screenshot`: once every pane has its final frame, write the window to this PNG and close.
pub fn run(scene: &Scene, name: &str, opts: ViewOptions, screenshot: Option<PathBuf>) -> Result<()> {
    let mut app = ViewerApp::new(scene, name, opts)?;
    app.screenshot_when_idle = screenshot;
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title(format!("penumbra view — {name}"))
            .with_inner_size([1400.0, 860.0])
            .with_drag_and_drop(true),
        ..Default::default()
    };
    eframe::run_native("penumbra view", native, Box::new(move |_cc| Ok(Box::new(EframeApp(app)))))
        .map_err(|e| Error::invalid(format!("cannot open the viewer window: {e} (is a display and a Vulkan or GL driver available?)")))
}

/// Per pane, the render times of a headless orbit (what the window does while the user drags).
#[derive(Clone, Debug)]
pub struct OrbitTimes {
    pub pane: String,
    /// Wall time of each frame's `Renderer::render`, in ms.
    pub frames_ms: Vec<f64>,
}

/// Orbits the camera `steps` times by `step_px` pixels of drag through the viewer's own state
/// and worker (no window), as a continuous drag does: the next step comes as soon as the
/// panes that do not refine progressively show the current view (a progressive pane waits for
/// them, so during a drag it renders nothing). With only progressive panes, each step waits for
/// their first rung. Returns per-pane times of the frames rendered for the steps' views.
pub fn orbit_times(scene: &Scene, opts: ViewOptions, steps: usize, step_px: f32) -> Result<Vec<OrbitTimes>> {
    let mut app = ViewerApp::new(scene, "orbit", opts)?;
    let n = app.state.panes.len();
    let progressive: Vec<bool> = app.state.panes.iter().map(|p| state::progressive_target(&p.spec.method).is_some()).collect();
    let all_progressive = progressive.iter().all(|&p| p);
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); n];
    let deadline = Instant::now() + Duration::from_secs(600);
    // Warm-up: the first frame builds what the methods keep (adjacency, BVH, textures).
    app.pump();
    while (0..n).any(|i| app.state.panes[i].frame.is_none() && app.state.panes[i].error.is_none()) && Instant::now() < deadline {
        app.wait_and_pump(Duration::from_millis(100));
    }
    // Let the reference finish refining, so the steps start from a quiet worker.
    while !app.idle() && Instant::now() < deadline {
        app.wait_and_pump(Duration::from_millis(100));
    }
    let mut seen: Vec<u64> = app.state.panes.iter().map(|p| p.frames_received).collect();
    for _ in 0..steps {
        app.state.orbit.rotate(step_px, 0.0);
        app.state.touch();
        let view = app.state.view;
        app.pump();
        let waiting = |app: &ViewerApp| {
            (0..n).any(|i| {
                let p = &app.state.panes[i];
                (all_progressive || !progressive[i]) && p.error.is_none() && p.frame_view != view
            })
        };
        while waiting(&app) && Instant::now() < deadline {
            app.wait_and_pump(Duration::from_millis(100));
        }
        for (i, s) in seen.iter_mut().enumerate() {
            let p = &app.state.panes[i];
            if p.frames_received > *s && p.frame_view == view {
                times[i].push(p.frame_time.as_secs_f64() * 1e3);
            }
            *s = p.frames_received;
        }
    }
    Ok(app.state.panes.iter().zip(times).map(|(p, t)| OrbitTimes { pane: p.label(), frames_ms: t }).collect())
}
