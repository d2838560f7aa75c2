//! Floating origin: takes a [`Scene`], produces its local origin (the geometry's bounds centre,
//! for a scene far from the world origin compared with its size) and the scene translated there.
//!
//! f32 coordinates have 24 bits: at 1e5 an ulp is 0.008, so receiver points, light samples and
//! shadow-ray origins computed in world space lose the detail of small geometry. Translating
//! everything (meshes, camera, lights) by the same vector changes no image, and the f32
//! subtraction `p − origin` is exact for every point within 2²⁴ ulps of the origin, so nothing
//! already in the scene is lost. Scene files go further: [`super::file`] applies the object
//! transforms in f64 and subtracts the origin before rounding to f32.

use super::{Aabb, Camera, Light, Mesh, Scene};
use glam::{DVec3, Vec3};
use std::sync::Arc;

/// The origin the renderer works around: zero when the geometry's bounds centre is within 4×
/// its extent of the world origin (then nothing changes, bit for bit), else that centre.
pub fn local_origin(bounds: &Aabb) -> Vec3 {
    if bounds.is_empty() {
        return Vec3::ZERO;
    }
    let c = (bounds.min.as_dvec3() + bounds.max.as_dvec3()) * 0.5;
    let extent = (bounds.max.as_dvec3() - bounds.min.as_dvec3()).max_element();
    if c.abs().max_element() <= 4.0 * extent { Vec3::ZERO } else { c.as_vec3() }
}

/// The same origin rule on f64 bounds (scene files, before anything is rounded to f32).
pub fn local_origin_f64(min: DVec3, max: DVec3) -> DVec3 {
    if !(min.cmple(max).all()) {
        return DVec3::ZERO;
    }
    let c = (min + max) * 0.5;
    let rounded = c.as_vec3().as_dvec3();
    // (A centre beyond f32 range is no origin: such points are refused later, by name.)
    if c.abs().max_element() <= 4.0 * (max - min).max_element() || !rounded.is_finite() { DVec3::ZERO } else { rounded }
}

/// `camera` translated by `-origin`.
pub fn camera_rebased(camera: &Camera, origin: Vec3) -> Camera {
    Camera { eye: camera.eye - origin, target: camera.target - origin, ..camera.clone() }
}

/// `light` translated by `-origin`.
pub fn light_rebased(light: &Light, origin: Vec3) -> Light {
    Light { center: light.center - origin, ..light.clone() }
}

/// `scene` translated by `-origin` (meshes copied only when `origin` is not zero).
pub fn rebased(scene: &Scene, origin: Vec3) -> Scene {
    if origin == Vec3::ZERO {
        return scene.clone();
    }
    let meshes: Vec<Mesh> =
        scene.meshes.iter().map(|m| Mesh { positions: m.positions.iter().map(|&p| p - origin).collect(), ..m.clone() }).collect();
    Scene {
        meshes: Arc::new(meshes),
        camera: camera_rebased(&scene.camera, origin),
        lights: scene.lights.iter().map(|l| light_rebased(l, origin)).collect(),
        ambient: scene.ambient,
        background: scene.background,
    }
}
