"""The wheel as a user gets it: built with maturin, installed into a fresh
virtual environment with nothing from this checkout, and run. Slow (a
build and a venv): it runs in CI (CI=true, as CI services set it) or with
RASTER_WHEEL_TEST=1, and is skipped otherwise.

Where `pip install .` has just built the package from this checkout (as in
`.ci/run`), the wheel reuses that release build; otherwise it is a release
build of its own, about 20 minutes on a 2-core machine."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(
    os.environ.get("CI", "").lower() != "true" and os.environ.get("RASTER_WHEEL_TEST") != "1",
    reason="builds and installs the wheel (minutes): set RASTER_WHEEL_TEST=1, or CI=true",
)


def check(*cmd: str, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    r = subprocess.run(list(cmd), cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


def test_the_wheel_installs_into_a_fresh_venv_and_runs_the_demo(tmp_path, png):
    start = time.monotonic()
    maturin = shutil.which("maturin")
    build = [maturin] if maturin else [sys.executable, "-m", "maturin"]
    # The interpreter and options `pip install .` gave maturin (its PEP 517
    # build), so that Cargo finds that release build up to date instead of
    # building it again (pyo3's build script reruns when the interpreter's
    # path changes, and the crate after it).
    check(*build, "build", "--release", "-i", sys.executable, "--compatibility", "off", "--out", str(tmp_path / "dist"), cwd=ROOT, timeout=1800)
    (wheel,) = (tmp_path / "dist").glob("raster-*.whl")
    venv = tmp_path / "venv"
    check(sys.executable, "-m", "venv", str(venv))
    bin_dir = venv / ("Scripts" if os.name == "nt" else "bin")
    pip = [str(bin_dir / "python"), "-m", "pip", "install", "-q", "--disable-pip-version-check"]
    # NumPy from the index, at the running environment's version; the wheel itself with no index at all.
    check(*pip, f"numpy=={np.__version__}")
    check(*pip, "--no-index", str(wheel))
    out = tmp_path / "demo.png"
    # Run outside the checkout, so that nothing here can be imported instead of the installed package.
    check(str(bin_dir / "raster"), "demo", "-o", str(out), "--size", "64x48", cwd=tmp_path)
    assert png.size(out) == (3 * 64, 48)
    r = check(str(bin_dir / "python"), "-c", "import raster, sys; print(raster.__file__)", cwd=tmp_path)
    assert str(venv) in r.stdout
    print(f"wheel check: {time.monotonic() - start:.0f} s")
