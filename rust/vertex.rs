//! The vertex stage: each vertex transformed once to window space, and for
//! Gouraud, lit once (front and, for two-sided lighting, back).

use crate::clip::ClipPlanes;
use crate::isa::{on_isa, Isa};
use crate::raster::setup::{to_window, WindowVertex};
use crate::shade::{LitPoint, ShadeContext};
use glam::{DMat4, DVec4, Vec3};
use rayon::prelude::*;
use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

#[derive(Default)]
pub struct Vertices {
    /// The world-to-view and projection matrices the vertices were
    /// transformed with. A vertex's clip position is computed again where a
    /// triangle crosses a clip plane (`clip`), not stored for every vertex:
    /// 32 bytes a vertex written and, but for those few, never read
    /// (docs/profile.md, twenty-seventh round).
    view: DMat4,
    proj: DMat4,
    /// Window position where the vertex is inside every clip plane (the fast
    /// path: triangles of three such vertices need no clipping).
    pub window: Vec<WindowSlot>,
    /// Distance along the camera's view axis, `-z_view`.
    pub view_depth: Vec<f64>,
    /// Gouraud only: (front, back) colour per vertex, and the material it was
    /// lit with (`u32::MAX` where it was not lit: `light_vertices`).
    pub colours: Vec<(Vec3, Vec3)>,
    pub colour_material: Vec<u32>,
}

/// A vertex's window position, where it is inside every clip plane: 32
/// bytes on a 32-byte boundary, so that each lies in one cache line. An
/// `Option<WindowVertex>` took 40, half of them across two lines, and
/// binning, which reads three a triangle, had 28% of its samples on their
/// prefetches and the first test of one (docs/profile.md, twenty-seventh round).
#[derive(Clone, Copy, Debug)]
#[repr(align(32))]
pub struct WindowSlot(WindowVertex);

impl WindowSlot {
    /// No position (outside a clip plane): an `x` that no vertex inside the
    /// guard band snaps to.
    const OUTSIDE: WindowSlot = WindowSlot(WindowVertex { x: i64::MIN, y: 0, z: 0.0, inv_w: 0.0 });

    #[inline(always)]
    fn at(v: WindowVertex) -> WindowSlot {
        debug_assert!(v.x != i64::MIN, "a snapped x inside the guard band");
        WindowSlot(v)
    }

    /// Whether the vertex is inside every clip plane, and so has a position.
    #[inline(always)]
    fn inside(&self) -> bool {
        self.0.x != i64::MIN
    }
}

/// Below this many vertices the stage (and posing, transform.rs) runs on the calling thread.
pub const PARALLEL_MIN: usize = 4096;

/// Vertex arrays kept from one render for the next: a mesh of 300k
/// vertices would otherwise fault in 12 MB of fresh pages every frame.
/// At most `SPARE_SETS` sets, of at most `SPARE_VERTICES` vertices each
/// (68 bytes a vertex with Gouraud's colours: at most 72 MB held between renders).
static SPARE: Mutex<Vec<Vertices>> = Mutex::new(Vec::new());
const SPARE_SETS: usize = 2;
const SPARE_VERTICES: usize = 1 << 19;

/// Hand `vs`'s arrays back for a later `transform` to fill.
pub fn recycle(vs: Vertices) {
    let mut spare = SPARE.lock().unwrap_or_else(|e| e.into_inner());
    if spare.len() < SPARE_SETS && vs.window.capacity() <= SPARE_VERTICES {
        spare.push(vs);
    }
}

/// Transform world `positions` to window space, with the instruction set
/// `isa` (the same bits in every one: nothing is fused).
pub fn transform(positions: &[Vec3], view: &DMat4, proj: &DMat4, planes: &ClipPlanes, width: u32, height: u32, isa: Isa) -> Vertices {
    // Straight into the two arrays, spare ones where there are.
    let mut vs = SPARE.lock().unwrap_or_else(|e| e.into_inner()).pop().unwrap_or_default();
    let n = positions.len();
    (vs.view, vs.proj) = (*view, *proj);
    vs.window.clear();
    vs.view_depth.clear();
    vs.colours.clear();
    vs.colour_material.clear();
    vs.window.reserve(n);
    vs.view_depth.reserve(n);
    let space = Space { view, proj, planes, width: width as f64, height: height as f64 };
    let (window, depth) = (&mut vs.window.spare_capacity_mut()[..n], &mut vs.view_depth.spare_capacity_mut()[..n]);
    let run = |p: &[Vec3], out: Out| on_isa!(isa, transform_run_avx2(&space, p, out), transform_run(&space, p, out));
    if n >= PARALLEL_MIN {
        let outs = window.par_chunks_mut(RUN).zip(depth.par_chunks_mut(RUN));
        positions.par_chunks(RUN).zip(outs).for_each(|(p, out)| run(p, out));
    } else {
        run(positions, (window, depth));
    }
    // SAFETY: `transform_run` wrote the first `n` items of each array's spare capacity.
    unsafe {
        vs.window.set_len(n);
        vs.view_depth.set_len(n);
    }
    vs
}

/// Vertices a job of the vertex stage transforms or lights.
const RUN: usize = 1024;

/// What `transform` maps a position with.
struct Space<'a> {
    view: &'a DMat4,
    proj: &'a DMat4,
    planes: &'a ClipPlanes,
    width: f64,
    height: f64,
}

/// A run of `transform`'s outputs, to be written: window position (inside
/// every clip plane) and view depth.
type Out<'o> = (&'o mut [MaybeUninit<WindowSlot>], &'o mut [MaybeUninit<f64>]);

/// World position `p` in view and clip space.
#[inline(always)]
fn view_and_clip(view: &DMat4, proj: &DMat4, p: Vec3) -> (DVec4, DVec4) {
    let v = *view * p.as_dvec3().extend(1.0);
    (v, *proj * v)
}

impl Vertices {
    /// The window positions of the vertices `idx`, where all three are
    /// inside every clip plane. Tested before any is read: an `Option` made
    /// of each cost setup 19 instructions a triangle in copies.
    #[inline(always)]
    pub fn window_corners(&self, idx: &[usize; 3]) -> Option<[WindowVertex; 3]> {
        let [a, b, c] = idx.map(|i| &self.window[i]);
        if a.inside() && b.inside() && c.inside() {
            Some([a.0, b.0, c.0])
        } else {
            None
        }
    }

    /// The clip position of world position `p` (one of the vertices'), as
    /// the vertex stage computed it: the same bits.
    #[inline(always)]
    pub fn clip(&self, p: Vec3) -> DVec4 {
        view_and_clip(&self.view, &self.proj, p).1
    }
}

/// Transform `positions` into `out`, every item of it.
#[inline(always)]
fn transform_run(space: &Space, positions: &[Vec3], (window, depth): Out) {
    for (k, p) in positions.iter().enumerate() {
        let (v, c) = view_and_clip(space.view, space.proj, *p);
        window[k].write(if space.planes.inside(c) { WindowSlot::at(to_window(c, space.width, space.height)) } else { WindowSlot::OUTSIDE });
        depth[k].write(-v.z);
    }
}

/// `transform_run` compiled for AVX2: 30% fewer instructions than the
/// baseline's for the Armadillo (docs/profile.md, eighteenth round).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn transform_run_avx2(space: &Space, positions: &[Vec3], out: Out) {
    transform_run(space, positions, out)
}

/// Gouraud's per-vertex lighting. A vertex is lit with the material of the
/// first triangle that uses it; triangles of another material (and corners
/// whose normal falls back to the face normal) are lit per corner at setup.
/// `positions` and `normals` are the posed mesh's (world space); `tints`
/// its vertex colours, where it has them; `material_ids` each triangle's
/// material, None where every triangle has material 0. `back`: light each
/// vertex's back as well (two-sided lighting where back faces are drawn);
/// otherwise the back colour is the front's, and no pixel reads it.
/// `used`: where given, only the vertices marked in it are lit (the others'
/// colours are left zero, for no triangle drawn reads them).
#[allow(clippy::too_many_arguments)]
pub fn light_vertices(vs: &mut Vertices, positions: &[Vec3], normals: &[Vec3], tints: Option<&[Vec3]>, indices: &[[u32; 3]], ctx: &ShadeContext, material_ids: Option<&[u32]>, back: bool, used: Option<&[AtomicBool]>, isa: Isa) {
    // Into the spare arrays `transform` left (cleared) in `vs`.
    let mut material = std::mem::take(&mut vs.colour_material);
    let uniform = match material_ids {
        None => Some(0),
        Some(ids) => ids.first().copied().filter(|&m0| ids.par_iter().all(|&m| m == m0)),
    };
    if let Some(m) = uniform {
        // One material: every vertex has it, and the walk over the corners
        // below (serial, about 1.5 ms for 300k triangles) is skipped. A
        // vertex no triangle uses is lit for nothing and never read.
        material.resize(positions.len(), m);
    } else if let Some(ids) = material_ids {
        material.resize(positions.len(), u32::MAX);
        for (t, &m) in indices.iter().zip(ids) {
            for &v in t {
                if material[v as usize] == u32::MAX {
                    material[v as usize] = m;
                }
            }
        }
    }
    // Lit in parallel runs, each `LANES` vertices of one material at a time
    // (`light_all`), each run first marking its vertices that are not lit
    // here (`light_run`).
    let n = positions.len();
    let run = if n >= PARALLEL_MIN { RUN } else { n.max(1) };
    let mut colours = std::mem::take(&mut vs.colours);
    colours.resize(n, (Vec3::ZERO, Vec3::ZERO));
    let lit = Lit { positions, normals, tints, used, ctx, back };
    colours.par_chunks_mut(run).zip(material.par_chunks_mut(run)).enumerate().for_each(|(r, (out, m))| on_isa!(isa, light_run_avx2(&lit, r * run, out, m), light_run(&lit, r * run, out, m)));
    vs.colours = colours;
    vs.colour_material = material;
}

/// What `light_vertices` lights each vertex with.
struct Lit<'a> {
    positions: &'a [Vec3],
    normals: &'a [Vec3],
    tints: Option<&'a [Vec3]>,
    /// Where given, the vertices that a triangle drawn uses.
    used: Option<&'a [AtomicBool]>,
    ctx: &'a ShadeContext<'a>,
    /// Light the back too (`light_vertices`).
    back: bool,
}

/// Light vertices `first..` into `out` (front, and back where `lit.back`),
/// given their materials, `u32::MAX` where no triangle of one uses them.
#[inline(always)]
fn light_run(lit: &Lit, first: usize, out: &mut [(Vec3, Vec3)], material: &mut [u32]) {
    // Neither a vertex whose normal falls back to the face normal (lit per
    // corner at setup) nor one that no triangle drawn uses (`used`) is lit
    // here: its material becomes `u32::MAX`, which setup reads instead of
    // the normal. A loop of its own: as a test in `point`, it left `point`
    // out of line, a call a vertex; and in a serial pass over every vertex
    // before the runs, it kept one of two threads waiting for about 0.3 ms
    // of the bunny's Gouraud frame (docs/profile.md, twenty-fourth round).
    for (k, m) in material.iter_mut().enumerate() {
        let i = first + k;
        if lit.normals[i] == Vec3::ZERO || lit.used.is_some_and(|u| !u[i].load(Ordering::Relaxed)) {
            *m = u32::MAX;
        }
    }
    let material = &*material;
    let point = |k: usize, flip: f32| {
        let i = first + k;
        let m = material[k];
        (m != u32::MAX).then(|| LitPoint { material: m, position: lit.positions[i], normal: lit.normals[i] * flip, tint: lit.tints.map_or(Vec3::ONE, |c| c[i]) })
    };
    let tinted = lit.tints.is_some();
    lit.ctx.light_all(out.len(), tinted, |k| point(k, 1.0), |k, c| out[k] = (c, c));
    if lit.back {
        lit.ctx.light_all(out.len(), tinted, |k| point(k, -1.0), |k, c| out[k].1 = c);
    }
}

/// `light_run` compiled for AVX2: the lighting's lanes in 256-bit registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn light_run_avx2(lit: &Lit, first: usize, out: &mut [(Vec3, Vec3)], material: &mut [u32]) {
    light_run(lit, first, out, material)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::{Attenuation, Light, LightColours, Material};
    use crate::lighting::{Lights, SpecularModel, Viewer};
    use glam::DVec3;

    #[test]
    fn every_instruction_set_transforms_and_lights_the_same_bits() {
        // Tolerance 0: nothing is fused, so the baseline and AVX2 runs give
        // the same bits. Compared here, not through an image: a closed torus
        // shows no back face, so its back colours (two-sided lighting) never
        // reach a pixel. More than `PARALLEL_MIN` vertices, so they run in
        // parallel runs, the last shorter than `RUN`; with and without tints.
        let mesh = crate::shapes::torus(1.0, 0.4, 100, 50).unwrap();
        let n = mesh.positions.len();
        assert!(n > PARALLEL_MIN && n % RUN != 0, "{n} vertices");
        let (w, h) = (90, 70);
        let view = DMat4::look_at_rh(DVec3::new(0.5, 2.0, 3.0), DVec3::ZERO, DVec3::Y);
        let proj = DMat4::perspective_rh_gl(0.8, w as f64 / h as f64, 0.1, 100.0);
        let planes = ClipPlanes::new(w, h);
        let materials = [Material::new("m", Vec3::splat(0.2), Vec3::new(0.7, 0.5, 0.3), Vec3::splat(0.6), Vec3::ZERO, 57.0).unwrap()];
        let colours = LightColours { ambient: Vec3::ZERO, diffuse: Vec3::ONE, specular: Vec3::ONE };
        let lights = Lights { global_ambient: Vec3::splat(0.1), lights: vec![Light::point(Vec3::new(2.0, 3.0, 4.0), Attenuation::NONE, None, colours).unwrap()] };
        let ctx = ShadeContext { materials: &materials, lights: &lights, model: SpecularModel::Blinn, viewer: Viewer::Local(Vec3::new(0.5, 2.0, 3.0)), two_sided: true };
        let tints: Vec<Vec3> = (0..n).map(|i| Vec3::new(0.5 + 0.5 * (i % 7) as f32 / 7.0, 0.8, 1.0 - 0.5 * (i % 5) as f32 / 5.0)).collect();
        let bits = |vs: &Vertices| {
            let mut out: Vec<u64> = Vec::new();
            out.extend(vs.window.iter().flat_map(|WindowSlot(v)| [v.x as u64, v.y as u64, v.z.to_bits(), v.inv_w.to_bits()]));
            out.extend(vs.view_depth.iter().map(|d| d.to_bits()));
            out.extend(vs.colours.iter().flat_map(|(f, b)| [f.to_array(), b.to_array()].concat().into_iter().map(|c| c.to_bits() as u64)));
            out
        };
        for tinted in [false, true] {
            let run = |isa, back, used: Option<&[AtomicBool]>| {
                let mut vs = transform(&mesh.positions, &view, &proj, &planes, w, h, isa);
                light_vertices(&mut vs, &mesh.positions, &mesh.normals, tinted.then_some(&tints[..]), &mesh.indices, &ctx, None, back, used, isa);
                let b = bits(&vs);
                assert!(vs.window.iter().any(WindowSlot::inside), "the torus is on screen");
                (b, vs.colours)
            };
            let (both, lit) = run(Isa::Baseline, true, None);
            assert!(lit.iter().any(|(f, b)| f != b), "tinted {tinted}: lit on both sides");
            assert_eq!(both, run(Isa::detect(), true, None).0, "tinted {tinted}");
            // Without the back (back faces culled), and only the vertices
            // marked (every third): the same fronts there, each back the
            // front's, and the others not lit.
            let used: Vec<AtomicBool> = (0..n).map(|i| AtomicBool::new(i % 3 == 0)).collect();
            let (_, front) = run(Isa::detect(), false, Some(&used));
            let bits = |c: Vec3| c.to_array().map(f32::to_bits);
            for (i, ((f, b), (f2, _))) in front.iter().zip(&lit).enumerate() {
                let expect = if i % 3 == 0 { *f2 } else { Vec3::ZERO };
                assert!(bits(*f) == bits(expect) && bits(*b) == bits(expect), "tinted {tinted}: vertex {i}");
            }
        }
    }
}
