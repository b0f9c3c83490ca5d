"""The GL preview: one shader program per technique, drawn with moderngl.

Contract
- ``render(mesh, mode=None, normal_map=None, height_map=None, albedo=None, eye=None,
  target=None, up=None, light=None, size=(512, 512), height_scale=None, ao_map=None, ...)
  -> (H, W, 3) uint8``, row 0 = the top of the image. ``mode``: one of MODES;
  None picks "normal" when there is a normal map, "bump" when only a height map,
  else "phong". ``with_coverage=True`` also returns the (H, W) bool mask of
  pixels the mesh covers. Inputs are prepared by ``scene.prepare`` (see there
  for tangents, maps and height units), the camera by ``camera.default_camera``.
- The headless context is made here and only here (``get_context``), lazily, on
  first use: EGL on Linux (Mesa's llvmpipe needs no display), the platform's
  default elsewhere. ``MESHBAKE_PREVIEW_BACKEND`` = egl | x11 | default | none
  overrides; "none" (or any failure to make a context) raises
  ``MeshbakeError("OpenGL is not available (...)")``. moderngl is imported only
  inside functions, so ``import meshbake`` never needs GL; without it (the
  ``preview`` extra is not installed) ``check_installed`` and ``render`` raise
  ``MeshbakeError(NEEDS_EXTRA)``.
- Determinism: no MSAA, no mipmaps, fixed state; the same inputs give the same bytes.
- ``Renderer(ctx)`` draws a ``GpuScene`` into any framebuffer (the window uses it too).
"""

from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np

from meshbake.core.errors import MeshbakeError, UsageError

from .camera import default_camera, default_light, unit
from .scene import prepare

TECHNIQUES = ("phong", "bump", "normal", "parallax", "pom", "displacement")
MODES = TECHNIQUES + ("compare",)
BACKGROUND = (0.16, 0.17, 0.19)
BACKGROUND_RGB = tuple(int(round(c * 255)) for c in BACKGROUND)  # what the clear writes
ALBEDO_GREY = (0.78, 0.78, 0.78)
POM_STEPS = (24, 128)  # (face-on, grazing)
_HERE = Path(__file__).resolve().parent
_CONTEXT = None
NEEDS_EXTRA = "meshbake preview needs the preview extra: pip install 'meshbake[preview]'"


def check_installed() -> None:
    """MeshbakeError(NEEDS_EXTRA) when moderngl, from the ``preview`` extra, cannot be imported."""
    try:
        import moderngl  # noqa: F401
    except ImportError:
        raise MeshbakeError(NEEDS_EXTRA) from None


def create_context(backend: str):
    """Make a standalone context (tests replace this factory to play a machine without OpenGL)."""
    import moderngl

    kwargs = {} if backend == "default" else {"backend": backend}
    return moderngl.create_standalone_context(require=330, **kwargs)


def get_context():
    """The one headless GL context of this process, made on first use."""
    global _CONTEXT
    if _CONTEXT is not None:
        return _CONTEXT
    backend = os.environ.get("MESHBAKE_PREVIEW_BACKEND", "").strip().lower()
    backend = backend or ("egl" if sys.platform.startswith("linux") else "default")
    if backend not in ("egl", "x11", "default"):
        raise UsageError(f"MESHBAKE_PREVIEW_BACKEND must be egl, x11 or default, got {backend!r}")
    check_installed()
    try:
        _CONTEXT = create_context(backend)
    except MeshbakeError:
        raise
    except Exception as exc:  # no libEGL, no driver, no GL 3.3: all the same to a user
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise MeshbakeError(f"OpenGL is not available ({backend} backend: {why}); on Linux install Mesa's "
                            "EGL (e.g. apt-get install libegl1 libgl1-mesa-dri)") from None
    return _CONTEXT


@lru_cache(maxsize=None)
def shader_source(name: str) -> str:
    return (_HERE / name).read_text(encoding="utf-8")


def fragment_source(technique: str) -> str:
    return "#version 330\n" + shader_source("common.glsl") + shader_source(f"{technique}.glsl")


def vertex_source(technique: str) -> str:
    return shader_source("displace_vertex.glsl" if technique == "displacement" else "vertex.glsl")


def _set(prog, name, value):
    if name in prog:  # the GLSL compiler drops uniforms a technique does not use
        prog[name].value = value


class GpuScene:
    """A scene's buffers and textures in one context; ``release()`` frees them."""

    def __init__(self, ctx, scene):
        self.ctx, self.scene = ctx, scene
        self._objects, self._vaos, self._tess = [], {}, None
        n = len(scene.positions)
        uv = scene.uv if scene.uv is not None else np.zeros((n, 2))
        t = scene.tangents if scene.tangents is not None else np.tile([1.0, 0, 0, 1], (n, 1))
        self.base = self._mesh(scene.positions, scene.normals, t, uv, scene.faces)
        self.textures = {
            "u_albedo_tex": self._texture(scene.albedo if not isinstance(scene.albedo, (str, type(None)))
                                          else None, 3),
            "u_normal_map": self._texture(scene.normal_map, 3),
            "u_height_map": self._texture(scene.height_map, 1),
            "u_ao_map": self._texture(scene.ao_map, 1),
        }

    def _keep(self, obj):
        self._objects.append(obj)
        return obj

    def _mesh(self, positions, normals, tangents, uv, faces, extra=()):
        def buf(a):
            return self._keep(self.ctx.buffer(np.ascontiguousarray(a, dtype="f4").tobytes()))

        content = [(buf(positions), "3f", "in_pos"), (buf(normals), "3f", "in_normal"),
                   (buf(tangents), "4f", "in_tangent"), (buf(uv), "2f", "in_uv")]
        content += [(buf(a), f"{a.shape[1]}f", name) for name, a in extra]
        index = self._keep(self.ctx.buffer(np.ascontiguousarray(faces, dtype="u4").tobytes()))
        return content, index

    def _texture(self, m, components):
        if m is None:  # a 1x1 stand-in keeps every sampler bound to something
            data, dtype = np.full((1, 1, components), 128, np.uint8), "f1"
        else:
            img = np.flipud(m.data)  # GL row 0 is v = 0, the bottom of the image
            img = img.reshape(img.shape[0], img.shape[1], components)
            if m.bits == 8:
                data, dtype = np.round(img * 255).astype(np.uint8), "f1"
            elif m.bits == 16:
                data, dtype = np.round(img * 65535).astype(np.uint16), "nu2"
            else:
                data, dtype = img.astype(np.float32), "f4"
        h, w = data.shape[:2]
        tex = self._keep(self.ctx.texture((w, h), components, np.ascontiguousarray(data).tobytes(),
                                          dtype=dtype, alignment=1))
        import moderngl

        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = self.scene.repeat
        return tex

    def vao(self, technique, prog):
        if technique not in self._vaos:
            if technique == "displacement":
                if self._tess is None:
                    v, n, t, uv, d, duv, f = self.scene.tessellated()
                    self._tess = self._mesh(v, n, t, uv, f, extra=(("in_dir", d), ("in_duv", duv)))
                content, index = self._tess
            else:
                content, index = self.base
            content = [c for c in content if c[2] in prog]
            self._vaos[technique] = self._keep(self.ctx.vertex_array(prog, content, index_buffer=index,
                                                                     index_element_size=4))
        return self._vaos[technique]

    def release(self):
        for obj in reversed(self._objects):
            obj.release()
        self._objects, self._vaos, self._tess = [], {}, None


class Renderer:
    """Compiles the technique programs once per context and draws scenes with them."""

    def __init__(self, ctx):
        self.ctx = ctx
        self._programs = {}

    def program(self, technique: str):
        if technique not in self._programs:
            try:
                self._programs[technique] = self.ctx.program(vertex_shader=vertex_source(technique),
                                                             fragment_shader=fragment_source(technique))
            except Exception as exc:
                raise MeshbakeError(f"the {technique} shader did not compile: "
                                    f"{' '.join(str(exc).split())[:300]}") from None
        return self._programs[technique]

    def draw(self, gpu: GpuScene, technique: str, camera, light, viewport):
        """Draw into the bound framebuffer's ``viewport`` (x, y, w, h)."""
        import moderngl

        s = gpu.scene
        prog = self.program(technique)
        aspect = viewport[2] / max(viewport[3], 1)
        margin = s.height_extent if technique == "displacement" else 0.0
        _set(prog, "u_mvp", tuple(camera.mvp(aspect, margin).astype("f4").T.ravel()))
        _set(prog, "u_eye", tuple(camera.eye))
        _set(prog, "u_light", tuple(unit(light, "--light")))
        mode = 1 if s.albedo == "checker" else 0 if s.albedo is None else 2
        _set(prog, "u_albedo_mode", mode)
        _set(prog, "u_albedo_color", ALBEDO_GREY)
        _set(prog, "u_has_normal_map", s.normal_map is not None)
        _set(prog, "u_has_ao_map", s.ao_map is not None)
        if s.height_map is not None:
            h, w = s.height_map.data.shape[:2]
            _set(prog, "u_height_texel", (1.0 / w, 1.0 / h))
        _set(prog, "u_height_scale", s.height_scale)
        _set(prog, "u_height_mid", s.height_mid)
        _set(prog, "u_uv_scale", tuple(s.uv_scale))
        ends = sorted([(0 - s.height_mid) * s.height_scale, (1 - s.height_mid) * s.height_scale])
        _set(prog, "u_height_lo", ends[0])
        _set(prog, "u_height_hi", ends[1])
        _set(prog, "u_min_steps", POM_STEPS[0])
        _set(prog, "u_max_steps", POM_STEPS[1])
        for unit_index, name in enumerate(("u_albedo_tex", "u_normal_map", "u_height_map", "u_ao_map")):
            gpu.textures[name].use(unit_index)
            _set(prog, name, unit_index)
        self.ctx.viewport = viewport
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
        gpu.vao(technique, prog).render(moderngl.TRIANGLES)

    def frame(self, gpu: GpuScene, technique: str, camera, light, size):
        """One headless frame: ((H, W, 3) uint8 top row first, (H, W) coverage)."""
        w, h = size
        ctx = self.ctx
        color = ctx.renderbuffer((w, h), 4)
        depth = ctx.depth_renderbuffer((w, h))
        fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
        try:
            fbo.use()
            fbo.clear(*BACKGROUND, 0.0, depth=1.0)
            self.draw(gpu, technique, camera, light, (0, 0, w, h))
            rgba = np.frombuffer(fbo.read(components=4, alignment=1), np.uint8).reshape(h, w, 4)
        finally:
            fbo.release()
            color.release()
            depth.release()
        rgba = np.flipud(rgba)  # GL reads bottom row first; PNGs and arrays are top row first
        return np.ascontiguousarray(rgba[..., :3]), rgba[..., 3] > 127


_RENDERERS = {}


def renderer_for(ctx) -> Renderer:
    key = id(ctx)
    if key not in _RENDERERS:
        _RENDERERS[key] = Renderer(ctx)
    return _RENDERERS[key]


def resolve_mode(scene, mode):
    if mode is None:  # a map given to a mesh without UVs is an error below, not silently ignored
        return "normal" if scene.normal_map is not None else "bump" if scene.height_map is not None else "phong"
    if mode not in MODES:
        raise UsageError(f"unknown mode {mode!r} (choose from {', '.join(MODES)})")
    return mode


def parse_size(size) -> tuple:
    from meshbake.core.validate import parse_size as parse

    return parse(size)


def setup(mesh, mode=None, normal_map=None, height_map=None, albedo=None, eye=None, target=None, up=None,
          light=None, height_scale=None, height_range=None, tangents=None, fov=40.0, frames=False, ao_map=None):
    """(scene, mode, camera, light): everything but GL, checked before any GL work.

    ``frames=True`` computes tangents even for phong (the window switches modes)."""
    if mode is not None and mode not in MODES:
        raise UsageError(f"unknown mode {mode!r} (choose from {', '.join(MODES)})")
    scene = prepare(mesh, normal_map=normal_map, height_map=height_map, albedo=albedo, tangents=tangents,
                    height_range=height_range, height_scale=height_scale, frames=frames or mode != "phong",
                    ao_map=ao_map)
    mode = resolve_mode(scene, mode)
    if mode != "compare":
        scene.require(mode)
    elif scene.albedo is not None and scene.uv is None:
        scene.require("phong")  # the albedo's own UV check
    radius = scene.radius + scene.height_extent
    camera = default_camera(scene.center, radius, eye=eye, target=target, up=up, fov=fov)
    light = default_light(camera) if light is None else unit(light, "--light")
    return scene, mode, camera, light


def render(mesh, mode=None, normal_map=None, height_map=None, albedo=None, eye=None, target=None, up=None,
           light=None, size=(512, 512), height_scale=None, height_range=None, tangents=None, fov=40.0,
           with_coverage=False, ao_map=None):
    """Render one frame headless; see the module contract."""
    size = parse_size(size)
    scene, mode, camera, light = setup(mesh, mode, normal_map, height_map, albedo, eye, target, up, light,
                                       height_scale, height_range, tangents, fov, ao_map=ao_map)
    ctx = get_context()
    gpu = GpuScene(ctx, scene)
    try:
        r = renderer_for(ctx)
        if mode == "compare":
            from .compare import compare_grid

            rgb, cov = compare_grid(r, gpu, camera, light, size, TECHNIQUES, BACKGROUND_RGB)
        else:
            rgb, cov = r.frame(gpu, mode, camera, light, size)
    finally:
        gpu.release()
    return (rgb, cov) if with_coverage else rgb
