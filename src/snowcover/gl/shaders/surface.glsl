#version 330 core
// The forward surface pass: the scene from the camera with the paper's snow (§3, §4),
// every fragment shaded as it is drawn, as in the paper. The switches and the vertex
// stage are in surface_common.glsl; the deferred alternative is gbuffer.glsl + resolve.glsl.

#include "surface_common.glsl"

#if defined FRAGMENT_SHADER

#include "exposure.glsl"
#include "snow.glsl"
#include "snow_terms.glsl"

layout(location = 0) out vec4 out_color;     // linear RGB (alpha: exposure-time with TIMELINE, f_p in LAYER 2)
#if WRITE_AOVS
layout(location = 1) out vec4 out_snow;      // f_p, f_e, f_inc, coverage (mesh index + 1; 0: none)
layout(location = 2) out vec4 out_position;  // world xyz, view depth
layout(location = 3) out vec4 out_normal;    // world unit normal, snow thickness
#endif

void main() {
    vec4 albedo = material();
    vec3 n = shading_normal();
    vec3 view_dir = NORMALIZE(u_eye - v_world);
    vec3 lit = u_unlit ? albedo.rgb : surface_color(albedo.rgb, n);  // unlit: the colour as it is

#if SNOW
    vec3 noise_a, noise_b;
    vec3 sky = sky_coordinates(v_base);
    vec3 sn = snow_normal();
#if SLOPE_FROM_DERIVATIVES
    // (a skirt's surface under the snow is its crease's edge alone: no plane to take)
    vec2 slope = u_skirt ? edge_on_slope(sn) : receiver_slope(sky, sn);
#else
    vec2 slope = receiver_slope(sky, sn);
#endif
    vec3 f = snow_terms(v_object, sky, sn, slope, noise_a, noise_b);
    float fe = f.x, finc = f.y, fp = f.z;
#if TIMELINE
    float hours = exposure_time(fp, v_residual);
    fp = coverage(fp, v_residual);   // from here on the blend and the AOV show the coverage
#else
    float hours = 1.0;
#endif
    vec3 snow = snow_color(n, view_dir, vec2(dFdx(fe), dFdy(fe)), vector_noise(noise_a), vector_noise(noise_b));
#if LAYER == 1
    out_color = vec4(lit, 1.0);
#elif LAYER == 2
    // the snow, blended over LAYER 1 by its alpha: f_p C_s + (1 - f_p) C_n, as method 1. The
    // paper's alpha is f_e over a layer of f_inc of snow; f_p = f_e · f_inc is the same where
    // f_inc <= 1, and keeps the snow's amount right (and in range) where the noise lifts f_inc past 1
    out_color = vec4(snow, fp);
#else
    out_color = vec4(blend(fp, snow, lit), hours);  // (alpha: a snowfall's exposure-time)
#endif
#else
    float fe = 0.0, finc = 0.0, fp = 0.0;
    vec3 r = reflect(-u_light_dir, n);
    out_color = vec4(u_unlit ? lit : lit + 0.1 * pow(max(dot(r, view_dir), 0.0), 32.0) * u_light_color, 1.0);
#endif

#if WRITE_AOVS
    out_snow = vec4(fp, fe, finc, float(u_mesh_index + 1u));
    out_position = vec4(v_world, dot(v_world - u_eye, u_eye_forward));
#if LAYER == 1
    out_normal = vec4(n, u_thickness * fp);  // method 2: the layer's depth where it shows
#else
    out_normal = vec4(n, v_thickness);
#endif
#endif
}

#endif
