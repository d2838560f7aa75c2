//! Frame and stage benchmarks of prepared scenes (`Renderer`): takes the benchmark scenes of
//! [`penumbra::scene::bench`] at 512×512, times frames with the light moved between frames
//! (geometry prepared once, everything light- or camera-dependent recomputed), and each stage
//! on its own.
//!
//! `cargo bench --bench raster`:
//! - group `frame`: `<scene>/<method>` for scenes `default`, `sphere_grid`, `mesh70k` and `bunny`
//!   (the Stanford bunny, when `../shared/assets` is present) and methods `hard`, `ssv`,
//!   `ssv-scalar` (the scalar gold kernel in pass 2), `rt:16`;
//! - group `stages`: `<scene>/depth`, `shading`, `resolve`, `silhouettes`, `pass1`, `pass2`
//!   (exact, packet kernel) on the same scenes.
//!
//! The resolution, light size, edge count and thread sweeps (time against work) are
//! `cargo run --release --bin bench-sweep -- OUT_DIR`.

use criterion::{Criterion, criterion_group, criterion_main};
use penumbra::pass2::{self, Emitter, Kernel, LightFrame};
use penumbra::raster::tiles::TiledBuffer;
use penumbra::scene::{LightShape, bench};
use penumbra::{Method, RenderOptions, Renderer};
use std::hint::black_box;
use std::time::Duration;

fn configure(g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>) {
    // Small machine (2 cores): few samples, short measurement.
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(4));
    g.warm_up_time(Duration::from_secs(1));
}

fn frame(c: &mut Criterion) {
    let scenes = bench::all().expect("benchmark scenes load");
    let mut g = c.benchmark_group("frame");
    configure(&mut g);
    for (name, scene) in &scenes {
        let r = Renderer::new(scene).expect("valid scene");
        let methods = [
            ("hard", Method::Hard, Kernel::Packet),
            ("ssv", Method::Ssv, Kernel::Packet),
            ("ssv-scalar", Method::Ssv, Kernel::Scalar),
            ("rt:16", Method::Rt { samples: 16 }, Kernel::Packet),
        ];
        for (label, method, kernel) in methods {
            let opts = RenderOptions { method, kernel, ..RenderOptions::default() };
            // Prepare (adjacency, BVH) outside the measurement.
            r.render(&r.params(), &opts).expect("render");
            let mut i = 0u64;
            g.bench_function(format!("{name}/{label}"), |b| {
                b.iter(|| {
                    i += 1;
                    r.render(black_box(&bench::jittered(scene, i)), &opts).expect("render")
                })
            });
        }
    }
    g.finish();
}

fn stages(c: &mut Criterion) {
    use penumbra::{pass1, raster, shading, silhouette};
    let scenes = bench::all().expect("benchmark scenes load");
    let mut g = c.benchmark_group("stages");
    configure(&mut g);
    for (name, scene) in &scenes {
        let view = raster::View::new(&scene.camera);
        let (gbuf, _) = raster::rasterize(scene, &view, false);
        let tb = gbuf.tile_bounds(&view);
        let adj = silhouette::adjacency_for(scene);
        let light = &scene.lights[0];
        let emission = vec![light.emission(); scene.lights.len()];
        g.bench_function(format!("{name}/depth"), |b| b.iter(|| raster::rasterize(black_box(scene), &view, false)));
        g.bench_function(format!("{name}/shading"), |b| b.iter(|| shading::shade(black_box(scene), &view, &gbuf, &emission, false)));
        let shade = shading::shade(scene, &view, &gbuf, &emission, false);
        let vbuffers: Vec<Vec<glam::Vec3>> =
            scene.lights.iter().map(|_| vec![glam::Vec3::splat(0.5); (view.width * view.height) as usize]).collect();
        g.bench_function(format!("{name}/resolve"), |b| b.iter(|| penumbra::resolve::resolve(black_box(&shade), &vbuffers)));
        g.bench_function(format!("{name}/silhouettes"), |b| b.iter(|| silhouette::find(black_box(scene), &adj, light.center, view.eye)));
        let sil = silhouette::find(scene, &adj, light.center, view.eye);
        let quads: Vec<pass1::ShadowQuad> = sil.edges.iter().map(|e| pass1::ShadowQuad::new(e, light.center)).collect();
        g.bench_function(format!("{name}/pass1"), |b| {
            b.iter(|| {
                let mut v = TiledBuffer::new(view.width, view.height, 1.0f32);
                pass1::render(black_box(&quads), &view, &gbuf, &tb, &mut v, false)
            })
        });
        let LightShape::Rect { u, v } = light.shape else { continue };
        let emitter = Emitter::Rect(LightFrame::rect(light.center, u, v));
        let wedges = pass2::build_wedges(&quads, &emitter);
        let cov = pass2::Exact(emitter, Kernel::Packet);
        g.bench_function(format!("{name}/pass2"), |b| {
            b.iter(|| {
                let mut vb = TiledBuffer::new(view.width, view.height, 1.0f32);
                pass2::render(black_box(&wedges), &cov, &view, &gbuf, &tb, &mut vb, |v, w, c| *v += w * c, false)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, frame, stages);
criterion_main!(benches);
