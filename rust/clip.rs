//! Clipping in homogeneous clip space (SPEC.md 'Rasterisation rules'): every
//! triangle is cut at the near plane, so nothing behind the camera wraps
//! around, and at a guard band far outside the viewport, so that snapped
//! window coordinates stay small enough for exact 64-bit edge functions.
//! Sutherland-Hodgman over the planes in a fixed order; each new vertex is
//! interpolated from the edge's inside end, so the two triangles that share
//! an edge cut it at the same point.

use glam::{DVec3, DVec4};

/// Guard band half-width beyond the viewport, in pixels. With snapped
/// coordinates below 2^29 sub-pixel units, edge-function products stay
/// below 2^61 (setup.rs).
pub const GUARD_BAND_PIXELS: f64 = (1u32 << 20) as f64;

/// The most vertices a triangle has after clipping against the five planes.
pub const MAX_CLIPPED: usize = 3 + 5;

/// A vertex of a clipped polygon: its clip-space position and its
/// barycentric weights over the original triangle's three vertices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClipVertex {
    pub clip: DVec4,
    pub bary: DVec3,
}

/// The clip planes for one viewport.
#[derive(Clone, Copy, Debug)]
pub struct ClipPlanes {
    gx: f64,
    gy: f64,
}

impl ClipPlanes {
    pub fn new(width: u32, height: u32) -> ClipPlanes {
        ClipPlanes {
            gx: 1.0 + 2.0 * GUARD_BAND_PIXELS / width as f64,
            gy: 1.0 + 2.0 * GUARD_BAND_PIXELS / height as f64,
        }
    }

    /// Signed distances to the planes, inside where >= 0, in clipping order:
    /// near (z >= -w), then the guard band's left, right, bottom and top.
    #[inline]
    pub fn distances(&self, c: DVec4) -> [f64; 5] {
        [c.z + c.w, self.gx * c.w + c.x, self.gx * c.w - c.x, self.gy * c.w + c.y, self.gy * c.w - c.y]
    }

    #[inline]
    pub fn inside(&self, c: DVec4) -> bool {
        self.distances(c).iter().all(|&d| d >= 0.0)
    }
}

/// True where the whole triangle lies outside one plane of the view frustum
/// (or behind the near plane, or beyond the far plane), so it covers no pixel
/// and no depth test could pass.
#[inline]
pub fn outside_frustum(c: &[DVec4; 3]) -> bool {
    let all = |f: fn(&DVec4) -> bool| c.iter().all(f);
    all(|v| v.x > v.w) || all(|v| -v.x > v.w) || all(|v| v.y > v.w) || all(|v| -v.y > v.w) || all(|v| v.z > v.w) || all(|v| v.z < -v.w)
}

/// Clip a triangle against the planes; writes the polygon into `out` and
/// returns its vertex count (0, or 3 to MAX_CLIPPED).
pub fn clip_triangle(planes: &ClipPlanes, tri: &[DVec4; 3], out: &mut [ClipVertex; MAX_CLIPPED]) -> usize {
    let mut a = [ClipVertex { clip: DVec4::ZERO, bary: DVec3::ZERO }; MAX_CLIPPED];
    for (k, c) in tri.iter().enumerate() {
        a[k] = ClipVertex { clip: *c, bary: DVec3::AXES[k] };
    }
    let mut n = 3;
    for plane in 0..5 {
        let mut m = 0;
        for i in 0..n {
            let (p, q) = (a[i], a[(i + 1) % n]);
            let (dp, dq) = (planes.distances(p.clip)[plane], planes.distances(q.clip)[plane]);
            if dp >= 0.0 {
                out[m] = p;
                m += 1;
            }
            if (dp >= 0.0) != (dq >= 0.0) {
                // Interpolate from the inside end, whichever way the edge runs.
                let (inside, outside, di, do_) = if dp >= 0.0 { (p, q, dp, dq) } else { (q, p, dq, dp) };
                let t = di / (di - do_);
                out[m] = ClipVertex {
                    clip: inside.clip + (outside.clip - inside.clip) * t,
                    bary: inside.bary + (outside.bary - inside.bary) * t,
                };
                m += 1;
            }
        }
        n = m;
        if n < 3 {
            return 0;
        }
        a[..n].copy_from_slice(&out[..n]);
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_plane_cuts_a_triangle_into_a_quad() {
        let planes = ClipPlanes::new(100, 100);
        // Perspective-like clip coords: w = -z_view; one vertex behind the camera.
        let tri = [DVec4::new(0.0, 0.0, 1.0, 2.0), DVec4::new(1.0, 0.0, 1.0, 2.0), DVec4::new(0.0, 1.0, -3.0, -1.0)];
        let mut out = [ClipVertex { clip: DVec4::ZERO, bary: DVec3::ZERO }; MAX_CLIPPED];
        let n = clip_triangle(&planes, &tri, &mut out);
        assert_eq!(n, 4);
        for v in &out[..n] {
            assert!(v.clip.z + v.clip.w >= -1e-12, "{v:?}");
            assert!(v.clip.w > 0.0, "nothing behind the camera survives");
            // The barycentric weights reproduce the position.
            let p = tri[0] * v.bary.x + tri[1] * v.bary.y + tri[2] * v.bary.z;
            assert!((p - v.clip).length() < 1e-12);
        }
    }

    #[test]
    fn wholly_behind_is_dropped_and_inside_is_kept() {
        let planes = ClipPlanes::new(100, 100);
        let mut out = [ClipVertex { clip: DVec4::ZERO, bary: DVec3::ZERO }; MAX_CLIPPED];
        let behind = [DVec4::new(0.0, 0.0, -3.0, -1.0), DVec4::new(1.0, 0.0, -3.0, -1.0), DVec4::new(0.0, 1.0, -3.0, -1.0)];
        assert_eq!(clip_triangle(&planes, &behind, &mut out), 0);
        assert!(outside_frustum(&behind));
        let inside = [DVec4::new(0.0, 0.0, 0.0, 1.0), DVec4::new(0.5, 0.0, 0.0, 1.0), DVec4::new(0.0, 0.5, 0.0, 1.0)];
        assert_eq!(clip_triangle(&planes, &inside, &mut out), 3);
        assert_eq!(out[1].clip, inside[1]);
    }

    #[test]
    fn shared_edge_is_cut_at_the_same_point_both_ways() {
        let planes = ClipPlanes::new(64, 64);
        let a = DVec4::new(0.3, 0.1, 0.5, 1.0);
        let b = DVec4::new(-0.2, 0.4, -2.7, -0.9);
        let mut o1 = [ClipVertex { clip: DVec4::ZERO, bary: DVec3::ZERO }; MAX_CLIPPED];
        let mut o2 = o1;
        let n1 = clip_triangle(&planes, &[a, b, DVec4::new(0.9, 0.9, 0.1, 1.0)], &mut o1);
        let n2 = clip_triangle(&planes, &[b, a, DVec4::new(-0.9, -0.9, 0.1, 1.0)], &mut o2);
        let cut = |o: &[ClipVertex]| o.iter().map(|v| v.clip).find(|c| (c.z + c.w).abs() < 1e-9).unwrap();
        assert_eq!(cut(&o1[..n1]), cut(&o2[..n2]));
    }
}
