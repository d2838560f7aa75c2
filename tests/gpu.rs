//! The GPU backend (feature `gpu`) against the CPU path, stage by stage, on Mesa's lavapipe in
//! CI: the depth pass (G-buffer), the shadow passes on the CPU's own G-buffer (pass 1 alone =
//! `hard`, both passes = `ssv`, the 8-bit V-buffer), whole GPU frames, the analytic quad case,
//! the eye inside a shadow volume, and the errors for what the GPU path does not cover.
//!
//! Skips without a GPU adapter, except under CI (`CI` = 1, true or yes), where that is a failure.
#![cfg(feature = "gpu")]

mod common;
use common::*;
use glam::Vec3;
use penumbra::pipeline::Backend;
use penumbra::raster::{GBuffer, View, rasterize};
use penumbra::visibility::{Stats, Visibility};
use penumbra::volumes::{CoverageMode, HardShadows, SoftShadowVolumes};
use penumbra::{Method, RenderOptions, Renderer, Scene};

/// True when a GPU adapter is there; otherwise skips (prints why), or fails under CI.
fn gpu() -> bool {
    match penumbra::gpu::context() {
        Ok(g) => {
            eprintln!("GPU: {}", g.name());
            true
        }
        Err(e) => {
            no_gpu("GPU test", e);
            false
        }
    }
}

/// A shipped scene at a test size (lavapipe runs the shaders on the CPU's cores).
fn shipped(name: &str, w: u32, h: u32) -> Scene {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut s = penumbra::scene::file::load_scene(&dir.join(name)).unwrap();
    s.camera.width = w;
    s.camera.height = h;
    s
}

/// The scenes the issue names: quad, default, fig6, fig17, sphere light, textured (fig12).
const SCENES: [&str; 6] =
    ["quad.toml", "default.toml", "fig6_simple.toml", "fig17_box_large_light.toml", "sphere_light.toml", "fig12_two_colour.toml"];

/// Pixels next to an eye-view silhouette, from the CPU G-buffer: a pixel whose 3×3
/// neighbourhood (itself included) holds a pixel of other hit status, of another mesh, or
/// whose view depth differs by more than 2% from its own. There the GPU's rasterization rules
/// may pick another surface than the CPU's exact edge functions (and so another receiver point:
/// other V and depth), which is not an error of either.
fn silhouette_mask(g: &GBuffer) -> Vec<bool> {
    let (w, h) = (g.width as i64, g.height as i64);
    let mut m = vec![false; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            let p = *g.pixels.get(x as u32, y as u32);
            let mut edge = false;
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (qx, qy) = (x + dx, y + dy);
                    if qx < 0 || qy < 0 || qx >= w || qy >= h {
                        continue;
                    }
                    let q = *g.pixels.get(qx as u32, qy as u32);
                    edge |= p.is_hit() != q.is_hit() || (p.is_hit() && (p.mesh != q.mesh || (p.t - q.t).abs() > 0.02 * p.t));
                }
            }
            m[(y * w + x) as usize] = edge;
        }
    }
    m
}

/// MAE and max of |a − b| over the pixels where `keep`, and how many were compared; panics on
/// a NaN in either.
fn diff(a: &[Vec3], b: &[Vec3], keep: impl Fn(usize) -> bool) -> (f64, f64, usize) {
    let (mut sum, mut max, mut n) = (0.0f64, 0.0f64, 0usize);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(x.is_finite() && y.is_finite(), "pixel {i}: NaN or infinity ({x} vs {y})");
        if !keep(i) {
            continue;
        }
        let d = (*x - *y).abs().max_element() as f64;
        sum += d;
        max = max.max(d);
        n += 1;
    }
    (sum / n.max(1) as f64, max, n)
}

/// Per-stage tolerances on the CPU's G-buffer. Both paths run the same f32 expressions on the
/// same inputs; what differs is rounding the shader compiler may change (a fused multiply-add,
/// the driver's atan2 for sphere lights). Measured on lavapipe (LLVM 15), 160×120: rect lights
/// (textured and coverage-texture too) max 3.0e-7, sphere light max 3.1e-6, MAE ≤ 8.1e-8;
/// `hard` and every 8-bit V-buffer bit-equal (asserted so, [`bit_equal`]).
const MAE_TOL: f64 = 2e-7;
const MAX_RECT: f64 = 6e-7;
const MAX_SPHERE: f64 = 6e-6;

/// The largest difference a stage may have for `sc`'s first light.
fn max_tol(sc: &Scene) -> f64 {
    if matches!(sc.lights[0].shape, penumbra::scene::LightShape::Sphere { .. }) { MAX_SPHERE } else { MAX_RECT }
}

/// The first pixel (and its values) where `a` and `b` differ in any bit, over `keep`.
fn bit_equal(a: &[Vec3], b: &[Vec3], keep: impl Fn(usize) -> bool) -> Option<(usize, Vec3, Vec3)> {
    let bits = |v: &Vec3| v.to_array().map(f32::to_bits);
    a.iter().zip(b).enumerate().find(|(i, (x, y))| keep(*i) && bits(x) != bits(y)).map(|(i, (x, y))| (i, *x, *y))
}

#[test]
fn depth_pass_matches_the_cpu() {
    if !gpu() {
        return;
    }
    for name in SCENES {
        let sc = shipped(name, 160, 120);
        let view = View::new(&sc.camera);
        let (cpu, _) = rasterize(&sc, &view, false);
        let (g, hits) = penumbra::gpu::rasterize(&sc, &view).unwrap();
        let mask = silhouette_mask(&cpu);
        let (mut worst, mut n, mut masked) = (0.0f64, 0usize, 0usize);
        for y in 0..view.height {
            for x in 0..view.width {
                let (a, b) = (cpu.pixels.get(x, y), g.pixels.get(x, y));
                assert!(!b.t.is_nan(), "{name}: NaN depth at ({x}, {y})");
                if mask[(y * view.width + x) as usize] {
                    masked += 1;
                    continue;
                }
                assert_eq!(a.is_hit(), b.is_hit(), "{name}: ({x}, {y}) hit on one path only");
                assert_eq!(a.mesh, b.mesh, "{name}: ({x}, {y}) sees another mesh");
                if a.is_hit() {
                    let rel = ((a.t - b.t).abs() / a.t) as f64;
                    worst = worst.max(rel);
                    n += 1;
                }
            }
        }
        eprintln!("{name}: depth max relative difference {worst:.2e} over {n} px ({masked} silhouette px masked), {hits} hit");
        // 1e-5 relative: the GPU interpolates the view depth in f32 (~1e-7 relative per
        // operation); a wrong projection or pixel mapping errs by > 1e-3.
        assert!(worst <= 1e-5, "{name}: depth differs by {worst:.2e} relative");
        assert!(n > 5000 && masked * 5 < n, "{name}: the mask must leave most pixels ({n} compared, {masked} masked)");
    }
}

/// (label, CPU method, GPU method, V-buffer bits, rect kernel).
type Case = (String, Box<dyn Visibility>, Method, u8, penumbra::pass2::Kernel);

#[test]
fn shadow_passes_on_the_cpu_g_buffer_match_the_cpu() {
    if !gpu() {
        return;
    }
    use penumbra::coverage::texture::Filter;
    use penumbra::pass2::Kernel;
    let scenes = SCENES.iter().copied().chain(["fig13_sixteen_lights.toml"]);
    for name in scenes {
        let sc = shipped(name, 160, 120);
        let textured = sc.lights[0].texture.is_some() || sc.lights[0].video.is_some();
        let rect = matches!(sc.lights[0].shape, penumbra::scene::LightShape::Rect { .. });
        with_context(&sc, |ctx| {
            // Pass 1 alone (hard); both passes (ssv) with either rect kernel and the 8-bit
            // V-buffer; the coverage texture with each filter (ssv-tex; a textured light's ssv).
            let mut cases: Vec<Case> = vec![("hard".into(), Box::new(HardShadows), Method::Hard, 32, Kernel::Packet)];
            let exact = |bits, k| Box::new(SoftShadowVolumes::new(CoverageMode::Exact, bits, k));
            for k in [Kernel::Packet, Kernel::Scalar] {
                cases.push((format!("ssv {k:?}"), exact(32, k), Method::Ssv, 32, k));
                if !textured {
                    cases.push((format!("ssv+8bit {k:?}"), exact(8, k), Method::Ssv, 8, k));
                }
            }
            if rect && !textured {
                for (n, filter) in [(16, Filter::Quadrilinear), (8, Filter::Bilinear), (8, Filter::Nearest)] {
                    let m = Method::SsvTex { n, filter };
                    for bits in [32, 8] {
                        let cpu = Box::new(SoftShadowVolumes::new(CoverageMode::Texture { n, filter }, bits, Kernel::Packet));
                        cases.push((format!("{}/{bits}", m.label()), cpu, m.clone(), bits, Kernel::Packet));
                    }
                }
            }
            for (label, cpu_m, method, bits, kernel) in cases {
                let g = penumbra::gpu::GpuShadows::new(method.volume_method(bits, kernel).expect("a shadow volume method"));
                let (mut s_cpu, mut s_gpu) = (Stats::default(), Stats::default());
                let cpu = cpu_m.light(ctx, 0, &mut s_cpu).unwrap();
                let gpu = g.light(ctx, 0, &mut s_gpu).unwrap();
                let (mae, max, n) = diff(&cpu, &gpu, |i| ctx.receiver[i]);
                eprintln!("{name} {label}: MAE {mae:.2e}, max {max:.2e} over {n} px");
                if method == Method::Hard || bits == 8 {
                    // The README's "bit-equal for hard and the 8-bit mode": pass 1 adds exact
                    // ±1 steps; the 8-bit V-buffer rounds each contribution to 1/63 first.
                    let d = bit_equal(&cpu, &gpu, |i| ctx.receiver[i]);
                    assert!(d.is_none(), "{name} {label}: not bit-equal, (pixel, CPU, GPU) {d:?}");
                } else {
                    let max_tol = max_tol(&sc);
                    assert!(
                        mae <= MAE_TOL && max <= max_tol,
                        "{name} {label}: MAE {mae:.2e} (bound {MAE_TOL:e}), max {max:.2e} (bound {max_tol:e})"
                    );
                }
                // The same work was done: pass-1 and pass-2 pixel counts, coverage evaluations.
                assert_eq!(s_cpu.pixels_pass1, s_gpu.pixels_pass1, "{name} {label}: pass-1 pixels");
                assert_eq!(s_cpu.pixels_pass2, s_gpu.pixels_pass2, "{name} {label}: pass-2 pixels");
                assert_eq!(s_cpu.pixel_wedge_evaluations, s_gpu.pixel_wedge_evaluations, "{name} {label}: evaluations");
                // The scene has shadows to compare.
                assert!(cpu.iter().filter(|v| v.x < 0.5).count() > 100, "{name} {label}: no shadow in view");
                // Deterministic: a second GPU run gives the same bits.
                let again = g.light(ctx, 0, &mut Stats::default()).unwrap();
                assert!(
                    gpu.iter().zip(&again).all(|(a, b)| a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits)),
                    "{name} {label}: GPU run not deterministic"
                );
            }
        });
    }
}

#[test]
fn whole_gpu_frames_match_the_cpu_outside_silhouettes() {
    if !gpu() {
        return;
    }
    for name in SCENES {
        let sc = shipped(name, 160, 120);
        let textured = sc.lights[0].texture.is_some() || sc.lights[0].video.is_some();
        let r = Renderer::new(&sc).unwrap();
        let view = View::new(&sc.camera);
        let mask = silhouette_mask(&rasterize(&sc, &view, false).0);
        let methods: &[(Method, u8)] =
            if textured { &[(Method::Hard, 32), (Method::Ssv, 32)] } else { &[(Method::Hard, 32), (Method::Ssv, 32), (Method::Ssv, 8)] };
        for (m, bits) in methods {
            let opts = RenderOptions { method: m.clone(), vbuffer_bits: *bits, ..Default::default() };
            let cpu = r.render(&r.params(), &opts).unwrap();
            let gpu = r.render(&r.params(), &RenderOptions { backend: Backend::Gpu, ..opts.clone() }).unwrap();
            let keep = |i: usize| cpu.receiver[i] && !mask[i];
            let (mae, max, n) = diff(&cpu.vbuffers[0], &gpu.vbuffers[0], keep);
            let (imae, imax, _) = diff(&cpu.color, &gpu.color, keep);
            eprintln!("{name} {} {bits}-bit: V MAE {mae:.2e} max {max:.2e}; image MAE {imae:.2e} max {imax:.2e} over {n} px", m.label());
            // On the GPU's own depth a receiver point differs from the CPU's by rounding, and so
            // does V where the coverage is steep: measured V MAE ≤ 5.4e-7, max 1.1e-3 (default
            // scene's ssv); `hard` bit-equal outside the mask (measured on all six scenes). The
            // 8-bit V-buffer quantizes each contribution to 1/63, and that rounding can move one
            // contribution across a half level: max one level (measured 1/63 on the default
            // scene, 0 elsewhere), MAE 1.2e-6. The image: MAE ≤ 9.5e-8, max 1.4e-5.
            let label = m.label();
            if *m == Method::Hard {
                let d = bit_equal(&cpu.vbuffers[0], &gpu.vbuffers[0], keep);
                assert!(d.is_none(), "{name} hard: V not bit-equal outside the mask, (pixel, CPU, GPU) {d:?}");
            }
            let (mae_tol, max_tol) = if *bits == 8 { (3e-6, 1.0 / 63.0 + 1e-6) } else { (1.5e-6, 2.5e-3) };
            assert!(
                mae <= mae_tol && max <= max_tol,
                "{name} {label} {bits}-bit: V MAE {mae:.2e} (bound {mae_tol:e}), max {max:.2e} (bound {max_tol:e})"
            );
            assert!(
                imae <= 2.5e-7 && imax <= 3e-5,
                "{name} {label} {bits}-bit: image MAE {imae:.2e} (bound 2.5e-7), max {imax:.2e} (bound 3e-5)"
            );
            assert!(n * 10 > cpu.receiver.iter().filter(|&&r| r).count() * 8, "{name}: the mask must leave most receivers");
        }
    }
}

#[test]
fn analytic_quad_case_is_exact_on_the_gpu() {
    if !gpu() {
        return;
    }
    // tests/ssv.rs's physically exact case (a quad parallel to the rect light): measured max
    // 2.3e-7 of the analytic visibility (the CPU's is within the same f32 rounding), bound 1e-6.
    let light = down_light(Vec3::new(0.3, 3.0, 0.2), 1.2, 0.8);
    let q = [Vec3::new(-0.4, 1.5, -0.4), Vec3::new(-0.4, 1.5, 0.4), Vec3::new(0.4, 1.5, 0.4), Vec3::new(0.4, 1.5, -0.4)];
    let sc = scene(vec![ground(4.0), polygon(&q, material(true))], camera(128, 96), light.clone());
    let f = penumbra::render(&sc, &RenderOptions { backend: Backend::Gpu, ..Default::default() }).unwrap();
    let view = View::new(&sc.camera);
    // The receiver points of the GPU's own G-buffer.
    let (g, _) = penumbra::gpu::rasterize(&sc, &view).unwrap();
    let penumbra::scene::LightShape::Rect { u, v: lv } = light.shape else { unreachable!() };
    let occ: Vec<glam::DVec3> = q.iter().map(|p| p.as_dvec3()).collect();
    let (mut worst, mut pen) = (0.0f64, 0usize);
    for y in 0..96 {
        for x in 0..128 {
            let Some(hit) = g.hit(x, y) else { continue };
            if hit.mesh != 0 {
                continue;
            }
            let p = g.point(&view, x, y).unwrap().as_dvec3();
            let a = analytic_visibility(light.center.as_dvec3(), u.as_dvec3(), lv.as_dvec3(), &occ, p);
            pen += (a > 1e-6 && a < 1.0 - 1e-6) as usize;
            worst = worst.max((a - f.vbuffers[0][(y * 128 + x) as usize].x as f64).abs());
        }
    }
    eprintln!("GPU: max |V - analytic| = {worst:.3e} over {pen} penumbra px");
    assert!(pen > 500, "the test must exercise the penumbra ({pen} px)");
    assert!(worst < 1e-6, "max |V - analytic| = {worst}");
}

#[test]
fn eye_inside_a_shadow_volume_matches_the_cpu() {
    if !gpu() {
        return;
    }
    // The eye below a box (inside its shadow volume from the light centre), looking at the
    // ground: the V-buffer starts at 1 − 1 on both paths.
    let (lo, hi) = (Vec3::new(-0.6, 1.8, -0.6), Vec3::new(0.6, 2.2, 0.6));
    let cam = penumbra::scene::Camera {
        eye: Vec3::new(0.975 - 5e-5, 1.2, 0.2),
        target: Vec3::new(-1.5, 0.0, 0.2),
        up: Vec3::Z,
        fov_y: 50.0,
        width: 96,
        height: 72,
        near: 0.01,
    };
    let sc = scene(vec![ground(4.0), box_mesh(lo, hi, false)], cam, down_light(Vec3::new(0.3, 3.0, 0.2), 1.2, 0.8));
    with_context(&sc, |ctx| {
        for (method, cpu_m) in [
            (Method::Hard, Box::new(HardShadows) as Box<dyn Visibility>),
            (Method::Ssv, Box::new(SoftShadowVolumes::new(CoverageMode::Exact, 32, penumbra::pass2::Kernel::Scalar))),
        ] {
            let mut s = Stats::default();
            let cpu = cpu_m.light(ctx, 0, &mut Stats::default()).unwrap();
            let gpu = penumbra::gpu::GpuShadows::new(method.volume_method(32, Default::default()).unwrap()).light(ctx, 0, &mut s).unwrap();
            assert_eq!(s.eye_volume_count, 1, "the eye is inside the box's shadow volume");
            let (mae, max, _) = diff(&cpu, &gpu, |i| ctx.receiver[i]);
            eprintln!("eye inside, {}: MAE {mae:.2e} max {max:.2e}", method.label());
            if method == Method::Hard {
                let d = bit_equal(&cpu, &gpu, |i| ctx.receiver[i]);
                assert!(d.is_none(), "eye inside, hard: not bit-equal, (pixel, CPU, GPU) {d:?}");
            }
            // Measured: hard 0, ssv MAE 2.2e-8, max 1.5e-7.
            assert!(mae <= MAE_TOL && max <= MAX_RECT, "{}: MAE {mae:.2e}, max {max:.2e}", method.label());
            let dark = gpu.iter().filter(|v| v.x < 0.1).count();
            assert!(dark > 200, "the view must contain umbra ({dark} px)");
        }
    });
}

#[test]
fn what_the_gpu_does_not_cover_is_a_clear_error() {
    if !gpu() {
        return;
    }
    // As on the CPU: a textured light needs the 32-bit V-buffer, a coverage texture a rect light.
    let sc = shipped("fig12_two_colour.toml", 32, 32);
    let e = penumbra::render(&sc, &RenderOptions { backend: Backend::Gpu, vbuffer_bits: 8, ..Default::default() }).unwrap_err().to_string();
    assert!(e.contains("textured lights need 32 bits"), "{e}");
    let sc = shipped("sphere_light.toml", 32, 32);
    let opts = RenderOptions { backend: Backend::Gpu, method: Method::parse("ssv-tex:8").unwrap(), ..Default::default() };
    let e = penumbra::render(&sc, &opts).unwrap_err().to_string();
    assert!(e.contains("need a rect light"), "{e}");
    // Methods the GPU path does not run.
    let sc = shipped("quad.toml", 32, 32);
    for m in ["rt:4", "accum:4", "ssv-dc:4", "sm", "pcss"] {
        let opts = RenderOptions { backend: Backend::Gpu, method: Method::parse(m).unwrap(), ..Default::default() };
        let e = penumbra::render(&sc, &opts).unwrap_err().to_string();
        assert!(e.contains("covers the methods hard, ssv and ssv-tex") && e.contains("--backend cpu"), "{m}: {e}");
    }
}

#[test]
fn no_adapter_is_an_error_not_a_panic() {
    // Runs everywhere (no GPU needed): the CLI with Vulkan pointed at no driver.
    let dir = std::env::temp_dir().join(format!("penumbra-gpu-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_penumbra"))
        .args(["render", "--backend", "gpu", "--width", "16", "--height", "16", "-q", "-o"])
        .arg(dir.join("x.png"))
        .env("WGPU_BACKEND", "vulkan")
        .env("VK_ICD_FILENAMES", dir.join("none.json"))
        .env("VK_DRIVER_FILES", dir.join("none.json"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert!(err.contains("no GPU adapter found"), "stderr: {err}");
    assert!(!err.contains("panicked"), "stderr: {err}");
}

/// One front end for both backends: a 1024² light texture is box-filtered to the same 128²
/// copy before the coverage texture is built on the CPU and on the GPU (the GPU used to build
/// from the full texture: another table, other V, and seconds of build). Both backends then
/// read the same table with the same expressions: the per-stage tolerances apply, on the
/// CPU's G-buffer, for `ssv` (a textured light's 32² quadrilinear table) and `ssv-tex:16`.
#[test]
fn large_light_texture_gives_the_cpu_v_buffer_on_the_gpu() {
    if !gpu() {
        return;
    }
    let n = 1024u32;
    let h = 1.5;
    let q = [Vec3::new(-0.4, h, -0.4), Vec3::new(-0.4, h, 0.4), Vec3::new(0.4, h, 0.4), Vec3::new(0.4, h, -0.4)];
    let mut sc = scene(vec![ground(4.0), polygon(&q, material(true))], camera(96, 72), down_light(Vec3::new(0.3, 3.0, 0.2), 1.2, 1.2));
    sc.lights[0].texture = Some(std::sync::Arc::new(gradient_checker_texture(n, 0.3)));
    use penumbra::coverage::texture::Filter;
    with_context(&sc, |ctx| {
        for (label, mode) in
            [("ssv", CoverageMode::Exact), ("ssv-tex:16:quad", CoverageMode::Texture { n: 16, filter: Filter::Quadrilinear })]
        {
            let (mut s_cpu, mut s_gpu) = (Stats::default(), Stats::default());
            let cpu = SoftShadowVolumes::new(mode, 32, Default::default()).light(ctx, 0, &mut s_cpu).unwrap();
            let vm = penumbra::volumes::VolumeMethod::soft(mode, 32, Default::default());
            let gpu = penumbra::gpu::GpuShadows::new(vm).light(ctx, 0, &mut s_gpu).unwrap();
            let (mae, max, px) = diff(&cpu, &gpu, |i| ctx.receiver[i]);
            eprintln!("1024² light texture, {label}: MAE {mae:.2e}, max {max:.2e} over {px} px");
            // Measured: MAE ≤ 7.9e-10, max 6.0e-8 (both).
            assert!(mae <= MAE_TOL && max <= MAX_RECT, "{label}: MAE {mae:.2e}, max {max:.2e}");
            assert_eq!(s_cpu.coverage_texture_bytes, s_gpu.coverage_texture_bytes, "{label}: the same table size");
            // The light is not uniform in this view: a coloured penumbra, not a grey one.
            assert!(cpu.iter().any(|v| (v.x - v.z).abs() > 0.05), "{label}: the texture's colour shows in the V-buffer");
        }
    });
}

/// A video light on the GPU (README: the GPU path covers video lights): whole frames of
/// `fire_light.toml` at two times, each video frame's V-buffer on the GPU within the whole-frame
/// bounds of the CPU's outside the silhouette mask, and the two frames' shadows differ (each
/// backend follows the video).
#[test]
fn video_light_frames_match_the_cpu() {
    if !gpu() {
        return;
    }
    let sc = shipped("fire_light.toml", 96, 72);
    assert!(sc.lights[0].video.is_some());
    let r = Renderer::new(&sc).unwrap();
    let mask = silhouette_mask(&rasterize(&sc, &View::new(&sc.camera), false).0);
    for m in [Method::Hard, Method::Ssv, Method::parse("ssv-tex:8:nearest").unwrap()] {
        let mut frames = Vec::new();
        for time in [0.0, 0.5] {
            let params = penumbra::FrameParams { time, ..r.params() };
            let opts = RenderOptions { method: m.clone(), ..Default::default() };
            let cpu = r.render(&params, &opts).unwrap();
            let gpu = r.render(&params, &RenderOptions { backend: Backend::Gpu, ..opts }).unwrap();
            let keep = |i: usize| cpu.receiver[i] && !mask[i];
            let (mae, max, n) = diff(&cpu.vbuffers[0], &gpu.vbuffers[0], keep);
            eprintln!("fire t = {time} {}: V MAE {mae:.2e} max {max:.2e} over {n} px", m.label());
            if m == Method::Hard {
                let d = bit_equal(&cpu.vbuffers[0], &gpu.vbuffers[0], keep);
                assert!(d.is_none(), "fire t = {time} hard: V not bit-equal outside the mask, (pixel, CPU, GPU) {d:?}");
            }
            // Measured (lavapipe): MAE ≤ 2.9e-7, max ≤ 3.1e-5 (ssv, the textured light's
            // coverage table), 2.1e-5 (ssv-tex); hard bit-equal.
            assert!(mae <= 6e-7 && max <= 6e-5, "fire t = {time} {}: V MAE {mae:.2e}, max {max:.2e}", m.label());
            frames.push((cpu, gpu));
        }
        if m != Method::Hard {
            let (a, b) = (&frames[0], &frames[1]);
            let (moved, ..) = diff(&a.0.vbuffers[0], &b.0.vbuffers[0], |i| a.0.receiver[i]);
            let (moved_gpu, ..) = diff(&a.1.vbuffers[0], &b.1.vbuffers[0], |i| a.1.receiver[i]);
            eprintln!("fire {}: V MAE between the video frames {moved:.2e} (CPU), {moved_gpu:.2e} (GPU)", m.label());
            assert!(moved > 1e-3 && moved_gpu > 1e-3, "{}: the video frames must change V ({moved:e}, {moved_gpu:e})", m.label());
        }
    }
}
