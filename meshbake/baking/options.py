"""Every option of a bake, declared once: the table the library, meshbake.toml, the CLI and the report read.

Contract
- ``OPTIONS``: {name: :class:`meshbake.core.options.Option`}: the bake
  options below, then the maps' own options
  (:data:`meshbake.maps.catalogue.OPTIONS`), in ``--help`` order. From it:
  ``meshbake.bake``'s keywords and their checks
  (:func:`meshbake.baking.settings.make_settings`), the report's ``settings``
  (``BakeSettings.as_dict``), the ``meshbake.toml`` keys and their types
  (:mod:`meshbake.batch.config`), the flags of ``meshbake bake`` and
  ``meshbake batch`` and their ``--help`` (``meshbake_cli.bake_cmd``).
  Adding an option = one ``Option`` here (or in the catalogue, for a map's).
- The choices of the modes the baking package implements (``MATCH_MODES``,
  ``OCCLUDER_MODES``, ``REPROJECT_MODES``, ``FORMATS``) are declared here; the mesh modes come
  from :mod:`meshbake.mesh.modes`.
- ``options_doc()``: the options as the ``bake`` docstring lists them,
  ``options_markdown()`` as a table for the reference page;
  ``normalise_maps(maps)``: the check of ``maps`` (a comma string or a list,
  either spelling -> registry names).
- Light: imports only core, :mod:`meshbake.mesh.modes` and the maps'
  catalogue at import time (the CLI builds ``--help`` from it).
"""

from __future__ import annotations

from meshbake.core.errors import UsageError
from meshbake.core.options import Option, collect
from meshbake.maps.catalogue import HELP as MAP_HELP
from meshbake.maps.catalogue import OPTIONS as MAP_OPTIONS
from meshbake.maps.catalogue import map_options
from meshbake.mesh.modes import CONVENTIONS, RAY_NORMAL_MODES, TANGENT_METHODS, UDIM_MODES, UNWRAP_MODES, VALID_SAMPLES

from .presets import PRESETS

MATCH_MODES = ("auto", "by-name", "off", "fallback-all")  # bake groups (meshbake.baking.groups)
REPROJECT_MODES = ("auto", "off")  # low faces that are high faces (meshbake.baking.coincident)
OCCLUDER_MODES = ("all", "group")  # what ao/thickness rays meet
HIGH_NORMAL_TEXTURE_MODES = ("use", "ignore")  # meshbake.maps.shading
FORMATS = ("png", "exr")  # "exr": float maps as 32-bit OpenEXR (meshbake.io.exr)
REPORT_MODES = ("json", "html")  # html: also OUT/index.html (meshbake.report)
MAX_PADDING = 1024
MAX_THREADS = 256
MAX_UNWRAP_TIMEOUT = 86400.0


def _parse_pack(value):
    from .packing import parse_pack

    return parse_pack(value)


def _parse_size(value):
    from meshbake.core.validate import parse_size

    return parse_size(value)


COMPRESS_MODES = ("none", "bc")  # "bc": DDS files beside the PNGs (meshbake.baking.compressed)


def _parse_padding(value):
    """An int 0..MAX_PADDING (texels), or "fill": every empty texel takes its nearest chart's value."""
    from meshbake.core import validate

    if isinstance(value, str):
        if value.strip().lower() == "fill":
            return "fill"
        try:
            value = int(value.strip())
        except ValueError:
            raise UsageError(f"padding must be a number of texels (0 to {MAX_PADDING}) or fill, got {value!r}") from None
    return validate.integer("padding", value, 0, MAX_PADDING)


def padding_texels(padding) -> int | None:
    """The padding's reach in texels: None = unlimited (fill)."""
    return None if padding == "fill" else padding


SKEW_MODES = ("auto", "off")  # or the path of a grey PNG (meshbake.baking.skew)


def _parse_skew(value):
    if not isinstance(value, str) or not value.strip():
        raise UsageError(f"skew must be auto, off or the path of a grey PNG, got {value!r}")
    if value in SKEW_MODES or value.lower().endswith(".png"):
        return value
    raise UsageError(f"skew must be auto, off or the path of a grey .png (0 = face normal, 1 = averaged), "
                     f"got {value!r}")


def normalise_maps(maps) -> tuple:
    """A comma string or list of map names, either spelling -> registry names, each once."""
    from meshbake.maps import MAPS  # the map modules (numpy): only when checking

    if isinstance(maps, str):
        maps = [m for m in maps.split(",") if m.strip()]
    if not isinstance(maps, (list, tuple)) or not all(isinstance(m, str) for m in maps):
        raise UsageError(f"maps must be a comma list or a list of map names, got {maps!r}")
    out = []
    for m in maps:
        key = m.strip().replace("-", "_")
        if key not in MAPS:
            raise UsageError(f"unknown map {m!r} (choose from {', '.join(s.cli_name for s in MAPS.values())})")
        if key not in out:
            out.append(key)
    if not out:
        raise UsageError("no maps asked for")
    return tuple(out)


def _map_line(name: str) -> str:
    flags = ", ".join(o.flag for o in map_options(name))
    return f"{name.replace('_', '-')} ({MAP_HELP[name]}{'; ' + flags if flags else ''})"


BAKE_OPTIONS = collect(
    Option("size", int, 1024, "map size: N or WxH", parse=_parse_size, cli_type=str, metavar="N|WxH",
           accepts=(int, str, list), accepts_help='an integer, "WxH" or [W, H]'),
    Option("samples", int, 4, "stratified samples per texel, averaged; 1 = the texel centre", choices=VALID_SAMPLES),
    Option("maps", str, ("normal", "object_normal"), "comma list of: " + "; ".join(map(_map_line, MAP_HELP)),
           parse=normalise_maps, metavar="LIST", default_help="normal,object-normal", accepts=(list, str),
           accepts_help="a list or a comma string"),
    Option("preset", str, None, "engine preset: sets --normal-convention (unreal: directx, the others opengl), "
           "--tangents mikktspace and --pack (gltf, unreal, godot: orm; unity: unity-mask; blender: none); an option "
           "given explicitly wins; the GLB stays glTF's (OpenGL normals, ORM) whatever the preset",
           choices=tuple(PRESETS), default_help="none: each option's own default"),
    Option("ray_distance", float, None, "rays start D outside the low along its normal and run 2D inward",
           positive=True, metavar="D", default_help="auto, from how far apart the meshes are", exclusive="rays"),
    Option("padding", int, 16, f"texels of edge padding around charts (0 to {MAX_PADDING}), or fill: every empty "
           "texel takes its nearest chart's value, so no mip level mixes background into a chart",
           parse=_parse_padding, cli_type=str, metavar="N|fill", accepts=(int, str),
           accepts_help='an integer or "fill"'),
    Option("normal_convention", str, "opengl", "green = +bitangent (opengl) or -bitangent (directx)",
           choices=CONVENTIONS, default_help="opengl, or the --preset's"),
    Option("pack", str, None, "packed texture: orm ({stem}_orm.png: R occlusion, G roughness, B metallic), "
           "unity-mask ({stem}_mask.png: R metallic, G occlusion, B detail mask, A smoothness = 1 - roughness), "
           "none, or a channel spec such as r=ao,g=roughness,b=metallic,a=none ({stem}_pack.png; sources ao, "
           "occlusion, occlusion-texture, roughness, metallic, smoothness, detail, height, thickness, curvature, "
           "none); a channel whose map is not baked takes its neutral value (occlusion 1, metallic 0, roughness 1, "
           "detail 1) with a warning", parse=_parse_pack, metavar="orm|unity-mask|none|SPEC",
           default_help="the --preset's, else none (the GLB's {stem}_orm.png is still written when "
           "metallic-roughness and an occlusion are baked)"),
    Option("bit_depth", int, 8, "bit depth of the normal, object-normal, bent-normal and ao PNGs", choices=(8, 16)),
    Option("unwrap", str, "auto", "UV-unwrap LOW with xatlas: auto (when it has no UVs), always, never",
           choices=UNWRAP_MODES),
    Option("ray_normals", str, "averaged", "ray directions: the normals averaged over vertices sharing a "
           "position (averaged) or the mesh's own (mesh)", choices=RAY_NORMAL_MODES),
    Option("skew", str, "auto", "skew correction: rays leave along the low's face normal and bend to the averaged "
           "normal only within one ray distance of a hard edge (auto: on a low with hard edges, i.e. split normals "
           "at shared positions; a smooth low bakes as with off), off, or MAP.png: a grey map in the low's UVs at "
           "the map size, 0 = face normal, 1 = averaged. Not with a cage", parse=_parse_skew,
           metavar="auto|off|MAP.png"),
    Option("tangents", str, "mikktspace", "tangent frames the map is encoded in: mikktspace (what Blender, Unity "
           "and Unreal recompute), lengyel (meshbake's own, for viewers that read the GLB TANGENT) or file (a glTF "
           "low's own TANGENT, kept in the GLB)", choices=TANGENT_METHODS,
           default_help="mikktspace, or the --preset's"),
    Option("high_normal_texture", str, "use", "the high's normal texture (glTF normalTexture, MTL norm/map_Bump): "
           "use perturbs the high's normal with it for normal, object-normal and bent-normal; ignore bakes the "
           "geometry alone", choices=HIGH_NORMAL_TEXTURE_MODES, maps=("normal", "object_normal", "bent_normal")),
    Option("reproject", str, "auto", "low faces that are the high's own triangles (a re-unwrap, a repacked "
           "atlas: same corners, same winding) take their hit from that triangle, no ray cast (auto), or rays "
           "everywhere (off)", choices=REPROJECT_MODES),
    Option("keep_backfaces", bool, False, "accept hits on back faces of HIGH"),
    Option("threads", int, None, "threads", lo=1, hi=MAX_THREADS, metavar="N", default_help="all cores",
           in_key=False),
    Option("unwrap_timeout", float, 300.0, "seconds xatlas may take to unwrap LOW before the bake fails",
           positive=True, hi=MAX_UNWRAP_TIMEOUT, metavar="S", in_key=False),
    Option("match", str, "auto", "bake groups: a low part's rays hit only the high parts of its name, suffixes "
           "_low/_high/_lp/_hp removed (by-name; fallback-all bakes unmatched parts against the whole high); "
           "auto = by-name when the names of both sides match", choices=MATCH_MODES),
    Option("ao_occluders", str, "all", "what ao and thickness rays meet: the whole high (all) or the sample's "
           "bake group (group)", choices=OCCLUDER_MODES),
    Option("udim", str, "auto", "UDIM tiles: one map set per tile the UVs touch, {stem}_normal.1001.png ... "
           "auto: when UVs are laid out as tiles (not glTF, each chart in one tile, no overlap once wrapped), "
           "else one map, UVs wrapped; on: whenever UVs leave [0, 1]; off bakes [0, 1] only", choices=UDIM_MODES),
    Option("format", str, "png", "png, or exr: float maps as 32-bit OpenEXR with raw values (needs meshbake[exr])",
           choices=FORMATS),
    Option("report", str, "json", "json writes {stem}_report.json only; html also writes OUT/index.html, a static "
           "page opened from the file system (no server, offline): the maps, the report's and QA figures and a "
           "3D view of the low with its maps beside the high (three.js, vendored); in a batch, one page for all "
           "assets (written by the command line, or meshbake.report(OUT))", choices=REPORT_MODES, in_key=False),
    Option("compress", str, "none", "bc: also write block-compressed DDS files with full mip chains (DX10 headers): "
           "BC5 for the tangent-space normal map (RG; the engine rebuilds Z), BC7 sRGB for base colour and emissive, "
           "BC7 for the ORM, BC4 for one-channel maps, named like the PNGs ({stem}_normal.dds); needs "
           "meshbake[compress]", choices=COMPRESS_MODES),
    Option("toksvig", bool, False, "with --compress bc: the ORM's roughness mips (G) widened by the normal "
           "variance each normal-map level averages away (Toksvig's factor), so specular stays right at a distance"),
    Option("qa", bool, False, "write {stem}_qa.png, a one-page bake QA sheet: each map, the misses, near-limit hits "
           "(within 10% of either end of the ray), skew, texel density and a rendered error heat map of the low with "
           "its maps against the high from 6 views (needs the preview extra and OpenGL; skipped with a note without); "
           "the report's qa figures come with it (and always in a batch)"),
)

OPTIONS = {**BAKE_OPTIONS, **MAP_OPTIONS}
assert len(OPTIONS) == len(BAKE_OPTIONS) + len(MAP_OPTIONS), "a map option has a bake option's name"


def options_markdown() -> str:
    """The options as a Markdown table (flag, what it does and its default), for the reference page."""
    rows = [f"| `{o.flag}` | {o.describe().replace('|', chr(92) + '|')} |" for o in OPTIONS.values()]
    return "\n".join(["| option | what it does |", "|---|---|", *rows])


def options_doc() -> str:
    """One line per option, as ``bake``'s docstring lists them."""
    return "\n".join(f"    {o.name}: {o.describe()}" for o in OPTIONS.values())
