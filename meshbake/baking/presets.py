"""Engine presets: what ``--preset gltf|unreal|unity|godot|blender`` sets, one registry entry per engine.

Contract
- ``PRESETS``: {name: {option: value}}, the bake options a preset sets
  (like trimesh's loaders dict: adding an engine = one entry). Every preset
  sets ``normal_convention`` (Unreal: directx, green down; the others
  opengl), ``tangents`` (mikktspace for all five) and ``pack`` (the packed
  texture the engine reads: ``orm`` -> ``{stem}_orm.png`` for glTF, Unreal
  and Godot, ``unity-mask`` -> ``{stem}_mask.png`` for Unity, ``none`` for
  Blender, whose Principled BSDF takes one map per input). The packings
  themselves are :mod:`meshbake.baking.packing`'s.
- ``PRESET_OPTIONS``: the options some preset sets. Each is "not given" when
  None: the CLI leaves them unset (None) when absent, so an option given
  explicitly, even at its default value, wins over the preset
  (:class:`meshbake.baking.settings.BakeSettings`).
- ``apply_preset(name, given) -> {option: value}``: what the preset sets
  among the options not in ``given``.
- ``preset_report(name, values)``: the report's ``preset``: ``name``,
  ``set`` (each preset option whose value in the bake is the preset's) and
  ``overridden`` (the preset's options given another value explicitly).
- ``DOCS``: {name: [(what, url)]}, the engine documentation each preset
  follows (docs/conventions.md cites them).
- Light: plain data, no imports (``baking.options`` reads it for ``--help``).
"""

from __future__ import annotations

PRESETS = {
    "gltf": {"normal_convention": "opengl", "tangents": "mikktspace", "pack": "orm"},
    "unreal": {"normal_convention": "directx", "tangents": "mikktspace", "pack": "orm"},
    "unity": {"normal_convention": "opengl", "tangents": "mikktspace", "pack": "unity-mask"},
    "godot": {"normal_convention": "opengl", "tangents": "mikktspace", "pack": "orm"},
    "blender": {"normal_convention": "opengl", "tangents": "mikktspace", "pack": "none"},
}

PRESET_OPTIONS = tuple(dict.fromkeys(k for p in PRESETS.values() for k in p))

DOCS = {
    "gltf": [("glTF 2.0: metallicRoughnessTexture G roughness, B metallic; occlusionTexture R; normal maps "
              "+Y up (OpenGL)", "https://registry.khronos.org/glTF/specs/2.0/glTF-2.0.html#metallic-roughness-material")],
    "unreal": [("glTF importer packing Occlusion (R), Roughness (G), Metallic (B)",
                "https://dev.epicgames.com/documentation/en-us/unreal-engine/API/Plugins/GLTFCore/FMaterial/"
                "EPackingFlags"),
               ("normal maps: Unreal's are DirectX (green down); Interchange flips the green channel of others",
                "https://dev.epicgames.com/documentation/unreal-engine/API/Plugins/InterchangePipelines/"
                "UInterchangeGenericTexturePipeli-/bFlipNormalMapGr-?application_version=5.5")],
    "unity": [("HDRP mask map: R metallic, G ambient occlusion, B detail mask, A smoothness (linear)",
               "https://docs.unity3d.com/Packages/com.unity.render-pipelines.high-definition%4013.1/manual/"
               "Mask-Map-and-Detail-Map.html"),
              ("URP Lit channel-packed texture: R metallic, G occlusion, A smoothness",
               "https://docs.unity.com/en-us/engine/6000.6/manual/materials-and-shaders/built-in/"
               "shaders-in-universalrp/channel-packed-texture"),
              ("normal maps: OpenGL style (flipGreenChannel converts others)",
               "https://docs.unity3d.com/ScriptReference/TextureImporter-flipGreenChannel.html")],
    "godot": [("ORMMaterial3D: one ORM texture, ambient occlusion, roughness and metallic",
               "https://docs.godotengine.org/en/stable/classes/class_ormmaterial3d.html"),
              ("StandardMaterial3D and ORMMaterial3D (ORM channels R AO, G roughness, B metallic; OpenGL normal "
               "maps)", "https://docs.godotengine.org/en/stable/tutorials/3d/standard_material_3d.html")],
    "blender": [("Normal Map node: OpenGL convention by default (green up)",
                 "https://docs.blender.org/manual/en/latest/render/shader_nodes/displacement/normal_map.html")],
}


def apply_preset(name: str | None, given) -> dict:
    """{option: value} the preset sets among the options not in ``given`` ({} without a preset)."""
    if name is None:
        return {}
    return {k: v for k, v in PRESETS[name].items() if k not in given}


def preset_report(name: str | None, values: dict) -> dict | None:
    if name is None:
        return None
    own = PRESETS[name]
    return {"name": name, "set": {k: v for k, v in own.items() if values[k] == v},
            "overridden": {k: values[k] for k, v in own.items() if values[k] != v}}
