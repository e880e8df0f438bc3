//! The optional outputs finished after the scan, once per pixel: the sRGB
//! and 16-bit encodings of the colour, coverage alpha, the barycentric
//! weights in each mesh's own vertex order, and the normal map.

use crate::frame::Frame;
use crate::mesh::Mesh;
use crate::normals::face_normal;
use crate::raster::scan::quantise;
use crate::render::RenderSettings;
use crate::transform::Posed;
use glam::Vec3;
use rayon::prelude::*;

/// Pixels per parallel job of the passes below.
const PIXELS_PER_JOB: usize = 1 << 14;

/// One scene item as the finishing passes see it.
pub struct Instance<'a> {
    /// The scene id of its first triangle.
    pub first_id: u32,
    pub mesh: &'a Mesh,
    /// Drawn with its winding reversed (render.rs), so its weights are in (0, 2, 1) order.
    pub mirror: bool,
    /// Its world-space vertices, kept where the normal map needs them.
    pub posed: Option<Posed<'a>>,
}

/// The sRGB transfer function (IEC 61966-2-1), on a colour in [0, 1].
pub fn srgb_encode(c: f32) -> f32 {
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// The instance that triangle `id` belongs to, and its index in that mesh.
fn locate<'a, 'b>(instances: &'b [Instance<'a>], id: i64) -> (&'b Instance<'a>, usize) {
    let k = instances.partition_point(|i| i.first_id as i64 <= id) - 1;
    (&instances[k], (id - instances[k].first_id as i64) as usize)
}

/// The world-space unit normal at weights `b` of triangle `f`: the
/// interpolated vertex normals as Phong shades with, the face normal where they cancel.
fn surface_normal(inst: &Instance, posed: &Posed, f: usize, b: &[f32]) -> Vec3 {
    let t = inst.mesh.indices[f].map(|v| v as usize);
    // A mirror reverses the winding, and with it the cross product's direction.
    let outward = if inst.mirror { -1.0 } else { 1.0 };
    let face = face_normal(posed.positions[t[0]], posed.positions[t[1]], posed.positions[t[2]]).map_or(Vec3::ZERO, |n| n * outward);
    let corner = |k: usize| if posed.normals[t[k]] == Vec3::ZERO { face } else { posed.normals[t[k]] };
    let n = corner(0) * b[0] + corner(1) * b[1] + corner(2) * b[2];
    n.try_normalize().unwrap_or(face)
}

/// Fill in the outputs `settings` asks for beyond the scan's own. `zbuf` is
/// the depth buffer (below 1 where drawn), `bary` the scan's weights (in
/// drawing order), `colour` the clamped colour before quantisation.
pub fn finish(frame: &mut Frame, settings: &RenderSettings, zbuf: &[f32], bary: Option<Vec<f32>>, colour: Option<&[f32]>, instances: &[Instance]) {
    if let (Some(mut bary), Some(ids)) = (bary, frame.ids.as_deref()) {
        if instances.iter().any(|i| i.mirror) {
            bary.par_chunks_mut(3 * PIXELS_PER_JOB).zip(ids.par_chunks(PIXELS_PER_JOB)).for_each(|(b, ids)| {
                for (b, &id) in b.chunks_exact_mut(3).zip(ids) {
                    if id >= 0 && locate(instances, id).0.mirror {
                        b.swap(1, 2);
                    }
                }
            });
        }
        if settings.normals {
            let mut normals = vec![0f32; bary.len()];
            normals.par_chunks_mut(3 * PIXELS_PER_JOB).zip(bary.par_chunks(3 * PIXELS_PER_JOB).zip(ids.par_chunks(PIXELS_PER_JOB))).for_each(|(n, (b, ids))| {
                for ((n, b), &id) in n.chunks_exact_mut(3).zip(b.chunks_exact(3)).zip(ids) {
                    if id >= 0 {
                        let (inst, f) = locate(instances, id);
                        let posed = inst.posed.as_ref().expect("posed vertices are kept for the normal map");
                        n.copy_from_slice(&surface_normal(inst, posed, f, b).to_array());
                    }
                }
            });
            frame.normals = Some(normals);
        }
        frame.bary = settings.bary.then_some(bary);
    }
    if !settings.ids {
        frame.ids = None;
    }
    if let Some(colour) = colour {
        let encode = |c: f32| if settings.srgb { srgb_encode(c) } else { c };
        if settings.srgb {
            frame.rgb.par_iter_mut().zip(colour.par_iter()).for_each(|(out, &c)| *out = quantise(encode(c)));
        }
        if settings.rgb16 {
            frame.rgb16 = Some(colour.par_iter().map(|&c| (encode(c).clamp(0.0, 1.0) * 65535.0 + 0.5) as u16).collect());
        }
    }
    if settings.alpha {
        frame.alpha = Some(zbuf.par_iter().map(|&z| if z < 1.0 { 255 } else { 0 }).collect());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_is_the_standard_piecewise_curve() {
        assert_eq!(srgb_encode(0.0), 0.0);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
        // 18% grey encodes to about 46% (118 of 255); the linear segment below 0.0031308.
        assert!((srgb_encode(0.18) - 0.4614).abs() < 1e-3);
        assert!((srgb_encode(0.002) - 0.02584).abs() < 1e-6);
        // Continuous at the joint, to float precision.
        assert!((srgb_encode(0.003_130_8) - srgb_encode(0.003_130_81)).abs() < 1e-6);
    }
}
