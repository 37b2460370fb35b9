#version 330 core
// Method 1's per-vertex snow (§4.1.1) computed on the GPU: a vertex stage that reads the
// occlusion map (which the paper's 2004 vertex programs could not) and writes f_e, f_inc
// and f_p of every vertex to a buffer by transform feedback. Same code as the fragment
// stage; the receiver slope comes from the normal (a vertex has no screen derivatives).
// With SUPPORT_WIDTH it also measures the width of the surface under each vertex that has
// snow (support.glsl, the twin of support.support_width, which the read-back path uses).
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
in vec3 in_snow_normal;              // the snow's normal (Mesh.snow_normals, or the shading normal)
out vec4 out_snow;                   // f_e, f_inc, f_p, support width (below)

#if SUPPORT_WIDTH
#include "support.glsl"
#endif

void main() {
    vec3 n = normalize(u_normal_matrix * in_snow_normal);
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
    float fp = prediction(fe, finc);
    float width = fp > 0.0 ? support_width(sky, n) : -1.0;  // no snow: nothing to limit
#else
    float width = -1.0;
#endif
    out_snow = vec4(fe, finc, prediction(fe, finc), width);
}

#endif
