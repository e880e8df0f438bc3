"""A readable NumPy reference renderer of the same pipeline as the Rust core.

It follows SPEC.md (the lighting and rasterisation equations) and
docs/pipeline.md (every convention the core picks where SPEC.md is silent),
section by section, and reads only the scene's raw data through the public
API: positions, indices, the *given* normals, the crease angle, materials,
lights and the camera. It computes its own vertex normals, camera matrices,
clipping, snapped window coordinates, exact integer coverage with the
top-left rule, perspective-correct interpolation, the depth test and the
lighting of the three shading modes. Geometry and lighting are float64.

It is vectorised with NumPy (over all triangles and pixels at once, in
batches), not fast: it exists to check the core, and the core is held to it
by ``tests/test_agreement.py``.

>>> import raster, raster.reference
>>> scene = raster.Scene(lights=[raster.DirectionalLight((-1, -1, -1))])
>>> scene.add(raster.Mesh.uv_sphere(segments=16, rings=8))
>>> camera = raster.Camera.perspective((0, 0, 4))
>>> frame = raster.reference.render(scene, camera, 32, 24, depth=True)
>>> frame.rgb.shape, frame.depth.shape
((24, 32, 3), (24, 32))
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import _raster

__all__ = ["ReferenceFrame", "render"]

# docs/pipeline.md section 3 and 4: the guard band, and the 8 sub-pixel bits.
GUARD_BAND_PIXELS = float(1 << 20)
SUBPIXEL = 256
HALF_PIXEL = SUBPIXEL // 2
# docs/pipeline.md section 6: an interpolated normal shorter than this falls back.
MIN_NORMAL_LENGTH2 = 1e-12
# Fragments are generated in batches of about this many candidate pixels.
BATCH_CANDIDATES = 1 << 20


@dataclass
class ReferenceFrame:
    """What :func:`render` returns: the same arrays as :class:`raster.Frame`."""

    rgb: np.ndarray
    linear: Optional[np.ndarray]
    depth: Optional[np.ndarray]
    width: int
    height: int

    def __array__(self, dtype=None, copy=None):
        return self.rgb if dtype is None else self.rgb.astype(dtype)


# --------------------------------------------------------------- vector helpers


def dot(a, b):
    """Row-wise dot product of (..., 3) arrays, summed x, y, z in that order."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def cross(a, b):
    return np.stack(
        [
            a[..., 1] * b[..., 2] - b[..., 1] * a[..., 2],
            a[..., 2] * b[..., 0] - b[..., 2] * a[..., 0],
            a[..., 0] * b[..., 1] - b[..., 0] * a[..., 1],
        ],
        axis=-1,
    )


def length(v):
    return np.sqrt(dot(v, v))


def normalize(v):
    """``v / |v|`` (as ``v * (1 / |v|)``, the way the core's glam does it); zero stays zero."""
    n = length(v)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = v * (1.0 / n)[..., None]
    return np.where((n > 0)[..., None] & np.isfinite(out), out, 0.0)


def rgb3(c):
    return np.asarray(c, dtype=np.float64).reshape(3)


# ============================================================ SPEC.md 'Lighting'


def attenuation(constant, linear, quadratic, d, range_=None):
    """``A = 1 / (c + l d + q d^2)``, zero where ``d > range`` (SPEC.md 'Attenuation')."""
    a = 1.0 / (constant + d * (linear + d * quadratic))
    if range_ is not None:
        a = np.where(d > range_, 0.0, a)
    return a


def spot_factor(rho, cos_inner, cos_outer, falloff):
    """Direct3D's spot factor: 1 inside the inner cone, 0 outside the outer one,
    ``((rho - cos(phi/2)) / (cos(theta/2) - cos(phi/2)))^falloff`` between.
    ``cos_inner == cos_outer`` never reaches the ramp (a hard-edged cone)."""
    ramp_width = np.where(cos_inner > cos_outer, cos_inner - cos_outer, 1.0)
    ramp = np.clip((rho - cos_outer) / ramp_width, 0.0, 1.0) ** falloff
    return np.where(rho > cos_inner, 1.0, np.where(rho <= cos_outer, 0.0, ramp))


def lambert(kd, Ld, n_dot_l):
    """Diffuse: ``kd * Ld * max(N.L, 0)``."""
    return kd * Ld * np.maximum(n_dot_l, 0.0)[..., None]


def halfway(V, L):
    """Blinn's ``H = normalize(V + L)``; zero where ``V + L = 0`` (so ``N.H = 0`` there)."""
    return normalize(V + L)


def reflect(N, L, n_dot_l):
    """Phong's ``R = 2 (N.L) N - L``."""
    return 2.0 * n_dot_l[..., None] * N - L


def specular_blinn(N, V, L, ks, Ls, p):
    """``ks * Ls * max(N.H, 0)^p``."""
    return ks * Ls * (np.maximum(dot(N, halfway(V, L)), 0.0) ** p)[..., None]


def specular_phong(N, V, L, n_dot_l, ks, Ls, p):
    """``ks * Ls * max(R.V, 0)^p``."""
    return ks * Ls * (np.maximum(dot(reflect(N, L, n_dot_l), V), 0.0) ** p)[..., None]


@dataclass
class Surface:
    """Per-point material: ka, kd, ks, ke (n, 3) and shininess p (n,)."""

    ka: np.ndarray
    kd: np.ndarray
    ks: np.ndarray
    ke: np.ndarray
    p: np.ndarray


def light_direction(light, P):
    """``L`` (unit, towards the light), ``d`` (distance; None for directional)
    and whether ``L`` is defined (it is not where the light sits on ``P``)."""
    if isinstance(light, _raster.DirectionalLight):
        L = np.broadcast_to(-rgb3(light.direction), P.shape)
        return L, None, np.ones(P.shape[:-1], dtype=bool)
    to = rgb3(light.position) - P
    d = length(to)
    defined = d > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        L = np.where(defined[..., None], to / np.where(defined, d, 1.0)[..., None], 0.0)
    return L, d, defined


def light_contribution(light, s: Surface, model, P, N, V):
    """One light's ``A_i S_i (ka La_i + diffuse_i + specular_i)``."""
    L, d, defined = light_direction(light, P)
    if d is None:
        factor = np.ones(P.shape[:-1])
    else:
        c, l, q = light.attenuation
        # SPEC.md: where d = 0 the light adds only its ambient, with A at max(d, 1e-6).
        factor = attenuation(c, l, q, np.maximum(d, 1e-6), light.range)
        if isinstance(light, _raster.SpotLight):
            rho = dot(-L, normalize(rgb3(light.direction)))
            cos_inner = math.cos(math.radians(light.inner) / 2.0)
            cos_outer = math.cos(math.radians(light.outer) / 2.0)
            factor = factor * np.where(defined, spot_factor(rho, cos_inner, cos_outer, light.falloff), 1.0)
    ambient = s.ka * rgb3(light.ambient)
    n_dot_l = dot(N, L)
    lit = defined & (n_dot_l > 0)  # specular (and diffuse) only where N.L > 0
    diffuse = lambert(s.kd, rgb3(light.diffuse), n_dot_l)
    if model == "blinn":
        specular = specular_blinn(N, V, L, s.ks, rgb3(light.specular), s.p)
    else:
        specular = specular_phong(N, V, L, n_dot_l, s.ks, rgb3(light.specular), s.p)
    direct = np.where(lit[..., None], diffuse + specular, 0.0)
    return factor[..., None] * (ambient + direct)


def shade(scene, s: Surface, model, P, N, V):
    """SPEC.md 'Total colour': ``C = ke + ka La + sum_i A_i S_i (ka La_i + diffuse_i + specular_i)``,
    unclamped, at points ``P`` with unit normals ``N`` and unit viewer vectors ``V``."""
    C = s.ke + s.ka * rgb3(scene.ambient)
    for light in scene.lights:
        C = C + light_contribution(light, s, model, P, N, V)
    return C


def viewer(P, eye, target, local_viewer):
    """SPEC.md's ``V``: ``normalize(C - P)`` with a local viewer (``+z`` at ``C``
    itself, never visible), else the camera's +z axis ``normalize(eye - target)``."""
    if local_viewer:
        V = normalize(eye - P)
        return np.where((length(V) > 0)[..., None], V, np.array([0.0, 0.0, 1.0]))
    return np.broadcast_to(normalize(eye - target), P.shape)


# ============================================ docs/pipeline.md 1: vertex normals


def face_normals(p0, p1, p2):
    """Unit ``normalize(cross(p1 - p0, p2 - p0))`` and whether it exists (non-zero area)."""
    n = cross(p1 - p0, p2 - p0)
    ln = length(n)
    ok = (ln > 0) & np.isfinite(ln)
    with np.errstate(divide="ignore", invalid="ignore"):
        unit = np.where(ok[:, None], n / np.where(ok, ln, 1.0)[:, None], 0.0)
    return unit, ok


def corner_angles(p0, p1, p2):
    """Each triangle's interior angle at corners 0, 1, 2 (the Thuermer-Wuethrich weights)."""

    def angle(a, b, c):
        return np.arccos(np.clip(dot(normalize(b - a), normalize(c - a)), -1.0, 1.0))

    return np.stack([angle(p0, p1, p2), angle(p1, p2, p0), angle(p2, p0, p1)], axis=1)


def position_groups(positions32):
    """One id per vertex, equal for bitwise-equal float32 positions (``-0.0 == 0.0``)."""
    keys = (positions32.astype(np.float32) + np.float32(0.0)).view(np.uint32)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    return group.reshape(-1)


def vertex_normals(positions32, indices, crease_angle=None):
    """Per-corner normals (F, 3, 3) averaged as docs/pipeline.md section 1 says:
    angle-weighted unit face normals of all faces sharing the corner's position,
    only those within ``crease_angle`` of the corner's own face where one is
    given. A zero sum gives the zero marker (use the face normal)."""
    p = positions32.astype(np.float64)[indices]  # (F, 3 corners, xyz)
    unit, ok = face_normals(p[:, 0], p[:, 1], p[:, 2])
    weight = np.where(ok[:, None], corner_angles(p[:, 0], p[:, 1], p[:, 2]), 0.0)
    group = position_groups(positions32)[indices]  # (F, 3)
    if crease_angle is None:
        total = np.zeros((group.max() + 1, 3))
        for k in range(3):
            np.add.at(total, group[:, k], weight[:, k, None] * unit)
        return normalize(total[group])
    # With a crease angle: every corner sums over the corners at its position
    # whose face normal is within the angle of its own face's.
    corner_group = group.reshape(-1)
    corner_face = np.repeat(np.arange(len(indices)), 3)
    order = np.argsort(corner_group, kind="stable")
    count = np.bincount(corner_group)
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    n_pairs = count[corner_group]
    me = np.repeat(np.arange(len(corner_group)), n_pairs)
    step = np.arange(len(me)) - np.repeat(np.cumsum(n_pairs) - n_pairs, n_pairs)
    other = order[start[corner_group[me]] + step]
    fm, fo = corner_face[me], corner_face[other]
    within = ok[fo] & ok[fm] & (dot(unit[fo], unit[fm]) >= math.cos(math.radians(crease_angle)))
    total = np.zeros((len(corner_group), 3))
    np.add.at(total, me[within], weight.reshape(-1)[other[within], None] * unit[fo[within]])
    return normalize(total).reshape(-1, 3, 3)


# ================================================= docs/pipeline.md 2: camera


def look_at(eye, target, up):
    """gluLookAt: rows ``[s, -s.eye]``, ``[u, -u.eye]``, ``[-f, f.eye]``, ``[0, 0, 0, 1]``."""
    f = normalize(target - eye)
    s = normalize(cross(f, up))
    u = cross(s, f)
    return np.array(
        [
            [s[0], s[1], s[2], -dot(eye, s)],
            [u[0], u[1], u[2], -dot(eye, u)],
            [-f[0], -f[1], -f[2], dot(eye, f)],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def perspective(fov_deg, aspect, n, f):
    """gluPerspective, ``fy = 1 / tan(fov / 2)``."""
    fy = 1.0 / math.tan(fov_deg * (math.pi / 180.0) * 0.5)
    return np.array(
        [
            [fy / aspect, 0.0, 0.0, 0.0],
            [0.0, fy, 0.0, 0.0],
            [0.0, 0.0, (f + n) / (n - f), 2.0 * f * n / (n - f)],
            [0.0, 0.0, -1.0, 0.0],
        ]
    )


def orthographic(height, aspect, n, f):
    """glOrtho of a view volume ``height`` tall and ``height * aspect`` wide."""
    hy = height * 0.5
    hx = hy * aspect
    return np.array(
        [
            [1.0 / hx, 0.0, 0.0, 0.0],
            [0.0, 1.0 / hy, 0.0, 0.0],
            [0.0, 0.0, -2.0 / (f - n), -(f + n) / (f - n)],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def transform(M, v):
    """``M v`` for rows ``v`` (n, 4), summed column by column as the core does."""
    return M[:, 0] * v[:, 0:1] + M[:, 1] * v[:, 1:2] + M[:, 2] * v[:, 2:3] + M[:, 3] * v[:, 3:4]


# ================================================= docs/pipeline.md 3: clipping


def plane_distances(c, gx, gy):
    """Signed distances, inside where >= 0, in clipping order: near ``z + w``,
    then the guard band's ``gx w + x``, ``gx w - x``, ``gy w + y``, ``gy w - y``."""
    x, y, z, w = c[..., 0], c[..., 1], c[..., 2], c[..., 3]
    return np.stack([z + w, gx * w + x, gx * w - x, gy * w + y, gy * w - y], axis=-1)


def outside_frustum(c):
    """Triangles (F, 3, 4) wholly outside one frustum plane, or wholly before the near plane."""
    x, y, z, w = c[..., 0], c[..., 1], c[..., 2], c[..., 3]
    return ((x > w).all(1) | (-x > w).all(1) | (y > w).all(1) | (-y > w).all(1) | (z > w).all(1) | (z < -w).all(1))


def clip_near_and_guard(tri, gx, gy):
    """Sutherland-Hodgman against the near plane and the guard band, one
    triangle (3, 4) at a time in plain float64. Returns the polygon as a list
    of (clip position, barycentric weights over the original triangle); each
    new vertex is interpolated from the edge's inside end ``a`` towards the
    outside end ``b``: ``t = da / (da - db)``, ``v = a + t (b - a)``."""
    poly = [(list(map(float, tri[k])), [1.0 if i == k else 0.0 for i in range(3)]) for k in range(3)]

    def distances(c):
        x, y, z, w = c
        return (z + w, gx * w + x, gx * w - x, gy * w + y, gy * w - y)

    for plane in range(5):
        out = []
        n = len(poly)
        for i in range(n):
            p, q = poly[i], poly[(i + 1) % n]
            dp, dq = distances(p[0])[plane], distances(q[0])[plane]
            if dp >= 0.0:
                out.append(p)
            if (dp >= 0.0) != (dq >= 0.0):
                (a, da), (b, db) = ((p, dp), (q, dq)) if dp >= 0.0 else ((q, dq), (p, dp))
                t = da / (da - db)
                out.append(
                    (
                        [a[0][j] + (b[0][j] - a[0][j]) * t for j in range(4)],
                        [a[1][j] + (b[1][j] - a[1][j]) * t for j in range(3)],
                    )
                )
        poly = out
        if len(poly) < 3:
            return []
    return poly


def fan(poly):
    """A convex polygon as the triangles ``(0, k, k + 1)``."""
    return [(poly[0], poly[k], poly[k + 1]) for k in range(1, len(poly) - 1)]


# ======================================== docs/pipeline.md 4: window coordinates


def snap(v):
    """To 1/256 pixel: ``floor(256 v + 0.5)``, an integer."""
    return np.floor(v * float(SUBPIXEL) + 0.5).astype(np.int64)


def to_window(c, width, height):
    """``x_w = (x/w + 1) W/2``, ``y_w = (1 - y/w) H/2`` (y down), snapped;
    with ``z_ndc = z/w`` and ``1/w``."""
    x, y, z, w = c[..., 0], c[..., 1], c[..., 2], c[..., 3]
    X = snap((x / w + 1.0) * (0.5 * width))
    Y = snap((1.0 - y / w) * (0.5 * height))
    return X, Y, z / w, 1.0 / w


def signed_area2(X, Y):
    """Twice the signed window-space area (exact integers; negative = front-facing)."""
    return (X[..., 1] - X[..., 0]) * (Y[..., 2] - Y[..., 0]) - (X[..., 2] - X[..., 0]) * (Y[..., 1] - Y[..., 0])


def edge_function(Xa, Ya, Xb, Yb, Px, Py):
    """``E(P) = (Xb - Xa)(Py - Ya) - (Yb - Ya)(Px - Xa)``, positive inside."""
    return (Xb - Xa) * (Py - Ya) - (Yb - Ya) * (Px - Xa)


def is_top_left(dx, dy):
    """A top edge (horizontal, running +x, the interior below) or a left edge (running up)."""
    return ((dy == 0) & (dx > 0)) | (dy < 0)


def floor_div(n, d):
    return n // d


def ceil_div(n, d):
    return -((-n) // d)


def pixel_bounds(X, Y, width, height):
    """The columns and rows ``[x0, x1] x [y0, y1]`` whose centres a triangle's box can hold."""
    x0 = np.maximum(ceil_div(X.min(1) - HALF_PIXEL, SUBPIXEL), 0)
    x1 = np.minimum(floor_div(X.max(1) - HALF_PIXEL, SUBPIXEL), width - 1)
    y0 = np.maximum(ceil_div(Y.min(1) - HALF_PIXEL, SUBPIXEL), 0)
    y1 = np.minimum(floor_div(Y.max(1) - HALF_PIXEL, SUBPIXEL), height - 1)
    return x0, x1, y0, y1


def coverage(X, Y, Px, Py):
    """Exact coverage of pixel centres ``(Px, Py)`` (sub-pixel units) by
    triangles with ``area2 > 0``, one (triangle, pixel) candidate per array
    row: covered iff, for every
    edge ``k`` (``(1, 2), (2, 0), (0, 1)``, opposite vertex ``k``),
    ``E_k > 0``, or ``E_k == 0`` on a top-left edge. Returns the mask and the
    edge values (n, 3)."""
    E = np.empty(X.shape, dtype=np.int64)
    inside = np.ones(len(X), dtype=bool)
    for k, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
        E[:, k] = edge_function(X[:, a], Y[:, a], X[:, b], Y[:, b], Px, Py)
        top_left = is_top_left(X[:, b] - X[:, a], Y[:, b] - Y[:, a])
        inside &= (E[:, k] > 0) | ((E[:, k] == 0) & top_left)
    return inside, E


# ==================================== docs/pipeline.md 5: interpolation and depth


def perspective_weights(lam, inv_w, beta):
    """``b_i = sum_k beta_k[i] lambda_k inv_w_k / sum_k lambda_k inv_w_k``:
    the perspective-correct weights of the original triangle's vertices."""
    q = lam * inv_w  # (n, 3)
    return np.einsum("nk,nki->ni", q, beta) / q.sum(1, keepdims=True)


@dataclass
class Pieces:
    """Set-up (sub-)triangles in window space, vertices ordered so that area2 > 0."""

    X: np.ndarray  # (P, 3) int64
    Y: np.ndarray
    z: np.ndarray  # (P, 3) NDC depth
    inv_w: np.ndarray  # (P, 3)
    beta: np.ndarray  # (P, 3, 3) weights of each vertex over the original triangle
    area2: np.ndarray  # (P,) > 0
    front: np.ndarray  # (P,) counter-clockwise in NDC
    tri: np.ndarray  # (P,) index of the original triangle
    order: np.ndarray  # (P,) drawing order


def set_up(X, Y, z, inv_w, beta, tri, order, cull_back_faces):
    """docs/pipeline.md 4: drop zero-area (and, culling, back-facing) pieces,
    record facing, and reorder ``(0, 2, 1)`` where ``area2 < 0``."""
    area = signed_area2(X, Y)
    keep = (area != 0) & ~(cull_back_faces & (area > 0))
    X, Y, z, inv_w, beta, tri, order, area = (a[keep] for a in (X, Y, z, inv_w, beta, tri, order, area))
    front = area < 0
    swap = np.where(front[:, None], [0, 2, 1], [0, 1, 2])
    take = lambda a: np.take_along_axis(a, swap.reshape(swap.shape + (1,) * (a.ndim - 2)), axis=1)
    return Pieces(take(X), take(Y), take(z), take(inv_w), take(beta), np.abs(area), front, tri, order)


def rasterise(pc: Pieces, width, height):
    """Every covered pixel centre of every piece, the depth test resolved:
    nearest ``z = sum lambda_k z_k`` wins, ``z < 1`` (the cleared far value),
    ties keep the first drawn (the strict ``<`` of drawing in order). Returns
    per pixel (H*W,) the winning piece (-1 where empty) and its ``lambda`` (H*W, 3)."""
    best_z = np.full(width * height, 1.0)
    best_order = np.full(width * height, np.iinfo(np.int64).max)
    best_piece = np.full(width * height, -1)
    best_lam = np.zeros((width * height, 3))
    x0, x1, y0, y1 = pixel_bounds(pc.X, pc.Y, width, height)
    bw, bh = np.maximum(x1 - x0 + 1, 0), np.maximum(y1 - y0 + 1, 0)
    size = bw * bh
    ends = np.cumsum(size)
    start = 0
    while start < len(size):
        # A batch of pieces with about BATCH_CANDIDATES candidate pixels (at least one piece).
        stop = max(int(np.searchsorted(ends, ends[start] - size[start] + BATCH_CANDIDATES, "right")), start + 1)
        pieces = np.arange(start, stop)
        start = stop
        n = size[pieces]
        if n.sum() == 0:
            continue
        piece = np.repeat(pieces, n)
        local = np.arange(len(piece)) - np.repeat(np.cumsum(n) - n, n)
        px = x0[piece] + local % bw[piece]
        py = y0[piece] + local // bw[piece]
        inside, E = coverage(pc.X[piece], pc.Y[piece], SUBPIXEL * px + HALF_PIXEL, SUBPIXEL * py + HALF_PIXEL)
        piece, px, py, E = piece[inside], px[inside], py[inside], E[inside]
        lam = E / pc.area2[piece, None].astype(np.float64)
        z = (lam * pc.z[piece]).sum(1)
        pix = py * width + px
        # Nearest first, then first drawn; the first row per pixel is its winner.
        o = np.lexsort((pc.order[piece], z, pix))
        pix, z, piece, lam = pix[o], z[o], piece[o], lam[o]
        first = np.ones(len(pix), dtype=bool)
        first[1:] = pix[1:] != pix[:-1]
        pix, z, piece, lam = pix[first], z[first], piece[first], lam[first]
        order = pc.order[piece]
        wins = (z < best_z[pix]) | ((z == best_z[pix]) & (order < best_order[pix]))
        pix, z, piece, lam, order = pix[wins], z[wins], piece[wins], lam[wins], order[wins]
        best_z[pix], best_order[pix], best_piece[pix], best_lam[pix] = z, order, piece, lam
    return best_piece, best_lam


# ======================================================================= render


@dataclass
class Triangles:
    """All meshes' triangles, meshes in scene order and each mesh's in its
    order (``drawing_order`` draws a mesh's front faces first), as shading
    reads them."""

    p: np.ndarray  # (F, 3, 3) corner positions
    n: np.ndarray  # (F, 3, 3) corner normals, the face normal where the vertex has none
    face: np.ndarray  # (F, 3) unit face normals
    material: np.ndarray  # (F,) index into the material table
    view_depth: np.ndarray  # (F, 3)
    clip: np.ndarray  # (F, 3, 4)
    tint: np.ndarray  # (F, 3, 3) corner vertex colours, 1 where the mesh has none
    mesh: np.ndarray  # (F,) the index of the triangle's mesh in the scene


def posed(mesh, model):
    """The mesh's positions (float32) and vertex normals in world space under
    the instance transform ``model`` (transform.rs): positions through the
    matrix, normals through its inverse transpose, a mirror's winding reversed."""
    positions = np.asarray(mesh.positions, dtype=np.float32).astype(np.float64)
    indices = np.asarray(mesh.indices, dtype=np.int64).reshape(-1, 3)
    if mesh.normals is not None:
        normals = np.asarray(mesh.normals, dtype=np.float64)[indices]
    else:
        normals = vertex_normals(positions.astype(np.float32), indices, mesh.crease_angle)
    linear = model[:3, :3]
    positions = (positions @ linear.T + model[:3, 3]).astype(np.float32)
    n = normals @ np.linalg.inv(linear)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.where((length(normals) > 0)[..., None], n / length(n)[..., None], 0.0).astype(np.float32).astype(np.float64)
    if np.linalg.det(linear) < 0:
        indices, n = indices[:, [0, 2, 1]], n[:, [0, 2, 1]]
    return positions, indices, n


def gather_triangles(scene, view, proj):
    """Every mesh's drawable triangles (non-zero area) with their normals and materials."""
    parts, table = [], []
    for m, ((mesh, override), model) in enumerate(zip(scene.meshes, scene.transforms)):
        positions, indices, n = posed(mesh, np.asarray(model, dtype=np.float64))
        p = positions.astype(np.float64)[indices]
        face, ok = face_normals(p[:, 0], p[:, 1], p[:, 2])
        n = np.where((length(n) > 0)[..., None], n, face[:, None, :])
        if override is not None:
            mats, ids = [override], np.zeros(len(indices), dtype=np.int64)
        elif len(mesh.materials) > 0:
            mats, ids = list(mesh.materials), np.asarray(mesh.material_ids, dtype=np.int64)
        else:
            mats, ids = [_raster.Material()], np.zeros(len(indices), dtype=np.int64)
        ids = ids + len(table)
        table.extend(mats)
        v = transform(view, np.concatenate([positions.astype(np.float64), np.ones((len(positions), 1))], axis=1))
        c = transform(proj, v)
        colors = np.ones((len(positions), 3)) if mesh.colors is None else np.asarray(mesh.colors, dtype=np.float64)
        parts.append((p[ok], n[ok], face[ok], ids[ok], (-v[:, 2])[indices][ok], c[indices][ok], colors[indices][ok], np.full(ok.sum(), m)))
    joined = [np.concatenate([part[i] for part in parts]) for i in range(8)]
    return Triangles(*joined), table


def assemble(tris: Triangles, width, height, cull_back_faces):
    """docs/pipeline.md 3 and 4: drop what lies outside the frustum, clip
    what crosses the near plane or the guard band, and set up every piece."""
    gx = 1.0 + 2.0 * GUARD_BAND_PIXELS / width
    gy = 1.0 + 2.0 * GUARD_BAND_PIXELS / height
    clip = tris.clip
    keep = ~outside_frustum(clip)
    whole = keep & (plane_distances(clip, gx, gy) >= 0).all(axis=(1, 2))
    f = np.nonzero(whole)[0]
    X, Y, z, inv_w = to_window(clip[f], width, height)
    beta = np.broadcast_to(np.eye(3), (len(f), 3, 3))
    blocks = [(X, Y, z, inv_w, beta, f, 8 * f)]
    cut = []
    for t in np.nonzero(keep & ~whole)[0]:
        for k, piece in enumerate(fan(clip_near_and_guard(clip[t], gx, gy))):
            cut.append((t, k, np.array([v[0] for v in piece]), np.array([v[1] for v in piece])))
    if cut:
        c = np.stack([x[2] for x in cut])
        t = np.array([x[0] for x in cut])
        blocks.append((*to_window(c, width, height), np.stack([x[3] for x in cut]), t, 8 * t + np.array([x[1] for x in cut])))
    X, Y, z, inv_w, beta, tri, order = (np.concatenate([b[i] for b in blocks]) for i in range(7))
    return set_up(X, Y, z, inv_w, beta, tri, drawing_order(tris.mesh, tri, order, signed_area2(X, Y)), cull_back_faces)


def drawing_order(mesh, tri, order, area2):
    """docs/pipeline.md 5: meshes in scene order; within a mesh its front
    faces, then its back faces, each in mesh order (``order``: 8 per
    triangle, and its piece). A triangle faces as its clipped polygon does:
    the sum of its pieces' ``area2``, negative for a front face."""
    polygon = np.zeros(len(mesh), dtype=np.int64)
    np.add.at(polygon, tri, area2)
    count = np.bincount(mesh, minlength=mesh.max(initial=0) + 1)
    start = np.cumsum(count) - count
    m = mesh[tri]
    # Mesh m's triangles t in [start, start + count): fronts at 8 (start + t), backs 8 count later.
    return order + 8 * (start[m] + (polygon[tri] >= 0) * count[m])


def surface(table, material, tint=None):
    """The material table gathered at per-point material indices; ``tint``
    (per point, a vertex colour) multiplies ``ka`` and ``kd`` (README 'Vertex colours')."""
    rows = lambda get: np.array([get(m) for m in table], dtype=np.float64)
    ka, kd, ks, ke = (rows(lambda m, a=a: getattr(m, a)) for a in ("ka", "kd", "ks", "ke"))
    p = rows(lambda m: m.shininess)
    t = 1.0 if tint is None else tint
    return Surface(ka[material] * t, kd[material] * t, ks[material], ke[material], p[material])


def render(
    scene,
    camera,
    width,
    height,
    shading="phong",
    specular="blinn",
    local_viewer=None,
    two_sided=False,
    cull_back_faces=False,
    threads=None,
    linear=False,
    depth=False,
    refraction="double",
):
    """Render ``scene`` as :meth:`raster.Scene.render` does (same arguments,
    same arrays); ``threads`` is accepted and ignored. Transparent meshes go
    through the passes of SPEC.md 'Refraction' (``draw_transparent``)."""
    if shading not in ("flat", "gouraud", "phong"):
        raise ValueError(f"shading must be 'flat', 'gouraud' or 'phong', got {shading!r}")
    if specular not in ("blinn", "phong"):
        raise ValueError(f"specular must be 'blinn' or 'phong', got {specular!r}")
    if refraction not in ("none", "single", "double"):
        raise ValueError(f"refraction must be 'none', 'single' or 'double', got {refraction!r}")
    width, height = int(width), int(height)
    if width <= 0 or height <= 0:
        raise ValueError(f"image size {width}x{height} is invalid")
    eye, target, up = (np.array(v, dtype=np.float64) for v in (camera.eye, camera.target, camera.up))
    aspect = width / height
    view = look_at(eye, target, up)
    if camera.fov is None and camera.height is None:  # a camera from matrices: its own projection
        proj = np.asarray(camera.projection_matrix(aspect), dtype=np.float64)
    elif camera.is_orthographic:
        proj = orthographic(camera.height, aspect, camera.near, camera.far)
    else:
        proj = perspective(camera.fov, aspect, camera.near, camera.far)
    if local_viewer is None:
        local_viewer = not camera.is_orthographic  # SPEC.md 'Conventions'

    background = rgb3(scene.background)
    out_linear = np.broadcast_to(background, (height * width, 3)).copy()
    out_rgb = np.broadcast_to(background, (height * width, 3)).copy()
    out_depth = np.full(height * width, np.inf)

    if scene.meshes:
        tris, table = gather_triangles(scene, view, proj)
        everything = assemble(tris, width, height, cull_back_faces)
        glass_tri = np.array([m.transparent for m in table])[tris.material]
        # Transparent triangles are left to the transparent passes.
        pc = select(everything, ~glass_tri[everything.tri])
        piece, lam = rasterise(pc, width, height)
        opaque_z = np.ones(width * height)
        pix = np.nonzero(piece >= 0)[0]
        piece, lam = piece[pix], lam[pix]
        opaque_z[pix] = (lam * pc.z[piece]).sum(1)
        tri = pc.tri[piece]
        b = perspective_weights(lam, pc.inv_w[piece], pc.beta[piece])
        out_depth[pix] = (b * tris.view_depth[tri]).sum(1)
        # docs/pipeline.md 6: two-sided lighting negates every normal of a back-facing piece.
        flip = np.where(two_sided & ~pc.front[piece], -1.0, 1.0)
        if shading == "phong":
            colour, clamped = shade_phong(scene, tris, table, specular, tri, flip, b, eye, target, local_viewer)
        else:
            # Lit once per (triangle, facing): flat at the centroid, Gouraud at the corners.
            key, inv = np.unique(2 * tri + (flip < 0), return_inverse=True)
            inv = inv.reshape(-1)
            t_u, flip_u = key // 2, np.where(key % 2 == 1, -1.0, 1.0)
            if shading == "flat":
                c = shade_flat(scene, tris, table, specular, t_u, flip_u, eye, target, local_viewer)
                colour, clamped = c[inv], np.clip(c, 0.0, 1.0)[inv]
            else:
                c = shade_gouraud_corners(scene, tris, table, specular, t_u, flip_u, eye, target, local_viewer)
                colour = np.einsum("ni,nic->nc", b, c[inv])
                clamped = np.einsum("ni,nic->nc", b, np.clip(c, 0.0, 1.0)[inv])
        out_linear[pix] = colour
        out_rgb[pix] = clamped
        if glass_tri.any():
            screen = Screen(view, proj, eye, target, width, height)
            opaque = Opaque(out_linear.copy(), out_depth.copy())
            pix, colour = draw_transparent(scene, table, tris, everything, glass_tri, screen, opaque, opaque_z, refraction, width, height)
            out_linear[pix] = colour
            out_rgb[pix] = np.clip(colour, 0.0, 1.0)

    return ReferenceFrame(
        rgb=quantise(out_rgb).reshape(height, width, 3),
        linear=out_linear.astype(np.float32).reshape(height, width, 3) if linear else None,
        depth=out_depth.astype(np.float32).reshape(height, width) if depth else None,
        width=width,
        height=height,
    )


def quantise(c):
    """8-bit output: ``floor(clamp(c, 0, 1) * 255 + 0.5)``."""
    return np.floor(np.clip(c, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


# ============================================== SPEC.md 'Shading modes'


def shade_flat(scene, tris, table, model, t, flip, eye, target, local_viewer):
    """flat: one colour per triangle, lit at the centroid with the face normal."""
    centroid = tris.p[t].sum(1) / 3.0
    N = tris.face[t] * flip[:, None]
    V = viewer(centroid, eye, target, local_viewer)
    return shade(scene, surface(table, tris.material[t], tris.tint[t].sum(1) / 3.0), model, centroid, N, V)


def shade_gouraud_corners(scene, tris, table, model, t, flip, eye, target, local_viewer):
    """gouraud: each corner lit at its position with its vertex normal; (n, 3 corners, rgb)."""
    s = surface(table, np.repeat(tris.material[t], 3), tris.tint[t].reshape(-1, 3))
    P = tris.p[t].reshape(-1, 3)
    N = (tris.n[t] * flip[:, None, None]).reshape(-1, 3)
    V = viewer(P, eye, target, local_viewer)
    return shade(scene, s, model, P, N, V).reshape(-1, 3, 3)


def shade_phong(scene, tris, table, model, t, flip, b, eye, target, local_viewer):
    """phong: position and normal interpolated, the normal renormalised (the
    face normal where it vanishes), lit per pixel, clamped per pixel."""
    P = np.einsum("ni,nic->nc", b, tris.p[t])
    N = np.einsum("ni,nic->nc", b, tris.n[t]) * flip[:, None]
    len2 = dot(N, N)
    good = (len2 > MIN_NORMAL_LENGTH2) & np.isfinite(len2)
    with np.errstate(divide="ignore", invalid="ignore"):
        N = np.where(good[:, None], N / np.sqrt(np.where(good, len2, 1.0))[:, None], tris.face[t] * flip[:, None])
    V = viewer(P, eye, target, local_viewer)
    c = shade(scene, surface(table, tris.material[t], np.einsum("ni,nic->nc", b, tris.tint[t])), model, P, N, V)
    return c, np.clip(c, 0.0, 1.0)


# ============================================== SPEC.md 'Refraction' (docs/refraction.md)

# transparent.rs: total internal reflections followed inside before a path is given up.
MAX_INTERNAL_BOUNCES = 2
# transparent.rs: next_surface's refinement steps, and the halvings of its first guess.
REFINE_STEPS = 3
GUESS_HALVINGS = 4
# transparent.rs: the smallest |dot(direction, forward)| a depth difference is divided by.
MIN_AXIAL = 1e-3
# environment.rs: the procedural sky and checker.
SKY_ZENITH = np.array([0.15, 0.35, 0.8])
SKY_HORIZON = np.array([0.85, 0.9, 1.0])
SKY_GROUND = np.array([0.3, 0.27, 0.24])
CHECKER_SQUARES = (16.0, 8.0)
CHECKER_LIGHT, CHECKER_DARK = 0.9, 0.1


def mirror(I, N):
    """The mirror direction of ``I`` about ``N``: ``I - 2 dot(N, I) N``."""
    return I - 2.0 * dot(N, I)[..., None] * N


def refract(I, N, eta):
    """SPEC.md's vector Snell: ``cos_i = -N.I``, ``k = 1 - eta^2 (1 - cos_i^2)``,
    ``T = eta I + (eta cos_i - sqrt k) N``. Returns ``(T, tir)``; T is zero where ``k < 0``."""
    eta = np.asarray(eta, dtype=np.float64)
    cos_i = -dot(N, I)
    k = 1.0 - eta * eta * (1.0 - cos_i * cos_i)
    tir = k < 0
    T = eta[..., None] * I + (eta * cos_i - np.sqrt(np.maximum(k, 0.0)))[..., None] * N
    return np.where(tir[..., None], 0.0, T), tir


def fresnel(model, cos_i, n1, n2):
    """The Fresnel split ``(R, T)`` of unpolarised light from index ``n1`` into ``n2``.
    exact: the s and p amplitudes averaged, ``T`` from the transmission coefficients
    with the factor ``n2 cos_t / (n1 cos_i)``; schlick: ``R0 + (1 - R0)(1 - c)^5``
    (c on the less dense side), ``T = 1 - R``. Total internal reflection: ``(1, 0)``."""
    cos_i = np.clip(cos_i, 0.0, 1.0)
    n1, n2 = np.broadcast_arrays(np.asarray(n1, dtype=np.float64), np.asarray(n2, dtype=np.float64))
    sin_t2 = (n1 / n2) ** 2 * (1.0 - cos_i * cos_i)
    tir = sin_t2 > 1.0
    cos_t = np.sqrt(np.maximum(1.0 - sin_t2, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        if model == "schlick":
            r0 = ((n1 - n2) / (n1 + n2)) ** 2
            c = np.where(n1 <= n2, cos_i, cos_t)
            R = r0 + (1.0 - r0) * (1.0 - c) ** 5
            T = 1.0 - R
        else:
            a, b, c, d = n1 * cos_i, n2 * cos_t, n2 * cos_i, n1 * cos_t
            rs, rp = (a - b) / (a + b), (c - d) / (c + d)
            ts, tp = 2.0 * a / (a + b), 2.0 * a / (c + d)
            R = 0.5 * (rs * rs + rp * rp)
            T = np.where(a > 0, 0.5 * (ts * ts + tp * tp) * b / a, 0.0)
            grazing = (a + b == 0) | (c + d == 0)
            R, T = np.where(grazing, 1.0, R), np.where(grazing, 0.0, T)
    return np.where(tir, 1.0, R), np.where(tir, 0.0, T)


def absorption(beta, d):
    """SPEC.md: the transmittance ``exp(-beta d)`` per channel."""
    return np.exp(-np.asarray(beta, dtype=np.float64) * np.asarray(d, dtype=np.float64)[..., None])


def cauchy(a, b, wavelength_um):
    """Cauchy's ``n = A + B / lambda^2`` (lambda in micrometres)."""
    return a + b / (wavelength_um * wavelength_um)


def equirect_uv(d):
    """Longitude ``1/2 + atan2(x, -z) / 2 pi`` and colatitude ``acos(y) / pi`` of unit ``d``."""
    return 0.5 + np.arctan2(d[..., 0], -d[..., 2]) / (2 * np.pi), np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / np.pi


def environment(scene, d):
    """What a ray along unit ``d`` (n, 3) sees where it leaves the scene:
    the scene's environment (a colour, 'sky' or 'checker'; PNG images are the
    core's alone), the background colour where it has none."""
    env = scene.environment
    if env is None:
        env = scene.background
    if isinstance(env, str) and env == "sky":
        up = np.minimum(d[..., 1], 1.0)[..., None]
        return np.where(up >= 0, SKY_HORIZON + (SKY_ZENITH - SKY_HORIZON) * up, SKY_GROUND)
    if isinstance(env, str) and env == "checker":
        u, v = equirect_uv(d)
        cell = np.floor(u * CHECKER_SQUARES[0]) + np.floor(v * CHECKER_SQUARES[1])
        return np.repeat(np.where(cell % 2 == 0, CHECKER_LIGHT, CHECKER_DARK)[..., None], 3, axis=-1)
    if isinstance(env, (str, bytes)) or hasattr(env, "__fspath__"):
        raise ValueError(f"the reference renders no image environments, got {env!r}")
    return np.broadcast_to(np.asarray(env, dtype=np.float64) * np.ones(3), d.shape).copy()


@dataclass
class Layer:
    """One transparent pass, per pixel: glass material (-1 where none), NDC z, view depth, unit normal."""

    material: np.ndarray
    z: np.ndarray
    depth: np.ndarray
    normal: np.ndarray


def select(pc: Pieces, keep):
    """The pieces where ``keep``."""
    return Pieces(*(getattr(pc, f)[keep] for f in Pieces.__dataclass_fields__))


def transparent_layer(pc: Pieces, tris: Triangles, width, height):
    """Rasterise glass pieces: the nearest per pixel, its Phong normal (never flipped) and depth."""
    n = width * height
    layer = Layer(np.full(n, -1), np.ones(n), np.full(n, np.inf), np.zeros((n, 3)))
    piece, lam = rasterise(pc, width, height)
    pix = np.nonzero(piece >= 0)[0]
    piece, lam = piece[pix], lam[pix]
    tri = pc.tri[piece]
    b = perspective_weights(lam, pc.inv_w[piece], pc.beta[piece])
    N = np.einsum("ni,nic->nc", b, tris.n[tri])
    len2 = dot(N, N)
    good = (len2 > MIN_NORMAL_LENGTH2) & np.isfinite(len2)
    with np.errstate(divide="ignore", invalid="ignore"):
        N = np.where(good[:, None], N / np.sqrt(np.where(good, len2, 1.0))[:, None], tris.face[tri])
    layer.material[pix] = tris.material[tri]
    layer.z[pix] = (lam * pc.z[piece]).sum(1)
    layer.depth[pix] = (b * tris.view_depth[tri]).sum(1)
    layer.normal[pix] = N
    return layer


class Screen:
    """Pixel rays, projection of points to pixels and view depth (transparent.rs ``Screen``)."""

    def __init__(self, view, proj, eye, target, width, height):
        self.view, self.view_proj = view, proj @ view
        self.inv = np.linalg.inv(self.view_proj)
        self.forward = normalize(target - eye)
        self.width, self.height = width, height

    def ray(self, pix, depth):
        """Unit direction through each pixel centre, and the point on it at view depth ``depth``."""
        x, y = pix % self.width, pix // self.width
        nx = (x + 0.5) / self.width * 2 - 1
        ny = 1 - (y + 0.5) / self.height * 2

        def unproject(z):
            c = np.stack([nx, ny, np.full(len(nx), z), np.ones(len(nx))], axis=1) @ self.inv.T
            return c[:, :3] / c[:, 3:]

        near, far = unproject(-1.0), unproject(1.0)
        d = normalize(far - near)
        t = (depth - self.view_depth(near)) / dot(d, self.forward)
        return d, near + d * t[:, None]

    def view_depth(self, p):
        return -(p @ self.view[2, :3] + self.view[2, 3])

    def pixel(self, p):
        """The pixel index each point projects into, and whether it is on screen (in front of the camera)."""
        c = np.concatenate([p, np.ones((len(p), 1))], axis=1) @ self.view_proj.T
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.floor((c[:, 0] / c[:, 3] + 1) * 0.5 * self.width)
            y = np.floor((1 - c[:, 1] / c[:, 3]) * 0.5 * self.height)
        ok = (c[:, 3] > 0) & (x >= 0) & (y >= 0) & (x < self.width) & (y < self.height)
        return np.where(ok, y * self.width + x, 0).astype(np.int64), ok


@dataclass
class Opaque:
    colour: np.ndarray  # (H*W, 3) unclamped
    depth: np.ndarray  # (H*W,) view depth, inf where empty


def next_surface(screen, back, front, P, D):
    """Where a ray inside from ``P`` along ``D`` meets the surface, and its normal
    there: the back layer if the ray runs away from the camera, the front one if
    towards it, as a height field of view depth. Solves ``g(s) = depth(P + s D) -
    layer depth at its pixel = 0``: the distance to the layer's depth at P's pixel
    (halved up to ``GUESS_HALVINGS`` times while it lands off the layer), then up
    to ``REFINE_STEPS`` steps, each the better of a secant step (from ``s = 0`` at
    first) and a fixed-point step, while ``|g|`` shrinks. Returns ``(found, Q, normal)``."""
    n = len(P)
    pix, ok = screen.pixel(P)
    away = dot(D, screen.forward) >= 0
    pick = lambda a, b: np.where(away.reshape((-1,) + (1,) * (a.ndim - 1)), a, b)
    found = ok & (pick(back.material[pix], front.material[pix]) >= 0)
    depth = pick(back.depth[pix], front.depth[pix])
    normal = pick(back.normal[pix], front.normal[pix])
    axial = dot(D, screen.forward)
    axial = np.where(away, np.maximum(axial, MIN_AXIAL), np.minimum(axial, -MIN_AXIAL))
    start = screen.view_depth(P)

    def g(s):
        """g at s, the normal there, and whether P + s D lands on the layer."""
        q = P + s[:, None] * D
        qpix, qok = screen.pixel(q)
        qok &= pick(back.material[qpix], front.material[qpix]) >= 0
        return start + s * axial - pick(back.depth[qpix], front.depth[qpix]), pick(back.normal[qpix], front.normal[qpix]), qok

    with np.errstate(divide="ignore", invalid="ignore"):
        guess = (depth - start) / axial
    sa, ga = np.zeros(n), start - depth
    sb = np.where(np.isfinite(guess), np.maximum(guess, 0.0), 0.0)
    gb, nb, on = g(sb)
    for _ in range(GUESS_HALVINGS):
        sb = np.where(on, sb, sb * 0.5)
        g2, n2, on2 = g(sb)
        gb, nb, on = np.where(on, gb, g2), np.where(on[:, None], nb, n2), on | on2
    # Never on the layer: the surface is left where the ray is.
    sb, nb = np.where(on, sb, 0.0), np.where(on[:, None], nb, normal)
    going = on.copy()
    for _ in range(REFINE_STEPS):
        going &= gb != 0
        # The secant step and the fixed-point step; the one nearer the crossing is kept.
        with np.errstate(divide="ignore", invalid="ignore"):
            secant = np.where(gb != ga, sb - gb * (sb - sa) / (gb - ga), np.nan)
        fixed = sb - gb / axial
        tries = []
        for s in (secant, fixed):
            usable = np.isfinite(s) & (s >= 0)
            gs, ns, ons = g(np.where(usable, s, 0.0))
            tries.append((s, gs, ns, usable & ons))
        (s1, g1, n1, ok1), (s2, g2, n2, ok2) = tries
        first = ok1 & (~ok2 | (np.abs(g1) <= np.abs(g2)))
        sc, gc, nc = np.where(first, s1, s2), np.where(first, g1, g2), np.where(first[:, None], n1, n2)
        going &= (ok1 | ok2) & (np.abs(gc) < np.abs(gb))
        sa, ga = np.where(going, sb, sa), np.where(going, gb, ga)
        sb, gb, nb = np.where(going, sc, sb), np.where(going, gc, gb), np.where(going[:, None], nc, nb)
    return found, P + sb[:, None] * D, nb


def background(scene, screen, opaque: Opaque, P, D):
    """What a ray leaving at ``P`` along ``D`` sees: the opaque image where it
    meets the plane of the opaque depth behind P, the environment where there is none."""
    out = environment(scene, D)
    pix, ok = screen.pixel(P)
    behind = opaque.depth[pix]
    ok &= np.isfinite(behind)
    gap = behind - screen.view_depth(P)
    touching = ok & (gap <= 0)
    out[touching] = opaque.colour[pix[touching]]
    axial = dot(D, screen.forward)
    ahead = ok & (gap > 0) & (axial >= MIN_AXIAL)
    with np.errstate(divide="ignore", invalid="ignore"):
        H = P + D * (gap / axial)[:, None]
    hpix, hok = screen.pixel(np.where(ahead[:, None], H, P))
    hit = ahead & hok & np.isfinite(opaque.depth[hpix])
    out[hit] = opaque.colour[hpix[hit]]
    return out


def transmitted(scene, screen, back, front, opaque, refraction, model, ior, beta, P, I, N):
    """The light reaching entry points ``P`` along the refracted view rays (transparent.rs)."""
    if refraction == "none":
        D, tir = I, np.zeros(len(I), dtype=bool)
    else:
        D, tir = refract(I, N, 1.0 / ior)
        D = normalize(D)
    if refraction != "double":
        found, Q, _ = next_surface(screen, back, front, P, D)
        d = np.where(found, length(Q - P), 0.0)
        return np.where(tir[:, None], 0.0, absorption(beta, d) * background(scene, screen, opaque, P, D))
    out = np.zeros_like(P)
    live = ~tir
    travelled = np.zeros(len(P))
    for _ in range(MAX_INTERNAL_BOUNCES + 1):
        idx = np.nonzero(live)[0]
        if len(idx) == 0:
            break
        found, Q, normal = next_surface(screen, back, front, P[idx], D[idx])
        # No surface to leave by (an open mesh): straight on.
        lost = idx[~found]
        out[lost] = absorption(beta[lost], travelled[lost]) * background(scene, screen, opaque, P[lost], D[lost])
        live[lost] = False
        idx, Q, normal = idx[found], Q[found], normal[found]
        travelled[idx] += length(Q - P[idx])
        P[idx] = Q
        inside = np.where((dot(normal, D[idx]) > 0)[:, None], -normal, normal)
        T, exit_tir = refract(D[idx], inside, ior[idx])
        leave = idx[~exit_tir]
        _, t = fresnel(model, -dot(inside[~exit_tir], D[leave]), ior[leave], 1.0)
        seen = background(scene, screen, opaque, P[leave], normalize(T[~exit_tir]))
        out[leave] = t[:, None] * absorption(beta[leave], travelled[leave]) * seen
        live[leave] = False
        D[idx[exit_tir]] = mirror(D[idx[exit_tir]], inside[exit_tir])
    return out


def draw_transparent(scene, table, tris, pc, glass_tri, screen, opaque, opaque_z, refraction, width, height):
    """The transparent passes over the opaque image: the colour (n, 3) at each pixel ``pix`` where glass is nearest."""
    back = transparent_layer(select(pc, glass_tri[pc.tri] & ~pc.front), tris, width, height)
    front = transparent_layer(select(pc, glass_tri[pc.tri] & pc.front), tris, width, height)
    pix = np.nonzero((front.material >= 0) & (front.z < opaque_z))[0]
    m = front.material[pix]
    ior = np.array([table[k].ior if table[k].transparent else (1.0,) * 3 for k in range(len(table))], dtype=np.float64)[m]
    beta = np.array([table[k].absorption if table[k].transparent else (0.0,) * 3 for k in range(len(table))], dtype=np.float64)[m]
    model = np.array([table[k].fresnel or "exact" for k in range(len(table))])[m]
    I, P = screen.ray(pix, front.depth[pix])
    N = front.normal[pix]
    N = np.where((dot(N, I) < 0)[:, None], N, -N)
    cos_i = -dot(N, I)
    reflected = environment(scene, mirror(I, N))
    out = np.zeros((len(pix), 3))
    for k in range(3):
        R = np.empty(len(pix))
        T = np.empty(len(pix))
        for name in ("exact", "schlick"):
            s = model == name
            R[s], T[s] = fresnel(name, cos_i[s], 1.0, ior[s, k])
        seen = np.zeros((len(pix), 3))
        for name in ("exact", "schlick"):
            s = np.nonzero(model == name)[0]
            seen[s] = transmitted(scene, screen, back, front, opaque, refraction, name, ior[s, k], beta[s], P[s].copy(), I[s], N[s].copy())
        out[:, k] = R * reflected[:, k] + T * seen[:, k]
    return pix, np.where(np.isfinite(out), out, 0.0)
