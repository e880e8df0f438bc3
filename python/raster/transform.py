"""4x4 model matrices for instance transforms (``Scene.add(mesh, material,
transform=...)``), as trimesh's ``transformations`` and Blender's ``mathutils``
build them: float64, column vectors (``p_world = M @ [x, y, z, 1]``), composed
with ``@`` right to left, so ``translate(t) @ rotate(a, axis) @ scale(s)``
scales first, then rotates, then moves. Angles are in degrees (SPEC.md).

>>> import numpy as np
>>> from raster import transform
>>> m = transform.translate((1, 0, 0)) @ transform.rotate(90, (0, 0, 1))
>>> np.round(m @ [1, 0, 0, 1], 12)
array([1., 1., 0., 1.])
"""

from __future__ import annotations

import math
from typing import Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

Matrix = npt.NDArray[np.float64]


def _vector(v: Sequence[float], what: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be 3 finite numbers, got {v!r}")
    return a


def _about(m: Matrix, point: Optional[Sequence[float]]) -> Matrix:
    """``m`` applied about ``point`` instead of the origin."""
    if point is None:
        return m
    p = _vector(point, "point")
    return translate(p) @ m @ translate(-p)


def identity() -> Matrix:
    """The identity: the mesh where it is."""
    return np.eye(4)


def translate(offset: Sequence[float]) -> Matrix:
    """Move by ``offset`` (x, y, z)."""
    m = np.eye(4)
    m[:3, 3] = _vector(offset, "offset")
    return m


def rotate(angle: float, axis: Sequence[float], point: Optional[Sequence[float]] = None) -> Matrix:
    """Rotate by ``angle`` degrees about ``axis`` (counter-clockwise looking
    down the axis towards the origin: the right-hand rule), through ``point``
    (default: the origin)."""
    a = _vector(axis, "axis")
    norm = float(np.linalg.norm(a))
    if norm == 0.0 or not math.isfinite(angle):
        raise ValueError(f"rotate needs a finite angle and a non-zero axis, got {angle!r} and {axis!r}")
    x, y, z = a / norm
    t = math.radians(angle)
    c, s, k = math.cos(t), math.sin(t), 1.0 - math.cos(t)
    m = np.eye(4)
    # Rodrigues' formula.
    m[:3, :3] = [
        [c + x * x * k, x * y * k - z * s, x * z * k + y * s],
        [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
        [z * x * k - y * s, z * y * k + x * s, c + z * z * k],
    ]
    return _about(m, point)


def scale(factor: Union[float, Sequence[float]], point: Optional[Sequence[float]] = None) -> Matrix:
    """Scale by one ``factor`` or by (sx, sy, sz), about ``point`` (default:
    the origin). Negative factors mirror (the renderer then reverses the
    winding, so front faces stay front)."""
    f = np.broadcast_to(np.asarray(factor, dtype=np.float64), (3,))
    if not np.all(np.isfinite(f)) or np.any(f == 0):
        raise ValueError(f"scale factors must be finite and non-zero, got {factor!r}")
    return _about(np.diag([*f, 1.0]), point)
