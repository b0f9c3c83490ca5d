"""Check a PLY header against the file's size before any reader allocates what it declares.

Contract
- ``check_ply_size(path)``: reads at most the first 64 KiB; raises ``InputError``
  (one line, naming the file) when there is no ``end_header``, when a line of
  the header cannot be read, or when the elements it declares cannot fit in the
  bytes after the header. The bound is a lower bound, so no valid file fails:
  binary, each row's fixed-size properties plus the count field of each list;
  ASCII, two bytes (a digit and a separator) per property.
- Anything else (the data itself) is left to trimesh's reader.
"""

from __future__ import annotations

from pathlib import Path

from meshbake.core.errors import InputError

HEADER_LIMIT = 1 << 16
_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
          "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


def _header(path: Path):
    with open(path, "rb") as fh:
        head = fh.read(HEADER_LIMIT)
    if not head.startswith(b"ply"):
        raise InputError(f"{path}: not a PLY file (it does not start with 'ply')")
    end = head.find(b"end_header")
    if end < 0:
        raise InputError(f"{path}: no 'end_header' in the first {HEADER_LIMIT // 1024} KiB: corrupt PLY header")
    stop = head.find(b"\n", end)
    if stop < 0:
        raise InputError(f"{path}: PLY header ends without a newline: truncated file?")
    return head[:end].decode("latin-1").splitlines(), stop + 1


def _elements(path: Path, lines):
    """(format, [(name, count, fixed bytes, list count bytes, properties)])."""
    fmt, elements = None, []
    for line in lines:
        words = line.split()
        try:
            if words[:1] == ["format"]:
                fmt = words[1]
            elif words[:1] == ["element"]:
                elements.append([words[1], int(words[2]), 0, 0, 0])
            elif words[:1] == ["property"] and elements:
                el = elements[-1]
                el[4] += 1
                if words[1] == "list":
                    el[3] += _SIZES[words[2]]
                else:
                    el[2] += _SIZES[words[1]]
        except (IndexError, KeyError, ValueError):
            raise InputError(f"{path}: unreadable PLY header line {line.strip()[:60]!r}") from None
    return fmt, elements


def check_ply_size(path) -> None:
    path = Path(path)
    lines, data_start = _header(path)
    fmt, elements = _elements(path, lines)
    available = path.stat().st_size - data_start
    need = 0
    for name, count, fixed, list_counts, props in elements:
        if count < 0:
            raise InputError(f"{path}: PLY header declares {count} {name} elements")
        need += count * (2 * props if fmt == "ascii" else fixed + list_counts)
        if need > available:
            raise InputError(f"{path}: PLY header declares {count:,} {name} elements, at least {need:,} bytes, "
                             f"but only {available:,} bytes follow the header (truncated or corrupt file)")
