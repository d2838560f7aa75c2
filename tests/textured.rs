//! Coverage textures (§3.3) and textured lights against exact coverage and the reference, per
//! colour channel: the two-colour light of the paper's Figure 12 and the "16 small lights"
//! texture of Figure 13; video-textured lights render frame sequences without rebuilding a
//! coverage texture for a repeated frame.

mod common;
use common::*;
use glam::Vec3;
use penumbra::scene::{LightTexture, VideoTexture};
use penumbra::{Method, RenderOptions, render};
use std::sync::Arc;

fn quad_scene() -> penumbra::Scene {
    let h = 1.5;
    let q = [Vec3::new(-0.4, h, -0.4), Vec3::new(-0.4, h, 0.4), Vec3::new(0.4, h, 0.4), Vec3::new(0.4, h, -0.4)];
    scene(vec![ground(4.0), polygon(&q, material(true))], camera(96, 72), down_light(Vec3::new(0.3, 3.0, 0.2), 1.2, 1.2))
}

fn v(sc: &penumbra::Scene, m: Method) -> Vec<Vec3> {
    render(sc, &RenderOptions { method: m, ..Default::default() }).unwrap().vbuffers[0].clone()
}

fn mask(sc: &penumbra::Scene) -> Vec<bool> {
    let view = penumbra::raster::View::new(&sc.camera);
    let (g, _) = penumbra::raster::rasterize(sc, &view, true);
    g.pixels.to_row_major().iter().map(|p| p.is_hit() && p.mesh == 0).collect()
}

fn channel(v: &[Vec3], c: usize) -> Vec<f32> {
    v.iter().map(|x| x[c]).collect()
}

#[test]
fn texture_lookup_converges_to_exact_coverage_in_the_image() {
    let sc = quad_scene();
    let m = mask(&sc);
    let exact = channel(&v(&sc, Method::Ssv), 0);
    let mut last = f64::INFINITY;
    for n in [16, 32, 64] {
        let t = channel(&v(&sc, Method::SsvTex { n, filter: penumbra::coverage::texture::Filter::Quadrilinear }), 0);
        let e = penumbra::metrics::compare(&exact, &t, &m);
        eprintln!("ssv-tex:{n}:quad vs exact: MAE {:.2e} p99 {:.2e} max {:.2e}", e.mae, e.p99_abs, e.max_abs);
        assert!(e.mae < last, "error must fall with n");
        last = e.mae;
        if n == 32 {
            // Measured at n = 32 (node sampling): MAE 1.9e-5, p99 6.4e-4, max 4.5e-3 — within
            // the lookup bounds (1e-3 mean, 1e-2 max) for whole images. With texel-centre
            // sampling and no exact fallback near the light centre the max was 7.8e-2.
            assert!(e.mae < 5e-5 && e.p99_abs < 1.5e-3 && e.max_abs < 1e-2, "n=32: MAE {} p99 {} max {}", e.mae, e.p99_abs, e.max_abs);
        }
    }
}

#[test]
fn two_colour_light_fig12_matches_reference_per_channel() {
    let mut sc = quad_scene();
    // Left half red, right half blue (a 2×1 texture).
    sc.lights[0].texture =
        Some(Arc::new(LightTexture { width: 2, height: 1, texels: vec![Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 1.0)] }));
    let m = mask(&sc);
    let (ssv, rt) = (v(&sc, Method::Ssv), v(&sc, Method::Rt { samples: 1024 }));
    for c in [0, 2] {
        let e = penumbra::metrics::compare(&channel(&rt, c), &channel(&ssv, c), &m);
        eprintln!("fig12 channel {c}: MAE {:.2e} max {:.3} penumbra px {}", e.mae, e.max_abs, e.penumbra_pixels);
        assert!(e.penumbra_pixels > 300);
        // Exact geometry (planar convex occluder); left: the 32² texture's discretization plus
        // the reference's noise (rt:1024 on half a light). Measured MAE 4.2e-4 / 9.2e-4, max
        // 0.029 / 0.035.
        assert!(e.mae < 1.5e-3 && e.max_abs < 0.05, "channel {c}: MAE {} max {}", e.mae, e.max_abs);
    }
    // The light emits no green: nothing to occlude, V = 1 in that channel (as in the reference).
    assert!(ssv.iter().all(|v| v.y == 1.0) && rt.iter().all(|v| v.y == 1.0));
    // The shadows are coloured: somewhere red is occluded but blue is not, and vice versa.
    let red_only = ssv.iter().zip(&m).filter(|(v, k)| **k && v.x < 0.3 && v.z > 0.7).count();
    let blue_only = ssv.iter().zip(&m).filter(|(v, k)| **k && v.z < 0.3 && v.x > 0.7).count();
    assert!(red_only > 20 && blue_only > 20, "{red_only} {blue_only}");
}

#[test]
fn sixteen_small_lights_fig13_matches_reference() {
    let mut sc = quad_scene();
    let n = 16;
    let texels = (0..n * n).map(|i| if (i % n) % 4 == 1 && (i / n) % 4 == 1 { Vec3::ONE } else { Vec3::ZERO }).collect();
    sc.lights[0].texture = Some(Arc::new(LightTexture { width: n as u32, height: n as u32, texels }));
    let m = mask(&sc);
    let rt = channel(&v(&sc, Method::Rt { samples: 1024 }), 1);
    let mut errs = Vec::new();
    for tn in [32u32, 64] {
        let t = channel(&v(&sc, Method::SsvTex { n: tn, filter: penumbra::coverage::texture::Filter::Quadrilinear }), 1);
        let e = penumbra::metrics::compare(&rt, &t, &m);
        eprintln!("fig13 ssv-tex:{tn}:quad vs rt:1024: MAE {:.2e} max {:.3}", e.mae, e.max_abs);
        errs.push(e);
    }
    // The paper reports sampling artifacts here at n = 32 (each small light is 1/4 of a
    // coverage texel column); a finer texture must reduce them.
    // Measured: n = 32 MAE 6.6e-4 (max 0.037), n = 64 MAE 2.4e-4 (max 0.020).
    assert!(errs[0].mae < 1.2e-3, "n=32 MAE {}", errs[0].mae);
    assert!(errs[1].mae < errs[0].mae * 0.8, "n=64 must be better: {} vs {}", errs[1].mae, errs[0].mae);
}

#[test]
fn video_light_renders_frames_and_reuses_repeated_textures() {
    let mut sc = quad_scene();
    let frame = |c: Vec3| Arc::new(LightTexture { width: 2, height: 2, texels: vec![c, Vec3::ZERO, Vec3::ZERO, c] });
    let frames = vec![frame(Vec3::X), frame(Vec3::Y), frame(Vec3::Z)];
    sc.lights[0].video = Some(VideoTexture { frames, fps: 1.0 });
    let renderer = penumbra::Renderer::new(&sc).unwrap();
    let opts = RenderOptions::default();
    let mut params = renderer.params();
    let (mut vs, mut builds) = (Vec::new(), 0);
    for f in 0..6 {
        params.time = f as f64;
        let fr = renderer.render(&params, &opts).unwrap();
        builds += fr.stats.times.iter().filter(|(n, _)| n == "setup").count();
        vs.push(fr.vbuffers[0].clone());
    }
    assert_eq!(builds, 3, "frames 3..6 repeat 0..3: no rebuild");
    assert_eq!(vs[0], vs[3]);
    assert_ne!(vs[0], vs[1]);
}

#[test]
fn plan_lists_only_what_the_scene_needs() {
    let sc = quad_scene();
    let p = penumbra::plan(&sc, &RenderOptions::default());
    let text = p.to_string();
    assert!(text.contains("exact clipping coverage"), "{text}");
    assert!(p.left_out.iter().any(|l| l.contains("coverage texture")), "{text}");
    assert!(p.left_out.iter().any(|l| l.contains("RGB V-buffer")), "{text}");
    assert!(p.left_out.iter().any(|l| l.contains("receiver-only")), "{text}");
    // A textured light needs the texture and an RGB V-buffer: 3 × 4 bytes per pixel more.
    let mut tex = sc.clone();
    tex.lights[0].texture = Some(Arc::new(LightTexture { width: 2, height: 1, texels: vec![Vec3::X, Vec3::Z] }));
    let pt = penumbra::plan(&tex, &RenderOptions::default());
    assert!(pt.stages.iter().any(|(s, w)| s.contains("coverage texture") && w.contains("3 channel")), "{pt}");
    assert!(pt.total_bytes() > p.total_bytes() + 32u64.pow(4) * 12);
    // No caster: every shadow pass is left out, and the render agrees (V = 1).
    let mut none = sc.clone();
    Arc::make_mut(&mut none.meshes)[1].material.casts_shadow = false;
    let pn = penumbra::plan(&none, &RenderOptions::default());
    assert!(pn.left_out.iter().any(|l| l.contains("no mesh casts")), "{pn}");
    assert!(!pn.stages.iter().any(|(s, _)| s.contains("pass")), "{pn}");
    let f = render(&none, &RenderOptions::default()).unwrap();
    assert!(f.vbuffers[0].iter().all(|v| *v == Vec3::ONE) && f.stats.wedges == 0);
}

/// A 1024² light texture: the coverage texture is built from its 128² box-filtered copy (the
/// build would take ~12 s at full size), which keeps the light's total emission, and the image
/// stays within the same bounds of the ray tracer, which samples the full-size texture.
#[test]
fn large_light_texture_is_downsampled_for_the_coverage_texture() {
    let n = 1024u32;
    // Smooth gradient plus a fine checker (detail below the 128² resolution).
    let tex = gradient_checker_texture(n, 0.2);
    let small = penumbra::volumes::downsample(&tex, penumbra::volumes::MAX_LIGHT_TEXELS).unwrap();
    assert_eq!((small.width, small.height), (128, 128));
    let mean = |t: &LightTexture| t.texels.iter().map(|c| c.as_dvec3()).sum::<glam::DVec3>() / t.texels.len() as f64;
    let (a, b) = (mean(&tex), mean(&small));
    assert!((a - b).abs().max_element() < 1e-5 * a.max_element(), "emission changed: {a} vs {b}");
    assert!(penumbra::volumes::downsample(&small, 128).is_none(), "a small texture is left alone");
    let mut sc = quad_scene();
    sc.lights[0].texture = Some(Arc::new(tex));
    let m = mask(&sc);
    let (ssv, rt) = (v(&sc, Method::Ssv), v(&sc, Method::Rt { samples: 1024 }));
    for c in 0..3 {
        let e = penumbra::metrics::compare(&channel(&rt, c), &channel(&ssv, c), &m);
        eprintln!("1024² light channel {c}: MAE {:.2e} max {:.3}", e.mae, e.max_abs);
        // The fig12 bounds: the 32² coverage texture's discretization dominates; the merged
        // texels (2×2 checker averaged away) add less than the reference's noise.
        assert!(e.mae < 1.5e-3 && e.max_abs < 0.05, "channel {c}: MAE {} max {}", e.mae, e.max_abs);
    }
}
