//! Shadow maps, PCF and PCSS — the visibility methods game engines ship — beside the soft
//! shadow volumes: takes a frame ([`FrameContext`]: the eye view's G-buffer) and one light,
//! produces the light's V-buffer (visible fraction per pixel, background 1).
//!
//! 1. **The map.** The light's view of the shadow casters, rendered from the light centre by
//!    the project's own depth rasterizer ([`crate::raster::rasterize`]: exact pixel-centre
//!    coverage, perspective-correct depth along the view axis). [`fit`] chooses the layout: one
//!    square perspective frustum fitted to the directions of every caster triangle in front of
//!    the light, when that frustum is at most 90° wide (its texels are then at least as fine as a
//!    cube face's); otherwise a cube map (six 90° faces, only those a caster can touch). The map
//!    holds, per texel, the depth along the face axis of the nearest caster (Williams 1978,
//!    "Casting curved shadows on curved surfaces").
//! 2. **The lookups** ([`filter`]), per receiver pixel, over the eye image's tiles (rayon, or in
//!    tile order on the sequential gold path; each pixel is computed alone, so the result is
//!    bit-identical for any thread count):
//!    * `sm`: one tap in the direction of the receiver point (a hard shadow from the light
//!      centre, like `hard`);
//!    * `pcf:K`: K taps over a √K × √K-texel square around it (percentage-closer filtering,
//!      Reeves, Salesin & Cook 1987);
//!    * `pcss:B:F`: percentage-closer soft shadows (Fernando, "Percentage-Closer Soft Shadows",
//!      SIGGRAPH 2005 sketch; NVIDIA's whitepaper and sample use 16 + 16 taps, our default):
//!      B taps of a blocker search over the region the light subtends at the nearest caster
//!      depth, the average blocker depth `d_b`, the penumbra estimate
//!      `w = w_light · (d_r − d_b) / d_b`, then F filter taps over that width.
//!
//! A tap is the texel its direction falls in. It reports a blocker when the map's depth is
//! nearer than the receiver's by more than the bias: the receiver's depth is that of the plane
//! of its triangle along the tap texel's centre ray (receiver-plane depth bias, Isidoro,
//! "Shadow Mapping: GPU-based Tips and Techniques", GDC 2006; the exact form of slope-scaled
//! bias: on a planar receiver the map holds exactly that depth, so no acne), less
//! `bias` × one texel's angular size × depth (the part curved receivers need; `--shadow-bias`).
//! The soft taps are light points: a tap of light point `q` looks along the line from the
//! receiver `p` to `q` at the blocker depth, so that for a planar occluder parallel to a rect
//! light and the receiver the PCSS estimate and its filter are exact (up to tap count and map
//! resolution; `tests/shadowmap.rs`). Taps follow a rank-1 lattice, stratified along both axes,
//! shifted per pixel (Cranley–Patterson rotation, seeded from the pixel like the ray tracer's
//! samples): error shows as noise, not as banding.

pub mod filter;

use crate::error::{Error, Result};
use crate::raster::View;
use crate::raster::tiles::{TILE, TILE_PIXELS, TileGrid, TiledBuffer};
use crate::scene::{Camera, Light, Mesh, Scene};
use crate::visibility::{FrameContext, Plan, Stats, Visibility};
use glam::{DVec3, Vec3};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Default shadow-map side in texels (`--shadow-map`).
pub const DEFAULT_SIZE: u32 = 2048;
/// Smallest and largest map side accepted. 8192² is 256 MB of depth per face during
/// rasterization (12 bytes per texel): larger maps are refused.
pub const MIN_SIZE: u32 = 16;
pub const MAX_SIZE: u32 = 8192;
/// Default constant depth bias, in texels (`--shadow-bias`): see the module doc.
pub const DEFAULT_BIAS: f32 = 1.0;
/// Largest bias accepted (texels).
pub const MAX_BIAS: f32 = 1000.0;
/// Most taps of a lookup (`pcf:K`, `pcss:B:F`).
pub const MAX_TAPS: u32 = 4096;
/// PCSS default taps: NVIDIA's PCSS sample (16 blocker-search taps, 16 PCF taps).
pub const PCSS_DEFAULT_BLOCKER: u32 = 16;
pub const PCSS_DEFAULT_FILTER: u32 = 16;

/// The options an engine exposes for its shadow map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapParams {
    /// Map side in texels (per face of a cube map).
    pub size: u32,
    /// Constant depth bias in texels (the receiver-plane part needs none).
    pub bias: f32,
}

impl Default for MapParams {
    fn default() -> Self {
        MapParams { size: DEFAULT_SIZE, bias: DEFAULT_BIAS }
    }
}

impl MapParams {
    /// An error naming the option for a size or bias out of range.
    pub fn check(&self) -> std::result::Result<(), String> {
        check_size(self.size)?;
        check_bias(self.bias)
    }
}

fn check_size(n: u32) -> std::result::Result<(), String> {
    if !(MIN_SIZE..=MAX_SIZE).contains(&n) {
        return Err(format!(
            "--shadow-map {n}: the shadow map side must be {MIN_SIZE} to {MAX_SIZE} texels ({n}² would need {:.1} GB while rendered)",
            n as f64 * n as f64 * 12.0 / 1e9
        ));
    }
    Ok(())
}

fn check_bias(b: f32) -> std::result::Result<(), String> {
    if !(b.is_finite() && (0.0..=MAX_BIAS).contains(&b)) {
        return Err(format!("--shadow-bias {b}: the depth bias must be a number of texels from 0 to {MAX_BIAS}"));
    }
    Ok(())
}

/// Parses `--shadow-map N`.
pub fn parse_size(s: &str) -> std::result::Result<u32, String> {
    let n: u32 =
        s.trim().parse().map_err(|_| format!("--shadow-map '{s}': expected a whole number of texels ({MIN_SIZE} to {MAX_SIZE})"))?;
    check_size(n)?;
    Ok(n)
}

/// Parses `--shadow-bias B`.
pub fn parse_bias(s: &str) -> std::result::Result<f32, String> {
    let b: f32 = s.trim().parse().map_err(|_| format!("--shadow-bias '{s}': expected a number of texels (0 to {MAX_BIAS})"))?;
    check_bias(b)?;
    Ok(b)
}

/// The `@SIZE[bBIAS]` suffix of a shadow-map method string (`pcss@1024`, `sm@4096b0.5`).
pub fn parse_suffix(method: &str, suffix: &str) -> std::result::Result<MapParams, String> {
    let (size, bias) = match suffix.split_once('b') {
        Some((n, b)) => (n, Some(b)),
        None => (suffix, None),
    };
    let bad = || format!("'{method}': expected METHOD@SIZE or METHOD@SIZEbBIAS (map side and bias in texels), e.g. pcss@1024b0.5");
    let size: u32 = size.parse().map_err(|_| bad())?;
    let bias = match bias {
        Some(b) => b.parse::<f32>().map_err(|_| bad())?,
        None => DEFAULT_BIAS,
    };
    let p = MapParams { size, bias };
    p.check().map_err(|e| format!("'{method}': {e}"))?;
    Ok(p)
}

/// A shadow-map method's label: `base`, then `@SIZE` and `bBIAS` where they are not the
/// defaults (what [`parse_suffix`] reads).
pub fn label(base: &str, map: MapParams) -> String {
    let mut s = base.to_string();
    if map != MapParams::default() {
        s += &format!("@{}", map.size);
        if map.bias != DEFAULT_BIAS {
            s += &format!("b{}", map.bias);
        }
    }
    s
}

/// How the map is read per pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lookup {
    /// One tap (`sm`).
    Hard,
    /// `taps` taps over a √taps-texel square (`pcf:K`).
    Pcf { taps: u32 },
    /// Blocker search with `blocker` taps, then `filter` PCF taps (`pcss:B:F`).
    Pcss { blocker: u32, filter: u32 },
}

impl Lookup {
    /// Taps per receiver pixel at most.
    pub fn taps(&self) -> u32 {
        match *self {
            Lookup::Hard => 1,
            Lookup::Pcf { taps } => taps,
            Lookup::Pcss { blocker, filter } => blocker + filter,
        }
    }
    fn describe(&self) -> String {
        match *self {
            Lookup::Hard => "sm: 1 tap toward the receiver point (hard, from the light centre)".into(),
            Lookup::Pcf { taps } => format!("pcf:{taps}: {taps} taps over a {:.1}-texel square", (taps as f32).sqrt()),
            Lookup::Pcss { blocker, filter } => format!(
                "pcss:{blocker}:{filter}: {blocker} blocker-search taps, penumbra w = w_light (d_r - d_b) / d_b, {filter} filter taps"
            ),
        }
    }
}

/// A tap count of a method string (`pcf:K`, `pcss:B:F`): an error naming the method and part.
pub fn parse_taps(method: &str, what: &str, s: Option<&str>, default: u32) -> std::result::Result<u32, String> {
    match s {
        None => Ok(default),
        Some(t) => match t.parse::<u32>() {
            Ok(n) if (1..=MAX_TAPS).contains(&n) => Ok(n),
            _ => Err(format!("'{method}': {what} must be an integer in 1..={MAX_TAPS}, not '{t}'")),
        },
    }
}

/// The faces of a cube map, in this order: the axis each looks along.
pub const CUBE_AXES: [Vec3; 6] = [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z];

/// The map layout for one light, from its casters alone (it does not depend on the camera).
#[derive(Clone, Debug, PartialEq)]
pub enum Layout {
    /// No caster in front of the light: nothing can shadow (V = 1).
    Empty,
    /// One square frustum looking along `axis`, half-width `tan_half` (tan of the half angle).
    Single { axis: Vec3, tan_half: f32, near: f32 },
    /// A cube map; `faces[i]` is built when a caster may touch face [`CUBE_AXES`]`[i]`.
    Cube { faces: [bool; 6], near: f32 },
}

impl Layout {
    pub fn face_count(&self) -> usize {
        match self {
            Layout::Empty => 0,
            Layout::Single { .. } => 1,
            Layout::Cube { faces, .. } => faces.iter().filter(|&&f| f).count(),
        }
    }
}

/// Chooses the map layout of `light` for `size`-texel faces (see the module doc). A rect light
/// sees only what is in front of its plane: triangles wholly behind it are left out, and one
/// that crosses the plane needs directions up to the plane's horizon, so a cube map.
pub fn fit(scene: &Scene, light: &Light, size: u32) -> Layout {
    let l = light.center.as_dvec3();
    let normal = light.emitting_normal().map(|n| n.as_dvec3());
    let depth = |p: DVec3| normal.map_or((p - l).length(), |n| (p - l).dot(n));
    let casters: Vec<&Mesh> = scene.meshes.iter().filter(|m| m.material.casts_shadow).collect();
    // Per caster vertex: whether it is a corner of a triangle with a corner in front of the
    // light (the triangles the map must hold); a triangle with corners on both sides crosses
    // the light's plane.
    let (mut straddle, mut used) = (false, Vec::with_capacity(casters.len()));
    for m in &casters {
        let front: Vec<bool> = m.positions.iter().map(|p| depth(p.as_dvec3()) > 0.0).collect();
        let mut u = vec![false; m.positions.len()];
        for tri in &m.indices {
            let f = tri.map(|i| front[i as usize]);
            if f.iter().any(|&x| x) {
                straddle |= !f.iter().all(|&x| x);
                tri.iter().for_each(|&i| u[i as usize] = true);
            }
        }
        used.push(u);
    }
    let points = || casters.iter().zip(&used).flat_map(|(m, u)| m.positions.iter().zip(u).filter(|p| *p.1).map(|(p, _)| p.as_dvec3() - l));
    if points().next().is_none() {
        return Layout::Empty;
    }
    let (mut sum, mut far) = (DVec3::ZERO, 0.0f64);
    for w in points() {
        let len = w.length();
        far = far.max(len);
        if len > 0.0 {
            sum += w / len;
        }
    }
    let cube_near = (far * 1e-5).max(1e-30) as f32;
    let axis = sum.normalize_or_zero();
    if !straddle && axis != DVec3::ZERO {
        let (r, u) = axis.any_orthonormal_pair();
        let (mut tan, mut near, mut ok) = (0.0f64, f64::INFINITY, true);
        for w in points() {
            let z = w.dot(axis);
            if !(z > 0.0) {
                ok = false;
                break;
            }
            near = near.min(z);
            tan = tan.max(w.dot(r).abs().max(w.dot(u).abs()) / z);
        }
        // A margin of 4 texels and 1e-6 so that no caster silhouette touches the map's edge.
        let tan = tan * (1.0 + 4.0 / size as f64) + 1e-6;
        if ok && tan <= 1.0 {
            return Layout::Single { axis: axis.as_vec3(), tan_half: tan as f32, near: (near * 0.5) as f32 };
        }
    }
    // Cube faces a caster may touch: face i's pyramid is {w : w·F ≥ |w·R|, w·F ≥ |w·U|}; a
    // triangle whose corners all fail one of its four planes misses it.
    let mut faces = [false; 6];
    for m in &casters {
        for t in 0..m.indices.len() {
            let v = m.triangle(t).map(|p| p.as_dvec3());
            if !v.iter().any(|&p| depth(p) > 0.0) {
                continue;
            }
            for (i, f) in faces.iter_mut().enumerate() {
                if *f {
                    continue;
                }
                let (fa, (ra, ua)) = (CUBE_AXES[i].as_dvec3(), cube_side_axes(i));
                let outside = |a: DVec3| v.iter().all(|&p| (p - l).dot(a) < 0.0);
                *f = !(outside(fa - ra) || outside(fa + ra) || outside(fa - ua) || outside(fa + ua));
            }
        }
    }
    Layout::Cube { faces, near: cube_near }
}

/// Two axes perpendicular to cube face `i`'s axis.
fn cube_side_axes(i: usize) -> (DVec3, DVec3) {
    match i / 2 {
        0 => (DVec3::Y, DVec3::Z),
        1 => (DVec3::Z, DVec3::X),
        _ => (DVec3::X, DVec3::Y),
    }
}

/// One face of a map: its basis, texel mapping and depths.
#[derive(Clone, Debug)]
pub struct Face {
    /// World directions of the face's right, up and forward (view) axes, unit and orthogonal.
    pub r: Vec3,
    pub u: Vec3,
    pub f: Vec3,
    /// Texel `(x, y)`'s centre ray is `r·(ax + bx·x) + u·(ay + by·y) + f` (tan units).
    pub ax: f32,
    pub bx: f32,
    pub ay: f32,
    pub by: f32,
    inv_bx: f32,
    inv_by: f32,
    /// Side in texels.
    pub n: u32,
    /// Depth along `f` of the nearest caster, +∞ where there is none.
    depth: TiledBuffer<f32>,
}

impl Face {
    /// The texel a direction `w` (from the light centre, any length) falls in, on the grid of
    /// every `stride.s`-th texel (a map `stride.s` times coarser, see [`Stride`]): its tiled
    /// index and centre `(a, b)` in tan units, or `None` outside the face (`clamp`: the nearest
    /// edge texel instead, for cube faces, whose edges meet).
    #[inline]
    fn texel(&self, w: Vec3, clamp: bool, stride: Stride) -> Option<(usize, f32, f32)> {
        let z = w.dot(self.f);
        if !(z > 0.0) {
            return None;
        }
        let iz = 1.0 / z;
        let (a, b) = (w.dot(self.r) * iz, w.dot(self.u) * iz);
        let xf = (a - self.ax) * self.inv_bx + 0.5;
        let yf = (b - self.ay) * self.inv_by + 0.5;
        let n = self.n as f32;
        if !clamp && !(xf >= 0.0 && xf < n && yf >= 0.0 && yf < n) {
            return None;
        }
        // Truncation is `floor` on [0, n) (and needs no libm call on x86-64 without SSE4.1).
        let snap = |v: f32| (((v.clamp(0.0, n - 0.5) as u32) & stride.mask) + stride.half).min(self.n - 1);
        let (xi, yi) = (snap(xf), snap(yf));
        let (x, y) = (xi as usize, yi as usize);
        let idx = ((y / TILE) * self.depth.grid.tiles_x as usize + x / TILE) * TILE_PIXELS + (y % TILE) * TILE + x % TILE;
        Some((idx, self.ax + self.bx * xi as f32, self.ay + self.by * yi as f32))
    }
    /// Depth of texel `idx` (a tiled index from [`Face::texel`]).
    #[inline]
    fn depth(&self, idx: usize) -> f32 {
        self.depth.data[idx]
    }
    /// One texel's size in tan units.
    #[inline]
    pub fn texel_tan(&self) -> f32 {
        self.bx
    }
}

/// A lookup grid of every `s`-th texel (`s` a power of two): the texel read for a direction is
/// the one at the centre of its `s × s` block, with its own centre ray, so a lookup on it is
/// exactly a lookup in a map `s` times coarser (rendered at those texels' centres). Wide PCSS
/// kernels read coarser grids ([`Stride::for_kernel`]): their taps are far apart anyway, and
/// the few texels read then stay in cache.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stride {
    pub s: f32,
    mask: u32,
    half: u32,
}

impl Stride {
    /// Every texel.
    pub const ONE: Stride = Stride { s: 1.0, mask: u32::MAX, half: 0 };
    /// Every `2^k`-th texel.
    pub fn pow2(k: u32) -> Stride {
        let s = 1u32 << k.min(30);
        Stride { s: s as f32, mask: !(s - 1), half: s / 2 }
    }
    /// The coarsest grid whose texel is at most a quarter of the spacing of `taps` taps spread
    /// over a kernel `width` wide (both in the same units as `texel`, the map's own texel), at
    /// most an eighth of the map side `n`: the texel quantization then moves an edge by at most
    /// 1/8 of the tap spacing, `1/(8√taps)` of the kernel.
    pub fn for_kernel(width: f32, taps: u32, texel: f32, n: u32) -> Stride {
        let ratio = width / (4.0 * (taps as f32).sqrt() * texel);
        if !(ratio >= 2.0) {
            return Stride::ONE;
        }
        let k = (ratio.log2().floor() as u32).min((n / 8).max(1).ilog2());
        Stride::pow2(k)
    }
}

/// A light's shadow map.
#[derive(Clone, Debug)]
pub struct ShadowMap {
    pub light: Vec3,
    pub layout: Layout,
    /// One face for [`Layout::Single`], six slots (built or not) for a cube map.
    pub faces: Vec<Option<Face>>,
    /// The nearest caster depth in the map along the light's axis (rect: its normal; sphere:
    /// distance from the centre): where the PCSS blocker search looks. +∞ for an empty map.
    pub z_min: f32,
}

impl ShadowMap {
    /// Renders the map of light `li` of `scene` (its casters are `casters`, a mesh list with
    /// only the shadow casters) with `size`-texel faces, into buffers taken from `pool` (given
    /// back by [`ShadowMap::into_buffers`]).
    pub fn build(
        scene: &Scene,
        casters: &Arc<Vec<Mesh>>,
        li: usize,
        size: u32,
        sequential: bool,
        pool: &mut Vec<TiledBuffer<f32>>,
    ) -> ShadowMap {
        let light = &scene.lights[li];
        let layout = fit(scene, light, size);
        let views: Vec<Option<(Vec3, f32, f32)>> = match &layout {
            Layout::Empty => Vec::new(),
            Layout::Single { axis, tan_half, near } => vec![Some((*axis, *tan_half, *near))],
            Layout::Cube { faces, near } => (0..6).map(|i| faces[i].then_some((CUBE_AXES[i], 1.0, *near))).collect(),
        };
        let caster_scene = Scene {
            meshes: casters.clone(),
            camera: scene.camera.clone(),
            lights: Vec::new(),
            ambient: Vec3::ZERO,
            background: Vec3::ZERO,
        };
        let faces = views
            .into_iter()
            .map(|v| {
                let (axis, tan_half, near) = v?;
                let buf = pool.pop().unwrap_or_else(|| TiledBuffer { grid: TileGrid::new(0, 0), data: Vec::new() });
                Some(render_face(&caster_scene, light.center, axis, tan_half, near, size, sequential, buf))
            })
            .collect();
        let z_min = if layout == Layout::Empty { f32::INFINITY } else { nearest_caster_depth(scene, light) };
        ShadowMap { light: light.center, layout, faces, z_min }
    }

    /// The faces' depth buffers, for the next map to reuse.
    pub fn into_buffers(self) -> impl Iterator<Item = TiledBuffer<f32>> {
        self.faces.into_iter().flatten().map(|f| f.depth)
    }

    /// Whether this is a cube map.
    pub fn is_cube(&self) -> bool {
        matches!(self.layout, Layout::Cube { .. })
    }

    /// The face a direction falls in (by its dominant axis for a cube map), with its slot.
    #[inline]
    pub fn face_of(&self, w: Vec3) -> Option<(usize, &Face)> {
        if !self.is_cube() {
            return self.faces.first()?.as_ref().map(|f| (0, f));
        }
        let a = w.abs();
        let i = if a.x >= a.y && a.x >= a.z {
            if w.x >= 0.0 { 0 } else { 1 }
        } else if a.y >= a.z {
            if w.y >= 0.0 { 2 } else { 3 }
        } else if w.z >= 0.0 {
            4
        } else {
            5
        };
        self.faces[i].as_ref().map(|f| (i, f))
    }

    /// Whether every direction `pl + e` with `|e| ≤ delta` misses a single-frustum map (so a
    /// kernel of taps there can find no blocker): with `D = pl·f`, a tap's `w·f ≥ D − δ` and
    /// `|w·r − pl·r| ≤ δ`, so `|a| ≥ (|pl·r| − δ)/(D + δ)`, outside the face beyond its half-width
    /// (with a 0.1% margin for rounding). Always false for a cube map.
    #[inline]
    pub fn misses(&self, pl: Vec3, delta: f32) -> bool {
        let (Layout::Single { tan_half, .. }, Some(Some(f))) = (&self.layout, self.faces.first()) else { return false };
        let d = pl.dot(f.f);
        if !(d > delta) {
            return false;
        }
        let off = (pl.dot(f.r).abs() - delta).max(pl.dot(f.u).abs() - delta);
        off > tan_half * 1.001 * (d + delta)
    }

    /// The texel a direction falls in: (face slot, tiled index, centre a, centre b).
    #[inline]
    pub fn texel(&self, w: Vec3) -> Option<(usize, usize, f32, f32)> {
        let (i, f) = self.face_of(w)?;
        let (idx, a, b) = f.texel(w, self.is_cube(), Stride::ONE)?;
        Some((i, idx, a, b))
    }
}

/// Renders one face: the casters seen from `eye` along `axis` in a square frustum of half-width
/// `tan_half`, by the depth rasterizer, into `depth` (a buffer to reuse).
#[allow(clippy::too_many_arguments)]
fn render_face(
    casters: &Scene,
    eye: Vec3,
    axis: Vec3,
    tan_half: f32,
    near: f32,
    size: u32,
    sequential: bool,
    mut depth: TiledBuffer<f32>,
) -> Face {
    let hint = if axis.y.abs() < 0.9 { Vec3::Y } else { Vec3::X };
    let camera = Camera {
        eye,
        target: eye + axis,
        up: hint,
        fov_y: (2.0 * (tan_half as f64).atan()).to_degrees() as f32,
        width: size,
        height: size,
        near: near.max(f32::MIN_POSITIVE),
    };
    let view = View::new(&camera);
    crate::raster::rasterize_depth(casters, &view, sequential, &mut depth);
    let rays = view.rays;
    Face {
        r: view.right.as_vec3(),
        u: view.up.as_vec3(),
        f: view.forward.as_vec3(),
        ax: rays.ax as f32,
        bx: rays.bx as f32,
        ay: rays.ay as f32,
        by: rays.by as f32,
        inv_bx: (1.0 / rays.bx) as f32,
        inv_by: (1.0 / rays.by) as f32,
        n: size,
        depth,
    }
}

/// The nearest caster depth along the light's axis: for a rect light the smallest depth along
/// its normal of a caster corner in front of it (exact for triangles wholly in front; one that
/// crosses the plane comes arbitrarily close, and its corner in front is taken instead), for a
/// sphere light the distance from the centre to the nearest caster triangle.
pub fn nearest_caster_depth(scene: &Scene, light: &Light) -> f32 {
    let l = light.center.as_dvec3();
    let normal = light.emitting_normal().map(|n| n.as_dvec3());
    let mut z = f64::INFINITY;
    for m in scene.meshes.iter().filter(|m| m.material.casts_shadow) {
        for t in 0..m.indices.len() {
            let v = m.triangle(t).map(|p| p.as_dvec3() - l);
            z = z.min(match normal {
                Some(n) => v.iter().map(|p| p.dot(n)).filter(|&d| d > 0.0).fold(f64::INFINITY, f64::min),
                None => closest_point_on_triangle(v).length(),
            });
        }
    }
    z as f32
}

/// The point of triangle `t` nearest the origin (Ericson, "Real-Time Collision Detection",
/// 5.1.5, by Voronoi regions).
fn closest_point_on_triangle(t: [DVec3; 3]) -> DVec3 {
    let [a, b, c] = t;
    let (ab, ac, ap) = (b - a, c - a, -a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = -b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = -c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = va + vb + vc;
    if !(denom.abs() > 0.0) {
        return a; // degenerate: a corner
    }
    a + ab * (vb / denom) + ac * (vc / denom)
}

/// The `sm`, `pcf:K` and `pcss:B:F` methods.
pub struct ShadowMapped {
    pub lookup: Lookup,
    pub params: MapParams,
    /// The caster-only mesh list of the last scene seen (keyed by its mesh list).
    casters: Mutex<Option<(Arc<Vec<Mesh>>, Arc<Vec<Mesh>>)>>,
    /// Depth buffers of the last map, reused by the next (no page faults on a new allocation).
    pool: Mutex<Vec<TiledBuffer<f32>>>,
}

impl ShadowMapped {
    pub fn new(lookup: Lookup, params: MapParams) -> ShadowMapped {
        ShadowMapped { lookup, params, casters: Mutex::new(None), pool: Mutex::new(Vec::new()) }
    }

    /// The scene's shadow casters as a mesh list for the rasterizer (positions and indices;
    /// the scene's own list when every mesh casts). Kept for later frames of the same geometry.
    pub fn casters(&self, scene: &Scene) -> Arc<Vec<Mesh>> {
        if scene.meshes.iter().all(|m| m.material.casts_shadow) {
            return scene.meshes.clone();
        }
        let mut c = self.casters.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((key, list)) = c.as_ref()
            && Arc::ptr_eq(key, &scene.meshes)
        {
            return list.clone();
        }
        let list: Arc<Vec<Mesh>> = Arc::new(
            scene
                .meshes
                .iter()
                .filter(|m| m.material.casts_shadow)
                .map(|m| Mesh {
                    name: m.name.clone(),
                    positions: m.positions.clone(),
                    normals: Vec::new(),
                    indices: m.indices.clone(),
                    topology: Vec::new(),
                    material: m.material.clone(),
                    uvs: Vec::new(),
                    colors: Vec::new(),
                })
                .collect(),
        );
        *c = Some((scene.meshes.clone(), list.clone()));
        list
    }
}

impl Visibility for ShadowMapped {
    fn plan_light(&self, scene: &Scene, li: usize, plan: &mut Plan) {
        let n = self.params.size;
        let layout = fit(scene, &scene.lights[li], n);
        let face_px = TileGrid::new(n, n).tile_count() as u64 * TILE_PIXELS as u64;
        let what = match &layout {
            Layout::Empty => {
                plan.left_out.push(format!("light {li}: shadow map (no caster in front of the light)"));
                return;
            }
            Layout::Single { tan_half, .. } => {
                format!("{n}x{n} frustum fitted to the casters ({:.1} deg wide)", 2.0 * tan_half.atan().to_degrees())
            }
            Layout::Cube { .. } => format!("cube map, {} of 6 faces of {n}x{n} (the casters need more than 90 deg)", layout.face_count()),
        };
        plan.stages.push((format!("shadow map (light {li})"), format!("{what}, depth rasterizer, bias {} texel(s)", self.params.bias)));
        plan.stages.push((format!("map lookup (light {li})"), self.lookup.describe()));
        plan.buffers.push((
            format!("shadow map, light {li} ({} x {n}^2 f32 depth)", layout.face_count()),
            face_px * 4 * layout.face_count() as u64,
        ));
    }

    fn light(&self, ctx: &FrameContext, li: usize, stats: &mut Stats) -> Result<Vec<Vec3>> {
        self.params.check().map_err(Error::invalid)?;
        let taps_ok = match self.lookup {
            Lookup::Hard => true,
            Lookup::Pcf { taps } => (1..=MAX_TAPS).contains(&taps),
            Lookup::Pcss { blocker, filter } => (1..=MAX_TAPS).contains(&blocker) && (1..=MAX_TAPS).contains(&filter),
        };
        if !taps_ok {
            return Err(Error::invalid(format!("{:?}: tap counts must be 1..={MAX_TAPS}", self.lookup)));
        }
        let t = Instant::now();
        let casters = self.casters(ctx.scene);
        let mut pool = std::mem::take(&mut *self.pool.lock().unwrap_or_else(|e| e.into_inner()));
        let map = ShadowMap::build(ctx.scene, &casters, li, self.params.size, ctx.sequential, &mut pool);
        stats.time("shadow map", t.elapsed());
        let t = Instant::now();
        let v = filter::vbuffer(ctx, li, &map, self.lookup, self.params.bias);
        stats.time("map lookup", t.elapsed());
        pool.extend(map.into_buffers());
        *self.pool.lock().unwrap_or_else(|e| e.into_inner()) = pool;
        Ok(v)
    }
}
