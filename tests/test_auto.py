"""``shading="auto"`` (issue 8, 'Model no more than a scene needs'): per
triangle the cheapest of flat, Gouraud and Phong whose conservative error
bound against Phong is within ``tolerance / 2``; the bounds themselves
(``error_bounds=True``), the id buffer, the per-mesh report, and the skips
(lights culled per mesh, no lobe where ks = 0, no attenuation arithmetic for
(1, 0, 0)), with ``Scene.explain`` and the CLI's ``--explain``.

Tolerances, and why:

- Bounds are upper bounds: for every drawn triangle, the largest error
  measured over its pixels, ``max_c |clip(mode.linear, 0, 1) -
  clip(phong.linear, 0, 1)| * 255``, must not exceed its bound by more than
  ``SLACK = 0.02`` levels. That is float32 rendering noise, not modelling
  error: the core's perspective-correct weights ``b_i = u_i / q`` come from
  float32 planes, and on sliver triangles covering one pixel they sum to 1
  only within ~6e-5 (measured: a triangle of constant colour 0.614, bound 0,
  drawn 0.0096 levels off by Gouraud over 3000 random scenes), so a colour
  of at most 1 carries up to ~0.015 levels of noise. 0.02 is 4% of the
  smallest budget checked (0.5 levels at tolerance 1): a bound that is a
  tuned guess rather than a bound fails by far more.
- Auto against Phong in 8-bit: each triangle's continuous error is at most
  ``tolerance / 2``, and rounding to 8 bits can add up to one level, so at
  least 99.9% of covered pixels must be within ``tolerance`` and none beyond
  ``2 * tolerance``.
- Seams: between 4-adjacent pixels of two triangles drawn in different modes,
  auto's jump minus Phong's jump is at most ``tolerance`` continuously (each
  side within ``tolerance / 2``); each side's 8-bit rounding can add under
  one level, so ``tolerance + 1``.
- Skips: a light that cannot reach a mesh adds exactly zero, so culling it
  leaves the image bit-identical both to the scene without that light and to
  the scene where it is evaluated at every pixel (auto there within its
  tolerance only: the light, kept, may widen a bound); ``ks = 0`` against
  ``ks = 1e-30`` (a lobe that adds at most 1e-30) and attenuation (1, 0, 0)
  against (1, 0, 1e-30) (``1 + 1e-30 d^2`` rounds to 1 in float32) must agree
  within 1 level in 8 bits and 1e-6 in linear colour.
"""

from __future__ import annotations

import functools
import math
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import pytest

from raster import Camera, DirectionalLight, Material, Mesh, PointLight, Scene, SpotLight
from raster.cli import main

SLACK = 0.02  # levels: float32 rendering noise (see the module docstring)
TOLERANCES = (1.0, 4.0)
SIZE = 144  # the matrix's image side: every triangle of the coarse meshes covers many pixels
MODES = ("flat", "gouraud", "phong")

# ---------------------------------------------------------------- helpers


def modes_from_bounds(bounds: np.ndarray, tolerance: float) -> np.ndarray:
    """Per triangle the mode auto picks by its rule: 0 flat if its flat bound is
    within half the tolerance, else 1 Gouraud if that one is, else 2 Phong;
    -1 where not drawn (NaN). Compared in float32, as the core does."""
    half = np.float32(tolerance) * np.float32(0.5)
    mode = np.where(bounds[:, 0] <= half, 0, np.where(bounds[:, 1] <= half, 1, 2))
    return np.where(np.isnan(bounds[:, 0]), -1, mode)


def per_triangle_max(ids: np.ndarray, values: np.ndarray, count: int) -> np.ndarray:
    """The largest of `values` over each triangle's pixels; -inf for triangles without any."""
    out = np.full(count, -np.inf)
    covered = ids >= 0
    np.maximum.at(out, ids[covered], values[covered])
    return out


def channel_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per pixel the largest channel difference of clamped linear colours, in levels."""
    return (np.abs(np.clip(a, 0.0, 1.0) - np.clip(b, 0.0, 1.0)) * 255.0).max(axis=2)


def rgb_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a.astype(np.int64) - b.astype(np.int64)).max(axis=2)


def neighbour_pairs():
    """(first, second) index tuples of every horizontal and vertical pair of adjacent pixels."""
    yield (slice(None), slice(None, -1)), (slice(None), slice(1, None))
    yield (slice(None, -1), slice(None)), (slice(1, None), slice(None))


@dataclass
class Checked:
    """What one scene showed: bound violations, and auto against Phong per tolerance."""

    label: str
    triangles_checked: int = 0
    violations: list = field(default_factory=list)  # (mode, triangle, bound, measured)
    worst_excess: float = -math.inf
    problems: list = field(default_factory=list)  # anything else that went wrong
    auto: dict = field(default_factory=dict)  # tolerance -> (fraction within, max diff)


def check_scene(label: str, scene: Scene, camera: Camera, size: int = SIZE, **options) -> Checked:
    """Render the scene in Phong (the reference, with linear colour, ids and the
    bounds), flat, Gouraud and auto at each tolerance, and compare."""
    out = Checked(label)
    phong = scene.render(camera, size, size, shading="phong", linear=True, ids=True, error_bounds=True, **options)
    ids, bounds = phong.ids, phong.error_bounds
    count = bounds.shape[0]
    covered = ids >= 0
    has_pixels = np.zeros(count, dtype=bool)
    has_pixels[ids[covered]] = True
    if np.isnan(bounds[has_pixels]).any():
        out.problems.append(f"{int(np.isnan(bounds[has_pixels, 0]).sum())} triangles with pixels have NaN bounds")
    if (bounds[~np.isnan(bounds)] < 0).any():
        out.problems.append("negative bounds")
    for k, mode in enumerate(("flat", "gouraud")):
        frame = scene.render(camera, size, size, shading=mode, linear=True, ids=True, **options)
        if not np.array_equal(frame.ids, ids):
            out.problems.append(f"{mode} covers other pixels than phong")
            continue
        measured = per_triangle_max(ids, channel_error(frame.linear, phong.linear), count)
        excess = measured[has_pixels] - bounds[has_pixels, k]
        tri = np.flatnonzero(has_pixels)
        out.triangles_checked = len(tri)
        if len(tri):
            out.worst_excess = max(out.worst_excess, float(np.nanmax(excess)))
        for i in np.flatnonzero(excess > SLACK):
            out.violations.append((mode, int(tri[i]), float(bounds[tri[i], k]), float(measured[tri[i]])))
    for tol in TOLERANCES:
        auto = scene.render(camera, size, size, shading="auto", tolerance=tol, ids=True, error_bounds=True, **options)
        if not np.array_equal(auto.ids, ids):
            out.problems.append(f"auto (tolerance {tol}) covers other pixels than phong")
            continue
        if not np.array_equal(auto.error_bounds, bounds, equal_nan=True):
            out.problems.append(f"auto's error bounds (tolerance {tol}) differ from phong's")
        d = rgb_diff(auto.rgb, phong.rgb)[covered]
        out.auto[tol] = (float((d <= tol).mean()) if d.size else 1.0, int(d.max()) if d.size else 0)
    return out


def assert_all_good(results: list, check_auto: bool = False) -> None:
    lines = []
    for r in results:
        lines += [f"{r.label}: {p}" for p in r.problems]
        for mode, tri, bound, measured in sorted(r.violations, key=lambda v: v[2] - v[3])[:5]:
            lines.append(f"{r.label}: triangle {tri} {mode} bound {bound:.5f} < measured {measured:.5f} levels")
        if len(r.violations) > 5:
            lines.append(f"{r.label}: ... {len(r.violations)} bound violations in all")
        if check_auto:
            for tol, (within, worst) in r.auto.items():
                if within < 0.999 or worst > 2 * tol:
                    lines.append(f"{r.label}: tolerance {tol}: {100 * within:.3f}% of pixels within it, worst {worst} levels")
    assert not lines, "\n".join(lines)


# ---------------------------------------------------------------- scenes


def framed(mesh: Mesh) -> tuple[np.ndarray, float]:
    centre, radius = mesh.bounding_sphere()
    return np.array(centre), float(radius)


def light_for(kind: str, mesh: Mesh):
    """A light placed relative to the mesh's bounding sphere, so that every mesh
    is lit alike whatever its size: a point light with real attenuation, a
    directional light, a spot whose cone edge crosses the mesh."""
    c, r = framed(mesh)
    if kind == "point":
        return PointLight(tuple(c + r * np.array([2.0, 2.5, 3.0])), diffuse=1.6, specular=1.6, attenuation=(0.5, 0.2 / r, 0.05 / r**2))
    if kind == "directional":
        return DirectionalLight((-0.5, -0.7, -0.6), diffuse=0.9, specular=1.0)
    if kind == "spot":
        position = c + r * np.array([0.5, 3.0, 2.5])
        aim = c + r * np.array([0.4, 0.0, 0.0]) - position
        return SpotLight(tuple(position), tuple(aim), inner=20.0, outer=45.0, falloff=2.0, diffuse=1.3, specular=1.3, attenuation=(1.0, 0.05 / r, 0.0))
    raise AssertionError(kind)


PROCEDURAL: dict[str, Callable[[], Mesh]] = {
    "sphere-16x8": lambda: Mesh.uv_sphere(1.0, 16, 8),
    "sphere-48x24": lambda: Mesh.uv_sphere(1.0, 48, 24),
    "sphere-128x80": lambda: Mesh.uv_sphere(1.0, 128, 80),
    "torus-24x12": lambda: Mesh.torus(1.0, 0.35, 24, 12),
    "torus-96x48": lambda: Mesh.torus(1.0, 0.35, 96, 48),
    "cube": lambda: Mesh.cube(1.5),
}
MODEL_FILES = {"bunny": "stanford-bunny.obj", "suzanne": "suzanne.obj", "spot": "spot/spot_triangulated.obj"}
MESH_NAMES = list(PROCEDURAL) + list(MODEL_FILES)


@functools.lru_cache(maxsize=None)
def load_mesh(name: str, models: Optional[str] = None) -> Mesh:
    if name in PROCEDURAL:
        return PROCEDURAL[name]()
    return Mesh.from_obj(Path(models) / MODEL_FILES[name])


def get_mesh(name: str, request) -> Mesh:
    if name in PROCEDURAL:
        return load_mesh(name)
    models = request.getfixturevalue("models_dir")
    path = models / MODEL_FILES[name]
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    return load_mesh(name, str(models))


def matrix_scenes(name: str, mesh: Mesh):
    """Every light kind, p in {10, 100, 500}, both specular models, local viewer on and off."""
    for kind in ("point", "directional", "spot"):
        for p in (10.0, 100.0, 500.0):
            scene = Scene(lights=[light_for(kind, mesh)], ambient=0.1)
            scene.add(mesh, Material(kd=(0.7, 0.45, 0.3), ks=0.9, shininess=p))
            camera = Camera.fit(scene)
            for specular in ("blinn", "phong"):
                for local in (True, False):
                    label = f"{name}, {kind} light, p={p:g}, {specular}, local viewer {'on' if local else 'off'}"
                    yield label, scene, camera, dict(specular=specular, local_viewer=local)


_matrix_cache: dict = {}


def matrix_results(name: str, request) -> list:
    mesh = get_mesh(name, request)
    if name not in _matrix_cache:
        _matrix_cache[name] = [check_scene(label, s, c, **o) for label, s, c, o in matrix_scenes(name, mesh)]
    return _matrix_cache[name]


RANDOM_SEEDS = range(24)


def random_scene(seed: int):
    """A seeded random scene with highlights: a sphere, torus or tessellated plane,
    one to four lights of random kinds (attenuation, ranges, spot cones and
    falloffs), coloured materials with p up to 500 (and the edge values 0, 1,
    2, 1e4), emission, random viewpoints (some orthographic), both specular
    models, local viewer and two-sided lighting on or off."""
    r = np.random.default_rng(seed)
    kind = r.integers(0, 3)
    if kind == 0:
        mesh = Mesh.uv_sphere(1.0, int(r.integers(6, 160)), int(r.integers(3, 100)))
    elif kind == 1:
        mesh = Mesh.torus(1.0, float(r.uniform(0.1, 0.6)), int(r.integers(6, 160)), int(r.integers(3, 60)))
    else:
        mesh = Mesh.plane(2.0, int(r.integers(1, 30)))
    p = float(np.exp(r.uniform(np.log(0.5), np.log(500.0)))) if r.random() < 0.85 else float(r.choice([0.0, 1.0, 2.0, 1e4]))
    material = Material(
        kd=tuple(r.uniform(0, 1, 3)), ka=tuple(r.uniform(0, 1, 3)), ks=tuple(r.uniform(0, 2, 3)), ke=tuple(r.uniform(0, 0.2, 3)), shininess=p
    )
    lights = []
    for _ in range(int(r.integers(1, 5))):
        t = r.integers(0, 3)
        position = r.normal(size=3) * r.uniform(1.1, 5.0)
        colours = dict(diffuse=tuple(r.uniform(0, 1.5, 3)), specular=tuple(r.uniform(0, 1.5, 3)), ambient=tuple(r.uniform(0, 0.3, 3)))
        attenuation = (float(r.uniform(0, 1)) + 1e-3, float(r.uniform(0, 1)), float(r.uniform(0, 1)))
        reach = float(r.uniform(1, 6)) if r.random() < 0.3 else None
        if t == 0:
            lights.append(DirectionalLight(tuple(r.normal(size=3)), **colours))
        elif t == 1:
            lights.append(PointLight(tuple(position), attenuation=attenuation, range=reach, **colours))
        else:
            inner = float(r.uniform(0, 90))
            outer = float(r.uniform(inner, 120))
            aim = tuple(-position + r.normal(size=3) * 0.5)
            lights.append(SpotLight(tuple(position), aim, inner, outer, float(r.uniform(0, 4)), attenuation=attenuation, range=reach, **colours))
    scene = Scene(lights=lights, ambient=float(r.uniform(0, 0.3)))
    scene.add(mesh, material)
    camera = Camera.fit(scene, direction=tuple(r.normal(size=3)), orthographic=bool(r.random() < 0.2), margin=float(r.uniform(1.0, 1.5)))
    options = dict(specular=["blinn", "phong"][r.integers(0, 2)], local_viewer=bool(r.integers(0, 2)), two_sided=bool(r.integers(0, 2)))
    label = f"random seed {seed} (p={p:.4g}, {len(lights)} lights, {options})"
    return label, scene, camera, options


@functools.lru_cache(maxsize=None)
def random_result(seed: int) -> Checked:
    label, scene, camera, options = random_scene(seed)
    return check_scene(label, scene, camera, size=160, **options)


# ---------------------------------------------------------------- the bounds are upper bounds


@pytest.mark.parametrize("name", MESH_NAMES)
def test_bounds_are_at_least_the_measured_error(name, request):
    """The key test: on every drawn triangle, flat's and Gouraud's measured error
    against Phong is within its bound (+ SLACK of float32 noise)."""
    results = matrix_results(name, request)
    assert sum(r.triangles_checked for r in results) > 0
    assert_all_good(results)


@pytest.mark.parametrize("seed", RANDOM_SEEDS)
def test_bounds_hold_on_random_scenes(seed):
    result = random_result(seed)
    assert_all_good([result])


def test_bounds_are_not_vacuous():
    """On a 20k-triangle sphere with p = 100 the bounds are small where the
    surface is smooth: the median Gouraud bound over drawn front faces is
    below 1 level, and away from the highlight they are far below it."""
    scene = Scene(lights=[PointLight((2.0, 3.0, 4.0))])
    scene.add(Mesh.uv_sphere(1.0, 128, 80), Material(kd=0.7, ks=0.8, shininess=100.0))
    frame = scene.render(Camera.fit(scene), 256, 256, shading="auto", cull_back_faces=True, error_bounds=True)
    front = frame.error_bounds[~np.isnan(frame.error_bounds[:, 0])]
    assert len(front) > 4000
    assert np.all(front >= 0)
    assert np.median(front[:, 1]) < 1.0, np.median(front[:, 1])
    assert np.percentile(front[:, 1], 25) < 0.5
    # Flat is coarser than Gouraud on a curved surface, but not infinitely so.
    assert np.median(front[:, 0]) > np.median(front[:, 1])
    assert np.isfinite(np.median(front[:, 0]))


# ---------------------------------------------------------------- auto against Phong


@pytest.mark.parametrize("name", MESH_NAMES)
def test_auto_is_within_the_tolerance_of_phong(name, request):
    assert_all_good(matrix_results(name, request), check_auto=True)


@pytest.mark.parametrize("seed", RANDOM_SEEDS)
def test_auto_is_within_the_tolerance_of_phong_on_random_scenes(seed):
    assert_all_good([random_result(seed)], check_auto=True)


# ---------------------------------------------------------------- mode counts


def report_of(scene: Scene, camera: Camera, size: int = 1024, **options) -> dict:
    """Auto's per-mode counts of front faces, deciding without drawing. At
    1024x1024 the fine sphere's triangles cover tens of pixels each: auto
    computes bounds only on pieces of adaptive::MIN_PIXELS (16) or more, since
    on smaller ones the bounds cost more than Phong."""
    return scene.render(camera, size, size, shading="auto", cull_back_faces=True, dry_run=True, **options).report[0]


def test_most_front_faces_of_a_fine_sphere_are_cheaper_than_phong():
    mesh = Mesh.uv_sphere(1.0, 128, 80)
    assert mesh.num_triangles == 20224
    scene = Scene(lights=[PointLight((2.0, 3.0, 4.0))])
    scene.add(mesh, Material(kd=0.7, ks=0.8, shininess=100.0))
    r = report_of(scene, Camera.fit(scene), tolerance=1.0)
    drawn = r["flat"] + r["gouraud"] + r["phong"]
    assert drawn > 4000, r  # back faces culled: these are the front faces
    assert (r["flat"] + r["gouraud"]) / drawn > 0.5, r
    assert r["phong"] > 0, r  # the highlight still needs Phong
    # A looser tolerance never needs more Phong.
    loose = report_of(scene, Camera.fit(scene), tolerance=4.0)
    assert loose["phong"] <= r["phong"] and loose["flat"] >= r["flat"]


def test_a_clear_share_of_the_bunny_is_cheaper_than_phong(models_dir):
    path = models_dir / MODEL_FILES["bunny"]
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    mesh = load_mesh("bunny", str(models_dir))
    scene = Scene(lights=[PointLight((2.0, 3.0, 4.0))])
    scene.add(mesh, Material(kd=0.7, ks=0.5, shininess=32.0))
    # At 2048x2048 the bunny's triangles cover tens of pixels each; on pieces
    # under adaptive::MIN_PIXELS (16) auto draws Phong without bounds, which
    # would cost more than they save (at 256x256 the bunny is all such pieces).
    r = report_of(scene, Camera.fit(scene), size=2048)
    drawn = r["flat"] + r["gouraud"] + r["phong"]
    assert drawn > 10000, r
    assert (r["flat"] + r["gouraud"]) / drawn >= 0.10, r


# ---------------------------------------------------------------- seams


def seam_scenes(models: Optional[Path]):
    scene = Scene(lights=[PointLight((2.0, 3.0, 4.0))])
    scene.add(Mesh.uv_sphere(1.0, 128, 80), Material(kd=0.7, ks=0.8, shininess=100.0))
    yield "sphere-128x80 p=100", scene, Camera.fit(scene), {}, True
    torus = Mesh.torus(1.0, 0.4, 256, 128)
    scene = Scene(lights=[light_for("spot", torus), light_for("point", torus)])
    scene.add(torus, Material(kd=(0.3, 0.6, 0.8), ks=1.0, shininess=200.0))
    yield "torus-256x128 spot and point p=200", scene, Camera.fit(scene, direction=(0.2, 1.0, 0.8)), dict(specular="phong"), True
    if models is not None and (models / MODEL_FILES["bunny"]).is_file():
        mesh = load_mesh("bunny", str(models))
        scene = Scene(lights=[light_for("point", mesh)])
        scene.add(mesh, Material(kd=0.7, ks=0.6, shininess=50.0))
        yield "bunny p=50", scene, Camera.fit(scene), {}, False
    for seed in (3, 11):
        label, scene, camera, options = random_scene(seed)
        yield label, scene, camera, options, False


def test_no_seam_above_the_tolerance(request):
    """Where two adjacent pixels belong to triangles drawn in different modes,
    auto's jump between them differs from Phong's by at most the tolerance
    (+1 for 8-bit rounding). Modes come from the bounds by auto's rule, and the
    report's counts must agree with that rule."""
    try:
        models = request.getfixturevalue("models_dir")
    except pytest.skip.Exception:
        models = None
    failures = []
    for label, scene, camera, options, must_mix in seam_scenes(models):
        size = 256  # with error_bounds=True, auto bounds (and chooses for) every piece, however small
        phong = scene.render(camera, size, size, shading="phong", ids=True, **options)
        ids = phong.ids
        for tol in TOLERANCES:
            auto = scene.render(camera, size, size, shading="auto", tolerance=tol, ids=True, error_bounds=True, **options)
            assert np.array_equal(auto.ids, ids), label
            mode = modes_from_bounds(auto.error_bounds, tol)
            report = auto.report[0]
            counts = [int((mode == k).sum()) for k in range(3)]
            assert counts == [report[m] for m in MODES], f"{label}, tolerance {tol}: rule gives {counts}, report {report}"
            a, p = auto.rgb.astype(np.int64), phong.rgb.astype(np.int64)
            pairs = 0
            for first, second in neighbour_pairs():
                i, j = ids[first], ids[second]
                mixed = (i >= 0) & (j >= 0) & (i != j)
                mixed &= mode[np.maximum(i, 0)] != mode[np.maximum(j, 0)]
                jump = np.abs((a[first] - a[second]) - (p[first] - p[second])).max(axis=2)[mixed]
                pairs += int(mixed.sum())
                if jump.size and jump.max() > tol + 1:
                    failures.append(f"{label}, tolerance {tol}: seam of {jump.max()} levels against phong at {int((jump > tol + 1).sum())} pairs")
            if must_mix and tol == 1.0:
                assert pairs > 100, f"{label}: only {pairs} pixel pairs across a change of mode; the scene does not test seams"
    assert not failures, "\n".join(failures)


# ---------------------------------------------------------------- frame outputs: ids, bounds, report, dry run


def two_mesh_scene() -> Scene:
    scene = Scene(lights=[PointLight((2.0, 3.0, 4.0))])
    scene.add(Mesh.uv_sphere(0.8, 32, 16), Material(ks=0.6, shininess=60.0))
    left = Mesh.torus(0.6, 0.2, 32, 16)
    scene.add(Mesh(left.positions + np.float32([1.8, 0.0, 0.0]), left.indices), Material(kd=(0.2, 0.5, 0.9)))
    return scene


def test_ids_bounds_and_report_shapes():
    scene = two_mesh_scene()
    camera = Camera.fit(scene)
    sizes = [m.num_triangles for m, _ in scene.meshes]
    frame = scene.render(camera, 120, 90, shading="auto", ids=True, error_bounds=True)
    assert frame.ids.shape == (90, 120) and frame.ids.dtype == np.int64
    assert frame.error_bounds.shape == (sum(sizes), 2) and frame.error_bounds.dtype == np.float32
    assert frame.ids.min() == -1 and frame.ids.max() < sum(sizes)
    assert (frame.ids >= sizes[0]).any() and ((frame.ids >= 0) & (frame.ids < sizes[0])).any()  # both meshes, numbered in order
    assert len(frame.report) == 2
    for k, r in enumerate(frame.report):
        assert set(r) >= {"triangles", "flat", "gouraud", "phong", "lights_kept", "lights_culled"}
        assert r["triangles"] == sizes[k]
        rows = frame.error_bounds[sum(sizes[:k]) : sum(sizes[: k + 1])]
        assert r["flat"] + r["gouraud"] + r["phong"] == int((~np.isnan(rows[:, 0])).sum())
        assert list(r["lights_kept"]) == [0] and list(r["lights_culled"]) == []
    # Without the options there is nothing.
    plain = scene.render(camera, 120, 90, shading="auto")
    assert plain.ids is None and plain.error_bounds is None
    # Culled back faces are not drawn: NaN bounds, and not counted. Both meshes are
    # closed and seen from outside, so their hidden back faces are culled anyway.
    assert [r["hidden_back_faces_culled"] for r in frame.report] == [True, True]
    culled = scene.render(camera, 120, 90, shading="auto", cull_back_faces=True, error_bounds=True)
    assert np.array_equal(np.isnan(culled.error_bounds[:, 0]), np.isnan(frame.error_bounds[:, 0]))
    # One face fewer opens the sphere: its back faces are then drawn unless culling is asked for.
    sphere = Mesh.uv_sphere(0.8, 32, 16)
    open_scene = Scene(lights=[PointLight((2.0, 3.0, 4.0))])
    open_scene.add(Mesh(sphere.positions, sphere.indices[1:]))
    drawn = open_scene.render(camera, 120, 90, shading="auto", error_bounds=True)
    culled = open_scene.render(camera, 120, 90, shading="auto", cull_back_faces=True, error_bounds=True)
    assert not drawn.report[0]["hidden_back_faces_culled"]
    assert np.isnan(culled.error_bounds[:, 0]).sum() > np.isnan(drawn.error_bounds[:, 0]).sum()


def test_ids_are_the_same_in_every_mode():
    scene = two_mesh_scene()
    camera = Camera.fit(scene)
    ids = [scene.render(camera, 100, 80, shading=m, ids=True).ids for m in (*MODES, "auto")]
    for other in ids[1:]:
        np.testing.assert_array_equal(other, ids[0])


def test_dry_run_decides_without_drawing():
    scene = Scene(lights=[PointLight((2.0, 3.0, 4.0))], background=(0.2, 0.4, 0.6))
    scene.add(Mesh.uv_sphere(1.0, 64, 32), Material(ks=0.8, shininess=100.0))
    camera = Camera.fit(scene)
    real = scene.render(camera, 128, 128, shading="auto", ids=True, error_bounds=True)
    dry = scene.render(camera, 128, 128, shading="auto", ids=True, error_bounds=True, dry_run=True)
    assert dry.report == real.report
    np.testing.assert_array_equal(dry.error_bounds, real.error_bounds)
    background = np.round(np.array([0.2, 0.4, 0.6]) * 255).astype(np.uint8)
    assert np.all(dry.rgb == background)
    assert np.all(dry.ids == -1)
    assert real.report[0]["flat"] + real.report[0]["gouraud"] > 0 and real.report[0]["phong"] > 0


def test_fixed_modes_report_every_triangle_in_that_mode():
    scene = two_mesh_scene()
    camera = Camera.fit(scene)
    auto = scene.render(camera, 100, 80, shading="auto", dry_run=True).report
    for mode in MODES:
        report = scene.render(camera, 100, 80, shading=mode, dry_run=True).report
        for r, a in zip(report, auto):
            assert r[mode] == a["flat"] + a["gouraud"] + a["phong"] and r[mode] > 0
            assert all(r[m] == 0 for m in MODES if m != mode)


@pytest.mark.parametrize("tolerance", [0.0, -1.0, float("nan")])
def test_invalid_tolerance_raises_value_error(tolerance):
    scene = Scene(lights=[PointLight((2.0, 3.0, 4.0))])
    scene.add(Mesh.uv_sphere(1.0, 16, 8))
    camera = Camera.fit(scene)
    with pytest.raises(ValueError, match="tolerance"):
        scene.render(camera, 32, 32, shading="auto", tolerance=tolerance)
    with pytest.raises(ValueError, match="tolerance"):
        scene.explain(camera, 32, 32, shading="auto", tolerance=tolerance)


# ---------------------------------------------------------------- skips: lights culled per mesh


def sphere_scene(*lights, mesh: Optional[Mesh] = None) -> Scene:
    scene = Scene(lights=list(lights), ambient=0.15)
    scene.add(mesh if mesh is not None else Mesh.uv_sphere(1.0, 48, 24), Material(kd=(0.7, 0.5, 0.3), ks=0.7, shininess=60.0))
    return scene


KEY = DirectionalLight((-0.4, -0.6, -1.0), diffuse=0.8, specular=1.0)
AWAY_SPOT = SpotLight((0.0, 3.0, 0.0), (0.0, 1.0, 0.0), inner=20.0, outer=40.0, ambient=0.3)
FAR_POINT = PointLight((10.0, 0.0, 0.0), range=5.0, ambient=0.3)


def with_normals(mesh: Mesh) -> Mesh:
    """The mesh rebuilt from its arrays, with its vertex normals given (so that
    it and `uncullable(mesh)` normalise the very same normals)."""
    return Mesh(mesh.positions, mesh.indices, mesh.vertex_normals)


def uncullable(mesh: Mesh) -> Mesh:
    """`with_normals(mesh)` plus two zero-area triangles (never drawn) 1000 units
    away on either side: its bounding sphere then holds every light of these
    tests, so none is culled, and a light that cannot reach the visible
    surface is evaluated there (adding nothing) instead of skipped."""
    n = mesh.num_vertices
    far = np.float32([[0.0, 0.0, 1000.0]] * 3 + [[0.0, 0.0, -1000.0]] * 3)
    return Mesh(
        np.concatenate([mesh.positions, far]),
        np.concatenate([mesh.indices, [[n, n + 1, n + 2], [n + 3, n + 4, n + 5]]]),
        np.concatenate([mesh.vertex_normals, np.float32([[0.0, 0.0, 1.0]] * 6)]),
    )


def assert_same_images(a: Scene, b: Scene, camera: Camera, size: int = 96, evaluated: bool = False, **options) -> None:
    """Bit-identical in every mode. Against a scene that evaluates the lights
    instead of culling them (`evaluated`), auto is only held within its
    tolerance: a kept light that adds nothing can still widen a triangle's
    bound where its cone edge passes within rounding of the triangle, and so
    change the mode picked (culling lets auto pick cheaper)."""
    for shading in (*MODES, "auto"):
        fa = a.render(camera, size, size, shading=shading, linear=True, **options)
        fb = b.render(camera, size, size, shading=shading, linear=True, **options)
        if shading == "auto" and evaluated:
            assert rgb_diff(fa.rgb, fb.rgb).max() <= 1, options
            continue
        np.testing.assert_array_equal(fa.rgb, fb.rgb, err_msg=shading)
        np.testing.assert_array_equal(fa.linear, fb.linear, err_msg=shading)


def test_spot_pointing_away_is_culled_with_its_reason_and_changes_nothing():
    scene = sphere_scene(KEY, AWAY_SPOT)
    camera = Camera.fit(scene)
    report = scene.render(camera, 64, 64, dry_run=True).report[0]
    assert list(report["lights_kept"]) == [0]
    assert [tuple(c) for c in report["lights_culled"]] == [(1, "the mesh lies outside its cone")]
    text = scene.explain(camera, 64, 64, shading="auto")
    assert "light 0 kept" in text
    assert re.search(r"light 1 culled, [^\n]*outside its cone", text), text
    assert_same_images(scene, sphere_scene(KEY), camera)
    sphere = Mesh.uv_sphere(1.0, 48, 24)
    evaluated = sphere_scene(KEY, AWAY_SPOT, mesh=uncullable(sphere))
    assert evaluated.render(camera, 16, 16, dry_run=True).report[0]["lights_culled"] == []
    assert_same_images(sphere_scene(KEY, AWAY_SPOT, mesh=with_normals(sphere)), evaluated, camera, evaluated=True)


def test_hidden_back_faces_are_culled_and_change_nothing():
    # The sphere alone is closed; with one more triangle behind the camera it is
    # open, and its back faces are drawn and lose the depth test everywhere.
    sphere = with_normals(Mesh.uv_sphere(1.0, 48, 24))
    n = sphere.num_vertices
    behind = np.float32([[0.0, 0.0, 9.0], [1.0, 0.0, 9.0], [0.0, 1.0, 9.0]])
    opened = Mesh(
        np.concatenate([sphere.positions, behind]),
        np.concatenate([sphere.indices, [[n, n + 1, n + 2]]]),
        np.concatenate([sphere.vertex_normals, np.float32([[0.0, 0.0, 1.0]] * 3)]),
    )
    camera = Camera.perspective((0.6, 0.8, 3.5), fov=45.0)
    closed, open_ = sphere_scene(KEY, mesh=sphere), sphere_scene(KEY, mesh=opened)
    assert closed.render(camera, 64, 64, dry_run=True).report[0]["hidden_back_faces_culled"]
    assert not open_.render(camera, 64, 64, dry_run=True).report[0]["hidden_back_faces_culled"]
    assert "back faces culled: the mesh is closed" in closed.explain(camera, 64, 64)
    assert_same_images(closed, open_, camera)
    assert_same_images(closed, open_, camera, two_sided=True)
    # A camera inside the sphere sees its back faces: nothing is culled.
    inside = Camera.perspective((0.0, 0.0, 0.3), target=(0.0, 0.0, -1.0), fov=60.0, near=0.05)
    assert not closed.render(inside, 32, 32, dry_run=True).report[0]["hidden_back_faces_culled"]
    assert (closed.render(inside, 32, 32, depth=True).depth < np.inf).all()


def test_point_light_out_of_range_is_culled_with_its_reason_and_changes_nothing():
    scene = sphere_scene(KEY, FAR_POINT)
    camera = Camera.fit(scene)
    report = scene.render(camera, 64, 64, dry_run=True).report[0]
    assert [tuple(c) for c in report["lights_culled"]] == [(1, "the mesh lies beyond its range")]
    text = scene.explain(camera, 64, 64, shading="auto")
    assert re.search(r"light 1 culled, [^\n]*beyond its range", text), text
    assert_same_images(scene, sphere_scene(KEY), camera)
    assert_same_images(scene, sphere_scene(KEY), camera, specular="phong", two_sided=True)
    sphere = Mesh.uv_sphere(1.0, 48, 24)
    evaluated = sphere_scene(KEY, FAR_POINT, mesh=uncullable(sphere))
    assert evaluated.render(camera, 16, 16, dry_run=True).report[0]["lights_culled"] == []
    assert_same_images(sphere_scene(KEY, FAR_POINT, mesh=with_normals(sphere)), evaluated, camera, evaluated=True)


def test_lights_that_reach_part_of_the_mesh_are_kept():
    # A range that reaches the near side only, and a narrow spot aimed at the sphere's rim.
    near = PointLight((3.0, 0.0, 0.0), range=2.5)
    rim = SpotLight((0.0, 4.0, 0.0), (0.95, -4.0, 0.0), inner=5.0, outer=10.0)
    scene = sphere_scene(KEY, near, rim)
    report = scene.render(Camera.fit(scene), 64, 64, dry_run=True).report[0]
    assert list(report["lights_kept"]) == [0, 1, 2] and list(report["lights_culled"]) == []


def test_lights_are_culled_per_mesh():
    """A spot aimed at one mesh is kept for it and culled for the other, and
    the explanation says so mesh by mesh."""
    scene = Scene(lights=[KEY, SpotLight((3.0, 3.0, 0.0), (0.0, -1.0, 0.0), inner=10.0, outer=20.0, diffuse=2.0)], ambient=0.1)
    scene.add(Mesh.uv_sphere(0.8, 32, 16))
    other = Mesh.uv_sphere(0.8, 32, 16)
    scene.add(Mesh(other.positions + np.float32([3.0, 0.0, 0.0]), other.indices))
    camera = Camera.fit(scene)
    first, second = scene.render(camera, 96, 64, dry_run=True).report
    assert [tuple(c) for c in first["lights_culled"]] == [(1, "the mesh lies outside its cone")] and list(first["lights_kept"]) == [0]
    assert list(second["lights_kept"]) == [0, 1] and list(second["lights_culled"]) == []
    text = scene.explain(camera, 96, 64, shading="auto")
    blocks = text.split("\nmesh ")
    assert len(blocks) == 3, text
    assert "light 1 culled" in blocks[1] and "outside its cone" in blocks[1]
    assert "light 1 kept" in blocks[2] and " culled, " not in blocks[2]


@pytest.mark.parametrize("seed", range(8))
def test_culling_never_changes_a_random_image(seed):
    """Random lights with ranges and spot cones around a random mesh: the image
    with the scene's culling is bit-identical to the scene holding only the
    lights the report kept, and to the same scene with nothing culled (every
    light evaluated at every pixel)."""
    r = np.random.default_rng(1000 + seed)
    mesh = with_normals(Mesh.torus(1.0, 0.4, 48, 24) if seed % 2 else Mesh.uv_sphere(1.0, 48, 24))
    lights = [DirectionalLight(tuple(r.normal(size=3)), diffuse=0.5)]
    for _ in range(6):
        position = r.normal(size=3) * r.uniform(1.5, 6.0)
        if r.random() < 0.5:
            lights.append(PointLight(tuple(position), range=float(r.uniform(0.5, 6.0)), ambient=0.2, attenuation=(1.0, 0.1, 0.0)))
        else:
            outer = float(r.uniform(5, 90))
            aim = tuple(-position + r.normal(size=3) * r.uniform(0, 4))
            lights.append(SpotLight(tuple(position), aim, inner=outer / 2, outer=outer, ambient=0.2))
    full = sphere_scene(*lights, mesh=mesh)
    camera = Camera.fit(full, direction=tuple(r.normal(size=3)))
    report = full.render(camera, 64, 64, dry_run=True).report[0]
    kept = list(report["lights_kept"])
    assert sorted(kept + [c[0] for c in report["lights_culled"]]) == list(range(len(lights)))
    assert report["lights_culled"], "this seed culls nothing: it tests nothing"
    assert_same_images(full, sphere_scene(*[lights[i] for i in kept], mesh=mesh), camera, size=80)
    evaluated = sphere_scene(*lights, mesh=uncullable(mesh))
    assert evaluated.render(camera, 16, 16, dry_run=True).report[0]["lights_culled"] == []
    assert_same_images(full, evaluated, camera, size=80, evaluated=True)


# ---------------------------------------------------------------- skips: ks = 0, attenuation (1, 0, 0)


def close_images(a: Scene, b: Scene, camera: Camera, size: int = 96, **options) -> None:
    for shading in (*MODES, "auto"):
        fa = a.render(camera, size, size, shading=shading, linear=True, **options)
        fb = b.render(camera, size, size, shading=shading, linear=True, **options)
        assert rgb_diff(fa.rgb, fb.rgb).max() <= 1, (shading, options)
        np.testing.assert_allclose(fa.linear, fb.linear, rtol=0, atol=1e-6, err_msg=f"{shading} {options}")


@pytest.mark.parametrize("specular", ["blinn", "phong"])
def test_ks_zero_equals_a_tiny_ks(specular):
    lights = [PointLight((2.0, 3.0, 4.0), ambient=0.1), KEY]
    zero, tiny = Scene(lights=lights), Scene(lights=lights)
    mesh = Mesh.uv_sphere(1.0, 48, 24)
    zero.add(mesh, Material(kd=(0.7, 0.5, 0.3), ks=0.0, shininess=50.0))
    tiny.add(mesh, Material(kd=(0.7, 0.5, 0.3), ks=1e-30, shininess=50.0))
    camera = Camera.fit(zero)
    close_images(zero, tiny, camera, specular=specular)
    close_images(zero, tiny, camera, specular=specular, local_viewer=False, two_sided=True)
    # And the skip does skip something visible: with ks > 0 there is a highlight.
    shiny = Scene(lights=lights)
    shiny.add(mesh, Material(kd=(0.7, 0.5, 0.3), ks=0.8, shininess=50.0))
    assert rgb_diff(shiny.render(camera, 96, 96).rgb, zero.render(camera, 96, 96).rgb).max() > 50


@pytest.mark.parametrize("kind", ["point", "spot"])
def test_attenuation_one_zero_zero_equals_a_tiny_quadratic(kind):
    def light(attenuation, reach=None):
        if kind == "point":
            return PointLight((2.0, 3.0, 4.0), ambient=0.1, attenuation=attenuation, range=reach)
        return SpotLight((2.0, 3.0, 4.0), (-2.0, -3.0, -4.0), inner=20.0, outer=40.0, ambient=0.1, attenuation=attenuation, range=reach)

    mesh = Mesh.uv_sphere(1.0, 48, 24)

    def scene(l):
        s = Scene(lights=[l])
        s.add(mesh, Material(kd=(0.7, 0.5, 0.3), ks=0.6, shininess=40.0))
        return s

    plain = scene(light((1.0, 0.0, 0.0)))
    camera = Camera.fit(plain)
    close_images(plain, scene(light((1.0, 0.0, 1e-30))), camera)
    close_images(plain, scene(light((1.0, 0.0, 1e-30))), camera, specular="phong", local_viewer=False)
    # (1, 0, 0) with a range that reaches everything takes the full arithmetic: the same image.
    close_images(plain, scene(light((1.0, 0.0, 0.0), reach=1000.0)), camera)


# ---------------------------------------------------------------- CLI


def sphere_obj(path: Path) -> Path:
    mesh = Mesh.uv_sphere(1.0, 24, 12)
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in mesh.positions.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.indices.tolist()]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_cli_explain_prints_counts_and_lights_and_writes_the_png(tmp_path, capsys, png):
    model = sphere_obj(tmp_path / "model.obj")
    out = tmp_path / "x.png"
    assert main([str(model), "-o", str(out), "--size", "64x48", "--shading", "auto", "--explain", "--shininess", "80"]) == 0
    text = capsys.readouterr().out
    counts = re.search(r"flat (\d+), gouraud (\d+), phong (\d+)", text)
    assert counts, text
    assert sum(map(int, counts.groups())) > 0
    assert "light 0 kept" in text
    assert "tolerance 1.0" in text
    assert png.size(out) == (64, 48)


@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_cli_bad_tolerance_is_one_line_exit_2(tmp_path, value):
    model = sphere_obj(tmp_path / "model.obj")
    out = tmp_path / "x.png"
    r = subprocess.run(
        [sys.executable, "-m", "raster", str(model), "-o", str(out), "--shading", "auto", f"--tolerance={value}", "--size", "16"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("raster: error:") and "tolerance" in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()
