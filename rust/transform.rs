//! Instance transforms: a 4x4 model matrix that places a mesh in the world
//! without copying its vertex data into the scene. Positions go through the
//! matrix, normals through the inverse transpose of its 3x3 part (so they stay
//! perpendicular to the surface under non-uniform scale), both in f64 and
//! rounded to f32, as if the mesh's vertices had been transformed beforehand.
//! A matrix with a negative determinant (a mirror) reverses the winding, so
//! that front faces stay front faces (glTF's rule).

use crate::mesh::{sphere_of, Mesh, MAX_COORDINATE};
use crate::normals::usable;
use crate::vertex::PARALLEL_MIN;
use glam::{DMat3, DMat4, DVec4, Vec3};
use rayon::prelude::*;
use std::borrow::Cow;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    matrix: DMat4,
    /// The inverse transpose of the 3x3 part: the normals' matrix.
    normal: DMat3,
}

impl Default for Transform {
    fn default() -> Self {
        Transform::IDENTITY
    }
}

impl Transform {
    pub const IDENTITY: Transform = Transform { matrix: DMat4::IDENTITY, normal: DMat3::IDENTITY };

    /// A validated model matrix: finite, affine (last row 0, 0, 0, 1) and invertible.
    pub fn new(matrix: DMat4) -> Result<Transform, String> {
        if !matrix.is_finite() {
            return Err("transform must be finite".into());
        }
        if matrix.row(3) != DVec4::new(0.0, 0.0, 0.0, 1.0) {
            return Err(format!("transform must be affine (last row 0, 0, 0, 1), got last row {:?}", matrix.row(3).to_array()));
        }
        let linear = DMat3::from_mat4(matrix);
        let det = linear.determinant();
        // Relative to the scale of the matrix, so that a tiny but regular scale is accepted.
        let scale = linear.x_axis.length() * linear.y_axis.length() * linear.z_axis.length();
        if det.abs() <= 1e-12 * scale {
            return Err("transform must be invertible (its 3x3 part has zero determinant)".into());
        }
        Ok(Transform { matrix, normal: linear.inverse().transpose() })
    }

    pub fn matrix(&self) -> DMat4 {
        self.matrix
    }

    pub fn is_identity(&self) -> bool {
        self.matrix == DMat4::IDENTITY
    }

    /// A mirror: the winding of its triangles is reversed.
    pub fn is_mirror(&self) -> bool {
        DMat3::from_mat4(self.matrix).determinant() < 0.0
    }

    pub fn point(&self, p: Vec3) -> Vec3 {
        self.matrix.transform_point3(p.as_dvec3()).as_vec3()
    }

    /// A unit normal transformed; ZERO (the face-normal marker) stays ZERO.
    pub fn normal(&self, n: Vec3) -> Vec3 {
        if n == Vec3::ZERO {
            return n;
        }
        usable((self.normal * n.as_dvec3()).as_vec3())
    }
}

/// A mesh's vertices in world space under a transform: borrowed from the
/// mesh where the transform is the identity, computed once per render otherwise.
pub struct Posed<'a> {
    pub positions: Cow<'a, [Vec3]>,
    pub normals: Cow<'a, [Vec3]>,
    /// (centre, radius) of the sphere around the used world positions.
    pub sphere: (Vec3, f32),
    pub mirror: bool,
}

fn map_all(v: &[Vec3], f: impl Fn(Vec3) -> Vec3 + Sync) -> Vec<Vec3> {
    if v.len() >= PARALLEL_MIN {
        v.par_iter().map(|&p| f(p)).collect()
    } else {
        v.iter().map(|&p| f(p)).collect()
    }
}

/// Place `mesh` in the world with `t`. Fails where a transformed position
/// leaves the coordinate range meshes are held to.
pub fn pose<'a>(mesh: &'a Mesh, t: &Transform) -> Result<Posed<'a>, String> {
    if t.is_identity() {
        return Ok(Posed { positions: Cow::Borrowed(&mesh.positions), normals: Cow::Borrowed(&mesh.normals), sphere: mesh.bounding_sphere(), mirror: false });
    }
    let positions = map_all(&mesh.positions, |p| t.point(p));
    if positions.iter().any(|p| !p.is_finite() || p.abs().max_element() > MAX_COORDINATE) {
        return Err(format!("the transform moves the mesh beyond coordinates of +-{MAX_COORDINATE:e}"));
    }
    let normals = map_all(&mesh.normals, |n| t.normal(n));
    let sphere = sphere_of(&positions, &mesh.indices);
    Ok(Posed { positions: Cow::Owned(positions), normals: Cow::Owned(normals), sphere, mirror: t.is_mirror() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn rejects_non_affine_singular_and_non_finite_matrices() {
        assert!(Transform::new(DMat4::from_scale(DVec3::new(1.0, 0.0, 1.0))).is_err());
        let mut m = DMat4::IDENTITY;
        m.w_axis.x = f64::NAN;
        assert!(Transform::new(m).is_err());
        let mut m = DMat4::IDENTITY;
        m.x_axis.w = 1.0;
        assert!(Transform::new(m).unwrap_err().contains("affine"));
        assert!(Transform::new(DMat4::from_scale(DVec3::splat(1e-6))).is_ok());
    }

    #[test]
    fn normals_stay_perpendicular_under_non_uniform_scale() {
        let t = Transform::new(DMat4::from_scale(DVec3::new(4.0, 1.0, 1.0))).unwrap();
        // The plane x + y = 0 has normal (1, 1, 0)/sqrt 2; scaled, it is x/4 + y = 0.
        let n = t.normal(Vec3::new(1.0, 1.0, 0.0).normalize());
        let tangent = t.point(Vec3::new(1.0, -1.0, 0.0)) - t.point(Vec3::ZERO);
        assert!(n.dot(tangent).abs() < 1e-6 && (n.length() - 1.0).abs() < 1e-6, "{n:?}");
        assert_eq!(t.normal(Vec3::ZERO), Vec3::ZERO);
    }

    #[test]
    fn posed_sphere_follows_the_transform() {
        let mesh = crate::shapes::cube(2.0).unwrap();
        let t = Transform::new(DMat4::from_translation(DVec3::new(5.0, 0.0, 0.0)) * DMat4::from_scale(DVec3::splat(3.0))).unwrap();
        let posed = pose(&mesh, &t).unwrap();
        let (c, r) = posed.sphere;
        assert!((c - Vec3::new(5.0, 0.0, 0.0)).length() < 1e-5 && (r - 3.0 * 3f32.sqrt()).abs() < 1e-5, "{c:?} {r}");
        assert!(!posed.mirror && pose(&mesh, &Transform::new(DMat4::from_scale(DVec3::new(-1.0, 1.0, 1.0))).unwrap()).unwrap().mirror);
        assert!(matches!(pose(&mesh, &Transform::IDENTITY).unwrap().positions, Cow::Borrowed(_)));
    }
}
