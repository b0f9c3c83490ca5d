"""A small OpenGL preview of baked maps (moderngl; headless through EGL, or in a window).

``render(mesh, mode=..., normal_map=..., height_map=..., eye=..., target=..., light=...,
size=...) -> (H, W, 3) uint8`` renders one frame, row 0 = top. Modes: phong, bump,
normal, parallax, pom, displacement, and compare (all of them in a labelled grid).
See ``renderer`` (GL and the contract), ``scene`` (inputs, tangents, height units),
``camera`` and ``window``. Importing this package does not import moderngl.

May import: meshbake.core, mesh, io, remesh, height (not maps, baking or batch: baking imports
the preview for the QA's rendered error, inside a function). moderngl comes from the `preview` extra.
"""

from .renderer import MODES, TECHNIQUES, render

__all__ = ["MODES", "TECHNIQUES", "render"]
