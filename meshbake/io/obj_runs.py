"""The o / g / usemtl runs of an OBJ file as per-triangle labels.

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
