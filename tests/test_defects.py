"""Regression tests for issue 17 (timings, UDIM on wrapped UVs, overlap and coverage warnings,
decimation short of its target, a merged glTF scene, the CLI's usage errors)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import trimesh

import meshbake
from analytic import flat_grid, heightfield_mesh


@pytest.fixture(scope="module")
def plate():
    return heightfield_mesh(40)


def _low(vertices, faces, uv):
    n = np.tile([0.0, 0.0, 1.0], (len(vertices), 1))
    return trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces), vertex_normals=n, process=False,
                           visual=trimesh.visual.TextureVisuals(uv=np.asarray(uv, float)))


# 3. overlapping UVs: each sample counted once, with its texels and faces

def test_overlap_counts_each_sample_once(plate):
    # Three coincident triangles, all with UVs (0,0) (1,0) (0,1): every sample is covered three times.
    tri_v = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    tri_uv = [[0, 0], [1, 0], [0, 1]]
    low = _low(tri_v * 3, np.arange(9).reshape(3, 3), tri_uv * 3)
    r = meshbake.bake(plate, low, size=32, samples=1, maps=("normal",), padding=2, threads=1)
    (w,) = [w for w in r.report["warnings"] if w.startswith("overlapping UVs")]
    count = int(re.search(r"(\d+) of (\d+) samples", w).group(1))
    # Ground truth: texel centres (c + .5, r + .5) / 32 with u + v < 1 are c < r (496), and at most
    # the 32 on the diagonal u + v = 1 besides.
    assert 496 <= count <= 528
    assert count == r.report["samples"]  # all samples overlap, none counted twice
    assert f"({count} texels)" in w
    assert "faces involved include 0, 1, 2" in w


# 5. very low UV coverage

def test_low_coverage_warns_with_the_figure(plate):
    low = _low([[0.1, 0.1, 0], [0.2, 0.1, 0], [0.1, 0.2, 0]], [[0, 1, 2]], [[0.1, 0.1], [0.2, 0.1], [0.1, 0.2]])
    r = meshbake.bake(plate, low, size=64, samples=1, maps=("normal",), padding=2, threads=1)
    (w,) = [w for w in r.report["warnings"] if "low UV coverage" in w]
    # The triangle's UV area is 0.005: about 0.5% of the texels (20 of 4096).
    pct = float(re.search(r"cover ([\d.]+)%", w).group(1))
    assert 0.3 <= pct <= 0.7
    assert "of 4096)" in w


def test_full_coverage_does_not_warn(plate):
    r = meshbake.bake(plate, flat_grid(3), size=32, samples=1, maps=("normal",), padding=2, threads=1)
    assert not any("coverage" in w for w in r.report["warnings"])
    assert not any("overlapping" in w for w in r.report["warnings"])


# 7. usage errors: one "meshbake: error:" prefix

def test_unrecognised_argument_has_one_prefix(capsys):
    from meshbake_cli.main import main

    assert main(["bake", "a", "b", "-o", "out", "--bogus"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "meshbake: error: unrecognized arguments: --bogus"


def test_sub_command_error_names_the_command_once(capsys):
    from meshbake_cli.main import main

    assert main(["bake", "a", "b", "-o", "out", "--samples", "3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("meshbake: error: bake: argument --samples")
    assert err.count("meshbake") == 1
