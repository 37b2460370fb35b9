#version 430 core
// The splat pass: each Gaussian drawn as an instanced quad over its projected footprint
// (EWA splatting, as 3D Gaussian Splatting's rasteriser: the 3D covariance carried to the
// image by the projection's Jacobian, plus a low-pass of LOW_PASS_PX2), front to back in
// the order the CPU sorted them, composited with the "under" operator.
//
// Per pixel, after Gaussians i = 1..k: T = prod (1 - a_i) (the light still passing),
// C = sum c_i a_i T_(i-1). The surface a pixel sees is the Gaussian at which the
// accumulated opacity 1 - T first reaches 1/2 (the median depth): its point, normal,
// depth and snow depth are what the position and normal targets keep; the snow's terms
// (f_p, f_e, f_inc) are weighted a T, as the colour is, over the Gaussians that are no
// floaters (with FETCH: the core-GL way weighs floaters in too).
//
// FETCH 1 (GL_EXT_shader_framebuffer_fetch: Mesa, llvmpipe) reads the pixel's sums so far
// and finds that Gaussian exactly; FETCH 0 (core GL) blends every target the same way, so
// the point, normal and depth are the opacity-weighted means instead (the CPU divides).
// SKY 1: the occlusion map's parallel projection; only (1 - T, the median depth) is kept.

#ifndef FETCH
#define FETCH 1
#endif
#ifndef SKY
#define SKY 0
#endif
#ifndef AOVS
#define AOVS 1                       // 0: the colour target alone (a picture without intermediates)
#endif
#ifndef SH_COEFFS
#define SH_COEFFS 1                  // spherical-harmonic coefficients a channel: 1, 4, 9, 16
#endif
#ifndef MEDIAN
#define MEDIAN 0.5                   // the accumulated opacity at which a pixel meets its surface
#endif
#define LOW_PASS_PX2 0.3             // pixels^2 added to the footprint (anti-aliasing, as 3DGS)
#define ALPHA_MAX 0.99               // a Gaussian's opacity at a pixel is capped here (as 3DGS)
#define ALPHA_MIN (1.0 / 255.0)      // fainter than this is drawn as nothing
#define T_MIN 1e-4                   // a pixel letting less light through takes no more Gaussians
#define MIN_EIGEN_PX2 0.1            // the footprint's smaller variance at least this, pixels^2
#define PLANE_REACH_SIGMAS 3.0       // a pixel's depth on the Gaussian's plane stays this near its centre's
#define EDGE_FOV 1.3                 // the Jacobian is taken no further out than this x the view's edge

#if FETCH
#extension GL_EXT_shader_framebuffer_fetch : require
#endif

layout(std430, binding = 0) readonly buffer Means { vec4 g_mean[]; };      // xyz world, opacity
layout(std430, binding = 1) readonly buffer Shapes { vec4 g_shape[]; };    // quaternion (w x y z), axis lengths
layout(std430, binding = 2) readonly buffer Order { uint g_order[]; };     // front to back
#if !SKY
layout(std430, binding = 3) readonly buffer Terms { vec4 g_terms[]; };     // f_p f_e f_inc thickness (< 0: a floater)
layout(std430, binding = 5) readonly buffer Harmonics { float g_sh[]; };   // SH_COEFFS x 3 a Gaussian
#endif

uniform mat4 u_view;                 // world -> view (the camera's), or world -> sky clip (SKY)
uniform mat4 u_proj;                 // view -> clip (identity with SKY)
uniform vec2 u_size;                 // target size, pixels
#if !SKY
uniform vec3 u_eye;                  // camera position, world
uniform mat3 u_sh_frame;             // world -> the file's axes, where the SH were fitted
#endif

#if defined VERTEX_SHADER

out vec2 v_offset;                   // this corner in the footprint's own axes, in sigmas
flat out float v_opacity;
flat out vec3 v_mean;                // in view space (SKY: sky clip space)
flat out vec3 v_normal;              // in the same space, not normalised
flat out float v_depth_reach;        // how far the plane's depth may stray from the centre's
#if !SKY
out vec3 v_color;
flat out vec4 v_terms;
flat out vec3 v_world_normal;
#endif

const vec2 CORNERS[4] = vec2[4](vec2(-1.0, -1.0), vec2(1.0, -1.0), vec2(-1.0, 1.0), vec2(1.0, 1.0));

#if !SKY
vec3 sh_color(uint i, vec3 d) {
    // the view-dependent colour in the file's axes; the basis constants of real SH, degree 0-3
    uint b = i * uint(SH_COEFFS * 3);
    vec3 c = 0.28209479 * vec3(g_sh[b], g_sh[b + 1u], g_sh[b + 2u]);
#if SH_COEFFS > 1
    float x = d.x, y = d.y, z = d.z;
    float k[16];
    k[1] = -0.48860251 * y; k[2] = 0.48860251 * z; k[3] = -0.48860251 * x;
#if SH_COEFFS > 4
    float xx = x * x, yy = y * y, zz = z * z;
    k[4] = 1.09254843 * x * y; k[5] = -1.09254843 * y * z; k[6] = 0.31539157 * (2.0 * zz - xx - yy);
    k[7] = -1.09254843 * x * z; k[8] = 0.54627422 * (xx - yy);
#if SH_COEFFS > 9
    k[9] = -0.59004359 * y * (3.0 * xx - yy); k[10] = 2.89061144 * x * y * z;
    k[11] = -0.45704580 * y * (4.0 * zz - xx - yy); k[12] = 0.37317633 * z * (2.0 * zz - 3.0 * xx - 3.0 * yy);
    k[13] = -0.45704580 * x * (4.0 * zz - xx - yy); k[14] = 1.44530572 * z * (xx - yy);
    k[15] = -0.59004359 * x * (xx - 3.0 * yy);
#endif
#endif
    for (int j = 1; j < SH_COEFFS; ++j) {
        uint o = b + uint(3 * j);
        c += k[j] * vec3(g_sh[o], g_sh[o + 1u], g_sh[o + 2u]);
    }
#endif
    return max(c + 0.5, 0.0);
}
#endif

void main() {
    uint i = g_order[gl_InstanceID];
    vec4 mo = g_mean[i];
    // the world covariance R S S^T R^T, R the unit quaternion's rotation (columns: the axes)
    vec4 q = g_shape[2u * i];
    vec3 scale = g_shape[2u * i + 1u].xyz;
    float qw = q.x, qx = q.y, qy = q.z, qz = q.w;
    mat3 rot = mat3(1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy + qw * qz), 2.0 * (qx * qz - qw * qy),
                    2.0 * (qx * qy - qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz + qw * qx),
                    2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy));
    mat3 m = rot * mat3(scale.x, 0.0, 0.0, 0.0, scale.y, 0.0, 0.0, 0.0, scale.z);
    mat3 cov = m * transpose(m);
    vec3 t = (u_view * vec4(mo.xyz, 1.0)).xyz;
    mat3 w = mat3(u_view);
    mat3x2 jw;                       // d(pixel) / d(world), 2 rows x 3 columns
    vec2 centre;                     // the mean, pixels
#if SKY
    // a parallel projection: d(pixel)/d(world) is the matrix's first two rows, in pixels
    jw = mat3x2(w[0].xy * 0.5 * u_size, w[1].xy * 0.5 * u_size, w[2].xy * 0.5 * u_size);
    centre = (t.xy * 0.5 + 0.5) * u_size;
    v_mean = t;
#else
    float tz = -t.z;
    vec2 focal = vec2(u_proj[0][0], u_proj[1][1]) * 0.5 * u_size;
    if (tz <= 1e-4) { gl_Position = vec4(0.0, 0.0, 2.0, 1.0); return; }  // behind: nothing
    vec2 edge = EDGE_FOV / vec2(u_proj[0][0], u_proj[1][1]);
    vec2 txy = clamp(t.xy / tz, -edge, edge) * tz;
    // the perspective's Jacobian at t (view space looks down -z): rows d(px, py)/d(t)
    mat3x2 j = mat3x2(vec2(focal.x / tz, 0.0), vec2(0.0, focal.y / tz),
                      vec2(focal.x * txy.x / (tz * tz), focal.y * txy.y / (tz * tz)));
    jw = j * w;
    vec4 clip = u_proj * vec4(t, 1.0);
    centre = (clip.xy / clip.w * 0.5 + 0.5) * u_size;
    v_mean = t;
#endif
    mat2 s = mat2(jw * cov * transpose(jw));
    float a = s[0][0] + LOW_PASS_PX2, b = s[0][1], c = s[1][1] + LOW_PASS_PX2;
    float mid = 0.5 * (a + c), r = sqrt(max(0.25 * (a - c) * (a - c) + b * b, 0.0));
    float l1 = mid + r, l2 = max(mid - r, MIN_EIGEN_PX2);
    vec2 e1 = abs(b) > 1e-12 ? normalize(vec2(b, l1 - a)) : (a >= c ? vec2(1.0, 0.0) : vec2(0.0, 1.0));
    vec2 e2 = vec2(-e1.y, e1.x);
    // out to where the Gaussian falls to ALPHA_MIN: sqrt(2 ln(opacity / ALPHA_MIN)) sigmas
    float reach = sqrt(2.0 * log(max(mo.w / ALPHA_MIN, 1.0)));
    vec2 corner = CORNERS[gl_VertexID];
    v_offset = corner * reach;
    v_opacity = reach > 0.0 ? mo.w : 0.0;
    vec2 px = centre + v_offset.x * sqrt(l1) * e1 + v_offset.y * sqrt(l2) * e2;
    float scale_reach = PLANE_REACH_SIGMAS * max(max(scale.x, scale.y), scale.z);
#if SKY
    v_normal = vec3(0.0);
    v_depth_reach = 0.0;
    gl_Position = vec4(px / u_size * 2.0 - 1.0, clamp(t.z, -1.0, 1.0), 1.0);
#else
    // the normal: the shortest axis
    vec3 n = scale.x <= scale.y && scale.x <= scale.z ? rot[0] : (scale.y <= scale.z ? rot[1] : rot[2]);
    v_world_normal = dot(n, u_eye - mo.xyz) < 0.0 ? -n : n;   // turned to the camera
    v_normal = w * v_world_normal;
    v_depth_reach = scale_reach;
    v_color = sh_color(i, u_sh_frame * normalize(mo.xyz - u_eye));
    v_terms = g_terms[i];
    gl_Position = vec4((px / u_size * 2.0 - 1.0) * clip.w, clip.z, clip.w);
#endif
}

#elif defined FRAGMENT_SHADER

in vec2 v_offset;
flat in float v_opacity;
flat in vec3 v_mean;
flat in vec3 v_normal;
flat in float v_depth_reach;
#if !SKY
in vec3 v_color;
flat in vec4 v_terms;
flat in vec3 v_world_normal;
uniform mat4 u_view_inverse;
#endif

#if FETCH
#if SKY
layout(location = 0) inout vec4 o_sky;        // median depth (0 near the sky, 1 far), 1 - T
#else
layout(location = 0) inout vec4 o_color;      // sum c a T (display values), 1 - T
#if AOVS
layout(location = 1) inout vec4 o_snow;       // sum (f_p, f_e, f_inc) a T over surfaces; sum a T of them
layout(location = 2) inout vec4 o_position;   // world point, view depth of the median Gaussian
layout(location = 3) inout vec4 o_normal;     // its normal and the snow's depth on it
#endif
#endif
#else
#if SKY
layout(location = 0) out vec4 o_sky;          // (a d, ., ., a): sum a T d, 1 - T
#else
layout(location = 0) out vec4 o_color;
#if AOVS
layout(location = 1) out vec4 o_snow;
layout(location = 2) out vec4 o_position;
layout(location = 3) out vec4 o_normal;
#endif
#endif
#endif

void main() {
    float a = min(ALPHA_MAX, v_opacity * exp(-0.5 * dot(v_offset, v_offset)));
    if (a < ALPHA_MIN)
        discard;
#if SKY
    // parallel rays along -z of sky clip space; the centre's depth (the map's footprint is
    // texels a side wide, a Gaussian's tilt within it matters little)
    float d = clamp(v_mean.z * 0.5 + 0.5, 0.0, 1.0);
#if FETCH
    float acc = o_sky.y;
    if (acc >= MEDIAN)               // the median is found: what lies below cannot move it
        discard;
    float w = a * (1.0 - acc);
    o_sky = vec4(acc + w >= MEDIAN ? d : o_sky.x, acc + w, 0.0, 0.0);
#else
    o_sky = vec4(a * d, 0.0, 0.0, a);
#endif
#else
#if AOVS
    vec2 ndc = gl_FragCoord.xy / u_size * 2.0 - 1.0;
    // the pixel's ray in view space, at view depth 1 (an off-centre projection's too)
    vec3 dir = vec3((ndc.x + u_proj[2][0]) / u_proj[0][0], (ndc.y + u_proj[2][1]) / u_proj[1][1], -1.0);
    // the depth of the Gaussian's own plane at this pixel, within its reach of the centre's
    float depth = -v_mean.z;
    float facing = dot(v_normal, dir);
    if (abs(facing) > 1e-3 * length(v_normal) * length(dir)) {
        float t = dot(v_normal, v_mean) / facing;
        depth = clamp(t, depth - v_depth_reach, depth + v_depth_reach);
    }
    vec3 world = (u_view_inverse * vec4(dir * depth, 1.0)).xyz;
#endif
#if FETCH
    float acc = o_color.a;
    if (1.0 - acc < T_MIN)
        discard;
    float w = a * (1.0 - acc);
    o_color += vec4(v_color * w, w);
#if AOVS
    if (v_terms.w >= 0.0)            // a floater in front hides no snow from the snow's terms
        o_snow += vec4(v_terms.xyz, 1.0) * w;
    if (acc < MEDIAN && acc + w >= MEDIAN) {
        o_position = vec4(world, depth);
        o_normal = vec4(v_world_normal, max(v_terms.w, 0.0));
    }
#endif
#else
    o_color = vec4(v_color * a, a);
#if AOVS
    o_snow = vec4(v_terms.xyz * a, a);
    o_position = vec4(world * a, a);
    o_normal = vec4(v_world_normal * a, a);
#endif
#endif
#endif
}

#endif
