#version 330 core
// The sky pass (§4.1): scene depth seen along the snow direction with a parallel
// projection. Only depth is written; alpha-masked texels (leaf cards) are cut out.

#ifndef ALPHA_CUTOUT
#define ALPHA_CUTOUT 1               // 0 for opaque meshes: no texture read, no discard
#endif

uniform mat4 u_sky_matrix;
uniform mat4 u_model;                // the mesh's object -> world (identity unless it moves)

#if defined VERTEX_SHADER

in vec3 in_position;
#if ALPHA_CUTOUT
in vec2 in_uv;
in vec4 in_color;
out vec2 v_uv;
out float v_alpha;
#endif

void main() {
#if ALPHA_CUTOUT
    v_uv = in_uv;
    v_alpha = in_color.a;
#endif
    gl_Position = u_sky_matrix * (u_model * vec4(in_position, 1.0));
}

#elif defined FRAGMENT_SHADER

#if ALPHA_CUTOUT
uniform sampler2D u_albedo;
uniform float u_alpha_cutoff;        // cut out below this alpha
in vec2 v_uv;
in float v_alpha;
#endif

void main() {
#if ALPHA_CUTOUT
    if (v_alpha * textureLod(u_albedo, v_uv, 0.0).a < u_alpha_cutoff) discard;
#endif
}

#endif
