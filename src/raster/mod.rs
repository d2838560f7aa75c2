//! Depth pass (the eye view): takes a [`Scene`] and its camera, produces the [`GBuffer`] — per
//! pixel the ray distance `t` of the nearest surface and which triangle it is — from which every
//! later stage gets the receiver point `p = eye + t·d(x, y)` (paper §3.2: "p = (x, y, z), where z
//! is the Z-buffer value"). Triangles are clipped against the near plane, binned into
//! [`tiles::TILE`]² tiles and rasterized tile-parallel with exact top-left-style ties
//! ([`edge::EdgeFn::inside`]); depth is perspective-correct (`1/t` is affine in screen space).

pub mod edge;
pub mod tiles;

use crate::scene::{Camera, Scene};
use edge::{EdgeFn, PixelRays};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use tiles::{Bins, PixelRect, TiledBuffer};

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

/// How many triangles cover each pixel centre (row-major), with the depth pass's exact edge
/// tests and no depth test: the fill-rule oracle's counterpart (each pixel inside a watertight
/// planar mesh must be covered exactly once).
pub fn coverage_count(scene: &Scene, view: &View) -> Vec<u32> {
    let mut n = vec![0u32; (view.width * view.height) as usize];
    for t in setup_all(scene, view, true) {
        for_each_covered(&t, &t.rect, |x, y, _| n[(y * view.width + x) as usize] += 1);
    }
    n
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
