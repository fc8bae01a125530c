#version 330
// The deformed, displaced mesh: world-space position, normal, texture
// coordinates and the two fine-field shrinkages, passed to skin.frag. With the
// skin model (SKIN) also the ambient light per vertex, computed on the CPU with
// the vertex's occlusion (renderer.Renderer._ambient): the studio sky's
// irradiance at the vertex normal times the occlusion of the displaced mesh's
// concavity. (The renderer prepends the same #defines as to skin.frag.)
uniform mat4 m_proj;
uniform mat4 m_view;
uniform mat4 m_model;

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in vec2 in_shrink;         // shrinkage s of fine field 1 and 2 (Equation 4)

out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
out vec2 v_shrink;

#ifdef SKIN
in vec4 in_ambient;        // rgb: sky irradiance / pi times the occlusion a
out vec4 v_ambient;
#endif

void main() {
    vec4 wp = m_model * vec4(in_position, 1.0);
    v_pos = wp.xyz;
    v_normal = mat3(m_model) * in_normal;
    v_uv = in_uv;
    v_shrink = in_shrink;
#ifdef SKIN
    v_ambient = in_ambient;
#endif
    gl_Position = m_proj * m_view * wp;
}
