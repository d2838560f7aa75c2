//! Reference renderers against the analytic oracle: takes a scene built in code (one rotated
//! convex quad over a ground plane under a square light), produces assertions on convergence
//! (rt vs [`rect_light_visibility_convex`]), determinism across thread counts, metrics, and
//! agreement of the paper's accumulated reference (§5.1) with the ray tracer.

mod common;

use glam::{DVec3, Mat4, Vec3};
use penumbra::metrics::{self, Metrics};
use penumbra::raster::{GBuffer, View, rasterize};
use penumbra::reference::analytic::rect_light_visibility_convex;
use penumbra::reference::{accum, rt};
use penumbra::scene::{Camera, Light, Material, Mesh, Scene};

const SIZE: u32 = 96;

/// Occluder: a 1.4×1.4 square at height 1, rotated 30° about y (its edges are not aligned with the
/// light's strata, which would make stratified sampling look better than it is).
fn occluder() -> Vec<Vec3> {
    let rot = Mat4::from_rotation_y(30f32.to_radians());
    [(-0.7, -0.7), (0.7, -0.7), (0.7, 0.7), (-0.7, 0.7)]
        .iter()
        .map(|&(x, z)| rot.transform_point3(Vec3::new(x, 1.0, z) + Vec3::new(0.1, 0.0, -0.05)))
        .collect()
}

/// Light: 2×2 square at height 3 facing down (u × v = −y), off to −x so that the shadow (shifted
/// to +x) is not hidden under the occluder from the camera. Penumbra width on the ground ≈ 1.
fn light() -> Light {
    Light::rect(Vec3::new(-3.0, 3.0, 0.0), Vec3::new(2.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 2.0))
}

fn quad_scene() -> Scene {
    let ground = Mesh::new(
        "ground",
        vec![Vec3::new(-4.0, 0.0, -4.0), Vec3::new(4.0, 0.0, -4.0), Vec3::new(4.0, 0.0, 4.0), Vec3::new(-4.0, 0.0, 4.0)],
        None,
        vec![[0, 2, 1], [0, 3, 2]],
        Mat4::IDENTITY,
        Material { casts_shadow: false, ..Material::default() },
    )
    .unwrap();
    let occ = Mesh::new(
        "occluder",
        occluder(),
        None,
        vec![[0, 2, 1], [0, 3, 2]],
        Mat4::IDENTITY,
        Material { casts_shadow: true, two_sided: true, ..Material::default() },
    )
    .unwrap();
    let camera = Camera {
        eye: Vec3::new(0.0, 6.0, 2.5),
        target: Vec3::new(0.0, 0.0, 0.0),
        up: Vec3::Y,
        fov_y: 40.0,
        width: SIZE,
        height: SIZE,
        near: 0.01,
    };
    let scene =
        Scene { meshes: vec![ground, occ].into(), camera, lights: vec![light()], ambient: Vec3::splat(0.1), background: Vec3::ZERO };
    scene.validate().unwrap();
    scene
}

struct Setup {
    scene: Scene,
    view: View,
    gbuf: GBuffer,
    /// Ground pixels (mesh 0): where the oracle applies.
    ground: Vec<bool>,
    /// Oracle V per pixel (1 off the ground).
    exact: Vec<f32>,
}

fn setup() -> Setup {
    let scene = quad_scene();
    let view = View::new(&scene.camera);
    let (gbuf, _) = rasterize(&scene, &view, true);
    let l = &scene.lights[0];
    let penumbra::scene::LightShape::Rect { u, v } = l.shape else { unreachable!() };
    let poly: Vec<DVec3> = occluder().iter().map(|p| p.as_dvec3()).collect();
    let mut ground = vec![false; (SIZE * SIZE) as usize];
    let mut exact = vec![1.0f32; (SIZE * SIZE) as usize];
    for y in 0..SIZE {
        for x in 0..SIZE {
            if let Some(h) = gbuf.hit(x, y)
                && h.mesh == 0
            {
                let i = (y * SIZE + x) as usize;
                ground[i] = true;
                let p = gbuf.point(&view, x, y).unwrap().as_dvec3();
                exact[i] = rect_light_visibility_convex(l.center.as_dvec3(), u.as_dvec3(), v.as_dvec3(), &poly, p) as f32;
            }
        }
    }
    let n_ground = ground.iter().filter(|&&g| g).count();
    assert!(n_ground > (SIZE * SIZE) as usize / 2, "the ground should fill most of the image ({n_ground})");
    Setup { scene, view, gbuf, ground, exact }
}

fn mean(v: &[Vec3]) -> Vec<f32> {
    v.iter().map(|c| (c.x + c.y + c.z) / 3.0).collect()
}

fn rt_metrics(s: &Setup, bvh: &rt::ShadowBvh, n: u32) -> Metrics {
    let v = rt::visibility(&s.scene, &s.view, &s.gbuf, bvh, 0, n, false, false);
    metrics::compare(&s.exact, &mean(&v), &s.ground)
}

#[test]
fn rt_converges_to_analytic() {
    let s = setup();
    // The scene must actually have a penumbra over a good part of the image.
    let pen = s.exact.iter().zip(&s.ground).filter(|&(&v, &g)| g && v > 1e-6 && v < 1.0 - 1e-6).count();
    assert!(pen > 500, "penumbra pixels: {pen}");
    assert!(s.exact.iter().zip(&s.ground).any(|(&v, &g)| g && v < 1e-6), "no umbra in the test scene");

    let bvh = rt::build(&s.scene);
    assert_eq!(bvh.triangles, 2);
    let m: Vec<(u32, Metrics)> = [16, 64, 256, 1024].iter().map(|&n| (n, rt_metrics(&s, &bvh, n))).collect();
    for (n, x) in &m {
        eprintln!("rt:{n}: mae {:.3e} penumbra_mae {:.3e} max {:.4} p99 {:.4}", x.mae, x.penumbra_mae, x.max_abs, x.p99_abs);
    }
    for w in m.windows(2) {
        assert!(w[1].1.mae < w[0].1.mae, "MAE must decrease with N: {:?} -> {:?}", w[0], w[1]);
    }
    // Jittered stratified sampling of a light cut by straight shadow edges: only the ~n strata
    // crossed by an edge (of n² = N) contribute variance, each O(1/N²), so the error's standard
    // deviation falls like N^(-3/4): MAE(16)/MAE(1024) ≈ 64^(3/4) ≈ 22.6. Independent random
    // samples would give N^(-1/2), a ratio of 8; 16 separates the two.
    let ratio = m[0].1.mae / m[3].1.mae;
    assert!(ratio > 16.0, "MAE(16)/MAE(1024) = {ratio:.2}: not converging like stratified sampling");
    // Stratification bound at N = 1024 (32×32): a straight edge crosses at most ~2n = 64 strata,
    // each in error by at most 1/N, so |err| ≤ 2n/N = 2/n = 0.0625.
    assert!(m[3].1.max_abs <= 0.07, "max |err| at N=1024 = {:.4} exceeds the stratification bound", m[3].1.max_abs);
}

#[test]
fn rt_deterministic_across_threads() {
    let s = setup();
    let bvh = rt::build(&s.scene);
    let seq = rt::visibility(&s.scene, &s.view, &s.gbuf, &bvh, 0, 64, false, true);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
    let par = pool.install(|| rt::visibility(&s.scene, &s.view, &s.gbuf, &bvh, 0, 64, false, false));
    assert_eq!(seq.len(), par.len());
    for (i, (a, b)) in seq.iter().zip(&par).enumerate() {
        assert!(
            a.x.to_bits() == b.x.to_bits() && a.y.to_bits() == b.y.to_bits() && a.z.to_bits() == b.z.to_bits(),
            "pixel {i}: sequential {a} vs 3 threads {b}"
        );
    }
    // Background pixels are 1, and something is shadowed.
    let mask = s.gbuf.receiver_mask();
    assert!(seq.iter().zip(&mask).all(|(v, &m)| m || *v == Vec3::ONE));
    assert!(seq.iter().any(|v| v.x < 0.5));
}

#[test]
fn metrics_on_known_arrays() {
    let r = [1.0f32, 0.5, 0.0, 0.2, 0.8, 0.3];
    let t = [1.0f32, 0.6, 0.3, 0.2, 0.4, 0.0];
    let mask = [true, true, true, true, true, false];
    let m = metrics::compare(&r, &t, &mask);
    // errors over the mask: 0, 0.1, 0.3, 0, 0.4
    assert_eq!(m.receiver_pixels, 5);
    assert!((m.mae - 0.16).abs() < 1e-6, "{m:?}");
    assert!((m.rmse - (0.26f64 / 5.0).sqrt()).abs() < 1e-6);
    assert!((m.max_abs - 0.4).abs() < 1e-6);
    assert_eq!(m.outliers, 2);
    // penumbra: 0.5, 0.2, 0.8 (errors 0.1, 0, 0.4)
    assert_eq!(m.penumbra_pixels, 3);
    assert!((m.penumbra_mae - 0.5 / 3.0).abs() < 1e-6);
    assert!((m.penumbra_max_abs - 0.4).abs() < 1e-6);
}

/// Depends on the hard shadow volume pass (`pass1::point_light_visibility`): fails while that is
/// still a stub returning all-lit.
#[test]
fn accum_agrees_with_rt() {
    let s = setup();
    let bvh = rt::build(&s.scene);
    let r = mean(&rt::visibility(&s.scene, &s.view, &s.gbuf, &bvh, 0, 1024, false, false));
    let a = mean(&accum::visibility(&s.scene, &s.view, &s.gbuf, 0, 1024, false, false));
    let m = metrics::compare(&r, &a, &s.ground);
    eprintln!("accum:1024 vs rt:1024: {m:?}");
    assert!(m.mae < 0.01, "accum:1024 vs rt:1024 MAE = {:.4}", m.mae);
    let m = metrics::compare(&s.exact, &a, &s.ground);
    assert!(m.mae < 0.01, "accum:1024 vs analytic MAE = {:.4}", m.mae);
}

/// A 2×1 light texture, left texel (−u/2 half) red, right texel blue: each channel of the V-buffer
/// must be the visible fraction of its own half of the light (the oracle on the half-rect), and
/// the green channel, black everywhere, must be 1.
#[test]
fn textured_light_channels_follow_their_texels() {
    let mut s = setup();
    let tex = penumbra::scene::LightTexture { width: 2, height: 1, texels: vec![Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 1.0)] };
    s.scene.lights[0].texture = Some(std::sync::Arc::new(tex));
    let l = s.scene.lights[0].clone();
    let penumbra::scene::LightShape::Rect { u, v } = l.shape else { unreachable!() };
    let bvh = rt::build(&s.scene);
    let vis = rt::visibility(&s.scene, &s.view, &s.gbuf, &bvh, 0, 1024, false, false);
    let poly: Vec<DVec3> = occluder().iter().map(|p| p.as_dvec3()).collect();
    let half = |sign: f64| -> Vec<f32> {
        (0..SIZE * SIZE)
            .map(|i| {
                let (x, y) = (i % SIZE, i / SIZE);
                if !s.ground[i as usize] {
                    return 1.0;
                }
                let p = s.gbuf.point(&s.view, x, y).unwrap().as_dvec3();
                let c = l.center.as_dvec3() + u.as_dvec3() * (0.25 * sign);
                rect_light_visibility_convex(c, u.as_dvec3() * 0.5, v.as_dvec3(), &poly, p) as f32
            })
            .collect()
    };
    let (left, right) = (half(-1.0), half(1.0));
    let r: Vec<f32> = vis.iter().map(|c| c.x).collect();
    let b: Vec<f32> = vis.iter().map(|c| c.z).collect();
    let mr = metrics::compare(&left, &r, &s.ground);
    let mb = metrics::compare(&right, &b, &s.ground);
    eprintln!("red vs left half: {mr:?}\nblue vs right half: {mb:?}");
    assert!(mr.mae < 0.003 && mr.max_abs < 0.06, "red channel vs the left half of the light: {mr:?}");
    assert!(mb.mae < 0.003 && mb.max_abs < 0.06, "blue channel vs the right half of the light: {mb:?}");
    // The two halves really differ somewhere (else this test proves nothing).
    assert!(metrics::compare(&left, &right, &s.ground).mae > 0.01);
    assert!(vis.iter().all(|c| c.y == 1.0), "green is black on the whole texture: V_g = 1");
}

/// Sphere light: V in [0, 1], background 1, shadow present, and a tiny sphere approaches the hard
/// shadow from its centre (the same rays as a point light).
#[test]
fn sphere_light_sane() {
    let mut s = setup();
    s.scene.lights[0] = Light::sphere(Vec3::new(-3.0, 3.0, 0.0), 0.6);
    let bvh = rt::build(&s.scene);
    let vis = rt::visibility(&s.scene, &s.view, &s.gbuf, &bvh, 0, 256, false, false);
    let mask = s.gbuf.receiver_mask();
    assert!(vis.iter().all(|c| c.x >= 0.0 && c.x <= 1.0 && c.x == c.y && c.y == c.z));
    assert!(vis.iter().zip(&mask).all(|(c, &m)| m || *c == Vec3::ONE));
    let pen = vis.iter().zip(&s.ground).filter(|&(c, &g)| g && c.x > 0.01 && c.x < 0.99).count();
    assert!(pen > 200, "a 0.6-radius sphere light should give a penumbra ({pen} pixels)");
    s.scene.lights[0] = Light::sphere(Vec3::new(-3.0, 3.0, 0.0), 1e-4);
    let tiny = rt::visibility(&s.scene, &s.view, &s.gbuf, &bvh, 0, 16, false, false);
    let soft = tiny.iter().zip(&s.ground).filter(|&(c, &g)| g && c.x > 0.01 && c.x < 0.99).count();
    assert!(soft < 60, "a tiny sphere gives a hard shadow ({soft} soft pixels)");
}

/// `rt::VerifiedOrigin` (one receiver point, many directions, the per-point cases looked up)
/// gives `offset_ray_origin_verified`'s bits for every direction: random triangles, points
/// near them with their error boxes, directions on both sides and within rounding of the
/// triangle's plane (where the f32 and f64 sides can disagree).
#[test]
fn verified_origin_lookup_equals_per_ray() {
    let mut r = common::Rng(0x0001_f5e7);
    let mut v = |s: f64| Vec3::new(r.range(-s, s) as f32, r.range(-s, s) as f32, r.range(-s, s) as f32);
    let mut near_plane = 0;
    for case in 0..2000 {
        let scale = [1e-3, 1.0, 1e3, 1e6][case % 4];
        let tri = [v(scale), v(scale), v(scale)];
        let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize_or_zero();
        if n == Vec3::ZERO {
            continue;
        }
        let p = (tri[0] + tri[1] + tri[2]) / 3.0;
        let err = p.abs() * f32::EPSILON + Vec3::splat(f32::MIN_POSITIVE);
        let mut o = rt::VerifiedOrigin::new(p, err, n, tri);
        for k in 0..16 {
            // Half the directions nearly in the plane: w = t + ε n with t tangent.
            let w = if k % 2 == 0 {
                v(1.0)
            } else {
                let t = v(1.0);
                near_plane += 1;
                (t - n * t.dot(n)) + n * (v(1.0).x * 1e-7)
            };
            let a = o.origin(w);
            let b = rt::offset_ray_origin_verified(p, err, n, w, tri);
            assert_eq!(a.to_array().map(f32::to_bits), b.to_array().map(f32::to_bits), "case {case} ray {k}: {w}");
        }
    }
    assert!(near_plane > 1000);
}
