#version 330
// The deformed, displaced mesh: world-space position, normal, texture
// coordinates and the two fine-field shrinkages, passed to skin.frag.
uniform mat4 m_proj;
uniform mat4 m_view;
uniform mat4 m_model;

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in vec2 in_shrink;         // shrinkage s of fine field 1 and 2 (Equation 4)
in float in_ao;            // concavity of the displaced mesh (skin shading), [0, 1]

out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
out vec2 v_shrink;
out float v_ao;

void main() {
    vec4 wp = m_model * vec4(in_position, 1.0);
    v_pos = wp.xyz;
    v_normal = mat3(m_model) * in_normal;
    v_uv = in_uv;
    v_shrink = in_shrink;
    v_ao = in_ao;
    gl_Position = m_proj * m_view * wp;
}
