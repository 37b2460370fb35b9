"""Renderer: scene + camera + parameters -> Frame, headless or in a window's context.

It orders the passes and nothing else. Its engine (engine.py) makes the draw's plan
(snow/plan.py, without GL) and everything the passes read; the surface passes then draw
the plan into the targets of the image's size (gl/targets.py): deferred (a geometry pass,
one resolve a pixel) or forward layers. A renderer dropped without release() is released
when it is collected.
"""

from __future__ import annotations

import weakref

import moderngl

from .camera import Camera
from .engine import Engine
from .errors import GLError, ParamError
from .frame import Frame
from .gl.context import RELEASED, max_image_side, release_with_context
from .gl.kit import PassClock, current
from .gl.targets import Targets
from .params import SnowParams
from .passes import readback, surface
from .passes.deferred import draw_deferred
from .passes.vertex_values import melt_aovs
from .snow.derive import check_image_size
from .splat import draw as splat_draw
from .splat.gaussians import is_splat_scene

#: GL_FRAMEBUFFER_SRGB: writes to an sRGB target are encoded (and blended) by the GPU.
GL_FRAMEBUFFER_SRGB = 0x8DB9
#: What a renderer holds on the GPU besides its engine, released by release().
GL_PARTS = ("_targets",)


def describe_renderer(renderer) -> str:
    """Its repr: image size and GL backend (no GL call), or that it was released."""
    size = "no image" if renderer.size is None else "x".join(map(str, renderer.size))
    if renderer.ctx is None:
        return f"<Renderer {size}, released>"
    backend = "headless EGL" if renderer.engine.owns_context else "a window's context"
    return f"<Renderer {size}, {renderer.ctx.info.get('GL_RENDERER', '?')} through {backend}>"


def _release(state: dict, collected: bool = False) -> None:
    """Free a renderer's targets (its attribute dict ``state``), then its engine if it made it."""
    engine = state.get("engine")
    owns = state.get("_owns_engine", False)
    # a headless context of the engine's own is safe to make current at any moment (the
    # one current before is current again afterwards); a window's is left to its window
    release_with_context(state, GL_PARTS, collected and not engine.owns_context)
    state["kit"] = state["engine"] = RELEASED  # (a shared engine lives on with its other users)
    if owns:
        engine.release(collected)


class Renderer:
    """Renders scenes with snow at a fixed image size.

    size: (width, height) pixels. engine: the Engine to draw with (shared with other
    renderers and capabilities, and released by whoever made it); None makes one, on
    ``ctx`` (a ModernGL context: a window's) or, without it, on a headless EGL context of
    its own, released with the renderer (to share one, make the Engine yourself). ``engine``: the GPU state the passes read; ``kit``: its context, programs
    and shared textures.
    """

    def __init__(self, size=(800, 600), ctx: moderngl.Context | None = None, engine: Engine | None = None):
        if engine is not None and ctx is not None and ctx is not engine.ctx:
            raise ParamError("Renderer: give a context or an engine (which has its own), not both")
        self._owns_engine = engine is None  # an engine it made is released with it
        self.engine = engine if engine is not None else Engine(ctx)
        self.ctx, self.kit = self.engine.ctx, self.engine.kit
        # the context is the engine's to release (release_with_context reads these)
        self._owns_ctx, self._egl_context = False, self.engine.egl_context
        # release() runs this once, or the collector: it holds the attribute dict, not self
        self._finalizer = weakref.finalize(self, _release, self.__dict__, True)
        self._finalizer.atexit = False  # at exit the process's memory goes anyway
        #: The passes' milliseconds when ``clock.on`` (``clock.ms``: the benchmark's figures).
        self.clock = PassClock(self.ctx)
        self._targets = None
        self._last = ("image", False)  # what the last draw wrote: image or aov, and a snowfall's A
        self._drawn = None  # (GpuScene, camera, method 1 thickness) of the last draw
        self.size = None
        self.resize(size)

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    __repr__ = describe_renderer

    @property
    def programs(self):
        """The context's gl.programs.ProgramCache (``max_programs`` bounds it)."""
        return self.kit.programs

    @property
    def stats(self) -> dict:
        """The engine's: how many times each cached thing was (re)made (Engine.stats)."""
        return self.engine.stats

    @property
    def info(self) -> dict:
        return self.engine.info

    @current
    def gl_error(self) -> str:
        """The context's error flag ("GL_NO_ERROR" when all is well)."""
        return self.ctx.error

    @property
    @current
    def max_image_side(self) -> int:
        """The largest image side this GL draws: its texture, renderbuffer and viewport limits."""
        return max_image_side(self.ctx)

    @current
    def resize(self, size):
        """Draw at (width, height) pixels from now on (new targets; the caches stay)."""
        w, h = check_image_size(size)
        if self.size == (w, h):
            return
        limit = self.max_image_side
        if w > limit or h > limit:
            raise GLError(f"{self.info['renderer']} draws images of at most {limit} pixels a side, not {w}x{h}")
        if self._targets is not None:
            self._targets.release()
        self._targets, self.size = None, None  # until the image's targets exist
        self._targets = Targets(self.ctx, (w, h), self.info["renderer"])
        self.size, self._last = (w, h), ("image", False)

    def _check_size(self):
        if self.size is None:
            raise GLError("this renderer has no image: its last resize failed; resize() it to a "
                          "size the GL can hold")

    @property
    @current
    def targets(self) -> dict:
        """The render targets of the last draw: color (linear RGB), snow (f_p, f_e, f_inc,
        coverage), position (xyz, view depth), normal (xyz, thickness). Textures, GL origin."""
        self._check_size()
        t = self._targets
        t.aov()
        color = t.textures[0] if self._last[0] in ("aov", "splat") else t.image_tex
        return {"color": color, **dict(zip(("snow", "position", "normal"), t.textures[1:4]))}

    # --- rendering ------------------------------------------------------------------------------
    @current
    def draw(self, scene, camera: Camera, params: SnowParams, control=None, *,
             write_aovs=True, snow=True, instant=None):
        """Render into the renderer's own targets without reading back. The camera is
        taken as drawn in this image (Camera.for_image: an orbit made without an aspect is
        framed for this size, unset clip planes fitted to the scene). ``instant``: a
        snowfall's moment (snowfall.Instant): its pose, wind and accumulated snow."""
        self._check_size()
        camera = camera.for_image(scene, self.size[0] / self.size[1])
        if is_splat_scene(scene):  # Gaussians: the splat pass into the same targets (splat/draw.py)
            splat_draw.draw(self.engine, self._targets, scene, camera, params, with_snow=snow, aovs=write_aovs,
                            control=control, instant=instant)
            self._last, self._drawn = ("aov" if write_aovs else "splat", False), (None, camera, params)
            return
        # 1. the plan and what its passes read: maps, textures, per-vertex and a snowfall's snow
        params, plan, inputs, gpu = self.engine.prepare(scene, params, control, snow=snow, instant=instant,
                                                        write_aovs=write_aovs)
        # 2. the surface passes
        self._last = ("aov" if write_aovs else "image", plan.timeline and write_aovs)
        self.clock.start()
        if not write_aovs:  # the 8-bit image is sRGB, encoded by the GPU as it is written
            self.ctx.enable_direct(GL_FRAMEBUFFER_SRGB)
        try:
            self._surface_passes(gpu, camera, params, inputs, plan)
        finally:
            if not write_aovs:
                self.ctx.disable_direct(GL_FRAMEBUFFER_SRGB)
            self.ctx.disable(moderngl.CULL_FACE)
        if plan.shading != "deferred":
            self.clock.mark("surface")
        self._drawn = (gpu, camera, inputs.thickness if plan.method == "method1" else 0.0)

    def _surface_passes(self, gpu, camera, params, inputs, plan):
        """The plan's passes into the targets: deferred's two, or its forward layers in order."""
        ctx, kit, (w, h) = self.ctx, self.kit, self.size
        fbo, over = self._targets.aov() if plan.write_aovs else (self._targets.image_fbo,) * 2
        with ctx.scope(fbo, enable=moderngl.DEPTH_TEST):
            ctx.viewport = (0, 0, w, h)
            # every target starts as (background, alpha 0); alpha 0 marks "no surface"
            fbo.clear(*params.background, 0.0, depth=1.0)
            if plan.shading == "deferred":
                draw_deferred(kit, self._targets, gpu, camera, params, inputs, plan, mark=self.clock.mark)
            for layer in plan.layers:  # method 2's snow layer blended over the surfaces
                surface.forward(kit, gpu, camera, w / h, params, inputs, plan, layer, over=over)

    @current
    def image(self, scene, camera: Camera | None = None, params: SnowParams | None = None,
              control=None, snow: bool = True, instant=None):
        """The image alone, the fast way: (h, w, 3) uint8 sRGB, top row first. snow False:
        the scene without snow (plain Phong, the clean twin of a data set); instant: a
        snowfall's moment (see ``render``)."""
        self._check_size()
        camera = camera or Camera.orbit(scene, aspect=self.size[0] / self.size[1])
        self.draw(scene, camera, params or SnowParams(), control, write_aovs=False, snow=snow, instant=instant)
        return self.read_image()

    @current
    def read_image(self):
        """(h, w, 3) uint8 sRGB image of the last draw made without intermediates."""
        self._check_size()
        if self._last[0] == "splat":  # a splat's picture: its colour target, resolved
            return splat_draw.read_image(self._targets)
        return readback.read_image(self._targets.image_fbo, self.size)

    @current
    def render(self, scene, camera: Camera | None = None, params: SnowParams | None = None,
               control=None, snow: bool = True, instant=None) -> Frame:
        """Render ``scene`` and read every intermediate back into a Frame.

        camera: None orbits with the defaults. control: optional (h, w) float array in
        [0, 1] stretched over the occlusion map (row 0 = north, world -z) that multiplies f_e.
        snow: False draws the scene without snow (snow, exposure, inclination and thickness 0).
        instant: a snowfall's moment (``Snowfall.instant()``): the meshes where it puts them,
        its wind, and its snow: ``snow`` is the coverage, ``thickness`` the depth r A,
        ``exposure_time`` A; with melt, ``melt`` (mm w.e.) and ``sun`` (its share now).
        """
        self._check_size()
        camera = camera or Camera.orbit(scene, aspect=self.size[0] / self.size[1])
        self.draw(scene, camera, params or SnowParams(), control, snow=snow, instant=instant)
        frame = self.read_frame()
        if snow and instant is not None and instant.melted is not None:  # a melt's state, per pixel
            frame = melt_aovs(self.kit, frame, *self._drawn, instant)
        return frame

    @current
    def read_frame(self) -> Frame:
        """The last draw made with intermediates (``render``, or ``draw`` with write_aovs),
        read back into a Frame."""
        return readback.read_frame(self._targets, self._last[1])

    @current
    def pick(self, x: int, y: int):
        """World position (3,) float64 under pixel (x, y) (top row 0) of the last draw made
        with AOVs (``render``, or ``draw`` with write_aovs), or None on background.
        Raises ParamError for a pixel outside the image, GLError before any such draw."""
        return readback.read_world_point(None if self.size is None else self._targets, x, y)

    def release(self):
        """Free every GPU object of this renderer, and its engine (with its context) when it
        made it. Using the renderer afterwards is a GLError; releasing it again does
        nothing. A renderer dropped without it is released the same way when it is
        collected."""
        if self._finalizer.detach() is not None:  # alive: not released nor collected yet
            _release(self.__dict__)

    close = release
