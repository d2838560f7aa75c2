//! Property tests of the geometry kernels (seeded, many random cases): a wedge contains every
//! point of its edge's penumbra; coverage lies in [0, 1]; the f32 coverage path agrees with f64.

mod common;
use common::Rng;
use glam::{DVec3, Vec3};
use penumbra::coverage::rect_edge_coverage;
use penumbra::pass1::ShadowQuad;
use penumbra::pass2::{LightFrame, wedge};
use penumbra::silhouette::SilhouetteEdge;

struct Case {
    light: LightFrame,
    quad: ShadowQuad,
}

/// A random rect light (random orientation and size) and a random edge in front of it; `kind`
/// picks the stiff cases of the paper's Figure 2 and very unequal vertex distances.
fn case(r: &mut Rng, kind: u32) -> Case {
    let lc = DVec3::new(r.range(-2.0, 2.0), r.range(-2.0, 2.0), r.range(-2.0, 2.0));
    let u = r.unit();
    let v = u.cross(r.unit()).normalize();
    let (su, sv) = (r.range(0.05, 2.0), r.range(0.05, 2.0));
    let light = LightFrame::rect(lc.as_vec3(), (u * su).as_vec3(), (v * sv).as_vec3());
    let n = light.n.as_dvec3();
    let (uh, vh) = (light.u_hat.as_dvec3(), light.v_hat.as_dvec3());
    let point = |r: &mut Rng, hmin: f64, hmax: f64| lc + uh * r.range(-2.0, 2.0) + vh * r.range(-2.0, 2.0) + n * r.range(hmin, hmax);
    let (e0, e1) = match kind {
        // Generic.
        0 => (point(r, 0.2, 3.0), point(r, 0.2, 3.0)),
        // Nearly pointing at the light centre.
        1 => {
            let d = (point(r, 0.5, 3.0) - lc).normalize();
            let a = lc + d * r.range(0.4, 1.5);
            let b = lc + (d + r.unit() * 0.01).normalize() * r.range(1.6, 4.0);
            (a, b)
        }
        // Vertices at very different distances from the light.
        2 => (point(r, 0.1, 0.3), point(r, 5.0, 20.0)),
        // Short edge close to a large light.
        _ => {
            let a = point(r, 0.05, 0.4);
            (a, a + r.unit() * 0.05)
        }
    };
    let edge = SilhouetteEdge { e0: e0.as_vec3(), e1: e1.as_vec3(), mult: 1 };
    Case { light, quad: ShadowQuad::new(&edge, lc.as_vec3()) }
}

fn coverage64(c: &Case, p: DVec3) -> f64 {
    let lf = |x: DVec3| {
        let q = x - c.light.lc.as_dvec3();
        [q.dot(c.light.u_hat.as_dvec3()), q.dot(c.light.v_hat.as_dvec3()), q.dot(c.light.n.as_dvec3())]
    };
    let nq = (c.quad.e0.as_dvec3() - c.light.lc.as_dvec3()).cross(c.quad.e1.as_dvec3() - c.light.lc.as_dvec3());
    let s = if nq.dot(p - c.light.lc.as_dvec3()) >= 0.0 { 1.0 } else { -1.0 };
    rect_edge_coverage(c.light.hu as f64, c.light.hv as f64, lf(p), lf(c.quad.e0.as_dvec3()), lf(c.quad.e1.as_dvec3()), s)
}

#[test]
fn wedge_contains_every_penumbra_point() {
    let mut r = Rng(0x1234_5678_9abc_def1);
    let mut checked = 0;
    for i in 0..4000 {
        let c = case(&mut r, i % 4);
        let w = wedge::build(&c.quad, &c.light);
        let corners = c.light.corners();
        for _ in 0..50 {
            // A point of the exact penumbra volume: x on the edge, l on the light, λ > 0.
            let t = r.f();
            let x = c.quad.e0.as_dvec3() * (1.0 - t) + c.quad.e1.as_dvec3() * t;
            let (a, b) = (r.f(), r.f());
            let l = corners[0] + (corners[1] - corners[0]) * a + (corners[3] - corners[0]) * b;
            let lambda = r.range(1e-3, 5.0);
            let p = x + (x - l) * lambda;
            assert!(w.contains(p.as_vec3()), "case {i} kind {}: penumbra point {p} outside wedge {:?}", i % 4, w.planes());
            checked += 1;
        }
        // Random points near the edge: wherever the coverage is strictly between 0 and 1, p
        // must be inside the wedge (the statement of the property).
        for _ in 0..50 {
            let mid = (c.quad.e0 + c.quad.e1).as_dvec3() * 0.5;
            let p = mid + r.unit() * r.range(0.0, 4.0);
            let cov = coverage64(&c, p);
            assert!((0.0..=1.0).contains(&cov), "coverage {cov}");
            if cov > 1e-9 && cov < 1.0 - 1e-9 {
                assert!(w.contains(p.as_vec3()), "case {i}: covered point {p} (cov {cov}) outside wedge");
            }
        }
    }
    assert_eq!(checked, 200_000);
}

/// The wedge is the exact penumbra volume, not just a bound: of the random points well inside
/// it (by 1e-3 of the scale, past the f32 planes' rounding margin), essentially none has
/// coverage 0 in f64 (exactly 0 only on the quad plane through the light centre, a null
/// set). §3.1's wedge alone ([`wedge::build_paper`]), which `build` tightens, holds many
/// such points: the test tells the two apart.
#[test]
fn wedge_is_the_exact_penumbra_volume() {
    let mut r = Rng(0x5eed_0f_a9_7e11);
    let (mut inside, mut zero, mut paper_inside, mut paper_zero) = (0u64, 0u64, 0u64, 0u64);
    let well_inside = |w: &wedge::Wedge, p: DVec3| {
        let m = 1e-3 * (1.0 + p.length());
        w.planes().iter().all(|pl| pl.truncate().as_dvec3().dot(p) + pl.w as f64 >= m)
    };
    for i in 0..4000 {
        let c = case(&mut r, i % 4);
        let (w, wp) = (wedge::build(&c.quad, &c.light), wedge::build_paper(&c.quad, &c.light));
        let mid = (c.quad.e0 + c.quad.e1).as_dvec3() * 0.5;
        for _ in 0..100 {
            let p = mid + r.unit() * r.range(0.0, 6.0);
            let cov = coverage64(&c, p);
            if well_inside(&w, p) {
                inside += 1;
                zero += (cov == 0.0) as u64;
            }
            if well_inside(&wp, p) {
                paper_inside += 1;
                paper_zero += (cov == 0.0) as u64;
            }
        }
    }
    let (f, fp) = (zero as f64 / inside as f64, paper_zero as f64 / paper_inside as f64);
    eprintln!("coverage 0 inside the wedge: {zero} of {inside} ({f:.2e}); inside §3.1's: {paper_zero} of {paper_inside} ({fp:.3})");
    // Measured: 0 of 50,953 points inside the wedge; 55% (63,706 of 115,467) of the points
    // inside §3.1's.
    assert!(inside > 20_000, "{inside} points inside the wedges");
    assert!(f <= 1e-4, "{zero} of {inside} points well inside the wedge have coverage 0");
    assert!(fp > 0.1, "§3.1's wedges: {paper_zero} of {paper_inside} (the test must tell them apart)");
}

#[test]
fn f32_coverage_agrees_with_f64() {
    // Bound: coordinates are O(1..10); the kernel does ~3 clips of ≤ 7-vertex polygons; f32
    // rounding (6e-8 relative) amplified by the cancellation in the shoelace area of a light
    // of area ≥ 0.0025 gives ≲ 1e-4 (see the measurement below).
    let mut r = Rng(42);
    let (mut worst, mut worst_clear, mut clear) = (0.0f64, 0.0f64, 0usize);
    for i in 0..20000 {
        let c = case(&mut r, i % 3);
        let p = (c.quad.e0 + c.quad.e1).as_dvec3() * 0.5 + r.unit() * r.range(0.0, 3.0);
        let c64 = coverage64(&c, p);
        let pf = c.light.to_light(p.as_vec3());
        let s = if c.quad.side(p.as_vec3()) >= 0.0 { 1.0 } else { -1.0 };
        let s64 = {
            let nq = (c.quad.e0.as_dvec3() - c.light.lc.as_dvec3()).cross(c.quad.e1.as_dvec3() - c.light.lc.as_dvec3());
            if nq.dot(p - c.light.lc.as_dvec3()) >= 0.0 { 1.0 } else { -1.0 }
        };
        if s != s64 {
            continue; // p within rounding of the quad plane: the sides legitimately differ
        }
        let c32 = rect_edge_coverage(c.light.hu, c.light.hv, pf, c.light.to_light(c.quad.e0), c.light.to_light(c.quad.e1), s);
        assert!((0.0..=1.0).contains(&c32));
        let e = (c32 as f64 - c64).abs();
        worst = worst.max(e);
        // The edge clear of p's level (both endpoints nearer the light by 10% of p's height):
        // no clip where the projection from p diverges.
        let (h0, h1) = (c.light.to_light(c.quad.e0)[2], c.light.to_light(c.quad.e1)[2]);
        if h0.max(h1) < 0.9 * pf[2] {
            worst_clear = worst_clear.max(e);
            clear += 1;
        }
    }
    eprintln!("f32 vs f64 coverage: worst {worst:.3e}, edge clear of p's level {worst_clear:.3e}");
    // Measured: 7.0e-4 in all, larger than the ≲ 1e-4 above: the worst cases are long edges
    // (kind 2) crossing the plane through p parallel to the light, clipped where the
    // projection from p diverges, which magnifies rounding by |p − e| / |h_p − h_e|. Bound
    // 1e-3 there (1.4× the measurement); on edges clear of p's level
    // measured 1.8e-6 (within the prediction; 2765 of the 20000 cases), bound 4e-6.
    assert!(worst < 1e-3, "worst {worst}");
    assert!(clear > 2000, "{clear} cases with the edge clear of p's level");
    assert!(worst_clear < 4e-6, "worst with the edge clear of p's level {worst_clear}");
}

#[test]
fn coverage_is_zero_when_the_projected_edge_misses_the_light() {
    // Edge far to the side: no point below sees it in front of the light.
    let light = LightFrame::rect(Vec3::ZERO, Vec3::X, Vec3::Z); // emits towards -y
    let lf = |p: Vec3| light.to_light(p);
    let (e0, e1) = (Vec3::new(5.0, -1.0, 0.0), Vec3::new(5.0, -1.0, 1.0));
    let quad = ShadowQuad::new(&SilhouetteEdge { e0, e1, mult: 1 }, light.lc);
    for p in [Vec3::new(0.0, -2.0, 0.0), Vec3::new(0.3, -5.0, 0.2), Vec3::new(-3.0, -1.5, 0.5)] {
        let s = if quad.side(p) >= 0.0 { 1.0 } else { -1.0 };
        assert_eq!(rect_edge_coverage(light.hu, light.hv, lf(p), lf(e0), lf(e1), s), 0.0, "p = {p}");
    }
}

#[test]
fn sphere_wedge_contains_every_penumbra_point() {
    use penumbra::pass2::wedge::build_sphere;
    let mut r = Rng(77);
    for i in 0..3000 {
        let c = DVec3::new(r.range(-2.0, 2.0), r.range(-2.0, 2.0), r.range(-2.0, 2.0));
        let rad = r.range(0.05, 1.0);
        let pick = |r: &mut Rng| c + r.unit() * r.range(rad * 1.2, 4.0);
        let (e0, e1) = match i % 3 {
            0 => (pick(&mut r), pick(&mut r)),
            1 => {
                let a = pick(&mut r);
                (a, c + (a - c) * r.range(1.5, 4.0) + r.unit() * 0.01)
            }
            _ => {
                let a = pick(&mut r);
                (a, a + r.unit() * 0.05)
            }
        };
        let quad = ShadowQuad::new(&SilhouetteEdge { e0: e0.as_vec3(), e1: e1.as_vec3(), mult: 1 }, c.as_vec3());
        let w = build_sphere(&quad, c.as_vec3(), rad as f32);
        for _ in 0..50 {
            let t = r.f();
            let x = e0 * (1.0 - t) + e1 * t;
            let l = c + r.unit() * rad * r.f().sqrt();
            let p = x + (x - l) * r.range(1e-3, 5.0);
            assert!(w.contains(p.as_vec3()), "case {i}: penumbra point outside sphere wedge");
        }
    }
}
