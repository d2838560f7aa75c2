//! Coverage-texture precomputation benchmarks (paper §3.3): takes a light of half sizes
//! (0.5, 0.5) and, for "rgb", a 32×32 light texture with a smooth colour pattern (the size of the
//! paper's undersampled fire texture), times `CoverageTexture::build` — the paper reports under
//! 3 minutes for n = 32 on a Pentium 4.
//!
//! `cargo bench --bench coverage_texture` → group `coverage_texture`: `build n=16 gray`,
//! `build n=32 gray`, `build n=64 gray`, `build n=32 rgb`.

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use glam::Vec3;
use penumbra::coverage::texture::CoverageTexture;
use penumbra::scene::LightTexture;
use std::hint::black_box;
use std::time::Duration;

fn fire_like(w: u32, h: u32) -> LightTexture {
    let texels = (0..w * h)
        .map(|k| {
            let (x, y) = ((k % w) as f32 / w as f32, (k / w) as f32 / h as f32);
            let t = (1.0 - y) * (0.6 + 0.4 * (9.0 * x + 3.0 * y).sin());
            Vec3::new(t.max(0.0), (t * t).max(0.0), (t * t * t * 0.5).max(0.0))
        })
        .collect();
    LightTexture { width: w, height: h, texels }
}

fn build(c: &mut Criterion) {
    let mut group = c.benchmark_group("coverage_texture");
    // Small machine (2 cores): few samples, short measurement.
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    group.measurement_time(Duration::from_secs(5));
    group.warm_up_time(Duration::from_millis(500));
    for n in [16usize, 32, 64] {
        group.bench_function(format!("build n={n} gray"), |b| b.iter(|| CoverageTexture::build(black_box(n), 0.5, 0.5, None)));
    }
    let tex = fire_like(32, 32);
    group.bench_function("build n=32 rgb", |b| b.iter(|| CoverageTexture::build(black_box(32), 0.5, 0.5, Some(&tex))));
    group.finish();
}

criterion_group!(benches, build);
criterion_main!(benches);
