//! Materials and lights: the plain data that the lighting equations read
//! (SPEC.md, 'Lighting'), with the two per-light factors that depend only on
//! distance and direction: `attenuation` and `spot_factor`.

use crate::texture::Texture;
use std::sync::Arc;
use crate::refraction::Glass;
use crate::lanes::Real;
use glam::Vec3;

/// Surface reflectances of SPEC.md's total-colour equation.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    /// Ambient reflectance `ka`.
    pub ka: Vec3,
    /// Diffuse (Lambert) reflectance `kd`.
    pub kd: Vec3,
    /// Specular reflectance `ks`.
    pub ks: Vec3,
    /// Emission `ke`, added unlit.
    pub ke: Vec3,
    /// Glossiness `p` of the specular lobe, in [0, inf).
    pub shininess: f32,
    /// Where set, the material is transparent (SPEC.md 'Refraction'): drawn
    /// by the transparent passes, not lit.
    pub glass: Option<Glass>,
    /// A diffuse texture (MTL `map_Kd`): its sample multiplies `kd` and `ka`
    /// on meshes with texture coordinates (texture.rs).
    pub texture: Option<Arc<Texture>>,
}

impl Default for Material {
    /// A neutral grey plastic: ambient tinted like the diffuse colour (as most
    /// MTL exporters write it), a white specular of a quarter strength.
    fn default() -> Self {
        Material {
            name: "default".into(),
            ka: Vec3::splat(0.8),
            kd: Vec3::splat(0.8),
            ks: Vec3::splat(0.25),
            ke: Vec3::ZERO,
            shininess: 32.0,
            glass: None,
            texture: None,
        }
    }
}

fn check_colour(what: &str, c: Vec3) -> Result<(), String> {
    if !c.is_finite() || c.min_element() < 0.0 {
        return Err(format!("{what} must be finite and non-negative, got {:?}", c.to_array()));
    }
    Ok(())
}

fn check_unit_direction(what: &str, d: Vec3) -> Result<Vec3, String> {
    if !d.is_finite() {
        return Err(format!("{what} must be finite, got {:?}", d.to_array()));
    }
    // In f64, so that tiny and huge (but finite, non-zero) directions normalise exactly.
    d.as_dvec3().try_normalize().map(|u| u.as_vec3()).ok_or_else(|| format!("{what} must not be the zero vector"))
}

impl Material {
    /// A validated material: colours finite and non-negative, shininess finite and >= 0.
    pub fn new(name: &str, ka: Vec3, kd: Vec3, ks: Vec3, ke: Vec3, shininess: f32) -> Result<Self, String> {
        check_colour("ka", ka)?;
        check_colour("kd", kd)?;
        check_colour("ks", ks)?;
        check_colour("ke", ke)?;
        if !shininess.is_finite() || shininess < 0.0 {
            return Err(format!("shininess must be finite and >= 0, got {shininess}"));
        }
        Ok(Material { name: name.to_string(), ka, kd, ks, ke, shininess, glass: None, texture: None })
    }

    /// A transparent material: no reflectances of its own, all its colour
    /// comes from the Fresnel split of what its rays see.
    pub fn transparent(name: &str, glass: Glass) -> Self {
        Material { name: name.to_string(), ka: Vec3::ZERO, kd: Vec3::ZERO, ks: Vec3::ZERO, ke: Vec3::ZERO, shininess: 0.0, glass: Some(glass), texture: None }
    }
}

/// Distance attenuation coefficients `(c, l, q)` of `1 / (c + l d + q d^2)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attenuation {
    pub constant: f32,
    pub linear: f32,
    pub quadratic: f32,
}

impl Attenuation {
    pub const NONE: Attenuation = Attenuation { constant: 1.0, linear: 0.0, quadratic: 0.0 };

    /// Validated coefficients: finite, non-negative, not all zero (SPEC.md: invalid input).
    pub fn new(constant: f32, linear: f32, quadratic: f32) -> Result<Self, String> {
        let all = [constant, linear, quadratic];
        if all.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(format!("attenuation (c, l, q) must be finite and non-negative, got {all:?}"));
        }
        if all.iter().all(|v| *v == 0.0) {
            return Err("attenuation (c, l, q) = (0, 0, 0) is invalid: the light would be infinitely bright".into());
        }
        Ok(Attenuation { constant, linear, quadratic })
    }
}

/// The smallest attenuation denominator used: tiny coefficients at a tiny
/// distance would otherwise underflow to 0 and make the light infinite.
pub const MIN_ATTENUATION_DENOMINATOR: f32 = 1e-30;

/// SPEC.md 'Lighting': `A = 1 / (c + l d + q d^2)`, zero beyond the range.
/// `d` is already clamped to at least 1e-6 by the caller where it is zero.
/// Generic over `Real`: one point, or a span's eight (lanes.rs).
#[inline(always)]
pub fn attenuation<T: Real>(att: &Attenuation, range: f32, d: T) -> T {
    let denominator = T::splat(att.constant) + d * (T::splat(att.linear) + d * T::splat(att.quadratic));
    let a = T::splat(1.0) / denominator.max(T::splat(MIN_ATTENUATION_DENOMINATOR));
    T::select(d.gt(T::splat(range)), T::splat(0.0), a)
}

/// SPEC.md 'Lighting', Direct3D's spotlight factor. `rho = dot(-L, spot_direction)`;
/// `cos_inner`, `cos_outer` are the cosines of the half angles. An inner angle
/// equal to the outer one never reaches the ramp, so it never divides by zero
/// (where it would, the ramp's value is not selected).
#[inline(always)]
pub fn spot_factor<T: Real>(rho: T, cos_inner: f32, cos_outer: f32, falloff: f32) -> T {
    let ramp = ((rho - T::splat(cos_outer)) / T::splat(cos_inner - cos_outer)).max(T::splat(0.0)).powf(falloff);
    T::select(rho.gt(T::splat(cos_inner)), T::splat(1.0), T::select(rho.le(T::splat(cos_outer)), T::splat(0.0), ramp))
}

/// Where the light comes from, and the geometry-dependent parameters of each type.
#[derive(Clone, Debug, PartialEq)]
pub enum LightKind {
    /// `direction` is the unit direction the light travels.
    Directional { direction: Vec3 },
    Point { position: Vec3, attenuation: Attenuation, range: f32 },
    /// `direction` is the unit axis of the cone; angles are full angles in degrees.
    Spot {
        position: Vec3,
        direction: Vec3,
        inner_deg: f32,
        outer_deg: f32,
        falloff: f32,
        cos_inner: f32,
        cos_outer: f32,
        attenuation: Attenuation,
        range: f32,
    },
}

/// One light with its own ambient, diffuse and specular colours (`La_i`, `Ld_i`, `Ls_i`).
#[derive(Clone, Debug, PartialEq)]
pub struct Light {
    pub kind: LightKind,
    pub ambient: Vec3,
    pub diffuse: Vec3,
    pub specular: Vec3,
}

/// The colours every light type shares.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightColours {
    pub ambient: Vec3,
    pub diffuse: Vec3,
    pub specular: Vec3,
}

impl LightColours {
    fn checked(self) -> Result<Self, String> {
        check_colour("light ambient", self.ambient)?;
        check_colour("light diffuse", self.diffuse)?;
        check_colour("light specular", self.specular)?;
        Ok(self)
    }
}

fn check_range(range: Option<f32>) -> Result<f32, String> {
    match range {
        None => Ok(f32::INFINITY),
        Some(r) if r.is_finite() && r > 0.0 => Ok(r),
        Some(r) => Err(format!("range must be finite and > 0, got {r}")),
    }
}

fn check_position(p: Vec3) -> Result<Vec3, String> {
    if p.is_finite() {
        Ok(p)
    } else {
        Err(format!("light position must be finite, got {:?}", p.to_array()))
    }
}

impl Light {
    fn with(kind: LightKind, colours: LightColours) -> Result<Light, String> {
        let c = colours.checked()?;
        Ok(Light { kind, ambient: c.ambient, diffuse: c.diffuse, specular: c.specular })
    }

    pub fn directional(direction: Vec3, colours: LightColours) -> Result<Light, String> {
        let direction = check_unit_direction("light direction", direction)?;
        Light::with(LightKind::Directional { direction }, colours)
    }

    pub fn point(position: Vec3, attenuation: Attenuation, range: Option<f32>, colours: LightColours) -> Result<Light, String> {
        let kind = LightKind::Point { position: check_position(position)?, attenuation, range: check_range(range)? };
        Light::with(kind, colours)
    }

    /// A spot light; `inner_deg` <= `outer_deg` are Direct3D's full cone angles
    /// Theta and Phi, in (0, 180].
    #[allow(clippy::too_many_arguments)]
    pub fn spot(
        position: Vec3,
        direction: Vec3,
        inner_deg: f32,
        outer_deg: f32,
        falloff: f32,
        attenuation: Attenuation,
        range: Option<f32>,
        colours: LightColours,
    ) -> Result<Light, String> {
        let direction = check_unit_direction("spot direction", direction)?;
        for (name, a) in [("inner", inner_deg), ("outer", outer_deg)] {
            if !(0.0..=360.0).contains(&a) {
                return Err(format!("spot {name} angle must be in [0, 360] degrees, got {a}"));
            }
        }
        if inner_deg > outer_deg {
            return Err(format!("spot inner angle ({inner_deg}) must not exceed the outer angle ({outer_deg})"));
        }
        if !falloff.is_finite() || falloff < 0.0 {
            return Err(format!("spot falloff must be finite and >= 0, got {falloff}"));
        }
        let cos_half = |deg: f32| (deg.to_radians() * 0.5).cos();
        let kind = LightKind::Spot {
            position: check_position(position)?,
            direction,
            inner_deg,
            outer_deg,
            falloff,
            cos_inner: cos_half(inner_deg),
            cos_outer: cos_half(outer_deg),
            attenuation,
            range: check_range(range)?,
        };
        Light::with(kind, colours)
    }
}

/// Whether `light` can reach some point of the sphere (`centre`, `radius`):
/// Err with the reason where it cannot (beyond its range, outside its cone).
pub fn reaches(light: &Light, centre: Vec3, radius: f32) -> Result<(), &'static str> {
    let (position, range) = match &light.kind {
        LightKind::Directional { .. } => return Ok(()),
        LightKind::Point { position, range, .. } | LightKind::Spot { position, range, .. } => (*position, *range),
    };
    let to = centre - position;
    let dist = to.length();
    if dist - radius > range {
        return Err("the mesh lies beyond its range");
    }
    if let LightKind::Spot { direction, outer_deg, .. } = &light.kind {
        if dist > radius {
            // The sphere's angular radius seen from the light, against the cone's half angle.
            let off_axis = (to / dist).dot(*direction).clamp(-1.0, 1.0).acos();
            if off_axis - (radius / dist).asin() > (outer_deg * 0.5).to_radians() {
                return Err("the mesh lies outside its cone");
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attenuation_is_inverse_quadratic_and_cut_at_range() {
        let a = Attenuation::new(1.0, 0.5, 0.25).unwrap();
        assert!((attenuation(&a, f32::INFINITY, 2.0) - 1.0 / 3.0).abs() < 1e-7);
        assert_eq!(attenuation(&a, 1.5, 2.0), 0.0);
        assert!(Attenuation::new(0.0, 0.0, 0.0).is_err());
        let tiny = Attenuation::new(0.0, 0.0, 1e-30).unwrap();
        assert!(attenuation(&tiny, f32::INFINITY, 1e-6).is_finite());
    }

    #[test]
    fn spot_factor_ramps_between_cones_and_is_hard_when_equal() {
        let (ci, co) = (0.9f32, 0.8f32);
        assert_eq!(spot_factor(0.95, ci, co, 1.0), 1.0);
        assert_eq!(spot_factor(0.8, ci, co, 1.0), 0.0);
        assert!((spot_factor(0.85, ci, co, 2.0) - 0.25).abs() < 1e-5);
        // theta == phi: a hard edge, no NaN from 0/0.
        assert_eq!(spot_factor(0.9, 0.9, 0.9, 1.0), 0.0);
        assert_eq!(spot_factor(0.9001, 0.9, 0.9, 1.0), 1.0);
    }

    #[test]
    fn lights_that_cannot_reach_a_sphere_are_found() {
        let c = LightColours { ambient: Vec3::ZERO, diffuse: Vec3::ONE, specular: Vec3::ONE };
        let far = Light::point(Vec3::new(10.0, 0.0, 0.0), Attenuation::NONE, Some(5.0), c).unwrap();
        assert!(reaches(&far, Vec3::ZERO, 1.0).is_err());
        assert!(reaches(&far, Vec3::ZERO, 6.0).is_ok());
        // A 20-degree cone pointing away from the sphere, and one pointing at it.
        let away = Light::spot(Vec3::new(0.0, 5.0, 0.0), Vec3::Y, 20.0, 20.0, 1.0, Attenuation::NONE, None, c).unwrap();
        assert!(reaches(&away, Vec3::ZERO, 1.0).is_err());
        let at = Light::spot(Vec3::new(0.0, 5.0, 0.0), -Vec3::Y, 20.0, 20.0, 1.0, Attenuation::NONE, None, c).unwrap();
        assert!(reaches(&at, Vec3::ZERO, 1.0).is_ok());
        // Aimed 16.7 degrees beside the centre: the sphere (11.5 degrees of angular
        // radius from the light) still reaches into the 10-degree half angle.
        let beside = Light::spot(Vec3::new(0.0, 5.0, 0.0), Vec3::new(0.3, -1.0, 0.0), 20.0, 20.0, 1.0, Attenuation::NONE, None, c).unwrap();
        assert!(reaches(&beside, Vec3::ZERO, 1.0).is_ok());
    }

    #[test]
    fn invalid_lights_are_rejected() {
        let c = LightColours { ambient: Vec3::ZERO, diffuse: Vec3::ONE, specular: Vec3::ONE };
        let a = Attenuation::NONE;
        assert!(Light::spot(Vec3::ZERO, Vec3::Z, 50.0, 30.0, 1.0, a, None, c).is_err());
        assert!(Light::spot(Vec3::ZERO, Vec3::ZERO, 30.0, 50.0, 1.0, a, None, c).is_err());
        assert!(Light::directional(Vec3::ZERO, c).is_err());
        assert!(Light::point(Vec3::NAN, a, None, c).is_err());
        assert!(Light::point(Vec3::ZERO, a, Some(0.0), c).is_err());
    }
}
