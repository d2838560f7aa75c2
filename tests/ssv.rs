//! Soft shadow volumes against exact answers: the physically exact single convex occluder case
//! (paper §5.3), point-light convergence, open casters, eye inside a volume, near-plane cuts.

mod common;
use common::*;
use glam::{DVec3, Vec3};
use penumbra::raster::{View, rasterize};
use penumbra::{Method, RenderOptions, render};

fn v_of(scene: &penumbra::Scene, method: Method) -> Vec<f32> {
    let f = render(scene, &RenderOptions { method, ..Default::default() }).unwrap();
    f.vbuffers[0].iter().map(|v| v.x).collect()
}

/// Max |V − analytic| over receiver pixels of the ground, for one convex occluder.
fn max_error_vs_analytic(occluder: &[Vec3]) -> (f64, usize) {
    let light = down_light(Vec3::new(0.3, 3.0, 0.2), 1.2, 0.8);
    let sc = scene(vec![ground(4.0), polygon(occluder, material(true))], camera(128, 96), light.clone());
    let v = v_of(&sc, Method::Ssv);
    let view = View::new(&sc.camera);
    let (g, _) = rasterize(&sc, &view, true);
    let penumbra::scene::LightShape::Rect { u, v: lv } = light.shape else { unreachable!() };
    let occ: Vec<DVec3> = occluder.iter().map(|p| p.as_dvec3()).collect();
    let (mut worst, mut penumbra_px) = (0.0f64, 0usize);
    for y in 0..96 {
        for x in 0..128 {
            let Some(hit) = g.hit(x, y) else { continue };
            if hit.mesh != 0 {
                continue; // the occluder itself
            }
            let p = g.point(&view, x, y).unwrap().as_dvec3();
            let a = analytic_visibility(light.center.as_dvec3(), u.as_dvec3(), lv.as_dvec3(), &occ, p);
            if a > 1e-6 && a < 1.0 - 1e-6 {
                penumbra_px += 1;
            }
            worst = worst.max((a - v[(y * 128 + x) as usize] as f64).abs());
        }
    }
    eprintln!("max |V - analytic| = {worst:.3e} over {penumbra_px} penumbra px");
    (worst, penumbra_px)
}

/// The paper calls this case physically exact; the only error left is f32 rounding in the
/// projection and clipping (relative ~1e-6 of the light's area per edge, 4 edges).
/// Measured: 2.5e-7 (f32 epsilon level); the issue asks for 1e-4, we hold 1e-5.
const EXACT_TOL: f64 = 1e-5;

#[test]
fn quad_parallel_to_light_is_exact() {
    let h = 1.5;
    let q = [Vec3::new(-0.4, h, -0.4), Vec3::new(-0.4, h, 0.4), Vec3::new(0.4, h, 0.4), Vec3::new(0.4, h, -0.4)];
    let (err, pen) = max_error_vs_analytic(&q);
    assert!(pen > 500, "the test must exercise the penumbra ({pen} px)");
    assert!(err < EXACT_TOL, "max |V - analytic| = {err}");
}

#[test]
fn tilted_quad_and_triangle_are_exact() {
    let tilted = [Vec3::new(-0.5, 1.2, -0.3), Vec3::new(-0.3, 1.6, 0.5), Vec3::new(0.5, 1.9, 0.3), Vec3::new(0.3, 1.5, -0.5)];
    let (err, pen) = max_error_vs_analytic(&tilted);
    assert!(pen > 500 && err < EXACT_TOL, "tilted: {err} ({pen} px)");
    let tri = [Vec3::new(-0.6, 1.4, -0.4), Vec3::new(0.1, 1.2, 0.6), Vec3::new(0.6, 1.7, -0.3)];
    let (err, pen) = max_error_vs_analytic(&tri);
    assert!(pen > 500 && err < EXACT_TOL, "triangle: {err} ({pen} px)");
}

fn quad_scene(occ: penumbra::scene::Mesh, cam: penumbra::scene::Camera) -> penumbra::Scene {
    scene(vec![ground(4.0), occ], cam, down_light(Vec3::new(0.3, 3.0, 0.2), 1.2, 0.8))
}

fn unit_quad(h: f32) -> [Vec3; 4] {
    [Vec3::new(-0.4, h, -0.4), Vec3::new(-0.4, h, 0.4), Vec3::new(0.4, h, 0.4), Vec3::new(0.4, h, -0.4)]
}

#[test]
fn shrinking_light_converges_to_hard_shadow() {
    let q = unit_quad(1.5);
    let mut last = f64::INFINITY;
    for size in [0.8f32, 0.2, 0.05, 0.0125] {
        let mut sc = quad_scene(polygon(&q, material(true)), camera(128, 96));
        sc.lights[0] = down_light(Vec3::new(0.3, 3.0, 0.2), size, size);
        let soft = v_of(&sc, Method::Ssv);
        let hard = v_of(&sc, Method::Hard);
        let mae = soft.iter().zip(&hard).map(|(a, b)| (a - b).abs() as f64).sum::<f64>() / soft.len() as f64;
        // The penumbra width is proportional to the light size, so the number of pixel centres
        // inside it, and the mean difference, shrink about 4× per step; pixel discretization of
        // a band only a few pixels wide makes it noisy (measured 2.9× at the third step), so
        // we require 2× per step.
        assert!(mae < last / 2.0 || mae < 1e-6, "size {size}: mae {mae} vs previous {last}");
        last = mae;
    }
    assert!(last < 2e-3, "smallest light still differs from hard shadows by {last}");
}

#[test]
fn open_sheet_two_sided_facing_away_matches_facing() {
    let q = unit_quad(1.5);
    let facing = v_of(&quad_scene(polygon(&q, material(true)), camera(96, 72)), Method::Ssv);
    let mut rev = q;
    rev.reverse();
    let mut m = material(true);
    m.two_sided = true;
    let away = v_of(&quad_scene(polygon(&rev, m), camera(96, 72)), Method::Ssv);
    let worst = facing.iter().zip(&away).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-5, "two-sided sheet facing away differs by {worst}");
    // And without two_sided, a sheet facing away casts nothing (documented rule).
    let none = v_of(&quad_scene(polygon(&rev, material(true)), camera(96, 72)), Method::Ssv);
    assert!(none.iter().all(|&v| v == 1.0));
}

#[test]
fn hole_in_far_side_casts_same_shadow() {
    let (lo, hi) = (Vec3::new(-0.4, 1.0, -0.3), Vec3::new(0.4, 1.6, 0.3));
    let closed = v_of(&quad_scene(box_mesh(lo, hi, false), camera(96, 72)), Method::Ssv);
    let open = v_of(&quad_scene(box_mesh(lo, hi, true), camera(96, 72)), Method::Ssv);
    assert!(closed.iter().any(|&v| v < 0.01), "the box must cast an umbra");
    // Pixels that see the box's inside through the hole differ legitimately; compare the ground
    // only, i.e. where both renders see the same surface: V must agree exactly there.
    let sc = quad_scene(box_mesh(lo, hi, true), camera(96, 72));
    let view = View::new(&sc.camera);
    let (g, _) = rasterize(&sc, &view, true);
    let mut cmp = 0;
    for y in 0..72 {
        for x in 0..96 {
            if g.hit(x, y).is_some_and(|h| h.mesh == 0) {
                let i = (y * 96 + x) as usize;
                assert!((closed[i] - open[i]).abs() < 1e-6, "pixel ({x},{y}): {} vs {}", closed[i], open[i]);
                cmp += 1;
            }
        }
    }
    assert!(cmp > 3000);
}

#[test]
fn eye_inside_volume_and_near_plane_cut_match_outside_view() {
    // Reference: eye outside every volume. Then the eye inside the box's shadow volume (below
    // the box, looking at the ground), and a near plane far enough to cut the volume.
    let (lo, hi) = (Vec3::new(-0.6, 1.8, -0.6), Vec3::new(0.6, 2.2, 0.6));
    let target = Vec3::new(-1.5, 0.0, 0.2);
    let mk = |eye: Vec3, near: f32| {
        let cam = penumbra::scene::Camera { eye, target, up: Vec3::Z, fov_y: 50.0, width: 96, height: 72, near };
        quad_scene(box_mesh(lo, hi, false), cam)
    };
    // The hard shadow quad through the box's top edge x = 0.6 (silhouette from the light centre
    // (0.3, 3, 0.2)) passes x = 0.3 + 0.3·(3 − y)/0.8 = 0.975 at y = 1.2: put the eye 5e-5 inside
    // and 5e-5 outside that wall. Pixels then move by ~0.003 px, so V must agree except on
    // the few pixels straddling a shadow boundary.
    let inside = mk(Vec3::new(0.975 - 5e-5, 1.2, 0.2), 0.01);
    let outside = mk(Vec3::new(0.975 + 5e-5, 1.2, 0.2), 0.01);
    assert_eq!(render(&outside, &RenderOptions::default()).unwrap().stats.eye_volume_count, 0);
    let f_in = render(&inside, &RenderOptions::default()).unwrap();
    assert_eq!(f_in.stats.eye_volume_count, 1, "the eye is inside the box's shadow volume");
    let v_in: Vec<f32> = f_in.vbuffers[0].iter().map(|v| v.x).collect();
    assert!(v_in.iter().all(|v| v.is_finite()));
    let v_out = v_of(&outside, Method::Ssv);
    let diff = v_in.iter().zip(&v_out).filter(|(a, b)| (*a - *b).abs() > 1e-3).count();
    assert!(diff < v_in.len() / 200, "{diff} pixels differ");
    // Near plane cutting the volume: same view, near plane at 0.5 (the volume's side walls pass
    // within 0.5 of the eye). The ground is farther than 0.5, so every pixel still sees it.
    let cut = mk(Vec3::new(0.975 - 5e-5, 1.2, 0.2), 0.5);
    let v_cut = v_of(&cut, Method::Ssv);
    let diff = v_in.iter().zip(&v_cut).filter(|(a, b)| (*a - *b).abs() > 1e-3).count();
    assert!(diff < v_in.len() / 200, "near plane: {diff} pixels differ");
    let (dark, lit) = (v_in.iter().filter(|&&v| v < 0.1).count(), v_in.iter().filter(|&&v| v > 0.95).count());
    assert!(dark > 200 && lit > 200, "view must contain umbra and light ({dark} dark, {lit} lit)");
}

#[test]
fn one_and_three_threads_are_bit_identical() {
    let (lo, hi) = (Vec3::new(-0.4, 1.0, -0.3), Vec3::new(0.4, 1.6, 0.3));
    let sc = quad_scene(box_mesh(lo, hi, false), camera(150, 110));
    let seq = render(&sc, &RenderOptions { sequential: true, ..Default::default() }).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
    let par = pool.install(|| render(&sc, &RenderOptions::default()).unwrap());
    let bits = |f: &penumbra::Frame| f.color.iter().chain(&f.vbuffers[0]).flat_map(|v| v.to_array().map(f32::to_bits)).collect::<Vec<_>>();
    assert_eq!(bits(&seq), bits(&par));
}

#[test]
fn sphere_light_single_quad_matches_reference() {
    // A planar convex occluder has the same silhouette from every light point, so SSV is exact
    // for the sphere too; the only error left is the reference's sampling error (rt:1024 with
    // stratified concentric disk samples: measured MAE 3.6e-4, max 0.011 on this scene).
    let q = unit_quad(1.5);
    let mut sc = quad_scene(polygon(&q, material(true)), camera(96, 72));
    sc.lights[0] = penumbra::scene::Light::sphere(Vec3::new(0.3, 3.0, 0.2), 0.5);
    let f = |m| render(&sc, &RenderOptions { method: m, ..Default::default() }).unwrap();
    let (ssv, rt) = (f(Method::Ssv), f(Method::Rt { samples: 1024 }));
    let view = View::new(&sc.camera);
    let (g, _) = rasterize(&sc, &view, true);
    let ground: Vec<bool> = g.pixels.to_row_major().iter().map(|p| p.is_hit() && p.mesh == 0).collect();
    let x = |f: &penumbra::Frame| f.vbuffers[0].iter().map(|v| v.x).collect::<Vec<f32>>();
    let m = penumbra::metrics::compare(&x(&rt), &x(&ssv), &ground);
    eprintln!("sphere light: MAE {:.2e} max {:.3} over {} penumbra px", m.mae, m.max_abs, m.penumbra_pixels);
    assert!(m.penumbra_pixels > 500);
    assert!(m.mae < 1.5e-3 && m.max_abs < 0.04, "MAE {} max {}", m.mae, m.max_abs);
}

#[test]
fn eight_bit_vbuffer_matches_float_within_quantization() {
    // Each wedge's contribution is rounded to 1/63 (6 bits), so with k wedges over a pixel the
    // error is at most k/126; the quad has 4 edges, so |V8 − V32| ≤ 4/126 ≈ 0.032 everywhere,
    // and the mean is far smaller (rounding errors are unbiased).
    let q = unit_quad(1.5);
    let sc = quad_scene(polygon(&q, material(true)), camera(128, 96));
    let v = |bits| {
        let f = render(&sc, &RenderOptions { vbuffer_bits: bits, ..Default::default() }).unwrap();
        f.vbuffers[0].iter().map(|v| v.x).collect::<Vec<f32>>()
    };
    let (v32, v8) = (v(32), v(8));
    let max = v32.iter().zip(&v8).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    let mean = v32.iter().zip(&v8).map(|(a, b)| (a - b).abs() as f64).sum::<f64>() / v32.len() as f64;
    eprintln!("8-bit vs float: max {max:.4}, mean {mean:.2e}");
    assert!(max <= 4.0 / 126.0 + 1e-6, "max {max}");
    assert!(max > 0.0, "quantization must be visible somewhere");
    assert!(mean < 2e-3, "mean {mean}");
}

#[test]
fn light_behind_everything_runs_no_shadow_pass() {
    let q = unit_quad(1.5);
    let mut sc = quad_scene(polygon(&q, material(true)), camera(64, 48));
    // The same light turned to emit upwards, away from every receiver.
    sc.lights[0] = penumbra::scene::Light::rect(Vec3::new(0.3, 3.0, 0.2), Vec3::new(0.0, 0.0, 0.8), Vec3::new(1.2, 0.0, 0.0));
    let f = render(&sc, &RenderOptions::default()).unwrap();
    assert_eq!(f.stats.lights_skipped, 1);
    assert_eq!(f.stats.silhouette_edges + f.stats.wedges, 0);
    assert!(f.vbuffers[0].iter().all(|v| *v == Vec3::ONE));
    // Nothing is lit by it either: the image is the ambient term alone.
    let amb = sc.ambient * sc.meshes[0].material.base_color;
    let view = View::new(&sc.camera);
    let (g, _) = rasterize(&sc, &view, true);
    for (i, c) in f.color.iter().enumerate() {
        if g.hit(i as u32 % 64, i as u32 / 64).is_some_and(|h| h.mesh == 0) {
            assert!((*c - amb).abs().max_element() < 1e-6);
        }
    }
}
