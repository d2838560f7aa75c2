//! The prepared scene (`Renderer`): frames with another camera, light or time equal fresh
//! one-shot renders of the same scene bit for bit, for every method; one-off precomputations
//! (adjacency, BVH, coverage texture) happen once per prepared scene, shared where they can be.

use glam::Vec3;
use penumbra::{FrameParams, Method, RenderOptions, Renderer, render};

fn opts(m: Method) -> RenderOptions {
    RenderOptions { method: m, ..Default::default() }
}

fn count(f: &penumbra::Frame, name: &str) -> usize {
    f.stats.times.iter().filter(|(n, _)| n == name).count()
}

#[test]
fn frames_of_a_prepared_scene_equal_one_shot_renders() {
    let mut base = penumbra::scene::file::default_scene();
    base.camera.width = 96;
    base.camera.height = 80;
    let r = Renderer::new(&base).unwrap();
    let methods = [
        Method::Hard,
        Method::Ssv,
        Method::SsvTex { n: 8, filter: penumbra::coverage::texture::Filter::Bilinear },
        Method::Rt { samples: 4 },
        Method::Accum { samples: 4 },
        Method::SsvDc { samples: 16 },
    ];
    for step in 0..3 {
        // Move the camera and the light, resize the light.
        let mut p: FrameParams = r.params();
        p.camera.eye += Vec3::new(0.3 * step as f32, -0.2 * step as f32, 0.1);
        p.lights[0].center += Vec3::new(0.25 * step as f32, 0.0, -0.1 * step as f32);
        if let penumbra::scene::LightShape::Rect { u, v } = &mut p.lights[0].shape {
            *u *= 1.0 + 0.3 * step as f32;
            *v *= 1.0 - 0.2 * step as f32;
        }
        let mut fresh = base.clone();
        fresh.camera = p.camera.clone();
        fresh.lights = p.lights.clone();
        for m in &methods {
            let a = r.render(&p, &opts(m.clone())).unwrap();
            let b = render(&fresh, &opts(m.clone())).unwrap();
            assert_eq!(a.vbuffers, b.vbuffers, "{} step {step}", m.label());
            assert_eq!(a.color, b.color, "{} step {step}", m.label());
        }
    }
}

#[test]
fn one_off_precomputations_run_once_per_prepared_scene() {
    let mut sc = penumbra::scene::file::default_scene();
    sc.camera.width = 64;
    sc.camera.height = 48;
    let r = Renderer::new(&sc).unwrap();
    let mut p = r.params();
    // Adjacency: in the first shadow-volume frame only, whichever method asks first.
    let f = r.render(&p, &opts(Method::Hard)).unwrap();
    assert_eq!(count(&f, "prepare"), 1);
    for m in [Method::Ssv, Method::Hard, Method::Accum { samples: 2 }] {
        assert_eq!(count(&r.render(&p, &opts(m)).unwrap(), "prepare"), 0);
    }
    // The BVH: built by the first rt frame, reused by every sample count.
    assert_eq!(count(&r.render(&p, &opts(Method::Rt { samples: 2 })).unwrap(), "setup"), 1);
    assert_eq!(count(&r.render(&p, &opts(Method::Rt { samples: 8 })).unwrap(), "setup"), 0);
    // ssv-dc: its anchor BVH and edge triangles in the first frame (two setups), none after.
    let dc = opts(Method::SsvDc { samples: 4 });
    assert_eq!(count(&r.render(&p, &dc).unwrap(), "setup"), 2);
    assert_eq!(count(&r.render(&p, &dc).unwrap(), "setup"), 0);
    // A coverage texture: rebuilt when the light's size changes, not when it moves.
    let tex = opts(Method::SsvTex { n: 8, filter: penumbra::coverage::texture::Filter::Quadrilinear });
    assert_eq!(count(&r.render(&p, &tex).unwrap(), "setup"), 1);
    p.lights[0].center.x += 0.2;
    assert_eq!(count(&r.render(&p, &tex).unwrap(), "setup"), 0);
    if let penumbra::scene::LightShape::Rect { u, .. } = &mut p.lights[0].shape {
        *u *= 1.5;
    }
    assert_eq!(count(&r.render(&p, &tex).unwrap(), "setup"), 1);
}
