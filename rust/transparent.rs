//! The transparent passes (SPEC.md 'Refraction', docs/refraction.md). After
//! the opaque pass, transparent triangles are rasterised twice with the one
//! span walker: back faces into one layer (depth and normal of the exit
//! surface), front faces into another (the entry surface). Then at each pixel
//! where the entry surface is nearest, the view ray is refracted at the entry,
//! its path inside estimated from the two depths, refracted again at the exit
//! (total internal reflection there bounces inside, at most
//! `MAX_INTERNAL_BOUNCES` times), attenuated by `exp(-beta d)` and added to
//! the Fresnel-weighted reflection of the environment. What the leaving ray
//! sees is looked up in the opaque pass's image where it lands on screen, in
//! the environment otherwise. Nothing here runs for a scene without glass.

use crate::camera::Camera;
use crate::environment::Environment;
use crate::lanes::{Lanes, V3};
use crate::raster::scan::{quantise, Band, Pixels, Shaded, SpanShader};
use crate::raster::setup::Setup;
use crate::refraction::{absorption, fresnel, reflect, refract, Glass, OUTSIDE_IOR};
use crate::shade::{pixel_normal, Triangle};
use glam::{Mat4, Vec3, Vec4};
use rayon::prelude::*;

/// Total internal reflections followed inside a medium before the path is
/// given up (its light counted as absorbed).
pub const MAX_INTERNAL_BOUNCES: usize = 2;

/// Which interfaces bend the view ray (the speed/accuracy study compares them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refraction {
    /// Nothing bends: the background straight behind, weighted by the entry's
    /// Fresnel transmittance and the absorption along the straight path.
    None,
    /// Refracted at the entry surface only; the ray then goes straight on.
    Single,
    /// Refracted at entry and exit, with total internal reflection (the default).
    Double,
}

impl Refraction {
    pub fn name(self) -> &'static str {
        match self {
            Refraction::None => "none",
            Refraction::Single => "single",
            Refraction::Double => "double",
        }
    }
}

/// One transparent pass's per-pixel record: nearest depth (NDC, for the
/// test), unit world normal, view depth, and the index of the glass drawn
/// (-1 where none). The 8-bit colour the span walker writes is not read.
pub struct Layer {
    zbuf: Vec<f32>,
    normal: Vec<f32>,
    depth: Vec<f32>,
    glass: Vec<i64>,
    unused_rgb: Vec<u8>,
}

impl Layer {
    pub fn new(pixels: usize) -> Layer {
        Layer { zbuf: vec![1.0; pixels], normal: vec![0.0; 3 * pixels], depth: vec![f32::INFINITY; pixels], glass: vec![-1; pixels], unused_rgb: vec![0; 3 * pixels] }
    }

    /// The layer as bands of `band_rows` rows, for the span walker.
    pub fn bands(&mut self, width: usize, band_rows: usize) -> Vec<Band<'_>> {
        let rows = band_rows * width;
        let mut normal = self.normal.chunks_mut(3 * rows);
        let mut depth = self.depth.chunks_mut(rows);
        let mut glass = self.glass.chunks_mut(rows);
        self.unused_rgb
            .chunks_mut(3 * rows)
            .zip(self.zbuf.chunks_mut(rows))
            .enumerate()
            .map(|(i, (rgb, zbuf))| Band { y0: i * band_rows, rows: zbuf.len() / width, width, rgb, zbuf, linear: normal.next(), depth: depth.next(), ids: glass.next(), bary: None, colour: None })
            .collect()
    }

    /// The glass drawn at pixel `i`, its unit normal and view depth.
    #[inline]
    fn at(&self, i: usize) -> Option<(i64, Vec3, f32)> {
        let g = self.glass[i];
        (g >= 0).then(|| (g, Vec3::from_slice(&self.normal[3 * i..3 * i + 3]), self.depth[i]))
    }
}

/// A transparent triangle as its pass draws it: the id the span walker
/// records is the index of its glass in the scene's table.
pub struct Surface<'a> {
    pub tri: &'a Triangle,
    pub glass: i64,
}

impl Shaded for Surface<'_> {
    #[inline(always)]
    fn setup(&self) -> &Setup {
        &self.tri.setup
    }
    #[inline(always)]
    fn id(&self) -> i64 {
        self.glass
    }
}

/// Writes the interpolated unit normal where the colour would go.
pub struct NormalShader;

impl SpanShader<Surface<'_>> for NormalShader {
    const WEIGHTS: bool = true;
    #[inline(always)]
    fn shade(&self, s: &Surface, px: &Pixels) -> (V3<Lanes>, V3<Lanes>) {
        let n = pixel_normal(s.tri, &px.b);
        (n, n)
    }
}

/// Pixel rays, projection to pixels and view depth, for one camera and image,
/// in float32 like the rest of the per-pixel work (the matrices are built in
/// float64 and rounded once).
struct Screen {
    view_proj: Mat4,
    inv_view_proj: Mat4,
    /// The view matrix's third row: view depth is `-(row . (p, 1))`.
    depth_row: Vec4,
    forward: Vec3,
    width: f32,
    height: f32,
    columns: usize,
}

impl Screen {
    fn new(camera: &Camera, width: usize, height: usize) -> Screen {
        let view = camera.view();
        let view_proj = camera.projection_matrix(width as f64 / height as f64) * view;
        let forward = (camera.target - camera.eye).normalize().as_vec3();
        Screen {
            view_proj: view_proj.as_mat4(),
            inv_view_proj: view_proj.inverse().as_mat4(),
            depth_row: view.row(2).as_vec4(),
            forward,
            width: width as f32,
            height: height as f32,
            columns: width,
        }
    }

    /// The unit direction of the ray through pixel (x, y)'s centre, and the
    /// world point on it at view depth `depth`.
    fn ray(&self, x: usize, y: usize, depth: f32) -> (Vec3, Vec3) {
        let nx = (x as f32 + 0.5) / self.width * 2.0 - 1.0;
        let ny = 1.0 - (y as f32 + 0.5) / self.height * 2.0;
        let unproject = |z: f32| self.inv_view_proj.project_point3(Vec3::new(nx, ny, z));
        let (near, far) = (unproject(-1.0), unproject(1.0));
        let dir = (far - near).normalize();
        let t = (depth - self.view_depth(near)) / dir.dot(self.forward);
        (dir, near + dir * t)
    }

    #[inline]
    fn view_depth(&self, p: Vec3) -> f32 {
        -self.depth_row.dot(p.extend(1.0))
    }

    /// The pixel whose area `p` projects into, if it is on screen and in front of the camera.
    #[inline]
    fn pixel(&self, p: Vec3) -> Option<usize> {
        let c = self.view_proj * p.extend(1.0);
        if c.w.is_nan() || c.w <= 0.0 {
            return None;
        }
        let x = ((c.x / c.w + 1.0) * 0.5 * self.width).floor();
        let y = ((1.0 - c.y / c.w) * 0.5 * self.height).floor();
        (x >= 0.0 && y >= 0.0 && x < self.width && y < self.height).then(|| y as usize * self.columns + x as usize)
    }
}

/// Everything the per-pixel resolve reads.
pub struct Resolve<'a> {
    pub camera: &'a Camera,
    pub environment: &'a Environment,
    /// Per scene material (items' tables one after another), its glass.
    pub glasses: &'a [Option<Glass>],
    pub refraction: Refraction,
    pub back: &'a Layer,
    pub front: &'a Layer,
    /// The opaque pass: unclamped colour, NDC depth and view depth per pixel.
    pub opaque_colour: &'a [f32],
    pub opaque_z: &'a [f32],
    pub opaque_depth: &'a [f32],
}

/// Refinement steps of `next_surface`'s search for where a ray meets a layer.
pub const REFINE_STEPS: usize = 3;
/// Times `next_surface` halves its first guess while it lands off the layer.
pub const GUESS_HALVINGS: usize = 4;

/// Smallest `|dot(direction, forward)|` used to turn a depth difference into a distance.
const MIN_AXIAL: f32 = 1e-3;

impl Resolve<'_> {
    /// Draw the transparent surfaces over the opaque image: `rgb` and
    /// `linear` of a `width` x `height` frame.
    /// `clamped`, where kept, is the clamped colour before quantisation (for
    /// the sRGB and 16-bit encodings, and supersampling's box filter).
    pub fn draw(&self, width: usize, height: usize, rgb: &mut [u8], linear: &mut [f32], clamped: Option<&mut [f32]>) {
        let screen = Screen::new(self.camera, width, height);
        let clamped_rows: Vec<Option<&mut [f32]>> = match clamped {
            Some(c) => c.chunks_mut(3 * width).map(Some).collect(),
            None => (0..height).map(|_| None).collect(),
        };
        rgb.par_chunks_mut(3 * width).zip(linear.par_chunks_mut(3 * width)).zip(clamped_rows).enumerate().for_each(|(y, ((rgb, linear), mut clamped))| {
            for x in 0..width {
                let i = y * width + x;
                let Some((g, n, depth)) = self.front.at(i) else { continue };
                // Depth buffers never hold NaN (the span walker's test rejects it).
                if self.front.zbuf[i] >= self.opaque_z[i] {
                    continue;
                }
                let Some(glass) = self.glasses[g as usize] else { continue };
                let c = self.pixel(&screen, &glass, x, y, n, depth);
                let c = if c.is_finite() { c } else { Vec3::ZERO };
                linear[3 * x..3 * x + 3].copy_from_slice(&c.to_array());
                for k in 0..3 {
                    rgb[3 * x + k] = quantise(c[k]);
                }
                if let Some(out) = clamped.as_deref_mut() {
                    out[3 * x..3 * x + 3].copy_from_slice(&c.clamp(Vec3::ZERO, Vec3::ONE).to_array());
                }
            }
        });
    }

    /// The colour of the entry surface at pixel (x, y): normal `n`, view depth `depth`.
    fn pixel(&self, screen: &Screen, glass: &Glass, x: usize, y: usize, n: Vec3, depth: f32) -> Vec3 {
        let (i, p) = screen.ray(x, y, depth);
        let n = if n.dot(i) < 0.0 { n } else { -n };
        let cos_i = -n.dot(i);
        let reflected = self.environment.lookup(reflect(i, n));
        let mut out = Vec3::ZERO;
        let channels: &[usize] = if glass.dispersive() { &[0, 1, 2] } else { &[0] };
        for &k in channels {
            let ior = glass.ior[k];
            let (r, t) = fresnel(glass.fresnel, cos_i, OUTSIDE_IOR, ior);
            let seen = r * reflected + t * self.transmitted(screen, glass, ior, p, i, n);
            if channels.len() == 1 {
                out = seen;
            } else {
                out[k] = seen[k];
            }
        }
        out
    }

    /// The light that reaches the entry point `p` along the refracted ray of
    /// view direction `i` (entry normal `n`), in a medium of index `ior`.
    fn transmitted(&self, screen: &Screen, glass: &Glass, ior: f32, p: Vec3, i: Vec3, n: Vec3) -> Vec3 {
        let dir = match self.refraction {
            Refraction::None => i,
            Refraction::Single | Refraction::Double => match refract(i, n, OUTSIDE_IOR / ior) {
                Some(t) => t.normalize(),
                None => return Vec3::ZERO,
            },
        };
        if self.refraction != Refraction::Double {
            let d = self.next_surface(screen, p, dir).map_or(0.0, |(q, _)| (q - p).length());
            return absorption(glass.absorption, d) * self.background(screen, p, dir);
        }
        let (mut p, mut dir, mut travelled) = (p, dir, 0.0);
        for _ in 0..=MAX_INTERNAL_BOUNCES {
            let Some((q, normal)) = self.next_surface(screen, p, dir) else {
                // No surface to leave by (an open mesh): the ray goes straight on.
                return absorption(glass.absorption, travelled) * self.background(screen, p, dir);
            };
            travelled += (q - p).length();
            p = q;
            let inside = if normal.dot(dir) > 0.0 { -normal } else { normal };
            match refract(dir, inside, ior / OUTSIDE_IOR) {
                Some(out) => {
                    let (_, t) = fresnel(glass.fresnel, -inside.dot(dir), ior, OUTSIDE_IOR);
                    return t * absorption(glass.absorption, travelled) * self.background(screen, p, out.normalize());
                }
                None => dir = reflect(dir, inside),
            }
        }
        Vec3::ZERO
    }

    /// Where a ray inside the medium from `p` along `dir` meets its surface,
    /// estimated in screen space, and the surface's normal there: the back
    /// layer if the ray runs away from the camera, the front layer if towards
    /// it, seen as a height field of view depth over the screen. The crossing
    /// solves `g(s) = depth(p + s dir) - layer depth at its pixel = 0`: first
    /// guess the distance to the layer's depth at `p`'s pixel (halved while it
    /// lands off the layer), then up to `REFINE_STEPS` steps, each the better
    /// of a secant step (from `s = 0` at first: exact, up to the pixel
    /// sampling, for a planar surface) and a fixed-point step, while `|g|` shrinks.
    fn next_surface(&self, screen: &Screen, p: Vec3, dir: Vec3) -> Option<(Vec3, Vec3)> {
        let pix = screen.pixel(p)?;
        let axial = dir.dot(screen.forward);
        let layer = if axial >= 0.0 { self.back } else { self.front };
        let (_, normal, depth) = layer.at(pix)?;
        let axial = if axial >= 0.0 { axial.max(MIN_AXIAL) } else { axial.min(-MIN_AXIAL) };
        let start = screen.view_depth(p);
        let g = |s: f32| screen.pixel(p + s * dir).and_then(|j| layer.at(j)).map(|(_, n, z)| (start + s * axial - z, n));
        let (mut sa, mut ga) = (0.0, start - depth);
        let guess = (depth - start) / axial;
        let mut sb = if guess.is_finite() { guess.max(0.0) } else { 0.0 };
        let mut found = g(sb);
        for _ in 0..GUESS_HALVINGS {
            if found.is_some() {
                break;
            }
            sb *= 0.5;
            found = g(sb);
        }
        let Some((mut gb, mut nb)) = found else { return Some((p, normal)) };
        for _ in 0..REFINE_STEPS {
            if gb == 0.0 {
                break;
            }
            // The secant step, and the fixed-point step (to the layer's depth
            // where the estimate lands); the one nearer the crossing is kept.
            let secant = if gb != ga { sb - gb * (sb - sa) / (gb - ga) } else { f32::NAN };
            let fixed = sb - gb / axial;
            let try_step = |s: f32| (s.is_finite() && s >= 0.0).then(|| g(s).map(|(gs, ns)| (s, gs, ns))).flatten();
            let best = match (try_step(secant), try_step(fixed)) {
                (Some(a), Some(b)) => Some(if a.1.abs() <= b.1.abs() { a } else { b }),
                (a, b) => a.or(b),
            };
            let Some((sc, gc, nc)) = best else { break };
            if gc.abs() >= gb.abs() {
                break;
            }
            (sa, ga, sb, gb, nb) = (sb, gb, sc, gc, nc);
        }
        Some((p + sb * dir, nb))
    }

    /// What a ray leaving the medium at `p` along `dir` sees: the opaque
    /// image where it meets the plane of the opaque depth behind `p`
    /// (docs/refraction.md), the environment where there is none.
    fn background(&self, screen: &Screen, p: Vec3, dir: Vec3) -> Vec3 {
        let colour = |j: usize| Vec3::from_slice(&self.opaque_colour[3 * j..3 * j + 3]);
        let Some(pix) = screen.pixel(p) else { return self.environment.lookup(dir) };
        let behind = self.opaque_depth[pix];
        if !behind.is_finite() {
            return self.environment.lookup(dir);
        }
        let gap = behind - screen.view_depth(p);
        if gap <= 0.0 {
            return colour(pix);
        }
        let axial = dir.dot(screen.forward);
        if axial < MIN_AXIAL {
            return self.environment.lookup(dir);
        }
        match screen.pixel(p + dir * (gap / axial)) {
            Some(j) if self.opaque_depth[j].is_finite() => colour(j),
            _ => self.environment.lookup(dir),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Projection;
    use crate::light::Material;
    use crate::refraction::Fresnel;
    use crate::render::{render, RenderSettings, Scene, SceneItem};
    use glam::DVec3;
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;

    fn scene_with(material: Material, environment: Environment) -> Scene {
        let cube = crate::shapes::cube(1.0).unwrap();
        Scene { items: vec![SceneItem { mesh: Arc::new(cube), material: Some(material), transform: crate::transform::Transform::IDENTITY }], environment: Some(environment), ..Default::default() }
    }

    fn frame(scene: &Scene, refraction: Refraction) -> crate::frame::Frame {
        let camera = Camera::new(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, DVec3::Y, Projection::Orthographic { height: 0.5 }, 0.0, 20.0).unwrap();
        let settings = RenderSettings { width: 8, height: 8, linear: true, refraction, ..Default::default() };
        render(scene, &camera, &settings, &AtomicBool::new(false)).unwrap()
    }

    #[test]
    fn a_face_on_slab_shows_the_fresnel_split_of_the_environment() {
        // SPEC.md 'Refraction': normal incidence, R0 = (0.52 / 2.52)^2; two interfaces
        // transmit T0^2 (the exit's reflection is not followed), one transmits T0.
        let glass = Glass::new(Vec3::splat(1.52), Vec3::ZERO, Fresnel::Exact).unwrap();
        let scene = scene_with(Material::transparent("glass", glass), Environment::Solid(Vec3::ONE));
        let r0 = (0.52f32 / 2.52).powi(2);
        for (mode, expected) in [(Refraction::Double, r0 + (1.0 - r0).powi(2)), (Refraction::Single, 1.0), (Refraction::None, 1.0)] {
            let f = frame(&scene, mode);
            assert!(f.linear.unwrap().iter().all(|c| (c - expected).abs() < 1e-5), "{mode:?}");
        }
        // Absorption over the cube's side of 1: exp(-beta).
        let tinted = Glass::new(Vec3::splat(1.52), Vec3::new(0.0, 1.0, 2.0), Fresnel::Exact).unwrap();
        let f = frame(&scene_with(Material::transparent("tinted", tinted), Environment::Solid(Vec3::ONE)), Refraction::Double);
        let px = &f.linear.unwrap()[..3];
        for (k, beta) in [0.0f32, 1.0, 2.0].iter().enumerate() {
            assert!((px[k] - (r0 + (1.0 - r0).powi(2) * (-beta).exp())).abs() < 1e-5, "channel {k}: {px:?}");
        }
    }

    #[test]
    fn opaque_scenes_are_untouched_and_glass_never_makes_nan() {
        let opaque = scene_with(Material::default(), Environment::Sky);
        let a = frame(&opaque, Refraction::Double);
        let b = frame(&Scene { environment: None, ..opaque.clone() }, Refraction::None);
        assert_eq!(a.rgb, b.rgb);
        assert_eq!(a.linear, b.linear);
        for ior in [1e-3f32, 1.0, 1e4] {
            let glass = Glass::new(Vec3::splat(ior), Vec3::splat(1e30), Fresnel::Schlick).unwrap();
            let mut s = scene_with(Material::transparent("g", glass), Environment::Checker);
            s.items.push(SceneItem { mesh: Arc::new(crate::shapes::uv_sphere(0.3, 12, 6).unwrap()), material: None, transform: crate::transform::Transform::IDENTITY });
            let f = frame(&s, Refraction::Double);
            assert!(f.linear.unwrap().iter().all(|c| c.is_finite()), "ior {ior}");
        }
    }
}
