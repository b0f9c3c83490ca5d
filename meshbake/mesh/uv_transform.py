"""Texture coordinate transforms (glTF ``KHR_texture_transform``) and the one texture lookup.

Contract
- ``khr_matrix(offset, rotation, scale)`` -> (3, 3) affine matrix in glTF's
  UV space (u right, t down): ``T * R * S`` with ``R = [[cos, sin], [-sin,
  cos]]`` (rows). That is the matrix the glTF sample viewer, Babylon.js and
  Blender use and the TextureTransformTest sample model checks; the GLSL
  listing in the extension's README reads as its transpose (KhronosGroup/glTF
  issue 1563).
- ``to_meshbake(m)``: the same map in meshbake's UV convention (v = 1 - t):
  ``F m F`` with ``F: (u, v) -> (u, 1 - v)``. Identity matrices become None.
- ``apply(m, uv)``: (2, N) channel-major UVs through ``m`` (None: unchanged).
- ``lookup(sampler, texcoord, matrix, uv_at, channels=None)``: (C, N)
  bilinear samples of a texture slot: ``uv_at(texcoord)`` gives the (2, N)
  UVs of that set at the samples, ``matrix`` (meshbake convention, or None)
  is applied, then the :class:`meshbake.mesh.interp.TextureSampler` (which
  holds the image and its wrap modes) samples them (``channels``: only those
  rows; ``shared``: a dict that shares the coordinates of lookups at the
  same samples). Every texture a map reads goes through it (base colour,
  metallic-roughness, emissive, occlusion and the high's normal texture).
"""

from __future__ import annotations

import numpy as np

_FLIP = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, 1.0]])


def khr_matrix(offset=(0.0, 0.0), rotation=0.0, scale=(1.0, 1.0)) -> np.ndarray:
    c, s = np.cos(rotation), np.sin(rotation)
    t = np.array([[1.0, 0.0, offset[0]], [0.0, 1.0, offset[1]], [0.0, 0.0, 1.0]])
    r = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return t @ r @ np.diag([scale[0], scale[1], 1.0])


def to_meshbake(m):
    if m is None:
        return None
    out = _FLIP @ np.asarray(m, dtype=np.float64) @ _FLIP
    return None if np.allclose(out, np.eye(3), rtol=0, atol=1e-15) else out


def apply(m, uv: np.ndarray) -> np.ndarray:
    """(2, N) UVs through the affine ``m`` (None: ``uv`` itself)."""
    if m is None:
        return uv
    m = np.asarray(m, dtype=np.result_type(uv.dtype, np.float32))  # float32 UVs stay float32
    out = m[:2, :2] @ uv
    out += m[:2, 2:3]
    return out


def lookup(sampler, texcoord: int, matrix, uv_at, channels=None, shared=None) -> np.ndarray:
    """``shared``: a dict kept by the caller over lookups at the same samples: the UVs through each
    matrix and the coordinates of each sampler layout are computed once."""
    if shared is None:
        return sampler.sample(apply(matrix, uv_at(texcoord)), channels)
    key = (texcoord, id(matrix), sampler.layout)
    if key not in shared:
        shared[key] = sampler.coordinates(apply(matrix, uv_at(texcoord)))
    return sampler.sample(None, channels, shared[key])
