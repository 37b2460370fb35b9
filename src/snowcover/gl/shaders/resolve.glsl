#version 330 core
// Deferred shading, pass 2 of 2: the snow of every covered pixel, once, from the G-buffer
// of gbuffer.glsl, drawn as one full-screen triangle at the far plane with the depth test
// "greater", so pixels where nothing was drawn are skipped by the early depth test.
// Why: meshes of a few pixels per triangle waste most of a CPU's (or GPU's) shading lanes
// on the edges of triangles; here every lane is a pixel. Same equations as surface.glsl;
// the paper's receiver slope (slope_bias = derivatives) comes from the plane that the
// geometry pass's screen derivatives spanned within the triangle (face_slope).
// Defines: WRITE_AOVS 1: also write the snow target (f_p, f_e, f_inc, coverage).
#ifndef WRITE_AOVS
#define WRITE_AOVS 1
#endif
#ifndef TIMELINE
#define TIMELINE 0                   // 1: a snowfall's coverage (surface_common.glsl)
#endif
// A screen derivative of f_e is kept only between pixels of one surface: the same mesh,
// the neighbour within this sine of the pixel's tangent plane, and no farther than this
// many pixel footprints (a footprint widened as the surface turns from the eye, down to
// a cosine of MIN_VIEW_COSINE). Elsewhere dE is 0.
#define SAME_SURFACE_SINE 0.5
#define SAME_SURFACE_FOOTPRINTS 4.0
#define MIN_VIEW_COSINE 0.05

uniform mat4 u_inverse_view_proj;    // camera clip space -> world
uniform vec2 u_viewport;             // image size, pixels
uniform vec3 u_eye;                  // camera position, world
uniform float u_pixel_angle;         // world size of a pixel per unit of distance from the eye
uniform sampler2D u_gbuffer_base;    // surface point xyz, coverage (mesh index + 1; 0: none)
uniform usampler2D u_gbuffer_surface; // packed normal, albedo, face plane (gbuffer.glsl)
uniform usampler2D u_gbuffer_snow_normal; // the snow's normal, packed (gbuffer.glsl)
#if TIMELINE
uniform sampler2D u_gbuffer_object;  // the point in its mesh's own space, R / τ
#endif

#include "common.glsl"
#include "noise.glsl"
#include "accumulation.glsl"

#if defined VERTEX_SHADER

void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 1.0, 1.0);
}

#elif defined FRAGMENT_SHADER

#include "exposure.glsl"
#include "snow.glsl"
#include "snow_terms.glsl"

layout(location = 0) out vec4 out_color;     // linear RGB, coverage
#if WRITE_AOVS
layout(location = 1) out vec4 out_snow;      // f_p, f_e, f_inc, coverage (mesh index + 1)
#endif

// The screen derivative d(f_e) along one axis, or 0 where the neighbour in the pixel
// quad is not on this surface (background, another mesh, or a jump across a silhouette).
// dbase, dcoverage, dmesh: the derivatives of the surface point, the coverage and the
// mesh index; footprint: the largest in-plane step one pixel may make, world units.
float surface_derivative(float dfe, vec3 dbase, float dcoverage, float dmesh, vec3 n, float footprint) {
    float step = length(dbase);
    bool same = dcoverage == 0.0 && dmesh == 0.0 && abs(dot(dbase, n)) <= SAME_SURFACE_SINE * step
                && step <= footprint;
    return same ? dfe : 0.0;
}

void main() {
    // (pixels that only complete a 2 x 2 quad past the image's edge read its last texel)
    ivec2 px = min(ivec2(gl_FragCoord.xy), ivec2(u_viewport) - 1);
    vec4 base = texelFetch(u_gbuffer_base, px, 0);
    uvec4 surface = texelFetch(u_gbuffer_surface, px, 0);
    vec3 n = oct_decode(unpack_snorm16x2(surface.x));
    // the snow's normal: the shading normal's bits where the mesh was not split at its creases
    uint packed_snow = texelFetch(u_gbuffer_snow_normal, px, 0).x;
    vec3 sn = packed_snow == surface.x ? n : oct_decode(unpack_snorm16x2(packed_snow));
    vec3 albedo = unpack_unorm8x4(surface.y).rgb;
    float mesh = float(surface.y >> 25u);          // the mesh's index mod 128
    bool unlit = ((surface.y >> 24u) & 1u) == 1u;
    vec3 sky = sky_coordinates(base.xyz);
#if SLOPE_FROM_DERIVATIVES
    // the paper's slope from screen derivatives: of the plane they spanned in the geometry pass
    vec2 plane = uintBitsToFloat(surface.zw);
    vec2 slope = plane.x < NO_FACE ? face_slope(oct_decode(plane), sn) : edge_on_slope(sn);
#else
    vec2 slope = receiver_slope(sky, sn);          // from the normal
#endif
    // towards the eye along this pixel's ray (as v_world lies on it in the forward pass)
    vec2 ndc = gl_FragCoord.xy / u_viewport * 2.0 - 1.0;
    vec4 near = u_inverse_view_proj * vec4(ndc, -1.0, 1.0);  // the ray's point on the near plane
    vec3 view_dir = NORMALIZE(u_eye - near.xyz / near.w);
    vec3 lit = unlit ? albedo * albedo : surface_color(albedo * albedo, n);  // stored as its square root

    vec3 noise_a, noise_b;
#if TIMELINE
    vec4 object = texelFetch(u_gbuffer_object, px, 0);
    vec3 f = snow_terms(object.xyz, sky, sn, slope, noise_a, noise_b);
#else
    vec3 f = snow_terms(base.xyz, sky, sn, slope, noise_a, noise_b);
#endif
    float fe = f.x, finc = f.y, fp = f.z;
    float footprint = SAME_SURFACE_FOOTPRINTS * u_pixel_angle * distance(u_eye, base.xyz)
                      / max(abs(dot(n, view_dir)), MIN_VIEW_COSINE);
    vec2 dfe = vec2(surface_derivative(dFdx(fe), dFdx(base.xyz), dFdx(base.w), dFdx(mesh), n, footprint),
                    surface_derivative(dFdy(fe), dFdy(base.xyz), dFdy(base.w), dFdy(mesh), n, footprint));
    vec3 snow = snow_color(n, view_dir, dfe, vector_noise(noise_a), vector_noise(noise_b));
#if TIMELINE
    float hours = exposure_time(fp, object.w);
    fp = coverage(fp, object.w);     // the blend and the AOV show the coverage
#else
    float hours = 1.0;
#endif
    out_color = vec4(blend(fp, snow, lit), hours);  // (alpha: a snowfall's exposure-time)
#if WRITE_AOVS
    out_snow = vec4(fp, fe, finc, base.w);
#endif
}

#endif
