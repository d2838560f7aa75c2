//! The `penumbra` command line: takes a scene file (or the built-in default scene) and options,
//! produces PNG/EXR images, an optional V-buffer EXR, and optional statistics.

use clap::{Args, Parser, Subcommand};
use penumbra::{Error, Frame, Method, RenderOptions, Result, Stats};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

const MAIN_EXAMPLES: &str = "\
Examples:
  penumbra render                              built-in default scene -> penumbra.png
  penumbra render scenes/fig6_simple.toml -o fig6.png
                                               render a scene file
  penumbra render --method rt:1024 -o ref.png  ray-traced ground truth, 1024 rays per pixel
  penumbra render model.obj -o model.png       your own mesh (.obj, .gltf, .glb), staged and framed
  penumbra compare --out report                methods vs. the ray-traced reference
  penumbra render --help                       all render options";

const RENDER_EXAMPLES: &str = "\
Examples:
  penumbra render
      The built-in default scene, to penumbra.png, with --method auto (ssv-dc:64 on the CPU).
  penumbra render --method ssv
      The paper's soft shadow volumes, the fastest soft method.
  penumbra render scenes/fig6_simple.toml -o out.png --exr out.exr --width 1280 --height 720
      A scene file at 1280x720, as an sRGB PNG and a linear float32 EXR.
  penumbra render --method hard --stats
      Hard shadows from the light centres, then a table of counts and per-pass times.
  penumbra render --method accum:256 --vbuffer v.exr
      Average of 256 hard shadow images; the first light's V-buffer to v.exr.
  penumbra render --threads 1 -o gold.png
      The sequential gold path (same pixels as any thread count).
  penumbra render scenes/fire_light.toml --frames 0..24 -o fire_%02d.png
      An animation of a video-textured light, one PNG per frame.
  penumbra render --method ssv-tex:64:bilinear --plan
      Soft shadows through a 64^4 coverage texture, after printing the plan.
  penumbra render model.obj -o model.png
      Your own mesh (.obj, .gltf or .glb) on a ground plane under a rect light above it, the
      camera framing it from the front and above.
  penumbra render model.obj --drop base --orbit 30 --light-size 0.5 -o model.png
      Without its part named base (glTF nodes or meshes, OBJ objects: names or indices), seen
      from 30 degrees around, under a light 0.5 wide.
  penumbra render --method pcss --shadow-map 1024 --stats
      The engines' soft shadows (PCSS) on a 1024x1024 shadow map, then the time per pass.

Errors name the file at fault and exit with status 1; usage errors (an unknown option or a bad
value, e.g. --width 0) exit with status 2. Scene files that name third-party models as
`assets:DIR/FILE` read them from --assets DIR, else $PENUMBRA_ASSETS.";

const COMPARE_EXAMPLES: &str = "\
Examples:
  penumbra compare --out report
      The default scene: every default method against rt:4096, into report/.
  penumbra compare scenes/fig6_simple.toml --methods hard,ssv,ssv-dc:64,accum:64 --reference rt:1024 --runs 5 --out r
      Chosen methods and reference, median of 5 runs each. Run again (other methods, same
      view), it takes the reference from the cache.
  penumbra compare model.obj --methods hard,ssv --reference rt:256 --out r
      Your own mesh, staged as `render` stages it.";

/// `println!` that ends the process when standard output is a closed pipe
/// (`penumbra render --plan | head`), where `println!` would panic: quietly, with the status a
/// process killed by SIGPIPE reports (141); any other write error is printed.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout(), $($t)*) {
            stdout_failed(e)
        }
    }};
}

/// `print!` as [`outln!`] does it.
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = write!(std::io::stdout(), $($t)*) {
            stdout_failed(e)
        }
    }};
}

fn stdout_failed(e: std::io::Error) -> ! {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(141);
    }
    eprintln!("error: cannot write to standard output: {e}");
    std::process::exit(1)
}

/// Soft shadow volumes (Assarsson & Akenine-Möller 2003) on a CPU software rasterizer,
/// with a ray-traced ground truth.
#[derive(Parser, Debug)]
#[command(name = "penumbra", version, about, after_help = MAIN_EXAMPLES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a scene to an image (PNG, optionally EXR and the V-buffer).
    #[command(after_help = RENDER_EXAMPLES)]
    Render(RenderArgs),
    /// Render a scene with several methods and report their error against a reference
    /// and their speed (report.md, report.json, charts) in a directory.
    #[command(after_help = COMPARE_EXAMPLES)]
    Compare(penumbra::report::CompareArgs),
    /// Time the benchmark scenes (default, sphere grid, 70k rock, bunny where present) per
    /// method and pass, and sweep resolution, light size, silhouette edges and threads against
    /// the work of pass 2: writes bench.md, bench.json and time_vs_work.png.
    #[command(
        after_help = "Examples:\n  penumbra bench --out bench\n      Every benchmark scene and sweep, 7 frames per point.\n  penumbra bench --out b --quick --frames 3\n      A quick look."
    )]
    Bench(penumbra::report::bench::BenchArgs),
    /// Open the interactive viewer: panes side by side, each with its own method and display
    /// (shaded, V-buffer, error against a reference pane), one camera and light to move by hand.
    #[command(
        after_help = "Examples:\n  penumbra view\n      The default scene: ssv on the left, rt:256 (refining while still) on the right.\n  penumbra view scenes/bunny.toml --methods hard,ssv,rt:1024\n      Three panes.\n  penumbra view --orbit-times 20\n      No window: orbit 20 steps through the viewer's render worker and print per-pane frame times.\n\nIn the window, F1 lists the keyboard shortcuts."
    )]
    View(ViewArgs),
}

#[derive(Args, Debug)]
struct ViewArgs {
    #[command(flatten)]
    scene: penumbra::scene::open::SceneArgs,
    /// Methods of the panes, left to right (1 to 4), comma-separated (as `render --method`, but not `auto`).
    #[arg(long, default_value = "ssv,rt:256", value_name = "A,B,...", value_parser = check_view_methods)]
    methods: String,
    /// Render resolution as a fraction of the scene camera's (0.25 to 2).
    #[arg(long, default_value_t = 1.0, value_parser = parse_scale)]
    scale: f32,
    /// Once every pane has its final frame, save the window as this PNG and close it.
    #[arg(long, value_name = "OUT.png")]
    screenshot: Option<PathBuf>,
    /// Open no window: orbit the camera N steps through the viewer's render worker, as a
    /// continuous drag does, and print each pane's frame times (an rt/accum pane alone renders
    /// its first rung, 1 sample, per step; beside other panes it waits for a still view).
    #[arg(long, value_name = "N")]
    orbit_times: Option<usize>,
    /// Display modes of the panes, left to right: shaded, vbuffer, error (signed, against the
    /// reference pane) or abs-error.
    #[arg(long, value_name = "A,B,...", value_parser = check_displays)]
    displays: Option<String>,
    /// Start with the overlays on (silhouette edges, shadow quad and wedge outlines).
    #[arg(long)]
    overlays: bool,
}

#[derive(Args, Debug)]
struct RenderArgs {
    #[command(flatten)]
    scene: penumbra::scene::open::SceneArgs,

    /// Output image, format from the extension: .png (8-bit sRGB), .jpg (8-bit sRGB, quality
    /// 95) or .exr (linear float32). Its folder must exist.
    #[arg(short = 'o', long = "output", value_name = "OUT.png", default_value = "penumbra.png")]
    output: PathBuf,

    /// Also write the image as linear float32 RGB OpenEXR (the name must end in .exr).
    #[arg(long, value_name = "OUT.exr")]
    exr: Option<PathBuf>,

    /// Write the first light's resolved V-buffer (visibility, 0 = fully shadowed,
    /// 1 = fully lit) as linear float32 RGB OpenEXR (the name must end in .exr). The scene must
    /// have a light.
    #[arg(long, value_name = "V.exr")]
    vbuffer: Option<PathBuf>,

    /// Worker threads. 1 runs the sequential gold path; the image is the same for every count.
    /// Default: one per CPU core.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=4096))]
    threads: Option<u32>,

    /// Memory budget in MiB for the whole render (geometry, adjacency, wedges, coverage
    /// textures, the ray tracer's BVH, frame buffers; mesh files before they are read): a scene
    /// that would need more is refused with an error naming its biggest items. Default: half
    /// the available memory.
    #[arg(long, value_name = "MIB", value_parser = clap::value_parser!(u64).range(1..))]
    max_memory: Option<u64>,

    /// Visibility method: `hard` (shadow volumes from the light centre), `ssv` (soft shadow
    /// volumes with exact clipping coverage, the paper's algorithm), `ssv-tex:N:FILTER` (with a
    /// coverage texture of N² subtextures of N², FILTER = nearest, bilinear or quad; default
    /// ssv-tex:32:quad), `ssv-dc:N` (depth complexity sampling: the exact visibility of rt:N's
    /// N light samples per pixel from the wedges, no rays but one per penumbra pixel), `rt:N`
    /// (ray-traced reference, N shadow rays per pixel), `accum:N` (average of N hard shadow
    /// images from points on the light), and the engines' methods on a shadow map from the light
    /// centre: `sm` (one tap, hard), `pcf:K` (K taps over a √K-texel square), `pcss:B:F`
    /// (percentage-closer soft shadows: B blocker-search taps, F filter taps; default 16:16).
    /// `auto` (the default): `ssv-dc:64` on the CPU backend with the 32-bit V-buffer (rt:64's 64
    /// light samples counted from the wedges, faster than rt:64; below ssv's error on 15 of the 17
    /// scenes measured, at 1.3–9× its time), else `ssv`; `--plan` says which and why.
    #[arg(long, value_name = "METHOD", default_value = "auto", value_parser = parse_method_arg)]
    method: MethodArg,

    /// Shadow map side in texels (per cube face) for sm, pcf and pcss: 16 to 8192.
    #[arg(long, value_name = "N", value_parser = penumbra::shadowmap::parse_size)]
    shadow_map: Option<u32>,

    /// Constant depth bias of sm, pcf and pcss, in texels (default 1; the slope part comes
    /// from the receiver's plane and needs no setting).
    #[arg(long, value_name = "TEXELS", value_parser = penumbra::shadowmap::parse_bias)]
    shadow_bias: Option<f32>,

    /// V-buffer precision of the penumbra pass: 32 (float) or 8 (the paper's §4.2 mode: 6 bits
    /// of penumbra levels plus 2 overflow bits, additive and subtractive parts kept apart).
    #[arg(long, value_name = "BITS", default_value_t = 32, value_parser = parse_bits)]
    vbuffer_bits: u8,

    /// Anti-aliasing: N×N samples per pixel, box-filtered (1 = off, the default: it costs N²).
    /// Every method renders every sample, each shadowed at its own receiver point.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=8))]
    aa: u32,

    /// Pass 2's exact rect coverage kernel of `ssv` and `ssv-tex` (other methods have none):
    /// `packet` (16 pixels per call, SIMD, chosen for the running CPU at start) or `scalar` (one
    /// pixel per call: the gold path the packet kernel is tested against; equal within 1e-5).
    #[arg(long, value_name = "KERNEL", default_value = "packet", value_parser = parse_kernel)]
    kernel: penumbra::pass2::Kernel,

    /// Where the depth and shadow passes run: `cpu` (default) or `gpu` (the wgpu backend, built
    /// with `--features gpu`): methods hard, ssv and ssv-tex on rect and sphere lights, textured
    /// and video lights included (coverage textures need a rect light; textured lights need the
    /// 32-bit V-buffer); rt, accum and ssv-dc run on the CPU only. `--stats` names the adapter.
    #[arg(long, value_name = "BACKEND", default_value = "cpu", value_parser = penumbra::pipeline::Backend::parse)]
    backend: penumbra::pipeline::Backend,

    /// Render an animation: frames A..B (half-open; A..=B inclusive) of a scene with a
    /// video-textured light, at `--fps` (default: the first video's rate). The output paths
    /// (-o, --exr, --vbuffer) must contain a printf-style frame number, e.g. out_%04d.png.
    /// Coverage textures are rebuilt only when a light's video frame changes.
    #[arg(long, value_name = "A..B", value_parser = parse_frames)]
    frames: Option<(u32, u32)>,

    /// Frame rate of `--frames` (frames per second).
    #[arg(long, value_name = "FPS")]
    fps: Option<f32>,

    /// Print the frame statistics: counts, shadow-pass bandwidth, and time per pass.
    #[arg(long)]
    stats: bool,

    /// Print the render plan before rendering: the stages, buffers and precomputations this
    /// scene needs, and what is left out.
    #[arg(long)]
    plan: bool,

    /// Show a progress bar (default: on for rt, accum and ssv-dc, so for the default auto on the CPU, when stderr is a terminal).
    #[arg(long, overrides_with = "quiet")]
    progress: bool,

    /// No progress bar and no summary lines; errors are still printed.
    #[arg(short = 'q', long, overrides_with = "progress")]
    quiet: bool,
}

/// `view --methods`: 1 to 4 methods (a bad list is a usage error, status 2).
fn check_view_methods(s: &str) -> std::result::Result<String, String> {
    penumbra::report::check_method_list(s)?;
    let n = s.split(',').filter(|m| !m.trim().is_empty()).count();
    if n > 4 {
        return Err(format!("{n} methods: between 1 and 4 methods (one per pane)"));
    }
    Ok(s.to_string())
}

#[cfg(feature = "viewer")]
fn check_displays(s: &str) -> std::result::Result<String, String> {
    s.split(',').try_for_each(|d| penumbra::viewer::Display::parse(d).map(|_| ()))?;
    Ok(s.to_string())
}

#[cfg(not(feature = "viewer"))]
fn check_displays(s: &str) -> std::result::Result<String, String> {
    Ok(s.to_string())
}

fn parse_scale(s: &str) -> std::result::Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if (0.25..=2.0).contains(&v) => Ok(v),
        _ => Err(format!("'{s}': the scale must be a number between 0.25 and 2")),
    }
}

fn parse_kernel(s: &str) -> std::result::Result<penumbra::pass2::Kernel, String> {
    match s {
        "packet" => Ok(penumbra::pass2::Kernel::Packet),
        "scalar" => Ok(penumbra::pass2::Kernel::Scalar),
        _ => Err(format!("unknown kernel '{s}': expected packet or scalar")),
    }
}

/// `render --method`: a method, or `auto` ([`Method::auto`]).
#[derive(Clone, Debug)]
enum MethodArg {
    Auto,
    Fixed(Method),
}

impl MethodArg {
    /// The method to render with, and the reason when `auto` chose it.
    fn resolve(&self, backend: penumbra::pipeline::Backend, vbuffer_bits: u8) -> (Method, Option<&'static str>) {
        match self {
            MethodArg::Auto => {
                let (m, why) = Method::auto(backend, vbuffer_bits);
                (m, Some(why))
            }
            MethodArg::Fixed(m) => (m.clone(), None),
        }
    }
}

fn parse_method_arg(s: &str) -> std::result::Result<MethodArg, String> {
    if s == "auto" { Ok(MethodArg::Auto) } else { Method::parse(s).map(MethodArg::Fixed).map_err(|e| format!("{e}, or auto")) }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Some(code) = rerun_with_runtime_dir(&cli) {
        return code;
    }
    let result = match &cli.command {
        Command::Render(args) => run_render(args),
        Command::Compare(args) => penumbra::report::run_compare(args),
        Command::Bench(args) => penumbra::report::bench::run_bench(args),
        Command::View(args) => run_view(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

/// The Vulkan loader (its Wayland window-system layer) prints `error: XDG_RUNTIME_DIR is
/// invalid or not set` two to four times when a GPU or window run starts without that variable,
/// though nothing here needs it, and the run succeeds. Such a run (`view`, `--backend gpu`) is
/// started again, once, with the variable set to a private temporary folder (removed after);
/// setting it in this process would need `unsafe` (`std::env::set_var`). `None`: run here.
fn rerun_with_runtime_dir(cli: &Cli) -> Option<ExitCode> {
    const MARK: &str = "PENUMBRA_RUNTIME_DIR_SET";
    let gpu = penumbra::pipeline::Backend::Gpu;
    let needs = match &cli.command {
        Command::View(a) => a.orbit_times.is_none(),
        Command::Render(a) => a.backend == gpu,
        Command::Compare(a) => a.backend == gpu,
        Command::Bench(_) => false,
    };
    let unset = std::env::var_os("XDG_RUNTIME_DIR").is_none_or(|v| v.is_empty());
    if !needs || !unset || std::env::var_os(MARK).is_some() || !cfg!(unix) {
        return None;
    }
    let dir = std::env::temp_dir().join(format!("penumbra-runtime-{}", std::process::id()));
    std::fs::create_dir_all(&dir).ok()?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).ok()?;
    }
    let exe = std::env::current_exe().ok()?;
    let status = std::process::Command::new(exe).args(std::env::args_os().skip(1)).env("XDG_RUNTIME_DIR", &dir).env(MARK, "1").status();
    let _ = std::fs::remove_dir_all(&dir);
    // A failed start runs here instead (with the loader's noise).
    let status = status.ok()?;
    Some(ExitCode::from(status.code().map_or(1, |c| c.clamp(0, 255) as u8)))
}

#[cfg(not(feature = "viewer"))]
fn run_view(_args: &ViewArgs) -> Result<()> {
    Err(Error::invalid(
        "this penumbra was built without the viewer (cargo feature `viewer`, on by default): rebuild without --no-default-features",
    ))
}

#[cfg(feature = "viewer")]
fn run_view(args: &ViewArgs) -> Result<()> {
    use penumbra::viewer;
    let (scene, name) = (args.scene.open()?, args.scene.name());
    let methods = args
        .methods
        .split(',')
        .map(|m| penumbra::MethodSpec::parse(m).map_err(|e| Error::invalid(format!("--methods: {e}"))))
        .collect::<Result<Vec<_>>>()?;
    if methods.is_empty() || methods.len() > viewer::state::MAX_PANES {
        return Err(Error::invalid(format!("--methods: between 1 and {} methods", viewer::state::MAX_PANES)));
    }
    if !(0.25..=2.0).contains(&args.scale) {
        return Err(Error::invalid(format!("--scale {}: must be between 0.25 and 2", args.scale)));
    }
    let displays = match &args.displays {
        Some(d) => d
            .split(',')
            .map(|s| viewer::Display::parse(s).map_err(|e| Error::invalid(format!("--displays: {e}"))))
            .collect::<Result<Vec<_>>>()?,
        None => Vec::new(),
    };
    let opts = viewer::ViewOptions { methods, scale: args.scale, displays, overlays: args.overlays };
    if let Some(steps) = args.orbit_times {
        let (w, h) = ((scene.camera.width as f32 * args.scale).round(), (scene.camera.height as f32 * args.scale).round());
        outln!("{name}, {w}x{h}, {steps} orbit steps, {} rayon threads", rayon::current_num_threads());
        for t in viewer::orbit_times(&scene, opts, steps, 12.0)? {
            if t.frames_ms.is_empty() {
                outln!("  {:<20} no frames while moving (a refining pane waits for a still view)", t.pane);
                continue;
            }
            let mut v = t.frames_ms.clone();
            v.sort_by(f64::total_cmp);
            let med = if v.is_empty() { f64::NAN } else { v[v.len() / 2] };
            let (lo, hi) = (v.first().copied().unwrap_or(f64::NAN), v.last().copied().unwrap_or(f64::NAN));
            outln!("  {:<20} frames {:>3}  median {med:>8.1} ms  min {lo:>8.1}  max {hi:>8.1}  ({:.1} fps)", t.pane, v.len(), 1e3 / med);
        }
        return Ok(());
    }
    viewer::run(&scene, &name, opts, args.screenshot.clone())
}

fn run_render(args: &RenderArgs) -> Result<()> {
    let start = Instant::now();
    if let Some(mib) = args.max_memory {
        penumbra::reference::rt::set_memory_budget(mib.saturating_mul(1 << 20));
    }
    // Output names are checked before anything is loaded or rendered: the format from the
    // extension, the folder must exist (frame patterns: with the first frame's number).
    let first = |p: &Path| -> Result<PathBuf> { if args.frames.is_some() { frame_path(p, 0) } else { Ok(p.to_path_buf()) } };
    let out = first(&args.output)?;
    penumbra::output::format_of(&out)?;
    penumbra::output::check_writable(&out)?;
    for (flag, p) in [("--exr", &args.exr), ("--vbuffer", &args.vbuffer)] {
        let Some(p) = p else { continue };
        let p = first(p)?;
        if !matches!(penumbra::output::format_of(&p), Ok(penumbra::output::Format::Exr)) {
            return Err(Error::invalid_in(&p, format!("{flag} writes OpenEXR (linear float32): the name must end in .exr")));
        }
        penumbra::output::check_writable(&p)?;
    }
    let scene = args.scene.open()?;
    if args.vbuffer.is_some() && scene.lights.is_empty() {
        let what = args.scene.name();
        return Err(Error::invalid(format!("--vbuffer: {what} has no light, so there is no V-buffer to write")));
    }

    let (method, auto) = args.method.resolve(args.backend, args.vbuffer_bits);
    let long_method = matches!(method, Method::Rt { .. } | Method::Accum { .. } | Method::SsvDc { .. });
    let progress = !args.quiet && (args.progress || (long_method && std::io::stderr().is_terminal()));
    let opts = RenderOptions {
        method: method.with_map_options(args.shadow_map, args.shadow_bias),
        sequential: args.threads == Some(1),
        progress,
        vbuffer_bits: args.vbuffer_bits,
        kernel: args.kernel,
        backend: args.backend,
    };
    if args.plan {
        if let Some(why) = auto {
            outln!("method: auto -> {} ({why})", method.label());
        }
        out!("{}", penumbra::plan(&scene, &opts));
        out!("{}", penumbra::budget::estimate(&scene, &opts));
    }
    if let Some((a, b)) = args.frames
        && !args.quiet
        && scene.lights.iter().all(|l| l.video.is_none())
    {
        eprintln!("warning: --frames {a}..{b}: {} has no video-textured light, so every frame is the same image", args.scene.name());
    }

    if let Some(range) = args.frames {
        return match args.threads {
            Some(n) => rayon::ThreadPoolBuilder::new()
                .num_threads(n as usize)
                .build()
                .map_err(|e| Error::invalid(format!("--threads {n}: cannot start the thread pool: {e}")))?
                .install(|| run_frames(args, &scene, &opts, range)),
            None => run_frames(args, &scene, &opts, range),
        };
    }

    let render_start = Instant::now();
    let once = || penumbra::Renderer::new(&scene).and_then(|r| r.render_aa(&r.params(), &opts, args.aa));
    let frame = match args.threads {
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n as usize)
                .build()
                .map_err(|e| Error::invalid(format!("--threads {n}: cannot start the thread pool: {e}")))?;
            pool.install(once)
        }
        None => once(),
    }
    .map_err(|e| render_error(e, args, &method))?;
    let render_time = render_start.elapsed();

    write_outputs(args, &frame)?;

    if args.stats {
        out!("{}", stats_table(&frame.stats, render_time));
        if args.backend == penumbra::pipeline::Backend::Gpu {
            outln!("  {:<34} {:>16}", "GPU adapter", gpu_adapter());
        }
    }

    if !args.quiet {
        outln!(
            "wrote {} ({}x{}, {}) in {} (render {})",
            args.output.display(),
            frame.width,
            frame.height,
            if auto.is_some() { format!("{}, auto", method.label()) } else { method.label() },
            fmt_duration(start.elapsed()),
            fmt_duration(render_time)
        );
        if let Some(p) = &args.exr {
            outln!("wrote {}", p.display());
        }
        if let Some(p) = &args.vbuffer {
            outln!("wrote {}", p.display());
        }
    }
    Ok(())
}

/// The GPU adapter the backend runs on: name, driver and API.
#[cfg(feature = "gpu")]
fn gpu_adapter() -> String {
    match penumbra::gpu::context() {
        Ok(g) => format!("{} ({:?}, {})", g.info.name, g.info.backend, g.info.driver_info),
        Err(e) => e.to_string(),
    }
}

#[cfg(not(feature = "gpu"))]
fn gpu_adapter() -> String {
    "none (built without the `gpu` feature)".into()
}

fn write_outputs(args: &RenderArgs, frame: &Frame) -> Result<()> {
    penumbra::output::write_image(&args.output, frame.width, frame.height, &frame.color)?;
    if let Some(p) = &args.exr {
        penumbra::output::write_exr(p, frame.width, frame.height, &frame.color)?;
    }
    if let Some(p) = &args.vbuffer {
        write_vbuffer(p, frame)?;
    }
    Ok(())
}

fn write_vbuffer(path: &Path, frame: &Frame) -> Result<()> {
    let v = frame.vbuffers.first().ok_or_else(|| Error::invalid_in(path, "the frame has no V-buffer (no light)"))?;
    penumbra::output::write_exr(path, frame.width, frame.height, v)
}

fn fmt_duration(d: Duration) -> String {
    let ms = d.as_secs_f64() * 1e3;
    if ms >= 10_000.0 { format!("{:.2} s", ms / 1e3) } else { format!("{ms:.1} ms") }
}

/// Groups digits by thousands: 1234567 → "1,234,567".
fn grouped(n: impl ToString) -> String {
    let s = n.to_string();
    let (sign, digits) = s.strip_prefix('-').map_or(("", s.as_str()), |d| ("-", d));
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    format!("{sign}{out}")
}

fn stats_table(s: &Stats, render_time: Duration) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let row = |t: &mut String, name: &str, value: String| {
        let _ = writeln!(t, "  {name:<34} {value:>16}");
    };
    t.push_str("stats\n");
    row(&mut t, "triangles", grouped(s.triangles));
    row(&mut t, "silhouette edges", grouped(s.silhouette_edges));
    row(&mut t, "wedges", grouped(s.wedges));
    row(&mut t, "wedges with fallback planes", grouped(s.wedge_fallback_planes));
    if s.enclosed_lights > 0 {
        row(&mut t, "lights enclosed by a closed caster (dark)", grouped(s.enclosed_lights));
    }
    if s.lights_skipped > 0 {
        row(&mut t, "lights skipped (emit away from all receivers)", grouped(s.lights_skipped));
    }
    if s.coverage_texture_bytes > 0 {
        row(&mut t, "coverage texture memory", format!("{:.2} MB", s.coverage_texture_bytes as f64 / 1e6));
    }
    if s.emitter_pixels > 0 {
        row(&mut t, "pixels showing a light (emitters)", grouped(s.emitter_pixels));
    }
    row(&mut t, "eye-in-volume count", grouped(s.eye_volume_count));
    row(&mut t, "pixels, depth pass", grouped(s.pixels_depth));
    row(&mut t, "pixels, pass 1 (hard quads)", grouped(s.pixels_pass1));
    row(&mut t, "pixels, pass 2 (wedges)", grouped(s.pixels_pass2));
    row(&mut t, "pixel-wedge coverage evaluations", grouped(s.pixel_wedge_evaluations));
    if s.potential_silhouette_wedges > 0 {
        // ssv-dc: the evaluations above are its per-pixel edge updates.
        row(&mut t, "potential silhouette wedges (ssv-dc)", grouped(s.potential_silhouette_wedges));
        row(&mut t, "per-sample updates (ssv-dc)", grouped(s.sample_updates));
        row(&mut t, "pixels decided by rays (ssv-dc ties)", grouped(s.ray_fallback_pixels));
        row(&mut t, "pixels traced by rt's rays (ssv-dc, cheaper)", grouped(s.traced_pixels));
        row(&mut t, "  of which: tile test budget spent", grouped(s.budget_traced_pixels));
    }
    row(&mut t, "shadow-pass bandwidth", format!("{:.2} MB", s.shadow_bandwidth_bytes as f64 / 1e6));
    if !s.times.is_empty() {
        t.push_str("time per pass\n");
        for (name, d) in &s.times {
            // One-off precomputations of a prepared scene, named so they are not read as
            // per-frame costs.
            let name = match name.as_str() {
                "prepare" => "prepare (edge adjacency, once)",
                "setup" => "setup (BVH or coverage texture, once)",
                n => n,
            };
            row(&mut t, name, format!("{:.2} ms", d.as_secs_f64() * 1e3));
        }
    }
    row(&mut t, "render (wall)", format!("{:.2} ms", render_time.as_secs_f64() * 1e3));
    t
}

fn parse_bits(s: &str) -> Result<u8, String> {
    match s {
        "32" => Ok(32),
        "8" => Ok(8),
        _ => Err(format!("'{s}': the V-buffer has 32 (float) or 8 bits")),
    }
}

fn parse_frames(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("'{s}': expected A..B (half-open) or A..=B, e.g. 0..48");
    let (a, b, inclusive) = if let Some((a, b)) = s.split_once("..=") {
        (a, b, true)
    } else if let Some((a, b)) = s.split_once("..") {
        (a, b, false)
    } else {
        return Err(bad());
    };
    let (a, b): (u32, u32) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
    let b = if inclusive { b.checked_add(1).ok_or_else(bad)? } else { b };
    if a >= b || b - a > 100_000 {
        return Err(format!("'{s}': the range is empty or longer than 100000 frames"));
    }
    Ok((a, b))
}

/// Substitutes the frame number into a printf-style `%d` / `%0Nd` path.
fn frame_path(p: &Path, frame: u32) -> Result<PathBuf> {
    let s = p.to_string_lossy();
    let err = || Error::invalid_in(p, "with --frames the output path needs a frame number pattern such as %04d");
    let pos = s.find('%').ok_or_else(err)?;
    let rest = &s[pos + 1..];
    let d = rest.find('d').ok_or_else(err)?;
    let width: usize = if d == 0 { 0 } else { rest[..d].parse().map_err(|_| err())? };
    Ok(PathBuf::from(format!("{}{frame:0width$}{}", &s[..pos], &rest[d + 1..])))
}

/// A rendering error that names no file: it is about the scene and the method chosen, so it
/// names both (the scene file, or the built-in scene, and `--method`).
fn render_error(e: Error, args: &RenderArgs, method: &Method) -> Error {
    match e {
        Error::Invalid { path: None, message } => {
            let file = args.scene.scene.clone().unwrap_or_else(|| PathBuf::from("(built-in default scene)"));
            let auto = if matches!(args.method, MethodArg::Auto) { " (auto)" } else { "" };
            Error::invalid_in(file, format!("--method {}{auto}: {message}", method.label()))
        }
        other => other,
    }
}

fn run_frames(args: &RenderArgs, scene: &penumbra::Scene, opts: &RenderOptions, (a, b): (u32, u32)) -> Result<()> {
    let fps = args.fps.or_else(|| scene.lights.iter().find_map(|l| l.video.as_ref().map(|v| v.fps))).unwrap_or(24.0);
    if !(fps.is_finite() && fps > 0.0) {
        return Err(Error::invalid(format!("--fps {fps}: must be positive")));
    }
    // Check every pattern before rendering anything.
    frame_path(&args.output, a)?;
    for p in [&args.exr, &args.vbuffer].into_iter().flatten() {
        frame_path(p, a)?;
    }
    let renderer = penumbra::Renderer::new(scene)?;
    let mut params = renderer.params();
    let mut builds = 0;
    let bar = (!args.quiet).then(|| {
        let pb = indicatif::ProgressBar::new((b - a) as u64);
        pb.set_style(indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {msg}").unwrap());
        pb
    });
    let start = Instant::now();
    let mut times = Vec::new();
    for f in a..b {
        let t = Instant::now();
        params.time = f as f64 / fps as f64;
        let frame = renderer.render_aa(&params, opts, args.aa).map_err(|e| render_error(e, args, &opts.method))?;
        times.push(t.elapsed());
        builds += frame.stats.times.iter().filter(|(n, _)| n == "setup").count();
        penumbra::output::write_image(&frame_path(&args.output, f)?, frame.width, frame.height, &frame.color)?;
        if let Some(p) = &args.exr {
            penumbra::output::write_exr(&frame_path(p, f)?, frame.width, frame.height, &frame.color)?;
        }
        if let Some(p) = &args.vbuffer {
            write_vbuffer(&frame_path(p, f)?, &frame)?;
        }
        if let Some(pb) = &bar {
            pb.set_message(format!("{:.1} ms", times.last().unwrap().as_secs_f64() * 1e3));
            pb.inc(1);
        }
    }
    if let Some(pb) = bar {
        pb.finish_and_clear();
    }
    if !args.quiet {
        let mean = times.iter().map(|d| d.as_secs_f64()).sum::<f64>() / times.len() as f64 * 1e3;
        outln!(
            "wrote {} frames ({}) in {}: {mean:.1} ms per frame (render, coverage texture rebuilds included), {} coverage texture builds",
            b - a,
            frame_path(&args.output, a)?.display(),
            fmt_duration(start.elapsed()),
            builds
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cli_is_well_formed() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }

    #[test]
    fn digits_grouped() {
        assert_eq!(grouped(0), "0");
        assert_eq!(grouped(999), "999");
        assert_eq!(grouped(1000), "1,000");
        assert_eq!(grouped(1234567), "1,234,567");
        assert_eq!(grouped(-1234), "-1,234");
    }
}
