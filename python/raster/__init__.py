"""raster: a CPU scanline triangle rasteriser with flat, Gouraud and Phong shading.

Meshes (from OBJ files, NumPy arrays or procedural shapes), materials,
lights and cameras go into a :class:`Scene`, whose :meth:`Scene.render`
returns a :class:`Frame` of NumPy arrays. No GPU, display or system GL is
needed. The equations are those of SPEC.md; ``raster.reference`` is a NumPy
implementation of the same pipeline, for checking.

>>> import raster
>>> scene = raster.Scene(lights=[raster.PointLight((2, 3, 4))])
>>> scene.add(raster.Mesh.uv_sphere(), raster.Material(kd=(0.8, 0.2, 0.2)))
>>> frame = scene.render(raster.Camera.fit(scene), 64, 64)
>>> frame.rgb.shape
(64, 64, 3)
"""

from ._raster import (
    IOR_PRESETS,
    Camera,
    DirectionalLight,
    Frame,
    Light,
    Material,
    Mesh,
    ObjError,
    PointLight,
    SpotLight,
    write_gif,
    write_png,
)
from . import transform
from .scene import Scene


__version__ = "0.1.0"

__all__ = [
    "IOR_PRESETS",
    "Camera",
    "DirectionalLight",
    "Frame",
    "Light",
    "Material",
    "Mesh",
    "ObjError",
    "PointLight",
    "Scene",
    "SpotLight",
    "transform",
    "write_gif",
    "write_png",
]
