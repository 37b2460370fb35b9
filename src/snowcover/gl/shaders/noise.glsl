// §4.2: noise from a wrapping 3D texture of random RGB values in [0, 1], summed over
// NOISE_OCTAVES octaves, each at double the frequency and half the amplitude.
// Mirrored on the CPU by snowcover/noise.py (octave_noise, scalar_noise, vector_noise).
#ifndef NOISE_OCTAVES
#define NOISE_OCTAVES 3
#endif
#ifndef NOISE_LOOKUPS
#define NOISE_LOOKUPS 1              // 1: the paper's one noise vector; 2: a second, offset one
#endif

uniform sampler3D u_noise;
uniform float u_noise_frequency;     // base-octave tiles per world unit
uniform vec3 u_noise_offset;         // second lookup offset, tiles

// p: position in base-octave tiles. Returns the normalised octave sum in [0, 1]^3.
vec3 octave_noise(vec3 p) {
    vec3 total = vec3(0.0);
    float amplitude = 1.0;
    float norm = 0.0;
    for (int k = 0; k < NOISE_OCTAVES; ++k) {
        total += amplitude * texture(u_noise, p).rgb;
        norm += amplitude;
        p *= 2.0;
        amplitude *= 0.5;
    }
    return total / norm;
}

// The paper's scalar noise: mean of the three components, in [0, 1].
float scalar_noise(vec3 v) { return (v.x + v.y + v.z) * (1.0 / 3.0); }

// The paper's distortion vector: expanded to [-1, 1] and normalised.
vec3 vector_noise(vec3 v) { return NORMALIZE(v * 2.0 - 1.0); }
