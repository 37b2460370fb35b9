// §3.1: the snow accumulation prediction function, for vertex and fragment stages.

uniform vec3 u_snow_up;              // towards the sky: minus the snow direction, unit
uniform float u_inclination_noise;   // SnowParams.inclination_noise

// f_inc = cos θ + n for θ < 90°, else 0; θ between the normal and up. The paper's two cases
// overlap at exactly 90°; its text has f_inc fall "to 0 when the angle is 90 degrees", so a
// vertical face gets nothing (and a wall whose normal rounds either way does not flicker).
float inclination(vec3 normal, float noise01) {
    float c = dot(normal, u_snow_up);
    return c > 0.0 ? c + u_inclination_noise * noise01 : 0.0;
}

// f_p = f_e · f_inc, clamped to [0, 1].
float prediction(float fe, float finc) { return clamp(fe * finc, 0.0, 1.0); }

// A snowfall (snowfall.py): the exposure-time gathered so far, A = T f_p + R, with f_p this
// moment's and R the per-vertex memory of how the past differed (0 where nothing changed);
// coverage c = clamp(A / τ, 0, 1). At T = τ with nothing changed, c = f_p: the paper's frame.
uniform float u_cover_scale;         // T / τ
uniform float u_cover_h;             // τ, hours

// c; residual: R / τ at this point.
float coverage(float fp, float residual) { return clamp(fp * u_cover_scale + residual, 0.0, 1.0); }

// A, hours (never below 0).
float exposure_time(float fp, float residual) { return max(u_cover_h * (fp * u_cover_scale + residual), 0.0); }
