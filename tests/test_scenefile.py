"""Scene files (raster.scenefile): TOML in, the same scene as built in Python
out; unknown keys and wrong types named with the file and table."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import raster
from raster import scenefile
from raster import transform as T

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


SMALL = """
[render]
size = [48, 36]
shading = "gouraud"
background = [0.1, 0.2, 0.3]
[camera]
eye = [0, 1, 6]
target = [0, 0, 0]
fov = 40
[[mesh]]
shape = "sphere"
radius = 0.7
segments = 24
rings = 12
translate = [0.5, 0, 0]
rotate = [30, 0, 1, 0]
scale = [1, 1.5, 1]
material = { kd = [0.8, 0.2, 0.1], ks = 0.5, shininess = 50 }
[[light]]
type = "point"
position = [2, 3, 4]
attenuation = [1, 0, 0.01]
"""


def test_a_scene_file_is_the_scene_built_in_python(tmp_path):
    """The file's scene and Python's, built with the same calls, give the
    same image exactly (tolerance 0: the same arithmetic on the same inputs)."""
    sf = scenefile.load(write(tmp_path, SMALL))
    scene = raster.Scene(lights=[raster.PointLight((2, 3, 4), attenuation=(1, 0, 0.01))], background=(0.1, 0.2, 0.3))
    m = T.translate((0.5, 0, 0)) @ T.rotate(30, (0, 1, 0)) @ T.scale((1, 1.5, 1))
    scene.add(raster.Mesh.uv_sphere(0.7, 24, 12), raster.Material(kd=(0.8, 0.2, 0.1), ks=0.5, shininess=50), transform=m)
    camera = raster.framing.camera_for(scene, 48 / 36, fov=40, eye=(0, 1, 6), look_at=(0, 0, 0))
    expected = scene.render(camera, 48, 36, shading="gouraud")
    got = sf.render()
    assert (sf.width, sf.height) == (48, 36) and sf.options == {"shading": "gouraud"}
    assert (got.rgb != got.rgb[0, 0]).any()
    np.testing.assert_array_equal(got.rgb, expected.rgb)


def test_the_example_renders_and_repeated_shapes_are_instances():
    sf = scenefile.load(EXAMPLES / "scene.toml")
    meshes = [m for m, _ in sf.scene.meshes]
    assert len(meshes) == 5 and meshes[0] is meshes[1] is meshes[2]  # one sphere, three instances
    assert len(sf.scene.lights) == 3
    frame = sf.render()
    assert frame.rgb.shape == (600, 800, 3) and len(np.unique(frame.rgb.reshape(-1, 3), axis=0)) > 1000


def test_cameras_from_intrinsics_and_matrices(tmp_path):
    mesh = '[[mesh]]\nshape = "cube"\n'
    sf = scenefile.load(write(tmp_path, "[render]\nsize = [64, 48]\n[camera]\nfx = 60\nfy = 60\ncx = 31.5\ncy = 23.5\n"
                              "extrinsics = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 5], [0, 0, 0, 1]]\n" + mesh))
    extrinsics = np.eye(4)
    extrinsics[2, 3] = 5.0
    expected = raster.Camera.from_intrinsics(60, 60, 31.5, 23.5, 64, 48, extrinsics=extrinsics)
    np.testing.assert_array_equal(sf.camera.view_matrix(), expected.view_matrix())
    cam = raster.Camera.perspective((0, 0, 5), fov=50)
    rows = lambda m: "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in r) + "]" for r in m) + "]"
    sf = scenefile.load(write(tmp_path, f"[camera]\nview = {rows(cam.view_matrix())}\nprojection = {rows(cam.projection_matrix())}\n" + mesh))
    np.testing.assert_allclose(sf.camera.view_matrix(), cam.view_matrix(), atol=1e-12)


def test_meshes_from_files_are_loaded_once(tmp_path):
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    sf = scenefile.load(write(tmp_path, '[[mesh]]\nfile = "tri.obj"\n[[mesh]]\nfile = "tri.obj"\ntranslate = [2, 0, 0]\n'))
    (a, _), (b, _) = sf.scene.meshes
    assert a is b and sf.scene.transforms[1][0, 3] == 2.0
    assert len(sf.scene.lights) == 1  # no [[light]]: the key light


@pytest.mark.parametrize(
    "text, needles",
    [
        ("[render]\nsize = [10, 10]\ncolour = 1\n" + '[[mesh]]\nshape = "cube"\n', ["[render]", "'colour'"]),
        ('[[mesh]]\nshape = "cube"\nsize = "big"\n', ["[[mesh]] 1", "size must be a finite number"]),
        ('[[mesh]]\nshape = "cube"\nradius = 2\n', ["[[mesh]] 1", "'radius'"]),
        ('[[mesh]]\nshape = "cone"\n', ["shape must be"]),
        ('[[mesh]]\nshape = "cube"\nfile = "x.obj"\n', ["either file or shape"]),
        ('[[mesh]]\nshape = "cube"\nmatrix = [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\nscale = 2\n', ["either matrix"]),
        ('[[mesh]]\nshape = "cube"\nmaterial = { kd = "red" }\n', ["[[mesh]] 1 material", "kd"]),
        ('[[mesh]]\nshape = "cube"\nmaterial = { shininess = -1 }\n', ["[[mesh]] 1 material", "shininess"]),
        ('[[mesh]]\nshape = "cube"\n[[light]]\ntype = "laser"\n', ["[[light]] 1", "type"]),
        ('[[mesh]]\nshape = "cube"\n[[light]]\ntype = "point"\ndirection = [0, 0, 1]\n', ["[[light]] 1", "'direction'"]),
        ('[[mesh]]\nshape = "cube"\n[camera]\nfov = 45\nfx = 3\n', ["[camera]", "one of"]),
        ('[[mesh]]\nshape = "cube"\n[camera]\nfov = 200\n', ["[camera]", "field of view"]),
        ('[[mesh]]\nshape = "cube"\n[camera]\nfx = 3\n', ["[camera]", "missing key 'fy'"]),
        ("[render]\nsize = [10, 10]\n", ["no [[mesh]]"]),
        ("[[mesh]]\nshape = \n", ["not valid TOML"]),
        ('[renders]\n[[mesh]]\nshape = "cube"\n', ["'renders'"]),
        ('[render]\nbit_depth = 12\n[[mesh]]\nshape = "cube"\n', ["bit_depth must be 8 or 16"]),
        ('[[mesh]]\nshape = "cube"\nscale = 0\n', ["[[mesh]] 1", "non-zero"]),
        ("mesh = 3\n", ["mesh must be an array of tables"]),
        ('mesh = ["cube"]\n', ["mesh must be an array of tables"]),
    ],
)
def test_errors_name_the_file_table_and_key(tmp_path, text, needles):
    with pytest.raises(scenefile.SceneFileError) as info:
        scenefile.load(write(tmp_path, text, "bad.toml"))
    message = str(info.value)
    assert "bad.toml" in message
    for needle in needles:
        assert needle in message, message


def test_a_missing_mesh_file_names_it(tmp_path):
    with pytest.raises(ValueError, match="nothere.obj"):
        scenefile.load(write(tmp_path, '[[mesh]]\nfile = "nothere.obj"\n'))
    with pytest.raises(FileNotFoundError):
        scenefile.load(tmp_path / "absent.toml")


def test_without_tomllib_or_tomli_the_error_says_what_to_install(monkeypatch, tmp_path):
    monkeypatch.setattr(sys, "version_info", (3, 10, 0))
    monkeypatch.setitem(sys.modules, "tomli", None)  # import tomli fails
    with pytest.raises(scenefile.SceneFileError, match="tomli"):
        scenefile.load(write(tmp_path, SMALL))


def test_cli_renders_a_scene_file_and_reports_a_bad_one(tmp_path, png):
    path = write(tmp_path, SMALL)
    for args in ([path], ["render", path]):
        out = tmp_path / "out.png"
        r = subprocess.run([sys.executable, "-m", "raster", *map(str, args), "-o", str(out)], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert png.size(out) == (48, 36)
        out.unlink()
    bad = write(tmp_path, '[[mesh]]\nshape = "cube"\nsize = "big"\n', "bad.toml")
    r = subprocess.run([sys.executable, "-m", "raster", str(bad), "-o", str(tmp_path / "x.png")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and "bad.toml" in r.stderr and "size" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "x.png").exists()
