"""height: height maps: to normals and back (Poisson), and displacement of a mesh by one.

May import: meshbake.core, meshbake.mesh, meshbake.io, meshbake.remesh.
"""
