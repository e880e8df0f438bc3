//! Cameras: a look-at pose and a perspective or orthographic projection, as
//! OpenGL's gluLookAt, gluPerspective and glOrtho build them (SPEC.md
//! 'Conventions': right-handed, the camera looks down its -z axis). The
//! matrices are built in f64 so that window positions, which are snapped to
//! 1/256 pixel, do not depend on float rounding in the transform.

use glam::{DMat4, DVec3, DVec4, Vec3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Vertical field of view in degrees, in (0, 180).
    Perspective { fov_y: f64 },
    /// Height of the view volume in world units (width follows the aspect).
    Orthographic { height: f64 },
}

fn check_fov(fov_y: f64) -> Result<(), String> {
    if fov_y > 0.0 && fov_y < 180.0 {
        Ok(())
    } else {
        Err(format!("field of view must be in (0, 180) degrees, got {fov_y}"))
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: DVec3,
    pub target: DVec3,
    pub up: DVec3,
    pub projection: Projection,
    pub near: f64,
    pub far: f64,
}

/// The direction new cameras look from when `fit` picks it: in front, a
/// little to the right and above, as a product shot is framed.
pub const DEFAULT_VIEW_DIRECTION: Vec3 = Vec3::new(0.45, 0.35, 1.0);

impl Camera {
    /// A validated camera: finite parameters, eye != target, up not parallel
    /// to the view direction, 0 < near < far (orthographic: near < far).
    pub fn new(eye: DVec3, target: DVec3, up: DVec3, projection: Projection, near: f64, far: f64) -> Result<Camera, String> {
        if !(eye.is_finite() && target.is_finite() && up.is_finite() && near.is_finite() && far.is_finite()) {
            return Err("camera parameters must be finite".into());
        }
        let forward = (target - eye).try_normalize().ok_or("camera eye and target must differ")?;
        let up_n = up.try_normalize().ok_or("camera up vector must not be zero")?;
        if forward.cross(up_n).length() < 1e-6 {
            return Err("camera up vector must not be parallel to the view direction".into());
        }
        match projection {
            Projection::Perspective { fov_y } => {
                check_fov(fov_y)?;
                if near <= 0.0 {
                    return Err(format!("perspective near plane must be > 0, got {near}"));
                }
            }
            Projection::Orthographic { height } => {
                if !(height > 0.0 && height.is_finite()) {
                    return Err(format!("orthographic height must be > 0, got {height}"));
                }
            }
        }
        if near >= far {
            return Err(format!("near plane ({near}) must be closer than far plane ({far})"));
        }
        Ok(Camera { eye, target, up, projection, near, far })
    }

    /// Frame a bounding sphere (`centre`, `radius`) from `direction` (towards
    /// the viewer) so that it fills the smaller of the two fields of view,
    /// with `margin` (>= 1) of slack around it.
    pub fn fit(centre: Vec3, radius: f32, direction: Vec3, projection: Projection, aspect: f64, margin: f64) -> Result<Camera, String> {
        if let Projection::Perspective { fov_y } = projection {
            // Checked here too: the distance below divides by the half angle's sine.
            check_fov(fov_y)?;
        }
        let c = centre.as_dvec3();
        let r = (radius as f64).max(1e-9) * margin;
        let dir = direction.as_dvec3().try_normalize().ok_or("fit direction must not be zero")?;
        let up = if dir.cross(DVec3::Y).length() < 1e-6 { DVec3::Z } else { DVec3::Y };
        let (projection, dist) = match projection {
            Projection::Perspective { fov_y } => {
                let half_y = (fov_y.to_radians() * 0.5).tan();
                let half = half_y.min(half_y * aspect).atan();
                (projection, r / half.sin())
            }
            Projection::Orthographic { .. } => (Projection::Orthographic { height: 2.0 * r / aspect.min(1.0) }, 3.0 * r),
        };
        let near = match projection {
            Projection::Perspective { .. } => ((dist - r) * 0.5).max(dist * 1e-4),
            Projection::Orthographic { .. } => 0.0,
        };
        Camera::new(c + dir * dist, c, up, projection, near, dist + 2.0 * r)
    }

    /// The world-to-view matrix (gluLookAt).
    pub fn view(&self) -> DMat4 {
        DMat4::look_at_rh(self.eye, self.target, self.up)
    }

    /// The view-to-clip matrix for an image of `aspect` = width / height.
    pub fn projection_matrix(&self, aspect: f64) -> DMat4 {
        let (n, f) = (self.near, self.far);
        match self.projection {
            // gluPerspective: the same matrix as glam's perspective_rh_gl, written
            // out so that the reference can follow it term by term.
            Projection::Perspective { fov_y } => {
                let fy = 1.0 / (fov_y.to_radians() * 0.5).tan();
                DMat4::from_cols(
                    DVec4::new(fy / aspect, 0.0, 0.0, 0.0),
                    DVec4::new(0.0, fy, 0.0, 0.0),
                    DVec4::new(0.0, 0.0, (f + n) / (n - f), -1.0),
                    DVec4::new(0.0, 0.0, 2.0 * f * n / (n - f), 0.0),
                )
            }
            Projection::Orthographic { height } => {
                let hy = height * 0.5;
                let hx = hy * aspect;
                DMat4::from_cols(
                    DVec4::new(1.0 / hx, 0.0, 0.0, 0.0),
                    DVec4::new(0.0, 1.0 / hy, 0.0, 0.0),
                    DVec4::new(0.0, 0.0, -2.0 / (f - n), 0.0),
                    DVec4::new(0.0, 0.0, -(f + n) / (f - n), 1.0),
                )
            }
        }
    }

    /// The camera's +z axis in world space: the direction towards an infinitely distant viewer.
    pub fn back_axis(&self) -> Vec3 {
        (self.eye - self.target).normalize().as_vec3()
    }

    pub fn is_perspective(&self) -> bool {
        matches!(self.projection, Projection::Perspective { .. })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_degenerate_cameras() {
        let p = Projection::Perspective { fov_y: 45.0 };
        assert!(Camera::new(DVec3::ZERO, DVec3::ZERO, DVec3::Y, p, 0.1, 10.0).is_err());
        assert!(Camera::new(DVec3::Z, DVec3::ZERO, DVec3::Z, p, 0.1, 10.0).is_err());
        assert!(Camera::new(DVec3::Z, DVec3::ZERO, DVec3::Y, p, 0.0, 10.0).is_err());
        assert!(Camera::new(DVec3::Z, DVec3::ZERO, DVec3::Y, Projection::Perspective { fov_y: 180.0 }, 0.1, 1.0).is_err());
        assert!(Camera::new(DVec3::new(f64::NAN, 0.0, 0.0), DVec3::ZERO, DVec3::Y, p, 0.1, 10.0).is_err());
    }

    #[test]
    fn perspective_maps_near_and_far_to_minus_one_and_one() {
        let c = Camera::new(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, DVec3::Y, Projection::Perspective { fov_y: 60.0 }, 1.0, 9.0).unwrap();
        let m = c.projection_matrix(1.0) * c.view();
        let near = m * DVec4::new(0.0, 0.0, 4.0, 1.0);
        let far = m * DVec4::new(0.0, 0.0, -4.0, 1.0);
        assert!((near.z / near.w + 1.0).abs() < 1e-12);
        assert!((far.z / far.w - 1.0).abs() < 1e-12);
        assert!(c.projection_matrix(1.0).abs_diff_eq(DMat4::perspective_rh_gl(60f64.to_radians(), 1.0, 1.0, 9.0), 1e-12));
    }

    #[test]
    fn fit_contains_the_sphere() {
        let c = Camera::fit(Vec3::new(1.0, 2.0, 3.0), 2.0, DEFAULT_VIEW_DIRECTION, Projection::Perspective { fov_y: 40.0 }, 1.5, 1.0).unwrap();
        let d = (c.eye - c.target).length();
        // The sphere's tangent cone from the eye has half angle asin(r / d) = the vertical half fov.
        assert!(((2.0 / d).asin() - 20f64.to_radians()).abs() < 1e-9);
        assert!(c.near < d - 2.0 && c.far > d + 2.0);
    }
}
