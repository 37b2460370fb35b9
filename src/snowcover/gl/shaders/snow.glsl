// §3.2, §3.3: the snow's colour and the blend (f_inc and f_p are in accumulation.glsl).
uniform float u_diffuse_alpha;       // SnowParams.diffuse_distortion (α = 0.4)
uniform float u_specular_alpha;      // SnowParams.specular_distortion (α = 0.8)
uniform float u_gradient_scale;      // SnowParams.exposure_gradient (scale of dE)
uniform vec3 u_snow_color;           // linear RGB
uniform float u_snow_specular;
uniform float u_snow_shininess;
uniform vec3 u_light_dir;            // towards the light, unit
uniform vec3 u_light_color;
uniform vec3 u_ambient;

// Sky light from above: full on faces looking up, half on faces looking down.
vec3 ambient_light(vec3 n) { return u_ambient * (0.75 + 0.25 * dot(n, u_snow_up)); }

// Lambert + ambient: the surface's own lit colour C_n.
vec3 surface_color(vec3 albedo, vec3 n) {
    return albedo * (ambient_light(n) + u_light_color * max(dot(n, u_light_dir), 0.0));
}

// §3.2: Phong snow with distorted normals N_α = N + α n − dE, renormalised.
// dfe: the screen-space derivatives of f_e (d/dx, d/dy), which dE carries into x and z.
vec3 snow_color(vec3 n, vec3 view_dir, vec2 dfe, vec3 noise_a, vec3 noise_b) {
    vec3 dE = u_gradient_scale * vec3(dfe.x, 0.0, dfe.y);
    vec3 nd = NORMALIZE(n + u_diffuse_alpha * noise_a - dE);
    vec3 ns = NORMALIZE(n + u_specular_alpha * noise_b - dE);
    vec3 diffuse = u_snow_color * (ambient_light(nd) + u_light_color * max(dot(nd, u_light_dir), 0.0));
    vec3 r = reflect(-u_light_dir, ns);
    float spec = pow(max(dot(r, view_dir), 0.0), u_snow_shininess);
    return diffuse + u_snow_specular * spec * u_light_color;
}

// §3.3: C = f_p · C_s + (1 − f_p) · C_n.
vec3 blend(float fp, vec3 snow, vec3 surface) { return mix(surface, snow, fp); }
