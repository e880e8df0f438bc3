"""The Rust core (``Scene.render``) against the NumPy reference (``raster.reference.render``).

Both implement SPEC.md as docs/pipeline.md pins it down, so they must cover
exactly the same pixels and compute the same colours to within float
rounding (the core lights in float32, the reference in float64).

The scene matrix covers PAIRWISE (every pair of levels of every two factors
occurs in at least one scene; ``test_the_matrix_covers_every_pair`` checks it)
the factors below, built by a small greedy all-pairs generator over the full
product (3,072 combinations), so that ~20 small scenes stand in for all of them.

Tolerances, per scene, over the pixels both cover:

* Coverage: identical masks (covered = finite depth; ``depth=True``). Both sides
  decide coverage with the same exact integer edge functions on the same
  snapped vertices, so a single differing pixel is a bug in one of them.
* Linear colour: ``|core - ref| <= 1e-3 * max(|ref|, 1e-2)`` for every covered
  channel value, i.e. 1e-3 relative with an absolute floor of 1e-5 (0.0026 of
  an 8-bit level) for values near zero. The core's float32 lighting and
  float32 interpolation planes give relative errors of ~1e-6, amplified by the
  specular exponent p (``p * 1e-7``, 1e-5 for p = 120) and by interpolation
  across large triangles (measured worst: ~3e-5); 1e-3 leaves 30x margin, while
  any real difference in the equations (a weight, a sign, a missing term, a
  wrong clamp) is far larger. A pixel on a discontinuity of the lighting (a
  hard spot edge, a light's range, the ``N.L > 0`` cut of the specular term)
  that float32 puts on the other side would fail this; none does here.
* 8-bit colour: at least 99.9% of covered channel values within 1 level, none
  more than 3. Given the linear bound (< 0.3 level before clamping), the 8-bit
  values can differ only where ``255 c`` is within that of a half-integer, by
  one level; the 3-level ceiling checks the clamping and quantisation paths
  (Gouraud interpolates clamped vertex colours, which ``linear`` does not show).
* Depth: ``|core - ref| <= 1e-4 * ref``: the core interpolates view depth with
  float32 barycentric planes.
"""

from __future__ import annotations

import functools
import itertools
from pathlib import Path

import numpy as np
import pytest

import raster
import raster.reference

MODELS = Path(__file__).resolve().parents[1].parent / "shared" / "models"

# The factors and their levels.
FACTORS = {
    "mesh": ["sphere", "torus", "cube", "model"],
    "shading": ["flat", "gouraud", "phong"],
    "specular": ["blinn", "phong"],
    "local_viewer": [True, False],
    "light": ["directional", "point", "spot", "hard_spot"],
    "projection": ["perspective", "orthographic"],
    # inside: the camera inside a sphere or a torus's tube, or a cube or a model
    # cut open by the near plane, so that back faces are seen.
    "view": ["outside", "inside"],
    "two_sided": [False, True],
    "cull": [False, True],
    # Vertex colours (README 'Vertex colours'), multiplying kd and ka.
    "colours": [False, True],
}

# Tolerances (see the module docstring for why).
MAX_LEVELS = 3
WITHIN_ONE_LEVEL = 0.999
LINEAR_REL = 1e-3
LINEAR_FLOOR = 1e-2  # relative to max(|ref|, LINEAR_FLOOR): absolute 1e-5 near zero
DEPTH_REL = 1e-4


def allowed(combo: dict) -> bool:
    # Culling back faces while looking at the inside would leave nothing to compare.
    return not (combo["view"] == "inside" and combo["cull"])


def all_pairs(factors: dict, allowed) -> list[dict]:
    """A greedy all-pairs design: repeatedly take the allowed combination of the
    full product that covers the most pairs not yet covered; on ties, the one
    whose pairs have been used least so far (so filler scenes vary), then the first."""
    names = list(factors)
    product = np.array(list(itertools.product(*(range(len(factors[n])) for n in names))))
    ok = np.array([allowed({n: factors[n][v] for n, v in zip(names, row)}) for row in product])
    product = product[ok]
    pairs = list(itertools.combinations(range(len(names)), 2))
    code = {(i, j): product[:, i] * len(factors[names[j]]) + product[:, j] for i, j in pairs}
    # Only the pairs that some allowed combination can cover; how often each is used.
    todo = {p: np.isin(np.arange(len(factors[names[p[0]]]) * len(factors[names[p[1]]])), code[p]) for p in pairs}
    used = {p: np.zeros(len(todo[p]), dtype=int) for p in pairs}
    rows = []
    while any(t.any() for t in todo.values()):
        gain = sum(todo[p][code[p]].astype(int) for p in pairs)
        reuse = sum(used[p][code[p]] for p in pairs)
        best = int(np.lexsort((reuse, -gain))[0])
        for p in pairs:
            todo[p][code[p][best]] = False
            used[p][code[p][best]] += 1
        rows.append({n: factors[n][v] for n, v in zip(names, product[best])})
    return rows


MATRIX = all_pairs(FACTORS, allowed)


def scene_id(i: int, c: dict) -> str:
    return (
        f"{i:02d}-{c['mesh']}-{c['shading']}-{c['specular']}-{'local' if c['local_viewer'] else 'infinite'}"
        f"-{c['light']}-{c['projection'][:5]}-{c['view']}{'-2sided' if c['two_sided'] else ''}{'-cull' if c['cull'] else ''}{'-colours' if c['colours'] else ''}"
    )


SIZES = [(128, 128), (144, 108), (112, 140)]
MATERIALS = [
    raster.Material(kd=(0.8, 0.35, 0.2), ks=0.6, shininess=40),
    raster.Material(kd=(0.2, 0.6, 0.85), ka=(0.1, 0.1, 0.2), ks=(0.9, 0.9, 0.7), ke=0.02, shininess=120),
    None,  # the mesh's own material, or the default one
]
DIRECTIONS = [(0.45, 0.35, 1.0), (-0.6, 0.5, 0.7), (0.3, -0.4, 1.0), (1.0, 0.25, -0.4)]


def occurrence(i: int, key: str) -> int:
    """How many earlier scenes use the same level of ``key`` (to vary the variants)."""
    return sum(1 for c in MATRIX[:i] if c[key] == MATRIX[i][key])


def make_mesh(kind: str, variant: int):
    """The mesh, with the normals the scene exercises: given (procedural),
    averaged over shared positions, or split at a crease angle."""
    if kind == "sphere":
        if variant % 2 == 0:
            return raster.Mesh.uv_sphere(1.0, 40, 20)
        s = raster.Mesh.uv_sphere(1.0, 24, 12)
        return raster.Mesh(s.positions, s.indices)
    if kind == "torus":
        if variant % 2 == 0:
            return raster.Mesh.torus(1.0, 0.4, 48, 24)
        t = raster.Mesh.torus(1.0, 0.4, 20, 10)  # 18 and 36 degree dihedrals: a 25 degree crease splits one way
        return raster.Mesh(t.positions, t.indices, crease_angle=25.0)
    if kind == "cube":
        c = raster.Mesh.cube(1.6)
        return [c, raster.Mesh(c.positions, c.indices), raster.Mesh(c.positions, c.indices, crease_angle=45.0)][variant % 3]
    name = ["suzanne.obj", "spot/spot_triangulated.obj"][variant % 2]
    path = MODELS / name
    if not path.exists():
        pytest.skip(f"the shared test model {path} is absent")
    return raster.Mesh.from_obj(path)


def with_colours(mesh):
    """The mesh with smoothly varying vertex colours in [0.05, 1] (its normals
    kept as shading uses them; its own materials give way to the scene's)."""
    p = mesh.positions.astype(np.float64)
    (cx, cy, cz), r = mesh.bounding_sphere()
    q = (p - (cx, cy, cz)) / r
    colours = 0.525 + 0.475 * np.sin(3.0 * q + np.array([0.0, 2.0, 4.0]))
    return raster.Mesh(mesh.positions, mesh.indices, normals=mesh.vertex_normals, colors=colours.astype(np.float32))


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def build(i: int):
    """Scene ``i`` of the matrix: (scene, camera, width, height, render keywords)."""
    c = MATRIX[i]
    mesh = make_mesh(c["mesh"], occurrence(i, "mesh"))
    if c["colours"]:
        mesh = with_colours(mesh)
    (cx, cy, cz), r = mesh.bounding_sphere()
    centre = np.array([cx, cy, cz])
    width, height = SIZES[i % len(SIZES)]
    direction = unit(DIRECTIONS[i % len(DIRECTIONS)])
    ortho = c["projection"] == "orthographic"
    eye_inside = c["view"] == "inside" and c["mesh"] in ("sphere", "torus")
    if eye_inside:
        # The camera inside the surface: a sphere's interior, or a torus's tube.
        if c["mesh"] == "sphere":
            eye, forward, room = centre + r * np.array([0.1, -0.05, 0.15]), unit((0.3, 0.2, -1.0)), r
        else:
            eye, forward, room = np.array([0.0, 0.02, 1.0]), unit((1.0, 0.1, 0.05)), 0.4  # the tube's radius
        target = eye + forward
        near, far = (0.0, 4.0 * r) if ortho else (0.02 * room, 4.0 * r)
        camera = raster.Camera(eye, target, fov=95.0, near=near, far=far, orthographic=ortho, height=1.2 * room)
        lit_from = eye + room * np.array([0.25, 0.3, 0.1]) + 0.2 * room * forward
        aim = forward + np.array([0.15, -0.2, 0.0])
    else:
        d = 3.2 * r if c["view"] == "outside" else 2.2 * r
        # 'inside' here: the near plane cuts the mesh open 0.4 r past its centre.
        near = 0.1 * r if c["view"] == "outside" else 1.8 * r
        eye = centre + direction * d
        camera = raster.Camera(eye, centre, fov=40.0, near=near, far=d + 3.0 * r, orthographic=ortho, height=2.3 * r)
        lit_from = centre + r * np.array([0.6, 2.6, 1.2])
        aim = centre - lit_from
        forward = -direction
    light_ambient = 0.05
    if c["light"] == "directional":
        light = raster.DirectionalLight((-0.5, -0.8, -0.6), diffuse=(1.0, 0.9, 0.8), specular=1.0, ambient=light_ambient)
    elif c["light"] == "point":
        position = eye + 0.3 * room * unit((1, 1.5, 0.5)) if eye_inside else centre + r * np.array([1.5, 2.0, 2.5])
        scale = room if eye_inside else r
        light = raster.PointLight(
            position,
            diffuse=1.4,
            specular=(1.0, 1.0, 0.9),
            ambient=light_ambient,
            attenuation=(0.5, 0.3 / scale, 0.15 / scale**2),
            range=(None if i % 2 == 0 else (2.0 if eye_inside else 4.0) * scale),
        )
    else:
        inner, outer, falloff = (18.0, 36.0, 1.7) if c["light"] == "spot" else (28.0, 28.0, 1.0)
        if eye_inside:
            inner, outer = 2.5 * inner, 2.5 * outer
        light = raster.SpotLight(
            lit_from, aim, inner=inner, outer=outer, falloff=falloff, diffuse=1.2, ambient=light_ambient, attenuation=(1.0, 0.0, 0.02)
        )
    scene = raster.Scene(lights=[light], ambient=0.1, background=(0.05, 0.1, 0.15))
    scene.add(mesh, MATERIALS[i % len(MATERIALS)])
    kw = dict(
        shading=c["shading"],
        specular=c["specular"],
        local_viewer=c["local_viewer"],
        two_sided=c["two_sided"],
        cull_back_faces=c["cull"],
        linear=True,
        depth=True,
    )
    return scene, camera, width, height, kw


def compare(name, scene, camera, width, height, kw) -> dict:
    """Render a scene both ways and measure how far they differ."""
    core = scene.render(camera, width, height, **kw)
    ref = raster.reference.render(scene, camera, width, height, **kw)
    assert ref.rgb.shape == core.rgb.shape and ref.linear.shape == core.linear.shape and ref.depth.shape == core.depth.shape
    cov_core, cov_ref = np.isfinite(core.depth), np.isfinite(ref.depth)
    both = cov_core & cov_ref
    d8 = np.abs(core.rgb.astype(int) - ref.rgb.astype(int))[both]
    a, b = core.linear[both].astype(np.float64), ref.linear[both].astype(np.float64)
    excess = np.abs(a - b) / np.maximum(np.abs(b), LINEAR_FLOOR)
    depth_rel = np.abs(core.depth[both] - ref.depth[both].astype(np.float64)) / ref.depth[both]
    bg = ~cov_core & ~cov_ref
    return {
        "scene": name,
        "covered": int(both.sum()),
        "coverage_diff": np.argwhere(cov_core != cov_ref)[:, ::-1].tolist(),
        "within_one": float((d8 <= 1).mean()) if d8.size else 1.0,
        "max_levels": int(d8.max()) if d8.size else 0,
        "linear_rel": float(excess.max()) if excess.size else 0.0,
        "linear_outliers": float((excess > LINEAR_REL).mean()) if excess.size else 0.0,
        "depth_rel": float(depth_rel.max()) if depth_rel.size else 0.0,
        "background_same": bool((core.rgb[bg] == ref.rgb[bg]).all() and (core.linear[bg] == ref.linear[bg]).all()),
        "pixels": width * height,
        "core": core,
        "ref": ref,
    }


@functools.lru_cache(maxsize=None)
def figures(i: int) -> dict:
    return compare(scene_id(i, MATRIX[i]), *build(i))


def check(f: dict) -> None:
    """The tolerances of the module docstring."""
    assert not f["coverage_diff"], "coverage differs: " + describe(f)
    assert f["background_same"], "background differs: " + describe(f)
    assert f["within_one"] >= WITHIN_ONE_LEVEL and f["max_levels"] <= MAX_LEVELS, "8-bit colours differ: " + describe(f)
    assert f["linear_outliers"] == 0, "linear colours differ: " + describe(f)
    assert f["depth_rel"] <= DEPTH_REL, "depth differs: " + describe(f)


def describe(f: dict) -> str:
    return (
        f"{f['scene']}: {f['covered']} of {f['pixels']} pixels covered, {len(f['coverage_diff'])} covered by one side only "
        f"(x, y: {f['coverage_diff'][:8]}); 8-bit: {100 * f['within_one']:.3f}% within 1 level, max {f['max_levels']}; "
        f"linear: max |a-b|/max(|b|, {LINEAR_FLOOR}) = {f['linear_rel']:.2e}, {100 * f['linear_outliers']:.3f}% above {LINEAR_REL}; "
        f"depth: max relative {f['depth_rel']:.2e}"
    )


def test_the_matrix_covers_every_pair():
    """The generator's promise, checked from the rows: every pair of levels of
    every two factors that an allowed scene can hold occurs in some scene."""
    names = list(FACTORS)
    assert 12 <= len(MATRIX) <= 24, len(MATRIX)
    possible = [dict(zip(names, combo)) for combo in itertools.product(*FACTORS.values())]
    possible = [c for c in possible if allowed(c)]
    for a, b in itertools.combinations(names, 2):
        seen = {(c[a], c[b]) for c in MATRIX}
        for pair in {(c[a], c[b]) for c in possible}:
            assert pair in seen, f"no scene has {a}={pair[0]} with {b}={pair[1]}"
    assert all(allowed(c) for c in MATRIX)


@pytest.mark.parametrize("i", range(len(MATRIX)), ids=[scene_id(i, c) for i, c in enumerate(MATRIX)])
def test_core_and_reference_agree(i):
    f = figures(i)
    # A scene where almost nothing is drawn would prove nothing.
    assert f["covered"] >= 0.05 * f["pixels"], describe(f)
    check(f)


def pixel_centre_grid(copies: int):
    """A 12 x 12 grid of quads, split along alternating diagonals, with random
    heights, seen from straight above by an orthographic camera placed so that
    every vertex lands exactly on a pixel centre (x_w = 15.5 + 8 k, exact in
    binary): every edge, horizontal, vertical and diagonal, runs through pixel
    centres, so the top-left rule decides hundreds of pixels. Flat shading
    gives every triangle its own colour, so which triangle owns a pixel shows.
    With ``copies = 2`` the same grid is drawn twice with another material:
    every fragment of the second ties in depth with the first, which must win."""
    rng = np.random.default_rng(7)
    k = np.arange(13) * 0.25 - 1.5
    x, z = np.meshgrid(k, k, indexing="xy")
    y = rng.uniform(-0.2, 0.2, x.shape)
    positions = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    tris = []
    for j in range(12):
        for i in range(12):
            a, b, c, d = j * 13 + i, j * 13 + i + 1, (j + 1) * 13 + i + 1, (j + 1) * 13 + i
            # Counter-clockwise seen from +y (x right, z towards the viewer's bottom).
            tris += [[a, d, c], [a, c, b]] if (i + j) % 2 == 0 else [[a, d, b], [b, d, c]]
    mesh = raster.Mesh(positions.astype(np.float32), np.array(tris, dtype=np.uint32))
    scene = raster.Scene(lights=[raster.DirectionalLight((0.4, -1.0, 0.3))], ambient=0.1)
    for m in [raster.Material(kd=(0.8, 0.5, 0.3)), raster.Material(kd=(0.1, 0.9, 0.1))][:copies]:
        scene.add(mesh, m)
    eye = (1 / 64, 5.0, 1 / 64)
    camera = raster.Camera.orthographic(eye, target=(eye[0], 0.0, eye[2]), up=(0.0, 0.0, -1.0), height=4.0, near=1.0, far=9.0)
    return scene, camera, 128, 128, dict(shading="flat", linear=True, depth=True)


def test_edges_through_pixel_centres_and_depth_ties():
    """The fill rule and the depth-tie rule, where they decide pixels: both
    renderers agree on the grid above, the grid's left and top rows of on-edge
    centres are in and its right and bottom ones out (96 x 96 pixels, columns
    and rows 15 to 110), and drawing it twice changes nothing (ties keep the
    first drawn)."""
    single = compare("grid on pixel centres", *pixel_centre_grid(1))
    double = compare("grid on pixel centres, drawn twice", *pixel_centre_grid(2))
    for f in (single, double):
        check(f)
        for frame in (f["core"], f["ref"]):
            rows, cols = np.nonzero(np.isfinite(frame.depth))
            assert (rows.min(), rows.max(), cols.min(), cols.max()) == (15, 110, 15, 110), describe(f)
            assert f["covered"] == 96 * 96, describe(f)
    for side in ("core", "ref"):
        assert (single[side].rgb == double[side].rgb).all(), f"{side}: a depth tie went to the second mesh"
    # Neighbouring facets differ in colour, so a pixel given to the wrong one shows.
    lin = single["ref"].linear[15:111, 15:111, 0]
    assert len(np.unique(lin)) > 200


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_mesh_materials_overrides_and_several_meshes(shading):
    """An OBJ with eight MTL materials (the Cornell box) drawn with its own
    materials, then with one material given to ``scene.add`` that overrides
    them all, each with a second mesh in the scene; under a point light
    inside the box."""
    path = MODELS / "cornell_box" / "CornellBox-Original.obj"
    if not path.exists():
        pytest.skip(f"the shared test model {path} is absent")
    box = raster.Mesh.from_obj(path)
    assert len(box.materials) == 8 and len(set(box.material_ids.tolist())) == 8
    (cx, cy, cz), r = box.bounding_sphere()
    camera = raster.Camera.perspective((cx, cy, cz + 2.8 * r), target=(cx, cy, cz), fov=45.0)
    for override in (None, raster.Material(kd=(0.3, 0.7, 0.2))):
        scene = raster.Scene(lights=[raster.PointLight((cx, cy + 0.5 * r, cz + 0.3 * r), attenuation=(1, 0, 0.2 / r**2))], ambient=0.1)
        scene.add(box, override)
        scene.add(raster.Mesh.uv_sphere(0.3 * r, 24, 12), raster.Material(kd=(0.9, 0.9, 0.2), ks=0.7, shininess=50))
        f = compare(f"cornell box, {shading}, override={override is not None}", scene, camera, 112, 112, dict(shading=shading, linear=True, depth=True))
        assert f["covered"] > 0.3 * f["pixels"]
        assert len(np.unique(f["ref"].rgb[np.isfinite(f["ref"].depth)], axis=0)) > (50 if override is None else 10)
        check(f)


def test_huge_ground_plane_agrees():
    """A single quad 1e5 units wide under a camera 0.3 units above it, near
    plane 0.05: it is cut at the near plane and at the guard band. Positions
    and depth interpolated as sum b_i p_i in float32 would cancel here (3
    levels off at 1e5); the core interpolates them through planes of their own
    about an on-screen origin, so the usual tolerances hold."""
    scene = raster.Scene(lights=[raster.PointLight((0.5, 2.0, -3.0), attenuation=(1, 0.1, 0.05))], ambient=0.1)
    scene.add(raster.Mesh.plane(1e5, 1), raster.Material(kd=0.7, ks=0.5, shininess=30))
    camera = raster.Camera.perspective((0.1, 0.3, 0.0), target=(3.0, -0.5, -4.0), fov=70.0, near=0.05, far=1e6)
    check(compare("ground plane 1e5 wide", scene, camera, 128, 96, dict(shading="phong", linear=True, depth=True)))


def test_worst_scene_over_the_matrix():
    """The worst figures over the whole matrix, named by scene (the per-scene
    tests above fail on the same bounds; this one reports the extremes)."""
    fs = [figures(i) for i in range(len(MATRIX))]
    worst = {
        "within_one": min(fs, key=lambda f: f["within_one"]),
        "max_levels": max(fs, key=lambda f: f["max_levels"]),
        "linear": max(fs, key=lambda f: (f["linear_outliers"], f["linear_rel"])),
        "depth": max(fs, key=lambda f: f["depth_rel"]),
    }
    report = "\n".join(f"worst {k}: {describe(f)}" for k, f in worst.items())
    print(report)
    assert sum(len(f["coverage_diff"]) for f in fs) == 0, report
    assert worst["within_one"]["within_one"] >= WITHIN_ONE_LEVEL, report
    assert worst["max_levels"]["max_levels"] <= MAX_LEVELS, report
    assert worst["linear"]["linear_outliers"] == 0, report
    assert worst["depth"]["depth_rel"] <= DEPTH_REL, report
