//! Stiff-case suite (issue 13): takes scenes built to stress the numerics — edges towards the
//! light centre, contact shadows, a tiny (1e-6) and a huge (500×) light, a light close to its
//! caster, grazing light, the eye in the umbra, 1:10000 slivers, flipped and non-manifold
//! meshes, a scene far from the origin (moved by the renderer, and at 1e7 in the OBJ or glTF
//! file itself), a small light far away (rect and sphere), a light inside a closed mesh — and
//! produces, per case
//! and method, the mean absolute V-buffer error against an f64 analytic answer (one convex
//! occluder under a rect light) or a brute-force one (`rt:1024`), asserted within a stated
//! tolerance. `cargo test --release --test stiff -- --ignored --nocapture table` prints the
//! README's "Numerical stability" table from the same measurements.

mod common;
use common::*;
use glam::{DVec3, Mat4, Vec3};
use penumbra::raster::View;
use penumbra::scene::{LightShape, Mesh, Scene};
use penumbra::{Method, RenderOptions, render};

const SIZE: u32 = 48;

/// What a case is measured against.
enum Oracle {
    /// Exact visible fraction under one axis-aligned box (its corners; flat: a rectangle), on
    /// the ground plane y = `ground` (pixels whose eye ray meets the occluder first, or whose
    /// point is within 0.01 of the occluder's footprint, are left out).
    Convex { verts: Vec<DVec3>, ground: f64 },
    /// `rt:N` on every receiver pixel.
    Rt(u32),
    /// The same method on another scene (the case moved back to the origin), pixel by pixel.
    Same(Box<Scene>),
    /// A constant on the ground plane y = 0 (pixels whose eye ray meets `exclude`'s bounds
    /// left out).
    Constant { v: f64, exclude: Vec<DVec3> },
}

/// What a row asserts.
#[derive(Clone, Copy)]
enum Tol {
    /// The MAE and the largest per-pixel error over the compared pixels.
    Err { mae: f64, max: f64 },
    /// The relative error of the blocked fraction, Σ|V − V*| / Σ(1 − V*): for a case whose
    /// shadow is too faint for an absolute bound to tell a missing occluder (1 for a renderer
    /// that ignores it) from the method's error.
    Blocked(f64),
}
use Tol::*;

struct Case {
    family: &'static str,
    scene: Scene,
    oracle: Oracle,
    /// (method, what it must meet).
    methods: Vec<(&'static str, Tol)>,
    note: &'static str,
}

/// MAE and max-error bounds.
const fn err(mae: f64, max: f64) -> Tol {
    Err { mae, max }
}

fn mesh(name: &str, p: Vec<Vec3>, idx: Vec<[u32; 3]>, casts: bool) -> Mesh {
    Mesh::new(name, p, None, idx, Mat4::IDENTITY, material(casts)).unwrap()
}

fn quad_at(h: f32, half: f32, offset: Vec3) -> (Mesh, Vec<DVec3>) {
    let v = vec![
        Vec3::new(-half, h, -half) + offset,
        Vec3::new(-half, h, half) + offset,
        Vec3::new(half, h, half) + offset,
        Vec3::new(half, h, -half) + offset,
    ];
    let d = v.iter().map(|p| p.as_dvec3()).collect();
    (polygon(&v, material(true)), d)
}

fn box_mesh(name: &str, lo: Vec3, hi: Vec3, flip: bool) -> (Mesh, Vec<DVec3>) {
    let (p, n, mut i) = penumbra::scene::primitives::boxx(hi - lo);
    if flip {
        for t in &mut i {
            t.swap(1, 2);
        }
    }
    let m = Mesh::new(name, p, Some(n), i, Mat4::from_translation((lo + hi) * 0.5), material(true)).unwrap();
    let c = m.positions.iter().map(|p| p.as_dvec3()).collect();
    (m, c)
}

fn ground_at(offset: Vec3, half: f32) -> Mesh {
    let p = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(x, z)| Vec3::new(x * half, 0.0, z * half) + offset).to_vec();
    mesh("ground", p, vec![[0, 2, 1], [0, 3, 2]], false)
}

fn cases() -> Vec<Case> {
    let soft = |ssv: Tol, rt: Tol, acc: Tol| vec![("ssv", ssv), ("rt:256", rt), ("accum:256", acc)];
    let cam = camera(SIZE, SIZE);
    let light = down_light(Vec3::new(0.0, 3.0, 0.0), 1.0, 1.0);
    // ssv on one planar occluder: the exact coverage up to the receiver point's f32
    // reconstruction and V's f32 rounding (measured MAE <= 3.7e-8, max <= 3.7e-7 on these rows).
    let planar = err(1e-7, 1e-6);
    let mut out = Vec::new();

    // Edges pointing at the light centre's projection: wedges of edges nearly through the light
    // centre are the degenerate case of the wedge construction (§3.1).
    let tri = vec![Vec3::new(0.0, 1.5, 0.0), Vec3::new(0.0, 1.5, 0.9), Vec3::new(0.9, 1.5, 0.9), Vec3::new(0.9, 1.5, 0.0)];
    let verts = tri.iter().map(|p| p.as_dvec3()).collect();
    out.push(Case {
        family: "edges towards the light centre",
        scene: scene(vec![ground(3.0), polygon(&tri, material(true))], cam.clone(), light.clone()),
        oracle: Oracle::Convex { verts, ground: 0.0 },
        methods: soft(planar, err(4e-3, 5e-2), err(4e-3, 4e-2)),
        note: "0.9 square with two edges through the point below the light centre",
    });

    // Contact shadow: a box resting on the ground.
    let (b, c) = box_mesh("box", Vec3::new(-0.3, 0.0, -0.3), Vec3::new(0.3, 0.3, 0.3), false);
    out.push(Case {
        family: "contact shadow",
        scene: scene(vec![ground(3.0), b], cam.clone(), light.clone()),
        oracle: Oracle::Convex { verts: c, ground: 0.0 },
        methods: soft(err(1e-8, 1e-6), err(4e-5, 2.5e-2), err(5e-5, 2.5e-2)),
        note: "box standing on the ground (footprint ±0.01 excluded)",
    });

    // Tiny light: 1e-6 across, a hard shadow; every method must give it.
    let (q, qv) = quad_at(1.5, 0.4, Vec3::ZERO);
    out.push(Case {
        family: "tiny light (1e-6)",
        scene: scene(vec![ground(3.0), q.clone()], cam.clone(), down_light(Vec3::new(0.0, 3.0, 0.0), 1e-6, 1e-6)),
        oracle: Oracle::Convex { verts: qv.clone(), ground: 0.0 },
        // Its penumbra is ~1e-6 wide on the ground, 1e-5 of a pixel: every pixel is umbra or lit
        // (measured 0 for all four); ssv and the samplers may round a lit pixel by an ulp.
        methods: vec![("hard", err(0.0, 0.0)), ("ssv", err(1e-8, 1e-6)), ("rt:256", err(1e-8, 1e-6)), ("accum:256", err(1e-8, 1e-6))],
        note: "0.8 quad at 1.5 under a 1e-6 light: a hard shadow",
    });

    // Huge light: 500× the occluder.
    out.push(Case {
        family: "huge light (500×)",
        scene: scene(vec![ground(3.0), q.clone()], cam.clone(), down_light(Vec3::new(0.0, 3.0, 0.0), 400.0, 400.0)),
        oracle: Oracle::Convex { verts: qv.clone(), ground: 0.0 },
        // The quad blocks 2.56 / 160000 = 1.6e-5 of the light everywhere on the ground: an
        // absolute bound cannot tell that from no shadow, so the blocked fraction's relative
        // error is asserted. rt:256 (noise 2.8e-5) and accum:256 (steps of 1/256) cannot
        // resolve it and are left out.
        // Measured 2.8e-3: V rounds to f32 steps of 6e-8 near 1, 3.7e-3 of the blocked 1.6e-5.
        methods: vec![("ssv", Blocked(1e-2))],
        note: "400 × 400 light over the 0.8 quad: V ≈ 1 − 1.6e-5",
    });

    // Light close to the caster: 0.05 above the quad.
    out.push(Case {
        family: "light close to a caster",
        scene: scene(vec![ground(3.0), q.clone()], cam.clone(), down_light(Vec3::new(0.1, 1.55, 0.05), 1.0, 1.0)),
        oracle: Oracle::Convex { verts: qv.clone(), ground: 0.0 },
        methods: soft(planar, err(1.5e-2, 8e-2), err(1.5e-2, 6e-2)),
        note: "1 × 1 light 0.05 above the 0.8 quad",
    });

    // Grazing light: a 0.03-tall box under a light at 8° elevation.
    let (b, c) = box_mesh("low box", Vec3::new(-0.125, 0.0, -0.125), Vec3::new(0.125, 0.03, 0.125), false);
    let elev = 8f32.to_radians();
    let dir = Vec3::new(elev.cos(), elev.sin(), 0.0);
    let u = Vec3::new(0.0, 0.0, 0.5);
    let graze = penumbra::scene::Light::rect(dir * 5.0, u, dir.cross(u).normalize() * -0.5);
    let gcam = penumbra::scene::Camera { eye: Vec3::new(-0.15, 0.6, 0.45), target: Vec3::new(-0.15, 0.0, 0.0), fov_y: 50.0, ..cam.clone() };
    out.push(Case {
        family: "grazing light (8°)",
        scene: scene(vec![ground(1000.0), b], gcam, graze),
        oracle: Oracle::Convex { verts: c, ground: 0.0 },
        // ssv: the §3.2.2 overlap approximation on the box (measured MAE 7.3e-4, max 0.17).
        methods: soft(err(1e-3, 0.25), err(1.2e-3, 6e-2), err(1.4e-3, 5e-2)),
        note: "0.03-tall box on a 2000 × 2000 ground",
    });

    // Eye in the umbra: the camera under the quad, inside its shadow volume.
    let ecam = penumbra::scene::Camera { eye: Vec3::new(0.05, 0.8, 0.0), target: Vec3::new(1.0, 0.0, 0.3), fov_y: 70.0, ..cam.clone() };
    out.push(Case {
        family: "eye in the umbra",
        scene: scene(vec![ground(3.0), q.clone()], ecam, light.clone()),
        oracle: Oracle::Convex { verts: qv.clone(), ground: 0.0 },
        methods: soft(planar, err(8e-3, 5e-2), err(8e-3, 5e-2)),
        note: "eye at height 0.8 under the 0.8 quad (inside its umbra)",
    });

    // Slivers: the quad triangulated with a 1:10000 sliver along its diagonal.
    let (a, b2, c2, d) = (Vec3::new(-0.4, 1.5, -0.4), Vec3::new(-0.4, 1.5, 0.4), Vec3::new(0.4, 1.5, 0.4), Vec3::new(0.4, 1.5, -0.4));
    let e = (a + c2) * 0.5 + Vec3::new(-1.0, 0.0, 1.0).normalize() * 1.13e-4 * 0.5;
    let sliver = mesh("sliver quad", vec![a, b2, c2, d, e], vec![[0, 1, 4], [4, 1, 2], [0, 4, 2], [0, 2, 3]], true);
    out.push(Case {
        family: "slivers (1:10000)",
        scene: scene(vec![ground(3.0), sliver], cam.clone(), light.clone()),
        oracle: Oracle::Convex { verts: qv.clone(), ground: 0.0 },
        methods: soft(planar, err(4e-3, 5e-2), err(4e-3, 6e-2)),
        note: "the quad as 4 triangles, one of aspect 1:10000",
    });

    // Flipped mesh: a box wound inside out (consistently).
    let (b, c) = box_mesh("flipped box", Vec3::new(-0.3, 1.2, -0.3), Vec3::new(0.3, 1.5, 0.3), true);
    out.push(Case {
        family: "flipped mesh (inside out)",
        scene: scene(vec![ground(3.0), b], cam.clone(), light.clone()),
        oracle: Oracle::Convex { verts: c, ground: 0.0 },
        // ssv: the overlap approximation (measured MAE 1.4e-3, max 9.4e-2).
        methods: soft(err(2e-3, 0.14), err(2e-3, 4e-2), err(2e-3, 5e-2)),
        note: "closed box with every triangle reversed",
    });

    // Non-manifold: two boxes sharing an edge (4 triangles on it once welded).
    let (b1, _) = box_mesh("a", Vec3::new(-0.4, 1.2, -0.4), Vec3::new(0.0, 1.5, 0.0), false);
    let (b2m, _) = box_mesh("b", Vec3::new(0.0, 1.5, 0.0), Vec3::new(0.4, 1.8, 0.4), false);
    let mut p = b1.positions.clone();
    p.extend(&b2m.positions);
    let mut idx = b1.indices.clone();
    idx.extend(b2m.indices.iter().map(|t| t.map(|i| i + 24)));
    out.push(Case {
        family: "non-manifold mesh",
        scene: scene(vec![ground(3.0), mesh("edge-sharing boxes", p, idx, true)], cam.clone(), light.clone()),
        oracle: Oracle::Rt(2048),
        // ssv: two overlapping silhouettes (measured MAE 9.2e-3, max 0.32).
        methods: vec![("ssv", err(1.4e-2, 0.45)), ("rt:256", err(4e-3, 7e-2)), ("accum:256", err(5e-3, 6e-2))],
        note: "two boxes sharing one edge, one mesh; brute force: rt:2048",
    });

    // Far from the origin: 2^20 away (exactly representable corners), rebased by the renderer.
    let off = Vec3::splat(1048576.0);
    let (qf, qfv) = quad_at(1.5, 0.375, off);
    let fcam = penumbra::scene::Camera { eye: cam.eye + off, target: cam.target + off, ..cam.clone() };
    out.push(Case {
        family: "far from the origin (2^20)",
        scene: scene(vec![ground_at(off, 3.0), qf], fcam, down_light(Vec3::new(0.0, 3.0, 0.0) + off, 1.0, 1.0)),
        oracle: Oracle::Convex { verts: qfv, ground: off.y as f64 },
        methods: soft(planar, err(3e-3, 5e-2), err(3e-3, 4e-2)),
        note: "the quad scene moved by 2^20 ≈ 1e6 on every axis",
    });

    // Far from the origin in the file itself: the quad scene with every coordinate 1e7 away,
    // the quad's vertices written so in an OBJ, and as a glTF node translation (1e7 + 0.25:
    // not an f32, so an f32 parse would move the quad by 0.25). Loaded in f64 and rebased
    // before rounding, it must render as the scene at the origin (the same files with offset 0).
    for kind in ["obj", "gltf"] {
        out.push(Case {
            family: "far from the origin in the file (1e7)",
            scene: far_file_scene(kind, 1e7),
            oracle: Oracle::Same(Box::new(far_file_scene(kind, 0.0))),
            // Rebased before rounding, both files give the same f32 scene: the same bits (measured 0).
            methods: vec![("hard", err(0.0, 0.0)), ("ssv", err(0.0, 0.0)), ("rt:64", err(0.0, 0.0))],
            note: if kind == "obj" {
                "the 0.8 quad at 1e7 in an OBJ, vs. the same file at 0"
            } else {
                "the 0.8 quad under a glTF node at 1e7 + 0.25, vs. at 0.25"
            },
        });
    }

    // A small light far away (a sun): 0.5 × 0.5 at 1000, off to one side, over the 0.8 quad;
    // the camera looks at the far penumbra (≈ 8e-4 wide on the ground) from below the quad.
    // Receivers ~4000 light half-sizes from the light: pass 2 evaluates them in f64, and both
    // passes measure the side of the quad plane from the edge (`ShadowQuad::anchor`).
    let sun = down_light(Vec3::new(300.0, 1000.0, 0.0), 0.5, 0.5);
    let edge = -0.4 - 1.5 * (300.0 + 0.4) / (1000.0 - 1.5);
    let scam =
        penumbra::scene::Camera { eye: Vec3::new(edge + 0.05, 0.5, 0.3), target: Vec3::new(edge, 0.0, 0.0), fov_y: 0.15, ..cam.clone() };
    let sun_scene = scene(vec![ground(3.0), q.clone()], scam, sun);
    out.push(Case {
        family: "distant small light (a sun)",
        scene: sun_scene.clone(),
        oracle: Oracle::Convex { verts: qv.clone(), ground: 0.0 },
        // ssv: f64 coverage from world coordinates (measured MAE 1.1e-5, max 6e-5).
        methods: soft(err(2e-5, 1.2e-4), err(5e-3, 5e-2), err(5e-3, 4e-2)),
        note: "0.5 × 0.5 light 1000 away over the 0.8 quad, camera on the far penumbra",
    });

    // The same with a sphere light of radius 0.25 (disk coverage, also in f64 that far).
    let mut sphere_sun = sun_scene.clone();
    sphere_sun.lights[0] = penumbra::scene::Light::sphere(Vec3::new(300.0, 1000.0, 0.0), 0.25);
    out.push(Case {
        family: "distant small light (a sun)",
        scene: sphere_sun,
        oracle: Oracle::Rt(2048),
        // ssv against rt:2048's own noise (measured MAE 4.8e-4, max 4.3e-3).
        methods: vec![("ssv", err(1e-3, 1e-2)), ("rt:256", err(5e-3, 4e-2))],
        note: "sphere light of radius 0.25 1000 away, the same view; brute force: rt:2048",
    });

    // Light inside a closed box: nothing outside is lit (V = 0).
    let (b, c) = box_mesh("closed box", Vec3::new(-0.7, 2.5, -0.7), Vec3::new(0.7, 3.5, 0.7), false);
    out.push(Case {
        family: "light inside a closed mesh",
        scene: scene(vec![ground(3.0), b], cam.clone(), light.clone()),
        oracle: Oracle::Constant { v: 0.0, exclude: c },
        // Exactly 0 by construction (the winding number; every ray blocked): measured 0.
        methods: ["hard", "ssv", "ssv-dc:64", "rt:256", "accum:256"].map(|m| (m, err(0.0, 0.0))).to_vec(),
        note: "1 × 1 light inside a closed 1.4 box: V = 0 below (the shadow volume methods detect the enclosed centre by its winding number)",
    });
    out
}

/// The quad scene (ground 6 × 6, the 0.8 quad at 1.5, a 1 × 1 light at 3) with every
/// coordinate moved by `off` in the scene file, the quad in a mesh file: an OBJ whose vertices
/// are written at `off`, or a glTF whose node translation is `off + (0.25, 1.5, 0.25)`.
fn far_file_scene(kind: &str, off: f64) -> Scene {
    let dir = temp_dir(&format!("stiff-far-{kind}-{off}"));
    let mesh = match kind {
        "obj" => {
            let v: String = [(-0.4, -0.4), (-0.4, 0.4), (0.4, 0.4), (0.4, -0.4)]
                .iter()
                .map(|(x, z)| format!("v {} {} {}\n", off + x, off + 1.5, off + z))
                .collect();
            std::fs::write(dir.join("quad.obj"), format!("{v}f 1 2 3\nf 1 3 4\n")).unwrap();
            "quad.obj"
        }
        _ => {
            let mut bin = Vec::new();
            for [x, z] in [[-0.4f32, -0.4], [-0.4, 0.4], [0.4, 0.4], [0.4, -0.4]] {
                [x, 0.0, z].iter().for_each(|c| bin.extend_from_slice(&c.to_le_bytes()));
            }
            [0u16, 1, 2, 0, 2, 3].iter().for_each(|i| bin.extend_from_slice(&i.to_le_bytes()));
            let json = format!(
                r#"{{ "asset": {{ "version": "2.0" }}, "scene": 0, "scenes": [ {{ "nodes": [0] }} ],
  "nodes": [ {{ "translation": [{}, {}, {}], "mesh": 0 }} ],
  "meshes": [ {{ "primitives": [ {{ "attributes": {{ "POSITION": 0 }}, "indices": 1 }} ] }} ],
  "buffers": [ {{ "uri": "data:application/octet-stream;base64,{}", "byteLength": {} }} ],
  "bufferViews": [ {{ "buffer": 0, "byteOffset": 0, "byteLength": 48 }}, {{ "buffer": 0, "byteOffset": 48, "byteLength": 12 }} ],
  "accessors": [
    {{ "bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-0.4, 0, -0.4], "max": [0.4, 0, 0.4] }},
    {{ "bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR" }} ] }}"#,
                off + 0.25,
                off + 1.5,
                off + 0.25,
                base64(&bin),
                bin.len()
            );
            std::fs::write(dir.join("quad.gltf"), json).unwrap();
            "quad.gltf"
        }
    };
    let toml = format!(
        "ambient = [0.05, 0.05, 0.05]\n[camera]\neye = [{o:?}, {:?}, {:?}]\ntarget = [{o:?}, {o:?}, {o:?}]\nfov_y = 45.0\nwidth = {SIZE}\nheight = {SIZE}\n\
         [[light]]\nkind = \"rect\"\ncenter = [{o:?}, {:?}, {o:?}]\nu = [1.0, 0.0, 0.0]\nv = [0.0, 0.0, 1.0]\n\
         [[object]]\nname = \"ground\"\nprimitive = \"plane\"\nsize = [6.0, 6.0]\ntranslate = [{o:?}, {o:?}, {o:?}]\ncasts_shadow = false\n\
         [[object]]\nmesh = \"{mesh}\"\n",
        off + 4.0,
        off + 3.5,
        off + 3.0,
        o = off
    );
    let path = dir.join("scene.toml");
    std::fs::write(&path, toml).unwrap();
    let sc = penumbra::scene::file::load_scene(&path).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    sc
}

/// Ray–convex-polytope test in f64 for the occluder in front of the ground (planar polygons:
/// through their plane, inside the polygon's bounds).
fn eye_ray_hits(verts: &[DVec3], e: DVec3, d: DVec3) -> bool {
    let lo = verts.iter().fold(DVec3::INFINITY, |a, &c| a.min(c)) - DVec3::splat(1e-9);
    let hi = verts.iter().fold(DVec3::NEG_INFINITY, |a, &c| a.max(c)) + DVec3::splat(1e-9);
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        let (a, b) = ((lo[k] - e[k]) / d[k], (hi[k] - e[k]) / d[k]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    t0 <= t1
}

/// What one row measured over the compared pixels.
#[derive(Clone, Copy)]
struct Meas {
    mae: f64,
    max: f64,
    /// Σ|V − V*| / Σ(1 − V*).
    blocked: f64,
    n: usize,
}

/// The errors of `method` on `case`.
fn measure(case: &Case, method: &str) -> Meas {
    let f = render(&case.scene, &RenderOptions { method: Method::parse(method).unwrap(), ..Default::default() }).unwrap();
    let got: Vec<f64> = f.vbuffers[0].iter().map(|v| v.x as f64).collect();
    let (mut sum, mut max, mut shadow, mut n) = (0.0, 0.0f64, 0.0, 0usize);
    let mut add = |got: f64, want: f64| {
        let e = (got - want).abs();
        sum += e;
        max = max.max(if e.is_nan() { f64::INFINITY } else { e });
        shadow += 1.0 - want;
        n += 1;
    };
    match &case.oracle {
        Oracle::Same(other) => {
            let r = render(other, &RenderOptions { method: Method::parse(method).unwrap(), ..Default::default() }).unwrap();
            for (i, (a, b)) in f.receiver.iter().zip(&r.receiver).enumerate() {
                if *a && *b {
                    add(got[i], r.vbuffers[0][i].x as f64);
                }
            }
        }
        Oracle::Rt(samples) => {
            let r = render(&case.scene, &RenderOptions { method: Method::parse(&format!("rt:{samples}")).unwrap(), ..Default::default() })
                .unwrap();
            for (i, m) in f.receiver.iter().enumerate() {
                if *m {
                    add(got[i], r.vbuffers[0][i].x as f64);
                }
            }
        }
        Oracle::Constant { v, exclude } => {
            let view = View::new(&case.scene.camera);
            for y in 0..SIZE {
                for x in 0..SIZE {
                    let i = (y * SIZE + x) as usize;
                    let d = view.ray_col(x) + view.ray_row(y) + view.forward;
                    let e = view.eye.as_dvec3();
                    if f.receiver[i] && -e.y / d.y > 0.0 && !eye_ray_hits(exclude, e, d) {
                        add(got[i], *v);
                    }
                }
            }
        }
        Oracle::Convex { verts, ground } => {
            let view = View::new(&case.scene.camera);
            let l = &case.scene.lights[0];
            let LightShape::Rect { u, v } = l.shape else { unreachable!() };
            let (lo, hi) = (verts.iter().fold(DVec3::INFINITY, |a, &c| a.min(c)), verts.iter().fold(DVec3::NEG_INFINITY, |a, &c| a.max(c)));
            for y in 0..SIZE {
                for x in 0..SIZE {
                    let i = (y * SIZE + x) as usize;
                    let d = view.ray_col(x) + view.ray_row(y) + view.forward;
                    let e = view.eye.as_dvec3();
                    let t = (ground - e.y) / d.y;
                    if !f.receiver[i] || t.is_nan() || t <= 0.0 || eye_ray_hits(verts, e, d) {
                        continue;
                    }
                    let p = e + d * t;
                    if p.x >= lo.x - 1e-2 && p.x <= hi.x + 1e-2 && p.z >= lo.z - 1e-2 && p.z <= hi.z + 1e-2 && lo.y - ground < 1e-2 {
                        continue; // the contact footprint
                    }
                    let Some(exact) = convex_visibility(l.center.as_dvec3(), u.as_dvec3(), v.as_dvec3(), verts, p) else { continue };
                    add(got[i], exact);
                }
            }
        }
    }
    Meas { mae: sum / n.max(1) as f64, max, blocked: sum / shadow, n }
}

/// One measured row: (family, method, measured, tolerance, note).
type Row = (&'static str, &'static str, Meas, Tol, &'static str);

fn table() -> Vec<Row> {
    let mut rows = Vec::new();
    for c in cases() {
        for &(m, tol) in &c.methods {
            rows.push((c.family, m, measure(&c, m), tol, c.note));
        }
    }
    rows
}

/// A tolerance or measurement the way it is written in the README (1.5e-2, not 1e-2).
fn sci(x: f64) -> String {
    if x == 0.0 { "0".into() } else { format!("{x:e}") }
}

/// `tol`'s verdict on `m`: `None` if it passes, else what failed.
fn check(m: &Meas, tol: Tol) -> Option<String> {
    let over = |got: f64, bound: f64| got.is_nan() || got > bound;
    match tol {
        Err { mae, max } if over(m.mae, mae) || over(m.max, max) => {
            Some(format!("MAE {:.3e} (bound {}), max {:.3e} (bound {})", m.mae, sci(mae), m.max, sci(max)))
        }
        Blocked(b) if over(m.blocked, b) => {
            Some(format!("blocked-fraction relative error {:.3e} > {} (MAE {:.3e})", m.blocked, sci(b), m.mae))
        }
        _ => None,
    }
}

#[test]
fn stiff_cases_are_within_their_tolerances() {
    // Tolerances: the MAE and the largest per-pixel error of V over the compared pixels (48²
    // images), each near the value measured on the 2-core VM (README "Numerical stability",
    // which lists both) so that a real regression, one pixel included, fails. rt:256's
    // stratified noise is 1e-3..8e-3 MAE depending on how much of the image is penumbra (it
    // falls like N^-3/4), its max the noise of one pixel; accum:256 adds its 256 hard-shadow
    // banding; ssv's exact clipping coverage on one planar occluder measures <= 4e-8 MAE (the
    // receiver point's f32 reconstruction and V's f32 rounding), on a box 1e-3 (the paper's
    // §3.2.2 approximation where the wedges of a closed box's silhouette overlap), on
    // edge-sharing boxes 9e-3 (two overlapping silhouettes: the same approximation, compared
    // against rt:2048).
    let rows = table();
    let mut failures = Vec::new();
    for (family, method, m, tol, note) in &rows {
        assert!(m.n > 100, "{family}: only {} pixels compared", m.n);
        if let Some(f) = check(m, *tol) {
            failures.push(format!("{family} ({note}) / {method}: {f}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Prints the README's "Numerical stability" table:
/// `cargo test --release --test stiff -- --ignored --nocapture table`.
#[test]
#[ignore]
fn table_for_the_readme() {
    println!("| family | case | method | MAE | max | tolerance | pixels |");
    println!("|---|---|---|---:|---:|---:|---:|");
    for (family, method, m, tol, note) in table() {
        let t = match tol {
            Err { mae, max } => format!("{} / {}", sci(mae), sci(max)),
            Blocked(b) => format!("1−V rel. {:.2e} ≤ {}", m.blocked, sci(b)),
        };
        println!("| {family} | {note} | `{method}` | {:.2e} | {:.2e} | {t} | {} |", m.mae, m.max, m.n);
    }
}
