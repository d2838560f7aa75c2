// Depth pass (the eye view) on the GPU: every triangle of the scene rasterized with the CPU
// rasterizer's camera mapping (pixel centres, `PixelRays`), an infinite reversed-Z projection and
// a Greater depth test; each fragment writes its view depth `t` (eye-space depth interpolated
// perspective-correctly: the ray parameter along `View::ray_dir`) and its (mesh, triangle) id.

struct Camera {
    // xyz: eye; w: near distance.
    eye: vec4<f32>,
    right: vec4<f32>,
    up: vec4<f32>,
    forward: vec4<f32>,
    // x: 1 / tan(half fov x), y: 1 / tan(half fov y).
    scale: vec4<f32>,
};

@group(0) @binding(0) var<uniform> cam: Camera;
// Three vertices per triangle, world space.
@group(0) @binding(1) var<storage, read> verts: array<vec4<f32>>;
// Per triangle: (mesh, triangle index in the mesh).
@group(0) @binding(2) var<storage, read> ids: array<vec2<u32>>;

struct VOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) depth: f32,
    @location(1) @interpolate(flat) id: vec2<u32>,
};

@vertex
fn vs(@builtin(vertex_index) vi: u32) -> VOut {
    let p = verts[vi].xyz - cam.eye.xyz;
    let ex = dot(p, cam.right.xyz);
    let ey = dot(p, cam.up.xyz);
    let w = dot(p, cam.forward.xyz);
    var o: VOut;
    // Reversed infinite depth: z_ndc = near / w (1 at the near plane, 0 at infinity); clipped
    // where w < near, as the CPU pass clips at the near plane.
    o.pos = vec4<f32>(ex * cam.scale.x, ey * cam.scale.y, cam.eye.w, w);
    o.depth = w;
    o.id = ids[vi / 3u];
    return o;
}

struct FOut {
    @location(0) t: f32,
    @location(1) id: vec2<u32>,
};

@fragment
fn fs(i: VOut) -> FOut {
    var o: FOut;
    o.t = i.depth;
    o.id = i.id;
    return o;
}
