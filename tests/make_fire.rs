//! The `make-fire` tool: `--help` explains and writes nothing; bad arguments are usage errors;
//! a run writes exactly the frames asked for, deterministically.

use std::process::Command;

fn tool() -> Command {
    Command::new(env!("CARGO_BIN_EXE_make-fire"))
}

#[test]
fn help_explains_and_writes_nothing() {
    let dir = std::env::temp_dir().join(format!("penumbra-fire-help-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = tool().arg("--help").current_dir(&dir).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("Usage") && text.contains("FRAMES") && text.contains("Example"), "{text}");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "--help must not write files");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_arguments_are_usage_errors() {
    for args in [&["dir", "0"][..], &["dir", "ten"], &["dir", "4", "2"]] {
        let out = tool().args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
}

#[test]
fn writes_the_frames_deterministically() {
    let base = std::env::temp_dir().join(format!("penumbra-fire-{}", std::process::id()));
    let (a, b) = (base.join("a"), base.join("b"));
    for d in [&a, &b] {
        let out = tool().arg(d).args(["3", "8"]).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let mut names: Vec<_> = std::fs::read_dir(&a).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    names.sort();
    assert_eq!(names, ["00.png", "01.png", "02.png"]);
    for n in &names {
        assert_eq!(std::fs::read(a.join(n)).unwrap(), std::fs::read(b.join(n)).unwrap(), "{n} differs between runs");
        let img = image::open(a.join(n)).unwrap();
        assert_eq!((img.width(), img.height()), (8, 8));
    }
    std::fs::remove_dir_all(&base).ok();
}
