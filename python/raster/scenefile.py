"""Scene files: a whole render described in TOML (``raster scene.toml -o
out.png``, or :func:`load` then :meth:`SceneFile.render`).

The format (README.md 'Scene files' has it with an example)::

    [render]      size, shading, specular, tolerance, local_viewer, two_sided, cull,
                  background, ambient, srgb, bit_depth, alpha, samples, threads
    [camera]      eye, target, up, fov, near, far, orthographic, height, direction
                  | view, projection  | fx, fy, cx, cy, extrinsics
    [[mesh]]      file | shape (sphere, torus, cube, plane) with its parameters;
                  crease; translate, rotate, scale | matrix; [mesh.material]
    [[light]]     type (directional, point, spot) and its parameters

Unknown keys and values of the wrong type are errors naming the file, the
table and the key. Paths are relative to the scene file's folder. Meshes
that name the same file or shape are loaded once and drawn as instances.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Union

import numpy as np

from ._raster import Camera, DirectionalLight, Frame, Light, Material, Mesh, PointLight, SpotLight
from . import transform
from .framing import camera_for, key_light
from .scene import Scene


class SceneFileError(ValueError):
    """A scene file that cannot be read or does not follow the format; names the file and key."""


def _toml():
    """The TOML reader: the standard library's from Python 3.11, else tomli where installed."""
    if sys.version_info >= (3, 11):
        import tomllib

        return tomllib
    try:
        import tomli

        return tomli
    except ImportError:
        raise SceneFileError("reading scene files needs Python 3.11 or newer, or the tomli package (pip install tomli)") from None


# ---------------------------------------------------------------- value checks: each returns the value or raises TypeError(expected)


def number(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise TypeError("a finite number")
    return float(v)


def of_type(kind: type, expected: str) -> Callable[[Any], Any]:
    """A check that the value is a ``kind`` (TOML's booleans are not integers here)."""

    def check(v: Any) -> Any:
        if not isinstance(v, kind) or (kind is not bool and isinstance(v, bool)):
            raise TypeError(expected)
        return v

    return check


integer = of_type(int, "an integer")
boolean = of_type(bool, "true or false")
string = of_type(str, "a string")
table = of_type(dict, "a table")


def numbers(n: int) -> Callable[[Any], tuple]:
    def check(v: Any) -> tuple:
        if not isinstance(v, list) or len(v) != n:
            raise TypeError(f"a list of {n} numbers")
        try:
            return tuple(number(x) for x in v)
        except TypeError:
            raise TypeError(f"a list of {n} numbers") from None

    return check


vec3 = numbers(3)


def one_or_three(v: Any) -> Union[float, tuple]:
    try:
        return number(v)
    except TypeError:
        try:
            return vec3(v)
        except TypeError:
            raise TypeError("a number or a list of 3 numbers") from None


colour = one_or_three


def matrix4(v: Any) -> np.ndarray:
    if not isinstance(v, list) or len(v) != 4:
        raise TypeError("4 rows of 4 numbers")
    try:
        return np.array([numbers(4)(row) for row in v], dtype=np.float64)
    except TypeError:
        raise TypeError("4 rows of 4 numbers") from None


def size(v: Any) -> tuple:
    if not isinstance(v, list) or len(v) != 2 or not all(isinstance(x, int) and not isinstance(x, bool) and x > 0 for x in v):
        raise TypeError("[width, height], two positive integers")
    return tuple(v)


def one_of(*choices: str) -> Callable[[Any], str]:
    def check(v: Any) -> str:
        if v not in choices:
            raise TypeError(" or ".join(repr(c) for c in choices))
        return v

    return check


def tables(v: Any) -> list:
    if not isinstance(v, list) or not all(isinstance(t, dict) for t in v):
        raise TypeError("an array of tables ([[...]] entries)")
    return v


# ---------------------------------------------------------------- the tables

RENDER = {
    "size": size,
    "shading": one_of("flat", "gouraud", "phong", "auto"),
    "specular": one_of("blinn", "phong"),
    "tolerance": number,
    "local_viewer": boolean,
    "two_sided": boolean,
    "cull": boolean,
    "background": colour,
    "ambient": colour,
    "srgb": boolean,
    "bit_depth": one_of(8, 16),
    "alpha": boolean,
    "samples": one_of(1, 4, 9, 16),
    "threads": integer,
}
CAMERA = {
    "eye": vec3,
    "target": vec3,
    "up": vec3,
    "fov": number,
    "near": number,
    "far": number,
    "orthographic": boolean,
    "height": number,
    "direction": vec3,
    "view": matrix4,
    "projection": matrix4,
    "fx": number,
    "fy": number,
    "cx": number,
    "cy": number,
    "extrinsics": matrix4,
}
MATERIAL = {"kd": colour, "ka": colour, "ks": colour, "ke": colour, "shininess": number, "name": string}
SHAPES: dict[str, tuple[Callable[..., Mesh], dict]] = {
    "sphere": (Mesh.uv_sphere, {"radius": number, "segments": integer, "rings": integer}),
    "torus": (Mesh.torus, {"major": number, "minor": number, "major_segments": integer, "minor_segments": integer}),
    "cube": (Mesh.cube, {"size": number}),
    "plane": (Mesh.plane, {"size": number, "divisions": integer}),
}
MESH = {
    "file": string,
    "shape": one_of(*SHAPES),
    "crease": number,
    "translate": vec3,
    "rotate": numbers(4),
    "scale": one_or_three,
    "matrix": matrix4,
    "material": table,
}
LIGHT_COMMON = {"type": one_of("directional", "point", "spot"), "diffuse": colour, "specular": colour, "ambient": colour}
LIGHTS = {
    "directional": (DirectionalLight, {"direction": vec3}),
    "point": (PointLight, {"position": vec3, "attenuation": vec3, "range": number}),
    "spot": (
        SpotLight,
        {"position": vec3, "direction": vec3, "inner": number, "outer": number, "falloff": number, "attenuation": vec3, "range": number},
    ),
}
TOP = {"render": table, "camera": table, "mesh": tables, "light": tables}


@dataclass
class SceneFile:
    """A loaded scene file: the scene, its camera and the render's settings."""

    path: Path
    scene: Scene
    camera: Camera
    width: int
    height: int
    options: dict = field(default_factory=dict)

    def render(self, **overrides: Any) -> Frame:
        """Render as the file says; keyword arguments add to or replace its settings."""
        return self.scene.render(self.camera, self.width, self.height, **{**self.options, **overrides})


class _Reader:
    def __init__(self, path: Path):
        self.path = path

    def error(self, where: str, message: str) -> SceneFileError:
        return SceneFileError(f"{self.path}: {where}: {message}")

    def check(self, data: dict, schema: dict, where: str) -> dict:
        """The table's values checked against ``schema``: unknown keys and wrong types are errors."""
        out = {}
        for key, value in data.items():
            if key not in schema:
                raise self.error(where, f"unknown key {key!r} (expected one of {', '.join(schema)})")
            try:
                out[key] = schema[key](value)
            except TypeError as e:
                raise self.error(where, f"{key} must be {e}, got {value!r}") from None
        return out

    def require(self, data: dict, keys: tuple, where: str) -> None:
        for key in keys:
            if key not in data:
                raise self.error(where, f"missing key {key!r}")

    def values(self, where: str, call: Callable[..., Any], **kwargs: Any) -> Any:
        """``call(**kwargs)`` with its errors (a bad value, a missing mesh file) named by the table."""
        try:
            return call(**kwargs)
        except FileNotFoundError as e:
            raise self.error(where, f"{e.filename}: no such file" if e.filename else str(e)) from None
        except (ValueError, TypeError, OSError) as e:
            raise self.error(where, str(e)) from None


def _model_matrix(m: dict) -> Optional[np.ndarray]:
    """translate @ rotate @ scale (scale first, as Blender's location,
    rotation and scale compose), or the given matrix."""
    if "matrix" in m:
        return m["matrix"]
    if not any(k in m for k in ("translate", "rotate", "scale")):
        return None
    r = m.get("rotate")
    return (
        transform.translate(m.get("translate", (0.0, 0.0, 0.0)))
        @ (transform.rotate(r[0], r[1:]) if r else np.eye(4))
        @ transform.scale(m.get("scale", 1.0))
    )


def load(path: Union[str, Path]) -> SceneFile:
    """Read a scene file; SceneFileError (a ValueError) names the file and
    key of anything wrong, FileNotFoundError a missing scene or mesh file."""
    path = Path(path)
    toml = _toml()
    try:
        with open(path, "rb") as f:
            data = toml.load(f)
    except toml.TOMLDecodeError as e:
        raise SceneFileError(f"{path}: not valid TOML: {e}") from None
    r = _Reader(path)
    top = r.check(data, TOP, "the file")
    settings = r.check(top.get("render", {}), RENDER, "[render]")
    width, height = settings.pop("size", (1024, 1024))
    scene = Scene(ambient=settings.pop("ambient", 0.2), background=settings.pop("background", 0.0))
    if "cull" in settings:
        settings["cull_back_faces"] = settings.pop("cull")

    meshes: dict[tuple, Mesh] = {}
    entries = top.get("mesh", [])
    if not entries:
        raise r.error("the file", "no [[mesh]] to draw")
    for i, entry in enumerate(entries, 1):
        where = f"[[mesh]] {i}"
        shape_keys = SHAPES[entry["shape"]][1] if isinstance(entry.get("shape"), str) and entry["shape"] in SHAPES else {}
        m = r.check(entry, {**MESH, **shape_keys}, where)
        if ("file" in m) == ("shape" in m):
            raise r.error(where, "give either file or shape")
        if "matrix" in m and any(k in m for k in ("translate", "rotate", "scale")):
            raise r.error(where, "give either matrix or translate/rotate/scale")
        params = {k: m[k] for k in shape_keys if k in m}
        if "file" in m:
            file = (path.parent / m["file"]).resolve()
            key: tuple = ("file", str(file), m.get("crease"))
            if key not in meshes:
                meshes[key] = r.values(where, Mesh.from_file, path=file, crease_angle=m.get("crease"))
        else:
            key = ("shape", m["shape"], tuple(sorted(params.items())))
            if key not in meshes:
                meshes[key] = r.values(where, SHAPES[m["shape"]][0], **params)
        material = None
        if "material" in m:
            material = r.values(f"{where} material", Material, **r.check(m["material"], MATERIAL, f"{where} material"))
        r.values(where, scene.add, mesh=meshes[key], material=material, transform=r.values(where, _model_matrix, m=m))

    camera = _camera(r, r.check(top.get("camera", {}), CAMERA, "[camera]"), scene, width, height)
    lights = top.get("light", [])
    for i, entry in enumerate(lights, 1):
        where = f"[[light]] {i}"
        kind = r.check({"type": entry.get("type")}, {"type": LIGHT_COMMON["type"]}, where)["type"]
        make, own = LIGHTS[kind]
        values = r.check(entry, {**LIGHT_COMMON, **own}, where)
        values.pop("type")
        scene.add_light(r.values(where, make, **values))
    if not lights:
        scene.add_light(key_light(camera))
    return SceneFile(path, scene, camera, width, height, settings)


def _camera(r: _Reader, c: dict, scene: Scene, width: int, height: int) -> Camera:
    """The [camera] table as a Camera: matrices, intrinsics, or framed (camera_for)."""
    groups = {"matrices": ("view", "projection"), "intrinsics": ("fx", "fy", "cx", "cy", "extrinsics")}
    used = [name for name, keys in groups.items() if any(k in c for k in keys)]
    framing = [k for k in c if not any(k in keys for keys in groups.values())]
    if len(used) > 1 or (used and framing):
        raise r.error("[camera]", "give one of: view and projection; fx, fy, cx, cy (and extrinsics); or eye, target, fov and the like")
    if used == ["matrices"]:
        r.require(c, ("view", "projection"), "[camera]")
        return r.values("[camera]", Camera.from_matrices, view=c["view"], projection=c["projection"])
    if used == ["intrinsics"]:
        r.require(c, ("fx", "fy", "cx", "cy"), "[camera]")
        return r.values("[camera]", Camera.from_intrinsics, width=width, height=height, **c)
    near_far = {k: c.pop(k) for k in ("near", "far") if k in c}
    height_ortho = c.pop("height", None)
    camera = r.values(
        "[camera]",
        camera_for,
        target=scene,
        aspect=width / height,
        fov=c.get("fov", 45.0),
        orthographic=c.get("orthographic", False),
        eye=c.get("eye"),
        look_at=c.get("target"),
        up=c.get("up"),
        direction=c.get("direction"),
    )
    if near_far or height_ortho is not None:
        return r.values(
            "[camera]",
            Camera,
            eye=camera.eye,
            target=camera.target,
            up=camera.up,
            fov=c.get("fov", 45.0),
            near=near_far.get("near", camera.near),
            far=near_far.get("far", camera.far),
            orthographic=camera.is_orthographic,
            height=height_ortho if height_ortho is not None else (camera.height or 2.0),
        )
    return camera
