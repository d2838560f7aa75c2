//! V-buffer resolve (paper Figure 3): takes the shading terms and one V-buffer per light,
//! produces the image `ambient + Σ_lights clamp(V, 0, 1) ⊙ (diffuse + specular)`.

use crate::raster::rows::{for_each_segment, map_row_major};
use crate::raster::tiles::TiledBuffer;
use crate::shading::Shading;
use glam::Vec3;

/// Row-major image from the shading terms and the clamped row-major V-buffers.
///
/// One pass over the image in row-major order, reading the tiled terms a tile row at a time;
/// per pixel the lights are added in order (`((ambient + d₀·V₀) + d₁·V₁) + …`), the same sums
/// as adding one light's term to the whole image after the other.
pub fn resolve(shading: &Shading, vbuffers: &[Vec<Vec3>]) -> Vec<Vec3> {
    let amb = &shading.ambient;
    let lights: Vec<(&[Vec3], &[Vec3])> = shading.direct.iter().zip(vbuffers).map(|(d, v)| (&d.data[..], &v[..])).collect();
    let mut img = Vec::with_capacity((amb.grid.width * amb.grid.height) as usize);
    for_each_segment(&amb.grid, |rm, tiled, len| match lights[..] {
        [] => img.extend_from_slice(&amb.data[tiled..tiled + len]),
        [(d, v)] => img.extend(
            amb.data[tiled..tiled + len]
                .iter()
                .zip(&d[tiled..tiled + len])
                .zip(&v[rm..rm + len])
                .map(|((&a, &d), &v)| a + d * v.clamp(Vec3::ZERO, Vec3::ONE)),
        ),
        _ => img.extend((0..len).map(|i| {
            let mut o = amb.data[tiled + i];
            for (d, v) in &lights {
                o += d[tiled + i] * v[rm + i].clamp(Vec3::ZERO, Vec3::ONE);
            }
            o
        })),
    });
    img
}

/// Row-major RGB V-buffer (a textured light's), clamped, background forced to 1, and 1 in the
/// `dark` channels the light does not emit (nothing there to occlude: the reference's
/// convention, not `1 − H`).
pub fn rgb_to_rgb(v: &TiledBuffer<Vec3>, receiver: &[bool], dark: glam::BVec3) -> Vec<Vec3> {
    assert_eq!(receiver.len(), (v.grid.width * v.grid.height) as usize, "receiver mask of another image size");
    let mut r = receiver.iter();
    map_row_major(v, |v| if *r.next().unwrap() { Vec3::select(dark, Vec3::ONE, v.clamp(Vec3::ZERO, Vec3::ONE)) } else { Vec3::ONE })
}

/// Row-major scalar V-buffer as RGB, background forced to 1. `receiver` is the row-major
/// receiver mask of the same image ([`crate::raster::GBuffer::receiver_mask`]).
pub fn scalar_to_rgb(v: &TiledBuffer<f32>, receiver: &[bool]) -> Vec<Vec3> {
    assert_eq!(receiver.len(), (v.grid.width * v.grid.height) as usize, "receiver mask of another image size");
    let mut r = receiver.iter();
    map_row_major(v, |&v| if *r.next().unwrap() { Vec3::splat(v.clamp(0.0, 1.0)) } else { Vec3::ONE })
}
