//! Exact clipping coverage (paper §3.2.2, Figure 8): takes a receiver point p and one silhouette
//! edge, both in the light's frame, produces the fraction of the rectangular light covered by the
//! edge's hard shadow quad projected from p — "the area of the light that lies beyond the clipped
//! edge inside the sector from the light centre through its endpoints", divided by the light's
//! area.
//!
//! Light frame: origin at the light centre, x along û, y along v̂, z along n = û × v̂ (the
//! emitting side); the light is `[-hu, hu] × [-hv, hv]` at z = 0.
//!
//! Derivation (checked by the tests). Projecting an edge point e from p onto z = 0 gives the
//! homogeneous 2D point `A = (h_p·e_xy − h_e·p_xy, h_p − h_e)`, which is affine in e, so the
//! part of the edge "between p and the light" (0 ≤ h_e ≤ h_p) is exactly the part with
//! `0 ≤ W ≤ h_p`: clipping needs no division and an endpoint level with p becomes a point at
//! infinity (W = 0) with no special case. With O = (0, 0, 1) the light centre,
//! `orient(O, A, B) = h_p · ((e0 − l_c) × (e1 − l_c)) · (p − l_c)` — the sign of the side of p
//! w.r.t. the plane of the hard shadow quad. The region is L ∩ {s·orient(O,A,x) ≥ 0} ∩
//! {s·orient(O,x,B) ≥ 0} ∩ {s·orient(A,B,x) ≤ 0} with `s` that side; taking `s` from the SAME
//! plane test as pass 1 (instead of the 2D orientation) keeps both passes consistent when p is
//! on the plane (then the two one-sided limits sum to one, so the V-buffer is continuous).
//!
//! Why this is the whole story: with edges oriented as the cap traverses them, the occluded area
//! seen from p is `Σ_i −s_i·|tri(O, A_i, B_i) ∩ L|`, and `tri = sector − beyond`; the sectors
//! sum to the winding number of the projected silhouette about O, i.e. the hard shadow H(p) of
//! pass 1. Hence `V = 1 − H − Σ_i m_i·s_i·cov_i`: pass 1 writes `1 − H`, pass 2 adds
//! `−m·s·cov` per wedge. When the projected edge misses L, cov = 0 (L is convex and contains O),
//! so only points in the edge's penumbra volume need evaluating: that is what wedges bound.
//!
//! Range: every quantity of the kernels is a homogeneous polynomial of its inputs (degree up to
//! 5 in the coordinates: `cross(A, B)` is degree 4, evaluated at a rect corner), so f32 would
//! overflow for light-frame coordinates above ~1e7 (a huge light, or a far edge endpoint).
//! The coverage is scale invariant: inputs larger than [`RESCALE_ABOVE`] are first multiplied by
//! a power of two that brings the largest to [0.5, 1) ([`rescale`]). A power of two scales every
//! intermediate exactly, so the result is the bits the unscaled computation would give with an
//! unbounded exponent — and inputs below the threshold are not touched at all.

pub mod light;
pub mod packet;
pub mod texture;

pub use light::{Emitter, FAR_LIGHT_SIZES, LightFrame};

/// The scalar operations the coverage kernel needs, for `f32` (the renderer) and `f64`
/// (the accuracy oracle).
pub trait Real:
    Copy
    + PartialOrd
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
{
    const ZERO: Self;
    const ONE: Self;
    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
    fn sqrt(self) -> Self;
    fn atan2(self, x: Self) -> Self;
}
impl Real for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    fn from_f64(v: f64) -> f32 {
        v as f32
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn sqrt(self) -> f32 {
        f32::sqrt(self)
    }
    fn atan2(self, x: f32) -> f32 {
        f32::atan2(self, x)
    }
}
impl Real for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    fn from_f64(v: f64) -> f64 {
        v
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    fn atan2(self, x: f64) -> f64 {
        f64::atan2(self, x)
    }
}

/// Inputs up to this magnitude go to the kernels as they are (2^20: degree-5 terms stay below
/// 2^100, far from f32's 2^128); above, [`rescale`] scales them.
pub const RESCALE_ABOVE: f64 = 1048576.0;

/// The power of two that brings `m` (the largest input magnitude) into [0.5, 1), when `m` is
/// above [`RESCALE_ABOVE`] and finite; `None` otherwise (nothing to do).
#[inline]
pub fn rescale<T: Real>(m: T) -> Option<T> {
    let m = m.to_f64();
    if !(m > RESCALE_ABOVE && m.is_finite()) {
        return None;
    }
    // m = f · 2^e with f in [0.5, 1): multiply by 2^-e (exact in f32 for e ≤ 126).
    let e = m.log2().floor() as i32 + 1;
    Some(T::from_f64(2f64.powi(-e)))
}

/// The largest magnitude among `v`.
#[inline]
fn max_abs<T: Real>(v: &[T]) -> T {
    let mut m = T::ZERO;
    for &x in v {
        let a = if x < T::ZERO { -x } else { x };
        if a > m {
            m = a;
        }
    }
    m
}

/// `v` times `k`, componentwise.
#[inline]
fn scaled<T: Real>(v: [T; 3], k: T) -> [T; 3] {
    [v[0] * k, v[1] * k, v[2] * k]
}

/// Homogeneous 2D point or line.
type H<T> = [T; 3];

#[inline]
fn cross<T: Real>(a: H<T>, b: H<T>) -> H<T> {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[inline]
fn lerp<T: Real>(a: H<T>, b: H<T>, t: T) -> H<T> {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

/// Clips the segment `[a, b]` to `f ≥ 0` where `f` is affine along it (`fa`, `fb`); `false`
/// when nothing is left.
#[inline]
fn clip_segment<T: Real>(a: &mut H<T>, b: &mut H<T>, fa: T, fb: T) -> bool {
    let z = T::ZERO;
    if fa < z && fb < z {
        return false;
    }
    if fa < z {
        *a = lerp(*a, *b, fa / (fa - fb));
    } else if fb < z {
        *b = lerp(*b, *a, fb / (fb - fa));
    }
    true
}

/// Convex polygon in 2D with at most 8 vertices (a rectangle clipped by 3 lines has ≤ 7).
#[derive(Clone, Copy)]
struct Poly<T> {
    v: [[T; 2]; 8],
    n: usize,
}

impl<T: Real> Poly<T> {
    /// Keeps the part with `l·(x, y, 1) ≥ 0`.
    #[inline(always)]
    fn clip(&self, l: H<T>) -> Poly<T> {
        let mut out = Poly { v: [[T::ZERO; 2]; 8], n: 0 };
        if self.n == 0 {
            return out;
        }
        let f = |p: [T; 2]| l[0] * p[0] + l[1] * p[1] + l[2];
        // Common cases first: the line misses the polygon (all in: unchanged; all out: empty).
        let (mut all_in, mut all_out) = (true, true);
        for v in &self.v[..self.n] {
            let inside = f(*v) >= T::ZERO;
            all_in &= inside;
            all_out &= !inside;
        }
        if all_in {
            return *self;
        }
        if all_out {
            return out;
        }
        let mut prev = self.v[self.n - 1];
        let mut fp = f(prev);
        for i in 0..self.n {
            let cur = self.v[i];
            let fc = f(cur);
            let (pin, cin) = (fp >= T::ZERO, fc >= T::ZERO);
            if pin != cin && out.n < 8 {
                let t = fp / (fp - fc);
                out.v[out.n] = [prev[0] + (cur[0] - prev[0]) * t, prev[1] + (cur[1] - prev[1]) * t];
                out.n += 1;
            }
            if cin && out.n < 8 {
                out.v[out.n] = cur;
                out.n += 1;
            }
            prev = cur;
            fp = fc;
        }
        out
    }
    #[inline]
    fn area(&self) -> T {
        let mut a = T::ZERO;
        for i in 0..self.n {
            let p = self.v[i];
            let q = self.v[(i + 1) % self.n];
            a = a + (p[0] * q[1] - q[0] * p[1]);
        }
        let half = T::from_f64(0.5);
        if a < T::ZERO { -a * half } else { a * half }
    }
}

/// Coverage of the rectangular light `[-hu, hu] × [-hv, hv]` by the hard shadow quad of the edge
/// `e0 → e1` seen from `p` (all in the light frame), given `s = ±1`, the side of p w.r.t. the quad's
/// plane (see the module doc). Returns a value in [0, 1].
#[inline(always)]
pub fn rect_edge_coverage<T: Real>(hu: T, hv: T, p: [T; 3], e0: [T; 3], e1: [T; 3], s: T) -> T {
    let m = max_abs(&[hu, hv, p[0], p[1], p[2], e0[0], e0[1], e0[2], e1[0], e1[1], e1[2]]);
    match rescale(m) {
        Some(k) => rect_edge_coverage_unscaled(hu * k, hv * k, scaled(p, k), scaled(e0, k), scaled(e1, k), s),
        None => rect_edge_coverage_unscaled(hu, hv, p, e0, e1, s),
    }
}

#[inline(always)]
fn rect_edge_coverage_unscaled<T: Real>(hu: T, hv: T, p: [T; 3], e0: [T; 3], e1: [T; 3], s: T) -> T {
    let z = T::ZERO;
    let Some((a, b)) = projected_edge(p, e0, e1) else { return z };
    // Exact early reject: the projected edge lies beyond one side of the light's slab (W ≥ 0,
    // so each test is the inequality multiplied by W), hence misses L: coverage 0. About 45% of
    // the points inside a wedge are such points on typical scenes.
    let beyond = |c: usize, h: T| (a[c] > h * a[2] && b[c] > h * b[2]) || (-a[c] > h * a[2] && -b[c] > h * b[2]);
    if beyond(0, hu) || beyond(1, hv) {
        return z;
    }
    let [l1, l2, l3] = lines_of(a, b, s);
    let rect = Poly { v: [[-hu, -hv], [hu, -hv], [hu, hv], [-hu, hv], [z; 2], [z; 2], [z; 2], [z; 2]], n: 4 };
    let r = rect.clip(l3);
    if r.n == 0 {
        return z;
    }
    let r = r.clip(l1).clip(l2);
    let c = r.area() / (T::from_f64(4.0) * hu * hv);
    if c > T::ONE { T::ONE } else { c }
}

/// Coverage of a spherical light of radius `r` by the edge's hard shadow quad seen from `p`,
/// in a light frame centred on the sphere whose z axis points at p (paper §5.3: "it is trivial
/// to modify visibility pass 2 to handle a spherical light"). The light seen from p is the disk
/// of radius r through the centre, perpendicular to the direction to p (the same disk the
/// reference samples); the coverage is |disk ∩ region| / (π r²), computed analytically as the
/// sum over the clipped region's edges of the signed area of disk ∩ triangle(centre, edge).
#[inline]
pub fn disk_edge_coverage<T: Real>(r: T, p: [T; 3], e0: [T; 3], e1: [T; 3], s: T) -> T {
    let m = max_abs(&[r, p[0], p[1], p[2], e0[0], e0[1], e0[2], e1[0], e1[1], e1[2]]);
    match rescale(m) {
        Some(k) => disk_edge_coverage_unscaled(r * k, scaled(p, k), scaled(e0, k), scaled(e1, k), s),
        None => disk_edge_coverage_unscaled(r, p, e0, e1, s),
    }
}

#[inline]
fn disk_edge_coverage_unscaled<T: Real>(r: T, p: [T; 3], e0: [T; 3], e1: [T; 3], s: T) -> T {
    let z = T::ZERO;
    let Some([l1, l2, l3]) = region_lines(p, e0, e1, s) else { return z };
    let sq = Poly { v: [[-r, -r], [r, -r], [r, r], [-r, r], [z; 2], [z; 2], [z; 2], [z; 2]], n: 4 };
    let poly = sq.clip(l3);
    if poly.n == 0 {
        return z;
    }
    let poly = poly.clip(l1).clip(l2);
    let mut a = z;
    for i in 0..poly.n {
        a = a + disk_triangle_area(poly.v[i], poly.v[(i + 1) % poly.n], r);
    }
    let a = if a < z { -a } else { a };
    let c = a / (T::from_f64(std::f64::consts::PI) * r * r);
    if c > T::ONE { T::ONE } else { c }
}

/// Signed area of (disk of radius r at the origin) ∩ triangle(origin, a, b).
#[inline]
fn disk_triangle_area<T: Real>(a: [T; 2], b: [T; 2], r: T) -> T {
    let half = T::from_f64(0.5);
    let cross = |u: [T; 2], v: [T; 2]| u[0] * v[1] - u[1] * v[0];
    let dot = |u: [T; 2], v: [T; 2]| u[0] * v[0] + u[1] * v[1];
    let sector = |u: [T; 2], v: [T; 2]| half * r * r * cross(u, v).atan2(dot(u, v));
    let d = [b[0] - a[0], b[1] - a[1]];
    let dd = dot(d, d);
    if !(dd > T::ZERO) {
        return T::ZERO;
    }
    let ad = dot(a, d);
    let disc = ad * ad - dd * (dot(a, a) - r * r);
    if !(disc > T::ZERO) {
        return sector(a, b);
    }
    let sq = disc.sqrt();
    let t1 = (-ad - sq) / dd;
    let t2 = (-ad + sq) / dd;
    let s1 = if t1 > T::ZERO { t1 } else { T::ZERO };
    let s2 = if t2 < T::ONE { t2 } else { T::ONE };
    if !(s1 < s2) {
        return sector(a, b);
    }
    let p1 = [a[0] + d[0] * s1, a[1] + d[1] * s1];
    let p2 = [a[0] + d[0] * s2, a[1] + d[1] * s2];
    sector(a, p1) + half * cross(p1, p2) + sector(p2, b)
}

/// The part of the edge between p and the light (0 ≤ h_e ≤ h_p), projected from p onto the
/// light plane as homogeneous 2D points `A → B` (W ≥ 0; W = 0 for an endpoint level with p), or
/// `None` when p is behind the emitting plane or no part of the edge is between.
#[inline(always)]
#[allow(clippy::neg_cmp_op_on_partial_ord)] // `!(hp > 0)` also rejects NaN
pub(crate) fn projected_edge<T: Real>(p: [T; 3], e0: [T; 3], e1: [T; 3]) -> Option<(H<T>, H<T>)> {
    let z = T::ZERO;
    let hp = p[2];
    if !(hp > z) {
        return None; // behind the emitting plane: nothing to cover
    }
    let proj = |e: [T; 3]| -> H<T> { [hp * e[0] - e[2] * p[0], hp * e[1] - e[2] * p[1], hp - e[2]] };
    let mut a = proj(e0);
    let mut b = proj(e1);
    // 0 ≤ h_e  ⇔  W ≤ h_p ;  h_e ≤ h_p  ⇔  W ≥ 0.
    let (ga, gb) = (hp - a[2], hp - b[2]);
    if !clip_segment(&mut a, &mut b, ga, gb) {
        return None;
    }
    let (wa, wb) = (a[2], b[2]);
    if !clip_segment(&mut a, &mut b, wa, wb) {
        return None;
    }
    if a[2] < z {
        a[2] = z;
    }
    if b[2] < z {
        b[2] = z;
    }
    Some((a, b))
}

/// The three half-planes (as homogeneous lines, keep l·x ≥ 0) bounding the covered region in the
/// light plane, or `None` when nothing of the edge lies between p and the light.
#[inline(always)]
fn region_lines<T: Real>(p: [T; 3], e0: [T; 3], e1: [T; 3], s: T) -> Option<[H<T>; 3]> {
    let (a, b) = projected_edge(p, e0, e1)?;
    Some(lines_of(a, b, s))
}

/// The region's three half-planes from the projected endpoints (see [`region_lines`]).
#[inline(always)]
fn lines_of<T: Real>(a: H<T>, b: H<T>, s: T) -> [H<T>; 3] {
    let z = T::ZERO;
    // Half-planes (l·x ≥ 0): sector side of O→A, sector side of O→B, beyond the edge line.
    let l1 = [-a[1] * s, a[0] * s, z];
    let l2 = [b[1] * s, -b[0] * s, z];
    let ab = cross(a, b);
    let l3 = [-ab[0] * s, -ab[1] * s, -ab[2] * s];
    [l1, l2, l3]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force oracle: fraction of light sample points whose segment to p crosses the
    /// semi-infinite quad {l_c + λ(e − l_c): e on the edge, λ ≥ 1}.
    fn brute(hu: f64, hv: f64, p: [f64; 3], e0: [f64; 3], e1: [f64; 3], n: usize) -> f64 {
        use glam::DVec3;
        let (p, e0, e1) = (DVec3::from(p), DVec3::from(e0), DVec3::from(e1));
        let nq = e0.cross(e1);
        let mut hit = 0usize;
        for i in 0..n {
            for j in 0..n {
                let l = DVec3::new(-hu + 2.0 * hu * (i as f64 + 0.5) / n as f64, -hv + 2.0 * hv * (j as f64 + 0.5) / n as f64, 0.0);
                // Segment l→p meets the quad plane (through the origin) at x.
                let (fl, fp) = (nq.dot(l), nq.dot(p));
                if (fl > 0.0) == (fp > 0.0) {
                    continue;
                }
                let x = l + (p - l) * (fl / (fl - fp));
                // x = λ(αe0 + βe1)... solve x in basis e0, e1 within the plane.
                let m = glam::DMat3::from_cols(e0, e1, nq);
                let c = m.inverse() * x;
                if c.x >= 0.0 && c.y >= 0.0 && c.x + c.y >= 1.0 {
                    hit += 1;
                }
            }
        }
        hit as f64 / (n * n) as f64
    }

    /// Brute force for the disk: midpoint samples of the disk's bounding square, kept if inside.
    fn brute_disk(r: f64, p: [f64; 3], e0: [f64; 3], e1: [f64; 3], n: usize) -> f64 {
        use glam::DVec3;
        let (p, e0, e1) = (DVec3::from(p), DVec3::from(e0), DVec3::from(e1));
        let nq = e0.cross(e1);
        let m = glam::DMat3::from_cols(e0, e1, nq).inverse();
        let (mut hit, mut tot) = (0usize, 0usize);
        for i in 0..n {
            for j in 0..n {
                let l = DVec3::new(-r + 2.0 * r * (i as f64 + 0.5) / n as f64, -r + 2.0 * r * (j as f64 + 0.5) / n as f64, 0.0);
                if l.x * l.x + l.y * l.y > r * r {
                    continue;
                }
                tot += 1;
                let (fl, fp) = (nq.dot(l), nq.dot(p));
                if (fl > 0.0) == (fp > 0.0) {
                    continue;
                }
                let c = m * (l + (p - l) * (fl / (fl - fp)));
                if c.x >= 0.0 && c.y >= 0.0 && c.x + c.y >= 1.0 {
                    hit += 1;
                }
            }
        }
        hit as f64 / tot as f64
    }

    #[test]
    fn disk_coverage_matches_brute_force_sampling() {
        let mut seed = 0x2545f4914f6cdd1du64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut worst = 0.0f64;
        let mut nonzero = 0;
        for _ in 0..200 {
            let r = 0.2 + rnd();
            let p = [4.0 * rnd() - 2.0, 4.0 * rnd() - 2.0, 2.0 + 2.0 * rnd()];
            let e0 = [3.0 * rnd() - 1.5, 3.0 * rnd() - 1.5, 0.2 + 2.5 * rnd()];
            let e1 = [3.0 * rnd() - 1.5, 3.0 * rnd() - 1.5, 0.2 + 2.5 * rnd()];
            let s = if glam::DVec3::from(e0).cross(e1.into()).dot(p.into()) >= 0.0 { 1.0 } else { -1.0 };
            let exact = disk_edge_coverage(r, p, e0, e1, s);
            if exact > 1e-3 && exact < 0.999 {
                nonzero += 1;
            }
            worst = worst.max((exact - brute_disk(r, p, e0, e1, 300)).abs());
        }
        // Midpoint quadrature of a disk on a 300² grid: the disk's own staircase boundary errs by
        // ~1/n·(perimeter/area) ≈ 2e-3 in the normalization; wrong geometry errs by ≥ 0.05.
        assert!(nonzero > 40, "{nonzero}");
        assert!(worst < 5e-3, "worst {worst}");
    }

    #[test]
    fn coverage_matches_brute_force_sampling() {
        let mut seed = 0x9e3779b97f4a7c15u64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 200;
        let mut worst = 0.0f64;
        for _ in 0..200 {
            let (hu, hv) = (0.2 + rnd(), 0.2 + rnd());
            let p = [4.0 * rnd() - 2.0, 4.0 * rnd() - 2.0, 2.0 + 2.0 * rnd()];
            let e0 = [3.0 * rnd() - 1.5, 3.0 * rnd() - 1.5, 0.2 + 2.5 * rnd()];
            let e1 = [3.0 * rnd() - 1.5, 3.0 * rnd() - 1.5, 0.2 + 2.5 * rnd()];
            let nq = glam::DVec3::from(e0).cross(e1.into());
            let s = if nq.dot(p.into()) >= 0.0 { 1.0 } else { -1.0 };
            let exact = rect_edge_coverage(hu, hv, p, e0, e1, s);
            let b = brute(hu, hv, p, e0, e1, n);
            worst = worst.max((exact - b).abs());
        }
        // The oracle is midpoint quadrature on an n×n grid of a polygon with straight sides: its
        // error is a boundary-cell effect far below the 1/n cell fraction (measured 1.3e-4 at
        // n = 200). A wrong sign, a wrong sector side or a missed clip errs by ≥ 0.05 on many
        // of the 200 cases, so 1e-3 separates "exact" from "wrong" with a wide margin.
        assert!(worst < 1e-3, "worst {worst}");
    }

    #[test]
    fn huge_lights_give_the_bits_of_the_scene_at_unit_scale() {
        // The same configurations scaled by 2^30 (a light 1e9 across, coordinates ~1e9: the
        // unscaled f32 kernels overflow to NaN there) and by 2^-30: the rect kernel and the
        // texture clip give the same bits as at unit scale (power-of-two scaling is exact), the
        // disk kernel the same value within 1e-6 (its atan2 sees the same ratios).
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut covered = 0;
        for case in 0..2000 {
            let (hu, hv) = (0.2 + rnd(), 0.2 + rnd());
            let p = [4.0 * rnd() - 2.0, 4.0 * rnd() - 2.0, 2.0 + 2.0 * rnd()];
            let e0 = [3.0 * rnd() - 1.5, 3.0 * rnd() - 1.5, 0.2 + 2.5 * rnd()];
            let e1 = [3.0 * rnd() - 1.5, 3.0 * rnd() - 1.5, 0.2 + 2.5 * rnd()];
            let s = if rnd() < 0.5 { 1.0 } else { -1.0 };
            let c = rect_edge_coverage(hu, hv, p, e0, e1, s);
            let d = disk_edge_coverage(hu, p, e0, e1, s);
            let t = texture::clip_projected_edge(hu, hv, p, e0, e1);
            covered += (c > 0.0) as usize;
            for k in [2f32.powi(30), 2f32.powi(-30)] {
                let sc = |v: [f32; 3]| v.map(|x| x * k);
                let ck = rect_edge_coverage(hu * k, hv * k, sc(p), sc(e0), sc(e1), s);
                assert_eq!(ck.to_bits(), c.to_bits(), "case {case}, scale {k}: {ck} vs {c}");
                let dk = disk_edge_coverage(hu * k, sc(p), sc(e0), sc(e1), s);
                assert!((dk - d).abs() <= 1e-6, "case {case}, scale {k}: disk {dk} vs {d}");
                let tk = texture::clip_projected_edge(hu * k, hv * k, sc(p), sc(e0), sc(e1));
                assert_eq!(tk.map(|(a, b)| [a, b].map(|q| q.map(|x| x / k))), t.map(|(a, b)| [a, b]), "case {case}, scale {k}");
            }
        }
        assert!(covered > 300, "{covered}");
        // At the scale of the largest coordinate the scene format accepts (1e15, not a power of
        // two): the f32 result stays within 1e-5 of f64 on a partly covered configuration
        // (f32 rounding of the inputs: ~1e-7 relative).
        let k = 3.3e14f32;
        let (hu, hv, p, e0, e1) = (0.5f32, 0.7f32, [0.3f32, -0.2, 2.0], [0.1f32, 0.1, 1.0], [-0.8f32, 0.6, 1.2]);
        let sc = |v: [f32; 3]| v.map(|x| x * k);
        let c = rect_edge_coverage(hu * k, hv * k, sc(p), sc(e0), sc(e1), 1.0);
        let d64 = |v: [f32; 3]| sc(v).map(f64::from);
        let c64 = rect_edge_coverage((hu * k) as f64, (hv * k) as f64, d64(p), d64(e0), d64(e1), 1.0);
        assert!(c.is_finite() && (c as f64 - c64).abs() < 1e-5 && c64 > 0.01, "{c} vs {c64}");
    }
}
