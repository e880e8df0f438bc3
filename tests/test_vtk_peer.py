"""benches/vtk_peer.py, VTK as issue 6's second peer: a clear error where VTK
is missing, and where it is installed, its frames of raster's scene against
raster's (in a subprocess: VTK makes its own GL context current, which the
llvmpipe tests' moderngl context in this process does not expect)."""

from __future__ import annotations

import builtins
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

BENCHES = Path(__file__).resolve().parents[1] / "benches"
sys.path.insert(0, str(BENCHES))
import vtk_peer  # noqa: E402


def test_missing_vtk_is_a_clear_error(monkeypatch):
    real_import = builtins.__import__

    def no_vtk(name, *args, **kwargs):
        if name.startswith("vtkmodules"):
            raise ImportError("No module named 'vtkmodules'")
        return real_import(name, *args, **kwargs)

    # load() sets these for the process it runs in; put them back after.
    monkeypatch.setenv("LP_NUM_THREADS", os.environ.get("LP_NUM_THREADS", "1"))
    monkeypatch.setenv("VTK_DEFAULT_OPENGL_WINDOW", os.environ.get("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow"))
    monkeypatch.setattr(builtins, "__import__", no_vtk)
    with pytest.raises(vtk_peer.VtkUnavailable, match="VTK is not installed"):
        vtk_peer.load(threads=1)


CHILD = """
import json, sys
import numpy as np
import raster, raster.peers
import vtk_peer

modules = vtk_peer.load(1)
mesh = raster.Mesh.uv_sphere(1.0, 24, 12)
w, h = 160, 120
camera = raster.Camera.fit(mesh, aspect=w / h)
scene = raster.Scene(lights=[raster.PointLight((2.0, 3.0, 4.0))], ambient=0.15)
scene.add(mesh)
background = np.array([round(255 * c) for c in scene.background])
out = {}
for shading in ("flat", "gouraud", "phong"):
    theirs = vtk_peer.frame_fn(modules, mesh, scene, raster.peers.mesh_material(mesh, None), camera, w, h, shading, True)()
    ours = scene.render(camera, w, h, shading=shading, threads=1).rgb
    covered = [(np.abs(img.astype(int) - background).sum(-1) > 0) for img in (ours, theirs)]
    both = covered[0] & covered[1]
    out[shading] = {
        "shape": list(theirs.shape),
        "covered": int(covered[0].sum()),
        "coverage_differs": int((covered[0] != covered[1]).sum()),
        "mean_levels": float(np.abs(ours.astype(int) - theirs.astype(int))[both].mean()),
    }
print(json.dumps(out))
"""


@pytest.mark.skipif(importlib.util.find_spec("vtkmodules") is None, reason="VTK is not installed here (pip install vtk)")
def test_vtk_draws_the_pixels_raster_draws():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(BENCHES)] + sys.path))
    done = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=300)
    if done.returncode != 0 and "EGL" in done.stderr:
        pytest.skip(f"VTK cannot open an off-screen window here: {done.stderr.strip().splitlines()[-1]}")
    assert done.returncode == 0, done.stderr
    for shading, r in json.loads(done.stdout.strip().splitlines()[-1]).items():
        assert r["shape"] == [120, 160, 3], shading
        # The same camera and mesh: the silhouettes agree but for pixels whose
        # centres lie within rounding of an edge (two rasterisers' snapping):
        # at most 2% of the ~9,900 covered pixels (VTK 9.7: none). VTK lights
        # with its own shaders, and per fragment in Gouraud as in Phong, so on
        # this coarse sphere its images are 2.3 to 2.9 levels from raster's on
        # average (0.2 to 1.3 on issue 6's finer meshes). Under 6: a light or
        # material handed over wrongly is further off (the first version,
        # which added the material's ambient colour unscaled, was 25 levels).
        assert r["covered"] > 5000, (shading, r)
        assert r["coverage_differs"] <= 0.02 * r["covered"], (shading, r)
        assert r["mean_levels"] < 6.0, (shading, r)
