#!/usr/bin/env python3
"""Benchmark a render that follows a pause, with the render pool's workers
bound to a CPU each (the default where the pool has every CPU the process
may run on: rust/affinity.rs) and left free (``RASTER_BIND_THREADS=0``).

Usage::

    python benches/bench_gaps.py                   # writes docs/gaps.md
    python benches/bench_gaps.py --runs 21 --warmup 3 --out FILE.md

Each scene is rendered at the default thread count (every usable core),
each frame after one of three gaps:

- none: frames back to back;
- sleep: ``time.sleep(0.02)``, what an interactive or I/O-bound caller does;
- numpy: 20 ms of NumPy sums over a 16 MB array on one core, what a caller
  that processes each image before the next does.

Binding is decided when the pool starts, so each setting runs in a process
of its own (this script with ``--child``), bound, free, bound, free; a
cell's time is the median of its frames from both of its setting's
processes, and ``free / bound`` the ratio of those medians. The context
switches are the process's (``getrusage``), per frame and its gap; the
gap's own sleep adds one.

This is a benchmark, not a test: it asserts nothing about timings.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import statistics
import subprocess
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


def child(warmup: int, runs: int) -> Dict[str, Any]:
    """Every cell's frame times (ms) and context switches per frame, in this process."""
    import numpy as np
    import raster

    out: Dict[str, Any] = {}
    for s in scenes():
        w, h = s["size"]
        camera = raster.Camera.fit(s["mesh"], aspect=w / h)
        scene = raster.Scene(lights=[key_light(camera)])
        scene.add(s["mesh"])
        render = lambda: np.asarray(scene.render(camera, w, h, shading=s["shading"]))  # noqa: E731
        for name, gap in gaps().items():
            for _ in range(warmup):
                gap()
                render()
            times, before = [], switches()
            for _ in range(runs):
                gap()
                t0 = time.perf_counter_ns()
                render()
                times.append((time.perf_counter_ns() - t0) / 1e6)
            out[f"{s['label']}|{name}"] = {"ms": times, "switches": (switches() - before) / runs}
    return out


def run_child(bound: bool, warmup: int, runs: int) -> Dict[str, Any]:
    env = dict(os.environ, RASTER_BIND_THREADS="1" if bound else "0")
    done = subprocess.run([sys.executable, __file__, "--child", "--warmup", str(warmup), "--runs", str(runs)], env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=21, help="timed frames per cell and process (default 21)")
    parser.add_argument("--warmup", type=int, default=3, help="untimed frames first (default 3)")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "gaps.md", help="the Markdown report (default docs/gaps.md)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.warmup, args.runs)))
        return 0
    started, load_before = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"), load_average()
    results: Dict[bool, List[Dict[str, Any]]] = {True: [], False: []}
    for bound in (True, False, True, False):
        results[bound].append(run_child(bound, args.warmup, args.runs))
    cells = list(results[True][0])
    lines = [
        "# A render after a pause: the pool's workers bound to a CPU each, and free",
        "",
        "Produced by `python benches/bench_gaps.py` (module docstring: what each number is).",
        "",
        "## Machine and run",
        "",
        f"- CPU: {cpu_model()}; {usable_cores()} usable cores; memory {mem_total()}",
        f"- OS: {platform.platform()}; Python {platform.python_version()}",
        f"- raster: git {git_revision()}; default threads (every usable core); {args.runs} timed frames per cell and process after {args.warmup} warm-up(s), two processes per setting",
        f"- Started {started}; load average before {load_before}, after {load_average()}",
        "",
        "## Milliseconds per frame (median), and free / bound (above 1: binding is faster)",
        "",
        "| scene | gap before each frame | bound | free | free / bound | context switches a frame, bound / free |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for cell in cells:
        scene, gap = cell.split("|")
        med = {b: statistics.median([t for r in results[b] for t in r[cell]["ms"]]) for b in (True, False)}
        sw = {b: statistics.mean(r[cell]["switches"] for r in results[b]) for b in (True, False)}
        lines.append(f"| {scene} | {gap} | {med[True]:.2f} | {med[False]:.2f} | **{med[False] / med[True]:.2f}x** | {sw[True]:.1f} / {sw[False]:.1f} |")
    if not (MODELS / "stanford-bunny.obj").exists():
        lines += ["", f"The bunny's rows are missing: stanford-bunny.obj not found in {MODELS}."]
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
