"""``compare``: every technique in one labelled grid, same camera and light.

Contract
- ``compare_grid(renderer, gpu, camera, light, size) -> (rgb, coverage)``: a
  3 x 2 grid of cells of (W // 3, H // 2) pixels in the order of
  ``renderer.TECHNIQUES`` (row by row), the image exactly ``size``; leftover
  pixels are background. Each cell is labelled with its technique in its top
  left corner; a technique the inputs cannot draw (no height map, no UVs, ...)
  is an empty cell labelled with the reason.
"""

from __future__ import annotations

import numpy as np

COLUMNS, ROWS = 3, 2


def compare_grid(renderer, gpu, camera, light, size):
    from .renderer import BACKGROUND, TECHNIQUES

    w, h = size
    cw, ch = max(1, w // COLUMNS), max(1, h // ROWS)
    out = np.empty((h, w, 3), np.uint8)
    out[:] = np.round(np.asarray(BACKGROUND) * 255).astype(np.uint8)
    cov = np.zeros((h, w), bool)
    labels = []
    for i, technique in enumerate(TECHNIQUES):
        r, c = divmod(i, COLUMNS)
        y, x = r * ch, c * cw
        why = gpu.scene.available(technique)
        if why is None:
            rgb, mask = renderer.frame(gpu, technique, camera, light, (cw, ch))
            out[y:y + ch, x:x + cw] = rgb
            cov[y:y + ch, x:x + cw] = mask
            labels.append((x, y, technique))
        else:
            labels.append((x, y, f"{technique}: {why}"))
    return _label(out, labels, ch), cov


def _label(img, labels, cell_height):
    from PIL import Image, ImageDraw, ImageFont

    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    px = int(np.clip(cell_height // 18, 10, 28))
    try:
        font = ImageFont.load_default(size=px)
    except TypeError:  # Pillow < 10.1: the fixed bitmap font
        font = ImageFont.load_default()
    for x, y, text in labels:
        box = draw.textbbox((x + 6, y + 4), text, font=font)
        draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(0, 0, 0))
        draw.text((x + 6, y + 4), text, fill=(255, 255, 255), font=font)
    return np.asarray(im).copy()
