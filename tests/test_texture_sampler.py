"""TextureSampler (mesh/interp): bilinear lookups with glTF's wrap modes, against a per-sample reference.

The reference is written here from the sampler definitions (OpenGL's REPEAT, CLAMP_TO_EDGE and
MIRRORED_REPEAT applied to texel indices, texel centres at (i + 0.5) / size), one sample at a
time, so it shares nothing with the vectorised bordered-image lookup under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from meshbake.mesh.interp import TextureSampler, bilinear


def wrapped(i: int, n: int, mode: str) -> int:
    if mode == "clamp":
        return min(max(i, 0), n - 1)
    if mode == "mirror":  # MIRRORED_REPEAT: 0 .. n-1, n-1 .. 0, 0 .. n-1, ...
        period, j = divmod(i, n)
        return j if period % 2 == 0 else n - 1 - j
    return i % n


def reference(img, u, v, wrap):
    h, w = img.shape[:2]
    x, y = u * w - 0.5, (1.0 - v) * h - 0.5
    x0, y0 = math.floor(x), math.floor(y)
    fx, fy = x - x0, y - y0
    at = lambda c, r: img[wrapped(r, h, wrap[1]), wrapped(c, w, wrap[0])]  # noqa: E731
    top = at(x0, y0) * (1 - fx) + at(x0 + 1, y0) * fx
    bottom = at(x0, y0 + 1) * (1 - fx) + at(x0 + 1, y0 + 1) * fx
    return top * (1 - fy) + bottom * fy


@pytest.mark.parametrize("wrap", [("repeat", "repeat"), ("clamp", "clamp"), ("mirror", "mirror"),
                                  ("repeat", "mirror"), ("mirror", "clamp"), ("clamp", "repeat")])
def test_every_wrap_mode_matches_the_per_sample_definition(wrap):
    rng = np.random.default_rng(7)
    img = rng.random((5, 7, 3))  # odd, non-square sizes: row/column mix-ups and off-by-ones show
    uv = rng.uniform(-2.6, 3.4, (2, 400))
    uv[:, :8] = [[0.0, 1.0, 0.5 / 7, 1 - 0.5 / 7, -1.0, 2.0, 1.0, 0.0], [0.0, 1.0, 1 - 0.5 / 5, 0.5 / 5, 1.0, -1.0, 0.0, 3.0]]
    want = np.array([reference(img, u, v, wrap) for u, v in uv.T]).T
    got = TextureSampler(img, wrap).sample(uv)
    assert got.shape == (3, 400)
    assert np.abs(got - want).max() < 1e-12  # float64 images stay float64
    got32 = bilinear(img.astype(np.float32), uv, wrap, channels=(2,))
    assert np.abs(got32[0] - want[2]).max() < 1e-5


def test_texel_centres_read_the_texel_itself():
    img = np.arange(12, dtype=np.float32).reshape(3, 4, 1)
    c, r = np.meshgrid(np.arange(4), np.arange(3))
    uv = np.stack([(c.ravel() + 0.5) / 4, 1 - (r.ravel() + 0.5) / 3])
    assert np.array_equal(TextureSampler(img, ("clamp", "clamp")).sample(uv)[0], img.ravel())


def test_shared_coordinates_give_the_same_lookup_and_nan_uvs_do_not_crash():
    rng = np.random.default_rng(3)
    a, b = TextureSampler(rng.random((8, 8, 4)), ("repeat", "clamp")), TextureSampler(rng.random((8, 8, 2)),
                                                                                      ("repeat", "clamp"))
    assert a.layout == b.layout
    uv = rng.uniform(-1, 2, (2, 50))
    shared = a.coordinates(uv)
    assert np.array_equal(b.sample(None, coordinates=shared), b.sample(uv))
    uv[:, 0] = np.nan
    assert np.isfinite(a.sample(uv)[:, 1:]).all()


def test_channel_subsets_and_constant_channels_read_as_the_whole_image():
    rng = np.random.default_rng(11)
    img = rng.random((6, 9, 4))
    img[..., 3] = 0.25  # an alpha that holds one value: the sampler keeps only the value
    uv = rng.uniform(-1.5, 2.5, (2, 300))
    wrap = ("mirror", "repeat")
    want = np.array([reference(img, u, v, wrap) for u, v in uv.T]).T
    whole = TextureSampler(img, wrap)
    assert whole.constant == {3: 0.25} and whole.planes.shape[0] == 3
    assert np.abs(whole.sample(uv) - want).max() < 1e-12
    two = TextureSampler(img, wrap, channels=(2, 0))
    assert np.abs(two.sample(uv) - want[[2, 0]]).max() < 1e-12
    flat = TextureSampler(np.full((4, 4, 1), 0.5), wrap)  # nothing varies (a zero height map)
    assert np.array_equal(flat.sample(uv), np.full((1, 300), 0.5))


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_float32_images_of_every_width_match_the_definition_over_many_samples(channels):
    # float32 images of 1-4 channels go through OpenCV's remap (interleaved, in rows of 1024 samples and a
    # short last row): exact bilinear weights at any fraction (OpenCV 4.x rounds them to 1/32 of a texel:
    # errors up to 0.016 on this image, and 5.1 still does for 2-channel images, which are widened to 4)
    rng = np.random.default_rng(channels)
    img = rng.random((13, 11, channels)).astype(np.float32)
    uv = rng.uniform(-1.3, 2.2, (2, 2 * 1024 + 333))
    wrap = ("repeat", "mirror") if channels % 2 else ("clamp", "repeat")
    want = np.array([reference(img.astype(np.float64), u, v, wrap) for u, v in uv.T]).T
    got = TextureSampler(img, wrap).sample(uv)
    assert got.dtype == np.float32 and got.shape == (channels, uv.shape[1]) and got.flags.c_contiguous
    assert np.abs(got - want).max() < 1e-5


def test_lookups_run_in_the_calling_thread_inside_the_context_and_the_setting_comes_back():
    import threading

    import cv2

    from meshbake.mesh.interp import lookups_in_calling_thread

    before = cv2.getNumThreads()
    cv2.setNumThreads(3)
    sampler = TextureSampler(np.random.default_rng(2).random((8, 8, 3)).astype(np.float32))
    uv = np.full((2, 4), 0.5)
    try:
        with lookups_in_calling_thread():
            assert cv2.getNumThreads() == 3  # untouched until a lookup runs
            with lookups_in_calling_thread():  # nested, and a lookup from another thread (a bake's band)
                band = threading.Thread(target=sampler.sample, args=(uv,))
                band.start()
                band.join()
                assert cv2.getNumThreads() == 1
            assert cv2.getNumThreads() == 1  # the outer context is still open
        assert cv2.getNumThreads() == 3
        sampler.sample(uv)  # outside: OpenCV's own setting
        assert cv2.getNumThreads() == 3
    finally:
        cv2.setNumThreads(before)
