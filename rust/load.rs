//! Mesh files by their extension: OBJ (`obj.rs`), PLY (`ply.rs`) and STL
//! (`stl.rs`), and the one file reader they share.

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::obj::{load_obj, Loaded, ObjOptions};
use std::path::Path;

/// The extensions `load_mesh` reads, lower case.
pub const EXTENSIONS: [&str; 3] = ["obj", "ply", "stl"];

/// A file's bytes; a missing file is `NotFound`, other failures `Io`, both naming it.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => Error::NotFound(path.to_path_buf()),
        _ => Error::Io { path: path.to_path_buf(), message: e.to_string() },
    })
}

/// A malformed PLY or STL file, or one with nothing to draw: the message's
/// first line (the parsers' own messages run on to dumps of their state).
pub fn mesh_error(path: &Path, message: impl std::fmt::Display) -> Error {
    let message = message.to_string();
    Error::MeshFile { path: path.to_path_buf(), message: message.lines().next().unwrap_or_default().trim().to_string() }
}

/// A mesh from arrays read from `path`, validated (errors name the file).
pub fn mesh_from(path: &Path, positions: Vec<glam::Vec3>, indices: Vec<[u32; 3]>, normals: Option<Vec<glam::Vec3>>, crease_angle: Option<f32>) -> Result<Mesh> {
    Mesh::new(positions, indices, normals, crease_angle).map_err(|e| mesh_error(path, e))
}

/// Load an OBJ, PLY or STL file, chosen by its extension (any case; a file
/// without one is read as OBJ, as the command line always has).
pub fn load_mesh(path: &Path, options: &ObjOptions) -> Result<Loaded> {
    let ext = path.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
    let plain = |mesh: Result<Mesh>| mesh.map(|mesh| Loaded { mesh, warnings: Vec::new() });
    match ext.as_str() {
        "obj" | "" => load_obj(path, options),
        "ply" => plain(crate::ply::load_ply(path, options.crease_angle)),
        "stl" => plain(crate::stl::load_stl(path, options.crease_angle)),
        _ => Err(mesh_error(path, format!("unknown mesh format '.{ext}' (raster reads {})", EXTENSIONS.map(|e| format!(".{e}")).join(", ")))),
    }
}
