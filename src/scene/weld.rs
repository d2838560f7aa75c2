//! Welding: takes render buffers (positions + triangles, split at UV/normal seams), produces the
//! welded topology (same triangles, indices replaced by one representative per group of equal
//! positions) and area-weighted vertex normals.

use crate::scene::hash::FastHash;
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
    /// Work done: face-normal pairs compared for the crease test (a counter for tests that the
    /// cost stays linear in the corner count; it does not depend on threads or timing).
    pub work: u64,
}

/// Welded vertices with at most this many corners are smoothed corner by corner (each corner
/// sums over every corner of its vertex: at most this many terms per corner).
pub const SMALL_VALENCE: usize = 64;

/// Above this many distinct face normals at one welded vertex, the crease test is made between
/// direction cells ([`NORMAL_CELLS`]² octahedral cells) instead of between the normals.
pub const MAX_EXACT_CLUSTERS: usize = 256;

/// Cells per side of the octahedral grid of directions (cells of about 3°) used at vertices with
/// more than [`MAX_EXACT_CLUSTERS`] distinct face normals: at most `NORMAL_CELLS²` cells meet
/// such a vertex, so its cost is bounded whatever its valence.
pub const NORMAL_CELLS: usize = 64;

/// [`smooth_normals`], also saying which input vertex each output vertex copies.
///
/// Cost linear in the corner count for any topology (a valence-1e5 fan, 1e5 copies of one
/// face): a vertex with at most [`SMALL_VALENCE`] corners is summed corner by corner (the
/// definition, in the input's order); a busier vertex groups its corners by face normal (equal
/// unit normals, e.g. duplicated faces or a fan over a planar face, give equal sums) and compares
/// the groups, at most [`MAX_EXACT_CLUSTERS`]² pairs; beyond that many distinct normals the
/// groups are merged into direction cells of about 3° ([`NORMAL_CELLS`]) and the crease test is
/// made between cells, so a face within a cell of the crease angle may fall either side of it.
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
    // Corners around each welded vertex (CSR by representative), as (corner = 3·face + k, angle).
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
            around[fill[r] as usize] = ((3 * ti + k) as u32, if a.is_finite() { a } else { 0.0 });
            fill[r] += 1;
        }
    }
    drop(fill);
    let cos_crease = crease_deg.to_radians().cos();
    // The smoothed normal of every corner.
    let mut corner_n = vec![Vec3::ZERO; indices.len() * 3];
    let mut work = 0u64;
    let mut scratch = Clusters::default();
    for r in 0..positions.len() {
        let list = &around[start[r] as usize..start[r + 1] as usize];
        if list.len() <= SMALL_VALENCE {
            for &(c, _) in list {
                let own = unit[c as usize / 3];
                let mut n = Vec3::ZERO;
                for &(cj, a) in list {
                    let u = unit[cj as usize / 3];
                    if own == Vec3::ZERO || u.dot(own) >= cos_crease {
                        n += u * a;
                    }
                }
                work += list.len() as u64;
                corner_n[c as usize] = n.normalize_or(own);
            }
        } else {
            work += scratch.smooth(list, &unit, cos_crease, &mut corner_n);
        }
    }
    let mut out_p = Vec::with_capacity(positions.len());
    let mut out_n = Vec::with_capacity(positions.len());
    let mut out_i = Vec::with_capacity(indices.len());
    let mut source = Vec::with_capacity(positions.len());
    let mut key: HashMap<(u32, [u32; 3]), u32, FastHash> = HashMap::with_capacity_and_hasher(positions.len(), FastHash);
    for (ti, t) in indices.iter().enumerate() {
        if !ok(t) {
            out_i.push(*t);
            continue;
        }
        let mut tri = [0u32; 3];
        for (k, &i) in t.iter().enumerate() {
            let n = corner_n[3 * ti + k];
            tri[k] = *key.entry((i, n.to_array().map(f32::to_bits))).or_insert_with(|| {
                out_p.push(positions[i as usize]);
                out_n.push(n);
                source.push(i);
                (out_p.len() - 1) as u32
            });
        }
        out_i.push(tri);
    }
    SmoothNormals { positions: out_p, normals: out_n, indices: out_i, source, work }
}

/// Scratch space of [`smooth_normals_split`] for a busy vertex (kept between vertices).
#[derive(Default)]
struct Clusters {
    /// Face normal bits → cluster.
    index: HashMap<[u32; 3], u32, FastHash>,
    /// Per cluster: unit normal, summed corner angle.
    members: Vec<(Vec3, f32)>,
    /// Per corner of the vertex: its cluster.
    of_corner: Vec<u32>,
    /// Per cluster: its smoothed normal.
    result: Vec<Vec3>,
}

impl Clusters {
    /// Smooths the corners `list` of one welded vertex into `corner_n`; returns the pairs compared.
    fn smooth(&mut self, list: &[(u32, f32)], unit: &[Vec3], cos_crease: f32, corner_n: &mut [Vec3]) -> u64 {
        self.index.clear();
        self.members.clear();
        self.of_corner.clear();
        for &(c, a) in list {
            let u = unit[c as usize / 3];
            let next = self.members.len() as u32;
            let m = *self.index.entry(u.to_array().map(f32::to_bits)).or_insert(next);
            if m == next {
                self.members.push((u, 0.0));
            }
            self.members[m as usize].1 += a;
            self.of_corner.push(m);
        }
        let mut work = list.len() as u64;
        // The weighted normal sum of everything a face of normal `own` smooths with, over
        // `groups` of (direction, weighted sum): the definition's sum, grouped.
        let sum = |own: Vec3, groups: &[(Vec3, Vec3)]| -> Vec3 {
            let mut n = Vec3::ZERO;
            for &(d, s) in groups {
                if own == Vec3::ZERO || d.dot(own) >= cos_crease {
                    n += s;
                }
            }
            n
        };
        self.result.clear();
        if self.members.len() <= MAX_EXACT_CLUSTERS {
            let groups: Vec<(Vec3, Vec3)> = self.members.iter().map(|&(u, w)| (u, u * w)).collect();
            for &(u, _) in &self.members {
                self.result.push(sum(u, &groups).normalize_or(u));
            }
            work += (groups.len() * groups.len()) as u64;
        } else {
            // Direction cells: each cluster joins the cell of its normal; cells compare by their
            // mean direction (the zero normal of degenerate faces keeps a cell of its own).
            let g = NORMAL_CELLS;
            let cell_of = |u: Vec3| -> usize {
                if u == Vec3::ZERO {
                    return g * g;
                }
                let o = octahedral(u);
                let q = |x: f32| (((x * 0.5 + 0.5) * g as f32) as usize).min(g - 1);
                q(o.y) * g + q(o.x)
            };
            let mut cell_index: HashMap<usize, u32, FastHash> = HashMap::with_hasher(FastHash);
            let mut cells: Vec<(Vec3, Vec3)> = Vec::new();
            let cluster_cell: Vec<u32> = self
                .members
                .iter()
                .map(|&(u, w)| {
                    let next = cells.len() as u32;
                    let c = *cell_index.entry(cell_of(u)).or_insert(next);
                    if c == next {
                        cells.push((Vec3::ZERO, Vec3::ZERO));
                    }
                    cells[c as usize].1 += u * w;
                    c
                })
                .collect();
            for cell in &mut cells {
                cell.0 = cell.1.normalize_or_zero();
            }
            let cell_n: Vec<Vec3> = cells.iter().map(|&(d, _)| sum(d, &cells)).collect();
            work += (cells.len() * cells.len()) as u64;
            for (&(u, _), &c) in self.members.iter().zip(&cluster_cell) {
                self.result.push(cell_n[c as usize].normalize_or(u));
            }
        }
        for (&(c, _), &m) in list.iter().zip(&self.of_corner) {
            corner_n[c as usize] = self.result[m as usize];
        }
        work
    }
}

/// Octahedral map of a unit vector to `[-1, 1]²` (continuous, every cell of a uniform grid
/// over it covers a similar solid angle).
fn octahedral(u: Vec3) -> glam::Vec2 {
    let p = u / (u.x.abs() + u.y.abs() + u.z.abs());
    if p.z >= 0.0 {
        glam::Vec2::new(p.x, p.y)
    } else {
        let s = |v: f32| if v >= 0.0 { 1.0 } else { -1.0 };
        glam::Vec2::new((1.0 - p.y.abs()) * s(p.x), (1.0 - p.x.abs()) * s(p.y))
    }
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
        let mut exact: HashMap<[u32; 3], u32, FastHash> = HashMap::with_capacity_and_hasher(positions.len(), FastHash);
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

/// The welded topology: the same triangles as `indices`, each index replaced by the
/// representative (lowest index) of its group of coincident positions, so that edges across
/// UV/normal seams are shared. Out-of-range indices are passed through unchanged.
pub fn weld(positions: &[Vec3], indices: &[[u32; 3]]) -> Vec<[u32; 3]> {
    let reps = representatives(positions);
    indices.iter().map(|t| t.map(|i| reps.get(i as usize).copied().unwrap_or(i))).collect()
}

/// The undirected edges of a topology, grouped in linear time: `order` holds every corner slot
/// `3·t + k` (the edge of triangle `t` from corner `k` to `k + 1`) sorted by the edge's
/// `(min, max)` vertex pair, then by slot — the order a comparison sort of `(edge, slot)` gives,
/// made by two stable counting sorts on vertex ids (LSD radix), O(triangles + vertices) for
/// any topology. Degenerate edges (`a == b`) are included.
pub struct EdgeGroups {
    pub order: Vec<u32>,
}

impl EdgeGroups {
    pub fn new(topology: &[[u32; 3]]) -> EdgeGroups {
        let verts = topology.iter().flatten().copied().max().map_or(0, |m| m as usize + 1);
        let n = topology.len() * 3;
        assert!(n <= u32::MAX as usize, "more than 2^32 / 3 triangles in one mesh");
        let ends = |s: usize| {
            let t = topology[s / 3];
            let (a, b) = (t[s % 3], t[(s + 1) % 3]);
            (a.min(b), a.max(b))
        };
        // Pass 1: stable by the larger vertex, carrying the smaller one.
        let mut count = vec![0u32; verts + 1];
        for s in 0..n {
            count[ends(s).1 as usize + 1] += 1;
        }
        for i in 0..verts {
            count[i + 1] += count[i];
        }
        let mut by_hi = vec![(0u32, 0u32); n];
        for s in 0..n {
            let (lo, hi) = ends(s);
            let at = &mut count[hi as usize];
            by_hi[*at as usize] = (lo, s as u32);
            *at += 1;
        }
        // Pass 2: stable by the smaller vertex.
        count.iter_mut().for_each(|c| *c = 0);
        for &(lo, _) in &by_hi {
            count[lo as usize + 1] += 1;
        }
        for i in 0..verts {
            count[i + 1] += count[i];
        }
        let mut order = vec![0u32; n];
        for &(lo, s) in &by_hi {
            let at = &mut count[lo as usize];
            order[*at as usize] = s;
            *at += 1;
        }
        EdgeGroups { order }
    }

    /// Calls `f(edge, slots)` for every distinct undirected edge, in `(min, max)` order.
    pub fn for_each(&self, topology: &[[u32; 3]], mut f: impl FnMut([u32; 2], &[u32])) {
        let key = |s: u32| {
            let t = topology[s as usize / 3];
            let (a, b) = (t[s as usize % 3], t[(s as usize + 1) % 3]);
            [a.min(b), a.max(b)]
        };
        let mut i = 0;
        while i < self.order.len() {
            let k = key(self.order[i]);
            let mut j = i + 1;
            while j < self.order.len() && key(self.order[j]) == k {
                j += 1;
            }
            f(k, &self.order[i..j]);
            i = j;
        }
    }
}

/// Triangles that repeat an earlier triangle of `topology` (the same three welded vertices;
/// for a one-sided mesh also the same winding, for a two-sided one either winding): `true` for
/// every copy after the first. A shadow is cast once however often a face is stored, so the
/// silhouette counts these once. Linear: only triangles on an edge shared by three or more
/// triangles, or by two with the same third vertex, are hashed.
pub fn duplicate_triangles(topology: &[[u32; 3]], groups: &EdgeGroups, two_sided: bool) -> Vec<bool> {
    let mut candidate = vec![false; topology.len()];
    let mut any = false;
    groups.for_each(topology, |e, slots| {
        if e[0] == e[1] || slots.len() < 2 {
            return;
        }
        let third = |s: u32| topology[s as usize / 3][(s as usize + 2) % 3];
        if slots.len() > 2 || third(slots[0]) == third(slots[1]) {
            for &s in slots {
                candidate[s as usize / 3] = true;
            }
            any = true;
        }
    });
    let mut dup = vec![false; topology.len()];
    if !any {
        return dup;
    }
    let mut first: HashMap<[u32; 3], u32, FastHash> = HashMap::with_hasher(FastHash);
    for (t, tri) in topology.iter().enumerate().filter(|(t, _)| candidate[*t]) {
        let key = if two_sided {
            let mut k = *tri;
            k.sort_unstable();
            k
        } else {
            // Rotated so the smallest index leads: the winding is kept.
            let m = (0..3).min_by_key(|&k| tri[k]).unwrap_or(0);
            [tri[m], tri[(m + 1) % 3], tri[(m + 2) % 3]]
        };
        if first.insert(key, t as u32).is_some() {
            dup[t] = true;
        }
    }
    dup
}

/// Directed edges traversed by more than one triangle of `topology` in the same direction
/// (each extra traversal counted once): zero for a consistently wound mesh; a triangle flipped
/// inside a closed mesh adds its three edges. Degenerate edges (`a == b`) are not counted.
/// Linear ([`EdgeGroups`]).
pub fn same_direction_edges(topology: &[[u32; 3]]) -> usize {
    let groups = EdgeGroups::new(topology);
    let mut n = 0;
    groups.for_each(topology, |e, slots| {
        if e[0] == e[1] {
            return;
        }
        let forward = slots.iter().filter(|&&s| topology[s as usize / 3][s as usize % 3] == e[0]).count();
        n += forward.saturating_sub(1) + (slots.len() - forward).saturating_sub(1);
    });
    n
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
/// both `indices` and `topology` (the same triangles). Linear time ([`EdgeGroups`]).
pub fn orient(positions: &[Vec3], indices: &mut [[u32; 3]], topology: &mut [[u32; 3]]) -> Orientation {
    let n = topology.len();
    // Per triangle its neighbours across manifold edges (at most three), and whether it touches
    // a non-manifold edge.
    let groups = EdgeGroups::new(topology);
    let mut nbrs: Vec<[u32; 3]> = vec![[u32::MAX; 3]; n];
    let push = |nb: &mut [u32; 3], t: u32| {
        if let Some(slot) = nb.iter_mut().find(|s| **s == u32::MAX) {
            *slot = t;
        }
    };
    let mut nonmanifold = vec![false; n];
    groups.for_each(topology, |e, slots| {
        if e[0] == e[1] {
            return;
        }
        if slots.len() == 2 {
            let (s, t) = (slots[0] / 3, slots[1] / 3);
            if s != t {
                push(&mut nbrs[s as usize], t);
                push(&mut nbrs[t as usize], s);
            }
        } else if slots.len() > 2 {
            for &k in slots {
                nonmanifold[k as usize / 3] = true;
            }
        }
    });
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
            for &u in nbrs[t].iter().filter(|&&u| u != u32::MAX) {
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

    /// The definition of the smoothed corner normals, quadratic per vertex.
    fn smooth_brute(p: &[Vec3], idx: &[[u32; 3]], crease_deg: f32) -> Vec<Vec3> {
        let reps = representatives(p);
        let unit: Vec<Vec3> = idx
            .iter()
            .map(|t| (p[t[1] as usize] - p[t[0] as usize]).cross(p[t[2] as usize] - p[t[0] as usize]).normalize_or_zero())
            .collect();
        let angle = |t: &[u32; 3], k: usize| {
            let a = (p[t[(k + 1) % 3] as usize] - p[t[k] as usize]).angle_between(p[t[(k + 2) % 3] as usize] - p[t[k] as usize]);
            if a.is_finite() { a } else { 0.0 }
        };
        let c = crease_deg.to_radians().cos();
        let mut out = Vec::new();
        for (ti, t) in idx.iter().enumerate() {
            for k in 0..3 {
                let own = unit[ti];
                let mut n = Vec3::ZERO;
                for (tj, u) in idx.iter().enumerate() {
                    for m in 0..3 {
                        if reps[u[m] as usize] == reps[t[k] as usize] && (own == Vec3::ZERO || unit[tj].dot(own) >= c) {
                            n += unit[tj] * angle(u, m);
                        }
                    }
                }
                out.push(n.normalize_or(own));
            }
        }
        out
    }

    fn corner_normals(s: &SmoothNormals) -> Vec<Vec3> {
        s.indices.iter().flat_map(|t| t.map(|i| s.normals[i as usize])).collect()
    }

    /// A fan of `n` triangles around the origin, the rim at height `h(k)`: planar for `h = 0`.
    fn fan(n: usize, h: impl Fn(usize) -> f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let mut p = vec![Vec3::ZERO];
        for k in 0..n {
            let a = k as f32 / n as f32 * std::f32::consts::TAU;
            p.push(Vec3::new(a.cos(), h(k), -a.sin()));
        }
        let t = (0..n as u32).map(|k| [0, 1 + k, 1 + (k + 1) % n as u32]).collect();
        (p, t)
    }

    #[test]
    fn busy_vertices_smooth_as_the_definition() {
        // A vertex with 200 corners (clustered path, exact): a fan whose rim alternates between
        // two heights, so its faces have a few distinct normals on both sides of the crease,
        // plus duplicated faces. Tolerance 1e-5: only the summation order differs.
        let (mut p, mut t) = fan(200, |k| [0.0, 0.3, 1.2, 0.3][k % 4]);
        t.extend_from_slice(&t.clone()[..50]);
        p.push(Vec3::new(0.0, -2.0, 0.0));
        t.push([0, 2, 201]);
        for crease in [10.0, 40.0, 89.0] {
            let s = smooth_normals_split(&p, &t, crease);
            let (got, want) = (corner_normals(&s), smooth_brute(&p, &t, crease));
            for (c, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!((*g - *w).length() < 1e-5, "crease {crease} corner {c}: {g} vs {w}");
            }
        }
    }

    #[test]
    fn many_distinct_normals_use_cells_and_stay_close() {
        // 2,000 distinct face normals at the apex of a shallow cone (all within 6° of +y, so
        // all within a 40° crease of each other: the cell path includes every face, as the
        // definition does). Tolerance 1e-4: the grouped sums differ in rounding only.
        let (p, t) = fan(2000, |_| -0.1);
        let s = smooth_normals_split(&p, &t, 40.0);
        let (got, want) = (corner_normals(&s), smooth_brute(&p, &t, 40.0));
        for (c, (g, w)) in got.iter().zip(&want).enumerate().step_by(3) {
            assert!((*g - *w).length() < 1e-4, "corner {c}: {g} vs {w}");
        }
        // And the crease still separates: a slightly warped horizontal fan and a slightly
        // warped vertical half-disc below the apex (300 + 300 distinct normals, within ~1° of
        // +y and of ±x) keep their own normals at the apex.
        let (mut p, mut t) = fan(600, |k| 0.01 * (k as f32 / 100.0).sin());
        let base = p.len() as u32;
        for k in 0..=600 {
            let a = k as f32 / 600.0 * std::f32::consts::PI;
            p.push(Vec3::new(0.01 * (3.0 * a).sin(), -a.sin(), a.cos()));
        }
        t.extend((0..600).map(|k| [0, base + k, base + k + 1]));
        let s = smooth_normals_split(&p, &t, 40.0);
        assert!(s.work > 0);
        let apex: Vec<Vec3> = s.indices.iter().map(|tri| s.normals[tri[0] as usize]).collect();
        assert!(apex[..600].iter().all(|n| n.y > 0.999), "the planar fan keeps its normal");
        assert!(apex[600..].iter().all(|n| n.x.abs() > 0.999), "the vertical half-disc keeps its own");
    }

    #[test]
    fn smoothing_work_is_linear_in_corners() {
        // Counters, not timers: the crease comparisons per corner stay bounded for a planar
        // fan of valence 1e5, 1e5 copies of one face and a cone apex of valence 1e5 (distinct
        // normals), where the per-corner definition makes 1e10.
        let bound = SMALL_VALENCE as u64;
        let n = 100_000;
        let cases: Vec<(&str, Vec<Vec3>, Vec<[u32; 3]>)> = vec![
            ("planar fan", fan(n, |_| 0.0).0, fan(n, |_| 0.0).1),
            ("cone apex", fan(n, |_| -0.5).0, fan(n, |_| -0.5).1),
            ("duplicated face", vec![Vec3::ZERO, Vec3::X, Vec3::Z], vec![[0, 1, 2]; n]),
        ];
        for (what, p, t) in cases {
            let s = smooth_normals_split(&p, &t, 40.0);
            let corners = 3 * t.len() as u64;
            assert!(s.work <= bound * corners, "{what}: {} comparisons for {corners} corners", s.work);
            assert_eq!(s.indices.len(), t.len());
        }
    }

    #[test]
    fn edge_groups_match_a_comparison_sort() {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let mut r = move |n: u32| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % n as u64) as u32
        };
        for case in 0..30 {
            let v = 2 + r(40);
            let topo: Vec<[u32; 3]> = (0..r(200)).map(|_| [r(v), r(v), r(v)]).collect();
            let mut keyed: Vec<(u64, u32)> = Vec::new();
            for (t, tri) in topo.iter().enumerate() {
                for k in 0..3 {
                    let (a, b) = (tri[k], tri[(k + 1) % 3]);
                    keyed.push((((a.min(b) as u64) << 32) | a.max(b) as u64, (3 * t + k) as u32));
                }
            }
            keyed.sort_unstable();
            assert_eq!(EdgeGroups::new(&topo).order, keyed.iter().map(|k| k.1).collect::<Vec<_>>(), "case {case}");
            // same_direction_edges against its definition.
            let mut d: Vec<u64> = topo
                .iter()
                .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
                .filter(|(a, b)| a != b)
                .map(|(a, b)| ((a as u64) << 32) | b as u64)
                .collect();
            d.sort_unstable();
            assert_eq!(same_direction_edges(&topo), d.windows(2).filter(|w| w[0] == w[1]).count(), "case {case}");
        }
    }

    #[test]
    fn duplicates_are_found_once_and_winding_matters_only_one_sided() {
        let (_, t) = cube();
        let mut topo = t.clone();
        topo.push(t[3]); // same winding, same rotation
        topo.push([t[5][1], t[5][2], t[5][0]]); // same winding, rotated
        topo.push([t[7][0], t[7][2], t[7][1]]); // reversed
        topo.push(t[3]);
        let g = EdgeGroups::new(&topo);
        let one = duplicate_triangles(&topo, &g, false);
        let two = duplicate_triangles(&topo, &g, true);
        let marked = |d: &[bool]| d.iter().enumerate().filter(|x| *x.1).map(|x| x.0).collect::<Vec<_>>();
        assert_eq!(marked(&one), vec![12, 13, 15]);
        assert_eq!(marked(&two), vec![12, 13, 14, 15]);
        assert!(duplicate_triangles(&t, &EdgeGroups::new(&t), true).iter().all(|d| !d), "a closed mesh has none");
    }
}
