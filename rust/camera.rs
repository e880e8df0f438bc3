//! Cameras: a look-at pose and a perspective or orthographic projection, as
//! OpenGL's gluLookAt, gluPerspective and glOrtho build them (SPEC.md
//! 'Conventions': right-handed, the camera looks down its -z axis). The
//! matrices are built in f64 so that window positions, which are snapped to
//! 1/256 pixel, do not depend on float rounding in the transform.

use glam::{DMat3, DMat4, DVec3, DVec4, Vec3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Vertical field of view in degrees, in (0, 180).
    Perspective { fov_y: f64 },
    /// Height of the view volume in world units (width follows the aspect).
    Orthographic { height: f64 },
    /// A given view-to-clip matrix in OpenGL's convention (clip volume
    /// -w..w on every axis), used as it is at any image size: a perspective
    /// one (last row 0, 0, -1, 0), such as glFrustum's or one from pinhole
    /// intrinsics, or an affine one (last row 0, 0, 0, 1), such as glOrtho's.
    Matrix(DMat4),
}

const PERSPECTIVE_ROW: DVec4 = DVec4::new(0.0, 0.0, -1.0, 0.0);
const AFFINE_ROW: DVec4 = DVec4::new(0.0, 0.0, 0.0, 1.0);

/// The near and far distances a projection matrix maps to z_ndc = -1 and 1.
fn near_far_of(m: &DMat4) -> Result<(f64, f64), String> {
    if !m.is_finite() {
        return Err("projection matrix must be finite".into());
    }
    let (a, b) = (m.z_axis.z, m.w_axis.z);
    let row = m.row(3);
    if m.row(2).x != 0.0 || m.row(2).y != 0.0 {
        return Err("projection matrix's third row must be 0, 0, A, B (depth may not depend on x or y)".into());
    }
    if row == PERSPECTIVE_ROW {
        Ok((b / (a - 1.0), b / (a + 1.0)))
    } else if row == AFFINE_ROW {
        Ok(((b + 1.0) / a, (b - 1.0) / a))
    } else {
        Err(format!("projection matrix's last row must be 0, 0, -1, 0 (perspective) or 0, 0, 0, 1 (orthographic), got {:?}", row.to_array()))
    }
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
            Projection::Matrix(m) => {
                near_far_of(&m)?;
                if m.row(3) == PERSPECTIVE_ROW && near <= 0.0 {
                    return Err(format!("perspective near plane must be > 0, got {near}"));
                }
                if m.x_axis.x == 0.0 || m.y_axis.y == 0.0 {
                    return Err("projection matrix must not collapse x or y (zero on its diagonal)".into());
                }
            }
        }
        if near >= far {
            return Err(format!("near plane ({near}) must be closer than far plane ({far})"));
        }
        Ok(Camera { eye, target, up, projection, near, far })
    }

    /// A camera from a world-to-view matrix (a rotation and a translation, the
    /// camera looking down its -z axis, as gluLookAt builds it) and a
    /// view-to-clip matrix (OpenGL's convention); near and far are the
    /// projection's own.
    pub fn from_matrices(view: DMat4, projection: DMat4) -> Result<Camera, String> {
        if !view.is_finite() {
            return Err("view matrix must be finite".into());
        }
        let r = DMat3::from_mat4(view);
        if view.row(3) != AFFINE_ROW || !(r.transpose() * r).abs_diff_eq(DMat3::IDENTITY, 1e-9) || r.determinant() < 0.0 {
            return Err("view matrix must be a rotation and a translation (put scale or mirroring in the model transform)".into());
        }
        let eye = -(r.transpose() * view.w_axis.truncate());
        let (up, back) = (r.row(1), r.row(2));
        let (near, far) = near_far_of(&projection)?;
        Camera::new(eye, eye - back, up, Projection::Matrix(projection), near, far)
    }

    /// A camera from pinhole intrinsics in OpenCV's convention: focal lengths
    /// `fx`, `fy` and principal point `cx`, `cy` in pixels (pixel (0, 0)'s
    /// centre at (0, 0)) for a `width` x `height` image, and the world-to-camera
    /// matrix `extrinsics` in OpenCV's camera axes (+x right, +y down, +z forward).
    #[allow(clippy::too_many_arguments)]
    pub fn from_intrinsics(fx: f64, fy: f64, cx: f64, cy: f64, width: f64, height: f64, near: f64, far: f64, extrinsics: DMat4) -> Result<Camera, String> {
        if ![fx, fy, cx, cy, width, height, near, far].iter().all(|v| v.is_finite()) || fx <= 0.0 || fy <= 0.0 || width <= 0.0 || height <= 0.0 {
            return Err(format!("intrinsics must be finite with fx, fy, width, height > 0, got fx={fx}, fy={fy}, width={width}, height={height}"));
        }
        if !(near > 0.0 && near < far) {
            return Err(format!("intrinsics need 0 < near < far, got near={near}, far={far}"));
        }
        // OpenCV's camera axes to OpenGL's: y and z turn round.
        let flip = DMat4::from_diagonal(DVec4::new(1.0, -1.0, -1.0, 1.0));
        // u + 1/2 = (x_ndc + 1) W / 2 with u = fx X / Z + cx, and likewise v down the rows.
        let projection = DMat4::from_cols(
            DVec4::new(2.0 * fx / width, 0.0, 0.0, 0.0),
            DVec4::new(0.0, 2.0 * fy / height, 0.0, 0.0),
            DVec4::new(1.0 - (2.0 * cx + 1.0) / width, (2.0 * cy + 1.0) / height - 1.0, (far + near) / (near - far), -1.0),
            DVec4::new(0.0, 0.0, 2.0 * far * near / (near - far), 0.0),
        );
        Camera::from_matrices(flip * extrinsics, projection)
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
            Projection::Matrix(_) => return Err("fit needs a field of view or an orthographic projection, not a projection matrix".into()),
            Projection::Perspective { fov_y } => {
                let half_y = (fov_y.to_radians() * 0.5).tan();
                let half = half_y.min(half_y * aspect).atan();
                (projection, r / half.sin())
            }
            Projection::Orthographic { .. } => (Projection::Orthographic { height: 2.0 * r / aspect.min(1.0) }, 3.0 * r),
        };
        let near = if projection_is_perspective(&projection) { ((dist - r) * 0.5).max(dist * 1e-4) } else { 0.0 };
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
            Projection::Matrix(m) => m,
        }
    }

    /// The camera's +z axis in world space: the direction towards an infinitely distant viewer.
    pub fn back_axis(&self) -> Vec3 {
        (self.eye - self.target).normalize().as_vec3()
    }

    pub fn is_perspective(&self) -> bool {
        projection_is_perspective(&self.projection)
    }
}

fn projection_is_perspective(p: &Projection) -> bool {
    match p {
        Projection::Perspective { .. } => true,
        Projection::Orthographic { .. } => false,
        Projection::Matrix(m) => m.row(3) == PERSPECTIVE_ROW,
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
    fn matrices_round_trip() {
        let c = Camera::new(DVec3::new(1.0, 2.0, 5.0), DVec3::new(0.2, -0.1, 0.0), DVec3::Y, Projection::Perspective { fov_y: 50.0 }, 0.5, 20.0).unwrap();
        let m = Camera::from_matrices(c.view(), c.projection_matrix(1.5)).unwrap();
        assert!(m.view().abs_diff_eq(c.view(), 1e-12) && m.projection_matrix(3.0) == c.projection_matrix(1.5));
        assert!((m.near - 0.5).abs() < 1e-12 && (m.far - 20.0).abs() < 1e-9 && m.is_perspective());
        let o = Camera::new(DVec3::Z * 4.0, DVec3::ZERO, DVec3::Y, Projection::Orthographic { height: 3.0 }, 1.0, 9.0).unwrap();
        let m = Camera::from_matrices(o.view(), o.projection_matrix(1.0)).unwrap();
        assert!(!m.is_perspective() && (m.near - 1.0).abs() < 1e-12 && (m.far - 9.0).abs() < 1e-12);
        assert!(Camera::from_matrices(DMat4::from_scale(DVec3::splat(2.0)), c.projection_matrix(1.0)).is_err());
        assert!(Camera::from_matrices(c.view(), DMat4::IDENTITY * 2.0).is_err());
    }

    #[test]
    fn intrinsics_put_a_point_at_its_pixel() {
        // OpenCV: u = fx X / Z + cx, v = fy Y / Z + cy, camera at the origin looking down +z.
        let (fx, fy, cx, cy, w, h) = (500.0, 520.0, 310.0, 245.0, 640.0, 480.0);
        let c = Camera::from_intrinsics(fx, fy, cx, cy, w, h, 0.1, 100.0, DMat4::IDENTITY).unwrap();
        let p = DVec3::new(0.3, -0.2, 2.5);
        let clip = c.projection_matrix(w / h) * c.view() * p.extend(1.0);
        let (xw, yw) = ((clip.x / clip.w + 1.0) * w / 2.0, (1.0 - clip.y / clip.w) * h / 2.0);
        assert!((xw - 0.5 - (fx * p.x / p.z + cx)).abs() < 1e-9 && (yw - 0.5 - (fy * p.y / p.z + cy)).abs() < 1e-9, "{xw} {yw}");
        assert!((clip.w - 2.5).abs() < 1e-12);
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
