"""Stability where methods fail: the renderer's behaviour at the edges of
its equations and inputs.

Every test states in its docstring what the correct behaviour is, and
asserts it. Across all of them: no crash, no hang, no NaN (checked in the
float32 ``linear`` and ``depth`` outputs, since clamping to 8 bits would hide
a NaN), no wrong exception type.

What is tested elsewhere and not repeated here: watertightness and the
fill rule (Rust, per-pixel counters through the real pipeline, in
rust/render.rs and rust/raster/setup.rs); most malformed-OBJ errors (index 0,
out-of-range and negative indices, two-vertex faces, NaN coordinates, binary
data, missing MTL), API validation (attenuation (0, 0, 0), spot inner > outer
and zero spot direction, materials, cameras with a NaN eye, eye == target, up
parallel to the view, 100000x100000 images), Ctrl-C, failed saves leaving no
file, and threads=1 vs 2 (tests/test_api.py, tests/test_cli.py); colour
agreement with the reference (tests/test_agreement.py). docs/stability.md
quotes the figures measured here (depth resolution, the 5M-triangle peak).

Tolerances, unless a test says otherwise:

* ``F32_REL = 2e-6``: the core lights in float32 (ulp 2^-23 = 1.2e-7
  relative); a colour is a sum of a handful of products, each rounded, so a
  few ulps (we allow ~16) separate two evaluations of the same equation in a
  different order or from a float32-renormalised normal.
* ``F32_ABS = 2e-6``: the same, absolute, for colours near zero.
* Exact equality (bit for bit) wherever the pipeline does the same
  arithmetic on the same inputs: that is a promise of the design (docs/pipeline.md),
  not a numerical coincidence.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from raster import Camera, DirectionalLight, Material, Mesh, ObjError, PointLight, Scene, SpotLight

MODES = ("flat", "gouraud", "phong")
F32_REL = 2e-6
F32_ABS = 2e-6


# ====================================================================== helpers


def check_sane(frame) -> None:
    """The invariants every render must meet: linear colour finite (no NaN,
    no inf), depth finite or +inf (empty pixels), never NaN."""
    assert frame.linear is not None and frame.depth is not None
    assert not np.isnan(frame.linear).any(), "NaN in the linear colour"
    assert np.isfinite(frame.linear).all(), "an infinite linear colour"
    assert not np.isnan(frame.depth).any(), "NaN in the depth"
    assert np.all(np.isfinite(frame.depth) | np.isposinf(frame.depth)), "-inf in the depth"


def render(scene: Scene, camera: Camera, width: int, height: int, **kw):
    """Render with linear and depth, and check the invariants."""
    frame = scene.render(camera, width, height, linear=True, depth=True, **kw)
    check_sane(frame)
    return frame


def covered(frame) -> np.ndarray:
    return np.isfinite(frame.depth)


def assert_identical(a, b, what: str = "") -> None:
    """Bit-identical frames: rgb, and linear and depth compared as bit patterns
    (so -0.0 != 0.0 and any NaN payload would show)."""
    np.testing.assert_array_equal(a.rgb, b.rgb, err_msg=f"rgb {what}")
    np.testing.assert_array_equal(a.linear.view(np.uint32), b.linear.view(np.uint32), err_msg=f"linear {what}")
    np.testing.assert_array_equal(a.depth.view(np.uint32), b.depth.view(np.uint32), err_msg=f"depth {what}")


def emissive(rgb) -> Material:
    """A material whose colour is exactly its emission (no reflectance at all)."""
    return Material(kd=0.0, ka=0.0, ks=0.0, ke=rgb)


def write(path: Path, data) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def snapped_area2(camera: Camera, positions, width: int, height: int) -> int:
    """docs/pipeline.md 4: twice the signed window area of a triangle after
    snapping to 1/256 pixel (for vertices in front of the camera)."""
    m = camera.projection_matrix(width / height) @ camera.view_matrix()
    xy = []
    for p in np.asarray(positions, dtype=np.float32).astype(np.float64):
        c = m @ np.append(p, 1.0)
        xw = (c[0] / c[3] + 1.0) * (width / 2)
        yw = (1.0 - c[1] / c[3]) * (height / 2)
        xy.append((math.floor(256 * xw + 0.5), math.floor(256 * yw + 0.5)))
    (x0, y0), (x1, y1), (x2, y2) = xy
    return (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)


def pixel_camera(size: int) -> Camera:
    """An orthographic camera on +z for a size x size image in which one world
    unit is one pixel: pixel (i, j) has its centre at world
    (i + 0.5 - size/2, size/2 - j - 0.5, 0). Every coordinate used with it is a
    multiple of 1/256, so the snap is exact."""
    return Camera.orthographic((0.0, 0.0, 5.0), (0.0, 0.0, 0.0), height=float(size), near=0.0, far=10.0)


def window_to_world(x: float, y: float, size: int) -> list[float]:
    return [x - size / 2, size / 2 - y, 0.0]


@pytest.fixture(scope="module")
def reference():
    """raster.reference, or a skip where it is absent or does not import."""
    try:
        from raster import reference as ref
    except Exception as e:  # absent or broken: the comparison cannot run
        pytest.skip(f"raster.reference is not importable: {type(e).__name__}: {e}")
    if not hasattr(ref, "render"):
        pytest.skip("raster.reference has no render()")
    return ref


# ====================================================================== geometry: degenerate triangles


def _sphere_with_degenerates():
    """A sphere, and the same sphere with degenerate triangles appended and
    prepended: a point (i, i, i), repeated vertices (i, i, j), (i, j, j), a
    collinear triangle through two of the sphere's own vertices (pole, v,
    2v - pole, exactly collinear in float64), a collinear and a
    zero-area (duplicated position) triangle of new vertices in front of the
    sphere, and a sliver of tiny but non-zero area (1e-7 high) whose snapped
    window area is zero."""
    sphere = Mesh.uv_sphere(1.0, 24, 12)
    p = sphere.positions.astype(np.float32)
    tris = sphere.indices.astype(np.int64)
    base = Mesh(p, tris)  # averaged normals (the procedural sphere has analytic ones)
    n = len(p)
    # Two vertices of a triangle facing the camera on +z.
    k = int(np.argmax(p[tris[:, 0], 2] + p[tris[:, 1], 2]))
    i, j = int(tris[k, 0]), int(tris[k, 1])
    pole = int(np.argmax(p[:, 1]))
    # A vertex with y in [0.5, 1]: 2v - pole is then exact in float32 (Sterbenz).
    v = int(next(q for q in range(n) if 0.5 <= p[q, 1] < 1.0 and p[q, 2] > 0))
    c = (2 * p[v].astype(np.float64) - p[pole]).astype(np.float32)
    assert np.array_equal(c.astype(np.float64), 2 * p[v].astype(np.float64) - p[pole])
    extra = np.float32(
        [
            c,  # n
            [-0.5, -0.25, 2.0], [0.0, 0.0, 2.0], [0.5, 0.25, 2.0],  # n+1..n+3: collinear
            [0.3, -0.4, 2.0], [0.3, -0.4, 2.0], [-0.2, 0.5, 2.0],  # n+4..n+6: a duplicated position
            [-0.6, 0.1, 2.0], [0.6, 0.1, 2.0], [0.0, 0.1000001, 2.0],  # n+7..n+9: the sliver
        ]
    )
    positions = np.concatenate([p, extra])
    degenerate = np.array(
        [[i, i, i], [i, i, j], [i, j, j], [j, i, i], [pole, v, n], [n + 1, n + 2, n + 3], [n + 4, n + 5, n + 6], [n + 7, n + 8, n + 9]]
    )
    # Preconditions: all but the sliver have zero float64 area; the sliver has a
    # non-zero one (so it is a real triangle to the normal averaging and to
    # face_normal) but a zero snapped area at the test's camera.
    q = positions.astype(np.float64)
    area = np.linalg.norm(np.cross(q[degenerate[:, 1]] - q[degenerate[:, 0]], q[degenerate[:, 2]] - q[degenerate[:, 0]]), axis=1)
    assert np.all(area[:-1] == 0.0) and area[-1] > 0.0, area
    return base, positions, tris, degenerate


DEGENERATE_CAMERA = Camera((0.0, 0.0, 4.0), (0.0, 0.0, 0.0), fov=45.0, near=0.1, far=20.0)
DEGENERATE_LIGHTS = [PointLight((2.0, 3.0, 4.0), attenuation=(1.0, 0.05, 0.01)), DirectionalLight((-0.3, -0.5, -1.0), diffuse=0.5)]


@pytest.mark.parametrize("mode", MODES)
def test_degenerate_triangles_change_nothing(mode):
    """Zero-area triangles (a point, repeated vertices, collinear vertices, a
    duplicated position) are not drawn (SPEC.md), contribute nothing to the
    averaged vertex normals of the vertices they share with real triangles
    (docs/pipeline.md 1), and a sliver thinner than the 1/256-pixel snap is not
    drawn either. So a mesh with them added, before or after its real
    triangles, renders bit for bit as the mesh without them: rgb, linear and
    depth, in every shading mode; its own vertices keep their normals exactly."""
    base, positions, tris, degenerate = _sphere_with_degenerates()
    assert snapped_area2(DEGENERATE_CAMERA, positions[degenerate[-1]], 64, 48) == 0  # the sliver snaps flat
    after = Mesh(positions, np.concatenate([tris, degenerate]))
    before = Mesh(positions, np.concatenate([degenerate, tris]))
    n = base.num_vertices
    np.testing.assert_array_equal(after.vertex_normals[:n], base.vertex_normals)
    np.testing.assert_array_equal(before.vertex_normals[:n], base.vertex_normals)

    def frame(*meshes):
        scene = Scene(lights=DEGENERATE_LIGHTS, ambient=0.1)
        for m in meshes:
            scene.add(m, Material(kd=(0.7, 0.5, 0.3), ks=0.5, shininess=40.0))
        return render(scene, DEGENERATE_CAMERA, 64, 48, shading=mode)

    want = frame(base)
    assert covered(want).sum() > 500
    assert_identical(frame(after), want, "degenerates appended")
    assert_identical(frame(before), want, "degenerates prepended")
    # and as a mesh of their own, drawn before or after the sphere
    only = Mesh(positions, degenerate)
    assert_identical(frame(base, only), want, "a degenerate mesh drawn after")
    assert_identical(frame(only, base), want, "a degenerate mesh drawn before")
    alone = frame(only)
    assert not covered(alone).any() and np.all(alone.linear == 0.0) and np.all(alone.rgb == 0)


@pytest.mark.parametrize("mode", MODES)
def test_a_sliver_of_tiny_area_draws_exactly_its_pixel_centres(mode):
    """A sliver of non-zero area 13/256 pixel^2 (1/256 pixel high, 26 pixels
    long) whose long horizontal top edge runs through a row of pixel centres:
    by the top-left rule those centres are inside (a top edge), so it draws a
    one-pixel line in that row and nothing else, with finite colours equal to
    those of a large quad in the same plane (same face normal; flat, Gouraud
    and Phong all see the normal +z; the light is directional and the viewer
    infinite, so the colour does not depend on position)."""
    size = 32
    cam = pixel_camera(size)
    # window (2.5, 10.5) -> (28.5, 10.5) and (15.5, 10.5 + 1/256): counter-clockwise seen from +z
    sliver = np.float32([window_to_world(2.5, 10.5, size), window_to_world(15.5, 10.5 + 1 / 256, size), window_to_world(28.5, 10.5, size)])
    assert snapped_area2(cam, sliver, size, size) != 0
    material = Material(kd=0.6, ks=0.4, shininess=8.0)
    lights = [DirectionalLight((0.2, -0.3, -1.0))]
    scene = Scene(lights=lights)
    scene.add(Mesh(sliver, [[0, 1, 2]]), material)
    f = render(scene, cam, size, size, shading=mode)
    cov = covered(f)
    rows, cols = np.nonzero(cov)
    assert set(rows.tolist()) == {10}, rows
    assert set(range(3, 28)) <= set(cols.tolist()) <= set(range(2, 29)), cols
    quad = Scene(lights=lights)
    quad.add(Mesh(np.float32([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0]]), [[0, 1, 2], [0, 2, 3]]), material)
    g = render(quad, cam, size, size, shading=mode)
    np.testing.assert_allclose(f.linear[cov], g.linear[cov], rtol=F32_REL, atol=F32_ABS)
    np.testing.assert_allclose(f.depth[cov], 5.0, rtol=1e-6)  # the plane z = 0 is 5 from the eye
    assert np.all(f.rgb[~cov] == 0)


# ====================================================================== geometry: the near plane and behind the camera

# Camera at the origin looking down -z, 90 degrees, near 0.5: the horizon is
# the middle of the 30 rows (between rows 14 and 15).
NEAR_CAMERA = Camera((0.0, 0.0, 0.0), (0.0, 0.0, -1.0), fov=90.0, near=0.5, far=100.0)
NEAR_W, NEAR_H = 40, 30
NEAR_CASES = {
    # wholly behind the camera: projected naively (dividing by a negative w) it would cover the screen
    "behind": (np.float32([[-50, -50, 5], [50, -50, 5], [0, 50, 5]]), [[0, 1, 2]]),
    "behind_small": (np.float32([[-1, -1, 3], [1, -1, 3], [0, 1, 3]]), [[0, 1, 2]]),
    # a ground plane y = -1 from 1000 in front to 1000 behind
    "ground": (np.float32([[-1000, -1, -1000], [1000, -1, -1000], [1000, -1, 1000], [-1000, -1, 1000]]), [[0, 2, 1], [0, 3, 2]]),
    # crossing the near plane, a piece of ground and a wall
    "cross_near_ground": (np.float32([[-3, -1, -1.5], [3, -1, -1.5], [0, -1, 5]]), [[0, 2, 1]]),
    "cross_near_wall": (np.float32([[0.3, -2, -5], [0.3, 2, -5], [0.3, 0, 3]]), [[0, 1, 2]]),
    # a vertex in the camera plane (w = 0), off the axis
    "w_zero": (np.float32([[-1, -0.5, -3], [1, -0.5, -3], [0.5, 0.7, 0]]), [[0, 1, 2]]),
    # a vertex exactly at the camera position: the triangle's plane contains the eye
    "at_eye": (np.float32([[-1, -0.5, -3], [1, -0.5, -3], [0, 0, 0]]), [[0, 1, 2]]),
    # a fan around the eye, every triangle with a vertex at it, plus a real triangle behind it
    "fan_at_eye": (
        np.float32([[0, 0, 0], [-2, -2, -4], [2, -2, -4], [2, 2, -4], [-2, 2, -4], [-3, -3, -6], [3, -3, -6], [0, 3, -6]]),
        [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1], [5, 6, 7]],
    ),
}


def _near_scene(name: str) -> Scene:
    p, i = NEAR_CASES[name]
    scene = Scene(lights=[PointLight((0.0, 2.0, -2.0), attenuation=(1.0, 0.1, 0.0)), DirectionalLight((0.0, -1.0, -0.3))])
    scene.add(Mesh(p, i), Material(ks=0.5, shininess=30.0))
    return scene


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", list(NEAR_CASES))
def test_near_plane_and_behind_the_camera(name, mode):
    """Triangles are clipped at the near plane (SPEC.md): nothing behind the
    camera is ever drawn, so every drawn pixel has a view depth >= near, and
    no NaN appears even where a vertex has w = 0 or sits at the eye (where the
    local viewer vector is undefined). Per case: wholly behind draws nothing;
    the ground plane that extends behind the camera draws only below the
    horizon, at the depth of the ray's hit, 15 / (j + 0.5 - 15) for row j; a
    triangle whose plane contains the eye is seen edge on and covers at most
    a one-pixel line (none here)."""
    f = render(_near_scene(name), NEAR_CAMERA, NEAR_W, NEAR_H, shading=mode)
    cov = covered(f)
    near = NEAR_CAMERA.near
    # Depth is interpolated with float32 weights: 1e-5 relative.
    assert np.all(f.depth[cov] >= near * (1 - 1e-5)), f.depth[cov].min()
    if name.startswith("behind") or name == "at_eye":
        assert not cov.any(), cov.sum()
        assert np.all(f.linear == 0.0)
    elif name == "fan_at_eye":
        # Only the triangle at z = -6 shows: its pixels are at depth 6.
        assert cov.sum() > 100
        np.testing.assert_allclose(f.depth[cov], 6.0, rtol=1e-5)
    elif name == "ground":
        assert not cov[:15].any(), "the ground was drawn above the horizon"
        assert cov[15:].all(), "every row below the horizon sees the ground within the far plane"
        rows = np.arange(15, NEAR_H)
        want = 15.0 / (rows + 0.5 - 15.0)
        # 5e-3 relative: the clipped corners are snapped by up to 1/512 pixel,
        # which tilts the rasterised plane; at row 15 (depth 30) depth changes
        # by depth^2 / 15 = 60 per row, so 1/512 row is 0.4% (measured: 0.12%).
        np.testing.assert_allclose(f.depth[15:], np.broadcast_to(want[:, None], (NEAR_H - 15, NEAR_W)), rtol=5e-3)
    else:
        assert cov.sum() > 10, (name, cov.sum())
        if name == "cross_near_ground":
            assert not cov[:15].any(), "drawn above the horizon: wrapped from behind the camera"
        if name == "cross_near_wall":
            assert not cov[:, :20].any(), "the wall at x = +0.3 drawn left of centre: wrapped from behind the camera"


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", list(NEAR_CASES))
def test_near_plane_coverage_matches_the_reference(reference, name, mode):
    """The clipped, snapped coverage is exact (docs/pipeline.md 3-4), so the
    core and the NumPy reference cover exactly the same pixels."""
    scene = _near_scene(name)
    f = render(scene, NEAR_CAMERA, NEAR_W, NEAR_H, shading=mode)
    g = reference.render(scene, NEAR_CAMERA, NEAR_W, NEAR_H, shading=mode, linear=True, depth=True)
    np.testing.assert_array_equal(covered(f), np.isfinite(g.depth))


def test_sliver_coverage_matches_the_reference(reference):
    """The one-pixel sliver line of test_a_sliver_of_tiny_area... covers the same pixels in the reference."""
    size = 32
    cam = pixel_camera(size)
    sliver = np.float32([window_to_world(2.5, 10.5, size), window_to_world(15.5, 10.5 + 1 / 256, size), window_to_world(28.5, 10.5, size)])
    scene = Scene(lights=[DirectionalLight((0.2, -0.3, -1.0))])
    scene.add(Mesh(sliver, [[0, 1, 2]]))
    f = render(scene, cam, size, size)
    g = reference.render(scene, cam, size, size, depth=True)
    np.testing.assert_array_equal(covered(f), np.isfinite(g.depth))


# ====================================================================== depth: coplanar surfaces


def _facing_quad(z: float, half: float, divisions: int = 1) -> Mesh:
    """A square grid in the plane z = `z` facing +z."""
    xs = np.linspace(-half, half, divisions + 1)
    gx, gy = np.meshgrid(xs, xs)
    p = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1).astype(np.float32)
    t = []
    for r in range(divisions):
        for c in range(divisions):
            a = r * (divisions + 1) + c
            b, d, e = a + 1, a + divisions + 1, a + divisions + 2
            t += [[a, b, e], [a, e, d]] if (r + c) % 2 == 0 else [[a, b, d], [b, e, d]]
    return Mesh(p, t)


def _tilted(mesh: Mesh, degrees: float) -> Mesh:
    a = math.radians(degrees)
    rot = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    return Mesh((mesh.positions.astype(np.float64) @ rot.T).astype(np.float32), mesh.indices)


RED, GREEN = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)


def shows(frame, colour) -> np.ndarray:
    """Pixels showing the emissive RED or GREEN surface: its channel near 1
    (Gouraud interpolates 1 * b0 + 1 * b1 + 1 * b2, which is 1 only to float32
    rounding) and the other channel exactly 0."""
    on, off = (0, 1) if colour == RED else (1, 0)
    return (np.abs(frame.linear[..., on] - 1.0) < 1e-6) & (frame.linear[..., off] == 0.0)


COPLANAR_CAMERA = Camera((0.3, 0.2, 3.0), (0.0, 0.0, 0.0), fov=50.0, near=0.5, far=20.0)


def _coplanar(first: Mesh, second: Mesh, **kw):
    scene = Scene(ambient=0.0)
    scene.add(first, emissive(RED))
    scene.add(second, emissive(GREEN))
    return render(scene, COPLANAR_CAMERA, 64, 64, **kw)


@pytest.mark.parametrize("mode", MODES)
def test_coplanar_surfaces_facing_the_camera_first_drawn_wins(mode):
    """Two overlapping coplanar meshes facing an on-axis camera, triangulated
    differently: every vertex of both is at the same view depth, so has the
    same NDC depth, and every fragment of both ties exactly. The depth test is
    `less` and ties keep what is there, so the first mesh drawn is seen
    wherever both cover (and each where only it covers), with any thread
    count; swapping the order swaps the result."""
    shift = np.float32([0.4375, 0.125, 0.0])  # exact in binary: the vertices stay at z = 0
    a = Mesh(_facing_quad(0.0, 1.0, 1).positions - shift, _facing_quad(0.0, 1.0, 1).indices)
    b = Mesh(_facing_quad(0.0, 0.8, 5).positions + shift, _facing_quad(0.0, 0.8, 5).indices)
    cam = Camera((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), fov=50.0, near=0.5, far=20.0)

    def frame(meshes, threads=None):
        scene = Scene(ambient=0.0)
        for m, colour in meshes:
            scene.add(m, emissive(colour))
        return render(scene, cam, 64, 64, shading=mode, threads=threads)

    in_a, in_b = covered(frame([(a, RED)])), covered(frame([(b, GREEN)]))
    both = in_a & in_b
    assert both.sum() > 300 and (in_a & ~in_b).sum() > 300 and (in_b & ~in_a).sum() > 300
    for threads in (1, 2, None):
        f = frame([(a, RED), (b, GREEN)], threads)
        g = frame([(b, GREEN), (a, RED)], threads)
        assert np.all(shows(f, RED)[in_a]) and np.all(shows(f, GREEN)[in_b & ~in_a]), "drawn first, red wins every exact tie"
        assert np.all(shows(g, GREEN)[in_b]) and np.all(shows(g, RED)[in_a & ~in_b]), "drawn first, green wins every exact tie"


@pytest.mark.parametrize("mode", MODES)
def test_the_same_mesh_twice_first_drawn_wins_everywhere(mode):
    """The same tilted mesh added twice: each fragment's depth is computed by
    the same arithmetic from the same vertices, so the two tie bit for bit at
    every pixel and the first drawn wins everywhere, from any viewpoint."""
    m = _tilted(_facing_quad(0.0, 1.0, 4), 55.0)
    f = _coplanar(m, m, shading=mode)
    cov = covered(f)
    assert cov.sum() > 500
    assert np.all(shows(f, RED)[cov])


def _card(back_first: bool) -> Mesh:
    """A square card at z = 0 modelled twice, once each way round: the layer
    facing +z (counter-clockwise seen from +z) coloured GREEN, the one facing
    -z RED; ``back_first``: the -z layer comes first in the mesh. The same
    positions and triangles, each wound the other way, so every fragment of
    one layer ties exactly with the other's, seen along the z axis (in the
    reference too, whose float64 depth sums the same terms for both)."""
    corners = np.float32([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    plus, minus = [[0, 1, 2], [0, 2, 3]], [[4, 6, 5], [4, 7, 6]]
    colours = np.array([GREEN] * 4 + [RED] * 4, dtype=np.float32)
    return Mesh(np.concatenate([corners, corners]), minus + plus if back_first else plus + minus, colors=colours)


def _card_frames(draw):
    """``draw(scene, camera)`` for the card both ways round in the mesh, seen
    from +z and from -z (on axis), lit by ambient light alone (the colour is
    the vertex colour exactly), each with the layer it should show."""
    for back_first in (False, True):
        scene = Scene(ambient=1.0)
        scene.add(_card(back_first), Material(kd=0.0, ka=1.0, ks=0.0))
        for z, colour in ((3.0, GREEN), (-3.0, RED)):
            camera = Camera((0.0, 0.0, z), (0.0, 0.0, 0.0), fov=50.0, near=0.5, far=20.0)
            yield f"back first {back_first}, eye at z = {z}", draw(scene, camera), colour


@pytest.mark.parametrize("mode", MODES)
def test_a_card_modelled_both_ways_round_shows_its_front_from_either_side(mode):
    """Where back faces are drawn, a mesh's front faces are drawn before its
    back faces (docs/pipeline.md 5), so a back face loses every exact tie with
    the front face over it: the card shows the layer facing the eye at every
    pixel, whichever layer comes first in the mesh, from either side, with any
    thread count, and the same image as with back faces culled."""
    for threads in (1, 2, 3):
        draw = lambda scene, camera: render(scene, camera, 64, 48, shading=mode, threads=threads)
        for what, frame, colour in _card_frames(draw):
            cov = covered(frame)
            assert frame.report[0]["hidden_back_faces_culled"] is False, "the card is open: its back faces are drawn"
            assert cov.sum() > 1000, what
            assert shows(frame, colour)[cov].all(), f"{threads} threads, {what}: {(~shows(frame, colour)[cov]).sum()} pixels show the back layer"
    # Culling the back faces changes no pixel: nothing else was drawn of them.
    culled = [f for _, f, _ in _card_frames(lambda s, c: render(s, c, 64, 48, shading=mode, cull_back_faces=True))]
    drawn = [f for _, f, _ in _card_frames(lambda s, c: render(s, c, 64, 48, shading=mode))]
    for a, b in zip(culled, drawn):
        assert_identical(a, b, "culled against drawn")


@pytest.mark.parametrize("mode", MODES)
def test_the_reference_draws_a_cards_front_faces_first(reference, mode):
    """The NumPy reference orders a mesh's faces as the core does: the card of
    the test above shows the layer facing the eye at every pixel."""
    draw = lambda scene, camera: reference.render(scene, camera, 64, 48, shading=mode, linear=True, depth=True)
    for what, frame, colour in _card_frames(draw):
        cov = np.isfinite(frame.depth)
        assert cov.sum() > 1000, what
        assert shows(frame, colour)[cov].all(), f"{what}: {(~shows(frame, colour)[cov]).sum()} pixels show the back layer"


def test_coplanar_tilted_meshes_are_deterministic():
    """Two tilted coplanar meshes, triangulated differently: their interpolated
    depths differ in the last float32 bits, so which one shows varies pixel by
    pixel (z-fighting, as in any depth-buffered renderer). That is the
    documented limit; what must hold is that each covered pixel shows one of
    the two surfaces exactly (no blend, no NaN) and that the pattern is the
    same on every run and for every thread count."""
    a = _tilted(_facing_quad(0.0, 1.0, 1), 55.0)
    b = _tilted(_facing_quad(0.0, 1.0, 7), 55.0)
    runs = [_coplanar(a, b, threads=t) for t in (1, 2, None, None)]
    for r in runs[1:]:
        assert_identical(r, runs[0], "z-fighting must be deterministic")
    cov = covered(runs[0])
    red, green = shows(runs[0], RED), shows(runs[0], GREEN)
    assert np.all((red ^ green)[cov])


# ====================================================================== depth: precision against the far/near ratio

DEPTH_RATIOS = (1e2, 1e3, 1e4, 1e5, 1e6)
DEPTH_FAR = 100.0
DEPTH_DISTANCES = (10.0, 50.0)
GRID = 16  # a GRID x GRID image, one gap per pixel
STEPS = 64  # gap resolution: the predicted gap / STEPS (so the GRID^2 gaps reach 4x the predicted gap)


def z_ndc(d: float, n: float, f: float) -> float:
    """gluPerspective's NDC depth of a point at view distance d."""
    return (f + n) / (f - n) - 2 * f * n / ((f - n) * d)


def predicted_gap(d: float, n: float, f: float) -> float:
    """The smallest view-depth step at distance d that always changes the
    float32 NDC depth: one float32 spacing of z_ndc(d) over dz/dd = 2fn / ((f-n) d^2)."""
    spacing = float(np.spacing(np.float32(z_ndc(d, n, f))))
    return spacing * (f - n) * d * d / (2 * f * n)


def near_wins(d: float, n: float, f: float, gaps: np.ndarray, far_first: bool = True) -> np.ndarray:
    """One render: a near plane at view distance d facing the camera, and
    behind it one small square per pixel at d + gaps[k], drawn first (or,
    with far_first=False, after the near plane); which pixels show the near
    plane (green)."""
    cam = Camera((0.0, 0.0, d), (0.0, 0.0, 0.0), fov=40.0, near=n, far=f)
    fy = 1 / math.tan(math.radians(20.0))
    pos, tri = [], []
    for k, g in enumerate(gaps):
        r, c = divmod(k, GRID)
        depth = d + g
        # the square covering pixel (c, r)'s centre with a 0.1-pixel margin, at its own depth
        x0, x1 = [(2 * (c + t) / GRID - 1) * depth / fy for t in (0.1, 0.9)]
        y0, y1 = [(1 - 2 * (r + t) / GRID) * depth / fy for t in (0.9, 0.1)]
        z = np.float32(-g)
        base = len(pos)
        pos += [[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]
        tri += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    far_mesh, near_mesh = Mesh(np.float32(pos), tri), _facing_quad(0.0, 2 * d / fy, 1)
    scene = Scene(ambient=0.0)
    for m, colour in ((far_mesh, RED), (near_mesh, GREEN)) if far_first else ((near_mesh, GREEN), (far_mesh, RED)):
        scene.add(m, emissive(colour))
    frame = render(scene, cam, GRID, GRID, threads=1)
    assert covered(frame).all()
    seen_near = frame.linear[..., 1] == 1.0
    assert np.all(seen_near | (frame.linear[..., 0] == 1.0))
    # The depth output agrees, where float32 view depth can tell d from d + gap.
    g = gaps.reshape(GRID, GRID)
    tell = g > 1e-5 * d
    np.testing.assert_array_equal(seen_near[tell], (np.abs(frame.depth - d) < np.abs(frame.depth - (d + g)))[tell])
    return seen_near.reshape(-1)


def measured_gap(d: float, n: float, f: float) -> float:
    """The smallest gap at which the near plane wins, worst case over sixteen
    distances around d (where z_ndc(d) falls within its float32 spacing
    decides how small a gap happens to resolve; the worst case is the
    guarantee). Checks that winning is monotone in the gap."""
    worst = 0.0
    for j in range(16):
        dj = d * (1 + j / 193)
        gaps = np.arange(GRID * GRID) * (predicted_gap(dj, n, f) / STEPS)
        wins = near_wins(dj, n, f, gaps)
        first = int(np.argmax(wins))
        assert wins.any() and wins[first:].all(), f"winning is not monotone in the gap at d={dj}"
        worst = max(worst, gaps[first] / predicted_gap(dj, n, f) * predicted_gap(d, n, f))
    return worst


_DEPTH_TABLE: dict[tuple[float, float], tuple[float, float]] = {}


def depth_table() -> dict[tuple[float, float], tuple[float, float]]:
    """(ratio, d) -> (predicted, measured) minimum resolvable gap, far = 100, near = far / ratio."""
    if not _DEPTH_TABLE:
        for ratio in DEPTH_RATIOS:
            n = DEPTH_FAR / ratio
            for d in DEPTH_DISTANCES:
                _DEPTH_TABLE[(ratio, d)] = (predicted_gap(d, n, DEPTH_FAR), measured_gap(d, n, DEPTH_FAR))
    return _DEPTH_TABLE


def test_depth_resolution_matches_float32_ndc(record_property):
    """Two parallel planes facing the camera, the nearer drawn second, a gap
    between them: the nearer must win wherever float32 NDC depth can tell
    them apart. With z_ndc = (f+n)/(f-n) - 2fn/((f-n) d), one float32 spacing
    of z_ndc corresponds to a view-depth step of
    spacing(z_ndc(d)) * (f-n) d^2 / (2fn), the predicted gap. The measured
    minimum gap (worst case over nearby distances) must not exceed it (1/64
    of it allowed for the gap grid's step), and must be at least half of it
    (the buffer is no finer than float32). Below the gap the two depths round
    to the same float32 and the first drawn (here the farther) wins the tie:
    the far surface shows through (z-fighting); the depth buffer is float32
    NDC, so that gap grows with d^2 / near, and far hardly matters. The table
    is printed and is what docs/stability.md quotes."""
    table = depth_table()
    lines = ["| far/near | near | d | predicted gap | measured gap | measured / d |", "|---|---|---|---|---|---|"]
    for (ratio, d), (pred, meas) in table.items():
        lines.append(f"| 1e{round(math.log10(ratio))} | {DEPTH_FAR / ratio:g} | {d:g} | {pred:.3g} | {meas:.3g} | {meas / d:.2g} |")
        record_property(f"depth_gap_ratio_{ratio:g}_d_{d:g}", meas)
        assert meas <= pred * (1 + 1.5 / STEPS), (ratio, d, pred, meas)
        assert meas >= 0.5 * pred, (ratio, d, pred, meas)
    print("\n" + "\n".join(lines))


@pytest.mark.parametrize("ratio", DEPTH_RATIOS)
def test_near_surface_wins_above_the_resolvable_gap(ratio):
    """With the gap at twice the predicted minimum (comfortably above it),
    the near plane wins at every pixel whether it is drawn first or second,
    at both distances and for every ratio; and at a gap of zero (an exact
    tie) the first drawn wins, whichever it is."""
    n = DEPTH_FAR / ratio
    for d in DEPTH_DISTANCES:
        for far_first in (True, False):
            gaps = np.full(GRID * GRID, 2 * predicted_gap(d, n, DEPTH_FAR))
            assert near_wins(d, n, DEPTH_FAR, gaps, far_first).all(), (ratio, d, far_first)
            tie = near_wins(d, n, DEPTH_FAR, np.zeros(GRID * GRID), far_first)
            assert (not tie.any()) if far_first else tie.all(), "an exact tie: the first drawn stays"


def test_tilted_planes_resolve_above_the_gap():
    """Tilted parallel planes, depth varying across the image (7.7 to 14.3):
    offset along their normal by twice the predicted gap at the farthest
    visible depth (the offset along the view axis is at least 0.88 of that
    for this field of view), the near one wins at every pixel, drawn first or
    second, for the worst ratio here (1e6). (The float32 depth plane rounds
    its origin value, slopes and two additions, but the two surfaces' errors
    are correlated; measured, this view resolves down to ~0.25x.)"""
    n, f = DEPTH_FAR / 1e6, DEPTH_FAR
    cam = Camera((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), fov=40.0, near=n, far=f)
    tilt = 40.0
    normal = np.array([0.0, -math.sin(math.radians(tilt)), math.cos(math.radians(tilt))])
    plane = _tilted(_facing_quad(0.0, 12.0, 3), tilt)
    probe = Scene()
    probe.add(plane)
    dmax = float(render(probe, cam, 48, 48).depth.max())
    assert math.isfinite(dmax)
    offset = 2 * predicted_gap(dmax, n, f) / 0.88
    behind = Mesh((plane.positions - offset * normal).astype(np.float32), plane.indices)
    for order in ((behind, plane), (plane, behind)):
        scene = Scene(ambient=0.0)
        for m in order:
            scene.add(m, emissive(GREEN if m is plane else RED))
        frame = render(scene, cam, 48, 48)
        cov = covered(frame)
        assert cov.all()
        assert np.all(frame.linear[..., 1] == 1.0), f"far surface shows at {np.argwhere(frame.linear[..., 0] == 1.0)[:5]}"


# ====================================================================== huge meshes

HUGE_RSS_LIMIT_GIB = 2.0
HUGE_CHILD = textwrap.dedent(
    """
    import json, resource, time
    import numpy as np
    import raster
    t0 = time.perf_counter()
    mesh = raster.Mesh.uv_sphere(1, 2500, 1001)
    scene = raster.Scene(lights=[raster.PointLight((2, 3, 4))])
    scene.add(mesh)
    camera = raster.Camera.fit(scene, aspect=1920 / 1080)
    frame = scene.render(camera, 1920, 1080, linear=True, depth=True)
    seconds = time.perf_counter() - t0
    print(json.dumps({
        "triangles": mesh.num_triangles,
        "maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
        "covered": float(np.isfinite(frame.depth).mean()),
        "nan": bool(np.isnan(frame.linear).any() or np.isnan(frame.depth).any()),
        "seconds": seconds,
    }))
    """
)


@pytest.mark.skipif(sys.platform != "linux", reason="ru_maxrss is in KiB on Linux (bytes on macOS)")
def test_five_million_triangles_at_1080p_fit_in_memory(record_property):
    """A 5,000,000-triangle sphere renders at 1920x1080 with linear and depth,
    in a process of its own, with a peak resident size below 2 GiB. Why 2 GiB:
    the mesh's own arrays (2.5M vertices: positions and normals, 5M triangles:
    indices and material ids) are ~160 MB, the per-vertex stage (clip
    position, window position, depth) ~190 MB and the frame buffers ~50 MB;
    the pipeline sets triangles up in bounded batches (rust/render.rs), so the
    peak should be well under 1 GB. Keeping every set-up triangle alive at
    once (~300 bytes each, 1.5 GB for 5M) would break the bound, as would any
    per-triangle per-pixel structure, while 2 GiB still fits comfortably on a
    4 GB machine. The peak is printed and recorded (docs/stability.md)."""
    r = subprocess.run([sys.executable, "-c", HUGE_CHILD], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    peak_mib = out["maxrss_kib"] / 1024
    record_property("peak_rss_mib", round(peak_mib, 1))
    record_property("seconds", round(out["seconds"], 2))
    print(f"\n5M triangles at 1920x1080: peak RSS {peak_mib:.0f} MiB, {out['seconds']:.1f} s")
    assert out["triangles"] == 5_000_000
    assert not out["nan"]
    assert out["covered"] > 0.2
    assert peak_mib < HUGE_RSS_LIMIT_GIB * 1024, f"peak RSS {peak_mib:.0f} MiB"


# ====================================================================== lighting at its limits


def _lit_scene(material: Material) -> Scene:
    scene = Scene(
        lights=[
            DirectionalLight((-0.3, -0.6, -1.0), diffuse=0.7),
            PointLight((1.5, 2.0, 2.5), diffuse=(1.0, 0.9, 0.8), ambient=0.05, attenuation=(1.0, 0.05, 0.02)),
            SpotLight((-1.0, 3.0, 1.0), (0.3, -1.0, -0.3), inner=15.0, outer=35.0, falloff=2.0, diffuse=0.8),
        ],
        ambient=0.1,
    )
    scene.add(Mesh.uv_sphere(0.8, 24, 12), material)
    floor = Mesh.plane(6.0, 4)
    scene.add(Mesh(floor.positions - np.float32([0, 0.8, 0]), floor.indices), material)
    return scene


def _colour_bound(scene: Scene, m: Material) -> float:
    """The largest value any channel can take: ke + ka La + sum (ka La_i + kd Ld_i + ks Ls_i), A = S = 1."""
    c = max(m.ke) + max(m.ka) * max(scene.ambient)
    for light in scene.lights:
        c += max(m.ka) * max(light.ambient) + max(m.kd) * max(light.diffuse) + max(m.ks) * max(light.specular)
    return c


@pytest.mark.parametrize("p", [0.0, 1.0, 100.0, 500.0, 1e4])
@pytest.mark.parametrize("specular", ["blinn", "phong"])
def test_extreme_shininess_is_finite_and_bounded(p, specular):
    """Glossiness p = 0, 1, 100, 500 and 10^4 (SPEC.md: both ends must work)
    with both specular models, in all three shading modes: no overflow, no
    NaN; every linear value is within [0, the sum of all the terms at full
    strength] (the lobe max(.,0)^p is in [0, 1] for every p >= 0)."""
    m = Material(kd=(0.6, 0.5, 0.4), ks=0.7, shininess=p)
    scene = _lit_scene(m)
    bound = _colour_bound(scene, m)
    cam = Camera((0.0, 1.0, 4.0), (0.0, -0.2, 0.0), fov=50.0)
    for mode in MODES:
        f = render(scene, cam, 40, 32, shading=mode, specular=specular)
        assert covered(f).sum() > 300
        assert f.linear.min() >= 0.0 and f.linear.max() <= bound * (1 + F32_REL), (mode, f.linear.max(), bound)


@pytest.mark.parametrize(
    "material, light, model",
    [
        (dict(kd=0.5, ks=1e38, shininess=1e4), dict(direction=(0.0, 0.0, -1.0), diffuse=0.0, specular=1e38), "blinn"),  # ks Ls = inf, times lobe^p = 0
        (dict(kd=0.5, ks=1e38, shininess=1.0), dict(direction=(-1.0, 0.0, -0.3), diffuse=0.0, specular=1e38), "phong"),  # ... times R.V <= 0
        (dict(kd=1e38, ks=0.0), dict(direction=(0.0, 0.0, -1.0), diffuse=1e38, specular=0.0), "blinn"),  # kd Ld overflows
        (dict(kd=1.0, ka=1e38, ks=0.0), dict(direction=(0.0, 0.0, -1.0), diffuse=1.0, ambient=1e38), "blinn"),  # ka La_i overflows
    ],
    ids=["specular_lobe_underflow", "specular_lobe_zero", "diffuse", "ambient"],
)
@pytest.mark.parametrize("mode", MODES)
def test_overflowing_colours_never_give_nan(material, light, model, mode):
    """Reflectances and light colours are validated only as finite and
    non-negative, so their products can exceed float32's range (3.4e38).
    An overflowing term may saturate (at the largest float32 or +inf in
    `linear`, 255 in rgb), but it must never become NaN (ks Ls = inf times a lobe of 0, where N.H^p
    underflows or R.V <= 0; or 0 * inf in Gouraud's interpolation): a NaN
    makes the 8-bit pixel 0, black, where the truth is bright or ordinary."""
    scene = Scene(lights=[DirectionalLight(**light)])
    scene.add(Mesh.uv_sphere(1.0, 16, 8), Material(**material))
    f = scene.render(Camera((0.0, 0.0, 4.0)), 32, 32, shading=mode, specular=model, linear=True, depth=True)
    nan = np.isnan(f.linear).any(axis=2)
    assert not nan.any(), f"{nan.sum()} NaN pixels; their rgb: {np.unique(f.rgb[nan], axis=0)[:3].tolist()}"
    assert not np.isnan(f.depth).any()


def _plane_from_above():
    """Mesh.plane (y = 0, facing +y) seen from straight above, orthographic."""
    cam = Camera.orthographic((0.0, 5.0, 0.0), (0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0), height=8.0, near=0.0, far=10.0)
    return Mesh.plane(4.0, 3), cam


@pytest.mark.parametrize("local_viewer", [False, True])
@pytest.mark.parametrize("specular", ["blinn", "phong"])
@pytest.mark.parametrize("mode", MODES)
def test_shininess_zero_is_a_constant_specular(mode, specular, local_viewer):
    """p = 0: max(N.H, 0)^0 = max(R.V, 0)^0 = 1 (0^0 = 1), so the specular term
    is the constant ks Ls wherever N.L > 0: a plane under a directional light
    has linear = ka La + kd Ld (N.L) + ks Ls at every pixel, in every mode and
    model, with or without a local viewer. Lit from below (N.L < 0) it gets
    ka La only: no specular."""
    plane, cam = _plane_from_above()
    direction = np.array([0.3, -1.0, 0.2])
    m = Material(kd=0.5, ka=0.3, ks=0.25, shininess=0.0)
    ld, ls, la = 0.8, 0.6, 0.2
    scene = Scene(lights=[DirectionalLight(tuple(direction), diffuse=ld, specular=ls)], ambient=la)
    scene.add(plane, m)
    f = render(scene, cam, 24, 24, shading=mode, specular=specular, local_viewer=local_viewer)
    cov = covered(f)
    assert cov.sum() > 100
    n_dot_l = 1.0 / np.linalg.norm(direction)  # N = +y, L = -direction / |direction|
    want = 0.3 * la + 0.5 * ld * n_dot_l + 0.25 * ls
    np.testing.assert_allclose(f.linear[cov], want, rtol=F32_REL)
    below = Scene(lights=[DirectionalLight((0.3, 1.0, 0.2), diffuse=ld, specular=ls)], ambient=la)
    below.add(plane, m)
    g = render(below, cam, 24, 24, shading=mode, specular=specular, local_viewer=local_viewer)
    np.testing.assert_allclose(g.linear[covered(g)], 0.3 * la, rtol=F32_REL)


# ---------------------------------------------------------------- unusable normals


def _unwelded_pyramid():
    """A four-sided pyramid seen from above the apex side, every triangle with
    its own three vertices (so a per-vertex normal can equal its face normal)."""
    apex, base = [0.0, 0.0, 1.0], [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]
    p, t = [], []
    for k in range(4):
        a, b = base[k], base[(k + 1) % 4]
        t.append([len(p), len(p) + 1, len(p) + 2])
        p += [a, b, apex]
    p = np.float32(p)
    q = p.astype(np.float64)
    face = np.cross(q[1::3] - q[0::3], q[2::3] - q[0::3])
    face /= np.linalg.norm(face, axis=1, keepdims=True)
    return p, np.array(t), np.repeat(face, 3, axis=0).astype(np.float32)


NORMALS_CAMERA = Camera((0.6, -1.2, 3.0), (0.0, 0.0, 0.3), fov=45.0)


def _normals_frame(p, t, normals, mode, two_sided=False):
    scene = Scene(lights=[PointLight((1.0, -2.0, 3.0), attenuation=(1.0, 0.1, 0.0)), DirectionalLight((0.5, 0.3, -1.0), diffuse=0.4)])
    scene.add(Mesh(p, t, normals), Material(kd=(0.7, 0.6, 0.5), ks=0.5, shininess=20.0))
    return render(scene, NORMALS_CAMERA, 48, 48, shading=mode, two_sided=two_sided)


def assert_close_frames(a, b, what: str = "") -> None:
    """Same coverage and depth exactly; linear within float32 lighting
    tolerance; rgb within one level (a value within tolerance of a rounding
    boundary may quantise either way)."""
    np.testing.assert_array_equal(covered(a), covered(b), err_msg=what)
    np.testing.assert_array_equal(a.depth, b.depth, err_msg=what)
    np.testing.assert_allclose(a.linear, b.linear, rtol=F32_REL, atol=F32_ABS, err_msg=what)
    assert np.abs(a.rgb.astype(int) - b.rgb.astype(int)).max() <= 1, what


BAD_NORMALS = {"zero": (0.0, 0.0, 0.0), "nan": (math.nan, 0.0, 1.0), "inf": (0.0, math.inf, 0.0), "neg_inf": (-math.inf, -math.inf, 1.0)}


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("kind", list(BAD_NORMALS))
def test_unusable_given_normals_fall_back_to_the_face_normal(kind, mode):
    """Given normals that are zero or non-finite are unusable; SPEC.md: they
    fall back to the triangle's face normal. So the mesh renders as the same
    mesh with its face normals given explicitly; with only some corners
    unusable, as the mesh with just those corners replaced by the face normal
    (Phong interpolates the face normal in at those corners). Tolerance:
    assert_close_frames (the explicit normals are renormalised in float32)."""
    p, t, face = _unwelded_pyramid()
    bad = np.tile(np.array(BAD_NORMALS[kind], dtype=np.float32), (len(p), 1))
    assert_close_frames(_normals_frame(p, t, bad, mode), _normals_frame(p, t, face, mode), f"all {kind}")
    # Some corners usable (tilted normals), others not.
    tilted = face + np.float32([0.3, -0.2, 0.1])
    tilted /= np.linalg.norm(tilted, axis=1, keepdims=True)
    mask = (np.arange(len(p)) % 3) != 1
    mixed = np.where(mask[:, None], tilted, bad)
    replaced = np.where(mask[:, None], tilted, face)
    assert_close_frames(_normals_frame(p, t, mixed, mode), _normals_frame(p, t, replaced, mode), f"some {kind}")


@pytest.mark.parametrize(
    "given",
    [(1e-30, 0.0, 0.0), (0.0, 1e-45, 0.0), (1e-25, -1e-25, 2e-25), (2e19, 0.0, 0.0), (3e38, 3e38, 0.0), (-1e30, 1e30, 1e30)],
    ids=["1e-30", "subnormal", "1e-25", "2e19", "3e38", "1e30"],
)
def test_finite_nonzero_given_normals_keep_their_direction(given):
    """SPEC.md and docs/pipeline.md 1: given normals are normalised on input;
    only a zero-length or non-finite one falls back to the face normal. A
    finite, non-zero normal, however short or long, has a direction and must
    keep it: normalised, it is the unit vector along it (to 1e-6, float32),
    not the fallback marker (0, 0, 0). (A scale-safe normalisation divides by
    the largest component first: |n|^2 must not underflow below ~1e-38 or
    overflow above ~3e38 in float32.)"""
    p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    m = Mesh(p, [[0, 1, 2]], [given] * 3)
    want = np.array(given) / np.linalg.norm(np.array(given))
    np.testing.assert_allclose(m.normals, np.tile(want, (3, 1)), atol=1e-6, err_msg=f"given {given}")


@pytest.mark.parametrize("two_sided", [False, True])
@pytest.mark.parametrize("mode", MODES)
def test_opposite_windings_on_shared_vertices_fall_back_to_face_normals(mode, two_sided):
    """Two coincident triangles wound oppositely share their three vertices
    and have no given normals: their face normals cancel in the average, so
    the averaged vertex normals are zero (the fallback marker), and each
    triangle is lit with its own face normal: the same as the two triangles
    with separate vertices and their face normals given. No NaN either way."""
    p = np.float32([[-1, -1, 0], [1, -0.8, 0.2], [0.1, 1, -0.1]])
    welded = Mesh(p, [[0, 1, 2], [0, 2, 1]])
    assert np.isfinite(welded.vertex_normals).all()
    q = p.astype(np.float64)
    n = np.cross(q[1] - q[0], q[2] - q[0])
    n /= np.linalg.norm(n)
    explicit_p = np.concatenate([p, p])
    explicit_n = np.float32([n, n, n, -n, -n, -n])
    cam = Camera((0.3, 0.2, 3.0), (0.0, 0.0, 0.0), fov=50.0)

    def frame(mesh):
        scene = Scene(lights=[PointLight((1.0, 2.0, 3.0)), DirectionalLight((0.0, 0.0, 1.0), diffuse=0.3)])
        scene.add(mesh, Material(ks=0.6, shininess=16.0))
        return render(scene, cam, 40, 40, shading=mode, two_sided=two_sided)

    a, b = frame(welded), frame(Mesh(explicit_p, [[0, 1, 2], [3, 5, 4]], explicit_n))
    assert covered(a).sum() > 100
    assert_close_frames(a, b)


def _cancel_triangle(size: int):
    # window (2.5, 28.5), (28.5, 28.5), (15.5, 2.5): counter-clockwise from +z
    return np.float32([window_to_world(2.5, 28.5, size), window_to_world(28.5, 28.5, size), window_to_world(15.5, 2.5, size)])


def test_interpolated_normals_that_cancel_stay_finite_and_fall_back():
    """Given normals n, -n, n at the corners (n tilted off the face normal),
    Phong shading: the interpolated normal is (1 - 2 b1) n, which vanishes on
    the line b1 = 1/2 inside the triangle. Renormalised it is +n or -n
    everywhere else, and where it vanishes (|N|^2 <= 1e-12) it falls back to
    the face normal (docs/pipeline.md 6). So every pixel equals the triangle
    lit with n, with -n or with its face normal everywhere (within float32
    tolerance), never anything else and never NaN; pixels away from the line
    are the +n colour where b1 < 1/2 and the -n colour where b1 > 1/2, and
    pixel centres on the line get the face normal's colour."""
    size = 32
    cam = pixel_camera(size)
    p = _cancel_triangle(size)
    n = np.float32([0.6, 0.0, 0.8])
    lights = [DirectionalLight((-0.3, -0.2, -1.0)), PointLight((3.0, 4.0, 6.0), specular=0.5)]

    def frame(normals, mode="phong"):
        scene = Scene(lights=lights)
        scene.add(Mesh(p, [[0, 1, 2]], normals), Material(ks=0.5, shininess=20.0))
        return render(scene, cam, size, size, shading=mode)

    f = frame([n, -n, n])
    plus, minus, face = frame([n, n, n]), frame([-n, -n, -n]), frame([[0, 0, 1]] * 3)
    cov = covered(f)
    assert cov.sum() > 300
    diff = {k: np.abs(f.linear - g.linear).max(axis=2) for k, g in (("plus", plus), ("minus", minus), ("face", face))}
    # 4e-6: the interpolated normal's components carry float32 rounding of
    # the three terms; renormalised away from the line it is +-n to ~1e-6.
    nearest = np.minimum(np.minimum(diff["plus"], diff["minus"]), diff["face"])
    assert nearest[cov].max() <= 4e-6, nearest[cov].max()
    # b1 at each pixel centre, exactly: the barycentric of vertex 1 in window space.
    jj, ii = np.indices((size, size)) + 0.5
    (x0, y0), (x1, y1), (x2, y2) = (2.5, 28.5), (28.5, 28.5), (15.5, 2.5)
    b1 = ((ii - x0) * (y2 - y0) - (x2 - x0) * (jj - y0)) / ((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))
    away = cov & (np.abs(1 - 2 * b1) > 1 / 16)
    assert np.all(diff["plus"][away & (b1 < 0.5)] <= 4e-6)
    assert np.all(diff["minus"][away & (b1 > 0.5)] <= 4e-6)
    # Centres exactly on the line: the weights are 1/2 to float32 rounding
    # (~1e-7), so |N|^2 ~ 1e-14 <= 1e-12 and the face normal is used.
    on_line = cov & (b1 == 0.5)
    assert on_line.sum() >= 3
    assert np.all(diff["face"][on_line] <= 4e-6), diff["face"][on_line]
    # Gouraud and flat never renormalise an interpolated normal: finite too.
    for mode in ("flat", "gouraud"):
        frame([n, -n, n], mode)


def test_normals_cancelling_at_one_point_stay_finite_and_bounded():
    """Three given normals 120 degrees apart in the triangle's plane sum to
    zero at the centroid: around it the interpolated normal is tiny and its
    direction arbitrary, so the colour there may be anything a unit normal can
    give; it must be finite and within [0, the full-strength bound]."""
    size = 32
    cam = pixel_camera(size)
    p = _cancel_triangle(size)
    normals = np.float32([[math.cos(a), math.sin(a), 0.0] for a in (0.0, 2 * math.pi / 3, 4 * math.pi / 3)])
    m = Material(ks=0.5, shininess=20.0)
    scene = Scene(lights=[DirectionalLight((-0.3, -0.2, -1.0)), PointLight((3.0, 4.0, 6.0))])
    scene.add(Mesh(p, [[0, 1, 2]], normals), m)
    bound = _colour_bound(scene, m)
    for mode in MODES:
        f = render(scene, cam, size, size, shading=mode, two_sided=True)
        assert f.linear.min() >= 0.0 and f.linear.max() <= bound * (1 + F32_REL)


# ---------------------------------------------------------------- lights at their limits


# window (0.5, 30.5), (30.5, 30.5), (0.5, 0.5) on a 32-pixel grid: centroid (10.5, 20.5)
LIGHT_TRI = np.float32([window_to_world(0.5, 30.5, 32), window_to_world(30.5, 30.5, 32), window_to_world(0.5, 0.5, 32)])
LIGHT_AT = (LIGHT_TRI.astype(np.float64).sum(0) / 3).tolist()


@pytest.mark.parametrize(
    "make",
    [
        lambda att: PointLight(LIGHT_AT, diffuse=5.0, specular=5.0, ambient=0.5, attenuation=att),
        lambda att: SpotLight(LIGHT_AT, (0.0, 0.0, -1.0), 10.0, 20.0, diffuse=5.0, specular=5.0, ambient=0.5, attenuation=att),
        lambda att: SpotLight(LIGHT_AT, (0.0, 0.0, 1.0), 10.0, 20.0, diffuse=5.0, specular=5.0, ambient=0.5, attenuation=att),
    ],
    ids=["point", "spot_down", "spot_up"],
)
@pytest.mark.parametrize("attenuation", [(1.0, 0.0, 0.0), (1.0, 2.0, 3.0), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0)])
def test_a_light_exactly_at_the_surface_adds_only_its_ambient(make, attenuation):
    """A point or spot light exactly at the lit point (d = 0): L is undefined,
    so (SPEC.md) the light adds only its ambient term ka La_i, attenuated with
    A at d = 1e-6 and S = 1 (whichever way a spot points): no diffuse, no
    specular, no NaN. Flat shading lights the centroid, placed on the light
    exactly. With c = 0 the attenuation at 1e-6 is huge (1e6 or 1e12): the
    value is still finite, kept in `linear`, and 255 in rgb."""
    assert (LIGHT_TRI.astype(np.float32).sum(0) / np.float32(3)).tolist() == LIGHT_AT  # exact in float32 too
    m = Material(kd=0.6, ka=0.4, ks=0.5, ke=0.05, shininess=10.0)
    scene = Scene(lights=[make(attenuation)], ambient=0.1)
    scene.add(Mesh(LIGHT_TRI, [[0, 1, 2]]), m)
    f = render(scene, pixel_camera(32), 32, 32, shading="flat")
    cov = covered(f)
    assert cov.sum() > 300
    c, l, q = attenuation
    a = 1.0 / (c + l * 1e-6 + q * 1e-12)
    want = 0.05 + 0.4 * 0.1 + a * 0.4 * 0.5
    np.testing.assert_allclose(f.linear[cov], want, rtol=F32_REL)
    if want > 1:
        assert np.all(f.rgb[cov] == 255)
    # Gouraud and Phong light points near (and, at a vertex, on) the light: finite.
    for mode in ("gouraud", "phong"):
        render(scene, pixel_camera(32), 32, 32, shading=mode)
    vertex = Scene(lights=[make(attenuation)], ambient=0.1)
    vertex.add(Mesh(LIGHT_TRI - (LIGHT_TRI[0] - np.float32(LIGHT_AT)), [[0, 1, 2]]), m)  # vertex 0 on the light
    for mode in MODES:
        render(vertex, pixel_camera(32), 32, 32, shading=mode)


def _ground_from_above(size: int = 32):
    """Mesh.plane(8) at y = 0 seen from above (orthographic, 8 units across),
    and the world (x, z) of each pixel centre."""
    cam = Camera.orthographic((0.0, 5.0, 0.0), (0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0), height=8.0, near=0.0, far=10.0)
    jj, ii = np.indices((size, size)) + 0.5
    return Mesh.plane(8.0, 8), cam, (ii - size / 2) * 8 / size, (jj - size / 2) * 8 / size


def test_range_cuts_a_light_off():
    """A point light with a range: a point farther than the range receives
    nothing from it (A = 0: no ambient, no diffuse, no specular), only the
    global ambient ka La; a point nearer receives its light. Phong shading
    lights each pixel, so the cut falls on the pixels by their distance
    (pixels within 0.02 of the range, where float32 positions could fall
    either side, are not judged)."""
    plane, cam, x, z = _ground_from_above()
    light_y, rng = 1.0, 2.5
    m = Material(kd=0.6, ka=0.5, ks=0.3, shininess=8.0)
    scene = Scene(lights=[PointLight((0.0, light_y, 0.0), ambient=0.3, range=rng)], ambient=0.1)
    scene.add(plane, m)
    f = render(scene, cam, 32, 32, shading="phong")
    assert covered(f).all()
    d = np.sqrt(x**2 + light_y**2 + z**2)
    outside, inside = d > rng + 0.02, d < rng - 0.02
    assert outside.sum() > 100 and inside.sum() > 100
    assert np.all(f.linear[outside] == np.float32(0.5) * np.float32(0.1))
    assert np.all(f.linear[inside] > 0.5 * 0.1 + 0.5 * 0.3 * 0.9)  # at least its ambient, A >= ~1


@pytest.mark.parametrize("mode", ["flat", "phong"])
def test_a_spot_with_inner_equal_to_outer_is_a_hard_disc(mode):
    """A spot light with inner == outer (theta = phi = 60 degrees) is a
    hard-edged cone: S is 1 inside and 0 outside, never 0/0. So each pixel
    equals either the same scene lit by a point light at the spot's place (S =
    1) or the scene without the light (S = 0: not even its ambient), exactly;
    under Phong shading the lit pixels are those within 30 degrees of the
    axis (those within 0.3 degrees of the edge are not judged). Flat shading
    decides per triangle (at its centroid), so there each pixel is still one of
    the two."""
    plane, cam, x, z = _ground_from_above()
    h = 2.0
    kw = dict(diffuse=(1.0, 0.8, 0.6), specular=0.5, ambient=0.2, attenuation=(1.0, 0.1, 0.0))
    m = Material(kd=0.7, ks=0.4, shininess=12.0)

    def frame(*lights):
        scene = Scene(lights=list(lights), ambient=0.1)
        scene.add(plane, m)
        return render(scene, cam, 32, 32, shading=mode)

    spot = frame(SpotLight((0.0, h, 0.0), (0.0, -1.0, 0.0), inner=60.0, outer=60.0, **kw))
    lit, dark = frame(PointLight((0.0, h, 0.0), **kw)), frame()
    is_lit = np.all(spot.linear == lit.linear, axis=2)
    is_dark = np.all(spot.linear == dark.linear, axis=2)
    assert np.all(is_lit | is_dark), "a pixel of a hard-edged spot is neither lit nor dark"
    assert is_lit.sum() > 20 and is_dark.sum() > 100
    if mode == "phong":
        angle = np.degrees(np.arctan2(np.hypot(x, z), h))
        assert np.all(is_lit[angle < 29.7]) and np.all(is_dark[angle > 30.3])


@pytest.mark.parametrize("inner, outer", [(0.0, 0.0), (0.0, 1e-3), (180.0, 180.0), (359.0, 360.0), (360.0, 360.0), (0.0, 360.0)])
@pytest.mark.parametrize("falloff", [0.0, 1.0, 50.0])
def test_extreme_spot_cones_are_finite(inner, outer, falloff):
    """Cone angles at the ends of their range ([0, 360] full angle accepted)
    and falloff 0 to 50: the spot factor stays in [0, 1], so the colour is
    finite and bounded, in every shading mode."""
    plane, cam, _, _ = _ground_from_above()
    m = Material(kd=0.7, ks=0.4, shininess=12.0)
    scene = Scene(lights=[SpotLight((0.0, 2.0, 0.0), (0.0, -1.0, 0.0), inner=inner, outer=outer, falloff=falloff, ambient=0.2)], ambient=0.1)
    scene.add(plane, m)
    bound = _colour_bound(scene, m)
    for mode in MODES:
        f = render(scene, cam, 24, 24, shading=mode)
        assert f.linear.min() >= 0.0 and f.linear.max() <= bound * (1 + F32_REL)


@pytest.mark.parametrize("mode", MODES)
def test_colours_above_one_are_clamped_in_rgb_only(mode):
    """Light and emission beyond 1: `linear` keeps the unclamped value (here
    kd Ld N.L = 0.5 * 4 * 1 = 2, and an emission of 3), rgb is 255; for flat
    and Phong rgb is exactly round(clamp(linear) * 255) at every pixel, and
    for Gouraud (vertex colours clamped before interpolating) 255 where every
    vertex is above 1."""
    plane, cam = _plane_from_above()
    scene = Scene(lights=[DirectionalLight((0.0, -1.0, 0.0), diffuse=4.0, specular=0.0)], ambient=0.0)
    scene.add(plane, Material(kd=0.5, ks=0.0))
    f = render(scene, cam, 24, 24, shading=mode)
    cov = covered(f)
    np.testing.assert_allclose(f.linear[cov], 2.0, rtol=F32_REL)
    assert np.all(f.rgb[cov] == 255)
    glow = Scene(ambient=0.0)
    glow.add(Mesh.uv_sphere(0.8, 16, 8), Material(kd=0.0, ka=0.0, ks=0.0, ke=(3.0, 0.5, 1.5)))
    g = render(glow, Camera((0.0, 0.0, 3.0)), 24, 24, shading=mode)
    gc = covered(g)
    np.testing.assert_allclose(g.linear[gc], np.broadcast_to(np.float32([3.0, 0.5, 1.5]), (int(gc.sum()), 3)), rtol=F32_REL)
    assert np.all(g.rgb[gc][:, 0] == 255) and np.all(g.rgb[gc][:, 2] == 255)
    assert np.all(np.abs(g.rgb[gc][:, 1].astype(int) - 128) <= 1)  # 0.5 * 255 = 127.5 rounds to 128, give or take a float32 ulp
    if mode != "gouraud":
        want = np.floor(np.clip(g.linear, 0, 1) * 255 + 0.5).astype(np.uint8)
        np.testing.assert_array_equal(g.rgb[gc], want[gc])


# ---------------------------------------------------------------- back faces


@pytest.mark.parametrize("mode", MODES)
def test_back_faces_with_and_without_two_sided_lighting(mode):
    """A single triangle seen from behind, against the same triangle wound the
    other way (front-facing from here, its face normal the negation of the
    first's). Two-sided off: the back face is lit with its own normal, which
    faces away from the lights on the camera's side, so only ambient reaches
    it: ka (La + La_i), constant. Two-sided on: lit with the flipped normal,
    it renders as the reversed triangle does (the flat centroid is summed in
    another vertex order: float32 tolerance)."""
    p = np.float32([[-1.0, -0.8, 0.0], [1.2, -0.5, 0.1], [0.0, 1.0, -0.2]])  # faces +z
    cam = Camera((0.2, 0.1, -3.0), (0.0, 0.0, 0.0), fov=50.0)  # behind it
    m = Material(kd=0.7, ka=0.4, ks=0.6, shininess=25.0)
    lights = [PointLight((0.5, 1.0, -3.0), ambient=0.15), DirectionalLight((0.0, -0.3, 1.0), diffuse=0.5, ambient=0.05)]

    def frame(indices, two_sided):
        scene = Scene(lights=lights, ambient=0.2)
        scene.add(Mesh(p, indices), m)
        return render(scene, cam, 40, 40, shading=mode, two_sided=two_sided)

    back, back2 = frame([[0, 1, 2]], False), frame([[0, 1, 2]], True)
    front, front2 = frame([[0, 2, 1]], False), frame([[0, 2, 1]], True)
    cov = covered(back)
    assert cov.sum() > 200
    np.testing.assert_allclose(back.linear[cov], 0.4 * (0.2 + 0.15 + 0.05), rtol=F32_REL)
    assert front.linear[cov].mean() > back.linear[cov].mean() + 0.2  # the test means something
    assert_close_frames(back2, front)
    assert_identical(front2, front, "two-sided lighting does not touch front faces")


# ====================================================================== hostile files

TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
QUAD_AND_TRI = "# a quad and a triangle\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nf 1 2 3 4\nf 2 5 3\n"


def _same_mesh(a: Mesh, b: Mesh) -> None:
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.indices, b.indices)


@pytest.mark.parametrize(
    "variant",
    ["cr", "mixed", "bom", "bom_cr", "no_final_newline", "no_final_newline_cr", "trailing_blank_lines", "tabs_and_spaces"],
)
def test_line_endings_bom_and_a_missing_final_newline(tmp_path, variant):
    """CR-only line endings (classic Mac), a mix of CR, LF and CRLF, a UTF-8
    byte-order mark, a last line without a newline (the last face still
    complete), trailing blank lines and tab separators all load as the plain
    LF file does: the same positions and triangles."""
    text = QUAD_AND_TRI
    data = {
        "cr": text.replace("\n", "\r").encode(),
        "mixed": "".join(line + ("\r", "\n", "\r\n")[k % 3] for k, line in enumerate(text.splitlines())).encode(),
        "bom": b"\xef\xbb\xbf" + text.encode(),
        "bom_cr": b"\xef\xbb\xbf" + text.replace("\n", "\r").encode(),
        "no_final_newline": text.rstrip("\n").encode(),
        "no_final_newline_cr": text.rstrip("\n").replace("\n", "\r").encode(),
        "trailing_blank_lines": (text + "\n\n  \n\r\n").encode(),
        "tabs_and_spaces": text.replace(" ", " \t ").encode(),
    }[variant]
    want = Mesh.from_obj(write(tmp_path / "lf.obj", text))
    assert want.num_triangles == 3
    _same_mesh(Mesh.from_obj(write(tmp_path / f"{variant}.obj", data)), want)


@pytest.mark.parametrize(
    "data, line",
    [
        (b"# caf\xe9 (Latin-1)\n" + TRI.encode() + b"f 1 2 3\n", 1),
        (TRI.encode() + b"g gr\xfcn\nf 1 2 3\n", 4),
        (TRI.encode() + b"f 1 2 3\n# cut mid-character \xe2\x82", 5),
        (b"\xef\xbb\xbf\xef\xbb\xbf" + TRI.encode() + b"f 1 2 3\n", None),  # a second BOM is text (U+FEFF), not an error
    ],
    ids=["latin1_comment", "latin1_group", "truncated_sequence", "double_bom"],
)
def test_invalid_utf8_is_an_obj_error_naming_the_line(tmp_path, data, line):
    """OBJ text must be UTF-8 (docs: a byte-order mark is dropped). A file
    with an invalid byte anywhere, even in a comment, is an ObjError that
    names the file and the line, not a crash and not a silently different
    mesh. (A doubled BOM is valid UTF-8: the second one is a zero-width
    no-break space before 'v', so the first vertex line is not a 'v' line;
    it must load or fail as an ObjError, nothing else.)"""
    path = write(tmp_path / "bad.obj", data)
    if line is None:
        try:
            m = Mesh.from_obj(path)
        except ObjError:
            return
        assert m.num_triangles >= 1
        return
    with pytest.raises(ObjError) as info:
        Mesh.from_obj(path)
    msg = str(info.value)
    assert str(path) in msg and f"line {line}" in msg and "UTF-8" in msg, msg


@pytest.mark.parametrize("value", ["1e30", "-1e30", "1e19", "3.4e38"])
def test_huge_obj_coordinates_are_an_obj_error(tmp_path, value):
    """Coordinates beyond +-1e18 (squares and cross products would overflow
    float32) are an ObjError naming the line, the vertex and the limit."""
    path = write(tmp_path / "big.obj", f"v 0 0 0\nv {value} 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(ObjError, match=r"line 2: vertex 2 .*beyond"):
        Mesh.from_obj(path)


def test_the_largest_accepted_coordinates_render_finite(tmp_path):
    """Coordinates of 1e18, the largest accepted, load and render (fitted
    camera, all modes, a point light among them) with finite colours and
    depths: nothing overflows on the way."""
    e = "1e18"
    path = write(tmp_path / "vast.obj", f"v -{e} -{e} 0\nv {e} -{e} 0\nv {e} {e} 0\nv -{e} {e} {e}\nf 1 2 3\nf 1 3 4\n")
    m = Mesh.from_obj(path)
    scene = Scene(lights=[PointLight((0.0, 0.0, 2e18)), DirectionalLight((0.0, 0.0, -1.0))])
    scene.add(m)
    cam = Camera.fit(m, direction=(0.2, 0.1, 1.0))
    for mode in MODES:
        f = render(scene, cam, 24, 24, shading=mode)
        assert covered(f).sum() > 50


def _polygon_obj(points, start: int = 0) -> str:
    k = len(points)
    lines = [f"v {x!r} {y!r} 0" for x, y in points]
    lines.append("f " + " ".join(str((start + i) % k + 1) for i in range(k)))
    return "\n".join(lines) + "\n"


def test_a_1000_gon_is_998_triangles_and_renders_as_a_disc(tmp_path):
    """A convex 1000-gon face becomes 998 triangles (a fan) and renders as a
    disc: every pixel centre inside radius - 0.5 pixel is covered, none outside
    radius + 0.5 pixel (the polygon's edges lie within 0.01 pixel of the circle
    here; the snap moves vertices by at most 1/512 pixel)."""
    size, r = 48, 20.0
    pts = [(r * math.cos(2 * math.pi * k / 1000), r * math.sin(2 * math.pi * k / 1000)) for k in range(1000)]
    m = Mesh.from_obj(write(tmp_path / "disc.obj", _polygon_obj(pts)))
    assert m.num_triangles == 998
    scene = Scene(lights=[DirectionalLight((0.0, 0.0, -1.0))])
    scene.add(m)
    for mode in MODES:
        f = render(scene, pixel_camera(size), size, size, shading=mode)
        jj, ii = np.indices((size, size)) + 0.5
        radius = np.hypot(ii - size / 2, jj - size / 2)
        cov = covered(f)
        assert cov[radius < r - 0.5].all() and not cov[radius > r + 0.5].any()


@pytest.mark.parametrize("start", [0, 1])
def test_a_star_polygon_is_not_filled_over_its_notches(tmp_path, start):
    """A five-pointed star as one OBJ face (10 vertices, inner radius 0.4 of
    the outer), its list starting at a tip or at a notch: concave, so it must
    not be fanned (a fan from any vertex fills some notches). Orthographic
    view: a pixel in each notch (on a notch vertex's bearing, beyond it) is
    background, a pixel near each tip is covered; the covered area is the
    star's own within the pixels along its edges."""
    size, R = 64, 28.0
    pts = []
    for k in range(10):
        a = math.pi / 2 + 2 * math.pi * k / 10
        rad = R if k % 2 == 0 else 0.4 * R
        pts.append((round(rad * math.cos(a) * 256) / 256, round(rad * math.sin(a) * 256) / 256))
    m = Mesh.from_obj(write(tmp_path / "star.obj", _polygon_obj(pts, start)))
    assert m.num_triangles == 8
    scene = Scene(lights=[DirectionalLight((0.0, 0.0, -1.0))])
    scene.add(m)
    f = render(scene, pixel_camera(size), size, size)
    cov = covered(f)

    def pixel(x, y):  # world (x, y) -> (row, column)
        return int(size / 2 - y), int(x + size / 2)

    for k in range(10):
        a = math.pi / 2 + 2 * math.pi * k / 10
        if k % 2:  # a notch: 0.75 R on its bearing is outside the star
            assert not cov[pixel(0.75 * R * math.cos(a), 0.75 * R * math.sin(a))], f"notch {k} is filled"
        else:
            assert cov[pixel(0.8 * R * math.cos(a), 0.8 * R * math.sin(a))], f"tip {k} is missing"
    # area: the star's exact area against the covered pixel count (edge pixels: +- perimeter)
    x, y = np.array(pts).T
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    perimeter = np.hypot(np.diff(np.append(x, x[0])), np.diff(np.append(y, y[0]))).sum()
    assert abs(cov.sum() - area) < perimeter / 2, (cov.sum(), area, perimeter)


@pytest.mark.parametrize("face, count", [("f 1", 1), ("f", 0), ("f 2 3", 2)])
def test_faces_with_fewer_than_three_vertices(tmp_path, face, count):
    """A face with one (or no) vertex is an ObjError naming the line and the
    count (two vertices is test_api's case; included for the pattern)."""
    path = write(tmp_path / "short.obj", TRI + face + "\n")
    with pytest.raises(ObjError, match=rf"line 4: face 1 has {count} vertices"):
        Mesh.from_obj(path)


def _mtl_setup(tmp_path: Path):
    """tmp/x.mtl (red) and tmp/a/b/, the OBJ's folder."""
    write(tmp_path / "x.mtl", "newmtl red\nKd 1 0 0\n")
    folder = tmp_path / "a" / "b"
    folder.mkdir(parents=True)
    return folder


@pytest.mark.parametrize("how", ["parent", "dot_parent", "absolute", "inner_parent"])
def test_mtllib_outside_the_folder_is_not_opened(tmp_path, how):
    """An mtllib path that leads outside the OBJ's folder ('../../x.mtl',
    './../../x.mtl', 'sub/../../../x.mtl' or an absolute path) is not opened
    unless allow_outside_paths=True: one UserWarning says so, naming the
    path, and the default material is used; with the flag, the file is read
    (red) and there is no warning."""
    folder = _mtl_setup(tmp_path)
    ref = {"parent": "../../x.mtl", "dot_parent": "./../../x.mtl", "absolute": str(tmp_path / "x.mtl"), "inner_parent": "sub/../../../x.mtl"}[how]
    (folder / "sub").mkdir()
    path = write(folder / "m.obj", f"mtllib {ref}\n{TRI}usemtl red\nf 1 2 3\n")
    with pytest.warns(UserWarning) as record:
        m = Mesh.from_obj(path)
    assert len(record) == 1
    msg = str(record[0].message)
    assert "outside" in msg and ref in msg, msg
    assert [x.kd for x in m.materials] == [Material().kd]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        allowed = Mesh.from_obj(path, allow_outside_paths=True)
    assert allowed.materials[int(allowed.material_ids[0])].kd == (1.0, 0.0, 0.0)


def test_mtllib_by_absolute_path_inside_the_folder_is_opened(tmp_path):
    """The check is about where the file is, not how it is written: an
    absolute mtllib path into the OBJ's own folder is opened, silently."""
    folder = _mtl_setup(tmp_path)
    write(folder / "own.mtl", "newmtl red\nKd 0 0 1\n")
    path = write(folder / "m.obj", f"mtllib {folder / 'own.mtl'}\n{TRI}usemtl red\nf 1 2 3\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = Mesh.from_obj(path)
    assert m.materials[int(m.material_ids[0])].kd == (0.0, 0.0, 1.0)


@pytest.mark.skipif(not hasattr(os, "symlink") or sys.platform == "win32", reason="needs POSIX symlinks")
def test_mtllib_through_a_symlink_to_outside_is_not_opened(tmp_path):
    """A file inside the OBJ's folder that is a symlink to a file outside it
    reads a file outside the folder just as '../x.mtl' would: the policy
    (rust/obj.rs: a service rendering uploaded files must not read arbitrary
    paths; an uploaded archive may well carry symlinks) means it must not be
    opened either without allow_outside_paths: a UserWarning, the default
    material. A symlink to a file inside the folder is fine."""
    folder = _mtl_setup(tmp_path)
    os.symlink(tmp_path / "x.mtl", folder / "link.mtl")
    write(folder / "real.mtl", "newmtl red\nKd 0 1 0\n")
    os.symlink(folder / "real.mtl", folder / "inside.mtl")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = Mesh.from_obj(write(folder / "ok.obj", f"mtllib inside.mtl\n{TRI}usemtl red\nf 1 2 3\n"))
    assert ok.materials[int(ok.material_ids[0])].kd == (0.0, 1.0, 0.0)
    path = write(folder / "m.obj", f"mtllib link.mtl\n{TRI}usemtl red\nf 1 2 3\n")
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        m = Mesh.from_obj(path)
    kd = m.materials[int(m.material_ids[0])].kd
    assert kd != (1.0, 0.0, 0.0), "a symlink inside the folder read the MTL outside it"
    assert any("outside" in str(w.message) for w in record)


# ====================================================================== Python API


NON_FINITE = [math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("value", NON_FINITE, ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize(
    "build",
    [
        lambda v: Camera(eye=(0.0, v, 5.0)),
        lambda v: Camera(target=(v, 0.0, 0.0)),
        lambda v: Camera(up=(0.0, 1.0, v)),
        lambda v: Camera(fov=v),
        lambda v: Camera(near=v),
        lambda v: Camera(far=v),
        lambda v: Camera(orthographic=True, height=v),
        lambda v: Camera(orthographic=True, near=v),
        lambda v: Camera.perspective((0.0, 0.0, v)),
        lambda v: Camera.perspective((0.0, 0.0, 5.0), fov=v),
        lambda v: Camera.orthographic((0.0, 0.0, 5.0), height=v),
        lambda v: Camera.orthographic((0.0, 0.0, 5.0), far=v),
        lambda v: Camera().look_at((v, 0.0, 5.0)),
        lambda v: Camera().look_at((0.0, 0.0, 5.0), (0.0, v, 0.0)),
        lambda v: Camera().look_at((0.0, 0.0, 5.0), up=(v, 1.0, 0.0)),
        lambda v: Camera.fit(Mesh.cube(), direction=(v, 0.0, 1.0)),
        lambda v: Camera.fit(Mesh.cube(), fov=v),
        lambda v: Camera.fit(Mesh.cube(), aspect=v),
        lambda v: Camera.fit(Mesh.cube(), margin=v),
    ],
    ids=[
        "eye", "target", "up", "fov", "near", "far", "ortho_height", "ortho_near", "perspective_eye", "perspective_fov",
        "orthographic_height", "orthographic_far", "look_at_eye", "look_at_target", "look_at_up", "fit_direction",
        "fit_fov", "fit_aspect", "fit_margin",
    ],
)
def test_non_finite_camera_parameters_raise_value_error(build, value):
    """Any NaN or infinite camera parameter, through every constructor, is a
    ValueError (never a camera that renders NaN)."""
    with pytest.raises(ValueError):
        build(value)


@pytest.mark.parametrize(
    "build",
    [
        lambda: Camera.perspective((1.0, 2.0, 3.0), (1.0, 2.0, 3.0)),
        lambda: Camera.orthographic((1.0, 2.0, 3.0), (1.0, 2.0, 3.0)),
        lambda: Camera().look_at((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        lambda: Camera(eye=(1e-200, 0.0, 0.0), target=(0.0, 0.0, 0.0)),  # differ, but the difference squared underflows
        lambda: Camera.orthographic((0.0, 5.0, 0.0)),  # up +y parallel to the view direction
        lambda: Camera(eye=(0.0, 0.0, 5.0), up=(0.0, 1e-9, 1.0)),  # up within 1e-9 of the view axis
        lambda: Camera(eye=(0.0, 0.0, 5.0), up=(1e-300, 0.0, 0.0)),  # normalisable only in theory
    ],
    ids=["perspective_eye_is_target", "ortho_eye_is_target", "look_at_eye_is_target", "tiny_difference", "ortho_up_parallel", "nearly_parallel_up", "tiny_up"],
)
def test_degenerate_camera_frames_raise_value_error(build):
    """A look-at frame that cannot be built (eye == target, directly or
    numerically; up parallel or numerically parallel to the view direction;
    an up vector too short to normalise) is a ValueError."""
    with pytest.raises(ValueError):
        build()


@pytest.mark.parametrize(
    "eye, target, up, fov, near, seen",
    [
        ((0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 1e-4, 1.0), 60.0, 0.1, "centre"),  # up nearly along the view axis, not within 1e-6
        ((0.0, 0.0, 1e-6), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 60.0, 1e-7, "all"),  # eye and target a micrometre apart, inside the sphere
        ((1e6, 1e6, 1e6), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 1e-4, 0.1, "centre"),  # 1.7e6 away, a 1e-4 degree telephoto
    ],
)
def test_nearly_degenerate_cameras_that_are_accepted_render_finite(eye, target, up, fov, near, seen):
    """A camera that is accepted, however close to degenerate, renders finite
    colours and depths and sees the sphere where it should: around the image
    centre (the target) from outside, on every pixel from inside."""
    cam = Camera(eye, target, up, fov=fov, near=near, far=1e7)
    scene = Scene(lights=[DirectionalLight((-0.3, -0.5, -1.0))])
    scene.add(Mesh.uv_sphere(1.0, 16, 8))
    for mode in MODES:
        f = render(scene, cam, 24, 24, shading=mode)
        assert covered(f).all() if seen == "all" else covered(f)[11:13, 11:13].all()


@pytest.mark.parametrize("size", [(16385, 1), (1, 16385), (16384, 16384), (12000, 12000)])
def test_oversized_images_fail_fast(size):
    """Sizes just past the limits (16384 a side, 2^27 pixels) are refused
    with a ValueError before anything is allocated (test_api covers
    100000 x 100000; these are the boundaries)."""
    scene = Scene()
    scene.add(Mesh.cube())
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="size"):
        scene.render(Camera(), *size)
    assert time.perf_counter() - t0 < 2.0  # refused, not attempted (a generous bound, not a timing)


# ====================================================================== determinism


def _busy_scene() -> tuple[Scene, Camera]:
    scene = Scene(
        lights=[
            PointLight((3.0, 4.0, 4.0), attenuation=(1.0, 0.02, 0.005), range=30.0),
            SpotLight((-2.0, 4.0, 1.0), (0.5, -1.0, -0.3), 20.0, 35.0, falloff=1.5),
            DirectionalLight((0.3, -1.0, -0.5), diffuse=0.3, ambient=0.05),
        ],
        ambient=0.15,
        background=(0.1, 0.1, 0.15),
    )
    scene.add(Mesh.uv_sphere(0.9, 40, 20), Material(kd=(0.85, 0.25, 0.2), ks=0.6, shininess=60.0))
    torus = Mesh.torus(0.75, 0.28, 40, 16)
    scene.add(Mesh(torus.positions + np.float32([1.2, 0.2, -0.6]), torus.indices), Material(kd=(0.2, 0.6, 0.85), ks=0.3, shininess=500.0))
    floor = Mesh.plane(8.0, 8)
    scene.add(Mesh(floor.positions - np.float32([0, 0.9, 0]), floor.indices))
    # coplanar, differently triangulated: z-fighting must be deterministic too
    scene.add(Mesh(Mesh.plane(3.0, 5).positions - np.float32([0, 0.9, 0]), Mesh.plane(3.0, 5).indices), Material(kd=(0.9, 0.9, 0.2)))
    return scene, Camera((0.0, 2.0, 6.0), (0.0, -0.2, 0.0), fov=45.0, near=0.5, far=30.0)


@pytest.mark.parametrize("specular", ["blinn", "phong"])
@pytest.mark.parametrize("mode", MODES)
def test_renders_are_bit_identical_across_runs_and_thread_counts(mode, specular):
    """The same scene renders bit for bit the same (rgb, linear and depth as
    bit patterns) on every run and with threads = 1, 2 and None (all cores):
    the bands walk their triangles in submission order whatever the thread
    count (rust/render.rs). Includes two-sided lighting and z-fighting
    coplanar meshes."""
    scene, cam = _busy_scene()
    kw = dict(shading=mode, specular=specular, two_sided=True)
    first = render(scene, cam, 120, 90, threads=None, **kw)
    assert covered(first).mean() > 0.3
    for threads in (None, 1, 2, None):
        assert_identical(render(scene, cam, 120, 90, threads=threads, **kw), first, f"threads={threads}")


# ====================================================================== fuzz regressions

# Inputs that made fuzz/fuzz_raster.py fail, shrunk by hypothesis, go here as
# (name, bytes of the OBJ file). None so far.
FUZZ_REGRESSIONS: list[tuple[str, bytes]] = []

NASTY_SNIPPETS = [
    "f 1/2/3/4",
    "v 1 2",
    "f -99 1 2",
    "\x00",
    "v 1e39 0 0",
    "v 1e-45 0 0\nf 4 2 3",
    "v -0 -0 -0\nf 4 2 3",
    "v 0x1p3 0 0",
    "v nan 0 0",
    "v 1 2 3 4 5 6 7\nf 1 2 4",
    "f 0 1 2",
    "f -0 1 2",
    "f 1// 2// 3//",
    "f 1/ 2/ 3/",
    "f 1//2//3 1 2",
    "vt 0 0\nf 1/5 2/1 3/1",
    "vn 0 0 0\nf 1//1 2//1 3//1",
    "vn nan 0 0\nf 1//1 2//1 3//1",
    "vn 0 0 1\nf 1//1 2//1 3//9",
    "f 1 2 3 1 2 3",
    "f 1 1 2 2 3 3",
    "f 1 2 3\nf 3 2 1",
    "f 99999999999999999999 1 2",
    "f 1 2 +3",
    "f 1 2 3 \\\n 4",
    "usemtl\nf 1 2 3",
    "mtllib\nf 1 2 3",
    "mtllib ../x.mtl\nusemtl m\nf 1 2 3",
    "l 1 2\np 1\nf 1 2 3",
    "g\no\ns off\nf 1 2 3",
    "f 1 2 3\n" * 3 + "v 5 5 5",
    "\ufeff\ufeff" + "f 1 2 3",
]


def _load_and_render_or_obj_error(path: Path) -> None:
    """The fuzzer's contract: an ObjError, or a mesh that renders finite."""
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        try:
            mesh = Mesh.from_obj(path)
        except ObjError as e:
            assert str(path) in str(e), str(e)
            return
    assert all(issubclass(w.category, UserWarning) for w in record)
    scene = Scene(lights=[PointLight((1.0, 2.0, 3.0))])
    scene.add(mesh)
    for mode in MODES:
        render(scene, Camera.fit(mesh), 24, 16, shading=mode)


@pytest.mark.parametrize("name, data", FUZZ_REGRESSIONS or [pytest.param("none", b"", marks=pytest.mark.skip(reason="the fuzzer has found no failing input yet"))])
def test_fuzz_regressions(tmp_path, name, data):
    """Every input the fuzzer found failing is an ObjError or renders finite."""
    _load_and_render_or_obj_error(write(tmp_path / f"{name}.obj", data))


@pytest.mark.parametrize("snippet", NASTY_SNIPPETS)
@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"], ids=["lf", "crlf", "cr"])
def test_nasty_obj_snippets(tmp_path, snippet, newline):
    """A valid triangle followed by a malformed or odd line: the file is an
    ObjError naming it, or it loads and renders finite in every mode. Never
    another exception, a panic (RuntimeError) or a NaN."""
    text = (TRI + snippet + "\n").replace("\n", newline)
    _load_and_render_or_obj_error(write(tmp_path / "nasty.obj", text.encode("utf-8")))


NASTY_ARRAYS = [
    dict(positions=[[0, 0, 0], [1e18, 0, 0], [0, 1e18, 0]], indices=[[0, 1, 2]]),
    dict(positions=[[0, 0, 0], [1e-38, 0, 0], [0, 1e-38, 0]], indices=[[0, 1, 2]]),  # subnormal-scale area
    dict(positions=[[0, 0, 0], [1e-45, 0, 0], [0, 1e-45, 0]], indices=[[0, 1, 2]]),  # the smallest float32
    dict(positions=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], indices=[[0, 1, 2]], normals=[[np.nan] * 3, [np.inf] * 3, [0, 0, 0]]),
    dict(positions=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], indices=[[0, 1, 2]], normals=[[3e38, 3e38, 0], [-3e38, 0, 0], [1e-45, 0, 0]]),
    dict(positions=[[1, 1, 1]] * 3, indices=[[0, 1, 2]]),
    dict(positions=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], indices=[[0, 1, 2]] * 1000),
]


@pytest.mark.parametrize("case", range(len(NASTY_ARRAYS)))
def test_nasty_arrays(case):
    """The array path's equivalent: a ValueError or TypeError, or a mesh that
    renders finite in every mode, one-sided and two-sided (huge normals that
    overflow when squared must be normalised or fall back, not become NaN)."""
    kw = NASTY_ARRAYS[case]
    try:
        mesh = Mesh(**kw)
        scene = Scene(lights=[SpotLight((0.0, 0.0, 3.0), (0.0, 0.0, -1.0), 10.0, 60.0), DirectionalLight((0.0, -1.0, 0.0))])
        scene.add(mesh, Material(shininess=500.0))
        camera = Camera.fit(mesh)
    except (ValueError, TypeError):
        return
    for mode in MODES:
        for two_sided in (False, True):
            render(scene, camera, 20, 20, shading=mode, two_sided=two_sided)
