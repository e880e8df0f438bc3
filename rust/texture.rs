//! Diffuse textures (MTL `map_Kd`, or given with a material): an RGB image,
//! its texels used linear as stored (8-bit values over 255, 16-bit over
//! 65535; no sRGB decoding), sampled bilinearly at OBJ texture coordinates
//! (`u` to the right, `v = 0` at the image's bottom row), wrapping (repeat,
//! the default) or clamped to the edge texels. The sample multiplies the
//! material's `kd` and `ka` (README 'Textures').

use crate::error::{Error, Result};
use crate::lanes::{Lanes, Real, LANES, V3};
use std::path::{Path, PathBuf};

/// What happens outside [0, 1]: the image repeats, or its edge texels extend.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Wrap {
    Repeat,
    Clamp,
}

impl Wrap {
    pub fn parse(name: &str) -> std::result::Result<Wrap, String> {
        match name {
            "repeat" => Ok(Wrap::Repeat),
            "clamp" => Ok(Wrap::Clamp),
            _ => Err(format!("texture wrap must be 'repeat' or 'clamp', got '{name}'")),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Wrap::Repeat => "repeat",
            Wrap::Clamp => "clamp",
        }
    }

    /// Texel index `i` of a row or column of `n` texels.
    #[inline(always)]
    fn index(self, i: i64, n: usize) -> usize {
        match self {
            Wrap::Repeat => i.rem_euclid(n as i64) as usize,
            Wrap::Clamp => i.clamp(0, n as i64 - 1) as usize,
        }
    }
}

#[derive(Clone, PartialEq)]
pub struct Texture {
    pub path: PathBuf,
    pub width: usize,
    pub height: usize,
    /// Row 0 at the top, RGB.
    texels: Vec<[f32; 3]>,
    pub wrap: Wrap,
}

impl std::fmt::Debug for Texture {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Texture({}, {}x{}, {})", self.path.display(), self.width, self.height, self.wrap.name())
    }
}

impl Texture {
    /// Read a PNG or JPEG (errors name the file).
    pub fn load(path: &Path, wrap: Wrap) -> Result<Texture> {
        let bytes = crate::load::read_file(path)?;
        let image = image::load_from_memory(&bytes).map_err(|e| Error::Io { path: path.to_path_buf(), message: format!("cannot read the texture: {e}") })?;
        let rgb = image.to_rgb32f();
        let (width, height) = (rgb.width() as usize, rgb.height() as usize);
        let texels = rgb.as_raw().chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        Texture::new(path.to_path_buf(), width, height, texels, wrap)
    }

    /// A texture from texels (row 0 at the top), finite and non-negative.
    pub fn new(path: PathBuf, width: usize, height: usize, texels: Vec<[f32; 3]>, wrap: Wrap) -> Result<Texture> {
        let bad = |message: String| Error::Io { path: path.clone(), message };
        if width == 0 || height == 0 || texels.len() != width * height {
            return Err(bad(format!("a texture of {} texels is not {width}x{height}, or is empty", texels.len())));
        }
        if let Some(i) = texels.iter().position(|t| t.iter().any(|c| !c.is_finite() || *c < 0.0)) {
            return Err(bad(format!("texel {i} is not finite and non-negative: {:?}", texels[i])));
        }
        Ok(Texture { path, width, height, texels, wrap })
    }

    /// The bilinear sample at window-of-texels position `(x, y)` (texel
    /// centres at integers), each of the four texels wrapped or clamped.
    #[inline(always)]
    fn bilinear(&self, x: f32, y: f32) -> [f32; 3] {
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        // Saturating: a huge coordinate stays in i64 (and its fraction is 0).
        let (i, j) = (x0 as i64, y0 as i64);
        let (i0, i1) = (self.wrap.index(i, self.width), self.wrap.index(i.saturating_add(1), self.width));
        let (j0, j1) = (self.wrap.index(j, self.height), self.wrap.index(j.saturating_add(1), self.height));
        let t = |i: usize, j: usize| self.texels[j * self.width + i];
        let (a, b, c, d) = (t(i0, j0), t(i1, j0), t(i0, j1), t(i1, j1));
        [0, 1, 2].map(|k| {
            let (upper, lower) = (a[k] + (b[k] - a[k]) * fx, c[k] + (d[k] - c[k]) * fx);
            upper + (lower - upper) * fy
        })
    }

    /// The texture at texture coordinates `(u, v)` of a span step's pixels
    /// (a gather per lane); a non-finite coordinate reads as 0.
    #[inline(always)]
    pub fn sample(&self, u: Lanes, v: Lanes) -> V3<Lanes> {
        let zero = Lanes::splat(0.0);
        let (u, v) = (Lanes::select(u.is_finite(), u, zero), Lanes::select(v.is_finite(), v, zero));
        // Texel centres at (i + 1/2) / width; v = 0 is the bottom row.
        let x = u * Lanes::splat(self.width as f32) - Lanes::splat(0.5);
        let y = (Lanes::splat(1.0) - v) * Lanes::splat(self.height as f32) - Lanes::splat(0.5);
        let (x, y) = (x.to_array(), y.to_array());
        let mut out = [[0f32; 3]; LANES];
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.bilinear(x[k], y[k]);
        }
        V3 { x: Lanes::from_fn(|k| out[k][0]), y: Lanes::from_fn(|k| out[k][1]), z: Lanes::from_fn(|k| out[k][2]) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_by_two(wrap: Wrap) -> Texture {
        // Top row: black, red; bottom row: green, blue.
        Texture::new(PathBuf::from("t"), 2, 2, vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], wrap).unwrap()
    }

    fn at(t: &Texture, u: f32, v: f32) -> [f32; 3] {
        let s = t.sample(Lanes::splat(u), Lanes::splat(v));
        s.lane(0).to_array()
    }

    #[test]
    fn texel_centres_bottom_row_at_v_0_and_bilinear_between() {
        let t = two_by_two(Wrap::Clamp);
        assert_eq!(at(&t, 0.25, 0.25), [0.0, 1.0, 0.0], "bottom left is green");
        assert_eq!(at(&t, 0.75, 0.75), [1.0, 0.0, 0.0], "top right is red");
        assert_eq!(at(&t, 0.5, 0.5), [0.25, 0.25, 0.25], "the mean of the four");
        assert_eq!(at(&t, 0.0, 0.25), [0.0, 1.0, 0.0], "clamped at the edge");
        let r = two_by_two(Wrap::Repeat);
        assert_eq!(at(&r, 0.0, 0.25), [0.0, 0.5, 0.5], "wraps to the right edge");
        assert_eq!(at(&r, 1.25, -0.75), at(&r, 0.25, 0.25));
        for (u, v) in [(f32::NAN, 0.5), (f32::INFINITY, 1e30), (-1e30, f32::NEG_INFINITY)] {
            assert!(at(&r, u, v).iter().all(|c| c.is_finite()) && at(&t, u, v).iter().all(|c| c.is_finite()));
        }
    }

    #[test]
    fn bad_files_are_named() {
        let e = Texture::load(Path::new("/nonexistent/t.png"), Wrap::Repeat).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/t.png"), "{e}");
        let dir = std::env::temp_dir().join(format!("raster-texture-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("bad.png");
        std::fs::write(&p, b"not a png").unwrap();
        assert!(Texture::load(&p, Wrap::Repeat).unwrap_err().to_string().contains("cannot read the texture"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
