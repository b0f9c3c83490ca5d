"""Bake groups (meshbake.baking.groups): a bolt through a plate, each part's high overlapping the other's low.

Ground truth: each part baked alone (its own low, its own high), and closed-form normals (the
plate's high is flat, the bolt head's cap is the tilted plane z = 0.1 + TILT x).
"""

import json

import numpy as np
import pytest
import trimesh

import meshbake
from meshbake.baking.groups import base_name
from meshbake.core.errors import InputError
from meshbake.io.gltf import read_glb

TILT = 0.25
PLATE_UV, BOLT_UV = (0.02, 0.48, 0.02, 0.98), (0.55, 0.95, 0.3, 0.7)
SIZE = 64
KW = dict(size=SIZE, padding=2, maps=("normal",), unwrap="never", threads=1)


def grid(x0, x1, y0, y1, uv_rect, z, n=1):
    """(vertices, faces, uv) of an n x n grid over [x0,x1]x[y0,y1] at z(x, y), UVs linear into uv_rect."""
    s = np.linspace(0, 1, n + 1)
    X, Y = np.meshgrid(x0 + (x1 - x0) * s, y0 + (y1 - y0) * s)
    u0, u1, v0, v1 = uv_rect
    U, V = np.meshgrid(u0 + (u1 - u0) * s, v0 + (v1 - v0) * s)
    a = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).ravel()
    faces = np.concatenate([np.column_stack([a, a + 1, a + n + 2]), np.column_stack([a, a + n + 2, a + n + 1])])
    return np.column_stack([X.ravel(), Y.ravel(), z(X, Y).ravel()]), faces, np.column_stack([U.ravel(), V.ravel()])


def column_walls(r, z0, z1):
    c = [(-r, -r), (r, -r), (r, r), (-r, r)]
    v = [(*c[k], z) for k in range(4) for z in ()]  # noqa: F841 (clarity below)
    v, f = [], []
    for k in range(4):
        (xa, ya), (xb, yb) = c[k], c[(k + 1) % 4]
        b = len(v)
        v += [(xa, ya, z0), (xb, yb, z0), (xb, yb, z1), (xa, ya, z1)]
        f += [(b, b + 1, b + 2), (b, b + 2, b + 3)]
    return np.array(v, float), np.array(f)


def parts():
    """{name: (vertices, faces, uv or None)}: plate and bolt, low and high."""
    plate_low = grid(-1, 1, -1, 1, PLATE_UV, lambda x, y: 0 * x)
    plate_high = grid(-1, 1, -1, 1, PLATE_UV, lambda x, y: 0 * x - 0.01, n=4)[:2] + (None,)
    bolt_low = grid(-0.2, 0.2, -0.2, 0.2, BOLT_UV, lambda x, y: 0 * x + 0.1)
    cv, cf, _ = grid(-0.2, 0.2, -0.2, 0.2, BOLT_UV, lambda x, y: 0.1 + TILT * x, n=8)
    wv, wf = column_walls(0.2, -0.5, 0.1 - TILT * 0.2)
    bolt_high = (np.concatenate([cv, wv]), np.concatenate([cf, wf + len(cv)]), None)
    return {"plate_low": plate_low, "plate_high": plate_high, "bolt_low": bolt_low, "bolt_high": bolt_high}


def write_obj(path, named):
    lines, off = [], 0
    for name, (v, f, uv) in named:
        lines.append(f"o {name}")
        lines += [f"v {a!r} {b!r} {c!r}" for a, b, c in v.tolist()]
        if uv is not None:
            lines += [f"vt {a!r} {b!r}" for a, b in uv.tolist()]
        for tri in (f + off + 1).tolist():
            lines.append("f " + " ".join(f"{i}/{i}" if uv is not None else str(i) for i in tri))
        off += len(v)
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d, p = tmp_path_factory.mktemp("groups"), parts()
    out = {"low": write_obj(d / "asset_low.obj", [(k, p[k]) for k in ("plate_low", "bolt_low")]),
           "high": write_obj(d / "asset_high.obj", [(k, p[k]) for k in ("plate_high", "bolt_high")])}
    for k in p:
        out[k] = write_obj(d / f"{k}.obj", [(k, p[k])])
    out["dir"] = d
    return out


def rect_mask(rect, inset=0.0):
    """Texels whose centre lies inside a UV rectangle, one texel (and ``inset`` of its width) in from its border."""
    u0, u1, v0, v1 = rect
    c = (np.arange(SIZE) + 0.5) / SIZE
    u, v = np.meshgrid(c, 1 - c)  # row 0 = top = v near 1
    m = 1.0 / SIZE + inset * (u1 - u0)
    return (u > u0 + m) & (u < u1 - m) & (v > v0 + m) & (v < v1 - m)


def bolt_shadow_on_plate():
    """Plate texels under the bolt head (|x|, |y| < 0.2 on the plate)."""
    u0, u1, v0, v1 = PLATE_UV
    c = (np.arange(SIZE) + 0.5) / SIZE
    u, v = np.meshgrid(c, 1 - c)
    x, y = -1 + 2 * (u - u0) / (u1 - u0), -1 + 2 * (v - v0) / (v1 - v0)
    return (np.abs(x) < 0.18) & (np.abs(y) < 0.18) & rect_mask(PLATE_UV)


def angle(a, b):
    return np.degrees(np.arccos(np.clip((a * b).sum(-1), -1, 1)))


@pytest.mark.parametrize("distance", [None, 0.3])
def test_by_name_matches_each_part_baked_alone(files, distance):
    kw = dict(KW, ray_distance=distance)
    both = meshbake.bake(files["high"], files["low"], match="by-name", **kw)
    for part, rect in (("plate", PLATE_UV), ("bolt", BOLT_UV)):
        alone = meshbake.bake(files[f"{part}_high"], files[f"{part}_low"], **kw)
        m = rect_mask(rect)
        assert angle(both.maps["normal"][m], alone.maps["normal"][m]).max() < 0.05  # far below 8-bit steps
    # and against the closed form: the plate's high is flat, the bolt's cap tilted
    n_cap = np.array([-TILT, 0, 1]) / np.hypot(TILT, 1)
    assert angle(both.maps["normal"][rect_mask(PLATE_UV)], np.array([0, 0, 1.0])).max() < 0.1
    # (the cap's outer ring of cells shares smoothed normals with the column's walls)
    assert angle(both.maps["normal"][rect_mask(BOLT_UV, 0.13)], n_cap).max() < 0.1
    groups = {g["name"]: g for g in both.report["groups"]}
    assert set(groups) == {"plate", "bolt"} and groups["bolt"]["low_parts"] == ["bolt_low"]
    assert all(g["hit_fraction"] == 1.0 for g in groups.values())
    if distance is None:  # each group its own auto distance: the bolt's cap is further from its low
        assert groups["bolt"]["ray_distance"] > 2 * groups["plate"]["ray_distance"]


def test_auto_cage_with_bake_groups_fits_each_group(files):
    """--cage auto with --match: each group's high shapes the cage over its own low faces, the bolt's
    tilted cap (up to 0.05 above its low) included, and the maps are the closed form's."""
    both = meshbake.bake(files["high"], files["low"], match="by-name", cage="auto", **KW)
    assert both.report["ray_distance_source"] == "auto cage" and both.cage is not None
    assert not any("cage" in w for w in both.report["warnings"]), both.report["warnings"]
    assert all(g["hit_fraction"] == 1.0 for g in both.report["groups"])
    n_cap = np.array([-TILT, 0, 1]) / np.hypot(TILT, 1)
    assert angle(both.maps["normal"][rect_mask(PLATE_UV)], np.array([0, 0, 1.0])).max() < 0.1
    assert angle(both.maps["normal"][rect_mask(BOLT_UV, 0.13)], n_cap).max() < 0.1
    cage = np.asarray(both.cage.vertices)
    bolt = np.abs(cage[:, 0]) < 0.5  # the bolt head's corners, pushed out along the averaged normals
    # Above the cap's top (0.1375) away from its rim, whose smoothed normals lean onto the column's walls,
    # so that the reach probes of the rim vertices do not reach the low (meshbake.baking.reach).
    assert np.all(cage[bolt, 2] > 0.1 + TILT * 0.15)
    assert np.abs(cage[~bolt, 2]).max() < 0.1  # the plate's cage hugs the plate: its high is 0.01 below


def test_match_off_shows_cross_talk(files):
    """Rays from the plate under the bolt head hit the bolt's cap: the case discriminates."""
    kw = dict(KW, ray_distance=0.3)
    off = meshbake.bake(files["high"], files["low"], match="off", **kw)
    grouped = meshbake.bake(files["high"], files["low"], **kw)  # auto: names match -> by-name
    shadow = bolt_shadow_on_plate()
    assert angle(off.maps["normal"][shadow], np.array([0, 0, 1.0])).min() > 10  # the tilted cap (14 deg)
    assert angle(grouped.maps["normal"][shadow], np.array([0, 0, 1.0])).max() < 0.1
    assert "groups" not in off.report and len(grouped.report["groups"]) == 2


def test_unmatched_low_part_is_background_or_fallback(files, tmp_path):
    p = parts()
    low = write_obj(tmp_path / "x_low.obj", [("plate_low", p["plate_low"]), ("nut_low", p["bolt_low"])])
    kw = dict(KW, ray_distance=0.3)
    r = meshbake.bake(files["high"], low, match="by-name", **kw)
    assert any("nut_low" in w and "background" in w for w in r.report["warnings"])
    bolt = rect_mask(BOLT_UV)
    assert np.array_equal(r.maps["normal"][bolt], np.broadcast_to([0, 0, 1.0], (bolt.sum(), 3)))
    fb = meshbake.bake(files["high"], low, match="fallback-all", **kw)
    n_cap = np.array([-TILT, 0, 1]) / np.hypot(TILT, 1)
    assert angle(fb.maps["normal"][rect_mask(BOLT_UV, 0.13)], n_cap).max() < 0.1
    assert [g["name"] for g in fb.report["groups"]] == ["plate", "*"]


def test_several_high_files_and_ambiguous_names(files, tmp_path):
    kw = dict(KW, ray_distance=0.3)
    one = meshbake.bake(files["high"], files["low"], **kw)
    two = meshbake.bake([files["plate_high"], files["bolt_high"]], files["low"], **kw)
    assert np.array_equal(one.maps["normal"], two.maps["normal"])
    dup = write_obj(tmp_path / "more_high.obj", [("bolt_high", parts()["bolt_high"])])
    with pytest.raises(InputError, match=r"'bolt_high' is in both bolt_high.obj and more_high.obj"):
        meshbake.bake([files["bolt_high"], dup], files["low"], **kw)


def test_scene_nodes_are_parts_and_glb_keeps_low_parts(files, tmp_path):
    """trimesh scenes (as glTF loads) group by node name; the GLB writes one named node per low part."""
    p = parts()

    def scene(names):
        s = trimesh.Scene()
        for n in names:
            v, f, uv = p[n]
            visual = trimesh.visual.TextureVisuals(uv=uv) if uv is not None else None
            s.add_geometry(trimesh.Trimesh(v, f, visual=visual, process=False), node_name=n, geom_name=n)
        return s

    r = meshbake.bake(scene(["plate_high", "bolt_high"]), scene(["plate_low", "bolt_low"]), ray_distance=0.3, **KW)
    assert [g["name"] for g in r.report["groups"]] == ["plate", "bolt"]
    files_out = r.save(tmp_path, "asset")
    doc = _glb_json(files_out["glb"])
    assert [n["name"] for n in doc["nodes"]] == ["plate_low", "bolt_low"]
    assert len(read_glb(files_out["glb"])["indices"]) == len(r.low.faces)  # the parts read back whole


def _glb_json(path):
    data = path.read_bytes()
    size = int.from_bytes(data[12:16], "little")
    return json.loads(data[20:20 + size])


def test_ao_occluders_all_or_group(files):
    """The bolt's column shadows the plate with the whole high as occluder, not with its group alone."""
    kw = dict(KW, maps=("ao",), ray_distance=0.3, ao_rays=16, size=32)
    near = np.zeros((32, 32), bool)
    near[:] = False
    both = meshbake.bake(files["high"], files["low"], **kw)
    alone = meshbake.bake(files["high"], files["low"], ao_occluders="group", **kw)
    plate = rect_mask(PLATE_UV)[::2, ::2]
    assert both.maps["ao"][plate].min() < 0.9
    assert alone.maps["ao"][plate].min() > 0.999


def test_base_names():
    assert [base_name(n) for n in ("bolt_low", "Bolt_HIGH", "bolt_lp", "bolt.hp", "bolt", "low")] == \
        ["bolt", "Bolt", "bolt", "bolt", "bolt", "low"]


def test_cli_high_repeated_and_match(files, tmp_path):
    from helpers import assert_one_line_error, run_cli

    out = tmp_path / "out"
    proc = run_cli("bake", files["plate_high"], files["low"], "--high", files["bolt_high"], "-o", out, "--size", 32,
                   "--ray-distance", 0.3, "--unwrap", "never", "--maps", "normal", "--match", "by-name")
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / "asset_report.json").read_text())
    assert [g["name"] for g in report["groups"]] == ["plate", "bolt"]
    assert_one_line_error(run_cli("bake", files["high"], files["low"], "-o", out, "--match", "nope"), 2, "--match")


def test_batch_asset_with_named_parts(files, tmp_path):
    from meshbake import batch

    root = tmp_path / "assets" / "asset"
    root.mkdir(parents=True)
    for role in ("high", "low"):
        (root / f"asset_{role}.obj").write_bytes(files[role].read_bytes())
    report = batch.run(batch.plan(tmp_path / "assets", tmp_path / "out",
                                  options={"size": 32, "ray_distance": 0.3, "maps": "normal", "unwrap": "never"}))
    (entry,) = report["assets"]
    assert entry["status"] == "baked", entry
    assert [(g["name"], g["low_parts"]) for g in entry["groups"]] == [("plate", ["plate_low"]), ("bolt", ["bolt_low"])]
