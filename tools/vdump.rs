//! Refactoring check (a developer tool, `cargo run --release --features gpu --example vdump`):
//! takes every shipped scene (`scenes/*.toml`; those whose assets are missing are skipped),
//! produces one file per (scene, method, rect kernel, V-buffer bits, backend) holding the raw
//! f32 bits of every light's V-buffer and of the image, at 96×72 and 0.35 s into the animation
//! (a video light's second frame). Run it before and after a change that must not change a
//! pixel, then compare the two folders:
//!
//! ```sh
//! cargo run --release --features gpu --example vdump -- /tmp/before      # CPU backend
//! cargo run --release --features gpu --example vdump -- /tmp/before gpu  # GPU backend
//! # ... change the code, dump to /tmp/after the same way, then:
//! cargo run --release --features gpu --example vdump -- --compare /tmp/before /tmp/after
//! ```
//!
//! A method a scene does not support is written as its error message, so an error that appears
//! or disappears is a difference too.

use penumbra::pass2::Kernel;
use penumbra::pipeline::{Backend, Method, RenderOptions, Renderer};
use std::path::{Path, PathBuf};

const METHODS: [&str; 8] = ["hard", "ssv", "ssv-tex:32:quad", "ssv-tex:16:nearest", "ssv-tex:8:bilinear", "ssv-dc:16", "rt:8", "accum:4"];

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.iter().map(String::as_str).collect::<Vec<_>>()[..] {
        ["--compare", a, b] => std::process::exit(compare(Path::new(a), Path::new(b))),
        [out] => dump(Path::new(out), Backend::Cpu),
        [out, "gpu"] => dump(Path::new(out), Backend::Gpu),
        _ => {
            eprintln!("usage: vdump OUT_DIR [gpu] | vdump --compare DIR_A DIR_B");
            std::process::exit(2);
        }
    }
}

/// The cases of one method: (rect kernel, V-buffer bits) as the method accepts them.
fn variants(method: &Method, backend: Backend) -> Vec<(Kernel, u8)> {
    let volume = matches!(method, Method::Ssv | Method::SsvTex { .. });
    if backend == Backend::Gpu && !volume && *method != Method::Hard {
        return Vec::new();
    }
    let kernels: &[Kernel] = if volume { &[Kernel::Packet, Kernel::Scalar] } else { &[Kernel::Packet] };
    let bits: &[u8] = if volume { &[32, 8] } else { &[32] };
    kernels.iter().flat_map(|&k| bits.iter().map(move |&b| (k, b))).collect()
}

fn dump(out: &Path, backend: Backend) {
    std::fs::create_dir_all(out).expect("output folder");
    let mut scenes: Vec<PathBuf> = std::fs::read_dir("scenes")
        .expect("run from the repository root")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    scenes.sort();
    for s in &scenes {
        let scene = match penumbra::scene::file::load_scene(s) {
            Ok(sc) => sc,
            Err(e) => {
                eprintln!("skipped {}: {e}", s.display());
                continue;
            }
        };
        let r = Renderer::new(&scene).expect("a loaded scene is valid");
        let mut p = r.params();
        (p.camera.width, p.camera.height, p.time) = (96, 72, 0.35);
        let name = s.file_stem().unwrap_or_default().to_string_lossy().to_string();
        for m in METHODS {
            let method = Method::parse(m).expect("a valid method");
            for (kernel, bits) in variants(&method, backend) {
                let opts = RenderOptions { method: method.clone(), vbuffer_bits: bits, kernel, backend, ..Default::default() };
                let key = format!("{name}__{m}__{kernel:?}__{bits}__{}", backend.label()).replace(':', "_");
                let bytes = match r.render(&p, &opts) {
                    Ok(f) => f
                        .vbuffers
                        .iter()
                        .flatten()
                        .chain(&f.color)
                        .flat_map(|v| v.to_array())
                        .flat_map(|c| c.to_bits().to_le_bytes())
                        .collect(),
                    Err(e) => format!("ERR {e}").into_bytes(),
                };
                std::fs::write(out.join(key), bytes).expect("write a dump");
            }
        }
        eprintln!("{name}: done");
    }
}

/// Prints the files that differ or exist in one folder only; exit status 1 if any.
fn compare(a: &Path, b: &Path) -> i32 {
    let names = |d: &Path| -> Option<std::collections::BTreeSet<String>> {
        let set: std::collections::BTreeSet<String> =
            std::fs::read_dir(d).ok()?.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().to_string()).collect();
        (!set.is_empty()).then_some(set)
    };
    // A mistyped or empty folder is an error, not "0 differ".
    let (Some(na), Some(nb)) = (names(a), names(b)) else {
        eprintln!("error: {} or {} is not a folder of dumps", a.display(), b.display());
        return 2;
    };
    let mut bad = 0;
    for n in na.union(&nb) {
        match (std::fs::read(a.join(n)), std::fs::read(b.join(n))) {
            (Ok(x), Ok(y)) if x == y => {}
            (Ok(_), Ok(_)) => {
                println!("differs: {n}");
                bad += 1;
            }
            _ => {
                println!("in one folder only: {n}");
                bad += 1;
            }
        }
    }
    println!("{} compared, {bad} differ", na.union(&nb).count());
    (bad > 0) as i32
}
