"""The base colour of glTF primitives, for :mod:`meshbake.io.gltf_read`.

Contract
- ``Materials(path, gltf, accessors)``: ``get(index)`` -> :class:`meshbake.io.surface.Material`
  of ``materials[index]`` (one object per index): its name (or "material{i}"),
  ``pbrMetallicRoughness.baseColorFactor`` (linear RGBA, default 1) and
  ``baseColorTexture`` (its texture's image and sampler wrap modes: 10497
  repeat (the default), 33071 clamp, 33648 mirror). A primitive without a
  material gets "default", white.
- The rest of the material (``_pbr``, read into the same record):
  ``metallicFactor`` / ``roughnessFactor`` (default 1) and
  ``metallicRoughnessTexture`` (B metallic, G roughness, linear),
  ``emissiveFactor`` (default 0) x ``KHR_materials_emissive_strength``'s
  ``emissiveStrength`` and ``emissiveTexture`` (sRGB), ``occlusionTexture``
  (R, linear) with its ``strength``, ``alphaMode``, ``alphaCutoff``,
  ``doubleSided``. A bad factor is an ``InputError`` naming the material; a
  texture reference that cannot be resolved becomes a texture whose read
  raises it (only a bake of a map reading that slot fails).
- Texture references (``textureInfo``): ``texCoord`` and ``KHR_texture_transform``
  (offset, rotation, scale, and its own ``texCoord``, which overrides) become
  ``Material.texcoord`` and ``Material.uv_matrix`` (:mod:`meshbake.mesh.uv_transform`).
  ``texture_ref(info)`` reads one, for any slot.
- ``uv_sets(index)``: the UV sets (>= 1) a material's textures read (the reader
  keeps only those). ``restore(index)``: the matrix that turns a quantized
  TEXCOORD_0 of a primitive with that material into the UVs a renderer shows:
  the transform of the baseColorTexture, else of the first of
  metallicRoughness, normal, occlusion, emissive textures, when it reads
  set 0 (None: none).
- ``normalTexture`` (its own function, ``_normal_texture``): its texture, sampler,
  ``texCoord``/KHR_texture_transform and ``scale`` (default 1) become
  ``Material.normal_texture`` (:class:`meshbake.io.surface.NormalTexture`); a
  reference that cannot be resolved is an ``InputError`` naming the file, the
  material and "normalTexture", raised only when a bake decodes it.
- Material extensions: ``KHR_texture_transform`` is read; ``KNOWN_HARMLESS``
  ones do not change the base colour; every other ``KHR_materials_*``
  (``MEANING`` lists the known ones: spec-gloss, transmission, volume, ...)
  on a used material is a warning naming the material (``problems(index)``).
  ``required_errors()``: one-line errors for required material or texture
  extensions meshbake does not implement (raised only by the maps that read
  materials, :func:`meshbake.io.surface.check_required`).
- Images: a ``bufferView`` (GLB-embedded), a ``data:`` URI, or a relative URI
  to a regular file beside the glTF (the same rule as buffers; ``image_files``
  lists those for :func:`meshbake.io.gltf_read.resources`). Decoded when a bake
  first needs them (:class:`meshbake.io.surface.Texture`).
- ``vertex_colors(acc, attrs, n)`` -> (n, 4) float32 linear RGBA of ``COLOR_0``
  (VEC3 or VEC4, float or normalised integers), or None.
- A baseColorTexture naming a texture or image that does not exist (or one
  only an extension describes), or an image URI that is absolute or remote,
  is an ``InputError`` naming the material, raised when a bake reads the
  texture (a normal-map bake of the file does not need it).
"""

from __future__ import annotations

import base64

import numpy as np

from meshbake.core.errors import InputError
from meshbake.core.paths import uri_file
from meshbake.mesh.uv_transform import khr_matrix, to_meshbake

from .surface import DEFAULT_NAME, Material, NormalTexture, Texture, TextureRef

_WRAP = {10497: "repeat", 33071: "clamp", 33648: "mirror"}
IMPLEMENTED = ("KHR_texture_transform", "KHR_mesh_quantization")
KNOWN_HARMLESS = ("KHR_materials_emissive_strength", "KHR_materials_unlit", "KHR_materials_variants")
MEANING = ("KHR_materials_pbrSpecularGlossiness", "KHR_materials_transmission", "KHR_materials_volume",
           "KHR_materials_specular", "KHR_materials_ior", "KHR_materials_clearcoat", "KHR_materials_sheen",
           "KHR_materials_iridescence", "KHR_materials_anisotropy", "KHR_materials_dispersion",
           "KHR_materials_diffuse_transmission")
_MATERIAL_PREFIXES = ("KHR_materials_", "KHR_texture_", "EXT_texture_", "EXT_materials_")
_SLOTS = (("pbrMetallicRoughness", "baseColorTexture"), ("pbrMetallicRoughness", "metallicRoughnessTexture"),
          (None, "normalTexture"), (None, "occlusionTexture"), (None, "emissiveTexture"))


class MaterialError(Exception):
    """Internal: what is wrong; gltf_read adds the file name."""


def image_files(path, gltf) -> list:
    """The image files beside the glTF that a material texture reads."""
    out = []
    images = gltf.get("images") or []
    for i in _texture_images(gltf):
        uri = images[i].get("uri") if 0 <= i < len(images) and isinstance(images[i], dict) else None
        if isinstance(uri, str) and not uri.startswith("data:"):
            try:
                out.append(_image_path(path, uri, f"image {i}"))
            except MaterialError:
                pass  # never read: the bake that needs it fails on it
    return out


def _texture_images(gltf) -> list:
    textures = gltf.get("textures") or []
    out = []
    for m in gltf.get("materials") or []:
        for group, key in _SLOTS if isinstance(m, dict) else ():
            ref = _slot(m, group, key)
            t = ref.get("index") if ref else None
            if isinstance(t, int) and 0 <= t < len(textures) and isinstance(textures[t].get("source"), int):
                out.append(textures[t]["source"])
    return list(dict.fromkeys(out))


def _image_path(path, uri: str, what: str):
    file = uri_file(path.parent, uri)
    if file is None:
        raise MaterialError(f"{what} URI {uri[:80]!r} is not a relative file path "
                            "(only files beside the glTF are read)")
    return file


def texture_ref(info) -> tuple:
    """(texCoord, uv matrix in meshbake's convention or None) of a glTF ``textureInfo``."""
    texcoord = info.get("texCoord", 0)
    ext = (info.get("extensions") or {}).get("KHR_texture_transform")
    matrix = None
    if isinstance(ext, dict):
        offset, scale = ext.get("offset", (0.0, 0.0)), ext.get("scale", (1.0, 1.0))
        rotation = ext.get("rotation", 0.0)
        numbers = np.asarray([*offset, rotation, *scale], dtype=np.float64)
        if numbers.shape != (5,) or not np.isfinite(numbers).all():
            raise MaterialError("KHR_texture_transform needs offset [2], rotation and scale [2] numbers")
        matrix = to_meshbake(khr_matrix(offset, rotation, scale))
        texcoord = ext.get("texCoord", texcoord)
    if not isinstance(texcoord, int) or isinstance(texcoord, bool) or not 0 <= texcoord < 64:
        raise MaterialError(f"texCoord {texcoord!r} is not a UV set index")
    return texcoord, matrix


def _slot(m, group, key):
    holder = (m.get(group) or {}) if group else m
    ref = holder.get(key) if isinstance(holder, dict) else None
    return ref if isinstance(ref, dict) else None


def required_errors(path, gltf) -> list:
    """One-line errors for the required material/texture extensions meshbake does not implement."""
    out = []
    for ext in gltf.get("extensionsRequired", []) or []:
        ext = str(ext)
        if ext.startswith(_MATERIAL_PREFIXES) and ext not in IMPLEMENTED + KNOWN_HARMLESS:
            out.append(f"{path}: requires the extension {ext}, which meshbake does not implement "
                       "(it changes the materials: bake maps that do not read them, such as normal)")
    return out


class Materials:
    def __init__(self, path, gltf, acc):
        self.path, self.gltf, self.acc = path, gltf, acc
        self.cache = {}

    def _raw(self, index):
        materials = self.gltf.get("materials") or []
        ok = isinstance(index, int) and 0 <= index < len(materials) and isinstance(materials[index], dict)
        return materials[index] if ok else None

    def uv_sets(self, index) -> set:
        m = self._raw(index)
        out = set()
        for group, key in _SLOTS if m else ():
            ref = _slot(m, group, key)
            try:
                k = texture_ref(ref)[0] if ref else 0
            except MaterialError:
                k = 0
            if k:
                out.add(k)
        return out

    def restore(self, index):
        m = self._raw(index)
        refs = [r for r in (_slot(m, g, k) for g, k in _SLOTS) if r] if m else []
        if not refs:
            return None
        try:
            texcoord, matrix = texture_ref(refs[0])
        except MaterialError:
            return None
        return matrix if texcoord == 0 else None

    def problems(self, index) -> list:
        m = self._raw(index)
        if m is None:
            return []
        name = m.get("name") or f"material{index}"
        out = []
        for ext in m.get("extensions") or {}:
            if ext in KNOWN_HARMLESS or not str(ext).startswith(("KHR_materials_", "EXT_materials_")):
                continue
            what = "changes what the material means" if ext in MEANING else "is an extension meshbake does not know"
            out.append(f"{self.path.name}: material {name!r} uses {ext}, which {what} and meshbake does not "
                       "read: its base colour is baked from pbrMetallicRoughness alone")
        return out

    def get(self, index) -> Material:
        if index is None:
            return Material(DEFAULT_NAME)
        if index not in self.cache:
            self.cache[index] = self._material(index)
        return self.cache[index]

    def _material(self, index) -> Material:
        materials = self.gltf.get("materials") or []
        if not isinstance(index, int) or not 0 <= index < len(materials):
            raise MaterialError(f"material {index!r} does not exist")
        m = materials[index]
        name = m.get("name") or f"material{index}"
        pbr = m.get("pbrMetallicRoughness") or {}
        color = np.asarray(pbr.get("baseColorFactor", (1, 1, 1, 1)), dtype=np.float64)
        if color.shape != (4,) or not np.isfinite(color).all():
            raise MaterialError(f"material {name!r}: baseColorFactor must be 4 numbers")
        material = Material(name, np.clip(color, 0.0, 1.0))
        ref = pbr.get("baseColorTexture")
        if isinstance(ref, dict):
            try:
                material.texture_source, material.wrap = self._texture(ref.get("index"))
                material.texcoord, material.uv_matrix = texture_ref(ref)
            except MaterialError as exc:
                material.texture_source = Texture(str(self.path), _raiser(f"{self.path}: {exc}"))
        material.normal_texture = self._normal_texture(m.get("normalTexture"), name)
        self._pbr(material, m, pbr)
        return material

    def _pbr(self, material: Material, m: dict, pbr: dict) -> None:
        """Metallic-roughness, emissive, occlusion and alpha of glTF material ``m`` into ``material``."""
        name = material.name
        material.metallic = _number(pbr, "metallicFactor", 1.0, name)
        material.roughness = _number(pbr, "roughnessFactor", 1.0, name)
        mr = self._ref(pbr.get("metallicRoughnessTexture"), "metallicRoughnessTexture", 2, False)
        material.metallic_texture = mr
        material.roughness_texture = None if mr is None else TextureRef(mr.source, mr.wrap, mr.texcoord,
                                                                        mr.uv_matrix, 1, False)
        emissive = np.asarray(m.get("emissiveFactor", (0, 0, 0)), dtype=np.float64)
        if emissive.shape != (3,) or not np.isfinite(emissive).all():
            raise MaterialError(f"material {name!r}: emissiveFactor must be 3 numbers")
        strength = (m.get("extensions") or {}).get("KHR_materials_emissive_strength") or {}
        material.emissive = np.clip(emissive, 0.0, 1.0) * _number(strength, "emissiveStrength", 1.0, name, None)
        material.emissive_texture = self._ref(m.get("emissiveTexture"), "emissiveTexture", None, True)
        material.occlusion_texture = self._ref(m.get("occlusionTexture"), "occlusionTexture", 0, False)
        occlusion = m.get("occlusionTexture") if isinstance(m.get("occlusionTexture"), dict) else {}
        material.occlusion_strength = _number(occlusion, "strength", 1.0, name)
        mode = m.get("alphaMode", "OPAQUE")
        material.alpha_mode = mode if mode in ("OPAQUE", "MASK", "BLEND") else "OPAQUE"
        material.alpha_cutoff = _number(m, "alphaCutoff", 0.5, name, None)
        material.double_sided = m.get("doubleSided") is True

    def _ref(self, ref, slot: str, channel, srgb: bool):
        """A :class:`TextureRef` of a ``textureInfo`` (None when absent); unresolvable: raises when read."""
        if not isinstance(ref, dict):
            return None
        try:
            source, wrap = self._texture(ref.get("index"), slot)
            texcoord, matrix = texture_ref(ref)
        except MaterialError as exc:
            return TextureRef(Texture(f"{self.path} {slot}", _raiser(f"{self.path}: {slot}: {exc}")),
                              channel=channel, srgb=srgb)
        return TextureRef(source, wrap, texcoord, matrix, channel, srgb)

    def _normal_texture(self, ref, name):
        """The material's :class:`NormalTexture` (or None): issue 19's normal texture, kept apart."""
        if not isinstance(ref, dict):
            return None
        try:
            source, wrap = self._texture(ref.get("index"), "normalTexture")
            texcoord, matrix = texture_ref(ref)
            scale = ref.get("scale", 1.0)
            if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not np.isfinite(scale):
                raise MaterialError(f"normalTexture scale {scale!r} is not a number")
        except MaterialError as exc:
            return NormalTexture(Texture(str(self.path), _raiser(f"{self.path}: material {name!r}: {exc}")))
        return NormalTexture(source, wrap, texcoord, matrix, float(scale))

    def _texture(self, t, slot="baseColorTexture"):
        textures, images = self.gltf.get("textures") or [], self.gltf.get("images") or []
        if not isinstance(t, int) or not 0 <= t < len(textures):
            raise MaterialError(f"{slot} names a missing texture {t!r}")
        tex = textures[t]
        i = tex.get("source")
        if not isinstance(i, int) or not 0 <= i < len(images):
            raise MaterialError(f"texture {t} names no image meshbake can read (source {i!r})")
        wrap = ("repeat", "repeat")
        samplers = self.gltf.get("samplers") or []
        s = tex.get("sampler")
        if isinstance(s, int) and 0 <= s < len(samplers):
            wrap = (_WRAP.get(samplers[s].get("wrapS", 10497), "repeat"),
                    _WRAP.get(samplers[s].get("wrapT", 10497), "repeat"))
        return self._image(i, images[i]), wrap

    def _image(self, i, image) -> Texture:
        uri = image.get("uri")
        if isinstance(uri, str) and uri.startswith("data:"):
            return Texture(f"image {i} (data URI)", lambda: base64.b64decode(uri.split(",", 1)[-1]))
        if isinstance(uri, str):
            file = _image_path(self.path, uri, f"image {i}")

            def read():
                from meshbake.core.paths import regular_file

                return regular_file(file, "image file").read_bytes()

            return Texture(str(file), read)
        view = image.get("bufferView")
        if not isinstance(view, int) or not 0 <= view < len(self.acc.views):
            raise MaterialError(f"image {i} has neither a URI nor a valid bufferView")
        return Texture(f"{self.path.name} image {i}", lambda: bytes(self.acc._view(view)[0]))


def _number(holder, key, default, material, hi=1.0) -> float:
    """A factor of a material in [0, hi] (hi None: >= 0), or MaterialError naming the material."""
    value = holder.get(key, default) if isinstance(holder, dict) else default
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
        raise MaterialError(f"material {material!r}: {key} must be a number >= 0, got {value!r}")
    return float(value if hi is None else min(value, hi))


def _raiser(message):
    def read():
        raise InputError(message)

    return read


def vertex_colors(acc, attrs, n):
    if "COLOR_0" not in attrs:
        return None
    c = np.asarray(acc.get(attrs["COLOR_0"]), dtype=np.float64)
    if c.shape not in ((n, 3), (n, 4)) or not np.isfinite(c).all():
        return None
    out = np.ones((n, 4), dtype=np.float32)
    out[:, :c.shape[1]] = np.clip(c, 0.0, 1.0)
    return out
