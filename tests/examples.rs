//! Every example command of `penumbra --help`, `render --help`, `compare --help` and the
//! README's code blocks runs and succeeds (at 32×32, in a scratch folder that sees the repo's
//! `scenes/`). Interactive (`view`) and benchmark (`bench`) commands are left out: they open a
//! window or run for minutes by design. Also: output formats follow the extension, and bad
//! output names fail before any rendering.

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
    d
}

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
        // rt:4096 at 512²: minutes if it ran. The check comes first, so this is instant.
        let out = Command::new(bin()).args(["render", "--method", "rt:4096", "-o", name]).current_dir(&dir).output().unwrap();
        assert_eq!(out.status.code(), Some(1), "{name}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expect) && err.contains(name.split('/').next().unwrap()), "{name}: {err}");
    }
    // Usage errors are status 2.
    let out = Command::new(bin()).args(["render", "--method", "foo"]).current_dir(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}
