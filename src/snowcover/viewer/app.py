"""The interactive viewer: the same Renderer and passes as ``snowcover render``, in a window.

Imported lazily (``snowcover view``): the window toolkit (moderngl-window on pyglet) and
the panel (Dear ImGui through imgui-bundle) are optional; without them, or without a
display, the command says what to install or how to run headless.

Mouse: left-drag orbits, right- or middle-drag pans, the wheel zooms; with painting on
(P, or the panel), left-drag presses the snow away into the control map (§8).
Keys: R reset view, F frame all, S screenshot, P paint, C collapse or open the panel, H hide
it, 1-7 view modes, Esc quit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..camera import DEFAULT_AZIMUTH_DEG, DEFAULT_ELEVATION_DEG, DEFAULT_FOV_DEG, Camera
from ..errors import ParamError
from ..srgb import to_uint8
from ..snow import derive
from .brush import stamp
from .panel import Panel, check_start, draw_panel
from .window import has_display, open_window
from ..params import SnowParams
from ..splat import draw as splat_draw, gaussians as splat_gaussians

#: Side of the control map the brush paints into, texels.
CONTROL_SIZE = 1024
#: Orbit speed, degrees per pixel of mouse motion; zoom factor per wheel step.
ORBIT_DEG_PER_PX, ZOOM_PER_STEP = 0.4, 0.9
#: Default brush: radius as a share of the sky map's extent, and strength (share of snow
#: pressed away at the centre of one stamp).
BRUSH_RADIUS_FRACTION, BRUSH_STRENGTH = 0.01, 0.8
#: How often the title's frame rate is refreshed, seconds.
TITLE_REFRESH_S = 0.5

@dataclass
class Orbit:
    """Where the camera is: angles in degrees, distance in world units, a look-at point."""

    azimuth: float
    elevation: float
    distance: float
    target: np.ndarray
    fov: float = DEFAULT_FOV_DEG

    def camera(self, scene) -> Camera:
        c = Camera.orbit(scene, self.azimuth, self.elevation, self.distance, self.fov, aspect=1.0)
        offset = np.asarray(c.eye) - scene.center
        return Camera(tuple(self.target + offset), tuple(self.target), self.fov)  # clip planes: fitted


class Viewer:
    """A window showing ``scene`` with live snow. ``frames``-driven for scripts and tests."""

    def __init__(self, scene, params: SnowParams | None = None, size=(1280, 800), control=None,
                 azimuth=DEFAULT_AZIMUTH_DEG, elevation=DEFAULT_ELEVATION_DEG, distance=None,
                 fov=DEFAULT_FOV_DEG, ui=True, headless=False, timeline=None, at=None, panel="auto"):
        """``timeline``: a snowfall (timeline.Timeline) shown at ``at`` hours (default its
        end), with a time slider, play/pause and its rate on the panel.
        ``panel``: how the panel starts (panel.PANEL_STATES): "auto" open where it fits in
        panel.PANEL_MAX_SHARE of the window's width and collapsed where not, "open", "collapsed".
        ``headless``: draw into an offscreen framebuffer of a standalone EGL context
        (moderngl-window's headless window) instead of a window: no display needed, no
        input events from a window system (the handlers can still be called), the same
        Renderer, passes and panel."""
        from imgui_bundle import imgui  # (open_window checks the toolkit first)
        from moderngl_window.integrations.imgui_bundle import ModernglWindowRenderer

        from ..renderer import Renderer

        check_start(panel)  # before the window opens
        self.headless = headless
        self.window = open_window(size, headless)
        self.ctx = self.window.ctx
        self.scene = scene
        self.params = params or SnowParams()
        self.renderer = Renderer(self.window.buffer_size, ctx=self.ctx)
        self.control = (np.ones((CONTROL_SIZE, CONTROL_SIZE), np.float32) if control is None
                        else np.array(control, dtype=np.float32))
        self._home = dict(azimuth=azimuth, elevation=elevation, distance=distance, fov=fov)
        self.timeline = timeline
        self.fall = None
        self.playing = False
        self.time_h = None if timeline is None else (timeline.duration_h if at is None else float(at))
        self._played_at = None
        self.reset_view()
        self.mode = 0
        self.paint = False
        self.show_ui = ui
        self.brush_radius = None  # world units; None: BRUSH_RADIUS_FRACTION of the map
        self.brush_strength = BRUSH_STRENGTH
        self.frame_ms = 0.0
        self.frames = 0
        self._title_at = 0.0
        self._shots = 0
        self._display = self.renderer.programs.get("display.glsl", pin=True)  # kept: never evicted
        self._quad = self.ctx.vertex_array(self._display, [])
        self.imgui = imgui
        # a context of its own, made current (create_context keeps an older one current):
        # another viewer's panel, mouse and fonts stay that viewer's
        self.imgui_context = imgui.create_context()
        imgui.set_current_context(self.imgui_context)
        imgui.get_io().set_ini_filename("")  # no imgui.ini left in the user's folder
        self.ui = ModernglWindowRenderer(self.window)
        self.panel = Panel(imgui, self.ui, panel)
        w = self.window
        w.mouse_drag_event_func = self._on_drag
        w.mouse_press_event_func = self._on_press
        w.mouse_release_event_func = self._on_release
        w.mouse_position_event_func = self.ui.mouse_position_event
        w.mouse_scroll_event_func = self._on_scroll
        w.key_event_func = self._on_key
        w.unicode_char_entered_func = self.ui.unicode_char_entered
        w.resize_func = self._on_resize

    # --- state ----------------------------------------------------------------------------------
    def reset_view(self):
        h = self._home
        self.orbit = self._framed(h["azimuth"], h["elevation"], h["distance"], h["fov"])

    def frame_all(self):
        o = self.orbit
        self.orbit = self._framed(o.azimuth, o.elevation, None, o.fov)

    def _framed(self, azimuth, elevation, distance, fov) -> "Orbit":
        """Camera.orbit's at this window's aspect (framed where distance is None), as a target and distance."""
        aspect = self.renderer.size[0] / self.renderer.size[1]
        cam = Camera.orbit(self.scene, azimuth, elevation, distance, fov, aspect)
        dist = float(np.linalg.norm(np.subtract(cam.eye, cam.target)))
        return Orbit(azimuth, elevation, dist, np.asarray(cam.target, dtype=np.float64), fov)

    def set_params(self, **changes):
        """Change parameters (validated); they show in the next frame."""
        self.params = self.params.replace(**changes)
        if self.fall is not None and self.fall.params != self.params:
            self.fall = None  # the snow that fell depends on them: it falls again

    # --- time (a snowfall) ----------------------------------------------------------------------
    #: How much scene time a second of playing shows, as a share of the timeline's duration.
    PLAY_SHARE_PER_S = 0.1

    def set_time(self, hours: float):
        """Show the snowfall at ``hours`` (clamped): it runs on, or falls again from the start to go back."""
        self.time_h = float(min(max(hours, 0.0), self.timeline.duration_h))

    def set_rate(self, rate_m_per_h: float):
        """A new snowfall rate (depth per hour on open ground): the depth follows at once."""
        from dataclasses import replace

        self.timeline = replace(self.timeline, rate_m_per_h=max(0.0, float(rate_m_per_h)))
        if self.fall is not None:
            self.fall.timeline = self.timeline

    def instant(self):
        """The snowfall at ``time_h`` (stepped on as needed), or None without a timeline."""
        if self.timeline is None:
            return None
        from ..snowfall.fall import Snowfall

        if self.fall is None or self.fall.t > self.time_h + 1e-12:
            self.fall = Snowfall(self.scene, self.timeline, self.params)
        self.fall.run(self.renderer.engine, self.time_h, control=self.control)
        return self.fall.instant()

    def _advance(self):
        now = time.perf_counter()
        if self.playing and self._played_at is not None:
            step = (now - self._played_at) * self.PLAY_SHARE_PER_S * self.timeline.duration_h
            self.set_time(self.time_h + step if self.time_h < self.timeline.duration_h else 0.0)
        self._played_at = now

    def sky_map(self):
        """The occlusion map the last frame was drawn with (a snowfall's: its instant's pose
        and wind), so footprints land where they are painted and no other map is made."""
        drawn = getattr(self, "_drawn", None)
        if splat_gaussians.is_splat_scene(self.scene):  # a splat's, drawn through its Gaussians
            return splat_draw.sky_texture(self.renderer.engine, self.scene, self.params)
        if drawn is None:
            return self.renderer.engine.sky_map(self.scene, self.params)
        return self.renderer.engine.sky_map(self.scene, self.params.replace(direction=drawn.direction), drawn.pose)

    @property
    def camera(self) -> Camera:
        return self.orbit.camera(self.scene)

    # --- painting (§8) --------------------------------------------------------------------------
    def brush_radius_world(self) -> float:
        if self.brush_radius is not None:
            return self.brush_radius
        return BRUSH_RADIUS_FRACTION * max(self.sky_map().view.extent)

    def paint_at(self, world, upload: bool = True):
        """Press the snow away in a round stamp centred on ``world`` (3,) world coordinates
        (``upload`` False: leave the GPU copy for a later upload, as a stroke does)."""
        view = self.sky_map().view
        stamp(self.control, view, world, self.brush_radius_world(), self.brush_strength)
        if upload:
            self.renderer.engine.update_control(self.control)

    def paint_stroke(self, points, spacing=None):
        """Stamps along a polyline of world points, ``spacing`` world units apart
        (default half the brush radius)."""
        step = spacing or self.brush_radius_world() * 0.5
        pts = [np.asarray(p, dtype=np.float64) for p in points]
        for a, b in zip(pts[:-1], pts[1:]):
            n = max(1, int(math.ceil(np.linalg.norm(b - a) / step)))
            for t in np.linspace(0.0, 1.0, n, endpoint=False):
                self.paint_at(a + (b - a) * t, upload=False)
        self.paint_at(pts[-1])  # one upload for the whole stroke

    def save_control(self, path):
        from ..outputs import write_image

        write_image(path, to_uint8(self.control))

    # --- events ---------------------------------------------------------------------------------
    def _ui_wants_mouse(self) -> bool:
        return self.show_ui and self.ui.io.want_capture_mouse

    def _on_press(self, x, y, button):
        self.ui.mouse_press_event(x, y, button)
        if self.paint and button == 1 and not self._ui_wants_mouse():
            self._paint_pixel(x, y)

    def _on_release(self, x, y, button):
        self.ui.mouse_release_event(x, y, button)

    def _paint_pixel(self, x, y):
        scale = self.window.pixel_ratio
        px, py = int(x * scale), int(y * scale)
        w, h = self.renderer.size
        if not (0 <= px < w and 0 <= py < h):  # a drag may leave the window
            return
        world = self.renderer.pick(px, py)
        if world is not None:
            self.paint_at(world)

    def _on_drag(self, x, y, dx, dy):
        self.ui.mouse_drag_event(x, y, dx, dy)
        if self._ui_wants_mouse():
            return
        states = self.window.mouse_states
        o = self.orbit
        if states.left and self.paint:
            self._paint_pixel(x, y)
        elif states.left:
            o.azimuth -= dx * ORBIT_DEG_PER_PX
            o.elevation = float(np.clip(o.elevation + dy * ORBIT_DEG_PER_PX, -89.0, 89.0))
        elif states.right or states.middle:
            cam = o.camera(self.scene)
            view = cam.view()
            right, up = view[0, :3], view[1, :3]
            per_px = 2.0 * o.distance * math.tan(math.radians(o.fov) / 2.0) / self.renderer.size[1]
            o.target = o.target + (-dx * right + dy * up) * per_px

    def _on_scroll(self, x_offset, y_offset):
        self.ui.mouse_scroll_event(x_offset, y_offset)
        if not self._ui_wants_mouse():
            self.orbit.distance *= ZOOM_PER_STEP ** y_offset

    def _on_key(self, key, action, modifiers):
        self.ui.key_event(key, action, modifiers)
        keys = self.window.keys
        if action != keys.ACTION_PRESS or (self.show_ui and self.ui.io.want_capture_keyboard):
            return
        digits = [keys.NUMBER_1, keys.NUMBER_2, keys.NUMBER_3, keys.NUMBER_4, keys.NUMBER_5,
                  keys.NUMBER_6, keys.NUMBER_7]
        if key in digits:
            self.mode = digits.index(key)
        elif key == keys.R:
            self.reset_view()
        elif key == keys.F:
            self.frame_all()
        elif key == keys.P:
            self.paint = not self.paint
        elif key == keys.C and self.show_ui:
            self.panel.toggle()
        elif key == keys.H:
            self.show_ui = not self.show_ui
        elif key == keys.S:
            self._shots += 1
            self.save_screenshot(Path(f"snowcover-screenshot-{self._shots}.png"))
        elif key == keys.ESCAPE:
            self.window.close()

    def _on_resize(self, width, height):
        self.ui.resize(width, height)
        self.renderer.resize(self.window.buffer_size)

    # --- drawing --------------------------------------------------------------------------------
    def draw_scene(self):
        """Render the snow into the renderer's targets and show the chosen view mode."""
        r = self.renderer
        aovs = self.mode != 0 or self.paint
        if self.timeline is not None:
            self._advance()
        self._drawn = self.instant()
        r.draw(self.scene, self.camera, self.params, self.control, write_aovs=aovs, instant=self._drawn)
        t = r.targets
        prog = self._display
        for unit, (name, tex) in enumerate((("u_color", t["color"]), ("u_snow", t["snow"]),
                                             ("u_normal", t["normal"]),
                                             ("u_sky_depth", self.sky_map().depth),
                                             ("u_control", r.engine.control_texture(self.control)))):
            tex.use(unit)
            if name in prog:
                prog[name].value = unit
        if "u_mode" in prog:
            prog["u_mode"].value = self.mode
        if "u_thickness_max" in prog:
            prog["u_thickness_max"].value = max(derive.thickness(self.scene, self.params), 1e-12)
        self.window.use()
        self.ctx.viewport = (0, 0, *self.window.buffer_size)
        self.ctx.disable(self.ctx.DEPTH_TEST | self.ctx.BLEND)
        self._quad.render(vertices=3)

    def screenshot(self) -> np.ndarray:
        """(h, w, 3) uint8 of the window's image as it is now, top row first."""
        w, h = self.window.buffer_size
        raw = self.window.fbo.read(viewport=(0, 0, w, h), components=3)
        return np.frombuffer(raw, np.uint8).reshape(h, w, 3)[::-1].copy()

    def save_screenshot(self, path):
        from ..outputs import write_image

        write_image(path, self.screenshot())

    def frame(self, screenshot=False):
        """Draw one frame: scene, panel, title; swap. Returns the screenshot if asked: the
        window as shown, with the panel when it is shown (``ui``, H)."""
        t0 = time.perf_counter()
        self.draw_scene()
        self.ctx.finish()
        self.frame_ms = (time.perf_counter() - t0) * 1000.0
        if self.show_ui:
            self._panel()
        shot = self.screenshot() if screenshot else None
        now = time.perf_counter()
        if now - self._title_at > TITLE_REFRESH_S:
            self.window.title = (f"snowcover - {Path(self.scene.source).name} - {self.renderer.info['renderer']}"
                                 f" - {self.frame_ms:.1f} ms ({1000.0 / max(self.frame_ms, 1e-3):.0f} fps)")
            self._title_at = now
        self.window.swap_buffers()
        self.frames += 1
        return shot

    def run(self, frames: int | None = None, screenshot=None):
        """Until the window closes, or for ``frames`` frames; then save ``screenshot``.
        Returns the last frame's screenshot (None without one)."""
        last = None
        while not self.window.is_closing and (frames is None or self.frames < frames):
            last = self.frame(screenshot=screenshot is not None and frames is not None
                              and self.frames == frames - 1)
        if screenshot is not None and last is not None:
            from ..outputs import write_image

            write_image(screenshot, last)
        return last

    def close(self):
        # the renderer's GL objects go while the window's context still exists (the
        # collector would leave a window's context alone, and the window with it)
        self._quad.release()
        self.renderer.release()
        self.ui.shutdown()  # the panel's GL objects (its font), then its imgui context
        self.imgui.destroy_context(self.imgui_context)
        self.window.destroy()

    def _panel(self):
        self.imgui.set_current_context(self.imgui_context)
        draw_panel(self)


def view(scene, params=None, size=(1280, 800), control=None, frames=None, screenshot=None, ui=True,
         headless=None, timeline=None, at=None, panel="auto", **orbit):
    """Open the viewer on ``scene``; with ``frames``, render that many and return what was
    drawn (frames, the last frame's milliseconds, renderer, headless, size).

    headless: None chooses: frames to draw (``frames`` given) and no display to show them
    on means the offscreen EGL window; True forces it (``frames`` is then required).
    panel: how the panel starts, "auto", "open" or "collapsed" (see Viewer)."""
    if headless is None:
        headless = frames is not None and not has_display()
    if headless and frames is None:
        raise ParamError("a headless viewer draws a given number of frames: give --frames N")
    v = Viewer(scene, params, size, control, ui=ui, headless=headless, timeline=timeline, at=at, panel=panel,
               **orbit)
    try:
        v.run(frames, screenshot)
        return {"frames": v.frames, "frame_ms": v.frame_ms, "renderer": v.renderer.info["renderer"],
                "headless": headless, "size": tuple(v.window.buffer_size)}
    finally:
        v.close()
