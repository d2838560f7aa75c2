//! Faces stored more than once (issue 20): a shadow is cast once however often a face is
//! stored. The ray tracer drops exact copies (`reference/rt.rs`), the silhouettes count them
//! once (`scene::weld::duplicate_triangles`); `ssv-dc:N` must still equal `rt:N` on ≥ 99.9% of
//! receivers (the bound of tests/dc.rs), its anchor count (`dc/anchor.rs`) included.

mod common;

use common::{camera, down_light, ground, material};
use glam::{Mat4, Vec3};
use penumbra::scene::{Material, Mesh, Scene, primitives};
use penumbra::{Method, RenderOptions, render};

/// `g` with every triangle stored `copies` times (and, with `reversed`, once more the other way
/// round), as one mesh.
fn stored_twice(name: &str, g: primitives::Geometry, t: Mat4, mat: Material, copies: usize, reversed: bool) -> Mesh {
    let (p, n, idx) = g;
    let mut all = Vec::new();
    for _ in 0..copies {
        all.extend_from_slice(&idx);
    }
    if reversed {
        all.extend(idx.iter().map(|&[a, b, c]| [a, c, b]));
    }
    Mesh::new(name, p, Some(n), all, t, mat).unwrap()
}

/// Fraction of receivers where ssv-dc:n equals rt:n exactly.
fn equal_fraction(sc: &Scene, n: u32) -> f64 {
    let run = |m: Method| render(sc, &RenderOptions { method: m, ..Default::default() }).unwrap();
    let (dc, rt) = (run(Method::SsvDc { samples: n }), run(Method::Rt { samples: n }));
    let (mut receivers, mut equal, mut shadowed) = (0usize, 0usize, 0usize);
    for li in 0..sc.lights.len() {
        for ((x, y), &r) in dc.vbuffers[li].iter().zip(&rt.vbuffers[li]).zip(&dc.receiver) {
            if r {
                receivers += 1;
                equal += (x == y) as usize;
                shadowed += (y.max_element() < 1.0) as usize;
            }
        }
    }
    assert!(shadowed > receivers / 20, "the caster must shadow part of the ground ({shadowed} of {receivers})");
    equal as f64 / receivers as f64
}

fn check(name: &str, sc: &Scene) {
    let frac = equal_fraction(sc, 64);
    eprintln!("{name}: {frac:.5} of receivers equal to rt:64");
    assert!(frac >= 0.999, "{name}: only {frac} of receivers equal to rt:64");
}

fn sheet_scene(copies: usize, reversed: bool, two_sided: bool) -> Scene {
    let t = Mat4::from_translation(Vec3::new(0.1, 1.2, 0.0)) * Mat4::from_rotation_z(0.3);
    let mat = Material { two_sided, ..material(true) };
    let sheet = stored_twice("sheet", primitives::quad(1.2, 1.0), t, mat, copies, reversed);
    common::scene(vec![ground(4.0), sheet], camera(96, 96), down_light(Vec3::new(0.2, 3.0, 0.0), 1.5, 1.0))
}

#[test]
fn one_sided_sheet_stored_twice() {
    check("one-sided sheet ×2", &sheet_scene(2, false, false));
}

#[test]
fn two_sided_sheet_stored_three_times() {
    check("two-sided sheet ×3", &sheet_scene(3, false, true));
}

/// One copy the other way round: rt drops it (same positions), the silhouettes keep both
/// windings of a one-sided sheet (each faces one side), a two-sided sheet counts it once.
#[test]
fn sheet_stored_with_both_windings() {
    check("one-sided sheet, both windings", &sheet_scene(1, true, false));
    check("two-sided sheet, both windings", &sheet_scene(1, true, true));
}

/// A closed box stored twice: every edge shared by four triangles.
#[test]
fn closed_box_stored_twice() {
    let b = stored_twice(
        "box",
        primitives::boxx(Vec3::new(0.8, 0.6, 0.8)),
        Mat4::from_translation(Vec3::new(0.0, 1.0, 0.0)),
        material(true),
        2,
        false,
    );
    let sc = common::scene(vec![ground(4.0), b], camera(96, 96), down_light(Vec3::new(0.3, 3.0, 0.2), 1.2, 1.2));
    check("closed box ×2", &sc);
}
