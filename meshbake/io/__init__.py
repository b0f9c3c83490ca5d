"""io: every reader and writer: OBJ (with MTL), PLY, STL, OFF, glTF/GLB, PNG, EXR.

``load.load_mesh`` turns any mesh file into one trimesh with what it carries (UVs, normals, parts,
materials and textures in ``metadata``): an OBJ through ``obj`` (its text cut into lines by
``obj_lines``, its faces parsed by ``obj_faces``), a glTF through ``gltf_read`` over
``gltf_container``; ``texture`` reads a texture's codes and makes its samplers. ``export``,
``gltf``, ``png`` and ``exr`` write. May import: meshbake.core, meshbake.mesh.
"""
