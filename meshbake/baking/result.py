"""What a bake returns: the maps, the low they belong to, its tangents and the report; ``save`` writes them.

Contract
- ``BakeResult.maps``: {name: float array}, row 0 = top of the image (see :mod:`meshbake.baking.pipeline`).
- ``qa``: {"figures": the report's qa, "images": {name: (H, W) array}, "sheet": (H, W, 3) uint8 with
  ``qa=True``} (:mod:`meshbake.baking.qa`).
- ``save(out_dir, stem=None) -> {name: path}``: the maps, the GLB and the report
  (:mod:`meshbake.baking.output`), and the low when the bake made it (``decimate=N``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .settings import BakeSettings


@dataclass
class BakeResult:
    maps: dict
    low: object  # trimesh.Trimesh with UVs (split where handedness changes)
    tangents: np.ndarray  # (V, 4) TANGENT of ``low``
    report: dict
    valid: np.ndarray  # (H, W) texels holding baked (or padded) data
    settings: BakeSettings = field(default_factory=BakeSettings)
    inputs: tuple = ()  # the input file paths, which save() never overwrites
    tiles: dict = field(default_factory=dict)  # UDIM: {tile: BakeResult}, this result the first's
    qa: dict = field(default_factory=dict)  # figures, images (and with qa=True the sheet): meshbake.baking.qa

    def save(self, out_dir, stem: str | None = None) -> dict:
        """Write the maps, the GLB and the report into ``out_dir`` (and a decimated low); returns {name: path}."""
        from .output import save_result

        if stem is None:
            stem = self.report["low"].get("stem") or "bake"
        if "decimated" not in self.report["low"]:
            return save_result(self, out_dir, stem)
        # The low was made here (decimate=N): the user needs it with the maps.
        from pathlib import Path

        from meshbake.core.paths import check_outputs
        from meshbake.io.export import write_mesh

        from .output import output_stem

        low_path = Path(out_dir) / f"{output_stem(stem)}_low.obj"
        check_outputs([low_path], self.inputs)
        self.report["low"]["file"] = low_path.name
        files = save_result(self, out_dir, stem)
        return {"low": write_mesh(low_path, self.low), **files}
