#!/usr/bin/env python3
"""Benchmark ``raster.Scene.render`` from Python: milliseconds per frame.

Usage::

    python benches/bench_render.py                 # full run, writes docs/benchmarks.md
    python benches/bench_render.py --quick         # smoke test: smallest sphere + bunny, 512x512, 3 runs
    python benches/bench_render.py --out FILE.md   # write the report somewhere else
    python benches/bench_render.py --runs 9 --warmup 2 --json raw.json

For every mesh (three procedural UV spheres, and the Stanford bunny and the
armadillo from ``../shared/models`` when present) it renders one default
material under one point light, through ``raster.Camera.fit(mesh,
aspect=w/h)``, in each shading mode ("flat", "gouraud", "phong"), at 512x512
and 1920x1080, with the default thread count (all cores), and again with
``threads=1`` at the largest resolution, so that the table shows what the
threads buy. Each mesh is measured in a fresh subprocess of its own (this
script with the hidden ``--one MESH`` flag), so the peak resident memory
(``ru_maxrss``) it reports belongs to that mesh alone. The time to load the
OBJ files (``Mesh.from_obj``), or to build the spheres
(``Mesh.uv_sphere``), is measured separately.

This is a benchmark, not a test: it asserts nothing about the timings.
Timings from a busy machine are noisy; the report records the load average
before and after the run.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from common import cpu_model, git_revision, key_light, load_average, mem_total, timed, usable_cores

REPO = Path(__file__).resolve().parents[1]
MODELS = REPO.parent / "shared" / "models"

SHADINGS = ("flat", "gouraud", "phong")
RESOLUTIONS = ((512, 512), (1920, 1080))

# key -> (label, kind, argument): kind "sphere" takes (segments, rings), kind
# "obj" a file name under MODELS.
MESHES: Dict[str, Tuple[str, str, Any]] = {
    "sphere-32x16": ("uv_sphere(1, 32, 16)", "sphere", (32, 16)),
    "sphere-128x80": ("uv_sphere(1, 128, 80)", "sphere", (128, 80)),
    "sphere-512x300": ("uv_sphere(1, 512, 300)", "sphere", (512, 300)),
    "bunny": ("stanford-bunny.obj", "obj", "stanford-bunny.obj"),
    "armadillo": ("armadillo.obj", "obj", "armadillo.obj"),
}
FULL_MESHES = tuple(MESHES)
QUICK_MESHES = ("sphere-32x16", "bunny")


def res_label(res: Tuple[int, int]) -> str:
    return f"{res[0]}x{res[1]}"


def parse_res(text: str) -> Tuple[int, int]:
    w, h = text.lower().split("x")
    return int(w), int(h)


# --------------------------------------------------------------------------
# The child: measure one mesh.
# --------------------------------------------------------------------------


def current_rss_kib() -> Optional[int]:
    """Resident set size now, KiB (Linux), else None."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") // 1024
    except (OSError, ValueError, IndexError):
        return None


def peak_rss_kib() -> int:
    """Peak resident set size of this process so far, KiB."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak // 1024 if sys.platform == "darwin" else peak  # macOS reports bytes


def build_mesh(key: str) -> Any:
    import raster

    _, kind, arg = MESHES[key]
    if kind == "sphere":
        return raster.Mesh.uv_sphere(1.0, *arg)
    return raster.Mesh.from_obj(MODELS / arg)


def measure_one(key: str, resolutions: List[Tuple[int, int]], single_res: List[Tuple[int, int]], warmup: int, runs: int) -> Dict[str, Any]:
    import numpy as np
    import raster

    out: Dict[str, Any] = {"key": key, "rss_baseline_kib": current_rss_kib(), "peak_baseline_kib": peak_rss_kib()}

    t0 = time.perf_counter_ns()
    mesh = build_mesh(key)
    out["build_first_ms"] = (time.perf_counter_ns() - t0) / 1e6
    out["triangles"] = mesh.num_triangles
    out["vertices"] = mesh.num_vertices
    out["rss_after_load_kib"] = current_rss_kib()
    out["peak_after_load_kib"] = peak_rss_kib()

    renders = []
    peaks = {}
    jobs = [(res, None) for res in resolutions] + [(res, 1) for res in single_res]
    for res, threads in jobs:
        w, h = res
        camera = raster.Camera.fit(mesh, aspect=w / h)
        scene = raster.Scene(lights=[key_light(camera)])
        scene.add(mesh)
        for shading in SHADINGS:

            def once() -> Any:
                frame = scene.render(camera, w, h, shading=shading, threads=threads)
                return np.asarray(frame)

            img = once()
            lit = float(np.count_nonzero(img.any(axis=2))) / (w * h)
            times = timed(once, max(warmup - 1, 0), runs)
            renders.append({"res": res_label(res), "threads": threads, "shading": shading, "ms": times, "coverage": lit})
        if threads is None:
            peaks[res_label(res)] = peak_rss_kib()
    out["renders"] = renders
    out["peak_by_res_kib"] = peaks
    out["peak_render_kib"] = peak_rss_kib()

    # Load / build time, after the memory figures are taken (a second mesh
    # alive next to the first would raise the peak).
    del scene
    out["build_ms"] = timed(lambda: build_mesh(key), 1 if warmup else 0, runs)
    return out


# --------------------------------------------------------------------------
# The parent: run the children, write the report.
# --------------------------------------------------------------------------


def fmt_ms(times: List[float]) -> str:
    med = statistics.median(times)
    lo, hi = min(times), max(times)
    digits = 2 if hi < 10 else 1 if hi < 1000 else 0
    return f"{med:.{digits}f} ({lo:.{digits}f}–{hi:.{digits}f})"


def fmt_mib(kib: Optional[int]) -> str:
    return "n/a" if kib is None else f"{kib / 1024:.0f} MiB"


def run_child(key: str, args: argparse.Namespace, resolutions: List[Tuple[int, int]], single_res: List[Tuple[int, int]]) -> Optional[Dict[str, Any]]:
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--one",
        key,
        "--runs",
        str(args.runs),
        "--warmup",
        str(args.warmup),
        "--res",
        ",".join(res_label(r) for r in resolutions),
        "--single-thread-res",
        ",".join(res_label(r) for r in single_res),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        print(f"  {key}: the measuring subprocess failed (exit {proc.returncode}):\n{proc.stderr.rstrip()}", file=sys.stderr)
        return None
    return json.loads(proc.stdout.strip().splitlines()[-1])


def render_table(results: List[Dict[str, Any]], cores: int) -> str:
    lines = [
        "| mesh | triangles | resolution | covered | threads | " + " | ".join(SHADINGS) + " |",
        "|---|---:|---|---:|---|" + "---:|" * len(SHADINGS),
    ]
    for r in results:
        label = MESHES[r["key"]][0]
        groups: Dict[Tuple[str, Any], Dict[str, List[float]]] = {}
        covered: Dict[str, float] = {}
        for row in r["renders"]:
            groups.setdefault((row["res"], row["threads"]), {})[row["shading"]] = row["ms"]
            covered[row["res"]] = row["coverage"]
        for (res, threads), by_shading in groups.items():
            t = f"all ({cores})" if threads is None else str(threads)
            cells = [fmt_ms(by_shading[s]) if s in by_shading else "" for s in SHADINGS]
            lines.append(f"| {label} | {r['triangles']:,} | {res} | {covered[res]:.0%} | {t} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def threads_table(results: List[Dict[str, Any]], cores: int) -> Optional[str]:
    lines = [
        f"Speed-up of all {cores} threads over `threads=1`, ratio of medians (higher is better):",
        "",
        "| mesh | resolution | " + " | ".join(SHADINGS) + " |",
        "|---|---|" + "---:|" * len(SHADINGS),
    ]
    any_rows = False
    for r in results:
        med = {(row["res"], row["threads"], row["shading"]): statistics.median(row["ms"]) for row in r["renders"]}
        for res in sorted({row["res"] for row in r["renders"] if row["threads"] == 1}):
            cells = []
            for s in SHADINGS:
                one, many = med.get((res, 1, s)), med.get((res, None, s))
                cells.append(f"{one / many:.2f}×" if one and many else "")
            lines.append(f"| {MESHES[r['key']][0]} | {res} | " + " | ".join(cells) + " |")
            any_rows = True
    return "\n".join(lines) if any_rows else None


def memory_table(results: List[Dict[str, Any]], resolutions: List[Tuple[int, int]]) -> str:
    res_cols = [res_label(r) for r in resolutions]
    lines = [
        "| mesh | triangles | vertices | RSS after import | RSS after mesh | "
        + " | ".join(f"peak through {c}" for c in res_cols)
        + " | peak incl. `threads=1` rows |",
        "|---|---:|---:|---:|---:|" + "---:|" * len(res_cols) + "---:|",
    ]
    for r in results:
        peaks = [fmt_mib(r["peak_by_res_kib"].get(c)) for c in res_cols]
        lines.append(
            f"| {MESHES[r['key']][0]} | {r['triangles']:,} | {r['vertices']:,} | {fmt_mib(r['rss_baseline_kib'])} | "
            f"{fmt_mib(r['rss_after_load_kib'])} | " + " | ".join(peaks) + f" | {fmt_mib(r['peak_render_kib'])} |"
        )
    return "\n".join(lines)


def load_table(results: List[Dict[str, Any]]) -> str:
    lines = [
        "| mesh | made by | file size | first, in a fresh process (ms) | repeated (ms) |",
        "|---|---|---:|---:|---:|",
    ]
    for r in results:
        label, kind, arg = MESHES[r["key"]]
        if kind == "obj":
            how = "`Mesh.from_obj`"
            size = f"{(MODELS / arg).stat().st_size / 1e6:.1f} MB"
        else:
            how = "`Mesh.uv_sphere`"
            size = "–"
        lines.append(f"| {label} | {how} | {size} | {r['build_first_ms']:.{2 if r['build_first_ms'] < 10 else 1}f} | {fmt_ms(r['build_ms'])} |")
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description="Benchmark raster.Scene.render (ms per frame, from Python).")
    parser.add_argument("--quick", action="store_true", help="smoke test: smallest sphere and bunny at 512x512, 3 runs")
    parser.add_argument("--out", default=str(REPO / "docs" / "benchmarks.md"), help="Markdown report to write (default: docs/benchmarks.md)")
    parser.add_argument("--runs", type=int, default=None, help="timed runs per measurement (default 7; 3 with --quick)")
    parser.add_argument("--warmup", type=int, default=None, help="untimed warm-up runs per measurement (default 2; 1 with --quick)")
    parser.add_argument("--json", metavar="PATH", help="also write every raw timing and memory figure to PATH as JSON")
    # Internal: measure a single mesh in this process and print JSON.
    parser.add_argument("--one", choices=sorted(MESHES), help=argparse.SUPPRESS)
    parser.add_argument("--res", help=argparse.SUPPRESS)
    parser.add_argument("--single-thread-res", default="", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.runs is None:
        args.runs = 3 if args.quick else 7
    if args.warmup is None:
        args.warmup = 1 if args.quick else 2
    if args.runs < 1 or args.warmup < 0:
        parser.error("--runs must be >= 1 and --warmup >= 0")

    if args.one:
        resolutions = [parse_res(t) for t in args.res.split(",") if t]
        single = [parse_res(t) for t in args.single_thread_res.split(",") if t]
        print(json.dumps(measure_one(args.one, resolutions, single, args.warmup, args.runs)))
        return 0

    import numpy
    import raster

    command = "python " + shlex.join(sys.argv if argv is None else [sys.argv[0], *argv])
    keys = QUICK_MESHES if args.quick else FULL_MESHES
    resolutions = [RESOLUTIONS[0]] if args.quick else list(RESOLUTIONS)
    # threads=1 at the largest resolution measured (1920x1080 in a full run).
    single_res = [resolutions[-1]]
    cores = usable_cores()
    started = datetime.datetime.now(datetime.timezone.utc)
    load_before = load_average()

    results: List[Dict[str, Any]] = []
    skipped: List[str] = []
    for key in keys:
        label, kind, arg = MESHES[key]
        if kind == "obj" and not (MODELS / arg).is_file():
            msg = f"{label}: skipped, {MODELS / arg} not found"
            print(msg, file=sys.stderr)
            skipped.append(msg)
            continue
        print(f"measuring {label} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        r = run_child(key, args, resolutions, single_res)
        if r is None:
            skipped.append(f"{label}: failed, see the run's stderr")
            continue
        print(f"  done in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
        results.append(r)

    finished = datetime.datetime.now(datetime.timezone.utc)
    parts = [
        "# Rendering benchmarks",
        "",
        "Milliseconds per frame of `Scene.render(...)` called from Python, up to the RGB NumPy array in hand,",
        "as `median (min–max)` over the timed runs. Produced by `benches/bench_render.py`"
        + (" in `--quick` (smoke test) mode." if args.quick else "."),
        "",
        "## Machine and run",
        "",
        f"- CPU: {cpu_model()}",
        f"- Cores: {os.cpu_count()} logical, {cores} usable by this process (the default `threads`)",
        f"- Memory: {mem_total()}",
        f"- OS: {platform.platform()}",
        f"- Python: {platform.python_implementation()} {platform.python_version()}",
        f"- numpy: {numpy.__version__}",
        f"- raster: {raster.__version__} (git {git_revision()})",
        f"- Date: {started.isoformat(timespec='seconds')} to {finished.isoformat(timespec='seconds')}",
        f"- Load average (1/5/15 min) before: {load_before}; after: {load_average()}",
        f"- Timed runs per cell: {args.runs}, after {args.warmup} warm-up run(s)",
        f"- Command: `{command}`",
        "",
        "## Render time (ms per frame)",
        "",
        render_table(results, cores),
        "",
    ]
    tt = threads_table(results, cores)
    if tt:
        parts += ["## Threads", "", tt, ""]
    parts += [
        "## Peak memory (max RSS per mesh, each in its own process)",
        "",
        memory_table(results, resolutions),
        "",
        "## Mesh load and construction",
        "",
        load_table(results),
        "",
    ]
    if skipped:
        parts += ["## Skipped", ""] + [f"- {s}" for s in skipped] + [""]
    parts += [
        "## How it was measured",
        "",
        "Each mesh is measured in a fresh Python process of its own (the script re-runs itself with a hidden"
        " `--one MESH` flag), which loads or builds the mesh, then for each resolution makes a camera with"
        " `raster.Camera.fit(mesh, aspect=w/h)`, a scene with the mesh and the default material (the mesh's own"
        " or the scene's default), the default global ambient and one unattenuated `PointLight` placed above"
        " and to the right of the camera (half the camera-to-target distance along each of the camera's right"
        " and up axes), and renders it in each shading mode. A timed run is one"
        " `np.asarray(scene.render(camera, w, h, shading=..., threads=...))` call, timed with"
        " `time.perf_counter_ns` with Python's garbage collector off; every cell is preceded by"
        f" {args.warmup} untimed warm-up render(s) (the first of which also counts the non-background pixels, the `covered` column)"
        f" and reports the median, minimum and maximum of {args.runs} timed runs. `threads` is left at its"
        f" default (all {cores} usable cores) except in the rows marked `1`. Peak memory is the child's"
        " `ru_maxrss`, read after the mesh is loaded and after each resolution's default-thread renders, so"
        " it includes the Python interpreter, NumPy and raster themselves (the `RSS after import` column);"
        " the last column also covers the `threads=1` renders, which start a second thread pool."
        " Load time is `Mesh.from_obj` (or `Mesh.uv_sphere`) timed once as the first thing in the fresh"
        " process (the file is likely in the OS page cache) and then repeated like the renders, after the"
        " memory figures were taken. The machine was not otherwise reserved, so other load shows up as"
        " spread: compare the minimum with the median, and mind the load averages above.",
        "",
    ]
    report = "\n".join(parts)

    if args.json:
        meta = {"command": command, "started": started.isoformat(), "cores": cores, "runs": args.runs, "warmup": args.warmup}
        Path(args.json).write_text(json.dumps({"meta": meta, "results": results, "skipped": skipped}, indent=1), encoding="utf-8")

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(report, encoding="utf-8")
    print(report)
    print(f"wrote {out}", file=sys.stderr)
    return 0 if results else 1


if __name__ == "__main__":
    sys.exit(main())
