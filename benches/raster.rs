//! Frame benchmarks: takes a scene at 512×512, times a whole `render` (depth, shading, shadow
//! passes, resolve) per method, and the stages alone on a 70k-triangle caster.
//!
//! `cargo bench --bench raster`:
//! - group `frame`: the built-in default scene with `hard` and `ssv`;
//! - group `mesh70k`: a procedural bumpy 70k-triangle "rock" (a displaced sphere: many
//!   silhouette edges, like a scanned mesh) on a plane, `hard` and `ssv`, plus `depth` alone;
//! - group `bunny`: the Stanford bunny (69,451 triangles) from ../shared/assets when present;
//! - group `stages`: the fixed per-frame stages alone (depth, shading, resolve) on
//!   `scenes/bunny.toml` (the `render --stats` benchmark scene; skipped without the assets).

use criterion::{Criterion, criterion_group, criterion_main};
use glam::{Mat4, Vec3};
use penumbra::scene::{Light, Material, Mesh, Scene, primitives};
use penumbra::{Method, RenderOptions, render};
use std::hint::black_box;
use std::time::Duration;

fn configure(g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>) {
    // Small machine (2 cores): few samples, short measurement.
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(5));
    g.warm_up_time(Duration::from_secs(1));
}

fn methods(g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>, scene: &Scene) {
    for (name, method) in [("hard", Method::Hard), ("ssv", Method::Ssv)] {
        let opts = RenderOptions { method, ..RenderOptions::default() };
        g.bench_function(name, |b| b.iter(|| render(black_box(scene), &opts).expect("render failed")));
    }
}

/// A unit sphere with 70k triangles, displaced by a deterministic bumpy function.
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
        Mat4::from_scale_rotation_translation(Vec3::splat(0.5), glam::Quat::IDENTITY, Vec3::new(0.0, 0.55, 0.0)),
        Material::default(),
    )
    .unwrap()
}

fn scene_with(caster: Mesh, eye: Vec3, target: Vec3, light: Light) -> Scene {
    let (gp, gn, gi) = primitives::plane(6.0, 6.0);
    let ground = Mesh::new("ground", gp, Some(gn), gi, Mat4::IDENTITY, Material { casts_shadow: false, ..Material::default() }).unwrap();
    let camera = penumbra::scene::Camera { eye, target, up: Vec3::Y, fov_y: 40.0, width: 512, height: 512, near: 0.01 };
    Scene { meshes: vec![ground, caster], camera, lights: vec![light], ambient: Vec3::splat(0.05), background: Vec3::ZERO }
}

fn frame(c: &mut Criterion) {
    let scene = penumbra::scene::file::default_scene();
    let mut g = c.benchmark_group("frame");
    configure(&mut g);
    methods(&mut g, &scene);
    g.finish();

    let rock = scene_with(
        rock(),
        Vec3::new(0.0, 1.6, 2.4),
        Vec3::new(0.0, 0.4, 0.0),
        Light::rect(Vec3::new(0.8, 2.5, 0.5), Vec3::X * 0.6, Vec3::Z * 0.6),
    );
    let mut g = c.benchmark_group("mesh70k");
    configure(&mut g);
    methods(&mut g, &rock);
    let view = penumbra::raster::View::new(&rock.camera);
    g.bench_function("depth", |b| b.iter(|| penumbra::raster::rasterize(black_box(&rock), &view, false)));
    g.finish();

    let bunny = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets/stanford-bunny/stanford-bunny.obj");
    if let Ok(meshes) = penumbra::scene::obj::load_obj(&bunny) {
        let m = &meshes[0];
        let mesh = Mesh::new(
            "bunny",
            m.positions.clone(),
            m.normals.clone(),
            m.indices.clone(),
            Mat4::from_scale(Vec3::splat(6.0)) * Mat4::from_translation(Vec3::new(0.0, -0.033, 0.0)),
            Material::default(),
        )
        .unwrap();
        let sc = scene_with(
            mesh,
            Vec3::new(0.0, 1.5, 2.7),
            Vec3::new(0.0, 0.5, 0.0),
            Light::rect(Vec3::new(0.6, 3.0, 0.9), Vec3::X * 0.7, Vec3::Z * 0.7),
        );
        let mut g = c.benchmark_group("bunny");
        configure(&mut g);
        methods(&mut g, &sc);
        g.finish();
    }
}

/// Depth pass, shading and resolve alone, as `render` runs them (2 rayon threads here).
fn stages(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/bunny.toml");
    let Ok(scene) = penumbra::scene::file::load_scene(&path) else { return };
    let view = penumbra::raster::View::new(&scene.camera);
    let (gbuf, _) = penumbra::raster::rasterize(&scene, &view, false);
    let emission: Vec<Vec3> = scene.lights.iter().map(|l| l.emission()).collect();
    let shading = penumbra::shading::shade(&scene, &view, &gbuf, &emission, false);
    let vbuffers: Vec<Vec<Vec3>> = scene.lights.iter().map(|_| vec![Vec3::splat(0.5); (view.width * view.height) as usize]).collect();
    let mut g = c.benchmark_group("stages");
    configure(&mut g);
    g.bench_function("depth", |b| b.iter(|| penumbra::raster::rasterize(black_box(&scene), &view, false)));
    g.bench_function("shading", |b| b.iter(|| penumbra::shading::shade(black_box(&scene), &view, &gbuf, &emission, false)));
    g.bench_function("resolve", |b| b.iter(|| penumbra::resolve::resolve(black_box(&shading), &vbuffers)));
    g.finish();
}

criterion_group!(benches, frame, stages);
criterion_main!(benches);
