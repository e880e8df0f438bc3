"""Vertex colours (README 'Vertex colours'): they multiply the material's kd
and ka, interpolated per pixel for Phong, lit at the vertices for Gouraud and
averaged at the centroid for flat; from NumPy, OBJ files and trimesh.

Under a white ambient-only light (La = 1, no lights) and a material with
ka = 1, kd = ks = ke = 0, the colour is the tint itself, so each mode's
colour can be predicted exactly from the barycentric output. Tolerance 1e-5:
the core interpolates in float32 (relative rounding ~1e-7 per operation, a
few operations), far below the 1/255 a wrong weight or a missing tint gives.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import raster
import raster.reference

TOL = 1e-5
COLOURS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.2]], dtype=np.float32)


def tilted_quad() -> raster.Mesh:
    """A quad seen at a slant, so that perspective-correct and screen-linear weights differ."""
    p = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, -1.5], [-1, 1, -1.5]], dtype=np.float32)
    return raster.Mesh(p, [[0, 1, 2], [0, 2, 3]], colors=COLOURS)


def ambient_scene(mesh: raster.Mesh) -> raster.Scene:
    scene = raster.Scene(lights=[], ambient=1.0)
    scene.add(mesh, raster.Material(ka=1.0, kd=0.0, ks=0.0))
    return scene


CAMERA = raster.Camera((0.0, 0.0, 3.0), (0.0, 0.0, -0.5), fov=50.0)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_ambient_only_gives_the_interpolated_colours(shading):
    mesh = tilted_quad()
    frame = ambient_scene(mesh).render(CAMERA, 96, 80, shading=shading, linear=True, bary=True, ids=True)
    drawn = frame.ids >= 0
    assert drawn.sum() > 2000
    corners = COLOURS[mesh.indices[frame.ids[drawn]]].astype(np.float64)  # (n, 3 corners, rgb)
    b = frame.bary[drawn].astype(np.float64)
    expected = corners.mean(axis=1) if shading == "flat" else np.einsum("ni,nic->nc", b, corners)
    assert np.abs(frame.linear[drawn] - expected).max() < TOL
    ref = raster.reference.render(ambient_scene(mesh), CAMERA, 96, 80, shading=shading, linear=True, depth=True)
    assert np.abs(ref.linear[drawn] - expected).max() < TOL
    if shading != "flat":
        # Perspective-correct: screen-linear weights would be far off on this slant.
        assert np.ptp(frame.linear[drawn][:, 0]) > 0.9


def test_colours_tint_kd_and_ka_but_not_specular_or_emission():
    p = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], dtype=np.float32)
    red = np.tile([1.0, 0.0, 0.0], (3, 1))
    scene = raster.Scene(lights=[raster.DirectionalLight((0, 0, -1), ambient=0.0)], ambient=0.2)
    m = raster.Material(ka=0.5, kd=0.5, ks=0.25, ke=0.1, shininess=1.0)
    scene.add(raster.Mesh(p, [[0, 1, 2]], colors=red), m)
    frame = scene.render(raster.Camera((0, 0, 3), (0, 0, 0), fov=40.0), 32, 32, shading="flat", linear=True, local_viewer=False)
    c = frame.linear[16, 16]
    # N.L = 1 and N.H = 1 (light and viewer along the normal): ka La and kd tinted red, ks and ke not.
    assert np.allclose(c, [0.1 + 0.5 + 0.25 + 0.1, 0.25 + 0.1, 0.25 + 0.1], atol=TOL), c


def test_obj_vertex_colours_and_bad_colours(tmp_path: Path):
    path = tmp_path / "c.obj"
    path.write_text("v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n")
    mesh = raster.Mesh.from_obj(path)
    assert np.array_equal(mesh.colors, np.eye(3, dtype=np.float32))
    assert raster.Mesh.uv_sphere(1.0, 8, 4).colors is None
    with pytest.raises(ValueError, match="vertex 1 has a colour"):
        raster.Mesh(COLOURS[:3], [[0, 1, 2]], colors=[[0, 0, 0], [np.nan, 0, 0], [0, 0, 0]])
    with pytest.raises(ValueError, match="2 vertex colours given for 3 vertices"):
        raster.Mesh(COLOURS[:3], [[0, 1, 2]], colors=COLOURS[:2])


def test_from_trimesh_takes_vertex_colours_where_the_visual_has_them():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=np.float64)
    rgba = np.array([[255, 0, 0, 255], [0, 51, 0, 255], [0, 0, 255, 128]], dtype=np.uint8)
    coloured = SimpleNamespace(vertices=vertices, faces=[[0, 1, 2]], visual=SimpleNamespace(kind="vertex", vertex_colors=rgba))
    assert np.allclose(raster.Mesh.from_trimesh(coloured).colors, [[1, 0, 0], [0, 0.2, 0], [0, 0, 1]])
    # trimesh reports default colours with kind None: those are not the mesh's own.
    plain = SimpleNamespace(vertices=vertices, faces=[[0, 1, 2]], visual=SimpleNamespace(kind=None, vertex_colors=rgba))
    assert raster.Mesh.from_trimesh(plain).colors is None
    trimesh = pytest.importorskip("trimesh")
    t = trimesh.Trimesh(vertices=vertices, faces=[[0, 1, 2]], vertex_colors=rgba, process=False)
    assert np.allclose(raster.Mesh.from_trimesh(t).colors, rgba[:, :3] / 255.0)
