//! Scene model: takes loaded or built-in geometry, produces the plain values every stage reads
//! (world-space meshes with a welded topology, one camera, area lights).
//!
//! The core never touches files: `file` (TOML), `obj` (tobj) and `gltf` load into these types,
//! `primitives` builds meshes without files.

pub mod bench;
pub mod file;
pub mod gltf;
pub mod hash;
pub mod limits;
pub mod obj;
pub mod open;
pub mod origin;
pub mod primitives;
pub mod texture;
pub mod weld;

use crate::error::{Error, Result};
use glam::{Mat4, Vec2, Vec3};
use std::sync::Arc;

/// Largest coordinate magnitude accepted for vertices, the camera and lights: far beyond any real
/// scene, and small enough that squared distances and cross products stay finite in f32.
pub const MAX_COORDINATE: f32 = 1e15;

/// Shortest rect light edge (and smallest sphere light diameter) accepted: far below any light
/// that differs from a point, far above the sizes whose areas underflow f32.
pub const MIN_LIGHT_SIZE: f32 = 1e-12;
/// Longest rect light edge (and largest sphere light diameter) accepted.
pub const MAX_LIGHT_SIZE: f32 = 2.0 * MAX_COORDINATE;

/// Largest image side accepted (pixels). Larger sizes are refused with a clear error.
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// Surface description shared by all triangles of a mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Linear RGB albedo.
    pub base_color: Vec3,
    /// Blinn-Phong specular strength (0 = none).
    pub specular: f32,
    /// Blinn-Phong exponent.
    pub shininess: f32,
    /// Whether the mesh is a shadow caster (it always receives).
    pub casts_shadow: bool,
    /// A sheet that may face away from the light: triangles facing away are flipped for
    /// silhouette detection, so both faces cast. Closed meshes leave this off.
    pub two_sided: bool,
    /// Colour texture multiplying `base_color` (glTF `baseColorTexture`, OBJ `map_Kd`), looked
    /// up at the mesh's [`Mesh::uvs`]; ignored on a mesh without texture coordinates.
    pub base_color_texture: Option<Arc<texture::Texture>>,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            base_color: Vec3::splat(0.8),
            specular: 0.0,
            shininess: 32.0,
            casts_shadow: true,
            two_sided: false,
            base_color_texture: None,
        }
    }
}

/// Optional per-vertex attributes beyond positions and normals (each, when given, one per
/// position).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VertexData {
    /// Texture coordinates for [`Material::base_color_texture`].
    pub uvs: Option<Vec<Vec2>>,
    /// Linear RGB vertex colours multiplying the base colour (glTF `COLOR_0`, OBJ `v x y z r g b`).
    pub colors: Option<Vec<Vec3>>,
}

/// A triangle mesh in world space.
///
/// `positions`/`normals`/`indices` are the render buffers (split at seams as the file had them).
/// `topology` is the welded index buffer: the same triangles, but every index replaced by the
/// representative of its welded position group, so that edges across UV/normal seams are shared.
/// Silhouette detection uses `topology`; the rasterizer uses `indices`.
#[derive(Clone, Debug)]
pub struct Mesh {
    pub name: String,
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals (same length as `positions`), unit length.
    pub normals: Vec<Vec3>,
    pub indices: Vec<[u32; 3]>,
    pub topology: Vec<[u32; 3]>,
    pub material: Material,
    /// Per-vertex texture coordinates (same length as `positions`), or empty.
    pub uvs: Vec<Vec2>,
    /// Per-vertex linear RGB colours (same length as `positions`), or empty.
    pub colors: Vec<Vec3>,
}

impl Mesh {
    /// Build a world-space mesh from object-space data: applies `transform` to positions and
    /// normals, computes normals when absent, welds the topology, and validates everything.
    pub fn new(
        name: impl Into<String>,
        positions: Vec<Vec3>,
        normals: Option<Vec<Vec3>>,
        indices: Vec<[u32; 3]>,
        transform: Mat4,
        material: Material,
    ) -> Result<Mesh> {
        Self::with_crease(name, positions, normals, indices, transform, material, weld::DEFAULT_CREASE_DEG)
    }

    /// [`Mesh::new`] with the crease angle (degrees) for normals computed when none are given
    /// ([`weld::smooth_normals`]).
    pub fn with_crease(
        name: impl Into<String>,
        positions: Vec<Vec3>,
        normals: Option<Vec<Vec3>>,
        indices: Vec<[u32; 3]>,
        transform: Mat4,
        material: Material,
        crease_deg: f32,
    ) -> Result<Mesh> {
        Self::with_vertex_data(name, positions, normals, VertexData::default(), indices, transform, material, crease_deg)
    }

    /// [`Mesh::with_crease`] with texture coordinates and vertex colours (checked: one per
    /// position, finite; colours >= 0).
    #[allow(clippy::too_many_arguments)]
    pub fn with_vertex_data(
        name: impl Into<String>,
        positions: Vec<Vec3>,
        normals: Option<Vec<Vec3>>,
        data: VertexData,
        indices: Vec<[u32; 3]>,
        transform: Mat4,
        material: Material,
        crease_deg: f32,
    ) -> Result<Mesh> {
        let name = name.into();
        if let Some(uvs) = &data.uvs {
            if uvs.len() != positions.len() {
                return Err(Error::invalid(format!("mesh '{name}': {} texture coordinates for {} vertices", uvs.len(), positions.len())));
            }
            if let Some(i) = uvs.iter().position(|v| !v.is_finite()) {
                return Err(Error::invalid(format!("mesh '{name}': texture coordinate {i} is not finite ({})", uvs[i])));
            }
        }
        if let Some(colors) = &data.colors {
            if colors.len() != positions.len() {
                return Err(Error::invalid(format!("mesh '{name}': {} vertex colours for {} vertices", colors.len(), positions.len())));
            }
            if let Some(i) = colors.iter().position(|c| !(c.is_finite() && c.min_element() >= 0.0)) {
                return Err(Error::invalid(format!("mesh '{name}': vertex colour {i} is {}: must be finite and >= 0", colors[i])));
            }
        }
        if let Some((i, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(Error::invalid(format!("mesh '{name}': vertex {i} has a non-finite coordinate {p}")));
        }
        if let Some((t, tri)) = indices.iter().enumerate().find(|(_, t)| t.iter().any(|&i| i as usize >= positions.len())) {
            return Err(Error::invalid(format!(
                "mesh '{name}': triangle {t} indexes vertex {} but there are only {} vertices",
                tri.iter().max().unwrap(),
                positions.len()
            )));
        }
        if !transform.is_finite() {
            return Err(Error::invalid(format!("mesh '{name}': transform is not finite")));
        }
        let positions: Vec<Vec3> = positions.iter().map(|&p| transform.transform_point3(p)).collect();
        if let Some((i, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite() || p.abs().max_element() > MAX_COORDINATE) {
            return Err(Error::invalid(format!(
                "mesh '{name}': vertex {i} is at {p} after its transform: coordinates must be finite and at most {MAX_COORDINATE:e} in magnitude"
            )));
        }
        let normal_matrix = transform.inverse().transpose();
        let VertexData { uvs, colors } = data;
        let (positions, normals, indices, uvs, colors) = match normals {
            Some(n) if n.len() == positions.len() && n.iter().all(|v| v.is_finite()) => {
                let n = n.iter().map(|&v| normal_matrix.transform_vector3(v).normalize_or_zero()).collect();
                (positions, n, indices, uvs.unwrap_or_default(), colors.unwrap_or_default())
            }
            // None given: smooth over the welded topology, sharp beyond the crease angle. A
            // vertex split at a crease keeps its texture coordinate and colour.
            _ => {
                let s = weld::smooth_normals_split(&positions, &indices, crease_deg);
                fn gather<T: Copy>(a: Option<Vec<T>>, source: &[u32]) -> Vec<T> {
                    a.map(|a| source.iter().map(|&i| a[i as usize]).collect()).unwrap_or_default()
                }
                let (uvs, colors) = (gather(uvs, &s.source), gather(colors, &s.source));
                (s.positions, s.normals, s.indices, uvs, colors)
            }
        };
        let topology = weld::weld(&positions, &indices);
        Ok(Mesh { name, positions, normals, indices, topology, material, uvs, colors })
    }

    pub fn triangle(&self, t: usize) -> [Vec3; 3] {
        let [a, b, c] = self.indices[t];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }

    pub fn bounds(&self) -> Aabb {
        Aabb::from_points(self.positions.iter().copied())
    }

    /// Whether the base colour varies over the surface (a texture with coordinates to look it
    /// up, or vertex colours): the shading pass then computes it per pixel ([`Mesh::albedo`]).
    pub fn has_varying_color(&self) -> bool {
        (self.material.base_color_texture.is_some() && !self.uvs.is_empty()) || !self.colors.is_empty()
    }

    /// The base colour at barycentric weights `w` (of the corners of triangle `tri`, in its
    /// `indices` order): `base_color` × interpolated vertex colour × texture at the
    /// interpolated texture coordinate, as far as the mesh has them.
    pub fn albedo(&self, tri: usize, w: [f32; 3]) -> Vec3 {
        self.albedo_footprint(tri, w, None)
    }

    /// [`Mesh::albedo`] with the texture filtered over the pixel's footprint: `next` holds the
    /// barycentric weights (on the triangle's plane, not clamped) of the points the pixel to the
    /// right and the pixel below see, whose texture coordinates bound the footprint
    /// ([`texture::Texture::sample_footprint`]). `None`: the texture at full resolution.
    pub fn albedo_footprint(&self, tri: usize, w: [f32; 3], next: Option<[[f32; 3]; 2]>) -> Vec3 {
        let idx = self.indices[tri].map(|i| i as usize);
        let mut c = self.material.base_color;
        if !self.colors.is_empty() {
            c *= self.colors[idx[0]] * w[0] + self.colors[idx[1]] * w[1] + self.colors[idx[2]] * w[2];
        }
        if let Some(t) = &self.material.base_color_texture
            && !self.uvs.is_empty()
        {
            let uv = |w: [f32; 3]| self.uvs[idx[0]] * w[0] + self.uvs[idx[1]] * w[1] + self.uvs[idx[2]] * w[2];
            let at = uv(w);
            c *= match next {
                Some([wx, wy]) => t.sample_footprint(at, uv(wx) - at, uv(wy) - at),
                None => t.sample(at),
            };
        }
        c
    }

    /// Whether [`Mesh::albedo_footprint`] uses its `next` weights (a texture with mip levels).
    pub fn has_mipmapped_texture(&self) -> bool {
        !self.uvs.is_empty() && self.material.base_color_texture.as_ref().is_some_and(|t| !t.mips.is_empty())
    }
}

/// Axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb { min: Vec3::INFINITY, max: Vec3::NEG_INFINITY };
    pub fn from_points(points: impl IntoIterator<Item = Vec3>) -> Aabb {
        points.into_iter().fold(Aabb::EMPTY, |b, p| Aabb { min: b.min.min(p), max: b.max.max(p) })
    }
    pub fn union(self, o: Aabb) -> Aabb {
        Aabb { min: self.min.min(o.min), max: self.max.max(o.max) }
    }
    pub fn is_empty(&self) -> bool {
        !(self.min.cmple(self.max).all())
    }
    /// Min and max of an affine function `n·x + d` over the box.
    #[inline]
    pub fn plane_range(&self, n: Vec3, d: f32) -> (f32, f32) {
        let c = (self.min + self.max) * 0.5;
        let h = (self.max - self.min) * 0.5;
        let mid = n.dot(c) + d;
        let r = n.abs().dot(h);
        (mid - r, mid + r)
    }
    pub fn diagonal(&self) -> f32 {
        if self.is_empty() { 0.0 } else { (self.max - self.min).length() }
    }
}

/// Pinhole camera. Pixel (0,0) is the top-left pixel; primary rays go through pixel centres.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    /// Vertical field of view in degrees; aspect = width / height.
    pub fov_y: f32,
    pub width: u32,
    pub height: u32,
    /// Near clipping distance for the depth pass (the shadow passes need none).
    pub near: f32,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            eye: Vec3::new(0.0, 3.0, 4.5),
            target: Vec3::new(0.0, 0.4, 0.0),
            up: Vec3::Y,
            fov_y: 40.0,
            width: 512,
            height: 512,
            near: 0.01,
        }
    }
}

/// The shape of an area light.
#[derive(Clone, Debug, PartialEq)]
pub enum LightShape {
    /// Rectangle centred on the light centre with full edge vectors `u` and `v`
    /// (perpendicular); it emits on the side of `u × v`.
    Rect { u: Vec3, v: Vec3 },
    /// Sphere of `radius` around the centre, emitting everywhere.
    Sphere { radius: f32 },
}

/// An RGB light texture: `width × height` linear radiance texels; texel `(i, j)` is
/// `texels[j·width + i]`, column `i` along `+u` from the `-u/2` edge, row `j` along `+v` from the
/// `-v/2` edge (the shadow code, the references and the drawn emitter all use this). Each texel
/// acts as a small rectangular light.
#[derive(Clone, Debug, PartialEq)]
pub struct LightTexture {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Vec3>,
}

/// A sequence of light textures played at `fps` frames per second.
#[derive(Clone, Debug, PartialEq)]
pub struct VideoTexture {
    pub frames: Vec<Arc<LightTexture>>,
    pub fps: f32,
}

/// An area light source.
#[derive(Clone, Debug, PartialEq)]
pub struct Light {
    pub center: Vec3,
    pub shape: LightShape,
    /// Linear RGB colour, multiplied by `intensity`.
    pub color: Vec3,
    pub intensity: f32,
    /// Optional texture (rect lights only).
    pub texture: Option<Arc<LightTexture>>,
    /// Optional video texture (rect lights only); overrides `texture` when rendering frames.
    pub video: Option<VideoTexture>,
    /// Drawn in the image as emissive geometry ([`crate::emitters`]; a rect from its emitting
    /// side only). Never casts a shadow either way.
    pub visible: bool,
}

impl Light {
    pub fn rect(center: Vec3, u: Vec3, v: Vec3) -> Light {
        Light { center, shape: LightShape::Rect { u, v }, color: Vec3::ONE, intensity: 1.0, texture: None, video: None, visible: true }
    }
    pub fn sphere(center: Vec3, radius: f32) -> Light {
        Light { center, shape: LightShape::Sphere { radius }, color: Vec3::ONE, intensity: 1.0, texture: None, video: None, visible: true }
    }
    /// Radiance scale: colour × intensity.
    pub fn emission(&self) -> Vec3 {
        self.color * self.intensity
    }
    /// `rect` or `sphere`, as plans and messages name the light.
    pub fn shape_name(&self) -> &'static str {
        match self.shape {
            LightShape::Rect { .. } => "rect",
            LightShape::Sphere { .. } => "sphere",
        }
    }
    pub fn is_sphere(&self) -> bool {
        matches!(self.shape, LightShape::Sphere { .. })
    }
    /// The unit normal of a rect light's emitting side (`u × v`); `None` for a sphere, which
    /// emits everywhere.
    pub fn emitting_normal(&self) -> Option<Vec3> {
        match self.shape {
            LightShape::Rect { u, v } => Some(u.cross(v).normalize()),
            LightShape::Sphere { .. } => None,
        }
    }
    /// Has a still or a video texture (its V-buffer is then RGB: each texel is a light).
    pub fn is_textured(&self) -> bool {
        self.texture.is_some() || self.video.is_some()
    }
    /// The texture the light shows `time` seconds into an animation: the video frame playing
    /// then, else the still texture. The frame resolves it once ([`crate::scene::FrameParams`]
    /// scenes carry the resolved texture in `texture`), and every method reads `texture`.
    pub fn texture_at(&self, time: f64) -> Option<Arc<LightTexture>> {
        match &self.video {
            Some(v) if !v.frames.is_empty() => {
                let i = ((time * v.fps as f64).floor().max(0.0) as usize) % v.frames.len();
                Some(v.frames[i].clone())
            }
            _ => self.texture.clone(),
        }
    }
    /// The channels the light's texture does not emit (its mean is 0 there): nothing can
    /// occlude them, so every method reports V = 1 in them (none for an untextured light).
    pub fn dark_channels(&self) -> glam::BVec3 {
        self.texture.as_deref().map_or(glam::BVec3::FALSE, |t| t.mean().cmple(Vec3::ZERO))
    }
    /// What the light emits in total, per channel: the emission times the texture's mean.
    pub fn total_emission(&self) -> Vec3 {
        self.emission() * self.texture.as_deref().map_or(Vec3::ONE, LightTexture::mean)
    }
}

impl LightTexture {
    /// Mean texel radiance (what the light emits in total, per channel).
    pub fn mean(&self) -> Vec3 {
        self.texels.iter().copied().sum::<Vec3>() / self.texels.len().max(1) as f32
    }
}

/// What changes between frames of a prepared scene: the camera, the lights, the time (a video
/// light's frame). Geometry does not.
#[derive(Clone, Debug)]
pub struct FrameParams {
    pub camera: Camera,
    pub lights: Vec<Light>,
    /// Seconds into the animation.
    pub time: f64,
}

/// A complete scene: what every renderer (raster, ssv, reference) takes.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Shared: a frame with another camera or lights clones the scene without copying geometry.
    pub meshes: Arc<Vec<Mesh>>,
    pub camera: Camera,
    pub lights: Vec<Light>,
    /// Ambient term, multiplied by each surface's base colour.
    pub ambient: Vec3,
    /// Background colour (linear RGB) where no geometry is hit.
    pub background: Vec3,
}

impl Scene {
    /// Checks everything the renderers rely on; called by every loader and by `render`.
    pub fn validate(&self) -> Result<()> {
        let c = &self.camera;
        if c.width == 0 || c.height == 0 {
            return Err(Error::invalid(format!("image size {}x{} is empty: width and height must be at least 1", c.width, c.height)));
        }
        if c.width > MAX_IMAGE_SIDE || c.height > MAX_IMAGE_SIDE {
            return Err(Error::invalid(format!(
                "image size {}x{} is too large: at most {MAX_IMAGE_SIDE} pixels per side",
                c.width, c.height
            )));
        }
        if !(c.eye.is_finite() && c.target.is_finite() && c.up.is_finite()) {
            return Err(Error::invalid("camera eye, target and up must be finite"));
        }
        if c.eye.abs().max_element() > MAX_COORDINATE || c.target.abs().max_element() > MAX_COORDINATE {
            return Err(Error::invalid(format!("camera eye and target must be at most {MAX_COORDINATE:e} in magnitude")));
        }
        if (c.target - c.eye).length_squared() <= 0.0 {
            return Err(Error::invalid("camera target equals eye: no view direction"));
        }
        if (c.target - c.eye).cross(c.up).length_squared() <= 1e-12 * (c.target - c.eye).length_squared() * c.up.length_squared() {
            return Err(Error::invalid("camera up is parallel to the view direction (or zero)"));
        }
        if !(c.fov_y > 0.0 && c.fov_y < 179.0) {
            return Err(Error::invalid(format!("camera fov_y = {} degrees: must be in (0, 179)", c.fov_y)));
        }
        if !(c.near > 0.0 && c.near.is_finite()) {
            return Err(Error::invalid(format!("camera near = {}: must be positive", c.near)));
        }
        if !self.ambient.is_finite() || !self.background.is_finite() {
            return Err(Error::invalid("ambient and background must be finite"));
        }
        for (i, l) in self.lights.iter().enumerate() {
            if !l.center.is_finite()
                || l.center.abs().max_element() > MAX_COORDINATE
                || !l.color.is_finite()
                || !l.intensity.is_finite()
                || l.intensity < 0.0
            {
                return Err(Error::invalid(format!("light {i}: centre, colour and intensity must be finite (intensity >= 0)")));
            }
            match &l.shape {
                LightShape::Rect { u, v } => {
                    if !(u.is_finite() && v.is_finite()) || u.length() <= 0.0 || v.length() <= 0.0 {
                        return Err(Error::invalid(format!("light {i}: rect edge vectors u and v must be finite and non-zero")));
                    }
                    if u.length().min(v.length()) < MIN_LIGHT_SIZE || u.length().max(v.length()) > MAX_LIGHT_SIZE {
                        return Err(Error::invalid(format!(
                            "light {i}: rect edge vectors u = {u} and v = {v} must be {MIN_LIGHT_SIZE:e} to {MAX_LIGHT_SIZE:e} long \
                             (smaller lights underflow f32 areas in the coverage computation)"
                        )));
                    }
                    if u.normalize().dot(v.normalize()).abs() > 1e-4 {
                        return Err(Error::invalid(format!("light {i}: rect edge vectors u = {u} and v = {v} must be perpendicular")));
                    }
                }
                LightShape::Sphere { radius } => {
                    if !(radius.is_finite() && *radius > 0.0) {
                        return Err(Error::invalid(format!("light {i}: sphere radius {radius} must be positive")));
                    }
                    if !(MIN_LIGHT_SIZE * 0.5..=MAX_LIGHT_SIZE * 0.5).contains(radius) {
                        return Err(Error::invalid(format!(
                            "light {i}: sphere radius {radius} must be {:e} to {:e}",
                            MIN_LIGHT_SIZE * 0.5,
                            MAX_LIGHT_SIZE * 0.5
                        )));
                    }
                }
            }
            if let Some(t) = &l.texture
                && (t.width == 0 || t.height == 0 || t.texels.len() != (t.width * t.height) as usize)
            {
                return Err(Error::invalid(format!("light {i}: texture has inconsistent size")));
            }
        }
        for m in self.meshes.iter() {
            debug_assert_eq!(m.positions.len(), m.normals.len());
            debug_assert_eq!(m.indices.len(), m.topology.len());
        }
        Ok(())
    }

    /// Bounds of all geometry (receivers and casters).
    pub fn bounds(&self) -> Aabb {
        self.meshes.iter().fold(Aabb::EMPTY, |b, m| b.union(m.bounds()))
    }

    pub fn triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.indices.len()).sum()
    }
}
