//! Benchmark scenes (issue "Speed"): takes a name, produces the scene the criterion benches and
//! `tools/bench_sweep.rs` time — the built-in default scene, the paper's sphere grid (Fig. 15),
//! a procedural 70k-triangle rock, the Stanford bunny (`scenes/bunny.toml`, from
//! `../shared/assets` when present) — and the parametric scenes of the sweeps (a tessellated
//! sphere of a given silhouette size, a light of a given size).

use super::{Camera, Light, Material, Mesh, Scene, primitives};
use crate::error::Result;
use glam::{Mat4, Quat, Vec3};
use std::path::PathBuf;

/// The repository's `scenes/` folder.
pub fn scenes_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

/// A unit sphere with 70k triangles, displaced by a deterministic bumpy function (many
/// silhouette edges, like a scanned mesh), radius 0.5 at (0, 0.55, 0).
pub fn rock() -> Mesh {
    let (mut p, _, idx) = primitives::sphere(1.0, 265, 133);
    for v in &mut p {
        let d = 1.0 + 0.04 * ((v.x * 23.0).sin() * (v.y * 19.0).cos() + (v.z * 29.0 + v.x * 7.0).sin());
        *v *= d;
    }
    Mesh::new(
        "rock",
        p,
        None,
        idx,
        Mat4::from_scale_rotation_translation(Vec3::splat(0.5), Quat::IDENTITY, Vec3::new(0.0, 0.55, 0.0)),
        Material::default(),
    )
    .expect("the rock is a valid mesh")
}

/// `caster` on a 6×6 ground that casts no shadow, under `light`, seen from `eye`.
pub fn on_ground(caster: Mesh, eye: Vec3, target: Vec3, light: Light) -> Scene {
    let (gp, gn, gi) = primitives::plane(6.0, 6.0);
    let ground = Mesh::new("ground", gp, Some(gn), gi, Mat4::IDENTITY, Material { casts_shadow: false, ..Material::default() })
        .expect("valid ground");
    let camera = Camera { eye, target, up: Vec3::Y, fov_y: 40.0, width: 512, height: 512, near: 0.01 };
    Scene { meshes: vec![ground, caster].into(), camera, lights: vec![light], ambient: Vec3::splat(0.05), background: Vec3::ZERO }
}

/// The 70k-triangle rock on the ground under a 0.6 × 0.6 light (`mesh70k`).
pub fn rock_scene() -> Scene {
    on_ground(
        rock(),
        Vec3::new(0.0, 1.6, 2.4),
        Vec3::new(0.0, 0.4, 0.0),
        Light::rect(Vec3::new(0.8, 2.5, 0.5), Vec3::X * 0.6, Vec3::Z * 0.6),
    )
}

/// A sphere of `segments` × `segments / 2` quads (its silhouette from the light has about
/// `segments` edges... up to 2× that on the tessellation's zig-zag) under a light of side
/// `light_size`: the sweeps' scene.
pub fn sphere_scene(segments: u32, light_size: f32) -> Scene {
    let (p, n, i) = primitives::sphere(0.4, segments, (segments / 2).max(2));
    let m =
        Mesh::new("sphere", p, Some(n), i, Mat4::from_translation(Vec3::new(0.0, 0.6, 0.0)), Material::default()).expect("valid sphere");
    on_ground(
        m,
        Vec3::new(0.0, 1.8, 2.6),
        Vec3::new(0.0, 0.3, 0.0),
        Light::rect(Vec3::new(0.5, 2.2, 0.3), Vec3::X * light_size, Vec3::Z * light_size),
    )
}

/// The named benchmark scene: `default`, `sphere_grid` (Fig. 15), `mesh70k`, `bunny`. `Ok(None)`
/// for the bunny when `../shared/assets` is missing.
pub fn named(name: &str) -> Result<Option<Scene>> {
    Ok(Some(match name {
        "default" => super::file::default_scene(),
        "sphere_grid" => super::file::load_scene(&scenes_dir().join("fig15_sphere_grid.toml"))?,
        "mesh70k" => rock_scene(),
        "bunny" => {
            let asset = scenes_dir().join("../../shared/assets/stanford-bunny/stanford-bunny.obj");
            if !asset.exists() {
                return Ok(None);
            }
            super::file::load_scene(&scenes_dir().join("bunny.toml"))?
        }
        _ => {
            return Err(crate::Error::invalid(format!(
                "unknown benchmark scene '{name}': expected default, sphere_grid, mesh70k or bunny"
            )));
        }
    }))
}

/// Every benchmark scene present on this machine, by name.
pub fn all() -> Result<Vec<(&'static str, Scene)>> {
    let mut out = Vec::new();
    for n in ["default", "sphere_grid", "mesh70k", "bunny"] {
        match named(n)? {
            Some(s) => out.push((n, s)),
            None => eprintln!("note: benchmark scene '{n}' skipped: ../shared/assets/stanford-bunny is not present"),
        }
    }
    Ok(out)
}

/// The frame parameters of frame `i` of a benchmark: the scene's own camera and lights, the
/// light moved by a tiny alternating offset, so every frame recomputes everything that depends
/// on the light (silhouettes, both passes) while the work stays the same.
pub fn jittered(scene: &Scene, i: u64) -> super::FrameParams {
    let mut lights = scene.lights.clone();
    let d = if i.is_multiple_of(2) { 1e-4 } else { -1e-4 };
    for l in &mut lights {
        l.center += Vec3::new(d, 0.0, d);
    }
    super::FrameParams { camera: scene.camera.clone(), lights, time: 0.0 }
}
