// §3.1: the snow accumulation prediction function, for vertex and fragment stages.

#ifndef SLIDE
#define SLIDE 1                      // 1: snow slides off steep faces; 0: the paper's f_inc
#endif

uniform vec3 u_snow_up;              // towards the sky: minus the snow direction, unit
uniform float u_inclination_noise;   // SnowParams.inclination_noise
uniform float u_slide_cos_limit;     // cos(slide_limit_deg): steeper faces hold no snow
uniform float u_slide_cos_start;     // cos(slide_limit_deg - slide_falloff_deg): the fade begins

// f_inc = cos θ + n for θ < 90°, else 0; θ between the normal and up. The paper's two cases
// overlap at exactly 90°; its text has f_inc fall "to 0 when the angle is 90 degrees", so a
// vertical face gets nothing (and a wall whose normal rounds either way does not flicker).
// With SLIDE, snow slides off what is steeper than the limit angle: f_inc fades smoothly
// to 0 over the band below it, so the noise no longer frosts walls and car sides.
float inclination(vec3 normal, float noise01) {
    float c = dot(normal, u_snow_up);
    float finc = c > 0.0 ? c + u_inclination_noise * noise01 : 0.0;
#if SLIDE
    finc *= smoothstep(u_slide_cos_limit, u_slide_cos_start, c);
#endif
    return finc;
}

// f_p = f_e · f_inc, clamped to [0, 1].
float prediction(float fe, float finc) { return clamp(fe * finc, 0.0, 1.0); }

// A snowfall (snowfall.py): the exposure-time gathered so far, A = T f_p + R, with f_p this
// moment's and R the per-vertex memory of how the past differed (0 where nothing changed);
// coverage c = clamp(A / τ, 0, 1). At T = τ with nothing changed, c = f_p: the paper's frame.
uniform float u_cover_scale;         // T / τ
uniform float u_cover_h;             // τ, hours

// A, hours, in [0, T]: R is interpolated between vertices, so where this moment's f_p
// differs from the vertices' (a moving shadow's edge), T f_p + R may leave the range a
// point's exposure-time can have. residual: R / τ at this point.
float exposure_time(float fp, float residual) {
    return clamp(u_cover_h * (fp * u_cover_scale + residual), 0.0, u_cover_h * u_cover_scale);
}

// c = clamp(A / τ, 0, 1).
float coverage(float fp, float residual) { return clamp(exposure_time(fp, residual) / u_cover_h, 0.0, 1.0); }
