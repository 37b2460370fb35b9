#version 330 core
// The snow baked into a mesh's texture (export --bake): the surface drawn flat in its
// texture layout, each texel running the paper's f_e, f_inc, noise and blend (§3, §4) at
// its point on the surface, against the same occlusion map as a frame. What it writes is
// a base colour, not a picture: the surface's albedo blended with the snow's by f_p, unlit
// (the renderer that imports it does the lighting), and the coverage f_p.
// Defines: HAS_TEXTURE (a base-colour texture and uvs), as surface_common.glsl.
#ifndef HAS_TEXTURE
#define HAS_TEXTURE 1
#endif
#define SLOPE_FROM_DERIVATIVES 1       // derivatives in the texture's raster run along the surface too

uniform mat4 u_model;                // the mesh's pose (identity unless it moves)
uniform mat3 u_normal_matrix;

#include "common.glsl"
#include "noise.glsl"
#include "accumulation.glsl"

#if defined VERTEX_SHADER

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;                       // where the texture is read (the mesh's own uvs)
in vec2 in_bake_uv;                  // where the texel is written (the same, or an atlas's)
in vec4 in_color;
out vec3 v_world;
out vec3 v_object;
out vec3 v_normal;
out vec2 v_uv;
out vec4 v_color;

void main() {
    v_object = in_position;
    v_world = (u_model * vec4(in_position, 1.0)).xyz;
    v_normal = u_normal_matrix * in_normal;
    v_uv = in_uv;
    v_color = in_color;
    gl_Position = vec4(in_bake_uv * 2.0 - 1.0, 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

#include "exposure.glsl"
#include "snow_terms.glsl"

uniform sampler2D u_albedo;
uniform bool u_double_sided;
uniform vec3 u_snow_color;           // linear RGB

in vec3 v_world;
in vec3 v_object;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_color;

layout(location = 0) out vec4 out_color;     // blended linear base colour, the albedo's alpha
layout(location = 1) out vec4 out_cover;     // f_p

void main() {
#if HAS_TEXTURE
    vec4 albedo = v_color * texture(u_albedo, v_uv);
#else
    vec4 albedo = v_color;
#endif
    vec3 n = normalize(v_normal);
    if (u_double_sided && dot(n, u_snow_up) < 0.0) n = -n;  // the side the sky sees
    vec3 sky = sky_coordinates(v_world);
    vec3 noise_a, noise_b;
    float fp = snow_terms(v_object, sky, n, receiver_slope(sky, n), noise_a, noise_b).z;
    out_color = vec4(mix(albedo.rgb, u_snow_color, fp), albedo.a);
    out_cover = vec4(fp, fp, fp, 1.0);
}

#endif
