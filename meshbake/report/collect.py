"""What a report page shows, read from a bake's files: its report JSON, its maps and its QA figures.

Contract
- ``find_bakes(out) -> [Path]``: the ``{stem}_report.json`` files directly in ``out`` (a ``bake`` folder),
  sorted; ``batch_bakes(out, batch) -> {asset id: Path}``: each baked asset's report JSON from
  ``batch_report.json``'s outputs.
- ``bake_data(report_json) -> dict``: the page's data (JSON-able): stem, the report itself, ``maps``
  (per map its file, size, channels, bit depth, stored range per channel in [0, 1] and the physical range
  the PNG's ``meshbake:*_min/max`` text chunks give, or a note for EXR files), ``qa`` (the figures,
  the sheet's file, ``flags``) and the GLB's file.
- ``qa_flags(figures) -> [str]``: the QA figures past their limits (misses, near-limit hits, texel density
  outside [``FLAG_DENSITY``, 1 / ``FLAG_DENSITY``]), one short phrase each.
- ``map_range(path)``: (size, channels, bits, [[lo, hi] per channel], {text chunks}) of one PNG; numpy on the
  whole image, no per-texel Python.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from meshbake.baking.qa import FLAG_DENSITY
from meshbake.core.errors import InputError

REPORT_SUFFIX = "_report.json"
NEAR_LIMIT_PCT = 5.0  # near-limit hits above this percentage of hit samples are flagged


def find_bakes(out) -> list:
    return sorted(p for p in Path(out).glob(f"*{REPORT_SUFFIX}") if p.is_file())


def batch_bakes(out, batch: dict) -> dict:
    found = {}
    for e in batch.get("assets", []):
        for rel in e.get("outputs", []):
            if rel.endswith(REPORT_SUFFIX) and (Path(out) / rel).is_file():
                found[e["id"]] = Path(out) / rel
    return found


def read_json(path) -> dict:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the report ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: not a meshbake report (a JSON object)")
    return data


def map_range(path) -> tuple:
    from PIL import Image

    with Image.open(path) as im:
        text = {k: v for k, v in getattr(im, "text", {}).items() if k.startswith("meshbake:")}
        bits = 16 if im.mode in ("I;16", "I;16B", "I", "I;16L") or "16" in im.mode else 8
        a = np.asarray(im)
    if a.dtype == np.uint16 or a.dtype == np.int32:
        bits = 16
    scale = float((1 << bits) - 1)
    a = a.reshape(a.shape[0], a.shape[1], -1)
    lo = a.reshape(-1, a.shape[2]).min(0) / scale
    hi = a.reshape(-1, a.shape[2]).max(0) / scale
    return [a.shape[1], a.shape[0]], a.shape[2], bits, [[round(float(x), 4), round(float(y), 4)]
                                                         for x, y in zip(lo, hi)], text


def _physical(text: dict) -> dict:
    """{quantity: [min, max]} from meshbake:height_min / meshbake:height_max style chunks."""
    out = {}
    for key, value in text.items():
        name = key[len("meshbake:"):]
        for end, i in (("_min", 0), ("_max", 1)):
            if name.endswith(end):
                try:
                    out.setdefault(name[:-len(end)], [None, None])[i] = float(value)
                except ValueError:
                    pass
    return {k: v for k, v in out.items() if None not in v}


def map_entries(folder: Path, report: dict) -> list:
    out = []
    for name, entry in (report.get("maps") or {}).items():
        file = (entry or {}).get("file")
        if not file:
            continue
        e = {"name": name, "file": file, "entry": {k: v for k, v in entry.items() if k != "file"}}
        path = folder / file
        if not path.is_file():
            e["note"] = "file missing"
        elif path.suffix.lower() != ".png":
            e["note"] = f"{path.suffix[1:].upper()} (float values): no thumbnail"
            e["bits"] = 32
        else:
            e["size"], e["channels"], e["bits"], e["range"], text = map_range(path)
            e["physical"] = _physical(text)
        out.append(e)
    return out


def qa_flags(figures: dict) -> list:
    f, flags = figures or {}, []
    if f.get("misses_pct", 0) > 0:
        flags.append(f"misses {f['misses_pct']:.2f}%")
    if f.get("near_limit_pct", 0) > NEAR_LIMIT_PCT:
        flags.append(f"near-limit hits {f['near_limit_pct']:.1f}%")
    p5, p95 = f.get("density_p5"), f.get("density_p95")
    if isinstance(p5, (int, float)) and p5 < FLAG_DENSITY:
        flags.append(f"texel density p5 {p5:.2f}")
    if isinstance(p95, (int, float)) and p95 > 1.0 / FLAG_DENSITY:
        flags.append(f"texel density p95 {p95:.2f}")
    return flags


def bake_data(report_json) -> dict:
    path = Path(report_json)
    report = read_json(path)
    stem = path.name[:-len(REPORT_SUFFIX)]
    qa = report.get("qa") or {}
    sheet = qa.get("sheet") if isinstance(qa.get("sheet"), str) else None
    if sheet is None and (path.parent / f"{stem}_qa.png").is_file():
        sheet = f"{stem}_qa.png"
    glb = report.get("glb") or f"{stem}.glb"
    return {"stem": stem, "report": report, "maps": map_entries(path.parent, report),
            "qa": {"figures": {k: v for k, v in qa.items() if k != "sheet"}, "sheet": sheet,
                   "flags": qa_flags(qa)},
            "glb": glb if (path.parent / glb).is_file() else None,
            "high_files": list((report.get("high") or {}).get("files") or [])}
