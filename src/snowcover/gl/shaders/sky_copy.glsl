#version 330 core
// A copy of an occlusion map's depth into another of the same size: one full-screen
// triangle writing each texel's depth. A snowfall draws the meshes that stay once into a
// map of their own, then per frame starts from its copy and draws only the moving ones.

#if defined VERTEX_SHADER

void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

uniform sampler2D u_depth;           // the map to copy, nearest filtering

void main() {
    gl_FragDepth = texelFetch(u_depth, ivec2(gl_FragCoord.xy), 0).r;
}

#endif
