"""Cameras from 4x4 view and projection matrices and from pinhole intrinsics
(OpenCV's convention), and their matrices given back."""

from __future__ import annotations

import numpy as np
import pytest

import raster


def test_matrices_round_trip():
    """A camera rebuilt from its own matrices gives them back: the view to
    1e-12 (it is decomposed into eye, target and up and rebuilt by gluLookAt,
    float64 rounding), the projection exactly (kept as given)."""
    for camera in (
        raster.Camera.perspective((1.0, 2.0, 5.0), (0.2, -0.1, 0.0), fov=50.0, near=0.5, far=20.0),
        raster.Camera.orthographic((0.0, 3.0, 4.0), height=3.0, near=1.0, far=9.0),
    ):
        view, proj = camera.view_matrix(), camera.projection_matrix(1.5)
        again = raster.Camera.from_matrices(view, proj)
        np.testing.assert_allclose(again.view_matrix(), view, atol=1e-12)
        np.testing.assert_array_equal(again.projection_matrix(1.5), proj)
        np.testing.assert_array_equal(again.projection_matrix(0.5), proj)  # a given matrix is used as given
        assert again.is_orthographic == camera.is_orthographic
        assert again.near == pytest.approx(camera.near, rel=1e-9) and again.far == pytest.approx(camera.far, rel=1e-9)
        assert again.fov is None and again.height is None


def test_a_matrix_camera_renders_the_same_image():
    """Same matrices, same pixels: the rebuilt view differs from the original
    by float64 rounding, far below the 1/256-pixel snapping, so the images are equal."""
    scene = raster.Scene(lights=[raster.PointLight((2.0, 3.0, 4.0))])
    scene.add(raster.Mesh.torus(1.0, 0.3, 32, 16))
    camera = raster.Camera.fit(scene, aspect=4 / 3)
    again = raster.Camera.from_matrices(camera.view_matrix(), camera.projection_matrix(4 / 3))
    a, b = scene.render(camera, 64, 48), scene.render(again, 64, 48)
    assert (a.rgb > 0).any()
    np.testing.assert_array_equal(a.rgb, b.rgb)


def project_opencv(K: np.ndarray, extrinsics: np.ndarray, p: np.ndarray) -> np.ndarray:
    """OpenCV's pinhole projection: x_cam = [R | t] p, (u, v) = (fx x/z + cx, fy y/z + cy)."""
    x = extrinsics @ np.append(p, 1.0)
    return np.array([K[0, 0] * x[0] / x[2] + K[0, 2], K[1, 1] * x[1] / x[2] + K[1, 2]])


def test_intrinsics_put_a_known_point_at_its_pixel():
    """A small square around a 3D point, facing an off-centre OpenCV camera
    with a rotated, moved pose, projects to a square of half-side e = fx s / z
    centred exactly on OpenCV's (u, v). Pixel centres are at integer (u, v) in
    OpenCV's convention, so the drawn columns are exactly the integers x with
    |x - u| < e, and likewise the rows (vertices are snapped to 1/256 pixel: the
    check allows that much at the two edges)."""
    fx, fy, cx, cy, w, h = 300.0, 320.0, 70.0, 50.0, 160, 120
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]])
    angle = np.radians(10.0)
    R = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    extrinsics = np.eye(4)
    extrinsics[:3, :3], extrinsics[:3, 3] = R, [0.1, -0.2, 4.0]
    camera = raster.Camera.from_intrinsics(fx, fy, cx, cy, w, h, near=0.1, far=50.0, extrinsics=extrinsics)
    point = np.array([0.25, 0.3, 0.5])
    u, v = project_opencv(K, extrinsics, point)
    z = (extrinsics @ np.append(point, 1.0))[2]
    # A square facing the camera: its axes are the camera's x and y in world space.
    right, down = R.T @ [1.0, 0, 0], R.T @ [0, 1.0, 0]
    s = 0.037
    corners = [point + s * (a * right + b * down) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    scene = raster.Scene(ambient=1.0)
    scene.add(raster.Mesh(np.array(corners), [[0, 1, 2], [0, 2, 3]]), raster.Material(kd=1.0, ks=0.0))
    frame = scene.render(camera, w, h, depth=True, two_sided=True)
    drawn = np.isfinite(frame.depth)
    for centre, e, lines in ((u, fx * s / z, drawn.any(axis=0)), (v, fy * s / z, drawn.any(axis=1))):
        expected = {x for x in range(len(lines)) if abs(x - centre) < e}
        assert all(abs(abs(x - centre) - e) > 1 / 256 for x in range(len(lines))), "a pixel centre on the edge: move the point"
        assert set(np.nonzero(lines)[0]) == expected, (centre, e, np.nonzero(lines)[0])
    # The depth is the distance along the camera axis: OpenCV's z (1e-6: float32).
    assert frame.depth[int(round(v)), int(round(u))] == pytest.approx(z, rel=1e-6)


def test_intrinsics_matrix_maps_pixels_exactly():
    """P @ V maps a point to the window position OpenCV's u + 1/2, v + 1/2
    (pixel centres at half-integers here, at integers in OpenCV) to 1e-9 pixel."""
    fx, fy, cx, cy, w, h = 500.0, 520.0, 310.0, 245.0, 640, 480
    camera = raster.Camera.from_intrinsics(fx, fy, cx, cy, w, h)
    for p in ([0.3, -0.2, 2.5], [-1.0, 0.7, 9.0]):
        c = camera.projection_matrix() @ camera.view_matrix() @ np.append(p, 1.0)
        xw, yw = (c[0] / c[3] + 1) * w / 2, (1 - c[1] / c[3]) * h / 2
        u, v = project_opencv(np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]]), np.eye(4), np.array(p))
        assert abs(xw - 0.5 - u) < 1e-9 and abs(yw - 0.5 - v) < 1e-9


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda: raster.Camera.from_matrices(np.diag([2.0, 2, 2, 1]), np.eye(4)), "rotation"),
        (lambda: raster.Camera.from_matrices(np.eye(4), np.zeros((4, 4))), "last row"),
        (lambda: raster.Camera.from_matrices(np.eye(3), np.eye(4)), "shape"),
        (lambda: raster.Camera.from_intrinsics(-1.0, 1.0, 0, 0, 10, 10), "fx"),
        (lambda: raster.Camera.from_intrinsics(10.0, 10.0, 5, 5, 10, 10, near=2.0, far=1.0), "near"),
        (lambda: raster.Camera.fit(raster.Mesh.cube(), fov=45.0).look_at((0, 0, 3)), None),
    ],
)
def test_bad_matrices_raise_value_error(make, needle):
    if needle is None:
        make()  # a control: valid input does not raise
        return
    with pytest.raises(ValueError, match=needle):
        make()
