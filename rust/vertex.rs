//! The vertex stage: each vertex transformed once to clip and window space,
//! and for Gouraud, lit once (front and, for two-sided lighting, back).

use crate::clip::ClipPlanes;
use crate::raster::setup::{to_window, WindowVertex};
use crate::shade::{LitPoint, ShadeContext};
use glam::{DMat4, DVec4, Vec3};
use rayon::prelude::*;
use std::sync::Mutex;

#[derive(Default)]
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

/// Vertex arrays kept from one render for the next: a mesh of 300k
/// vertices would otherwise fault in 12 MB of fresh pages every frame.
/// At most `SPARE_SETS` sets, of at most `SPARE_VERTICES` vertices each
/// (about 100 bytes a vertex: at most 100 MB held between renders).
static SPARE: Mutex<Vec<Vertices>> = Mutex::new(Vec::new());
const SPARE_SETS: usize = 2;
const SPARE_VERTICES: usize = 1 << 19;

/// Hand `vs`'s arrays back for a later `transform` to fill.
pub fn recycle(vs: Vertices) {
    let mut spare = SPARE.lock().unwrap_or_else(|e| e.into_inner());
    if spare.len() < SPARE_SETS && vs.clip.capacity() <= SPARE_VERTICES {
        spare.push(vs);
    }
}

/// Transform world `positions` to clip and window space.
pub fn transform(positions: &[Vec3], view: &DMat4, proj: &DMat4, planes: &ClipPlanes, width: u32, height: u32) -> Vertices {
    let map = |p: &Vec3| {
        let v = *view * p.as_dvec3().extend(1.0);
        let c = *proj * v;
        let w = planes.inside(c).then(|| to_window(c, width as f64, height as f64));
        (c, (w, -v.z))
    };
    // Straight into the three arrays (no array of tuples in between), spare ones where there are.
    let mut vs = SPARE.lock().unwrap_or_else(|e| e.into_inner()).pop().unwrap_or_default();
    vs.clip.clear();
    vs.window.clear();
    vs.view_depth.clear();
    vs.colours.clear();
    vs.colour_material.clear();
    let mut arrays = (std::mem::take(&mut vs.clip), (std::mem::take(&mut vs.window), std::mem::take(&mut vs.view_depth)));
    if positions.len() >= PARALLEL_MIN {
        arrays.par_extend(positions.par_iter().map(map));
    } else {
        arrays.extend(positions.iter().map(map));
    }
    (vs.clip, (vs.window, vs.view_depth)) = arrays;
    vs
}

/// Gouraud's per-vertex lighting. A vertex is lit with the material of the
/// first triangle that uses it; triangles of another material (and corners
/// whose normal falls back to the face normal) are lit per corner at setup.
/// `positions` and `normals` are the posed mesh's (world space); `tints`
/// its vertex colours, where it has them; `material_ids` each triangle's
/// material, None where every triangle has material 0.
pub fn light_vertices(vs: &mut Vertices, positions: &[Vec3], normals: &[Vec3], tints: Option<&[Vec3]>, indices: &[[u32; 3]], ctx: &ShadeContext, material_ids: Option<&[u32]>) {
    // Into the spare arrays `transform` left (cleared) in `vs`.
    let mut material = std::mem::take(&mut vs.colour_material);
    let uniform = match material_ids {
        None => Some(0),
        Some(ids) => ids.first().copied().filter(|&m0| ids.iter().all(|&m| m == m0)),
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
    // Lit in parallel runs, each `LANES` vertices of one material at a time (`light_all`).
    let n = positions.len();
    let run = if n >= PARALLEL_MIN { 1024 } else { n.max(1) };
    let mut colours = std::mem::take(&mut vs.colours);
    colours.resize(n, (Vec3::ZERO, Vec3::ZERO));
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
