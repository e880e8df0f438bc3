"""raster.bench and its ground truth, raster.analytic: the exact surfaces
against hand-computed pixels, the error metrics on synthetic images, the
analysis helpers, the writers, and ``raster bench --quick`` end to end.
No timing is asserted anywhere."""

from __future__ import annotations

import csv
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import raster
from raster import analytic, bench

# ----------------------------------------------------------- hand lighting


def hand_colour(P, N, eye, light, kd, ks, p, ambient, att, model):
    """SPEC.md's total colour for one grey material (ka = kd), one white point
    light and the local viewer, written out term by term in plain floats."""
    P, N, eye, light = (np.asarray(v, dtype=float) for v in (P, N, eye, light))
    d = float(np.linalg.norm(light - P))
    L = (light - P) / d
    V = (eye - P) / np.linalg.norm(eye - P)
    n_dot_l = float(N @ L)
    if model == "blinn":
        H = (V + L) / np.linalg.norm(V + L)
        s = max(float(N @ H), 0.0) ** p
    else:
        R = 2 * n_dot_l * N - L
        s = max(float(R @ V), 0.0) ** p
    A = 1.0 / (att[0] + att[1] * d + att[2] * d * d)
    return kd * ambient + A * (kd * max(n_dot_l, 0.0) + (ks * s if n_dot_l > 0 else 0.0))


def grey_scene(mesh, light, kd=0.5, ks=0.375, p=10.0, ambient=0.25, att=(1.0, 0.125, 0.0)):
    """Material and light values that float32 holds exactly (raster stores them as float32)."""
    scene = raster.Scene(lights=[raster.PointLight(light, attenuation=att)], ambient=ambient)
    scene.add(mesh, raster.Material(kd=kd, ks=ks, shininess=p))
    return scene


# ------------------------------------------------------------ the truth


@pytest.mark.parametrize("model", ["blinn", "phong"])
def test_sphere_truth_at_the_centre_pixel(model):
    """33 x 33 pixels from (0, 0, 5): the centre pixel's ray runs down -z and meets
    the unit sphere at P = N = (0, 0, 1). With the light at (0, 3, 4):
    L = (0, 1, 1)/sqrt(2), so N.L = cos 45; V = +z, so Blinn's N.H = cos 22.5 and
    Phong's R.V = cos 45; d = sqrt(18). The colour is exact to 1e-12
    (float64 throughout). A corner pixel's ray misses (NaN)."""
    camera = raster.Camera.perspective((0.0, 0.0, 5.0), fov=40.0)
    origin, direction = analytic.rays(camera, 33, 33)
    points = analytic.hit_unit_sphere(origin, direction)
    assert np.allclose(points[16, 16], (0.0, 0.0, 1.0), atol=1e-15)
    assert np.isnan(points[0, 0]).all()
    kd, ks, p, ambient, c, l = 0.5, 0.375, 10.0, 0.25, 1.0, 0.125
    image = analytic.exact_image(grey_scene(raster.Mesh.uv_sphere(), (0.0, 3.0, 4.0)), camera, 33, 33, points, points, model)
    cos_spec = math.cos(math.radians(22.5)) if model == "blinn" else math.cos(math.radians(45))
    expected = kd * ambient + (kd * math.cos(math.radians(45)) + ks * cos_spec**p) / (c + l * math.sqrt(18.0))
    assert abs(image[16, 16, 0] - expected) < 1e-12
    assert np.isnan(image[0, 0]).all()


def test_torus_truth_from_the_side():
    """From (0, 0, 5) the centre ray meets the torus (R = 1, r = 0.4) on its outer
    equator, P = (0, 0, 1.4), N = +z; lit there as SPEC.md says (hand formula)."""
    camera = raster.Camera.perspective((0.0, 0.0, 5.0), fov=40.0)
    origin, direction = analytic.rays(camera, 33, 33)
    points = analytic.hit_torus(origin, direction, 1.0, 0.4)
    normals = analytic.torus_normal(points, 1.0)
    assert np.allclose(points[16, 16], (0.0, 0.0, 1.4), atol=1e-9)
    assert np.allclose(normals[16, 16], (0.0, 0.0, 1.0), atol=1e-9)
    scene = grey_scene(raster.Mesh.torus(1.0, 0.4), (0.0, 3.0, 4.0))
    image = analytic.exact_image(scene, camera, 33, 33, points, normals, "phong")
    expected = hand_colour((0, 0, 1.4), (0, 0, 1), (0, 0, 5), (0, 3, 4), 0.5, 0.375, 10.0, 0.25, (1.0, 0.125, 0.0), "phong")
    assert abs(image[16, 16, 0] - expected) < 1e-9


def test_torus_truth_from_above():
    """An orthographic camera looking straight down, 41 x 41 pixels of 0.1 units:
    pixel column 20 + k sees x = 0.1 k. The ray at x = 1.2 meets the tube at
    y = sqrt(0.4^2 - 0.2^2) with N = (0.5, sqrt(3)/2, 0); the one at x = 1.0 its
    top, y = 0.4, N = +y; the one at x = 0 falls through the hole (NaN), and so
    does the one at x = 1.5, outside. To 1e-9 (the marching tolerance is 1e-10)."""
    camera = raster.Camera.orthographic((0.0, 5.0, 0.0), up=(0.0, 0.0, -1.0), height=4.1)
    origin, direction = analytic.rays(camera, 41, 41)
    points = analytic.hit_torus(origin, direction, 1.0, 0.4)
    normals = analytic.torus_normal(points, 1.0)
    assert np.allclose(points[20, 32], (1.2, math.sqrt(0.12), 0.0), atol=1e-9)
    assert np.allclose(normals[20, 32], (0.5, math.sqrt(3) / 2, 0.0), atol=1e-9)
    assert np.allclose(points[20, 30], (1.0, 0.4, 0.0), atol=1e-9)
    assert np.isnan(points[20, 20]).all() and np.isnan(points[20, 35]).all()


def quartic_first_root(o, d, R, r):
    """The smallest positive real root of |o + t d| on the torus, by the quartic
    ``(|p|^2 + R^2 - r^2)^2 = 4 R^2 (x^2 + z^2)`` and np.roots (None: a miss)."""
    a, b = o @ d, o @ o + R * R - r * r
    coeffs = [
        1.0,
        4 * a,
        4 * a * a + 2 * b - 4 * R * R * (d[0] ** 2 + d[2] ** 2),
        4 * a * b - 8 * R * R * (o[0] * d[0] + o[2] * d[2]),
        b * b - 4 * R * R * (o[0] ** 2 + o[2] ** 2),
    ]
    roots = np.roots(coeffs)
    real = roots[(np.abs(roots.imag) < 1e-7) & (roots.real > 0)].real
    return real.min() if len(real) else None


def test_torus_marching_finds_the_quartics_first_root():
    """300 random pixel rays of a perspective view: sphere tracing hits exactly
    where np.roots finds the quartic's first positive root (to 1e-7), and misses
    exactly where it has none. Rays within 1e-5 of a tangency (a double root,
    where either answer is right) are not judged."""
    camera = raster.Camera.perspective((0.3, 2.0, 3.5), fov=45.0)
    origin, direction = analytic.rays(camera, 200, 200)
    points = analytic.hit_torus(origin, direction, 1.0, 0.4).reshape(-1, 3)
    o = np.broadcast_to(origin, direction.shape).reshape(-1, 3)
    d = direction.reshape(-1, 3)
    rng = np.random.default_rng(5)
    pick = rng.choice(len(d), 300, replace=False)
    hits = 0
    for i in pick:
        t = quartic_first_root(o[i], d[i], 1.0, 0.4)
        if t is None:
            grazing = np.nanmin(np.abs(analytic.torus_distance(o[i] + np.linspace(0, 10, 20001)[:, None] * d[i], 1.0, 0.4))) < 1e-5
            assert grazing or np.isnan(points[i]).all(), f"ray {i} has no root but was hit"
        else:
            hits += 1
            assert np.abs(points[i] - (o[i] + t * d[i])).max() < 1e-7, f"ray {i}"
    assert hits > 50


# ----------------------------------------------------------- the metrics


def synthetic_pair():
    """A 10 x 10 truth of 100.2 levels with its top row a miss (NaN), and a render
    equal to it but 3 levels too bright in the red channel of 9 pixels, 1.5 levels
    in green of one of them; the render does not cover (2, 2) and covers the
    top row, which the truth misses."""
    truth = np.full((10, 10, 3), 100.2 / 255)
    truth[0] = np.nan
    linear = np.full((10, 10, 3), 100.2 / 255, dtype=np.float32)
    linear[5, 1:10, 0] += 3 / 255
    linear[5, 9, 1] += 1.5 / 255
    covered = np.ones((10, 10), dtype=bool)
    covered[2, 2] = False
    rgb = raster.reference.quantise(linear.astype(np.float64))
    return linear, rgb, covered, truth


def test_error_stats_on_a_synthetic_image():
    """89 pixels covered by both (100 - 10 missed by the truth - 1 uncovered):
    9 of them 3 levels off (the largest channel), the rest 0, so the mean is
    27/89, the max 3 and the 99th percentile 3 (float32 rounding: to 1e-4).
    8-bit: 100.2 levels round to 100, 103.2 to 103: 3 levels. Coverage: 10 pixels
    the render covers and the truth does not, 1 the other way. The peak
    deficit is the truth's peak minus the render's: -3 levels."""
    linear, rgb, covered, truth = synthetic_pair()
    e = bench.error_stats(linear, rgb, covered, truth)
    assert e.covered_both == 89 and e.render_only == 10 and e.truth_only == 1
    assert e.mean == pytest.approx(27 / 89, abs=1e-4)
    assert e.max == pytest.approx(3.0, abs=1e-4)
    assert e.p99 == pytest.approx(3.0, abs=1e-4)
    assert e.max8 == 3 and e.mean8 == pytest.approx(27 / 89)
    assert e.peak_truth == pytest.approx(100.2)
    assert e.peak_deficit == pytest.approx(-3.0, abs=1e-4)


def test_error_stats_with_nothing_in_common():
    linear, rgb, _, truth = synthetic_pair()
    e = bench.error_stats(linear, rgb, np.zeros((10, 10), dtype=bool), truth)
    assert e.covered_both == 0 and math.isnan(e.mean) and e.truth_only == 90


def test_pixel_error_takes_the_largest_channel():
    a = np.array([[0.1, 0.5, 0.9]])
    b = np.array([[0.1 + 2 / 255, 0.5 - 5 / 255, 0.9]])
    assert bench.pixel_error(a, b)[0] == pytest.approx(5.0)


# ------------------------------------------------------------ the analysis


def test_pareto_front():
    """Smaller is better in both; ties in one coordinate lose to the better other;
    NaN is never on the front."""
    x = [1.0, 2.0, 3.0, 2.0, 5.0, 0.5, 4.0, float("nan")]
    y = [9.0, 4.0, 5.0, 4.5, 1.0, 9.0, 1.0, 0.0]
    assert bench.pareto_front(x, y) == [5, 1, 6]
    assert bench.pareto_front([], []) == []


def test_loglog_slope():
    x = np.array([10.0, 100.0, 1000.0, 1e4])
    assert bench.loglog_slope(x, 3 * x**1.5) == pytest.approx(1.5)
    assert math.isnan(bench.loglog_slope([10.0], [1.0]))


def test_edge_jumps_of_a_step_and_a_kink():
    """Between pixels 4 and 5 of a row: a step of 7 is a value jump of 7 and no slope
    jump; a kink from slope 1 to slope 3 (continuous) is a slope jump of 2 and a
    value jump of 0 beyond the slopes' mean (the step 2 = (1 + 3) / 2)."""
    ids = np.array([[0, 0, 0, 0, 0, 1, 1, 1, 1, 1]])
    rows, xs = bench.edge_crossings(ids)
    assert list(rows) == [0] and list(xs) == [4]
    step = np.array([[1.0] * 5 + [8.0] * 5])
    value, slope = bench.edge_jumps(step, rows, xs)
    assert value[0] == pytest.approx(7.0) and slope[0] == pytest.approx(0.0)
    x = np.arange(10.0)
    kink = np.where(x <= 4.5, x, 4.5 + 3 * (x - 4.5))[None, :]
    value, slope = bench.edge_jumps(kink, rows, xs)
    assert value[0] == pytest.approx(0.0) and slope[0] == pytest.approx(2.0)


def test_edge_crossings_need_two_pixels_each_side_and_coverage():
    ids = np.array([[0, 0, 1, 2, 2, 2, -1, -1, 3, 3]])
    rows, xs = bench.edge_crossings(ids)
    assert list(xs) == []  # 0|1 has one pixel of 1, 1|2 one of 1, 2|-1 and -1|3 touch empty pixels


def ladder_row(shading, triangles, ms, err, size=(8, 8)):
    return bench.Row("ladder", "s", "raster", shading, "blinn", "m", triangles, size[0], size[1], runs=5, ms_median=ms, ms_fastest=ms, ms_slowest=ms, err_mean=err)


def test_duels_and_crossover_sentence():
    """Phong at 100 triangles takes 1.5 ms for error 4: the best Gouraud within
    1.5 ms is the 100-triangle level (1 ms, error 8): Phong wins. Phong at 1,000
    takes 4 ms for 0.5; within 4 ms Gouraud reaches 3 (1,000 triangles, 2 ms):
    Phong wins again. Phong at 10,000 takes 20 ms for 0.2; Gouraud at 10,000 takes
    5 ms for 0.1: Gouraud wins, from 10,000 Gouraud triangles on."""
    rows = [
        ladder_row("phong", 100, 1.5, 4.0),
        ladder_row("phong", 1000, 4.0, 0.5),
        ladder_row("phong", 10000, 20.0, 0.2),
        ladder_row("gouraud", 100, 1.0, 8.0),
        ladder_row("gouraud", 1000, 2.0, 3.0),
        ladder_row("gouraud", 10000, 5.0, 0.1),
    ]
    table = bench.duels(rows, "blinn", "err_mean")
    assert [(d.phong_triangles, d.gouraud_triangles, d.gouraud_wins) for d in table] == [(100, 100, False), (1000, 1000, False), (10000, 10000, True)]
    assert table[2].ratio == pytest.approx(0.5)
    sentence = bench.crossover_sentence(rows, "s", (8, 8), "blinn", "err_mean")
    assert "from 10,000 Gouraud triangles on" in sentence and "Phong is more accurate at its 100, 1,000-triangle levels" in sentence
    slow = [ladder_row("phong", 100, 1.0, 4.0), ladder_row("gouraud", 100, 2.0, 1.0)]
    assert bench.duels(slow, "blinn", "err_mean")[0].gouraud_triangles is None
    assert "never" in bench.crossover_sentence(slow, "s", (8, 8), "blinn", "err_mean")


# ------------------------------------------------------------- the writers


def test_csv_round_trip(tmp_path):
    rows = [ladder_row("phong", 100, 1.25, 4.0), bench.Row("mach", "s", "exact", "truth", "blinn", "m", 10, 8, 8, crossings=3, value_jump_max=0.5)]
    path = tmp_path / "b.csv"
    bench.write_csv(rows, path)
    with open(path, newline="") as f:
        records = list(csv.DictReader(f))
    assert records[0]["method"] == "phong/blinn" and records[0]["pixels"] == "64"
    assert records[0]["ms_median"] == "1.25" and records[0]["value_jump_max"] == ""
    back = bench.read_csv(path)
    assert back == rows


def test_markdown_table():
    text = bench.markdown_table(["name", "ms"], [["flat", "1.5 (1.0-2.0)"], ["phong", "12.0"]])
    assert text.splitlines() == ["| name | ms |", "|---|---:|", "| flat | 1.5 (1.0-2.0) |", "| phong | 12.0 |"]


def test_write_markdown_names_what_was_left_out(tmp_path):
    rows = [ladder_row("phong", 100, 1.5, 4.0, (128, 128)), ladder_row("gouraud", 100, 1.0, 8.0, (128, 128))]
    for r in rows:
        r.scene = "sphere p=100"
    path = tmp_path / "b.md"
    bench.write_markdown(rows, bench.QUICK, {"machine": "test"}, ["Mesa llvmpipe skipped: testing"], path)
    text = path.read_text()
    assert "## Left out, and why" in text and "Mesa llvmpipe skipped: testing" in text
    assert "- machine: test" in text
    assert "### sphere p=100, 128x128" in text and "| raster | gouraud/blinn | 100 | 1.0 (1.0-1.0) | 8.000 |" in text
    assert "128x128, sphere p=100, blinn specular: Gouraud never beats Phong at equal time" in text


# ------------------------------------------------------------- end to end


def run_bench(args, tmp_path, env=None):
    return subprocess.run(
        [sys.executable, "-m", "raster", "bench", "--quick", "-o", str(tmp_path), *args],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, **(env or {})},
    )


def test_quick_bench_end_to_end(tmp_path):
    """``raster bench --quick`` writes the CSV (every method, both scenes, the
    pixel sweep and the Mach bands), the Markdown and, with matplotlib, the
    chart; the progress goes to stderr, a line per step."""
    done = run_bench([], tmp_path)
    assert done.returncode == 0, done.stderr
    rows = bench.read_csv(tmp_path / "bench.csv")
    ladder = [r for r in rows if r.study == "ladder" and r.renderer == "raster"]
    assert {r.method for r in ladder} == {f"{s}/{p}" for s, p in bench.METHODS}
    assert {r.scene for r in ladder} == {"sphere p=100", "torus p=100"}
    measured = [r for r in ladder if r.err_mean is not None]
    assert measured and all(r.err_mean >= 0 and r.covered_both > 0 for r in measured)
    assert {r.study for r in rows} == {"ladder", "pixels", "mach", "refraction", "antialiasing"}
    aa = {r.shading: r for r in rows if r.study == "antialiasing"}
    assert set(aa) == {f"samples={n}" for n in bench.AA_SAMPLES}
    # More sub-samples, less edge error (even on the quick run's coarse sphere), and more time.
    assert aa["samples=16"].err_mean < aa["samples=4"].err_mean < aa["samples=1"].err_mean
    assert all(r.edge_pixels > 100 for r in aa.values())
    glass = {r.shading: r for r in rows if r.study == "refraction"}
    assert set(glass) == {"opaque"} | {f"refraction={m}" for m in bench.REFRACTIONS}
    assert glass["refraction=double"].err_mean < glass["refraction=single"].err_mean < glass["refraction=none"].err_mean
    assert glass["opaque"].err_mean is None and all(r.ms_median > 0 for r in glass.values())
    assert any(r.renderer == "reference" for r in rows)
    text = (tmp_path / "bench.md").read_text()
    assert "## How cost grows" in text and "## Mach bands" in text and "## Every measurement" in text and "## Refraction" in text and "## Anti-aliasing" in text
    assert "raster phong/blinn" in done.stderr or "raster    phong/blinn" in done.stderr
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert "chart skipped" in done.stderr
    else:
        assert (tmp_path / "bench.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if "llvmpipe peer skipped" in done.stderr:
        assert "Mesa llvmpipe skipped" in text
    else:
        assert any(r.renderer == "llvmpipe" and r.err_mean is not None for r in rows)


def test_quick_bench_without_matplotlib(tmp_path):
    """With matplotlib unimportable the chart is skipped with a message and the
    rest is still written."""
    blocker = tmp_path / "block"
    blocker.mkdir()
    (blocker / "matplotlib.py").write_text("raise ImportError('blocked for the test')\n")
    out = tmp_path / "out"
    done = run_bench(["--no-gl", "--no-reference"], out, env={"PYTHONPATH": os.pathsep.join([str(blocker), os.environ.get("PYTHONPATH", "")])})
    assert done.returncode == 0, done.stderr
    assert "chart skipped: matplotlib is not installed" in done.stderr
    assert (out / "bench.csv").exists() and (out / "bench.md").exists() and not (out / "bench.png").exists()
    assert "the chart: matplotlib is not installed" in (out / "bench.md").read_text()


def test_bench_flags_are_checked(tmp_path):
    done = run_bench(["--runs", "0"], tmp_path)
    assert done.returncode == 2 and "--runs must be at least 1" in done.stderr


def test_python_m_raster_bench_is_the_same_command():
    done = subprocess.run([sys.executable, "-m", "raster.bench", "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "usage: raster bench" in done.stdout and "--quick" in done.stdout
