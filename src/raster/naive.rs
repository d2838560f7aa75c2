//! The depth pass as it was before the fast path (test-only): a straightforward per-triangle
//! setup, binning and in-order depth test, kept as the oracle the fast depth pass must match bit
//! for bit (G-buffer and covered-pixel count).

use super::edge::EdgeFn;
use super::tiles::{Bins, PixelRect, TiledBuffer};
use super::{GBuffer, GPixel, View, clip_near};
use crate::scene::Scene;
use glam::DVec3;
use rayon::prelude::*;

/// A triangle after setup: clipped polygon edges (≤ 4), depth plane, screen rectangle.
#[derive(Clone, Copy, Debug)]
struct RasterTri {
    edges: [EdgeFn; 4],
    n_edges: u8,
    /// `1/t` as an affine function of the pixel coordinates.
    inv_t: EdgeFn,
    rect: PixelRect,
    mesh: u32,
    tri: u32,
}

fn setup_triangle(view: &View, v: [DVec3; 3], mesh: u32, tri: u32) -> Option<RasterTri> {
    // Orientation of the triangle seen from the eye: det[v0, v1, v2] (eye at origin).
    let det = v[0].dot(v[1].cross(v[2]));
    if det == 0.0 || !det.is_finite() {
        return None; // seen edge-on (or degenerate): covers no pixel centre
    }
    let n = (v[1] - v[0]).cross(v[2] - v[0]);
    let k = n.dot(v[0]);
    if k == 0.0 {
        return None;
    }
    let (clipped, m) = clip_near(&v, view.near);
    if m < 3 {
        return None;
    }
    let scratch = &clipped[..m];
    let rays = &view.rays;
    let (mut min_x, mut min_y, mut max_x, mut max_y) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for &p in scratch.iter() {
        let (sx, sy) = rays.project(p);
        min_x = min_x.min(sx);
        max_x = max_x.max(sx);
        min_y = min_y.min(sy);
        max_y = max_y.max(sy);
    }
    let rect = PixelRect::from_screen_bounds(min_x, min_y, max_x, max_y, view.width, view.height)?;
    let mut edges = [EdgeFn::default(); 4];

    for i in 0..m {
        let e = EdgeFn::new(rays, scratch[i], scratch[(i + 1) % m]);
        edges[i] = if det > 0.0 { e } else { e.neg() };
    }
    // 1/t = (n·d)/k with d the pixel ray (d.z = -1, so t is the view depth).
    let inv_t = rays.affine(n / k);
    Some(RasterTri { edges, n_edges: m as u8, inv_t, rect, mesh, tri })
}

/// Calls `f(x, y, 1/t)` for every pixel of `r` whose centre the triangle covers (edge tests
/// with the exact tie rule): the one coverage decision of the depth pass.
#[inline]
fn for_each_covered(t: &RasterTri, r: &PixelRect, mut f: impl FnMut(u32, u32, f32)) {
    let edges = &t.edges[..t.n_edges as usize];
    for y in r.y0..r.y1 {
        let yf = y as f32;
        let mut rows = [0f32; 4];
        for (k, e) in edges.iter().enumerate() {
            rows[k] = e.row(yf);
        }
        let zrow = t.inv_t.row(yf);
        for x in r.x0..r.x1 {
            let xf = x as f32;
            if edges.iter().enumerate().all(|(k, e)| e.inside(e.a * xf + rows[k])) {
                f(x, y, t.inv_t.a * xf + zrow);
            }
        }
    }
}

fn setup_all(scene: &Scene, view: &View, sequential: bool) -> Vec<RasterTri> {
    // Triangle setup, in parallel; `collect` keeps submission order, so bins (and the depth
    // test's tie-breaking) are the same as sequentially.
    let mut tris: Vec<RasterTri> = Vec::with_capacity(scene.triangle_count());
    for (mi, mesh) in scene.meshes.iter().enumerate() {
        let eye_pos: Vec<DVec3> = mesh.positions.par_iter().map(|p| view.to_eye(p.as_dvec3())).collect();
        let setup = |(ti, idx): (usize, &[u32; 3])| setup_triangle(view, idx.map(|i| eye_pos[i as usize]), mi as u32, ti as u32);
        if sequential {
            tris.extend(mesh.indices.iter().enumerate().filter_map(setup));
        } else {
            let v: Vec<RasterTri> = mesh.indices.par_iter().enumerate().filter_map(setup).collect();
            tris.extend(v);
        }
    }
    tris
}

/// Depth pass: rasterizes every triangle of the scene into a [`GBuffer`].
/// Returns the buffer and the number of pixels that passed the edge tests (for `--stats`).
pub fn rasterize(scene: &Scene, view: &View, sequential: bool) -> (GBuffer, u64) {
    let tris = setup_all(scene, view, sequential);
    let mut pixels = TiledBuffer::new(view.width, view.height, GPixel::EMPTY);
    let rects: Vec<Option<PixelRect>> = tris.iter().map(|t| Some(t.rect)).collect();
    let bins = Bins::build(&pixels.grid, &rects);
    let counts: Vec<std::sync::atomic::AtomicU64> = (0..pixels.grid.tile_count()).map(|_| Default::default()).collect();
    pixels.for_each_tile(sequential, |c, tile| {
        let mut covered = 0u64;
        let tile_rect = PixelRect { x0: c.x0, y0: c.y0, x1: c.x1, y1: c.y1 };
        for &ti in &bins.lists[c.index] {
            let t = &tris[ti as usize];
            for_each_covered(t, &t.rect.intersect(&tile_rect), |x, y, inv| {
                covered += 1;
                if !(inv > 0.0) {
                    return;
                }
                let depth = 1.0 / inv;
                let px = &mut tile[c.local(x, y)];
                if depth < px.t {
                    *px = GPixel { t: depth, mesh: t.mesh, tri: t.tri };
                }
            });
        }
        counts[c.index].store(covered, std::sync::atomic::Ordering::Relaxed);
    });
    let covered = counts.iter().map(|c| c.load(std::sync::atomic::Ordering::Relaxed)).sum();
    (GBuffer { width: view.width, height: view.height, pixels }, covered)
}
