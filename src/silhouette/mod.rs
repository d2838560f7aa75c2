//! Silhouettes seen from a point (paper §3.1, "we only use the shadow casting objects'
//! silhouette edges as seen from a single point, often the center, of the light source"):
//! takes the casters' welded topology and a light point, produces signed silhouette edges.
//!
//! Rule (generalizes "one adjacent triangle faces the light and the other does not" to open and
//! non-manifold meshes): the triangles facing the light form the *cap*; every edge gets a signed
//! multiplicity, the sum over its light-facing triangles of +1 where the triangle traverses it
//! a→b and −1 where b→a. The silhouette is the boundary of the cap: edges with nonzero
//! multiplicity, oriented so the multiplicity is positive (i.e. as the cap's triangles traverse
//! them, counter-clockwise seen from the light). For a closed mesh this is exactly the classic
//! rule; a hole in the part facing away from the light changes nothing; a boundary edge of an
//! open sheet facing the light is a silhouette edge. Triangles of a `two_sided` material that
//! face away are flipped into the cap, so a sheet casts the same shadow from either side.
//! Degenerate triangles (zero area) never join the cap; a triangle stored more than once (the
//! same welded vertices) joins it once, as it blocks light once.

use crate::scene::{Mesh, Scene};
use glam::{DVec3, Vec3};

/// Edge list of a mesh's welded topology.
#[derive(Clone, Debug)]
pub struct Adjacency {
    /// Undirected edges `[a, b]` with `a < b` (indices into the mesh's positions).
    pub edges: Vec<[u32; 2]>,
    /// For every triangle, its three edges and the direction it traverses each (+1: a→b).
    /// `(u32::MAX, 0)` three times for a triangle that repeats an earlier one
    /// ([`crate::scene::weld::duplicate_triangles`]): a face stored twice casts once.
    pub tri_edges: Vec<[(u32, i8); 3]>,
    /// Triangles left out as copies of earlier ones.
    pub duplicates: usize,
}

impl Adjacency {
    /// Linear in the triangle count ([`crate::scene::weld::EdgeGroups`]: counting sorts, no
    /// comparison sort); edges in `(a, b)` order.
    pub fn new(mesh: &Mesh) -> Adjacency {
        use crate::scene::weld::{EdgeGroups, duplicate_triangles};
        let topo = &mesh.topology;
        let groups = EdgeGroups::new(topo);
        let dup = duplicate_triangles(topo, &groups, mesh.material.two_sided);
        let mut edges = Vec::new();
        let mut tri_edges = vec![[(u32::MAX, 0i8); 3]; topo.len()];
        groups.for_each(topo, |key, slots| {
            let e = edges.len() as u32;
            edges.push(key);
            for &slot in slots {
                let (t, k) = (slot as usize / 3, slot as usize % 3);
                if dup[t] {
                    continue;
                }
                let (a, b) = (topo[t][k], topo[t][(k + 1) % 3]);
                tri_edges[t][k] = (e, (a < b) as i8 - (a > b) as i8);
            }
        });
        Adjacency { edges, tri_edges, duplicates: dup.iter().filter(|&&d| d).count() }
    }

    /// Whether triangle `t` is left out (a copy of an earlier triangle).
    pub fn skipped(&self, t: usize) -> bool {
        self.tri_edges[t][0].0 == u32::MAX
    }
}

/// A silhouette edge, oriented as the cap's boundary, with its multiplicity (> 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SilhouetteEdge {
    pub e0: Vec3,
    pub e1: Vec3,
    pub mult: i32,
}

/// Silhouette of all casters from one point.
#[derive(Clone, Debug, Default)]
pub struct Silhouette {
    pub edges: Vec<SilhouetteEdge>,
    /// Number of shadow volumes containing `eye` (signed crossings of the segment from the light
    /// point to the eye with the cap): the count the V-buffer starts from (−1 per volume).
    pub eye_count: i32,
    pub cap_triangles: usize,
}

/// +1 if triangle `t` faces `point` (or is flipped towards it, for two-sided materials),
/// −1 for a flipped one, 0 if it is not in the cap.
#[inline]
fn cap_orientation(p: [DVec3; 3], point: DVec3, two_sided: bool) -> i8 {
    let n = (p[1] - p[0]).cross(p[2] - p[0]);
    let f = n.dot(point - p[0]);
    if f > 0.0 {
        1
    } else if f < 0.0 && two_sided {
        -1
    } else {
        0
    }
}

/// Does the segment `a → b` cross triangle `p` (either side)? Watertight by symbolic
/// perturbation: every side test is linear in the segment direction d, and a test that is
/// exactly zero is decided by the sign of its derivative along fixed generic directions, i.e.
/// as for the segment `a → b + ε·g` with infinitesimal ε. The same perturbed segment is used for
/// every triangle, so a segment through a shared edge or vertex of the cap counts exactly once.
pub(crate) fn segment_crosses(a: DVec3, b: DVec3, p: [DVec3; 3]) -> bool {
    const G: [DVec3; 2] =
        [DVec3::new(0.577_215_664_9, 0.314_159_265_3, 0.751_988_8), DVec3::new(-0.271_828_182_8, 0.841_470_984_8, 0.161_803_398_9)];
    let sign = |w0: f64, dw: &dyn Fn(DVec3) -> f64| -> i8 {
        if w0 != 0.0 {
            return if w0 > 0.0 { 1 } else { -1 };
        }
        for g in G {
            let w = dw(g);
            if w != 0.0 {
                return if w > 0.0 { 1 } else { -1 };
            }
        }
        0
    };
    let n = (p[1] - p[0]).cross(p[2] - p[0]);
    let fa = n.dot(a - p[0]);
    let fb = sign(n.dot(b - p[0]), &|g| n.dot(g));
    if fa == 0.0 || fb == 0 || (fa > 0.0) == (fb > 0) {
        return false;
    }
    let d = b - a;
    let mut s0 = 0i8;
    for k in 0..3 {
        let m = (p[k] - a).cross(p[(k + 1) % 3] - a);
        let s = sign(d.dot(m), &|g| g.dot(m));
        if s == 0 || (s0 != 0 && s != s0) {
            return false;
        }
        s0 = s;
    }
    true
}

/// Finds the silhouette of every caster of `scene` seen from `point`, and how many shadow
/// volumes contain `eye`. `adjacency[i]` is `Some` for every caster mesh `i`.
pub fn find(scene: &Scene, adjacency: &[Option<Adjacency>], point: Vec3, eye: Vec3) -> Silhouette {
    let pd = point.as_dvec3();
    let ed = eye.as_dvec3();
    let mut out = Silhouette::default();
    for (mesh, adj) in scene.meshes.iter().zip(adjacency) {
        let Some(adj) = adj else { continue };
        let mut mult = vec![0i32; adj.edges.len()];
        for (t, tri) in mesh.topology.iter().enumerate() {
            if adj.skipped(t) {
                continue;
            }
            let p = tri.map(|i| mesh.positions[i as usize].as_dvec3());
            let o = cap_orientation(p, pd, mesh.material.two_sided);
            if o == 0 {
                continue;
            }
            out.cap_triangles += 1;
            if segment_crosses(pd, ed, p) {
                out.eye_count += 1;
            }
            for &(e, dir) in &adj.tri_edges[t] {
                if e != u32::MAX {
                    mult[e as usize] += (dir * o) as i32;
                }
            }
        }
        debug_assert!(is_cycle(&adj.edges, &mult), "mesh '{}': the cap boundary must be a closed 1-cycle", mesh.name);
        for (e, &m) in adj.edges.iter().zip(&mult) {
            if m == 0 {
                continue;
            }
            let (a, b) = (mesh.positions[e[0] as usize], mesh.positions[e[1] as usize]);
            let (e0, e1) = if m > 0 { (a, b) } else { (b, a) };
            out.edges.push(SilhouetteEdge { e0, e1, mult: m.abs() });
        }
    }
    out
}

/// The silhouette is the boundary of a 2-chain (the cap), hence a 1-cycle: at every vertex the
/// multiplicities of the edges leaving it sum to those of the edges entering it. Checked in
/// debug builds (tests run with debug assertions).
fn is_cycle(edges: &[[u32; 2]], mult: &[i32]) -> bool {
    let mut net: std::collections::HashMap<u32, i64> = std::collections::HashMap::new();
    for (e, &m) in edges.iter().zip(mult) {
        if m != 0 {
            *net.entry(e[0]).or_default() += m as i64;
            *net.entry(e[1]).or_default() -= m as i64;
        }
    }
    net.values().all(|&v| v == 0)
}

/// Generalized winding number of `mesh` about `point` (van Oosterom & Strackee's solid angle
/// per triangle, summed, over 4π): ±1 inside a closed consistently oriented mesh, 0 outside,
/// fractional near an open one. f64, O(triangles).
pub fn winding_number(mesh: &Mesh, point: Vec3) -> f64 {
    let o = point.as_dvec3();
    let mut sum = 0.0;
    for tri in &mesh.topology {
        let [a, b, c] = tri.map(|i| mesh.positions[i as usize].as_dvec3() - o);
        let (la, lb, lc) = (a.length(), b.length(), c.length());
        let num = a.dot(b.cross(c));
        let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
        sum += 2.0 * num.atan2(den);
    }
    sum / (4.0 * std::f64::consts::PI)
}

/// The first caster mesh whose closed surface encloses `point` (winding number above ½ in
/// magnitude), if any; meshes whose bounds miss the point are skipped at no cost.
pub fn enclosing_caster(scene: &Scene, point: Vec3) -> Option<usize> {
    scene.meshes.iter().position(|m| {
        m.material.casts_shadow && {
            let b = m.bounds();
            point.cmpge(b.min).all() && point.cmple(b.max).all() && winding_number(m, point).abs() > 0.5
        }
    })
}

/// Adjacency for every caster mesh (None for meshes that cast no shadow: nothing to plan).
pub fn adjacency_for(scene: &Scene) -> Vec<Option<Adjacency>> {
    use rayon::prelude::*;
    scene.meshes.par_iter().map(|m| m.material.casts_shadow.then(|| Adjacency::new(m))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Camera, Material, Mesh};
    use glam::Mat4;

    fn scene_of(mesh: Mesh) -> Scene {
        Scene { meshes: vec![mesh].into(), camera: Camera::default(), lights: vec![], ambient: Vec3::ZERO, background: Vec3::ZERO }
    }
    fn cube(two_sided: bool, drop_bottom: bool) -> Mesh {
        let p: Vec<Vec3> = (0..8).map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32)).collect();
        // Outward CCW faces of the unit cube.
        let mut f: Vec<[u32; 3]> = vec![
            [0, 2, 3],
            [0, 3, 1], // z=0
            [4, 5, 7],
            [4, 7, 6], // z=1
            [0, 1, 5],
            [0, 5, 4], // y=0 (bottom)
            [2, 6, 7],
            [2, 7, 3], // y=1 (top)
            [0, 4, 6],
            [0, 6, 2], // x=0
            [1, 3, 7],
            [1, 7, 5], // x=1
        ];
        if drop_bottom {
            f.remove(4);
            f.remove(4);
        }
        Mesh::new("cube", p, None, f, Mat4::IDENTITY, Material { two_sided, ..Material::default() }).unwrap()
    }

    #[test]
    fn cube_from_above_has_four_edge_loop_and_hole_below_changes_nothing() {
        let light = Vec3::new(0.5, 5.0, 0.5);
        for drop_bottom in [false, true] {
            let s = scene_of(cube(false, drop_bottom));
            let adj = adjacency_for(&s);
            let sil = find(&s, &adj, light, Vec3::new(0.5, 0.5, 10.0));
            assert_eq!(sil.edges.len(), 4, "drop_bottom={drop_bottom}");
            assert!(sil.edges.iter().all(|e| e.mult == 1 && e.e0.y == 1.0 && e.e1.y == 1.0));
            // Oriented loop: CCW seen from above (the light).
            let area: f32 = sil.edges.iter().map(|e| e.e0.x * e.e1.z - e.e1.x * e.e0.z).sum();
            assert!(area < 0.0, "CCW seen from +y means negative x-z shoelace: {area}");
            assert_eq!(sil.eye_count, 0);
        }
    }

    #[test]
    fn eye_inside_shadow_volume_is_counted() {
        let s = scene_of(cube(false, false));
        let adj = adjacency_for(&s);
        // Through the middle of the top face: exactly on the diagonal shared by its two
        // triangles, which must count once.
        let sil = find(&s, &adj, Vec3::new(0.5, 5.0, 0.5), Vec3::new(0.5, -3.0, 0.5));
        assert_eq!(sil.eye_count, 1);
        let sil = find(&s, &adj, Vec3::new(0.5, 5.0, 0.5), Vec3::new(0.3, -3.0, 0.8));
        assert_eq!(sil.eye_count, 1);
        // Through the top face's corner vertex (1, 1, 1)... shared by both top triangles'
        // diagonal end: the segment from above through it to below must count once.
        let sil = find(&s, &adj, Vec3::new(1.5, 5.0, 1.5), Vec3::new(1.0, 1.0, 1.0) * 2.0 - Vec3::new(1.5, 5.0, 1.5));
        assert_eq!(sil.eye_count, 1);
    }

    #[test]
    fn two_sided_sheet_facing_away_casts_like_facing() {
        let p = vec![Vec3::new(0.0, 1.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(1.0, 1.0, 1.0), Vec3::new(0.0, 1.0, 1.0)];
        let up = vec![[0u32, 2, 1], [0, 3, 2]]; // faces +y
        let down = vec![[0u32, 1, 2], [0, 2, 3]]; // faces -y
        let light = Vec3::new(0.5, 5.0, 0.5);
        let m_up = Mesh::new("up", p.clone(), None, up, Mat4::IDENTITY, Material::default()).unwrap();
        let m_down = Mesh::new("down", p, None, down, Mat4::IDENTITY, Material { two_sided: true, ..Material::default() }).unwrap();
        let a = scene_of(m_up);
        let b = scene_of(m_down);
        let sa = find(&a, &adjacency_for(&a), light, Vec3::ZERO);
        let sb = find(&b, &adjacency_for(&b), light, Vec3::ZERO);
        let key = |s: &Silhouette| {
            let mut v: Vec<_> =
                s.edges.iter().map(|e| (e.e0.to_array().map(|c| c.to_bits()), e.e1.to_array().map(|c| c.to_bits()), e.mult)).collect();
            v.sort();
            v
        };
        assert_eq!(sa.edges.len(), 4);
        assert_eq!(key(&sa), key(&sb));
        // One-sided and facing away: no cap, no shadow.
        let mut c = b.clone();
        std::sync::Arc::make_mut(&mut c.meshes)[0].material.two_sided = false;
        assert!(find(&c, &adjacency_for(&c), light, Vec3::ZERO).edges.is_empty());
    }

    #[test]
    fn a_face_stored_twice_casts_once() {
        // The two-triangle sheet of `two_sided_sheet_facing_away_casts_like_facing`, then the same
        // sheet with every triangle stored 1,000 times (and rotated copies): the same silhouette,
        // multiplicity 1, the copies counted as duplicates and left out of the cap.
        let p = vec![Vec3::new(0.0, 1.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(1.0, 1.0, 1.0), Vec3::new(0.0, 1.0, 1.0)];
        let once = vec![[0u32, 2, 1], [0, 3, 2]];
        let mut many = Vec::new();
        for k in 0..1000 {
            many.push(if k % 2 == 0 { [0, 2, 1] } else { [2, 1, 0] });
            many.push([0, 3, 2]);
        }
        let light = Vec3::new(0.5, 5.0, 0.5);
        let sil = |idx: Vec<[u32; 3]>| {
            let s = scene_of(Mesh::new("sheet", p.clone(), None, idx, Mat4::IDENTITY, Material::default()).unwrap());
            let adj = adjacency_for(&s);
            let mut e: Vec<_> = find(&s, &adj, light, Vec3::new(0.5, -3.0, 0.5))
                .edges
                .iter()
                .map(|e| (e.e0.to_array().map(f32::to_bits), e.e1.to_array().map(f32::to_bits), e.mult))
                .collect();
            e.sort();
            (e, adj[0].as_ref().unwrap().duplicates, find(&s, &adj, light, Vec3::new(0.5, -3.0, 0.5)).eye_count)
        };
        let (a, da, ca) = sil(once);
        let (b, db, cb) = sil(many);
        assert_eq!(a.len(), 4);
        assert_eq!(a, b);
        assert_eq!((da, db), (0, 1998));
        assert_eq!((ca, cb), (1, 1));
    }
}
