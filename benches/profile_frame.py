"""Render one mesh N times, for a profiler to count (docs/profile.md):
issue 6's scenes (``bench_peers.py``'s light and framing) at 1920x1080.

    python benches/profile_frame.py MESH MODE THREADS N [--dry]

MESH is ``bunny`` or ``armadillo`` (from ``../shared/models``), ``sphere``
(the 306,176-triangle UV sphere), ``sphere960`` (the 960-triangle one,
whose large triangles make the frame mostly span steps) or ``sphereN,M``
(``Mesh.uv_sphere(1.0, N, M)``: ``sphere128,80`` is issue 6's 20,224-triangle
one); MODE a shading mode; ``--dry`` sets up
the triangles and draws nothing. Prints the median time, which under a
profiler means nothing: count instructions instead, as docs/profile.md does,
``(I(3 renders) - I(1 render)) / 2`` inside ``render``:

    valgrind --tool=callgrind --toggle-collect='raster::render::render_in_pool*' \\
        python benches/profile_frame.py bunny phong 1 3
"""

from __future__ import annotations

import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import REPO, key_light, timed  # noqa: E402

MODELS = REPO.parent / "shared" / "models"


def main() -> None:
    import numpy as np
    import raster

    name, shading, threads, n = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    dry = "--dry" in sys.argv[5:]
    if name == "sphere":
        mesh = raster.Mesh.uv_sphere(1.0, 512, 300)
    elif name == "sphere960":
        mesh = raster.Mesh.uv_sphere(1.0, 32, 16)
    elif name.startswith("sphere"):
        segments, rings = (int(n) for n in name[len("sphere"):].split(","))
        mesh = raster.Mesh.uv_sphere(1.0, segments, rings)
    else:
        path = MODELS / {"bunny": "stanford-bunny.obj", "armadillo": "armadillo.obj"}[name]
        if not path.exists():
            sys.exit(f"{path} not found")
        mesh = raster.Mesh.from_obj(path)
    w, h = 1920, 1080
    camera = raster.Camera.fit(mesh, aspect=w / h)
    scene = raster.Scene(lights=[key_light(camera)])
    scene.add(mesh)
    times = timed(lambda: np.asarray(scene.render(camera, w, h, shading=shading, threads=threads, dry_run=dry)), 0, n)
    print(f"{name} {shading} threads={threads}{' dry run' if dry else ''}: median {statistics.median(times):.1f} ms of {n}")


if __name__ == "__main__":
    main()
