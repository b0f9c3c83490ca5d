"""Rays that miss after the second try: the misses map marks exactly the texels off the high, every map bakes."""

from __future__ import annotations

import numpy as np
import pytest
from analytic import flat_grid, heightfield_mesh, texel_uv

import meshbake


@pytest.mark.parametrize("maps", [("normal", "misses"), ("normal", "height", "misses", "ao", "position")])
def test_a_low_wider_than_the_high_misses_exactly_off_the_high(maps):
    high = heightfield_mesh(40)  # z = h(x, y) over [0, 1]^2
    low = flat_grid(3)
    low.vertices[:, :2] = low.vertices[:, :2] * 2.0 - 0.5  # the low spans [-0.5, 1.5]^2, UVs unchanged
    result = meshbake.bake(high, low, size=32, samples=1, maps=maps, ray_distance=0.5, padding=0)
    u, v = texel_uv(32, 32)
    x, y = u * 2.0 - 0.5, v * 2.0 - 0.5  # the low's point under each texel centre
    off = (x < 0) | (x > 1) | (y < 0) | (y > 1)
    assert np.array_equal(result.maps["misses"] > 0.5, off)
    assert result.report["hit_fraction"] == pytest.approx((~off).mean())
    for name in maps:
        assert np.isfinite(result.maps[name]).all(), name
    n = result.maps["normal"][~off]
    assert np.allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-5) and (n[:, 2] > 0.5).all()
