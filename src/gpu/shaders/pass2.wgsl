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

struct Params {
    width: u32,
    height: u32,
    tiles_x: u32,
    // 0: rect light, 1: sphere light.
    kind: u32,
    // 1: the 8-bit V-buffer (§4.2).
    bits8: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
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
    lc: vec4<f32>,
    // Edge endpoints in the rect light's frame.
    e0l: vec4<f32>,
    e1l: vec4<f32>,
    // Edge endpoints in world space (sphere lights).
    e0: vec4<f32>,
    e1: vec4<f32>,
    rect: vec4<u32>,
};

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> wedges: array<Wedge>;
@group(0) @binding(3) var<storage, read> offsets: array<u32>;
@group(0) @binding(4) var<storage, read> items: array<u32>;
@group(0) @binding(5) var<storage, read_write> vbuf: array<f32>;
// [0]: pixels tested, [1]: coverage evaluations (points inside a wedge).
@group(0) @binding(6) var<storage, read_write> counters: array<atomic<u32>, 4>;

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
    var v = vbuf[idx];
    var add8 = 0u;
    var sub8 = 0u;
    var tested = 0u;
    var evals = 0u;
    let end = offsets[tile + 1u];
    for (var i = offsets[tile]; i < end; i = i + 1u) {
        let w = wedges[items[i]];
        if x < w.rect.x || x >= w.rect.z || y < w.rect.y || y >= w.rect.w {
            continue;
        }
        tested = tested + 1u;
        var ok = true;
        for (var k = 0u; k < 7u; k = k + 1u) {
            let pn = w.planes[k];
            ok = ok && (pn.x * p.x + pn.y * p.y + pn.z * p.z + pn.w >= 0.0);
        }
        if !ok {
            continue;
        }
        evals = evals + 1u;
        let n = w.n_mult.xyz;
        let lc = w.lc.xyz;
        let side = n.x * (p.x - lc.x) + n.y * (p.y - lc.y) + n.z * (p.z - lc.z);
        let s = select(-1.0, 1.0, side >= 0.0);
        var cov = 0.0;
        if params.kind == 0u {
            cov = rect_edge_coverage(params.size.x, params.size.y, pl, w.e0l.xyz, w.e1l.xyz, s);
        } else {
            cov = sphere_coverage(params.lc.xyz, params.size.z, p, w.e0.xyz, w.e1.xyz, s);
        }
        let weight = -w.n_mult.w * s;
        if params.bits8 == 0u {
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
    if params.bits8 != 0u {
        v = v + (f32(add8) - f32(sub8)) / 63.0;
    }
    vbuf[idx] = v;
    atomicAdd(&counters[0], tested);
    atomicAdd(&counters[1], evals);
}
