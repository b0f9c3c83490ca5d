"""Write a bake's files: maps as linear PNGs, the low as GLB, and the report.

Contract
- Files in ``out_dir``: one PNG per baked map, ``{stem}`` + the map's suffix
  (``{stem}_normal.png``, ``{stem}_normal_object.png``, ``{stem}_height.png``,
  ``{stem}_misses.png``, ...; see :data:`meshbake.maps.MAPS`), ``{stem}.glb``
  and ``{stem}_report.json`` (and ``{stem}_qa.png``, the QA sheet, for a ``qa=True`` bake:
  :mod:`meshbake.baking.qa`). Each goes to a temporary name first and is
  renamed into place, so an interrupted run leaves no half-written file.
- PNGs are linear data: no gamma, sRGB or ICC chunk. Each map's module says
  how it is written (channels, bit depth, value range and text chunks):
  normal maps are RGB at the chosen bit depth; the height map is 16-bit
  grayscale normalised to [0, 1] with ``meshbake:height_min`` /
  ``meshbake:height_max`` text chunks in object units; the misses map is
  8-bit grayscale (white = no hit).
- The GLB's material textures are the maps with a glTF slot: its
  normalTexture is the tangent-space map in glTF's own (OpenGL, green = +B)
  convention, whatever convention the PNG was asked in. Its occlusionTexture
  is what ``report["material"]["occlusion"]`` says (ao, the high's
  occlusion texture or their product, 8-bit); with metallic-roughness also
  baked, occlusion and metallic-roughness are one ORM texture, written once
  as ``{stem}_orm.png`` and used by both slots: glTF's packing, whatever the
  preset (so the GLB validates and reads right anywhere).
- Packed textures (``--pack`` / ``--preset``: ``{stem}_orm.png``,
  ``{stem}_mask.png``, ``{stem}_pack.png``) come from the one packer,
  :func:`meshbake.baking.packing.packed_textures`, 8-bit linear;
  ``report["packing"][name]["file"]`` names each. alphaMode / alphaCutoff / doubleSided come from the high's material
  the report names (``material.source``).
- UDIM bakes: every map, packed texture and DDS file once per tile, named
  like the tile PNGs (``{stem}_normal.1001.png``, ``{stem}_orm.1001.png``,
  ``{stem}_normal.1001.dds``; keys ``normal.1001``, ``orm.1001``,
  ``normal.1001.dds``); ``report["udim"]["per_tile"][tile]`` has each
  tile's ``maps``, ``packing`` and ``compressed``; the report's own are the
  first tile's (the one the GLB shows).
- ``compress="bc"``: the DDS files of :mod:`meshbake.baking.compressed` too
  (keys ``{name}.dds`` in the returned files, ``report["compressed"]``, and
  each map's ``dds`` in ``report["maps"]``); the PNGs and the GLB are unchanged.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from meshbake.core.atomic import ensure_folder, write_bytes, write_text
from meshbake.core.paths import check_outputs, output_stem
from meshbake.io.gltf import write_glb
from meshbake.io.png import encode_png, quantise
from meshbake.maps import MAPS
from meshbake.maps.spec import range_image

from .material import glb_material, orm_wanted
from .packing import occlusion_values, packed_textures, plan

FILE_SUFFIX = {name: spec.suffix for name, spec in MAPS.items()}


def stem_of(path, suffix: str = "_low") -> str:
    """LOW's file name without extension and without a trailing ``_low`` (or ``suffix``: "_high" for HIGH)."""
    stem = Path(str(path)).stem
    n = len(suffix)
    return stem[:-n] if stem.lower().endswith(suffix) and len(stem) > n else stem


def output_files(out_dir, stem: str, maps, file_format: str = "png", qa: bool = False, settings=None) -> dict:
    """{name: path} of every file ``save_result`` writes for these maps (checked before any work);
    the packed textures (:func:`meshbake.baking.packing.plan`) of ``settings``, else of these maps' defaults;
    with ``settings.compress == "bc"`` also the DDS files, keyed ``{name}.dds``."""
    from .settings import BakeSettings

    out = Path(out_dir)
    stem = output_stem(stem)
    files = {name: out / f"{stem}{map_suffix(name, file_format)}" for name in maps}
    settings = settings if settings is not None else BakeSettings(maps=tuple(maps))
    for pack in plan(settings):
        files[pack.name] = out / f"{stem}{pack.suffix}.png"
    if getattr(settings, "compress", "none") == "bc":
        from .compressed import dds_names

        names = dds_names(maps, None, plan(settings))
        files.update({f"{key}.dds": out / f"{stem}{suffix}" for key, suffix in names.items()})
    if qa:
        files["qa"] = out / f"{stem}_qa.png"
    files["glb"] = out / f"{stem}.glb"
    files["report"] = out / f"{stem}_report.json"
    return files


def map_suffix(name: str, file_format: str = "png") -> str:
    """The map's file suffix: ``.exr`` for maps with float values under ``--format exr``, else its PNG's."""
    if file_format == "exr" and MAPS[name].exr is not None:
        return MAPS[name].suffix[:-len(".png")] + ".exr"
    return MAPS[name].suffix


_BAND_TEXELS = 1 << 20  # texels turned into PNG samples per step


def map_image(result, name: str, convention: str | None = None) -> tuple:
    """(PNG samples as uint8 / uint16, bit depth, text chunks) of one map as it is written.

    The map's image function runs on a band of rows at a time and each band is quantised at
    once: no full-size float temporaries (at 8192^2 three of them were 2.4 GB per vector map).
    """
    m, image = result.maps[name], MAPS[name].image
    rows = max(1, _BAND_TEXELS // max(1, m.shape[1]))
    out = bits = text = None
    for y in range(0, m.shape[0], rows):
        img, bits, text = image(result, m[y:y + rows], convention)
        samples = quantise(img, bits)
        if out is None:
            out = np.empty(m.shape[:2] + samples.shape[2:], dtype=samples.dtype)
        out[y:y + rows] = samples
    return out, bits, text


def height_image(height: np.ndarray, lo: float, hi: float) -> tuple:
    """Heights -> ([0, 1] image over [lo, hi], the meshbake:height_min/max text chunks)."""
    return range_image(height, lo, hi, "height")


def _encoded_packs(result) -> dict:
    """{name: PNG bytes} of the packed textures (8-bit linear)."""
    return {name: encode_png(quantise(img[..., 0] if img.shape[2] == 1 else img, 8), bit_depth=8, srgb=srgb)
            for name, (_, img, srgb) in packed_textures(result).items()}


def _encoded_maps(result, occlusion=None, packs=None) -> dict:
    """({name: PNG bytes}, {glTF slot: PNG bytes}); a slot shares the map's bytes when they are the same.
    The maps are encoded on a thread each, up to the bake's ``threads`` (all cores by default; zlib and numpy
    release the GIL: compressing the PNGs was most of writing a bake)."""
    from meshbake.core.threads import default_threads, each

    names = list(result.maps)
    threads = getattr(result.settings, "threads", None) or default_threads()
    encoded = each(lambda name: _encoded_map(result, name), names, threads)
    out, slots = {}, {}
    for name, (data, slot) in zip(names, encoded):
        out[name] = data
        if slot is not None:
            slots[MAPS[name].gltf_slot] = slot
    return out, _material_slots(result, slots, occlusion, packs or {})


def _encoded_map(result, name) -> tuple:
    """(the file's bytes, the glTF slot's PNG bytes or None) of one map."""
    spec, data = MAPS[name], None
    if getattr(result.settings, "format", "png") == "exr" and spec.exr is not None:
        from meshbake.io.exr import encode_exr  # raw float values; the GLB still gets a PNG

        data = encode_exr(spec.exr(result, result.maps[name], None))
        if spec.gltf_slot is None:
            return data, None
    img, bits, text = map_image(result, name)
    png = encode_png(img, bit_depth=bits, text=text, srgb=spec.srgb)
    data = png if data is None else data
    if spec.gltf_slot is None:
        return data, None
    # glTF's normal maps are OpenGL's (green = +B); other maps ignore the convention.
    if result.settings.normal_convention == "opengl":
        return data, png
    gl_img, gl_bits, _ = map_image(result, name, "opengl")
    same = gl_bits == bits and np.array_equal(gl_img, img)
    return data, png if same else encode_png(gl_img, bit_depth=gl_bits)


def _material_slots(result, slots: dict, occlusion, packs: dict) -> dict:
    """The occlusion the report names in occlusionTexture, and the ORM (glTF's packing) when there is one."""
    if occlusion is None:
        return slots
    if orm_wanted(result.maps):
        slots["occlusionTexture"] = slots["metallicRoughnessTexture"] = packs["orm"]
    elif occlusion != "baked" or "occlusion_texture" in result.maps:  # else the ao PNG itself
        values = np.clip(occlusion_values(result.maps, occlusion), 0.0, 1.0)
        slots["occlusionTexture"] = encode_png(quantise(values, 8), bit_depth=8)
    return slots


def save_result(result, out_dir, stem: str = "bake") -> dict:
    sheet = result.qa.get("sheet")
    planned = output_files(out_dir, stem, result.maps, getattr(result.settings, "format", "png"), sheet is not None,
                           result.settings)
    tiles = sorted(result.tiles)
    if tiles:  # UDIM: {stem}_normal.1001.png, {stem}_orm.1001.png, {stem}_normal.1001.dds, ... (meshbake.mesh.udim)
        planned = _tile_files(planned, tiles)
    check_outputs(planned.values(), result.inputs)
    ensure_folder(out_dir)
    t0 = time.perf_counter()
    files, textures = {}, None
    compress = getattr(result.settings, "compress", "none") == "bc"
    for tile in tiles or [None]:
        r = result if tile is None else result.tiles[tile]
        packs = _encoded_packs(r)
        encoded, slots = _encoded_maps(r, (result.report.get("material") or {}).get("occlusion"), packs)
        textures = slots if textures is None else textures  # the GLB shows the first tile
        entries = _tile_report(result, tile)
        for name, png in packs.items():
            files[_key(name, tile)] = path = write_bytes(planned[_key(name, tile)], png)
            entries.setdefault("packing", {}).setdefault(name, {})["file"] = path.name
        for name in r.maps:
            files[_key(name, tile)] = path = write_bytes(planned[_key(name, tile)], encoded[name])
            entries["maps"].setdefault(name, {})["file"] = path.name
        if compress:
            _write_dds(r, planned, files, tile, entries, (result.report.get("material") or {}).get("occlusion"))
    if tiles:  # the first tile's, the one the GLB shows, stand for the bake
        first = result.report["udim"]["per_tile"][str(tiles[0])]
        for part in ("maps", "packing"):
            for name, entry in first.get(part, {}).items():
                result.report.setdefault(part, {}).setdefault(name, {}).update(entry)
        if "compressed" in first:
            result.report["compressed"] = first["compressed"]
    if "metallicRoughnessTexture" in textures and "orm" in result.report.get("packing", {}):
        result.report["material"]["orm"] = result.report["packing"]["orm"]["file"]
    if sheet is not None:
        files["qa"] = write_bytes(planned["qa"], encode_png(sheet, bit_depth=8))
        result.report["qa"]["sheet"] = files["qa"].name
    low = result.low
    glb = write_glb(planned["glb"], low.vertices, low.vertex_normals, low.visual.uv, result.tangents, low.faces,
                    textures=textures, name=stem, parts=_glb_parts(low),
                    material=glb_material(result.report.get("material")))
    files["glb"] = glb
    result.report["glb"] = glb.name
    timings, write = result.report["timings_s"], round(time.perf_counter() - t0, 4)
    timings["total"] = round(timings["total"] - timings.get("write", 0.0) + write, 4)  # saved again: replaced
    timings["write"] = write
    report_path = planned["report"]
    write_text(report_path, json.dumps(result.report, indent=2, default=jsonable) + "\n")
    files["report"] = report_path
    return files


def _key(name: str, tile) -> str:
    """The key of a file in the returned files: ``name``, or ``name.1001`` for a UDIM tile (``x.dds``: ``x.1001.dds``)."""
    if tile is None:
        return name
    base, dds = (name[:-len(".dds")], ".dds") if name.endswith(".dds") else (name, "")
    return f"{base}.{tile}{dds}"


def _tile_files(planned: dict, tiles) -> dict:
    """The planned files of a UDIM bake: each map, packed texture and DDS once per tile (``tile_path``)."""
    from meshbake.mesh.udim import tile_path

    out = {}
    for key, path in planned.items():
        if key in ("glb", "report", "qa"):
            out[key] = path
        else:
            out.update({_key(key, t): tile_path(path, t) for t in tiles})
    return out


def _tile_report(result, tile) -> dict:
    """The report entry holding a tile's ``maps`` / ``packing`` / ``compressed`` (the report itself without tiles)."""
    report = result.report if tile is None else result.report["udim"]["per_tile"][str(tile)]
    report.setdefault("maps", {})
    return report


def _write_dds(r, planned, files, tile, entries: dict, occlusion) -> None:
    """One tile's (or the bake's) DDS files (meshbake.baking.compressed) and its ``compressed`` entry."""
    from .compressed import report_entry, textures

    written = {}
    for key, data in textures(r, occlusion).items():
        name = _key(f"{key}.dds", tile)
        written[key] = files[name] = write_bytes(planned[name], data)
        if key in entries["maps"]:
            entries["maps"][key]["dds"] = written[key].name
    entries["compressed"] = report_entry(written)


def jsonable(obj):
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(type(obj).__name__)


def _glb_parts(low):
    """[(part name, its faces)] of a low with several named parts, else None (one node)."""
    from meshbake.io.parts import face_parts

    labels, names = face_parts(low)
    if len(names) < 2:
        return None
    return [(n or "unnamed", np.flatnonzero(labels == i)) for i, n in enumerate(names) if (labels == i).any()]
