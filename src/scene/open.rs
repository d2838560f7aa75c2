//! Opening a scene the way `render`, `compare` and `view` do: takes a path — a TOML scene
//! ([`super::file`]) or a bare mesh file (.obj, .gltf, .glb) — and the command line's
//! overrides ([`SceneArgs`]), produces a validated [`Scene`].
//!
//! A bare mesh is staged as `penumbra view` always staged it: a ground quad (12 bounding radii
//! wide, casting no shadow) under its lowest point, one square rect light (0.6 radii wide)
//! above and beside it, emitting down, and a camera that frames it ([`frame_camera`]: from the
//! front and above, far enough that the bounding sphere fills the narrower field of view).
//! `--select`/`--drop` pick parts of the file as the scene keys `select`/`drop` do.

use super::file::{PartRef, default_scene, load_scene, parse_scene, set_assets_dir};
use super::{Aabb, Camera, Light, LightShape, MAX_IMAGE_SIDE, Material, Mesh, Scene};
use crate::error::{Error, Result};
use glam::{Mat4, Vec3};
use std::path::{Path, PathBuf};

/// Direction from the target to the eye of a framed camera without one: from the front (+Z)
/// and 29° above.
pub const FRAME_DIRECTION: Vec3 = Vec3::new(0.0, 0.9, 1.6);

/// The scene and the command-line overrides shared by `render` and `compare`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SceneArgs {
    /// Scene file (.toml), or a mesh (.obj, .gltf, .glb) to stage on a ground plane under a
    /// light with a camera that frames it. Without it, the built-in default scene.
    #[arg(value_name = "SCENE")]
    pub scene: Option<PathBuf>,

    /// Image width in pixels; overrides the scene camera's.
    #[arg(long, value_name = "W", value_parser = clap::value_parser!(u32).range(1..=MAX_IMAGE_SIDE as i64))]
    pub width: Option<u32>,

    /// Image height in pixels; overrides the scene camera's.
    #[arg(long, value_name = "H", value_parser = clap::value_parser!(u32).range(1..=MAX_IMAGE_SIDE as i64))]
    pub height: Option<u32>,

    /// Camera position, in the scene's coordinates; overrides the scene camera's.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub eye: Option<Vec3>,

    /// Point the camera looks at; overrides the scene camera's.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub target: Option<Vec3>,

    /// Turn the camera about its target around the vertical (+Y) axis by this many degrees
    /// (counter-clockwise seen from above), after --eye/--target.
    #[arg(long, value_name = "DEG", value_parser = parse_finite, allow_hyphen_values = true)]
    pub orbit: Option<f32>,

    /// Every light's size in scene units: a rect light's longer edge (its aspect kept), a
    /// sphere light's diameter. A mesh file's light is 0.3 of the model's bounding diagonal.
    #[arg(long, value_name = "SIZE", value_parser = parse_positive, allow_hyphen_values = true)]
    pub light_size: Option<f32>,

    /// Mesh file only: keep only these parts, comma-separated: glTF node names (with the nodes
    /// under them), mesh names or node indices; OBJ object/group names or indices.
    #[arg(long, value_name = "A,B,...")]
    pub select: Option<String>,

    /// Mesh file only: leave these parts out (the same forms as --select).
    #[arg(long, value_name = "A,B,...")]
    pub drop: Option<String>,

    /// Folder of the third-party models that scene files name as `assets:DIR/FILE` (default:
    /// $PENUMBRA_ASSETS, else ../shared/assets beside the source checkout).
    #[arg(long, value_name = "DIR")]
    pub assets: Option<PathBuf>,
}

fn parse_vec3(s: &str) -> std::result::Result<Vec3, String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|c| c.trim().parse::<f32>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| format!("'{}': expected three numbers X,Y,Z, e.g. 0,1.5,4", crate::error::clip(s, 60)))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite() && c.abs() <= super::MAX_COORDINATE) => Ok(Vec3::new(x, y, z)),
        [_, _, _] => Err(format!("'{s}': coordinates must be finite and at most {:e} in magnitude", super::MAX_COORDINATE)),
        _ => Err(format!("'{}': expected three numbers X,Y,Z, e.g. 0,1.5,4", crate::error::clip(s, 60))),
    }
}

fn parse_finite(s: &str) -> std::result::Result<f32, String> {
    s.trim().parse::<f32>().ok().filter(|v| v.is_finite()).ok_or_else(|| format!("'{s}': expected a finite number"))
}

fn parse_positive(s: &str) -> std::result::Result<f32, String> {
    let v = parse_finite(s)?;
    if v >= super::MIN_LIGHT_SIZE && v <= super::MAX_LIGHT_SIZE {
        Ok(v)
    } else {
        Err(format!("'{s}': expected a size between {:e} and {:e}", super::MIN_LIGHT_SIZE, super::MAX_LIGHT_SIZE))
    }
}

impl SceneArgs {
    /// A name for messages and reports: the path, or "default scene (built-in)".
    pub fn name(&self) -> String {
        self.scene.as_ref().map_or("default scene (built-in)".to_string(), |p| p.display().to_string())
    }

    /// The scene with every override applied, validated. Errors name the scene file (or the
    /// flag at fault).
    pub fn open(&self) -> Result<Scene> {
        // Only a given `--assets` is set (process-wide): opening a scene without it leaves the
        // folder another caller chose, or the default, in place.
        if let Some(a) = &self.assets {
            set_assets_dir(Some(a.clone()));
        }
        let parts = |flag: &str, v: &Option<String>| -> Result<Vec<PartRef>> {
            let Some(v) = v else { return Ok(Vec::new()) };
            let list: Vec<PartRef> = v.split(',').filter(|s| !s.trim().is_empty()).map(PartRef::parse).collect();
            if list.is_empty() {
                return Err(Error::invalid(format!("{flag} is empty: give part names or indices, comma-separated")));
            }
            Ok(list)
        };
        let (select, drop) = (parts("--select", &self.select)?, parts("--drop", &self.drop)?);
        let mesh_file = self.scene.as_deref().is_some_and(is_mesh_file);
        if !mesh_file && (self.select.is_some() || self.drop.is_some()) {
            return Err(Error::invalid(
                "--select/--drop pick parts of a mesh file given as the scene; in a scene file use the object keys `select` and `drop`",
            ));
        }
        let mut scene = match &self.scene {
            None => default_scene(),
            Some(p) if mesh_file => mesh_scene(p, &select, &drop)?,
            Some(p) => load_path(p)?,
        };
        let cam = &mut scene.camera;
        if let Some(w) = self.width {
            cam.width = w;
        }
        if let Some(h) = self.height {
            cam.height = h;
        }
        if mesh_file && (self.width.is_some() || self.height.is_some()) {
            // Framed again for the new aspect ratio.
            let bounds = caster_bounds(&scene.meshes);
            frame_camera(&mut scene.camera, bounds);
        }
        let cam = &mut scene.camera;
        if let Some(e) = self.eye {
            cam.eye = e;
        }
        if let Some(t) = self.target {
            cam.target = t;
        }
        if let Some(deg) = self.orbit {
            let d = cam.eye - cam.target;
            cam.eye = cam.target + glam::Quat::from_rotation_y(deg.to_radians()) * d;
        }
        if (cam.eye - cam.target).length_squared() == 0.0 {
            return Err(Error::invalid(format!("--eye and --target: the eye {} is the target: no view direction", cam.eye)));
        }
        if let Some(size) = self.light_size {
            for l in &mut scene.lights {
                l.shape = match l.shape {
                    LightShape::Rect { u, v } => {
                        let k = size / u.length().max(v.length());
                        LightShape::Rect { u: u * k, v: v * k }
                    }
                    LightShape::Sphere { .. } => LightShape::Sphere { radius: 0.5 * size },
                };
            }
        }
        scene.validate().map_err(|e| match &self.scene {
            Some(p) => e.in_file(p),
            None => e,
        })?;
        Ok(scene)
    }
}

fn is_mesh_file(p: &Path) -> bool {
    p.extension().and_then(|e| e.to_str()).is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "obj" | "gltf" | "glb"))
}

/// Loads a scene file, or a mesh file staged as [`mesh_scene`] stages it (every part).
pub fn load_path(path: &Path) -> Result<Scene> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("toml") => load_scene(path),
        Some("obj" | "gltf" | "glb") => mesh_scene(path, &[], &[]),
        _ => Err(Error::invalid_in(path, "cannot open this file: expected a .toml scene or a .obj, .gltf or .glb mesh")),
    }
}

/// A mesh file (its parts chosen by `select` and `drop`, see the scene keys) on a ground quad
/// under a rect light, with a framed camera (see the module doc).
pub fn mesh_scene(path: &Path, select: &[PartRef], drop: &[PartRef]) -> Result<Scene> {
    let abs = std::fs::canonicalize(path).map_err(|e| Error::io(path, e))?;
    let list = |key: &str, refs: &[PartRef]| -> String {
        if refs.is_empty() {
            return String::new();
        }
        let items: Vec<String> = refs
            .iter()
            .map(|r| match r {
                PartRef::Name(n) => toml_string(n),
                PartRef::Index(i) => i.to_string(),
            })
            .collect();
        format!("{key} = [{}]\n", items.join(", "))
    };
    let text = format!(
        "ambient = [0.04, 0.04, 0.04]\nbackground = [0.02, 0.02, 0.03]\n[camera]\nframe = true\n\
         [[light]]\nkind = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nradius = 1.0\n[[object]]\nmesh = {}\n{}{}",
        toml_string(&abs.display().to_string()),
        list("select", select),
        list("drop", drop),
    );
    // The generated scene's keys are the command line's flags.
    let flags = |m: String| m.replace("object[0].select", "--select").replace("object[0].drop", "--drop").replace("object[0]: ", "");
    let mut scene = parse_scene(&text, Path::new("."), path).map_err(|e| match e {
        Error::Invalid { path, message } => Error::Invalid { path, message: flags(message) },
        e => e,
    })?;
    let b = scene.bounds();
    let c = (b.min + b.max) * 0.5;
    let r = (b.diagonal() * 0.5).max(1e-3);
    let ground = Mesh::new(
        "ground",
        vec![Vec3::new(-6.0, 0.0, -6.0), Vec3::new(-6.0, 0.0, 6.0), Vec3::new(6.0, 0.0, 6.0), Vec3::new(6.0, 0.0, -6.0)],
        Some(vec![Vec3::Y; 4]),
        vec![[0, 1, 2], [0, 2, 3]],
        Mat4::from_translation(Vec3::new(c.x, b.min.y, c.z)) * Mat4::from_scale(Vec3::splat(r)),
        Material { casts_shadow: false, ..Material::default() },
    )
    .map_err(|e| e.in_file(path))?;
    let mut meshes = (*scene.meshes).clone();
    meshes.insert(0, ground);
    scene.meshes = meshes.into();
    // u × v = -Y: emits downwards.
    scene.lights = vec![Light::rect(c + Vec3::new(0.4, 2.2, 0.3) * r, Vec3::new(0.6 * r, 0.0, 0.0), Vec3::new(0.0, 0.0, 0.6 * r))];
    scene.validate().map_err(|e| e.in_file(path))?;
    Ok(scene)
}

/// Bounds of the meshes that cast shadows, or of every mesh when none does.
pub fn caster_bounds(meshes: &[Mesh]) -> Aabb {
    let casters = meshes.iter().filter(|m| m.material.casts_shadow).fold(Aabb::EMPTY, |b, m| b.union(m.bounds()));
    if casters.is_empty() { meshes.iter().fold(Aabb::EMPTY, |b, m| b.union(m.bounds())) } else { casters }
}

/// Aims the camera at the centre of `bounds` and moves the eye along its present direction
/// from the target (or [`FRAME_DIRECTION`] where eye = target) until the bounding sphere just
/// fills the narrower of the two fields of view; the near plane is pulled in where the
/// sphere would cross it. The field of view, up vector and image size are kept.
pub fn frame_camera(camera: &mut Camera, bounds: Aabb) {
    if bounds.is_empty() {
        return;
    }
    let c = (bounds.min + bounds.max) * 0.5;
    let r = (bounds.diagonal() * 0.5).max(1e-6);
    let dir = (camera.eye - camera.target).try_normalize().unwrap_or(FRAME_DIRECTION.normalize());
    let half_y = (0.5 * camera.fov_y).to_radians();
    let half_x = (half_y.tan() * camera.width as f32 / camera.height.max(1) as f32).atan();
    let dist = r / half_y.min(half_x).sin();
    camera.target = c;
    camera.eye = c + dir * dist;
    camera.near = camera.near.min(0.5 * (dist - r));
}

/// A TOML basic string literal.
pub fn toml_string(s: &str) -> String {
    let mut o = String::from("\"");
    for ch in s.chars() {
        match ch {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if c.is_control() => o.push_str(&format!("\\u{:04X}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}
