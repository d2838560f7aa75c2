//! The light as the coverage code sees it: takes a scene light, produces its [`Emitter`] — the
//! rectangular light's frame (paper §3.2.2, Figure 8: origin at the light centre, axes û, v̂ and
//! the emitting side n, half sizes) or the sphere (§5.3) — the one conversion every soft
//! shadow method (CPU pass 2, depth complexity sampling, GPU) starts from.

use crate::scene::{Light, LightShape};
use glam::{DVec3, Vec3};

/// Receivers farther than this many light half-sizes (`hu + hv`) from a rect light's centre get
/// their exact coverage in f64 ([`LightFrame::is_far`]). Measured on the kernel alone (inputs
/// rounded to the f32 light frame, an edge 1–10 units above the receiver): f32 vs f64 differ by
/// up to 2e-5 at 10 half-sizes, 3e-3 at 100 and 0.46 at 1000, where both are also off the truth
/// by the f32 light-frame translation. At 32 the f32 kernel is good to ~1e-3 and no scene with
/// a light near its objects pays for f64.
pub const FAR_LIGHT_SIZES: f32 = 32.0;

/// The rectangular light as the wedge and coverage code see it.
#[derive(Clone, Copy, Debug)]
pub struct LightFrame {
    pub lc: Vec3,
    pub u_hat: Vec3,
    pub v_hat: Vec3,
    pub n: Vec3,
    pub hu: f32,
    pub hv: f32,
}

impl LightFrame {
    pub fn rect(lc: Vec3, u: Vec3, v: Vec3) -> LightFrame {
        let u_hat = u.normalize();
        let v_hat = v.normalize();
        LightFrame { lc, u_hat, v_hat, n: u_hat.cross(v_hat), hu: u.length() * 0.5, hv: v.length() * 0.5 }
    }
    #[inline]
    pub fn to_light(&self, p: Vec3) -> [f32; 3] {
        let q = p - self.lc;
        [q.dot(self.u_hat), q.dot(self.v_hat), q.dot(self.n)]
    }
    /// [`LightFrame::to_light`] in f64: the translation to the light centre is exact for any
    /// f32 point, so a receiver and an occluder far from the light keep their difference.
    #[inline]
    pub fn to_light64(&self, p: Vec3) -> [f64; 3] {
        let q = p.as_dvec3() - self.lc.as_dvec3();
        [q.dot(self.u_hat.as_dvec3()), q.dot(self.v_hat.as_dvec3()), q.dot(self.n.as_dvec3())]
    }
    /// Is `pl` (a receiver in light-frame f32 coordinates) so far from the light, compared with
    /// the light's size, that the f32 coverage loses the receiver-to-occluder difference? Beyond
    /// [`FAR_LIGHT_SIZES`] half-sizes pass 2 evaluates the coverage in f64 from world
    /// coordinates ([`LightFrame::far_coverage`]).
    #[inline(always)]
    pub fn is_far(&self, pl: [f32; 3]) -> bool {
        let r2 = pl[0] * pl[0] + pl[1] * pl[1] + pl[2] * pl[2];
        let h = (self.hu + self.hv) * FAR_LIGHT_SIZES;
        !(r2 <= h * h)
    }
    /// The exact rect coverage of the wedge's edge `e0 → e1` (world) seen from `p` (world) for
    /// side `s`, with the light frame and the kernel in f64.
    pub fn far_coverage(&self, p: Vec3, e0: Vec3, e1: Vec3, s: f32) -> f32 {
        let k = super::rect_edge_coverage(
            self.hu as f64,
            self.hv as f64,
            self.to_light64(p),
            self.to_light64(e0),
            self.to_light64(e1),
            s as f64,
        );
        k as f32
    }
    pub fn corners(&self) -> [DVec3; 4] {
        let (c, u, v) = (self.lc.as_dvec3(), (self.u_hat * self.hu).as_dvec3(), (self.v_hat * self.hv).as_dvec3());
        [c - u - v, c + u - v, c + u + v, c - u + v]
    }
}

/// The light shape as pass 2 sees it.
#[derive(Clone, Copy, Debug)]
pub enum Emitter {
    Rect(LightFrame),
    /// Sphere light (paper §5.3): wedge planes tangent to the sphere, disk coverage per pixel.
    Sphere {
        c: Vec3,
        r: f32,
    },
}

impl Emitter {
    /// The emitter of a scene light (its shape at its centre).
    pub fn of(light: &Light) -> Emitter {
        match light.shape {
            LightShape::Rect { u, v } => Emitter::Rect(LightFrame::rect(light.center, u, v)),
            LightShape::Sphere { radius } => Emitter::Sphere { c: light.center, r: radius },
        }
    }
}
