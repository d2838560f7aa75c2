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
    // Open first ourselves, so a missing file is an I/O error with the OS reason.
    std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    let options = tobj::LoadOptions { triangulate: true, single_index: true, ignore_points: true, ignore_lines: true };
    let (models, materials) = tobj::load_obj(path, &options).map_err(|e| Error::parse(path, format!("cannot load OBJ: {e}")))?;
    let materials = match materials {
        Ok(m) => m,
        Err(e) => {
            eprintln!("warning: {}: material library not loaded ({e}); using default colours", path.display());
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
        let base_color = m.material_id.and_then(|id| materials.get(id)).and_then(|mat| mat.diffuse).map(Vec3::from_array);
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
