"""Both renderers against closed-form answers: SPEC.md's equations evaluated by
hand on the exact surface, and the seed lecture's qualitative claims about
the three shading modes, measured.

Every test runs twice, on the Rust core (``Scene.render``) and on the NumPy
reference (``raster.reference.render``). The truth is computed from the
camera's public parameters (an independent pinhole model,
``raster.analytic.rays`` and ``project``) and SPEC.md's formulas; nothing is
read back from either renderer's internals. Values are compared on the unclamped ``linear`` output.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import raster
import raster.reference
from raster.analytic import hit_unit_sphere, project, rays, unit

RENDERERS = {
    "core": lambda scene, *args, **kw: scene.render(*args, **kw),
    "reference": raster.reference.render,
}


@pytest.fixture(params=sorted(RENDERERS))
def render(request):
    return RENDERERS[request.param]


# ------------------------------------------------------------- exact geometry
# The pinhole model and the exact sphere live in raster.analytic (the
# benchmark's ground truth uses them too).


def lambert_scene(mesh, to_light, kd=0.8):
    """Diffuse only: ks = 0, ka = 0 and no ambient light anywhere."""
    scene = raster.Scene(lights=[raster.DirectionalLight(tuple(-np.asarray(to_light)))], ambient=0.0)
    scene.add(mesh, raster.Material(kd=kd, ka=0.0, ks=0.0))
    return scene


# ------------------------------------------------------------------- Lambert


def test_lambert_on_a_sphere_matches_the_exact_normal(render):
    """Phong shading of a tessellated unit sphere under a directional light,
    against ``kd Ld max(N.L, 0)`` with N the exact sphere's normal where the
    pixel-centre ray meets it (pixels whose ray misses it are excluded).

    The mesh departs from the sphere by ``(1 - cos(D/2))``, ``D = pi / rings``
    the angular size of a facet, so the interpolated normals and the points
    they are lit at are off by O(D^2): the mean error is bounded by
    ``kd D^2 / 4`` (measured ~kd D^2 / 7), the worst by ``2 kd D^2`` where the
    surface faces the camera (N.V > 0.2; towards the silhouette the ray meets
    the facet far from where it meets the sphere), and halving D must cut the
    mean error by at least 3x (second order: 4x).
    """
    width = height = 128
    to_light = unit((0.4, 0.6, 1.0))
    camera = raster.Camera.perspective((0.3, 0.5, 3.5), fov=40.0)
    origin, direction = rays(camera, width, height)
    p = hit_unit_sphere(origin, direction)
    truth = 0.8 * np.maximum(p @ to_light, 0.0)
    facing = -(p * direction).sum(-1)
    means = {}
    for rings in (32, 64):
        frame = render(lambert_scene(raster.Mesh.uv_sphere(1.0, 2 * rings, rings), to_light), camera, width, height, linear=True, depth=True)
        both = np.isfinite(frame.depth) & np.isfinite(truth)
        assert both.sum() > 0.45 * width * height
        err = np.abs(frame.linear[..., 0] - truth)
        d2 = (math.pi / rings) ** 2
        means[rings] = err[both].mean()
        worst_facing = err[both & (facing > 0.2)].max()
        assert means[rings] < 0.8 * d2 / 4, f"rings={rings}: mean error {means[rings]:.2e} above kd D^2/4 = {0.8 * d2 / 4:.2e}"
        assert worst_facing < 2 * 0.8 * d2, f"rings={rings}: worst error {worst_facing:.2e} above 2 kd D^2 = {1.6 * d2:.2e}"
        # The same pixel values land in rgb, clamped and rounded.
        rgb = frame.rgb[..., 0][both].astype(int)
        assert np.abs(rgb - np.floor(np.clip(frame.linear[..., 0][both], 0, 1) * 255 + 0.5)).max() == 0
    assert means[32] / means[64] > 3.0, f"mean error {means[32]:.2e} -> {means[64]:.2e}: not second order"


# ---------------------------------------------------------------- highlights


def specular_only(mesh, light, shininess=200.0):
    scene = raster.Scene(lights=[light], ambient=0.0)
    scene.add(mesh, raster.Material(kd=0.0, ka=0.0, ks=1.0, shininess=shininess))
    return scene


def brightest_pixel_centre(frame):
    j, i = np.unravel_index(np.argmax(frame.linear[..., 0]), frame.linear.shape[:2])
    return np.array([i + 0.5, j + 0.5])


def test_blinn_highlight_is_where_n_equals_h(render):
    """Directional light, infinite viewer (orthographic camera): V and L are
    the same everywhere, so H = normalize(V + L) is too, and N.H = 1 on the unit
    sphere at the point P = H exactly. The brightest pixel (ks only, p = 200,
    a finely tessellated sphere) is within one pixel of P's projection."""
    width = height = 128
    to_light = unit((0.5, 0.6, 0.4))
    camera = raster.Camera.orthographic((0.0, 0.0, 5.0), height=2.4)
    v = unit(np.array(camera.eye) - np.array(camera.target))
    h = unit(v + to_light)
    scene = specular_only(raster.Mesh.uv_sphere(1.0, 128, 64), raster.DirectionalLight(tuple(-to_light)))
    frame = render(scene, camera, width, height, shading="phong", specular="blinn", local_viewer=False, linear=True)
    offset = brightest_pixel_centre(frame) - project(camera, h, width, height)
    assert np.abs(offset).max() <= 1.0, f"brightest pixel {offset} pixels from the point where N = H"
    assert frame.linear[..., 0].max() > 0.99  # the peak of ks max(N.H, 0)^p is ks


def test_phong_highlight_is_where_r_meets_v(render):
    """Point light and local viewer (perspective camera): V and L change over
    the sphere, so the point where R = 2 (N.L) N - L is aligned with V is found
    by a fine search over the exact sphere (a 401 x 401 grid in latitude and
    longitude, refined six times around the best point). The brightest pixel
    (ks only, p = 200, Phong's specular model) is within one pixel of it."""
    width = height = 128
    eye, light = np.array([0.4, 0.3, 3.0]), np.array([2.0, 2.5, 1.5])
    lo, hi = np.array([0.0, -math.pi]), np.array([math.pi, math.pi])
    for _ in range(6):
        theta, phi = np.meshgrid(np.linspace(lo[0], hi[0], 401), np.linspace(lo[1], hi[1], 401), indexing="ij")
        n = np.stack([np.sin(theta) * np.sin(phi), np.cos(theta), np.sin(theta) * np.cos(phi)], axis=-1)
        v, l = unit(eye - n), unit(light - n)
        n_dot_l = (n * l).sum(-1)
        r_dot_v = ((2 * n_dot_l[..., None] * n - l) * v).sum(-1)
        r_dot_v = np.where((n_dot_l > 0) & ((n * v).sum(-1) > 0), r_dot_v, -2.0)
        k = np.unravel_index(np.argmax(r_dot_v), r_dot_v.shape)
        step = (hi - lo) / 100
        best, lo, hi = n[k], np.array([theta[k], phi[k]]) - step, np.array([theta[k], phi[k]]) + step
    assert r_dot_v[k] > 1 - 1e-9  # R and V are aligned there
    camera = raster.Camera.perspective(tuple(eye), fov=40.0)
    scene = specular_only(raster.Mesh.uv_sphere(1.0, 128, 64), raster.PointLight(tuple(light)))
    frame = render(scene, camera, width, height, shading="phong", specular="phong", local_viewer=True, linear=True)
    offset = brightest_pixel_centre(frame) - project(camera, best, width, height)
    assert np.abs(offset).max() <= 1.0, f"brightest pixel {offset} pixels from the point where R = V"


# ------------------------------------------------------- lights on a plane


def plane_from_above(size=4.0, width=128, height=128):
    """A single-quad plane in y = 0 under an orthographic camera looking down,
    framed so that its corners fall on pixel corners (exact under the 1/256
    snap): pixel (i, j) sees the plane point of the ray through its centre."""
    camera = raster.Camera.orthographic((0.0, 5.0, 0.0), up=(0.0, 0.0, -1.0), height=size)
    origin, direction = rays(camera, width, height)
    p = origin + (-origin[..., 1] / direction[..., 1])[..., None] * direction
    return raster.Mesh.plane(size, 1), camera, p


def test_point_light_attenuation_along_a_row(render):
    """``kd N.L / (c + l d + q d^2)`` at every pixel of rows through and away
    from the light's foot, and 0 beyond the light's range. Exact up to float32
    rounding in the core: relative 1e-5 (measured: 5e-7)."""
    width = height = 128
    mesh, camera, p = plane_from_above()
    light, (c, l, q), kd = np.array([0.3, 1.0, -0.2]), (0.5, 0.8, 1.5), 0.7
    to = light - p
    d = np.linalg.norm(to, axis=-1)
    truth = kd * (to[..., 1] / d) / (c + l * d + q * d * d)
    for light_range in (None, 1.6):
        scene = raster.Scene(lights=[raster.PointLight(tuple(light), attenuation=(c, l, q), range=light_range)], ambient=0.0)
        scene.add(mesh, raster.Material(kd=kd, ka=0.0, ks=0.0))
        frame = render(scene, camera, width, height, shading="phong", linear=True, depth=True)
        assert np.isfinite(frame.depth).all()
        expect = truth if light_range is None else np.where(d > light_range, 0.0, truth)
        row_of_light = int(project(camera, light * [1, 0, 1], width, height)[1])
        for row in (row_of_light, 5, 120):
            got = frame.linear[row, :, 0]
            assert np.allclose(got, expect[row], rtol=1e-5, atol=1e-7), f"row {row}, range {light_range}: worst {np.abs(got - expect[row]).max():.2e}"
        if light_range is not None:
            assert (d > light_range).any() and (d <= light_range).any()


@pytest.mark.parametrize("inner, outer, falloff", [(30.0, 60.0, 1.0), (30.0, 60.0, 3.0), (40.0, 40.0, 1.0)])
def test_spot_light_cone_on_a_plane(render, inner, outer, falloff):
    """A spot at height h pointing straight down: dividing each pixel by
    ``kd N.L`` (no attenuation) leaves the spot factor S. The lit disc
    (S > 0) is exactly the pixels within ``h tan(outer/2)`` of the axis, the
    fully lit one (S = 1) those within ``h tan(inner/2)``, and between them S
    follows ``((cos a - cos(outer/2)) / (cos(inner/2) - cos(outer/2)))^falloff``
    (to 1e-5, float32), whose power, fitted from the pixels, is the falloff.
    With inner == outer the edge is hard: no pixel is partly lit."""
    width = height = 128
    h, kd = 1.5, 0.7
    mesh, camera, p = plane_from_above()
    scene = raster.Scene(lights=[raster.SpotLight((0.0, h, 0.0), (0.0, -1.0, 0.0), inner=inner, outer=outer, falloff=falloff)], ambient=0.0)
    scene.add(mesh, raster.Material(kd=kd, ka=0.0, ks=0.0))
    frame = render(scene, camera, width, height, shading="phong", linear=True)
    rho = np.hypot(p[..., 0], p[..., 2])
    cos_a = h / np.hypot(rho, h)
    s = frame.linear[..., 0] / (kd * cos_a)
    r_outer, r_inner = h * math.tan(math.radians(outer / 2)), h * math.tan(math.radians(inner / 2))
    # Pixel centres closer to an edge than float32 can tell apart are not judged.
    clear = lambda r: np.abs(rho - r) > 1e-5
    lit, full = s > 0, np.abs(s - 1) < 1e-5
    assert (lit == (rho < r_outer))[clear(r_outer)].all(), "the lit disc is not the outer cone's"
    assert (full == (rho < r_inner))[clear(r_inner)].all(), "the fully lit disc is not the inner cone's"
    assert lit.sum() > 500 and full.sum() > 200
    ci, co = math.cos(math.radians(inner / 2)), math.cos(math.radians(outer / 2))
    ramp = lit & ~full
    if inner == outer:
        assert not ramp.any(), "a hard-edged cone has partly lit pixels"
        return
    x = (cos_a[ramp] - co) / (ci - co)
    assert np.abs(s[ramp] - x**falloff).max() < 1e-5
    inside = (x > 0.05) & (x < 0.95)
    fitted = np.median(np.log(s[ramp][inside]) / np.log(x[inside]))
    assert abs(fitted - falloff) < 1e-3, f"the ramp follows the power {fitted}, not {falloff}"


# -------------------------------------------------------------- local viewer


def test_infinite_viewer_is_the_limit_of_a_distant_local_one(render):
    """local_viewer=False under an orthographic camera against local_viewer=True
    under a perspective camera 1e4 away with a field of view that frames the
    same 2.4 units: the two V differ by at most ``a = 1.2 / 1e4`` radians, so
    the specular term ``ks max(N.H, 0)^p`` (or ``max(R.V, 0)^p``) differs by
    at most about ``p ks a`` (2.9e-3 for p = 30, ks = 0.8), and the points seen
    differ by as little; the bound used is twice that, over the pixels that
    both cover and whose 4 neighbours are covered too (silhouettes may differ).
    The same ortho camera with local_viewer=True, 5 units away, differs by far
    more (> 0.05): the comparison can tell the two apart."""
    width = height = 128
    scene = raster.Scene(lights=[raster.DirectionalLight((-0.5, -0.6, -0.7))], ambient=0.1)
    p, ks = 30.0, 0.8
    scene.add(raster.Mesh.uv_sphere(1.0, 64, 32), raster.Material(kd=0.6, ks=ks, shininess=p))
    direction, distance = unit((0.3, 0.2, 5.0)), 1e4
    ortho = raster.Camera.orthographic(tuple(5 * direction), height=2.4, near=1.0, far=9.0)
    far = raster.Camera.perspective(
        tuple(distance * direction), fov=math.degrees(2 * math.atan(1.2 / distance)), near=distance - 3, far=distance + 3
    )
    bound = 2 * p * ks * 1.2 / distance
    for model in ("blinn", "phong"):
        kw = dict(shading="phong", specular=model, linear=True, depth=True)
        infinite = render(scene, ortho, width, height, local_viewer=False, **kw)
        distant = render(scene, far, width, height, local_viewer=True, **kw)
        near_local = render(scene, ortho, width, height, local_viewer=True, **kw)
        both = np.isfinite(infinite.depth) & np.isfinite(distant.depth)
        interior = both.copy()
        interior[1:] &= both[:-1]
        interior[:-1] &= both[1:]
        interior[:, 1:] &= both[:, :-1]
        interior[:, :-1] &= both[:, 1:]
        assert interior.sum() > 0.5 * both.sum() > 0.25 * width * height
        diff = np.abs(infinite.linear - distant.linear)[interior].max()
        assert diff < bound, f"{model}: local viewer 1e4 away differs from the infinite one by {diff:.2e} (bound {bound:.2e})"
        assert np.abs(infinite.linear - near_local.linear)[interior].max() > 0.05


# ------------------------------------------------ the seed's claims, measured


def edge_crossings(mesh, camera, width, height, to_light):
    """The interior edges of ``mesh`` seen well (both faces with N.V > 0.3 and
    every corner lit, N.L > 0.1, away from the max(., 0) kink), each with the
    pixel centres near the middle of the edge on either side: those at distance
    0.7 < |t| <= 7 px from the edge line (t > 0 towards the second face),
    within 3 px along it, and at least 0.7 px inside their own triangle."""
    p = np.asarray(mesh.positions, dtype=np.float64)
    tris = np.asarray(mesh.indices, dtype=np.int64)
    face = unit(np.cross(p[tris[:, 1]] - p[tris[:, 0]], p[tris[:, 2]] - p[tris[:, 0]]))
    screen = project(camera, p, width, height)
    view = unit(np.array(camera.eye) - np.array(camera.target))
    owners = {}
    for f, t in enumerate(tris):
        for k in range(3):
            a, b = sorted((t[k], t[(k + 1) % 3]))
            owners.setdefault((a, b), []).append(f)
    jj, ii = np.mgrid[0:height, 0:width]
    centres = np.stack([ii + 0.5, jj + 0.5], axis=-1).reshape(-1, 2)

    def inside(f, margin):
        v = screen[tris[f]]
        ok = np.ones(len(centres), dtype=bool)
        for k in range(3):
            a, b, c = v[k], v[(k + 1) % 3], v[(k + 2) % 3]
            n = np.array([a[1] - b[1], b[0] - a[0]]) / np.linalg.norm(b - a)
            ok &= ((centres - a) @ n) * np.sign((c - a) @ n) >= margin
        return ok

    crossings = []
    for (a, b), fs in owners.items():
        if len(fs) != 2 or min(face[fs] @ view) < 0.3 or min(unit(p[tris[fs].ravel()]) @ to_light) < 0.1:
            continue
        along = screen[b] - screen[a]
        if np.linalg.norm(along) < 12:
            continue
        along /= np.linalg.norm(along)
        normal = np.array([-along[1], along[0]])
        f1, f2 = fs
        if (screen[tris[f2]].mean(0) - screen[a]) @ normal < 0:
            normal = -normal
        mid = (screen[a] + screen[b]) / 2
        t, s = (centres - mid) @ normal, (centres - mid) @ along
        near = (np.abs(s) <= 3) & (np.abs(t) > 0.7) & (np.abs(t) <= 7)
        sides = [np.nonzero(near & (sign * t > 0) & inside(f, 0.7))[0] for sign, f in ((-1, f1), (1, f2))]
        if min(len(x) for x in sides) >= 12:
            crossings.append((f1, f2, normal, [(x, t[x], s[x]) for x in sides]))
    return crossings, face, screen, tris, p


def value_and_slope_at_edge(values, t, s):
    """Least-squares fit ``v = a + b t + c t^2 + d s + e t s`` on one side of an
    edge: ``a`` is the value the side extrapolates to at the edge's middle,
    ``b`` its slope across the edge (per pixel). The quadratic term absorbs the
    smooth curvature of the shading, so that only a kink shows up as a slope jump."""
    basis = np.stack([np.ones_like(t), t, t * t, s, t * s], axis=1)
    coef = np.linalg.lstsq(basis, values, rcond=None)[0]
    return coef[0], coef[1]


def test_flat_jumps_gouraud_kinks_phong_neither(render):
    """On a coarse sphere (12 x 8, facets ~25 px wide, orthographic so that
    Gouraud is exactly linear across each triangle), Lambert only, per seen
    interior edge: the value jump J and the slope jump K across it, fitted
    from the pixels on either side.

    * flat: J equals the difference of the two facets' colours (SPEC.md's
      Lambert at the face normals) to 1e-5, and is at least 5e-3 at every edge
      between faces that are not coplanar (a uv sphere's quads are planar, so
      their diagonals are no crease); no slope on either side.
    * gouraud: no value jump (|J| < 1e-4 at every edge), but the slope jumps
      exactly as the two triangles' planes of interpolated vertex colours say
      (to 1e-4): the first derivative is discontinuous, Mach bands.
    * phong: the median |J| is below 2% of flat's, the median |K| below 20% of
      Gouraud's (measured: 0.5% and 9%).
    """
    width = height = 160
    mesh = raster.Mesh.uv_sphere(1.0, 12, 8)
    camera = raster.Camera.orthographic((0.2, 0.3, 5.0), height=2.4)
    to_light, kd = unit((0.6, 0.8, 0.9)), 0.8
    crossings, face, screen, tris, p = edge_crossings(mesh, camera, width, height, to_light)
    assert len(crossings) >= 20
    jumps, slopes = {}, {}
    for shading in ("flat", "gouraud", "phong"):
        frame = render(lambert_scene(mesh, to_light, kd), camera, width, height, shading=shading, linear=True)
        values = frame.linear[..., 0].reshape(-1)
        fits = [[value_and_slope_at_edge(values[x], t, s) for x, t, s in sides] for _, _, _, sides in crossings]
        jumps[shading] = np.array([b[0] - a[0] for a, b in fits])
        slopes[shading] = np.array([b[1] - a[1] for a, b in fits])

    facet = lambda f: kd * max(face[f] @ to_light, 0.0)
    flat_truth = np.array([facet(f2) - facet(f1) for f1, f2, _, _ in crossings])
    crease = np.array([face[f1] @ face[f2] < 1 - 1e-9 for f1, f2, _, _ in crossings])
    assert crease.sum() >= 10
    assert np.abs(jumps["flat"] - flat_truth).max() < 1e-5
    assert np.abs(jumps["flat"][crease]).min() > 5e-3, "flat shading does not jump at some edge"
    assert np.abs(slopes["flat"]).max() < 1e-6

    def plane_gradient(f):
        """The screen gradient of the Gouraud colour over triangle f (vertex normals = positions)."""
        v, c = screen[tris[f]], kd * np.maximum(unit(p[tris[f]]) @ to_light, 0.0)
        return np.linalg.solve(np.stack([v[1] - v[0], v[2] - v[0]]), [c[1] - c[0], c[2] - c[0]])

    gouraud_truth = np.array([(plane_gradient(f2) - plane_gradient(f1)) @ n for f1, f2, n, _ in crossings])
    assert np.abs(jumps["gouraud"]).max() < 1e-4, "Gouraud shading jumps in value at an edge"
    assert np.abs(slopes["gouraud"] - gouraud_truth).max() < 1e-4
    assert np.median(np.abs(slopes["gouraud"])) > 2e-3, "Gouraud's slope does not jump at the edges"

    assert np.median(np.abs(jumps["phong"])) < 0.02 * np.median(np.abs(jumps["flat"]))
    assert np.median(np.abs(slopes["phong"])) < 0.2 * np.median(np.abs(slopes["gouraud"]))


def test_gouraud_loses_a_highlight_inside_a_large_triangle(render):
    """A coarse sphere (12 x 8) under an infinite viewer and a directional
    light placed so that N = H (Blinn's peak, ks max(N.H, 0)^60) falls at the
    centroid of one large front triangle. Phong shading finds the highlight:
    its peak is within 0.01 of the exact ``kd N.L + ks`` there. Gouraud's
    interpolated colour can never exceed the largest vertex colour (computed
    here from SPEC.md at the vertices), and the vertices lie far down the lobe:
    the peak deficit on the unclamped output is more than half of ks."""
    width = height = 160
    mesh = raster.Mesh.uv_sphere(1.0, 12, 8)
    p = np.asarray(mesh.positions, dtype=np.float64)
    tris = np.asarray(mesh.indices, dtype=np.int64)
    camera = raster.Camera.orthographic((0.0, 0.0, 5.0), height=2.4)
    v = np.array([0.0, 0.0, 1.0])
    centroid_dirs = unit(p[tris].mean(axis=1))
    h = centroid_dirs[np.argmax(centroid_dirs @ unit((0.3, 0.35, 0.9)))]
    to_light = 2 * (h @ v) * h - v  # the mirror image of V about h, so normalize(V + L) = h
    kd, ks, shininess = 0.2, 0.8, 60.0
    scene = raster.Scene(lights=[raster.DirectionalLight(tuple(-to_light))], ambient=0.0)
    scene.add(mesh, raster.Material(kd=kd, ka=0.0, ks=ks, shininess=shininess))
    peak = {}
    for shading in ("gouraud", "phong"):
        frame = render(scene, camera, width, height, shading=shading, specular="blinn", local_viewer=False, linear=True)
        peak[shading] = float(frame.linear[..., 0].max())
    n = unit(p)
    n_dot_l = n @ to_light
    vertex_colour = kd * np.maximum(n_dot_l, 0) + np.where(n_dot_l > 0, ks * np.maximum(n @ h, 0) ** shininess, 0)
    exact_peak = kd * (h @ to_light) + ks
    assert abs(peak["phong"] - exact_peak) < 0.01, f"Phong's peak {peak['phong']:.4f}, exact {exact_peak:.4f}"
    assert peak["gouraud"] <= vertex_colour[n @ v > 0].max() + 1e-5
    assert peak["phong"] - peak["gouraud"] > 0.5 * ks, f"deficit {peak['phong'] - peak['gouraud']:.3f} of ks = {ks}"
