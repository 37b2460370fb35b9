// What the forward surface pass (surface.glsl) and the deferred geometry pass
// (gbuffer.glsl) share: the switches, the vertex stage (with method 1 and 2's
// displacement), and the material of a fragment.
// Defines:
//   WRITE_AOVS  1: also write f_p/f_e/f_inc, position and normal targets
//   SNOW        0: plain Phong surfaces, the benchmark's floor
//   DISPLACE    0: none; 1: method 1 (§4.1.1), offset attribute from the per-vertex snow;
//               2: method 2 (§4.1.2), offset by f_inc computed here
//   LAYER       0: one pass; 1: method 2's first pass (surfaces without snow);
//               2: method 2's snow layer (colour with f_e as alpha, blended over pass 1)
// Per mesh (so a mesh pays only for what it has; llvmpipe runs both sides of a branch):
//   HAS_TEXTURE    1: a base-colour texture and uvs
//   ALPHA_CUTOUT   1: glTF MASK cut-outs (a shader that can discard loses early depth tests)
//   VERTEX_COLORS  1: colours vary per vertex; 0: one colour for the mesh, u_color
// A snowfall's instant (snowfall.py):
//   TIMELINE    1: the coverage is the accumulated one, clamp(f_p T/τ + R/τ, 0, 1), with R
//               the per-vertex residual attribute; 0: the paper's single frame, f_p
#ifndef WRITE_AOVS
#define WRITE_AOVS 1
#endif
#ifndef SNOW
#define SNOW 1
#endif
#ifndef DISPLACE
#define DISPLACE 0
#endif
#ifndef LAYER
#define LAYER 0
#endif
#ifndef HAS_TEXTURE
#define HAS_TEXTURE 1
#endif
#ifndef ALPHA_CUTOUT
#define ALPHA_CUTOUT 1
#endif
#ifndef VERTEX_COLORS
#define VERTEX_COLORS 1
#endif
#ifndef TIMELINE
#define TIMELINE 0
#endif

uniform mat4 u_view_proj;
uniform vec3 u_eye;                  // camera position, world
uniform vec3 u_eye_forward;          // camera viewing direction, unit
uniform float u_thickness;           // snow depth where f_p = 1, world units
uniform mat4 u_model;                // the mesh's object -> world (identity unless it moves)
uniform mat3 u_normal_matrix;        // its rotation, for normals

#include "common.glsl"
#include "noise.glsl"
#include "accumulation.glsl"

#if defined VERTEX_SHADER

in vec3 in_position;
in vec3 in_normal;
in vec3 in_snow_normal;              // the snow's normal (Mesh.snow_normals, or in_normal again)
#if HAS_TEXTURE
in vec2 in_uv;
#endif
#if VERTEX_COLORS
in vec4 in_color;
#endif
#if DISPLACE == 1
in vec3 in_offset;                   // f_p times a unit direction, per vertex, object space
#endif
#if TIMELINE
in float in_residual;                // R / τ: how the past differed from now, per vertex
out float v_residual;
#endif

out vec3 v_world;                    // displaced position
out vec3 v_base;                     // position on the surface, where the snow lies
out vec3 v_object;                   // that point in the mesh's own space: the noise rides with it
out vec3 v_normal;
out vec3 v_snow_normal;
#if HAS_TEXTURE
out vec2 v_uv;
#endif
#if VERTEX_COLORS
out vec4 v_color;
#endif
#if WRITE_AOVS
out float v_thickness;
#endif

void main() {
#if DISPLACE == 1
    vec3 offset = u_thickness * in_offset;
#elif DISPLACE == 2
    vec3 n = NORMALIZE(in_snow_normal);
    float finc = inclination(NORMALIZE(u_normal_matrix * in_snow_normal),
                             scalar_noise(octave_noise(in_position * u_noise_frequency)));
    vec3 offset = u_thickness * clamp(finc, 0.0, 1.0) * n;
#else
    vec3 offset = vec3(0.0);
#endif
    v_object = in_position;
    v_base = (u_model * vec4(in_position, 1.0)).xyz;
    v_world = (u_model * vec4(in_position + offset, 1.0)).xyz;
#if WRITE_AOVS
    v_thickness = length(offset);
#endif
#if TIMELINE
    v_residual = in_residual;
#endif
    v_normal = u_normal_matrix * in_normal;
    v_snow_normal = u_normal_matrix * in_snow_normal;
#if HAS_TEXTURE
    v_uv = in_uv;
#endif
#if VERTEX_COLORS
    v_color = in_color;
#endif
    gl_Position = u_view_proj * vec4(v_world, 1.0);
}

#elif defined FRAGMENT_SHADER

uniform sampler2D u_albedo;          // base-colour texture, sRGB-decoded by the sampler
uniform float u_alpha_cutoff;        // cut out below this alpha (ALPHA_CUTOUT)
uniform vec4 u_color;                // the mesh's linear RGBA colour (VERTEX_COLORS 0)
uniform bool u_double_sided;
uniform bool u_unlit;                // the colour shows as it is, no light (a photograph's; glTF KHR_materials_unlit)
uniform uint u_mesh_index;           // which mesh of the scene, in scene order (the instance id)
// drawing the mesh's skirts (Mesh.skirts): the steps between a crease's sides, whose surface
// under the snow is the crease's edge alone, so the receiver slope comes from the normal
uniform bool u_skirt;

in vec3 v_world;
in vec3 v_base;
in vec3 v_object;
in vec3 v_normal;
in vec3 v_snow_normal;
#if TIMELINE
in float v_residual;
#endif
#if HAS_TEXTURE
in vec2 v_uv;
#endif
#if VERTEX_COLORS
in vec4 v_color;
#endif
#if WRITE_AOVS
in float v_thickness;
#endif

// The fragment's linear albedo; cut-out fragments are discarded here.
vec4 material() {
#if VERTEX_COLORS
    vec4 color = v_color;
#else
    vec4 color = u_color;
#endif
#if HAS_TEXTURE
    vec4 albedo = color * texture(u_albedo, v_uv);
#else
    vec4 albedo = color;
#endif
#if ALPHA_CUTOUT
    // cut-outs test the full-resolution alpha: mipmaps would average leaves away
#if HAS_TEXTURE
    float coverage = color.a * textureLod(u_albedo, v_uv, 0.0).a;
#else
    float coverage = color.a;
#endif
    if (coverage < u_alpha_cutoff) discard;
#endif
    return albedo;
}

// The unit shading normal, turned towards the viewer on double-sided back faces.
vec3 shading_normal() {
    vec3 n = NORMALIZE(v_normal);
    return (u_double_sided && !gl_FrontFacing) ? -n : n;
}

// The unit normal the snow's terms read (its inclination, a slope from the normal), turned
// as the shading normal is: the mesh's snow normal, where it was split at its creases, else
// the shading normal itself (bit for bit: the same attribute).
vec3 snow_normal() {
    vec3 n = NORMALIZE(v_snow_normal);
    return (u_double_sided && !gl_FrontFacing) ? -n : n;
}

#endif
