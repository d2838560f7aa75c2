//! Visible emitters: takes the frame's lights, the [`View`], the G-buffer depth and the resolved
//! image, produces the image with every visible light ([`Light::visible`]) drawn as emissive
//! geometry. Per pixel, the camera ray the rasterizer uses (`p = eye + t·d(x, y)`, `t` the view
//! depth of [`View::ray_dir`], in f64) is cast analytically against each light: a rect light is
//! the rectangle `center + s·u + t·v`, `|s|, |t| ≤ ½`, seen only from its emitting side (`u × v`:
//! one-sided, like its emission; from behind it is not drawn); a sphere light is its outer surface
//! (the nearest hit; from inside the sphere it is not drawn), i.e. a uniform disk on screen. The
//! nearest light hit in front of the near plane and nearer than the G-buffer's surface (or over
//! background) replaces the pixel's colour by the light's radiance: [`Light::emission`] times,
//! for a textured rect light, the nearest texel at the hit (the coverage code's orientation:
//! texel `(i, j)` spans `s ∈ [i/w − ½, (i+1)/w − ½]`, `t ∈ [j/h − ½, (j+1)/h − ½]`, row 0 at the
//! `−v/2` edge; a textured sphere, possible only through the API, shows the texture mean as the
//! shading does). Only the colour image changes: the V-buffers, the receiver mask and the shadow
//! passes never see the lights, so lights cast no shadows and receive none.
//!
//! Each light is tested only over the pixels of its projected bounding box (the whole image when
//! part of the light is behind the near plane); the cull is conservative by a pixel, so it changes
//! which pixels are tested, never a result (a test checks it against testing every pixel).

use crate::raster::{GBuffer, View};
use crate::scene::{Light, LightShape, Scene};
use glam::{DVec3, Vec3};
use rayon::prelude::*;

/// One visible light, prepared for the per-pixel ray test (f64, world space).
#[derive(Clone, Debug)]
struct Emitter<'a> {
    shape: Shape,
    /// `emission()`, times the texture mean for a textured sphere.
    radiance: Vec3,
    /// Rect only: the light's texture (this frame's video frame).
    texture: Option<&'a crate::scene::LightTexture>,
    /// Pixels `x0..x1` × `y0..y1` that may see the light.
    x0: u32,
    x1: u32,
    y0: u32,
    y1: u32,
}

#[derive(Clone, Copy, Debug)]
enum Shape {
    /// `n = u × v`; `su = u / |u|²`, `sv = v / |v|²` map a point on the plane to `(s, t)`.
    Rect {
        c: DVec3,
        n: DVec3,
        su: DVec3,
        sv: DVec3,
    },
    Sphere {
        c: DVec3,
        r2: f64,
    },
}

/// A light hit: ray parameter (view depth) and, for rects, the light coordinates `(s, t)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightHit {
    pub t: f64,
    pub st: (f64, f64),
}

impl Shape {
    fn new(l: &Light) -> Shape {
        let c = l.center.as_dvec3();
        match l.shape {
            LightShape::Rect { u, v } => {
                let (u, v) = (u.as_dvec3(), v.as_dvec3());
                Shape::Rect { c, n: u.cross(v), su: u / u.length_squared(), sv: v / v.length_squared() }
            }
            LightShape::Sphere { radius } => Shape::Sphere { c, r2: radius as f64 * radius as f64 },
        }
    }
    /// The ray `eye + t·d` against the light: the front hit with `t >= near`, if any.
    #[inline]
    fn hit(&self, eye: DVec3, d: DVec3, near: f64) -> Option<LightHit> {
        match *self {
            Shape::Rect { c, n, su, sv } => {
                let dn = d.dot(n);
                // Emitting side only: the ray must travel against `u × v`.
                if !(dn < 0.0) {
                    return None;
                }
                let t = (c - eye).dot(n) / dn;
                if !(t >= near) {
                    return None;
                }
                let q = eye + d * t - c;
                let (s, tt) = (q.dot(su), q.dot(sv));
                (s.abs() <= 0.5 && tt.abs() <= 0.5).then_some(LightHit { t, st: (s, tt) })
            }
            Shape::Sphere { c, r2 } => {
                let o = eye - c;
                let (a, b, cc) = (d.length_squared(), d.dot(o), o.length_squared() - r2);
                // Eye inside (or on) the sphere: its outer surface is seen from behind.
                if !(cc > 0.0) {
                    return None;
                }
                let disc = b * b - a * cc;
                if !(disc >= 0.0) {
                    return None;
                }
                let t = (-b - disc.sqrt()) / a;
                (t >= near).then_some(LightHit { t, st: (0.0, 0.0) })
            }
        }
    }
}

/// The ray test of light `light` for pixel `(x, y)` of `view`, exactly as [`draw`] makes it
/// (for tests and tools): the view depth of the light's front surface and, for a rect, its
/// light coordinates `(s, t)` in `[-½, ½]²`.
pub fn light_hit(view: &View, light: &Light, x: u32, y: u32) -> Option<LightHit> {
    Shape::new(light).hit(view.eye.as_dvec3(), view.ray_col(x) + view.ray_row(y) + view.forward, view.near)
}

/// The radiance a light shows at light coordinates `(s, t)` of a hit (see the module doc).
pub fn radiance_at(light: &Light, st: (f64, f64)) -> Vec3 {
    match (&light.shape, light.texture.as_deref()) {
        (LightShape::Rect { .. }, Some(tex)) => light.emission() * texel_at(tex, st),
        (_, Some(tex)) => light.emission() * tex.mean(),
        (_, None) => light.emission(),
    }
}

/// Nearest texel at light coordinates `(s, t)` (`texels[j·width + i]`, column `i` along `+u`
/// from the `−u/2` edge, row `j` along `+v` from the `−v/2` edge; the border belongs to the
/// last texel).
#[inline]
fn texel_at(tex: &crate::scene::LightTexture, (s, t): (f64, f64)) -> Vec3 {
    let idx = |c: f64, n: u32| (((c + 0.5) * n as f64).floor().max(0.0) as usize).min(n as usize - 1);
    tex.texels[idx(t, tex.height) * tex.width as usize + idx(s, tex.width)]
}

/// Pixel range `[x0, x1) × [y0, y1)` whose centre rays may hit a convex set with these corner
/// points (the whole image when one is not in front of the near plane).
fn screen_box(view: &View, corners: &[DVec3]) -> (u32, u32, u32, u32) {
    let (w, h) = (view.width, view.height);
    let (mut lo, mut hi) = ((f64::INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::NEG_INFINITY));
    for &p in corners {
        let e = view.to_eye(p);
        if !(-e.z >= view.near) {
            return (0, w, 0, h);
        }
        let (sx, sy) = view.rays.project(e);
        lo = (lo.0.min(sx), lo.1.min(sy));
        hi = (hi.0.max(sx), hi.1.max(sy));
    }
    if !(lo.0.is_finite() && lo.1.is_finite() && hi.0.is_finite() && hi.1.is_finite()) {
        return (0, w, 0, h);
    }
    // Pixel x's centre is at screen coordinate x + ½; one pixel of margin on each side.
    let first = |v: f64, n: u32| (v - 1.5).floor().clamp(0.0, n as f64) as u32;
    let end = |v: f64, n: u32| (v + 0.5).ceil().clamp(0.0, n as f64) as u32;
    (first(lo.0, w), end(hi.0, w), first(lo.1, h), end(hi.1, h))
}

fn prepare<'a>(view: &View, l: &'a Light, cull: bool) -> Emitter<'a> {
    let shape = Shape::new(l);
    let (x0, x1, y0, y1) = if !cull {
        (0, view.width, 0, view.height)
    } else {
        let c = l.center.as_dvec3();
        let corners: Vec<DVec3> = match l.shape {
            LightShape::Rect { u, v } => {
                let (u, v) = (u.as_dvec3() * 0.5, v.as_dvec3() * 0.5);
                vec![c - u - v, c + u - v, c + u + v, c - u + v]
            }
            LightShape::Sphere { radius } => {
                let r = radius as f64;
                (0..8).map(|k| c + DVec3::new(r, r, r) * DVec3::new(sgn(k & 1), sgn(k & 2), sgn(k & 4))).collect()
            }
        };
        screen_box(view, &corners)
    };
    let texture = match l.shape {
        LightShape::Rect { .. } => l.texture.as_deref(),
        LightShape::Sphere { .. } => None,
    };
    // A textured rect: emission here, times the texel per pixel.
    let radiance = if texture.is_some() { l.emission() } else { radiance_at(l, (0.0, 0.0)) };
    Emitter { shape, radiance, texture, x0, x1, y0, y1 }
}

fn sgn(bit: usize) -> f64 {
    if bit == 0 { -1.0 } else { 1.0 }
}

/// What [`draw`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EmitterStats {
    /// Visible lights drawn.
    pub lights: usize,
    /// Pixels whose colour became a light's.
    pub pixels: u64,
    /// Ray tests made (pixels in the lights' screen boxes, summed over lights).
    pub tests: u64,
}

/// Draws the visible lights of `scene` into the row-major image `color` (`view.width ×
/// view.height`), occluded by the G-buffer's surfaces. Rows in parallel unless `sequential`;
/// the result is the same either way (each pixel is computed alone, lights in order).
pub fn draw(scene: &Scene, view: &View, gbuf: &GBuffer, color: &mut [Vec3], sequential: bool) -> EmitterStats {
    draw_culled(scene, view, gbuf, color, sequential, true)
}

/// [`draw`], with `cull = false` testing every pixel against every light (the cull's oracle).
pub fn draw_culled(scene: &Scene, view: &View, gbuf: &GBuffer, color: &mut [Vec3], sequential: bool, cull: bool) -> EmitterStats {
    let w = view.width as usize;
    assert_eq!(color.len(), w * view.height as usize, "image of another size than the view");
    let emitters: Vec<Emitter> = scene.lights.iter().filter(|l| l.visible).map(|l| prepare(view, l, cull)).collect();
    let mut stats = EmitterStats { lights: emitters.len(), ..Default::default() };
    if emitters.is_empty() {
        return stats;
    }
    let eye = view.eye.as_dvec3();
    let row = |y: usize, out: &mut [Vec3]| -> (u64, u64) {
        let y = y as u32;
        let active: Vec<&Emitter> = emitters.iter().filter(|e| (e.y0..e.y1).contains(&y)).collect();
        if active.is_empty() {
            return (0, 0);
        }
        let (x0, x1) = active.iter().fold((u32::MAX, 0), |(a, b), e| (a.min(e.x0), b.max(e.x1)));
        let ray_row = view.ray_row(y) + view.forward;
        let (mut drawn, mut tests) = (0u64, 0u64);
        for x in x0..x1 {
            let d = view.ray_col(x) + ray_row;
            let mut best: Option<(LightHit, &Emitter)> = None;
            for e in active.iter().filter(|e| (e.x0..e.x1).contains(&x)) {
                tests += 1;
                if let Some(h) = e.shape.hit(eye, d, view.near)
                    && best.is_none_or(|(b, _)| h.t < b.t)
                {
                    best = Some((h, e));
                }
            }
            if let Some((h, e)) = best
                && h.t < gbuf.pixels.get(x, y).t as f64
            {
                out[x as usize] = match e.texture {
                    Some(tex) => e.radiance * texel_at(tex, h.st),
                    None => e.radiance,
                };
                drawn += 1;
            }
        }
        (drawn, tests)
    };
    let counts: Vec<(u64, u64)> = if sequential {
        color.chunks_mut(w).enumerate().map(|(y, r)| row(y, r)).collect()
    } else {
        color.par_chunks_mut(w).enumerate().map(|(y, r)| row(y, r)).collect()
    };
    for (d, t) in counts {
        stats.pixels += d;
        stats.tests += t;
    }
    stats
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Camera, LightTexture, Material, Mesh, primitives};
    use glam::Mat4;
    use std::sync::Arc;

    fn camera(w: u32, h: u32) -> Camera {
        Camera {
            eye: Vec3::new(0.3, 1.2, 5.0),
            target: Vec3::new(0.0, 1.0, 0.0),
            up: Vec3::Y,
            fov_y: 50.0,
            width: w,
            height: h,
            near: 0.05,
        }
    }

    use crate::raster::tests::Rng;

    /// Random rect and sphere lights around (and some behind, beside and around) the eye, a
    /// sphere and a ground plane to occlude them.
    fn scene(seed: u64, w: u32, h: u32) -> Scene {
        let mut r = Rng(seed);
        let mut lights = Vec::new();
        for i in 0..12 {
            let c = Vec3::new(r.r(-4.0, 4.0), r.r(-1.0, 4.0), r.r(-4.0, 6.0));
            let mut l = if i % 3 == 0 {
                Light::sphere(c, r.r(0.05, 1.5))
            } else {
                let u = r.v(1.5);
                let v = u.cross(r.v(1.0)).normalize() * r.r(0.1, 2.0);
                Light::rect(c, u, v)
            };
            l.color = Vec3::new(r.f(), r.f(), r.f());
            if i % 4 == 1 {
                let texels = (0..12).map(|_| Vec3::new(r.f(), r.f(), r.f())).collect();
                l.texture = Some(Arc::new(LightTexture { width: 4, height: 3, texels }));
            }
            lights.push(l);
        }
        // One light around the eye (sphere) and one through the near plane (rect).
        lights.push(Light::sphere(Vec3::new(0.3, 1.2, 5.2), 0.5));
        lights.push(Light::rect(Vec3::new(0.3, 1.2, 4.9), Vec3::new(3.0, 0.0, 0.0), Vec3::new(0.0, 3.0, 0.0)));
        let (sp, sn, si) = primitives::sphere(0.8, 48, 24);
        let sphere = Mesh::new("sphere", sp, Some(sn), si, Mat4::from_translation(Vec3::new(0.0, 0.8, 0.0)), Material::default()).unwrap();
        let (gp, gn, gi) = primitives::plane(20.0, 20.0);
        let ground = Mesh::new("ground", gp, Some(gn), gi, Mat4::IDENTITY, Material::default()).unwrap();
        Scene {
            meshes: vec![sphere, ground].into(),
            camera: camera(w, h),
            lights,
            ambient: Vec3::splat(0.1),
            background: Vec3::new(0.0, 0.0, 0.2),
        }
    }

    fn run(sc: &Scene, seq: bool, cull: bool) -> (Vec<Vec3>, EmitterStats) {
        let view = View::new(&sc.camera);
        let (g, _) = crate::raster::rasterize(sc, &view, true);
        let mut img = vec![sc.background; (view.width * view.height) as usize];
        let st = draw_culled(sc, &view, &g, &mut img, seq, cull);
        (img, st)
    }

    fn bits(img: &[Vec3]) -> Vec<[u32; 3]> {
        img.iter().map(|c| c.to_array().map(f32::to_bits)).collect()
    }

    #[test]
    fn the_screen_box_cull_changes_no_pixel_and_threads_change_nothing() {
        for (seed, w, h) in [(1u64, 160, 120), (2, 97, 71), (3, 64, 200)] {
            let sc = scene(seed, w, h);
            let (gold, all) = run(&sc, true, false);
            assert!(all.pixels > 0, "seed {seed}: some light is in view");
            assert_eq!(all.tests, (w * h) as u64 * sc.lights.len() as u64);
            for (seq, cull) in [(true, true), (false, true), (false, false)] {
                let (img, st) = run(&sc, seq, cull);
                assert_eq!(bits(&img), bits(&gold), "seed {seed}, sequential {seq}, cull {cull}");
                assert_eq!(st.pixels, all.pixels);
                if cull {
                    assert!(st.tests < all.tests, "seed {seed}: the cull tests fewer pixels ({} of {})", st.tests, all.tests);
                }
            }
        }
    }

    #[test]
    fn hidden_lights_draw_nothing() {
        let mut sc = scene(4, 80, 60);
        for l in &mut sc.lights {
            l.visible = false;
        }
        let (img, st) = run(&sc, true, true);
        assert_eq!(st, EmitterStats::default());
        assert!(img.iter().all(|&c| c == sc.background));
    }

    #[test]
    fn rect_hits_are_one_sided_and_spheres_are_seen_from_outside_only() {
        let view = View::new(&camera(65, 65));
        let (cx, cy) = (32, 32);
        // A rect straight ahead, emitting towards the eye (+z: u × v = X × Y = +Z).
        let front = Light::rect(Vec3::new(0.0, 1.0, 0.0), Vec3::X, Vec3::Y);
        let h = light_hit(&view, &Light { center: view.eye + (view.forward.as_vec3() * 3.0), ..front.clone() }, cx, cy).unwrap();
        assert!((h.t - 3.0).abs() < 1e-6, "view depth of a light 3 ahead: {}", h.t);
        let back = Light::rect(Vec3::new(0.0, 1.0, 0.0), Vec3::Y, Vec3::X);
        let c = view.eye + view.forward.as_vec3() * 3.0;
        assert!(light_hit(&view, &Light { center: c, ..back }, cx, cy).is_none(), "back side");
        // Behind the eye: no hit.
        let behind = view.eye - view.forward.as_vec3() * 3.0;
        assert!(light_hit(&view, &Light { center: behind, ..front.clone() }, cx, cy).is_none());
        // Sphere: the near surface; from inside, none.
        let s = Light::sphere(c, 0.5);
        let h = light_hit(&view, &s, cx, cy).unwrap();
        let ray = view.ray_dir(cx, cy).as_dvec3();
        let p = view.eye.as_dvec3() + ray * h.t;
        assert!(((p - c.as_dvec3()).length() - 0.5).abs() < 1e-6, "on the sphere");
        assert!(h.t < 3.0, "the near side");
        assert!(light_hit(&view, &Light::sphere(view.eye, 0.5), cx, cy).is_none(), "eye inside");
    }

    #[test]
    fn texels_are_looked_up_nearest_with_row_zero_at_minus_v() {
        let tex = LightTexture { width: 3, height: 2, texels: (0..6).map(|k| Vec3::splat(k as f32)).collect() };
        // Column i along +u from -1/2, row j along +v from -1/2: texels[j·3 + i].
        for (st, k) in [((-0.5, -0.5), 0), ((-0.2, -0.1), 0), ((-0.1, -0.1), 1), ((0.2, -0.3), 2), ((0.5, 0.5), 5), ((-0.4, 0.01), 3)] {
            assert_eq!(texel_at(&tex, st), Vec3::splat(k as f32), "{st:?}");
        }
    }
}
