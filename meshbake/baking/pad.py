"""Fill texels around the UV charts (edge padding, "dilation").

Contract
- ``pad(image, valid, padding, fill_inside=None)``: every texel that is not
  ``valid`` takes the value of its nearest valid texel (chessboard distance
  in texels) when that texel is at most ``padding`` texels away, or when it
  lies in ``fill_inside`` (the charts' own texels whose rays all missed,
  which are filled however far the nearest hit is). Everything else keeps
  its background value. Works on (H, W) or (H, W, C) arrays; returns the
  padded copy and the mask of texels that now hold data.
- ``padding_plan`` does the work only in the band it fills: rounds of
  8-neighbour growth from the charts' edge texels (a texel reached in round r
  is at chessboard distance r from its source), then, for chart texels still
  unfilled, the nearest edge texel by a k-d tree in the chessboard metric.
  At 8192^2 that is a fraction of a second where scipy's dense transform with
  indices took several (``benchmarks/bench_scale.py --pad`` measures both).
- Mip-mapping and bilinear filtering read texels outside the charts; padding
  keeps those reads on chart colours instead of the background.
"""

from __future__ import annotations

import numpy as np

# The 8 neighbours in the order ties go: edge neighbours first, then corners.
_NEIGHBOURS = ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))


def nearest_valid(valid: np.ndarray):
    """(distance, row index, column index) of the nearest valid texel, per texel (chessboard).

    The dense reference (scipy's chamfer transform); ``padding_plan`` does the same work only
    in the band it fills.
    """
    from scipy import ndimage

    dist, (rows, cols) = ndimage.distance_transform_cdt(~valid, metric="chessboard", return_indices=True)
    return dist, rows, cols


def _words(flat: np.ndarray, start: int, count: int) -> np.ndarray:
    """``count`` uint64 words of a bool buffer from byte ``start`` (unaligned views: 8 texels per op)."""
    return np.ndarray(buffer=flat, dtype=np.uint64, shape=(count,), offset=start, strides=(8,))


def _edge_texels(valid_padded: np.ndarray) -> np.ndarray:
    """Flat indices (in the map padded by a False frame) of valid texels with an invalid 8-neighbour.

    The 3x3 erosion is separable (rows, then columns); on the flat map a row step is +-stride
    bytes and a column step +-1 byte (the False frame stops wrap-around), so both run on
    uint64 words, 8 texels at a time.
    """
    h2, stride = valid_padded.shape
    n = h2 * stride
    words = -(-n // 8)
    buf = np.zeros(8 * words + 2 * stride + 16, dtype=np.uint8)  # zero margins for the shifts
    base = stride + 8
    buf[base:base + n] = valid_padded.reshape(-1).view(np.uint8)
    v = _words(buf, base, words)
    vert = np.zeros_like(buf)
    inner = _words(vert, base, words)
    np.bitwise_and(v, _words(buf, base - stride, words), out=inner)
    inner &= _words(buf, base + stride, words)
    eroded = _words(vert, base, words) & _words(vert, base - 1, words) & _words(vert, base + 1, words)
    edge = v & ~eroded
    hot = np.flatnonzero(edge)  # edge texels are sparse: expand only the words that hold some
    texels = (hot[:, None] * 8 + np.arange(8)).reshape(-1)
    return texels[edge[hot].view(np.uint8).reshape(-1).astype(bool)]


def _grow(valid: np.ndarray, padding: int):
    """Rounds of 8-neighbour growth from the charts' edge texels, ``padding`` rounds at most.

    Returns (flat padded indices of the texels reached, their sources, the padded width): a texel
    reached in round r is at chessboard distance r from its source, the nearest valid texel
    (rounds only ever step onto texels not reached before). Work ~ 8 x the band's area.
    """
    h, w = valid.shape
    stride = w + 2
    taken = np.zeros((h + 2, stride), dtype=bool)
    taken[1:-1, 1:-1] = valid
    front = _edge_texels(taken)
    taken[[0, -1]] = taken[:, [0, -1]] = True  # the 1-texel frame is never entered
    front_src = front
    taken = taken.reshape(-1)
    reached, sources = [], []
    offsets = [dr * stride + dc for dr, dc in _NEIGHBOURS]
    for _ in range(padding):
        new, new_src = [], []
        for off in offsets:  # one offset at a time: no texel is taken twice in a round
            cand = front + off
            free = ~taken[cand]
            cand = cand[free]
            taken[cand] = True
            new.append(cand)
            new_src.append(front_src[free])
        front, front_src = np.concatenate(new), np.concatenate(new_src)
        if not len(front):
            break
        reached.append(front)
        sources.append(front_src)
    empty = np.zeros(0, dtype=np.int64)
    return (np.concatenate(reached) if reached else empty), (np.concatenate(sources) if sources else empty), stride


def _unpad(flat, stride, width):
    return (flat // stride - 1) * width + (flat % stride - 1)


def _far_inside(valid, far):
    """Sources for chart texels farther than the padding from any hit: nearest edge texel (chessboard)."""
    from scipy.spatial import cKDTree

    h, w = valid.shape
    padded = np.zeros((h + 2, w + 2), dtype=bool)
    padded[1:-1, 1:-1] = valid
    edge = _unpad(_edge_texels(padded), w + 2, w)  # valid texels next to an invalid one or the border
    tree = cKDTree(np.column_stack([edge // w, edge % w]))
    _, nearest = tree.query(np.column_stack([far // w, far % w]), p=np.inf)
    return edge[nearest]


def padding_plan(valid: np.ndarray, padding: int, fill_inside: np.ndarray | None = None):
    """Which texels to fill and from where; computed once, applied to every map."""
    valid = np.asarray(valid, dtype=bool)
    if not valid.any() or valid.all():
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, valid.copy()
    h, w = valid.shape
    reached, source, stride = _grow(valid, padding)
    idx, source = _unpad(reached, stride, w), _unpad(source, stride, w)
    filled = valid.copy().reshape(-1)
    filled[idx] = True
    if fill_inside is not None:
        far = np.flatnonzero(np.asarray(fill_inside, dtype=bool).reshape(-1) & ~filled)
        if len(far):
            idx, source = np.concatenate([idx, far]), np.concatenate([source, _far_inside(valid, far)])
            filled[far] = True
    return idx, source, filled.reshape(h, w)


def apply_padding(image: np.ndarray, plan, in_place: bool = False) -> np.ndarray:
    """``image`` with the plan's texels filled (a copy, or ``image`` itself when ``in_place``)."""
    idx, source, _ = plan
    out = image if in_place else image.copy()
    flat = out.reshape(image.shape[0] * image.shape[1], -1)
    flat[idx] = flat[source]
    return out


def pad(image: np.ndarray, valid: np.ndarray, padding: int, fill_inside: np.ndarray | None = None):
    plan = padding_plan(valid, padding, fill_inside)
    return apply_padding(image, plan), plan[2]
