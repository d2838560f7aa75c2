//! make-fire: writes a procedural fire animation (numbered PNG frames) for the video-textured
//! light demo (paper Figure 1). Deterministic: the same arguments give the same files.
//!
//! Usage: `cargo run --release --bin make-fire -- [DIR] [FRAMES] [SIZE]`
//! (defaults: scenes/fire 24 32; `--help` explains).

use clap::Parser;
use std::path::PathBuf;

/// Writes a procedural fire animation as numbered PNG frames (00.png, 01.png, ...) for a
/// video-textured light (the paper's Figure 1). The same arguments give the same files.
#[derive(Parser, Debug)]
#[command(
    name = "make-fire",
    after_help = "Example:\n  cargo run --release --bin make-fire -- scenes/fire 24 32\n      The frames scenes/fire_light.toml plays."
)]
struct Args {
    /// Folder to write the frames into (created if missing).
    #[arg(default_value = "scenes/fire")]
    dir: PathBuf,
    /// Number of frames.
    #[arg(default_value_t = 24, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    frames: u32,
    /// Width and height of each frame in pixels.
    #[arg(default_value_t = 32, value_parser = clap::value_parser!(u32).range(4..=512))]
    size: u32,
}

fn hash(x: i32, y: i32, t: i32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8da6b343) ^ (y as u32).wrapping_mul(0xd8163841) ^ (t as u32).wrapping_mul(0xcb1ab31f);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1e995);
    h ^= h >> 15;
    (h & 0xffff) as f32 / 65535.0
}

/// Smooth value noise.
fn noise(x: f32, y: f32, t: i32) -> f32 {
    let (xi, yi) = (x.floor() as i32, y.floor() as i32);
    let (fx, fy) = (x - xi as f32, y - yi as f32);
    let s = |v: f32| v * v * (3.0 - 2.0 * v);
    let (sx, sy) = (s(fx), s(fy));
    let a = hash(xi, yi, t) + (hash(xi + 1, yi, t) - hash(xi, yi, t)) * sx;
    let b = hash(xi, yi + 1, t) + (hash(xi + 1, yi + 1, t) - hash(xi, yi + 1, t)) * sx;
    a + (b - a) * sy
}

fn main() {
    let Args { dir, frames, size } = Args::parse();
    if let Err(e) = std::fs::create_dir_all(&dir) {
        eprintln!("error: {}: {e}", dir.display());
        std::process::exit(1);
    }
    for k in 0..frames {
        let mut img = image::RgbImage::new(size, size);
        for (x, y, px) in img.enumerate_pixels_mut() {
            // u across, v up from the base of the flame (image bottom).
            let u = (x as f32 + 0.5) / size as f32 * 2.0 - 1.0;
            let v = 1.0 - (y as f32 + 0.5) / size as f32;
            let rise = k as f32 * 0.35;
            let turb = 0.6 * noise(u * 3.0 + 7.0, v * 4.0 - rise, 0) + 0.4 * noise(u * 7.0 + 3.0, v * 9.0 - 2.0 * rise, 1);
            let width = 0.75 * (1.0 - v).powf(0.7) + 0.05;
            let body = (1.0 - (u / width).abs()).max(0.0);
            let heat = (body * (1.15 - v) * (0.55 + 0.9 * turb) - 0.15).clamp(0.0, 1.0);
            let r = (heat * 2.2).min(1.0);
            let g = ((heat - 0.3) * 1.8).clamp(0.0, 1.0);
            let b = ((heat - 0.75) * 3.0).clamp(0.0, 1.0);
            *px = image::Rgb([r, g, b].map(|c| (c * 255.0).round() as u8));
        }
        let path = dir.join(format!("{k:02}.png"));
        if let Err(e) = img.save(&path) {
            eprintln!("error: {}: {e}", path.display());
            std::process::exit(1);
        }
    }
    println!("wrote {frames} frames of {size}x{size} to {}", dir.display());
}
