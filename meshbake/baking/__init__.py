"""baking: the bake pipeline, in the order the data flows.

settings -> inputs (load, unwrap, tangents, the textures read ahead) -> raster (texels) -> raycast / rays (the high's Embree scene,
where rays start and go) -> bands (per-texel records through the maps) -> finish (average, encode)
-> pad -> output (PNG/EXR, GLB, report); groups (bake groups) and budget (memory) beside them;
``pipeline.bake`` runs it and returns a ``result.BakeResult``. May import: meshbake.core, mesh, io,
remesh, height, preview (only for ``qa``, inside a function), maps.
"""
