"""The majority of a texel's labels (``MapSpec.combine == "majority"``).

Contract
- ``majority(texel, labels)`` -> (texels, winning labels): for each distinct
  texel index, the label most of its samples carry; a tie goes to the smaller
  label, so the result never depends on sample order. Labels are whole
  numbers >= 0 (given as floats or ints). Vectorised: one sort.
"""

from __future__ import annotations

import numpy as np


def majority(texel: np.ndarray, labels: np.ndarray):
    texel = np.asarray(texel, dtype=np.int64)
    labels = np.asarray(labels).astype(np.int64)
    if not len(texel):
        return texel, labels
    span = int(labels.max()) + 1
    pairs, counts = np.unique(texel * span + labels, return_counts=True)
    tex, lab = pairs // span, pairs % span
    order = np.lexsort((lab, -counts, tex))  # per texel: most votes first, then the smaller label
    first = order[np.r_[True, tex[order][1:] != tex[order][:-1]]]
    return tex[first], lab[first]
