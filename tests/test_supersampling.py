"""Anti-aliasing by supersampling (rust/supersample.rs, README 'Anti-aliasing'):
``samples`` = n^2 sub-samples a pixel on an even n x n grid, box-filtered in
linear colour before quantisation."""

from __future__ import annotations

import numpy as np
import pytest

import raster

W, H = 64, 48


def half_plane_scene(angle_deg: float, through=(30.3, 21.7)):
    """A quad far larger than the image whose one edge crosses it through the
    pixel point ``through`` at ``angle_deg``: white (ka = 1 under an ambient
    of 1, no lights) on black, so each pixel's colour is its coverage. The
    orthographic camera maps world (x, y) to pixel (x + 32, 24 - y)."""
    a = np.radians(angle_deg)
    d = np.array([np.cos(a), np.sin(a)])
    inside = np.array([-d[1], d[0]])
    p = np.array([through[0] - W / 2, H / 2 - through[1]])
    big = 400.0
    corners = [p - big * d, p + big * d, p + big * d + big * inside, p - big * d + big * inside]
    positions = np.array([[c[0], c[1], 0.0] for c in corners], dtype=np.float32)
    scene = raster.Scene(lights=[], ambient=1.0)
    scene.add(raster.Mesh(positions, [[0, 1, 2], [0, 2, 3]]), raster.Material(ka=1.0, kd=0.0, ks=0.0))
    camera = raster.Camera.orthographic((0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0), height=float(H), near=1.0, far=10.0)
    # The edge in pixel coordinates (y down): points q with dot(q - through, normal) >= 0 are inside.
    normal = np.array([inside[0], -inside[1]])
    return scene, camera, np.array(through), normal


def exact_coverage(through, normal):
    """The area of each pixel square on the inside of the line: the square
    clipped by the half-plane (Sutherland-Hodgman), by the shoelace formula."""
    out = np.zeros((H, W))
    for y in range(H):
        for x in range(W):
            square = [np.array(v, dtype=np.float64) for v in ((x, y), (x + 1, y), (x + 1, y + 1), (x, y + 1))]
            dist = [float(np.dot(v - through, normal)) for v in square]
            poly = []
            for k in range(4):
                a, b, da, db = square[k], square[(k + 1) % 4], dist[k], dist[(k + 1) % 4]
                if da >= 0:
                    poly.append(a)
                if (da >= 0) != (db >= 0):
                    poly.append(a + (b - a) * da / (da - db))
            if len(poly) >= 3:
                q = np.array(poly)
                out[y, x] = 0.5 * abs(np.dot(q[:, 0], np.roll(q[:, 1], -1)) - np.dot(q[:, 1], np.roll(q[:, 0], -1)))
    return out


# Vertices snap to 1/256 of a (sub-sample) pixel: the edge moves by at most
# 1/512 pixel, which changes a pixel's area by at most sqrt(2)/512 < 0.003.
SNAP = 0.003


@pytest.mark.parametrize("angle", [0.0, 7.0, 33.0, 60.0, 97.0, 135.0])
@pytest.mark.parametrize("samples", [4, 9, 16])
def test_edge_pixels_get_the_covered_fraction(samples, angle):
    """Against the exact area of each pixel inside a half-plane. On an n x n
    grid (n = sqrt(samples)) each pixel's estimate is within 1/(2n) of the
    exact area (the worst case, an edge along the grid, between two rows of
    sub-samples); averaged over the edge's pixels the error is below 1/N for
    a sloped edge (its crossings spread over the sub-sample rows), which
    point sampling (one sub-sample, error up to 1/2) is not."""
    scene, camera, through, normal = half_plane_scene(angle)
    frame = scene.render(camera, W, H, linear=True, samples=samples)
    exact = exact_coverage(through, normal)
    got = frame.linear[..., 0].astype(np.float64)
    assert np.array_equal(frame.linear[..., 0], frame.linear[..., 1])
    n = int(round(np.sqrt(samples)))
    err = np.abs(got - exact)
    assert err.max() <= 1 / (2 * n) + SNAP, (err.max(), np.unravel_index(err.argmax(), err.shape))
    edge = (exact > 0) & (exact < 1)
    assert edge.sum() >= 40
    if angle % 90 != 0:
        assert err[edge].mean() <= 1 / samples + SNAP, err[edge].mean()
        one = scene.render(camera, W, H, linear=True).linear[..., 0].astype(np.float64)
        assert np.abs(one - exact)[edge].mean() > 1.5 * err[edge].mean(), "supersampling does not improve on one sample"


def coloured_scene():
    scene = raster.Scene(lights=[raster.PointLight((2.0, 3.0, 4.0))], ambient=0.1, background=(0.1, 0.2, 0.3))
    scene.add(raster.Mesh.torus(1.0, 0.4, 24, 12), raster.Material(kd=(0.8, 0.4, 0.2), ks=0.8, shininess=60))
    scene.add(raster.Mesh.uv_sphere(0.5, 16, 8), raster.Material(kd=1.4, ks=0.0))  # colours above 1: clamped before the filter
    return scene, raster.Camera((0.5, 2.0, 3.0), (0, 0, 0), fov=45.0)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("samples", [4, 9])
def test_the_filter_is_the_mean_of_a_larger_render(samples, shading):
    """samples=N at W x H is the n-times larger render box-filtered: the
    linear colour the mean of its sub-samples (to float32 summation order,
    1e-6), 8-bit colour within one level (quantised from the mean of the
    clamped colours, not of 8-bit values), depth, ids and barycentrics the
    sub-sample nearest the centre exactly, alpha the covered fraction."""
    scene, camera = coloured_scene()
    n = int(round(np.sqrt(samples)))
    kw = dict(shading=shading, linear=True, depth=True, ids=True, bary=True, alpha=True)
    small = scene.render(camera, 40, 30, samples=samples, **kw)
    big = scene.render(camera, 40 * n, 30 * n, **kw)
    blocks = lambda a: a.reshape(30, n, 40, n, *a.shape[2:])
    assert np.abs(small.linear - blocks(big.linear.astype(np.float64)).mean(axis=(1, 3))).max() < 1e-6
    clamped = blocks(np.clip(big.linear.astype(np.float64), 0, 1)).mean(axis=(1, 3))
    if shading != "gouraud":  # Gouraud's clamped colour interpolates clamped vertex colours: not clamp(linear)
        assert np.abs(small.rgb.astype(int) - np.floor(clamped * 255 + 0.5)).max() <= 1
    c = n // 2
    assert np.array_equal(small.depth, big.depth[c::n, c::n])
    assert np.array_equal(small.ids, big.ids[c::n, c::n])
    assert np.array_equal(small.bary, big.bary[c::n, c::n])
    coverage = blocks(np.isfinite(big.depth)).mean(axis=(1, 3))
    assert np.array_equal(small.alpha, np.floor(coverage * 255 + 0.5).astype(np.uint8))
    assert 0 < ((small.alpha > 0) & (small.alpha < 255)).sum()


def test_one_sample_is_the_plain_render():
    scene, camera = coloured_scene()
    kw = dict(linear=True, depth=True, srgb=True, bit_depth=16, alpha=True)
    a, b = scene.render(camera, 50, 40, samples=1, **kw), scene.render(camera, 50, 40, **kw)
    for name in ("rgb", "linear", "depth", "rgb16", "alpha"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_bad_samples_and_sizes_past_the_limit_are_refused():
    scene, camera = coloured_scene()
    with pytest.raises(ValueError, match="samples must be one of 1, 4, 9 or 16, got 2"):
        scene.render(camera, 8, 8, samples=2)
    with pytest.raises(ValueError, match="samples=16 draws 32768x32768 sub-samples"):
        scene.render(camera, 8192, 8192, samples=16)
