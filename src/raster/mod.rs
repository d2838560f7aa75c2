//! Depth pass (the eye view): takes a [`Scene`] and its camera, produces the [`GBuffer`] — per
//! pixel the ray distance `t` of the nearest surface and which triangle it is — from which every
//! later stage gets the receiver point `p = eye + t·d(x, y)` (paper §3.2: "p = (x, y, z), where z
//! is the Z-buffer value"). Triangles are clipped against the near plane, binned into
//! [`tiles::TILE`]² tiles and rasterized tile-parallel with exact top-left-style ties
//! ([`edge::EdgeFn::inside`]); depth is perspective-correct (`1/t` is affine in screen space).
//! The pass itself lives in `depth` (small triangles resolved into fragments at setup, SIMD
//! edge rows, exact rectangle tests); a test-only copy of the plain per-pixel pass (`naive`) is
//! the oracle it matches bit for bit.

mod depth;
pub mod edge;
pub mod rows;
pub mod tiles;

#[cfg(test)]
mod naive;

use crate::scene::{Camera, Scene};
use edge::PixelRays;
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use tiles::TiledBuffer;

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
        (self.ray_col(x) + self.ray_row(y) + self.forward).as_vec3()
    }
    /// `right · d.x`: the column term of [`View::ray_dir`] (`right·d.x + up·d.y + forward`, in
    /// that order), for loops that hoist it out of a row.
    #[inline]
    pub fn ray_col(&self, x: u32) -> DVec3 {
        self.right * self.rays.dir(x as f64, 0.0).x
    }
    /// `up · d.y`: the row term of [`View::ray_dir`].
    #[inline]
    pub fn ray_row(&self, y: u32) -> DVec3 {
        self.up * self.rays.dir(0.0, y as f64).y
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
        rows::map_row_major(&self.pixels, |g| g.is_hit())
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
                // `receiver_point` with the ray's column terms hoisted (same operations), the
                // union in the same order (glam's min / max keep the later of equal values).
                let cols: [DVec3; tiles::TILE] = std::array::from_fn(|k| view.ray_col(c.x0 + k as u32));
                for y in c.y0..c.y1 {
                    let row = view.ray_row(y);
                    for x in c.x0..c.x1 {
                        let g = tile[c.local(x, y)];
                        if g.is_hit() {
                            let d = (cols[(x - c.x0) as usize] + row + view.forward).as_vec3();
                            let p = view.eye + d * g.t;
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

/// `TiledBuffer::new(width, height, fill)`. Unless `sequential`, the fill is spread over rayon's
/// threads: it is the first touch of a fresh multi-megabyte allocation (page faults cost about
/// as much as the writes), and on the calling thread alone it is the serial part of a pass
/// (measured: bunny shading with two 3 MB buffers, 2.4-2.6 ms -> 2.1 ms on 2 threads). The
/// contents are the same constant either way.
pub fn filled_tiled_buffer<T: Clone + Send + Sync>(width: u32, height: u32, fill: T, sequential: bool) -> TiledBuffer<T> {
    if sequential {
        return TiledBuffer::new(width, height, fill);
    }
    let grid = tiles::TileGrid::new(width, height);
    TiledBuffer { grid, data: rayon::iter::repeat_n(fill, grid.tile_count() * tiles::TILE_PIXELS).collect() }
}

/// `p = eye + t·d(x, y)`, the one definition of the receiver point.
#[inline]
pub fn receiver_point(view: &View, x: u32, y: u32, t: f32) -> Vec3 {
    view.eye + view.ray_dir(x, y) * t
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

/// How many triangles cover each pixel centre (row-major), with the depth pass's exact edge
/// tests and no depth test: the fill-rule oracle's counterpart (each pixel inside a watertight
/// planar mesh must be covered exactly once).
pub fn coverage_count(scene: &Scene, view: &View) -> Vec<u32> {
    depth::coverage_count(scene, view)
}

/// The depth pass's depths alone, into `depth` (resized to `view`'s tiled size and cleared to
/// +∞ first, reusing its allocation): per pixel the view depth of the nearest triangle, the same
/// `t` [`rasterize`] stores (a shadow map, [`crate::shadowmap`]).
pub fn rasterize_depth(scene: &Scene, view: &View, sequential: bool, depth: &mut TiledBuffer<f32>) {
    let grid = tiles::TileGrid::new(view.width, view.height);
    depth.grid = grid;
    depth.data.resize(grid.tile_count() * tiles::TILE_PIXELS, f32::INFINITY);
    depth.for_each_tile(sequential, |_, t| t.fill(f32::INFINITY));
    depth::rasterize_into(scene, view, sequential, depth);
}

/// Depth pass: rasterizes every triangle of the scene into a [`GBuffer`].
/// Returns the buffer and the number of pixels that passed the edge tests (for `--stats`).
pub fn rasterize(scene: &Scene, view: &View, sequential: bool) -> (GBuffer, u64) {
    let (pixels, covered) = depth::rasterize(scene, view, sequential);
    (GBuffer { width: view.width, height: view.height, pixels }, covered)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::scene::{Material, Mesh, primitives};
    use depth::{RECT_MARGIN, rect_hi, rect_lo};
    use glam::Mat4;

    /// xorshift64*: deterministic test randomness (also the emitter tests').
    pub(crate) struct Rng(pub(crate) u64);
    impl Rng {
        pub(crate) fn f(&mut self) -> f32 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40) as f32 / (1u64 << 24) as f32
        }
        pub(crate) fn r(&mut self, a: f32, b: f32) -> f32 {
            a + (b - a) * self.f()
        }
        pub(crate) fn v(&mut self, s: f32) -> Vec3 {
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
                0 => (a, c + r.v(s)),                          // degenerate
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
        let camera = Camera {
            eye: Vec3::new(0.0, 0.3, 3.0),
            target: Vec3::new(0.0, 0.0, -1.0),
            up: Vec3::Y,
            fov_y: 60.0,
            width: w,
            height: h,
            near: 0.05,
        };
        Scene { meshes: vec![soup, sphere, ground].into(), camera, lights: vec![], ambient: Vec3::ZERO, background: Vec3::ZERO }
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
