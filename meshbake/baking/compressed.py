"""``--compress bc``: the bake's textures as block-compressed DDS files with mip chains that stay right.

Contract
- Written beside the PNGs (which stay), named like them with ``.dds``:
  ``{stem}_normal.dds`` BC5_UNORM (the tangent-space map's X and Y in R and
  G, in ``--normal-convention``; the engine rebuilds Z), ``{stem}_base_color.dds``
  and ``{stem}_emissive.dds`` BC7_UNORM_SRGB (colour), ``{stem}_orm.dds``
  BC7_UNORM (the ORM of :mod:`meshbake.baking.material`; without it a baked
  metallic-roughness map is written the same way as
  ``{stem}_metallic_roughness.dds``), and BC4_UNORM for the one-channel maps
  (ao, height, curvature, thickness, occlusion texture). Other maps (object
  normals, positions, labels, the misses mask) stay PNG only.
- Every file has the full chain down to 1x1 (:mod:`meshbake.mesh.mips`):
  chart-aware box means of the float maps (only the valid texels of each
  footprint, so no chart texel takes weight from the background), colour
  averaged in linear light and then sRGB-encoded, normal levels the
  renormalised mean of the level-0 normals. ``--toksvig``: the packed
  texture's roughness (G) at each level is Toksvig's widening of the level's
  mean roughness by that level's ``|N_avg|``
  (:func:`meshbake.mesh.mips.toksvig_roughness`); it needs the normal map.
- ``dds_names(maps, orm)`` -> {key: file suffix}; ``textures(result, occlusion)``
  -> {key: DDS bytes}; ``report_entry(files)`` -> the report's ``compressed``.
  The levels each file is made of, public for the benchmark: ``normal_levels``,
  ``packed_levels``, ``srgb_rgba``, and ``rgba8`` (a [0, 1] level -> the RGBA
  bytes the encoder takes, rounded as the PNG's quantise).
- UDIM bakes: ``textures`` runs on each tile's result, and the files are
  named like the tile PNGs (``{stem}_normal.1001.dds``:
  :mod:`meshbake.baking.output`).
- Packings other than the ORM (``meshbake.baking.packing``, presets): each
  packed texture goes through ``packed_levels`` (its roughness channel, or
  smoothness = 1 - roughness, named) and is written BC7_UNORM (BC4_UNORM
  when it has one channel), named like its PNG (``{stem}_mask.dds``).
"""

from __future__ import annotations

import numpy as np

from meshbake.io import bc, dds
from meshbake.maps import MAPS
from meshbake.mesh import mips

from .material import orm_wanted

NORMAL = "normal"
PACKED = ("metallic_roughness",)  # written as the ORM when there is one


def _kind(name: str) -> str | None:
    spec = MAPS[name]
    if name == NORMAL:
        return "bc5"
    if spec.srgb:
        return "bc7_srgb"
    if name in PACKED:
        return "bc7"
    if spec.channels == 1 and spec.combine not in ("mask", "majority"):
        return "bc4"
    return None


def dds_names(maps, orm: bool | None = None, packs=()) -> dict:
    """{key: file suffix} of the DDS files of a bake of ``maps`` ("orm" for the packed texture); ``packs``
    (:func:`meshbake.baking.packing.plan`): the other packed textures too, keyed by their names."""
    orm = orm_wanted(maps) if orm is None else orm
    out = {}
    for name in maps:
        if _kind(name) is None or (orm and name in PACKED):
            continue
        out[name] = MAPS[name].suffix[:-len(".png")] + ".dds"
    if orm:
        out["orm"] = "_orm.dds"
    out.update({p.name: f"{p.suffix}.dds" for p in packs if p.name != "orm"})
    return out


def _unit(a: np.ndarray, top: float) -> np.ndarray:
    """``a`` clamped to [0, top] in place (np.clip is several times slower on large float arrays)."""
    np.maximum(a, 0.0, out=a)
    return np.minimum(a, np.float32(top), out=a)


_BAND_VALUES = 1 << 18  # floats quantised per step: the temporaries stay in the cache (2x faster at 4096^2)


def _bands(x: np.ndarray):
    """Row slices of ``x`` of about ``_BAND_VALUES`` values each."""
    rows = max(1, _BAND_VALUES // max(1, x[0].size))
    return [slice(y, y + rows) for y in range(0, x.shape[0], rows)]


def rgba8(img: np.ndarray) -> np.ndarray:
    """[0, 1] image (H, W), (H, W, 2..4) -> (H, W, 4) uint8 (missing channels 0, alpha 255); RGBA
    uint8 passes."""
    if img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 4:
        return img
    x = np.asarray(img, dtype=np.float32)
    x = x[..., None] if x.ndim == 2 else x
    out = np.zeros(x.shape[:2] + (4,), dtype=np.uint8)
    out[..., 3] = 255
    c = x.shape[2]
    for band in _bands(x):
        # round(clip(x, 0, 1) * 255), as the PNG's quantise, in float32 and into the output directly
        scaled = x[band] * np.float32(255.0)
        if np.isnan(scaled).any():
            raise ValueError("cannot encode NaN values")
        out[band, :, :c] = np.rint(_unit(scaled, 255.0), out=scaled)
    return out


def _file(enc, levels, fmt: str):
    """(the levels submitted to ``enc``, fmt, size): one DDS, its blocks gathered by ``_gather``."""
    return [enc.submit(rgba8(level), fmt) for level in levels], fmt, levels[0].shape[1::-1]


def _gather(files: dict) -> dict:
    return {key: dds.dds_bytes([get() for get in pending], w, h, fmt)
            for key, (pending, fmt, (w, h)) in files.items()}


def normal_levels(result) -> tuple:
    """([0, 1] RG images per level in the PNG's convention (BC5 holds X and Y alone), |N_avg| per level)."""
    from meshbake.mesh.encode import vectors_to_rgb

    units, lengths = mips.normal_mips(result.maps[NORMAL], result.valid)
    convention = result.settings.normal_convention
    return [vectors_to_rgb(u[..., :2], convention) for u in units], lengths


def _map_levels(result, name: str) -> list:
    levels = mips.mip_chain(result.maps[name], result.valid)
    if MAPS[name].srgb:
        return [srgb_rgba(level) for level in levels]
    image = MAPS[name].image
    return [image(result, level, None)[0] for level in levels]


def srgb_rgba(linear: np.ndarray) -> np.ndarray:
    """Linear RGB(A) in [0, 1] -> RGBA uint8, RGB sRGB-encoded to the PNG's codes
    (:func:`meshbake.io.texture.srgb_codes`), A linear."""
    from meshbake.io.texture import srgb_codes

    x = np.asarray(linear, dtype=np.float32)
    out = np.full(x.shape[:2] + (4,), 255, dtype=np.uint8)
    out[..., :3] = srgb_codes(x[..., :3])
    if x.shape[2] == 4 and not x[..., 3].min() >= 1.0:  # opaque (and NaN-free): the 255s stand
        out[..., 3] = rgba8(x[..., 3])[..., 0]
    return out


def packed_levels(packed: np.ndarray, valid, lengths=None, channel: int = 1, smoothness: bool = False) -> list:
    """Mip levels of a packed texture in [0, 1]; given ``lengths`` (|N_avg| per level), Toksvig on its
    roughness ``channel`` (G in an ORM; a Unity mask's A holds smoothness = 1 - roughness)."""
    levels = mips.mip_chain(packed, valid)
    if lengths is not None:
        for level, length in zip(levels[1:], lengths[1:]):
            r = level[..., channel]
            r = mips.toksvig_roughness(1.0 - r if smoothness else r, length)
            level[..., channel] = 1.0 - r if smoothness else r
    return levels


def textures(result, occlusion) -> dict:
    """{key: DDS bytes} of every texture ``dds_names`` lists for this result."""
    threads = result.settings.threads
    from .packing import plan

    names = dds_names(result.maps, orm_wanted(result.maps) and occlusion is not None, plan(result.settings))
    h, w = result.valid.shape
    with bc.Encoder(threads, texels=w * h * len(names)) as enc:
        return _gather(_submit_all(enc, result, names, occlusion))


def _submit_all(enc, result, names, occlusion) -> dict:
    """{key: submitted file}, the BC7 files first (the encoder's heaviest work starts while the other
    levels are made) unless --toksvig needs the normal map's lengths before the packed roughness."""
    toksvig = result.settings.toksvig and NORMAL in names
    lengths = None
    out = {}
    if toksvig:
        levels, lengths = normal_levels(result)
        out[NORMAL] = _file(enc, levels, "bc5")
    from .packing import pack_of, plan

    packs = {p.name: p for p in plan(result.settings)}
    packs.setdefault("orm", pack_of("orm"))  # the GLB's ORM whenever dds_names lists it
    for key in sorted(names, key=lambda k: k not in (*PACKED, *packs) and _kind(k) != "bc7_srgb"):
        if key in out:
            continue
        if key == NORMAL:
            out[key] = _file(enc, normal_levels(result)[0], "bc5")
        elif key in packs:
            out[key] = _packed_file(enc, result, packs[key], lengths)
        elif key in PACKED:
            packed = np.clip(np.asarray(result.maps[key], dtype=np.float32), 0.0, 1.0)
            out[key] = _file(enc, packed_levels(packed, result.valid, lengths), "bc7")
        else:
            out[key] = _file(enc, _map_levels(result, key), _kind(key))
    return {key: out[key] for key in names}


def _packed_file(enc, result, pack, lengths):
    """A packed texture (the ORM, Unity's mask, a channel spec), made by the one packer as its PNG is: BC7,
    or BC4 when it is one channel; Toksvig on its roughness (or smoothness) channel when it has one."""
    from .packing import pack_image

    image = pack_image(result, pack)
    rough = [i for i, c in enumerate(pack.channels) if c in ("roughness", "smoothness")]
    levels = packed_levels(image, result.valid, lengths if rough else None, rough[0] if rough else 1,
                           bool(rough) and pack.channels[rough[0]] == "smoothness")
    return _file(enc, levels, "bc4" if image.shape[2] == 1 else "bc7")


def warnings_for(settings, maps) -> list:
    out = []
    if settings.toksvig and settings.compress != "bc":
        out.append("--toksvig has no effect without --compress bc (it shapes the DDS roughness mips)")
    elif settings.toksvig and (NORMAL not in maps or not (set(PACKED) & set(maps))):
        out.append("--toksvig needs the normal and metallic-roughness maps (it widens the packed roughness by "
                   "the normal map's variance)")
    return out


def report_entry(files: dict) -> dict:
    out = {}
    for key, path in files.items():
        head = dds.read_header(path.read_bytes()[:148])
        fmt = next(f for f, (code, _) in dds.FORMATS.items() if code == head["dxgi_format"])
        out[key] = {"file": path.name, "format": fmt.upper().replace("_SRGB", " sRGB"),
                    "dxgi_format": head["dxgi_format"], "mips": head["mips"]}
    return out

