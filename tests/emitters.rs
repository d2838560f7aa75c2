//! Visible emitters (issue 12): rect and sphere lights drawn into the image against an f64 ray
//! oracle computed here from the camera alone; occlusion both ways; one-sided rects; textured
//! and video lights against the texel placement of the rt sampler and of the coverage code;
//! `visible = false`; thread-count and plan checks; `--aa`.
//!
//! Tolerances: a pixel that the oracle puts on the light must equal the light's radiance
//! exactly (the renderer writes `emission() × texel` into it, no arithmetic after). The only
//! pixels left out are those whose oracle hit lies within `EDGE` of the rect's border (in the
//! light's `s, t` units, where the rect is `[-½, ½]²`) or whose ray passes within `EDGE·r` of
//! the sphere's silhouette: there the renderer's ray (the same pixel centre, computed through
//! the rasterizer's affine pixel mapping, f64) and the oracle's (the textbook NDC formula, f64)
//! may round to different sides; they differ by ~1e-15 relative, `EDGE` = 1e-9 is a million
//! times that. Each test counts the pixels so left out and requires it to be tiny.

#[path = "common/skip.rs"]
mod skip;
use glam::{DVec3, Mat4, Vec3};
use penumbra::pipeline::{Frame, FrameParams};
use penumbra::scene::{Camera, Light, LightShape, LightTexture, Material, Mesh, Scene, VideoTexture};
use penumbra::{RenderOptions, Renderer};
use std::sync::Arc;

const EDGE: f64 = 1e-9;

/// The pixel-centre ray of the camera, from its definition (pinhole, vertical fov, pixel (0,0)
/// top-left, centres at +½), in f64: origin and a direction whose component along the view
/// direction is 1 (so the ray parameter is the view depth).
fn oracle_ray(c: &Camera, x: u32, y: u32) -> (DVec3, DVec3) {
    let eye = c.eye.as_dvec3();
    let f = (c.target.as_dvec3() - eye).normalize();
    let r = f.cross(c.up.as_dvec3()).normalize();
    let u = r.cross(f);
    let ty = ((c.fov_y as f64).to_radians() * 0.5).tan();
    let tx = ty * c.width as f64 / c.height as f64;
    let nx = (x as f64 + 0.5) / c.width as f64 * 2.0 - 1.0;
    let ny = 1.0 - (y as f64 + 0.5) / c.height as f64 * 2.0;
    (eye, f + r * (nx * tx) + u * (ny * ty))
}

/// What the oracle ray sees of a light.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Seen {
    Miss,
    /// Too close to the border to call (left out).
    Border,
    /// Hit at view depth `t`, light coordinates `(s, t)` for rects.
    Hit(f64, f64, f64),
}

fn oracle_light(l: &Light, (o, d): (DVec3, DVec3)) -> Seen {
    let c = l.center.as_dvec3();
    match l.shape {
        LightShape::Rect { u, v } => {
            let (u, v) = (u.as_dvec3(), v.as_dvec3());
            let n = u.cross(v);
            if d.dot(n) >= 0.0 {
                return Seen::Miss; // seen from behind (or edge-on)
            }
            let t = (c - o).dot(n) / d.dot(n);
            if t <= 0.0 {
                return Seen::Miss;
            }
            let q = o + d * t - c;
            let (s, tt) = (q.dot(u) / u.length_squared(), q.dot(v) / v.length_squared());
            let m = s.abs().max(tt.abs());
            if (m - 0.5).abs() < EDGE {
                Seen::Border
            } else if m < 0.5 {
                Seen::Hit(t, s, tt)
            } else {
                Seen::Miss
            }
        }
        LightShape::Sphere { radius } => {
            let r = radius as f64;
            let dn = d.normalize();
            let oc = c - o;
            let along = oc.dot(dn);
            let dist = (oc - dn * along).length();
            if (dist - r).abs() < EDGE * r {
                Seen::Border
            } else if dist < r && along > 0.0 {
                let t_len = along - (r * r - dist * dist).sqrt();
                Seen::Hit(t_len / d.length(), 0.0, 0.0)
            } else {
                Seen::Miss
            }
        }
    }
}

fn render(sc: &Scene, time: f64) -> Frame {
    let r = Renderer::new(sc).unwrap();
    r.render(&FrameParams { time, ..r.params() }, &RenderOptions::default()).unwrap()
}

fn hidden(sc: &Scene) -> Scene {
    let mut s = sc.clone();
    for l in &mut s.lights {
        l.visible = false;
    }
    s
}

fn camera(w: u32, h: u32) -> Camera {
    Camera { eye: Vec3::new(0.13, 1.07, 6.0), target: Vec3::new(0.0, 1.0, 0.0), up: Vec3::Y, fov_y: 40.0, width: w, height: h, near: 0.01 }
}

fn bits(v: &[Vec3]) -> Vec<[u32; 3]> {
    v.iter().map(|c| c.to_array().map(f32::to_bits)).collect()
}

/// A rect light facing the camera (u × v = X × Y = +Z, towards the eye), tinted.
fn front_rect(center: Vec3, w: f32, h: f32) -> Light {
    let mut l = Light::rect(center, Vec3::new(w, 0.0, 0.0), Vec3::new(0.0, h, 0.0));
    l.color = Vec3::new(1.0, 0.6, 0.3);
    l.intensity = 1.7;
    l
}

/// A small mesh far outside the view (a scene needs none, but the shading and shadow stages
/// then run as usual).
fn far_away() -> Mesh {
    let (p, n, i) = penumbra::scene::primitives::sphere(0.1, 8, 4);
    Mesh::new("far", p, Some(n), i, Mat4::from_translation(Vec3::new(0.0, -50.0, 0.0)), Material::default()).unwrap()
}

fn scene(meshes: Vec<Mesh>, lights: Vec<Light>, w: u32, h: u32) -> Scene {
    Scene { meshes: meshes.into(), camera: camera(w, h), lights, ambient: Vec3::splat(0.05), background: Vec3::new(0.02, 0.03, 0.1) }
}

/// Expected image: per pixel the nearest light the oracle ray hits in front of `surface_t` (the
/// oracle's depth of the geometry, ∞ for none), else the hidden image's pixel; `None` where a
/// light border (or a `surface_t` of None, "too close to call") leaves the pixel out.
fn expected(
    sc: &Scene,
    base: &[Vec3],
    surface_t: impl Fn(u32, u32) -> Option<f64>,
    radiance: impl Fn(usize, f64, f64) -> Vec3,
) -> Vec<Option<Vec3>> {
    let c = &sc.camera;
    let mut out = Vec::with_capacity(base.len());
    for y in 0..c.height {
        for x in 0..c.width {
            let ray = oracle_ray(c, x, y);
            let mut best: Option<(f64, Vec3)> = None;
            let mut unsure = false;
            for (i, l) in sc.lights.iter().enumerate() {
                match oracle_light(l, ray) {
                    Seen::Border => unsure = true,
                    Seen::Hit(t, s, tt) if best.is_none_or(|b| t < b.0) => best = Some((t, radiance(i, s, tt))),
                    _ => {}
                }
            }
            let k = (y * c.width + x) as usize;
            out.push(match (best, surface_t(x, y)) {
                _ if unsure => None,
                (_, None) => None,
                (Some((t, e)), Some(st)) if t < st => Some(e),
                _ => Some(base[k]),
            });
        }
    }
    out
}

/// Compares `got` with `want` bit for bit where it is decided; returns (compared, left out).
fn check(got: &[Vec3], want: &[Option<Vec3>], sc: &Scene, what: &str) -> (usize, usize) {
    let w = sc.camera.width as usize;
    let (mut n, mut out) = (0, 0);
    for (k, (g, e)) in got.iter().zip(want).enumerate() {
        match e {
            None => {
                eprintln!("{what}: pixel ({}, {}) left out", k % w, k / w);
                out += 1
            }
            Some(e) => {
                assert_eq!(
                    g.to_array().map(f32::to_bits),
                    e.to_array().map(f32::to_bits),
                    "{what}: pixel ({}, {}): got {g}, want {e}",
                    k % w,
                    k / w
                );
                n += 1;
            }
        }
    }
    (n, out)
}

#[test]
fn rect_and_sphere_lights_over_background_match_an_f64_ray_oracle() {
    let rect = front_rect(Vec3::new(-0.61, 1.33, 0.2), 1.3, 0.9);
    let mut sphere = Light::sphere(Vec3::new(0.87, 0.71, -0.4), 0.55);
    sphere.color = Vec3::new(0.2, 0.9, 0.4);
    sphere.intensity = 2.5;
    // A second rect, tilted, partly behind the sphere (depth order between lights).
    let mut tilted = Light::rect(Vec3::new(1.1, 0.9, -1.5), Vec3::new(1.2, 0.3, 0.0), Vec3::new(-0.18, 0.72, 0.3));
    // Its emitting side u × v must face the eye (+z): swap u and v if it does not.
    if let LightShape::Rect { u, v } = tilted.shape {
        let n = u.cross(v);
        if n.z < 0.0 {
            tilted.shape = LightShape::Rect { u: v, v: u };
        }
    }
    tilted.color = Vec3::new(0.5, 0.5, 1.0);
    let sc = scene(vec![far_away()], vec![rect, sphere, tilted], 160, 120);
    let frame = render(&sc, 0.0);
    assert!(frame.receiver.iter().all(|&r| !r), "nothing but the lights in view");
    let base = render(&hidden(&sc), 0.0).color;
    assert!(base.iter().all(|&c| c == sc.background), "hidden: background only");
    let want = expected(&sc, &base, |_, _| Some(f64::INFINITY), |i, _, _| sc.lights[i].emission());
    let (n, out) = check(&frame.color, &want, &sc, "lights over background");
    let per_light: Vec<usize> = sc.lights.iter().map(|l| frame.color.iter().filter(|&&c| c == l.emission()).count()).collect();
    assert!(per_light.iter().all(|&k| k > 50), "each light covers pixels: {per_light:?}");
    assert_eq!(frame.stats.emitter_pixels, per_light.iter().sum::<usize>() as u64);
    assert!(out <= 3, "{out} pixels left out at borders (of {n} compared)");
}

/// A wall `x ∈ [x0, x1], y ∈ [0, 2]` in the plane `z = 0`, facing the eye.
fn wall(x0: f32, x1: f32) -> Mesh {
    let p = vec![Vec3::new(x0, 0.0, 0.0), Vec3::new(x1, 0.0, 0.0), Vec3::new(x1, 2.0, 0.0), Vec3::new(x0, 2.0, 0.0)];
    Mesh::new("wall", p, None, vec![[0, 1, 2], [0, 2, 3]], Mat4::IDENTITY, Material::default()).unwrap()
}

/// The oracle's view depth of the wall for pixel (x, y): ∞ off the wall, None within `margin`
/// (world units) of its border, where the rasterizer's f32 edge functions may decide otherwise.
fn wall_t(c: &Camera, (x0, x1): (f64, f64), margin: f64, x: u32, y: u32) -> Option<f64> {
    let (o, d) = oracle_ray(c, x, y);
    let t = -o.z / d.z;
    let p = o + d * t;
    let dist = (p.x - x0).min(x1 - p.x).min(p.y).min(2.0 - p.y);
    if dist.abs() < margin {
        None
    } else if dist > 0.0 && t > 0.0 {
        Some(t)
    } else {
        Some(f64::INFINITY)
    }
}

#[test]
fn geometry_hides_a_light_behind_it_and_a_light_hides_geometry_behind_it() {
    let (x0, x1) = (-1.37, 0.41);
    // Behind the wall (z = -1), sticking out to its right; in front of it (z = +1), over its
    // left border.
    let behind = front_rect(Vec3::new(0.3, 1.1, -1.0), 1.6, 0.8);
    let mut before = Light::sphere(Vec3::new(-1.2, 0.6, 1.0), 0.45);
    before.color = Vec3::new(0.9, 0.9, 0.2);
    let sc = scene(vec![wall(x0, x1)], vec![behind, before], 160, 120);
    let frame = render(&sc, 0.0);
    let base = render(&hidden(&sc), 0.0).color;
    // Pixel footprint at the wall: about 6·2·tan(20°)/120 = 0.036; the rasterizer's f32 edge
    // functions (values up to ~1e2 pixels, 6e-8 relative) place an edge to ~1e-5 of a pixel.
    // 2e-5 world units (6e-4 of a pixel, 60 times that) leaves out only pixels whose centre is
    // that close to an edge of the wall.
    let wt = |x, y| wall_t(&sc.camera, (x0 as f64, x1 as f64), 2e-5, x, y);
    let want = expected(&sc, &base, wt, |i, _, _| sc.lights[i].emission());
    let (n, out) = check(&frame.color, &want, &sc, "occlusion");
    assert!(out <= 3, "{out} pixels left out (of {n})");
    // Every case happened: the rect over background, the rect hidden by the wall, the sphere
    // over the wall and over background.
    let c = &sc.camera;
    let mut cases = [0usize; 4];
    for y in 0..c.height {
        for x in 0..c.width {
            let ray = oracle_ray(c, x, y);
            let on_wall = wt(x, y).is_some_and(|t| t.is_finite());
            match (oracle_light(&sc.lights[0], ray), oracle_light(&sc.lights[1], ray)) {
                (Seen::Hit(..), _) if on_wall => cases[1] += 1,
                (Seen::Hit(..), _) => cases[0] += 1,
                (_, Seen::Hit(..)) if on_wall => cases[2] += 1,
                (_, Seen::Hit(..)) => cases[3] += 1,
                _ => {}
            }
        }
    }
    assert!(cases.iter().all(|&k| k > 50), "cases (rect over bg, rect behind wall, sphere over wall, sphere over bg): {cases:?}");
    let hidden_by_wall = (0..frame.color.len()).filter(|&k| frame.receiver[k] && frame.color[k] == base[k]).count();
    assert!(hidden_by_wall > 1000, "wall pixels keep their colour where no light is in front: {hidden_by_wall}");
}

#[test]
fn a_rect_light_is_not_drawn_from_behind() {
    let front = front_rect(Vec3::new(-0.3, 1.2, 0.0), 1.2, 0.8);
    let LightShape::Rect { u, v } = front.shape else { unreachable!() };
    let back = Light { shape: LightShape::Rect { u: v, v: u }, ..front.clone() };
    let drawn = render(&scene(vec![far_away()], vec![front], 96, 72), 0.0);
    assert!(drawn.stats.emitter_pixels > 200, "from the front it is drawn: {}", drawn.stats.emitter_pixels);
    let sc = scene(vec![far_away()], vec![back], 96, 72);
    let f = render(&sc, 0.0);
    assert_eq!(f.stats.emitter_pixels, 0, "from behind, nothing is drawn");
    assert_eq!(bits(&f.color), bits(&render(&hidden(&sc), 0.0).color), "from behind: the image of the hidden light");
}

/// Four distinct texel colours of a 2×2 texture (`texels[j·2 + i]`).
const QUAD: [Vec3; 4] = [Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 1.0, 0.5)];

/// Where the rt sampler puts texel `k` of a 2×2 texture on `light`: the signs of `(s, t)` of its
/// sample point when only texel k is lit (all its samples then land in that texel).
fn rt_quadrant(light: &Light, k: usize) -> (bool, bool) {
    use penumbra::reference::sampling::LightSampler;
    let mut l = light.clone();
    let mut texels = vec![Vec3::ZERO; 4];
    texels[k] = Vec3::ONE;
    l.texture = Some(Arc::new(LightTexture { width: 2, height: 2, texels }));
    let LightShape::Rect { u, v } = l.shape else { unreachable!() };
    let mut quadrant = None;
    for (a, b) in [(0.1, 0.1), (0.5, 0.5), (0.9, 0.3)] {
        let (p, _) = LightSampler::new(&l).sample(Vec3::new(0.0, 0.0, 10.0), a, b);
        let q = p - l.center;
        let st = (q.dot(u) > 0.0, q.dot(v) > 0.0);
        assert!(quadrant.is_none_or(|x| x == st), "texel {k}: the rt samples stay in one quadrant");
        quadrant = Some(st);
    }
    quadrant.unwrap()
}

/// Where the coverage code puts texel `k`: the quadrant `(sx, sy)` whose corner triangle (the
/// region of the edge `(sx·hu, 0) → (0, sy·hv)`) covers half of texel k's radiance, in the
/// coverage code's light frame (x along û, y along v̂).
fn coverage_quadrant(hu: f64, hv: f64, k: usize) -> (bool, bool) {
    use penumbra::coverage::texture::coverage_2d_textured;
    let mut texels = vec![Vec3::ZERO; 4];
    texels[k] = Vec3::ONE;
    let tex = LightTexture { width: 2, height: 2, texels };
    let mut found = Vec::new();
    for (sx, sy) in [(false, false), (true, false), (false, true), (true, true)] {
        let (ax, by) = (if sx { hu } else { -hu }, if sy { hv } else { -hv });
        // The edge from a to b with a × b > 0 (counter-clockwise about the centre).
        let (a, b) = if ax * by > 0.0 { ([ax, 0.0], [0.0, by]) } else { ([0.0, by], [ax, 0.0]) };
        let c = coverage_2d_textured(hu, hv, a, b, &tex)[0];
        assert!(c.abs() < 1e-9 || (c - 0.5).abs() < 1e-9, "texel {k}, quadrant {sx} {sy}: coverage {c} is 0 or 1/2");
        if c > 0.25 {
            found.push((sx, sy));
        }
    }
    assert_eq!(found.len(), 1, "texel {k}: exactly one quadrant holds it: {found:?}");
    found[0]
}

#[test]
fn a_textured_light_shows_its_texels_where_the_shadow_code_puts_them() {
    let mut light = front_rect(Vec3::new(-0.21, 1.13, 0.0), 2.2, 1.5);
    light.texture = Some(Arc::new(LightTexture { width: 2, height: 2, texels: QUAD.to_vec() }));
    let LightShape::Rect { u, v } = light.shape else { unreachable!() };
    let quadrants: Vec<(bool, bool)> = (0..4).map(|k| rt_quadrant(&light, k)).collect();
    for (k, &q) in quadrants.iter().enumerate() {
        assert_eq!(
            q,
            coverage_quadrant(u.length() as f64 * 0.5, v.length() as f64 * 0.5, k),
            "texel {k}: rt sampler and coverage code agree"
        );
    }
    let sc = scene(vec![far_away()], vec![light.clone()], 128, 96);
    let frame = render(&sc, 0.0);
    let c = &sc.camera;
    let (mut seen, mut out) = ([0usize; 4], 0);
    for y in 0..c.height {
        for x in 0..c.width {
            let got = frame.color[(y * c.width + x) as usize];
            match oracle_light(&light, oracle_ray(c, x, y)) {
                Seen::Hit(_, s, t) if s.abs() > EDGE && t.abs() > EDGE => {
                    let k = quadrants.iter().position(|&q| q == (s > 0.0, t > 0.0)).unwrap();
                    assert_eq!(got, light.emission() * QUAD[k], "pixel ({x}, {y}), s = {s:.3}, t = {t:.3}: texel {k}");
                    seen[k] += 1;
                }
                Seen::Miss => assert_eq!(got, sc.background, "pixel ({x}, {y}) off the light"),
                _ => out += 1,
            }
        }
    }
    assert!(seen.iter().all(|&n| n > 200), "every texel seen: {seen:?}");
    assert!(out <= 3, "{out} pixels left out");
}

#[test]
fn a_video_light_shows_the_frame_at_the_frame_time() {
    let frame = |c: Vec3| Arc::new(LightTexture { width: 1, height: 1, texels: vec![c] });
    let mut light = front_rect(Vec3::new(0.0, 1.0, 0.0), 1.0, 1.0);
    let (red, green) = (Vec3::new(0.9, 0.1, 0.0), Vec3::new(0.0, 0.8, 0.2));
    light.video = Some(VideoTexture { frames: vec![frame(red), frame(green)], fps: 2.0 });
    let sc = scene(vec![far_away()], vec![light.clone()], 64, 48);
    let centre = (24 * 64 + 32) as usize;
    assert!(matches!(oracle_light(&light, oracle_ray(&sc.camera, 32, 24)), Seen::Hit(..)), "the centre pixel sees the light");
    for (time, c) in [(0.2, red), (0.7, green), (1.2, red)] {
        let f = render(&sc, time);
        assert_eq!(f.color[centre], light.emission() * c, "t = {time} s");
        let n = f.color.iter().filter(|&&p| p == light.emission() * c).count() as u64;
        assert_eq!(n, f.stats.emitter_pixels, "t = {time} s: every light pixel shows that frame");
    }
}

const FILE_SCENE: &str = r#"
ambient = [0.05, 0.05, 0.05]
[camera]
eye = [0.3, 1.0, 5.0]
target = [0.0, 1.2, 0.0]
width = 96
height = 72
[[light]]
kind = "rect"
center = [0.2, 2.3, 0.0]
u = [1.0, 0.0, 0.0]
v = [0.0, 0.0, 0.8]    # u x v = -Y: emits down, seen from below by the eye
intensity = 2.0
VISIBLE
[[light]]
kind = "sphere"
center = [-1.4, 1.6, -0.5]
radius = 0.3
[[object]]
primitive = "plane"
size = 8.0
casts_shadow = false
[[object]]
primitive = "box"
size = 0.6
translate = [0.2, 0.5, 0.0]
"#;

fn file_scene(visible: &str) -> penumbra::Result<Scene> {
    let text = FILE_SCENE.replace("VISIBLE", visible);
    penumbra::scene::file::parse_scene(&text, std::path::Path::new("."), std::path::Path::new("emitters.toml"))
}

#[test]
fn visible_false_in_a_scene_file_hides_the_light_and_changes_no_shadow() {
    let shown = file_scene("").unwrap();
    let hidden_one = file_scene("visible = false").unwrap();
    assert!(shown.lights.iter().all(|l| l.visible), "visible by default");
    assert!(!hidden_one.lights[0].visible && hidden_one.lights[1].visible);
    assert!(file_scene("visible = true").unwrap().lights[0].visible);
    let err = file_scene("visible = 3").unwrap_err().to_string();
    assert!(err.contains("emitters.toml") && err.contains("visible"), "the error names the file and the key: {err}");

    let all_hidden = hidden(&shown);
    let (a, b, h) = (render(&shown, 0.0), render(&hidden_one, 0.0), render(&all_hidden, 0.0));
    assert!(
        a.stats.emitter_pixels > b.stats.emitter_pixels && b.stats.emitter_pixels > 0,
        "{} {}",
        a.stats.emitter_pixels,
        b.stats.emitter_pixels
    );
    assert_eq!(h.stats.emitter_pixels, 0);
    assert!(!h.stats.times.iter().any(|(n, _)| n == "emitters"), "no emitter stage when all are hidden");
    // Shadows never see the lights: V-buffers and receivers bit-identical in all three.
    for f in [&b, &h] {
        assert_eq!(f.receiver, a.receiver);
        for (x, y) in f.vbuffers.iter().zip(&a.vbuffers) {
            assert_eq!(bits(x), bits(y), "V-buffers with and without visible lights");
        }
    }
    assert!(a.vbuffers[0].iter().any(|v| v.x < 0.5), "the box casts a shadow (the V-buffers are worth comparing)");
    // The images differ only where a light is drawn, and there the pixel is the light's.
    let mut differ = 0;
    for (k, (x, y)) in a.color.iter().zip(&h.color).enumerate() {
        if x != y {
            assert!(shown.lights.iter().any(|l| *x == l.emission()), "pixel {k}: {x} is not a light");
            differ += 1;
        }
    }
    assert_eq!(differ as u64, a.stats.emitter_pixels, "every light pixel replaced another colour");
}

#[test]
fn one_thread_and_many_are_bit_identical() {
    let mut tex = front_rect(Vec3::new(-0.8, 1.2, -0.5), 1.0, 0.7);
    tex.texture = Some(Arc::new(LightTexture { width: 2, height: 2, texels: QUAD.to_vec() }));
    let sc = scene(
        vec![wall(-0.5, 0.9)],
        vec![tex, Light::sphere(Vec3::new(0.5, 1.4, 1.0), 0.3), front_rect(Vec3::new(0.9, 0.5, -2.0), 2.0, 0.5)],
        150,
        110,
    );
    let run = |threads: usize, sequential: bool| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let opts = RenderOptions { sequential, ..RenderOptions::default() };
        pool.install(|| penumbra::render(&sc, &opts).unwrap())
    };
    let gold = run(1, true);
    assert!(gold.stats.emitter_pixels > 500);
    for (threads, seq) in [(1, false), (4, false), (3, true)] {
        assert_eq!(bits(&run(threads, seq).color), bits(&gold.color), "{threads} threads, sequential {seq}");
    }
}

#[test]
fn the_plan_lists_the_emitter_stage_only_when_a_light_is_visible() {
    let sc = file_scene("").unwrap();
    let opts = RenderOptions::default();
    let p = penumbra::plan(&sc, &opts);
    assert_eq!(p.stages.last().map(|s| s.0.as_str()), Some("emitters"), "{p}");
    assert!(p.stages.last().unwrap().1.starts_with("2 visible light(s)"), "{p}");
    assert!(!p.left_out.iter().any(|l| l.contains("emitters")), "{p}");
    let p = penumbra::plan(&hidden(&sc), &opts);
    assert!(!p.stages.iter().any(|s| s.0 == "emitters"), "{p}");
    assert!(p.left_out.iter().any(|l| l.starts_with("emitters: no light is visible")), "{p}");
}

#[test]
fn aa_filters_the_light_edges_like_its_sub_pixels() {
    let sc = scene(
        vec![far_away()],
        vec![front_rect(Vec3::new(-0.23, 1.11, 0.0), 1.1, 0.7), Light::sphere(Vec3::new(0.8, 0.8, 0.0), 0.35)],
        64,
        48,
    );
    let r = Renderer::new(&sc).unwrap();
    let n = 3u32;
    let f = r.render_aa(&r.params(), &RenderOptions::default(), n).unwrap();
    // The sub-pixel rays: the camera at n times the size.
    let big = Camera { width: 64 * n, height: 48 * n, ..sc.camera.clone() };
    let (mut partial, mut out) = (0, 0);
    for y in 0..48 {
        for x in 0..64 {
            let mut sum = Vec3::ZERO;
            let mut unsure = false;
            for j in 0..n {
                for i in 0..n {
                    let ray = oracle_ray(&big, x * n + i, y * n + j);
                    let seen: Vec<Seen> = sc.lights.iter().map(|l| oracle_light(l, ray)).collect();
                    unsure |= seen.contains(&Seen::Border);
                    sum += match seen.iter().position(|s| matches!(s, Seen::Hit(..))) {
                        Some(i) => sc.lights[i].emission(),
                        None => sc.background,
                    };
                }
            }
            if unsure {
                out += 1;
                continue;
            }
            let want = sum / (n * n) as f32;
            let got = f.color[(y * 64 + x) as usize];
            // The mean of 9 values in a different summation order: a few f32 ulps of the sum.
            assert!((got - want).abs().max_element() <= 4e-7 * sum.max_element(), "pixel ({x}, {y}): {got} vs {want}");
            if (want - sc.background).abs().max_element() > 1e-3
                && sc.lights.iter().all(|l| (want - l.emission()).abs().max_element() > 1e-3)
            {
                partial += 1;
            }
        }
    }
    assert!(partial > 40, "edge pixels are partly covered: {partial}");
    assert!(out <= 3, "{out} pixels left out");
}

/// The GPU backend (its own depth pass, the shared emitter stage): the occlusion scene's light
/// pixels as the oracle has them, away from the wall's border by 1.5 pixel footprints (there
/// the GPU's rasterization rules may pick the other side; its `t` elsewhere is within f32
/// rounding, and the lights are 20% of the depth away from the wall). Skips without an adapter
/// unless `CI=true`.
#[cfg(feature = "gpu")]
#[test]
fn the_gpu_backend_draws_the_lights_over_its_own_depth_pass() {
    if let Err(e) = penumbra::gpu::context() {
        skip::no_gpu("GPU lights over its own depth pass", e);
        return;
    }
    let (x0, x1) = (-1.37, 0.41);
    let mut before = Light::sphere(Vec3::new(-1.2, 0.6, 1.0), 0.45);
    before.color = Vec3::new(0.9, 0.9, 0.2);
    let sc = scene(vec![wall(x0, x1)], vec![front_rect(Vec3::new(0.3, 1.1, -1.0), 1.6, 0.8), before], 160, 120);
    let opts = RenderOptions { backend: penumbra::pipeline::Backend::Gpu, ..RenderOptions::default() };
    let r = Renderer::new(&sc).unwrap();
    let gpu = r.render(&r.params(), &opts).unwrap();
    let base = render(&hidden(&sc), 0.0).color;
    let wt = |x, y| wall_t(&sc.camera, (x0 as f64, x1 as f64), 1.5 * 0.036, x, y);
    let want = expected(&sc, &base, wt, |i, _, _| sc.lights[i].emission());
    let (mut lit, mut unlit) = (0, 0);
    for (k, (g, e)) in gpu.color.iter().zip(&want).enumerate() {
        let is_light = |c: &Vec3| sc.lights.iter().any(|l| *c == l.emission());
        match e {
            Some(e) if is_light(e) => {
                assert_eq!(g, e, "pixel {k}: the light");
                lit += 1;
            }
            Some(_) => {
                assert!(!is_light(g), "pixel {k}: no light in front, yet {g}");
                unlit += 1;
            }
            None => {}
        }
    }
    assert!(lit > 500 && unlit > 5000, "{lit} light pixels, {unlit} others compared");
}
