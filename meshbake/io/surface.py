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
- ``Texture(label, read)`` (:mod:`meshbake.io.texture`, re-exported here): the
  image a slot reads, read once; ``Material.texture()`` -> its (H, W, 4)
  float32 linear RGBA, row 0 = the top of the image (v = 1); a texture that
  cannot be read is an ``InputError`` naming the material and the texture.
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

from .texture import Texture, srgb_to_linear

WRAPS = ("repeat", "clamp", "mirror")
DEFAULT_NAME = "default"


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
    img = tex.values(material, slot)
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
