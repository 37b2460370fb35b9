"""The surface pass: the scene from the camera, shaded with the paper's snow."""

from __future__ import annotations

import math
from dataclasses import dataclass

import moderngl
import numpy as np

from ..camera import gl_bytes
from ..snow.derive import Derived
from ..snow.noise import SECOND_LOOKUP_OFFSET
from ..params import RING_OF_CONE, slide_cosines
from ..snow.vertex import DEPTH_EPSILON_STEPS, DEPTH_STEP

#: Texture units, fixed for every program (units 5..12 hold up to 8 packed ring blocks).
UNIT_ALBEDO, UNIT_SKY, UNIT_NOISE, UNIT_CONTROL, UNIT_CUBE, UNIT_RING0 = 0, 1, 2, 3, 4, 5
#: The deferred G-buffer's textures (and a snowfall's object-space point), read by resolve.glsl:
#: units 13-15, and the albedo's unit 0 for the last (the resolve reads no mesh texture; GL
#: promises 16 units a stage, 0-15).
UNIT_GBUFFER = (13, 14, 15, UNIT_ALBEDO)
GBUFFER_SAMPLERS = ("u_gbuffer_base", "u_gbuffer_surface", "u_gbuffer_snow_normal", "u_gbuffer_object")


@dataclass
class SurfaceInputs:
    """What the surface pass reads besides the scene: every texture already on the GPU,
    and the draw's derived values."""

    sky: object                 # passes.sky.SkyMap
    ring: np.ndarray            # (k, 2) int32 ring offsets, texels
    ring_packed: list           # textures of passes.sky.pack_ring, or []
    noise: moderngl.Texture     # 3D RGBA8, repeat, linear (None: the CPU reads the snow back)
    control: moderngl.Texture   # 2D R, [0, 1]
    has_control: bool           # False: ``control`` is the 1x1 white stand-in
    white: moderngl.Texture     # 1x1 white, for meshes without a texture
    cube: moderngl.Texture | None
    derived: Derived            # snow.derive.Derived: ring reach, noise frequency, the switches
    thickness: float            # the depth displaced by where f_p = 1, world units (derived's;
                                # a snowfall's deepest snow; 0: no displacement)
    cover_scale: float = 1.0    # a snowfall's T / τ (surface_common.glsl, TIMELINE)
    cover_h: float = 1.0        # its τ, hours


#: A layer's displacement and kind (snow.plan) as surface_common.glsl's DISPLACE and LAYER.
DISPLACE_SWITCH = {"none": 0, "method1": 1, "layer": 2}
LAYER_SWITCH = {"surface": 0, "under": 1, "layer": 2}


def snow_switches(params, inputs: SurfaceInputs) -> dict:
    """The compile-time switches of every program that computes the snow's terms (f_e,
    f_inc, f_p and the noise): vertex_snow.glsl, and those below."""
    return {
        "RING_SAMPLES": params.ring_samples,
        "NOISE_OCTAVES": params.noise_octaves,
        "NOISE_LOOKUPS": params.noise_lookups,
        "PACKED_RING": int(inputs.derived.packed_ring),
        "HAS_CONTROL": int(inputs.has_control),
        "RIM_BLOCKER": int(inputs.derived.rim_blocker),
        "SLIDE": int(params.slide == "repose"),
    }


def shading_switches(params, inputs: SurfaceInputs) -> dict:
    """The switches of a program that also shades the snow (bake.glsl, and those below):
    the §4.3 cube map's normalisation."""
    return {**snow_switches(params, inputs), "CUBE_NORMALIZE": int(params.cube_map_normalize)}


def pixel_switches(params, inputs: SurfaceInputs, plan) -> dict:
    """The switches of a program that shades the camera's pixels (resolve.glsl, and those
    below): the receiver slope's source, the intermediates, a snowfall's state. plan:
    snow.plan.Plan."""
    return {**shading_switches(params, inputs), "SLOPE_FROM_DERIVATIVES": int(params.slope_bias == "derivatives"),
            "WRITE_AOVS": int(plan.write_aovs), "TIMELINE": int(plan.timeline)}


def layer_switches(params, inputs: SurfaceInputs, plan, layer) -> dict:
    """The switches of a pass over the meshes (surface.glsl, gbuffer.glsl) drawing ``layer``
    (snow.plan.Layer) of ``plan``; the per-mesh ones are ``GpuMesh.defines``."""
    return {**pixel_switches(params, inputs, plan), "WRITE_AOVS": int(layer.aovs), "SNOW": int(plan.snow),
            "DISPLACE": DISPLACE_SWITCH[layer.displacement], "LAYER": LAYER_SWITCH[layer.kind]}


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
    reach = inputs.derived.ring_reach
    _set(prog, "u_ring_bias", params.curvature_bias * reach / sky.view.depth_range)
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
    _set(prog, "u_noise_frequency", inputs.derived.noise_frequency)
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
    _set(prog, "u_ring_world", max(reach, 1e-30))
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
        vao = gpu_scene.vertex_array(i, prog)
        _set(prog, "u_skirt", False)
        vao.render(moderngl.TRIANGLES, vertices=3 * mesh.triangles)
        if mesh.skirts:  # the steps between a crease's sides (of no area undisplaced), seen from both sides
            ctx.disable(moderngl.CULL_FACE)
            _set(prog, "u_skirt", True)
            vao.render(moderngl.TRIANGLES, vertices=3 * mesh.skirts, first=3 * mesh.triangles)
    ctx.disable(moderngl.CULL_FACE)


def resolve(kit, camera, aspect: float, size, params, inputs: SurfaceInputs, gbuffer, plan):
    """Deferred shading's second pass into the bound framebuffer (whose depth is the
    geometry pass's): one full-screen triangle, the snow of each covered pixel.
    ``gbuffer``: the three textures written by gbuffer.glsl (four with ``plan.timeline``:
    the object-space point and residual); plan: snow.plan.Plan."""
    prog = kit.programs.get("resolve.glsl", **pixel_switches(params, inputs, plan))
    view_proj = camera.projection(aspect) @ camera.view()
    _set(prog, "u_inverse_view_proj", gl_bytes(np.linalg.inv(view_proj)))
    _set(prog, "u_viewport", (float(size[0]), float(size[1])))
    _set(prog, "u_eye", tuple(float(c) for c in camera.eye))
    _set(prog, "u_pixel_angle", 2.0 * math.tan(math.radians(camera.fov) / 2.0) / size[1])
    set_snow_uniforms(prog, params, inputs)
    for unit, name, tex in zip(UNIT_GBUFFER, GBUFFER_SAMPLERS, gbuffer):
        tex.use(unit)
        _set(prog, name, unit)
    kit.empty_vao(prog).render(moderngl.TRIANGLES, vertices=3)


def forward(kit, gpu_scene, camera, aspect: float, params, inputs: SurfaceInputs, plan, layer, over=None) -> None:
    """One forward pass over the meshes into the bound framebuffer: the paper's single
    pass, or one of method 2's two (plan: snow.plan.Plan; layer: one of its layers). A
    blended layer (method 2's snow) is drawn into ``over`` (the framebuffer of the image
    without intermediates), alpha-blended where its depth is not behind what is there."""
    if layer.blended:
        ctx = kit.ctx
        with ctx.scope(over, enable=moderngl.DEPTH_TEST | moderngl.BLEND):
            ctx.viewport = (0, 0, *over.size)
            ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
            ctx.depth_func = "<="
            try:
                # displaced along f_inc-weighted normals, the layer may fold: no culling
                draw(kit, gpu_scene, layer_switches(params, inputs, plan, layer),
                     lambda prog: set_uniforms(prog, camera, aspect, params, inputs), aspect=aspect)
            finally:
                ctx.depth_func = "<"
        return
    draw(kit, gpu_scene, layer_switches(params, inputs, plan, layer),
         lambda prog: set_uniforms(prog, camera, aspect, params, inputs),
         camera=camera, aspect=aspect, thickness=inputs.thickness if layer.displacement == "method1" else 0.0)
