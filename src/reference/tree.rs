//! The BVH construction both CWBVHs of the project use (the shadow rays' [`super::rt::ShadowBvh`]
//! and ssv-dc's anchor): takes triangles, produces an obvhs [`CwBvh`] over them.
//!
//! obvhs' PLOC build (`BvhBuildParams::medium_build`) gives the best trees on ordinary meshes,
//! but it merges only mutual nearest neighbours along the Morton order, and where the pair
//! costs vary smoothly along that order (1e5 long thin triangles sharing one apex: a CAD disk
//! fanned from its centre, a cone apex) a pass merges only a few pairs: 20–50 s for 1e5
//! triangles. Such inputs are recognised by their boxes' overlap — the summed surface area of
//! the triangle boxes against the scene box's, the average number of boxes a random ray meets,
//! in SAH terms — and built top-down by a binned SAH instead (O(n log n) for any input, tree
//! depth bounded so that obvhs' 32-entry CWBVH traversal stack cannot overflow).

use glam::Vec3A;
use obvhs::{
    BvhBuildParams,
    aabb::Aabb,
    bvh2::{Bvh2, node::Bvh2Node},
    cwbvh::{CwBvh, builder::build_cwbvh, bvh2_to_cwbvh::bvh2_to_cwbvh},
    triangle::Triangle,
};
use std::time::Duration;

/// Above this box overlap ([`overlap`]) the input counts as degenerate for PLOC. Measured: every
/// shipped scene 1.8–11.3 (the helmet 11.3, the bunny 3.5); the valence-1e5 planar fan 7,960,
/// the cone apex 16,900. A fan of 1,000 triangles is about 80.
pub const DEGENERATE_OVERLAP: f32 = 64.0;

/// Binary tree depth bound of [`build_sah`]: the CWBVH collapse descends at least one binary
/// level per wide level, and obvhs' traversal stack holds 32 node groups.
const MAX_DEPTH: usize = 30;

/// Σ half-area of the triangles' boxes / half-area of their union box (0 for an empty or flat
/// scene box).
pub fn overlap(aabbs: &[Aabb]) -> f32 {
    let mut total = Aabb::empty();
    let mut sum = 0f64;
    for a in aabbs {
        total = total.union(a);
        sum += a.half_area() as f64;
    }
    let t = total.half_area() as f64;
    if t > 0.0 { (sum / t) as f32 } else { 0.0 }
}

/// Which builder [`build`] used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Builder {
    /// obvhs PLOC with reinsertion (`medium_build`).
    Ploc,
    /// [`build_sah`], for inputs over [`DEGENERATE_OVERLAP`].
    Sah,
}

/// The CWBVH over `tris` (primitive ids index `tris`), from the builder the input suits.
pub fn build(tris: &[Triangle]) -> (CwBvh, Builder) {
    build_boxes(tris.iter().map(|t| t.aabb()).collect())
}

/// The CWBVH over primitives with boxes `aabbs` (ids index `aabbs`), from the builder the input
/// suits. With each box a triangle's, the same tree as [`build`] on the triangles.
pub fn build_boxes(aabbs: Vec<Aabb>) -> (CwBvh, Builder) {
    let builder = if overlap(&aabbs) > DEGENERATE_OVERLAP { Builder::Sah } else { Builder::Ploc };
    let bvh = match builder {
        // medium_build: PLOC + reinsertion, the preset obvhs recommends for traversal quality
        // at a build cost comparable to embree's (no pre-splits: the same tree as
        // `build_cwbvh_from_tris` on the triangles of these boxes).
        Builder::Ploc => build_cwbvh(&aabbs, BvhBuildParams::medium_build(), &mut Duration::default()),
        Builder::Sah => bvh2_to_cwbvh(&build_sah(&aabbs), BvhBuildParams::medium_build().max_prims_per_leaf.clamp(1, 3), true, false),
    };
    (bvh, builder)
}

/// A binary BVH over `aabbs` (one primitive a leaf, primitive `k` = `aabbs[k]`), top-down by
/// binned SAH over the box centres along their widest axis (16 bins); a node whose centres
/// coincide, whose best split leaves one side empty, or whose depth budget ([`MAX_DEPTH`]) is
/// down to what a balanced split of its primitives needs, is split at the median instead.
pub fn build_sah(aabbs: &[Aabb]) -> Bvh2 {
    const BINS: usize = 16;
    let n = aabbs.len();
    let mut bvh = Bvh2::default();
    if n == 0 {
        return bvh;
    }
    let centers: Vec<Vec3A> = aabbs.iter().map(|a| a.center()).collect();
    let mut refs: Vec<u32> = (0..n as u32).collect();
    let mut nodes = vec![Bvh2Node::default(); 2 * n - 1];
    let mut next = 1;
    let mut stack = vec![(0usize, 0usize, n, 0usize)];
    while let Some((node, start, end, depth)) = stack.pop() {
        let r = &mut refs[start..end];
        let (mut bounds, mut cb) = (Aabb::empty(), Aabb::empty());
        for &i in r.iter() {
            bounds = bounds.union(&aabbs[i as usize]);
            cb.extend(centers[i as usize]);
        }
        let count = r.len();
        if count == 1 {
            nodes[node] = Bvh2Node::new(bounds, 1, start as u32);
            continue;
        }
        let axis = cb.largest_axis();
        let (lo, extent) = (cb.min[axis], cb.max[axis] - cb.min[axis]);
        // ceil(log2(count)): the levels a median split of the rest needs.
        let balanced = (usize::BITS - (count - 1).leading_zeros()) as usize;
        let mut mid = 0;
        if extent > 0.0 && depth + balanced < MAX_DEPTH {
            let scale = BINS as f32 / extent;
            let bin = |i: u32| (((centers[i as usize][axis] - lo) * scale) as usize).min(BINS - 1);
            let (mut boxes, mut counts) = ([Aabb::empty(); BINS], [0usize; BINS]);
            for &i in r.iter() {
                let b = bin(i);
                boxes[b] = boxes[b].union(&aabbs[i as usize]);
                counts[b] += 1;
            }
            let mut right_area = [0f32; BINS];
            let mut acc = Aabb::empty();
            for b in (1..BINS).rev() {
                acc = acc.union(&boxes[b]);
                right_area[b] = acc.half_area();
            }
            let (mut best, mut best_cost, mut left, mut nl) = (0, f32::INFINITY, Aabb::empty(), 0);
            for b in 1..BINS {
                left = left.union(&boxes[b - 1]);
                nl += counts[b - 1];
                let nr = count - nl;
                if nl > 0 && nr > 0 {
                    let cost = left.half_area() * nl as f32 + right_area[b] * nr as f32;
                    if cost < best_cost {
                        (best, best_cost) = (b, cost);
                    }
                }
            }
            if best > 0 {
                for k in 0..count {
                    if bin(r[k]) < best {
                        r.swap(mid, k);
                        mid += 1;
                    }
                }
            }
        }
        if mid == 0 || mid == count {
            mid = count / 2;
            r.select_nth_unstable_by(mid, |&a, &b| centers[a as usize][axis].total_cmp(&centers[b as usize][axis]));
        }
        let left = next;
        next += 2;
        nodes[node] = Bvh2Node::new(bounds, 0, left as u32);
        stack.push((left, start, start + mid, depth + 1));
        stack.push((left + 1, start + mid, end, depth + 1));
    }
    debug_assert_eq!(next, 2 * n - 1);
    bvh.nodes = nodes;
    bvh.primitive_indices = refs;
    bvh
}
