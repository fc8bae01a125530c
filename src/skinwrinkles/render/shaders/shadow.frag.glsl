#version 330
// Depth only: the depth attachment records the light-space depth.
void main() {
}
