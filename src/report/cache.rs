//! The reference cache of `penumbra compare`: takes a prepared scene, the reference method and
//! the anti-aliasing, produces a key — a 128-bit hash of everything the reference image depends
//! on — and stores or finds the reference's per-pixel data under it, so that a second compare
//! of the same view skips the reference render (rt:4096 is most of a compare's time).
//!
//! Hashed: every mesh's positions, normals, indices, welded topology, texture coordinates,
//! vertex colours and material (base colour texture texels included), every light (shape,
//! colour, texture and video frames), the camera (eye, target, up, field of view, size, near),
//! ambient and background, the method's label and the AA factor, [`REFERENCE_VERSION`] and the
//! source text of the rendering code ([`CODE`]: any edit to it is a new key). Stored per key:
//! `KEY.exr` (linear float32 RGB: R = the first light's V-buffer channel mean, G = receiver mask
//! 0/1, B = final image luminance: exactly what the report reads, f32 round trip exact) and
//! `KEY.json` (label, size, time taken). Folder: `--cache-dir`, else `$XDG_CACHE_HOME/penumbra`,
//! else `$HOME/.cache/penumbra`, else `.penumbra-cache` in the output folder.

use crate::error::{Error, Result};
use crate::scene::Scene;
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Bumped by hand when the meaning of the stored data changes (the source hash covers code).
pub const REFERENCE_VERSION: u32 = 1;

/// The source of the code a reference image depends on: rasterization, shading, the
/// reference methods, shadow passes and the scene model.
pub const CODE: &[&str] = &[
    include_str!("../pipeline/mod.rs"),
    include_str!("../visibility.rs"),
    include_str!("../reference/mod.rs"),
    include_str!("../reference/rt.rs"),
    include_str!("../reference/tree.rs"),
    include_str!("../reference/accum.rs"),
    include_str!("../reference/sampling.rs"),
    include_str!("../reference/analytic.rs"),
    include_str!("../raster/mod.rs"),
    include_str!("../raster/depth.rs"),
    include_str!("../raster/edge.rs"),
    include_str!("../raster/rows.rs"),
    include_str!("../raster/tiles.rs"),
    include_str!("../shading/mod.rs"),
    include_str!("../emitters/mod.rs"),
    include_str!("../resolve/mod.rs"),
    include_str!("../scene/mod.rs"),
    include_str!("../scene/texture.rs"),
    include_str!("../scene/origin.rs"),
    include_str!("../silhouette/mod.rs"),
    include_str!("../volumes/mod.rs"),
    include_str!("../volumes/cpu.rs"),
    include_str!("../pass1/mod.rs"),
    include_str!("../pass2/mod.rs"),
    include_str!("../pass2/wedge.rs"),
    include_str!("../coverage/mod.rs"),
    include_str!("../coverage/light.rs"),
    include_str!("../coverage/packet.rs"),
    include_str!("../coverage/texture.rs"),
    include_str!("../dc/mod.rs"),
    include_str!("../dc/anchor.rs"),
    include_str!("../metrics/mod.rs"),
];

/// A 128-bit hash of 8-byte words: two multiply–xorshift lanes (not cryptographic; stable
/// across Rust releases and platforms, unlike `std`'s `DefaultHasher`).
struct KeyHasher([u64; 2], u64);

impl KeyHasher {
    fn new() -> KeyHasher {
        KeyHasher([0xcbf2_9ce4_8422_2325, 0x6c62_272e_07bb_0142], 0)
    }
    fn word(&mut self, w: u64) {
        const P: [u64; 2] = [0x0000_0100_0000_01b3, 0x9e37_79b9_7f4a_7c15];
        for (h, p) in self.0.iter_mut().zip(P) {
            *h = (*h ^ w).wrapping_mul(p);
            *h ^= *h >> 29;
        }
        self.1 += 1;
    }
    fn bytes(&mut self, b: &[u8]) {
        self.word(b.len() as u64);
        let mut chunks = b.chunks_exact(8);
        for c in &mut chunks {
            self.word(u64::from_le_bytes(c.try_into().unwrap_or_default()));
        }
        let mut last = [0u8; 8];
        last[..chunks.remainder().len()].copy_from_slice(chunks.remainder());
        self.word(u64::from_le_bytes(last));
    }
    fn f32s(&mut self, v: &[f32]) {
        self.word(v.len() as u64);
        for pair in v.chunks(2) {
            let hi = pair.get(1).map_or(0, |x| x.to_bits() as u64);
            self.word(pair[0].to_bits() as u64 | hi << 32);
        }
    }
    fn vec3s(&mut self, v: &[Vec3]) {
        self.f32s(flat(v).as_slice());
    }
    fn u32s(&mut self, v: &[[u32; 3]]) {
        self.word(v.len() as u64);
        for t in v {
            self.word(t[0] as u64 | (t[1] as u64) << 32);
            self.word(t[2] as u64);
        }
    }
    fn text(&mut self, s: &str) {
        self.bytes(s.as_bytes());
    }
    fn finish(&self) -> String {
        format!("{:016x}{:016x}", self.0[0] ^ self.1, self.0[1])
    }
}

fn flat(v: &[Vec3]) -> Vec<f32> {
    v.iter().flat_map(|p| p.to_array()).collect()
}

/// The cache key of `label` (the reference method) rendered with `aa`×`aa` samples on `scene`.
pub fn key(scene: &Scene, label: &str, aa: u32) -> String {
    let mut h = KeyHasher::new();
    h.word(REFERENCE_VERSION as u64);
    for src in CODE {
        h.text(src);
    }
    h.text(label);
    h.word(aa as u64);
    let c = &scene.camera;
    h.vec3s(&[c.eye, c.target, c.up]);
    h.f32s(&[c.fov_y, c.near]);
    h.word(c.width as u64 | (c.height as u64) << 32);
    h.vec3s(&[scene.ambient, scene.background]);
    h.word(scene.meshes.len() as u64);
    for m in scene.meshes.iter() {
        h.vec3s(&m.positions);
        h.vec3s(&m.normals);
        h.u32s(&m.indices);
        h.u32s(&m.topology);
        h.f32s(&m.uvs.iter().flat_map(|u| u.to_array()).collect::<Vec<_>>());
        h.vec3s(&m.colors);
        let mat = &m.material;
        h.vec3s(&[mat.base_color]);
        h.f32s(&[mat.specular, mat.shininess]);
        h.word(mat.casts_shadow as u64 | (mat.two_sided as u64) << 1);
        match &mat.base_color_texture {
            None => h.word(0),
            Some(t) => {
                h.text(&format!("{} {} {:?} {:?} {:?} {}", t.width, t.height, t.wrap_s, t.wrap_t, t.filter, t.mips.len()));
                h.bytes(&t.texels.iter().flatten().copied().collect::<Vec<u8>>());
            }
        }
    }
    h.word(scene.lights.len() as u64);
    for l in &scene.lights {
        h.text(&format!("{:?}", l.shape));
        h.vec3s(&[l.center, l.color]);
        h.f32s(&[l.intensity]);
        h.word(l.visible as u64);
        let frames = l.video.as_ref().map(|v| (v.fps, &v.frames[..]));
        let textures = l.texture.iter().chain(frames.map_or(&[][..], |f| f.1));
        for t in textures {
            h.word(t.width as u64 | (t.height as u64) << 32);
            h.vec3s(&t.texels);
        }
        h.f32s(&[frames.map_or(0.0, |f| f.0)]);
    }
    h.finish()
}

/// What `KEY.json` records beside the pixels.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Entry {
    pub reference: String,
    pub width: u32,
    pub height: u32,
    pub aa: u32,
    /// Time the reference took when it was rendered (ms), and its one-off setup.
    pub reference_ms: f64,
    pub setup_ms: Option<f64>,
}

/// The reference data compare needs, per pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct Pixels {
    /// First light's V-buffer, channel mean.
    pub v: Vec<f32>,
    /// Receiver pixels.
    pub mask: Vec<bool>,
    /// Final image luminance.
    pub lum: Vec<f32>,
}

/// The cache folder: `explicit`, else `$XDG_CACHE_HOME/penumbra`, else `$HOME/.cache/penumbra`,
/// else `.penumbra-cache` in `out`.
pub fn folder(explicit: Option<&Path>, out: &Path) -> PathBuf {
    if let Some(d) = explicit {
        return d.to_path_buf();
    }
    let env = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty()).map(PathBuf::from);
    env("XDG_CACHE_HOME")
        .map(|d| d.join("penumbra"))
        .or_else(|| env("HOME").map(|h| h.join(".cache/penumbra")))
        .unwrap_or_else(|| out.join(".penumbra-cache"))
}

/// The entry stored under `key` in `dir`, if there is a complete one of the right size.
pub fn load(dir: &Path, key: &str, width: u32, height: u32) -> Option<(Entry, Pixels)> {
    let text = std::fs::read_to_string(dir.join(format!("{key}.json"))).ok()?;
    let entry: Entry = serde_json::from_str(&text).ok()?;
    let (w, h, px) = crate::output::read_exr_rgb(&dir.join(format!("{key}.exr"))).ok()?;
    if (w, h, entry.width, entry.height) != (width, height, width, height) || px.len() != (w * h) as usize {
        return None;
    }
    let pixels =
        Pixels { v: px.iter().map(|p| p.x).collect(), mask: px.iter().map(|p| p.y > 0.5).collect(), lum: px.iter().map(|p| p.z).collect() };
    Some((entry, pixels))
}

/// Stores an entry under `key` in `dir` (created if missing): the EXR first, then the JSON
/// (written to a temporary name and renamed, so a reader sees a whole entry or none).
pub fn store(dir: &Path, key: &str, entry: &Entry, p: &Pixels) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let px: Vec<Vec3> = p.v.iter().zip(&p.mask).zip(&p.lum).map(|((&v, &m), &l)| Vec3::new(v, if m { 1.0 } else { 0.0 }, l)).collect();
    let exr = dir.join(format!("{key}.exr"));
    crate::output::write_exr(&exr, entry.width, entry.height, &px)?;
    let json = dir.join(format!("{key}.json"));
    let tmp = dir.join(format!("{key}.json.tmp{}", std::process::id()));
    let text = serde_json::to_string_pretty(entry).map_err(|e| Error::invalid(format!("cannot serialize the cache entry: {e}")))?;
    std::fs::write(&tmp, text + "\n").map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, &json).map_err(|e| Error::io(&json, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_changes_with_what_the_reference_depends_on() {
        let s = crate::scene::file::default_scene();
        let k = key(&s, "rt:64", 1);
        assert_eq!(k.len(), 32);
        assert_eq!(k, key(&s.clone(), "rt:64", 1), "the key is deterministic");
        assert_ne!(k, key(&s, "rt:65", 1));
        assert_ne!(k, key(&s, "rt:64", 2));
        let mut c = s.clone();
        c.camera.width += 1;
        assert_ne!(k, key(&c, "rt:64", 1));
        let mut l = s.clone();
        l.lights[0].center.x += 1e-6;
        assert_ne!(k, key(&l, "rt:64", 1));
        let mut m = s.clone();
        let mut meshes = (*m.meshes).clone();
        meshes[0].positions[0].y = -meshes[0].positions[0].y - 1.0;
        m.meshes = meshes.into();
        assert_ne!(k, key(&m, "rt:64", 1));
    }

    #[test]
    fn entries_round_trip_exactly() {
        let dir = std::env::temp_dir().join(format!("penumbra-cache-test-{}", std::process::id()));
        let (w, h) = (7u32, 3u32);
        let n = (w * h) as usize;
        let p = Pixels {
            v: (0..n).map(|i| (i as f32 * 0.37).sin().abs()).collect(),
            mask: (0..n).map(|i| i % 3 != 0).collect(),
            lum: (0..n).map(|i| 1.0 / (i as f32 + 3.0)).collect(),
        };
        let e = Entry { reference: "rt:16".into(), width: w, height: h, aa: 1, reference_ms: 12.5, setup_ms: Some(1.0) };
        store(&dir, "abc", &e, &p).unwrap();
        let (e2, p2) = load(&dir, "abc", w, h).unwrap();
        assert_eq!((e2, p2), (e, p));
        assert!(load(&dir, "abc", w + 1, h).is_none(), "a different size is a miss");
        assert!(load(&dir, "abd", w, h).is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
