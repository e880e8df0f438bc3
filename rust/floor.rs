//! The speed floor of per-pixel shading (issue 6's benchmark): SPEC.md's
//! lighting over inputs that are already interpolated, a full screen of
//! them, with nothing else of the pipeline. It runs the renderer's own code
//! (`lighting::shade` over `Lanes`, `quantise`), compiled for the same
//! instruction set (isa.rs's `Isa`), so the benchmark's ratio of a
//! render to this floor is what triangle setup, span walking, the depth
//! test and interpolation cost on top.

use crate::lanes::{LANES, V3};
use crate::light::Material;
use crate::lighting::{shade, Lights, SpecularModel, Viewer};
use crate::raster::scan::rgb_levels;
use crate::isa::{on_isa, Isa};
use crate::render::thread_pool;
use crate::error::Result;
use rayon::prelude::*;
use std::time::Instant;

/// Per-pixel inputs, structure of arrays, `LANES` pixels a chunk: world
/// position and unit normal.
pub struct ShadeInputs {
    pub p: Vec<[[f32; LANES]; 3]>,
    pub n: Vec<[[f32; LANES]; 3]>,
}

impl ShadeInputs {
    /// A `width` x `height` screen of points on the unit sphere seen from +z,
    /// the sphere filling the frame (the benchmark's full-screen case).
    pub fn sphere(width: usize, height: usize) -> ShadeInputs {
        let count = (width * height).div_ceil(LANES);
        let mut inputs = ShadeInputs { p: vec![[[0.0; LANES]; 3]; count], n: vec![[[0.0; LANES]; 3]; count] };
        for i in 0..count * LANES {
            let (x, y) = ((i % width) as f32 / width as f32 * 2.0 - 1.0, 1.0 - (i / width) as f32 / height as f32 * 2.0);
            let r2 = (x * x + y * y).min(1.0);
            let v = [x / (1.0 + r2).sqrt(), y / (1.0 + r2).sqrt(), ((1.0 - r2) / (1.0 + r2)).sqrt()];
            let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            for (c, &vc) in v.iter().enumerate() {
                inputs.p[i / LANES][c][i % LANES] = vc;
                inputs.n[i / LANES][c][i % LANES] = vc / len;
            }
        }
        inputs
    }
}

/// Shade every input chunk and write 8-bit colour: two chunks at a time,
/// as the span loop's queue lights its pixels (lanes.rs `Pair`).
#[inline(always)]
fn pass(inputs: &ShadeInputs, m: &Material, lights: &Lights, model: SpecularModel, viewer: Viewer, rgb: &mut [u8], first: usize) {
    let chunk = |k: usize| (V3::from_arrays(inputs.p[first + k]), V3::from_arrays(inputs.n[first + k]));
    let count = rgb.len() / (3 * LANES);
    let mut pairs = rgb.chunks_exact_mut(6 * LANES);
    for (k, out) in pairs.by_ref().enumerate() {
        let ((p0, n0), (p1, n1)) = (chunk(2 * k), chunk(2 * k + 1));
        let (p, n) = (V3::pair(p0, p1), V3::pair(n0, n1));
        let [c0, c1] = shade(m, lights, model, p, n, viewer.at_points(p), None).clamp01().halves();
        out[..3 * LANES].copy_from_slice(&rgb_levels(c0));
        out[3 * LANES..].copy_from_slice(&rgb_levels(c1));
    }
    let last = pairs.into_remainder();
    if !last.is_empty() {
        let (p, n) = chunk(count - 1);
        last.copy_from_slice(&rgb_levels(shade(m, lights, model, p, n, viewer.at_points(p), None).clamp01()));
    }
}

/// `pass` compiled for AVX-512, as Phong's span walk is (`Isa::Avx512`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512vl,avx512bw,avx512dq")]
fn pass_avx512(inputs: &ShadeInputs, m: &Material, lights: &Lights, model: SpecularModel, viewer: Viewer, rgb: &mut [u8], first: usize) {
    pass(inputs, m, lights, model, viewer, rgb, first)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn pass_avx2(inputs: &ShadeInputs, m: &Material, lights: &Lights, model: SpecularModel, viewer: Viewer, rgb: &mut [u8], first: usize) {
    pass(inputs, m, lights, model, viewer, rgb, first)
}

/// Seconds each of `repeats` full passes took on `threads` threads (rows of
/// chunks shared out like the renderer's bands).
pub fn time_shading(inputs: &ShadeInputs, m: &Material, lights: &Lights, model: SpecularModel, viewer: Viewer, threads: Option<usize>, repeats: usize) -> Result<Vec<f64>> {
    let isa = Isa::detect();
    let mut rgb = vec![0u8; inputs.p.len() * 3 * LANES];
    const CHUNKS_PER_JOB: usize = 256;
    thread_pool(threads)?.install(|| {
        Ok((0..repeats)
            .map(|_| {
                let start = Instant::now();
                rgb.par_chunks_mut(3 * LANES * CHUNKS_PER_JOB).enumerate().for_each(|(j, out)| {
                    on_isa!(isa, pass_avx512(inputs, m, lights, model, viewer, out, j * CHUNKS_PER_JOB), pass_avx2(inputs, m, lights, model, viewer, out, j * CHUNKS_PER_JOB), pass(inputs, m, lights, model, viewer, out, j * CHUNKS_PER_JOB))
                });
                start.elapsed().as_secs_f64()
            })
            .collect())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::{Light, LightColours};
    use glam::Vec3;

    #[test]
    fn the_floor_pass_computes_the_lighting_it_times() {
        // Nine chunks, four pairs and one alone: the pass must write what
        // shade_point gives at the same inputs (within the lanes' powf, a
        // fraction of a level).
        let inputs = ShadeInputs::sphere(24, 3);
        let m = Material::default();
        let white = LightColours { ambient: Vec3::ZERO, diffuse: Vec3::ONE, specular: Vec3::ONE };
        let lights = Lights { global_ambient: Vec3::splat(0.2), lights: vec![Light::point(Vec3::new(2.0, 2.0, 3.0), crate::light::Attenuation::NONE, None, white).unwrap()] };
        let viewer = Viewer::Local(Vec3::new(0.0, 0.0, 4.0));
        let mut rgb = vec![0u8; 24 * 3 * 3];
        pass(&inputs, &m, &lights, SpecularModel::Blinn, viewer, &mut rgb, 0);
        for i in 0..24 * 3 {
            let p = Vec3::from_array([0, 1, 2].map(|c| inputs.p[i / LANES][c][i % LANES]));
            let n = Vec3::from_array([0, 1, 2].map(|c| inputs.n[i / LANES][c][i % LANES]));
            let c = crate::lighting::shade_point(&m, &lights, SpecularModel::Blinn, p, n, viewer.at(p)).to_array().map(crate::raster::scan::quantise);
            for k in 0..3 {
                assert!((rgb[3 * i + k] as i32 - c[k] as i32).abs() <= 1, "pixel {i}: {:?} vs {c:?}", &rgb[3 * i..3 * i + 3]);
            }
        }
        assert!(time_shading(&inputs, &m, &lights, SpecularModel::Blinn, viewer, Some(1), 2).unwrap().len() == 2);
    }
}
