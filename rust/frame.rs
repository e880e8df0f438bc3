//! The rendered frame, and its output as PNG (and animated GIF, for
//! turntables). Files are written atomically:
//! into a temporary file beside the target, then renamed over it, so a
//! failed or interrupted write never leaves a partial PNG.

use crate::error::{Error, Result};
use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder};

/// The pixel layouts PNG output takes: 1 (grey), 2 (grey and alpha), 3 (RGB)
/// or 4 (RGBA) channels of 8 or 16 bits (16-bit samples in native byte order).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    pub channels: u8,
    pub sixteen_bit: bool,
}

impl Layout {
    pub const RGB8: Layout = Layout { channels: 3, sixteen_bit: false };

    fn colour_type(self) -> Option<ExtendedColorType> {
        use ExtendedColorType::*;
        Some(match (self.channels, self.sixteen_bit) {
            (1, false) => L8,
            (2, false) => La8,
            (3, false) => Rgb8,
            (4, false) => Rgba8,
            (1, true) => L16,
            (2, true) => La16,
            (3, true) => Rgb16,
            (4, true) => Rgba16,
            _ => return None,
        })
    }

    fn bytes_per_pixel(self) -> usize {
        self.channels as usize * if self.sixteen_bit { 2 } else { 1 }
    }
}
use std::fs::File;
use std::io::Write;
use std::path::Path;

/// An image with row 0 at the top.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// 8-bit RGB, `round(clamp(c, 0, 1) * 255)`, row-major, 3 bytes a pixel.
    pub rgb: Vec<u8>,
    /// Unclamped linear RGB, where asked for.
    pub linear: Option<Vec<f32>>,
    /// View-space distance along the camera axis, `inf` where empty, where asked for.
    pub depth: Option<Vec<f32>>,
    /// The scene index of the triangle drawn at each pixel, -1 where none, where asked for.
    pub ids: Option<Vec<i64>>,
    /// Where asked for, 16-bit RGB (`round(clamp(c, 0, 1) * 65535)`, sRGB-encoded where asked).
    pub rgb16: Option<Vec<u16>>,
    /// Where asked for, coverage: 255 where a triangle is drawn, 0 elsewhere.
    pub alpha: Option<Vec<u8>>,
    /// Where asked for, per pixel the perspective-correct weights of the
    /// drawn triangle's three vertices (in the mesh's index order), -1 where none.
    pub bary: Option<Vec<f32>>,
    /// Where asked for, per pixel the world-space unit surface normal, 0 where none.
    pub normals: Option<Vec<f32>>,
    /// What the renderer decided, mesh by mesh.
    pub report: Vec<MeshReport>,
    /// Where asked for, per scene triangle, Auto's bounds on the error of
    /// flat and of Gouraud shading against Phong, in 8-bit levels
    /// (interleaved flat, Gouraud; NaN for triangles not drawn).
    pub error_bounds: Option<Vec<f32>>,
}

/// What was modelled for one mesh of the scene, and why (Scene.explain).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshReport {
    pub triangles: usize,
    /// Triangles set up (visible, not culled), by the mode drawn: flat, Gouraud, Phong.
    pub drawn: [u64; 3],
    /// Of those, the ones found hidden behind what was already drawn, and
    /// so not set up further or walked (`raster::coarse`).
    pub occluded: u64,
    /// Indices into the scene's lights of those that can reach the mesh.
    pub lights_kept: Vec<usize>,
    /// Those that cannot, with the reason.
    pub lights_culled: Vec<(usize, String)>,
    /// Its back faces were culled though culling was off: the mesh is a
    /// closed surface and the camera outside it, so none could be seen.
    pub hidden_back_faces_culled: bool,
}

impl Frame {
    pub fn save_png(&self, path: &Path) -> Result<()> {
        write_png(path, self.width, self.height, &self.rgb, Layout::RGB8)
    }
}

/// An image encoded as PNG, in memory.
pub fn encode_png(width: u32, height: u32, pixels: &[u8], layout: Layout) -> Result<Vec<u8>> {
    let colour = layout.colour_type().ok_or_else(|| Error::Invalid(format!("a PNG has 1 to 4 channels, not {}", layout.channels)))?;
    if pixels.len() != layout.bytes_per_pixel() * width as usize * height as usize {
        return Err(Error::Invalid(format!("{} bytes is not a {width}x{height} {colour:?} image", pixels.len())));
    }
    let mut png = Vec::new();
    PngEncoder::new(&mut png)
        .write_image(pixels, width, height, colour)
        .map_err(|e| Error::Invalid(format!("cannot encode a {width}x{height} PNG: {e}")))?;
    Ok(png)
}

/// Write an image as PNG, atomically.
pub fn write_png(path: &Path, width: u32, height: u32, pixels: &[u8], layout: Layout) -> Result<()> {
    write_atomically(path, &encode_png(width, height, pixels, layout)?)
}

/// 8-bit RGB frames as a looping animated GIF, `delay_ms` per frame (each
/// frame quantised to its own 256-colour palette by the gif codec).
pub fn encode_gif(width: u32, height: u32, frames: &[Vec<u8>], delay_ms: u32) -> Result<Vec<u8>> {
    use image::codecs::gif::{GifEncoder, Repeat};
    use image::{Delay, RgbImage, DynamicImage};
    let bad = |e: &dyn std::fmt::Display| Error::Invalid(format!("cannot encode a {width}x{height} GIF: {e}"));
    let mut gif = Vec::new();
    {
        let mut encoder = GifEncoder::new_with_speed(&mut gif, 10);
        encoder.set_repeat(Repeat::Infinite).map_err(|e| bad(&e))?;
        for rgb in frames {
            let image = RgbImage::from_raw(width, height, rgb.clone()).ok_or_else(|| bad(&format!("a frame of {} bytes", rgb.len())))?;
            let frame = image::Frame::from_parts(DynamicImage::ImageRgb8(image).into_rgba8(), 0, 0, Delay::from_numer_denom_ms(delay_ms, 1));
            encoder.encode_frame(frame).map_err(|e| bad(&e))?;
        }
    }
    Ok(gif)
}

/// Write `bytes` into a temporary file beside `path`, then rename it over `path`.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |e: &dyn std::fmt::Display| Error::Io { path: path.to_path_buf(), message: e.to_string() };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(io(&"the folder does not exist"));
    }
    let name = path.file_name().ok_or_else(|| io(&"not a file name"))?.to_string_lossy();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let written = (|| -> std::io::Result<()> {
        let mut out = File::create(&tmp)?;
        out.write_all(bytes)?;
        out.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(&e));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trips_and_failures_leave_nothing() {
        let dir = std::env::temp_dir().join(format!("raster-frame-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.png");
        let rgb: Vec<u8> = (0..2 * 3 * 3).map(|i| i as u8 * 10).collect();
        write_png(&path, 3, 2, &rgb, Layout::RGB8).unwrap();
        let back = image::open(&path).unwrap().to_rgb8();
        assert_eq!(back.as_raw(), &rgb);
        let grey16: Vec<u16> = vec![0, 1, 256, 65535, 1000, 7];
        let bytes: Vec<u8> = grey16.iter().flat_map(|v| v.to_ne_bytes()).collect();
        write_png(&path, 3, 2, &bytes, Layout { channels: 1, sixteen_bit: true }).unwrap();
        assert_eq!(image::open(&path).unwrap().to_luma16().as_raw(), &grey16);
        assert!(write_png(&dir.join("missing/b.png"), 3, 2, &rgb, Layout::RGB8).is_err());
        assert!(write_png(&dir.join("c.png"), 3, 3, &rgb, Layout::RGB8).is_err());
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, vec![std::ffi::OsString::from("a.png")]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
