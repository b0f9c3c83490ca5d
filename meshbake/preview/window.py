"""``meshbake preview --window``: the same renderer in an interactive glfw window.

Contract
- ``run_window(mesh, size=(960, 720), mode=None, **render_options)`` takes
  ``render``'s options, opens a window and returns when it is closed.
- Without a display (Linux/BSD with neither DISPLAY nor WAYLAND_DISPLAY set) it
  raises ``MeshbakeError("no display available for --window; use -o FILE.png
  to render headless")`` before touching GL; without the glfw package, or when
  the window cannot be made, a one-line ``MeshbakeError`` too.
- Controls: left drag orbits around the target, scroll zooms, keys 1-6 pick
  phong, bump, normal, parallax, pom, displacement (modes the inputs cannot draw
  are skipped, with a note in the title), Esc or Q closes.
- The window's own context draws with ``renderer.Renderer``; the headless
  context of ``renderer.get_context`` is not made.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from meshbake.core.errors import MeshbakeError

NO_DISPLAY = "no display available for --window; use -o FILE.png to render headless"


def has_display() -> bool:
    if sys.platform in ("win32", "darwin"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def run_window(mesh, size=(960, 720), mode=None, **options) -> None:
    if not has_display():
        raise MeshbakeError(NO_DISPLAY)
    from .renderer import TECHNIQUES, setup

    scene, mode, camera, light = setup(mesh, mode=mode, frames=True, **options)
    if mode == "compare":
        mode = "phong"  # one technique at a time in a window; keys switch
    try:
        import glfw
    except ImportError:
        raise MeshbakeError("--window needs glfw, in the preview extra: pip install 'meshbake[preview]'") from None
    if not glfw.init():
        raise MeshbakeError(NO_DISPLAY)
    try:
        _loop(glfw, scene, mode, camera, light, size, TECHNIQUES)
    finally:
        glfw.terminate()


def _loop(glfw, scene, mode, camera, light, size, techniques):
    import moderngl

    from .renderer import BACKGROUND, GpuScene, Renderer

    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
    win = glfw.create_window(size[0], size[1], f"meshbake preview: {scene.name}", None, None)
    if not win:
        raise MeshbakeError("could not open an OpenGL 3.3 window (" + NO_DISPLAY.split(";")[0] + "?)")
    glfw.make_context_current(win)
    glfw.swap_interval(1)
    ctx = moderngl.create_context()
    renderer, gpu = Renderer(ctx), GpuScene(ctx, scene)
    state = {"mode": mode, "note": "", "drag": None}
    orbit = _Orbit(camera)

    def title():
        glfw.set_window_title(win, f"meshbake preview: {scene.name} [{state['mode']}] {state['note']}")

    def on_key(_w, key, _sc, action, _mods):
        if action != glfw.PRESS:
            return
        if key in (glfw.KEY_ESCAPE, glfw.KEY_Q):
            glfw.set_window_should_close(win, True)
        elif glfw.KEY_1 <= key < glfw.KEY_1 + len(techniques):
            t = techniques[key - glfw.KEY_1]
            why = scene.available(t)
            state["note"] = f"({t} {why})" if why else ""
            if why is None:
                state["mode"] = t
            title()

    def on_button(_w, button, action, _mods):
        if button == glfw.MOUSE_BUTTON_LEFT:
            state["drag"] = glfw.get_cursor_pos(win) if action == glfw.PRESS else None

    def on_move(_w, x, y):
        if state["drag"] is not None:
            x0, y0 = state["drag"]
            orbit.rotate((x - x0) * 0.01, (y - y0) * 0.01)
            state["drag"] = (x, y)

    glfw.set_key_callback(win, on_key)
    glfw.set_mouse_button_callback(win, on_button)
    glfw.set_cursor_pos_callback(win, on_move)
    glfw.set_scroll_callback(win, lambda _w, _dx, dy: orbit.zoom(0.9 ** dy))
    title()
    try:
        while not glfw.window_should_close(win):
            w, h = glfw.get_framebuffer_size(win)
            ctx.screen.use()
            ctx.screen.clear(*BACKGROUND, 1.0, depth=1.0)
            if w > 0 and h > 0:
                renderer.draw(gpu, state["mode"], orbit.camera, light, (0, 0, w, h))
            glfw.swap_buffers(win)
            glfw.wait_events_timeout(0.05)
    finally:
        gpu.release()
        glfw.destroy_window(win)


class _Orbit:
    """Turntable orbit of the camera's eye around its target, about the camera's up axis."""

    def __init__(self, camera):
        self.camera = camera

    def rotate(self, yaw, pitch):
        c = self.camera
        offset = c.eye - c.target
        offset = _rotate(offset, c.up, -yaw)
        right = np.cross(c.up, offset)
        if np.linalg.norm(right) > 1e-9:
            turned = _rotate(offset, right / np.linalg.norm(right), pitch)
            if abs(np.dot(turned / np.linalg.norm(turned), c.up)) < 0.995:  # stop short of the pole
                offset = turned
        c.eye = c.target + offset

    def zoom(self, factor):
        c = self.camera
        c.eye = c.target + (c.eye - c.target) * factor


def _rotate(v, axis, angle):
    """Rodrigues' rotation of v about the unit axis."""
    k = axis / np.linalg.norm(axis)
    return v * np.cos(angle) + np.cross(k, v) * np.sin(angle) + k * np.dot(k, v) * (1 - np.cos(angle))
