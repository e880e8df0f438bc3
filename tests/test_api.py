"""The Python API of ``raster``: meshes, OBJ loading, materials, lights,
cameras, scenes, frames, PNG output, the GIL and Ctrl-C, and the stubs.

Tolerances: positions and colours are float32 in the core, so values that are
not exactly representable in float32 are compared with ``rel=1e-6`` (a few
float32 ulps, 2^-23 = 1.2e-7) unless a test says otherwise; camera matrices
are float64 and get ``1e-9``.
"""

from __future__ import annotations

import math
import signal
import struct
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import raster
from raster import Camera, DirectionalLight, Frame, Material, Mesh, ObjError, PointLight, Scene, SpotLight

# ---------------------------------------------------------------- helpers

TRI_POSITIONS = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
TRI_INDICES = np.array([[0, 1, 2]])
TRI_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"

F32 = 1e-6  # relative: a few float32 ulps, for values not exact in float32


def quad(z: float = 0.0, half: float = 1.0) -> Mesh:
    """A square in the plane z = `z`, facing +z (counter-clockwise seen from +z)."""
    p = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]])
    return Mesh(p, [[0, 1, 2], [0, 2, 3]])


def write(path: Path, text: str | bytes) -> Path:
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def covered(frame: Frame) -> np.ndarray:
    """Pixels something was drawn on (the frame must have been rendered with depth=True)."""
    assert frame.depth is not None
    return np.isfinite(frame.depth)


def simple_scene(mesh: Mesh | None = None, **kw) -> Scene:
    scene = Scene(lights=[PointLight((2.0, 3.0, 4.0))], **kw)
    scene.add(mesh if mesh is not None else Mesh.uv_sphere(1.0, 24, 12))
    return scene


# ---------------------------------------------------------------- Mesh from arrays


def test_mesh_round_trips_positions_indices_normals():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32)
    i = np.array([[0, 1, 2], [0, 3, 1]], dtype=np.uint32)
    n = np.array([[0, 0, 1], [0, 1, 0], [1, 0, 0], [0, 0, 1]], dtype=np.float32)
    m = Mesh(p, i, n)
    assert m.positions.dtype == np.float32 and m.positions.shape == (4, 3)
    assert m.indices.dtype == np.uint32 and m.indices.shape == (2, 3)
    assert m.normals is not None and m.normals.dtype == np.float32 and m.normals.shape == (4, 3)
    np.testing.assert_array_equal(m.positions, p)  # exact: float32 in, float32 out
    np.testing.assert_array_equal(m.indices, i)
    np.testing.assert_array_equal(m.normals, n)  # unit normals are kept as given
    np.testing.assert_array_equal(m.vertex_normals, n)
    assert m.num_vertices == 4 and m.num_triangles == 2
    assert m.crease_angle is None
    assert m.material_ids.shape == (2,)

    without = Mesh(p, i)
    assert without.normals is None
    assert without.vertex_normals.shape == (4, 3) and without.vertex_normals.dtype == np.float32
    # averaged normals are unit length (float32 rounding: 1e-6)
    np.testing.assert_allclose(np.linalg.norm(without.vertex_normals, axis=1), 1.0, atol=1e-6)


def test_given_normals_are_normalised():
    m = Mesh(TRI_POSITIONS, TRI_INDICES, [[0, 0, 2], [0, 0, 5], [0, 3, 4]])
    np.testing.assert_allclose(m.normals, [[0, 0, 1], [0, 0, 1], [0, 0.6, 0.8]], rtol=F32, atol=1e-7)  # float32 normalisation; zeros stay ~0


def test_mesh_accepts_lists():
    m = Mesh(TRI_POSITIONS.tolist(), TRI_INDICES.tolist(), [[0, 0, 1]] * 3)
    ref = Mesh(TRI_POSITIONS.astype(np.float32), TRI_INDICES.astype(np.uint32), np.tile(np.float32([0, 0, 1]), (3, 1)))
    np.testing.assert_array_equal(m.positions, ref.positions)
    np.testing.assert_array_equal(m.indices, ref.indices)
    np.testing.assert_array_equal(m.normals, ref.normals)


@pytest.mark.parametrize("pdtype", [np.float64, np.float32, np.int32, np.int64])
@pytest.mark.parametrize("idtype", [np.int32, np.int64, np.uint32, np.uint16, np.uint64])
def test_mesh_accepts_other_dtypes(pdtype, idtype):
    p = np.array([[0, 0, 0], [3, 0, 0], [0, 2, 0]], dtype=pdtype)
    m = Mesh(p, np.array([[0, 1, 2]], dtype=idtype))
    assert m.positions.dtype == np.float32 and m.indices.dtype == np.uint32
    np.testing.assert_array_equal(m.positions, p.astype(np.float32))
    np.testing.assert_array_equal(m.indices, [[0, 1, 2]])


def test_float64_positions_are_rounded_to_float32():
    p = np.array([[0.1, 0.2, 0.3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    m = Mesh(p, TRI_INDICES)
    np.testing.assert_array_equal(m.positions, p.astype(np.float32))


def test_non_contiguous_arrays_give_the_same_mesh():
    s = Mesh.uv_sphere(1.0, 8, 4)
    p, i, n = s.positions.astype(np.float64), s.indices.astype(np.int64), s.vertex_normals
    ref = Mesh(p, i, n)
    # transposed views (Fortran order) and strided views (every other column / row)
    p_t = np.ascontiguousarray(p.T).T
    i_t = np.ascontiguousarray(i.T).T
    assert not p_t.flags["C_CONTIGUOUS"] and not i_t.flags["C_CONTIGUOUS"]
    wide = np.zeros((p.shape[0], 6))
    wide[:, ::2] = p
    p_s = wide[:, ::2]
    tall = np.zeros((2 * i.shape[0], 3), dtype=np.int64)
    tall[::2] = i
    i_s = tall[::2]
    nwide = np.zeros((n.shape[0], 3, 2), dtype=np.float32)
    nwide[:, :, 1] = n
    n_s = nwide[:, :, 1]
    assert not p_s.flags["C_CONTIGUOUS"] and not i_s.flags["C_CONTIGUOUS"] and not n_s.flags["C_CONTIGUOUS"]
    p_r = np.flip(p, 0).copy()[::-1]  # negative strides, the same values as p
    assert p_r.strides[0] < 0
    for pp, ii, nn in [(p_t, i_t, None), (p_s, i_s, n_s), (p_r, i, n)]:
        m = Mesh(pp, ii, nn if nn is not None else n)
        np.testing.assert_array_equal(m.positions, ref.positions)
        np.testing.assert_array_equal(m.indices, ref.indices)
        np.testing.assert_array_equal(m.vertex_normals, ref.vertex_normals)
    # and the averaged normals agree too
    np.testing.assert_array_equal(Mesh(p_s, i_s).vertex_normals, Mesh(p, i).vertex_normals)


@pytest.mark.parametrize(
    "positions, indices",
    [
        (TRI_POSITIONS[:, :2], TRI_INDICES),  # (N, 2)
        (TRI_POSITIONS.reshape(-1), TRI_INDICES),  # flat
        (TRI_POSITIONS[None], TRI_INDICES),  # 3-d
        (np.zeros((3, 4)), TRI_INDICES),
        (TRI_POSITIONS, np.array([0, 1, 2])),  # flat indices
        (TRI_POSITIONS, np.array([[0, 1, 2, 0]])),  # quads are not triangles
        (TRI_POSITIONS, np.array([[0, 1]])),
    ],
)
def test_wrong_shapes_raise_value_error(positions, indices):
    with pytest.raises(ValueError, match=r"shape"):
        Mesh(positions, indices)


def test_wrong_normals_shape_raises_value_error():
    with pytest.raises(ValueError, match=r"normals"):
        Mesh(TRI_POSITIONS, TRI_INDICES, np.zeros((3, 2)))


@pytest.mark.parametrize("indices", [np.array([[0.0, 1.0, 2.0]]), [[0.0, 1.0, 2.0]], [[0, 1.5, 2]], np.array([[0, 1, 2]], dtype=np.float32)])
def test_float_indices_raise_type_error(indices):
    with pytest.raises(TypeError, match=r"indices"):
        Mesh(TRI_POSITIONS, indices)


def test_non_numeric_positions_raise_type_error():
    with pytest.raises(TypeError, match=r"positions"):
        Mesh([["a", "b", "c"]] * 3, TRI_INDICES)


@pytest.mark.parametrize("bad, face", [([[0, 1, 2], [0, 1, -1]], 1), ([[0, 1, 2], [0, 2, 1], [0, 1, 3]], 2), ([[0, 1, 2**40]], 0)])
def test_bad_indices_name_the_face(bad, face):
    with pytest.raises(ValueError, match=rf"\bface {face}\b"):
        Mesh(TRI_POSITIONS, bad)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_positions_name_the_vertex(value):
    p = TRI_POSITIONS.copy()
    p[2, 1] = value
    with pytest.raises(ValueError, match=r"\bvertex 2\b"):
        Mesh(p, TRI_INDICES)


def test_huge_coordinates_raise_value_error():
    p = TRI_POSITIONS.copy()
    p[1, 0] = 1e30  # finite in float32, but its square overflows
    with pytest.raises(ValueError, match=r"\bvertex 1\b"):
        Mesh(p, TRI_INDICES)


def test_no_triangles_raises_value_error():
    with pytest.raises(ValueError, match=r"no triangles"):
        Mesh(TRI_POSITIONS, np.zeros((0, 3), dtype=np.uint32))


def test_empty_index_list_raises_value_error():
    # `[]` is the natural way to write "no triangles"; numpy makes it float64 of
    # shape (0,), but it has no float in it: it should be the no-triangles
    # ValueError, not "indices must be an array of integers".
    with pytest.raises(ValueError, match=r"no triangles|shape"):
        Mesh(TRI_POSITIONS, [])


@pytest.mark.parametrize("count", [2, 4])
def test_normals_of_the_wrong_length_raise_value_error(count):
    with pytest.raises(ValueError, match=rf"{count} normals"):
        Mesh(TRI_POSITIONS, TRI_INDICES, [[0, 0, 1]] * count)


def test_crease_angle_is_validated_and_kept():
    m = Mesh.cube(1.0)
    creased = Mesh(m.positions, m.indices, crease_angle=30.0)
    assert creased.crease_angle == 30.0
    with pytest.raises(ValueError, match=r"crease"):
        Mesh(m.positions, m.indices, crease_angle=200.0)


def test_mesh_repr():
    r = repr(Mesh.cube())
    assert r.startswith("Mesh(") and "num_triangles=12" in r


# ---------------------------------------------------------------- procedural shapes


@pytest.mark.parametrize(
    "mesh, triangles",
    [
        (Mesh.uv_sphere(1, 32, 16), 960),  # 2 segments (rings - 1)
        (Mesh.uv_sphere(2, 8, 4), 48),
        (Mesh.torus(1.0, 0.3, 64, 32), 2 * 64 * 32),
        (Mesh.cube(1.0), 12),
        (Mesh.plane(1.0, 1), 2),
        (Mesh.plane(1.0, 4), 2 * 4 * 4),
    ],
)
def test_procedural_triangle_counts(mesh, triangles):
    assert mesh.num_triangles == triangles == mesh.indices.shape[0]


def test_procedural_bounds_and_bounding_spheres():
    # float32 vertices from float32 trigonometry: 1e-6 relative, 1e-6 absolute near zero.
    def close(a, b):
        np.testing.assert_allclose(np.array(a, dtype=float), np.array(b, dtype=float), rtol=F32, atol=1e-6)

    close(Mesh.uv_sphere(2.0, 32, 16).bounds(), ((-2, -2, -2), (2, 2, 2)))
    close(Mesh.cube(2.0).bounds(), ((-1, -1, -1), (1, 1, 1)))
    close(Mesh.plane(12.0, 3).bounds(), ((-6, 0, -6), (6, 0, 6)))
    close(Mesh.torus(1.0, 0.3, 64, 32).bounds(), ((-1.3, -0.3, -1.3), (1.3, 0.3, 1.3)))

    centre, radius = Mesh.uv_sphere(2.0, 32, 16).bounding_sphere()
    close(centre, (0, 0, 0))
    assert radius == pytest.approx(2.0, rel=F32)
    centre, radius = Mesh.cube(2.0).bounding_sphere()
    close(centre, (0, 0, 0))
    assert radius == pytest.approx(math.sqrt(3.0), rel=F32)
    # an off-centre mesh: the sphere is around the bounds' centre
    m = Mesh(TRI_POSITIONS + [10.0, 0.0, 0.0], TRI_INDICES)
    centre, radius = m.bounding_sphere()
    close(centre, (10.5, 0.5, 0.0))
    assert radius == pytest.approx(math.sqrt(0.5), rel=F32)


@pytest.mark.parametrize("make", [lambda: Mesh.uv_sphere(1, 2, 1), lambda: Mesh.cube(0), lambda: Mesh.cube(math.nan), lambda: Mesh.uv_sphere(-1)])
def test_bad_procedural_parameters_raise_value_error(make):
    with pytest.raises(ValueError):
        make()


# ---------------------------------------------------------------- Mesh.from_obj


def test_obj_negative_indices(tmp_path):
    m = Mesh.from_obj(write(tmp_path / "neg.obj", TRI_OBJ + "f -3 -2 -1\n"))
    np.testing.assert_array_equal(m.indices, [[0, 1, 2]])
    np.testing.assert_array_equal(m.positions, TRI_POSITIONS.astype(np.float32))


def test_obj_quad_gives_two_triangles(tmp_path):
    m = Mesh.from_obj(write(tmp_path / "quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"))
    assert m.num_triangles == 2
    # the two triangles cover the quad: their areas sum to 1
    p = m.positions.astype(float)
    area = sum(0.5 * np.linalg.norm(np.cross(p[b] - p[a], p[c] - p[a])) for a, b, c in m.indices)
    assert area == pytest.approx(1.0, rel=1e-12)  # exact in float32 and float64


def test_obj_crlf_equals_lf(tmp_path):
    text = "# comment\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"
    lf = Mesh.from_obj(write(tmp_path / "lf.obj", text))
    crlf = Mesh.from_obj(write(tmp_path / "crlf.obj", text.replace("\n", "\r\n")))
    np.testing.assert_array_equal(lf.positions, crlf.positions)
    np.testing.assert_array_equal(lf.indices, crlf.indices)


def test_obj_accepts_path_objects_and_strings(tmp_path):
    p = write(tmp_path / "t.obj", TRI_OBJ + "f 1 2 3\n")
    assert Mesh.from_obj(p).num_triangles == Mesh.from_obj(str(p)).num_triangles == 1


def test_obj_error_is_a_value_error():
    assert issubclass(ObjError, ValueError)


@pytest.mark.parametrize(
    "name, text, needles",
    [
        ("zero.obj", TRI_OBJ + "f 1 2 0\n", ["line 4", "vertex 0"]),
        ("range.obj", TRI_OBJ + "f 1 2 3\nf 1 2 9\n", ["line 5", "9"]),
        ("negrange.obj", TRI_OBJ + "f 1 2 -7\n", ["line 4", "-7"]),
        ("nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n", ["line 2", "vertex 2"]),
        ("inf.obj", "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n", ["line 3", "vertex 3"]),
        ("two.obj", TRI_OBJ + "f 1 2\n", ["line 4", "2 vertices"]),
        ("word.obj", "v 0 0 0\nv 1 x 0\n", ["line 2", "'x'"]),
        ("binary.obj", b"v 0 0 0\n\xff\xfe\x00\x01garbage\x9c\n", ["line 2"]),
        ("nul.obj", b"v 0 0 0\nv 1 0 0\n\x00\x01\x02\x03", ["line 3", "binary"]),
    ],
)
def test_obj_errors_name_the_file_and_line(tmp_path, name, text, needles):
    path = write(tmp_path / name, text)
    with pytest.raises(ObjError) as info:
        Mesh.from_obj(path)
    message = str(info.value)
    assert str(path) in message
    for needle in needles:
        assert needle in message, message


@pytest.mark.parametrize(
    "name, text, needle",
    [
        ("verts.obj", TRI_OBJ, "no triangles"),
        ("empty.obj", "", "no triangles"),
        ("flat.obj", "v 0 0 0\nv 1 1 1\nv 2 2 2\nv 3 3 3\nf 1 2 3\nf 2 3 4\n", "zero area"),
        ("same.obj", TRI_OBJ + "f 1 1 1\n", "zero area"),
    ],
)
def test_obj_with_nothing_to_draw(tmp_path, name, text, needle):
    # These are about the whole file, so there is no single line to name:
    # the message names the file and says why nothing can be drawn.
    path = write(tmp_path / name, text)
    with pytest.raises(ObjError) as info:
        Mesh.from_obj(path)
    assert str(path) in str(info.value) and needle in str(info.value)


def test_obj_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nothere\.obj"):
        Mesh.from_obj(tmp_path / "nothere.obj")


def test_missing_mtl_warns_and_uses_the_default_material(tmp_path):
    path = write(tmp_path / "m.obj", "mtllib nothere.mtl\n" + TRI_OBJ + "usemtl red\nf 1 2 3\n")
    with pytest.warns(UserWarning, match=r"nothere\.mtl") as record:
        m = Mesh.from_obj(path)
    assert len(record) == 1
    assert len(m.materials) == 1
    d, default = m.materials[0], Material()
    assert (d.kd, d.ka, d.ks, d.ke, d.shininess) == (default.kd, default.ka, default.ks, default.ke, default.shininess)
    # the render proceeds
    scene = Scene(lights=[DirectionalLight((0, 0, -1))])
    scene.add(m)
    frame = scene.render(Camera.fit(m, direction=(0, 0, 1)), 32, 32, depth=True)
    assert covered(frame).sum() > 50


def test_malformed_mtl_line_warns_and_keeps_the_other_materials(tmp_path):
    write(tmp_path / "typo.mtl", "newmtl a\nKa 0 0 0c\nKd 0 1 0\n\nnewmtl b\nKd 0 0 1\nKs 0 0 0\n")
    path = write(tmp_path / "t.obj", "mtllib typo.mtl\n" + TRI_OBJ + "usemtl b\nf 1 2 3\n")
    with pytest.warns(UserWarning, match=r"line 2") as record:
        m = Mesh.from_obj(path)
    assert any("Ka 0 0 0c" in str(w.message) for w in record)
    assert [x.name for x in m.materials] == ["a", "b"]
    assert m.materials[0].kd == (0.0, 1.0, 0.0)  # a's other lines are kept
    assert m.materials[int(m.material_ids[0])].kd == (0.0, 0.0, 1.0)
    scene = Scene(ambient=0.0, lights=[DirectionalLight((0, 0, -1))])
    scene.add(m)
    frame = scene.render(Camera.fit(m, direction=(0, 0, 1)), 32, 32, depth=True, linear=True)
    lit = frame.linear[covered(frame)]
    assert lit.size and np.all(lit[:, :2] == 0) and np.all(lit[:, 2] > 0)  # material b: pure blue


def test_good_mtl_loads_without_warnings(tmp_path):
    write(tmp_path / "good.mtl", "newmtl red\nKd 1 0 0\nKs 0.5 0.5 0.5\nNs 50\n")
    path = write(tmp_path / "g.obj", "mtllib good.mtl\n" + TRI_OBJ + "usemtl red\nf 1 2 3\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = Mesh.from_obj(path)
    red = m.materials[int(m.material_ids[0])]
    assert (red.name, red.kd, red.ka, red.ks, red.shininess) == ("red", (1, 0, 0), (1, 0, 0), (0.5, 0.5, 0.5), 50)


# ---------------------------------------------------------------- the shared models


def test_cornell_box_materials_render(models_dir):
    path = models_dir / "cornell_box" / "CornellBox-Original.obj"
    text = path.read_text()
    assert any(line.startswith("f -") for line in text.splitlines()), "the file uses negative indices"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # its MTL is well formed: no warning
        m = Mesh.from_obj(path)
    assert len(m.materials) == 8
    assert {x.name for x in m.materials} == {"leftWall", "rightWall", "floor", "ceiling", "backWall", "shortBox", "tallBox", "light"}
    assert m.num_triangles == 36 and m.num_vertices == 64  # README: 18 quads, 64 used vertices
    # README's bounding box; the decimals are float32-rounded (1e-6)
    np.testing.assert_allclose(np.array(m.bounds()), [[-1.02, 0, -1.04], [1, 1.99, 0.99]], rtol=F32, atol=1e-7)

    scene = Scene(lights=[PointLight((0.0, 1.9, 0.5))], ambient=0.3)
    scene.add(m)
    camera = Camera((0.0, 1.0, 3.5), (0.0, 1.0, 0.0), fov=45.0)
    rgb = scene.render(camera, 64, 64).rgb.astype(int)
    left = rgb[24:40, 1:6].reshape(-1, 3).mean(axis=0)  # the red left wall (x = -1)
    right = rgb[24:40, -6:-1].reshape(-1, 3).mean(axis=0)  # the green right wall (x = +1)
    assert left[0] > 2 * left[1] and left[0] > 2 * left[2], left
    assert right[1] > 2 * right[0] and right[1] > 2 * right[2], right

    grey = Scene(lights=[PointLight((0.0, 1.9, 0.5))], ambient=0.3)
    grey.add(m, Material())  # one grey material overrides the MTL's
    g = grey.render(camera, 64, 64).rgb.astype(int)
    gl = g[24:40, 1:6].reshape(-1, 3).mean(axis=0)
    assert abs(gl[0] - gl[1]) < 2 and abs(gl[1] - gl[2]) < 2, gl  # grey: equal channels up to 8-bit rounding


def test_sports_car_warns_for_line_336_and_keeps_38_materials(models_dir):
    with pytest.warns(UserWarning, match=r"line 336") as record:
        m = Mesh.from_obj(models_dir / "sports_car" / "sportsCar.obj")
    assert any("sportsCar.mtl" in str(w.message) for w in record)
    assert len(m.materials) == 38
    assert m.num_triangles == 300603  # README's count
    assert int(m.material_ids.max()) < len(m.materials)


@pytest.mark.parametrize("name", ["suzanne.obj", "spot/spot_triangulated.obj", "spot/spot_quadrangulated.obj", "stanford-bunny.obj"])
def test_shared_meshes_load_and_render(models_dir, name):
    m = Mesh.from_obj(models_dir / name)
    assert m.num_triangles > 900
    scene = Scene(lights=[DirectionalLight((-0.3, -0.5, -1.0))])
    scene.add(m)
    frame = scene.render(Camera.fit(m), 64, 64, depth=True)
    cov = covered(frame)
    # Fitted with a margin, the mesh covers a good part of the image and none of its border.
    assert cov.mean() > 0.1
    assert not cov[0].any() and not cov[-1].any() and not cov[:, 0].any() and not cov[:, -1].any()
    assert frame.rgb[cov].max() > 0


# ---------------------------------------------------------------- Material


def test_material_properties_and_repr():
    m = Material(kd=(0.5, 0.25, 0.125), ks=0.5, ke=(0.0, 0.0, 1.0), shininess=10.0, name="gold")
    assert m.kd == (0.5, 0.25, 0.125)  # exact in float32
    assert m.ka == m.kd  # ka defaults to kd
    assert m.ks == (0.5, 0.5, 0.5)  # one number is grey
    assert m.ke == (0.0, 0.0, 1.0)
    assert m.shininess == 10.0 and m.name == "gold"
    r = repr(m)
    assert r.startswith("Material(") and "gold" in r and "0.125" in r
    assert Material(ka=0.5).ka == (0.5, 0.5, 0.5)
    assert Material() == Material() and Material(kd=0.5) != Material()
    d = Material()
    assert d.kd == pytest.approx((0.8,) * 3, rel=F32) and d.ks == pytest.approx((0.25,) * 3, rel=F32) and d.shininess == 32.0


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(kd=-0.1),
        dict(kd=(0.5, -1.0, 0.5)),
        dict(ka=-1.0),
        dict(ks=(-1, 0, 0)),
        dict(ke=-1.0),
        dict(kd=math.nan),
        dict(shininess=math.nan),
        dict(shininess=-1.0),
        dict(shininess=math.inf),
    ],
)
def test_invalid_materials_raise_value_error(kwargs):
    with pytest.raises(ValueError):
        Material(**kwargs)


def test_extreme_shininess_is_valid():
    assert Material(shininess=0.0).shininess == 0.0
    assert Material(shininess=1e4).shininess == 1e4


# ---------------------------------------------------------------- lights


def test_directional_light():
    light = DirectionalLight((0.0, -3.0, -4.0), diffuse=(0.5, 0.25, 1.0), ambient=0.125)
    assert light.direction == pytest.approx((0.0, -0.6, -0.8), rel=F32)  # normalised
    assert light.diffuse == (0.5, 0.25, 1.0)
    assert light.specular == light.diffuse  # specular defaults to diffuse
    assert light.ambient == (0.125,) * 3
    assert DirectionalLight((1, 0, 0), specular=0.0).specular == (0.0, 0.0, 0.0)
    r = repr(light)
    assert r.startswith("DirectionalLight(") and "direction=" in r


def test_point_light():
    light = PointLight((1.0, 2.0, 3.0), diffuse=2.0, attenuation=(1.0, 0.5, 0.25), range=5.0)
    assert light.position == (1.0, 2.0, 3.0)
    assert light.diffuse == light.specular == (2.0, 2.0, 2.0)
    assert light.ambient == (0.0, 0.0, 0.0)
    assert light.attenuation == (1.0, 0.5, 0.25)
    assert light.range == 5.0
    assert PointLight((0, 0, 0)).range is None and PointLight((0, 0, 0)).attenuation == (1.0, 0.0, 0.0)
    r = repr(light)
    assert r.startswith("PointLight(") and "position=(1.0, 2.0, 3.0)" in r
    assert "range=5.0" in r and "Some(" not in r, r  # a Python repr, not Rust's Option


def test_spot_light():
    light = SpotLight((0.0, 4.0, 0.0), (0.0, -2.0, 0.0), inner=20.0, outer=40.0, falloff=2.0, diffuse=(1, 0, 0), range=10.0)
    assert light.position == (0.0, 4.0, 0.0)
    assert light.direction == (0.0, -1.0, 0.0)  # normalised
    assert (light.inner, light.outer, light.falloff) == (20.0, 40.0, 2.0)
    assert light.diffuse == light.specular == (1.0, 0.0, 0.0)
    assert light.attenuation == (1.0, 0.0, 0.0)
    assert light.range == 10.0
    hard = SpotLight((0, 0, 0), (0, 0, -1), inner=30.0, outer=30.0)  # a hard-edged cone is valid
    assert hard.inner == hard.outer == 30.0
    r = repr(light)
    assert r.startswith("SpotLight(") and "inner=20" in r and "outer=40" in r
    assert "range=10.0" in r and "Some(" not in r, r


@pytest.mark.parametrize(
    "make",
    [
        lambda: DirectionalLight((0, 0, 0)),
        lambda: DirectionalLight((0, math.nan, -1)),
        lambda: DirectionalLight((0, 0, -1), diffuse=-1.0),
        lambda: DirectionalLight((0, 0, -1), specular=(0, -1, 0)),
        lambda: PointLight((0, 0, 0), attenuation=(0, 0, 0)),
        lambda: PointLight((0, 0, 0), attenuation=(1, -1, 0)),
        lambda: PointLight((0, 0, 0), range=0.0),
        lambda: PointLight((math.inf, 0, 0)),
        lambda: PointLight((0, 0, 0), ambient=-0.5),
        lambda: SpotLight((0, 0, 0), (0, 0, -1), inner=50.0, outer=40.0),
        lambda: SpotLight((0, 0, 0), (0, 0, 0)),
        lambda: SpotLight((0, 0, 0), (0, 0, -1), falloff=-1.0),
        lambda: SpotLight((0, 0, 0), (0, 0, -1), attenuation=(0, 0, 0)),
    ],
)
def test_invalid_lights_raise_value_error(make):
    with pytest.raises(ValueError):
        make()


# ---------------------------------------------------------------- Camera


def test_camera_properties_and_repr():
    c = Camera((1.0, 2.0, 3.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0), fov=60.0, near=0.5, far=50.0)
    assert c.eye == (1.0, 2.0, 3.0) and c.target == (0.0, 1.0, 0.0) and c.up == (0.0, 1.0, 0.0)
    assert c.fov == 60.0 and c.height is None and not c.is_orthographic
    assert (c.near, c.far) == (0.5, 50.0)
    assert repr(c).startswith("Camera(") and "fov=60" in repr(c)
    o = Camera.orthographic((0.0, 0.0, 5.0), height=3.0)
    assert o.is_orthographic and o.height == 3.0 and o.fov is None and o.near == 0.0
    assert "orthographic=True" in repr(o)
    p = Camera.perspective((0.0, 0.0, 5.0), fov=30.0)
    assert not p.is_orthographic and p.fov == 30.0
    d = Camera()
    assert d.eye == (0.0, 0.0, 5.0) and d.target == (0.0, 0.0, 0.0) and d.fov == 45.0


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(eye=(1, 2, 3), target=(1, 2, 3)), "differ"),
        (dict(eye=(0, 0, 5), up=(0, 0, 1)), "parallel"),
        (dict(eye=(0, 0, 5), up=(0, 0, -3)), "parallel"),
        (dict(up=(0, 0, 0)), "up"),
        (dict(fov=0.0), "field of view"),
        (dict(fov=180.0), "field of view"),
        (dict(fov=-10.0), "field of view"),
        (dict(near=0.0), "near"),
        (dict(near=-1.0), "near"),
        (dict(near=5.0, far=5.0), "near"),
        (dict(near=6.0, far=5.0), "near"),
        (dict(orthographic=True, near=2.0, far=1.0), "near"),
        (dict(orthographic=True, height=0.0), "height"),
        (dict(eye=(math.nan, 0, 5)), "finite"),
    ],
)
def test_invalid_cameras_raise_value_error(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        Camera(**kwargs)


def test_orthographic_near_zero_is_valid():
    assert Camera(orthographic=True, near=0.0).near == 0.0


def ndc(camera: Camera, point, aspect: float = 1.0) -> np.ndarray:
    clip = camera.projection_matrix(aspect) @ camera.view_matrix() @ np.append(np.asarray(point, float), 1.0)
    return clip[:3] / clip[3]


@pytest.mark.parametrize("ortho", [False, True])
def test_matrices_map_the_target_to_the_image_centre(ortho):
    c = Camera((3.0, 2.0, 5.0), (1.0, -1.0, 0.5), fov=50.0, near=0.5, far=30.0, orthographic=ortho, height=4.0)
    v, p = c.view_matrix(), c.projection_matrix(1.5)
    assert v.shape == (4, 4) and p.shape == (4, 4) and v.dtype == np.float64 and p.dtype == np.float64
    x, y, z = ndc(c, c.target, 1.5)
    assert abs(x) < 1e-9 and abs(y) < 1e-9  # float64 arithmetic
    assert -1.0 < z < 1.0  # between near and far
    # the eye maps to the view-space origin
    np.testing.assert_allclose((v @ np.append(c.eye, 1.0))[:3], 0.0, atol=1e-9)


def test_view_matrix_is_look_at():
    v = Camera((0.0, 0.0, 5.0)).view_matrix()
    np.testing.assert_allclose(v, [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -5], [0, 0, 0, 1]], atol=1e-12)  # axis-aligned float64: exact up to rounding
    p = Camera((0.0, 0.0, 5.0), fov=90.0, near=1.0, far=3.0).projection_matrix(2.0)
    # gluPerspective with f = 1/tan(45 deg) = 1
    np.testing.assert_allclose(p, [[0.5, 0, 0, 0], [0, 1, 0, 0], [0, 0, -2, -3], [0, 0, -1, 0]], atol=1e-12)  # tan(45 deg) = 1 up to float64 rounding


def test_look_at_keeps_the_projection():
    c = Camera((0.0, 0.0, 5.0), fov=30.0, near=0.25, far=20.0)
    moved = c.look_at((4.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    assert moved.eye == (4.0, 0.0, 0.0) and moved.target == (0.0, 1.0, 0.0)
    assert (moved.fov, moved.near, moved.far, moved.up) == (30.0, 0.25, 20.0, c.up)
    assert c.eye == (0.0, 0.0, 5.0)  # the original is unchanged
    assert c.look_at((0.0, 5.0, 0.0), up=(0.0, 0.0, -1.0)).up == (0.0, 0.0, -1.0)
    with pytest.raises(ValueError):
        c.look_at((0.0, 5.0, 0.0))  # up (0, 1, 0) is parallel to the view direction


def test_fit_mesh():
    m = Mesh.uv_sphere(1.0, 16, 8)
    mesh = Mesh(m.positions + np.float32([3.0, -1.0, 2.0]), m.indices)
    c = Camera.fit(mesh)
    centre, _ = mesh.bounding_sphere()
    # The camera is float64 built from the float32 sphere: float32 tolerances.
    np.testing.assert_allclose(c.target, centre, rtol=F32, atol=1e-6)
    back = np.subtract(c.eye, c.target)
    default = np.array([0.45, 0.35, 1.0])  # the documented default direction
    np.testing.assert_allclose(back / np.linalg.norm(back), default / np.linalg.norm(default), atol=1e-6)
    assert 0 < c.near < np.linalg.norm(back) - 1.0 and c.far > np.linalg.norm(back) + 1.0  # the mesh is between near and far
    front = Camera.fit(mesh, direction=(0, 0, 1), fov=30.0)
    assert front.fov == 30.0
    np.testing.assert_allclose(np.subtract(front.eye, front.target)[:2], 0.0, atol=1e-5)  # float32 direction, distance ~5
    ortho = Camera.fit(mesh, orthographic=True, aspect=2.0)
    assert ortho.is_orthographic
    for cam, aspect in [(c, 1.0), (front, 1.0), (ortho, 2.0)]:
        scene = Scene()
        scene.add(mesh)
        cov = covered(scene.render(cam, int(40 * aspect), 40, depth=True))
        assert cov.mean() > 0.2 and not (cov[0].any() or cov[-1].any() or cov[:, 0].any() or cov[:, -1].any())
    with pytest.raises(ValueError):
        Camera.fit(mesh, direction=(0, 0, 0))
    with pytest.raises(TypeError):
        Camera.fit("not a mesh")  # type: ignore[arg-type]


def test_fit_scene():
    scene = Scene()
    scene.add(Mesh(Mesh.cube(1.0).positions + np.float32([-3, 0, 0]), Mesh.cube(1.0).indices))
    scene.add(Mesh(Mesh.cube(1.0).positions + np.float32([3, 0, 0]), Mesh.cube(1.0).indices))
    c = Camera.fit(scene, direction=(0, 0, 1))
    np.testing.assert_allclose(c.target, (0, 0, 0), atol=1e-6)  # float32 centres of +-3.5 bounds
    frame = scene.render(c, 64, 64, depth=True)
    cov = covered(frame)
    assert cov[:, :32].any() and cov[:, 32:].any()  # both cubes are in view
    assert not (cov[:, 0].any() or cov[:, -1].any())
    with pytest.raises(ValueError, match="empty"):
        Camera.fit(Scene())


def test_fit_with_fov_zero_names_the_field_of_view():
    # The error should name the actual problem (the field of view), not a
    # consequence of it (an infinite camera distance).
    with pytest.raises(ValueError, match="field of view"):
        Camera.fit(Mesh.cube(), fov=0.0)


# ---------------------------------------------------------------- Scene


def test_scene_add_and_properties():
    red = Material(kd=(1, 0, 0))
    a, b = Mesh.cube(), Mesh.uv_sphere(1, 8, 4)
    key, fill = PointLight((1, 2, 3)), DirectionalLight((0, -1, 0))
    s = Scene(lights=[key], ambient=(0.5, 0.25, 0.0), background=0.125)
    s.add(a)
    s.add(b, red)
    s.add_light(fill)
    assert len(s.meshes) == 2
    assert s.meshes[0][0] is a and s.meshes[0][1] is None
    assert s.meshes[1][0] is b and s.meshes[1][1] == red
    assert s.lights[0] is key and s.lights[1] is fill and len(s.lights) == 2
    assert s.ambient == (0.5, 0.25, 0.0) and s.background == (0.125,) * 3
    assert repr(s).startswith("Scene(") and "meshes=2" in repr(s) and "lights=2" in repr(s)
    assert Scene().ambient == pytest.approx((0.2,) * 3, rel=F32) and Scene().background == (0.0,) * 3
    with pytest.raises(TypeError):
        s.add_light("a light")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        Scene(lights=[Material()])  # type: ignore[list-item]
    with pytest.raises(ValueError):
        Scene(ambient=-1.0)
    with pytest.raises(ValueError):
        Scene(background=(0, math.nan, 0))


def test_render_returns_a_frame():
    s = simple_scene()
    f = s.render(Camera.fit(s, aspect=48 / 32), 48, 32)
    assert isinstance(f, Frame)
    assert f.rgb.shape == (32, 48, 3) and f.rgb.dtype == np.uint8
    assert (f.width, f.height) == (48, 32)
    assert np.asarray(f) is f.rgb
    np.testing.assert_array_equal(np.asarray(f, dtype=np.float64), f.rgb.astype(np.float64))
    assert f.linear is None and f.depth is None
    assert repr(f) == "Frame(width=48, height=32, linear=False, depth=False)"
    g = s.render(Camera.fit(s, aspect=48 / 32), 48, 32, linear=True, depth=True)
    assert g.linear.shape == (32, 48, 3) and g.linear.dtype == np.float32
    assert g.depth.shape == (32, 48) and g.depth.dtype == np.float32
    np.testing.assert_array_equal(g.rgb, f.rgb)  # asking for more outputs does not change the image
    only_depth = s.render(Camera.fit(s, aspect=48 / 32), 48, 32, depth=True)
    assert only_depth.linear is None and only_depth.depth is not None


def test_row_zero_is_the_top_and_x_runs_right():
    scene = Scene(lights=[DirectionalLight((0, 0, -1))])
    scene.add(Mesh(Mesh.uv_sphere(0.5, 16, 8).positions + np.float32([1.2, 1.2, 0.0]), Mesh.uv_sphere(0.5, 16, 8).indices))
    f = scene.render(Camera((0.0, 0.0, 6.0)), 64, 48, depth=True)
    ys, xs = np.nonzero(covered(f))
    assert ys.size > 20
    assert ys.max() < 24, "an object above the centre must be in the upper half (row 0 is the top)"
    assert xs.min() >= 32, "an object right of the centre must be in the right half"
    # and the colour image agrees with the depth
    assert f.rgb[:24, 32:].any() and not f.rgb[24:].any() and not f.rgb[:, :32].any()


def test_depth_is_the_view_space_distance():
    scene = Scene()
    scene.add(quad(0.0, half=10.0))  # fills the whole view
    f = scene.render(Camera((0.0, 0.0, 3.0), fov=60.0, near=0.5, far=10.0), 40, 30, depth=True)
    # Each vertex's view depth is exactly 3 and the interpolation weights sum
    # to 1 in float32: 1e-5 is ~40 float32 ulps at 3.
    np.testing.assert_allclose(f.depth, 3.0, atol=1e-5)
    # a wide view: the ray to a corner pixel is longer, its depth along the camera axis is not
    g = scene.render(Camera((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), fov=90.0, near=0.5, far=10.0), 41, 41, depth=True)
    assert g.depth[20, 20] == pytest.approx(3.0, abs=1e-5)
    assert g.depth[0, 0] == pytest.approx(3.0, abs=1e-5)

    small = Scene()
    small.add(quad(-1.0, half=0.5))
    h = small.render(Camera((0.0, 0.0, 3.0)), 40, 40, depth=True)
    assert np.isposinf(h.depth[0, 0]) and np.isposinf(h.depth[-1, -1])  # empty: inf
    centre = h.depth[20, 20]
    assert centre == pytest.approx(4.0, abs=1e-5)  # the same float32 interpolation bound as above
    assert np.all(np.isposinf(h.depth) | (np.abs(h.depth - 4.0) < 1e-5))


def test_nearer_surface_wins():
    scene = Scene()
    scene.add(quad(-1.0, half=2.0), Material(kd=(1, 0, 0), ks=0))
    scene.add(quad(0.5, half=0.5), Material(kd=(0, 1, 0), ks=0))  # in front, drawn second
    scene.add(quad(-2.0, half=0.5), Material(kd=(0, 0, 1), ks=0))  # behind, drawn last
    f = scene.render(Camera((0.0, 0.0, 3.0)), 40, 40, depth=True, linear=True)
    assert f.linear[20, 20, 1] > 0 and f.linear[20, 20, 0] == 0 and f.linear[20, 20, 2] == 0
    assert f.depth[20, 20] == pytest.approx(2.5, abs=1e-5)  # float32 interpolation, as in test_depth_is_the_view_space_distance


def test_triangles_hidden_behind_what_is_drawn_are_dropped_with_the_same_image():
    """The coarse depth (rust/raster/coarse.rs): the blue quad lies wholly
    behind the red one drawn first, which fills the frame, so both its
    triangles are dropped before set-up, counted as drawn and as occluded.
    ``error_bounds=True`` turns the dropping off (every triangle's bounds are
    wanted); the image and depth must be the same bit for bit (tolerance 0)."""
    scene = Scene()
    scene.add(quad(-1.0, half=2.0), Material(kd=(1, 0, 0), ks=0))
    scene.add(quad(0.5, half=0.5), Material(kd=(0, 1, 0), ks=0))
    scene.add(quad(-2.0, half=0.5), Material(kd=(0, 0, 1), ks=0))
    camera = Camera((0.0, 0.0, 3.0))
    dropping = scene.render(camera, 40, 40, depth=True, shading="flat")
    kept = scene.render(camera, 40, 40, depth=True, shading="flat", error_bounds=True)
    assert [r["occluded"] for r in dropping.report] == [0, 0, 2]
    assert [r["occluded"] for r in kept.report] == [0, 0, 0]
    assert [r["flat"] for r in dropping.report] == [r["flat"] for r in kept.report] == [2, 2, 2]
    np.testing.assert_array_equal(dropping.rgb, kept.rgb)
    np.testing.assert_array_equal(dropping.depth, kept.depth)
    assert not np.any(np.all(dropping.rgb == [0, 0, 255], axis=-1))  # and no blue: it is hidden


def test_linear_is_unclamped():
    scene = Scene(lights=[DirectionalLight((0, 0, -1), diffuse=4.0)], ambient=0.0)
    scene.add(quad(0.0, half=10.0), Material(kd=0.5, ks=0.0))
    f = scene.render(Camera((0.0, 0.0, 3.0)), 16, 16, linear=True)
    # kd * Ld * N.L = 0.5 * 4 * 1 = 2, exact in float32 (no specular, no ambient)
    np.testing.assert_allclose(f.linear, 2.0, rtol=F32)
    assert np.all(f.rgb == 255)


def test_background_fills_empty_pixels():
    scene = Scene(background=(0.2, 0.4, 0.6))
    scene.add(quad(0.0, half=0.25))
    f = scene.render(Camera((0.0, 0.0, 3.0)), 32, 32, linear=True, depth=True)
    empty = ~covered(f)
    assert empty.sum() > 500
    # round(c * 255): 51, 102, 153
    assert np.all(f.rgb[empty] == [51, 102, 153])
    np.testing.assert_array_equal(f.linear[empty], np.broadcast_to(np.float32([0.2, 0.4, 0.6]), (int(empty.sum()), 3)))


@pytest.mark.parametrize("kwargs", [dict(shading="smooth"), dict(shading="Phong"), dict(shading=""), dict(specular="cook-torrance"), dict(specular="")])
def test_invalid_shading_strings(kwargs):
    s = simple_scene()
    with pytest.raises(ValueError, match="shading|specular"):
        s.render(Camera(), 8, 8, **kwargs)


@pytest.mark.parametrize("size", [(0, 10), (10, 0), (-1, 10), (10, -5), (100000, 100000), (1, 2**40)])
def test_invalid_image_sizes_fail_quickly(size):
    s = simple_scene()
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="size"):
        s.render(Camera(), *size)
    # A generous bound, not a speed measurement: the size must be refused
    # before anything is allocated (10^10 pixels would take far longer or fail).
    assert time.perf_counter() - t0 < 2.0


@pytest.mark.parametrize("threads", [0, -1, 100000])
def test_invalid_thread_counts(threads):
    with pytest.raises(ValueError, match="threads"):
        simple_scene().render(Camera(), 8, 8, threads=threads)


def test_all_shading_modes_render_and_differ():
    s = simple_scene(Mesh.uv_sphere(1.0, 10, 6))
    c = Camera.fit(s)
    images = {mode: s.render(c, 48, 48, shading=mode).rgb for mode in ("flat", "gouraud", "phong")}
    assert not np.array_equal(images["flat"], images["gouraud"])
    assert not np.array_equal(images["gouraud"], images["phong"])
    assert not np.array_equal(images["flat"], images["phong"])


def test_thread_count_does_not_change_the_image():
    scene = Scene(lights=[PointLight((3, 4, 4), attenuation=(1, 0.02, 0.005)), SpotLight((-2, 4, 1), (0.5, -1, -0.3), 20, 35)])
    scene.add(Mesh.uv_sphere(0.9, 40, 20), Material(kd=(0.85, 0.25, 0.2), ks=0.6, shininess=60))
    torus = Mesh.torus(0.75, 0.28, 40, 16)
    scene.add(Mesh(torus.positions + np.float32([1.2, 0.2, -0.6]), torus.indices), Material(kd=(0.2, 0.6, 0.85)))
    floor = Mesh.plane(8.0, 8)
    scene.add(Mesh(floor.positions - np.float32([0, 0.9, 0]), floor.indices))
    camera = Camera((0.0, 2.0, 6.0), (0.0, -0.2, 0.0), fov=45.0, near=0.5, far=30.0)
    # Two-sided too: at two threads Gouraud lights only the vertices of the
    # closed meshes' triangles that binning keeps, at one every vertex; at
    # both, a closed mesh's vertices on their front alone.
    for mode, two_sided in [(m, t) for m in ("flat", "gouraud", "phong") for t in (False, True)]:
        one = scene.render(camera, 160, 120, shading=mode, threads=1, linear=True, depth=True, two_sided=two_sided)
        two = scene.render(camera, 160, 120, shading=mode, threads=2, linear=True, depth=True, two_sided=two_sided)
        assert np.array_equal(one.rgb, two.rgb), (mode, two_sided)
        assert np.array_equal(one.linear, two.linear), (mode, two_sided)
        assert np.array_equal(one.depth, two.depth), (mode, two_sided)  # inf == inf; there is no NaN


def test_options_change_the_image():
    # each option, where it should matter, changes something
    s = simple_scene(Mesh.uv_sphere(1.0, 16, 8))
    c = Camera((0.0, 0.0, 3.0))
    base = s.render(c, 48, 48).rgb
    assert not np.array_equal(base, s.render(c, 48, 48, specular="phong").rgb)
    assert not np.array_equal(base, s.render(c, 48, 48, local_viewer=False).rgb)
    np.testing.assert_array_equal(base, s.render(c, 48, 48, local_viewer=True).rgb)  # the perspective default


def test_two_sided_and_culling():
    # The quad faces +z; seen from -z it is a back face, lit from the camera's side.
    scene = Scene(lights=[DirectionalLight((0, 0, 1))], ambient=0.1)
    scene.add(quad(0.0, half=0.5), Material(kd=0.8, ks=0.0))
    behind = Camera((0.0, 0.0, -3.0))
    one = scene.render(behind, 32, 32, linear=True, depth=True)
    two = scene.render(behind, 32, 32, linear=True, depth=True, two_sided=True)
    culled = scene.render(behind, 32, 32, depth=True, cull_back_faces=True)
    cov = covered(one)
    assert cov.sum() > 50
    # ambient only (ka La = 0.8 * 0.1), and lit with the flipped normal (+ kd * 1)
    np.testing.assert_allclose(one.linear[cov], 0.08, rtol=F32)
    np.testing.assert_allclose(two.linear[cov], 0.88, rtol=F32)
    assert not covered(culled).any()
    front = scene.render(Camera((0.0, 0.0, 3.0)), 32, 32, depth=True, cull_back_faces=True)
    assert covered(front).sum() == cov.sum()  # front faces are not culled


# ---------------------------------------------------------------- PNG output


def test_frame_save_writes_a_png_that_reads_back(tmp_path, png):
    s = simple_scene(Mesh.torus(), background=(0.1, 0.2, 0.3))
    f = s.render(Camera.fit(s, aspect=40 / 24), 40, 24)
    out = tmp_path / "frame.png"
    f.save(out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = out.read_bytes()
    assert data[12:16] == b"IHDR" and struct.unpack(">II", data[16:24]) == (40, 24)
    assert png.size(out) == (40, 24)
    np.testing.assert_array_equal(png.read(out), f.rgb)
    try:
        from PIL import Image
    except ImportError:
        pass
    else:
        np.testing.assert_array_equal(np.asarray(Image.open(out).convert("RGB")), f.rgb)
    f.save(str(tmp_path / "as_str.png"))
    assert (tmp_path / "as_str.png").read_bytes() == data
    assert sorted(p.name for p in tmp_path.iterdir()) == ["as_str.png", "frame.png"]  # no temporary files left


def test_write_png(tmp_path, png):
    rgb = np.arange(5 * 7 * 3, dtype=np.uint8).reshape(5, 7, 3)
    raster.write_png(tmp_path / "a.png", rgb)
    assert png.size(tmp_path / "a.png") == (7, 5)
    np.testing.assert_array_equal(png.read(tmp_path / "a.png"), rgb)
    view = np.ascontiguousarray(rgb[:, ::-1])  # any C-ordered uint8 array
    raster.write_png(tmp_path / "b.png", view)
    np.testing.assert_array_equal(png.read(tmp_path / "b.png"), view)
    with pytest.raises(ValueError, match="C = 1 to 4"):
        raster.write_png(tmp_path / "c.png", np.zeros((4, 4, 5), dtype=np.uint8))
    with pytest.raises(TypeError, match="uint8 or uint16"):
        raster.write_png(tmp_path / "c.png", np.zeros((4, 4, 3), dtype=np.float32))
    assert not (tmp_path / "c.png").exists()
    # Grey, grey and alpha, RGBA; 8 and 16 bits.
    for shape in ((5, 7), (5, 7, 2), (5, 7, 4)):
        for dtype, top in ((np.uint8, 255), (np.uint16, 65535)):
            image = (np.arange(np.prod(shape)).reshape(shape) * 977 % (top + 1)).astype(dtype)
            raster.write_png(tmp_path / "d.png", image)
            np.testing.assert_array_equal(png.read(tmp_path / "d.png").reshape(shape), image)


def test_save_into_a_missing_folder_raises_and_leaves_nothing(tmp_path):
    f = simple_scene().render(Camera(), 8, 8)
    target = tmp_path / "missing" / "out.png"
    with pytest.raises(OSError, match="missing"):
        f.save(target)
    assert not target.exists() and not target.parent.exists()
    assert list(tmp_path.iterdir()) == []


def test_failed_save_leaves_no_partial_file(tmp_path):
    f = simple_scene().render(Camera(), 8, 8)
    folder = tmp_path / "a_folder"
    folder.mkdir()
    with pytest.raises(OSError):
        f.save(folder)  # the target is a directory: the final rename fails
    assert folder.is_dir() and list(folder.iterdir()) == []
    assert [p.name for p in tmp_path.iterdir()] == ["a_folder"]  # no temporary file left beside it


# ---------------------------------------------------------------- GIL and Ctrl-C


def test_render_releases_the_gil():
    mesh = Mesh.uv_sphere(1.0, 512, 294)
    assert mesh.num_triangles == 300032
    scene = Scene(lights=[PointLight((2.0, 3.0, 4.0))])
    scene.add(mesh)
    camera = Camera.fit(scene)
    scene.render(camera, 64, 64)  # warm up (thread pool, page faults)

    def count_until(stop: threading.Event, counter: list) -> None:
        while not stop.is_set():
            counter[0] += 1

    # The main thread's counting rate on its own (a timer thread, asleep, stops it).
    alone = [0]
    stop = threading.Event()
    timer = threading.Timer(0.2, stop.set)
    t0 = time.perf_counter()
    timer.start()
    count_until(stop, alone)
    rate = alone[0] / (time.perf_counter() - t0)

    counter = [0]
    done = threading.Event()
    result: dict[str, float] = {}

    def work():
        before = counter[0]
        t = time.perf_counter()
        scene.render(camera, 1024, 1024, threads=1)
        result["seconds"] = time.perf_counter() - t
        result["counted"] = counter[0] - before
        done.set()

    worker = threading.Thread(target=work)
    worker.start()
    count_until(done, counter)
    worker.join()
    expected = rate * result["seconds"]
    # A relative check, not a timing assertion: had the render held the GIL,
    # the main thread could count only in one GIL switch interval (5 ms), about
    # 1% of the render. Released, it counts at nearly its own rate (less the
    # 50 ms signal checks and the CPU it shares with the render); 20% leaves
    # room for a busy machine.
    assert result["counted"] > 0.2 * expected, (result, rate)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process is POSIX")
def test_ctrl_c_interrupts_a_render():
    code = (
        "import raster\n"
        "scene = raster.Scene(lights=[raster.PointLight((2, 3, 4))])\n"
        "scene.add(raster.Mesh.uv_sphere(1, 1024, 512))\n"
        "camera = raster.Camera.fit(scene)\n"
        "print('ready', flush=True)\n"
        "while True:\n"
        "    scene.render(camera, 2048, 2048)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        import selectors

        with selectors.DefaultSelector() as sel:
            sel.register(proc.stdout, selectors.EVENT_READ)
            assert sel.select(timeout=60), "the child never printed 'ready'"
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(0.5)  # let it get well into a render
        assert proc.poll() is None
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        # A behaviour check with a generous bound, not a speed measurement:
        # the render must notice Ctrl-C (it checks every 50 ms), not finish the loop.
        _, err = proc.communicate(timeout=10)
        elapsed = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode != 0
    assert "KeyboardInterrupt" in err, err
    assert elapsed < 10


# ---------------------------------------------------------------- packaging


def test_type_stubs_ship_in_the_package():
    pkg = Path(raster.__file__).resolve().parent
    stub = pkg / "_raster.pyi"
    assert stub.is_file() and (pkg / "py.typed").is_file()
    text = stub.read_text()
    for name in ("class Mesh", "class Scene", "class Camera", "class Frame", "class ObjError", "def write_png"):
        assert name in text


@pytest.mark.parametrize("name", raster.__all__)
def test_public_names_have_docstrings(name):
    obj = getattr(raster, name)
    assert obj.__doc__ and obj.__doc__.strip(), f"raster.{name} has no docstring"


def test_module_docstring_and_version():
    assert raster.__doc__ and "Scene" in raster.__doc__
    assert isinstance(raster.__version__, str) and raster.__version__
    assert set(raster.__all__) <= set(dir(raster))
