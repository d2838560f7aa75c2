//! The packet (SIMD) paths against their scalar gold versions: pass 2's coverage kernel lane by
//! lane on random edges and receiver points (stiff cases and NaN lanes included), its run-time
//! dispatched build against the portable build (bit for bit), whole V-buffers of every shipped
//! scene, pass 1's packet rows against a per-pixel loop (bit for bit), and the fast wedge
//! rectangle against the plane-triple enumeration.

mod common;
use common::Rng;
use penumbra::coverage::packet::{LANES, PacketEdge, rect_coverage_row, rect_coverage_row_portable};
use penumbra::coverage::rect_edge_coverage;
use penumbra::pass2::Kernel;
use penumbra::{Method, RenderOptions, render};
use std::path::Path;

/// Random packets: half the points near the light's footprint, edges between the points and the
/// light, some crossing the light plane or level with the point (W = 0), some NaN lanes, and
/// points exactly on the quad plane (s from an exact zero).
fn random_packet(r: &mut Rng) -> (f32, f32, [f32; 3], [f32; 3], [[f32; LANES]; 3], [f32; LANES], [bool; LANES]) {
    let (hu, hv) = (r.range(0.05, 1.5) as f32, r.range(0.05, 1.5) as f32);
    let f = |r: &mut Rng, a: f64, b: f64| r.range(a, b) as f32;
    let e0 = [f(r, -2.0, 2.0), f(r, -2.0, 2.0), f(r, -0.3, 2.5)];
    let mut e1 = [f(r, -2.0, 2.0), f(r, -2.0, 2.0), f(r, -0.3, 2.5)];
    if r.f() < 0.1 {
        e1 = [e0[0] + f(r, -1e-3, 1e-3), e0[1] + f(r, -1e-3, 1e-3), e0[2]]; // tiny edge
    }
    let mut p = [[0.0f32; LANES]; 3];
    let mut s = [0.0f32; LANES];
    let mut on_plane = [false; LANES];
    for i in 0..LANES {
        let mut q = [f(r, -3.0, 3.0), f(r, -3.0, 3.0), f(r, -0.2, 4.0)];
        if r.f() < 0.1 {
            q[2] = e0[2]; // level with an endpoint
        }
        if r.f() < 0.05 {
            q = [f32::NAN; 3];
        }
        let n = glam::Vec3::from(e0).cross(e1.into());
        let side = n.dot(q.into());
        s[i] = if side >= 0.0 { 1.0 } else { -1.0 };
        if r.f() < 0.05 {
            // p on the quad's plane (through the light centre, the origin here), up to rounding:
            // pass 1's side test may then say either side, and both must be well defined.
            let (al, be) = (f(r, 0.0, 1.5), f(r, 0.0, 1.5));
            q = [al * e0[0] + be * e1[0], al * e0[1] + be * e1[1], al * e0[2] + be * e1[2]];
            s[i] = if r.f() < 0.5 { 1.0 } else { -1.0 };
            on_plane[i] = true;
        }
        for k in 0..3 {
            p[k][i] = q[k];
        }
    }
    (hu, hv, e0, e1, p, s, on_plane)
}

#[test]
fn packet_kernel_matches_scalar_kernel_lane_by_lane() {
    let mut r = Rng(0x5eed_0008);
    let (mut worst, mut worst_abs, mut nonzero, mut cases) = (0.0f64, 0.0f32, 0, 0);
    let (mut worst_packet, mut worst_scalar) = (0.0f64, 0.0f64);
    for _ in 0..20_000 {
        let (hu, hv, e0, e1, p, s, on_plane) = random_packet(&mut r);
        let live = std::array::from_fn(|i| (!p[0][i].is_nan()) as u32);
        let packet = PacketEdge::new(e0, e1);
        let got = match &packet {
            Some(e) => rect_coverage_row(hu, hv, e, &p[0], &p[1], &p[2], &s, &live),
            None => [0.0; LANES],
        };
        for i in 0..LANES {
            let want = rect_edge_coverage(hu, hv, [p[0][i], p[1][i], p[2][i]], e0, e1, s[i]);
            if live[i] == 0 {
                assert_eq!(got[i], 0.0, "masked lane must be 0");
                continue;
            }
            assert!(got[i].is_finite() && (0.0..=1.0).contains(&got[i]), "lane {i}: {}", got[i]);
            if on_plane[i] {
                // On the plane the coverage jumps between its two one-sided limits, so rounding
                // may pick either: only a well-defined value is required there.
                continue;
            }
            cases += 1;
            if want > 1e-4 && want < 1.0 - 1e-4 {
                nonzero += 1;
            }
            // The f64 kernel is the arbiter: both f32 evaluations err by rounding only.
            let exact = rect_edge_coverage(
                hu as f64,
                hv as f64,
                [p[0][i], p[1][i], p[2][i]].map(f64::from),
                e0.map(f64::from),
                e1.map(f64::from),
                s[i] as f64,
            );
            // The condition of the projection: a receiver at height h_p above the light plane
            // magnifies input rounding (~6e-8 of the edge's size) by ~1/h_p.
            // |h_p|: receivers below the light plane (h_p < 0, drawn down to -0.2) magnify it
            // too (1 + 1/h_p was negative there, so those lanes never raised the worst).
            let cond = 1.0 + 1.0 / (p[2][i] as f64).abs();
            worst_packet = worst_packet.max((got[i] as f64 - exact).abs() / cond);
            worst_scalar = worst_scalar.max((want as f64 - exact).abs() / cond);
            worst = worst.max((got[i] as f64 - want as f64).abs() / cond);
            worst_abs = worst_abs.max((got[i] - want).abs());
        }
    }
    // Both are f32 evaluations of the same area by different formulas (polygon clipping vs
    // Green's theorem), so against the f64 kernel they err by rounding only, and by the
    // conditioning of the projection from p: errors are measured relative to 1 + 1/h_p (a
    // receiver at height h_p above the light plane magnifies the inputs' rounding by ~1/h_p;
    // the random cases go down to h_p ~ 1e-4, where both kernels err by ~1e-3 absolute).
    // Measured: 1.01e-5 for both at worst (tiny edges, p level with an endpoint), and 3.2e-6
    // between them (7.9e-4 absolute, at h_p ~ 1e-4). The packet kernel must be no less
    // accurate than the scalar one (25% slack for the different rounding paths) and within
    // 1.5e-5, and within 5e-6 of the scalar kernel. A wrong side, a missed clip, a wrong sign
    // or a wrong exact reject errs by ≥ 1e-2 on many of the ~600k lanes.
    eprintln!("worst vs f64: packet {worst_packet:e}, scalar {worst_scalar:e}; packet vs scalar {worst:e} (absolute {worst_abs:e})");
    assert!(nonzero > 20_000, "{nonzero} of {cases} lanes with partial coverage");
    assert!(worst_packet <= 1.25 * worst_scalar + 1e-7, "worst |packet - f64| = {worst_packet:e}, scalar {worst_scalar:e}");
    assert!(worst_packet < 1.5e-5, "worst |packet - f64| = {worst_packet:e}");
    assert!(worst < 5e-6, "worst |packet - scalar| / (1 + 1/|h_p|) = {worst:e}");
}

#[test]
fn dispatched_simd_build_equals_portable_build_bit_for_bit() {
    let mut r = Rng(0x5eed_0009);
    for _ in 0..5_000 {
        let (hu, hv, e0, e1, p, s, _) = random_packet(&mut r);
        let Some(e) = PacketEdge::new(e0, e1) else { continue };
        let live = [1u32; LANES];
        let a = rect_coverage_row(hu, hv, &e, &p[0], &p[1], &p[2], &s, &live);
        let b = rect_coverage_row_portable(hu, hv, &e, &p[0], &p[1], &p[2], &s, &live);
        assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits));
    }
}

/// A huge light: the packets of a unit-scale light scaled by 2^30 (coordinates ~1e9, where the
/// unscaled f32 kernel overflows) give the unit-scale bits, as the scalar kernel does
/// (`penumbra::coverage::rescale`: power-of-two scaling is exact).
#[test]
fn packets_of_a_huge_light_give_the_bits_at_unit_scale() {
    let mut r = Rng(0x5eed_0021);
    let k = 2f32.powi(30);
    let mut nonzero = 0;
    for _ in 0..2_000 {
        let (hu, hv, e0, e1, p, s, _) = random_packet(&mut r);
        let Some(e) = PacketEdge::new(e0, e1) else { continue };
        let live = [1u32; LANES];
        let a = rect_coverage_row(hu, hv, &e, &p[0], &p[1], &p[2], &s, &live);
        let ek = PacketEdge::new(e0.map(|c| c * k), e1.map(|c| c * k)).unwrap();
        let pk = p.map(|row| row.map(|c| c * k));
        let b = rect_coverage_row(hu * k, hv * k, &ek, &pk[0], &pk[1], &pk[2], &s, &live);
        assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits));
        nonzero += a.iter().filter(|&&c| c > 0.0).count();
    }
    assert!(nonzero > 1_000, "{nonzero}");
}

/// Every shipped scene (and the bunny where ../shared/assets has it): ssv with the packet
/// kernel equals ssv with the scalar gold kernel within 3e-6 on every pixel.
#[test]
fn packet_pass2_equals_scalar_pass2_on_every_scene() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut scenes = vec![("default".to_string(), penumbra::scene::file::default_scene())];
    for name in ["fig6_simple", "fig15_sphere_grid", "fig17_box_large_light", "fig18_overlap", "quad", "sphere_light", "bunny"] {
        // The bunny is skipped only where its mesh is missing; one that is there must load.
        if name == "bunny" && common::asset("packet pass 2 on the bunny", "stanford-bunny/stanford-bunny.obj").is_none() {
            continue;
        }
        match penumbra::scene::file::load_scene(&dir.join(format!("{name}.toml"))) {
            Ok(s) => scenes.push((name.to_string(), s)),
            Err(e) => panic!("{name}: {e}"),
        }
    }
    for (name, mut sc) in scenes {
        sc.camera.width = 256;
        sc.camera.height = 256;
        let run = |kernel| render(&sc, &RenderOptions { method: Method::Ssv, kernel, ..Default::default() }).unwrap();
        let (a, b) = (run(Kernel::Packet), run(Kernel::Scalar));
        assert_eq!(a.stats.pixel_wedge_evaluations, b.stats.pixel_wedge_evaluations, "{name}: same in-wedge decisions");
        let worst = a.vbuffers[0].iter().zip(&b.vbuffers[0]).map(|(x, y)| (*x - *y).abs().max_element()).fold(0.0f32, f32::max);
        // Per pixel the wedges' contributions add up, each differing by rounding (test above):
        // measured ≤ 8.9e-7 on the shipped scenes, 1.5e-6 on the bunny.
        assert!(worst <= 3e-6, "{name}: max |ΔV| = {worst:e}");
        eprintln!("{name}: max |ΔV| packet vs scalar = {worst:e}");
    }
}

/// The polytope-clipping wedge rectangle equals the plane-triple enumeration (the slow oracle)
/// on every wedge of the shipped scenes, up to the one-pixel slack either may take at a pixel
/// centre exactly on the boundary.
#[test]
fn clipped_wedge_rect_equals_enumerated_rect() {
    use penumbra::pass2::{Emitter, LightFrame, build_wedges, wedge_rect, wedge_rect_enumerated};
    use penumbra::scene::LightShape;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut scenes = vec![penumbra::scene::file::default_scene()];
    for name in ["fig6_simple", "fig15_sphere_grid", "fig17_box_large_light", "sphere_light"] {
        scenes.push(penumbra::scene::file::load_scene(&dir.join(format!("{name}.toml"))).unwrap());
    }
    let (mut n, mut exact) = (0, 0);
    for mut sc in scenes {
        sc.camera.width = 200;
        sc.camera.height = 150;
        // Also from a camera inside the scene, where the near plane cuts wedges.
        for eye in [sc.camera.eye, glam::Vec3::new(0.3, 0.35, 0.2)] {
            sc.camera.eye = eye;
            let view = penumbra::raster::View::new(&sc.camera);
            let (gbuf, _) = penumbra::raster::rasterize(&sc, &view, true);
            let Some(bounds) = gbuf.receiver_bounds(&view) else { continue };
            let adj = penumbra::silhouette::adjacency_for(&sc);
            let l = &sc.lights[0];
            let sil = penumbra::silhouette::find(&sc, &adj, l.center, view.eye);
            let quads: Vec<_> = sil.edges.iter().map(|e| penumbra::pass1::ShadowQuad::new(e, l.center)).collect();
            let emitter = match l.shape {
                LightShape::Rect { u, v } => Emitter::Rect(LightFrame::rect(l.center, u, v)),
                LightShape::Sphere { radius } => Emitter::Sphere { c: l.center, r: radius },
            };
            for w in build_wedges(&quads, &emitter) {
                let (a, b) = (wedge_rect(&view, &w, &bounds), wedge_rect_enumerated(&view, &w, &bounds));
                n += 1;
                match (a, b) {
                    (None, None) => exact += 1,
                    (Some(a), Some(b)) => {
                        let d =
                            [a.x0 as i64 - b.x0 as i64, a.y0 as i64 - b.y0 as i64, a.x1 as i64 - b.x1 as i64, a.y1 as i64 - b.y1 as i64];
                        assert!(d.iter().all(|d| d.abs() <= 1), "{a:?} vs {b:?}");
                        // Never smaller than the oracle by more than that pixel of slack.
                        exact += (d == [0; 4]) as usize;
                    }
                    (a, b) => panic!("one is empty: {a:?} vs {b:?}"),
                }
            }
        }
    }
    assert!(n > 500, "{n} wedges");
    assert!(exact as f64 >= 0.99 * n as f64, "{exact} of {n} identical");
}

/// Pass 1 in packets equals the per-pixel definition (start at 1 − eye count, add each quad's
/// delta where the eye ray crosses it before p) bit for bit, on every shipped scene and from a
/// camera inside the scene.
#[test]
fn packet_pass1_equals_per_pixel_pass1() {
    use penumbra::pass1::{ShadowQuad, line_footprint, render as pass1, setup_quad};
    use penumbra::raster::tiles::TiledBuffer;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut scenes = vec![penumbra::scene::file::default_scene()];
    for name in ["fig6_simple", "fig15_sphere_grid", "fig18_overlap", "sphere_light"] {
        scenes.push(penumbra::scene::file::load_scene(&dir.join(format!("{name}.toml"))).unwrap());
    }
    let mut crossed = 0;
    for mut sc in scenes {
        sc.camera.width = 97;
        sc.camera.height = 61;
        for eye in [sc.camera.eye, glam::Vec3::new(0.3, 0.35, 0.2)] {
            sc.camera.eye = eye;
            let view = penumbra::raster::View::new(&sc.camera);
            let (gbuf, _) = penumbra::raster::rasterize(&sc, &view, true);
            let tb = gbuf.tile_bounds(&view);
            let Some(bounds) = penumbra::raster::union_of(&tb) else { continue };
            let adj = penumbra::silhouette::adjacency_for(&sc);
            let l = &sc.lights[0];
            let sil = penumbra::silhouette::find(&sc, &adj, l.center, view.eye);
            let quads: Vec<ShadowQuad> = sil.edges.iter().map(|e| ShadowQuad::new(e, l.center)).collect();
            let start = 1.0 - sil.eye_count as f32;
            let mut v = TiledBuffer::new(view.width, view.height, start);
            pass1(&quads, &view, &gbuf, &tb, &mut v, false);
            let setups: Vec<_> = quads.iter().map(|q| setup_quad(&view, q, &bounds)).collect();
            for y in 0..view.height {
                for x in 0..view.width {
                    let Some(p) = gbuf.point(&view, x, y) else { continue };
                    let mut want = start;
                    for (q, s) in quads.iter().zip(&setups) {
                        let Some(s) = s else { continue };
                        if x < s.rect.x0 || x >= s.rect.x1 || y < s.rect.y0 || y >= s.rect.y1 {
                            continue;
                        }
                        let yf = y as f32;
                        let rows = [s.edges[0].row(yf), s.edges[1].row(yf), s.edges[2].row(yf), s.edges[3].row(yf)];
                        if (q.side(p) >= 0.0) != s.eye_positive && line_footprint(&s.edges, x as f32, &rows) {
                            want += s.delta;
                            crossed += 1;
                        }
                    }
                    assert_eq!(v.get(x, y).to_bits(), want.to_bits(), "pixel ({x}, {y})");
                }
            }
        }
    }
    assert!(crossed > 1000, "{crossed} crossings");
}
