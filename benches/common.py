"""What the benchmark scripts in benches/ share: the description of the
machine they ran on (CPU, memory, load, the code's revision), the timing of
warm runs, and the light they place beside the camera."""

from __future__ import annotations

import gc
import os
import subprocess
import time
from pathlib import Path
from typing import Any, Callable, List, Sequence

from raster.bench import cpu_model  # noqa: F401 (re-exported for the scripts)

REPO = Path(__file__).resolve().parents[1]


def mem_total() -> str:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    return f"{int(line.split()[1]) / 1024 / 1024:.1f} GiB"
    except (OSError, ValueError):
        pass
    return "unknown"


def load_average() -> str:
    try:
        return " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def git_revision() -> str:
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True, timeout=10)
        if rev.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO, capture_output=True, text=True, timeout=10)
        return rev.stdout.strip() + (" (uncommitted changes)" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def timed(fn: Callable[[], Any], warmup: int, runs: int) -> List[float]:
    """Call ``fn`` ``warmup`` times untimed, then ``runs`` times; ms per call."""
    return timed_each([fn], warmup, runs)[0]


def timed_each(fns: Sequence[Callable[[], Any]], warmup: int, runs: int, block: int = 1) -> List[List[float]]:
    """``timed`` for several functions, their runs interleaved (a, b, a, b, ...),
    so that a shared machine's drift in speed falls on all of them alike.

    With ``block`` > 1 they take turns ``block`` runs at a time, each turn
    after one untimed call, so that every timed call follows a call of the
    same function: warm. Two renderers interleaved call by call each draw
    after the other's frame, whose threads and data have taken the cores and
    caches (docs/profile.md, twenty-ninth round: raster's frame took 1.03x
    to 1.28x as long after llvmpipe's as after its own)."""
    for _ in range(warmup):
        for fn in fns:
            fn()
    gc.collect()
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        times: List[List[float]] = [[] for _ in fns]
        while len(times[0]) < runs:
            for fn, out in zip(fns, times):
                if block > 1:
                    fn()
                for _ in range(min(block, runs - len(out))):
                    t0 = time.perf_counter_ns()
                    fn()
                    out.append((time.perf_counter_ns() - t0) / 1e6)
    finally:
        if was_enabled:
            gc.enable()
    return times


def key_light(camera: Any, **kw: Any) -> Any:
    """A point light above and to the right of the camera (half the viewing
    distance each way), unattenuated unless `kw` says otherwise."""
    import numpy as np
    import raster

    eye, target, up = (np.array(v, dtype=float) for v in (camera.eye, camera.target, camera.up))
    forward = target - eye
    dist = float(np.linalg.norm(forward))
    forward /= dist
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    return raster.PointLight(tuple(float(x) for x in eye + 0.5 * dist * (right + true_up)), **kw)
