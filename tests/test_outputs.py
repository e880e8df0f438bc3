"""The optional outputs: sRGB encoding, 16-bit colour, coverage alpha, the
barycentric buffer (PyTorch3D's bary_coords beside pix_to_face = ids and
zbuf = depth) and the normal map; their PNG files."""

from __future__ import annotations

import numpy as np
import pytest

import raster

W, H = 64, 48


def srgb(c: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1's transfer function, in float64."""
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


@pytest.fixture(scope="module")
def scene() -> raster.Scene:
    s = raster.Scene(lights=[raster.PointLight((2.0, 3.0, 4.0))], background=(0.1, 0.2, 0.3))
    s.add(raster.Mesh.uv_sphere(1.0, 32, 16), raster.Material(kd=(0.8, 0.4, 0.1), ks=0.6, shininess=30.0))
    return s


@pytest.fixture(scope="module")
def camera(scene) -> raster.Camera:
    return raster.Camera.fit(scene, aspect=W / H)


def test_srgb_and_16_bit_encode_the_clamped_colour(scene, camera):
    """Phong clamps per pixel, so its clamped colour is clip(linear): the sRGB
    image is round(255 srgb(clip(linear))) and the 16-bit one round(65535 x),
    to 1 level (the core computes in float32, this check in float64). sRGB
    brightens the mid-tones: the mean rises."""
    plain = scene.render(camera, W, H, linear=True)
    f = scene.render(camera, W, H, linear=True, srgb=True, bit_depth=16)
    assert np.abs(f.rgb.astype(int) - np.floor(srgb(f.linear) * 255 + 0.5)).max() <= 1
    assert np.abs(f.rgb16.astype(int) - np.floor(srgb(f.linear) * 65535 + 0.5)).max() <= 1
    assert f.rgb.mean() > plain.rgb.mean() + 10
    linear16 = scene.render(camera, W, H, linear=True, bit_depth=16)
    assert np.abs(linear16.rgb16.astype(int) - np.floor(np.clip(linear16.linear, 0, 1) * 65535 + 0.5)).max() <= 1
    np.testing.assert_array_equal(linear16.rgb, plain.rgb)  # rgb is unchanged without srgb
    # The background is encoded too: 0.2 linear is 124 in sRGB.
    assert tuple(f.rgb[0, 0]) == tuple(np.floor(srgb(np.array([0.1, 0.2, 0.3])) * 255 + 0.5).astype(int))
    with pytest.raises(ValueError, match="bit_depth"):
        scene.render(camera, W, H, bit_depth=12)


def test_alpha_is_coverage_and_saves_as_rgba(scene, camera, tmp_path, png):
    f = scene.render(camera, W, H, depth=True, alpha=True)
    np.testing.assert_array_equal(f.alpha, np.where(np.isfinite(f.depth), 255, 0))
    assert 0 < (f.alpha > 0).mean() < 1
    image = f.image()
    assert image.shape == (H, W, 4) and image.dtype == np.uint8
    f.save(tmp_path / "a.png")
    np.testing.assert_array_equal(png.read(tmp_path / "a.png"), image)
    g = scene.render(camera, W, H, alpha=True, bit_depth=16)
    g.save(tmp_path / "b.png")
    back = png.read(tmp_path / "b.png")
    assert back.dtype == np.uint16 and back.shape == (H, W, 4)
    np.testing.assert_array_equal(back[..., 3], g.alpha.astype(np.uint16) * 257)
    np.testing.assert_array_equal(back[..., :3], g.rgb16)


def test_barycentrics_interpolate_the_drawn_point(scene, camera):
    """PyTorch3D's outputs: pix_to_face (ids), bary_coords (bary), zbuf (depth).
    The weights sum to 1 and lie in [0, 1] (to 1e-5, float32) where a triangle
    is drawn, are -1 elsewhere, and interpolate the triangle's vertices to the
    point whose view depth is the depth buffer's (to 1e-4 relative: float32 planes)."""
    f = scene.render(camera, W, H, depth=True, ids=True, bary=True)
    hit = f.ids >= 0
    b = f.bary[hit]
    assert np.abs(b.sum(axis=1) - 1).max() < 1e-5 and b.min() > -1e-5 and b.max() < 1 + 1e-5
    assert np.all(f.bary[~hit] == -1)
    mesh = scene.meshes[0][0]
    corners = mesh.positions[mesh.indices[f.ids[hit]]].astype(np.float64)  # (n, 3, 3)
    p = np.einsum("ni,nic->nc", b, corners)
    view = camera.view_matrix()
    depth = -(p @ view[:3, :3].T + view[:3, 3])[:, 2]
    np.testing.assert_allclose(depth, f.depth[hit], rtol=1e-4)


def test_normal_map_is_the_unit_surface_normal(scene, camera):
    """On a sphere at the origin the surface normal is the direction of the
    point: the normal map's angle to it stays under 1 degree (the interpolated
    vertex normals of a 32x16 sphere, measured at the bary-interpolated point),
    unit length (1e-5), 0 where empty."""
    f = scene.render(camera, W, H, ids=True, bary=True, normals=True)
    hit = f.ids >= 0
    n = f.normals[hit]
    assert np.abs(np.linalg.norm(n, axis=1) - 1).max() < 1e-5
    assert np.all(f.normals[~hit] == 0)
    mesh = scene.meshes[0][0]
    p = np.einsum("ni,nic->nc", f.bary[hit], mesh.positions[mesh.indices[f.ids[hit]]].astype(np.float64))
    cos = np.sum(n * p / np.linalg.norm(p, axis=1)[:, None], axis=1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1.0
    # Flat shading draws with the face normal, but the normal map is the same surface's.
    flat = scene.render(camera, W, H, shading="flat", normals=True)
    np.testing.assert_allclose(flat.normals, f.normals, atol=1e-6)
    assert f.bary is not None and scene.render(camera, W, H, normals=True).ids is None  # ids only where asked
