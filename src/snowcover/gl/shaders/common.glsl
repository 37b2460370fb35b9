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
