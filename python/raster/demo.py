"""The built-in demo scene: procedural meshes only, no file needed.

A coarse sphere, a torus and a cube on a floor, under a warm point light, a
cool directional fill and a spot, rendered once per shading mode and set side
by side (flat | gouraud | phong), so the facets, the Mach bands and the lost
highlights of the cheaper modes can be seen next to Phong.

The refraction demo (``render_refraction_demo``): a glass sphere and a
water-like slab over a checkered floor under a procedural sky, drawn with
the transparent passes of SPEC.md 'Refraction' (docs/refraction.md).
"""

from __future__ import annotations

import numpy as np

from ._raster import Camera, DirectionalLight, Material, Mesh, PointLight, SpotLight
from .scene import Scene

SHADING_MODES = ("flat", "gouraud", "phong")


def demo_scene() -> Scene:
    """The demo's scene: three shiny objects on a matte floor."""
    scene = Scene(ambient=0.15, background=(0.08, 0.09, 0.12))
    scene.add_light(PointLight((3.0, 4.0, 4.0), diffuse=(1.0, 0.92, 0.8), attenuation=(1.0, 0.02, 0.005)))
    scene.add_light(DirectionalLight((0.6, -0.3, -1.0), diffuse=(0.15, 0.2, 0.3), specular=0.0))
    scene.add_light(SpotLight((-2.5, 4.0, 1.5), (0.5, -1.0, -0.3), inner=20.0, outer=35.0, falloff=1.0, diffuse=(0.4, 0.5, 0.9)))
    # The sphere is coarse on purpose: flat shading shows its facets, Gouraud its Mach bands.
    scene.add(Mesh.uv_sphere(0.9, 20, 10), Material(kd=(0.85, 0.25, 0.2), ks=0.6, shininess=60.0))
    torus = Mesh.torus(0.75, 0.28, 40, 16)
    positions = torus.positions + np.array([2.0, 0.0, -0.6], dtype=np.float32)
    scene.add(Mesh(positions, torus.indices, torus.normals), Material(kd=(0.2, 0.6, 0.85), ks=0.8, shininess=120.0))
    cube = Mesh.cube(1.1)
    positions = cube.positions + np.array([-2.1, -0.35, -0.4], dtype=np.float32)
    scene.add(Mesh(positions, cube.indices, cube.normals), Material(kd=(0.9, 0.8, 0.3), ks=0.3, shininess=20.0))
    floor = Mesh.plane(12.0, 24)
    scene.add(Mesh(floor.positions - np.array([0.0, 0.9, 0.0], dtype=np.float32), floor.indices, floor.normals), Material(kd=0.6, ks=0.0))
    return scene


def demo_camera() -> Camera:
    """The demo's camera, a little above the objects."""
    return Camera.perspective((0.0, 2.4, 8.2), (0.0, -0.2, -0.4), fov=40.0, near=0.5, far=40.0)


def checker_floor(size: float, squares: int, y: float) -> tuple[Mesh, Mesh]:
    """A horizontal checkerboard at height ``y``: its light and its dark squares, as two meshes."""
    step = size / squares
    cells: tuple[list, list] = ([], [])
    for i in range(squares):
        for j in range(squares):
            x0, z0 = -size / 2 + i * step, -size / 2 + j * step
            # Counter-clockwise seen from above (+y): the squares face up.
            cells[(i + j) % 2].append([(x0, y, z0), (x0, y, z0 + step), (x0 + step, y, z0 + step), (x0 + step, y, z0)])
    meshes = []
    for quads in cells:
        positions = np.array(quads, dtype=np.float32).reshape(-1, 3)
        base = 4 * np.arange(len(quads), dtype=np.uint32)[:, None]
        indices = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
        meshes.append(Mesh(positions, indices))
    return meshes[0], meshes[1]


def refraction_scene() -> Scene:
    """A crown-glass sphere and a slab of water-like glass (tinted by absorption) over a checker floor."""
    scene = Scene(ambient=0.35, background=(0.55, 0.7, 0.95), environment="sky")
    scene.add_light(DirectionalLight((-0.4, -1.0, -0.5), diffuse=0.8, specular=0.0))
    light, dark = checker_floor(12.0, 16, -1.0)
    scene.add(light, Material(kd=0.9, ks=0.0))
    scene.add(dark, Material(kd=(0.12, 0.12, 0.16), ks=0.0))
    sphere = Mesh.uv_sphere(1.0, 96, 48)
    scene.add(Mesh(sphere.positions + np.array([-1.2, 0.0, 0.0], dtype=np.float32), sphere.indices, sphere.normals), Material.glass("crown", absorption=0.05))
    slab = Mesh.cube(1.0)
    scale = np.array([1.6, 0.3, 2.2], dtype=np.float32)
    slab = Mesh(slab.positions * scale + np.array([1.3, -0.6, 0.3], dtype=np.float32), slab.indices, slab.normals)
    scene.add(slab, Material.glass("water", absorption=(0.9, 0.25, 0.12)))
    return scene


def refraction_camera() -> Camera:
    """The refraction demo's camera, looking down on the floor."""
    return Camera.perspective((0.0, 2.2, 6.5), (0.0, -0.4, 0.0), fov=40.0, near=0.5, far=40.0)


def render_refraction_demo(width: int = 768, height: int = 512, threads: int | None = None) -> np.ndarray:
    """The refraction demo as one (height, width, 3) uint8 image."""
    return refraction_scene().render(refraction_camera(), width, height, threads=threads).rgb


def render_demo(width: int = 512, height: int = 512, threads: int | None = None) -> np.ndarray:
    """The three shading modes side by side, as one (height, 3 * width, 3) uint8 image."""
    scene = demo_scene()
    camera = demo_camera()
    panels = [scene.render(camera, width, height, shading=mode, threads=threads).rgb for mode in SHADING_MODES]
    return np.concatenate(panels, axis=1)
