//! The lighting function of SPEC.md 'Lighting', written once and used by every
//! shading mode: per vertex for Gouraud, once per triangle for flat, per pixel
//! for Phong.

use crate::light::{attenuation, spot_factor, Attenuation, Light, LightKind, Material};
use crate::lanes::{Real, V3};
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
    /// The direction towards the viewer at `p`, of any length (the lighting
    /// divides by it, SPEC.md 'Lighting'). At the camera position itself the
    /// local direction is zero, and the lighting gives no specular lobe
    /// there: that point is never drawn (it lies before the near plane).
    #[inline]
    pub fn at(&self, p: Vec3) -> Vec3 {
        self.at_points(V3::from(p)).into()
    }

    /// `at` for one point or a span's eight.
    #[inline(always)]
    pub fn at_points<T: Real>(&self, p: V3<T>) -> V3<T> {
        match *self {
            Viewer::Local(c) => V3::splat(c) - p,
            Viewer::Infinite(v) => V3::splat(v),
        }
    }
}

/// The lights of a scene together with the global ambient `La`.
#[derive(Clone, Debug, Default)]
pub struct Lights {
    pub global_ambient: Vec3,
    pub lights: Vec<Light>,
}

/// SPEC.md's total colour at surface point `p` with normal `n` and viewer
/// vector `v` (`Viewer::at`), each the direction of SPEC.md's unit vector at
/// any length but zero:
/// `C = ke + ka La + sum_i A_i S_i (ka La_i + diffuse_i + specular_i)`, unclamped.
pub fn shade_point(material: &Material, lights: &Lights, model: SpecularModel, p: Vec3, n: Vec3, v: Vec3) -> Vec3 {
    shade(material, lights, model, V3::from(p), V3::from(n), V3::from(v), None).into()
}

/// `shade_point` for one point or, in the span loop, eight (lanes.rs): the
/// one lighting function of every shading mode. Per-point conditions are
/// selects; only what holds for all points (a light's type, `ks = 0`, no
/// point lit by a light) branches.
/// `tint` (a vertex colour) multiplies `ka` and `kd`, not `ks` or `ke`
/// (README 'Vertex colours'); None has no arithmetic for it.
#[inline(always)]
pub fn shade<T: Real>(material: &Material, lights: &Lights, model: SpecularModel, p: V3<T>, n: V3<T>, v: V3<T>, tint: Option<V3<T>>) -> V3<T> {
    let mut c = match tint {
        None => V3::splat(material.ke + material.ka * lights.global_ambient),
        Some(t) => V3::splat(material.ke) + V3::splat(material.ka * lights.global_ambient) * t,
    };
    let surface = Surface { n, n_length: n.length(), v, v_length: v.length() };
    for light in &lights.lights {
        c = c + light_contribution(material, light, model, p, &surface, tint);
    }
    // Colours are only checked finite, so products may overflow: saturate at
    // the largest float, so that no later weighting (Gouraud's b_i = 0) can
    // make inf * 0 = NaN.
    c.min(T::splat(f32::MAX))
}

/// The normal and viewer vectors at the points being lit, as directions
/// with their lengths, found once a point, not once a light. SPEC.md's
/// cosines are dot products of these over their lengths: no vector is
/// scaled to unit length, which took a division and a square root each
/// (docs/profile.md, thirty-fifth round).
struct Surface<T> {
    n: V3<T>,
    n_length: T,
    v: V3<T>,
    v_length: T,
}

/// One light's `A_i S_i (ka La_i + diffuse_i + specular_i)`.
#[inline(always)]
fn light_contribution<T: Real>(m: &Material, light: &Light, model: SpecularModel, p: V3<T>, s: &Surface<T>, tint: Option<V3<T>>) -> V3<T> {
    let tinted = |c: Vec3| match tint {
        None => V3::splat(c),
        Some(t) => V3::splat(c) * t,
    };
    let zero = T::splat(0.0);
    // (L towards the light, its length d, whether L exists (`0 <= 0`: in
    // every lane), A*S); no L where the light sits on the point (SPEC.md: d = 0).
    let (l, d, has_l, factor) = match &light.kind {
        LightKind::Directional { direction } => (V3::splat(-*direction), T::splat(1.0), zero.le(zero), T::splat(1.0)),
        LightKind::Point { position, attenuation: att, range } => {
            let (l, d) = towards(*position, p);
            (l, d, d.gt(zero), attenuated(att, *range, d))
        }
        LightKind::Spot { position, direction, cos_inner, cos_outer, falloff, attenuation: att, range, .. } => {
            let (l, d) = towards(*position, p);
            let has_l = d.gt(zero);
            let a = attenuated(att, *range, d);
            // At d = 0 the cone is undefined; the ambient term alone is kept, unshaped.
            let s = spot_factor((-l).dot(V3::splat(*direction)) / d, *cos_inner, *cos_outer, *falloff);
            (l, d, has_l, a * T::select(has_l, s, T::splat(1.0)))
        }
    };
    let dark = factor.eq(zero);
    if !T::any(!dark) {
        return V3::splat(Vec3::ZERO);
    }
    let ambient = tinted(m.ka * light.ambient);
    // N.L of the unit vectors.
    let n_dot_l = s.n.dot(l) / (s.n_length * d);
    // Diffuse and specular only where L exists and N.L > 0 (a NaN N.L fails too).
    let lit = has_l & n_dot_l.gt(zero);
    if !T::any(lit) {
        return V3::select(dark, V3::splat(Vec3::ZERO), ambient.scale(factor));
    }
    let diffuse = V3::select(lit, tinted(m.kd * light.diffuse).scale(n_dot_l), V3::splat(Vec3::ZERO));
    let mut colour = ambient + diffuse;
    // Model no more than the material needs: no lobe where nothing reflects it.
    if m.ks != Vec3::ZERO {
        // The lobe first: where it is 0, an overflowing ks Ls must give 0, not inf * 0.
        let power = match model {
            SpecularModel::Blinn => power_of_square(blinn_cos2(s, l, d), m.shininess),
            SpecularModel::Phong => {
                // R.V = 2 (N.L)(N.V) - L.V of the unit vectors, over one division.
                let r_dot_v = (T::splat(2.0) * n_dot_l * s.n.dot(s.v) * d - l.dot(s.v) * s.n_length) / (s.n_length * d * s.v_length);
                r_dot_v.max(zero).powf(m.shininess)
            }
        };
        let specular = V3::splat(light.specular).scale(power).tint(m.ks);
        colour = colour + V3::select(lit, specular, V3::splat(Vec3::ZERO));
    }
    V3::select(dark, V3::splat(Vec3::ZERO), colour.scale(factor))
}

/// The attenuation at distance `d` (at least 1e-6, SPEC.md), with no
/// arithmetic where the light does not attenuate (1, 0, 0) and has no range.
#[inline(always)]
fn attenuated<T: Real>(att: &Attenuation, range: f32, d: T) -> T {
    if *att == Attenuation::NONE && range == f32::INFINITY {
        T::splat(1.0)
    } else {
        attenuation(att, range, d.max(T::splat(1e-6)))
    }
}

/// The vector from `p` towards `position`, not scaled to unit length
/// (`Surface`), and its length.
#[inline(always)]
fn towards<T: Real>(position: Vec3, p: V3<T>) -> (V3<T>, T) {
    let l = V3::splat(position) - p;
    (l, l.length())
}

/// `max(N.H, 0)^2` of Blinn's unit halfway vector `H = normalize(L/d + V/|V|)`
/// (SPEC.md 'Specular, two models'), from `H' = L |V| + V d`, which points the
/// same way and needs no division: `(N.H')^2 / (|N|^2 |H'|^2)`, so that the
/// lobe takes no square root either (`power_of_square`). 0 where `N.H <= 0`
/// and where `H` has no direction (`V + L = 0`, or `V = 0`), as glam's
/// `try_normalize` has no `H` there.
#[inline(always)]
fn blinn_cos2<T: Real>(s: &Surface<T>, l: V3<T>, d: T) -> T {
    let h = l.scale(s.v_length) + s.v.scale(d);
    // |H'|^2 is about (2 d |V|)^2: past d |V| = 9e18 it overflows, and below
    // 1e-19 it leaves the normal floats. There H is taken as L |V|/d + V,
    // no longer than 2 |V|, at the cost of a division, which a frame's lanes
    // pay (a branch on all lanes together) only where a scene spans such
    // distances or `q` is 0 (`H' = 0`, or lanes of a queue never written).
    let q = s.n_length * s.n_length * h.dot(h);
    let in_range = q.lt(T::splat(f32::MAX)) & q.gt(T::splat(f32::MIN_POSITIVE));
    if T::any(!in_range) {
        let far = l.scale(s.v_length / d) + s.v;
        return T::select(in_range, cos2_towards(s, h), cos2_towards(s, far));
    }
    cos2_towards(s, h)
}

/// `max(N.H, 0)^2` of `H = normalize(h)`, or 0 where `h` has no direction.
#[inline(always)]
fn cos2_towards<T: Real>(s: &Surface<T>, h: V3<T>) -> T {
    let zero = T::splat(0.0);
    let n_dot_h = s.n.dot(h);
    let cos2 = n_dot_h * n_dot_h / (s.n_length * s.n_length * h.dot(h));
    T::select(n_dot_h.gt(zero) & cos2.is_finite(), cos2, zero)
}

/// `x^p` for a lobe `x = max(cos, 0)` given as `cos2 = x^2`: `cos2^(p/2)`
/// where `p/2` is whole (squarings for the default `p = 32`), and the square
/// root first otherwise.
#[inline(always)]
fn power_of_square<T: Real>(cos2: T, p: f32) -> T {
    if (0.5 * p).fract() == 0.0 {
        cos2.powf(0.5 * p)
    } else {
        cos2.sqrt().powf(p)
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
    fn eight_lanes_give_each_point_its_own_colour() {
        // The span loop's instance of the lighting (Lanes) against the
        // per-point one (f32, libm powf) at random points, normals and viewers,
        // for every light type, both lobes, and glossiness from 0 to 500.
        // They differ only by the lanes' powf (3e-7 relative where bright,
        // or for the whole 1 and 64, squarings, p half-ulps: 4e-6 at 64,
        // lanes.rs), so 2e-5 relative with a floor of 1e-6 (a 400th of a level).
        use crate::lanes::{Lanes, LANES};
        let mut rng = crate::test_rng::XorShift(0x2545f4914f6cdd1d);
        let mut rnd = move || rng.unit_f32() * 2.0 - 1.0;
        let colours = LightColours { ambient: Vec3::splat(0.1), diffuse: Vec3::new(1.0, 0.8, 0.6), specular: Vec3::ONE };
        let att = Attenuation::new(1.0, 0.2, 0.05).unwrap();
        let lights = Lights {
            global_ambient: Vec3::splat(0.2),
            lights: vec![
                Light::directional(Vec3::new(-1.0, -2.0, -0.5), colours).unwrap(),
                Light::point(Vec3::new(1.0, 2.0, 1.5), att, Some(6.0), colours).unwrap(),
                Light::spot(Vec3::new(0.0, 3.0, 0.0), -Vec3::Y, 40.0, 90.0, 1.7, att, None, colours).unwrap(),
            ],
        };
        for (round, shininess) in [0.0, 1.0, 12.5, 64.0, 500.0].into_iter().enumerate() {
            let m = Material::new("m", Vec3::splat(0.3), Vec3::new(0.7, 0.5, 0.3), Vec3::splat(0.6), Vec3::splat(0.01), shininess).unwrap();
            for model in [SpecularModel::Blinn, SpecularModel::Phong] {
                for viewer in [Viewer::Local(Vec3::new(0.5, 1.0, 4.0)), Viewer::Infinite(Vec3::Z)] {
                    let points: Vec<(Vec3, Vec3)> =
                        (0..LANES).map(|_| (Vec3::new(rnd(), rnd(), rnd()), Vec3::new(rnd(), rnd() + 0.5 * round as f32, rnd()).normalize())).collect();
                    let lane = |f: &dyn Fn(usize) -> f32| Lanes::from_fn(f);
                    let p = V3 { x: lane(&|k| points[k].0.x), y: lane(&|k| points[k].0.y), z: lane(&|k| points[k].0.z) };
                    let n = V3 { x: lane(&|k| points[k].1.x), y: lane(&|k| points[k].1.y), z: lane(&|k| points[k].1.z) };
                    let c = shade(&m, &lights, model, p, n, viewer.at_points(p), None);
                    for (k, (pk, nk)) in points.iter().enumerate() {
                        let one = shade_point(&m, &lights, model, *pk, *nk, viewer.at(*pk));
                        let eight = c.lane(k);
                        assert!((one - eight).abs().max_element() <= 2e-5 * one.max_element() + 1e-6, "p={shininess} {model:?} {viewer:?} lane {k}: {one} vs {eight}");
                    }
                }
            }
        }
    }

    #[test]
    fn two_sets_of_lanes_lit_together_give_each_its_own_bits() {
        // `Pair` (the Phong queue's and the shading floor's sixteen points)
        // against each set of eight lit alone, exactly: it must only
        // interleave the two computations. One set lies where a spot light
        // reaches no lane and faces away from a point light, so that alone
        // it takes the early outs that the pair, lit in the other set, does not.
        use crate::lanes::Lanes;
        let colours = LightColours { ambient: Vec3::splat(0.1), diffuse: Vec3::new(1.0, 0.8, 0.6), specular: Vec3::ONE };
        let att = Attenuation::new(1.0, 0.2, 0.05).unwrap();
        let lights = Lights {
            global_ambient: Vec3::splat(0.2),
            lights: vec![
                Light::point(Vec3::new(0.0, 2.0, 0.0), att, None, colours).unwrap(),
                Light::spot(Vec3::new(0.0, 3.0, 0.0), -Vec3::Y, 40.0, 60.0, 1.7, att, None, colours).unwrap(),
            ],
        };
        let m = Material::new("m", Vec3::splat(0.3), Vec3::new(0.7, 0.5, 0.3), Vec3::splat(0.6), Vec3::splat(0.01), 24.0).unwrap();
        let lit = |k: usize| (Vec3::new(0.1 * k as f32 - 0.4, 0.0, 0.05 * k as f32), Vec3::new(0.1, 1.0, -0.05 * k as f32).normalize());
        let dark = |k: usize| (Vec3::new(5.0 + k as f32, 0.0, 1.0), -Vec3::Y);
        let set = |f: &dyn Fn(usize) -> (Vec3, Vec3)| {
            let lane = |g: &dyn Fn(usize) -> f32| Lanes::from_fn(g);
            let p = V3 { x: lane(&|k| f(k).0.x), y: lane(&|k| f(k).0.y), z: lane(&|k| f(k).0.z) };
            let n = V3 { x: lane(&|k| f(k).1.x), y: lane(&|k| f(k).1.y), z: lane(&|k| f(k).1.z) };
            (p, n)
        };
        for model in [SpecularModel::Blinn, SpecularModel::Phong] {
            let viewer = Viewer::Local(Vec3::new(0.5, 1.0, 4.0));
            let ((p0, n0), (p1, n1)) = (set(&lit), set(&dark));
            let (p, n) = (V3::pair(p0, p1), V3::pair(n0, n1));
            let [c0, c1] = shade(&m, &lights, model, p, n, viewer.at_points(p), None).halves();
            for (together, (p, n)) in [(c0, (p0, n0)), (c1, (p1, n1))] {
                let alone = shade(&m, &lights, model, p, n, viewer.at_points(p), None);
                for k in 0..crate::lanes::LANES {
                    assert_eq!(together.lane(k).to_array(), alone.lane(k).to_array(), "{model:?} lane {k}");
                }
            }
            assert!(c1.lane(0).max_element() < c0.lane(0).min_element(), "the second set is the darker: {} vs {}", c1.lane(0), c0.lane(0));
        }
    }

    /// SPEC.md 'Lighting' as written, in f64 from unit vectors, for one
    /// unattenuated point or directional light of white `Ld`, `Ls`.
    fn textbook(m: &Material, light: &Light, model: SpecularModel, p: Vec3, n: Vec3, v: Vec3) -> f64 {
        let (n, v) = (n.as_dvec3().normalize(), v.as_dvec3().normalize());
        let l = match light.kind {
            LightKind::Directional { direction } => -direction.as_dvec3(),
            LightKind::Point { position, .. } => (position.as_dvec3() - p.as_dvec3()).normalize(),
            LightKind::Spot { .. } => unreachable!(),
        };
        let n_dot_l = n.dot(l);
        if n_dot_l <= 0.0 {
            return 0.0;
        }
        let lobe = match model {
            SpecularModel::Blinn => n.dot((v + l).normalize()),
            SpecularModel::Phong => (2.0 * n_dot_l * n - l).dot(v),
        };
        m.kd.x as f64 * n_dot_l + m.ks.x as f64 * lobe.max(0.0).powf(m.shininess as f64)
    }

    #[test]
    fn normals_and_viewers_of_any_length_light_as_unit_vectors_do() {
        // The lighting divides its dot products by the vectors' lengths
        // instead of scaling them to unit length (Surface, blinn_cos2), so
        // the colour must not depend on those lengths: random points,
        // normals scaled by 1e-3 to 1e3, viewers near and 1e12 away (past
        // blinn_cos2's 9e18 for d |V|), lights near and far, against
        // SPEC.md evaluated in f64 from unit vectors. 1e-4 relative with a
        // floor of 1e-5 (a 400th of a level): the f32 cosines are good to a
        // few ulps, and the power of 32 multiplies their error by 32.
        let mut rng = crate::test_rng::XorShift(0x9e3779b97f4a7c15);
        let mut rnd = move || rng.unit_f32() * 2.0 - 1.0;
        let m = Material::new("m", Vec3::ZERO, Vec3::splat(0.6), Vec3::splat(0.5), Vec3::ZERO, 32.0).unwrap();
        for light_at in [Vec3::new(1.0, 2.0, 1.5), Vec3::new(3e11, 4e11, 2e11)] {
            let light = Light::point(light_at, Attenuation::NONE, None, white()).unwrap();
            let lights = Lights { global_ambient: Vec3::ZERO, lights: vec![light.clone()] };
            for eye in [Vec3::new(0.5, 1.0, 4.0), Vec3::new(-2e12, 3e12, 1e12)] {
                let viewer = Viewer::Local(eye);
                for model in [SpecularModel::Blinn, SpecularModel::Phong] {
                    for k in 0..200 {
                        let p = Vec3::new(rnd(), rnd(), rnd());
                        let n = Vec3::new(rnd(), rnd(), rnd()).normalize() * 10f32.powf(3.0 * rnd());
                        let one = shade_point(&m, &lights, model, p, n, viewer.at(p)).x as f64;
                        let want = textbook(&m, &light, model, p, n, viewer.at(p));
                        assert!((one - want).abs() <= 1e-4 * want + 1e-5, "{model:?} light {light_at} eye {eye} point {k}: {one} vs {want}");
                    }
                }
            }
        }
    }

    #[test]
    fn blinn_has_no_lobe_where_the_halfway_vector_has_no_direction() {
        // V = -L (the viewer opposite the light) and V = 0 (the point at the
        // camera): no H, so no specular, not NaN.
        let lights = Lights { global_ambient: Vec3::ZERO, lights: vec![Light::directional(-Vec3::Y, white()).unwrap()] };
        let m = mat(0.5, 1.0, 32.0);
        for v in [-Vec3::Y, Vec3::ZERO] {
            let c = shade_point(&m, &lights, SpecularModel::Blinn, Vec3::ZERO, Vec3::new(0.0, 1.0, 0.0), v);
            assert!(close(c, 0.5, 1e-6), "V = {v}: {c}");
        }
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
