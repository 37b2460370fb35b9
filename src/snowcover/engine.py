"""Engine: the GPU state that capabilities share, behind a small public face.

One OpenGL context (made headless through EGL, or a window's handed in), its kit (the
programs and shared textures every pass is handed, gl/kit.py), and what the passes read
besides the camera, each a cached resource whose key follows from what it reads
(gl/resources.py): the scene on the GPU, the occlusion map and a melt's sun map, the §6
packed ring, the noise volume, the §4.3 cube map, the control map's texture, method 1's
per-vertex snow and each vertex's sun. The maps are drawn from the scene as given; the
per-vertex snow, and the surface a draw shows, are made on the scene's snow surface
(``snow_surface``: the meshes split at their creases for the snow's terms), whose vertices
every per-vertex result follows.

Capabilities take it first, as nvdiffrast's ops take their context:
``Snowfall.step(engine, dt)``, ``MeltState.step(engine, ...)``, ``export(engine, scene,
path, ...)``, ``snowy_meshes(engine, ...)`` (the LiDAR's target). A Renderer holds one
(``renderer.engine``) and adds the targets of an image size; a command that draws no
picture makes an Engine alone. An engine dropped without release() is released when it
is collected.
"""

from __future__ import annotations

import functools
import weakref
from dataclasses import replace
from typing import NamedTuple

import moderngl

from .gl.context import create_context, describe, egl_current, release_with_context
from .gl.heap import fix_mmap_threshold
from .gl.kit import Kit, current
from .gl.meshes import GpuScene
from .gl.resources import ResourceCache, release_value
from .passes import surface, textures
from .passes.accumulate import lying, upload_instant
from .passes.reach import PartialRedo
from .passes.sky import MapRedraw, check_packed_ring, footprint, moving_corners, pack_ring, render_sky_map, ring_offsets
from .passes.sun import gpu_sun_visibility
from .snow.derive import derive
from .snow.plan import Plan, check_instant, plan as draw_plan
from .passes.per_vertex import make_vertex_snow
from .snow.adapt import Sampler, adapt
from .snow.vertex import sun_visibility
from .geometry.creases import snow_surface

#: What an engine holds on the GPU, released in this order by release().
GL_PARTS = ("cache", "kit")
#: ``stats`` names: how many times each cached thing was made (for tests and the viewer).
STATS = {"sky": "sky", "ring": "ring", "noise": "noise", "upload": "scene", "vertex_snow": "vertex_snow",
         "sun": "sun"}


class Prepared(NamedTuple):
    """What one draw needs from the engine: the params it is drawn with (a snowfall's
    direction in them), its plan (snow.plan.Plan), the surface pass's inputs
    (passes.surface.SurfaceInputs) and the scene on the GPU, posed (gl.meshes.GpuScene)."""

    params: object
    plan: Plan
    inputs: surface.SurfaceInputs
    gpu: GpuScene


def _forget_program(cache, program) -> None:
    """An evicted program's vertex arrays go with it (the scene's and a snow surface's on the
    GPU, in ``cache``)."""
    for name in ("scene", "surface_scene"):
        gpu = cache.peek(name)
        if gpu is not None:
            gpu.forget_program(program)


def as_engine(holder) -> "Engine":
    """``holder`` if it is an Engine, a Renderer's engine if it is a Renderer (capabilities
    take either), else a TypeError naming what was given."""
    if isinstance(holder, Engine):
        return holder
    engine = getattr(holder, "engine", None)
    if isinstance(engine, Engine):
        return engine
    raise TypeError(f"an Engine (or a Renderer, for its engine) is needed, not {type(holder).__name__}")


class Engine:
    """The GPU state several capabilities share (see the module's docstring).

    ctx: a ModernGL context to draw with (a window's); None creates a headless EGL one,
    released with the engine. ``kit``: the context, its programs and shared textures.
    """

    def __init__(self, ctx: moderngl.Context | None = None):
        fix_mmap_threshold()  # once per process: freed frames go back to the system (gl/heap.py)
        self._owns_ctx = ctx is None  # a context it made is released with it
        self.ctx = ctx if ctx is not None else create_context()
        self.ctx.__enter__()
        # the EGL context handle (None for a window's GLX one): release() checks that it is
        # current before deleting GL objects by name
        self._egl_context = (egl_current() or (None,) * 4)[3]
        self._finalizer = weakref.finalize(self, release_with_context, self.__dict__, GL_PARTS, True)
        self._finalizer.atexit = False  # at exit the process's memory goes anyway
        self.kit = Kit(self.ctx)
        #: The cached resources (gl.resources.ResourceCache; ``cache.made``: how many times
        #: each was made).
        self.cache = ResourceCache()
        self._redraw = {"sky": MapRedraw(), "sun": MapRedraw()}  # the maps' moving-mesh records
        self._redo = PartialRedo()  # the GPU's last per-vertex snow, for a step's partial redo
        self._offsets = None  # what the GPU's method-1 offsets were last written from, and into which upload
        self._control_ref = None  # the control array of the texture (keeps its id unique)
        # (the listener holds the cache, not the engine: the finalizer holds this dict, and a
        # path back to the engine from it would keep a dropped engine from being collected)
        self.kit.programs.on_evict(functools.partial(_forget_program, self.cache))

    def __enter__(self) -> "Engine":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __repr__(self) -> str:
        if self.ctx is None:
            return "<Engine, released>"
        backend = "headless EGL" if self._owns_ctx else "a window's context"
        return f"<Engine on {self.ctx.info.get('GL_RENDERER', '?')} through {backend}>"

    @property
    def owns_context(self) -> bool:
        """Whether the engine made its context (headless EGL), and releases it with itself."""
        return self._owns_ctx

    @property
    def egl_context(self):
        """The EGL handle of its context, or None for a window's (GLX) context."""
        return self._egl_context

    @property
    def programs(self):
        """The context's gl.programs.ProgramCache (``max_programs`` bounds it)."""
        return self.kit.programs

    @property
    def stats(self) -> dict:
        """How many times each cached thing was (re)made: sky, ring, noise, upload, vertex_snow, sun."""
        return {name: self.cache.made[resource] for name, resource in STATS.items()}

    @property
    @current
    def info(self) -> dict:
        return describe(self.ctx)

    # --- the scene and the control map ---------------------------------------------------------
    @current
    def gpu_scene(self, scene, pose=None) -> GpuScene:
        """The scene on the GPU (made once per Scene object: scenes are immutable), every
        mesh where ``pose`` (snowfall.Pose) puts it."""
        return self._uploaded("scene", "scene", scene, pose)

    def _uploaded(self, resource: str, key: str, scene, pose) -> GpuScene:
        """``scene`` on the GPU as cached resource ``resource`` (its input ``key``: the object), posed."""
        def make(old):
            release_value(old)
            return GpuScene(self.kit.ctx, scene)

        gpu = self.cache.get(resource, make, **{key: id(scene)})
        gpu.set_pose(None if pose is None else pose.transforms)
        return gpu

    def snow_surface(self, scene, params, control=None, pose=None):
        """The scene the per-vertex snow is made on: its meshes split at their creases
        (geometry.creases.snow_surface, ``params.crease_deg``) and, with ``params.surface``
        adaptive, refined where the snow changes across a face against this pose's occlusion
        map (snow.adapt; ``refinement`` says what it did). The scene itself where neither
        changes it. Per-vertex snow, a snowfall's state and every product made per vertex
        follow its vertices."""
        split = snow_surface(scene, params.crease_deg)
        return split if params.surface == "given" else self.refine(split, scene, params, control, pose)

    def refine(self, base, scene, params, control=None, pose=None):
        """``base`` (a snow surface of ``scene``) refined against the occlusion map of
        ``scene`` in ``pose`` (snow.adapt.adapt), cached."""
        inputs = self.surface_inputs(scene, params, control, pose, textures_too=False)

        def make(old):  # (the control map is not followed: a brush stroke remakes no surface)
            sampler = Sampler(inputs.sky.data(), inputs.ring, inputs.derived.ring_reach, params)
            return adapt(base, sampler, None if pose is None else pose.transforms)

        return self.cache.get("surface", make, params, base=id(base), pose=None if pose is None else pose.key)[0]

    @property
    def refinement(self):
        """The snow.adapt.Refinement of the adaptive surface made last (None before one)."""
        held = self.cache.peek("surface")
        return None if held is None else held[1]

    def _surface_gpu(self, surface, scene, pose) -> GpuScene:
        """``surface`` (a snow surface of ``scene``) on the GPU, posed: the scene's own upload
        where it is the scene, else one of its own."""
        if surface is scene:
            return self.gpu_scene(scene, pose)
        return self._uploaded("surface_scene", "surface", surface, pose)

    @current
    def control_texture(self, control) -> moderngl.Texture:
        """The control map's texture (the kit's white texel without one), checked first."""
        if control is None:
            self.cache.get("control", lambda old: release_value(old), control=None)
            return self.kit.white

        def make(old):
            release_value(old)
            self._control_ref = control
            return textures.control_texture(self.kit, control)

        return self.cache.get("control", make, control=id(control))

    @current
    def update_control(self, control) -> None:
        """Upload new contents of ``control`` (the array the texture was made from, changed
        in place, e.g. by a brush): no new texture; per-vertex snow is made again."""
        textures.write_control(self.control_texture(control), control)
        self.cache.changed("control")

    # --- the occlusion map, the sun map --------------------------------------------------------
    @current
    def sky_map(self, scene, params, pose=None):
        """The occlusion map (passes.sky.SkyMap) of ``scene`` along ``params.direction``,
        its meshes where ``pose`` puts them. With some meshes moving, it starts from a layer
        of the still ones (drawn once) and redraws only where the movers were or are."""
        return self._map("sky", scene, params, pose)

    @current
    def sun_visibility(self, scene, params, pose, sun, surface=None) -> list:
        """Per mesh (n,) float in [0, 1]: whether the sun towards ``sun`` (3,), a unit world
        vector above the horizon, reaches each vertex: the sky pass along its light (in a
        cache slot of its own, with meshes moving from a layer of the still ones), tested
        at every vertex (no fall cone), on the GPU or from the read-back map as
        ``params.vertex_snow`` says (passes.sun, snow.vertex.sun_visibility), per vertex of
        ``surface`` (a snowfall's; None: ``snow_surface``)."""
        lit = params.replace(direction=tuple(-float(c) for c in sun))
        surface = surface or self.snow_surface(scene, params, pose=pose)
        sky = self._map("sun", scene, lit, pose)
        models = [None] * len(surface.meshes) if pose is None else pose.transforms

        def make(old):
            if params.vertex_snow == "gpu":
                return gpu_sun_visibility(self.kit, self._surface_gpu(surface, scene, pose), sky, lit)
            return [sun_visibility(m, sky.data(), lit, model) for m, model in zip(surface.meshes, models)]

        return self.cache.get("sun_vertex", make, lit, pose=None if pose is None else pose.key, surface=id(surface))

    def _map(self, slot: str, scene, params, pose):
        """The sky pass of ``slot`` ("sky" or "sun") along ``params.direction``: with some
        meshes moving, over the layer of the still meshes (drawn once per direction),
        redrawn only where the movers were or are (its MapRedraw); else every mesh drawn."""
        gpu = self.gpu_scene(scene, pose)
        redraw = self._redraw[slot]

        def make(old):
            moving = None if pose is None else [t is not None for t in pose.transforms]
            base = restore = None
            if moving is not None and any(moving) and not all(moving):
                base = self._still_layer(slot, gpu, params, pose, moving)
                now = footprint(base.view, moving_corners(scene, pose), params.map_size)
                restore = redraw.restore(self.cache.generation[f"{slot}_static"], now, old, params.map_size)
            else:
                redraw.movers = None
            redraw.drawn = (self.cache.generation[slot], restore)  # the map drawn over, and where
            return render_sky_map(self.kit, gpu, params.direction, params.map_size,
                                  fit_points=None if pose is None else pose.sky_points, reuse=old,
                                  only=moving if base is not None else None, base=base, restore=restore,
                                  view=None if base is None else base.view)

        return self.cache.get(slot, make, params, pose=None if pose is None else pose.key)

    def _still_layer(self, slot, gpu, params, pose, moving):
        def make(old):
            return render_sky_map(self.kit, gpu, params.direction, params.map_size, fit_points=pose.sky_points,
                                  reuse=old, only=[not m for m in moving])

        return self.cache.get(f"{slot}_static", make, params, fit=pose.key[1], moving=tuple(moving))

    def invalidate_sky(self) -> None:
        """Draw the occlusion map again at the next use (and what is made from it)."""
        self.cache.forget("sky")

    # --- what the surface pass reads ----------------------------------------------------------
    @current
    def surface_inputs(self, scene, params, control=None, pose=None, textures_too: bool = True
                       ) -> surface.SurfaceInputs:
        """Everything the surface pass reads besides the scene and camera: the maps and
        textures on the GPU, and the draw's derived values (snow.derive.Derived, made here
        once from the occlusion map's projection). What the GPU cannot hold and the
        control map are checked first. ``textures_too`` False: no noise volume nor cube map
        (None), for the per-vertex snow read back on the CPU."""
        check_packed_ring(params)
        control_tex = self.control_texture(control)
        sky = self.sky_map(scene, params, pose)
        derived = derive(scene, params, sky.view)
        offsets = ring_offsets(params.ring_samples, derived.ring_reach, sky.view.extent, sky.size)

        def ring(old):
            release_value(old)
            return pack_ring(self.kit, sky, offsets) if derived.packed_ring else []

        def noise(old):
            release_value(old)
            return textures.noise_texture(self.kit, params)

        def cube(old):
            release_value(old)
            return textures.cube_texture(self.kit, params)

        return surface.SurfaceInputs(
            sky=sky, ring=offsets, ring_packed=self.cache.get("ring", ring, params, offsets=offsets.tobytes()),
            noise=self.cache.get("noise", noise, params) if textures_too else None, control=control_tex,
            has_control=control is not None, white=self.kit.white,
            cube=self.cache.get("cube", cube, params) if textures_too else None,
            derived=derived, thickness=derived.thickness)

    @current
    def prepare(self, scene, params, control=None, *, snow: bool = True, instant=None,
                write_aovs: bool = True) -> Prepared:
        """Everything one draw reads, made or found in the cache, and its plan: the sky pass
        and what follows from it; where the plan displaces by method 1, the per-vertex
        snow's offsets on the GPU; for a snowfall's ``instant`` (snowfall.Instant), its pose
        and direction, and the snow that lies uploaded over this moment's per-vertex snow."""
        pose = None if instant is None else instant.pose
        if instant is not None:  # its direction, and the surface its snow is per vertex of
            check_instant(params, True)
            params = params.replace(direction=instant.direction)
        inputs = self.surface_inputs(scene, params, control, pose)
        lies = None  # a snowfall's snow that lies, over this moment's per-vertex snow
        if instant is not None and snow:
            lies = lying(instant, self._snow(instant.surface, scene, params, control, pose, inputs))
        plan = draw_plan(params, snow=snow, instant=instant is not None, write_aovs=write_aovs,
                         thickness=inputs.derived.thickness if lies is None else lies.deepest)
        # what is drawn: the snow's surface, the one every product is made on (a bare twin:
        # the scene as given)
        drawn = instant.surface if instant is not None else self.snow_surface(scene, params, control, pose)
        drawn = drawn if snow else scene
        if plan.method == "method1" and lies is None:
            self._snow(drawn, scene, params, control, pose, inputs)  # (its offsets on the GPU)
        gpu = self._surface_gpu(drawn, scene, pose)
        if lies is not None:
            deepest = upload_instant(gpu, drawn, lies, plan.method == "method1")
            self._offsets = (instant, gpu)  # the GPU's offsets are the instant's now
            inputs = replace(inputs, thickness=deepest, cover_scale=instant.open_hours / instant.cover_h,
                             cover_h=instant.cover_h)
        return Prepared(params, plan, inputs, gpu)

    # --- method 1's per-vertex snow (§4.1.1) ------------------------------------------------
    @current
    def vertex_snow(self, scene, params, control=None, pose=None, surface=None) -> list:
        """Per-vertex snow of every mesh of ``surface`` (a snow surface of ``scene``; None:
        ``snow_surface``) as snow.vertex.VertexSnow, on the GPU or from the read-back map
        (``params.vertex_snow``), limited by slope and support, the meshes where ``pose``
        puts them; its offsets are on the GPU afterwards."""
        inputs = self.surface_inputs(scene, params, control, pose, textures_too=params.vertex_snow == "gpu")
        surface = surface or self.snow_surface(scene, params, control, pose)
        return self._snow(surface, scene, params, control, pose, inputs)

    def _snow(self, surface, scene, params, control, pose, inputs) -> list:
        """``vertex_snow`` from a draw's surface inputs (its Derived made once)."""
        ring, limits = inputs.ring.tobytes(), inputs.derived.limit_depth
        key = self.cache.key("vertex_snow", params, offsets=ring, limits=limits, surface=id(surface))
        gpu = self._surface_gpu(surface, scene, pose)

        def make(old):
            return make_vertex_snow(self.kit, self._redo, self._redraw["sky"].drawn, surface, gpu, params,
                                    control, pose, inputs, key, old)

        snow = self.cache.get("vertex_snow", make, params, offsets=ring, limits=limits, surface=id(surface))
        held = self.cache.generation["vertex_snow"]
        written = self._offsets
        if written is None or written[0] != held or written[1] is not gpu:  # (an instant may have put its own)
            gpu.write_offsets([v.offset for v in snow])
            self._offsets = (held, gpu)
        return snow

    def release(self, collected: bool = False) -> None:
        """Free every GPU object of this engine, and its context when it made it. Using it
        afterwards is a GLError; releasing it again does nothing. An engine dropped without
        it is released the same way when it is collected (``collected``: by a collector,
        which leaves a window's context alone unless it is current)."""
        if self._finalizer.detach() is not None:  # alive: not released nor collected yet
            release_with_context(self.__dict__, GL_PARTS, collected)
            self._redraw, self._redo, self._offsets, self._control_ref = {}, PartialRedo(), None, None

    close = release
