"""The ``raster`` command line: subprocesses (``python -m raster``) where the
exit status, stderr and tracebacks matter, ``raster.cli.main`` in-process
where only the image does (it is much faster)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import raster
from raster.cli import main

# ---------------------------------------------------------------- helpers


def run(*args: str, cwd: Path | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "raster", *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=timeout)


def obj_text(mesh: raster.Mesh) -> str:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in mesh.positions.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.indices.tolist()]
    return "\n".join(lines) + "\n"


@pytest.fixture
def model(tmp_path) -> Path:
    """A coarse sphere with a cube beside it (+x): lumpy enough that every
    shading mode looks different, and not symmetric, so viewpoints differ."""
    sphere = raster.Mesh.uv_sphere(1.0, 12, 8)
    cube = raster.Mesh.cube(0.8)
    positions = np.concatenate([sphere.positions, cube.positions + np.float32([1.6, 0.0, 0.0])])
    indices = np.concatenate([sphere.indices, cube.indices + sphere.num_vertices])
    path = tmp_path / "model.obj"
    path.write_text(obj_text(raster.Mesh(positions, indices)))
    return path


@pytest.fixture
def quad_obj(tmp_path) -> Path:
    """One square facing +z (counter-clockwise seen from +z)."""
    path = tmp_path / "quad.obj"
    path.write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3 4\n")
    return path


@pytest.fixture
def render_image(tmp_path, png):
    """Render in-process with the given flags at 48x40 and return the pixels."""
    count = [0]

    def render(model: Path, *flags: str, size: str = "48x40") -> np.ndarray:
        count[0] += 1
        out = tmp_path / f"img{count[0]}.png"
        assert main(["render", str(model), "-o", str(out), "--size", size, *flags]) == 0
        return png.read(out)

    return render


def covered(rgb: np.ndarray) -> np.ndarray:
    """Non-black pixels: with the default black background and ambient 0.2,
    every drawn pixel has some colour."""
    return rgb.max(axis=2) > 0


# ---------------------------------------------------------------- demo and render basics


def test_demo_default_size(tmp_path, png):
    r = run("demo", "-o", tmp_path / "out.png")
    assert r.returncode == 0, r.stderr
    assert png.size(tmp_path / "out.png") == (3 * 512, 512)
    assert r.stderr == ""


def test_demo_size(tmp_path, png):
    assert main(["demo", "-o", str(tmp_path / "d.png"), "--size", "100x80"]) == 0
    assert png.size(tmp_path / "d.png") == (300, 80)
    rgb = png.read(tmp_path / "d.png")
    panels = rgb[:, :100], rgb[:, 100:200], rgb[:, 200:]
    assert not np.array_equal(panels[0], panels[1]) and not np.array_equal(panels[1], panels[2])  # flat | gouraud | phong
    assert main(["demo", "-o", str(tmp_path / "t.png"), "--size", "100x80", "--threads", "1"]) == 0
    assert (tmp_path / "t.png").read_bytes() == (tmp_path / "d.png").read_bytes()


def test_refraction_demo(tmp_path, png):
    assert main(["demo", "--scene", "refraction", "-o", str(tmp_path / "r.png"), "--size", "96x64"]) == 0
    assert png.size(tmp_path / "r.png") == (96, 64)
    assert main(["demo", "-o", str(tmp_path / "s.png"), "--size", "96x64"]) == 0
    assert png.size(tmp_path / "s.png") == (3 * 96, 64)


def test_render_default_size_and_bare_form(tmp_path, model, png):
    r = run("render", model, "-o", tmp_path / "a.png")
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert png.size(tmp_path / "a.png") == (1024, 1024)
    r = run(model, "-o", tmp_path / "b.png")  # no subcommand: render
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert (tmp_path / "b.png").read_bytes() == (tmp_path / "a.png").read_bytes()


def test_subcommand_wins_over_a_file_named_demo(tmp_path, png):
    (tmp_path / "demo").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    r = run("demo", "-o", "x.png", "--size", "20x10", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert png.size(tmp_path / "x.png") == (60, 10)  # three panels: the demo, not a render of ./demo
    r = run("render", "demo", "-o", "y.png", "--size", "20x10", cwd=tmp_path)  # the file, asked for explicitly
    assert r.returncode == 0, r.stderr
    assert png.size(tmp_path / "y.png") == (20, 10)


def test_main_in_process_returns_zero(tmp_path, model, png):
    assert main([str(model), "-o", str(tmp_path / "m.png"), "--size", "30x20"]) == 0
    assert png.size(tmp_path / "m.png") == (30, 20)


# ---------------------------------------------------------------- flags


def test_size_flag(tmp_path, model, png):
    assert main(["render", str(model), "-o", str(tmp_path / "s.png"), "--size", "40x30"]) == 0
    assert png.size(tmp_path / "s.png") == (40, 30)
    assert main(["render", str(model), "-o", str(tmp_path / "q.png"), "--size", "24"]) == 0  # N is a square
    assert png.size(tmp_path / "q.png") == (24, 24)


def test_shading_modes_differ(model, render_image):
    flat, gouraud, phong = (render_image(model, "--shading", mode) for mode in ("flat", "gouraud", "phong"))
    assert not np.array_equal(flat, gouraud) and not np.array_equal(gouraud, phong) and not np.array_equal(flat, phong)
    np.testing.assert_array_equal(phong, render_image(model))  # phong is the default
    assert np.array_equal(covered(flat), covered(phong))  # the same pixels, shaded differently


def test_specular_and_local_viewer(model, render_image):
    base = render_image(model, "--shininess", "8")
    assert not np.array_equal(base, render_image(model, "--shininess", "8", "--specular", "phong"))
    np.testing.assert_array_equal(base, render_image(model, "--shininess", "8", "--specular", "blinn"))
    np.testing.assert_array_equal(base, render_image(model, "--shininess", "8", "--local-viewer"))  # perspective default: on
    assert not np.array_equal(base, render_image(model, "--shininess", "8", "--no-local-viewer"))


def test_ortho(model, render_image):
    persp, ortho = render_image(model), render_image(model, "--ortho")
    assert not np.array_equal(persp, ortho)
    assert covered(ortho).mean() > 0.1


def test_eye_target_fov(model, render_image):
    base = render_image(model, "--eye", "0,0,8", "--target", "0,0,0")
    assert not np.array_equal(base, render_image(model, "--eye", "0,8,0.5", "--target", "0,0,0"))
    assert not np.array_equal(base, render_image(model, "--eye", "0,0,8", "--target", "1.6,0,0"))
    narrow = render_image(model, "--eye", "0,0,8", "--target", "0,0,0", "--fov", "30")
    wide = render_image(model, "--eye", "0,0,8", "--target", "0,0,0", "--fov", "60")
    assert covered(narrow).sum() > 1.5 * covered(wide).sum()  # a narrower view: the model looks bigger
    assert not np.array_equal(base, render_image(model))  # --eye overrides the automatic framing


def test_lights_of_each_kind(model, render_image):
    default = render_image(model)
    lights = {
        "directional": "directional:0,0,-1",
        "directional_coloured": "directional:0,0,-1:0.2,0.4,1",
        "point": "point:0,0,6:1,0.5,0.25:1,0,0",
        "point_plain": "point:0,0,6",
        "spot": "spot:0,0,6:0,0,-1:10,25:1,1,1:2",
        "spot_plain": "spot:0,0,6:0,0,-1:10,25",
    }
    images = {name: render_image(model, "--light", spec) for name, spec in lights.items()}
    for name, img in images.items():
        assert covered(img).any(), name
        assert not np.array_equal(img, default), name
    assert len({img.tobytes() for img in images.values()}) == len(images)  # all different
    # the colour of the point light shows: R > G > B where it is bright
    lit = images["point"].astype(int)
    hot = lit[lit.sum(axis=2) > np.percentile(lit.sum(axis=2), 95)]
    assert np.all(hot[:, 0] >= hot[:, 1]) and np.all(hot[:, 1] >= hot[:, 2]) and hot[:, 0].mean() > hot[:, 2].mean() + 40
    # repeatable: two lights are brighter than either alone
    both = render_image(model, "--light", lights["directional"], "--light", lights["point"]).astype(int)
    assert both.sum() > images["directional"].astype(int).sum() and both.sum() > images["point"].astype(int).sum()


def test_color_and_shininess(model, render_image):
    red = render_image(model, "--color", "1,0,0").astype(int)
    cov = covered(red)
    assert red[cov][:, 0].mean() > 3 * red[cov][:, 1].mean()
    np.testing.assert_array_equal(red, render_image(model, "--color", "#ff0000"))
    assert not np.array_equal(render_image(model, "--shininess", "5"), render_image(model, "--shininess", "200"))


def test_background(model, render_image):
    img = render_image(model, "--background", "0.2,0.4,0.6")
    assert tuple(img[0, 0]) == (51, 102, 153)  # round(c * 255)
    assert tuple(img[-1, -1]) == (51, 102, 153)
    np.testing.assert_array_equal(img, render_image(model, "--background", "#336699"))
    assert tuple(render_image(model)[0, 0]) == (0, 0, 0)  # black by default


def test_samples_anti_alias_the_edges(model, render_image, tmp_path, capsys):
    plain, smooth = render_image(model).astype(int), render_image(model, "--samples", "4").astype(int)
    grey = lambda img: img.max(axis=2)
    # Silhouette pixels take values between the background and the surface: more distinct levels.
    assert len(np.unique(grey(smooth))) > len(np.unique(grey(plain)))
    assert np.abs(smooth - plain).mean() < 10  # the same picture
    with pytest.raises(SystemExit) as e:
        main(["render", str(model), "-o", str(tmp_path / "x.png"), "--samples", "3"])
    assert e.value.code == 2 and "--samples" in capsys.readouterr().err


def test_two_sided_and_cull(quad_obj, render_image):
    # Seen from behind (-z), with the default key light on the camera's side.
    behind = ("--eye", "0,0,-4", "--target", "0,0,0")
    one = render_image(quad_obj, *behind).astype(int)
    two = render_image(quad_obj, *behind, "--two-sided").astype(int)
    cov = covered(one)
    assert cov.sum() > 100
    assert np.array_equal(cov, covered(two))
    assert two[cov].mean() > one[cov].mean() + 20  # the flipped normal faces the light
    culled = render_image(quad_obj, *behind, "--cull")
    assert not covered(culled).any()
    front = render_image(quad_obj, "--eye", "0,0,4", "--target", "0,0,0", "--cull")
    assert covered(front).sum() == cov.sum()


def test_glass_material_ior_and_environment(model, render_image, tmp_path):
    """--material glass draws the mesh transparent: it shows the environment, which
    a plain render never does; --ior, --environment and --refraction each change it."""
    opaque = render_image(model)
    glass = render_image(model, "--material", "glass", "--environment", "sky")
    assert not np.array_equal(glass, opaque)
    # The sky (blue above the horizon, brighter than the black background) shows through.
    assert (glass[..., 2].astype(int) - glass[..., 0]).max() > 40
    water = render_image(model, "--material", "glass", "--ior", "water", "--environment", "sky")
    assert not np.array_equal(water, glass)
    assert not np.array_equal(render_image(model, "--material", "glass", "--ior", "1.5,1.52,1.56", "--environment", "sky"), glass)
    assert not np.array_equal(render_image(model, "--material", "glass", "--environment", "checker"), glass)
    assert not np.array_equal(render_image(model, "--material", "glass", "--environment", "sky", "--refraction", "single"), glass)
    tinted = render_image(model, "--material", "glass", "--environment", "sky", "--absorption", "0.5,1,2")
    assert tinted.astype(int).sum() < glass.astype(int).sum()
    solid = render_image(model, "--material", "glass", "--environment", "#ff0000")
    assert solid[..., 0].max() > 200 and solid[..., 1:].max() == 0
    env = tmp_path / "env.png"
    raster.write_png(env, np.full((4, 8, 3), (0, 255, 0), dtype=np.uint8))
    green = render_image(model, "--material", "glass", "--environment", str(env))
    assert green[..., 1].max() > 200 and green[..., [0, 2]].max() == 0


def test_threads(model, render_image):
    np.testing.assert_array_equal(render_image(model, "--threads", "1"), render_image(model, "--threads", "2"))


# ---------------------------------------------------------------- help


@pytest.mark.parametrize("args", [["--help"], ["render", "--help"], ["demo", "--help"]])
def test_help(args):
    r = run(*args)
    assert r.returncode == 0, r.stderr
    text = r.stdout
    assert "usage: raster" in text
    assert "example" in text.lower(), f"'raster {' '.join(args)}' shows no examples:\n{text}"
    assert any(line.strip().startswith("raster ") and " -o " in line for line in text.splitlines()), text
    assert "Traceback" not in r.stderr


def test_render_help_documents_the_light_syntax():
    text = run("render", "--help").stdout
    for kind in ("directional:", "point:", "spot:"):
        assert kind in text


# ---------------------------------------------------------------- bad input


TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"

BAD_FILES = {
    "zero.obj": (TRI + "f 1 2 0\n", "line 4"),
    "range.obj": (TRI + "f 1 2 9\n", "9"),
    "verts.obj": (TRI, "no triangles"),
    "nan.obj": ("v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
    "flat.obj": ("v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\n", "zero area"),
}

BAD_FLAGS = {
    "size_zero": (["--size", "0x10"], "--size"),
    "size_abc": (["--size", "abc"], "--size"),
    "size_huge": (["--size", "100000x100000"], "size"),
    "shading": (["--shading", "smooth"], "--shading"),
    "light_kind": (["--light", "laser:0,0,1"], "light"),
    "light_numbers": (["--light", "point:1,2"], "light"),
    "light_spot": (["--light", "spot:0,0,5:0,0,-1:50,20"], "spot"),
    "light_attenuation": (["--light", "point:0,0,5:1,1,1:0,0,0"], "attenuation"),
    "colour": (["--color", "red"], "colour"),
    "eye": (["--eye", "1,2"], "--eye"),
    "threads": (["--threads", "0"], "threads"),
    "fov": (["--fov", "180"], "field of view"),
    "fov_zero": (["--fov", "0"], "field of view"),  # the message must name the field of view, not a consequence of it
    "ior_zero": (["--material", "glass", "--ior", "0"], "index of refraction"),
    "ior_word": (["--material", "glass", "--ior", "glassy"], "--ior"),
    "ior_without_glass": (["--ior", "1.5"], "--material glass"),
    "absorption": (["--material", "glass", "--absorption", "-1"], "absorption"),
    "glass_colour": (["--material", "glass", "--color", "1,0,0"], "--material glass"),
    "environment_missing": (["--material", "glass", "--environment", "nowhere.png"], "nowhere.png"),
    "environment_colour": (["--environment", "1,2"], "colour"),
    "refraction": (["--refraction", "triple"], "--refraction"),
}


def check_one_line_error(r: subprocess.CompletedProcess, needle: str, folder: Path, before: set[str]) -> None:
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout
    lines = r.stderr.splitlines()
    assert len(lines) == 1, f"stderr must be one line, got {len(lines)}:\n{r.stderr}"
    assert lines[0].startswith("raster: error: "), lines[0]
    assert needle in lines[0], lines[0]
    assert r.stdout == ""
    assert {p.name for p in folder.iterdir()} == before, "no output (or temporary) file may be written"


def test_missing_input_file(tmp_path):
    r = run("render", tmp_path / "nothere.obj", "-o", tmp_path / "out.png")
    check_one_line_error(r, "nothere.obj", tmp_path, set())
    r = run(tmp_path / "nothere.obj", "-o", tmp_path / "out.png")
    check_one_line_error(r, "nothere.obj", tmp_path, set())


@pytest.mark.parametrize("name", BAD_FILES)
def test_bad_obj_files(tmp_path, name):
    text, needle = BAD_FILES[name]
    (tmp_path / name).write_text(text)
    r = run("render", tmp_path / name, "-o", tmp_path / "out.png")
    check_one_line_error(r, needle, tmp_path, {name})
    assert name in r.stderr  # the message names the file


def test_binary_garbage(tmp_path):
    (tmp_path / "junk.obj").write_bytes(bytes(range(256)) * 4)
    r = run("render", tmp_path / "junk.obj", "-o", tmp_path / "out.png")
    check_one_line_error(r, "junk.obj", tmp_path, {"junk.obj"})


@pytest.mark.parametrize("name", BAD_FLAGS)
def test_bad_flags(tmp_path, model, name):
    flags, needle = BAD_FLAGS[name]
    r = run("render", model, "-o", tmp_path / "out.png", *flags)
    check_one_line_error(r, needle, tmp_path, {"model.obj"})


def test_unwritable_output(tmp_path, model):
    r = run("render", model, "-o", tmp_path / "no_such_folder" / "out.png", "--size", "16")
    check_one_line_error(r, "no_such_folder", tmp_path, {"model.obj"})
    r = run("demo", "-o", tmp_path / "no_such_folder" / "out.png", "--size", "16")
    check_one_line_error(r, "no_such_folder", tmp_path, {"model.obj"})


@pytest.mark.parametrize("args", [[], ["render"], ["demo"], ["--bogus"], ["demo", "-o", "x.png", "--size", "0"]])
def test_usage_errors(tmp_path, args):
    r = run(*args, cwd=tmp_path)
    check_one_line_error(r, "", tmp_path, set())


def test_usage_errors_in_process_exit_2(tmp_path, model, capsys):
    with pytest.raises(SystemExit) as info:
        main(["render", str(model), "-o", str(tmp_path / "o.png"), "--size", "0x10"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "--size" in err
    assert not (tmp_path / "o.png").exists()


def test_broken_mtl_warns_then_renders(tmp_path, png):
    (tmp_path / "m.obj").write_text("mtllib nothere.mtl\n" + TRI + "usemtl red\nf 1 2 3\n")
    r = run("render", tmp_path / "m.obj", "-o", tmp_path / "out.png", "--size", "32x24")
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("raster: warning: ") and "nothere.mtl" in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert png.size(tmp_path / "out.png") == (32, 24)
    assert covered(png.read(tmp_path / "out.png")).any()


def test_malformed_mtl_line_warns_then_renders(tmp_path, png):
    (tmp_path / "typo.mtl").write_text("newmtl a\nKa 0 0 0c\nKd 0 1 0\nnewmtl b\nKd 0 0 1\n")
    (tmp_path / "t.obj").write_text("mtllib typo.mtl\n" + TRI + "usemtl b\nf 1 2 3\n")
    r = run("render", tmp_path / "t.obj", "-o", tmp_path / "out.png", "--size", "32x24")
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and "line 2" in lines[0] and lines[0].startswith("raster: warning: "), r.stderr
    rgb = png.read(tmp_path / "out.png").astype(int)
    cov = covered(rgb)
    assert cov.any() and np.all(rgb[cov][:, 2] >= rgb[cov][:, 0])  # material b (blue) is used


# ---------------------------------------------------------------- the shared models


@pytest.mark.parametrize("name", ["cornell_box/CornellBox-Original.obj", "stanford-bunny.obj"])
def test_shared_models_render(models_dir, tmp_path, png, name):
    out = tmp_path / "out.png"
    r = run("render", models_dir / name, "-o", out, "--size", "64x48")
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""  # both have well-formed files (or none): no warnings
    assert png.size(out) == (64, 48)
    rgb = png.read(out)
    assert covered(rgb).mean() > 0.1


def test_cornell_box_colours_via_cli(models_dir, tmp_path, png):
    out = tmp_path / "box.png"
    r = run("render", models_dir / "cornell_box" / "CornellBox-Original.obj", "-o", out, "--size", "64", "--eye", "0,1,3.5", "--target", "0,1,0")
    assert r.returncode == 0, r.stderr
    rgb = png.read(out).astype(int)
    left = rgb[24:40, 2:7].reshape(-1, 3).mean(axis=0)
    right = rgb[24:40, -7:-2].reshape(-1, 3).mean(axis=0)
    assert left[0] > 1.5 * left[1], left  # the red wall
    assert right[1] > 1.5 * right[0], right  # the green wall


# ---------------------------------------------------------------- PLY and STL


def ply_text(mesh: raster.Mesh) -> str:
    head = f"ply\nformat ascii 1.0\nelement vertex {mesh.num_vertices}\nproperty float x\nproperty float y\nproperty float z\n"
    head += f"element face {mesh.num_triangles}\nproperty list uchar int vertex_indices\nend_header\n"
    rows = [f"{x!r} {y!r} {z!r}" for x, y, z in mesh.positions.tolist()] + [f"3 {a} {b} {c}" for a, b, c in mesh.indices.tolist()]
    return head + "\n".join(rows) + "\n"


def stl_bytes(mesh: raster.Mesh) -> bytes:
    """Binary STL: an 80-byte header, the count, then per triangle a normal, three vertices and 2 spare bytes."""
    tris = mesh.positions[mesh.indices]
    records = np.zeros(len(tris), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    records["v"] = tris
    return b"\0" * 80 + np.uint32(len(tris)).tobytes() + records.tobytes()


def test_ply_and_stl_render_like_the_obj(tmp_path, model, render_image):
    """The same positions and triangles from each format make the same mesh,
    normals averaged alike: the same image, exactly."""
    mesh = raster.Mesh.from_obj(model)
    (tmp_path / "m.ply").write_text(ply_text(mesh))
    (tmp_path / "m.stl").write_bytes(stl_bytes(mesh))
    obj = render_image(model)
    np.testing.assert_array_equal(render_image(tmp_path / "m.ply"), obj)
    np.testing.assert_array_equal(render_image(tmp_path / "m.stl"), obj)
    assert raster.Mesh.from_file(tmp_path / "m.ply").num_triangles == mesh.num_triangles
    with pytest.raises(ValueError, match="unknown mesh format"):
        raster.Mesh.from_file(tmp_path / "m.glb")


@pytest.mark.parametrize(
    "name, data, needle",
    [
        ("bad.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n", "vertex 0"),
        ("junk.ply", b"not a ply file at all\n", "malformed PLY"),
        ("range.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
         b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "face 0"),
        ("short.stl", b"\0" * 80 + np.uint32(5).tobytes() + b"\0" * 10, "STL"),
        ("nan.stl", b"\0" * 84, "no triangles"),
    ],
)
def test_bad_ply_and_stl_files(tmp_path, name, data, needle):
    (tmp_path / name).write_bytes(data)
    r = run("render", tmp_path / name, "-o", tmp_path / "out.png")
    check_one_line_error(r, needle, tmp_path, {name})
    assert name in r.stderr


# ---------------------------------------------------------------- output flags


def test_rgba_16_bit_srgb_and_the_extra_outputs(tmp_path, model, png):
    out = tmp_path / "o.png"
    flags = ["--size", "40x30", "--rgba", "--bit-depth", "16", "--depth", tmp_path / "d.png", "--normals", tmp_path / "n.png", "--ids", tmp_path / "i.npz"]
    assert main(["render", str(model), "-o", str(out), *map(str, flags)]) == 0
    image = png.read(out)
    assert image.dtype == np.uint16 and image.shape == (30, 40, 4)
    drawn = image[..., 3] == 65535
    assert 0.1 < drawn.mean() < 0.9 and np.all(image[..., 3][~drawn] == 0)
    ids = np.load(tmp_path / "i.npz")
    assert set(ids) == {"pix_to_face", "bary_coords", "zbuf"}
    np.testing.assert_array_equal(ids["pix_to_face"] >= 0, drawn)
    assert np.all(ids["zbuf"][~drawn] == -1) and np.all(ids["zbuf"][drawn] > 0)
    depth = png.read(tmp_path / "d.png")[..., 0]
    assert depth.dtype == np.uint16 and depth[drawn].min() == 1 and depth[drawn].max() == 65535 and np.all(depth[~drawn] == 0)
    normals = png.read(tmp_path / "n.png")
    assert normals.dtype == np.uint16 and np.all(normals[~drawn] == 0)  # 16-bit like the colour
    # .npy forms: the arrays themselves.
    assert main(["render", str(model), "-o", str(out), "--size", "40x30", "--depth", str(tmp_path / "d.npy"), "--normals", str(tmp_path / "n.npy"), "--ids", str(tmp_path / "i.npy")]) == 0
    d, n, i = (np.load(tmp_path / f) for f in ("d.npy", "n.npy", "i.npy"))
    assert d.dtype == np.float32 and np.array_equal(np.isfinite(d), drawn) and i.dtype == np.int64
    np.testing.assert_allclose(np.linalg.norm(n[drawn], axis=2 if n[drawn].ndim > 2 else 1), 1.0, atol=1e-5)
    # Decoding the depth PNG gives the .npy's depths back to 1/65534 of the covered range.
    lo, hi = d[drawn].min(), d[drawn].max()
    np.testing.assert_allclose(lo + (depth[drawn] - 1) / 65534 * (hi - lo), d[drawn], atol=(hi - lo) / 65534)
    # --srgb brightens the mid-tones.
    plain, srgb = tmp_path / "p.png", tmp_path / "s.png"
    assert main(["render", str(model), "-o", str(plain), "--size", "40x30"]) == 0
    assert main(["render", str(model), "-o", str(srgb), "--size", "40x30", "--srgb"]) == 0
    assert png.read(srgb)[drawn].mean() > png.read(plain)[drawn].mean() + 10


def test_bad_output_suffix_writes_nothing(tmp_path, model):
    r = run("render", model, "-o", tmp_path / "out.png", "--ids", tmp_path / "ids.png")
    check_one_line_error(r, "--ids", tmp_path, {"model.obj"})


# ---------------------------------------------------------------- batches


@pytest.fixture
def batch_inputs(tmp_path) -> list[Path]:
    """Four small procedural meshes in three formats, and one broken file."""
    folder = tmp_path / "in"
    folder.mkdir()
    sphere, torus, cube = raster.Mesh.uv_sphere(1.0, 16, 8), raster.Mesh.torus(1.0, 0.3, 24, 12), raster.Mesh.cube(1.0)
    (folder / "sphere.obj").write_text(obj_text(sphere))
    (folder / "torus.ply").write_text(ply_text(torus))
    (folder / "cube.stl").write_bytes(stl_bytes(cube))
    (folder / "broken.obj").write_text(TRI + "f 1 2 9\n")
    (folder / "plane.obj").write_text(obj_text(raster.Mesh.plane(1.0, 2)))
    return sorted(folder.iterdir())


def test_batch_renders_each_file_and_goes_on_past_a_bad_one(tmp_path, batch_inputs, png):
    out = tmp_path / "thumbs"
    r = run("render", *batch_inputs, "-o", out, "--size", "32x24")
    assert r.returncode == 1, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["cube.png", "plane.png", "sphere.png", "torus.png"]
    for p in out.iterdir():
        assert png.size(p) == (32, 24) and covered(png.read(p)).any()
    lines = r.stderr.splitlines()
    assert lines == [lines[0], "raster: 1 of 5 files failed"], r.stderr  # no progress bar: stderr is not a terminal
    assert lines[0].startswith("raster: error: ") and "broken.obj" in lines[0] and "line 4" in lines[0]
    assert "Traceback" not in r.stderr
    # The same thumbnails as single renders (one thread each in a batch: the image does not depend on it).
    assert main(["render", str(batch_inputs[-1]), "-o", str(tmp_path / "one.png"), "--size", "32x24"]) == 0
    assert (tmp_path / "one.png").read_bytes() == (out / "torus.png").read_bytes()


def test_batch_of_good_files_exits_zero_quietly(tmp_path, batch_inputs):
    good = [p for p in batch_inputs if p.name != "broken.obj"]
    r = run("render", *good, "-o", tmp_path / "out", "--size", "16", "--quiet")
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert len(list((tmp_path / "out").iterdir())) == 4


def test_progress_bar_on_a_terminal(tmp_path, batch_inputs, monkeypatch, capsys):
    good = [str(p) for p in batch_inputs if p.name != "broken.obj"]
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main(["render", *good, "-o", str(tmp_path / "out"), "--size", "16"]) == 0
    err = capsys.readouterr().err
    assert "\r[" in err and "4/4" in err and err.endswith("\n")
    assert main(["render", *good, "-o", str(tmp_path / "out2"), "--size", "16", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_batch_into_an_unwritable_folder(tmp_path, batch_inputs):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    before = {p.name for p in tmp_path.iterdir()}
    r = run("render", *batch_inputs[:2], "-o", blocker, "--size", "16")
    check_one_line_error(r, "not a folder", tmp_path, before)
    r = run("render", *batch_inputs[:2], "-o", blocker / "sub", "--size", "16")
    check_one_line_error(r, "a_file", tmp_path, before)


def test_batch_refuses_two_inputs_with_one_name(tmp_path, batch_inputs):
    other = tmp_path / "other"
    other.mkdir()
    (other / "sphere.obj").write_text(TRI + "f 1 2 3\n")
    r = run("render", batch_inputs[3], other / "sphere.obj", "-o", tmp_path / "out")
    check_one_line_error(r, "sphere.png", tmp_path, {"in", "other"})


# ---------------------------------------------------------------- turntables


def test_turntable_png_frames(tmp_path, model, png):
    out = tmp_path / "spin.png"
    assert main(["render", str(model), "-o", str(out), "--size", "32x24", "--turntable", "4"]) == 0
    frames = [png.read(tmp_path / f"spin_{k:03d}.png") for k in range(4)]
    assert not (tmp_path / "spin.png").exists() and not (tmp_path / "spin_004.png").exists()
    assert len({f.tobytes() for f in frames}) == 4  # each view differs
    # Frame 0 is the plain render's view; frame 2 looks from the other side.
    assert main(["render", str(model), "-o", str(tmp_path / "still.png"), "--size", "32x24"]) == 0
    np.testing.assert_array_equal(frames[0], png.read(tmp_path / "still.png"))


def test_turntable_gif(tmp_path, model):
    out = tmp_path / "spin.gif"
    assert main(["render", str(model), "-o", str(out), "--size", "32x24", "--turntable", "3"]) == 0
    data = out.read_bytes()
    assert data[:6] == b"GIF89a" and b"NETSCAPE2.0" in data  # a looping animation
    try:
        from PIL import Image
    except ImportError:
        return
    with Image.open(out) as gif:
        assert gif.n_frames == 3 and gif.size == (32, 24)
    r = run("render", model, "-o", tmp_path / "x.gif", "--turntable", "3", "--rgba")
    check_one_line_error(r, "GIF", tmp_path, {"model.obj", "spin.gif"})
    r = run("render", model, "-o", tmp_path / "x.png", "--turntable", "0")
    check_one_line_error(r, "--turntable", tmp_path, {"model.obj", "spin.gif"})
