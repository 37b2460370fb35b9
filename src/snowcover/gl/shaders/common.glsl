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
