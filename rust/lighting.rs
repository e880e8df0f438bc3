//! The lighting function of SPEC.md 'Lighting', written once and used by every
//! shading mode: per vertex for Gouraud, once per triangle for flat, per pixel
//! for Phong.

use crate::light::{attenuation, spot_factor, Attenuation, Light, LightKind, Material};
use glam::Vec3;

/// Which specular lobe to use (SPEC.md 'Lighting', 'Specular, two models').
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpecularModel {
    /// Halfway vector `H = normalize(V + L)`, `max(N.H, 0)^p` (Direct3D).
    Blinn,
    /// Reflection vector `R = 2 (N.L) N - L`, `max(R.V, 0)^p`.
    Phong,
}

/// Where the viewer vector `V` comes from (D3DRS_LOCALVIEWER).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Viewer {
    /// Local viewer: `V = normalize(C - P)` for the camera position `C`.
    Local(Vec3),
    /// Infinite viewer: `V` is the camera's +z axis (a unit vector) everywhere.
    Infinite(Vec3),
}

impl Viewer {
    /// The unit viewer vector at `p`. At the camera position itself the local
    /// direction is undefined; the camera's axis is not known here, so that
    /// point (never visible: it lies before the near plane) gets +z.
    #[inline]
    pub fn at(&self, p: Vec3) -> Vec3 {
        match *self {
            Viewer::Local(c) => (c - p).try_normalize().unwrap_or(Vec3::Z),
            Viewer::Infinite(v) => v,
        }
    }
}

/// The lights of a scene together with the global ambient `La`.
#[derive(Clone, Debug, Default)]
pub struct Lights {
    pub global_ambient: Vec3,
    pub lights: Vec<Light>,
}

/// SPEC.md's total colour at surface point `p` with unit normal `n` and unit
/// viewer vector `v`:
/// `C = ke + ka La + sum_i A_i S_i (ka La_i + diffuse_i + specular_i)`, unclamped.
pub fn shade_point(material: &Material, lights: &Lights, model: SpecularModel, p: Vec3, n: Vec3, v: Vec3) -> Vec3 {
    let mut c = material.ke + material.ka * lights.global_ambient;
    for light in &lights.lights {
        c += light_contribution(material, light, model, p, n, v);
    }
    // Colours are only checked finite, so products may overflow: saturate at
    // the largest float, so that no later weighting (Gouraud's b_i = 0) can
    // make inf * 0 = NaN.
    c.min(Vec3::splat(f32::MAX))
}

/// One light's `A_i S_i (ka La_i + diffuse_i + specular_i)`.
#[inline]
fn light_contribution(m: &Material, light: &Light, model: SpecularModel, p: Vec3, n: Vec3, v: Vec3) -> Vec3 {
    let ambient = m.ka * light.ambient;
    // (L, A*S); L = None where the light sits on the point (SPEC.md: d = 0).
    let (l, factor) = match &light.kind {
        LightKind::Directional { direction } => (Some(-*direction), 1.0),
        LightKind::Point { position, attenuation: att, range } => {
            let (l, d) = towards(*position, p);
            (l, attenuated(att, *range, d))
        }
        LightKind::Spot { position, direction, cos_inner, cos_outer, falloff, attenuation: att, range, .. } => {
            let (l, d) = towards(*position, p);
            let a = attenuated(att, *range, d);
            // At d = 0 the cone is undefined; the ambient term alone is kept, unshaped.
            let s = l.map_or(1.0, |l| spot_factor((-l).dot(*direction), *cos_inner, *cos_outer, *falloff));
            (l, a * s)
        }
    };
    if factor == 0.0 {
        return Vec3::ZERO;
    }
    let Some(l) = l else { return factor * ambient };
    let n_dot_l = n.dot(l);
    if n_dot_l <= 0.0 {
        return factor * ambient;
    }
    let diffuse = m.kd * light.diffuse * n_dot_l;
    if m.ks == Vec3::ZERO {
        // Model no more than the material needs: no lobe where nothing reflects it.
        return factor * (ambient + diffuse);
    }
    let lobe = match model {
        SpecularModel::Blinn => (v + l).try_normalize().map_or(0.0, |h| n.dot(h)),
        SpecularModel::Phong => (2.0 * n_dot_l * n - l).dot(v),
    };
    // The lobe first: where it is 0, an overflowing ks Ls must give 0, not inf * 0.
    let specular = m.ks * (light.specular * lobe.max(0.0).powf(m.shininess));
    factor * (ambient + diffuse + specular)
}

/// The attenuation at distance `d` (at least 1e-6, SPEC.md), with no
/// arithmetic where the light does not attenuate (1, 0, 0) and has no range.
#[inline]
fn attenuated(att: &Attenuation, range: f32, d: f32) -> f32 {
    if *att == Attenuation::NONE && range == f32::INFINITY {
        1.0
    } else {
        attenuation(att, range, d.max(1e-6))
    }
}

/// Unit vector from `p` towards `position` and the distance; no direction where they coincide.
#[inline]
fn towards(position: Vec3, p: Vec3) -> (Option<Vec3>, f32) {
    let to = position - p;
    let d = to.length();
    if d > 0.0 {
        (Some(to / d), d)
    } else {
        (None, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::{Attenuation, LightColours};

    fn white() -> LightColours {
        LightColours { ambient: Vec3::ZERO, diffuse: Vec3::ONE, specular: Vec3::ONE }
    }

    fn mat(kd: f32, ks: f32, p: f32) -> Material {
        Material::new("m", Vec3::ZERO, Vec3::splat(kd), Vec3::splat(ks), Vec3::ZERO, p).unwrap()
    }

    fn close(a: Vec3, b: f32, tol: f32) -> bool {
        (a - Vec3::splat(b)).abs().max_element() < tol
    }

    #[test]
    fn directional_lambert_and_blinn_by_hand() {
        // Light travels along -y rotated 60 deg from the normal: N.L = cos 60 = 0.5.
        let l = Vec3::new(60f32.to_radians().sin(), 60f32.to_radians().cos(), 0.0);
        let lights = Lights { global_ambient: Vec3::ZERO, lights: vec![Light::directional(-l, white()).unwrap()] };
        let n = Vec3::Y;
        let v = Vec3::Y;
        let c = shade_point(&mat(0.8, 0.0, 1.0), &lights, SpecularModel::Blinn, Vec3::ZERO, n, v);
        assert!(close(c, 0.8 * 0.5, 1e-6), "{c}");
        // Blinn: H bisects 0 and 60 deg, N.H = cos 30; p = 4.
        let c = shade_point(&mat(0.0, 1.0, 4.0), &lights, SpecularModel::Blinn, Vec3::ZERO, n, v);
        assert!(close(c, 30f32.to_radians().cos().powi(4), 1e-6), "{c}");
        // Phong: R is at -60 deg, R.V = cos 60 = 0.5; p = 4.
        let c = shade_point(&mat(0.0, 1.0, 4.0), &lights, SpecularModel::Phong, Vec3::ZERO, n, v);
        assert!(close(c, 0.0625, 1e-6), "{c}");
    }

    #[test]
    fn point_light_attenuates_and_specular_needs_n_dot_l_positive() {
        let att = Attenuation::new(1.0, 0.0, 1.0).unwrap();
        let lights = Lights {
            global_ambient: Vec3::splat(0.5),
            lights: vec![Light::point(Vec3::new(0.0, 2.0, 0.0), att, None, white()).unwrap()],
        };
        let m = Material::new("m", Vec3::splat(0.2), Vec3::splat(1.0), Vec3::splat(1.0), Vec3::splat(0.1), 10.0).unwrap();
        // Straight below the light at distance 2: A = 1/5, N.L = 1, N.H = 1.
        let c = shade_point(&m, &lights, SpecularModel::Blinn, Vec3::ZERO, Vec3::Y, Vec3::Y);
        assert!(close(c, 0.1 + 0.1 + 0.2 * 2.0, 1e-6), "{c}");
        // Facing away: ambient and emission only, no specular.
        let c = shade_point(&m, &lights, SpecularModel::Blinn, Vec3::ZERO, -Vec3::Y, Vec3::Y);
        assert!(close(c, 0.2, 1e-6), "{c}");
    }

    #[test]
    fn spot_light_factor_and_light_on_the_surface() {
        let colours = LightColours { ambient: Vec3::splat(0.5), diffuse: Vec3::ONE, specular: Vec3::ZERO };
        let spot = Light::spot(Vec3::new(0.0, 1.0, 0.0), -Vec3::Y, 60.0, 90.0, 1.0, Attenuation::NONE, None, colours).unwrap();
        let lights = Lights { global_ambient: Vec3::ZERO, lights: vec![spot] };
        let m = Material::new("m", Vec3::ONE, Vec3::ONE, Vec3::ZERO, Vec3::ZERO, 1.0).unwrap();
        // 37.5 deg off the axis: between the 30 and 45 deg half angles, on the ramp.
        let angle = 37.5f32.to_radians();
        let p = Vec3::new(angle.tan(), 0.0, 0.0);
        let rho = angle.cos();
        let (ci, co) = (30f32.to_radians().cos(), 45f32.to_radians().cos());
        let s = (rho - co) / (ci - co);
        let c = shade_point(&m, &lights, SpecularModel::Blinn, p, Vec3::Y, Vec3::Y);
        assert!(close(c, s * (0.5 + rho), 1e-5), "{c} vs {}", s * (0.5 + rho));
        // Outside the outer cone: nothing, not even the light's ambient.
        let c = shade_point(&m, &lights, SpecularModel::Blinn, Vec3::new(2.0, 0.0, 0.0), Vec3::Y, Vec3::Y);
        assert!(close(c, 0.0, 1e-7), "{c}");
        // The light on the surface point: ambient only, attenuated at d = 1e-6.
        let c = shade_point(&m, &lights, SpecularModel::Blinn, Vec3::new(0.0, 1.0, 0.0), Vec3::Y, Vec3::Y);
        assert!(close(c, 0.5, 1e-6), "{c}");
    }

    #[test]
    fn glossiness_zero_and_huge_are_finite() {
        let lights = Lights { global_ambient: Vec3::ZERO, lights: vec![Light::directional(-Vec3::Y, white()).unwrap()] };
        let v = Vec3::new(1.0, 1.0, 0.0).normalize();
        let c0 = shade_point(&mat(0.0, 1.0, 0.0), &lights, SpecularModel::Blinn, Vec3::ZERO, Vec3::Y, v);
        assert!(close(c0, 1.0, 1e-6), "p = 0 gives a constant specular: {c0}");
        let c = shade_point(&mat(0.0, 1.0, 1e4), &lights, SpecularModel::Phong, Vec3::ZERO, Vec3::Y, v);
        assert!(c.is_finite() && close(c, 0.0, 1e-6), "{c}");
    }
}
