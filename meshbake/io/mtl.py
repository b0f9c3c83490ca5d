"""Wavefront MTL materials for an OBJ's ``usemtl`` runs.

Contract
- ``obj_surface(obj_path, runs, face_count, colors)`` -> :class:`meshbake.io.surface.Surface`
  or None (no ``usemtl`` and no vertex colours): one material per ``usemtl``
  name, in order of first use, from the ``mtllib`` files (paths relative to
  the OBJ): ``Kd`` r g b (linear) and ``d`` (alpha) as the colour factor,
  ``map_Kd`` (the last word of the line, after any options, relative to the
  MTL) as the base-colour texture; the PBR extension's ``Pm`` / ``Pr``
  (metallic, roughness factors; absent: 1, but metallic 0 when the
  material has neither ``Pm`` nor ``map_Pm``), ``Ke`` (emissive,
  linear) and ``map_Pm`` / ``map_Pr`` (linear, R channel), ``map_Ke``
  (sRGB), times their factor as glTF does (``_pbr_line``). A name no MTL
  defines is white. Triangles
  before the first ``usemtl`` get the name "default".
- Normal textures (issue 19, ``_normal_texture``): ``norm`` (a normal map by
  name) and ``map_Bump``/``bump`` (often a height map) become
  ``Material.normal_texture``, ``-bm s`` its scale; ``map_Bump``/``bump`` only
  when the image looks like a normal map (``NormalTexture.guessed``, the rule in
  :func:`meshbake.io.surface.looks_like_normal_map`). ``norm`` wins over a bump.
- ``obj_resources(obj_path)``: the MTL files an OBJ names and the texture
  files they name, for the batch hasher (what a base-colour bake reads).
- A ``mtllib`` line may name several files (separated by spaces). A
  ``mtllib`` file that is missing is noted in ``Surface.problems`` (the
  names are kept; the base-colour map warns of it, a normal bake does not); a
  ``map_Kd`` that does not resolve to a regular file is an ``InputError``
  naming the material and the path when a bake reads it (texture files are
  read when first used, so a normal-map bake does not need them).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from meshbake.core.errors import InputError

from .surface import DEFAULT_NAME, Material, NormalTexture, Surface, Texture


def obj_surface(obj_path, runs: dict, face_count: int, colors) -> Surface | None:
    from .parts import face_labels

    if "material" not in runs and colors is None:  # most sculpts: nothing to keep
        return None
    labels, names = face_labels(runs, "material", face_count)
    defined, problems = {}, []
    for lib in (name for line in runs.get("mtllib", ((), []))[1] for name in line.split()):
        defined.update(_read_mtl(Path(obj_path).parent / lib, Path(obj_path).name, problems))
    if (labels < 0).any() or not names:
        names = names + [DEFAULT_NAME]
        labels = np.where(labels < 0, len(names) - 1, labels).astype(np.int32)
    materials = [defined.get(n) or Material(n) for n in names]
    return Surface(materials, labels, colors, problems)


_MTLLIB = re.compile(rb"(?m)^[ \t]*mtllib[ \t]+([^\r\n]*)")


class MtllibScanner:
    """The ``mtllib`` names of an OBJ whose bytes are fed in chunks (so one read can also hash it)."""

    def __init__(self):
        self.libs, self.tail = [], b""

    def feed(self, chunk: bytes) -> None:
        data = self.tail + chunk  # whole lines per step: a line never straddles two
        cut = data.rfind(b"\n") + 1
        self._scan(data[:cut])
        self.tail = data[cut:]

    def names(self) -> list:
        self._scan(self.tail)
        self.tail = b""
        return list(dict.fromkeys(self.libs))

    def _scan(self, text: bytes) -> None:
        self.libs += [n for m in _MTLLIB.finditer(text) for n in m.group(1).decode("utf-8", "replace").split()]


def obj_resources(obj_path, libs=None) -> list:
    """The MTL files an OBJ names and their map_Kd textures; ``libs``: the names, if already scanned."""
    from meshbake.core.paths import is_regular

    path = Path(obj_path)
    if libs is None:
        scanner = MtllibScanner()
        try:
            with open(path, "rb") as fh:
                while chunk := fh.read(1 << 20):
                    scanner.feed(chunk)
        except OSError:
            return []
        libs = scanner.names()
    out = []
    for lib in libs:
        mtl = path.parent / lib
        out.append(mtl)
        if is_regular(mtl):
            for raw in mtl.read_text(encoding="utf-8", errors="replace").splitlines():
                words = raw.split()
                if len(words) >= 2 and words[0] in _TEXTURE_KEYS + _NORMAL_KEYS:
                    out.append(mtl.parent / words[-1].replace("\\", "/"))
    return out


def _read_mtl(path: Path, obj_name: str, problems: list) -> dict:
    if not path.is_file():
        problems.append(f"{obj_name}: material library {path.name} not found; its materials are white")
        return {}
    out, current, seen = {}, None, {}
    for raw in path.read_text(encoding="utf-8", errors="replace").splitlines():
        words = raw.strip().split()
        if not words or words[0].startswith("#"):
            continue
        key = words[0]
        if key == "newmtl":
            current = Material(" ".join(words[1:]))
            out[current.name] = current
        elif current is None:
            continue
        elif key == "Kd" and len(words) >= 4:
            current.color[:3] = _numbers(words[1:4], path)
        elif key == "d" and len(words) >= 2:
            current.color[3] = _numbers(words[1:2], path)[0]
        elif key == "map_Kd" and len(words) >= 2:
            current.texture_source = _texture(path, current.name, words[-1])
        elif key in _NORMAL_KEYS and len(words) >= 2:
            _normal_texture(current, path, key, words)
        elif key in _PBR and len(words) >= 2:
            _pbr_line(current, key, words, path)
            seen.setdefault(current.name, set()).add(key)
    _dielectric_unless_said(out, seen)
    return out


_PBR = ("Pm", "Pr", "Ke", "map_Pm", "map_Pr", "map_Ke")
_TEXTURE_KEYS = ("map_Kd", "map_Pm", "map_Pr", "map_Ke")


def _dielectric_unless_said(materials: dict, seen: dict) -> None:
    """Without ``Pm`` or ``map_Pm`` an MTL material is not metal (a texture alone is its value: factor 1)."""
    for name, m in materials.items():
        if not {"Pm", "map_Pm"} & seen.get(name, set()):
            m.metallic = 0.0


def _pbr_line(material: Material, key: str, words: list, path: Path) -> None:
    """One ``Pm``/``Pr``/``Ke`` factor or ``map_Pm``/``map_Pr``/``map_Ke`` texture line into ``material``."""
    from .surface import TextureRef

    if key == "Ke":
        material.emissive = _numbers(words[1:4], path) if len(words) >= 4 else np.repeat(_numbers(words[1:2], path), 3)
    elif key in ("Pm", "Pr"):
        setattr(material, "metallic" if key == "Pm" else "roughness", float(_numbers(words[1:2], path)[0]))
    else:
        slot = {"map_Pm": "metallic", "map_Pr": "roughness", "map_Ke": "emissive"}[key]
        ref = TextureRef(_texture(path, material.name, words[-1]), channel=None if slot == "emissive" else 0,
                         srgb=slot == "emissive")
        setattr(material, f"{slot}_texture", ref)


_NORMAL_KEYS = ("norm", "map_Bump", "bump", "map_bump")


def _normal_texture(material, path, key, words):
    """``norm`` / ``map_Bump`` / ``bump`` [-bm s] file: the material's normal texture (see the contract)."""
    guessed = key != "norm"
    if guessed and material.normal_texture is not None and not material.normal_texture.guessed:
        return  # a norm line says more than a bump line
    scale = 1.0
    if "-bm" in words[1:-1]:
        scale = float(_numbers(words[words.index("-bm") + 1:words.index("-bm") + 2], path, clip=False)[0])
    material.normal_texture = NormalTexture(_texture(path, material.name, words[-1]), scale=scale, guessed=guessed)


def _numbers(words, path, clip=True):
    try:
        values = np.array([float(w) for w in words])
    except ValueError:
        raise InputError(f"{path}: malformed number in {' '.join(words)!r}") from None
    if not np.isfinite(values).all():
        raise InputError(f"{path}: non-finite colour {' '.join(words)!r}")
    return np.clip(values, 0.0, 1.0) if clip else values


def _texture(mtl: Path, material: str, name: str) -> Texture:
    file = mtl.parent / name.replace("\\", "/")

    def read():
        from meshbake.core.paths import regular_file

        return regular_file(file, "texture file").read_bytes()

    return Texture(str(file), read)
