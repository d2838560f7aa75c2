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

/// For every vertex, the index of its representative: the lowest-index vertex whose position is
/// within `WELD_TOLERANCE × bbox diagonal` of it (greedy in index order, so a representative is
/// always the lowest index of its group). O(n) expected, with a hash grid of cell size equal to
/// the tolerance and a 27-cell neighbourhood lookup.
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
    let cell = |p: Vec3| -> [i64; 3] { ((p - lo) / eps).floor().to_array().map(|c| c as i64) };
    let eps2 = eps * eps;
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::with_capacity(positions.len());
    for (i, &p) in positions.iter().enumerate() {
        if !p.is_finite() {
            continue;
        }
        let c = cell(p);
        let mut best: Option<u32> = None;
        for dx in -1..=1i64 {
            for dy in -1..=1i64 {
                for dz in -1..=1i64 {
                    let key = [c[0].saturating_add(dx), c[1].saturating_add(dy), c[2].saturating_add(dz)];
                    if let Some(list) = grid.get(&key) {
                        for &r in list {
                            if positions[r as usize].distance_squared(p) <= eps2 && best.is_none_or(|b| r < b) {
                                best = Some(r);
                            }
                        }
                    }
                }
            }
        }
        match best {
            Some(r) => reps[i] = r,
            None => grid.entry(c).or_default().push(i as u32),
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
