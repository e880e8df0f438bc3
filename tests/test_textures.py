"""Textures (rust/texture.rs, README 'Textures'): MTL map_Kd or
Material(texture=...), sampled bilinearly at perspective-correct texture
coordinates (OBJ's convention, v = 0 at the image's bottom), repeat or clamp,
multiplying kd and ka.

The scenes are lit by a white ambient light only (La = 1, ka = 1, no
lights), so a pixel's linear colour is the texture sample itself.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import raster
from raster import analytic
from raster.cli import main

Image = pytest.importorskip("PIL.Image")
MODELS = Path(__file__).resolve().parents[1].parent / "shared" / "models"

# Texels are 8-bit over 255; the core interpolates texture coordinates in
# float32 (relative 1e-7 of coordinates near 1, i.e. 1e-5 of a texel on
# these 64-texel images), so a sample is within 1e-4 of the exact bilinear value.
TOL = 1e-4


def write_image(path: Path, rgb: np.ndarray) -> Path:
    Image.fromarray(rgb.astype(np.uint8)).save(path)
    return path


def checker(squares: int, texels: int) -> np.ndarray:
    """A black and white checker, ``squares`` a side of ``texels`` texels each, white at the top left."""
    k = np.arange(squares * texels) // texels
    white = (k[:, None] + k[None, :]) % 2 == 0
    return np.repeat(np.where(white, 255, 0)[..., None], 3, axis=2)


def quad(uv_lo=0.0, uv_hi=1.0, tilt=0.0) -> raster.Mesh:
    """The square [-1, 1]^2 in z = 0 (rotated ``tilt`` degrees about x), u along +x, v along +y."""
    c, s = np.cos(np.radians(tilt)), np.sin(np.radians(tilt))
    xy = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)
    positions = np.stack([xy[:, 0], xy[:, 1] * c, xy[:, 1] * s], axis=1)
    uvs = np.where(xy > 0, uv_hi, uv_lo)
    return raster.Mesh(positions.astype(np.float32), [[0, 1, 2], [0, 2, 3]], uvs=uvs)


def lit(mesh: raster.Mesh, material: raster.Material) -> raster.Scene:
    scene = raster.Scene(lights=[], ambient=1.0)
    scene.add(mesh, material)
    return scene


def textured(path: Path, **kw) -> raster.Material:
    return raster.Material(kd=1.0, ka=1.0, ks=0.0, texture=path, **kw)


# The orthographic camera that maps the quad onto a 64x64 image exactly: pixel (x, y)
# has u = (x + 1/2) / 64, v = 1 - (y + 1/2) / 64, the centre of texel (x, y) of a 64x64 texture.
ORTHO = raster.Camera.orthographic((0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), height=2.0, near=1.0, far=5.0)


def test_the_texture_shows_as_stored_v_0_at_the_bottom(tmp_path):
    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (64, 64, 3))
    image[:32, :32] = (255, 0, 0)  # the top-left quarter red: v = 1 is the image's top row
    mat = textured(write_image(tmp_path / "t.png", image))
    assert mat.texture == tmp_path / "t.png" and mat.wrap == "repeat"
    for shading in ("phong", "flat", "gouraud"):  # the texture is sampled per pixel in every mode
        frame = lit(quad(), mat).render(ORTHO, 64, 64, shading=shading, linear=True)
        assert np.abs(frame.linear - image / 255.0).max() < TOL, shading
    assert (frame.rgb[:32, :32] == (255, 0, 0)).all()


def test_bilinear_between_texel_centres_and_clamp_or_repeat_beyond(tmp_path):
    """A 2x1 texture, black then white: with clamp, the value ramps linearly
    between the texel centres u = 1/4 and 3/4 and holds beyond; with repeat,
    it ramps to 1/2 at u = 0 and 1 (the neighbour wraps around)."""
    path = write_image(tmp_path / "ramp.png", np.array([[[0, 0, 0], [255, 255, 255]]]))
    u = (np.arange(64) + 0.5) / 64
    clamp = lit(quad(), textured(path, wrap="clamp")).render(ORTHO, 64, 64, linear=True).linear[32, :, 0]
    assert np.abs(clamp - np.clip((u - 0.25) * 2, 0, 1)).max() < TOL
    repeat = lit(quad(), textured(path)).render(ORTHO, 64, 64, linear=True).linear[32, :, 0]
    d = np.minimum(np.abs(u - 0.75), 1 - np.abs(u - 0.75))  # the distance to the white texel's centre, around the wrap
    assert np.abs(repeat - (1 - 2 * d)).max() < TOL
    # Texture coordinates from -1 to 2: repeat shows the texture three times across, clamp its edge texels.
    path = write_image(tmp_path / "c.png", checker(2, 16))
    wide = lambda wrap: lit(quad(-1.0, 2.0), textured(path, wrap=wrap)).render(ORTHO, 96, 96, linear=True).linear[..., 0]
    rep, cl = wide("repeat"), wide("clamp")
    assert np.array_equal(rep[:32, :32] > 0.5, rep[32:64, 32:64] > 0.5) and np.array_equal(rep[:32, :32] > 0.5, rep[64:, 64:] > 0.5)
    assert (cl[:30, :30] > 0.99).all() and (cl[:30, -30:] < 0.01).all()  # top left white, top right black, held
    assert np.abs(cl[32:64, 32:64] - rep[32:64, 32:64]).max() < TOL  # the same inside [0, 1]


def test_perspective_correct_on_a_tilted_plane(tmp_path):
    """A checker on a plane tilted 70 degrees away, seen in perspective:
    every pixel shows the square its ray hits on the exact plane (its
    texture coordinates by ray-plane intersection), away from the squares'
    edges (more than 1.5 texels: the bilinear blend and the float32 planes).
    Screen-linear coordinates would miss by whole squares on this slant."""
    squares, texels = 8, 8
    path = write_image(tmp_path / "checker.png", checker(squares, texels))
    tilt = 70.0
    camera = raster.Camera((0.0, -0.2, 2.2), (0.0, 0.3, 0.0), fov=60.0)
    frame = lit(quad(tilt=tilt), textured(path)).render(camera, 96, 96, linear=True, depth=True)
    origin, direction = analytic.rays(camera, 96, 96)
    c, s = np.cos(np.radians(tilt)), np.sin(np.radians(tilt))
    normal = np.array([0.0, -s, c])  # the plane through 0 spanned by x and (0, c, s)
    t = -(origin @ normal) / (direction @ normal)
    hit = origin + t[..., None] * direction
    u, v = (hit[..., 0] + 1) / 2, (hit[..., 1:] @ np.array([c, s]) + 1) / 2
    # Texel coordinates (row 0 at the top) and the distance to the nearest square edge, in texels.
    tx, ty = u * squares * texels, (1 - v) * squares * texels
    edge = np.minimum(np.abs(tx - texels * np.round(tx / texels)), np.abs(ty - texels * np.round(ty / texels)))
    check = np.isfinite(frame.depth) & (edge > 1.5)
    assert check.sum() > 1000
    expected = ((tx // texels + ty // texels) % 2 == 0).astype(float)
    assert np.abs(frame.linear[..., 0] - expected)[check].max() < 1e-3


def test_flat_and_gouraud_light_as_usual_and_sample_per_pixel(tmp_path):
    """Under a directional light, with vertex normals that lean apart: flat
    lights the face normal once, so linear / texture is the same constant on
    every pixel (ka La + kd Ld N.L, specular 0 here); Gouraud and Phong
    interpolate, so the ratio varies; each mode's texture detail is the same."""
    rng = np.random.default_rng(5)
    image = rng.integers(60, 256, (64, 64, 3))
    path = write_image(tmp_path / "noise.png", image)
    q = quad()
    normals = np.array([[-0.5, -0.5, 1], [0.5, -0.5, 1], [0.5, 0.5, 1], [-0.5, 0.5, 1]])
    mesh = raster.Mesh(q.positions, q.indices, normals=normals, uvs=q.uvs)
    scene = raster.Scene(lights=[raster.DirectionalLight((0.3, -0.2, -1.0), ambient=0.0)], ambient=0.1)
    scene.add(mesh, raster.Material(kd=0.8, ka=0.5, ks=0.0, texture=path))
    texture = image / 255.0
    ratio = {s: scene.render(ORTHO, 64, 64, shading=s, linear=True).linear / texture for s in ("flat", "gouraud", "phong")}
    l = -np.array([0.3, -0.2, -1.0]) / np.linalg.norm([0.3, -0.2, -1.0])
    assert np.abs(ratio["flat"] - (0.5 * 0.1 + 0.8 * l[2])).max() < TOL * 10
    for s in ("gouraud", "phong"):
        assert np.ptp(ratio[s]) > 0.1, s


def test_texture_times_kd_ka_and_vertex_colours(tmp_path):
    path = write_image(tmp_path / "grey.png", np.full((4, 4, 3), 128))
    mesh = quad()
    colours = raster.Mesh(mesh.positions, mesh.indices, uvs=mesh.uvs, colors=np.tile([1.0, 0.5, 0.25], (4, 1)))
    scene = lit(colours, raster.Material(kd=0.0, ka=(1.0, 1.0, 0.5), ks=0.0, texture=path))
    frame = scene.render(ORTHO, 16, 16, linear=True)
    assert np.abs(frame.linear - (128 / 255) * np.array([1.0, 0.5, 0.125])).max() < TOL


def test_obj_map_kd_jpeg_and_missing_files_warn(tmp_path):
    image = np.zeros((8, 8, 3))
    image[:, :, 1] = 200
    Image.fromarray(image.astype(np.uint8)).save(tmp_path / "green.jpg", quality=95)
    (tmp_path / "m.mtl").write_text("newmtl a\nKd 1 1 1\nKa 1 1 1\nKs 0 0 0\nmap_Kd -clamp on green.jpg\nnewmtl b\nKd 0.5 0.5 0.5\nmap_Kd gone.png\n")
    obj = "mtllib m.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl {}\nf 1/1 2/2 3/3 4/4\n"
    (tmp_path / "a.obj").write_text(obj.format("a"))
    with pytest.warns(UserWarning, match="material 'b': texture .*gone.png: no such file"):
        mesh = raster.Mesh.from_obj(tmp_path / "a.obj")
    assert mesh.materials[0].wrap == "clamp" and mesh.uvs.shape == (4, 2)
    frame = lit(mesh, None).render(ORTHO, 16, 16, linear=True)  # the mesh's own material
    assert np.abs(frame.linear[8, 8] - (0, 200 / 255, 0)).max() < 4 / 255  # JPEG's loss
    (tmp_path / "b.obj").write_text(obj.format("b"))
    with pytest.warns(UserWarning, match="gone.png.*drawing it with its Kd alone"):
        mesh = raster.Mesh.from_obj(tmp_path / "b.obj")
    assert mesh.materials[1 if mesh.materials[0].name == "a" else 0].texture is None
    with pytest.warns(UserWarning, match="missing.png.*kd alone"):
        mat = raster.Material(kd=0.3, texture=tmp_path / "missing.png")
    assert mat.texture is None
    assert np.allclose(lit(quad(), mat).render(ORTHO, 8, 8, linear=True).linear, 0.3)
    with pytest.raises(ValueError, match="wrap must be 'repeat' or 'clamp'"):
        raster.Material(texture=tmp_path / "green.jpg", wrap="mirror")


def test_cli_texture_on_spot(tmp_path, capsys):
    spot = MODELS / "spot" / "spot_triangulated.obj"
    if not spot.exists():
        pytest.skip(f"the shared test model {spot} is absent")
    out = tmp_path / "spot.png"
    assert main(["render", str(spot), "-o", str(out), "--size", "64x64", "--texture", str(spot.parent / "spot_texture.png")]) == 0
    rgb = np.asarray(Image.open(out))
    drawn = rgb.max(axis=2) > 0
    # The cow's texture is orange and white with dark patches: far from the grey of an untextured render.
    assert len(np.unique(rgb[drawn], axis=0)) > 200 and (rgb[drawn][:, 0].astype(int) - rgb[drawn][:, 2]).mean() > 10
    assert main(["render", str(spot), "-o", str(out), "--size", "16x16", "--texture", str(tmp_path / "nope.png")]) == 0
    assert "raster: warning:" in capsys.readouterr().err
