#version 330 core
// Method 1's per-vertex snow (§4.1.1) computed on the GPU: a vertex stage that reads the
// occlusion map (which the paper's 2004 vertex programs could not) and writes f_e, f_inc
// and f_p of every vertex to a buffer by transform feedback. Same code as the fragment
// stage; the receiver slope comes from the normal (a vertex has no screen derivatives).
// With SUPPORT_WIDTH it also measures the width of the surface under the vertex, the
// twin of vertex_snow.support_width (which the read-back path uses).
#define SLOPE_FROM_DERIVATIVES 0
#ifndef SUPPORT_WIDTH
#define SUPPORT_WIDTH 0
#endif


#include "common.glsl"
#include "noise.glsl"
#include "accumulation.glsl"
#include "exposure.glsl"

#if defined VERTEX_SHADER

uniform mat4 u_model;                // the mesh's object -> world (identity unless it moves)
uniform mat3 u_normal_matrix;        // its rotation, for normals

in vec3 in_position;
in vec3 in_normal;
out vec4 out_snow;                   // f_e, f_inc, f_p, support width (below)

#if SUPPORT_WIDTH
// Probe rings round the vertex, whole texels: SUPPORT_DIRECTIONS offsets for each radius
// of vertex_snow.SUPPORT_PROBE_TEXELS, smallest radius first (rounded on the CPU, once).
uniform ivec2 u_support_offsets[SUPPORT_PROBES * SUPPORT_DIRECTIONS];
uniform float u_support_radii[SUPPORT_PROBES];  // texels
uniform float u_support_texel_world;            // one map texel, world units
uniform float u_support_tolerance;              // depth units off the plane still on it (radius <= 4 texels)
uniform float u_support_share;                  // vertex_snow.SUPPORT_SHARE

// World width of the surface under the vertex: twice the largest radius at which at
// least u_support_share of the ring's samples lie on the vertex's plane in the map; one
// texel where even the first ring falls off; -1 where the widest ring holds (no limit).
float support_width(vec3 sky, vec3 normal) {
    ivec2 size = textureSize(u_sky_depth, 0);
    ivec2 texel = clamp(ivec2(sky.xy * vec2(size)), ivec2(0), size - 1);
    vec2 g = receiver_slope(sky, normal);
    float width = u_support_texel_world;
    for (int i = 0; i < SUPPORT_PROBES; ++i) {
        float r = u_support_radii[i];
        float on = 0.0;
        for (int k = 0; k < SUPPORT_DIRECTIONS; ++k) {
            ivec2 o = u_support_offsets[i * SUPPORT_DIRECTIONS + k];
            float plane = sky.z + dot(g, vec2(o) * u_sky_texel);
            float d = texelFetch(u_sky_depth, clamp(texel + o, ivec2(0), size - 1), 0).r;
            on += abs(d - plane) <= u_support_tolerance * max(1.0, r / 4.0) ? 1.0 : 0.0;
        }
        if (on < u_support_share * float(SUPPORT_DIRECTIONS)) return width;
        width = 2.0 * r * u_support_texel_world;
    }
    return -1.0;
}
#endif

void main() {
    vec3 n = normalize(u_normal_matrix * in_normal);
    vec3 p = in_position * u_noise_frequency;  // the noise rides with the mesh
    vec3 sky = sky_coordinates((u_model * vec4(in_position, 1.0)).xyz);
    vec3 noise = octave_noise(p);
#if NOISE_LOOKUPS == 2
    vec3 noise_b = octave_noise(p + u_noise_offset);
#else
    vec3 noise_b = noise;
#endif
    float finc = inclination(n, scalar_noise(noise));
    float fe = exposure(sky, n, scalar_noise(noise_b));
#if SUPPORT_WIDTH
    float width = support_width(sky, n);
#else
    float width = -1.0;
#endif
    out_snow = vec4(fe, finc, prediction(fe, finc), width);
}

#endif
