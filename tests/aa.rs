//! Anti-aliasing (`--aa N`, [`penumbra::Renderer::render_aa`]): a slanted straight edge of a
//! white half-plane on black, seen straight down, against its exact coverage of each pixel
//! (the pixel square clipped by the edge's line). No light, ambient 1: a pixel's colour is the
//! covered fraction.

mod common;

use common::{material, polygon};
use glam::{DVec2, Vec3};
use penumbra::scene::{Camera, Scene};
use penumbra::{Method, RenderOptions, Renderer};

/// Fraction of the pixel square centred at `c` (side `s`) on the side `n·x ≥ d` of a line.
fn covered(c: DVec2, s: f64, n: DVec2, d: f64) -> f64 {
    let h = s / 2.0;
    let sq = [c + DVec2::new(-h, -h), c + DVec2::new(h, -h), c + DVec2::new(h, h), c + DVec2::new(-h, h)];
    // n·x ≥ d is the left of the line through d·n/|n|² in the direction (n.y, −n.x).
    let a = n * (d / n.length_squared());
    common::poly_area(&common::clip_left(&sq, a, a - n.perp())) / (s * s)
}

/// (max, mean) |colour − coverage| over the pixels the edge crosses, at `aa`.
fn edge_error(aa: u32) -> (f64, f64) {
    let (w, h) = (64u32, 64u32);
    // The half-plane x ≥ 0.13 + 0.31 z on y = 0 (white), camera 4 above looking down.
    let (x0, k) = (0.13f32, 0.31f32);
    let l = 50.0f32;
    let verts = [Vec3::new(x0 - k * l, 0.0, -l), Vec3::new(x0 + k * l, 0.0, l), Vec3::new(l, 0.0, l), Vec3::new(l, 0.0, -l)];
    let mut mat = material(false);
    mat.base_color = Vec3::ONE;
    let camera = Camera {
        eye: Vec3::new(0.0, 4.0, 0.0),
        target: Vec3::ZERO,
        up: Vec3::new(0.0, 0.0, -1.0),
        fov_y: 30.0,
        width: w,
        height: h,
        near: 0.01,
    };
    let scene = Scene { meshes: vec![polygon(&verts, mat)].into(), camera, lights: vec![], ambient: Vec3::ONE, background: Vec3::ZERO };
    let r = Renderer::new(&scene).unwrap();
    let f = r.render_aa(&r.params(), &RenderOptions { method: Method::Hard, ..Default::default() }, aa).unwrap();
    assert_eq!((f.width, f.height), (w, h));
    // Pixel centres on the ground from the view's own rays; pixel side from neighbouring centres.
    let view = penumbra::raster::View::new(&scene.camera);
    let centre = |x: u32, y: u32| {
        let p = scene.camera.eye + view.ray_dir(x, y) * 4.0;
        DVec2::new(p.x as f64, p.z as f64)
    };
    let s = (centre(1, 0) - centre(0, 0)).length();
    assert!(((centre(0, 1) - centre(0, 0)).length() - s).abs() < 1e-6 * s, "square pixels");
    // x − k z ≥ x0 ⇔ n·(x, z) ≥ x0 with n = (1, −k).
    let n = DVec2::new(1.0, -(k as f64));
    let (mut max, mut sum, mut count) = (0.0f64, 0.0, 0);
    for y in 0..h {
        for x in 0..w {
            let cov = covered(centre(x, y), s, n, x0 as f64);
            let got = f.color[(y * w + x) as usize].x as f64;
            if cov > 0.0 && cov < 1.0 {
                let e = (got - cov).abs();
                max = max.max(e);
                sum += e;
                count += 1;
            } else {
                // Fully inside or outside: exact either way.
                assert!((got - cov).abs() < 1e-6, "pixel ({x},{y}) off the edge: {got} vs {cov}");
            }
        }
    }
    assert!(count > 60, "the edge crosses {count} pixels");
    (max, sum / count as f64)
}

#[test]
fn aa_4_removes_the_jaggies() {
    let (max1, mean1) = edge_error(1);
    let (max4, mean4) = edge_error(4);
    eprintln!("edge pixels |colour − coverage|: aa 1 max {max1:.3} mean {mean1:.3}; aa 4 max {max4:.3} mean {mean4:.3}");
    // One sample per pixel is a step: 0 or 1 against a fractional coverage (measured max 0.49,
    // mean 0.20 over the edge pixels).
    assert!(max1 > 0.4 && mean1 > 0.15, "aa 1: max {max1} mean {mean1}");
    // 4×4 samples: each of the 4 sample rows sees the edge's crossing of its strip rounded to a
    // quarter of the row, at most 1/8 of the row's area off: |error| ≤ 4 · (1/4)(1/8) = 1/8
    // (measured max 0.049, mean 0.019: 10× below one sample).
    assert!(max4 <= 0.125 && mean4 < 0.04, "aa 4: max {max4} mean {mean4}");
}

#[test]
fn aa_bounds_are_checked() {
    let scene = penumbra::scene::file::default_scene();
    let r = Renderer::new(&scene).unwrap();
    let opts = RenderOptions::default();
    assert!(r.render_aa(&r.params(), &opts, 0).is_err());
    assert!(r.render_aa(&r.params(), &opts, 9).is_err());
    let mut p = r.params();
    p.camera.width = 4096;
    let e = r.render_aa(&p, &opts, 8).unwrap_err().to_string();
    assert!(e.contains("--aa 8") && e.contains("limit"), "{e}");
}
