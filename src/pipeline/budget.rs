//! Whole-render memory budget and time estimate (issue 20): takes a scene and the render
//! options (or, before a mesh file is read, its triangle and vertex counts) and produces the
//! bytes the render will allocate, item by item — the scene's geometry, the edge adjacency,
//! wedges and their tile bins, coverage textures, the ray tracer's BVH, the frame buffers of
//! [`crate::plan`] — and the time of its expensive precomputations; a render or a file over
//! the budget (`--max-memory`, default half the available memory) is refused before anything
//! is allocated, with an error naming the scene and its biggest items.
//!
//! The per-item sizes are the element sizes of the structures (`size_of`), times counts known
//! from the scene; the silhouette count, which depends on the light, is bounded by the edge
//! count (every edge a silhouette edge: a triangle soup). The rates of the time estimate are
//! measured on the project's 2-core VM (AMD EPYC, release build) and stated where they are
//! defined; a slower machine scales them all alike.

use crate::error::{Error, Result};
use crate::pipeline::{Method, RenderOptions};
use crate::scene::Scene;

/// The budget in bytes: `--max-memory` when given, else half the available memory
/// ([`crate::scene::limits::default_memory_budget`], which the option sets).
pub fn memory_budget() -> u64 {
    crate::scene::limits::default_memory_budget()
}

pub use crate::scene::limits::{BYTES_PER_LOADED_TRIANGLE, BYTES_PER_LOADED_VERTEX, check_mesh_file};

/// One estimated item: what, bytes, and seconds of precomputation (0 for a plain buffer).
#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    pub what: String,
    pub bytes: u64,
    pub seconds: f64,
}

/// The estimate of one render.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Estimate {
    pub items: Vec<Item>,
}

impl Estimate {
    pub fn total_bytes(&self) -> u64 {
        self.items.iter().map(|i| i.bytes).fold(0, u64::saturating_add)
    }
    pub fn total_seconds(&self) -> f64 {
        self.items.iter().map(|i| i.seconds).sum()
    }
    /// The `k` biggest items by bytes, biggest first.
    pub fn biggest(&self, k: usize) -> Vec<&Item> {
        let mut v: Vec<&Item> = self.items.iter().collect();
        v.sort_by(|a, b| b.bytes.cmp(&a.bytes).then_with(|| a.what.cmp(&b.what)));
        v.truncate(k);
        v
    }
    /// `Ok` within `budget` bytes, else an error naming the total and the three biggest items.
    pub fn check(&self, budget: u64) -> Result<()> {
        let need = self.total_bytes();
        if need <= budget {
            return Ok(());
        }
        let top: Vec<String> = self.biggest(3).iter().map(|i| format!("\n  {}: {} MiB", i.what, i.bytes >> 20)).collect();
        Err(Error::invalid(format!(
            "the render needs about {} MiB, over the memory budget of {} MiB (--max-memory, default half the available \
             memory); the biggest items:{}",
            need >> 20,
            budget >> 20,
            top.concat()
        )))
    }
}

impl std::fmt::Display for Estimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "memory and time estimate (budget {} MiB)", memory_budget() >> 20)?;
        for i in &self.items {
            let t = if i.seconds > 0.0 { format!("{:>9.2} s", i.seconds) } else { String::new() };
            writeln!(f, "  {:<44} {:>10.2} MB {t}", i.what, i.bytes as f64 / 1e6)?;
        }
        writeln!(f, "  {:<44} {:>10.2} MB {:>9.2} s", "total", self.total_bytes() as f64 / 1e6, self.total_seconds())
    }
}

/// Seconds per caster triangle of the edge adjacency (two counting sorts and a pass over the
/// groups; 8.4M triangles ≈ 2 s on the 2-core VM).
const ADJACENCY_S_PER_TRIANGLE: f64 = 2.5e-7;
/// Seconds per triangle of the ray tracer's BVH build (obvhs PLOC + reinsertion, ~1 µs per
/// triangle on the 2-core VM for ordinary meshes; a fan of long thin triangles is far slower).
const BVH_S_PER_TRIANGLE: f64 = 1.0e-6;
/// Seconds per coverage texture entry (`n⁴` entries, per channel: n = 32 with 3 channels
/// took 0.36 s on the 2-core VM).
const COVERAGE_S_PER_ENTRY: f64 = 1.2e-7;

/// The estimate of rendering `scene` with `opts` (at the camera's size).
pub fn estimate(scene: &Scene, opts: &RenderOptions) -> Estimate {
    use std::mem::size_of;
    let mut items = Vec::new();
    let mut push = |what: String, bytes: u64, seconds: f64| items.push(Item { what, bytes, seconds });
    // The scene itself.
    let geometry: u64 = scene
        .meshes
        .iter()
        .map(|m| (m.positions.len() * 12 + m.normals.len() * 12 + m.uvs.len() * 8 + m.colors.len() * 12 + m.indices.len() * 24) as u64)
        .sum();
    push("scene geometry".into(), geometry, 0.0);
    let casters: Vec<&crate::scene::Mesh> = scene.meshes.iter().filter(|m| m.material.casts_shadow).collect();
    let caster_tris: u64 = casters.iter().map(|m| m.indices.len() as u64).sum();
    // Edges of a caster mesh: at most 3 per triangle, ~1.5 for a closed one; bounded by 3.
    let edges = caster_tris * 3 / 2;
    let shadow_lights = if casters.is_empty() { 0 } else { scene.lights.len() as u64 };
    // As the methods' `Visibility::needs_adjacency` say: the shadow volume methods and accum.
    let needs_adjacency =
        matches!(opts.method, Method::Hard | Method::Ssv | Method::SsvTex { .. } | Method::SsvDc { .. } | Method::Accum { .. });
    if needs_adjacency && shadow_lights > 0 {
        let per_tri = size_of::<[(u32, i8); 3]>() as u64 + 12;
        push("edge adjacency".into(), caster_tris * per_tri + edges * 8, caster_tris as f64 * ADJACENCY_S_PER_TRIANGLE);
    }
    let soft = matches!(opts.method, Method::Ssv | Method::SsvTex { .. } | Method::SsvDc { .. });
    if soft && shadow_lights > 0 {
        // One light's wedges at a time: at most one per edge (a triangle soup); each binned
        // into the tiles of its screen box (counted as 4 tile references of 8 bytes).
        let wedge = size_of::<crate::pass2::wedge::Wedge>() as u64;
        push("wedges and their tile bins (one light, bound)".into(), edges * (wedge + 32), 0.0);
    }
    if matches!(opts.method, Method::Hard | Method::Accum { .. }) && shadow_lights > 0 {
        // Shadow quads of one light's silhouette (bound: every edge), binned likewise.
        push("shadow quads and their tile bins (one light, bound)".into(), edges * (64 + 32), 0.0);
    }
    // Coverage textures: one per distinct (size, texture frame), n⁴ entries × channels f32,
    // kept in a cache of 8 (a video rebuilds one per frame change: counted once here).
    let tex_n = match opts.method {
        Method::SsvTex { n, .. } => Some(n as u64),
        Method::Ssv => Some(32),
        _ => None,
    };
    if let (Some(n), true) = (tex_n, shadow_lights > 0) {
        let mut distinct: Vec<((usize, [u32; 2]), u64)> = Vec::new();
        for l in &scene.lights {
            let tex = l.video.as_ref().and_then(|v| v.frames.first()).or(l.texture.as_ref());
            let untextured_exact = tex.is_none() && matches!(opts.method, Method::Ssv);
            if untextured_exact {
                continue;
            }
            let half = match l.shape {
                crate::scene::LightShape::Rect { u, v } => [(u.length() * 0.5).to_bits(), (v.length() * 0.5).to_bits()],
                _ => [0, 0],
            };
            let key = (tex.map_or(0, |t| std::sync::Arc::as_ptr(t) as usize), half);
            let channels = if tex.is_some() { 3 } else { 1 };
            if !distinct.iter().any(|d| d.0 == key) {
                distinct.push((key, channels));
            }
        }
        if !distinct.is_empty() {
            let kept = distinct.len().min(8) as u64;
            let per = |c: u64| n.pow(4) * 4 * c;
            let bytes = distinct.iter().take(8).map(|d| per(d.1)).sum();
            let seconds = distinct.iter().map(|d| n.pow(4) as f64 * d.1 as f64 * COVERAGE_S_PER_ENTRY).sum();
            push(format!("coverage textures ({} distinct, {kept} kept, {n}^4)", distinct.len()), bytes, seconds);
        }
    }
    // ssv-dc counts its anchors and traces its costly pixels through the same BVH.
    if matches!(opts.method, Method::Rt { .. } | Method::SsvDc { .. }) && shadow_lights > 0 {
        push(
            format!("shadow-ray BVH over {caster_tris} caster triangles"),
            crate::reference::rt::estimated_bytes(caster_tris as usize),
            caster_tris as f64 * BVH_S_PER_TRIANGLE,
        );
    }
    // Frame buffers, as the plan lists them (G-buffer, shading terms, V-buffers per light).
    let cpu = RenderOptions { backend: crate::pipeline::Backend::Cpu, ..opts.clone() };
    let plan = crate::pipeline::plan(scene, &cpu);
    let frame: u64 = plan.buffers.iter().filter(|b| !b.0.contains("coverage texture")).map(|b| b.1).sum();
    push("frame buffers (G-buffer, shading, V-buffers)".into(), frame, 0.0);
    Estimate { items }
}

/// Refuses `scene` with `opts` when its estimate is over the budget.
pub fn check(scene: &Scene, opts: &RenderOptions) -> Result<()> {
    estimate(scene, opts).check(memory_budget())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusal_names_the_biggest_items() {
        let e = Estimate {
            items: vec![
                Item { what: "a".into(), bytes: 3 << 20, seconds: 0.0 },
                Item { what: "b".into(), bytes: 9 << 20, seconds: 1.0 },
                Item { what: "c".into(), bytes: 1 << 20, seconds: 0.0 },
                Item { what: "d".into(), bytes: 5 << 20, seconds: 0.0 },
            ],
        };
        assert_eq!(e.total_bytes(), 18 << 20);
        assert!(e.check(18 << 20).is_ok());
        let msg = e.check(10 << 20).unwrap_err().to_string();
        assert!(msg.contains("18 MiB") && msg.contains("b: 9 MiB\n  d: 5 MiB\n  a: 3 MiB") && !msg.contains("c: 1"), "{msg}");
    }
}
