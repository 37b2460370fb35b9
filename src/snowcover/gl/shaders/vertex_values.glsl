#version 330 core
// Per-vertex values drawn as an image: each pixel shows the values of the surface it sees,
// interpolated across faces (a melt's mm w.e. and sun share, passes/vertex_values.py). The
// surface is where the surface pass drew it: method 1's offsets at the draw's thickness.

uniform mat4 u_view_proj;
uniform mat4 u_model;                // the mesh's object -> world (identity unless it moves)
uniform float u_thickness;           // world units per unit offset (0: not displaced)

#if defined VERTEX_SHADER

in vec3 in_position;
in vec3 in_offset;                   // method 1's unit-thickness displacement, object space
in vec2 in_values;
out vec2 v_values;

void main() {
    v_values = in_values;
    gl_Position = u_view_proj * (u_model * vec4(in_position + u_thickness * in_offset, 1.0));
}

#elif defined FRAGMENT_SHADER

in vec2 v_values;
out vec4 out_values;

void main() { out_values = vec4(v_values, 0.0, 1.0); }

#endif
