"""The vertex stage, triangle setup and the span loop run AVX2 code where the CPU has it and SSE2 code otherwise
(``RASTER_SIMD=baseline`` forces the latter); nothing is fused, so both must
draw the same image bit for bit. Each variant renders in a fresh process
(the choice is read once per process)."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys

SCRIPT = r"""
import hashlib, sys
import numpy as np
import raster
mesh = raster.Mesh.torus(1.0, 0.4, 40, 20)
cam = raster.Camera.fit(mesh, aspect=1.5)
scene = raster.Scene(lights=[raster.PointLight((2, 3, 4)), raster.SpotLight((0, 3, 0), (0, -1, 0), inner=30, outer=60, falloff=2)])
scene.add(mesh, raster.Material(kd=(0.7, 0.5, 0.3), ks=0.6, shininess=57.0))
h = hashlib.sha256()
for shading in ("flat", "gouraud", "phong", "auto"):
    for specular in ("blinn", "phong"):
        f = scene.render(cam, 150, 100, shading=shading, specular=specular, linear=True, depth=True)
        for a in (f.rgb, f.linear, f.depth):
            h.update(np.ascontiguousarray(a).tobytes())
print(h.hexdigest())
"""


def digest(simd: str | None) -> str:
    env = {k: v for k, v in os.environ.items() if k != "RASTER_SIMD"}
    if simd:
        env["RASTER_SIMD"] = simd
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, check=True, timeout=120)
    return done.stdout.strip()


def test_avx2_and_sse2_span_loops_draw_the_same_bits():
    # Tolerance 0: colour, linear colour and depth, every mode, both lobes.
    # (On a CPU without AVX2 both runs take the SSE2 path and agree trivially.)
    assert digest(None) == digest("baseline")
