"""The bake QA: per-texel fault images, their figures, and the one-page sheet ``{stem}_qa.png``.

Contract
- ``figures(acc, low, size) -> (figures, images)``, from the bands' per-texel
  records (:class:`meshbake.baking.bands.Accumulator`), on every bake (cheap:
  no render). ``images`` (H, W) float32, row 0 = top, NaN outside the charts:
  ``misses`` (1 = chart texel without a hit), ``near_limit`` (the fraction of
  a texel's hits that came within 10% of either end of the ray, or past its
  far end: a cage or ray distance too tight or too loose), ``skew`` (the mean
  angle in degrees between the ray and the low face's normal) and ``density``
  (texel density against the mean: per low face sqrt(UV area / 3D area),
  divided by its 3D-area-weighted mean; a chart scaled to a quarter reads
  about 0.25). ``figures`` (the report's ``qa``): ``misses_pct`` (of chart
  texels), ``near_limit_pct`` (of hit samples), ``skew_p99_deg`` (over chart
  texels), ``density_p5`` / ``density_p95`` (over the low's surface: each
  face weighted by its 3D area, so a small chart counts as much as the
  surface it covers).
- ``add_rendered(qa, rendered)``: the rendered error
  (:func:`meshbake.preview.qa.rendered_error`) into ``qa``: per view mean/p99 in the figures, the heat maps
  in the images; a note instead when OpenGL is unavailable.
- ``run(result, high) `` (``qa=True``): the rendered error (or the note
  why not: no renderer, no OpenGL) and the sheet into ``result.qa``.
- ``sheet(result) -> (H, W, 3) uint8``: one labelled page (PIL): each baked
  map, then the QA images (misses, near-limit, skew, density, the rendered
  error per view), with the figures printed under them.
"""

from __future__ import annotations

import numpy as np

CELL = 256  # pixels per panel of the sheet
FLAG_DENSITY = 0.5  # density below this (or above 1 / this) is flagged in the sheet


def face_density(low) -> np.ndarray:
    """Per low face sqrt(UV area / 3D area) over its 3D-area-weighted mean (NaN for a face of no area)."""
    uv = np.asarray(low.visual.uv, dtype=np.float64)[np.asarray(low.faces)]
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    uv_area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    area = np.asarray(low.area_faces, dtype=np.float64)
    ok = (area > 0) & np.isfinite(uv_area)
    ratio = np.where(ok, np.sqrt(uv_area / np.where(ok, area, 1.0)), np.nan)
    mean = np.nansum(ratio * area) / max(area[ok].sum(), 1e-300)
    return ratio / mean if mean > 0 else np.full(len(area), np.nan)


def weighted_quantile(values, weights, q) -> float:
    """The q-quantile of ``values`` each counted ``weights`` times (NaN values left out)."""
    ok = np.isfinite(values) & (weights > 0)
    if not ok.any():
        return float("nan")
    order = np.argsort(values[ok])
    v, w = values[ok][order], weights[ok][order]
    cum = np.cumsum(w) - 0.5 * w
    return float(np.interp(q * w.sum(), cum, v))


def figures(acc, low, size) -> tuple:
    """(the report's qa figures, {name: (H, W) image}); see the module contract."""
    width, height = size
    covered, hit = acc.covered > 0, acc.hits > 0
    shape = (height, width)
    density = face_density(low)

    def image(values):
        return np.where(covered, values, np.nan).astype(np.float32).reshape(shape)

    face = np.maximum(acc.face, 0)
    images = {
        "misses": image((covered & ~hit).astype(np.float32)),
        "near_limit": image(np.where(hit, acc.near / np.maximum(acc.hits, 1), 0.0)),
        "skew": image(acc.skew / np.maximum(acc.covered, 1)),
        "density": image(np.where(acc.face >= 0, density[face], np.nan)),
    }
    chart = max(int(covered.sum()), 1)
    hits = max(int(acc.hits.sum()), 1)
    skew = images["skew"][np.isfinite(images["skew"])]
    area = np.asarray(low.area_faces, dtype=np.float64)
    out = {
        "misses_pct": round(100.0 * int((covered & ~hit).sum()) / chart, 4),
        "near_limit_pct": round(100.0 * int(acc.near.sum()) / hits, 4),
        "skew_p99_deg": round(float(np.percentile(skew, 99)), 4) if len(skew) else None,
        "density_p5": _rounded(weighted_quantile(density, area, 0.05)),
        "density_p95": _rounded(weighted_quantile(density, area, 0.95)),
    }
    return out, images


def _rounded(x):
    return None if not np.isfinite(x) else round(float(x), 4)


def add_rendered(qa: dict, rendered) -> None:
    """``rendered``: {view: {"mean", "p99", "heat"}} or a str (why nothing was rendered)."""
    if isinstance(rendered, str):
        qa["figures"]["rendered_error"] = {"skipped": rendered}
        return
    qa["figures"]["rendered_error"] = {v: {"mean": r["mean"], "p99": r["p99"]} for v, r in rendered.items()}
    for view, r in rendered.items():
        qa["images"][f"error {view}"] = r["heat"]


RENDER_SIZE = 128  # pixels per view


def run(result, high) -> None:
    """The rendered error and the sheet of a ``qa=True`` bake, into ``result.qa``."""
    from meshbake.core.errors import MeshbakeError
    from meshbake.preview.qa import rendered_error  # imports no GL until it renders

    try:
        rendered = rendered_error(high, result.low, result.tangents, result.maps.get("normal"), RENDER_SIZE)
    except MeshbakeError as exc:  # no OpenGL, no preview extra: a note, never a failed bake
        rendered = " ".join(str(exc).split())
    add_rendered(result.qa, rendered)
    result.qa["sheet"] = sheet(result)


# ------------------------------------------------------------------------------------------------ the sheet

def _colour(img, lo, hi):
    """(H, W) values -> (H, W, 3) uint8: dark blue (lo) .. yellow (hi), NaN (outside the charts) black."""
    t = np.clip((np.nan_to_num(img, nan=lo) - lo) / max(hi - lo, 1e-12), 0.0, 1.0)
    stops = np.array([[0.05, 0.05, 0.35], [0.1, 0.55, 0.75], [0.95, 0.85, 0.15], [0.85, 0.1, 0.1]])
    x = t * (len(stops) - 1)
    i = np.minimum(x.astype(np.int64), len(stops) - 2)
    f = (x - i)[..., None]
    rgb = stops[i] * (1 - f) + stops[i + 1] * f
    rgb[~np.isfinite(img)] = 0.0
    return (rgb * 255 + 0.5).astype(np.uint8)


def _density_colour(img):
    """Density on a log scale: 1/4 red .. 1 grey .. 4 blue; NaN black."""
    t = np.clip(np.log2(np.nan_to_num(img, nan=1.0)) / 2.0, -1.0, 1.0)[..., None]
    grey, low, high = np.array([0.6, 0.6, 0.6]), np.array([0.9, 0.1, 0.1]), np.array([0.1, 0.3, 0.95])
    rgb = np.where(t < 0, grey + (low - grey) * -t, grey + (high - grey) * t)
    rgb[~np.isfinite(img)] = 0.0
    return (rgb * 255 + 0.5).astype(np.uint8)


def _panels(result) -> list:
    """[(label, (H, W, 3) uint8)] in sheet order."""
    from .output import map_image

    out = []
    for name in result.maps:
        img, bits, _ = map_image(result, name)
        img = (img >> 8).astype(np.uint8) if bits == 16 else img.astype(np.uint8)
        out.append((name, np.repeat(img[..., None], 3, axis=2) if img.ndim == 2 else img[..., :3]))
    qa, f = result.qa["images"], result.qa["figures"]
    skew = f["skew_p99_deg"] or 0.0
    out.append((f"misses {f['misses_pct']:.2f}%", _colour(qa["misses"], 0.0, 1.0)))
    out.append((f"near-limit hits {f['near_limit_pct']:.2f}%", _colour(qa["near_limit"], 0.0, 1.0)))
    out.append((f"skew p99 {skew:.1f} deg", _colour(qa["skew"], 0.0, max(skew, 1.0))))
    out.append((f"density p5 {f['density_p5']} p95 {f['density_p95']}", _density_colour(qa["density"])))
    errors = f.get("rendered_error", {})
    for key, img in qa.items():
        if key.startswith("error "):
            view = key[len("error "):]
            out.append((f"{key}: mean {errors[view]['mean']:.1f} p99 {errors[view]['p99']:.1f}",
                        _colour(img, 0.0, 64.0)))
    return out


def sheet(result) -> np.ndarray:
    """The labelled contact sheet (see the module contract)."""
    from PIL import Image, ImageDraw

    panels = _panels(result)
    cols = min(4, len(panels))
    rows = -(-len(panels) // cols)
    label_h = 18
    note = result.qa["figures"].get("rendered_error", {}).get("skipped")
    page = Image.new("RGB", (cols * CELL, rows * (CELL + label_h) + (label_h if note else 0)), (24, 24, 28))
    draw = ImageDraw.Draw(page)
    for k, (label, img) in enumerate(panels):
        r, c = divmod(k, cols)
        x, y = c * CELL, r * (CELL + label_h)
        page.paste(Image.fromarray(img).resize((CELL, CELL), Image.NEAREST), (x, y + label_h))
        draw.text((x + 4, y + 3), label[:44], fill=(235, 235, 235))
    if note:
        draw.text((4, rows * (CELL + label_h) + 3), f"rendered error skipped: {note}"[:cols * 40],
                  fill=(235, 180, 120))
    return np.asarray(page)
