// The snow's three terms at one surface point (§3.1, §4.1, §4.2): the two noise
// lookups, f_e, f_inc and f_p. Shared by the forward pass and the deferred resolve.

// base: the point on the surface, world; sky: its occlusion-map coordinates (exposure.glsl);
// n: unit normal; slope: receiver_slope(). Returns (f_e, f_inc, f_p); the noise vectors
// of the two lookups come back in noise_a (f_inc, diffuse) and noise_b (f_e, specular).
vec3 snow_terms(vec3 base, vec3 sky, vec3 n, vec2 slope, out vec3 noise_a, out vec3 noise_b) {
    vec3 p = base * u_noise_frequency;
    noise_a = octave_noise(p);
    noise_b = octave_noise(p + u_noise_offset);
    float fe = exposure_with_slope(sky, slope, scalar_noise(noise_b));
    float finc = inclination(n, scalar_noise(noise_a));
    return vec3(fe, finc, prediction(fe, finc));
}
