"""Issue 6's comparison: raster against Mesa's llvmpipe on the same scenes, in
one process, with the floors of this machine measured beside them.

For each mesh and cell (512x512 Phong; 1920x1080 flat, Gouraud, Phong) it
times ``Scene.render`` from Python up to the NumPy array in hand, and
llvmpipe (``raster.peers``: moderngl over headless EGL, GLSL implementing
SPEC.md, readback into NumPy included) with ``LP_NUM_THREADS`` equal to
raster's thread count; median of warm runs each (the two taking turns,
``BLOCK`` runs at a time after an untimed one, so that a shared machine's
drift falls on both and every timed frame follows one of the same
renderer's), and the ratio llvmpipe / raster (above 1: raster is faster). Where Mesa is missing the llvmpipe
columns say why and the rest still runs.

Floors, same process: a clear (``render`` of a scene with no meshes: the
buffers, the clear and the NumPy hand-over), the full-screen shading pass of
``raster._raster._time_shading_floor`` (the renderer's own lighting code over
precomputed inputs), and the triangle-setup cost of a mesh (``dry_run``:
vertex stage, clipping, setup, binning, no pixels). The goals of issue 6 are
checked against them: a full-screen Phong sphere within 2x of the shading
floor; the bunny at 1080p in Phong within 2x of clear + the floor's cost for
the bunny's covered pixels + its setup cost.

Then VTK (``vtk_peer.py``; ``pip install vtk``) on the same cells, where it
is installed: in a process of its own, raster's and VTK's runs taking turns
likewise there, with the mean difference of the two 8-bit images. Where VTK is
missing its section says why.

Then the instruction sets of the vertex stage, setup and the span loop: the same 1080p cells with the
run-time dispatch (AVX2, and AVX-512 for Phong's span loop, where the CPU has
them), with ``RASTER_SIMD=avx2`` where the CPU has AVX-512, and with
``RASTER_SIMD=baseline`` (SSE2, what the default build targets): a process
per set, the processes taking turns cell by cell (``BLOCK`` frames a turn
after an untimed one, the order rotating) for ``ISA_ROUNDS`` rounds; per
cell the median of each set's turns, and of the per-round ratios.

    python benches/bench_peers.py --out docs/peers.md [--threads 2] [--runs 7] [--native-lib PATH]
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import REPO, cpu_model, git_revision, key_light, load_average, mem_total, timed, timed_each, usable_cores  # noqa: E402

MODELS = REPO.parent / "shared" / "models"
MESHES = [
    ("sphere, 960", ("sphere", (32, 16))),
    ("sphere, 20,224", ("sphere", (128, 80))),
    ("sphere, 306,176", ("sphere", (512, 300))),
    ("Stanford bunny, 69,451", ("obj", "stanford-bunny.obj")),
    ("Armadillo, 345,944", ("obj", "armadillo.obj")),
]
CELLS = [((512, 512), "phong"), ((1920, 1080), "flat"), ((1920, 1080), "gouraud"), ((1920, 1080), "phong")]
# How many timed runs each renderer takes at its turn, after an untimed one:
# a frame drawn just after the other renderer's is not warm (`timed_each`).
BLOCK = 3
# Rounds of the instruction-set table: a turn of each set's process a cell each (`run_isa`).
ISA_ROUNDS = 9


def median_ms(fn: Callable[[], Any], warmup: int, runs: int) -> float:
    return statistics.median(timed(fn, warmup, runs))


def build(kind: str, arg: Any) -> Any:
    import raster

    if kind == "sphere":
        return raster.Mesh.uv_sphere(1.0, *arg)
    path = MODELS / arg
    return raster.Mesh.from_obj(path) if path.exists() else None


def cell_scene(mesh: Any, w: int, h: int) -> Any:
    """A cell's camera (the mesh fitted to a w x h frame) and scene (the mesh under `key_light`)."""
    import raster

    camera = raster.Camera.fit(mesh, aspect=w / h)
    scene = raster.Scene(lights=[key_light(camera)])
    scene.add(mesh)
    return camera, scene


def measure(threads: int, warmup: int, runs: int, peers: bool) -> Dict[str, Any]:
    """Every timing of this process: raster's cells, llvmpipe's, the floors."""
    import numpy as np
    import raster
    import raster.peers  # numpy only: moderngl is imported when llvmpipe starts

    gl, gl_why = None, None
    if peers:
        try:
            gl = raster.peers.llvmpipe(threads)
        except Exception as e:  # PeerUnavailable, or a broken Mesa install
            gl_why = str(e)
    out: Dict[str, Any] = {"rows": [], "gl": gl.describe() if gl else None, "gl_why": gl_why}
    for label, (kind, arg) in MESHES:
        mesh = build(kind, arg)
        row: Dict[str, Any] = {"mesh": label, "cells": []}
        if mesh is None:
            row["missing"] = f"{arg} not found in {MODELS}"
            out["rows"].append(row)
            continue
        for (w, h), shading in CELLS:
            camera, scene = cell_scene(mesh, w, h)
            cell = {"size": [w, h], "shading": shading}
            ours_fn = lambda: np.asarray(scene.render(camera, w, h, shading=shading, threads=threads))  # noqa: E731
            # Where raster culls the back faces no one can see (a closed mesh), llvmpipe culls them too.
            cull = raster.peers.hidden_back_faces_culled(scene, camera, w, h)
            cell["culled"] = cull
            if gl is None:
                cell["raster_ms"] = median_ms(ours_fn, warmup, runs)
            else:
                glscene = gl.scene(scene)
                # Taking turns, BLOCK warm runs at a time, so that the machine's drift falls on both alike.
                ours_t, gl_t = timed_each([ours_fn, lambda: glscene.render(camera, w, h, shading=shading, cull_back_faces=cull)], warmup, runs, BLOCK)
                cell["raster_ms"], cell["gl_ms"] = statistics.median(ours_t), statistics.median(gl_t)
                ours, theirs = scene.render(camera, w, h, shading=shading, threads=threads).rgb, glscene.render(camera, w, h, shading=shading, cull_back_faces=cull).rgb
                cell["max_levels_vs_gl"] = int(np.abs(ours.astype(int) - theirs.astype(int)).max())
                cell["within_one_vs_gl"] = float((np.abs(ours.astype(int) - theirs.astype(int)) <= 1).mean())
                glscene.release()
            if (w, h) == (1920, 1080) and shading == "phong":
                cell["setup_ms"] = median_ms(lambda: scene.render(camera, w, h, shading=shading, threads=threads, dry_run=True), warmup, runs)
                frame = scene.render(camera, w, h, shading=shading, threads=threads, depth=True)
                cell["covered"] = float(np.isfinite(frame.depth).mean())
                # The dry run sets up every triangle; a frame drops those the coarse depth hides.
                report = frame.report[0]
                cell["drawn"], cell["occluded"] = report["flat"] + report["gouraud"] + report["phong"], report["occluded"]
            row["cells"].append(cell)
        out["rows"].append(row)
    floors: Dict[str, Any] = {}
    empty = raster.Scene()
    cam = raster.Camera.perspective((0, 0, 4))
    for w, h in ((512, 512), (1920, 1080)):
        floors[f"clear_{w}x{h}_ms"] = median_ms(lambda: np.asarray(empty.render(cam, w, h, threads=threads)), warmup, runs)
        shading = raster._raster._time_shading_floor(w, h, (3.0, 3.0, 3.0), (0.0, 0.0, 4.0), threads=threads, repeats=warmup + runs)
        floors[f"shading_{w}x{h}_ms"] = 1e3 * statistics.median(shading[warmup:])
    # Full-screen Phong: a sphere filling the 1080p frame (the camera inside its bounding cone).
    sphere = raster.Mesh.uv_sphere(1.0, 32, 16)
    close = raster.Camera.perspective((0, 0, 1.6), fov=60.0)
    scene = raster.Scene(lights=[key_light(close)])
    scene.add(sphere)
    floors["fullscreen_phong_ms"] = median_ms(lambda: np.asarray(scene.render(close, 1920, 1080, shading="phong", threads=threads)), warmup, runs)
    floors["fullscreen_covered"] = float(np.isfinite(scene.render(close, 1920, 1080, depth=True, threads=threads).depth).mean())
    out["floors"] = floors
    return out


def isa_child(threads: int, warmup: int) -> None:
    """Serve turns of raster's 1080p cells (for the instruction-set table):
    the cells' keys as a JSON line, then for each key read from stdin one
    untimed frame and `BLOCK` timed, their median ms as a line."""
    import numpy as np

    cells: Dict[str, Callable[[], Any]] = {}
    for label, (kind, arg) in MESHES:
        mesh = build(kind, arg)
        if mesh is None:
            continue
        camera, scene = cell_scene(mesh, 1920, 1080)
        for shading in ("flat", "gouraud", "phong"):
            cells[f"{label}|{shading}"] = lambda c=camera, s=scene, m=shading: np.asarray(s.render(c, 1920, 1080, shading=m, threads=threads))
    for fn in cells.values():
        timed(fn, warmup, 0)
    print(json.dumps(list(cells)), flush=True)
    for key in sys.stdin:
        print(json.dumps(statistics.median(timed(cells[key.strip()], 1, BLOCK))), flush=True)


def vtk_child(threads: int, warmup: int, runs: int) -> Dict[str, Any]:
    """Every cell in raster and in VTK, their runs taking turns (VTK's GL
    context needs a process without moderngl's)."""
    import numpy as np
    import raster
    import raster.peers
    import vtk_peer

    try:
        modules = vtk_peer.load(threads)
    except vtk_peer.VtkUnavailable as e:
        return {"why": str(e)}
    out: Dict[str, Any] = {"version": vtk_peer.version(modules), "rows": []}
    for label, (kind, arg) in MESHES:
        mesh = build(kind, arg)
        if mesh is None:
            continue
        cells = []
        for (w, h), shading in CELLS:
            camera, scene = cell_scene(mesh, w, h)
            cull = raster.peers.hidden_back_faces_culled(scene, camera, w, h)
            vtk_fn = vtk_peer.frame_fn(modules, mesh, scene, raster.peers.mesh_material(mesh, None), camera, w, h, shading, cull)
            ours_fn = lambda: np.asarray(scene.render(camera, w, h, shading=shading, threads=threads))  # noqa: E731
            ours_t, vtk_t = timed_each([ours_fn, vtk_fn], warmup, runs, BLOCK)
            diff = np.abs(ours_fn().astype(int) - vtk_fn().astype(int))
            cells.append({"raster_ms": statistics.median(ours_t), "vtk_ms": statistics.median(vtk_t), "mean_levels": float(diff.mean()), "within_one": float((diff <= 1).mean())})
        out["rows"].append({"mesh": label, "cells": cells})
    return out


def run_vtk(threads: int, warmup: int, runs: int) -> Dict[str, Any]:
    """`vtk_child` in a fresh process; a failed one is reported, not raised."""
    cmd = [sys.executable, __file__, "--vtk-child", "--threads", str(threads), "--runs", str(runs), "--warmup", str(warmup)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or [f"exit status {done.returncode}"])[-1]
        return {"why": f"the VTK process failed: {last}"}
    return json.loads(done.stdout)


def run_isa(threads: int, warmup: int, sets: Dict[str, Any]) -> Dict[str, Dict[str, List[float]]]:
    """The 1080p cells in a fresh process per set of `sets` (name:
    (RASTER_SIMD or None, a build of the extension to load in place of the
    package's, e.g. target-cpu=native, or None)), the processes taking turns
    cell by cell, the order rotating, for `ISA_ROUNDS` rounds, so that the
    machine's drift falls on each alike (a process per set one after
    another, identical code took 0.88x to 1.32x the time). Per set and cell,
    each round's turn (ms)."""
    procs = {}
    for name, (simd, library) in sets.items():
        env = dict(os.environ)
        env.pop("RASTER_SIMD", None)
        if simd:
            env["RASTER_SIMD"] = simd
        if library is not None:
            import shutil
            import tempfile

            import raster

            root = Path(tempfile.mkdtemp(prefix="raster-native-"))
            shutil.copytree(Path(raster.__file__).parent, root / "raster", ignore=shutil.ignore_patterns("_raster*.so", "__pycache__"))
            shutil.copy(library, root / "raster" / Path(raster._raster.__file__).name)
            env["PYTHONPATH"] = str(root)
        cmd = [sys.executable, __file__, "--isa-child", "--threads", str(threads), "--warmup", str(warmup)]
        procs[name] = subprocess.Popen(cmd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def answer(name: str) -> Any:
        line = procs[name].stdout.readline()  # type: ignore[union-attr]
        if not line:
            raise RuntimeError(f"the instruction-set process for {name!r} ended (exit {procs[name].wait()})")
        return json.loads(line)

    keys = {name: answer(name) for name in procs}
    names = list(procs)
    turns: Dict[str, Dict[str, List[float]]] = {name: {key: [] for key in keys[names[0]]} for name in names}
    for r in range(ISA_ROUNDS):
        for key in keys[names[0]]:
            for name in names[r % len(names):] + names[: r % len(names)]:
                procs[name].stdin.write(key + "\n")  # type: ignore[union-attr]
                procs[name].stdin.flush()  # type: ignore[union-attr]
                turns[name][key].append(answer(name))
    for proc in procs.values():
        proc.stdin.close()  # type: ignore[union-attr]
        proc.wait()
    return turns


def report(args: argparse.Namespace, data: Dict[str, Any], vtk: Dict[str, Any], isa: Dict[str, Dict[str, List[float]]], started: str, load_before: str) -> str:
    import raster

    t = args.threads
    instruction_set = raster._raster._instruction_set()
    lines = [
        "# raster against llvmpipe, and against this machine's floors",
        "",
        f"Produced by `python benches/bench_peers.py --out {args.out} --threads {t} --runs {args.runs}` (module docstring: what each number is).",
        "",
        "## Machine and run",
        "",
        f"- CPU: {cpu_model()}; {usable_cores()} usable cores; memory {mem_total()}",
        f"- OS: {platform.platform()}; Python {platform.python_version()}",
        f"- raster: git {git_revision()}; instruction set `{instruction_set}` (run-time dispatch, isa.rs)",
        f"- llvmpipe: {data['gl'] or 'not measured: ' + str(data['gl_why'])}",
        f"- Threads: raster `threads={t}`, llvmpipe `LP_NUM_THREADS={t}`; median of {args.runs} warm runs after {args.warmup} warm-up(s), raster's and llvmpipe's taking turns, {BLOCK} at a time after an untimed one",
        f"- Started {started}; load average before {load_before}, after {load_average()}",
        "",
        "## Milliseconds per frame, and llvmpipe / raster (above 1: raster is faster; issue 6 asks for 3)",
        "",
        "| mesh (triangles) | " + " | ".join(f"{w}x{h} {s}" for (w, h), s in CELLS) + " |",
        "|---|" + "---:|" * len(CELLS),
    ]
    for row in data["rows"]:
        if "missing" in row:
            lines.append(f"| {row['mesh']} | " + " | ".join(["skipped: " + row["missing"]] + [""] * (len(CELLS) - 1)) + " |")
            continue
        cells = []
        for c in row["cells"]:
            text = f"{c['raster_ms']:.1f}"
            if "gl_ms" in c:
                text += f" vs {c['gl_ms']:.1f}: **{c['gl_ms'] / c['raster_ms']:.2f}x**"
            cells.append(text)
        lines.append(f"| {row['mesh']} | " + " | ".join(cells) + " |")
    closed = [row["mesh"] for row in data["rows"] if "missing" not in row and all(c["culled"] for c in row["cells"])]
    lines += [
        "",
        f"Closed meshes ({', '.join(closed) or 'none here'}): raster culls their back faces by itself, none being visible "
        "from outside (`render.rs`, `hidden_back_faces`), and llvmpipe is given GL's face culling for them, so both skip the same triangles.",
    ]
    if data["gl"]:
        lines += ["", "Agreement of the two 8-bit images, per cell (max level difference; share of channel values within 1 level):", ""]
        for row in data["rows"]:
            if "missing" not in row:
                lines.append(f"- {row['mesh']}: " + "; ".join(f"{w}x{h} {s}: {c['max_levels_vs_gl']}, {100 * c['within_one_vs_gl']:.2f}%" for c, ((w, h), s) in zip(row["cells"], CELLS)))
    f = data["floors"]
    lines += [
        "",
        "## Floors (same process)",
        "",
        "| what | 512x512 | 1920x1080 |",
        "|---|---:|---:|",
        f"| clear: `render` of an empty scene | {f['clear_512x512_ms']:.2f} | {f['clear_1920x1080_ms']:.2f} |",
        f"| full-screen shading pass, precomputed inputs | {f['shading_512x512_ms']:.2f} | {f['shading_1920x1080_ms']:.2f} |",
        "",
        f"- Full-screen Phong (a 960-triangle sphere covering {100 * f['fullscreen_covered']:.0f}% of the 1080p frame): "
        f"{f['fullscreen_phong_ms']:.2f} ms, **{f['fullscreen_phong_ms'] / f['shading_1920x1080_ms']:.2f}x** the shading floor (goal: at most 2x).",
    ]
    bunny = next((r for r in data["rows"] if r["mesh"].startswith("Stanford") and "missing" not in r), None)
    if bunny:
        c = bunny["cells"][3]
        bound = f["clear_1920x1080_ms"] + c["covered"] * f["shading_1920x1080_ms"] + c["setup_ms"]
        lines.append(
            f"- Bunny 1080p Phong: {c['raster_ms']:.2f} ms against clear {f['clear_1920x1080_ms']:.2f} + shading floor for its {100 * c['covered']:.1f}% covered "
            f"{c['covered'] * f['shading_1920x1080_ms']:.2f} + setup (`dry_run`) {c['setup_ms']:.2f} = {bound:.2f} ms: **{c['raster_ms'] / bound:.2f}x** (goal: at most 2x)."
        )
        if "occluded" in c:
            lines.append(
                f"  The dry run sets up all {c['drawn']:,} triangles that reach the screen; the frame's coarse depth "
                f"dropped {c['occluded']:,} of them as hidden before set-up, so its own setup is smaller than the bound's."
            )
    lines += ["", "## raster against VTK (ms per frame, raster vs VTK, and VTK / raster; a process of its own, the two taking turns likewise)", ""]
    if "why" in vtk:
        lines.append(f"VTK skipped: {vtk['why']}.")
    else:
        lines += [
            f"VTK {vtk['version']} (`vtk_peer.py`: a `vtkPolyDataMapper` with the mesh's vertex normals, one positional light, "
            f"off-screen through EGL on Mesa's llvmpipe, `LP_NUM_THREADS={t}`, no multisampling, readback into NumPy included).",
            "",
            "| mesh (triangles) | " + " | ".join(f"{w}x{h} {s}" for (w, h), s in CELLS) + " |",
            "|---|" + "---:|" * len(CELLS),
        ]
        for row in vtk["rows"]:
            lines.append(f"| {row['mesh']} | " + " | ".join(f"{c['raster_ms']:.1f} vs {c['vtk_ms']:.1f}: **{c['vtk_ms'] / c['raster_ms']:.2f}x**" for c in row["cells"]) + " |")
        lines += ["", "Difference of the two 8-bit images, per cell (mean level difference; share of channel values within 1 level). VTK lights by its own shaders, not SPEC.md's, and per fragment in Gouraud as in Phong:", ""]
        for row in vtk["rows"]:
            lines.append(f"- {row['mesh']}: " + "; ".join(f"{w}x{h} {s}: {c['mean_levels']:.2f}, {100 * c['within_one']:.2f}%" for c, ((w, h), s) in zip(row["cells"], CELLS)))
    lines += [
        "",
        f"## The instruction set of the vertex stage, setup and the span loop (1920x1080, ms: a process per set, taking turns cell by cell, {BLOCK} frames a turn; the median of {ISA_ROUNDS} turns, ratios the median of the per-round ratios)",
        "",
        f"| mesh | mode | run-time dispatch, the default (`{instruction_set}`) | SSE2 (`RASTER_SIMD=baseline`) | SSE2 / default |"
        + (" AVX2 (`RASTER_SIMD=avx2`) | AVX2 / default |" if "avx2" in isa else "")
        + (" `target-cpu=native` build | native / default |" if "native" in isa else ""),
        "|---|---|---:|---:|---:|" + ("---:|---:|" if "avx2" in isa else "") + ("---:|---:|" if "native" in isa else ""),
    ]
    for key, auto in isa["auto"].items():
        mesh, mode = key.split("|")

        def cell(name: str) -> str:
            ratio = statistics.median(b / a for a, b in zip(auto, isa[name][key]))
            return f" {statistics.median(isa[name][key]):.1f} | {ratio:.2f} |"

        more = "".join(cell(k) for k in ("avx2", "native") if k in isa)
        lines.append(f"| {mesh} | {mode} | {statistics.median(auto):.1f} |{cell('baseline')}{more}")
    if "native" in isa:
        lines += ["", f"The native build: `{args.native_lib_command}`, its `libraster.so` loaded in place of the package's extension."]
    return "\n".join(lines) + "\n"


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description="raster against llvmpipe and this machine's floors (issue 6)")
    p.add_argument("--out", default=str(REPO / "docs" / "peers.md"))
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--runs", type=int, default=7)
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--no-peers", action="store_true", help="leave llvmpipe and VTK out")
    p.add_argument("--native-lib", type=Path, help="also time this build of the extension (e.g. built with RUSTFLAGS='-C target-cpu=native')")
    p.add_argument("--native-lib-command", default="RUSTFLAGS='-C target-cpu=native' cargo build --release --lib --features python,pyo3/extension-module", help=argparse.SUPPRESS)
    p.add_argument("--isa-child", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--vtk-child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.isa_child:
        isa_child(args.threads, args.warmup)
        return 0
    if args.vtk_child:
        print(json.dumps(vtk_child(args.threads, args.warmup, args.runs)))
        return 0
    started, load_before = dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"), load_average()
    data = measure(args.threads, args.warmup, args.runs, not args.no_peers)
    vtk = run_vtk(args.threads, args.warmup, args.runs) if not args.no_peers else {"why": "--no-peers"}
    import raster

    sets: Dict[str, Any] = {"auto": (None, None), "baseline": ("baseline", None)}
    if raster._raster._instruction_set() == "avx512":
        sets["avx2"] = ("avx2", None)
    if args.native_lib:
        sets["native"] = (None, args.native_lib)
    isa = run_isa(args.threads, args.warmup, sets)
    text = report(args, data, vtk, isa, started, load_before)
    Path(args.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
