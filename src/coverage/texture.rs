//! Coverage textures (paper §3.3): takes a rectangular light `[-hu, hu] × [-hv, hv]` (light frame
//! of [`super`]) and optionally its RGB light texture, produces the precomputed 4D table
//! `f(x1, y1, x2, y2)` of the coverage of the light beyond the clipped projected edge
//! `(x1, y1) → (x2, y2)`, plus its nearest / bilinear / quadrilinear lookups; also the exact 2D
//! coverage of a clipped edge ([`coverage_2d`], [`coverage_2d_textured`]) and the clipping of a
//! projected edge to the light ([`clip_projected_edge`]) that produce the table's index.
//!
//! # From the exact kernel to `f(a, b)`
//!
//! [`super::rect_edge_coverage`] clips the homogeneous projected edge A→B to `0 ≤ W ≤ h_p` and
//! measures `L ∩ {s·orient(O,A,x) ≥ 0} ∩ {s·orient(O,x,B) ≥ 0} ∩ {s·orient(A,B,x) ≤ 0}`.
//! [`clip_projected_edge`] further clips A→B to L, giving `a, b ∈ L` in the direction A→B. Then
//!
//! * `s = +1`: kernel `== coverage_2d(a, b)`;  `s = −1`: kernel `== coverage_2d(b, a)`,
//!
//! whenever `s` is the sign of `orient(O, A, B)` (which is what pass 2's plane test computes —
//! the module doc of [`super`] shows `orient(O,A,B) = h_p·(plane side of p)`).
//!
//! Proof. Take `s = +1`, so `orient(O,A,B) > 0`; O lies strictly on the left of the line ℓ
//! through A, B, and the third half-plane `H3 = {orient(A,B,x) ≤ 0}` is the closed side of ℓ
//! away from O (it is the same half-plane for a→b as for A→B: a, b lie on ℓ in the same order).
//! For `x ∈ L ∩ H3` the segment Ox meets ℓ in exactly one point q(x). The sector
//! `{orient(O,A,x) ≥ 0} ∩ {orient(O,x,B) ≥ 0}` has an opening angle < π (A, B may be points at
//! infinity, W = 0: then its side is the ray's direction and the argument is unchanged), so for
//! x beyond ℓ: x is in the sector ⇔ q(x) ∈ [A, B]. L is convex and contains O and x, hence
//! q(x) ∈ L, so q(x) ∈ [A, B] ⇔ q(x) ∈ [A, B] ∩ L = [a, b] ⇔ x is in the sector of a, b. So
//! both regions are `L ∩ H3 ∩ sector(a, b)`. When [A, B] misses L no x qualifies: coverage 0,
//! which is why `None` from [`clip_projected_edge`] means 0. An endpoint already inside L is not
//! moved (a = A), so the point sets agree exactly. For `s = −1` each of the three kernel
//! inequalities flips; `orient(O,A,x) ≤ 0 ⇔ orient(O,x,A) ≥ 0`, `orient(O,x,B) ≤ 0 ⇔
//! orient(O,B,x) ≥ 0` and `orient(A,B,x) ≥ 0 ⇔ orient(B,A,x) ≤ 0`: the `s = +1` region of the
//! reversed edge B→A, hence `coverage_2d(b, a)`. The unit test
//! `kernel_equals_coverage_2d_of_clipped_edge` checks this with the f64 kernel to 1e-9.
//!
//! (If `s` disagrees with `orient(O, A, B)` — only possible when p is on the quad's plane, where
//! both are ±0 — the kernel's region is a different set; both tend to the same limit there.)
//!
//! # The table
//!
//! [`CoverageTexture::build`] stores `f(a, b) = coverage_2d(a, b)` (or
//! [`coverage_2d_textured`]) with a = the centre of texel `(i1, j1)` and b = the centre of texel
//! `(i2, j2)` of an `n × n` grid over L, for ALL pairs — including `orient(O, a, b) < 0`, where
//! `f` is the measure of L in the sector opposite to (a, b) (the set is then entirely on O's
//! side of ℓ). That is the value the kernel formula gives there, and f is continuous across
//! `orient = 0`, so filtering across it is harmless. At run time: `s = +1` → `lookup(a, b)`,
//! `s = −1` → `lookup(b, a)`.
//!
//! Fast exact build: for `orient(O,a,b) ≥ 0` the region's boundary, counter-clockwise, is
//! `a → P_a` (along the ray O→a to ∂L), the arc of ∂L from `P_a` to `P_b`, `P_b → b`, `b → a`.
//! Its mass under a piecewise-constant density ρ is `∮ F dy` (Green) with `F(x, y) = ∫ρ(t, y)dt`
//! from `-hu` to `x` (per-row prefix sums). The ray and arc terms depend on one endpoint only
//! (precomputed per texel centre: n² values); only the chord `b → a` is per pair, and it is
//! integrated exactly by splitting it at light-texture rows (or, for steep chords, columns, via
//! `F dy = dU − G dx` with U the summed-area table and G the per-column prefix), with a second
//! prefix sum of F making each row piece O(1). Untextured lights use the same code with a 1×1
//! texture.

use super::{H, Real, clip_segment};
use crate::scene::LightTexture;
use rayon::prelude::*;

// ---------------------------------------------------------------------------------------------
// Step 1: clipping the projected edge to the light.
// ---------------------------------------------------------------------------------------------

/// The projected edge of `e0 → e1` seen from `p` (light frame), clipped to `0 ≤ W ≤ h_p` exactly
/// as in [`super::rect_edge_coverage`], then to the light rectangle in homogeneous coordinates
/// (no division by W until both endpoints are inside L, hence have W > 0). Returns the clipped
/// endpoints `(x1, y1), (x2, y2)` in the direction A → B, or `None` when the projected edge misses
/// L — the coverage is then 0 for either `s` (module doc).
pub fn clip_projected_edge(hu: f32, hv: f32, p: [f32; 3], e0: [f32; 3], e1: [f32; 3]) -> Option<([f32; 2], [f32; 2])> {
    clip_projected_edge_t(hu, hv, p, e0, e1)
}

/// [`clip_projected_edge`] for any [`Real`] (f64 for the accuracy oracle).
#[allow(clippy::neg_cmp_op_on_partial_ord)] // `!(hp > 0)` also rejects NaN
pub fn clip_projected_edge_t<T: Real>(hu: T, hv: T, p: [T; 3], e0: [T; 3], e1: [T; 3]) -> Option<([T; 2], [T; 2])> {
    // Scaled like the exact kernels (`super::rescale`), the clipped points scaled back.
    let m = [hu, hv, p[0], p[1], p[2], e0[0], e0[1], e0[2], e1[0], e1[1], e1[2]].iter().fold(T::ZERO, |m, &x| {
        if x > m {
            x
        } else if -x > m {
            -x
        } else {
            m
        }
    });
    let Some(k) = super::rescale(m) else { return clip_projected_edge_unscaled(hu, hv, p, e0, e1) };
    let sc = |v: [T; 3]| [v[0] * k, v[1] * k, v[2] * k];
    let (a, b) = clip_projected_edge_unscaled(hu * k, hv * k, sc(p), sc(e0), sc(e1))?;
    let back = T::ONE / k;
    Some(([a[0] * back, a[1] * back], [b[0] * back, b[1] * back]))
}

#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn clip_projected_edge_unscaled<T: Real>(hu: T, hv: T, p: [T; 3], e0: [T; 3], e1: [T; 3]) -> Option<([T; 2], [T; 2])> {
    let z = T::ZERO;
    let (mut a, mut b) = super::projected_edge(p, e0, e1)?;
    // The four sides as homogeneous half-planes l·(X, Y, W) ≥ 0 (W ≥ 0 along the segment, so the
    // sign of l·(X, Y, W) is the sign of the affine test).
    let sides: [H<T>; 4] = [[-T::ONE, z, hu], [T::ONE, z, hu], [z, -T::ONE, hv], [z, T::ONE, hv]];
    for l in sides {
        let f = |q: H<T>| l[0] * q[0] + l[1] * q[1] + l[2] * q[2];
        let (fa, fb) = (f(a), f(b));
        if !clip_segment(&mut a, &mut b, fa, fb) {
            return None;
        }
    }
    // A point at infinity (W = 0) that is not the null vector is strictly outside one side, so
    // it has been clipped away; W ≤ 0 here only for degenerate input (e = p).
    if !(a[2] > z && b[2] > z) {
        return None;
    }
    let clampt = |v: T, h: T| {
        if v < -h {
            -h
        } else if v > h {
            h
        } else {
            v
        }
    };
    let pa = [clampt(a[0] / a[2], hu), clampt(a[1] / a[2], hv)];
    let pb = [clampt(b[0] / b[2], hu), clampt(b[1] / b[2], hv)];
    Some((pa, pb))
}

// ---------------------------------------------------------------------------------------------
// Step 2: exact 2D coverage of a clipped edge.
// ---------------------------------------------------------------------------------------------

/// Convex polygon (f64) with room for the light clipped by 3 lines, then a row strip and a
/// column strip (4 + 3 + 2 + 2 = 11 vertices at most).
#[derive(Clone, Copy)]
struct Poly {
    v: [[f64; 2]; 12],
    n: usize,
}

impl Poly {
    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Poly {
        let mut v = [[0.0; 2]; 12];
        v[..4].copy_from_slice(&[[x0, y0], [x1, y0], [x1, y1], [x0, y1]]);
        Poly { v, n: 4 }
    }
    /// Keeps the part with `l·(x, y, 1) ≥ 0`.
    fn clip(&self, l: [f64; 3]) -> Poly {
        let mut out = Poly { v: [[0.0; 2]; 12], n: 0 };
        if self.n == 0 {
            return out;
        }
        let f = |p: [f64; 2]| l[0] * p[0] + l[1] * p[1] + l[2];
        let mut prev = self.v[self.n - 1];
        let mut fp = f(prev);
        for i in 0..self.n {
            let cur = self.v[i];
            let fc = f(cur);
            let (pin, cin) = (fp >= 0.0, fc >= 0.0);
            if pin != cin && out.n < 12 {
                let t = fp / (fp - fc);
                out.v[out.n] = [prev[0] + (cur[0] - prev[0]) * t, prev[1] + (cur[1] - prev[1]) * t];
                out.n += 1;
            }
            if cin && out.n < 12 {
                out.v[out.n] = cur;
                out.n += 1;
            }
            prev = cur;
            fp = fc;
        }
        out
    }
    fn area(&self) -> f64 {
        let mut a = 0.0;
        for i in 0..self.n {
            let p = self.v[i];
            let q = self.v[(i + 1) % self.n];
            a += p[0] * q[1] - q[0] * p[1];
        }
        (0.5 * a).abs()
    }
    fn range(&self, k: usize) -> (f64, f64) {
        let mut r = (f64::INFINITY, f64::NEG_INFINITY);
        for v in &self.v[..self.n] {
            r = (r.0.min(v[k]), r.1.max(v[k]));
        }
        r
    }
}

/// `L ∩ {orient(O,a,x) ≥ 0} ∩ {orient(O,x,b) ≥ 0} ∩ {orient(a,b,x) ≤ 0}`.
fn region(hu: f64, hv: f64, a: [f64; 2], b: [f64; 2]) -> Poly {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    // −orient(a, b, x) = dy·x − dx·y + (dx·a_y − dy·a_x).
    let l3 = [dy, -dx, dx * a[1] - dy * a[0]];
    Poly::rect(-hu, -hv, hu, hv).clip(l3).clip([-a[1], a[0], 0.0]).clip([b[1], -b[0], 0.0])
}

/// Exact coverage of the uniform light by the clipped edge `a → b` (both in L): the area of
/// `L ∩ {orient(O,a,x) ≥ 0} ∩ {orient(O,x,b) ≥ 0} ∩ {orient(a,b,x) ≤ 0}` over `|L|`, by polygon
/// clipping in f64. Equals the kernel with `s = +1` (and `coverage_2d(b, a)` the kernel with
/// `s = −1`) for the endpoints of [`clip_projected_edge`] — see the module doc.
pub fn coverage_2d(hu: f64, hv: f64, a: [f64; 2], b: [f64; 2]) -> f64 {
    (region(hu, hv, a, b).area() / (4.0 * hu * hv)).clamp(0.0, 1.0)
}

/// Radiance of texel `(i, j)` of `tex`: `tex.texels[j * width + i]`, covering
/// `x ∈ [-hu + 2hu·i/w, -hu + 2hu·(i+1)/w]`, `y ∈ [-hv + 2hv·j/h, -hv + 2hv·(j+1)/h]` — row
/// `j = 0` is at `y = −hv`, the light's `−v/2` edge (an image's top row must be flipped to
/// `j = h − 1` if it is to appear at `+v/2`).
fn texel(tex: &LightTexture, i: usize, j: usize) -> [f64; 3] {
    let t = tex.texels[j * tex.width as usize + i];
    [t.x as f64, t.y as f64, t.z as f64]
}

fn check_texture(tex: &LightTexture) {
    assert!(tex.width > 0 && tex.height > 0, "light texture must be non-empty");
    assert_eq!(tex.texels.len(), tex.width as usize * tex.height as usize, "light texture: texels.len() != width·height");
}

/// Exact coverage of a textured light by the clipped edge `a → b`, per RGB channel:
/// `Σ_texels radiance_c · |texel ∩ region| / Σ_texels radiance_c · |texel|` (region as in
/// [`coverage_2d`]); a channel with zero total gives 0. Texel `(i, j)` ↔ light coordinates:
/// `tex.texels[j·width + i]` covers `x ∈ [-hu + 2hu·i/width, -hu + 2hu·(i+1)/width]`,
/// `y ∈ [-hv + 2hv·j/height, -hv + 2hv·(j+1)/height]`: ROW 0 IS AT y = −hv (the `−v/2` edge).
/// Computed by clipping the region to each row strip, then each texel of that strip (the
/// reference; [`CoverageTexture::build`] integrates the same quantity much faster).
pub fn coverage_2d_textured(hu: f64, hv: f64, a: [f64; 2], b: [f64; 2], tex: &LightTexture) -> [f64; 3] {
    check_texture(tex);
    let (w, h) = (tex.width as usize, tex.height as usize);
    let (cw, ch) = (2.0 * hu / w as f64, 2.0 * hv / h as f64);
    let poly = region(hu, hv, a, b);
    let mut sum = [0.0f64; 3];
    let mut total = [0.0f64; 3];
    for j in 0..h {
        for i in 0..w {
            let r = texel(tex, i, j);
            for c in 0..3 {
                total[c] += r[c] * cw * ch;
            }
        }
    }
    if poly.n >= 3 {
        let (ylo, yhi) = poly.range(1);
        let jlo = (((ylo + hv) / ch).floor().max(0.0) as usize).min(h - 1);
        let jhi = (((yhi + hv) / ch).floor().max(0.0) as usize).min(h - 1);
        for j in jlo..=jhi {
            let (y0, y1) = (-hv + ch * j as f64, -hv + ch * (j + 1) as f64);
            let strip = poly.clip([0.0, 1.0, -y0]).clip([0.0, -1.0, y1]);
            if strip.n < 3 {
                continue;
            }
            let (xlo, xhi) = strip.range(0);
            let ilo = (((xlo + hu) / cw).floor().max(0.0) as usize).min(w - 1);
            let ihi = (((xhi + hu) / cw).floor().max(0.0) as usize).min(w - 1);
            for i in ilo..=ihi {
                let (x0, x1) = (-hu + cw * i as f64, -hu + cw * (i + 1) as f64);
                let area = strip.clip([1.0, 0.0, -x0]).clip([-1.0, 0.0, x1]).area();
                let r = texel(tex, i, j);
                for c in 0..3 {
                    sum[c] += r[c] * area;
                }
            }
        }
    }
    std::array::from_fn(|c| if total[c] > 0.0 { (sum[c] / total[c]).clamp(0.0, 1.0) } else { 0.0 })
}

// ---------------------------------------------------------------------------------------------
// Step 3: the coverage texture.
// ---------------------------------------------------------------------------------------------

/// Lookup filter of a [`CoverageTexture`] (paper §3.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Filter {
    /// Nearest texel centre for both endpoints.
    Nearest,
    /// Nearest subtexture for the first endpoint, bilinear in the second.
    Bilinear,
    /// Bilinear over the four subtextures nearest the first endpoint, each bilinear in the
    /// second ("quadlinear" in the paper).
    Quadrilinear,
}

impl Filter {
    /// `"nearest"`, `"bilinear"`, `"quad"` or `"quadrilinear"` (ASCII case-insensitive).
    pub fn parse(s: &str) -> Option<Filter> {
        match s.to_ascii_lowercase().as_str() {
            "nearest" => Some(Filter::Nearest),
            "bilinear" => Some(Filter::Bilinear),
            "quad" | "quadrilinear" => Some(Filter::Quadrilinear),
            _ => None,
        }
    }
}

impl std::str::FromStr for Filter {
    type Err = String;
    fn from_str(s: &str) -> Result<Filter, String> {
        Filter::parse(s).ok_or_else(|| format!("unknown coverage filter {s:?} (expected nearest, bilinear, quad or quadrilinear)"))
    }
}

/// Piecewise-constant density over L with the prefix sums the exact fast integration needs.
/// `K` channels. Cell (i, j) as in [`coverage_2d_textured`].
#[derive(Clone, Debug)]
struct Density<const K: usize> {
    w: usize,
    h: usize,
    x0: f64,
    y0: f64,
    cw: f64,
    ch: f64,
    rho: Vec<[f64; K]>,
    /// `F_j(x_i)` = ∫ρ dx over row j up to column node i; (w+1) per row.
    rf: Vec<[f64; K]>,
    /// `Q_j(x_i)` = ∫F_j dx up to node i; (w+1) per row.
    rq: Vec<[f64; K]>,
    /// `G_i(y_j)` = ∫ρ dy over column i up to row node j; (h+1) per column.
    cg: Vec<[f64; K]>,
    /// `P_i(y_j)` = ∫G_i dy up to node j; (h+1) per column.
    cp: Vec<[f64; K]>,
    /// Summed-area table `U(x_i, y_j)`, (w+1)·(h+1), row-major in j.
    sat: Vec<[f64; K]>,
    total: [f64; K],
}

#[inline(always)]
fn add<const K: usize>(a: [f64; K], b: [f64; K]) -> [f64; K] {
    std::array::from_fn(|c| a[c] + b[c])
}
#[inline(always)]
fn sub<const K: usize>(a: [f64; K], b: [f64; K]) -> [f64; K] {
    std::array::from_fn(|c| a[c] - b[c])
}
#[inline(always)]
fn scale<const K: usize>(a: [f64; K], s: f64) -> [f64; K] {
    std::array::from_fn(|c| a[c] * s)
}

impl<const K: usize> Density<K> {
    fn new(hu: f64, hv: f64, w: usize, h: usize, rho: Vec<[f64; K]>) -> Self {
        let (cw, ch) = (2.0 * hu / w as f64, 2.0 * hv / h as f64);
        let zero = [0.0; K];
        let mut rf = vec![zero; (w + 1) * h];
        let mut rq = vec![zero; (w + 1) * h];
        for j in 0..h {
            for i in 0..w {
                let r = rho[j * w + i];
                let (f, q) = (rf[j * (w + 1) + i], rq[j * (w + 1) + i]);
                rf[j * (w + 1) + i + 1] = add(f, scale(r, cw));
                rq[j * (w + 1) + i + 1] = add(q, add(scale(f, cw), scale(r, 0.5 * cw * cw)));
            }
        }
        let mut cg = vec![zero; (h + 1) * w];
        let mut cp = vec![zero; (h + 1) * w];
        for i in 0..w {
            for j in 0..h {
                let r = rho[j * w + i];
                let (g, p) = (cg[i * (h + 1) + j], cp[i * (h + 1) + j]);
                cg[i * (h + 1) + j + 1] = add(g, scale(r, ch));
                cp[i * (h + 1) + j + 1] = add(p, add(scale(g, ch), scale(r, 0.5 * ch * ch)));
            }
        }
        let mut sat = vec![zero; (w + 1) * (h + 1)];
        for j in 0..h {
            for i in 0..=w {
                sat[(j + 1) * (w + 1) + i] = add(sat[j * (w + 1) + i], scale(rf[j * (w + 1) + i], ch));
            }
        }
        let total = sat[(w + 1) * (h + 1) - 1];
        Density { w, h, x0: -hu, y0: -hv, cw, ch, rho, rf, rq, cg, cp, sat, total }
    }

    #[inline(always)]
    fn col(&self, x: f64) -> (usize, f64) {
        let i = (((x - self.x0) / self.cw).floor().max(0.0) as usize).min(self.w - 1);
        (i, x - (self.x0 + self.cw * i as f64))
    }
    #[inline(always)]
    fn row(&self, y: f64) -> (usize, f64) {
        let j = (((y - self.y0) / self.ch).floor().max(0.0) as usize).min(self.h - 1);
        (j, y - (self.y0 + self.ch * j as f64))
    }
    /// `Q_j(x)` = ∫ F_j from −hu to x.
    #[inline(always)]
    fn q(&self, j: usize, x: f64) -> [f64; K] {
        let (i, d) = self.col(x);
        let k = j * (self.w + 1) + i;
        let (q, f, r) = (self.rq[k], self.rf[k], self.rho[j * self.w + i]);
        std::array::from_fn(|c| q[c] + d * (f[c] + 0.5 * d * r[c]))
    }
    /// `P_i(y)` = ∫ G_i from −hv to y.
    #[inline(always)]
    fn p(&self, i: usize, y: f64) -> [f64; K] {
        let (j, d) = self.row(y);
        let k = i * (self.h + 1) + j;
        let (p, g, r) = (self.cp[k], self.cg[k], self.rho[j * self.w + i]);
        std::array::from_fn(|c| p[c] + d * (g[c] + 0.5 * d * r[c]))
    }
    /// Summed-area potential `U(x, y)` = mass of `[-hu, x] × [-hv, y]`.
    #[inline(always)]
    fn u(&self, x: f64, y: f64) -> [f64; K] {
        let (i, dx) = self.col(x);
        let (j, dy) = self.row(y);
        let (s, f, g, r) =
            (self.sat[j * (self.w + 1) + i], self.rf[j * (self.w + 1) + i], self.cg[i * (self.h + 1) + j], self.rho[j * self.w + i]);
        std::array::from_fn(|c| s[c] + f[c] * dy + g[c] * dx + r[c] * dx * dy)
    }
    /// `∫ F dy` along the segment `p → q`, exactly (up to rounding).
    fn seg(&self, p: [f64; 2], q: [f64; 2]) -> [f64; K] {
        let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
        if dx.abs() >= dy.abs() {
            if dy == 0.0 {
                return [0.0; K];
            }
            // Row pieces: ∫F dy = (dy/dx)·(Q_j(x_end) − Q_j(x_start)) within row j.
            let r = dx / dy;
            let (j0, _) = self.row(p[1]);
            let (j1, _) = self.row(q[1]);
            let mut sum = [0.0; K];
            let mut xa = p[0];
            if j1 > j0 {
                for j in j0..j1 {
                    let xb = p[0] + (self.y0 + self.ch * (j + 1) as f64 - p[1]) * r;
                    sum = add(sum, sub(self.q(j, xb), self.q(j, xa)));
                    xa = xb;
                }
            } else if j1 < j0 {
                for j in (j1 + 1..=j0).rev() {
                    let xb = p[0] + (self.y0 + self.ch * j as f64 - p[1]) * r;
                    sum = add(sum, sub(self.q(j, xb), self.q(j, xa)));
                    xa = xb;
                }
            }
            sum = add(sum, sub(self.q(j1, q[0]), self.q(j1, xa)));
            scale(sum, dy / dx)
        } else {
            // F dy = dU − G dx; column pieces: ∫G dx = (dx/dy)·(P_i(y_end) − P_i(y_start)).
            let r = dy / dx; // finite or ±inf; only used when dx ≠ 0 (columns differ)
            let (i0, _) = self.col(p[0]);
            let (i1, _) = self.col(q[0]);
            let mut sum = [0.0; K];
            let mut ya = p[1];
            if i1 > i0 {
                for i in i0..i1 {
                    let yb = p[1] + (self.x0 + self.cw * (i + 1) as f64 - p[0]) * r;
                    sum = add(sum, sub(self.p(i, yb), self.p(i, ya)));
                    ya = yb;
                }
            } else if i1 < i0 {
                for i in (i1 + 1..=i0).rev() {
                    let yb = p[1] + (self.x0 + self.cw * i as f64 - p[0]) * r;
                    sum = add(sum, sub(self.p(i, yb), self.p(i, ya)));
                    ya = yb;
                }
            }
            sum = add(sum, sub(self.p(i1, q[1]), self.p(i1, ya)));
            let gdx = scale(sum, dx / dy);
            sub(sub(self.u(q[0], q[1]), self.u(p[0], p[1])), gdx)
        }
    }
    /// `∮ F dy` along ∂L (counter-clockwise from the corner (−hu, −hv), parameter τ ∈ [0, 4):
    /// bottom, right, top, left) up to the boundary point at τ with ordinate `y`.
    fn phi(&self, tau: f64, y: f64) -> [f64; K] {
        if tau < 1.0 {
            [0.0; K]
        } else if tau < 2.0 {
            self.u(self.x0 + self.cw * self.w as f64, y)
        } else {
            self.total
        }
    }
}

/// Where the ray from O through c (c ≠ O) leaves L, and its boundary parameter τ ∈ [0, 4)
/// (sides bottom, right, top, left counter-clockwise from (−hu, −hv); antipodes differ by 2).
fn exit(hu: f64, hv: f64, c: [f64; 2]) -> ([f64; 2], f64) {
    let (tx, ty) = (hu / c[0].abs(), hv / c[1].abs());
    let mut tau;
    let pt;
    if tx <= ty {
        pt = [if c[0] > 0.0 { hu } else { -hu }, (c[1] * tx).clamp(-hv, hv)];
        tau = if c[0] > 0.0 { 1.0 + (pt[1] + hv) / (2.0 * hv) } else { 3.0 + (hv - pt[1]) / (2.0 * hv) };
    } else {
        pt = [(c[0] * ty).clamp(-hu, hu), if c[1] > 0.0 { hv } else { -hv }];
        tau = if c[1] > 0.0 { 2.0 + (hu - pt[0]) / (2.0 * hu) } else { (pt[0] + hu) / (2.0 * hu) };
    }
    if tau >= 4.0 {
        tau -= 4.0;
    }
    (pt, tau)
}

/// `∮ F dy` along ∂L counter-clockwise from τ_a to τ_b, for an arc meant to span at most half a
/// turn (Δτ ∈ [0, 2]); a wrapped Δτ above 3 is a rounding-level negative span and is returned
/// as such (a tiny negative mass instead of almost the whole light).
#[inline(always)]
fn arc<const K: usize>(ta: f64, pa: &[f64; K], tb: f64, pb: &[f64; K], total: &[f64; K]) -> [f64; K] {
    let d = sub(*pb, *pa);
    if tb >= ta {
        if tb - ta > 3.0 { sub(d, *total) } else { d }
    } else if tb - ta + 4.0 > 3.0 {
        d
    } else {
        add(d, *total)
    }
}

/// Per texel-centre data of the fast build.
struct Centre<const K: usize> {
    c: [f64; 2],
    /// c is exactly the light centre (the middle texel of an odd n).
    at_o: bool,
    /// ∫F dy from O to c.
    r: [f64; K],
    /// ∫F dy from c out to its exit point P_c.
    g: [f64; K],
    tau: f64,
    phi: [f64; K],
    /// ∫F dy from O to −P_c, and τ, Φ of −P_c.
    rm: [f64; K],
    taum: f64,
    phim: [f64; K],
}

/// The per-endpoint terms of [`pair_mass`] for a point `c` of L.
fn centre<const K: usize>(d: &Density<K>, hu: f64, hv: f64, c: [f64; 2]) -> Centre<K> {
    let zero = [0.0; K];
    if c == [0.0, 0.0] {
        return Centre { c, at_o: true, r: zero, g: zero, tau: 0.0, phi: zero, rm: zero, taum: 0.0, phim: zero };
    }
    let (pc, tau) = exit(hu, hv, c);
    let pm = [-pc[0], -pc[1]];
    let taum = if tau >= 2.0 { tau - 2.0 } else { tau + 2.0 };
    Centre {
        c,
        at_o: false,
        r: d.seg([0.0, 0.0], c),
        g: d.seg(c, pc),
        tau,
        phi: d.phi(tau, pc[1]),
        rm: d.seg([0.0, 0.0], pm),
        taum,
        phim: d.phi(taum, pm[1]),
    }
}

/// The light's radiance density with its prefix sums, kept by a [`CoverageTexture`] so that
/// exact values can be computed where the table is known to be inaccurate.
#[derive(Clone, Debug)]
enum AnyDensity {
    Gray(Box<Density<1>>),
    Rgb(Box<Density<3>>),
}

/// Unnormalised mass of the region of `coverage_2d(a, b)` for texel centres a, b.
#[inline(always)]
fn pair_mass<const K: usize>(d: &Density<K>, a: &Centre<K>, b: &Centre<K>) -> [f64; K] {
    if a.at_o || b.at_o {
        return pair_mass_at_o(d, a, b);
    }
    let o = a.c[0] * b.c[1] - a.c[1] * b.c[0];
    if o >= 0.0 {
        // a → P_a, arc P_a → P_b, P_b → b, b → a.
        let m = add(sub(a.g, b.g), arc(a.tau, &a.phi, b.tau, &b.phi, &d.total));
        sub(m, d.seg(a.c, b.c))
    } else {
        // Opposite sector: O → −P_b, arc −P_b → −P_a, −P_a → O.
        add(sub(b.rm, a.rm), arc(b.taum, &b.phim, a.taum, &a.phim, &d.total))
    }
}

/// [`pair_mass`] when a or b is the light centre O: the definition's constraints through O
/// degenerate to one half-plane (or none).
#[cold]
fn pair_mass_at_o<const K: usize>(d: &Density<K>, a: &Centre<K>, b: &Centre<K>) -> [f64; K] {
    match (a.at_o, b.at_o) {
        // Every constraint reads 0 ≥ 0: all of L.
        (true, true) => d.total,
        // {orient(O,x,b) ≥ 0}: counter-clockwise from −P_b to P_b.
        (true, false) => sub(add(b.rm, arc(b.taum, &b.phim, b.tau, &b.phi, &d.total)), add(b.r, b.g)),
        // {orient(O,a,x) ≥ 0}: counter-clockwise from P_a to −P_a.
        _ => sub(add(add(a.r, a.g), arc(a.tau, &a.phi, a.taum, &a.phim, &d.total)), a.rm),
    }
}

/// Where the n×n sample positions of each endpoint lie in L.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Sampling {
    /// Texel centres (paper §3.3): position `i` at `-hu + 2hu·(i + ½)/n`; lookup coordinate
    /// `u = (x + hu)/(2hu)·n − ½`. Endpoints on ∂L (most clipped endpoints) lie half a texel
    /// outside the outermost samples and are clamped onto them: a first-order error.
    #[default]
    Centres,
    /// Grid nodes including the border: position `i` at `-hu + 2hu·i/(n − 1)`; lookup coordinate
    /// `u = (x + hu)/(2hu)·(n − 1)`. Endpoints on ∂L interpolate along the side only.
    Nodes,
}

impl Sampling {
    /// Position of sample `i` of `n` along a side of half length `h`.
    #[inline]
    fn pos(self, n: usize, h: f64, i: usize) -> f64 {
        match self {
            Sampling::Centres => -h + 2.0 * h * (i as f64 + 0.5) / n as f64,
            Sampling::Nodes if n == 1 => 0.0,
            Sampling::Nodes => -h + 2.0 * h * i as f64 / (n - 1) as f64,
        }
    }
}

/// Precomputed 4D coverage texture (paper §3.3, Figure 10): `n × n` subtextures, one per
/// sample position of the first endpoint, each `n × n` over the second endpoint. Entry
/// `(i1, j1, i2, j2)` is `f(a, b)` = [`coverage_2d`] (1 channel) or [`coverage_2d_textured`]
/// (3 channels) with `a` sample `(i1, j1)` and `b` sample `(i2, j2)`. With the default
/// [`Sampling::Centres`], sample `(i, j)` is the centre of texel `(i, j)` of an n×n grid over L,
/// `(-hu + 2hu·(i + ½)/n, -hv + 2hv·(j + ½)/n)` (row 0 at y = −hv).
/// Layout: `data[(((j1·n + i1)·n + j2)·n + i2)·channels + c]` — each subtexture contiguous.
#[derive(Clone, Debug)]
pub struct CoverageTexture {
    n: usize,
    channels: usize,
    hu: f32,
    hv: f32,
    sampling: Sampling,
    data: Vec<f32>,
    density: AnyDensity,
}

impl CoverageTexture {
    /// Exact f(a, b) (same definition as the table entries) for arbitrary clipped endpoints,
    /// in O(light-texture rows crossed): the fallback where interpolation is inaccurate.
    pub fn exact(&self, a: [f32; 2], b: [f32; 2]) -> [f32; 3] {
        let (hu, hv) = (self.hu as f64, self.hv as f64);
        let (a, b) = ([a[0] as f64, a[1] as f64], [b[0] as f64, b[1] as f64]);
        fn norm<const K: usize>(d: &Density<K>, hu: f64, hv: f64, a: [f64; 2], b: [f64; 2]) -> [f32; 3] {
            let m = pair_mass(d, &centre(d, hu, hv, a), &centre(d, hu, hv, b));
            let v: [f32; K] = std::array::from_fn(|c| if d.total[c] > 0.0 { (m[c] / d.total[c]).clamp(0.0, 1.0) as f32 } else { 0.0 });
            std::array::from_fn(|c| v[c.min(K - 1)])
        }
        match &self.density {
            AnyDensity::Gray(d) => norm(d, hu, hv, a, b),
            AnyDensity::Rgb(d) => norm(d, hu, hv, a, b),
        }
    }

    /// Precomputes the table at texel centres for both endpoints, exactly (f64) and in parallel
    /// over subtextures. `texture = None`: uniform light, 1 channel; `Some`: RGB, 3 channels,
    /// each normalised by its total (a channel with total 0 stores 0). Cost per entry is O(1)
    /// plus O(min(rows, columns) of the light texture crossed by the chord).
    pub fn build(n: usize, hu: f32, hv: f32, texture: Option<&LightTexture>) -> CoverageTexture {
        Self::build_sampled(n, hu, hv, texture, Sampling::Centres)
    }

    /// [`build`](Self::build) with the sample positions of `sampling`.
    pub fn build_sampled(n: usize, hu: f32, hv: f32, texture: Option<&LightTexture>, sampling: Sampling) -> CoverageTexture {
        assert!(n >= 1, "coverage texture size must be ≥ 1");
        assert!(hu > 0.0 && hv > 0.0, "light half sizes must be positive");
        match texture {
            None => {
                let d = Density::<1>::new(hu as f64, hv as f64, 1, 1, vec![[1.0]]);
                let mut t = Self::build_with(n, hu, hv, &d, sampling);
                t.density = AnyDensity::Gray(Box::new(d));
                t
            }
            Some(t) => {
                check_texture(t);
                let (w, h) = (t.width as usize, t.height as usize);
                let rho = (0..w * h).map(|k| texel(t, k % w, k / w)).collect();
                let d = Density::<3>::new(hu as f64, hv as f64, w, h, rho);
                let mut t = Self::build_with(n, hu, hv, &d, sampling);
                t.density = AnyDensity::Rgb(Box::new(d));
                t
            }
        }
    }

    fn build_with<const K: usize>(n: usize, hu: f32, hv: f32, d: &Density<K>, sampling: Sampling) -> CoverageTexture {
        let (hu64, hv64) = (hu as f64, hv as f64);
        let centres: Vec<Centre<K>> = (0..n * n)
            .into_par_iter()
            .map(|k| {
                let (i, j) = (k % n, k / n);
                centre(d, hu64, hv64, [sampling.pos(n, hu64, i), sampling.pos(n, hv64, j)])
            })
            .collect();
        let inv: [f64; K] = std::array::from_fn(|c| if d.total[c] > 0.0 { 1.0 / d.total[c] } else { 0.0 });
        let sub_len = n * n * K;
        let mut data = vec![0.0f32; n * n * sub_len];
        data.par_chunks_mut(sub_len).enumerate().for_each(|(ka, out)| {
            let a = &centres[ka];
            for (kb, b) in centres.iter().enumerate() {
                let m = pair_mass(d, a, b);
                for c in 0..K {
                    out[kb * K + c] = (m[c] * inv[c]).clamp(0.0, 1.0) as f32;
                }
            }
        });
        let density = AnyDensity::Gray(Box::new(Density::<1>::new(hu64, hv64, 1, 1, vec![[1.0]])));
        CoverageTexture { n, channels: K, hu, hv, sampling, data, density }
    }

    /// Texels per side of the light grid (the table has n⁴ entries).
    pub fn n(&self) -> usize {
        self.n
    }
    /// 1 (untextured) or 3 (RGB).
    pub fn channels(&self) -> usize {
        self.channels
    }
    /// Where the samples lie.
    pub fn sampling(&self) -> Sampling {
        self.sampling
    }
    /// The light half sizes the table was built for.
    pub fn half_sizes(&self) -> (f32, f32) {
        (self.hu, self.hv)
    }
    /// The raw table, layout as in the type doc.
    pub fn data(&self) -> &[f32] {
        &self.data
    }
    /// Bytes held by the table.
    pub fn memory_bytes(&self) -> usize {
        self.data.len() * std::mem::size_of::<f32>() + std::mem::size_of::<Self>()
    }

    /// Entry `(i1, j1, i2, j2)`, a single channel broadcast to 3.
    #[inline]
    pub fn get(&self, i1: usize, j1: usize, i2: usize, j2: usize) -> [f32; 3] {
        let n = self.n;
        let k = (((j1 * n + i1) * n + j2) * n + i2) * self.channels;
        if self.channels == 1 { [self.data[k]; 3] } else { [self.data[k], self.data[k + 1], self.data[k + 2]] }
    }

    /// Continuous texel coordinates `u = (x + hu)/(2hu)·n − ½` (and v; [`Sampling::Nodes`]:
    /// `(x + hu)/(2hu)·(n − 1)`), clamped to `[0, n − 1]`.
    #[inline]
    fn coords(&self, p: [f32; 2]) -> (f32, f32) {
        let m = (self.n - 1) as f32;
        let (k, o) = match self.sampling {
            Sampling::Centres => (self.n as f32, 0.5),
            Sampling::Nodes => (m, 0.0),
        };
        let u = ((p[0] + self.hu) / (2.0 * self.hu) * k - o).clamp(0.0, m);
        let v = ((p[1] + self.hv) / (2.0 * self.hv) * k - o).clamp(0.0, m);
        (if u.is_nan() { 0.0 } else { u }, if v.is_nan() { 0.0 } else { v })
    }

    /// Lower texel and weight of the upper one for linear filtering.
    #[inline]
    fn lin(&self, u: f32) -> (usize, usize, f32) {
        let i0 = (u.floor() as usize).min(self.n.saturating_sub(2));
        let i1 = (i0 + 1).min(self.n - 1);
        (i0, i1, (u - i0 as f32).clamp(0.0, 1.0))
    }

    #[inline]
    fn bilinear_b(&self, i1: usize, j1: usize, ub: f32, vb: f32) -> [f32; 3] {
        let (x0, x1, tx) = self.lin(ub);
        let (y0, y1, ty) = self.lin(vb);
        let (c00, c10, c01, c11) = (self.get(i1, j1, x0, y0), self.get(i1, j1, x1, y0), self.get(i1, j1, x0, y1), self.get(i1, j1, x1, y1));
        std::array::from_fn(|c| {
            let lo = c00[c] + (c10[c] - c00[c]) * tx;
            let hi = c01[c] + (c11[c] - c01[c]) * tx;
            lo + (hi - lo) * ty
        })
    }

    /// Coverage of the clipped edge `a → b` (light coordinates, as from
    /// [`clip_projected_edge`]); `s = −1` callers pass `(b, a)`. Single-channel tables broadcast.
    pub fn lookup(&self, a: [f32; 2], b: [f32; 2], filter: Filter) -> [f32; 3] {
        let (ua, va) = self.coords(a);
        let (ub, vb) = self.coords(b);
        let near = |u: f32| (u.round() as usize).min(self.n - 1);
        match filter {
            Filter::Nearest => self.get(near(ua), near(va), near(ub), near(vb)),
            Filter::Bilinear => self.bilinear_b(near(ua), near(va), ub, vb),
            Filter::Quadrilinear => {
                let (x0, x1, tx) = self.lin(ua);
                let (y0, y1, ty) = self.lin(va);
                let (c00, c10, c01, c11) = (
                    self.bilinear_b(x0, y0, ub, vb),
                    self.bilinear_b(x1, y0, ub, vb),
                    self.bilinear_b(x0, y1, ub, vb),
                    self.bilinear_b(x1, y1, ub, vb),
                );
                std::array::from_fn(|c| {
                    let lo = c00[c] + (c10[c] - c00[c]) * tx;
                    let hi = c01[c] + (c11[c] - c01[c]) * tx;
                    lo + (hi - lo) * ty
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coverage::rect_edge_coverage;
    use glam::Vec3;

    struct Rng(u64);
    impl Rng {
        fn f(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn kernel_equals_coverage_2d_of_clipped_edge() {
        let mut r = Rng(0x2545f4914f6cdd1d);
        let (mut worst, mut clipped, mut missed, mut inside_ends) = (0.0f64, 0usize, 0usize, 0usize);
        for _ in 0..20000 {
            let (hu, hv) = (0.2 + r.f(), 0.2 + r.f());
            let p = [4.0 * r.f() - 2.0, 4.0 * r.f() - 2.0, 0.5 + 3.0 * r.f()];
            // Edges that straddle p's height (W = 0 crossings) and end below the light plane too.
            let e0 = [3.0 * r.f() - 1.5, 3.0 * r.f() - 1.5, -0.5 + 4.0 * r.f()];
            let e1 = [3.0 * r.f() - 1.5, 3.0 * r.f() - 1.5, -0.5 + 4.0 * r.f()];
            let nq = glam::DVec3::from(e0).cross(e1.into());
            let side = nq.dot(p.into());
            if side.abs() < 1e-9 {
                continue; // on the plane: s and orient(O,A,B) may disagree (module doc)
            }
            let s = if side >= 0.0 { 1.0 } else { -1.0 };
            let k = rect_edge_coverage(hu, hv, p, e0, e1, s);
            match clip_projected_edge_t(hu, hv, p, e0, e1) {
                None => {
                    missed += 1;
                    worst = worst.max(k);
                }
                Some((a, b)) => {
                    clipped += 1;
                    for q in [a, b] {
                        assert!(q[0].abs() <= hu && q[1].abs() <= hv);
                        if q[0].abs() < hu - 1e-12 && q[1].abs() < hv - 1e-12 {
                            inside_ends += 1;
                        }
                    }
                    let c = if s > 0.0 { coverage_2d(hu, hv, a, b) } else { coverage_2d(hu, hv, b, a) };
                    worst = worst.max((c - k).abs());
                }
            }
        }
        assert!(clipped > 4000 && missed > 10000 && inside_ends > 2000, "{clipped} {missed} {inside_ends}");
        eprintln!("kernel vs coverage_2d: {clipped} clipped, {missed} missed, {inside_ends} inner endpoints, worst {worst:e}");
        assert!(worst < 1e-9, "worst {worst}");
    }

    #[test]
    fn f32_clip_matches_f64_clip() {
        let mut r = Rng(77);
        let mut worst = 0.0f64;
        for _ in 0..5000 {
            let (hu, hv) = (0.2 + r.f(), 0.2 + r.f());
            let p = [4.0 * r.f() - 2.0, 4.0 * r.f() - 2.0, 0.5 + 3.0 * r.f()];
            let e0 = [3.0 * r.f() - 1.5, 3.0 * r.f() - 1.5, 0.1 + 2.0 * r.f()];
            let e1 = [3.0 * r.f() - 1.5, 3.0 * r.f() - 1.5, 0.1 + 2.0 * r.f()];
            let f = |v: [f64; 3]| v.map(|x| x as f32);
            let a = clip_projected_edge_t(hu, hv, p, e0, e1);
            let b = clip_projected_edge(hu as f32, hv as f32, f(p), f(e0), f(e1));
            if let (Some((a0, a1)), Some((b0, b1))) = (a, b) {
                for (x, y) in [(a0, b0), (a1, b1)] {
                    worst = worst.max((x[0] - y[0] as f64).abs()).max((x[1] - y[1] as f64).abs());
                }
            }
        }
        assert!(worst < 1e-3, "{worst}");
    }

    fn centre(n: usize, hu: f64, hv: f64, i: usize, j: usize) -> [f64; 2] {
        [-hu + 2.0 * hu * (i as f64 + 0.5) / n as f64, -hv + 2.0 * hv * (j as f64 + 0.5) / n as f64]
    }
    fn sample(sm: Sampling, n: usize, hu: f64, hv: f64, i: usize, j: usize) -> [f64; 2] {
        [sm.pos(n, hu, i), sm.pos(n, hv, j)]
    }

    /// The fast Green's-theorem build equals the polygon-clipping definition at every entry
    /// (f32 storage: ≤ 1e-7 rounding, so 1e-6 is "exact").
    #[test]
    fn build_matches_exact_gray() {
        for (n, hu, hv, sm) in [
            (8, 1.0f32, 1.0f32, Sampling::Centres),
            (9, 0.7, 0.3, Sampling::Centres),
            (16, 0.25, 1.5, Sampling::Centres),
            (7, 1.0, 1.0, Sampling::Centres),
            (8, 1.0, 1.0, Sampling::Nodes),
            (9, 0.7, 0.3, Sampling::Nodes),
            (5, 1.0, 1.0, Sampling::Nodes),
        ] {
            let t = CoverageTexture::build_sampled(n, hu, hv, None, sm);
            assert_eq!(t.channels(), 1);
            let mut worst = 0.0f64;
            for i1 in 0..n {
                for j1 in 0..n {
                    for i2 in 0..n {
                        for j2 in 0..n {
                            let (a, b) = (sample(sm, n, hu as f64, hv as f64, i1, j1), sample(sm, n, hu as f64, hv as f64, i2, j2));
                            let e = coverage_2d(hu as f64, hv as f64, a, b);
                            worst = worst.max((t.get(i1, j1, i2, j2)[0] as f64 - e).abs());
                        }
                    }
                }
            }
            assert!(worst < 1e-6, "n {n} {sm:?}: {worst}");
        }
    }

    #[test]
    fn build_matches_exact_textured() {
        let mut r = Rng(99);
        for (n, w, h, hu, hv, sm) in [
            (8usize, 5u32, 3u32, 1.0f32, 0.6f32, Sampling::Centres),
            (11, 16, 16, 0.5, 0.5, Sampling::Centres),
            (6, 1, 7, 2.0, 0.4, Sampling::Centres),
            (9, 5, 3, 1.0, 0.6, Sampling::Nodes),
            (8, 16, 16, 0.5, 0.5, Sampling::Nodes),
        ] {
            let mut texels: Vec<Vec3> = (0..w * h).map(|_| Vec3::new(r.f() as f32, r.f() as f32, 0.0)).collect();
            texels[0].z = 1.0; // blue only in one corner texel
            let tex = LightTexture { width: w, height: h, texels };
            let t = CoverageTexture::build_sampled(n, hu, hv, Some(&tex), sm);
            assert_eq!(t.channels(), 3);
            let mut worst = 0.0f64;
            for i1 in 0..n {
                for j1 in 0..n {
                    for i2 in 0..n {
                        for j2 in 0..n {
                            let (a, b) = (sample(sm, n, hu as f64, hv as f64, i1, j1), sample(sm, n, hu as f64, hv as f64, i2, j2));
                            let e = coverage_2d_textured(hu as f64, hv as f64, a, b, &tex);
                            let g = t.get(i1, j1, i2, j2);
                            for c in 0..3 {
                                worst = worst.max((g[c] as f64 - e[c]).abs());
                            }
                        }
                    }
                }
            }
            assert!(worst < 1e-6, "n {n}, {w}x{h} {sm:?}: {worst}");
        }
    }

    #[test]
    fn uniform_texture_equals_untextured_and_zero_channel_is_zero() {
        let mut r = Rng(5);
        let tex = LightTexture { width: 3, height: 2, texels: vec![Vec3::new(2.0, 2.0, 0.0); 6] };
        for _ in 0..500 {
            let (hu, hv) = (0.3 + r.f(), 0.3 + r.f());
            let a = [(2.0 * r.f() - 1.0) * hu, (2.0 * r.f() - 1.0) * hv];
            let b = [(2.0 * r.f() - 1.0) * hu, (2.0 * r.f() - 1.0) * hv];
            let c = coverage_2d(hu, hv, a, b);
            let t = coverage_2d_textured(hu, hv, a, b, &tex);
            assert!((t[0] - c).abs() < 1e-12 && (t[1] - c).abs() < 1e-12 && t[2] == 0.0, "{c} {t:?}");
        }
    }

    #[test]
    fn filter_parse() {
        assert_eq!(Filter::parse("nearest"), Some(Filter::Nearest));
        assert_eq!(Filter::parse("Bilinear"), Some(Filter::Bilinear));
        assert_eq!(Filter::parse("quad"), Some(Filter::Quadrilinear));
        assert_eq!(Filter::parse("quadrilinear"), Some(Filter::Quadrilinear));
        assert_eq!(Filter::parse("trilinear"), None);
        assert!("x".parse::<Filter>().is_err());
    }

    #[test]
    fn lookup_at_texel_centres_is_the_entry() {
        let n = 8;
        let t = CoverageTexture::build(n, 1.0, 0.5, None);
        for (i1, j1, i2, j2) in [(0, 0, 7, 7), (3, 4, 5, 1), (7, 0, 0, 7), (2, 2, 6, 3)] {
            let a = centre(n, 1.0, 0.5, i1, j1).map(|x| x as f32);
            let b = centre(n, 1.0, 0.5, i2, j2).map(|x| x as f32);
            let e = t.get(i1, j1, i2, j2)[0];
            for f in [Filter::Nearest, Filter::Bilinear, Filter::Quadrilinear] {
                assert!((t.lookup(a, b, f)[0] - e).abs() < 1e-5, "{f:?}");
            }
        }
        assert_eq!(t.memory_bytes(), n.pow(4) * 4 + std::mem::size_of::<CoverageTexture>());
    }
}
