"""What a preview draws, prepared on the CPU: mesh arrays, tangent frames, textures, height units.

Contract
- ``prepare(mesh, normal_map=None, height_map=None, albedo=None, tangents=None,
  height_range=None, height_scale=None) -> Scene``. ``mesh`` is a path or a
  trimesh mesh (loaded with ``meshbake.load_mesh``, exact UVs and normals).
- Tangents: ``tangents`` (V, 4) when given; a method name ("mikktspace" or
  "lengyel") recomputes them that way, ignoring any TANGENT in the file (as
  Blender, Unity and Unreal do); else (None) the GLB's TANGENT (read with
  ``meshbake.io.gltf.read_glb``, which trimesh's loader drops) when the file has
  one for the same vertices; else MikkTSpace. Recomputed frames come from
  ``split_tangent_space``, i.e. exactly the frames the bake uses.
- Maps are ``(H, W[, C])`` arrays in [0, 1] with row 0 = top of the image
  (v = 1), or paths read with ``meshbake.io.png``. A GLB's embedded normal
  texture stands in when no normal map is given, its occlusionTexture (red
  channel) when no ``ao_map`` is given; the AO map multiplies the ambient term.
- Heights in object units: ``h = (value - mid) * scale``. From the map's
  ``meshbake:height_min/max`` (or ``height_range``): scale = max - min,
  mid = -min / (max - min). Without a range: Welsh's s = 0.04, b = -0.02 in
  texture units, i.e. scale = 0.04 * the UV-to-object scale, mid = 0.5.
  ``height_scale`` replaces scale, keeping mid.
- ``uv_scale``: object units per unit of u and of v (UV-area-weighted RMS of
  |dP/du|, |dP/dv| over the faces), turning UV offsets into object distances;
  computed when there is a height map (nothing else uses it).
- ``frames=False`` skips the tangents when only phong will be drawn (they cost
  more than the frame itself on a large mesh).
- UDIM: a map path naming tiles (``x_normal.<UDIM>.png``, ``x_normal.1001.png``,
  or ``x_normal.png`` with only its tiles beside it, :mod:`meshbake.mesh.udim`) is
  drawn as one mosaic of its tiles, the UVs scaled into it; height tiles are
  brought to one range. Every map of a scene then needs that tile layout.
- ``require(mode)`` raises ``InputError`` with one line when the mode needs UVs
  or a map the scene lacks. ``tessellated()`` is the displacement mode's
  subdivided copy (midpoint, so it stays on the facets the height was baked from).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from meshbake.core.errors import InputError, UsageError
from meshbake.height.heightmap import height_range_from_text
from meshbake.mesh.tangent_space import METHODS

WELSH_SCALE = 0.04  # Welsh's s (texture units); b = -s / 2, i.e. mid = 0.5
NEEDS_UV = {"normal", "bump", "parallax", "pom", "displacement"}
NEEDS_NORMAL = {"normal"}
NEEDS_HEIGHT = {"bump", "parallax", "pom", "displacement"}
TESSELLATION_BUDGET = 1_000_000  # triangles of the displacement copy
MAX_LEVELS = 6


@dataclass
class Map:
    data: np.ndarray  # (H, W[, C]) float in [0, 1], row 0 = top
    bits: int  # 8 or 16: how to upload without losing precision (0 = float)
    name: str
    text: dict = field(default_factory=dict)  # the PNG's text chunks
    tiles: tuple | None = None  # UDIM: (columns, rows) of tiles in this mosaic (meshbake.mesh.udim)


@dataclass
class Scene:
    name: str
    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    tangents: np.ndarray | None
    normal_map: Map | None = None
    height_map: Map | None = None
    ao_map: Map | None = None  # multiplies the ambient term
    albedo: Map | str | None = None  # None = plain grey, "checker", or a Map
    height_scale: float = 0.0
    height_mid: float = 0.5
    uv_scale: tuple = (1.0, 1.0)
    repeat: bool = False  # repeat-wrap textures (UVs leave [0, 1]) instead of clamping
    _tess: tuple | None = field(default=None, repr=False)

    @property
    def center(self) -> np.ndarray:
        lo, hi = self.positions.min(0), self.positions.max(0)
        return (lo + hi) / 2

    @property
    def radius(self) -> float:
        r = float(np.linalg.norm(self.positions - self.center, axis=1).max())
        return max(r, 1e-9)

    @property
    def height_extent(self) -> float:
        """The largest |height| the map can displace by, in object units."""
        if self.height_map is None:
            return 0.0
        return abs(self.height_scale) * max(abs(self.height_mid), abs(1 - self.height_mid))

    def available(self, mode: str) -> str | None:
        """None when ``mode`` can be drawn, else why not (a short phrase)."""
        if mode in NEEDS_UV and self.uv is None:
            return "has no UVs"
        if mode in NEEDS_NORMAL and self.normal_map is None:
            return "needs a normal map"
        if mode in NEEDS_HEIGHT and self.height_map is None:
            return "needs a height map"
        return None

    def require(self, mode: str) -> None:
        why = self.available(mode)
        if why == "has no UVs":
            raise InputError(f"{self.name}: has no UVs, which --mode {mode} needs (bake it with `meshbake bake`, "
                             "which unwraps it, and preview the .glb it writes)")
        if why == "needs a normal map":
            raise InputError(f"--mode {mode} needs a normal map (--normal-map PNG)")
        if why == "needs a height map":
            raise InputError(f"--mode {mode} needs a height map (--height-map PNG)")
        if (self.albedo == "checker" or isinstance(self.albedo, Map)) and self.uv is None:
            raise InputError(f"{self.name}: has no UVs, which a checker or texture albedo needs")

    def tessellated(self):
        """(positions, normals, tangents, uv, directions, displacement uv, faces) of the subdivided copy."""
        if self._tess is None:
            self._tess = _tessellate(self)
        return self._tess


def prepare(mesh, normal_map=None, height_map=None, albedo=None, tangents=None, height_range=None,
            height_scale=None, frames=True, ao_map=None) -> Scene:
    from meshbake.io.load import load_mesh
    from meshbake.mesh.uv_unwrap import has_uvs

    source = mesh
    mesh = load_mesh(mesh, "mesh")
    name = mesh.metadata.get("name") or (os.path.basename(os.fspath(source)) if _is_path(source) else "mesh")
    uv = np.asarray(mesh.visual.uv, dtype=np.float64) if has_uvs(mesh) else None
    want_frames = frames
    frames, embedded, embedded_ao = None, None, None
    if _is_path(source) and os.fspath(source).lower().endswith((".glb", ".gltf")):
        frames, embedded, embedded_ao = _glb_extras(source, mesh)
    method = "mikktspace"
    if isinstance(tangents, str):  # a method: recompute, whatever the file carries
        if tangents not in METHODS:
            raise UsageError(f"tangents must be one of {', '.join(METHODS)}, got {tangents!r}")
        method, frames = tangents, None
    elif tangents is not None:
        frames = np.asarray(tangents, dtype=np.float64)
        if frames.shape != (len(mesh.vertices), 4):
            raise UsageError(f"tangents must be ({len(mesh.vertices)}, 4), got {frames.shape}")
    if uv is not None and frames is None and want_frames:  # phong alone needs no frames: skip the cost
        from meshbake.mesh.tangent_space import split_tangent_space

        mesh, _, frames = split_tangent_space(mesh, method)
        uv = np.asarray(mesh.visual.uv, dtype=np.float64)
    scene = Scene(name=name, positions=np.asarray(mesh.vertices, dtype=np.float64),
                  normals=np.asarray(mesh.vertex_normals, dtype=np.float64),
                  faces=np.asarray(mesh.faces, dtype=np.int64), uv=uv, tangents=frames)
    if uv is not None:
        if height_map is not None:
            scene.uv_scale = uv_to_object_scale(scene.positions, uv, scene.faces)
        scene.repeat = bool(uv.min() < -1e-3 or uv.max() > 1 + 1e-3)
    if normal_map is not None:
        scene.normal_map = load_map(normal_map, "normal map", channels=3)
    elif embedded is not None:
        scene.normal_map = _decode_embedded(embedded, name)
    if ao_map is not None:
        if uv is None:
            raise InputError(f"{name}: has no UVs, so the AO map cannot be applied")
        scene.ao_map = load_map(ao_map, "AO map", channels=1)
    elif embedded_ao is not None:
        scene.ao_map = _decode_embedded(embedded_ao, name, "occlusion texture")
    if height_map is not None:
        _set_height(scene, height_map, height_range, height_scale)
    if albedo is not None:
        scene.albedo = "checker" if isinstance(albedo, str) and albedo == "checker" else \
            load_map(albedo, "albedo", channels=3)
    _fit_tiles(scene)
    return scene


def _fit_tiles(scene: Scene) -> None:
    """UDIM maps are drawn as one mosaic: the UVs are scaled into it (and uv_scale with them)."""
    maps = [m for m in (scene.normal_map, scene.height_map, scene.ao_map, scene.albedo) if isinstance(m, Map)]
    grids = {m.tiles for m in maps}
    if grids <= {None} or scene.uv is None:
        return
    if len(grids) > 1:
        raise InputError(f"{scene.name}: the maps do not share one UDIM tile layout "
                         f"({', '.join(m.name for m in maps)})")
    (grid,) = grids
    scene.uv = scene.uv / np.asarray(grid, dtype=np.float64)
    scene.uv_scale = tuple(s * g for s, g in zip(scene.uv_scale, grid))
    scene.repeat = False


def _is_path(x) -> bool:
    return isinstance(x, (str, bytes)) or hasattr(x, "__fspath__")


def load_map(source, role: str, channels: int, udim: bool = True) -> Map:
    """A map as floats in [0, 1], row 0 = top, with 1 or 3 channels; UDIM tiles as one mosaic."""
    from meshbake.io.png import read_png, to_luminance
    from meshbake.mesh.udim import resolve

    tiles = resolve(source) if udim and _is_path(source) else {}
    if tiles:
        return _load_tiles(tiles, role, channels)
    if isinstance(source, np.ndarray):
        data, bits, name, text = np.asarray(source, dtype=np.float64), 0, role, {}
    else:
        data, info = read_png(source)  # InputError (one line) for a missing or undecodable file
        bits, name, text = info["bit_depth"], os.path.basename(os.fspath(source)), info["text"]
    if data.ndim == 3 and data.shape[2] == 1:
        data = data[..., 0]
    if channels == 1 and data.ndim == 3:
        data = to_luminance(data)
    elif channels == 3 and data.ndim == 2:
        data = np.repeat(data[..., None], 3, axis=2)
    elif channels == 3:
        data = data[..., :3]
    if data.ndim not in (2, 3) or min(data.shape[:2]) < 1:
        raise InputError(f"{name}: {role} must be a 2-D image, got shape {data.shape}")
    if not np.isfinite(data).all():
        raise InputError(f"{name}: {role} has NaN or infinite values")
    return Map(np.clip(data, 0.0, 1.0), bits if bits in (8, 16) else 0, name, text)


def _load_tiles(tiles: dict, role: str, channels: int) -> Map:
    """The tiles' mosaic; heights with a range each are brought to the range of them all."""
    from meshbake.mesh.udim import mosaic

    maps = {t: load_map(p, role, channels, udim=False) for t, p in tiles.items()}
    ranges = {t: height_range_from_text(m.text, m.name) for t, m in maps.items()} if channels == 1 else {}
    text = {}
    if ranges and None not in ranges.values():
        lo, hi = min(r[0] for r in ranges.values()), max(r[1] for r in ranges.values())
        for t, m in maps.items():
            a, b = ranges[t]
            m.data = (a + m.data * (b - a) - lo) / (hi - lo) if hi > lo else m.data * 0
        text = {"meshbake:height_min": repr(lo), "meshbake:height_max": repr(hi)}
    data, grid = mosaic({t: m.data for t, m in maps.items()})
    first = next(iter(maps.values()))
    name = first.name.replace(f".{next(iter(maps))}.", ".<UDIM>.")
    return Map(data, max(m.bits for m in maps.values()), name, text, tiles=grid)


def _set_height(scene: Scene, source, height_range, height_scale) -> None:
    m = scene.height_map = load_map(source, "height map", channels=1)
    if height_range is None:
        height_range = height_range_from_text(m.text, m.name)
    if height_range is not None:
        lo, hi = (float(x) for x in height_range)
        span = hi - lo
        scene.height_scale = span
        scene.height_mid = -lo / span if span != 0 else 0.0
    else:
        scene.height_scale = WELSH_SCALE * float(np.sqrt(np.prod(scene.uv_scale)))
        scene.height_mid = 0.5
    if height_scale is not None:
        if not np.isfinite(height_scale):
            raise UsageError(f"--height-scale must be a finite number, got {height_scale}")
        scene.height_scale = float(height_scale)


def uv_to_object_scale(positions, uv, faces) -> tuple:
    from meshbake.mesh.tangent_space import face_derivatives

    dpdu, dpdv, det = face_derivatives(positions, uv, faces)
    w = np.abs(det)
    if not w.sum() > 0:
        return (1.0, 1.0)
    su = np.sqrt(np.sum(w * np.sum(dpdu ** 2, axis=1)) / w.sum())
    sv = np.sqrt(np.sum(w * np.sum(dpdv ** 2, axis=1)) / w.sum())
    return (float(su), float(sv))


def _glb_extras(path, mesh):
    """(TANGENT or None, embedded normal and occlusion texture bytes or None) of a GLB, when they fit ``mesh``."""
    from meshbake.io.gltf import read_glb

    try:
        g = read_glb(path)
    except InputError:
        return None, None, None
    frames = None
    t = g.get("TANGENT")
    pos = g.get("POSITION")
    if t is not None and pos is not None and len(t) == len(mesh.vertices):
        m = np.asarray(g.get("node_matrix", np.eye(4)), dtype=np.float64)
        world = pos.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
        scale = max(1.0, float(np.abs(world).max()))
        if np.allclose(world, mesh.vertices, atol=1e-5 * scale):  # same vertices in the same order
            xyz = t[:, :3].astype(np.float64) @ m[:3, :3].T
            xyz /= np.maximum(np.linalg.norm(xyz, axis=1, keepdims=True), 1e-30)
            w = np.where(t[:, 3] < 0, -1.0, 1.0) * np.sign(np.linalg.det(m[:3, :3]) or 1.0)
            frames = np.column_stack([xyz, w])
    return frames, g.get("normal_texture_png"), g.get("occlusion_texture_png")


def _decode_embedded(data: bytes, name: str, role: str = "normal texture") -> Map:
    """An embedded texture: RGB for the normal texture, the red channel for the occlusion texture (as glTF)."""
    from meshbake.io.png_read import read_png_bytes

    try:
        img, info = read_png_bytes(data)  # the same size checks before decoding as a PNG file
    except InputError as exc:
        raise InputError(f"{name}: embedded {role}: {exc}") from None
    if role == "occlusion texture":
        return Map(img if img.ndim == 2 else img[..., 0], info["bit_depth"], f"{name} (embedded {role})")
    if img.ndim != 3:
        raise InputError(f"{name}: embedded {role} is not an RGB image")
    return Map(img[..., :3], info["bit_depth"], f"{name} (embedded {role})")


def _tessellate(scene: Scene):
    from meshbake.mesh.normals import average_by_position, position_groups
    from meshbake.remesh.subdivide import midpoint_level

    v, f = scene.positions, scene.faces
    # Displacement directions: normals pooled by position, as the bake's ray normals.
    d = average_by_position(v, np.arange(len(v)), scene.normals)
    packed = np.column_stack([scene.uv, scene.normals, scene.tangents, d])
    for _ in range(_levels(scene)):
        v, f, packed, _ = midpoint_level(v, f, packed)
    uv, n, t, d = packed[:, :2], packed[:, 2:5], packed[:, 5:9], packed[:, 9:12]
    # Every copy of a position samples the height at one UV, so seams do not crack.
    group = position_groups(v)
    first = np.empty(group.max() + 1, dtype=np.int64)
    first[group[::-1]] = np.arange(len(group))[::-1]
    duv = uv[first[group]]
    d = d[first[group]]
    return v, n, t, uv, d, duv, f


def _levels(scene: Scene) -> int:
    """Enough levels for UV edges of ~2 height texels, within the triangle budget."""
    h, w = scene.height_map.data.shape[:2]
    e = scene.uv[np.concatenate([scene.faces[:, [0, 1]], scene.faces[:, [1, 2]], scene.faces[:, [2, 0]]])]
    longest = float(np.percentile(np.linalg.norm((e[:, 0] - e[:, 1]) * [w, h], axis=1), 95))
    want = int(np.ceil(np.log2(max(longest / 2.0, 1.0))))
    budget = int(np.floor(np.log(max(TESSELLATION_BUDGET / max(len(scene.faces), 1), 1)) / np.log(4)))
    return max(0, min(want, budget, MAX_LEVELS))
