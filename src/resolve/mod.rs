//! V-buffer resolve (paper Figure 3): takes the shading terms and one V-buffer per light,
//! produces the image `ambient + Σ_lights clamp(V, 0, 1) ⊙ (diffuse + specular)`.

use crate::raster::tiles::TiledBuffer;
use crate::shading::Shading;
use glam::Vec3;

/// Row-major image from the shading terms and the clamped row-major V-buffers.
pub fn resolve(shading: &Shading, vbuffers: &[Vec<Vec3>]) -> Vec<Vec3> {
    let mut img = shading.ambient.to_row_major();
    for (direct, v) in shading.direct.iter().zip(vbuffers) {
        let d = direct.to_row_major();
        for ((o, d), v) in img.iter_mut().zip(d).zip(v) {
            *o += d * v.clamp(Vec3::ZERO, Vec3::ONE);
        }
    }
    img
}

/// Row-major scalar V-buffer as RGB, background forced to 1.
pub fn scalar_to_rgb(v: &TiledBuffer<f32>, receiver: &[bool]) -> Vec<Vec3> {
    v.to_row_major().iter().zip(receiver).map(|(&v, &r)| if r { Vec3::splat(v.clamp(0.0, 1.0)) } else { Vec3::ONE }).collect()
}
