// The snow's three terms at one surface point (§3.1, §4.1, §4.2): the two noise
// lookups, f_e, f_inc and f_p. Shared by the forward pass and the deferred resolve.

// object: the point on the surface in its mesh's own space (where the noise is read, so it
// rides with a mesh that moves; world space for meshes that do not); sky: its
// occlusion-map coordinates (exposure.glsl); n: unit normal, world; slope: receiver_slope().
// Returns (f_e, f_inc, f_p); the noise comes back in noise_a (for f_inc and the diffuse
// normal) and noise_b (f_e and the specular normal): one lookup, as in the paper, or two
// (NOISE_LOOKUPS 2).
vec3 snow_terms(vec3 object, vec3 sky, vec3 n, vec2 slope, out vec3 noise_a, out vec3 noise_b) {
    vec3 p = object * u_noise_frequency;
    noise_a = octave_noise(p);
#if NOISE_LOOKUPS == 2
    noise_b = octave_noise(p + u_noise_offset);
#else
    noise_b = noise_a;
#endif
    float fe = exposure_with_slope(sky, slope, scalar_noise(noise_b));
    float finc = inclination(n, scalar_noise(noise_a));
    return vec3(fe, finc, prediction(fe, finc));
}
