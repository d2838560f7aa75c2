//! Penumbra wedges (paper §3.1, Figure 5): takes one silhouette edge and a rectangular light,
//! produces a convex bounding volume of the edge's exact penumbra volume (the swept cone
//! {x + λ(x − l) : x on the edge, l on the light, λ ≥ 0}), as half-spaces `n·x + d ≥ 0`.
//!
//! Construction. The exact penumbra volume of a segment and a convex light is convex — the
//! antipenumbra of the light through the edge as a window (Teller, "Computing the
//! antipenumbra of an area light source", SIGGRAPH 1992) — and bounded by its separating
//! planes: the two through the edge's line that touch the light at a corner (front and back),
//! and, per side of the light, the plane through that side and the edge endpoint that puts
//! the light and the other endpoint on opposite sides (of the two endpoints' planes about the
//! side, only the one at the larger angle from the light can: at most four). Added: a near
//! plane parallel to the light through the edge vertex nearest to it (no penumbra point lies
//! between). Beyond the paper: its §3.1 wedge (`paper_planes`: the vertex farther from the
//! light centre moved towards it to the distance of the other, front and back planes rotated
//! about that top edge, side planes about its perpendicular, until they touch the light)
//! bounds the same volume more loosely, built for hardware rasterization of its faces. Here
//! the wedge is only tested per pixel, so the tighter planes cost nothing: of §3.1's in-wedge
//! receiver points, 43% (FlightHelmet) and 35% (bunny) have coverage 0, and the exact planes
//! leave all of them out (the same coverages elsewhere: pass 2's V-buffers bit-identical).
//! §3.1's planes are added where the edge's line passes through the light (no front or back
//! plane exists), since its moved top edge may miss it.
//!
//! Why each plane is a valid bound (so the wedge contains the penumbra volume whatever the edge
//! does — the stiff cases of Figure 2 included): for an affine f with f ≤ 0 on the whole light
//! and f ≥ 0 on the whole original edge, every cone point has
//! `f(x + λ(x − l)) = (1 + λ) f(x) − λ f(l) ≥ 0`. Each candidate plane is built with the light
//! on its non-positive side and accepted only if both original vertices are on the
//! non-negative side (for §3.1's planes through e0', f(e0) = (1 − k) f(l_c) ≥ 0 with k ≥ 1
//! holds automatically). A plane that cannot be built that way (the edge's line pierces the
//! light, degenerate axes) is left out and counted: the wedge is then looser, never wrong.
//! Independent per edge, no shared planes between neighbours (the source of the old
//! algorithm's robustness problems).

use crate::coverage::packet::LANES;
use crate::coverage::{Emitter, LightFrame};
use crate::pass1::ShadowQuad;
use glam::{DVec3, Vec3, Vec4};
use multiversion::multiversion;

pub const MAX_PLANES: usize = 7;

/// One penumbra wedge: the edge's shadow quad (for the sign and the coverage), the edge in the
/// light frame, and the bounding half-spaces.
#[derive(Clone, Copy, Debug)]
pub struct Wedge {
    pub quad: ShadowQuad,
    pub e0l: [f32; 3],
    pub e1l: [f32; 3],
    pub planes: [Vec4; MAX_PLANES],
    pub n_planes: u8,
    /// Front and back planes that could not be built (the edge's line passes through the light;
    /// for a sphere light: §3.1's four planes): the wedge is looser there.
    pub missing: u8,
}

impl Wedge {
    /// Is p inside every bounding half-space?
    #[inline]
    pub fn contains(&self, p: Vec3) -> bool {
        self.planes[..self.n_planes as usize].iter().all(|pl| pl.x * p.x + pl.y * p.y + pl.z * p.z + pl.w >= 0.0)
    }
    pub fn planes(&self) -> &[Vec4] {
        &self.planes[..self.n_planes as usize]
    }
    /// Invariants: finite unit-normal planes, and both edge vertices inside the wedge (the edge
    /// is part of its own penumbra volume's boundary).
    pub fn validate(&self) -> Result<(), String> {
        for p in self.planes() {
            if !p.is_finite() || (p.truncate().length() - 1.0).abs() > 1e-3 {
                return Err(format!("wedge plane {p} is not a finite unit-normal plane"));
            }
        }
        for v in [self.quad.e0, self.quad.e1] {
            let worst = self.planes().iter().map(|p| p.truncate().dot(v) + p.w).fold(f32::INFINITY, f32::min);
            let scale = 1.0 + v.abs().max_element();
            if worst < -1e-4 * scale {
                return Err(format!("edge vertex {v} is outside its wedge by {worst}"));
            }
        }
        Ok(())
    }
}

/// Plane through `o` with normal `n` oriented so that all light corners are on the
/// non-positive side; `None` if the corners straddle it.
fn support(o: DVec3, n: DVec3, corners: &[DVec3; 4], tol: f64) -> Option<DVec3> {
    let nl = n.length();
    if !(nl > 0.0) {
        return None;
    }
    let n = n / nl;
    let f = corners.map(|c| n.dot(c - o));
    if f.iter().all(|&v| v <= tol) {
        Some(n)
    } else if f.iter().all(|&v| v >= -tol) {
        Some(-n)
    } else {
        None
    }
}

/// The two planes containing the line through `o` along `d` and tangent to the sphere, normals
/// oriented so the sphere is on the non-positive side; none if the line pierces the sphere.
fn sphere_tangents(o: DVec3, d: DVec3, c: DVec3, r: f64) -> Option<[DVec3; 2]> {
    let dl = d.length();
    if !(dl > 0.0) {
        return None;
    }
    let d = d / dl;
    let q = c - o;
    let qp = q - d * q.dot(d);
    let l = qp.length();
    if !(l > r * (1.0 + 1e-9)) {
        return None;
    }
    let a = qp / l;
    let b = d.cross(a);
    let cos = -r / l;
    let sin = (1.0 - cos * cos).sqrt();
    Some([a * cos + b * sin, a * cos - b * sin])
}

/// A wedge's planes while it is built, as (unit normal, point), on the stack. A rect light's
/// exact wedge has at most 7 (front, back, four sides, near); a push past [`MAX_PLANES`] (§3.1's
/// fallback planes, or near-duplicates of a degenerate edge) is dropped, which keeps the wedge
/// valid: every plane bounds the penumbra volume on its own, so any subset does.
struct PlaneList {
    p: [(DVec3, DVec3); MAX_PLANES],
    n: usize,
}

impl PlaneList {
    fn new() -> PlaneList {
        PlaneList { p: [(DVec3::ZERO, DVec3::ZERO); MAX_PLANES], n: 0 }
    }
    fn push(&mut self, n: DVec3, o: DVec3) {
        if self.n < MAX_PLANES {
            self.p[self.n] = (n, o);
            self.n += 1;
        }
    }
    fn as_slice(&self) -> &[(DVec3, DVec3)] {
        &self.p[..self.n]
    }
}

/// Builds the wedge of `quad`'s edge for a light of either shape.
pub fn build_for(quad: &ShadowQuad, emitter: &Emitter) -> Wedge {
    match emitter {
        Emitter::Rect(l) => build(quad, l),
        Emitter::Sphere { c, r } => build_sphere(quad, *c, *r),
    }
}

/// Sphere version of [`build`]: §3.1's planes (`paper_planes`), tangent to the sphere instead
/// of touching a corner (every plane has the whole ball, hence every disk the coverage uses, on its
/// non-positive side, so the same containment proof applies).
pub fn build_sphere(quad: &ShadowQuad, c: Vec3, r: f32) -> Wedge {
    let lc = c.as_dvec3();
    let r = r as f64;
    let (e0, e1) = (quad.e0.as_dvec3(), quad.e1.as_dvec3());
    let scale = (e0 - lc).length().max((e1 - lc).length()).max(r);
    let tol = 1e-9 * scale;
    let (d0, d1) = ((e0 - lc).length(), (e1 - lc).length());
    let (t0, t1) = if d0 > d1 { (lc + (e0 - lc) * (d1 / d0), e1) } else { (e0, lc + (e1 - lc) * (d0 / d1)) };
    let accept = |n: DVec3, o: DVec3| n.dot(e0 - o) >= -tol && n.dot(e1 - o) >= -tol;
    let mut planes = PlaneList::new();
    let mut missing = 2u8;
    for n in sphere_tangents(t0, t1 - t0, lc, r).into_iter().flatten().filter(|&n| accept(n, t0)) {
        planes.push(n, t0);
        missing -= 1;
    }
    for (o, other) in [(t0, t1), (t1, t0)] {
        let w = (other - o).cross(lc - o);
        let dir = (other - o).normalize_or_zero();
        let best =
            sphere_tangents(o, w, lc, r).into_iter().flatten().filter(|&n| accept(n, o)).max_by(|a, b| a.dot(dir).total_cmp(&b.dot(dir)));
        match best {
            Some(n) => planes.push(n, o),
            None => missing += 1,
        }
    }
    let mut out = [Vec4::ZERO; MAX_PLANES];
    for (i, (n, o)) in planes.as_slice().iter().enumerate() {
        let d = -n.dot(*o) + 4.0 * f32::EPSILON as f64 * (scale + o.length());
        out[i] = Vec4::new(n.x as f32, n.y as f32, n.z as f32, d as f32);
    }
    Wedge { quad: *quad, e0l: [0.0; 3], e1l: [0.0; 3], planes: out, n_planes: planes.n as u8, missing }
}

/// §3.1's planes of the edge `e0 → e1` for a rect light with `corners` (light centre `lc`), each
/// handed to `push` as (unit normal, point): the vertex farther from the light centre is moved
/// towards it to the distance of the other (the top edge `t0 → t1`); front and back planes
/// contain the top edge and touch the light at a corner; the right (left) plane contains `t0`
/// (`t1`) and the direction perpendicular to both the top edge and the direction to the light
/// centre, rotated about that axis until it touches the light. Only planes with the light on
/// their non-positive side and both original vertices on the non-negative one are handed on.
fn paper_planes(e0: DVec3, e1: DVec3, lc: DVec3, corners: &[DVec3; 4], tol: f64, mut push: impl FnMut(DVec3, DVec3)) {
    let accept = |n: DVec3, o: DVec3| n.dot(e0 - o) >= -tol && n.dot(e1 - o) >= -tol;
    let (d0, d1) = ((e0 - lc).length(), (e1 - lc).length());
    let (t0, t1) = if d0 > d1 { (lc + (e0 - lc) * (d1 / d0), e1) } else { (e0, lc + (e1 - lc) * (d0 / d1)) };
    let dir = t1 - t0;
    for c in corners {
        if let Some(n) = support(t0, dir.cross(*c - t0), corners, tol)
            && accept(n, t0)
        {
            push(n, t0);
        }
    }
    for (o, other) in [(t0, t1), (t1, t0)] {
        let w = (other - o).cross(lc - o);
        let mut best: Option<(f64, DVec3)> = None;
        for c in corners {
            if let Some(n) = support(o, w.cross(*c - o), corners, tol) {
                // Keep the one facing along the edge (towards the other end), if valid.
                let along = n.dot((other - o).normalize_or_zero());
                if accept(n, o) && best.is_none_or(|(a, _)| along > a) {
                    best = Some((along, n));
                }
            }
        }
        if let Some((_, n)) = best {
            push(n, o);
        }
    }
}

/// Builds the wedge of `quad`'s edge for the rectangular light `light`: the planes of the exact
/// penumbra volume (module docs), §3.1's construction as well where the edge's line passes
/// through the light.
pub fn build(quad: &ShadowQuad, light: &LightFrame) -> Wedge {
    let RectEdge { lc, e0, e1, corners, scale, tol } = RectEdge::new(quad, light);
    let mut planes = PlaneList::new();
    let accept = |n: DVec3, o: DVec3| n.dot(e0 - o) >= -tol && n.dot(e1 - o) >= -tol;
    let push_unique = |planes: &mut PlaneList, n: DVec3, o: DVec3| {
        if !planes.as_slice().iter().any(|(m, q)| m.dot(n) > 1.0 - 1e-12 && m.dot(o - *q).abs() <= tol) {
            planes.push(n, o);
        }
    };
    // Front and back: through the edge's line and a light corner, the whole light on one side.
    let d = e1 - e0;
    let mut fb = 0;
    for c in &corners {
        if let Some(n) = support(e0, d.cross(*c - e0), &corners, tol)
            && accept(n, e0)
        {
            let before = planes.n;
            push_unique(&mut planes, n, e0);
            fb += planes.n - before;
        }
    }
    let missing = 2u8.saturating_sub(fb as u8);
    // Sides: through an endpoint and a side of the light, the light on one side and the other
    // endpoint on the other (for each light side, one endpoint at most).
    for o in [e0, e1] {
        for i in 0..4 {
            let (a, b) = (corners[i], corners[(i + 1) % 4]);
            if let Some(n) = support(o, (a - o).cross(b - o), &corners, tol)
                && accept(n, o)
            {
                push_unique(&mut planes, n, o);
            }
        }
    }
    if let Some((n, o)) = near_plane(light, e0, e1) {
        planes.push(n, o);
    }
    // The edge's line passes through the light (no front or back plane): §3.1's planes too,
    // whose moved top edge may miss it (the first MAX_PLANES planes are kept: any subset of
    // valid planes is a valid bound).
    if missing > 0 {
        paper_planes(e0, e1, lc, &corners, tol, |n, o| push_unique(&mut planes, n, o));
    }
    finish(quad, light, &planes, scale, missing)
}

/// The wedge of `quad` for `light` from its planes (unit normal, point), written in f32.
fn finish(quad: &ShadowQuad, light: &LightFrame, planes: &PlaneList, scale: f64, missing: u8) -> Wedge {
    let mut out = [Vec4::ZERO; MAX_PLANES];
    for (i, (n, o)) in planes.as_slice().iter().enumerate() {
        // Written in f32 with a margin of a few ulps of the scene scale, outwards: the wedge may
        // only grow by rounding, never shrink.
        let d = -n.dot(*o) + 4.0 * f32::EPSILON as f64 * (scale + o.length());
        out[i] = Vec4::new(n.x as f32, n.y as f32, n.z as f32, d as f32);
    }
    let w =
        Wedge { quad: *quad, e0l: light.to_light(quad.e0), e1l: light.to_light(quad.e1), planes: out, n_planes: planes.n as u8, missing };
    debug_assert!(w.validate().is_ok(), "{:?}", w.validate());
    w
}

/// §3.1's wedge alone (`paper_planes` and the near plane; [`build`] adds its planes only where
/// the edge's line passes through the light): the looser bound the tests measure [`build`]
/// against.
pub fn build_paper(quad: &ShadowQuad, light: &LightFrame) -> Wedge {
    let RectEdge { lc, e0, e1, corners, scale, tol } = RectEdge::new(quad, light);
    let mut planes = PlaneList::new();
    paper_planes(e0, e1, lc, &corners, tol, |n, o| planes.push(n, o));
    if let Some((n, o)) = near_plane(light, e0, e1) {
        planes.push(n, o);
    }
    finish(quad, light, &planes, scale, 0)
}

/// A rect light's wedge inputs in f64: the light centre, the edge, the light's corners, the
/// scene scale and the plane tests' tolerance (1e-9 of it).
struct RectEdge {
    lc: DVec3,
    e0: DVec3,
    e1: DVec3,
    corners: [DVec3; 4],
    scale: f64,
    tol: f64,
}

impl RectEdge {
    fn new(quad: &ShadowQuad, light: &LightFrame) -> RectEdge {
        let lc = light.lc.as_dvec3();
        let (e0, e1) = (quad.e0.as_dvec3(), quad.e1.as_dvec3());
        let scale = (e0 - lc).length().max((e1 - lc).length()).max((light.hu.max(light.hv)) as f64);
        RectEdge { lc, e0, e1, corners: light.corners(), scale, tol: 1e-9 * scale }
    }
}

/// The near plane (unit normal, point): parallel to the light, through the edge vertex nearest
/// to it (no penumbra point lies between); none when that vertex is not in front of the light.
fn near_plane(light: &LightFrame, e0: DVec3, e1: DVec3) -> Option<(DVec3, DVec3)> {
    let (lc, nl) = (light.lc.as_dvec3(), light.n.as_dvec3());
    let h_min = nl.dot(e0 - lc).min(nl.dot(e1 - lc));
    (h_min > 0.0).then(|| (nl, lc + nl * h_min))
}

/// In-wedge and side tests of one packet: of the lanes in `ranges` (two half-open lane ranges,
/// one per tile row) with `valid[i]` (0 or 1),
/// `inside[i]` (0 or 1) marks those inside every plane, with the expression of
/// [`Wedge::contains`], and `s[i] = ±1` is the side of the point w.r.t. the quad
/// plane `n·(p − anchor)` (`anchor`: [`ShadowQuad::anchor`]) as [`ShadowQuad::side`] computes it (so every decision
/// equals the scalar one). Returns (lanes tested, lanes inside).
///
/// `planes` is the wedge's full plane array: unused slots are zero (`0 ≥ 0` keeps every finite
/// point), so every call does the same fixed work and the compiler vectorizes across lanes.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "x86_64+sse4.1", "aarch64+neon"))]
#[allow(clippy::too_many_arguments)]
pub fn classify_row(
    planes: &[Vec4; MAX_PLANES],
    n: glam::Vec3,
    anchor: glam::Vec3,
    x: &[f32; LANES],
    y: &[f32; LANES],
    z: &[f32; LANES],
    valid: &[u32; LANES],
    (a0, a1): (u32, u32),
    (b0, b1): (u32, u32),
    inside: &mut [u32; LANES],
    s: &mut [f32; LANES],
) -> (u32, u32) {
    let (mut tested, mut count) = (0, 0);
    for i in 0..LANES {
        let j = i as u32;
        let lane = valid[i] & ((a0 <= j && j < a1) || (b0 <= j && j < b1)) as u32;
        tested += lane;
        let mut ok = lane;
        for pl in planes {
            ok &= (pl.x * x[i] + pl.y * y[i] + pl.z * z[i] + pl.w >= 0.0) as u32;
        }
        inside[i] = ok;
        count += ok;
        let side = n.x * (x[i] - anchor.x) + n.y * (y[i] - anchor.y) + n.z * (z[i] - anchor.z);
        s[i] = if side >= 0.0 { 1.0 } else { -1.0 };
    }
    (tested, count)
}

/// [`classify_row`] for pass 2's ssv loop, the same decisions (`inside`, the count, and `s`
/// where some lane is inside; when none is, `s` is left undefined): only the wedge's own planes
/// (`planes`: [`Wedge::planes`]; the zero slots only keep finite points, so leaving them out
/// decides the same), one plane at a time over all lanes, stopping at the first plane that
/// leaves no lane inside (most row pairs a wedge's rectangle reaches have none: on the helmet
/// 53% of them), and the side test only for a row pair with a lane inside.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "x86_64+sse4.1", "aarch64+neon"))]
#[allow(clippy::too_many_arguments)]
pub fn classify_row_early(
    planes: &[Vec4],
    n: glam::Vec3,
    anchor: glam::Vec3,
    x: &[f32; LANES],
    y: &[f32; LANES],
    z: &[f32; LANES],
    valid: &[u32; LANES],
    (a0, a1): (u32, u32),
    (b0, b1): (u32, u32),
    inside: &mut [u32; LANES],
    s: &mut [f32; LANES],
) -> (u32, u32) {
    let mut tested = 0;
    for i in 0..LANES {
        let j = i as u32;
        let lane = valid[i] & ((a0 <= j && j < a1) || (b0 <= j && j < b1)) as u32;
        tested += lane;
        inside[i] = lane;
    }
    for pl in planes {
        let mut any = 0;
        for i in 0..LANES {
            inside[i] &= (pl.x * x[i] + pl.y * y[i] + pl.z * z[i] + pl.w >= 0.0) as u32;
            any |= inside[i];
        }
        if any == 0 {
            return (tested, 0);
        }
    }
    let mut count = 0;
    for i in 0..LANES {
        count += inside[i];
        let side = n.x * (x[i] - anchor.x) + n.y * (y[i] - anchor.y) + n.z * (z[i] - anchor.z);
        s[i] = if side >= 0.0 { 1.0 } else { -1.0 };
    }
    (tested, count)
}
