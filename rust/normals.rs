//! Vertex normals (SPEC.md 'Shading modes', 'Vertex normals'): the average of
//! the adjacent face normals over all faces that share a *position* (not a
//! vertex index, so loaders' duplicates at texture seams do not crease),
//! weighted by the corner angle (Thuermer and Wuethrich), so the result does
//! not depend on how a flat region happens to be triangulated. Optionally
//! split where neighbouring faces meet at more than a crease angle.

use glam::{DVec3, Vec3};
use std::collections::HashMap;

/// Unit geometric normal of a counter-clockwise triangle, or None where it
/// has zero area (computed in f64 so that tiny but valid triangles survive).
pub fn face_normal(p0: Vec3, p1: Vec3, p2: Vec3) -> Option<Vec3> {
    face_cross(p0, p1, p2).map(unit_face)
}

/// `face_normal` before it is normalised: the cross product `(p1 - p0) x
/// (p2 - p0)` in f64, None where its length is zero or not finite. Its
/// squared length decides as the length would (the square root of a
/// positive finite number is positive and finite), with no square root:
/// setup tests every triangle, and untextured Gouraud reads few unit normals.
#[inline(always)]
pub fn face_cross(p0: Vec3, p1: Vec3, p2: Vec3) -> Option<DVec3> {
    let (a, b, c) = (p0.as_dvec3(), p1.as_dvec3(), p2.as_dvec3());
    let n = (b - a).cross(c - a);
    let len2 = n.length_squared();
    (len2 > 0.0 && len2.is_finite()).then_some(n)
}

/// The unit normal of `face_cross`'s product `n`.
#[inline(always)]
pub fn unit_face(n: DVec3) -> Vec3 {
    (n / n.length()).as_vec3()
}

/// A normal that shading may use as it is: finite and of unit length, or
/// `Vec3::ZERO`, which means 'fall back to the face normal' (SPEC.md).
pub fn usable(n: Vec3) -> Vec3 {
    // In f64, so that tiny (1e-30) and huge (3e38) normals keep their
    // direction instead of under- or overflowing in the squared length.
    let d = n.as_dvec3();
    if d.is_finite() {
        d.try_normalize().map_or(Vec3::ZERO, |u| u.as_vec3())
    } else {
        Vec3::ZERO
    }
}

/// One id per vertex, equal for vertices at the same position (+0.0 == -0.0).
fn position_groups(positions: &[Vec3]) -> (Vec<u32>, usize) {
    let mut ids: HashMap<[u32; 3], u32> = HashMap::with_capacity(positions.len());
    let group = positions
        .iter()
        .map(|p| {
            let key = (*p + Vec3::ZERO).to_array().map(f32::to_bits);
            let next = ids.len() as u32;
            *ids.entry(key).or_insert(next)
        })
        .collect();
    (group, ids.len())
}

/// The corner angles of a triangle, and its unit face normal.
fn corners(p: [DVec3; 3]) -> Option<([f64; 3], DVec3)> {
    let n = (p[1] - p[0]).cross(p[2] - p[0]);
    let len = n.length();
    if !(len > 0.0 && len.is_finite()) {
        return None;
    }
    let angle = |a: DVec3, b: DVec3, c: DVec3| (b - a).normalize().dot((c - a).normalize()).clamp(-1.0, 1.0).acos();
    Some(([angle(p[0], p[1], p[2]), angle(p[1], p[2], p[0]), angle(p[2], p[0], p[1])], n / len))
}

fn triangle_points(positions: &[Vec3], t: &[u32; 3]) -> [DVec3; 3] {
    t.map(|i| positions[i as usize].as_dvec3())
}

/// Angle-weighted vertex normals averaged over shared positions. A vertex
/// whose neighbours cancel (or that only touches zero-area faces) gets
/// `Vec3::ZERO`, the fallback marker.
pub fn vertex_normals(positions: &[Vec3], indices: &[[u32; 3]]) -> Vec<Vec3> {
    let (group, n_groups) = position_groups(positions);
    let mut sum = vec![DVec3::ZERO; n_groups];
    for t in indices {
        if let Some((angles, n)) = corners(triangle_points(positions, t)) {
            for (k, &v) in t.iter().enumerate() {
                sum[group[v as usize] as usize] += angles[k] * n;
            }
        }
    }
    group.iter().map(|&g| usable(sum[g as usize].as_vec3())).collect()
}

/// Vertex normals that do not smooth across edges sharper than `crease_deg`:
/// each corner averages only the faces around its position whose normal is
/// within the crease angle of its own face's. Vertices whose corners end up
/// with different normals are split, so the result is again one normal per
/// vertex: returns (positions, indices, normals).
pub fn crease_split(positions: &[Vec3], indices: &[[u32; 3]], crease_deg: f32) -> (Vec<Vec3>, Vec<[u32; 3]>, Vec<Vec3>) {
    let (group, n_groups) = position_groups(positions);
    let faces: Vec<Option<([f64; 3], DVec3)>> = indices.iter().map(|t| corners(triangle_points(positions, t))).collect();
    // Faces around each position group (compressed adjacency).
    let mut start = vec![0usize; n_groups + 1];
    for t in indices {
        for &v in t {
            start[group[v as usize] as usize + 1] += 1;
        }
    }
    for g in 0..n_groups {
        start[g + 1] += start[g];
    }
    let mut fill = start.clone();
    let mut around = vec![(0u32, 0u8); start[n_groups]];
    for (f, t) in indices.iter().enumerate() {
        for (k, &v) in t.iter().enumerate() {
            let g = group[v as usize] as usize;
            around[fill[g]] = (f as u32, k as u8);
            fill[g] += 1;
        }
    }
    let cos_crease = (crease_deg as f64).to_radians().cos();
    let mut out_pos = Vec::with_capacity(positions.len());
    let mut out_nrm = Vec::with_capacity(positions.len());
    let mut out_idx = indices.to_vec();
    let mut seen: HashMap<(u32, [u32; 3]), u32> = HashMap::new();
    for (f, t) in indices.iter().enumerate() {
        for (k, &v) in t.iter().enumerate() {
            let g = group[v as usize] as usize;
            let normal = match faces[f] {
                None => Vec3::ZERO,
                Some((_, nf)) => {
                    let mut sum = DVec3::ZERO;
                    for &(of, ok) in &around[start[g]..start[g + 1]] {
                        if let Some((angles, n)) = faces[of as usize] {
                            if n.dot(nf) >= cos_crease {
                                sum += angles[ok as usize] * n;
                            }
                        }
                    }
                    usable(sum.as_vec3())
                }
            };
            let key = (v, normal.to_array().map(f32::to_bits));
            let id = *seen.entry(key).or_insert_with(|| {
                out_pos.push(positions[v as usize]);
                out_nrm.push(normal);
                (out_pos.len() - 1) as u32
            });
            out_idx[f][k] = id;
        }
    }
    (out_pos, out_idx, out_nrm)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube as 12 triangles over 8 shared corners.
    fn cube() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let p: Vec<Vec3> = (0..8).map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32)).collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let t = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        (p, t)
    }

    #[test]
    fn cube_corner_normals_point_along_the_diagonal() {
        let (p, t) = cube();
        let n = vertex_normals(&p, &t);
        // Angle weighting: each face contributes 90 deg at a corner however it is split.
        let expect = (p[7] - Vec3::splat(0.5)).normalize();
        assert!((n[7] - expect).length() < 1e-6, "{:?}", n[7]);
    }

    #[test]
    fn duplicated_seam_vertices_do_not_crease() {
        let (mut p, mut t) = cube();
        // Duplicate corner 7 for the +z face only, as a loader does at a uv seam.
        p.push(p[7]);
        for tri in t.iter_mut().skip(2).take(2) {
            for v in tri.iter_mut() {
                if *v == 7 {
                    *v = 8;
                }
            }
        }
        let n = vertex_normals(&p, &t);
        assert_eq!(n[7], n[8]);
    }

    #[test]
    fn crease_split_keeps_cube_faces_flat() {
        let (p, t) = cube();
        let (p2, t2, n2) = crease_split(&p, &t, 30.0);
        assert_eq!(p2.len(), 24);
        for tri in &t2 {
            let f = face_normal(p2[tri[0] as usize], p2[tri[1] as usize], p2[tri[2] as usize]).unwrap();
            for &v in tri {
                assert!((n2[v as usize] - f).length() < 1e-6);
            }
        }
    }

    #[test]
    fn cancelling_normals_fall_back_to_zero_marker() {
        // Two triangles with opposite winding on the same positions.
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y];
        let t = vec![[0, 1, 2], [0, 2, 1]];
        assert!(vertex_normals(&p, &t).iter().all(|n| *n == Vec3::ZERO));
        assert_eq!(usable(Vec3::new(f32::NAN, 0.0, 1.0)), Vec3::ZERO);
    }
}
