//! Depth complexity sampling (beyond the paper; Laine et al., "Soft Shadow Volumes for Ray
//! Tracing", SIGGRAPH 2005; Forest, Barthe & Paulin, "Accurate Shadows by Depth Complexity
//! Sampling", EG 2008): takes pass 1's integer count at the light centre, the light's potential
//! silhouette edges and their wedges (§3.1's construction), produces per receiver point the
//! exact visible fraction of the *same* `N` light samples `rt:N` shoots — with one counting ray
//! per penumbra pixel instead of `N` shadow rays.
//!
//! Removes the two approximations of the paper's §5.3 (one silhouette from the light centre;
//! overlapping occluders' coverage added): instead of a coverage, every sample keeps its own
//! depth complexity `d_j`, the number of occluding layers the segment `p → s_j` crosses.
//!
//! * **Layers.** For a light point `l`, `l`'s cap is the set of triangles facing `l` (two-sided
//!   ones always, flipped), the rule [`crate::silhouette`] uses from the centre; `d(l)` counts the
//!   cap triangles the segment `l → p` crosses. For closed meshes and two-sided sheets `d(l) = 0`
//!   exactly when the segment hits no caster: the ray tracer's visibility.
//! * **Anchor.** Where no candidate edge changes `d` over the light, `d` everywhere is pass 1's
//!   count `H(p)` at the centre `c` (its V-buffer holds `1 − H`). Elsewhere the anchor is `d(q)`
//!   at a generic light point `q` drawn per pixel, by one counting ray ([`anchor`]): the centre
//!   can lie in the plane of `p`'s own triangle, and pass 1 and the updates would take that tie
//!   two ways.
//! * **Changes.** Moving `l` from the anchor to `s_j` on the light, `d` changes only where `p → l`
//!   sweeps over an edge `e = (a, b)`: a triangle of `e` enters or leaves the crossed set there.
//!   At that moment `p`, the edge point and `l` are collinear, so a triangle of `e` faces `l` iff
//!   it faces away from `p`: the change is `m_p(e) = Σ dir(T, e)` over the triangles of `e` that
//!   face away from `p` (two-sided ones facing `p` count with `−dir`), for a crossing from the
//!   negative to the positive side of the plane `(p, a, b)`, normal `(a − p) × (b − a)` (derived:
//!   a triangle `(a, b, w)` facing away from `p` has `w` on that positive side).
//! * **Crossing test, without projecting.** With the part of `e` between `p` and the light plane
//!   (`a'`, `b'`) and samples `s_j = c + σ_j u + τ_j v`, the segment `q → s_j` crosses the edge's
//!   projection iff `q`, `s_j` straddle the plane `(p, a, b)` — `E(σ, τ) = n_e·(c − p) + σ n_e·u +
//!   τ n_e·v` against its sign at `q` — and `a'`, `b'` straddle the plane `(p, q, s_j)` — the
//!   signs of `A = ((q−p)×(s_j−p))·(a'−p)`, affine in `(σ, τ)`, and the same `B` for `b'` differ.
//!   Three affine functions of the sample, no division: endpoints at infinity (an edge reaching
//!   `p`'s plane) need no special case, and the sample loop is branch-free SIMD. Where `q` is
//!   within rounding of an edge's plane, the pixel's samples are decided by counting rays.
//! * **Candidates.** Only edges whose multiplicity from some light point is nonzero can change
//!   `d`: per light, an edge is kept if one of its triangles' planes cuts the light, or its
//!   (then constant) multiplicity over the light is nonzero. Each gets the paper's wedge, which
//!   contains every `p` from which the edge overlaps the light, and goes through pass 2's tile
//!   binning.
//! * **Ties.** `p`'s own triangle is left out of `m_p` and of the anchor ray (the segment only
//!   touches it at its end), as the ray tracer's offset origin leaves it out.
//! * **Updates or rays.** Both decide the same samples, so each pixel a wedge reaches may take
//!   whichever is cheaper ([`Path`]): a pixel with many candidate updates (a multi-part model's
//!   thin parts, ~10³ per pixel on the FlightHelmet) takes `rt:N`'s shadow rays
//!   ([`crate::reference::rt::PixelRays`], bit for bit), and once it is known to, no later
//!   wedge of its tile tests it. A tile stops testing once its tests have cost what
//!   its undecided pixels' rays would ([`TILE_BUDGET`]) and traces those pixels: the worst
//!   case is bounded by about twice `rt:N`'s rays, whatever the bin lists hold. The list is
//!   tested in strided passes, so after each pass the spend is extrapolated to the whole list;
//!   a tile that looks on course to overrun its budget cuts there, not after spending all of it.
//!   A tile whose list is longer than its budget allows at a typical cost per wedge
//!   ([`PRE_CUT_WORK`]) is found while the lists are counted ([`pass2::bin_capped`]): its list
//!   is never built, and its receivers trace untested (on the FlightHelmet such tiles hold
//!   94–99% of the (wedge, tile) entries).
//! * **Pass 1 where it is read.** Pass 1's count is read only by a pixel that no wedge changes;
//!   a tile whose pixels all take rays or updates never runs pass 1 ([`HardPass`]); the other
//!   tiles run it exactly as [`crate::pass1::render`] does (the same bits).
//!
//! `V(p) = Σ_j w_j [d_j = 0] / Σ_j w_j` with `rt:N`'s per-pixel stratified samples and weights
//! (textured lights: per-texel radiance; sphere lights: the disk through the centre facing p).

pub mod anchor;

use crate::coverage::packet::LANES;
use crate::error::Result;
use crate::pass1::ShadowQuad;
use crate::pass1::TilePoints;
use crate::pass2::classify_row_early;
use crate::pass2::{self, Emitter, Wedge};
use crate::raster::tiles::{PixelRect, TILE, TILE_PIXELS, TileCoord, TiledBuffer};
use crate::raster::{GBuffer, View, receiver_point};
use crate::reference::rt::{PixelRays, ShadowBvh};
use crate::reference::sampling::{
    LightSampler, SEED, SplitMix64, concentric_disk, for_each_stratified, normalize, pixel_seed, sphere_disk_frame,
};
use crate::scene::{Aabb, Light, LightShape, Scene};
use crate::silhouette::{Adjacency, SilhouetteEdge};
use crate::visibility::{FrameContext, Plan, Stats, Visibility};
use glam::{DVec3, Vec3};
use multiversion::multiversion;
use std::time::Instant;

/// A triangle next to a candidate edge: what the per-pixel multiplicity needs.
#[derive(Clone, Copy, Debug)]
pub struct EdgeTri {
    /// Geometric normal `(v1 − v0) × (v2 − v0)` of the welded triangle.
    pub n: Vec3,
    pub v0: Vec3,
    /// +1 if the triangle traverses the edge `a → b`, −1 if `b → a`.
    pub dir: i8,
    pub two_sided: bool,
    /// (mesh, triangle): the receiver's own triangle is left out.
    pub mesh: u32,
    pub tri: u32,
}

/// A potential silhouette edge of the light, `a → b`, with its triangles `tris[t0..t1]`.
#[derive(Clone, Copy, Debug)]
pub struct Candidate {
    pub a: Vec3,
    pub b: Vec3,
    pub t0: u32,
    pub t1: u32,
}

/// The light's potential silhouette edges, their triangles and wedges.
#[derive(Clone, Debug, Default)]
pub struct Candidates {
    pub edges: Vec<Candidate>,
    pub tris: Vec<EdgeTri>,
    pub wedges: Vec<Wedge>,
}

/// How a triangle faces the points of the light.
#[derive(Clone, Copy, PartialEq)]
enum Facing {
    Towards,
    Away,
    Mixed,
}

fn facing(n: DVec3, v0: DVec3, light: &Light) -> Facing {
    let (lo, hi) = match &light.shape {
        LightShape::Rect { u, v } => {
            let (c, u, v) = (light.center.as_dvec3(), u.as_dvec3() * 0.5, v.as_dvec3() * 0.5);
            let f = [c - u - v, c + u - v, c + u + v, c - u + v].map(|q| n.dot(q - v0));
            (f.iter().copied().fold(f64::INFINITY, f64::min), f.iter().copied().fold(f64::NEG_INFINITY, f64::max))
        }
        LightShape::Sphere { radius } => {
            let f = n.dot(light.center.as_dvec3() - v0);
            let r = n.length() * *radius as f64;
            (f - r, f + r)
        }
    };
    if lo > 0.0 {
        Facing::Towards
    } else if hi < 0.0 {
        Facing::Away
    } else {
        Facing::Mixed
    }
}

/// What the candidate search needs from one caster mesh's geometry alone: each edge's
/// triangles with their direction, and each triangle's normal and first vertex (f64).
struct MeshEdges {
    /// Edge `e`'s triangles are `slots[start[e]..start[e + 1]]`.
    start: Vec<u32>,
    slots: Vec<(u32, i8)>,
    /// Per triangle: `(v1 − v0) × (v2 − v0)` (zero for degenerate ones) and `v0`.
    normals: Vec<(DVec3, DVec3)>,
}

/// `MeshEdges` of every caster mesh: built once per prepared scene (it depends on no light).
pub struct EdgeTriangles {
    meshes: Vec<Option<MeshEdges>>,
}

impl EdgeTriangles {
    pub fn new(scene: &Scene, adjacency: &[Option<Adjacency>]) -> EdgeTriangles {
        let meshes = scene
            .meshes
            .iter()
            .zip(adjacency)
            .map(|(mesh, adj)| {
                let adj = adj.as_ref()?;
                // Edge → (triangle, direction) lists, counting sort by edge.
                let mut start = vec![0u32; adj.edges.len() + 1];
                for te in &adj.tri_edges {
                    for &(e, d) in te {
                        if e != u32::MAX && d != 0 {
                            start[e as usize + 1] += 1;
                        }
                    }
                }
                for i in 0..adj.edges.len() {
                    start[i + 1] += start[i];
                }
                let mut fill = start.clone();
                let mut slots = vec![(0u32, 0i8); start[adj.edges.len()] as usize];
                for (t, te) in adj.tri_edges.iter().enumerate() {
                    for &(e, d) in te {
                        if e != u32::MAX && d != 0 {
                            slots[fill[e as usize] as usize] = (t as u32, d);
                            fill[e as usize] += 1;
                        }
                    }
                }
                let normals = mesh
                    .topology
                    .iter()
                    .map(|tri| {
                        let p = tri.map(|i| mesh.positions[i as usize].as_dvec3());
                        ((p[1] - p[0]).cross(p[2] - p[0]), p[0])
                    })
                    .collect();
                Some(MeshEdges { start, slots, normals })
            })
            .collect();
        EdgeTriangles { meshes }
    }
}

/// Finds the potential silhouette edges of `light` over every caster mesh and builds their
/// wedges. `adjacency[i]` is `Some` for every caster mesh `i`; `edges` is built from them.
pub fn candidates(scene: &Scene, adjacency: &[Option<Adjacency>], edges: &EdgeTriangles, light: &Light) -> Candidates {
    let mut out = Candidates::default();
    for (mi, ((mesh, adj), me)) in scene.meshes.iter().zip(adjacency).zip(&edges.meshes).enumerate() {
        let (Some(adj), Some(me)) = (adj, me) else { continue };
        let two_sided = mesh.material.two_sided;
        let (start, slots) = (&me.start, &me.slots);
        // Per triangle: its facing over the light (degenerate ones never face anything).
        let tri_info: Vec<(DVec3, DVec3, Facing)> =
            me.normals.iter().map(|&(n, v0)| (n, v0, if n == DVec3::ZERO { Facing::Away } else { facing(n, v0, light) })).collect();
        for (e, ends) in adj.edges.iter().enumerate() {
            let list = &slots[start[e] as usize..start[e + 1] as usize];
            let mut mixed = false;
            let mut m = 0i32;
            for &(t, d) in list {
                let (n, _, f) = tri_info[t as usize];
                if n == DVec3::ZERO {
                    continue;
                }
                match f {
                    Facing::Mixed => mixed = true,
                    Facing::Towards => m += d as i32,
                    Facing::Away if two_sided => m -= d as i32,
                    Facing::Away => {}
                }
            }
            if !mixed && m == 0 {
                continue;
            }
            let t0 = out.tris.len() as u32;
            for &(t, d) in list {
                let (n, v0, _) = tri_info[t as usize];
                if n != DVec3::ZERO {
                    out.tris.push(EdgeTri { n: n.as_vec3(), v0: v0.as_vec3(), dir: d, two_sided, mesh: mi as u32, tri: t });
                }
            }
            let (a, b) = (mesh.positions[ends[0] as usize], mesh.positions[ends[1] as usize]);
            out.edges.push(Candidate { a, b, t0, t1: out.tris.len() as u32 });
        }
    }
    let emitter = Emitter::of(light);
    out.wedges = {
        use rayon::prelude::*;
        out.edges
            .par_iter()
            .map(|c| {
                let quad = ShadowQuad::new(&SilhouetteEdge { e0: c.a, e1: c.b, mult: 1 }, light.center);
                pass2::wedge::build_for(&quad, &emitter)
            })
            .collect()
    };
    out
}

/// One edge's update for one receiver point, as three affine functions of the sample
/// coordinates (σ, τ): see the module docs.
#[derive(Clone, Copy, Debug, Default)]
pub struct EdgeUpdate {
    /// `E` at the anchor `q`: the side `q` is on (the crossing is measured from there).
    pub eq: f32,
    pub e0: f32,
    pub e1: f32,
    pub e2: f32,
    pub a0: f32,
    pub a1: f32,
    pub a2: f32,
    pub b0: f32,
    pub b1: f32,
    pub b2: f32,
    /// Added to `d_j` where the segment `c → s_j` crosses the projected edge.
    pub delta: i32,
    /// `q` lies within rounding of the plane `(p, a, b)`: which side it is on is not known, so
    /// the pixel's samples are decided by counting rays instead.
    pub tie: bool,
}

/// The light's sample plane as seen from one receiver point: `s = c + σ u + τ v`, and the normal
/// that measures distance towards the plane.
#[derive(Clone, Copy, Debug)]
pub struct SamplePlane {
    pub c: Vec3,
    pub u: Vec3,
    pub v: Vec3,
    pub n: Vec3,
    /// Bound of `|σ e1 + τ e2|` over the samples, per unit of `(|e1| + |e2|)` (rect: ½) or of
    /// `√(e1² + e2²)` (sphere: 1).
    pub sphere: bool,
}

impl SamplePlane {
    /// The plane of `light`'s samples seen from `p` (a sphere's disk faces `p`).
    #[inline]
    pub fn new(light: &Light, p: Vec3) -> SamplePlane {
        match &light.shape {
            LightShape::Rect { u, v } => SamplePlane { c: light.center, u: *u, v: *v, n: u.cross(*v), sphere: false },
            LightShape::Sphere { radius } => {
                let (e1, e2) = sphere_disk_frame(light.center, p);
                SamplePlane { c: light.center, u: e1 * *radius, v: e2 * *radius, n: light.center - p, sphere: true }
            }
        }
    }
}

/// The update of candidate `cand` for receiver `p` (own triangle `own`), or `None` when it
/// cannot change any sample's count (zero multiplicity from `p`, no part between `p` and the
/// light plane, or the light entirely on one side of the plane `(p, a, b)`).
#[inline]
pub fn edge_update(c: &Candidates, cand: &Candidate, p: Vec3, own: (u32, u32), sp: &SamplePlane, anchor: (f32, f32)) -> Option<EdgeUpdate> {
    let mut m = 0i32;
    for t in &c.tris[cand.t0 as usize..cand.t1 as usize] {
        if (t.mesh, t.tri) == own {
            continue;
        }
        let f = t.n.dot(p - t.v0);
        if f < 0.0 {
            m += t.dir as i32;
        } else if f > 0.0 && t.two_sided {
            m -= t.dir as i32;
        }
    }
    edge_update_with(cand, m, p, sp, anchor)
}

/// [`edge_update`] with the multiplicity `m = m_p(e)` already known.
#[inline]
pub fn edge_update_with(cand: &Candidate, m: i32, p: Vec3, sp: &SamplePlane, anchor: (f32, f32)) -> Option<EdgeUpdate> {
    let (keep, u) = update_lane(cand.a, cand.b, m, p, sp, anchor);
    keep.then_some(u)
}

/// The update and whether it is kept, branch-free (every quantity computed, the rejects
/// combined at the end), so [`update_row`] runs it across lanes with the same bits.
#[inline(always)]
fn update_lane(a: Vec3, b: Vec3, m: i32, p: Vec3, sp: &SamplePlane, anchor: (f32, f32)) -> (bool, EdgeUpdate) {
    let cp = sp.c - p;
    // The light entirely on one side of the plane (p, a, b): no segment between two of its
    // points crosses the projected edge. The normal as (a − p) × (b − a): the short edge vector
    // is exact-ish, where (a − p) × (b − p) crosses two nearly parallel long vectors.
    let (ap, ab) = (a - p, b - a);
    let ne = ap.cross(ab);
    let (e0, e1, e2) = (ne.dot(cp), ne.dot(sp.u), ne.dot(sp.v));
    let reach = if sp.sphere { (e1 * e1 + e2 * e2).sqrt() } else { 0.5 * (e1.abs() + e2.abs()) };
    let near = e0.abs() <= reach * (1.0 + 1e-5);
    let big_h = cp.dot(sp.n);
    let h_ok = big_h != 0.0 && big_h.is_finite();
    // The part of the edge with 0 ≤ h ≤ 1, h = (x − p)·n / (c − p)·n.
    let (ha, hb) = ((a - p).dot(sp.n) / big_h, (b - p).dot(sp.n) / big_h);
    let dh = hb - ha;
    let flat = dh == 0.0;
    let (tz, to) = (-ha / dh, (1.0 - ha) / dh);
    let (lo, hi) = if dh > 0.0 { (tz, to) } else { (to, tz) };
    let t0 = if flat { 0.0 } else { 0.0f32.max(lo) };
    let t1 = if flat { 1.0 } else { 1.0f32.min(hi) };
    let clip_ok = if flat { (0.0..=1.0).contains(&ha) } else { t0 < t1 };
    let (ac, bc) = (a + (b - a) * t0 - p, a + (b - a) * t1 - p);
    // The plane (p, q, s) for s = c + σu + τv: (q − p) × (c − p) + σ (q − p) × u + τ (q − p) × v.
    let qp = sp.c + sp.u * anchor.0 + sp.v * anchor.1 - p;
    let (qc, qu, qv) = (qp.cross(cp), qp.cross(sp.u), qp.cross(sp.v));
    // q's side, directly, with a bound on its rounding (≈ 5ε·|a − p|·|b − a|·|q − p| for the
    // normal and the dot product; 32ε to be safe, l1 norms bounding the Euclidean ones).
    let eq = ne.dot(qp);
    let l1 = |v: Vec3| v.x.abs() + v.y.abs() + v.z.abs();
    let tie = eq.abs() <= 32.0 * f32::EPSILON * l1(ap) * l1(ab) * l1(qp);
    // From q's side to the other: negative → positive adds m (sides by sign bit, as the
    // sample loop tests them).
    let delta = if eq.is_sign_negative() { m } else { -m };
    let keep = m != 0 && near && h_ok && clip_ok;
    (
        keep,
        EdgeUpdate {
            eq,
            e0,
            e1,
            e2,
            a0: qc.dot(ac),
            a1: qu.dot(ac),
            a2: qv.dot(ac),
            b0: qc.dot(bc),
            b1: qu.dot(bc),
            b2: qv.dot(bc),
            delta,
            tie,
        },
    )
}

/// [`edge_update_with`] for the lanes of two tile rows (a rect light: one sample plane for all),
/// `m` per lane (0: skip). Lane `i` is kept where `keep[i]`; returns how many.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "x86_64+sse4.1", "aarch64+neon"))]
#[allow(clippy::too_many_arguments)]
pub fn update_row(
    cand: &Candidate,
    sp: &SamplePlane,
    x: &[f32; LANES],
    y: &[f32; LANES],
    z: &[f32; LANES],
    qs: &[f32; LANES],
    qt: &[f32; LANES],
    m: &[i32; LANES],
    out: &mut RowUpdates,
) -> u32 {
    let mut n = 0;
    for i in 0..LANES {
        let (k, u) = update_lane(cand.a, cand.b, m[i], Vec3::new(x[i], y[i], z[i]), sp, (qs[i], qt[i]));
        out.keep[i] = k as u32;
        (out.eq[i], out.e0[i], out.e1[i], out.e2[i]) = (u.eq, u.e0, u.e1, u.e2);
        (out.a0[i], out.a1[i], out.a2[i], out.b0[i], out.b1[i], out.b2[i]) = (u.a0, u.a1, u.a2, u.b0, u.b1, u.b2);
        out.delta[i] = u.delta;
        out.tie[i] = u.tie as u32;
        n += k as u32;
    }
    n
}

/// [`update_row`]'s output, one array per field (vector stores; read back lane by lane).
#[derive(Clone, Copy)]
pub struct RowUpdates {
    pub keep: [u32; LANES],
    pub eq: [f32; LANES],
    pub e0: [f32; LANES],
    pub e1: [f32; LANES],
    pub e2: [f32; LANES],
    pub a0: [f32; LANES],
    pub a1: [f32; LANES],
    pub a2: [f32; LANES],
    pub b0: [f32; LANES],
    pub b1: [f32; LANES],
    pub b2: [f32; LANES],
    pub delta: [i32; LANES],
    pub tie: [u32; LANES],
}

impl RowUpdates {
    pub const ZERO: RowUpdates = RowUpdates {
        keep: [0; LANES],
        eq: [0.0; LANES],
        e0: [0.0; LANES],
        e1: [0.0; LANES],
        e2: [0.0; LANES],
        a0: [0.0; LANES],
        a1: [0.0; LANES],
        a2: [0.0; LANES],
        b0: [0.0; LANES],
        b1: [0.0; LANES],
        b2: [0.0; LANES],
        delta: [0; LANES],
        tie: [0; LANES],
    };
    #[inline]
    pub fn lane(&self, i: usize) -> EdgeUpdate {
        EdgeUpdate {
            eq: self.eq[i],
            e0: self.e0[i],
            e1: self.e1[i],
            e2: self.e2[i],
            a0: self.a0[i],
            a1: self.a1[i],
            a2: self.a2[i],
            b0: self.b0[i],
            b1: self.b1[i],
            b2: self.b2[i],
            delta: self.delta[i],
            tie: self.tie[i] != 0,
        }
    }
}

/// `m_p(e)` of a two-triangle edge for the lanes of two tile rows that are `inside` its wedge
/// (0 elsewhere): the scalar [`edge_update`] expression lane by lane, `p`'s own triangle
/// (`mesh`, `tri`) left out. Returns how many lanes are nonzero.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "x86_64+sse4.1", "aarch64+neon"))]
#[allow(clippy::too_many_arguments)]
pub fn multiplicity_row(
    t: &[EdgeTri; 2],
    x: &[f32; LANES],
    y: &[f32; LANES],
    z: &[f32; LANES],
    mesh: &[u32; LANES],
    tri: &[u32; LANES],
    inside: &[u32; LANES],
    m: &mut [i32; LANES],
) -> u32 {
    let mut count = 0;
    for i in 0..LANES {
        let mut mi = 0i32;
        for tr in t {
            let f = tr.n.x * (x[i] - tr.v0.x) + tr.n.y * (y[i] - tr.v0.y) + tr.n.z * (z[i] - tr.v0.z);
            let own = (mesh[i] == tr.mesh) & (tri[i] == tr.tri);
            let o = if f < 0.0 {
                tr.dir as i32
            } else if f > 0.0 && tr.two_sided {
                -(tr.dir as i32)
            } else {
                0
            };
            mi += if own { 0 } else { o };
        }
        m[i] = if inside[i] != 0 { mi } else { 0 };
        count += (m[i] != 0) as u32;
    }
    count
}

/// Adds `u`'s change to every sample's count (`d`, `sig`, `tau` of equal length).
///
/// The two straddle tests are sign-bit tests (`E` against `E(q)`, `A` against `B`), so the lane
/// loop is integer xor/and/shift that the compiler vectorizes (comparisons of bools did not: 19
/// instructions per sample under callgrind, AVX2 build).
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "x86_64+sse4.1", "aarch64+neon"))]
pub fn apply_update(d: &mut [i32], sig: &[f32], tau: &[f32], u: &EdgeUpdate) {
    let n = d.len().min(sig.len()).min(tau.len());
    let (d, sig, tau) = (&mut d[..n], &sig[..n], &tau[..n]);
    let q = u.eq.to_bits();
    for j in 0..n {
        d[j] += hit_mask(u, q, sig[j], tau[j]) & u.delta;
    }
}

/// All ones where the segment `q → s` crosses the projected edge, else 0 (see [`crosses`]).
#[inline(always)]
fn hit_mask(u: &EdgeUpdate, q: u32, s: f32, t: f32) -> i32 {
    let e = u.e0 + u.e1 * s + u.e2 * t;
    let a = u.a0 + u.a1 * s + u.a2 * t;
    let b = u.b0 + u.b1 * s + u.b2 * t;
    (((e.to_bits() ^ q) & (a.to_bits() ^ b.to_bits())) as i32) >> 31
}

/// Samples per block of [`apply_updates`]: one AVX-512 register of counters (two AVX2 ones).
const BLOCK: usize = 16;

/// [`apply_update`] for all of a pixel's updates at once, block by block: a block of samples
/// is loaded once and its counters stay in registers while every update is applied (the sums
/// are exact integers, so the order does not matter).
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "x86_64+sse4.1", "aarch64+neon"))]
pub fn apply_updates(d: &mut [i32], sig: &[f32], tau: &[f32], ups: &[EdgeUpdate]) {
    let n = d.len().min(sig.len()).min(tau.len());
    let full = n / BLOCK * BLOCK;
    for k in (0..full).step_by(BLOCK) {
        let s: &[f32; BLOCK] = sig[k..k + BLOCK].try_into().unwrap();
        let t: &[f32; BLOCK] = tau[k..k + BLOCK].try_into().unwrap();
        let mut acc: [i32; BLOCK] = d[k..k + BLOCK].try_into().unwrap();
        for u in ups {
            let q = u.eq.to_bits();
            for j in 0..BLOCK {
                acc[j] += hit_mask(u, q, s[j], t[j]) & u.delta;
            }
        }
        d[k..k + BLOCK].copy_from_slice(&acc);
    }
    for u in ups {
        apply_update(&mut d[full..n], &sig[full..n], &tau[full..n], u);
    }
}

/// The scalar form of [`apply_update`] for one sample (the oracle the SIMD loop is tested
/// against).
#[inline]
pub fn crosses(u: &EdgeUpdate, s: f32, t: f32) -> bool {
    let e = u.e0 + u.e1 * s + u.e2 * t;
    let a = u.a0 + u.a1 * s + u.a2 * t;
    let b = u.b0 + u.b1 * s + u.b2 * t;
    (e.is_sign_negative() != u.eq.is_sign_negative()) && (a.is_sign_negative() != b.is_sign_negative())
}

/// The per-pixel sample set of `rt:N` in sample-plane coordinates: `(σ, τ)` with
/// `s = c + σ u + τ v` ([`SamplePlane`]) and the RGB weight.
#[inline]
pub fn sample_coords(sampler: &LightSampler, s: f32, t: f32) -> (f32, f32, Vec3) {
    match sampler {
        LightSampler::Rect { texture: None, .. } => (s - 0.5, t - 0.5, Vec3::ONE),
        LightSampler::Rect { texture: Some(tex), .. } => {
            if !tex.lit {
                return (s - 0.5, t - 0.5, Vec3::ZERO);
            }
            let (x, y, w) = tex.warp(s, t);
            (x - 0.5, y - 0.5, w)
        }
        LightSampler::Sphere { .. } => {
            let (a, b) = concentric_disk(s, t);
            (a, b, Vec3::ONE)
        }
    }
}

/// The anchor `q = c + σ u + τ v` of pixel (x, y): a point of the light from a hash of the
/// pixel (inside the middle half of a rect, or of a sphere's disk), generic with respect to
/// every plane of the scene.
#[inline]
pub fn anchor_coords(x: u32, y: u32, li: usize, sphere: bool) -> (f32, f32) {
    let mut r = SplitMix64::new(pixel_seed(x, y, li, SEED ^ 0x0064_6570_7468)); // "depth"
    let (s, t) = (r.next_f32() - 0.5, r.next_f32() - 0.5);
    if sphere { (s * 0.7, t * 0.7) } else { (s * 0.5, t * 0.5) }
}

/// Does pass 1's count at the light centre include the receiver's own triangle? It does when
/// the triangle is in the centre's cap and the eye sees it from the side away from the centre
/// (a sheet seen from behind): the eye ray then reaches `p` inside the triangle's own volume.
fn own_counted(scene: &Scene, own: (u32, u32), c: Vec3, eye: Vec3) -> bool {
    let m = &scene.meshes[own.0 as usize];
    if !m.material.casts_shadow {
        return false;
    }
    let Some(tri) = m.topology.get(own.1 as usize) else { return false };
    let p = tri.map(|i| m.positions[i as usize].as_dvec3());
    let n = (p[1] - p[0]).cross(p[2] - p[0]);
    let (fc, fe) = (n.dot(c.as_dvec3() - p[0]), n.dot(eye.as_dvec3() - p[0]));
    let in_cap = fc > 0.0 || (fc < 0.0 && m.material.two_sided);
    in_cap && fe != 0.0 && (fc > 0.0) != (fe > 0.0)
}

/// Counters of one run.
#[derive(Clone, Copy, Debug, Default)]
pub struct DcCounts {
    /// (receiver, wedge) pairs tested.
    pub pixels_tested: u64,
    /// Edge updates applied (each touches every sample of its pixel).
    pub edge_updates: u64,
    /// Per-sample counter updates (`edge_updates × N`).
    pub sample_updates: u64,
    /// Pixels whose anchor was within rounding of an edge's plane, decided by counting rays.
    pub fallback_pixels: u64,
    /// Pixels some wedge reaches that were decided by `rt:N`'s shadow rays ([`Path`]).
    pub traced_pixels: u64,
    /// Pass 1's footprint tests, in the tiles that needed its count.
    pub pass1_tested: u64,
    /// Of `traced_pixels`, those traced because their tile spent its test budget.
    pub budget_pixels: u64,
}

/// Pass 1 of one light, run per tile where [`render`] needs its count (a tile whose pixels all
/// take rays or updates never reads it): the eye count, the shadow quads from the light centre
/// and their screen setup and tile bins ([`crate::pass1::bin`]; `None`: no quad reaches a tile).
pub struct HardPass<'a> {
    pub eye_count: i32,
    pub quads: &'a [ShadowQuad],
    pub binned: Option<(Vec<Option<crate::pass1::QuadRaster>>, crate::raster::tiles::Bins)>,
}

/// Which way a pixel that some candidate's wedge reaches gets its `N` samples decided. Both
/// ways decide `rt:N`'s samples, so the choice changes no pixel beyond the ties the module docs
/// describe (and where it traces, the pixel is `rt:N`'s, bit for bit).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Path {
    /// Per pixel, the cheaper of the two by [`prefers_rays`]; per tile, rays for the pixels still
    /// undecided once its tests have cost what their rays would ([`tile_budget`]).
    #[default]
    Auto,
    /// The anchor ray and the edge updates (counting rays only where the anchor ties).
    Updates,
    /// `rt:N`'s shadow rays ([`crate::reference::rt::PixelRays`]).
    Rays,
}

/// The cost model of [`Path::Auto`], in units of one per-sample counter update: a shadow ray
/// (any hit, from the receiver to one sample) costs [`RAY_COST`], the anchor's counting ray
/// (every hit to the light) [`ANCHOR_COST`], building one edge update (in-wedge test share,
/// multiplicity, the update's planes) [`BUILD_COST`]. A pixel with `u` edge updates costs
/// `ANCHOR_COST + u·(BUILD_COST + N)` by updates and at most `RAY_COST·N` by rays. Chosen from
/// runs with `RAY_COST` 100 to 1000 (2-core AMD EPYC, AVX2, issue 22): the helmet, whose
/// in-wedge pixels have ~10³ updates and cost ~15 in-wedge tests per update, wants it low (its
/// pixels trace at any of these values); the bunny, whose rays cross its own dense surface and
/// whose pixels have tens of updates, loses at 200 (8.9k pixels traced, slower than none). A
/// cost that follows the scene (a deterministic proxy such as BVH nodes per ray) would fit both.
pub const RAY_COST: u64 = 400;
/// See [`RAY_COST`].
pub const ANCHOR_COST: u64 = 600;
/// See [`RAY_COST`].
pub const BUILD_COST: u64 = 30;

/// Does a pixel with `updates` edge updates and `n` samples trace rays under [`Path::Auto`]?
#[inline]
pub fn prefers_rays(updates: usize, n: usize) -> bool {
    ANCHOR_COST + updates as u64 * (BUILD_COST + n as u64) > RAY_COST * n as u64
}

/// The fewest updates with which a pixel of `n` samples traces, under `path` (`u32::MAX`:
/// never; `rays`: whether shadow rays are at hand).
pub fn trace_threshold(path: Path, n: usize, rays: bool) -> u32 {
    match (path, rays) {
        (Path::Updates, _) | (_, false) => u32::MAX,
        (Path::Rays, true) => 1,
        (Path::Auto, true) => {
            let (ray, per) = (RAY_COST * n as u64, BUILD_COST + n as u64);
            // The least u with ANCHOR_COST + u·per > ray (prefers_rays).
            (ray.saturating_sub(ANCHOR_COST) / per + 1).min(u32::MAX as u64) as u32
        }
    }
}

/// Work units of one box test against a wedge's planes in [`LightPass::tile_updates`] (one
/// lane of the in-wedge test is 1).
const BOX_WORK: u64 = 4;

/// A tile's budget of in-wedge test work (lanes tested plus box tests, [`BOX_WORK`]) before its
/// pixels still undecided take rays: the rays' cost, `live` pixels × `n` rays at
/// [`TILE_BUDGET`] work units per ray. Past it the tile's cost is at most its rays' plus that
/// much again (rent or buy), however many wedges its bin list holds: on the FlightHelmet a tile
/// under the helmet has up to 43k wedges in its list and ~80% of its pixels trace anyway.
/// The cut is also taken early, after any strided pass whose spend extrapolated over the whole
/// list exceeds the budget, a heuristic that may also cut a tile that would have finished
/// (helmet ssv-dc:16, 1 thread, min of 5: 690 → 632 ms; the cut at 2× or ½× the extrapolation
/// measured 637 and 625, the bunny unchanged within noise).
fn tile_budget(live: u64, n: usize) -> u64 {
    live * n as u64 * TILE_BUDGET
}

/// The longest bin list a tile of `live` receivers tests ([`pass2::bin_capped`]): at
/// [`PRE_CUT_WORK`] per listed wedge, a longer one would likely spend the tile's budget
/// ([`tile_budget`]), so the tile traces without building its list or testing it (a
/// heuristic, as the early cut is: the traced pixels are `rt:N`'s either way).
fn tile_cap(live: u64, n: usize) -> u32 {
    (tile_budget(live, n) / PRE_CUT_WORK).min(u32::MAX as u64) as u32
}

/// Work units a listed wedge typically costs in a tile its wedges crowd: its tile-box test,
/// then the box tests and 32-lane tests of the row pairs its rectangle covers (a wedge the live
/// receivers' box rejects costs only its [`BOX_WORK`], so this is an estimate, not a bound;
/// chosen from measurements). On the FlightHelmet
/// (512², issue 22) the tiles that spend their budget hold 8–44+ listed wedges per receiver at
/// N = 16 (the median 36) and those that do not at most 6; at 96 a tile is cut at 8 per
/// receiver for N = 16 and 32 for N = 64, and no tile that would have finished its tests is.
const PRE_CUT_WORK: u64 = 96;

/// Work units one shadow ray costs, for [`tile_budget`]: measured on the FlightHelmet at 512²
/// (2-core AMD EPYC, AVX2, issue 22): ~4 ns per unit of in-wedge test work (113M units in
/// ~0.45 s), ~190 ns per rt:16 ray, so ≈ 48. Swept 4–64 single-threaded (min of 5 runs, CPU
/// time): helmet ssv-dc:16 1529 ms without a budget → 1277 at 48 (1137–1200 at 8–32), ssv-dc:64
/// 2595 → 2251; the bunny, whose rays are dearer (its in-wedge rays graze its dense surface),
/// unchanged at 48 (758 → 786, 921 → 874, the noise) and slower below 32 (ssv-dc:64 1278 at 16,
/// 1594 at 4).
pub const TILE_BUDGET: u64 = 48;

/// Per-pixel scratch: the pixel's samples, weights and counters.
#[derive(Default)]
struct Scratch {
    sig: Vec<f32>,
    tau: Vec<f32>,
    w: Vec<Vec3>,
    d: Vec<i32>,
}

/// One tile's edge updates grouped by pixel: pixel `i`'s are `updates[start[i]..end[i]]`, in bin
/// (wedge) order; `traced[i]`: the pixel takes `rt:N`'s rays instead (its updates not built).
struct TileUpdates {
    start: [u32; TILE_PIXELS],
    end: [u32; TILE_PIXELS],
    traced: [bool; TILE_PIXELS],
    updates: Vec<EdgeUpdate>,
}

impl TileUpdates {
    const EMPTY: TileUpdates =
        TileUpdates { start: [0; TILE_PIXELS], end: [0; TILE_PIXELS], traced: [false; TILE_PIXELS], updates: Vec::new() };
    fn of(&self, i: usize) -> &[EdgeUpdate] {
        &self.updates[self.start[i] as usize..self.end[i] as usize]
    }
}

/// A wedge that reaches some lanes of a row pair of the tile: `lanes` bit `i` set where lane `i`
/// is inside it (and its multiplicity there is nonzero, for two-triangle edges).
#[derive(Clone, Copy)]
struct Hit {
    wedge: u32,
    pair: u32,
    lanes: u32,
}

const _: () = assert!(LANES == 32, "Hit::lanes holds one bit per lane");

/// How many interleaved passes [`LightPass::tile_updates`] makes over a tile's bin list.
const STRIDE: usize = 32;
/// A pixel traces early when its count extrapolated over the bin list is this many times the
/// threshold ([`trace_threshold`]).
const EARLY: u64 = 2;

/// The bounding box of the lanes of a row pair where `live[i] != 0` (`None`: no such lane).
fn pair_box((x, y, z): (&[f32; LANES], &[f32; LANES], &[f32; LANES]), live: &[u32; LANES]) -> Option<Aabb> {
    let b = Aabb::from_points((0..LANES).filter(|&i| live[i] != 0).map(|i| Vec3::new(x[i], y[i], z[i])));
    (!b.is_empty()).then_some(b)
}

/// Can a point of box `b` be inside every plane (`n·p + w ≥ 0`)? Conservative: a plane rejects
/// the box only where its maximum over the box is below minus a rounding margin (1e-5 of the
/// magnitudes in the sum, 20× the f32 evaluation's bound in [`classify_row`]).
#[inline]
fn box_may_enter(planes: &[glam::Vec4], b: &Aabb) -> bool {
    let (c, h) = ((b.min + b.max) * 0.5, (b.max - b.min) * 0.5);
    planes.iter().all(|pl| {
        let n = pl.truncate();
        let (mid, r) = (n.dot(c) + pl.w, n.abs().dot(h));
        let mag = n.abs().dot(c.abs() + h) + pl.w.abs();
        mid + r >= -1e-5 * mag
    })
}

/// The lane mask of `v` (bit `i` set where `v[i] != 0`).
#[inline]
fn lane_mask<T: Copy + PartialEq + Default>(v: &[T; LANES]) -> u32 {
    let mut m = 0;
    for (i, x) in v.iter().enumerate() {
        m |= ((*x != T::default()) as u32) << i;
    }
    m
}

/// `rt:N`'s shadow rays for the pixels that trace, through the prepared scene's shadow-ray BVH,
/// built by the first pixel that needs it (a scene none of whose pixels trace never builds it).
pub struct Tracer<'a> {
    pub rays: PixelRays<'a>,
    scene: &'a Scene,
    slot: &'a std::sync::OnceLock<ShadowBvh>,
    /// The build time, when this pass built the BVH.
    built: std::sync::Mutex<Option<std::time::Duration>>,
}

impl<'a> Tracer<'a> {
    pub fn new(rays: PixelRays<'a>, scene: &'a Scene, slot: &'a std::sync::OnceLock<ShadowBvh>) -> Self {
        Tracer { rays, scene, slot, built: Default::default() }
    }
    /// `rt:N`'s value of pixel `(x, y)`.
    fn pixel(&self, x: u32, y: u32) -> Vec3 {
        let bvh = self.slot.get_or_init(|| {
            let b = crate::reference::rt::build(self.scene);
            *self.built.lock().unwrap_or_else(|e| e.into_inner()) = Some(b.build_time);
            b
        });
        self.rays.pixel(bvh, x, y).unwrap_or(Vec3::ONE)
    }
    /// How long this pass spent building the BVH (`None`: it was built before, or not at all).
    pub fn build_time(&self) -> Option<std::time::Duration> {
        *self.built.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// What every tile of one light's depth-complexity pass shares.
struct LightPass<'a> {
    scene: &'a Scene,
    li: usize,
    light: &'a Light,
    cands: &'a Candidates,
    view: &'a View,
    gbuf: &'a GBuffer,
    hard: &'a HardPass<'a>,
    bvh: &'a anchor::AnchorBvh,
    /// `rt:N`'s shadow rays (`None`: [`Path::Updates`], never traced).
    rays: Option<&'a Tracer<'a>>,
    path: Path,
    sampler: LightSampler,
    nu: u32,
    nv: u32,
    n: usize,
    textured: bool,
    /// A pixel no wedge changes keeps its anchor: lit, or dark in the channels the light emits.
    dark: Vec3,
    /// Rect lights: the one sample plane of every receiver.
    rect_plane: Option<SamplePlane>,
}

impl LightPass<'_> {
    /// Per wedge of the tile's bin list, the in-wedge test and the multiplicity of the tile's
    /// receivers (pass 2's packets); then per pixel the choice of [`Path`] from its number of
    /// candidate updates; then the edge updates of the pixels that count, grouped by pixel.
    /// `over`: the tile's bin list was left out as longer than its budget allows
    /// ([`tile_cap`]): its receivers all trace, untested.
    fn tile_updates(&self, tc: TileCoord, list: &[u32], rects: &[Option<PixelRect>], over: bool, k: &mut DcCounts) -> TileUpdates {
        let (cands, gt) = (self.cands, self.gbuf.pixels.tile(tc.index));
        let tp = TilePoints::new(self.view, self.gbuf, tc, None);
        let (mut ids_m, mut ids_t) = ([[u32::MAX; TILE]; TILE], [[u32::MAX; TILE]; TILE]);
        for (i, g) in gt.iter().enumerate() {
            ids_m[i / TILE][i % TILE] = g.mesh;
            ids_t[i / TILE][i % TILE] = g.tri;
        }
        let wp = &tp.world;
        let rows = |pair: usize| (TilePoints::pair(&wp[0], pair), TilePoints::pair(&wp[1], pair), TilePoints::pair(&wp[2], pair));
        let pair_tris =
            |cand: &Candidate| (cand.t1 - cand.t0 == 2).then(|| [cands.tris[cand.t0 as usize], cands.tris[cand.t0 as usize + 1]]);
        let mut mult = [0i32; LANES];
        // 1. Which lanes each wedge reaches. A lane whose count already makes it trace
        // (`saturated`) is left out of the later wedges' tests (its final count only grows), and
        // a row pair whose receivers' box is outside one of a wedge's planes is not tested.
        let threshold = trace_threshold(self.path, self.n, self.rays.is_some());
        let mut live = [[0u32; LANES]; TILE / 2];
        let mut boxes = [None; TILE / 2];
        for (pair, (l, b)) in live.iter_mut().zip(&mut boxes).enumerate() {
            *l = *TilePoints::pair(&tp.valid, pair);
            *b = pair_box(rows(pair), l);
        }
        let union = |boxes: &[Option<Aabb>]| boxes.iter().flatten().copied().reduce(Aabb::union);
        let mut tile_box = union(&boxes);
        let mut hits: Vec<Hit> = Vec::new();
        let mut count = [0u32; TILE_PIXELS];
        let tile_rect = PixelRect { x0: tc.x0, y0: tc.y0, x1: tc.x1, y1: tc.y1 };
        let (mut inside, mut side) = ([0u32; LANES], [0.0f32; LANES]);
        // The bin list in STRIDE interleaved passes: a pixel's wedges, consecutive edges of one
        // part, are met spread over the list. After each pass, a pixel whose count extrapolated
        // over the whole list is EARLY × the threshold traces without further tests (any rule
        // that depends only on the tile's data keeps the image independent of threads; either
        // way gives rt:N's samples).
        let stride = STRIDE.min(list.len().max(1));
        let mut done = 0u64;
        // The tile's test budget: what its live pixels' rays would cost ([`TILE_BUDGET`]).
        let live0: u64 = live.iter().map(|l| l.iter().filter(|&&v| v != 0).count() as u64).sum();
        let budget = if self.path == Path::Auto && threshold != u32::MAX { tile_budget(live0, self.n) } else { u64::MAX };
        let mut spent = 0u64;
        let mut cut = over;
        'passes: for s in 0..if over { 0 } else { stride } {
            for &wi in list.iter().skip(s).step_by(stride) {
                done += 1;
                let Some(tb) = &tile_box else { break 'passes };
                if spent > budget {
                    cut = true;
                    break 'passes;
                }
                let w = &cands.wedges[wi as usize];
                let Some(wr) = rects[wi as usize] else { continue };
                spent += BOX_WORK;
                if !box_may_enter(w.planes(), tb) {
                    continue;
                }
                // The planes the live receivers are not all well inside of (the others pass
                // every live lane: left out of the lane tests, the same decisions).
                let kept = pass2::PlanesLeft::not_well_inside(w.planes(), tb);
                let planes = kept.planes();
                let r = wr.intersect(&tile_rect);
                let (i0, i1) = ((r.x0 - tc.x0) as usize, (r.x1 - tc.x0) as usize);
                let (ry0, ry1) = ((r.y0 - tc.y0) as usize, (r.y1 - tc.y0) as usize);
                let mut tris = None;
                for pair in ry0 / 2..ry1.div_ceil(2) {
                    let Some(b) = &boxes[pair] else { continue };
                    spent += BOX_WORK;
                    if !box_may_enter(planes, b) {
                        continue;
                    }
                    spent += LANES as u64;
                    let range = |row: usize| {
                        if (ry0..ry1).contains(&row) { ((i0 + (row % 2) * TILE) as u32, (i1 + (row % 2) * TILE) as u32) } else { (0, 0) }
                    };
                    let (x, y, z) = rows(pair);
                    let (tested, n_in) = classify_row_early(
                        planes,
                        w.quad.n,
                        w.quad.anchor(),
                        x,
                        y,
                        z,
                        &live[pair],
                        range(2 * pair),
                        range(2 * pair + 1),
                        &mut inside,
                        &mut side,
                    );
                    k.pixels_tested += tested as u64;
                    if n_in == 0 {
                        continue;
                    }
                    let tris = *tris.get_or_insert_with(|| pair_tris(&cands.edges[wi as usize]));
                    let lanes = match &tris {
                        Some(tr) => {
                            let (m, t) = (TilePoints::pair(&ids_m, pair), TilePoints::pair(&ids_t, pair));
                            if multiplicity_row(tr, x, y, z, m, t, &inside, &mut mult) == 0 {
                                continue;
                            }
                            lane_mask(&mult)
                        }
                        None => lane_mask(&inside),
                    };
                    hits.push(Hit { wedge: wi, pair: pair as u32, lanes });
                    let mut b = lanes;
                    let mut full = false;
                    while b != 0 {
                        let lane = b.trailing_zeros() as usize;
                        let c = &mut count[2 * pair * TILE + lane];
                        *c += 1;
                        if *c >= threshold {
                            live[pair][lane] = 0;
                            full = true;
                        }
                        b &= b - 1;
                    }
                    if full {
                        boxes[pair] = pair_box(rows(pair), &live[pair]);
                        tile_box = union(&boxes);
                    }
                }
            }
            if threshold == u32::MAX || s + 1 == stride {
                continue;
            }
            // Extrapolated budget (a heuristic): after pass `s` of `stride` the tile has tested
            // about (s+1)/stride of its wedges; when that share already cost more than its
            // budget's share, the whole list would likely overrun it, so the tile traces now
            // instead of spending the rest of the budget first. Later passes are often cheaper
            // (pixels saturate, the tile box shrinks), so it may cut a tile that would have
            // finished; the traced pixels are rt:N's either way, and the worst case stays
            // about twice the rays.
            if budget != u64::MAX && spent.saturating_mul(stride as u64) > budget.saturating_mul(s as u64 + 1) {
                cut = true;
                break 'passes;
            }
            let bar = done * threshold as u64 * EARLY;
            let mut changed = false;
            for (pair, l) in live.iter_mut().enumerate() {
                for (lane, v) in l.iter_mut().enumerate() {
                    let c = count[2 * pair * TILE + lane] as u64;
                    if *v != 0 && c > 0 && c * list.len() as u64 >= bar {
                        *v = 0;
                        changed = true;
                    }
                }
                if changed {
                    boxes[pair] = pair_box(rows(pair), l);
                }
            }
            if changed {
                tile_box = union(&boxes);
            }
        }
        // 2. Per pixel, rays or updates.
        let mut out = TileUpdates::EMPTY;
        let mut traced_lanes = [0u32; TILE / 2];
        let mut total = 0;
        for i in 0..TILE_PIXELS {
            // Saturated: valid, with hits, and no longer live; or, where the tile spent its
            // budget, every pixel still live (its remaining wedges untested).
            let l = live[i / (2 * TILE)][i % (2 * TILE)] != 0;
            let trace = (count[i] > 0 && !l) || (cut && l);
            out.traced[i] = trace;
            // (A live lane is a receiver: counted here, as the traced ones are when resolved.)
            k.budget_pixels += (cut && l) as u64;
            traced_lanes[i / (2 * TILE)] |= (trace as u32) << (i % (2 * TILE));
            out.start[i] = total;
            out.end[i] = total;
            if !trace {
                total += count[i];
            }
        }
        // 3. The updates of the pixels that count, each into its own slot range.
        out.updates.resize(total as usize, EdgeUpdate::default());
        let (mut qs, mut qt) = ([[0.0f32; TILE]; TILE], [[0.0f32; TILE]; TILE]);
        for y in tc.y0..tc.y1 {
            for x in tc.x0..tc.x1 {
                let (r, c) = ((y - tc.y0) as usize, (x - tc.x0) as usize);
                (qs[r][c], qt[r][c]) = anchor_coords(x, y, self.li, self.rect_plane.is_none());
            }
        }
        let mut row_out = RowUpdates::ZERO;
        let push = |out: &mut TileUpdates, pi: usize, u: EdgeUpdate| {
            out.updates[out.end[pi] as usize] = u;
            out.end[pi] += 1;
        };
        for h in &hits {
            let lanes = h.lanes & !traced_lanes[h.pair as usize];
            if lanes == 0 {
                continue;
            }
            let pair = h.pair as usize;
            let cand = &cands.edges[h.wedge as usize];
            let tris = pair_tris(cand);
            let (x, y, z) = rows(pair);
            if let Some(tr) = &tris {
                for (i, v) in inside.iter_mut().enumerate() {
                    *v = (lanes >> i) & 1;
                }
                let (m, t) = (TilePoints::pair(&ids_m, pair), TilePoints::pair(&ids_t, pair));
                multiplicity_row(tr, x, y, z, m, t, &inside, &mut mult);
            }
            if let (Some(sp), Some(_)) = (&self.rect_plane, &tris) {
                // Rect light, two-triangle edge: all lanes at once.
                let (a, b) = (TilePoints::pair(&qs, pair), TilePoints::pair(&qt, pair));
                if update_row(cand, sp, x, y, z, a, b, &mult, &mut row_out) > 0 {
                    let mut b = lane_mask(&row_out.keep);
                    while b != 0 {
                        let lane = b.trailing_zeros() as usize;
                        push(&mut out, 2 * pair * TILE + lane, row_out.lane(lane));
                        b &= b - 1;
                    }
                }
                continue;
            }
            let mut b = lanes;
            while b != 0 {
                let lane = b.trailing_zeros() as usize;
                b &= b - 1;
                let (row, col) = (2 * pair + lane / TILE, lane % TILE);
                let pi = row * TILE + col;
                let p = tp.point(row, col);
                let sp = SamplePlane::new(self.light, p);
                let q = (qs[row][col], qt[row][col]);
                let g = gt[pi];
                let u = match tris {
                    Some(_) => edge_update_with(cand, mult[lane], p, &sp, q),
                    None => edge_update(cands, cand, p, (g.mesh, g.tri), &sp, q),
                };
                if let Some(u) = u {
                    push(&mut out, pi, u);
                }
            }
        }
        out
    }

    /// Every pixel of the tile from its updates: none, pass 1's count; else `rt:N`'s shadow
    /// rays or the anchor ray and the updates, as [`Path`] says.
    fn resolve_tile(&self, tc: TileCoord, tile: &mut [Vec3], ups: &TileUpdates, k: &mut DcCounts) {
        let gt = self.gbuf.pixels.tile(tc.index);
        // Pass 1's count, only for a tile where some pixel keeps it (none traced, no update).
        let mut hv = [1.0 - self.hard.eye_count as f32; TILE_PIXELS];
        if (0..TILE_PIXELS).any(|i| gt[i].is_hit() && !ups.traced[i] && ups.of(i).is_empty()) {
            if let Some(b) = &self.hard.binned {
                k.pass1_tested += crate::pass1::render_tile(self.hard.quads, b, self.view, self.gbuf, tc, &mut hv);
            }
        }
        let mut sc = Scratch::default();
        for y in tc.y0..tc.y1 {
            for x in tc.x0..tc.x1 {
                let i = tc.local(x, y);
                let g = gt[i];
                if !g.is_hit() {
                    continue;
                }
                if ups.traced[i] {
                    k.traced_pixels += 1;
                    tile[i] = self.rays.map_or(Vec3::ONE, |r| r.pixel(x, y));
                    continue;
                }
                let u = ups.of(i);
                if u.is_empty() {
                    // The count is the same for the whole light: pass 1's, without p's own
                    // triangle (the convention of the updates and of the ray tracer).
                    // (Only a shadowed pixel can be lit by leaving its own triangle out.)
                    let h = (1.0 - hv[i]).round() as i32;
                    let lit = h <= 0 || (h == 1 && own_counted(self.scene, (g.mesh, g.tri), self.light.center, self.view.eye));
                    tile[i] = if lit { Vec3::ONE } else { self.dark };
                    continue;
                }
                tile[i] = self.by_updates(x, y, g.t, (g.mesh, g.tri), u, &mut sc, k);
            }
        }
    }

    /// One pixel by its anchor ray and edge updates `ups`: `rt:N`'s samples, a counter each.
    #[allow(clippy::too_many_arguments)]
    fn by_updates(&self, x: u32, y: u32, t: f32, own: (u32, u32), ups: &[EdgeUpdate], sc: &mut Scratch, k: &mut DcCounts) -> Vec3 {
        let n = self.n;
        let p = receiver_point(self.view, x, y, t);
        let sp = SamplePlane::new(self.light, p);
        let q = anchor_coords(x, y, self.li, sp.sphere);
        k.edge_updates += ups.len() as u64;
        k.sample_updates += (ups.len() * n) as u64;
        sc.sig.resize(n, 0.0);
        sc.tau.resize(n, 0.0);
        let mut rng = SplitMix64::new(pixel_seed(x, y, self.li, SEED));
        let mut j = 0;
        if self.textured {
            sc.w.resize(n, Vec3::ZERO);
            for_each_stratified(self.nu, self.nv, &mut rng, |s, t| {
                (sc.sig[j], sc.tau[j], sc.w[j]) = sample_coords(&self.sampler, s, t);
                j += 1;
            });
        } else {
            for_each_stratified(self.nu, self.nv, &mut rng, |s, t| {
                let (a, b, _) = sample_coords(&self.sampler, s, t);
                (sc.sig[j], sc.tau[j]) = (a, b);
                j += 1;
            });
        }
        sc.d.clear();
        if ups.iter().any(|u| u.tie) {
            // The anchor is within rounding of an edge's plane: count each sample's layers
            // with a ray instead (rare: a few pixels per image).
            k.fallback_pixels += 1;
            let pd = p.as_dvec3();
            for j in 0..n {
                let s = (sp.c + sp.u * sc.sig[j] + sp.v * sc.tau[j]).as_dvec3();
                sc.d.push(self.bvh.count(s, pd, own));
            }
        } else {
            let qw = (sp.c + sp.u * q.0 + sp.v * q.1).as_dvec3();
            sc.d.resize(n, self.bvh.count(qw, p.as_dvec3(), own));
            apply_updates(&mut sc.d, &sc.sig, &sc.tau, ups);
        }
        let visible = sc.d.iter().filter(|&&d| d == 0).count();
        if self.textured {
            let (mut vis, mut wsum) = (Vec3::ZERO, Vec3::ZERO);
            for (&d, &w) in sc.d.iter().zip(&sc.w) {
                wsum += w;
                if d == 0 {
                    vis += w;
                }
            }
            // `dark` holds 1 in the channels the light does not emit.
            normalize(vis, wsum, visible as f32 / n as f32, self.dark.cmpgt(Vec3::ZERO))
        } else {
            normalize(Vec3::splat(visible as f32), Vec3::splat(n as f32), visible as f32 / n as f32, glam::BVec3::FALSE)
        }
    }
}

/// The depth-complexity V-buffer of light `li` (RGB, row-major, 1 on background), from pass 1
/// (`hard`, the count `H` at the light centre, run per tile where needed) and the light's
/// candidates. `rays`: `rt:N`'s shadow rays for the pixels
/// `path` traces (`None`: none is traced).
#[allow(clippy::too_many_arguments)]
pub fn render(
    scene: &Scene,
    li: usize,
    cands: &Candidates,
    samples: u32,
    view: &View,
    gbuf: &GBuffer,
    tile_bounds: &[Option<Aabb>],
    hard: &HardPass,
    bvh: &anchor::AnchorBvh,
    rays: Option<&Tracer>,
    path: Path,
    sequential: bool,
) -> (TiledBuffer<Vec3>, DcCounts) {
    use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
    let light = &scene.lights[li];
    let sampler = LightSampler::new(light);
    let (nu, nv) = sampler.grid(samples.max(1));
    let textured = matches!(sampler, LightSampler::Rect { texture: Some(_), .. });
    // A pixel no wedge changes keeps its anchor: lit, or dark in the channels the light emits.
    let dark = Vec3::select(light.dark_channels(), Vec3::ONE, Vec3::ZERO);
    let rect_plane = matches!(light.shape, LightShape::Rect { .. }).then(|| SamplePlane::new(light, Vec3::ZERO));
    let pass = LightPass {
        scene,
        li,
        light,
        cands,
        view,
        gbuf,
        hard,
        bvh,
        rays,
        path,
        sampler,
        nu,
        nv,
        n: (nu * nv) as usize,
        textured,
        dark,
        rect_plane,
    };
    let mut out = TiledBuffer::new(view.width, view.height, Vec3::ONE);
    // Where a tile's list would be too long to test within its budget, the tile traces and its
    // list is never built.
    let threshold = trace_threshold(path, pass.n, rays.is_some());
    let caps: Option<Vec<u32>> = (path == Path::Auto && threshold != u32::MAX).then(|| {
        (0..out.grid.tile_count()).map(|t| tile_cap(gbuf.pixels.tile(t).iter().filter(|g| g.is_hit()).count() as u64, pass.n)).collect()
    });
    let binned = pass2::bin_capped(&cands.wedges, view, tile_bounds, &out.grid, sequential, caps.as_deref());
    let counters = [(); 7].map(|_| AtomicU64::new(0));
    out.for_each_tile(sequential, |tc, tile| {
        let mut k = DcCounts::default();
        let ups = match &binned {
            Some((rects, bins, over)) if over[tc.index] || !bins.lists[tc.index].is_empty() => {
                pass.tile_updates(tc, &bins.lists[tc.index], rects, over[tc.index], &mut k)
            }
            _ => TileUpdates::EMPTY,
        };
        pass.resolve_tile(tc, tile, &ups, &mut k);
        let all = [k.pixels_tested, k.edge_updates, k.sample_updates, k.fallback_pixels, k.traced_pixels, k.pass1_tested, k.budget_pixels];
        for (c, v) in counters.iter().zip(all) {
            c.fetch_add(v, Relaxed);
        }
    });
    let [a, b, c, d, e, f, g] = counters.map(|c| c.into_inner());
    let counts = DcCounts {
        pixels_tested: a,
        edge_updates: b,
        sample_updates: c,
        fallback_pixels: d,
        traced_pixels: e,
        pass1_tested: f,
        budget_pixels: g,
    };
    (out, counts)
}

/// Depth complexity sampling as a [`Visibility`] method (`ssv-dc:N`): silhouettes and pass 1
/// from the light centre as in soft shadow volumes, then the potential silhouettes' wedges and
/// `N` samples per receiver inside them, each pixel by counters or by `rt:N`'s shadow rays
/// ([`Path`]). Keeps its anchor BVH and the shadow-ray BVH (shared with the prepared scene's
/// `rt` methods) for later frames.
pub struct DepthComplexity {
    pub samples: u32,
    pub path: Path,
    bvh: std::sync::OnceLock<anchor::AnchorBvh>,
    edges: std::sync::OnceLock<EdgeTriangles>,
    rays_bvh: std::sync::Arc<std::sync::OnceLock<ShadowBvh>>,
}

impl DepthComplexity {
    pub fn new(samples: u32) -> Self {
        Self::with_bvh(samples, Default::default())
    }
    /// With the prepared scene's shadow-ray BVH slot (built once for every method that traces).
    pub fn with_bvh(samples: u32, rays_bvh: std::sync::Arc<std::sync::OnceLock<ShadowBvh>>) -> Self {
        DepthComplexity { samples, path: Path::Auto, bvh: Default::default(), edges: Default::default(), rays_bvh }
    }
    /// The same method deciding its pixels by `path` (tests force each one).
    pub fn with_path(self, path: Path) -> Self {
        DepthComplexity { path, ..self }
    }
}

impl Visibility for DepthComplexity {
    fn needs_adjacency(&self) -> bool {
        true
    }
    fn plan_light(&self, scene: &Scene, i: usize, p: &mut Plan) {
        let l = &scene.lights[i];
        let shape = l.shape_name();
        crate::volumes::plan_volumes(p, scene, i);
        p.stages.push((
            format!("light {i}: potential silhouettes"),
            format!("edges whose multiplicity can be nonzero from a point of the {shape} light"),
        ));
        p.stages.push((format!("light {i}: wedges"), "one per potential silhouette edge".into()));
        p.stages.push((
            format!("light {i}: depth complexity"),
            format!("{} samples per receiver inside a wedge (rt:{}'s sample set), a counter each", self.samples, self.samples),
        ));
        let textured = l.texture.is_some() || l.video.is_some();
        p.buffers.push((
            format!("light {i}: V-buffer (f32 RGB) + pass-1 count (f32)"),
            crate::raster::tiles::padded_pixels(scene.camera.width, scene.camera.height) * 16,
        ));
        p.buffers.push((format!("light {i}: per-thread sample counters"), self.samples as u64 * 16));
        p.left_out.push(format!("light {i}: coverage computation and coverage textures (samples instead)"));
        if !textured {
            p.left_out.push(format!("light {i}: per-sample weights (uncoloured light)"));
        }
    }
    fn light(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<Vec<Vec3>> {
        if let Some(v) = crate::volumes::enclosed_light(ctx, li, stats) {
            return Ok(v);
        }
        let light = &ctx.scene.lights[li];
        // Pass 1's setup and bins; its tiles run inside `render`, where a pixel keeps its count.
        let (eye_count, quads) = crate::volumes::silhouette_quads(ctx, li, stats).unwrap_or_default();
        let t = Instant::now();
        let grid = crate::raster::tiles::TileGrid::new(ctx.view.width, ctx.view.height);
        let binned = crate::pass1::bin(&quads, ctx.view, ctx.tile_bounds, &grid);
        let hard = HardPass { eye_count, quads: &quads, binned };
        stats.time("pass1 (setup and bins)", t.elapsed());
        // One-off, per prepared scene: each edge's triangles and the triangle normals.
        let t = Instant::now();
        let mut fresh = false;
        let edges = self.edges.get_or_init(|| {
            fresh = true;
            EdgeTriangles::new(ctx.scene, ctx.adjacency)
        });
        if fresh {
            stats.time("setup", t.elapsed());
        }
        let t = Instant::now();
        let cands = candidates(ctx.scene, ctx.adjacency, edges, light);
        stats.wedges += cands.wedges.len();
        stats.potential_silhouette_wedges += cands.wedges.len();
        stats.wedge_fallback_planes += cands.wedges.iter().map(|w| w.missing as usize).sum::<usize>();
        stats.time("wedges", t.elapsed());
        let mut built = None;
        let bvh = self.bvh.get_or_init(|| {
            let b = anchor::AnchorBvh::build(ctx.scene, ctx.adjacency, &self.rays_bvh);
            built = Some(b.build_time);
            b
        });
        if let Some(d) = built {
            stats.time("setup", d);
        }
        // The shadow rays of the pixels that trace, within the BVH memory budget (else none).
        let path = self.path;
        let budget_ok = || {
            self.rays_bvh.get().is_some()
                || crate::reference::rt::check_memory(ctx.scene, crate::reference::rt::default_memory_budget()).is_ok()
        };
        let tracer = (path != Path::Updates && budget_ok())
            .then(|| Tracer::new(PixelRays::new(ctx.scene, ctx.view, ctx.gbuf, li, self.samples), ctx.scene, &self.rays_bvh));
        let t = Instant::now();
        let (v, c) = render(
            ctx.scene,
            li,
            &cands,
            self.samples,
            ctx.view,
            ctx.gbuf,
            ctx.tile_bounds,
            &hard,
            bvh,
            tracer.as_ref(),
            path,
            ctx.sequential,
        );
        let elapsed = t.elapsed();
        match tracer.as_ref().and_then(|t| t.build_time()) {
            Some(b) => {
                stats.time("setup", b);
                stats.time("depth complexity", elapsed.saturating_sub(b));
            }
            None => stats.time("depth complexity", elapsed),
        }
        stats.traced_pixels += c.traced_pixels;
        stats.pixels_pass1 += c.pass1_tested;
        stats.budget_traced_pixels += c.budget_pixels;
        stats.shadow_bandwidth_bytes += c.pass1_tested * 12;
        stats.pixels_pass2 += c.pixels_tested;
        stats.pixel_wedge_evaluations += c.edge_updates;
        stats.sample_updates += c.sample_updates;
        stats.ray_fallback_pixels += c.fallback_pixels;
        let mut r = ctx.receiver.iter();
        Ok(crate::raster::rows::map_row_major(&v, |&v| if *r.next().unwrap_or(&false) { v } else { Vec3::ONE }))
    }
}
