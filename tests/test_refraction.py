"""SPEC.md 'Refraction': Snell's law, total internal reflection, the Fresnel
split, absorption and dispersion through transparent meshes, in the core
(through renders whose pixels have a closed form), in the NumPy reference
(its twin, which the core is held to), and against an exact ray-traced glass
sphere (``raster.analytic.exact_glass_sphere``). Scenes are unlit: opaque
backdrops are emissive (ke), so every pixel value is known exactly.

Float tolerances: the core works in float32, so a closed-form pixel value is
checked to 1e-5 (about 40 float32 ulps of a value near 1) unless a test says
otherwise."""

from __future__ import annotations

import math

import numpy as np
import pytest

import raster
from raster import analytic, reference

F32 = 1e-5
R0_CROWN = ((1.52 - 1.0) / (1.52 + 1.0)) ** 2  # 0.042 58: 4.26 % at normal incidence


# ---------------------------------------------------------------- scene helpers


def hexahedron(corners) -> raster.Mesh:
    """A closed convex mesh from 8 corners ordered (x0y0, x1y0, x1y1, x0y1) front then back,
    every triangle wound outwards, with flat normals (split at a 10 degree crease)."""
    c = np.asarray(corners, dtype=np.float64)
    quads = [(0, 1, 2, 3), (5, 4, 7, 6), (4, 0, 3, 7), (1, 5, 6, 2), (3, 2, 6, 7), (4, 5, 1, 0)]
    tris = []
    centre = c.mean(0)
    for a, b, cc, d in quads:
        for t in ((a, b, cc), (a, cc, d)):
            n = np.cross(c[t[1]] - c[t[0]], c[t[2]] - c[t[0]])
            tris.append(t if n @ (c[list(t)].mean(0) - centre) > 0 else (t[0], t[2], t[1]))
    return raster.Mesh(c.astype(np.float32), np.array(tris, dtype=np.uint32), crease_angle=10.0)


def slab(thickness, half=2.0, tilt_deg=0.0, front_z=0.0) -> raster.Mesh:
    """A square slab facing +z (front face at ``front_z``), rotated by ``tilt_deg`` about y."""
    corners = [(x, y, z) for z in (front_z, front_z - thickness) for x, y in ((-half, -half), (half, -half), (half, half), (-half, half))]
    a = math.radians(tilt_deg)
    rot = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    return hexahedron(np.asarray(corners) @ rot.T)


def wedge(alpha_deg, base=0.3, half=2.0) -> raster.Mesh:
    """A prism-like wedge: its front face z = 0 faces the camera, its back face is tilted by
    ``alpha_deg`` about y (thicker towards +x): the inside ray meets it at ``alpha``."""
    t = math.tan(math.radians(alpha_deg))
    corners = [(x, y, 0.0) for x, y in ((-half, -half), (half, -half), (half, half), (-half, half))]
    corners += [(x, y, -(base + (x + half) * t)) for x, y in ((-half, -half), (half, -half), (half, half), (-half, half))]
    return hexahedron(corners)


def quad(x0, x1, y0, y1, z) -> raster.Mesh:
    return raster.Mesh(np.float32([(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)]), np.uint32([[0, 1, 2], [0, 2, 3]]))


def emissive(c) -> raster.Material:
    return raster.Material(kd=0.0, ka=0.0, ks=0.0, ke=c)


def stripes(scene, z, period, half=6.0, light=(0.9, 0.9, 0.9), dark=(0.05, 0.05, 0.05)):
    """Vertical stripes of width period / 2 on a wall at depth z, light ones starting at x = 0."""
    k = 0
    x = -half
    while x < half:
        scene.add(quad(x, x + period / 2, -half, half, z), emissive(light if k % 2 == 0 else dark))
        x += period / 2
        k += 1


def ortho(height=2.0) -> raster.Camera:
    return raster.Camera.orthographic((0, 0, 10), height=height, near=0.0, far=40.0)


def linear(scene, camera, w, h, **kw) -> np.ndarray:
    return scene.render(camera, w, h, linear=True, **kw).linear.astype(np.float64)


def best_shift(a_row, b_row, max_shift=25):
    """The shift k (pixels) for which b[x] best matches a[x - k], over the interior."""
    n = len(a_row)
    errs = {k: np.abs(b_row[max_shift:n - max_shift] - a_row[max_shift - k:n - max_shift - k]).sum() for k in range(-max_shift, max_shift + 1)}
    return min(errs, key=errs.get)


# ------------------------------------------------------- interface math (the reference)


def test_vector_snell_against_hand_computed_directions():
    # 45 degrees from air into n = 1.5: sin_t = sin 45 / 1.5 = 0.471 405, cos_t = 0.881 917.
    I = np.array([[1.0, -1.0, 0.0]]) / math.sqrt(2)
    T, tir = reference.refract(I, np.array([[0.0, 1.0, 0.0]]), np.array([1 / 1.5]))
    assert not tir[0]
    np.testing.assert_allclose(T[0], [0.4714045, -0.8819171, 0.0], atol=1e-7)
    # eta = 1 bends nothing; normal incidence goes straight through.
    T, _ = reference.refract(I, np.array([[0.0, 1.0, 0.0]]), np.array([1.0]))
    np.testing.assert_allclose(T, I, atol=1e-15)


@pytest.mark.parametrize("n, degrees", [(1.33, 48.75), (1.52, 41.1)])
def test_critical_angle_below_refracts_above_reflects(n, degrees):
    crit = math.degrees(math.asin(1.0 / n))
    assert abs(crit - degrees) < 0.05  # the "about" figures, to their last quoted digit
    N = np.array([[0.0, 1.0, 0.0]])
    for delta, total in ((-0.05, False), (0.05, True)):
        a = math.radians(crit + delta)
        T, tir = reference.refract(np.array([[math.sin(a), -math.cos(a), 0.0]]), N, np.array([n]))
        assert tir[0] == total
        R, Tt = reference.fresnel("exact", np.array([math.cos(a)]), n, 1.0)
        assert (R[0] == 1.0) == total and (Tt[0] == 0.0) == total


def test_fresnel_normal_incidence_and_energy_conservation():
    R, T = reference.fresnel("exact", np.array([1.0]), 1.0, 1.52)
    assert abs(R[0] - 0.0426) < 5e-5 and abs(R[0] - R0_CROWN) < 1e-15
    cos = np.cos(np.radians([0.0, 20.0, 40.0, 60.0, 75.0, 89.0]))
    for n1, n2 in ((1.0, 1.52), (1.52, 1.0), (1.0, 1.33), (1.65, 1.33)):
        R, T = reference.fresnel("exact", cos, n1, n2)
        ok = R < 1.0  # below the critical angle
        # T from the transmission coefficients: R + T = 1 to float64 rounding.
        np.testing.assert_allclose((R + T)[ok], 1.0, atol=1e-12)
    R, T = reference.fresnel("schlick", np.array([1.0]), 1.0, 1.52)
    assert abs(R[0] - R0_CROWN) < 1e-15


# ------------------------------------------------------------ the core, closed forms


def test_core_fresnel_reflectance_at_normal_incidence_and_angles():
    """Glass over a black wall, a white environment: the pixel is exactly R(theta)
    (the reflection); with no wall, single-interface refraction shows R + T = 1.
    Only the middle of the image is checked: near its left edge the displaced ray
    lands off screen, where the screen-space lookup sees the environment instead."""
    for tilt in (0.0, 30.0, 60.0, 75.0):
        scene = raster.Scene(environment=1.0)
        scene.add(slab(0.5, half=8.0, tilt_deg=tilt), raster.Material.glass(1.52))
        scene.add(quad(-20, 20, -20, 20, -5.0), emissive(0.0))
        c = linear(scene, ortho(4.0), 32, 32)[8:24, 8:24]
        R, T = reference.fresnel("exact", np.array([math.cos(math.radians(tilt))]), 1.0, 1.52)
        np.testing.assert_allclose(c, R[0], atol=F32)
        if tilt == 0.0:
            np.testing.assert_allclose(c, 0.0426, atol=5e-5)
        open_scene = raster.Scene(environment=1.0)
        open_scene.add(slab(0.5, half=8.0, tilt_deg=tilt), raster.Material.glass(1.52))
        np.testing.assert_allclose(linear(open_scene, ortho(4.0), 16, 16, refraction="single"), 1.0, atol=F32)
        # Two interfaces: R + T T' (the exit's reflection is not followed).
        _, T2 = reference.fresnel("exact", np.array([math.cos(math.asin(math.sin(math.radians(tilt)) / 1.52))]), 1.52, 1.0)
        np.testing.assert_allclose(linear(open_scene, ortho(4.0), 16, 16), R[0] + T[0] * T2[0], atol=F32)


@pytest.mark.parametrize("n", [1.33, 1.52])
def test_core_refracts_out_just_below_the_critical_angle(n):
    """A wedge whose back face meets the inside ray at alpha, a degree below the
    critical angle: the light leaves through it, R0 + T0 T(alpha) of a white environment."""
    crit = math.degrees(math.asin(1.0 / n))
    R0, T0 = (v[0] for v in reference.fresnel("exact", np.array([1.0]), 1.0, n))
    below = raster.Scene(environment=1.0)
    below.add(wedge(crit - 1.0), raster.Material.glass(n))
    c = linear(below, ortho(1.0), 16, 16)
    _, T_exit = reference.fresnel("exact", np.array([math.cos(math.radians(crit - 1.0))]), n, 1.0)
    assert T_exit[0] > 0.2
    np.testing.assert_allclose(c, R0 + T0 * T_exit[0], atol=F32)


@pytest.mark.parametrize("n", [1.33, 1.52])
def test_core_reflects_totally_just_above_the_critical_angle(n):
    """Light meeting a medium of relative index 1/n (glass to air, or water to air) at
    the critical angle arcsin(1/n) plus a degree reflects totally: the pixel is exactly
    the white environment. A degree below, the rest is refracted into the (thin) medium,
    leaves it parallel to the view ray and meets the black wall behind: the pixel is
    R(theta) < 1 exactly."""
    crit = math.degrees(math.asin(1.0 / n))
    seen = {}
    for delta in (-1.0, 1.0):
        scene = raster.Scene(environment=1.0)
        scene.add(slab(0.05, half=4.0, tilt_deg=crit + delta), raster.Material.glass(1.0 / n))
        scene.add(quad(-9, 9, -9, 9, -5.0), emissive(0.0))
        seen[delta] = linear(scene, ortho(4.0), 32, 32)[12:20, 12:20]
    np.testing.assert_allclose(seen[1.0], 1.0, atol=F32)
    R, _ = reference.fresnel("exact", np.array([math.cos(math.radians(crit - 1.0))]), 1.0, 1.0 / n)
    assert R[0] < 0.8
    np.testing.assert_allclose(seen[-1.0], R[0], atol=F32)


def test_eta_one_bends_nothing():
    for camera in (ortho(2.0), raster.Camera.perspective((0.3, 0.2, 6.0), fov=30)):
        plain = raster.Scene(environment="checker")
        stripes(plain, -3.0, 0.3)
        glass = raster.Scene(environment="checker")
        glass.add(raster.Mesh.uv_sphere(0.9, 32, 16), raster.Material.glass(1.0))
        stripes(glass, -3.0, 0.3)
        np.testing.assert_allclose(linear(glass, camera, 64, 64), linear(plain, camera, 64, 64), atol=F32)


def test_slab_displaces_the_background_without_bending_its_lines():
    """Orthographic, a slab of thickness t tilted by theta about y: the background
    is shifted sideways by t sin(theta - theta_t) / cos(theta_t), the same on every row."""
    t, theta, n, w = 0.5, 30.0, 1.5, 200
    # Stripes 30 pixels wide: a shift is found without ambiguity within 25 pixels.
    plain = raster.Scene()
    stripes(plain, -2.0, 0.6)
    glass = raster.Scene()
    glass.add(slab(t, half=3.0, tilt_deg=theta, front_z=0.5), raster.Material.glass(n))
    stripes(glass, -2.0, 0.6)
    a = linear(plain, ortho(2.0), w, w)[..., 0]
    b = linear(glass, ortho(2.0), w, w)[..., 0]
    th, tt = math.radians(theta), math.asin(math.sin(math.radians(theta)) / n)
    expected = t * math.sin(th - tt) / math.cos(tt) * w / 2.0  # pixels (2 units across)
    shifts = {best_shift(a[y], b[y]) for y in range(20, w - 20, 10)}
    # Every row shifts alike (lines stay straight); by the closed form to a pixel
    # (the shift is measured in whole pixels). The content moves towards +x: the
    # ray bends towards -x inside, so pixel x sees the wall at x - shift.
    assert len(shifts) == 1, shifts
    assert abs(shifts.pop() - expected) <= 1.0, expected


def test_glass_sphere_inverts_the_background_like_a_lens():
    """A ball lens (focal length n R / 2 (n - 1) = 1.46 from the centre) before a wall 4
    units behind: the wall's red left half is seen on the right of the sphere. (The
    view is wide enough that the rays checked land on screen, where the opaque
    image is looked up.)"""
    scene = raster.Scene()
    scene.add(raster.Mesh.uv_sphere(1.0, 64, 32), raster.Material.glass(1.52))
    scene.add(quad(-9, 0, -9, 9, -4.0), emissive((1.0, 0.0, 0.0)))
    scene.add(quad(0, 9, -9, 9, -4.0), emissive((0.0, 0.0, 1.0)))
    w = 160
    c = linear(scene, ortho(4.0), w, w)
    row = c[w // 2]
    x = (np.arange(w) + 0.5) / w * 4.0 - 2.0
    right = (x > 0.1) & (x < 0.5)
    left = (x < -0.1) & (x > -0.5)
    assert (row[right, 0] > 5 * row[right, 2]).all(), "the right of the sphere should see the red left half"
    assert (row[left, 2] > 5 * row[left, 0]).all()
    outside = np.abs(x) > 1.05
    assert (row[outside & (x > 0), 2] == 1.0).all() and (row[outside & (x < 0), 0] == 1.0).all()


def test_doubling_thickness_multiplies_transmission_by_exp_minus_beta_d():
    beta, d = np.array([0.5, 1.0, 2.0]), 0.4
    R0, T0 = (v[0] for v in reference.fresnel("exact", np.array([1.0]), 1.0, 1.52))
    seen = []
    for thickness in (d, 2 * d):
        scene = raster.Scene(environment=1.0)
        scene.add(slab(thickness), raster.Material.glass(1.52, absorption=tuple(beta)))
        seen.append(linear(scene, ortho(1.0), 8, 8).reshape(-1, 3) - R0)
    np.testing.assert_allclose(seen[0], np.broadcast_to(T0 * T0 * np.exp(-beta * d), seen[0].shape), atol=F32)
    np.testing.assert_allclose(seen[1] / seen[0], np.broadcast_to(np.exp(-beta * d), seen[0].shape), rtol=1e-4)


def test_dispersion_orders_the_channels_through_a_wedge():
    glass = raster.Material.glass(cauchy=(1.5, 0.05))
    n_r, n_g, n_b = glass.ior
    assert n_r < n_g < n_b
    assert abs(n_g - (1.5 + 0.05 / 0.55**2)) < 1e-6
    w = 240

    def stripe_centres(material):
        scene = raster.Scene()
        scene.add(wedge(20.0), material)
        scene.add(quad(-9, 9, -9, 9, -3.0), emissive(0.0))
        scene.add(quad(-0.05, 0.05, -9, 9, -2.99), emissive(1.0))
        row = linear(scene, ortho(4.0), w, w)[w // 2]
        return [float((row[:, k] * np.arange(w)).sum() / row[:, k].sum()) for k in range(3)]

    straight = stripe_centres(raster.Material.glass(1.0))
    r, g, b = (c - straight[0] for c in stripe_centres(glass))
    # The wedge is thicker towards +x: light bends towards -x, blue most; a few pixels apart.
    assert r < -1.0 and g < r - 1.0 and b < g - 1.0, (r, g, b)
    one = stripe_centres(raster.Material.glass(n_g))
    assert max(one) - min(one) < 1e-6


# --------------------------------------------------------------- the reference twin


def twin_scenes():
    dispersive = raster.Material.glass(cauchy=(1.5, 0.02), absorption=(0.1, 0.3, 0.6))
    for env in ("checker", "sky", (0.2, 0.5, 0.7)):
        scene = raster.Scene(environment=env, background=0.3)
        scene.add(raster.Mesh.uv_sphere(1.0, 40, 20), dispersive)
        stripes(scene, -2.5, 0.5)
        yield f"sphere-{env}", scene
    scene = raster.Scene(environment="sky")
    scene.add(slab(0.4, half=1.0, tilt_deg=25.0), raster.Material.glass("water", fresnel="schlick", absorption=0.3))
    scene.add(raster.Mesh.torus(1.2, 0.3, 32, 16), raster.Material(kd=(0.8, 0.5, 0.2)))
    scene.add_light(raster.DirectionalLight((-1, -1, -1)))
    yield "slab-torus", scene


@pytest.mark.parametrize("refraction", ["none", "single", "double"])
def test_core_matches_the_reference(refraction):
    """The same passes in float32 (core) and float64 (reference): the linear colours
    agree to 1/4 level on 99.5 % of pixels; a looked-up point rounding into a
    neighbouring pixel may move a few pixels further (bounded only by the image's range)."""
    cameras = [raster.Camera.orthographic((0, 0.5, 5), height=2.6), raster.Camera.perspective((0.4, 0.3, 4.5), fov=40)]
    for name, scene in twin_scenes():
        for camera in cameras:
            a = linear(scene, camera, 72, 60, refraction=refraction)
            b = reference.render(scene, camera, 72, 60, linear=True, refraction=refraction).linear
            diff = np.abs(a - b).max(-1) * 255
            assert np.isfinite(a).all()
            assert (diff <= 0.25).mean() >= 0.995, (name, camera, np.sort(diff)[-10:])


# ------------------------------------------------------- accuracy against the exact sphere


def test_accuracy_against_the_exact_ray_traced_sphere():
    """Mean error (levels) over the pixels both cover, for each approximation; two
    interfaces must beat one, which must beat none, and two stays within 2 levels on
    average at this size (measured: about 0.8 at 256 x 256, see docs/refraction.md)."""
    glass = raster.Material.glass(1.52, absorption=0.2)
    scene = raster.Scene(environment="sky", background=0.3)
    scene.add(raster.Mesh.uv_sphere(1.0, 128, 64), glass)
    camera = raster.Camera.perspective((0.0, 0.3, 4.0), fov=35)
    w = 128
    exact = analytic.exact_glass_sphere(scene, camera, w, w, glass)
    errors = {}
    for mode in ("none", "single", "double"):
        frame = scene.render(camera, w, w, linear=True, refraction=mode, depth=True)
        both = np.isfinite(exact).all(-1) & (frame.depth == np.inf)  # glass only: no opaque surface
        drawn = (frame.linear != np.float32(0.3)).any(-1)
        both &= drawn
        errors[mode] = float(np.abs(frame.linear[both] - exact[both]).mean() * 255)
    assert errors["double"] < errors["single"] < errors["none"], errors
    assert errors["double"] < 2.0, errors


# ------------------------------------------------------------------ scenes, inputs


def test_scenes_without_glass_are_unchanged():
    scene = raster.Scene(lights=[raster.DirectionalLight((-1, -1, -1))])
    scene.add(raster.Mesh.uv_sphere(1.0, 24, 12))
    env = raster.Scene(lights=[raster.DirectionalLight((-1, -1, -1))], environment="sky")
    env.add(raster.Mesh.uv_sphere(1.0, 24, 12))
    camera = raster.Camera.perspective((0, 0, 4))
    base = scene.render(camera, 48, 48, linear=True)
    for s, mode in ((scene, "none"), (env, "double"), (env, "single")):
        f = s.render(camera, 48, 48, linear=True, refraction=mode)
        assert np.array_equal(f.rgb, base.rgb) and np.array_equal(f.linear, base.linear)
    assert not scene.has_transparent()
    assert "no refraction passes" in scene.explain(camera, 48, 48)


def test_bad_input_is_a_clear_error(tmp_path):
    for kwargs, words in (
        ({"ior": 0.0}, "index of refraction"),
        ({"ior": float("nan")}, "index of refraction"),
        ({"ior": (1.5, -1.0, 1.5)}, "index of refraction"),
        ({"absorption": -0.1}, "absorption"),
        ({"ior": "glassy"}, "preset"),
        ({"fresnel": "fast"}, "fresnel"),
        ({"cauchy": (1.5, -0.1)}, "Cauchy"),
    ):
        with pytest.raises(ValueError, match=words):
            raster.Material.glass(**kwargs)
    with pytest.raises(FileNotFoundError, match="nowhere.png"):
        raster.Scene(environment=tmp_path / "nowhere.png")
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png at all")
    with pytest.raises(OSError, match="bad.png"):
        raster.Scene(environment=str(bad))
    with pytest.raises(ValueError, match="environment colour"):
        raster.Scene(environment=(-1.0, 0.0, 0.0))
    with pytest.raises(TypeError, match="environment"):
        raster.Scene(environment=object())
    scene = raster.Scene()
    scene.add(raster.Mesh.uv_sphere(), raster.Material.glass())
    with pytest.raises(ValueError, match="refraction"):
        scene.render(raster.Camera.perspective((0, 0, 4)), 8, 8, refraction="triple")


def test_extreme_glass_never_makes_nan_pixels():
    camera = raster.Camera.perspective((0.2, 0.1, 3.0))
    for material in (raster.Material.glass(1e-3), raster.Material.glass(1e4, absorption=1e30), raster.Material.glass(1.5, absorption=1e-30)):
        scene = raster.Scene(environment="checker")
        scene.add(raster.Mesh.uv_sphere(1.0, 16, 8), material)
        scene.add(quad(-0.5, 0.5, -0.5, 0.5, 0.0), material)  # an open glass sheet inside it
        f = scene.render(camera, 32, 32, linear=True)
        assert np.isfinite(f.linear).all()


def test_png_environment_is_seen_through_the_glass(tmp_path):
    path = tmp_path / "env.png"
    raster.write_png(path, np.full((8, 16, 3), 200, dtype=np.uint8))
    scene = raster.Scene(environment=path)
    assert scene.environment == path
    scene.add(slab(0.5), raster.Material.glass(1.52))
    R0, T0 = R0_CROWN, 1.0 - R0_CROWN
    # Texels are used as given (linear): 200 / 255.
    np.testing.assert_allclose(linear(scene, ortho(1.0), 8, 8), (R0 + T0 * T0) * 200 / 255, atol=F32)


def test_mtl_transparency_rules(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl wall\nKd 1 1 1\nNi 1.5\nnewmtl window\nKd 1 1 1\nd 0.3\nNi 1.33\nnewmtl tr\nTr 0.8\nnewmtl four\nillum 4\n")
    obj = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\n" + "".join(f"usemtl {m}\nf 1 2 3\n" for m in ("wall", "window", "tr", "four"))
    (tmp_path / "m.obj").write_text(obj)
    mats = {m.name: m for m in raster.Mesh.from_obj(tmp_path / "m.obj").materials}
    assert not mats["wall"].transparent and mats["wall"].ior is None
    assert mats["window"].ior == pytest.approx((1.33,) * 3)
    assert mats["tr"].transparent and mats["four"].transparent
    assert mats["tr"].ior == pytest.approx((1.52,) * 3)  # no Ni: light crown glass


def test_cornell_box_walls_with_ni_are_not_glass(models_dir):
    mesh = raster.Mesh.from_obj(models_dir / "cornell_box" / "CornellBox-Original.obj")
    assert mesh.materials and not any(m.transparent for m in mesh.materials)


def test_presets_and_api():
    assert raster.IOR_PRESETS["water"] == 1.33 and raster.IOR_PRESETS["air"] == 1.00029
    assert raster.IOR_PRESETS["crown"] == 1.52 and raster.IOR_PRESETS["heavy_crown"] == 1.65
    m = raster.Material.glass("heavy_crown", absorption=(0.1, 0.2, 0.3), fresnel="schlick")
    assert m.ior == pytest.approx((1.65,) * 3) and m.fresnel == "schlick" and m.transparent
    assert "Material.glass" in repr(m)
    assert raster.Material().ior is None and not raster.Material().transparent
    scene = raster.Scene(environment="sky")
    scene.add(raster.Mesh.uv_sphere(), m)
    assert scene.has_transparent()
    assert "back-face and a front-face pass" in scene.explain(raster.Camera.perspective((0, 0, 4)), 16, 16)


def test_refraction_demo_bends_light():
    """The demo's glass is drawn by the refraction passes: bending changes the image."""
    from raster.demo import refraction_camera, refraction_scene, render_refraction_demo

    scene = refraction_scene()
    assert scene.has_transparent()
    image = render_refraction_demo(96, 64)
    straight = scene.render(refraction_camera(), 96, 64, refraction="none").rgb
    assert (np.abs(image.astype(int) - straight).max(-1) > 20).sum() > 100
