//! Visibility pass 1 (paper §3.2.1): takes silhouette edges and the G-buffer, produces the
//! V-buffer's hard shadow term `1 − H(p)`. The V-buffer starts at `1 − (volumes containing the
//! eye)`; each hard shadow quad (the edge extruded away from the light point to infinity) is
//! rasterized from the eye through the tile bins, and where the eye ray crosses it before
//! reaching p, front-facing quads subtract their multiplicity and back-facing ones add it.
//!
//! Robustness (instead of z-fail, and provably equivalent to counting the volume along the
//! whole segment eye→p): the quad footprint is rasterized with eye-space edge functions over
//! its homogeneous vertices (finite edge points and the two points at infinity), so it needs no
//! near-plane clipping and loses nothing when the near plane cuts a volume; "the quad is in front
//! of p" is decided by the exact side test of p against the quad's plane (the same function
//! pass 2 uses for its sign, so both passes always agree). Caps are never crossed on eye→p (p is
//! the first surface on that segment), and the count at the eye comes from
//! [`crate::silhouette::Silhouette::eye_count`]. Hence `H(p) = count(eye) + Σ signed crossings`.

use crate::raster::edge::EdgeFn;
use crate::raster::tiles::{Bins, PixelRect, TILE, TileCoord, TiledBuffer};
use crate::raster::{GBuffer, View, receiver_point};
use crate::scene::{Aabb, Scene};
use crate::silhouette::{self, SilhouetteEdge};
use glam::{DVec3, DVec4, Vec3};

/// The semi-infinite hard shadow quad of one silhouette edge, seen from light point `lc`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadowQuad {
    pub e0: Vec3,
    pub e1: Vec3,
    pub lc: Vec3,
    /// `(e0 − lc) × (e1 − lc)`: points out of the shadow volume.
    pub n: Vec3,
    pub mult: i32,
}

impl ShadowQuad {
    pub fn new(e: &SilhouetteEdge, lc: Vec3) -> ShadowQuad {
        let n = ((e.e0 - lc).as_dvec3().cross((e.e1 - lc).as_dvec3())).as_vec3();
        ShadowQuad { e0: e.e0, e1: e.e1, lc, n, mult: e.mult }
    }
    /// The point the side test measures from: the edge's first endpoint, on the plane like the
    /// light centre, but near the receivers the edge shadows. Measured from the light centre,
    /// `p − lc` rounds at the light's distance: a light 1000 away put receivers up to ~6e-5 on
    /// the wrong side (a band of pixels along the hard shadow boundary, V off by up to 0.05 in
    /// the far-light stiff case); from `e0` the error is that of the receiver-to-edge distance.
    #[inline]
    pub fn anchor(&self) -> Vec3 {
        self.e0
    }
    /// Signed side of `p` w.r.t. the quad's plane (≥ 0: outside the volume, "positive half
    /// space"): `n·(p − e0)` in f32. The one definition both passes (and the GPU's) use.
    #[inline]
    pub fn side(&self, p: Vec3) -> f32 {
        self.n.dot(p - self.anchor())
    }
}

/// A quad after screen setup.
#[derive(Clone, Copy, Debug)]
pub struct QuadRaster {
    pub edges: [EdgeFn; 4],
    pub eye_positive: bool,
    /// Added to V where the eye ray crosses the quad before p.
    pub delta: f32,
    pub rect: PixelRect,
    /// [`EdgeFn::inside`]'s tie decision (a pixel exactly on the edge) of each edge and of its
    /// negation, precomputed for the packet rows.
    pub tie_pos: [bool; 4],
    pub tie_neg: [bool; 4],
}

/// Footprint test for a polygon given as a LINE test (either orientation), with the exact tie
/// rule of [`EdgeFn::inside`] applied in the orientation the other edges agree on.
#[inline]
pub fn line_footprint(edges: &[EdgeFn; 4], x: f32, rows: &[f32; 4]) -> bool {
    let e = [edges[0].a * x + rows[0], edges[1].a * x + rows[1], edges[2].a * x + rows[2], edges[3].a * x + rows[3]];
    let pos = e.iter().zip(edges).all(|(&v, f)| f.inside(v));
    if pos {
        return true;
    }
    e.iter().zip(edges).all(|(&v, f)| f.neg().inside(-v))
}

/// Conservative pixel rectangle of a convex polygon given by eye-space homogeneous vertices
/// (w = 1 finite, w = 0 at infinity): the part in front of the eye, projected. Anything not
/// representable (NaN) gives the whole screen, never nothing.
pub fn homogeneous_rect(view: &View, verts: &[DVec4]) -> Option<PixelRect> {
    let full = PixelRect { x0: 0, y0: 0, x1: view.width, y1: view.height };
    // Keep the part with −z ≥ ε·w.
    let eps = view.near * 1e-3;
    let f = |v: &DVec4| -v.z - eps * v.w;
    let n = verts.len();
    let mut clipped: Vec<DVec4> = Vec::with_capacity(n + 2);
    for i in 0..n {
        let (a, b) = (verts[i], verts[(i + 1) % n]);
        let (fa, fb) = (f(&a), f(&b));
        if fa >= 0.0 {
            clipped.push(a);
        }
        if (fa >= 0.0) != (fb >= 0.0) {
            let (pin, pout, din, dout) = if fa >= 0.0 { (a, b, fa, fb) } else { (b, a, fb, fa) };
            clipped.push(pin + (pout - pin) * (din / (din - dout)));
        }
    }
    if clipped.is_empty() {
        return None;
    }
    let r = &view.rays;
    let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for v in &clipped {
        let w = -v.z;
        if w <= 1e-300 {
            // At infinity parallel to the image plane: unbounded in the direction (x, y).
            let (dx, dy) = (v.x / r.bx, v.y / r.by);
            if dx > 0.0 {
                x1 = f64::INFINITY
            } else if dx < 0.0 {
                x0 = f64::NEG_INFINITY
            }
            if dy > 0.0 {
                y1 = f64::INFINITY
            } else if dy < 0.0 {
                y0 = f64::NEG_INFINITY
            }
            continue;
        }
        let (sx, sy) = r.project(DVec3::new(v.x, v.y, v.z));
        x0 = x0.min(sx);
        x1 = x1.max(sx);
        y0 = y0.min(sy);
        y1 = y1.max(sy);
    }
    if x0.is_nan() || x1.is_nan() || y0.is_nan() || y1.is_nan() {
        return Some(full);
    }
    PixelRect::from_screen_bounds(x0, y0, x1, y1, view.width, view.height)
}

/// Clips a convex polygon of homogeneous world points (w = 1 finite, w = 0 at infinity) to the
/// half-space `n·x + d·w ≥ 0`.
fn clip_homogeneous(poly: &[DVec4], n: DVec3, d: f64) -> Vec<DVec4> {
    let f = |v: &DVec4| n.dot(v.truncate()) + d * v.w;
    let mut out = Vec::with_capacity(poly.len() + 1);
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let (fa, fb) = (f(&a), f(&b));
        if fa >= 0.0 {
            out.push(a);
        }
        if (fa >= 0.0) != (fb >= 0.0) {
            let (pin, pout, din, dout) = if fa >= 0.0 { (a, b, fa, fb) } else { (b, a, fb, fa) };
            out.push(pin + (pout - pin) * (din / (din - dout)));
        }
    }
    out
}

/// Screen setup of a shadow quad. `receivers` bounds every receiver point in view: a crossing
/// of a segment eye→p with p inside it lies in every half-space of the box that also contains
/// the eye, so the quad is clipped to those for binning (the per-pixel test stays exact).
pub fn setup_quad(view: &View, q: &ShadowQuad, receivers: &Aabb) -> Option<QuadRaster> {
    let (lc, e0, e1) = (q.lc.as_dvec3(), q.e0.as_dvec3(), q.e1.as_dvec3());
    let mut poly = vec![e0.extend(1.0), e1.extend(1.0), (e1 - lc).extend(0.0), (e0 - lc).extend(0.0)];
    let eye = view.eye.as_dvec3();
    let (lo, hi) = (receivers.min.as_dvec3(), receivers.max.as_dvec3());
    let pad = 1e-4 * (hi - lo).length().max(1e-6);
    for a in 0..3 {
        let mut e = DVec3::ZERO;
        e[a] = 1.0;
        for (n, d) in [(e, -(lo[a] - pad)), (-e, hi[a] + pad)] {
            if n.dot(eye) + d >= 0.0 {
                poly = clip_homogeneous(&poly, n, d);
            }
        }
    }
    if poly.len() < 3 {
        return None;
    }
    let eye_verts: Vec<DVec4> = poly
        .iter()
        .map(|v| if v.w == 0.0 { view.dir_to_eye(v.truncate()).extend(0.0) } else { view.to_eye(v.truncate() / v.w).extend(1.0) })
        .collect();
    let rect = homogeneous_rect(view, &eye_verts)?;
    let r0 = view.to_eye(e0);
    let r1 = view.to_eye(e1);
    let r2 = view.dir_to_eye(e1 - lc);
    let r3 = view.dir_to_eye(e0 - lc);
    let vs = [r0, r1, r2, r3];
    let edges = std::array::from_fn(|i| EdgeFn::new(&view.rays, vs[i], vs[(i + 1) % 4]));
    let eye_positive = q.side(view.eye) >= 0.0;
    let delta = if eye_positive { -(q.mult as f32) } else { q.mult as f32 };
    let tie = |f: &EdgeFn| f.a > 0.0 || (f.a == 0.0 && f.b > 0.0);
    let (tie_pos, tie_neg) = (edges.map(|e| tie(&e)), edges.map(|e| tie(&e.neg())));
    Some(QuadRaster { edges, eye_positive, delta, rect, tie_pos, tie_neg })
}

/// Can the quad change any pixel of tile `t`? Its receivers must reach the far side of the quad's
/// plane, and the footprint must not miss the tile (edge functions at the tile's corner pixel
/// centres: affine, so their extremes over the tile are there).
fn quad_may_touch(s: &QuadRaster, q: &ShadowQuad, bounds: &Option<Aabb>, r: &PixelRect) -> bool {
    let Some(b) = bounds else { return false };
    let (lo, hi) = b.plane_range(q.n, -q.n.dot(q.anchor()));
    // The per-pixel test is `q.side(p) = n·(p − e0)` in f32; the box range is computed another
    // way, so widen it by a margin far above both roundings (a pixel culled here that the
    // per-pixel test would count would break the agreement with pass 2's sign).
    let margin = 1e-4 * q.n.abs().dot(b.min.abs().max(b.max.abs()) + q.anchor().abs());
    let far_side_reachable = if s.eye_positive { lo < margin } else { hi >= -margin };
    if !far_side_reachable {
        return false;
    }
    let (x0, x1, y0, y1) = (r.x0 as f32, (r.x1 - 1) as f32, r.y0 as f32, (r.y1 - 1) as f32);
    let (mut pos, mut neg) = (true, true);
    for e in &s.edges {
        let v = [e.eval(x0, y0), e.eval(x1, y0), e.eval(x0, y1), e.eval(x1, y1)];
        let (mn, mx) = v.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
        // Affine, so the extremes are at the corners up to rounding: allow for it.
        let tol = 1e-5 * (e.a.abs() * x1.max(1.0) + e.b.abs() * y1.max(1.0) + e.c.abs());
        pos &= mx >= -tol;
        neg &= mn <= tol;
    }
    pos || neg
}

/// The receiver points of one tile in structure-of-arrays form, one [`TILE`]-wide row per
/// tile row: world coordinates (for the plane tests), light-frame coordinates (for the rect
/// coverage kernels) and which pixels see a surface. Built once per tile, on the stack.
pub struct TilePoints {
    pub world: [[[f32; TILE]; TILE]; 3],
    pub light: [[[f32; TILE]; TILE]; 3],
    /// 1 where the pixel sees a surface, else 0.
    pub valid: [[u32; TILE]; TILE],
    /// Some receiver is far from the light for f32 coverage ([`crate::coverage::LightFrame::is_far`]):
    /// decided once per tile, so the wedges of the other tiles skip the per-lane check.
    pub any_far: bool,
    /// The largest light-frame coordinate magnitude of the tile's receivers (0 without a rect
    /// frame; a NaN coordinate is ignored, as by the packet kernel's rescale check): with the
    /// light's and the edge's below [`crate::coverage::RESCALE_ABOVE`], no row of the tile
    /// needs the kernel's rescale, decided once per tile instead of per row.
    pub light_max: f32,
}

impl TilePoints {
    pub fn new(view: &View, gbuf: &GBuffer, c: TileCoord, frame: Option<&crate::coverage::LightFrame>) -> TilePoints {
        let mut tp = TilePoints {
            world: [[[f32::NAN; TILE]; TILE]; 3],
            light: [[[f32::NAN; TILE]; TILE]; 3],
            valid: [[0; TILE]; TILE],
            any_far: false,
            light_max: 0.0,
        };
        let g = gbuf.pixels.tile(c.index);
        for y in c.y0..c.y1 {
            let r = (y - c.y0) as usize;
            for x in c.x0..c.x1 {
                let i = (x - c.x0) as usize;
                let gp = g[c.local(x, y)];
                if !gp.is_hit() {
                    continue;
                }
                let p = receiver_point(view, x, y, gp.t);
                tp.valid[r][i] = 1;
                for k in 0..3 {
                    tp.world[k][r][i] = p[k];
                }
                if let Some(f) = frame {
                    let q = f.to_light(p);
                    for (k, q) in q.into_iter().enumerate() {
                        tp.light[k][r][i] = q;
                    }
                    tp.any_far |= f.is_far(q);
                    tp.light_max = tp.light_max.max(q[0].abs().max(q[1].abs()).max(q[2].abs()));
                }
            }
        }
        tp
    }
    /// Rows `2k` and `2k + 1` of one component as one packet of `2 × TILE` lanes.
    #[inline]
    pub fn pair<T>(rows: &[[T; TILE]; TILE], k: usize) -> &[T; 2 * TILE] {
        rows[2 * k..2 * k + 2].as_flattened().try_into().expect("two tile rows")
    }
    #[inline]
    pub fn point(&self, r: usize, i: usize) -> Vec3 {
        Vec3::new(self.world[0][r][i], self.world[1][r][i], self.world[2][r][i])
    }
    #[inline]
    pub fn light_point(&self, r: usize, i: usize) -> [f32; 3] {
        [self.light[0][r][i], self.light[1][r][i], self.light[2][r][i]]
    }
}

/// One row of a tile against one quad, [`TILE`] pixels at once: where the eye ray crosses the
/// quad before p (p on the far side of the quad's plane from the eye, [`ShadowQuad::side`], and
/// inside the footprint, [`line_footprint`] with its exact tie rule), add the quad's delta.
/// Every lane's decision is the scalar expression, so the result is the per-pixel loop's. Only
/// lanes `i0 ≤ i < i1` with `valid[i]` count; returns how many were tested.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "x86_64+sse4.1", "aarch64+neon"))]
#[allow(clippy::too_many_arguments)]
fn crossings_row(
    s: &QuadRaster,
    q: &ShadowQuad,
    rows: &[f32; 4],
    xs: &[f32; TILE],
    px: &[f32; TILE],
    py: &[f32; TILE],
    pz: &[f32; TILE],
    valid: &[u32; TILE],
    i0: usize,
    i1: usize,
    v: &mut [f32; TILE],
) -> u32 {
    let (tie_pos, tie_neg) = (s.tie_pos, s.tie_neg);
    let (n, lc) = (q.n, q.anchor());
    let mut tested = 0;
    for i in 0..TILE {
        let lane = valid[i] != 0 && i0 <= i && i < i1;
        tested += lane as u32;
        let side = n.x * (px[i] - lc.x) + n.y * (py[i] - lc.y) + n.z * (pz[i] - lc.z);
        let crossing = (side >= 0.0) != s.eye_positive;
        let (mut pos, mut neg) = (true, true);
        for k in 0..4 {
            let e = s.edges[k].a * xs[i] + rows[k];
            pos &= e > 0.0 || (e == 0.0 && tie_pos[k]);
            neg &= -e > 0.0 || (-e == 0.0 && tie_neg[k]);
        }
        let hit = lane && crossing && (pos || neg);
        v[i] += if hit { s.delta } else { 0.0 };
    }
    tested
}

/// Pass 1's screen setup and binning: each quad's [`QuadRaster`] (`None`: off screen) and the
/// per-tile quad lists (tile-culled against the receivers' bounds), as [`render`] uses them
/// (and the GPU backend uploads). `None` when no tile sees a surface.
pub fn bin(
    quads: &[ShadowQuad],
    view: &View,
    tile_bounds: &[Option<Aabb>],
    grid: &crate::raster::tiles::TileGrid,
) -> Option<(Vec<Option<QuadRaster>>, Bins)> {
    use rayon::prelude::*;
    let receivers = crate::raster::union_of(tile_bounds)?;
    // Per quad, in order (as `Bins::build_with`'s tile culling, in rayon's pool).
    let setups: Vec<Option<QuadRaster>> = quads.par_iter().map(|q| setup_quad(view, q, &receivers)).collect();
    let rects: Vec<Option<PixelRect>> = setups.iter().map(|s| s.map(|s| s.rect)).collect();
    let bins =
        Bins::build_with(grid, &rects, |i, t| quad_may_touch(setups[i].as_ref().unwrap(), &quads[i], &tile_bounds[t], &grid.rect(t)));
    Some((setups, bins))
}

/// Pass 1 over all tiles: `vbuf` must hold `1 − eye_count` on entry. Returns the number of
/// pixels whose footprint test ran.
pub fn render(
    quads: &[ShadowQuad],
    view: &View,
    gbuf: &GBuffer,
    tile_bounds: &[Option<Aabb>],
    vbuf: &mut TiledBuffer<f32>,
    sequential: bool,
) -> u64 {
    let grid = vbuf.grid;
    let Some(binned) = bin(quads, view, tile_bounds, &grid) else { return 0 };
    let tested = std::sync::atomic::AtomicU64::new(0);
    vbuf.for_each_tile(sequential, |c, tile| {
        let n = render_tile(quads, &binned, view, gbuf, c, tile);
        tested.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    });
    tested.into_inner()
}

/// One tile of [`render`] (`tile` holds `1 − eye_count` on entry), from [`bin`]'s output: the
/// same bits as the whole pass gives that tile. Returns the number of pixels tested.
pub fn render_tile(
    quads: &[ShadowQuad],
    (setups, bins): &(Vec<Option<QuadRaster>>, Bins),
    view: &View,
    gbuf: &GBuffer,
    c: TileCoord,
    tile: &mut [f32],
) -> u64 {
    let list = &bins.lists[c.index];
    if list.is_empty() {
        return 0;
    }
    let tp = TilePoints::new(view, gbuf, c, None);
    let mut xs = [0.0f32; TILE];
    for (i, x) in xs.iter_mut().enumerate() {
        *x = (c.x0 + i as u32) as f32;
    }
    let mut n = 0u64;
    for &qi in list {
        let q = &quads[qi as usize];
        let s = setups[qi as usize].as_ref().unwrap();
        let r = s.rect.intersect(&PixelRect { x0: c.x0, y0: c.y0, x1: c.x1, y1: c.y1 });
        let (i0, i1) = ((r.x0 - c.x0) as usize, (r.x1 - c.x0) as usize);
        for y in r.y0..r.y1 {
            let row = (y - c.y0) as usize;
            let yf = y as f32;
            let rows = [s.edges[0].row(yf), s.edges[1].row(yf), s.edges[2].row(yf), s.edges[3].row(yf)];
            let (p, v) = (&tp.world, &mut tile[row * TILE..(row + 1) * TILE]);
            n += crossings_row(s, q, &rows, &xs, &p[0][row], &p[1][row], &p[2][row], &tp.valid[row], i0, i1, v.try_into().unwrap()) as u64;
        }
    }
    n
}

/// Hard shadow visibility (1 lit, 0 shadowed) of every pixel from a point light at `point`,
/// computed with the hard shadow volume pass (silhouettes from `point`, shadow quads).
/// Row-major, `width * height`; background pixels are 1.
pub fn point_light_visibility(scene: &Scene, view: &View, gbuf: &GBuffer, point: Vec3, sequential: bool) -> Vec<f32> {
    let adj = silhouette::adjacency_for(scene);
    let bounds = gbuf.tile_bounds(view);
    point_light_visibility_with(scene, &adj, &bounds, view, gbuf, point, sequential).0
}

/// As [`point_light_visibility`], with the per-frame precomputations (adjacency, tile bounds)
/// passed in (for many samples per frame); also returns the shadow pass's depth + V-buffer
/// traffic in bytes (§5.2 accounting, as in the renderer's stats).
pub fn point_light_visibility_with(
    scene: &Scene,
    adjacency: &[Option<silhouette::Adjacency>],
    tile_bounds: &[Option<Aabb>],
    view: &View,
    gbuf: &GBuffer,
    point: Vec3,
    sequential: bool,
) -> (Vec<f32>, u64) {
    let sil = silhouette::find(scene, adjacency, point, view.eye);
    let quads: Vec<ShadowQuad> = sil.edges.iter().map(|e| ShadowQuad::new(e, point)).collect();
    let mut v = TiledBuffer::new(view.width, view.height, 1.0 - sil.eye_count as f32);
    let tested = render(&quads, view, gbuf, tile_bounds, &mut v, sequential);
    let mask = gbuf.pixels.to_row_major();
    let out = v.to_row_major().iter().zip(mask).map(|(&v, g)| if g.is_hit() { v.clamp(0.0, 1.0) } else { 1.0 }).collect();
    (out, tested * 12)
}
