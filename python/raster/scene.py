"""The scene: the compiled core's Scene, with `explain`, which says in words
what a render will model and why."""

from __future__ import annotations

from typing import Any

from . import _raster


class Scene(_raster.Scene):
    """Meshes with materials, lights, a global ambient light and a background colour.

    ``Scene(lights=[...], ambient=0.2, background=0.0)``; ``add(mesh,
    material=None)`` and ``add_light(light)`` fill it, ``render(camera, width,
    height, ...)`` draws it and ``explain(camera, ...)`` says what a render with
    the same arguments would model.
    """

    def has_transparent(self) -> bool:
        """Whether some mesh is drawn with a transparent material (so the refraction passes run)."""
        return any(m.transparent for mesh, override in self.meshes for m in ([override] if override else mesh.materials))

    def explain(self, camera: _raster.Camera, width: int = 512, height: int = 512, **options: Any) -> str:
        """What a render with these arguments models, and why: each mesh's
        triangles by the shading mode chosen (with ``shading="auto"``, per
        triangle), the lights kept and culled for it, and the passes run.
        Nothing is drawn: it runs the pipeline up to triangle setup."""
        frame = self.render(camera, width, height, dry_run=True, **options)
        shading = options.get("shading", "phong")
        local = options.get("local_viewer")
        if local is None:
            local = not camera.is_orthographic
        lines = [
            f"{width}x{height}, shading {shading!r}"
            + (f" (tolerance {options.get('tolerance', 1.0)} levels)" if shading == "auto" else "")
            + f", specular {options.get('specular', 'blinn')!r}, local viewer {'on' if local else 'off'}",
            (
                f"passes: opaque, then for transparent materials a back-face and a front-face pass, refraction {options.get('refraction', 'double')!r}; back faces "
                if self.has_transparent()
                else "passes: one opaque pass (no transparent materials, so no refraction passes); back faces "
            )
            + ("culled" if options.get("cull_back_faces") else "drawn")
            + ", lit "
            + ("with flipped normals (two-sided on)" if options.get("two_sided") else "with their own normals (two-sided off)"),
        ]
        lights = self.lights
        for k, ((mesh, _), report) in enumerate(zip(self.meshes, frame.report)):
            drawn = report["flat"] + report["gouraud"] + report["phong"]
            lines.append(
                f"mesh {k}: {report['triangles']} triangles, {drawn} visible and drawn "
                f"(flat {report['flat']}, gouraud {report['gouraud']}, phong {report['phong']}); "
                f"the other {report['triangles'] - drawn} are off-screen, culled or zero-area"
            )
            if report["hidden_back_faces_culled"]:
                lines.append("  back faces culled: the mesh is closed and the camera outside it, so none can be seen")
            for i in report["lights_kept"]:
                lines.append(f"  light {i} kept: {lights[i]!r}")
            for i, why in report["lights_culled"]:
                lines.append(f"  light {i} culled, {why}: {lights[i]!r}")
        return "\n".join(lines)
