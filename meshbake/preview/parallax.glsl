// parallax: one offset with offset limiting (Welsh 2004): T_o = T_a + h_sb * eye_st,
// with h_sb in object units turned into UV units by the UV-to-object scale.
void main() {
    Frame f = bake_frame();
    vec3 e = eye_tangent(f);
    vec2 uv = v_uv + height_at(v_uv) * e.xy / u_uv_scale;
    emit(shade(detail_normal(uv, f), albedo(uv)));
}
