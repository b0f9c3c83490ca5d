"""The parts of a loaded mesh: its glTF nodes or files, or an OBJ's o / g / usemtl runs, as per-face labels.

- ``face_parts(mesh) -> (labels (F,) int32, names)``: from ``mesh.metadata["parts"]``
  ({"names", "labels"}: glTF nodes, trimesh scenes, several files) or, for OBJ, the
  ``o`` lines (else the ``g`` lines). Faces before the first name are the part "".
- ``face_labels(runs, kind, F)``: one kind of OBJ run as labels (-1 before the first).
``runs`` (from :func:`meshbake.io.obj.read_obj`): {"object" | "group" | "material":
(first triangle of each run (k,) int64, names [k])}.
"""

from __future__ import annotations

import numpy as np


def face_labels(runs: dict, kind: str, face_count: int):
    """(per-triangle label index (F,) int32, names) for one of "object", "group", "material".

    Triangles before the first such line get label -1.
    """
    starts, names = runs.get(kind, (np.zeros(0, np.int64), []))
    labels = np.full(face_count, -1, dtype=np.int32)
    uniq = list(dict.fromkeys(names))
    ids = np.array([uniq.index(n) for n in names], dtype=np.int32)
    for i, s in enumerate(starts):  # one slice per o/g/usemtl line: few
        labels[s:] = ids[i]
    return labels, uniq


def face_parts(mesh) -> tuple:
    """(per-face part index (F,) int32, part names) of a loaded mesh (see the contract)."""
    n = len(mesh.faces)
    parts = mesh.metadata.get("parts")
    if parts is not None:
        return np.asarray(parts["labels"], dtype=np.int32), list(parts["names"])
    runs = mesh.metadata.get("obj_runs") or {}
    for kind in ("object", "group"):
        if kind in runs:
            labels, names = face_labels(runs, kind, n)
            if (labels < 0).any():  # faces before the first o/g line
                labels = np.where(labels < 0, len(names), labels).astype(np.int32)
                names = names + [""]
            return labels, names
    return np.zeros(n, dtype=np.int32), [""]
