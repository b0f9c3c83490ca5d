"""The high's shading normal: its normal texture applied at each hit (a stage the normal maps share, not a map).

Contract
- ``prepare(high, settings, warn)`` -> :class:`HighNormalTexture`, once per bake
  (the pipeline runs it when a map ``needs`` "shading": normal, object-normal,
  bent-normal); ``Samples.prepared[KEY]`` holds it and ``Samples.shading_normal``
  calls its ``normals``. ``status``: "used" (some material of the high has a
  normal texture and ``--high-normal-texture use``), "ignored" (it has one,
  ``ignore``) or "none"; the report's ``high_normal_texture``.
- ``normals(s)`` -> (3, N) unit normals: ``s.high_normal``, and where the hit
  face's material has a normal texture, the perturbed normal a glTF viewer
  shades with: the texel (bilinear, the sampler's wrap modes, the UV set of its
  ``texCoord`` through its KHR_texture_transform: :func:`meshbake.mesh.uv_transform.lookup`)
  decoded as ``normalize((2 rgb - 1) * (scale, scale, 1))``, in the high's
  frame at the hit: N = ``s.high_normal``, T = the face corners' tangents
  interpolated by the barycentrics, w = the sign of their summed handedness,
  B = w cross(N, T); n = normalize(x T + y B + z N)
  (:func:`meshbake.mesh.encode.from_tangent_space`, the inverse of the encode).
- The high's tangents, per face corner of the faces with a normal texture: the
  file's ``TANGENT`` (:func:`meshbake.io.load.file_tangents`) where all three
  corners have one; else MikkTSpace (:mod:`meshbake.mesh.mikktspace`) from the
  high's positions, vertex normals and the UVs the texture reads, through its
  transform (so T follows the texture's own u axis, as three.js derives it
  when a file has no TANGENT), per material.
- An MTL ``map_Bump``/``bump``/``norm`` is a normal texture only when it looks
  like one (:meth:`meshbake.io.surface.NormalTexture.decoded`); one that does
  not (a height bump map) is a warning naming the material, and ignored.
- Errors (``InputError``, one line naming the high, the material and the
  texture; only when a map that reads it is baked and ``use``): a texture that
  cannot be decoded or is not RGB, a ``texCoord`` the primitive lacks.
"""

from __future__ import annotations

import numpy as np

KEY = "shading"


class HighNormalTexture:
    def __init__(self, status, textures=None, face_row=None, tangents=None, handedness=None, face_material=None,
                 sets=None):
        self.status = status
        self.textures = textures or {}  # {material: (TextureSampler of the RGB, texcoord, matrix, scale)}
        self.face_row, self.tangents, self.handedness = face_row, tangents, handedness  # row per face, (R, 3, 3)
        self.face_material, self.sets = face_material, sets or {}

    def normals(self, s) -> np.ndarray:
        if self.status != "used":
            return s.high_normal
        from meshbake.mesh.encode import from_tangent_space
        from meshbake.mesh.uv_transform import lookup

        out = s.high_normal.copy()
        mat = self.face_material[s.face]
        for i, (sampler, k, matrix, scale) in self.textures.items():
            on = np.flatnonzero(mat == i)
            if not len(on):
                continue
            rows, bary = self.face_row[s.face[on]], np.asarray(s.bary, dtype=np.float64)[on]
            tangent = np.einsum("nk,nkc->cn", bary, self.tangents[rows].astype(np.float64))
            w = np.where(np.einsum("nk,nk->n", bary, self.handedness[rows]) < 0, -1.0, 1.0)
            uv = s.interpolate_at(self.sets[k], on)
            ts = lookup(sampler, k, matrix, lambda _k: uv) * 2.0 - 1.0
            ts[:2] *= scale
            out[:, on] = from_tangent_space(ts, out[:, on], tangent, w)
        return out


def prepare(high, settings, warn) -> HighNormalTexture:
    from meshbake.io.surface import surface_of

    surface = surface_of(high)
    have = [i for i, m in enumerate(surface.materials) if getattr(m, "normal_texture", None) is not None]
    if not have:
        return HighNormalTexture("none")
    if settings.option("high_normal_texture") == "ignore":
        return HighNormalTexture("ignored")
    name = high.metadata.get("name", "high mesh")
    sets = _uv_sets(high, surface)
    textures = {}
    for i in have:
        m = surface.materials[i]
        nt = m.normal_texture
        img = _decoded(nt, m.name, name)
        if img is None:
            warn.append(f"{name}: material {m.name!r}: its bump texture {nt.source.label} is not a normal map "
                        "(a height bump map): not used for the normal maps")
            continue
        _check_set(name, m.name, nt.texcoord, sets, surface.face_material == i)
        from meshbake.mesh.interp import TextureSampler

        textures[i] = (TextureSampler(img, nt.wrap), nt.texcoord, nt.uv_matrix, nt.scale)
    if not textures:
        return HighNormalTexture("none")
    row, tangents, hand = _tangents(high, surface, textures, sets)
    return HighNormalTexture("used", textures, row, tangents, hand, surface.face_material,
                             {k: v for k, (v, _) in sets.items()})


def _decoded(nt, material, high_name):
    from meshbake.core.errors import InputError

    try:
        return nt.decoded(material)
    except InputError as exc:
        raise InputError(f"{high_name}: {exc}") from None


def _uv_sets(high, surface) -> dict:
    """{set: ((V, 2) UVs, (F,) bool missing or None)} the high's textures may read."""
    from meshbake.io.load import uv_missing

    sets = dict(surface.texcoords)
    uv = getattr(high.visual, "uv", None)
    if 0 not in sets and uv is not None and len(uv) == len(high.vertices):
        sets[0] = (np.asarray(uv, dtype=np.float64), uv_missing(high))
    return sets


def _check_set(high_name, material, k, sets, faces):
    from meshbake.core.errors import InputError

    missing = None if k not in sets else sets[k][1]
    if k not in sets or (missing is not None and (missing & faces).any()):
        raise InputError(f"{high_name}: material {material!r}: normalTexture reads TEXCOORD_{k}, which "
                         f"{'some of its primitives lack' if k in sets else 'the high lacks'} "
                         "(or use --high-normal-texture ignore)")


def _tangents(high, surface, textures, sets):
    """(row per face (-1: none), (R, 3, 3) float32 corner tangents, (R, 3) handedness) of the textured faces."""
    from meshbake.io.load import file_tangents
    from meshbake.mesh.mikktspace import corner_tangents
    from meshbake.mesh.uv_transform import apply

    faces = np.asarray(high.faces, dtype=np.int64)
    pick = np.flatnonzero(np.isin(surface.face_material, list(textures)))
    row = np.full(len(faces), -1, dtype=np.int64)
    row[pick] = np.arange(len(pick))
    frames = np.zeros((len(pick), 3, 4))
    own = file_tangents(high)
    has = np.zeros(len(pick), bool) if own is None else np.isfinite(own[faces[pick]]).all(axis=(1, 2))
    if has.any():
        frames[has] = own[faces[pick[has]]]
    positions = np.asarray(high.vertices, dtype=np.float32)
    normals = np.asarray(high.vertex_normals, dtype=np.float32)
    for i, (_, k, matrix, _) in textures.items():
        sel = np.flatnonzero(~has & (surface.face_material[pick] == i))
        if not len(sel):
            continue
        corners = faces[pick[sel]].reshape(-1)
        uv = apply(matrix, np.asarray(sets[k][0], dtype=np.float64)[corners].T).T.astype(np.float32)
        frames[sel] = corner_tangents(positions[corners], normals[corners], uv).reshape(-1, 3, 4)
    return row, frames[..., :3].astype(np.float32), frames[..., 3].astype(np.float32)
