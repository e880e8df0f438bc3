#!/usr/bin/env python3
"""Benchmark a render that follows a pause, with the render pool's workers
bound to a CPU each (what raster does where the pool has every CPU the
process may run on: rust/affinity.rs) and left free.

Usage::

    python benches/bench_gaps.py                   # writes docs/gaps.md
    python benches/bench_gaps.py --runs 40 --out FILE.md

Each scene is rendered at the default thread count (every usable core),
each frame after one of three gaps:

- none: frames back to back;
- sleep: ``time.sleep(0.02)``, what an interactive or I/O-bound caller does;
- numpy: 20 ms of NumPy sums over a 16 MB array on one core, what a caller
  that processes each image before the next does.

Bound and free are compared in one process, frame by frame: the workers'
CPU sets (``raster-N`` threads, Linux) are switched between the one CPU
raster bound each to and every CPU of the process before each frame,
alternating which comes first, so that the machine's drift falls on both
alike. ``free`` is what ``RASTER_BIND_THREADS=0`` gives. Each time is the
median of ``--runs`` frames; the context switches are the process's
(``getrusage``), per frame and its gap (the gap's own sleep adds one).

This is a benchmark, not a test: it asserts nothing about timings.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import resource
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional

from common import REPO, cpu_model, git_revision, key_light, load_average, mem_total, usable_cores

MODELS = REPO.parent / "shared" / "models"
GAP_S = 0.02


def scenes() -> List[Dict[str, Any]]:
    import raster

    out = [
        {"label": "sphere, 20,224, flat, 1920x1080", "mesh": raster.Mesh.uv_sphere(1.0, 128, 80), "shading": "flat", "size": (1920, 1080)},
        {"label": "sphere, 960, phong, 512x512", "mesh": raster.Mesh.uv_sphere(1.0, 32, 16), "shading": "phong", "size": (512, 512)},
    ]
    bunny = MODELS / "stanford-bunny.obj"
    if bunny.exists():
        out.insert(1, {"label": "Stanford bunny, gouraud, 1920x1080", "mesh": raster.Mesh.from_obj(bunny), "shading": "gouraud", "size": (1920, 1080)})
    return out


def gaps() -> Dict[str, Callable[[], None]]:
    import numpy as np

    work = np.ones(2 * 1024 * 1024)  # 16 MB of float64

    def numpy_work() -> None:
        end = time.perf_counter() + GAP_S
        while time.perf_counter() < end:
            work.sum()

    return {"none": lambda: None, "sleep": lambda: time.sleep(GAP_S), "numpy": numpy_work}


def switches() -> int:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_nvcsw + r.ru_nivcsw


def workers() -> Dict[int, set]:
    """The render pool's threads (by thread id) and the CPUs each may run on."""
    tasks = Path("/proc/self/task")
    return {int(t.name): os.sched_getaffinity(int(t.name)) for t in tasks.iterdir() if (t / "comm").read_text().startswith("raster-")}


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=40, help="timed frames per cell and setting (default 40)")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "gaps.md", help="the Markdown report (default docs/gaps.md)")
    args = parser.parse_args(argv)

    import numpy as np
    import raster

    if not sys.platform.startswith("linux"):
        print("bench_gaps: skipped, raster binds its workers on Linux only")
        return 0
    started, load_before = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"), load_average()
    allowed = os.sched_getaffinity(0)
    rows = []
    bound_sets: Dict[int, set] = {}
    for s in scenes():
        w, h = s["size"]
        camera = raster.Camera.fit(s["mesh"], aspect=w / h)
        scene = raster.Scene(lights=[key_light(camera)])
        scene.add(s["mesh"])
        render = lambda: np.asarray(scene.render(camera, w, h, shading=s["shading"]))  # noqa: E731
        render()  # starts the pool, which binds its workers
        bound_sets = bound_sets or workers()
        for name, gap in gaps().items():
            times: Dict[bool, List[float]] = {True: [], False: []}
            switched: Dict[bool, int] = {True: 0, False: 0}
            for i in range(args.runs + 2):
                for bound in (True, False) if i % 2 else (False, True):
                    for tid, cpus in bound_sets.items():
                        os.sched_setaffinity(tid, cpus if bound else allowed)
                    before = switches()
                    gap()
                    t0 = time.perf_counter_ns()
                    render()
                    if i >= 2:  # two rounds of warm-up
                        times[bound].append((time.perf_counter_ns() - t0) / 1e6)
                        switched[bound] += switches() - before
            rows.append((s["label"], name, times, {b: switched[b] / args.runs for b in (True, False)}))
    binding = ", ".join(f"{sorted(c)}" for c in bound_sets.values())
    lines = [
        "# A render after a pause: the pool's workers bound to a CPU each, and free",
        "",
        "Produced by `python benches/bench_gaps.py` (module docstring: what each number is).",
        "",
        "## Machine and run",
        "",
        f"- CPU: {cpu_model()}; {usable_cores()} usable cores; memory {mem_total()}",
        f"- OS: {platform.platform()}; Python {platform.python_version()}",
        f"- raster: git {git_revision()}; default threads (every usable core); the workers' CPUs as raster bound them: {binding or 'none found'}",
        f"- {args.runs} timed frames per cell and setting, bound and free alternating, after two rounds of warm-up",
        f"- Started {started}; load average before {load_before}, after {load_average()}",
        "",
        "## Milliseconds per frame (median), and free / bound (above 1: binding is faster)",
        "",
        "| scene | gap before each frame | bound | free | free / bound | context switches a frame, bound / free |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for scene_label, gap_name, times, sw in rows:
        med = {b: statistics.median(times[b]) for b in (True, False)}
        lines.append(f"| {scene_label} | {gap_name} | {med[True]:.2f} | {med[False]:.2f} | **{med[False] / med[True]:.2f}x** | {sw[True]:.1f} / {sw[False]:.1f} |")
    if not (MODELS / "stanford-bunny.obj").exists():
        lines += ["", f"The bunny's rows are missing: stanford-bunny.obj not found in {MODELS}."]
    if all(c == allowed for c in bound_sets.values()):
        lines += ["", "raster left its workers free here (one CPU, a smaller pool, or `RASTER_BIND_THREADS=0`): both columns are free."]
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
