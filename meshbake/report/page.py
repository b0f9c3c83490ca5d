"""Write the static report pages of an output folder: plain files that work opened from file://.

Contract
- ``write(out, high_limit=HIGH_LIMIT) -> Path`` (``OUT/index.html``):
  a batch folder (``batch_report.json``): ``index.html`` is the table of assets and each baked asset gets
  ``{stem}_report.html`` beside its maps; a bake folder (``{stem}_report.json`` files): one bake's page is
  ``index.html`` itself, several get ``{stem}_report.html`` each and ``index.html`` lists them.
  ``InputError`` in one line for a folder with no bakes.
- Everything a page loads is under ``OUT`` and is a classic script, a stylesheet or an image (browsers refuse
  ES modules and ``fetch`` on file:// pages): ``OUT/report_files/`` holds the vendored three.js
  (:data:`VENDOR`, with its licence), ``report.js`` and ``report.css``; beside each page,
  ``{stem}_report_data.js`` sets ``window.MESHBAKE_PAGE`` (``index_data.js``: ``window.MESHBAKE_BATCH``) and
  ``{stem}_report_glb.js`` holds the low's GLB, the high's (decimated to ``high_limit`` faces when larger;
  the page says so) and small 8-bit copies of the maps as base64, loaded only when the 3D view opens
  (the batch table loads no GLB). A batch row's thumbnail is ``{stem}_report_thumb.png``: the low rendered
  with its maps by :mod:`meshbake.preview` when OpenGL is there, else its normal map (or first map).
- Data scripts are JSON (ASCII, so no line separators break them) assigned to a global.
"""

from __future__ import annotations

import base64
import html
import json
import os
import shutil
from pathlib import Path

import numpy as np

from meshbake.core.atomic import ensure_folder, write_bytes, write_text
from meshbake.core.errors import InputError
from meshbake.core.version import __version__

from . import collect

HIGH_LIMIT = 200_000  # faces of the high shown in the page; larger highs are decimated to this
FILES_DIR = "report_files"
VENDOR = ("three.min.js", "GLTFLoader.js", "OrbitControls.js", "LICENSE")  # three.js r147 (MIT)
THREE_VERSION = "0.147.0"
ASSETS = ("report.js", "report.css")
MAP_PIXELS = 256  # the unlit map copies in the 3D view
THUMB = 128
BATCH_NAME = "batch_report.json"
HERE = Path(__file__).resolve().parent

_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><meta name="generator" content="meshbake {version}">
<title>meshbake: {title}</title>
<link rel="stylesheet" href="{files}/report.css"></head>
<body><header><h1 id="title">{title}</h1>{back}<span>meshbake {version}{three}</span></header>
<div id="errors" hidden></div>
<main id="main"></main>
{scripts}
<script src="{files}/report.js"></script>
<script src="{data}"></script>
<script>MB.{entry}();</script>
</body></html>
"""


def write(out, high_limit: int = HIGH_LIMIT) -> Path:
    out = Path(out)
    if not out.is_dir():
        raise InputError(f"{out}: not a folder")
    batch_path = out / BATCH_NAME
    if batch_path.is_file():
        batch = collect.read_json(batch_path)
        found = collect.batch_bakes(out, batch)
        if not batch.get("assets"):
            raise InputError(f"{out}: {BATCH_NAME} lists no assets: no bakes to report")
        _copy_files(out)
        return _batch(out, batch, found, high_limit)
    bakes = collect.find_bakes(out)
    if not bakes:
        raise InputError(f"{out}: no bakes here (no *_report.json or {BATCH_NAME}); bake into it first")
    _copy_files(out)
    if len(bakes) == 1:
        return bake_page(out, bakes[0], out / "index.html", high_limit=high_limit)
    rows = []
    for b in bakes:
        page = bake_page(out, b, b.parent / f"{b.name[:-len(collect.REPORT_SUFFIX)]}_report.html", "index.html",
                         high_limit)
        report = collect.read_json(b)
        rows.append(_row({"id": page.name[:-len("_report.html")], "status": "baked", **report}, out, page, b))
    return _index(out, {"counts": {"total": len(rows), "baked": len(rows), "failed": 0, "skipped": 0,
                                   "unpaired": 0}, "assets": rows})


def _copy_files(out: Path) -> None:
    folder = ensure_folder(out / FILES_DIR)
    for name in VENDOR:
        shutil.copyfile(HERE / "vendor" / name, folder / name)
    for name in ASSETS:
        shutil.copyfile(HERE / "assets" / name, folder / name)


def _rel(target: Path, start: Path) -> str:
    return Path(os.path.relpath(target, start)).as_posix()


def _script(name: str, value) -> str:
    return f"window.{name} = {json.dumps(value, ensure_ascii=True, default=str)};\n"


def _html(out: Path, page: Path, title: str, data: str, entry: str, back: str | None, three: bool) -> Path:
    files = _rel(out / FILES_DIR, page.parent)
    scripts = "\n".join(f'<script src="{files}/{n}"></script>' for n in VENDOR[:3]) if three else ""
    text = _PAGE.format(version=__version__, title=html.escape(title), files=files, back=(
        f'<a href="{html.escape(back)}">all assets</a>' if back else ""), scripts=scripts, data=data, entry=entry,
        three=f", three.js r{THREE_VERSION.split('.')[1]}" if three else "")
    return write_text(page, text)


def bake_page(out: Path, report_json: Path, page: Path, back: str | None = None, high_limit: int = HIGH_LIMIT,
              high_files=None) -> Path:
    """One bake's page at ``page`` (its data and GLB scripts beside it)."""
    data = collect.bake_data(report_json)
    folder, stem = report_json.parent, data["stem"]
    if data["glb"]:
        highs = [Path(p) for p in (data["high_files"] or high_files or [])]
        low = (folder / data["glb"]).read_bytes()
        high, data["high_note"] = _high_glb(highs, high_limit)
        script = f"{stem}_report_glb.js"
        assets = {"low": _b64(low), "high": high, "maps": _map_copies(folder, data["maps"])}
        write_text(folder / script, f"(window.MESHBAKE_ASSETS = window.MESHBAKE_ASSETS || {{}})[{json.dumps(stem)}]"
                                    f" = {json.dumps(assets)};\n")
        data["assets"] = {"script": script, "key": stem}
    name = f"{stem}_report_data.js"
    write_text(folder / name, _script("MESHBAKE_PAGE", data))
    return _html(out, page, stem, name, "bakePage", back and _rel(out / back, page.parent), True)


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def _high_glb(paths, limit: int):
    """(base64 GLB of the high for the page or None, a note saying what is shown)."""
    paths = [p for p in paths if p.is_file()]
    if not paths:
        return None, "the high's file was not found: the 3D view shows the low only"
    import trimesh

    from meshbake.io.load import load_mesh

    meshes = [load_mesh(p) for p in paths]
    mesh = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
    faces = len(mesh.faces)
    note = f"high: {faces:,} faces"
    if faces > limit:
        from meshbake.remesh.decimate import decimate

        mesh = decimate(mesh, faces=limit)
        note = f"high: decimated for the page to {len(mesh.faces):,} faces (limit {limit:,}) from {faces:,}"
    plain = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces),
                            vertex_normals=np.asarray(mesh.vertex_normals), process=False)
    return _b64(plain.export(file_type="glb", include_normals=True)), note


def _small_png(path: Path, pixels: int) -> bytes | None:
    """An 8-bit copy of a PNG map at most ``pixels`` wide and high, or None when it cannot be read."""
    import io

    from PIL import Image

    try:
        with Image.open(path) as im:
            a = np.asarray(im)
    except OSError:
        return None
    if a.dtype != np.uint8:  # 16-bit samples: keep the high byte
        a = (np.clip(a, 0, 65535).astype(np.uint32) >> 8).astype(np.uint8)
    small = Image.fromarray(a)
    if max(small.size) > pixels:
        small.thumbnail((pixels, pixels))
    buf = io.BytesIO()
    small.save(buf, format="PNG")
    return buf.getvalue()


def _map_copies(folder: Path, maps) -> dict:
    out = {}
    for m in maps:
        if "note" in m:
            continue
        png = _small_png(folder / m["file"], MAP_PIXELS)
        if png is not None:
            out[m["name"]] = "data:image/png;base64," + _b64(png)
    return out


def _thumbnail(folder: Path, stem: str, data: dict) -> str | None:
    """``{stem}_report_thumb.png``: the low rendered with its maps, else a map; its file name or None."""
    path = folder / f"{stem}_report_thumb.png"
    image = None
    if data.get("glb"):
        try:
            from meshbake.preview import render

            image = render(folder / data["glb"], size=(THUMB, THUMB))
        except Exception:  # no preview extra, no OpenGL: a map instead
            image = None
    if image is not None:
        from meshbake.io.png import encode_png

        write_bytes(path, encode_png(np.ascontiguousarray(image), bit_depth=8))
        return path.name
    maps = [m for m in data["maps"] if "note" not in m]
    maps.sort(key=lambda m: m["name"] != "normal")
    png = _small_png(folder / maps[0]["file"], THUMB) if maps else None
    if png is None:
        return None
    write_bytes(path, png)
    return path.name


def _row(entry: dict, out: Path, page: Path | None, report_json: Path | None) -> dict:
    keys = ("id", "status", "reason", "wall_s", "hit_fraction", "coverage", "rays", "warnings")
    row = {k: entry[k] for k in keys if k in entry}
    row["warnings"] = list(entry.get("warnings") or [])
    row["flags"] = collect.qa_flags(entry.get("qa") or {})
    if "wall_s" not in row and "timings_s" in entry:
        row["wall_s"] = entry["timings_s"].get("total")
    if page is not None:
        row["page"] = _rel(page, out)
    if report_json is not None:
        data = collect.bake_data(report_json)
        thumb = _thumbnail(report_json.parent, data["stem"], data)
        if thumb:
            row["thumb"] = _rel(report_json.parent / thumb, out)
    return row


def _batch(out: Path, batch: dict, found: dict, high_limit: int) -> Path:
    root = Path(batch.get("assets_root") or ".")
    rows = []
    for e in batch["assets"]:
        path = found.get(e["id"])
        page = None
        if path is not None:
            stem = path.name[:-len(collect.REPORT_SUFFIX)]
            high = [root / e["high"]] if e.get("high") else None
            page = bake_page(out, path, path.parent / f"{stem}_report.html", "index.html", high_limit, high)
        rows.append(_row(e, out, page, path))
    info = {k: batch.get(k) for k in ("meshbake", "counts", "timings_s", "warnings", "executor", "workers")}
    return _index(out, {**info, "assets": rows})


def _index(out: Path, data: dict) -> Path:
    data["flagged"] = sum(bool(r["flags"]) for r in data["assets"])
    write_text(out / "index_data.js", _script("MESHBAKE_BATCH", data))
    return _html(out, out / "index.html", f"{data['counts']['total']} assets", "index_data.js", "batchPage", None,
                 False)
