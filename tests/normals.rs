//! Vertex normals for meshes without them (`weld::smooth_normals`, used by `Mesh::new`): smooth
//! across a UV seam's duplicated vertices, sharp across creases beyond the crease angle.

mod common;

use glam::{Mat4, Vec3};
use penumbra::scene::{Material, Mesh, primitives};

/// A UV sphere whose seam meridian is duplicated (as files split it for texture coordinates),
/// given without normals: every vertex normal is within 1° of the analytic one (measured
/// 0.0°–0.4° at 48 × 24; area-weighted per render vertex, as before, left the seam's vertices
/// ~4° off and split shading along the meridian).
#[test]
fn welded_sphere_without_normals_is_smooth() {
    let (p, _, idx) = primitives::sphere(1.0, 48, 24);
    // Duplicate the vertices on the x > 0, z ≈ 0 meridian for the triangles on one side.
    let mut p2 = p.clone();
    let mut map = std::collections::HashMap::new();
    let idx2: Vec<[u32; 3]> = idx
        .iter()
        .map(|t| {
            let c = t.iter().map(|&i| p[i as usize]).fold(Vec3::ZERO, |a, b| a + b) / 3.0;
            if c.x > 0.0 && c.z > 0.0 {
                t.map(|i| {
                    let q = p[i as usize];
                    if q.z.abs() < 1e-6 && q.x > 0.0 {
                        *map.entry(i).or_insert_with(|| {
                            p2.push(q);
                            (p2.len() - 1) as u32
                        })
                    } else {
                        i
                    }
                })
            } else {
                *t
            }
        })
        .collect();
    assert!(!map.is_empty(), "the test must make a seam");
    let m = Mesh::new("sphere", p2, None, idx2, Mat4::IDENTITY, Material::default()).unwrap();
    let mut worst = 0.0f32;
    for (q, n) in m.positions.iter().zip(&m.normals) {
        worst = worst.max(n.angle_between(q.normalize()).to_degrees());
    }
    eprintln!("sphere: worst normal error {worst:.3}°");
    assert!(worst < 1.0, "worst normal error {worst}°");
    // One normal per position: the seam's duplicates got their twins' normals (no shading seam).
    let mut by_pos: std::collections::HashMap<[u32; 3], Vec3> = std::collections::HashMap::new();
    for (q, n) in m.positions.iter().zip(&m.normals) {
        let first = *by_pos.entry(q.to_array().map(f32::to_bits)).or_insert(*n);
        assert!((first - *n).length() < 1e-6, "two normals at {q}: {first} and {n}");
    }
}

/// A cube given as 8 shared vertices without normals (as a CAD export may be): its 90° edges
/// are creases, so every corner gets exactly its face's normal (the vertices are split: 24).
#[test]
fn cube_with_shared_vertices_stays_faceted() {
    let p: Vec<Vec3> = (0..8).map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32)).collect();
    let f = common::CUBE_FACES.to_vec();
    let m = Mesh::new("cube", p, None, f, Mat4::IDENTITY, Material::default()).unwrap();
    assert_eq!(m.positions.len(), 24);
    for t in 0..m.indices.len() {
        let [a, b, c] = m.triangle(t);
        let face = (b - a).cross(c - a).normalize();
        for &i in &m.indices[t] {
            assert!((m.normals[i as usize] - face).length() < 1e-6, "triangle {t}: {} vs {face}", m.normals[i as usize]);
        }
    }
    // The split vertices still weld into one closed topology (shadows are unchanged).
    let distinct: std::collections::HashSet<u32> = m.topology.iter().flatten().copied().collect();
    assert_eq!(distinct.len(), 8);
}

/// The scene key `crease_angle` on a mesh object: a cube OBJ without normals is faceted at the
/// default (its 90° edges are creases) and smooth-shaded with `crease_angle = 100`; an angle
/// outside 0–180 is an error naming the key.
#[test]
fn crease_angle_scene_key() {
    let dir = std::env::temp_dir().join(format!("penumbra-crease-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut obj = String::new();
    for i in 0..8 {
        obj += &format!("v {} {} {}\n", i & 1, (i >> 1) & 1, (i >> 2) & 1);
    }
    for f in common::CUBE_FACES {
        obj += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    std::fs::write(dir.join("cube.obj"), obj).unwrap();
    let scene = |extra: &str| {
        format!(
            "[camera]\neye = [3, 3, 3]\ntarget = [0.5, 0.5, 0.5]\nwidth = 16\nheight = 16\n[[light]]\nkind = \"rect\"\ncenter = [0.5, 3, 0.5]\nu = [1, 0, 0]\nv = [0, 0, 1]\n[[object]]\nmesh = \"cube.obj\"\n{extra}\n"
        )
    };
    let load = |extra: &str| {
        std::fs::write(dir.join("s.toml"), scene(extra)).unwrap();
        penumbra::scene::file::load_scene(&dir.join("s.toml"))
    };
    let load_ok = |extra: &str| load(extra).unwrap();
    let faceted = load("").unwrap();
    assert_eq!(faceted.meshes[0].positions.len(), 24);
    let smooth = load("crease_angle = 100").unwrap();
    let m = &smooth.meshes[0];
    assert_eq!(m.positions.len(), 8);
    for (p, n) in m.positions.iter().zip(&m.normals) {
        // The corner normal of a cube averaged over its 3 faces points away from the centre.
        assert!(n.angle_between(*p - Vec3::splat(0.5)).to_degrees() < 0.05, "{p}: {n}");
    }
    let e = load("crease_angle = 200").unwrap_err().to_string();
    assert!(e.contains("crease_angle") && e.contains("s.toml"), "{e}");
    // `fit`: largest extent 2, centred on x = z = 0, standing on y = 0; then the object's own
    // transform (scale 0.5, translate y + 1).
    let bounds = |sc: &penumbra::scene::Scene| sc.meshes[0].bounds();
    let b = bounds(&load_ok("fit = 2.0"));
    assert!((b.min - Vec3::new(-1.0, 0.0, -1.0)).length() < 1e-5 && (b.max - Vec3::new(1.0, 2.0, 1.0)).length() < 1e-5, "{b:?}");
    let b = bounds(&load_ok("fit = 2.0\nscale = 0.5\ntranslate = [0, 1, 0]"));
    assert!((b.min - Vec3::new(-0.5, 1.0, -0.5)).length() < 1e-5 && (b.max - Vec3::new(0.5, 2.0, 0.5)).length() < 1e-5, "{b:?}");
    let e = load("fit = -1").unwrap_err().to_string();
    assert!(e.contains("fit") && e.contains("positive"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
