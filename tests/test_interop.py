"""Interop: Jupyter's PNG display, PIL conversion, and meshes from trimesh-like objects."""

from types import SimpleNamespace

import numpy as np
import pytest

import raster


def small_frame() -> raster.Frame:
    scene = raster.Scene(lights=[raster.PointLight((2.0, 3.0, 4.0))])
    scene.add(raster.Mesh.uv_sphere(1.0, 24, 12), raster.Material(kd=(0.8, 0.3, 0.2)))
    return scene.render(raster.Camera.fit(scene, aspect=40 / 30), 40, 30)


def test_repr_png_is_the_rgb_image(png, tmp_path):
    """Jupyter calls _repr_png_: its bytes are a PNG of exactly frame.rgb (lossless)."""
    frame = small_frame()
    data = frame._repr_png_()
    assert isinstance(data, bytes)
    (tmp_path / "f.png").write_bytes(data)
    assert np.array_equal(png.read(tmp_path / "f.png"), frame.rgb)


def test_to_pil_converts_or_names_pillow():
    frame = small_frame()
    try:
        import PIL  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="Pillow"):
            frame.to_pil()
    else:
        image = frame.to_pil()
        assert image.size == (40, 30) and np.array_equal(np.asarray(image), frame.rgb)


def test_mesh_from_any_object_with_vertices_and_faces():
    """trimesh's Trimesh has vertices (float64) and faces (int64); any object with them will do."""
    sphere = raster.Mesh.uv_sphere(1.0, 16, 8)
    duck = SimpleNamespace(vertices=sphere.positions.astype(np.float64), faces=sphere.indices.astype(np.int64))
    mesh = raster.Mesh.from_trimesh(duck)
    assert np.array_equal(mesh.positions, sphere.positions) and np.array_equal(mesh.indices, sphere.indices)
    assert mesh.normals is None  # averaged here, as for an OBJ without normals
    with pytest.raises(TypeError, match="vertices and faces"):
        raster.Mesh.from_trimesh(object())
    with pytest.raises(ValueError, match="face 0"):
        raster.Mesh.from_trimesh(SimpleNamespace(vertices=np.zeros((3, 3)), faces=[[0, 1, 7]]))


def test_mesh_from_a_real_trimesh_when_installed():
    trimesh = pytest.importorskip("trimesh", reason="trimesh is an optional extra")
    box = trimesh.creation.box()
    mesh = raster.Mesh.from_trimesh(box)
    assert mesh.num_triangles == len(box.faces) == 12
