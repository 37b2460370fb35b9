"""Renderer: scene + camera + parameters -> Frame, headless or in a window's context.

Caches by content: the scene's GPU buffers (per Scene object: scenes are immutable),
the noise volume by (seed, size), the occlusion map by (scene, direction, map size),
the packed ring by (map, ring offsets), programs by (file, defines). Each keeps one entry
and releases it when it is replaced, but programs: the MAX_PROGRAMS most recently used
(gl/programs.py), with the VAOs made for them. A renderer dropped without release() is
released when it is collected (_release_gl).
"""

from __future__ import annotations

import functools
import math
import time
import weakref
from contextlib import contextmanager
from dataclasses import replace

import moderngl
import numpy as np

from .camera import Camera
from .errors import GLError, ParamError
from .frame import Frame
from .gl import programs as gl_programs
from .gl.context import create_context, describe, egl_current, egl_make_current
from .gl.meshes import GL_SRGB8_ALPHA8, GpuScene
from .heap import fix_mmap_threshold
from .noise import noise_volume
from .params import (AUTO_NOISE_TILE_FRACTION, AUTO_RING_RADIUS_FRACTION, AUTO_THICKNESS_FRACTION,
                     SnowParams)
from .passes.displace import gpu_vertex_snow
from .vertex_snow import depth_limits, from_values, limited, vertex_snow
from .passes import readback, surface
from .passes.accumulate import upload_instant
from .passes.sky import footprint, pack_ring, render_sky_map, ring_offsets, union

#: Largest image side accepted, pixels (GL_MAX_RENDERBUFFER_SIZE is at least this on
#: every driver we target; llvmpipe allows 16384).
MAX_IMAGE_SIDE = 16384
#: GL_FRAMEBUFFER_SRGB: writes to an sRGB target are encoded (and blended) by the GPU.
GL_FRAMEBUFFER_SRGB = 0x8DB9
#: Widest rim a blocker rim may reach, map texels (its ring then samples this far out).
MAX_BLOCKER_RING_TEXELS = 128
#: Most GPU memory the §6 packed ring textures may take, bytes (RGBA float32 per block).
MAX_PACKED_RING_BYTES = 2 * 1024 ** 3


def normalize_cube_faces(size: int) -> bytes:
    """§4.3: the six faces (+x, -x, +y, -y, +z, -z) of a cube map whose texels hold
    their own unit direction as 0.5 * dir + 0.5, RGB uint8."""
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    b, a = np.meshgrid(c, c, indexing="ij")  # rows: t (b), columns: s (a)
    one = np.ones_like(a)
    faces = [(one, -b, -a), (-one, -b, a), (a, one, b), (a, -one, -b), (a, -b, one), (-a, -b, -one)]
    out = []
    for x, y, z in faces:
        v = np.stack([x, y, z], axis=-1)
        v /= np.linalg.norm(v, axis=-1, keepdims=True)
        out.append(np.rint((v * 0.5 + 0.5) * 255.0).astype(np.uint8))
    return np.ascontiguousarray(np.stack(out)).tobytes()


#: A renderer's attributes that hold GL objects (or lists, tuples or dicts of them; ctx and
#: programs apart), released by _release_gl, framebuffers before what they draw into.
GL_ATTRIBUTES = ("_timeline_fbo", "_gbuffer_aov_fbo", "_gbuffer_fbo", "_fbo", "_layer_fbo", "_image_fbo",
                 "_gbuffer", "_timeline_tex", "_targets", "_image_tex", "_depth", "_gpu_scene", "_sky",
                 "_sky_static", "_noise", "_cube", "_control", "_white", "_ring_packed", "_empty_vaos")
#: Attributes that only keep data alive for a cache (numpy arrays, the scene); dropped too.
CACHE_ATTRIBUTES = ("_vertex_snow", "_vertex_control", "_control_ref", "_last_color", "_instant_ref")


def _moving_corners(scene, pose) -> np.ndarray:
    """(k, 3) world corners of the boxes of the meshes ``pose`` moves, where it puts them."""
    out = []
    for mesh, t in zip(scene.meshes, pose.transforms):
        if t is not None:
            lo, hi = mesh.bounds
            box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            out.append(box @ np.asarray(t)[:3, :3].T + np.asarray(t)[:3, 3])
    return np.concatenate(out) if out else np.zeros((0, 3))


def _release_gl(state: dict, collected: bool = False) -> None:
    """Free the GL objects of a renderer, given its attribute dict, and the context it made.

    Run once, by ``release()`` or when a dropped renderer is collected (``collected``: at
    any moment, maybe in the middle of another renderer's work): the EGL context current
    before is current again afterwards (unless it was this one), and the objects are
    deleted only when this renderer's context did become current, so no other context
    loses objects of the same names. A context handed in (a window's) is never released,
    and never made current by the collector (its window may be gone by then: its objects
    are freed here only if it is current anyway, else with the context).
    """
    ctx = state.get("ctx")
    if ctx is None:
        return
    state["ctx"] = None  # from here on the renderer is released, whatever happens below
    owned = state.get("_owns_ctx", False)
    mine = state.get("_egl_context")
    before = egl_current()
    try:
        usable = False
        if collected and not owned and (mine is None or before is None or before[3] != mine):
            pass  # the host's context, not current: leave it alone
        elif not isinstance(ctx.mglo, moderngl.InvalidObject):  # a window may have gone first
            ctx.__enter__()
            now = egl_current()
            # did this renderer's context become current? (its handle, for an EGL one; no
            # EGL context at all, for a window's GLX one)
            usable = (now is not None and now[3] == mine) if mine is not None else now is None
        if usable:
            for name in GL_ATTRIBUTES:
                value = state.get(name)
                for r in (value.values() if isinstance(value, dict) else
                          value if isinstance(value, (list, tuple)) else (value,)):
                    if r is not None:
                        r.release()
            if state.get("programs") is not None:
                state["programs"].release()
    finally:
        for name in GL_ATTRIBUTES + CACHE_ATTRIBUTES:  # keep no GPU wrappers or data alive
            if name in state:
                value = state[name]
                state[name] = type(value)() if isinstance(value, (list, dict)) else None
        if before is not None and before[3] != mine:
            egl_make_current(before)  # another renderer's context: current again
        elif owned:
            egl_make_current(None)  # this one: not current, so destroying it frees it now
        if owned:
            ctx.release()


def _forget_program(state: dict, program) -> None:
    """ProgramCache evicts ``program``: release the VAOs a renderer made for it."""
    gpu = state.get("_gpu_scene")
    if gpu is not None:
        gpu.forget_program(program)
    vao = (state.get("_empty_vaos") or {}).pop(program.glo, None)
    if vao is not None:
        vao.release()


def _current(method):
    """Make this renderer's context current before ``method``: several renderers (or a
    window) may live in one process, and GL calls go to whichever context is current.
    The context stays current afterwards (so GL objects a caller holds keep working)."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        if self.ctx is None:
            raise GLError("this Renderer was released (release() or close()); make a new Renderer")
        self.ctx.__enter__()  # eglMakeCurrent; deliberately not undone on return
        return method(self, *args, **kwargs)

    return wrapper


class Renderer:
    """Renders scenes with snow at a fixed image size.

    size: (width, height) pixels. ctx: a ModernGL context to draw with (a window's);
    None creates a headless EGL one.
    """

    def __init__(self, size=(800, 600), ctx: moderngl.Context | None = None):
        fix_mmap_threshold()  # once per process: freed frames go back to the system (heap.py)
        self._owns_ctx = ctx is None  # a context it made is released with it
        self.ctx = ctx if ctx is not None else create_context()
        self.ctx.__enter__()
        #: This renderer's EGL context handle (None for a window's GLX one): release()
        #: checks that it is current before deleting GL objects by name.
        self._egl_context = (egl_current() or (None,) * 4)[3]
        # release() runs this once; a renderer dropped without release() runs it when it is
        # collected. It holds the attribute dict, never the renderer itself.
        self._finalizer = weakref.finalize(self, _release_gl, self.__dict__, True)
        self._finalizer.atexit = False  # at exit the process's memory goes anyway
        self._setup(size)

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    @_current
    def _setup(self, size):
        self.programs = gl_programs.ProgramCache(self.ctx)  # at most MAX_PROGRAMS
        self.programs.on_evict(functools.partial(_forget_program, self.__dict__))
        self._gpu_scene = None
        self._sky = None
        self._sky_key = None
        self._sky_static = None  # a snowfall's map of the meshes that stay
        self._sky_static_key = None
        self._sky_moving = None  # where the moving meshes lie in the last map made from it
        self._ring_key = None
        self._ring_packed: list = []
        self._noise = None
        self._noise_key = None
        self._cube = None
        self._cube_size = None
        self._control = None
        self._control_key = None
        self._control_version = 0
        self._white = self.ctx.texture((1, 1), 4, bytes([255, 255, 255, 255]))
        self._fbo = None
        self._layer_fbo = None
        self._vertex_key = None
        self._vertex_snow = None
        self._offsets_hold = None  # which per-vertex snow the GPU's offsets are made from
        self._last_timeline = False
        self._gbuffer = None
        self._gbuffer_fbo = None
        self._gbuffer_aov_fbo = None
        self._targets: list = []
        self._empty_vaos: dict = {}
        #: When True, draw() finishes the GPU's work after each pass and records its
        #: milliseconds in ``pass_ms`` (the benchmark's per-pass figures; slower).
        self.profile = False
        self.pass_ms: dict = {}
        self._mark_time = 0.0
        self.size = None
        self.resize(size)
        #: How many times each cached thing was (re)made, for tests and the viewer.
        self.stats = {"sky": 0, "ring": 0, "noise": 0, "upload": 0, "vertex_snow": 0}

    # --- set-up ---------------------------------------------------------------------------------
    @property
    @_current
    def info(self) -> dict:
        return describe(self.ctx)

    @_current
    def gl_error(self) -> str:
        """The context's error flag ("GL_NO_ERROR" when all is well)."""
        return self.ctx.error

    @_current
    def resize(self, size):
        w, h = (int(v) for v in size)
        if not (1 <= w <= MAX_IMAGE_SIDE and 1 <= h <= MAX_IMAGE_SIDE):
            raise ParamError(f"image size {w}x{h} is out of range [1, {MAX_IMAGE_SIDE}] pixels a side")
        if self.size == (w, h):
            return
        limit = self.max_image_side
        if w > limit or h > limit:
            raise GLError(f"{self.info['renderer']} draws images of at most {limit} pixels a side, not {w}x{h}")
        self._release_targets()
        self.size = None  # until the image's targets exist
        # the image alone (no intermediates): 8-bit sRGB, encoded by the GPU, a quarter of
        # the bytes to clear, write and read back; the float targets of render() are made
        # on first use (_aov_fbos), so an image alone never pays for them
        with self._allocating("the image", (w, h)) as made:
            depth = made(self.ctx.depth_renderbuffer((w, h)))
            tex = made(self.ctx.texture((w, h), 4, internal_format=GL_SRGB8_ALPHA8))
            fbo = made(self.ctx.framebuffer(color_attachments=[tex], depth_attachment=depth))
        self._depth, self._image_tex, self._image_fbo = depth, tex, fbo
        self.size = (w, h)
        self._last_color = self._image_tex

    @property
    @_current
    def max_image_side(self) -> int:
        """The largest image side this GL draws: its texture, renderbuffer and viewport limits."""
        info = self.ctx.info
        dims = info.get("GL_MAX_VIEWPORT_DIMS", (MAX_IMAGE_SIDE, MAX_IMAGE_SIDE))
        return int(min(MAX_IMAGE_SIDE, info.get("GL_MAX_TEXTURE_SIZE", MAX_IMAGE_SIDE),
                       info.get("GL_MAX_RENDERBUFFER_SIZE", MAX_IMAGE_SIDE), *dims))

    def _check_size(self):
        if self.size is None:
            raise GLError("this renderer has no image: its last resize failed; resize() it to a "
                          "size the GL can hold")

    @contextmanager
    def _allocating(self, what: str, size):
        """Yield ``made(obj) -> obj``, which records each GL object as it is made. If the
        driver refuses one, the objects of this block are released and one clear GLError
        says what and at which size; whatever was made before stays usable."""
        objects = []

        def made(obj):
            objects.append(obj)
            return obj

        try:
            yield made
        except moderngl.Error as e:
            for obj in reversed(objects):
                obj.release()
            w, h = size
            raise GLError(f"{self.info['renderer']} cannot make {what} at {w}x{h} pixels "
                          f"({str(e).strip()}); try a smaller size") from e

    def _aov_fbos(self):
        """render()'s targets, made on first use at this size: colour, snow, position and
        normal (RGBA32F each, 64 bytes a pixel) with the image's depth; (all four, the
        colour alone for method 2's layer) framebuffers."""
        self._check_size()
        if self._fbo is None:
            w, h = self.size
            with self._allocating("the intermediate arrays (64 bytes a pixel)", self.size) as made:
                targets = [made(self.ctx.texture((w, h), 4, dtype="f4")) for _ in range(4)]
                fbo = made(self.ctx.framebuffer(color_attachments=targets, depth_attachment=self._depth))
                # method 2's snow layer writes colour only, over the first pass's depth
                layer = made(self.ctx.framebuffer(color_attachments=targets[:1], depth_attachment=self._depth))
            self._targets, self._fbo, self._layer_fbo = targets, fbo, layer
        return self._fbo, self._layer_fbo

    def _release_targets(self):
        self._release_gbuffer()
        for r in (getattr(self, "_fbo", None), getattr(self, "_layer_fbo", None), *getattr(self, "_targets", []),
                  getattr(self, "_image_fbo", None), getattr(self, "_image_tex", None), getattr(self, "_depth", None)):
            if r is not None:
                r.release()
        self._fbo = self._layer_fbo = self._image_fbo = self._image_tex = self._depth = None
        self._targets = []

    def _gbuffer_fbos(self):
        """Deferred shading's targets, made on first use at this size: (G-buffer, the
        coverage target alone) framebuffers. The G-buffer is the surface point (RGBA32F)
        and normal, slope and albedo packed in RGBA32UI, 32 bytes a pixel."""
        self._check_size()
        if self._gbuffer is None:
            with self._allocating("the G-buffer (32 bytes a pixel)", self.size) as made:
                tex = [made(self.ctx.texture(self.size, 4, dtype="f4")), made(self.ctx.texture(self.size, 4, dtype="u4"))]
                for t in tex:
                    t.filter = (moderngl.NEAREST, moderngl.NEAREST)
                fb = self.ctx.framebuffer
                fbos = (made(fb(color_attachments=tex, depth_attachment=self._depth)),
                        made(fb(color_attachments=tex[:1])))
            self._gbuffer, self._gbuffer_fbo = tex, fbos
        return self._gbuffer_fbo

    def _gbuffer_aov_fbos(self):
        """With intermediates: (G-buffer + position and normal targets, colour + snow
        targets) framebuffers, made on first use."""
        if self._gbuffer_aov_fbo is None:
            self._gbuffer_fbos()
            self._aov_fbos()
            fb, d, tex = self.ctx.framebuffer, self._depth, self._gbuffer
            with self._allocating("the G-buffer", self.size) as made:
                fbos = (made(fb(color_attachments=[*tex, *self._targets[2:4]], depth_attachment=d)),
                        made(fb(color_attachments=self._targets[:2], depth_attachment=d)))
            self._gbuffer_aov_fbo = fbos
        return self._gbuffer_aov_fbo

    def _timeline_fbos(self):
        """A snowfall's G-buffer: (image, with-AOV) geometry framebuffers that also hold the
        object-space point and residual (RGBA32F, 16 bytes a pixel more), made on first use."""
        if getattr(self, "_timeline_fbo", None) is None:
            self._gbuffer_fbos()
            self._gbuffer_aov_fbos()
            fb, d, tex = self.ctx.framebuffer, self._depth, self._gbuffer
            with self._allocating("a snowfall's G-buffer (16 bytes a pixel)", self.size) as made:
                obj = made(self.ctx.texture(self.size, 4, dtype="f4"))
                obj.filter = (moderngl.NEAREST, moderngl.NEAREST)
                fbos = (made(fb(color_attachments=[*tex, obj], depth_attachment=d)),
                        made(fb(color_attachments=[*tex, *self._targets[2:4], obj], depth_attachment=d)))
            self._timeline_tex, self._timeline_fbo = obj, fbos
        return self._timeline_fbo

    def _release_gbuffer(self):
        for r in [*(getattr(self, "_timeline_fbo", None) or []), getattr(self, "_timeline_tex", None),
                  *(getattr(self, "_gbuffer_aov_fbo", None) or []), *(getattr(self, "_gbuffer", None) or []),
                  *(getattr(self, "_gbuffer_fbo", None) or [])]:
            if r is not None:
                r.release()
        self._gbuffer = None
        self._gbuffer_fbo = None
        self._gbuffer_aov_fbo = None
        self._timeline_fbo = self._timeline_tex = None

    def _scene(self, scene) -> GpuScene:
        if self._gpu_scene is None or self._gpu_scene.scene is not scene:
            if self._gpu_scene is not None:
                self._gpu_scene.release()
            self._gpu_scene = GpuScene(self.ctx, scene)
            self._sky_key = None
            self._vertex_key = None
            self.stats["upload"] += 1
        return self._gpu_scene

    def _posed(self, scene, pose=None) -> GpuScene:
        """The scene on the GPU with every mesh where ``pose`` (snowfall.Pose) puts it."""
        gpu = self._scene(scene)
        gpu.set_pose(None if pose is None else pose.transforms)
        return gpu

    @_current
    def sky_map(self, scene, params: SnowParams, pose=None):
        """The occlusion map for ``scene`` along ``params.direction`` (cached), its meshes
        where ``pose`` (snowfall.Pose) puts them: made again only when that changes."""
        gpu = self._posed(scene, pose)
        key = (id(scene), params.direction, params.map_size, None if pose is None else pose.key)
        if key != self._sky_key:
            fit = None if pose is None else pose.sky_points
            moving = None if pose is None else [t is not None for t in pose.transforms]
            base = None
            if moving is not None and any(moving) and not all(moving):
                # the meshes that stay, drawn once for this fit and direction; each map
                # then starts from a copy of theirs and draws only the moving ones
                static_key = (id(scene), params.direction, params.map_size, pose.key[1], tuple(moving))
                if static_key != self._sky_static_key:
                    self._sky_static = render_sky_map(self.ctx, self.programs, gpu, params.direction,
                                                      params.map_size, self._white, fit_points=fit,
                                                      reuse=self._sky_static, only=[not m for m in moving])
                    self._sky_static_key = static_key
                base = self._sky_static
            restore = None
            if base is not None:
                corners = _moving_corners(scene, pose)
                now = footprint(base.view, corners, params.map_size)
                state = self._sky_moving  # (static key, rectangle) of what the last map holds
                if state is not None and state[0] == self._sky_static_key and self._sky is not None \
                        and self._sky.size == params.map_size:
                    restore = union(state[1], now)  # only where the movers were or are
                self._sky_moving = (self._sky_static_key, now)
            else:
                self._sky_moving = None
            # the old map's texture is drawn over (or released, at another size)
            self._sky = render_sky_map(self.ctx, self.programs, gpu, params.direction,
                                       params.map_size, self._white, fit_points=fit, reuse=self._sky,
                                       only=moving if base is not None else None, base=base, restore=restore,
                                       view=None if base is None else base.view)
            self._sky_key = key
            self._ring_key = None
            self.stats["sky"] += 1
        return self._sky

    def ring_radius(self, params: SnowParams, scene=None) -> float:
        """The ring radius in world units: params.ring_radius, or the automatic one, a share
        of the occlusion map's extent (of ``scene``'s map, made if need be; without
        ``scene``, of the last map made)."""
        if params.ring_radius is not None:
            return params.ring_radius
        if scene is not None:
            self.sky_map(scene, params)
        if self._sky is None:
            raise ParamError("the automatic ring radius depends on the scene: pass it, "
                             "ring_radius(params, scene)")
        return AUTO_RING_RADIUS_FRACTION * max(self._sky.view.extent)

    def ring_reach(self, params: SnowParams, scene=None) -> float:
        """World radius of the ring's offsets: the ring radius for the paper's fixed rim;
        for rim = blocker the widest rim searched: the scene's depth seen from the sky ×
        tan(fall spread), at least the ring radius, at most MAX_BLOCKER_RING_TEXELS texels."""
        radius = self.ring_radius(params, scene)
        if params.rim != "blocker":
            return radius
        view, size = self._sky.view, self._sky.size
        texel = max(view.extent) / size
        tall = view.depth_range * math.tan(math.radians(params.fall_spread_deg))
        return max(radius, min(tall, MAX_BLOCKER_RING_TEXELS * texel))

    def invalidate_sky(self):
        """Forget the occlusion map (and what was made from it): the next draw re-renders it."""
        self._sky_key = None
        self._vertex_key = None

    @_current
    def sky_data(self, scene, params: SnowParams):
        """The occlusion map read back for the CPU (vertex_snow.SkyData), cached."""
        return self.sky_map(scene, params).data()

    def thickness(self, scene, params: SnowParams) -> float:
        """Snow depth where f_p = 1, world units (params.thickness or the automatic one)."""
        if params.displacement == "off":
            return 0.0
        if params.thickness is not None:
            return params.thickness
        return AUTO_THICKNESS_FRACTION * scene.radius

    def noise_frequency(self, scene, params: SnowParams) -> float:
        """Base-octave noise tiles per world unit."""
        tile = params.noise_tile if params.noise_tile is not None else AUTO_NOISE_TILE_FRACTION * scene.radius
        return 1.0 / max(tile, 1e-30)

    @_current
    def vertex_snow(self, scene, params: SnowParams, control=None, pose=None) -> list:
        """Method 1's pre-processing (§4.1.1): per-vertex snow of every mesh from the
        read-back occlusion map (a list of vertex_snow.VertexSnow), cached with the map;
        the meshes where ``pose`` (snowfall.Pose) puts them."""
        self._control_texture(control)  # checked (and uploaded) before any work
        sky = self.sky_map(scene, params, pose)
        ring, _ = self._ring(params)
        key = (self._sky_key, ring.tobytes(), params.exposure_noise, params.inclination_noise,
               params.slide, params.slide_limit_deg, params.slide_falloff_deg, params.support,
               params.rim, params.fall_spread_deg, params.displacement,
               # the depth limits compare with the thickness; without them it does not matter
               self.thickness(scene, params) if (params.slide == "repose" or params.support == "width") else None,
               params.depth_bias, params.curvature_bias, params.seed, params.noise_size,
               params.noise_octaves, params.noise_lookups, self.noise_frequency(scene, params), id(control), self._control_version,
               params.vertex_snow, params.packed_ring)
        if key != self._vertex_key:
            limits = params.displacement != "off" and (params.slide == "repose" or params.support == "width")
            widths = [None] * len(scene.meshes)
            support = False  # whether the GPU measured the support widths
            if params.vertex_snow == "gpu":
                inputs = self.surface_inputs(scene, params, control, pose)
                support = limits and params.support == "width"
                values = gpu_vertex_snow(self.ctx, self.programs, self._gpu_scene, params, inputs,
                                         self._image_fbo, support=support)
                self._vertex_snow = [from_values(m, v) for m, v in zip(scene.meshes, values)]
                if support:
                    widths = [np.where(v[:, 3] < 0, np.inf, v[:, 3]).astype(np.float64) for v in values]
            else:
                volume = noise_volume(params.seed, params.noise_size)
                models = [None] * len(scene.meshes) if pose is None else pose.transforms
                self._vertex_snow = [
                    vertex_snow(m, sky.data(), params, ring, self.ring_reach(params), volume,
                                self.noise_frequency(scene, params), control, model)
                    for m, model in zip(scene.meshes, models)]
            if limits:
                # the GPU measured the support widths; the read-back path measures them on the CPU
                data = sky.data() if params.support == "width" and not support else None
                models = [None] * len(scene.meshes) if pose is None else pose.transforms
                thickness = self.thickness(scene, params)
                self._vertex_snow = [limited(m, v, thickness, depth_limits(m, params, data, model, w))
                                     for m, v, model, w in zip(scene.meshes, self._vertex_snow, models, widths)]
            self._vertex_key = key
            self._offsets_hold = None
            self._vertex_control = control  # keep it alive so id() stays unique
            self.stats["vertex_snow"] += 1
        if self._offsets_hold != key:  # (a snowfall's instant may have put its own there)
            self._gpu_scene.write_offsets([v.offset for v in self._vertex_snow])
            self._offsets_hold = key
        return self._vertex_snow

    def _ring(self, params: SnowParams):
        sky = self._sky
        offsets = ring_offsets(params.ring_samples, self.ring_reach(params), sky.view.extent, sky.size)
        packed = []
        if params.packed_ring and params.ring_samples > 0 and params.rim == "fixed":
            key = (self._sky_key, offsets.tobytes())
            if key != self._ring_key:
                for t in self._ring_packed:
                    t.release()
                self._ring_packed = pack_ring(self.ctx, self.programs, sky, offsets)
                self._ring_key = key
                self.stats["ring"] += 1
            packed = self._ring_packed
        return offsets, packed

    def _noise_texture(self, params: SnowParams):
        key = (params.seed, params.noise_size)
        if key != self._noise_key:
            if self._noise is not None:
                self._noise.release()
            s = params.noise_size
            self._noise = self.ctx.texture3d((s, s, s), 4, noise_volume(params.seed, s).tobytes())
            self._noise.filter = (moderngl.LINEAR, moderngl.LINEAR)
            self._noise.repeat_x = self._noise.repeat_y = self._noise.repeat_z = True
            self._noise_key = key
            self.stats["noise"] += 1
        return self._noise

    def _cube_texture(self, params: SnowParams):
        if not params.cube_map_normalize:
            return None
        if self._cube_size != params.cube_map_size:
            if self._cube is not None:
                self._cube.release()
            s = params.cube_map_size
            self._cube = self.ctx.texture_cube((s, s), 3, normalize_cube_faces(s))
            self._cube.filter = (moderngl.LINEAR, moderngl.LINEAR)
            self._cube_size = s
        return self._cube

    def _control_texture(self, control):
        if control is None:
            return self._white
        key = id(control)
        if key != self._control_key:
            c = np.asarray(control, dtype=np.float32)
            if c.ndim != 2 or not np.all(np.isfinite(c)):
                raise ParamError("the control map must be a finite (h, w) array")
            if c.size and (c.min() < 0.0 or c.max() > 1.0):
                raise ParamError(f"the control map must lie in [0, 1], not [{c.min():g}, {c.max():g}] "
                                 "(an 8-bit image: divide by 255)")
            if self._control is not None:
                self._control.release()
            h, w = c.shape
            # row 0 of the map is north (world -z), which is the texture's top (v = 1)
            self._control = self.ctx.texture((w, h), 1, np.ascontiguousarray(c[::-1]).tobytes(), dtype="f4")
            self._control.filter = (moderngl.LINEAR, moderngl.LINEAR)
            self._control.repeat_x = self._control.repeat_y = False
            self._control_key = key
            self._control_ref = control  # keep it alive so id() stays unique
        return self._control

    @_current
    def update_control(self, control):
        """Upload new contents of the control map ``control`` (the same array object the
        renderer was given, changed in place, e.g. by a brush): no new texture, and the
        per-vertex snow is recomputed at the next draw."""
        tex = self._control_texture(control)
        c = np.clip(np.asarray(control, dtype=np.float32), 0.0, 1.0)
        tex.write(np.ascontiguousarray(c[::-1]).tobytes())
        self._control_version += 1

    @property
    @_current
    def targets(self) -> dict:
        """The render targets of the last draw: color (linear RGB), snow (f_p, f_e, f_inc,
        coverage), position (xyz, view depth), normal (xyz, thickness). Textures, GL origin."""
        self._aov_fbos()
        return {"color": self._last_color, **dict(zip(("snow", "position", "normal"), self._targets[1:4]))}

    @_current
    def pick(self, x: int, y: int):
        """World position (3,) float64 under pixel (x, y) (top row 0) of the last draw made
        with AOVs (``render``, or ``draw`` with write_aovs), or None on background.
        Raises ParamError for a pixel outside the image, GLError before any such draw."""
        if self.size is None or self._fbo is None:
            raise GLError("pick() reads the last draw's positions: render() (or draw() with write_aovs) first")
        w, h = self.size
        if not (0 <= x < w and 0 <= y < h):
            raise ParamError(f"pixel ({x}, {y}) is outside the {w}x{h} image")
        raw = self._fbo.read(viewport=(int(x), h - 1 - int(y), 1, 1), components=4, attachment=2, dtype="f4")
        cov = self._fbo.read(viewport=(int(x), h - 1 - int(y), 1, 1), components=4, attachment=1, dtype="f4")
        if np.frombuffer(cov, np.float32)[3] < 0.5:
            return None
        return np.frombuffer(raw, np.float32)[:3].astype(np.float64)

    # --- rendering ------------------------------------------------------------------------------
    @staticmethod
    def check_limits(params: SnowParams):
        """Refuse, before any work, parameter combinations too big for the GPU's memory."""
        if params.packed_ring and params.ring_samples > 0:
            need = params.map_size ** 2 * 16 * ((params.ring_samples + 3) // 4)
            if need > MAX_PACKED_RING_BYTES:
                raise ParamError(f"packed_ring with map_size {params.map_size} and {params.ring_samples} "
                                 f"ring samples needs {need / 1024 ** 3:.1f} GB of textures (limit "
                                 f"{MAX_PACKED_RING_BYTES / 1024 ** 3:.0f} GB); use a smaller map or "
                                 "fewer samples")

    @_current
    def surface_inputs(self, scene, params: SnowParams, control=None, pose=None) -> surface.SurfaceInputs:
        self.check_limits(params)
        sky = self.sky_map(scene, params, pose)
        ring, packed = self._ring(params)
        return surface.SurfaceInputs(
            sky=sky, ring=ring, ring_radius=self.ring_reach(params), ring_packed=packed,
            noise=self._noise_texture(params), noise_frequency=self.noise_frequency(scene, params),
            thickness=self.thickness(scene, params), control=self._control_texture(control),
            has_control=control is not None, white=self._white, cube=self._cube_texture(params))

    @_current
    def draw(self, scene, camera: Camera, params: SnowParams, control=None, *,
             write_aovs=True, snow=True, instant=None):
        """Render into the renderer's own targets without reading back. The camera is
        taken as drawn in this image (Camera.for_image: an orbit made without an aspect is
        framed for this size, unset clip planes fitted to the scene). ``instant``: a
        snowfall's moment (snowfall.Instant): its pose, wind and accumulated snow."""
        self._check_size()
        camera = camera.for_image(scene, self.size[0] / self.size[1])
        pose = None if instant is None else instant.pose
        if instant is not None:
            if params.displacement == "method2":
                raise ParamError("a snowfall draws its depth with method 1 (or displacement off), "
                                 "not method 2, whose layer follows f_inc alone")
            params = params.replace(direction=instant.direction)
        inputs = self.surface_inputs(scene, params, control, pose)
        gpu = self._posed(scene, pose)
        method = params.displacement if (snow and (inputs.thickness > 0 or instant is not None)) else "off"
        if method == "method1" or (instant is not None and snow):
            now = self.vertex_snow(scene, params, control, pose)
        timeline = instant is not None and snow
        if timeline:
            deepest = upload_instant(gpu, scene, instant, now, method == "method1")
            self._offsets_hold = ("instant", id(instant))
            self._instant_ref = instant  # keep it alive so id() stays unique
            inputs = replace(inputs, thickness=deepest if method == "method1" else 0.0,
                             cover_scale=instant.elapsed_h / instant.cover_h, cover_h=instant.cover_h)
            if method == "method1" and deepest <= 0.0:
                method = "off"
        self._last_timeline = timeline and write_aovs
        bg = params.background
        fbo, layer_fbo = self._aov_fbos() if write_aovs else (self._image_fbo, self._image_fbo)
        self._last_color = self._targets[0] if write_aovs else self._image_tex
        deferred = snow and method != "method2" and params.shading == "deferred"
        self.pass_ms = {}
        self._mark(None)
        if not write_aovs:  # the 8-bit image is sRGB, encoded by the GPU as it is written
            self.ctx.enable_direct(GL_FRAMEBUFFER_SRGB)
        try:
            self._draw_passes(gpu, camera, params, inputs, fbo, layer_fbo, bg, method, deferred,
                              write_aovs, snow, timeline)
        finally:
            if not write_aovs:
                self.ctx.disable_direct(GL_FRAMEBUFFER_SRGB)
            self.ctx.disable(moderngl.CULL_FACE)
        if not deferred:
            self._mark("surface")

    def _draw_passes(self, gpu, camera, params, inputs, fbo, layer_fbo, bg, method, deferred,
                     write_aovs, snow, timeline=False):
        w, h = self.size
        with self.ctx.scope(fbo, enable=moderngl.DEPTH_TEST):
            self.ctx.viewport = (0, 0, w, h)
            # every target starts as (background, alpha 0); alpha 0 marks "no surface"
            fbo.clear(*bg, 0.0, depth=1.0)
            if deferred:
                self._deferred(gpu, camera, params, inputs, write_aovs,
                               displace=1 if method == "method1" else 0, timeline=timeline)
            elif method == "method2":  # §4.1.2: surfaces first, then the snow layer over them
                self._pass(gpu, camera, params, inputs, write_aovs=write_aovs, snow=True, displace=0, layer=1)
                with self.ctx.scope(layer_fbo, enable=moderngl.DEPTH_TEST | moderngl.BLEND):
                    self.ctx.viewport = (0, 0, w, h)
                    self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
                    self.ctx.depth_func = "<="
                    try:
                        self._pass(gpu, camera, params, inputs, write_aovs=False, snow=True, displace=2, layer=2)
                    finally:
                        self.ctx.depth_func = "<"
            else:
                self._pass(gpu, camera, params, inputs, write_aovs=write_aovs, snow=snow,
                           displace=1 if method == "method1" else 0, layer=0, timeline=timeline)

    def _mark(self, name):
        """With ``profile``: finish the GPU's work and book the time since the last mark."""
        if not self.profile:
            return
        self.ctx.finish()
        now = time.perf_counter()
        if name is not None:
            self.pass_ms[name] = (now - self._mark_time) * 1000.0
        self._mark_time = now

    def _deferred(self, gpu, camera, params, inputs, write_aovs, displace, timeline=False):
        """Deferred shading: the geometry pass into the G-buffer (and, with AOVs, straight
        into the position and normal targets), then the full-screen resolve. ``timeline``:
        the G-buffer holds the object-space point and residual too."""
        image_geometry, coverage = self._gbuffer_fbos()
        aov_geometry, aov_resolve = self._gbuffer_aov_fbos() if write_aovs else (None, None)
        if timeline:
            image_geometry, aov_geometry = self._timeline_fbos()
        w, h = self.size
        aspect = w / h
        # coverage 0 where nothing is drawn (the depth is cleared with the targets already,
        # and the packed target is only read where something was drawn)
        with self.ctx.scope(coverage):
            self.ctx.viewport = (0, 0, w, h)
            coverage.clear(0.0, 0.0, 0.0, 0.0)
        geometry = aov_geometry if write_aovs else image_geometry
        with self.ctx.scope(geometry, enable=moderngl.DEPTH_TEST):
            self.ctx.viewport = (0, 0, w, h)
            surface.draw(self.ctx, self.programs, gpu,
                         surface.defines(params, write_aovs, displace=displace, control=inputs.has_control,
                                         timeline=timeline),
                         lambda prog: surface.set_uniforms(prog, camera, aspect, params, inputs),
                         camera=camera, aspect=aspect, program="gbuffer.glsl",
                         thickness=inputs.thickness if displace == 1 else 0.0)
        self._mark("geometry")
        target = aov_resolve if write_aovs else self._image_fbo
        with self.ctx.scope(target, enable=moderngl.DEPTH_TEST):
            self.ctx.viewport = (0, 0, w, h)
            # only where the geometry pass drew (depth < 1): the triangle lies at depth 1
            self.ctx.depth_func = ">"
            target.depth_mask = False
            try:
                gbuffer = [*self._gbuffer, self._timeline_tex] if timeline else self._gbuffer
                surface.resolve(self.ctx, self.programs, camera, aspect, self.size, params, inputs,
                                gbuffer, write_aovs, self._empty_vaos, timeline=timeline)
            finally:  # the next draw must find the usual state even after an error here
                target.depth_mask = True
                self.ctx.depth_func = "<"
        self._mark("resolve")

    @_current
    def read_image(self) -> np.ndarray:
        """(h, w, 3) uint8 sRGB image of the last draw made without intermediates."""
        self._check_size()
        w, h = self.size
        raw = self._image_fbo.read(components=3)
        return np.frombuffer(raw, np.uint8).reshape(h, w, 3)[::-1]

    @_current
    def image(self, scene, camera: Camera | None = None, params: SnowParams | None = None,
              control=None, snow: bool = True, instant=None) -> np.ndarray:
        """The image alone, the fast way: (h, w, 3) uint8 sRGB, top row first. snow False:
        the scene without snow (plain Phong, the clean twin of a data set); instant: a
        snowfall's moment (see ``render``)."""
        self._check_size()
        params = params or SnowParams()
        camera = camera or Camera.orbit(scene, aspect=self.size[0] / self.size[1])
        self.draw(scene, camera, params, control, write_aovs=False, snow=snow, instant=instant)
        return self.read_image()

    def _pass(self, gpu, camera, params, inputs, timeline=False, **switches):
        aspect = self.size[0] / self.size[1]
        # method 2's layer is displaced along f_inc-weighted normals and may fold: no culling
        cull = camera if switches.get("layer", 0) != 2 else None
        surface.draw(self.ctx, self.programs, gpu,
                     surface.defines(params, control=inputs.has_control, timeline=timeline, **switches),
                     lambda prog: surface.set_uniforms(prog, camera, aspect, params, inputs),
                     camera=cull, aspect=aspect,
                     thickness=inputs.thickness if switches.get("displace", 0) == 1 else 0.0)

    @_current
    def render(self, scene, camera: Camera | None = None, params: SnowParams | None = None,
               control=None, snow: bool = True, instant=None) -> Frame:
        """Render ``scene`` and read every intermediate back into a Frame.

        camera: None orbits with the defaults. control: optional (h, w) float array in
        [0, 1] stretched over the occlusion map (row 0 = north, world -z) that multiplies f_e.
        snow: False draws the scene without snow (snow, exposure, inclination and thickness 0).
        instant: a snowfall's moment (``Snowfall.instant()``): the meshes where it puts them,
        its wind, and its snow: ``snow`` is the coverage, ``thickness`` the depth r A,
        ``exposure_time`` A.
        """
        params = params or SnowParams()
        self._check_size()
        camera = camera or Camera.orbit(scene, aspect=self.size[0] / self.size[1])
        self.draw(scene, camera, params, control, snow=snow, instant=instant)
        return self.read_frame()

    @_current
    def read_frame(self) -> Frame:
        """The last draw made with intermediates (``render``, or ``draw`` with write_aovs),
        read back into a Frame."""
        if self._fbo is None:
            raise GLError("read_frame() reads the last draw's intermediates: draw() with write_aovs first")
        size = self.size
        color = readback.read_rgba(self._fbo, 0, size)
        snow = readback.read_rgba(self._fbo, 1, size)
        pos = readback.read_rgba(self._fbo, 2, size)
        nrm = readback.read_rgba(self._fbo, 3, size)
        mask = snow[..., 3] > 0.5  # coverage: the mesh's index + 1, 0 on background
        instance = np.where(mask, np.rint(snow[..., 3]) - 1.0, -1.0).astype(np.int32)
        position = np.where(mask[..., None], pos[..., :3], np.nan).astype(np.float32)
        depth = np.where(mask, pos[..., 3], np.inf).astype(np.float32)
        normal = np.where(mask[..., None], nrm[..., :3], 0.0).astype(np.float32)
        thickness = np.where(mask, np.maximum(nrm[..., 3], 0.0), 0.0).astype(np.float32)  # (rounding: -1e-6)
        hours = np.where(mask, color[..., 3], 0.0).astype(np.float32) if self._last_timeline else None
        return Frame(
            color=np.ascontiguousarray(np.clip(color[..., :3], 0.0, 1.0)),
            mask=mask,
            snow=np.where(mask, snow[..., 0], 0.0).astype(np.float32),
            exposure=np.where(mask, snow[..., 1], 0.0).astype(np.float32),
            inclination=np.where(mask, snow[..., 2], 0.0).astype(np.float32),
            position=position, normal=normal, depth=depth, thickness=thickness, instance=instance,
            exposure_time=hours)

    def release(self):
        """Free every GPU object of this renderer, and its context when it made it. Using
        the renderer afterwards is a GLError; releasing it again does nothing. A renderer
        dropped without it is released the same way when it is collected."""
        if self._finalizer.detach() is not None:  # alive: not released nor collected yet
            _release_gl(self.__dict__)

    close = release
