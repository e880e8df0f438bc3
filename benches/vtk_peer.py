"""VTK as a peer for ``bench_peers.py``: the scene a user of VTK would draw
for the same mesh, camera, light and shading interpolation, rendered
off-screen and read back into NumPy.

VTK's wheels (``pip install vtk``, 9.4 or later) draw through OpenGL; with no
display they open an EGL window on Mesa, here llvmpipe, with
``LP_NUM_THREADS`` render threads. A ``vtkPolyDataMapper`` draws the mesh's
triangles with its vertex normals, one positional light (the scene's, not
VTK's headlight), the material's ambient, diffuse and specular colours and
shininess, multisampling off, back faces culled where raster culls them.

Its lighting is VTK's own shaders', with the scene's ambient light folded
into the material's ambient colour (VTK's ambient term has no light of its
own). VTK's OpenGL2 mapper lights per fragment in Gouraud as in Phong (the
two give the same image): its Gouraud cells do Phong's work, which is what a
VTK user asking for Gouraud gets. Runs in a process of its own
(``bench_peers.py --vtk-child``): VTK makes its own GL context current,
which a moderngl context in the same process does not expect.
"""

from __future__ import annotations

import os
from typing import Any, Callable


class VtkUnavailable(RuntimeError):
    """VTK cannot render here; the message says why."""


def load(threads: int) -> Any:
    """Import VTK's rendering modules for an off-screen EGL window with
    ``threads`` llvmpipe threads; VtkUnavailable where that fails."""
    os.environ["LP_NUM_THREADS"] = str(threads)
    # Straight to EGL: with no display, VTK would first try X and warn.
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    try:
        import vtkmodules.vtkRenderingOpenGL2  # noqa: F401  (registers the OpenGL classes)
        from vtkmodules import vtkCommonCore, vtkCommonDataModel, vtkRenderingCore
        from vtkmodules.util import numpy_support
    except ImportError as e:
        raise VtkUnavailable(f"VTK is not installed ({e}; pip install vtk)") from e
    return vtkCommonCore, vtkCommonDataModel, vtkRenderingCore, numpy_support


def version(modules: Any) -> str:
    core = modules[0]
    return core.vtkVersion.GetVTKVersion()


def frame_fn(modules: Any, mesh: Any, scene: Any, material: Any, camera: Any, width: int, height: int, shading: str, cull: bool) -> Callable[[], Any]:
    """A function that renders one frame of `mesh` as `scene` lights it (one
    point light) and returns it as an (H, W, 3) uint8 array."""
    import numpy as np

    (scene_light,) = scene.lights

    core, data, rendering, ns = modules
    points = core.vtkPoints()
    points.SetData(ns.numpy_to_vtk(np.ascontiguousarray(mesh.positions, dtype=np.float32), deep=True))
    tris = np.ascontiguousarray(mesh.indices, dtype=np.int64)
    cells = data.vtkCellArray()
    offsets = ns.numpy_to_vtkIdTypeArray(np.arange(0, 3 * len(tris) + 1, 3, dtype=np.int64), deep=True)
    cells.SetData(offsets, ns.numpy_to_vtkIdTypeArray(tris.ravel(), deep=True))
    poly = data.vtkPolyData()
    poly.SetPoints(points)
    poly.SetPolys(cells)
    normals = ns.numpy_to_vtk(np.ascontiguousarray(mesh.vertex_normals, dtype=np.float32), deep=True)
    poly.GetPointData().SetNormals(normals)
    mapper = rendering.vtkPolyDataMapper()
    mapper.SetInputData(poly)
    mapper.ScalarVisibilityOff()
    actor = rendering.vtkActor()
    actor.SetMapper(mapper)
    prop = actor.GetProperty()
    {"flat": prop.SetInterpolationToFlat, "gouraud": prop.SetInterpolationToGouraud, "phong": prop.SetInterpolationToPhong}[shading]()
    # VTK's ambient term is the material's alone: the scene's ambient light folded into its colour.
    prop.SetAmbient(1.0)
    prop.SetAmbientColor(*(k * a for k, a in zip(material.ka, scene.ambient)))
    prop.SetDiffuse(1.0)
    prop.SetDiffuseColor(*material.kd)
    prop.SetSpecular(1.0)
    prop.SetSpecularColor(*material.ks)
    prop.SetSpecularPower(material.shininess)
    if cull:
        prop.BackfaceCullingOn()
    light = rendering.vtkLight()
    light.SetLightTypeToSceneLight()
    light.SetPositional(True)
    light.SetConeAngle(180.0)  # a point light: no cone
    light.SetPosition(*scene_light.position)
    light.SetFocalPoint(*camera.target)
    light.SetColor(*scene_light.diffuse)
    renderer = rendering.vtkRenderer()
    renderer.AutomaticLightCreationOff()
    renderer.AddLight(light)
    renderer.AddActor(actor)
    renderer.SetBackground(*scene.background)
    cam = renderer.GetActiveCamera()
    cam.SetPosition(*camera.eye)
    cam.SetFocalPoint(*camera.target)
    cam.SetViewUp(*camera.up)
    cam.SetViewAngle(camera.fov)
    cam.SetClippingRange(camera.near, camera.far)
    window = rendering.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetMultiSamples(0)
    window.SetSize(width, height)
    window.AddRenderer(renderer)
    pixels = core.vtkUnsignedCharArray()

    def frame() -> Any:
        window.Render()
        window.GetPixelData(0, 0, width - 1, height - 1, 0, pixels, 0)
        # GL's rows run bottom to top: the image's top row first, as raster's.
        return ns.vtk_to_numpy(pixels).reshape(height, width, 3)[::-1].copy()

    return frame
