//! GPU backend benchmarks (feature `gpu`): takes the benchmark scenes of
//! [`penumbra::scene::bench`] at 512×512 (`default`, `sphere_grid`, and `bunny` when
//! `../shared/assets` is present), produces criterion timings of each GPU pass and of whole
//! frames on the GPU backend.
//!
//! `cargo bench --features gpu --bench gpu`, group `gpu`:
//! - `<scene>/depth`, `<scene>/pass1`, `<scene>/pass2`: GPU time of the pass from timestamp
//!   queries (where the adapter has none: wall clock). On lavapipe the compute passes'
//!   timestamps do not measure their execution (they read ~0.01 ms for seconds of work), so
//!   there the wall clock entries are the ones to read;
//! - `<scene>/depth-wall`: the GPU depth pass from upload to the re-tiled G-buffer;
//! - `<scene>/pass1-wall`, `<scene>/pass1+pass2-wall`: submission to read-back of pass 1
//!   alone (`hard`) and of both passes (`ssv`), wall clock;
//! - `<scene>/silhouettes`, `<scene>/setup+upload`: what stays on the CPU per light
//!   (silhouettes; quad and wedge setup, binning, receiver points, upload);
//! - `<scene>/frame-ssv`: a whole `ssv` frame on the GPU backend (light moved between frames),
//!   wall clock (depth read-back, CPU shading, shadow passes, resolve).
//!
//! Without an adapter it prints why and measures nothing.

use criterion::{Criterion, criterion_group, criterion_main};
use penumbra::gpu::{GpuShadows, PassTimes};
use penumbra::pipeline::Backend;
use penumbra::raster::View;
use penumbra::scene::bench;
use penumbra::visibility::{FrameContext, Stats};
use penumbra::volumes::{CoverageMode, VolumeMethod};
use penumbra::{Method, RenderOptions, Renderer};
use std::time::{Duration, Instant};

fn gpu(c: &mut Criterion) {
    let g = match penumbra::gpu::context() {
        Ok(g) => g,
        Err(e) => {
            eprintln!("gpu bench: nothing to measure: {e}");
            return;
        }
    };
    eprintln!("gpu bench on {} (timestamp queries: {})", g.name(), g.timestamps);
    let scenes = bench::all().expect("benchmark scenes load");
    let mut group = c.benchmark_group("gpu");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(4));
    group.warm_up_time(Duration::from_secs(1));
    for (name, scene) in scenes.iter().filter(|(n, _)| ["default", "sphere_grid", "bunny"].contains(n)) {
        let view = View::new(&scene.camera);
        group.bench_function(format!("{name}/depth"), |b| {
            b.iter_custom(|n| {
                let mut total = Duration::ZERO;
                for _ in 0..n {
                    let t = Instant::now();
                    let (_, _, d) = penumbra::gpu::rasterize_timed(scene, &view).expect("GPU depth");
                    total += d.unwrap_or_else(|| t.elapsed());
                }
                total
            })
        });
        group.bench_function(format!("{name}/depth-wall"), |b| b.iter(|| penumbra::gpu::rasterize(scene, &view).expect("GPU depth")));
        // CPU depth, so only the GPU shadow passes are timed.
        FrameContext::with_cpu(scene, |ctx| {
            let hard = GpuShadows::new(VolumeMethod::hard());
            let ssv = GpuShadows::new(VolumeMethod::soft(CoverageMode::Exact, 32, Default::default()));
            let run = |m: &GpuShadows| -> PassTimes { m.run(ctx, 0, &mut Stats::default()).expect("GPU passes").1 };
            let pick = |n: u64, m: &GpuShadows, f: &dyn Fn(&PassTimes) -> Duration| -> Duration { (0..n).map(|_| f(&run(m))).sum() };
            group.bench_function(format!("{name}/pass1"), |b| b.iter_custom(|n| pick(n, &hard, &|t| t.pass1.unwrap_or(t.gpu_wall))));
            group.bench_function(format!("{name}/pass2"), |b| b.iter_custom(|n| pick(n, &ssv, &|t| t.pass2.unwrap_or(t.gpu_wall))));
            group.bench_function(format!("{name}/pass1-wall"), |b| b.iter_custom(|n| pick(n, &hard, &|t| t.gpu_wall)));
            group.bench_function(format!("{name}/pass1+pass2-wall"), |b| b.iter_custom(|n| pick(n, &ssv, &|t| t.gpu_wall)));
            group.bench_function(format!("{name}/silhouettes"), |b| b.iter_custom(|n| pick(n, &ssv, &|t| t.silhouettes)));
            group.bench_function(format!("{name}/setup+upload"), |b| b.iter_custom(|n| pick(n, &ssv, &|t| t.setup)));
        });
        let r = Renderer::new(scene).expect("valid scene");
        let opts = RenderOptions { method: Method::Ssv, backend: Backend::Gpu, ..RenderOptions::default() };
        r.render(&r.params(), &opts).expect("GPU frame");
        let mut i = 0u64;
        group.bench_function(format!("{name}/frame-ssv"), |b| {
            b.iter(|| {
                i += 1;
                r.render(std::hint::black_box(&bench::jittered(scene, i)), &opts).expect("GPU frame")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, gpu);
criterion_main!(benches);
