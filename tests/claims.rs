//! README claims that had no test (issue 23): `--aa` with shadows (the V-buffer resolved per
//! sample, against an analytic oracle at every sub-pixel; `compare --aa`), the 8-bit V-buffer's
//! overflow bits and saturation, thread-count determinism (accum, ssv-tex, the 8-bit mode,
//! sphere lights), and `--vbuffer-bits 8` on the command line.

mod common;

use common::*;
use glam::{DVec3, Vec3};
use penumbra::pass2::{LEVELS_8BIT, accumulate_8bit};
use penumbra::scene::{Camera, LightShape, Scene};
use penumbra::{Frame, Method, RenderOptions, Renderer, render};
use std::path::Path;
use std::process::Command;

const LC: Vec3 = Vec3::new(0.0, 3.0, 0.0);

/// The 0.8 quad at 1.5 under a 1 × 1 light at 3, over a 2 × 2 ground whose edges are in view
/// (sub-pixels beyond them see the background), seen from below the quad (so every visible
/// surface is ground, whose exact V the oracle gives).
fn aa_scene(w: u32, h: u32) -> (Scene, Vec<DVec3>) {
    let q = [Vec3::new(-0.4, 1.5, -0.4), Vec3::new(-0.4, 1.5, 0.4), Vec3::new(0.4, 1.5, 0.4), Vec3::new(0.4, 1.5, -0.4)];
    let cam = Camera {
        eye: Vec3::new(0.3, 1.2, 2.2),
        target: Vec3::new(0.0, 0.0, 0.0),
        up: Vec3::Y,
        fov_y: 50.0,
        width: w,
        height: h,
        near: 0.01,
    };
    let sc = scene(vec![ground(1.0), polygon(&q, material(true))], cam, down_light(LC, 1.0, 1.0));
    (sc, q.iter().map(|p| p.as_dvec3()).collect())
}

/// The oracle's V at each sub-pixel of `sc` rendered at `n`× its size (None: it sees no ground).
fn subpixel_oracle(sc: &Scene, quad: &[DVec3], n: u32) -> Vec<Option<f64>> {
    let mut big = sc.camera.clone();
    big.width *= n;
    big.height *= n;
    let view = penumbra::raster::View::new(&big);
    let LightShape::Rect { u, v } = sc.lights[0].shape else { unreachable!() };
    let mut out = Vec::new();
    for y in 0..big.height {
        for x in 0..big.width {
            let d = view.ray_col(x) + view.ray_row(y) + view.forward;
            let e = view.eye.as_dvec3();
            let t = -e.y / d.y;
            let p = e + d * t;
            out.push((t > 0.0 && p.x.abs() <= 1.0 && p.z.abs() <= 1.0).then(|| {
                convex_visibility(LC.as_dvec3(), u.as_dvec3(), v.as_dvec3(), quad, p).expect("the quad is between the ground and the light")
            }));
        }
    }
    out
}

/// `--aa N` with shadows: each pixel's V is the mean of the exact V at the receiver points of
/// its sub-pixels that see a surface (README `--aa N`), for a shadow volume method, the ray
/// tracer and accum. A resolve at the pixel centre, or one that counted the background
/// sub-pixels beside the ground's edge, errs by far more on the edge and penumbra pixels.
#[test]
fn aa_resolves_the_v_buffer_per_sample() {
    let (w, h, n) = (40u32, 30u32, 3u32);
    let (sc, quad) = aa_scene(w, h);
    let sub = subpixel_oracle(&sc, &quad, n);
    let bw = (w * n) as usize;
    let r = Renderer::new(&sc).unwrap();
    // (method, max |V − oracle|): ssv is exact up to the receiver point's f32 rasterization
    // (measured 2.7e-7); rt:256 and accum:256 add their sampling noise, which the 3 × 3 mean
    // shrinks (measured 1.0e-2 and 1.1e-2).
    for (m, tol) in [("ssv", 1e-6), ("rt:256", 2e-2), ("accum:256", 2e-2)] {
        let opts = RenderOptions { method: Method::parse(m).unwrap(), ..Default::default() };
        let f = r.render_aa(&r.params(), &opts, n).unwrap();
        let centre = r.render(&r.params(), &opts).unwrap();
        assert_eq!((f.width, f.height), (w, h));
        let (mut worst, mut worst_centre, mut edge, mut pen) = (0.0f64, 0.0f64, 0, 0);
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) as usize;
                let vs: Vec<f64> = (0..n * n).filter_map(|k| sub[(y * n + k / n) as usize * bw + (x * n + k % n) as usize]).collect();
                assert_eq!(f.receiver[i], !vs.is_empty(), "{m}: pixel ({x}, {y}) receiver mask");
                if vs.is_empty() {
                    continue;
                }
                let want = vs.iter().sum::<f64>() / vs.len() as f64;
                edge += (vs.len() < (n * n) as usize) as usize;
                pen += (want > 0.01 && want < 0.99) as usize;
                worst = worst.max((f.vbuffers[0][i].x as f64 - want).abs());
                if centre.receiver[i] {
                    worst_centre = worst_centre.max((centre.vbuffers[0][i].x as f64 - want).abs());
                }
            }
        }
        eprintln!(
            "--aa {n} {m}: max |V − per-sample oracle| {worst:.2e} ({edge} ground-edge px, {pen} penumbra px); 1 sample: {worst_centre:.2e}"
        );
        assert!(edge > 20 && pen > 200, "{m}: the view must hold ground edges ({edge} px) and penumbra ({pen} px)");
        assert!(worst <= tol, "{m}: --aa {n} V is {worst:.3e} off the mean of its sub-pixels' exact V (bound {tol:e})");
        // What the test tells apart: one sample per pixel is far off that mean (measured
        // 5.8e-2 to 6.6e-2).
        assert!(worst_centre > 0.03, "{m}: the pixel-centre V is within {worst_centre:.3e}: the case does not test the resolve");
    }
}

fn cli(args: &[&str], dir: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_penumbra")).args(args).current_dir(dir).output().expect("cannot run the penumbra binary")
}

fn mae_of(report: &serde_json::Value, name: &str) -> f64 {
    let m = report["methods"].as_array().unwrap().iter().find(|m| m["name"] == name).unwrap_or_else(|| panic!("{name} in {report}"));
    m["vbuffer"]["mae"].as_f64().unwrap()
}

/// `compare --aa N` renders the reference and every method at N × N samples per pixel: its
/// reported V-buffer MAE is the one of `render_aa` for both at N, and not the one at 1.
#[test]
fn compare_aa_renders_the_reference_and_every_method_the_same_way() {
    let dir = temp_dir("claims-compare-aa");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quad.toml");
    let (w, h) = (24u32, 18u32);
    let run = |aa: u32| {
        let out = dir.join(format!("r{aa}"));
        let o = cli(
            &[
                "compare",
                scene.to_str().unwrap(),
                "--width",
                &w.to_string(),
                "--height",
                &h.to_string(),
                "--methods",
                "hard,ssv",
                "--reference",
                "rt:64",
                "--runs",
                "1",
                "--no-cache",
                "--aa",
                &aa.to_string(),
                "--out",
                out.to_str().unwrap(),
            ],
            &dir,
        );
        assert!(o.status.success(), "compare --aa {aa}: {}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
        assert_eq!((r["width"].as_u64(), r["height"].as_u64()), (Some(w as u64), Some(h as u64)), "the report is at the image size");
        let png = image::open(out.join("ssv_v.png")).unwrap();
        assert_eq!((png.width(), png.height()), (w, h), "the V image is resolved to the image size");
        r
    };
    let mut sc = penumbra::scene::file::load_scene(&scene).unwrap();
    sc.camera.width = w;
    sc.camera.height = h;
    let r = Renderer::new(&sc).unwrap();
    let lib = |m: &str, aa: u32| {
        r.render_aa(&r.params(), &RenderOptions { method: Method::parse(m).unwrap(), ..Default::default() }, aa).unwrap()
    };
    let mean = |f: &Frame| f.vbuffers[0].iter().map(|v| (v.x + v.y + v.z) / 3.0).collect::<Vec<f32>>();
    let reports = [run(1), run(3)];
    for (report, aa) in reports.iter().zip([1, 3]) {
        let reference = lib("rt:64", aa);
        for m in ["hard", "ssv"] {
            let want = penumbra::metrics::compare(&mean(&reference), &mean(&lib(m, aa)), &reference.receiver).mae;
            let got = mae_of(report, m);
            eprintln!("compare --aa {aa} {m}: report MAE {got:.6e}, render_aa {want:.6e}");
            // The same renders (deterministic): equal up to the JSON's printed digits.
            assert!((got - want).abs() <= 1e-9 * want.max(1e-12), "compare --aa {aa} {m}: report MAE {got:e}, render_aa's {want:e}");
            if aa > 1 {
                let one = mae_of(&reports[0], m);
                assert!((one - got).abs() > 1e-3 * got, "{m}: --aa {aa} reports the --aa 1 MAE ({one:e})");
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The 8-bit V-buffer's channels (§4.2): 6 bits of levels (63 = 1) and 2 overflow bits, so a
/// sum of same-sign contributions up to 255/63 ≈ 4.05 is kept (quantized to 1/63 each), and
/// beyond that the channel saturates at 255; it never wraps.
#[test]
fn eight_bit_channels_keep_overlaps_up_to_four_and_saturate_beyond() {
    let resolve = |v: [u8; 2]| (v[0] as f32 - v[1] as f32) / LEVELS_8BIT;
    // Overlaps summing to 3.5 (the overflow bits in use): exact at whole levels.
    let mut v = [0u8; 2];
    for _ in 0..7 {
        accumulate_8bit(&mut v, 1.0, 0.5); // 0.5 = 31.5 levels, rounded to 32 (ties away)
    }
    assert_eq!(v, [224, 0], "7 × 32 levels in the additive channel");
    assert!((resolve(v) - 224.0 / 63.0).abs() < 1e-6);
    // Subtractive contributions go to the other channel, each quantized on its own.
    for _ in 0..3 {
        accumulate_8bit(&mut v, -1.0, 0.25); // 15.75 → 16 levels
    }
    assert_eq!(v, [224, 48]);
    // Past 255 levels: saturation, not wrap-around (a wrapping add would give 256 − 256 = 0).
    accumulate_8bit(&mut v, 1.0, 0.5);
    assert_eq!(v[0], 255, "the additive channel saturates");
    for _ in 0..10 {
        accumulate_8bit(&mut v, 1.0, 1.0);
    }
    assert_eq!(v, [255, 48], "saturated: further contributions are lost, the channel stays at 255");
    // One contribution above 255/63 saturates too (the f32 → u8 conversion is clamped).
    let mut big = [0u8; 2];
    accumulate_8bit(&mut big, -5.0, 1.0);
    assert_eq!(big, [0, 255]);
}

/// A grate of `k` thin bars (0.02 × 0.8, 0.06 apart) at 1.5 under the 1 × 1 light: both long
/// edges of every bar project across the light from the receivers below, so each pixel there
/// gets 2k wedge contributions, k of each sign of up to 1 each (about k/2 per channel), which
/// mostly cancel (the bars block a small fraction each).
fn grate(k: usize, w: u32, h: u32) -> Scene {
    let mut meshes = vec![ground(3.0)];
    for i in 0..k {
        let x = -0.015 * (k as f32 - 1.0) + 0.03 * i as f32;
        let q = [
            Vec3::new(x - 0.005, 1.5, -0.4),
            Vec3::new(x - 0.005, 1.5, 0.4),
            Vec3::new(x + 0.005, 1.5, 0.4),
            Vec3::new(x + 0.005, 1.5, -0.4),
        ];
        meshes.push(polygon(&q, material(true)));
    }
    scene(meshes, camera(w, h), down_light(LC, 2.0, 1.0))
}

/// Per receiver pixel of `sc`, the largest unquantized channel sum of pass 2 (the additive
/// or the subtractive contributions, in units of 1 = 63 levels) and the number of nonzero
/// contributions: pass 2 run on the CPU's frame context with an f64 accumulator in place of
/// the 8-bit one.
fn channel_sums(sc: &Scene) -> Vec<(f64, u32)> {
    use penumbra::pass2::{Emitter, Exact, LightFrame, build_wedges};
    let l = &sc.lights[0];
    let LightShape::Rect { u, v } = l.shape else { unreachable!() };
    with_context(sc, |ctx| {
        let adj = penumbra::silhouette::adjacency_for(sc);
        let sil = penumbra::silhouette::find(sc, &adj, l.center, ctx.view.eye);
        let quads: Vec<_> = sil.edges.iter().map(|e| penumbra::pass1::ShadowQuad::new(e, l.center)).collect();
        let emitter = Emitter::Rect(LightFrame::rect(l.center, u, v));
        let wedges = build_wedges(&quads, &emitter);
        let mut sums = penumbra::raster::tiles::TiledBuffer::new(ctx.view.width, ctx.view.height, [0.0f64; 3]);
        let add = |s: &mut [f64; 3], w: f32, c: f32| {
            let x = (w * c) as f64;
            s[(x < 0.0) as usize] += x.abs();
            s[2] += (x != 0.0) as u32 as f64;
        };
        penumbra::pass2::render(&wedges, &Exact(emitter, Default::default()), ctx.view, ctx.gbuf, ctx.tile_bounds, &mut sums, add, true);
        let mut out = Vec::new();
        for y in 0..ctx.view.height {
            for x in 0..ctx.view.width {
                let s = sums.get(x, y);
                out.push(if ctx.receiver[(y * ctx.view.width + x) as usize] { (s[0].max(s[1]), s[2] as u32) } else { (0.0, 0) });
            }
        }
        out
    })
}

/// "6 bits of penumbra levels + 2 overflow bits": on a grate whose wedges overlap, the 8-bit
/// V-buffer equals the float one up to its quantization while every channel sum stays within
/// 255 levels (≈ 4.05), sums above 1 included (the overflow bits at work); where a sum passes
/// 4.05 the channel saturates and the 8-bit V is off (the mode's documented limit).
#[test]
fn eight_bit_v_buffer_on_many_overlapping_wedges() {
    let (w, h) = (64u32, 48u32);
    let cap = 255.0 / LEVELS_8BIT as f64;
    for k in [8usize, 16] {
        let sc = grate(k, w, h);
        let run = |bits: u8| render(&sc, &RenderOptions { method: Method::Ssv, vbuffer_bits: bits, ..Default::default() }).unwrap();
        let (f32v, f8) = (run(32), run(8));
        let sums = channel_sums(&sc);
        let (mut ok_worst, mut ratio, mut sat_worst, mut over_one, mut saturated) = (0.0f32, 0.0f32, 0.0f32, 0, 0);
        for (i, (s, n)) in sums.iter().enumerate() {
            if !f32v.receiver[i] {
                continue;
            }
            let d = (f32v.vbuffers[0][i].x - f8.vbuffers[0][i].x).abs();
            if *s <= cap - 0.1 {
                // Each contribution rounds by at most half a level.
                let bound = *n as f32 * 0.5 / LEVELS_8BIT + 1e-5;
                assert!(d <= bound, "{k} bars, pixel {i}: |V8 − V32| {d} over {n} contributions' rounding ({bound})");
                ok_worst = ok_worst.max(d);
                ratio = ratio.max(d / bound);
                over_one += (*s > 1.0) as usize;
            } else if *s > cap + 0.1 {
                sat_worst = sat_worst.max(d);
                saturated += 1;
            }
        }
        let most = sums.iter().map(|s| s.0).fold(0.0, f64::max);
        eprintln!(
            "{k} bars: largest channel sum {most:.2}; {over_one} px with a sum in (1, 3.95]: max |V8 − V32| {ok_worst:.4} \
             ({ratio:.2} of its rounding bound); {saturated} px past 4.15: {sat_worst:.3}"
        );
        // Within the overflow bits the 8-bit V is the float one up to its rounding, asserted per
        // pixel above (measured: max 0.065 at 8 bars, 0.088 at 16, ≤ 0.6 of the bound); a
        // wrapping or 6-bit channel would be off by ≥ 1 wherever a sum passes 1.
        assert!(over_one > 50, "{k} bars: the overflow bits must be exercised ({over_one} px with a channel sum above 1)");
        if k == 16 {
            // Measured: 128 pixels, max error 0.91 (largest sum 6.3).
            assert!(saturated > 50 && sat_worst > 0.5, "16 bars: saturation must show ({saturated} px, max error {sat_worst})");
        } else {
            assert_eq!(saturated, 0, "{k} bars: no channel sum past 4.15");
        }
    }
}

/// Renders `sc` with `opts` in a rayon pool of `threads` (0: the sequential gold path).
fn render_in(sc: &Scene, opts: &RenderOptions, threads: usize) -> Frame {
    if threads == 0 {
        return render(sc, &RenderOptions { sequential: true, ..opts.clone() }).unwrap();
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| render(sc, opts).unwrap())
}

/// "The image is identical for every N" (`--threads N`): accum, ssv-tex, the 8-bit V-buffer and
/// a sphere light (ssv and rt) give the same bits sequentially and in pools of 1, 2 and 3
/// threads (more threads than this machine's cores interleave the tiles differently).
#[test]
fn thread_count_does_not_change_a_bit() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let load = |name: &str| {
        let mut s = penumbra::scene::file::load_scene(&dir.join(name)).unwrap();
        s.camera.width = 80;
        s.camera.height = 60;
        s
    };
    let cases: [(&str, &str, u8); 6] = [
        ("fig18_overlap.toml", "accum:32", 32),
        ("fig6_simple.toml", "ssv-tex:16", 32),
        ("fig6_simple.toml", "ssv-tex:8:nearest", 8),
        ("fig18_overlap.toml", "ssv", 8),
        ("sphere_light.toml", "ssv", 32),
        ("sphere_light.toml", "rt:16", 32),
    ];
    for (name, m, bits) in cases {
        let sc = load(name);
        let opts = RenderOptions { method: Method::parse(m).unwrap(), vbuffer_bits: bits, ..Default::default() };
        let gold = render_in(&sc, &opts, 0);
        assert!(gold.vbuffers[0].iter().any(|v| v.x > 0.01 && v.x < 0.99), "{name} {m}: a penumbra to compare");
        let bits_of =
            |f: &Frame| f.vbuffers.iter().flatten().chain(&f.color).flat_map(|v| v.to_array().map(f32::to_bits)).collect::<Vec<u32>>();
        for t in [1, 2, 3] {
            let f = render_in(&sc, &opts, t);
            assert!(bits_of(&f) == bits_of(&gold), "{name} {m} {bits}-bit: {t} threads differ from the sequential path");
        }
    }
}

/// `--vbuffer-bits 8` on the command line: the V-buffer EXR is the library's 8-bit one (every
/// value a sum of 1/63 levels on the penumbra), not the 32-bit one; another width is an error.
#[test]
fn vbuffer_bits_8_on_the_command_line() {
    let dir = temp_dir("claims-vbits");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/fig6_simple.toml");
    let (w, h) = (64u32, 48u32);
    let exr = |bits: &str| {
        let v = dir.join(format!("v{bits}.exr"));
        // `--method ssv`: the 8-bit V-buffer is ssv's (the default, auto, is ssv-dc:64 at 32 bits).
        let args = [
            "render",
            scene.to_str().unwrap(),
            "--method",
            "ssv",
            "--width",
            "64",
            "--height",
            "48",
            "--vbuffer-bits",
            bits,
            "--vbuffer",
            v.to_str().unwrap(),
            "-q",
            "-o",
        ];
        let o = Command::new(env!("CARGO_BIN_EXE_penumbra")).args(args).arg(dir.join(format!("c{bits}.png"))).output().unwrap();
        assert!(o.status.success(), "--vbuffer-bits {bits}: {}", String::from_utf8_lossy(&o.stderr));
        let (ew, eh, px) = penumbra::output::read_exr_rgb(&v).unwrap();
        assert_eq!((ew, eh), (w, h));
        px
    };
    let (v8, v32) = (exr("8"), exr("32"));
    let mut sc = penumbra::scene::file::load_scene(&scene).unwrap();
    sc.camera.width = w;
    sc.camera.height = h;
    let lib = |bits: u8| render(&sc, &RenderOptions { vbuffer_bits: bits, ..Default::default() }).unwrap().vbuffers[0].clone();
    let (l8, l32) = (lib(8), lib(32));
    // The EXR holds the V-buffer as f32 (measured: the same bits as the library's).
    let worst = |a: &[Vec3], b: &[Vec3]| a.iter().zip(b).map(|(x, y)| (*x - *y).abs().max_element()).fold(0.0f32, f32::max);
    assert_eq!(worst(&v8, &l8), 0.0, "--vbuffer-bits 8 writes the 8-bit V-buffer");
    assert_eq!(worst(&v32, &l32), 0.0, "--vbuffer-bits 32 writes the float V-buffer");
    let d = worst(&v8, &v32);
    assert!(d > 1e-3, "the 8-bit V-buffer differs from the float one (max {d:e})");
    let o = Command::new(env!("CARGO_BIN_EXE_penumbra"))
        .args(["render", "--vbuffer-bits", "7", "-q", "-o"])
        .arg(dir.join("x.png"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && err.contains("--vbuffer-bits") && !err.contains("panicked"), "--vbuffer-bits 7: {err}");
    std::fs::remove_dir_all(&dir).ok();
}
