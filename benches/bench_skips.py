#!/usr/bin/env python3
"""Benchmark what 'model no more than a scene needs' (issue 8) saves: per
skip, its saving on a scene that allows it, and that it costs nothing on a
scene that does not.

Usage::

    python benches/bench_skips.py                  # writes docs/skips.md
    python benches/bench_skips.py --runs 9 --warmup 2 --out FILE.md
    python benches/bench_skips.py --quick          # smoke test: small images, 3 runs

The comparisons (every pair, or group, is timed in the same run, its
configurations interleaved round by round so that they share the machine's
noise; each ratio is the median of the per-round ratios, with their range):

1. ``ks = 0`` (no specular lobe evaluated) against ``ks = 0.5`` (the lobe
   evaluated: what ``ks = 0`` cost before the skip) and against ``ks = 1e-30``
   (the same image as ``ks = 0``, but ``1e-30 * lobe^p`` underflows to
   subnormal floats, which x86 computes slowly, so that row overstates the
   saving); Phong shading, 1920x1080, a 306k-triangle sphere, one point light.
2. Attenuation ``(1, 0, 0)`` (no arithmetic) against ``(1, 0, 1e-30)`` (the
   full arithmetic, the same image) and ``(1, 0.1, 0.01)``, and
   ``(1, 0.1, 0.01)`` against ``(1, 0, 1e-30)`` (both full: ~1); same scene.
3. Light culling: 8 spot lights of which 7 point away from the mesh against
   the same 8 all aimed at it (the saving); the 7-away scene against the one
   aimed light alone (what the cull test and the culled lights cost); 8
   distinct lights that all reach the mesh (placed within 1% of the mesh's
   radius of one another, so that the per-pixel work is the same) against 8
   copies of one of them (nothing culled in either: ~1).
4. Two-sided lighting off against on, in Gouraud (the vertex stage lights
   each vertex once instead of twice, where back faces are drawn: on an open
   mesh; a closed mesh's are culled, and its backs lit in neither: ~1) and in
   Phong (back faces drawn before the front faces hide them are lit fully
   when on, by ambient light only when off).
5. ``shading="auto"`` against ``"phong"``, ``"gouraud"`` and ``"flat"`` on the
   20,224-triangle sphere with p = 100 and on the Stanford bunny (when
   ``../shared/models`` has it), 1920x1080.

This is a benchmark, not a test: it asserts nothing about timings. It checks
only that the images that must be identical are.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple

from common import cpu_model, git_revision, key_light, load_average, mem_total, timed_each, usable_cores

import numpy as np

import raster
from raster import Camera, Material, Mesh, Scene, SpotLight

REPO = Path(__file__).resolve().parents[1]
MODELS = REPO.parent / "shared" / "models"


# --------------------------------------------------------------------------
# Machine
# --------------------------------------------------------------------------


# --------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------

Render = Callable[[], Any]


def fmt_ms(times: List[float]) -> str:
    med, lo, hi = statistics.median(times), min(times), max(times)
    digits = 2 if hi < 10 else 1 if hi < 1000 else 0
    return f"{med:.{digits}f} ({lo:.{digits}f}–{hi:.{digits}f})"


def fmt_ratio(num: List[float], den: List[float]) -> str:
    """The median of the per-round ratios num/den, with their range."""
    ratios = [a / b for a, b in zip(num, den)]
    return f"{statistics.median(ratios):.2f}× ({min(ratios):.2f}–{max(ratios):.2f})"


# --------------------------------------------------------------------------
# Scenes
# --------------------------------------------------------------------------


def one_mesh(mesh: Mesh, material: Material, lights: List[Any]) -> Scene:
    scene = Scene(lights=lights)
    scene.add(mesh, material)
    return scene


def spot_lights(centre: np.ndarray, radius: float, aimed: int, total: int = 8) -> List[SpotLight]:
    """`total` spot lights on a ring around the mesh; the first `aimed` point at
    its centre, the rest straight away from it (their cones miss it)."""
    lights = []
    for k in range(total):
        a = 2 * np.pi * k / total
        position = centre + radius * 3.0 * np.array([np.cos(a), 0.8, np.sin(a)])
        towards = centre - position
        direction = towards if k < aimed else -towards
        lights.append(SpotLight(tuple(position), tuple(direction), inner=25.0, outer=40.0, diffuse=0.25, specular=0.25))
    return lights


def clustered_spots(spot: SpotLight, radius: float, count: int = 8) -> List[SpotLight]:
    """`count` distinct spot lights within 1% of the mesh's radius of `spot`, aimed alike:
    the same work per pixel as `count` copies of it."""
    lights = []
    for k in range(count):
        offset = 0.01 * radius * np.array([np.cos(k), np.sin(k), 0.5 * np.cos(2 * k)])
        lights.append(
            SpotLight(
                tuple(np.array(spot.position) + offset), spot.direction, inner=spot.inner, outer=spot.outer, diffuse=spot.diffuse, specular=spot.specular
            )
        )
    return lights


class Bench:
    def __init__(self, width: int, height: int, warmup: int, runs: int, big: Tuple[int, int]) -> None:
        self.w, self.h, self.warmup, self.runs = width, height, warmup, runs
        self.rows: List[Dict[str, str]] = []
        self.checks: List[str] = []
        self.big = big

    def render(self, scene: Scene, camera: Camera, **options: Any) -> Render:
        return lambda: scene.render(camera, self.w, self.h, **options).rgb

    def group(self, section: str, scene_text: str, configs: List[Tuple[str, Render]], pairs: List[Tuple[int, int, str]]) -> None:
        """Time `configs` interleaved; one row per (with, without, expectation) pair."""
        print(f"{section}: {', '.join(label for label, _ in configs)}", file=sys.stderr, flush=True)
        times = timed_each([fn for _, fn in configs], self.warmup, self.runs)
        for a, b, expect in pairs:
            self.rows.append(
                {
                    "section": section,
                    "scene": scene_text,
                    "a": configs[a][0],
                    "a_ms": fmt_ms(times[a]),
                    "b": configs[b][0],
                    "b_ms": fmt_ms(times[b]),
                    "ratio": fmt_ratio(times[b], times[a]),
                    "expect": expect,
                }
            )

    def same_image(self, what: str, x: Render, y: Render) -> None:
        ok = np.array_equal(x(), y())
        self.checks.append(f"- {what}: {'bit-identical' if ok else '**DIFFERENT** (a bug)'}")

    # ---------------------------------------------------------------- the skips

    def material_and_attenuation(self) -> None:
        mesh = Mesh.uv_sphere(1.0, *self.big)
        camera = Camera.fit(mesh, aspect=self.w / self.h)
        light = key_light(camera)
        text = f"phong, {self.w}x{self.h}, uv_sphere(1, {self.big[0]}, {self.big[1]}) ({mesh.num_triangles:,} triangles), one point light"

        def ks(value: float) -> Scene:
            return one_mesh(mesh, Material(kd=(0.7, 0.5, 0.3), ks=value, shininess=32.0), [light])

        configs = [(f"ks = {v:g}", self.render(ks(v), camera, shading="phong")) for v in (0.0, 1e-30, 0.5)]
        self.same_image("ks = 0 and ks = 1e-30", configs[0][1], configs[1][1])
        self.group(
            "1. no lobe where ks = 0",
            text,
            configs,
            [
                (0, 2, "saving: the lobe's cost, as ks = 0 paid it before the skip"),
                (0, 1, "saving, same image; overstated: 1e-30 × lobe^p underflows to subnormal floats, probably slow"),
            ],
        )

        def att(a: Tuple[float, float, float]) -> Scene:
            return one_mesh(mesh, Material(kd=(0.7, 0.5, 0.3), ks=0.5, shininess=32.0), [key_light(camera, attenuation=a)])

        values = [(1.0, 0.0, 0.0), (1.0, 0.0, 1e-30), (1.0, 0.1, 0.01)]
        configs = [(f"attenuation ({a[0]:g}, {a[1]:g}, {a[2]:g})", self.render(att(a), camera, shading="phong")) for a in values]
        self.same_image("attenuation (1, 0, 0) and (1, 0, 1e-30)", configs[0][1], configs[1][1])
        self.group(
            "2. no attenuation arithmetic for (1, 0, 0)",
            text.replace("one point light", "one point light, ks = 0.5"),
            configs,
            [
                (0, 1, "saving: (1, 0, 1e-30) takes the arithmetic, same image"),
                (0, 2, "saving: the arithmetic (and a dimmer image)"),
                (2, 1, "≈ 1: both take the arithmetic"),
            ],
        )

    def culling(self) -> None:
        mesh = Mesh.uv_sphere(1.0, *self.big)
        centre, radius = mesh.bounding_sphere()
        centre = np.array(centre)
        camera = Camera.fit(mesh, aspect=self.w / self.h)
        material = Material(kd=(0.7, 0.5, 0.3), ks=0.5, shininess=32.0)
        away = one_mesh(mesh, material, spot_lights(centre, radius, aimed=1))
        aimed = one_mesh(mesh, material, spot_lights(centre, radius, aimed=8))
        alone = one_mesh(mesh, material, spot_lights(centre, radius, aimed=1)[:1])
        copies = one_mesh(mesh, material, spot_lights(centre, radius, aimed=1)[:1] * 8)
        clustered = one_mesh(mesh, material, clustered_spots(spot_lights(centre, radius, aimed=1)[0], radius))
        report = away.render(camera, 16, 16, dry_run=True).report[0]
        self.checks.append(f"- 7 of 8 spots away: report keeps {list(report['lights_kept'])}, culls {[i for i, _ in report['lights_culled']]}")
        text = f"phong, {self.w}x{self.h}, uv_sphere(1, {self.big[0]}, {self.big[1]}), 8 spot lights on a ring"
        configs = [
            ("7 of 8 spots away (culled)", self.render(away, camera, shading="phong")),
            ("all 8 spots aimed", self.render(aimed, camera, shading="phong")),
            ("the 1 aimed spot alone", self.render(alone, camera, shading="phong")),
            ("8 copies of the aimed spot", self.render(copies, camera, shading="phong")),
            ("8 distinct spots beside it, all reach", self.render(clustered, camera, shading="phong")),
        ]
        self.same_image("7 of 8 spots away and the aimed spot alone", configs[0][1], configs[2][1])
        self.group(
            "3. lights culled per mesh",
            text,
            configs,
            [
                (0, 1, "saving: 7 lights fewer per pixel"),
                (2, 0, "≈ 1: what the cull test and the 7 culled lights cost"),
                (3, 4, "≈ 1: 8 lights that reach, distinct or identical: 8 cull tests, 8 lights kept in both"),
            ],
        )

    def two_sided(self) -> None:
        closed = Mesh.uv_sphere(1.0, *self.big)
        # The sphere less its last tenth of triangles (a cap): open, so that its back faces are drawn.
        opened = Mesh(closed.positions, closed.indices[: closed.num_triangles * 9 // 10])
        camera = Camera.fit(closed, aspect=self.w / self.h)
        material = Material(kd=(0.7, 0.5, 0.3), ks=0.5, shininess=32.0)
        for shading, mesh, what, expect in (
            ("gouraud", opened, "open", "saving: the vertex stage lights each vertex once, not twice"),
            ("gouraud", closed, "closed", "≈ 1: a closed mesh's back faces are culled, and its vertices' backs lit in neither"),
            ("phong", closed, "closed", "saving where back faces are shaded before being hidden: lit fully when on, ambient only when off"),
        ):
            scene = one_mesh(mesh, material, [key_light(camera)])
            configs = [
                ("two-sided off", self.render(scene, camera, shading=shading, two_sided=False)),
                ("two-sided on", self.render(scene, camera, shading=shading, two_sided=True)),
            ]
            self.group(
                f"4. back colours only with two-sided lighting ({shading}, {what} mesh)",
                f"{shading}, {self.w}x{self.h}, uv_sphere(1, {self.big[0]}, {self.big[1]}){' less its last tenth of triangles' if mesh is opened else ''}, one point light",
                configs,
                [(0, 1, expect)],
            )

    def auto(self) -> None:
        meshes = [("uv_sphere(1, 128, 80), p = 100", Mesh.uv_sphere(1.0, 128, 80), 100.0, 0.8)]
        bunny = MODELS / "stanford-bunny.obj"
        if bunny.is_file():
            meshes.append(("stanford-bunny.obj, p = 32", Mesh.from_obj(bunny), 32.0, 0.5))
        else:
            self.checks.append(f"- {bunny} is absent: the bunny rows are left out")
        for label, mesh, p, ks in meshes:
            camera = Camera.fit(mesh, aspect=self.w / self.h)
            scene = one_mesh(mesh, Material(kd=(0.7, 0.5, 0.3), ks=ks, shininess=p), [key_light(camera)])
            report = scene.render(camera, self.w, self.h, shading="auto", dry_run=True).report[0]
            self.checks.append(
                f"- {label}: auto draws flat {report['flat']:,}, gouraud {report['gouraud']:,}, phong {report['phong']:,} "
                f"of {report['triangles']:,} triangles"
            )
            configs = [(f"shading={m!r}", self.render(scene, camera, shading=m)) for m in ("auto", "phong", "gouraud", "flat")]
            self.group(
                "5. shading='auto'",
                f"{self.w}x{self.h}, {label} ({mesh.num_triangles:,} triangles), one point light, tolerance 1",
                configs,
                [(0, 1, "saving against phong"), (2, 0, "auto against gouraud (>1: auto costs more)"), (3, 0, "auto against flat")],
            )


def table(rows: List[Dict[str, str]]) -> str:
    out = [
        "| skip | scene | A | A ms | B | B ms | B / A | expected |",
        "|---|---|---|---:|---|---:|---:|---|",
    ]
    for r in rows:
        out.append(f"| {r['section']} | {r['scene']} | {r['a']} | {r['a_ms']} | {r['b']} | {r['b_ms']} | {r['ratio']} | {r['expect']} |")
    return "\n".join(out)


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=7, help="timed rounds per group (default 7)")
    parser.add_argument("--warmup", type=int, default=2, help="untimed rounds first (default 2)")
    parser.add_argument("--size", default="1920x1080", help="image size (default 1920x1080)")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "skips.md", help="the Markdown report (default docs/skips.md)")
    parser.add_argument("--quick", action="store_true", help="smoke test: 480x270, a 20k sphere as the big mesh, 3 runs, 1 warm-up")
    args = parser.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    big = (512, 300)
    if args.quick:
        w, h, big, args.runs, args.warmup = 480, 270, (128, 80), 3, 1
    if args.runs < 5 and not args.quick:
        print("warning: fewer than 5 runs gives a poor median", file=sys.stderr)
    started = datetime.datetime.now(datetime.timezone.utc)
    load_before = load_average()
    t0 = time.perf_counter()
    bench = Bench(w, h, args.warmup, args.runs, big)
    bench.material_and_attenuation()
    bench.culling()
    bench.two_sided()
    bench.auto()
    finished = datetime.datetime.now(datetime.timezone.utc)
    command = " ".join(["python", "benches/bench_skips.py", *(argv if argv is not None else sys.argv[1:])])
    parts = [
        "# What the skips save",
        "",
        "Issue 8, 'model no more than a scene needs': each skip's saving on a scene that allows it, and its",
        "cost on a scene that does not. Produced by `benches/bench_skips.py`" + (" in `--quick` (smoke test) mode." if args.quick else "."),
        "",
        "Milliseconds per `Scene.render(...)` call from Python, up to the RGB array, as `median (min–max)` over",
        f"{args.runs} timed rounds after {args.warmup} warm-up round(s). The configurations of a group are timed",
        "interleaved, round by round, so that they share the machine's noise; `B / A` is the median of the",
        "per-round ratios with their range. `≈ 1` rows are the 'costs nothing' checks: within the spread, no",
        "difference. A check such as `ks == 0` cannot be timed on its own without a build that lacks it; what",
        "the rows show is that a scene that cannot use a skip takes as long as the full path does.",
        "",
        "**The machine is shared and noisy** (two cores, other jobs running beside this one): expect a few",
        "percent of noise in any cell and more in single runs; the ranges show it. The lead may rerun this.",
        "",
        "## Machine and run",
        "",
        f"- CPU: {cpu_model()}",
        f"- Cores: {os.cpu_count()} logical, {usable_cores()} usable by this process (the default `threads`)",
        f"- Memory: {mem_total()}",
        f"- OS: {platform.platform()}",
        f"- Python: {platform.python_implementation()} {platform.python_version()}, numpy {np.__version__}",
        f"- raster: {raster.__version__} (git {git_revision()})",
        f"- Date: {started.isoformat(timespec='seconds')} to {finished.isoformat(timespec='seconds')} ({time.perf_counter() - t0:.0f} s)",
        f"- Load average (1/5/15 min) before: {load_before}; after: {load_average()}",
        f"- Command: `{command}`",
        "",
        "## Timings",
        "",
        table(bench.rows),
        "",
        "## Checks made during the run",
        "",
        *bench.checks,
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(parts))
    print("\n".join(parts))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
