// §4.1: exposure f_e from the sky occlusion map, plus the control map of §8.
//
// sky.xy: the fragment's position in the map, in [0, 1]; sky.z: its depth from the sky
// in [0, 1] (0 nearest the sky). The map is sampled at the centre texel and at
// RING_SAMPLES texel offsets on a ring; a sample is "open" when the map's depth there
// is not nearer the sky than the receiver's plane extended to that offset (minus a bias).
#ifndef RING_SAMPLES
#define RING_SAMPLES 8
#endif
#ifndef PACKED_RING
#define PACKED_RING 0
#endif
#ifndef HAS_CONTROL
#define HAS_CONTROL 1                 // 0: no control map (all ones), no texture read
#endif
#ifndef SLOPE_FROM_DERIVATIVES
#define SLOPE_FROM_DERIVATIVES 0
#endif
#ifndef RIM_BLOCKER
#define RIM_BLOCKER 0                 // 1: the ring follows the blocker's height; 0: the paper's fixed ring
#endif
// Largest receiver slope honoured, in depth units per uv unit, so surfaces seen edge-on
// from the sky do not get an unbounded bias.
#define MAX_SLOPE_DEPTH_PER_UV 64.0
// Below this |det| / (|d(uv)/dx| |d(uv)/dy|) (the sine of the angle between the two
// screen derivatives in the map) the sky sees a face edge-on: its derivatives span no plane.
#define EDGE_ON_SINE 1e-3
// Below this sine of a face's tilt from edge-on (seen from the sky) its screen derivatives
// span no plane to float rounding (their determinant under 1e-12, below): taken as flat.
#define EDGE_ON_ROUNDING 1e-6
#define PI 3.14159265358979

uniform mat4 u_sky_matrix;            // world -> sky clip space
uniform sampler2D u_sky_depth;        // the occlusion map, nearest filtering
uniform vec2 u_sky_texel;             // 1 / map size, uv units
uniform mat3 u_sky_rotation;          // world -> sky view rotation
uniform vec2 u_sky_depth_per_view;    // (map width, map height) / depth range, world/world
uniform float u_bias_texels;          // SnowParams.depth_bias
uniform float u_depth_epsilon;        // one depth step, depth units
uniform float u_ring_bias;            // SnowParams.curvature_bias over the ring radius, depth units
uniform float u_exposure_noise;       // SnowParams.exposure_noise
uniform int u_noise_centred;          // SnowParams.exposure_noise_shape: 1 centred, 0 the paper's
uniform sampler2D u_control;          // §8 control map over the sky map, [0, 1]
#if RING_SAMPLES > 0
uniform ivec2 u_ring[RING_SAMPLES];   // ring offsets, whole texels
#endif
#if PACKED_RING && RING_SAMPLES > 0
// §6: ring depths packed four to a texel when the map is made.
uniform sampler2D u_ring_packed[(RING_SAMPLES + 3) / 4];
#endif
#if RIM_BLOCKER
// The ring u_ring reaches u_ring_world world units (the widest rim); a point's own ring is
// that, scaled to its blocker's height × RING_OF_CONE × tan(fall spread), down to one texel.
uniform float u_spread_tan;           // RING_OF_CONE × tan(fall_spread_deg): the ring's tilt
uniform float u_cone_tan;             // tan(SnowParams.fall_spread_deg): the cone's edge
uniform float u_cone_cos;             // cos(SnowParams.fall_spread_deg)
uniform float u_depth_range_world;    // world units per unit of map depth
uniform float u_ring_world;           // world radius of u_ring
uniform float u_ring_min_scale;       // one texel, as a share of u_ring
uniform int u_receiver_plane;         // SnowParams.rim_receiver: 1 plane, 0 ignored
uniform int u_lowest_blocker;         // SnowParams.blocker_height: 1 lowest, 0 mean
// Per ring offset, its uv offset over its world length in depth units: -dot(g, it) is how
// steeply the receiver's plane rises that way (world height per world distance).
uniform vec2 u_ring_rise[RING_SAMPLES];
#endif

// A world point's place in the map: xy in [0, 1], z its depth from the sky in [0, 1].
vec3 sky_coordinates(vec3 world) {
    return (u_sky_matrix * vec4(world, 1.0)).xyz * 0.5 + 0.5;
}

// The plane through the fragment with its shading normal, seen from the sky:
// d(depth)/d(u, v), unclamped.
vec2 normal_slope(vec3 normal) {
    vec3 n = u_sky_rotation * normal;
    float nz = max(abs(n.z), 1e-3);
    return n.xy * u_sky_depth_per_view / nz * sign(n.z + 1e-9);
}

// Receiver depth change per uv unit: d(depth)/d(u, v).
vec2 receiver_slope(vec3 sky, vec3 normal) {
#if SLOPE_FROM_DERIVATIVES
    // The paper's way: screen-space derivatives of the map coordinates.
    vec3 dx = dFdx(sky), dy = dFdy(sky);
    mat2 j = mat2(dx.xy, dy.xy);           // columns: d(uv)/dx, d(uv)/dy
    float det = determinant(j);
    vec2 g = abs(det) > 1e-12 ? vec2(dx.z, dy.z) * inverse(j) : vec2(0.0);
#if RIM_BLOCKER
    // A face seen edge-on from the sky has no plane in its derivatives (g was 0, flat); the
    // blocker rim cuts the fall cone by the receiver's plane, so it takes the normal's there.
    if (u_receiver_plane != 0
        && det * det <= EDGE_ON_SINE * EDGE_ON_SINE * dot(dx.xy, dx.xy) * dot(dy.xy, dy.xy))
        g = normal_slope(normal);
#endif
#else
    vec2 g = normal_slope(normal);
#endif
    return clamp(g, -MAX_SLOPE_DEPTH_PER_UV, MAX_SLOPE_DEPTH_PER_UV);
}

// The receiver slope where the sky sees a face edge-on (its derivatives span no plane), as
// receiver_slope takes it: the shading normal's where the blocker rim cuts its cone by the
// receiver's plane, else flat.
vec2 edge_on_slope(vec3 normal) {
#if RIM_BLOCKER
    if (u_receiver_plane != 0) return clamp(normal_slope(normal), -MAX_SLOPE_DEPTH_PER_UV, MAX_SLOPE_DEPTH_PER_UV);
#endif
    return vec2(0.0);
}

// The receiver slope of a face of unit normal ``face``: the plane the paper's screen
// derivatives span within a triangle (receiver_slope with SLOPE_FROM_DERIVATIVES), from
// that plane's normal (deferred shading keeps it, not the derivatives); edge_on_slope where
// the sky sees the face edge-on.
vec2 face_slope(vec3 face, vec3 normal) {
    float tilt = abs((u_sky_rotation * face).z);  // the sine of the face's tilt from edge-on
#if RIM_BLOCKER
    if (u_receiver_plane != 0 && tilt <= EDGE_ON_SINE) return edge_on_slope(normal);
#endif
    return tilt <= EDGE_ON_ROUNDING ? edge_on_slope(normal)
                                    : clamp(normal_slope(face), -MAX_SLOPE_DEPTH_PER_UV, MAX_SLOPE_DEPTH_PER_UV);
}

#if PACKED_RING && RING_SAMPLES > 0
// Open samples among ring samples 4b .. 4b+3, read in one fetch (GLSL 3.30 indexes
// sampler arrays only with constants, hence one call per block).
float packed_block(sampler2D block, int b, ivec2 texel, float depth, vec2 g, float bias) {
    vec4 stored = texelFetch(block, texel, 0);
    vec4 receiver;
    vec4 valid;
    for (int c = 0; c < 4; ++c) {
        int k = 4 * b + c;
        valid[c] = k < RING_SAMPLES ? 1.0 : 0.0;
        receiver[c] = depth + dot(g, vec2(u_ring[min(k, RING_SAMPLES - 1)]) * u_sky_texel) - bias;
    }
    return dot(step(receiver, stored), valid);
}
#endif

#if RIM_BLOCKER
// Whether snow paths towards ring offset k at this tilt (its tangent) lie under the
// receiver's own plane, so the plane, not a blocker, stops them. ``steep``: the plane
// tilts past 90° − fall spread (else it rises less steeply than that in every direction).
bool under_plane(vec2 g, int k, float tilt_tan, bool steep) {
    return steep && -dot(g, u_ring_rise[k]) * tilt_tan > 1.0;
}

// The share of the fall cone (half-angle α = acos(u_cone_cos)) above the receiver's own
// plane, of world slope ``rise`` (the tangent of its tilt), when ``steep`` (see above):
// the cap less the part cut off by a great circle c = 90° − tilt from its axis, exactly:
// cut = [acos(sin c / sin α) − cos α · acos(tan c / tan α)] / (π (1 − cos α)); a wall 1/2.
float cone_above_plane(float rise, bool steep) {
    if (!steep) return 1.0;
    float sin_c = inversesqrt(1.0 + rise * rise), tan_c = 1.0 / rise;
    float sin_a = sqrt(max(1.0 - u_cone_cos * u_cone_cos, 0.0));
    float cut = acos(min(sin_c / sin_a, 1.0)) - u_cone_cos * acos(min(tan_c / u_cone_tan, 1.0));
    return clamp(1.0 - cut / (PI * (1.0 - u_cone_cos)), 0.5, 1.0);
}

// Open samples among the ring scaled by ``scale`` (in (0, 1]); ``counted`` grows by the
// samples counted (those whose paths are not under the receiver's plane).
float scaled_ring_open(ivec2 texel, ivec2 size, float depth, vec2 g, float bias, float scale,
                       bool steep, inout float counted) {
    float open = 0.0;
    for (int k = 0; k < RING_SAMPLES; ++k) {
        float kept = under_plane(g, k, u_spread_tan, steep) ? 0.0 : 1.0;  // else in the cone's share
        counted += kept;
        ivec2 o = ivec2(round(vec2(u_ring[k]) * scale));
        ivec2 t = clamp(texel + o, ivec2(0), size - 1);
        float receiver = depth + dot(g, vec2(o) * u_sky_texel) - bias;
        open += texelFetch(u_sky_depth, t, 0).r >= receiver ? kept : 0.0;
    }
    return open;
}

// The share of open samples with a rim that follows the blocker (as soft shadows find
// theirs): a search over the ring at its full and half reach for samples nearer the sky
// than the receiver's plane (leaving out directions in which the whole cone lies under
// that plane: there the receiver's own surface rises, not a blocker); the lowest of them
// (blocker_height = lowest: the first surface snow paths meet) or their mean is the
// blocker; the point's ring is then the blocker's height above it × RING_OF_CONE ×
// tan(fall spread), as wide as the cone of falling snow is at that height. Times the
// share of the cone above the receiver's own plane (cone_above_plane), the ring counting
// only samples whose paths are not under it. No blocker in reach: that share.
float exposure_share(vec3 sky, vec2 g) {
    float bias = u_bias_texels * dot(abs(g), u_sky_texel) + u_depth_epsilon;
    ivec2 size = textureSize(u_sky_depth, 0);
    ivec2 texel = clamp(ivec2(sky.xy * vec2(size)), ivec2(0), size - 1);
    float centre = texelFetch(u_sky_depth, texel, 0).r;
    bool lowest = u_lowest_blocker != 0;
    float blockers = centre < sky.z - bias ? 1.0 : 0.0;
    float blocker_depth = blockers * centre;  // their sum, or the largest (the lowest blocker)
    float search_bias = bias + u_ring_bias;
    float rise = length(g / u_sky_depth_per_view);   // world slope, tan of the plane's tilt
    bool steep = u_receiver_plane != 0 && rise * u_cone_tan > 1.0;
    for (int k = 0; k < RING_SAMPLES; ++k) {
        bool searched = !under_plane(g, k, u_cone_tan, steep);
        for (int half_reach = 0; half_reach < 2; ++half_reach) {
            ivec2 o = ivec2(round(vec2(u_ring[k]) * (half_reach == 1 ? 0.5 : 1.0)));
            float d = texelFetch(u_sky_depth, clamp(texel + o, ivec2(0), size - 1), 0).r;
            bool blocks = searched && d < sky.z + dot(g, vec2(o) * u_sky_texel) - search_bias;
            blockers += blocks ? 1.0 : 0.0;
            blocker_depth = blocks ? (lowest ? max(blocker_depth, d) : blocker_depth + d) : blocker_depth;
        }
    }
    float cone = cone_above_plane(rise, steep);
    if (blockers == 0.0) return cone;
    float depth = lowest ? blocker_depth : blocker_depth / blockers;
    float height = max(sky.z - depth, 0.0) * u_depth_range_world;
    float scale = clamp(height * u_spread_tan / u_ring_world, u_ring_min_scale, 1.0);
    float open = centre >= sky.z - bias ? 1.0 : 0.0;
    float counted = 1.0;
    open += scaled_ring_open(texel, size, sky.z, g, bias + u_ring_bias * scale, scale, steep, counted);
    return cone * open / counted;
}
#else
// The raw share of open samples, in [0, 1] (before noise and the control map).
// g: the receiver's slope, receiver_slope().
float exposure_share(vec3 sky, vec2 g) {
    float bias = u_bias_texels * dot(abs(g), u_sky_texel) + u_depth_epsilon;
    ivec2 size = textureSize(u_sky_depth, 0);
    ivec2 texel = clamp(ivec2(sky.xy * vec2(size)), ivec2(0), size - 1);
    float open = texelFetch(u_sky_depth, texel, 0).r >= sky.z - bias ? 1.0 : 0.0;
    bias += u_ring_bias;  // the surface may bend away from its plane under the ring
#if RING_SAMPLES > 0
#if PACKED_RING
    open += packed_block(u_ring_packed[0], 0, texel, sky.z, g, bias);
#if RING_SAMPLES > 4
    open += packed_block(u_ring_packed[1], 1, texel, sky.z, g, bias);
#endif
#if RING_SAMPLES > 8
    open += packed_block(u_ring_packed[2], 2, texel, sky.z, g, bias);
#endif
#if RING_SAMPLES > 12
    open += packed_block(u_ring_packed[3], 3, texel, sky.z, g, bias);
#endif
#if RING_SAMPLES > 16
    open += packed_block(u_ring_packed[4], 4, texel, sky.z, g, bias);
#endif
#if RING_SAMPLES > 20
    open += packed_block(u_ring_packed[5], 5, texel, sky.z, g, bias);
#endif
#if RING_SAMPLES > 24
    open += packed_block(u_ring_packed[6], 6, texel, sky.z, g, bias);
#endif
#if RING_SAMPLES > 28
    open += packed_block(u_ring_packed[7], 7, texel, sky.z, g, bias);
#endif
#else
    for (int k = 0; k < RING_SAMPLES; ++k) {
        ivec2 t = clamp(texel + u_ring[k], ivec2(0), size - 1);
        float receiver = sky.z + dot(g, vec2(u_ring[k]) * u_sky_texel) - bias;
        open += texelFetch(u_sky_depth, t, 0).r >= receiver ? 1.0 : 0.0;
    }
#endif
#endif
    return open / float(RING_SAMPLES + 1);
}
#endif

// f_e: the share plus its noise, clamped to [0, 1], times the control map. The noise
// (noise01 in [0, 1], mean 1/2): centred, exposure_noise × (2 noise01 − 1) × min(share,
// 1 − share): it roughens the rim where the share is between 0 and 1, as much as the
// paper's at the rim's middle, and moves it nowhere (zero mean); it never takes snow from
// open ground, nor lifts a share under 1 / (2 + 2 exposure_noise) (1/3 at 0.5) to 1/2, so
// a point sheltered from most paths stays bare. The paper's: exposure_noise × noise01
// added wherever the share is > 0 (a share of 1/9 may show as snow). g: receiver_slope().
float exposure_with_slope(vec3 sky, vec2 g, float noise01) {
    float share = exposure_share(sky, g);
    float fe = u_noise_centred != 0
        ? clamp(share + u_exposure_noise * (2.0 * noise01 - 1.0) * min(share, 1.0 - share), 0.0, 1.0)
        : (share > 0.0 ? clamp(share + u_exposure_noise * noise01, 0.0, 1.0) : 0.0);
#if HAS_CONTROL
    return fe * texture(u_control, sky.xy).r;
#else
    return fe;
#endif
}

// f_e of a receiver at sky with this normal.
float exposure(vec3 sky, vec3 normal, float noise01) {
    return exposure_with_slope(sky, receiver_slope(sky, normal), noise01);
}
