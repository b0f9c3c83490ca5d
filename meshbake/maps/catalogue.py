"""The maps a bake can make and their own options, as ``--help`` shows them: light to import.

Contract
- ``HELP``: {map name: one line} in the order ``--maps`` lists them; each
  name is a module of this package declaring ``MAP`` (collected into
  :data:`meshbake.maps.MAPS`, whose ``help`` and ``options`` come from here).
- ``OPTIONS``: {name: :class:`meshbake.core.options.Option`} of the options
  only some maps use, each naming its maps (``Option.maps``); they join the
  bake options in :data:`meshbake.baking.options.OPTIONS`.
  ``option_maps(name)``: the maps that use option ``name``.
- Imports only :mod:`meshbake.core.options`: the CLI builds ``--help`` from
  this module without loading numpy or the map modules.
"""

from __future__ import annotations

from meshbake.core.options import Option, collect

MAX_RAYS = 4096  # per texel, for the maps that cast rays of their own
DENOISE_MODES = ("auto", "on", "off")  # meshbake.baking.denoise

HELP = {
    "normal": "tangent-space normal map",
    "object_normal": "object-space normal map",
    "height": "height map, 16-bit, range in the PNG and report",
    "misses": "debug mask of chart texels whose rays all missed",
    "ao": "ambient occlusion, 1 = open",
    "bent_normal": "bent normals, tangent space",
    "thickness": "thickness, 16-bit, range in the PNG and report",
    "position": "object-space position, 16-bit RGB over its box (box in the PNG and report)",
    "curvature": "mean curvature, 16-bit, 0.5 = flat, range K in the PNG and report",
    "base_color": "the high's base colour (texture, vertex colours or material), 8-bit sRGB RGBA",
    "material_id": "one flat colour per material of the high, named in the report",
    "metallic_roughness": "the high's metallic-roughness (G roughness, B metallic, R 1), 8-bit linear",
    "emissive": "the high's emissive colour x factor x strength, 8-bit sRGB (float with --format exr)",
    "occlusion_texture": "the high's own occlusion texture (R, with its strength), 8-bit, 1 = open",
}

OPTIONS = collect(
    Option("ao_rays", int, None, "rays per texel for ao and bent-normal (from 40, 12 of them first: a texel "
           "with nothing in sight of those nor of its neighbours' stops there)", lo=1, hi=MAX_RAYS,
           maps=("ao", "bent_normal"), metavar="N",
           default_help="160 with the denoiser (meshbake[denoise]) installed, else 128"),
    Option("ao_distance", float, None, "how far an occluder counts for ao and bent-normal", positive=True,
           maps=("ao", "bent_normal"), metavar="D", default_help="unlimited"),
    Option("thickness_rays", int, 64, "rays per texel for thickness", lo=1, hi=MAX_RAYS,
           maps=("thickness",), metavar="N"),
    Option("denoise", str, "auto", "denoise ao, bent-normal and thickness with Open Image Denoise "
           "(meshbake[denoise]), each UV chart on its own: auto = ao and thickness cast with fewer than 256 rays "
           "per texel when the extra is installed, on = always (bent-normal too) (an error without the extra), off", choices=DENOISE_MODES,
           maps=("ao", "bent_normal", "thickness")),
    Option("thickness_distance", float, None, "longest distance thickness measures", positive=True,
           maps=("thickness",), metavar="D", default_help="the high's bounding-box diagonal"),
    Option("curvature_range", float, None, "the curvature written as white (and minus it as black), "
           "1/object units", positive=True, maps=("curvature",), metavar="K",
           default_help="the 99th percentile of |curvature|"),
    Option("occlusion", str, "multiply", "with ao and occlusion-texture both baked, the GLB's occlusion: the baked "
           "ao (baked), the high's texture (texture) or their product (multiply)",
           choices=("baked", "texture", "multiply"), maps=("occlusion_texture",)),
)
assert all(set(o.maps) <= set(HELP) for o in OPTIONS.values())


def option_maps(name: str) -> tuple:
    """Names of the maps that use option ``name``."""
    return OPTIONS[name].maps


def map_options(map_name: str) -> tuple:
    """The options map ``map_name`` uses."""
    return tuple(o for o in OPTIONS.values() if map_name in o.maps)
