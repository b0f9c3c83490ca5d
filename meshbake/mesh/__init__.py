"""mesh: geometry on arrays, with no files and no rays.

Vertex normals and shared positions, tangent frames (MikkTSpace, Lengyel), UV unwrapping (xatlas, in
a child process), UV rasterisation into texels, UDIM tiles, texture-coordinate transforms, topology,
normal encoding. May import: meshbake.core.
"""
