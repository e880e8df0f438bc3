"""Framing a mesh or scene: the camera fitted to its bounding sphere or
looking from a given eye (near and far from the sphere), the default key
light beside that camera, and the orbit of a turntable. Shared by the command
line and scene files."""

from __future__ import annotations

from typing import Optional, Sequence, Union

import numpy as np

from ._raster import Camera, DirectionalLight, Mesh, Scene
from .transform import rotate


def camera_for(
    target: Union[Mesh, Scene],
    aspect: float,
    fov: float = 45.0,
    orthographic: bool = False,
    eye: Optional[Sequence[float]] = None,
    look_at: Optional[Sequence[float]] = None,
    up: Optional[Sequence[float]] = None,
    direction: Optional[Sequence[float]] = None,
) -> Camera:
    """Fitted to ``target`` (from ``direction``) unless ``eye``, ``look_at`` or
    ``up`` is given; then near and far are the distance to the point looked at
    less and plus twice the bounding sphere's radius."""
    fitted = Camera.fit(target, direction=direction, fov=fov, orthographic=orthographic, aspect=aspect)
    if eye is None and look_at is None and up is None:
        return fitted
    aim = fitted.target if look_at is None else tuple(look_at)
    eye = fitted.eye if eye is None else tuple(eye)
    distance = float(np.linalg.norm(np.subtract(eye, aim)))
    radius = target.bounding_sphere()[1]
    near = max(distance - 2.0 * radius, distance * 1e-3) if not orthographic else 0.0
    far = distance + 2.0 * radius
    height = fitted.height or 2.0
    return Camera(eye, aim, fitted.up if up is None else tuple(up), fov=fov, near=near, far=max(far, near * 2.0 + 1e-6), orthographic=orthographic, height=height)


def key_light(camera: Camera) -> DirectionalLight:
    """The default light: from above, to the left of and behind the camera."""
    eye, target, up = (np.array(v, dtype=float) for v in (camera.eye, camera.target, camera.up))
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    towards_light = back + 0.9 * true_up - 0.6 * right
    return DirectionalLight(tuple(-towards_light), diffuse=0.85, specular=1.0)


def orbit(camera: Camera, frames: int) -> list[Camera]:
    """``frames`` cameras turning the eye once round the target, about the
    camera's up axis, counter-clockwise seen from above, the first the camera itself."""
    eye = np.array([*camera.eye, 1.0])
    turns = (rotate(360.0 * k / frames, camera.up, point=camera.target) for k in range(frames))
    return [camera.look_at(tuple((m @ eye)[:3]), camera.target) for m in turns]
