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

// ---------------------------------------------------------------------------------------------
// The reference's shadow-ray offset (issue 13): a 0.03-tall box on a large non-casting ground,
// under a grazing light, against an f64 analytic answer.

use glam::DVec3;
use penumbra::raster::View;
use penumbra::scene::{Light, Scene};

/// The grazing low-box scene: ground of side `ground` (non-casting) at y = 0, a 0.25 × 0.03 ×
/// 0.25 box on it, a 0.5 × 0.5 light 5 away at 8° elevation facing the box, a camera looking
/// down at the box and its shadow; everything moved by `offset`. Returns the scene, the box's 8
/// corners in f64 (as stored in f32) and the light.
fn grazing_scene(ground_side: f32, offset: Vec3, size: u32) -> (Scene, Vec<DVec3>) {
    let half = ground_side * 0.5;
    let g = vec![Vec3::new(-half, 0.0, -half), Vec3::new(half, 0.0, -half), Vec3::new(half, 0.0, half), Vec3::new(-half, 0.0, half)];
    let ground = Mesh::new("ground", g, None, vec![[0, 2, 1], [0, 3, 2]], Mat4::from_translation(offset), material(false)).unwrap();
    let (bp, bn, bi) = penumbra::scene::primitives::boxx(Vec3::new(0.25, 0.03, 0.25));
    let tf = Mat4::from_translation(offset + Vec3::new(0.0, 0.015, 0.0));
    let boxm = Mesh::new("low box", bp, Some(bn), bi, tf, material(true)).unwrap();
    let corners: Vec<DVec3> = boxm.positions.iter().map(|p| p.as_dvec3()).collect();
    let elev = 8f32.to_radians();
    let dir = Vec3::new(elev.cos(), elev.sin(), 0.0); // towards the light
    let center = offset + dir * 5.0;
    // u × v = -dir: emits towards the box.
    let u = Vec3::new(0.0, 0.0, 0.5);
    let v = dir.cross(u).normalize() * -0.5;
    let light = Light::rect(center, u, v);
    assert!(u.cross(v).dot(dir) < 0.0);
    let cam = penumbra::scene::Camera {
        eye: offset + Vec3::new(-0.15, 0.6, 0.45),
        target: offset + Vec3::new(-0.15, 0.0, 0.0),
        up: Vec3::Y,
        fov_y: 50.0,
        width: size,
        height: size,
        near: 0.01,
    };
    (scene(vec![ground, boxm], cam, light), corners)
}

/// MAE of `rt:256` against the analytic answer over the ground pixels (exact f64 pixel-ray hit
/// on the ground plane, outside the box's footprint), and the count of shadowed ground pixels.
fn grazing_rt_error(sc: &Scene, corners: &[DVec3], method: &str) -> (f64, usize) {
    let f = render(sc, &RenderOptions { method: Method::parse(method).unwrap(), ..Default::default() }).unwrap();
    let view = View::new(&sc.camera);
    let l = &sc.lights[0];
    let penumbra::scene::LightShape::Rect { u, v } = l.shape else { unreachable!() };
    let (gy, bmin, bmax) = (
        sc.meshes[0].positions[0].y as f64,
        corners.iter().fold(DVec3::INFINITY, |a, &c| a.min(c)),
        corners.iter().fold(DVec3::NEG_INFINITY, |a, &c| a.max(c)),
    );
    let (mut sum, mut n, mut shadowed, mut skipped) = (0.0, 0usize, 0usize, 0usize);
    for y in 0..sc.camera.height {
        for x in 0..sc.camera.width {
            let d = view.ray_col(x) + view.ray_row(y) + view.forward;
            let e = view.eye.as_dvec3();
            let t = (gy - e.y) / d.y;
            let p = e + d * t;
            if p.x >= bmin.x - 1e-2 && p.x <= bmax.x + 1e-2 && p.z >= bmin.z - 1e-2 && p.z <= bmax.z + 1e-2 {
                continue; // under or at the foot of the box
            }
            let Some(exact) = convex_visibility(l.center.as_dvec3(), u.as_dvec3(), v.as_dvec3(), corners, p) else {
                skipped += 1;
                continue;
            };
            let got = f.vbuffers[0][(y * sc.camera.width + x) as usize];
            sum += (got.x as f64 - exact).abs();
            n += 1;
            shadowed += (exact < 0.5) as usize;
        }
    }
    assert!(skipped < n / 10, "{skipped} pixels beside the box without an analytic answer");
    (sum / n as f64, shadowed)
}

#[test]
fn reference_keeps_the_shadow_of_a_low_box_on_any_ground_size_and_far_from_the_origin() {
    // Tolerance 2e-3: rt:256's stratified noise on this scene's penumbra is ~3e-4 of MAE (the
    // penumbra covers a few % of the pixels); the old scene-relative offset (2e-5 × diagonal)
    // gave 0.0996 at 2000 and lost the shadow completely far from the origin.
    for (side, offset) in [
        (60.0, Vec3::ZERO),
        (200.0, Vec3::ZERO),
        (2000.0, Vec3::ZERO),
        (2000.0, Vec3::new(1e5, 0.0, 1e5)),
        (60.0, Vec3::new(-1e5, 0.0, 3e4)),
        (2000.0, Vec3::splat(1e5)),
    ] {
        let (sc, corners) = grazing_scene(side, offset, 64);
        let (mae, shadowed) = grazing_rt_error(&sc, &corners, "rt:256");
        eprintln!("ground {side} offset {offset}: rt:256 MAE {mae:.2e}, {shadowed} shadowed ground pixels");
        assert!(shadowed > 150, "the scene must hold a real shadow ({shadowed} pixels)");
        assert!(mae < 2e-3, "ground {side} offset {offset}: rt MAE {mae:.3e} against the analytic answer");
    }
}

// ---------------------------------------------------------------------------------------------
// Inputs that used to panic or be accepted wrongly (issue 13).

use std::path::{Path, PathBuf};

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("penumbra-robustness-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

const SCENE_HEAD: &str = "[camera]\neye = [0, 3, 4.5]\ntarget = [0, 0, 0]\nwidth = 16\nheight = 16\n[[light]]\nkind = \"rect\"\ncenter = [0, 3, 0]\nu = [1, 0, 0]\nv = [0, 0, 1]\n";

#[test]
fn gltf_position_naming_a_missing_accessor_is_an_error() {
    let d = tmp("gltf-acc");
    let p = d.join("missing_accessor.gltf");
    let json = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],"meshes":[{"primitives":[{"attributes":{"POSITION":5}}]}]}"#;
    std::fs::write(&p, json).unwrap();
    let e = penumbra::scene::gltf::load_gltf(&p).unwrap_err().to_string();
    assert!(e.contains("missing_accessor.gltf") && e.contains("POSITION") && e.contains("accessor 5"), "{e}");
}

#[test]
fn mtl_colour_with_one_number_is_a_warning_not_a_panic() {
    let d = tmp("mtl");
    std::fs::write(d.join("a.mtl"), "newmtl m\nKd 1\n").unwrap();
    let obj = d.join("a.obj");
    std::fs::write(&obj, "mtllib a.mtl\nusemtl m\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let m = penumbra::scene::obj::load_obj(&obj).unwrap();
    assert_eq!(m.len(), 1);
    assert_eq!(m[0].base_color, None, "the broken material is not used");
    // Three numbers, but not a colour: also a warning and the default colour.
    std::fs::write(d.join("a.mtl"), "newmtl m\nKd inf nan -1\n").unwrap();
    let m = penumbra::scene::obj::load_obj(&obj).unwrap();
    assert_eq!(m[0].base_color, None);
    let e = penumbra::scene::obj::check_mtl("newmtl m\nKd 1\n").unwrap_err();
    assert!(e.contains("line 2") && e.contains("Kd"), "{e}");
    assert!(penumbra::scene::obj::check_mtl("newmtl m\nKd 1 0.5 0.25\nNs 10\n").is_ok());
}

#[test]
fn fixed_size_arrays_refuse_extra_elements_naming_file_and_key() {
    let d = tmp("arrays");
    for (bad, key) in [("eye = [0, 3, 4.5, \"junk\", [1], nan]", "eye"), ("eye = [0, 3, 4.5, 7]", "eye"), ("eye = [0, 3]", "eye")] {
        let text = SCENE_HEAD.replace("eye = [0, 3, 4.5]", bad) + "[[object]]\nprimitive = \"box\"\n";
        let p = d.join("arrays.toml");
        std::fs::write(&p, &text).unwrap();
        let e = penumbra::scene::file::load_scene(&p).unwrap_err().to_string();
        assert!(e.contains("arrays.toml") && e.contains(key), "{bad}: {e}");
    }
    let text = SCENE_HEAD.to_string() + "[[object]]\nprimitive = \"box\"\ntranslate = [1, 2, 3, 4]\n";
    let p = d.join("translate.toml");
    std::fs::write(&p, &text).unwrap();
    let e = penumbra::scene::file::load_scene(&p).unwrap_err().to_string();
    assert!(e.contains("translate.toml") && e.contains("translate") && e.contains("3"), "{e}");
}

#[test]
fn errors_quote_at_most_about_100_bytes_of_a_bad_value() {
    let d = tmp("long");
    let huge = "x".repeat(1 << 20);
    for text in [
        SCENE_HEAD.replace("eye = [0, 3, 4.5]", &format!("eye = [0, 3, \"{huge}\"]")) + "[[object]]\nprimitive = \"box\"\n",
        SCENE_HEAD.to_string() + &format!("[[object]]\nmesh = \"{huge}.obj\"\n"),
        SCENE_HEAD.to_string() + &format!("[[object]]\nprimitive = \"{huge}\"\n"),
    ] {
        let p = d.join("long.toml");
        std::fs::write(&p, &text).unwrap();
        let e = penumbra::scene::file::load_scene(&p).unwrap_err().to_string();
        let longest_x_run = e.split(|c| c != 'x').map(str::len).max().unwrap();
        assert!(e.len() < 1500 && longest_x_run <= 160, "{} bytes, x-run {longest_x_run}: {}", e.len(), &e[..e.len().min(400)]);
        assert!(e.contains("long.toml"), "{}", &e[..e.len().min(400)]);
    }
}

#[test]
fn rt_refuses_a_bvh_over_the_memory_budget() {
    let sc = scene(
        vec![
            ground(1.0),
            Mesh::new("caster", vec![Vec3::ZERO, Vec3::X, Vec3::Z], None, vec![[0, 1, 2]], Mat4::IDENTITY, material(true)).unwrap(),
        ],
        camera(8, 8),
        down_light(Vec3::new(0.0, 3.0, 0.0), 1.0, 1.0),
    );
    let e = penumbra::reference::rt::check_memory(&sc, 10).unwrap_err().to_string();
    assert!(e.contains("BVH") && e.contains("1 caster triangles") && e.contains("memory"), "{e}");
    assert!(penumbra::reference::rt::check_memory(&sc, 1 << 20).is_ok());
    // ~95M instanced triangles (the issue's case) need ~28 GiB by the estimate: refused under 4 GiB.
    assert!(penumbra::reference::rt::estimated_bytes(95_000_000) > 4 << 30);
}

#[test]
fn rt_on_many_identical_faces_keeps_one_in_the_bvh() {
    let d = tmp("dups");
    let mut obj = String::from("v 0 1 0\nv 1 1 0\nv 0 1 1\n");
    for _ in 0..100_000 {
        obj.push_str("f 1 2 3\n");
    }
    let p = d.join("dups.obj");
    std::fs::write(&p, obj).unwrap();
    let text =
        SCENE_HEAD.to_string() + "[[object]]\nprimitive = \"plane\"\nsize = 4\ncasts_shadow = false\n[[object]]\nmesh = \"dups.obj\"\n";
    let sp = d.join("dups.toml");
    std::fs::write(&sp, text).unwrap();
    let sc = penumbra::scene::file::load_scene(&sp).unwrap();
    let bvh = penumbra::reference::rt::build(&sc);
    assert_eq!((bvh.triangles, bvh.removed), (1, 99_999));
    let f = render(&sc, &RenderOptions { method: Method::parse("rt:4").unwrap(), ..Default::default() }).unwrap();
    assert!(f.vbuffers[0].iter().any(|v| v.x < 0.5), "the triangle still casts");
}

#[test]
fn a_method_error_names_the_scene_file_and_the_option() {
    let out = tmp("cli").join("o.png");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_penumbra"))
        .args(["render", "scenes/sphere_light.toml", "--method", "ssv-tex", "--width", "16", "--height", "16", "-q", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("sphere_light.toml") && e.contains("--method ssv-tex") && e.contains("rect light"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// Floating origin (issue 13): the quad scene moved far from the origin renders the same.

/// `scenes/quad.toml` moved by `offset` (camera, light and every object), at `size`².
fn moved_quad_scene(offset: [f64; 3], size: u32) -> String {
    let mut v: toml::Value = toml::from_str(&std::fs::read_to_string("scenes/quad.toml").unwrap()).unwrap();
    let shift = |a: &mut toml::Value| {
        let arr = a.as_array_mut().unwrap();
        for (k, x) in arr.iter_mut().enumerate() {
            *x = toml::Value::Float(x.as_float().or(x.as_integer().map(|i| i as f64)).unwrap() + offset[k]);
        }
    };
    let t = v.as_table_mut().unwrap();
    let cam = t.get_mut("camera").unwrap().as_table_mut().unwrap();
    shift(cam.get_mut("eye").unwrap());
    shift(cam.get_mut("target").unwrap());
    cam.insert("width".into(), toml::Value::Integer(size as i64));
    cam.insert("height".into(), toml::Value::Integer(size as i64));
    for l in t.get_mut("light").unwrap().as_array_mut().unwrap() {
        shift(l.as_table_mut().unwrap().get_mut("center").unwrap());
    }
    for o in t.get_mut("object").unwrap().as_array_mut().unwrap() {
        let o = o.as_table_mut().unwrap();
        o.entry("translate").or_insert(toml::Value::Array(vec![toml::Value::Float(0.0); 3]));
        shift(o.get_mut("translate").unwrap());
    }
    toml::to_string(&v).unwrap()
}

fn vbuffer_of(text: &str, method: &str) -> Vec<f32> {
    let sc = penumbra::scene::file::parse_scene(text, std::path::Path::new("scenes"), std::path::Path::new("moved_quad.toml")).unwrap();
    let f = render(&sc, &RenderOptions { method: Method::parse(method).unwrap(), ..Default::default() }).unwrap();
    f.vbuffers[0].iter().map(|v| v.x).collect()
}

#[test]
fn the_quad_scene_far_from_the_origin_gives_the_same_vbuffer_with_every_method() {
    // The moved scene is rebased in f64 to its bounds centre, so its f32 coordinates differ
    // from the original's only by that centre's shift (0.75 in y). These offsets and the
    // scene's coordinates are exact in f64, so the rebase is exact and the f32 scene is the
    // original's: the same bits, every method (measured: MAE 0 at every offset; the issue's
    // goal was 1e-3 MAE, an f32 rounding residual would be ~1e-7).
    let methods = ["hard", "ssv", "ssv-tex:16:quad", "rt:16", "accum:16"];
    let base: Vec<Vec<f32>> = methods.iter().map(|m| vbuffer_of(&moved_quad_scene([0.0; 3], 48), m)).collect();
    for (m, b) in methods.iter().zip(&base) {
        assert!(b.iter().any(|&v| v < 0.01), "{m}: the scene has an umbra");
        assert!(*m == "hard" || b.iter().any(|&v| v > 0.01 && v < 0.99), "{m}: the scene has a penumbra");
    }
    for off in [[1e3, 0.0, 0.0], [1e5, -1e5, 3e4], [1e6, 1e6, 1e6], [-1e7, 0.0, 1e7]] {
        let text = moved_quad_scene(off, 48);
        for (m, b) in methods.iter().zip(&base) {
            let v = vbuffer_of(&text, m);
            let mae = v.iter().zip(b).map(|(a, b)| (a - b).abs() as f64).sum::<f64>() / v.len() as f64;
            let differ = v.iter().zip(b).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
            eprintln!("offset {off:?} {m}: MAE {mae:.2e}, {differ} pixels not bit-equal");
            assert_eq!(differ, 0, "offset {off:?} {m}: MAE {mae:.3e} against the scene at the origin");
        }
    }
}

#[test]
fn a_camera_too_far_for_f32_is_a_warning_naming_the_file() {
    let d = tmp("far-camera");
    let p = d.join("far_camera.toml");
    // The eye 3e7 from a 0.8-wide quad: f32 cannot place the quad's edges relative to it.
    let mut text = moved_quad_scene([0.0; 3], 8);
    text = text.replace("eye = [0.0, 3.0, 4.5]", "eye = [0.0, 3.0, 3.0e7]");
    assert!(text.contains("3.0e7") || text.contains("30000000"), "{text}");
    std::fs::write(&p, &text).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_penumbra"))
        .args(["render", "-q", "-o"])
        .arg(d.join("o.png"))
        .arg(&p)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("warning") && e.contains("far_camera.toml") && e.contains("f32"), "{e}");
    // The quad at 1e7 with its camera and light is fine: no warning.
    let p2 = d.join("far_scene.toml");
    std::fs::write(&p2, moved_quad_scene([1e7, 0.0, 1e7], 8)).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_penumbra"))
        .args(["render", "-q", "-o"])
        .arg(d.join("o2.png"))
        .arg(&p2)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && !e.contains("warning"), "{e}");
}

#[test]
fn the_moved_quad_scene_is_really_moved() {
    let text = moved_quad_scene([-1e7, 0.0, 1e7], 8);
    let v: toml::Value = toml::from_str(&text).unwrap();
    let eye = v["camera"]["eye"].as_array().unwrap()[0].as_float().unwrap();
    assert_eq!(eye, -1e7);
    let sc = penumbra::scene::file::parse_scene(&text, std::path::Path::new("scenes"), std::path::Path::new("m.toml")).unwrap();
    // Rebased at load: everything is near the origin, the quad keeps its 0.8 size.
    assert!(sc.camera.eye.abs().max_element() < 10.0, "{}", sc.camera.eye);
    let q = &sc.meshes[1];
    let b = q.bounds();
    assert!(((b.max.x - b.min.x) - 0.8).abs() < 1e-6, "{b:?}");
}

// ---------------------------------------------------------------------------------------------
// Winding (issue 13): a cube with half its faces flipped.

/// A unit cube as OBJ, 12 triangles; the triangles whose bit is set in `flip` reversed.
fn cube_obj(flip: u32) -> String {
    let mut s = String::new();
    for i in 0..8 {
        s.push_str(&format!("v {} {} {}\n", (i & 1) as f32 - 0.5, ((i >> 1) & 1) as f32 * 0.6 + 0.6, (i >> 2) as f32 - 0.5));
    }
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let mut k = 0;
    for q in quads {
        for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            let t = if flip >> k & 1 == 1 { [t[0], t[2], t[1]] } else { t };
            s.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
            k += 1;
        }
    }
    s
}

#[test]
fn inconsistent_winding_is_reported_and_orient_auto_repairs_it() {
    let d = tmp("winding");
    std::fs::write(d.join("good.obj"), cube_obj(0)).unwrap();
    std::fs::write(d.join("half_flipped.obj"), cube_obj(0b1010_1010_1010)).unwrap();
    let scene_text = |mesh: &str, orient: &str| {
        SCENE_HEAD.replace("width = 16\nheight = 16", "width = 40\nheight = 40")
            + &format!("[[object]]\nprimitive = \"plane\"\nsize = 6\ncasts_shadow = false\n[[object]]\nmesh = \"{mesh}\"\n{orient}")
    };
    for (name, text) in [
        ("bad.toml", scene_text("half_flipped.obj", "")),
        ("fixed.toml", scene_text("half_flipped.obj", "orient = \"auto\"\n")),
        ("good.toml", scene_text("good.obj", "")),
    ] {
        std::fs::write(d.join(name), text).unwrap();
    }
    let run = |name: &str| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_penumbra"))
            .args(["render", "-q", "-o"])
            .arg(d.join("o.png"))
            .arg(d.join(name))
            .output()
            .unwrap();
        assert!(o.status.success());
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let e = run("bad.toml");
    // 6 flipped triangles of a closed mesh: each of their 3 edges is traversed twice the same way.
    assert!(e.contains("bad.toml") && e.contains("half_flipped") && e.contains("18 edges") && e.contains("orient"), "{e}");
    let e = run("fixed.toml");
    assert!(e.contains("flipped 6 of 12") && !e.contains("warning"), "{e}");
    assert!(!run("good.toml").contains("warning"));

    // The repaired cube casts exactly the shadow of the good one, with every method.
    let load = |name: &str| penumbra::scene::file::load_scene(&d.join(name)).unwrap();
    let (good, fixed, bad) = (load("good.toml"), load("fixed.toml"), load("bad.toml"));
    for m in ["hard", "ssv", "rt:16"] {
        let opts = RenderOptions { method: Method::parse(m).unwrap(), ..Default::default() };
        let v = |sc: &Scene| render(sc, &opts).unwrap().vbuffers[0].iter().map(|v| v.x).collect::<Vec<f32>>();
        let (g, f, b) = (v(&good), v(&fixed), v(&bad));
        assert_eq!(g, f, "{m}: the repaired cube's V-buffer equals the good one's");
        let wrong = g.iter().zip(&b).filter(|(a, b)| (*a - *b).abs() > 0.1).count();
        eprintln!("{m}: half-flipped cube, {wrong} pixels off by more than 0.1 before repair");
        // What the repair is for: the shadow volume methods count the flipped triangles' edges
        // as silhouettes (measured 50 pixels for hard, 168 for ssv, of 1600), the ray tracer
        // does not depend on winding (measured 0).
        if m.starts_with("rt") {
            assert_eq!(wrong, 0, "{m}: the ray tracer does not depend on winding");
        } else {
            assert!(wrong >= 25, "{m}: the half-flipped cube's shadow is wrong before repair ({wrong} pixels)");
        }
    }
}

#[test]
fn max_memory_refuses_an_rt_bvh_over_it() {
    let d = tmp("maxmem");
    let p = d.join("dense.toml");
    std::fs::write(&p, SCENE_HEAD.to_string() + "[[object]]\nprimitive = \"sphere\"\nsegments = 256\nrings = 128\n").unwrap();
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_penumbra"))
            .args(["render", "-q", "--method", "rt:1", "-o"])
            .arg(d.join("o.png"))
            .args(extra)
            .arg(&p)
            .output()
            .unwrap()
    };
    let o = run(&["--max-memory", "1"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("dense.toml") && e.contains("--max-memory") && e.contains("65024 caster triangles"), "{e}");
    assert!(run(&["--max-memory", "64"]).status.success());
}

/// The whole-render budget (`penumbra::budget`): a glTF instancing a box 10,000 times is
/// refused before it is read under a budget below its ~17 MiB (naming the file and the
/// counts), and a 64⁴ coverage texture (64 MiB) is refused under 32 MiB, naming it as the
/// biggest item; both render under a budget that holds them.
#[test]
fn max_memory_refuses_the_whole_render_naming_its_biggest_items() {
    let d = tmp("budget");
    std::fs::write(d.join("inst.gltf"), instanced_gltf(10_000)).unwrap();
    let inst = d.join("inst.toml");
    std::fs::write(&inst, SCENE_HEAD.to_string() + "[[object]]\nmesh = \"inst.gltf\"\n").unwrap();
    let tex = d.join("tex.toml");
    std::fs::write(&tex, SCENE_HEAD.to_string() + "[[object]]\nprimitive = \"quad\"\ntranslate = [0, 1.5, 0]\n").unwrap();
    let run = |scene: &Path, method: &str, mib: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_penumbra"))
            .args(["render", "-q", "--method", method, "--max-memory", mib, "-o"])
            .arg(d.join("o.png"))
            .arg(scene)
            .output()
            .unwrap()
    };
    let o = run(&inst, "hard", "8");
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("inst.gltf") && e.contains("120000 triangles") && e.contains("--max-memory"), "{e}");
    assert!(run(&inst, "hard", "64").status.success());
    let o = run(&tex, "ssv-tex:64:quad", "32");
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("tex.toml") && e.contains("coverage textures (1 distinct") && e.contains("64 MiB"), "{e}");
    assert!(run(&tex, "ssv-tex:64:quad", "256").status.success());
}
