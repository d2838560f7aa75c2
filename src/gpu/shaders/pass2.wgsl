// Visibility pass 2 (paper §3.2.2) on the GPU: one invocation per pixel, one workgroup per
// 16x16 screen tile; each pixel walks its tile's wedge list (the CPU's bins, in the same order),
// and where its receiver point p is inside the wedge (every bounding plane, src/pass2's
// `classify_row`) adds `−m·s·coverage(p)` with s the side of p w.r.t. the edge's quad plane.
// The coverage is src/coverage's exact scalar kernels, operation for operation:
// `rect_edge_coverage` (homogeneous projection of the edge, three half-planes clipping the
// light rectangle, polygon area) and `disk_edge_coverage` (sphere lights: the disk facing p,
// exact disk ∩ polygon area). Each pixel sums its own wedges in bin order (no atomics, no
// blending), so the sum is the CPU's, in the CPU's order. The 8-bit mode (§4.2) quantizes each
// contribution to 1/63 and adds it with saturation to an additive or a subtractive 8-bit
// counter, then adds their difference / 63 to V, as the CPU does.
//
// With a coverage texture (§3.3, kind 2: `ssv-tex`, and textured lights) the projected edge is
// clipped to the light (`texture::clip_projected_edge`) and looked up in the 4D table with
// nearest, bilinear or quadrilinear filtering (`CoverageTexture::lookup`); within
// `FALLBACK_TEXELS` of the light centre's line the exact value is used instead (`Textured`):
// the rect kernel for an untextured light; for a textured one the pixel, the clipped endpoints
// and the weight are appended to `fallbacks`, and the CPU adds the exact textured coverage.

struct Params {
    width: u32,
    height: u32,
    tiles_x: u32,
    // 0: rect light, 1: sphere light, 2: rect light through the coverage texture.
    kind: u32,
    // 1: the 8-bit V-buffer (§4.2).
    bits8: u32,
    // Coverage texture: n, channels (1 or 3), filter (0 nearest, 1 bilinear, 2 quadrilinear)
    // and sampling (0 texel centres, 1 grid nodes).
    tex_n: u32,
    channels: u32,
    tex_filter: u32,
    sampling: u32,
    // Capacity of `fallbacks`.
    max_fallbacks: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
    pad3: u32,
    pad4: u32,
    pad5: u32,
    // Rect light frame (centre, û, v̂, n) and half sizes; sphere: centre and radius.
    lc: vec4<f32>,
    u_hat: vec4<f32>,
    v_hat: vec4<f32>,
    n: vec4<f32>,
    // x: hu, y: hv, z: sphere radius.
    size: vec4<f32>,
};

struct Wedge {
    planes: array<vec4<f32>, 7>,
    // xyz: quad plane normal; w: multiplicity.
    n_mult: vec4<f32>,
    // xyz: the side test's anchor on the quad plane (ShadowQuad::anchor, the edge's e0).
    anchor: vec4<f32>,
    // Edge endpoints in the rect light's frame.
    e0l: vec4<f32>,
    e1l: vec4<f32>,
    // Edge endpoints in world space (sphere lights).
    e0: vec4<f32>,
    e1: vec4<f32>,
    // The packet kernel's edge (`PacketEdge`: the part on the emitting side, light frame);
    // pe0.w = 0 when there is none.
    pe0: vec4<f32>,
    pe1: vec4<f32>,
    rect: vec4<u32>,
};

// Bindings 1, 3, 4 and 6 (points, tile lists, counters: [0] pixels tested, [1] coverage
// evaluations (points inside a wedge), [2] fallbacks) are in prelude.wgsl.
@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(2) var<storage, read> wedges: array<Wedge>;
// Pass 1's V-buffer (1 − H).
@group(0) @binding(5) var<storage, read> vbuf: array<f32>;
// The resolved V-buffer, `channels` floats per pixel.
@group(0) @binding(7) var<storage, read_write> vout: array<f32>;
// The coverage texture, layout of `CoverageTexture`: data[(((j1·n + i1)·n + j2)·n + i2)·channels + c].
@group(0) @binding(8) var<storage, read> table: array<f32>;

struct Fallback {
    // Pixel index (tile-major), position in the tile's wedge list.
    idx: u32,
    order: u32,
    pad: vec2<u32>,
    // Clipped endpoints in lookup order (a, b) and the weight −m·s.
    ab: vec4<f32>,
    weight: vec4<f32>,
};
@group(0) @binding(9) var<storage, read_write> fallbacks: array<Fallback>;

const FALLBACK_TEXELS: f32 = 1.5;

// The mode, as pipeline constants (one pipeline per mode): lavapipe runs the code of a branch
// on a uniform value even when no lane takes it, so the modes are compiled apart.
// 0: rect light (scalar kernel), 1: sphere light, 2: rect light through the coverage texture,
// 3: rect light (packet kernel).
override KIND: u32 = 0u;
// 1: the 8-bit V-buffer (§4.2).
override BITS8: u32 = 0u;
// Coverage texture channels (1 or 3) and filter (0 nearest, 1 bilinear, 2 quadrilinear).
override CHANNELS: u32 = 1u;
override TEX_FILTER: u32 = 2u;

const PI: f32 = 3.14159265358979323846;

struct Seg {
    ok: bool,
    a: vec3<f32>,
    b: vec3<f32>,
};

fn lerp3(a: vec3<f32>, b: vec3<f32>, t: f32) -> vec3<f32> {
    return vec3<f32>(a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t, a.z + (b.z - a.z) * t);
}

// coverage::clip_segment: the part of [a, b] with f ≥ 0 (f affine along it).
fn clip_segment(s: Seg, fa: f32, fb: f32) -> Seg {
    var o = s;
    if fa < 0.0 && fb < 0.0 {
        o.ok = false;
        return o;
    }
    if fa < 0.0 {
        o.a = lerp3(s.a, s.b, fa / (fa - fb));
    } else if fb < 0.0 {
        o.b = lerp3(s.b, s.a, fb / (fb - fa));
    }
    return o;
}

// coverage::projected_edge: the edge's part between p and the light, projected from p onto the
// light plane as homogeneous 2D points A → B (W ≥ 0).
fn projected_edge(p: vec3<f32>, e0: vec3<f32>, e1: vec3<f32>) -> Seg {
    var s: Seg;
    s.ok = false;
    let hp = p.z;
    if !(hp > 0.0) {
        return s;
    }
    s.ok = true;
    s.a = vec3<f32>(hp * e0.x - e0.z * p.x, hp * e0.y - e0.z * p.y, hp - e0.z);
    s.b = vec3<f32>(hp * e1.x - e1.z * p.x, hp * e1.y - e1.z * p.y, hp - e1.z);
    let ga = hp - s.a.z;
    let gb = hp - s.b.z;
    s = clip_segment(s, ga, gb);
    if !s.ok {
        return s;
    }
    let wa = s.a.z;
    let wb = s.b.z;
    s = clip_segment(s, wa, wb);
    if !s.ok {
        return s;
    }
    if s.a.z < 0.0 {
        s.a.z = 0.0;
    }
    if s.b.z < 0.0 {
        s.b.z = 0.0;
    }
    return s;
}

struct Lines {
    l1: vec3<f32>,
    l2: vec3<f32>,
    l3: vec3<f32>,
};

// coverage::lines_of: sector side of O→A, sector side of O→B, beyond the edge line.
fn lines_of(a: vec3<f32>, b: vec3<f32>, s: f32) -> Lines {
    var l: Lines;
    l.l1 = vec3<f32>(-a.y * s, a.x * s, 0.0);
    l.l2 = vec3<f32>(b.y * s, -b.x * s, 0.0);
    let ab = vec3<f32>(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
    l.l3 = vec3<f32>(-ab.x * s, -ab.y * s, -ab.z * s);
    return l;
}

struct Poly {
    v: array<vec2<f32>, 8>,
    n: u32,
};

fn square(hu: f32, hv: f32) -> Poly {
    var r: Poly;
    r.v[0] = vec2<f32>(-hu, -hv);
    r.v[1] = vec2<f32>(hu, -hv);
    r.v[2] = vec2<f32>(hu, hv);
    r.v[3] = vec2<f32>(-hu, hv);
    r.n = 4u;
    return r;
}

fn line_at(l: vec3<f32>, p: vec2<f32>) -> f32 {
    return l.x * p.x + l.y * p.y + l.z;
}

// coverage::Poly::clip: the part with l·(x, y, 1) ≥ 0.
fn clip_poly(src: Poly, l: vec3<f32>) -> Poly {
    var s = src;
    var out: Poly;
    out.n = 0u;
    if s.n == 0u {
        return out;
    }
    var all_in = true;
    var all_out = true;
    for (var i = 0u; i < s.n; i = i + 1u) {
        let inside = line_at(l, s.v[i]) >= 0.0;
        all_in = all_in && inside;
        all_out = all_out && !inside;
    }
    if all_in {
        return s;
    }
    if all_out {
        return out;
    }
    var prev = s.v[s.n - 1u];
    var fp = line_at(l, prev);
    for (var i = 0u; i < s.n; i = i + 1u) {
        let cur = s.v[i];
        let fc = line_at(l, cur);
        let pin = fp >= 0.0;
        let cin = fc >= 0.0;
        if pin != cin && out.n < 8u {
            let t = fp / (fp - fc);
            out.v[out.n] = vec2<f32>(prev.x + (cur.x - prev.x) * t, prev.y + (cur.y - prev.y) * t);
            out.n = out.n + 1u;
        }
        if cin && out.n < 8u {
            out.v[out.n] = cur;
            out.n = out.n + 1u;
        }
        prev = cur;
        fp = fc;
    }
    return out;
}

fn poly_area(src: Poly) -> f32 {
    var s = src;
    var a = 0.0;
    for (var i = 0u; i < s.n; i = i + 1u) {
        let p = s.v[i];
        let q = s.v[(i + 1u) % s.n];
        a = a + (p.x * q.y - q.x * p.y);
    }
    if a < 0.0 {
        return -a * 0.5;
    }
    return a * 0.5;
}

// coverage::rect_edge_coverage.
fn rect_edge_coverage(hu: f32, hv: f32, p: vec3<f32>, e0: vec3<f32>, e1: vec3<f32>, s: f32) -> f32 {
    let pe = projected_edge(p, e0, e1);
    if !pe.ok {
        return 0.0;
    }
    let a = pe.a;
    let b = pe.b;
    let beyond_u = (a.x > hu * a.z && b.x > hu * b.z) || (-a.x > hu * a.z && -b.x > hu * b.z);
    let beyond_v = (a.y > hv * a.z && b.y > hv * b.z) || (-a.y > hv * a.z && -b.y > hv * b.z);
    if beyond_u || beyond_v {
        return 0.0;
    }
    let l = lines_of(a, b, s);
    let r = clip_poly(square(hu, hv), l.l3);
    if r.n == 0u {
        return 0.0;
    }
    let r2 = clip_poly(clip_poly(r, l.l1), l.l2);
    let c = poly_area(r2) / (4.0 * hu * hv);
    if c > 1.0 {
        return 1.0;
    }
    return c;
}

fn sector(u: vec2<f32>, v: vec2<f32>, r: f32) -> f32 {
    let cr = u.x * v.y - u.y * v.x;
    let dt = u.x * v.x + u.y * v.y;
    return 0.5 * r * r * atan2(cr, dt);
}

// coverage::disk_triangle_area: signed area of disk(r) ∩ triangle(origin, a, b).
fn disk_triangle_area(a: vec2<f32>, b: vec2<f32>, r: f32) -> f32 {
    let d = vec2<f32>(b.x - a.x, b.y - a.y);
    let dd = d.x * d.x + d.y * d.y;
    if !(dd > 0.0) {
        return 0.0;
    }
    let ad = a.x * d.x + a.y * d.y;
    let disc = ad * ad - dd * ((a.x * a.x + a.y * a.y) - r * r);
    if !(disc > 0.0) {
        return sector(a, b, r);
    }
    let sq = sqrt(disc);
    let t1 = (-ad - sq) / dd;
    let t2 = (-ad + sq) / dd;
    let s1 = select(0.0, t1, t1 > 0.0);
    let s2 = select(1.0, t2, t2 < 1.0);
    if !(s1 < s2) {
        return sector(a, b, r);
    }
    let p1 = vec2<f32>(a.x + d.x * s1, a.y + d.y * s1);
    let p2 = vec2<f32>(a.x + d.x * s2, a.y + d.y * s2);
    return sector(a, p1, r) + 0.5 * (p1.x * p2.y - p1.y * p2.x) + sector(p2, b, r);
}

// coverage::disk_edge_coverage.
fn disk_edge_coverage(r: f32, p: vec3<f32>, e0: vec3<f32>, e1: vec3<f32>, s: f32) -> f32 {
    let pe = projected_edge(p, e0, e1);
    if !pe.ok {
        return 0.0;
    }
    let l = lines_of(pe.a, pe.b, s);
    let sq = clip_poly(square(r, r), l.l3);
    if sq.n == 0u {
        return 0.0;
    }
    var poly = clip_poly(clip_poly(sq, l.l1), l.l2);
    var a = 0.0;
    for (var i = 0u; i < poly.n; i = i + 1u) {
        a = a + disk_triangle_area(poly.v[i], poly.v[(i + 1u) % poly.n], r);
    }
    if a < 0.0 {
        a = -a;
    }
    let c = a / (PI * r * r);
    if c > 1.0 {
        return 1.0;
    }
    return c;
}

fn dot3(a: vec3<f32>, b: vec3<f32>) -> f32 {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

fn cross3(a: vec3<f32>, b: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(a.y * b.z - b.y * a.z, a.z * b.x - b.z * a.x, a.x * b.y - b.x * a.y);
}

// `LightFrame::to_light` of the frame (lc, u, v, n).
fn to_frame(lc: vec3<f32>, u: vec3<f32>, v: vec3<f32>, n: vec3<f32>, p: vec3<f32>) -> vec3<f32> {
    let q = p - lc;
    return vec3<f32>(dot3(q, u), dot3(q, v), dot3(q, n));
}

// f32::signum: ±1 by the sign bit (so −0 gives −1).
fn signum(x: f32) -> f32 {
    return select(1.0, -1.0, (bitcast<u32>(x) >> 31u) != 0u);
}

// Coverage of a sphere light: pass2::sphere_frame (glam's normalize_or and
// any_orthonormal_vector), then disk_edge_coverage in that frame.
fn sphere_coverage(c: vec3<f32>, r: f32, p: vec3<f32>, e0: vec3<f32>, e1: vec3<f32>, s: f32) -> f32 {
    let d = p - c;
    let rcp = 1.0 / sqrt(dot3(d, d));
    var n = vec3<f32>(0.0, 1.0, 0.0);
    // `rcp.is_finite() && rcp > 0` (an infinite rcp fails rcp < 3.4e38).
    if rcp > 0.0 && rcp <= 3.40282347e38 {
        n = d * rcp;
    }
    let sign = signum(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    let u = vec3<f32>(b, sign + n.y * n.y * a, -n.y);
    let v = cross3(n, u);
    let w = cross3(u, v);
    return disk_edge_coverage(r, to_frame(c, u, v, w, p), to_frame(c, u, v, w, e0), to_frame(c, u, v, w, e1), s);
}

// Rust's f32::round (half away from zero) for x ≥ 0.
fn round_away(x: f32) -> f32 {
    let f = floor(x);
    return select(f, f + 1.0, x - f >= 0.5);
}

struct Clipped {
    ok: bool,
    a: vec2<f32>,
    b: vec2<f32>,
};

fn clampt(v: f32, h: f32) -> f32 {
    if v < -h {
        return -h;
    }
    if v > h {
        return h;
    }
    return v;
}

// texture::clip_projected_edge: the projected edge clipped to the light, in light coordinates.
fn clip_projected_edge(hu: f32, hv: f32, p: vec3<f32>, e0: vec3<f32>, e1: vec3<f32>) -> Clipped {
    var c: Clipped;
    c.ok = false;
    var s = projected_edge(p, e0, e1);
    if !s.ok {
        return c;
    }
    // Sides l·(X, Y, W) ≥ 0 for l = (−1, 0, hu), (1, 0, hu), (0, −1, hv), (0, 1, hv).
    s = clip_segment(s, -s.a.x + hu * s.a.z, -s.b.x + hu * s.b.z);
    if !s.ok {
        return c;
    }
    s = clip_segment(s, s.a.x + hu * s.a.z, s.b.x + hu * s.b.z);
    if !s.ok {
        return c;
    }
    s = clip_segment(s, -s.a.y + hv * s.a.z, -s.b.y + hv * s.b.z);
    if !s.ok {
        return c;
    }
    s = clip_segment(s, s.a.y + hv * s.a.z, s.b.y + hv * s.b.z);
    if !s.ok {
        return c;
    }
    if !(s.a.z > 0.0 && s.b.z > 0.0) {
        return c;
    }
    c.ok = true;
    c.a = vec2<f32>(clampt(s.a.x / s.a.z, hu), clampt(s.a.y / s.a.z, hv));
    c.b = vec2<f32>(clampt(s.b.x / s.b.z, hu), clampt(s.b.y / s.b.z, hv));
    return c;
}

// CoverageTexture::coords: continuous texel coordinates, clamped to [0, n − 1] (NaN → 0).
fn tex_coord(x: f32, h: f32) -> f32 {
    let m = f32(params.tex_n - 1u);
    var k = m;
    var o = 0.0;
    if params.sampling == 0u {
        k = f32(params.tex_n);
        o = 0.5;
    }
    let u = (x + h) / (2.0 * h) * k - o;
    if u != u {
        return 0.0;
    }
    return clamp(u, 0.0, m);
}

fn tex_get(i1: u32, j1: u32, i2: u32, j2: u32) -> vec3<f32> {
    let n = params.tex_n;
    let k = (((j1 * n + i1) * n + j2) * n + i2) * CHANNELS;
    if CHANNELS == 1u {
        return vec3<f32>(table[k]);
    }
    return vec3<f32>(table[k], table[k + 1u], table[k + 2u]);
}

struct Lin {
    i0: u32,
    i1: u32,
    t: f32,
};

// CoverageTexture::lin.
fn lin(u: f32) -> Lin {
    let n = params.tex_n;
    var l: Lin;
    l.i0 = min(u32(floor(u)), select(0u, n - 2u, n >= 2u));
    l.i1 = min(l.i0 + 1u, n - 1u);
    l.t = clamp(u - f32(l.i0), 0.0, 1.0);
    return l;
}

fn mix3(a: vec3<f32>, b: vec3<f32>, t: f32) -> vec3<f32> {
    return vec3<f32>(a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t, a.z + (b.z - a.z) * t);
}

fn bilinear_b(i1: u32, j1: u32, ub: f32, vb: f32) -> vec3<f32> {
    let x = lin(ub);
    let y = lin(vb);
    let lo = mix3(tex_get(i1, j1, x.i0, y.i0), tex_get(i1, j1, x.i1, y.i0), x.t);
    let hi = mix3(tex_get(i1, j1, x.i0, y.i1), tex_get(i1, j1, x.i1, y.i1), x.t);
    return mix3(lo, hi, y.t);
}

fn near_texel(u: f32) -> u32 {
    return min(u32(round_away(u)), params.tex_n - 1u);
}

// CoverageTexture::lookup of the clipped edge a → b.
fn tex_lookup(a: vec2<f32>, b: vec2<f32>, hu: f32, hv: f32) -> vec3<f32> {
    let ua = tex_coord(a.x, hu);
    let va = tex_coord(a.y, hv);
    let ub = tex_coord(b.x, hu);
    let vb = tex_coord(b.y, hv);
    if TEX_FILTER == 0u {
        return tex_get(near_texel(ua), near_texel(va), near_texel(ub), near_texel(vb));
    }
    if TEX_FILTER == 1u {
        return bilinear_b(near_texel(ua), near_texel(va), ub, vb);
    }
    let x = lin(ua);
    let y = lin(va);
    let lo = mix3(bilinear_b(x.i0, y.i0, ub, vb), bilinear_b(x.i1, y.i0, ub, vb), x.t);
    let hi = mix3(bilinear_b(x.i0, y.i1, ub, vb), bilinear_b(x.i1, y.i1, ub, vb), x.t);
    return mix3(lo, hi, y.t);
}

// coverage::packet's `clip_root`: the interval (lo, hi) clipped by a line zero at t = r,
// keeping t ≥ r when dir > 0, else t ≤ r (a NaN root changes nothing).
fn clip_root(lh: vec2<f32>, r: f32, dir: f32) -> vec2<f32> {
    if dir > 0.0 {
        return vec2<f32>(select(lh.x, r, r > lh.x), lh.y);
    }
    return vec2<f32>(lh.x, select(lh.y, r, r < lh.y));
}

// coverage::packet's `side_length`.
fn side_length(h: f32, r0: f32, r1: f32, r2: f32, d0: f32, d1: f32, d2: f32) -> f32 {
    var lh = vec2<f32>(-h, h);
    lh = clip_root(lh, r0, d0);
    lh = clip_root(lh, r1, d1);
    lh = clip_root(lh, r2, d2);
    let len = lh.y - lh.x;
    return select(0.0, len, len > 0.0);
}

// coverage::packet's kernel for one lane (`project`, then `area`): the area of
// L ∩ H1 ∩ H2 ∩ H3 by Green's theorem over the boundary lines, each clipped to an interval by
// the others — no polygon, no per-lane vertex count. `inf`: +∞ (from the uniforms: WGSL has
// no infinite literal).
fn packet_coverage(hu: f32, hv: f32, e0: vec3<f32>, e1: vec3<f32>, p: vec3<f32>, s: f32, inf: f32) -> f32 {
    let px = p.x;
    let py = p.y;
    let hp = p.z;
    let a0 = vec3<f32>(hp * e0.x - e0.z * px, hp * e0.y - e0.z * py, hp - e0.z);
    let b0 = vec3<f32>(hp * e1.x - e1.z * px, hp * e1.y - e1.z * py, hp - e1.z);
    let wa = a0.z;
    let wb = b0.z;
    let nothing = (wa < 0.0 && wb < 0.0) || !(hp > 0.0);
    let iw = 1.0 / (wa - wb);
    let ta = wa * iw;
    let tb = -wb * iw;
    var a = a0;
    var b = b0;
    if wa < 0.0 {
        a = vec3<f32>(a0.x + (b0.x - a0.x) * ta, a0.y + (b0.y - a0.y) * ta, a0.z + (b0.z - a0.z) * ta);
    }
    if wa >= 0.0 && wb < 0.0 {
        b = vec3<f32>(b0.x + (a0.x - b0.x) * tb, b0.y + (a0.y - b0.y) * tb, b0.z + (a0.z - b0.z) * tb);
    }
    // f32::max(x, 0): 0 for NaN too.
    a.z = select(0.0, a.z, a.z > 0.0);
    b.z = select(0.0, b.z, b.z > 0.0);
    let beyond_u = (a.x > hu * a.z && b.x > hu * b.z) || (-a.x > hu * a.z && -b.x > hu * b.z);
    let beyond_v = (a.y > hv * a.z && b.y > hv * b.z) || (-a.y > hv * a.z && -b.y > hv * b.z);
    if nothing || beyond_u || beyond_v {
        return 0.0;
    }
    let l1 = vec2<f32>(-a.y * s, a.x * s);
    let l2 = vec2<f32>(b.y * s, -b.x * s);
    let l3 = vec3<f32>(-(a.y * b.z - a.z * b.y) * s, -(a.z * b.x - a.x * b.z) * s, -(a.x * b.y - a.y * b.x) * s);
    let m = abs(l3.x) + abs(l3.y);
    let k = select(1.0, 1.0 / m, m > 0.0);
    let la = l3.x * k;
    let lb = l3.y * k;
    let lc = l3.z * k;
    let i1x = 1.0 / l1.x;
    let i1y = 1.0 / l1.y;
    let i2x = 1.0 / l2.x;
    let i2y = 1.0 / l2.y;
    let i3x = 1.0 / la;
    let i3y = 1.0 / lb;
    let u1 = l1.y * i1x * hv;
    let u2 = l2.y * i2x * hv;
    let w1 = l1.x * i1y * hu;
    let w2 = l2.x * i2y * hu;
    let bottom = side_length(hu, u1, u2, (lb * hv - lc) * i3x, i1x, i2x, i3x);
    let top = side_length(hu, -u1, -u2, -(lb * hv + lc) * i3x, i1x, i2x, i3x);
    let left = side_length(hv, w1, w2, (la * hu - lc) * i3y, i1y, i2y, i3y);
    let right = side_length(hv, -w1, -w2, -(la * hu + lc) * i3y, i1y, i2y, i3y);
    let n2 = la * la + lb * lb;
    let inv_n2 = 1.0 / n2;
    let qx = -lc * la * inv_n2;
    let qy = -lc * lb * inv_n2;
    var lh = vec2<f32>(-inf, inf);
    lh = clip_root(lh, -(qx + hu) * i3y, i3y);
    lh = clip_root(lh, (hu - qx) * i3y, -i3y);
    lh = clip_root(lh, (qy + hv) * i3x, -i3x);
    lh = clip_root(lh, (qy - hv) * i3x, i3x);
    let ig1 = 1.0 / (l1.x * lb - l1.y * la);
    lh = clip_root(lh, -(l1.x * qx + l1.y * qy) * ig1, ig1);
    let ig2 = 1.0 / (l2.x * lb - l2.y * la);
    lh = clip_root(lh, -(l2.x * qx + l2.y * qy) * ig2, ig2);
    let edge_len = lh.y - lh.x;
    let edge_term = select(0.0, lc * edge_len, n2 > 0.0 && edge_len > 0.0 && edge_len < inf);
    let area = 0.5 * (hv * (bottom + top) + hu * (left + right) + edge_term);
    let inv_area = 1.0 / (4.0 * hu * hv);
    let c0 = area * inv_area;
    // clamp(0, 1), NaN kept, then `c > 0 ? c : 0`.
    var c = c0;
    if c0 < 0.0 {
        c = 0.0;
    } else if c0 > 1.0 {
        c = 1.0;
    }
    return select(0.0, c, c > 0.0);
}

fn in_plane(pn: vec4<f32>, p: vec3<f32>) -> bool {
    return pn.x * p.x + pn.y * p.y + pn.z * p.z + pn.w >= 0.0;
}

@compute @workgroup_size(16, 16, 1)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let x = wg.x * 16u + lid.x;
    let y = wg.y * 16u + lid.y;
    if x >= params.width || y >= params.height {
        return;
    }
    let tile = wg.y * params.tiles_x + wg.x;
    let idx = tile * 256u + lid.y * 16u + lid.x;
    let p4 = points[idx];
    if p4.w == 0.0 {
        return;
    }
    let p = p4.xyz;
    let pl = to_frame(params.lc.xyz, params.u_hat.xyz, params.v_hat.xyz, params.n.xyz, p);
    let v1 = vbuf[idx];
    var v = v1;
    var rgb = vec3<f32>(v1);
    var add8 = 0u;
    var sub8 = 0u;
    var tested = 0u;
    var evals = 0u;
    let end = offsets[tile + 1u];
    for (var i = offsets[tile]; i < end; i = i + 1u) {
        // Fields are read from the storage buffer one at a time (copying the whole struct,
        // plane array included, into a local costs lavapipe ~3 µs per wedge and pixel).
        let wi = items[i];
        let rect = wedges[wi].rect;
        if x < rect.x || x >= rect.z || y < rect.y || y >= rect.w {
            continue;
        }
        tested = tested + 1u;
        if !(in_plane(wedges[wi].planes[0], p) && in_plane(wedges[wi].planes[1], p) && in_plane(wedges[wi].planes[2], p)
            && in_plane(wedges[wi].planes[3], p) && in_plane(wedges[wi].planes[4], p) && in_plane(wedges[wi].planes[5], p)
            && in_plane(wedges[wi].planes[6], p)) {
            continue;
        }
        evals = evals + 1u;
        let w_nm = wedges[wi].n_mult;
        let n = w_nm.xyz;
        let a = wedges[wi].anchor.xyz;
        let side = n.x * (p.x - a.x) + n.y * (p.y - a.y) + n.z * (p.z - a.z);
        let s = select(-1.0, 1.0, side >= 0.0);
        var cov = 0.0;
        let weight = -w_nm.w * s;
        if KIND == 0u {
            cov = rect_edge_coverage(params.size.x, params.size.y, pl, wedges[wi].e0l.xyz, wedges[wi].e1l.xyz, s);
        } else if KIND == 3u {
            let pe0 = wedges[wi].pe0;
            if pe0.w != 0.0 {
                cov = packet_coverage(params.size.x, params.size.y, pe0.xyz, wedges[wi].pe1.xyz, pl, s, params.size.w);
            }
        } else if KIND == 1u {
            cov = sphere_coverage(params.lc.xyz, params.size.z, p, wedges[wi].e0.xyz, wedges[wi].e1.xyz, s);
        } else {
            // pass2::Textured::eval.
            let hu = params.size.x;
            let hv = params.size.y;
            var c3 = vec3<f32>(0.0);
            let cl = clip_projected_edge(hu, hv, pl, wedges[wi].e0l.xyz, wedges[wi].e1l.xyz);
            if cl.ok {
                let dx = cl.b.x - cl.a.x;
                let dy = cl.b.y - cl.a.y;
                let texel = 2.0 * max(hu, hv) / f32(params.tex_n);
                let dist = abs(cl.a.x * cl.b.y - cl.a.y * cl.b.x);
                if dist < FALLBACK_TEXELS * texel * sqrt(dx * dx + dy * dy) {
                    if CHANNELS == 1u {
                        c3 = vec3<f32>(rect_edge_coverage(hu, hv, pl, wedges[wi].e0l.xyz, wedges[wi].e1l.xyz, s));
                    } else {
                        // Exact textured coverage on the CPU: record it.
                        let k = atomicAdd(&counters[2], 1u);
                        if k < params.max_fallbacks {
                            var f: Fallback;
                            f.idx = idx;
                            f.order = i;
                            if s > 0.0 {
                                f.ab = vec4<f32>(cl.a, cl.b);
                            } else {
                                f.ab = vec4<f32>(cl.b, cl.a);
                            }
                            f.weight = vec4<f32>(weight);
                            fallbacks[k] = f;
                        }
                    }
                } else if s > 0.0 {
                    c3 = tex_lookup(cl.a, cl.b, hu, hv);
                } else {
                    c3 = tex_lookup(cl.b, cl.a, hu, hv);
                }
            }
            cov = c3.x;
            if CHANNELS == 3u {
                rgb = vec3<f32>(rgb.x + c3.x * weight, rgb.y + c3.y * weight, rgb.z + c3.z * weight);
                continue;
            }
        }
        if BITS8 == 0u {
            v = v + weight * cov;
        } else {
            let c = weight * cov;
            let q = u32(min(round_away(abs(c) * 63.0), 255.0));
            if c >= 0.0 {
                add8 = min(add8 + q, 255u);
            } else {
                sub8 = min(sub8 + q, 255u);
            }
        }
    }
    if BITS8 != 0u {
        v = v + (f32(add8) - f32(sub8)) / 63.0;
    }
    if CHANNELS == 3u {
        vout[3u * idx] = rgb.x;
        vout[3u * idx + 1u] = rgb.y;
        vout[3u * idx + 2u] = rgb.z;
    } else {
        vout[idx] = v;
    }
    atomicAdd(&counters[0], tested);
    atomicAdd(&counters[1], evals);
}
