//! `penumbra compare`: takes a scene, a reference method and a list of methods, produces a
//! quality/speed report in a directory — `report.json` (everything, machine-readable),
//! `report.md` (the tables users quote), `error_vs_time.png` (log-log V-buffer MAE against
//! median frame time) and per method `<name>_v.png` / `<name>_err.png` (V-buffer and signed
//! error heat map). Errors are measured on the first light's V-buffer (channel mean, over
//! receiver pixels, see [`crate::metrics`]) and on the final image's luminance. Times are frames
//! of one prepared scene ([`Renderer`]): the median and minimum of `--runs` frames per method; a
//! method's one-off precomputations (BVH build of `rt`, coverage texture build, the casters'
//! edge adjacency: the pipeline's `"setup"` and `"prepare"` timings) happen in its first frame
//! and are also reported on their own. Shadow-pass bandwidth (paper §5.2) is
//! the pipeline's `shadow_bandwidth_bytes`.

pub mod bench;
pub mod cache;
pub mod chart;
pub mod heatmap;
pub mod text;

use crate::error::{Error, Result};
use crate::metrics::{self, Metrics};
use crate::pipeline::{Frame, Method, RenderOptions, Renderer};
use crate::scene::Scene;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Arguments of `penumbra compare`.
#[derive(clap::Args, Debug, Clone)]
pub struct CompareArgs {
    #[command(flatten)]
    pub scene: crate::scene::open::SceneArgs,

    /// The ground truth every method is measured against: rt:N or accum:N (or any method).
    /// Taken from the reference cache when it holds this view (see --no-cache).
    #[arg(long, default_value = "rt:4096", value_parser = check_method)]
    pub reference: String,

    /// Comma-separated methods to measure: hard, ssv, ssv-tex:N:FILTER, ssv-dc:N, rt:N,
    /// accum:N, sm, pcf:K, pcss:B:F (as `render --method`, but not `auto`); append `+8bit` for the 8-bit
    /// V-buffer (ssv, ssv-tex).
    #[arg(long, default_value = "hard,sm,pcf:16,pcss,ssv,ssv-dc:64,ssv-dc:256,rt:16,rt:64,rt:256,accum:64,accum:256", value_parser = check_method_list)]
    pub methods: String,

    /// Shadow map side in texels (per cube face) for sm, pcf and pcss: 16 to 8192 (default 2048).
    #[arg(long, value_name = "N", value_parser = crate::shadowmap::parse_size)]
    pub shadow_map: Option<u32>,

    /// Constant depth bias of sm, pcf and pcss, in texels (default 1).
    #[arg(long, value_name = "TEXELS", value_parser = crate::shadowmap::parse_bias)]
    pub shadow_bias: Option<f32>,

    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Renders per method; the report gives the median and the minimum.
    #[arg(long, default_value_t = 3)]
    pub runs: u32,

    /// Anti-aliasing for the reference and every method alike: N×N samples per pixel.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=8))]
    pub aa: u32,

    /// Where the measured methods' depth and shadow passes run: cpu or gpu (feature `gpu`; see
    /// `render --backend`). The reference always runs on the CPU.
    #[arg(long, default_value = "cpu", value_parser = crate::pipeline::Backend::parse)]
    pub backend: crate::pipeline::Backend,

    /// Render the reference even when the cache has it (and do not store it).
    #[arg(long)]
    pub no_cache: bool,

    /// The reference cache folder (default: $XDG_CACHE_HOME/penumbra, else
    /// ~/.cache/penumbra). Entries are keyed by a hash of the geometry, camera, lights,
    /// reference method, resolution, AA and the rendering code.
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
}

/// The machine the timings come from.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    pub cpu: String,
    pub threads: usize,
    pub os: String,
    pub arch: String,
}

impl Machine {
    pub fn current() -> Machine {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name") || l.starts_with("Hardware") || l.starts_with("cpu model"))
                    .and_then(|l| l.split_once(':').map(|(_, v)| v.trim().to_string()))
            })
            .unwrap_or_else(|| "unknown CPU".to_string());
        Machine { cpu, threads: rayon::current_num_threads(), os: std::env::consts::OS.into(), arch: std::env::consts::ARCH.into() }
    }
    pub fn line(&self) -> String {
        format!("{} — {} rayon threads — {}/{}", self.cpu, self.threads, self.os, self.arch)
    }
}

/// Counters of the last run of a method.
#[derive(Clone, Debug, Default, Serialize)]
pub struct StatsSummary {
    pub triangles: usize,
    pub silhouette_edges: usize,
    pub wedges: usize,
    pub wedge_fallback_planes: usize,
    pub pixels_pass1: u64,
    pub pixels_pass2: u64,
    pub pixel_wedge_evaluations: u64,
    /// Depth + V-buffer bytes read and written by the shadow passes (paper §5.2).
    pub shadow_bandwidth_bytes: u64,
    /// Per-pass times (ms) of the last run, as the pipeline recorded them.
    pub pass_ms: Vec<(String, f64)>,
}

impl StatsSummary {
    pub fn of(frame: &Frame) -> StatsSummary {
        let s = &frame.stats;
        StatsSummary {
            triangles: s.triangles,
            silhouette_edges: s.silhouette_edges,
            wedges: s.wedges,
            wedge_fallback_planes: s.wedge_fallback_planes,
            pixels_pass1: s.pixels_pass1,
            pixels_pass2: s.pixels_pass2,
            pixel_wedge_evaluations: s.pixel_wedge_evaluations,
            shadow_bandwidth_bytes: s.shadow_bandwidth_bytes,
            pass_ms: s.times.iter().map(|(n, d)| (n.clone(), ms(*d))).collect(),
        }
    }
}

/// One measured method.
#[derive(Clone, Debug, Serialize)]
pub struct MethodResult {
    /// `Method::label()`, e.g. `rt:64`.
    pub name: String,
    /// `hard`, `ssv`, `rt` or `accum`.
    pub method: String,
    /// Samples per pixel (rt) or hard shadow images (accum).
    pub samples: Option<u32>,
    /// Median and minimum over the runs of the whole frame (`Renderer::render`; the first run
    /// includes the one-off setup).
    pub median_ms: f64,
    pub min_ms: f64,
    /// The one-off `"setup"` + `"prepare"` time (BVH build, coverage texture, adjacency) of the
    /// runs that had one (the first), if any.
    pub setup_ms: Option<f64>,
    pub times_ms: Vec<f64>,
    /// First light's V-buffer (channel mean) against the reference's.
    pub vbuffer: Metrics,
    /// Final image luminance against the reference image's.
    pub image: Metrics,
    pub stats: StatsSummary,
    pub v_png: String,
    pub err_png: String,
}

/// The whole report (`report.json`).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub machine: Machine,
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub runs: u32,
    pub reference: String,
    pub reference_ms: f64,
    pub reference_setup_ms: Option<f64>,
    /// The cache file the reference was read from (its times are those of the run that
    /// rendered it); None: rendered by this run.
    pub reference_cached: Option<String>,
    pub reference_v_png: String,
    /// Heat map scale: errors of ±this are full blue / red.
    pub error_scale: f32,
    pub methods: Vec<MethodResult>,
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Median (mean of the two middle values for an even count) of a non-empty slice.
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    }
}

/// `rt:64` → `rt_64` (safe in file names).
pub fn file_stem(label: &str) -> String {
    label.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '.' { c } else { '_' }).collect()
}

fn setup_time(frame: &Frame) -> Option<Duration> {
    let v: Vec<Duration> = frame.stats.times.iter().filter(|(n, _)| n == "setup" || n == "prepare").map(|(_, d)| *d).collect();
    (!v.is_empty()).then(|| v.iter().sum())
}

fn channel_mean(v: &[glam::Vec3]) -> Vec<f32> {
    v.iter().map(|c| (c.x + c.y + c.z) / 3.0).collect()
}

fn parse_method(s: &str) -> Result<Method> {
    Method::parse(s.trim()).map_err(Error::invalid)
}

fn load_scene(args: &CompareArgs) -> Result<Scene> {
    let scene = args.scene.open()?;
    if scene.lights.is_empty() {
        return Err(Error::invalid(format!("{} has no light: compare measures the first light's V-buffer", args.scene.name())));
    }
    Ok(scene)
}

/// `--methods` and `--reference` as clap checks them (a bad one is a usage error, status 2).
pub fn check_method_list(s: &str) -> std::result::Result<String, String> {
    let list: Vec<&str> = s.split(',').map(str::trim).filter(|m| !m.is_empty()).collect();
    if list.is_empty() {
        return Err("the list is empty: give e.g. hard,ssv,rt:64".into());
    }
    for m in list {
        crate::pipeline::MethodSpec::parse(m)?;
    }
    Ok(s.to_string())
}

/// `--reference`, checked by clap.
pub fn check_method(s: &str) -> std::result::Result<String, String> {
    Method::parse(s.trim()).map(|_| s.to_string())
}

/// The reference's per-pixel data and where it came from.
struct ReferenceRun {
    pixels: cache::Pixels,
    entry: cache::Entry,
    /// The cache file it was read from (None: rendered now).
    cached: Option<PathBuf>,
}

/// The reference: from the cache where it has this view, else rendered (and stored there).
fn reference_run(args: &CompareArgs, scene: &Scene, renderer: &Renderer, reference: &Method) -> Result<ReferenceRun> {
    let (w, h) = (scene.camera.width, scene.camera.height);
    let dir = cache::folder(args.cache_dir.as_deref(), &args.out);
    let key = cache::key(scene, &reference.label(), args.aa);
    if !args.no_cache
        && let Some((entry, pixels)) = cache::load(&dir, &key, w, h)
    {
        let file = dir.join(format!("{key}.exr"));
        eprintln!("compare: reference {} from the cache ({})", reference.label(), file.display());
        return Ok(ReferenceRun { pixels, entry, cached: Some(file) });
    }
    eprintln!("compare: reference {} ...", reference.label());
    let t = Instant::now();
    let opts = RenderOptions { method: reference.clone(), progress: true, ..RenderOptions::default() };
    let f = renderer.render_aa(&renderer.params(), &opts, args.aa)?;
    let reference_ms = ms(t.elapsed());
    eprintln!("compare: reference {} took {:.1} ms", reference.label(), reference_ms);
    let pixels = cache::Pixels { v: channel_mean(&f.vbuffers[0]), mask: f.receiver.clone(), lum: metrics::luminance(&f.color) };
    let entry =
        cache::Entry { reference: reference.label(), width: w, height: h, aa: args.aa, reference_ms, setup_ms: setup_time(&f).map(ms) };
    if !args.no_cache
        && let Err(e) = cache::store(&dir, &key, &entry, &pixels)
    {
        eprintln!("warning: the reference was not cached: {e}");
    }
    Ok(ReferenceRun { pixels, entry, cached: None })
}

/// `--runs` frames of one method, measured against the reference.
fn measure(
    args: &CompareArgs,
    renderer: &Renderer,
    m: &crate::pipeline::MethodSpec,
    r: &ReferenceRun,
    bar: &indicatif::ProgressBar,
) -> Result<(MethodResult, Vec<f32>)> {
    let params = renderer.params();
    let mut times = Vec::new();
    let mut setups = Vec::new();
    let mut last = None;
    for _ in 0..args.runs {
        let t = Instant::now();
        let f = renderer.render_aa(&params, &RenderOptions { backend: args.backend, ..m.options(false) }, args.aa)?;
        times.push(ms(t.elapsed()));
        bar.inc(1);
        if let Some(s) = setup_time(&f) {
            setups.push(ms(s));
        }
        last = Some(f);
    }
    let f = last.ok_or_else(|| Error::invalid("--runs must be at least 1"))?;
    let v = channel_mean(&f.vbuffers[0]);
    let vm = metrics::compare(&r.pixels.v, &v, &r.pixels.mask);
    let im = metrics::compare(&r.pixels.lum, &metrics::luminance(&f.color), &r.pixels.mask);
    let name = m.label();
    let result = MethodResult {
        method: name.split(':').next().unwrap_or("").to_string(),
        samples: m.method.samples(),
        median_ms: median(&times),
        min_ms: times.iter().copied().fold(f64::INFINITY, f64::min),
        setup_ms: (!setups.is_empty()).then(|| median(&setups)),
        times_ms: times,
        vbuffer: vm,
        image: im,
        stats: StatsSummary::of(&f),
        v_png: format!("{}_v.png", file_stem(&name)),
        err_png: format!("{}_err.png", file_stem(&name)),
        name,
    };
    Ok((result, v))
}

/// Runs `penumbra compare`.
pub fn run_compare(args: &CompareArgs) -> Result<()> {
    if args.runs == 0 {
        return Err(Error::invalid("--runs must be at least 1"));
    }
    let reference = parse_method(&args.reference)?;
    let methods: Vec<crate::pipeline::MethodSpec> = args
        .methods
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| {
            crate::pipeline::MethodSpec::parse(s)
                .map(|m| crate::pipeline::MethodSpec { method: m.method.with_map_options(args.shadow_map, args.shadow_bias), ..m })
                .map_err(Error::invalid)
        })
        .collect::<Result<_>>()?;
    if methods.is_empty() {
        return Err(Error::invalid("--methods is empty: give e.g. hard,ssv,rt:64"));
    }
    let scene = load_scene(args)?;
    std::fs::create_dir_all(&args.out).map_err(|e| Error::io(&args.out, e))?;
    let machine = Machine::current();
    eprintln!("compare: {} at {}x{} on {}", args.scene.name(), scene.camera.width, scene.camera.height, machine.line());
    // One prepared scene for the reference and every method: each run below is a frame of it,
    // and a method's one-off precomputations (BVH, coverage texture) show as its setup time.
    let renderer = Renderer::new(&scene)?;
    let r = reference_run(args, &scene, &renderer, &reference)?;

    let mut results = Vec::new();
    let mut vs = Vec::new();
    // One bar over every run of every method, with the time left (on a terminal only; the
    // per-method lines print above it either way).
    let bar = crate::output::progress_bar(true, (methods.len() * args.runs as usize) as u64, "compare");
    for (i, m) in methods.iter().enumerate() {
        bar.set_message(m.label());
        let (res, v) = measure(args, &renderer, m, &r, &bar)?;
        bar.suspend(|| {
            eprintln!(
                "compare [{}/{}] {}: median {:.1} ms (min {:.1}{}), V MAE {}, penumbra MAE {}, max {}",
                i + 1,
                methods.len(),
                res.name,
                res.median_ms,
                res.min_ms,
                res.setup_ms.map_or(String::new(), |s| format!(", setup {s:.1}")),
                fmt_err(res.vbuffer.mae),
                fmt_err(res.vbuffer.penumbra_mae),
                fmt_err(res.vbuffer.max_abs)
            )
        });
        results.push(res);
        vs.push(v);
    }
    bar.finish_and_clear();
    let report = Report {
        machine,
        scene: args.scene.name(),
        width: scene.camera.width,
        height: scene.camera.height,
        runs: args.runs,
        reference: reference.label(),
        reference_ms: r.entry.reference_ms,
        reference_setup_ms: r.entry.setup_ms,
        reference_cached: r.cached.as_ref().map(|p| p.display().to_string()),
        reference_v_png: format!("reference_{}_v.png", file_stem(&reference.label())),
        error_scale: heatmap::ERROR_SCALE,
        methods: results,
    };
    write_all(&args.out, &report, &r.pixels.v, &r.pixels.mask, &vs)?;
    eprintln!("compare: wrote {}", args.out.join("report.md").display());
    Ok(())
}

/// Writes every output file of `report` into `dir`: `vs[i]` is the V-buffer (channel mean) of
/// `report.methods[i]`, `ref_v` the reference's, `mask` the receiver pixels.
pub fn write_all(dir: &Path, report: &Report, ref_v: &[f32], mask: &[bool], vs: &[Vec<f32>]) -> Result<()> {
    let (w, h) = (report.width, report.height);
    heatmap::write_visibility_png(&dir.join(&report.reference_v_png), w, h, ref_v)?;
    for (r, v) in report.methods.iter().zip(vs) {
        heatmap::write_visibility_png(&dir.join(&r.v_png), w, h, v)?;
        heatmap::write_error_png(&dir.join(&r.err_png), w, h, ref_v, v, mask)?;
    }
    let points: Vec<chart::ChartPoint> =
        report.methods.iter().map(|r| chart::ChartPoint { label: r.name.clone(), x: r.median_ms.max(1e-3), y: r.vbuffer.mae }).collect();
    let title = format!("V-buffer MAE vs. time, {w}×{h}, reference {}", report.reference);
    chart::write(&dir.join("error_vs_time.png"), &points, &title, "median time per frame (ms)", "V-buffer MAE")?;
    let json = serde_json::to_string_pretty(report).map_err(|e| Error::invalid(format!("cannot serialize the report: {e}")))?;
    let jp = dir.join("report.json");
    std::fs::write(&jp, json + "\n").map_err(|e| Error::io(&jp, e))?;
    let mp = dir.join("report.md");
    std::fs::write(&mp, markdown(report)).map_err(|e| Error::io(&mp, e))?;
    Ok(())
}

/// Error value for tables: 4 decimals from 0.001 up, else 3 significant digits in E notation.
pub fn fmt_err(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if !v.is_finite() {
        format!("{v}")
    } else if v >= 1e-3 {
        format!("{v:.4}")
    } else {
        format!("{v:.2e}")
    }
}

fn fmt_ms(v: f64) -> String {
    if v >= 100.0 {
        format!("{v:.0}")
    } else if v >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// The text of `report.md`.
pub fn markdown(r: &Report) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "# penumbra compare\n");
    let _ = writeln!(s, "- Scene: {} at {}×{}", r.scene, r.width, r.height);
    let _ = writeln!(
        s,
        "- Reference: `{}` ({} ms{}){}",
        r.reference,
        fmt_ms(r.reference_ms),
        r.reference_setup_ms.map_or(String::new(), |x| format!(", of which setup {}", fmt_ms(x))),
        r.reference_cached
            .as_ref()
            .map_or(String::new(), |p| format!(", cached: taken from {p} (the time is that of the run that rendered it)"))
    );
    let _ = writeln!(s, "- Machine: {}", r.machine.line());
    let _ = writeln!(
        s,
        "- Timing: median and minimum of {} frames per method of one prepared scene (whole frame; a method's one-off setup — BVH, coverage texture, adjacency — falls in its first frame and is also shown on its own).",
        r.runs
    );
    let receivers = r.methods.first().map_or(0, |m| m.vbuffer.receiver_pixels);
    let pen = r.methods.first().map_or(0, |m| m.vbuffer.penumbra_pixels);
    let _ = writeln!(
        s,
        "- Errors: first light's V-buffer (visible fraction of the light, channel mean), method − reference, over the {receivers} receiver pixels; \
         penumbra = the {pen} pixels where the reference is strictly between 0 and 1; outliers = |err| > {}.\n",
        metrics::OUTLIER_THRESHOLD
    );
    let _ = writeln!(s, "## V-buffer error and time\n");
    let _ = writeln!(s, "| method | median ms | min ms | setup ms | MAE | penumbra MAE | RMSE | max | p99 | outliers | shadow MB |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for m in &r.methods {
        let v = &m.vbuffer;
        let out_pct = if v.receiver_pixels > 0 { 100.0 * v.outliers as f64 / v.receiver_pixels as f64 } else { 0.0 };
        let mb = m.stats.shadow_bandwidth_bytes as f64 / 1e6;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} ({:.2}%) | {} |",
            m.name,
            fmt_ms(m.median_ms),
            fmt_ms(m.min_ms),
            m.setup_ms.map_or("–".to_string(), fmt_ms),
            fmt_err(v.mae),
            fmt_err(v.penumbra_mae),
            fmt_err(v.rmse),
            fmt_err(v.max_abs),
            fmt_err(v.p99_abs),
            v.outliers,
            out_pct,
            if m.stats.shadow_bandwidth_bytes > 0 { format!("{mb:.1}") } else { "–".into() }
        );
    }
    let _ = writeln!(s, "\nshadow MB: depth and V-buffer bytes read and written by the shadow passes (paper §5.2; – where not counted).\n");
    let _ = writeln!(s, "## Image error (luminance of the final linear image)\n");
    let _ = writeln!(s, "| method | MAE | RMSE | max | PSNR dB |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|");
    for m in &r.methods {
        let i = &m.image;
        let psnr = if i.psnr_db.is_finite() { format!("{:.1}", i.psnr_db) } else { "∞".into() };
        let _ = writeln!(s, "| {} | {} | {} | {} | {} |", m.name, fmt_err(i.mae), fmt_err(i.rmse), fmt_err(i.max_abs), psnr);
    }
    let _ = writeln!(s, "\n## Images\n");
    let _ = writeln!(s, "![V-buffer MAE against median time, log-log](error_vs_time.png)\n");
    let _ = writeln!(
        s,
        "- `*_v.png`: V-buffer as linear grey (byte = 255·V: black = fully shadowed, white = lit; no gamma). Reference: `{}`.",
        r.reference_v_png
    );
    let _ = writeln!(
        s,
        "- `*_err.png`: signed V-buffer error, method − reference: blue = −{0} (too dark), white = 0, red = +{0} (too bright), clamped beyond; \
         grey = no surface. The strip at the bottom is the colour bar, −{0} at the left to +{0} at the right.\n",
        r.error_scale
    );
    let _ = writeln!(s, "| method | V-buffer | error |");
    let _ = writeln!(s, "|---|---|---|");
    for m in &r.methods {
        let _ = writeln!(s, "| {} | ![]({}) | ![]({}) |", m.name, m.v_png, m.err_png);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians_and_names() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(file_stem("accum:256"), "accum_256");
        assert_eq!(fmt_err(0.01234), "0.0123");
        assert_eq!(fmt_err(0.000123), "1.23e-4");
    }

    #[test]
    fn writes_every_file() {
        let dir = std::env::temp_dir().join(format!("penumbra-report-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (w, h) = (64u32, 48u32);
        let n = (w * h) as usize;
        let ref_v: Vec<f32> = (0..n).map(|i| (i % w as usize) as f32 / w as f32).collect();
        let mask: Vec<bool> = (0..n).map(|i| i < n - 64).collect();
        let test_v: Vec<f32> = ref_v.iter().map(|v| (v + 0.05).min(1.0)).collect();
        let vm = metrics::compare(&ref_v, &test_v, &mask);
        let mk = |name: &str, t: f64| MethodResult {
            name: name.into(),
            method: name.split(':').next().unwrap().into(),
            samples: None,
            median_ms: t,
            min_ms: t,
            setup_ms: None,
            times_ms: vec![t],
            vbuffer: vm,
            image: vm,
            stats: StatsSummary::default(),
            v_png: format!("{}_v.png", file_stem(name)),
            err_png: format!("{}_err.png", file_stem(name)),
        };
        let report = Report {
            machine: Machine::current(),
            scene: "test".into(),
            width: w,
            height: h,
            runs: 1,
            reference: "rt:4096".into(),
            reference_ms: 1000.0,
            reference_setup_ms: Some(1.0),
            reference_cached: None,
            reference_v_png: "reference_rt_4096_v.png".into(),
            error_scale: heatmap::ERROR_SCALE,
            methods: vec![mk("ssv", 20.0), mk("rt:16", 90.0)],
        };
        write_all(&dir, &report, &ref_v, &mask, &[test_v.clone(), test_v]).unwrap();
        for f in ["report.json", "report.md", "error_vs_time.png", "ssv_v.png", "ssv_err.png", "rt_16_err.png", "reference_rt_4096_v.png"] {
            assert!(dir.join(f).is_file(), "{f} missing");
        }
        let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
        assert!(md.contains("| rt:16 |") && md.contains("Machine:"), "{md}");
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
        assert_eq!(json["methods"][1]["name"], "rt:16");
        assert!((json["methods"][0]["vbuffer"]["mae"].as_f64().unwrap() - vm.mae).abs() < 1e-12);
        let err = image::open(dir.join("ssv_err.png")).unwrap();
        assert_eq!(err.height(), h + heatmap::bar_height(w));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
