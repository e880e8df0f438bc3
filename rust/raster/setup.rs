//! Triangle setup (SPEC.md 'Rasterisation rules'): window positions snapped
//! to 1/256 pixel, integer edge functions, the top-left fill rule, and the
//! planes that the span walker evaluates at pixel centres for perspective-
//! correct barycentrics and depth.

use crate::lanes::{Lanes, Mask, Real, LANES};
use glam::{DVec3, DVec4};

/// Sub-pixel precision: 8 bits, as GL implementations and Direct3D use.
pub const SUBPIXEL_BITS: u32 = 8;
pub const SUBPIXEL: i64 = 1 << SUBPIXEL_BITS;
const HALF_PIXEL: i64 = SUBPIXEL / 2;

/// A vertex in window space: snapped position in sub-pixel units (x right,
/// y down, pixel (i, j) centred at (256 i + 128, 256 j + 128)), NDC depth,
/// and 1 / w_clip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindowVertex {
    pub x: i64,
    pub y: i64,
    pub z: f64,
    pub inv_w: f64,
}

/// The viewport transform of SPEC.md 'Conventions', then the snap:
/// `x_w = (x/w + 1) (W/2)`, `y_w = (1 - y/w) (H/2)`, `X = floor(256 x_w + 1/2)`.
#[inline]
pub fn to_window(c: DVec4, width: f64, height: f64) -> WindowVertex {
    let snap = |v: f64| floor_to_int(v * SUBPIXEL as f64 + 0.5);
    WindowVertex {
        x: snap((c.x / c.w + 1.0) * (0.5 * width)),
        y: snap((1.0 - c.y / c.w) * (0.5 * height)),
        z: c.z / c.w,
        inv_w: 1.0 / c.w,
    }
}

/// `x.floor() as i64` without a call to libm's `floor` (the x86-64
/// baseline has no rounding instruction): truncate, then step down where
/// that rounded up. The same for every input, NaN and infinities included.
#[inline(always)]
fn floor_to_int(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// Twice the signed area in window space (y down): negative for a triangle
/// that is counter-clockwise in NDC, that is front-facing (SPEC.md).
#[inline]
pub fn signed_area2(v: &[WindowVertex; 3]) -> i64 {
    (v[1].x - v[0].x) * (v[2].y - v[0].y) - (v[2].x - v[0].x) * (v[1].y - v[0].y)
}

/// One edge a -> b of a triangle whose interior is where the edge function
/// `E(P) = (Xb - Xa)(Py - Ya) - (Yb - Ya)(Px - Xa)` is positive.
#[derive(Clone, Copy, Debug)]
struct Edge {
    /// dE/dPx = -(Yb - Ya), dE/dPy = Xb - Xa, in sub-pixel units.
    a: i64,
    b: i64,
    /// `E + bias` at the centre of pixel (0, 0): `a (128 - Xa) + b (128 - Ya) + bias`,
    /// where the bias is 0 for a top or left edge and -1 otherwise, so that a
    /// centre is inside exactly where `E + bias >= 0`.
    c: i64,
}

impl Edge {
    fn new(from: &WindowVertex, to: &WindowVertex) -> Edge {
        let (dx, dy) = (to.x - from.x, to.y - from.y);
        let bias = if is_top_left(dx, dy) { 0 } else { -1 };
        Edge { a: -dy, b: dx, c: -dy * (HALF_PIXEL - from.x) + dx * (HALF_PIXEL - from.y) + bias }
    }

    /// `E + bias` at the centre of pixel (0, y), over 1: the x-slope is `256 a` a pixel.
    #[inline]
    fn at_row(&self, y: i64) -> i64 {
        self.c + SUBPIXEL * self.b * y
    }

    /// Whether the centre of pixel (x, y) is on the edge's inner side.
    #[inline(always)]
    fn covers(&self, x: i64, y: i64) -> bool {
        self.at_row(y) + SUBPIXEL * self.a * x >= 0
    }
}

/// The top-left fill rule, the one place it is decided. With the interior on
/// the positive side, the interior lies below (+y) a horizontal edge running
/// +x, the top edge; and to the right of an edge running up the screen (-y),
/// a left edge.
#[inline]
pub fn is_top_left(dx: i64, dy: i64) -> bool {
    (dy == 0 && dx > 0) || dy < 0
}

/// floor(n / d) and ceil(n / d) for d > 0.
#[inline]
fn floor_div(n: i64, d: i64) -> i64 {
    n.div_euclid(d)
}
#[inline]
fn ceil_div(n: i64, d: i64) -> i64 {
    -((-n).div_euclid(d))
}

/// Exact pixel coverage of a triangle: the rows it touches, and per row the
/// span of pixel centres inside all three edges.
#[derive(Clone, Copy, Debug)]
pub struct Coverage {
    edges: [Edge; 3],
    /// Per edge, the span walker's step a row: the quotient and remainder
    /// of its bound's change (computed once, at setup).
    steps: [[i64; 2]; 3],
    pub first_row: i32,
    pub last_row: i32,
    width: i32,
    /// The first column of pixel centres it may cover (`columns`); a
    /// narrow triangle's count of columns from there (at most `LANES`),
    /// walked a row at a time by `lanes`, and 0 for the others.
    first_col: i32,
    narrow_cols: i32,
    /// The last column of pixel centres it may cover.
    last_col: i32,
}

/// The bounds of a narrow triangle, in sub-pixel units: its vertices' box
/// is less than `LANES` pixels wide and `NARROW_ROWS` tall. Its edge
/// functions then stay within i32 over every lane of its rows: `|a| < 2^14`
/// and `|b| < 2^11`, times centres within 2^12 sub-pixels of a vertex across
/// and 2^14 + 2^8 down, summed, are below 2^27.
const NARROW_WIDTH: i64 = LANES as i64 * SUBPIXEL;
const NARROW_ROWS: i64 = 64;

/// A triangle whose box holds at most this many pixel centres has each of
/// them tested at setup, and is not drawn where it covers none: a mesh of
/// triangles near a pixel in size has many that fall between centres (the
/// Armadillo at 1920x1080 sets up 126,992 front faces where it set up
/// 148,505), and the rest of setup costs many times these few tests.
const TINY_CENTRES: i64 = 4;

/// `Prepared::nearest_depth`'s bound on the walker's rounding, relative to
/// the magnitudes it sums: 2^-20, sixteen times one f32 rounding's 2^-24.
const DEPTH_SLACK: f64 = 1.0 / (1u64 << 20) as f64;

impl Coverage {
    /// The first and last columns of pixel centres it may cover, on screen.
    #[inline(always)]
    pub fn columns(&self) -> (usize, usize) {
        (self.first_col as usize, self.last_col as usize)
    }

    /// The pixels `[x0, x1)` of row `y` whose centres are covered (possibly
    /// empty), computed directly: the oracle the span walker is tested against.
    #[cfg(test)]
    pub fn span(&self, y: i32) -> (i32, i32) {
        let (mut lo, mut hi) = (0i64, self.width as i64 - 1);
        for e in &self.edges {
            // E + bias at the centre of pixel x is 256 a x + k.
            let k = e.at_row(y as i64);
            let step = SUBPIXEL * e.a;
            if e.a > 0 {
                lo = lo.max(ceil_div(-k, step));
            } else if e.a < 0 {
                hi = hi.min(floor_div(k, -step));
            } else if k < 0 {
                return (0, 0);
            }
        }
        if lo > hi {
            (0, 0)
        } else {
            (lo as i32, hi as i32 + 1)
        }
    }

    /// The spans of rows `y0, y0 + 1, ...`, walked incrementally; for a
    /// triangle that is not narrow (a narrow one has no steps: `lanes`).
    #[inline]
    pub fn walk(&self, y0: i32) -> SpanWalker {
        debug_assert!(self.narrow_cols == 0, "a narrow triangle is walked by `lanes`");
        let mut bounds = [Bound { kind: BoundKind::Row, q: 0, r: 0, dq: 0, dr: 0, s: 1 }; 3];
        for (bound, (e, step)) in bounds.iter_mut().zip(self.edges.iter().zip(&self.steps)) {
            let k = e.at_row(y0 as i64);
            // A lower bound ceil(-k / s) = floor((s - 1 - k) / s); an upper bound floor(k / s).
            let (kind, s, m) = match e.a.signum() {
                1 => (BoundKind::Lower, SUBPIXEL * e.a, SUBPIXEL * e.a - 1 - k),
                -1 => (BoundKind::Upper, -SUBPIXEL * e.a, k),
                _ => (BoundKind::Row, 1, k),
            };
            let q = m.div_euclid(s);
            *bound = Bound { kind, q, r: m - q * s, dq: step[0], dr: step[1], s };
        }
        SpanWalker { bounds, width: self.width as i64 }
    }

    /// A narrow triangle's rows from `y0` as lane masks over its columns
    /// (`first_col` and the `LANES - 1` after it); None for a triangle that
    /// is not narrow, whose spans `walk` gives.
    #[inline(always)]
    pub fn lanes(&self, y0: i32) -> Option<(i32, LaneWalker)> {
        if self.narrow_cols == 0 {
            return None;
        }
        let x0 = self.first_col as i64;
        let edge = |e: &Edge| -> ([i32; LANES], i32) {
            // E + bias at the centres of (x0 + k, y0): exact in i32 (NARROW_WIDTH), and so its steps.
            let (at, per_col) = ((e.at_row(y0 as i64) + SUBPIXEL * e.a * x0) as i32, (SUBPIXEL * e.a) as i32);
            (std::array::from_fn(|k| at + per_col * k as i32), (SUBPIXEL * e.b) as i32)
        };
        let [(e0, s0), (e1, s1), (e2, s2)] = [edge(&self.edges[0]), edge(&self.edges[1]), edge(&self.edges[2])];
        Some((self.first_col, LaneWalker { e: [e0, e1, e2], step: [s0, s1, s2], cols: Mask::first(self.narrow_cols as usize) }))
    }

    /// Whether the centre of pixel (x, y) is covered: the same decision as
    /// `span`, by direct evaluation (tests hold the two to each other).
    #[cfg(test)]
    pub fn covers(&self, x: i32, y: i32) -> bool {
        self.edges.iter().all(|e| e.covers(x as i64, y as i64))
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum BoundKind {
    /// The edge bounds the span from the left: x >= q.
    Lower,
    /// From the right: x <= q.
    Upper,
    /// A horizontal edge: the whole row is in where q (its E) >= 0.
    Row,
}

/// One edge's bound `q = floor(M / s)` with `M` growing by a constant per
/// row, kept as quotient `q` and remainder `r` (the classic exact edge walk:
/// no division per row).
#[derive(Clone, Copy, Debug)]
struct Bound {
    kind: BoundKind,
    q: i64,
    r: i64,
    dq: i64,
    dr: i64,
    s: i64,
}

/// The spans of consecutive rows of one triangle, the same as `Coverage::span`.
pub struct SpanWalker {
    bounds: [Bound; 3],
    width: i64,
}

impl SpanWalker {
    /// The span `[x0, x1)` of the current row (possibly empty); then step to the next row.
    #[inline]
    pub fn next_span(&mut self) -> (i32, i32) {
        let (mut lo, mut hi, mut row_in) = (0i64, self.width - 1, true);
        for b in &mut self.bounds {
            // Selects, not a branch on the kind (which differs from triangle to triangle).
            lo = lo.max(if b.kind == BoundKind::Lower { b.q } else { i64::MIN });
            hi = hi.min(if b.kind == BoundKind::Upper { b.q } else { i64::MAX });
            row_in &= b.kind != BoundKind::Row || b.q >= 0;
            // The remainder's carry as a mask (all ones where r reaches s; r < 2s),
            // not a branch: which rows carry follows the edge's slope, and a branch
            // on it was mispredicted often enough to be the loop's hottest line
            // (docs/profile.md, fifteenth round).
            b.q += b.dq;
            b.r += b.dr;
            let carry = (b.s - 1 - b.r) >> 63;
            b.r -= b.s & carry;
            b.q -= carry;
        }
        if row_in && lo <= hi {
            (lo as i32, hi as i32 + 1)
        } else {
            (0, 0)
        }
    }
}

/// The rows of a narrow triangle, `LANES` columns at a time: each edge's
/// `E + bias` per lane, stepped a row by adding `256 b`, and covered where
/// all three are non-negative (the same decision as `Coverage::span`).
pub struct LaneWalker {
    e: [[i32; LANES]; 3],
    step: [i32; 3],
    /// The triangle's columns among the lanes.
    cols: Mask,
}

impl LaneWalker {
    /// The lanes of the current row whose centres are covered; then step to the next row.
    #[inline(always)]
    pub fn next_row(&mut self) -> Mask {
        let [e0, e1, e2] = &mut self.e;
        // Sign bits: a lane is covered where no edge function is negative.
        let covered = Mask::from_array(std::array::from_fn(|k| !((e0[k] | e1[k] | e2[k]) >> 31) as u32)) & self.cols;
        for (e, step) in self.e.iter_mut().zip(self.step) {
            e.iter_mut().for_each(|v| *v += step);
        }
        covered
    }
}

/// An affine function of the pixel-centre position, relative to an origin.
#[derive(Clone, Copy, Debug, Default)]
pub struct Plane {
    pub at_origin: f32,
    pub dx: f32,
    pub dy: f32,
}

impl Plane {
    /// The row's part first: along a span it is the same, so the span loop
    /// computes it once a row.
    #[inline(always)]
    pub fn at(&self, x: f32, y: f32) -> f32 {
        (self.at_origin + self.dy * y) + self.dx * x
    }

    /// `at` for a span step's pixels of one row.
    #[inline(always)]
    pub fn at_lanes(&self, x: Lanes, y: f32) -> Lanes {
        Lanes::splat(self.at_origin + self.dy * y) + Lanes::splat(self.dx) * x
    }
}

/// Everything the span walker needs of one (sub-)triangle's geometry.
#[derive(Clone, Copy, Debug)]
pub struct Setup {
    pub coverage: Coverage,
    /// Pixel-space origin of the planes: a point of the triangle's bounding
    /// box on screen, so that plane evaluations never add large offsets.
    pub origin: [f32; 2],
    pub planes: Planes,
    /// Front-facing (counter-clockwise in NDC).
    pub front: bool,
}

/// Where each plane is in `Planes`: NDC depth, linear in screen space; `q`;
/// the weights `u_i`, where `u_i / q` are the perspective-correct
/// barycentric weights of the *original* triangle's vertices (SPEC.md: as GL
/// interpolates); and the attributes of `VertexAttributes`, `attr_j / q`
/// interpolated perspective-correctly through planes of their own.
const Z: usize = 0;
const Q: usize = 1;
const U: usize = 2;
const ATTR: usize = 5;
/// The planes, with one spare so that setup's loop over them is a whole
/// number of 256-bit vectors of f64.
const PLANES: usize = ATTR + ATTRIBUTES + 1;
// `Prepared::finish` writes a vertex's row of plane values in this order.
const _: () = assert!(Z == 0 && Q == 1 && U == 2 && ATTR == 5 && ATTRIBUTES == 6 && PLANES == 12);

/// A triangle's planes as a structure of arrays, so that setup computes
/// them together (its loop over them vectorises); indexed by `Z`, `Q`, `U`, `ATTR`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Planes {
    at_origin: [f32; PLANES],
    dx: [f32; PLANES],
    dy: [f32; PLANES],
}

impl Planes {
    #[inline(always)]
    fn get(&self, i: usize) -> Plane {
        Plane { at_origin: self.at_origin[i], dx: self.dx[i], dy: self.dy[i] }
    }
}

impl Setup {
    /// NDC depth.
    #[inline(always)]
    pub fn z(&self) -> Plane {
        self.planes.get(Z)
    }
    /// `q`, the sum of the weights `u_i`.
    #[inline(always)]
    pub fn q(&self) -> Plane {
        self.planes.get(Q)
    }
    /// The weight `u_i` of the original triangle's vertex `i`.
    #[inline(always)]
    pub fn u(&self, i: usize) -> Plane {
        self.planes.get(U + i)
    }
    /// Attribute `j` of `VertexAttributes`, over `q`.
    #[inline(always)]
    pub fn attr(&self, j: usize) -> Plane {
        self.planes.get(ATTR + j)
    }
}

/// How many attributes get planes of their own: world position x, y, z,
/// view depth, and texture coordinates u, v. Interpolating them as `sum b_i p_i` would cancel
/// catastrophically in f32 on a triangle much larger than its distance to
/// the camera (a ground plane reaching to the horizon); their planes, taken
/// about an origin on screen, do not.
pub const ATTRIBUTES: usize = 6;
pub type VertexAttributes = [f64; ATTRIBUTES];

/// A triangle that may cover pixel centres, its edges directed: the cheap
/// integer half of setup, done before anything else is computed.
#[derive(Clone, Copy, Debug)]
pub struct Prepared {
    pub coverage: Coverage,
    v: [WindowVertex; 3],
    /// A clipped piece's vertices as barycentric weights over the original
    /// triangle's; None for the original triangle itself.
    bary: Option<[DVec3; 3]>,
    area: i64,
    pub front: bool,
}

/// A triangle's doubled signed area and whether it is front-facing; None
/// where it is not drawn: zero area, or a back face culled.
/// The test as first written: clippy's shorter form gave setup 39 more
/// instructions (docs/profile.md, thirty-first round).
#[inline(always)]
#[allow(clippy::nonminimal_bool)]
fn facing(v: &[WindowVertex; 3], cull_back: bool) -> Option<(i64, bool)> {
    let area = signed_area2(v);
    let front = area < 0;
    (area != 0 && !(cull_back && !front)).then_some((area, front))
}

/// The lowest and highest window heights of `v`'s vertices (sub-pixel units).
#[inline(always)]
pub fn y_extent(v: &[WindowVertex]) -> (i64, i64) {
    v.iter().fold((i64::MAX, i64::MIN), |(lo, hi), p| (lo.min(p.y), hi.max(p.y)))
}

/// The first and last image rows (of `height`; or columns, of the width)
/// whose pixel centres lie between window coordinates `ymin` and `ymax`
/// (sub-pixel units); None where there are none.
#[inline(always)]
pub fn rows_between(ymin: i64, ymax: i64, height: i32) -> Option<(i64, i64)> {
    let (first, last) = (ceil_div(ymin - HALF_PIXEL, SUBPIXEL).max(0), floor_div(ymax - HALF_PIXEL, SUBPIXEL).min(height as i64 - 1));
    (first <= last).then_some((first, last))
}

/// The rows a triangle inside every clip plane covers, by `prepare`'s own
/// tests but for the columns (and a tiny triangle's centres), and whether
/// it is front-facing: for binning it before it is set up.
#[inline(always)]
pub fn rows_covered(v: &[WindowVertex; 3], height: i32, cull_back: bool) -> Option<(i64, i64, bool)> {
    let (_, front) = facing(v, cull_back)?;
    let (ymin, ymax) = y_extent(v);
    rows_between(ymin, ymax, height).map(|(first, last)| (first, last, front))
}

/// Twice the signed area of a polygon in window space, as `signed_area2`
/// (negative where it winds counter-clockwise in NDC): the sum of its fan's
/// triangles', exact in integers.
pub fn polygon_area2(v: &[WindowVertex]) -> i64 {
    (1..v.len().saturating_sub(1)).map(|k| signed_area2(&[v[0], v[k], v[k + 1]])).sum()
}

/// Decide whether a triangle (window vertices, and for a clipped piece each
/// vertex's barycentric weights over the original triangle) can cover a pixel
/// centre of the `width` x `height` image. None where it cannot: zero area,
/// culled, off-screen, or tiny and between centres.
#[inline(always)]
pub fn prepare(v: [WindowVertex; 3], bary: Option<[DVec3; 3]>, width: i32, height: i32, cull_back: bool) -> Option<Prepared> {
    let (area, front) = facing(&v, cull_back)?;
    let (ymin, ymax) = y_extent(&v);
    let (first_row, last_row) = rows_between(ymin, ymax, height)?;
    let xmin = v[0].x.min(v[1].x).min(v[2].x);
    let xmax = v[0].x.max(v[1].x).max(v[2].x);
    let (first_col, last_col) = rows_between(xmin, xmax, width)?;
    // Edge k is opposite vertex k, directed so that the interior is on its
    // positive side: around the triangle one way or the other, by its winding.
    let edges = if area > 0 {
        [Edge::new(&v[1], &v[2]), Edge::new(&v[2], &v[0]), Edge::new(&v[0], &v[1])]
    } else {
        [Edge::new(&v[2], &v[1]), Edge::new(&v[0], &v[2]), Edge::new(&v[1], &v[0])]
    };
    if (last_col - first_col + 1) * (last_row - first_row + 1) <= TINY_CENTRES && !covers_a_centre(&edges, (first_col, last_col), (first_row, last_row)) {
        return None;
    }
    let step = |e: &Edge| {
        let per_row = SUBPIXEL * e.b;
        match e.a.signum() {
            1 => [(-per_row).div_euclid(SUBPIXEL * e.a), (-per_row).rem_euclid(SUBPIXEL * e.a)],
            -1 => [per_row.div_euclid(-SUBPIXEL * e.a), per_row.rem_euclid(-SUBPIXEL * e.a)],
            _ => [per_row, 0],
        }
    };
    // A narrow triangle is walked by lane masks, with no divisions: it needs no steps.
    let narrow = xmax - xmin < NARROW_WIDTH && ymax - ymin < NARROW_ROWS * SUBPIXEL;
    let steps = if narrow { [[0; 2]; 3] } else { [step(&edges[0]), step(&edges[1]), step(&edges[2])] };
    let narrow_cols = if narrow { (last_col - first_col + 1) as i32 } else { 0 };
    let coverage = Coverage { edges, steps, first_row: first_row as i32, last_row: last_row as i32, width, first_col: first_col as i32, narrow_cols, last_col: last_col as i32 };
    Some(Prepared { coverage, v, bary, area: area.abs(), front })
}

/// Whether a pixel centre of columns `cols` and rows `rows` (first, last)
/// is inside all three `edges`. Loops of their own: the iterator adapters
/// of ranges were left out of line.
#[inline(always)]
fn covers_a_centre(edges: &[Edge; 3], cols: (i64, i64), rows: (i64, i64)) -> bool {
    let mut y = rows.0;
    while y <= rows.1 {
        let mut x = cols.0;
        while x <= cols.1 {
            if edges[0].covers(x, y) && edges[1].covers(x, y) && edges[2].covers(x, y) {
                return true;
            }
            x += 1;
        }
        y += 1;
    }
    false
}

impl Prepared {
    /// A placeholder that covers nothing (filled in before use).
    pub const NONE: Prepared = {
        let edge = Edge { a: 0, b: 0, c: 0 };
        let vertex = WindowVertex { x: 0, y: 0, z: 0.0, inv_w: 0.0 };
        Prepared {
            coverage: Coverage { edges: [edge; 3], steps: [[0; 2]; 3], first_row: 0, last_row: -1, width: 0, first_col: 0, narrow_cols: 0, last_col: -1 },
            v: [vertex; 3],
            bary: None,
            area: 0,
            front: false,
        }
    };

    /// The triangle's area in pixels.
    pub fn pixel_area(&self) -> f64 {
        self.area as f64 / (2 * SUBPIXEL * SUBPIXEL) as f64
    }

    /// The screen-space barycentrics' gradients, per pixel in x and y:
    /// `lambda_k = E_k / area` is 1 at vertex k (edge k is opposite it) and
    /// changes by `256 (a, b) / area` a pixel.
    #[inline(always)]
    fn gradients(&self) -> [(f64, f64); 3] {
        let scale = SUBPIXEL as f64 / self.area as f64;
        self.coverage.edges.map(|e| (e.a as f64 * scale, e.b as f64 * scale))
    }

    /// The depth of the triangle's nearest vertex: a cheap first look for
    /// `coarse`'s test. Not a bound on what the walker computes (that is
    /// `nearest_depth`, which only a vertex off screen puts beyond this),
    /// so it may only turn a triangle away, never drop one.
    #[inline(always)]
    pub fn nearest_vertex_depth(&self) -> f32 {
        self.v[0].z.min(self.v[1].z).min(self.v[2].z) as f32
    }

    /// A depth no farther than any the span walker computes at a pixel
    /// centre the triangle covers (for `coarse`'s test, before the planes
    /// are made). NDC depth is affine in window position, so over the box
    /// of covered centres it is least at a corner. The walker evaluates
    /// `finish`'s z plane in f32 (`Plane::at_lanes`): coefficients rounded
    /// to f32, offsets from an origin rounded to f32, three roundings
    /// more; each errs by at most 2^-24 of a term no larger than `terms`,
    /// so 2^-20 of it bounds their sum with room.
    #[inline(always)]
    pub fn nearest_depth(&self) -> f32 {
        let (v, cov, s) = (&self.v, &self.coverage, SUBPIXEL as f64);
        let g = self.gradients();
        let dx = v[0].z * g[0].0 + v[1].z * g[1].0 + v[2].z * g[2].0;
        let dy = v[0].z * g[0].1 + v[1].z * g[1].1 + v[2].z * g[2].1;
        // The box's corners from vertex 0, in pixels.
        let (x0, y0) = (v[0].x as f64 / s, v[0].y as f64 / s);
        let (c0, c1) = (cov.first_col as f64 + 0.5 - x0, cov.last_col as f64 + 0.5 - x0);
        let (r0, r1) = (cov.first_row as f64 + 0.5 - y0, cov.last_row as f64 + 0.5 - y0);
        let least = v[0].z + (dx * c0).min(dx * c1) + (dy * r0).min(dy * r1);
        // The magnitudes summed: the depth at the origin (vertex 0's moved
        // within the box), the offsets across the box, and the origin's
        // position on screen (whose f32 rounding moves every offset).
        let reach_x = c0.abs() + c1.abs() + cov.last_col as f64 + 1.0;
        let reach_y = r0.abs() + r1.abs() + cov.last_row as f64 + 1.0;
        let terms = v[0].z.abs() + 4.0 * (dx.abs() * reach_x + dy.abs() * reach_y);
        (least - terms * DEPTH_SLACK) as f32
    }

    /// The interpolation planes, given the original vertices' attributes
    /// (zero, or anything, where no pixel reads them: each plane costs the
    /// same). Inlined into setup, so that it is compiled for setup's
    /// instruction set.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // one index over three rows and three outputs
    pub fn finish(&self, attrs: &[VertexAttributes; 3]) -> Setup {
        let (v, cov) = (&self.v, &self.coverage);
        let s = SUBPIXEL as f64;
        let grad = self.gradients();
        let (x0, y0) = (v[0].x as f64 / s, v[0].y as f64 / s);
        // The origin: vertex 0 moved into the covered rows' and columns' centres.
        let ox = x0.clamp(cov.first_col as f64 + 0.5, cov.last_col as f64 + 0.5);
        let oy = y0.clamp(cov.first_row as f64 + 0.5, cov.last_row as f64 + 0.5);
        // Each plane's value at this triangle's vertex k, `w[k][plane]`: its
        // weights over the original triangle's vertices, and its attributes.
        // A row is one array value, not element writes: the plane loop below
        // reads it four at a time, and a vector load of several narrower
        // stores waits for them to reach the cache (a failed store-to-load
        // forward, docs/profile.md, fourteenth round).
        let row = |k: usize| -> [f64; PLANES] {
            let iw = v[k].inv_w;
            let (b, a) = match &self.bary {
                // The original triangle: each weight is 1 at its own vertex, and
                // the attributes are read, with no mixing to pay for.
                None => (DVec3::AXES[k], attrs[k]),
                // A clipped piece's vertex: mixed from the original vertices'.
                Some(bary) => {
                    let b = bary[k];
                    (b, std::array::from_fn(|j| b.x * attrs[0][j] + b.y * attrs[1][j] + b.z * attrs[2][j]))
                }
            };
            [v[k].z, iw, b.x * iw, b.y * iw, b.z * iw, a[0] * iw, a[1] * iw, a[2] * iw, a[3] * iw, a[4] * iw, a[5] * iw, 0.0]
        };
        let w = [row(0), row(1), row(2)];
        // The plane sum_k w_k lambda_k of each: value w_0 at vertex 0, taken at the origin.
        let (ex, ey) = (ox - x0, oy - y0);
        let mut planes = Planes::default();
        for i in 0..PLANES {
            let dx = w[0][i] * grad[0].0 + w[1][i] * grad[1].0 + w[2][i] * grad[2].0;
            let dy = w[0][i] * grad[0].1 + w[1][i] * grad[1].1 + w[2][i] * grad[2].1;
            planes.at_origin[i] = (w[0][i] + dx * ex + dy * ey) as f32;
            planes.dx[i] = dx as f32;
            planes.dy[i] = dy as f32;
        }
        Setup { coverage: *cov, origin: [ox as f32, oy as f32], planes, front: self.front }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wv(x: f64, y: f64) -> WindowVertex {
        WindowVertex { x: (x * 256.0).round() as i64, y: (y * 256.0).round() as i64, z: 0.0, inv_w: 1.0 }
    }

    const A: [VertexAttributes; 3] = [[0.0; ATTRIBUTES]; 3];

    /// Count, per pixel of a `w` x `h` image, how many triangles cover its centre,
    /// walking spans (or a narrow triangle's lane masks) the way the rasteriser
    /// does, and checking that `covers` agrees; and how many triangles were narrow.
    fn coverage_counts(tris: &[[WindowVertex; 3]], w: i32, h: i32) -> (Vec<u32>, usize) {
        let mut count = vec![0u32; (w * h) as usize];
        let mut narrow = 0;
        for t in tris {
            let Some(s) = prepare(*t, None, w, h, false).map(|p| p.finish(&A)) else { continue };
            let c = &s.coverage;
            // The lane masks from the first row, and from the middle row (where a band may start).
            let mid = (c.first_row + c.last_row) / 2;
            let (mut lanes, mut from_mid) = (c.lanes(c.first_row), c.lanes(mid));
            let mut walk = if lanes.is_none() { Some(c.walk(c.first_row)) } else { None };
            narrow += lanes.is_some() as usize;
            for y in c.first_row..=c.last_row {
                let (x0, x1) = c.span(y);
                match (&mut lanes, &mut from_mid) {
                    (Some((x, rows)), Some((_, mid_rows))) => {
                        let mask = rows.next_row();
                        let again = if y >= mid { Some(mid_rows.next_row()) } else { None };
                        for k in 0..LANES {
                            let covered = (x0..x1).contains(&(*x + k as i32));
                            assert_eq!(mask.lane(k), covered, "row {y}, lane {k} of column {x}: span {:?}", (x0, x1));
                            assert!(again.is_none_or(|m| m.lane(k) == covered), "row {y} from row {mid}, lane {k}");
                        }
                        assert!(x0 >= x1 || (x0 >= *x && x1 <= *x + LANES as i32), "span {:?} outside the lanes from {x}", (x0, x1));
                    }
                    _ => {
                        let walked = walk.as_mut().expect("a triangle that is not narrow is walked").next_span();
                        assert!(walked == (x0, x1) || (walked.0 >= walked.1 && x0 >= x1), "row {y}: walked {walked:?}, direct {:?}", (x0, x1));
                    }
                }
                for x in 0..w {
                    assert_eq!(s.coverage.covers(x, y), (x0..x1).contains(&x), "span and direct test disagree at ({x}, {y})");
                }
                for x in x0..x1 {
                    count[(y * w + x) as usize] += 1;
                }
            }
        }
        (count, narrow)
    }

    #[test]
    fn top_left_rule_on_half_integer_grid_covers_each_pixel_once() {
        // A grid of squares with corners on pixel centres, each split along a
        // diagonal (alternating direction), so horizontal, vertical and both
        // diagonal shared edges pass exactly through pixel centres.
        let (w, h) = (26, 22);
        let mut tris = Vec::new();
        for j in 0..4 {
            for i in 0..4 {
                let (x0, y0) = (i as f64 * 6.0 + 0.5, j as f64 * 5.0 + 0.5);
                let (x1, y1) = (x0 + 6.0, y0 + 5.0);
                let (a, b, c, d) = (wv(x0, y0), wv(x1, y0), wv(x1, y1), wv(x0, y1));
                if (i + j) % 2 == 0 {
                    tris.push([a, b, c]);
                    tris.push([a, c, d]);
                } else {
                    tris.push([a, b, d]);
                    tris.push([b, c, d]);
                }
            }
        }
        let (count, narrow) = coverage_counts(&tris, w, h);
        assert_eq!(narrow, tris.len(), "cells 6 x 5 pixels: every triangle is narrow");
        // The union spans x in [0.5, 24.5], y in [0.5, 20.5]: the centres on its left and top
        // edges (column 0, row 0) are inside, those on its right and bottom edges (column 24,
        // row 20) are not.
        for y in 0..h {
            for x in 0..w {
                let inside = x < 24 && y < 20;
                let expect = if inside { 1 } else { 0 };
                assert_eq!(count[(y * w + x) as usize], expect, "pixel ({x}, {y})");
            }
        }
    }

    #[test]
    fn fan_around_a_pixel_centre_covers_each_pixel_once() {
        let (w, h) = (32, 32);
        let c = (16.5, 16.5);
        let n = 7;
        let ring: Vec<(f64, f64)> = (0..n)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                // Snap the rim to pixel centres too, so rim edges of many slopes hit centres.
                ((c.0 + 12.0 * a.cos()).floor() + 0.5, (c.1 + 12.0 * a.sin()).floor() + 0.5)
            })
            .collect();
        let tris: Vec<_> = (0..n).map(|k| [wv(c.0, c.1), wv(ring[k].0, ring[k].1), wv(ring[(k + 1) % n].0, ring[(k + 1) % n].1)]).collect();
        let (count, _) = coverage_counts(&tris, w, h);
        assert!(count.iter().all(|&c| c <= 1), "a pixel was covered twice");
        // The fan's centre pixel is covered exactly once (all seven edges meet there).
        assert_eq!(count[16 * w as usize + 16], 1);
        // Every pixel strictly inside the rim polygon is covered: compare with a point-in-polygon test.
        let poly: Vec<_> = ring.iter().map(|p| wv(p.0, p.1)).collect();
        let whole: Vec<_> = (1..n - 1).map(|k| [poly[0], poly[k], poly[k + 1]]).collect();
        assert_eq!(count, coverage_counts(&whole, w, h).0, "the fan and a re-triangulation of its rim cover the same pixels");
    }

    // The tests' jitter.
    use crate::test_rng::XorShift as Rng;

    #[test]
    fn triangulations_of_the_whole_screen_cover_each_pixel_once() {
        // A grid whose lines fall on pixel centres (so edges of every slope pass
        // through centres: horizontal, vertical, both diagonals and steeper ones in
        // the uneven cells), with sub-pixel cells, cells reaching 1e4 pixels off
        // screen, fans whose hub is a pixel centre, and jittered vertices.
        let (w, h) = (48i32, 40i32);
        let mut xs: Vec<f64> = vec![-1e4, -0.7, 0.5, 1.5, 2.5, 4.5, 7.5, 8.5, 8.8, 9.1, 9.4, 12.5, 15.5, 20.5, 21.5, 30.5, 33.5, 47.5, 1e4 + 48.0];
        let mut ys: Vec<f64> = vec![-1e4, 0.5, 3.5, 4.5, 5.0, 5.25, 9.5, 10.5, 16.5, 19.5, 25.5, 26.0, 32.5, 39.5, 1e4 + 40.0];
        xs.sort_by(f64::total_cmp);
        ys.sort_by(f64::total_cmp);
        let mut rng = Rng(0x9e3779b97f4a7c15);
        for jitter in [false, true] {
            // Grid points, some moved by up to a fifth of their smallest neighbouring gap.
            let mut pt = vec![vec![(0.0, 0.0); ys.len()]; xs.len()];
            for i in 0..xs.len() {
                for j in 0..ys.len() {
                    let (mut x, mut y) = (xs[i], ys[j]);
                    let interior = i > 0 && j > 0 && i + 1 < xs.len() && j + 1 < ys.len();
                    if jitter && interior {
                        let gx = (xs[i] - xs[i - 1]).min(xs[i + 1] - xs[i]);
                        let gy = (ys[j] - ys[j - 1]).min(ys[j + 1] - ys[j]);
                        x += (rng.unit_f64() - 0.5) * 0.4 * gx;
                        y += (rng.unit_f64() - 0.5) * 0.4 * gy;
                    }
                    pt[i][j] = (x, y);
                }
            }
            let v = |p: (f64, f64)| wv(p.0, p.1);
            let mut tris = Vec::new();
            for i in 0..xs.len() - 1 {
                for j in 0..ys.len() - 1 {
                    let (a, b, c, d) = (pt[i][j], pt[i + 1][j], pt[i + 1][j + 1], pt[i][j + 1]);
                    match (i * 7 + j * 3) % 3 {
                        0 => tris.extend([[v(a), v(b), v(c)], [v(a), v(c), v(d)]]),
                        1 => tris.extend([[v(a), v(b), v(d)], [v(b), v(c), v(d)]]),
                        _ => {
                            // A fan of four around a hub on the pixel centre nearest the cell's middle.
                            let m = ((a.0 + c.0) * 0.5, (a.1 + c.1) * 0.5);
                            let hub = if (c.0 - a.0).abs() > 2.0 && (c.1 - a.1).abs() > 2.0 { (m.0.floor() + 0.5, m.1.floor() + 0.5) } else { m };
                            tris.extend([[v(a), v(b), v(hub)], [v(b), v(c), v(hub)], [v(c), v(d), v(hub)], [v(d), v(a), v(hub)]]);
                        }
                    }
                }
            }
            let (count, narrow) = coverage_counts(&tris, w, h);
            // Both walks are tested: the sub-pixel cells are narrow, the cells reaching off screen are not.
            assert!(narrow > 50 && narrow + 50 < tris.len(), "jitter {jitter}: {narrow} of {} narrow", tris.len());
            for (i, c) in count.iter().enumerate() {
                assert_eq!(*c, 1, "jitter {jitter}: pixel ({}, {}) covered {c} times", i as i32 % w, i as i32 / w);
            }
        }
    }

    #[test]
    fn tiny_triangles_between_centres_are_not_set_up_and_the_rest_still_cover_once() {
        // A jittered grid of cells 0.3 to 1.1 pixels across: many triangles
        // hold a pixel centre in their box and none inside, which `prepare`
        // drops; the tiling must still cover each pixel exactly once.
        let (w, h) = (12i32, 10i32);
        let mut rng = Rng(0x5851f42d4c957f2d);
        let (mut xs, mut ys) = (vec![-0.2f64], vec![-0.2f64]);
        while *xs.last().unwrap() < w as f64 + 0.2 {
            xs.push(xs.last().unwrap() + 0.3 + 0.8 * rng.unit_f64());
        }
        while *ys.last().unwrap() < h as f64 + 0.2 {
            ys.push(ys.last().unwrap() + 0.3 + 0.8 * rng.unit_f64());
        }
        let mut tris = Vec::new();
        for i in 0..xs.len() - 1 {
            for j in 0..ys.len() - 1 {
                let (a, b, c, d) = (wv(xs[i], ys[j]), wv(xs[i + 1], ys[j]), wv(xs[i + 1], ys[j + 1]), wv(xs[i], ys[j + 1]));
                tris.extend(if (i + j) % 2 == 0 { [[a, b, c], [a, c, d]] } else { [[a, b, d], [b, c, d]] });
            }
        }
        // Dropped although their box holds a centre on screen: the tiny test's work.
        let box_holds_a_centre = |t: &[WindowVertex; 3]| {
            let (x0, x1) = (t.iter().map(|v| v.x).min().unwrap(), t.iter().map(|v| v.x).max().unwrap());
            let (y0, y1) = y_extent(t);
            rows_between(x0, x1, w).is_some() && rows_between(y0, y1, h).is_some()
        };
        let dropped = tris.iter().filter(|t| box_holds_a_centre(t) && prepare(**t, None, w, h, false).is_none()).count();
        assert!(dropped > 20, "only {dropped} of {} triangles dropped by the tiny test", tris.len());
        let (count, _) = coverage_counts(&tris, w, h);
        for (i, c) in count.iter().enumerate() {
            assert_eq!(*c, 1, "pixel ({}, {}) covered {c} times", i as i32 % w, i as i32 / w);
        }
    }

    #[test]
    fn floor_to_int_is_floor() {
        for x in [0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 2.75, -2.75, 1e15 + 0.5, -1e15 - 0.5, 4.5e18, -4.5e18, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300] {
            assert_eq!(floor_to_int(x), x.floor() as i64, "{x}");
        }
        let mut r = Rng(0x243f6a8885a308d3);
        for _ in 0..10000 {
            let x = (r.unit_f64() - 0.5) * 1e7;
            assert_eq!(floor_to_int(x), x.floor() as i64, "{x}");
        }
    }

    #[test]
    fn winding_decides_facing_and_culling() {
        let ccw_ndc = [wv(1.0, 9.0), wv(9.0, 9.0), wv(1.0, 1.0)]; // y down: counter-clockwise seen with y up
        let s = prepare(ccw_ndc, None, 10, 10, true).expect("front face survives culling");
        assert!(s.front);
        let cw = [ccw_ndc[0], ccw_ndc[2], ccw_ndc[1]];
        assert!(prepare(cw, None, 10, 10, true).is_none());
        assert!(!prepare(cw, None, 10, 10, false).unwrap().front);
        assert!(prepare([wv(1.0, 1.0), wv(5.0, 5.0), wv(9.0, 9.0)], None, 10, 10, false).is_none(), "collinear");
    }
}
