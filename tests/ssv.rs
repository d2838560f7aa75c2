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
const EXACT_TOL: f64 = 1e-4;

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
