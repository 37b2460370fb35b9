"""The surface pass: the scene from the camera, shaded with the paper's snow."""

from __future__ import annotations

import math
from dataclasses import dataclass

import moderngl
import numpy as np

from ..camera import gl_bytes
from ..snow.noise import SECOND_LOOKUP_OFFSET
from ..params import RING_OF_CONE, slide_cosines
from ..snow.vertex import DEPTH_EPSILON_STEPS, DEPTH_STEP

#: Texture units, fixed for every program (units 5..12 hold up to 8 packed ring blocks).
UNIT_ALBEDO, UNIT_SKY, UNIT_NOISE, UNIT_CONTROL, UNIT_CUBE, UNIT_RING0 = 0, 1, 2, 3, 4, 5
#: The deferred G-buffer's two textures, read by resolve.glsl.
UNIT_GBUFFER = (13, 14, 15)
GBUFFER_SAMPLERS = ("u_gbuffer_base", "u_gbuffer_surface")


@dataclass
class SurfaceInputs:
    """What the surface pass reads besides the scene: every texture already on the GPU."""

    sky: object                 # passes.sky.SkyMap
    ring: np.ndarray            # (k, 2) int32 ring offsets, texels
    ring_radius: float          # world units
    ring_packed: list           # textures of passes.sky.pack_ring, or []
    noise: moderngl.Texture     # 3D RGBA8, repeat, linear
    noise_frequency: float      # base-octave tiles per world unit
    thickness: float            # snow depth where f_p = 1, world units (0: no displacement)
    control: moderngl.Texture   # 2D R, [0, 1]
    has_control: bool           # False: ``control`` is the 1x1 white stand-in
    white: moderngl.Texture     # 1x1 white, for meshes without a texture
    cube: moderngl.Texture | None
    cover_scale: float = 1.0    # a snowfall's T / τ (surface_common.glsl, TIMELINE)
    cover_h: float = 1.0        # its τ, hours


def defines(params, write_aovs: bool, snow: bool = True, displace: int = 0, layer: int = 0,
            control: bool = True, timeline: bool = False) -> dict:
    """The compile-time switches of surface.glsl for these parameters (the per-mesh ones
    are ``GpuMesh.defines``)."""
    return {
        "TIMELINE": int(timeline and snow),
        "HAS_CONTROL": int(control),
        "WRITE_AOVS": int(write_aovs),
        "SNOW": int(snow),
        "DISPLACE": displace,
        "LAYER": layer,
        "RING_SAMPLES": params.ring_samples,
        "NOISE_OCTAVES": params.noise_octaves,
        "NOISE_LOOKUPS": params.noise_lookups,
        "CUBE_NORMALIZE": int(params.cube_map_normalize),
        "PACKED_RING": int(params.packed_ring and params.ring_samples > 0 and params.rim == "fixed"),
        "RIM_BLOCKER": int(params.rim == "blocker" and params.ring_samples > 0),
        "SLIDE": int(params.slide == "repose"),
        "SLOPE_FROM_DERIVATIVES": int(params.slope_bias == "derivatives"),
    }


def _set(prog, name, value):
    if name in prog:
        u = prog[name]
        if isinstance(value, bytes):
            u.write(value)
        else:
            u.value = value


def set_uniforms(prog, camera, aspect: float, params, inputs: SurfaceInputs):
    """Every uniform of surface.glsl that does not change from mesh to mesh."""
    view_proj = camera.projection(aspect) @ camera.view()
    eye = np.asarray(camera.eye, dtype=np.float64)
    forward = np.asarray(camera.target, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    _set(prog, "u_view_proj", gl_bytes(view_proj))
    _set(prog, "u_eye", tuple(eye))
    _set(prog, "u_eye_forward", tuple(forward))
    set_snow_uniforms(prog, params, inputs)


def set_snow_uniforms(prog, params, inputs: SurfaceInputs):
    """The uniforms and textures of the snow itself (no camera): exposure, noise, shading."""
    sky = inputs.sky
    _set(prog, "u_sky_matrix", gl_bytes(sky.view.matrix))
    _set(prog, "u_sky_rotation", np.ascontiguousarray(sky.view.rotation.T, dtype=np.float32).tobytes())
    w, h = sky.view.extent
    _set(prog, "u_sky_depth_per_view", (w / sky.view.depth_range, h / sky.view.depth_range))
    _set(prog, "u_sky_texel", (1.0 / sky.size, 1.0 / sky.size))
    _set(prog, "u_bias_texels", params.depth_bias)
    _set(prog, "u_depth_epsilon", DEPTH_EPSILON_STEPS * DEPTH_STEP)
    _set(prog, "u_ring_bias", params.curvature_bias * inputs.ring_radius / sky.view.depth_range)
    _set(prog, "u_exposure_noise", params.exposure_noise)
    _set(prog, "u_noise_centred", int(params.exposure_noise_shape == "centred"))
    if len(inputs.ring):
        _set(prog, "u_ring", inputs.ring.astype(np.int32).tobytes())
    _set(prog, "u_snow_up", tuple(-c for c in params.direction))
    _set(prog, "u_inclination_noise", params.inclination_noise)
    _set(prog, "u_diffuse_alpha", params.diffuse_distortion)
    _set(prog, "u_specular_alpha", params.specular_distortion)
    _set(prog, "u_gradient_scale", params.exposure_gradient)
    _set(prog, "u_snow_color", params.snow_color)
    _set(prog, "u_snow_specular", params.snow_specular)
    _set(prog, "u_snow_shininess", params.snow_shininess)
    _set(prog, "u_light_dir", params.light_direction)
    _set(prog, "u_light_color", params.light_color)
    _set(prog, "u_ambient", params.ambient)
    _set(prog, "u_noise_frequency", inputs.noise_frequency)
    _set(prog, "u_thickness", inputs.thickness)
    _set(prog, "u_noise_offset", tuple(SECOND_LOOKUP_OFFSET))
    limit, start = slide_cosines(params)
    _set(prog, "u_slide_cos_limit", limit)
    _set(prog, "u_slide_cos_start", start)
    _set(prog, "u_spread_tan", RING_OF_CONE * math.tan(math.radians(params.fall_spread_deg)))
    _set(prog, "u_cone_tan", math.tan(math.radians(params.fall_spread_deg)))
    _set(prog, "u_cone_cos", math.cos(math.radians(params.fall_spread_deg)))
    _set(prog, "u_receiver_plane", int(params.rim_receiver == "plane"))
    _set(prog, "u_lowest_blocker", int(params.blocker_height == "lowest"))
    if len(inputs.ring):  # each ring offset, uv, over its world length in depth units
        uv = inputs.ring.astype(np.float64) / sky.size
        per_view = np.array([w, h]) / sky.view.depth_range
        rise = uv / np.maximum(np.linalg.norm(uv * per_view, axis=1, keepdims=True), 1e-30)
        _set(prog, "u_ring_rise", rise.astype(np.float32).tobytes())
    _set(prog, "u_depth_range_world", sky.view.depth_range)
    _set(prog, "u_ring_world", max(inputs.ring_radius, 1e-30))
    reach_texels = float(np.abs(inputs.ring).max()) if len(inputs.ring) else 1.0
    _set(prog, "u_ring_min_scale", min(1.0, 1.0 / max(reach_texels, 1.0)))
    _set(prog, "u_cover_scale", inputs.cover_scale)
    _set(prog, "u_cover_h", inputs.cover_h)
    # textures
    sky.depth.use(UNIT_SKY)
    _set(prog, "u_sky_depth", UNIT_SKY)
    inputs.noise.use(UNIT_NOISE)
    _set(prog, "u_noise", UNIT_NOISE)
    inputs.control.use(UNIT_CONTROL)
    _set(prog, "u_control", UNIT_CONTROL)
    if inputs.cube is not None:
        inputs.cube.use(UNIT_CUBE)
        _set(prog, "u_normalize_cube", UNIT_CUBE)
    for i, t in enumerate(inputs.ring_packed):
        t.use(UNIT_RING0 + i)
    if inputs.ring_packed:
        units = np.arange(UNIT_RING0, UNIT_RING0 + len(inputs.ring_packed), dtype=np.int32)
        _set(prog, "u_ring_packed", units.tobytes())


def near_reach(camera, aspect: float) -> float:
    """How far from the eye the near plane's corners lie, world units."""
    t = math.tan(math.radians(camera.fov) / 2.0)
    return camera.near * math.sqrt(1.0 + t * t * (1.0 + aspect * aspect))


def draw(kit, gpu_scene, pass_defines: dict, setup, camera=None, aspect: float = 1.0,
         program: str = "surface.glsl", thickness: float = 0.0):
    """Draw every mesh, in scene order, into the bound framebuffer, each with the variant
    of ``program`` (surface.glsl, or gbuffer.glsl for deferred shading) made for what it
    has (``GpuMesh.defines``). ``setup(prog)`` sets the per-pass uniforms, once for each
    program used. With ``camera``, back faces of closed meshes seen from outside are
    skipped (``GpuMesh.may_cull``; ``thickness``: how far method 1 moves the surface out):
    the image is the same, the work smaller. ``kit``: gl.kit.Kit."""
    ctx, programs = kit.ctx, kit.programs
    ready = set()
    margin = near_reach(camera, aspect) + thickness if camera is not None else 0.0
    if camera is not None:  # whatever a host application left set
        ctx.front_face = "ccw"
        ctx.cull_face = "back"
    for i, mesh in enumerate(gpu_scene.meshes):
        if camera is not None and mesh.may_cull(camera.eye, margin):
            ctx.enable(moderngl.CULL_FACE)
        else:
            ctx.disable(moderngl.CULL_FACE)
        prog = programs.get(program, **pass_defines, **mesh.defines)
        if prog.glo not in ready:
            setup(prog)
            ready.add(prog.glo)
        if mesh.texture is not None:
            mesh.texture.use(UNIT_ALBEDO)
            _set(prog, "u_albedo", UNIT_ALBEDO)
        _set(prog, "u_alpha_cutoff", mesh.alpha_cutoff)
        _set(prog, "u_color", mesh.color)
        _set(prog, "u_double_sided", mesh.double_sided)
        _set(prog, "u_unlit", mesh.unlit)
        _set(prog, "u_mesh_index", i)
        mesh.set_uniforms(prog)
        gpu_scene.vertex_array(i, prog).render(moderngl.TRIANGLES)
    ctx.disable(moderngl.CULL_FACE)


def resolve(kit, camera, aspect: float, size, params, inputs: SurfaceInputs, gbuffer,
            write_aovs: bool, timeline: bool = False):
    """Deferred shading's second pass into the bound framebuffer (whose depth is the
    geometry pass's): one full-screen triangle, the snow of each covered pixel.
    ``gbuffer``: the two textures written by gbuffer.glsl (three with ``timeline``: the
    object-space point and residual)."""
    d = defines(params, write_aovs, control=inputs.has_control, timeline=timeline)
    prog = kit.programs.get("resolve.glsl", **{k: v for k, v in d.items() if k not in ("SNOW", "DISPLACE", "LAYER")})
    view_proj = camera.projection(aspect) @ camera.view()
    _set(prog, "u_inverse_view_proj", gl_bytes(np.linalg.inv(view_proj)))
    _set(prog, "u_viewport", (float(size[0]), float(size[1])))
    _set(prog, "u_eye", tuple(float(c) for c in camera.eye))
    _set(prog, "u_pixel_angle", 2.0 * math.tan(math.radians(camera.fov) / 2.0) / size[1])
    set_snow_uniforms(prog, params, inputs)
    for unit, name, tex in zip(UNIT_GBUFFER, GBUFFER_SAMPLERS + ("u_gbuffer_object",), gbuffer):
        tex.use(unit)
        _set(prog, name, unit)
    kit.empty_vao(prog).render(moderngl.TRIANGLES, vertices=3)


def forward(kit, gpu_scene, camera, aspect: float, params, inputs: SurfaceInputs, timeline: bool = False,
            **switches) -> None:
    """The paper's single forward pass (or one layer of method 2: ``switches`` are those of
    ``defines``) into the bound framebuffer."""
    # method 2's layer is displaced along f_inc-weighted normals and may fold: no culling
    cull = camera if switches.get("layer", 0) != 2 else None
    draw(kit, gpu_scene, defines(params, control=inputs.has_control, timeline=timeline, **switches),
         lambda prog: set_uniforms(prog, camera, aspect, params, inputs),
         camera=cull, aspect=aspect, thickness=inputs.thickness if switches.get("displace", 0) == 1 else 0.0)
