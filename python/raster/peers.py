"""Other renderers that a user could pick instead of raster, for ``raster.bench``.

The one peer here is Mesa's **llvmpipe**: OpenGL on the CPU, through a
headless EGL context (``moderngl``, surfaceless, no display), with GLSL
shaders that implement SPEC.md's lighting for the three shading modes:

* flat: every corner of a triangle carries the triangle's centroid and face
  normal (``flat`` attributes); the vertex shader lights that point once.
* gouraud: the vertex shader lights each vertex with its vertex normal; the
  colours are clamped to [0, 1] (for 8-bit output) and interpolated.
* phong: the world position and the normal are interpolated, renormalised
  and lit per fragment.

Each program is compiled for the scene it draws (:class:`Lighting`): the
number of lights, the local-viewer and Blinn switches and whether any point
light is attenuated are constants, not uniforms, so that llvmpipe's JIT
runs no loop, branch or attenuation the scene does not need. A general
shader (up to eight lights, all of it uniforms) drew the same images of
issue 6's scenes in 1.00x to 1.54x the time (docs/profile.md,
twenty-eighth round).

The viewer vector is explicit (``normalize(eye - P)`` with the local viewer,
the camera's +z axis without), attributes are interpolated perspective-
correctly (GL's default ``smooth``), depth is tested ``less``. The camera
matrices are raster's own (``Camera.view_matrix``, ``projection_matrix``),
and the vertex normals are the mesh's (``Mesh.vertex_normals``), so the only
differences from raster are GL's rasterisation and float32 shading.

This module imports without GL. :func:`llvmpipe` raises
:class:`PeerUnavailable` with the reason where moderngl or Mesa's EGL is
missing; Debian needs ``apt-get install libegl1 libegl-mesa0
libgl1-mesa-dri libgbm1`` and ``pip install 'raster[peers]'`` (moderngl).

>>> import raster, raster.peers
>>> try:
...     gl = raster.peers.llvmpipe(threads=2)
... except raster.peers.PeerUnavailable as e:
...     gl = None          # e says why, e.g. "moderngl is not installed"
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

import numpy as np

from . import _raster

__all__ = ["GLFrame", "GLScene", "Lighting", "Llvmpipe", "PeerUnavailable", "llvmpipe"]

MAX_LIGHTS = 8


class PeerUnavailable(RuntimeError):
    """A peer renderer that cannot run here; the message says why."""


class PeerUnsupported(ValueError):
    """A scene or option the peer's shaders do not implement."""


@dataclass
class GLFrame:
    """A peer's image: ``rgb`` (H, W, 3) uint8 for 8-bit frames; ``linear``
    (H, W, 3) float32 unclamped and ``covered`` (H, W) bool for linear ones."""

    rgb: Optional[np.ndarray]
    linear: Optional[np.ndarray]
    covered: Optional[np.ndarray]


# ------------------------------------------------------------------ shaders

LIGHTING_GLSL = """
const int NUM_LIGHTS = %(num_lights)d;
const int LIGHT_SLOTS = %(slots)d;     // the arrays' length: GLSL has no empty arrays
const bool local_viewer = %(local_viewer)s;
const bool blinn = %(blinn)s;
const bool attenuated = %(attenuated)s;  // some point light has attenuation or a range
uniform vec3 eye;              // camera position (local viewer)
uniform vec3 view_axis;        // camera +z (infinite viewer)
uniform vec3 global_ambient;
uniform vec3 ka;
uniform vec3 kd;
uniform vec3 ks;
uniform vec3 ke;
uniform float shininess;
uniform vec4 light_position[LIGHT_SLOTS];     // w = 1: point at xyz; w = 0: directional, xyz towards the light
uniform vec3 light_diffuse[LIGHT_SLOTS];
uniform vec3 light_specular[LIGHT_SLOTS];
uniform vec3 light_ambient[LIGHT_SLOTS];
uniform vec3 light_attenuation[LIGHT_SLOTS];  // c, l, q
uniform float light_range[LIGHT_SLOTS];       // < 0: no range

float glossy(float x) {
    // max(x, 0)^p, with 0^0 = 1 (GLSL leaves pow(0, 0) undefined)
    return shininess == 0.0 ? 1.0 : pow(max(x, 0.0), shininess);
}

// SPEC.md 'Total colour': C = ke + ka La + sum_i A_i (ka La_i + diffuse_i + specular_i), unclamped.
vec3 shade(vec3 P, vec3 N) {
    vec3 V = local_viewer ? normalize(eye - P) : view_axis;
    vec3 C = ke + ka * global_ambient;
    for (int i = 0; i < NUM_LIGHTS; ++i) {
        vec3 L = light_position[i].xyz;
        float A = 1.0;
        bool defined = true;
        if (light_position[i].w != 0.0) {
            vec3 to = light_position[i].xyz - P;
            float d = length(to);
            defined = d > 0.0;
            L = defined ? to / d : vec3(0.0);
            if (attenuated) {  // else every A is 1 / (1 + 0 d + 0 d^2) = 1, with no range
                float dd = max(d, 1e-6);
                vec3 att = light_attenuation[i];
                A = 1.0 / (att.x + dd * (att.y + dd * att.z));
                if (light_range[i] >= 0.0 && dd > light_range[i]) A = 0.0;
            }
        }
        vec3 c = ka * light_ambient[i];
        float n_dot_l = dot(N, L);
        if (defined && n_dot_l > 0.0) {
            c += kd * light_diffuse[i] * n_dot_l;
            float s;
            if (blinn) {
                vec3 h = V + L;
                float lh = length(h);
                s = lh > 0.0 ? dot(N, h / lh) : 0.0;
            } else {
                s = dot(2.0 * n_dot_l * N - L, V);
            }
            c += ks * light_specular[i] * glossy(s);
        }
        C += A * c;
    }
    return C;
}
"""

VERTEX = {
    "flat": """
in vec3 in_pos;
in vec3 in_centroid;
in vec3 in_face;
uniform mat4 mvp;
flat out vec3 colour;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    colour = shade(in_centroid, in_face);   // the same on all three corners
}
""",
    "gouraud": """
in vec3 in_pos;
in vec3 in_normal;
uniform mat4 mvp;
uniform bool clamp_vertex;
out vec3 colour;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    colour = shade(in_pos, in_normal);
    if (clamp_vertex) colour = clamp(colour, 0.0, 1.0);
}
""",
    "phong": """
in vec3 in_pos;
in vec3 in_normal;
uniform mat4 mvp;
out vec3 world_pos;
out vec3 normal;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    world_pos = in_pos;
    normal = in_normal;
}
""",
}

FRAGMENT = {
    "flat": """
flat in vec3 colour;
out vec4 frag;
void main() { frag = vec4(colour, 1.0); }
""",
    "gouraud": """
in vec3 colour;
out vec4 frag;
void main() { frag = vec4(colour, 1.0); }
""",
    "phong": """
in vec3 world_pos;
in vec3 normal;
out vec4 frag;
void main() { frag = vec4(shade(world_pos, normalize(normal)), 1.0); }
""",
}


@dataclass(frozen=True)
class Lighting:
    """What a program is compiled for: the scene's number of lights, the two
    specular switches, and whether any point light is attenuated (or has a
    range)."""

    num_lights: int
    local_viewer: bool
    blinn: bool
    attenuated: bool

    @staticmethod
    def of(lights, local_viewer: bool, blinn: bool) -> "Lighting":
        attenuated = any(isinstance(light, _raster.PointLight) and (tuple(light.attenuation) != (1.0, 0.0, 0.0) or light.range is not None) for light in lights)
        return Lighting(len(lights), bool(local_viewer), bool(blinn), attenuated)

    def glsl(self) -> str:
        flag = lambda b: "true" if b else "false"  # noqa: E731
        return LIGHTING_GLSL % {
            "num_lights": self.num_lights,
            "slots": max(1, self.num_lights),
            "local_viewer": flag(self.local_viewer),
            "blinn": flag(self.blinn),
            "attenuated": flag(self.attenuated),
        }


def shader_sources(shading: str, lighting: Lighting) -> Tuple[str, str]:
    """The (vertex, fragment) GLSL 3.30 sources of one shading mode, for `lighting`."""
    header = "#version 330\n"
    vertex = header + (lighting.glsl() if shading != "phong" else "") + VERTEX[shading]
    fragment = header + (lighting.glsl() if shading == "phong" else "") + FRAGMENT[shading]
    return vertex, fragment


# --------------------------------------------------------------- the scene


def flat_vertices(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """One vertex per triangle corner (F*3, 9) float32: position, the triangle's
    centroid and its face normal (float64 ``normalize(cross(p1 - p0, p2 - p0))``)."""
    p = positions.astype(np.float64)[indices]  # (F, 3, 3)
    face = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(face, axis=1, keepdims=True)
    face = np.divide(face, length, out=np.zeros_like(face), where=length > 0)
    centroid = p.sum(1) / 3.0
    per_corner = lambda a: np.repeat(a[:, None, :], 3, axis=1)
    return np.concatenate([p, per_corner(centroid), per_corner(face)], axis=2).reshape(-1, 9).astype(np.float32)


def mesh_material(mesh: _raster.Mesh, override: Optional[_raster.Material]) -> _raster.Material:
    """The one material the peer draws a mesh with."""
    if override is not None:
        return override
    materials = mesh.materials
    if len(materials) > 1:
        raise PeerUnsupported("the GL peer draws one material per mesh; give the mesh an override material")
    return materials[0] if materials else _raster.Material()


def hidden_back_faces_culled(scene: _raster.Scene, camera: _raster.Camera, width: int, height: int) -> bool:
    """Whether raster culls every mesh's back faces by itself there (closed meshes seen
    from outside: none can be seen), so that a peer drawing the same image culls them too."""
    return all(r["hidden_back_faces_culled"] for r in scene.render(camera, width, height, dry_run=True).report)


class GLScene:
    """A raster.Scene uploaded to the GL context once (vertex and index buffers);
    :meth:`render` then draws it with any camera, size and shading mode."""

    def __init__(self, gl: "Llvmpipe", scene: _raster.Scene):
        self.gl = gl
        self.scene = scene
        self.lights = scene.lights
        for light in self.lights:
            if isinstance(light, _raster.SpotLight):
                raise PeerUnsupported("the GL peer implements point and directional lights, not spot lights")
        if len(self.lights) > MAX_LIGHTS:
            raise PeerUnsupported(f"the GL peer takes at most {MAX_LIGHTS} lights")
        # The lights do not change: their programs' keys and uniform arrays are made once, not every frame.
        self.lightings = {(lv, blinn): Lighting.of(self.lights, lv, blinn) for lv in (False, True) for blinn in (False, True)}
        self.light_uniforms = light_arrays(self.lights)
        if any(not np.array_equal(m, np.eye(4)) for m in scene.transforms):
            raise PeerUnsupported("the GL peer draws meshes where they are, without instance transforms")
        ctx = gl.ctx
        self.meshes: List[dict] = []
        for mesh, override in scene.meshes:
            positions = np.asarray(mesh.positions, dtype=np.float32)
            indices = np.asarray(mesh.indices, dtype=np.uint32).reshape(-1, 3)
            normals = np.asarray(mesh.vertex_normals, dtype=np.float32)
            self.meshes.append(
                {
                    "material": mesh_material(mesh, override),
                    "smooth": ctx.buffer(np.concatenate([positions, normals], axis=1).tobytes()),
                    "index": ctx.buffer(indices.tobytes()),
                    "flat": ctx.buffer(flat_vertices(positions, indices).tobytes()),
                    "vaos": {},
                }
            )

    def _vao(self, part: dict, shading: str, lighting: Lighting):
        """The vertex array of one mesh for one shading mode and lighting (built once)."""
        key = (shading, lighting)
        if key not in part["vaos"]:
            program = self.gl.program(shading, lighting)
            # `skip_errors`: with no lights the compiler drops the normals, which nothing then reads.
            if shading == "flat":
                layout = [(part["flat"], "3f 3f 3f", "in_pos", "in_centroid", "in_face")]
                part["vaos"][key] = self.gl.ctx.vertex_array(program, layout, skip_errors=True)
            else:
                layout = [(part["smooth"], "3f 3f", "in_pos", "in_normal")]
                part["vaos"][key] = self.gl.ctx.vertex_array(program, layout, index_buffer=part["index"], index_element_size=4, skip_errors=True)
        return part["vaos"][key]

    def _set_uniforms(self, program, camera, aspect, material, clamp_vertex):
        """The camera, lights and material uniforms of one draw."""
        mvp = camera.projection_matrix(aspect) @ camera.view_matrix()
        program["mvp"].write(mvp.T.astype("f4").tobytes())  # GL matrices are column-major
        eye = np.array(camera.eye, dtype=np.float64)
        axis = eye - np.array(camera.target, dtype=np.float64)
        set_uniform(program, "eye", tuple(eye))
        set_uniform(program, "view_axis", tuple(axis / np.linalg.norm(axis)))
        set_uniform(program, "clamp_vertex", bool(clamp_vertex))
        set_uniform(program, "global_ambient", tuple(self.scene.ambient))
        for name in ("ka", "kd", "ks", "ke"):
            set_uniform(program, name, tuple(getattr(material, name)))
        set_uniform(program, "shininess", float(material.shininess))
        for name, values in self.light_uniforms.items():
            if program.get(name, None) is not None:
                program[name].write(values.tobytes())

    def render(
        self,
        camera: _raster.Camera,
        width: int,
        height: int,
        shading: str = "phong",
        specular: str = "blinn",
        local_viewer: Optional[bool] = None,
        linear: bool = False,
        cull_back_faces: bool = False,
    ) -> GLFrame:
        """Draw and read back into NumPy: 8-bit ``rgb`` (clamped as SPEC.md says for each mode),
        or with ``linear`` the unclamped float colours and the coverage. ``cull_back_faces``:
        GL's face culling (counter-clockwise fronts), which raster does by itself where no back
        face can be seen (a closed mesh seen from outside)."""
        if shading not in VERTEX:
            raise ValueError(f"shading must be 'flat', 'gouraud' or 'phong', got {shading!r}")
        if specular not in ("blinn", "phong"):
            raise ValueError(f"specular must be 'blinn' or 'phong', got {specular!r}")
        if local_viewer is None:
            local_viewer = not camera.is_orthographic
        import moderngl

        ctx = self.gl.ctx
        fbo = self.gl.framebuffer(width, height, linear)
        fbo.use()
        ctx.enable(moderngl.DEPTH_TEST)
        if cull_back_faces:
            ctx.front_face = "ccw"
            ctx.cull_face = "back"
            ctx.enable(moderngl.CULL_FACE)
        else:
            ctx.disable(moderngl.CULL_FACE)
        ctx.depth_func = "<"
        background = tuple(self.scene.background)
        fbo.clear(*background, 0.0, depth=1.0)
        lighting = self.lightings[(bool(local_viewer), specular == "blinn")]
        for part in self.meshes:
            vao = self._vao(part, shading, lighting)
            self._set_uniforms(vao.program, camera, width / height, part["material"], not linear)
            vao.render(moderngl.TRIANGLES)
        if not linear:
            data = fbo.read(components=3, alignment=1)
            return GLFrame(np.frombuffer(data, dtype=np.uint8).reshape(height, width, 3)[::-1], None, None)
        data = np.frombuffer(fbo.read(components=4, dtype="f4", alignment=1), dtype=np.float32).reshape(height, width, 4)[::-1]
        return GLFrame(None, np.ascontiguousarray(data[..., :3]), data[..., 3] > 0.5)

    def release(self) -> None:
        """Free the buffers (the context stays)."""
        for part in self.meshes:
            for vao in part["vaos"].values():
                vao.release()
            for name in ("smooth", "index", "flat"):
                part[name].release()
        self.meshes = []


def set_uniform(program, name: str, value) -> None:
    """Set a uniform where the program has it (the GLSL compiler drops unused ones)."""
    if program.get(name, None) is not None:
        program[name].value = value


def light_arrays(lights) -> Dict[str, np.ndarray]:
    """The lights as the shader's uniform arrays, one slot each (one, unused, for no lights: `LIGHT_SLOTS`)."""
    slots = max(1, len(lights))
    position = np.zeros((slots, 4), dtype=np.float32)
    colours = {name: np.zeros((slots, 3), dtype=np.float32) for name in ("light_diffuse", "light_specular", "light_ambient")}
    attenuation = np.zeros((slots, 3), dtype=np.float32)
    attenuation[:, 0] = 1.0
    light_range = np.full(slots, -1.0, dtype=np.float32)
    for i, light in enumerate(lights):
        if isinstance(light, _raster.DirectionalLight):
            to_light = -np.asarray(light.direction, dtype=np.float64)
            position[i] = (*(to_light / np.linalg.norm(to_light)), 0.0)
        else:
            position[i] = (*light.position, 1.0)
            attenuation[i] = light.attenuation
            light_range[i] = -1.0 if light.range is None else light.range
        colours["light_diffuse"][i] = light.diffuse
        colours["light_specular"][i] = light.specular
        colours["light_ambient"][i] = light.ambient
    return {"light_position": position, "light_attenuation": attenuation, "light_range": light_range, **colours}


# ------------------------------------------------------------- the context


class Llvmpipe:
    """A headless OpenGL 3.3+ context on Mesa's llvmpipe (EGL, surfaceless)."""

    def __init__(self, ctx, threads: int):
        self.ctx = ctx
        self.threads = threads
        self.renderer = ctx.info.get("GL_RENDERER", "?")
        self.version = ctx.info.get("GL_VERSION", "?")
        self._programs: Dict[Tuple[str, Lighting], object] = {}
        self._framebuffers: Dict[Tuple[int, int, bool], object] = {}

    def program(self, shading: str, lighting: Lighting):
        """The compiled program of one shading mode for `lighting` (compiled once)."""
        key = (shading, lighting)
        if key not in self._programs:
            vertex, fragment = shader_sources(shading, lighting)
            self._programs[key] = self.ctx.program(vertex_shader=vertex, fragment_shader=fragment)
        return self._programs[key]

    def framebuffer(self, width: int, height: int, linear: bool):
        """An offscreen colour (RGBA8, or RGBA32F for linear) and depth target, kept per size."""
        key = (width, height, linear)
        if key not in self._framebuffers:
            colour = self.ctx.renderbuffer((width, height), 4, dtype="f4" if linear else "f1")
            self._framebuffers[key] = self.ctx.framebuffer(color_attachments=[colour], depth_attachment=self.ctx.depth_renderbuffer((width, height)))
        return self._framebuffers[key]

    def scene(self, scene: _raster.Scene) -> GLScene:
        """Upload a raster.Scene's meshes once, for many renders."""
        return GLScene(self, scene)

    def describe(self) -> str:
        return f"{self.renderer}, {self.version}, LP_NUM_THREADS={self.threads}"


_CONTEXT: Optional[Llvmpipe] = None


def llvmpipe(threads: int) -> Llvmpipe:
    """The process's llvmpipe context with ``threads`` render threads (``LP_NUM_THREADS``).

    Mesa reads its environment when the first context is made, so the first
    call fixes the thread count for the whole process; a later call asking for
    another count raises. Raises :class:`PeerUnavailable` with the reason where
    moderngl, EGL or llvmpipe is missing (or a GPU driver answered instead)."""
    global _CONTEXT
    if _CONTEXT is not None:
        if _CONTEXT.threads != threads:
            raise PeerUnavailable(f"llvmpipe already runs with LP_NUM_THREADS={_CONTEXT.threads} in this process, not {threads}")
        return _CONTEXT
    try:
        import moderngl
    except ImportError as e:
        raise PeerUnavailable(f"moderngl is not installed ({e}); pip install 'raster[peers]'") from None
    os.environ["LP_NUM_THREADS"] = str(threads)
    os.environ.setdefault("LIBGL_ALWAYS_SOFTWARE", "1")
    os.environ.setdefault("GALLIUM_DRIVER", "llvmpipe")
    os.environ.setdefault("EGL_PLATFORM", "surfaceless")
    try:
        ctx = moderngl.create_standalone_context(require=330, backend="egl")
    except Exception as e:  # moderngl raises plain Exceptions for a missing libEGL or driver
        raise PeerUnavailable(f"no headless EGL context ({e}); apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1") from None
    renderer = ctx.info.get("GL_RENDERER", "")
    if "llvmpipe" not in renderer:
        ctx.release()
        raise PeerUnavailable(f"the EGL context is {renderer!r}, not Mesa's llvmpipe")
    _CONTEXT = Llvmpipe(ctx, threads)
    return _CONTEXT
