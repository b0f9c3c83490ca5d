"""``compare``: every technique in one labelled grid, same camera and light.

Contract
- ``compare_grid(renderer, gpu, camera, light, size, techniques, background_rgb) -> (rgb, coverage)``: a
  3 x 2 grid of cells of (W // 3, H // 2) pixels in the order of
  ``renderer.TECHNIQUES`` (row by row), the image exactly ``size``; leftover
  pixels are background. Each cell is labelled with its technique in its top
  left corner; a technique the inputs cannot draw (no height map, no UVs, ...)
  is an empty cell with the reason written in its middle. Labels are clipped
  to their cell.
"""

from __future__ import annotations

import numpy as np

COLUMNS, ROWS = 3, 2


def compare_grid(renderer, gpu, camera, light, size, techniques, background_rgb):
    """The ``techniques`` in a labelled grid (those a scene cannot show are named, on ``background_rgb``)."""
    w, h = size
    cw, ch = max(1, w // COLUMNS), max(1, h // ROWS)
    out = np.empty((h, w, 3), np.uint8)
    out[:] = background_rgb
    cov = np.zeros((h, w), bool)
    for i, technique in enumerate(techniques):
        r, c = divmod(i, COLUMNS)
        y, x = r * ch, c * cw
        why = gpu.scene.available(technique)
        if why is None:
            rgb, mask = renderer.frame(gpu, technique, camera, light, (cw, ch))
            out[y:y + ch, x:x + cw] = rgb
            cov[y:y + ch, x:x + cw] = mask
        out[y:y + ch, x:x + cw] = _label(out[y:y + ch, x:x + cw], technique, why)
    return out, cov


def _font(cell_height):
    from PIL import ImageFont

    px = int(np.clip(cell_height // 18, 10, 28))
    try:
        return ImageFont.load_default(size=px)
    except TypeError:  # Pillow < 10.1: the fixed bitmap font
        return ImageFont.load_default()


def _label(cell, technique, why):
    """The technique's name in the top left corner, the reason it is missing in the middle (clipped)."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(cell)
    draw = ImageDraw.Draw(im)
    font = _font(cell.shape[0])
    box = draw.textbbox((6, 4), technique, font=font)
    draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(0, 0, 0))
    draw.text((6, 4), technique, fill=(255, 255, 255), font=font)
    if why is not None:
        w = draw.textlength(why, font=font)
        draw.text((max(4, (cell.shape[1] - w) / 2), cell.shape[0] / 2), why, fill=(170, 170, 170), font=font)
    return np.asarray(im)
