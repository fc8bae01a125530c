#version 330
// Depth pass from the light for the shadow map.
uniform mat4 m_light;
uniform mat4 m_model;
in vec3 in_position;
void main() {
    gl_Position = m_light * m_model * vec4(in_position, 1.0);
}
