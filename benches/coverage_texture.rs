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

/// Per-evaluation cost of the coverage kernels pass 2 calls per (pixel, wedge): 4096 seeded
/// random receiver points and edges around a unit light, evaluated in one iteration.
fn kernels(c: &mut Criterion) {
    use penumbra::coverage::{disk_edge_coverage, rect_edge_coverage};
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    let cases: Vec<([f32; 3], [f32; 3], [f32; 3], f32)> = (0..4096)
        .map(|_| {
            let e0 = [rnd() * 2.0 - 1.0, rnd() * 2.0 - 1.0, 0.5 + rnd()];
            let e1 = [e0[0] + rnd() * 0.4 - 0.2, e0[1] + rnd() * 0.4 - 0.2, e0[2] + rnd() * 0.2];
            let p = [rnd() * 3.0 - 1.5, rnd() * 3.0 - 1.5, 2.0 + rnd()];
            let n = glam::Vec3::from(e0).cross(e1.into());
            (p, e0, e1, if n.dot(p.into()) >= 0.0 { 1.0 } else { -1.0 })
        })
        .collect();
    let mut group = c.benchmark_group("coverage_kernel");
    group.sample_size(20);
    group.throughput(criterion::Throughput::Elements(cases.len() as u64));
    group.bench_function("rect exact x4096", |b| {
        b.iter(|| cases.iter().map(|&(p, e0, e1, s)| rect_edge_coverage(0.5f32, 0.5, p, e0, e1, s)).sum::<f32>())
    });
    group.bench_function("disk exact x4096", |b| {
        b.iter(|| cases.iter().map(|&(p, e0, e1, s)| disk_edge_coverage(0.5f32, p, e0, e1, s)).sum::<f32>())
    });
    group.finish();
}

criterion_group!(benches, build, kernels);
criterion_main!(benches);
