//! Soft shadow volumes against the ray-traced reference on closed casters (the paper's test
//! situations). SSV is not exact here (single-silhouette and object-overlap approximations,
//! paper §5.3), so the tolerances are the measured errors plus a margin, and each test also
//! asserts that SSV is far closer to the reference than hard shadows are.

#[path = "common/skip.rs"]
mod skip;
use penumbra::metrics::compare;
use penumbra::scene::file::load_scene;
use penumbra::{Method, RenderOptions, render};
use std::path::Path;

struct Errors {
    ssv_all: f64,
    ssv_ground: f64,
    hard_ground: f64,
    ssv_ground_max: f64,
}

/// Renders `scene` at `w×h` with ssv, hard and rt:1024; MAE of V over all receivers and over
/// receivers that cast no shadow (the ground: no self-shadowing terminator there).
fn errors(file: &str, w: u32, h: u32) -> Errors {
    let mut sc = load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(file)).unwrap();
    sc.camera.width = w;
    sc.camera.height = h;
    let run = |m: Method| render(&sc, &RenderOptions { method: m, ..Default::default() }).unwrap();
    let (ssv, hard, rt) = (run(Method::Ssv), run(Method::Hard), run(Method::Rt { samples: 1024 }));
    let view = penumbra::raster::View::new(&sc.camera);
    let (g, _) = penumbra::raster::rasterize(&sc, &view, true);
    let ground: Vec<bool> = g
        .pixels
        .to_row_major()
        .iter()
        .map(|p| {
            p.is_hit() && {
                let m = &sc.meshes[p.mesh as usize];
                !m.material.casts_shadow || m.name == "ground"
            }
        })
        .collect();
    let x = |f: &penumbra::Frame| f.vbuffers[0].iter().map(|v| v.x).collect::<Vec<f32>>();
    let (vs, vh, vr) = (x(&ssv), x(&hard), x(&rt));
    let all = compare(&vr, &vs, &ssv.receiver);
    let gs = compare(&vr, &vs, &ground);
    let gh = compare(&vr, &vh, &ground);
    eprintln!(
        "{file}: ssv MAE all {:.4} ground {:.4} (max {:.3}, penumbra MAE {:.4}); hard ground MAE {:.4}",
        all.mae, gs.mae, gs.max_abs, gs.penumbra_mae, gh.mae
    );
    Errors { ssv_all: all.mae, ssv_ground: gs.mae, hard_ground: gh.mae, ssv_ground_max: gs.max_abs }
}

// rt:1024 has its own error: MAE ≈ 4e-4 against the analytic answer (tests/reference.rs), small
// next to the bounds below.

#[test]
fn sphere_grid_fig15() {
    let e = errors("fig15_sphere_grid.toml", 128, 128);
    // Measured: ground MAE 0.068, all 0.062. The grid's columns are aligned with the light, so
    // three spheres overlap from every light point and SSV adds their penumbrae (the paper's
    // object-overlap artifact, §5.3): the ground is too dark around each column's shadow.
    assert!(e.ssv_ground < 0.08 && e.ssv_all < 0.075, "MAE ground {} all {}", e.ssv_ground, e.ssv_all);
    assert!(e.ssv_ground < e.hard_ground / 3.0);
}

#[test]
fn simple_scene_fig6() {
    let e = errors("fig6_simple.toml", 128, 128);
    // Measured: ground MAE 0.0006 (max 0.125 on a few pixels where the box's single silhouette
    // differs across the light), all 0.0030 (self-shadowing on the casters' terminators).
    assert!(e.ssv_ground < 0.001 && e.ssv_all < 0.004, "MAE ground {} all {}", e.ssv_ground, e.ssv_all);
    assert!(e.ssv_ground < e.hard_ground / 10.0);
    assert!(e.ssv_ground_max < 0.2);
}

#[test]
fn default_scene_with_torus() {
    let e = errors("default.toml", 128, 128);
    // Measured: ground MAE 0.0101, all 0.0174 (the torus: overlap of its near and far sides,
    // and self-shadowing on the casters).
    assert!(e.ssv_ground < 0.013 && e.ssv_all < 0.02, "MAE ground {} all {}", e.ssv_ground, e.ssv_all);
    assert!(e.ssv_ground < e.hard_ground / 3.0);
}

/// The Stanford bunny from ../shared/assets (69k triangles, 223 boundary edges in its base): an
/// open scanned mesh. Skipped when the assets are absent (a user's clone has none).
#[test]
fn stanford_bunny_open_scan_when_present() {
    let Some(path) = skip::asset("the bunny as an open scan", "stanford-bunny/stanford-bunny.obj") else { return };
    let toml = format!(
        r#"
[camera]
eye = [0.0, 0.25, 0.45]
target = [0.0, 0.09, 0.0]
width = 128
height = 128
[[light]]
kind = "rect"
center = [0.1, 0.5, 0.15]
u = [0.12, 0.0, 0.0]
v = [0.0, 0.0, 0.12]
[[object]]
name = "ground"
primitive = "plane"
size = 1.0
translate = [0.0, 0.033, 0.0]
casts_shadow = false
[[object]]
mesh = "{}"
"#,
        path.display()
    );
    let sc = penumbra::scene::file::parse_scene(&toml, Path::new("/"), Path::new("bunny.toml")).unwrap();
    let run = |m: Method| render(&sc, &RenderOptions { method: m, ..Default::default() }).unwrap();
    let (ssv, rt) = (run(Method::Ssv), run(Method::Rt { samples: 256 }));
    let x = |f: &penumbra::Frame| f.vbuffers[0].iter().map(|v| v.x).collect::<Vec<f32>>();
    let view = penumbra::raster::View::new(&sc.camera);
    let (g, _) = penumbra::raster::rasterize(&sc, &view, true);
    let ground: Vec<bool> = g.pixels.to_row_major().iter().map(|p| p.is_hit() && p.mesh == 0).collect();
    let e = compare(&x(&rt), &x(&ssv), &ground);
    eprintln!(
        "bunny: ssv vs rt:256 on the ground: MAE {:.4} penumbra MAE {:.4} max {:.3} ({} penumbra px)",
        e.mae, e.penumbra_mae, e.max_abs, e.penumbra_pixels
    );
    assert!(x(&ssv).iter().all(|v| v.is_finite()));
    assert!(e.penumbra_pixels > 300);
    // Measured: MAE 0.0011 over the ground (rt:256 noise is ~1.5e-3 in the penumbra).
    assert!(e.mae < 0.003, "MAE {}", e.mae);
}
