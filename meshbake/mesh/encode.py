"""Turn high-poly normals at the ray hits into map values, and back.

Contract
- Object space: the unit normal n in the low's object coordinates as
  loaded (no axis swap); rgb = n * 0.5 + 0.5.
- Tangent space: per sample, the basis a glTF 2.0 / MikkTSpace viewer
  rebuilds per pixel: N and T interpolated from the vertices without
  normalising, B = w * cross(N, T). The stored vector is the exact
  inverse ts = [T B N]^-1 n (not the transpose: the interpolated basis is
  not orthonormal), normalised, so that normalize(x T + y B + z N) gives
  n back. OpenGL convention (green = +B) by default; "directx" flips green.
- Height: signed distance from the low surface to the hit along the unit
  ray normal, positive outward, in object units; written normalised to
  [0, 1] with its min and max kept beside it.
"""

from __future__ import annotations

import numpy as np

from .interp import cross, dot, normalised
from .modes import CONVENTIONS


def to_tangent_space(n, normal, tangent, w):
    """ts = [T B N]^-1 n with B = w cross(N, T), normalised.

    Channel-major inputs: n, normal, tangent (3, N); w (N,). Returns (3, N).
    The inverse's rows are B x N, N x T and T x B over det; with B = w (N x T) they
    expand (triple products) to w (T |N|^2 - N (N.T)), w B and w (N |T|^2 - T (N.T)),
    and det = w (|N|^2 |T|^2 - (N.T)^2) >= 0 up to w. The common positive factor
    drops out in the final normalisation, which leaves five dot products and one
    triple product per sample instead of three cross products.
    """
    nn, tt, nt = dot(normal, normal), dot(tangent, tangent), dot(normal, tangent)
    n_t, n_n = dot(n, tangent), dot(n, normal)
    gram = nn * tt - nt * nt  # det / w
    ts = np.stack([nn * n_t - nt * n_n, w * dot(cross(normal, tangent), n), tt * n_n - nt * n_t])
    # A collapsed basis (T parallel to N) cannot express n; the flat normal is the safe answer.
    bad = ~(gram > 1e-12 * nn * tt)
    if bad.any():
        ts[:, bad] = np.array([[0.0], [0.0], [1.0]], dtype=ts.dtype)
    return normalised(ts)


def from_tangent_space(ts, normal, tangent, w):
    """normalize(x T + y B + z N): what a glTF viewer does per pixel (channel-major)."""
    bitangent = w * cross(normal, tangent)
    return normalised(ts[0] * tangent + ts[1] * bitangent + ts[2] * normal)


def check_convention(convention: str) -> str:
    if convention not in CONVENTIONS:
        raise ValueError(f"normal convention must be one of {CONVENTIONS}, got {convention!r}")
    return convention


def vectors_to_rgb(v: np.ndarray, convention: str = "opengl") -> np.ndarray:
    """Unit vectors -> colours in [0, 1]; DirectX stores -B in green."""
    rgb = v * 0.5
    rgb += 0.5
    if check_convention(convention) == "directx":
        rgb[..., 1] = 1.0 - rgb[..., 1]
    np.maximum(rgb, 0.0, out=rgb)  # in place: np.clip is several times slower on large float arrays
    return np.minimum(rgb, 1.0, out=rgb)


def rgb_to_vectors(rgb: np.ndarray, convention: str = "opengl") -> np.ndarray:
    """Colours in [0, 1] -> unit vectors (the decode a renderer does)."""
    v = np.asarray(rgb, dtype=np.float64)[..., :3] * 2.0 - 1.0
    if check_convention(convention) == "directx":
        v[..., 1] = -v[..., 1]
    return normalised(v, axis=-1)
