//! Scenes built in code and an independent analytic oracle, shared by the integration tests.
#![allow(dead_code)]

use glam::{DVec2, DVec3, Mat4, Vec3};

pub mod skip;
#[allow(unused_imports)]
pub use skip::*;

/// Seeded xorshift64 generator: the random cases of every test are reproducible.
pub struct Rng(pub u64);

impl Rng {
    /// Uniform in [0, 1).
    pub fn f(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.f()
    }
    /// Uniform direction.
    pub fn unit(&mut self) -> DVec3 {
        loop {
            let v = DVec3::new(self.range(-1.0, 1.0), self.range(-1.0, 1.0), self.range(-1.0, 1.0));
            if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }
}
use penumbra::scene::{Camera, Light, Material, Mesh, Scene};

pub fn material(casts: bool) -> Material {
    Material { casts_shadow: casts, ..Material::default() }
}

/// Ground plane y = 0, `half` half-size, facing +y; receives only.
pub fn ground(half: f32) -> Mesh {
    let p = vec![Vec3::new(-half, 0.0, -half), Vec3::new(half, 0.0, -half), Vec3::new(half, 0.0, half), Vec3::new(-half, 0.0, half)];
    Mesh::new("ground", p, None, vec![[0, 2, 1], [0, 3, 2]], Mat4::IDENTITY, material(false)).unwrap()
}

/// A planar convex polygon (fan-triangulated), facing +y when CCW seen from above.
pub fn polygon(verts: &[Vec3], mat: Material) -> Mesh {
    let idx: Vec<[u32; 3]> = (1..verts.len() as u32 - 1).map(|i| [0, i, i + 1]).collect();
    Mesh::new("occluder", verts.to_vec(), None, idx, Mat4::IDENTITY, mat).unwrap()
}

pub fn camera(w: u32, h: u32) -> Camera {
    Camera { eye: Vec3::new(0.0, 4.0, 3.5), target: Vec3::new(0.0, 0.0, 0.0), up: Vec3::Y, fov_y: 45.0, width: w, height: h, near: 0.01 }
}

pub fn scene(meshes: Vec<Mesh>, camera: Camera, light: Light) -> Scene {
    Scene { meshes: meshes.into(), camera, lights: vec![light], ambient: Vec3::splat(0.05), background: Vec3::ZERO }
}

/// Light emitting downwards (u × v = -y) at height `h`.
pub fn down_light(center: Vec3, sx: f32, sz: f32) -> Light {
    Light::rect(center, Vec3::new(sx, 0.0, 0.0), Vec3::new(0.0, 0.0, sz))
}

/// Independent oracle: visible fraction of a rectangular light (centre, full edge vectors u, v)
/// from p, under one convex planar polygon lying strictly between p and the light: project the
/// polygon from p onto the light plane, clip the light rectangle by it, 1 − area ratio.
pub fn analytic_visibility(lc: DVec3, u: DVec3, v: DVec3, occluder: &[DVec3], p: DVec3) -> f64 {
    let n = u.cross(v).normalize();
    let (uh, vh) = (u.normalize(), v.normalize());
    let hp = n.dot(p - lc);
    let mut proj: Vec<DVec2> = occluder
        .iter()
        .map(|&e| {
            let he = n.dot(e - lc);
            assert!(he > 0.0 && he < hp, "occluder must lie between p and the light");
            let x = p + (e - p) * (hp / (hp - he));
            DVec2::new(uh.dot(x - lc), vh.dot(x - lc))
        })
        .collect();
    // Make it CCW.
    let signed: f64 = (0..proj.len()).map(|i| proj[i].perp_dot(proj[(i + 1) % proj.len()])).sum();
    if signed < 0.0 {
        proj.reverse();
    }
    let (hu, hv) = (u.length() * 0.5, v.length() * 0.5);
    let mut rect = vec![DVec2::new(-hu, -hv), DVec2::new(hu, -hv), DVec2::new(hu, hv), DVec2::new(-hu, hv)];
    for i in 0..proj.len() {
        rect = clip_left(&rect, proj[i], proj[(i + 1) % proj.len()]);
        if rect.is_empty() {
            break;
        }
    }
    1.0 - poly_area(&rect) / (4.0 * hu * hv)
}

// Convex-solid oracle (robustness and stiff-case suites).

/// Monotone-chain convex hull, CCW.
pub fn hull(mut pts: Vec<DVec2>) -> Vec<DVec2> {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let mut h: Vec<DVec2> = Vec::new();
    for pass in 0..2 {
        let start = h.len();
        let it: Box<dyn Iterator<Item = &DVec2>> = if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in it {
            while h.len() >= start + 2 && (h[h.len() - 1] - h[h.len() - 2]).perp_dot(p - h[h.len() - 2]) <= 0.0 {
                h.pop();
            }
            h.push(p);
        }
        h.pop();
    }
    h
}

/// The part of a convex polygon on the left of the line a → b (Sutherland–Hodgman, one plane).
pub fn clip_left(poly: &[DVec2], a: DVec2, b: DVec2) -> Vec<DVec2> {
    let side = |p: DVec2| (b - a).perp_dot(p - a);
    let mut out = Vec::new();
    for i in 0..poly.len() {
        let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
        let (sp, sq) = (side(p), side(q));
        if sp >= 0.0 {
            out.push(p);
        }
        if (sp >= 0.0) != (sq >= 0.0) {
            out.push(p + (q - p) * (sp / (sp - sq)));
        }
    }
    out
}

/// Unsigned area of a simple polygon.
pub fn poly_area(p: &[DVec2]) -> f64 {
    (0..p.len()).map(|i| p[i].perp_dot(p[(i + 1) % p.len()])).sum::<f64>().abs() * 0.5
}

/// Exact (f64) visible fraction of a rect light from `p` under a convex solid given by its
/// vertices, all strictly between `p`'s side and the light plane: the light rectangle minus the
/// convex hull of the vertices projected from `p` onto the light plane.
/// For an axis-aligned box given by its corners; the part of it within 1e-7 of the plane
/// through `p` parallel to the light is left out (rays cross it within ~1e-7 of `p`).
pub fn convex_visibility(lc: DVec3, u: DVec3, v: DVec3, corners: &[DVec3], p: DVec3) -> Option<f64> {
    let n = u.cross(v).normalize();
    let (uh, vh) = (u.normalize(), v.normalize());
    let hp = n.dot(p - lc);
    let (lo, hi) = (corners.iter().fold(DVec3::INFINITY, |a, &c| a.min(c)), corners.iter().fold(DVec3::NEG_INFINITY, |a, &c| a.max(c)));
    let box8: Vec<DVec3> = (0..8).map(|i| DVec3::new([lo.x, hi.x][i & 1], [lo.y, hi.y][(i >> 1) & 1], [lo.z, hi.z][i >> 2])).collect();
    // The box clipped to the half-space nearer the light than hp - δ.
    let cut = hp - 1e-7;
    let h = |e: DVec3| n.dot(e - lc);
    let mut verts: Vec<DVec3> = box8.iter().copied().filter(|&e| h(e) < cut).collect();
    for i in 0..8 {
        for k in 0..3 {
            let j = i ^ (1 << k);
            if j > i {
                let (a, b) = (box8[i], box8[j]);
                let (ha, hb) = (h(a), h(b));
                if (ha < cut) != (hb < cut) {
                    verts.push(a + (b - a) * ((cut - ha) / (hb - ha)));
                }
            }
        }
    }
    if verts.is_empty() {
        return Some(1.0);
    }
    let proj: Vec<DVec2> = verts
        .iter()
        .map(|&e| {
            let he = n.dot(e - lc);
            assert!(he > 0.0);
            let x = p + (e - p) * (hp / (hp - he));
            DVec2::new(uh.dot(x - lc), vh.dot(x - lc))
        })
        .collect();
    let hl = hull(proj);
    let (hu, hv) = (u.length() * 0.5, v.length() * 0.5);
    let mut rect = vec![DVec2::new(-hu, -hv), DVec2::new(hu, -hv), DVec2::new(hu, hv), DVec2::new(-hu, hv)];
    for i in 0..hl.len() {
        rect = clip_left(&rect, hl[i], hl[(i + 1) % hl.len()]);
        if rect.is_empty() {
            break;
        }
    }
    Some(1.0 - poly_area(&rect) / (4.0 * hu * hv))
}

// ---------------------------------------------------------------- a test glTF (loaders, fuzz)

pub fn base64(data: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in data.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// Triangle A (with normals), square B (indexed): the test's object-space geometry.
pub const TRI_A: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
pub const SQUARE_B: [[f32; 3]; 4] = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.0, 1.0, 1.0]];

/// Binary buffer: posA (36 B) | posB (48 B) | indices B u16 (12 B) | normals A (36 B) = 132 B.
pub fn gltf_buffer() -> Vec<u8> {
    let mut b = Vec::new();
    for p in TRI_A.iter().chain(SQUARE_B.iter()) {
        for c in p {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    for _ in 0..3 {
        for c in [0.0f32, 0.0, 1.0] {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    assert_eq!(b.len(), 132);
    b
}

/// glTF JSON: node 0 (translation) → node 1 (rotation 90° about Y, scale 2) → mesh 0 with a red
/// double-sided triangle, a blue single-sided square and a LINES primitive (skipped).
pub fn gltf_json(buffer_uri: Option<&str>) -> String {
    let uri = buffer_uri.map(|u| format!(r#""uri": "{u}", "#)).unwrap_or_default();
    let h = std::f32::consts::FRAC_1_SQRT_2;
    format!(
        r#"{{
  "asset": {{ "version": "2.0" }},
  "scene": 0,
  "scenes": [ {{ "nodes": [0] }} ],
  "nodes": [
    {{ "name": "parent", "translation": [1.0, 2.0, 3.0], "children": [1] }},
    {{ "name": "child", "rotation": [0.0, {h}, 0.0, {h}], "scale": [2.0, 2.0, 2.0], "mesh": 0 }}
  ],
  "meshes": [ {{ "name": "pair", "primitives": [
    {{ "attributes": {{ "POSITION": 0, "NORMAL": 3 }}, "material": 0 }},
    {{ "attributes": {{ "POSITION": 1 }}, "indices": 2, "material": 1 }},
    {{ "attributes": {{ "POSITION": 0 }}, "mode": 1 }}
  ] }} ],
  "materials": [
    {{ "name": "red", "pbrMetallicRoughness": {{ "baseColorFactor": [1.0, 0.0, 0.0, 1.0] }}, "doubleSided": true }},
    {{ "name": "blue", "pbrMetallicRoughness": {{ "baseColorFactor": [0.0, 0.0, 1.0, 1.0] }} }}
  ],
  "buffers": [ {{ {uri}"byteLength": 132 }} ],
  "bufferViews": [
    {{ "buffer": 0, "byteOffset": 0, "byteLength": 84 }},
    {{ "buffer": 0, "byteOffset": 84, "byteLength": 12 }},
    {{ "buffer": 0, "byteOffset": 96, "byteLength": 36 }}
  ],
  "accessors": [
    {{ "bufferView": 0, "byteOffset": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0] }},
    {{ "bufferView": 0, "byteOffset": 36, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0,0,1], "max": [1,1,1] }},
    {{ "bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR" }},
    {{ "bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC3" }}
  ]
}}"#
    )
}

pub fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

/// The 12 outward CCW triangles of a box whose vertex `i` is corner (i & 1, i >> 1 & 1,
/// i >> 2 & 1) of the unit cube (the bottom face is triangles 4 and 5).
pub const CUBE_FACES: [[u32; 3]; 12] =
    [[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4], [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]];

/// Closed box (outward CCW) as a mesh, optionally with its bottom face removed.
pub fn box_mesh(min: Vec3, max: Vec3, drop_bottom: bool) -> penumbra::scene::Mesh {
    let p: Vec<Vec3> = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 == 1 { max.x } else { min.x },
                if i & 2 == 2 { max.y } else { min.y },
                if i & 4 == 4 { max.z } else { min.z },
            )
        })
        .collect();
    let mut f: Vec<[u32; 3]> = CUBE_FACES.to_vec();
    if drop_bottom {
        f.drain(4..6);
    }
    penumbra::scene::Mesh::new("box", p, None, f, glam::Mat4::IDENTITY, material(true)).unwrap()
}

// ---------------------------------------------------------------- a textured quad (materials, fuzz)

/// The 2×2 texture's sRGB codes, row 0 = top row of the image.
pub const TEXELS: [[u8; 3]; 4] = [[200, 30, 30], [30, 200, 30], [30, 30, 200], [220, 220, 40]];

pub fn png_2x2() -> Vec<u8> {
    let img = image::RgbImage::from_fn(2, 2, |x, y| image::Rgb(TEXELS[(y * 2 + x) as usize]));
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png).unwrap();
    out
}

/// The quad [-1, 1]² at z = 0 facing +z, corners TL, TR, BR, BL; triangles TL-BL-BR, TL-BR-TR.
pub const QUAD: [[f32; 3]; 4] = [[-1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [-1.0, -1.0, 0.0]];
pub const QUAD_TRIS: [u16; 6] = [0, 3, 2, 0, 2, 1];

/// A glTF of [`QUAD`] with texture coordinates `uv` (corner order) and optionally `COLOR_0`;
/// its texture's image is `image` (a JSON image object), its sampler `wrap_gl` (the GL enum)
/// and `linear`; its buffer at `buffer_uri` (a file name or a data URI).
pub fn quad_gltf(
    uv: [[f32; 2]; 4],
    colors: Option<[[f32; 3]; 4]>,
    factor: [f32; 4],
    wrap_gl: u32,
    linear: bool,
    image: &str,
    buffer_uri: &str,
) -> (String, Vec<u8>) {
    let mut bin = Vec::new();
    for p in QUAD {
        p.iter().for_each(|c| bin.extend_from_slice(&c.to_le_bytes()));
    }
    for _ in 0..4 {
        [0f32, 0.0, 1.0].iter().for_each(|c| bin.extend_from_slice(&c.to_le_bytes()));
    }
    for t in uv {
        t.iter().for_each(|c| bin.extend_from_slice(&c.to_le_bytes()));
    }
    for c in colors.unwrap_or([[1.0; 3]; 4]) {
        c.iter().for_each(|c| bin.extend_from_slice(&c.to_le_bytes()));
    }
    QUAD_TRIS.iter().for_each(|i| bin.extend_from_slice(&i.to_le_bytes()));
    assert_eq!(bin.len(), 48 + 48 + 32 + 48 + 12);
    let color_attr = if colors.is_some() { r#", "COLOR_0": 3"# } else { "" };
    let filter = if linear { 9729 } else { 9728 };
    let json = format!(
        r#"{{
  "asset": {{ "version": "2.0" }},
  "scene": 0, "scenes": [ {{ "nodes": [0] }} ], "nodes": [ {{ "mesh": 0 }} ],
  "meshes": [ {{ "primitives": [ {{ "attributes": {{ "POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2{color_attr} }}, "indices": 4, "material": 0 }} ] }} ],
  "materials": [ {{ "pbrMetallicRoughness": {{ "baseColorFactor": {factor:?}, "baseColorTexture": {{ "index": 0 }} }} }} ],
  "textures": [ {{ "source": 0, "sampler": 0 }} ],
  "samplers": [ {{ "magFilter": {filter}, "minFilter": {filter}, "wrapS": {w}, "wrapT": {w} }} ],
  "images": [ {image} ],
  "buffers": [ {{ "uri": "{buffer_uri}", "byteLength": {len} }} ],
  "bufferViews": [
    {{ "buffer": 0, "byteOffset": 0, "byteLength": 96 }},
    {{ "buffer": 0, "byteOffset": 96, "byteLength": 32 }},
    {{ "buffer": 0, "byteOffset": 128, "byteLength": 48 }},
    {{ "buffer": 0, "byteOffset": 176, "byteLength": 12 }}
  ],
  "accessors": [
    {{ "bufferView": 0, "byteOffset": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1,-1,0], "max": [1,1,0] }},
    {{ "bufferView": 0, "byteOffset": 48, "componentType": 5126, "count": 4, "type": "VEC3" }},
    {{ "bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2" }},
    {{ "bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC3" }},
    {{ "bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR" }}
  ]
}}"#,
        w = wrap_gl,
        len = bin.len()
    );
    (json, bin)
}

/// A fresh, unique temp directory for one test (`tag` in its name; removed first if a
/// previous run left it).
pub fn temp_dir(tag: &str) -> std::path::PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!("penumbra-test-{}-{tag}-{}", std::process::id(), N.fetch_add(1, Ordering::Relaxed)));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An `n`² RGB light texture: a gradient across the light (red up, blue down along u) plus a
/// 2×2-texel checker of height `checker` in red (detail below a 128² box-filtered copy).
pub fn gradient_checker_texture(n: u32, checker: f32) -> penumbra::scene::LightTexture {
    let texels: Vec<Vec3> = (0..n * n)
        .map(|k| {
            let (x, y) = (k % n, k / n);
            let g = x as f32 / n as f32;
            let c = if (x / 2 + y / 2) % 2 == 0 { checker } else { 0.0 };
            Vec3::new(0.2 + g + c, 0.5, 1.2 - g)
        })
        .collect();
    penumbra::scene::LightTexture { width: n, height: n, texels }
}

/// The CPU's frame context (depth, tile bounds, adjacency) for `sc`, handed to `f`.
pub fn with_context<R>(sc: &penumbra::Scene, f: impl FnOnce(&penumbra::visibility::FrameContext) -> R) -> R {
    penumbra::visibility::FrameContext::with_cpu(sc, f)
}

/// A glTF instancing one box mesh (12 triangles) under `n` nodes on a grid over the ground.
pub fn instanced_gltf(n: usize) -> String {
    let mut bin = Vec::new();
    for i in 0..8 {
        [(i & 1) as f32, ((i >> 1) & 1) as f32, (i >> 2) as f32].iter().for_each(|c| bin.extend_from_slice(&c.to_le_bytes()));
    }
    CUBE_FACES.iter().flatten().for_each(|&i| bin.extend_from_slice(&(i as u16).to_le_bytes()));
    let side = (n as f64).sqrt().ceil() as usize;
    let nodes: Vec<String> = (0..n)
        .map(|i| {
            let (x, z) = ((i % side) as f64 / side as f64 * 2.0 - 1.0, (i / side) as f64 / side as f64 * 2.0 - 1.0);
            format!(r#"{{ "mesh": 0, "translation": [{x}, 1.5, {z}], "scale": [{s}, {s}, {s}] }}"#, s = 0.5 / side as f64)
        })
        .collect();
    let roots: Vec<String> = (0..n).map(|i| i.to_string()).collect();
    format!(
        r#"{{ "asset": {{ "version": "2.0" }}, "scene": 0, "scenes": [ {{ "nodes": [{}] }} ], "nodes": [{}],
  "meshes": [ {{ "primitives": [ {{ "attributes": {{ "POSITION": 0 }}, "indices": 1 }} ] }} ],
  "buffers": [ {{ "uri": "data:application/octet-stream;base64,{}", "byteLength": {} }} ],
  "bufferViews": [ {{ "buffer": 0, "byteOffset": 0, "byteLength": 96 }}, {{ "buffer": 0, "byteOffset": 96, "byteLength": 72 }} ],
  "accessors": [
    {{ "bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 1] }},
    {{ "bufferView": 1, "componentType": 5123, "count": 36, "type": "SCALAR" }} ] }}"#,
        roots.join(","),
        nodes.join(","),
        base64(&bin),
        bin.len()
    )
}
