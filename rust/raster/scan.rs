//! Span walking: each screen band walks the rows of the triangles binned to
//! it, depth-tests each covered pixel centre before shading it, and writes
//! colour, linear colour and depth. Generic over the shading mode, so each
//! mode's pixel loop is compiled on its own with no per-pixel branch on it.

use super::setup::Setup;

/// Where in `VertexAttributes` the view depth is; world position is 0..3.
pub const VIEW_DEPTH: usize = 3;
use glam::Vec3;

/// The rows `[y0, y0 + rows)` of the frame buffers, owned by one thread at a time.
pub struct Band<'a> {
    pub y0: usize,
    pub rows: usize,
    pub width: usize,
    pub rgb: &'a mut [u8],
    /// NDC depth of the nearest surface so far, cleared to the far value 1.
    pub zbuf: &'a mut [f32],
    pub linear: Option<&'a mut [f32]>,
    pub depth: Option<&'a mut [f32]>,
    /// The id of the triangle drawn at each pixel, -1 where none.
    pub ids: Option<&'a mut [i64]>,
    /// The perspective-correct weights `b` of the triangle drawn at each pixel, -1 where none.
    pub bary: Option<&'a mut [f32]>,
    /// The clamped colour before quantisation (for the sRGB and 16-bit encodings).
    pub colour: Option<&'a mut [f32]>,
}

impl Band<'_> {
    /// Clear to the background: colour, the far depth 1, and `inf` view
    /// depth. The buffers arrive zeroed, so a black background costs nothing.
    pub fn clear(&mut self, background: Vec3) {
        fn fill<T: Copy + PartialEq + Default>(buf: &mut [T], px: [T; 3], width: usize) {
            if px == [T::default(); 3] {
                return;
            }
            let row: Vec<T> = px.iter().copied().cycle().take(3 * width).collect();
            for r in buf.chunks_exact_mut(3 * width) {
                r.copy_from_slice(&row);
            }
        }
        fill(self.rgb, background.to_array().map(quantise), self.width);
        self.zbuf.fill(1.0);
        if let Some(l) = self.linear.as_deref_mut() {
            fill(l, background.to_array(), self.width);
        }
        if let Some(d) = self.depth.as_deref_mut() {
            d.fill(f32::INFINITY);
        }
        if let Some(ids) = self.ids.as_deref_mut() {
            ids.fill(-1);
        }
        if let Some(b) = self.bary.as_deref_mut() {
            b.fill(-1.0);
        }
        if let Some(c) = self.colour.as_deref_mut() {
            fill(c, background.clamp(Vec3::ZERO, Vec3::ONE).to_array(), self.width);
        }
    }
}

/// What a shading mode computes at a covered pixel from the original
/// vertices' perspective-correct weights `b` and the fragment, the unclamped
/// linear colour and the colour to quantise (clamped as SPEC.md says per mode).
pub trait PixelShader<T>: Sync {
    fn shade(&self, tri: &T, b: [f32; 3], frag: &Fragment) -> (Vec3, Vec3);
}

/// Where a fragment is: its offset from the planes' origin and `1 / q` (= w).
pub struct Fragment<'a> {
    pub setup: &'a Setup,
    pub fx: f32,
    pub fy: f32,
    pub inv_q: f32,
}

impl Fragment<'_> {
    /// Attribute `j` of `VertexAttributes`, interpolated perspective-correctly.
    #[inline(always)]
    pub fn attribute(&self, j: usize) -> f32 {
        self.setup.attr[j].at(self.fx, self.fy) * self.inv_q
    }
}

/// A set-up triangle together with what its shader reads.
pub trait Shaded {
    fn setup(&self) -> &Setup;
    /// The id written to the id buffer.
    fn id(&self) -> i64;
}

/// SPEC.md 'Conventions': 8-bit output is round(clamp(c, 0, 1) * 255).
#[inline(always)]
pub fn quantise(c: f32) -> u8 {
    (c.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// Rasterise one triangle into the band.
#[inline]
pub fn scan_triangle<T: Shaded, S: PixelShader<T>>(tri: &T, shader: &S, band: &mut Band) {
    let s = tri.setup();
    let first = (s.coverage.first_row as usize).max(band.y0);
    let last = (s.coverage.last_row as usize).min(band.y0 + band.rows - 1);
    let [ox, oy] = s.origin;
    if first > last {
        return;
    }
    let mut walk = s.coverage.walk(first as i32);
    for y in first..=last {
        let (x0, x1) = walk.next_span();
        let fy = y as f32 + 0.5 - oy;
        let row = (y - band.y0) * band.width;
        for x in x0 as usize..x1 as usize {
            let fx = x as f32 + 0.5 - ox;
            let i = row + x;
            let z = s.z.at(fx, fy);
            // The `less` test, written so that a NaN depth fails it too.
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(z < band.zbuf[i]) {
                continue;
            }
            let q = 1.0 / s.q.at(fx, fy);
            let b = [s.u[0].at(fx, fy) * q, s.u[1].at(fx, fy) * q, s.u[2].at(fx, fy) * q];
            let frag = Fragment { setup: s, fx, fy, inv_q: q };
            let (linear, clamped) = shader.shade(tri, b, &frag);
            band.zbuf[i] = z;
            band.rgb[3 * i] = quantise(clamped.x);
            band.rgb[3 * i + 1] = quantise(clamped.y);
            band.rgb[3 * i + 2] = quantise(clamped.z);
            if let Some(l) = band.linear.as_deref_mut() {
                l[3 * i..3 * i + 3].copy_from_slice(&linear.to_array());
            }
            if let Some(d) = band.depth.as_deref_mut() {
                d[i] = frag.attribute(VIEW_DEPTH);
            }
            if let Some(ids) = band.ids.as_deref_mut() {
                ids[i] = tri.id();
            }
            if let Some(out) = band.bary.as_deref_mut() {
                out[3 * i..3 * i + 3].copy_from_slice(&b);
            }
            if let Some(c) = band.colour.as_deref_mut() {
                c[3 * i..3 * i + 3].copy_from_slice(&clamped.to_array());
            }
        }
    }
}
