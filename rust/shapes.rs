//! Procedural meshes with their exact normals: the demo's, the tests' and the
//! benchmarks' spheres, tori, cubes and planes, no file needed. All are wound
//! counter-clockwise seen from outside.

use crate::mesh::Mesh;
use glam::Vec3;
use std::f32::consts::{PI, TAU};

fn build(positions: Vec<Vec3>, normals: Vec<Vec3>, indices: Vec<[u32; 3]>) -> Mesh {
    Mesh::new(positions, indices, Some(normals), None).expect("procedural meshes are valid by construction")
}

/// A latitude-longitude sphere centred at the origin: `segments` around the
/// y axis, `rings` latitude bands, `2 segments (rings - 1)` triangles.
pub fn uv_sphere(radius: f32, segments: u32, rings: u32) -> Result<Mesh, String> {
    if segments < 3 || rings < 2 {
        return Err(format!("a sphere needs segments >= 3 and rings >= 2, got {segments} and {rings}"));
    }
    check_size("radius", radius)?;
    let mut p = vec![Vec3::Y * radius];
    let mut n = vec![Vec3::Y];
    for r in 1..rings {
        let theta = PI * r as f32 / rings as f32;
        for s in 0..segments {
            let phi = TAU * s as f32 / segments as f32;
            let d = Vec3::new(theta.sin() * phi.sin(), theta.cos(), theta.sin() * phi.cos());
            p.push(d * radius);
            n.push(d);
        }
    }
    p.push(-Vec3::Y * radius);
    n.push(-Vec3::Y);
    let ring = |r: u32, s: u32| 1 + (r - 1) * segments + s % segments;
    let bottom = p.len() as u32 - 1;
    let mut t = Vec::with_capacity((2 * segments * (rings - 1)) as usize);
    for s in 0..segments {
        t.push([0, ring(1, s), ring(1, s + 1)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            let (a, b, c, d) = (ring(r, s), ring(r + 1, s), ring(r + 1, s + 1), ring(r, s + 1));
            t.push([a, b, c]);
            t.push([a, c, d]);
        }
    }
    for s in 0..segments {
        t.push([bottom, ring(rings - 1, s + 1), ring(rings - 1, s)]);
    }
    Ok(build(p, n, t))
}

/// A torus around the y axis: tube centre radius `major`, tube radius `minor`.
pub fn torus(major: f32, minor: f32, major_segments: u32, minor_segments: u32) -> Result<Mesh, String> {
    if major_segments < 3 || minor_segments < 3 {
        return Err(format!("a torus needs at least 3 segments each way, got {major_segments} and {minor_segments}"));
    }
    check_size("major radius", major)?;
    check_size("minor radius", minor)?;
    let (mut p, mut n) = (Vec::new(), Vec::new());
    for i in 0..major_segments {
        let u = TAU * i as f32 / major_segments as f32;
        let centre = Vec3::new(u.sin(), 0.0, u.cos());
        for j in 0..minor_segments {
            let v = TAU * j as f32 / minor_segments as f32;
            let d = centre * v.cos() + Vec3::Y * v.sin();
            p.push(centre * major + d * minor);
            n.push(d);
        }
    }
    let at = |i: u32, j: u32| (i % major_segments) * minor_segments + j % minor_segments;
    let mut t = Vec::new();
    for i in 0..major_segments {
        for j in 0..minor_segments {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            t.push([a, b, c]);
            t.push([a, c, d]);
        }
    }
    Ok(build(p, n, t))
}

/// An axis-aligned cube of edge `size` centred at the origin, 24 vertices so
/// that each face is flat.
pub fn cube(size: f32) -> Result<Mesh, String> {
    check_size("size", size)?;
    let h = size * 0.5;
    let (mut p, mut n, mut t) = (Vec::new(), Vec::new(), Vec::new());
    for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
        for sign in [1.0f32, -1.0] {
            let normal = axis * sign;
            // Two tangents with u x v = normal, so the quad is counter-clockwise from outside.
            let u = normal.any_orthonormal_vector();
            let v = normal.cross(u);
            let base = p.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                p.push((normal + u * a + v * b) * h);
                n.push(normal);
            }
            t.push([base, base + 1, base + 2]);
            t.push([base, base + 2, base + 3]);
        }
    }
    Ok(build(p, n, t))
}

/// A square in the xz plane facing +y, `size` wide, split into `divisions`^2 quads.
pub fn plane(size: f32, divisions: u32) -> Result<Mesh, String> {
    check_size("size", size)?;
    if divisions == 0 {
        return Err("a plane needs at least one division".into());
    }
    let k = divisions + 1;
    let mut p = Vec::new();
    for j in 0..k {
        for i in 0..k {
            let x = (i as f32 / divisions as f32 - 0.5) * size;
            let z = (j as f32 / divisions as f32 - 0.5) * size;
            p.push(Vec3::new(x, 0.0, z));
        }
    }
    let n = vec![Vec3::Y; p.len()];
    let mut t = Vec::new();
    for j in 0..divisions {
        for i in 0..divisions {
            let a = j * k + i;
            t.push([a, a + k, a + k + 1]);
            t.push([a, a + k + 1, a + 1]);
        }
    }
    Ok(build(p, n, t))
}

fn check_size(what: &str, v: f32) -> Result<(), String> {
    if v.is_finite() && v > 0.0 && v <= crate::mesh::MAX_COORDINATE {
        Ok(())
    } else {
        Err(format!("{what} must be positive and finite, got {v}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::normals::face_normal;

    /// Every face's geometric normal agrees with its vertex normals: CCW from outside.
    fn outward(m: &Mesh) -> bool {
        m.indices.iter().all(|t| {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            let n = t.iter().map(|&i| m.normals[i as usize]).sum::<Vec3>();
            face_normal(a, b, c).is_some_and(|f| f.dot(n) > 0.0)
        })
    }

    #[test]
    fn triangle_counts_and_winding() {
        let s = uv_sphere(1.0, 32, 16).unwrap();
        assert_eq!(s.indices.len(), 960);
        assert!(outward(&s));
        assert_eq!(uv_sphere(1.0, 128, 80).unwrap().indices.len(), 20_224);
        let t = torus(1.0, 0.3, 24, 12).unwrap();
        assert_eq!(t.indices.len(), 2 * 24 * 12);
        assert!(outward(&t));
        let c = cube(2.0).unwrap();
        assert_eq!(c.indices.len(), 12);
        assert!(outward(&c));
        assert!(outward(&plane(1.0, 4).unwrap()));
    }
}
