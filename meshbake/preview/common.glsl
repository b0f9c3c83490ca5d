// Shared by every technique's fragment shader: the renderer puts it after #version.
in vec3 v_pos;
in vec3 v_normal;
in vec4 v_tangent;
in vec2 v_uv;
out vec4 f_color;

uniform vec3 u_eye;
uniform vec3 u_light;          // unit direction from the surface toward the light
uniform int u_albedo_mode;     // 0 plain colour, 1 UV checker, 2 texture
uniform vec3 u_albedo_color;
uniform sampler2D u_albedo_tex;
uniform sampler2D u_normal_map;
uniform sampler2D u_height_map;
uniform bool u_has_normal_map;
uniform sampler2D u_ao_map;     // baked ambient occlusion (red), multiplies the ambient term
uniform bool u_has_ao_map;
uniform vec2 u_height_texel;   // (1 / W, 1 / H) of the height map
uniform float u_height_scale;  // object units per unit of map value
uniform float u_height_mid;    // map value of zero height
uniform vec2 u_uv_scale;       // object units per unit of u and of v

const float AMBIENT = 0.12;
const float DIFFUSE = 0.88;
const float SPECULAR = 0.3;
const float SHININESS = 48.0;
const float CHECKS = 8.0;

struct Frame { vec3 T; vec3 B; vec3 N; };

// The baker's frame: N and T interpolated, not normalised, B = w cross(N, T).
Frame bake_frame() {
    vec3 N = gl_FrontFacing ? v_normal : -v_normal;
    float w = v_tangent.w < 0.0 ? -1.0 : 1.0;
    return Frame(v_tangent.xyz, w * cross(N, v_tangent.xyz), N);
}

// Orthonormal copy, to measure the eye vector in tangent space.
Frame unit_frame(Frame f) {
    vec3 N = normalize(f.N);
    vec3 T = normalize(f.T - N * dot(N, f.T));
    vec3 B = cross(N, T);
    return Frame(T, dot(B, f.B) < 0.0 ? -B : B, N);
}

vec3 to_world(vec3 ts, Frame f) {
    return normalize(ts.x * f.T + ts.y * f.B + ts.z * f.N);
}

vec3 eye_tangent(Frame f) {
    Frame u = unit_frame(f);
    vec3 V = normalize(u_eye - v_pos);
    return vec3(dot(V, u.T), dot(V, u.B), dot(V, u.N));
}

vec3 map_normal(vec2 uv, Frame f) {
    return to_world(texture(u_normal_map, uv).rgb * 2.0 - 1.0, f);
}

float height_at(vec2 uv) {
    return (texture(u_height_map, uv).r - u_height_mid) * u_height_scale;
}

// Central differences over one texel, as height_to_normal, divided into object slopes.
vec3 height_normal_ts(vec2 uv) {
    vec2 d = u_height_texel;
    float gx = (height_at(uv + vec2(d.x, 0.0)) - height_at(uv - vec2(d.x, 0.0))) / (2.0 * d.x * u_uv_scale.x);
    float gy = (height_at(uv + vec2(0.0, d.y)) - height_at(uv - vec2(0.0, d.y))) / (2.0 * d.y * u_uv_scale.y);
    return normalize(vec3(-gx, -gy, 1.0));
}

// The shading normal of the offset techniques: the normal map when there is one, else the height's.
vec3 detail_normal(vec2 uv, Frame f) {
    return u_has_normal_map ? map_normal(uv, f) : to_world(height_normal_ts(uv), f);
}

vec3 albedo(vec2 uv) {
    if (u_albedo_mode == 1) {
        vec2 c = floor(uv * CHECKS);
        return mod(c.x + c.y, 2.0) < 0.5 ? vec3(0.85, 0.85, 0.82) : vec3(0.25, 0.32, 0.55);
    }
    if (u_albedo_mode == 2) return texture(u_albedo_tex, uv).rgb;
    return u_albedo_color;
}

// Phong: diffuse max(N.L, 0), specular max(N.H, 0)^shininess, directional light.
vec3 shade(vec3 n, vec3 base) {
    vec3 V = normalize(u_eye - v_pos);
    float ndl = max(dot(n, u_light), 0.0);
    float spec = ndl > 0.0 ? pow(max(dot(n, normalize(u_light + V)), 0.0), SHININESS) : 0.0;
    float ao = u_has_ao_map ? texture(u_ao_map, v_uv).r : 1.0;
    return base * (AMBIENT * ao + DIFFUSE * ndl) + SPECULAR * spec;
}

void emit(vec3 c) {
    f_color = vec4(clamp(c, 0.0, 1.0), 1.0);
}
