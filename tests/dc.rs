//! Depth complexity sampling (`ssv-dc:N`) against the ray tracer with the same samples (`rt:N`)
//! and against an f64 brute-force oracle: pixel by pixel, receivers on casters included.
//!
//! Both methods decide the same `N` light samples per pixel, so they may only differ where a
//! sample lies within rounding of an occluder's edge as seen from `p` (a tie), or where the ray
//! tracer's origin offset (`reference/rt.rs`: the receiver point's f32 error box) moves the ray
//! across an edge. For every pixel where they differ, the oracle — the open segment `p → s_j`
//! against every caster triangle in f64, `p`'s own triangle left out — says which one is right.
//! Bounds: ≥ 99.9% of receivers exactly equal to `rt:N` (measured 99.95% to 100%), none
//! differing by more than `2/N` unless rt is off the oracle there (measured: one sample, 1/N;
//! three of 256 on one default-scene pixel, where rt's offset moved them together), and ssv-dc
//! off the oracle on ≤ 0.1% of receivers (measured: on none, in every scene here: each remaining
//! difference is a pixel where rt is the one off the oracle).
//! The two share the sampler, seeds and receiver points, so an error they share is invisible to
//! that comparison: the oracle also checks a seeded sample of the penumbra pixels where they
//! agree (300 per scene, 100 on the bunny), bound 0 (measured 0 in every scene).

mod common;

use common::{asset, camera, down_light, ground, material};
use glam::{DVec3, Mat4, Vec3};
use penumbra::reference::sampling::{LightSampler, SEED, SplitMix64, for_each_stratified, normalize, pixel_seed};
use penumbra::scene::file::load_scene;
use penumbra::scene::{Light, Material, Mesh, Scene, primitives};
use penumbra::{Frame, Method, RenderOptions, render};
use std::path::Path;

fn scene_file(file: &str, w: u32, h: u32) -> Scene {
    let mut sc = load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(file)).unwrap();
    sc.camera.width = w;
    sc.camera.height = h;
    sc
}

/// Caster triangles in f64 with their (mesh, triangle) ids.
fn caster_tris(sc: &Scene) -> Vec<([DVec3; 3], (u32, u32))> {
    let mut out = Vec::new();
    for (mi, m) in sc.meshes.iter().enumerate() {
        if m.material.casts_shadow {
            for t in 0..m.indices.len() {
                out.push((m.triangle(t).map(|v| v.as_dvec3()), (mi as u32, t as u32)));
            }
        }
    }
    out
}

/// Does the open segment p → l cross triangle `t` (f64 Möller–Trumbore)?
fn crosses(p: DVec3, l: DVec3, t: &[DVec3; 3]) -> bool {
    let d = l - p;
    let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
    let h = d.cross(e2);
    let det = e1.dot(h);
    if det == 0.0 {
        return false;
    }
    let s = p - t[0];
    let u = s.dot(h) / det;
    let q = s.cross(e1);
    let v = d.dot(q) / det;
    let tt = e2.dot(q) / det;
    u >= 0.0 && v >= 0.0 && u + v <= 1.0 && tt > 1e-9 && tt < 1.0 - 1e-9
}

/// The oracle's V at pixel (x, y) of light `li`, with `rt:N`'s samples.
fn oracle(sc: &Scene, tris: &[([DVec3; 3], (u32, u32))], frame_p: Vec3, own: (u32, u32), x: u32, y: u32, li: usize, n: u32) -> Vec3 {
    let sampler = LightSampler::new(&sc.lights[li]);
    let (nu, nv) = sampler.grid(n);
    let mut rng = SplitMix64::new(pixel_seed(x, y, li, SEED));
    let (mut vis, mut wsum, mut seen) = (Vec3::ZERO, Vec3::ZERO, 0u32);
    for_each_stratified(nu, nv, &mut rng, |s, t| {
        let (l, w) = sampler.sample(frame_p, s, t);
        wsum += w;
        let (pd, ld) = (frame_p.as_dvec3(), l.as_dvec3());
        if !tris.iter().any(|(tr, id)| *id != own && crosses(pd, ld, tr)) {
            vis += w;
            seen += 1;
        }
    });
    normalize(vis, wsum, seen as f32 / (nu * nv) as f32, sc.lights[li].dark_channels())
}

#[derive(Debug)]
struct Agreement {
    receivers: usize,
    equal_rt: usize,
    /// Largest |ssv-dc − rt| over receivers and channels.
    max_diff: f32,
    /// Pixels where ssv-dc differs from the oracle (checked where it differs from rt).
    off_oracle: usize,
    /// Of the pixels where the two differ, those where rt is the one off the oracle.
    rt_off_oracle: usize,
    /// Pixels differing from rt by more than 2/N where rt is not off the oracle.
    far_rt_right: usize,
    /// Penumbra pixels (0 < V < 1 in a channel) where ssv-dc by edge updates alone
    /// ([`penumbra::dc::Path::Updates`]) equals rt. (The automatic choice traces some pixels
    /// with rt's own rays, and those share rt's errors by construction: rt against the oracle is
    /// `rt_off_oracle`.)
    agreeing_penumbra: usize,
    /// Of those, the seeded sample checked against the oracle too (a shared error of the two,
    /// which use the same sampler, seeds and receiver points, is invisible to rt).
    agreeing_checked: usize,
    /// Sampled agreeing pixels where both are off the oracle.
    agreeing_off_oracle: usize,
}

/// How many agreeing penumbra pixels per scene the oracle checks: 300, or 100 where one oracle
/// pixel costs over 1e6 segment tests (the bunny: 69k triangles × N).
fn agreeing_sample(tris: usize, n: u32) -> usize {
    if tris * n as usize > 1_000_000 { 100 } else { 300 }
}

fn agreement(sc: &Scene, n: u32) -> (Agreement, Frame) {
    let run = |m: Method| render(sc, &RenderOptions { method: m, ..Default::default() }).unwrap();
    let (dc, rt) = (run(Method::SsvDc { samples: n }), run(Method::Rt { samples: n }));
    let view = penumbra::raster::View::new(&sc.camera);
    let (g, _) = penumbra::raster::rasterize(sc, &view, true);
    let tris = caster_tris(sc);
    let mut a = Agreement {
        receivers: 0,
        equal_rt: 0,
        max_diff: 0.0,
        off_oracle: 0,
        rt_off_oracle: 0,
        far_rt_right: 0,
        agreeing_penumbra: 0,
        agreeing_checked: 0,
        agreeing_off_oracle: 0,
    };
    let w = sc.camera.width;
    let mut agreeing = Vec::new();
    // Every light by edge updates alone, for the agreeing-pixel sample.
    let updates: Vec<Vec<Vec3>> = common::with_context(sc, |ctx| {
        use penumbra::visibility::Visibility;
        let m = penumbra::dc::DepthComplexity::new(n).with_path(penumbra::dc::Path::Updates);
        (0..sc.lights.len()).map(|li| m.light(ctx, li, &mut Default::default()).unwrap()).collect()
    });
    for li in 0..sc.lights.len() {
        for (i, ((x, y), &r)) in dc.vbuffers[li].iter().zip(&rt.vbuffers[li]).zip(&dc.receiver).enumerate() {
            if !r {
                continue;
            }
            assert!(x.is_finite(), "NaN in ssv-dc at pixel {i}");
            a.receivers += 1;
            let d = (*x - *y).abs().max_element();
            a.max_diff = a.max_diff.max(d);
            let u = updates[li][i];
            if u == *y && u.to_array().iter().any(|&c| c > 0.0 && c < 1.0) {
                agreeing.push((li, i));
            }
            if d == 0.0 {
                a.equal_rt += 1;
                continue;
            }
            let (px, py) = (i as u32 % w, i as u32 / w);
            let hit = g.hit(px, py).unwrap();
            let o = oracle(sc, &tris, g.point(&view, px, py).unwrap(), (hit.mesh, hit.tri), px, py, li, n);
            a.off_oracle += (o != *x) as usize;
            a.rt_off_oracle += (o != *y) as usize;
            a.far_rt_right += (d > 2.0 / n as f32 + 1e-6 && o == *y) as usize;
        }
    }
    // A seeded sample of the agreeing penumbra pixels (a partial Fisher–Yates shuffle).
    a.agreeing_penumbra = agreeing.len();
    let mut rng = common::Rng(0x5eed_0023);
    for k in 0..agreeing.len().min(agreeing_sample(tris.len(), n)) {
        let len = agreeing.len();
        let j = (k + (rng.f() * (len - k) as f64) as usize).min(len - 1);
        agreeing.swap(k, j);
        let (li, i) = agreeing[k];
        let (px, py) = (i as u32 % w, i as u32 / w);
        let hit = g.hit(px, py).unwrap();
        let o = oracle(sc, &tris, g.point(&view, px, py).unwrap(), (hit.mesh, hit.tri), px, py, li, n);
        a.agreeing_checked += 1;
        a.agreeing_off_oracle += (o != updates[li][i]) as usize;
    }
    (a, dc)
}

/// Asserts the bounds of the module docs; returns the agreement for further checks.
fn check(name: &str, sc: &Scene, n: u32) -> Agreement {
    let (a, _) = agreement(sc, n);
    let frac = a.equal_rt as f64 / a.receivers as f64;
    let off = a.off_oracle as f64 / a.receivers as f64;
    eprintln!(
        "{name} {}x{} N={n}: {} receivers, {:.5} equal to rt, max |ΔV| {:.4}; of the {} differing, ssv-dc off the oracle {}, rt off it {}; \
         agreeing penumbra: {} off the oracle of {} checked ({} in all)",
        sc.camera.width,
        sc.camera.height,
        a.receivers,
        frac,
        a.max_diff,
        a.receivers - a.equal_rt,
        a.off_oracle,
        a.rt_off_oracle,
        a.agreeing_off_oracle,
        a.agreeing_checked,
        a.agreeing_penumbra
    );
    assert!(a.receivers > 1000, "{name}: too few receivers to say anything");
    assert!(off <= 1e-3, "{name}: ssv-dc is off the f64 oracle on {} pixels", a.off_oracle);
    assert!(frac >= 0.999, "{name}: only {frac} of receivers equal to rt:{n}");
    assert_eq!(a.far_rt_right, 0, "{name}: pixels differ from rt:{n} by more than 2/N where rt is right");
    // Where the two agree, the oracle still has the last word (bound 0: measured 0 in every
    // scene here), on enough penumbra to mean something.
    assert!(a.agreeing_penumbra >= 100, "{name}: {a:?}");
    assert_eq!(a.agreeing_off_oracle, 0, "{name}: ssv-dc and rt:{n} agree off the f64 oracle ({a:?})");
    a
}

fn file(f: &str) {
    check(f, &scene_file(f, 128, 128), 64);
}

#[test]
fn fig6_simple() {
    file("fig6_simple.toml");
}
#[test]
fn fig17_large_light() {
    file("fig17_box_large_light.toml");
}
#[test]
fn fig18_overlap() {
    file("fig18_overlap.toml");
}
#[test]
fn fig15_sphere_grid() {
    file("fig15_sphere_grid.toml");
}
#[test]
fn default_scene() {
    file("default.toml");
}
/// The video-textured fire light at 16 samples, at its second video frame: some pixels' samples
/// all land on texels without blue, though the light emits blue. ssv-dc and rt:16 must agree
/// there too, blue included (`sampling::normalize`: such a channel gets the unweighted visible
/// fraction). Measured: 0 of 16,384 pixels differ; when rt took 1 there (and ssv-dc's untouched
/// umbra pixels 0), 42 did (0.26%, over the 0.1% this allows).
#[test]
fn video_light_with_texels_missing_a_channel() {
    use penumbra::pipeline::Renderer;
    let sc = load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join("fire_light.toml")).unwrap();
    let r = Renderer::new(&sc).unwrap();
    let mut p = r.params();
    (p.camera.width, p.camera.height, p.time) = (128, 128, 0.35);
    let run = |m: Method| r.render(&p, &RenderOptions { method: m, ..Default::default() }).unwrap();
    let (dc, rt) = (run(Method::SsvDc { samples: 16 }), run(Method::Rt { samples: 16 }));
    let (vd, vr) = (&dc.vbuffers[0], &rt.vbuffers[0]);
    // Receivers in a blue umbra (rt's blue 0 with some sample weight on other channels) are what
    // the rule is about: the test needs them.
    let dark_blue = vr.iter().filter(|v| v.z == 0.0).count();
    let differ = vd.iter().zip(vr).filter(|(a, b)| a != b).count();
    eprintln!("fire light 128² N=16: {differ} of {} pixels differ from rt, {dark_blue} with blue 0", vr.len());
    assert!(dark_blue > 1000, "{dark_blue} pixels in blue umbra");
    assert!(differ as f64 <= 1e-3 * vr.len() as f64, "{differ} of {} pixels differ from rt:16", vr.len());
}
#[test]
fn sphere_light() {
    file("sphere_light.toml");
}
#[test]
fn quad() {
    file("quad.toml");
}
#[test]
fn sixteen_lights() {
    check("fig13", &scene_file("fig13_sixteen_lights.toml", 64, 64), 16);
}

/// A textured light: per-sample weights per channel, the same texel radiances as rt.
#[test]
fn textured_light() {
    file("fig12_two_colour.toml");
}

/// More samples: the exact agreement does not depend on N.
#[test]
fn default_scene_256_samples() {
    check("default", &scene_file("default.toml", 96, 96), 256);
}

fn mesh(name: &str, g: primitives::Geometry, t: Mat4, mat: Material) -> Mesh {
    Mesh::new(name, g.0, Some(g.1), g.2, t, mat).unwrap()
}

fn two_sided() -> Material {
    Material { two_sided: true, ..material(true) }
}

/// A two-sided sheet tilted so that its plane cuts the light: the light sees its front from one
/// part and its back from the other (every sheet edge is a potential silhouette, from both
/// sides), over a ground.
#[test]
fn two_sided_sheet_through_the_light() {
    let t = Mat4::from_translation(Vec3::new(0.0, 1.4, 0.0)) * Mat4::from_rotation_z(1.2);
    let sheet = mesh("sheet", primitives::quad(1.2, 1.0), t, two_sided());
    let sc = common::scene(vec![ground(4.0), sheet], camera(128, 128), down_light(Vec3::new(0.2, 3.0, 0.0), 1.5, 1.0));
    check("two-sided sheet", &sc, 64);
}

/// An open box (no top, two-sided): the light sees inside it; open boundary edges.
#[test]
fn open_two_sided_box() {
    let (p, n, idx) = primitives::boxx(Vec3::new(1.0, 0.8, 1.0));
    // Drop the two triangles whose vertices all have y = +0.4 (the top face).
    let idx: Vec<[u32; 3]> = idx.into_iter().filter(|t| !t.iter().all(|&i| p[i as usize].y > 0.39)).collect();
    assert_eq!(idx.len(), 10);
    let b = mesh("open box", (p, n, idx), Mat4::from_translation(Vec3::new(0.0, 0.9, 0.0)), two_sided());
    let sc = common::scene(vec![ground(4.0), b], camera(128, 128), down_light(Vec3::new(0.3, 3.0, 0.2), 1.2, 1.2));
    check("open box", &sc, 64);
}

/// A thin pole right below the light centre: its long edges point at the centre (the stiff case
/// of the paper's Figure 2, where the projected edge degenerates to a point).
#[test]
fn edges_towards_the_light_centre() {
    let pole = mesh("pole", primitives::boxx(Vec3::new(0.1, 1.6, 0.1)), Mat4::from_translation(Vec3::new(0.0, 0.9, 0.0)), material(true));
    let sc = common::scene(vec![ground(4.0), pole], camera(128, 128), down_light(Vec3::new(0.0, 3.0, 0.0), 1.0, 1.0));
    check("pole", &sc, 64);
}

/// The eye inside a shadow volume (under a large occluder, looking at the ground below it):
/// pass 1's eye count anchors the counts.
#[test]
fn eye_inside_a_volume() {
    let slab = mesh("slab", primitives::boxx(Vec3::new(3.0, 0.1, 3.0)), Mat4::from_translation(Vec3::new(0.0, 2.0, 0.0)), material(true));
    let ball = mesh("ball", primitives::sphere(0.3, 24, 12), Mat4::from_translation(Vec3::new(0.8, 0.3, 0.0)), material(true));
    let mut cam = camera(128, 128);
    cam.eye = Vec3::new(0.0, 1.2, 1.0);
    cam.target = Vec3::new(1.5, 0.0, -0.5);
    let sc = common::scene(vec![ground(6.0), slab, ball], cam, down_light(Vec3::new(1.2, 3.0, 0.0), 1.0, 1.0));
    let a = check("eye in volume", &sc, 64);
    assert!(a.receivers > 10_000);
}

/// Sequential and parallel runs give the same bits.
#[test]
fn deterministic_across_threads() {
    let sc = scene_file("fig18_overlap.toml", 96, 96);
    let opts = RenderOptions { method: Method::SsvDc { samples: 32 }, ..Default::default() };
    let par = render(&sc, &opts).unwrap();
    let seq = render(&sc, &RenderOptions { sequential: true, ..opts }).unwrap();
    assert_eq!(par.vbuffers, seq.vbuffers);
}

/// The bunny (when the asset is present): a real mesh, self-shadowing on its own surface.
#[test]
fn bunny_if_present() {
    if asset("ssv-dc on the bunny", "stanford-bunny/stanford-bunny.obj").is_none() {
        return;
    }
    check("bunny", &scene_file("bunny.toml", 128, 128), 32);
    // At 512² a handful of pixels have their anchor within rounding of an edge's plane (the
    // ray fallback); none may be off the oracle.
    check("bunny", &scene_file("bunny.toml", 512, 512), 64);
}

/// The FlightHelmet (when the asset is present): 85 open parts (296 boundary edges), thin
/// straps. Where ssv-dc:16 and rt:16 differ at 512² (16 of 209,575 receivers), the f64 oracle
/// sides with ssv-dc on every one (measured: ssv-dc off it 0, rt off it 16: rays that rt's f32
/// traversal lets through), so `check`'s bounds hold on the scene that is hardest for both.
#[test]
fn helmet_if_present() {
    if asset("ssv-dc on the helmet", "khronos-flighthelmet/FlightHelmet.gltf").is_none() {
        return;
    }
    let a = check("helmet", &scene_file("helmet.toml", 512, 512), 16);
    assert_eq!(a.off_oracle, 0, "helmet: {a:?}");
}

/// The light sees into a caster through a gap between two others, with a receiver that is
/// itself a caster (spheres on spheres): counts above 1 and back down.
#[test]
fn stacked_occluders() {
    let mut meshes = vec![ground(4.0)];
    for (k, (x, y)) in [(0.0, 0.5), (0.25, 1.1), (-0.2, 1.7)].into_iter().enumerate() {
        meshes.push(mesh(
            &format!("ball{k}"),
            primitives::sphere(0.3, 20, 10),
            Mat4::from_translation(Vec3::new(x, y, 0.0)),
            material(true),
        ));
    }
    let sc = common::scene(meshes, camera(128, 128), down_light(Vec3::new(0.0, 3.0, 0.0), 1.4, 1.4));
    check("stacked", &sc, 64);
}

/// Light definitions the method must handle exactly as rt does.
#[test]
fn sphere_light_close_to_a_caster() {
    let ball = mesh("ball", primitives::sphere(0.4, 24, 12), Mat4::from_translation(Vec3::new(0.0, 0.8, 0.0)), material(true));
    let sc = common::scene(vec![ground(4.0), ball], camera(128, 128), Light::sphere(Vec3::new(0.2, 1.8, 0.1), 0.35));
    check("sphere light close", &sc, 64);
}

/// The SIMD kernels against their scalar definitions on random lanes: the per-sample update
/// ([`penumbra::dc::apply_update`] vs [`penumbra::dc::crosses`]), the 32-lane edge updates vs
/// the scalar `edge_update_with`, bit for bit; and the sample coordinates against the
/// sampler's own points.
#[test]
fn kernels_match_scalar() {
    use penumbra::coverage::packet::LANES;
    use penumbra::dc::*;
    let mut r = common::Rng(0x5eed);
    let mut f = |a: f64, b: f64| r.range(a, b) as f32;
    for case in 0..2000 {
        let u = EdgeUpdate {
            eq: f(-1.0, 1.0),
            e0: f(-1.0, 1.0),
            e1: f(-1.0, 1.0),
            e2: f(-1.0, 1.0),
            a0: f(-1.0, 1.0),
            a1: f(-1.0, 1.0),
            a2: f(-1.0, 1.0),
            b0: f(-1.0, 1.0),
            b1: f(-1.0, 1.0),
            b2: f(-1.0, 1.0),
            delta: if case % 2 == 0 { 1 } else { -2 },
            tie: false,
        };
        let n = 1 + case % 97;
        let sig: Vec<f32> = (0..n).map(|_| f(-0.5, 0.5)).collect();
        let tau: Vec<f32> = (0..n).map(|_| f(-0.5, 0.5)).collect();
        let mut d = vec![3i32; n];
        apply_update(&mut d, &sig, &tau, &u);
        for j in 0..n {
            assert_eq!(d[j], 3 + if crosses(&u, sig[j], tau[j]) { u.delta } else { 0 }, "case {case} sample {j}");
        }
        // Several updates at once, blocks and the remainder.
        let v = EdgeUpdate { eq: -u.eq, e1: -u.e1, delta: 1, ..u };
        let mut d2 = vec![3i32; n];
        apply_updates(&mut d2, &sig, &tau, &[u, v]);
        for j in 0..n {
            let want = 3 + [u, v].iter().map(|w| if crosses(w, sig[j], tau[j]) { w.delta } else { 0 }).sum::<i32>();
            assert_eq!(d2[j], want, "case {case} sample {j} (two updates)");
        }
    }
    // Edge updates: a rect light, random edges and receiver points.
    let light = Light::rect(Vec3::new(0.1, 3.0, -0.2), Vec3::new(1.3, 0.0, 0.1), Vec3::new(0.0, 0.2, 0.9));
    let sp = SamplePlane::new(&light, Vec3::ZERO);
    let mut kept = 0;
    for case in 0..500 {
        let a = Vec3::new(f(-1.0, 1.0), f(0.5, 3.5), f(-1.0, 1.0));
        let b = a + Vec3::new(f(-0.5, 0.5), f(-0.5, 0.5), f(-0.5, 0.5));
        let cand = Candidate { a, b, t0: 0, t1: 0 };
        let (mut x, mut y, mut z, mut qs, mut qt, mut m) =
            ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES], [0i32; LANES]);
        for i in 0..LANES {
            (x[i], y[i], z[i]) = (f(-2.0, 2.0), f(-0.5, 2.0), f(-2.0, 2.0));
            (qs[i], qt[i]) = (f(-0.25, 0.25), f(-0.25, 0.25));
            m[i] = [0, 1, -1, 2][(case + i) % 4];
        }
        let mut out = RowUpdates::ZERO;
        update_row(&cand, &sp, &x, &y, &z, &qs, &qt, &m, &mut out);
        for i in 0..LANES {
            let s = edge_update_with(&cand, m[i], Vec3::new(x[i], y[i], z[i]), &sp, (qs[i], qt[i]));
            assert_eq!(out.keep[i] != 0, s.is_some(), "case {case} lane {i}");
            if let Some(s) = s {
                kept += 1;
                let l = out.lane(i);
                let bits = |u: &EdgeUpdate| [u.eq, u.e0, u.e1, u.e2, u.a0, u.a1, u.a2, u.b0, u.b1, u.b2].map(f32::to_bits);
                assert_eq!(bits(&l), bits(&s), "case {case} lane {i}");
                assert_eq!(l.delta, s.delta);
            }
        }
    }
    assert!(kept > 500, "too few kept lanes ({kept}) to test anything");
    // Sample coordinates reproduce the sampler's points: s = c + σu + τv.
    let sampler = LightSampler::new(&light);
    for _ in 0..1000 {
        let (s, t) = (f(0.0, 1.0), f(0.0, 1.0));
        let (l, _) = sampler.sample(Vec3::ZERO, s, t);
        let (a, b, _) = sample_coords(&sampler, s, t);
        assert!((sp.c + sp.u * a + sp.v * b - l).length() < 1e-6);
    }
}

/// One light of `sc` by `method` (non-receivers 1), with the pipeline's frame context.
fn light_vbuffer(sc: &Scene, method: &dyn penumbra::visibility::Visibility) -> (Vec<Vec3>, penumbra::visibility::Stats) {
    common::with_context(sc, |ctx| {
        let mut stats = penumbra::visibility::Stats::default();
        let v = method.light(ctx, 0, &mut stats).unwrap();
        (v.into_iter().zip(ctx.receiver).map(|(v, &r)| if r { v } else { Vec3::ONE }).collect(), stats)
    })
}

/// The per-pixel choice between edge updates and `rt:N`'s shadow rays (issue 22), each way
/// forced on every pixel a wedge reaches: forced rays give `rt:N` bit for bit wherever they
/// trace (a pixel they do not trace is decided by pass 1, as it is under forced updates); forced
/// updates stay within the module's bounds; the automatic choice takes one of the two per pixel.
#[test]
fn update_and_ray_paths_agree() {
    use penumbra::dc::{DepthComplexity, Path as DcPath};
    let mut scenes = vec![("fig18", scene_file("fig18_overlap.toml", 96, 96)), ("fig6", scene_file("fig6_simple.toml", 96, 96))];
    if asset("the helmet's update and ray paths", "khronos-flighthelmet/FlightHelmet.gltf").is_some() {
        scenes.push(("helmet", scene_file("helmet.toml", 128, 128)));
    }
    for (name, sc) in &scenes {
        let n = 32;
        let (rt, _) = light_vbuffer(sc, &penumbra::reference::RayTraced::new(n));
        let (rays, sr) = light_vbuffer(sc, &DepthComplexity::new(n).with_path(DcPath::Rays));
        let (ups, su) = light_vbuffer(sc, &DepthComplexity::new(n).with_path(DcPath::Updates));
        let (auto, sa) = light_vbuffer(sc, &DepthComplexity::new(n));
        eprintln!("{name}: traced {} (rays), {} (auto), {} (updates)", sr.traced_pixels, sa.traced_pixels, su.traced_pixels);
        assert!(sr.traced_pixels > 100, "{name}: forced rays traced only {} pixels", sr.traced_pixels);
        assert_eq!(su.traced_pixels, 0, "{name}");
        // Auto traces no pixel forced rays leave to pass 1, except in a tile that spent its test
        // budget (its undecided pixels all trace).
        assert!(sa.traced_pixels <= sr.traced_pixels + sa.budget_traced_pixels, "{name}");
        let (mut rays_off_rt, mut ups_off_rt) = (0, 0);
        for i in 0..rt.len() {
            // Not traced under forced rays: no wedge reaches the pixel, pass 1 decides it both ways.
            if rays[i] != rt[i] {
                rays_off_rt += 1;
                assert_eq!(rays[i], ups[i], "{name} pixel {i}: differs from rt:{n} but was not decided by pass 1");
            }
            ups_off_rt += (ups[i] != rt[i]) as usize;
            // (or rt:N's own value: a pixel of a tile that spent its budget and that no wedge
            // reaches is traced by auto, decided by pass 1 under both forced paths)
            let ok = auto[i] == rays[i] || auto[i] == ups[i] || (sa.budget_traced_pixels > 0 && auto[i] == rt[i]);
            assert!(ok, "{name} pixel {i}: auto {} is neither path's", auto[i]);
        }
        let receivers = rt.len();
        assert!(rays_off_rt * 1000 <= receivers, "{name}: forced rays off rt:{n} on {rays_off_rt} pixels");
        assert!(ups_off_rt * 1000 <= receivers, "{name}: forced updates off rt:{n} on {ups_off_rt} pixels");
        if *name == "helmet" {
            // A multi-part model takes both ways.
            let (t, b) = (sa.traced_pixels, sa.budget_traced_pixels);
            assert!(t > 0 && t - b < sr.traced_pixels, "{name}: auto traced {t} ({b} by the budget)");
        }
    }
}

/// The automatic choice's threshold is the least update count the cost model prefers rays for.
#[test]
fn trace_threshold_matches_cost_model() {
    use penumbra::dc::{Path as DcPath, prefers_rays, trace_threshold};
    for n in [1, 4, 16, 32, 64, 100, 256, 1024] {
        let t = trace_threshold(DcPath::Auto, n, true) as usize;
        assert!(t >= 1 && prefers_rays(t, n) && (t == 1 || !prefers_rays(t - 1, n)), "N = {n}: threshold {t}");
        assert_eq!(trace_threshold(DcPath::Auto, n, false), u32::MAX);
        assert_eq!(trace_threshold(DcPath::Updates, n, true), u32::MAX);
        assert_eq!(trace_threshold(DcPath::Rays, n, true), 1);
    }
}

/// The premise of `render --method auto` choosing ssv-dc:64 ([`Method::auto`]): on the shipped
/// scenes where ssv's §5.3 approximations differ most (fig17's large light, fig18's overlapping
/// occluders, the default scene's three parts, the sphere light), ssv-dc:64's V-buffer MAE against
/// rt:1024 is below ssv's or, on fig18, within 10% of it. Measured at 96² (the message): fig17 0.16× ssv's MAE, fig18
/// 1.05× (the close one; at 512² 1.07×, 0.00214 against 0.00201), default 0.28×, sphere light
/// 0.23×; so the bound is 1.1× ssv's.
#[test]
fn auto_premise_ssv_dc_64_error_not_above_1_1_times_ssv() {
    use penumbra::pass2::Kernel;
    for f in ["fig17_box_large_light.toml", "fig18_overlap.toml", "default.toml", "sphere_light.toml"] {
        let sc = scene_file(f, 96, 96);
        let (auto, _) = Method::auto(penumbra::pipeline::Backend::Cpu, 32);
        assert_eq!(auto, Method::SsvDc { samples: 64 });
        let v = |m: Method| light_vbuffer(&sc, &*m.instantiate(32, Kernel::Packet, None)).0;
        let reference = v(Method::Rt { samples: 1024 });
        let mae =
            |x: &[Vec3]| x.iter().zip(&reference).map(|(a, b)| (*a - *b).abs().element_sum() as f64 / 3.0).sum::<f64>() / x.len() as f64;
        let (ssv, dc) = (mae(&v(Method::Ssv)), mae(&v(auto)));
        eprintln!("{f}: V MAE against rt:1024, ssv {ssv:.5}, ssv-dc:64 {dc:.5} ({:.2}×)", dc / ssv);
        assert!(ssv > 0.0 && dc <= 1.1 * ssv, "{f}: ssv-dc:64 {dc:.5} above 1.1 × ssv's {ssv:.5}");
    }
}

/// Pass 2's coarse raster ([`penumbra::pass2::bin`]: 8 tiles of a row per test, in chunks of
/// wedges binned in parallel) gives exactly the bins of the per-(wedge, tile) test it replaced
/// (`Aabb::plane_range` of the tile's receiver box against every wedge plane, wedges in order),
/// sequential and parallel, on the potential silhouette wedges of four scenes (thousands of
/// wedges over 30×23 tiles: rows that are not a multiple of 8, so the padding is read); and
/// with per-tile caps ([`penumbra::pass2::bin_capped`]), the flagged tiles are exactly those
/// whose list is longer than their cap.
#[test]
fn wedge_bins_equal_the_per_tile_test() {
    use penumbra::raster::tiles::{Bins, TileGrid};
    for f in ["fig15_sphere_grid.toml", "default.toml", "fig18_overlap.toml", "fig13_sixteen_lights.toml"] {
        let sc = scene_file(f, 472, 360);
        common::with_context(&sc, |ctx| {
            let edges = penumbra::dc::EdgeTriangles::new(ctx.scene, ctx.adjacency);
            let cands = penumbra::dc::candidates(ctx.scene, ctx.adjacency, &edges, &ctx.scene.lights[0]);
            let w = &cands.wedges;
            let grid = TileGrid::new(ctx.view.width, ctx.view.height);
            let (rects, bins) = penumbra::pass2::bin(w, ctx.view, ctx.tile_bounds, &grid, false).unwrap();
            let (rects_seq, bins_seq) = penumbra::pass2::bin(w, ctx.view, ctx.tile_bounds, &grid, true).unwrap();
            let bounds = penumbra::raster::union_of(ctx.tile_bounds).unwrap();
            let rects_ref: Vec<_> = w.iter().map(|x| penumbra::pass2::wedge_rect(ctx.view, x, &bounds)).collect();
            let reference = Bins::build_with(&grid, &rects_ref, |i, t| {
                ctx.tile_bounds[t].is_some_and(|b| w[i].planes().iter().all(|pl| b.plane_range(pl.truncate(), pl.w).1 >= 0.0))
            });
            assert_eq!(rects, rects_ref, "{f}");
            assert_eq!(rects_seq, rects_ref, "{f}");
            // Non-vacuous: hundreds of entries per scene (fig18 has the fewest, 813, with the
            // exact wedges; 1,000+ with §3.1's looser ones), and fewer than the rectangles alone.
            assert!(
                bins.entries() > 500
                    && bins.entries() < rects_ref.iter().flatten().map(|r| grid.tiles_overlapping(r).count()).sum::<usize>(),
                "{f}: {} entries",
                bins.entries()
            );
            assert_eq!(bins.lists, reference.lists, "{f}");
            assert_eq!(bins_seq.lists, reference.lists, "{f}");
            // Capped (ssv-dc's pre-cut): caps around the median nonempty list length, varying
            // per tile, and a cap of 0 on the first tile with a list: exactly the tiles whose
            // list is longer than their cap are flagged, with empty lists; the others keep theirs.
            let mut lens: Vec<usize> = reference.lists.iter().map(Vec::len).filter(|&n| n > 0).collect();
            lens.sort();
            let med = lens[lens.len() / 2] as u32;
            let first = reference.lists.iter().position(|l| !l.is_empty()).unwrap();
            let caps: Vec<u32> =
                (0..grid.tile_count()).map(|t| if t == first { 0 } else { med / 2 + (t as u32 * 7919) % med.max(1) }).collect();
            for seq in [false, true] {
                let (_, capped, over) = penumbra::pass2::bin_capped(w, ctx.view, ctx.tile_bounds, &grid, seq, Some(&caps)).unwrap();
                let mut flagged = 0;
                for t in 0..grid.tile_count() {
                    let long = reference.lists[t].len() > caps[t] as usize;
                    assert_eq!(over[t], long, "{f} tile {t}: list {} cap {}", reference.lists[t].len(), caps[t]);
                    if long {
                        flagged += 1;
                        assert!(capped.lists[t].is_empty(), "{f} tile {t}");
                    } else {
                        assert_eq!(capped.lists[t], reference.lists[t], "{f} tile {t}");
                    }
                }
                assert!(flagged > 1 && flagged < lens.len(), "{f}: {flagged} of {} tiles flagged", lens.len());
            }
            let (_, uncapped, none) = penumbra::pass2::bin_capped(w, ctx.view, ctx.tile_bounds, &grid, false, None).unwrap();
            assert_eq!(uncapped.lists, reference.lists, "{f}");
            assert!(!none.contains(&true), "{f}");
        });
    }
}
