"""The transfer maps (base colour, material ID, position, curvature) and EXR output against
ground truth that meshbake did not make.

- Base colour: a flat high whose UVs are a rotation + scaling of the low's, textured with a
  smooth periodic function g(u, v) (written to a PNG here); the truth is g at the high's exact UV
  of each texel centre. Vertex colours: a smooth function of position, evaluated at the texel.
- Material ID: two materials split along the line x = X_SPLIT (a grid line of the high).
- Position: the analytic hit point (x, y, h(x, y)) of the heightfield at each texel centre.
- Curvature: kappa = 1 / R on a sphere; on the heightfield, the closed-form mean curvature of
  z = h(x, y) from h's derivatives.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from analytic import AMP, bumps, flat_grid, heightfield_mesh, smooth_sphere, texel_uv

import meshbake
from meshbake.core.errors import InputError, MeshbakeError, UsageError
from meshbake.io.png import encode_png, read_png

SIZE = 64
THETA, SCALE, SHIFT = 0.6, 1.7, np.array([0.3, -0.2])
X_SPLIT = 0.4


def srgb(c):
    """Linear -> sRGB, written here (the test's own transfer function, IEC 61966-2-1)."""
    c = np.clip(c, 0, 1)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def g(u, v):
    """A smooth texture, periodic over the unit square (so the repeat wrap is seamless): sRGB values."""
    tau = 2 * np.pi
    return np.stack([0.5 + 0.3 * np.sin(tau * u), 0.5 + 0.3 * np.cos(tau * v),
                     0.5 + 0.2 * np.sin(tau * (u + v))], axis=-1)


def high_uv(xy):
    c, s = np.cos(THETA), np.sin(THETA)
    d = xy - 0.5
    return SHIFT + SCALE * np.stack([c * d[..., 0] - s * d[..., 1], s * d[..., 0] + c * d[..., 1]], axis=-1)


def write_obj(path, vertices, faces, uv=None, colors=None, materials=None, mtllib=None):
    """A plain OBJ; ``materials`` (F,) names per face, written as usemtl runs."""
    lines = [f"mtllib {mtllib}"] if mtllib else []
    for i, v in enumerate(vertices):
        rgb = "" if colors is None else " " + " ".join(f"{c:.6f}" for c in colors[i])
        lines.append("v " + " ".join(f"{x:.9f}" for x in v) + rgb)
    for t in (uv if uv is not None else []):
        lines.append(f"vt {t[0]:.9f} {t[1]:.9f}")
    current = None
    for k, f in enumerate(np.asarray(faces) + 1):
        if materials is not None and materials[k] != current:
            current = materials[k]
            lines.append(f"usemtl {current}")
        lines.append("f " + " ".join(f"{i}/{i}" if uv is not None else str(i) for i in f))
    path.write_text("\n".join(lines) + "\n")
    return path


def texture_png(n=128):
    u = (np.arange(n) + 0.5) / n
    v = 1 - (np.arange(n) + 0.5) / n
    U, V = np.meshgrid(u, v)
    return encode_png(g(U, V), bit_depth=8)


@pytest.fixture(scope="module")
def textured_obj(tmp_path_factory):
    folder = tmp_path_factory.mktemp("textured")
    (folder / "checker.png").write_bytes(texture_png())
    (folder / "high.mtl").write_text("newmtl painted\nKd 1 1 1\nmap_Kd -bm 1 checker.png\n")
    high = flat_grid(9)
    uv = high_uv(np.asarray(high.vertices)[:, :2])
    return write_obj(folder / "high.obj", high.vertices, high.faces, uv=uv,
                     materials=["painted"] * len(high.faces), mtllib="high.mtl")


def colour_error(img, truth):
    err = np.abs(img[..., :3] - truth) * 255
    return err.mean(), np.percentile(err, 99)


def test_base_color_from_an_obj_texture(textured_obj, tmp_path):
    result = meshbake.bake(textured_obj, flat_grid(2), size=SIZE, samples=4, maps="base-color", padding=2)
    files = result.save(tmp_path, stem="tex")
    img, info = read_png(files["base_color"])
    assert info["channels"] == 4 and info["bit_depth"] == 8
    assert b"sRGB" in files["base_color"].read_bytes()[:64]  # colour, not data
    U, V = texel_uv(SIZE, SIZE)
    truth = g(*np.moveaxis(high_uv(np.dstack([U, V])), -1, 0))
    mean, p99 = colour_error(img, truth)
    assert mean <= 1.5 and p99 <= 4.0, (mean, p99)
    assert np.all(img[..., 3] == 1.0)
    from helpers import assert_valid_gltf

    from meshbake.io.gltf import read_glb

    assert read_glb(files["glb"])["base_color_texture_png"] == files["base_color"].read_bytes()
    assert_valid_gltf(files["glb"])


def test_base_color_glb_texture_factor_and_clamp(tmp_path):
    """A GLB with an embedded texture, a colour factor and a clamping sampler."""
    from meshbake.io.gltf import encode_glb

    high = flat_grid(9)
    uv = high_uv(np.asarray(high.vertices)[:, :2])
    glb = encode_glb(np.asarray(high.vertices), np.asarray(high.vertex_normals), uv,
                     np.tile([1.0, 0, 0, 1], (len(uv), 1)), np.asarray(high.faces),
                     textures={"baseColorTexture": texture_png()})
    doc_len = int.from_bytes(glb[12:16], "little")
    doc = json.loads(glb[20:20 + doc_len])
    doc["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"] = [0.5, 1.0, 1.0, 0.8]
    doc["samplers"][0].update(wrapS=33071, wrapT=33071)
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    rest = glb[20 + doc_len:]
    body = len(js).to_bytes(4, "little") + b"JSON" + js + rest
    path = tmp_path / "high.glb"
    path.write_bytes(b"glTF" + (2).to_bytes(4, "little") + (12 + len(body)).to_bytes(4, "little") + body)
    result = meshbake.bake(path, flat_grid(2), size=SIZE, samples=4, maps="base-color", padding=2)
    img, _ = read_png(result.save(tmp_path / "out", stem="g")["base_color"])
    U, V = texel_uv(SIZE, SIZE)
    hit_uv = np.clip(high_uv(np.dstack([U, V])), 0.5 / 128, 1 - 0.5 / 128)  # clamp to edge texels
    linear = ((np.clip(g(hit_uv[..., 0], hit_uv[..., 1]), 0, 1) + 0.055) / 1.055) ** 2.4  # sRGB -> linear
    truth = srgb(linear * np.array([0.5, 1.0, 1.0]))
    mean, p99 = colour_error(img, truth)
    assert mean <= 1.5 and p99 <= 4.0, (mean, p99)
    assert np.allclose(img[..., 3], 0.8, atol=1 / 255)


def test_base_color_from_vertex_colours(tmp_path):
    high = heightfield_mesh(100)  # the same error as at 200 (the 8-bit PNG's), a quarter of the faces to parse
    V = np.asarray(high.vertices)

    def f(x, y):
        return np.stack([0.2 + 0.6 * x, 0.3 + 0.5 * y, 0.5 + 0.4 * np.sin(3 * x)], axis=-1)

    path = write_obj(tmp_path / "high.obj", V, high.faces, colors=f(V[:, 0], V[:, 1]))
    result = meshbake.bake(path, flat_grid(2), size=SIZE, samples=4, maps="base-color", padding=2)
    img, _ = read_png(result.save(tmp_path, stem="vc")["base_color"])
    U, Vv = texel_uv(SIZE, SIZE)
    mean, _ = colour_error(img, f(U, Vv))
    assert mean <= 1.5, mean


def write_ply(path, vertices, faces, colors):
    """ASCII PLY with uchar red/green/blue/alpha per vertex."""
    rgba = np.round(np.column_stack([colors, np.ones(len(colors))]) * 255).astype(int)
    head = ["ply", "format ascii 1.0", f"element vertex {len(vertices)}", "property float x", "property float y",
            "property float z", "property uchar red", "property uchar green", "property uchar blue",
            "property uchar alpha", f"element face {len(faces)}", "property list uchar int vertex_indices",
            "end_header"]
    rows = [" ".join(f"{x:.9f}" for x in v) + " " + " ".join(map(str, c)) for v, c in zip(vertices, rgba)]
    rows += ["3 " + " ".join(map(str, f)) for f in faces]
    path.write_text("\n".join(head + rows) + "\n")
    return path


def write_gltf(path, parts):
    """A .gltf with one mesh node per part: (vertices, faces, COLOR_0 linear RGB or None, material name)."""
    import base64

    blob, views, accessors, nodes, meshes, materials = b"", [], [], [], [], []

    def add(array, kind, component):
        nonlocal blob
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": array.nbytes})
        blob += array.tobytes()
        accessors.append({"bufferView": len(views) - 1, "componentType": component, "count": len(array),
                          "type": kind})
        return len(accessors) - 1

    for vertices, faces, colors, name in parts:
        attrs = {"POSITION": add(np.asarray(vertices, np.float32), "VEC3", 5126)}
        if colors is not None:
            attrs["COLOR_0"] = add(np.asarray(colors, np.float32), "VEC3", 5126)
        prim = {"attributes": attrs, "indices": add(np.asarray(faces, np.uint32).reshape(-1), "SCALAR", 5125)}
        if name is not None:
            materials.append({"name": name})
            prim["material"] = len(materials) - 1
        meshes.append({"primitives": [prim]})
        nodes.append({"mesh": len(meshes) - 1})
    doc = {"asset": {"version": "2.0"}, "scenes": [{"nodes": list(range(len(nodes)))}], "nodes": nodes,
           "meshes": meshes, "materials": materials, "accessors": accessors, "bufferViews": views,
           "buffers": [{"uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode(),
                        "byteLength": len(blob)}]}
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("fmt", ["ply", "gltf"])
def test_base_color_from_ply_and_gltf_vertex_colours(fmt, tmp_path):
    high = heightfield_mesh(100)
    V = np.asarray(high.vertices)
    truth = np.stack([0.2 + 0.6 * V[:, 0], 0.3 + 0.5 * V[:, 1], 0.5 + 0.4 * np.sin(3 * V[:, 0])], axis=-1)
    if fmt == "ply":  # PLY colours are stored sRGB
        path = write_ply(tmp_path / "h.ply", V, high.faces, truth)
    else:  # glTF COLOR_0 is linear
        path = write_gltf(tmp_path / "h.gltf", [(V, high.faces, ((truth + 0.055) / 1.055) ** 2.4, None)])
    result = meshbake.bake(path, flat_grid(2), size=SIZE, samples=4, maps="base-color", padding=2)
    img, _ = read_png(result.save(tmp_path, stem="vc")["base_color"])
    U, Vv = texel_uv(SIZE, SIZE)
    f = np.stack([0.2 + 0.6 * U, 0.3 + 0.5 * Vv, 0.5 + 0.4 * np.sin(3 * U)], axis=-1)
    mean, _ = colour_error(img, f)
    assert mean <= 1.5, mean


def test_flattened_gltf_scene_keeps_each_parts_material(tmp_path):
    high, names = split_high(21)
    faces = np.asarray(high.faces)
    parts = [(high.vertices, faces[names == n], None, n) for n in ("steel", "rubber")]
    path = write_gltf(tmp_path / "two.gltf", parts)
    result = meshbake.bake(path, flat_grid(2), size=32, samples=1, maps="material-id", padding=0)
    colors = result.report["maps"]["material_id"]["colors"]
    assert sorted(colors) == ["rubber", "steel"]
    steel, rubber = list(colors).index("steel"), list(colors).index("rubber")
    U, _ = texel_uv(32, 32)
    m = result.maps["material_id"]
    assert (m[U < X_SPLIT - 1 / 32] == steel).all() and (m[U > X_SPLIT + 1 / 32] == rubber).all()


def split_high(n=51, names=("steel", "rubber")):
    """A flat grid whose faces left of x = X_SPLIT are names[0], the rest names[1]."""
    high = flat_grid(n)
    centre_x = np.asarray(high.vertices)[high.faces][:, :, 0].mean(axis=1)
    return high, np.where(centre_x < X_SPLIT, names[0], names[1])


def test_material_id_two_materials_split_along_a_line(tmp_path):
    high, names = split_high()
    path = write_obj(tmp_path / "high.obj", high.vertices, high.faces, materials=names)
    result = meshbake.bake(path, flat_grid(2), size=SIZE, samples=4, maps="material-id", padding=2)
    files = result.save(tmp_path, stem="id")
    img, info = read_png(files["material_id"])
    assert info["channels"] == 3
    colors = result.report["maps"]["material_id"]["colors"]
    assert set(colors) == {"steel", "rubber"} and colors["steel"] != colors["rubber"]
    rgb = np.round(img * 255).astype(int)
    hexes = np.array([[f"#{r:02x}{g_:02x}{b:02x}" for r, g_, b in row] for row in rgb])
    assert set(np.unique(hexes)) == set(colors.values())  # two flat colours, never a blend
    U, _ = texel_uv(SIZE, SIZE)
    steel = hexes == colors["steel"]
    assert steel[U < X_SPLIT - 1 / SIZE].all() and not steel[U > X_SPLIT + 1 / SIZE].any()
    # The same names in another asset (another order, another shape) get the same colours.
    other, names2 = split_high(21, names=("rubber", "steel"))
    path2 = write_obj(tmp_path / "other.obj", np.asarray(other.vertices) * [1, 1, 0], other.faces, materials=names2)
    again = meshbake.bake(path2, flat_grid(2), size=32, samples=1, maps="material-id", padding=0)
    assert again.report["maps"]["material_id"]["colors"] == colors


def test_material_id_majority_not_mean():
    from meshbake.maps.vote import majority

    texels, labels = majority(np.array([3, 3, 3, 5, 5, 7, 7]), np.array([2, 0, 2, 1, 4, 6, 6]))
    assert texels.tolist() == [3, 5, 7] and labels.tolist() == [2, 1, 6]  # 5: a tie goes to the smaller


def test_material_id_without_materials_is_one_material():
    result = meshbake.bake(flat_grid(3), flat_grid(2), size=16, samples=1, maps="material-id", padding=0)
    assert list(result.report["maps"]["material_id"]["colors"]) == ["default"]


def position_bake(high_field, fmt="png"):
    return meshbake.bake(high_field, flat_grid(2), size=SIZE, samples=1, maps=("position", "height"),
                         padding=2, format=fmt)


@pytest.fixture(scope="module")
def high_field():
    return heightfield_mesh(400)


@pytest.fixture(scope="module")
def position_png(high_field, tmp_path_factory):
    """(result, files) of the PNG position bake: two tests read it."""
    result = position_bake(high_field)
    return result, result.save(tmp_path_factory.mktemp("position"), stem="p")


def test_position_on_the_heightfield(position_png):
    result, files = position_png
    img, info = read_png(files["position"])
    assert info["bit_depth"] == 16 and info["channels"] == 3
    lo = np.array([float(x) for x in info["text"]["meshbake:position_min"].split(",")])
    hi = np.array([float(x) for x in info["text"]["meshbake:position_max"].split(",")])
    assert np.allclose(lo, result.report["maps"]["position"]["min"])
    U, V = texel_uv(SIZE, SIZE)
    truth = np.dstack([U, V, bumps(U, V)[0]])
    decoded = lo + img * (hi - lo)
    assert (np.abs(decoded - truth).max(axis=(0, 1)) <= 1e-4 * (hi - lo)).all()


def mean_curvature(x, y):
    """Mean curvature of z = h(x, y) (upward normal, convex positive) from h's closed-form derivatives."""
    kx, ky = 2 * np.pi * 1.0, 2 * np.pi * 1.5
    _, hx, hy = bumps(x, y)
    hxx = -AMP * kx * kx * np.sin(kx * x) * np.cos(ky * y)
    hyy = -AMP * ky * ky * np.sin(kx * x) * np.cos(ky * y)
    hxy = -AMP * kx * ky * np.cos(kx * x) * np.sin(ky * y)
    return -((1 + hy ** 2) * hxx - 2 * hx * hy * hxy + (1 + hx ** 2) * hyy) / (2 * (1 + hx ** 2 + hy ** 2) ** 1.5)


@pytest.mark.parametrize("authored", [True, False])
def test_curvature_on_the_heightfield(authored, tmp_path):
    high = heightfield_mesh(300)
    if not authored:  # the loader's own smooth normals
        high = trimesh.Trimesh(high.vertices, high.faces, process=False)
    result = meshbake.bake(high, flat_grid(2), size=SIZE, samples=4, maps="curvature", padding=2)
    files = result.save(tmp_path, stem="c")
    img, info = read_png(files["curvature"])
    K = float(info["text"]["meshbake:curvature_range"])
    assert info["bit_depth"] == 16 and K == result.report["maps"]["curvature"]["range"]
    U, V = texel_uv(SIZE, SIZE)
    truth = mean_curvature(U, V)
    kappa = (img - 0.5) * 2 * K  # as the PNG says; the top 1% is clipped at +-K
    inside = np.abs(truth) < 0.9 * K
    assert np.corrcoef(kappa[inside], truth[inside])[0, 1] >= 0.98
    assert np.abs(kappa - truth)[inside].mean() <= 0.03 * K
    assert np.abs(K - np.percentile(np.abs(truth), 99)) < 0.05 * K  # the default K is p99 of |kappa|


def test_curvature_of_a_sphere_and_a_given_range(tmp_path):
    R = 2.0
    low = smooth_sphere(2, radius=1.9)
    result = meshbake.bake(smooth_sphere(5, radius=R), low, size=SIZE, samples=1, maps="curvature",
                           padding=0, curvature_range=2.0)
    kappa = result.maps["curvature"][result.valid]
    assert np.abs(kappa * R - 1).max() <= 0.02
    assert result.report["maps"]["curvature"]["range"] == 2.0
    img, info = read_png(result.save(tmp_path, stem="s")["curvature"])
    assert np.allclose(img[result.valid], 0.5 + 0.5 * (1 / R) / 2.0, atol=1 / 65535)




def test_exr_equals_png_and_truth(high_field, position_png, tmp_path):
    pytest.importorskip("OpenEXR")
    from meshbake.io.exr import read_exr

    png = position_png[1]
    ex = position_bake(high_field, "exr").save(tmp_path / "exr", stem="a")
    assert ex["position"].suffix == ".exr" and ex["height"].suffix == ".exr"
    for name, key in (("height", "height"), ("position", "position")):
        img, info = read_png(png[name])
        lo = np.array([float(x) for x in info["text"][f"meshbake:{key}_min"].split(",")])
        hi = np.array([float(x) for x in info["text"][f"meshbake:{key}_max"].split(",")])
        values, _ = read_exr(ex[name])
        assert values.dtype == np.float32 and values.shape[:2] == (SIZE, SIZE)
        assert np.all(np.abs(values - (lo + img * (hi - lo))) <= 0.5 * (hi - lo) / 65535 + 1e-6)
    # Where the truth is exact: x, y of the hit at each texel centre on this plane.
    values, _ = read_exr(ex["position"])
    U, V = texel_uv(SIZE, SIZE)
    assert np.abs(values[..., 0] - U.astype(np.float32)).max() <= 4 * np.finfo(np.float32).eps
    assert np.abs(values[..., 1] - V.astype(np.float32)).max() <= 4 * np.finfo(np.float32).eps
    assert (tmp_path / "exr" / "a.glb").exists()


def test_exr_normal_map_is_unit_vectors_in_its_convention(tmp_path):
    pytest.importorskip("OpenEXR")
    from meshbake.io.exr import read_exr

    high = heightfield_mesh(100)
    files = meshbake.bake(high, flat_grid(2), size=32, samples=1, maps="normal", padding=0, format="exr",
                          normal_convention="directx").save(tmp_path, stem="n")
    n, _ = read_exr(files["normal"])
    U, V = texel_uv(32, 32)
    _, hx, hy = bumps(U, V)
    truth = np.dstack([-hx, hy, np.ones_like(U)])  # DirectX: green = -B = -y
    truth /= np.linalg.norm(truth, axis=-1, keepdims=True)
    assert np.abs(np.linalg.norm(n, axis=-1) - 1).max() < 1e-5
    assert np.degrees(np.arccos(np.clip((n * truth).sum(-1), -1, 1))).mean() < 0.5


# ------------------------------------------------------------------ bad input

def test_missing_texture_names_material_and_path(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl wood\nmap_Kd textures/wood.png\n")
    high = flat_grid(3)
    path = write_obj(tmp_path / "h.obj", high.vertices, high.faces, uv=np.asarray(high.visual.uv),
                     materials=["wood"] * len(high.faces), mtllib="m.mtl")
    with pytest.raises(InputError) as exc:
        meshbake.bake(path, flat_grid(2), size=16, maps="base-color")
    msg = str(exc.value)
    assert "wood" in msg and "textures/wood.png" in msg and "\n" not in msg
    meshbake.bake(path, flat_grid(2), size=16, maps="normal")  # a normal bake does not read it


def test_texture_that_is_not_an_image(tmp_path):
    from meshbake_cli.main import main

    (tmp_path / "wood.png").write_text("not an image")
    (tmp_path / "m.mtl").write_text("newmtl wood\nmap_Kd wood.png\n")
    high = flat_grid(3)
    path = write_obj(tmp_path / "h.obj", high.vertices, high.faces, uv=np.asarray(high.visual.uv),
                     materials=["wood"] * len(high.faces), mtllib="m.mtl")
    low = write_obj(tmp_path / "l.obj", flat_grid(2).vertices, flat_grid(2).faces,
                    uv=np.asarray(flat_grid(2).visual.uv))
    out = tmp_path / "out"
    assert main(["bake", str(path), str(low), "-o", str(out), "--size", "16", "--maps", "base-color", "-q"]) == 1
    assert not out.exists() or not any(out.iterdir())  # nothing half-written


def test_high_without_uvs_falls_back_with_a_warning(tmp_path):
    (tmp_path / "t.png").write_bytes(texture_png(8))
    (tmp_path / "m.mtl").write_text("newmtl wood\nKd 0.5 0.25 1\nmap_Kd t.png\n")
    high = flat_grid(3)
    path = write_obj(tmp_path / "h.obj", high.vertices, high.faces, materials=["wood"] * len(high.faces),
                     mtllib="m.mtl")
    result = meshbake.bake(path, flat_grid(2), size=16, samples=1, maps="base-color", padding=0)
    assert any("no UVs" in w for w in result.report["warnings"])
    assert "no UVs" in result.report["maps"]["base_color"]["fallback"]
    assert np.allclose(result.maps["base_color"][result.valid], [0.5, 0.25, 1.0, 1.0])  # the Kd


def test_gltf_missing_image_and_resources(tmp_path):
    import base64

    from meshbake.io.gltf_read import resources

    data = np.array([0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 1, 1, 1, 0, 0], np.float32).tobytes()  # xyz, then uv
    doc = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "material": 0}]}],
           "materials": [{"name": "skin", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
           "textures": [{"source": 0}], "images": [{"uri": "skin.png"}],
           "buffers": [{"uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode(),
                        "byteLength": 60}],
           "bufferViews": [{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 24}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                          "min": [0, 0, 0], "max": [1, 1, 0]},
                         {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"}]}
    path = tmp_path / "h.gltf"
    path.write_text(json.dumps(doc))
    assert resources(path) == [tmp_path / "skin.png"]
    low = flat_grid(2)
    with pytest.raises(InputError) as exc:
        meshbake.bake(path, low, size=16, maps="base-color")
    assert "skin" in str(exc.value) and "skin.png" in str(exc.value)
    meshbake.bake(path, low, size=16, maps="normal")  # a map that needs no texture does not read it
    doc["textures"] = [{"extensions": {"EXT_texture_webp": {"source": 0}}}]  # no image meshbake reads
    path.write_text(json.dumps(doc))
    meshbake.bake(path, low, size=16, maps="normal")
    with pytest.raises(InputError, match="skin.*no image meshbake can read"):
        meshbake.bake(path, low, size=16, maps="base-color")


def test_format_exr_without_the_extra(monkeypatch, tmp_path):
    import sys

    from meshbake_cli.main import main

    monkeypatch.setitem(sys.modules, "OpenEXR", None)  # import OpenEXR now raises ImportError
    with pytest.raises(MeshbakeError, match=r"pip install 'meshbake\[exr\]'"):
        meshbake.bake(flat_grid(3), flat_grid(2), size=16, maps="height", format="exr")
    low = write_obj(tmp_path / "l.obj", flat_grid(2).vertices, flat_grid(2).faces,
                    uv=np.asarray(flat_grid(2).visual.uv))
    out = tmp_path / "out"
    assert main(["bake", str(low), str(low), "-o", str(out), "--format", "exr", "-q"]) == 1
    assert not out.exists()


@pytest.mark.parametrize("value", [0, -1.0])
def test_curvature_range_must_be_positive(value):
    with pytest.raises(UsageError, match="curvature-range"):
        meshbake.bake(flat_grid(3), flat_grid(2), size=16, maps="curvature", curvature_range=value)


def test_batch_settings_know_the_new_names(tmp_path):
    from meshbake.batch.config import check_options

    opts = check_options({"maps": "base-color,material-id,position,curvature", "format": "exr",
                          "curvature-range": 2.5}, "meshbake.toml")
    assert opts["format"] == "exr" and opts["curvature_range"] == 2.5
    with pytest.raises(UsageError):
        check_options({"format": "tiff"}, "meshbake.toml")


def test_cli_bakes_the_transfer_maps(tmp_path):
    from meshbake_cli.main import main

    high, names = split_high(11)
    path = write_obj(tmp_path / "h_high.obj", high.vertices, high.faces, materials=names)
    low = write_obj(tmp_path / "h_low.obj", flat_grid(2).vertices, flat_grid(2).faces,
                    uv=np.asarray(flat_grid(2).visual.uv))
    out = tmp_path / "out"
    args = ["bake", str(path), str(low), "-o", str(out), "--size", "16", "--samples", "1", "-q",
            "--maps", "base-color,material-id,position,curvature"]
    assert main(args + ["--curvature-range", "0"]) == 2 and not out.exists()
    assert main(args + ["--curvature-range", "3"]) == 0
    report = json.loads((out / "h_report.json").read_text())
    assert report["maps"]["curvature"]["range"] == 3.0 and report["settings"]["format"] == "png"
    for suffix in ("_base_color.png", "_material_id.png", "_position.png", "_curvature.png"):
        assert (out / f"h{suffix}").exists()


def test_missing_material_library_warns_only_for_base_colour(tmp_path):
    high = flat_grid(3)
    path = write_obj(tmp_path / "h.obj", high.vertices, high.faces, materials=["a"] * len(high.faces),
                     mtllib="gone.mtl")
    normal = meshbake.bake(path, flat_grid(2), size=16, samples=1, maps="normal", padding=0)
    assert not any("gone.mtl" in w for w in normal.report["warnings"])
    colour = meshbake.bake(path, flat_grid(2), size=16, samples=1, maps="base-color", padding=0)
    assert any("gone.mtl" in w for w in colour.report["warnings"])


def test_batch_hash_follows_the_mtl_and_its_texture(textured_obj, tmp_path):
    import shutil

    from meshbake.batch.state import file_digest
    from meshbake.io.mtl import obj_resources

    folder = tmp_path / "copy"
    shutil.copytree(textured_obj.parent, folder)
    obj = folder / textured_obj.name
    assert obj_resources(obj) == [folder / "high.mtl", folder / "checker.png"]
    before = file_digest(obj)
    (folder / "checker.png").write_bytes(texture_png(16))
    assert file_digest(obj) != before
