"""UDIM tiles: a low whose UVs leave [0, 1] in whole tiles bakes one set of maps per tile.

Contract
- Tile numbering (Mari's): u in [k, k + 1], v in [j, j + 1] is tile
  ``1001 + k + 10 j`` with 0 <= k <= 9 and 0 <= j <= 99 (so 1001 to 1999).
- ``plan(uv, faces, mode, name) -> Plan(tiles, warnings, wrap, reason)``;
  ``plan_tiles(...) -> (tiles, warnings)`` is its short form. ``mode`` "off" (no
  tiles: ``[]``; UVs outside [0, 1] are simply not baked), "on" (tiles
  whenever UVs lie outside [0, 1] by more than ``EPS``) or "auto" (default):
  tiles only where the UVs are laid out as tiles: not a glTF / GLB low (``name``
  ending .gltf / .glb: there UVs outside [0, 1] wrap, the sampler repeats), every
  chart (faces joined by shared UV vertices) inside one tile, and no two tiles
  whose charts coincide once wrapped into [0, 1] (the texels they cover at
  ``OVERLAP_RES``^2 agree by more than ``COINCIDE``, intersection over union:
  a repeating layout; a real UDIM set packs other charts into each tile, and
  stacked shells inside one tile are allowed). Otherwise one map is
  baked with each face's UVs wrapped into [0, 1] by its tile (``wrap``), with a
  warning saying why; ``reason`` says why tiles were (or were not) made and is
  the report's ``udim.reason``. ``tiles`` is the
  sorted list of tiles the faces touch (a face belongs to the tile of its UV
  centroid). A face whose UVs straddle a tile border (by more than ``EPS``) is
  a warning: each tile bakes the part of it inside the tile. Faces whose
  centroid has u or v below 0 are in no tile (a warning: not baked); u beyond
  10 or a tile beyond 1999 is an ``InputError``. A low whose faces all lie in
  tile 1001 (slivers outside [0, 1] included) bakes one untiled map set.
- ``offset(tile) -> (k, j)``: what to subtract from the UVs to bake that tile
  in the unit square.
- ``tile_path(path, tile)``: ``{stem}_normal.png`` -> ``{stem}_normal.1001.png``
  (the Mari / Substance naming); ``tiled_files(path)`` -> {tile: path} of the
  tiles next to an untiled name (empty when there are none).
- ``check_memory(bytes_per_tile, tiles, size)``: ``UsageError`` when all the
  tiles' maps would not fit in memory, naming the tile count and size.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from meshbake.core.errors import InputError, UsageError

from .modes import UDIM_MODES

EPS = 1e-4  # UV units: rounding error allowed outside [0, 1] and across a tile border
FIRST, LAST = 1001, 1999
COINCIDE, OVERLAP_RES = 0.9, 128  # auto: two tiles whose wrapped charts agree this much repeat


@dataclass
class Plan:
    tiles: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    wrap: bool = False  # bake one map with each face's UVs wrapped into [0, 1]
    reason: str = ""


def tile_number(k, j):
    return FIRST + np.asarray(k) + 10 * np.asarray(j)


def offset(tile: int) -> tuple:
    return (tile - FIRST) % 10, (tile - FIRST) // 10


def plan_tiles(uv, faces, mode: str = "auto", name: str = "low mesh") -> tuple:
    """(sorted tiles touched, warnings); [] when the UVs stay in [0, 1], mode is "off" or auto declines."""
    p = plan(uv, faces, mode, name)
    return p.tiles, p.warnings


def plan(uv, faces, mode: str = "auto", name: str = "low mesh") -> Plan:
    """Whether (and which) UDIM tiles to bake; see the module contract."""
    if mode not in UDIM_MODES:
        raise UsageError(f"udim must be one of {', '.join(UDIM_MODES)}, got {mode!r}")
    uv = np.asarray(uv, dtype=np.float64)
    if mode == "off" or uv.size == 0 or (uv.min() >= -EPS and uv.max() <= 1 + EPS):
        return Plan()
    corners = uv[np.asarray(faces)]  # (F, 3, 2)
    cell = np.floor(corners.mean(axis=1)).astype(np.int64)  # (F, 2): k, j of each face
    below = (cell < 0).any(axis=1)
    if (cell[~below] == 0).all() and not _is_gltf(name):
        return Plan()  # one map in [0, 1], as without UDIM (slivers outside it are not baked)
    if mode == "auto":
        why = _not_tiles(name, uv, np.asarray(faces), cell)
        if why:
            return Plan(warnings=[f"{name}: UVs reach past [0, 1] but {why}: baked as one map with the UVs "
                                  "wrapped into [0, 1], not as UDIM tiles (--udim on splits them anyway)"],
                        wrap=True, reason=why)
    return _tiles(name, corners, cell, "UVs laid out as tiles" if mode == "auto" else "--udim on")


def _tiles(name, corners, cell, reason) -> Plan:
    below = (cell < 0).any(axis=1)
    beyond = ~below & ((cell[:, 0] > 9) | (cell[:, 1] > 99))
    if beyond.any():
        k, j = cell[beyond][0]
        raise InputError(f"{name}: {int(beyond.sum())} faces lie beyond tile 1999 (e.g. at u {k}..{k + 1}, "
                         f"v {j}..{j + 1}): UDIM has 10 tiles across (u < 10) and ends at 1999")
    tiles = sorted(int(t) for t in np.unique(tile_number(cell[~below, 0], cell[~below, 1])))
    if tiles in ([], [FIRST]):
        return Plan()  # one map in [0, 1], as without UDIM (slivers outside it are not baked)
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    straddle = ~below & ((lo < cell - EPS) | (hi > cell + 1 + EPS)).any(axis=1)
    warn = []
    if below.any():
        warn.append(f"{name}: {int(below.sum())} faces have UVs below 0, outside every UDIM tile: not baked")
    if straddle.any():
        warn.append(f"{name}: {int(straddle.sum())} faces straddle a UDIM tile border; each tile bakes "
                    "the part inside it (split the UVs at tile borders for clean tiles)")
    return Plan(tiles, warn, reason=reason)


def _is_gltf(name) -> bool:
    return Path(str(name)).suffix.lower() in (".gltf", ".glb")


def _not_tiles(name, uv, faces, cell) -> str:
    """Why UVs outside [0, 1] are not a UDIM layout ("" when they are one)."""
    if _is_gltf(name):
        return "in glTF UVs outside [0, 1] repeat the texture (wrapping)"
    tile = (cell[:, 0] - cell[:, 0].min()) + (cell[:, 1] - cell[:, 1].min()) * (np.ptp(cell[:, 0]) + 1)
    if len(np.unique(tile)) < 2:
        return "all faces lie in one tile"
    chart = _charts(len(uv), faces)
    pairs = np.unique(chart * (tile.max() + 1) + tile)
    if len(pairs) > len(np.unique(chart)):
        return "a UV chart runs across a tile border (UVs laid out to repeat, not as tiles)"
    same = _coincidence(wrapped(uv, faces, cell)[0], tile)
    if same > COINCIDE:
        return (f"the charts of two tiles coincide once wrapped into [0, 1] ({100 * same:.0f}% of their texels): "
                "UVs laid out to repeat")
    return ""


def _charts(n_vertices, faces) -> np.ndarray:
    """The UV chart of each face: faces joined by shared (UV) vertices."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    a, b = faces[:, [0, 1]].reshape(-1), faces[:, [1, 2]].reshape(-1)
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(n_vertices, n_vertices))
    return connected_components(graph, directed=False)[1][faces[:, 0]]


def wrapped(uv, faces, cell=None) -> tuple:
    """(corner UVs (3F, 2), faces (F, 3) into them): each face's UVs moved into [0, 1] by its tile."""
    corners = np.asarray(uv, dtype=np.float64)[np.asarray(faces)]
    cell = np.floor(corners.mean(axis=1)) if cell is None else cell
    return (corners - cell[:, None, :]).reshape(-1, 2), np.arange(corners.shape[0] * 3).reshape(-1, 3)


def _coincidence(corner_uv, tile) -> float:
    """The largest intersection over union, over pairs of tiles, of the texels their wrapped faces cover."""
    from .raster import UVRasteriser

    faces = np.arange(len(corner_uv)).reshape(-1, 3)
    tiles = np.unique(tile)
    seen = np.zeros((len(tiles), OVERLAP_RES * OVERLAP_RES), dtype=np.float32)
    for i, t in enumerate(tiles):
        rec = UVRasteriser(corner_uv, faces[tile == t], OVERLAP_RES, OVERLAP_RES).band(0, OVERLAP_RES)
        seen[i, rec.texel] = 1.0
    both = seen @ seen.T  # texels covered by tiles i and j
    area = np.diag(both)
    iou = both / np.maximum(area[:, None] + area[None, :] - both, 1.0)
    np.fill_diagonal(iou, 0.0)
    return float(iou.max())


def tile_path(path, tile: int) -> Path:
    p = Path(path)
    return p.with_name(f"{p.stem}.{tile}{p.suffix}")


def tiled_files(path) -> dict:
    """{tile: path} of ``stem.1001.ext``-style files next to ``path`` (``stem.ext``)."""
    p = Path(path)
    pattern = re.compile(re.escape(p.stem) + r"\.(1\d\d\d)" + re.escape(p.suffix) + "$")
    if not p.parent.is_dir():
        return {}
    out = {}
    for f in p.parent.iterdir():
        m = pattern.match(f.name)
        if m and FIRST <= int(m.group(1)) <= LAST:
            out[int(m.group(1))] = f
    return dict(sorted(out.items()))


def check_memory(tile_bytes: int, tiles, size, available: int) -> None:
    """Refuse, before any casting, a UDIM bake whose finished maps for all tiles would not fit."""
    need = tile_bytes * len(tiles)
    if need > 0.9 * available:
        w, h = size
        raise UsageError(f"{len(tiles)} UDIM tiles ({tiles[0]}..{tiles[-1]}) at {w}x{h} need about "
                         f"{need / 2**30:.1f} GiB, more than the {available / 2**30:.1f} GiB available; "
                         "use a smaller --size or fewer maps")


def combine(results: dict, glb_tile_note: bool = True):
    """One BakeResult for a UDIM bake from {tile: BakeResult}: the first tile's result (so
    ``maps`` stays one set of arrays) with ``tiles`` = all of them and the report summed."""
    tiles = sorted(results)
    first = results[tiles[0]]
    report = first.report
    per_tile, warnings = {}, []
    for t in tiles:
        r = results[t].report
        per_tile[str(t)] = {k: r[k] for k in ("samples", "rays", "hit_fraction", "coverage", "misses")}
        per_tile[str(t)]["maps"] = r["maps"]
        warnings += [w for w in r["warnings"] if w not in warnings]
    samples = sum(results[t].report["samples"] for t in tiles)
    report["rays"] = sum(results[t].report["rays"] for t in tiles)
    report["hit_fraction"] = sum(results[t].report["hit_fraction"] * results[t].report["samples"]
                                 for t in tiles) / max(samples, 1)
    report["samples"] = samples
    if len(tiles) > 1 and glb_tile_note:
        warnings.append(f"the GLB's textures are tile {tiles[0]} only (glTF has no UDIM); "
                        f"the maps of tiles {', '.join(map(str, tiles[1:]))} are beside it")
    report["warnings"] = warnings
    report["udim"] = {"tiles": tiles, "per_tile": per_tile}
    first.tiles = results
    return first


def resolve(path) -> dict:
    """{tile: path} when ``path`` names a tiled map, else {}: ``x.<UDIM>.png`` or ``x.1001.png``
    (the tiles beside it), or ``x.png`` that does not exist while ``x.1001.png`` ... do."""
    import os

    p = Path(os.fspath(path))
    m = re.match(r"(.*)\.(<UDIM>|1\d\d\d)$", p.stem)
    if m:
        tiles = tiled_files(p.with_name(m.group(1) + p.suffix))
        if not tiles:
            raise InputError(f"{p}: no UDIM tiles {m.group(1)}.1001{p.suffix} ... found")
        return tiles
    return {} if p.exists() else tiled_files(p)


def vertex_tiles(uv) -> np.ndarray:
    """The tile of each UV point (one on a border goes to the tile below / left of it)."""
    cell = np.maximum(np.floor(np.asarray(uv, dtype=np.float64) - EPS), 0).astype(np.int64)
    return tile_number(cell[:, 0], cell[:, 1])


def sample_tiles(tiles: dict, uv, sample) -> np.ndarray:
    """``sample(path, uv_in_tile) -> values`` per tile, at each UV point's own tile; a point
    whose tile has no map is an InputError naming the tile."""
    uv = np.asarray(uv, dtype=np.float64)
    which = vertex_tiles(uv)
    missing = sorted(set(np.unique(which).tolist()) - set(tiles))
    if missing:
        raise InputError(f"the mesh's UVs reach UDIM tile(s) {', '.join(map(str, missing))}, which have no "
                         f"map (tiles found: {', '.join(map(str, tiles))})")
    out = np.empty(len(uv))
    for tile, path in tiles.items():
        sel = which == tile
        if sel.any():
            out[sel] = sample(path, uv[sel] - np.asarray(offset(tile), dtype=np.float64))
    return out


def mosaic(images: dict) -> tuple:
    """(one image holding every tile at its place, (columns, rows) of tiles): tile 1001 + k + 10 j
    at column k, row j counted from the bottom (v up), so UVs / (columns, rows) sample it. Tiles
    not given are black. All tiles must have one shape."""
    shapes = {img.shape for img in images.values()}
    if len(shapes) != 1:
        raise InputError(f"UDIM tiles of different sizes: {', '.join(sorted(map(str, shapes)))}")
    (shape,) = shapes
    h, w = shape[:2]
    cols = 1 + max(offset(t)[0] for t in images)
    rows = 1 + max(offset(t)[1] for t in images)
    out = np.zeros((rows * h, cols * w) + shape[2:], dtype=next(iter(images.values())).dtype)
    for t, img in images.items():
        k, j = offset(t)
        top = (rows - 1 - j) * h  # image row 0 is the top, v = rows
        out[top:top + h, k * w:(k + 1) * w] = img
    return out, (cols, rows)
