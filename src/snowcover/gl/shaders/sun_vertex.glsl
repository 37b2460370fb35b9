#version 330 core
// A melt's sun per vertex (melt.py): 1 where the sun map (the sky pass drawn along the sun's
// light) sees the vertex, else 0. The occlusion map's own centre test with its biases, and no
// ring: the sun is a point, not a fall cone. Written by transform feedback, as vertex_snow.glsl;
// its twin for the read-back path is vertex_snow.sun_visibility.
#define SLOPE_FROM_DERIVATIVES 0
#define RING_SAMPLES 0
#define RIM_BLOCKER 0
#define PACKED_RING 0
#define HAS_CONTROL 0

#include "common.glsl"
#include "noise.glsl"
#include "exposure.glsl"

#if defined VERTEX_SHADER

uniform mat4 u_model;                // the mesh's object -> world (identity unless it moves)
uniform mat3 u_normal_matrix;        // its rotation, for normals

in vec3 in_position;
in vec3 in_snow_normal;              // the snow's normal (Mesh.snow_normals, or the shading normal)
out float out_sun;

void main() {
    vec3 sky = sky_coordinates((u_model * vec4(in_position, 1.0)).xyz);
    out_sun = exposure_share(sky, receiver_slope(sky, normalize(u_normal_matrix * in_snow_normal)));
}

#endif
