//! `shading = "auto"`: per triangle, the cheapest of flat, Gouraud and Phong
//! whose error against Phong is provably within a tolerance. The bounds are
//! derived in docs/adaptive.md; in short:
//!
//! * Phong's colour on a triangle is `g(x) = f(x, N(x))`, a smooth function
//!   of the point `x` wherever no light term switches on or off inside it.
//! * Gouraud interpolates `g` linearly from the corners, so its error is at
//!   most `1/2 max|g''| max_x sum_i b_i |x_i - x|^2 <= 1/2 max|g''| D^2 / 3`
//!   (D the longest edge; the second factor by Jung's theorem), with `g''`
//!   the second derivative along any straight line in the triangle. `|g''|`
//!   is bounded term by term with `Jet`s: bounds on a quantity's value and its
//!   first two derivatives, carried through sums, products and the lighting
//!   functions. Where a term switches inside the triangle (N.L crosses 0, a
//!   spot's cone edge or a light's range crosses it) that term's error is
//!   bounded by its range instead.
//! * Flat uses one colour, `f(centroid, face normal)`; its error is at most
//!   the range of `f` over every point of the triangle and every normal in
//!   the cone holding the vertex normals and the face normal.
//! * Clamping: where the colour can exceed 1, the clamped ranges bound both.

use crate::light::{Light, LightKind, Material};
use crate::lighting::{SpecularModel, Viewer};
use crate::shade::{corner_normal, Corners, ShadeContext, ShadingMode};
use glam::{DVec3, Vec3};

/// Per-triangle upper bounds on the error against Phong, in 8-bit levels
/// (the largest over the three channels), of the two cheaper modes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorBounds {
    pub flat: f32,
    pub gouraud: f32,
}

impl ErrorBounds {
    /// The cheapest mode within `tolerance`. Each triangle may be off by half
    /// the tolerance, so that a shared edge between two triangles shaded
    /// differently cannot jump by more than the tolerance.
    pub fn choose(&self, tolerance: f32) -> ShadingMode {
        let budget = 0.5 * tolerance;
        if self.flat <= budget {
            ShadingMode::Flat
        } else if self.gouraud <= budget {
            ShadingMode::Gouraud
        } else {
            ShadingMode::Phong
        }
    }

    /// No bound: the triangle is drawn in Phong.
    pub const UNKNOWN: ErrorBounds = ErrorBounds { flat: f32::INFINITY, gouraud: f32::INFINITY };
}

/// The smallest triangle (in pixels) auto computes bounds for. Measured on
/// one core (bunny, 1080p, one light): a triangle's bounds cost about 450 ns,
/// and drawing a pixel in Gouraud instead of Phong saves about 30 ns, so
/// below about 15 pixels the bounds cannot pay for themselves.
pub const MIN_PIXELS: f64 = 16.0;

/// Bounds on a non-negative quantity along any unit-speed straight line in
/// the triangle: its value lies in `[lo, hi]`, `|v'| <= d1`, `|v''| <= d2`.
/// `smooth` is false where the quantity has a kink or a jump in the triangle
/// (its derivative bounds then mean nothing, and only `[lo, hi]` holds).
#[derive(Clone, Copy, Debug)]
struct Jet {
    lo: f64,
    hi: f64,
    d1: f64,
    d2: f64,
    smooth: bool,
}

impl Jet {
    fn constant(v: f64) -> Jet {
        Jet { lo: v, hi: v, d1: 0.0, d2: 0.0, smooth: true }
    }

    /// The product rule, for non-negative factors: `(uv)'' = u''v + 2u'v' + uv''`.
    fn times(self, o: Jet) -> Jet {
        let (a, b) = (self.hi.abs().max(self.lo.abs()), o.hi.abs().max(o.lo.abs()));
        Jet {
            lo: self.lo * o.lo,
            hi: self.hi * o.hi,
            d1: self.d1 * b + a * o.d1,
            d2: self.d2 * b + 2.0 * self.d1 * o.d1 + a * o.d2,
            smooth: self.smooth && o.smooth,
        }
    }

    /// Linear interpolation error bound: `1/2 |v''| spread`, or the range
    /// where the quantity is not smooth.
    fn interpolation_error(&self, spread: f64) -> f64 {
        if self.smooth {
            (0.5 * self.d2 * spread).min(self.hi - self.lo)
        } else {
            self.hi - self.lo
        }
    }
}

/// A unit vector over the triangle: its direction at the centroid, the
/// angular radius of the cone it stays in, and bounds on its derivatives.
#[derive(Clone, Copy, Debug)]
struct Direction {
    at_centre: DVec3,
    spread: f64,
    d1: f64,
    d2: f64,
}

impl Direction {
    /// The same direction everywhere (a directional light, the infinite viewer, a spot's axis).
    fn fixed(d: DVec3) -> Direction {
        Direction { at_centre: d, spread: 0.0, d1: 0.0, d2: 0.0 }
    }

    /// Towards `target` from points within `radius` of `centre`: `u = target - x`
    /// has `|u'| = 1`, `u'' = 0`, so `|d'| <= 1/|u|`, `|d''| <= 2/|u|^2`.
    fn towards(target: DVec3, centre: DVec3, radius: f64) -> Option<(Direction, f64, f64)> {
        let to = target - centre;
        let dist = to.length();
        let near = dist - radius;
        if near <= 1e-9 * dist.max(1.0) {
            return None;
        }
        let d = Direction { at_centre: to / dist, spread: (radius / dist).min(1.0).asin(), d1: 1.0 / near, d2: 2.0 / (near * near) };
        Some((d, near, dist + radius))
    }
}

/// Angle between two unit vectors.
fn angle(a: DVec3, b: DVec3) -> f64 {
    a.dot(b).clamp(-1.0, 1.0).acos()
}

/// The interval of `cos(t)` for `t` within `wobble` of the angle between unit
/// vectors `a` and `b` (clamped to [0, pi]), without an inverse cosine:
/// `cos(mid -+ w) = cos mid cos w +- sin mid sin w`, with `cos mid = a.b` and
/// `sin mid = |a x b|`.
fn cosine_interval(a: DVec3, b: DVec3, wobble: f64) -> (f64, f64) {
    if wobble >= std::f64::consts::PI {
        return (-1.0, 1.0);
    }
    let (c0, s0) = (a.dot(b).clamp(-1.0, 1.0), a.cross(b).length().min(1.0));
    let (sw, cw) = wobble.sin_cos();
    // mid > w where cos mid < cos w; mid + w > pi where sin(mid + w) < 0.
    let hi = if c0 < cw { c0 * cw + s0 * sw } else { 1.0 };
    let lo = if s0 * cw + c0 * sw < 0.0 { -1.0 } else { c0 * cw - s0 * sw };
    (lo.max(-1.0), hi.min(1.0))
}

/// The cosine between two directions over the triangle: its value interval
/// (from the cone angles) and derivative bounds (`(a.b)' = a'.b + a.b'`, and
/// `(a.b)'' = a''.b + 2 a'.b' + a.b''`).
fn cosine(a: &Direction, b: &Direction, extra_spread: f64) -> Jet {
    let (lo, hi) = cosine_interval(a.at_centre, b.at_centre, a.spread + b.spread + extra_spread);
    Jet { lo, hi, d1: a.d1 + b.d1, d2: a.d2 + 2.0 * a.d1 * b.d1 + b.d2, smooth: true }
}

/// `max(w, 0)^p` of a cosine jet (the specular lobe, or a spot ramp).
fn power(w: Jet, p: f64) -> Jet {
    if p == 0.0 {
        // SPEC.md: p = 0 is a constant lobe of 1 (powf(0, 0) = 1).
        return Jet::constant(1.0);
    }
    if w.hi <= 0.0 {
        return Jet::constant(0.0);
    }
    let (lo, hi) = (w.lo.max(0.0), w.hi);
    // One power at each end: w^(p-2), then w^(p-1) and w^p by multiplying.
    let (lo_2, hi_2) = (if lo > 0.0 { lo.powf(p - 2.0) } else { 0.0 }, hi.powf(p - 2.0));
    let value = Jet { lo: lo_2 * lo * lo, hi: hi_2 * hi * hi, d1: 0.0, d2: 0.0, smooth: false };
    let straddles = w.lo <= 0.0;
    if !w.smooth || (straddles && p < 2.0) {
        // A kink at w = 0 (p < 2 has an unbounded or jumping second derivative there).
        return value;
    }
    // F' = p w^(p-1), F'' = p (p-1) w^(p-2): monotone in w, so bounded at an end
    // (the upper one for exponents >= 0, the lower one, > 0 here, for negative ones).
    let (f1_end, f2_end) = (if p >= 1.0 { hi_2 * hi } else { lo_2 * lo }, if p >= 2.0 { hi_2 } else { lo_2 });
    let f1 = p * f1_end;
    let f2 = (p * (p - 1.0)).abs() * f2_end;
    Jet { d1: f1 * w.d1, d2: f2 * w.d1 * w.d1 + f1 * w.d2, smooth: true, ..value }
}

/// Distance attenuation `A(d) = 1/(c + l d + q d^2)` over `d` in `[near, far]`
/// with `|d'| <= 1`, `|d''| <= 1/near`; zero beyond the range.
fn attenuation(c: f64, l: f64, q: f64, range: f64, near: f64, far: f64) -> Option<Jet> {
    if near > range {
        return None;
    }
    let denominator = |d: f64| (c + l * d + q * d * d).max(crate::light::MIN_ATTENUATION_DENOMINATOR as f64);
    let (a_hi, a_lo) = (1.0 / denominator(near), 1.0 / denominator(far));
    let slope = l + 2.0 * q * far; // Q' bound (Q' = (l + 2 q d) d')
    let mut jet = Jet {
        lo: a_lo,
        hi: a_hi,
        d1: slope * a_hi * a_hi,
        d2: 2.0 * slope * slope * a_hi.powi(3) + (2.0 * q + slope / near) * a_hi * a_hi,
        smooth: true,
    };
    if far > range {
        // The range cut-off crosses the triangle: a jump to 0.
        jet = Jet { lo: 0.0, smooth: false, ..jet };
    }
    Some(jet)
}

/// The error bounds of flat and Gouraud shading on one triangle, lit from the
/// front (or from behind where two-sided lighting applies to a back face).
pub fn error_bounds(ctx: &ShadeContext, t: &Corners, front: bool) -> ErrorBounds {
    // The bounds model one material's colour; vertex colours vary it across
    // the triangle, which they do not bound (auto draws such triangles in Phong).
    if t.tints.is_some() {
        return ErrorBounds::UNKNOWN;
    }
    let flip = if front || !ctx.two_sided { 1.0 } else { -1.0 };
    let face = t.face_normal().as_dvec3() * flip;
    // Flipping by ±1 is exact, in f32 or f64: the same normals as shading's.
    let normals = [0, 1, 2].map(|k| corner_normal(t, k, flip as f32).as_dvec3());
    let p = t.positions.map(|p| p.as_dvec3());
    let centre = (p[0] + p[1] + p[2]) / 3.0;
    let radius = p.iter().map(|v| (*v - centre).length()).fold(0.0, f64::max);
    let longest = [(0, 1), (1, 2), (2, 0)].iter().map(|&(i, j)| (p[i] - p[j]).length_squared()).fold(0.0, f64::max);
    // max over the triangle of sum_i b_i |x_i - x|^2 <= D^2 / 3 (Jung).
    let spread = longest / 3.0;
    let Some(axis) = (normals[0] + normals[1] + normals[2]).try_normalize() else { return ErrorBounds::UNKNOWN };
    let cone = normals.iter().map(|n| angle(*n, axis)).fold(0.0, f64::max);
    let flat_cone = cone.max(angle(face, axis));
    if flat_cone >= 0.45 * std::f64::consts::PI {
        return ErrorBounds::UNKNOWN;
    }
    let Some(n_rate) = normal_rate(&p, &normals) else { return ErrorBounds::UNKNOWN };
    let n_rate = n_rate / cone.cos();
    let normal = Direction { at_centre: axis, spread: cone, d1: n_rate, d2: 2.0 * n_rate * n_rate };
    let viewer = match ctx.viewer {
        Viewer::Local(eye) => match Direction::towards(eye.as_dvec3(), centre, radius) {
            Some((d, _, _)) => d,
            None => return ErrorBounds::UNKNOWN,
        },
        Viewer::Infinite(v) => Direction::fixed(v.as_dvec3()),
    };
    let m = &ctx.materials[t.material as usize];
    let mut gouraud = [0.0f64; 3];
    let mut flat = [0.0f64; 3];
    let base = (m.ke + m.ka * ctx.lights.global_ambient).as_dvec3().to_array();
    let (mut value_lo, mut value_hi) = (base, base);
    for light in &ctx.lights.lights {
        let Some(terms) = light_terms(light, m, ctx.model, &normal, &viewer, centre, radius, flat_cone - cone) else { return ErrorBounds::UNKNOWN };
        for term in &terms {
            for c in 0..3 {
                let k = term.coefficient[c];
                gouraud[c] += k * term.gouraud.interpolation_error(spread);
                flat[c] += k * (term.flat_range.1 - term.flat_range.0);
                value_lo[c] += k * term.flat_range.0;
                value_hi[c] += k * term.flat_range.1;
            }
        }
    }
    // Where the colour may exceed 1 clamping adds kinks, and the clamped range
    // bounds both modes (flat clamps its one colour, so its own bound holds too).
    let mut bounds = [0.0f64; 2];
    for c in 0..3 {
        let clamped = value_hi[c].min(1.0) - value_lo[c].min(1.0);
        let (f, g) = if value_hi[c] > 1.0 { (flat[c].min(clamped), clamped) } else { (flat[c], gouraud[c]) };
        bounds = [bounds[0].max(f), bounds[1].max(g)];
    }
    ErrorBounds { flat: (bounds[0] * 255.0) as f32, gouraud: (bounds[1] * 255.0) as f32 }
}

/// The largest rate of change of the interpolated (unnormalised) normal
/// `n(x) = sum b_i(x) N_i` per unit length in the triangle's plane: the
/// spectral norm of the affine map's Jacobian, from the generalised
/// eigenvalue problem `K v = lambda G v` (G the edges' Gram matrix).
fn normal_rate(p: &[DVec3; 3], n: &[DVec3; 3]) -> Option<f64> {
    let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
    let (m1, m2) = (n[1] - n[0], n[2] - n[0]);
    let (g11, g12, g22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let (k11, k12, k22) = (m1.dot(m1), m1.dot(m2), m2.dot(m2));
    let a = g11 * g22 - g12 * g12;
    if a.is_nan() || a <= 0.0 {
        return None;
    }
    let b = -(k11 * g22 + k22 * g11 - 2.0 * k12 * g12);
    let c = k11 * k22 - k12 * k12;
    let disc = (b * b - 4.0 * a * c).max(0.0);
    Some(((-b + disc.sqrt()) / (2.0 * a)).max(0.0).sqrt())
}

/// One light term: its colour coefficient (e.g. `kd Ld`), its jet over the
/// triangle for Gouraud's bound, and its value range over the triangle and
/// the flat cone of normals, for flat's.
#[derive(Clone, Copy, Debug)]
struct Term {
    coefficient: [f64; 3],
    gouraud: Jet,
    flat_range: (f64, f64),
}

const DARK: Jet = Jet { lo: 0.0, hi: 0.0, d1: 0.0, d2: 0.0, smooth: true };

/// One light's three terms: ambient `A S`, diffuse `A S max(N.L, 0)`,
/// specular `A S lobe` where N.L > 0. None where no bound can be given
/// (the light or the eye lies on the triangle).
#[allow(clippy::too_many_arguments)]
fn light_terms(
    light: &Light,
    m: &Material,
    model: SpecularModel,
    normal: &Direction,
    viewer: &Direction,
    centre: DVec3,
    radius: f64,
    flat_extra: f64,
) -> Option<[Term; 3]> {
    let coefficient = |a: Vec3, b: Vec3| (a * b).as_dvec3().to_array();
    let coefficients = [coefficient(m.ka, light.ambient), coefficient(m.kd, light.diffuse), coefficient(m.ks, light.specular)];
    let dark = coefficients.map(|coefficient| Term { coefficient, gouraud: DARK, flat_range: (0.0, 0.0) });
    let (to_light, factor) = match &light.kind {
        LightKind::Directional { direction } => (Direction::fixed(-direction.as_dvec3()), Jet::constant(1.0)),
        LightKind::Point { position, attenuation: att, range } => {
            let (d, near, far) = Direction::towards(position.as_dvec3(), centre, radius)?;
            let Some(a) = attenuation(att.constant as f64, att.linear as f64, att.quadratic as f64, *range as f64, near, far) else { return Some(dark) };
            (d, a)
        }
        LightKind::Spot { position, direction, cos_inner, cos_outer, falloff, attenuation: att, range, .. } => {
            let (d, near, far) = Direction::towards(position.as_dvec3(), centre, radius)?;
            let Some(a) = attenuation(att.constant as f64, att.linear as f64, att.quadratic as f64, *range as f64, near, far) else { return Some(dark) };
            // rho = -L.spot_direction, the cosine between L and the reversed axis.
            let rho = cosine(&d, &Direction::fixed(-direction.as_dvec3()), 0.0);
            let (ci, co) = (*cos_inner as f64, *cos_outer as f64);
            let s = if rho.lo > ci {
                Jet::constant(1.0)
            } else if rho.hi <= co {
                return Some(dark);
            } else if rho.lo > co && rho.hi <= ci {
                let scale = 1.0 / (ci - co);
                power(Jet { lo: (rho.lo - co) * scale, hi: (rho.hi - co) * scale, d1: rho.d1 * scale, d2: rho.d2 * scale, smooth: true }, *falloff as f64)
            } else {
                // A cone edge crosses the triangle: S jumps or kinks somewhere in [0, 1].
                Jet { lo: 0.0, hi: 1.0, d1: 0.0, d2: 0.0, smooth: false }
            };
            (d, a.times(s))
        }
    };
    let lobe = |extra: f64| -> Jet {
        let unknown = Jet { lo: 0.0, hi: 1.0, d1: 0.0, d2: 0.0, smooth: false };
        match model {
            SpecularModel::Blinn => {
                // H = (L + V)/|L + V|: |H'| <= |h'|/|h|, |H''| <= |h''|/|h| + 2|h'|^2/|h|^2,
                // with |h| = 2 cos(gap / 2) = sqrt(2 + 2 cos gap) for the widest gap between L and V.
                let cos_gap = cosine_interval(to_light.at_centre, viewer.at_centre, to_light.spread + viewer.spread).0;
                let h_min = (2.0 + 2.0 * cos_gap).max(0.0).sqrt();
                let Some(h0) = (to_light.at_centre + viewer.at_centre).try_normalize() else { return unknown };
                if h_min < 1e-3 {
                    return unknown;
                }
                let (h1, h2) = (to_light.d1 + viewer.d1, to_light.d2 + viewer.d2);
                let halfway = Direction {
                    at_centre: h0,
                    spread: (to_light.spread + viewer.spread) / h_min,
                    d1: h1 / h_min,
                    d2: h2 / h_min + 2.0 * h1 * h1 / (h_min * h_min),
                };
                power(cosine(normal, &halfway, extra), m.shininess as f64)
            }
            SpecularModel::Phong => {
                // R.V = 2 (N.L)(N.V) - L.V; R stays within twice N's spread plus
                // L's of the reflection of L about N's axis.
                let r0 = (2.0 * normal.at_centre.dot(to_light.at_centre) * normal.at_centre - to_light.at_centre).normalize_or_zero();
                let wobble = 2.0 * (normal.spread + extra) + to_light.spread + viewer.spread;
                let (lo, hi) = cosine_interval(r0, viewer.at_centre, wobble);
                let (nl, nv, lv) = (cosine(normal, &to_light, 0.0), cosine(normal, viewer, 0.0), cosine(&to_light, viewer, 0.0));
                let r_dot_v = Jet {
                    lo,
                    hi,
                    d1: 2.0 * (nl.d1 + nv.d1) + lv.d1,
                    d2: 2.0 * (nl.d2 + 2.0 * nl.d1 * nv.d1 + nv.d2) + lv.d2,
                    smooth: true,
                };
                power(r_dot_v, m.shininess as f64)
            }
        }
    };
    // max(N.L, 0) has a kink, and the specular gate a jump, where N.L crosses 0.
    let lit = |nl: Jet, term: Jet| -> Jet {
        if nl.hi <= 0.0 {
            DARK
        } else if nl.lo <= 0.0 {
            Jet { lo: 0.0, hi: term.hi, d1: 0.0, d2: 0.0, smooth: false }
        } else {
            term
        }
    };
    let (n_dot_l, n_dot_l_flat) = (cosine(normal, &to_light, 0.0), cosine(normal, &to_light, flat_extra));
    let range = |j: Jet| (j.lo.max(0.0), j.hi.max(0.0));
    let gouraud = [factor, factor.times(lit(n_dot_l, n_dot_l)), factor.times(lit(n_dot_l, lobe(0.0)))];
    let flat = [factor, factor.times(lit(n_dot_l_flat, n_dot_l_flat)), factor.times(lit(n_dot_l_flat, lobe(flat_extra)))];
    Some([0, 1, 2].map(|k| Term { coefficient: coefficients[k], gouraud: gouraud[k], flat_range: range(flat[k]) }))
}
