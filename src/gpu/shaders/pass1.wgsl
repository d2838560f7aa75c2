// Visibility pass 1 (paper §3.2.1) on the GPU: one invocation per pixel, one workgroup per
// 16x16 screen tile; each pixel walks its tile's quad list (the CPU's bins, in the same order)
// and, where the eye ray crosses the quad before the receiver point p, adds the quad's delta.
// The per-pixel decision is src/pass1's `crossings_row`: the side test of p against the quad's
// plane (`ShadowQuad::side`) and the footprint as a line test with the exact tie rule of
// `EdgeFn::inside`. The V-buffer holds `1 − eye count` on entry (the CPU's eye count).

struct Params {
    width: u32,
    height: u32,
    tiles_x: u32,
    pad: u32,
};

struct Quad {
    // xyz: plane normal n = (e0 − lc) × (e1 − lc); w: delta added on a crossing.
    n_delta: vec4<f32>,
    // xyz: the side test's anchor on the plane (ShadowQuad::anchor, the edge's e0); w: 1 when
    // the eye is on the positive side.
    anchor_eye: vec4<f32>,
    // Edge function k: E = a[k]·x + (b[k]·y + c[k]).
    ea: vec4<f32>,
    eb: vec4<f32>,
    ec: vec4<f32>,
    // Per edge: bit 0 = tie decision of the edge, bit 1 = of its negation.
    ties: vec4<u32>,
    // Screen rectangle [x0, x1) × [y0, y1).
    rect: vec4<u32>,
};

// Bindings 1, 3, 4 and 6 (points, tile lists, counters: [0] pixels tested) are in prelude.wgsl.
@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(2) var<storage, read> quads: array<Quad>;
@group(0) @binding(5) var<storage, read_write> vbuf: array<f32>;

fn inside(e: f32, tie: bool) -> bool {
    return e > 0.0 || (e == 0.0 && tie);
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
    let xf = f32(x);
    let yf = f32(y);
    var v = vbuf[idx];
    var tested = 0u;
    let end = offsets[tile + 1u];
    for (var i = offsets[tile]; i < end; i = i + 1u) {
        let q = quads[items[i]];
        if x < q.rect.x || x >= q.rect.z || y < q.rect.y || y >= q.rect.w {
            continue;
        }
        tested = tested + 1u;
        let n = q.n_delta.xyz;
        let a = q.anchor_eye.xyz;
        let side = n.x * (p.x - a.x) + n.y * (p.y - a.y) + n.z * (p.z - a.z);
        let crossing = (side >= 0.0) != (q.anchor_eye.w != 0.0);
        var pos = true;
        var neg = true;
        for (var k = 0u; k < 4u; k = k + 1u) {
            let row = q.eb[k] * yf + q.ec[k];
            let e = q.ea[k] * xf + row;
            pos = pos && inside(e, (q.ties[k] & 1u) != 0u);
            neg = neg && inside(-e, (q.ties[k] & 2u) != 0u);
        }
        if crossing && (pos || neg) {
            v = v + q.n_delta.w;
        }
    }
    vbuf[idx] = v;
    atomicAdd(&counters[0], tested);
}
