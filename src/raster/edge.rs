//! Edge functions in eye space: takes eye-relative homogeneous vertices (finite points as
//! position vectors from the eye, points at infinity as directions), produces per-edge affine
//! functions of the integer pixel coordinates, `E(x, y) = A·x + B·y + C = d(x, y) · (v_i × v_j)`,
//! where `d(x, y)` is the eye-space ray through the centre of pixel (x, y) (Olano & Greer 1997:
//! no division, so vertices near or at infinity and behind the eye need no special case).
//!
//! Exactness: the coefficients of an edge traversed in the opposite direction are the exact
//! negation (IEEE subtraction and multiplication commute with negation), so with the tie rule of
//! [`EdgeFn::inside`] a pixel exactly on an edge shared by two polygons belongs to exactly one.

use glam::DVec3;

/// Maps integer pixel coordinates to eye-space ray directions `d = (ax + bx·x, ay + by·y, -1)`.
#[derive(Clone, Copy, Debug)]
pub struct PixelRays {
    pub ax: f64,
    pub bx: f64,
    pub ay: f64,
    pub by: f64,
}

impl PixelRays {
    pub fn new(width: u32, height: u32, fov_y_deg: f32) -> PixelRays {
        let th = (fov_y_deg as f64).to_radians() * 0.5;
        let ty = th.tan();
        let tx = ty * width as f64 / height as f64;
        // x_ndc = (x + 0.5) / W * 2 - 1, y_ndc = 1 - (y + 0.5) / H * 2.
        PixelRays {
            bx: 2.0 * tx / width as f64,
            ax: (1.0 / width as f64 - 1.0) * tx,
            by: -2.0 * ty / height as f64,
            ay: (1.0 - 1.0 / height as f64) * ty,
        }
    }
    #[inline]
    pub fn dir(&self, x: f64, y: f64) -> DVec3 {
        DVec3::new(self.ax + self.bx * x, self.ay + self.by * y, -1.0)
    }
    /// Continuous screen coordinates (pixel centres at +0.5) of an eye-space point in front of
    /// the eye (`z < 0`).
    #[inline]
    pub fn project(&self, v: DVec3) -> (f64, f64) {
        let w = -v.z;
        ((v.x / w - self.ax) / self.bx + 0.5, (v.y / w - self.ay) / self.by + 0.5)
    }
    /// The affine function `(x, y) ↦ d(x, y) · n`.
    #[inline]
    pub fn affine(&self, n: DVec3) -> EdgeFn {
        EdgeFn { a: (n.x * self.bx) as f32, b: (n.y * self.by) as f32, c: (n.x * self.ax + n.y * self.ay - n.z) as f32 }
    }
}

/// `E(x, y) = a·x + b·y + c` over integer pixel coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EdgeFn {
    pub a: f32,
    pub b: f32,
    pub c: f32,
}

impl EdgeFn {
    /// The edge from `vi` to `vj` (eye-relative): positive on the left when seen from the eye
    /// looking along the ray... sign conventions are handled by the callers via [`EdgeFn::neg`].
    pub fn new(rays: &PixelRays, vi: DVec3, vj: DVec3) -> EdgeFn {
        rays.affine(vi.cross(vj))
    }
    #[inline]
    pub fn neg(self) -> EdgeFn {
        EdgeFn { a: -self.a, b: -self.b, c: -self.c }
    }
    /// Row term `b·y + c`; evaluate a pixel as `a·x + row`. (Kept as two steps so that the
    /// negated edge gives exactly the negated value.)
    #[inline]
    pub fn row(&self, y: f32) -> f32 {
        self.b * y + self.c
    }
    #[inline]
    pub fn eval(&self, x: f32, y: f32) -> f32 {
        self.a * x + self.row(y)
    }
    /// Fill rule: strictly positive, or exactly zero on an edge whose normal points to +x (or to
    /// +y when vertical). Of two exactly opposite edges, exactly one passes the tie.
    #[inline]
    pub fn inside(&self, e: f32) -> bool {
        e > 0.0 || (e == 0.0 && (self.a > 0.0 || (self.a == 0.0 && self.b > 0.0)))
    }
}
