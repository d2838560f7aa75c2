//! Shadow maps, PCF and PCSS (`src/shadowmap`) against exact answers: PCSS on the planar quad
//! parallel to the light (where its blocker estimate and filter are exact, so only the tap count
//! and the map resolution are left), `sm` and `pcf:K` against `hard` outside a boundary band
//! found by ray casting around each pixel's texel (shipped scenes), determinism over thread
//! counts, and bad parameters.

mod common;
use common::*;
use glam::{DVec3, Vec3};
use penumbra::raster::{View, rasterize};
use penumbra::reference::rt::{ShadowBvh, build};
use penumbra::shadowmap::{MapParams, ShadowMap, ShadowMapped, Stride};
use penumbra::{Method, RenderOptions, Renderer, Scene};

fn render_v(scene: &Scene, method: &Method, sequential: bool) -> Vec<Vec3> {
    let r = Renderer::new(scene).unwrap();
    r.render(&r.params(), &RenderOptions { method: method.clone(), sequential, ..Default::default() }).unwrap().vbuffers.remove(0)
}

fn method(s: &str) -> Method {
    Method::parse(s).unwrap()
}

// ------------------------------------------------------------------ PCSS on the analytic quad

/// The largest error `|count/n − area|` of the lattice over axis-aligned boxes on the unit
/// torus (the region of the light a straight-edged occluder hides, after the per-pixel shift,
/// is such a box). Every point lies on the grid `(k + ½)/n` in both coordinates, so the extreme
/// boxes are closed boxes spanning grid points (most points for their area) and open ones
/// reaching to the next grid points (least): both enumerated, O(n⁴).
fn torus_box_discrepancy(points: &[(f32, f32)]) -> f64 {
    let n = points.len();
    let idx: Vec<(usize, usize)> = points.iter().map(|&(x, y)| ((x * n as f32) as usize, (y * n as f32) as usize)).collect();
    let mut by_x = vec![0usize; n];
    for &(i, j) in &idx {
        by_x[i] = j;
    }
    let nf = n as f64;
    let mut worst = 0.0f64;
    for i in 0..n {
        let mut ys = vec![0u32; n];
        for a in 1..=n {
            ys[by_x[(i + a - 1) % n]] += 1; // the x-strip of indices i..i+a-1 (mod n)
            let mut pre = vec![0u32; 2 * n + 1];
            for k in 0..2 * n {
                pre[k + 1] = pre[k] + ys[k % n];
            }
            for j in 0..n {
                for b in 1..=n {
                    let count = (pre[j + b] - pre[j]) as f64 / nf;
                    let closed = (a - 1) as f64 * (b - 1) as f64 / (nf * nf);
                    let open = ((a + 1).min(n) as f64 / nf) * ((b + 1).min(n) as f64 / nf);
                    worst = worst.max(count - closed).max(open - count);
                }
            }
        }
    }
    worst
}

/// PCSS on a 0.8 × 0.8 quad at height 1.5 under a 1 × 1 rect light at height 3, parallel to it
/// and to the ground (receives only): every blocker is at the quad's depth, so the search and
/// the filter cover exactly the light seen through the quad's plane and `V` is the visible
/// fraction of the filter taps (light points). The error bound, per pixel:
/// * taps: the hidden part of the light is a box in the taps' (shifted) unit square, so the
///   count is off by at most the lattice's box discrepancy `D(F)` (computed exactly above); a
///   blocker search that finds none of its B taps hidden misses at most `D(B)` of the light;
/// * map: the kernel reads a grid whose texel is at most `1/(4√F)` of the kernel
///   ([`Stride::for_kernel`]), so each edge of the hidden box moves by at most half of that;
///   the quad's projection from the ground (1.6 wide, larger than the light) has at most two
///   edges across the light, and the kernel-width estimate uses the receiver's distance, not the
///   tap's depth, which is off by up to 25% here: `2 × 1.25 / (8√F)`;
/// * f32 rounding of the directions and depths: 1e-4.
#[test]
fn pcss_matches_the_analytic_quad() {
    let (lc, size) = (Vec3::new(0.0, 3.0, 0.0), 1.0);
    let q = [Vec3::new(-0.4, 1.5, -0.4), Vec3::new(-0.4, 1.5, 0.4), Vec3::new(0.4, 1.5, 0.4), Vec3::new(0.4, 1.5, -0.4)];
    let light = down_light(lc, size, size);
    let sc = scene(vec![ground(4.0), polygon(&q, material(true))], camera(128, 96), light);
    let view = View::new(&sc.camera);
    let (g, _) = rasterize(&sc, &view, true);
    let occ: Vec<DVec3> = q.iter().map(|p| p.as_dvec3()).collect();
    let (u, v) = (DVec3::new(size as f64, 0.0, 0.0), DVec3::new(0.0, 0.0, size as f64));
    for (b, f) in [(16u32, 16u32), (16, 64), (64, 64)] {
        let m = Method::Pcss { blocker: b, filter: f, map: MapParams::default() };
        let vb = render_v(&sc, &m, false);
        let d = |n: u32| torus_box_discrepancy(&penumbra::shadowmap::filter::Lattice::new(n).points);
        let map_term = |n: u32| 2.0 * 1.25 / (8.0 * (n as f64).sqrt());
        let tol = (d(f) + map_term(f)).max(d(b) + map_term(b)) + 1e-4;
        let (mut worst, mut sum, mut pen) = (0.0f64, 0.0f64, 0usize);
        for y in 0..96 {
            for x in 0..128 {
                let Some(hit) = g.hit(x, y) else { continue };
                if hit.mesh != 0 {
                    continue; // the quad itself
                }
                let p = g.point(&view, x, y).unwrap().as_dvec3();
                let a = analytic_visibility(lc.as_dvec3(), u, v, &occ, p);
                let e = (a - vb[(y * 128 + x) as usize].x as f64).abs();
                if a > 1e-6 && a < 1.0 - 1e-6 {
                    pen += 1;
                    sum += e;
                }
                worst = worst.max(e);
            }
        }
        eprintln!("pcss:{b}:{f}: max |V - analytic| = {worst:.4} (bound {tol:.4}), penumbra mean {:.4} over {pen} px", sum / pen as f64);
        assert!(pen > 500, "the test must exercise the penumbra ({pen} px)");
        assert!(worst <= tol, "pcss:{b}:{f}: max |V - analytic| = {worst} > {tol}");
    }
}

// ------------------------------------------------------------- sm and pcf against hard

fn load(name: &str) -> Option<Scene> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name);
    // The bunny is skipped only where its mesh is missing; one that is there must load.
    if name == "bunny.toml" && asset("the bunny", "stanford-bunny/stanford-bunny.obj").is_none() {
        return None;
    }
    let mut s = penumbra::scene::file::load_scene(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
    s.camera.width = 160;
    s.camera.height = 120;
    Some(s)
}

/// Hard occlusion of the segment from `p` to the light centre `l`, leaving `p` by a relative
/// 1e-4 of the distance and stopping as short of `l`.
fn occluded(bvh: &ShadowBvh, p: Vec3, l: Vec3) -> bool {
    let d = l - p;
    bvh.occluded(p + d * 1e-4, d, 0.0, 1.0 - 2e-4)
}

/// Pixels where `sm` (or `pcf:K`, `radius` texels wide) may differ from `hard`: around the
/// receiver's direction, the receiver's plane is probed by rays to the light centre at
/// directions up to `radius` texels away on the map's own face (a 9 × 9 grid); the pixel is in
/// the band unless every probe agrees with the ray at the pixel itself, which must agree with
/// `hard`, and unless no caster lies within twice the bias of any probe point (peter panning).
#[allow(clippy::too_many_arguments)]
fn in_band(map: &ShadowMap, bvh: &ShadowBvh, hard: f32, p: Vec3, n: Vec3, l: Vec3, radius: f32, bias: f32) -> bool {
    let pl = p - l;
    let o = occluded(bvh, p, l);
    if o != (hard < 0.5) {
        return true; // hard's own boundary (its wedges and anchors): not the map's to match
    }
    let Some((_, face)) = map.face_of(pl) else { return true };
    let z = pl.dot(face.f);
    let k = n.dot(pl);
    let t = face.texel_tan();
    for i in -4..=4 {
        for j in -4..=4 {
            let w = pl / z + face.r * (i as f32 * radius * t / 4.0) + face.u * (j as f32 * radius * t / 4.0);
            let s = k / n.dot(w);
            if !(s > 0.0 && s.is_finite()) {
                return true; // the probe misses the receiver's plane: a plane edge-on to the light
            }
            let q = l + w * s;
            let near = q + (l - q) * (2.0 * bias * t * radius.max(1.0));
            if occluded(bvh, q, l) != o || occluded(bvh, near, l) != o {
                return true;
            }
        }
    }
    false
}

/// `sm` (radius 1 texel: nearest lookup) and `pcf:16` (a 4-texel square, radius 2 + 1) equal
/// `hard` on every receiver pixel outside the band where the map's resolution or the bias can
/// decide, on the shipped scenes (the bunny where the assets are present), at 160 × 120, with
/// a 512² map (so the band is wide enough to see). Also: the band is a small part of the image
/// (the test is not vacuous), and there is no acne (a lit receiver facing the light reading its
/// own surface as a blocker is a mismatch outside the band).
#[test]
fn sm_and_pcf_equal_hard_outside_the_boundary_band() {
    let map = MapParams { size: 512, ..MapParams::default() };
    for name in [
        "quad.toml",
        "fig6_simple.toml",
        "fig17_box_large_light.toml",
        "fig18_overlap.toml",
        "default.toml",
        "sphere_light.toml",
        "bunny.toml",
    ] {
        let Some(sc) = load(name) else { continue };
        let r = Renderer::new(&sc).unwrap();
        let scn = r.scene();
        let hard = render_v(scn, &Method::Hard, false);
        let view = View::new(&scn.camera);
        let (g, _) = rasterize(scn, &view, false);
        let bvh = build(scn);
        let l = scn.lights[0].center;
        let sm_method = ShadowMapped::new(penumbra::shadowmap::Lookup::Hard, map);
        let casters = sm_method.casters(scn);
        let smap = ShadowMap::build(scn, &casters, 0, map.size, false, &mut Vec::new());
        for (m, radius) in [(Method::Sm { map }, 1.0f32), (Method::Pcf { taps: 16, map }, 3.0)] {
            let v = render_v(scn, &m, false);
            let (w, h) = (scn.camera.width, scn.camera.height);
            let (mut receivers, mut band, mut mismatched) = (0usize, 0usize, Vec::new());
            for y in 0..h {
                for x in 0..w {
                    let Some(hit) = g.hit(x, y) else { continue };
                    receivers += 1;
                    let i = (y * w + x) as usize;
                    let p = g.point(&view, x, y).unwrap();
                    let [a, b, c] = scn.meshes[hit.mesh as usize].triangle(hit.tri as usize);
                    let nrm = (b - a).cross(c - a).normalize_or(Vec3::Y);
                    let differs = (v[i].x - hard[i].x).abs() > 1e-6;
                    // The band is counted on a sample of pixels (ray casting is the slow part).
                    if differs || (x % 4 == 0 && y % 4 == 0) {
                        let inb = in_band(&smap, &bvh, hard[i].x, p, nrm, l, radius, map.bias);
                        if x % 4 == 0 && y % 4 == 0 && inb {
                            band += 16;
                        }
                        if differs && !inb {
                            mismatched.push((x, y, v[i].x, hard[i].x));
                        }
                    }
                }
            }
            eprintln!(
                "{name} {}: {} px differ from hard outside the band; band ~{:.1}% of {receivers} receivers ({:?})",
                m.label(),
                mismatched.len(),
                100.0 * band as f64 / receivers as f64,
                smap.layout
            );
            assert!(mismatched.is_empty(), "{name} {}: outside the band {:?}", m.label(), &mismatched[..mismatched.len().min(10)]);
            assert!((band as f64) < 0.25 * receivers as f64, "{name}: the band covers {band} of {receivers} px");
        }
    }
}

// ---------------------------------------------------------------------- determinism

/// Every new method gives the same V-buffer, bit for bit, on the sequential gold path and in
/// rayon pools of 2 and 3 threads: on a single frustum (quad), a cube map (the default scene:
/// its ground casts) and a sphere light.
#[test]
fn deterministic_across_thread_counts() {
    for name in ["quad.toml", "default.toml", "sphere_light.toml"] {
        let mut sc = load(name).unwrap();
        sc.camera.width = 96;
        sc.camera.height = 72;
        for m in ["sm", "pcf:16", "pcss", "pcss:8:32@256b2"] {
            let m = method(m);
            let gold = render_v(&sc, &m, true);
            for t in [2, 3] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
                let v = pool.install(|| render_v(&sc, &m, false));
                let same = gold.iter().zip(&v).all(|(a, b)| a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits));
                assert!(same, "{name} {}: {t} threads differ from the sequential path", m.label());
            }
            assert!(gold.iter().any(|v| v.x < 0.5), "{name} {}: some shadow", m.label());
        }
    }
}

// ---------------------------------------------------------------------- parameters

#[test]
fn bad_parameters_are_clear_errors() {
    for (s, want) in [
        ("pcss:0", "'pcss:0': the blocker-search tap count"),
        ("pcss:16:0", "the filter tap count"),
        ("pcss:1:2:3", "expected pcss[:B[:F]]"),
        ("pcf:0", "'pcf:0': the tap count"),
        ("pcf:x", "'pcf:x'"),
        ("sm:4", "unknown method 'sm:4'"),
        ("pcss@100000", "--shadow-map 100000"),
        ("sm@1024b-1", "--shadow-bias -1"),
        ("sm@big", "METHOD@SIZE"),
        ("ssv@1024", "only sm, pcf and pcss"),
    ] {
        let e = Method::parse(s).unwrap_err();
        assert!(e.contains(want), "{s}: {e}");
    }
    assert!(penumbra::shadowmap::parse_size("100000").unwrap_err().contains("--shadow-map 100000"));
    assert!(penumbra::shadowmap::parse_size("8").unwrap_err().contains("16 to 8192"));
    assert!(penumbra::shadowmap::parse_bias("nan").unwrap_err().contains("--shadow-bias"));
    // A library caller building the method directly gets the same error from the render.
    let sc = load("quad.toml").unwrap();
    let m = Method::Sm { map: MapParams { size: 100000, bias: 1.0 } };
    let e = penumbra::render(&sc, &RenderOptions { method: m, ..Default::default() }).unwrap_err().to_string();
    assert!(e.contains("--shadow-map 100000"), "{e}");
    // Labels read back.
    for s in ["sm", "pcf:9", "pcss:16:16", "pcss:8:32@1024b0.5", "sm@4096"] {
        assert_eq!(method(s).label(), s);
    }
    assert_eq!(method("pcss").label(), "pcss:16:16");
    assert_eq!(method("sm").with_map_options(Some(512), None).label(), "sm@512");
}

#[test]
fn the_plan_shows_the_map_only_when_the_method_needs_it() {
    let sc = load("quad.toml").unwrap();
    let plan = |m: &str| penumbra::plan(&sc, &RenderOptions { method: method(m), ..Default::default() }).to_string();
    for m in ["sm", "pcf:16", "pcss@1024"] {
        let p = plan(m);
        assert!(p.contains("shadow map (light 0)") && p.contains("f32 depth"), "{m}:\n{p}");
    }
    assert!(plan("pcss@1024").contains("1024x1024"));
    for m in ["hard", "ssv", "rt:4"] {
        assert!(!plan(m).contains("shadow map"), "{m}");
    }
    // The stride a wide kernel reads at: coarser for wider kernels, never below one texel.
    assert_eq!(Stride::for_kernel(0.001, 16, 0.001, 2048), Stride::ONE);
    assert!(Stride::for_kernel(1.0, 16, 0.001, 2048).s >= 8.0);
}
