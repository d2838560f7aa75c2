//! Built-in shapes: takes a few sizes, produces object-space geometry (positions, unit normals,
//! CCW-outward triangles) without any file. Closed shapes are closed once welded
//! (see [`super::weld`]); flat shapes face +Y.
//!
//! All shapes are centred at the origin; the axis of the cylinder, cone and torus is +Y.
//! Segment/ring counts below the minimum that makes sense are raised to it (3 segments,
//! 2 rings); the scene file rejects them with a clear error before they get here.

use glam::Vec3;
use std::f32::consts::TAU;

/// Object-space geometry: positions, per-vertex unit normals (same length), CCW-outward triangles.
pub type Geometry = (Vec<Vec3>, Vec<Vec3>, Vec<[u32; 3]>);

/// A single-sided `size_x × size_z` rectangle in the XZ plane (y = 0), two triangles facing +Y.
pub fn plane(size_x: f32, size_z: f32) -> Geometry {
    let (x, z) = (0.5 * size_x, 0.5 * size_z);
    let positions = vec![Vec3::new(-x, 0.0, -z), Vec3::new(-x, 0.0, z), Vec3::new(x, 0.0, z), Vec3::new(x, 0.0, -z)];
    let normals = vec![Vec3::Y; 4];
    (positions, normals, vec![[0, 1, 2], [0, 2, 3]])
}

/// A `w × h` quad facing +Y (width along X, height along Z); the same as [`plane`].
pub fn quad(w: f32, h: f32) -> Geometry {
    plane(w, h)
}

/// An equilateral triangle with side `size` in the XZ plane (y = 0), centroid at the origin,
/// facing +Y, one vertex towards -Z.
pub fn triangle(size: f32) -> Geometry {
    let r = size / 3f32.sqrt(); // circumradius
    let positions = (0..3)
        .map(|k| {
            let a = k as f32 * TAU / 3.0;
            Vec3::new(-r * a.sin(), 0.0, -r * a.cos())
        })
        .collect();
    (positions, vec![Vec3::Y; 3], vec![[0, 1, 2]])
}

/// A closed axis-aligned box of extent `size` centred at the origin: 24 vertices (4 per face,
/// flat normals), 12 triangles.
pub fn boxx(size: Vec3) -> Geometry {
    let h = 0.5 * size;
    let mut positions = Vec::with_capacity(24);
    let mut normals = Vec::with_capacity(24);
    let mut indices = Vec::with_capacity(12);
    for axis in 0..3 {
        for sign in [1.0f32, -1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            // Two tangents with t1 × t2 = n.
            let mut t1 = Vec3::ZERO;
            t1[(axis + 1) % 3] = 1.0;
            let t2 = n.cross(t1);
            let base = positions.len() as u32;
            for (a, b) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                positions.push((n + a * t1 + b * t2) * h);
                normals.push(n);
            }
            indices.push([base, base + 1, base + 2]);
            indices.push([base, base + 2, base + 3]);
        }
    }
    (positions, normals, indices)
}

/// A closed UV sphere: `segments` around Y (≥ 3), `rings` from pole to pole (≥ 2), one vertex
/// per pole and no duplicated seam, so the topology is closed even before welding.
pub fn sphere(radius: f32, segments: u32, rings: u32) -> Geometry {
    let (segs, rings) = (segments.max(3), rings.max(2));
    let mut dirs = vec![Vec3::Y];
    for i in 1..rings {
        let theta = i as f32 / rings as f32 * std::f32::consts::PI;
        let (st, ct) = theta.sin_cos();
        for j in 0..segs {
            let phi = j as f32 / segs as f32 * TAU;
            let (sp, cp) = phi.sin_cos();
            dirs.push(Vec3::new(st * cp, ct, -st * sp));
        }
    }
    dirs.push(Vec3::NEG_Y);
    let south = dirs.len() as u32 - 1;
    let ring = |i: u32, j: u32| 1 + (i - 1) * segs + j % segs; // i in 1..rings
    let mut indices = Vec::new();
    for j in 0..segs {
        indices.push([0, ring(1, j), ring(1, j + 1)]);
        indices.push([south, ring(rings - 1, j + 1), ring(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segs {
            let (a, b, c, d) = (ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1));
            indices.push([a, b, c]);
            indices.push([a, c, d]);
        }
    }
    let positions = dirs.iter().map(|&d| d * radius).collect();
    (positions, dirs, indices)
}

/// Unit direction in the XZ plane at angle `phi`; CCW seen from +Y as `phi` grows.
fn around(phi: f32) -> Vec3 {
    let (s, c) = phi.sin_cos();
    Vec3::new(c, 0.0, -s)
}

/// A closed cylinder of `radius` around Y, from y = -height/2 to y = +height/2, with flat caps.
/// Side and cap vertices are split (different normals) and meet again after welding.
pub fn cylinder(radius: f32, height: f32, segments: u32) -> Geometry {
    let segs = segments.max(3);
    let hy = 0.5 * height;
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut indices = Vec::new();
    // Side: bottom ring at 0..segs, top ring at segs..2segs.
    for y in [-hy, hy] {
        for j in 0..segs {
            let d = around(j as f32 / segs as f32 * TAU);
            positions.push(d * radius + Vec3::Y * y);
            normals.push(d);
        }
    }
    for j in 0..segs {
        let k = (j + 1) % segs;
        let (b0, b1, t0, t1) = (j, k, segs + j, segs + k);
        indices.push([b0, b1, t1]);
        indices.push([b0, t1, t0]);
    }
    cap(&mut positions, &mut normals, &mut indices, radius, -hy, segs, false);
    cap(&mut positions, &mut normals, &mut indices, radius, hy, segs, true);
    (positions, normals, indices)
}

/// A flat disc cap at height `y`, facing +Y (`up`) or -Y.
fn cap(positions: &mut Vec<Vec3>, normals: &mut Vec<Vec3>, indices: &mut Vec<[u32; 3]>, radius: f32, y: f32, segs: u32, up: bool) {
    let n = if up { Vec3::Y } else { Vec3::NEG_Y };
    let centre = positions.len() as u32;
    positions.push(Vec3::Y * y);
    normals.push(n);
    for j in 0..segs {
        positions.push(around(j as f32 / segs as f32 * TAU) * radius + Vec3::Y * y);
        normals.push(n);
    }
    for j in 0..segs {
        let (a, b) = (centre + 1 + j, centre + 1 + (j + 1) % segs);
        indices.push(if up { [centre, a, b] } else { [centre, b, a] });
    }
}

/// A closed cone of base `radius`, base disc at y = -height/2, apex at y = +height/2.
/// The apex is split per segment (smooth side normals) and welds back to one vertex.
pub fn cone(radius: f32, height: f32, segments: u32) -> Geometry {
    let segs = segments.max(3);
    let hy = 0.5 * height;
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut indices = Vec::new();
    // Side normal of a cone: radial × height + Y × radius, normalised.
    let side_normal = |d: Vec3| (d * height + Vec3::Y * radius).normalize_or_zero();
    for j in 0..segs {
        let d = around(j as f32 / segs as f32 * TAU);
        positions.push(d * radius - Vec3::Y * hy);
        normals.push(side_normal(d));
    }
    for j in 0..segs {
        let d = around((j as f32 + 0.5) / segs as f32 * TAU);
        positions.push(Vec3::Y * hy);
        normals.push(side_normal(d));
    }
    for j in 0..segs {
        indices.push([j, (j + 1) % segs, segs + j]);
    }
    cap(&mut positions, &mut normals, &mut indices, radius, -hy, segs, false);
    (positions, normals, indices)
}

/// A closed torus around Y: `major_radius` from the centre to the tube centre, tube radius
/// `minor_radius`; `segments` around the main ring (≥ 3), `rings` around the tube (≥ 3).
/// Vertices wrap around (no seams).
pub fn torus(major_radius: f32, minor_radius: f32, segments: u32, rings: u32) -> Geometry {
    let (segs, rings) = (segments.max(3), rings.max(3));
    let mut positions = Vec::with_capacity((segs * rings) as usize);
    let mut normals = Vec::with_capacity((segs * rings) as usize);
    for i in 0..segs {
        let d = around(i as f32 / segs as f32 * TAU);
        for j in 0..rings {
            let (s, c) = (j as f32 / rings as f32 * TAU).sin_cos();
            let n = d * c + Vec3::Y * s;
            positions.push(d * major_radius + n * minor_radius);
            normals.push(n);
        }
    }
    let at = |i: u32, j: u32| (i % segs) * rings + j % rings;
    let mut indices = Vec::with_capacity((2 * segs * rings) as usize);
    for i in 0..segs {
        for j in 0..rings {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            indices.push([a, b, c]);
            indices.push([a, c, d]);
        }
    }
    (positions, normals, indices)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::weld::weld;
    use std::collections::HashMap;

    fn signed_volume((p, _, idx): &Geometry) -> f32 {
        idx.iter().map(|t| p[t[0] as usize].dot(p[t[1] as usize].cross(p[t[2] as usize])) / 6.0).sum()
    }

    fn assert_closed(g: &Geometry) {
        let topo = weld(&g.0, &g.2);
        let mut e: HashMap<(u32, u32), i32> = HashMap::new();
        for t in &topo {
            for k in 0..3 {
                *e.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &n) in &e {
            assert_eq!(n, 1, "edge {a}-{b} used {n} times in the same direction");
            assert_eq!(e.get(&(b, a)), Some(&1), "edge {a}-{b} has no opposite");
        }
    }

    /// Triangle normals agree with the stored vertex normals (CCW outward).
    fn assert_facing(g: &Geometry) {
        let (p, n, idx) = g;
        assert_eq!(p.len(), n.len());
        for t in idx {
            let [a, b, c] = t.map(|i| p[i as usize]);
            let f = (b - a).cross(c - a);
            let avg: Vec3 = t.iter().map(|&i| n[i as usize]).sum();
            assert!(f.dot(avg) > 0.0, "triangle {t:?} faces against its normals");
        }
    }

    #[test]
    fn closed_shapes_are_closed_and_outward() {
        let shapes = [
            ("box", boxx(Vec3::new(1.0, 2.0, 3.0)), 6.0),
            ("sphere", sphere(1.0, 32, 16), 4.0 / 3.0 * std::f32::consts::PI),
            ("cylinder", cylinder(0.5, 2.0, 48), std::f32::consts::PI * 0.25 * 2.0),
            ("cone", cone(0.5, 2.0, 48), std::f32::consts::PI * 0.25 * 2.0 / 3.0),
            ("torus", torus(1.0, 0.25, 64, 32), 2.0 * std::f32::consts::PI.powi(2) * 0.0625),
        ];
        for (name, g, vol) in &shapes {
            assert_closed(g);
            assert_facing(g);
            let v = signed_volume(g);
            assert!(v > 0.0, "{name}: signed volume {v}");
            assert!((v - vol).abs() < 0.02 * vol, "{name}: volume {v} vs analytic {vol}");
        }
    }

    #[test]
    fn flat_shapes_face_up() {
        for g in [plane(2.0, 3.0), quad(1.0, 1.0), triangle(1.0)] {
            assert_facing(&g);
            for t in &g.2 {
                let [a, b, c] = t.map(|i| g.0[i as usize]);
                assert!((b - a).cross(c - a).normalize().dot(Vec3::Y) > 0.9999);
            }
        }
        let (p, _, _) = plane(2.0, 4.0);
        assert!(p.iter().all(|v| v.x.abs() == 1.0 && v.z.abs() == 2.0 && v.y == 0.0));
        let (p, _, _) = triangle(1.0);
        assert!(((p[0] - p[1]).length() - 1.0).abs() < 1e-5);
        assert!(p.iter().sum::<Vec3>().length() < 1e-5);
    }

    #[test]
    fn low_counts_are_raised() {
        let g = sphere(1.0, 0, 0);
        assert_closed(&g);
        let g = torus(1.0, 0.5, 1, 1);
        assert_closed(&g);
        assert_closed(&cylinder(1.0, 1.0, 0));
        assert_closed(&cone(1.0, 1.0, 2));
    }
}
