"""Instance transforms: one mesh drawn at several places through 4x4 model
matrices (Scene.add(..., transform=...)), normals by the inverse transpose."""

from __future__ import annotations

import numpy as np
import pytest

import raster
from raster import reference
from raster import transform as T

LIGHTS = [raster.PointLight((3.0, 4.0, 5.0)), raster.DirectionalLight((-1.0, -0.5, -1.0), diffuse=0.4)]
MATERIAL = raster.Material(kd=(0.8, 0.3, 0.2), ks=0.5, shininess=40.0)


def pretransformed(mesh: raster.Mesh, m: np.ndarray) -> raster.Mesh:
    """The mesh with its vertices moved beforehand: positions by m (float64,
    rounded to float32), given normals by its inverse transpose, a mirror's winding reversed."""
    p = (np.c_[mesh.positions.astype(np.float64), np.ones(mesh.num_vertices)] @ m.T)[:, :3].astype(np.float32)
    indices = mesh.indices[:, [0, 2, 1]] if np.linalg.det(m[:3, :3]) < 0 else mesh.indices
    if mesh.normals is None:
        return raster.Mesh(p, indices)
    n = mesh.normals.astype(np.float64) @ np.linalg.inv(m[:3, :3])
    return raster.Mesh(p, indices, n / np.linalg.norm(n, axis=1)[:, None])


def scene_of(mesh: raster.Mesh, transform=None) -> raster.Scene:
    scene = raster.Scene(lights=LIGHTS)
    scene.add(mesh, MATERIAL, transform=transform)
    return scene


CASES = {
    "non-uniform scale, rotation, translation": T.translate((0.5, -0.2, 0.3)) @ T.rotate(30, (1, 1, 0)) @ T.scale((1.5, 0.7, 1.2)),
    "mirror": T.scale((-1.0, 1.0, 1.0)) @ T.rotate(20, (0, 1, 0)),
    "about a point": T.rotate(45, (0, 0, 1), point=(1, 0, 0)) @ T.scale(0.5, point=(0, 1, 0)),
}


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong", "auto"])
def test_instance_equals_a_pretransformed_mesh(case, shading):
    """Both paths compute the world positions in float64 and round them to
    float32, so the images, depths, ids and normals agree exactly: tolerance 0
    (a stricter check than any level tolerance, and it holds by construction)."""
    mesh = raster.Mesh.torus(1.0, 0.35, 32, 16)
    m = CASES[case]
    instanced, moved = scene_of(mesh, m), scene_of(pretransformed(mesh, m))
    camera = raster.Camera.fit(instanced, aspect=4 / 3)
    # The bounding sphere (hence fit) follows the transform.
    assert camera.eye == raster.Camera.fit(moved, aspect=4 / 3).eye
    options = dict(shading=shading, depth=True, ids=True, bary=True, normals=True, linear=True)
    a, b = instanced.render(camera, 96, 72, **options), moved.render(camera, 96, 72, **options)
    assert (a.ids >= 0).sum() > 1000
    np.testing.assert_array_equal(a.rgb, b.rgb)
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(a.ids, b.ids)
    # The instance's weights follow the mesh's own index order; the moved mirror's indices were reversed.
    order = [0, 2, 1] if np.linalg.det(m[:3, :3]) < 0 else [0, 1, 2]
    np.testing.assert_array_equal(a.bary, b.bary[..., order])
    # The normal maps: the instance's normals are turned by the inverse transpose
    # in Rust (f64, then normalised), the moved mesh's in NumPy: float rounding apart.
    np.testing.assert_allclose(a.normals, b.normals, atol=1e-5)


def test_averaged_normals_transform_with_a_similarity():
    """A mesh without normals averages them in its own space; under rotation,
    uniform scale and translation that commutes with the transform (angles
    are kept), so the colours agree to 1 level (float rounding of the normals)."""
    sphere = raster.Mesh.uv_sphere(1.0, 24, 12)
    mesh = raster.Mesh(sphere.positions, sphere.indices)
    m = T.translate((0.2, 0.1, -0.3)) @ T.rotate(70, (0.3, 1, 0.2)) @ T.scale(1.7)
    instanced, moved = scene_of(mesh, m), scene_of(pretransformed(mesh, m))
    camera = raster.Camera.fit(instanced)
    a, b = instanced.render(camera, 80, 80), moved.render(camera, 80, 80)
    assert np.abs(a.rgb.astype(int) - b.rgb).max() <= 1


def test_non_uniform_scale_normals_are_perpendicular_to_the_surface():
    """A unit sphere scaled to an ellipsoid x^2/a^2 + y^2/b^2 + z^2/c^2 = 1: the
    exact normal at p is (x/a^2, y/b^2, z/c^2), normalised. The normal map at
    each pixel is the interpolated vertex normal; on a 96x48 sphere the angle
    to the exact normal of the surface point under the pixel stays under 1
    degree (tessellation: 0.2 measured), where the normals turned by the matrix
    itself instead of its inverse transpose are off by more than 10."""
    a, b, c = 2.0, 0.6, 1.0
    scene = scene_of(raster.Mesh.uv_sphere(1.0, 96, 48), T.scale((a, b, c)))
    camera = raster.Camera.perspective((0.0, 0.0, 6.0), fov=40.0, near=1.0, far=20.0)
    frame = scene.render(camera, 120, 120, depth=True, normals=True)
    hit = np.isfinite(frame.depth)
    ys, xs = np.nonzero(hit)
    # The surface point under each pixel centre, from the view-space depth.
    t = np.tan(np.radians(20.0))
    px = ((xs + 0.5) / 60.0 - 1.0) * t * frame.depth[hit]
    py = (1.0 - (ys + 0.5) / 60.0) * t * frame.depth[hit]
    p = np.stack([px, py, 6.0 - frame.depth[hit]], axis=1)
    exact = p / np.array([a * a, b * b, c * c])
    exact /= np.linalg.norm(exact, axis=1)[:, None]
    def worst_angle(normals):
        return np.degrees(np.arccos(np.clip(np.sum(normals * exact, axis=1), -1, 1))).max()

    assert hit.sum() > 2500 and worst_angle(frame.normals[hit]) < 1.0
    # The unit sphere's normal at q = p / (a, b, c) turned by the matrix itself is p.
    assert worst_angle(p / np.linalg.norm(p, axis=1)[:, None]) > 10.0


def test_one_mesh_many_instances_and_the_reference():
    """Three instances of one mesh: the scene keeps the one mesh (shared, not
    copied), and NumPy's reference draws the same image (to 1 level: float
    rounding; no pixel of coverage differs)."""
    cube = raster.Mesh.cube(0.8)
    scene = raster.Scene(lights=LIGHTS)
    for x in (-1.5, 0.0, 1.5):
        scene.add(cube, MATERIAL, transform=T.translate((x, 0, 0)) @ T.rotate(25 * x, (0, 1, 0)))
    assert all(m is cube for m, _ in scene.meshes)
    np.testing.assert_array_equal(scene.transforms[2][:3, 3], [1.5, 0, 0])
    camera = raster.Camera.fit(scene, aspect=2.0)
    fast = scene.render(camera, 96, 48, depth=True)
    ref = reference.render(scene, camera, 96, 48, depth=True)
    assert np.array_equal(np.isfinite(fast.depth), np.isfinite(ref.depth))
    assert np.abs(fast.rgb.astype(int) - ref.rgb).max() <= 1
    # Three separate boxes: three runs of covered columns in the middle row.
    row = np.isfinite(fast.depth[24])
    assert np.count_nonzero(np.diff(row.astype(int)) == 1) == 3


def test_light_culling_uses_the_placed_sphere():
    """A point light with range 2 beside an instance moved 10 away from the
    mesh's own position: kept for the instance near it, culled for the other."""
    scene = raster.Scene(lights=[raster.PointLight((10.0, 0.0, 2.0), range=2.0)])
    sphere = raster.Mesh.uv_sphere(0.5, 16, 8)
    scene.add(sphere)
    scene.add(sphere, transform=T.translate((10, 0, 0)))
    report = scene.render(raster.Camera.fit(scene), 32, 32, dry_run=True).report
    assert report[0]["lights_kept"] == [] and report[1]["lights_kept"] == [0]


@pytest.mark.parametrize(
    "bad, needle",
    [
        (np.zeros((4, 4)), "affine"),
        (np.diag([1.0, 0.0, 1.0, 1.0]), "invertible"),
        (np.eye(3), r"shape \(4, 4\)"),
        (np.full((4, 4), np.nan), "finite"),
        (T.scale(1e15), "beyond"),
    ],
)
def test_bad_transforms_raise_value_error(bad, needle):
    with pytest.raises(ValueError, match=needle):
        raster.Scene().add(raster.Mesh.cube(10.0e3), transform=bad)


def test_helpers_compose_as_column_vectors():
    m = T.translate((1, 2, 3)) @ T.rotate(90, (0, 0, 1)) @ T.scale(2)
    # scale, then rotate x to y, then move: 1e-12 is float64 rounding of cos(90 degrees).
    np.testing.assert_allclose(m @ [1, 0, 0, 1], [1, 4, 3, 1], atol=1e-12)
    np.testing.assert_allclose(T.rotate(90, (0, 0, 1), point=(1, 0, 0)) @ [1, 0, 0, 1], [1, 0, 0, 1], atol=1e-12)
    np.testing.assert_array_equal(T.identity(), np.eye(4))
    with pytest.raises(ValueError, match="axis"):
        T.rotate(10, (0, 0, 0))
    with pytest.raises(ValueError, match="non-zero"):
        T.scale((1, 0, 1))
