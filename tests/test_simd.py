"""The vertex stage, triangle setup and the span loop run AVX2 code where the CPU has it and SSE2 code otherwise,
and Phong's span loop AVX-512 code where the CPU has that (``RASTER_SIMD=baseline`` forces SSE2,
``RASTER_SIMD=avx2`` goes no higher than AVX2); nothing is fused, so all must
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


def run(script: str, simd: str | None) -> str:
    env = {k: v for k, v in os.environ.items() if k != "RASTER_SIMD"}
    if simd:
        env["RASTER_SIMD"] = simd
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True, timeout=120)
    return done.stdout.strip()


def digest(simd: str | None) -> str:
    return run(SCRIPT, simd)


def instruction_set(simd: str | None) -> str:
    return run("import raster; print(raster._raster._instruction_set())", simd)


def test_every_instruction_set_draws_the_same_bits():
    # Tolerance 0: colour, linear colour and depth, every mode, both lobes.
    # (Where the CPU lacks a set, its run takes a lower one and agrees trivially.)
    best = digest(None)
    assert best == digest("avx2")
    assert best == digest("baseline")


def test_raster_simd_caps_the_instruction_set():
    assert instruction_set("baseline") == "baseline"
    assert instruction_set("avx2") in ("baseline", "avx2")
    best = instruction_set(None)
    assert best in ("baseline", "avx2", "avx512")
    # No cap, or one at or above the CPU's best, changes nothing.
    assert instruction_set("avx512") == best
