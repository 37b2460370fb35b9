#version 330 core
// §6: pack the occlusion map's ring samples four to an RGBA texel, once per map, so
// the surface pass reads four of them in one fetch. Drawn as one full-screen triangle
// into RING_BLOCKS float targets of the map's size.
#ifndef RING_SAMPLES
#define RING_SAMPLES 8
#endif
#define RING_BLOCKS ((RING_SAMPLES + 3) / 4)

#if defined VERTEX_SHADER

void main() {
    vec2 corner = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(corner * 2.0 - 1.0, 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

uniform sampler2D u_sky_depth;
uniform ivec2 u_ring[RING_SAMPLES];
layout(location = 0) out vec4 out_block[RING_BLOCKS];

void main() {
    ivec2 size = textureSize(u_sky_depth, 0);
    ivec2 texel = ivec2(gl_FragCoord.xy);
    for (int b = 0; b < RING_BLOCKS; ++b) {
        vec4 v;
        for (int c = 0; c < 4; ++c) {
            int k = min(4 * b + c, RING_SAMPLES - 1);
            v[c] = texelFetch(u_sky_depth, clamp(texel + u_ring[k], ivec2(0), size - 1), 0).r;
        }
        out_block[b] = v;
    }
}

#endif
