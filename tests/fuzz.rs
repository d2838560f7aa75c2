//! Deterministic mutation fuzzing of every loader, in-process: takes small valid OBJ, MTL,
//! glTF (.gltf with a data-URI buffer, and .glb), TOML scene and PNG inputs, mutates them with a
//! seeded generator (byte flips, inserted tokens such as `nan`, `-1`, `1e39`, `4294967295`,
//! deletions, duplications, truncations, numbers replaced), and asserts that each of the
//! 11,250 inputs per run (a textured glTF among the seeds) gives an error or a valid scene — never a panic (caught with
//! `catch_unwind`) and never a hang (the test would not finish). Every 25th valid scene is also
//! rendered at 8×8 with `hard`, `ssv` and `rt:2` and its V-buffer checked to be finite in
//! [0, 1]. A failure prints the case number and the input (clipped), reproducible from the seed.
//! A second test takes topology and scale mutations (valence 1e5, 1e5 duplicated faces, 1e6
//! degenerate triangles, instancing ×1e4, 300 lights) and asserts each loads and renders
//! under a per-case deadline, with the smoothing's work counter linear in the corners.

mod common;

use glam::Mat4;
use penumbra::scene::obj::LoadedMesh;
use penumbra::scene::{Material, Mesh, VertexData};
use penumbra::{Method, RenderOptions};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// xorshift64*: the whole run is a function of [`SEED`].
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const SEED: u64 = 0x005E_ED0F_F022;

/// Tokens worth inserting: extremes, separators and keywords of the formats.
const TOKENS: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "1e39",
    "-1e39",
    "1e15",
    "1e-45",
    "-0",
    "0",
    "-1",
    "1",
    "2",
    "3",
    "255",
    "256",
    "65535",
    "65536",
    "2049",
    "16385",
    "4294967295",
    "4294967296",
    "99999999999999999999",
    "0.5",
    " ",
    "\n",
    "/",
    "//",
    "#",
    "\"",
    "'",
    "[",
    "]",
    "{",
    "}",
    ",",
    ":",
    "=",
    "\\",
    "\0",
    "\u{feff}",
    "é",
    "f ",
    "v ",
    "vn ",
    "vt ",
    "o ",
    "g ",
    "usemtl ",
    "mtllib ",
    "newmtl ",
    "Kd ",
    "Ns ",
    "d ",
    "true",
    "false",
    "null",
    "[]",
    "{}",
    "\"\"",
    "[[object]]\n",
    "[[light]]\n",
    "[camera]\n",
    "primitive = \"box\"\n",
    "kind = \"sphere\"\n",
    "radius = ",
    "segments = ",
    "texture = \"tex.png\"\n",
    "mesh = \"cube.obj\"\n",
    "\"accessors\"",
    "\"bufferView\"",
    "\"count\"",
    "\"byteOffset\"",
    "\"byteStride\"",
    "\"indices\"",
    "\"POSITION\"",
    "\"NORMAL\"",
    "\"mode\"",
    "\"children\"",
    "\"matrix\"",
    "\"scale\"",
    "\"sparse\"",
    "5120",
    "5121",
    "5123",
    "5125",
    "5126",
    "\"VEC3\"",
    "\"SCALAR\"",
    "\"MAT4\"",
];

/// 1 to 4 mutations of `seed`; half of them replace a number (keeping the structure, so that
/// many inputs get past the parser into the loaders' own checks).
fn mutate(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    let mut d = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let len = d.len();
        let at = rng.below(len + 1);
        let op = rng.below(16);
        let op = if op >= 8 {
            6
        } else if op == 7 && rng.below(3) > 0 {
            2
        } else {
            op
        };
        match op {
            0 if len > 0 => {
                let i = rng.below(len);
                d[i] = rng.next() as u8;
            }
            1 if len > 0 => {
                let i = rng.below(len);
                d[i] ^= 1 << rng.below(8);
            }
            2 | 3 => {
                let t = TOKENS[rng.below(TOKENS.len())].as_bytes();
                d.splice(at..at, t.iter().copied());
            }
            4 if len > 0 => {
                let n = 1 + rng.below(16);
                d.drain(at.min(len - 1)..(at + n).min(len));
            }
            5 if len > 0 => {
                let n = 1 + rng.below(64);
                let piece: Vec<u8> = d[at.min(len - 1)..(at + n).min(len)].to_vec();
                let to = rng.below(len + 1);
                d.splice(to..to, piece);
            }
            6 => {
                // Replace the number at or after `at` with a token.
                if let Some(s) = d[at..].iter().position(|b| b.is_ascii_digit()).map(|s| s + at) {
                    let e = d[s..]
                        .iter()
                        .position(|b| !(b.is_ascii_digit() || *b == b'.' || *b == b'e' || *b == b'-'))
                        .map_or(d.len(), |e| e + s);
                    let t = TOKENS[rng.below(23)].as_bytes();
                    d.splice(s..e, t.iter().copied());
                }
            }
            _ => d.truncate(at),
        }
    }
    d
}

fn show(input: &[u8]) -> String {
    let s = String::from_utf8_lossy(input);
    let s: String = s.chars().take(600).collect();
    format!("{s:?}")
}

/// Checks a successful mesh load the way a scene file uses it.
fn check_meshes(meshes: &[LoadedMesh]) -> Result<(), String> {
    for m in meshes {
        // Loaders guarantee in-range indices and finite positions; Mesh::new may still refuse a
        // coordinate beyond MAX_COORDINATE (an error, fine) but must not panic.
        let data = VertexData { uvs: m.uvs.clone(), colors: m.colors.clone() };
        let mat = Material { base_color_texture: m.texture.clone(), ..Material::default() };
        if let Ok(mesh) = Mesh::with_vertex_data(
            m.name.clone(),
            m.positions.clone(),
            m.normals.clone(),
            data,
            m.indices.clone(),
            Mat4::IDENTITY,
            mat,
            40.0,
        ) && mesh.has_varying_color()
        {
            // Every corner's colour, at the corners and the centre, is finite.
            for t in 0..mesh.indices.len() {
                for w in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0 / 3.0; 3]] {
                    if !mesh.albedo(t, w).is_finite() {
                        return Err(format!("mesh '{}': non-finite albedo", m.name));
                    }
                }
            }
        }
        if m.indices.iter().flatten().any(|&i| i as usize >= m.positions.len()) {
            return Err(format!("mesh '{}': index out of range accepted", m.name));
        }
    }
    Ok(())
}

fn check_scene(sc: &penumbra::Scene, render: bool) -> Result<(), String> {
    sc.validate().map_err(|e| format!("loaded scene does not validate: {e}"))?;
    if render {
        let mut sc = sc.clone();
        sc.camera.width = 8;
        sc.camera.height = 8;
        for m in ["hard", "ssv", "rt:2", "sm@64", "pcss@64"] {
            let opts = RenderOptions { method: Method::parse(m).unwrap(), ..Default::default() };
            // An error is fine (a clear refusal); a frame must hold V in [0, 1].
            if let Ok(f) = penumbra::render(&sc, &opts)
                && !f.vbuffers.iter().flatten().all(|v| v.is_finite() && v.min_element() >= 0.0 && v.max_element() <= 1.0)
            {
                return Err(format!("{m}: V-buffer outside [0, 1]"));
            }
        }
    }
    Ok(())
}

use common::{base64, glb, gltf_buffer, gltf_json};

const CUBE_OBJ: &str = "mtllib cube.mtl\no cube\nv -0.5 0 -0.5 1 0 0\nv 0.5 0 -0.5 0 1 0\nv 0.5 1 -0.5 0 0 1\nv -0.5 1 -0.5 1 1 1\nv -0.5 0 0.5 1 0 0\nv 0.5 0 0.5 0 1 0\nv 0.5 1 0.5 0 0 1\nv -0.5 1 0.5 1 1 1\nvn 0 0 1\nvt 0 0\nvt 1 1\nusemtl red\nf 1 4 3 2\nf 5 6 7 8\nf 1 5 8 4\ng side\nf 2 3 7 6\nf 4 8 7 3\nf 1/1 2/2 6/1 5/2\n";
const CUBE_MTL: &str = "# material\nnewmtl red\nKa 0.1 0.1 0.1\nKd 0.8 0.1 0.1\nmap_Kd tex.png\nKs 0.5 0.5 0.5\nNs 32\nd 1.0\nillum 2\nnewmtl blue\nKd 0 0 1\n";
const SCENE: &str = "ambient = [0.04, 0.04, 0.04]\nbackground = [0, 0, 0]\n[camera]\neye = [0, 3, 4.5]\ntarget = [0, 0.4, 0]\nfov_y = 40\nwidth = 16\nheight = 16\nnear = 0.01\n[[light]]\nkind = \"rect\"\ncenter = [0.5, 3, 0.5]\nu = [1, 0, 0]\nv = [0, 0, 1]\nintensity = 1\ntexture = \"tex.png\"\n[[light]]\nkind = \"sphere\"\ncenter = [-1, 2, 0]\nradius = 0.2\ncolor = [1, 0.5, 0.25]\n[[object]]\nprimitive = \"plane\"\nsize = [6, 6]\ncasts_shadow = false\n[[object]]\nprimitive = \"sphere\"\nradius = 0.4\nsegments = 8\nrings = 4\ntranslate = [0.2, 0.5, 0]\n[[object]]\nmesh = \"cube.obj\"\nscale = 0.5\nrotate = [0, 30, 0]\n[[object]]\nprimitive = \"torus\"\nradius = 0.5\ntube_radius = 0.1\nsegments = 6\nrings = 3\n";

fn png_seed() -> Vec<u8> {
    let img = image::RgbImage::from_fn(5, 3, |x, y| image::Rgb([(x * 50) as u8, (y * 80) as u8, 200]));
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png).unwrap();
    out
}

/// CRC-32 (ISO 3309, as PNG uses).
fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// Recomputes every chunk CRC of a (mutated) PNG, so the decoder gets past its checksums.
fn fix_png_crcs(d: &mut [u8]) {
    let mut i = 8;
    while i + 12 <= d.len() {
        let n = u32::from_be_bytes([d[i], d[i + 1], d[i + 2], d[i + 3]]) as usize;
        let Some(end) = (i + 8).checked_add(n).filter(|&e| e + 4 <= d.len()) else { break };
        let c = crc32(&d[i + 4..end]);
        d[end..end + 4].copy_from_slice(&c.to_be_bytes());
        i = end + 4;
    }
}

fn fuzz_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("penumbra-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("cube.obj"), CUBE_OBJ).unwrap();
    std::fs::write(d.join("cube.mtl"), CUBE_MTL).unwrap();
    std::fs::write(d.join("tex.png"), png_seed()).unwrap();
    d
}

#[derive(Clone, Copy, Debug)]
enum Format {
    Obj,
    Mtl,
    Gltf,
    Glb,
    Toml,
    Png,
}

/// One input: `Ok` when it loaded or was refused with an error, `Err` on a broken promise
/// (a panic, or a loaded value that is not valid).
fn run_one(format: Format, input: &[u8], dir: &Path, render: bool) -> Result<bool, String> {
    let name = Path::new("fuzz.input");
    let out = catch_unwind(AssertUnwindSafe(|| -> Result<bool, String> {
        match format {
            Format::Obj => {
                let mtl = CUBE_MTL.as_bytes().to_vec();
                match penumbra::scene::obj::parse_obj(name, input, &|p| Ok(if is_png(p) { png_seed() } else { mtl.clone() })) {
                    Ok(m) => check_meshes(&m).map(|_| true),
                    Err(e) => clip_ok(&e),
                }
            }
            Format::Mtl => {
                let input = input.to_vec();
                match penumbra::scene::obj::parse_obj(name, CUBE_OBJ.as_bytes(), &|p| {
                    Ok(if is_png(p) { png_seed() } else { input.clone() })
                }) {
                    Ok(m) => check_meshes(&m).map(|_| true),
                    Err(e) => clip_ok(&e),
                }
            }
            Format::Gltf | Format::Glb => match penumbra::scene::gltf::parse_gltf(name, input, None) {
                Ok(m) => check_meshes(&m).map(|_| true),
                Err(e) => clip_ok(&e),
            },
            Format::Toml => {
                let text = String::from_utf8_lossy(input);
                match penumbra::scene::file::parse_scene(&text, dir, name) {
                    Ok(sc) => check_scene(&sc, render).map(|_| true),
                    Err(e) => clip_ok(&e),
                }
            }
            Format::Png => match penumbra::scene::file::decode_light_texture(name, input) {
                Ok(t) => {
                    if t.texels.len() != (t.width * t.height) as usize || !t.texels.iter().all(|c| c.is_finite()) {
                        return Err("inconsistent texture".into());
                    }
                    Ok(true)
                }
                Err(e) => clip_ok(&e),
            },
        }
    }));
    match out {
        Ok(r) => r,
        Err(p) => Err(format!(
            "panic: {}",
            p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default()
        )),
    }
}

/// A texture file name (the OBJ loader reads textures through the same callback as MTLs).
fn is_png(p: &Path) -> bool {
    p.extension().is_some_and(|e| e == "png")
}

/// An error is fine when it names the input and stays short.
fn clip_ok(e: &penumbra::Error) -> Result<bool, String> {
    let s = e.to_string();
    if !s.contains("fuzz.input") {
        return Err(format!("error without the file name: {s}"));
    }
    if s.len() > 4000 {
        return Err(format!("error of {} bytes", s.len()));
    }
    Ok(false)
}

/// A quad with texture coordinates, vertex colours and a base colour texture, buffer and
/// image in data URIs.
fn textured_gltf() -> String {
    let image = format!(r#"{{ "uri": "data:image/png;base64,{}" }}"#, base64(&common::png_2x2()));
    let (json, bin) = common::quad_gltf(common::QUAD.map(|p| [p[0], p[1]]), Some([[0.5; 3]; 4]), [1.0; 4], 33648, true, &image, "BUF");
    json.replace("BUF", &format!("data:application/octet-stream;base64,{}", base64(&bin)))
}

#[test]
fn mutated_inputs_give_an_error_or_a_valid_scene_never_a_panic() {
    let dir = fuzz_dir();
    let bin = gltf_buffer();
    let data_uri = format!("data:application/octet-stream;base64,{}", base64(&bin));
    let seeds: Vec<(Format, Vec<u8>, usize)> = vec![
        (Format::Obj, CUBE_OBJ.as_bytes().to_vec(), 3000),
        (Format::Mtl, CUBE_MTL.as_bytes().to_vec(), 1500),
        (Format::Gltf, gltf_json(Some(&data_uri)).into_bytes(), 1250),
        (Format::Glb, glb(&gltf_json(None), &bin), 750),
        (Format::Gltf, textured_gltf().into_bytes(), 750),
        (Format::Toml, SCENE.as_bytes().to_vec(), 2500),
        (Format::Png, png_seed(), 1500),
    ];
    // The seeds themselves load.
    for (f, s, _) in &seeds {
        assert_eq!(run_one(*f, s, &dir, true), Ok(true), "{f:?} seed must load");
    }
    let mut rng = Rng(SEED);
    let (mut total, mut loaded, mut failures) = (0usize, 0usize, Vec::new());
    for (f, seed, n) in &seeds {
        let mut ok_here = 0;
        for case in 0..*n {
            let mut input = mutate(&mut rng, seed);
            if matches!(f, Format::Png) && case % 2 == 0 {
                fix_png_crcs(&mut input);
            }
            total += 1;
            let render = matches!(f, Format::Toml) && ok_here % 25 == 0;
            match run_one(*f, &input, &dir, render) {
                Ok(true) => {
                    loaded += 1;
                    ok_here += 1;
                }
                Ok(false) => {}
                Err(e) => failures.push(format!("{f:?} case {case}: {e}\n  input: {}", show(&input))),
            }
        }
        eprintln!("{f:?}: {n} inputs, {ok_here} loaded");
    }
    eprintln!("{total} inputs, {loaded} loaded, {} failures", failures.len());
    assert!(total >= 10_000);
    assert!(loaded > total / 20, "the mutations should leave many inputs loadable ({loaded})");
    assert!(
        failures.is_empty(),
        "{} of {total} inputs broke a promise:\n{}",
        failures.len(),
        failures.iter().take(8).cloned().collect::<Vec<_>>().join("\n")
    );
}

/// A value spanning what a scene may hold: sign × 10^[-30, 15] (MAX_COORDINATE is 1e15), or
/// a small integer, or zero.
fn extreme(rng: &mut Rng) -> f32 {
    let sign = if rng.below(2) == 0 { 1.0 } else { -1.0 };
    match rng.below(6) {
        0 => 0.0,
        1 => sign * rng.below(5) as f32,
        _ => sign * 10f32.powf(rng.below(45001) as f32 / 1000.0 - 30.0),
    }
}

fn extreme3(rng: &mut Rng) -> [f32; 3] {
    [extreme(rng), extreme(rng), extreme(rng)]
}

/// Geometry kernels on extreme inputs: pass 2's exact edge coverage (rect and disk light) stays
/// finite in [0, 1]; the reference's shadow-ray origin is strictly on the light's side of the
/// receiver's plane (checked in f64) whenever the inputs are in the accepted coordinate range.
#[test]
fn geometry_kernels_hold_on_extreme_values() {
    use penumbra::coverage::{disk_edge_coverage, rect_edge_coverage};
    use penumbra::reference::rt::offset_ray_origin_verified;
    let mut rng = Rng(SEED ^ 0xC0FFEE);
    let (mut checked, mut f32_bad, mut moderate_cases, mut near_cases) = (0, 0, 0, 0);
    for case in 0..20_000 {
        // Light half-sizes over the range the scene model accepts (edges of 1e-12 to 2e15; a
        // product of half-sizes that underflows f32, below ~1e-38, made the f32 kernel NaN).
        let size = |rng: &mut Rng| 10f32.powf(rng.below(27001) as f32 / 1000.0 - 12.0);
        let (hu, hv) = (size(&mut rng), size(&mut rng));
        let (p, e0, e1) = (extreme3(&mut rng), extreme3(&mut rng), extreme3(&mut rng));
        let s = if rng.below(2) == 0 { 1.0 } else { -1.0 };
        let in01 = |c: f64| c.is_finite() && (0.0..=1.0).contains(&c);
        let cd = rect_edge_coverage(hu as f64, hv as f64, p.map(f64::from), e0.map(f64::from), e1.map(f64::from), s as f64);
        assert!(in01(cd), "case {case}: f64 rect coverage {cd} for {hu} {hv} {p:?} {e0:?} {e1:?} {s}");
        let dd = disk_edge_coverage(hu as f64, p.map(f64::from), e0.map(f64::from), e1.map(f64::from), s as f64);
        assert!(in01(dd), "case {case}: f64 disk coverage {dd} for {hu} {p:?} {e0:?} {e1:?} {s}");
        // f32 (what pass 2 runs): products of coordinates near 1e15 overflow f32; count them
        // over the whole range, require none where every magnitude is at most 1e6.
        let c = rect_edge_coverage(hu, hv, p, e0, e1, s) as f64;
        let d = disk_edge_coverage(hu, p, e0, e1, s) as f64;
        // Scale-free range: every coordinate within 1e6 light half-sizes of the light centre,
        // whatever the light's size (1e-12 to 1e15: the f32 kernels rescale large inputs,
        // `penumbra::coverage::rescale`), must hold in f32. (Beyond, a tiny light next to a
        // far edge endpoint spans more than f32's range in the degree-5 terms; pass 2 takes
        // receivers beyond FAR_LIGHT_SIZES of the light in f64.)
        let size = hu.min(hv);
        let near = [p, e0, e1].iter().flatten().all(|x| x.abs() <= 1e6 * size);
        let moderate = near || ([p, e0, e1].iter().flatten().all(|x| x.abs() <= 1e6) && hu.max(hv) <= 1e6);
        if !(in01(c) && in01(d)) {
            f32_bad += 1;
            assert!(!moderate, "case {case}: f32 coverage {c} / {d} for {hu} {hv} {p:?} {e0:?} {e1:?} {s}");
        }
        moderate_cases += moderate as usize;
        near_cases += near as usize;

        // A receiver triangle and a point on it, within MAX_COORDINATE.
        let lim = penumbra::scene::MAX_COORDINATE;
        let clamp = |v: [f32; 3]| glam::Vec3::from_array(v).clamp(glam::Vec3::splat(-lim), glam::Vec3::splat(lim));
        let (a, b, c3) = (clamp(extreme3(&mut rng)), clamp(extreme3(&mut rng)), clamp(extreme3(&mut rng)));
        let n64 = (b.as_dvec3() - a.as_dvec3()).cross(c3.as_dvec3() - a.as_dvec3());
        let n = n64.normalize().as_vec3();
        // Slivers up to an aspect of ~1e8 (twice the area over the longest edge squared
        // >= 1e-8); beyond, the plane of the f32 triangle is not defined even in f64.
        let longest = [b - a, c3 - b, a - c3].iter().map(|e| e.as_dvec3().length_squared()).fold(0.0, f64::max);
        if !n.is_finite() || n == glam::Vec3::ZERO || n64.length() < 1e-8 * longest {
            continue;
        }
        let (u, v) = (rng.below(1000) as f64 / 1000.0, rng.below(1000) as f64 / 1000.0);
        let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
        let p64 = a.as_dvec3() + (b.as_dvec3() - a.as_dvec3()) * u + (c3.as_dvec3() - a.as_dvec3()) * v;
        let p32 = p64.as_vec3();
        let err = p32.abs() * f32::EPSILON + glam::Vec3::splat(f32::MIN_POSITIVE);
        let w = if rng.below(2) == 0 { n } else { -n };
        let o = offset_ray_origin_verified(p32, err, n, w, [a, b, c3]);
        let side = n64.dot(o.as_dvec3() - a.as_dvec3()) * n64.dot(w.as_dvec3());
        assert!(o.is_finite() && side > 0.0, "case {case}: origin {o} not on the light's side of {a} {b} {c3} (p {p32}, w {w})");
        // And it moved by a few error boxes at most (the offset is |n|·err along n, doubled
        // at most a few times by the f64 check, plus one rounding step per component).
        let moved = (o - p32).abs();
        let scale = p32.abs().max(a.abs()).max_element() * f32::EPSILON;
        let bound = glam::Vec3::splat((err.element_sum() + scale) * 64.0) + glam::Vec3::splat(1e-30);
        assert!(moved.cmple(bound).all(), "case {case}: moved {moved} for error {err}: p {p32} o {o} tri {a} {b} {c3} n {n} w {w}");
        checked += 1;
    }
    eprintln!(
        "coverage: {f32_bad} of 20000 f32 evaluations outside [0, 1] (none within 1e6 light sizes, none with all \
         magnitudes <= 1e6), {moderate_cases} such cases, {near_cases} within 1e6 light sizes"
    );
    assert!(checked > 5_000 && moderate_cases > 1_000 && near_cases > 200, "{checked} {moderate_cases} {near_cases}");
}

/// The quad scene's camera, light and ground (16×16), with `objects` and `lights` appended.
fn topology_scene(objects: &str, lights: &str) -> String {
    format!(
        "ambient = [0.05, 0.05, 0.05]\n[camera]\neye = [0.0, 3.0, 4.5]\ntarget = [0.0, 0.3, 0.0]\nfov_y = 40.0\nwidth = 16\nheight = 16\n\
         {lights}[[object]]\nname = \"ground\"\nprimitive = \"plane\"\nsize = [8.0, 8.0]\ncasts_shadow = false\n{objects}"
    )
}

const ONE_LIGHT: &str = "[[light]]\nkind = \"rect\"\ncenter = [0.0, 3.0, 0.0]\nu = [1.0, 0.0, 0.0]\nv = [0.0, 0.0, 1.0]\n";

/// An OBJ fan of `n` triangles around (0, 1.5, 0), rim radius 0.5 at height `1.5 + h`: planar
/// for `h = 0` (one face normal), a cone apex otherwise (n distinct normals).
fn fan_obj(n: usize, h: f32) -> String {
    let mut s = String::from("v 0 1.5 0\n");
    for k in 0..n {
        let a = k as f32 / n as f32 * std::f32::consts::TAU;
        s += &format!("v {} {} {}\n", 0.5 * a.cos(), 1.5 + h, -0.5 * a.sin());
    }
    for k in 0..n {
        s += &format!("f 1 {} {}\n", 2 + k, 2 + (k + 1) % n);
    }
    s
}

/// Topology and scale mutations real files have (issue 20): a vertex of valence 1e5 (planar
/// and as a cone apex), 1e5 copies of one face, 1e6 degenerate triangles, one mesh instanced
/// 1e4 times by glTF nodes, 300 lights (a third of them textured). Each scene is loaded and
/// rendered with `hard`, `ssv`, `rt:2`, `sm@64` and `pcss@64` at 8² on its own thread (the fans' shadow-ray BVH
/// also built over all their triangles), under a deadline of 300 s per case, 60 s for the fans:
/// generous for a loaded CI machine (each takes a few seconds on the 2-core VM), so only a hang
/// or a return of the quadratic costs fails it. The V-buffers must be
/// finite in [0, 1]; the smoothing of every loaded mesh must stay within
/// [`penumbra::scene::weld::SMALL_VALENCE`] crease comparisons per corner (a counter, not a
/// timer: the per-corner definition makes 1e10 on the busy vertices).
#[test]
fn topology_mutations_finish_within_a_deadline() {
    use penumbra::scene::weld;
    let dir = common::temp_dir("fuzz-topology");
    std::fs::write(dir.join("tex.png"), png_seed()).unwrap();
    let n = 100_000;
    let mut lights = String::new();
    for k in 0..300 {
        let a = k as f32 / 300.0 * std::f32::consts::TAU;
        lights += &format!(
            "[[light]]\nkind = \"rect\"\ncenter = [{}, 3.0, {}]\nu = [0.2, 0.0, 0.0]\nv = [0.0, 0.0, 0.2]\nintensity = 0.01\n{}",
            2.0 * a.cos(),
            2.0 * a.sin(),
            if k % 3 == 0 { "texture = \"tex.png\"\n" } else { "" }
        );
    }
    let dup = format!("v -0.4 1.5 -0.4\nv 0.4 1.5 -0.4\nv 0 1.5 0.4\n{}", "f 1 3 2\n".repeat(n));
    let degenerate = format!(
        "v -0.4 1.5 -0.4\nv 0 1.5 0\nv 0.4 1.5 0.4\nv 0.4 1.5 -0.4\nv -0.4 1.5 0.4\n{}f 1 5 3\nf 1 3 4\n",
        "f 1 2 3\n".repeat(1_000_000)
    );
    let mesh = |f: &str| format!("[[object]]\nmesh = \"{f}\"\n");
    let quad = "[[object]]\nprimitive = \"quad\"\nsize = [0.8, 0.8]\ntranslate = [0.0, 1.5, 0.0]\n";
    // The fans: a few seconds on the 2-core VM (the BVH of 1e5 triangles sharing an apex took
    // 20-50 s with obvhs' PLOC, now built by binned SAH); 60 s fits a loaded CI machine and
    // catches a hang. A return to PLOC for such input is caught by tests/bvh_tree.rs (the
    // builder chosen), not by this deadline.
    let (fan_deadline, deadline) = (Duration::from_secs(60), Duration::from_secs(300));
    let cases: Vec<(&str, Option<(&str, String)>, String, Duration)> = vec![
        ("valence 1e5 (planar fan)", Some(("fan.obj", fan_obj(n, 0.0))), topology_scene(&mesh("fan.obj"), ONE_LIGHT), fan_deadline),
        ("valence 1e5 (cone apex)", Some(("cone.obj", fan_obj(n, -0.3))), topology_scene(&mesh("cone.obj"), ONE_LIGHT), fan_deadline),
        ("1e5 duplicated faces", Some(("dup.obj", dup)), topology_scene(&mesh("dup.obj"), ONE_LIGHT), deadline),
        ("1e6 degenerate triangles", Some(("degenerate.obj", degenerate)), topology_scene(&mesh("degenerate.obj"), ONE_LIGHT), deadline),
        ("instancing x1e4", Some(("inst.gltf", common::instanced_gltf(10_000))), topology_scene(&mesh("inst.gltf"), ONE_LIGHT), deadline),
        ("300 lights", None, topology_scene(quad, &lights), deadline),
    ];
    let mut failures = Vec::new();
    for (what, file, toml, deadline) in cases {
        if let Some((name, text)) = &file {
            std::fs::write(dir.join(name), text).unwrap();
        }
        let path = dir.join("scene.toml");
        std::fs::write(&path, toml).unwrap();
        let fan = what.starts_with("valence");
        let (tx, rx) = std::sync::mpsc::channel();
        let start = std::time::Instant::now();
        std::thread::spawn(move || {
            let r = catch_unwind(AssertUnwindSafe(|| -> Result<(), String> {
                let sc = penumbra::scene::file::load_scene(&path).map_err(|e| format!("refused: {e}"))?;
                for m in sc.meshes.iter() {
                    let s = weld::smooth_normals_split(&m.positions, &m.indices, weld::DEFAULT_CREASE_DEG);
                    let corners = 3 * m.indices.len() as u64;
                    if s.work > weld::SMALL_VALENCE as u64 * corners {
                        return Err(format!("mesh '{}': {} crease comparisons for {corners} corners", m.name, s.work));
                    }
                }
                check_scene(&sc, true)?;
                if fan {
                    // The shadow-ray BVH over all 1e5 triangles, as rt:N and ssv-dc:N build it
                    // (the 8² renders above may not trace them all).
                    let bvh = penumbra::reference::rt::build(&sc);
                    if bvh.triangles != 100_000 {
                        return Err(format!("the BVH holds {} of the fan's 100000 triangles", bvh.triangles));
                    }
                }
                Ok(())
            }));
            let _ = tx.send(r.unwrap_or_else(|_| Err("panic".into())));
        });
        let answer = rx.recv_timeout(deadline);
        eprintln!("{what}: {:.1} s", start.elapsed().as_secs_f64());
        match answer {
            Ok(Ok(())) => {}
            Ok(Err(e)) => failures.push(format!("{what}: {e}")),
            Err(_) => failures.push(format!("{what}: no answer within {} s (a hang)", deadline.as_secs())),
        }
        if let Some((name, _)) = &file {
            let _ = std::fs::remove_file(dir.join(name));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
