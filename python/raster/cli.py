"""The ``raster`` command line: OBJ, PLY, STL or scene files to PNG, and the built-in demo.

    raster render model.obj -o model.png      # or just: raster model.obj -o model.png
    raster scene.toml -o scene.png            # a scene file (raster.scenefile)
    raster a.obj b.ply dir/*.stl -o thumbs/   # a batch: one PNG per input in a folder
    raster model.obj -o spin.gif --turntable 36
    raster demo -o demo.png
    raster bench -o DIR                       # speed against accuracy (raster.bench)

Bad input is one line on stderr naming the problem and exit status 2, and
no output file is written. Warnings (a broken MTL) are one line each. A
batch goes on past a bad file, lists the failures at the end and exits with
status 1 if any failed.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NoReturn, Optional, Sequence

from . import IOR_PRESETS, Camera, DirectionalLight, Frame, Light, Material, Mesh, ObjError, PointLight, Scene, SpotLight, write_gif, write_png
from . import files, scenefile
from .demo import render_demo, render_refraction_demo
from .framing import camera_for, key_light, orbit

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
  raster scene.toml -o scene.png --srgb
  raster model.ply -o m.png --rgba --bit-depth 16 --depth m_depth.png --normals m_normals.npy --ids m_ids.npz
  raster a.obj b.stl models/*.ply -o thumbs/ --size 256
  raster model.obj -o spin.gif --turntable 36
  raster sphere.obj -o glass.png --material glass --ior water --environment sky
"""

OUTPUTS = """\
outputs:
  PNG colour: 8-bit RGB; --rgba adds alpha from coverage; --bit-depth 16; --srgb encodes with the sRGB curve.
  --depth F.png: 16-bit grey, 0 empty, nearest covered pixel 1 to farthest 65535 (F.npy: float32, inf empty).
  --normals F.png: world-space (n + 1) / 2 as RGB, black empty (F.npy: float32 (H, W, 3), 0 empty).
  --ids F.npy: int64 triangle ids, -1 empty; F.npz: PyTorch3D's pix_to_face, bary_coords, zbuf.
  Several inputs (or -o naming a folder): one PNG per input, named for it, into that folder.
  --turntable N: N frames orbiting the model, OUT_000.png ... or one looping animated GIF for OUT.gif."""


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


def add_render_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("inputs", type=Path, nargs="+", metavar="input", help="OBJ (with its MTL), PLY or STL files, or a TOML scene file")
    p.add_argument("-o", "--output", type=Path, required=True, help="the PNG (or, with --turntable, GIF) file to write; a folder for several inputs")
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
    p.add_argument("--texture", type=Path, help="replace the file's materials by one with this PNG or JPEG texture (on the mesh's vt coordinates; kd white unless --color)")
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
    p.add_argument("--samples", type=int, choices=(1, 4, 9, 16), default=None, help="anti-aliasing: sub-samples a pixel, box-filtered (default: 1, none)")
    p.add_argument("--srgb", action="store_true", help="encode the colour with the sRGB transfer function (default: linear values as they are)")
    p.add_argument("--rgba", action="store_true", help="add an alpha channel: opaque where a triangle is drawn, transparent elsewhere")
    p.add_argument("--bit-depth", type=int, choices=(8, 16), default=None, help="bits per channel of the PNG (default: 8)")
    p.add_argument("--depth", type=Path, help="also write the depth buffer to this .png or .npy file")
    p.add_argument("--normals", type=Path, help="also write the normal map to this .png or .npy file")
    p.add_argument("--ids", type=Path, help="also write the triangle ids to this .npy file (or ids, barycentrics and depth to a .npz)")
    p.add_argument("--turntable", type=int, metavar="N", help="render N frames orbiting the model: OUT_000.png ... or an animated OUT.gif")
    p.add_argument("--quiet", action="store_true", help="no progress bar for batches")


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
        help="render OBJ, PLY, STL or scene files to PNG",
        description="Render a mesh file (OBJ, PLY, STL) or a TOML scene file to a PNG image; several files to a folder of them.",
        epilog=LIGHT_SYNTAX + "\n\n" + OUTPUTS + "\n\n" + RENDER_EXAMPLES,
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


@dataclass
class Job:
    """One input made ready to render: its scene lit for any camera, the
    camera, the size and the render options."""

    scene_for: Callable[[Camera], Scene]
    camera: Camera
    width: int
    height: int
    options: dict


def output_options(args: argparse.Namespace) -> dict:
    """The render options the output flags ask for."""
    options: dict = {}
    if args.srgb:
        options["srgb"] = True
    if args.rgba:
        options["alpha"] = True
    if args.bit_depth is not None:
        options["bit_depth"] = args.bit_depth
    if args.threads is not None:
        options["threads"] = args.threads
    if args.samples is not None:
        options["samples"] = args.samples
    if args.depth or args.normals or args.ids:
        options.update(depth=True, normals=bool(args.normals), ids=bool(args.ids), bary=bool(args.ids))
    return options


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


def mesh_job(path: Path, args: argparse.Namespace) -> Job:
    """A mesh file rendered as the flags say: framed automatically, lit by
    --light or the key light beside the camera."""
    w, h = size(args.size)
    mesh = Mesh.from_file(path, crease_angle=args.crease, allow_outside_paths=args.allow_outside_paths)
    eye = floats(args.eye, 3, "--eye") if args.eye else None
    target = floats(args.target, 3, "--target") if args.target else None
    camera = camera_for(mesh, w / h, fov=args.fov, orthographic=args.ortho, eye=eye, look_at=target)
    lights = [parse_light(light) for light in args.light]
    material = glass_material(args)
    if material is not None and (args.color is not None or args.shininess is not None or args.texture is not None):
        raise UsageError("--color, --shininess and --texture do not apply to --material glass")
    if args.texture is not None:
        # The texture as it is (kd white), as Blender's base colour shows an image texture.
        kd = colour(args.color) if args.color else 1.0
        material = Material(kd=kd, shininess=32.0 if args.shininess is None else args.shininess, texture=args.texture)
    elif args.color is not None or args.shininess is not None:
        material = Material(kd=colour(args.color) if args.color else 0.8, shininess=32.0 if args.shininess is None else args.shininess)
    ambient, background, env = colour(args.ambient), colour(args.background), environment(args.environment)

    def scene_for(cam: Camera) -> Scene:
        scene = Scene(ambient=ambient, background=background, environment=env)
        for light in lights or [key_light(cam)]:
            scene.add_light(light)
        scene.add(mesh, material)
        return scene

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
    return Job(scene_for, camera, w, h, {**options, **output_options(args)})


def scene_job(path: Path, args: argparse.Namespace) -> Job:
    """A scene file: its own scene, camera and settings; the output flags add to them."""
    sf = scenefile.load(path)
    return Job(lambda _: sf.scene, sf.camera, sf.width, sf.height, {**sf.options, **output_options(args)})


def job_for(path: Path, args: argparse.Namespace) -> Job:
    return scene_job(path, args) if path.suffix.lower() == ".toml" else mesh_job(path, args)


def render_job(job: Job, camera: Optional[Camera] = None, **overrides) -> Frame:
    camera = camera or job.camera
    return job.scene_for(camera).render(camera, job.width, job.height, **{**job.options, **overrides})


def run_render(args: argparse.Namespace) -> None:
    if args.turntable is not None and args.turntable < 1:
        raise UsageError(f"--turntable must be a positive number of frames, got {args.turntable}")
    batch = len(args.inputs) > 1 or args.output.is_dir() or str(args.output).endswith(("/", os.sep))
    extras = [flag for flag, value in (("--depth", args.depth), ("--normals", args.normals), ("--ids", args.ids)) if value is not None]
    if (batch or args.turntable) and extras:
        raise UsageError(f"{extras[0]} needs a single input and no --turntable")
    for kind in ("depth", "normals", "ids"):
        if getattr(args, kind) is not None:
            files.check_suffix(kind, getattr(args, kind))
    if batch:
        if args.turntable:
            raise UsageError("--turntable renders one input")
        return run_batch(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        job = job_for(args.inputs[0], args)
    for warning in caught:
        print(f"raster: warning: {warning.message}", file=sys.stderr)
    if args.explain:
        print(job.scene_for(job.camera).explain(job.camera, job.width, job.height, **job.options))
    if args.turntable:
        return run_turntable(job, args)
    frame = render_job(job)
    frame.save(args.output)
    files.save_outputs(frame, depth=args.depth, normals=args.normals, ids=args.ids, bit_depth=job.options.get("bit_depth", 8))


def run_turntable(job: Job, args: argparse.Namespace) -> None:
    """N frames orbiting the target about the camera's up axis (the default
    key light turns with the camera, as if the model turned on a turntable)."""
    out: Path = args.output
    gif = out.suffix.lower() == ".gif"
    if gif and (job.options.get("alpha") or job.options.get("bit_depth", 8) != 8):
        raise UsageError("an animated GIF is 8-bit RGB: drop --rgba and --bit-depth 16, or write PNG frames")
    cameras = orbit(job.camera, args.turntable)
    if gif:
        write_gif(out, [render_job(job, cam).rgb for cam in cameras], delay_ms=40)
        return
    for k, cam in enumerate(cameras):
        render_job(job, cam).save(out.with_name(f"{out.stem}_{k:03d}{out.suffix or '.png'}"))


class Progress:
    """A plain-text progress bar on stderr, drawn only where stderr is a terminal."""

    def __init__(self, total: int, quiet: bool):
        self.total, self.done = total, 0
        self.shown = not quiet and sys.stderr.isatty()

    def step(self, name: str) -> None:
        self.done += 1
        if self.shown:
            filled = 30 * self.done // self.total
            print(f"\r[{'#' * filled}{' ' * (30 - filled)}] {self.done}/{self.total} {name[:40]:<40}", end="", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.shown:
            print(file=sys.stderr)


def run_batch(args: argparse.Namespace) -> None:
    """One PNG per input into the output folder. The files are spread over a
    thread per core, each rendering on one thread (loading and rendering
    release the GIL), which keeps every core busy on small thumbnails where
    one render's own threads would mostly wait. A bad file is reported and
    the others go on."""
    folder: Path = args.output
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"{folder}: not a folder (several inputs write one PNG each into a folder)")
    targets: dict[Path, Path] = {}
    for path in args.inputs:
        target = folder / (path.stem + ".png")
        if target in targets:
            raise UsageError(f"{targets[target]} and {path} would both be written to {target}")
        targets[target] = path
    folder.mkdir(parents=True, exist_ok=True)
    threads = args.threads or 1
    workers = max(1, (os.cpu_count() or 1) // threads)

    def one(path: Path, target: Path) -> None:
        job = job_for(path, args)
        render_job(job, threads=threads).save(target)

    failures: list[str] = []
    progress = Progress(len(targets), args.quiet)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with ThreadPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(one, path, target): path for target, path in targets.items()}
            for future in as_completed(futures):
                path = futures[future]
                try:
                    future.result()
                except (UsageError, ObjError, FileNotFoundError, ValueError, TypeError, OSError) as e:
                    failures.append(error_message(e) if str(path) in str(e) else f"{path}: {error_message(e)}")
                progress.step(path.name)
    progress.close()
    for warning in caught:
        print(f"raster: warning: {warning.message}", file=sys.stderr)
    for message in failures:
        print(f"raster: error: {message}", file=sys.stderr)
    if failures:
        print(f"raster: {len(failures)} of {len(targets)} files failed", file=sys.stderr)
        raise SystemExit(1)


def run_demo(args: argparse.Namespace) -> None:
    w, h = size(args.size)
    render = render_refraction_demo if args.scene == "refraction" else render_demo
    write_png(args.output, render(w, h, threads=args.threads))


def run_bench(args: argparse.Namespace) -> None:
    bench = bench_module()
    bench.run_study(bench.options_from(args))


COMMANDS: dict[str, Callable[[argparse.Namespace], None]] = {"render": run_render, "demo": run_demo, "bench": run_bench}


def error_message(e: Exception) -> str:
    """One line for an error: a missing file named as such."""
    if isinstance(e, FileNotFoundError) and e.filename is not None:
        return f"{e.filename}: no such file"
    return str(e)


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
        fail(error_message(e))
    except KeyboardInterrupt:
        print("raster: interrupted", file=sys.stderr)
        return 130
    return 0
