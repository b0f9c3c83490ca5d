// normal: tangent-space normal mapping, decoded in the baker's per-pixel frame, lit in world space.
void main() {
    emit(shade(map_normal(v_uv, bake_frame()), albedo(v_uv)));
}
