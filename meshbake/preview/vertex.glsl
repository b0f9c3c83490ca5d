#version 330
// Shared vertex shader of every technique but displacement. Object space is world space.
uniform mat4 u_mvp;

in vec3 in_pos;
in vec3 in_normal;
in vec4 in_tangent;
in vec2 in_uv;

out vec3 v_pos;
out vec3 v_normal;
out vec4 v_tangent;
out vec2 v_uv;

void main() {
    v_pos = in_pos;
    v_normal = in_normal;   // not normalised here: the baker interpolates N and T raw
    v_tangent = in_tangent;
    v_uv = in_uv;
    gl_Position = u_mvp * vec4(in_pos, 1.0);
}
