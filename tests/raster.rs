//! The rasterizer against brute-force and analytic oracles: the fill rule (every pixel centre of
//! a watertight mesh covered exactly once, and by the triangle a point-in-triangle test picks),
//! near-plane clipping without cracks, and depth against analytic ray–plane / ray–sphere hits.

mod common;
use common::Rng;
use glam::{DVec3, Mat4, Vec3};
use penumbra::raster::{View, coverage_count, rasterize};
use penumbra::scene::{Camera, Material, Mesh, Scene, primitives};

fn scene(meshes: Vec<Mesh>, camera: Camera) -> Scene {
    Scene { meshes: meshes.into(), camera, lights: vec![], ambient: Vec3::ZERO, background: Vec3::ZERO }
}

/// A jittered grid of n×n vertices on a tilted plane, triangulated with random diagonals and
/// random per-triangle winding (both facings must obey the same fill rule).
fn random_sheet(r: &mut Rng, n: usize, center: Vec3, size: f32) -> Mesh {
    let mut p = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let jit = |r: &mut Rng| if i == 0 || j == 0 || i == n - 1 || j == n - 1 { 0.0 } else { (r.f() as f32 - 0.5) * 0.6 };
            let (u, v) = ((i as f32 + jit(r)) / (n - 1) as f32 - 0.5, (j as f32 + jit(r)) / (n - 1) as f32 - 0.5);
            p.push(center + Vec3::new(u * size, v * size * 0.8, u * size * 0.3 - v * size * 0.5));
        }
    }
    let mut idx = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let (a, b, c, d) = ((j * n + i) as u32, (j * n + i + 1) as u32, ((j + 1) * n + i + 1) as u32, ((j + 1) * n + i) as u32);
            let tris = if r.f() < 0.5 { [[a, b, c], [a, c, d]] } else { [[a, b, d], [b, c, d]] };
            for t in tris {
                idx.push(if r.f() < 0.5 { t } else { [t[0], t[2], t[1]] });
            }
        }
    }
    Mesh::new("sheet", p, None, idx, Mat4::IDENTITY, Material::default()).unwrap()
}

/// f64 oracle: the triangles the ray through pixel (x, y)'s centre hits, and the smallest
/// barycentric margin (distance from an edge in barycentric units) among them.
fn oracle(view: &View, mesh: &Mesh, x: u32, y: u32) -> (Vec<usize>, f64) {
    let o = view.eye.as_dvec3();
    let d = view.ray_dir(x, y).as_dvec3();
    let (mut hits, mut margin) = (Vec::new(), f64::INFINITY);
    for (t, tri) in mesh.indices.iter().enumerate() {
        let [a, b, c] = tri.map(|i| mesh.positions[i as usize].as_dvec3());
        let (e1, e2) = (b - a, c - a);
        let h = d.cross(e2);
        let det = e1.dot(h);
        if det.abs() < 1e-14 {
            continue;
        }
        let s = o - a;
        let u = s.dot(h) / det;
        let q = s.cross(e1);
        let v = d.dot(q) / det;
        let w = 1.0 - u - v;
        let m = u.min(v).min(w);
        if m.abs() < margin.abs() || m > 0.0 {
            margin = margin.min(m.abs());
        }
        if m > 0.0 && e2.dot(q) / det > 0.0 {
            hits.push(t);
        }
    }
    (hits, margin)
}

#[test]
fn fill_rule_covers_each_pixel_exactly_once() {
    let mut r = Rng(0xfeed_beef_1234_5678);
    let mut checked = 0;
    for case in 0..6 {
        let cam = Camera { eye: Vec3::new(0.0, 0.0, 3.0), target: Vec3::ZERO, up: Vec3::Y, fov_y: 50.0, width: 97, height: 71, near: 0.01 };
        let sheet = random_sheet(&mut r, 7 + case, Vec3::new(0.05 * case as f32, 0.0, 0.0), 2.2);
        let sc = scene(vec![sheet], cam);
        let view = View::new(&sc.camera);
        let counts = coverage_count(&sc, &view);
        let (g, _) = rasterize(&sc, &view, true);
        for y in 0..71 {
            for x in 0..97 {
                let n = counts[(y * 97 + x) as usize];
                assert!(n <= 1, "case {case}: pixel ({x},{y}) covered {n} times");
                let (hits, margin) = oracle(&view, &sc.meshes[0], x, y);
                // Pixel centres within 1e-6 (barycentric) of an edge may go either way; each still
                // goes to exactly one side, which `n <= 1` and the union check below assert.
                if margin > 1e-6 {
                    assert_eq!(n as usize, hits.len(), "case {case}: pixel ({x},{y})");
                    if let Some(&t) = hits.first() {
                        assert_eq!(g.hit(x, y).unwrap().tri as usize, t, "case {case}: pixel ({x},{y}) has the wrong triangle");
                    }
                    checked += 1;
                }
            }
        }
        // Interior of the sheet: no crack anywhere (every pixel whose centre is strictly inside
        // the sheet's outline is covered).
        let inside_union = (0..97 * 71).filter(|&i| !oracle(&view, &sc.meshes[0], i % 97, i / 97).0.is_empty()).count();
        let covered = counts.iter().filter(|&&n| n == 1).count();
        assert!(covered.abs_diff(inside_union) <= 2, "case {case}: covered {covered} vs oracle {inside_union}");
    }
    assert!(checked > 30000);
}

#[test]
fn near_plane_clipping_has_no_cracks_and_keeps_depth() {
    // A fan of triangles around a point in front of the camera whose outer vertices lie behind
    // the eye: every triangle crosses the near plane. The ground is the plane z = -1.
    let c = Vec3::new(0.0, 0.0, -1.0);
    let mut p = vec![c];
    let k = 12;
    for i in 0..k {
        let a = i as f32 / k as f32 * std::f32::consts::TAU;
        p.push(Vec3::new(a.cos() * 6.0, a.sin() * 6.0, -1.0));
    }
    let idx: Vec<[u32; 3]> = (0..k).map(|i| [0, 1 + i as u32, 1 + ((i + 1) % k) as u32]).collect();
    let fan = Mesh::new("fan", p, None, idx, Mat4::IDENTITY, Material::default()).unwrap();
    // Camera close to the plane and looking along it: the fan's far vertices are behind it.
    let cam = Camera {
        eye: Vec3::new(0.0, -2.0, -0.6),
        target: Vec3::new(0.0, 3.0, -1.0),
        up: Vec3::Z,
        fov_y: 80.0,
        width: 120,
        height: 90,
        near: 0.05,
    };
    let sc = scene(vec![fan], cam);
    let view = View::new(&sc.camera);
    let counts = coverage_count(&sc, &view);
    let (g, _) = rasterize(&sc, &view, true);
    let mut n = 0;
    for y in 0..90 {
        for x in 0..120 {
            let d = view.ray_dir(x, y).as_dvec3();
            let o = view.eye.as_dvec3();
            // Analytic hit with z = -1 (inside the fan's radius-6 disk... its inscribed polygon).
            let t = (-1.0 - o.z) / d.z;
            let hp = o + d * t;
            let inside = t > 0.05 && DVec3::new(hp.x, hp.y, 0.0).length() < 6.0 * (std::f64::consts::PI / k as f64).cos() - 0.01;
            let cnt = counts[(y * 120 + x) as usize];
            if inside {
                assert_eq!(cnt, 1, "pixel ({x},{y}) covered {cnt} times");
                let got = g.hit(x, y).unwrap().t as f64;
                assert!((got - t).abs() <= 2e-6 * t.max(1.0), "pixel ({x},{y}): depth {got} vs {t}");
                n += 1;
            } else {
                assert!(cnt <= 1);
            }
        }
    }
    assert!(n > 3000, "{n}");
}

#[test]
fn depth_matches_analytic_plane_and_sphere() {
    let (gp, gn, gi) = primitives::plane(20.0, 20.0);
    let ground = Mesh::new("ground", gp, Some(gn), gi, Mat4::IDENTITY, Material::default()).unwrap();
    let segs = 256u32;
    let (sp, sn, si) = primitives::sphere(1.0, segs, segs / 2);
    let center = Vec3::new(0.3, 1.2, -0.5);
    let sphere = Mesh::new("sphere", sp, Some(sn), si, Mat4::from_translation(center), Material::default()).unwrap();
    let cam = Camera {
        eye: Vec3::new(0.0, 2.5, 5.0),
        target: Vec3::new(0.0, 0.8, 0.0),
        up: Vec3::Y,
        fov_y: 45.0,
        width: 160,
        height: 120,
        near: 0.01,
    };
    let sc = scene(vec![ground, sphere], cam);
    let view = View::new(&sc.camera);
    let (g, _) = rasterize(&sc, &view, false);
    // The tessellated sphere lies inside the true one by at most the sagitta along each of its
    // two grid directions, r(1 − cos(π/segs)) = 7.5e-5 each, so 1.5e-4 at a quad's centre; along
    // a ray meeting the surface at cosine ≥ 0.3 that is ≤ 5e-4 in distance.
    let sag = 2.0 * (1.0 - (std::f64::consts::PI / segs as f64).cos());
    let (mut n_plane, mut n_sphere) = (0, 0);
    for y in 0..120 {
        for x in 0..160 {
            let Some(h) = g.hit(x, y) else { continue };
            let o = view.eye.as_dvec3();
            let d = view.ray_dir(x, y).as_dvec3();
            let t = h.t as f64;
            if h.mesh == 0 {
                let ta = -o.y / d.y;
                // Plane: f32 depth from an affine 1/t: relative error ~1e-6.
                assert!((t - ta).abs() <= 2e-6 * ta, "plane pixel ({x},{y}): {t} vs {ta}");
                n_plane += 1;
            } else {
                let oc = o - center.as_dvec3();
                let (a, b, c) = (d.dot(d), oc.dot(d), oc.dot(oc) - 1.0);
                let disc = b * b - a * c;
                if disc <= 0.0 {
                    continue;
                }
                let ta = (-b - disc.sqrt()) / a;
                let n = (oc + d * ta).normalize();
                let cos = -n.dot(d.normalize());
                if cos < 0.3 {
                    continue;
                }
                let tol = (sag / cos) / d.length() + 2e-6 * ta;
                assert!(t >= ta - 2e-6 * ta && t <= ta + tol, "sphere pixel ({x},{y}): {t} vs {ta} (tol {tol})");
                n_sphere += 1;
            }
        }
    }
    assert!(n_plane > 5000 && n_sphere > 1500, "{n_plane} {n_sphere}");
}
