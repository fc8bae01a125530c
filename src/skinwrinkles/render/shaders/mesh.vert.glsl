#version 330
// The deformed, displaced mesh: world-space position, normal, texture
// coordinates and the two fine-field shrinkages, passed to skin.frag. With the
// skin model (SKIN) also the ambient light per vertex: the studio sky's
// irradiance at the vertex normal (order-2 spherical harmonics, camera space)
// times the occlusion of the displaced mesh's concavity; per vertex, as a
// software rasteriser pays for every operation per fragment.
// (The renderer prepends the same #defines as to skin.frag.)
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
in float in_ao;            // concavity of the displaced mesh, [0, 1]
uniform vec3 sh_irr[9];    // irradiance / pi of the sky, order-2 spherical harmonics
uniform float occlusion_strength;
out vec4 v_ambient;        // rgb: sky irradiance / pi times the occlusion a

vec3 sky(vec3 n) {
    vec3 e = sh_irr[0] + sh_irr[1] * n.y + sh_irr[2] * n.z + sh_irr[3] * n.x;
#if QUALITY >= 1
    e += sh_irr[4] * (n.x * n.y) + sh_irr[5] * (n.y * n.z) + sh_irr[6] * (3.0 * n.z * n.z - 1.0)
       + sh_irr[7] * (n.x * n.z) + sh_irr[8] * (n.x * n.x - n.y * n.y);
#endif
    return max(e, vec3(0.0));
}
#endif

void main() {
    vec4 wp = m_model * vec4(in_position, 1.0);
    v_pos = wp.xyz;
    v_normal = mat3(m_model) * in_normal;
    v_uv = in_uv;
    v_shrink = in_shrink;
#ifdef SKIN
    // the sky is fixed to the camera, as the light is
    vec3 nc = normalize(mat3(m_view) * v_normal);
    float a = 1.0 - occlusion_strength * in_ao;
    v_ambient = vec4(sky(nc) * a, a);
#endif
    gl_Position = m_proj * m_view * wp;
}
