"""Write a bake's files: maps as linear PNGs, the low as GLB, and the report.

Contract
- Files in ``out_dir``: ``{stem}_normal.png``, ``{stem}_normal_object.png``,
  ``{stem}_height.png``, ``{stem}_misses.png`` (those baked), ``{stem}.glb``
  and ``{stem}_report.json``. Each goes to a temporary name first and is
  renamed into place, so an interrupted run leaves no half-written file.
- PNGs are linear data: no gamma, sRGB or ICC chunk. Normal maps are RGB at
  the chosen bit depth; the height map is 16-bit grayscale normalised to
  [0, 1] with ``meshbake:height_min`` / ``meshbake:height_max`` text chunks
  in object units; the misses map is 8-bit grayscale (white = no hit).
- The GLB's normalTexture is the tangent-space map in glTF's own (OpenGL,
  green = +B) convention, whatever convention the PNG was asked in.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .atomic import ensure_folder, write_bytes, write_text
from .encode import vectors_to_rgb
from .gltf import write_glb
from .paths import check_outputs, output_stem
from .pngio import encode_png

FILE_SUFFIX = {"normal": "_normal.png", "object_normal": "_normal_object.png",
               "height": "_height.png", "misses": "_misses.png"}


def stem_of(path, suffix: str = "_low") -> str:
    """LOW's file name without extension and without a trailing ``_low`` (or ``suffix``: "_high" for HIGH)."""
    stem = Path(str(path)).stem
    n = len(suffix)
    return stem[:-n] if stem.lower().endswith(suffix) and len(stem) > n else stem


def output_files(out_dir, stem: str, maps) -> dict:
    """{name: path} of every file ``save_result`` writes for these maps (checked before any work)."""
    out = Path(out_dir)
    stem = output_stem(stem)
    files = {name: out / f"{stem}{FILE_SUFFIX[name]}" for name in maps}
    files["glb"] = out / f"{stem}.glb"
    files["report"] = out / f"{stem}_report.json"
    return files


def map_image(result, name: str, convention: str | None = None) -> tuple:
    """(array in [0, 1], bit depth, text chunks) of one map as it is written."""
    s = result.settings
    m = result.maps[name]
    if name == "normal":
        return vectors_to_rgb(m, convention or s.normal_convention), s.bit_depth, None
    if name == "object_normal":
        return vectors_to_rgb(m, "opengl"), s.bit_depth, None
    if name == "height":
        info = result.report["maps"]["height"]
        img, text = height_image(m, info["min"], info["max"])
        return img, 16, text
    return m, 8, None


def height_image(height: np.ndarray, lo: float, hi: float) -> tuple:
    """Heights -> ([0, 1] image over [lo, hi], the meshbake:height_min/max text chunks)."""
    img = (height - lo) / (hi - lo) if hi > lo else np.zeros_like(height)
    return np.clip(img, 0.0, 1.0), {"meshbake:height_min": repr(float(lo)), "meshbake:height_max": repr(float(hi))}


def _encoded_maps(result) -> dict:
    """{name: PNG bytes}, plus "glb_normal": the GLB's OpenGL-convention map (shared when it is the same)."""
    out = {}
    for name in result.maps:
        img, bits, text = map_image(result, name)
        out[name] = encode_png(img, bit_depth=bits, text=text)
    if "normal" in result.maps:
        if result.settings.normal_convention == "opengl":
            out["glb_normal"] = out["normal"]
        else:
            img, bits, _ = map_image(result, "normal", "opengl")
            out["glb_normal"] = encode_png(img, bit_depth=bits)
    return out


def save_result(result, out_dir, stem: str = "bake") -> dict:
    planned = output_files(out_dir, stem, result.maps)
    check_outputs(planned.values(), result.inputs)
    ensure_folder(out_dir)
    t0 = time.perf_counter()
    files = {}
    encoded = _encoded_maps(result)
    for name in result.maps:
        path = write_bytes(planned[name], encoded[name])
        files[name] = path
        result.report["maps"].setdefault(name, {})["file"] = path.name
    low = result.low
    glb = write_glb(planned["glb"], low.vertices, low.vertex_normals, low.visual.uv,
                    result.tangents, low.faces, normal_texture_png=encoded.get("glb_normal"), name=stem)
    files["glb"] = glb
    result.report["glb"] = glb.name
    result.report["timings_s"]["write"] = round(time.perf_counter() - t0, 4)
    report_path = planned["report"]
    write_text(report_path, json.dumps(result.report, indent=2, default=_jsonable) + "\n")
    files["report"] = report_path
    return files


def _jsonable(obj):
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(type(obj).__name__)
