//! Frame benchmarks: takes the built-in default scene at 512×512, times a whole `render`
//! (depth, shading, shadow passes, resolve) with hard shadow volumes and with soft shadow volumes.
//!
//! `cargo bench --bench raster` → group `frame`: `hard`, `ssv`.

use criterion::{Criterion, criterion_group, criterion_main};
use penumbra::{Method, RenderOptions, render};
use std::hint::black_box;
use std::time::Duration;

fn frame(c: &mut Criterion) {
    let mut scene = penumbra::scene::file::default_scene();
    scene.camera.width = 512;
    scene.camera.height = 512;
    let mut group = c.benchmark_group("frame");
    // Small machine (2 cores): few samples, short measurement.
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(5));
    group.warm_up_time(Duration::from_secs(1));
    for (name, method) in [("hard", Method::Hard), ("ssv", Method::Ssv)] {
        let opts = RenderOptions { method, ..RenderOptions::default() };
        group.bench_function(name, |b| b.iter(|| render(black_box(&scene), &opts).expect("render failed")));
    }
    group.finish();
}

criterion_group!(benches, frame);
criterion_main!(benches);
