//! The anchor of depth complexity sampling: takes the casters and a receiver point `p`,
//! produces the count `d(q)` at a generic point `q` of the light — the cap triangles of `q`
//! (facing `q`; two-sided ones always) that the segment `q → p` crosses, `p`'s own triangle left
//! out — by one counting ray through an obvhs CWBVH and the watertight segment test of
//! [`crate::silhouette`].
//!
//! Why not pass 1's count at the light centre: where the centre lies in (or within rounding of)
//! the plane of `p` and an edge — systematically on a receiver triangle whose plane passes
//! through the centre — pass 1 and the per-sample updates would take that tie two different
//! ways and every sample on one side would be off by the edge's multiplicity. A point `q`
//! drawn per pixel from a hash is in no such plane but by measure-zero chance.

use crate::scene::Scene;
use crate::silhouette::Adjacency;
use glam::{DVec3, Vec3A};
use obvhs::{cwbvh::CwBvh, ray::Ray, triangle::Triangle};
use std::time::{Duration, Instant};

/// One caster triangle as the counting ray needs it.
#[derive(Clone, Copy, Debug)]
struct Tri {
    p: [DVec3; 3],
    id: (u32, u32),
    two_sided: bool,
}

/// CWBVH over every non-degenerate caster triangle (welded positions, as the silhouettes use),
/// copies of an earlier triangle of the same mesh left out as the silhouettes leave them out
/// ([`Adjacency::skipped`]: a face stored twice casts once, and counting it twice would put
/// every sample behind it one crossing off).
pub struct AnchorBvh {
    bvh: Option<CwBvh>,
    tris: Vec<Tri>,
    pub build_time: Duration,
}

impl AnchorBvh {
    /// `adjacency[i]`: mesh `i`'s, `Some` for every caster mesh (as ssv-dc's context has it).
    pub fn build(scene: &Scene, adjacency: &[Option<Adjacency>]) -> AnchorBvh {
        let start = Instant::now();
        let mut tris = Vec::new();
        for (mi, m) in scene.meshes.iter().enumerate().filter(|(_, m)| m.material.casts_shadow) {
            let adj = adjacency.get(mi).and_then(Option::as_ref);
            for (t, tri) in m.topology.iter().enumerate() {
                if adj.is_some_and(|a| a.skipped(t)) {
                    continue;
                }
                let p = tri.map(|i| m.positions[i as usize].as_dvec3());
                if (p[1] - p[0]).cross(p[2] - p[0]) != DVec3::ZERO {
                    tris.push(Tri { p, id: (mi as u32, t as u32), two_sided: m.material.two_sided });
                }
            }
        }
        if tris.is_empty() {
            return AnchorBvh { bvh: None, tris, build_time: start.elapsed() };
        }
        let input: Vec<Triangle> = tris
            .iter()
            .map(|t| Triangle { v0: t.p[0].as_vec3().into(), v1: t.p[1].as_vec3().into(), v2: t.p[2].as_vec3().into() })
            .collect();
        let (bvh, _) = crate::reference::tree::build(&input);
        let tris = bvh.primitive_indices.iter().map(|&i| tris[i as usize]).collect();
        AnchorBvh { bvh: Some(bvh), tris, build_time: start.elapsed() }
    }

    /// `d(q)`: the cap triangles of `q` crossed by the segment `q → p`, triangle `own` left out.
    pub fn count(&self, q: DVec3, p: DVec3, own: (u32, u32)) -> i32 {
        let Some(bvh) = &self.bvh else { return 0 };
        let d = p - q;
        // The boxes are tested in f32: a small margin past both ends (the exact test decides).
        let ray = Ray::new(Vec3A::from(q.as_vec3()), Vec3A::from(d.as_vec3()), -1e-3, 1.0 + 1e-3);
        let mut n = 0;
        bvh.ray_traverse_anyhit(ray, |_, slot| {
            let t = &self.tris[slot];
            if t.id == own {
                return;
            }
            let f = (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]).dot(q - t.p[0]);
            if (f > 0.0 || (f < 0.0 && t.two_sided)) && crate::silhouette::segment_crosses(q, p, t.p) {
                n += 1;
            }
        });
        n
    }
}
