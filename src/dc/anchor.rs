//! The anchor of depth complexity sampling: takes the casters and a receiver point `p`,
//! produces the count `d(q)` at a generic point `q` of the light — the cap triangles of `q`
//! (facing `q`; two-sided ones always) that the segment `q → p` crosses, `p`'s own triangle left
//! out — by one counting ray through the prepared scene's shadow-ray CWBVH
//! ([`crate::reference::rt::ShadowBvh`], whose slots also hold each triangle on the welded
//! topology) and the watertight segment test of [`crate::silhouette`].
//!
//! Why not pass 1's count at the light centre: where the centre lies in (or within rounding of)
//! the plane of `p` and an edge — systematically on a receiver triangle whose plane passes
//! through the centre — pass 1 and the per-sample updates would take that tie two different
//! ways and every sample on one side would be off by the edge's multiplicity. A point `q`
//! drawn per pixel from a hash is in no such plane but by measure-zero chance.

use crate::reference::rt::ShadowBvh;
use crate::scene::Scene;
use crate::silhouette::Adjacency;
use glam::{DVec3, Vec3A};
use obvhs::ray::Ray;
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

/// The counting view of the shadow-ray BVH: every non-degenerate caster triangle (welded
/// positions, as the silhouettes use), copies of an earlier triangle of the same mesh left out
/// as the silhouettes leave them out ([`Adjacency::skipped`]: a face stored twice casts once, and
/// counting it twice would put every sample behind it one crossing off).
pub struct AnchorBvh {
    shared: Arc<OnceLock<ShadowBvh>>,
    /// Per BVH slot: the count skips it (degenerate, or a copy).
    skip: Vec<bool>,
    /// Time of this build: the shadow-ray BVH's too when this call built it.
    pub build_time: Duration,
}

impl AnchorBvh {
    /// `adjacency[i]`: mesh `i`'s, `Some` for every caster mesh (as ssv-dc's context has it);
    /// `shared`: the prepared scene's shadow-ray BVH slot, built here if still empty.
    pub fn build(scene: &Scene, adjacency: &[Option<Adjacency>], shared: &Arc<OnceLock<ShadowBvh>>) -> AnchorBvh {
        let start = Instant::now();
        let bvh = shared.get_or_init(|| crate::reference::rt::build(scene));
        let skip = bvh
            .welded
            .iter()
            .map(|w| w.degenerate || adjacency.get(w.id.0 as usize).and_then(Option::as_ref).is_some_and(|a| a.skipped(w.id.1 as usize)))
            .collect();
        AnchorBvh { shared: shared.clone(), skip, build_time: start.elapsed() }
    }

    /// `d(q)`: the cap triangles of `q` crossed by the segment `q → p`, triangle `own` left out.
    pub fn count(&self, q: DVec3, p: DVec3, own: (u32, u32)) -> i32 {
        let Some(shared) = self.shared.get() else { return 0 };
        let Some(bvh) = shared.cwbvh() else { return 0 };
        let d = p - q;
        // The boxes are tested in f32: a small margin past both ends (the exact test decides).
        let ray = Ray::new(Vec3A::from(q.as_vec3()), Vec3A::from(d.as_vec3()), -1e-3, 1.0 + 1e-3);
        let mut n = 0;
        bvh.ray_traverse_anyhit(ray, |_, slot| {
            let t = &shared.welded[slot];
            if self.skip[slot] || t.id == own {
                return;
            }
            let tp = t.p.map(|v| v.as_dvec3());
            let f = (tp[1] - tp[0]).cross(tp[2] - tp[0]).dot(q - tp[0]);
            if (f > 0.0 || (f < 0.0 && t.two_sided)) && crate::silhouette::segment_crosses(q, p, tp) {
                n += 1;
            }
        });
        n
    }
}
