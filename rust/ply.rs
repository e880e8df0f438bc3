//! Loading PLY files (ASCII and binary) with ply-rs: the `vertex` element's
//! x, y, z (and nx, ny, nz where every vertex has them), the `face`
//! element's `vertex_indices` (or `vertex_index`) lists, polygons
//! triangulated as OBJ's are (polygon.rs). The parser runs inside
//! catch_unwind: a panic on a hostile file must not escape.

use crate::error::Result;
use crate::load::{mesh_error, mesh_from, read_file};
use crate::mesh::Mesh;
use crate::polygon::triangulate;
use glam::Vec3;
use ply_rs::parser::Parser;
use ply_rs::ply::{DefaultElement, Property};
use std::path::Path;

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v as f64,
        Property::UChar(v) => v as f64,
        Property::Short(v) => v as f64,
        Property::UShort(v) => v as f64,
        Property::Int(v) => v as f64,
        Property::UInt(v) => v as f64,
        Property::Float(v) => v as f64,
        Property::Double(v) => v,
        _ => return None,
    })
}

fn list(p: &Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.iter().map(|&i| i as i64).collect(),
        Property::ListUChar(v) => v.iter().map(|&i| i as i64).collect(),
        Property::ListShort(v) => v.iter().map(|&i| i as i64).collect(),
        Property::ListUShort(v) => v.iter().map(|&i| i as i64).collect(),
        Property::ListInt(v) => v.iter().map(|&i| i as i64).collect(),
        Property::ListUInt(v) => v.iter().map(|&i| i as i64).collect(),
        _ => return None,
    })
}

fn vector(e: &DefaultElement, names: [&str; 3]) -> Option<Vec3> {
    let [x, y, z] = names.map(|n| e.get(n).and_then(scalar));
    Some(Vec3::new(x? as f32, y? as f32, z? as f32))
}

pub fn load_ply(path: &Path, crease_angle: Option<f32>) -> Result<Mesh> {
    let bytes = read_file(path)?;
    let parsed = std::panic::catch_unwind(|| Parser::<DefaultElement>::new().read_ply(&mut bytes.as_slice()));
    let ply = match parsed {
        Ok(Ok(p)) => p,
        Ok(Err(e)) => return Err(mesh_error(path, format!("malformed PLY: {e}"))),
        Err(_) => return Err(mesh_error(path, "malformed PLY: the parser failed on it")),
    };
    let vertices = ply.payload.get("vertex").ok_or_else(|| mesh_error(path, "the PLY file has no vertex element"))?;
    let positions = vertices
        .iter()
        .enumerate()
        .map(|(i, v)| vector(v, ["x", "y", "z"]).ok_or_else(|| mesh_error(path, format!("vertex {i} lacks a numeric x, y or z"))))
        .collect::<Result<Vec<_>>>()?;
    let normals: Option<Vec<Vec3>> = vertices.iter().map(|v| vector(v, ["nx", "ny", "nz"])).collect();
    let mut indices = Vec::new();
    let mut corners = Vec::new();
    let mut poly = Vec::new();
    for (f, face) in ply.payload.get("face").into_iter().flatten().enumerate() {
        let list = face
            .get("vertex_indices")
            .or_else(|| face.get("vertex_index"))
            .and_then(list)
            .ok_or_else(|| mesh_error(path, format!("face {f} has no vertex_indices list")))?;
        if let Some(&bad) = list.iter().find(|&&i| i < 0 || i as usize >= positions.len()) {
            return Err(mesh_error(path, format!("face {f} refers to vertex {bad} but there are {} vertices", positions.len())));
        }
        if list.len() < 3 {
            return Err(mesh_error(path, format!("face {f} has {} vertices; a face needs at least 3", list.len())));
        }
        poly.clear();
        poly.extend(list.iter().map(|&i| positions[i as usize]));
        corners.clear();
        triangulate(&poly, &mut corners);
        indices.extend(corners.iter().map(|t| t.map(|k| list[k] as u32)));
    }
    mesh_from(path, positions, indices, normals, crease_angle)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_quad_and_errors_name_the_face() {
        let dir = std::env::temp_dir().join(format!("raster-ply-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let head = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
        let good = dir.join("q.ply");
        std::fs::write(&good, format!("{head}0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n")).unwrap();
        let m = load_ply(&good, None).unwrap();
        assert_eq!((m.positions.len(), m.indices.len()), (4, 2));
        let bad = dir.join("b.ply");
        std::fs::write(&bad, format!("{head}0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 9\n")).unwrap();
        let e = load_ply(&bad, None).unwrap_err().to_string();
        assert!(e.contains("b.ply") && e.contains("face 0"), "{e}");
        std::fs::write(&bad, "ply\nformat nonsense\n").unwrap();
        assert!(load_ply(&bad, None).unwrap_err().to_string().contains("malformed PLY"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
