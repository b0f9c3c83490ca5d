// pom: parallax occlusion mapping. March the view ray down through the height field, from
// its highest to its lowest height, and refine the first crossing by linear interpolation.
// More steps at grazing angles, where the ray crosses more texels.
uniform int u_min_steps;
uniform int u_max_steps;
uniform float u_height_lo;  // lowest and highest height the map can hold, object units
uniform float u_height_hi;

void main() {
    Frame f = bake_frame();
    vec3 e = eye_tangent(f);
    float ez = max(e.z, 0.05);  // keep the shift finite at the very edge
    vec2 per_height = e.xy / (ez * u_uv_scale);  // UV shift of the ray per object unit of height
    int steps = int(mix(float(u_max_steps), float(u_min_steps), clamp(e.z, 0.0, 1.0)));
    float dz = (u_height_hi - u_height_lo) / float(steps);
    float z_prev = u_height_hi;
    float d_prev = z_prev - height_at(v_uv + z_prev * per_height);
    float z_hit = u_height_lo;
    if (d_prev <= 0.0) z_hit = z_prev;
    for (int i = 1; i <= steps && d_prev > 0.0; ++i) {
        float z = u_height_hi - float(i) * dz;
        float d = z - height_at(v_uv + z * per_height);
        if (d <= 0.0) {
            z_hit = z_prev - dz * d_prev / (d_prev - d);
            break;
        }
        z_prev = z;
        d_prev = d;
    }
    vec2 uv = v_uv + z_hit * per_height;
    emit(shade(detail_normal(uv, f), albedo(uv)));
}
