//! The BVH builders of `penumbra::reference::tree` (issue 20): a valence-1e5-like fan (long thin
//! triangles sharing one apex) is recognised as degenerate for obvhs' PLOC and built by binned
//! SAH; an ordinary mesh keeps PLOC. The SAH tree is a valid CWBVH (every primitive reachable
//! inside its node boxes, depth under obvhs' 32-entry traversal stack, checked by obvhs'
//! `CwBvh::validate`) even on centres spaced so that SAH would peel one primitive per level,
//! and its any-hit answers are the brute-force ones.

mod common;

use glam::Vec3A;
use obvhs::{aabb::Aabb, cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh, ray::Ray, triangle::Triangle};
use penumbra::reference::tree::{self, Builder};

fn fan(n: usize, h: f32) -> Vec<Triangle> {
    let apex = Vec3A::new(0.0, 1.5, 0.0);
    let rim = |k: usize| {
        let a = k as f32 / n as f32 * std::f32::consts::TAU;
        Vec3A::new(0.5 * a.cos(), 1.5 + h, -0.5 * a.sin())
    };
    (0..n).map(|k| Triangle { v0: apex, v1: rim(k), v2: rim((k + 1) % n) }).collect()
}

/// Shadow-ray-like segments from a ground square to a light square above the fan.
fn rays(count: usize) -> Vec<Ray> {
    let mut g = common::Rng(0x9e3779b97f4a7c15);
    let mut r = move || g.f() as f32;
    (0..count)
        .map(|_| {
            let o = Vec3A::new(r() * 1.4 - 0.7, 0.0, r() * 1.4 - 0.7);
            let l = Vec3A::new(r() - 0.5, 3.0, r() - 0.5);
            Ray::new(o, l - o, 0.0, 1.0)
        })
        .collect()
}

fn agreement(tris: &[Triangle], bvh: &obvhs::cwbvh::CwBvh) -> f64 {
    let rays = rays(4000);
    let mut same = 0;
    for ray in &rays {
        let brute = tris.iter().any(|t| t.intersect(ray) < ray.tmax);
        let tree = !bvh.ray_traverse_miss(*ray, |r, slot| tris[bvh.primitive_indices[slot] as usize].intersect(r));
        same += (brute == tree) as usize;
    }
    same as f64 / rays.len() as f64
}

#[test]
fn fans_are_built_by_sah_and_answer_as_brute_force() {
    for h in [0.0, -0.3] {
        let tris = fan(4000, h);
        let aabbs: Vec<Aabb> = tris.iter().map(|t| t.aabb()).collect();
        assert!(tree::overlap(&aabbs) > tree::DEGENERATE_OVERLAP, "overlap {}", tree::overlap(&aabbs));
        let t = std::time::Instant::now();
        let (bvh, builder) = tree::build(&tris);
        let built = t.elapsed();
        assert_eq!(builder, Builder::Sah);
        let v = bvh.validate(&tris, false);
        assert!(v.max_depth < 32, "depth {}", v.max_depth);
        let a = agreement(&tris, &bvh);
        eprintln!("fan h={h}: built in {built:?}, depth {}, {a} of the rays as brute force", v.max_depth);
        // f32 box tests of flat boxes may differ on a ray grazing a shared edge: 1e-3 slack.
        assert!(a >= 0.999, "fan h={h}: {a}");
    }
}

#[test]
fn an_ordinary_mesh_keeps_ploc() {
    // A 100 × 100 height field: small triangles, overlap in the single digits.
    let n = 100;
    let p = |i: usize, j: usize| Vec3A::new(i as f32 / n as f32, ((i * 7 + j * 3) % 11) as f32 * 0.002, j as f32 / n as f32);
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..n {
            tris.push(Triangle { v0: p(i, j), v1: p(i + 1, j), v2: p(i + 1, j + 1) });
            tris.push(Triangle { v0: p(i, j), v1: p(i + 1, j + 1), v2: p(i, j + 1) });
        }
    }
    let aabbs: Vec<Aabb> = tris.iter().map(|t| t.aabb()).collect();
    assert!(tree::overlap(&aabbs) < 16.0, "overlap {}", tree::overlap(&aabbs));
    let (bvh, builder) = tree::build(&tris);
    assert_eq!(builder, Builder::Ploc);
    bvh.validate(&tris, false);
}

/// Centres at 0.9^k: a best SAH split would cut off one triangle per level (depth ~ n); the
/// depth bound switches to median splits in time.
#[test]
fn sah_depth_stays_under_the_traversal_stack() {
    let tris: Vec<Triangle> = (0..600)
        .map(|k| {
            let x = 0.9f32.powi(k);
            let d = x * 0.01;
            Triangle { v0: Vec3A::new(x, 0.0, 0.0), v1: Vec3A::new(x + d, 0.0, 0.0), v2: Vec3A::new(x, d, d) }
        })
        .collect();
    let aabbs: Vec<Aabb> = tris.iter().map(|t| t.aabb()).collect();
    let bvh = bvh2_to_cwbvh(&tree::build_sah(&aabbs), 3, true, false);
    let v = bvh.validate(&tris, false);
    assert!(v.max_depth < 32, "depth {}", v.max_depth);
    let empty = tree::build_sah(&[]);
    assert!(empty.nodes.is_empty());
}
