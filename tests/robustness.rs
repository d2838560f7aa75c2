//! Stiff and absurd inputs: degenerate triangles, enormous triangles, coordinates out of range —
//! every method must give finite V in [0, 1] or a clear error, never a panic.

mod common;
use common::*;
use glam::{Mat4, Vec3};
use penumbra::scene::Mesh;
use penumbra::{Method, RenderOptions, render};

#[test]
fn degenerate_and_enormous_triangles_render_with_every_method() {
    let p = vec![
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(1e10, 1.0, 0.0),
        Vec3::new(0.0, 1.0, 1e10), // enormous, reaching far past the light
        Vec3::ZERO,
        Vec3::ZERO,
        Vec3::ZERO, // collapsed to a point
        Vec3::new(0.2, 1.2, 0.2),
        Vec3::new(0.4, 1.4, 0.4),
        Vec3::new(0.6, 1.6, 0.6), // collinear
    ];
    let idx = vec![[0, 2, 1], [3, 4, 5], [6, 7, 8], [6, 6, 7]];
    let mesh = Mesh::new("stiff", p, None, idx, Mat4::IDENTITY, material(true)).unwrap();
    let sc = scene(vec![ground(3.0), mesh], camera(48, 36), down_light(Vec3::new(0.3, 3.0, 0.2), 1.0, 1.0));
    for m in ["hard", "ssv", "ssv-tex:8:quad", "rt:4", "accum:4"] {
        let f = render(&sc, &RenderOptions { method: Method::parse(m).unwrap(), ..Default::default() }).unwrap();
        assert!(f.vbuffers[0].iter().all(|v| v.is_finite() && v.min_element() >= 0.0 && v.max_element() <= 1.0), "{m}");
        assert!(f.color.iter().all(|c| c.is_finite()), "{m}");
    }
}

#[test]
fn coordinates_beyond_range_are_refused_with_the_reason() {
    let p = vec![Vec3::ZERO, Vec3::new(1e30, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
    let e = Mesh::new("far", p, None, vec![[0, 1, 2]], Mat4::IDENTITY, material(true)).unwrap_err().to_string();
    assert!(e.contains("far") && e.contains("magnitude"), "{e}");
    let mut sc = scene(vec![ground(1.0)], camera(8, 8), down_light(Vec3::new(0.0, 3.0, 0.0), 1.0, 1.0));
    sc.camera.eye = Vec3::new(0.0, 1e20, 0.0);
    assert!(render(&sc, &RenderOptions::default()).unwrap_err().to_string().contains("camera"));
    sc.camera = camera(8, 8);
    sc.lights[0].center = Vec3::splat(f32::NAN);
    assert!(render(&sc, &RenderOptions::default()).unwrap_err().to_string().contains("light 0"));
}
