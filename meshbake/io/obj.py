"""Fast, exact Wavefront OBJ reader for large meshes: vectorised numpy over the file's bytes.

Contract
- ``read_obj(path, progress=None) -> ObjData``: ``vertices`` (V, 3) float64,
  ``faces`` (F, 3) int64, ``uv`` (V, 2) float64 or None, ``normals`` (V, 3)
  float64 or None (as written in the file, not normalised), ``runs``.
- Vertices are split per unique (v, vt, vn) corner triple, as trimesh does,
  so UV seams and hard edges survive; unreferenced ``v`` lines are dropped.
  Coordinates are bit-identical to trimesh's (plain decimals by
  ``obj_numbers.parse_floats``, which matches strtod exactly; anything else
  by ``np.fromstring``, as trimesh); indices use exact integer arithmetic.
  Only the vertex order may differ from trimesh's.
- Faces with n >= 4 corners become n - 2 triangles, a fan from the first
  corner (the triangles trimesh makes). Faces with fewer than 3 corners are
  skipped. Indices are 1-based; negative ones count back from the last
  ``v``/``vt``/``vn`` line read before the face (the OBJ rule).
- UVs (normals) are kept when any face corner has a ``vt`` (``vn``) index,
  as in a file merged from parts with and without them. A vertex whose corner
  has no ``vt`` gets UV (0, 0) and its faces are flagged in ``uv_missing``
  (F,) bool (None when every corner has one); one without a ``vn`` gets a
  zero normal, which :mod:`meshbake.io.load` replaces by the smooth normal of
  its position.
- ``#`` starts a comment anywhere on a line (``f 1 2 3 # tri``); a line that
  ends in ``\\`` continues on the next. Blocks without either take the fast
  path unchanged; error messages keep the file's line numbers.
  ``vt`` keeps u, v (a w is dropped); ``v`` keeps x, y, z, and ``colors``
  (V, 3) float64 r g b when every ``v`` line is ``v x y z r g b`` (else None).
- ``runs``: {"object" | "group" | "material": (first triangle (k,) int64,
  names [k])}: from each ``o``, ``g`` and ``usemtl`` line on, the triangles
  that follow carry that name (see :func:`face_labels`); "mtllib" lists the
  ``mtllib`` file names (see :mod:`meshbake.io.mtl`).
- ``progress(nbytes)`` is called after each block of the file is parsed;
  ``load_obj_mesh`` shows a tqdm bar of bytes read for files over 100 MiB
  on a terminal.
- Errors: ``InputError`` with a one-line message naming the file: an index
  that is 0 or points past the file's ``v``/``vt``/``vn`` lines, a malformed
  number or face, a file with no faces; a file that ends mid-line says it
  looks truncated (and fails when vertices are left in no face).
- Blocks are parsed on a thread pool (numpy releases the GIL in its loops)
  and added in file order.
- Memory: the file is read in blocks of ``obj_lines.BLOCK`` bytes; per block the
  temporaries are a few times the block's size. The whole file is never in
  memory at once; the arrays above plus one transient copy at the end are.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from meshbake.core.errors import InputError

from .obj_faces import MISSING, first_bad_byte, parse_face_lines, split_corners
from .obj_lines import blocks, clean_lines
from .obj_numbers import parse_floats

BAR_BYTES = 100 << 20  # files this large get a progress bar on a terminal
_WS = np.zeros(256, dtype=bool)
_WS[[9, 10, 13, 32]] = True
_KINDS = {b"v": 0, b"vt": 1, b"vn": 2, b"f": 3}
_WIDTH = {0: 3, 1: 2, 2: 3}  # components kept per kind
_COLOUR_WIDTH = 6  # v x y z r g b


@dataclass
class ObjData:
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    normals: np.ndarray | None
    runs: dict = field(default_factory=dict)
    colors: np.ndarray | None = None
    uv_missing: np.ndarray | None = None



class _BlockError(Exception):
    """(what, line within the block or None): re-raised as InputError once the block's place is known."""


class _Parser:
    """Accumulates the per-block parts; ``finish`` assembles the mesh."""

    def __init__(self, path: Path):
        self.path = path
        self.parts = {0: [], 1: [], 2: []}
        self.count = [0, 0, 0]  # v, vt, vn lines so far
        self.corners = {"v": [], "t": [], "n": []}
        self.triangles = 0
        self.line = 0  # lines before the current block, for messages
        self.ends_mid_line = False  # set for the last block of a file without a final newline
        self.events = {"object": ([], []), "group": ([], []), "material": ([], []), "mtllib": ([], [])}

    def fail(self, what: str, line: int | None = None):
        where = f" (line {line})" if line is not None else ""
        hint = "; the file ends mid-line: truncated?" if self.ends_mid_line else ""
        raise InputError(f"{self.path}: {what}{where}{hint}")

    # ----------------------------------------------------------- one block
    def parse(self, buf: np.ndarray, plain: bool = False) -> dict:
        """Parse whole lines ``buf`` (ends with a newline) on its own: safe on any thread. ``plain``: the
        block has no '#' and no backslash (nothing to clean)."""
        buf = buf if plain else clean_lines(buf)
        ends = np.flatnonzero(buf == 10) + 1
        starts = np.concatenate([[0], ends[:-1]])
        kind = self._kinds(buf, starts)
        out = {"lines": len(starts), "kind_lines": {k: np.flatnonzero(kind == k) for k in range(3)}}
        try:
            out["floats"] = {k: self._floats(buf, starts, ends, lines, k)
                             for k, lines in out["kind_lines"].items() if len(lines)}
            faces = out["face_lines"] = np.flatnonzero(kind == 3)
            out["faces"] = self._faces(buf, starts, ends, faces) if len(faces) else None
        except _BlockError as exc:
            return {"lines": len(starts), "error": exc.args}
        tris = np.zeros(0, np.int64) if out["faces"] is None else out["faces"]["triangles"]
        out["triangles"] = int(tris.sum())
        out["events"] = self._events(buf, starts, ends, kind, faces, tris)
        return out

    def commit(self, block: dict):
        """Add a parsed block, in file order: resolve its indices against the lines before it."""
        if "error" in block:
            what, line = block["error"]
            self.fail(what, None if line is None else self.line + line + 1)
        for k, values in block["floats"].items():
            self.parts[k].append(values)
        parsed = block["faces"]
        for key, k in (("v", 0), ("t", 1), ("n", 2)) if parsed is not None else ():
            if parsed[key] is None:  # no corner of this block has one: a count, filled with -1 at the end
                self.corners[key].append(len(parsed["v"]))
                continue
            lines = block["face_lines"]
            self.corners[key].append(self._resolve(parsed[key], parsed["line"], lines,
                                                   block["kind_lines"][k], k, parsed.get(key + "_partial", False)))
        for key, (tri, names) in block["events"].items():
            self.events[key][0].extend(t + self.triangles for t in tri)
            self.events[key][1].extend(names)
        for k in range(3):
            self.count[k] += len(block["kind_lines"][k])
        self.triangles += block["triangles"]
        self.line += block["lines"]

    def _kinds(self, buf, starts):
        """Per line: 0 v, 1 vt, 2 vn, 3 f, 4 o/g/usemtl, -1 anything else (comments, s, l, ...)."""
        pad = np.concatenate([buf, np.full(8, 10, np.uint8)])
        b0, b1, b2 = pad[starts], pad[starts + 1], pad[starts + 2]
        kind = np.full(len(starts), -1, dtype=np.int8)
        kind[(b0 == ord("v")) & _WS[b1]] = 0
        kind[(b0 == ord("v")) & (b1 == ord("t")) & _WS[b2]] = 1
        kind[(b0 == ord("v")) & (b1 == ord("n")) & _WS[b2]] = 2
        kind[(b0 == ord("f")) & _WS[b1]] = 3
        named = ((b0 == ord("o")) | (b0 == ord("g"))) & _WS[b1]
        named |= (b0 == ord("u")) & (b1 == ord("s"))  # usemtl, checked per line later
        named |= (b0 == ord("m")) & (b1 == ord("t"))  # mtllib
        kind[named] = 4
        return kind

    def _gather(self, buf, starts, ends, lines, skip):
        """The bytes of ``lines`` as one array, their first ``skip`` bytes blanked; and its line starts."""
        lengths = ends[lines] - starts[lines]
        breaks = np.flatnonzero(np.diff(lines) != 1)
        if len(breaks) < 256:  # lines of one kind come in long runs: copy the runs' slices
            first = np.concatenate([[0], breaks + 1])
            last = np.concatenate([breaks, [len(lines) - 1]])
            out = np.concatenate([buf[starts[lines[a]]:ends[lines[b]]] for a, b in zip(first, last)])
        else:
            mark = np.zeros(len(buf) + 1, dtype=np.int8)
            mark[starts[lines]] += 1
            mark[ends[lines]] -= 1
            out = buf[np.cumsum(mark[:-1], dtype=np.int8).view(bool)]
        local = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        for j in range(skip):
            out[local + j] = 32
        return out, local

    def _floats(self, buf, starts, ends, lines, k):
        text, local = self._gather(buf, starts, ends, lines, 1 if k == 0 else 2)
        width = _WIDTH[k]
        values = parse_floats(text)
        if values is None:  # exponents, nan, long mantissas: numpy's strtod
            values = self._fromstring(text, np.float64, lines[0])
        if len(values) == width * len(lines):
            return values.reshape(-1, width)
        if k == 0 and len(values) == _COLOUR_WIDTH * len(lines):  # every line "v x y z r g b": keep them
            colours = values.reshape(-1, _COLOUR_WIDTH)
            if np.isfinite(colours).all():
                return colours
        # Lines with more (or fewer) numbers: count them per line and keep the first ``width``.
        ws = _WS[text]
        token = np.flatnonzero(~ws & np.concatenate([[True], ws[:-1]]))
        if len(token) != len(values):
            raise _BlockError("malformed number on a v/vt/vn line", int(lines[0]))
        per_line = np.diff(np.searchsorted(token, np.concatenate([local, [len(text)]])))
        if per_line.min() < width:
            bad = int(lines[np.argmax(per_line < width)])
            raise _BlockError(f"expected {width} numbers", bad)
        rank = np.arange(len(token)) - np.repeat(np.cumsum(per_line) - per_line, per_line)
        return values[rank < width].reshape(-1, width)

    def _fromstring(self, text, dtype, first_line):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # numpy warns (not raises) when it stops early
            try:
                return np.fromstring(text.tobytes(), dtype=dtype, sep=" ")
            except (ValueError, DeprecationWarning):
                raise _BlockError("malformed number", int(first_line)) from None

    def _faces(self, buf, starts, ends, lines):
        text, local = self._gather(buf, starts, ends, lines, 1)
        at = first_bad_byte(text)
        if at >= 0:
            bad = int(np.searchsorted(local, at, side="right")) - 1
            raise _BlockError("unexpected character on a face line", int(lines[bad]))
        try:
            return parse_face_lines(text, local)
        except ValueError as exc:
            line = getattr(exc, "line", None)
            raise _BlockError(str(exc), None if line is None else int(lines[line])) from None

    def _resolve(self, idx, corner_line, lines, kind_lines, k, partial=False):
        """1-based and negative OBJ indices -> 0-based, by the lines of that kind read before the face."""
        if (idx == 0).any():
            self.fail("face index 0 (OBJ indices start at 1)")
        out = idx - 1
        neg = idx < 0
        if neg.any():
            seen = self.count[k] + np.searchsorted(kind_lines, lines)  # per face line
            out[neg] = seen[corner_line()[neg]] + idx[neg]
        if k and partial:
            out[out == MISSING - 1] = -1  # a corner without this index
        return out

    def _events(self, buf, starts, ends, kind, faces, tri_per_face) -> dict:
        """{kind: ([first triangle, counted in this block], [name])} of the o / g / usemtl lines."""
        events = {}
        named = np.flatnonzero(kind == 4)
        if not len(named):
            return events
        tri_before = np.concatenate([[0], np.cumsum(tri_per_face)])
        at = tri_before[np.searchsorted(faces, named)]
        for line, tri in zip(named, at):  # o / g / usemtl lines: few
            words = bytes(buf[starts[line]:ends[line]]).decode("utf-8", "replace").split(None, 1)
            key = {"o": "object", "g": "group", "usemtl": "material", "mtllib": "mtllib"}.get(words[0])
            if key is not None:
                tris, names = events.setdefault(key, ([], []))
                tris.append(int(tri))
                names.append(words[1].strip() if len(words) > 1 else "")
        return events

    # ------------------------------------------------------------ assembly
    def finish(self) -> ObjData:
        if self.triangles == 0:  # the words load.py uses for any format
            raise InputError(f"{self.path.name}: mesh has no faces")
        v = self._stack(0)
        colors, v = (v[:, 3:], v[:, :3]) if v.shape[1] == _COLOUR_WIDTH else (None, v)
        cv = np.concatenate(self.corners["v"])
        self.corners["v"] = None
        self._check_range(cv, len(v), "v")
        ct, cn = self._optional_corners("t"), self._optional_corners("n")
        t = self._stack(1) if ct is not None else None
        n = self._stack(2) if cn is not None else None
        for c, arr, name in ((ct, t, "vt"), (cn, n, "vn")):
            if c is not None:
                self._check_range(c, len(arr), name, missing_ok=True)
        src_v, src_t, src_n, faces = split_corners(cv, ct, cn, len(v))
        if self.ends_mid_line:  # cut inside the face list? then the last vertices' faces are gone
            used = np.zeros(len(v), dtype=bool)
            used[src_v] = True
            if not used.all():
                raise InputError(f"{self.path}: ends mid-line and {len(v) - int(used.sum()):,} of its {len(v):,} "
                                 "vertices are in no face: truncated file?")
        runs = {k: (np.asarray(s, dtype=np.int64), names) for k, (s, names) in self.events.items() if s}
        faces = faces.reshape(-1, 3)
        uv, uv_missing = _take_optional(t, src_t, faces)
        normals, _ = _take_optional(n, src_n, faces)
        return ObjData(vertices=v[src_v], faces=faces, uv=uv, normals=normals, runs=runs,
                       colors=None if colors is None else colors[src_v], uv_missing=uv_missing)

    def _optional_corners(self, key):
        """The vt (vn) index of every corner, -1 where it has none; None when no corner has one (also when
        the only corners with one were on faces of fewer than 3 corners, which make no triangle)."""
        parts, self.corners[key] = self.corners[key], None
        if all(isinstance(p, int) for p in parts):
            return None
        out = np.concatenate([np.full(p, -1, np.int64) if isinstance(p, int) else p for p in parts])
        return out if (out >= 0).any() else None

    def _stack(self, k):
        parts, self.parts[k] = self.parts[k], []
        if len({p.shape[1] for p in parts}) > 1:  # colours on some v lines only: positions alone
            parts = [p[:, :3] for p in parts]
        return np.concatenate(parts) if parts else np.zeros((0, _WIDTH[k]))

    def _check_range(self, corners, available, name, missing_ok=False):
        lo, hi = int(corners.min()), int(corners.max())
        if missing_ok and lo == -1:  # corners without this index
            lo = int(corners[corners >= 0].min())
        if lo < 0 or hi >= available:
            bad = hi + 1 if hi >= available else lo + 1
            self.fail(f"face refers to {name} {bad} but the file has {available} {name} lines")


def _take_optional(values, source, faces):
    """``values[source]`` where ``source`` >= 0, zeros elsewhere; and the faces touching a -1 (None when none)."""
    if values is None:
        return None, None
    out = values[source]
    if isinstance(source, slice) or source.min() >= 0:
        return out, None
    missing = source < 0
    out[missing] = 0.0
    return out, missing[faces].any(axis=1)


def read_obj(path, progress=None, threads=None) -> ObjData:
    """Read an OBJ file (see the module contract).

    Blocks are parsed on ``threads`` threads (numpy releases the GIL in its loops) and
    added in file order; a few blocks at most are in flight, so memory stays flat.
    """
    from concurrent.futures import ThreadPoolExecutor

    from meshbake.core.signals import deferred
    from meshbake.core.threads import close, default_threads

    path = Path(path)
    parser = _Parser(path)
    threads = threads or default_threads()
    pool = ThreadPoolExecutor(threads)
    try:
        with open(path, "rb") as fh:
            pending = []
            for buf, nbytes, plain in blocks(fh):
                # Ctrl-C / SIGTERM held back while the pool's locks are in use (meshbake.core.threads): raised
                # between blocks.
                with deferred():
                    pending.append((pool.submit(parser.parse, buf, plain), nbytes))
                    while len(pending) > 2 * threads or (pending and pending[0][0].done()):
                        _commit(parser, pending.pop(0), progress)
            with deferred():
                while pending:
                    _commit(parser, pending.pop(0), progress)
    finally:
        close(pool)
    return parser.finish()


def _commit(parser, item, progress):
    future, nbytes = item
    parser.ends_mid_line = nbytes < 0
    parser.commit(future.result())
    if progress is not None and nbytes > 0:
        progress(nbytes)


def _progress_bar(path: Path, progress):
    """A tqdm bar of bytes read for a file over ``BAR_BYTES``: on a terminal (``progress`` None),
    always (True) or never (False)."""
    import sys

    if progress is False or path.stat().st_size < BAR_BYTES:
        return None
    if progress is None and not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=path.stat().st_size, unit="B", unit_scale=True, desc=f"reading {path.name}",
                leave=False, dynamic_ncols=True)


def load_obj_mesh(path, progress=None):
    """``read_obj`` as a ``trimesh.Trimesh`` (``process=False``) for :mod:`meshbake.io.load`.

    The file's normals go in as the mesh's vertex normals and ``normals_authored`` is set;
    ``mesh.metadata["obj_runs"]`` holds the o/g/usemtl runs. ``progress``: see ``_progress_bar``.
    """
    import trimesh

    bar = _progress_bar(Path(path), progress)
    try:
        data = read_obj(path, progress=None if bar is None else bar.update)
    finally:
        if bar is not None:
            bar.close()
    visual = trimesh.visual.TextureVisuals(uv=data.uv) if data.uv is not None else None
    mesh = trimesh.Trimesh(vertices=data.vertices, faces=data.faces, visual=visual, process=False, validate=False)
    if data.normals is not None:
        mesh.vertex_normals = data.normals
    mesh.metadata["normals_authored"] = data.normals is not None
    mesh.metadata["obj_runs"] = data.runs
    if data.uv_missing is not None:
        mesh.metadata["uv_missing"] = data.uv_missing
    from .mtl import obj_surface

    colors = None if data.colors is None else _vertex_colours(data.colors)
    surface = obj_surface(path, data.runs, len(data.faces), colors)
    if surface is not None:
        mesh.metadata["surface"] = surface
    return mesh


def _vertex_colours(rgb):
    """``v x y z r g b`` colours (sRGB in [0, 1], or 0..255 when any exceeds 1) as linear RGBA."""
    from .surface import srgb_to_linear

    rgb = rgb / 255.0 if rgb.max(initial=0.0) > 1.0 else rgb
    out = np.ones((len(rgb), 4), dtype=np.float32)
    out[:, :3] = srgb_to_linear(np.clip(rgb, 0.0, 1.0))
    return out
