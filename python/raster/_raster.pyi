"""Type stubs for the compiled core, ``raster._raster``."""

from os import PathLike
from pathlib import Path
from typing import Any, Literal, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

Colour = Union[float, Sequence[float]]
Vec3 = Sequence[float]
StrPath = Union[str, "PathLike[str]"]

class ObjError(ValueError):
    """A malformed OBJ file, or one with nothing to draw; names the file and line."""

class Material:
    """Reflectances for SPEC.md's lighting; ``ka`` defaults to ``kd``.

    ``texture``: a PNG or JPEG whose bilinear sample, at the mesh's texture coordinates (OBJ's
    convention, v = 0 at the image's bottom), multiplies ``kd`` and ``ka`` per pixel; texels are
    linear as stored (value / 255, no sRGB decoding). ``wrap``: ``"repeat"`` outside [0, 1] or
    ``"clamp"`` to the edge texels. A file that cannot be read is a warning, and the material is
    drawn with its ``kd`` alone. The texture is sampled per pixel in every shading mode.
    """

    def __init__(
        self,
        kd: Colour = 0.8,
        ka: Optional[Colour] = None,
        ks: Colour = 0.25,
        ke: Colour = 0.0,
        shininess: float = 32.0,
        name: str = "material",
        texture: Optional[StrPath] = None,
        wrap: Literal["repeat", "clamp"] = "repeat",
    ) -> None: ...
    @property
    def texture(self) -> Optional[Path]:
        """The texture's file, or None."""
    @property
    def wrap(self) -> Optional[Literal["repeat", "clamp"]]:
        """The texture's wrap mode, or None without a texture."""
    @property
    def ka(self) -> tuple[float, float, float]: ...
    @property
    def kd(self) -> tuple[float, float, float]: ...
    @property
    def ks(self) -> tuple[float, float, float]: ...
    @property
    def ke(self) -> tuple[float, float, float]: ...
    @property
    def shininess(self) -> float: ...
    @property
    def name(self) -> str: ...
    @staticmethod
    def glass(
        ior: Union[float, Sequence[float], Literal["air", "water", "crown", "heavy_crown"]] = "crown",
        absorption: Colour = 0.0,
        cauchy: Optional[tuple[float, float]] = None,
        fresnel: Literal["exact", "schlick"] = "exact",
        name: str = "glass",
    ) -> Material:
        """A transparent material (SPEC.md 'Refraction'), drawn by the refraction passes, not lit.

        ``ior``: the index of refraction, one number, one per channel (r, g, b) for
        dispersion, or a preset of ``IOR_PRESETS`` (air 1.00029, water 1.33, crown
        1.52, heavy_crown 1.65). ``cauchy=(A, B)`` instead: ``n = A + B / lambda^2``
        at 0.65, 0.55 and 0.45 um (B >= 0, in um^2). ``absorption``: beta per channel,
        per unit of scene distance (transmittance ``exp(-beta d)``). ``fresnel``: the
        exact equations for unpolarised light, or Schlick's approximation. Raises
        ValueError for an index <= 0, a negative absorption or anything non-finite."""
    @property
    def transparent(self) -> bool:
        """Whether the material is transparent (made by ``glass`` or an MTL with d < 1, Tr > 0 or illum 4/6/7)."""
    @property
    def ior(self) -> Optional[tuple[float, float, float]]:
        """The index of refraction per channel; None for an opaque material."""
    @property
    def absorption(self) -> Optional[tuple[float, float, float]]:
        """Beta per channel, per unit of scene distance; None for an opaque material."""
    @property
    def fresnel(self) -> Optional[Literal["exact", "schlick"]]:
        """The Fresnel model; None for an opaque material."""

IOR_PRESETS: dict[str, float]
"""The indices of refraction SPEC.md quotes: air, water, crown, heavy_crown."""

class Light:
    """The base of the three light types: each light's own ambient, diffuse and specular colours."""

    @property
    def diffuse(self) -> tuple[float, float, float]: ...
    @property
    def specular(self) -> tuple[float, float, float]: ...
    @property
    def ambient(self) -> tuple[float, float, float]: ...

class DirectionalLight(Light):
    """A light infinitely far away, travelling along ``direction``."""

    def __init__(
        self,
        direction: Vec3,
        diffuse: Colour = 1.0,
        specular: Optional[Colour] = None,
        ambient: Colour = 0.0,
    ) -> None: ...
    @property
    def direction(self) -> tuple[float, float, float]: ...

class PointLight(Light):
    """A point light, attenuated by ``1 / (c + l d + q d^2)``, zero beyond ``range``."""

    def __init__(
        self,
        position: Vec3,
        diffuse: Colour = 1.0,
        specular: Optional[Colour] = None,
        ambient: Colour = 0.0,
        attenuation: tuple[float, float, float] = (1.0, 0.0, 0.0),
        range: Optional[float] = None,
    ) -> None: ...
    @property
    def position(self) -> tuple[float, float, float]: ...
    @property
    def attenuation(self) -> tuple[float, float, float]: ...
    @property
    def range(self) -> Optional[float]: ...

class SpotLight(Light):
    """Direct3D's spot light: full cone angles ``inner <= outer`` in degrees, ``falloff`` power."""

    def __init__(
        self,
        position: Vec3,
        direction: Vec3,
        inner: float = 30.0,
        outer: float = 45.0,
        falloff: float = 1.0,
        diffuse: Colour = 1.0,
        specular: Optional[Colour] = None,
        ambient: Colour = 0.0,
        attenuation: tuple[float, float, float] = (1.0, 0.0, 0.0),
        range: Optional[float] = None,
    ) -> None: ...
    @property
    def position(self) -> tuple[float, float, float]: ...
    @property
    def direction(self) -> tuple[float, float, float]: ...
    @property
    def inner(self) -> float: ...
    @property
    def outer(self) -> float: ...
    @property
    def falloff(self) -> float: ...
    @property
    def attenuation(self) -> tuple[float, float, float]: ...
    @property
    def range(self) -> Optional[float]: ...

class Mesh:
    """A triangle mesh; normals are averaged (angle-weighted, over shared positions) if not given.

    ``colors`` (N, 3), linear RGB, finite and non-negative: per-vertex colours that multiply the
    material's ``kd`` and ``ka`` (not ``ks`` or ``ke``), as Blender and MeshLab use them;
    interpolated per pixel for Phong, lit at the vertices for Gouraud, averaged at the centroid
    for flat. OBJ files give them as ``v x y z r g b``. ``uvs`` (N, 2): texture coordinates for a
    material's texture (OBJ ``vt``).
    """

    def __init__(
        self,
        positions: npt.ArrayLike,
        indices: npt.ArrayLike,
        normals: Optional[npt.ArrayLike] = None,
        crease_angle: Optional[float] = None,
        colors: Optional[npt.ArrayLike] = None,
        uvs: Optional[npt.ArrayLike] = None,
    ) -> None: ...
    @staticmethod
    def from_obj(path: StrPath, crease_angle: Optional[float] = None, allow_outside_paths: bool = False) -> Mesh: ...
    @staticmethod
    def from_file(path: StrPath, crease_angle: Optional[float] = None, allow_outside_paths: bool = False) -> Mesh: ...
    @staticmethod
    def from_trimesh(mesh: object, crease_angle: Optional[float] = None) -> Mesh:
        """From ``vertices`` and ``faces``; ``visual.vertex_colors / 255`` (RGB) where ``visual.kind == "vertex"``."""
    @staticmethod
    def uv_sphere(radius: float = 1.0, segments: int = 64, rings: int = 32) -> Mesh: ...
    @staticmethod
    def torus(major: float = 1.0, minor: float = 0.3, major_segments: int = 64, minor_segments: int = 32) -> Mesh: ...
    @staticmethod
    def cube(size: float = 1.0) -> Mesh: ...
    @staticmethod
    def plane(size: float = 1.0, divisions: int = 1) -> Mesh: ...
    @property
    def positions(self) -> npt.NDArray[np.float32]: ...
    @property
    def indices(self) -> npt.NDArray[np.uint32]: ...
    @property
    def normals(self) -> Optional[npt.NDArray[np.float32]]: ...
    @property
    def colors(self) -> Optional[npt.NDArray[np.float32]]:
        """The vertex colours (N, 3), or None."""
    @property
    def uvs(self) -> Optional[npt.NDArray[np.float32]]:
        """The texture coordinates (N, 2) (OBJ ``vt``; ``uvs=`` given), or None."""
    @property
    def vertex_normals(self) -> npt.NDArray[np.float32]: ...
    @property
    def material_ids(self) -> npt.NDArray[np.uint32]: ...
    @property
    def materials(self) -> list[Material]: ...
    @property
    def crease_angle(self) -> Optional[float]: ...
    @property
    def num_vertices(self) -> int: ...
    @property
    def num_triangles(self) -> int: ...
    def bounds(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]: ...
    def bounding_sphere(self) -> tuple[tuple[float, float, float], float]: ...

class Camera:
    """A look-at camera, perspective (``fov`` degrees, vertical) or orthographic (``height``)."""

    def __init__(
        self,
        eye: Vec3 = (0.0, 0.0, 5.0),
        target: Vec3 = (0.0, 0.0, 0.0),
        up: Vec3 = (0.0, 1.0, 0.0),
        fov: float = 45.0,
        near: float = 0.1,
        far: float = 100.0,
        orthographic: bool = False,
        height: float = 2.0,
    ) -> None: ...
    @staticmethod
    def perspective(
        eye: Vec3, target: Vec3 = (0.0, 0.0, 0.0), up: Vec3 = (0.0, 1.0, 0.0), fov: float = 45.0, near: float = 0.1, far: float = 100.0
    ) -> Camera: ...
    @staticmethod
    def orthographic(
        eye: Vec3, target: Vec3 = (0.0, 0.0, 0.0), up: Vec3 = (0.0, 1.0, 0.0), height: float = 2.0, near: float = 0.0, far: float = 100.0
    ) -> Camera: ...
    @staticmethod
    def fit(
        target: Union[Mesh, Scene],
        direction: Optional[Vec3] = None,
        fov: float = 45.0,
        orthographic: bool = False,
        aspect: float = 1.0,
        margin: float = 1.05,
    ) -> Camera: ...
    @staticmethod
    def from_matrices(view: npt.ArrayLike, projection: npt.ArrayLike) -> Camera: ...
    @staticmethod
    def from_intrinsics(
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        width: float,
        height: float,
        near: float = 0.1,
        far: float = 100.0,
        extrinsics: Optional[npt.ArrayLike] = None,
    ) -> Camera: ...
    def look_at(self, eye: Vec3, target: Vec3 = (0.0, 0.0, 0.0), up: Optional[Vec3] = None) -> Camera: ...
    @property
    def eye(self) -> tuple[float, float, float]: ...
    @property
    def target(self) -> tuple[float, float, float]: ...
    @property
    def up(self) -> tuple[float, float, float]: ...
    @property
    def near(self) -> float: ...
    @property
    def far(self) -> float: ...
    @property
    def is_orthographic(self) -> bool: ...
    @property
    def fov(self) -> Optional[float]: ...
    @property
    def height(self) -> Optional[float]: ...
    def view_matrix(self) -> npt.NDArray[np.float64]: ...
    def projection_matrix(self, aspect: float = 1.0) -> npt.NDArray[np.float64]: ...

class Scene:
    """Meshes with materials, lights, a global ambient light and a background colour."""

    def __init__(
        self, lights: Sequence[Light] = ..., ambient: Colour = 0.2, background: Colour = 0.0, environment: Union[None, Colour, StrPath] = None
    ) -> None:
        """``environment`` is what reflected and refracted rays of transparent meshes see: a
        colour, ``"sky"`` or ``"checker"`` (procedural), or the path of an equirectangular
        PNG (texels as given, linear); None: the background colour. A PNG that cannot be read
        raises FileNotFoundError or OSError naming the file."""
    def add(self, mesh: Mesh, material: Optional[Material] = None, transform: Optional[npt.ArrayLike] = None) -> None: ...
    def add_light(self, light: Light) -> None: ...
    @property
    def meshes(self) -> list[tuple[Mesh, Optional[Material]]]: ...
    @property
    def transforms(self) -> list[npt.NDArray[np.float64]]: ...
    def bounding_sphere(self) -> Optional[tuple[tuple[float, float, float], float]]: ...
    @property
    def lights(self) -> list[Light]: ...
    @property
    def ambient(self) -> tuple[float, float, float]: ...
    @property
    def background(self) -> tuple[float, float, float]: ...
    @property
    def environment(self) -> Union[None, Colour, StrPath]:
        """The environment as given to the constructor."""
    def render(
        self,
        camera: Camera,
        width: int,
        height: int,
        shading: Literal["flat", "gouraud", "phong", "auto"] = "phong",
        specular: Literal["blinn", "phong"] = "blinn",
        local_viewer: Optional[bool] = None,
        two_sided: bool = False,
        cull_back_faces: bool = False,
        threads: Optional[int] = None,
        linear: bool = False,
        depth: bool = False,
        ids: bool = False,
        tolerance: float = 1.0,
        error_bounds: bool = False,
        dry_run: bool = False,
        bary: bool = False,
        normals: bool = False,
        srgb: bool = False,
        bit_depth: Literal[8, 16] = 8,
        alpha: bool = False,
        refraction: Literal["none", "single", "double"] = "double",
        samples: int = 1,
    ) -> Frame:
        """``refraction``: how transparent meshes bend rays: at entry and exit (the default),
        at the entry surface only, or not at all (docs/refraction.md). ``depth`` and ``ids``
        report the opaque surfaces; transparent ones are drawn over ``rgb`` and ``linear``.
        ``samples``: sub-samples per pixel (1, 4, 9 or 16), averaged. ``threads``: the
        render pool's size, by default the CPUs the process may use (fewer under a CPU
        quota); a pool with a thread for every CPU the process may run on binds each
        worker to one (``RASTER_BIND_THREADS=0`` leaves them free)."""

class Frame:
    """A rendered image; ``np.asarray(frame)`` is ``frame.rgb``."""

    @property
    def rgb(self) -> npt.NDArray[np.uint8]: ...
    @property
    def linear(self) -> Optional[npt.NDArray[np.float32]]: ...
    @property
    def depth(self) -> Optional[npt.NDArray[np.float32]]: ...
    @property
    def ids(self) -> Optional[npt.NDArray[np.int64]]: ...
    @property
    def rgb16(self) -> Optional[npt.NDArray[np.uint16]]: ...
    @property
    def alpha(self) -> Optional[npt.NDArray[np.uint8]]: ...
    @property
    def bary(self) -> Optional[npt.NDArray[np.float32]]: ...
    @property
    def normals(self) -> Optional[npt.NDArray[np.float32]]: ...
    @property
    def error_bounds(self) -> Optional[npt.NDArray[np.float32]]: ...
    @property
    def report(self) -> list[dict[str, Any]]: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    def __array__(self, dtype: object = None, copy: Optional[bool] = None) -> npt.NDArray[np.uint8]: ...
    def image(self) -> npt.NDArray[Any]: ...
    def save(self, path: StrPath) -> None: ...
    def _repr_png_(self) -> bytes: ...
    def to_pil(self) -> Any: ...

def write_png(path: StrPath, image: npt.ArrayLike) -> None: ...
def write_gif(path: StrPath, frames: Sequence[npt.NDArray[np.uint8]], delay_ms: int = 40) -> None: ...
