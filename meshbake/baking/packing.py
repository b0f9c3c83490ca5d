"""Channel packing: the one packer of every packed texture a bake writes (ORM, Unity's mask map, a user's spec).

Contract
- ``--pack`` (``pack=``, also set by ``--preset``): ``orm`` -> ``{stem}_orm.png``
  (R occlusion, G roughness, B metallic: glTF, Unreal, Godot),
  ``unity-mask`` -> ``{stem}_mask.png`` (R metallic, G occlusion, B detail
  mask, A smoothness = 1 - roughness: Unity HDRP/URP), ``none``, or a
  channel spec such as ``r=ao,g=roughness,b=metallic,a=none`` ->
  ``{stem}_pack.png``. Channels r, g, b, a; sources in ``SOURCES``. A spec's
  texture has the channels up to its last source that is not ``none``
  (one: grey; two or three: RGB; four: RGBA); ``none`` and channels not
  named are 0. ``parse_pack(value)`` checks it (``UsageError``, one line: an
  unknown channel or source, a channel or source named twice, no source).
- ``occlusion``: what the GLB's occlusionTexture holds (the ao map, the
  high's occlusion texture, or their product per ``--occlusion``);
  ``ao`` / ``occlusion-texture``: that map alone; ``roughness`` /
  ``metallic``: the metallic-roughness map's G / B; ``smoothness``:
  1 - roughness; ``height``, ``thickness``, ``curvature``: their PNG's
  [0, 1] values; ``detail``: a detail mask (meshbake bakes none: 1).
- A source whose map the bake lacks is its neutral value (``SOURCES``:
  occlusion 1, metallic 0, roughness 1 (smoothness 0), detail mask 1,
  curvature and height 0.5, thickness 0); ``pack_warnings(settings)`` lists
  each such channel (one warning per channel, at bake time).
- ``plan(settings)`` -> [Pack(name, suffix, channels)]: the asked packing
  (``name`` "orm", "mask" or "pack"), plus the GLB's own ORM when
  metallic-roughness and an occlusion are baked (the glTF preset's output,
  whatever the preset: :mod:`meshbake.baking.output`).
- ``packed_textures(result) -> {name: (suffix, (H, W, C) float32 in [0, 1],
  srgb)}``: the arrays to write; ``suffix`` follows ``{stem}`` without the
  extension ("_orm"); packed textures are linear data (srgb False).
- ``packing_report(settings)``: the report's ``packing``: per texture its
  ``channels`` ({"r": source, ...}) and ``filled`` ({channel: neutral value}).
- Light at import (the option's check runs before numpy is loaded): numpy,
  the maps and :mod:`meshbake.baking.material` are imported in the functions.
"""

from __future__ import annotations

from collections import namedtuple

from meshbake.core.errors import UsageError

from .presets import PRESETS

CHANNELS = "rgba"
# source: (the maps it reads (any of), its neutral value, what it is)
SOURCES = {
    "occlusion": (("ao", "occlusion_texture"), 1.0, "occlusion"),
    "ao": (("ao",), 1.0, "ambient occlusion"),
    "occlusion-texture": (("occlusion_texture",), 1.0, "the high's occlusion texture"),
    "roughness": (("metallic_roughness",), 1.0, "roughness"),
    "metallic": (("metallic_roughness",), 0.0, "metallic"),
    "smoothness": (("metallic_roughness",), 0.0, "smoothness"),
    "detail": ((), 1.0, "detail mask"),
    "height": (("height",), 0.5, "height"),
    "thickness": (("thickness",), 0.0, "thickness"),
    "curvature": (("curvature",), 0.5, "curvature"),
    "none": ((), 0.0, "unused"),
}
NAMED = {"orm": ("orm", ("occlusion", "roughness", "metallic")),
         "unity-mask": ("mask", ("metallic", "occlusion", "detail", "smoothness"))}
CUSTOM = "pack"  # a channel spec's texture: {stem}_pack.png
Pack = namedtuple("Pack", "name suffix channels")


def parse_pack(value) -> str:
    """``orm``, ``unity-mask``, ``none`` or a channel spec -> its canonical spelling; UsageError otherwise."""
    if not isinstance(value, str) or not value.strip():
        raise UsageError(f"pack must be orm, unity-mask, none or a channel spec like r=ao,g=roughness,b=metallic, "
                         f"got {value!r}")
    text = value.strip().lower()
    if text in NAMED or text == "none":
        return text
    if "=" not in text:
        raise UsageError(f"pack: unknown packing {value!r} (choose orm, unity-mask, none or a channel spec like "
                         "r=ao,g=roughness,b=metallic)")
    return ",".join(f"{c}={s}" for c, s in zip(CHANNELS, _spec_channels(text, value)) if s != "none" or c == "r")


def _spec_channels(text: str, value: str) -> tuple:
    found = {}
    for item in (i.strip() for i in text.split(",")):
        channel, eq, source = (p.strip() for p in item.partition("="))
        if not eq or channel not in CHANNELS or not channel:
            raise UsageError(f"pack {value!r}: {item!r} is not CHANNEL=SOURCE with a channel r, g, b or a "
                             "(or give orm, unity-mask or none)")
        if channel in found:
            raise UsageError(f"pack {value!r}: channel {channel} is given twice")
        if source not in SOURCES:
            raise UsageError(f"pack {value!r}: unknown source {source!r} for {channel} (choose from "
                             f"{', '.join(SOURCES)})")
        if source != "none" and source in found.values():
            raise UsageError(f"pack {value!r}: {source} is packed twice")
        found[channel] = source
    sources = [found.get(c, "none") for c in CHANNELS]
    while sources and sources[-1] == "none":
        sources.pop()
    if not sources:
        raise UsageError(f"pack {value!r}: names no map (every channel is none)")
    return tuple(sources + ["none"] * (len(sources) == 2))


def pack_of(spec: str | None) -> Pack | None:
    """The Pack a checked ``pack`` value names (None for none / not set)."""
    if spec is None or spec == "none":
        return None
    if spec in NAMED:
        name, channels = NAMED[spec]
        return Pack(name, f"_{name}", channels)
    return Pack(CUSTOM, f"_{CUSTOM}", _spec_channels(spec, spec))


def plan(settings) -> list:
    from .material import orm_wanted

    asked = pack_of(settings.pack)
    out = [asked] if asked is not None else []
    if orm_wanted(settings.maps) and not any(p.name == "orm" for p in out):
        out.append(pack_of("orm"))  # the GLB's occlusion + metallic-roughness
    return out


def _present(source: str, maps) -> bool:
    wanted = SOURCES[source][0]
    return any(m in maps for m in wanted)


def _filled(pack: Pack, maps) -> dict:
    return {c: SOURCES[s][1] for c, s in zip(CHANNELS, pack.channels) if s != "none" and not _present(s, maps)}


def pack_warnings(settings) -> list:
    """One warning per channel of the asked packing whose map this bake does not make."""
    pack = pack_of(settings.pack)
    if pack is None:
        return []
    label = f"--pack {settings.pack}"
    if settings.preset is not None and settings.pack == PRESETS[settings.preset].get("pack"):
        label = f"--preset {settings.preset} ({settings.pack})"
    out = []
    for c, s in zip(CHANNELS, pack.channels):
        if s == "none" or _present(s, settings.maps):
            continue
        need = " or ".join(m.replace("_", "-") for m in SOURCES[s][0])
        why = f"needs --maps {need}, not baked" if need else "meshbake bakes none"
        out.append(f"{label}: {pack.name} channel {c.upper()} ({SOURCES[s][2]}) {why}: filled with "
                   f"{SOURCES[s][1]:g}")
    return out


def packing_report(settings) -> dict:
    return {p.name: {"channels": dict(zip(CHANNELS, p.channels)), "filled": _filled(p, settings.maps)}
            for p in plan(settings)}


def _channel(result, source: str):
    """(H, W) values of one source, or its neutral value (a float) when the bake lacks its map."""
    import numpy as np

    from meshbake.maps import MAPS

    from .material import occlusion_mode

    maps = result.maps
    if not _present(source, maps):
        return SOURCES[source][1]
    if source == "occlusion":
        return occlusion_values(maps, occlusion_mode(maps, result.settings.option("occlusion")))
    if source in ("roughness", "metallic", "smoothness"):
        mr = maps["metallic_roughness"]
        return mr[..., 2] if source == "metallic" else mr[..., 1] if source == "roughness" else 1.0 - mr[..., 1]
    name = SOURCES[source][0][0]
    return np.asarray(MAPS[name].image(result, maps[name], None)[0])


def occlusion_values(maps: dict, occlusion: str):
    """(H, W) occlusion of the chosen source ("baked" ao, "texture", or their product "multiply")."""
    if occlusion == "multiply":
        return maps["ao"] * maps["occlusion_texture"]
    return maps["ao"] if occlusion == "baked" else maps["occlusion_texture"]


def pack_image(result, pack: Pack):
    """(H, W, C) float32 in [0, 1] of one packing from ``result.maps``."""
    import numpy as np

    height, width = result.settings.size[1], result.settings.size[0]
    first = next(iter(result.maps.values()), None)
    if first is not None:
        height, width = first.shape[:2]
    out = np.empty((height, width, len(pack.channels)), dtype=np.float32)
    for i, source in enumerate(pack.channels):
        out[..., i] = _channel(result, source)
    return np.clip(out, 0.0, 1.0, out=out)


def packed_textures(result) -> dict:
    """{name: (suffix, (H, W, C) float32 array, srgb)} of every packed texture of this bake (see the contract)."""
    return {p.name: (p.suffix, pack_image(result, p), False) for p in plan(result.settings)}
