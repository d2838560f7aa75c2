//! Loader tests: OBJ, glTF/GLB, TOML scene files and primitives, written to a temp dir by the
//! tests themselves; malformed inputs must give errors naming the file, never panics.

mod common;

use glam::{Mat4, Quat, Vec3};
use penumbra::scene::file::{default_scene, load_scene, parse_scene};
use penumbra::scene::gltf::load_gltf;
use penumbra::scene::obj::{LoadedMesh, load_obj};
use penumbra::scene::{Material, Mesh, Scene, primitives};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use common::{asset, missing_asset, temp_dir};

fn write(dir: &Path, name: &str, data: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, data).unwrap();
    p
}

/// Every undirected edge of `topology` is used by exactly two triangles, in opposite directions.
fn assert_closed(topology: &[[u32; 3]], what: &str) {
    let mut e: HashMap<(u32, u32), usize> = HashMap::new();
    for t in topology {
        for k in 0..3 {
            *e.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    assert!(!e.is_empty(), "{what}: no edges");
    for (&(a, b), &n) in &e {
        assert_eq!(n, 1, "{what}: directed edge {a}->{b} used {n} times");
        assert_eq!(e.get(&(b, a)), Some(&1), "{what}: edge {a}-{b} is not shared by exactly two triangles");
    }
}

fn signed_volume(m: &Mesh) -> f32 {
    (0..m.indices.len())
        .map(|t| {
            let [a, b, c] = m.triangle(t);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

fn distinct(topology: &[[u32; 3]]) -> usize {
    let mut v: Vec<u32> = topology.iter().flatten().copied().collect();
    v.sort_unstable();
    v.dedup();
    v.len()
}

fn mesh_of(l: LoadedMesh) -> Mesh {
    Mesh::new(l.name, l.positions, l.normals, l.indices, Mat4::IDENTITY, Material::default()).unwrap()
}

fn err_string<T: std::fmt::Debug>(r: penumbra::Result<T>) -> String {
    match r {
        Ok(v) => panic!("expected an error, got {v:?}"),
        Err(e) => e.to_string(),
    }
}

fn assert_err_mentions(msg: &str, file: &str, words: &[&str]) {
    assert!(msg.contains(file), "error does not name '{file}': {msg}");
    let lower = msg.to_lowercase();
    assert!(words.iter().any(|w| lower.contains(&w.to_lowercase())), "error mentions none of {words:?}: {msg}");
}

// ---------------------------------------------------------------- OBJ

/// A unit cube with 8 positions and 6 face normals: `f v//vn` splits it into 24 vertices.
const CUBE_OBJ: &str = "\
mtllib cube.mtl
o cube
v -0.5 -0.5 -0.5
v  0.5 -0.5 -0.5
v  0.5  0.5 -0.5
v -0.5  0.5 -0.5
v -0.5 -0.5  0.5
v  0.5 -0.5  0.5
v  0.5  0.5  0.5
v -0.5  0.5  0.5
vn 0 0 -1
vn 0 0 1
vn 0 -1 0
vn 0 1 0
vn -1 0 0
vn 1 0 0
usemtl red
f 1//1 4//1 3//1 2//1
f 5//2 6//2 7//2 8//2
f 1//3 2//3 6//3 5//3
f 4//4 8//4 7//4 3//4
f 1//5 5//5 8//5 4//5
f 2//6 3//6 7//6 6//6
";

#[test]
fn obj_cube_with_split_seams_welds_closed() {
    let dir = temp_dir("objcube");
    write(&dir, "cube.mtl", "newmtl red\nKd 0.2 0.4 0.6\n");
    let path = write(&dir, "cube.obj", CUBE_OBJ);
    let loaded = load_obj(&path).unwrap();
    assert_eq!(loaded.len(), 1);
    let l = &loaded[0];
    assert_eq!(l.positions.len(), 24, "v//vn with 6 normals gives 24 split vertices");
    assert_eq!(l.indices.len(), 12);
    assert_eq!(l.base_color, Some(Vec3::new(0.2, 0.4, 0.6)));
    assert!(!l.double_sided);
    let normals = l.normals.as_ref().expect("file normals kept");
    assert_eq!(normals.len(), 24);
    // Raw indices are not closed (seams split), the welded topology is.
    let m = mesh_of(l.clone());
    assert_eq!(distinct(&m.indices), 24);
    assert_eq!(distinct(&m.topology), 8);
    assert_closed(&m.topology, "welded OBJ cube");
    assert!((signed_volume(&m) - 1.0).abs() < 1e-5, "outward, volume 1: {}", signed_volume(&m));
    // Face normals survive: every vertex normal is axis-aligned.
    assert!(m.normals.iter().all(|n| (n.abs().max_element() - 1.0).abs() < 1e-6));
}

#[test]
fn obj_missing_mtl_is_only_a_warning() {
    let dir = temp_dir("objnomtl");
    let path = write(&dir, "nomtl.obj", CUBE_OBJ); // mtllib cube.mtl does not exist here
    let loaded = load_obj(&path).unwrap();
    assert_eq!(loaded[0].indices.len(), 12);
    assert_eq!(loaded[0].base_color, None);
}

#[test]
fn obj_malformed_files_are_errors_naming_the_file() {
    let dir = temp_dir("objbad");
    let p = write(&dir, "truncated_index.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n");
    assert_err_mentions(&err_string(load_obj(&p)), "truncated_index.obj", &["out of bounds", "out of range"]);
    let p = write(&dir, "nan_coord.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
    assert_err_mentions(&err_string(load_obj(&p)), "nan_coord.obj", &["NaN", "finite"]);
    let p = write(&dir, "garbage.obj", "v 0 zero 0\nf 1 2 3\n");
    assert_err_mentions(&err_string(load_obj(&p)), "garbage.obj", &["parse", "error"]);
    let p = write(&dir, "empty.obj", "# nothing\n");
    assert_err_mentions(&err_string(load_obj(&p)), "empty.obj", &["no triangles"]);
    let p = dir.join("does_not_exist.obj");
    assert_err_mentions(&err_string(load_obj(&p)), "does_not_exist.obj", &["no such file", "not found", "cannot find"]);
}

// ---------------------------------------------------------------- glTF

use common::{SQUARE_B, TRI_A, base64, glb, gltf_buffer, gltf_json};

/// Analytic world transform of node 1: T(1,2,3) · R_y(90°) · S(2): (x, y, z) ↦ (2z+1, 2y+2, 3-2x).
fn world(p: [f32; 3]) -> Vec3 {
    Vec3::new(2.0 * p[2] + 1.0, 2.0 * p[1] + 2.0, 3.0 - 2.0 * p[0])
}

fn check_test_gltf(meshes: &[LoadedMesh], what: &str) {
    assert_eq!(meshes.len(), 2, "{what}: two triangle primitives (the LINES one is skipped)");
    let (a, b) = (&meshes[0], &meshes[1]);
    assert_eq!(a.base_color, Some(Vec3::new(1.0, 0.0, 0.0)), "{what}");
    assert_eq!(b.base_color, Some(Vec3::new(0.0, 0.0, 1.0)), "{what}");
    assert!(a.double_sided && !b.double_sided, "{what}: doubleSided");
    assert!(a.name.contains("pair") && b.name.contains("pair"), "{what}: names {} {}", a.name, b.name);
    assert_eq!(a.indices, vec![[0, 1, 2]]);
    assert_eq!(b.indices, vec![[0, 1, 2], [0, 2, 3]]);
    for (got, want) in a.positions.iter().zip(TRI_A).chain(b.positions.iter().zip(SQUARE_B)) {
        assert!((*got - world(want)).length() < 1e-5, "{what}: {got} vs {}", world(want));
    }
    assert_eq!(a.positions.len(), 3);
    assert_eq!(b.positions.len(), 4);
    // Normal (0,0,1) rotated 90° about Y is +X.
    let n = a.normals.as_ref().expect("normals of primitive A");
    assert!(n.iter().all(|n| (*n - Vec3::X).length() < 1e-5), "{what}: normals {n:?}");
    assert!(b.normals.is_none());
    // Winding kept: the geometric normal of A is the transformed file normal.
    let [p0, p1, p2] = [a.positions[0], a.positions[1], a.positions[2]];
    assert!((p1 - p0).cross(p2 - p0).normalize().dot(Vec3::X) > 0.9999);
}

#[test]
fn gltf_hierarchy_primitives_and_materials() {
    let dir = temp_dir("gltf");
    let data_uri = format!("data:application/octet-stream;base64,{}", base64(&gltf_buffer()));
    let p = write(&dir, "embedded.gltf", gltf_json(Some(&data_uri)));
    check_test_gltf(&load_gltf(&p).unwrap(), "embedded .gltf");

    write(&dir, "pair.bin", gltf_buffer());
    let p = write(&dir, "external.gltf", gltf_json(Some("pair.bin")));
    check_test_gltf(&load_gltf(&p).unwrap(), ".gltf + .bin");

    let p = write(&dir, "binary.glb", glb(&gltf_json(None), &gltf_buffer()));
    check_test_gltf(&load_gltf(&p).unwrap(), ".glb");

    // Through a scene file: doubleSided → two_sided unless overridden; colour override.
    let scene = format!(
        "{CAMERA_AND_LIGHT}
[[object]]
mesh = \"binary.glb\"
[[object]]
mesh = \"external.gltf\"
color = [0.5, 0.5, 0.5]
two_sided = false
translate = [0.0, 10.0, 0.0]
"
    );
    let sp = write(&dir, "uses_gltf.toml", scene);
    let s = load_scene(&sp).unwrap();
    assert_eq!(s.meshes.len(), 4);
    assert!(s.meshes[0].material.two_sided && !s.meshes[1].material.two_sided);
    assert_eq!(s.meshes[0].material.base_color, Vec3::X);
    assert_eq!(s.meshes[1].material.base_color, Vec3::Z);
    assert!(!s.meshes[2].material.two_sided && s.meshes[2].material.base_color == Vec3::splat(0.5));
    assert!((s.meshes[2].positions[1] - (world(TRI_A[1]) + Vec3::new(0.0, 10.0, 0.0))).length() < 1e-5);
}

#[test]
fn gltf_malformed_files_are_errors_naming_the_file() {
    let dir = temp_dir("gltfbad");
    let p = write(&dir, "bad_json.gltf", "{ \"asset\": { \"version\": \"2.0\" }, \"nodes\": [ ");
    assert_err_mentions(&err_string(load_gltf(&p)), "bad_json.gltf", &["invalid glTF", "json", "EOF"]);
    let p = write(&dir, "missing_bin.gltf", gltf_json(Some("nowhere.bin")));
    let msg = err_string(load_gltf(&p));
    assert_err_mentions(&msg, "missing_bin.gltf", &["buffer"]);
    assert!(msg.contains("nowhere.bin"), "{msg}");
    // Buffer shorter than its views: a clear error, not a panic inside the reader.
    let json = gltf_json(Some("short.bin")).replace("\"byteLength\": 132", "\"byteLength\": 40");
    write(&dir, "short.bin", &gltf_buffer()[..40]);
    let p = write(&dir, "short_buffer.gltf", json);
    assert_err_mentions(&err_string(load_gltf(&p)), "short_buffer.gltf", &["past the end", "buffer", "invalid"]);
    // Out-of-range index.
    let mut buf = gltf_buffer();
    buf[84..86].copy_from_slice(&77u16.to_le_bytes());
    write(&dir, "bad_index.bin", &buf);
    let p = write(&dir, "bad_index.gltf", gltf_json(Some("bad_index.bin")));
    assert_err_mentions(&err_string(load_gltf(&p)), "bad_index.gltf", &["out of range"]);
    let p = write(&dir, "truncated.glb", &glb(&gltf_json(None), &gltf_buffer())[..50]);
    assert_err_mentions(&err_string(load_gltf(&p)), "truncated.glb", &["invalid glTF", "glb", "length", "eof"]);
    assert_err_mentions(&err_string(load_gltf(&dir.join("absent.glb"))), "absent.glb", &["no such file", "not found", "cannot find"]);
}

#[test]
fn truncated_and_corrupted_files_never_panic() {
    let dir = temp_dir("fuzz");
    let glb_bytes = glb(&gltf_json(None), &gltf_buffer());
    for n in (0..glb_bytes.len()).step_by(7) {
        let p = write(&dir, "cut.glb", &glb_bytes[..n]);
        let _ = load_gltf(&p);
    }
    let json = gltf_json(Some("pair.bin"));
    write(&dir, "pair.bin", gltf_buffer());
    for n in (0..json.len()).step_by(11) {
        let p = write(&dir, "cut.gltf", &json[..n]);
        assert!(load_gltf(&p).is_err());
    }
    // Corrupt numbers in the JSON: wrong component types, counts, offsets, strides.
    for (from, to) in [
        ("\"componentType\": 5126, \"count\": 3", "\"componentType\": 5121, \"count\": 3"),
        ("\"count\": 4", "\"count\": 4000000000"),
        ("\"count\": 6", "\"count\": 0"),
        ("\"byteOffset\": 36", "\"byteOffset\": 1000"),
        ("\"byteLength\": 84 }", "\"byteLength\": 84, \"byteStride\": 4 }"),
        ("\"type\": \"SCALAR\"", "\"type\": \"VEC2\""),
        ("\"mesh\": 0", "\"mesh\": 7"),
        ("\"children\": [1]", "\"children\": [0]"),
        ("\"rotation\": [0.0", "\"matrix\": [0,0,0,0, 0,0,0,0, 0,0,0,0, 0,0,0,0], \"r\": [0.0"),
    ] {
        assert!(json.contains(from), "{from}");
        let p = write(&dir, "corrupt.gltf", json.replace(from, to));
        let _ = load_gltf(&p);
    }
    for n in 0..CUBE_OBJ.len() {
        let p = write(&dir, "cut.obj", &CUBE_OBJ[..n]);
        let _ = load_obj(&p);
    }
}

#[test]
fn khronos_box_if_present() {
    for name in ["Box.gltf", "Box.glb"] {
        let Some(p) = asset("the Khronos box", &format!("khronos-box/{name}")) else { continue };
        let meshes = load_gltf(&p).unwrap();
        let tris: usize = meshes.iter().map(|m| m.indices.len()).sum();
        assert_eq!(tris, 12, "{name}");
        let m = mesh_of(meshes[0].clone());
        assert_closed(&m.topology, name);
        assert!((signed_volume(&m) - 1.0).abs() < 1e-4, "{name}: volume {}", signed_volume(&m));
        let b = m.bounds();
        assert!((b.min - Vec3::splat(-0.5)).abs().max_element() < 1e-5 && (b.max - Vec3::splat(0.5)).abs().max_element() < 1e-5);
    }
}

// ---------------------------------------------------------------- scene files

const CAMERA_AND_LIGHT: &str = "
[camera]
eye = [0.0, 3.0, 4.5]
target = [0.0, 0.4, 0.0]
fov_y = 40.0
width = 64
height = 48
[[light]]
kind = \"rect\"
center = [0.0, 3.0, 0.0]
u = [1.0, 0.0, 0.0]
v = [0.0, 0.0, 1.0]
";

fn parse(name: &str, text: &str) -> penumbra::Result<Scene> {
    parse_scene(text, &std::env::temp_dir(), Path::new(name))
}

#[test]
fn scene_file_keys_are_applied() {
    let text = format!(
        "ambient = [0.1, 0.2, 0.3]
background = [0.5, 0.5, 0.5]
{CAMERA_AND_LIGHT}
color = [1.0, 0.5, 0.25]
intensity = 2.0
[[light]]
kind = \"sphere\"
center = [1.0, 2.0, 3.0]
radius = 0.25
[[object]]
name = \"unit box\"
primitive = \"box\"
scale = [2.0, 1.0, 1.0]
rotate = [0.0, 90.0, 0.0]
translate = [0.0, 1.0, 0.0]
color = [0.1, 0.9, 0.1]
specular = 0.5
shininess = 10.0
casts_shadow = false
"
    );
    let s = parse("keys.toml", &text).unwrap();
    assert_eq!(s.ambient, Vec3::new(0.1, 0.2, 0.3));
    assert_eq!(s.background, Vec3::splat(0.5));
    assert_eq!((s.camera.width, s.camera.height, s.camera.near), (64, 48, 0.01));
    assert_eq!(s.lights.len(), 2);
    assert_eq!(s.lights[0].emission(), Vec3::new(2.0, 1.0, 0.5));
    assert_eq!(s.lights[1].shape, penumbra::scene::LightShape::Sphere { radius: 0.25 });
    let m = &s.meshes[0];
    assert_eq!(m.name, "unit box");
    assert_eq!(
        m.material,
        Material {
            base_color: Vec3::new(0.1, 0.9, 0.1),
            specular: 0.5,
            shininess: 10.0,
            casts_shadow: false,
            two_sided: false,
            base_color_texture: None
        }
    );
    // Scale X by 2 first, then rotate 90° about Y: the long side ends up along Z.
    let b = m.bounds();
    assert!((b.min - Vec3::new(-0.5, 0.5, -1.0)).length() < 1e-5 && (b.max - Vec3::new(0.5, 1.5, 1.0)).length() < 1e-5, "{b:?}");
    let want = Mat4::from_translation(Vec3::Y)
        * Mat4::from_quat(Quat::from_rotation_y(90f32.to_radians()))
        * Mat4::from_scale(Vec3::new(2.0, 1.0, 1.0));
    let (p, _, _) = primitives::boxx(Vec3::ONE);
    for (got, orig) in m.positions.iter().zip(p) {
        assert!((*got - want.transform_point3(orig)).length() < 1e-5);
    }
    // Rotations apply X, then Y, then Z.
    let text = format!("{CAMERA_AND_LIGHT}\n[[object]]\nprimitive = \"triangle\"\nrotate = [90.0, 90.0, 0.0]\n");
    let s = parse("euler.toml", &text).unwrap();
    let (p, _, _) = primitives::triangle(1.0);
    let r = Mat4::from_rotation_y(90f32.to_radians()) * Mat4::from_rotation_x(90f32.to_radians());
    for (got, orig) in s.meshes[0].positions.iter().zip(p) {
        assert!((*got - r.transform_point3(orig)).length() < 1e-5);
    }
}

#[test]
fn scene_file_errors_name_the_file() {
    let ok_object = "\n[[object]]\nprimitive = \"sphere\"\n";
    let cases: Vec<(&str, String, &[&str])> = vec![
        ("syntax.toml", format!("{CAMERA_AND_LIGHT}{ok_object}eye = [1, 2\n"), &["line", "parse"]),
        ("unknown_key.toml", format!("{CAMERA_AND_LIGHT}{ok_object}colr = [1.0, 0.0, 0.0]\n"), &["unknown field", "colr"]),
        ("width0.toml", format!("{CAMERA_AND_LIGHT}{ok_object}").replace("width = 64", "width = 0"), &["width"]),
        ("width_huge.toml", format!("{CAMERA_AND_LIGHT}{ok_object}").replace("width = 64", "width = 100000"), &["width"]),
        ("width_negative.toml", format!("{CAMERA_AND_LIGHT}{ok_object}").replace("width = 64", "width = -5"), &["width", "invalid"]),
        (
            "nan_camera.toml",
            format!("{CAMERA_AND_LIGHT}{ok_object}").replace("eye = [0.0, 3.0, 4.5]", "eye = [nan, 3.0, 4.5]"),
            &["camera.eye", "finite"],
        ),
        ("inf_fov.toml", format!("{CAMERA_AND_LIGHT}{ok_object}").replace("fov_y = 40.0", "fov_y = inf"), &["fov_y"]),
        (
            "short_array.toml",
            format!("{CAMERA_AND_LIGHT}{ok_object}").replace("target = [0.0, 0.4, 0.0]", "target = [0.0, 0.4]"),
            &["length"],
        ),
        ("no_camera.toml", format!("{ok_object}\n[[light]]\nkind = \"sphere\"\ncenter = [0.0, 3.0, 0.0]\nradius = 0.5\n"), &["camera"]),
        ("no_light.toml", format!("{CAMERA_AND_LIGHT}{ok_object}").split("[[light]]").next().unwrap().to_string() + ok_object, &["light"]),
        ("no_object.toml", CAMERA_AND_LIGHT.to_string(), &["object"]),
        (
            "bad_primitive.toml",
            format!("{CAMERA_AND_LIGHT}\n[[object]]\nprimitive = \"dodecahedron\"\n"),
            &["unknown variant", "dodecahedron"],
        ),
        (
            "bad_kind.toml",
            format!("{CAMERA_AND_LIGHT}{ok_object}").replace("kind = \"rect\"", "kind = \"spot\""),
            &["unknown variant", "spot"],
        ),
        ("wrong_key.toml", format!("{CAMERA_AND_LIGHT}\n[[object]]\nprimitive = \"box\"\nradius = 1.0\n"), &["radius", "does not apply"]),
        ("bad_size.toml", format!("{CAMERA_AND_LIGHT}\n[[object]]\nprimitive = \"box\"\nsize = [1.0, 2.0]\n"), &["size"]),
        ("neg_radius.toml", format!("{CAMERA_AND_LIGHT}\n[[object]]\nprimitive = \"sphere\"\nradius = -1.0\n"), &["radius", "> 0"]),
        (
            "nan_translate.toml",
            format!("{CAMERA_AND_LIGHT}\n[[object]]\nprimitive = \"sphere\"\ntranslate = [0.0, nan, 0.0]\n"),
            &["translate", "finite"],
        ),
        ("zero_scale.toml", format!("{CAMERA_AND_LIGHT}\n[[object]]\nprimitive = \"sphere\"\nscale = 0.0\n"), &["scale"]),
        ("huge_segments.toml", format!("{CAMERA_AND_LIGHT}\n[[object]]\nprimitive = \"sphere\"\nsegments = 100000000\n"), &["segments"]),
        ("both.toml", format!("{CAMERA_AND_LIGHT}\n[[object]]\nprimitive = \"sphere\"\nmesh = \"a.obj\"\n"), &["either"]),
        ("neither.toml", format!("{CAMERA_AND_LIGHT}\n[[object]]\ncolor = [1.0, 1.0, 1.0]\n"), &["mesh", "primitive"]),
        (
            "light_not_perp.toml",
            format!("{CAMERA_AND_LIGHT}{ok_object}").replace("v = [0.0, 0.0, 1.0]", "v = [1.0, 0.0, 1.0]"),
            &["perpendicular"],
        ),
        ("light_no_v.toml", format!("{CAMERA_AND_LIGHT}{ok_object}").replace("v = [0.0, 0.0, 1.0]", ""), &["`v`"]),
        (
            "missing_mesh.toml",
            format!("{CAMERA_AND_LIGHT}\n[[object]]\nmesh = \"definitely_missing_mesh.obj\"\n"),
            &["no such file", "not found", "cannot find"],
        ),
        ("bad_ext.toml", format!("{CAMERA_AND_LIGHT}\n[[object]]\nmesh = \"model.stl\"\n"), &["unsupported", ".stl"]),
        (
            "missing_texture.toml",
            format!("{CAMERA_AND_LIGHT}{ok_object}").replace("kind = \"rect\"", "kind = \"rect\"\ntexture = \"no_such_texture.png\""),
            &["no_such_texture.png"],
        ),
        (
            "camera_up.toml",
            format!("{CAMERA_AND_LIGHT}{ok_object}").replace("target = [0.0, 0.4, 0.0]", "target = [0.0, 0.4, 0.0]\nup = [0.0, 0.0, 0.0]"),
            &["up"],
        ),
    ];
    for (name, text, words) in cases {
        let msg = err_string(parse(name, &text));
        assert_err_mentions(&msg, name, words);
    }
    // The missing mesh error names the mesh file too.
    let msg = err_string(parse("m.toml", &format!("{CAMERA_AND_LIGHT}\n[[object]]\nmesh = \"definitely_missing_mesh.obj\"\n")));
    assert!(msg.contains("definitely_missing_mesh.obj"), "{msg}");
    // A broken mesh file: both files named.
    let dir = temp_dir("scenebadmesh");
    write(&dir, "nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
    let sp = write(&dir, "uses_nan.toml", format!("{CAMERA_AND_LIGHT}\n[[object]]\nmesh = \"nan.obj\"\n"));
    let msg = err_string(load_scene(&sp));
    assert!(msg.contains("nan.obj") && msg.contains("uses_nan.toml"), "{msg}");
    // A missing scene file.
    assert_err_mentions(
        &err_string(load_scene(&dir.join("no_scene.toml"))),
        "no_scene.toml",
        &["no such file", "not found", "cannot find"],
    );
    // Garbage never panics.
    for junk in ["", "\0\0\0", "[[[", "camera = 5", "[camera]\neye = \"x\"", "[[object]]\nscale = [1, 2]", "ambient = [1e40, 0, 0]"] {
        assert!(parse("junk.toml", junk).is_err());
    }
}

#[test]
fn light_texture_is_loaded_linear() {
    let dir = temp_dir("texture");
    let mut img = image::RgbImage::new(2, 1);
    img.put_pixel(0, 0, image::Rgb([255, 0, 128]));
    img.put_pixel(1, 0, image::Rgb([0, 255, 0]));
    img.save(dir.join("tex.png")).unwrap();
    let text =
        CAMERA_AND_LIGHT.replace("kind = \"rect\"", "kind = \"rect\"\ntexture = \"tex.png\"") + "\n[[object]]\nprimitive = \"sphere\"\n";
    let sp = write(&dir, "tex.toml", text);
    let s = load_scene(&sp).unwrap();
    let t = s.lights[0].texture.as_ref().expect("texture loaded");
    assert_eq!((t.width, t.height, t.texels.len()), (2, 1, 2));
    assert!((t.texels[0] - Vec3::new(1.0, 0.0, 0.2158605)).abs().max_element() < 1e-4, "{:?}", t.texels[0]);
    assert!((t.texels[1] - Vec3::Y).abs().max_element() < 1e-6);
}

#[test]
fn shipped_scenes_load_and_validate() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            // Scenes of third-party assets (bunny.toml, assets.toml) need ../shared/assets,
            // which a clone does not have: skipped then (said, and a failure under CI); a scene
            // whose files are there must load.
            let text = std::fs::read_to_string(&p).unwrap();
            let missing = text
                .lines()
                .filter_map(|l| l.trim().strip_prefix("mesh = \""))
                .filter_map(|l| l.split('"').next())
                .map(|m| m.strip_prefix("assets:").map_or(dir.join(m), |r| penumbra::scene::file::assets_dir().0.join(r)))
                .find(|f| !f.exists());
            if let Some(f) = missing {
                missing_asset(&p.display().to_string(), &f);
                names.push(p.file_name().unwrap().to_string_lossy().into_owned());
                continue;
            }
            let s = load_scene(&p).unwrap_or_else(|e| panic!("{e}"));
            s.validate().unwrap();
            assert!(!s.meshes.is_empty() && !s.lights.is_empty(), "{}", p.display());
            assert_eq!((s.camera.width, s.camera.height), (512, 512), "{}", p.display());
            // Every rect light emits towards the geometry (the centre of the scene's bounds).
            let b = s.bounds();
            for l in &s.lights {
                if let penumbra::scene::LightShape::Rect { u, v } = l.shape {
                    assert!(
                        u.cross(v).dot((b.min + b.max) * 0.5 - l.center) > 0.0,
                        "{}: rect light emits away from the scene",
                        p.display()
                    );
                }
            }
            // Flat receivers/casters face the light (+Y).
            for m in s.meshes.iter() {
                if m.indices.len() <= 2 {
                    let [a, b, c] = m.triangle(0);
                    assert!((b - a).cross(c - a).y > 0.0, "{}: {} faces down", p.display(), m.name);
                }
            }
            names.push(p.file_name().unwrap().to_string_lossy().into_owned());
        }
    }
    for want in
        ["default.toml", "fig6_simple.toml", "fig15_sphere_grid.toml", "fig17_box_large_light.toml", "fig18_overlap.toml", "quad.toml"]
    {
        assert!(names.iter().any(|n| n == want), "scenes/{want} missing");
    }
    let s = default_scene();
    s.validate().unwrap();
    assert!(s.meshes.len() >= 4 && s.meshes.iter().any(|m| m.name == "torus"));

    // quad.toml: the exact case, a quad parallel to the light.
    let s = load_scene(&dir.join("quad.toml")).unwrap();
    let caster: Vec<&Mesh> = s.meshes.iter().filter(|m| m.material.casts_shadow).collect();
    assert_eq!(caster.len(), 1);
    assert!(caster[0].positions.iter().all(|p| (p.y - 1.5).abs() < 1e-6));
    assert_eq!(s.lights.len(), 1);
}

// ---------------------------------------------------------------- primitives

#[test]
fn primitives_are_closed_and_outward() {
    let shapes = [
        ("box", primitives::boxx(Vec3::new(1.0, 0.5, 2.0))),
        ("sphere", primitives::sphere(0.7, 24, 12)),
        ("cylinder", primitives::cylinder(0.4, 1.3, 20)),
        ("cone", primitives::cone(0.4, 1.3, 20)),
        ("torus", primitives::torus(1.0, 0.3, 32, 16)),
    ];
    for (name, (p, n, idx)) in shapes {
        assert_eq!(p.len(), n.len(), "{name}");
        assert!(n.iter().all(|v| (v.length() - 1.0).abs() < 1e-5), "{name}: unit normals");
        let m = Mesh::new(name, p, Some(n), idx, Mat4::IDENTITY, Material::default()).unwrap();
        assert_closed(&m.topology, name);
        assert!(signed_volume(&m) > 0.0, "{name}: signed volume {}", signed_volume(&m));
        // Triangles agree with their vertex normals (outward).
        for (t, tri) in m.indices.iter().enumerate() {
            let [a, b, c] = m.triangle(t);
            let avg: Vec3 = tri.iter().map(|&i| m.normals[i as usize]).sum();
            assert!((b - a).cross(c - a).dot(avg) > 0.0, "{name}: triangle {t} faces inward");
        }
    }
    for (name, (p, _, idx)) in
        [("plane", primitives::plane(2.0, 1.0)), ("quad", primitives::quad(1.0, 1.0)), ("triangle", primitives::triangle(1.0))]
    {
        for t in idx {
            let [a, b, c] = t.map(|i| p[i as usize]);
            assert!((b - a).cross(c - a).normalize().dot(Vec3::Y) > 0.9999, "{name} faces +Y");
        }
    }
}

#[test]
fn mirrored_scene_objects_stay_outward() {
    for prim in ["box", "sphere", "torus", "cylinder", "cone"] {
        let text =
            format!("{CAMERA_AND_LIGHT}\n[[object]]\nprimitive = \"{prim}\"\nscale = [-1.0, 2.0, 1.0]\nrotate = [10.0, 20.0, 30.0]\n");
        let s = parse("mirror.toml", &text).unwrap();
        let m = &s.meshes[0];
        assert_closed(&m.topology, prim);
        assert!(signed_volume(m) > 0.0, "{prim}: mirrored object turned inside out");
    }
}
