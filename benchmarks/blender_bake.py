"""Blender's side of the side-by-side benchmarks: run with a Python that has ``bpy`` (not a project dependency).

    PY benchmarks/blender_bake.py HIGH.obj LOW.obj 4096 1      (bench_scale.py: unwrap + normal bake)
    PY benchmarks/blender_bake.py --job JOB.json              (bench_hard_surface.py, bench_blender_ao.py)

The first form imports both OBJs, unwraps the low (Smart UV Project), bakes a tangent-space normal map with
Cycles on the CPU (selected to active), saves the PNG and prints the import and bake times as JSON.

A job (JSON) bakes the low's own UVs (OBJs imported with identity axes, +Z up as written, custom split normals
as the files give them), Cycles on the CPU, ``samples`` per pixel, into ``size``² images:

    {"high": PATH, "low": PATH, "size": 1024, "samples": 4, "margin": 0,
     "selected_to_active": true, "cage": false, "extrusion": 0.15, "max_ray_distance": 0.0,
     "ao_distance": 0.0, "hide_low_from_rays": true,
     "passes": [{"type": "NORMAL", "space": "TANGENT", "png": PATH, "npy": PATH},
                {"type": "POSITION", "npy": PATH}, {"type": "AO", "npy": PATH}]}

``cage``: Blender's "Cage" with no cage object, i.e. the low inflated by ``extrusion`` along its averaged
vertex normals (Blender builds that copy itself), rays cast from it toward the low; without, rays start
``extrusion`` out along the low's (split) normals and travel back at most ``max_ray_distance`` (0 = no limit).
``POSITION`` bakes the high's hit position (an emission of 0.25 * P + 0.5 on the high, baked selected to
active): the height above the low, and the footprint of details, come from it. Images are 32-bit float,
colour space Non-Color, cleared to alpha 0 (alpha stays 0 where Blender baked nothing: with ``margin`` 0, the
misses); ``png`` writes a 16-bit PNG, ``npy`` the float RGBA with row 0 at the top (Blender's row 0 is the
bottom). Prints the times as JSON.
"""

import json
import sys
import time

START = time.perf_counter()

import bpy  # noqa: E402

IMPORTED = time.perf_counter()


def legacy():
    high_path, low_path, size, samples = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    t0 = time.perf_counter()
    bpy.ops.wm.obj_import(filepath=high_path)
    high = bpy.context.selected_objects[0]
    t1 = time.perf_counter()
    bpy.ops.wm.obj_import(filepath=low_path)
    low = bpy.context.selected_objects[0]
    bpy.context.view_layer.objects.active = low
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.uv.smart_project()
    bpy.ops.object.mode_set(mode="OBJECT")
    image = bpy.data.images.new("bake", size, size)
    target_material(low, image)
    scene = bpy.context.scene
    cycles(scene, samples)
    scene.render.bake.use_selected_to_active = True
    scene.render.bake.cage_extrusion = 0.05
    scene.render.bake.margin = 16
    select(high, low)
    t2 = time.perf_counter()
    bpy.ops.object.bake(type="NORMAL")
    t3 = time.perf_counter()
    image.filepath_raw = "/tmp/blender_bake_normal.png"
    image.file_format = "PNG"
    image.save()
    t4 = time.perf_counter()
    print(json.dumps({"blender": bpy.app.version_string, "size": size, "samples": samples,
                      "import_high_s": round(t1 - t0, 2), "bake_s": round(t3 - t2, 2), "save_s": round(t4 - t3, 2),
                      "whole_process_s": round(t4 - START, 2)}))


def cycles(scene, samples):
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False


def select(high, low):
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in (high, low))
    bpy.context.view_layer.objects.active = low


def target_material(low, image):
    mat = bpy.data.materials.new("bake_target")
    mat.use_nodes = True
    node = mat.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    mat.node_tree.nodes.active = node
    low.data.materials.clear()
    low.data.materials.append(mat)
    return node


def position_material():
    """Emission 0.25 * P + 0.5 (world position; the objects sit at the origin): baked selected to active, the
    high's hit position, in range for any |P| < 2."""
    mat = bpy.data.materials.new("position")
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    geo = nodes.new("ShaderNodeNewGeometry")
    scale = nodes.new("ShaderNodeVectorMath")
    scale.operation = "MULTIPLY_ADD"
    scale.inputs[1].default_value = (0.25, 0.25, 0.25)
    scale.inputs[2].default_value = (0.5, 0.5, 0.5)
    emit = nodes.new("ShaderNodeEmission")
    emit.inputs["Strength"].default_value = 1.0
    out = nodes.new("ShaderNodeOutputMaterial")
    links.new(geo.outputs["Position"], scale.inputs[0])
    links.new(scale.outputs["Vector"], emit.inputs["Color"])
    links.new(emit.outputs["Emission"], out.inputs["Surface"])
    return mat


def import_obj(path):
    bpy.ops.wm.obj_import(filepath=path, forward_axis="Y", up_axis="Z")  # identity: the file's own axes
    return bpy.context.selected_objects[0]


def save(image, spec, size):
    import numpy as np

    if spec.get("png"):
        scene = bpy.context.scene
        settings = scene.render.image_settings
        settings.file_format = "PNG"
        settings.color_mode = "RGB"
        settings.color_depth = "16"
        image.filepath_raw = spec["png"]
        image.file_format = "PNG"
        image.save_render(spec["png"], scene=scene)
    if spec.get("npy"):
        pixels = np.empty(size * size * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        np.save(spec["npy"], pixels.reshape(size, size, 4)[::-1])


def job(path):
    with open(path) as fh:
        spec = json.load(fh)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    times = {"start_s": round(IMPORTED - START, 2)}
    t0 = time.perf_counter()
    high = import_obj(spec["high"]) if spec.get("high") else None
    low = import_obj(spec["low"])
    times["import_s"] = round(time.perf_counter() - t0, 2)
    size, scene = spec["size"], bpy.context.scene
    cycles(scene, spec["samples"])
    if spec.get("threads"):
        scene.render.threads_mode = "FIXED"
        scene.render.threads = spec["threads"]
    world = bpy.data.worlds.new("world")
    scene.world = world
    world.light_settings.distance = spec.get("ao_distance") or 1e6  # the AO bake's reach; 0 here = no limit
    bake = scene.render.bake
    bake.use_selected_to_active = bool(spec.get("selected_to_active", True)) and high is not None
    bake.use_cage = bool(spec.get("cage", False))
    bake.cage_extrusion = spec.get("extrusion", 0.0)
    bake.max_ray_distance = spec.get("max_ray_distance", 0.0)
    bake.margin = spec.get("margin", 0)
    bake.target = "IMAGE_TEXTURES"
    if high is not None and spec.get("hide_low_from_rays", True):  # the low is no occluder of the high's AO
        for attr in ("visible_diffuse", "visible_glossy", "visible_transmission", "visible_volume_scatter",
                     "visible_shadow"):
            setattr(low, attr, False)
    high_materials = list(high.data.materials) if high is not None else []
    for p in spec["passes"]:
        image = bpy.data.images.new(p["type"], size, size, alpha=True, float_buffer=True)
        image.colorspace_settings.name = "Non-Color"
        image.generated_color = (0.0, 0.0, 0.0, 0.0)
        target_material(low, image)
        kind = p["type"]
        if high is not None:
            high.data.materials.clear()
            if kind == "POSITION":
                high.data.materials.append(position_material())
            else:
                for m in high_materials:
                    high.data.materials.append(m)
        if high is not None:
            select(high, low)
        else:
            select(low, low)
        t = time.perf_counter()
        if kind == "NORMAL":
            bake.normal_space = p.get("space", "TANGENT")
            bpy.ops.object.bake(type="NORMAL", normal_space=bake.normal_space,
                                use_selected_to_active=bake.use_selected_to_active, use_cage=bake.use_cage,
                                cage_extrusion=bake.cage_extrusion, max_ray_distance=bake.max_ray_distance,
                                margin=bake.margin)
        elif kind == "POSITION":
            bpy.ops.object.bake(type="EMIT", use_selected_to_active=True, use_cage=bake.use_cage,
                                cage_extrusion=bake.cage_extrusion, max_ray_distance=bake.max_ray_distance,
                                margin=bake.margin)
        elif kind == "AO":
            bpy.ops.object.bake(type="AO", use_selected_to_active=bake.use_selected_to_active,
                                use_cage=bake.use_cage, cage_extrusion=bake.cage_extrusion,
                                max_ray_distance=bake.max_ray_distance, margin=bake.margin)
        else:
            raise SystemExit(f"unknown pass {kind}")
        times[f"bake_{kind.lower()}_{p.get('space', '').lower()}".rstrip("_") + "_s"] = round(time.perf_counter() - t, 2)
        t = time.perf_counter()
        save(image, p, size)
        times.setdefault("save_s", 0.0)
        times["save_s"] = round(times["save_s"] + time.perf_counter() - t, 2)
    times["in_process_s"] = round(time.perf_counter() - START, 2)
    print(json.dumps({"blender": bpy.app.version_string, "size": size, "samples": spec["samples"], **times}))


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--job":
        job(sys.argv[2])
    else:
        legacy()
