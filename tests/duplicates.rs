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

/// The winding warning counts winding, not copies: a face stored twice (cast once) and a
/// triangle with a repeated vertex do not make a mesh "inconsistently wound"; one flipped face
/// of a closed tetrahedron still does (its three edges).
#[test]
fn copies_are_not_a_winding_warning() {
    let dir = common::temp_dir("dup-warn");
    let tetra = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\n";
    let cases = [
        ("copies", format!("{tetra}f 2 3 4\nf 2 3 4\nf 1 3 2\n"), false),
        ("repeated-vertex", format!("{tetra}f 2 3 4\nf 1 1 2\nf 2 1 1\nf 1 2 1\n"), false),
        ("flipped", format!("{tetra}f 2 4 3\n"), true),
    ];
    for (name, obj, warns) in cases {
        let file = dir.join(format!("{name}.obj"));
        std::fs::write(&file, obj).unwrap();
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_penumbra"))
            .args(["render", file.to_str().unwrap(), "--width", "16", "--height", "16", "-o"])
            .arg(dir.join(format!("{name}.png")))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{name}: {err}");
        assert_eq!(err.contains("inconsistent winding"), warns, "{name}: {err}");
        if warns {
            assert!(err.contains("has 3 edges"), "{name}: {err}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
