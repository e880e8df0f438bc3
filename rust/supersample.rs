//! Anti-aliasing by supersampling: `samples` = n^2 sub-samples a pixel (1,
//! 4, 9 or 16), drawn as an n-times larger image with the same camera, so
//! that pixel (x, y)'s sub-samples sit at `(x + (i + 1/2)/n, y + (j + 1/2)/n)`
//! on an even grid, and reduced with a box filter: the plain mean of each
//! pixel's sub-samples, in linear colour, before quantisation. Outputs that
//! cannot be averaged (depth, ids, barycentrics, normals) take the sub-sample
//! nearest the pixel centre (for even n the four nearest tie: the one below
//! and to the right of it); alpha is the covered fraction.

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::raster::scan::quantise;
use crate::render::{RenderSettings, MAX_DIMENSION, MAX_PIXELS};
use rayon::prelude::*;

/// The sub-samples a pixel may have.
pub const SAMPLES: [u32; 4] = [1, 4, 9, 16];

/// The factor n by which each side is enlarged for `settings.samples`, once
/// checked to be allowed and to keep the enlarged image within the size limits.
pub fn factor(settings: &RenderSettings) -> Result<u32> {
    let samples = settings.samples;
    let Some(n) = SAMPLES.iter().position(|&s| s == samples).map(|k| k as u32 + 1) else {
        return Err(Error::Invalid(format!("samples must be one of 1, 4, 9 or 16, got {samples}")));
    };
    let (w, h) = (settings.width as u64 * n as u64, settings.height as u64 * n as u64);
    if w > MAX_DIMENSION as u64 || h > MAX_DIMENSION as u64 || w * h > MAX_PIXELS {
        return Err(Error::Invalid(format!(
            "{}x{} with samples={samples} draws {w}x{h} sub-samples, beyond the limit of {MAX_DIMENSION} a side and {MAX_PIXELS} in all: use fewer samples or a smaller image",
            settings.width, settings.height
        )));
    }
    Ok(n)
}

/// The `n`-times larger frame `big` (its `colour` the clamped colour before
/// quantisation, `zbuf` its depth buffer) reduced to `width` x `height`.
/// `rgb16`, sRGB and the rest of `outputs::finish` are left to the caller.
pub fn reduce(big: &Frame, zbuf: &[f32], colour: &[f32], n: usize, width: usize, height: usize, alpha: bool) -> (Frame, Vec<f32>) {
    let big_width = width * n;
    let inv = 1.0 / (n * n) as f32;
    // The box filter over 3-channel planes: the sub-samples summed row by row, in order.
    let boxed = |plane: &[f32]| -> Vec<f32> {
        let mut out = vec![0f32; 3 * width * height];
        out.par_chunks_mut(3 * width).enumerate().for_each(|(y, row)| {
            for (x, px) in row.chunks_exact_mut(3).enumerate() {
                let mut sum = [0f32; 3];
                for j in 0..n {
                    let start = 3 * ((y * n + j) * big_width + x * n);
                    for s in plane[start..start + 3 * n].chunks_exact(3) {
                        for c in 0..3 {
                            sum[c] += s[c];
                        }
                    }
                }
                for c in 0..3 {
                    px[c] = sum[c] * inv;
                }
            }
        });
        out
    };
    // The sub-sample nearest each pixel's centre.
    let centre = |x: usize, y: usize| (y * n + n / 2) * big_width + x * n + n / 2;
    fn nearest<T: Copy + Send + Sync>(plane: &[T], channels: usize, width: usize, height: usize, centre: &(impl Fn(usize, usize) -> usize + Sync)) -> Vec<T> {
        (0..width * height).into_par_iter().flat_map_iter(|i| plane[channels * centre(i % width, i / width)..][..channels].iter().copied()).collect()
    }
    let colour = boxed(colour);
    let frame = Frame {
        width: width as u32,
        height: height as u32,
        rgb: colour.par_iter().map(|&c| quantise(c)).collect(),
        linear: big.linear.as_deref().map(boxed),
        depth: big.depth.as_deref().map(|d| nearest(d, 1, width, height, &centre)),
        ids: big.ids.as_deref().map(|d| nearest(d, 1, width, height, &centre)),
        bary: big.bary.as_deref().map(|d| nearest(d, 3, width, height, &centre)),
        normals: big.normals.as_deref().map(|d| nearest(d, 3, width, height, &centre)),
        alpha: alpha.then(|| {
            (0..width * height)
                .into_par_iter()
                .map(|i| {
                    let (x, y) = (i % width, i / width);
                    let covered = (0..n).map(|j| zbuf[(y * n + j) * big_width + x * n..][..n].iter().filter(|&&z| z < 1.0).count()).sum::<usize>();
                    quantise(covered as f32 * inv)
                })
                .collect()
        }),
        rgb16: None,
        report: big.report.clone(),
        error_bounds: big.error_bounds.clone(),
    };
    (frame, colour)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_checked_against_the_size_limits() {
        let s = |samples, width, height| RenderSettings { samples, width, height, ..Default::default() };
        assert_eq!(factor(&s(1, 640, 480)).unwrap(), 1);
        assert_eq!(factor(&s(9, 640, 480)).unwrap(), 3);
        assert!(factor(&s(2, 64, 64)).unwrap_err().to_string().contains("one of 1, 4, 9 or 16"));
        let e = factor(&s(16, 8192, 4096)).unwrap_err().to_string();
        assert!(e.contains("32768x16384 sub-samples"), "{e}");
    }

    #[test]
    fn box_filter_means_and_centre_samples() {
        // A 2x1 image at n = 2: sub-sample values 0..8 on each channel.
        let (n, w, h) = (2, 2, 1);
        let big_w = w * n;
        let plane: Vec<f32> = (0..big_w * h * n).flat_map(|i| [i as f32; 3]).collect();
        let depth: Vec<f32> = (0..big_w * h * n).map(|i| i as f32).collect();
        let zbuf: Vec<f32> = vec![0.5, 1.0, 1.0, 1.0, 0.5, 0.5, 0.5, 0.5];
        let big = Frame { width: 4, height: 2, linear: Some(plane.clone()), depth: Some(depth), ..Default::default() };
        let (f, colour) = reduce(&big, &zbuf, &plane, n, w, h, true);
        // Pixel 0: sub-samples 0, 1, 4, 5; pixel 1: 2, 3, 6, 7.
        assert_eq!(colour, vec![2.5, 2.5, 2.5, 4.5, 4.5, 4.5]);
        assert_eq!(f.linear.unwrap(), colour);
        // The centre sub-sample: (1, 1) of each block, 5 and 7.
        assert_eq!(f.depth.unwrap(), vec![5.0, 7.0]);
        assert_eq!(f.alpha.unwrap(), vec![quantise(0.75), quantise(0.5)]);
    }
}
