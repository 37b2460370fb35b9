// Shared helpers. NORMALIZE is normalize(), or the lookup of §4.3: a cube map whose
// texels hold their own direction packed into [0, 1] (colour = 0.5 * dir + 0.5).
#ifndef CUBE_NORMALIZE
#define CUBE_NORMALIZE 0
#endif

#if CUBE_NORMALIZE
uniform samplerCube u_normalize_cube;
#define NORMALIZE(v) (texture(u_normalize_cube, (v)).rgb * 2.0 - 1.0)
#else
#define NORMALIZE(v) normalize(v)
#endif

// An octahedral coordinate that no unit vector has (gbuffer.glsl: no face plane stored).
#define NO_FACE 2.0

// Octahedral encoding of a unit vector in two numbers in [-1, 1] (for the G-buffer).
vec2 oct_encode(vec3 n) {
    n /= abs(n.x) + abs(n.y) + abs(n.z);
    vec2 e = n.xy;
    if (n.z < 0.0) e = (1.0 - abs(n.yx)) * vec2(n.x >= 0.0 ? 1.0 : -1.0, n.y >= 0.0 ? 1.0 : -1.0);
    return e;
}

vec3 oct_decode(vec2 e) {
    vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    float t = max(-n.z, 0.0);
    n.xy += vec2(n.x >= 0.0 ? -t : t, n.y >= 0.0 ? -t : t);
    return normalize(n);
}

// Two numbers in [-1, 1] as signed 16-bit fractions in one uint (0 stays exactly 0), and
// four in [0, 1] as 8-bit ones (the packing built-ins need GLSL 4.00; these are the same
// with 3.30's bit operations).
uint pack_snorm16x2(vec2 v) {
    ivec2 q = ivec2(round(clamp(v, -1.0, 1.0) * 32767.0));
    return (uint(q.x) & 0xFFFFu) | (uint(q.y) << 16u);
}

vec2 unpack_snorm16x2(uint p) {
    ivec2 q = ivec2(int(p << 16u) >> 16, int(p) >> 16);  // sign-extending shifts
    return vec2(q) * (1.0 / 32767.0);
}

uint pack_unorm8x4(vec4 v) {
    uvec4 q = uvec4(round(clamp(v, 0.0, 1.0) * 255.0));
    return q.x | (q.y << 8u) | (q.z << 16u) | (q.w << 24u);
}

vec4 unpack_unorm8x4(uint p) {
    return vec4(uvec4(p, p >> 8u, p >> 16u, p >> 24u) & 0xFFu) * (1.0 / 255.0);
}
