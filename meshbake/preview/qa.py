"""The bake QA's rendered error: the low with its normal map against the high, from 6 views.

Contract
- ``rendered_error(high, low, tangents=None, normal=None, size=128) -> {view: {"mean", "p99", "heat"}}``:
  for each view "+x", "-x", "+y", "-y", "+z", "-z" (the camera on that axis
  of the high's bounding box, looking at its centre, the bounding sphere
  framed, the default light) one phong render of ``high`` and one render of
  ``low`` ("normal" mode with ``normal``, (H, W, 3) unit vectors in the
  OpenGL convention as :class:`meshbake.BakeResult` holds them; phong without
  one), each scene uploaded once for the 6 views. Per pixel the error is the
  mean absolute difference of the RGB values (0-255) where both meshes
  cover the pixel; ``heat`` (size, size) float32 holds it (NaN elsewhere),
  ``mean`` / ``p99`` its mean and 99th percentile.
- ``MeshbakeError`` when OpenGL or the preview extra is unavailable (the bake
  turns it into a note; it never fails for it).
"""

from __future__ import annotations

import numpy as np

from .camera import default_camera, default_light
from .renderer import GpuScene, get_context, renderer_for
from .scene import prepare

VIEWS = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}
FOV = 40.0


def _cameras(high_scene):
    center, radius = high_scene.center, high_scene.radius
    dist = 1.1 * radius / np.sin(np.radians(FOV) / 2)
    for view, axis in VIEWS.items():
        cam = default_camera(center, radius, eye=center + dist * np.asarray(axis, float), target=center, fov=FOV)
        yield view, cam, default_light(cam)


def rendered_error(high, low, tangents=None, normal=None, size: int = 128) -> dict:
    """See the module contract."""
    high_scene = prepare(high, frames=False)
    image = None if normal is None else np.clip(np.asarray(normal, np.float64) * 0.5 + 0.5, 0.0, 1.0)
    low_scene = prepare(low, normal_map=image, tangents=tangents, frames=True)
    mode = "normal" if image is not None else "phong"
    ctx = get_context()
    renderer = renderer_for(ctx)
    gpus = [GpuScene(ctx, high_scene), GpuScene(ctx, low_scene)]
    out = {}
    try:
        for view, cam, light in _cameras(high_scene):
            ref, c_ref = renderer.frame(gpus[0], "phong", cam, light, (size, size))
            got, c_got = renderer.frame(gpus[1], mode, cam, light, (size, size))
            err = np.abs(got.astype(np.float32) - ref.astype(np.float32)).mean(axis=2)
            both = c_ref & c_got
            vals = err[both]
            out[view] = {"mean": round(float(vals.mean()), 3) if len(vals) else None,
                         "p99": round(float(np.percentile(vals, 99)), 3) if len(vals) else None,
                         "heat": np.where(both, err, np.nan).astype(np.float32)}
    finally:
        for g in gpus:
            g.release()
    return out
