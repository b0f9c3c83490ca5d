// bump: the normal from the height map's finite differences, in the same frame as normal mapping.
void main() {
    emit(shade(to_world(height_normal_ts(v_uv), bake_frame()), albedo(v_uv)));
}
