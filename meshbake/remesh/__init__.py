"""remesh: new meshes from old: subdivision and decimation.

pymeshlab (GPL-3.0) is imported only in ``remesh.meshlab`` and only for ``decimator="meshlab"``, so the
rest of meshbake stays permissively licensable. May import: meshbake.core, meshbake.mesh, meshbake.io.
"""
