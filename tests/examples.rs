//! Every example command of `penumbra --help`, `render --help`, `compare --help` and the
//! README's code blocks runs and succeeds (at 32×32, in a scratch folder that sees the repo's
//! `scenes/`). Interactive (`view`) and benchmark (`bench`) commands are left out: they open a
//! window or run for minutes by design. Also: output formats follow the extension, and bad
//! output names fail before any rendering.

#[path = "common/bounded.rs"]
mod bounded;
#[path = "common/skip.rs"]
mod skip;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_penumbra")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("penumbra-examples-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes"), d.join("scenes")).unwrap();
    // The examples' own model: a box `body` on a flat box `base`.
    std::fs::write(d.join("model.obj"), MODEL).unwrap();
    d
}

/// Two boxes as OBJ objects: `body` (a unit cube) on `base` (a 3 × 0.2 × 3 slab).
const MODEL: &str = "o body\nv -0.5 0.2 -0.5\nv 0.5 0.2 -0.5\nv 0.5 1.2 -0.5\nv -0.5 1.2 -0.5\nv -0.5 0.2 0.5\nv 0.5 0.2 0.5\nv 0.5 1.2 0.5\nv -0.5 1.2 0.5\n\
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 4 7 3\nf 4 8 7\nf 1 5 8\nf 1 8 4\nf 2 3 7\nf 2 7 6\n\
o base\nv -1.5 0 -1.5\nv 1.5 0 -1.5\nv 1.5 0.2 -1.5\nv -1.5 0.2 -1.5\nv -1.5 0 1.5\nv 1.5 0 1.5\nv 1.5 0.2 1.5\nv -1.5 0.2 1.5\n\
f 9 11 10\nf 9 12 11\nf 13 14 15\nf 13 15 16\nf 9 10 14\nf 9 14 13\nf 12 15 11\nf 12 16 15\nf 9 13 16\nf 9 16 12\nf 10 11 15\nf 10 15 14\n";

fn help(args: &[&str]) -> String {
    let out = Command::new(bin()).args(args).output().unwrap();
    assert!(out.status.success());
    String::from_utf8(out.stdout).unwrap()
}

/// `penumbra …` commands listed in a help text's examples section (lines starting with it).
fn help_examples(text: &str) -> Vec<String> {
    text.lines().map(str::trim).filter(|l| l.starts_with("penumbra ")).map(|l| l.split("  ").next().unwrap().trim().to_string()).collect()
}

/// Runnable commands of the README's code blocks (synopsis lines with `[…]` are not commands).
fn readme_examples() -> Vec<String> {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let mut out = Vec::new();
    let mut inside = false;
    for l in text.lines() {
        if l.trim_start().starts_with("```") {
            inside = !inside;
            continue;
        }
        let l = l.split(" #").next().unwrap().trim();
        if !inside || l.contains('[') {
            continue;
        }
        if let Some(rest) = l.strip_prefix("cargo run --release -- ") {
            out.push(format!("penumbra {rest}"));
        } else if l.starts_with("penumbra ") {
            out.push(l.to_string());
        }
    }
    out
}

/// Runs one example at 32×32 (replacing or adding --width/--height).
fn run(example: &str, dir: &Path) {
    let mut args: Vec<String> = example.split_whitespace().skip(1).map(String::from).collect();
    let sub = args.first().cloned().unwrap_or_default();
    if matches!(sub.as_str(), "view" | "bench") {
        return;
    }
    if args.iter().all(|a| a != "--help") && matches!(sub.as_str(), "render" | "compare") {
        for flag in ["--width", "--height"] {
            match args.iter().position(|a| a == flag) {
                Some(i) => args[i + 1] = "32".into(),
                None => args.extend([flag.to_string(), "32".into()]),
            }
        }
        if sub == "compare" && !args.iter().any(|a| a == "--runs") {
            args.extend(["--runs".into(), "1".into()]);
        }
    }
    // compare's reference cache goes to the scratch folder, not the user's ~/.cache.
    let out = Command::new(bin()).args(&args).current_dir(dir).env("XDG_CACHE_HOME", dir.join("cache")).output().unwrap();
    assert!(out.status.success(), "example `{example}` (run as {args:?}) failed: {}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn help_and_readme_examples_run() {
    let mut all = help_examples(&help(&["--help"]));
    all.extend(help_examples(&help(&["render", "--help"])));
    all.extend(help_examples(&help(&["compare", "--help"])));
    let readme = readme_examples();
    assert!(readme.len() >= 2, "README examples not found: {readme:?}");
    all.extend(readme);
    assert!(all.len() >= 12, "too few examples found: {all:?}");
    let dir = scratch("all");
    for e in &all {
        run(e, &dir);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn output_format_follows_the_extension() {
    let dir = scratch("formats");
    for (name, magic) in
        [("a.png", &b"\x89PNG"[..]), ("a.jpg", &b"\xFF\xD8\xFF"[..]), ("a.JPEG", &b"\xFF\xD8\xFF"[..]), ("a.exr", &b"\x76\x2f\x31\x01"[..])]
    {
        let out =
            Command::new(bin()).args(["render", "--width", "16", "--height", "16", "-q", "-o", name]).current_dir(&dir).output().unwrap();
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        let bytes = std::fs::read(dir.join(name)).unwrap();
        assert!(bytes.starts_with(magic), "{name} does not start with its format's signature");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_output_names_fail_before_rendering() {
    let dir = scratch("bad");
    for (name, expect) in
        [("a.bmp", "unknown image extension '.bmp'"), ("missing_dir/x.png", "does not exist"), ("noext", "no file extension")]
    {
        // rt:4096 at 512²: minutes if it ran. The check comes first, so this is instant; killed
        // (and failed) after 60 s if it did not.
        let mut cmd = Command::new(bin());
        cmd.args(["render", "--method", "rt:4096", "-o", name]).current_dir(&dir);
        let out = bounded::output_within(&mut cmd, std::time::Duration::from_secs(60));
        assert_eq!(out.status.code(), Some(1), "{name}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expect) && err.contains(name.split('/').next().unwrap()), "{name}: {err}");
    }
    // Usage errors are status 2.
    let out = Command::new(bin()).args(["render", "--method", "foo"]).current_dir(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}

/// What the help says holds: every method `render --method` names renders and is named by
/// `compare --methods` too; the `--backend gpu` coverage `render --help` claims (hard, ssv and
/// ssv-tex, textured and video lights; rt, accum and ssv-dc CPU only) where a GPU adapter is
/// present (lavapipe in CI); bad values exit 2 as the help's last paragraph says.
#[test]
fn help_claims_hold() {
    let render = help(&["render", "--help"]);
    let compare = help(&["compare", "--help"]);
    let para = |text: &str, flag: &str| text.lines().find(|l| l.trim_start().starts_with(flag)).unwrap_or_default().to_string();
    let mut methods: Vec<String> = para(&render, "--method <")
        .split('`')
        .skip(1)
        .step_by(2)
        .map(|m| m.replace(":N", ":4").replace("FILTER", "nearest").replace(":B:F", ":4:4").replace(":K", ":4"))
        .collect();
    // The methods, then `auto` (the default) and what it chooses.
    methods.truncate(methods.iter().position(|m| m == "auto").map_or(methods.len(), |i| i + 1));
    let bases: Vec<&str> = methods.iter().map(|m| m.split(':').next().unwrap()).collect();
    assert_eq!(bases, ["hard", "ssv", "ssv-tex", "ssv-dc", "rt", "accum", "sm", "pcf", "pcss", "auto"], "{methods:?}");
    let compare_methods = para(&compare, "--methods <");
    let dir = scratch("claims");
    for (m, base) in methods.iter().zip(&bases) {
        assert!(*base == "auto" || compare_methods.contains(&format!(" {base}")), "compare --methods help lacks {base}: {compare_methods}");
        let out = Command::new(bin())
            .args(["render", "--method", m, "--width", "16", "--height", "16", "-q", "-o", "x.png"])
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(out.status.success(), "--method {m}: {}", String::from_utf8_lossy(&out.stderr));
    }
    assert!(render.contains("exit with status 2"));
    for bad in [
        &["render", "--width", "0"][..],
        &["render", "--method", "bogus"],
        &["compare", "--methods", "ssv,bogus", "--out", "r"],
        &["view", "--methods", "nope"],
    ] {
        let out = Command::new(bin()).args(bad).current_dir(&dir).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
    let backend = para(&render, "--backend <");
    assert!(backend.contains("hard, ssv and ssv-tex") && backend.contains("textured and video lights"), "{backend}");
    #[cfg(feature = "gpu")]
    if penumbra::gpu::available() {
        let fire = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/fire_light.toml");
        for (m, ok) in [
            ("hard", true),
            ("ssv", true),
            ("ssv-tex:8:nearest", true),
            ("rt:4", false),
            ("accum:4", false),
            ("ssv-dc:4", false),
            ("auto", true),
        ] {
            let args = [
                "render",
                fire.to_str().unwrap(),
                "--backend",
                "gpu",
                "--method",
                m,
                "--width",
                "16",
                "--height",
                "16",
                "--stats",
                "-o",
                "g.png",
            ];
            let out = Command::new(bin()).args(args).env_remove("XDG_RUNTIME_DIR").current_dir(&dir).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.success(), ok, "--backend gpu --method {m} on a video light: {err}");
            // The Vulkan loader's XDG_RUNTIME_DIR complaint is not shown; --stats names the adapter.
            assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
            if ok {
                assert!(String::from_utf8_lossy(&out.stdout).contains("GPU adapter"));
            } else {
                assert!(err.contains("CPU backend only"), "{err}");
            }
        }
    } else {
        skip::no_gpu("the README's GPU claims", "penumbra::gpu::context failed");
    }
    std::fs::remove_dir_all(&dir).ok();
}
