//! What the machine allows a scene: takes the `--max-memory` setting (or the machine's available
//! memory) and a mesh file's counts from its headers, produces the memory budget every stage
//! checks against and the refusal of a file too big to load (before it is read). Below the
//! loaders, so they can refuse early; the whole-render estimate is [`crate::budget`].

use crate::error::{Error, Result};
use std::path::Path;

static MEMORY_BUDGET: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Sets the BVH memory budget for this process (the CLI's `--max-memory`); 0 restores the
/// default ([`default_memory_budget`]).
pub fn set_memory_budget(bytes: u64) {
    MEMORY_BUDGET.store(bytes, std::sync::atomic::Ordering::Relaxed);
}

/// The BVH memory budget: the one set by [`set_memory_budget`], else half the machine's
/// available memory (Linux `/proc/meminfo`), else 16 GiB.
pub fn default_memory_budget() -> u64 {
    let set = MEMORY_BUDGET.load(std::sync::atomic::Ordering::Relaxed);
    if set > 0 {
        return set;
    }
    let avail = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("MemAvailable:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok()));
    avail.map_or(16 << 30, |kb| kb * 1024 / 2)
}

/// Bytes per triangle from a mesh file to a prepared caster: the loader's indices (12), the
/// mesh's indices and welded topology (24), the edge adjacency (tri_edges 24 + ~1.5 edges × 8),
/// and the transient smoothing and edge-grouping buffers of the mesh being built (~72, counted
/// for every mesh: an upper bound).
pub const BYTES_PER_LOADED_TRIANGLE: u64 = 144;
/// Bytes per vertex: loaded position + normal (24), then the mesh's position, normal and a
/// corner split at a crease (~2 × 24), and the weld's hash grid (~16).
pub const BYTES_PER_LOADED_VERTEX: u64 = 88;

/// Refuses a mesh file larger than the whole budget before it is read into memory (OBJ: the
/// loader holds the file's bytes while it parses them).
pub fn check_file_size(path: &Path, bytes: u64) -> Result<()> {
    let budget = default_memory_budget();
    if bytes > budget {
        return Err(Error::invalid_in(
            path,
            format!("{} MiB file, over the memory budget of {} MiB (--max-memory) before it is parsed", bytes >> 20, budget >> 20),
        ));
    }
    Ok(())
}

/// Refuses a mesh file whose geometry would not fit the budget, before it is parsed: `path`'s
/// `triangles` and `vertices` (from its headers, e.g. glTF accessor counts over every node, or
/// an OBJ's `f` and `v` lines).
pub fn check_mesh_file(path: &Path, triangles: u64, vertices: u64) -> Result<()> {
    let need = triangles.saturating_mul(BYTES_PER_LOADED_TRIANGLE).saturating_add(vertices.saturating_mul(BYTES_PER_LOADED_VERTEX));
    let budget = default_memory_budget();
    if need > budget {
        return Err(Error::invalid_in(
            path,
            format!(
                "{triangles} triangles, {vertices} vertices (instances included, if any): about {} MiB to load, over the memory \
                 budget of {} MiB (--max-memory)",
                need >> 20,
                budget >> 20
            ),
        ));
    }
    Ok(())
}
