//! glTF 2.0 loader: takes a `.gltf` (JSON, with `.bin` or data-URI buffers) or `.glb` path,
//! produces one [`LoadedMesh`] per triangle primitive of every mesh node in the default scene,
//! with the node's world transform (whole hierarchy) baked into positions and normals,
//! plus the metallic-roughness material's `baseColorFactor` and `baseColorTexture` (its
//! `TEXCOORD_n`, sampler wrap modes and filter; PNG or JPEG, sRGB), `COLOR_0` and
//! `doubleSided`. Only the images a base colour texture uses are decoded, each once.
//!
//! Node transforms are read in f64 from the JSON (the `gltf` crate's are f32) and composed in
//! f64; a primitive far from the origin compared with its size is stored relative to its bounds
//! centre ([`LoadedMesh::offset`]) before its positions are rounded to f32.

use super::obj::{LoadedMesh, Part};
use super::texture::{TexFilter, Texture, Wrap};
use crate::error::{Error, Result};
use glam::{DMat4, DQuat, DVec3, Vec2, Vec3};
use gltf::accessor::{DataType, Dimensions};
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// Deepest node hierarchy followed (guards against cyclic or absurd files).
const MAX_DEPTH: usize = 256;

/// Load a `.gltf` or `.glb` file. Only `TRIANGLES` primitives are loaded (others are skipped
/// with a warning on stderr). Every error names the file.
pub fn load_gltf(path: &Path) -> Result<Vec<LoadedMesh>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_gltf(path, &bytes, Some(path.parent().unwrap_or(Path::new("."))))
}

/// Indices gltf-json's own validation follows without a bounds check (gltf-json 1.4 indexes
/// `accessors[POSITION]` unchecked): checked here first, on the unvalidated JSON.
fn check_indices(path: &Path, bytes: &[u8]) -> Result<()> {
    let Ok(g) = gltf::Gltf::from_slice_without_validation(bytes) else {
        return Ok(()); // the validating parse below reports it
    };
    let root = g.document.as_json();
    for (mi, m) in root.meshes.iter().enumerate() {
        for (pi, p) in m.primitives.iter().enumerate() {
            for (sem, acc) in &p.attributes {
                if acc.value() >= root.accessors.len() {
                    let sem = match sem {
                        gltf::json::validation::Checked::Valid(s) => s.to_string(),
                        gltf::json::validation::Checked::Invalid => "an invalid attribute".to_string(),
                    };
                    return Err(Error::invalid_in(
                        path,
                        format!(
                            "meshes[{mi}].primitives[{pi}].attributes.{sem} names accessor {} but the file has {} accessor(s)",
                            acc.value(),
                            root.accessors.len()
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// [`load_gltf`] on the file's bytes: `path` names it in messages; external buffers are read
/// relative to `base` (with `None`, only embedded data URIs and the .glb blob are available).
pub fn parse_gltf(path: &Path, bytes: &[u8], base: Option<&Path>) -> Result<Vec<LoadedMesh>> {
    check_indices(path, bytes)?;
    let gltf::Gltf { document, blob } = gltf::Gltf::from_slice(bytes).map_err(|e| Error::parse(path, format!("invalid glTF: {e}")))?;
    let buffers = gltf::import_buffers(&document, base, blob).map_err(|e| {
        let base = base.unwrap_or(Path::new(""));
        let uris: Vec<String> = document
            .buffers()
            .filter_map(|b| match b.source() {
                gltf::buffer::Source::Uri(u) if !u.starts_with("data:") => Some(base.join(u).display().to_string()),
                _ => None,
            })
            .collect();
        let list = if uris.is_empty() { String::new() } else { format!(" ({})", uris.join(", ")) };
        Error::parse(path, format!("cannot load glTF buffers{list}: {e}"))
    })?;
    let buffers: Vec<&[u8]> = buffers.iter().map(|b| &b.0[..]).collect();

    // Roots: the default scene, else the first scene, else every node that is nobody's child.
    let roots: Vec<gltf::Node> = match document.default_scene().or_else(|| document.scenes().next()) {
        Some(scene) => scene.nodes().collect(),
        None => {
            let mut is_child = vec![false; document.nodes().len()];
            for n in document.nodes() {
                for c in n.children() {
                    if let Some(f) = is_child.get_mut(c.index()) {
                        *f = true;
                    }
                }
            }
            document.nodes().filter(|n| !is_child[n.index()]).collect()
        }
    };

    if document.extensions_used().any(|e| e == "KHR_texture_transform") {
        eprintln!("warning: {}: KHR_texture_transform is not applied: textures may be placed wrongly", path.display());
    }
    let mut textures = Textures { root: document.as_json(), path, base, buffers: &buffers, decoded: HashMap::new() };
    let mut out = Vec::new();
    let mut visited = vec![false; document.nodes().len()];
    let (triangles, vertices) = count_geometry(&document, &roots);
    super::limits::check_mesh_file(path, triangles, vertices)?;
    let local64 = node_transforms_f64(bytes, document.nodes().len());
    let mut stack: Vec<(gltf::Node, DMat4, usize, Vec<Part>)> =
        roots.into_iter().rev().map(|n| (n, DMat4::IDENTITY, 0, Vec::new())).collect();
    while let Some((node, parent, depth, mut parts)) = stack.pop() {
        if visited[node.index()] {
            eprintln!(
                "warning: {}: node {} is reachable twice (cycle or shared child); using its first occurrence",
                path.display(),
                node.index()
            );
            continue;
        }
        visited[node.index()] = true;
        if depth > MAX_DEPTH {
            return Err(Error::invalid_in(path, format!("node hierarchy deeper than {MAX_DEPTH} levels")));
        }
        let local = match local64.as_ref().and_then(|l| l.get(node.index())) {
            Some(m) => *m,
            None => glam::Mat4::from_cols_array_2d(&node.transform().matrix()).as_dmat4(),
        };
        let world = parent * local;
        if !world.is_finite() {
            return Err(Error::invalid_in(path, format!("node {} has a non-finite transform", node.index())));
        }
        parts.push(Part { kind: "node", index: node.index(), name: node.name().map(str::to_owned) });
        if let Some(mesh) = node.mesh() {
            let label = mesh.name().or(node.name()).map(str::to_owned).unwrap_or_else(|| format!("mesh{}", mesh.index()));
            for prim in mesh.primitives() {
                if let Some(mut m) = load_primitive(path, &buffers, &mut textures, &prim, world, &label)? {
                    m.parts = parts.clone();
                    m.parts.push(Part { kind: "mesh", index: mesh.index(), name: mesh.name().map(str::to_owned) });
                    out.push(m);
                }
            }
        }
        let children: Vec<gltf::Node> = node.children().collect();
        for c in children.into_iter().rev() {
            stack.push((c, world, depth + 1, parts.clone()));
        }
    }
    if out.is_empty() {
        return Err(Error::invalid_in(path, "glTF file contains no triangle meshes in its scene"));
    }
    Ok(out)
}

/// Triangles and vertices the scene's mesh nodes would load (every instance counted), from
/// the accessor counts alone, following the hierarchy as the loader does (each node once).
fn count_geometry(document: &gltf::Document, roots: &[gltf::Node]) -> (u64, u64) {
    let (mut tris, mut verts) = (0u64, 0u64);
    let mut visited = vec![false; document.nodes().len()];
    let mut stack: Vec<(gltf::Node, usize)> = roots.iter().map(|n| (n.clone(), 0)).collect();
    while let Some((node, depth)) = stack.pop() {
        if std::mem::replace(&mut visited[node.index()], true) || depth > MAX_DEPTH {
            continue;
        }
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives().filter(|p| p.mode() == gltf::mesh::Mode::Triangles) {
                let v = prim.get(&gltf::Semantic::Positions).map_or(0, |a| a.count() as u64);
                verts += v;
                tris += prim.indices().map_or(v, |a| a.count() as u64) / 3;
            }
        }
        stack.extend(node.children().map(|c| (c, depth + 1)));
    }
    (tris, verts)
}

/// Every node's local transform in f64, read from the file's JSON (`matrix`, else
/// translation · rotation · scale), or `None` when the JSON cannot be read that way (the f32
/// transforms of the `gltf` crate are used then).
fn node_transforms_f64(bytes: &[u8], nodes: usize) -> Option<Vec<DMat4>> {
    #[derive(serde::Deserialize)]
    struct Root {
        #[serde(default)]
        nodes: Vec<Node>,
    }
    #[derive(serde::Deserialize)]
    struct Node {
        matrix: Option<[f64; 16]>,
        translation: Option<[f64; 3]>,
        rotation: Option<[f64; 4]>,
        scale: Option<[f64; 3]>,
    }
    let json: std::borrow::Cow<[u8]> =
        if bytes.starts_with(b"glTF") { gltf::binary::Glb::from_slice(bytes).ok()?.json } else { std::borrow::Cow::Borrowed(bytes) };
    let root: Root = serde_json::from_slice(&json).ok()?;
    if root.nodes.len() != nodes {
        return None;
    }
    let m = root
        .nodes
        .iter()
        .map(|n| match n.matrix {
            Some(m) => DMat4::from_cols_array(&m),
            None => {
                let t = DVec3::from_array(n.translation.unwrap_or([0.0; 3]));
                let [x, y, z, w] = n.rotation.unwrap_or([0.0, 0.0, 0.0, 1.0]);
                let q = DQuat::from_xyzw(x, y, z, w);
                let q = if q.length_squared() > 0.0 { q.normalize() } else { DQuat::IDENTITY };
                DMat4::from_scale_rotation_translation(DVec3::from_array(n.scale.unwrap_or([1.0; 3])), q, t)
            }
        })
        .collect();
    Some(m)
}

/// The base colour textures of a file: each glTF texture decoded on first use (None: it could
/// not be read, and a warning said so).
struct Textures<'a> {
    root: &'a gltf::json::Root,
    path: &'a Path,
    base: Option<&'a Path>,
    buffers: &'a [&'a [u8]],
    decoded: HashMap<usize, Option<Arc<Texture>>>,
}

impl Textures<'_> {
    /// Texture `index` of the file, decoded on first use, with its sampler.
    fn get(&mut self, index: usize) -> Option<Arc<Texture>> {
        if let Some(t) = self.decoded.get(&index) {
            return t.clone();
        }
        let t = match self.decode(index) {
            Ok(mut t) => {
                use gltf::json::validation::Checked::Valid;
                use gltf::texture::{MagFilter, MinFilter, WrappingMode};
                let sampler = self.root.textures[index].sampler.and_then(|s| self.root.samplers.get(s.value()));
                let wrap = |w: Option<&gltf::json::validation::Checked<WrappingMode>>| match w {
                    Some(Valid(WrappingMode::ClampToEdge)) => Wrap::ClampToEdge,
                    Some(Valid(WrappingMode::MirroredRepeat)) => Wrap::MirroredRepeat,
                    _ => Wrap::Repeat,
                };
                t.wrap_s = wrap(sampler.map(|s| &s.wrap_s));
                t.wrap_t = wrap(sampler.map(|s| &s.wrap_t));
                t.filter = match sampler.and_then(|s| s.mag_filter) {
                    Some(Valid(MagFilter::Nearest)) => TexFilter::Nearest,
                    _ => TexFilter::Linear,
                };
                // minFilter NEAREST or LINEAR: no mipmaps (the file asks for level 0 only);
                // absent or a *_MIPMAP_* filter: trilinear.
                if let Some(Valid(MinFilter::Nearest | MinFilter::Linear)) = sampler.and_then(|s| s.min_filter) {
                    t.mips.clear();
                }
                Some(Arc::new(t))
            }
            Err(e) => {
                eprintln!("warning: {}: base colour texture {index} not used ({e}); using the colour alone", self.path.display());
                None
            }
        };
        self.decoded.insert(index, t.clone());
        t
    }

    /// The texture's image: its encoded bytes (buffer view, data URI or a file beside the
    /// glTF), decoded. Read from the JSON directly (gltf's `Image::source` unwraps fields a
    /// malformed file may lack).
    fn decode(&self, index: usize) -> std::result::Result<Texture, String> {
        let root = self.root;
        let tj = root.textures.get(index).ok_or_else(|| format!("texture {index} does not exist"))?;
        let ii = tj.source.value();
        let image = root.images.get(ii).ok_or_else(|| format!("image {ii} does not exist"))?;
        let shown = match (&image.name, &image.uri) {
            (Some(n), _) => format!("image {ii} '{}'", crate::error::clip(n, 60)),
            (None, Some(u)) if !u.starts_with("data:") => format!("image {ii} ({})", crate::error::clip(u, 80)),
            _ => format!("image {ii}"),
        };
        let bytes: Vec<u8> = match (&image.buffer_view, &image.uri) {
            (Some(v), _) => {
                let view = root.buffer_views.get(v.value()).ok_or_else(|| format!("{shown}: buffer view {} does not exist", v.value()))?;
                let data = self.buffers.get(view.buffer.value()).copied().unwrap_or(&[]);
                let (offset, len) = (view.byte_offset.map_or(0, |o| o.0 as usize), view.byte_length.0 as usize);
                let end = offset.checked_add(len).filter(|&e| e <= data.len());
                let end = end.ok_or_else(|| format!("{shown}: buffer view {} runs past the end of its buffer", v.value()))?;
                data[offset..end].to_vec()
            }
            (None, Some(uri)) => match uri.strip_prefix("data:") {
                Some(rest) => {
                    let (_, b64) = rest.split_once(";base64,").ok_or_else(|| format!("{shown}: a data URI that is not base64"))?;
                    base64::decode(b64).map_err(|e| format!("{shown}: invalid base64 data: {e}"))?
                }
                None => {
                    let rel = urlencoding::decode(uri).map_err(|e| format!("{shown}: invalid URI: {e}"))?;
                    let base = self.base.ok_or_else(|| format!("{shown}: an external file, and the glTF was read from memory"))?;
                    let file = base.join(&*rel);
                    std::fs::read(&file).map_err(|e| format!("cannot read {}: {e}", file.display()))?
                }
            },
            (None, None) => return Err(format!("{shown} has neither a uri nor a bufferView")),
        };
        let name = format!("{} ({shown})", self.path.display());
        Texture::decode(Path::new(&name), &bytes).map_err(|e| e.to_string())
    }
}

/// Checks an accessor before gltf's reader touches it (its debug assertions would panic on a
/// malformed file): sparse-free, expected shape and type, and in bounds of its buffer.
/// Normalized integers are accepted where `normalized_ok` (colours, texture coordinates).
fn check_accessor(
    path: &Path,
    buffers: &[&[u8]],
    acc: &gltf::Accessor,
    what: &str,
    dims: &[Dimensions],
    types: &[DataType],
    normalized_ok: bool,
) -> Result<()> {
    let bad = |msg: String| Err(Error::invalid_in(path, format!("accessor {} ({what}): {msg}", acc.index())));
    if acc.sparse().is_some() {
        return bad("sparse accessors are not supported".into());
    }
    if !dims.contains(&acc.dimensions()) || !types.contains(&acc.data_type()) {
        return bad(format!("has type {:?} {:?}, expected {dims:?} of {types:?}", acc.dimensions(), acc.data_type()));
    }
    if acc.normalized() && what != "indices" && !normalized_ok {
        return bad("normalized integer data is not supported".into());
    }
    if normalized_ok && acc.data_type() != DataType::F32 && !acc.normalized() {
        return bad("integer data must be normalized here".into());
    }
    let Some(view) = acc.view() else {
        return bad("has no buffer view".into());
    };
    let size = acc.size();
    let stride = view.stride().unwrap_or(size);
    if acc.count() == 0 {
        return bad("is empty".into());
    }
    if stride < size {
        return bad(format!("byte stride {stride} is smaller than the element size {size}"));
    }
    let end = stride.checked_mul(acc.count() - 1).and_then(|v| v.checked_add(size)).and_then(|v| v.checked_add(acc.offset()));
    if end.is_none_or(|e| e > view.length()) {
        return bad("runs past the end of its buffer view".into());
    }
    let data_len = buffers.get(view.buffer().index()).map_or(0, |b| b.len());
    if view.offset().checked_add(view.length()).is_none_or(|e| e > data_len) {
        return bad(format!("buffer view {} runs past the end of its buffer", view.index()));
    }
    Ok(())
}

fn load_primitive(
    path: &Path,
    buffers: &[&[u8]],
    textures: &mut Textures,
    prim: &gltf::Primitive,
    world: DMat4,
    label: &str,
) -> Result<Option<LoadedMesh>> {
    let name = format!("{label}#{}", prim.index());
    if prim.mode() != gltf::mesh::Mode::Triangles {
        eprintln!("warning: {}: primitive '{name}' has mode {:?}; only TRIANGLES are loaded, skipping it", path.display(), prim.mode());
        return Ok(None);
    }
    let Some(pos_acc) = prim.get(&gltf::Semantic::Positions) else {
        eprintln!("warning: {}: primitive '{name}' has no POSITION attribute, skipping it", path.display());
        return Ok(None);
    };
    check_accessor(path, buffers, &pos_acc, "POSITION", &[Dimensions::Vec3], &[DataType::F32], false)?;
    let normals_ok = match prim.get(&gltf::Semantic::Normals) {
        Some(acc) => {
            check_accessor(path, buffers, &acc, "NORMAL", &[Dimensions::Vec3], &[DataType::F32], false)?;
            true
        }
        None => false,
    };
    if let Some(acc) = prim.indices() {
        check_accessor(path, buffers, &acc, "indices", &[Dimensions::Scalar], &[DataType::U8, DataType::U16, DataType::U32], false)?;
    }
    let unorm = [DataType::F32, DataType::U8, DataType::U16];
    let colors_ok = match prim.get(&gltf::Semantic::Colors(0)) {
        Some(acc) => {
            check_accessor(path, buffers, &acc, "COLOR_0", &[Dimensions::Vec3, Dimensions::Vec4], &unorm, true)?;
            true
        }
        None => false,
    };
    let material = prim.material();
    let tex_info = material.pbr_metallic_roughness().base_color_texture();
    let uv_set = tex_info.as_ref().map(|i| i.tex_coord());
    let uvs_ok = match uv_set.and_then(|set| prim.get(&gltf::Semantic::TexCoords(set)).map(|a| (set, a))) {
        Some((set, acc)) => {
            check_accessor(path, buffers, &acc, &format!("TEXCOORD_{set}"), &[Dimensions::Vec2], &unorm, true)?;
            true
        }
        None => {
            if let Some(set) = uv_set {
                eprintln!(
                    "warning: {}: primitive '{name}' has a base colour texture but no TEXCOORD_{set}; using the colour alone",
                    path.display()
                );
            }
            false
        }
    };
    let reader = prim.reader(|b| buffers.get(b.index()).copied());
    let world_points: Vec<DVec3> = match reader.read_positions() {
        Some(it) => it.map(|p| world.transform_point3(Vec3::from_array(p).as_dvec3())).collect(),
        None => return Err(Error::invalid_in(path, format!("primitive '{name}': POSITION data cannot be read"))),
    };
    let (offset, positions) = super::obj::rebase_positions(world_points.iter().copied());
    drop(world_points);
    let normal_matrix = world.inverse().transpose();
    let normals: Option<Vec<Vec3>> = if normals_ok {
        reader
            .read_normals()
            .map(|it| {
                it.map(|n| normal_matrix.transform_vector3(Vec3::from_array(n).as_dvec3()).as_vec3().normalize_or_zero())
                    .collect::<Vec<_>>()
            })
            .filter(|n| n.len() == positions.len() && n.iter().all(|v| v.is_finite()))
    } else {
        None
    };
    let flat: Vec<u32> = match reader.read_indices() {
        Some(it) => it.into_u32().collect(),
        None => (0..positions.len() as u32).collect(),
    };
    if !flat.len().is_multiple_of(3) {
        eprintln!("warning: {}: primitive '{name}' has {} indices, not a multiple of 3; ignoring the rest", path.display(), flat.len());
    }
    // A mirroring transform flips the winding: flip it back so triangles stay CCW-outward.
    let mirrored = world.determinant() < 0.0;
    let indices: Vec<[u32; 3]> = flat.chunks_exact(3).map(|c| if mirrored { [c[0], c[2], c[1]] } else { [c[0], c[1], c[2]] }).collect();
    let base_color = material.index().map(|_| {
        let [r, g, b, _] = material.pbr_metallic_roughness().base_color_factor();
        Vec3::new(r, g, b)
    });
    let n = positions.len();
    let colors: Option<Vec<Vec3>> = if colors_ok {
        reader.read_colors(0).map(|c| c.into_rgb_f32().map(Vec3::from_array).collect::<Vec<_>>()).filter(|c| c.len() == n)
    } else {
        None
    };
    let (uvs, texture) = match (uvs_ok, uv_set) {
        (true, Some(set)) => match tex_info.as_ref().and_then(|i| textures.get(i.texture().index())) {
            Some(t) => {
                let uvs =
                    reader.read_tex_coords(set).map(|c| c.into_f32().map(Vec2::from_array).collect::<Vec<_>>()).filter(|c| c.len() == n);
                (uvs, Some(t))
            }
            None => (None, None),
        },
        _ => (None, None),
    };
    let double_sided = material.double_sided();
    let mesh = LoadedMesh { name, positions, offset, normals, indices, base_color, double_sided, uvs, colors, texture, parts: Vec::new() };
    mesh.check(path)?;
    Ok((!mesh.indices.is_empty()).then_some(mesh))
}
