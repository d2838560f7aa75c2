//! Opening scenes as `render`, `compare` and `view` do ([`penumbra::scene::open`]): a bare mesh
//! file staged on a ground plane under a light with a framed camera; `[camera] frame = true`;
//! the object keys `select`, `drop`, `fit` on the selection, `source` and `assets:` paths; the
//! command-line overrides. Tests that use third-party models skip when ../shared/assets is
//! absent.

mod common;

use glam::Vec3;
use penumbra::scene::open::SceneArgs;
use penumbra::scene::{Aabb, Camera, Scene};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Two unit boxes side by side as OBJ objects `left` (x in [-2, -1]) and `right` (x in [1, 2]),
/// y in [0.5, 1.5].
const TWO_BOXES: &str = "o left\nv -2 0.5 -0.5\nv -1 0.5 -0.5\nv -1 1.5 -0.5\nv -2 1.5 -0.5\nv -2 0.5 0.5\nv -1 0.5 0.5\nv -1 1.5 0.5\nv -2 1.5 0.5\n\
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 4 7 3\nf 4 8 7\nf 1 5 8\nf 1 8 4\nf 2 3 7\nf 2 7 6\n\
o right\nv 1 0.5 -0.5\nv 2 0.5 -0.5\nv 2 1.5 -0.5\nv 1 1.5 -0.5\nv 1 0.5 0.5\nv 2 0.5 0.5\nv 2 1.5 0.5\nv 1 1.5 0.5\n\
f 9 11 10\nf 9 12 11\nf 13 14 15\nf 13 15 16\nf 9 10 14\nf 9 14 13\nf 12 15 11\nf 12 16 15\nf 9 13 16\nf 9 16 12\nf 10 11 15\nf 10 15 14\n";

fn boxes(dir: &Path) -> PathBuf {
    let p = dir.join("boxes.obj");
    std::fs::write(&p, TWO_BOXES).unwrap();
    p
}

fn casters(s: &Scene) -> Aabb {
    penumbra::scene::open::caster_bounds(&s.meshes)
}

/// Whether the bounding sphere of `b` lies inside the camera's view (all four side planes),
/// and how far the eye is from its centre relative to r / sin(half the narrower field of view).
fn framing(c: &Camera, b: Aabb) -> (bool, f32) {
    let (centre, r) = ((b.min + b.max) * 0.5, b.diagonal() * 0.5);
    let f = (c.target - c.eye).normalize();
    let right = f.cross(c.up).normalize();
    let up = right.cross(f);
    let ty = (0.5 * c.fov_y).to_radians().tan();
    let tx = ty * c.width as f32 / c.height as f32;
    // A side plane through the eye with inward normal n: the sphere is inside when its centre is
    // at least r in front of it (1e-4 relative slack for rounding).
    let inside = [(right, tx), (-right, tx), (up, ty), (-up, ty)].iter().all(|&(axis, t)| {
        let n = (f * t - axis).normalize();
        (centre - c.eye).dot(n) >= r * (1.0 - 1e-4)
    });
    let half = ty.atan().min(tx.atan());
    (inside, (c.eye - centre).length() / (r / half.sin()))
}

#[test]
fn a_mesh_file_is_staged_on_a_ground_under_a_light_and_framed() {
    let dir = common::temp_dir("open-mesh");
    let obj = boxes(&dir);
    for (w, h) in [(512, 512), (800, 300), (200, 600)] {
        let args = SceneArgs { scene: Some(obj.clone()), width: Some(w), height: Some(h), ..Default::default() };
        let s = args.open().unwrap();
        let b = casters(&s);
        assert_eq!((b.min, b.max), (Vec3::new(-2.0, 0.5, -0.5), Vec3::new(2.0, 1.5, 0.5)), "the ground casts no shadow");
        let ground = &s.meshes[0];
        assert!(!ground.material.casts_shadow && ground.positions.iter().all(|p| p.y == 0.5), "ground at the model's lowest point");
        let gb = ground.bounds();
        assert!(gb.min.x < b.min.x - 5.0 && gb.max.z > b.max.z + 5.0, "ground reaches beyond the model: {gb:?}");
        assert_eq!(s.lights.len(), 1);
        assert!(s.lights[0].center.y > b.max.y, "light above the model");
        let (inside, dist) = framing(&s.camera, b);
        assert!(inside, "{w}x{h}: the bounding sphere leaves the view");
        assert!((dist - 1.0).abs() < 1e-4, "{w}x{h}: not framed tightly: {dist}");
        assert!((s.camera.target - (b.min + b.max) * 0.5).length() < 1e-5);
    }
    // Overrides: eye/target, orbit, light size.
    let args = SceneArgs {
        scene: Some(obj.clone()),
        eye: Some(Vec3::new(0.0, 1.0, 10.0)),
        target: Some(Vec3::new(0.0, 1.0, 0.0)),
        orbit: Some(90.0),
        light_size: Some(0.25),
        ..Default::default()
    };
    let s = args.open().unwrap();
    assert!((s.camera.eye - Vec3::new(10.0, 1.0, 0.0)).length() < 1e-4, "orbit 90° turns +Z to +X: {}", s.camera.eye);
    match s.lights[0].shape {
        penumbra::scene::LightShape::Rect { u, v } => assert!((u.length().max(v.length()) - 0.25).abs() < 1e-6),
        _ => panic!("a rect light"),
    }
}

#[test]
fn render_and_compare_take_a_mesh_file() {
    let dir = common::temp_dir("open-cli");
    let obj = boxes(&dir);
    let bin = env!("CARGO_BIN_EXE_penumbra");
    let png = dir.join("boxes.png");
    let o = Command::new(bin)
        .args(["render", obj.to_str().unwrap(), "--width", "48", "--height", "32", "--drop", "left", "-q", "-o", png.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = image::open(&png).unwrap().to_luma8();
    assert_eq!(img.dimensions(), (48, 32));
    let cache = dir.join("cache");
    let o = Command::new(bin)
        .args(["compare", obj.to_str().unwrap(), "--width", "24", "--height", "24", "--reference", "rt:16", "--methods", "ssv"])
        .args(["--runs", "1", "--out", dir.join("r").to_str().unwrap(), "--cache-dir", cache.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // --select on a TOML scene, and a name the file does not have, are errors naming the choices.
    let toml = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/fig6_simple.toml");
    let o = Command::new(bin).args(["render", toml.to_str().unwrap(), "--select", "x", "-o", png.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("object keys `select` and `drop`"));
    let o = Command::new(bin).args(["render", obj.to_str().unwrap(), "--select", "middle", "-o", png.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("--select = \"middle\"") && err.contains("object 0 \"left\", object 1 \"right\""), "{err}");
}

fn scene_text(object: &str, camera: &str) -> String {
    format!(
        "[camera]\n{camera}\n[[light]]\nkind = \"sphere\"\ncenter = [0, 8, 0]\nradius = 0.5\n[[object]]\nprimitive = \"plane\"\nsize = 40\ncasts_shadow = false\n[[object]]\n{object}\n"
    )
}

fn parse(dir: &Path, text: &str) -> penumbra::Result<Scene> {
    penumbra::scene::file::parse_scene(text, dir, Path::new("test.toml"))
}

#[test]
fn select_drop_and_fit_on_the_selection() {
    let dir = common::temp_dir("open-select");
    boxes(&dir);
    let cam = "eye = [0, 2, 9]\ntarget = [0, 1, 0]";
    let only = |keys: &str| parse(&dir, &scene_text(&format!("mesh = \"boxes.obj\"\n{keys}"), cam));
    let names = |s: &Scene| s.meshes.iter().skip(1).map(|m| m.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(&only("").unwrap()), ["boxes/left", "boxes/right"]);
    assert_eq!(names(&only("select = [\"right\"]").unwrap()), ["boxes/right"]);
    assert_eq!(names(&only("select = [1]").unwrap()), ["boxes/right"]);
    assert_eq!(names(&only("drop = [\"right\"]").unwrap()), ["boxes/left"]);
    assert_eq!(names(&only("select = [0, 1]\ndrop = [0]").unwrap()), ["boxes/right"]);
    // fit measures the selection: one unit box scaled to extent 2, centred, standing on y = 0.
    let s = only("select = [\"right\"]\nfit = 2.0").unwrap();
    let b = s.meshes[1].bounds();
    assert!(
        (b.min - Vec3::new(-1.0, 0.0, -1.0)).abs().max_element() < 1e-6 && (b.max - Vec3::new(1.0, 2.0, 1.0)).abs().max_element() < 1e-6,
        "{b:?}"
    );
    let e = only("select = [\"middle\"]").unwrap_err().to_string();
    assert!(e.contains("object[1].select = \"middle\"") && e.contains("object 1 \"right\""), "{e}");
    let e = only("drop = [\"left\", \"right\"]").unwrap_err().to_string();
    assert!(e.contains("leave nothing"), "{e}");
    let e = only("select = [-1]").unwrap_err().to_string();
    assert!(e.contains("a part name (string) or a node index"), "{e}");
    let e = parse(&dir, &scene_text("primitive = \"box\"\nselect = [0]", cam)).unwrap_err().to_string();
    assert!(e.contains("`select` is for `mesh` objects"), "{e}");
}

#[test]
fn camera_frame_aims_at_the_casters() {
    let dir = common::temp_dir("open-frame");
    boxes(&dir);
    // No eye or target: the default direction; with an eye: its direction from the target.
    for cam in ["frame = true", "frame = true\neye = [0, 0, 5]\ntarget = [0, 0, 0]\nwidth = 300\nheight = 200"] {
        let s = parse(&dir, &scene_text("mesh = \"boxes.obj\"", cam)).unwrap();
        let b = casters(&s);
        let (inside, dist) = framing(&s.camera, b);
        assert!(inside && (dist - 1.0).abs() < 1e-4, "{cam}: {dist}");
        if cam.contains("eye") {
            assert!((s.camera.eye - s.camera.target).normalize().abs_diff_eq(Vec3::Z, 1e-6));
        }
    }
    let e = parse(&dir, &scene_text("mesh = \"boxes.obj\"", "target = [0, 0, 0]")).unwrap_err().to_string();
    assert!(e.contains("needs `eye`") && e.contains("frame = true"), "{e}");
}

#[test]
fn assets_paths_and_missing_models_say_where_to_get_them() {
    let dir = common::temp_dir("open-assets");
    let cam = "eye = [0, 2, 9]\ntarget = [0, 1, 0]";
    let text = scene_text("mesh = \"assets:boxes/boxes.obj\"\nsource = \"https://example.org/models, path boxes.obj (CC0)\"", cam);
    penumbra::scene::file::set_assets_dir(Some(dir.join("nowhere")));
    let e = parse(&dir, &text).unwrap_err().to_string();
    assert!(
        e.contains("does not exist") && e.contains("https://example.org/models") && e.contains("--assets DIR or PENUMBRA_ASSETS"),
        "{e}"
    );
    std::fs::create_dir_all(dir.join("a/boxes")).unwrap();
    boxes(&dir.join("a/boxes"));
    penumbra::scene::file::set_assets_dir(Some(dir.join("a")));
    let s = parse(&dir, &text).unwrap();
    penumbra::scene::file::set_assets_dir(None);
    assert_eq!(s.meshes.len(), 3);
    // A plain relative path with a `source` says where to get it too.
    let e = parse(&dir, &scene_text("mesh = \"gone.obj\"\nsource = \"the moon\"", cam)).unwrap_err().to_string();
    assert!(e.contains("gone.obj") && e.contains("download it from the moon"), "{e}");
}

/// The PalmTree (bevy, 10 meshes: trunk, 7 fronds, a 392-unit terrain and a sea plane): by node
/// index and by node name (a node with its children); dropping the terrain and the sea leaves
/// the tree, whose bounds the README of the assets gives as about 3 × 3.7 × 2.9.
#[test]
fn gltf_parts_by_node_and_name() {
    let Some(palm) = common::asset("PalmTree parts", "bevy-palmtree/PalmTree.gltf") else { return };
    let open = |select: Option<&str>, drop: Option<&str>| {
        SceneArgs { scene: Some(palm.clone()), select: select.map(Into::into), drop: drop.map(Into::into), ..Default::default() }
            .open()
            .unwrap()
    };
    let s = open(None, Some("Landscape,Landscape_plane"));
    assert_eq!(s.meshes.len(), 1 + 8, "ground + trunk + 7 fronds");
    let e = casters(&s).max - casters(&s).min;
    assert!(e.max_element() < 4.0 && e.min_element() > 2.0, "tree extent {e}");
    assert_eq!(open(Some("0"), None).meshes.len(), 2, "node 0: the trunk");
    assert_eq!(open(Some("Empty"), None).meshes.len(), 2, "node Empty and its child Grid: one frond");
    let whole = open(None, None);
    assert!((casters(&whole).max - casters(&whole).min).max_element() > 300.0);
}
