"""What a bake returns: the maps, the low they belong to, its tangents and the report; ``save`` writes them.

Contract
- ``BakeResult.maps``: {name: float array}, row 0 = top of the image (see :mod:`meshbake.baking.pipeline`).
- ``qa``: {"figures": the report's qa, "images": {name: (H, W) array}, "sheet": (H, W, 3) uint8 with
  ``qa=True``} (:mod:`meshbake.baking.qa`).
- ``save(out_dir, stem=None) -> {name: path}``: the maps, the GLB and the report
  (:mod:`meshbake.baking.output`), the low when the bake made it (``decimate=N``) as
  ``{stem}_low.obj``, and the cage when the bake made it (``cage="auto"``) as
  ``{stem}_cage.obj`` (the low's vertices and UVs as loaded, so ``cage=`` takes it back).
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
    cage: object = None  # the automatic cage (cage="auto"), in the topology of the low as loaded

    def save(self, out_dir, stem: str | None = None) -> dict:
        """Write the maps, the GLB and the report into ``out_dir`` (and a decimated low); returns {name: path}."""
        from .output import save_result

        if stem is None:
            stem = self.report["low"].get("stem") or "bake"
        made = {}  # meshes made here, which the user needs with the maps
        if "decimated" in self.report["low"]:
            made["low"] = self.low
        if self.cage is not None:
            made["cage"] = self.cage
        if not made:
            return save_result(self, out_dir, stem)
        from pathlib import Path

        from meshbake.core.paths import check_outputs
        from meshbake.io.export import write_mesh

        from .output import output_stem

        paths = {k: Path(out_dir) / f"{output_stem(stem)}_{k}.obj" for k in made}
        check_outputs(list(paths.values()), self.inputs)
        if "low" in paths:
            self.report["low"]["file"] = paths["low"].name
        if "cage" in paths:
            self.report["cage_file"] = paths["cage"].name
        files = save_result(self, out_dir, stem)
        return {**{k: write_mesh(paths[k], made[k]) for k in made}, **files}
