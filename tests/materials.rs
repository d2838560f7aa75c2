//! Surface colour from files: glTF `baseColorFactor` × `baseColorTexture` (its `TEXCOORD_n`,
//! sampler wrap modes and filter, sRGB) × `COLOR_0`, and OBJ `Kd` × `map_Kd` × vertex colours.
//!
//! Each test writes its own small file (a quad facing the camera with a 2×2 texture, or vertex
//! colours), renders it lit by ambient light alone (ambient 1, the one light at intensity 0
//! behind the camera: the image is the albedo), and checks every pixel against an oracle that
//! computes, in f64 from the camera's definition, where the pixel's centre ray meets the quad,
//! its texture coordinate, and the texture's value there by the glTF sampler definitions.

mod common;

use glam::{DVec2, DVec3, Vec3};
use penumbra::pipeline::{Method, RenderOptions, render};
use penumbra::scene::file::load_scene;
use std::path::Path;

use common::{QUAD, TEXELS, asset, png_2x2, temp_dir};

/// [`common::quad_gltf`] with its buffer in `quad.bin`.
fn quad_gltf(
    uv: [[f32; 2]; 4],
    colors: Option<[[f32; 3]; 4]>,
    factor: [f32; 4],
    wrap: Wrap,
    linear: bool,
    image: &str,
) -> (String, Vec<u8>) {
    common::quad_gltf(uv, colors, factor, wrap.gl(), linear, image, "quad.bin")
}

fn srgb(c: u8) -> f64 {
    let s = c as f64 / 255.0;
    if s <= 0.04045 { s / 12.92 } else { ((s + 0.055) / 1.055).powf(2.4) }
}

/// Linear colour of texel (i, j) of [`TEXELS`].
fn texel(i: usize, j: usize) -> DVec3 {
    let c = TEXELS[j * 2 + i];
    DVec3::new(srgb(c[0]), srgb(c[1]), srgb(c[2]))
}

#[derive(Clone, Copy, PartialEq)]
enum Wrap {
    Repeat,
    Clamp,
    Mirror,
}

impl Wrap {
    fn gl(self) -> u32 {
        match self {
            Wrap::Repeat => 10497,
            Wrap::Clamp => 33071,
            Wrap::Mirror => 33648,
        }
    }
    /// The glTF / OpenGL definition of the wrap of integer texel index `i` of 2.
    fn index(self, i: i64) -> usize {
        match self {
            Wrap::Repeat => i.rem_euclid(2) as usize,
            Wrap::Clamp => i.clamp(0, 1) as usize,
            Wrap::Mirror => [0, 1, 1, 0][i.rem_euclid(4) as usize],
        }
    }
}

/// The sampler's value at `uv` (OpenGL's NEAREST / LINEAR on a 2×2 image).
fn sample(uv: DVec2, wrap: Wrap, linear: bool) -> DVec3 {
    if !linear {
        return texel(wrap.index((uv.x * 2.0).floor() as i64), wrap.index((uv.y * 2.0).floor() as i64));
    }
    let (x, y) = (uv.x * 2.0 - 0.5, uv.y * 2.0 - 0.5);
    let (i, j) = (x.floor() as i64, y.floor() as i64);
    let (fx, fy) = (x - x.floor(), y - y.floor());
    let t = |a: i64, b: i64| texel(wrap.index(a), wrap.index(b));
    (t(i, j) * (1.0 - fx) + t(i + 1, j) * fx) * (1.0 - fy) + (t(i, j + 1) * (1.0 - fx) + t(i + 1, j + 1) * fx) * fy
}

/// Image side, camera at (0, 0, 3) looking at the origin, 60° vertical field of view.
const SIDE: u32 = 64;
const EYE_Z: f64 = 3.0;
const FOV: f64 = 60.0;

fn scene_toml(mesh: &str, extra: &str) -> String {
    format!(
        r#"ambient = [1.0, 1.0, 1.0]
background = [0.0, 0.0, 0.0]
[camera]
eye = [0.0, 0.0, {EYE_Z}]
target = [0.0, 0.0, 0.0]
fov_y = {FOV}
width = {SIDE}
height = {SIDE}
[[light]]
kind = "sphere"
center = [0.0, 0.0, 10.0]
radius = 0.1
intensity = 0.0
[[object]]
mesh = "{mesh}"
casts_shadow = false
{extra}
"#
    )
}

/// Where pixel (x, y)'s centre ray meets the plane z = 0, in f64 (pixel (0, 0) top-left).
fn hit(x: u32, y: u32) -> DVec2 {
    let t = (FOV.to_radians() * 0.5).tan();
    let sx = (2.0 * (x as f64 + 0.5) / SIDE as f64 - 1.0) * t;
    let sy = (1.0 - 2.0 * (y as f64 + 0.5) / SIDE as f64) * t;
    DVec2::new(sx, sy) * EYE_Z
}

/// Renders `scene` (a file in `dir`) and compares every pixel whose hit point is on the quad
/// [-1, 1]² (farther than `margin` from its border and from `avoid`) with `want(point)`.
/// Returns the number of pixels checked and the largest difference.
fn check(dir: &Path, toml: &str, margin: f64, avoid: &dyn Fn(DVec2) -> bool, want: &dyn Fn(DVec2) -> DVec3) -> (usize, f64) {
    let path = dir.join("scene.toml");
    std::fs::write(&path, toml).unwrap();
    let scene = load_scene(&path).unwrap_or_else(|e| panic!("{e}"));
    let frame = render(&scene, &RenderOptions { method: Method::Hard, ..Default::default() }).unwrap();
    let (mut n, mut worst) = (0, 0.0f64);
    for y in 0..SIDE {
        for x in 0..SIDE {
            let p = hit(x, y);
            let got = frame.color[(y * SIDE + x) as usize].as_dvec3();
            if p.abs().max_element() > 1.0 + margin {
                assert_eq!(got, DVec3::ZERO, "pixel ({x}, {y}) off the quad is background");
                continue;
            }
            if p.abs().max_element() > 1.0 - margin || avoid(p) {
                continue;
            }
            let d = (got - want(p)).abs().max_element();
            worst = worst.max(d);
            n += 1;
        }
    }
    (n, worst)
}

/// The per-corner values `c` (corner order TL, TR, BR, BL) interpolated at quad point `p`
/// linearly within p's triangle (TL-BL-BR below the diagonal y = -x, TL-BR-TR above), in f64.
fn quad_interpolate(c: [DVec3; 4], p: DVec2) -> DVec3 {
    let q = QUAD.map(|v| DVec2::new(v[0] as f64, v[1] as f64));
    let tri = if p.y < -p.x { [0, 3, 2] } else { [0, 2, 1] };
    let (a, b, cc) = (q[tri[0]], q[tri[1]], q[tri[2]]);
    let area = (b - a).perp_dot(cc - a);
    let wa = (b - p).perp_dot(cc - p) / area;
    let wb = (cc - p).perp_dot(a - p) / area;
    c[tri[0]] * wa + c[tri[1]] * wb + c[tri[2]] * (1.0 - wa - wb)
}

/// Texture coordinate of quad point `p` when the corners TL, BR have `lo`, `hi`.
fn uv_at(p: DVec2, lo: f64, hi: f64) -> DVec2 {
    let s = DVec2::new((p.x + 1.0) * 0.5, (1.0 - p.y) * 0.5);
    DVec2::splat(lo) + s * (hi - lo)
}

fn corner_uvs(lo: f32, hi: f32) -> [[f32; 2]; 4] {
    [[lo, lo], [hi, lo], [hi, hi], [lo, hi]]
}

/// Pixels this close (in texture coordinates scaled to texels) to a texel border are skipped
/// by the nearest-filter checks: the f32 interpolation of the texture coordinate (relative
/// error ~1e-6) may round them to the other texel.
fn near_texel_border(uv: DVec2) -> bool {
    let f = |c: f64| {
        let x = c * 2.0;
        (x - x.round()).abs() < 1e-3
    };
    f(uv.x) || f(uv.y)
}

/// Bilinear checks: colour error bound. The texture coordinate comes from f32 barycentric
/// weights of an f32 receiver point (relative error a few 1e-7 over a quad of size 2, so
/// ~1e-6 in uv), the bilinear slope is at most 2 texels per unit × the largest texel
/// difference (< 1): ~4e-6, plus f32 rounding of the blend itself; 2e-5 leaves 4× slack.
const LINEAR_TOL: f64 = 2e-5;

#[test]
fn gltf_texture_nearest_shows_each_texel_in_its_quadrant() {
    let dir = temp_dir("nearest");
    std::fs::write(dir.join("tex.png"), png_2x2()).unwrap();
    let (json, bin) = quad_gltf(corner_uvs(0.0, 1.0), None, [1.0; 4], Wrap::Clamp, false, r#"{ "uri": "tex.png" }"#);
    std::fs::write(dir.join("quad.gltf"), json).unwrap();
    std::fs::write(dir.join("quad.bin"), bin).unwrap();
    // uv (0, 0) is the image's top-left: texel (0, 0) in the quad's top-left quadrant.
    let (n, worst) = check(&dir, &scene_toml("quad.gltf", ""), 0.02, &|p| near_texel_border(uv_at(p, 0.0, 1.0)), &|p| {
        sample(uv_at(p, 0.0, 1.0), Wrap::Clamp, false)
    });
    assert!(n > 1200, "{n} pixels checked");
    // Nearest: the texel value itself (one f32 sRGB-table value × factor 1 × ambient 1).
    assert!(worst < 1e-6, "worst {worst}");
}

#[test]
fn gltf_texture_bilinear_and_wrap_modes_follow_the_sampler_definitions() {
    for (wrap, lo, hi) in [(Wrap::Clamp, -0.5f32, 1.5f32), (Wrap::Repeat, 0.0, 2.0), (Wrap::Mirror, -1.0, 1.5)] {
        for linear in [false, true] {
            let dir = temp_dir("wrap");
            // The image inline, as a data URI.
            let image = format!(r#"{{ "uri": "data:image/png;base64,{}" }}"#, common::base64(&png_2x2()));
            let (json, bin) = quad_gltf(corner_uvs(lo, hi), None, [0.5, 1.0, 0.25, 1.0], wrap, linear, &image);
            std::fs::write(dir.join("quad.gltf"), json).unwrap();
            std::fs::write(dir.join("quad.bin"), bin).unwrap();
            let uv = |p| uv_at(p, lo as f64, hi as f64);
            let avoid = |p| !linear && near_texel_border(uv(p));
            let (n, worst) =
                check(&dir, &scene_toml("quad.gltf", ""), 0.02, &avoid, &|p| sample(uv(p), wrap, linear) * DVec3::new(0.5, 1.0, 0.25));
            let tol = if linear { LINEAR_TOL } else { 1e-6 };
            assert!(n > 1000, "{n}");
            assert!(worst < tol, "wrap {:?} linear {linear}: worst {worst}", wrap.gl());
        }
    }
}

#[test]
fn glb_image_in_a_buffer_view_and_vertex_colours() {
    let dir = temp_dir("glb");
    let colors = [[1.0, 0.2, 0.2], [0.2, 1.0, 0.2], [0.2, 0.2, 1.0], [1.0, 1.0, 1.0]];
    // The glTF's buffer plus the PNG appended as buffer view 4.
    let (json, mut bin) = quad_gltf(corner_uvs(0.0, 1.0), Some(colors), [1.0; 4], Wrap::Clamp, true, "IMAGE");
    let png = png_2x2();
    let offset = bin.len();
    bin.extend_from_slice(&png);
    let json = json
        .replace(r#""uri": "quad.bin", "#, "")
        .replace(&format!(r#""byteLength": {offset} }}"#), &format!(r#""byteLength": {} }}"#, bin.len()))
        .replace("IMAGE", r#"{ "bufferView": 4, "mimeType": "image/png" }"#)
        .replace(
            r#"{ "buffer": 0, "byteOffset": 176, "byteLength": 12 }"#,
            &format!(
                r#"{{ "buffer": 0, "byteOffset": 176, "byteLength": 12 }}, {{ "buffer": 0, "byteOffset": {offset}, "byteLength": {} }}"#,
                png.len()
            ),
        );
    std::fs::write(dir.join("quad.glb"), common::glb(&json, &bin)).unwrap();
    // Colour at p: the interpolated vertex colour times the bilinear texture.
    let c = colors.map(|c| DVec3::from_array(c.map(|v| v as f64)));
    let (n, worst) = check(&dir, &scene_toml("quad.glb", ""), 0.02, &|_| false, &|p| {
        quad_interpolate(c, p) * sample(uv_at(p, 0.0, 1.0), Wrap::Clamp, true)
    });
    assert!(n > 1200, "{n}");
    assert!(worst < LINEAR_TOL, "worst {worst}");
    // `textures = false`: the file's factor alone (1), no texture, no vertex colours.
    let (_, worst) = check(&dir, &scene_toml("quad.glb", "textures = false"), 0.02, &|_| false, &|_| DVec3::ONE);
    assert!(worst < 1e-6, "textures = false: worst {worst}");
}

#[test]
fn obj_map_kd_flips_v_and_vertex_colours_multiply() {
    let dir = temp_dir("obj");
    std::fs::write(dir.join("tex.png"), png_2x2()).unwrap();
    std::fs::write(dir.join("quad.mtl"), "newmtl m\nKd 0.5 0.5 1.0\nmap_Kd -bm 1 tex.png\n").unwrap();
    // vt (0, 1) at the top-left corner: OBJ's v points up the image.
    let obj = "mtllib quad.mtl\n\
               v -1 1 0 1 1 1\nv 1 1 0 1 1 1\nv 1 -1 0 1 1 1\nv -1 -1 0 1 1 1\n\
               vt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nvn 0 0 1\n\
               usemtl m\nf 1/1/1 4/4/1 3/3/1\nf 1/1/1 3/3/1 2/2/1\n";
    std::fs::write(dir.join("quad.obj"), obj).unwrap();
    let kd = DVec3::new(0.5, 0.5, 1.0);
    let (n, worst) = check(&dir, &scene_toml("quad.obj", ""), 0.02, &|_| false, &|p| kd * sample(uv_at(p, 0.0, 1.0), Wrap::Repeat, true));
    assert!(n > 1200, "{n}");
    assert!(worst < LINEAR_TOL, "worst {worst}");
    // Vertex colours (`v x y z r g b`), no texture: interpolated over each triangle.
    let obj = "v -1 1 0 1 0 0\nv 1 1 0 0 1 0\nv 1 -1 0 0 0 1\nv -1 -1 0 1 1 1\nvn 0 0 1\nf 1//1 4//1 3//1\nf 1//1 3//1 2//1\n";
    std::fs::write(dir.join("vc.obj"), obj).unwrap();
    let c = [DVec3::X, DVec3::Y, DVec3::Z, DVec3::ONE];
    let (n, worst) = check(&dir, &scene_toml("vc.obj", ""), 0.02, &|_| false, &|p| quad_interpolate(c, p) * 0.8);
    assert!(n > 1200, "{n}");
    // The default colour 0.8 × the interpolated vertex colour; f32 weights of a rounded point.
    assert!(worst < LINEAR_TOL, "worst {worst}");
}

#[test]
fn broken_or_missing_textures_fall_back_to_the_colour_and_bad_coordinates_are_errors() {
    // A missing image file and undecodable bytes: a warning, the factor alone.
    for image in [r#"{ "uri": "missing.png" }"#, r#"{ "uri": "data:image/png;base64,bm90IGEgcG5n" }"#] {
        let dir = temp_dir("broken");
        let (json, bin) = quad_gltf(corner_uvs(0.0, 1.0), None, [0.25, 0.5, 0.75, 1.0], Wrap::Repeat, true, image);
        std::fs::write(dir.join("quad.gltf"), json).unwrap();
        std::fs::write(dir.join("quad.bin"), bin).unwrap();
        let (n, worst) = check(&dir, &scene_toml("quad.gltf", ""), 0.02, &|_| false, &|_| DVec3::new(0.25, 0.5, 0.75));
        assert!(n > 1200 && worst < 1e-6, "{image}: worst {worst}");
    }
    // A NaN texture coordinate: an error naming the file and what is wrong.
    let dir = temp_dir("nan");
    std::fs::write(dir.join("tex.png"), png_2x2()).unwrap();
    let (json, mut bin) = quad_gltf(corner_uvs(0.0, 1.0), None, [1.0; 4], Wrap::Repeat, true, r#"{ "uri": "tex.png" }"#);
    bin[96..100].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(dir.join("quad.gltf"), json).unwrap();
    std::fs::write(dir.join("quad.bin"), bin).unwrap();
    std::fs::write(dir.join("scene.toml"), scene_toml("quad.gltf", "")).unwrap();
    let e = load_scene(&dir.join("scene.toml")).unwrap_err().to_string();
    assert!(e.contains("quad.gltf") && e.contains("texture coordinate 0"), "{e}");
    // Mesh-file keys on a primitive are errors, not silently ignored.
    let toml = scene_toml("x", "").replace(r#"mesh = "x""#, r#"primitive = "sphere""#) + "crease_angle = 30\n";
    std::fs::write(dir.join("prim.toml"), toml).unwrap();
    let e = load_scene(&dir.join("prim.toml")).unwrap_err().to_string();
    assert!(e.contains("crease_angle") && e.contains("primitives"), "{e}");
}

#[test]
fn textured_frames_are_identical_on_one_thread_and_many_and_the_plan_says_so() {
    let dir = temp_dir("det");
    std::fs::write(dir.join("tex.png"), png_2x2()).unwrap();
    let (json, bin) = quad_gltf(corner_uvs(0.0, 3.0), Some([[1.0, 0.5, 0.5]; 4]), [1.0; 4], Wrap::Mirror, true, r#"{ "uri": "tex.png" }"#);
    std::fs::write(dir.join("quad.gltf"), json).unwrap();
    std::fs::write(dir.join("quad.bin"), bin).unwrap();
    // Lit this time (the light in front, casting from a sphere onto the quad: every stage).
    let toml = scene_toml("quad.gltf", "")
        .replace("center = [0.0, 0.0, 10.0]", "center = [0.3, 0.2, 2.0]")
        .replace("intensity = 0.0", "intensity = 1.0")
        + "[[object]]\nprimitive = \"sphere\"\nradius = 0.3\ntranslate = [0.0, 0.0, 0.6]\n";
    std::fs::write(dir.join("scene.toml"), toml).unwrap();
    let scene = load_scene(&dir.join("scene.toml")).unwrap();
    let opts = RenderOptions::default();
    let a = render(&scene, &RenderOptions { sequential: true, ..opts.clone() }).unwrap();
    let b = render(&scene, &opts).unwrap();
    let bits = |c: &[Vec3]| c.iter().map(|v| v.to_array().map(f32::to_bits)).collect::<Vec<_>>();
    assert!(bits(&a.color) == bits(&b.color), "1 thread vs N");
    let plan = penumbra::pipeline::plan(&scene, &opts);
    assert!(plan.stages.iter().any(|(s, d)| s == "albedo" && d.contains("1 texture")), "{:?}", plan.stages);
    let plain = penumbra::scene::file::default_scene();
    let plan = penumbra::pipeline::plan(&plain, &opts);
    assert!(!plan.stages.iter().any(|(s, _)| s == "albedo"), "{:?}", plan.stages);
    assert!(plan.left_out.iter().any(|l| l.starts_with("albedo buffer")), "{:?}", plan.left_out);
}

/// The third-party glTF assets (where present): every mesh gets its texture, and the rendered
/// object is coloured by it (the mean colour of its pixels is far from the untextured grey
/// and the pixels vary). What each looks like is in the closing note of issue 12.
#[test]
fn khronos_assets_render_with_their_textures_if_present() {
    let cases = [
        ("khronos-duck/Duck.glb", 1, "fit = 1.0"),
        ("khronos-fox/Fox.glb", 1, "fit = 1.6\nrotate = [0.0, 90.0, 0.0]"),
        ("khronos-flighthelmet/FlightHelmet.gltf", 6, "fit = 1.0"),
    ];
    for (file, textured, extra) in cases {
        let Some(path) = asset("textured glTF asset", file) else { continue };
        let dir = temp_dir("asset");
        let toml = scene_toml(&path.display().to_string(), extra)
            .replace("eye = [0.0, 0.0, 3.0]", "eye = [0.0, 0.5, 1.8]")
            .replace(&format!("width = {SIDE}"), "width = 128")
            .replace(&format!("height = {SIDE}"), "height = 128")
            .replace("target = [0.0, 0.0, 0.0]", "target = [0.0, 0.5, 0.0]");
        std::fs::write(dir.join("scene.toml"), toml).unwrap();
        let scene = load_scene(&dir.join("scene.toml")).unwrap_or_else(|e| panic!("{e}"));
        let with_tex = scene.meshes.iter().filter(|m| m.material.base_color_texture.is_some() && !m.uvs.is_empty()).count();
        assert!(with_tex >= textured, "{file}: {with_tex} textured meshes");
        let frame = render(&scene, &RenderOptions { method: Method::Hard, ..Default::default() }).unwrap();
        let px: Vec<Vec3> = frame.color.iter().zip(&frame.receiver).filter(|(_, r)| **r).map(|(c, _)| *c).collect();
        assert!(px.len() > 250, "{file}: {} pixels", px.len());
        let mean = px.iter().copied().sum::<Vec3>() / px.len() as f32;
        let var = px.iter().map(|c| (*c - mean).length_squared()).sum::<f32>() / px.len() as f32;
        eprintln!("{file}: {} textured meshes, mean colour {mean}, std {}", with_tex, var.sqrt());
        // Untextured, every pixel would be 0.8 grey × the file's factor (ambient light only).
        assert!(var.sqrt() > 0.03, "{file}: colours do not vary (std {})", var.sqrt());
        assert!((mean - Vec3::splat(0.8)).abs().max_element() > 0.1, "{file}: mean colour {mean} is the untextured grey");
    }
}

/// A 1-texel black-and-white checker of `n`² texels, as a PNG.
fn checker_png(n: u32) -> Vec<u8> {
    let img = image::RgbImage::from_fn(n, n, |x, y| image::Rgb(if (x + y) % 2 == 0 { [0; 3] } else { [255; 3] }));
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png).unwrap();
    out
}

/// Minification: a 256² one-texel checker on the quad (≈ 37 pixels across, ≈ 7 texels per
/// pixel, level of detail ≈ 2.8). With the default sampler (mipmaps) every pixel is the mean of
/// black and white in linear light as the pyramid stores it — 0.5 encoded to 8-bit sRGB (code
/// 188) and decoded, 0.50289 — to f32 rounding of the blend; with `minFilter: LINEAR` (the
/// file asks for no mipmaps) the same pixels alias, each a bilinear sample somewhere between
/// black and white.
#[test]
fn minified_textures_are_filtered_by_their_mip_pyramid() {
    let mean = srgb(188);
    for mipmaps in [true, false] {
        let dir = temp_dir("mip");
        std::fs::write(dir.join("checker.png"), checker_png(256)).unwrap();
        let (json, bin) = quad_gltf(corner_uvs(0.0, 1.0), None, [1.0; 4], Wrap::Repeat, true, r#"{ "uri": "checker.png" }"#);
        // quad_gltf writes minFilter = magFilter (LINEAR); without it glTF leaves the choice to
        // the renderer, and this one mipmaps.
        let json = if mipmaps { json.replace(r#""minFilter": 9729, "#, "") } else { json };
        std::fs::write(dir.join("quad.gltf"), json).unwrap();
        std::fs::write(dir.join("quad.bin"), bin).unwrap();
        let (n, worst) = check(&dir, &scene_toml("quad.gltf", ""), 0.02, &|_| false, &|_| DVec3::splat(mean));
        assert!(n > 1200, "{n}");
        if mipmaps {
            assert!(worst < 1e-6, "mipmapped: worst {worst}");
        } else {
            assert!(worst > 0.2, "without mipmaps the checker should alias (worst {worst})");
        }
    }
}
