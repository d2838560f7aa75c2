//! Wavefront OBJ loader: takes an `.obj` path (and its `.mtl`, when there is one), produces one
//! [`LoadedMesh`] per OBJ object/group, triangulated, with a single index buffer, in the file's
//! own coordinates, and the diffuse colour of its material as base colour.

use crate::error::{Error, Result};
use glam::Vec3;
use std::path::Path;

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
    pub positions: Vec<Vec3>,
    /// Per-vertex normals (same length as `positions`) when the file has them for every vertex.
    pub normals: Option<Vec<Vec3>>,
    pub indices: Vec<[u32; 3]>,
    /// Linear RGB base colour from the file's material (OBJ `Kd`, glTF `baseColorFactor`).
    pub base_color: Option<Vec3>,
    /// glTF `doubleSided`; always false for OBJ.
    pub double_sided: bool,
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
        Ok(())
    }
}

fn to_vec3s(v: &[f32]) -> Vec<Vec3> {
    v.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect()
}

/// Load an OBJ file: triangulated, single index buffer, one [`LoadedMesh`] per object/group.
/// A missing or broken `.mtl` is a warning on stderr, not an error. Every parse problem,
/// out-of-range index or NaN coordinate is an [`Error`] naming the file.
pub fn load_obj(path: &Path) -> Result<Vec<LoadedMesh>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    parse_obj(path, &bytes, &|mtl: &Path| std::fs::read(base.join(mtl)).map_err(|e| e.to_string()))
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

/// [`load_obj`] on the file's bytes (`path` names it in messages; `read_mtl` reads a material
/// library named in it, relative to the OBJ's folder).
pub fn parse_obj(path: &Path, bytes: &[u8], read_mtl: &dyn Fn(&Path) -> std::result::Result<Vec<u8>, String>) -> Result<Vec<LoadedMesh>> {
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
    let mut out = Vec::with_capacity(models.len());
    for model in models {
        let m = &model.mesh;
        if !m.positions.len().is_multiple_of(3) || !m.indices.len().is_multiple_of(3) {
            return Err(Error::parse(path, format!("object '{}': malformed vertex or index data", model.name)));
        }
        let positions = to_vec3s(&m.positions);
        let normals = (!m.normals.is_empty() && m.normals.len() == m.positions.len()).then(|| to_vec3s(&m.normals));
        let indices: Vec<[u32; 3]> = m.indices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let mut base_color = m.material_id.and_then(|id| materials.get(id)).and_then(|mat| mat.diffuse).map(Vec3::from_array);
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
        let mesh = LoadedMesh { name: model.name.clone(), positions, normals, indices, base_color, double_sided: false };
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
