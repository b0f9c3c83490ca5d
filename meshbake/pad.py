"""Fill texels around the UV charts (edge padding, "dilation").

Contract
- ``pad(image, valid, padding, fill_inside=None)``: every texel that is not
  ``valid`` takes the value of its nearest valid texel (chessboard distance
  in texels, chessboard metric) when that texel is at most ``padding`` texels away, or when it
  lies in ``fill_inside`` (the charts' own texels whose rays all missed,
  which are filled however far the nearest hit is). Everything else keeps
  its background value. Works on (H, W) or (H, W, C) arrays; returns the
  padded copy and the mask of texels that now hold data.
- Mip-mapping and bilinear filtering read texels outside the charts; padding
  keeps those reads on chart colours instead of the background.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def nearest_valid(valid: np.ndarray):
    """(distance, row index, column index) of the nearest valid texel, per texel.

    Chessboard distance: the result of ``padding`` rounds of 8-neighbour dilation (what
    bakers' "edge padding" does), and several times faster than the Euclidean transform.
    """
    dist, (rows, cols) = ndimage.distance_transform_cdt(~valid, metric="chessboard", return_indices=True)
    return dist, rows, cols


def padding_plan(valid: np.ndarray, padding: int, fill_inside: np.ndarray | None = None):
    """Which texels to fill and from where; computed once, applied to every map."""
    valid = np.asarray(valid, dtype=bool)
    if not valid.any() or valid.all():
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, valid.copy()
    dist, rows, cols = nearest_valid(valid)
    target = ~valid & (dist <= padding)
    if fill_inside is not None:
        target |= fill_inside & ~valid
    idx = np.flatnonzero(target)
    source = rows.reshape(-1)[idx] * valid.shape[1] + cols.reshape(-1)[idx]
    return idx, source, valid | target


def apply_padding(image: np.ndarray, plan) -> np.ndarray:
    idx, source, _ = plan
    out = image.copy()
    flat = out.reshape(image.shape[0] * image.shape[1], -1)
    flat[idx] = flat[source]
    return out


def pad(image: np.ndarray, valid: np.ndarray, padding: int, fill_inside: np.ndarray | None = None):
    plan = padding_plan(valid, padding, fill_inside)
    return apply_padding(image, plan), plan[2]
