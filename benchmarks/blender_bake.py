"""Blender's side of bench_scale.py: run with a Python that has ``bpy`` (not a project dependency).

    /work/venvs/bpy/bin/python benchmarks/blender_bake.py HIGH.obj LOW.obj 4096 1

Imports both OBJs, unwraps the low (Smart UV Project), bakes a tangent-space normal map with
Cycles on the CPU (selected to active), saves the PNG, and prints the import and bake times
and the whole process time as JSON.
"""

import json
import sys
import time

START = time.perf_counter()

import bpy  # noqa: E402


def main():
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
    mat = bpy.data.materials.new("bake")
    mat.use_nodes = True
    node = mat.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    mat.node_tree.nodes.active = node
    low.data.materials.clear()
    low.data.materials.append(mat)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.render.bake.use_selected_to_active = True
    scene.render.bake.cage_extrusion = 0.05
    scene.render.bake.margin = 16
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in (high, low))
    bpy.context.view_layer.objects.active = low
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


main()
