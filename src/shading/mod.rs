//! Shading pass (paper Figure 3, first pass): takes the G-buffer, produces per light the
//! unshadowed diffuse + specular radiance from the light's centre (Blinn-Phong), and the ambient
//! term; the V-buffer later modulates the former. No distance falloff: a light delivers
//! `color × intensity × max(0, n·l)`; receivers behind a rect light's emitting plane get nothing.

use crate::raster::tiles::TiledBuffer;
use crate::raster::{GBuffer, View, receiver_point};
use crate::scene::{LightShape, Scene};
use glam::Vec3;

/// Shading terms, tile-major like the G-buffer.
pub struct Shading {
    /// Ambient × base colour on surfaces, background colour elsewhere.
    pub ambient: TiledBuffer<Vec3>,
    /// Per light: diffuse + specular, unshadowed.
    pub direct: Vec<TiledBuffer<Vec3>>,
}

/// Interpolated shading normal at p on triangle `tri` of `mesh`, facing the eye.
pub fn shading_normal(scene: &Scene, mesh: u32, tri: u32, p: Vec3, eye: Vec3) -> Vec3 {
    let m = &scene.meshes[mesh as usize];
    let [ia, ib, ic] = m.indices[tri as usize];
    let (a, b, c) = (m.positions[ia as usize], m.positions[ib as usize], m.positions[ic as usize]);
    let ng = (b - a).cross(c - a);
    let area2 = ng.length_squared();
    let mut n = if area2 > 0.0 {
        let wa = (c - b).cross(p - b).dot(ng) / area2;
        let wb = (a - c).cross(p - c).dot(ng) / area2;
        let wc = 1.0 - wa - wb;
        (m.normals[ia as usize] * wa + m.normals[ib as usize] * wb + m.normals[ic as usize] * wc).normalize_or_zero()
    } else {
        Vec3::ZERO
    };
    let ng = ng.normalize_or_zero();
    if n == Vec3::ZERO {
        n = ng;
    }
    // Two-sided shading: flip towards the viewer (by the geometric normal, robust at grazing).
    if ng.dot(eye - p) < 0.0 { -n } else { n }
}

/// `emission[i]`: the radiance scale of light i this frame (colour × intensity, times the mean
/// texel radiance for a textured light: the V-buffer then holds the covered fraction per channel).
pub fn shade(scene: &Scene, view: &View, gbuf: &GBuffer, emission: &[Vec3], sequential: bool) -> Shading {
    let mut ambient = TiledBuffer::new(view.width, view.height, scene.background);
    ambient.for_each_tile(sequential, |c, tile| {
        let g = gbuf.pixels.tile(c.index);
        for y in c.y0..c.y1 {
            for x in c.x0..c.x1 {
                let i = c.local(x, y);
                if g[i].is_hit() {
                    tile[i] = scene.ambient * scene.meshes[g[i].mesh as usize].material.base_color;
                }
            }
        }
    });
    let direct = scene
        .lights
        .iter()
        .zip(emission)
        .map(|(light, &e)| {
            let mut buf = TiledBuffer::new(view.width, view.height, Vec3::ZERO);
            let emit_n = match light.shape {
                LightShape::Rect { u, v } => Some(u.cross(v).normalize()),
                LightShape::Sphere { .. } => None,
            };
            buf.for_each_tile(sequential, |c, tile| {
                let g = gbuf.pixels.tile(c.index);
                for y in c.y0..c.y1 {
                    for x in c.x0..c.x1 {
                        let i = c.local(x, y);
                        let gp = g[i];
                        if !gp.is_hit() {
                            continue;
                        }
                        let p = receiver_point(view, x, y, gp.t);
                        if let Some(en) = emit_n
                            && en.dot(p - light.center) <= 0.0
                        {
                            continue;
                        }
                        let n = shading_normal(scene, gp.mesh, gp.tri, p, view.eye);
                        let l = (light.center - p).normalize_or_zero();
                        let ndl = n.dot(l);
                        if ndl <= 0.0 {
                            continue;
                        }
                        let mat = &scene.meshes[gp.mesh as usize].material;
                        let mut col = mat.base_color * ndl;
                        if mat.specular > 0.0 {
                            let h = (l + (view.eye - p).normalize_or_zero()).normalize_or_zero();
                            col += Vec3::splat(mat.specular * n.dot(h).max(0.0).powf(mat.shininess));
                        }
                        tile[i] = col * e;
                    }
                }
            });
            buf
        })
        .collect();
    Shading { ambient, direct }
}
