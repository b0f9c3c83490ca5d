#version 330
// Displacement: each vertex of the CPU-tessellated copy moves along its position-pooled
// normal by the height fetched from the height map (vertex texture fetch).
uniform mat4 u_mvp;
uniform sampler2D u_height_map;
uniform float u_height_scale;  // object units per unit of map value
uniform float u_height_mid;    // map value of zero height

in vec3 in_pos;
in vec3 in_normal;
in vec4 in_tangent;
in vec2 in_uv;
in vec3 in_dir;   // the bake's ray normal: pooled over vertices sharing a position
in vec2 in_duv;   // one UV per position, so the copies along a seam move together

out vec3 v_pos;
out vec3 v_normal;
out vec4 v_tangent;
out vec2 v_uv;

void main() {
    float h = (textureLod(u_height_map, in_duv, 0.0).r - u_height_mid) * u_height_scale;
    v_pos = in_pos + normalize(in_dir) * h;
    v_normal = in_normal;
    v_tangent = in_tangent;
    v_uv = in_uv;
    gl_Position = u_mvp * vec4(v_pos, 1.0);
}
