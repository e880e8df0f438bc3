//! Span walking: each screen band walks the rows of the triangles binned to
//! it, depth-tests each covered pixel centre before shading it, and writes
//! colour, linear colour and depth. Generic over the shading mode, so each
//! mode's pixel loop is compiled on its own with no per-pixel branch on it,
//! and shading `LANES` pixels of a span at a time (lanes.rs), so that it
//! compiles to vector code.

use super::setup::Setup;
use crate::lanes::{Lanes, Mask, Real, LANES, V3};
use glam::Vec3;
use std::mem::MaybeUninit;
use std::ops::Range;

/// Where in `VertexAttributes` the view depth is; world position is 0..3.
pub const VIEW_DEPTH: usize = 3;
/// Where Gouraud's clamped vertex colours are: in the world position's
/// place, which Gouraud does not read.
pub const GOURAUD_COLOUR: [usize; 3] = [0, 1, 2];
/// Where the texture coordinates u and v are.
pub const UV: [usize; 2] = [4, 5];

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

/// Rows of `width` pixels of three channels, each `px`, over all of `rows`
/// (whole rows). The first row is built by doubling copies of its first
/// pixel, the others copied from it: bulk copies, with no row of the
/// background allocated.
fn fill_rows<T: Copy>(rows: &mut [T], px: [T; 3], width: usize) {
    let row = 3 * width;
    assert!(row > 0 && rows.len() % row == 0, "a band's buffer is whole rows");
    let (first, rest) = rows.split_at_mut(row);
    first[..3].copy_from_slice(&px);
    let mut done = 3;
    while done < row {
        let n = done.min(row - done);
        first.copy_within(..n, done);
        done += n;
    }
    for r in rest.chunks_exact_mut(row) {
        r.copy_from_slice(first);
    }
}

/// `fill_rows` over colour bytes not written before, handed back as the
/// bytes they now are.
fn write_rows(rows: &mut [MaybeUninit<u8>], px: [u8; 3], width: usize) -> &mut [u8] {
    fill_rows(rows, px.map(MaybeUninit::new), width);
    // SAFETY: `fill_rows` wrote every element (it asserts whole rows, and
    // writes each row whole).
    unsafe { &mut *(rows as *mut [MaybeUninit<u8>] as *mut [u8]) }
}

impl<'a> Band<'a> {
    /// Clear to the background: the colour rows `rgb`, not written until
    /// now, which the band then holds; the far depth 1, and `inf` view
    /// depth. The depth rows are written only in the columns `stale`, those
    /// that may hold another depth: a depth buffer kept from a render of
    /// the same size is far outside the columns its triangles touched
    /// (`render`'s `SpareDepth`), and its fill was 8.8% of the samples of
    /// the 20,224-triangle sphere's Gouraud frame, most of it where nothing
    /// is drawn (docs/profile.md, twenty-sixth round). The other buffers
    /// arrive zeroed, so a black background costs them nothing. The colour
    /// is written here, on the core that is about to draw the band and
    /// while its depth rows are cleared, not for the whole frame ahead of
    /// the walks: a frame's colour no longer leaves the cache once as the
    /// background and comes back to be drawn over
    /// (docs/profile.md, twentieth round). Not `vec![0; n]` then a fill
    /// either: for a buffer this size the allocator hands back freed memory
    /// and zeroes it with one thread's memset, a serial pass over the frame
    /// (docs/profile.md, fifth round).
    pub fn clear(&mut self, rgb: &'a mut [MaybeUninit<u8>], stale: Range<usize>, background: Vec3) {
        fn fill<T: Copy + PartialEq + Default>(buf: &mut [T], px: [T; 3], width: usize) {
            if px != [T::default(); 3] {
                fill_rows(buf, px, width);
            }
        }
        self.rgb = write_rows(rgb, background.to_array().map(quantise), self.width);
        for row in self.zbuf.chunks_exact_mut(self.width) {
            row[stale.clone()].fill(1.0);
        }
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

/// What a shading mode computes at a span step's pixels from the original
/// vertices' perspective-correct weights: the unclamped linear colour and
/// the colour to quantise (clamped as SPEC.md says per mode).
pub trait SpanShader<T>: Sync {
    /// Whether the shader's colour reads `Pixels::b` (so the walker must compute `1 / q` and the weights).
    const WEIGHTS: bool;
    /// Whether its linear colour reads `Pixels::b` where its colour does
    /// not (Gouraud's unclamped vertex colours): the weights are computed
    /// for a step only where the linear output is wanted.
    const LINEAR_WEIGHTS: bool = false;
    /// Whether it reads `Pixels::inv_q` where it reads no weights (an
    /// attribute through its own plane).
    const INV_Q: bool = false;
    /// Whether its colour is one for the whole triangle (flat): then it is
    /// shaded and quantised once, not every span step.
    const UNIFORM: bool = false;
    /// Whether its span walk is compiled for AVX-512 where the CPU has it
    /// (isa.rs `Isa::Avx512`): Phong's, whose queued lighting gained by it
    /// (tinted Phong, lit in the step, timed the same); not flat's or
    /// Gouraud's, which lost (docs/profile.md, thirty-second round).
    const AVX512: bool = false;
    fn shade(&self, tri: &T, px: &Pixels) -> (V3<Lanes>, V3<Lanes>);
    /// Whether `deferred` gives any step to queue (plain Phong): only then
    /// does the walker keep the queue's books a triangle (`Deferred::begin_triangle`).
    const DEFERS: bool = false;
    /// Plain Phong: the material, points and normals (of any length:
    /// `light_queued` makes them unit) that a step lights, for the walker
    /// to queue and light sixteen at a time (`Deferred`); None, the
    /// default: the step is shaded at once.
    #[inline(always)]
    fn deferred(&self, _tri: &T, _px: &Pixels) -> Option<(u32, V3<Lanes>, V3<Lanes>)> {
        None
    }
    /// The colour, linear and clamped, of queued points and the normals'
    /// directions (lanes never queued hold stale or zero values, whose
    /// colours are not written). Only called for
    /// points that `deferred` gave: a shader that gives none needs none.
    #[inline(always)]
    fn light_queued<R: Real>(&self, _material: u32, _p: V3<R>, _n: V3<R>) -> (V3<R>, V3<R>) {
        (V3::splat(Vec3::ZERO), V3::splat(Vec3::ZERO))
    }
}

/// Pixels that passed the depth test, waiting to be lit `QUEUED` at a time.
/// Most of a Phong triangle's span steps carry two or three pixels of their
/// eight lanes (a triangle of the bunny at 1080p is a few pixels a row), and
/// the lighting costs the same however few: queued from step to step and
/// triangle to triangle, every lighting call is full. A step whose pixels
/// all passed (most of a large triangle's) waits whole, as the vectors it
/// was computed in, two such steps lit together: copying such steps lane by
/// lane into the scattered queue took about 15% of full-screen Phong's time
/// (docs/profile.md, fifteenth round). Depth, ids, barycentrics and view
/// depth are written when a pixel is queued, its colour when it is lit, so
/// where a later triangle covers a queued pixel its colour must still land
/// last: within each of the two queues pixels are lit in queue order, and a
/// triangle's first pixel into one queue first lights the other if that
/// holds an earlier triangle's (`begin_triangle`), so the two never hold
/// the same pixel. The band's walk empties both at the end of each run of
/// deferring triangles, so before a triangle that does not defer draws, and
/// at the band's end (render.rs `walk_run`).
pub struct Deferred {
    len: usize,
    material: u32,
    index: [usize; QUEUED],
    // Arrays, not `Lanes`: written one lane at a time. Two sets of lanes, lit together (lanes.rs `Pair`).
    p: [[[f32; LANES]; 3]; 2],
    n: [[[f32; LANES]; 3]; 2],
    /// The whole step waiting, if any (at most one: two are lit at once).
    whole: Option<WholeStep>,
    /// Whether the scattered queue, and the whole step, hold an earlier
    /// triangle's pixels (which the one being drawn may cover).
    older: [bool; 2],
}

/// A step whose pixels all passed, waiting to be lit: its material, first
/// pixel, points and normals.
#[derive(Clone, Copy)]
struct WholeStep {
    material: u32,
    at: usize,
    p: V3<Lanes>,
    n: V3<Lanes>,
}

/// How many pixels the queue lights at once: two sets of lanes, whose
/// lighting interleaves (lanes.rs `Pair`).
const QUEUED: usize = 2 * LANES;

impl Default for Deferred {
    fn default() -> Deferred {
        Deferred::new()
    }
}

impl Deferred {
    pub fn new() -> Deferred {
        Deferred { len: 0, material: 0, index: [0; QUEUED], p: [[[0.0; LANES]; 3]; 2], n: [[[0.0; LANES]; 3]; 2], whole: None, older: [false; 2] }
    }

    /// A triangle starts drawing: what waits now is an earlier triangle's.
    #[inline(always)]
    pub fn begin_triangle(&mut self) {
        self.older = [self.len > 0, self.whole.is_some()];
    }

    /// Light everything queued with `shader` (the one that deferred it) and write its colour.
    #[inline(always)]
    pub fn flush<T, S: SpanShader<T>>(&mut self, shader: &S, band: &mut Band) {
        self.flush_scattered(shader, band);
        self.flush_whole(shader, band);
    }

    /// Light the scattered queue: one set of lanes where it fits in one, else both together.
    #[inline(always)]
    fn flush_scattered<T, S: SpanShader<T>>(&mut self, shader: &S, band: &mut Band) {
        let (p0, n0) = (V3::from_arrays(self.p[0]), V3::from_arrays(self.n[0]));
        if self.len > LANES {
            let (p1, n1) = (V3::from_arrays(self.p[1]), V3::from_arrays(self.n[1]));
            let (linear, clamped) = shader.light_queued(self.material, V3::pair(p0, p1), V3::pair(n0, n1));
            let ([l0, l1], [c0, c1]) = (linear.halves(), clamped.halves());
            self.write(band, 0, l0, c0);
            self.write(band, 1, l1, c1);
        } else if self.len > 0 {
            let (linear, clamped) = shader.light_queued(self.material, p0, n0);
            self.write(band, 0, linear, clamped);
        }
        self.len = 0;
        self.older[0] = false;
    }

    /// Light the whole step waiting, if any, alone.
    #[inline(always)]
    fn flush_whole<T, S: SpanShader<T>>(&mut self, shader: &S, band: &mut Band) {
        if let Some(w) = self.whole.take() {
            let (linear, clamped) = shader.light_queued(w.material, w.p, w.n);
            write_whole(band, w.at, linear, clamped);
        }
        self.older[1] = false;
    }

    /// Write the colours of the queue's set of lanes `half`, lit.
    #[inline(always)]
    fn write(&self, band: &mut Band, half: usize, linear: V3<Lanes>, clamped: V3<Lanes>) {
        // Scattered pixels, written one at a time from the levels' lanes
        // (fewer instructions than gathering `rgb_levels` first, bunny and sphere, Phong).
        let levels = [quantise_lanes(clamped.x), quantise_lanes(clamped.y), quantise_lanes(clamped.z)];
        let first = half * LANES;
        for (k, &i) in self.index[first..].iter().take(self.len.saturating_sub(first).min(LANES)).enumerate() {
            band.rgb[3 * i..3 * i + 3].copy_from_slice(&[levels[0][k] as u8, levels[1][k] as u8, levels[2][k] as u8]);
            write_float_colours(band, i, k, &linear, &clamped);
        }
    }

    /// Queue the lanes set in `passed` of the step at pixel `i`, lighting whenever `QUEUED` wait.
    #[inline(always)]
    fn push<T, S: SpanShader<T>>(&mut self, shader: &S, band: &mut Band, i: usize, passed: u32, (material, p, n): (u32, V3<Lanes>, V3<Lanes>)) {
        if passed == Mask::ALL_BITS {
            return self.push_whole(shader, band, i, (material, p, n));
        }
        if self.older[1] {
            self.flush_whole(shader, band);
        }
        if self.len > 0 && self.material != material {
            self.flush_scattered(shader, band);
        }
        self.material = material;
        let (p, n) = (p.to_arrays(), n.to_arrays());
        for k in set_lanes(passed) {
            let (j, h, at) = (self.len, self.len / LANES, self.len % LANES);
            self.index[j] = i + k;
            for c in 0..3 {
                (self.p[h][c][at], self.n[h][c][at]) = (p[c][k], n[c][k]);
            }
            self.len += 1;
            if self.len == QUEUED {
                self.flush_scattered(shader, band);
            }
        }
    }

    /// Queue a whole step at pixel `i`: the second lights both together.
    #[inline(always)]
    fn push_whole<T, S: SpanShader<T>>(&mut self, shader: &S, band: &mut Band, i: usize, (material, p, n): (u32, V3<Lanes>, V3<Lanes>)) {
        if self.older[0] {
            self.flush_scattered(shader, band);
        }
        if self.whole.is_some_and(|w| w.material != material) {
            self.flush_whole(shader, band);
        }
        let Some(w) = self.whole.take() else {
            self.whole = Some(WholeStep { material, at: i, p, n });
            return;
        };
        let (linear, clamped) = shader.light_queued(material, V3::pair(w.p, p), V3::pair(w.n, n));
        let ([l0, l1], [c0, c1]) = (linear.halves(), clamped.halves());
        write_whole(band, w.at, l0, c0);
        write_whole(band, i, l1, c1);
        self.older[1] = false;
    }
}

/// Write a lit whole step's colours at pixel `i` (its pixels all in the
/// band): its 8-bit levels as one copy.
#[inline(always)]
fn write_whole(band: &mut Band, i: usize, linear: V3<Lanes>, clamped: V3<Lanes>) {
    band.rgb[3 * i..3 * (i + LANES)].copy_from_slice(&rgb_levels(clamped));
    if band.linear.is_some() || band.colour.is_some() {
        (0..LANES).for_each(|k| write_float_colours(band, i + k, k, &linear, &clamped));
    }
}

/// Lane `k`'s linear and clamped colour at pixel `i`, where those outputs are wanted.
#[inline(always)]
fn write_float_colours(band: &mut Band, i: usize, k: usize, linear: &V3<Lanes>, clamped: &V3<Lanes>) {
    if let Some(l) = band.linear.as_deref_mut() {
        l[3 * i..3 * i + 3].copy_from_slice(&linear.lane(k).to_array());
    }
    if let Some(c) = band.colour.as_deref_mut() {
        c[3 * i..3 * i + 3].copy_from_slice(&clamped.lane(k).to_array());
    }
}

/// Up to `LANES` adjacent pixels of one row: their offsets from the planes'
/// origin, `1 / q` (= w) and the barycentric weights `u_i / q`. Lanes past
/// the span's end, or failing the depth test, are computed and not written.
pub struct Pixels<'a> {
    pub setup: &'a Setup,
    pub fx: Lanes,
    pub fy: f32,
    pub inv_q: Lanes,
    pub b: [Lanes; 3],
}

impl Pixels<'_> {
    /// Attribute `j` of `VertexAttributes`, interpolated perspective-correctly.
    #[inline(always)]
    pub fn attribute(&self, j: usize) -> Lanes {
        self.setup.attr(j).at_lanes(self.fx, self.fy) * self.inv_q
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

/// `quantise` of each lane, computed as vector code: the clamp leaves
/// [0.5, 255.5], where the unchecked conversion is exact truncation.
#[inline(always)]
fn quantise_lanes(c: Lanes) -> [u32; LANES] {
    let v = (c.max(Lanes::splat(0.0)).min(Lanes::splat(1.0)) * Lanes::splat(255.0) + Lanes::splat(0.5)).to_array();
    // SAFETY: every v[k] is finite and in [0.5, 255.5] (max/min map NaN to 0).
    std::array::from_fn(|k| unsafe { v[k].to_int_unchecked::<i32>() } as u32)
}

/// A step's colours quantised to 8-bit RGB, pixel `k` at bytes `3k..3k + 3`,
/// as the frame buffer holds them: a whole step is then one 24-byte copy.
/// The three levels of a pixel are packed into one 32-bit lane and the
/// lanes' low three bytes gathered as a byte shuffle of the packed lanes,
/// which LLVM compiles to a byte shuffle and a lane permute (AVX2), not
/// shifts and extracts per pixel.
#[inline(always)]
pub fn rgb_levels(c: V3<Lanes>) -> [u8; 3 * LANES] {
    let [r, g, b] = [quantise_lanes(c.x), quantise_lanes(c.y), quantise_lanes(c.z)];
    low_bytes(std::array::from_fn(|k| r[k] | g[k] << 8 | b[k] << 16))
}

/// Each lane's three low bytes, lane `k` at bytes `3k..3k + 3`.
#[inline(always)]
fn low_bytes(lanes: [u32; LANES]) -> [u8; 3 * LANES] {
    let bytes: [[u8; 4]; LANES] = std::array::from_fn(|k| lanes[k].to_le_bytes());
    std::array::from_fn(|j| bytes[j / 3][j % 3])
}

/// Write the pixels `i + k` set in `pass` of a step's `rgb_levels`. Where
/// the buffer holds the whole step: a full step as one copy, the others as
/// one blend of the levels over the step's bytes (the pixels not set keep
/// theirs; past the row's end they are the next row's), not a copy a pixel,
/// whose loop's count changes from step to step.
#[inline(always)]
fn write_rgb(rgb: &mut [u8], i: usize, pass: Mask, levels: &[u8; 3 * LANES]) {
    let passed = pass.bits();
    match rgb.get_mut(3 * i..3 * (i + LANES)) {
        Some(out) if passed == Mask::ALL_BITS => out.copy_from_slice(levels),
        Some(out) => {
            let set = low_bytes(pass.to_array());
            for ((o, &l), &m) in out.iter_mut().zip(levels).zip(&set) {
                *o = (l & m) | (*o & !m);
            }
        }
        None => set_lanes(passed).for_each(|k| rgb[3 * (i + k)..3 * (i + k) + 3].copy_from_slice(&levels[3 * k..3 * k + 3])),
    }
}

/// The lanes of `buf` set in `valid`, the others `fill`. Where `buf` holds
/// `LANES` values, all are loaded at once (outside the step's pixels they are
/// the row's others, or the next row's) and the lanes not valid are then
/// replaced: a load and a blend, with no branch per lane.
#[inline(always)]
fn load(buf: &[f32], valid: Mask, fill: f32) -> Lanes {
    match buf.get(..LANES) {
        Some(full) => Lanes::select(valid, Lanes::from_fn(|k| full[k]), Lanes::splat(fill)),
        // Valid lanes lie within the buffer: only lanes past its end are missing.
        None => Lanes::from_fn(|k| if valid.lane(k) { buf[k] } else { fill }),
    }
}

/// The lanes whose bits are set in `bits`, in order.
#[inline(always)]
fn set_lanes(mut bits: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (bits != 0).then(|| {
            let k = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            k
        })
    })
}

/// A step's linear colour (where `linear`; zero otherwise, and not
/// computed), its quantised levels and the clamped colour. A function, not
/// a closure, so that it is inlined into the span loop (and compiled for
/// its instruction set) however many shaders share that loop.
#[inline(always)]
fn shade_step<T, S: SpanShader<T>>(tri: &T, shader: &S, px: &Pixels, linear: bool) -> Shading {
    // Inlined, the linear colour that is dropped is never computed (Gouraud's mix of its unclamped colours).
    let (linear, clamped) = if linear { shader.shade(tri, px) } else { (V3::splat(Vec3::ZERO), shader.shade(tri, px).1) };
    (linear, rgb_levels(clamped), clamped)
}

/// A step's shading: `shade_step`'s linear colour, levels and clamped colour.
type Shading = (V3<Lanes>, [u8; 3 * LANES], V3<Lanes>);

/// What a triangle's steps share: decided once a triangle.
struct StepInputs {
    /// The weights `Pixels::b`, and with them `1 / q`.
    need_b: bool,
    /// `1 / q` alone.
    need_q: bool,
    want_linear: bool,
    /// Outputs beyond colour and depth test.
    extras: bool,
    /// Flat's one colour.
    uniform: Option<Shading>,
}

/// Rasterise one triangle into the band, `LANES` pixels of a span at a time
/// (a narrow triangle: its columns, one step a row, `Coverage::lanes`):
/// depth first (the test before any shading), then the shader on the steps
/// where some pixel passed.
#[inline(always)]
pub fn scan_triangle<T: Shaded, S: SpanShader<T>>(tri: &T, shader: &S, band: &mut Band, queue: &mut Deferred) {
    let s = tri.setup();
    let first = (s.coverage.first_row as usize).max(band.y0);
    let last = (s.coverage.last_row as usize).min(band.y0 + band.rows - 1);
    if first > last {
        return;
    }
    if S::DEFERS {
        queue.begin_triangle();
    }
    let want_linear = band.linear.is_some();
    let zero = Lanes::splat(0.0);
    let need_b = S::WEIGHTS || (S::LINEAR_WEIGHTS && want_linear) || band.bary.is_some();
    let inputs = StepInputs {
        need_b,
        need_q: need_b || S::INV_Q || band.depth.is_some(),
        want_linear,
        extras: want_linear || band.depth.is_some() || band.ids.is_some() || band.bary.is_some() || band.colour.is_some(),
        uniform: if S::UNIFORM { Some(shade_step(tri, shader, &Pixels { setup: s, fx: zero, fy: 0.0, inv_q: zero, b: [zero; 3] }, true)) } else { None },
    };
    // Two loops, each calling `step`: a narrow triangle's loop holds only
    // its lane walker and the row's step (its x terms do not change from
    // row to row). One loop over both walks took 1.15x to 1.24x the time
    // (docs/profile.md, fourth round).
    if let Some((x, mut rows)) = s.coverage.lanes(first as i32) {
        for y in first..=last {
            let valid = rows.next_row();
            if valid.bits() != 0 {
                let fy = y as f32 + 0.5 - s.origin[1];
                step(tri, shader, band, queue, &inputs, (y - band.y0) * band.width + x as usize, x as usize, fy, valid);
            }
        }
        return;
    }
    let mut walk = s.coverage.walk(first as i32);
    for y in first..=last {
        let (x0, x1) = walk.next_span();
        let (row, fy) = ((y - band.y0) * band.width, y as f32 + 0.5 - s.origin[1]);
        for x in (x0 as usize..x1 as usize).step_by(LANES) {
            step(tri, shader, band, queue, &inputs, row + x, x, fy, Mask::first(x1 as usize - x));
        }
    }
}

/// One step: the pixels `x + k` of a row (at `i` in the band's buffers,
/// `fy` from the planes' origin) set in `valid`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn step<T: Shaded, S: SpanShader<T>>(tri: &T, shader: &S, band: &mut Band, queue: &mut Deferred, inputs: &StepInputs, i: usize, x: usize, fy: f32, valid: Mask) {
    let s = tri.setup();
    let ox = s.origin[0];
    let zero = Lanes::splat(0.0);
    // (x + k) as f32, with one integer conversion a step (integers
    // below 2^24 add exactly), then the same roundings as `Plane::at`'s callers.
    let x_f = x as i32 as f32;
    let fx = Lanes::from_fn(|k| (x_f + k as f32) + 0.5 - ox);
    let z = s.z().at_lanes(fx, fy);
    // The `less` test, written so that a NaN depth fails it too;
    // lanes not covered compare against -inf and fail.
    let pass = z.lt(load(&band.zbuf[i..], valid, f32::NEG_INFINITY));
    let passed = pass.bits();
    if passed == 0 {
        return;
    }
    // Depth written as one vector store where the buffer holds a whole step
    // (the other lanes keep their values): a later step's vector load
    // over these pixels then never waits on eight narrow stores. The kept
    // lanes `opaque`: not a masked store.
    match band.zbuf.get_mut(i..i + LANES) {
        Some(out) => {
            let kept = Lanes::from_fn(|k| out[k]).opaque();
            out.copy_from_slice(&Lanes::select(pass, z, kept).to_array());
        }
        None => set_lanes(passed).for_each(|k| band.zbuf[i + k] = z.lane(k)),
    }
    let inv_q = if inputs.need_q { Lanes::splat(1.0) / s.q().at_lanes(fx, fy) } else { zero };
    let b = if inputs.need_b { [s.u(0).at_lanes(fx, fy) * inv_q, s.u(1).at_lanes(fx, fy) * inv_q, s.u(2).at_lanes(fx, fy) * inv_q] } else { [zero; 3] };
    let px = Pixels { setup: s, fx, fy, inv_q, b };
    // The colour now, or (deferred) when the queue is lit.
    let shaded = match (inputs.uniform, shader.deferred(tri, &px)) {
        (Some(u), _) => Some(u),
        (None, Some(queued)) => {
            debug_assert!(S::DEFERS, "a shader whose steps are queued says so (`DEFERS`): the queue keeps its books by it");
            queue.push(shader, band, i, passed, queued);
            None
        }
        (None, None) => Some(shade_step(tri, shader, &px, inputs.want_linear)),
    };
    if let Some((_, levels, _)) = shaded {
        write_rgb(band.rgb, i, pass, &levels);
    }
    if !inputs.extras {
        return;
    }
    // `if`s here and in the shaders, not `bool::then`: a closure may stay out of line, outside the AVX2 loop.
    let view_depth = if band.depth.is_some() { Some(px.attribute(VIEW_DEPTH)) } else { None };
    for k in set_lanes(passed) {
        let i = i + k;
        if let (Some(l), Some((linear, _, _))) = (band.linear.as_deref_mut(), shaded) {
            l[3 * i..3 * i + 3].copy_from_slice(&linear.lane(k).to_array());
        }
        if let (Some(d), Some(v)) = (band.depth.as_deref_mut(), view_depth) {
            d[i] = v.lane(k);
        }
        if let Some(ids) = band.ids.as_deref_mut() {
            ids[i] = tri.id();
        }
        if let Some(out) = band.bary.as_deref_mut() {
            out[3 * i..3 * i + 3].copy_from_slice(&[b[0].lane(k), b[1].lane(k), b[2].lane(k)]);
        }
        if let (Some(c), Some((_, _, clamped))) = (band.colour.as_deref_mut(), shaded) {
            c[3 * i..3 * i + 3].copy_from_slice(&clamped.lane(k).to_array());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clear_writes_the_background_to_every_pixel_of_the_band() {
        // Widths for which the first row's doubling copies end on a whole
        // copy (1, 2, 64) and on part of one (7); 3 rows, so that two are
        // copies of the first. Bytes compared exactly.
        for width in [1, 2, 7, 64] {
            let rows = 3;
            let mut rgb = vec![MaybeUninit::<u8>::uninit(); 3 * width * rows];
            let mut zbuf = vec![0.0f32; width * rows];
            // The float outputs by the same rows' fill: the linear colour as
            // given (unclamped), the clamped colour clamped.
            let (mut linear, mut colour) = (vec![0.0f32; 3 * width * rows], vec![0.0f32; 3 * width * rows]);
            let mut band = Band { y0: 0, rows, width, rgb: &mut [], zbuf: &mut zbuf, linear: Some(&mut linear), depth: None, ids: None, bary: None, colour: Some(&mut colour) };
            band.clear(&mut rgb, 0..width, Vec3::new(1.5, 0.5, 0.0));
            assert_eq!(band.rgb.len(), 3 * width * rows);
            assert!(band.rgb.chunks(3).all(|p| p == [255, 128, 0]), "width {width}: {:?}", band.rgb);
            assert!(band.zbuf.iter().all(|&z| z == 1.0));
            assert!(linear.chunks(3).all(|p| p == [1.5, 0.5, 0.0]), "width {width}: {linear:?}");
            assert!(colour.chunks(3).all(|p| p == [1.0, 0.5, 0.0]), "width {width}: {colour:?}");
        }
    }

    #[test]
    fn clear_writes_the_far_depth_in_the_stale_columns_only() {
        // A kept buffer's columns outside `stale` are far already: left as they are
        // (0.25 here, to tell them apart); those inside are far after, in every row.
        let (width, rows) = (10, 3);
        for stale in [0..0, 0..width, 3..7, 9..10] {
            let mut rgb = vec![MaybeUninit::<u8>::uninit(); 3 * width * rows];
            let mut zbuf = vec![0.25f32; width * rows];
            let mut band = Band { y0: 0, rows, width, rgb: &mut [], zbuf: &mut zbuf, linear: None, depth: None, ids: None, bary: None, colour: None };
            band.clear(&mut rgb, stale.clone(), Vec3::ZERO);
            for (i, &z) in zbuf.iter().enumerate() {
                assert_eq!(z, if stale.contains(&(i % width)) { 1.0 } else { 0.25 }, "stale {stale:?}, pixel {i}");
            }
        }
    }
}
