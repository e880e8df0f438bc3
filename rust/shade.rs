//! The three shading modes of SPEC.md 'Shading modes', over the one lighting
//! function: what each mode precomputes per vertex or per triangle, and what
//! it computes per pixel.

use crate::light::Material;
use crate::lanes::{Lanes, Real, LANES, V3};
use crate::lighting::{shade, shade_point, Lights, SpecularModel, Viewer};
use crate::raster::scan::{Pixels, Shaded, SpanShader, GOURAUD_COLOUR, UV};
use crate::normals::unit_face;
use crate::raster::setup::Setup;
use glam::{DVec3, Vec3};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShadingMode {
    /// One colour per triangle, lit at the centroid with the face normal.
    Flat,
    /// Lit per vertex, colours interpolated.
    Gouraud,
    /// Normals and positions interpolated, lit per pixel.
    Phong,
    /// Per triangle, the cheapest of the three within an error tolerance (adaptive.rs).
    Auto,
}

impl ShadingMode {
    /// The three modes a triangle can be drawn in, in order of cost.
    pub const CONCRETE: [ShadingMode; 3] = [ShadingMode::Flat, ShadingMode::Gouraud, ShadingMode::Phong];

    pub fn name(self) -> &'static str {
        match self {
            ShadingMode::Flat => "flat",
            ShadingMode::Gouraud => "gouraud",
            ShadingMode::Phong => "phong",
            ShadingMode::Auto => "auto",
        }
    }
}

/// Everything lighting needs that is fixed for a whole mesh.
pub struct ShadeContext<'a> {
    pub materials: &'a [Material],
    pub lights: &'a Lights,
    pub model: SpecularModel,
    pub viewer: Viewer,
    pub two_sided: bool,
}

impl ShadeContext<'_> {
    /// The unclamped colour of material `m` at `p` with unit normal `n`,
    /// its `ka` and `kd` multiplied by `tint` (a vertex colour) where given.
    #[inline]
    pub fn light(&self, m: u32, p: Vec3, n: Vec3, tint: Option<Vec3>) -> Vec3 {
        let material = &self.materials[m as usize];
        // The untinted call is `shade_point`'s own (a runtime tint in it measured 2x slower per triangle).
        match tint {
            None => shade_point(material, self.lights, self.model, p, n, self.viewer.at(p)),
            Some(t) => shade(material, self.lights, self.model, V3::from(p), V3::from(n), V3::from(self.viewer.at(p)), Some(V3::from(t))).into(),
        }
    }

    /// `light` at a span step's pixels (or two steps', `Pair`).
    #[inline(always)]
    pub fn light_points<R: Real>(&self, m: u32, p: V3<R>, n: V3<R>, tint: Option<V3<R>>) -> V3<R> {
        shade(&self.materials[m as usize], self.lights, self.model, p, n, self.viewer.at_points(p), tint)
    }

    /// `light` of many points, `LANES` of one material at a time (the lanes'
    /// lighting, whose powf is within 1.5e-5 of libm's): setup's batches, flat's
    /// centroids and Gouraud's vertices. `input(k)` is point k's material,
    /// position, unit normal and tint (read only where `tinted`), or None for
    /// a point not to light; `output(k, colour)` receives the others.
    #[inline(always)]
    pub fn light_all(&self, count: usize, tinted: bool, input: impl Fn(usize) -> Option<LitPoint>, mut output: impl FnMut(usize, Vec3)) {
        let mut batch = [(0usize, LitPoint::default()); LANES];
        let mut len = 0;
        for i in 0..count {
            let Some(point) = input(i) else { continue };
            if len == LANES || (len > 0 && batch[0].1.material != point.material) {
                self.light_batch(&batch[..len], tinted, &mut output);
                len = 0;
            }
            batch[len] = (i, point);
            len += 1;
        }
        if len > 0 {
            self.light_batch(&batch[..len], tinted, &mut output);
        }
    }

    /// Light one batch of `light_all`'s points, all of one material. A
    /// method, always inlined: as a closure called from two places it was
    /// left out of line, compiled for the baseline instruction set whatever
    /// its callers were compiled for (docs/profile.md, eighteenth round).
    #[inline(always)]
    fn light_batch(&self, batch: &[(usize, LitPoint)], tinted: bool, output: &mut impl FnMut(usize, Vec3)) {
        // Lanes past the batch repeat its first point: lit, not written.
        let mut lanes = [[[0.0; LANES]; 3]; 3];
        for k in 0..LANES {
            let q = &batch[if k < batch.len() { k } else { 0 }].1;
            for (lane, v) in lanes.iter_mut().zip([q.position, q.normal, q.tint]) {
                (lane[0][k], lane[1][k], lane[2][k]) = (v.x, v.y, v.z);
            }
        }
        let [p, n, t] = lanes.map(V3::from_arrays);
        let c = self.light_points(batch[0].1.material, p, n, tinted.then_some(t));
        let c = c.to_arrays();
        for (k, (i, _)) in batch.iter().enumerate() {
            output(*i, Vec3::new(c[0][k], c[1][k], c[2][k]));
        }
    }
}

/// A point to light in a batch (`ShadeContext::light_all`).
#[derive(Clone, Copy, Debug, Default)]
pub struct LitPoint {
    pub material: u32,
    pub position: Vec3,
    pub normal: Vec3,
    /// A vertex colour multiplying `ka` and `kd`.
    pub tint: Vec3,
}

/// A set-up triangle with its shading inputs, laid out for the pixel loop.
#[derive(Clone, Copy, Debug)]
pub struct Triangle {
    pub setup: Setup,
    /// Flat: [clamped colour, _, _]; Gouraud: clamped vertex colours;
    /// Phong: the mesh's vertex colours where `tinted` (positions come from
    /// the setup's attribute planes); textured flat and Gouraud: `split`'s `e`.
    pub a: [Vec3; 3],
    /// Flat: [linear colour, _, _]; Gouraud: linear vertex colours;
    /// textured flat and Gouraud: `split`'s `a`;
    /// Phong: unit vertex normals, flipped where a back face is lit two-sided.
    pub b: [Vec3; 3],
    /// The face normal (flipped likewise): Phong's fallback; zero for
    /// untextured Gouraud, whose pixels never read it.
    pub face_normal: Vec3,
    pub material: u32,
    /// The mode this triangle is drawn in (never Auto).
    pub mode: ShadingMode,
    /// Its material is transparent: drawn by the transparent passes, not the opaque one.
    pub transparent: bool,
    /// Phong: its mesh has vertex colours, interpolated per pixel from `a`.
    pub tinted: bool,
    /// Its material has a texture, sampled per pixel at the UV planes.
    pub textured: bool,
    /// Its index in the scene (meshes' triangles numbered in order), for the id buffer.
    pub id: u32,
}

impl Shaded for Triangle {
    #[inline(always)]
    fn setup(&self) -> &Setup {
        &self.setup
    }
    #[inline(always)]
    fn id(&self) -> i64 {
        self.id as i64
    }
}

/// The original triangle as shading sees it. Its normals are read where
/// they are used (`normal`, `face_normal`): an untextured Gouraud triangle
/// whose corners the vertex stage lit reads neither.
pub struct Corners<'a> {
    pub positions: [Vec3; 3],
    /// The posed mesh's vertex normals, and the corners' indices into them.
    pub normals: &'a [Vec3],
    pub indices: [usize; 3],
    /// `normals::face_cross` of the positions: nonzero and finite.
    pub face: DVec3,
    pub material: u32,
    /// The mesh's vertex colours at the corners, where it has them.
    pub tints: Option<[Vec3; 3]>,
    /// Gouraud: the vertex colours computed in the vertex stage (front and back),
    /// None for a corner that must be lit here (its normal falls back, or the
    /// vertex was lit with another material).
    pub colours: [Option<(Vec3, Vec3)>; 3],
}

impl Corners<'_> {
    /// Corner `k`'s vertex normal; `Vec3::ZERO` where it falls back to the face normal.
    #[inline(always)]
    pub fn normal(&self, k: usize) -> Vec3 {
        self.normals[self.indices[k]]
    }

    /// The unit face normal.
    #[inline(always)]
    pub fn face_normal(&self) -> Vec3 {
        unit_face(self.face)
    }
}

fn clamp01(c: Vec3) -> Vec3 {
    c.clamp(Vec3::ZERO, Vec3::ONE)
}

/// A textured triangle's lighting at a point, split as `e + s a` for the
/// texture sample `s` (the colour is linear in the tint): `e` untinted
/// (emission, specular), `a` the ambient and diffuse part under `tint`.
fn split(ctx: &ShadeContext, m: u32, p: Vec3, n: Vec3, tint: Vec3) -> (Vec3, Vec3) {
    let e = ctx.light(m, p, n, Some(Vec3::ZERO));
    (e, ctx.light(m, p, n, Some(tint)) - e)
}

/// The shading inputs (a, b, face normal) of a triangle for `mode` (a
/// concrete one: Auto has chosen before), lit from the front or, where
/// two-sided lighting applies to a back face, from behind. `textured`: for
/// flat and Gouraud, `a` and `b` are `split`'s `e` and `a` (at the centroid
/// in `[0]`, or per corner), for the texture sample per pixel. An
/// untextured flat triangle is lit in a batch instead (`flat_point`,
/// `flat_inputs`): here its `a` and `b` are left zero.
#[inline(always)]
pub fn inputs(mode: ShadingMode, ctx: &ShadeContext, t: &Corners, front: bool, textured: bool) -> ([Vec3; 3], [Vec3; 3], Vec3) {
    let flip = if front || !ctx.two_sided { 1.0 } else { -1.0 };
    let face = || t.face_normal() * flip;
    match mode {
        ShadingMode::Flat if textured => {
            let centroid = (t.positions[0] + t.positions[1] + t.positions[2]) / 3.0;
            let tint = t.tints.map_or(Vec3::ONE, |c| (c[0] + c[1] + c[2]) / 3.0);
            let n = face();
            let (e, a) = split(ctx, t.material, centroid, n, tint);
            ([e; 3], [a; 3], n)
        }
        ShadingMode::Gouraud if textured => {
            let c = [textured_corner(ctx, t, 0, flip), textured_corner(ctx, t, 1, flip), textured_corner(ctx, t, 2, flip)];
            ([c[0].0, c[1].0, c[2].0], [c[0].1, c[1].1, c[2].1], face())
        }
        // Lit in the setup's batch, from `flat_point`; `flat_inputs` fills these in.
        ShadingMode::Flat => ([Vec3::ZERO; 3], [Vec3::ZERO; 3], face()),
        ShadingMode::Gouraud => {
            let c = [gouraud_colour(ctx, t, 0, flip), gouraud_colour(ctx, t, 1, flip), gouraud_colour(ctx, t, 2, flip)];
            // SPEC.md: each vertex colour is clamped before interpolating, as GL
            // does. No pixel of an untextured Gouraud triangle reads its face
            // normal (`Triangle::face_normal`): it is left zero, and normalised
            // only for a corner that falls back to it.
            ([clamp01(c[0]), clamp01(c[1]), clamp01(c[2])], c, Vec3::ZERO)
        }
        ShadingMode::Phong | ShadingMode::Auto => (t.tints.unwrap_or([Vec3::ZERO; 3]), [corner_normal(t, 0, flip), corner_normal(t, 1, flip), corner_normal(t, 2, flip)], face()),
    }
}

/// Corner `k`'s normal, flipped by `flip` as `inputs` flips it: its vertex
/// normal, or the face normal where that falls back.
#[inline(always)]
pub(crate) fn corner_normal(t: &Corners, k: usize, flip: f32) -> Vec3 {
    let n = t.normal(k);
    if n == Vec3::ZERO {
        t.face_normal() * flip
    } else {
        n * flip
    }
}

/// Textured Gouraud's `split` at corner `k`. A function, always inlined:
/// as a closure it was left out of line, compiled for the baseline
/// instruction set whatever its caller was compiled for.
#[inline(always)]
fn textured_corner(ctx: &ShadeContext, t: &Corners, k: usize, flip: f32) -> (Vec3, Vec3) {
    split(ctx, t.material, t.positions[k], corner_normal(t, k, flip), t.tints.map_or(Vec3::ONE, |c| c[k]))
}

/// Gouraud's colour at corner `k`: the vertex stage's, front or back by `flip`.
#[inline(always)]
fn gouraud_colour(ctx: &ShadeContext, t: &Corners, k: usize, flip: f32) -> Vec3 {
    match t.colours[k] {
        Some((front, back)) => if flip > 0.0 { front } else { back },
        None => light_corner(ctx, t, k, flip),
    }
}

/// A corner that the vertex stage did not light (its normal falls back to
/// the face normal, or its vertex was lit with another material), lit here.
/// Out of line, being rare: as part of a closure for every corner, it left
/// that closure out of line, a call a corner.
#[inline(never)]
fn light_corner(ctx: &ShadeContext, t: &Corners, k: usize, flip: f32) -> Vec3 {
    ctx.light(t.material, t.positions[k], corner_normal(t, k, flip), t.tints.map(|c| c[k]))
}

/// Where flat shading lights an untextured triangle (SPEC.md 'Shading
/// modes': at the centroid with the face normal, flipped as `inputs` flips
/// it), with the corners' mean vertex colour as its tint.
pub fn flat_point(ctx: &ShadeContext, t: &Corners, front: bool) -> LitPoint {
    let flip = if front || !ctx.two_sided { 1.0 } else { -1.0 };
    LitPoint {
        material: t.material,
        position: (t.positions[0] + t.positions[1] + t.positions[2]) / 3.0,
        normal: t.face_normal() * flip,
        tint: t.tints.map_or(Vec3::ONE, |c| (c[0] + c[1] + c[2]) / 3.0),
    }
}

/// An untextured flat triangle's inputs from its lit colour `c`: `a` clamped, `b` linear.
pub fn flat_inputs(t: &mut Triangle, c: Vec3) {
    t.a = [clamp01(c); 3];
    t.b = [c; 3];
}

pub struct FlatShader;
pub struct GouraudShader;
/// The material's texture at the pixels' texture coordinates (white where
/// the material has none: never, for a triangle drawn textured).
#[inline(always)]
fn texel(ctx: &ShadeContext, t: &Triangle, px: &Pixels) -> V3<Lanes> {
    match &ctx.materials[t.material as usize].texture {
        Some(texture) => texture.sample(px.attribute(UV[0]), px.attribute(UV[1])),
        None => V3::splat(Vec3::ONE),
    }
}

/// Flat and Gouraud on a textured triangle: `e + s a` (`split`), the sample
/// `s` per pixel, `e` and `a` the centroid's (flat) or interpolated from the
/// corners' (Gouraud); clamped per pixel (a vertex colour cannot be clamped
/// before the texture multiplies it).
pub struct TexturedShader<'a, const GOURAUD: bool>(pub &'a ShadeContext<'a>);

impl<const GOURAUD: bool> SpanShader<Triangle> for TexturedShader<'_, GOURAUD> {
    const WEIGHTS: bool = true;
    #[inline(always)]
    fn shade(&self, t: &Triangle, px: &Pixels) -> (V3<Lanes>, V3<Lanes>) {
        let (e, a) = if GOURAUD { (mix(&t.a, &px.b), mix(&t.b, &px.b)) } else { (V3::splat(t.a[0]), V3::splat(t.b[0])) };
        let c = e + texel(self.0, t, px) * a;
        (c, c.clamp01())
    }
}

/// Phong; `TINTED`: with the vertex colours of `Triangle::a` interpolated
/// per pixel; `TEXTURED`: times the material's texture at the pixel's
/// texture coordinates (shaders of their own, so the plain loop has no trace of them).
pub struct PhongShader<'a, const TINTED: bool, const TEXTURED: bool>(pub &'a ShadeContext<'a>);

impl SpanShader<Triangle> for FlatShader {
    const WEIGHTS: bool = false;
    const UNIFORM: bool = true;
    #[inline(always)]
    fn shade(&self, t: &Triangle, _: &Pixels) -> (V3<Lanes>, V3<Lanes>) {
        (V3::splat(t.b[0]), V3::splat(t.a[0]))
    }
}

/// `sum_i b_i v_i`, in this order (the f32 sums round as glam's would).
#[inline(always)]
fn mix(v: &[Vec3; 3], b: &[Lanes; 3]) -> V3<Lanes> {
    V3::splat(v[0]).scale(b[0]) + V3::splat(v[1]).scale(b[1]) + V3::splat(v[2]).scale(b[2])
}

/// Gouraud's clamped vertex colours are interpolated through planes of
/// their own (`GOURAUD_COLOUR`), perspective-correct as the weights are: a
/// plane and a product a channel per step, not the weights and their mix.
/// The linear output mixes the unclamped colours with the weights.
impl SpanShader<Triangle> for GouraudShader {
    const WEIGHTS: bool = false;
    const LINEAR_WEIGHTS: bool = true;
    const INV_Q: bool = true;
    #[inline(always)]
    fn shade(&self, t: &Triangle, px: &Pixels) -> (V3<Lanes>, V3<Lanes>) {
        // Clamped again: the planes' rounding can leave a colour of 1 a little above it.
        let [r, g, b] = GOURAUD_COLOUR;
        (mix(&t.b, &px.b), V3 { x: px.attribute(r), y: px.attribute(g), z: px.attribute(b) }.clamp01())
    }
}

/// Below this squared length an interpolated normal is treated as zero
/// (SPEC.md: it falls back to the face normal).
const MIN_NORMAL_LENGTH2: f32 = 1e-12;

/// Phong's per-pixel normal: `pixel_direction` renormalised, for the
/// refraction of transparent surfaces (the lighting takes the direction).
#[inline(always)]
pub fn pixel_normal(t: &Triangle, b: &[Lanes; 3]) -> V3<Lanes> {
    pixel_direction(t, b).unit()
}

/// The direction of Phong's per-pixel normal: the vertex normals
/// interpolated with weights `b`, the face normal where that vanishes; not
/// of unit length: the lighting divides its cosines by its length
/// (lighting.rs `Surface`), in the queue (`PhongShader::light_queued`) once
/// for the eight lanes of a lighting call, not the two or three lit lanes
/// of a small triangle's step (docs/profile.md, thirtieth round).
#[inline(always)]
fn pixel_direction(t: &Triangle, b: &[Lanes; 3]) -> V3<Lanes> {
    let n = mix(&t.b, b);
    let len2 = n.dot(n);
    let usable = len2.gt(Lanes::splat(MIN_NORMAL_LENGTH2)) & len2.is_finite();
    V3::select(usable, n, V3::splat(t.face_normal))
}

/// The pixels' world positions, from their planes.
#[inline(always)]
fn pixel_position(px: &Pixels) -> V3<Lanes> {
    V3 { x: px.attribute(0), y: px.attribute(1), z: px.attribute(2) }
}

impl<const TINTED: bool, const TEXTURED: bool> SpanShader<Triangle> for PhongShader<'_, TINTED, TEXTURED> {
    const WEIGHTS: bool = true;
    const AVX512: bool = true;
    const DEFERS: bool = !TINTED && !TEXTURED;
    /// Plain Phong (no tint, no texture) is lit from the walker's queue.
    #[inline(always)]
    fn deferred(&self, t: &Triangle, px: &Pixels) -> Option<(u32, V3<Lanes>, V3<Lanes>)> {
        if !TINTED && !TEXTURED {
            Some((t.material, pixel_position(px), pixel_direction(t, &px.b)))
        } else {
            None
        }
    }
    #[inline(always)]
    fn light_queued<R: Real>(&self, material: u32, p: V3<R>, n: V3<R>) -> (V3<R>, V3<R>) {
        let c = self.0.light_points(material, p, n, None);
        (c, c.clamp01())
    }
    #[inline(always)]
    fn shade(&self, t: &Triangle, px: &Pixels) -> (V3<Lanes>, V3<Lanes>) {
        let p = pixel_position(px);
        let mut tint = if TINTED { Some(mix(&t.a, &px.b)) } else { None };
        if TEXTURED {
            let s = texel(self.0, t, px);
            tint = Some(match tint {
                Some(c) => c * s,
                None => s,
            });
        }
        let c = self.0.light_points(t.material, p, pixel_direction(t, &px.b), tint);
        (c, c.clamp01())
    }
}
