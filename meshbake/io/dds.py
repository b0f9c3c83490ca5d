"""DDS files with the DX10 header: block-compressed 2D textures and their mip chains.

Contract
- ``dds_bytes(levels, width, height, fmt)`` -> the file: ``"DDS "``, a
  DDS_HEADER (124 bytes: flags CAPS | HEIGHT | WIDTH | PIXELFORMAT |
  MIPMAPCOUNT | LINEARSIZE, ``dwPitchOrLinearSize`` = level 0's bytes,
  ``dwMipMapCount`` = ``len(levels)``, caps TEXTURE | MIPMAP | COMPLEX when
  there is more than one level), a DDS_PIXELFORMAT with FOURCC "DX10", then a
  DDS_HEADER_DXT10 (``dxgiFormat``, TEXTURE2D, ``arraySize`` 1), then the
  levels' blocks, level 0 first. ``levels`` are the compressed bytes of each
  level (:mod:`meshbake.io.bc`); each must hold ceil(w/4) x ceil(h/4) blocks.
- ``fmt``: a key of :data:`FORMATS` -> (DXGI_FORMAT, bytes per 4x4 block):
  "bc4" (BC4_UNORM, 80), "bc5" (BC5_UNORM, 83), "bc7" (BC7_UNORM, 98),
  "bc7_srgb" (BC7_UNORM_SRGB, 99). Numbers from Microsoft's DXGI_FORMAT
  enumeration and "DDS_HEADER_DXT10 structure" pages.
- ``read_header(data)`` -> {width, height, mips, dxgi_format, offset}: the
  fields a reader needs (tests, tools); ``InputError`` for a file that is
  not a DX10 DDS.
- No numpy: bytes in, bytes out.
"""

from __future__ import annotations

import struct

from meshbake.core.errors import InputError

FORMATS = {"bc4": (80, 8), "bc5": (83, 16), "bc7": (98, 16), "bc7_srgb": (99, 16)}

_CAPS, _HEIGHT, _WIDTH, _PIXELFORMAT, _MIPMAPCOUNT, _LINEARSIZE = 0x1, 0x2, 0x4, 0x1000, 0x20000, 0x80000
_DDPF_FOURCC = 0x4
_CAPS_COMPLEX, _CAPS_TEXTURE, _CAPS_MIPMAP = 0x8, 0x1000, 0x400000
_TEXTURE2D = 3


def level_bytes(width: int, height: int, fmt: str) -> int:
    """Bytes of one level of ``fmt`` at ``width`` x ``height``."""
    return -(-width // 4) * -(-height // 4) * FORMATS[fmt][1]


def dds_bytes(levels, width: int, height: int, fmt: str) -> bytes:
    dxgi, _ = FORMATS[fmt]
    w, h = width, height
    for i, level in enumerate(levels):
        if len(level) != level_bytes(w, h, fmt):
            raise ValueError(f"mip {i} ({w}x{h}) holds {len(level)} bytes, {fmt} needs {level_bytes(w, h, fmt)}")
        w, h = max(1, w >> 1), max(1, h >> 1)
    flags = _CAPS | _HEIGHT | _WIDTH | _PIXELFORMAT | _MIPMAPCOUNT | _LINEARSIZE
    caps = _CAPS_TEXTURE | ((_CAPS_MIPMAP | _CAPS_COMPLEX) if len(levels) > 1 else 0)
    pixel_format = struct.pack("<II4s5I", 32, _DDPF_FOURCC, b"DX10", 0, 0, 0, 0, 0)
    header = struct.pack("<7I44x", 124, flags, height, width, len(levels[0]), 0, len(levels))
    header += pixel_format + struct.pack("<5I", caps, 0, 0, 0, 0)
    dx10 = struct.pack("<5I", dxgi, _TEXTURE2D, 0, 1, 0)
    assert len(header) == 124
    return b"DDS " + header + dx10 + b"".join(levels)


def read_header(data: bytes) -> dict:
    if len(data) < 148 or data[:4] != b"DDS " or data[84:88] != b"DX10":
        raise InputError("not a DDS file with a DX10 header")
    height, width, _, _, mips = struct.unpack_from("<IIIII", data, 12)
    dxgi, dimension, _, array_size, _ = struct.unpack_from("<5I", data, 128)
    return {"width": width, "height": height, "mips": max(1, mips), "dxgi_format": dxgi, "dimension": dimension,
            "array_size": array_size, "flags": struct.unpack_from("<I", data, 8)[0],
            "caps": struct.unpack_from("<I", data, 108)[0], "offset": 148}
