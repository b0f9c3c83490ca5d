"""pymeshlab, the optional GPL-3.0 extra: the one module of meshbake that imports it.

Contract
- ``require()`` imports pymeshlab or raises a one-line ``MeshbakeError``
  telling how to install it (``pip install "meshbake[meshlab]"``).
- ``quadric_edge_collapse(vertices, faces, target, keep_boundary,
  keep_topology, _unused=None) -> (vertices, faces)``: MeshLab's
  "Simplification: Quadric Edge Collapse Decimation"
  (``meshing_decimation_quadric_edge_collapse``) with optimal vertex
  placement, planar quadrics (flat regions keep well-shaped triangles) and
  normal preservation (no face flips); ``keep_boundary`` and
  ``keep_topology`` switch on its preserve-boundary and preserve-topology
  options. Arrays in (float64 (V, 3), int (F, 3)), arrays out.
- Licence: pymeshlab is GPL-3.0. meshbake itself stays MIT as long as this
  extra is not installed; a program that uses it is bound by the GPL.
"""

from __future__ import annotations

import numpy as np

from meshbake.core.errors import MeshbakeError

INSTALL_HINT = 'pip install "meshbake[meshlab]"'


def require():
    try:
        import pymeshlab
    except ImportError:
        raise MeshbakeError(f"the meshlab decimator needs pymeshlab (GPL-3.0), which is not installed: "
                            f"{INSTALL_HINT}, or use --decimator fast") from None
    return pymeshlab


def quadric_edge_collapse(vertices, faces, target, keep_boundary, keep_topology, _unused=None):
    pymeshlab = require()
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.ascontiguousarray(vertices, dtype=np.float64),
                               face_matrix=np.ascontiguousarray(faces, dtype=np.int32)))
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=int(target), preserveboundary=bool(keep_boundary), preservetopology=bool(keep_topology),
        preservenormal=True, optimalplacement=True, planarquadric=True, autoclean=True)
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), dtype=np.float64), np.asarray(m.face_matrix(), dtype=np.int64)
