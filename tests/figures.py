"""Figures that judge a denoised AO map against a many-ray reference, shared by tests/test_denoise.py
and benchmarks/bench_denoise.py (benchmarks import tests' modules, never the other way).

- ``errors(ao, ref, where=None) -> (mean, p99)`` of ``|ao - ref|`` (over ``where`` if given).
- ``laplacian_correlation(a, b, interior)``: the correlation of the two maps' Laplacians (scipy's
  5-point stencil) over ``interior``: 1 when ``a`` keeps every fine variation of ``b``, low when a
  blur smooths them away or noise swamps them.
- ``chart_interiors(low, size, erode=3) -> (interior, chart)``: the texels of a ``size`` x ``size``
  map whose (2 erode + 1)^2 neighbourhood lies in one UV chart of ``low`` (charts as the denoiser
  sees them, :func:`meshbake.baking.denoise.face_charts`), so no Laplacian there straddles a chart's
  edge or its padding; and the (size, size) chart label per texel (-1 outside the charts).
- ``chart_blur(ao, chart, sigma)``: each chart Gaussian-blurred on its own (weights normalised over
  the chart, so no chart bleeds into another): the "plain blur" a denoiser must beat on detail.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def errors(ao, ref, where=None):
    err = np.abs(np.asarray(ao, np.float64) - ref)
    if where is not None:
        err = err[where]
    return float(err.mean()), float(np.quantile(err, 0.99))


def laplacian_correlation(a, b, interior):
    return float(np.corrcoef(ndimage.laplace(a)[interior], ndimage.laplace(b)[interior])[0, 1])


def chart_interiors(low, size, erode=3):
    from meshbake.baking.denoise import face_charts
    from meshbake.mesh.raster import rasterise

    uv = np.asarray(low.visual.uv)
    s = rasterise(uv, low.faces, size, size, 1)
    chart = np.full(size * size, -1)
    chart[s.texel] = face_charts(uv, low.faces, low.vertices)[s.face]
    chart = chart.reshape(size, size)
    box = np.ones((2 * erode + 1,) * 2, bool)
    hi = ndimage.maximum_filter(chart, footprint=box, mode="constant", cval=-1)
    lo = ndimage.minimum_filter(chart, footprint=box, mode="constant", cval=-1)
    return (chart >= 0) & (hi == chart) & (lo == chart), chart


def chart_blur(ao, chart, sigma):
    out = np.array(ao, np.float64)
    for k in np.unique(chart[chart >= 0]):
        own = chart == k
        m = own.astype(np.float64)
        w = ndimage.gaussian_filter(m, sigma)
        out[own] = (ndimage.gaussian_filter(out * m, sigma) / np.maximum(w, 1e-12))[own]
    return out
