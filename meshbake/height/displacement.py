"""CPU displacement: subdivide a mesh, then move its vertices along their normals by a height map.

Contract
- ``displace(mesh, height, scale=None, midlevel=None, subdivisions=None,
  max_edge_length=None, scheme="midpoint", height_range=None) -> trimesh.Trimesh``.
  ``mesh`` is a path or trimesh mesh with UVs; ``height`` a path to an image
  or an (H, W) array of values in [0, 1].
- Subdivision first: ``subdivisions`` levels, or as many as make every edge at
  most ``max_edge_length`` (default 0 levels), by ``scheme`` ("midpoint"
  keeps the facets; "loop" smooths and shrinks, so a height baked from the
  unsubdivided low no longer closes the loop).
- Direction: the smooth vertex normal, averaged over all vertices sharing a
  position and interpolated like every other attribute (the bake's default
  ray normals), so a height baked along those rays is undone exactly.
- Sampling: bilinear at the vertex UV, texel centres at ((c + 0.5) / W,
  1 - (r + 0.5) / H) as in the bake, edges clamped.
- Value to distance: (value - midlevel) * scale (Blender's Displace modifier,
  midlevel 0.5, scale 1) by default; when the height PNG carries
  ``meshbake:height_min`` / ``meshbake:height_max`` (or ``height_range`` is
  given) and neither scale nor midlevel is set, distance = min + value * (max - min).
- No cracks: vertices that share a position move by their mean displacement
  along the same direction, so a watertight input stays watertight. The output
  normals are recomputed (smooth, pooled by position).
- UDIM: a ``height`` path naming tiles (``x_height.<UDIM>.png``,
  ``x_height.1001.png``, or ``x_height.png`` with only its tiles beside it)
  samples each vertex from its own tile's map (:mod:`meshbake.mesh.udim`), each
  tile with its own height range.
- Errors: ``InputError`` for an undecodable height map or a mesh without UVs;
  ``UsageError`` for a non-finite scale or a subdivision that would not fit
  in memory (refused with the estimate before any work).
"""

from __future__ import annotations

import numpy as np
import trimesh

from meshbake.core import memory, validate
from meshbake.core.errors import InputError, UsageError
from meshbake.io.load import load_mesh
from meshbake.mesh.interp import bilinear, normalised
from meshbake.mesh.normals import position_groups, ray_normals, smooth_normals
from meshbake.remesh.subdivide import SCHEMES, levels_for_edge_length, subdivide

from .heightmap import read_height_map

MAX_LEVELS = 16  # 4^16 = 4.3e9 triangles per input triangle: far past any memory
MAX_MIDLEVEL = 1e6
_BYTES_PER_FACE = 220  # measured peak of a midpoint level per output face (float64 + indices + temps)


def sample_bilinear(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear samples of (H, W) ``img`` at (N, 2) UVs; texel centres as in the bake, edges clamped."""
    return bilinear(img[..., None], uv.T, ("clamp", "clamp"))[0]


def estimate_bytes(n_faces: int, levels: int) -> int:
    return int(n_faces * 4 ** levels * _BYTES_PER_FACE)


def _levels(mesh, subdivisions, max_edge_length):
    if subdivisions is not None and max_edge_length is not None:
        raise UsageError("give either subdivisions or max edge length, not both")
    if max_edge_length is not None:
        max_edge_length = validate.number("max edge length", max_edge_length, positive=True)
        levels = levels_for_edge_length(mesh.vertices, mesh.faces, max_edge_length)
        if levels > MAX_LEVELS:
            raise UsageError(f"max edge length {max_edge_length:g} would need {levels} subdivision levels "
                             f"(at most {MAX_LEVELS}); use a larger --max-edge-length")
        return levels
    return 0 if subdivisions is None else validate.integer("subdivisions", subdivisions, 0, MAX_LEVELS)


def _check_memory(n_faces, levels):
    need = estimate_bytes(n_faces, levels)
    have = memory.available_bytes()
    if need > 0.8 * have:
        raise UsageError(f"{levels} subdivision levels would make {n_faces * 4 ** levels:,} triangles and need "
                         f"about {need / 2**30:.1f} GiB, more than the {have / 2**30:.1f} GiB available; "
                         "use fewer levels or a larger --max-edge-length")


def _distance(values, scale, midlevel, height_range):
    if scale is not None:
        scale = validate.number("scale", scale, -validate.LIMIT, validate.LIMIT)
    if midlevel is not None:  # map values are in [0, 1]: a far midlevel is a typo, and overflows
        midlevel = validate.number("midlevel", midlevel, -MAX_MIDLEVEL, MAX_MIDLEVEL)
    if height_range is not None and scale is None and midlevel is None:
        lo, hi = height_range
        return lo + values * (hi - lo)
    return (values - (0.5 if midlevel is None else midlevel)) * (1.0 if scale is None else scale)


def _read_maps(height, height_range):
    """({tile or None: (image, height range)}, notes): UDIM tiles by their names (meshbake.mesh.udim)."""
    from meshbake.mesh.udim import resolve

    tiles = resolve(height) if isinstance(height, (str, bytes)) or hasattr(height, "__fspath__") else {}
    maps, notes = {}, []
    for tile, path in (tiles or {None: height}).items():
        img, rng, msgs = read_height_map(path, height_range)
        maps[tile] = (img, rng)
        notes += [m for m in msgs if m not in notes]
    return maps, notes


def _sample(maps, uv, scale, midlevel):
    """Displacement distances at ``uv``, each point from its own tile's map when tiled."""
    if None in maps:
        img, rng = maps[None]
        return _distance(sample_bilinear(img, uv), scale, midlevel, rng)
    from meshbake.mesh.udim import sample_tiles

    return sample_tiles({t: t for t in maps}, uv,
                        lambda t, at: _distance(sample_bilinear(maps[t][0], at), scale, midlevel, maps[t][1]))


def displace(mesh, height, scale=None, midlevel=None, subdivisions=None, max_edge_length=None,
             scheme="midpoint", height_range=None, notes=None) -> trimesh.Trimesh:
    validate.choice("scheme", scheme, SCHEMES)
    _distance(np.zeros(1), scale, midlevel, None)  # validate before the work
    mesh = load_mesh(mesh, "mesh")
    uv = getattr(mesh.visual, "uv", None)
    if uv is None or len(uv) != len(mesh.vertices):
        name = mesh.metadata.get("name", "mesh")
        raise InputError(f"{name}: has no UVs to sample the height map at (bake it with `meshbake bake`, "
                         "which unwraps it, or unwrap it first)")
    maps, msgs = _read_maps(height, height_range)
    if notes is not None:
        notes.extend(msgs)
    levels = _levels(mesh, subdivisions, max_edge_length)
    _check_memory(len(mesh.faces), levels)
    # Directions: the bake's ray normals, interpolated through subdivision like the UVs.
    carried = np.column_stack([np.asarray(uv, dtype=np.float64), ray_normals(mesh, "averaged")])
    v, f, carried = subdivide(mesh.vertices, mesh.faces, carried, levels, scheme)
    t, d = carried[:, :2], carried[:, 2:]
    group, first = position_groups(v, return_first=True)
    amount = _sample(maps, t, scale, midlevel)
    # One displacement per position: seams and split normals move together.
    amount = np.bincount(group, weights=amount)[group] / np.bincount(group)[group]
    d = normalised(d, axis=-1)[first][group]
    out_v = v + amount[:, None] * d
    out = trimesh.Trimesh(out_v, f, process=False, visual=trimesh.visual.TextureVisuals(uv=t))
    out.vertex_normals = smooth_normals(out_v, f, group)  # positions moved together: same groups
    return out
