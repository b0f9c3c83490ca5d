"""The baked low's glTF material: which maps fill which slot, and what it takes from the high's material.

Contract
- ``material_entry(settings, high_mesh)`` -> the report's ``material``:
  ``source`` (the high's material the GLB takes ``alphaMode`` / ``alphaCutoff``
  / ``doubleSided`` from: the one covering most of the high's area; the
  first listed on a tie), ``materials`` (how many the high has),
  ``alpha_mode``, ``alpha_cutoff`` (MASK only), ``double_sided``,
  ``occlusion`` (what the GLB's occlusionTexture holds: "baked" = the ao
  map, "texture" = the high's occlusion-texture map, "multiply" = their
  product (``--occlusion``, used only when both are baked), None = no
  occlusion) and ``orm`` (the ORM file's name when occlusion and
  metallic-roughness are both baked, else None).
- ``orm_wanted(maps)``: whether a bake of these maps writes ``{stem}_orm.png``.
- The ORM itself (R occlusion, G roughness, B metallic, 8-bit linear) is
  packed by :mod:`meshbake.baking.packing`, the one packer.
"""

from __future__ import annotations

import numpy as np

ORM_SUFFIX = "_orm.png"


def occlusion_mode(maps, choice: str) -> str | None:
    ao, texture = "ao" in maps, "occlusion_texture" in maps
    if ao and texture:
        return choice
    return "baked" if ao else "texture" if texture else None


def orm_wanted(maps) -> bool:
    return "metallic_roughness" in maps and ("ao" in maps or "occlusion_texture" in maps)


def material_entry(settings, high_mesh, stem: str | None = None) -> dict:
    from meshbake.io.surface import surface_of

    surface = surface_of(high_mesh)
    if len(surface.materials) == 1:  # the common case: no need for the high's face areas
        m = surface.materials[0]
    else:
        area = np.bincount(surface.face_material, weights=np.asarray(high_mesh.area_faces, dtype=np.float64),
                           minlength=len(surface.materials))
        m = surface.materials[int(np.argmax(area))]
    entry = {"source": m.name, "materials": len(surface.materials), "alpha_mode": m.alpha_mode,
             "double_sided": bool(m.double_sided),
             "occlusion": occlusion_mode(settings.maps, settings.option("occlusion")), "orm": None}
    if m.alpha_mode == "MASK":
        entry["alpha_cutoff"] = float(m.alpha_cutoff)
    return entry


def glb_material(entry: dict | None) -> dict:
    """The glTF material properties the GLB takes from the high's (alphaMode, alphaCutoff, doubleSided)."""
    if not entry:
        return {}
    out = {}
    if entry["alpha_mode"] != "OPAQUE":
        out["alphaMode"] = entry["alpha_mode"]
    if entry["alpha_mode"] == "MASK" and entry.get("alpha_cutoff", 0.5) != 0.5:
        out["alphaCutoff"] = entry["alpha_cutoff"]
    if entry["double_sided"]:
        out["doubleSided"] = True
    return out
