"""The built-in demo scene: procedural meshes only, no file needed.

A coarse sphere, a torus and a cube on a floor, under a warm point light, a
cool directional fill and a spot, rendered once per shading mode and set side
by side (flat | gouraud | phong), so the facets, the Mach bands and the lost
highlights of the cheaper modes can be seen next to Phong.
"""

from __future__ import annotations

import numpy as np

from ._raster import Camera, DirectionalLight, Material, Mesh, PointLight, Scene, SpotLight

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


def render_demo(width: int = 512, height: int = 512, threads: int | None = None) -> np.ndarray:
    """The three shading modes side by side, as one (height, 3 * width, 3) uint8 image."""
    scene = demo_scene()
    camera = demo_camera()
    panels = [scene.render(camera, width, height, shading=mode, threads=threads).rgb for mode in SHADING_MODES]
    return np.concatenate(panels, axis=1)
