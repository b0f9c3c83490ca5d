"""The choices of the mesh modules' modes, declared once and light to import.

Contract
- The values each mode of :mod:`meshbake.mesh` accepts; the modules that
  implement them and the bake options (:mod:`meshbake.baking.options`) both
  read them from here. Imports nothing, so the CLI's ``--help`` can list them.
"""

VALID_SAMPLES = (1, 4, 9, 16)  # stratified samples per texel (meshbake.mesh.raster)
CONVENTIONS = ("opengl", "directx")  # green channel of a tangent-space map (meshbake.mesh.encode)
RAY_NORMAL_MODES = ("averaged", "mesh")  # meshbake.mesh.normals.ray_normals
UNWRAP_MODES = ("auto", "always", "never")  # meshbake.mesh.uv_unwrap.needs_unwrap
UDIM_MODES = ("auto", "on", "off")  # meshbake.mesh.udim.plan
TANGENT_METHODS = ("mikktspace", "lengyel", "file")  # meshbake.mesh.tangent_space
