"""The text layer of the OBJ reader (:mod:`meshbake.io.obj`): the file's bytes as blocks of whole lines.

Contract
- ``blocks(fh)`` yields (whole lines as a uint8 array, bytes read, plain) per
  ``BLOCK`` bytes of the open file: a block ends after a newline that no
  backslash continues; ``plain`` says it holds no ``#`` and no ``\\`` (found
  by ``bytes.find``, memchr), so the parser can skip ``clean_lines``. A file
  that ends mid-line yields its tail with a newline added and -1 bytes read.
- ``clean_lines(buf)``: ``buf`` with comments after elements blanked and
  ``\\`` continuations joined, every line keeping its number (the error
  messages name the file's lines). Imports numpy only.
"""

from __future__ import annotations

import numpy as np

BLOCK = 1 << 20  # 1 MiB of text per parse step: its temporaries stay in cache
_HASH, _BACKSLASH, _LF, _CR = 35, 92, 10, 13


def clean_lines(buf: np.ndarray) -> np.ndarray:
    """``buf`` with comments after elements blanked and ``\\`` continuations joined.

    A joined line's newlines move after it, so every later line keeps its number. Whole-line
    comments (``#`` first) need nothing: the parser ignores lines it does not know.
    """
    hashes = np.flatnonzero(buf == _HASH)
    if len(hashes) and hashes[0] == 0:
        hashes = hashes[1:]
    late = hashes[buf[hashes - 1] != _LF] if len(hashes) else hashes
    joins = np.flatnonzero(buf == _BACKSLASH)
    if len(late) == 0 and len(joins) == 0:
        return buf
    buf = buf.copy()
    newlines = np.flatnonzero(buf == _LF)
    if len(late):  # blank from '#' up to (not including) its line's newline
        mark = np.zeros(len(buf) + 1, dtype=np.int32)
        np.add.at(mark, late, 1)
        np.add.at(mark, newlines[np.searchsorted(newlines, late)], -1)
        buf[np.cumsum(mark[:-1]) > 0] = 32
    return _join_continued(buf, joins)


def _join_continued(buf, joins):
    """Join the lines ending in a backslash (before an optional CR) to the next, keeping the line count."""
    if len(joins) == 0:
        return buf
    after = joins + 1 + (buf[np.minimum(joins + 1, len(buf) - 1)] == _CR)
    joins, after = joins[buf[after] == _LF], after[buf[after] == _LF]
    if len(joins) == 0:
        return buf
    buf[joins] = 32
    buf[after] = 32
    buf[after - 1] = 32  # the CR, or the backslash again
    newlines = np.flatnonzero(buf == _LF)
    ends = np.append(newlines, len(buf) - 1)[np.searchsorted(newlines, after)] + 1  # after the joined line
    return np.insert(buf, ends, _LF)


def _cut(chunk: bytes) -> int:
    """Where the last whole line of ``chunk`` ends: after a newline that no backslash continues."""
    cut = chunk.rfind(b"\n") + 1
    while cut > 0 and _continued(chunk, cut - 1):
        cut = chunk.rfind(b"\n", 0, cut - 1) + 1
    return cut


def _continued(chunk: bytes, newline: int) -> bool:
    i = newline - 1 - (newline > 0 and chunk[newline - 1] == _CR)
    return i >= 0 and chunk[i] == _BACKSLASH


def blocks(fh):
    """(whole lines as uint8, bytes read) per block of the file."""
    tail = b""
    while True:
        data = fh.read(BLOCK)
        if not data:
            break
        chunk = tail + data
        cut = _cut(chunk)
        tail = chunk[cut:]
        plain = chunk.find(b"#", 0, cut) < 0 and chunk.find(b"\\", 0, cut) < 0  # memchr: far cheaper than numpy
        yield np.frombuffer(chunk, dtype=np.uint8, count=cut), len(data), plain
    if tail.strip():  # the file ends mid-line
        yield np.frombuffer(tail + b"\n", dtype=np.uint8), -1, False
