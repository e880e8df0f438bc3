//! The Python bindings (`raster._raster`): conversions between Python values
//! and the core's types, errors to exceptions, and the render call with the
//! GIL released. No rendering logic lives here.

use crate::camera::{Camera, Projection, DEFAULT_VIEW_DIRECTION};
use crate::environment::Environment;
use crate::error::Error;
use crate::frame::{encode_gif, encode_png, write_atomically, write_png, Layout};
use crate::light::{Attenuation, Light, LightColours, LightKind, Material};
use crate::lighting::SpecularModel;
use crate::mesh::{Attributes, Mesh};
use crate::texture::{Texture, Wrap};
use crate::load::load_mesh;
use crate::obj::{load_obj, Loaded, ObjOptions};
use crate::render::{render, RenderSettings, Scene, SceneItem};
use crate::refraction::{self, Fresnel, Glass};
use crate::shade::ShadingMode;
use crate::shapes;
use crate::transform::{pose, Transform};
use crate::transparent::Refraction;
use glam::{DMat4, DVec3, Vec3};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyRuntimeError, PyTypeError, PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::PyClass;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

create_exception!(raster, ObjError, PyValueError, "A malformed OBJ file, or one with nothing to draw.");

fn to_py(e: Error) -> PyErr {
    let msg = e.to_string();
    match e {
        Error::NotFound(_) => PyFileNotFoundError::new_err(msg),
        Error::Obj { .. } => ObjError::new_err(msg),
        Error::Io { .. } => PyOSError::new_err(msg),
        Error::MeshFile { .. } => PyValueError::new_err(msg),
        Error::Invalid(_) => PyValueError::new_err(msg),
        Error::Cancelled => PyRuntimeError::new_err(msg),
    }
}

fn invalid(msg: String) -> PyErr {
    PyValueError::new_err(msg)
}

/// A colour: one number (grey) or three.
#[derive(FromPyObject)]
enum ColourArg {
    Grey(f32),
    Rgb([f32; 3]),
}

impl From<ColourArg> for Vec3 {
    fn from(c: ColourArg) -> Vec3 {
        match c {
            ColourArg::Grey(g) => Vec3::splat(g),
            ColourArg::Rgb(c) => Vec3::from(c),
        }
    }
}

fn v3(v: Vec3) -> (f32, f32, f32) {
    (v.x, v.y, v.z)
}

fn d3(v: DVec3) -> (f64, f64, f64) {
    (v.x, v.y, v.z)
}

/// `numpy.asarray(obj)` checked to be an (N, 3) array of a numeric dtype,
/// made contiguous in `dtype`.
fn rows3<'py>(obj: &Bound<'py, PyAny>, what: &str, kinds: &str, dtype: &str) -> PyResult<Bound<'py, PyAny>> {
    let np = obj.py().import("numpy")?;
    let arr = np.call_method1("asarray", (obj,))?;
    if arr.getattr("size")?.extract::<usize>()? == 0 {
        // An empty list has no dtype to speak of: it is an empty (0, 3) array.
        return np.call_method1("zeros", ((0, 3), dtype));
    }
    let dt = arr.getattr("dtype")?;
    let kind: String = dt.getattr("kind")?.extract()?;
    if !kinds.contains(kind.as_str()) {
        return Err(PyTypeError::new_err(format!("{what} must be an array of {}, got dtype {}", if kinds == "iu" { "integers" } else { "numbers" }, dt.str()?)));
    }
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    if shape.len() != 2 || shape[1] != 3 {
        return Err(invalid(format!("{what} must have shape (N, 3), got {shape:?}")));
    }
    np.call_method1("ascontiguousarray", (arr, dtype))
}

fn points(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Vec3>> {
    let arr: PyReadonlyArray2<f64> = rows3(obj, what, "fiu", "float64")?.extract()?;
    Ok(arr.as_slice()?.chunks_exact(3).map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32)).collect())
}

/// Texture coordinates: an (N, 2) array of numbers.
fn texture_coordinates(obj: &Bound<'_, PyAny>) -> PyResult<Vec<[f32; 2]>> {
    let np = obj.py().import("numpy")?;
    let arr = np.call_method1("asarray", (obj, "float64")).map_err(|_| PyTypeError::new_err("uvs must be an (N, 2) array of numbers"))?;
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    if shape.len() != 2 || shape[1] != 2 {
        return Err(invalid(format!("uvs must have shape (N, 2), got {shape:?}")));
    }
    let arr: PyReadonlyArray2<f64> = np.call_method1("ascontiguousarray", (arr,))?.extract()?;
    Ok(arr.as_slice()?.chunks_exact(2).map(|t| [t[0] as f32, t[1] as f32]).collect())
}

fn triangles(obj: &Bound<'_, PyAny>) -> PyResult<Vec<[u32; 3]>> {
    let arr: PyReadonlyArray2<i64> = rows3(obj, "indices", "iu", "int64")?.extract()?;
    let s = arr.as_slice()?;
    if let Some(i) = s.iter().position(|&v| v < 0 || v > u32::MAX as i64) {
        return Err(invalid(format!("face {} has index {}, outside 0..{}", i / 3, s[i], u32::MAX)));
    }
    Ok(s.chunks_exact(3).map(|t| [t[0] as u32, t[1] as u32, t[2] as u32]).collect())
}

/// A 4x4 matrix from anything NumPy reads as one (row-major, column vectors: p' = M @ p).
fn matrix4(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<DMat4> {
    let np = obj.py().import("numpy")?;
    let arr = np.call_method1("asarray", (obj, "float64")).map_err(|_| PyTypeError::new_err(format!("{what} must be a 4x4 array of numbers")))?;
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    if shape != [4, 4] {
        return Err(invalid(format!("{what} must have shape (4, 4), got {shape:?}")));
    }
    let arr: PyReadonlyArray2<f64> = np.call_method1("ascontiguousarray", (arr,))?.extract()?;
    let rows: [f64; 16] = arr.as_slice()?.try_into().expect("16 values");
    Ok(DMat4::from_cols_array(&rows).transpose())
}

fn matrix_to_array<'py>(py: Python<'py>, m: DMat4) -> Bound<'py, PyArray2<f64>> {
    vec_to_array2(py, m.transpose().to_cols_array().to_vec(), 4, 4)
}

fn vec_to_array2<T: numpy::Element>(py: Python<'_>, v: Vec<T>, rows: usize, cols: usize) -> Bound<'_, PyArray2<T>> {
    Array2::from_shape_vec((rows, cols), v).expect("shape matches length").into_pyarray(py)
}

fn vec3s_to_array<'py>(py: Python<'py>, v: &[Vec3]) -> Bound<'py, PyArray2<f32>> {
    vec_to_array2(py, v.iter().flat_map(|p| p.to_array()).collect(), v.len(), 3)
}

// ---------------------------------------------------------------- Material

/// Surface reflectances for SPEC.md's lighting: ambient `ka`, diffuse `kd`,
/// specular `ks`, emission `ke` (each one number or an RGB triple) and the
/// glossiness `shininess` (p >= 0). `ka` defaults to `kd`.
#[pyclass(name = "Material", module = "raster", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyMaterial(Material);

#[pymethods]
impl PyMaterial {
    #[new]
    #[pyo3(signature = (kd=ColourArg::Grey(0.8), ka=None, ks=ColourArg::Grey(0.25), ke=ColourArg::Grey(0.0), shininess=32.0, name="material", texture=None, wrap="repeat"))]
    #[allow(clippy::too_many_arguments)]
    fn new(py: Python<'_>, kd: ColourArg, ka: Option<ColourArg>, ks: ColourArg, ke: ColourArg, shininess: f32, name: &str, texture: Option<PathBuf>, wrap: &str) -> PyResult<Self> {
        let kd: Vec3 = kd.into();
        let wrap = Wrap::parse(wrap).map_err(invalid)?;
        let mut material = Material::new(name, ka.map_or(kd, Vec3::from), kd, ks.into(), ke.into(), shininess).map_err(invalid)?;
        if let Some(path) = texture {
            // A texture that cannot be read is a warning: the material is drawn with its kd alone.
            match py.allow_threads(|| Texture::load(&path, wrap)) {
                Ok(t) => material.texture = Some(Arc::new(t)),
                Err(e) => {
                    let message = format!("texture {e}; drawing the material with its kd alone");
                    PyErr::warn(py, &py.get_type::<PyUserWarning>(), &std::ffi::CString::new(message).unwrap_or_default(), 1)?;
                }
            }
        }
        Ok(PyMaterial(material))
    }
    /// The texture's file, or None.
    #[getter]
    fn texture(&self) -> Option<PathBuf> {
        self.0.texture.as_ref().map(|t| t.path.clone())
    }
    /// The texture's wrap mode ('repeat' or 'clamp'), or None without a texture.
    #[getter]
    fn wrap(&self) -> Option<&'static str> {
        self.0.texture.as_ref().map(|t| t.wrap.name())
    }
    #[getter]
    fn ka(&self) -> (f32, f32, f32) {
        v3(self.0.ka)
    }
    #[getter]
    fn kd(&self) -> (f32, f32, f32) {
        v3(self.0.kd)
    }
    #[getter]
    fn ks(&self) -> (f32, f32, f32) {
        v3(self.0.ks)
    }
    #[getter]
    fn ke(&self) -> (f32, f32, f32) {
        v3(self.0.ke)
    }
    #[getter]
    fn shininess(&self) -> f32 {
        self.0.shininess
    }
    #[getter]
    fn name(&self) -> &str {
        &self.0.name
    }
    fn __repr__(&self) -> String {
        let m = &self.0;
        if let Some(g) = &m.glass {
            return format!("Material.glass(ior={:?}, absorption={:?}, fresnel='{}', name='{}')", v3(g.ior), v3(g.absorption), fresnel_name(g.fresnel), m.name);
        }
        format!("Material(kd={:?}, ka={:?}, ks={:?}, ke={:?}, shininess={:?}, name='{}')", v3(m.kd), v3(m.ka), v3(m.ks), v3(m.ke), m.shininess, m.name)
    }

    /// A transparent material (see the stub for the arguments).
    #[staticmethod]
    #[pyo3(signature = (ior=IorArg::Preset("crown".into()), absorption=ColourArg::Grey(0.0), cauchy=None, fresnel="exact", name="glass"))]
    fn glass(ior: IorArg, absorption: ColourArg, cauchy: Option<(f32, f32)>, fresnel: &str, name: &str) -> PyResult<Self> {
        let model = match fresnel {
            "exact" => Fresnel::Exact,
            "schlick" => Fresnel::Schlick,
            _ => return Err(invalid(format!("fresnel must be 'exact' or 'schlick', got {fresnel:?}"))),
        };
        let glass = match cauchy {
            Some((a, b)) => Glass::cauchy(a, b, absorption.into(), model),
            None => Glass::new(ior.value()?, absorption.into(), model),
        };
        glass.map(|g| PyMaterial(Material::transparent(name, g))).map_err(invalid)
    }
    /// Whether the material is transparent (drawn by the refraction passes).
    #[getter]
    fn transparent(&self) -> bool {
        self.0.glass.is_some()
    }
    /// The index of refraction per channel (r, g, b); None for an opaque material.
    #[getter]
    fn ior(&self) -> Option<(f32, f32, f32)> {
        self.0.glass.map(|g| v3(g.ior))
    }
    /// The absorption coefficient per channel, per unit of scene distance; None for an opaque material.
    #[getter]
    fn absorption(&self) -> Option<(f32, f32, f32)> {
        self.0.glass.map(|g| v3(g.absorption))
    }
    /// 'exact' or 'schlick'; None for an opaque material.
    #[getter]
    fn fresnel(&self) -> Option<&'static str> {
        self.0.glass.map(|g| fresnel_name(g.fresnel))
    }
}

fn fresnel_name(f: Fresnel) -> &'static str {
    match f {
        Fresnel::Exact => "exact",
        Fresnel::Schlick => "schlick",
    }
}

/// An index of refraction: one number, one per channel, or a preset's name.
#[derive(FromPyObject)]
enum IorArg {
    One(f32),
    Rgb([f32; 3]),
    Preset(String),
}

impl IorArg {
    fn value(self) -> PyResult<Vec3> {
        match self {
            IorArg::One(n) => Ok(Vec3::splat(n)),
            IorArg::Rgb(n) => Ok(Vec3::from(n)),
            IorArg::Preset(name) => refraction::preset(&name).map(Vec3::splat).ok_or_else(|| {
                let names: Vec<&str> = refraction::PRESETS.iter().map(|(n, _)| *n).collect();
                invalid(format!("ior preset must be one of {names:?}, got {name:?}"))
            }),
        }
    }
}

/// An environment: a colour, 'sky', 'checker', or the path of an equirectangular PNG.
#[derive(FromPyObject)]
enum EnvironmentArg {
    Colour(ColourArg),
    Name(PathBuf),
}

fn environment_of(arg: EnvironmentArg) -> PyResult<Environment> {
    match arg {
        EnvironmentArg::Colour(c) => {
            let c: Vec3 = c.into();
            if !c.is_finite() || c.min_element() < 0.0 {
                return Err(invalid(format!("environment colour must be finite and non-negative, got {:?}", c.to_array())));
            }
            Ok(Environment::Solid(c))
        }
        EnvironmentArg::Name(p) if p.as_os_str() == "sky" => Ok(Environment::Sky),
        EnvironmentArg::Name(p) if p.as_os_str() == "checker" => Ok(Environment::Checker),
        EnvironmentArg::Name(p) => Environment::load(&p).map_err(to_py),
    }
}

fn parse_refraction(s: &str) -> PyResult<Refraction> {
    [Refraction::None, Refraction::Single, Refraction::Double]
        .into_iter()
        .find(|r| r.name() == s)
        .ok_or_else(|| invalid(format!("refraction must be 'none', 'single' or 'double', got {s:?}")))
}

// ---------------------------------------------------------------- Lights

fn colours(diffuse: ColourArg, specular: Option<ColourArg>, ambient: ColourArg) -> LightColours {
    let diffuse: Vec3 = diffuse.into();
    LightColours { ambient: ambient.into(), diffuse, specular: specular.map_or(diffuse, Vec3::from) }
}

fn attenuation(a: (f32, f32, f32)) -> PyResult<Attenuation> {
    Attenuation::new(a.0, a.1, a.2).map_err(invalid)
}

fn range_of(r: f32) -> Option<f32> {
    r.is_finite().then_some(r)
}

/// An optional number as Python writes it.
fn py_optional(v: Option<f32>) -> String {
    v.map_or_else(|| "None".to_string(), |v| format!("{v:?}"))
}

/// The base of the three light types: each light's ambient, diffuse and
/// specular colours (SPEC.md's `La_i`, `Ld_i`, `Ls_i`).
#[pyclass(name = "Light", module = "raster", frozen, subclass)]
pub struct PyLight(Light);

#[pymethods]
impl PyLight {
    #[getter]
    fn diffuse(&self) -> (f32, f32, f32) {
        v3(self.0.diffuse)
    }
    #[getter]
    fn specular(&self) -> (f32, f32, f32) {
        v3(self.0.specular)
    }
    #[getter]
    fn ambient(&self) -> (f32, f32, f32) {
        v3(self.0.ambient)
    }
    fn __repr__(&self) -> String {
        let l = &self.0;
        let colours = format!("diffuse={:?}, specular={:?}, ambient={:?}", v3(l.diffuse), v3(l.specular), v3(l.ambient));
        match l.kind {
            LightKind::Directional { direction } => format!("DirectionalLight(direction={:?}, {colours})", v3(direction)),
            LightKind::Point { position, attenuation: a, range } => {
                format!("PointLight(position={:?}, {colours}, attenuation={:?}, range={})", v3(position), (a.constant, a.linear, a.quadratic), py_optional(range_of(range)))
            }
            LightKind::Spot { position, direction, inner_deg, outer_deg, falloff, attenuation: a, range, .. } => format!(
                "SpotLight(position={:?}, direction={:?}, inner={inner_deg:?}, outer={outer_deg:?}, falloff={falloff:?}, {colours}, attenuation={:?}, range={})",
                v3(position),
                v3(direction),
                (a.constant, a.linear, a.quadratic),
                py_optional(range_of(range))
            ),
        }
    }
}

/// The parameters of a light's type, for the subclasses' getters.
fn kind_of<T: PyClass<BaseType = PyLight>>(slf: &PyRef<'_, T>) -> LightKind {
    slf.as_super().0.kind.clone()
}

/// A light infinitely far away, travelling along `direction`.
#[pyclass(name = "DirectionalLight", module = "raster", frozen, extends = PyLight)]
pub struct PyDirectionalLight;

#[pymethods]
impl PyDirectionalLight {
    #[new]
    #[pyo3(signature = (direction, diffuse=ColourArg::Grey(1.0), specular=None, ambient=ColourArg::Grey(0.0)))]
    fn new(direction: [f32; 3], diffuse: ColourArg, specular: Option<ColourArg>, ambient: ColourArg) -> PyResult<(Self, PyLight)> {
        let light = Light::directional(Vec3::from(direction), colours(diffuse, specular, ambient)).map_err(invalid)?;
        Ok((Self, PyLight(light)))
    }
    #[getter]
    fn direction(slf: PyRef<'_, Self>) -> (f32, f32, f32) {
        match kind_of(&slf) {
            LightKind::Directional { direction } => v3(direction),
            _ => unreachable!("a DirectionalLight holds a directional light"),
        }
    }
}

/// A point light at `position`, attenuated by 1 / (c + l d + q d^2) and cut off beyond `range`.
#[pyclass(name = "PointLight", module = "raster", frozen, extends = PyLight)]
pub struct PyPointLight;

#[pymethods]
impl PyPointLight {
    #[new]
    #[pyo3(signature = (position, diffuse=ColourArg::Grey(1.0), specular=None, ambient=ColourArg::Grey(0.0), attenuation=(1.0, 0.0, 0.0), range=None))]
    fn new(position: [f32; 3], diffuse: ColourArg, specular: Option<ColourArg>, ambient: ColourArg, attenuation: (f32, f32, f32), range: Option<f32>) -> PyResult<(Self, PyLight)> {
        let light = Light::point(Vec3::from(position), self::attenuation(attenuation)?, range, colours(diffuse, specular, ambient)).map_err(invalid)?;
        Ok((Self, PyLight(light)))
    }
    #[getter]
    fn position(slf: PyRef<'_, Self>) -> (f32, f32, f32) {
        point_parts(&kind_of(&slf)).0
    }
    #[getter]
    fn attenuation(slf: PyRef<'_, Self>) -> (f32, f32, f32) {
        point_parts(&kind_of(&slf)).1
    }
    #[getter]
    fn range(slf: PyRef<'_, Self>) -> Option<f32> {
        point_parts(&kind_of(&slf)).2
    }
}

type PointParts = ((f32, f32, f32), (f32, f32, f32), Option<f32>);

/// Position, attenuation and range of a point or spot light.
fn point_parts(kind: &LightKind) -> PointParts {
    match *kind {
        LightKind::Point { position, attenuation: a, range } | LightKind::Spot { position, attenuation: a, range, .. } => {
            (v3(position), (a.constant, a.linear, a.quadratic), range_of(range))
        }
        LightKind::Directional { .. } => unreachable!("only point and spot lights have a position"),
    }
}

/// A spot light: Direct3D's cone with full angles `inner` <= `outer` (degrees) and `falloff`.
#[pyclass(name = "SpotLight", module = "raster", frozen, extends = PyLight)]
pub struct PySpotLight;

#[pymethods]
impl PySpotLight {
    #[new]
    #[pyo3(signature = (position, direction, inner=30.0, outer=45.0, falloff=1.0, diffuse=ColourArg::Grey(1.0), specular=None, ambient=ColourArg::Grey(0.0), attenuation=(1.0, 0.0, 0.0), range=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        position: [f32; 3],
        direction: [f32; 3],
        inner: f32,
        outer: f32,
        falloff: f32,
        diffuse: ColourArg,
        specular: Option<ColourArg>,
        ambient: ColourArg,
        attenuation: (f32, f32, f32),
        range: Option<f32>,
    ) -> PyResult<(Self, PyLight)> {
        let light = Light::spot(Vec3::from(position), Vec3::from(direction), inner, outer, falloff, self::attenuation(attenuation)?, range, colours(diffuse, specular, ambient))
            .map_err(invalid)?;
        Ok((Self, PyLight(light)))
    }
    #[getter]
    fn position(slf: PyRef<'_, Self>) -> (f32, f32, f32) {
        point_parts(&kind_of(&slf)).0
    }
    #[getter]
    fn attenuation(slf: PyRef<'_, Self>) -> (f32, f32, f32) {
        point_parts(&kind_of(&slf)).1
    }
    #[getter]
    fn range(slf: PyRef<'_, Self>) -> Option<f32> {
        point_parts(&kind_of(&slf)).2
    }
    #[getter]
    fn direction(slf: PyRef<'_, Self>) -> (f32, f32, f32) {
        spot_cone(&kind_of(&slf)).0
    }
    #[getter]
    fn inner(slf: PyRef<'_, Self>) -> f32 {
        spot_cone(&kind_of(&slf)).1
    }
    #[getter]
    fn outer(slf: PyRef<'_, Self>) -> f32 {
        spot_cone(&kind_of(&slf)).2
    }
    #[getter]
    fn falloff(slf: PyRef<'_, Self>) -> f32 {
        spot_cone(&kind_of(&slf)).3
    }
}

/// Axis, inner and outer angles and falloff of a spot light.
fn spot_cone(kind: &LightKind) -> ((f32, f32, f32), f32, f32, f32) {
    match *kind {
        LightKind::Spot { direction, inner_deg, outer_deg, falloff, .. } => (v3(direction), inner_deg, outer_deg, falloff),
        _ => unreachable!("a SpotLight holds a spot light"),
    }
}

fn light_of(obj: &Bound<'_, PyAny>) -> PyResult<Light> {
    match obj.downcast::<PyLight>() {
        Ok(l) => Ok(l.get().0.clone()),
        Err(_) => Err(PyTypeError::new_err(format!("expected a DirectionalLight, PointLight or SpotLight, got {}", obj.get_type().name()?))),
    }
}

// ---------------------------------------------------------------- Mesh

/// A triangle mesh: positions (N, 3), triangle indices (M, 3), optional
/// vertex normals (N, 3); without normals they are averaged over faces
/// sharing a position (angle-weighted), split at `crease_angle` degrees if
/// given. Optional vertex colours (N, 3), linear, multiply `kd` and `ka`.
#[pyclass(name = "Mesh", module = "raster", frozen)]
#[derive(Clone)]
pub struct PyMesh(Arc<Mesh>);

#[pymethods]
impl PyMesh {
    #[new]
    #[pyo3(signature = (positions, indices, normals=None, crease_angle=None, colors=None, uvs=None))]
    fn new(positions: &Bound<'_, PyAny>, indices: &Bound<'_, PyAny>, normals: Option<&Bound<'_, PyAny>>, crease_angle: Option<f32>, colors: Option<&Bound<'_, PyAny>>, uvs: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let p = points(positions, "positions")?;
        let t = triangles(indices)?;
        let n = normals.map(|n| points(n, "normals")).transpose()?;
        let colours = colors.map(|c| points(c, "colors")).transpose()?;
        let uvs = uvs.map(texture_coordinates).transpose()?;
        Mesh::with_attributes(p, t, n, Attributes { colours, uvs }, crease_angle).map(|m| PyMesh(Arc::new(m))).map_err(invalid)
    }

    /// Load an OBJ file (and its MTL's materials). A missing or malformed MTL
    /// is a warning and the default material. `mtllib` paths outside the
    /// file's folder are opened only with `allow_outside_paths=True`.
    #[staticmethod]
    #[pyo3(signature = (path, crease_angle=None, allow_outside_paths=false))]
    fn from_obj(py: Python<'_>, path: PathBuf, crease_angle: Option<f32>, allow_outside_paths: bool) -> PyResult<Self> {
        let options = ObjOptions { crease_angle, allow_outside_paths };
        warn_loaded(py, py.allow_threads(|| load_obj(&path, &options)).map_err(to_py)?)
    }

    /// Load an OBJ, PLY or STL file, by its extension (OBJ as `from_obj`;
    /// PLY's and STL's vertex normals are the file's where every vertex has
    /// one, else averaged, split at `crease_angle` if given).
    #[staticmethod]
    #[pyo3(signature = (path, crease_angle=None, allow_outside_paths=false))]
    fn from_file(py: Python<'_>, path: PathBuf, crease_angle: Option<f32>, allow_outside_paths: bool) -> PyResult<Self> {
        let options = ObjOptions { crease_angle, allow_outside_paths };
        warn_loaded(py, py.allow_threads(|| load_mesh(&path, &options)).map_err(to_py)?)
    }

    /// A mesh from any object with `vertices` (N, 3) and `faces` (M, 3)
    /// arrays, such as a `trimesh.Trimesh` (normals are averaged here, not
    /// taken from it). Where its `visual.kind` is `"vertex"`, its
    /// `visual.vertex_colors` (0 to 255, RGBA) become the vertex colours, over
    /// 255 and without alpha, used as given (no sRGB decoding).
    #[staticmethod]
    #[pyo3(signature = (mesh, crease_angle=None))]
    fn from_trimesh(mesh: &Bound<'_, PyAny>, crease_angle: Option<f32>) -> PyResult<Self> {
        let (Ok(v), Ok(f)) = (mesh.getattr("vertices"), mesh.getattr("faces")) else {
            return Err(PyTypeError::new_err(format!("expected an object with vertices and faces arrays, got {}", mesh.get_type().name()?)));
        };
        let visual = mesh.getattr("visual").ok().filter(|vis| vis.getattr("kind").and_then(|k| k.extract::<String>()).is_ok_and(|k| k == "vertex"));
        let colours = match visual {
            Some(vis) => {
                let np = mesh.py().import("numpy")?;
                let rgba = np.call_method1("asarray", (vis.getattr("vertex_colors")?, "float64"))?;
                let rgb = rgba.get_item((pyo3::types::PySlice::full(mesh.py()), pyo3::types::PySlice::new(mesh.py(), 0, 3, 1)))?.call_method1("__truediv__", (255.0,))?;
                Some(rgb)
            }
            None => None,
        };
        Self::new(&v, &f, None, crease_angle, colours.as_ref(), None)
    }

    /// A latitude-longitude sphere: 2 segments (rings - 1) triangles.
    #[staticmethod]
    #[pyo3(signature = (radius=1.0, segments=64, rings=32))]
    fn uv_sphere(radius: f32, segments: u32, rings: u32) -> PyResult<Self> {
        shapes::uv_sphere(radius, segments, rings).map(|m| PyMesh(Arc::new(m))).map_err(invalid)
    }

    /// A torus around the y axis.
    #[staticmethod]
    #[pyo3(signature = (major=1.0, minor=0.3, major_segments=64, minor_segments=32))]
    fn torus(major: f32, minor: f32, major_segments: u32, minor_segments: u32) -> PyResult<Self> {
        shapes::torus(major, minor, major_segments, minor_segments).map(|m| PyMesh(Arc::new(m))).map_err(invalid)
    }

    /// An axis-aligned cube centred at the origin.
    #[staticmethod]
    #[pyo3(signature = (size=1.0))]
    fn cube(size: f32) -> PyResult<Self> {
        shapes::cube(size).map(|m| PyMesh(Arc::new(m))).map_err(invalid)
    }

    /// A square in the xz plane facing +y.
    #[staticmethod]
    #[pyo3(signature = (size=1.0, divisions=1))]
    fn plane(size: f32, divisions: u32) -> PyResult<Self> {
        shapes::plane(size, divisions).map(|m| PyMesh(Arc::new(m))).map_err(invalid)
    }

    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        vec3s_to_array(py, &self.0.positions)
    }
    #[getter]
    fn indices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<u32>> {
        vec_to_array2(py, self.0.indices.iter().flatten().copied().collect(), self.0.indices.len(), 3)
    }
    /// The normals given with the mesh (unit length; zero where unusable), or None.
    #[getter]
    fn normals<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f32>>> {
        self.0.given_normals.as_ref().map(|n| vec3s_to_array(py, n))
    }
    /// The normals shading uses; zero rows fall back to the face normal.
    #[getter]
    fn vertex_normals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        vec3s_to_array(py, &self.0.normals)
    }
    /// The texture coordinates (N, 2), or None.
    #[getter]
    fn uvs<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f32>>> {
        self.0.uvs.as_ref().map(|t| vec_to_array2(py, t.iter().flatten().copied().collect(), t.len(), 2))
    }
    /// The vertex colours (linear RGB), or None.
    #[getter]
    fn colors<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f32>>> {
        self.0.colours.as_ref().map(|c| vec3s_to_array(py, c))
    }
    #[getter]
    fn material_ids<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<u32>> {
        self.0.material_ids.clone().into_pyarray(py)
    }
    #[getter]
    fn materials(&self) -> Vec<PyMaterial> {
        self.0.materials.iter().cloned().map(PyMaterial).collect()
    }
    #[getter]
    fn crease_angle(&self) -> Option<f32> {
        self.0.crease_angle
    }
    #[getter]
    fn num_vertices(&self) -> usize {
        self.0.positions.len()
    }
    #[getter]
    fn num_triangles(&self) -> usize {
        self.0.indices.len()
    }
    /// (min, max) corners of the axis-aligned bounding box.
    fn bounds(&self) -> ((f32, f32, f32), (f32, f32, f32)) {
        let (lo, hi) = self.0.bounds();
        (v3(lo), v3(hi))
    }
    /// (centre, radius) of a sphere around the mesh.
    fn bounding_sphere(&self) -> ((f32, f32, f32), f32) {
        let (c, r) = self.0.bounding_sphere();
        (v3(c), r)
    }
    fn __repr__(&self) -> String {
        format!("Mesh(num_vertices={}, num_triangles={}, materials={})", self.0.positions.len(), self.0.indices.len(), self.0.materials.len())
    }
}

/// A loaded file's mesh, its warnings (a broken MTL) raised as UserWarnings.
fn warn_loaded(py: Python<'_>, loaded: Loaded) -> PyResult<PyMesh> {
    let category = py.get_type::<PyUserWarning>();
    for w in &loaded.warnings {
        PyErr::warn(py, &category, &std::ffi::CString::new(w.as_str()).unwrap_or_default(), 1)?;
    }
    Ok(PyMesh(Arc::new(loaded.mesh)))
}

// ---------------------------------------------------------------- Camera

/// A look-at camera with a perspective (vertical `fov` in degrees) or
/// orthographic (view `height` in world units) projection.
#[pyclass(name = "Camera", module = "raster", frozen)]
#[derive(Clone)]
pub struct PyCamera(Camera);

fn projection(fov: f64, orthographic: bool, height: f64) -> Projection {
    if orthographic {
        Projection::Orthographic { height }
    } else {
        Projection::Perspective { fov_y: fov }
    }
}

#[pymethods]
impl PyCamera {
    #[new]
    #[pyo3(signature = (eye=[0.0, 0.0, 5.0], target=[0.0, 0.0, 0.0], up=[0.0, 1.0, 0.0], fov=45.0, near=0.1, far=100.0, orthographic=false, height=2.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(eye: [f64; 3], target: [f64; 3], up: [f64; 3], fov: f64, near: f64, far: f64, orthographic: bool, height: f64) -> PyResult<Self> {
        Camera::new(DVec3::from(eye), DVec3::from(target), DVec3::from(up), projection(fov, orthographic, height), near, far).map(Self).map_err(invalid)
    }

    /// A perspective camera at `eye` looking at `target`.
    #[staticmethod]
    #[pyo3(signature = (eye, target=[0.0, 0.0, 0.0], up=[0.0, 1.0, 0.0], fov=45.0, near=0.1, far=100.0))]
    fn perspective(eye: [f64; 3], target: [f64; 3], up: [f64; 3], fov: f64, near: f64, far: f64) -> PyResult<Self> {
        Self::new(eye, target, up, fov, near, far, false, 2.0)
    }

    /// An orthographic camera at `eye` looking at `target`, `height` world units tall.
    #[staticmethod]
    #[pyo3(signature = (eye, target=[0.0, 0.0, 0.0], up=[0.0, 1.0, 0.0], height=2.0, near=0.0, far=100.0))]
    fn orthographic(eye: [f64; 3], target: [f64; 3], up: [f64; 3], height: f64, near: f64, far: f64) -> PyResult<Self> {
        Self::new(eye, target, up, 45.0, near, far, true, height)
    }

    /// Frame a Mesh or Scene (its bounding sphere) from `direction` (towards the
    /// viewer), filling the smaller field of view of an image of `aspect` = width / height.
    #[staticmethod]
    #[pyo3(signature = (target, direction=None, fov=45.0, orthographic=false, aspect=1.0, margin=1.05))]
    fn fit(target: &Bound<'_, PyAny>, direction: Option<[f32; 3]>, fov: f64, orthographic: bool, aspect: f64, margin: f64) -> PyResult<Self> {
        let (c, r) = if let Ok(m) = target.downcast::<PyMesh>() {
            m.get().0.bounding_sphere()
        } else if let Ok(s) = target.downcast::<PyScene>() {
            s.borrow().bounding_sphere().ok_or_else(|| invalid("cannot fit an empty scene".into()))?
        } else {
            return Err(PyTypeError::new_err("fit expects a Mesh or a Scene"));
        };
        if !(aspect.is_finite() && aspect > 0.0 && margin.is_finite() && margin >= 1.0) {
            return Err(invalid(format!("aspect must be > 0 and margin >= 1, got {aspect} and {margin}")));
        }
        let dir = direction.map_or(DEFAULT_VIEW_DIRECTION, Vec3::from);
        Camera::fit(c, r, dir, projection(fov, orthographic, 2.0), aspect, margin).map(Self).map_err(invalid)
    }

    /// A camera from a 4x4 world-to-view matrix (rotation and translation; the
    /// camera looks down its -z axis, y up: OpenGL's convention) and a 4x4
    /// view-to-clip matrix (OpenGL's clip volume), used as given at any image size.
    #[staticmethod]
    fn from_matrices(view: &Bound<'_, PyAny>, projection: &Bound<'_, PyAny>) -> PyResult<Self> {
        Camera::from_matrices(matrix4(view, "view matrix")?, matrix4(projection, "projection matrix")?).map(Self).map_err(invalid)
    }

    /// A camera from pinhole intrinsics in OpenCV's convention (pixels; the
    /// centre of pixel (0, 0) at (0, 0); camera axes +x right, +y down, +z
    /// forward) for a `width` x `height` image. `extrinsics` is OpenCV's 4x4
    /// world-to-camera matrix [R | t] (default: the camera at the origin
    /// looking down +z, image +y down world -y).
    #[staticmethod]
    #[pyo3(signature = (fx, fy, cx, cy, width, height, near=0.1, far=100.0, extrinsics=None))]
    #[allow(clippy::too_many_arguments)]
    fn from_intrinsics(fx: f64, fy: f64, cx: f64, cy: f64, width: f64, height: f64, near: f64, far: f64, extrinsics: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let e = extrinsics.map(|e| matrix4(e, "extrinsics")).transpose()?.unwrap_or(DMat4::IDENTITY);
        Camera::from_intrinsics(fx, fy, cx, cy, width, height, near, far, e).map(Self).map_err(invalid)
    }

    /// The same projection, moved to look from `eye` at `target`.
    #[pyo3(signature = (eye, target=[0.0, 0.0, 0.0], up=None))]
    fn look_at(&self, eye: [f64; 3], target: [f64; 3], up: Option<[f64; 3]>) -> PyResult<Self> {
        let c = &self.0;
        Camera::new(DVec3::from(eye), DVec3::from(target), up.map_or(c.up, DVec3::from), c.projection, c.near, c.far).map(Self).map_err(invalid)
    }

    #[getter]
    fn eye(&self) -> (f64, f64, f64) {
        d3(self.0.eye)
    }
    #[getter]
    fn target(&self) -> (f64, f64, f64) {
        d3(self.0.target)
    }
    #[getter]
    fn up(&self) -> (f64, f64, f64) {
        d3(self.0.up)
    }
    #[getter]
    fn near(&self) -> f64 {
        self.0.near
    }
    #[getter]
    fn far(&self) -> f64 {
        self.0.far
    }
    #[getter]
    fn is_orthographic(&self) -> bool {
        !self.0.is_perspective()
    }
    /// Vertical field of view in degrees (None for orthographic cameras).
    #[getter]
    fn fov(&self) -> Option<f64> {
        match self.0.projection {
            Projection::Perspective { fov_y } => Some(fov_y),
            Projection::Orthographic { .. } | Projection::Matrix(_) => None,
        }
    }
    /// Height of the orthographic view volume (None for perspective cameras).
    #[getter]
    fn height(&self) -> Option<f64> {
        match self.0.projection {
            Projection::Orthographic { height } => Some(height),
            Projection::Perspective { .. } | Projection::Matrix(_) => None,
        }
    }
    /// The 4x4 world-to-view matrix (column vectors: p_view = V @ p).
    fn view_matrix<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_array(py, self.0.view())
    }
    /// The 4x4 view-to-clip matrix for an image of `aspect` = width / height
    /// (a camera built from a matrix returns that matrix, whatever the aspect).
    #[pyo3(signature = (aspect=1.0))]
    fn projection_matrix<'py>(&self, py: Python<'py>, aspect: f64) -> Bound<'py, PyArray2<f64>> {
        matrix_to_array(py, self.0.projection_matrix(aspect))
    }
    fn __repr__(&self) -> String {
        let c = &self.0;
        let proj = match c.projection {
            Projection::Perspective { fov_y } => format!("fov={fov_y:?}"),
            Projection::Orthographic { height } => format!("orthographic=True, height={height:?}"),
            Projection::Matrix(m) => format!("projection={:?}", m.transpose().to_cols_array_2d()),
        };
        format!("Camera(eye={:?}, target={:?}, up={:?}, {proj}, near={:?}, far={:?})", d3(c.eye), d3(c.target), d3(c.up), c.near, c.far)
    }
}

// ---------------------------------------------------------------- Scene and Frame

/// Meshes with their materials, lights, the global ambient light and the background colour.
#[pyclass(name = "Scene", module = "raster", subclass)]
pub struct PyScene {
    items: Vec<(Py<PyMesh>, Option<PyMaterial>, Transform)>,
    lights: Vec<PyObject>,
    ambient: Vec3,
    background: Vec3,
    /// The environment as given, and as the core reads it.
    environment: Option<(PyObject, Environment)>,
}

impl PyScene {
    fn bounding_sphere(&self) -> Option<(Vec3, f32)> {
        // The sphere around all the items' spheres' bounding box.
        let spheres: Vec<(Vec3, f32)> = self.items.iter().filter_map(|(m, _, t)| pose(&m.get().0, t).ok().map(|p| p.sphere)).collect();
        let lo = spheres.iter().map(|(c, r)| *c - *r).reduce(Vec3::min)?;
        let hi = spheres.iter().map(|(c, r)| *c + *r).reduce(Vec3::max)?;
        let c = (lo + hi) * 0.5;
        Some((c, spheres.iter().map(|(s, r)| (*s - c).length() + r).fold(0.0, f32::max)))
    }
}

fn parse_shading(s: &str) -> PyResult<ShadingMode> {
    match s {
        "flat" => Ok(ShadingMode::Flat),
        "gouraud" => Ok(ShadingMode::Gouraud),
        "phong" => Ok(ShadingMode::Phong),
        "auto" => Ok(ShadingMode::Auto),
        _ => Err(invalid(format!("shading must be 'flat', 'gouraud', 'phong' or 'auto', got {s:?}"))),
    }
}

fn parse_specular(s: &str) -> PyResult<SpecularModel> {
    match s {
        "blinn" => Ok(SpecularModel::Blinn),
        "phong" => Ok(SpecularModel::Phong),
        _ => Err(invalid(format!("specular must be 'blinn' or 'phong', got {s:?}"))),
    }
}

#[pymethods]
impl PyScene {
    #[new]
    #[pyo3(signature = (lights=Vec::new(), ambient=ColourArg::Grey(0.2), background=ColourArg::Grey(0.0), environment=None))]
    fn new(lights: Vec<Bound<'_, PyAny>>, ambient: ColourArg, background: ColourArg, environment: Option<Bound<'_, PyAny>>) -> PyResult<Self> {
        let environment = match environment {
            Some(e) => Some((e.clone().unbind(), environment_of(e.extract().map_err(|_| {
                PyTypeError::new_err(format!("environment must be a colour, 'sky', 'checker' or a PNG path, got {}", e.repr().map_or_else(|_| "?".into(), |r| r.to_string())))
            })?)?)),
            None => None,
        };
        let mut s = PyScene { items: Vec::new(), lights: Vec::new(), ambient: ambient.into(), background: background.into(), environment };
        for (what, c) in [("ambient", s.ambient), ("background", s.background)] {
            if !c.is_finite() || c.min_element() < 0.0 {
                return Err(invalid(format!("{what} must be finite and non-negative, got {:?}", c.to_array())));
            }
        }
        for l in lights {
            s.add_light(l)?;
        }
        Ok(s)
    }

    /// Add an instance of a mesh: `material` replaces the mesh's own materials
    /// (from its MTL) if given; `transform` is a 4x4 model matrix (column
    /// vectors, p_world = M @ p; see raster.transform) placing it in the
    /// world. The mesh's arrays are shared, not copied, between instances.
    #[pyo3(signature = (mesh, material=None, transform=None))]
    fn add(&mut self, mesh: Py<PyMesh>, material: Option<PyMaterial>, transform: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let transform = match transform {
            Some(t) => Transform::new(matrix4(t, "transform")?).map_err(invalid)?,
            None => Transform::IDENTITY,
        };
        pose(&mesh.get().0, &transform).map_err(invalid)?;
        self.items.push((mesh, material, transform));
        Ok(())
    }

    fn add_light(&mut self, light: Bound<'_, PyAny>) -> PyResult<()> {
        light_of(&light)?;
        self.lights.push(light.unbind());
        Ok(())
    }

    /// The (mesh, material or None) pairs in drawing order.
    #[getter]
    fn meshes(&self, py: Python<'_>) -> Vec<(Py<PyMesh>, Option<PyMaterial>)> {
        self.items.iter().map(|(m, mat, _)| (m.clone_ref(py), mat.clone())).collect()
    }
    /// The instances' 4x4 model matrices, in the order of `meshes`.
    #[getter]
    fn transforms<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray2<f64>>> {
        self.items.iter().map(|(_, _, t)| matrix_to_array(py, t.matrix())).collect()
    }
    #[getter]
    fn lights(&self, py: Python<'_>) -> Vec<PyObject> {
        self.lights.iter().map(|l| l.clone_ref(py)).collect()
    }
    /// (centre, radius) of a sphere around every placed mesh (None for an empty scene).
    #[pyo3(name = "bounding_sphere")]
    fn py_bounding_sphere(&self) -> Option<((f32, f32, f32), f32)> {
        self.bounding_sphere().map(|(c, r)| (v3(c), r))
    }
    #[getter]
    fn ambient(&self) -> (f32, f32, f32) {
        v3(self.ambient)
    }
    #[getter]
    fn background(&self) -> (f32, f32, f32) {
        v3(self.background)
    }
    /// The environment as given (None: the background colour).
    #[getter]
    fn environment(&self, py: Python<'_>) -> Option<PyObject> {
        self.environment.as_ref().map(|(e, _)| e.clone_ref(py))
    }

    /// Render the scene to a Frame. The GIL is released while rendering, and
    /// Ctrl-C stops a long render within a fraction of a second.
    #[pyo3(signature = (camera, width, height, shading="phong", specular="blinn", local_viewer=None, two_sided=false, cull_back_faces=false, threads=None, linear=false, depth=false, ids=false, tolerance=1.0, error_bounds=false, dry_run=false, bary=false, normals=false, srgb=false, bit_depth=8, alpha=false, refraction="double", samples=1))]
    #[allow(clippy::too_many_arguments)]
    fn render(
        &self,
        py: Python<'_>,
        camera: &PyCamera,
        width: i64,
        height: i64,
        shading: &str,
        specular: &str,
        local_viewer: Option<bool>,
        two_sided: bool,
        cull_back_faces: bool,
        threads: Option<i64>,
        linear: bool,
        depth: bool,
        ids: bool,
        tolerance: f32,
        error_bounds: bool,
        dry_run: bool,
        bary: bool,
        normals: bool,
        srgb: bool,
        bit_depth: u32,
        alpha: bool,
        refraction: &str,
        samples: u32,
    ) -> PyResult<PyFrame> {
        if bit_depth != 8 && bit_depth != 16 {
            return Err(invalid(format!("bit_depth must be 8 or 16, got {bit_depth}")));
        }
        let dim = |v: i64| u32::try_from(v).map_err(|_| invalid(format!("image size {width}x{height} is invalid: sides must be positive")));
        let threads = threads.map(|t| usize::try_from(t).map_err(|_| invalid(format!("threads must be positive, got {t}")))).transpose()?;
        let settings = RenderSettings {
            width: dim(width)?,
            height: dim(height)?,
            shading: parse_shading(shading)?,
            specular: parse_specular(specular)?,
            local_viewer,
            two_sided,
            cull_back_faces,
            threads,
            linear,
            depth,
            ids,
            bary,
            normals,
            srgb,
            rgb16: bit_depth == 16,
            alpha,
            tolerance,
            error_bounds,
            dry_run,
            refraction: parse_refraction(refraction)?,
            isa: None,
            samples,
        };
        let scene = Scene {
            items: self.items.iter().map(|(m, mat, t)| SceneItem { mesh: m.get().0.clone(), material: mat.as_ref().map(|m| m.0.clone()), transform: *t }).collect(),
            lights: self.lights.iter().map(|l| light_of(l.bind(py))).collect::<PyResult<_>>()?,
            ambient: self.ambient,
            background: self.background,
            environment: self.environment.as_ref().map(|(_, e)| e.clone()),
        };
        let camera = camera.0;
        let frame = run_interruptibly(py, move |cancel| render(&scene, &camera, &settings, cancel))?;
        let (w, h) = (frame.width as usize, frame.height as usize);
        let image3 = |v| Array3::from_shape_vec((h, w, 3), v).expect("frame size").into_pyarray(py).unbind();
        Ok(PyFrame {
            rgb: Array3::from_shape_vec((h, w, 3), frame.rgb).expect("frame size").into_pyarray(py).unbind(),
            rgb16: frame.rgb16.map(|v| Array3::from_shape_vec((h, w, 3), v).expect("frame size").into_pyarray(py).unbind()),
            alpha: frame.alpha.map(|a| vec_to_array2(py, a, h, w).unbind()),
            bary: frame.bary.map(image3),
            normals: frame.normals.map(image3),
            linear: frame.linear.map(image3),
            depth: frame.depth.map(|d| vec_to_array2(py, d, h, w).unbind()),
            ids: frame.ids.map(|d| vec_to_array2(py, d, h, w).unbind()),
            error_bounds: frame.error_bounds.map(|b| {
                let n = b.len() / 2;
                vec_to_array2(py, b, n, 2).unbind()
            }),
            report: frame.report.iter().map(|r| report_dict(py, r)).collect::<PyResult<_>>()?,
        })
    }

    fn __repr__(&self) -> String {
        format!("Scene(meshes={}, lights={}, ambient={:?}, background={:?})", self.items.len(), self.lights.len(), v3(self.ambient), v3(self.background))
    }
}

/// Run `work` on its own thread with the GIL released, checking for signals
/// (Ctrl-C) every 50 ms; on one, cancel the work, wait for it, and raise.
/// A panic in the work becomes a RuntimeError, never a crash.
fn run_interruptibly<T: Send>(py: Python<'_>, work: impl FnOnce(&AtomicBool) -> crate::Result<T> + Send) -> PyResult<T> {
    let cancel = AtomicBool::new(false);
    std::thread::scope(|s| {
        let (tx, rx) = std::sync::mpsc::channel();
        let cancel = &cancel;
        s.spawn(move || {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(cancel)));
            let _ = tx.send(r);
        });
        let mut rx = rx;
        loop {
            // The receiver travels into the GIL-free closure and back (it is Send, not Sync).
            let (back, got) = py.allow_threads(move || {
                let got = rx.recv_timeout(Duration::from_millis(50));
                (rx, got)
            });
            rx = back;
            match got {
                Ok(Ok(r)) => return r.map_err(to_py),
                Ok(Err(_)) => return Err(PyRuntimeError::new_err("internal error: the renderer panicked")),
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(e) = py.check_signals() {
                        cancel.store(true, Ordering::Relaxed);
                        let _ = py.allow_threads(move || rx.recv());
                        return Err(e);
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => return Err(PyRuntimeError::new_err("internal error: the renderer stopped")),
            }
        }
    })
}

/// A rendered image: `rgb` (H, W, 3) uint8 with row 0 at the top; `linear`
/// (H, W, 3) float32 unclamped colour and `depth` (H, W) float32 view-space
/// depth (inf where empty), where asked for.
#[pyclass(name = "Frame", module = "raster", frozen)]
pub struct PyFrame {
    #[pyo3(get)]
    rgb: Py<PyArray3<u8>>,
    #[pyo3(get)]
    linear: Option<Py<PyArray3<f32>>>,
    #[pyo3(get)]
    depth: Option<Py<PyArray2<f32>>>,
    /// (H, W) int64: the scene index of the triangle drawn at each pixel (the
    /// meshes' triangles numbered in order), -1 where none; where asked for.
    #[pyo3(get)]
    ids: Option<Py<PyArray2<i64>>>,
    /// (H, W, 3) uint16 colour, `round(clamp(c, 0, 1) * 65535)` (sRGB-encoded
    /// with `srgb=True`); with `bit_depth=16`.
    #[pyo3(get)]
    rgb16: Option<Py<PyArray3<u16>>>,
    /// (H, W) uint8 coverage: 255 where a triangle is drawn, 0 elsewhere; with `alpha=True`.
    #[pyo3(get)]
    alpha: Option<Py<PyArray2<u8>>>,
    /// (H, W, 3) float32: the perspective-correct barycentric weights of the
    /// drawn triangle's vertices, in its index order (PyTorch3D's bary_coords),
    /// -1 where none; with `bary=True`.
    #[pyo3(get)]
    bary: Option<Py<PyArray3<f32>>>,
    /// (H, W, 3) float32 world-space unit surface normal (the vertex normals
    /// interpolated as Phong shading uses them), 0 where none; with `normals=True`.
    #[pyo3(get)]
    normals: Option<Py<PyArray3<f32>>>,
    /// (T, 2) float32: per scene triangle, the bounds on flat's and Gouraud's
    /// error against Phong in 8-bit levels (NaN where not drawn, inf where no
    /// bound can be given); where asked for. Asking makes auto bound, and
    /// choose for, every piece, also those under 16 pixels it otherwise draws
    /// in Phong unbounded.
    #[pyo3(get)]
    error_bounds: Option<Py<PyArray2<f32>>>,
    /// Per mesh, what the renderer decided: triangles drawn per mode (and of
    /// them `occluded`, found hidden and dropped before set-up), lights kept and culled.
    #[pyo3(get)]
    report: Vec<PyObject>,
}

fn report_dict(py: Python<'_>, r: &crate::frame::MeshReport) -> PyResult<PyObject> {
    let d = pyo3::types::PyDict::new(py);
    d.set_item("triangles", r.triangles)?;
    for (mode, n) in ShadingMode::CONCRETE.iter().zip(r.drawn) {
        d.set_item(mode.name(), n)?;
    }
    d.set_item("occluded", r.occluded)?;
    d.set_item("lights_kept", r.lights_kept.clone())?;
    d.set_item("lights_culled", r.lights_culled.clone())?;
    d.set_item("hidden_back_faces_culled", r.hidden_back_faces_culled)?;
    Ok(d.into_any().unbind())
}

#[pymethods]
impl PyFrame {
    #[getter]
    fn width(&self, py: Python<'_>) -> usize {
        self.rgb.bind(py).shape()[1]
    }
    #[getter]
    fn height(&self, py: Python<'_>) -> usize {
        self.rgb.bind(py).shape()[0]
    }
    /// `numpy.asarray(frame)` is the RGB image.
    #[pyo3(signature = (dtype=None, copy=None))]
    fn __array__<'py>(&self, py: Python<'py>, dtype: Option<Bound<'py, PyAny>>, copy: Option<bool>) -> PyResult<Bound<'py, PyAny>> {
        let arr = self.rgb.bind(py).clone().into_any();
        let arr = match dtype {
            Some(d) => arr.call_method1("astype", (d,))?,
            None if copy == Some(true) => arr.call_method0("copy")?,
            None => arr,
        };
        Ok(arr)
    }
    /// The image as rendered: `rgb16` where rendered with `bit_depth=16`, else
    /// `rgb`, with the coverage as a fourth (alpha) channel where rendered with `alpha=True`.
    fn image<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let np = py.import("numpy")?;
        let colour = match &self.rgb16 {
            Some(c) => c.bind(py).clone().into_any(),
            None => self.rgb.bind(py).clone().into_any(),
        };
        let Some(alpha) = &self.alpha else { return Ok(colour) };
        let alpha = alpha.bind(py).clone().into_any();
        let alpha = if self.rgb16.is_some() { alpha.call_method1("astype", ("uint16",))?.call_method1("__mul__", (257,))? } else { alpha };
        np.call_method1("dstack", ((colour, alpha),))
    }
    /// Write `image()` as a PNG file, atomically (no partial file on failure).
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        save_png(py, path, &self.image(py)?)
    }
    /// The image as PNG bytes: Jupyter shows a Frame as its image.
    fn _repr_png_<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
        let (w, h, layout, data) = png_pixels(&self.image(py)?)?;
        let png = py.allow_threads(|| encode_png(w, h, &data, layout)).map_err(to_py)?;
        Ok(pyo3::types::PyBytes::new(py, &png))
    }
    /// The RGB image as a PIL image (needs Pillow).
    fn to_pil<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let image = py.import("PIL.Image").map_err(|_| pyo3::exceptions::PyImportError::new_err("Frame.to_pil needs Pillow: pip install pillow"))?;
        image.call_method1("fromarray", (self.rgb.bind(py),))
    }
    fn __repr__(&self, py: Python<'_>) -> String {
        let py_bool = |b: bool| if b { "True" } else { "False" };
        format!("Frame(width={}, height={}, linear={}, depth={})", self.width(py), self.height(py), py_bool(self.linear.is_some()), py_bool(self.depth.is_some()))
    }
}

/// An image array's size, layout and bytes (16-bit samples in native order):
/// (H, W) grey or (H, W, C) with C = 1 to 4, uint8 or uint16.
fn png_pixels(image: &Bound<'_, PyAny>) -> PyResult<(u32, u32, Layout, Vec<u8>)> {
    let np = image.py().import("numpy")?;
    let image = np.call_method1("asarray", (image,))?;
    let shape: Vec<usize> = image.getattr("shape")?.extract()?;
    let dtype: String = image.getattr("dtype")?.str()?.extract()?;
    let (h, w, channels) = match shape[..] {
        [h, w] => (h, w, 1),
        [h, w, c] if (1..=4).contains(&c) => (h, w, c),
        _ => return Err(invalid(format!("an image to save must have shape (H, W) or (H, W, C) with C = 1 to 4, got {shape:?}"))),
    };
    let sixteen_bit = match dtype.as_str() {
        "uint8" => false,
        "uint16" => true,
        _ => return Err(PyTypeError::new_err(format!("an image to save must be uint8 or uint16, got {dtype}"))),
    };
    let data: Vec<u8> = np.call_method1("ascontiguousarray", (image,))?.call_method0("tobytes")?.extract()?;
    let (w, h) = (u32::try_from(w).map_err(|_| invalid("image too wide".into()))?, u32::try_from(h).map_err(|_| invalid("image too tall".into()))?);
    Ok((w, h, Layout { channels: channels as u8, sixteen_bit }, data))
}

fn save_png(py: Python<'_>, path: PathBuf, image: &Bound<'_, PyAny>) -> PyResult<()> {
    let (w, h, layout, data) = png_pixels(image)?;
    py.allow_threads(|| write_png(&path, w, h, &data, layout)).map_err(to_py)
}

/// Write an image array as a PNG file, atomically: (H, W) grey, or (H, W, C)
/// grey, grey and alpha, RGB or RGBA; uint8 or uint16 (a 16-bit PNG).
#[pyfunction]
#[pyo3(name = "write_png")]
fn py_write_png(py: Python<'_>, path: PathBuf, image: &Bound<'_, PyAny>) -> PyResult<()> {
    save_png(py, path, image)
}

/// Write (H, W, 3) uint8 frames as a looping animated GIF, `delay_ms` per frame, atomically.
#[pyfunction]
#[pyo3(signature = (path, frames, delay_ms=40))]
fn write_gif(py: Python<'_>, path: PathBuf, frames: Vec<Bound<'_, PyAny>>, delay_ms: u32) -> PyResult<()> {
    let mut size = None;
    let mut data = Vec::with_capacity(frames.len());
    for f in &frames {
        let (w, h, layout, bytes) = png_pixels(f)?;
        if layout != Layout::RGB8 || size.is_some_and(|s| s != (w, h)) {
            return Err(invalid("GIF frames must be (H, W, 3) uint8 arrays, all of one size".into()));
        }
        size = Some((w, h));
        data.push(bytes);
    }
    let (w, h) = size.ok_or_else(|| invalid("a GIF needs at least one frame".into()))?;
    py.allow_threads(|| encode_gif(w, h, &data, delay_ms).and_then(|gif| write_atomically(&path, &gif))).map_err(to_py)
}

/// Benchmark floor (benches/bench_render.py): seconds each of `repeats`
/// full-screen shading passes took, SPEC.md's lighting with the renderer's
/// code over precomputed positions and normals of a sphere filling a
/// `width` x `height` frame, the default material, a global ambient of 0.2,
/// one white point light at `light` and a local viewer at `eye`.
#[pyfunction]
#[pyo3(signature = (width, height, light, eye, threads=None, repeats=7))]
fn _time_shading_floor(py: Python<'_>, width: usize, height: usize, light: [f32; 3], eye: [f32; 3], threads: Option<usize>, repeats: usize) -> PyResult<Vec<f64>> {
    crate::render::check_size(width as u32, height as u32).map_err(to_py)?;
    let white = LightColours { ambient: Vec3::ZERO, diffuse: Vec3::ONE, specular: Vec3::ONE };
    let point = Light::point(Vec3::from(light), Attenuation::NONE, None, white).map_err(invalid)?;
    let lights = crate::lighting::Lights { global_ambient: Vec3::splat(0.2), lights: vec![point] };
    let viewer = crate::lighting::Viewer::Local(Vec3::from(eye));
    py.allow_threads(|| {
        let inputs = crate::floor::ShadeInputs::sphere(width, height);
        crate::floor::time_shading(&inputs, &Material::default(), &lights, SpecularModel::Blinn, viewer, threads, repeats)
    })
    .map_err(to_py)
}

/// For benchmarks and tests: the instruction set the hot loops run in
/// (isa.rs, detected once; `RASTER_SIMD` caps it): "baseline", "avx2" or "avx512".
#[pyfunction]
fn _instruction_set() -> &'static str {
    match crate::isa::Isa::detect() {
        crate::isa::Isa::Baseline => "baseline",
        crate::isa::Isa::Avx2 => "avx2",
        crate::isa::Isa::Avx512 => "avx512",
    }
}

#[pymodule]
fn _raster(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMaterial>()?;
    m.add_class::<PyLight>()?;
    m.add_class::<PyDirectionalLight>()?;
    m.add_class::<PyPointLight>()?;
    m.add_class::<PySpotLight>()?;
    m.add_class::<PyMesh>()?;
    m.add_class::<PyCamera>()?;
    m.add_class::<PyScene>()?;
    m.add_class::<PyFrame>()?;
    m.add_function(wrap_pyfunction!(py_write_png, m)?)?;
    m.add_function(wrap_pyfunction!(write_gif, m)?)?;
    m.add_function(wrap_pyfunction!(_time_shading_floor, m)?)?;
    m.add_function(wrap_pyfunction!(_instruction_set, m)?)?;
    m.add("ObjError", m.py().get_type::<ObjError>())?;
    m.add("IOR_PRESETS", refraction::PRESETS.into_iter().collect::<std::collections::HashMap<_, _>>())?;
    Ok(())
}
