//! The memory budget before an OBJ is parsed (issue 20): an OBJ's `v` and `f` lines are counted
//! before tobj parses it, and one over `--max-memory` is refused with an error naming the file,
//! the counts and the budget (as a glTF is from its headers, tests/robustness.rs); a file
//! bigger than the whole budget is refused before it is read.

mod common;

use common::temp_dir as tmp;
use std::path::Path;

/// A grid of `n × n` quads (2n² triangles, (n + 1)² vertices) at height 1.
fn grid_obj(n: usize) -> String {
    let mut s = String::new();
    for i in 0..=n {
        for j in 0..=n {
            s += &format!("v {} 1 {}\n", i as f32 / n as f32 - 0.5, j as f32 / n as f32 - 0.5);
        }
    }
    let id = |i: usize, j: usize| i * (n + 1) + j + 1;
    for i in 0..n {
        for j in 0..n {
            s += &format!("f {} {} {} {}\n", id(i, j), id(i, j + 1), id(i + 1, j + 1), id(i + 1, j));
        }
    }
    s
}

const SCENE: &str = "[camera]\neye = [0, 3, 4]\ntarget = [0, 0, 0]\nwidth = 16\nheight = 16\n[[light]]\nkind = \"rect\"\ncenter = [0, 3, 0]\nu = [1, 0, 0]\nv = [0, 0, 1]\n\
[[object]]\nprimitive = \"plane\"\nsize = [4, 4]\ncasts_shadow = false\n[[object]]\nmesh = \"grid.obj\"\n";

fn run(scene: &Path, mib: &str, out: &Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_penumbra"))
        .args(["render", "-q", "--method", "hard", "--max-memory", mib, "-o"])
        .arg(out)
        .arg(scene)
        .output()
        .unwrap()
}

/// 2 × 100² = 20,000 triangles (~2.7 MiB to load, the file 0.3 MiB): refused under 1 MiB by
/// the line count, naming the file, the counts and the budget; rendered under 64 MiB.
#[test]
fn obj_over_the_budget_is_refused_before_it_is_parsed() {
    let d = tmp("counts");
    std::fs::write(d.join("grid.obj"), grid_obj(100)).unwrap();
    let scene = d.join("scene.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let o = run(&scene, "1", &d.join("o.png"));
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("grid.obj") && e.contains("20000 triangles") && e.contains("10201 vertices"), "{e}");
    assert!(e.contains("memory budget of 1 MiB") && e.contains("--max-memory"), "{e}");
    let o = run(&scene, "64", &d.join("o.png"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&d);
}

/// A 2 MiB OBJ (one triangle, then comments) is refused under 1 MiB before it is read.
#[test]
fn obj_bigger_than_the_budget_is_refused_before_it_is_read() {
    let d = tmp("size");
    let text = "v -0.5 1 -0.5\nv 0.5 1 -0.5\nv 0 1 0.5\nf 1 3 2\n".to_string() + &"# padding padding padding padding\n".repeat(64 << 10);
    std::fs::write(d.join("grid.obj"), text).unwrap();
    let scene = d.join("scene.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let o = run(&scene, "1", &d.join("o.png"));
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("grid.obj") && e.contains("2 MiB file") && e.contains("memory budget of 1 MiB"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// The counter itself: faces of k corners count k − 2 triangles; `vt`/`vn` lines, comments and
/// indented lines as OBJ readers take them.
#[test]
fn obj_line_count() {
    let text = b"# c\nv 0 0 0\n  v 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvn 0 0 1\nf 1 2 3\nf 1/1 2/1 4/1 3/1\n\tf 1 2 3 4 2\nfoo\nf\n";
    assert_eq!(penumbra::scene::obj::count_geometry(text), (1 + 2 + 3, 4));
}
