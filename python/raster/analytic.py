"""The exact surfaces that SPEC.md's 'Accuracy reference' measures against.

A pinhole model built from the camera's public parameters (``rays``,
``project``) casts the ray through every pixel centre; ``hit_unit_sphere``
and ``hit_torus`` intersect it with the exact sphere or torus (not a mesh);
``exact_image`` lights that point and its exact normal with SPEC.md's
equations, through :mod:`raster.reference`'s lighting functions, unclamped;
``exact_glass_sphere`` traces the two refractions through a transparent
sphere exactly (SPEC.md 'Refraction'), the truth the transparent passes'
screen-space estimate is measured against.
Nothing here reads either renderer's internals, so the tests and the
benchmark (``raster.bench``) can hold both renderers to it.

>>> import raster
>>> camera = raster.Camera.perspective((0, 0, 5))
>>> origin, direction = rays(camera, 3, 3)
>>> p = hit_unit_sphere(origin, direction)
>>> [round(float(c), 9) for c in p[1, 1]]   # the centre pixel's ray meets the sphere at +z
[0.0, 0.0, 1.0]
"""

from __future__ import annotations

import math
from typing import Optional, Tuple

import numpy as np

from . import _raster, reference

__all__ = [
    "basis",
    "exact_glass_sphere",
    "exact_image",
    "hit_torus",
    "hit_unit_sphere",
    "project",
    "rays",
    "rays_at",
    "sphere_coverage",
    "torus_distance",
    "torus_normal",
    "unit",
]

Array = np.ndarray


def unit(v) -> Array:
    """``v / |v|`` along the last axis, in float64."""
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def basis(camera: _raster.Camera) -> Tuple[Array, Array, Array, Array]:
    """gluLookAt's axes: eye, right s, up u, forward f."""
    eye, target, up = (np.array(v, dtype=np.float64) for v in (camera.eye, camera.target, camera.up))
    f = unit(target - eye)
    s = unit(np.cross(f, up))
    return eye, s, np.cross(s, f), f


def rays(camera: _raster.Camera, width: int, height: int) -> Tuple[Array, Array]:
    """Origin and unit direction (H, W, 3) of the ray through every pixel centre."""
    return rays_at(camera, width, height, (np.arange(width) + 0.5)[None, :], (np.arange(height) + 0.5)[:, None])


def rays_at(camera: _raster.Camera, width: int, height: int, xw: Array, yw: Array) -> Tuple[Array, Array]:
    """Origin and unit direction (..., 3) of the rays through window points
    ``(xw, yw)`` (pixels, y down; arrays that broadcast together)."""
    eye, s, u, f = basis(camera)
    x = (np.asarray(xw, dtype=np.float64) / width * 2 - 1)[..., None]
    y = (1 - np.asarray(yw, dtype=np.float64) / height * 2)[..., None]
    if camera.is_orthographic:
        hy = camera.height / 2
        origin = eye + x * (hy * width / height) * s + y * hy * u
        return origin, np.broadcast_to(f, origin.shape)
    t = math.tan(math.radians(camera.fov) / 2)
    direction = unit(f + x * (t * width / height) * s + y * t * u)
    return np.broadcast_to(eye, direction.shape), direction


def sphere_coverage(camera: _raster.Camera, width: int, height: int, n: int = 64) -> Array:
    """The fraction (H, W) of each pixel that the exact unit sphere covers:
    0 or 1 where all four corners and the centre agree (the silhouette is
    smooth and far larger than a pixel), else the mean over an n x n grid of
    rays inside the pixel (within 1/(2n) of the exact area)."""
    def hit(xw, yw):
        o, d = rays_at(camera, width, height, xw, yw)
        b = (o * d).sum(-1)
        return b * b - ((o * o).sum(-1) - 1.0) >= 0
    corners = hit(np.arange(width + 1)[None, :], np.arange(height + 1)[:, None])
    centres = hit((np.arange(width) + 0.5)[None, :], (np.arange(height) + 0.5)[:, None])
    votes = corners[:-1, :-1].astype(int) + corners[1:, :-1] + corners[:-1, 1:] + corners[1:, 1:] + centres
    coverage = (votes == 5).astype(np.float64)
    g = (np.arange(n) + 0.5) / n
    for y, x in np.argwhere((votes > 0) & (votes < 5)):
        coverage[y, x] = hit(x + g[None, :], y + g[:, None]).mean()
    return coverage


def project(camera: _raster.Camera, p, width: int, height: int) -> Array:
    """Window position (x right, y down, in pixels) of world points ``p`` (..., 3)."""
    eye, s, u, f = basis(camera)
    q = np.asarray(p, dtype=np.float64) - eye
    if camera.is_orthographic:
        hy = camera.height / 2
        x, y = q @ s / (hy * width / height), q @ u / hy
    else:
        t = math.tan(math.radians(camera.fov) / 2)
        z = q @ f
        x, y = q @ s / (z * t * width / height), q @ u / (z * t)
    return np.stack([(x + 1) * width / 2, (1 - y) * height / 2], axis=-1)


# ------------------------------------------------------------------ sphere


def hit_unit_sphere(origin: Array, direction: Array) -> Array:
    """The nearest hit of each ray with the exact unit sphere at the origin (NaN where it misses)."""
    b = (origin * direction).sum(-1)
    disc = b * b - ((origin * origin).sum(-1) - 1.0)
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    return np.where((disc >= 0)[..., None], origin + t[..., None] * direction, np.nan)


# ------------------------------------------------------------------- torus
# raster.Mesh.torus(major, minor, ...): the ring of tube centres lies in the
# y = 0 plane, around the y axis, at distance ``major`` from it.


def torus_distance(p: Array, major: float, minor: float) -> Array:
    """The exact signed Euclidean distance from points ``p`` (..., 3) to the torus (negative inside)."""
    ring = np.hypot(p[..., 0], p[..., 2]) - major
    return np.hypot(ring, p[..., 1]) - minor


def torus_normal(p: Array, major: float) -> Array:
    """The exact outward unit normal at points ``p`` on the torus: away from the nearest tube centre."""
    radial = np.stack([p[..., 0], np.zeros(p.shape[:-1]), p[..., 2]], axis=-1)
    return unit(p - major * unit(radial))


def _enter_bounding_sphere(o: Array, d: Array, radius: float) -> Tuple[Array, Array, Array]:
    """Where rays (unit ``d``) enter and leave the sphere of ``radius`` at the origin, and whether they meet it."""
    b = (o * d).sum(-1)
    disc = b * b - ((o * o).sum(-1) - radius * radius)
    root = np.sqrt(np.maximum(disc, 0.0))
    return np.maximum(-b - root, 0.0), -b + root, disc > 0


def hit_torus(
    origin: Array, direction: Array, major: float, minor: float, tolerance: float = 1e-10, max_steps: int = 20000
) -> Array:
    """The nearest hit of each ray (unit ``direction``) with the exact torus (NaN where it misses).

    Sphere tracing: the exact distance ``torus_distance(p)`` is a step that
    can never cross the surface, so ``t`` rises towards the *first* root of
    the torus's quartic and stays below it (the bracketing: nothing is hit
    before ``t``). Rays are marched from where they enter the bounding sphere
    (radius ``major + minor``) until the distance is below ``tolerance``
    (a hit) or they leave it (a miss); converged rays are dropped from the
    batch, so the few slow grazing rays cost little. Then Newton steps on the
    distance along the ray, ``t -= D / (grad D . d)``, polish each hit where
    the ray meets the surface at more than about 6 degrees (elsewhere the
    marched point, already within ``tolerance`` of the surface, is kept). A
    ray passing within ``tolerance`` of the surface counts as a hit.
    """
    shape = direction.shape[:-1]
    o = np.broadcast_to(origin, direction.shape).reshape(-1, 3).astype(np.float64)
    d = direction.reshape(-1, 3).astype(np.float64)
    t_in, t_out, meets = _enter_bounding_sphere(o, d, major + minor)
    t = np.full(len(d), np.nan)
    active = np.nonzero(meets)[0]
    t_ray = t_in[active]
    for _ in range(max_steps):
        if len(active) == 0:
            break
        dist = torus_distance(o[active] + t_ray[:, None] * d[active], major, minor)
        hit = dist < tolerance
        t[active[hit]] = t_ray[hit]
        going = ~hit & (t_ray <= t_out[active])
        active, t_ray = active[going], t_ray[going] + dist[going]
    hits = np.nonzero(np.isfinite(t))[0]
    t[hits] = _polish_torus_hits(o[hits], d[hits], t[hits], major, minor)
    p = o + t[:, None] * d
    return p.reshape(shape + (3,))


def _polish_torus_hits(o: Array, d: Array, t: Array, major: float, minor: float, steps: int = 3) -> Array:
    """Newton on ``D(t) = torus_distance(o + t d)`` where the ray is not grazing (``|grad D . d| > 0.1``)."""
    for _ in range(steps):
        p = o + t[:, None] * d
        slope = (torus_normal(p, major) * d).sum(-1)  # grad D is the unit normal
        steep = np.abs(slope) > 0.1
        step = torus_distance(p, major, minor) / np.where(steep, slope, 1.0)
        t = np.where(steep, t - step, t)
    return t


# ----------------------------------------------------------- exact shading


def exact_image(
    scene: _raster.Scene,
    camera: _raster.Camera,
    width: int,
    height: int,
    points: Array,
    normals: Array,
    specular: str = "blinn",
    local_viewer: Optional[bool] = None,
    material: Optional[_raster.Material] = None,
) -> Array:
    """SPEC.md's unclamped colour (H, W, 3) at exact surface ``points`` with exact unit ``normals``
    (both (H, W, 3), NaN where the ray misses, which stays NaN), lit by the scene's lights
    with ``material`` (default: the scene's first mesh's override material, else raster's default)."""
    if material is None:
        material = (scene.meshes[0][1] if scene.meshes else None) or _raster.Material()
    if local_viewer is None:
        local_viewer = not camera.is_orthographic
    hit = np.isfinite(points).all(-1).reshape(-1)
    P = points.reshape(-1, 3)[hit]
    N = normals.reshape(-1, 3)[hit]
    eye, target = (np.array(v, dtype=np.float64) for v in (camera.eye, camera.target))
    V = reference.viewer(P, eye, target, local_viewer)
    surface = reference.surface([material], np.zeros(len(P), dtype=np.int64))
    out = np.full((width * height, 3), np.nan)
    out[hit] = reference.shade(scene, surface, specular, P, N, V)
    return out.reshape(height, width, 3)


# ------------------------------------------------------------- glass sphere


def exact_glass_sphere(scene: _raster.Scene, camera: _raster.Camera, width: int, height: int, material: _raster.Material) -> Array:
    """The exact unclamped colour (H, W, 3) of a transparent unit sphere at the origin,
    NaN where the ray misses it: the Fresnel-weighted reflection of the environment plus the
    light refracted in at the exact entry point, carried along the exact chord (absorbed by
    ``exp(-beta d)``), and refracted out at the exact exit point into the environment, one ray
    per colour channel. A sphere has no total internal reflection on this path (the exit
    angle equals the entry angle), and, as in the renderers, the Fresnel-reflected part at the
    exit is not followed. The environment is :func:`raster.reference.environment`'s."""
    origin, direction = rays(camera, width, height)
    o = np.broadcast_to(origin, direction.shape).reshape(-1, 3)
    d = direction.reshape(-1, 3)
    p1 = hit_unit_sphere(o, d)
    hit = np.isfinite(p1).all(-1)
    p1, d = p1[hit], d[hit]
    n1 = unit(p1)
    cos_i = -(n1 * d).sum(-1)
    reflected = reference.environment(scene, reference.mirror(d, n1))
    out = np.full((len(o), 3), np.nan)
    colour = np.zeros((len(d), 3))
    for k in range(3):
        n = float(material.ior[k])
        r, t = reference.fresnel(material.fresnel, cos_i, 1.0, n)
        inside, _ = reference.refract(d, n1, np.full(len(d), 1.0 / n))
        inside = unit(inside)
        chord = -2.0 * (p1 * inside).sum(-1)  # |p1 + s inside| = 1 at the exit
        p2 = p1 + chord[:, None] * inside
        n2 = -unit(p2)  # facing the inside, where the ray comes from
        leaving, _ = reference.refract(inside, n2, np.full(len(d), n))
        _, t2 = reference.fresnel(material.fresnel, -(n2 * inside).sum(-1), n, 1.0)
        seen = reference.environment(scene, unit(leaving))
        colour[:, k] = r * reflected[:, k] + t * t2 * np.exp(-material.absorption[k] * chord) * seen[:, k]
    out[hit] = colour
    return out.reshape(height, width, 3)
