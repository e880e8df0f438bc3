//! The vertex stage: each vertex transformed once to clip and window space,
//! and for Gouraud, lit once (front and, for two-sided lighting, back).

use crate::clip::ClipPlanes;
use crate::raster::setup::{to_window, WindowVertex};
use crate::shade::{LitPoint, ShadeContext};
use glam::{DMat4, DVec4, Vec3};
use rayon::prelude::*;

pub struct Vertices {
    pub clip: Vec<DVec4>,
    /// Window position where the vertex is inside every clip plane (the fast
    /// path: triangles of three such vertices need no clipping).
    pub window: Vec<Option<WindowVertex>>,
    /// Distance along the camera's view axis, `-z_view`.
    pub view_depth: Vec<f64>,
    /// Gouraud only: (front, back) colour per vertex, and the material it was lit with.
    pub colours: Vec<(Vec3, Vec3)>,
    pub colour_material: Vec<u32>,
}

/// Below this many vertices the stage (and posing, transform.rs) runs on the calling thread.
pub const PARALLEL_MIN: usize = 4096;

/// Transform world `positions` to clip and window space.
pub fn transform(positions: &[Vec3], view: &DMat4, proj: &DMat4, planes: &ClipPlanes, width: u32, height: u32) -> Vertices {
    let map = |p: &Vec3| {
        let v = *view * p.as_dvec3().extend(1.0);
        let c = *proj * v;
        let w = planes.inside(c).then(|| to_window(c, width as f64, height as f64));
        (c, w, -v.z)
    };
    let out: Vec<_> = if positions.len() >= PARALLEL_MIN { positions.par_iter().map(map).collect() } else { positions.iter().map(map).collect() };
    let mut vs = Vertices {
        clip: Vec::with_capacity(out.len()),
        window: Vec::with_capacity(out.len()),
        view_depth: Vec::with_capacity(out.len()),
        colours: Vec::new(),
        colour_material: Vec::new(),
    };
    for (c, w, d) in out {
        vs.clip.push(c);
        vs.window.push(w);
        vs.view_depth.push(d);
    }
    vs
}

/// Gouraud's per-vertex lighting. A vertex is lit with the material of the
/// first triangle that uses it; triangles of another material (and corners
/// whose normal falls back to the face normal) are lit per corner at setup.
/// `positions` and `normals` are the posed mesh's (world space); `tints`
/// its vertex colours, where it has them.
pub fn light_vertices(vs: &mut Vertices, positions: &[Vec3], normals: &[Vec3], tints: Option<&[Vec3]>, indices: &[[u32; 3]], ctx: &ShadeContext, material_of: impl Fn(usize) -> u32) {
    let mut material = vec![u32::MAX; positions.len()];
    for (f, t) in indices.iter().enumerate() {
        for &v in t {
            if material[v as usize] == u32::MAX {
                material[v as usize] = material_of(f);
            }
        }
    }
    // Lit in parallel runs, each `LANES` vertices of one material at a time (`light_all`).
    let n = positions.len();
    let run = if n >= PARALLEL_MIN { 1024 } else { n.max(1) };
    let mut colours = vec![(Vec3::ZERO, Vec3::ZERO); n];
    colours.par_chunks_mut(run).enumerate().for_each(|(r, out)| {
        let point = |k: usize, flip: f32| {
            let i = r * run + k;
            let (m, n) = (material[i], normals[i]);
            (m != u32::MAX && n != Vec3::ZERO).then(|| LitPoint { material: m, position: positions[i], normal: n * flip, tint: tints.map_or(Vec3::ONE, |c| c[i]) })
        };
        ctx.light_all(out.len(), tints.is_some(), |k| point(k, 1.0), |k, c| out[k] = (c, c));
        if ctx.two_sided {
            ctx.light_all(out.len(), tints.is_some(), |k| point(k, -1.0), |k, c| out[k].1 = c);
        }
    });
    vs.colours = colours;
    vs.colour_material = material;
}
