//! Triangulating the polygons that OBJ faces may be: a fan where the polygon
//! is convex, ear clipping where it is not (a fan over a concave polygon
//! would fill its notches).

use glam::{DVec2, DVec3, Vec3};

/// Triangles (as indices into `poly`) covering the simple polygon `poly`,
/// wound as the polygon is. Collinear or degenerate polygons still get a
/// fan, whose zero-area triangles the renderer skips.
pub fn triangulate(poly: &[Vec3], out: &mut Vec<[usize; 3]>) {
    let n = poly.len();
    if n < 3 {
        return;
    }
    let fan = |out: &mut Vec<[usize; 3]>| out.extend((1..n - 1).map(|k| [0, k, k + 1]));
    if n == 3 {
        return fan(out);
    }
    // Project onto the plane of the Newell normal, keeping the winding.
    let p: Vec<DVec3> = poly.iter().map(|v| v.as_dvec3()).collect();
    let normal = (0..n).fold(DVec3::ZERO, |acc, i| acc + p[i].cross(p[(i + 1) % n]));
    let Some(normal) = normal.try_normalize() else { return fan(out) };
    let u = normal.any_orthonormal_vector();
    let w = normal.cross(u);
    let q: Vec<DVec2> = p.iter().map(|v| DVec2::new(v.dot(u), v.dot(w))).collect();
    let turn = |a: DVec2, b: DVec2, c: DVec2| (b - a).perp_dot(c - b);
    if (0..n).all(|i| turn(q[i], q[(i + 1) % n], q[(i + 2) % n]) >= 0.0) {
        return fan(out);
    }
    ear_clip(&q, out);
}

/// Point-in-triangle tests ear clipping may spend on one polygon: simple
/// polygons need far fewer, but a self-intersecting one (which has no right
/// answer) can need a cubic number, and one long `f` line in an untrusted
/// file must not stall the loader. Past it, what is left is fanned.
const EAR_TEST_BUDGET: usize = 20_000_000;

/// Ear clipping of a counter-clockwise polygon in the plane.
fn ear_clip(q: &[DVec2], out: &mut Vec<[usize; 3]>) {
    let mut left: Vec<usize> = (0..q.len()).collect();
    let cross = |a: DVec2, b: DVec2, c: DVec2| (b - a).perp_dot(c - a);
    let mut i = 0;
    let mut misses = 0;
    let mut spent = 0usize;
    while left.len() > 3 {
        if spent > EAR_TEST_BUDGET {
            out.extend((1..left.len() - 1).map(|k| [left[0], left[k], left[k + 1]]));
            return;
        }
        spent += left.len();
        let m = left.len();
        let (a, b, c) = (left[(i + m - 1) % m], left[i % m], left[(i + 1) % m]);
        let convex = cross(q[a], q[b], q[c]) > 0.0;
        let empty = convex
            && left.iter().all(|&k| {
                k == a || k == b || k == c || {
                    let p = q[k];
                    !(cross(q[a], q[b], p) >= 0.0 && cross(q[b], q[c], p) >= 0.0 && cross(q[c], q[a], p) >= 0.0)
                }
            });
        if empty || misses >= m {
            // An ear; or, where none is left (a self-touching polygon), the best we can do.
            out.push([a, b, c]);
            left.remove(i % m);
            misses = 0;
        } else {
            i += 1;
            misses += 1;
        }
        i %= left.len();
    }
    out.push([left[0], left[1], left[2]]);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(poly: &[Vec3], tris: &[[usize; 3]]) -> f32 {
        tris.iter().map(|t| (poly[t[1]] - poly[t[0]]).cross(poly[t[2]] - poly[t[0]]).z * 0.5).sum()
    }

    #[test]
    fn convex_polygon_is_a_fan() {
        let poly: Vec<Vec3> = (0..1000).map(|k| {
            let a = std::f32::consts::TAU * k as f32 / 1000.0;
            Vec3::new(a.cos(), a.sin(), 0.0)
        }).collect();
        let mut t = Vec::new();
        triangulate(&poly, &mut t);
        assert_eq!(t.len(), 998);
        assert!(t.iter().all(|t| t[0] == 0));
    }

    #[test]
    fn self_intersecting_polygons_triangulate_in_bounded_time() {
        // A 6000-vertex scribble: no right answer, but at most EAR_TEST_BUDGET
        // tests (then a fan of the rest), and n - 2 triangles.
        let mut rng = crate::test_rng::XorShift(0x2545f4914f6cdd1d);
        let mut next = || rng.unit_f32();
        let poly: Vec<Vec3> = (0..6000).map(|_| Vec3::new(next(), next(), 0.0)).collect();
        let mut t = Vec::new();
        triangulate(&poly, &mut t);
        assert_eq!(t.len(), 5998);
    }

    #[test]
    fn star_is_clipped_not_fanned() {
        // A 5-pointed star: a fan from a notch vertex would cover area outside it.
        let poly: Vec<Vec3> = (0..10).map(|k| {
            let a = std::f32::consts::TAU * k as f32 / 10.0;
            let r = if k % 2 == 0 { 1.0 } else { 0.4 };
            Vec3::new(r * a.cos(), r * a.sin(), 0.0)
        }).collect();
        let mut t = Vec::new();
        triangulate(&poly, &mut t);
        assert_eq!(t.len(), 8);
        let exact: f32 = (0..10).map(|i| poly[i].cross(poly[(i + 1) % 10]).z * 0.5).sum();
        assert!((area(&poly, &t) - exact).abs() < 1e-5);
        // Every triangle is wound like the polygon (none flipped to fill a notch).
        assert!(t.iter().all(|t| (poly[t[1]] - poly[t[0]]).cross(poly[t[2]] - poly[t[0]]).z > 0.0));
    }
}
