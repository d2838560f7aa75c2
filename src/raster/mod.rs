//! Depth pass (the eye view): takes a [`Scene`] and its camera, produces the [`GBuffer`] — per
//! pixel the ray distance `t` of the nearest surface and which triangle it is — from which every
//! later stage gets the receiver point `p = eye + t·d(x, y)` (paper §3.2: "p = (x, y, z), where z
//! is the Z-buffer value"). Triangles are clipped against the near plane, binned into
//! [`tiles::TILE`]² tiles and rasterized tile-parallel with exact top-left-style ties
//! ([`edge::EdgeFn::inside`]); depth is perspective-correct (`1/t` is affine in screen space).

pub mod edge;
pub mod tiles;

#[cfg(test)]
mod naive;

use crate::scene::{Camera, Scene};
use edge::{EdgeFn, PixelRays};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use tiles::{PixelRect, TILE, TILE_PIXELS, TileGrid, TiledBuffer};

/// The camera as the rasterizer uses it: eye-space basis and pixel ray mapping.
#[derive(Clone, Copy, Debug)]
pub struct View {
    pub eye: Vec3,
    pub width: u32,
    pub height: u32,
    pub right: DVec3,
    pub up: DVec3,
    pub forward: DVec3,
    pub near: f64,
    pub rays: PixelRays,
    eye_d: DVec3,
}

impl View {
    pub fn new(c: &Camera) -> View {
        let eye_d = c.eye.as_dvec3();
        let forward = (c.target.as_dvec3() - eye_d).normalize();
        let right = forward.cross(c.up.as_dvec3()).normalize();
        let up = right.cross(forward);
        View {
            eye: c.eye,
            width: c.width,
            height: c.height,
            right,
            up,
            forward,
            near: c.near as f64,
            rays: PixelRays::new(c.width, c.height, c.fov_y),
            eye_d,
        }
    }
    /// Eye-space position of a world point (eye at the origin, looking down -z).
    #[inline]
    pub fn to_eye(&self, p: DVec3) -> DVec3 {
        let q = p - self.eye_d;
        DVec3::new(q.dot(self.right), q.dot(self.up), -q.dot(self.forward))
    }
    /// Eye-space direction of a world direction.
    #[inline]
    pub fn dir_to_eye(&self, d: DVec3) -> DVec3 {
        DVec3::new(d.dot(self.right), d.dot(self.up), -d.dot(self.forward))
    }
    /// World-space ray direction through the centre of pixel (x, y), scaled so that its
    /// component along the view direction is 1: `p = eye + t·ray_dir` with `t` = view depth.
    #[inline]
    pub fn ray_dir(&self, x: u32, y: u32) -> Vec3 {
        let d = self.rays.dir(x as f64, y as f64);
        (self.right * d.x + self.up * d.y + self.forward).as_vec3()
    }
}

/// What the depth pass stores per pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GPixel {
    /// View depth (ray parameter along [`View::ray_dir`]); +∞ where nothing was hit.
    pub t: f32,
    pub mesh: u32,
    pub tri: u32,
}

impl GPixel {
    pub const EMPTY: GPixel = GPixel { t: f32::INFINITY, mesh: u32::MAX, tri: u32::MAX };
    #[inline]
    pub fn is_hit(&self) -> bool {
        self.mesh != u32::MAX
    }
}

/// Which triangle a pixel sees, and how far.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub mesh: u32,
    pub tri: u32,
    pub t: f32,
}

/// The eye-view buffer the shadow passes read (depth + triangle id).
#[derive(Clone, Debug)]
pub struct GBuffer {
    pub width: u32,
    pub height: u32,
    pub pixels: TiledBuffer<GPixel>,
}

impl GBuffer {
    pub fn hit(&self, x: u32, y: u32) -> Option<Hit> {
        let g = self.pixels.get(x, y);
        g.is_hit().then_some(Hit { mesh: g.mesh, tri: g.tri, t: g.t })
    }
    /// The receiver point p of pixel (x, y), exactly as every shadow pass computes it.
    #[inline]
    pub fn point(&self, view: &View, x: u32, y: u32) -> Option<Vec3> {
        let g = self.pixels.get(x, y);
        g.is_hit().then(|| receiver_point(view, x, y, g.t))
    }
    /// Row-major receiver mask.
    pub fn receiver_mask(&self) -> Vec<bool> {
        self.pixels.to_row_major().iter().map(|g| g.is_hit()).collect()
    }
    /// Bounds of all receiver points in view (`None` if nothing is hit).
    pub fn receiver_bounds(&self, view: &View) -> Option<crate::scene::Aabb> {
        union_of(&self.tile_bounds(view))
    }
    /// Per tile, the bounds of its receiver points (`None` for a tile that sees no surface):
    /// the shadow passes' analogue of a hierarchical depth buffer.
    pub fn tile_bounds(&self, view: &View) -> Vec<Option<crate::scene::Aabb>> {
        let grid = self.pixels.grid;
        (0..grid.tile_count())
            .into_par_iter()
            .map(|i| {
                let c = grid.coord(i);
                let tile = self.pixels.tile(i);
                let mut b = crate::scene::Aabb::EMPTY;
                for y in c.y0..c.y1 {
                    for x in c.x0..c.x1 {
                        let g = tile[c.local(x, y)];
                        if g.is_hit() {
                            let p = receiver_point(view, x, y, g.t);
                            b = b.union(crate::scene::Aabb { min: p, max: p });
                        }
                    }
                }
                (!b.is_empty()).then_some(b)
            })
            .collect()
    }
}

/// Union of per-tile receiver bounds (`None` if no tile sees a surface).
pub fn union_of(tile_bounds: &[Option<crate::scene::Aabb>]) -> Option<crate::scene::Aabb> {
    let b = tile_bounds.iter().flatten().fold(crate::scene::Aabb::EMPTY, |a, b| a.union(*b));
    (!b.is_empty()).then_some(b)
}

/// `p = eye + t·d(x, y)`, the one definition of the receiver point.
#[inline]
pub fn receiver_point(view: &View, x: u32, y: u32, t: f32) -> Vec3 {
    view.eye + view.ray_dir(x, y) * t
}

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

impl RasterTri {
    #[inline]
    fn edges(&self) -> &[EdgeFn] {
        &self.edges[..self.n_edges as usize]
    }
}

/// Clips a convex eye-space polygon against `z <= -near`. The new vertex on an edge is always
/// computed from the inside vertex towards the outside one, so the two triangles sharing an edge
/// produce bit-identical clip vertices (no cracks).
pub fn clip_near(poly: &[DVec3; 3], near: f64) -> ([DVec3; 4], usize) {
    let mut out = [DVec3::ZERO; 4];
    let mut m = 0;
    let n = poly.len();
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        let da = -a.z - near;
        let db = -b.z - near;
        if da >= 0.0 {
            out[m] = a;
            m += 1;
        }
        if (da >= 0.0) != (db >= 0.0) {
            let (pin, pout, din, dout) = if da >= 0.0 { (a, b, da, db) } else { (b, a, db, da) };
            let t = din / (din - dout);
            let mut v = pin + (pout - pin) * t;
            v.z = -near; // exactly on the plane
            out[m] = v;
            m += 1;
        }
    }
    (out, m)
}

/// The per-vertex half of triangle setup, done once per vertex instead of once per triangle
/// corner (a vertex of a closed mesh is shared by ~6 triangles): the eye-space position and,
/// for a vertex in front of the near plane, its pixel bounds.
#[derive(Clone, Copy, Debug)]
struct SetupVertex {
    p: DVec3,
    /// `[lo(sx), hi(sx), lo(sy), hi(sy)]` as in [`PixelRect::from_screen_bounds`]; meaningful
    /// only when `front`.
    bounds: [u32; 4],
    /// In front of the near plane (a vertex `clip_near` keeps) with a finite projection.
    front: bool,
}

/// [`PixelRect::from_screen_bounds`]'s rounding margin (the two must agree; debug builds check
/// every triangle's rectangle against it).
const RECT_MARGIN: f64 = 1e-3;

/// `(v - 0.5 - MARGIN).ceil().clamp(0, n) as u32` of [`PixelRect::from_screen_bounds`], without
/// the libm call (x86-64 without SSE4.1 has no rounding instruction): clamping to integer bounds
/// commutes with `ceil`, and on `[0, n]` the cast truncates, which is `floor` there.
#[inline]
fn rect_lo(v: f64, n: u32) -> u32 {
    let w = (v - 0.5 - RECT_MARGIN).clamp(0.0, n as f64);
    let i = w as u32; // NaN → 0, as the original's `NaN as u32`
    if (i as f64) < w { i + 1 } else { i }
}

/// `((v - 0.5 + MARGIN).floor() + 1).clamp(0, n) as u32` likewise: the argument clamped to
/// `[-1, n - 1]` gives the same result, and there `floor` is the truncation corrected downwards.
#[inline]
fn rect_hi(v: f64, n: u32) -> u32 {
    let w = (v - 0.5 + RECT_MARGIN).clamp(-1.0, n as f64 - 1.0);
    let i = w as i64; // NaN → 0; the original gives floor(NaN) + 1 = NaN → 0 as well
    let f = if (i as f64) > w { i - 1 } else { i };
    if w.is_nan() { 0 } else { (f + 1).clamp(0, n as i64) as u32 }
}

impl SetupVertex {
    #[inline]
    fn new(view: &View, p: DVec3) -> SetupVertex {
        let mut v = SetupVertex { p, bounds: [0; 4], front: -p.z - view.near >= 0.0 };
        if v.front {
            let (sx, sy) = view.rays.project(p);
            v.front = sx.is_finite() && sy.is_finite();
            // `from_screen_bounds` maps the min / max of the corners' screen coordinates through
            // monotone steps (subtract, ceil / floor, clamp, cast): so lo(min of the corners) is
            // the min of the corners' lo, and hi(max) the max of their hi.
            v.bounds = [rect_lo(sx, view.width), rect_hi(sx, view.width), rect_lo(sy, view.height), rect_hi(sy, view.height)];
        }
        v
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
    fn edges(&self) -> &[EdgeFn] {
        &self.edges[..self.n_edges as usize]
    }
    #[inline]
    fn finish(&self, view: &View, mesh: u32, tri: u32) -> RasterTri {
        // 1/t = (n·d)/k with d the pixel ray (d.z = -1, so t is the view depth).
        let inv_t = view.rays.affine(self.n / self.k);
        RasterTri { edges: self.edges, n_edges: self.n_edges, inv_t, rect: self.rect, mesh, tri }
    }
}

/// Setup of one triangle from its corners' [`SetupVertex`]: `None` if it covers no pixel centre
/// for certain (edge-on, degenerate, behind the near plane, or no pixel centre in its bounds).
#[inline]
fn setup_triangle(view: &View, v: [&SetupVertex; 3]) -> Option<TriEdges> {
    if !(v[0].front && v[1].front && v[2].front) {
        return setup_triangle_clipped(view, v.map(|v| v.p));
    }
    // Unclipped (the common case): the rectangle first, from the per-vertex bounds, as it is
    // the cheapest rejection.
    let b = |k: usize| (v[0].bounds[k], v[1].bounds[k], v[2].bounds[k]);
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
/// the exact tie rule): the one coverage decision of the depth pass.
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

/// A covered pixel of a small triangle, found at setup: `index` into the tiled G-buffer.
#[derive(Clone, Copy, Debug)]
struct Fragment {
    index: u32,
    t: f32,
    mesh: u32,
    tri: u32,
}

/// Triangles whose pixel rectangle has at most this many pixels are turned into fragments at
/// setup instead of being binned (most triangles of a 70k-triangle mesh at 512² cover 1–4 pixel
/// rectangles, and many no pixel centre at all: those then cost nothing after setup).
const SMALL_AREA: u64 = 6;

/// Triangles set up per parallel task.
const CHUNK: usize = 2048;

/// What the setup of a run of triangles produced.
#[derive(Default)]
struct SetupOut {
    /// Triangles to bin (rectangle larger than [`SMALL_AREA`]), in submission order.
    tris: Vec<RasterTri>,
    /// The small triangles' covered pixels with a depth in front of the eye.
    frags: Vec<Fragment>,
    /// Pixels of the small triangles that passed the edge tests.
    covered: u64,
}

/// Sets up every triangle (per-vertex work first, then per triangle; in parallel unless
/// `sequential`). Chunk outputs come back in submission order either way. Without `fragments`
/// every triangle is kept whole.
fn setup_chunks(scene: &Scene, view: &View, sequential: bool, fragments: bool) -> Vec<SetupOut> {
    let small_area = if fragments { SMALL_AREA } else { 0 };
    let grid = TileGrid::new(view.width, view.height);
    let mut outs = Vec::new();
    for (mi, mesh) in scene.meshes.iter().enumerate() {
        let vert = |p: &Vec3| SetupVertex::new(view, view.to_eye(p.as_dvec3()));
        let verts: Vec<SetupVertex> =
            if sequential { mesh.positions.iter().map(vert).collect() } else { mesh.positions.par_iter().map(vert).collect() };
        let chunk = |(ci, idx): (usize, &[[u32; 3]])| {
            let mut out = SetupOut::default();
            for (k, tri) in idx.iter().enumerate() {
                let ti = (ci * CHUNK + k) as u32;
                let Some(t) = setup_triangle(view, tri.map(|i| &verts[i as usize])) else { continue };
                if t.rect.area() > small_area {
                    out.tris.push(t.finish(view, mi as u32, ti));
                    continue;
                }
                let mut px = [(0u32, 0u32); SMALL_AREA as usize];
                let mut n = 0;
                for_each_inside(t.edges(), &t.rect, |x, y| {
                    px[n] = (x, y);
                    n += 1;
                });
                if n == 0 {
                    continue; // (a quarter of a dense mesh's triangles: no depth plane needed)
                }
                out.covered += n as u64;
                let inv_t = t.finish(view, mi as u32, ti).inv_t;
                for &(x, y) in &px[..n] {
                    // Same arithmetic as the binned path: 1/t > 0 in front of the eye; a depth
                    // that overflows to +∞ never passes the depth test, so it is dropped here.
                    let inv = inv_t.eval(x as f32, y as f32);
                    if inv > 0.0 {
                        let depth = 1.0 / inv;
                        if depth < f32::INFINITY {
                            out.frags.push(Fragment { index: tiled_index(&grid, x, y), t: depth, mesh: mi as u32, tri: ti });
                        }
                    }
                }
            }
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

/// Index of pixel (x, y) in a tile-major buffer of `grid` (as [`TiledBuffer::index`]).
#[inline]
fn tiled_index(grid: &TileGrid, x: u32, y: u32) -> u32 {
    let t = (y / TILE as u32) * grid.tiles_x + x / TILE as u32;
    t * TILE_PIXELS as u32 + (y % TILE as u32) * TILE as u32 + x % TILE as u32
}

/// Per-tile lists in one flat array (a counting sort by tile, stable: each tile's items keep
/// their input order): tile `i` owns `items[start[i]..start[i + 1]]`.
struct FlatBins<T> {
    start: Vec<u32>,
    items: Vec<T>,
}

impl<T: Copy + Default> FlatBins<T> {
    /// `tiles_of(item, emit)` calls `emit(tile)` for every tile the item goes to.
    fn build<'a>(tiles: usize, items: impl Iterator<Item = &'a T> + Clone, tiles_of: impl Fn(&T, &mut dyn FnMut(usize))) -> FlatBins<T>
    where
        T: 'a,
    {
        let mut start = vec![0u32; tiles + 1];
        for it in items.clone() {
            tiles_of(it, &mut |t| start[t + 1] += 1);
        }
        for i in 0..tiles {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut out = vec![T::default(); start[tiles] as usize];
        for it in items {
            tiles_of(it, &mut |t| {
                out[fill[t] as usize] = *it;
                fill[t] += 1;
            });
        }
        FlatBins { start, items: out }
    }
    #[inline]
    fn tile(&self, i: usize) -> &[T] {
        &self.items[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

impl Default for Fragment {
    fn default() -> Self {
        Fragment { index: 0, t: 0.0, mesh: 0, tri: 0 }
    }
}

/// How many triangles cover each pixel centre (row-major), with the depth pass's exact edge
/// tests and no depth test: the fill-rule oracle's counterpart (each pixel inside a watertight
/// planar mesh must be covered exactly once).
pub fn coverage_count(scene: &Scene, view: &View) -> Vec<u32> {
    let mut n = vec![0u32; (view.width * view.height) as usize];
    // No small-triangle fragments: every triangle is kept whole and tested pixel by pixel.
    for out in setup_chunks(scene, view, true, false) {
        for t in out.tris {
            for_each_covered(&t, &t.rect, |x, y, _| n[(y * view.width + x) as usize] += 1);
        }
    }
    n
}

/// Depth pass: rasterizes every triangle of the scene into a [`GBuffer`].
/// Returns the buffer and the number of pixels that passed the edge tests (for `--stats`).
pub fn rasterize(scene: &Scene, view: &View, sequential: bool) -> (GBuffer, u64) {
    let outs = setup_chunks(scene, view, sequential, true);
    let mut pixels = TiledBuffer::new(view.width, view.height, GPixel::EMPTY);
    let grid = pixels.grid;
    let tiles = grid.tile_count();
    // Large triangles by the tiles their rectangle overlaps, as indices into `tris`.
    let tris: Vec<RasterTri> = outs.iter().flat_map(|o| o.tris.iter().copied()).collect();
    let ids: Vec<u32> = (0..tris.len() as u32).collect();
    let bins = FlatBins::build(tiles, ids.iter(), |&i, emit| grid.tiles_overlapping(&tris[i as usize].rect).for_each(&mut *emit));
    let frags =
        FlatBins::build(tiles, outs.iter().flat_map(|o| o.frags.iter()), |f, emit| emit(f.index as usize / TILE_PIXELS));
    let counts: Vec<std::sync::atomic::AtomicU64> = (0..tiles).map(|_| Default::default()).collect();
    pixels.for_each_tile(sequential, |c, tile| {
        let mut covered = 0u64;
        let tile_rect = PixelRect { x0: c.x0, y0: c.y0, x1: c.x1, y1: c.y1 };
        for &ti in bins.tile(c.index) {
            let t = &tris[ti as usize];
            let r = t.rect.intersect(&tile_rect);
            let mut write = |x: u32, y: u32, inv: f32| {
                if inv > 0.0 {
                    depth_test(&mut tile[c.local(x, y)], 1.0 / inv, t.mesh, t.tri);
                }
            };
            match rect_cover(t, &r) {
                RectCover::None => {}
                RectCover::All => {
                    covered += r.area();
                    for y in r.y0..r.y1 {
                        let zrow = t.inv_t.row(y as f32);
                        for x in r.x0..r.x1 {
                            write(x, y, t.inv_t.a * x as f32 + zrow);
                        }
                    }
                }
                RectCover::Some => for_each_covered(t, &r, |x, y, inv| {
                    covered += 1;
                    write(x, y, inv);
                }),
            }
        }
        for f in frags.tile(c.index) {
            depth_test(&mut tile[f.index as usize % TILE_PIXELS], f.t, f.mesh, f.tri);
        }
        counts[c.index].store(covered, std::sync::atomic::Ordering::Relaxed);
    });
    let covered = counts.iter().map(|c| c.load(std::sync::atomic::Ordering::Relaxed)).sum::<u64>()
        + outs.iter().map(|o| o.covered).sum::<u64>();
    (GBuffer { width: view.width, height: view.height, pixels }, covered)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Material, Mesh, primitives};
    use glam::Mat4;

    /// xorshift64*: deterministic test randomness.
    struct Rng(u64);
    impl Rng {
        fn f(&mut self) -> f32 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40) as f32 / (1u64 << 24) as f32
        }
        fn r(&mut self, a: f32, b: f32) -> f32 {
            a + (b - a) * self.f()
        }
        fn v(&mut self, s: f32) -> Vec3 {
            Vec3::new(self.r(-s, s), self.r(-s, s), self.r(-s, s))
        }
    }

    /// A triangle soup around the camera's view: sizes from sub-pixel to screen-filling, some
    /// crossing the near plane or behind the eye, exact duplicates (depth ties), degenerate and
    /// edge-on triangles; plus a closed sphere and a ground plane.
    fn soup(seed: u64, w: u32, h: u32) -> Scene {
        let mut r = Rng(seed);
        let (mut p, mut idx) = (Vec::new(), Vec::new());
        for i in 0..4000u32 {
            let c = Vec3::new(r.r(-3.0, 3.0), r.r(-3.0, 3.0), r.r(-6.0, 3.5));
            let s = 10f32.powf(r.r(-3.5, 0.7));
            let a = c + r.v(s);
            let (b, cc) = match i % 17 {
                0 => (a, c + r.v(s)),                 // degenerate
                1 => (a + Vec3::X * s, a + Vec3::X * 2.0 * s), // collinear
                _ => (c + r.v(s), c + r.v(s)),
            };
            let base = p.len() as u32;
            p.extend([a, b, cc]);
            idx.push([base, base + 1, base + 2]);
            if i % 11 == 0 {
                idx.push([base, base + 1, base + 2]); // exact duplicate: same depth, later loses
                idx.push([base + 1, base + 2, base]); // same triangle, rotated corners
            }
            if i % 13 == 0 {
                idx.push([base, base + 2, base + 1]); // opposite winding
            }
        }
        let soup = Mesh::new("soup", p, None, idx, Mat4::IDENTITY, Material::default()).unwrap();
        let (sp, sn, si) = primitives::sphere(1.0, 96, 48);
        let sphere = Mesh::new("sphere", sp, Some(sn), si, Mat4::from_translation(Vec3::new(0.4, 0.2, -1.5)), Material::default()).unwrap();
        let (gp, gn, gi) = primitives::plane(30.0, 30.0);
        let ground = Mesh::new("ground", gp, Some(gn), gi, Mat4::from_translation(Vec3::Y * -1.0), Material::default()).unwrap();
        let camera = Camera { eye: Vec3::new(0.0, 0.3, 3.0), target: Vec3::new(0.0, 0.0, -1.0), up: Vec3::Y, fov_y: 60.0, width: w, height: h, near: 0.05 };
        Scene { meshes: vec![soup, sphere, ground], camera, lights: vec![], ambient: Vec3::ZERO, background: Vec3::ZERO }
    }

    fn assert_same(a: &(GBuffer, u64), b: &(GBuffer, u64), what: &str) {
        assert_eq!(a.1, b.1, "{what}: covered-pixel count");
        assert_eq!(a.0.pixels.data.len(), b.0.pixels.data.len());
        for (i, (p, q)) in a.0.pixels.data.iter().zip(&b.0.pixels.data).enumerate() {
            assert!(p.t.to_bits() == q.t.to_bits() && p.mesh == q.mesh && p.tri == q.tri, "{what}: pixel {i}: {p:?} vs {q:?}");
        }
    }

    #[test]
    fn fast_depth_pass_matches_the_in_order_reference_bit_for_bit() {
        for (seed, w, h) in [(1u64, 160, 120), (2, 97, 71), (3, 333, 217), (4, 16, 16), (5, 1, 1), (6, 512, 384)] {
            let sc = soup(seed, w, h);
            let view = View::new(&sc.camera);
            let gold = naive::rasterize(&sc, &view, true);
            assert!(gold.0.pixels.data.iter().any(|p| p.mesh == 0) || w * h < 300, "seed {seed}: the soup is in view");
            assert_same(&rasterize(&sc, &view, true), &gold, &format!("seed {seed}, sequential"));
            assert_same(&rasterize(&sc, &view, false), &gold, &format!("seed {seed}, parallel"));
        }
    }

    #[test]
    fn per_vertex_rect_bounds_match_from_screen_bounds() {
        let n = 37u32;
        let lo_ref = |v: f64| (v - 0.5 - RECT_MARGIN).ceil().clamp(0.0, n as f64) as u32;
        let hi_ref = |v: f64| ((v - 0.5 + RECT_MARGIN).floor() + 1.0).clamp(0.0, n as f64) as u32;
        let mut r = Rng(7);
        let mut vals = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, 1e300, -1e300, 4e9, -4e9];
        for k in -3..=(n as i32 + 3) {
            for d in [0.0, 0.5, 0.5 + RECT_MARGIN, 0.5 - RECT_MARGIN, 1e-12, -1e-12] {
                let v = k as f64 + d;
                vals.extend([v, v.next_up(), v.next_down()]);
            }
        }
        vals.extend((0..10000).map(|_| r.r(-50.0, 90.0) as f64));
        for v in vals {
            assert_eq!(rect_lo(v, n), lo_ref(v), "lo({v})");
            assert_eq!(rect_hi(v, n), hi_ref(v), "hi({v})");
        }
    }
}
