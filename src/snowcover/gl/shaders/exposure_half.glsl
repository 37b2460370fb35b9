#version 330 core
// Deferred shading at half resolution (exposure_resolution = "half"): the raw exposure
// share of exposure.glsl (the ring of map fetches and the blocker search, the dearest part
// of the resolve) for one pixel in each 2 x 2 block of the G-buffer, as screen-space
// ambient occlusion is often found. resolve.glsl then brings it to every pixel with
// weights that keep to one surface (upsample_share below, EXPOSURE_HALF 1 there).
// The pixel taken is the block's first covered one (row by row), so a block that a
// silhouette crosses still has a sample on the surface it holds.
// Defines: MASK 1: only mark the blocks that hold a covered pixel, in depth (0: some, 1:
// none), so that the share pass, drawn at depth 1 with the depth test "greater", runs for
// those blocks alone (as the resolve skips the background).
#ifndef MASK
#define MASK 0
#endif

uniform ivec2 u_full_size;            // the G-buffer's size, pixels
uniform sampler2D u_gbuffer_base;     // surface point xyz, coverage (mesh index + 1; 0: none)
uniform usampler2D u_gbuffer_surface; // packed normal, slope, albedo (gbuffer.glsl)

#include "common.glsl"

#if defined VERTEX_SHADER

void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 1.0, 1.0);
}

#elif defined FRAGMENT_SHADER

#include "exposure.glsl"

#if MASK

void main() {
    ivec2 block = ivec2(gl_FragCoord.xy) * 2;
    float covered = 0.0;
    for (int k = 0; k < 4; ++k)
        covered = max(covered, texelFetch(u_gbuffer_base, min(block + ivec2(k & 1, k >> 1), u_full_size - 1), 0).w);
    gl_FragDepth = covered > 0.0 ? 0.0 : 1.0;
}

#else

layout(location = 0) out vec4 out_point;    // the sampled pixel's surface point xyz, share
layout(location = 1) out vec4 out_normal;   // its unit normal xyz, coverage (mesh index + 1; 0: none)

void main() {
    ivec2 block = ivec2(gl_FragCoord.xy) * 2;
    ivec2 px = block;
    vec4 base = vec4(0.0);
    for (int k = 0; k < 4; ++k) {  // the first covered pixel of the block
        ivec2 q = min(block + ivec2(k & 1, k >> 1), u_full_size - 1);
        vec4 b = texelFetch(u_gbuffer_base, q, 0);
        if (base.w == 0.0 && b.w > 0.0) {
            base = b;
            px = q;
        }
    }
    uvec4 surface = texelFetch(u_gbuffer_surface, px, 0);
    vec3 n = oct_decode(unpack_snorm16x2(surface.x));
    vec2 slope = uintBitsToFloat(surface.yz);
    out_point = vec4(base.xyz, exposure_share(sky_coordinates(base.xyz), slope));
    out_normal = vec4(n, base.w);
}

#endif
#endif
