"""What a high carries besides its shape: vertex colours, materials per face, textures.

Contract
- ``Material(name, color, texture_source=None, wrap=("repeat", "repeat"), texcoord=0, uv_matrix=None)``:
  ``color`` (4,) linear RGBA factor (glTF ``baseColorFactor``, MTL ``Kd`` and
  ``d``); ``texture_source`` a :class:`Texture` or None; ``wrap`` the
  sampler's (s, t) modes: "repeat", "clamp" or "mirror"; ``texcoord`` the UV
  set the texture reads (0: the mesh's UVs) and ``uv_matrix`` the (3, 3)
  transform applied to it first (:mod:`meshbake.mesh.uv_transform`), or None.
- The high's normal texture (its own block below): ``Material.normal_texture``
  a :class:`NormalTexture` or None: ``source`` (a :class:`Texture`), ``wrap``,
  ``texcoord``, ``uv_matrix`` as above and ``scale`` (glTF ``normalTexture.scale``;
  MTL ``-bm``); ``decoded(material)`` -> (H, W, 3) float32 raw texel values in
  [0, 1] (data, never sRGB-decoded), an ``InputError`` naming the material and
  the texture when it cannot be read or is not RGB. ``guessed`` (an MTL bump
  texture, which may be a height map): None unless it looks like a normal map
  (``looks_like_normal_map``: RGB, mean R and G within 0.15 of 0.5, mean B >= 0.6).
- PBR fields (``Material.pbr``-style, glTF's defaults): ``metallic``,
  ``roughness`` (factors, 1), ``metallic_texture`` / ``roughness_texture``
  (:class:`TextureRef`; glTF: one image, B resp. G; MTL ``map_Pm`` /
  ``map_Pr``: R), ``emissive`` (3,) linear factor (0; glTF's
  ``emissiveFactor`` x ``KHR_materials_emissive_strength``, MTL ``Ke``),
  ``emissive_texture`` (sRGB), ``occlusion_texture`` (R) and
  ``occlusion_strength`` (1), ``alpha_mode`` ("OPAQUE", "MASK", "BLEND"),
  ``alpha_cutoff`` (0.5), ``double_sided`` (False). ``Material.ref(slot)``:
  the :class:`TextureRef` of a slot ("base_color", "metallic", "roughness",
  "emissive", "occlusion") or None.
- ``TextureRef(source, wrap, texcoord, uv_matrix, channel, srgb)``: one
  texture reference: its :class:`Texture`, sampler wraps, UV set and
  transform (the fields of ``TextureSlot``, which ``NormalTexture`` shares), the channel a scalar slot reads (None: RGBA), whether texels
  are sRGB colour (decoded to linear) or linear data. ``decoded(material)``:
  (H, W, 4) float32, cached on the Texture per encoding.
- ``Texture(label, read)``: ``read()`` -> encoded image bytes (PNG, JPEG...);
  ``label`` names it in errors (the path, or "GLB image 0"). Decoded on first
  use by ``Material.texture()``: (H, W, 4) float32 linear RGBA, row 0 = the
  top of the image (v = 1), through :func:`meshbake.io.png_read.read_png_bytes`
  (which checks the decoded size); a texture that cannot be read is an
  ``InputError`` naming the material and the path.
- ``Surface(materials, face_material, colors, problems, texcoords, required)``: ``face_material`` (F,) int32
  index into ``materials``; ``colors`` (V, 4) float32 linear RGBA, or None;
  ``problems``: what could not be read (a missing MTL, a material extension
  meshbake does not read), for the maps that use colour to warn of;
  ``texcoords`` {set: ((V, 2) float32 UVs, (F,) bool "no such set" or None)}:
  the UV sets textures read besides the mesh's UVs (set 0 is here only when
  the mesh's UVs are not the file's raw TEXCOORD_0, see :mod:`meshbake.io.gltf_read`);
  ``required``: one-line errors (a required extension that changes what a
  material means), raised by ``check_required`` in every map that reads materials.
  ``mesh.metadata["surface"]`` holds it (set by :mod:`meshbake.io.load`);
  ``surface_of(mesh)`` gives it, or one default white material.
- ``concatenate(parts)``: the surface of meshes joined in order (a flattened
  scene keeps every part's materials, the same name once); ``parts`` are
  (Surface, vertex count[, the part's mesh UVs or None]); a part without a UV
  set another part has gets zeros there, marked missing.
- ``from_trimesh(mesh)``: what trimesh kept of a PLY's colours (or a mesh
  passed in memory): vertex colours and its material.
- Colour encoding: texture texels and PLY / OBJ vertex colours are stored
  sRGB-encoded and converted here; glTF ``COLOR_0`` and colour factors are
  linear.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from meshbake.core.errors import InputError

WRAPS = ("repeat", "clamp", "mirror")
DEFAULT_NAME = "default"


def srgb_to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _code_values(bit_depth: int, srgb: bool) -> np.ndarray:
    """float32 value of each of the 2^bits codes an image stores: code / max, sRGB-decoded for colour (a table:
    the curve's powers cost ~1 s on a 2048^2 texture, and it is exact for the codes the file can hold)."""
    value = np.arange(1 << bit_depth) / ((1 << bit_depth) - 1)
    return (srgb_to_linear(value) if srgb else value).astype(np.float32)


def _srgb_decoded(values: np.ndarray, bit_depth: int) -> np.ndarray:
    """sRGB -> linear of an image's [0, 1] values, through :func:`_code_values`."""
    levels = (1 << bit_depth) - 1
    return _code_values(bit_depth, True)[np.rint(values * levels).astype(np.uint16 if bit_depth > 8 else np.uint8)]


def linear_to_srgb(c):
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)


_BUCKETS = 1 << 16  # linear [0, 1] in buckets: at most 0.05 of an 8-bit sRGB step each (slope <= 12.92)
_SRGB8 = []  # [(code at each bucket's start, the one code threshold inside the bucket or inf)]


def srgb_8bit(c) -> np.ndarray:
    """``rint(linear_to_srgb(c) * 255) / 255`` (the 8-bit sRGB code of each linear value, as a float in
    [0, 1]) without a power per value: a code is the number of code thresholds (the linear values of the
    half-codes) at or below the value; a bucket of the value gives the count at its start and the one
    threshold it may hold. About 2-3x faster than the curve; the same codes, except for values within
    float64 rounding of a threshold (tested)."""
    if not _SRGB8:
        thresholds = srgb_to_linear((np.arange(255) + 0.5) / 255)
        start = np.arange(_BUCKETS + 1) / _BUCKETS
        base = np.searchsorted(thresholds, start[:-1], side="right")
        inside = thresholds[np.minimum(base, 254)]
        inside = np.where((base < 255) & (inside < start[1:]), inside, np.inf)
        _SRGB8.append((base.astype(np.float32) / np.float32(255), inside))
    base, inside = _SRGB8[0]
    c = np.asarray(c)
    c = np.clip(c, 0.0, 1.0, dtype=c.dtype if c.dtype == np.float32 else np.float64)
    bucket = (c * _BUCKETS).astype(np.intp)
    np.minimum(bucket, _BUCKETS - 1, out=bucket)
    out = base.take(bucket, mode="clip")  # float32 k / 255: quantised back to k exactly
    out[c >= inside.take(bucket, mode="clip")] += np.float32(1 / 255)  # float64 thresholds: an exact compare
    return out


@dataclass
class Texture:
    label: str
    read: object  # () -> bytes
    _cache: dict = field(default_factory=dict, repr=False)  # {srgb: decoded (H, W, 4), (srgb, wrap, channels): sampler}

    def decoded(self, material: str, srgb: bool = True) -> np.ndarray:
        if srgb not in self._cache:
            self._cache[srgb] = _decode(self, material, srgb)
        return self._cache[srgb]

    def sampler(self, material: str, srgb: bool, wrap: tuple, channels=None):
        """The decoded image ready for bilinear lookups with ``wrap`` of ``channels`` (None: RGBA); one per
        (wrap, channels): the slots that read the same ones share it."""
        from meshbake.mesh.interp import TextureSampler

        key = (srgb, tuple(wrap), None if channels is None else tuple(channels))
        if key not in self._cache:
            self._cache[key] = TextureSampler(self.decoded(material, srgb), wrap, channels)
        return self._cache[key]


@dataclass
class TextureSlot:
    """Where a material reads a texture: the image, its sampler wraps, UV set and UV transform."""

    source: Texture
    wrap: tuple = ("repeat", "repeat")
    texcoord: int = 0
    uv_matrix: np.ndarray | None = None


@dataclass
class TextureRef(TextureSlot):
    channel: int | None = None
    srgb: bool = False

    def decoded(self, material: str) -> np.ndarray:
        return self.source.decoded(material, self.srgb)

    def sampler(self, material: str, channels=None):
        """The sampler of ``channels`` (None: the slot's own channel, or RGBA)."""
        if channels is None and self.channel is not None:
            channels = (self.channel,)
        return self.source.sampler(material, self.srgb, self.wrap, channels)


@dataclass
class Material:
    name: str
    color: np.ndarray = field(default_factory=lambda: np.ones(4))
    texture_source: Texture | None = None
    wrap: tuple = ("repeat", "repeat")
    texcoord: int = 0
    uv_matrix: np.ndarray | None = None
    _decoded: np.ndarray | None = field(default=None, repr=False)
    normal_texture: NormalTexture | None = None  # the high's normal texture (see NormalTexture)
    metallic: float = 1.0
    roughness: float = 1.0
    metallic_texture: TextureRef | None = None
    roughness_texture: TextureRef | None = None
    emissive: np.ndarray = field(default_factory=lambda: np.zeros(3))
    emissive_texture: TextureRef | None = None
    occlusion_texture: TextureRef | None = None
    occlusion_strength: float = 1.0
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False

    def texture(self) -> np.ndarray | None:
        """(H, W, 4) float32 linear RGBA of the base-colour texture, or None."""
        if self.texture_source is None:
            return None
        return self.texture_source.decoded(self.name, True)

    def ref(self, slot: str) -> TextureRef | None:
        """The texture reference of ``slot`` (see the contract), or None."""
        if slot == "base_color":
            return None if self.texture_source is None else \
                TextureRef(self.texture_source, self.wrap, self.texcoord, self.uv_matrix, None, True)
        return getattr(self, f"{slot}_texture")


def _decode(tex: Texture, material: str, srgb: bool = True) -> np.ndarray:
    from .png_read import read_png_bytes

    try:
        data = tex.read()
        img, info = read_png_bytes(data, tex.label, levels=True)  # the stored codes: one table lookup each
    except InputError as exc:
        raise InputError(f"material {material!r}: texture {exc}") from None
    except (OSError, ValueError) as exc:  # ValueError: a malformed data: URI
        raise InputError(f"material {material!r}: texture {tex.label}: cannot read ({exc})") from None
    img = np.asarray(img)
    if img.ndim == 2:
        img = img[..., None]
    if img.shape[2] in (1, 2):  # gray (+ alpha)
        img = np.concatenate([np.repeat(img[..., :1], 3, axis=2), img[..., 1:]], axis=2)
    rgba = np.ones(img.shape[:2] + (4,), dtype=np.float32)
    if img.dtype.kind in "ui":  # codes 0 .. 2^bits - 1: the value (or its sRGB decoding) of each code
        rgba[..., :3] = _code_values(info["bit_depth"], srgb).take(img[..., :3], mode="clip")
        if img.shape[2] == 4:
            rgba[..., 3] = _code_values(info["bit_depth"], False).take(img[..., 3], mode="clip")
        return rgba
    img = np.asarray(img, dtype=np.float64)  # a float image (Pillow's mode F)
    rgba[..., :3] = _srgb_decoded(img[..., :3], info["bit_depth"]) if srgb else img[..., :3]
    if img.shape[2] == 4:
        rgba[..., 3] = img[..., 3]
    return rgba


# --- the normal texture (issue 19: the high's normal texture in the normal maps) ---------------
@dataclass
class NormalTexture(TextureSlot):
    scale: float = 1.0
    guessed: bool = False  # an MTL bump texture: a normal texture only if it looks like one
    _decoded: np.ndarray | None = field(default=None, repr=False)

    def decoded(self, material: str) -> np.ndarray | None:
        """(H, W, 3) float32 raw RGB in [0, 1] (linear data, not colour); None: a guessed one that is not."""
        if self._decoded is None:
            slot = "bump texture" if self.guessed else "normalTexture"
            img = _decode_data(self.source, material, slot, not self.guessed)
            self._decoded = img if not self.guessed or looks_like_normal_map(img) else False
        return None if self._decoded is False else self._decoded


def looks_like_normal_map(img: np.ndarray) -> bool:
    """The rule for an MTL bump texture: RGB (not gray) with mean near (0.5, 0.5, >= 0.6)."""
    if img.ndim != 3 or img.shape[2] < 3:
        return False
    r, g, b = (float(img[..., c].mean()) for c in range(3))
    return abs(r - 0.5) < 0.15 and abs(g - 0.5) < 0.15 and b >= 0.6


def _decode_data(tex: Texture, material: str, slot: str, rgb: bool = True) -> np.ndarray:
    from .png_read import read_png_bytes

    try:
        img, _ = read_png_bytes(tex.read(), tex.label)
    except InputError as exc:
        raise InputError(f"material {material!r}: {slot} {exc}") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"material {material!r}: {slot} {tex.label}: cannot read ({exc})") from None
    img = np.asarray(img, dtype=np.float64)
    if not rgb and (img.ndim != 3 or img.shape[2] < 3):
        return img
    if img.ndim != 3 or img.shape[2] < 3:
        raise InputError(f"material {material!r}: {slot} {tex.label}: a normal texture needs RGB, "
                         f"got {1 if img.ndim == 2 else img.shape[2]} channel(s)")
    return np.ascontiguousarray(img[..., :3], dtype=np.float32)  # half the memory and lookup traffic
# --- end of the normal texture -------------------------------------------------------------------


@dataclass
class Surface:
    materials: list
    face_material: np.ndarray
    colors: np.ndarray | None = None
    problems: list = field(default_factory=list)
    texcoords: dict = field(default_factory=dict)
    required: list = field(default_factory=list)

    def names(self) -> list:
        return [m.name for m in self.materials]


def default_surface(face_count: int, colors=None) -> Surface:
    return Surface([Material(DEFAULT_NAME)], np.zeros(face_count, dtype=np.int32), colors)


def surface_of(mesh) -> Surface:
    s = mesh.metadata.get("surface")
    return s if s is not None and len(s.face_material) == len(mesh.faces) else default_surface(len(mesh.faces))


def concatenate(parts) -> Surface:
    """``parts``: [(Surface, vertex count[, mesh UVs])] of meshes joined in this order."""
    parts = [tuple(p) + (None,) * (3 - len(p)) for p in parts]
    names, materials, faces, colors, problems, required = {}, [], [], [], [], []
    any_colors = any(s.colors is not None for s, _, _ in parts)
    for s, n_vertices, _ in parts:
        remap = np.empty(len(s.materials), dtype=np.int32)
        for i, m in enumerate(s.materials):
            if m.name not in names:  # the same name is one material (and one colour in the ID map)
                names[m.name] = len(materials)
                materials.append(m)
            remap[i] = names[m.name]
        faces.append(remap[s.face_material])
        problems += s.problems
        required += s.required
        if any_colors:
            colors.append(s.colors if s.colors is not None else np.ones((n_vertices, 4), np.float32))
    return Surface(materials, np.concatenate(faces), np.concatenate(colors) if any_colors else None,
                   list(dict.fromkeys(problems)), _join_texcoords(parts), list(dict.fromkeys(required)))


def _join_texcoords(parts) -> dict:
    out = {}
    for k in sorted({k for s, _, _ in parts for k in s.texcoords}):
        values, missing = [], []
        for s, n_vertices, uv in parts:
            n_faces = len(s.face_material)
            if k in s.texcoords:
                v, miss = s.texcoords[k]
            elif k == 0 and uv is not None:  # the part's mesh UVs are its raw set 0
                v, miss = uv, None
            else:
                v, miss = np.zeros((n_vertices, 2)), np.ones(n_faces, bool)
            values.append(np.asarray(v, dtype=np.float32))
            missing.append(np.zeros(n_faces, bool) if miss is None else miss)
        missing = np.concatenate(missing)
        out[k] = (np.concatenate(values), missing if missing.any() else None)
    return out


def check_required(surface: Surface) -> None:
    """InputError for a required material extension meshbake does not implement (maps reading materials)."""
    if surface.required:
        raise InputError(surface.required[0])


def from_trimesh(mesh) -> Surface | None:
    """Vertex colours (stored sRGB, as PLY files hold them) and the material trimesh kept, or None."""
    visual = getattr(mesh, "visual", None)
    colors = None
    if getattr(visual, "kind", None) == "vertex":
        vc = np.asarray(visual.vertex_colors)
        if vc.shape == (len(mesh.vertices), 4):
            colors = np.empty(vc.shape, dtype=np.float32)
            colors[:, :3] = srgb_to_linear(vc[:, :3] / 255.0)
            colors[:, 3] = vc[:, 3] / 255.0
    material = _trimesh_material(getattr(visual, "material", None))
    if colors is None and material is None:
        return None
    s = default_surface(len(mesh.faces), colors)
    if material is not None:
        s.materials = [material]
    return s


def _placeholder(mat) -> bool:
    """trimesh's stand-in for "no material": grey diffuse, no image or a tiny one."""
    image = getattr(mat, "image", None)
    diffuse = getattr(mat, "diffuse", None)
    return (diffuse is not None and np.array_equal(np.asarray(diffuse).reshape(-1)[:4], [102, 102, 102, 255])
            and (image is None or max(image.size) <= 2))


def _trimesh_material(mat):
    if mat is None or _placeholder(mat):
        return None
    factor = getattr(mat, "baseColorFactor", None)
    if factor is None:
        factor = getattr(mat, "diffuse", None)
    color = np.ones(4) if factor is None else np.asarray(factor, dtype=np.float64).reshape(-1)[:4] / 255.0
    if color.size == 3:
        color = np.append(color, 1.0)
    image = getattr(mat, "baseColorTexture", None) or getattr(mat, "image", None)
    tex = None
    if image is not None:
        import io

        def read(image=image):
            buf = io.BytesIO()
            image.save(buf, format="PNG")
            return buf.getvalue()

        tex = Texture("in-memory image", read)
    return Material(getattr(mat, "name", None) or DEFAULT_NAME, color, tex)
