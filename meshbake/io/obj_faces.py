"""OBJ face lines and corner splitting for :mod:`meshbake.io.obj`, vectorised.

Contract
- ``parse_face_lines(text, line_starts)``: ``text`` is uint8 bytes of face
  lines with the ``f`` keyword blanked, each line ending in a newline, holding
  only digits, ``-``, ``/`` and whitespace (the caller checks). Returns
  {"v", "t", "n": (3 T,) int64 raw OBJ indices per triangle corner ("t"/"n"
  None when no corner has them; ``MISSING`` at the corners without one where
  only some corners have them, and then "t_partial" / "n_partial" True), "line": a
  function giving the (3 T,) index of each corner's line, "triangles": (L,)
  triangles per line}. Corners
  are ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn``; an n-gon is a fan from its
  first corner: (0, i+1, i+2). Anything else (a stray '/' or '-', too many
  fields, a corner with no vertex index) is a ``FaceError``, with the index
  of its line in ``line_starts`` when that is known.
- ``split_corners(cv, ct, cn, n_vertices)``: one output vertex per unique
  (v, vt, vn) corner triple; returns (source v, source vt, source vn per
  output vertex, faces (3 T,) into the output vertices; a slice for
  a source that is the identity). A position used with
  one (vt, vn) pair only stays one vertex (no sort needed for that: most
  files); only positions used with several pairs are split, by a sort of
  their corners.
- Indices are parsed with exact integer arithmetic (``obj_numbers.Digits``).
"""

from __future__ import annotations

import numpy as np

from .obj_numbers import Digits, token_bounds

_SLASH, _MINUS = ord("/"), ord("-")
MISSING = 1 << 62  # a corner without a vt (vn) index: larger than any 16-digit index


class FaceError(ValueError):
    def __init__(self, message, line=None):
        super().__init__(message)
        self.line = line


def first_bad_byte(text: np.ndarray) -> int:
    """Index of the first byte that cannot be on a face line (digits, '/', '-', whitespace), or -1."""
    odd = (text < 48) & (text != 32) & (text != 10) & (text != _SLASH) & (text != _MINUS)
    if text.max(initial=48) <= 57 and not odd.any():
        return -1
    odd |= text > 57
    odd[odd] = (text[odd] != 9) & (text[odd] != 13)  # tabs and CRs are whitespace
    return int(np.argmax(odd)) if odd.any() else -1


def _roles(text, starts, line_starts):
    """Per number: 0 vertex index, 1 vt index, 2 vn index; and its sign."""
    minus = np.count_nonzero(text == _MINUS)
    neg = text[starts - 1] == _MINUS if minus else None
    before = starts - 1 - neg if minus else starts - 1
    cont = text[before] == _SLASH
    double = cont & (text[before - 1] == _SLASH)
    if cont.any():  # the byte before a number's '/' (or '//') ends an index: "f /2", "f //3" have none
        lead = (before - 1 - double)[cont]
        bad = text[lead] < 48
        if bad.any():
            raise FaceError("malformed face corner (no vertex index before '/')",
                            int(np.searchsorted(line_starts, lead[np.argmax(bad)], side="right")) - 1)
    role = cont.view(np.int8) + double.view(np.int8)  # 0 none, 1 one slash, 2 two ("v//vn")
    second = np.flatnonzero((role[1:] == 1) & (role[:-1] == 1)) + 1
    role[second] = 2  # v/vt/vn: the number after a vt is the vn
    slashes = np.count_nonzero(cont) + np.count_nonzero(double)
    if np.count_nonzero(text == _SLASH) != slashes or (minus and minus != np.count_nonzero(neg)):
        raise FaceError("malformed face corner (stray '/' or '-')")
    prev = np.concatenate([[0], role[:-1]])
    bad = ((role == 1) & (prev != 0)) | ((role == 2) & (prev == 2))
    if bad.any():
        raise FaceError("malformed face corner (too many '/' fields)")
    return role, neg


def _fan(counts: np.ndarray):
    """Per triangle corner, the index of its face corner (fan triangulation; None when every face
    is a triangle), and triangles per line."""
    tris = np.maximum(counts - 2, 0)
    if (counts == 3).all():
        return None, tris  # triangles only: the corners as they are
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    line = np.repeat(np.arange(len(counts)), tris)
    i = np.arange(len(line)) - np.repeat(np.cumsum(tris) - tris, tris)
    base = first[line]
    return np.stack([base, base + i + 1, base + i + 2], axis=1).reshape(-1), tris


def parse_face_lines(text: np.ndarray, line_starts: np.ndarray) -> dict:
    starts, ends = token_bounds(text >= 48)  # digits: the only bytes >= 48 here
    if (ends - starts).max(initial=0) > 16:
        raise FaceError("face index with more than 16 digits")
    role, neg = _roles(text, starts, line_starts)
    values = Digits(text).value(ends, ends - starts)
    if neg is not None:
        np.negative(values, out=values, where=neg)
    is_v = role == 0
    counts = np.diff(np.searchsorted(starts[is_v], np.concatenate([line_starts, [len(text)]])))
    pick, tris = _fan(counts)
    take = (lambda x: x) if pick is None else (lambda x: x[pick])
    out = {"v": take(values[is_v]), "triangles": tris,
           "line": lambda: take(np.repeat(np.arange(len(counts)), counts))}  # only negative indices need it
    n_corners = np.count_nonzero(is_v)
    corner = None
    for key, r in (("t", 1), ("n", 2)):
        mine = role == r
        have = np.count_nonzero(mine)
        if have == 0:
            out[key] = None
            continue
        if have == n_corners:
            out[key] = take(values[mine])
            continue
        # Parts merged from several files: corners without this index get MISSING.
        corner = np.cumsum(is_v) - 1 if corner is None else corner
        full = np.full(n_corners, MISSING, dtype=np.int64)
        full[corner[mine]] = values[mine]
        out[key] = take(full)
        out[key + "_partial"] = True
    return out


def split_corners(cv, ct, cn, n_vertices: int):
    """See the module contract (a source may be a slice: the identity, no copy)."""
    referenced = np.zeros(n_vertices, dtype=bool)
    referenced[cv] = True
    same = all(c is None or np.array_equal(c, cv) for c in (ct, cn))
    if same and referenced.all():  # "f 7/7/7 ...": every position has its own vt and vn, all used
        identity = slice(0, n_vertices)  # (a file may have more vt or vn lines than v lines)
        return identity, None if ct is None else identity, None if cn is None else identity, cv
    pair = _pair_key(ct, cn)
    if pair is None:
        new = np.cumsum(referenced) - 1
        src = np.flatnonzero(referenced)
        return src, None, None, new[cv]
    winner = np.full(n_vertices, -1, dtype=np.int64)
    winner[cv] = pair  # the last corner of each position wins; the others must agree
    split = ~(winner[cv] == pair)
    conflict = np.zeros(n_vertices, dtype=bool)
    conflict[cv[split]] = True
    keep = referenced & ~conflict
    new = np.cumsum(keep) - 1
    src_v = np.flatnonzero(keep)
    src_pair = winner[src_v]
    faces = new[cv]
    hard = np.flatnonzero(conflict[cv])  # corners at positions used with several (vt, vn) pairs
    if len(hard):
        order = np.lexsort((pair[hard], cv[hard]))
        sv, sp = cv[hard][order], pair[hard][order]
        first = np.concatenate([[True], (sv[1:] != sv[:-1]) | (sp[1:] != sp[:-1])])
        ids = len(src_v) + np.cumsum(first) - 1
        faces[hard[order]] = ids
        src_v = np.concatenate([src_v, sv[first]])
        src_pair = np.concatenate([src_pair, sp[first]])
    src_t, src_n = _unpair(src_pair, ct, cn)
    return src_v, src_t, src_n, faces


def _pair_key(ct, cn):
    """One int64 per corner for its (vt, vn) pair; -1 (no index) is shifted to 0 when both are there."""
    if ct is None and cn is None:
        return None
    if ct is None:
        return cn  # read only below
    if cn is None:
        return ct
    shift = _shift(ct, cn)
    return (ct + shift) * (int(cn.max()) + 1 + shift) + (cn + shift)


def _shift(ct, cn) -> int:
    return int(min(ct.min(), cn.min()) < 0)


def _unpair(src_pair, ct, cn):
    if ct is None:
        return None, src_pair
    if cn is None:
        return src_pair, None
    shift = _shift(ct, cn)
    stride = int(cn.max()) + 1 + shift
    return src_pair // stride - shift, src_pair % stride - shift
