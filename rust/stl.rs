//! Loading STL files (ASCII and binary) with stl_io, which merges equal
//! vertices. STL stores one normal per facet: the vertex normals are
//! averaged here as for an OBJ without normals (split at the crease angle
//! where one is given); the triangles' winding, not the stored normal, says
//! which side is the front.

use crate::error::Result;
use crate::load::{mesh_error, mesh_from, read_file};
use crate::mesh::Mesh;
use glam::Vec3;
use std::io::Cursor;
use std::path::Path;

pub fn load_stl(path: &Path, crease_angle: Option<f32>) -> Result<Mesh> {
    let bytes = read_file(path)?;
    let parsed = std::panic::catch_unwind(|| stl_io::read_stl(&mut Cursor::new(&bytes)));
    let stl = match parsed {
        Ok(Ok(m)) => m,
        Ok(Err(e)) => return Err(mesh_error(path, format!("malformed STL: {e}"))),
        Err(_) => return Err(mesh_error(path, "malformed STL: the parser failed on it")),
    };
    let positions: Vec<Vec3> = stl.vertices.iter().map(|v| Vec3::from(v.0)).collect();
    let indices = stl.faces.iter().map(|f| f.vertices.map(|i| i as u32)).collect();
    mesh_from(path, positions, indices, None, crease_angle)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_triangle_and_garbage() {
        let dir = std::env::temp_dir().join(format!("raster-stl-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("t.stl");
        std::fs::write(&good, "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n").unwrap();
        let m = load_stl(&good, None).unwrap();
        assert_eq!((m.positions.len(), m.indices.len()), (3, 1));
        let bad = dir.join("g.stl");
        std::fs::write(&bad, "solid x\nfacet nonsense\n").unwrap();
        let e = load_stl(&bad, None).unwrap_err().to_string();
        assert!(e.contains("g.stl"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
