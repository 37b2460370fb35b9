#version 330 core
// Deferred shading, pass 1 of 2: the geometry pass. Each fragment stores only what the
// snow needs (no texture of the occlusion map or the noise is read here); resolve.glsl
// then shades every pixel once. The switches and the vertex stage are in
// surface_common.glsl (SNOW is 1 and LAYER 0 here: method 2 and the plain floor are
// forward only).

#include "surface_common.glsl"

#if defined FRAGMENT_SHADER

layout(location = 0) out vec4 out_base;      // point on the surface (world xyz); coverage: mesh index + 1 (0: none)
// x: octahedral unit normal, 16 bits a number; y: square root of the linear albedo, 8 bits
// a channel; bit 24: unlit; bits 25-31: the mesh's index mod 128; z, w: with the paper's
// slope from screen derivatives (SLOPE_FROM_DERIVATIVES), the plane those derivatives span
// here, within this triangle: the face's normal, octahedral, float bits (NO_FACE where the
// triangle is seen edge-on). The resolve turns it into the receiver slope: taken here, the
// slope cost a fifth of this pass on llvmpipe.
layout(location = 1) out uvec4 out_surface;
layout(location = 2) out uint out_snow_normal;  // the snow's normal (snow_normal()), octahedral, 16 bits a number
#if WRITE_AOVS
layout(location = 3) out vec4 out_position;  // world xyz, view depth
layout(location = 4) out vec4 out_normal;    // world unit normal, snow thickness
#endif
#if TIMELINE
// the point in its mesh's own space (where the noise is read) and the residual R / τ
#if WRITE_AOVS
layout(location = 5) out vec4 out_object;
#else
layout(location = 3) out vec4 out_object;
#endif
#endif

void main() {
    vec4 albedo = material();
    vec3 n = shading_normal();
    out_base = vec4(v_base, float(u_mesh_index + 1u));  // exact in float32 below 2^24 meshes
#if SLOPE_FROM_DERIVATIVES
    vec3 face = cross(dFdx(v_base), dFdy(v_base));
    vec2 plane = dot(face, face) > 0.0 && !u_skirt ? oct_encode(face) : vec2(NO_FACE);
#else
    vec2 plane = vec2(NO_FACE);
#endif
    out_surface = uvec4(pack_snorm16x2(oct_encode(n)),
                        pack_unorm8x4(vec4(sqrt(albedo.rgb), 0.0)) | (u_unlit ? 1u << 24u : 0u)
                        | ((u_mesh_index & 0x7Fu) << 25u), floatBitsToUint(plane));
    out_snow_normal = pack_snorm16x2(oct_encode(snow_normal()));
#if WRITE_AOVS
    out_position = vec4(v_world, dot(v_world - u_eye, u_eye_forward));
    out_normal = vec4(n, v_thickness);
#endif
#if TIMELINE
    out_object = vec4(v_object, v_residual);
#endif
}

#endif
