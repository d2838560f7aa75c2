//! Welding: takes render buffers (positions + triangles, split at UV/normal seams), produces the
//! welded topology (same triangles, indices replaced by one representative per group of equal
//! positions) and area-weighted vertex normals.

use glam::Vec3;
use std::collections::HashMap;

/// Relative weld tolerance: positions closer than this × the bounding-box diagonal are one vertex.
pub const WELD_TOLERANCE: f32 = 1e-6;

/// Area-weighted per-vertex normals (unit length; zero for vertices used by no triangle with area).
/// Out-of-range indices are ignored.
pub fn vertex_normals(positions: &[Vec3], indices: &[[u32; 3]]) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; positions.len()];
    for t in indices {
        if t.iter().any(|&i| i as usize >= positions.len()) {
            continue;
        }
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let f = (b - a).cross(c - a);
        for &i in t {
            n[i as usize] += f;
        }
    }
    n.iter().map(|v| v.normalize_or_zero()).collect()
}

/// Default crease angle of [`smooth_normals`] in degrees: faces meeting at a sharper angle keep
/// their own normals (a CAD part's edges stay sharp), smaller angles are smoothed over (an
/// organic mesh's facets disappear).
pub const DEFAULT_CREASE_DEG: f32 = 40.0;

/// Smooth vertex normals for a mesh that has none: per triangle corner, the angle-weighted mean
/// of the unit normals of the faces around the *welded* vertex (so UV seams, where a file
/// duplicates vertices, get one normal) whose normal is within `crease_deg` of the corner's own
/// face. Corners of one vertex that end with different normals (a crease) become separate
/// vertices. Returns new positions, unit normals and indices (same triangles, same order).
pub fn smooth_normals(positions: &[Vec3], indices: &[[u32; 3]], crease_deg: f32) -> (Vec<Vec3>, Vec<Vec3>, Vec<[u32; 3]>) {
    let s = smooth_normals_split(positions, indices, crease_deg);
    (s.positions, s.normals, s.indices)
}

/// What [`smooth_normals_split`] returns: the new vertices (with, per new vertex, the input
/// vertex it was made from, so that other attributes follow) and the triangles over them.
pub struct SmoothNormals {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub indices: Vec<[u32; 3]>,
    /// Per output vertex, its input vertex.
    pub source: Vec<u32>,
}

/// [`smooth_normals`], also saying which input vertex each output vertex copies.
pub fn smooth_normals_split(positions: &[Vec3], indices: &[[u32; 3]], crease_deg: f32) -> SmoothNormals {
    let reps = representatives(positions);
    let ok = |t: &[u32; 3]| t.iter().all(|&i| (i as usize) < positions.len());
    // Per face: unit normal; per corner: its angle.
    let unit: Vec<Vec3> = indices
        .iter()
        .map(|t| {
            if ok(t) {
                let [a, b, c] = t.map(|i| positions[i as usize]);
                (b - a).cross(c - a).normalize_or_zero()
            } else {
                Vec3::ZERO
            }
        })
        .collect();
    let angle = |t: &[u32; 3], k: usize| -> f32 {
        let p = t.map(|i| positions[i as usize]);
        let (e1, e2) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
        e1.angle_between(e2)
    };
    // Corners around each welded vertex (CSR by representative).
    let mut start = vec![0u32; positions.len() + 1];
    for t in indices.iter().filter(|t| ok(t)) {
        for &i in t {
            start[reps[i as usize] as usize + 1] += 1;
        }
    }
    for i in 0..positions.len() {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut around = vec![(0u32, 0.0f32); start[positions.len()] as usize];
    for (ti, t) in indices.iter().enumerate().filter(|(_, t)| ok(t)) {
        for (k, &i) in t.iter().enumerate() {
            let r = reps[i as usize] as usize;
            let a = angle(t, k);
            around[fill[r] as usize] = (ti as u32, if a.is_finite() { a } else { 0.0 });
            fill[r] += 1;
        }
    }
    let cos_crease = crease_deg.to_radians().cos();
    let mut out_p = Vec::with_capacity(positions.len());
    let mut out_n = Vec::with_capacity(positions.len());
    let mut out_i = Vec::with_capacity(indices.len());
    let mut source = Vec::with_capacity(positions.len());
    let mut key: HashMap<(u32, [u32; 3]), u32> = HashMap::with_capacity(positions.len());
    for (ti, t) in indices.iter().enumerate() {
        if !ok(t) {
            out_i.push(*t);
            continue;
        }
        let own = unit[ti];
        let tri = t.map(|i| {
            let r = reps[i as usize] as usize;
            let mut n = Vec3::ZERO;
            for &(tj, a) in &around[start[r] as usize..start[r + 1] as usize] {
                let u = unit[tj as usize];
                if own == Vec3::ZERO || u.dot(own) >= cos_crease {
                    n += u * a;
                }
            }
            let n = n.normalize_or(own);
            let k = (i, n.to_array().map(f32::to_bits));
            *key.entry(k).or_insert_with(|| {
                out_p.push(positions[i as usize]);
                out_n.push(n);
                source.push(i);
                (out_p.len() - 1) as u32
            })
        });
        out_i.push(tri);
    }
    SmoothNormals { positions: out_p, normals: out_n, indices: out_i, source }
}

/// For every vertex, the index of its representative: the lowest-index vertex whose position is
/// within `WELD_TOLERANCE × bbox diagonal` of it (greedy in index order, so a representative is
/// always the lowest index of its group). O(n) expected, with a hash grid of cell side four
/// times the tolerance and the cells the tolerance ball meets (tested equal to the quadratic
/// greedy definition).
pub fn representatives(positions: &[Vec3]) -> Vec<u32> {
    let finite = positions.iter().filter(|p| p.is_finite());
    let (lo, hi) = finite.fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    let diag = if lo.cmple(hi).all() { (hi - lo).length() } else { 0.0 };
    let eps = WELD_TOLERANCE * diag;
    let mut reps: Vec<u32> = (0..positions.len() as u32).collect();
    if !(eps > 0.0 && eps.is_finite()) {
        // Degenerate bounds (a single point, or nothing finite): weld exactly equal positions.
        let mut exact: HashMap<[u32; 3], u32> = HashMap::with_capacity(positions.len());
        for (i, p) in positions.iter().enumerate() {
            if p.is_finite() {
                // +0.0 so that -0.0 and 0.0 share a key.
                let key = (*p + Vec3::ZERO).to_array().map(f32::to_bits);
                reps[i] = *exact.entry(key).or_insert(i as u32);
            }
        }
        return reps;
    }
    // Cells of side 4·eps: the eps-ball around a point meets a neighbour cell only along the
    // axes where the point lies within eps of a cell face (the range is widened by 1% against
    // rounding), ~3.4 lookups per point on average instead of 27. Each cell's members are an
    // intrusive list (`head` in the map, `next` per point): no allocation per cell.
    let side = 4.0 * eps;
    let cell_of = |x: f32, o: f32| ((x - o) / side).floor() as i64;
    let eps2 = eps * eps;
    let mut head: HashMap<[i64; 3], u32, FastHash> = HashMap::with_capacity_and_hasher(positions.len(), FastHash);
    let mut next: Vec<u32> = vec![u32::MAX; positions.len()];
    for (i, &p) in positions.iter().enumerate() {
        if !p.is_finite() {
            continue;
        }
        let lo_c = [0, 1, 2].map(|k| cell_of(p[k] - 1.01 * eps, lo[k]));
        let hi_c = [0, 1, 2].map(|k| cell_of(p[k] + 1.01 * eps, lo[k]));
        let mut best: Option<u32> = None;
        for cx in lo_c[0]..=hi_c[0] {
            for cy in lo_c[1]..=hi_c[1] {
                for cz in lo_c[2]..=hi_c[2] {
                    let mut r = head.get(&[cx, cy, cz]).copied().unwrap_or(u32::MAX);
                    while r != u32::MAX {
                        if positions[r as usize].distance_squared(p) <= eps2 && best.is_none_or(|b| r < b) {
                            best = Some(r);
                        }
                        r = next[r as usize];
                    }
                }
            }
        }
        match best {
            Some(r) => reps[i] = r,
            None => {
                let slot = head.entry([0, 1, 2].map(|k| cell_of(p[k], lo[k]))).or_insert(u32::MAX);
                next[i] = *slot;
                *slot = i as u32;
            }
        }
    }
    reps
}

/// A fast deterministic hasher for small integer keys (multiply–rotate; no DoS concern here).
#[derive(Clone, Copy, Default)]
struct FastHash;

impl std::hash::BuildHasher for FastHash {
    type Hasher = FastHasher;
    fn build_hasher(&self) -> FastHasher {
        FastHasher(0)
    }
}

struct FastHasher(u64);

impl std::hash::Hasher for FastHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u32(&mut self, v: u32) {
        self.write_u64(v as u64);
    }
    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }
    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

/// The welded topology: the same triangles as `indices`, each index replaced by the
/// representative (lowest index) of its group of coincident positions, so that edges across
/// UV/normal seams are shared. Out-of-range indices are passed through unchanged.
pub fn weld(positions: &[Vec3], indices: &[[u32; 3]]) -> Vec<[u32; 3]> {
    let reps = representatives(positions);
    indices.iter().map(|t| t.map(|i| reps.get(i as usize).copied().unwrap_or(i))).collect()
}

/// Directed edges traversed by more than one triangle of `topology` in the same direction
/// (each extra traversal counted once): zero for a consistently wound mesh; a triangle flipped
/// inside a closed mesh adds its three edges. Degenerate edges (`a == b`) are not counted.
pub fn same_direction_edges(topology: &[[u32; 3]]) -> usize {
    let mut keys: Vec<u64> = Vec::with_capacity(topology.len() * 3);
    for t in topology {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if a != b {
                keys.push(((a as u64) << 32) | b as u64);
            }
        }
    }
    {
        use rayon::slice::ParallelSliceMut;
        keys.par_sort_unstable();
    }
    keys.windows(2).filter(|w| w[0] == w[1]).count()
}

/// What [`orient`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Orientation {
    /// Triangles flipped.
    pub flipped: usize,
    /// Connected components (through edges shared by exactly two triangles).
    pub components: usize,
    /// Components left as they were: non-orientable (a Möbius-like twist) or touching an edge
    /// shared by three or more triangles.
    pub skipped: usize,
}

/// Consistent orientation (`orient = "auto"`): per connected component (through edges shared by
/// exactly two triangles), triangles are flipped so that every such edge is traversed once in
/// each direction; then a closed component is turned outward (positive signed volume
/// `Σ a·(b×c)/6`) and an open one keeps the orientation most of its triangles had. Components
/// with a non-manifold edge, or that cannot be oriented, are left unchanged. Flips apply to
/// both `indices` and `topology` (the same triangles). Linear time apart from one sort.
pub fn orient(positions: &[Vec3], indices: &mut [[u32; 3]], topology: &mut [[u32; 3]]) -> Orientation {
    let n = topology.len();
    // Undirected edges → the triangles on them.
    let mut keyed: Vec<(u64, u32)> = Vec::with_capacity(n * 3);
    for (t, tri) in topology.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            if a != b {
                keyed.push((((a.min(b) as u64) << 32) | a.max(b) as u64, t as u32));
            }
        }
    }
    keyed.sort_unstable();
    // Per triangle its neighbours across manifold edges, and whether it touches a non-manifold edge.
    let mut nbrs: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut nonmanifold = vec![false; n];
    let mut i = 0;
    while i < keyed.len() {
        let mut j = i;
        while j < keyed.len() && keyed[j].0 == keyed[i].0 {
            j += 1;
        }
        if j - i == 2 {
            let (s, t) = (keyed[i].1, keyed[i + 1].1);
            if s != t {
                nbrs[s as usize].push(t);
                nbrs[t as usize].push(s);
            }
        } else if j - i > 2 {
            for k in i..j {
                nonmanifold[keyed[k].1 as usize] = true;
            }
        }
        i = j;
    }
    // Does triangle `a` traverse the edge it shares with `b` in the same direction as `b`?
    let same_dir = |ta: [u32; 3], tb: [u32; 3]| {
        (0..3).any(|k| {
            let (x, y) = (ta[k], ta[(k + 1) % 3]);
            (0..3).any(|m| tb[m] == x && tb[(m + 1) % 3] == y)
        })
    };
    let mut out = Orientation::default();
    let mut seen = vec![false; n];
    let mut flip = vec![false; n];
    for start in 0..n {
        if seen[start] {
            continue;
        }
        out.components += 1;
        let mut comp = vec![start as u32];
        seen[start] = true;
        let mut ok = true;
        let mut open = false;
        let mut q = 0;
        while q < comp.len() {
            let t = comp[q] as usize;
            q += 1;
            ok &= !nonmanifold[t];
            let tt = if flip[t] { [topology[t][0], topology[t][2], topology[t][1]] } else { topology[t] };
            let mut manifold_edges = 0;
            for &u in &nbrs[t] {
                let u = u as usize;
                manifold_edges += 1;
                let tu = if flip[u] { [topology[u][0], topology[u][2], topology[u][1]] } else { topology[u] };
                if !seen[u] {
                    seen[u] = true;
                    flip[u] = same_dir(tt, tu) != flip[u];
                    comp.push(u as u32);
                } else if same_dir(tt, tu) {
                    ok = false; // cannot be oriented consistently
                }
            }
            open |= manifold_edges < 3;
        }
        if !ok {
            out.skipped += 1;
            for &t in &comp {
                flip[t as usize] = false;
            }
            continue;
        }
        // Outward for a closed component, else the majority's orientation.
        let reverse = if !open {
            let vol: f64 = comp
                .iter()
                .map(|&t| {
                    let t = t as usize;
                    let [a, b, c] = topology[t].map(|i| positions[i as usize].as_dvec3());
                    let v = a.dot(b.cross(c));
                    if flip[t] { -v } else { v }
                })
                .sum();
            vol < 0.0
        } else {
            2 * comp.iter().filter(|&&t| flip[t as usize]).count() > comp.len()
        };
        for &t in &comp {
            let t = t as usize;
            if flip[t] != reverse {
                indices[t].swap(1, 2);
                topology[t].swap(1, 2);
                out.flipped += 1;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// Directed edge counts of a topology.
    fn edges(topology: &[[u32; 3]]) -> HashMap<(u32, u32), usize> {
        let mut m = HashMap::new();
        for t in topology {
            for k in 0..3 {
                *m.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        m
    }

    /// The definition, quadratic: the lowest-index earlier representative within eps.
    fn representatives_brute(positions: &[Vec3]) -> Vec<u32> {
        let (lo, hi) = positions.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        let eps = WELD_TOLERANCE * (hi - lo).length();
        let mut reps: Vec<u32> = (0..positions.len() as u32).collect();
        let mut members: Vec<u32> = Vec::new();
        for (i, &p) in positions.iter().enumerate() {
            match members.iter().copied().filter(|&r| positions[r as usize].distance_squared(p) <= eps * eps).min() {
                Some(r) => reps[i] = r,
                None => members.push(i as u32),
            }
        }
        reps
    }

    #[test]
    fn grid_weld_equals_the_greedy_definition() {
        let mut s = 0x1234_5678_9abc_def0u64;
        let mut f = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        for case in 0..40 {
            // Clusters of points within a few tolerances of each other, plus exact duplicates.
            let n = 300;
            let mut p: Vec<Vec3> = Vec::new();
            for _ in 0..n {
                if !p.is_empty() && f() < 0.2 {
                    let k = (f() * p.len() as f32) as usize % p.len();
                    p.push(p[k]);
                } else if !p.is_empty() && f() < 0.6 {
                    let k = (f() * p.len() as f32) as usize % p.len();
                    let d = Vec3::new(f() - 0.5, f() - 0.5, f() - 0.5) * (4e-6 * 1.7);
                    p.push(p[k] + d);
                } else {
                    p.push(Vec3::new(f(), f(), f()));
                }
            }
            assert_eq!(representatives(&p), representatives_brute(&p), "case {case}");
        }
    }

    /// A closed unit cube (welded, 12 triangles, outward).
    fn cube() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let p: Vec<Vec3> = (0..8).map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, (i >> 2) as f32)).collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let t = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        (p, t)
    }

    fn signed_volume(p: &[Vec3], t: &[[u32; 3]]) -> f32 {
        t.iter().map(|t| p[t[0] as usize].dot(p[t[1] as usize].cross(p[t[2] as usize])) / 6.0).sum()
    }

    #[test]
    fn orient_repairs_flipped_faces_outward() {
        let (p, t) = cube();
        assert!((signed_volume(&p, &t) - 1.0).abs() < 1e-6, "the test cube is outward");
        assert_eq!(same_direction_edges(&t), 0);
        for mask in [0b1010_1010_1010u32, 0b1111_1111_1111, 0b0000_0000_0001, 0b1100_0011_0101] {
            let mut bad: Vec<[u32; 3]> =
                t.iter().enumerate().map(|(i, &tri)| if mask >> i & 1 == 1 { [tri[0], tri[2], tri[1]] } else { tri }).collect();
            let flipped = mask.count_ones() as usize;
            if flipped < 12 {
                assert!(same_direction_edges(&bad) > 0, "{mask:b}");
            }
            let mut idx = bad.clone();
            let o = orient(&p, &mut idx, &mut bad);
            assert_eq!(o, Orientation { flipped, components: 1, skipped: 0 }, "{mask:b}");
            assert_eq!(idx, bad);
            assert_eq!(same_direction_edges(&bad), 0, "{mask:b}");
            assert!((signed_volume(&p, &bad) - 1.0).abs() < 1e-6, "{mask:b}: outward");
        }
    }

    #[test]
    fn orient_leaves_non_manifold_components_alone() {
        let (p, mut t) = cube();
        t.push([0, 2, 3]); // a third triangle on edges of the cube
        t[5] = [t[5][0], t[5][2], t[5][1]];
        let before = t.clone();
        let mut idx = t.clone();
        let o = orient(&p, &mut idx, &mut t);
        // The non-manifold edges split the cube into components; those touching them stay.
        assert!(o.skipped >= 1, "{o:?}");
        for k in [0, 12] {
            assert_eq!(t[k], before[k]);
        }
    }

    #[test]
    fn welds_split_quad_seam() {
        // Two triangles that share an edge geometrically but not by index.
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let idx = vec![[0, 1, 2], [3, 4, 5]];
        let w = weld(&p, &idx);
        assert_eq!(w, vec![[0, 1, 2], [0, 2, 5]]);
        let e = edges(&w);
        assert_eq!(e.get(&(2, 0)), Some(&1));
        assert_eq!(e.get(&(0, 2)), Some(&1));
    }

    #[test]
    fn tolerance_is_relative_and_picks_lowest_index() {
        let s = 1000.0;
        let d = s * 1e-8; // well below 1e-6 × diagonal
        let p = vec![
            Vec3::new(s, s, s) + Vec3::splat(d),
            Vec3::ZERO,
            Vec3::new(s, s, s),
            Vec3::new(s, s, s) - Vec3::splat(d),
            Vec3::new(s, s, 0.0),
            Vec3::new(s * 0.5, 0.0, 0.0),
            Vec3::new(s * 0.5 + s * 1e-3, 0.0, 0.0), // far apart relative to the tolerance
        ];
        let r = representatives(&p);
        assert_eq!(r, vec![0, 1, 0, 0, 4, 5, 6]);
    }

    #[test]
    fn welds_across_cell_boundaries() {
        // Points straddling grid cell boundaries still weld (neighbour-cell lookup).
        let mut p = vec![Vec3::ZERO, Vec3::splat(1.0)];
        let eps = WELD_TOLERANCE * 3f32.sqrt();
        for k in 1..50 {
            let base = Vec3::splat(k as f32 * 0.0199);
            p.push(base);
            p.push(base + Vec3::new(eps * 0.3, -eps * 0.3, eps * 0.2));
        }
        let r = representatives(&p);
        for k in 0..49 {
            let a = 2 + 2 * k;
            assert_eq!(r[a], a as u32);
            assert_eq!(r[a + 1], a as u32, "pair {k} not welded");
        }
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        assert!(weld(&[], &[]).is_empty());
        let p = vec![Vec3::ONE; 3];
        assert_eq!(weld(&p, &[[0, 1, 2]]), vec![[0, 0, 0]]);
        let p = vec![Vec3::ZERO, Vec3::NAN, Vec3::X, Vec3::X];
        assert_eq!(weld(&p, &[[0, 1, 3], [0, 9, 2]]), vec![[0, 1, 2], [0, 9, 2]]);
        let n = vertex_normals(&p, &[[0, 2, 9]]);
        assert_eq!(n.len(), 4);
    }

    #[test]
    fn normals_are_area_weighted() {
        // Vertex 0 shared by a big triangle facing +Z and a small one facing +X.
        let p = vec![Vec3::ZERO, Vec3::new(10.0, 0.0, 0.0), Vec3::new(0.0, 10.0, 0.0), Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 0.0, 1.0)];
        let n = vertex_normals(&p, &[[0, 1, 2], [0, 3, 4]]);
        assert!((n[0].length() - 1.0).abs() < 1e-6);
        assert!(n[0].z > 0.99 && n[0].x > 0.0);
        assert!((n[3] - Vec3::X).length() < 1e-6);
    }
}
