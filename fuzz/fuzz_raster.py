"""Fuzz the OBJ path and the array path with hypothesis (not run in CI).

    pip install hypothesis && python fuzz/fuzz_raster.py --minutes 3

Each generated input must either load and render to finite outputs, or fail
with one of the documented exceptions (ObjError, ValueError, TypeError,
FileNotFoundError); anything else (a crash, a panic surfacing as
BaseException, a NaN pixel) is a failure, and hypothesis prints the shrunk
input. Commit such an input as a regression test in tests/test_stability.py.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import raster

SLICE = 200
ALLOWED = (raster.ObjError, ValueError, TypeError, FileNotFoundError)

number = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.sampled_from(["nan", "inf", "-inf", "1e30", "1e39", "-0", "0x1p3", "1e-45", "abc", ""]),
)
index = st.one_of(st.integers(-12, 12), st.sampled_from(["0", "-0", "a", "1/", "1//2", "1/2/3/4", "99999999999999999999"]))
line = st.one_of(
    st.tuples(st.just("v"), st.lists(number, min_size=0, max_size=7)).map(lambda t: " ".join([t[0], *map(str, t[1])])),
    st.tuples(st.just("f"), st.lists(index, min_size=0, max_size=8)).map(lambda t: " ".join([t[0], *map(str, t[1])])),
    st.sampled_from(["vn 0 0 1", "vt 0 0", "usemtl m", "mtllib ../x.mtl", "mtllib m.mtl", "g a", "o b", "s 1", "# c", "l 1 2", "p 1", ""]),
    st.text(max_size=20),
)
newline = st.sampled_from(["\n", "\r\n", "\r"])


def check_frame(scene: raster.Scene, mesh: raster.Mesh) -> None:
    camera = raster.Camera.fit(mesh)
    frame = scene.render(camera, 24, 16, linear=True, depth=True)
    assert not np.isnan(frame.linear).any(), "NaN in linear output"
    assert not np.isnan(frame.depth).any(), "NaN in depth output"


@given(lines=st.lists(line, max_size=30), nl=newline, bom=st.booleans(), mtl=st.binary(max_size=64))
def fuzz_obj(lines: list[str], nl: str, bom: bool, mtl: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "f.obj"
        path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + nl.join(lines).encode("utf-8", "surrogatepass"))
        (Path(d) / "m.mtl").write_bytes(mtl)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                mesh = raster.Mesh.from_obj(path)
        except ALLOWED:
            return
        scene = raster.Scene(lights=[raster.PointLight((1, 2, 3))])
        scene.add(mesh)
        try:
            check_frame(scene, mesh)
        except ALLOWED:
            pass


coord = st.one_of(st.floats(-1e20, 1e20), st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e30]))


@given(
    positions=st.lists(st.tuples(coord, coord, coord), min_size=0, max_size=12),
    indices=st.lists(st.tuples(st.integers(-2, 14), st.integers(-2, 14), st.integers(-2, 14)), min_size=0, max_size=12),
    normals=st.one_of(st.none(), st.lists(st.tuples(coord, coord, coord), min_size=0, max_size=12)),
    shading=st.sampled_from(["flat", "gouraud", "phong"]),
    two_sided=st.booleans(),
)
def fuzz_arrays(positions, indices, normals, shading, two_sided) -> None:
    try:
        mesh = raster.Mesh(np.array(positions, dtype=np.float64).reshape(-1, 3), np.array(indices).reshape(-1, 3), None if normals is None else np.array(normals).reshape(-1, 3))
        scene = raster.Scene(lights=[raster.SpotLight((0, 0, 3), (0, 0, -1), 10, 60), raster.DirectionalLight((0, -1, 0))])
        scene.add(mesh, raster.Material(shininess=500))
        camera = raster.Camera.fit(mesh)
        frame = scene.render(camera, 20, 20, shading=shading, two_sided=two_sided, linear=True, depth=True)
    except ALLOWED:
        return
    assert not np.isnan(frame.linear).any() and not np.isnan(frame.depth).any()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--minutes", type=float, default=3.0, help="time for each of the two targets")
    args = p.parse_args()
    for target in (fuzz_obj, fuzz_arrays):
        deadline = time.monotonic() + 60 * args.minutes
        runs = 0
        # Slices of SLICE examples, each from a fresh random seed, until the deadline.
        run = settings(max_examples=SLICE, deadline=None, suppress_health_check=list(HealthCheck), database=None)(target)
        while time.monotonic() < deadline:
            run()
            runs += SLICE
        print(f"{target.__name__}: {runs} examples, no failure")


if __name__ == "__main__":
    main()
