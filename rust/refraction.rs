//! The interface math of SPEC.md 'Refraction', as pure functions: Snell's law
//! in vector form, reflection and total internal reflection, the Fresnel split
//! for unpolarised light (exact, and Schlick's approximation), absorption
//! `exp(-beta d)` and the wavelength-dependent index (Cauchy). The transparent
//! passes (`transparent.rs`) are built from these.

use glam::Vec3;

/// SPEC.md 'Refraction': the indices the seed quotes.
pub const PRESETS: [(&str, f64); 4] = [("air", 1.00029), ("water", 1.33), ("crown", 1.52), ("heavy_crown", 1.65)];

/// SPEC.md 'Refraction': the wavelengths (micrometres) at which Cauchy's
/// formula is evaluated for the red, green and blue channels.
pub const WAVELENGTHS_UM: [f32; 3] = [0.65, 0.55, 0.45];

/// The index of refraction of the medium around every transparent mesh (vacuum).
pub const OUTSIDE_IOR: f32 = 1.0;

/// How the reflected and transmitted fractions are computed at an interface.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fresnel {
    /// The Fresnel equations for unpolarised light (the default).
    Exact,
    /// Schlick's approximation of the reflectance; transmittance `1 - R`.
    Schlick,
}

/// A transparent material: its index per colour channel (equal channels: no
/// dispersion), its absorption coefficient per channel (per unit of scene
/// distance) and its Fresnel model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Glass {
    pub ior: Vec3,
    pub absorption: Vec3,
    pub fresnel: Fresnel,
}

impl Glass {
    /// A validated glass: every index finite and > 0, every absorption finite and >= 0.
    pub fn new(ior: Vec3, absorption: Vec3, fresnel: Fresnel) -> Result<Glass, String> {
        if !ior.is_finite() || ior.min_element() <= 0.0 {
            return Err(format!("index of refraction must be finite and > 0, got {:?}", ior.to_array()));
        }
        if !absorption.is_finite() || absorption.min_element() < 0.0 {
            return Err(format!("absorption must be finite and >= 0, got {:?}", absorption.to_array()));
        }
        Ok(Glass { ior, absorption, fresnel })
    }

    /// A dispersive glass whose index per channel is Cauchy's `A + B / lambda^2`.
    pub fn cauchy(a: f32, b: f32, absorption: Vec3, fresnel: Fresnel) -> Result<Glass, String> {
        if !a.is_finite() || !b.is_finite() || b < 0.0 {
            return Err(format!("Cauchy coefficients must be finite with B >= 0, got A={a}, B={b}"));
        }
        Glass::new(Vec3::from(WAVELENGTHS_UM.map(|l| cauchy(a, b, l))), absorption, fresnel)
    }

    /// Whether the channels have different indices (one refracted ray each).
    pub fn dispersive(&self) -> bool {
        self.ior.x != self.ior.y || self.ior.y != self.ior.z
    }
}

/// The index of a preset name of `PRESETS`.
pub fn preset(name: &str) -> Option<f32> {
    PRESETS.iter().find(|(n, _)| *n == name).map(|(_, v)| *v as f32)
}

/// Cauchy's equation `n(lambda) = A + B / lambda^2`, lambda in micrometres.
#[inline]
pub fn cauchy(a: f32, b: f32, lambda_um: f32) -> f32 {
    a + b / (lambda_um * lambda_um)
}

/// The mirror direction of unit `i` about unit `n`: `i - 2 dot(n, i) n`.
#[inline]
pub fn reflect(i: Vec3, n: Vec3) -> Vec3 {
    i - 2.0 * n.dot(i) * n
}

/// SPEC.md 'Refraction', Snell's law in vector form: unit incident `i`, unit
/// normal `n` facing the incoming side, `eta = n1 / n2`. `cos_i = -dot(n, i)`,
/// `k = 1 - eta^2 (1 - cos_i^2)`; None where `k < 0` (total internal
/// reflection), else `T = eta i + (eta cos_i - sqrt(k)) n`.
#[inline]
pub fn refract(i: Vec3, n: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = -n.dot(i);
    let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
    (k >= 0.0).then(|| eta * i + (eta * cos_i - k.sqrt()) * n)
}

/// The critical angle `arcsin(n2 / n1)` in radians, going from index `n1` into
/// `n2`; None where `n2 >= n1` (no total internal reflection).
pub fn critical_angle(n1: f32, n2: f32) -> Option<f32> {
    (n2 < n1).then(|| (n2 / n1).asin())
}

/// The Fresnel split `(R, T)` of unpolarised light meeting an interface from
/// index `n1` into `n2` at `cos_i` (in [0, 1]). Total internal reflection
/// gives `(1, 0)`.
#[inline]
pub fn fresnel(model: Fresnel, cos_i: f32, n1: f32, n2: f32) -> (f32, f32) {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin_t2 = (n1 / n2) * (n1 / n2) * (1.0 - cos_i * cos_i);
    if sin_t2 > 1.0 {
        return (1.0, 0.0);
    }
    let cos_t = (1.0 - sin_t2).sqrt();
    match model {
        Fresnel::Exact => fresnel_exact(cos_i, cos_t, n1, n2),
        Fresnel::Schlick => {
            let r0 = ((n1 - n2) / (n1 + n2)).powi(2);
            // Schlick's cosine is the one on the less dense side.
            let c = if n1 <= n2 { cos_i } else { cos_t };
            let r = r0 + (1.0 - r0) * (1.0 - c).powi(5);
            (r, 1.0 - r)
        }
    }
}

/// The Fresnel equations for the s and p polarisations, averaged (unpolarised
/// light). `T` is computed from the transmission coefficients `t_s`, `t_p`
/// with the beam-area and index factor `n2 cos_t / (n1 cos_i)`, not as `1 - R`;
/// at a lossless interface the two sum to 1 (the tests check it).
#[inline]
fn fresnel_exact(cos_i: f32, cos_t: f32, n1: f32, n2: f32) -> (f32, f32) {
    let (a, b) = (n1 * cos_i, n2 * cos_t);
    let (c, d) = (n2 * cos_i, n1 * cos_t);
    if a + b == 0.0 || c + d == 0.0 {
        // Grazing incidence: everything reflects.
        return (1.0, 0.0);
    }
    let rs = (a - b) / (a + b);
    let rp = (c - d) / (c + d);
    let ts = 2.0 * a / (a + b);
    let tp = 2.0 * a / (c + d);
    let r = 0.5 * (rs * rs + rp * rp);
    let t = if a > 0.0 { 0.5 * (ts * ts + tp * tp) * b / a } else { 0.0 };
    (r, t)
}

/// SPEC.md 'Refraction': the fraction of light left after distance `d` in a
/// medium of absorption coefficient `beta` per channel, `exp(-beta d)`.
#[inline]
pub fn absorption(beta: Vec3, d: f32) -> Vec3 {
    Vec3::new((-beta.x * d).exp(), (-beta.y * d).exp(), (-beta.z * d).exp())
}

#[cfg(test)]
mod tests {
    //! Each test cites SPEC.md 'Refraction'; the expected values are hand-computed.
    use super::*;

    fn close(a: f32, b: f32, tol: f32) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn snell_matches_hand_computed_directions() {
        // 45 degrees from air into n = 1.5: sin_t = sin 45 / 1.5 = 0.4714, cos_t = 0.8819.
        let i = Vec3::new(1.0, -1.0, 0.0).normalize();
        let t = refract(i, Vec3::Y, 1.0 / 1.5).unwrap();
        assert!(close(t.x, 0.471_404_5, 1e-6) && close(t.y, -0.881_917_1, 1e-6) && t.z == 0.0, "{t:?}");
        assert!(close(t.length(), 1.0, 1e-6));
        // Normal incidence goes straight through; eta = 1 bends nothing.
        assert_eq!(refract(-Vec3::Y, Vec3::Y, 1.0 / 1.33).unwrap(), -Vec3::Y);
        let t = refract(i, Vec3::Y, 1.0).unwrap();
        assert!((t - i).length() < 1e-6);
    }

    #[test]
    fn total_internal_reflection_at_the_critical_angle() {
        // Water to air arcsin(1/1.33) = 48.753 degrees; crown glass to air 41.14 degrees.
        for (n, deg) in [(1.33f32, 48.753_f32), (1.52, 41.139)] {
            let crit = critical_angle(n, 1.0).unwrap();
            assert!(close(crit.to_degrees(), deg, 2e-3), "{n}: {}", crit.to_degrees());
            let dir = |a: f32| Vec3::new(a.sin(), -a.cos(), 0.0);
            let eps = 1e-3;
            assert!(refract(dir(crit - eps), Vec3::Y, n).is_some());
            assert!(refract(dir(crit + eps), Vec3::Y, n).is_none());
            assert_eq!(fresnel(Fresnel::Exact, (crit + eps).cos(), n, 1.0), (1.0, 0.0));
        }
        assert_eq!(critical_angle(1.0, 1.52), None);
    }

    #[test]
    fn fresnel_at_normal_incidence_and_energy_conservation() {
        // ((n1 - n2) / (n1 + n2))^2 = (0.52 / 2.52)^2 = 0.042 58 for crown glass.
        let (r, t) = fresnel(Fresnel::Exact, 1.0, 1.0, 1.52);
        assert!(close(r, 0.042_580, 1e-6) && close(t, 1.0 - 0.042_580, 1e-6), "{r} {t}");
        let (rs, _) = fresnel(Fresnel::Schlick, 1.0, 1.0, 1.52);
        assert!(close(rs, 0.042_580, 1e-6));
        // R + T = 1, T from the transmission coefficients, both ways through, several angles.
        for (n1, n2) in [(1.0f32, 1.52f32), (1.52, 1.0), (1.0, 1.33), (1.65, 1.33)] {
            for deg in [0.0f32, 15.0, 30.0, 40.0, 60.0, 80.0, 89.0] {
                let (r, t) = fresnel(Fresnel::Exact, deg.to_radians().cos(), n1, n2);
                assert!(close(r + t, 1.0, 2e-6), "{n1}->{n2} at {deg}: R {r} + T {t}");
                assert!((0.0..=1.0).contains(&r));
            }
        }
        // Brewster's angle atan(1.52): the p reflectance vanishes, R = rs^2 / 2 only.
        let b = 1.52f32.atan();
        let (r, _) = fresnel(Fresnel::Exact, b.cos(), 1.0, 1.52);
        let rs = ((b.cos() - 1.52 * (1.0 - (b.sin() / 1.52).powi(2)).sqrt()) / (b.cos() + 1.52 * (1.0 - (b.sin() / 1.52).powi(2)).sqrt())).powi(2);
        assert!(close(r, 0.5 * rs, 1e-6));
        // eta = 1: nothing reflects (to float rounding of cos_t).
        assert!(fresnel(Fresnel::Exact, 0.3, 1.33, 1.33).0 < 1e-12);
    }

    #[test]
    fn absorption_and_cauchy_dispersion() {
        let beta = Vec3::new(0.0, 0.5, 2.0);
        let one = absorption(beta, 1.0);
        let two = absorption(beta, 2.0);
        assert!((two - one * one).abs().max_element() < 1e-6);
        assert_eq!(one.x, 1.0);
        // BK7-like A = 1.5046, B = 0.00420 um^2: n_red < n_green < n_blue.
        let g = Glass::cauchy(1.5046, 0.0042, Vec3::ZERO, Fresnel::Exact).unwrap();
        assert!(g.ior.x < g.ior.y && g.ior.y < g.ior.z && g.dispersive());
        assert!(close(g.ior.x, 1.5046 + 0.0042 / 0.4225, 1e-6));
        assert!(Glass::new(Vec3::ZERO, Vec3::ZERO, Fresnel::Exact).is_err());
        assert!(Glass::new(Vec3::splat(f32::NAN), Vec3::ZERO, Fresnel::Exact).is_err());
        assert!(Glass::new(Vec3::ONE, Vec3::splat(-1.0), Fresnel::Exact).is_err());
        assert_eq!(preset("water"), Some(1.33));
    }
}
