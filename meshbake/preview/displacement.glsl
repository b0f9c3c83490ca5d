// displacement (fragment): the vertex shader moved the surface; shade it with the normal map,
// or without one the height map's own normal, in the undisplaced frame the maps were baked in.
void main() {
    emit(shade(detail_normal(v_uv, bake_frame()), albedo(v_uv)));
}
