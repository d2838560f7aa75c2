//! TOML scene files: takes a scene file (text + the folder its paths are relative to), produces
//! a validated [`Scene`], loading the OBJ/glTF meshes and PNG light textures it names.
//!
//! ```toml
//! ambient = [0.05, 0.05, 0.05]   # optional, default [0, 0, 0]
//! background = [0.0, 0.0, 0.0]   # optional, default [0, 0, 0]
//!
//! [camera]                       # required
//! eye = [0.0, 3.0, 4.5]          # required (unless frame = true)
//! target = [0.0, 0.4, 0.0]       # required (unless frame = true)
//! # frame = true                 # optional: aim at the shadow casters' bounds and move the
//! #                              # eye (along eye - target, else from the front and above)
//! #                              # until they fill the view (see [`super::open::frame_camera`])
//! up = [0.0, 1.0, 0.0]           # optional, default +Y
//! fov_y = 40.0                   # optional, vertical field of view in degrees, default 40
//! width = 512                    # optional, pixels, 1..=MAX_IMAGE_SIDE, default 512
//! height = 512                   # optional, pixels, 1..=MAX_IMAGE_SIDE, default 512
//! near = 0.01                    # optional, default 0.01
//!
//! [[light]]                      # at least one
//! kind = "rect"                  # "rect" or "sphere"
//! center = [1.2, 3.0, 0.8]
//! u = [1.0, 0.0, 0.0]            # rect: full edge vectors (perpendicular); emits on the side of u × v
//! v = [0.0, 0.0, 1.0]
//! # radius = 0.3                 # sphere: radius
//! color = [1.0, 1.0, 1.0]        # optional, default white
//! intensity = 1.0                # optional, default 1
//! # texture = "fire.png"         # rect only, optional: PNG (sRGB), relative to the scene file
//! # video = "fire/%03d.png"       # rect only, optional: numbered PNG frames (printf-style %d,
//! #                              # %0Nd) or a folder of PNGs (sorted by name); overrides texture
//! # fps = 24.0                   # video frame rate, default 24
//! visible = true                 # optional: drawn as emissive geometry (a rect from its
//! #                              # emitting side only); false hides it. Never casts shadows
//!
//! [[object]]                     # at least one
//! mesh = "models/bunny.obj"      # .obj, .gltf or .glb, relative to the scene file; or
//! #                              # "assets:DIR/FILE" in the assets folder (see [`assets_dir`])
//! # source = "https://..."       # where to get the mesh file: quoted when it is missing
//! # select = ["Tree", 3]         # mesh files: only these parts (glTF node names, with the
//! #                              # nodes under them, mesh names, node indices; OBJ object or
//! #                              # group names, indices in file order); default all
//! # drop = ["Landscape"]         # mesh files: leave these parts out (same forms)
//! # fit = 1.0                    # mesh files: scale what is selected so its largest extent
//! #                              # is this, centred on x = z = 0, standing on y = 0
//! # primitive = "sphere"         # instead of mesh, see below
//! scale = 10.0                   # uniform or [x, y, z]; default 1
//! rotate = [0.0, 0.0, 0.0]       # Euler degrees, X then Y then Z, applied after scale
//! translate = [0.0, 0.0, 0.0]    # applied last
//! color = [0.8, 0.8, 0.8]        # linear RGB; overrides the file's base colour (default 0.8)
//! specular = 0.0
//! shininess = 32.0
//! casts_shadow = true
//! two_sided = false              # default: glTF doubleSided, else false
//! ```
//!
//! Primitives (object space, centred at the origin, axis +Y, see [`super::primitives`]):
//!
//! | primitive  | keys (defaults)                                                              |
//! |------------|------------------------------------------------------------------------------|
//! | `plane`    | `size` = number or `[x, z]` (1): faces +Y                                    |
//! | `quad`     | same as `plane`                                                              |
//! | `triangle` | `size` = side length (1): equilateral, faces +Y                              |
//! | `box`      | `size` = number or `[x, y, z]` (1)                                           |
//! | `sphere`   | `radius` (0.5), `segments` (32), `rings` (16)                                |
//! | `cylinder` | `radius` (0.5), `height` (1), `segments` (32): y in [-height/2, height/2]    |
//! | `cone`     | `radius` (0.5), `height` (1), `segments` (32): base at -height/2, apex up    |
//! | `torus`    | `radius` (0.5, ring), `tube_radius` (0.2), `segments` (48), `rings` (24)     |
//!
//! A key that does not apply to the chosen primitive (or any primitive key on a `mesh`
//! object) is an error. Every error names the scene file; TOML errors carry line and column.

use super::gltf::load_gltf;
use super::obj::{LoadedMesh, Part, load_obj};
use super::primitives::{self, Geometry};
use super::{Camera, Light, LightShape, LightTexture, MAX_COORDINATE, MAX_IMAGE_SIDE, Material, Mesh, Scene};
use crate::error::{Error, Result};
use glam::{DMat4, DVec3, Mat4, Vec3};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Most segments or rings a primitive may have.
pub const MAX_SEGMENTS: u32 = 2048;

/// Three numbers `[x, y, z]`: exactly three (serde's `[f32; 3]` would take any extra
/// elements, of any type, and ignore them).
#[derive(Debug, Clone, Copy)]
/// Kept in f64 (as TOML has it) so that positions far from the origin survive until the scene is
/// rebased ([`super::origin`]).
struct F3([f64; 3]);

impl<'de> Deserialize<'de> for F3 {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<F3, D::Error> {
        let v: Vec<f64> = Vec::deserialize(d)?;
        match <[f64; 3]>::try_from(v.as_slice()) {
            Ok(a) => Ok(F3(a)),
            Err(_) => Err(serde::de::Error::invalid_length(v.len(), &"an array of exactly 3 numbers")),
        }
    }
}

/// Top level of a scene file.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct SceneDef {
    /// Ambient term `[r, g, b]`, multiplied by each surface's base colour (default 0).
    ambient: Option<F3>,
    /// Background colour `[r, g, b]` (linear) where no geometry is hit (default 0).
    background: Option<F3>,
    /// The `[camera]` table (required).
    camera: Option<CameraDef>,
    /// The `[[light]]` tables (at least one).
    #[serde(default)]
    light: Vec<LightDef>,
    /// The `[[object]]` tables (at least one).
    #[serde(default)]
    object: Vec<ObjectDef>,
}

/// `[camera]`: a pinhole camera.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct CameraDef {
    /// Eye position (required unless `frame`).
    eye: Option<F3>,
    /// Point looked at (required unless `frame`).
    target: Option<F3>,
    /// Aim at the bounds of the shadow casters (of every object when none casts) and move the
    /// eye along `eye - target` (default: from the front and above) until they fill the view.
    frame: Option<bool>,
    /// Up direction (default `[0, 1, 0]`).
    up: Option<F3>,
    /// Vertical field of view in degrees, in (0, 179) (default 40).
    fov_y: Option<f32>,
    /// Image width in pixels, 1..=16384 (default 512).
    width: Option<u32>,
    /// Image height in pixels, 1..=16384 (default 512).
    height: Option<u32>,
    /// Near clipping distance, > 0 (default 0.01).
    near: Option<f32>,
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq)]
#[serde(rename_all = "lowercase")]
enum LightKind {
    Rect,
    Sphere,
}

/// `[[light]]`: an area light.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct LightDef {
    /// `"rect"` or `"sphere"` (required).
    kind: LightKind,
    /// Centre of the light (required).
    center: F3,
    /// Rect: first full edge vector (required for rect).
    u: Option<F3>,
    /// Rect: second full edge vector, perpendicular to `u`; the light emits on the side of
    /// `u × v` (required for rect).
    v: Option<F3>,
    /// Sphere: radius > 0 (required for sphere).
    radius: Option<f32>,
    /// Linear RGB colour (default `[1, 1, 1]`).
    color: Option<F3>,
    /// Scale of the colour, >= 0 (default 1).
    intensity: Option<f32>,
    /// Rect only: PNG texture (sRGB, decoded to linear) relative to the scene file.
    texture: Option<String>,
    /// Rect only: video texture, a numbered pattern (`fire/%03d.png`, frames counted from 0
    /// or 1 until the first missing number) or a folder of PNGs (sorted by file name).
    video: Option<String>,
    /// Video frame rate in frames per second (default 24).
    fps: Option<f32>,
    /// Drawn in the image as emissive geometry (default true); never casts a shadow.
    visible: Option<bool>,
}

/// A number or a list of numbers (`size`).
#[derive(Deserialize, Debug, Clone)]
#[serde(untagged, expecting = "a number or an array of numbers")]
enum NumOrList {
    Num(f32),
    List(Vec<f32>),
}

/// `scale`: uniform or per axis.
#[derive(Deserialize, Debug, Clone, Copy)]
#[serde(untagged, expecting = "a number or an array of 3 numbers")]
enum ScaleDef {
    Uniform(f32),
    Xyz(F3),
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq)]
#[serde(rename_all = "lowercase")]
enum PrimitiveKind {
    Plane,
    Quad,
    Triangle,
    Box,
    Sphere,
    Cylinder,
    Cone,
    Torus,
}

impl PrimitiveKind {
    fn name(self) -> &'static str {
        match self {
            PrimitiveKind::Plane => "plane",
            PrimitiveKind::Quad => "quad",
            PrimitiveKind::Triangle => "triangle",
            PrimitiveKind::Box => "box",
            PrimitiveKind::Sphere => "sphere",
            PrimitiveKind::Cylinder => "cylinder",
            PrimitiveKind::Cone => "cone",
            PrimitiveKind::Torus => "torus",
        }
    }
    /// The shape keys this primitive reads.
    fn keys(self) -> &'static [&'static str] {
        match self {
            PrimitiveKind::Plane | PrimitiveKind::Quad | PrimitiveKind::Triangle | PrimitiveKind::Box => &["size"],
            PrimitiveKind::Sphere => &["radius", "segments", "rings"],
            PrimitiveKind::Cylinder | PrimitiveKind::Cone => &["radius", "height", "segments"],
            PrimitiveKind::Torus => &["radius", "tube_radius", "segments", "rings"],
        }
    }
}

/// `[[object]]`: a mesh file or a primitive, with a transform and a material.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct ObjectDef {
    /// Optional name (default: the file stem or the primitive's name).
    name: Option<String>,
    /// Mesh file (`.obj`, `.gltf`, `.glb`) relative to the scene file. Exactly one of `mesh`
    /// and `primitive` is required.
    mesh: Option<String>,
    /// Built-in shape: plane, quad, triangle, box, sphere, cylinder, cone, torus.
    primitive: Option<PrimitiveKind>,
    /// plane/quad: number or `[x, z]`; triangle: side length; box: number or `[x, y, z]`.
    size: Option<NumOrList>,
    /// sphere/cylinder/cone: radius; torus: ring radius (centre to tube centre).
    radius: Option<f32>,
    /// torus: radius of the tube.
    tube_radius: Option<f32>,
    /// cylinder/cone: height along Y.
    height: Option<f32>,
    /// sphere/cylinder/cone/torus: subdivisions around the Y axis.
    segments: Option<u32>,
    /// sphere: subdivisions pole to pole; torus: subdivisions around the tube.
    rings: Option<u32>,
    /// Uniform factor or `[x, y, z]` (default 1); applied first. Components must be non-zero.
    scale: Option<ScaleDef>,
    /// Euler angles in degrees `[x, y, z]`, applied X then Y then Z, after scale.
    rotate: Option<F3>,
    /// Translation `[x, y, z]`, applied last.
    translate: Option<F3>,
    /// Linear RGB base colour; overrides the file's colour factor (default 0.8 grey). A file's
    /// texture and vertex colours still multiply it (see `textures`).
    color: Option<F3>,
    /// Mesh files: use the file's base colour texture and vertex colours (default true).
    textures: Option<bool>,
    /// Blinn-Phong specular strength >= 0 (default 0).
    specular: Option<f32>,
    /// Blinn-Phong exponent > 0 (default 32).
    shininess: Option<f32>,
    /// Whether the object casts shadows (default true); it always receives.
    casts_shadow: Option<bool>,
    /// Both faces cast (sheets that may face away from the light). Default: glTF
    /// `doubleSided`, else false.
    two_sided: Option<bool>,
    /// `"keep"` (default): the file's winding; `"auto"`: repair it (consistent orientation per
    /// connected manifold part, closed parts outward), see [`super::weld::orient`].
    orient: Option<OrientDef>,
    /// Mesh files without normals: faces meeting at more than this angle (degrees, 0–180) keep
    /// their own normals, smaller angles are smoothed (default 40).
    crease_angle: Option<f32>,
    /// Mesh files: scale the loaded mesh (the parts selected) uniformly so its largest extent
    /// is this size, centred on x = z = 0 and standing on y = 0, before the object's own
    /// scale/rotate/translate.
    fit: Option<f32>,
    /// Mesh files: keep only these parts (see [`LoadedMesh::parts`]): a name matches a glTF node
    /// (and everything under it), a glTF mesh, or an OBJ object/group; a number is a glTF node
    /// index or an OBJ object's position in the file (from 0).
    select: Option<Vec<PartRef>>,
    /// Mesh files: leave out these parts (the same forms as `select`).
    drop: Option<Vec<PartRef>>,
    /// Where to get the mesh file (repository, path, licence): shown when it is missing.
    source: Option<String>,
}

/// A part of a mesh file named in `select` / `drop`: by name or by index.
#[derive(Deserialize, Debug, Clone, PartialEq)]
#[serde(untagged, expecting = "a part name (string) or a node index (integer >= 0)")]
pub enum PartRef {
    Name(String),
    Index(usize),
}

impl PartRef {
    /// Whether `part` is the one named: by name (any kind), or by index (glTF nodes, OBJ objects).
    pub fn matches(&self, part: &Part) -> bool {
        match self {
            PartRef::Name(n) => part.name.as_deref() == Some(n.as_str()),
            PartRef::Index(i) => part.kind != "mesh" && part.index == *i,
        }
    }

    /// Parses a command-line list item: digits are an index, anything else a name.
    pub fn parse(s: &str) -> PartRef {
        s.trim().parse().map(PartRef::Index).unwrap_or_else(|_| PartRef::Name(s.trim().to_string()))
    }
}

impl std::fmt::Display for PartRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PartRef::Name(n) => write!(f, "\"{n}\""),
            PartRef::Index(i) => write!(f, "{i}"),
        }
    }
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq)]
#[serde(rename_all = "lowercase")]
enum OrientDef {
    Keep,
    Auto,
}

/// Load and validate a scene file; relative paths in it are relative to its folder.
pub fn load_scene(path: &Path) -> Result<Scene> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse_scene(&text, &base, path)
}

/// The built-in default scene (`scenes/default.toml`, primitives only).
pub fn default_scene() -> Scene {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    parse_scene(include_str!("../../scenes/default.toml"), &base, Path::new("scenes/default.toml"))
        .expect("the built-in default scene is valid (tested in tests/loaders.rs)")
}

/// Parse a scene from TOML text. Paths in it are relative to `base_dir`; errors name
/// `path_for_errors`.
pub fn parse_scene(text: &str, base_dir: &Path, path_for_errors: &Path) -> Result<Scene> {
    let file = path_for_errors;
    let def: SceneDef =
        toml::from_str(text).map_err(|e| Error::parse(file, format!("invalid scene file: {}", e.to_string().trim_end())))?;
    let bad = |msg: String| Error::invalid_in(file, msg);

    let ambient = color(file, "ambient", def.ambient, Vec3::ZERO)?;
    let background = color(file, "background", def.background, Vec3::ZERO)?;

    let c = def.camera.ok_or_else(|| bad("missing [camera] table (with at least eye and target, or frame = true)".into()))?;
    let frame = c.frame.unwrap_or(false);
    let (eye, target) = match (c.eye, c.target) {
        (Some(e), Some(t)) => (position(file, "camera.eye", e)?, position(file, "camera.target", t)?),
        (e, t) if frame => {
            // Only the direction of eye - target is used: a default one where either is missing.
            let e = e.map(|e| position(file, "camera.eye", e)).transpose()?;
            let t = t.map(|t| position(file, "camera.target", t)).transpose()?.unwrap_or_default();
            (e.unwrap_or(t + super::open::FRAME_DIRECTION.as_dvec3()), t)
        }
        (None, _) => return Err(bad("[camera] needs `eye` (or frame = true to place it from the objects' bounds)".into())),
        (_, None) => return Err(bad("[camera] needs `target` (or frame = true to aim at the objects' bounds)".into())),
    };
    let mut camera = Camera {
        eye: eye.as_vec3(),
        target: target.as_vec3(),
        up: finite3(file, "camera.up", c.up.unwrap_or(F3([0.0, 1.0, 0.0])))?,
        fov_y: finite(file, "camera.fov_y", c.fov_y.unwrap_or(40.0))?,
        width: c.width.unwrap_or(512),
        height: c.height.unwrap_or(512),
        near: finite(file, "camera.near", c.near.unwrap_or(0.01))?,
    };
    for (key, v) in [("width", camera.width), ("height", camera.height)] {
        if v == 0 || v > MAX_IMAGE_SIDE {
            return Err(bad(format!("camera.{key} = {v}: the image {key} must be between 1 and {MAX_IMAGE_SIDE} pixels")));
        }
    }

    if def.light.is_empty() {
        return Err(bad("no [[light]]: a scene needs at least one light".into()));
    }
    let mut lights = def.light.iter().enumerate().map(|(i, l)| light(file, base_dir, i, l)).collect::<Result<Vec<_>>>()?;
    share_identical_textures(&mut lights);

    if def.object.is_empty() {
        return Err(bad("no [[object]]: a scene needs at least one object".into()));
    }
    let mut pending = Vec::new();
    for (i, o) in def.object.iter().enumerate() {
        object(file, base_dir, i, o, &mut pending)?;
    }

    // Floating origin: a scene far from the world origin (compared with its size) is
    // translated, in f64, to its bounds centre before anything is rounded to f32.
    let (lo, hi) = pending.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| {
        p.positions.iter().fold((lo, hi), |(lo, hi), &q| {
            let w = p.transform64.transform_point3(q.as_dvec3() + p.offset);
            if w.is_finite() { (lo.min(w), hi.max(w)) } else { (lo, hi) }
        })
    });
    let origin = super::origin::local_origin_f64(lo, hi);
    let meshes = pending.into_iter().map(|p| p.build(file, origin)).collect::<Result<Vec<_>>>()?;
    if origin != DVec3::ZERO {
        camera.eye = (eye - origin).as_vec3();
        camera.target = (target - origin).as_vec3();
        for (l, d) in lights.iter_mut().zip(&def.light) {
            l.center = (DVec3::from_array(d.center.0) - origin).as_vec3();
        }
    }
    if frame {
        let bounds = super::open::caster_bounds(&meshes);
        if bounds.is_empty() {
            return Err(bad("camera.frame = true: the objects have no triangles to frame".into()));
        }
        super::open::frame_camera(&mut camera, bounds);
    }
    precision_warning(file, &meshes, &camera, &lights);

    let scene = Scene { meshes: meshes.into(), camera, lights, ambient, background };
    scene.validate().map_err(|e| e.in_file(file))?;
    Ok(scene)
}

/// Warns (stderr) when the scene's f32 coordinates, already around the local origin, cannot
/// resolve its smallest edges: the span of all positions (geometry, eye, lights) against the
/// shortest non-zero edge. f32 has 24 bits: an edge shorter than 2⁻²² of the span is only two
/// ulps of the largest coordinate long, resolved to about half its length.
fn precision_warning(file: &Path, meshes: &[Mesh], camera: &Camera, lights: &[Light]) {
    let span = meshes
        .iter()
        .flat_map(|m| m.positions.iter())
        .chain([&camera.eye])
        .chain(lights.iter().map(|l| &l.center))
        .fold(0f32, |a, p| a.max(p.abs().max_element()));
    let mut shortest = f32::INFINITY;
    let mut name = "";
    for m in meshes {
        for t in &m.indices {
            for k in 0..3 {
                let e = (m.positions[t[k] as usize] - m.positions[t[(k + 1) % 3] as usize]).length();
                if e > 0.0 && e < shortest {
                    shortest = e;
                    name = &m.name;
                }
            }
        }
    }
    if shortest.is_finite() && shortest < span * 2f32.powi(-22) {
        eprintln!(
            "warning: {}: coordinates span {span:e} but mesh '{name}' has edges as short as {shortest:e}: f32 resolves \
             them to about {:.0}% of their length (move the camera and lights closer to the geometry, or scale the scene)",
            file.display(),
            100.0 * span * f32::EPSILON / shortest
        );
    }
}

fn finite(file: &Path, key: &str, v: f32) -> Result<f32> {
    if v.is_finite() { Ok(v) } else { Err(Error::invalid_in(file, format!("{key} = {v} is not a finite number (NaN or infinite)"))) }
}

fn finite3(file: &Path, key: &str, v: F3) -> Result<Vec3> {
    Ok(finite3d(file, key, v)?.as_vec3())
}

/// `v` in f64; finite, and within f32's range.
fn finite3d(file: &Path, key: &str, F3(v): F3) -> Result<DVec3> {
    if v.iter().all(|c| c.is_finite() && c.abs() <= f32::MAX as f64) {
        Ok(DVec3::from_array(v))
    } else {
        Err(Error::invalid_in(file, format!("{key} = {v:?} is not finite (NaN, infinite or beyond f32's range)")))
    }
}

/// A world position of the file (camera, light): at most [`MAX_COORDINATE`] in magnitude.
fn position(file: &Path, key: &str, v: F3) -> Result<DVec3> {
    let p = finite3d(file, key, v)?;
    if p.abs().max_element() > MAX_COORDINATE as f64 {
        return Err(Error::invalid_in(file, format!("{key} = {p}: coordinates must be at most {MAX_COORDINATE:e} in magnitude")));
    }
    Ok(p)
}

fn color(file: &Path, key: &str, v: Option<F3>, default: Vec3) -> Result<Vec3> {
    let Some(v) = v else { return Ok(default) };
    let c = finite3(file, key, v)?;
    if c.min_element() < 0.0 {
        return Err(Error::invalid_in(file, format!("{key} = {v:?}: colour components must be >= 0")));
    }
    Ok(c)
}

fn non_negative(file: &Path, key: &str, v: f32) -> Result<f32> {
    let v = finite(file, key, v)?;
    if v < 0.0 { Err(Error::invalid_in(file, format!("{key} = {v} must be >= 0"))) } else { Ok(v) }
}

fn positive(file: &Path, key: &str, v: f32) -> Result<f32> {
    let v = finite(file, key, v)?;
    if v > 0.0 { Ok(v) } else { Err(Error::invalid_in(file, format!("{key} = {v} must be > 0"))) }
}

/// Re-targets an error from a file the scene references so that it names both files.
fn referenced_by(e: Error, scene: &Path, by: &str) -> Error {
    let note = format!("(referenced by {by} of {})", scene.display());
    match e {
        Error::Io { path, source } => Error::io(path, std::io::Error::new(source.kind(), format!("{source} {note}"))),
        Error::Parse { path, message } => Error::parse(path, format!("{message} {note}")),
        Error::Invalid { path: Some(path), message } => Error::invalid_in(path, format!("{message} {note}")),
        Error::Invalid { path: None, message } => Error::invalid_in(scene, format!("{by}: {message}")),
    }
}

fn light(file: &Path, base_dir: &Path, i: usize, l: &LightDef) -> Result<Light> {
    let k = |key: &str| format!("light[{i}].{key}");
    let bad = |msg: String| Error::invalid_in(file, format!("light[{i}]: {msg}"));
    let center = position(file, &k("center"), l.center)?.as_vec3();
    let shape = match l.kind {
        LightKind::Rect => {
            if l.radius.is_some() {
                return Err(bad("`radius` is for sphere lights; a rect light takes `u` and `v`".into()));
            }
            let (Some(u), Some(v)) = (l.u, l.v) else {
                return Err(bad("a rect light needs both edge vectors `u` and `v`".into()));
            };
            let (u, v) = (finite3(file, &k("u"), u)?, finite3(file, &k("v"), v)?);
            if u.length_squared() == 0.0 || v.length_squared() == 0.0 {
                return Err(bad(format!("edge vectors u = {u} and v = {v} must be non-zero")));
            }
            LightShape::Rect { u, v }
        }
        LightKind::Sphere => {
            if l.u.is_some() || l.v.is_some() {
                return Err(bad("`u`/`v` are for rect lights; a sphere light takes `radius`".into()));
            }
            if l.texture.is_some() || l.video.is_some() {
                return Err(bad("`texture` and `video` are only supported on rect lights".into()));
            }
            let r = l.radius.ok_or_else(|| bad("a sphere light needs `radius`".into()))?;
            LightShape::Sphere { radius: positive(file, &k("radius"), r)? }
        }
    };
    let texture = match &l.texture {
        Some(t) => {
            Some(Arc::new(load_light_texture(&base_dir.join(t)).map_err(|e| referenced_by(e, file, &format!("light[{i}].texture")))?))
        }
        None => None,
    };
    let video = match &l.video {
        Some(pattern) => {
            let fps = l.fps.unwrap_or(24.0);
            if !(fps.is_finite() && fps > 0.0) {
                return Err(bad(format!("fps = {fps}: must be positive")));
            }
            let paths = video_frame_paths(&base_dir.join(pattern)).map_err(|e| referenced_by(e, file, &format!("light[{i}].video")))?;
            let frames = paths
                .iter()
                .map(|p| load_light_texture(p).map(Arc::new).map_err(|e| referenced_by(e, file, &format!("light[{i}].video"))))
                .collect::<Result<Vec<_>>>()?;
            Some(crate::scene::VideoTexture { frames, fps })
        }
        None if l.fps.is_some() => return Err(bad("`fps` needs a `video`".into())),
        None => None,
    };
    Ok(Light {
        center,
        shape,
        color: color(file, &k("color"), l.color, Vec3::ONE)?,
        intensity: non_negative(file, &k("intensity"), l.intensity.unwrap_or(1.0))?,
        texture,
        video,
        visible: l.visible.unwrap_or(true),
    })
}

/// Makes lights whose textures or video frames hold the same texels share one
/// `Arc<LightTexture>`: the renderer's coverage textures are cached by texture identity, so
/// 200 lights playing one video build one coverage texture per frame, not 200.
fn share_identical_textures(lights: &mut [Light]) {
    use std::collections::HashMap;
    use std::hash::{Hash, Hasher};
    let mut seen: HashMap<u64, Vec<Arc<LightTexture>>> = HashMap::new();
    let mut share = |t: &mut Arc<LightTexture>| {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        (t.width, t.height).hash(&mut h);
        t.texels.iter().for_each(|c| c.to_array().map(f32::to_bits).hash(&mut h));
        let same = seen.entry(h.finish()).or_default();
        match same.iter().find(|o| ***o == **t) {
            Some(o) => *t = o.clone(),
            None => same.push(t.clone()),
        }
    };
    for l in lights {
        if let Some(t) = &mut l.texture {
            share(t);
        }
        if let Some(v) = &mut l.video {
            v.frames.iter_mut().for_each(&mut share);
        }
    }
}

/// Frame files of a video texture: a folder (its .png files by name) or a printf-style pattern
/// with one `%d` / `%0Nd` (numbered from 0, or from 1 if 0 is missing, up to the first gap).
pub fn video_frame_paths(pattern: &Path) -> Result<Vec<std::path::PathBuf>> {
    if pattern.is_dir() {
        let mut v: Vec<_> = std::fs::read_dir(pattern)
            .map_err(|e| Error::io(pattern, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
            .collect();
        v.sort();
        if v.is_empty() {
            return Err(Error::invalid_in(pattern, "video folder holds no .png frame"));
        }
        return Ok(v);
    }
    let s = pattern.to_string_lossy().to_string();
    let Some(pos) = s.find('%') else {
        return Err(Error::invalid_in(pattern, "video must be a folder or a pattern with %d / %0Nd"));
    };
    let rest = &s[pos + 1..];
    let dpos = rest.find('d').ok_or_else(|| Error::invalid_in(pattern, "video pattern: expected %d or %0Nd"))?;
    let width: usize =
        if dpos == 0 { 0 } else { rest[..dpos].parse().map_err(|_| Error::invalid_in(pattern, "video pattern: expected %d or %0Nd"))? };
    let (head, tail) = (&s[..pos], &rest[dpos + 1..]);
    let name = |k: usize| std::path::PathBuf::from(format!("{head}{k:0width$}{tail}"));
    let start = if name(0).exists() { 0 } else { 1 };
    let frames: Vec<_> = (start..start + 100_000).map(name).take_while(|p| p.exists()).collect();
    if frames.is_empty() {
        return Err(Error::invalid_in(pattern, format!("no video frame found ({} does not exist)", name(start).display())));
    }
    Ok(frames)
}

/// sRGB transfer function → linear.
fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

/// Load a PNG as a light texture: linear RGB (sRGB-decoded), alpha ignored. Texel `(x, y)` is
/// image column `x`, row `y` (row 0 = top row of the image), stored row-major.
pub fn load_light_texture(path: &Path) -> Result<LightTexture> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_light_texture(path, &bytes)
}

/// [`load_light_texture`] on the file's bytes (`path` names it in messages). The size is read
/// from the header and checked before anything is decoded.
pub fn decode_light_texture(path: &Path, bytes: &[u8]) -> Result<LightTexture> {
    let img = super::texture::decode_image(path, bytes, "light texture")?;
    let (width, height) = (img.width(), img.height());
    let rgb = img.to_rgb16();
    let texels = rgb.pixels().map(|p| Vec3::from_array(p.0.map(|c| srgb_to_linear(c as f32 / 65535.0)))).collect();
    Ok(LightTexture { width, height, texels })
}

/// Scale, then rotate X, Y, Z (degrees), then translate.
fn object_transform(file: &Path, i: usize, o: &ObjectDef) -> Result<(Mat4, DMat4)> {
    let k = |key: &str| format!("object[{i}].{key}");
    let scale = match o.scale {
        None => Vec3::ONE,
        Some(ScaleDef::Uniform(s)) => Vec3::splat(finite(file, &k("scale"), s)?),
        Some(ScaleDef::Xyz(s)) => finite3(file, &k("scale"), s)?,
    };
    if scale.cmpeq(Vec3::ZERO).any() {
        return Err(Error::invalid_in(file, format!("{} = {scale}: scale components must be non-zero", k("scale"))));
    }
    let r = finite3(file, &k("rotate"), o.rotate.unwrap_or(F3([0.0; 3])))?;
    let t64 = finite3d(file, &k("translate"), o.translate.unwrap_or(F3([0.0; 3])))?;
    let t = t64.as_vec3();
    let rotation =
        Mat4::from_rotation_z(r.z.to_radians()) * Mat4::from_rotation_y(r.y.to_radians()) * Mat4::from_rotation_x(r.x.to_radians());
    let r64 = r.as_dvec3();
    let rotation64 = DMat4::from_rotation_z(r64.z.to_radians())
        * DMat4::from_rotation_y(r64.y.to_radians())
        * DMat4::from_rotation_x(r64.x.to_radians());
    Ok((
        Mat4::from_translation(t) * rotation * Mat4::from_scale(scale),
        DMat4::from_translation(t64) * rotation64 * DMat4::from_scale(scale.as_dvec3()),
    ))
}

/// The shape keys set on an object, by name.
fn shape_keys(o: &ObjectDef) -> Vec<&'static str> {
    let mut keys = Vec::new();
    if o.size.is_some() {
        keys.push("size");
    }
    if o.radius.is_some() {
        keys.push("radius");
    }
    if o.tube_radius.is_some() {
        keys.push("tube_radius");
    }
    if o.height.is_some() {
        keys.push("height");
    }
    if o.segments.is_some() {
        keys.push("segments");
    }
    if o.rings.is_some() {
        keys.push("rings");
    }
    keys
}

fn build_primitive(file: &Path, i: usize, o: &ObjectDef, kind: PrimitiveKind) -> Result<Geometry> {
    let k = |key: &str| format!("object[{i}].{key}");
    let bad = |msg: String| Error::invalid_in(file, format!("object[{i}] ({}): {msg}", kind.name()));
    if let Some(key) = shape_keys(o).into_iter().find(|key| !kind.keys().contains(key)) {
        return Err(bad(format!("key `{key}` does not apply to a {} (it takes: {})", kind.name(), kind.keys().join(", "))));
    }
    let len = |key: &str, v: Option<f32>, default: f32| positive(file, &k(key), v.unwrap_or(default));
    let count = |key: &str, v: Option<u32>, default: u32, min: u32| -> Result<u32> {
        let n = v.unwrap_or(default);
        if n < min || n > MAX_SEGMENTS {
            return Err(bad(format!("{key} = {n} must be between {min} and {MAX_SEGMENTS}")));
        }
        Ok(n)
    };
    let size: Option<Vec<f32>> = match &o.size {
        None => None,
        Some(NumOrList::Num(s)) => Some(vec![*s]),
        Some(NumOrList::List(l)) => Some(l.clone()),
    };
    let sizes = |n: usize, what: &str| -> Result<Vec<f32>> {
        let s = size.clone().unwrap_or_else(|| vec![1.0]);
        let s = match s.len() {
            1 => vec![s[0]; n],
            m if m == n => s,
            m => return Err(bad(format!("`size` has {m} components; expected a number or {what}"))),
        };
        s.iter().map(|&v| positive(file, &k("size"), v)).collect()
    };
    Ok(match kind {
        PrimitiveKind::Plane | PrimitiveKind::Quad => {
            let s = sizes(2, "[x, z]")?;
            primitives::plane(s[0], s[1])
        }
        PrimitiveKind::Triangle => primitives::triangle(sizes(1, "a single side length")?[0]),
        PrimitiveKind::Box => {
            let s = sizes(3, "[x, y, z]")?;
            primitives::boxx(Vec3::new(s[0], s[1], s[2]))
        }
        PrimitiveKind::Sphere => {
            primitives::sphere(len("radius", o.radius, 0.5)?, count("segments", o.segments, 32, 3)?, count("rings", o.rings, 16, 2)?)
        }
        PrimitiveKind::Cylinder => {
            primitives::cylinder(len("radius", o.radius, 0.5)?, len("height", o.height, 1.0)?, count("segments", o.segments, 32, 3)?)
        }
        PrimitiveKind::Cone => {
            primitives::cone(len("radius", o.radius, 0.5)?, len("height", o.height, 1.0)?, count("segments", o.segments, 32, 3)?)
        }
        PrimitiveKind::Torus => {
            let (r, t) = (len("radius", o.radius, 0.5)?, len("tube_radius", o.tube_radius, 0.2)?);
            if t >= r {
                return Err(bad(format!("tube_radius = {t} must be smaller than radius = {r}")));
            }
            primitives::torus(r, t, count("segments", o.segments, 48, 3)?, count("rings", o.rings, 24, 3)?)
        }
    })
}

fn load_mesh_file(path: &Path) -> Result<Vec<LoadedMesh>> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).unwrap_or_default();
    match ext.as_str() {
        "obj" => load_obj(path),
        "gltf" | "glb" => load_gltf(path),
        _ => Err(Error::invalid_in(path, format!("unsupported mesh format '.{ext}': expected .obj, .gltf or .glb"))),
    }
}

/// An object's geometry before the scene's origin is known: object space, with its transform
/// in f32 (the path scenes near the origin take, bit for bit as before) and in f64.
struct Pending {
    name: String,
    /// Relative to `offset` (the mesh file's own rebasing, [`LoadedMesh::offset`]).
    positions: Vec<Vec3>,
    offset: DVec3,
    normals: Option<Vec<Vec3>>,
    indices: Vec<[u32; 3]>,
    transform: Mat4,
    transform64: DMat4,
    material: Material,
    /// For errors: `None` → the scene file's own object, `Some(by)` → a mesh file referenced by `by`.
    by: Option<String>,
    /// `orient = "auto"`.
    orient: bool,
    /// Crease angle for normals the file does not give (degrees).
    crease: f32,
    /// Texture coordinates and vertex colours.
    data: super::VertexData,
}

impl Pending {
    /// The mesh, its winding repaired (`orient = "auto"`) or checked (mesh files: a warning
    /// with the count of edges traversed twice in the same direction).
    fn build(self, file: &Path, origin: DVec3) -> Result<Mesh> {
        let (orient, from_file, normals_given) = (self.orient, self.by.is_some(), self.normals.is_some());
        let mut m = self.build_mesh(file, origin)?;
        if orient {
            let o = super::weld::orient(&m.positions, &mut m.indices, &mut m.topology);
            if o.flipped > 0 && !normals_given {
                m.normals = super::weld::vertex_normals(&m.positions, &m.indices);
            }
            if o.flipped > 0 || o.skipped > 0 {
                eprintln!(
                    "note: {}: mesh '{}': orient = \"auto\" flipped {} of {} triangles{}",
                    file.display(),
                    m.name,
                    o.flipped,
                    m.indices.len(),
                    if o.skipped > 0 {
                        format!("; {} of {} parts left as they were (non-manifold or non-orientable)", o.skipped, o.components)
                    } else {
                        String::new()
                    }
                );
            }
        }
        if (from_file || orient) && !m.material.two_sided {
            // Copies of a face (cast once) and triangles with a repeated vertex are not winding.
            let groups = super::weld::EdgeGroups::new(&m.topology);
            let dup = super::weld::duplicate_triangles(&m.topology, &groups, false);
            let kept: Vec<[u32; 3]> = m
                .topology
                .iter()
                .zip(&dup)
                .filter(|&(t, &d)| !d && t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
                .map(|(t, _)| *t)
                .collect();
            let n = super::weld::same_direction_edges(&kept);
            if n > 0 {
                eprintln!(
                    "warning: {}: mesh '{}' has {n} edges traversed twice in the same direction (inconsistent winding: \
                     its shadow can leak light){}",
                    file.display(),
                    m.name,
                    if orient { "" } else { "; orient = \"auto\" on its [[object]] repairs a manifold mesh" }
                );
            }
        }
        Ok(m)
    }

    fn build_mesh(self, file: &Path, origin: DVec3) -> Result<Mesh> {
        let map = |e: Error| match &self.by {
            None => e.in_file(file),
            Some(by) => referenced_by(e, file, by),
        };
        if origin == DVec3::ZERO && self.offset == DVec3::ZERO {
            return Mesh::with_vertex_data(
                self.name.clone(),
                self.positions,
                self.normals,
                self.data,
                self.indices,
                self.transform,
                self.material,
                self.crease,
            )
            .map_err(map);
        }
        let mut local = Vec::with_capacity(self.positions.len());
        for (i, p) in self.positions.iter().enumerate() {
            let w = self.transform64.transform_point3(p.as_dvec3() + self.offset);
            if !w.is_finite() || w.abs().max_element() > MAX_COORDINATE as f64 {
                return Err(map(Error::invalid(format!(
                    "mesh '{}': vertex {i} is at {w} after its transform: coordinates must be finite and at most {MAX_COORDINATE:e} in magnitude",
                    self.name
                ))));
            }
            local.push((w - origin).as_vec3());
        }
        let nm = self.transform.inverse().transpose();
        let normals = self.normals.map(|n| n.iter().map(|&v| nm.transform_vector3(v).normalize_or_zero()).collect());
        Mesh::with_vertex_data(self.name.clone(), local, normals, self.data, self.indices, Mat4::IDENTITY, self.material, self.crease)
            .map_err(map)
    }
}

/// One `[[object]]` being read: where it is in the file and its transform.
struct ObjectCx<'a> {
    file: &'a Path,
    i: usize,
    o: &'a ObjectDef,
    transform: Mat4,
    transform64: DMat4,
}

impl ObjectCx<'_> {
    fn key(&self, key: &str) -> String {
        format!("object[{}].{key}", self.i)
    }

    fn bad(&self, msg: String) -> Error {
        Error::invalid_in(self.file, format!("object[{}]: {msg}", self.i))
    }

    /// The material: the object's keys over the file's colour and `doubleSided`.
    fn material(&self, file_color: Option<Vec3>, file_two_sided: bool) -> Result<Material> {
        let (file, o) = (self.file, self.o);
        Ok(Material {
            base_color: match o.color {
                Some(c) => color(file, &self.key("color"), Some(c), Vec3::ZERO)?,
                None => file_color.unwrap_or(Vec3::splat(0.8)),
            },
            specular: non_negative(file, &self.key("specular"), o.specular.unwrap_or(0.0))?,
            shininess: positive(file, &self.key("shininess"), o.shininess.unwrap_or(32.0))?,
            casts_shadow: o.casts_shadow.unwrap_or(true),
            two_sided: o.two_sided.unwrap_or(file_two_sided),
            base_color_texture: None,
        })
    }

    /// A mirroring scale flips the winding: flipped back so triangles stay CCW-outward.
    fn wind(&self, idx: Vec<[u32; 3]>) -> Vec<[u32; 3]> {
        if self.transform.determinant() < 0.0 { idx.into_iter().map(|[a, b, c]| [a, c, b]).collect() } else { idx }
    }
}

fn object(file: &Path, base_dir: &Path, i: usize, o: &ObjectDef, out: &mut Vec<Pending>) -> Result<()> {
    let (transform, transform64) = object_transform(file, i, o)?;
    let cx = ObjectCx { file, i, o, transform, transform64 };
    match (&o.mesh, o.primitive) {
        (Some(_), Some(_)) => Err(cx.bad("give either `mesh` or `primitive`, not both".into())),
        (None, None) => Err(cx.bad("needs `mesh = \"file\"` or `primitive = \"...\"`".into())),
        (None, Some(kind)) => primitive_object(&cx, kind, out),
        (Some(rel), None) => mesh_object(&cx, base_dir, rel, out),
    }
}

/// A built-in shape (`primitive = ...`).
fn primitive_object(cx: &ObjectCx, kind: PrimitiveKind, out: &mut Vec<Pending>) -> Result<()> {
    let o = cx.o;
    let mesh_keys = [
        ("crease_angle", o.crease_angle.is_some()),
        ("fit", o.fit.is_some()),
        ("textures", o.textures.is_some()),
        ("select", o.select.is_some()),
        ("drop", o.drop.is_some()),
        ("source", o.source.is_some()),
    ];
    if let Some((key, _)) = mesh_keys.iter().find(|k| k.1) {
        return Err(cx.bad(format!("key `{key}` is for `mesh` objects (files), not for primitives (which come with their normals)")));
    }
    let (positions, normals, indices) = build_primitive(cx.file, cx.i, o, kind)?;
    out.push(Pending {
        name: o.name.clone().unwrap_or_else(|| kind.name().to_string()),
        positions,
        offset: DVec3::ZERO,
        normals: Some(normals),
        indices: cx.wind(indices),
        transform: cx.transform,
        transform64: cx.transform64,
        material: cx.material(None, false)?,
        by: None,
        orient: o.orient == Some(OrientDef::Auto),
        crease: super::weld::DEFAULT_CREASE_DEG,
        data: Default::default(),
    });
    Ok(())
}

/// A mesh file (`mesh = ...`): its parts selected, fitted, each one [`Pending`] mesh.
fn mesh_object(cx: &ObjectCx, base_dir: &Path, rel: &str, out: &mut Vec<Pending>) -> Result<()> {
    let o = cx.o;
    if let Some(key) = shape_keys(o).first() {
        return Err(cx.bad(format!("key `{key}` is for primitives, not for `mesh` objects")));
    }
    let crease = match o.crease_angle {
        None => super::weld::DEFAULT_CREASE_DEG,
        Some(a) if (0.0..=180.0).contains(&a) => a,
        Some(a) => {
            return Err(Error::invalid_in(cx.file, format!("{}: {a} must be an angle in degrees, 0 to 180", cx.key("crease_angle"))));
        }
    };
    let path = mesh_path(cx, base_dir, rel)?;
    let loaded = load_mesh_file(&path).map_err(|e| referenced_by(e, cx.file, &cx.key("mesh")))?;
    let loaded = select_parts(cx, &path, loaded)?;
    let (transform, transform64) = fit(cx, &path, &loaded)?;
    let stem = o.name.clone().unwrap_or_else(|| path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default());
    let use_textures = o.textures.unwrap_or(true);
    for m in loaded {
        let name = if m.name.is_empty() { stem.clone() } else { format!("{stem}/{}", m.name) };
        let mut mat = cx.material(m.base_color, m.double_sided)?;
        let data = if use_textures {
            mat.base_color_texture = m.texture.filter(|_| m.uvs.is_some());
            super::VertexData { uvs: m.uvs.filter(|_| mat.base_color_texture.is_some()), colors: m.colors }
        } else {
            Default::default()
        };
        out.push(Pending {
            name,
            positions: m.positions,
            offset: m.offset,
            normals: m.normals,
            indices: cx.wind(m.indices),
            transform,
            transform64,
            material: mat,
            by: Some(format!("object[{}]", cx.i)),
            orient: o.orient == Some(OrientDef::Auto),
            crease,
            data,
        });
    }
    Ok(())
}

/// The object's transform after `fit`: the selected parts scaled so their largest extent is
/// `fit`, centred on x = z = 0 and standing on y = 0.
fn fit(cx: &ObjectCx, path: &Path, loaded: &[LoadedMesh]) -> Result<(Mat4, DMat4)> {
    let Some(size) = cx.o.fit else { return Ok((cx.transform, cx.transform64)) };
    if !(size.is_finite() && size > 0.0) {
        return Err(Error::invalid_in(cx.file, format!("{}: {size} must be a positive size", cx.key("fit"))));
    }
    let pts = loaded.iter().flat_map(|m| m.positions.iter().map(|p| p.as_dvec3() + m.offset)).filter(|p| p.is_finite());
    let (lo, hi) = pts.fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| (lo.min(p), hi.max(p)));
    let ext = (hi - lo).max_element();
    if !(ext > 0.0 && ext.is_finite()) {
        return Err(Error::invalid_in(cx.file, format!("{}: {} has no extent to fit", cx.key("fit"), path.display())));
    }
    let c = DVec3::new(0.5 * (lo.x + hi.x), lo.y, 0.5 * (lo.z + hi.z));
    let f = DMat4::from_scale(DVec3::splat(size as f64 / ext)) * DMat4::from_translation(-c);
    Ok((cx.transform * f.as_mat4(), cx.transform64 * f))
}

/// The parts `select` keeps and `drop` leaves. Every name or index must match a part: a typo
/// is an error that lists the parts there are.
fn select_parts(cx: &ObjectCx, path: &Path, loaded: Vec<LoadedMesh>) -> Result<Vec<LoadedMesh>> {
    let (select, drop) = (cx.o.select.as_deref(), cx.o.drop.as_deref().unwrap_or(&[]));
    if select.is_none() && drop.is_empty() {
        return Ok(loaded);
    }
    let hit = |r: &PartRef, m: &LoadedMesh| m.parts.iter().any(|p| r.matches(p));
    for (key, refs) in [("select", select.unwrap_or(&[])), ("drop", drop)] {
        if let Some(r) = refs.iter().find(|r| !loaded.iter().any(|m| hit(r, m))) {
            return Err(Error::invalid_in(
                cx.file,
                format!("{} = {r}: {} has no such part. Its parts (name or index): {}", cx.key(key), path.display(), part_list(&loaded)),
            ));
        }
    }
    let kept: Vec<LoadedMesh> =
        loaded.into_iter().filter(|m| select.is_none_or(|s| s.iter().any(|r| hit(r, m))) && !drop.iter().any(|r| hit(r, m))).collect();
    if kept.is_empty() {
        return Err(cx.bad(format!("`select` and `drop` leave nothing of {}", path.display())));
    }
    Ok(kept)
}

/// The parts of a file, each once, for messages: `node 3 "Empty"`, `mesh 0 "Grid"`, ….
pub fn part_list(loaded: &[LoadedMesh]) -> String {
    let mut seen: Vec<&Part> = Vec::new();
    for p in loaded.iter().flat_map(|m| &m.parts) {
        if !seen.contains(&p) {
            seen.push(p);
        }
    }
    const SHOWN: usize = 40;
    let mut s: Vec<String> = seen
        .iter()
        .take(SHOWN)
        .map(|p| match &p.name {
            Some(n) => format!("{} {} \"{}\"", p.kind, p.index, crate::error::clip(n, 40)),
            None => format!("{} {}", p.kind, p.index),
        })
        .collect();
    if seen.len() > SHOWN {
        s.push(format!("and {} more", seen.len() - SHOWN));
    }
    if s.is_empty() { "none".into() } else { s.join(", ") }
}

/// Process-wide `--assets DIR` (the command line's), ahead of `PENUMBRA_ASSETS`.
static ASSETS_DIR: std::sync::RwLock<Option<PathBuf>> = std::sync::RwLock::new(None);

/// Sets the folder `assets:` mesh paths are read from (`--assets DIR`), for this process.
pub fn set_assets_dir(dir: Option<PathBuf>) {
    *ASSETS_DIR.write().unwrap_or_else(|e| e.into_inner()) = dir;
}

/// The folder `mesh = "assets:…"` paths are read from, and which setting chose it: `--assets
/// DIR`, else the environment variable `PENUMBRA_ASSETS`, else `../shared/assets` beside the
/// source checkout this binary was built from.
pub fn assets_dir() -> (PathBuf, &'static str) {
    if let Some(d) = ASSETS_DIR.read().unwrap_or_else(|e| e.into_inner()).clone() {
        return (d, "--assets");
    }
    match std::env::var_os("PENUMBRA_ASSETS") {
        Some(d) if !d.is_empty() => (PathBuf::from(d), "PENUMBRA_ASSETS"),
        _ => (Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets"), "the default, ../shared/assets beside the source"),
    }
}

/// Where an object's mesh file is: `assets:REL` in [`assets_dir`], else relative to the scene
/// file. A missing file is an error that says where to get it (the object's `source`).
fn mesh_path(cx: &ObjectCx, base_dir: &Path, rel: &str) -> Result<PathBuf> {
    let (path, assets) = match rel.strip_prefix("assets:") {
        Some(r) => {
            let (dir, from) = assets_dir();
            (dir.join(r), Some((dir, from)))
        }
        None => (base_dir.join(rel), None),
    };
    if path.exists() || (assets.is_none() && cx.o.source.is_none()) {
        return Ok(path);
    }
    let get = match &cx.o.source {
        Some(s) => format!("it is not shipped with penumbra: download it from {s}"),
        None => "it is not shipped with penumbra".to_string(),
    };
    let folder = match assets {
        Some((dir, from)) => format!(
            "; put it in the assets folder as {} (assets folder now {}, from {from}; set it with --assets DIR or PENUMBRA_ASSETS)",
            rel.trim_start_matches("assets:"),
            dir.display()
        ),
        None => format!(" to {}", path.display()),
    };
    Err(Error::invalid_in(cx.file, format!("{}: {} does not exist: {get}{folder}", cx.key("mesh"), path.display())))
}
