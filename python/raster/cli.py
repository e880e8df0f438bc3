"""The ``raster`` command line: OBJ to PNG, and the built-in demo.

    raster render model.obj -o model.png      # or just: raster model.obj -o model.png
    raster demo -o demo.png
    raster bench -o DIR                       # speed against accuracy (raster.bench)

Bad input is one line on stderr naming the problem and exit status 2, and
no output file is written. Warnings (a broken MTL) are one line each.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path
from typing import Callable, NoReturn, Optional, Sequence

import numpy as np

from . import IOR_PRESETS, Camera, DirectionalLight, Light, Material, Mesh, ObjError, PointLight, Scene, SpotLight, write_png
from .demo import render_demo, render_refraction_demo

SUBCOMMANDS = ("render", "demo", "bench")

LIGHT_SYNTAX = """\
light syntax (repeat --light for several; colours default to white):
  directional:DX,DY,DZ[:R,G,B]               light travelling along (DX,DY,DZ)
  point:X,Y,Z[:R,G,B[:C,L,Q]]                point light, attenuation 1/(C + L d + Q d^2)
  spot:X,Y,Z:DX,DY,DZ:INNER,OUTER[:R,G,B[:FALLOFF]]
                                            spot at (X,Y,Z) aimed along (DX,DY,DZ), full cone
                                            angles in degrees
  Without --light: a key light above and to the left of the camera, and the scene's ambient."""

RENDER_EXAMPLES = """\
examples:
  raster render bunny.obj -o bunny.png
  raster bunny.obj -o bunny.png --shading gouraud --size 800x600
  raster teapot.obj -o t.png --light point:200,300,300 --light directional:0,-1,0:0.2,0.2,0.3
  raster model.obj -o m.png --ortho --eye 0,0,10 --color 0.8,0.3,0.2 --shininess 100
  raster sphere.obj -o glass.png --material glass --ior water --environment sky
"""


class UsageError(Exception):
    """A bad command-line value: reported as one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    """argparse, but errors are one line (no usage block) and exit with status 2."""

    def error(self, message: str) -> NoReturn:
        fail(f"{message} (see {self.prog} --help)")


def fail(message: str) -> NoReturn:
    print(f"raster: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def floats(text: str, n: int, what: str) -> tuple[float, ...]:
    """Parse 'a,b,c' into n finite floats."""
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise UsageError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise UsageError(f"{what} must be {n} comma-separated finite numbers, got {text!r}")
    return values


def colour(text: str) -> tuple[float, float, float]:
    """A colour: R,G,B floats in [0, 1] or more, or #rrggbb."""
    if text.startswith("#") and len(text) == 7:
        try:
            return tuple(int(text[i : i + 2], 16) / 255.0 for i in (1, 3, 5))  # type: ignore[return-value]
        except ValueError:
            raise UsageError(f"colour must be R,G,B or #rrggbb, got {text!r}") from None
    return floats(text, 3, "colour")  # type: ignore[return-value]


def size(text: str) -> tuple[int, int]:
    """WxH, or N for a square."""
    parts = text.lower().split("x")
    try:
        w, h = (int(parts[0]), int(parts[0])) if len(parts) == 1 else (int(parts[0]), int(parts[1]))
    except (ValueError, IndexError):
        raise UsageError(f"--size must be WxH (e.g. 800x600), got {text!r}") from None
    if len(parts) > 2 or w <= 0 or h <= 0:
        raise UsageError(f"--size must be two positive integers WxH, got {text!r}")
    return w, h


def parse_light(text: str) -> Light:
    """One --light value, in LIGHT_SYNTAX."""
    kind, _, rest = text.partition(":")
    fields = rest.split(":") if rest else []
    try:
        if kind == "directional" and 1 <= len(fields) <= 2:
            c = colour(fields[1]) if len(fields) > 1 else (1.0, 1.0, 1.0)
            return DirectionalLight(floats(fields[0], 3, "light direction"), diffuse=c)
        if kind == "point" and 1 <= len(fields) <= 3:
            c = colour(fields[1]) if len(fields) > 1 else (1.0, 1.0, 1.0)
            att = floats(fields[2], 3, "attenuation") if len(fields) > 2 else (1.0, 0.0, 0.0)
            return PointLight(floats(fields[0], 3, "light position"), diffuse=c, attenuation=att)  # type: ignore[arg-type]
        if kind == "spot" and 3 <= len(fields) <= 5:
            inner, outer = floats(fields[2], 2, "spot angles")
            c = colour(fields[3]) if len(fields) > 3 else (1.0, 1.0, 1.0)
            falloff = floats(fields[4], 1, "spot falloff")[0] if len(fields) > 4 else 1.0
            return SpotLight(floats(fields[0], 3, "spot position"), floats(fields[1], 3, "spot direction"), inner, outer, falloff, diffuse=c)
    except (ValueError, UsageError) as e:
        raise UsageError(f"--light {text!r}: {e}") from None
    raise UsageError(f"--light {text!r} does not follow the light syntax (see raster render --help)")


def key_light(camera: Camera) -> DirectionalLight:
    """The default light: from above, to the left of and behind the camera."""
    eye, target, up = (np.array(v, dtype=float) for v in (camera.eye, camera.target, camera.up))
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    towards_light = back + 0.9 * true_up - 0.6 * right
    return DirectionalLight(tuple(-towards_light), diffuse=0.85, specular=1.0)


def add_render_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", type=Path, help="an OBJ file (its MTL is read too)")
    p.add_argument("-o", "--output", type=Path, required=True, help="the PNG file to write")
    p.add_argument("--shading", choices=("flat", "gouraud", "phong", "auto"), default="phong", help="shading mode; auto picks the cheapest per triangle within --tolerance (default: phong)")
    p.add_argument("--tolerance", type=float, default=1.0, help="auto shading's error tolerance against phong, in 8-bit levels (default: 1)")
    p.add_argument("--explain", action="store_true", help="print what will be modelled and why (modes per mesh, lights kept and culled, passes) before rendering")
    p.add_argument("--specular", choices=("blinn", "phong"), default="blinn", help="specular model (default: blinn)")
    p.add_argument("--local-viewer", action=argparse.BooleanOptionalAction, default=None, help="local viewer (default: on for perspective, off for --ortho)")
    p.add_argument("--size", type=str, default="1024x1024", help="image size WxH (default: 1024x1024)")
    p.add_argument("--ortho", action="store_true", help="orthographic projection")
    p.add_argument("--eye", type=str, help="camera position X,Y,Z (default: framed automatically)")
    p.add_argument("--target", type=str, help="point the camera looks at X,Y,Z (default: the mesh's centre)")
    p.add_argument("--fov", type=float, default=45.0, help="vertical field of view in degrees (default: 45)")
    p.add_argument("--light", action="append", default=[], help="a light (repeatable); see the light syntax below")
    p.add_argument("--ambient", type=str, default="0.2,0.2,0.2", help="global ambient light R,G,B (default: 0.2,0.2,0.2)")
    p.add_argument("--color", type=str, help="replace the file's materials by one of this diffuse colour (R,G,B or #rrggbb)")
    p.add_argument("--shininess", type=float, help="replace the file's materials by one of this glossiness p")
    p.add_argument("--background", type=str, default="0,0,0", help="background colour R,G,B or #rrggbb (default: black)")
    p.add_argument("--material", choices=("file", "glass"), default="file", help="glass: draw the mesh as a transparent material that refracts (default: the file's materials)")
    p.add_argument("--ior", type=str, help="glass's index of refraction: a number, R,G,B (dispersion) or a preset: " + ", ".join(IOR_PRESETS) + " (default: crown)")
    p.add_argument("--absorption", type=str, default="0", help="glass's absorption beta per unit of scene distance, one number or R,G,B (default: 0)")
    p.add_argument("--environment", type=str, help="what reflected and refracted rays see: a colour R,G,B or #rrggbb, sky, checker, or an equirectangular PNG (default: the background)")
    p.add_argument("--refraction", choices=("none", "single", "double"), default="double", help="interfaces that bend rays through transparent meshes (default: double)")
    p.add_argument("--two-sided", action="store_true", help="light back faces with their flipped normals")
    p.add_argument("--cull", action="store_true", help="cull back faces")
    p.add_argument("--crease", type=float, help="split averaged normals at this angle in degrees")
    p.add_argument("--allow-outside-paths", action="store_true", help="open mtllib files outside the OBJ's folder")
    p.add_argument("--threads", type=int, help="render threads (default: all cores)")


def build_parser() -> Parser:
    parser = Parser(
        prog="raster",
        description="Render OBJ meshes to PNG on the CPU: flat, Gouraud or Phong shading, no GPU or display needed.",
        epilog="A bare 'raster model.obj -o model.png' means 'raster render'.\n\n" + RENDER_EXAMPLES + "  raster demo -o demo.png\n  raster bench --quick -o bench-out\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    render = sub.add_parser(
        "render",
        help="render an OBJ file to PNG",
        description="Render an OBJ file to a PNG image.",
        epilog=LIGHT_SYNTAX + "\n\n" + RENDER_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_render_arguments(render)
    demo = sub.add_parser(
        "demo",
        help="render the built-in demo scene (no file needed)",
        description="Render the built-in demo: the same procedural scene in flat, Gouraud and Phong shading, side by side; "
        "or, with --scene refraction, a glass sphere and a water-like slab over a checker floor.",
        epilog="examples:\n  raster demo -o demo.png --size 400x400\n  raster demo --scene refraction -o refraction.png --size 768x512",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    demo.add_argument("-o", "--output", type=Path, required=True, help="the PNG file to write")
    demo.add_argument("--scene", choices=("shading", "refraction"), default="shading", help="which demo (default: shading)")
    demo.add_argument("--size", type=str, default="512x512", help="size of each of the three panels, or of the refraction image, WxH (default: 512x512)")
    demo.add_argument("--threads", type=int, help="render threads (default: all cores)")
    bench = sub.add_parser(
        "bench",
        help="time every shading method against its error (writes a chart, a CSV and a Markdown table)",
        description="Speed against accuracy: every shading method's time per frame against its error versus the exact "
        "surface, on spheres and a torus tessellated from about 100 to 1,000,000 triangles, beside the NumPy reference "
        "and Mesa's llvmpipe where present. The full study takes about 15 minutes on two cores.",
        epilog="examples:\n  raster bench --quick -o /tmp/bench     # a smoke test, seconds\n  raster bench -o docs/bench             # the full study",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bench_module().add_arguments(bench)
    return parser


def bench_module():
    """raster.bench, imported when the parser is built (it needs only NumPy)."""
    from . import bench

    return bench


def numbers(text: str, what: str) -> float | tuple[float, ...]:
    """One number, or three comma-separated numbers."""
    return floats(text, 1, what)[0] if "," not in text else floats(text, 3, what)


def glass_material(args: argparse.Namespace) -> Optional[Material]:
    """The transparent material --material glass asks for (None without it)."""
    if args.material != "glass":
        if args.ior is not None or args.absorption != "0":
            raise UsageError("--ior and --absorption need --material glass")
        return None
    ior: object = "crown" if args.ior is None else args.ior
    if args.ior is not None and args.ior not in IOR_PRESETS:
        try:
            ior = numbers(args.ior, "--ior")
        except UsageError:
            raise UsageError(f"--ior must be a number, R,G,B or one of {', '.join(IOR_PRESETS)}, got {args.ior!r}") from None
    return Material.glass(ior=ior, absorption=numbers(args.absorption, "--absorption"))


def environment(text: Optional[str]) -> object:
    """--environment: None, a colour, 'sky', 'checker' or a PNG path."""
    if text is None or text in ("sky", "checker"):
        return text
    if text.startswith("#") or "," in text:
        return colour(text)
    return Path(text)


def camera_for(mesh: Mesh, args: argparse.Namespace, aspect: float) -> Camera:
    """The camera the flags ask for: framed automatically unless --eye is given."""
    fitted = Camera.fit(mesh, fov=args.fov, orthographic=args.ortho, aspect=aspect)
    if args.eye is None and args.target is None:
        return fitted
    target = floats(args.target, 3, "--target") if args.target else fitted.target
    eye = floats(args.eye, 3, "--eye") if args.eye else fitted.eye
    distance = float(np.linalg.norm(np.subtract(eye, target)))
    radius = mesh.bounding_sphere()[1]
    near = max(distance - 2.0 * radius, distance * 1e-3) if not args.ortho else 0.0
    far = distance + 2.0 * radius
    height = fitted.height or 2.0
    return Camera(eye, target, fitted.up, fov=args.fov, near=near, far=max(far, near * 2.0 + 1e-6), orthographic=args.ortho, height=height)


def run_render(args: argparse.Namespace) -> None:
    w, h = size(args.size)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mesh = Mesh.from_obj(args.input, crease_angle=args.crease, allow_outside_paths=args.allow_outside_paths)
    for warning in caught:
        print(f"raster: warning: {warning.message}", file=sys.stderr)
    camera = camera_for(mesh, args, w / h)
    scene = Scene(ambient=colour(args.ambient), background=colour(args.background), environment=environment(args.environment))
    for light in args.light or []:
        scene.add_light(parse_light(light))
    if not args.light:
        scene.add_light(key_light(camera))
    material = glass_material(args)
    if material is not None and (args.color is not None or args.shininess is not None):
        raise UsageError("--color and --shininess do not apply to --material glass")
    if args.color is not None or args.shininess is not None:
        material = Material(kd=colour(args.color) if args.color else 0.8, shininess=32.0 if args.shininess is None else args.shininess)
    scene.add(mesh, material)
    options = dict(
        shading=args.shading,
        specular=args.specular,
        local_viewer=args.local_viewer,
        two_sided=args.two_sided,
        cull_back_faces=args.cull,
        threads=args.threads,
        tolerance=args.tolerance,
        refraction=args.refraction,
    )
    if args.explain:
        print(scene.explain(camera, w, h, **options))
    scene.render(camera, w, h, **options).save(args.output)


def run_demo(args: argparse.Namespace) -> None:
    w, h = size(args.size)
    render = render_refraction_demo if args.scene == "refraction" else render_demo
    write_png(args.output, render(w, h, threads=args.threads))


def run_bench(args: argparse.Namespace) -> None:
    bench = bench_module()
    bench.run_study(bench.options_from(args))


COMMANDS: dict[str, Callable[[argparse.Namespace], None]] = {"render": run_render, "demo": run_demo, "bench": run_bench}


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``raster`` and ``python -m raster``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # A bare 'raster model.obj ...' means 'render'; a subcommand name wins over a file of that name.
    if argv and argv[0] not in SUBCOMMANDS and not argv[0].startswith("-"):
        argv.insert(0, "render")
    args = build_parser().parse_args(argv)
    try:
        COMMANDS[args.command](args)
    except (UsageError, ObjError, FileNotFoundError, ValueError, TypeError, OSError) as e:
        message = str(e)
        if isinstance(e, FileNotFoundError) and e.filename is not None:
            message = f"{e.filename}: no such file"
        fail(message)
    except KeyboardInterrupt:
        print("raster: interrupted", file=sys.stderr)
        return 130
    return 0
