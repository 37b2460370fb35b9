// SnowParams.support = width: how wide the surface under a vertex is, seen from the sky —
// the twin of support.support_width (read its notes). Both take the same tables (rounded
// once on the CPU, support.ring_steps), so they fetch the same texels.
//
// A disc of radius index j (2^(j / 4) support texels) lies on the vertex's surface when
// its 8 rim samples lie on the plane fitted through them and its centre sample, within
// u_support_rim_tolerance (the plateau may bend by 45° along the surface, so on a face
// tilted by θ the tolerances grow by 1 / cos θ, up to SUPPORT_MAX_STRETCH), and the vertex
// lies on that plane too (within the tolerance at its distance beyond the disc's rim).
// Each disc is tried centred on the vertex, then centred on the rings of index
// j + SUPPORT_NEAR_STEP and j + SUPPORT_FAR_STEP round it. The width is twice the radius
// of the widest disc found: radius indices SUPPORT_COARSE_STEP apart until none is found
// (a vertex under something: until the first is found, then on), then bisection down to
// one index.
//
// Needs exposure.glsl (u_sky_depth, u_sky_rotation) and the defines SUPPORT_DIRECTIONS,
// SUPPORT_RINGS, SUPPORT_LEVELS, SUPPORT_COARSE_STEP, SUPPORT_NEAR_STEP, SUPPORT_FAR_STEP,
// SUPPORT_FLAT_TEXELS, SUPPORT_MAX_STRETCH (passes/displace.py sets them from support.py).

uniform ivec4 u_support_steps[SUPPORT_RINGS];  // per ring: axis u, axis v, diagonal u, diagonal v texels
uniform vec3 u_support_rim_tolerance[SUPPORT_RINGS];  // depth units off the plane: u axis, v axis, diagonal
uniform vec2 u_support_fit[SUPPORT_RINGS];     // 1 / sum of the ring's offsets squared, per axis
uniform float u_support_radii[SUPPORT_RINGS];  // world radius each ring guarantees
uniform vec2 u_support_cell;                   // world size of one texel along u, v
uniform float u_support_unit;                  // one support texel (a texel's larger side), world
uniform float u_support_tolerance;             // depth units off a plane still on it, near the centre

// support.COMPASS: the ring's eight directions; even ones are axes, odd ones diagonals.
const ivec2 SUPPORT_COMPASS[8] = ivec2[8](ivec2(1, 0), ivec2(1, 1), ivec2(0, 1), ivec2(-1, 1),
                                          ivec2(-1, 0), ivec2(-1, -1), ivec2(0, -1), ivec2(1, -1));
// Candidates per radius: the vertex itself, then SUPPORT_DIRECTIONS centres at each reach.
#define SUPPORT_CANDIDATES (1 + 2 * SUPPORT_DIRECTIONS)

// Offset k (COMPASS order) of the ring with steps ``steps``.
ivec2 support_offset(ivec4 steps, int k) {
    return SUPPORT_COMPASS[k] * ((k & 1) == 0 ? steps.xy : steps.zw);
}

// Whether the disc of radius index j centred on texel ``centre`` lies on one plane that the
// vertex (texel coordinates ``at``, texel centres whole; depth ``depth``) lies on too.
bool support_disc(ivec2 centre, int j, vec2 at, float depth, float stretch, ivec2 size) {
    ivec4 steps = u_support_steps[j];
    float s0 = texelFetch(u_sky_depth, clamp(centre, ivec2(0), size - 1), 0).r;
    float rim[SUPPORT_DIRECTIONS];
    vec2 offset[SUPPORT_DIRECTIONS];
    vec2 num = vec2(0.0);
    for (int k = 0; k < SUPPORT_DIRECTIONS; ++k) {
        ivec2 o = support_offset(steps, k);
        offset[k] = vec2(o);
        rim[k] = texelFetch(u_sky_depth, clamp(centre + o, ivec2(0), size - 1), 0).r - s0;
        num += rim[k] * offset[k];
    }
    vec2 g = num * u_support_fit[j];  // depth per texel (the ring is symmetric: no cross term)
    vec2 delta = at - (vec2(centre) + 0.5);
    float gap = max(length(delta * u_support_cell) - u_support_radii[j], 0.0);  // beyond the disc's rim
    if (abs(depth - (s0 + dot(g, delta)))
            > u_support_tolerance * max(1.0, gap / (SUPPORT_FLAT_TEXELS * u_support_unit)) * stretch) {
        return false;  // the vertex is not on the disc's plane
    }
    vec3 tolerance = u_support_rim_tolerance[j] * stretch;
    for (int k = 0; k < SUPPORT_DIRECTIONS; ++k) {
        float allowed = (k & 1) == 1 ? tolerance.z : ((k & 2) == 0 ? tolerance.x : tolerance.y);
        if (abs(rim[k] - dot(g, offset[k])) > allowed) return false;
    }
    return true;
}

// Whether any candidate disc of radius index j is found; ``last``: the candidate that was
// found last, tried first (it changes only the order, not the answer).
bool support_any(ivec2 texel, int j, vec2 at, float depth, float stretch, ivec2 size, inout int last) {
    for (int n = 0; n < SUPPORT_CANDIDATES; ++n) {
        int c = last + n;
        if (c >= SUPPORT_CANDIDATES) c -= SUPPORT_CANDIDATES;
        ivec2 offset = ivec2(0);
        if (c > 0) {
            int reach = c <= SUPPORT_DIRECTIONS ? SUPPORT_NEAR_STEP : SUPPORT_FAR_STEP;
            offset = support_offset(u_support_steps[j + reach], (c - 1) & (SUPPORT_DIRECTIONS - 1));
        }
        if (support_disc(texel + offset, j, at, depth, stretch, size)) {
            last = c;
            return true;
        }
    }
    return false;
}

// World width of the surface under the map point ``sky`` of a vertex with the world
// normal ``normal``; one texel where not even a disc of one texel is found; -1 where the
// widest holds (no limit).
float support_width(vec3 sky, vec3 normal) {
    // the surface is 1 / cos(tilt) longer than its footprint in the map (support_stretch)
    float stretch = clamp(length(normal) / max((u_sky_rotation * normal).z, 1e-30), 1.0, SUPPORT_MAX_STRETCH);
    ivec2 size = textureSize(u_sky_depth, 0);
    ivec2 texel = clamp(ivec2(sky.xy * vec2(size)), ivec2(0), size - 1);
    vec2 at = sky.xy * vec2(size) - 0.5;
    // under something: the search goes on out until a disc is found (support.support_width)
    bool hidden = texelFetch(u_sky_depth, texel, 0).r < sky.z - u_support_tolerance * stretch;
    int last = 0;
    int found = -1;
    for (int j = 0; j < SUPPORT_LEVELS; j += SUPPORT_COARSE_STEP) {
        if (support_any(texel, j, at, sky.z, stretch, size, last)) {
            found = j;
        } else if (found >= 0 || !hidden) {
            break;
        }
    }
    if (found < 0) return u_support_unit;
    if (found >= SUPPORT_LEVELS - 1) return -1.0;
    for (int step = SUPPORT_COARSE_STEP / 2; step > 0; step /= 2) {  // bisect: found + 2 step is not
        if (support_any(texel, found + step, at, sky.z, stretch, size, last)) found += step;
    }
    return 2.0 * u_support_radii[found];
}
