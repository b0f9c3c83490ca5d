// phong: interpolated vertex normals, renormalised per pixel.
void main() {
    vec3 n = normalize(gl_FrontFacing ? v_normal : -v_normal);
    emit(shade(n, albedo(v_uv)));
}
