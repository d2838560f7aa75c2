//! `penumbra bench`: takes the benchmark scenes ([`crate::scene::bench`]), produces a table and
//! a plot of where the time goes — per scene and method the median frame time of a prepared
//! scene and its per-pass times, and the sweeps over resolution, light size, silhouette edge
//! count and threads, each with the work of pass 2 (pixels tested against wedges, coverage
//! evaluations), so a reader sees the paper's claim: pass 2 costs time linear in the pixels
//! inside wedges × the wedges over them. Writes `bench.md`, `bench.json` and
//! `time_vs_work.png` (pass 2 time against coverage evaluations, log–log).

use super::{Machine, chart, median};
use crate::error::{Error, Result};
use crate::pipeline::{Method, RenderOptions, Renderer};
use crate::scene::{Scene, bench};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `penumbra bench`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Output directory (created): bench.md, bench.json, time_vs_work.png.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Frames per measurement (the median is reported).
    #[arg(long, default_value_t = 7, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub frames: u32,
    /// Fewer and smaller sweep points (a quick look, or a test).
    #[arg(long)]
    pub quick: bool,
    /// Only these benchmark scenes (comma-separated: default, sphere_grid, mesh70k, bunny).
    #[arg(long, value_name = "NAMES", value_delimiter = ',')]
    pub scenes: Vec<String>,
    /// Only these methods for the scene rows (default: hard,sm,pcss,ssv,rt:16).
    #[arg(long, value_name = "METHODS", value_delimiter = ',', default_value = "hard,sm,pcss,ssv,rt:16")]
    pub methods: Vec<String>,
    /// Leave out the sweeps (scene rows only).
    #[arg(long)]
    pub no_sweeps: bool,
}

/// One measured configuration.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    /// `scene`, `resolution`, `light size`, `edges` or `threads`.
    pub sweep: String,
    pub scene: String,
    pub method: String,
    /// The swept value (pixels per side, light side, sphere segments, threads).
    pub param: String,
    pub width: u32,
    pub threads: usize,
    pub frame_ms: f64,
    /// Median per-pass times (ms), in pipeline order.
    pub pass_ms: Vec<(String, f64)>,
    pub silhouette_edges: usize,
    pub pixels_pass2: u64,
    pub evaluations: u64,
}

#[derive(Serialize)]
struct BenchReport {
    machine: Machine,
    frames: u32,
    rows: Vec<BenchRow>,
}

/// Median frame time and per-pass times of `frames` frames of `scene` (prepared once, the light
/// moved slightly between frames).
fn measure(
    sweep: &str,
    name: &str,
    param: String,
    scene: &Scene,
    method: &Method,
    frames: u32,
    threads: Option<usize>,
) -> Result<BenchRow> {
    let run = || -> Result<BenchRow> {
        let r = Renderer::new(scene)?;
        let opts = RenderOptions { method: method.clone(), ..RenderOptions::default() };
        let first = r.render(&r.params(), &opts)?; // prepare: adjacency, BVH
        let mut times = Vec::new();
        let mut passes: Vec<(String, Vec<f64>)> = Vec::new();
        for i in 0..frames {
            let t = Instant::now();
            let f = r.render(&bench::jittered(scene, i as u64 + 1), &opts)?;
            times.push(t.elapsed().as_secs_f64() * 1e3);
            for (n, d) in &f.stats.times {
                match passes.iter_mut().find(|p| &p.0 == n) {
                    Some(p) => p.1.push(d.as_secs_f64() * 1e3),
                    None => passes.push((n.clone(), vec![d.as_secs_f64() * 1e3])),
                }
            }
        }
        let s = &first.stats;
        Ok(BenchRow {
            sweep: sweep.into(),
            scene: name.into(),
            method: method.label(),
            param,
            width: scene.camera.width,
            threads: rayon::current_num_threads(),
            frame_ms: median(&times),
            pass_ms: passes.into_iter().map(|(n, v)| (n, median(&v))).collect(),
            silhouette_edges: s.silhouette_edges,
            pixels_pass2: s.pixels_pass2,
            evaluations: s.pixel_wedge_evaluations,
        })
    };
    match threads {
        None => run(),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| Error::invalid(format!("cannot start a pool of {n} threads: {e}")))?
            .install(run),
    }
}

/// Runs `penumbra bench`.
pub fn run_bench(args: &BenchArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out).map_err(|e| Error::io(&args.out, e))?;
    let machine = Machine::current();
    eprintln!("bench: {} frames per point on {}", args.frames, machine.line());
    let mut rows = Vec::new();
    let mut push = |r: BenchRow| {
        eprintln!(
            "bench: {:<10} {:<12} {:<8} {:>8}  {:>8.2} ms  pass2 {:>7.2} ms  {:>10} evaluations",
            r.sweep,
            r.scene,
            r.method,
            r.param,
            r.frame_ms,
            r.pass_ms.iter().find(|p| p.0 == "pass2").map_or(0.0, |p| p.1),
            r.evaluations
        );
        rows.push(r);
    };
    let frames = args.frames;
    let methods: Vec<Method> = args.methods.iter().map(|m| Method::parse(m.trim()).map_err(Error::invalid)).collect::<Result<_>>()?;
    let mut scenes = bench::all()?;
    if !args.scenes.is_empty() {
        for n in &args.scenes {
            bench::named(n)?; // unknown names are errors
        }
        scenes.retain(|s| args.scenes.iter().any(|n| n == s.0));
    }
    for (name, scene) in &scenes {
        for m in &methods {
            push(measure("scene", name, scene.camera.width.to_string(), scene, m, frames, None)?);
        }
    }
    if args.no_sweeps {
        return write(args, BenchReport { machine, frames, rows });
    }
    // The sweeps run on the bunny where present, else on the 70k rock.
    let all = bench::all()?;
    let (big_name, big) =
        all.iter().find(|s| s.0 == "bunny").or_else(|| all.iter().find(|s| s.0 == "mesh70k")).expect("mesh70k is built in");
    let sides: &[u32] = if args.quick { &[128, 256] } else { &[256, 512, 1024, 2048] };
    for &side in sides {
        let mut s = big.clone();
        s.camera.width = side;
        s.camera.height = side;
        push(measure("resolution", big_name, side.to_string(), &s, &Method::Ssv, frames, None)?);
    }
    let sizes: &[f32] = if args.quick { &[0.2, 0.8] } else { &[0.1, 0.25, 0.5, 1.0, 2.0] };
    for &size in sizes {
        push(measure("light size", "sphere64", format!("{size}"), &bench::sphere_scene(64, size), &Method::Ssv, frames, None)?);
    }
    let segs: &[u32] = if args.quick { &[16, 64] } else { &[16, 32, 64, 128, 256, 512, 1024] };
    for &seg in segs {
        push(measure("edges", "sphere", seg.to_string(), &bench::sphere_scene(seg, 0.6), &Method::Ssv, frames, None)?);
    }
    for t in [1, 2] {
        push(measure("threads", big_name, t.to_string(), big, &Method::Ssv, frames, Some(t))?);
    }
    write(args, BenchReport { machine, frames, rows })
}

fn write(args: &BenchArgs, report: BenchReport) -> Result<()> {
    let json = serde_json::to_string_pretty(&report).map_err(|e| Error::invalid(format!("bench.json: {e}")))?;
    let p = args.out.join("bench.json");
    std::fs::write(&p, json).map_err(|e| Error::io(&p, e))?;
    let p = args.out.join("bench.md");
    std::fs::write(&p, markdown(&report)).map_err(|e| Error::io(&p, e))?;
    let points: Vec<chart::ChartPoint> = report
        .rows
        .iter()
        .filter(|r| r.method.starts_with("ssv") && r.evaluations > 0)
        .map(|r| chart::ChartPoint {
            label: if r.sweep == "scene" { r.scene.clone() } else { format!("{}:{}", short(&r.sweep), r.param) },
            x: r.evaluations as f64,
            y: r.pass_ms.iter().find(|p| p.0 == "pass2").map_or(0.0, |p| p.1).max(1e-3),
        })
        .collect();
    chart::write(
        &args.out.join("time_vs_work.png"),
        &points,
        "Pass 2 time vs. work (ssv, all sweeps)",
        "coverage evaluations",
        "pass 2 (ms)",
    )?;
    eprintln!("bench: wrote {}", args.out.join("bench.md").display());
    Ok(())
}

fn short(sweep: &str) -> &'static str {
    match sweep {
        "resolution" => "res",
        "light size" => "light",
        "edges" => "seg",
        "threads" => "thr",
        _ => "scene",
    }
}

fn markdown(r: &BenchReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "# penumbra bench\n");
    let _ = writeln!(s, "- Machine: {}", r.machine.line());
    let _ = writeln!(
        s,
        "- Median of {} frames of a prepared scene per row (the light moves slightly between frames; geometry precomputations excluded).\n",
        r.frames
    );
    let _ = writeln!(
        s,
        "| sweep | scene | method | value | threads | frame ms | depth | shading | silhouettes | pass1 | pass2 | other | edges | pass-2 pixels | evaluations | ns per evaluation (pass 2, all threads) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for row in &r.rows {
        let get = |n: &str| row.pass_ms.iter().filter(|p| p.0 == n).map(|p| p.1).fold(0.0, |a, b| a + b);
        let cell = |n: &str| if row.pass_ms.iter().any(|p| p.0 == n) { format!("{:.2}", get(n)) } else { "–".into() };
        let named = ["depth", "shading", "silhouettes", "pass1", "pass2"];
        let other: f64 = row.pass_ms.iter().filter(|p| !named.contains(&p.0.as_str())).map(|p| p.1).fold(0.0, |a, b| a + b);
        let ns = if row.evaluations > 0 {
            format!("{:.1}", get("pass2") * 1e6 * row.threads as f64 / row.evaluations as f64)
        } else {
            "–".into()
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.2} | {} | {} | {} | {} | {} | {:.2} | {} | {} | {} | {} |",
            row.sweep,
            row.scene,
            row.method,
            row.param,
            row.threads,
            row.frame_ms,
            cell("depth"),
            cell("shading"),
            cell("silhouettes"),
            cell("pass1"),
            cell("pass2"),
            other,
            row.silhouette_edges,
            row.pixels_pass2,
            row.evaluations,
            ns
        );
    }
    let _ = writeln!(
        s,
        "\n`time_vs_work.png`: pass 2 time against coverage evaluations for every ssv row (log–log): points on one line of slope 1 are the paper's linear cost."
    );
    s
}
