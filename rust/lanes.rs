//! Numbers the lighting is written over: one `f32`, `Lanes`, eight pixels
//! at once, or a `Pair` of those, sixteen. The lighting equations
//! (lighting.rs, light.rs) are written once, generic over `Real`, so the
//! per-vertex and per-triangle shading and the per-pixel span shading are
//! the same code; per-lane conditions are selects, never branches, so that a
//! span of eight pixels compiles to vector code.
//!
//! No operation is fused (no `mul_add`): the image is then the same bit for
//! bit whichever instruction set the span loop was compiled for (isa.rs:
//! AVX2 at run time where the CPU has it, AVX-512 for Phong's walk where it
//! has that, SSE2 otherwise).

use glam::Vec3;
use std::ops::{Add, BitAnd, Div, Mul, Neg, Not, Sub};

/// How many pixels a span step shades at once: one AVX2 register of f32.
pub const LANES: usize = 8;

/// A number, or a vector of numbers that the same code computes lane by lane.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// One flag per lane.
    type Mask: Copy + BitAnd<Output = Self::Mask> + Not<Output = Self::Mask>;
    fn splat(v: f32) -> Self;
    fn sqrt(self) -> Self;
    /// The larger; where `self` is NaN, `other`, which must not be NaN
    /// (so `f32::max` and a vector max agree: every caller passes a constant).
    fn max(self, other: Self) -> Self;
    /// The smaller, with the same rule.
    fn min(self, other: Self) -> Self;
    fn gt(self, other: Self) -> Self::Mask;
    fn lt(self, other: Self) -> Self::Mask;
    fn le(self, other: Self) -> Self::Mask;
    fn eq(self, other: Self) -> Self::Mask;
    fn is_finite(self) -> Self::Mask;
    /// Per lane, `a` where `m`, `b` elsewhere.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Whether `m` holds in some lane: for skipping work no lane needs.
    fn any(m: Self::Mask) -> bool;
    /// `self^p` for `self >= 0` and a `p >= 0` shared by all lanes, with
    /// `0^0 = 1` as `f32::powf` has it.
    fn powf(self, p: f32) -> Self;
}

impl Real for f32 {
    type Mask = bool;
    #[inline(always)]
    fn splat(v: f32) -> f32 {
        v
    }
    #[inline(always)]
    fn sqrt(self) -> f32 {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn max(self, other: f32) -> f32 {
        f32::max(self, other)
    }
    #[inline(always)]
    fn min(self, other: f32) -> f32 {
        f32::min(self, other)
    }
    #[inline(always)]
    fn gt(self, other: f32) -> bool {
        self > other
    }
    #[inline(always)]
    fn lt(self, other: f32) -> bool {
        self < other
    }
    #[inline(always)]
    fn le(self, other: f32) -> bool {
        self <= other
    }
    #[inline(always)]
    fn eq(self, other: f32) -> bool {
        self == other
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    #[inline(always)]
    fn select(m: bool, a: f32, b: f32) -> f32 {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn any(m: bool) -> bool {
        m
    }
    #[inline(always)]
    fn powf(self, p: f32) -> f32 {
        f32::powf(self, p)
    }
}

// The lanes are held in LLVM vector types (on x86-64 the AVX types, which
// SSE2 code holds as two registers), not arrays. In arrays a value that
// crosses a branch, a loop over the lights or the merge after one, is split
// into eight scalars and gathered again lane by lane; the full-screen
// shading pass (floor.rs) took 705 instructions a step held in arrays and
// 347 held in vectors (docs/profile.md, fifth round). The arithmetic is still
// written as loops over the lanes, on arrays in and out, which LLVM turns
// into single vector instructions.
#[cfg(target_arch = "x86_64")]
type F32s = std::arch::x86_64::__m256;
#[cfg(target_arch = "x86_64")]
type U32s = std::arch::x86_64::__m256i;
#[cfg(not(target_arch = "x86_64"))]
type F32s = [f32; LANES];
#[cfg(not(target_arch = "x86_64"))]
type U32s = [u32; LANES];

/// Eight f32 lanes.
#[derive(Clone, Copy, Debug)]
pub struct Lanes(F32s);

/// Eight lane flags, each all ones (true) or all zeros, as vector compares
/// make them: selects are then bitwise and vectorise (`if` on a flag does not).
#[derive(Clone, Copy, Debug)]
pub struct Mask(U32s);

impl Lanes {
    #[inline(always)]
    pub fn from_array(a: [f32; LANES]) -> Lanes {
        // SAFETY: both are 32 bytes, and any bits are a valid f32.
        Lanes(unsafe { std::mem::transmute::<[f32; LANES], F32s>(a) })
    }
    #[inline(always)]
    pub fn to_array(self) -> [f32; LANES] {
        // SAFETY: as in `from_array`.
        unsafe { std::mem::transmute::<F32s, [f32; LANES]>(self.0) }
    }
    /// Lane `k`.
    #[inline(always)]
    pub fn lane(self, k: usize) -> f32 {
        self.to_array()[k]
    }
    /// `self`, as a value the optimiser cannot trace to where it came
    /// from. A buffer's lanes, blended with new ones and stored back whole,
    /// are otherwise compiled to a masked store (`vmaskmovps`), which AMD's
    /// cores run as microcode: perf put a fifth of the span walk's time on
    /// the depth buffer's (docs/profile.md, twenty-second round).
    #[inline(always)]
    pub fn opaque(self) -> Lanes {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::__m128;
            // SAFETY: 32 bytes as two halves (SSE2 is part of x86-64); the
            // asm is empty: it leaves both registers as they are.
            unsafe {
                let [mut low, mut high] = std::mem::transmute::<F32s, [__m128; 2]>(self.0);
                std::arch::asm!("/* {0} {1} */", inout(xmm_reg) low, inout(xmm_reg) high, options(pure, nomem, nostack, preserves_flags));
                Lanes(std::mem::transmute::<[__m128; 2], F32s>([low, high]))
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        self
    }
}

impl Mask {
    #[inline(always)]
    pub fn from_array(a: [u32; LANES]) -> Mask {
        // SAFETY: both are 32 bytes, and any bits are a valid u32.
        Mask(unsafe { std::mem::transmute::<[u32; LANES], U32s>(a) })
    }
    #[inline(always)]
    pub fn to_array(self) -> [u32; LANES] {
        // SAFETY: as in `from_array`.
        unsafe { std::mem::transmute::<U32s, [u32; LANES]>(self.0) }
    }
    /// Whether lane `k` is set.
    #[inline(always)]
    pub fn lane(self, k: usize) -> bool {
        self.to_array()[k] != 0
    }
    #[inline(always)]
    pub fn any(self) -> bool {
        self.bits() != 0
    }
    /// `bits` of a mask with every lane set.
    pub const ALL_BITS: u32 = (1 << LANES) - 1;

    /// Bit k set where lane k is, which the span loop walks set bit by set
    /// bit. On x86-64 two SSE movemasks (every x86-64 CPU has SSE; LLVM does
    /// not find them in the portable loop, which it scalarises lane by lane).
    #[inline(always)]
    pub fn bits(self) -> u32 {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{__m128i, _mm_castsi128_ps, _mm_movemask_ps};
            // SAFETY: 32 bytes as two halves; SSE2 is part of x86-64.
            unsafe {
                let [low, high] = std::mem::transmute::<U32s, [__m128i; 2]>(self.0);
                (_mm_movemask_ps(_mm_castsi128_ps(low)) | (_mm_movemask_ps(_mm_castsi128_ps(high)) << 4)) as u32
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let (a, mut b) = (self.to_array(), 0);
            for k in 0..LANES {
                b |= (a[k] >> 31) << k;
            }
            b
        }
    }

    /// The first `n` lanes (`n` at most `LANES`): one load from a table.
    #[inline(always)]
    pub fn first(n: usize) -> Mask {
        const fn table() -> [[u32; LANES]; LANES + 1] {
            let mut t = [[0; LANES]; LANES + 1];
            let mut n = 0;
            while n <= LANES {
                let mut k = 0;
                while k < n {
                    t[n][k] = u32::MAX;
                    k += 1;
                }
                n += 1;
            }
            t
        }
        const FIRST: [[u32; LANES]; LANES + 1] = table();
        Mask::from_array(FIRST[n.min(LANES)])
    }
}

/// The flag of `c`: all ones or all zeros.
#[inline(always)]
fn flag(c: bool) -> u32 {
    (c as u32).wrapping_neg()
}

/// `a` where the flag `m` is set, else `b`, bit by bit.
#[inline(always)]
fn pick(m: u32, a: f32, b: f32) -> f32 {
    f32::from_bits((a.to_bits() & m) | (b.to_bits() & !m))
}

impl BitAnd for Mask {
    type Output = Mask;
    #[inline(always)]
    fn bitand(self, o: Mask) -> Mask {
        let (mut m, o) = (self.to_array(), o.to_array());
        for k in 0..LANES {
            m[k] &= o[k];
        }
        Mask::from_array(m)
    }
}

impl Not for Mask {
    type Output = Mask;
    #[inline(always)]
    fn not(self) -> Mask {
        let mut m = self.to_array();
        for b in &mut m {
            *b = !*b;
        }
        Mask::from_array(m)
    }
}

// Every lane-wise operation is a plain loop over the lanes' array: LLVM
// vectorises those reliably once inlined, where `array::map` and
// `array::from_fn` may stay calls (then one lane at a time).
impl Lanes {
    #[inline(always)]
    pub fn from_fn(f: impl Fn(usize) -> f32) -> Lanes {
        let mut v = [0.0; LANES];
        for (k, x) in v.iter_mut().enumerate() {
            *x = f(k);
        }
        Lanes::from_array(v)
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f32) -> f32) -> Lanes {
        let mut v = self.to_array();
        for x in &mut v {
            *x = f(*x);
        }
        Lanes::from_array(v)
    }
    #[inline(always)]
    fn zip(self, o: Lanes, f: impl Fn(f32, f32) -> f32) -> Lanes {
        let (mut v, o) = (self.to_array(), o.to_array());
        for k in 0..LANES {
            v[k] = f(v[k], o[k]);
        }
        Lanes::from_array(v)
    }
    #[inline(always)]
    fn test(self, o: Lanes, f: impl Fn(f32, f32) -> bool) -> Mask {
        let (a, o) = (self.to_array(), o.to_array());
        let mut m = [0; LANES];
        for k in 0..LANES {
            m[k] = flag(f(a[k], o[k]));
        }
        Mask::from_array(m)
    }
}

macro_rules! lane_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $method(self, o: Lanes) -> Lanes {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        self.map(|a| -a)
    }
}

impl Real for Lanes {
    type Mask = Mask;
    #[inline(always)]
    fn splat(v: f32) -> Lanes {
        Lanes::from_array([v; LANES])
    }
    #[inline(always)]
    fn sqrt(self) -> Lanes {
        self.map(f32::sqrt)
    }
    #[inline(always)]
    fn max(self, o: Lanes) -> Lanes {
        // A compare and select: one vector max.
        self.zip(o, |a, b| pick(flag(a > b), a, b))
    }
    #[inline(always)]
    fn min(self, o: Lanes) -> Lanes {
        self.zip(o, |a, b| pick(flag(a < b), a, b))
    }
    #[inline(always)]
    fn gt(self, o: Lanes) -> Mask {
        self.test(o, |a, b| a > b)
    }
    #[inline(always)]
    fn lt(self, o: Lanes) -> Mask {
        self.test(o, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, o: Lanes) -> Mask {
        self.test(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn eq(self, o: Lanes) -> Mask {
        self.test(o, |a, b| a == b)
    }
    #[inline(always)]
    fn is_finite(self) -> Mask {
        // |x| <= MAX: false for inf and NaN alike. Not `|x| < inf`, which LLVM
        // turns into a class test (`llvm.is.fpclass`, merged with a
        // neighbouring `x > 0`) that x86 computes one lane at a time.
        self.test(Lanes::splat(f32::MAX), |a, max| a.abs() <= max)
    }
    #[inline(always)]
    fn select(m: Mask, a: Lanes, b: Lanes) -> Lanes {
        let (mut v, m, a) = (b.to_array(), m.to_array(), a.to_array());
        for k in 0..LANES {
            v[k] = pick(m[k], a[k], v[k]);
        }
        Lanes::from_array(v)
    }
    #[inline(always)]
    fn any(m: Mask) -> bool {
        m.any()
    }
    #[inline(always)]
    fn powf(self, p: f32) -> Lanes {
        if p == 0.0 {
            return Lanes::splat(1.0);
        }
        if is_squared_power(p) {
            return self.powi(p as u32);
        }
        self.map(|x| pick(flag(x > 0.0), exp2(p * log2(x)), 0.0))
    }
}

/// The largest whole exponent that `powf` computes by squaring: eight
/// squarings at most. Its relative error is then below `p` half-ulps
/// (1.5e-5 at 256, a 260th of a level on a colour of 1), against
/// `exp2(p log2 x)`'s one division and two polynomials for any `p`.
/// Glossiness is a whole number in most materials (MTL `Ns`, the default 32).
const MAX_SQUARED_POWER: f32 = 256.0;

/// Whether `powf` computes `x^p` by squaring: a whole `p` from 1 to
/// `MAX_SQUARED_POWER` (`powi`'s loop needs a bit set: a `p` below 1 that
/// converted to 0 would never end it).
#[inline(always)]
fn is_squared_power(p: f32) -> bool {
    (1.0..=MAX_SQUARED_POWER).contains(&p) && p.fract() == 0.0
}

impl Lanes {
    /// `self^p` for a whole `p >= 1`, by squaring: `x^p` is the product of
    /// the squarings `x^(2^k)` for the bits `k` set in `p` (a branch on the
    /// bits, which every lane shares).
    #[inline(always)]
    fn powi(self, mut p: u32) -> Lanes {
        let mut square = self;
        while p & 1 == 0 {
            square = square * square;
            p >>= 1;
        }
        let mut power = square;
        p >>= 1;
        while p != 0 {
            square = square * square;
            if p & 1 == 1 {
                power = power * square;
            }
            p >>= 1;
        }
        power
    }
}

/// Two sets of lanes computed together, each operation on both in turn, so
/// that their chains of dependent instructions interleave. The lighting of
/// eight pixels is one chain about 200 cycles long (square roots, divisions,
/// `powf`'s polynomials) of some 350 instructions, more than an
/// out-of-order core holds in flight: one set at a time, it waits on each
/// result in turn (docs/profile.md, fourteenth round).
#[derive(Clone, Copy, Debug)]
pub struct Pair<T>(pub T, pub T);

macro_rules! pair_op {
    ($trait:ident, $method:ident) => {
        impl<T: $trait<Output = T>> $trait for Pair<T> {
            type Output = Pair<T>;
            #[inline(always)]
            fn $method(self, o: Pair<T>) -> Pair<T> {
                Pair(self.0.$method(o.0), self.1.$method(o.1))
            }
        }
    };
}
pair_op!(Add, add);
pair_op!(Sub, sub);
pair_op!(Mul, mul);
pair_op!(Div, div);
pair_op!(BitAnd, bitand);

impl<T: Neg<Output = T>> Neg for Pair<T> {
    type Output = Pair<T>;
    #[inline(always)]
    fn neg(self) -> Pair<T> {
        Pair(-self.0, -self.1)
    }
}

impl<T: Not<Output = T>> Not for Pair<T> {
    type Output = Pair<T>;
    #[inline(always)]
    fn not(self) -> Pair<T> {
        Pair(!self.0, !self.1)
    }
}

impl<T: Real> Real for Pair<T> {
    type Mask = Pair<T::Mask>;
    #[inline(always)]
    fn splat(v: f32) -> Pair<T> {
        Pair(T::splat(v), T::splat(v))
    }
    #[inline(always)]
    fn sqrt(self) -> Pair<T> {
        Pair(self.0.sqrt(), self.1.sqrt())
    }
    #[inline(always)]
    fn max(self, o: Pair<T>) -> Pair<T> {
        Pair(self.0.max(o.0), self.1.max(o.1))
    }
    #[inline(always)]
    fn min(self, o: Pair<T>) -> Pair<T> {
        Pair(self.0.min(o.0), self.1.min(o.1))
    }
    #[inline(always)]
    fn gt(self, o: Pair<T>) -> Self::Mask {
        Pair(self.0.gt(o.0), self.1.gt(o.1))
    }
    #[inline(always)]
    fn lt(self, o: Pair<T>) -> Self::Mask {
        Pair(self.0.lt(o.0), self.1.lt(o.1))
    }
    #[inline(always)]
    fn le(self, o: Pair<T>) -> Self::Mask {
        Pair(self.0.le(o.0), self.1.le(o.1))
    }
    #[inline(always)]
    fn eq(self, o: Pair<T>) -> Self::Mask {
        Pair(self.0.eq(o.0), self.1.eq(o.1))
    }
    #[inline(always)]
    fn is_finite(self) -> Self::Mask {
        Pair(self.0.is_finite(), self.1.is_finite())
    }
    #[inline(always)]
    fn select(m: Self::Mask, a: Pair<T>, b: Pair<T>) -> Pair<T> {
        Pair(T::select(m.0, a.0, b.0), T::select(m.1, a.1, b.1))
    }
    #[inline(always)]
    fn any(m: Self::Mask) -> bool {
        T::any(m.0) || T::any(m.1)
    }
    #[inline(always)]
    fn powf(self, p: f32) -> Pair<T> {
        Pair(self.0.powf(p), self.1.powf(p))
    }
}

/// `log2(x)` for finite `x > 0`, to about 1e-7 absolute: `x = m 2^e` with
/// `m` in [sqrt(1/2), sqrt(2)), and `log2 m = 2 atanh(t) / ln 2` for
/// `t = (m - 1) / (m + 1)`, `|t| <= 0.172`, by its series to `t^9` (the
/// first term left out, `t^11 / 11`, is below 4e-10). Branch-free, so that
/// it vectorises. Both polynomials here are summed as Estrin's scheme has
/// it, pairs of terms and then pairs of those: the lighting waits on their
/// results, and Horner's form is twice as many dependent steps (the
/// shading floor took 0.92 of its time, docs/profile.md, fourteenth round).
#[inline(always)]
pub fn log2(x: f32) -> f32 {
    // Subnormals: scale into the normal range first.
    let tiny = flag(x < f32::MIN_POSITIVE);
    let x = pick(tiny, x * 16777216.0, x);
    let bits = x.to_bits();
    let e = ((bits >> 23) as i32 - 127) as f32 - pick(tiny, 24.0, 0.0);
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
    let big = flag(m > std::f32::consts::SQRT_2);
    let (m, e) = (pick(big, m * 0.5, m), e + pick(big, 1.0, 0.0));
    let t = (m - 1.0) / (m + 1.0);
    let t2 = t * t;
    const C: [f32; 5] = [2.885_39, 0.961_796_7, 0.577_078, 0.412_198_57, 0.320_598_9];
    let t4 = t2 * t2;
    e + t * ((C[0] + t2 * C[1]) + t4 * ((C[2] + t2 * C[3]) + t4 * C[4]))
}

/// `2^y`, to about 2e-7 relative, 0 below 2^-126 and infinite from 2^127.5:
/// `y = n + f` with `n` the nearest integer (by the 1.5 * 2^23 rounding
/// trick, which needs no float-to-int conversion) and `|f| <= 1/2`, `2^f`
/// by its Taylor series to `f^7` (the next term is below 6e-9), summed as
/// `log2`'s is.
#[inline(always)]
pub fn exp2(y: f32) -> f32 {
    const ROUND: f32 = 12_582_912.0;
    // max/min, not clamp: they vectorise (and y is never NaN here).
    #[allow(clippy::manual_clamp)]
    let y = y.max(-127.0).min(128.0);
    let n = (y + ROUND) - ROUND;
    let f = y - n;
    const C: [f32; 7] = [std::f32::consts::LN_2, 0.240_226_5, 0.055_504_11, 0.009_618_129, 0.001_333_355_8, 1.540_353e-4, 1.525_273_4e-5];
    let f2 = f * f;
    let f4 = f2 * f2;
    let p = ((1.0 + f * C[0]) + f2 * (C[1] + f * C[2])) + f4 * ((C[3] + f * C[4]) + f2 * (C[5] + f * C[6]));
    // 2^n by building the exponent bits: n + 127 lies in [0, 255] here.
    let biased = (y + ROUND).to_bits().wrapping_sub(ROUND.to_bits()).wrapping_add(127);
    pick(flag(y <= -127.0), 0.0, pick(flag(y >= 128.0), f32::INFINITY, p * f32::from_bits(biased << 23)))
}

/// A 3-vector of `Real`s: one point, or eight.
#[derive(Clone, Copy, Debug)]
pub struct V3<T> {
    pub x: T,
    pub y: T,
    pub z: T,
}

impl<T: Real> V3<T> {
    #[inline(always)]
    pub fn splat(v: Vec3) -> V3<T> {
        V3 { x: T::splat(v.x), y: T::splat(v.y), z: T::splat(v.z) }
    }
    /// glam's order of operations, so that the f32 instance is glam's result.
    #[inline(always)]
    pub fn dot(self, o: V3<T>) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    pub fn length(self) -> T {
        self.dot(self).sqrt()
    }
    /// The vector scaled to unit length, as glam's `normalize` does it: one
    /// division and one square root, for three products, not three
    /// divisions (no check: a zero vector gives NaN lanes, whose results the
    /// caller must not use).
    #[inline(always)]
    pub fn unit(self) -> V3<T> {
        self.scale(T::splat(1.0) / self.length())
    }
    #[inline(always)]
    pub fn scale(self, s: T) -> V3<T> {
        V3 { x: self.x * s, y: self.y * s, z: self.z * s }
    }
    /// Component-wise product with a constant colour.
    #[inline(always)]
    pub fn tint(self, c: Vec3) -> V3<T> {
        V3 { x: self.x * T::splat(c.x), y: self.y * T::splat(c.y), z: self.z * T::splat(c.z) }
    }
    #[inline(always)]
    pub fn min(self, s: T) -> V3<T> {
        V3 { x: self.x.min(s), y: self.y.min(s), z: self.z.min(s) }
    }
    #[inline(always)]
    pub fn clamp01(self) -> V3<T> {
        let (zero, one) = (T::splat(0.0), T::splat(1.0));
        V3 { x: self.x.max(zero).min(one), y: self.y.max(zero).min(one), z: self.z.max(zero).min(one) }
    }
    #[inline(always)]
    pub fn select(m: T::Mask, a: V3<T>, b: V3<T>) -> V3<T> {
        V3 { x: T::select(m, a.x, b.x), y: T::select(m, a.y, b.y), z: T::select(m, a.z, b.z) }
    }
}

impl V3<Lanes> {
    /// The eight points' coordinates, x, y and z.
    #[inline(always)]
    pub fn to_arrays(self) -> [[f32; LANES]; 3] {
        [self.x.to_array(), self.y.to_array(), self.z.to_array()]
    }
    #[inline(always)]
    pub fn from_arrays([x, y, z]: [[f32; LANES]; 3]) -> V3<Lanes> {
        V3 { x: Lanes::from_array(x), y: Lanes::from_array(y), z: Lanes::from_array(z) }
    }
    /// Point `k` of the eight.
    #[inline(always)]
    pub fn lane(self, k: usize) -> Vec3 {
        Vec3::new(self.x.lane(k), self.y.lane(k), self.z.lane(k))
    }
}

impl<T: Real> V3<Pair<T>> {
    /// Two sets of points as one.
    #[inline(always)]
    pub fn pair(a: V3<T>, b: V3<T>) -> V3<Pair<T>> {
        V3 { x: Pair(a.x, b.x), y: Pair(a.y, b.y), z: Pair(a.z, b.z) }
    }
    /// The two sets again.
    #[inline(always)]
    pub fn halves(self) -> [V3<T>; 2] {
        [V3 { x: self.x.0, y: self.y.0, z: self.z.0 }, V3 { x: self.x.1, y: self.y.1, z: self.z.1 }]
    }
}

impl<T: Real> Add for V3<T> {
    type Output = V3<T>;
    #[inline(always)]
    fn add(self, o: V3<T>) -> V3<T> {
        V3 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
}

/// Component-wise product (a colour by a per-pixel colour).
impl<T: Real> Mul for V3<T> {
    type Output = V3<T>;
    #[inline(always)]
    fn mul(self, o: V3<T>) -> V3<T> {
        V3 { x: self.x * o.x, y: self.y * o.y, z: self.z * o.z }
    }
}

impl<T: Real> Sub for V3<T> {
    type Output = V3<T>;
    #[inline(always)]
    fn sub(self, o: V3<T>) -> V3<T> {
        V3 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
}

impl<T: Real> Neg for V3<T> {
    type Output = V3<T>;
    #[inline(always)]
    fn neg(self) -> V3<T> {
        V3 { x: -self.x, y: -self.y, z: -self.z }
    }
}

impl From<Vec3> for V3<f32> {
    #[inline(always)]
    fn from(v: Vec3) -> V3<f32> {
        V3 { x: v.x, y: v.y, z: v.z }
    }
}

impl From<V3<f32>> for Vec3 {
    #[inline(always)]
    fn from(v: V3<f32>) -> Vec3 {
        Vec3::new(v.x, v.y, v.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_log2_and_exp2_match_libm() {
        // From the subnormals to 1e6: log2 within 2e-7 of max(|log2 x|, 1)
        // (f32's relative spacing is 1.2e-7), exp2 within 3e-7 relative.
        let mut x = f32::from_bits(1);
        while x < 1e6 {
            assert!((log2(x) - x.log2()).abs() <= 2e-7 * x.log2().abs().max(1.0), "log2({x}) = {} vs {}", log2(x), x.log2());
            x = (x * 1.013).max(f32::from_bits(x.to_bits() + 1));
        }
        let mut y = -126.0f32;
        while y < 127.0 {
            let (fast, exact) = (exp2(y), y.exp2());
            assert!((fast - exact).abs() <= 3e-7 * exact, "exp2({y}) = {fast} vs {exact}");
            y += 0.0371;
        }
        assert_eq!(exp2(0.0), 1.0);
        assert_eq!(log2(1.0), 0.0);
        assert_eq!(exp2(-1000.0), 0.0);
        assert_eq!(exp2(1000.0), f32::INFINITY);
    }

    #[test]
    fn lane_powf_matches_libm_where_the_lighting_uses_it() {
        // Bases in [0, 1] (cosines, spot ramps), exponents 0 to 1e4. Whole
        // exponents up to 256 are squarings: each product rounds by half an
        // ulp (6e-8) and the later squarings double what came before, so at
        // most p half-ulps relative. Others: about ln 2 times the error of
        // p log2(x), that is ln 2 p |log2 x| 2e-7, plus exp2's 3e-7: small
        // where the lighting is bright (x near 1), larger only on values
        // far below a level. Both within 1e-6 more relative (libm's own
        // rounding), 1e-37 absolute (results in the subnormals).
        for p in [0.0f32, 0.5, 1.0, 2.0, 3.0, 7.3, 32.0, 128.0, 255.0, 256.0, 257.0, 1e4] {
            let base = Lanes::from_fn(|k| [0.0, 1e-30, 0.01, 0.3, 0.71, 0.95, 0.999_9, 1.0][k]);
            let fast = base.powf(p);
            for k in 0..LANES {
                let exact = base.lane(k).powf(p);
                let relative = if is_squared_power(p) { p * 6e-8 } else { 0.7 * p * base.lane(k).max(1e-30).log2().abs() * 2.4e-7 };
                let tol = exact * (relative + 1e-6) + 1e-37;
                assert!((fast.lane(k) - exact).abs() <= tol, "{}^{p} = {} vs {exact}", base.lane(k), fast.lane(k));
            }
        }
    }

    #[test]
    fn whole_powers_are_squarings_and_others_are_not() {
        // The squaring path gives x^3 as x * x^2 exactly, the same products
        // in the same order; exp2(3 log2 x) rounds otherwise for some of
        // these x, so this fails if whole powers took that path.
        let xs = Lanes::from_fn(|k| 0.61 + 0.047 * k as f32);
        let cubes = xs.powf(3.0);
        let by_hand = |k: usize| xs.lane(k) * (xs.lane(k) * xs.lane(k));
        assert!((0..LANES).all(|k| cubes.lane(k) == by_hand(k)), "{cubes:?}");
        assert!((0..LANES).any(|k| exp2(3.0 * log2(xs.lane(k))) != by_hand(k)));
        // p = 1 is x itself (a spot light's default falloff).
        assert_eq!(Lanes::splat(0.3).powf(1.0).lane(0), 0.3);
        assert_eq!(Lanes::splat(0.0).powf(5.0).lane(0), 0.0);
        // Squarings from 1 to 256 only: below 1 (a negative whole exponent
        // included, which `powi` would loop on forever) and past 256, the polynomial.
        let squared: Vec<f32> = [-2.0, -0.0, 0.5, 1.0, 2.0, 255.0, 256.0, 257.0, 1e4].into_iter().filter(|&p| is_squared_power(p)).collect();
        assert_eq!(squared, [1.0, 2.0, 255.0, 256.0]);
    }

    #[test]
    fn lane_min_max_agree_with_f32_for_a_number_as_second_operand() {
        let a = Lanes::from_fn(|k| if k % 2 == 0 { f32::NAN } else { k as f32 });
        let b = Lanes::splat(3.0);
        for k in 0..LANES {
            assert_eq!(a.max(b).lane(k), a.lane(k).max(3.0));
            assert_eq!(a.min(b).lane(k), a.lane(k).min(3.0));
        }
    }
}
