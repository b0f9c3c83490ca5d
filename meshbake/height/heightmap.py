"""Height map to normal map, and back (least-squares integration).

Contract
- ``height_to_normal(height, strength=1.0, filter="central", wrap=False,
  convention="opengl") -> (H, W, 3) float32`` unit tangent-space normals.
  ``height`` is (H, W) in [0, 1], row 0 = top of the image. With H(i, j) the
  height at column i and row j counted upward (j + 1 is the texel above):
  s_z = a (H(i+1, j) - H(i-1, j)), t_z = a (H(i, j+1) - H(i, j-1)) and
  n = normalize(-s_z, -t_z, 1), a = ``strength``. For a map spanning one
  object unit whose [0, 1] stands for a height range R, a = R * W / 2 gives
  the true slope (the difference spans 2 texels = 2 / W units).
- ``filter``: "central" is the formula above exactly; "sobel" (1, 2, 1) / 4
  and "scharr" (3, 10, 3) / 16 average the same central difference over the
  neighbouring rows (columns), so all three agree on smooth input.
- Edges: clamp (the edge texel repeats) by default; ``wrap`` for tileable maps.
- ``convention="directx"`` flips green (y), as for baked maps.
- ``read_height_map(path_or_array)`` reads a height map for any tool: colour
  becomes luminance with a warning, and a baked map's physical range comes from
  its ``meshbake:height_min/max`` text chunks.
- ``normal_to_height(normals, wrap=False) -> (H, W)`` integrates a normal map
  back to heights in "strength 1" units (the inverse of ``height_to_normal``
  with a = 1) by least squares in the Fourier domain (Frankot-Chellappa, with
  the central difference's own transfer function so that height -> normal ->
  height comes back up to a constant). Non-tileable maps are mirrored to a
  periodic one first. The result has zero mean.
"""

from __future__ import annotations

import os

import numpy as np

from meshbake.core import validate
from meshbake.core.errors import InputError, UsageError

FILTERS = {"central": None, "sobel": (1.0, 2.0, 1.0), "scharr": (3.0, 10.0, 3.0)}


def _central(h: np.ndarray, axis: int, wrap: bool) -> np.ndarray:
    """h[k+1] - h[k-1] along ``axis`` (columns: 1, rows: 0), edges clamped or wrapped."""
    h = np.moveaxis(h, axis, 0)
    d = np.empty_like(h)
    np.subtract(h[2:], h[:-2], out=d[1:-1])
    if wrap:
        d[0], d[-1] = h[1] - h[-1], h[0] - h[-2]
    else:
        d[0], d[-1] = h[1] - h[0], h[-1] - h[-2]
    return np.moveaxis(d, 0, axis)


def _smooth(d: np.ndarray, weights, axis: int, wrap: bool) -> np.ndarray:
    """Weighted average of d over the neighbours along ``axis`` (the other direction)."""
    w0, w1, w2 = (w / sum(weights) for w in weights)
    p = np.pad(d, [(1, 1) if k == axis else (0, 0) for k in range(2)], mode="wrap" if wrap else "edge")
    p = np.moveaxis(p, axis, 0)
    return np.moveaxis(w0 * p[:-2] + w1 * p[1:-1] + w2 * p[2:], 0, axis)


def height_gradients(height, filter: str = "central", wrap: bool = False):
    """(dx, dy): H(i+1, j) - H(i-1, j) and H(i, j+1) - H(i, j-1) (j up), filtered."""
    if filter not in FILTERS:
        raise UsageError(f"filter must be one of {', '.join(FILTERS)}, got {filter!r}")
    h = validate.image("height", height).astype(np.float32)
    if h.ndim != 2 or min(h.shape) < 2:
        raise UsageError(f"height map must be a 2-D array of at least 2 x 2 texels, got shape {h.shape}")
    dx = _central(h, 1, wrap)
    dy = _central(h, 0, wrap)
    dy *= -1.0  # rows run down the image; j runs up
    weights = FILTERS[filter]
    if weights is not None:
        dx, dy = _smooth(dx, weights, 0, wrap), _smooth(dy, weights, 1, wrap)
    return dx, dy


def height_to_normal(height, strength: float = 1.0, filter: str = "central", wrap: bool = False,
                     convention: str = "opengl") -> np.ndarray:
    strength = validate.number("strength", strength, -validate.LIMIT, validate.LIMIT)
    if convention not in ("opengl", "directx"):
        raise UsageError(f"normal convention must be opengl or directx, got {convention!r}")
    nx, ny = height_gradients(height, filter, wrap)
    nx *= -np.float32(strength)
    ny *= -np.float32(strength) if convention == "opengl" else np.float32(strength)
    inv = nx * nx
    inv += ny * ny
    inv += 1.0
    np.sqrt(inv, out=inv)
    np.divide(1.0, inv, out=inv)
    out = np.empty(nx.shape + (3,), dtype=np.float32)
    np.multiply(nx, inv, out=out[..., 0])
    np.multiply(ny, inv, out=out[..., 1])
    out[..., 2] = inv
    return out


def height_range_from_text(text: dict, name: str):
    """(min, max) in object units from a baked PNG's meshbake:height_min/max chunks, or None."""
    if "meshbake:height_min" not in text or "meshbake:height_max" not in text:
        return None
    try:
        return float(text["meshbake:height_min"]), float(text["meshbake:height_max"])
    except ValueError:
        raise InputError(f"{name}: unreadable meshbake:height_min/max text chunks") from None


def read_height_map(height, height_range=None):
    """A height map path or array -> ((H, W) values in [0, 1], (min, max) or None, warnings).

    Colour images are converted to luminance (with a warning); a baked map's range comes
    from its text chunks unless ``height_range`` is given.
    """
    from meshbake.io.png import read_png, to_luminance

    notes = []
    if isinstance(height, np.ndarray):
        img, text, name = np.asarray(height, dtype=np.float64), {}, "height array"
    else:
        img, info = read_png(height)
        text, name = info["text"], os.path.basename(os.fspath(height))
    if img.ndim == 3:
        notes.append(f"{name}: colour height map converted to luminance")
        img = to_luminance(img)
    if img.ndim != 2 or min(img.shape) < 1:
        raise InputError(f"{name}: height map must be a 2-D image, got shape {img.shape}")
    if not np.isfinite(img).all():
        raise InputError(f"{name}: height map has NaN or infinite values")
    return img, height_range if height_range is not None else height_range_from_text(text, name), notes


def normal_to_height(normals, wrap: bool = False, convention: str = "opengl") -> np.ndarray:
    n = validate.image("normals", normals, 3)
    validate.choice("normal convention", convention, ("opengl", "directx"))
    nz = np.maximum(n[..., 2], 1e-6)
    # Per-texel central differences the normals encode (a = 1): dx = -nx/nz, dy = -ny/nz (j up).
    dx = -n[..., 0] / nz
    dy = -n[..., 1] / nz * (1.0 if convention == "opengl" else -1.0)
    # In array rows (r down), dy = H[r-1] - H[r+1].
    rows, cols = dx.shape
    if not wrap:
        # Even extension of H makes it periodic: dx flips sign in mirrored columns, dy in rows.
        dx = np.block([[dx, -dx[:, ::-1]], [dx[::-1, :], -dx[::-1, ::-1]]])
        dy = np.block([[dy, dy[:, ::-1]], [-dy[::-1, :], -dy[::-1, ::-1]]])
    fy = np.fft.fftfreq(dx.shape[0])[:, None] * 2 * np.pi
    fx = np.fft.fftfreq(dx.shape[1])[None, :] * 2 * np.pi
    # Transfer functions: H[c+1] - H[c-1] -> 2i sin(wx); H[r-1] - H[r+1] -> -2i sin(wy).
    kx = 2j * np.sin(fx)
    ky = -2j * np.sin(fy)
    denom = np.abs(kx) ** 2 + np.abs(ky) ** 2
    num = np.conj(kx) * np.fft.fft2(dx) + np.conj(ky) * np.fft.fft2(dy)
    spectrum = np.where(denom > 1e-12, num / np.where(denom > 1e-12, denom, 1.0), 0.0)
    h = np.real(np.fft.ifft2(spectrum))[:rows, :cols]
    return h - h.mean()
