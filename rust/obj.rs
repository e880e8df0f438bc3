//! Loading OBJ (+MTL) files with tobj. The file is checked first, line by
//! line, so that errors name the line, vertex and face; tobj then parses it
//! (inside catch_unwind: a parser panic must not escape), and polygons are
//! triangulated here (polygon.rs), so concave faces are not fanned.

use crate::error::{Error, Result};
use crate::light::Material;
use crate::refraction::{Fresnel, Glass};
use crate::mesh::{Attributes, Mesh, MAX_COORDINATE};
use crate::texture::{Texture, Wrap};
use std::collections::HashMap;
use std::sync::Arc;
use crate::normals::face_normal;
use crate::polygon::triangulate;
use glam::Vec3;
use std::cell::RefCell;
use std::io::Cursor;
use std::path::{Component, Path, PathBuf};

#[derive(Clone, Debug, Default)]
pub struct ObjOptions {
    /// Split averaged normals at this angle (degrees); ignored where the file has normals.
    pub crease_angle: Option<f32>,
    /// Open `mtllib` files outside the OBJ's own folder (off by default, so a
    /// service that renders uploaded files does not read arbitrary paths).
    pub allow_outside_paths: bool,
}

/// A loaded mesh and the warnings met on the way (a missing or malformed MTL).
#[derive(Debug)]
pub struct Loaded {
    pub mesh: Mesh,
    pub warnings: Vec<String>,
}

fn obj_error(path: &Path, message: impl Into<String>) -> Error {
    Error::Obj { path: path.to_path_buf(), message: message.into() }
}

/// Read a text file as OBJ/MTL text: UTF-8 (a byte-order mark is dropped),
/// CRLF and CR-only line endings made LF.
fn read_text(path: &Path) -> Result<String> {
    let bytes = crate::load::read_file(path)?;
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&bytes);
    let line_of = |at: usize| 1 + bytes[..at].iter().filter(|&&b| b == b'\n').count();
    let text = std::str::from_utf8(bytes)
        .map_err(|e| obj_error(path, format!("line {}: not UTF-8 text (invalid byte at offset {})", line_of(e.valid_up_to()), e.valid_up_to())))?;
    if let Some(at) = text.find('\0') {
        return Err(obj_error(path, format!("line {}: binary data (a NUL byte), not a text file", line_of(at))));
    }
    Ok(text.replace("\r\n", "\n").replace('\r', "\n"))
}

/// Check every `v` and `f` line: coordinates numeric, finite and in range;
/// faces with at least three vertices whose indices (1-based, or negative
/// and relative) name existing vertices. Returns the number of vertices.
fn check_lines(path: &Path, text: &str) -> Result<usize> {
    let mut vertices = 0usize;
    let mut faces = 0usize;
    let mut forward: Option<(usize, usize, i64)> = None; // (line, face, index) of the largest positive index
    for (no, line) in text.lines().enumerate() {
        let no = no + 1;
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                vertices += 1;
                let coords: Vec<&str> = words.take(3).collect();
                if coords.len() < 3 {
                    return Err(obj_error(path, format!("line {no}: vertex {vertices} has {} coordinates, needs 3", coords.len())));
                }
                for c in coords {
                    let v: f32 = c.parse().map_err(|_| obj_error(path, format!("line {no}: vertex {vertices} has a non-numeric coordinate '{c}'")))?;
                    if !v.is_finite() {
                        return Err(obj_error(path, format!("line {no}: vertex {vertices} has a non-finite coordinate '{c}'")));
                    }
                    if v.abs() > MAX_COORDINATE {
                        return Err(obj_error(path, format!("line {no}: vertex {vertices} has a coordinate {c} beyond +-{MAX_COORDINATE:e}")));
                    }
                }
            }
            Some("f") => {
                faces += 1;
                let refs: Vec<&str> = words.collect();
                if refs.len() < 3 {
                    return Err(obj_error(path, format!("line {no}: face {faces} has {} vertices, needs at least 3", refs.len())));
                }
                for r in refs {
                    let first = r.split('/').next().unwrap_or("");
                    let i: i64 = first.parse().map_err(|_| obj_error(path, format!("line {no}: face {faces} has a malformed vertex reference '{r}'")))?;
                    let bad = |why: &str| obj_error(path, format!("line {no}: face {faces} refers to vertex {i}: {why}"));
                    if i == 0 {
                        return Err(bad("OBJ indices start at 1"));
                    }
                    if i < 0 && (-i) as usize > vertices {
                        return Err(bad(&format!("only {vertices} vertices precede it")));
                    }
                    if i > 0 && forward.is_none_or(|(_, _, m)| i > m) {
                        forward = Some((no, faces, i));
                    }
                }
            }
            _ => {}
        }
    }
    if let Some((no, face, i)) = forward {
        if i as usize > vertices {
            return Err(obj_error(path, format!("line {no}: face {face} refers to vertex {i} but the file has {vertices} vertices")));
        }
    }
    Ok(vertices)
}

/// Whether `p` (relative to `dir`) lies inside the folder `dir`: where it
/// exists, after resolving links (a link inside may point outside); where it
/// does not, by its components (it will fail to open with its own warning).
fn inside_folder(dir: &Path, p: &Path) -> bool {
    match (std::fs::canonicalize(dir.join(p)), std::fs::canonicalize(dir)) {
        (Ok(file), Ok(dir)) => file.starts_with(dir),
        _ => !p.is_absolute() && p.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir)),
    }
}

/// The MTL text without its statements whose numbers do not parse, and
/// those statements with their line numbers.
fn drop_malformed_mtl_lines(text: &str) -> (String, Vec<(usize, &str)>) {
    let mut kept = String::with_capacity(text.len());
    let mut dropped = Vec::new();
    for (no, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        let numeric = matches!(words.next(), Some("Ka" | "Kd" | "Ks" | "Ke" | "Tf" | "Ns" | "Ni" | "d" | "Tr" | "illum"));
        if numeric && words.any(|w| w.parse::<f32>().is_err()) {
            dropped.push((no + 1, line));
        } else {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    (kept, dropped)
}

/// MTL colours and glossiness to a Material; SPEC.md's colours are used as
/// given. Missing values: Kd 0.8, Ka = Kd, Ks 0, Ke 0, Ns 32.
/// The file and wrap mode of a `map_Kd` statement: its last word is the
/// file; `-clamp on` clamps (MTL's default is to repeat).
fn texture_spec(spec: &str) -> Option<(&str, Wrap)> {
    let words: Vec<&str> = spec.split_whitespace().collect();
    let clamp = words.windows(2).any(|w| w[0] == "-clamp" && w[1] == "on");
    words.last().map(|f| (*f, if clamp { Wrap::Clamp } else { Wrap::Repeat }))
}

fn material_from_mtl(m: &tobj::Material) -> std::result::Result<Material, String> {
    if is_transparent_mtl(m) {
        let ior = m.optical_density.unwrap_or(DEFAULT_MTL_IOR);
        return Ok(Material::transparent(&m.name, Glass::new(Vec3::splat(ior), Vec3::ZERO, Fresnel::Exact)?));
    }
    let d = Material::default();
    let kd = m.diffuse.map_or(d.kd, Vec3::from);
    Material::new(
        &m.name,
        m.ambient.map_or(kd, Vec3::from),
        kd,
        m.specular.map_or(Vec3::ZERO, Vec3::from),
        m.emissive.map_or(Vec3::ZERO, Vec3::from),
        m.shininess.unwrap_or(d.shininess),
    )
}

/// The index of a transparent MTL material without `Ni`: light crown glass.
const DEFAULT_MTL_IOR: f32 = 1.52;

/// docs/refraction.md: an MTL material is transparent where `d < 1`, where
/// `Tr > 0` (read as `1 - d`, as most exporters write it), or where `illum`
/// is 4, 6 or 7 (the refraction models). `Ni` alone does not make it glass.
fn is_transparent_mtl(m: &tobj::Material) -> bool {
    let tr = m.unknown_param.get("Tr").and_then(|v| v.split_whitespace().next()?.parse::<f32>().ok());
    m.dissolve.is_some_and(|d| d < 1.0) || tr.is_some_and(|t| t > 0.0) || matches!(m.illumination_model, Some(4 | 6 | 7))
}

/// Load an OBJ file and the materials of its MTL.
pub fn load_obj(path: &Path, options: &ObjOptions) -> Result<Loaded> {
    let text = read_text(path)?;
    check_lines(path, &text)?;
    let dir = path.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let warnings = RefCell::new(Vec::new());
    let load_mtl = |mtl: &Path| -> tobj::MTLLoadResult {
        let warn = |why: String| warnings.borrow_mut().push(format!("{}: {why}; using the default material", path.display()));
        if !options.allow_outside_paths && !inside_folder(&dir, mtl) {
            warn(format!("mtllib '{}' lies outside the OBJ's folder and was not opened (allow outside paths to open it)", mtl.display()));
            return Err(tobj::LoadError::OpenFileFailed);
        }
        let full = dir.join(mtl);
        let text = match read_text(&full) {
            Ok(t) => t,
            Err(e) => {
                warn(format!("cannot read material library: {e}"));
                return Err(tobj::LoadError::OpenFileFailed);
            }
        };
        if let Ok(parsed) = tobj::load_mtl_buf(&mut Cursor::new(text.as_bytes())) {
            return Ok(parsed);
        }
        // tobj rejects a whole library for one bad number (the sports car's
        // `Ka 0 0 0c`): drop the malformed lines, say which, and parse the rest.
        let (kept, dropped) = drop_malformed_mtl_lines(&text);
        for (no, line) in &dropped {
            warnings.borrow_mut().push(format!("{}: line {no}: malformed '{}' ignored", full.display(), line.trim()));
        }
        tobj::load_mtl_buf(&mut Cursor::new(kept.as_bytes())).inspect_err(|e| warn(format!("malformed material library {}: {e}", full.display())))
    };
    let opts = tobj::LoadOptions { triangulate: false, single_index: true, ignore_points: true, ignore_lines: true };
    let parsed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| tobj::load_obj_buf(&mut Cursor::new(text.as_bytes()), &opts, load_mtl)));
    let (models, materials) = match parsed {
        Ok(Ok(r)) => r,
        Ok(Err(e)) => return Err(obj_error(path, format!("malformed OBJ: {e}"))),
        Err(_) => return Err(obj_error(path, "malformed OBJ: the parser failed on it")),
    };
    let mut warnings = warnings.into_inner();
    let mut mats: Vec<Material> = Vec::new();
    // Textures by file, each read once; a file that cannot be read is a warning, and no texture.
    let mut textures: HashMap<(PathBuf, Wrap), Option<Arc<Texture>>> = HashMap::new();
    if let Ok(list) = materials {
        for m in &list {
            let mut material = material_from_mtl(m).unwrap_or_else(|e| {
                warnings.push(format!("{}: material '{}': {e}; using the default material for it", path.display(), m.name));
                Material::default()
            });
            if let Some((file, wrap)) = m.diffuse_texture.as_deref().and_then(texture_spec).filter(|_| material.glass.is_none()) {
                let warn = |why: String| format!("{}: material '{}': {why}; drawing it with its Kd alone", path.display(), m.name);
                if !options.allow_outside_paths && !inside_folder(&dir, Path::new(file)) {
                    warnings.push(warn(format!("map_Kd '{file}' lies outside the OBJ's folder and was not opened (allow outside paths to open it)")));
                } else {
                    let full = dir.join(file);
                    material.texture = textures
                        .entry((full.clone(), wrap))
                        .or_insert_with(|| Texture::load(&full, wrap).map(Arc::new).inspect_err(|e| warnings.push(warn(format!("texture {e}")))).ok())
                        .clone();
                }
            }
            mats.push(material);
        }
    }
    let mesh = build_mesh(path, &models, mats, options)?;
    Ok(Loaded { mesh, warnings })
}

/// Merge tobj's models into one mesh, triangulating polygons and keeping a
/// material id per triangle (a default material slot for faces with none).
fn build_mesh(path: &Path, models: &[tobj::Model], mut materials: Vec<Material>, options: &ObjOptions) -> Result<Mesh> {
    let all_have_normals = models.iter().all(|m| m.mesh.normals.len() == m.mesh.positions.len());
    // `v x y z r g b`: vertex colours, used where every vertex has one; likewise `vt`.
    let all_have_colours = models.iter().all(|m| !m.mesh.vertex_color.is_empty() && m.mesh.vertex_color.len() == m.mesh.positions.len());
    let all_have_uvs = models.iter().all(|m| !m.mesh.texcoords.is_empty() && 3 * m.mesh.texcoords.len() == 2 * m.mesh.positions.len());
    let (mut positions, mut normals, mut colours, mut uvs, mut indices, mut ids) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut needs_default = false;
    let n_materials = materials.len();
    let mut poly = Vec::new();
    let mut tris = Vec::new();
    for model in models {
        let m = &model.mesh;
        let base = positions.len() as u32;
        positions.extend(m.positions.chunks_exact(3).map(|p| Vec3::new(p[0], p[1], p[2])));
        if all_have_normals {
            normals.extend(m.normals.chunks_exact(3).map(|n| Vec3::new(n[0], n[1], n[2])));
        }
        if all_have_colours {
            colours.extend(m.vertex_color.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])));
        }
        if all_have_uvs {
            uvs.extend(m.texcoords.chunks_exact(2).map(|t| [t[0], t[1]]));
        }
        let id = match m.material_id {
            Some(i) if i < n_materials => i as u32,
            _ => {
                needs_default = true;
                n_materials as u32
            }
        };
        let mut at = 0usize;
        let arities: Box<dyn Iterator<Item = usize>> =
            if m.face_arities.is_empty() { Box::new(std::iter::repeat_n(3, m.indices.len() / 3)) } else { Box::new(m.face_arities.iter().map(|&a| a as usize)) };
        for arity in arities {
            let face = &m.indices[at..at + arity];
            at += arity;
            poly.clear();
            poly.extend(face.iter().map(|&i| positions[(base + i) as usize]));
            tris.clear();
            triangulate(&poly, &mut tris);
            for t in &tris {
                indices.push(t.map(|k| base + face[k]));
                ids.push(id);
            }
        }
    }
    if indices.is_empty() {
        return Err(obj_error(path, "no triangles to draw (the file has no faces)"));
    }
    if indices.iter().all(|t| face_normal(positions[t[0] as usize], positions[t[1] as usize], positions[t[2] as usize]).is_none()) {
        return Err(obj_error(path, format!("no triangles to draw: all {} triangles have zero area", indices.len())));
    }
    if needs_default {
        materials.push(Material::default());
    }
    let given = all_have_normals.then_some(normals);
    let attributes = Attributes { colours: all_have_colours.then_some(colours), uvs: all_have_uvs.then_some(uvs) };
    let mesh = Mesh::with_attributes(positions, indices, given, attributes, options.crease_angle).map_err(|e| obj_error(path, e))?;
    mesh.with_materials(materials, ids).map_err(|e| obj_error(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &[u8]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("raster-obj-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    fn err(name: &str, text: &[u8]) -> String {
        load_obj(&write(name, text), &ObjOptions::default()).unwrap_err().to_string()
    }

    const TRI: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";

    #[test]
    fn errors_name_the_line_and_the_problem() {
        assert!(err("zero.obj", format!("{TRI}f 1 2 0\n").as_bytes()).contains("line 4: face 1 refers to vertex 0"));
        assert!(err("oob.obj", format!("{TRI}f 1 2 9\n").as_bytes()).contains("refers to vertex 9 but the file has 3"));
        assert!(err("two.obj", format!("{TRI}f 1 2\n").as_bytes()).contains("face 1 has 2 vertices"));
        assert!(err("nan.obj", b"v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").contains("line 1: vertex 1 has a non-finite"));
        assert!(err("word.obj", b"v 0 x 0\n").contains("non-numeric coordinate 'x'"));
        assert!(err("big.obj", b"v 0 1e30 0\n").contains("beyond"));
        assert!(err("empty.obj", b"").contains("no triangles"));
        assert!(err("flat.obj", b"v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\n").contains("zero area"));
        assert!(err("bin.obj", b"v 0 0 0\n\xff\xfe\x00garbage").contains("line 2: not UTF-8"));
        assert!(matches!(load_obj(Path::new("/nonexistent/x.obj"), &ObjOptions::default()), Err(Error::NotFound(_))));
    }

    #[test]
    fn valid_variants_load() {
        let neg = load_obj(&write("neg.obj", format!("\u{feff}{TRI}f -3 -2 -1").as_bytes()), &ObjOptions::default()).unwrap();
        assert_eq!(neg.mesh.indices, vec![[0, 1, 2]]);
        let cr = load_obj(&write("cr.obj", TRI.replace('\n', "\r").as_bytes().iter().chain(b"f 1 2 3\r").copied().collect::<Vec<u8>>().as_slice()), &ObjOptions::default()).unwrap();
        assert_eq!(cr.mesh.indices.len(), 1);
        let quad = load_obj(&write("quad.obj", b"v 0 0 0\r\nv 1 0 0\r\nv 1 1 0\r\nv 0 1 0\r\nf 1 2 3 4\r\n"), &ObjOptions::default()).unwrap();
        assert_eq!(quad.mesh.indices.len(), 2);
        assert!(quad.mesh.materials.len() == 1 && quad.warnings.is_empty());
    }

    #[test]
    fn missing_or_outside_mtl_warns_and_renders_with_the_default() {
        let l = load_obj(&write("m.obj", format!("mtllib nothere.mtl\n{TRI}usemtl x\nf 1 2 3\n").as_bytes()), &ObjOptions::default()).unwrap();
        assert_eq!(l.warnings.len(), 1, "{:?}", l.warnings);
        assert!(l.warnings[0].contains("nothere.mtl"));
        let l = load_obj(&write("o.obj", format!("mtllib ../../etc/passwd\n{TRI}f 1 2 3\n").as_bytes()), &ObjOptions::default()).unwrap();
        assert!(l.warnings[0].contains("outside the OBJ's folder"), "{:?}", l.warnings);
        write("typo.mtl", b"newmtl a\nKa 0 0 0c\nKd 0 1 0\nnewmtl b\nKd 0 0 1\n");
        let l = load_obj(&write("t.obj", format!("mtllib typo.mtl\n{TRI}usemtl b\nf 1 2 3\n").as_bytes()), &ObjOptions::default()).unwrap();
        assert_eq!(l.mesh.materials.len(), 2, "the library survives one malformed line");
        assert!(l.warnings.len() == 1 && l.warnings[0].contains("line 2: malformed 'Ka 0 0 0c'"), "{:?}", l.warnings);
        assert_eq!(l.mesh.materials[l.mesh.material_ids[0] as usize].kd, Vec3::Z);
        write("good.mtl", b"newmtl red\nKd 1 0 0\nKs 0.5 0.5 0.5\nNs 50\n");
        let l = load_obj(&write("g.obj", format!("mtllib good.mtl\n{TRI}usemtl red\nf 1 2 3\n").as_bytes()), &ObjOptions::default()).unwrap();
        assert!(l.warnings.is_empty(), "{:?}", l.warnings);
        assert_eq!(l.mesh.materials[0].kd, Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(l.mesh.materials[0].ka, Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(l.mesh.materials[0].shininess, 50.0);
    }

    #[test]
    fn transparent_mtl_materials_become_glass() {
        // Ni alone (the Cornell box's walls) is not glass; d < 1, Tr > 0 and illum 4/6/7 are.
        write("glass.mtl", b"newmtl wall\nKd 1 1 1\nNi 1.5\nnewmtl d\nd 0.5\nNi 1.33\nnewmtl tr\nTr 0.9\nnewmtl il\nillum 7\nNi 1.65\nnewmtl opaque_tr\nTr 0\nd 1\n");
        let mut obj = String::from("mtllib glass.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\n");
        for m in ["wall", "d", "tr", "il", "opaque_tr"] {
            obj.push_str(&format!("usemtl {m}\nf 1 2 3\n"));
        }
        let l = load_obj(&write("glass.obj", obj.as_bytes()), &ObjOptions::default()).unwrap();
        let ior = |name: &str| l.mesh.materials.iter().find(|m| m.name == name).unwrap().glass.map(|g| g.ior.x);
        assert_eq!(ior("wall"), None);
        assert_eq!(ior("d"), Some(1.33));
        assert_eq!(ior("tr"), Some(DEFAULT_MTL_IOR));
        assert_eq!(ior("il"), Some(1.65));
        assert_eq!(ior("opaque_tr"), None);
    }

    #[test]
    fn vertex_colours_are_read_where_every_vertex_has_one() {
        let l = load_obj(&write("vc.obj", b"v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 0.5\nf 1 2 3\n"), &ObjOptions::default()).unwrap();
        assert_eq!(l.mesh.colours, Some(vec![Vec3::X, Vec3::Y, Vec3::new(0.0, 0.0, 0.5)]));
        let l = load_obj(&write("novc.obj", format!("{TRI}f 1 2 3\n").as_bytes()), &ObjOptions::default()).unwrap();
        assert_eq!(l.mesh.colours, None);
    }
}
