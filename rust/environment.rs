//! What reflected and refracted rays see where they leave the scene: a solid
//! colour, a procedural sky or checker, or an equirectangular image. A
//! direction is mapped to longitude `u = 1/2 + atan2(x, -z) / 2 pi` (u = 1/2
//! looking down -z) and colatitude `v = acos(y) / pi` (0 straight up).

use crate::error::{Error, Result};
use glam::Vec3;
use std::f32::consts::PI;
use std::path::Path;
use std::sync::Arc;

/// The procedural sky's colours: at the zenith, at the horizon, and of the ground.
pub const SKY_ZENITH: Vec3 = Vec3::new(0.15, 0.35, 0.8);
pub const SKY_HORIZON: Vec3 = Vec3::new(0.85, 0.9, 1.0);
pub const SKY_GROUND: Vec3 = Vec3::new(0.3, 0.27, 0.24);
/// The procedural checker: squares around the horizon and from pole to pole, and their two colours.
pub const CHECKER_SQUARES: [f32; 2] = [16.0, 8.0];
pub const CHECKER_LIGHT: f32 = 0.9;
pub const CHECKER_DARK: f32 = 0.1;

/// An equirectangular image: row 0 is straight up, column 0 looks down +z
/// (u = 0), texels used as given (linear, no gamma), nearest texel.
#[derive(Debug, PartialEq)]
pub struct Equirect {
    pub width: usize,
    pub height: usize,
    pub texels: Vec<Vec3>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Environment {
    Solid(Vec3),
    /// Zenith to horizon gradient over a ground colour.
    Sky,
    /// A black-and-white checker in longitude and latitude.
    Checker,
    Image(Arc<Equirect>),
}

/// Longitude and colatitude of unit `d`, both in [0, 1].
#[inline]
pub fn equirect_uv(d: Vec3) -> (f32, f32) {
    (0.5 + d.x.atan2(-d.z) / (2.0 * PI), d.y.clamp(-1.0, 1.0).acos() / PI)
}

impl Environment {
    /// Load an 8-bit PNG as an equirectangular environment; errors name the file.
    pub fn load(path: &Path) -> Result<Environment> {
        if !path.exists() {
            return Err(Error::NotFound(path.to_path_buf()));
        }
        let img = image::open(path).map_err(|e| Error::Io { path: path.to_path_buf(), message: format!("cannot read the environment image: {e}") })?.to_rgb8();
        let (width, height) = (img.width() as usize, img.height() as usize);
        let texels = img.pixels().map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) / 255.0).collect();
        Ok(Environment::Image(Arc::new(Equirect { width, height, texels })))
    }

    /// The colour seen along unit direction `d`.
    #[inline]
    pub fn lookup(&self, d: Vec3) -> Vec3 {
        match self {
            Environment::Solid(c) => *c,
            Environment::Sky => {
                if d.y >= 0.0 {
                    SKY_HORIZON.lerp(SKY_ZENITH, d.y.min(1.0))
                } else {
                    SKY_GROUND
                }
            }
            Environment::Checker => {
                let (u, v) = equirect_uv(d);
                let cell = (u * CHECKER_SQUARES[0]).floor() as i64 + (v * CHECKER_SQUARES[1]).floor() as i64;
                Vec3::splat(if cell.rem_euclid(2) == 0 { CHECKER_LIGHT } else { CHECKER_DARK })
            }
            Environment::Image(img) => {
                let (u, v) = equirect_uv(d);
                let x = ((u * img.width as f32) as usize).min(img.width - 1);
                let y = ((v * img.height as f32) as usize).min(img.height - 1);
                img.texels[y * img.width + x]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lookups_follow_the_mapping() {
        assert_eq!(equirect_uv(-Vec3::Z), (0.5, 0.5));
        assert_eq!(Environment::Sky.lookup(Vec3::Y), SKY_ZENITH);
        assert_eq!(Environment::Sky.lookup(-Vec3::Y), SKY_GROUND);
        // Neighbouring squares along the horizon differ.
        let a = Environment::Checker.lookup(Vec3::new(0.1, 0.01, -1.0).normalize());
        let b = Environment::Checker.lookup(Vec3::new(-0.1, 0.01, -1.0).normalize());
        assert_ne!(a, b);
        let img = Environment::Image(Arc::new(Equirect { width: 2, height: 1, texels: vec![Vec3::X, Vec3::Y] }));
        assert_eq!(img.lookup(Vec3::new(-1.0, 0.0, 0.01).normalize()), Vec3::X);
        assert_eq!(img.lookup(Vec3::new(1.0, 0.0, 0.01).normalize()), Vec3::Y);
    }

    #[test]
    fn unreadable_images_name_the_file() {
        let missing = Environment::load(Path::new("/nonexistent/sky.png")).unwrap_err();
        assert!(missing.to_string().contains("sky.png"));
        let path = std::env::temp_dir().join(format!("raster-env-{}.png", std::process::id()));
        std::fs::write(&path, b"not a png").unwrap();
        let bad = Environment::load(&path).unwrap_err().to_string();
        std::fs::remove_file(&path).unwrap();
        assert!(bad.contains("raster-env-") && bad.contains("environment"), "{bad}");
    }
}
