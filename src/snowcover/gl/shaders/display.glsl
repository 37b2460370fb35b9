#version 330 core
// Show one of the renderer's targets on the screen: the final image (sRGB-encoded) or an
// intermediate as grey. Drawn as one full-screen triangle.
// u_mode: 0 colour, 1 f_p, 2 f_e, 3 f_inc, 4 thickness, 5 occlusion map, 6 control map.

#if defined VERTEX_SHADER

out vec2 v_uv;

void main() {
    vec2 corner = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    v_uv = corner;
    gl_Position = vec4(corner * 2.0 - 1.0, 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

uniform sampler2D u_color;      // linear RGB
uniform sampler2D u_snow;       // f_p, f_e, f_inc, coverage
uniform sampler2D u_normal;     // normal, thickness
uniform sampler2D u_sky_depth;  // occlusion map
uniform sampler2D u_control;    // control map
uniform int u_mode;
uniform float u_thickness_max;  // world units shown as white
in vec2 v_uv;
out vec4 out_color;

vec3 srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}

void main() {
    vec3 c;
    if (u_mode == 0) c = srgb(texture(u_color, v_uv).rgb);
    else if (u_mode <= 3) c = vec3(texture(u_snow, v_uv)[u_mode - 1]);
    else if (u_mode == 4) c = vec3(texture(u_normal, v_uv).a / max(u_thickness_max, 1e-12));
    else if (u_mode == 5) c = vec3(1.0 - texture(u_sky_depth, v_uv).r);
    else c = vec3(texture(u_control, v_uv).r);
    out_color = vec4(c, 1.0);
}

#endif
