"""Speed against accuracy: every shading method's cost against its error.

    raster bench -o DIR            # the full study (about 15 minutes on two cores)
    raster bench --quick -o DIR    # a smoke test (seconds)
    python -m raster.bench -o DIR  # the same

For a sphere with a sharp highlight (Blinn/Phong exponent p = 100 and 500),
a sphere with a broad one (p = 10) and a torus (p = 100), under a point light
with the local viewer on, each tessellated at a ladder of levels from about
100 to about 1,000,000 triangles, every method (flat, Gouraud, Phong shading
and raster's adaptive ``auto`` at tolerances of 1 and 4 levels, each with Blinn's and Phong's specular model) is timed (median of warm runs,
with the fastest and slowest) and its unclamped linear colour compared with
the exact surface's (SPEC.md 'Accuracy reference', :mod:`raster.analytic`).
The peers a user would pick instead run in the same study where present:
raster's own NumPy reference (:mod:`raster.reference`, timed once, on the
small meshes) and Mesa's llvmpipe through OpenGL (:mod:`raster.peers`).
Two more studies measure how the cost grows with the number of pixels, and
the Mach bands (jumps in value and in slope across triangle edges). The
refraction study times a glass sphere (SPEC.md 'Refraction') with no
refraction, single-interface and two-interface refraction, and measures each
against the exact two-interface ray trace (``analytic.exact_glass_sphere``),
beside the same mesh drawn opaque (the cost of the passes). The
anti-aliasing study measures the silhouette's edge error (each edge pixel's
coverage against the exact sphere's, ``analytic.sphere_coverage``) and the
cost of ``samples`` = 1, 4 and 16.

DIR receives ``bench.csv`` (every measurement), ``bench.md`` (the tables)
and ``bench.png`` (error against time at 512x512, with the Pareto front, and
the cost growth; ``bench-1920x1080.png`` the same at 1080p; skipped, with a
message, where matplotlib is absent).

All errors are in 8-bit levels: a colour difference times 255. The error
of a pixel is the largest of its three channels' absolute differences.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import gc
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from . import _raster, analytic, reference

Resolution = Tuple[int, int]

# auto@T: raster's adaptive mode (docs/adaptive.md) at a tolerance of T 8-bit levels.
SHADINGS = ("flat", "gouraud", "phong", "auto@1", "auto@4")
PEER_SHADINGS = ("flat", "gouraud", "phong")  # what llvmpipe's shaders and the NumPy reference implement
SPECULARS = ("blinn", "phong")
METHODS = tuple((shading, specular) for shading in SHADINGS for specular in SPECULARS)
RENDERERS = ("raster", "llvmpipe", "reference")
LEVELS = 255.0  # one 8-bit level is 1/255


# ================================================================== scenes


@dataclass(frozen=True)
class Shape:
    """An exact surface and its tessellations: ``sphere`` (unit radius) or
    ``torus`` (``major``, ``minor`` radii around the y axis). A level ``k`` is
    ``uv_sphere(1, 2k, k)`` (``4k(k-1)`` triangles) or ``torus(R, r, 2k, k)``
    (``4k^2`` triangles)."""

    kind: str
    major: float = 1.0
    minor: float = 0.4

    def mesh(self, level: int) -> _raster.Mesh:
        if self.kind == "sphere":
            return _raster.Mesh.uv_sphere(1.0, 2 * level, level)
        return _raster.Mesh.torus(self.major, self.minor, 2 * level, level)

    def triangles(self, level: int) -> int:
        return 4 * level * (level - 1) if self.kind == "sphere" else 4 * level * level

    def label(self, level: int) -> str:
        if self.kind == "sphere":
            return f"uv_sphere(1, {2 * level}, {level})"
        return f"torus({self.major:g}, {self.minor:g}, {2 * level}, {level})"

    def hit(self, origin: np.ndarray, direction: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Exact hit points and unit normals (H, W, 3) of the pixel rays, NaN where they miss."""
        if self.kind == "sphere":
            points = analytic.hit_unit_sphere(origin, direction)
            return points, points
        points = analytic.hit_torus(origin, direction, self.major, self.minor)
        return points, analytic.torus_normal(points, self.major)


SPHERE = Shape("sphere")
TORUS = Shape("torus", 1.0, 0.4)


@dataclass(frozen=True)
class BenchScene:
    """One scene of the study: a shape, a glossiness and a camera, under the common light."""

    key: str
    shape: Shape
    shininess: float
    eye: Tuple[float, float, float]

    @property
    def name(self) -> str:
        return f"{self.shape.kind} p={self.shininess:g}"

    def material(self) -> _raster.Material:
        return _raster.Material(kd=(0.75, 0.45, 0.3), ks=0.6, shininess=self.shininess)

    def lighting(self) -> _raster.Scene:
        """The scene without its mesh: a point light (mild attenuation) and a global ambient of 0.15."""
        light = _raster.PointLight((2.0, 3.0, 4.0), attenuation=(1.0, 0.02, 0.01))
        return _raster.Scene(lights=[light], ambient=0.15, background=0.0)

    def scene(self, mesh: _raster.Mesh) -> _raster.Scene:
        """The mesh, in the material, under the lighting."""
        scene = self.lighting()
        scene.add(mesh, self.material())
        return scene

    def camera(self) -> _raster.Camera:
        """A perspective camera (local viewer on by default), the same for every level and size."""
        return _raster.Camera.perspective(self.eye, (0.0, 0.0, 0.0), fov=40.0, near=0.5, far=20.0)


SCENES: Dict[str, BenchScene] = {
    s.key: s
    for s in (
        BenchScene("sphere-p10", SPHERE, 10.0, (0.5, 0.9, 3.6)),
        BenchScene("sphere-p100", SPHERE, 100.0, (0.5, 0.9, 3.6)),
        BenchScene("sphere-p500", SPHERE, 500.0, (0.5, 0.9, 3.6)),
        BenchScene("torus-p100", TORUS, 100.0, (0.0, 2.3, 4.0)),
    )
}


# ==================================================================== grid


@dataclass
class Grid:
    """What one run measures. ``error_levels`` maps a resolution to the levels
    whose errors are measured there (``None``: all); elsewhere only the time."""

    name: str
    scenes: Tuple[str, ...]
    levels: Dict[str, Tuple[int, ...]]  # per shape kind
    resolutions: Tuple[Resolution, ...]
    runs: int
    error_levels: Dict[Resolution, Optional[Tuple[int, ...]]]
    reference_max_triangles: int
    reference_resolutions: Tuple[Resolution, ...]
    sweep_scene: str
    sweep_level: int
    sweep_resolutions: Tuple[Resolution, ...]
    mach_scene: str
    mach_level: int
    mach_resolution: Resolution
    left_out: Tuple[str, ...] = field(default_factory=tuple)
    refraction_level: int = 25
    refraction_resolution: Resolution = (128, 128)
    aa_level: int = 25
    aa_resolution: Resolution = (128, 128)


FULL = Grid(
    name="full",
    scenes=("sphere-p10", "sphere-p100", "sphere-p500", "torus-p100"),
    levels={"sphere": (6, 12, 25, 50, 112, 250, 500), "torus": (5, 11, 25, 50, 112, 250, 500)},
    resolutions=((512, 512), (1920, 1080)),
    runs=7,
    error_levels={(512, 512): None, (1920, 1080): None},
    reference_max_triangles=20_000,
    reference_resolutions=((512, 512),),
    sweep_scene="sphere-p100",
    sweep_level=50,
    sweep_resolutions=((256, 256), (512, 512), (1024, 1024), (1920, 1080), (2560, 1440), (3840, 2160)),
    mach_scene="sphere-p10",
    mach_level=12,
    mach_resolution=(512, 512),
    left_out=(
        "the NumPy reference above 20,000 triangles and at 1920x1080 (it is timed once per method, where it takes a second or less)",
        "the pixel-count sweep measures time only, on one scene (sphere p=100) at one level (9,800 triangles)",
        "the Mach-band study uses raster only (sphere p=10, 528 triangles, 512x512, Blinn)",
        "auto shading runs in raster only: neither peer has an adaptive mode",
        "the refraction study runs in raster only, on one glass sphere (uv_sphere(1, 224, 112)) at 512x512",
        "the anti-aliasing study runs in raster only, on one sphere (uv_sphere(1, 500, 250)) at 512x512",
    ),
    refraction_level=112,
    refraction_resolution=(512, 512),
    aa_level=250,
    aa_resolution=(512, 512),
)

QUICK = Grid(
    name="quick",
    scenes=("sphere-p100", "torus-p100"),
    levels={"sphere": (6, 25), "torus": (5, 25)},
    resolutions=((128, 128), (192, 108)),
    runs=3,
    error_levels={(128, 128): None, (192, 108): (6, 5)},
    reference_max_triangles=3_000,
    reference_resolutions=((128, 128),),
    sweep_scene="sphere-p100",
    sweep_level=12,
    sweep_resolutions=((64, 64), (128, 128), (256, 256)),
    mach_scene="sphere-p10",
    mach_level=8,
    mach_resolution=(128, 128),
    left_out=(
        "--quick: two scenes, two levels, tiny images and 3 timed runs; a smoke test, not a measurement",
        "errors at 192x108 only on the coarsest level",
        "the NumPy reference above 3,000 triangles and at 192x108",
    ),
)


# ============================================================ measurements


@dataclass
class Timing:
    """Milliseconds per frame over warm runs."""

    median: float
    fastest: float
    slowest: float
    runs: int


def time_frames(render: Callable[[], object], runs: int) -> Tuple[Timing, object]:
    """Time ``runs`` calls of ``render`` (already warmed up), the garbage collector
    off; returns the timing and the last frame."""
    gc.collect()
    enabled = gc.isenabled()
    gc.disable()
    times, frame = [], None
    try:
        for _ in range(runs):
            start = time.perf_counter()
            frame = render()
            times.append((time.perf_counter() - start) * 1e3)
    finally:
        if enabled:
            gc.enable()
    return Timing(statistics.median(times), min(times), max(times), runs), frame


@dataclass
class Errors:
    """A render against the exact surface (see :func:`error_stats`), in 8-bit levels."""

    mean: float
    p99: float
    max: float
    mean8: float
    p99_8: float
    max8: float
    peak_truth: float
    peak_render: float
    peak_deficit: float
    covered_both: int
    render_only: int
    truth_only: int


def pixel_error(render_linear: np.ndarray, truth_linear: np.ndarray) -> np.ndarray:
    """Per pixel, the largest channel's ``|render - truth|``, in levels."""
    return np.abs(render_linear.astype(np.float64) - truth_linear).max(axis=-1) * LEVELS


def error_stats(render_linear: np.ndarray, render_rgb: np.ndarray, render_covered: np.ndarray, truth_linear: np.ndarray) -> Errors:
    """SPEC.md 'Accuracy reference': over the pixels that both the render and the
    exact surface cover (the truth is NaN where its ray misses), the mean, 99th
    percentile and max of :func:`pixel_error` on the unclamped linear colours,
    the same of the 8-bit output against the truth clamped and rounded
    (``reference.quantise``), and the highlight's peak deficit: the truth's
    brightest channel value minus the render's, over those pixels. Coverage
    (silhouette) error apart: pixels the render covers and the truth does not,
    and the other way round."""
    truth_covered = np.isfinite(truth_linear).all(axis=-1)
    both = render_covered & truth_covered
    n = int(both.sum())
    if n == 0:
        nan = float("nan")
        return Errors(nan, nan, nan, nan, nan, nan, nan, nan, nan, 0, int(render_covered.sum()), int(truth_covered.sum()))
    err = pixel_error(render_linear[both], truth_linear[both])
    truth8 = reference.quantise(truth_linear[both]).astype(np.int16)
    err8 = np.abs(render_rgb[both].astype(np.int16) - truth8).max(axis=-1)
    peak_truth = float(truth_linear[both].max()) * LEVELS
    peak_render = float(render_linear[both].max()) * LEVELS
    return Errors(
        mean=float(err.mean()),
        p99=float(np.percentile(err, 99)),
        max=float(err.max()),
        mean8=float(err8.mean()),
        p99_8=float(np.percentile(err8, 99)),
        max8=float(err8.max()),
        peak_truth=peak_truth,
        peak_render=peak_render,
        peak_deficit=peak_truth - peak_render,
        covered_both=n,
        render_only=int((render_covered & ~truth_covered).sum()),
        truth_only=int((truth_covered & ~render_covered).sum()),
    )


@dataclass
class Row:
    """One line of bench.csv: a timed (and possibly error-measured) render, or a Mach-band result."""

    study: str  # ladder | pixels | mach | refraction | antialiasing
    scene: str
    renderer: str
    shading: str
    specular: str
    mesh: str
    triangles: int
    width: int
    height: int
    runs: int = 0
    ms_median: Optional[float] = None
    ms_fastest: Optional[float] = None
    ms_slowest: Optional[float] = None
    err_mean: Optional[float] = None
    err_p99: Optional[float] = None
    err_max: Optional[float] = None
    err8_mean: Optional[float] = None
    err8_p99: Optional[float] = None
    err8_max: Optional[float] = None
    peak_truth: Optional[float] = None
    peak_render: Optional[float] = None
    peak_deficit: Optional[float] = None
    covered_both: Optional[int] = None
    render_only: Optional[int] = None
    truth_only: Optional[int] = None
    crossings: Optional[int] = None
    value_jump_max: Optional[float] = None
    value_jump_median: Optional[float] = None
    slope_jump_max: Optional[float] = None
    slope_jump_median: Optional[float] = None
    edge_pixels: Optional[int] = None  # antialiasing: the silhouette pixels its edge error is over

    @property
    def method(self) -> str:
        return f"{self.shading}/{self.specular}"

    @property
    def pixels(self) -> int:
        return self.width * self.height

    def set_timing(self, t: Timing) -> "Row":
        self.runs, self.ms_median, self.ms_fastest, self.ms_slowest = t.runs, t.median, t.fastest, t.slowest
        return self

    def set_errors(self, e: Optional[Errors]) -> "Row":
        if e is not None:
            self.err_mean, self.err_p99, self.err_max = e.mean, e.p99, e.max
            self.err8_mean, self.err8_p99, self.err8_max = e.mean8, e.p99_8, e.max8
            self.peak_truth, self.peak_render, self.peak_deficit = e.peak_truth, e.peak_render, e.peak_deficit
            self.covered_both, self.render_only, self.truth_only = e.covered_both, e.render_only, e.truth_only
        return self


# ============================================================ the renderers


def shading_options(shading: str) -> Dict[str, object]:
    """`render` keywords for a method's shading name: 'auto@T' is auto at tolerance T."""
    mode, _, tolerance = shading.partition("@")
    return {"shading": mode, "tolerance": float(tolerance)} if tolerance else {"shading": mode}


def measure_raster(scene, camera, size: Resolution, shading: str, specular: str, runs: int, threads: int, truth: Optional[np.ndarray]) -> Tuple[Timing, Optional[Errors]]:
    """raster's time per 8-bit frame and, given the truth, its errors. The first
    render (``linear`` and ``depth``, for the errors) is also the warm-up."""
    w, h = size
    kw = dict(shading_options(shading), specular=specular, threads=threads)
    first = scene.render(camera, w, h, linear=truth is not None, depth=truth is not None, **kw)
    timing, _ = time_frames(lambda: scene.render(camera, w, h, **kw), runs)
    errors = None if truth is None else error_stats(first.linear, first.rgb, np.isfinite(first.depth), truth)
    return timing, errors


def measure_gl(gl_scene, camera, size: Resolution, shading: str, specular: str, runs: int, truth: Optional[np.ndarray]) -> Tuple[Timing, Optional[Errors]]:
    """llvmpipe's time per 8-bit frame read back into NumPy and, given the truth,
    its errors (a float render for the linear colours, warming up too)."""
    from .peers import hidden_back_faces_culled

    w, h = size
    # Where raster culls the back faces no one can see, llvmpipe culls them too.
    cull = hidden_back_faces_culled(gl_scene.scene, camera, w, h)
    if truth is not None:
        linear = gl_scene.render(camera, w, h, shading, specular, linear=True, cull_back_faces=cull)
    gl_scene.render(camera, w, h, shading, specular, cull_back_faces=cull)
    timing, last = time_frames(lambda: gl_scene.render(camera, w, h, shading, specular, cull_back_faces=cull), runs)
    errors = None if truth is None else error_stats(linear.linear, last.rgb, linear.covered, truth)
    return timing, errors


def measure_reference(scene, camera, size: Resolution, shading: str, specular: str, truth: Optional[np.ndarray]) -> Tuple[Timing, Optional[Errors]]:
    """The NumPy reference, timed once (it takes a good part of a second)."""
    w, h = size
    start = time.perf_counter()
    frame = reference.render(scene, camera, w, h, shading=shading, specular=specular, linear=True, depth=True)
    ms = (time.perf_counter() - start) * 1e3
    errors = None if truth is None else error_stats(frame.linear, frame.rgb, np.isfinite(frame.depth), truth)
    return Timing(ms, ms, ms, 1), errors


# ================================================================ the truth


class Truths:
    """The exact images of a scene, per (scene, size, specular model), computed once."""

    def __init__(self) -> None:
        self._hits: Dict[Tuple[Shape, Tuple[float, ...], Resolution], Tuple[np.ndarray, np.ndarray]] = {}
        self._images: Dict[Tuple[str, Resolution, str], np.ndarray] = {}

    def image(self, bench_scene: BenchScene, size: Resolution, specular: str) -> np.ndarray:
        """The exact unclamped colour (H, W, 3), NaN where the pixel's ray misses."""
        key = (bench_scene.key, size, specular)
        if key not in self._images:
            camera = bench_scene.camera()
            points, normals = self.hits(bench_scene, size)
            self._images[key] = analytic.exact_image(
                bench_scene.lighting(), camera, size[0], size[1], points, normals, specular, material=bench_scene.material()
            )
        return self._images[key]

    def hits(self, bench_scene: BenchScene, size: Resolution) -> Tuple[np.ndarray, np.ndarray]:
        """The exact points and unit normals (H, W, 3) the pixel rays meet, NaN where they miss."""
        camera = bench_scene.camera()
        key = (bench_scene.shape, tuple(camera.eye), size)
        if key not in self._hits:
            origin, direction = analytic.rays(camera, *size)
            self._hits[key] = bench_scene.shape.hit(origin, direction)
        return self._hits[key]

    def forget(self, shape: Shape) -> None:
        """Drop a shape's images once its ladder is done (1080p truths are large)."""
        keys = [k for k in self._images if SCENES[k[0]].shape == shape]
        for k in keys:
            del self._images[k]
        for k in [k for k in self._hits if k[0] == shape]:
            del self._hits[k]


# ============================================================== Mach bands


def triangle_ids(scene: _raster.Scene, camera: _raster.Camera, width: int, height: int) -> np.ndarray:
    """Which triangle each pixel shows (H, W), -1 where none: the NumPy
    reference's exact coverage and depth test (the core's, pixel for pixel)."""
    view, proj = camera.view_matrix(), camera.projection_matrix(width / height)
    tris, _ = reference.gather_triangles(scene, view, proj)
    pieces = reference.assemble(tris, width, height, cull_back_faces=False)
    piece, _ = reference.rasterise(pieces, width, height)
    return np.where(piece >= 0, pieces.tri[np.maximum(piece, 0)], -1).reshape(height, width)


def edge_crossings(ids: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Where an image row crosses a triangle edge with two pixels of one
    triangle on each side: (row, x) with ``ids[x-1] == ids[x] != ids[x+1] == ids[x+2]``."""
    a, b, c, d = ids[:, :-3], ids[:, 1:-2], ids[:, 2:-1], ids[:, 3:]
    hit = (a >= 0) & (a == b) & (b != c) & (c == d) & (c >= 0)
    rows, cols = np.nonzero(hit)
    return rows, cols + 1


def edge_jumps(values: np.ndarray, rows: np.ndarray, xs: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """At each crossing between pixels x and x+1 of a row: the value jump
    ``(v[x+1] - v[x]) - (s_left + s_right) / 2`` (the step beyond what the
    slopes on either side account for) and the slope jump ``s_right - s_left``,
    with the one-sided finite differences ``s_left = v[x] - v[x-1]`` and
    ``s_right = v[x+2] - v[x+1]`` (per pixel). A smooth image gives small values
    of both; flat shading jumps in value, Gouraud in slope."""
    v = lambda k: values[rows, xs + k]
    left, right = v(0) - v(-1), v(2) - v(1)
    return (v(1) - v(0)) - (left + right) / 2, right - left


REFRACTIONS = ("none", "single", "double")


def refraction_study(level: int, size: Resolution, runs: int, threads: int, log: "Progress") -> List[Row]:
    """A crown-glass sphere (n = 1.52, beta = 0.2) in the procedural sky, rendered
    with each of ``REFRACTIONS`` (time, and error against the exact two-interface
    ray trace over the pixels both cover), and the same mesh opaque (time only:
    the opaque path, which runs no transparent pass)."""
    mesh = SPHERE.mesh(level)
    glass = _raster.Material.glass(1.52, absorption=0.2)
    scene = _raster.Scene(environment="sky", background=0.3)
    scene.add(mesh, glass)
    opaque = _raster.Scene(environment="sky", background=0.3)
    opaque.add(mesh, _raster.Material())
    camera = _raster.Camera.perspective((0.0, 0.3, 4.0), (0.0, 0.0, 0.0), fov=35.0, near=0.5, far=20.0)
    w, h = size
    truth = analytic.exact_glass_sphere(scene, camera, w, h, glass)
    base = ("glass sphere", SPHERE.label(level), mesh.num_triangles, w, h)
    first = opaque.render(camera, w, h, depth=True, threads=threads)
    covered = np.isfinite(first.depth)
    timing, _ = time_frames(lambda: opaque.render(camera, w, h, threads=threads), runs)
    rows = [Row("refraction", base[0], "raster", "opaque", "-", *base[1:]).set_timing(timing)]
    log(f"refraction | {mesh.num_triangles:>9,} tris | {w}x{h} | opaque: {timing.median:8.1f} ms")
    for mode in REFRACTIONS:
        first = scene.render(camera, w, h, linear=True, refraction=mode, threads=threads)
        timing, _ = time_frames(lambda: scene.render(camera, w, h, refraction=mode, threads=threads), runs)
        errors = error_stats(first.linear, first.rgb, covered, truth)
        rows.append(Row("refraction", base[0], "raster", f"refraction={mode}", "-", *base[1:]).set_timing(timing).set_errors(errors))
        log(f"refraction | {mesh.num_triangles:>9,} tris | {w}x{h} | {mode}: {timing.median:8.1f} ms{describe_errors(errors)}")
    return rows


# Anti-aliasing's sub-samples a pixel, as the study measures them.
AA_SAMPLES = (1, 4, 16)


def antialiasing_study(level: int, size: Resolution, runs: int, threads: int, log: "Progress") -> List[Row]:
    """The edge error and cost of each of ``AA_SAMPLES``: a white sphere
    (ambient only, so that a pixel's linear colour is its coverage) on black;
    the error of a silhouette pixel (exact coverage strictly between 0 and 1,
    or the render's) is its coverage minus the exact sphere's
    (``analytic.sphere_coverage``), in levels."""
    mesh = SPHERE.mesh(level)
    scene = _raster.Scene(lights=[], ambient=1.0)
    scene.add(mesh, _raster.Material(ka=1.0, kd=0.0, ks=0.0))
    camera = _raster.Camera.perspective((0.0, 0.3, 4.0), (0.0, 0.0, 0.0), fov=35.0, near=0.5, far=20.0)
    w, h = size
    exact = analytic.sphere_coverage(camera, w, h)
    rows = []
    for samples in AA_SAMPLES:
        coverage = scene.render(camera, w, h, linear=True, samples=samples, threads=threads).linear[..., 0].astype(np.float64)
        timing, _ = time_frames(lambda: scene.render(camera, w, h, samples=samples, threads=threads), runs)
        edge = ((exact > 0) & (exact < 1)) | ((coverage > 0) & (coverage < 1))
        err = 255.0 * np.abs(coverage - exact)[edge]
        row = Row("antialiasing", "white sphere", "raster", f"samples={samples}", "-", SPHERE.label(level), mesh.num_triangles, w, h).set_timing(timing)
        row.err_mean, row.err_p99, row.err_max, row.edge_pixels = float(err.mean()), float(np.percentile(err, 99)), float(err.max()), int(edge.sum())
        rows.append(row)
        log(f"anti-aliasing | {mesh.num_triangles:>9,} tris | {w}x{h} | samples={samples}: {timing.median:8.1f} ms | edge error mean {row.err_mean:.1f}, max {row.err_max:.1f} levels")
    return rows


def antialiasing_table(rows: Sequence[Row]) -> str:
    """The anti-aliasing study: cost and silhouette edge error per sample count."""
    body = [[r.shading, fmt_ms(r), str(r.edge_pixels), fmt(r.err_mean), fmt(r.err_p99), fmt(r.err_max)] for r in rows if r.study == "antialiasing"]
    return markdown_table(["method", "ms per frame", "edge pixels", "mean edge error", "p99", "max"], body)


def refraction_table(rows: Sequence[Row]) -> str:
    """The refraction study: cost and error against the exact glass sphere per method."""
    body = [
        [r.shading, fmt_ms(r), fmt(r.err_mean), fmt(r.err_p99), fmt(r.err_max), fmt(r.err8_mean)]
        for r in rows
        if r.study == "refraction"
    ]
    return markdown_table(["method", "ms per frame", "mean error", "p99", "max", "8-bit mean"], body)


def mach_bands(bench_scene: BenchScene, level: int, size: Resolution, threads: int, truths: Truths) -> List[Row]:
    """The largest and the median jumps across triangle edges along every image
    row, in levels (value) and levels per pixel (slope), of the mean of the three
    linear channels, for flat, Gouraud and Phong shading (Blinn) and for the truth
    at the same places (its curvature alone). Crossings are counted only where
    the exact surface faces the camera at all four pixels (``N.V > 0.3``, away
    from the silhouette, where back faces show through)."""
    mesh = bench_scene.shape.mesh(level)
    scene, camera = bench_scene.scene(mesh), bench_scene.camera()
    w, h = size
    truth = truths.image(bench_scene, size, "blinn")
    rows, xs = edge_crossings(triangle_ids(scene, camera, w, h))
    points, normals = truths.hits(bench_scene, size)
    with np.errstate(invalid="ignore"):
        facing = (normals * analytic.unit(np.array(camera.eye) - points)).sum(-1) > 0.3  # False where NaN
    keep = facing[rows, xs - 1] & facing[rows, xs] & facing[rows, xs + 1] & facing[rows, xs + 2]
    rows, xs = rows[keep], xs[keep]
    images = {"truth": truth}
    for shading in SHADINGS:
        images[shading] = scene.render(camera, w, h, **shading_options(shading), specular="blinn", linear=True, threads=threads).linear
    out = []
    for name, image in images.items():
        value, slope = edge_jumps(image.astype(np.float64).mean(-1) * LEVELS, rows, xs)
        row = Row("mach", bench_scene.name, "exact" if name == "truth" else "raster", name, "blinn", bench_scene.shape.label(level), mesh.num_triangles, w, h)
        row.crossings = len(rows)
        if len(rows):
            row.value_jump_max, row.value_jump_median = float(np.abs(value).max()), float(np.median(np.abs(value)))
            row.slope_jump_max, row.slope_jump_median = float(np.abs(slope).max()), float(np.median(np.abs(slope)))
        out.append(row)
    return out


# =============================================================== analysis


def pareto_front(x: Sequence[float], y: Sequence[float]) -> List[int]:
    """Indices of the points that no other point beats in both ``x`` and ``y``
    (smaller is better; a point equal in one and better in the other beats it),
    in increasing ``x``. NaNs are never on the front."""
    xs, ys = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.nonzero(np.isfinite(xs) & np.isfinite(ys))[0]
    order = ok[np.lexsort((ys[ok], xs[ok]))]
    front, best = [], math.inf
    for i in order:
        if ys[i] < best:
            front.append(int(i))
            best = ys[i]
    return front


def loglog_slope(x: Sequence[float], y: Sequence[float]) -> float:
    """The least-squares slope of ``log y`` against ``log x`` (NaN for fewer than two points)."""
    xs, ys = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(xs) & np.isfinite(ys) & (xs > 0) & (ys > 0)
    if ok.sum() < 2 or np.ptp(np.log(xs[ok])) == 0:
        return float("nan")
    return float(np.polyfit(np.log(xs[ok]), np.log(ys[ok]), 1)[0])


@dataclass
class Duel:
    """Phong shading at one level against the most accurate Gouraud level that takes
    no longer per frame (raster, one scene, size and specular model)."""

    phong_triangles: int
    phong_ms: float
    phong_error: float
    gouraud_triangles: Optional[int]  # None: no Gouraud level is that fast
    gouraud_ms: Optional[float]
    gouraud_error: float  # inf where none

    @property
    def gouraud_wins(self) -> bool:
        return self.gouraud_error < self.phong_error

    @property
    def ratio(self) -> float:
        """Gouraud's error over Phong's at equal time (below 1: Gouraud wins)."""
        return self.gouraud_error / self.phong_error if self.phong_error > 0 else math.inf


def duels(rows: Sequence[Row], specular: str, metric: str) -> List[Duel]:
    """For every Phong level in ``rows`` (coarsest first), the best Gouraud level
    within its time: 'at equal time' means within the time Phong takes."""
    measured = lambda shading: [r for r in rows if r.shading == shading and r.specular == specular and r.ms_median is not None and getattr(r, metric) is not None]
    gouraud = measured("gouraud")
    out = []
    for p in sorted(measured("phong"), key=lambda r: r.triangles):
        fast = [g for g in gouraud if g.ms_median <= p.ms_median]
        best = min(fast, key=lambda g: getattr(g, metric), default=None)
        out.append(
            Duel(
                p.triangles,
                p.ms_median,
                getattr(p, metric),
                best.triangles if best else None,
                best.ms_median if best else None,
                getattr(best, metric) if best else math.inf,
            )
        )
    return out


def _ladder(rows: Sequence[Row], scene: str, size: Resolution) -> List[Row]:
    return [r for r in rows if r.study == "ladder" and r.renderer == "raster" and r.scene == scene and (r.width, r.height) == size]


def _counts(triangles: Iterable[int]) -> str:
    return ", ".join(f"{t:,}" for t in triangles)


def crossover_sentence(rows: Sequence[Row], scene: str, size: Resolution, specular: str, metric: str) -> str:
    """One sentence: at the time Phong takes at each level, is the best Gouraud
    level more accurate, and from which Gouraud triangle count on?"""
    head = f"{size[0]}x{size[1]}, {scene}, {specular} specular:"
    table = duels(_ladder(rows, scene, size), specular, metric)
    if not table:
        return f"{head} no errors measured."
    wins = [d for d in table if d.gouraud_wins]
    if not wins:
        return f"{head} Gouraud never beats Phong at equal time (Phong levels up to {table[-1].phong_triangles:,} triangles)."
    losses = [d.phong_triangles for d in table if not d.gouraud_wins]
    first = min(d.gouraud_triangles for d in wins)
    text = (
        f"{head} Gouraud is more accurate than Phong at equal time from {first:,} Gouraud triangles on "
        f"(in the time of Phong's {_counts(d.phong_triangles for d in wins)}-triangle levels)"
    )
    return text + (f"; Phong is more accurate at its {_counts(losses)}-triangle levels." if losses else ".")


def crossover_table(rows: Sequence[Row], grid: Grid, metric: str) -> str:
    """Per size, scene and specular model, Phong level by level (coarsest first):
    the best Gouraud error in no more time over Phong's, and the two triangle counts."""
    body, width = [], 0
    for size in grid.resolutions:
        for key in grid.scenes:
            scene = SCENES[key].name
            for specular in SPECULARS:
                table = duels(_ladder(rows, scene, size), specular, metric)
                if table:
                    cells = [
                        f"{fmt(d.ratio)} ({_short(d.gouraud_triangles)} vs {_short(d.phong_triangles)})" if d.gouraud_triangles else f"- ({_short(d.phong_triangles)})"
                        for d in table
                    ]
                    body.append([f"{size[0]}x{size[1]}", scene, specular] + cells)
                    width = max(width, len(cells))
    body = [r + [""] * (3 + width - len(r)) for r in body]
    return markdown_table(["size", "scene", "specular"] + [f"Phong level {i + 1}" for i in range(width)], body)


# ================================================================== writers


def write_csv(rows: Sequence[Row], path: Path) -> None:
    """Every row, one column per :class:`Row` field (and ``method``, ``pixels``); missing values empty."""
    names = [f.name for f in fields(Row)]
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(names[:5] + ["method"] + names[5:9] + ["pixels"] + names[9:])
        for row in rows:
            values = ["" if v is None else (f"{v:.6g}" if isinstance(v, float) else v) for v in (getattr(row, n) for n in names)]
            writer.writerow(values[:5] + [row.method] + values[5:9] + [row.pixels] + values[9:])


def read_csv(path: Path) -> List[Row]:
    """Rows back from :func:`write_csv` (for re-plotting a finished run)."""
    types = {f.name: f.type for f in fields(Row)}
    out = []
    with open(path, newline="") as f:
        for record in csv.DictReader(f):
            kw = {}
            for name, kind in types.items():
                text = record[name]
                if "int" in str(kind):
                    kw[name] = int(text) if text != "" else None
                elif "float" in str(kind):
                    kw[name] = float(text) if text != "" else None
                else:
                    kw[name] = text
            out.append(Row(**kw))
    return out


def markdown_table(headers: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """A GitHub Markdown table; numbers right-aligned."""
    rows = [["" if c is None else str(c) for c in r] for r in rows]
    align = ["---:" if rows and all(_numeric(r[i]) for r in rows if r[i]) else "---" for i in range(len(headers))]
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join(align) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _numeric(text: str) -> bool:
    head = text.split(" ")[0].replace(",", "")
    try:
        float(head)
        return True
    except ValueError:
        return False


def fmt(v: Optional[float], digits: int = 2) -> str:
    """A number for the tables, '' where missing."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return f"{v:.{digits}f}"


def fmt_ms(r: Row) -> str:
    if r.ms_median is None:
        return ""
    if r.runs <= 1:
        return f"{r.ms_median:.1f} (once)"
    return f"{r.ms_median:.1f} ({r.ms_fastest:.1f}-{r.ms_slowest:.1f})"


def ladder_table(rows: Sequence[Row]) -> str:
    """One scene at one size: every renderer, method and level."""
    order = {name: i for i, name in enumerate(RENDERERS)}
    rows = sorted(rows, key=lambda r: (order.get(r.renderer, 9), SHADINGS.index(r.shading), SPECULARS.index(r.specular), r.triangles))
    headers = ["renderer", "method", "triangles", "ms (fastest-slowest)", "mean", "p99", "max", "8-bit mean", "8-bit p99", "8-bit max", "peak deficit", "silhouette px"]
    body = [
        [
            r.renderer,
            r.method,
            f"{r.triangles:,}",
            fmt_ms(r),
            fmt(r.err_mean, 3),
            fmt(r.err_p99),
            fmt(r.err_max),
            fmt(r.err8_mean, 3),
            fmt(r.err8_p99, 0),
            fmt(r.err8_max, 0),
            fmt(r.peak_deficit),
            "" if r.render_only is None else f"{r.render_only + r.truth_only:,}",
        ]
        for r in rows
    ]
    return markdown_table(headers, body)


def summary_table(rows: Sequence[Row], scene: str, size: Resolution, specular: str) -> str:
    """One scene and size, one specular model: for each renderer and shading mode,
    level by level, 'ms per frame / mean error' (the headline of bench.md)."""
    sel = [r for r in rows if r.study == "ladder" and r.scene == scene and (r.width, r.height) == size and r.specular == specular]
    levels = sorted({r.triangles for r in sel})
    body = []
    for renderer in RENDERERS:
        for shading in SHADINGS:
            cells = {r.triangles: f"{r.ms_median:.1f} / {fmt(r.err_mean, 3)}" for r in sel if r.renderer == renderer and r.shading == shading}
            if cells:
                body.append([renderer, shading] + [cells.get(t, "") for t in levels])
    return markdown_table(["renderer", "shading"] + [f"{t:,} tris" for t in levels], body)


def slope_rows(rows: Sequence[Row], grid: Grid) -> List[List[str]]:
    """Fitted log-log slopes of ms per frame: against triangles (the sweep scene's
    ladder at each size, all levels and the top three) and against pixels."""
    out = []
    scene = SCENES[grid.sweep_scene].name
    for renderer in ("raster", "llvmpipe"):
        for shading, specular in METHODS:
            pick = lambda r: r.renderer == renderer and r.shading == shading and r.specular == specular and r.ms_median is not None
            cells = [renderer, f"{shading}/{specular}"]
            found = False
            for size in grid.resolutions:
                ladder = sorted((r for r in rows if pick(r) and r.study == "ladder" and r.scene == scene and (r.width, r.height) == size), key=lambda r: r.triangles)
                found |= bool(ladder)
                cells.append(fmt(loglog_slope([r.triangles for r in ladder], [r.ms_median for r in ladder])))
                top = ladder[-3:]
                cells.append(fmt(loglog_slope([r.triangles for r in top], [r.ms_median for r in top])))
            sweep = [r for r in rows if pick(r) and r.study == "pixels"]
            cells.append(fmt(loglog_slope([r.pixels for r in sweep], [r.ms_median for r in sweep])))
            if found:
                out.append(cells)
    return out


def write_markdown(rows: Sequence[Row], grid: Grid, info: Dict[str, str], notes: Sequence[str], path: Path, charts: Sequence[str] = ()) -> None:
    """bench.md: the setup, the headline sentences, the cost growth, the Mach bands, every measurement."""
    lines = [f"# raster bench: speed against accuracy ({grid.name} run)", ""]
    lines += [f"- {k}: {v}" for k, v in info.items()]
    lines += [
        "",
        "Errors are in 8-bit levels (a colour difference times 255), per pixel the largest of the three "
        "channels, over the pixels that both the render and the exact surface cover: the unclamped linear "
        "colour (`linear=True`) against the exact sphere or torus lit by SPEC.md's equations (mean, 99th "
        "percentile, max), then the 8-bit output against the exact colour clamped and rounded. Peak deficit: "
        "the exact image's brightest channel value minus the render's (positive: the highlight is too dim). "
        "Silhouette px: pixels covered by the render or the exact surface but not both. Times: ms per 8-bit "
        f"frame, the median of {grid.runs} warm runs (fastest-slowest); the reference is timed once; llvmpipe's "
        "include reading the image back into NumPy. `auto@T` is raster's adaptive mode at tolerance T (each triangle "
        "in the cheapest of the three modes whose error bound against Phong is within T/2 levels, docs/adaptive.md); "
        "the peers have no such mode.",
        "",
    ]
    for chart in charts:
        lines += [f"![error against time: {chart}]({chart})", ""]
    headline = SCENES[grid.sweep_scene].name
    lines += [
        f"## Summary: {headline}, {grid.resolutions[0][0]}x{grid.resolutions[0][1]}, Blinn specular",
        "",
        "Each cell: ms per frame / mean error (levels). Every scene, size and model: 'Every measurement' below.",
        "",
        summary_table(rows, headline, grid.resolutions[0], "blinn"),
        "",
    ]
    lines += ["## Left out, and why", ""] + [f"- {n}" for n in list(grid.left_out) + list(notes)] + [""]
    lines += [
        "## Gouraud against Phong at equal time",
        "",
        "Each Phong-shaded level of raster's ladder against the most accurate Gouraud-shaded level that takes no "
        "longer per frame (mean error). Each cell: that Gouraud error over Phong's (below 1: Gouraud wins at equal "
        "time; '-': no Gouraud level is as fast), with the Gouraud and the Phong triangle counts.",
        "",
        crossover_table(rows, grid, "err_mean"),
        "",
    ]
    for size in grid.resolutions:
        for key in grid.scenes:
            for specular in SPECULARS:
                lines.append("- " + crossover_sentence(rows, SCENES[key].name, size, specular, "err_mean"))
    lines.append("")
    lines += ["## How cost grows", ""]
    headers = ["renderer", "method"]
    for w, h in grid.resolutions:
        headers += [f"vs triangles at {w}x{h}", "(top 3 levels)"]
    headers.append("vs pixels")
    lines += [
        f"Fitted log-log slopes of ms per frame: against the triangle count on {SCENES[grid.sweep_scene].name}'s ladder "
        f"(all levels, and the three finest only), and against the pixel count at {SPHERE.triangles(grid.sweep_level):,} "
        f"triangles over {', '.join(f'{w}x{h}' for w, h in grid.sweep_resolutions)}. 1 is linear; a fixed cost flattens the slope.",
        "",
        markdown_table(headers, slope_rows(rows, grid)),
        "",
    ]
    mach = [r for r in rows if r.study == "mach"]
    if mach:
        r0 = mach[0]
        lines += [
            "## Mach bands",
            "",
            f"{r0.scene}, {r0.mesh} ({r0.triangles:,} triangles), {r0.width}x{r0.height}, Blinn: along every image row, "
            f"at the {r0.crossings:,} crossings of a triangle edge with two pixels of one triangle on each side (where the "
            "exact surface faces the camera, N.V > 0.3, away from the silhouette), the jump "
            "in value beyond what the one-sided slopes explain (levels) and the jump in slope (levels per pixel), of the "
            "mean of the three linear channels. 'exact' is the exact surface at the same places: its curvature alone.",
            "",
            markdown_table(
                ["shading", "value jump max", "value jump median", "slope jump max", "slope jump median"],
                [[r.shading if r.renderer != "exact" else "exact", fmt(r.value_jump_max), fmt(r.value_jump_median, 3), fmt(r.slope_jump_max, 3), fmt(r.slope_jump_median, 3)] for r in mach],
            ),
            "",
        ]
    glass = [r for r in rows if r.study == "refraction"]
    if glass:
        r0 = glass[0]
        lines += [
            "## Refraction",
            "",
            f"A crown-glass sphere (n = 1.52, absorption 0.2 per unit) in the procedural sky, {r0.mesh} ({r0.triangles:,} "
            f"triangles), {r0.width}x{r0.height}: each refraction method against the exact two-interface ray trace "
            "(analytic.exact_glass_sphere; errors over the pixels both cover), and the same mesh opaque, which runs "
            "no transparent pass. none: the background straight behind; single: refracted at the entry only; double: "
            "at entry and exit, the exit found in screen space (docs/refraction.md).",
            "",
            refraction_table(glass),
            "",
        ]
    aa = [r for r in rows if r.study == "antialiasing"]
    if aa:
        r0 = aa[0]
        lines += [
            "## Anti-aliasing",
            "",
            f"A white sphere, {r0.mesh} ({r0.triangles:,} triangles), {r0.width}x{r0.height}, ambient light only, on black: "
            "a pixel's linear colour is its coverage. Edge error: over the silhouette pixels (exact coverage, or the "
            "render's, strictly between 0 and 1), the render's coverage against the exact sphere's (analytic.sphere_coverage), "
            "in levels. samples=N: an even sqrt(N) x sqrt(N) grid of sub-samples a pixel, box-filtered.",
            "",
            antialiasing_table(aa),
            "",
        ]
    sweep = [r for r in rows if r.study == "pixels"]
    if sweep:
        lines += ["## Time against pixel count", ""]
        sizes = sorted({(r.width, r.height) for r in sweep}, key=lambda s: s[0] * s[1])
        body = []
        for renderer in ("raster", "llvmpipe"):
            for shading, specular in METHODS:
                cells = {(r.width, r.height): fmt_ms(r) for r in sweep if r.renderer == renderer and r.shading == shading and r.specular == specular}
                if cells:
                    body.append([renderer, f"{shading}/{specular}"] + [cells.get(s, "") for s in sizes])
        lines += [markdown_table(["renderer", "method"] + [f"{w}x{h}" for w, h in sizes], body), ""]
    lines += ["## Every measurement", ""]
    for size in grid.resolutions:
        for key in grid.scenes:
            sel = [r for r in rows if r.study == "ladder" and r.scene == SCENES[key].name and (r.width, r.height) == size]
            if sel:
                lines += [f"### {SCENES[key].name}, {size[0]}x{size[1]}", "", ladder_table(sel), ""]
    path.write_text("\n".join(lines))


# =================================================================== chart

def method_label(shading: str) -> str:
    """'gouraud shading', or 'auto shading (tolerance 4 levels)'."""
    mode, _, tolerance = shading.partition("@")
    return f"{mode} shading" + (f" (tolerance {tolerance} level{'' if tolerance == '1' else 's'})" if tolerance else "")


COLOURS = {"flat": "tab:blue", "gouraud": "tab:orange", "phong": "tab:green", "auto@1": "tab:purple", "auto@4": "tab:red"}
LINESTYLES = {"blinn": "-", "phong": "--"}
MARKERS = {"raster": "o", "llvmpipe": "s", "reference": "X"}
METRIC_LABELS = {
    "err_mean": "mean error",
    "err_p99": "99th-percentile error",
    "err_max": "max error",
    "err8_mean": "mean 8-bit error",
}


def plot_chart(rows: Sequence[Row], grid: Grid, size: Resolution, metric: str, machine: str, path: Path) -> None:
    """Error (log) against ms per frame (log) for every scene at one size, one line per
    method through its ladder, peers as their own markers, the Pareto front ringed; then
    the cost growth against triangles and against pixels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    n_scenes = len(grid.scenes)
    panels = n_scenes + 2
    cols = 3 if panels > 4 else 2
    nrows = math.ceil(panels / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(6.2 * cols, 5.0 * nrows + 1.2), squeeze=False)
    flat_axes = [a for row in axes for a in row]
    for ax, key in zip(flat_axes, grid.scenes):
        scene = SCENES[key].name
        sel = [r for r in rows if r.study == "ladder" and r.scene == scene and (r.width, r.height) == size and getattr(r, metric) is not None]
        _error_panel(ax, sel, metric)
        ax.set_title(f"{scene}, {size[0]}x{size[1]}: {METRIC_LABELS.get(metric, metric)} against time")
    _growth_panel(flat_axes[n_scenes], rows, grid, "triangles", size)
    _growth_panel(flat_axes[n_scenes + 1], rows, grid, "pixels", size)
    for ax in flat_axes[panels:]:
        ax.axis("off")
    method_handles = [Line2D([], [], color=COLOURS[s], linestyle=LINESTYLES[p], label=f"{method_label(s)}, {p} specular") for s, p in METHODS]
    renderer_handles = [
        Line2D([], [], color="0.3", marker=MARKERS["raster"], linestyle="-", label="raster (line through its tessellation ladder)"),
        Line2D([], [], color="0.3", marker=MARKERS["llvmpipe"], markerfacecolor="none", linestyle=":", label="Mesa llvmpipe (OpenGL on the CPU)"),
        Line2D([], [], color="0.3", marker=MARKERS["reference"], linestyle="none", label="raster.reference (NumPy), timed once"),
        Line2D([], [], color="black", marker="o", markerfacecolor="none", markersize=11, linestyle="-", alpha=0.5, linewidth=3, label="Pareto front (no point is both faster and more accurate)"),
        Line2D([], [], linestyle="none", label="numbers beside raster's phong/blinn points: triangles"),
    ]
    fig.legend(handles=method_handles + renderer_handles, loc="lower center", ncol=4 if cols == 3 else 3, fontsize=9 if cols == 3 else 8, frameon=False)
    fig.suptitle(
        f"raster: speed against accuracy: a sphere (p = 10, 100, 500) and a torus (p = 100), one point light, local viewer\n{machine}",
        fontsize=13,
    )
    fig.tight_layout(rect=(0, 1.3 / (5.0 * nrows + 1.2), 1, 0.95))
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _error_panel(ax, rows: Sequence[Row], metric: str) -> None:
    """One scene: a line per (renderer, method) through the ladder; the Pareto front ringed."""
    for renderer in RENDERERS:
        for shading, specular in METHODS:
            sel = sorted((r for r in rows if r.renderer == renderer and r.shading == shading and r.specular == specular), key=lambda r: r.triangles)
            if not sel:
                continue
            x = [r.ms_median for r in sel]
            y = [max(getattr(r, metric), 1e-3) for r in sel]
            style = dict(color=COLOURS[shading], marker=MARKERS[renderer], markersize=5 if renderer == "raster" else 6)
            if renderer == "raster":
                ax.plot(x, y, linestyle=LINESTYLES[specular], **style)
            elif renderer == "llvmpipe":
                ax.plot(x, y, linestyle=":", markerfacecolor="none", linewidth=1, alpha=0.8, **style)
            else:
                ax.plot(x, y, linestyle="none", **style)
            if renderer == "raster" and (shading, specular) == ("phong", "blinn"):
                for r, xi, yi in zip(sel, x, y):
                    ax.annotate(_short(r.triangles), (xi, yi), textcoords="offset points", xytext=(4, -10), fontsize=7, color=COLOURS[shading])
    x = [r.ms_median for r in rows]
    y = [max(getattr(r, metric), 1e-3) for r in rows]
    front = pareto_front(x, y)
    if front:
        ax.plot([x[i] for i in front], [y[i] for i in front], color="black", alpha=0.25, linewidth=3, zorder=0)
        ax.plot([x[i] for i in front], [y[i] for i in front], linestyle="none", marker="o", markersize=11, markerfacecolor="none", markeredgecolor="black")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("time per frame (ms, median of warm runs)")
    ax.set_ylabel(f"{METRIC_LABELS.get(metric, metric)} vs exact surface (8-bit levels)")
    _plain_log_ticks(ax)


def _growth_panel(ax, rows: Sequence[Row], grid: Grid, against: str, size: Resolution) -> None:
    """ms per frame against triangles (the sweep scene's ladder at ``size``) or against pixels (the sweep)."""
    scene = SCENES[grid.sweep_scene].name
    for renderer in ("raster", "llvmpipe"):
        for shading, specular in METHODS:
            if against == "triangles":
                sel = [r for r in rows if r.study == "ladder" and r.scene == scene and (r.width, r.height) == size]
                key = lambda r: r.triangles
            else:
                sel = [r for r in rows if r.study == "pixels"]
                key = lambda r: r.pixels
            sel = sorted((r for r in sel if r.renderer == renderer and r.shading == shading and r.specular == specular), key=key)
            if not sel:
                continue
            style = dict(color=COLOURS[shading], marker=MARKERS[renderer], markersize=4)
            linestyle = LINESTYLES[specular] if renderer == "raster" else ":"
            ax.plot([key(r) for r in sel], [r.ms_median for r in sel], linestyle=linestyle, markerfacecolor="none" if renderer == "llvmpipe" else None, **style)
    _plain_log_ticks(ax)
    ax.set_ylabel("time per frame (ms)")
    if against == "triangles":
        ax.set_xlabel("triangles")
        ax.set_title(f"cost against triangles ({scene}, {size[0]}x{size[1]})")
    else:
        ax.set_xlabel("pixels per frame")
        ax.set_title(f"cost against pixels ({scene}, {SPHERE.triangles(grid.sweep_level):,} triangles)")


def _plain_log_ticks(ax) -> None:
    """Log axes labelled 0.5, 1, 10, 1000 (not 10^0), with a light grid."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis, (low, high) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
        if high / max(low, 1e-300) < 300:  # few decades: label 1, 2, 5 of each
            axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(FuncFormatter(lambda v, _: _short(int(round(v))) if v >= 1e3 else f"{v:,.0f}" if v >= 1 else f"{v:g}"))
        axis.set_minor_formatter(NullFormatter())
    ax.grid(True, which="major", alpha=0.35)
    ax.grid(True, which="minor", alpha=0.12)


def _short(n: int) -> str:
    """120, 2.4k, 50k, 1M, 2.5M: a count for a label."""
    if n >= 1e6:
        return f"{n / 1e6:.1f}".rstrip("0").rstrip(".") + "M"
    if n >= 1e4:
        return f"{n / 1e3:.0f}k"
    return f"{n / 1e3:.1f}".rstrip("0").rstrip(".") + "k" if n >= 1e3 else str(n)


# ==================================================================== study


def cpu_model() -> str:
    """The CPU's model name (Linux's /proc/cpuinfo), or what platform knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def machine_description(threads: int) -> str:
    """CPU model, cores and the thread count, for titles."""
    return f"{cpu_model()}, {os.cpu_count()} logical cores, {threads} render threads"


def default_threads() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


class Progress:
    """One line per step on stderr, with the time since the start."""

    def __init__(self, stream=sys.stderr) -> None:
        self.start = time.perf_counter()
        self.stream = stream

    def __call__(self, message: str) -> None:
        print(f"[{time.perf_counter() - self.start:7.1f}s] {message}", file=self.stream, flush=True)

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.start


def open_llvmpipe(threads: int, log: Progress):
    """The llvmpipe peer, or None with the reason logged (and returned as a note)."""
    from . import peers

    try:
        gl = peers.llvmpipe(threads)
    except peers.PeerUnavailable as e:
        log(f"llvmpipe peer skipped: {e}")
        return None, f"Mesa llvmpipe skipped: {e}"
    log(f"llvmpipe peer: {gl.describe()}")
    return gl, None


def describe_errors(e: Optional[Errors]) -> str:
    return "" if e is None else f", mean {e.mean:.3f} p99 {e.p99:.2f} max {e.max:.1f} levels, peak deficit {e.peak_deficit:.1f}"


def run_ladder(grid: Grid, threads: int, gl, use_reference: bool, truths: Truths, log: Progress) -> List[Row]:
    """Every scene, level, size and method: raster, then the peers."""
    rows: List[Row] = []
    shapes = []
    for key in grid.scenes:
        if SCENES[key].shape not in shapes:
            shapes.append(SCENES[key].shape)
    for shape in shapes:
        scenes = [SCENES[k] for k in grid.scenes if SCENES[k].shape == shape]
        for level in grid.levels[shape.kind]:
            mesh = shape.mesh(level)
            for bench_scene in scenes:
                scene, camera = bench_scene.scene(mesh), bench_scene.camera()
                gl_scene = gl.scene(scene) if gl is not None else None
                for size in grid.resolutions:
                    wanted = grid.error_levels.get(size, ())
                    with_errors = wanted is None or level in wanted
                    for shading, specular in METHODS:
                        truth = truths.image(bench_scene, size, specular) if with_errors else None
                        base = (bench_scene.name, shading, specular, shape.label(level), mesh.num_triangles, size[0], size[1])
                        measured = [("raster", measure_raster(scene, camera, size, shading, specular, grid.runs, threads, truth))]
                        if gl_scene is not None and shading in PEER_SHADINGS:
                            measured.append(("llvmpipe", measure_gl(gl_scene, camera, size, shading, specular, grid.runs, truth)))
                        if use_reference and shading in PEER_SHADINGS and mesh.num_triangles <= grid.reference_max_triangles and size in grid.reference_resolutions:
                            measured.append(("reference", measure_reference(scene, camera, size, shading, specular, truth)))
                        for renderer, (timing, errors) in measured:
                            rows.append(Row("ladder", base[0], renderer, *base[1:]).set_timing(timing).set_errors(errors))
                            log(
                                f"{bench_scene.name} | {mesh.num_triangles:>9,} tris | {size[0]}x{size[1]} | {renderer:9} {shading}/{specular}: "
                                f"{timing.median:8.1f} ms{describe_errors(errors)}"
                            )
                if gl_scene is not None:
                    gl_scene.release()
        truths.forget(shape)
    return rows


def run_pixel_sweep(grid: Grid, threads: int, gl, log: Progress) -> List[Row]:
    """Time only, at one level, over the sweep's image sizes."""
    bench_scene = SCENES[grid.sweep_scene]
    mesh = bench_scene.shape.mesh(grid.sweep_level)
    scene, camera = bench_scene.scene(mesh), bench_scene.camera()
    gl_scene = gl.scene(scene) if gl is not None else None
    rows = []
    for size in grid.sweep_resolutions:
        for shading, specular in METHODS:
            base = (bench_scene.name, shading, specular, bench_scene.shape.label(grid.sweep_level), mesh.num_triangles, size[0], size[1])
            measured = [("raster", measure_raster(scene, camera, size, shading, specular, grid.runs, threads, None)[0])]
            if gl_scene is not None and shading in PEER_SHADINGS:
                measured.append(("llvmpipe", measure_gl(gl_scene, camera, size, shading, specular, grid.runs, None)[0]))
            for renderer, timing in measured:
                rows.append(Row("pixels", base[0], renderer, *base[1:]).set_timing(timing))
                log(f"pixel sweep | {size[0]}x{size[1]} | {renderer:9} {shading}/{specular}: {timing.median:8.1f} ms")
    if gl_scene is not None:
        gl_scene.release()
    return rows


@dataclass
class Options:
    """The command line's choices."""

    output: Path
    quick: bool = False
    runs: Optional[int] = None
    threads: Optional[int] = None
    gl: bool = True
    reference: bool = True
    metric: str = "err_mean"


def run_study(opts: Options, log: Optional[Progress] = None) -> Dict[str, Path]:
    """Run the whole study and write bench.csv, bench.md and (with matplotlib) bench.png
    into ``opts.output``; returns what was written."""
    log = log or Progress()
    grid = QUICK if opts.quick else FULL
    if opts.runs is not None:
        grid = replace(grid, runs=opts.runs)
    threads = opts.threads or default_threads()
    out = Path(opts.output)
    out.mkdir(parents=True, exist_ok=True)
    machine = machine_description(threads)
    log(f"raster bench ({grid.name}): {machine}; writing into {out}")
    notes: List[str] = []
    gl = None
    if opts.gl:
        gl, note = open_llvmpipe(threads, log)
        if note:
            notes.append(note)
    else:
        notes.append("Mesa llvmpipe skipped: --no-gl")
    if not opts.reference:
        notes.append("the NumPy reference skipped: --no-reference")
    truths = Truths()
    rows = run_ladder(grid, threads, gl, opts.reference, truths, log)
    rows += run_pixel_sweep(grid, threads, gl, log)
    log("Mach bands")
    rows += mach_bands(SCENES[grid.mach_scene], grid.mach_level, grid.mach_resolution, threads, truths)
    log("refraction")
    rows += refraction_study(grid.refraction_level, grid.refraction_resolution, grid.runs, threads, log)
    log("anti-aliasing")
    rows += antialiasing_study(grid.aa_level, grid.aa_resolution, grid.runs, threads, log)
    written = {"csv": out / "bench.csv", "markdown": out / "bench.md"}
    write_csv(rows, written["csv"])
    try:
        for i, size in enumerate(grid.resolutions):
            chart = out / ("bench.png" if i == 0 else f"bench-{size[0]}x{size[1]}.png")
            plot_chart(rows, grid, size, opts.metric, machine, chart)
            written["chart" if i == 0 else f"chart {size[0]}x{size[1]}"] = chart
    except ImportError as e:
        log(f"chart skipped: matplotlib is not installed ({e}); pip install 'raster[bench]'")
        notes.append("the chart: matplotlib is not installed")
    info = {
        "command": "raster bench" + (" --quick" if opts.quick else "") + (f" --runs {opts.runs}" if opts.runs else "") + f" --threads {threads} -o {opts.output}",
        "date": datetime.datetime.now().strftime("%Y-%m-%d %H:%M"),
        "machine": machine,
        "load average (1, 5, 15 min) at the end": " / ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "?",
        "versions": f"raster {_version()}, NumPy {np.__version__}, Python {platform.python_version()}" + (f", {gl.renderer} ({gl.version})" if gl else ""),
        "duration": f"{log.elapsed / 60:.1f} min",
    }
    charts = [p.name for k, p in written.items() if k.startswith("chart")]
    write_markdown(rows, grid, info, notes, written["markdown"], charts)
    log(f"done in {log.elapsed:.0f} s: " + ", ".join(str(p) for p in written.values()))
    return written


def _version() -> str:
    from . import __version__

    return __version__


# ================================================================== command


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of ``raster bench`` and ``python -m raster.bench``."""
    parser.add_argument("-o", "--output", type=Path, required=True, help="folder to write bench.csv, bench.md and bench.png into")
    parser.add_argument("--quick", action="store_true", help="a smoke test: two scenes, two levels, tiny images (seconds)")
    parser.add_argument("--runs", type=int, help=f"timed warm runs per measurement (default: {FULL.runs}; --quick: {QUICK.runs})")
    parser.add_argument("--threads", type=int, help="render threads for raster and llvmpipe's LP_NUM_THREADS (default: all cores)")
    parser.add_argument("--no-gl", dest="gl", action="store_false", help="skip the Mesa llvmpipe peer")
    parser.add_argument("--no-reference", dest="reference", action="store_false", help="skip the NumPy reference peer")
    parser.add_argument("--metric", choices=sorted(METRIC_LABELS), default="err_mean", help="the chart's error axis (default: err_mean)")


def options_from(args: argparse.Namespace) -> Options:
    if args.runs is not None and args.runs < 1:
        raise ValueError(f"--runs must be at least 1, got {args.runs}")
    if args.threads is not None and args.threads < 1:
        raise ValueError(f"--threads must be at least 1, got {args.threads}")
    return Options(args.output, args.quick, args.runs, args.threads, args.gl, args.reference, args.metric)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m raster.bench``: the same as ``raster bench``."""
    from .cli import main as cli_main

    return cli_main(["bench", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    raise SystemExit(main())
