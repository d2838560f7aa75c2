//! Depth-pass internals: takes the scene's triangles and the [`View`], produces the tiled
//! G-buffer and the covered-pixel count. Setup runs per vertex (eye position, pixel bounds),
//! then per triangle in parallel chunks; a triangle whose pixel rectangle fits in 8×8 is
//! resolved right there into fragments (covered pixel centre + depth), larger ones are binned
//! into tiles and rasterized tile-parallel. Every value (edge function, `1/t`, depth) is
//! computed with the same operations as the straightforward per-pixel loop
//! ([`for_each_covered`]), and the depth test is order-independent ([`depth_test`]), so the
//! G-buffer is bit-identical to it for any thread count.

// Lane loops index several fixed-size arrays by the lane: the form LLVM vectorizes.
#![allow(clippy::needless_range_loop)]

use super::edge::EdgeFn;
use super::tiles::{PixelRect, TILE, TILE_PIXELS, TileCoord, TileGrid, TiledBuffer};
use super::{GPixel, View, clip_near};
use crate::scene::Scene;
use glam::{DVec3, Vec3};
use rayon::prelude::*;

/// A triangle after setup: clipped polygon edges (≤ 4), depth plane, screen rectangle.
#[derive(Clone, Copy, Debug)]
pub(super) struct RasterTri {
    edges: [EdgeFn; 4],
    n_edges: u8,
    /// `1/t` as an affine function of the pixel coordinates.
    inv_t: EdgeFn,
    rect: PixelRect,
    mesh: u32,
    tri: u32,
}

impl RasterTri {
    #[inline]
    fn edges(&self) -> &[EdgeFn] {
        &self.edges[..self.n_edges as usize]
    }
}

/// The per-vertex half of triangle setup, done once per vertex instead of once per triangle
/// corner (a vertex of a closed mesh is shared by ~6 triangles): the eye-space position and,
/// for a vertex in front of the near plane, its pixel bounds.
#[derive(Clone, Copy, Debug)]
struct SetupVertex {
    p: DVec3,
    /// `[lo(sx), hi(sx), lo(sy), hi(sy)]` as in [`PixelRect::from_screen_bounds`] (image sides
    /// are at most 16384: `u16` keeps the vertex at 32 bytes); [`SetupVertex::BEHIND`] for a
    /// vertex that is not in front of the near plane (one `clip_near` drops) or does not project
    /// to finite coordinates.
    bounds: [u16; 4],
}

/// [`PixelRect::from_screen_bounds`]'s rounding margin (the two must agree; debug builds check
/// every triangle's rectangle against it).
pub(super) const RECT_MARGIN: f64 = 1e-3;

/// `(v - 0.5 - MARGIN).ceil().clamp(0, n) as u32` of [`PixelRect::from_screen_bounds`], without
/// the libm call (x86-64 without SSE4.1 has no rounding instruction): clamping to integer bounds
/// commutes with `ceil`, and on `[0, n]` the cast truncates, which is `floor` there.
#[inline]
pub(super) fn rect_lo(v: f64, n: u32) -> u32 {
    let w = (v - 0.5 - RECT_MARGIN).clamp(0.0, n as f64);
    let i = w as u32; // NaN → 0, as the original's `NaN as u32`
    if (i as f64) < w { i + 1 } else { i }
}

/// `((v - 0.5 + MARGIN).floor() + 1).clamp(0, n) as u32` likewise: the argument clamped to
/// `[-1, n - 1]` gives the same result, and there `floor` is the truncation corrected downwards.
#[inline]
pub(super) fn rect_hi(v: f64, n: u32) -> u32 {
    let w = (v - 0.5 + RECT_MARGIN).clamp(-1.0, n as f64 - 1.0);
    let i = w as i64; // NaN → 0; the original gives floor(NaN) + 1 = NaN → 0 as well
    let f = if (i as f64) > w { i - 1 } else { i };
    if w.is_nan() { 0 } else { (f + 1).clamp(0, n as i64) as u32 }
}

impl SetupVertex {
    const BEHIND: [u16; 4] = [u16::MAX; 4];
    #[inline]
    fn new(view: &View, p: DVec3) -> SetupVertex {
        let mut v = SetupVertex { p, bounds: SetupVertex::BEHIND };
        // The test of `clip_near` (a vertex it keeps). (An image too wide for `u16` bounds —
        // `Scene::validate` allows 16384 — takes the general path for every triangle.)
        let fits = view.width < u16::MAX as u32 && view.height < u16::MAX as u32;
        if fits && -p.z - view.near >= 0.0 {
            let (sx, sy) = view.rays.project(p);
            if sx.is_finite() && sy.is_finite() {
                // `from_screen_bounds` maps the min / max of the corners' screen coordinates
                // through monotone steps (subtract, ceil / floor, clamp, cast): so lo(min of the
                // corners) is the min of the corners' lo, and hi(max) the max of their hi.
                let (w, h) = (view.width, view.height);
                v.bounds = [rect_lo(sx, w), rect_hi(sx, w), rect_lo(sy, h), rect_hi(sy, h)].map(|b| b as u16);
            }
        }
        v
    }
    /// Kept whole by `clip_near`, with a finite projection.
    #[inline]
    fn front(&self) -> bool {
        self.bounds[0] != u16::MAX
    }
}

/// A triangle after setup, before its depth plane: edges (oriented so that inside is positive),
/// rectangle, and the plane `n·p = k` from which `1/t` follows (computed only for triangles that
/// turn out to cover a pixel: it costs three divisions).
#[derive(Clone, Copy, Debug)]
struct TriEdges {
    edges: [EdgeFn; 4],
    n_edges: u8,
    n: DVec3,
    k: f64,
    rect: PixelRect,
}

impl TriEdges {
    #[inline]
    fn inv_t(&self, view: &View) -> EdgeFn {
        // 1/t = (n·d)/k with d the pixel ray (d.z = -1, so t is the view depth).
        view.rays.affine(self.n / self.k)
    }
    #[inline]
    fn finish(&self, view: &View, mesh: u32, tri: u32) -> RasterTri {
        RasterTri { edges: self.edges, n_edges: self.n_edges, inv_t: self.inv_t(view), rect: self.rect, mesh, tri }
    }
}

/// Setup of one triangle from its corners' [`SetupVertex`]: `None` if it covers no pixel centre
/// for certain (edge-on, degenerate, behind the near plane, or no pixel centre in its bounds).
#[inline]
fn setup_triangle(view: &View, v: [&SetupVertex; 3]) -> Option<TriEdges> {
    if !(v[0].front() && v[1].front() && v[2].front()) {
        return setup_triangle_clipped(view, v.map(|v| v.p));
    }
    // Unclipped (the common case): the rectangle first, from the per-vertex bounds, as it is
    // the cheapest rejection.
    let b = |k: usize| (v[0].bounds[k] as u32, v[1].bounds[k] as u32, v[2].bounds[k] as u32);
    let (x0, x1, y0, y1) = (b(0), b(1), b(2), b(3));
    let rect = PixelRect {
        x0: x0.0.min(x0.1).min(x0.2),
        x1: x1.0.max(x1.1).max(x1.2),
        y0: y0.0.min(y0.1).min(y0.2),
        y1: y1.0.max(y1.1).max(y1.2),
    };
    if rect.is_empty() {
        return None;
    }
    let p = v.map(|v| v.p);
    let (det, n, k) = plane(&p)?;
    let rays = &view.rays;
    // The three edges written out (no `% m` in the loop); the same values as the general path.
    let mut edges = [EdgeFn::new(rays, p[0], p[1]), EdgeFn::new(rays, p[1], p[2]), EdgeFn::new(rays, p[2], p[0]), EdgeFn::default()];
    if !(det > 0.0) {
        for e in &mut edges[..3] {
            *e = e.neg();
        }
    }
    #[cfg(debug_assertions)]
    {
        let s = p.map(|p| rays.project(p));
        let r = PixelRect::from_screen_bounds(
            s[0].0.min(s[1].0).min(s[2].0),
            s[0].1.min(s[1].1).min(s[2].1),
            s[0].0.max(s[1].0).max(s[2].0),
            s[0].1.max(s[1].1).max(s[2].1),
            view.width,
            view.height,
        );
        debug_assert_eq!(r, Some(rect), "per-vertex pixel bounds disagree with from_screen_bounds");
    }
    Some(TriEdges { edges, n_edges: 3, n, k, rect })
}

/// Orientation `det[v0, v1, v2]` seen from the eye (at the origin) and the plane `n·p = k`;
/// `None` if the triangle is seen edge-on or degenerate (it covers no pixel centre).
#[inline]
fn plane(v: &[DVec3; 3]) -> Option<(f64, DVec3, f64)> {
    let det = v[0].dot(v[1].cross(v[2]));
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let n = (v[1] - v[0]).cross(v[2] - v[0]);
    let k = n.dot(v[0]);
    if k == 0.0 {
        return None;
    }
    Some((det, n, k))
}

/// Setup of a triangle with a corner behind the near plane (or an unprojectable one): clip, then
/// the rectangle from the clipped polygon's projected corners.
#[cold]
fn setup_triangle_clipped(view: &View, v: [DVec3; 3]) -> Option<TriEdges> {
    let (det, n, k) = plane(&v)?;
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
    Some(TriEdges { edges, n_edges: m as u8, n, k, rect })
}

/// Calls `f(x, y)` for every pixel of `r` whose centre is inside all `edges` (edge tests with
/// the exact tie rule): the reference coverage decision, which [`Lanes`] and [`rect_cover`]
/// reproduce exactly.
#[inline]
fn for_each_inside(edges: &[EdgeFn], r: &PixelRect, mut f: impl FnMut(u32, u32)) {
    for y in r.y0..r.y1 {
        let yf = y as f32;
        let mut rows = [0f32; 4];
        for (k, e) in edges.iter().enumerate() {
            rows[k] = e.row(yf);
        }
        for x in r.x0..r.x1 {
            let xf = x as f32;
            if edges.iter().enumerate().all(|(k, e)| e.inside(e.a * xf + rows[k])) {
                f(x, y);
            }
        }
    }
}

/// Calls `f(x, y, 1/t)` for every pixel of `r` whose centre the triangle covers.
#[inline]
fn for_each_covered(t: &RasterTri, r: &PixelRect, mut f: impl FnMut(u32, u32, f32)) {
    for_each_inside(t.edges(), r, |x, y| f(x, y, t.inv_t.eval(x as f32, y as f32)));
}

/// A row segment of `W` pixel centres from `x0`, for a triangle with three edges: per edge the
/// products `a·x` (which do not depend on the row) and the threshold of the tie rule.
/// [`Lanes::row`] is [`EdgeFn::inside`] on `a·x + row(y)` for all lanes at once, without
/// branches (the fixed-width loops compile to SIMD; each lane does the same IEEE operations as
/// the per-pixel loop).
struct Lanes<const W: usize> {
    ax: [[f32; W]; 3],
    /// `inside(v)` is `v > thr`: `v > 0`, or `v ≥ 0` (= `v > -MIN_SUBNORMAL`: no float lies
    /// strictly between, and -0 passes as 0 does) on the edges that own their ties.
    thr: [f32; 3],
    valid: u32,
}

/// The smallest positive subnormal `f32`.
const MIN_SUBNORMAL: f32 = f32::from_bits(1);

impl<const W: usize> Lanes<W> {
    #[inline]
    fn new(edges: &[EdgeFn; 4], xs: &[f32; W], width: u32) -> Self {
        debug_assert!(width as usize <= W && W <= 32);
        let ax = std::array::from_fn(|k| std::array::from_fn(|i| edges[k].a * xs[i]));
        let thr = std::array::from_fn(|k| {
            let e = &edges[k];
            if e.a > 0.0 || (e.a == 0.0 && e.b > 0.0) { -MIN_SUBNORMAL } else { 0.0 }
        });
        Lanes { ax, thr, valid: lane_mask(width) }
    }
    /// Bit `i` set: the centre of pixel `(x0 + i, y)` is inside the three edges.
    #[inline]
    fn row(&self, edges: &[EdgeFn; 4], yf: f32) -> u32 {
        let mut inside = [u32::MAX; W];
        for k in 0..3 {
            let r = edges[k].row(yf);
            let thr = self.thr[k];
            for i in 0..W {
                inside[i] &= ((self.ax[k][i] + r > thr) as u32).wrapping_neg();
            }
        }
        let mut bits = 0u32;
        for (i, &b) in inside.iter().enumerate() {
            bits |= b & (1 << i);
        }
        bits & self.valid
    }
}

/// The low `width` bits.
#[inline]
fn lane_mask(width: u32) -> u32 {
    if width >= 32 { u32::MAX } else { (1u32 << width) - 1 }
}

/// Pixel centres `x0, x0 + 1, …` as `f32` (exact: image sides are far below 2²⁴).
#[inline]
fn lane_xs<const W: usize>(x0: u32) -> [f32; W] {
    std::array::from_fn(|i| (x0 + i as u32) as f32)
}

/// How an edge-function rectangle test came out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RectCover {
    /// No pixel centre of the rectangle is covered.
    None,
    /// Every pixel centre is covered.
    All,
    /// Some may be: test each pixel.
    Some,
}

/// Exact rectangle test against the triangle's edges. A pixel's edge value is
/// `fl(fl(a·x) + fl(fl(b·y) + c))`: each rounding step is monotone, so over a rectangle it is
/// extreme at a corner, and [`EdgeFn::inside`] is a threshold on it — the corners decide for
/// every pixel exactly as the per-pixel test would. (Non-finite values break monotonicity: then
/// the answer is `Some`.)
#[inline]
fn rect_cover(t: &RasterTri, r: &PixelRect) -> RectCover {
    let (xa, xb) = (r.x0 as f32, (r.x1 - 1) as f32);
    let (ya, yb) = (r.y0 as f32, (r.y1 - 1) as f32);
    let mut all = true;
    for e in t.edges() {
        let (ra, rb) = (e.row(ya), e.row(yb));
        let c = [e.a * xa + ra, e.a * xb + ra, e.a * xa + rb, e.a * xb + rb];
        if !c.iter().all(|v| v.is_finite()) {
            return RectCover::Some;
        }
        let lo = c[0].min(c[1]).min(c[2]).min(c[3]);
        let hi = c[0].max(c[1]).max(c[2]).max(c[3]);
        if !e.inside(hi) {
            return RectCover::None;
        }
        all &= e.inside(lo);
    }
    if all { RectCover::All } else { RectCover::Some }
}

/// The depth test: nearest wins and, on an exact tie, the triangle submitted first (smaller
/// `(mesh, tri)`). That is the minimum of a total order, so the result does not depend on the
/// order fragments arrive in — the same as one in-order pass with a strict `<`, which is what
/// lets small triangles be resolved as precomputed fragments beside the binned ones.
#[inline]
fn depth_test(px: &mut GPixel, depth: f32, mesh: u32, tri: u32) {
    if depth < px.t || (depth == px.t && px.is_hit() && (mesh, tri) < (px.mesh, px.tri)) {
        *px = GPixel { t: depth, mesh, tri };
    }
}

/// What a depth pass stores per pixel: the G-buffer's [`GPixel`] (depth and triangle), or the
/// depth alone (`f32`, +∞ where nothing is hit: a shadow map, [`crate::shadowmap`]).
pub trait DepthPixel: Copy + Send + Sync {
    /// [`depth_test`]: keeps the nearer fragment (for `f32`, the smaller depth: the same `t`
    /// the G-buffer keeps).
    fn test(&mut self, depth: f32, mesh: u32, tri: u32);
}

impl DepthPixel for GPixel {
    #[inline]
    fn test(&mut self, depth: f32, mesh: u32, tri: u32) {
        depth_test(self, depth, mesh, tri)
    }
}

impl DepthPixel for f32 {
    #[inline]
    fn test(&mut self, depth: f32, _: u32, _: u32) {
        if depth < *self {
            *self = depth;
        }
    }
}

/// A covered pixel centre of a small triangle, found at setup: `index` into the tiled buffer
/// (the mesh is the chunk's).
#[derive(Clone, Copy, Debug, Default)]
struct Fragment {
    index: u32,
    t: f32,
    tri: u32,
}

/// Triangles whose pixel rectangle fits in `SMALL`×`SMALL` pixels become fragments at setup
/// (in a 70k-triangle mesh at 512² almost all do; a quarter of them cover no pixel centre and
/// then cost nothing more).
const SMALL: u32 = 8;

/// Triangles set up per parallel task.
const CHUNK: usize = 2048;

/// What the setup of a run of triangles (of one mesh) produced.
#[derive(Default)]
struct SetupOut {
    mesh: u32,
    /// Triangles to bin (rectangle larger than [`SMALL`]²), in submission order.
    tris: Vec<RasterTri>,
    /// The small triangles' covered pixels with a depth in front of the eye, by tile: tile `i`
    /// owns `frags[start[i]..start[i + 1]]` (`start` is empty when there are none).
    frags: Vec<Fragment>,
    start: Vec<u32>,
    /// Pixels of the small triangles that passed the edge tests.
    covered: u64,
}

impl SetupOut {
    #[inline]
    fn tile_frags(&self, i: usize) -> &[Fragment] {
        if self.start.is_empty() { &[] } else { &self.frags[self.start[i] as usize..self.start[i + 1] as usize] }
    }
}

/// Index of pixel (x, y) in a tile-major buffer of `grid` (as [`TiledBuffer::index`]).
#[inline]
fn tiled_index(grid: &TileGrid, x: u32, y: u32) -> u32 {
    let t = (y / TILE as u32) * grid.tiles_x + x / TILE as u32;
    t * TILE_PIXELS as u32 + (y % TILE as u32) * TILE as u32 + x % TILE as u32
}

/// Resolves a small triangle (three edges, rectangle within `W` × [`SMALL`]) into fragments.
#[inline]
fn small_fragments<const W: usize>(view: &View, grid: &TileGrid, t: &TriEdges, tri: u32, out: &mut SetupOut) {
    let r = t.rect;
    let xs = lane_xs::<W>(r.x0);
    let lanes = Lanes::<W>::new(&t.edges, &xs, r.x1 - r.x0);
    let mut masks = [0u32; SMALL as usize];
    let mut any = 0;
    for (j, y) in (r.y0..r.y1).enumerate() {
        masks[j] = lanes.row(&t.edges, y as f32);
        any |= masks[j];
    }
    if any == 0 {
        return; // no pixel centre covered: no depth plane needed
    }
    let inv_t = t.inv_t(view);
    let az: [f32; W] = std::array::from_fn(|i| inv_t.a * xs[i]);
    for (j, y) in (r.y0..r.y1).enumerate() {
        let mut m = masks[j];
        if m == 0 {
            continue;
        }
        out.covered += m.count_ones() as u64;
        let zrow = inv_t.row(y as f32);
        while m != 0 {
            let i = m.trailing_zeros() as usize;
            m &= m - 1;
            // 1/t = a·x + row(y), as `for_each_covered`; > 0 in front of the eye. A depth that
            // overflows to +∞ never passes the depth test, so it is dropped here.
            let inv = az[i] + zrow;
            if inv > 0.0 {
                let depth = 1.0 / inv;
                if depth < f32::INFINITY {
                    out.frags.push(Fragment { index: tiled_index(grid, r.x0 + i as u32, y), t: depth, tri });
                }
            }
        }
    }
}

/// Counting sort of a chunk's fragments by tile (stable).
fn sort_by_tile(out: &mut SetupOut, tiles: usize) {
    if out.frags.is_empty() {
        return;
    }
    let mut start = vec![0u32; tiles + 1];
    for f in &out.frags {
        start[f.index as usize / TILE_PIXELS + 1] += 1;
    }
    for i in 0..tiles {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut sorted = vec![Fragment::default(); out.frags.len()];
    for f in &out.frags {
        let t = f.index as usize / TILE_PIXELS;
        sorted[fill[t] as usize] = *f;
        fill[t] += 1;
    }
    out.frags = sorted;
    out.start = start;
}

/// Sets up every triangle (per-vertex work first, then per triangle; in parallel unless
/// `sequential`). Chunk outputs come back in submission order either way. Without `fragments`
/// every triangle is kept whole in `tris`.
fn setup_chunks(scene: &Scene, view: &View, sequential: bool, fragments: bool) -> Vec<SetupOut> {
    let grid = TileGrid::new(view.width, view.height);
    let mut outs = Vec::new();
    for (mi, mesh) in scene.meshes.iter().enumerate() {
        let mi = mi as u32;
        // A mesh of one chunk (a ground quad) is not worth a parallel region.
        let sequential = sequential || mesh.indices.len() <= CHUNK;
        let vert = |p: &Vec3| SetupVertex::new(view, view.to_eye(p.as_dvec3()));
        let verts: Vec<SetupVertex> =
            if sequential { mesh.positions.iter().map(vert).collect() } else { mesh.positions.par_iter().map(vert).collect() };
        let chunk = |(ci, idx): (usize, &[[u32; 3]])| {
            // Room for about two fragments per triangle: growing the vector would copy it.
            let mut out = SetupOut { mesh: mi, frags: Vec::with_capacity(idx.len() * 2), ..SetupOut::default() };
            for (k, tri) in idx.iter().enumerate() {
                let ti = (ci * CHUNK + k) as u32;
                let Some(t) = setup_triangle(view, tri.map(|i| &verts[i as usize])) else { continue };
                let r = t.rect;
                if fragments && t.n_edges == 3 && r.x1 - r.x0 <= SMALL && r.y1 - r.y0 <= SMALL {
                    if r.x1 - r.x0 <= 4 {
                        small_fragments::<4>(view, &grid, &t, ti, &mut out);
                    } else {
                        small_fragments::<{ SMALL as usize }>(view, &grid, &t, ti, &mut out);
                    }
                } else {
                    out.tris.push(t.finish(view, mi, ti));
                }
            }
            sort_by_tile(&mut out, grid.tile_count());
            out
        };
        if sequential {
            outs.extend(mesh.indices.chunks(CHUNK).enumerate().map(chunk));
        } else {
            let v: Vec<SetupOut> = mesh.indices.par_chunks(CHUNK).enumerate().map(chunk).collect();
            outs.extend(v);
        }
    }
    outs
}

/// Rasterizes a binned triangle into one tile: `r` is its rectangle within the tile. Returns the
/// number of pixel centres covered.
#[inline]
fn raster_in_tile<P: DepthPixel>(t: &RasterTri, r: &PixelRect, c: &TileCoord, tile: &mut [P]) -> u64 {
    const W: usize = TILE;
    let cover = rect_cover(t, r);
    if cover == RectCover::None {
        return 0;
    }
    if cover == RectCover::Some && t.n_edges != 3 {
        // A near-clipped quadrilateral, partly covering the tile: the plain loop.
        let mut covered = 0;
        for_each_covered(t, r, |x, y, inv| {
            covered += 1;
            if inv > 0.0 {
                tile[c.local(x, y)].test(1.0 / inv, t.mesh, t.tri);
            }
        });
        return covered;
    }
    let width = r.x1 - r.x0;
    let xs = lane_xs::<W>(r.x0);
    let lanes = (cover == RectCover::Some).then(|| Lanes::<W>::new(&t.edges, &xs, width));
    let az: [f32; W] = std::array::from_fn(|i| t.inv_t.a * xs[i]);
    let mut covered = 0;
    for y in r.y0..r.y1 {
        let yf = y as f32;
        let mut m = match &lanes {
            Some(l) => l.row(&t.edges, yf),
            None => lane_mask(width),
        };
        if m == 0 {
            continue;
        }
        covered += m.count_ones() as u64;
        let zrow = t.inv_t.row(yf);
        // 1/t = a·x + row(y) and the depth for the whole row at once (SIMD), used where covered.
        let inv: [f32; W] = std::array::from_fn(|i| az[i] + zrow);
        let depth: [f32; W] = std::array::from_fn(|i| 1.0 / inv[i]);
        let row = &mut tile[c.local(r.x0, y)..][..width as usize];
        while m != 0 {
            let i = m.trailing_zeros() as usize;
            m &= m - 1;
            if inv[i] > 0.0 {
                row[i].test(depth[i], t.mesh, t.tri);
            }
        }
    }
    covered
}

/// See [`super::coverage_count`].
pub(super) fn coverage_count(scene: &Scene, view: &View) -> Vec<u32> {
    let mut n = vec![0u32; (view.width * view.height) as usize];
    // No small-triangle fragments: every triangle is kept whole and tested pixel by pixel.
    for out in setup_chunks(scene, view, true, false) {
        for t in out.tris {
            for_each_covered(&t, &t.rect, |x, y, _| n[(y * view.width + x) as usize] += 1);
        }
    }
    n
}

/// See [`super::rasterize`]: the tiled G-buffer and the covered-pixel count.
pub(super) fn rasterize(scene: &Scene, view: &View, sequential: bool) -> (TiledBuffer<GPixel>, u64) {
    let mut pixels = super::filled_tiled_buffer(view.width, view.height, GPixel::EMPTY, sequential);
    let covered = rasterize_into(scene, view, sequential, &mut pixels);
    (pixels, covered)
}

/// [`rasterize`] into a buffer of `view`'s size, already cleared (to [`GPixel::EMPTY`] or +∞):
/// the covered-pixel count.
pub(super) fn rasterize_into<P: DepthPixel>(scene: &Scene, view: &View, sequential: bool, pixels: &mut TiledBuffer<P>) -> u64 {
    let outs = setup_chunks(scene, view, sequential, true);
    let grid = pixels.grid;
    debug_assert_eq!(grid, TileGrid::new(view.width, view.height));
    let tiles = grid.tile_count();
    // Binned triangles by the tiles their rectangle overlaps (a counting sort; each tile's list
    // in submission order), as indices into `tris`.
    let tris: Vec<RasterTri> = outs.iter().flat_map(|o| o.tris.iter().copied()).collect();
    let mut start = vec![0u32; tiles + 1];
    for t in &tris {
        grid.tiles_overlapping(&t.rect).for_each(|i| start[i + 1] += 1);
    }
    for i in 0..tiles {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut bins = vec![0u32; start[tiles] as usize];
    for (ti, t) in tris.iter().enumerate() {
        grid.tiles_overlapping(&t.rect).for_each(|i| {
            bins[fill[i] as usize] = ti as u32;
            fill[i] += 1;
        });
    }
    let counts: Vec<std::sync::atomic::AtomicU64> = (0..tiles).map(|_| Default::default()).collect();
    pixels.for_each_tile(sequential, |c, tile| {
        let mut covered = 0u64;
        let tile_rect = PixelRect { x0: c.x0, y0: c.y0, x1: c.x1, y1: c.y1 };
        for &ti in &bins[start[c.index] as usize..start[c.index + 1] as usize] {
            let t = &tris[ti as usize];
            covered += raster_in_tile(t, &t.rect.intersect(&tile_rect), &c, tile);
        }
        for out in &outs {
            for f in out.tile_frags(c.index) {
                tile[f.index as usize % TILE_PIXELS].test(f.t, out.mesh, f.tri);
            }
        }
        counts[c.index].store(covered, std::sync::atomic::Ordering::Relaxed);
    });
    counts.iter().map(|c| c.load(std::sync::atomic::Ordering::Relaxed)).sum::<u64>() + outs.iter().map(|o| o.covered).sum::<u64>()
}
