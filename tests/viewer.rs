//! The viewer (`penumbra view`): its window driven headless by egui_kittest (rendered by wgpu;
//! lavapipe, Mesa's CPU Vulkan, in CI), and its state and render worker without a window.
//! Renders are small (the default scene at 1/4 of its 512² size) so the suite stays quick.
#![cfg(feature = "viewer")]

use egui_kittest::kittest::Queryable;
use egui_kittest::{Harness, SnapshotOptions};
use penumbra::pipeline::{MethodSpec, Renderer};
use penumbra::viewer::ViewerApp;
use penumbra::viewer::state::{self, Display, JobResult, ViewOptions, ViewState};
use penumbra::viewer::worker::Worker;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn spec(s: &str) -> MethodSpec {
    MethodSpec::parse(s).unwrap()
}

fn options(methods: &[&str]) -> ViewOptions {
    ViewOptions { methods: methods.iter().map(|m| spec(m)).collect(), scale: 0.25, ..ViewOptions::default() }
}

fn harness(opts: ViewOptions) -> Harness<'static, ViewerApp> {
    let scene = penumbra::scene::file::default_scene();
    let app = ViewerApp::new(&scene, "default scene", opts).unwrap();
    Harness::builder().with_size(egui::Vec2::new(1100.0, 640.0)).wgpu().build_ui_state(|ui, app: &mut ViewerApp| app.ui(ui), app)
}

/// Steps the window until every pane has its final frame (the renders run on the worker's
/// threads; this is a bound against hanging, not a timing assertion).
fn settle(h: &mut Harness<'static, ViewerApp>) {
    let deadline = Instant::now() + Duration::from_secs(600);
    loop {
        h.step();
        if h.state().idle() {
            break;
        }
        assert!(Instant::now() < deadline, "the panes did not finish rendering");
        h.state_mut().wait_and_pump(Duration::from_millis(50));
    }
    h.run();
    assert!(h.state().idle());
}

fn frame_of(app: &ViewerApp, pane: usize) -> Arc<penumbra::Frame> {
    app.state.panes[pane].frame.clone().expect("the pane has a frame")
}

fn max_color_diff(a: &penumbra::Frame, b: &penumbra::Frame) -> f32 {
    a.color.iter().zip(&b.color).map(|(x, y)| (*x - *y).abs().max_element()).fold(0.0, f32::max)
}

#[test]
fn default_layout_renders_ssv_left_and_a_refined_rt_right() {
    let mut h = harness(ViewOptions { scale: 0.25, ..ViewOptions::default() });
    settle(&mut h);
    let app = h.state();
    assert_eq!(app.state.panes.len(), 2);
    assert_eq!(app.state.panes[0].label(), "ssv");
    assert_eq!(app.state.panes[1].label(), "rt:256");
    // The rt pane refined through its rungs to all its samples while the view was still.
    assert_eq!(app.state.panes[1].frame_samples, Some(256));
    assert_eq!(app.state.panes[1].frames_received, state::ladder(256).len() as u64);
    assert_eq!(app.state.reference, 1, "the rt pane is the reference");
    let (w, h0) = (frame_of(app, 0).width, frame_of(app, 0).height);
    assert_eq!((w, h0), (128, 128));
    // ssv against 256 shadow rays: on the default scene at 512² the viewer shows MAE 0.018
    // (the torus and box overlap: the paper's object-overlap error); 0.04 leaves room for
    // rt:256's noise at 128² and still fails on a wrong V-buffer.
    let m = app.state.metrics(0).expect("both panes show the same view");
    assert!(m.mae < 0.04 && m.receiver_pixels > 5000, "{m:?}");
    h.get_by_label("pane 1 method");
    h.get_by_label("pane 2 method");
    h.get_by_label_contains("rt:256 · 256/256 samples");

    // The timings (text and bar widths) and the dropped-request count differ run to run: mask
    // them. The rest — layout, widgets, and the two rendered images (deterministic renders,
    // displayed through a linearly filtered texture) — is compared. Tolerance: the per-pixel
    // YIQ threshold 2 (default 0.6) and up to 400 failing pixels of 704k absorb lavapipe's and
    // other drivers' texture filtering and text antialiasing; a moved widget, a missing pane
    // or a different image changes thousands of pixels.
    // Each pane's numbers are masked down to the status bar (their height depends on how the
    // legend of the time bars wraps), and the status bar itself.
    let masks: Vec<egui::Rect> = h.ctx.data(|d| d.get_temp(egui::Id::unique("pane_stats_rects"))).unwrap_or_default();
    let status: egui::Rect = h.ctx.data(|d| d.get_temp(egui::Id::unique("status_rect"))).expect("the status bar's rect");
    assert_eq!(masks.len(), 2);
    for r in masks {
        h.mask(egui::Rect::from_min_max(r.min, egui::pos2(r.max.x, status.min.y)));
    }
    h.mask(status);
    h.snapshot_options("viewer_default_layout", &SnapshotOptions::new().threshold(2.0).max_failed_pixels(400));
}

#[test]
fn choosing_a_method_rerenders_that_pane_only() {
    let mut h = harness(options(&["ssv", "rt:16"]));
    settle(&mut h);
    let renderer = h.state().renderer().clone();
    let before0 = frame_of(h.state(), 0);
    let before1 = frame_of(h.state(), 1);
    let n1 = h.state().state.panes[1].frames_received;

    h.get_by_label("pane 1 method").click();
    h.run();
    h.get_by_label("hard").click();
    settle(&mut h);

    let app = h.state();
    assert_eq!(app.state.panes[0].spec, spec("hard"));
    let after0 = frame_of(app, 0);
    assert!(!Arc::ptr_eq(&before0, &after0), "pane 1 was not re-rendered");
    // Hard shadows from the light centre differ from soft shadows in the penumbra.
    assert!(max_color_diff(&before0, &after0) > 0.05);
    // The other pane kept its frame, and the scene was not prepared again.
    assert!(Arc::ptr_eq(&before1, &frame_of(app, 1)));
    assert_eq!(app.state.panes[1].frames_received, n1);
    assert!(Arc::ptr_eq(&renderer, app.renderer()));
    h.get_by_label_contains("hard ·");
}

#[test]
fn light_size_slider_changes_the_render_parameters_and_the_image() {
    let mut h = harness(options(&["ssv", "rt:16"]));
    settle(&mut h);
    let before = frame_of(h.state(), 0);
    let view = h.state().state.view;
    let size0 = state::light_size(&h.state().state.params().lights[0]);

    h.get_by_role_and_label(egui::accesskit::Role::Slider, "size (|u|)").set_value_accesskit(2.5);
    h.step();
    let app = h.state();
    let size1 = state::light_size(&app.state.params().lights[0]);
    assert!((size1 - 2.5).abs() < 1e-4, "light size {size0} -> {size1}");
    assert!(app.state.view > view, "a light change is a new view");
    let base = &app.state.base.lights[0];
    let penumbra::scene::LightShape::Rect { u: u0, v: v0 } = base.shape else { panic!("the default light is a rect") };
    let penumbra::scene::LightShape::Rect { u, v } = app.state.params().lights[0].shape else { panic!("still a rect") };
    // Both edges scaled by the same factor: the light's aspect is kept.
    assert!((v.length() / u.length() - v0.length() / u0.length()).abs() < 1e-4);

    settle(&mut h);
    let after = frame_of(h.state(), 0);
    // A larger light: wider penumbrae, a visibly different image.
    assert!(max_color_diff(&before, &after) > 0.05);
    let (vb, va) = (state::vbuffer_mean(&before).unwrap(), state::vbuffer_mean(&after).unwrap());
    let soft = |v: &[f32]| v.iter().filter(|&&x| x > 0.02 && x < 0.98).count();
    assert!(soft(&va) > soft(&vb), "penumbra pixels {} -> {}", soft(&vb), soft(&va));
}

#[test]
fn error_mode_shows_the_colour_bar_and_the_error_image() {
    let mut h = harness(options(&["hard", "rt:64"]));
    settle(&mut h);
    assert!(h.query_by_label_contains("colour bar").is_none());

    h.get_by_label("pane 1 display").click();
    h.run();
    h.get_by_label("signed error").click();
    settle(&mut h);

    assert_eq!(h.state().state.panes[0].display, Display::SignedError);
    h.get_by_label_contains("colour bar: −0.25");
    // Hard shadows are too dark in the outer penumbra (blue) and too bright in the inner (red).
    let (_, _, px) = state::pane_pixels(&h.state().state, 0).expect("an error image");
    let blue = px.chunks(4).filter(|c| c[2] > 200 && c[0] < 120).count();
    let red = px.chunks(4).filter(|c| c[0] > 200 && c[2] < 120).count();
    assert!(blue > 50 && red > 50, "blue {blue} red {red}");
    let m = h.state().state.metrics(0).unwrap();
    assert!(m.penumbra_mae > 0.05, "hard shadows have a large penumbra error: {m:?}");
    h.get_by_label_contains("penumbra MAE");
}

#[derive(Debug)]
struct Dropped(PathBuf);

impl egui::DroppedFile for Dropped {
    fn path(&self) -> &Path {
        &self.0
    }
    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

#[test]
fn a_bad_scene_dropped_on_the_window_shows_its_error_and_keeps_the_scene() {
    let mut h = harness(options(&["ssv"]));
    settle(&mut h);
    let renderer = h.state().renderer().clone();
    let dir = std::env::temp_dir().join(format!("penumbra-viewer-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("broken_scene.toml");
    std::fs::write(&bad, "[camera]\neye = [0.0, 1.0]\ntarget = [0.0, 0.0, 0.0]\n").unwrap();

    h.input_mut().dropped_files.push(Arc::new(Dropped(bad.clone())));
    h.step();
    h.run();
    let err = h.state().load_error.clone().expect("the loader's error is kept");
    assert!(err.contains("broken_scene.toml"), "the error names the file: {err}");
    // Shown in the window, with the old scene still there.
    h.get_by_label_contains("broken_scene.toml");
    h.get_by_label("Cannot open");
    assert!(Arc::ptr_eq(&renderer, h.state().renderer()));
    assert_eq!(h.state().scene_name(), "default scene");

    // A good file dropped next opens.
    let good = dir.join("good.toml");
    std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quad.toml"), &good).unwrap();
    h.input_mut().dropped_files.push(Arc::new(Dropped(good)));
    h.step();
    assert!(h.state().load_error.is_none());
    assert_eq!(h.state().scene_name(), "good.toml");
    assert!(!Arc::ptr_eq(&renderer, h.state().renderer()));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_overlay_lists_the_shortcuts() {
    let mut h = harness(options(&["hard"]));
    settle(&mut h);
    assert!(h.query_by_label("Keyboard shortcuts").is_none());
    h.key_press(egui::Key::F1);
    h.run();
    h.get_by_label("Keyboard shortcuts");
    h.get_by_label("reset camera and light");
    h.key_press(egui::Key::Escape);
    h.run();
    assert!(h.query_by_label("Keyboard shortcuts").is_none());
}

#[test]
fn dragging_a_pane_orbits_the_shared_camera() {
    let mut h = harness(options(&["hard", "hard"]));
    settle(&mut h);
    let eye0 = h.state().state.camera().eye;
    let rects: Vec<egui::Rect> = h.ctx.data(|d| d.get_temp(egui::Id::unique("pane_rects"))).unwrap();
    let c = rects[0].center();
    h.drag_at(c);
    h.step();
    h.hover_at(c + egui::vec2(60.0, 0.0));
    h.step();
    h.drop_at(c + egui::vec2(60.0, 0.0));
    h.step();
    let eye1 = h.state().state.camera().eye;
    assert!((eye1 - eye0).length() > 0.1, "the camera moved: {eye0} -> {eye1}");
    // The orbit keeps the distance to the target.
    let t = h.state().state.orbit.target;
    assert!(((eye1 - t).length() - (eye0 - t).length()).abs() < 1e-3);
    settle(&mut h);
    // Both panes render the same new view.
    let app = h.state();
    assert_eq!(app.state.panes[0].frame_view, app.state.view);
    assert_eq!(app.state.panes[1].frame_view, app.state.view);
    assert_eq!(max_color_diff(&frame_of(app, 0), &frame_of(app, 1)), 0.0, "same method, same view, same pixels");
}

// ---- The state and the worker without a window ----

fn drain(state: &mut ViewState, worker: &mut Worker) {
    let deadline = Instant::now() + Duration::from_secs(600);
    loop {
        for j in state.jobs() {
            worker.submit(j);
        }
        if state.idle() && !worker.busy() {
            return;
        }
        assert!(Instant::now() < deadline, "no progress");
        if let Some(r) = worker.wait(Duration::from_millis(100)) {
            state.accept(r);
        }
    }
}

#[test]
fn worker_refines_the_reference_and_restarts_it_when_the_view_moves() {
    let scene = penumbra::scene::file::default_scene();
    let renderer = Arc::new(Renderer::new(&scene).unwrap());
    let mut worker = Worker::new(renderer.clone(), Arc::new(|| {}));
    let mut st = ViewState::new(renderer.params(), &options(&["ssv", "rt:16"]));
    drain(&mut st, &mut worker);
    assert_eq!(st.panes[1].frame_samples, Some(16));
    assert_eq!(st.panes[1].frames_received, 3, "rungs 1, 4, 16");
    // The last rung is the plain rt:16 frame of the same parameters.
    let direct = renderer.render(&st.params(), &spec("rt:16").options(false)).unwrap();
    assert_eq!(st.panes[1].frame.as_ref().unwrap().color, direct.color);

    st.orbit.rotate(40.0, 0.0);
    st.touch();
    let jobs = st.jobs();
    assert_eq!(jobs.len(), 1, "the reference waits while the fast pane renders the new view");
    assert_eq!(jobs[0].pane, 0);
    st.accept(penumbra::viewer::worker::run_job(&renderer, jobs[0].clone()));
    // ... and for the view to have been still for `settle`.
    st.settle = Duration::from_secs(3600);
    assert!(st.jobs().is_empty(), "the reference waits for a still view");
    st.settle = Duration::ZERO;
    let jobs = st.jobs();
    assert_eq!(jobs.len(), 1);
    assert_eq!((jobs[0].pane, jobs[0].samples), (1, Some(1)), "a moved view restarts the reference at its first rung");
    worker.submit(jobs[0].clone());
    drain(&mut st, &mut worker);
    assert_eq!(st.panes[1].frame_samples, Some(16));
    assert_eq!(st.panes[0].frame_view, st.view);
}

#[test]
fn stale_results_are_dropped_and_newer_jobs_replace_pending_ones() {
    let scene = penumbra::scene::file::default_scene();
    let renderer = Arc::new(Renderer::new(&scene).unwrap());
    let mut st = ViewState::new(renderer.params(), &options(&["hard"]));
    let old = st.jobs().remove(0);
    st.orbit.rotate(30.0, 0.0);
    st.touch();
    let new = st.jobs().remove(0);
    assert!(new.id > old.id && new.view > old.view);
    // Results out of order: the newer one lands first, the older one is then dropped.
    let (rn, ro) = (penumbra::viewer::worker::run_job(&renderer, new.clone()), penumbra::viewer::worker::run_job(&renderer, old));
    let newer_frame = rn.frame.clone().unwrap();
    st.accept(rn);
    st.accept(ro);
    assert!(Arc::ptr_eq(st.panes[0].frame.as_ref().unwrap(), &newer_frame));
    assert_eq!(st.dropped, 1);
    assert!(st.idle());

    // A result of a method the pane no longer has is dropped too.
    st.set_method(0, spec("ssv"));
    let j = st.jobs().remove(0);
    let stale = JobResult { spec: spec("hard"), ..penumbra::viewer::worker::run_job(&renderer, j) };
    st.accept(stale);
    assert_eq!(st.dropped, 2);
    assert!(!st.idle());

    // The worker's mailbox keeps only the newest job of a pane that has not started. The pane's
    // thread is held in its notify hook after the first job (not taking jobs, its mailbox
    // empty), so the jobs submitted meanwhile meet in the mailbox whatever the scheduling: each
    // after the first replaces the one before.
    use std::sync::{Condvar, Mutex, mpsc};
    let (entered_tx, entered_rx) = mpsc::channel::<()>();
    let gate = Arc::new((Mutex::new(false), Condvar::new()));
    let hook = {
        let (entered_tx, gate) = (Mutex::new(entered_tx), gate.clone());
        move || {
            let _ = entered_tx.lock().unwrap().send(());
            let (open, cv) = &*gate;
            let _g = cv.wait_while(open.lock().unwrap(), |o| !*o).unwrap();
        }
    };
    let mut worker = Worker::new(renderer.clone(), Arc::new(hook));
    let mut st = ViewState::new(renderer.params(), &options(&["rt:64"]));
    st.settle = Duration::ZERO; // a job for every view change, as fast as they come
    let first = st.jobs().remove(0);
    worker.submit(first);
    // A liveness guard, not a timing: the first job (rt at its first rung, 1 sample) finishes.
    entered_rx.recv_timeout(Duration::from_secs(600)).expect("the first job finished");
    let mut submitted = 0;
    for k in 0..5 {
        st.orbit.rotate(10.0 + k as f32, 0.0);
        st.touch();
        for j in st.jobs() {
            worker.submit(j);
            submitted += 1;
        }
    }
    assert!(submitted >= 2, "{submitted} jobs submitted while the pane was held");
    assert_eq!(worker.dropped(), submitted - 1, "every pending job but the newest was replaced");
    *gate.0.lock().unwrap() = true;
    gate.1.notify_all();
    drain(&mut st, &mut worker);
    assert!(st.panes[0].frames_received < 5 + state::ladder(64).len() as u64);
}

#[test]
fn a_mesh_file_opens_on_a_ground_plane() {
    let dir = std::env::temp_dir().join(format!("penumbra-viewer-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let obj = dir.join("tet.obj");
    std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n").unwrap();
    let scene = penumbra::viewer::app::load_path(&obj).unwrap();
    assert_eq!(scene.meshes.len(), 2, "ground and mesh");
    let f = penumbra::pipeline::render(&scene, &spec("hard").options(false)).unwrap();
    let v = state::vbuffer_mean(&f).unwrap();
    assert!(v.iter().zip(&f.receiver).any(|(&x, &r)| r && x < 0.5), "the mesh casts a shadow in view");
    let err = penumbra::viewer::app::load_path(&dir.join("notes.txt")).unwrap_err().to_string();
    assert!(err.contains("notes.txt"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_report_of_the_view_is_the_compare_report_of_the_panes() {
    let mut h = harness(options(&["hard", "ssv", "rt:16"]));
    settle(&mut h);
    let dir = std::env::temp_dir().join(format!("penumbra-viewer-report-{}", std::process::id()));
    let md = h.state_mut().export_report(&dir).expect("a report");
    let text = std::fs::read_to_string(&md).unwrap();
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["reference"], "rt:16");
    let methods = json["methods"].as_array().unwrap();
    assert_eq!(methods.len(), 2);
    for (k, m) in methods.iter().enumerate() {
        // The report's numbers are the ones the panes show.
        let shown = h.state().state.metrics(k).unwrap();
        assert!((m["vbuffer"]["mae"].as_f64().unwrap() - shown.mae).abs() < 1e-12);
        assert!(text.contains(m["name"].as_str().unwrap()));
        assert!(dir.join(m["err_png"].as_str().unwrap()).exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn view_command_measures_an_orbit_without_a_window_and_rejects_bad_options() {
    let exe = env!("CARGO_BIN_EXE_penumbra");
    let out = std::process::Command::new(exe)
        .args(["view", "--orbit-times", "2", "--scale", "0.25", "--methods", "hard,rt:16"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("128x128, 2 orbit steps"), "{text}");
    assert!(text.lines().any(|l| l.contains("hard") && l.contains("frames   2")), "{text}");
    assert!(text.contains("rt:16") && text.contains("waits for a still view"), "{text}");

    // Bad values are usage errors (status 2); a missing file is status 1.
    for (args, expect, code) in [
        (&["view", "--methods", "ssv,foo", "--orbit-times", "1"][..], "--methods", 2),
        (&["view", "--methods", "hard,hard,hard,hard,hard", "--orbit-times", "1"][..], "between 1 and 4", 2),
        (&["view", "--scale", "9", "--orbit-times", "1"][..], "--scale", 2),
        (&["view", "--displays", "shiny", "--orbit-times", "1"][..], "--displays", 2),
        (&["view", "no/such/scene.toml", "--orbit-times", "1"][..], "no/such/scene.toml", 1),
    ] {
        let out = std::process::Command::new(exe).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
}

#[test]
fn a_video_light_plays_and_the_panes_follow_it() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/fire_light.toml");
    let scene = penumbra::scene::file::load_scene(&path).unwrap();
    let app = ViewerApp::new(&scene, "fire_light.toml", options(&["ssv"])).unwrap();
    let mut h =
        Harness::builder().with_size(egui::Vec2::new(900.0, 600.0)).wgpu().build_ui_state(|ui, app: &mut ViewerApp| app.ui(ui), app);
    settle(&mut h);
    let before = frame_of(h.state(), 0);
    h.get_by_label("play the video light").click();
    // Step until the video shows another of its 24 frames (12 fps) than frame 0.
    let frame_index = |t: f64| (t * 12.0).floor() as u64 % 24;
    for _ in 0..200 {
        h.step();
        let t = h.state().state.time;
        if t > 0.0 && frame_index(t) != 0 {
            break;
        }
    }
    h.get_by_label("play the video light").click();
    h.step();
    let t = h.state().state.time;
    assert!(t > 0.0 && frame_index(t) != 0, "the video time advanced: {t}");
    settle(&mut h);
    let after = frame_of(h.state(), 0);
    assert_eq!(h.state().state.panes[0].frame_view, h.state().state.view);
    // Another fire frame lights the scene differently (its mean colour and its texels differ).
    assert!(max_color_diff(&before, &after) > 0.01, "{}", max_color_diff(&before, &after));
}

#[test]
fn overlays_draw_silhouettes_with_quads_between_their_wedge_sides() {
    let scene = penumbra::scene::file::default_scene();
    let renderer = Renderer::new(&scene).unwrap();
    let p = renderer.params();
    let o = state::overlay(&renderer, &p, 0);
    // The silhouette from the light centre is what the shadow volume methods use.
    let stats = renderer.render(&p, &spec("hard").options(false)).unwrap().stats;
    assert_eq!(o.silhouette.len(), stats.silhouette_edges);
    assert!(!o.quad_sides.is_empty() && o.wedge_sides.len() == 2 * o.quad_sides.len());
    let dir = |s: &[glam::Vec3; 2]| (s[1] - s[0]).normalize();
    let mut checked = 0;
    for (k, q) in o.quad_sides.iter().enumerate() {
        let (f, b) = (&o.wedge_sides[2 * k], &o.wedge_sides[2 * k + 1]);
        assert!(f[0] == q[0] && b[0] == q[0], "the sides start at the edge's endpoint");
        // The hard shadow quad lies inside its wedge: the front and back sides leave the edge on
        // either side of the quad's direction.
        // (Sides of edges lying on the ground have no length: nothing to draw, nothing to check.)
        if [q, f, b].iter().any(|s| (s[1] - s[0]).length() < 1e-4) {
            continue;
        }
        let (dq, df, db) = (dir(q), dir(f), dir(b));
        assert!((df - dq).dot(db - dq) < 0.0, "side {k}: quad {dq} front {df} back {db}");
        checked += 1;
    }
    assert!(checked > o.quad_sides.len() / 2, "{checked} of {}", o.quad_sides.len());
}
