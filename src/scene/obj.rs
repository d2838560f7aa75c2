//! Wavefront OBJ loader: takes an `.obj` path (and its `.mtl`, when there is one), produces one
//! [`LoadedMesh`] per OBJ object/group, triangulated, with a single index buffer, in the file's
//! own coordinates, with the diffuse colour (`Kd`) and diffuse texture (`map_Kd`) of its
//! material, texture coordinates (`vt`, `v` flipped to image rows) and vertex colours
//! (`v x y z r g b`). Positions are parsed in f64 and, for an object far from the origin
//! compared with its size, stored relative to its bounds centre ([`LoadedMesh::offset`]) before
//! they are rounded to f32 (the rule of [`super::origin::local_origin_f64`]).

use super::texture::Texture;
use crate::error::{Error, Result};
use glam::{DVec3, Vec2, Vec3};
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// A mesh as a file loader produces it, before the scene file's transform and material are
/// applied (see [`super::Mesh::new`]).
///
/// Positions and normals are in the file's *world* frame: loaders bake any transform of their
/// own (glTF node hierarchy) into them and keep triangles CCW-outward, so the scene file only
/// has to apply its object transform.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedMesh {
    /// Object/group name from the file (may be empty).
    pub name: String,
    /// Vertex positions relative to [`LoadedMesh::offset`].
    pub positions: Vec<Vec3>,
    /// Where `positions` are measured from, in the file's frame (f64): zero for a mesh near the
    /// file's origin (compared with its size), else its bounds centre, subtracted in f64 before
    /// rounding to f32 so that a georeferenced or CAD file keeps its detail.
    pub offset: DVec3,
    /// Per-vertex normals (same length as `positions`) when the file has them for every vertex.
    pub normals: Option<Vec<Vec3>>,
    pub indices: Vec<[u32; 3]>,
    /// Linear RGB base colour from the file's material (OBJ `Kd`, glTF `baseColorFactor`).
    pub base_color: Option<Vec3>,
    /// glTF `doubleSided`; always false for OBJ.
    pub double_sided: bool,
    /// Texture coordinates (same length as `positions`), when the file has them for every
    /// vertex. (0, 0) is the top-left of the texture image ([`Texture`]'s convention).
    pub uvs: Option<Vec<Vec2>>,
    /// Linear RGB vertex colours (same length as `positions`).
    pub colors: Option<Vec<Vec3>>,
    /// The base colour texture (OBJ `map_Kd`, glTF `baseColorTexture`), shared by the meshes
    /// that use it.
    pub texture: Option<Arc<Texture>>,
    /// What an `[[object]]`'s `select` and `drop` keys match, outermost first: glTF: each node
    /// from the scene root down to the mesh's node, then the mesh; OBJ: the object or group.
    pub parts: Vec<Part>,
}

/// A node, mesh or OBJ object/group a loaded mesh belongs to: its index in the file (glTF
/// `nodes`/`meshes`; OBJ: order of appearance) and its name, if any.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// `"node"`, `"mesh"` (glTF) or `"object"` (OBJ).
    pub kind: &'static str,
    pub index: usize,
    pub name: Option<String>,
}

impl LoadedMesh {
    /// Checks what the loaders guarantee: finite positions and normals, in-range indices.
    /// Errors name the file and the mesh.
    pub fn check(&self, path: &Path) -> Result<()> {
        if let Some((i, p)) = self.positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(Error::invalid_in(
                path,
                format!("mesh '{}': vertex {i} has a non-finite (NaN or infinite) coordinate {p}", self.name),
            ));
        }
        if let Some(n) = &self.normals {
            if n.len() != self.positions.len() {
                return Err(Error::invalid_in(
                    path,
                    format!("mesh '{}': {} normals for {} vertices", self.name, n.len(), self.positions.len()),
                ));
            }
            if let Some(i) = n.iter().position(|v| !v.is_finite()) {
                return Err(Error::invalid_in(path, format!("mesh '{}': normal {i} is not finite (NaN or infinite)", self.name)));
            }
        }
        let len = self.positions.len();
        if let Some((t, tri)) = self.indices.iter().enumerate().find(|(_, t)| t.iter().any(|&i| i as usize >= len)) {
            return Err(Error::invalid_in(
                path,
                format!(
                    "mesh '{}': triangle {t} uses vertex index {} out of range (only {len} vertices)",
                    self.name,
                    tri.iter().max().copied().unwrap_or(0)
                ),
            ));
        }
        if let Some(c) = self.base_color
            && !c.is_finite()
        {
            return Err(Error::invalid_in(path, format!("mesh '{}': base colour {c} is not finite", self.name)));
        }
        if let Some(uv) = &self.uvs {
            if uv.len() != len {
                return Err(Error::invalid_in(path, format!("mesh '{}': {} texture coordinates for {len} vertices", self.name, uv.len())));
            }
            if let Some(i) = uv.iter().position(|v| !v.is_finite()) {
                return Err(Error::invalid_in(
                    path,
                    format!("mesh '{}': texture coordinate {i} is not finite (NaN or infinite): {}", self.name, uv[i]),
                ));
            }
        }
        if let Some(c) = &self.colors {
            if c.len() != len {
                return Err(Error::invalid_in(path, format!("mesh '{}': {} vertex colours for {len} vertices", self.name, c.len())));
            }
            if let Some(i) = c.iter().position(|v| !(v.is_finite() && v.min_element() >= 0.0)) {
                return Err(Error::invalid_in(
                    path,
                    format!("mesh '{}': vertex colour {i} is {}: must be finite and >= 0", self.name, c[i]),
                ));
            }
        }
        Ok(())
    }
}

fn to_vec3s(v: &[f64]) -> Vec<Vec3> {
    v.chunks_exact(3).map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32)).collect()
}

/// f64 positions in the file's frame → (offset, f32 positions relative to it): the offset is
/// zero unless the points' bounds centre is far from the origin compared with their extent
/// ([`super::origin::local_origin_f64`]), and every difference is taken in f64.
pub fn rebase_positions(points: impl Iterator<Item = DVec3> + Clone) -> (DVec3, Vec<Vec3>) {
    let (lo, hi) =
        points.clone().filter(|p| p.is_finite()).fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| (lo.min(p), hi.max(p)));
    let offset = super::origin::local_origin_f64(lo, hi);
    (offset, points.map(|p| (p - offset).as_vec3()).collect())
}

/// Load an OBJ file: triangulated, single index buffer, one [`LoadedMesh`] per object/group.
/// A missing or broken `.mtl` or texture is a warning on stderr, not an error. Every parse
/// problem, out-of-range index or NaN coordinate is an [`Error`] naming the file.
pub fn load_obj(path: &Path) -> Result<Vec<LoadedMesh>> {
    let size = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
    super::limits::check_file_size(path, size)?;
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    parse_obj(path, &bytes, &|mtl: &Path| std::fs::read(base.join(mtl)).map_err(|e| e.to_string()))
}

/// The file name of a `map_Kd` value: its last word (the words before it are options such as
/// `-bm 1` or `-s 1 1 1`, which are not applied).
fn map_file(value: &str) -> &str {
    value.split_whitespace().last().unwrap_or("")
}

/// Checks an `.mtl` before tobj parses it (tobj 4 panics on a colour line with fewer than three
/// numbers): every `Ka`/`Kd`/`Ks`/`Ke`/`Tf` line must hold three numbers, every `Ns`/`Ni`/`d`/
/// `Tr` line one. The first bad line is the error.
pub fn check_mtl(text: &str) -> std::result::Result<(), String> {
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        let Some(key) = words.next() else { continue };
        let need = match key {
            "Ka" | "Kd" | "Ks" | "Ke" | "Tf" => 3,
            "Ns" | "Ni" | "d" | "Tr" => 1,
            _ => continue,
        };
        let nums = words.take(need).filter(|w| w.parse::<f32>().is_ok()).count();
        if nums < need {
            return Err(format!("line {}: `{key}` needs {need} number(s): {}", i + 1, crate::error::clip(line.trim(), 100)));
        }
    }
    Ok(())
}

/// The geometry an OBJ holds, counted from its lines before it is parsed: `(triangles,
/// vertices)`, a face of `k` corners counting `k − 2` triangles (as tobj triangulates it), a
/// `v` line one vertex. One pass over the bytes, no allocation (~1 GB/s).
pub fn count_geometry(bytes: &[u8]) -> (u64, u64) {
    let (mut triangles, mut vertices) = (0u64, 0u64);
    for line in bytes.split(|&b| b == b'\n') {
        let line = line.trim_ascii_start();
        let blank = |b: Option<&u8>| b.is_some_and(|b| b.is_ascii_whitespace());
        match line.first() {
            Some(b'v') if blank(line.get(1)) => vertices += 1,
            Some(b'f') if blank(line.get(1)) => {
                let corners = line[1..].split(|b| b.is_ascii_whitespace()).filter(|w| !w.is_empty()).count() as u64;
                triangles += corners.saturating_sub(2);
            }
            _ => {}
        }
    }
    (triangles, vertices)
}

/// [`load_obj`] on the file's bytes (`path` names it in messages; `read_mtl` reads a material
/// library or texture named in it, relative to the OBJ's folder). A file whose counted
/// geometry ([`count_geometry`]) would not fit the memory budget is refused before tobj parses
/// it ([`super::limits::check_mesh_file`]).
pub fn parse_obj(path: &Path, bytes: &[u8], read_mtl: &dyn Fn(&Path) -> std::result::Result<Vec<u8>, String>) -> Result<Vec<LoadedMesh>> {
    let (triangles, vertices) = count_geometry(bytes);
    super::limits::check_mesh_file(path, triangles, vertices)?;
    let options = tobj::LoadOptions { triangulate: true, single_index: true, ignore_points: true, ignore_lines: true };
    let mtl_loader = |p: &Path| -> tobj::MTLLoadResult {
        let data = read_mtl(p).map_err(|e| {
            eprintln!(
                "warning: {}: material library {} not read ({}); using default colours",
                path.display(),
                p.display(),
                crate::error::clip(&e, 100)
            );
            tobj::LoadError::OpenFileFailed
        })?;
        let text = String::from_utf8_lossy(&data);
        if let Err(e) = check_mtl(&text) {
            eprintln!("warning: {}: material library {}: {e}; using default colours", path.display(), p.display());
            return Err(tobj::LoadError::MaterialParseError);
        }
        tobj::load_mtl_buf(&mut text.as_bytes())
    };
    // tobj is third-party code on untrusted input: a panic left in it becomes an error here.
    let loaded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| tobj::load_obj_buf(&mut &bytes[..], &options, mtl_loader)))
        .map_err(|_| Error::parse(path, "cannot load OBJ: the OBJ parser failed on this file (malformed data)"))?;
    let (models, materials) = loaded.map_err(|e| Error::parse(path, format!("cannot load OBJ: {e}")))?;
    let materials = match materials {
        Ok(m) => m,
        Err(e) => {
            if !matches!(e, tobj::LoadError::OpenFileFailed | tobj::LoadError::MaterialParseError) {
                eprintln!("warning: {}: material library not loaded ({e}); using default colours", path.display());
            }
            Vec::new()
        }
    };
    // Each material's texture, decoded once (None: none, or not readable: warned).
    let mut textures: HashMap<String, Option<Arc<Texture>>> = HashMap::new();
    let mut texture_of = |name: &str| -> Option<Arc<Texture>> {
        let file = map_file(name);
        if file.is_empty() {
            return None;
        }
        textures
            .entry(file.to_string())
            .or_insert_with(|| {
                let shown = path.parent().unwrap_or(Path::new("")).join(file);
                let decoded = read_mtl(Path::new(file))
                    .map_err(|e| crate::error::clip(&e, 100))
                    .and_then(|bytes| Texture::decode(&shown, &bytes).map_err(|e| e.to_string()));
                match decoded {
                    Ok(t) => Some(Arc::new(t)),
                    Err(e) => {
                        eprintln!("warning: {}: texture map_Kd {} not used ({e}); using the colour alone", path.display(), shown.display());
                        None
                    }
                }
            })
            .clone()
    };
    let mut out = Vec::with_capacity(models.len());
    for (index, model) in models.into_iter().enumerate() {
        let m = &model.mesh;
        if !m.positions.len().is_multiple_of(3) || !m.indices.len().is_multiple_of(3) {
            return Err(Error::parse(path, format!("object '{}': malformed vertex or index data", model.name)));
        }
        let (offset, positions) = rebase_positions(m.positions.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])));
        let normals = (!m.normals.is_empty() && m.normals.len() == m.positions.len()).then(|| to_vec3s(&m.normals));
        let indices: Vec<[u32; 3]> = m.indices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let mut base_color =
            m.material_id.and_then(|id| materials.get(id)).and_then(|mat| mat.diffuse).map(|c| DVec3::from_array(c).as_vec3());
        if let Some(c) = base_color
            && !(c.is_finite() && c.min_element() >= 0.0)
        {
            // A bad .mtl is a warning (the loader's promise), not an error.
            eprintln!(
                "warning: {}: object '{}': material colour Kd {c} is not a finite colour >= 0; using the default colour",
                path.display(),
                model.name
            );
            base_color = None;
        }
        let material = m.material_id.and_then(|id| materials.get(id));
        let texture = material.and_then(|mat| mat.diffuse_texture.as_deref()).and_then(&mut texture_of);
        // `vt`: v points up the image; the texture's rows go down.
        let uvs = (texture.is_some() && m.texcoords.len() / 2 == positions.len())
            .then(|| m.texcoords.chunks_exact(2).map(|c| Vec2::new(c[0] as f32, (1.0 - c[1]) as f32)).collect());
        let colors = (m.vertex_color.len() == m.positions.len()).then(|| to_vec3s(&m.vertex_color));
        let parts = vec![Part { kind: "object", index, name: Some(model.name.clone()).filter(|n| !n.is_empty()) }];
        let mesh = LoadedMesh {
            name: model.name.clone(),
            positions,
            offset,
            normals,
            indices,
            base_color,
            double_sided: false,
            uvs,
            colors,
            texture,
            parts,
        };
        mesh.check(path)?;
        if !mesh.indices.is_empty() {
            out.push(mesh);
        }
    }
    if out.is_empty() {
        return Err(Error::invalid_in(path, "OBJ file contains no triangles"));
    }
    Ok(out)
}
