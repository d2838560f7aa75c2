//! Analytic oracle for tests: takes a rectangular light (centre, full edge vectors `u`, `v`), one
//! convex planar polygon occluder and a receiver point `p`, produces the exact visible fraction
//! of the light's area seen from `p` (the quantity the paper's coverage computation, §3.2.2,
//! approximates and the 1024-sample shadow of §5.1 estimates). f64 throughout.
//!
//! Method: central projection of the polygon's vertices from `p` onto the light's plane (valid
//! because every vertex lies strictly between `p`'s plane parallel to the light and the light,
//! so the projection of the convex polygon is the convex polygon of the projected vertices),
//! Sutherland–Hodgman clipping against the light rectangle in the light's 2D frame, shoelace
//! area: `V = 1 − area / (|u|·|v|)`.

use glam::{DVec2, DVec3};

/// Visible fraction of the rect light `(light_center, u, v)` seen from `p` behind the convex
/// planar `polygon` (any winding).
///
/// # Panics
/// If `u` or `v` is zero, or some polygon vertex is not strictly between the plane through `p`
/// parallel to the light and the light's plane (the projection would not be a bounded convex
/// polygon).
pub fn rect_light_visibility_convex(light_center: DVec3, u: DVec3, v: DVec3, polygon: &[DVec3], p: DVec3) -> f64 {
    let (lu, lv) = (u.length(), v.length());
    assert!(lu > 0.0 && lv > 0.0, "light edge vectors must be non-zero");
    let (eu, ev) = (u / lu, v / lv);
    let n = eu.cross(ev);
    let dp = (p - light_center).dot(n);
    assert!(dp != 0.0, "p = {p} lies in the light's plane");
    if polygon.len() < 3 {
        return 1.0;
    }
    let projected: Vec<DVec2> = polygon
        .iter()
        .map(|&q| {
            let dq = (q - light_center).dot(n);
            let f = dq / dp; // 1 at p's plane, 0 at the light's plane
            assert!(f > 0.0 && f < 1.0, "occluder vertex {q} is not strictly between p = {p} and the light's plane");
            // x = p + (q − p)·s with (x − c)·n = 0: s = dp / (dp − dq).
            let x = p + (q - p) * (dp / (dp - dq));
            DVec2::new((x - light_center).dot(eu), (x - light_center).dot(ev))
        })
        .collect();
    let (hu, hv) = (lu / 2.0, lv / 2.0);
    let clipped = clip_to_rect(&projected, -hu, hu, -hv, hv);
    let area = polygon_area(&clipped).abs();
    (1.0 - area / (lu * lv)).clamp(0.0, 1.0)
}

/// Sutherland–Hodgman clip of a polygon against the axis-aligned box `[x0,x1]×[y0,y1]`.
pub fn clip_to_rect(poly: &[DVec2], x0: f64, x1: f64, y0: f64, y1: f64) -> Vec<DVec2> {
    // Each clip plane as (normal, offset): keep n·q <= d.
    let planes = [(DVec2::new(-1.0, 0.0), -x0), (DVec2::new(1.0, 0.0), x1), (DVec2::new(0.0, -1.0), -y0), (DVec2::new(0.0, 1.0), y1)];
    let mut cur = poly.to_vec();
    for (nrm, d) in planes {
        if cur.is_empty() {
            break;
        }
        let mut next = Vec::with_capacity(cur.len() + 1);
        for i in 0..cur.len() {
            let a = cur[i];
            let b = cur[(i + 1) % cur.len()];
            let da = nrm.dot(a) - d;
            let db = nrm.dot(b) - d;
            if da <= 0.0 {
                next.push(a);
            }
            if (da <= 0.0) != (db <= 0.0) {
                next.push(a + (b - a) * (da / (da - db)));
            }
        }
        cur = next;
    }
    cur
}

/// Signed shoelace area (positive counter-clockwise).
pub fn polygon_area(poly: &[DVec2]) -> f64 {
    let n = poly.len();
    if n < 3 {
        return 0.0;
    }
    (0..n).map(|i| poly[i].perp_dot(poly[(i + 1) % n])).sum::<f64>() * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    // Light: 2×2 square at height 2, facing down (u × v = -y); p at the origin.
    const C: DVec3 = DVec3::new(0.0, 2.0, 0.0);
    const U: DVec3 = DVec3::new(2.0, 0.0, 0.0);
    const V: DVec3 = DVec3::new(0.0, 0.0, 2.0);

    fn quad_at_height(h: f64, x0: f64, x1: f64, z0: f64, z1: f64) -> Vec<DVec3> {
        vec![DVec3::new(x0, h, z0), DVec3::new(x1, h, z0), DVec3::new(x1, h, z1), DVec3::new(x0, h, z1)]
    }

    #[test]
    fn half_covered() {
        // Occluder at height 1 (halfway), x ∈ [0, 5], z ∈ [-5, 5]: projects to x ∈ [0, 10] —
        // covers the half x > 0 of the light.
        let q = quad_at_height(1.0, 0.0, 5.0, -5.0, 5.0);
        let v = rect_light_visibility_convex(C, U, V, &q, DVec3::ZERO);
        assert!((v - 0.5).abs() < 1e-12, "{v}");
    }

    #[test]
    fn fully_covered_and_uncovered() {
        let big = quad_at_height(1.0, -2.0, 2.0, -2.0, 2.0);
        assert!(rect_light_visibility_convex(C, U, V, &big, DVec3::ZERO).abs() < 1e-12);
        let aside = quad_at_height(1.0, 3.0, 4.0, -1.0, 1.0);
        assert_eq!(rect_light_visibility_convex(C, U, V, &aside, DVec3::ZERO), 1.0);
    }

    #[test]
    fn small_square_inside() {
        // 0.5×0.5 square at height 1 projects to 1×1 (scale 2): covers 1/4 of the 4-unit light.
        let q = quad_at_height(1.0, -0.25, 0.25, -0.25, 0.25);
        let v = rect_light_visibility_convex(C, U, V, &q, DVec3::ZERO);
        assert!((v - 0.75).abs() < 1e-12, "{v}");
        // Reversed winding gives the same answer.
        let r: Vec<DVec3> = q.iter().rev().copied().collect();
        assert!((rect_light_visibility_convex(C, U, V, &r, DVec3::ZERO) - 0.75).abs() < 1e-12);
    }

    #[test]
    fn corner_quarter_and_triangle() {
        // Occluder covering x > 0, z > 0 of the projection: a quarter of the light.
        let q = quad_at_height(1.0, 0.0, 5.0, 0.0, 5.0);
        assert!((rect_light_visibility_convex(C, U, V, &q, DVec3::ZERO) - 0.75).abs() < 1e-12);
        // Triangle whose projection cuts the light along its diagonal: half.
        let t = vec![DVec3::new(-5.0, 1.0, 5.0), DVec3::new(5.0, 1.0, -5.0), DVec3::new(5.0, 1.0, 5.0)];
        assert!((rect_light_visibility_convex(C, U, V, &t, DVec3::ZERO) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn off_axis_point() {
        // p at (1, 0, 0); occluder edge at x = 1 at height 1 projects to x = 1 at the light:
        // the light's x ∈ [1, ...] part is empty, so an occluder on x < 1 projects to x < 1
        // and covers x ∈ [-1, 1): everything.
        let q = quad_at_height(1.0, -10.0, 1.0, -10.0, 10.0);
        let v = rect_light_visibility_convex(C, U, V, &q, DVec3::new(1.0, 0.0, 0.0));
        assert!(v.abs() < 1e-12, "{v}");
        // Edge at x = 0.5 (height 1): projects to x = 0 — half.
        let q = quad_at_height(1.0, -10.0, 0.5, -10.0, 10.0);
        let v = rect_light_visibility_convex(C, U, V, &q, DVec3::new(1.0, 0.0, 0.0));
        assert!((v - 0.5).abs() < 1e-12, "{v}");
    }

    #[test]
    #[should_panic]
    fn occluder_behind_light_panics() {
        let q = quad_at_height(3.0, -1.0, 1.0, -1.0, 1.0);
        rect_light_visibility_convex(C, U, V, &q, DVec3::ZERO);
    }
}
