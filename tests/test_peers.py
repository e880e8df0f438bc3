"""raster.peers: the llvmpipe peer's CPU-side pieces everywhere, and its
images against raster's where Mesa's EGL and moderngl are installed (the
tests that need them are skipped, with the reason, elsewhere)."""

from __future__ import annotations

import builtins

import numpy as np
import pytest

import raster
from raster import peers


def test_flat_vertices_carry_the_centroid_and_face_normal():
    """Every corner of a triangle gets its own position and the triangle's
    centroid and unit face normal (counter-clockwise: +z here)."""
    positions = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0, 0, 3]], dtype=np.float32)
    indices = np.array([[0, 1, 2], [0, 3, 1]], dtype=np.uint32)
    v = peers.flat_vertices(positions, indices)
    assert v.shape == (6, 9) and v.dtype == np.float32
    assert np.allclose(v[:3, :3], positions[[0, 1, 2]])
    assert np.allclose(v[:3, 3:6], [2 / 3, 2 / 3, 0]) and np.allclose(v[:3, 6:], [0, 0, 1])
    assert np.allclose(v[3:, 6:], [0, 1, 0])  # (0,0,3) then (2,0,0): cross((0,0,3), (2,0,0)) = +y


def test_light_arrays():
    lights = [raster.PointLight((1, 2, 3), diffuse=0.5, attenuation=(1, 0.5, 0.25), range=4.0), raster.DirectionalLight((0, 0, -2), ambient=0.1)]
    a = peers.light_arrays(lights)
    assert np.allclose(a["light_position"][0], [1, 2, 3, 1]) and np.allclose(a["light_position"][1], [0, 0, 1, 0])
    assert np.allclose(a["light_attenuation"][0], [1, 0.5, 0.25]) and a["light_range"][0] == 4.0 and a["light_range"][1] < 0
    assert np.allclose(a["light_diffuse"][0], 0.5) and np.allclose(a["light_ambient"][1], 0.1)
    assert a["light_position"].shape == (2, 4)  # a slot a light: the program's arrays are as long
    assert peers.light_arrays([])["light_position"].shape == (1, 4)  # GLSL has no empty arrays


def test_shader_sources_put_the_lighting_where_it_runs():
    lighting = peers.Lighting(1, True, True, False)
    for shading in ("flat", "gouraud"):
        vertex, fragment = peers.shader_sources(shading, lighting)
        assert "vec3 shade(" in vertex and "vec3 shade(" not in fragment
    vertex, fragment = peers.shader_sources("phong", lighting)
    assert "vec3 shade(" in fragment and "vec3 shade(" not in vertex


def test_programs_are_made_for_the_scene_lighting():
    """The light count and switches are constants; attenuation is compiled in
    only where some point light has it or a range."""
    plain = raster.PointLight((1, 2, 3))
    assert peers.Lighting.of([plain], True, True) == peers.Lighting(1, True, True, False)
    assert peers.Lighting.of([plain, raster.DirectionalLight((0, 0, -1))], False, False) == peers.Lighting(2, False, False, False)
    assert peers.Lighting.of([raster.PointLight((1, 2, 3), attenuation=(1, 0.1, 0))], True, True).attenuated
    assert peers.Lighting.of([raster.PointLight((1, 2, 3), range=5.0)], True, True).attenuated
    assert not peers.Lighting.of([raster.DirectionalLight((0, 0, -1))], True, True).attenuated
    glsl = peers.Lighting(3, False, True, True).glsl()
    for line in ("const int NUM_LIGHTS = 3;", "const int LIGHT_SLOTS = 3;", "const bool local_viewer = false;", "const bool blinn = true;", "const bool attenuated = true;"):
        assert line in glsl, line
    assert "const int LIGHT_SLOTS = 1;" in peers.Lighting(0, True, True, False).glsl()


def test_missing_moderngl_is_a_clear_error(monkeypatch):
    real_import = builtins.__import__

    def no_moderngl(name, *args, **kwargs):
        if name == "moderngl":
            raise ImportError("No module named 'moderngl'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(peers, "_CONTEXT", None)
    monkeypatch.setattr(builtins, "__import__", no_moderngl)
    with pytest.raises(peers.PeerUnavailable, match="moderngl is not installed"):
        peers.llvmpipe(threads=1)


@pytest.fixture(scope="module")
def gl():
    try:
        return peers.llvmpipe(threads=2)
    except peers.PeerUnavailable as e:
        pytest.skip(f"llvmpipe is not available here: {e}")


def sphere_scene(rings=12):
    scene = raster.Scene(lights=[raster.PointLight((2.0, 3.0, 4.0), attenuation=(1.0, 0.02, 0.01))], ambient=0.15)
    scene.add(raster.Mesh.uv_sphere(1.0, 2 * rings, rings), raster.Material(kd=(0.75, 0.45, 0.3), ks=0.6, shininess=100))
    return scene


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("specular", ["blinn", "phong"])
def test_llvmpipe_draws_what_raster_draws(gl, shading, specular):
    """The same mesh, camera and lighting: llvmpipe covers the same pixels as
    raster (both sample pixel centres with 8 sub-pixel bits; at most 0.2% of the
    silhouette may differ) and, where both cover, its unclamped colours agree to
    1 level (float32 shading in a different order; measured: 0.3) at 99.5% of
    the pixels. Flat shading may differ more at a few pixels where a back face
    and a front face meet at the silhouette and the depth tests (24-bit in GL)
    pick differently. The 8-bit frame is the clamped one."""
    assert_llvmpipe_agrees(gl, sphere_scene(), raster.Camera.perspective((0.5, 0.9, 3.6), fov=40.0, near=0.5, far=20.0), shading, specular)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize(
    "lights, orthographic",
    [
        ([raster.PointLight((2.0, 3.0, 4.0))], False),  # unattenuated: no attenuation compiled in
        ([raster.PointLight((2.0, 3.0, 4.0), range=6.0), raster.DirectionalLight((-1.0, -0.5, -1.0), diffuse=0.4)], False),
        ([raster.DirectionalLight((-1.0, -0.5, -1.0))], True),  # no local viewer
        ([], False),  # ambient alone: no light loop
    ],
)
def test_llvmpipe_programs_made_for_each_lighting_draw_what_raster_draws(gl, shading, lights, orthographic):
    """Each program the peer compiles for a scene's lighting (`Lighting`), with
    the same tolerances as the test above."""
    scene = raster.Scene(lights=lights, ambient=0.15)
    scene.add(raster.Mesh.uv_sphere(1.0, 24, 12), raster.Material(kd=(0.75, 0.45, 0.3), ks=0.6, shininess=100))
    if orthographic:
        camera = raster.Camera.orthographic((0.5, 0.9, 3.6), height=2.6, near=0.5, far=20.0)
    else:
        camera = raster.Camera.perspective((0.5, 0.9, 3.6), fov=40.0, near=0.5, far=20.0)
    assert_llvmpipe_agrees(gl, scene, camera, shading, "blinn")


def assert_llvmpipe_agrees(gl, scene, camera, shading, specular):
    w, h = 160, 120
    ours = scene.render(camera, w, h, shading=shading, specular=specular, linear=True, depth=True)
    glscene = gl.scene(scene)
    try:
        theirs = glscene.render(camera, w, h, shading, specular, linear=True)
        rgb = glscene.render(camera, w, h, shading, specular).rgb
    finally:
        glscene.release()
    covered = np.isfinite(ours.depth)
    assert covered.sum() > 0.3 * w * h
    assert (covered != theirs.covered).sum() <= 0.002 * covered.sum()
    both = covered & theirs.covered
    diff = np.abs(theirs.linear - ours.linear).max(-1)[both] * 255
    assert np.percentile(diff, 99.5) < 1.0, f"99.5th percentile {np.percentile(diff, 99.5):.2f} levels"
    assert rgb.shape == (h, w, 3) and rgb.dtype == np.uint8
    assert (np.abs(rgb.astype(int) - ours.rgb.astype(int)).max(-1)[both] <= 1).mean() > 0.995
    assert (rgb[~theirs.covered] == 0).all()  # the background


def test_llvmpipe_face_culling_draws_the_same_closed_sphere(gl):
    """GL's face culling on a closed mesh seen from outside, as raster culls its
    hidden back faces by itself: the same image, but at the few silhouette pixels
    where a back and a front face tie in GL's 24-bit depth (at most 0.2% of them)."""
    scene, camera = sphere_scene(), raster.Camera.perspective((0.5, 0.9, 3.6), fov=40.0, near=0.5, far=20.0)
    assert peers.hidden_back_faces_culled(scene, camera, 160, 120)
    opened = raster.Scene(lights=scene.lights)
    sphere = scene.meshes[0][0]
    opened.add(raster.Mesh(sphere.positions, sphere.indices[1:]))
    assert not peers.hidden_back_faces_culled(opened, camera, 160, 120)
    glscene = gl.scene(scene)
    try:
        for shading in ("flat", "gouraud", "phong"):
            drawn = glscene.render(camera, 160, 120, shading).rgb
            culled = glscene.render(camera, 160, 120, shading, cull_back_faces=True).rgb
            covered = (drawn != 0).any(-1)
            assert covered.sum() > 0.3 * 160 * 120
            assert (drawn != culled).any(-1).sum() <= 0.002 * covered.sum(), shading
    finally:
        glscene.release()


def test_llvmpipe_keeps_its_thread_count(gl):
    with pytest.raises(peers.PeerUnavailable, match="LP_NUM_THREADS"):
        peers.llvmpipe(threads=gl.threads + 1)


def test_llvmpipe_refuses_spot_lights(gl):
    scene = raster.Scene(lights=[raster.SpotLight((0, 3, 0), (0, -1, 0))])
    scene.add(raster.Mesh.cube())
    with pytest.raises(peers.PeerUnsupported, match="spot"):
        gl.scene(scene)


def test_llvmpipe_refuses_instance_transforms(gl):
    scene = raster.Scene(lights=[raster.PointLight((0, 3, 0))])
    scene.add(raster.Mesh.cube(), raster.Material(), transform=raster.transform.translate((1, 0, 0)))
    with pytest.raises(peers.PeerUnsupported, match="instance transforms"):
        gl.scene(scene)
