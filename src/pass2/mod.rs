//! Visibility pass 2 (paper §3.2.2): takes the wedges of all silhouette edges and the G-buffer,
//! adds each wedge's compensation to the V-buffer: for every pixel whose receiver point p lies
//! inside a wedge, `V −= m·s·coverage(p)` where s = +1 on the positive side of the edge's hard
//! shadow quad (subtract) and −1 on the umbra side (add), m the edge's multiplicity.
//!
//! Wedges go through the same tile machinery as triangles and quads: each wedge is clipped to
//! the bounds of the receivers in view and to the half-space in front of the eye, its vertices are
//! projected and it is binned into the tiles its screen rectangle overlaps (coarse raster); per
//! pixel the exact "is p inside the wedge" plane test replaces the paper's rasterization of the
//! wedge's front faces plus the same test (fine raster). This is also what closes the wedge when
//! the eye is inside it: nothing depends on which faces are front-facing.

pub mod wedge;

use crate::coverage::packet::{LANES, PacketEdge, rect_coverage_row, rect_coverage_row_unscaled, unscaled};
pub use crate::coverage::{Emitter, LightFrame};
use crate::coverage::{disk_edge_coverage, rect_edge_coverage};
use crate::pass1::ShadowQuad;
pub use crate::pass1::TilePoints;
use crate::raster::tiles::{Bins, PixelRect, TILE, TiledBuffer};
use crate::raster::{GBuffer, View};
use crate::scene::Aabb;
use glam::{DMat3, DVec3, Vec3};
pub use wedge::{MAX_PLANES, Wedge, classify_row, classify_row_early};

/// Screen rectangle of the convex region {wedge planes} ∩ `bounds` ∩ {in front of the eye}: the
/// receivers' box (padded) is clipped by each half-space as a vertex set in which every vertex
/// knows the planes it lies on (a bit mask). Two vertices sharing two planes may span an edge;
/// clipping cuts each such pair that straddles the plane. Every true edge is among those pairs
/// (its two faces), and a pair that is not an edge only adds a point inside the polytope, so
/// the vertex set stays exact for the bounding rectangle. No allocation; 4× fewer instructions
/// than enumerating plane triples (bunny, 3,184 wedges: 101M → 25M; tested equal to it).
pub fn wedge_rect(view: &View, w: &Wedge, bounds: &Aabb) -> Option<PixelRect> {
    const MAX_V: usize = 64;
    let (lo, hi) = (bounds.min.as_dvec3(), bounds.max.as_dvec3());
    let pad = 1e-4 * (hi - lo).length().max(1e-6);
    let (lo, hi) = (lo - DVec3::splat(pad), hi + DVec3::splat(pad));
    let mut v = [DVec3::ZERO; MAX_V];
    let mut m = [0u32; MAX_V];
    let mut n = 8;
    for i in 0..8 {
        let (bx, by, bz) = (i & 1, (i >> 1) & 1, (i >> 2) & 1);
        v[i] = DVec3::new([lo.x, hi.x][bx], [lo.y, hi.y][by], [lo.z, hi.z][bz]);
        m[i] = 1 << bx | 1 << (2 + by) | 1 << (4 + bz);
    }
    let eye = view.eye.as_dvec3();
    let scale = 1.0 + (hi - lo).length() + eye.length();
    let mut planes = [(DVec3::ZERO, 0.0f64); MAX_PLANES + 1];
    for (k, p) in w.planes().iter().enumerate() {
        planes[k] = (DVec3::new(p.x as f64, p.y as f64, p.z as f64), p.w as f64);
    }
    let np = w.planes().len();
    planes[np] = (view.forward, -view.forward.dot(eye) - view.near * 1e-3);
    for (k, &(pn, pd)) in planes[..np + 1].iter().enumerate() {
        let bit = 1u32 << (6 + k);
        // A vertex within rounding of the plane counts as on it (kept, and on the plane), like
        // the enumeration's tolerance: the rectangle may only grow.
        let tol = 1e-9 * scale * pn.length();
        let mut f = [0.0f64; MAX_V];
        for i in 0..n {
            f[i] = pn.dot(v[i]) + pd;
        }
        let (mut nv, mut nm, mut nn) = ([DVec3::ZERO; MAX_V], [0u32; MAX_V], 0usize);
        for i in 0..n {
            if f[i] >= -tol {
                if nn == MAX_V {
                    return wedge_rect_enumerated(view, w, bounds);
                }
                nv[nn] = v[i];
                nm[nn] = m[i] | if f[i] <= tol { bit } else { 0 };
                nn += 1;
            }
        }
        for i in 0..n {
            if f[i] <= tol {
                continue;
            }
            for j in 0..n {
                if f[j] >= -tol || (m[i] & m[j]).count_ones() < 2 {
                    continue;
                }
                if nn == MAX_V {
                    return wedge_rect_enumerated(view, w, bounds);
                }
                nv[nn] = v[i] + (v[j] - v[i]) * (f[i] / (f[i] - f[j]));
                nm[nn] = (m[i] & m[j]) | bit;
                nn += 1;
            }
        }
        if nn == 0 {
            return None;
        }
        (v, m, n) = (nv, nm, nn);
    }
    projected_rect(view, &v[..n])
}

/// Pixel rectangle of the projections of points in front of the eye (the whole screen if any
/// projection is not representable, never nothing).
fn projected_rect(view: &View, pts: &[DVec3]) -> Option<PixelRect> {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for p in pts {
        let (sx, sy) = view.rays.project(view.to_eye(*p));
        x0 = x0.min(sx);
        x1 = x1.max(sx);
        y0 = y0.min(sy);
        y1 = y1.max(sy);
    }
    if [x0, x1, y0, y1].iter().any(|v| v.is_nan()) {
        return Some(PixelRect { x0: 0, y0: 0, x1: view.width, y1: view.height });
    }
    PixelRect::from_screen_bounds(x0, y0, x1, y1, view.width, view.height)
}

/// [`wedge_rect`] by enumerating the vertices of the polytope (intersections of plane triples
/// inside all planes): the slow oracle the clipping version is tested against.
pub fn wedge_rect_enumerated(view: &View, w: &Wedge, bounds: &Aabb) -> Option<PixelRect> {
    let mut planes: Vec<(DVec3, f64)> = w.planes().iter().map(|p| (DVec3::new(p.x as f64, p.y as f64, p.z as f64), p.w as f64)).collect();
    let (lo, hi) = (bounds.min.as_dvec3(), bounds.max.as_dvec3());
    let pad = 1e-4 * (hi - lo).length().max(1e-6);
    for a in 0..3 {
        let mut e = DVec3::ZERO;
        e[a] = 1.0;
        planes.push((e, -(lo[a] - pad)));
        planes.push((-e, hi[a] + pad));
    }
    let eye = view.eye.as_dvec3();
    planes.push((view.forward, -view.forward.dot(eye) - view.near * 1e-3));
    let scale = 1.0 + (hi - lo).length() + eye.length();
    let tol = 1e-7 * scale;
    let mut pts: Vec<DVec3> = Vec::new();
    let n = planes.len();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let m = DMat3::from_cols(planes[i].0, planes[j].0, planes[k].0).transpose();
                let det = m.determinant();
                if det.abs() < 1e-12 {
                    continue;
                }
                let x = m.inverse() * -DVec3::new(planes[i].1, planes[j].1, planes[k].1);
                if planes.iter().all(|(nn, d)| nn.dot(x) + d >= -tol) {
                    pts.push(x);
                }
            }
        }
    }
    if pts.is_empty() {
        return None;
    }
    projected_rect(view, &pts)
}

/// Counters of one pass-2 run.
#[derive(Clone, Copy, Debug, Default)]
pub struct Pass2Counts {
    pub pixels_tested: u64,
    pub evaluations: u64,
}

/// How pass 2 gets an edge's coverage for a receiver point: exactly (rect or sphere, §3.2.2)
/// or from a precomputed coverage texture (§3.3). `Out` is f32, or RGB for textured lights.
pub trait Coverage: Sync {
    type Out: Copy;
    /// The rect light frame receiver points are transformed into once per tile (None: sphere).
    fn frame(&self) -> Option<&LightFrame>;
    /// Coverage of the light by `w`'s edge seen from p (`pl`: p in the light frame), given the
    /// side `s` of p w.r.t. the edge's quad plane.
    fn eval(&self, w: &Wedge, p: Vec3, pl: [f32; 3], s: f32) -> Self::Out;
    /// "No coverage".
    fn zero(&self) -> Self::Out;
    /// Coverage of the lanes of tile rows `2k, 2k + 1` (lane `i`: row `2k + i / TILE`, column
    /// `i % TILE`) that are `inside` the wedge (other lanes of `out` are left undefined), with
    /// their plane sides `s`. `packet`: the wedge's edge clipped
    /// for [`crate::coverage::packet`] (`None`: no part of it is on the emitting side). The
    /// default evaluates the scalar kernel lane by lane.
    #[allow(clippy::too_many_arguments)]
    fn eval_row(
        &self,
        w: &Wedge,
        packet: Option<&PacketEdge>,
        tp: &TilePoints,
        k: usize,
        inside: &[u32; LANES],
        s: &[f32; LANES],
        out: &mut [Self::Out; LANES],
    ) {
        let _ = packet;
        eval_lanes(self, w, tp, k, inside, s, out);
    }
}

/// The scalar kernel lane by lane (the default [`Coverage::eval_row`]).
fn eval_lanes<C: Coverage + ?Sized>(
    c: &C,
    w: &Wedge,
    tp: &TilePoints,
    k: usize,
    inside: &[u32; LANES],
    s: &[f32; LANES],
    out: &mut [C::Out; LANES],
) {
    for i in 0..LANES {
        if inside[i] != 0 {
            let (r, col) = (2 * k + i / TILE, i % TILE);
            out[i] = c.eval(w, tp.point(r, col), tp.light_point(r, col), s[i]);
        }
    }
}

/// Exact clipping coverage of a rect or sphere light, with the kernel to use for rects.
pub struct Exact(pub Emitter, pub Kernel);

impl Coverage for Exact {
    type Out = f32;
    fn zero(&self) -> f32 {
        0.0
    }
    fn eval_row(
        &self,
        w: &Wedge,
        packet: Option<&PacketEdge>,
        tp: &TilePoints,
        k: usize,
        inside: &[u32; LANES],
        s: &[f32; LANES],
        out: &mut [f32; LANES],
    ) {
        match (&self.0, self.1) {
            (Emitter::Rect(l), Kernel::Packet) => {
                let p = &tp.light;
                *out = match packet {
                    None => [0.0; LANES],
                    Some(e) => {
                        // The per-row rescale check only where the tile's inputs may need it.
                        let row = if unscaled(l.hu, l.hv, e, tp.light_max) { rect_coverage_row_unscaled } else { rect_coverage_row };
                        let (x, y, z) = (TilePoints::pair(&p[0], k), TilePoints::pair(&p[1], k), TilePoints::pair(&p[2], k));
                        row(l.hu, l.hv, e, x, y, z, s, inside)
                    }
                };
                // Receivers far from a small light: f64 instead (rare; see `LightFrame::is_far`).
                if tp.any_far {
                    for i in 0..LANES {
                        let (r, col) = (2 * k + i / TILE, i % TILE);
                        if inside[i] != 0 && l.is_far(tp.light_point(r, col)) {
                            out[i] = l.far_coverage(tp.point(r, col), w.quad.e0, w.quad.e1, s[i]);
                        }
                    }
                }
            }
            _ => eval_lanes(self, w, tp, k, inside, s, out),
        }
    }
    fn frame(&self) -> Option<&LightFrame> {
        match &self.0 {
            Emitter::Rect(l) => Some(l),
            Emitter::Sphere { .. } => None,
        }
    }
    #[inline]
    fn eval(&self, w: &Wedge, p: Vec3, pl: [f32; 3], s: f32) -> f32 {
        match &self.0 {
            Emitter::Rect(l) if l.is_far(pl) => l.far_coverage(p, w.quad.e0, w.quad.e1, s),
            Emitter::Rect(l) => rect_edge_coverage(l.hu, l.hv, pl, w.e0l, w.e1l, s),
            Emitter::Sphere { c, r } => {
                let f = sphere_frame(*c, p);
                // Far from a small sphere (more than FAR_LIGHT_SIZES diameters): f64, as for
                // rects (`LightFrame::is_far`).
                let reach = 2.0 * r * crate::coverage::FAR_LIGHT_SIZES;
                if !((p - *c).length_squared() <= reach * reach) {
                    let (p, e0, e1) = (f.to_light64(p), f.to_light64(w.quad.e0), f.to_light64(w.quad.e1));
                    return disk_edge_coverage(*r as f64, p, e0, e1, s as f64) as f32;
                }
                disk_edge_coverage(*r, f.to_light(p), f.to_light(w.quad.e0), f.to_light(w.quad.e1), s)
            }
        }
    }
}

/// Coverage from a precomputed 4D coverage texture (§3.3): the projected edge is clipped to
/// the light, and its endpoints index the texture (in the order the side `s` gives).
///
/// One addition to the paper: f(x1, y1, x2, y2) jumps where the clipped edge's line passes
/// through the light centre (the sector flips between nearly half the light and nearly
/// nothing), so texel interpolation across that line errs by up to ~0.1 (measured at n = 32).
/// Within `FALLBACK_TEXELS` texels of it — the receiver points right next to a hard shadow
/// boundary — the coverage is computed exactly instead (counted in `fallbacks`).
pub struct Textured<'a> {
    pub frame: LightFrame,
    pub tex: &'a crate::coverage::texture::CoverageTexture,
    pub filter: crate::coverage::texture::Filter,
    /// The light's texture, for the exact fallback (None: untextured).
    pub light_tex: Option<&'a crate::scene::LightTexture>,
}

/// Distance (in texels) from the light centre to the clipped edge's line below which
/// [`Textured`] computes the coverage exactly.
pub const FALLBACK_TEXELS: f32 = 1.5;

impl Coverage for Textured<'_> {
    type Out = [f32; 3];
    fn zero(&self) -> [f32; 3] {
        [0.0; 3]
    }
    fn frame(&self) -> Option<&LightFrame> {
        Some(&self.frame)
    }
    #[inline]
    fn eval(&self, w: &Wedge, _p: Vec3, pl: [f32; 3], s: f32) -> [f32; 3] {
        let (hu, hv) = (self.frame.hu, self.frame.hv);
        match crate::coverage::texture::clip_projected_edge(hu, hv, pl, w.e0l, w.e1l) {
            None => [0.0; 3],
            Some((a, b)) => {
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let texel = 2.0 * hu.max(hv) / self.tex.n() as f32;
                let dist = (a[0] * b[1] - a[1] * b[0]).abs();
                if dist < FALLBACK_TEXELS * texel * (dx * dx + dy * dy).sqrt() {
                    return match self.light_tex {
                        None => [rect_edge_coverage(hu, hv, pl, w.e0l, w.e1l, s); 3],
                        Some(_) => {
                            if s > 0.0 {
                                self.tex.exact(a, b)
                            } else {
                                self.tex.exact(b, a)
                            }
                        }
                    };
                }
                if s > 0.0 { self.tex.lookup(a, b, self.filter) } else { self.tex.lookup(b, a, self.filter) }
            }
        }
    }
}

/// Which coverage kernel pass 2 runs for rect lights with exact coverage.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Kernel {
    /// [`crate::coverage::packet`]: 16 receiver points per call, branch-free, SIMD (default).
    #[default]
    Packet,
    /// [`crate::coverage::rect_edge_coverage`] per pixel: the scalar gold path.
    Scalar,
}

/// Pass 2's coarse raster: each wedge's screen rectangle ([`wedge_rect`]; `None`: off screen)
/// and the per-tile wedge lists (tile-culled against the receivers' bounds), as [`render`] uses
/// them (and the GPU backend uploads). `None` when no tile sees a surface.
pub fn bin(
    wedges: &[Wedge],
    view: &View,
    tile_bounds: &[Option<Aabb>],
    grid: &crate::raster::tiles::TileGrid,
    sequential: bool,
) -> Option<(Vec<Option<PixelRect>>, Bins)> {
    bin_capped(wedges, view, tile_bounds, grid, sequential, None).map(|(r, b, _)| (r, b))
}

/// [`bin`] with a cap per tile on its list's length (`caps[t]`, ssv-dc's test budget in
/// wedges): the lists are first only counted, and a tile whose list would be longer than its
/// cap gets an empty list and `true` in the returned flags, without its entries ever being
/// written (on the FlightHelmet such tiles hold 94–99% of the entries). Every other tile's list
/// is [`bin`]'s. `None` caps: [`bin`], all flags false.
#[allow(clippy::type_complexity)]
pub fn bin_capped(
    wedges: &[Wedge],
    view: &View,
    tile_bounds: &[Option<Aabb>],
    grid: &crate::raster::tiles::TileGrid,
    sequential: bool,
    caps: Option<&[u32]>,
) -> Option<(Vec<Option<PixelRect>>, Bins, Vec<bool>)> {
    use rayon::prelude::*;
    let bounds = &crate::raster::union_of(tile_bounds)?;
    let rects: Vec<Option<PixelRect>> = if sequential {
        wedges.iter().map(|w| wedge_rect(view, w, bounds)).collect()
    } else {
        wedges.par_iter().map(|w| wedge_rect(view, w, bounds)).collect()
    };
    // Tile culling: the tile's receivers must reach inside every plane of the wedge. Fixed
    // chunks of consecutive wedges, each binned into its own per-tile lists, then every tile's
    // chunk lists joined in chunk order: the lists in wedge order, whatever the threads.
    let mut boxes = TileBoxes::new(tile_bounds);
    // At most BIN_CHUNKS chunks, fewer where the tiles are many (each chunk holds a list per
    // tile: at most ~4M list headers) or the wedges few (at least 256 per chunk).
    let chunks = BIN_CHUNKS.min((1 << 22) / grid.tile_count().max(1)).max(1);
    let chunk = wedges.len().div_ceil(chunks).max(256);
    // Capped: count first, then leave the tiles over their caps out of the lists. A tile is
    // flagged as soon as its count passes its cap, and a wedge tested after the flag is seen
    // skips it (a thread may count it a few more times first): its count stops only once
    // flagged, so a tile is flagged exactly when its full count is over the cap, in whatever
    // order the threads count.
    // Only a tile that more wedge rectangles overlap than its cap can be over it (a count of
    // rectangles per tile, by a 2D difference array): the others are never counted.
    let mut over = vec![false; grid.tile_count()];
    let maybe_over: Option<Vec<bool>> = caps.and_then(|caps| {
        let m: Vec<bool> = rects_per_tile(&rects, grid).iter().zip(caps).map(|(&n, &cap)| n > cap as u64).collect();
        m.contains(&true).then_some(m)
    });
    if let (Some(caps), Some(maybe_over)) = (caps, maybe_over) {
        use std::sync::atomic::{AtomicBool, AtomicU32, Ordering::Relaxed};
        let counts: Vec<AtomicU32> = (0..grid.tile_count()).map(|_| AtomicU32::new(0)).collect();
        // Set: counted over its cap, or not worth counting (padding included).
        let flags: Vec<AtomicBool> =
            (0..grid.tile_count() + ACCEPT_LANES).map(|t| AtomicBool::new(!maybe_over.get(t).copied().unwrap_or(false))).collect();
        let cap = |t: usize| caps.get(t).copied().unwrap_or(u32::MAX);
        let count_chunk = |(ws, rs): (&[Wedge], &[Option<PixelRect>])| {
            let flagged = |t: usize| flags[t].load(Relaxed);
            accepted_in_chunk(grid, &boxes, 0, ws, rs, flagged, |t, _| {
                if counts[t].fetch_add(1, Relaxed) >= cap(t) {
                    flags[t].store(true, Relaxed);
                }
            });
        };
        if sequential {
            wedges.chunks(chunk).zip(rects.chunks(chunk)).for_each(count_chunk);
        } else {
            wedges.par_chunks(chunk).zip(rects.par_chunks(chunk)).for_each(count_chunk);
        }
        for ((o, f), &m) in over.iter_mut().zip(&flags).zip(&maybe_over) {
            *o = m && f.load(Relaxed);
        }
        boxes.leave_out(&over);
    }
    let bin_chunk = |(c, (ws, rs)): (usize, (&[Wedge], &[Option<PixelRect>]))| -> Vec<Vec<u32>> {
        let mut lists = vec![Vec::new(); grid.tile_count()];
        accepted_in_chunk(grid, &boxes, c * chunk, ws, rs, |_| false, |t, w| lists[t].push(w));
        lists
    };
    let per_chunk: Vec<Vec<Vec<u32>>> = if sequential {
        wedges.chunks(chunk).zip(rects.chunks(chunk)).enumerate().map(bin_chunk).collect()
    } else {
        wedges.par_chunks(chunk).zip(rects.par_chunks(chunk)).enumerate().map(bin_chunk).collect()
    };
    let join = |t: usize| per_chunk.iter().flat_map(|l| l[t].iter().copied()).collect::<Vec<u32>>();
    let lists =
        if sequential { (0..grid.tile_count()).map(join).collect() } else { (0..grid.tile_count()).into_par_iter().map(join).collect() };
    let bins = Bins { lists };
    Some((rects, bins, over))
}

/// Every accepted (wedge, tile) pair of one chunk of wedges (the first numbered `base`), in
/// wedge order: `emit(tile, wedge)`. A tile is tested where it is `valid` and not `skip`ped
/// ([`planes_accept`], 8 tiles of a row per call).
#[inline]
fn accepted_in_chunk(
    grid: &crate::raster::tiles::TileGrid,
    boxes: &TileBoxes,
    base: usize,
    ws: &[Wedge],
    rs: &[Option<PixelRect>],
    skip: impl Fn(usize) -> bool,
    mut emit: impl FnMut(usize, u32),
) {
    for (k, (w, r)) in ws.iter().zip(rs).enumerate() {
        let Some(r) = r else { continue };
        for (row, tx0, tx1) in grid.tile_rows_overlapping(r) {
            for i in (row + tx0..row + tx1).step_by(ACCEPT_LANES) {
                let mut valid = boxes.valid(i);
                for (j, v) in valid.iter_mut().enumerate() {
                    *v &= !skip(i + j);
                }
                if valid == [false; ACCEPT_LANES] {
                    continue;
                }
                let mut keep = planes_accept(w.planes(), valid, boxes.lanes(i));
                keep &= u32::MAX >> (32 - (row + tx1 - i).min(ACCEPT_LANES));
                while keep != 0 {
                    emit(i + keep.trailing_zeros() as usize, (base + k) as u32);
                    keep &= keep - 1;
                }
            }
        }
    }
}

/// How many of `rects` overlap each tile of `grid` (tile order), by a 2D difference array over
/// the tile ranges [`crate::raster::tiles::TileGrid::tile_rows_overlapping`] gives.
fn rects_per_tile(rects: &[Option<PixelRect>], grid: &crate::raster::tiles::TileGrid) -> Vec<u64> {
    let (tx, ty) = (grid.tiles_x as usize, grid.tiles_y as usize);
    let mut d = vec![0i64; (tx + 1) * (ty + 1)];
    for r in rects.iter().flatten() {
        let mut rows = grid.tile_rows_overlapping(r);
        let Some((first, x0, x1)) = rows.next() else { continue };
        let last = rows.last().map_or(first, |(row, _, _)| row);
        let (y0, y1) = (first / tx, last / tx + 1);
        if x0 >= x1 {
            continue;
        }
        d[y0 * (tx + 1) + x0] += 1;
        d[y0 * (tx + 1) + x1] -= 1;
        d[y1 * (tx + 1) + x0] -= 1;
        d[y1 * (tx + 1) + x1] += 1;
    }
    for y in 0..=ty {
        for x in 1..=tx {
            d[y * (tx + 1) + x] += d[y * (tx + 1) + x - 1];
        }
    }
    for y in 1..=ty {
        for x in 0..=tx {
            d[y * (tx + 1) + x] += d[(y - 1) * (tx + 1) + x];
        }
    }
    (0..tx * ty).map(|t| d[(t / tx) * (tx + 1) + t % tx] as u64).collect()
}

/// Chunks of consecutive wedges [`bin`] bins in parallel (each into its own per-tile lists).
const BIN_CHUNKS: usize = 32;

/// Tiles [`planes_accept`] tests at once.
const ACCEPT_LANES: usize = 8;

/// The tiles' receiver boxes as centre and half extent per axis, structure of arrays in tile
/// order and padded by [`ACCEPT_LANES`], for [`planes_accept`]: a tile without receivers (and
/// the padding) is not `valid` and has a NaN centre, which every plane rejects too; a tile
/// [`TileBoxes::leave_out`] removes keeps its box but is not `valid` either.
struct TileBoxes {
    c: [Vec<f32>; 3],
    h: [Vec<f32>; 3],
    /// Whether the tile takes part: it has receivers and was not left out (false in the
    /// padding). A wedge without planes reaches exactly these.
    valid: Vec<bool>,
}

impl TileBoxes {
    fn new(tile_bounds: &[Option<Aabb>]) -> TileBoxes {
        let n = tile_bounds.len() + ACCEPT_LANES;
        let mut c = [(); 3].map(|_| Vec::with_capacity(n));
        let mut h = [(); 3].map(|_| Vec::with_capacity(n));
        let mut valid = Vec::with_capacity(n);
        for b in tile_bounds.iter().chain(std::iter::repeat_n(&None, ACCEPT_LANES)) {
            valid.push(b.is_some());
            // As `Aabb::plane_range` computes them.
            let (bc, bh) = match b {
                Some(b) => ((b.min + b.max) * 0.5, (b.max - b.min) * 0.5),
                None => (Vec3::NAN, Vec3::ZERO),
            };
            for k in 0..3 {
                c[k].push(bc[k]);
                h[k].push(bh[k]);
            }
        }
        TileBoxes { c, h, valid }
    }
    /// Marks the tiles flagged in `out` as without receivers (no wedge reaches them).
    fn leave_out(&mut self, out: &[bool]) {
        for (v, &o) in self.valid.iter_mut().zip(out) {
            *v &= !o;
        }
    }
    /// Which of tiles `i..i + ACCEPT_LANES` have receivers (past a row's end: the next row's,
    /// or padding).
    fn valid(&self, i: usize) -> [bool; ACCEPT_LANES] {
        self.valid[i..i + ACCEPT_LANES].try_into().expect("padded")
    }
    fn lanes(&self, i: usize) -> [&[f32; ACCEPT_LANES]; 6] {
        fn l(v: &[f32], i: usize) -> &[f32; ACCEPT_LANES] {
            v[i..i + ACCEPT_LANES].try_into().expect("padded")
        }
        [l(&self.c[0], i), l(&self.c[1], i), l(&self.c[2], i), l(&self.h[0], i), l(&self.h[1], i), l(&self.h[2], i)]
    }
}

/// Bit `j` set where tile `j` of [`ACCEPT_LANES`] has receivers (`valid`) whose box reaches
/// inside every one of `planes`: the box's maximum of `n·x + d` is `Aabb::plane_range`'s, bit for bit (the same
/// operations in the same order, no fused multiply–add), so the bins are those of the per-tile
/// test; SIMD over the tiles, stopping at the first plane that rejects them all.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "x86_64+sse4.1", "aarch64+neon"))]
fn planes_accept(planes: &[glam::Vec4], valid: [bool; ACCEPT_LANES], [cx, cy, cz, hx, hy, hz]: [&[f32; ACCEPT_LANES]; 6]) -> u32 {
    let mut keep = valid;
    for p in planes {
        let (ax, ay, az) = (p.x.abs(), p.y.abs(), p.z.abs());
        for j in 0..ACCEPT_LANES {
            let mid = p.x * cx[j] + p.y * cy[j] + p.z * cz[j] + p.w;
            let r = ax * hx[j] + ay * hy[j] + az * hz[j];
            keep[j] &= mid + r >= 0.0;
        }
        if keep == [false; ACCEPT_LANES] {
            return 0;
        }
    }
    keep.iter().enumerate().fold(0, |m, (j, &k)| m | (k as u32) << j)
}

/// Pass 2 over all tiles. For each receiver point inside a wedge, `apply(v, −m·s, coverage)`
/// accumulates into the V-buffer (which holds pass 1's `1 − H` for the f32 path).
///
/// Per tile and wedge, the tile's rows are processed as packets of [`LANES`] points: the in-wedge
/// test and the side test for all lanes at once, then the coverage of the lanes inside
/// ([`Coverage::eval_row`]). Every lane's decision is the scalar expression, and each pixel
/// receives its wedges in bin order, so the result does not depend on the lane width.
#[allow(clippy::too_many_arguments)]
pub fn render<C: Coverage, T: Clone + Send + Sync>(
    wedges: &[Wedge],
    coverage: &C,
    view: &View,
    gbuf: &GBuffer,
    tile_bounds: &[Option<Aabb>],
    vbuf: &mut TiledBuffer<T>,
    apply: impl Fn(&mut T, f32, C::Out) + Sync + Send,
    sequential: bool,
) -> Pass2Counts {
    let Some((rects, bins)) = bin(wedges, view, tile_bounds, &vbuf.grid, sequential) else { return Pass2Counts::default() };
    let packets: Vec<Option<PacketEdge>> = wedges.iter().map(|w| PacketEdge::new(w.e0l, w.e1l)).collect();
    let tested = std::sync::atomic::AtomicU64::new(0);
    let evals = std::sync::atomic::AtomicU64::new(0);
    vbuf.for_each_tile(sequential, |c, tile| {
        let list = &bins.lists[c.index];
        if list.is_empty() {
            return;
        }
        let tp = TilePoints::new(view, gbuf, c, coverage.frame());
        let tile_box = tile_bounds[c.index].as_ref();
        let (mut nt, mut ne) = (0u64, 0u64);
        let mut out = [coverage.zero(); LANES];
        for &wi in list {
            let w = &wedges[wi as usize];
            let wr = rects[wi as usize].unwrap();
            let weight = w.quad.mult as f32;
            let r = wr.intersect(&PixelRect { x0: c.x0, y0: c.y0, x1: c.x1, y1: c.y1 });
            let (i0, i1) = ((r.x0 - c.x0) as usize, (r.x1 - c.x0) as usize);
            let (lc, n) = (w.quad.anchor(), w.quad.n);
            // The planes the tile's receivers are not all well inside of (the others would pass
            // every lane: left out, the same decisions).
            let kept = tile_box.map_or_else(|| PlanesLeft::all(w.planes()), |b| PlanesLeft::not_well_inside(w.planes(), b));
            let planes = kept.planes();
            // Row pairs (2k, 2k + 1) of the tile, each row's lanes limited to the wedge's
            // rectangle (a row outside it gets an empty range).
            let (ry0, ry1) = ((r.y0 - c.y0) as usize, (r.y1 - c.y0) as usize);
            for k in ry0 / 2..ry1.div_ceil(2) {
                let range = |row: usize| {
                    if (ry0..ry1).contains(&row) { ((i0 + (row % 2) * TILE) as u32, (i1 + (row % 2) * TILE) as u32) } else { (0, 0) }
                };
                let (mut inside, mut s) = ([0u32; LANES], [0.0f32; LANES]);
                let p = &tp.world;
                let (t, n_in) = classify_row_early(
                    planes,
                    n,
                    lc,
                    TilePoints::pair(&p[0], k),
                    TilePoints::pair(&p[1], k),
                    TilePoints::pair(&p[2], k),
                    TilePoints::pair(&tp.valid, k),
                    range(2 * k),
                    range(2 * k + 1),
                    &mut inside,
                    &mut s,
                );
                nt += t as u64;
                if n_in == 0 {
                    continue;
                }
                ne += n_in as u64;
                coverage.eval_row(w, packets[wi as usize].as_ref(), &tp, k, &inside, &s, &mut out);
                let v = &mut tile[2 * k * TILE..(2 * k + 2) * TILE];
                for i in 0..LANES {
                    if inside[i] != 0 {
                        apply(&mut v[i], -weight * s[i], out[i]);
                    }
                }
            }
        }
        tested.fetch_add(nt, std::sync::atomic::Ordering::Relaxed);
        evals.fetch_add(ne, std::sync::atomic::Ordering::Relaxed);
    });
    Pass2Counts { pixels_tested: tested.into_inner(), evaluations: evals.into_inner() }
}

/// Is every point of `b` inside the plane `n·x + w ≥ 0` by far more than the f32 rounding of
/// [`classify_row_early`]'s per-lane test? The box's minimum of `n·x + w` must exceed 1e-5 of
/// the magnitudes in the sum (the lane test's rounding is ~5e-7 of them), so each receiver
/// point in the box passes the plane's lane test, whose result it then cannot change.
#[inline]
fn box_well_inside(pl: &glam::Vec4, b: &Aabb) -> bool {
    let (n, (c, h)) = (pl.truncate(), ((b.min + b.max) * 0.5, (b.max - b.min) * 0.5));
    let (mid, r) = (n.dot(c) + pl.w, n.abs().dot(h));
    let mag = n.abs().dot(c.abs() + h) + pl.w.abs();
    mid - r > 1e-5 * mag
}

/// The planes of a wedge that its lane tests in a tile still need: those the tile's receiver
/// box is not [`box_well_inside`] of.
pub(crate) struct PlanesLeft {
    planes: [glam::Vec4; wedge::MAX_PLANES],
    n: usize,
}

impl PlanesLeft {
    pub(crate) fn all(planes: &[glam::Vec4]) -> PlanesLeft {
        let mut out = PlanesLeft { planes: [glam::Vec4::ZERO; wedge::MAX_PLANES], n: planes.len() };
        out.planes[..planes.len()].copy_from_slice(planes);
        out
    }
    pub(crate) fn not_well_inside(planes: &[glam::Vec4], b: &Aabb) -> PlanesLeft {
        let mut out = PlanesLeft { planes: [glam::Vec4::ZERO; wedge::MAX_PLANES], n: 0 };
        for pl in planes.iter().filter(|pl| !box_well_inside(pl, b)) {
            out.planes[out.n] = *pl;
            out.n += 1;
        }
        out
    }
    pub(crate) fn planes(&self) -> &[glam::Vec4] {
        &self.planes[..self.n]
    }
}

/// Levels of the 8-bit V-buffer's penumbra channels: 6 bits (§4.2).
pub const LEVELS_8BIT: f32 = 63.0;

/// 8-bit accumulation (§4.2): the contribution, quantized to 1/63, is added with saturation to
/// the additive (red) or subtractive (green) channel; the 2 bits above the 6 level bits absorb
/// overlapping penumbrae up to a sum of 4.
#[inline]
pub fn accumulate_8bit(v: &mut [u8; 2], weight: f32, cov: f32) {
    let c = weight * cov;
    let q = (c.abs() * LEVELS_8BIT).round().min(255.0) as u8;
    let ch = if c >= 0.0 { 0 } else { 1 };
    v[ch] = v[ch].saturating_add(q);
}

/// Adds the §4.2 8-bit penumbra channels to the float V-buffer: additive minus subtractive
/// levels, each 1/[`LEVELS_8BIT`].
pub fn resolve_8bit(v: &mut TiledBuffer<f32>, pen: &TiledBuffer<[u8; 2]>) {
    for (v, q) in v.data.iter_mut().zip(&pen.data) {
        *v += (q[0] as f32 - q[1] as f32) / LEVELS_8BIT;
    }
}

/// Wedges for all quads of one light.
pub fn build_wedges(quads: &[ShadowQuad], emitter: &Emitter) -> Vec<Wedge> {
    quads.iter().map(|q| wedge::build_for(q, emitter)).collect()
}

/// Right-handed frame centred on a sphere light whose z axis points at `p`: the plane of the
/// disk the coverage (and the reference) uses for that receiver.
#[inline]
pub fn sphere_frame(c: Vec3, p: Vec3) -> LightFrame {
    let n = (p - c).normalize_or(Vec3::Y);
    let u = n.any_orthonormal_vector();
    let v = n.cross(u);
    LightFrame { lc: c, u_hat: u, v_hat: v, n: u.cross(v), hu: 0.0, hv: 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wedge without planes (both pairs missing, `wedge::build`) reaches exactly the tiles with
    /// receivers, as the per-tile test `tile_bounds[t].is_some_and(|b| planes.all(..))` says; a
    /// plane keeps the tiles whose box reaches inside it, bit for bit as `Aabb::plane_range`.
    #[test]
    fn planes_accept_is_the_per_tile_test() {
        let b = |lo: f32, hi: f32| Some(Aabb { min: Vec3::splat(lo), max: Vec3::splat(hi) });
        let tiles = [b(0.0, 1.0), None, b(-2.0, -1.0), b(2.0, 3.0), None, b(0.5, 0.5), b(-1.0, 1e30), b(-0.0, 0.0), b(1.0, 2.0), None];
        let boxes = TileBoxes::new(&tiles);
        let planes = [glam::Vec4::new(1.0, 0.0, 0.0, -0.5), glam::Vec4::new(0.0, -1.0, 0.0, 2.5), glam::Vec4::new(0.6, 0.0, 0.8, 0.0)];
        for ps in [&planes[..0], &planes[..1], &planes[1..2], &planes[..]] {
            for i in 0..tiles.len() {
                let got = planes_accept(ps, boxes.valid(i), boxes.lanes(i));
                for j in 0..ACCEPT_LANES {
                    let want =
                        tiles.get(i + j).copied().flatten().is_some_and(|t| ps.iter().all(|p| t.plane_range(p.truncate(), p.w).1 >= 0.0));
                    assert_eq!(got >> j & 1 == 1, want, "planes {ps:?}, tile {}", i + j);
                }
            }
        }
    }

    /// Where [`box_well_inside`] says a box is well inside a plane, every point of the box
    /// passes the lane test `n·p + w ≥ 0` as [`classify_row_early`] evaluates it in f32 (corners
    /// and random interior points; scales 1e-6 to 1e6, offsets placed around the margin); and
    /// the test is not vacuous (both answers occur; with a margin of 0 it fails).
    #[test]
    fn a_box_well_inside_a_plane_passes_every_lane_test() {
        let mut r = crate::reference::sampling::SplitMix64::new(0x22_0b0e);
        let (mut yes, mut no) = (0, 0);
        for k in 0..200_000 {
            let scale = 10f32.powf(r.next_f32() * 12.0 - 6.0);
            let n = (Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) - 0.5).normalize_or(Vec3::X) * (0.1 + 10.0 * r.next_f32());
            let c = (Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) - 0.5) * 4.0 * scale;
            let h = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * scale * if k % 3 == 0 { 1e-3 } else { 1.0 };
            let b = Aabb { min: c - h, max: c + h };
            // w puts the box's minimum of n·x + w near the margin (1e-5 of the magnitudes).
            let min = n.dot(c) - n.abs().dot(h);
            let mag = n.abs().dot(c.abs() + h);
            let w = -min + mag * 1e-5 * (r.next_f32() * 4.0 - 2.0);
            let pl = glam::Vec4::new(n.x, n.y, n.z, w);
            let lane = |p: Vec3| pl.x * p.x + pl.y * p.y + pl.z * p.z + pl.w >= 0.0;
            let corners = (0..8).map(|i| Vec3::new([b.min.x, b.max.x][i & 1], [b.min.y, b.max.y][i >> 1 & 1], [b.min.z, b.max.z][i >> 2]));
            if box_well_inside(&pl, &b) {
                yes += 1;
                for p in corners {
                    assert!(lane(p), "{pl:?} {b:?}: corner {p:?} fails");
                }
                for _ in 0..4 {
                    let t = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32());
                    let p = (b.min + (b.max - b.min) * t).clamp(b.min, b.max);
                    assert!(lane(p), "{pl:?} {b:?}: point {p:?} fails");
                }
            } else {
                no += 1;
            }
        }
        assert!(yes > 10_000 && no > 10_000, "{yes} well inside, {no} not");
    }
}
