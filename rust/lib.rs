//! raster: a CPU scanline triangle rasteriser with flat, Gouraud and Phong
//! shading. The equations are SPEC.md's; each module cites the section it
//! implements. This crate knows nothing of Python: `python.rs`, behind the
//! `python` feature, is the only file that does.

pub mod adaptive;
pub mod affinity;
pub mod camera;
pub mod clip;
pub mod environment;
pub mod error;
pub mod floor;
pub mod frame;
pub mod isa;
pub mod light;
pub mod lanes;
pub mod lighting;
pub mod load;
pub mod mesh;
pub mod normals;
pub mod outputs;
pub mod ply;
pub mod obj;
pub mod polygon;
pub mod raster;
pub mod refraction;
pub mod render;
pub mod shade;
pub mod shapes;
pub mod stl;
pub mod supersample;
pub mod texture;
pub mod transform;
pub mod transparent;
pub mod vertex;

#[cfg(test)]
mod test_rng;

#[cfg(feature = "python")]
mod python;

pub use camera::{Camera, Projection};
pub use error::{Error, Result};
pub use frame::Frame;
pub use light::{Attenuation, Light, LightColours, LightKind, Material};
pub use lighting::{shade_point, Lights, SpecularModel, Viewer};
pub use mesh::Mesh;
pub use environment::Environment;
pub use refraction::{Fresnel, Glass};
pub use render::{render, RenderSettings, Scene, SceneItem};
pub use transparent::Refraction;
pub use shade::ShadingMode;
pub use transform::Transform;
