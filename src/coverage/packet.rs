//! Packet (SIMD) exact clipping coverage (paper §3.2.2, as [`super::rect_edge_coverage`]): takes
//! one silhouette edge and [`LANES`] receiver points in the rect light's frame (two rows of a
//! 16-pixel tile), produces their coverages at once, branch-free, so the compiler vectorizes the
//! lane loop (AVX-512: two registers per quantity; AVX2: four; SSE2 / NEON: eight), selected at
//! run time by `multiversion`. Two rows, not one: the kernel is a long chain of dependent
//! divisions, and two independent registers per quantity keep the divider busy (measured on the
//! bunny, AVX-512: pass 2 −14% against one row per call, best of 6 interleaved runs).
//!
//! The scalar kernel clips the light rectangle by three lines (Sutherland–Hodgman: a vertex
//! count that differs per lane, so it does not vectorize). Here the area of
//! `R = L ∩ H1 ∩ H2 ∩ H3` comes from Green's theorem, `|R| = ½ ∮_∂R (x dy − y dx)`, summed over
//! the boundary lines of the seven half-planes: the part of each line on ∂R is that line clipped
//! by the six others — an interval `[lo, hi]` from min/max of ratios, no branches. On a line
//! `a·x + b·y + c = 0` (unit normal, traversed counter-clockwise along `(b, −a)`) the integrand is
//! the constant `c`, so a piece of length ℓ contributes `½·c·ℓ`. Hence
//!
//! * the sector lines H1, H2 pass through the light centre (c = 0): they contribute nothing, they
//!   only clip the others;
//! * a side of L at distance h from the centre contributes `½·h·ℓ`;
//! * the edge line H3 contributes `½·c₃·ℓ₃` (c₃ ≤ 0: the covered region lies beyond the edge).
//!
//! Everything is IEEE `+ − × ÷ √ min max` with no fused operations, so every target computes the
//! same bits (tested: dispatched vs portable build bit for bit, and against the scalar and f64
//! kernels, see `tests/packets.rs`).

use multiversion::multiversion;

/// Receiver points per packet: two rows of a 16-pixel tile.
pub const LANES: usize = 2 * crate::raster::tiles::TILE;

/// The edge of one wedge, prepared for the packet kernel: the part with h ≥ 0 (on the emitting
/// side of the light plane: the only part that can lie between a receiver and the light), in the
/// light frame. `None` from [`PacketEdge::new`] when no part is on that side.
#[derive(Clone, Copy, Debug)]
pub struct PacketEdge {
    pub e0: [f32; 3],
    pub e1: [f32; 3],
}

impl PacketEdge {
    pub fn new(e0: [f32; 3], e1: [f32; 3]) -> Option<PacketEdge> {
        // The scalar kernel clips the projected points to `h_e ≥ 0` per pixel; projection is
        // affine in the edge point, so clipping the edge once is the same set.
        let (g0, g1) = (e0[2], e1[2]);
        let lerp = |a: [f32; 3], b: [f32; 3], t: f32| [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t];
        if !(g0 >= 0.0) && !(g1 >= 0.0) {
            return None;
        }
        if !(g0 >= 0.0) {
            let mut a = lerp(e0, e1, g0 / (g0 - g1));
            a[2] = 0.0;
            return Some(PacketEdge { e0: a, e1 });
        }
        if !(g1 >= 0.0) {
            let mut b = lerp(e1, e0, g1 / (g1 - g0));
            b[2] = 0.0;
            return Some(PacketEdge { e0, e1: b });
        }
        Some(PacketEdge { e0, e1 })
    }
}

/// Clips the interval `[lo, hi]` of a line parameter t by the constraint that is zero at
/// `t = r` and increasing in t iff `dir > 0` (dir is the reciprocal of the constraint's slope
/// g1, so a zero slope gives dir = ±∞ with g1's sign, r = ±∞ or NaN): keeps t ≥ r or t ≤ r. For
/// g1 = ±0 this still decides right: an unsatisfiable constant gives r = +∞ (lo) or −∞ (hi),
/// a satisfied one r = ∓∞ or NaN, which `max`/`min` ignore.
#[inline(always)]
fn clip_root(lo: f32, hi: f32, r: f32, dir: f32) -> (f32, f32) {
    // Plain comparisons, not `f32::max`: a NaN root is ignored either way, and this is one
    // max/min instruction instead of three.
    if dir > 0.0 { (if r > lo { r } else { lo }, hi) } else { (lo, if r < hi { r } else { hi }) }
}

/// Length of the side `t ∈ [-h, h]` of L kept by the three region lines, line k being zero at
/// `t = r[k]` with direction `dir[k]` ([`clip_root`]).
#[inline(always)]
fn side_length(h: f32, r: [f32; 3], dir: [f32; 3]) -> f32 {
    let (mut lo, mut hi) = (-h, h);
    for k in 0..3 {
        (lo, hi) = clip_root(lo, hi, r[k], dir[k]);
    }
    let len = hi - lo;
    if len > 0.0 { len } else { 0.0 }
}

/// Stage 1 of a lane: the projected edge `A → B` clipped to `0 ≤ W` (homogeneous, light plane)
/// and whether the lane has coverage 0 for sure (nothing between p and the light, or the exact
/// reject of the scalar kernel: the projected edge lies beyond one side of the light's slab).
#[inline(always)]
fn project(hu: f32, hv: f32, e: &PacketEdge, px: f32, py: f32, hp: f32) -> ([f32; 3], [f32; 3], bool) {
    let [e0, e1] = [e.e0, e.e1];
    let mut a = [hp * e0[0] - e0[2] * px, hp * e0[1] - e0[2] * py, hp - e0[2]];
    let mut b = [hp * e1[0] - e1[2] * px, hp * e1[1] - e1[2] * py, hp - e1[2]];
    let (wa, wb) = (a[2], b[2]);
    let nothing = (wa < 0.0 && wb < 0.0) || !(hp > 0.0);
    let iw = 1.0 / (wa - wb);
    let (ta, tb) = (wa * iw, -wb * iw);
    let (a0, b0) = (a, b);
    for k in 0..3 {
        a[k] = if wa < 0.0 { a0[k] + (b0[k] - a0[k]) * ta } else { a0[k] };
        b[k] = if wa >= 0.0 && wb < 0.0 { b0[k] + (a0[k] - b0[k]) * tb } else { b0[k] };
    }
    a[2] = a[2].max(0.0);
    b[2] = b[2].max(0.0);
    let beyond = |c: usize, h: f32| (a[c] > h * a[2] && b[c] > h * b[2]) || (-a[c] > h * a[2] && -b[c] > h * b[2]);
    (a, b, nothing || beyond(0, hu) || beyond(1, hv))
}

/// Stage 2 of a lane: `|L ∩ H1 ∩ H2 ∩ H3| / |L|` for the projected edge `A → B` and side `s`
/// (`inv_area` = 1 / (4·hu·hv)).
#[inline(always)]
fn area(hu: f32, hv: f32, inv_area: f32, a: [f32; 3], b: [f32; 3], s: f32) -> f32 {
    // Region lines, keep l·(x, y, 1) ≥ 0: the sector sides O→A, O→B (through the centre: no
    // constant term) and beyond the edge line.
    let l1 = [-a[1] * s, a[0] * s];
    let l2 = [b[1] * s, -b[0] * s];
    let l3 = [-(a[1] * b[2] - a[2] * b[1]) * s, -(a[2] * b[0] - a[0] * b[2]) * s, -(a[0] * b[1] - a[1] * b[0]) * s];
    // Scale the edge line (any positive factor keeps its half-plane) so that |(a, b)|² is in
    // [1/2, 1]: its products stay far from f32 overflow whatever the scene scale. A line at
    // infinity (a = b = 0) keeps its scale: it has no boundary in the plane and only clips.
    let m = l3[0].abs() + l3[1].abs();
    let k = if m > 0.0 { 1.0 / m } else { 1.0 };
    let (la, lb, lc) = (l3[0] * k, l3[1] * k, l3[2] * k);
    let (i1x, i1y, i2x, i2y, i3x, i3y) = (1.0 / l1[0], 1.0 / l1[1], 1.0 / l2[0], 1.0 / l2[1], 1.0 / la, 1.0 / lb);
    // Sides of L, each parametrized by its free coordinate t ∈ [-h, h]; line k is zero at t = r:
    // y = −hv: r = (l_y·hv − l_c)/l_x, y = +hv: r = −(l_y·hv + l_c)/l_x (t = x), and likewise
    // x = ∓hu with the roles of x and y exchanged.
    let (u1, u2) = (l1[1] * i1x * hv, l2[1] * i2x * hv);
    let (w1, w2) = (l1[0] * i1y * hu, l2[0] * i2y * hu);
    let dx = [i1x, i2x, i3x];
    let dy = [i1y, i2y, i3y];
    let bottom = side_length(hu, [u1, u2, (lb * hv - lc) * i3x], dx);
    let top = side_length(hu, [-u1, -u2, -(lb * hv + lc) * i3x], dx);
    let left = side_length(hv, [w1, w2, (la * hu - lc) * i3y], dy);
    let right = side_length(hv, [-w1, -w2, -(la * hu + lc) * i3y], dy);
    // The edge line, P(t) = q + t·d with q = −c·(a, b)/|(a, b)|², d = (b, −a) (counter-clockwise
    // for the kept side): ½·(P(t0) × P(t1)) = ½·c·(t1 − t0). Its x = q_x + t·b, y = q_y − t·a.
    let n2 = la * la + lb * lb;
    let inv_n2 = 1.0 / n2;
    let (qx, qy) = (-lc * la * inv_n2, -lc * lb * inv_n2);
    let (mut lo, mut hi) = (f32::NEG_INFINITY, f32::INFINITY);
    (lo, hi) = clip_root(lo, hi, -(qx + hu) * i3y, i3y); // x ≥ −hu
    (lo, hi) = clip_root(lo, hi, (hu - qx) * i3y, -i3y); // x ≤ hu
    (lo, hi) = clip_root(lo, hi, (qy + hv) * i3x, -i3x); // y ≥ −hv
    (lo, hi) = clip_root(lo, hi, (qy - hv) * i3x, i3x); // y ≤ hv
    for l in [l1, l2] {
        let ig = 1.0 / (l[0] * lb - l[1] * la);
        (lo, hi) = clip_root(lo, hi, -(l[0] * qx + l[1] * qy) * ig, ig);
    }
    let edge_len = hi - lo;
    let edge_term = if n2 > 0.0 && edge_len > 0.0 && edge_len < f32::INFINITY { lc * edge_len } else { 0.0 };
    let area = 0.5 * (hv * (bottom + top) + hu * (left + right) + edge_term);
    (area * inv_area).clamp(0.0, 1.0)
}

/// The packet kernel over [`LANES`] points (`px, py, hp`: light frame; `s`: plane sides ±1) for
/// the lanes with `live[i] != 0` (the others give 0), [`GROUP`] lanes at a time. Two stages: a
/// group with a live lane projects the edge and takes the exact reject, and only if some live
/// lane of the group survives does it measure the area (inside §3.1's wedges about 45% of the
/// in-wedge points were rejected, in runs of whole rows; inside the exact wedges of
/// [`crate::pass2::wedge::build`] almost none are, but the reject stays: it is part of the
/// coverage's definition, bit for bit).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn row_body(
    hu: f32,
    hv: f32,
    e: &PacketEdge,
    px: &[f32; LANES],
    py: &[f32; LANES],
    hp: &[f32; LANES],
    s: &[f32; LANES],
    live: &[u32; LANES],
) -> [f32; LANES] {
    let mut out = [0.0f32; LANES];
    let inv_area = 1.0 / (4.0 * hu * hv);
    for g in (0..LANES).step_by(GROUP) {
        if live[g..g + GROUP].iter().fold(0, |a, &k| a | k) == 0 {
            continue;
        }
        let mut ab = [[0.0f32; GROUP]; 6];
        let mut keep = [0u32; GROUP];
        for j in 0..GROUP {
            let i = g + j;
            let (a, b, rejected) = project(hu, hv, e, px[i], py[i], hp[i]);
            for k in 0..3 {
                ab[k][j] = a[k];
                ab[3 + k][j] = b[k];
            }
            keep[j] = live[i] & (!rejected) as u32;
        }
        if keep.iter().fold(0, |a, &k| a | k) == 0 {
            continue;
        }
        for j in 0..GROUP {
            let i = g + j;
            let c = area(hu, hv, inv_area, [ab[0][j], ab[1][j], ab[2][j]], [ab[3][j], ab[4][j], ab[5][j]], s[i]);
            out[i] = if keep[j] != 0 && c > 0.0 { c } else { 0.0 };
        }
    }
    out
}

/// Lanes per group of `row_body`'s stages: one AVX2 register of f32. A group with no live
/// lane skips the projection, one with no kept lane the area (each lane's bits are its own, so
/// the output is the same; in-wedge lanes come in runs), and a group's projected edges stay in
/// its own small arrays (no zeroed row-wide buffer). On the 2-core EPYC, AVX2, sequential
/// frame CPU time, min of interleaved frames: groups for both stages, bunny 84.7 → 81.7 ms,
/// helmet 984 → 929 ms; both stages fused per group, helmet 1010 → 925 and 1322 → 1221 ms (two
/// runs), bunny 84.4 → 82.2 and 83.0 → 82.5 ms.
const GROUP: usize = 8;

/// `row_body` compiled for the best SIMD extension of the running CPU (run-time detection).
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "x86_64+sse4.1", "aarch64+neon"))]
#[allow(clippy::too_many_arguments)]
pub fn rect_coverage_row(
    hu: f32,
    hv: f32,
    e: &PacketEdge,
    px: &[f32; LANES],
    py: &[f32; LANES],
    hp: &[f32; LANES],
    s: &[f32; LANES],
    live: &[u32; LANES],
) -> [f32; LANES] {
    if let Some(k) = row_scale(hu, hv, e, px, py, hp, live) {
        return row_scaled(k, hu, hv, e, px, py, hp, s, live);
    }
    row_body(hu, hv, e, px, py, hp, s, live)
}

/// Can [`rect_coverage_row`] skip its per-row rescale check for every row whose receivers'
/// light-frame coordinates are at most `points_max` in magnitude? True when the light, the
/// edge and `points_max` are all within [`super::RESCALE_ABOVE`] (then `row_scale` is `None`).
#[inline]
pub fn unscaled(hu: f32, hv: f32, e: &PacketEdge, points_max: f32) -> bool {
    let mut m = hu.abs().max(hv.abs()).max(points_max);
    for c in e.e0.iter().chain(&e.e1) {
        m = m.max(c.abs());
    }
    m <= super::RESCALE_ABOVE as f32
}

/// [`rect_coverage_row`] without the rescale check, for rows [`unscaled`] clears: the same bits.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "x86_64+sse4.1", "aarch64+neon"))]
#[allow(clippy::too_many_arguments)]
pub fn rect_coverage_row_unscaled(
    hu: f32,
    hv: f32,
    e: &PacketEdge,
    px: &[f32; LANES],
    py: &[f32; LANES],
    hp: &[f32; LANES],
    s: &[f32; LANES],
    live: &[u32; LANES],
) -> [f32; LANES] {
    row_body(hu, hv, e, px, py, hp, s, live)
}

/// `row_body` for the baseline target only (SSE2 on x86-64): the portable reference the
/// dispatched build must equal bit for bit.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
pub fn rect_coverage_row_portable(
    hu: f32,
    hv: f32,
    e: &PacketEdge,
    px: &[f32; LANES],
    py: &[f32; LANES],
    hp: &[f32; LANES],
    s: &[f32; LANES],
    live: &[u32; LANES],
) -> [f32; LANES] {
    if let Some(k) = row_scale(hu, hv, e, px, py, hp, live) {
        return row_scaled(k, hu, hv, e, px, py, hp, s, live);
    }
    row_body(hu, hv, e, px, py, hp, s, live)
}

/// `row_body` on the inputs times `k` (a power of two, [`row_scale`]): the rare huge-light
/// path, out of line so that the common one stays as it was.
#[cold]
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn row_scaled(
    k: f32,
    hu: f32,
    hv: f32,
    e: &PacketEdge,
    px: &[f32; LANES],
    py: &[f32; LANES],
    hp: &[f32; LANES],
    s: &[f32; LANES],
    live: &[u32; LANES],
) -> [f32; LANES] {
    let e = PacketEdge { e0: e.e0.map(|c| c * k), e1: e.e1.map(|c| c * k) };
    let sc = |v: &[f32; LANES]| v.map(|c| c * k);
    row_body(hu * k, hv * k, &e, &sc(px), &sc(py), &sc(hp), s, live)
}

/// The power of two the row's inputs are scaled by, as in the scalar kernel
/// ([`super::rescale`]: `None` when every input of a live lane is within [`super::RESCALE_ABOVE`]).
#[inline]
fn row_scale(
    hu: f32,
    hv: f32,
    e: &PacketEdge,
    px: &[f32; LANES],
    py: &[f32; LANES],
    hp: &[f32; LANES],
    live: &[u32; LANES],
) -> Option<f32> {
    let mut m = hu.abs().max(hv.abs());
    for c in e.e0.iter().chain(&e.e1) {
        m = m.max(c.abs());
    }
    for i in 0..LANES {
        let l = px[i].abs().max(py[i].abs()).max(hp[i].abs());
        // Dead lanes (any content) are left out; a NaN is ignored by `max`.
        m = if live[i] != 0 { m.max(l) } else { m };
    }
    if m <= super::RESCALE_ABOVE as f32 {
        return None;
    }
    super::rescale(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `g0 + g1·t ≥ 0` through its root and direction, zero slopes of either sign included.
    #[test]
    fn clip_root_cases() {
        let c = |g0: f32, g1: f32| clip_root(-1.0, 1.0, -g0 * (1.0 / g1), 1.0 / g1);
        assert_eq!(c(0.5, 1.0), (-0.5, 1.0));
        assert_eq!(c(0.5, -1.0), (-1.0, 0.5));
        for z in [0.0f32, -0.0] {
            assert_eq!(c(0.5, z), (-1.0, 1.0), "satisfied constant, slope {z}");
            assert_eq!(c(0.0, z), (-1.0, 1.0), "zero constant, slope {z}");
            let (lo, hi) = c(-0.5, z);
            assert!(!(hi > lo), "unsatisfiable constant, slope {z}: [{lo}, {hi}]");
        }
    }
}
