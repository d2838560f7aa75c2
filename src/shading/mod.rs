//! Shading pass (paper Figure 3, first pass): takes the G-buffer, produces per light the
//! unshadowed diffuse + specular radiance from the light's centre (Blinn-Phong), and the ambient
//! term; the V-buffer later modulates the former. No distance falloff: a light delivers
//! `color × intensity × max(0, n·l)`; receivers behind a rect light's emitting plane get nothing.

// Lane loops index several fixed-size arrays by the lane: the form LLVM vectorizes.
#![allow(clippy::needless_range_loop)]

use crate::raster::tiles::{TILE, TileCoord, TiledBuffer};
use crate::raster::{GBuffer, GPixel, View, filled_tiled_buffer};
use crate::scene::{Material, Scene};
use glam::{DVec3, Vec3};
use rayon::prelude::*;

/// Shading terms, tile-major like the G-buffer.
pub struct Shading {
    /// Ambient × base colour on surfaces, background colour elsewhere.
    pub ambient: TiledBuffer<Vec3>,
    /// Per light: diffuse + specular, unshadowed.
    pub direct: Vec<TiledBuffer<Vec3>>,
}

/// The per-triangle part of [`shading_normal`]: everything that does not depend on the point.
#[derive(Clone, Copy, Debug)]
struct TriFrame {
    b: Vec3,
    c: Vec3,
    /// `c - b` and `a - c`, the edges the barycentric weights are taken against.
    cb: Vec3,
    ac: Vec3,
    /// Geometric normal `(b - a) × (c - a)` (unnormalized), its squared length, and normalized.
    ng: Vec3,
    area2: f32,
    ng_unit: Vec3,
    normals: [Vec3; 3],
}

impl TriFrame {
    #[inline(always)]
    fn from_vertices(a: Vec3, b: Vec3, c: Vec3, normals: [Vec3; 3]) -> TriFrame {
        let ng = (b - a).cross(c - a);
        TriFrame { b, c, cb: c - b, ac: a - c, ng, area2: ng.length_squared(), ng_unit: ng.normalize_or_zero(), normals }
    }
    #[inline]
    fn new(scene: &Scene, mesh: u32, tri: u32) -> TriFrame {
        let (p, n) = triangle_vertices(scene, mesh, tri);
        TriFrame::from_vertices(p[0], p[1], p[2], n)
    }
    /// Barycentric weights of `p` (corners in `indices` order) for interpolating vertex
    /// attributes: clamped to >= 0 and renormalized (a receiver point rounded just outside its
    /// triangle extrapolates nothing); the centroid for a degenerate triangle.
    #[inline]
    fn weights(&self, p: Vec3) -> [f32; 3] {
        let wa = self.cb.cross(p - self.b).dot(self.ng) / self.area2;
        let wb = self.ac.cross(p - self.c).dot(self.ng) / self.area2;
        let w = [wa.max(0.0), wb.max(0.0), (1.0 - wa - wb).max(0.0)];
        let sum = w[0] + w[1] + w[2];
        if self.area2 > 0.0 && sum > 0.0 && sum.is_finite() { w.map(|x| x / sum) } else { [1.0 / 3.0; 3] }
    }
    /// Barycentric weights (not clamped) of the point where the ray `eye + t·d` meets the
    /// triangle's plane; NaN where it meets it at no positive `t` (parallel or behind the eye).
    #[inline]
    fn plane_weights(&self, eye: Vec3, d: Vec3) -> [f32; 3] {
        let t = self.ng.dot(self.b - eye) / self.ng.dot(d);
        if !(t > 0.0 && t.is_finite()) {
            return [f32::NAN; 3];
        }
        let p = eye + d * t;
        let wa = self.cb.cross(p - self.b).dot(self.ng) / self.area2;
        let wb = self.ac.cross(p - self.c).dot(self.ng) / self.area2;
        [wa, wb, 1.0 - wa - wb]
    }
    /// [`shading_normal`] at `p`. Written without branches (selects), so that it vectorizes in
    /// [`shade_lanes`]; the barycentric weights of a degenerate triangle are computed and
    /// discarded.
    #[inline(always)]
    fn normal(&self, p: Vec3, eye: Vec3) -> Vec3 {
        let wa = self.cb.cross(p - self.b).dot(self.ng) / self.area2;
        let wb = self.ac.cross(p - self.c).dot(self.ng) / self.area2;
        let wc = 1.0 - wa - wb;
        let m = (self.normals[0] * wa + self.normals[1] * wb + self.normals[2] * wc).normalize_or_zero();
        let mut n = if self.area2 > 0.0 { m } else { Vec3::ZERO };
        if n == Vec3::ZERO {
            n = self.ng_unit;
        }
        // Two-sided shading: flip towards the viewer (by the geometric normal, robust at grazing).
        if self.ng_unit.dot(eye - p) < 0.0 { -n } else { n }
    }
}

/// Corner positions and normals of triangle `tri` of `mesh`.
#[inline]
fn triangle_vertices(scene: &Scene, mesh: u32, tri: u32) -> ([Vec3; 3], [Vec3; 3]) {
    let m = &scene.meshes[mesh as usize];
    let idx = m.indices[tri as usize].map(|i| i as usize);
    (idx.map(|i| m.positions[i]), idx.map(|i| m.normals[i]))
}

/// Interpolated shading normal at p on triangle `tri` of `mesh`, facing the eye.
pub fn shading_normal(scene: &Scene, mesh: u32, tri: u32, p: Vec3, eye: Vec3) -> Vec3 {
    TriFrame::new(scene, mesh, tri).normal(p, eye)
}

/// Per tile column, `right · d.x` of [`View::ray_dir`] (the row's `up · d.y` is added per row):
/// the receiver point `p = eye + t·d(x, y)` with the same f64 operations, fewer of them.
#[inline]
fn tile_columns(view: &View, c: &TileCoord) -> [DVec3; TILE] {
    std::array::from_fn(|i| view.ray_col(c.x0 + i as u32))
}

/// The ray directions `(right·d.x + up·d.y) + forward` of a tile row (`cols` from
/// [`tile_columns`], `row` = `up · d.y`), as `f32`, lane by lane (SoA, so the f64 sums
/// vectorize): `p = eye + dir·t` is then [`crate::raster::receiver_point`] exactly (the same f64
/// sums in the same order, the same f32 operations after).
#[inline]
fn row_dirs(view: &View, cols: &[DVec3; TILE], row: DVec3) -> V3 {
    let (cx, cy, cz): ([f64; TILE], [f64; TILE], [f64; TILE]) =
        (std::array::from_fn(|k| cols[k].x), std::array::from_fn(|k| cols[k].y), std::array::from_fn(|k| cols[k].z));
    let f = view.forward;
    V3 {
        x: std::array::from_fn(|k| ((cx[k] + row.x) + f.x) as f32),
        y: std::array::from_fn(|k| ((cy[k] + row.y) + f.y) as f32),
        z: std::array::from_fn(|k| ((cz[k] + row.z) + f.z) as f32),
    }
}

/// What one light needs per pixel, fixed for the frame.
struct LightTerms {
    center: Vec3,
    /// A rect light's emitting normal: receivers behind its plane get nothing.
    emit_n: Option<Vec3>,
    e: Vec3,
}

/// Lanes of the shading kernel: one tile row (measured against 4 and 8 lanes per call on the
/// SSE2 baseline: 16 was the fastest; the loops unroll into four vectors per value).
const W: usize = TILE;

/// Runs of at least this many pixels of one triangle in a tile row are shaded with the
/// triangle's frame shared by all lanes; other pixels are batched with a frame per lane.
const MIN_RUN: usize = 4;

/// A lane mask: all ones for `true`.
#[inline(always)]
fn mask(b: bool) -> u32 {
    (b as u32).wrapping_neg()
}

/// Three `f32` per lane.
#[derive(Clone, Copy)]
struct V3 {
    x: [f32; W],
    y: [f32; W],
    z: [f32; W],
}

impl V3 {
    const ZERO: V3 = V3 { x: [0.0; W], y: [0.0; W], z: [0.0; W] };
    #[inline(always)]
    fn get(&self, i: usize) -> Vec3 {
        Vec3::new(self.x[i], self.y[i], self.z[i])
    }
    #[inline(always)]
    fn set(&mut self, i: usize, v: Vec3) {
        self.x[i] = v.x;
        self.y[i] = v.y;
        self.z[i] = v.z;
    }
}

/// A [`TriFrame`] and material per lane.
struct Lanes {
    b: V3,
    c: V3,
    cb: V3,
    ac: V3,
    ng: V3,
    area2: [f32; W],
    ng_unit: V3,
    normals: [V3; 3],
    base_color: V3,
    specular: [f32; W],
    shininess: [f32; W],
}

impl Lanes {
    /// A triangle per lane from its gathered corners `a`, `b`, `c`: [`TriFrame::from_vertices`]
    /// in every lane (glam's `cross`, `length_squared`, `normalize_or_zero` written out).
    #[inline]
    fn frames_from_corners(&mut self, a: &V3) {
        for i in 0..W {
            let (bx, by, bz) = (self.b.x[i] - a.x[i], self.b.y[i] - a.y[i], self.b.z[i] - a.z[i]);
            let (cx, cy, cz) = (self.c.x[i] - a.x[i], self.c.y[i] - a.y[i], self.c.z[i] - a.z[i]);
            let (nx, ny, nz) = (by * cz - cy * bz, bz * cx - cz * bx, bx * cy - cx * by);
            self.ng.x[i] = nx;
            self.ng.y[i] = ny;
            self.ng.z[i] = nz;
            let l2 = (nx * nx) + (ny * ny) + (nz * nz);
            self.area2[i] = l2;
            let rcp = 1.0 / l2.sqrt();
            let ok = rcp > 0.0 && rcp < f32::INFINITY; // = is_finite() && > 0
            self.ng_unit.x[i] = if ok { nx * rcp } else { 0.0 };
            self.ng_unit.y[i] = if ok { ny * rcp } else { 0.0 };
            self.ng_unit.z[i] = if ok { nz * rcp } else { 0.0 };
            self.cb.x[i] = self.c.x[i] - self.b.x[i];
            self.cb.y[i] = self.c.y[i] - self.b.y[i];
            self.cb.z[i] = self.c.z[i] - self.b.z[i];
            self.ac.x[i] = a.x[i] - self.c.x[i];
            self.ac.y[i] = a.y[i] - self.c.y[i];
            self.ac.z[i] = a.z[i] - self.c.z[i];
        }
    }
}

/// Per-lane access to the triangle frame and material in [`shade_lanes`]: one for all lanes
/// ([`Shared`], a run on one triangle) or one per lane ([`Lanes`], a batch).
trait FrameLanes {
    fn b(&self, i: usize) -> Vec3;
    fn c(&self, i: usize) -> Vec3;
    fn cb(&self, i: usize) -> Vec3;
    fn ac(&self, i: usize) -> Vec3;
    fn ng(&self, i: usize) -> Vec3;
    fn area2(&self, i: usize) -> f32;
    fn ng_unit(&self, i: usize) -> Vec3;
    fn normal(&self, k: usize, i: usize) -> Vec3;
    fn base_color(&self, i: usize) -> Vec3;
    fn specular(&self, i: usize) -> f32;
    fn shininess(&self, i: usize) -> f32;
}

/// One triangle and material for every lane; the base colour per lane (the material's in
/// every lane, or the albedo buffer's for a textured or vertex-coloured mesh).
struct Shared<'a> {
    f: TriFrame,
    mat: &'a Material,
    base: V3,
}

impl FrameLanes for Shared<'_> {
    #[inline(always)]
    fn b(&self, _: usize) -> Vec3 {
        self.f.b
    }
    #[inline(always)]
    fn c(&self, _: usize) -> Vec3 {
        self.f.c
    }
    #[inline(always)]
    fn cb(&self, _: usize) -> Vec3 {
        self.f.cb
    }
    #[inline(always)]
    fn ac(&self, _: usize) -> Vec3 {
        self.f.ac
    }
    #[inline(always)]
    fn ng(&self, _: usize) -> Vec3 {
        self.f.ng
    }
    #[inline(always)]
    fn area2(&self, _: usize) -> f32 {
        self.f.area2
    }
    #[inline(always)]
    fn ng_unit(&self, _: usize) -> Vec3 {
        self.f.ng_unit
    }
    #[inline(always)]
    fn normal(&self, k: usize, _: usize) -> Vec3 {
        self.f.normals[k]
    }
    #[inline(always)]
    fn base_color(&self, i: usize) -> Vec3 {
        self.base.get(i)
    }
    #[inline(always)]
    fn specular(&self, _: usize) -> f32 {
        self.mat.specular
    }
    #[inline(always)]
    fn shininess(&self, _: usize) -> f32 {
        self.mat.shininess
    }
}

impl FrameLanes for Lanes {
    #[inline(always)]
    fn b(&self, i: usize) -> Vec3 {
        self.b.get(i)
    }
    #[inline(always)]
    fn c(&self, i: usize) -> Vec3 {
        self.c.get(i)
    }
    #[inline(always)]
    fn cb(&self, i: usize) -> Vec3 {
        self.cb.get(i)
    }
    #[inline(always)]
    fn ac(&self, i: usize) -> Vec3 {
        self.ac.get(i)
    }
    #[inline(always)]
    fn ng(&self, i: usize) -> Vec3 {
        self.ng.get(i)
    }
    #[inline(always)]
    fn area2(&self, i: usize) -> f32 {
        self.area2[i]
    }
    #[inline(always)]
    fn ng_unit(&self, i: usize) -> Vec3 {
        self.ng_unit.get(i)
    }
    #[inline(always)]
    fn normal(&self, k: usize, i: usize) -> Vec3 {
        self.normals[k].get(i)
    }
    #[inline(always)]
    fn base_color(&self, i: usize) -> Vec3 {
        self.base_color.get(i)
    }
    #[inline(always)]
    fn specular(&self, i: usize) -> f32 {
        self.specular[i]
    }
    #[inline(always)]
    fn shininess(&self, i: usize) -> f32 {
        self.shininess[i]
    }
}

/// The direct term of `W` pixels at the receiver points `p`: per lane exactly the operations of
/// the per-pixel definition (emitting side, [`TriFrame::normal`], `l`, `n·l`, Blinn-Phong, in
/// glam's operation order), with branches as masks, in fixed-width loops that compile to SIMD.
/// `active` (0 or all ones per lane: 32-bit masks vectorize without packing) comes in as "hit"
/// and goes out as "gets light"; `out` holds the value there.
#[inline(always)]
fn shade_lanes(view: &View, light: &LightTerms, f: &impl FrameLanes, p: &V3, active: &mut [u32; W], out: &mut V3) {
    let eye = view.eye;
    if let Some(en) = light.emit_n {
        let c = light.center;
        for i in 0..W {
            let d = (en.x * (p.x[i] - c.x)) + (en.y * (p.y[i] - c.y)) + (en.z * (p.z[i] - c.z));
            active[i] &= mask(!(d <= 0.0));
        }
    }
    // Shading normal (`TriFrame::normal`), in three loops of few live values each (the lane
    // loops are unrolled across the whole row: fewer spills).
    let (mut wa, mut wb) = ([0f32; W], [0f32; W]);
    for i in 0..W {
        let (px, py, pz) = (p.x[i], p.y[i], p.z[i]);
        let (cb, ng, b) = (f.cb(i), f.ng(i), f.b(i));
        let (bx, by, bz) = (px - b.x, py - b.y, pz - b.z);
        let (cx, cy, cz) = (cb.y * bz - by * cb.z, cb.z * bx - bz * cb.x, cb.x * by - bx * cb.y);
        wa[i] = ((cx * ng.x) + (cy * ng.y) + (cz * ng.z)) / f.area2(i);
    }
    for i in 0..W {
        let (px, py, pz) = (p.x[i], p.y[i], p.z[i]);
        let (ac, ng, c) = (f.ac(i), f.ng(i), f.c(i));
        let (qx, qy, qz) = (px - c.x, py - c.y, pz - c.z);
        let (dx, dy, dz) = (ac.y * qz - qy * ac.z, ac.z * qx - qz * ac.x, ac.x * qy - qx * ac.y);
        wb[i] = ((dx * ng.x) + (dy * ng.y) + (dz * ng.z)) / f.area2(i);
    }
    let mut n = V3::ZERO;
    for i in 0..W {
        let (wa, wb) = (wa[i], wb[i]);
        let wc = 1.0 - wa - wb;
        let (n0, n1, n2) = (f.normal(0, i), f.normal(1, i), f.normal(2, i));
        let mx = n0.x * wa + n1.x * wb + n2.x * wc;
        let my = n0.y * wa + n1.y * wb + n2.y * wc;
        let mz = n0.z * wa + n1.z * wb + n2.z * wc;
        let rcp = 1.0 / ((mx * mx) + (my * my) + (mz * mz)).sqrt();
        // `normalize_or_zero` succeeded (and the triangle is not degenerate). Then the result is
        // a unit vector, never all zeros (its largest component is ≥ 0.4 even for a subnormal
        // squared length), so "zero → geometric normal" is exactly "not ok → geometric normal".
        let ok = f.area2(i) > 0.0 && rcp > 0.0 && rcp < f32::INFINITY;
        let g = f.ng_unit(i);
        let (px, py, pz) = (p.x[i], p.y[i], p.z[i]);
        let flip = (g.x * (eye.x - px)) + (g.y * (eye.y - py)) + (g.z * (eye.z - pz)) < 0.0;
        // Negation as a sign-bit flip (what `-x` is).
        let sign = mask(flip) & 0x8000_0000;
        let pick = |m: f32, g: f32| f32::from_bits((if ok { m * rcp } else { g }).to_bits() ^ sign);
        n.x[i] = pick(mx, g.x);
        n.y[i] = pick(my, g.y);
        n.z[i] = pick(mz, g.z);
    }
    // l = normalize_or_zero(centre - p); n·l; diffuse.
    let c = light.center;
    let mut l = V3::ZERO;
    for i in 0..W {
        let (lx, ly, lz) = (c.x - p.x[i], c.y - p.y[i], c.z - p.z[i]);
        let rcp = 1.0 / ((lx * lx) + (ly * ly) + (lz * lz)).sqrt();
        let ok = rcp > 0.0 && rcp < f32::INFINITY;
        let (lx, ly, lz) = if ok { (lx * rcp, ly * rcp, lz * rcp) } else { (0.0, 0.0, 0.0) };
        l.x[i] = lx;
        l.y[i] = ly;
        l.z[i] = lz;
        let ndl = (n.x[i] * lx) + (n.y[i] * ly) + (n.z[i] * lz);
        active[i] &= mask(!(ndl <= 0.0));
        let bc = f.base_color(i);
        out.x[i] = bc.x * ndl;
        out.y[i] = bc.y * ndl;
        out.z[i] = bc.z * ndl;
    }
    if (0..W).any(|i| active[i] != 0 && f.specular(i) > 0.0) {
        // A material option, rare: per lane with glam and powf.
        for i in 0..W {
            if active[i] != 0 && f.specular(i) > 0.0 {
                let h = (l.get(i) + (eye - p.get(i)).normalize_or_zero()).normalize_or_zero();
                out.set(i, out.get(i) + Vec3::splat(f.specular(i) * n.get(i).dot(h).max(0.0).powf(f.shininess(i))));
            }
        }
    }
    for i in 0..W {
        out.x[i] *= light.e.x;
        out.y[i] *= light.e.y;
        out.z[i] *= light.e.z;
    }
}

/// Pixels of a tile waiting to be shaded together, each on its own triangle: tile index,
/// receiver point, triangle.
struct Batch {
    len: usize,
    at: [usize; W],
    p: V3,
    tri: [(u32, u32); W],
    a: V3,
    lanes: Lanes,
}

impl Batch {
    fn new() -> Batch {
        let z = V3::ZERO;
        let lanes = Lanes {
            b: z,
            c: z,
            cb: z,
            ac: z,
            ng: z,
            area2: [0.0; W],
            ng_unit: z,
            normals: [z; 3],
            base_color: z,
            specular: [0.0; W],
            shininess: [1.0; W],
        };
        Batch { len: 0, at: [0; W], p: z, tri: [(0, 0); W], a: z, lanes }
    }
    /// Adds a pixel: tile index, receiver point, what it sees, its base colour.
    #[inline]
    fn push(&mut self, at: usize, p: Vec3, g: &GPixel, base: Vec3) {
        let i = self.len;
        self.at[i] = at;
        self.p.set(i, p);
        self.tri[i] = (g.mesh, g.tri);
        self.lanes.base_color.set(i, base);
        self.len += 1;
    }
    #[inline(always)]
    fn flush(&mut self, scene: &Scene, view: &View, light: &LightTerms, tile: &mut [Vec3]) {
        let n = self.len;
        if n == 0 {
            return;
        }
        // Gather in stages, all lanes' loads of one stage independent of each other (the corner
        // indices, then the corners: cache misses on a large mesh, overlapped this way).
        let mut idx = [[0usize; 3]; W];
        for i in 0..n {
            let (mesh, tri) = self.tri[i];
            idx[i] = scene.meshes[mesh as usize].indices[tri as usize].map(|v| v as usize);
        }
        for i in 0..n {
            let m = &scene.meshes[self.tri[i].0 as usize];
            let [ia, ib, ic] = idx[i];
            self.a.set(i, m.positions[ia]);
            self.lanes.b.set(i, m.positions[ib]);
            self.lanes.c.set(i, m.positions[ic]);
            for (k, &v) in idx[i].iter().enumerate() {
                self.lanes.normals[k].set(i, m.normals[v]);
            }
            let mat = &m.material;
            self.lanes.specular[i] = mat.specular;
            self.lanes.shininess[i] = mat.shininess;
        }
        self.lanes.frames_from_corners(&self.a);
        let mut active: [u32; W] = std::array::from_fn(|i| mask(i < n));
        let mut out = V3::ZERO;
        shade_lanes(view, light, &self.lanes, &self.p, &mut active, &mut out);
        for i in 0..n {
            if active[i] != 0 {
                tile[self.at[i]] = out.get(i);
            }
        }
        self.len = 0;
    }
}

/// `emission[i]`: the radiance scale of light i this frame (colour × intensity, times the mean
/// texel radiance for a textured light: the V-buffer then holds the covered fraction per channel).
pub fn shade(scene: &Scene, view: &View, gbuf: &GBuffer, emission: &[Vec3], sequential: bool) -> Shading {
    // Base colours that vary over a surface (textures, vertex colours): one buffer, only for a
    // scene that has such a mesh.
    let varying: Vec<bool> = scene.meshes.iter().map(|m| m.has_varying_color()).collect();
    let albedo = varying.contains(&true).then(|| albedo(scene, view, gbuf, &varying, sequential));
    // Ambient: an element-wise map of the G-buffer straight into a buffer of the same grid (one
    // pass instead of a fill and a tile pass over it; padding pixels are not hit and get the
    // background, as `TiledBuffer::new` gives them). Element-wise, so how rayon splits the map
    // cannot change a value; the sequential path maps on the calling thread.
    let ambient_of: Vec<Vec3> = scene.meshes.iter().map(|m| scene.ambient * m.material.base_color).collect();
    let amb = |g: &GPixel| if g.is_hit() { ambient_of[g.mesh as usize] } else { scene.background };
    let g = &gbuf.pixels.data;
    let data = match &albedo {
        None if sequential => g.iter().map(amb).collect(),
        None => g.par_iter().map(amb).collect(),
        Some(a) => {
            let amb = |(g, a): (&GPixel, &Vec3)| if g.is_hit() && varying[g.mesh as usize] { scene.ambient * *a } else { amb(g) };
            if sequential { g.iter().zip(&a.data).map(amb).collect() } else { g.par_iter().zip(&a.data).map(amb).collect() }
        }
    };
    let ambient = TiledBuffer { grid: gbuf.pixels.grid, data };
    let materials: Vec<&Material> = scene.meshes.iter().map(|m| &m.material).collect();
    let surface = Surfaces { materials: &materials, varying: &varying, albedo: albedo.as_ref() };
    let direct = scene
        .lights
        .iter()
        .zip(emission)
        .map(|(light, &e)| {
            let mut buf = filled_tiled_buffer(view.width, view.height, Vec3::ZERO, sequential);
            let emit_n = light.emitting_normal();
            let lt = LightTerms { center: light.center, emit_n, e };
            buf.for_each_tile(sequential, |c, tile| shade_tile(scene, view, &lt, &surface, gbuf.pixels.tile(c.index), &c, tile));
            buf
        })
        .collect();
    Shading { ambient, direct }
}

/// The per-pixel base colour (tiled like the G-buffer) of the meshes marked `varying`
/// ([`Mesh::albedo`] at the receiver point's barycentric weights, clamped to the triangle);
/// other pixels get their material's colour, background pixels zero. The receiver point is the
/// shading pass's own (`eye + dir·t` per tile row).
///
/// [`Mesh::albedo`]: crate::scene::Mesh::albedo
pub fn albedo(scene: &Scene, view: &View, gbuf: &GBuffer, varying: &[bool], sequential: bool) -> TiledBuffer<Vec3> {
    let mipmapped: Vec<bool> = scene.meshes.iter().map(|m| m.has_mipmapped_texture()).collect();
    let steps = pixel_steps(view);
    let mut buf = filled_tiled_buffer(view.width, view.height, Vec3::ZERO, sequential);
    buf.for_each_tile(sequential, |c, tile| {
        let g = gbuf.pixels.tile(c.index);
        let cols = tile_columns(view, &c);
        let mut last: Option<((u32, u32), TriFrame)> = None;
        for y in c.y0..c.y1 {
            let dirs = row_dirs(view, &cols, view.ray_row(y));
            let base = c.local(c.x0, y);
            for k in 0..(c.x1 - c.x0) as usize {
                let gp = g[base + k];
                if !gp.is_hit() {
                    continue;
                }
                let m = &scene.meshes[gp.mesh as usize];
                tile[base + k] = if varying[gp.mesh as usize] {
                    let key = (gp.mesh, gp.tri);
                    let frame = match last {
                        Some((k, f)) if k == key => f,
                        _ => TriFrame::new(scene, gp.mesh, gp.tri),
                    };
                    last = Some((key, frame));
                    pixel_albedo(m, gp.tri, &frame, view.eye, dirs.get(k), gp.t, mipmapped[gp.mesh as usize].then_some(steps))
                } else {
                    m.material.base_color
                };
            }
        }
    });
    buf
}

/// The change of the camera ray direction from one pixel to the next one right and down
/// ([`View::ray_dir`] is affine in the pixel coordinates).
pub(crate) fn pixel_steps(view: &View) -> [Vec3; 2] {
    [(view.ray_col(1) - view.ray_col(0)).as_vec3(), (view.ray_row(1) - view.ray_row(0)).as_vec3()]
}

/// One pixel's base colour: the mesh's albedo at the receiver point `eye + dir·t` of triangle
/// `tri`, its texture filtered over the footprint the neighbouring pixels' rays (`dir + step`)
/// bound on the triangle's plane when `steps` are given (a mipmapped texture).
#[inline]
fn pixel_albedo(m: &crate::scene::Mesh, tri: u32, frame: &TriFrame, eye: Vec3, dir: Vec3, t: f32, steps: Option<[Vec3; 2]>) -> Vec3 {
    let w = frame.weights(eye + dir * t);
    let next = steps.map(|[sx, sy]| [frame.plane_weights(eye, dir + sx), frame.plane_weights(eye, dir + sy)]);
    m.albedo_footprint(tri as usize, w, next)
}

/// What [`shade_tile`] reads of the surfaces: per mesh its material and whether its base
/// colour varies, and then the frame's albedo buffer.
struct Surfaces<'a> {
    materials: &'a [&'a Material],
    varying: &'a [bool],
    albedo: Option<&'a TiledBuffer<Vec3>>,
}

/// The direct term of one light over one tile.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "x86_64+sse4.1", "aarch64+neon"))]
fn shade_tile(scene: &Scene, view: &View, light: &LightTerms, surf: &Surfaces, g: &[GPixel], c: &TileCoord, tile: &mut [Vec3]) {
    let albedo = surf.albedo.map(|a| a.tile(c.index));
    let cols = tile_columns(view, c);
    let width = (c.x1 - c.x0) as usize;
    let mut batch = Batch::new();
    let mut last: Option<((u32, u32), TriFrame)> = None;
    for y in c.y0..c.y1 {
        let row = view.ray_row(y);
        let base = c.local(c.x0, y);
        let grow = &g[base..base + W];
        let dirs = row_dirs(view, &cols, row);
        let mut i = 0;
        while i < width {
            let gp = grow[i];
            if !gp.is_hit() {
                i += 1;
                continue;
            }
            let mut j = i + 1;
            while j < width && grow[j].mesh == gp.mesh && grow[j].tri == gp.tri {
                j += 1;
            }
            let mat = surf.materials[gp.mesh as usize];
            let varies = surf.varying[gp.mesh as usize];
            let base_of = |k: usize| match albedo {
                Some(a) if varies => a[base + k],
                _ => mat.base_color,
            };
            if j - i >= MIN_RUN {
                // A run on one triangle (the frame is usually the previous run's: a large
                // triangle spans whole rows).
                let key = (gp.mesh, gp.tri);
                let frame = match last {
                    Some((k, f)) if k == key => f,
                    _ => TriFrame::new(scene, gp.mesh, gp.tri),
                };
                last = Some((key, frame));
                let mut p = V3::ZERO;
                for k in 0..W {
                    let t = grow[k].t;
                    p.x[k] = view.eye.x + dirs.x[k] * t;
                    p.y[k] = view.eye.y + dirs.y[k] * t;
                    p.z[k] = view.eye.z + dirs.z[k] * t;
                }
                let mut active: [u32; W] = std::array::from_fn(|k| mask(k >= i && k < j));
                let mut colors = V3::ZERO;
                for k in 0..W {
                    colors.set(k, if k >= i && k < j { base_of(k) } else { mat.base_color });
                }
                let mut out = V3::ZERO;
                shade_lanes(view, light, &Shared { f: frame, mat, base: colors }, &p, &mut active, &mut out);
                for k in i..j {
                    if active[k] != 0 {
                        tile[base + k] = out.get(k);
                    }
                }
            } else {
                for k in i..j {
                    batch.push(base + k, view.eye + dirs.get(k) * grow[k].t, &gp, base_of(k));
                    if batch.len == W {
                        batch.flush(scene, view, light, tile);
                    }
                }
            }
            i = j;
        }
    }
    batch.flush(scene, view, light, tile);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::receiver_point;

    /// The shading normal as it was first written (per pixel, from the mesh): the oracle the
    /// per-triangle [`TriFrame`] must match bit for bit.
    fn shading_normal_reference(scene: &Scene, mesh: u32, tri: u32, p: Vec3, eye: Vec3) -> Vec3 {
        let m = &scene.meshes[mesh as usize];
        let [ia, ib, ic] = m.indices[tri as usize];
        let (a, b, c) = (m.positions[ia as usize], m.positions[ib as usize], m.positions[ic as usize]);
        let ng = (b - a).cross(c - a);
        let area2 = ng.length_squared();
        let mut n = if area2 > 0.0 {
            let wa = (c - b).cross(p - b).dot(ng) / area2;
            let wb = (a - c).cross(p - c).dot(ng) / area2;
            let wc = 1.0 - wa - wb;
            (m.normals[ia as usize] * wa + m.normals[ib as usize] * wb + m.normals[ic as usize] * wc).normalize_or_zero()
        } else {
            Vec3::ZERO
        };
        let ng = ng.normalize_or_zero();
        if n == Vec3::ZERO {
            n = ng;
        }
        if ng.dot(eye - p) < 0.0 { -n } else { n }
    }

    /// The shading pass as first written (per pixel, no batching): the oracle for `shade`.
    fn shade_reference(scene: &Scene, view: &View, gbuf: &GBuffer, emission: &[Vec3]) -> Shading {
        let mut ambient = TiledBuffer::new(view.width, view.height, scene.background);
        let mut direct: Vec<TiledBuffer<Vec3>> =
            scene.lights.iter().map(|_| TiledBuffer::new(view.width, view.height, Vec3::ZERO)).collect();
        for y in 0..view.height {
            for x in 0..view.width {
                let Some(h) = gbuf.hit(x, y) else { continue };
                let i = ambient.index(x, y);
                let p = receiver_point(view, x, y, h.t);
                let m = &scene.meshes[h.mesh as usize];
                let base = if m.has_varying_color() {
                    let frame = TriFrame::new(scene, h.mesh, h.tri);
                    let steps = m.has_mipmapped_texture().then(|| pixel_steps(view));
                    pixel_albedo(m, h.tri, &frame, view.eye, view.ray_dir(x, y), h.t, steps)
                } else {
                    m.material.base_color
                };
                ambient.data[i] = scene.ambient * base;
                for ((light, &e), buf) in scene.lights.iter().zip(emission).zip(&mut direct) {
                    let emit_n = light.emitting_normal();
                    if let Some(en) = emit_n
                        && en.dot(p - light.center) <= 0.0
                    {
                        continue;
                    }
                    let n = shading_normal_reference(scene, h.mesh, h.tri, p, view.eye);
                    let l = (light.center - p).normalize_or_zero();
                    let ndl = n.dot(l);
                    if ndl <= 0.0 {
                        continue;
                    }
                    let mat = &scene.meshes[h.mesh as usize].material;
                    let mut col = base * ndl;
                    if mat.specular > 0.0 {
                        let hv = (l + (view.eye - p).normalize_or_zero()).normalize_or_zero();
                        col += Vec3::splat(mat.specular * n.dot(hv).max(0.0).powf(mat.shininess));
                    }
                    buf.data[i] = col * e;
                }
            }
        }
        Shading { ambient, direct }
    }

    fn bits(b: &TiledBuffer<Vec3>) -> Vec<[u32; 3]> {
        b.data.iter().map(|v| v.to_array().map(f32::to_bits)).collect()
    }

    #[test]
    fn shade_matches_the_per_pixel_reference_bit_for_bit() {
        use crate::scene::{Light, Mesh, primitives};
        let mut scenes = vec![crate::scene::file::default_scene()];
        // A dense sphere (1–3 pixel triangles: the batched path) beside large triangles (runs),
        // specular and diffuse materials, rect, sphere and back-facing lights.
        let mut s = crate::scene::file::default_scene();
        let (sp, sn, si) = primitives::sphere(0.6, 300, 150);
        let mut mat = s.meshes[0].material.clone();
        mat.specular = 0.7;
        mat.shininess = 20.0;
        let meshes = std::sync::Arc::make_mut(&mut s.meshes);
        meshes.push(Mesh::new("dense", sp, Some(sn), si, glam::Mat4::from_translation(Vec3::new(-0.4, 0.7, 0.3)), mat.clone()).unwrap());
        // Textured and vertex-coloured meshes (the albedo buffer; runs and batches both), one
        // of them dense.
        let checker = crate::scene::texture::Texture {
            name: "checker".into(),
            width: 4,
            height: 3,
            texels: (0..12).map(|i| [(i * 20) as u8, (255 - i * 17) as u8, (i * 37 % 256) as u8, 255]).collect(),
            wrap_s: crate::scene::texture::Wrap::Repeat,
            wrap_t: crate::scene::texture::Wrap::MirroredRepeat,
            filter: crate::scene::texture::TexFilter::Linear,
            mips: Vec::new(),
        }
        .with_mipmaps();
        for (k, (rings, at)) in [(8u32, Vec3::new(0.9, 0.5, 0.9)), (120, Vec3::new(-1.2, 0.4, 1.0))].into_iter().enumerate() {
            let (sp, sn, si) = primitives::sphere(0.35, rings * 2, rings);
            let uvs = sp.iter().map(|p| glam::Vec2::new(p.x * 3.0 + p.z, p.y * 2.0)).collect();
            let colors = sp.iter().map(|p| (*p + Vec3::splat(0.5)).abs()).collect();
            let data = crate::scene::VertexData { uvs: Some(uvs), colors: (k == 1).then_some(colors) };
            let tex_mat = Material { base_color_texture: Some(std::sync::Arc::new(checker.clone())), ..mat.clone() };
            meshes.push(Mesh::with_vertex_data("tex", sp, Some(sn), data, si, glam::Mat4::from_translation(at), tex_mat, 40.0).unwrap());
        }
        for (i, m) in meshes.iter_mut().enumerate() {
            if i % 2 == 0 {
                m.material.specular = 0.4;
            }
        }
        let c = s.lights[0].center;
        s.lights.push(Light::sphere(c + Vec3::new(-1.0, 0.3, 1.2), 0.2));
        s.lights.push(Light::rect(c + Vec3::new(0.5, -0.4, -1.0), Vec3::Z, Vec3::X));
        s.camera.width = 203;
        s.camera.height = 157;
        scenes.push(s);
        for scene in &scenes {
            let view = View::new(&scene.camera);
            let (g, _) = crate::raster::rasterize(scene, &view, true);
            let emission: Vec<Vec3> = scene.lights.iter().enumerate().map(|(i, l)| l.emission() * (1.0 + i as f32)).collect();
            let gold = shade_reference(scene, &view, &g, &emission);
            for seq in [true, false] {
                let got = shade(scene, &view, &g, &emission, seq);
                assert!(bits(&got.ambient) == bits(&gold.ambient), "ambient");
                for (a, b) in got.direct.iter().zip(&gold.direct) {
                    for (i, (p, q)) in bits(a).iter().zip(bits(b)).enumerate() {
                        assert_eq!(*p, q, "direct, tiled index {i}");
                    }
                }
            }
        }
    }

    #[test]
    fn lane_kernel_matches_the_scalar_definition_on_extreme_frames() {
        // Vertex normals that make `normalize_or_zero` fail or nearly fail (zero, subnormal,
        // tiny, huge, infinite, NaN), degenerate triangles, both facings, points on both sides.
        let specials = [0.0, -0.0, 1e-45, 1e-40, 2.6e-23, 1e-20, 1.0, -1.0, 3e38, f32::INFINITY, f32::NAN];
        let mut seed = 0x1234_5678_9abc_def0u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let scene = crate::scene::file::default_scene();
        let view = View::new(&scene.camera);
        let mat = Material { specular: 0.5, ..scene.meshes[0].material.clone() };
        for round in 0..400 {
            let light = LightTerms {
                center: Vec3::new(rnd() * 4.0 - 2.0, 2.0 + rnd(), rnd() * 4.0 - 2.0),
                emit_n: if round % 2 == 0 { Some(Vec3::NEG_Y) } else { None },
                e: Vec3::new(1.0, 0.5, 2.0),
            };
            let mut batch = Batch::new();
            let mut want = Vec::new();
            for i in 0..W {
                let v = |r: &mut dyn FnMut() -> f32| Vec3::new(r() * 2.0 - 1.0, r() * 0.5, r() * 2.0 - 1.0);
                let a = v(&mut rnd);
                let b = if i % 5 == 0 { a } else { v(&mut rnd) };
                let c = v(&mut rnd);
                let special = |r: &mut dyn FnMut() -> f32| specials[(r() * specials.len() as f32) as usize % specials.len()];
                let normals = [0, 1, 2]
                    .map(|_| if rnd() < 0.5 { Vec3::new(special(&mut rnd), special(&mut rnd), special(&mut rnd)) } else { v(&mut rnd) });
                let p = a * 0.3 + b * 0.3 + c * 0.4 + Vec3::splat(rnd() * 1e-3);
                let frame = TriFrame::from_vertices(a, b, c, normals);
                // The scalar definition (`shade` before the lane kernel).
                let mut expect = None;
                if !light.emit_n.is_some_and(|en| en.dot(p - light.center) <= 0.0) {
                    let n = frame.normal(p, view.eye);
                    let l = (light.center - p).normalize_or_zero();
                    let ndl = n.dot(l);
                    if !(ndl <= 0.0) {
                        let h = (l + (view.eye - p).normalize_or_zero()).normalize_or_zero();
                        let col = mat.base_color * ndl + Vec3::splat(mat.specular * n.dot(h).max(0.0).powf(mat.shininess));
                        expect = Some(col * light.e);
                    }
                }
                want.push(expect);
                let k = batch.len;
                batch.at[k] = i;
                batch.p.set(k, p);
                batch.a.set(k, a);
                batch.lanes.b.set(k, b);
                batch.lanes.c.set(k, c);
                for (j, nv) in normals.iter().enumerate() {
                    batch.lanes.normals[j].set(k, *nv);
                }
                batch.lanes.base_color.set(k, mat.base_color);
                batch.lanes.specular[k] = mat.specular;
                batch.lanes.shininess[k] = mat.shininess;
                batch.len += 1;
            }
            batch.lanes.frames_from_corners(&batch.a);
            let mut active = [u32::MAX; W];
            let mut out = V3::ZERO;
            shade_lanes(&view, &light, &batch.lanes, &batch.p, &mut active, &mut out);
            for (i, w) in want.iter().enumerate() {
                let got = (active[i] != 0).then(|| out.get(i));
                assert_eq!(
                    got.map(|v| v.to_array().map(f32::to_bits)),
                    w.map(|v| v.to_array().map(f32::to_bits)),
                    "round {round} lane {i}"
                );
            }
        }
    }

    #[test]
    fn receiver_points_and_normals_match_the_per_pixel_definitions() {
        // (Also a degenerate triangle: `TriFrame::normal` computes its weights and drops them.)
        let z = Vec3::ZERO;
        let f = TriFrame::from_vertices(Vec3::X, Vec3::X * 2.0, Vec3::X * 3.0, [Vec3::Y, Vec3::Z, Vec3::X]);
        assert_eq!(f.area2, 0.0);
        assert_eq!(f.normal(Vec3::ONE, z), z);
        let scene = crate::scene::file::default_scene();
        let view = View::new(&scene.camera);
        let (g, _) = crate::raster::rasterize(&scene, &view, true);
        let mut n = 0;
        for ti in 0..g.pixels.grid.tile_count() {
            let c = g.pixels.grid.coord(ti);
            let cols = tile_columns(&view, &c);
            for y in c.y0..c.y1 {
                let row = view.ray_row(y);
                let dirs = row_dirs(&view, &cols, row);
                for x in c.x0..c.x1 {
                    let gp = *g.pixels.get(x, y);
                    let t = if gp.is_hit() { gp.t } else { 1.0 + x as f32 * 0.01 };
                    let p = view.eye + dirs.get((x - c.x0) as usize) * t;
                    assert_eq!(p.to_array().map(f32::to_bits), receiver_point(&view, x, y, t).to_array().map(f32::to_bits), "({x},{y})");
                    if gp.is_hit() {
                        let a = shading_normal(&scene, gp.mesh, gp.tri, p, view.eye);
                        let b = shading_normal_reference(&scene, gp.mesh, gp.tri, p, view.eye);
                        assert_eq!(a.to_array().map(f32::to_bits), b.to_array().map(f32::to_bits), "({x},{y})");
                        n += 1;
                    }
                }
            }
        }
        assert!(n > 10000);
    }
}
