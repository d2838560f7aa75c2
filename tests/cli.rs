//! End-to-end tests of the `penumbra` binary: takes command lines, checks exit codes, messages
//! and the files written.

#[path = "common/bounded.rs"]
mod bounded;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn penumbra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_penumbra")).args(args).output().expect("cannot run the penumbra binary")
}

/// A fresh scratch directory for one test.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("penumbra-cli-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn missing_scene_file_exits_1_and_names_it() {
    let dir = scratch("missing");
    let scene = dir.join("no-such-scene.toml");
    let out = penumbra(&["render", p(&scene), "-o", p(&dir.join("x.png"))]);
    assert_eq!(out.status.code(), Some(1), "stderr: {}", stderr(&out));
    let err = stderr(&out);
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains("no-such-scene.toml"), "{err}");
    assert!(!dir.join("x.png").exists());
}

#[test]
fn scene_syntax_error_exits_1_and_names_it() {
    let dir = scratch("syntax");
    let scene = dir.join("broken-scene.toml");
    std::fs::write(&scene, "[camera]\neye = [0, 1, 2\nfov_y = = 40\n").unwrap();
    let out = penumbra(&["render", p(&scene), "-o", p(&dir.join("x.png"))]);
    assert_eq!(out.status.code(), Some(1), "stderr: {}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("broken-scene.toml"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// Bad values are usage errors (status 2, as `render --help` says), named with the flag.
#[test]
fn bad_values_exit_2_with_clear_messages() {
    let dir = scratch("width0");
    let x = dir.join("x.png");
    for (args, expect) in [
        (vec!["render", "--width", "0"], "--width"),
        (vec!["render", "--height", "99999"], "--height"),
        (vec!["compare", "--methods", "ssv,bogus", "--out", p(&dir)], "unknown method 'bogus'"),
        (vec!["compare", "--reference", "rt:0", "--out", p(&dir)], "sample count"),
        (vec!["render", "--eye", "1,2"], "three numbers"),
        (vec!["render", "--light-size", "-1"], "--light-size"),
        (vec!["render", "--orbit", "nan"], "--orbit"),
    ] {
        let mut args = args.clone();
        if args[0] == "render" {
            args.extend(["-o", p(&x)]);
        }
        let out = penumbra(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains(expect) && !err.contains("panicked"), "{args:?}: {err}");
    }
    assert!(!x.exists());
}

/// `--exr` and `--vbuffer` write OpenEXR: another extension is refused before rendering.
#[test]
fn exr_outputs_need_the_exr_extension() {
    let dir = scratch("exrext");
    for flag in ["--exr", "--vbuffer"] {
        let bad = dir.join("v.png");
        // rt:4096 at 512²: minutes if it ran; the check comes first (killed after 60 s if not).
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_penumbra"));
        cmd.args(["render", "--method", "rt:4096", flag, p(&bad), "-o", p(&dir.join("x.png"))]);
        let out = bounded::output_within(&mut cmd, std::time::Duration::from_secs(60));
        assert_eq!(out.status.code(), Some(1), "{flag}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains(flag) && err.contains(".exr") && err.contains("v.png"), "{flag}: {err}");
        assert!(!bad.exists() && !dir.join("x.png").exists());
    }
}

/// `--frames` on a scene without a video light warns that the frames are all the same.
#[test]
fn frames_without_a_video_light_warn() {
    let dir = scratch("framewarn");
    let out = penumbra(&["render", "--frames", "0..2", "--width", "16", "--height", "16", "-o", p(&dir.join("f_%d.png"))]);
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("warning: --frames 0..2") && err.contains("no video-textured light"), "{err}");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/fire_light.toml");
    let out = penumbra(&["render", p(&scene), "--frames", "0..1", "--width", "16", "--height", "16", "-o", p(&dir.join("g_%d.png"))]);
    assert!(out.status.success() && !stderr(&out).contains("warning: --frames"), "{}", stderr(&out));
}

#[test]
fn bogus_method_is_refused_with_a_message() {
    let out = penumbra(&["render", "--method", "bogus"]);
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains("unknown method 'bogus'"), "{err}");
    let out = penumbra(&["render", "--method", "rt:0"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("sample count"), "{}", stderr(&out));
}

/// `--method auto`, the default: ssv-dc:64 on the CPU with the 32-bit V-buffer, ssv where only
/// the soft shadow volume methods run (8-bit V-buffer); `--plan` says which and why, the summary
/// line names it. (Its premise, ssv-dc:64 at or below ssv's error, is tested in tests/dc.rs.)
#[test]
fn auto_method_says_what_it_chose() {
    let dir = scratch("auto");
    let x = dir.join("x.png");
    for (extra, chosen) in [(vec![], "ssv-dc:64"), (vec!["--method", "auto"], "ssv-dc:64"), (vec!["--vbuffer-bits", "8"], "ssv")] {
        let mut args = vec!["render", "--width", "48", "--height", "32", "--plan", "-o", p(&x)];
        args.extend(&extra);
        let out = penumbra(&args);
        assert!(out.status.success(), "{extra:?}: {}", stderr(&out));
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(stdout.contains(&format!("method: auto -> {chosen} (")), "{extra:?}:\n{stdout}");
        assert!(stdout.contains(&format!("(48x32, {chosen}, auto)")), "{extra:?}:\n{stdout}");
    }
    // A method named is rendered as named, with no auto line.
    let out = penumbra(&["render", "--width", "48", "--height", "32", "--plan", "--method", "ssv", "-o", p(&x)]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && !stdout.contains("method: auto") && stdout.contains("(48x32, ssv)"), "{stdout}");
    let out = penumbra(&["render", "--method", "autox"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("or auto"), "{}", stderr(&out));
}

/// `penumbra render --plan | head`: a reader that closes the pipe early ends the process with
/// SIGPIPE's status (141), no panic (`println!` panics on a closed stdout).
#[test]
fn closed_stdout_is_not_a_panic() {
    use std::process::Stdio;
    let dir = scratch("pipe");
    let mut child = Command::new(env!("CARGO_BIN_EXE_penumbra"))
        .args(["render", "--width", "32", "--height", "24", "--plan", "--stats", "-o", p(&dir.join("x.png"))])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(141), "{err}");
}

#[test]
fn render_help_mentions_options() {
    let out = penumbra(&["render", "--help"]);
    assert!(out.status.success(), "stderr: {}", stderr(&out));
    let help = String::from_utf8_lossy(&out.stdout);
    for opt in ["--vbuffer", "--exr", "--threads", "--method", "--stats", "Examples:"] {
        assert!(help.contains(opt), "help lacks {opt}:\n{help}");
    }
    assert!(penumbra(&["--help"]).status.success());
}

/// The default method (auto: ssv-dc:64) and ssv give the same PNG on 1 and 3 threads.
#[test]
fn thread_count_does_not_change_the_image() {
    let dir = scratch("threads");
    let (a, b) = (dir.join("one.png"), dir.join("three.png"));
    for method in ["auto", "ssv"] {
        for (threads, path) in [("1", &a), ("3", &b)] {
            let args = ["render", "--method", method, "--width", "64", "--height", "48", "--threads", threads, "-q", "-o", p(path)];
            let out = penumbra(&args);
            assert!(out.status.success(), "--threads {threads}: {}", stderr(&out));
        }
        let (one, three) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        assert!(!one.is_empty());
        assert!(one == three, "{method}: --threads 1 and --threads 3 PNGs differ");
    }
    let img = image::open(&a).unwrap();
    assert_eq!((img.width(), img.height()), (64, 48));
}

#[test]
fn vbuffer_exr_is_written_in_unit_range() {
    let dir = scratch("vbuffer");
    let (png, exr, v) = (dir.join("c.png"), dir.join("c.exr"), dir.join("v.exr"));
    let out = penumbra(&["render", "--width", "64", "--height", "48", "--stats", "--exr", p(&exr), "--vbuffer", p(&v), "-o", p(&png)]);
    assert!(out.status.success(), "{}", stderr(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("triangles") && stdout.contains("MB") && stdout.contains("ms"), "{stdout}");
    assert!(stdout.contains("c.png"), "{stdout}");
    let (w, h, pixels) = penumbra::output::read_exr_rgb(&v).unwrap();
    assert_eq!((w, h, pixels.len()), (64, 48, 64 * 48));
    for px in &pixels {
        for c in px.to_array() {
            assert!((0.0..=1.0).contains(&c), "V-buffer value {c} outside [0, 1]");
        }
    }
    let (w, h, color) = penumbra::output::read_exr_rgb(&exr).unwrap();
    assert_eq!((w, h), (64, 48));
    assert!(color.iter().all(|c| c.is_finite()));
}

#[test]
fn compare_is_wired() {
    let out = penumbra(&["compare", "--help"]);
    assert!(out.status.success(), "stderr: {}", stderr(&out));
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(help.contains("--reference") && help.contains("--methods"), "{help}");
    let dir = scratch("compare");
    let out = penumbra(&["compare", p(&dir.join("no-such-scene.toml")), "--out", p(&dir.join("r"))]);
    assert_eq!(out.status.code(), Some(1), "stderr: {}", stderr(&out));
    assert!(stderr(&out).contains("no-such-scene.toml"), "{}", stderr(&out));
}

#[test]
fn frames_render_a_video_light_sequence_and_plan_is_printed() {
    let dir = scratch("frames");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/fire_light.toml");
    let out = dir.join("f_%02d.png");
    let o =
        penumbra(&["render", p(&scene), "--frames", "0..3", "--width", "32", "--height", "24", "-o", p(&out), "--plan", "--method", "ssv"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for k in 0..3 {
        assert!(dir.join(format!("f_{k:02}.png")).exists(), "frame {k} missing");
    }
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("coverage texture") && stdout.contains("rebuilt when the video frame changes"), "{stdout}");
    assert!(stdout.contains("3 coverage texture builds"), "{stdout}");
    // An output path without a frame number pattern is refused before anything renders.
    let o = penumbra(&["render", p(&scene), "--frames", "0..2", "-o", p(&dir.join("x.png"))]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("%04d"), "{}", stderr(&o));
}

/// `penumbra bench`: the table lists each method's per-pass times and pass-2 work, the JSON
/// agrees, the plot is written; an unknown scene name is an error.
#[test]
fn bench_writes_table_json_and_plot() {
    let dir = scratch("bench");
    let out = penumbra(&["bench", "--out", p(&dir), "--frames", "1", "--scenes", "default", "--methods", "hard,ssv", "--no-sweeps"]);
    assert!(out.status.success(), "stderr: {}", stderr(&out));
    let md = std::fs::read_to_string(dir.join("bench.md")).unwrap();
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| scene | default")).collect();
    assert_eq!(rows.len(), 2, "{md}");
    // ssv runs pass 2 and evaluates coverage; hard does not run pass 2 at all.
    let cells = |r: &str| r.split('|').map(|c| c.trim().to_string()).collect::<Vec<_>>();
    let (hard, ssv) = (cells(rows[0]), cells(rows[1]));
    assert_eq!((hard[3].as_str(), ssv[3].as_str()), ("hard", "ssv"));
    assert_eq!(hard[11], "–", "{md}");
    assert!(ssv[11].parse::<f64>().unwrap() > 0.0 && ssv[15].parse::<u64>().unwrap() > 100_000, "{md}");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("bench.json")).unwrap()).unwrap();
    assert_eq!(json["rows"][1]["evaluations"].as_u64().unwrap().to_string(), ssv[15]);
    assert!(std::fs::metadata(dir.join("time_vs_work.png")).unwrap().len() > 1000);
    let bad = penumbra(&["bench", "--out", p(&dir), "--scenes", "nope", "--no-sweeps"]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(stderr(&bad).contains("unknown benchmark scene 'nope'"), "{}", stderr(&bad));
}

/// `--kernel scalar` (the gold path) and the default packet kernel give the same image to
/// within one 8-bit level (they differ by rounding only, ≤ 1e-5 in V); a bad value is a usage
/// error naming the choices.
#[test]
fn kernel_option_selects_gold_or_packet_path() {
    let dir = scratch("kernel");
    let (a, b) = (dir.join("packet.png"), dir.join("scalar.png"));
    for (path, k) in [(&a, "packet"), (&b, "scalar")] {
        // `--method ssv`: the kernel is ssv's (the default, auto, is ssv-dc:64 here, which has none).
        let out = penumbra(&["render", "--method", "ssv", "--width", "96", "--height", "64", "--kernel", k, "-q", "-o", p(path)]);
        assert!(out.status.success(), "stderr: {}", stderr(&out));
    }
    let (ia, ib) = (image::open(&a).unwrap().to_rgb8(), image::open(&b).unwrap().to_rgb8());
    let worst = ia.as_raw().iter().zip(ib.as_raw()).map(|(x, y)| (*x as i32 - *y as i32).abs()).max().unwrap();
    assert!(worst <= 1, "max difference {worst} levels");
    let bad = penumbra(&["render", "--kernel", "simd", "-q", "-o", p(&dir.join("x.png"))]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("expected packet or scalar"), "{}", stderr(&bad));
}

/// A second `compare` of the same view takes the reference from the cache (the report says
/// so) with the same error numbers, bit for bit; `--no-cache` renders it again; another
/// reference method is another entry.
#[test]
fn compare_reference_comes_from_the_cache_the_second_time() {
    let dir = scratch("cache");
    let cache = dir.join("cache");
    let run = |out: &str, reference: &str, extra: &[&str]| {
        let mut args = vec!["compare", "--width", "40", "--height", "32", "--reference", reference, "--methods", "hard,ssv", "--runs", "1"];
        args.extend(["--cache-dir", p(&cache)]);
        let out_dir = dir.join(out);
        args.extend(["--out", p(&out_dir)]);
        args.extend(extra);
        let o = penumbra(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out_dir.join("report.json")).unwrap()).unwrap();
        let md = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
        (stderr(&o), json, md)
    };
    let numbers = |j: &serde_json::Value| -> Vec<(serde_json::Value, serde_json::Value)> {
        j["methods"].as_array().unwrap().iter().map(|m| (m["vbuffer"].clone(), m["image"].clone())).collect()
    };
    let (err1, j1, md1) = run("a", "rt:64", &[]);
    assert!(err1.contains("reference rt:64 took") && j1["reference_cached"].is_null() && !md1.contains("cached"), "{err1}");
    let (err2, j2, md2) = run("b", "rt:64", &[]);
    assert!(err2.contains("from the cache") && !err2.contains("took"), "{err2}");
    assert!(j2["reference_cached"].as_str().unwrap().ends_with(".exr") && md2.contains("cached: taken from"), "{md2}");
    assert_eq!(numbers(&j1), numbers(&j2), "errors against the cached reference differ");
    assert_eq!(j1["reference_ms"], j2["reference_ms"]);
    let (err3, j3, _) = run("c", "rt:64", &["--no-cache"]);
    assert!(err3.contains("took") && j3["reference_cached"].is_null(), "{err3}");
    assert_eq!(numbers(&j1), numbers(&j3), "the reference is deterministic");
    let (err4, _, _) = run("d", "rt:32", &[]);
    assert!(err4.contains("reference rt:32 took"), "{err4}");
    assert_eq!(std::fs::read_dir(&cache).unwrap().filter(|e| e.as_ref().unwrap().path().extension().unwrap() == "exr").count(), 2);
}

/// Messages are never cut before their hint: a scene key typo lists every valid key (the last
/// of them included), and the viewer without a display keeps its closing hint.
#[test]
fn messages_keep_their_hints() {
    let dir = scratch("hints");
    let scene = dir.join("typo.toml");
    std::fs::write(&scene, "[camera]\neye = [0, 1, 3]\ntarget = [0, 0, 0]\n[[light]]\nkind = \"sphere\"\ncenter = [0, 3, 0]\nradius = 0.2\n[[object]]\nprimitve = \"box\"\n").unwrap();
    let out = penumbra(&["render", p(&scene), "-o", p(&dir.join("x.png"))]);
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    assert!(err.contains("unknown field `primitve`") && err.contains("`crease_angle`, `fit`, `select`, `drop`, `source`"), "{err}");
    assert!(!err.contains("more bytes") && !err.contains("left out"), "{err}");
    #[cfg(feature = "viewer")]
    {
        let out = Command::new(env!("CARGO_BIN_EXE_penumbra"))
            .args(["view", "--screenshot", p(&dir.join("v.png"))])
            .env_remove("DISPLAY")
            .env_remove("WAYLAND_DISPLAY")
            .env_remove("WAYLAND_SOCKET")
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1));
        let err = stderr(&out);
        assert!(err.trim_end().ends_with("(is a display and a Vulkan or GL driver available?)"), "{err}");
        assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
    }
}
