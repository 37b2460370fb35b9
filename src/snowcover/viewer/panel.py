"""The viewer's parameter panel (imgui): the snowfall's clock, the view mode, the
footprint brush, and one widget per SnowParams field, made from the fields' own metadata
(range, choices, unit), so a new field gets its widget without a line here.

The panel fits the window: its font height follows the window's size (within bounds), its
width the widest label in that font, so that every label shows whole; on its own it takes
at most PANEL_MAX_SHARE of the window's width, and it starts collapsed (its title bar only)
on a window too small for that. C, the title bar's arrow, or a double click on the title
bar collapses and opens it; a resized window fits it again.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

from ..snow import derive
from ..errors import ParamError, SnowcoverError
from ..params import SnowParams
from ..progress import plural

#: What the viewer can show, in the panel's order: the snowy image, an intermediate, a map.
VIEW_MODES = ("final", "f_p", "f_e", "f_inc", "thickness", "occlusion map", "control map")
#: How the panel starts: "auto" open where it fits in PANEL_MAX_SHARE of the window's
#: width, collapsed where it does not; "open"; "collapsed" (the title bar only).
PANEL_STATES = ("auto", "open", "collapsed")

#: The window size the panel's sizes are scaled from, pixels (the viewer's default size),
#: and the font height the panel has there, pixels.
REFERENCE_WINDOW_PX = (1280, 800)
REFERENCE_FONT_PX = 15.0
#: Bounds on the font height at any window size, pixels (below the least, text is hard to read).
FONT_PX_MIN, FONT_PX_MAX = 11, 30
#: The font height imgui's default paddings and spacings are made for, pixels.
IMGUI_FONT_PX = 13.0
#: The panel's font, in imgui-bundle's assets (imgui's own default is a bitmap made for 13 px);
#: without it, imgui's default font is rasterised at the size.
FONT_ASSET = ("assets", "fonts", "DroidSans.ttf")
#: The widget column (sliders, combo boxes) at its widest and narrowest, font heights.
WIDGET_EM, WIDGET_EM_MIN = 9.0, 5.0
#: The most of the window's width the panel takes on its own (a share of it; a user who opens
#: it on a smaller window gets the width its labels need).
PANEL_MAX_SHARE = 0.4
#: The gap between the panel and the window's edges, font heights.
MARGIN_EM = 0.5
#: imgui's style sizes that scale with the font (borders and roundings stay as they are).
SCALED_STYLE = ("window_padding", "frame_padding", "item_spacing", "item_inner_spacing",
                "indent_spacing", "scrollbar_size", "grab_min_size")
#: The panel's title, and the labels of its own (not SnowParams) widgets.
TITLE = "snowcover"
TIME, PLAY, RATE = "time (h)", "play", "snowfall (m/h)"
VIEW, PAINT = "view", "paint footprints (P)"
RADIUS, STRENGTH = "brush radius", "brush strength"
CLEAR, SAVE = "clear footprints", "save control.png"
WIND = ("wind tilt (deg)", "wind towards (deg)")
WIND_FROM_TIMELINE = "wind: the timeline's at this instant"
AUTO = "auto {}"
#: The slider's top for a field that is automatic by default, as a share of the scene's diameter.
AUTO_SPAN = {"ring_radius": 0.1, "thickness": 0.1, "noise_tile": 2.0}
#: Widest tilt the wind slider offers, degrees from straight down.
WIND_TILT_MAX_DEG = 80.0


class Labels(NamedTuple):
    """The panel's labels by what they sit beside: a widget column, a check box, nothing (a button's own)."""

    beside: tuple
    checks: tuple
    buttons: tuple


def field_labels(d) -> tuple[tuple, tuple]:
    """(labels beside a widget, labels beside a check box) of one SnowParams field's widgets."""
    name = d["name"]
    if isinstance(d["default"], bool) and not d["choices"]:
        return (), (name,)
    if name == "direction":
        return WIND, ()
    if d["default"] is None:
        return (name,), (AUTO.format(name),)
    return (name,), ()


def panel_labels(timeline: bool) -> Labels:
    """Every label the panel shows (``timeline``: with the snowfall's clock)."""
    beside, checks = [VIEW, RADIUS, STRENGTH], [PAINT]
    if timeline:
        beside += [TIME, RATE]
        checks += [PLAY]
    for d in SnowParams.describe():
        b, c = field_labels(d)
        beside += b
        checks += c
    return Labels(tuple(beside), tuple(checks), (CLEAR, SAVE))


def check_start(start: str) -> None:
    """ParamError unless ``start`` is one of PANEL_STATES."""
    if start not in PANEL_STATES:
        raise ParamError(f"the panel starts {', '.join(PANEL_STATES[:-1])} or {PANEL_STATES[-1]}, not {start!r}")


def font_px_for(window_size) -> int:
    """The panel's font height, pixels, for a window of ``window_size`` (width, height) pixels:
    REFERENCE_FONT_PX scaled as the window is from REFERENCE_WINDOW_PX (its tighter side),
    within [FONT_PX_MIN, FONT_PX_MAX]."""
    share = min(window_size[0] / REFERENCE_WINDOW_PX[0], window_size[1] / REFERENCE_WINDOW_PX[1])
    return int(round(min(max(REFERENCE_FONT_PX * share, FONT_PX_MIN), FONT_PX_MAX)))


class Panel:
    """The panel's layout and state: its font (made for the window's size), its place and size
    (fitted when the window's size changes: the user may move and resize it in between),
    and whether it is collapsed. ``ui``: the imgui renderer (it holds the font's texture)."""

    def __init__(self, imgui, ui, start: str = "auto"):
        check_start(start)
        self.imgui, self.ui, self.start = imgui, ui, start
        self.font_px = None
        self.fitted_for = None  # the window size (width, height) the layout was made for
        self.label_width = 0.0  # the widest label beside a widget, pixels
        self.width = 0.0  # the panel's width as fitted, pixels
        self.fits = True  # whether it fitted in PANEL_MAX_SHARE of the window's width
        self.collapsed = start == "collapsed"
        self.rect = None  # (x, y, width, height) of the panel as last drawn, pixels
        self._fit = None  # a window size to fit the panel to in the next frame
        self._collapse = None  # a collapsed state to set in the next frame
        default = imgui.Style()
        self._style = {n: _plain(getattr(default, n)) for n in SCALED_STYLE}

    def toggle(self) -> None:
        """Collapse an open panel, open a collapsed one (from the next frame)."""
        self._collapse = not self.collapsed

    def before_frame(self, window_size) -> None:
        """Before imgui's frame: the font and style for a window of this size (pixels)."""
        size = (int(window_size[0]), int(window_size[1]))
        if size == self.fitted_for:
            return
        px = font_px_for(size)
        if px != self.font_px:
            self._load_font(px)
            k = px / IMGUI_FONT_PX
            style = self.imgui.get_style()
            for name, base in self._style.items():
                setattr(style, name, self.imgui.ImVec2(base[0] * k, base[1] * k) if isinstance(base, tuple)
                        else base * k)
            self.font_px = px
        self.fitted_for = size
        self._fit = size

    def place(self, labels: Labels) -> None:
        """In imgui's frame, before the panel begins: its place, size and collapsed state
        when they change (the text widths need the frame's font)."""
        imgui = self.imgui
        if self._fit is not None:
            width, height = self._fit
            first = self.width == 0.0
            self._layout(labels, width)
            margin = MARGIN_EM * self.font_px
            imgui.set_next_window_pos(imgui.ImVec2(margin, margin), imgui.Cond_.always)
            imgui.set_next_window_size(imgui.ImVec2(self.width, max(height - 2 * margin, 1.0)), imgui.Cond_.always)
            if first:
                self._collapse = self.start == "collapsed" or (self.start == "auto" and not self.fits)
            self._fit = None
        if self._collapse is not None:
            imgui.set_next_window_collapsed(self._collapse, imgui.Cond_.always)
            self._collapse = None

    def _layout(self, labels: Labels, window_width: float) -> None:
        imgui = self.imgui
        style = imgui.get_style()
        px = self.font_px

        def text(s):
            return imgui.calc_text_size(s).x

        self.label_width = max(text(s) for s in labels.beside) + style.item_inner_spacing.x
        chrome = 2 * style.window_padding.x + style.scrollbar_size
        share = PANEL_MAX_SHARE * window_width
        widget = min(max(share - chrome - self.label_width, WIDGET_EM_MIN * px), WIDGET_EM * px)
        box = imgui.get_frame_height() + style.item_inner_spacing.x
        content = max(self.label_width + widget, box + max(text(s) for s in labels.checks),
                      max(text(s) for s in labels.buttons) + 2 * style.frame_padding.x)
        self.width = content + chrome
        self.fits = self.width <= share
        self.width = min(self.width, window_width - 2 * MARGIN_EM * px)

    def _load_font(self, px: int) -> None:
        imgui = self.imgui
        fonts = imgui.get_io().fonts
        fonts.clear()
        path = font_file()
        if path is not None:
            fonts.add_font_from_file_ttf(str(path), float(px))
        else:
            config = imgui.ImFontConfig()
            config.size_pixels = float(px)
            fonts.add_font_default(config)
        self.ui.refresh_font_texture()

    def seen(self) -> None:
        """Inside the panel's window: what imgui made of it (collapsed by its arrow, moved)."""
        imgui = self.imgui
        self.collapsed = imgui.is_window_collapsed()
        pos, size = imgui.get_window_pos(), imgui.get_window_size()
        self.rect = (pos.x, pos.y, size.x, size.y)


def font_file() -> Path | None:
    """The panel's font file, or None where imgui-bundle has not got it."""
    import imgui_bundle

    path = Path(imgui_bundle.__file__).parent.joinpath(*FONT_ASSET)
    return path if path.is_file() else None


def _plain(v):
    """An imgui style size as a float or an (x, y) tuple (not a view into a temporary Style)."""
    return (float(v.x), float(v.y)) if hasattr(v, "x") else float(v)


def draw_panel(viewer) -> None:
    """Draw the viewer's panel (imgui) and apply what the user changed in it."""
    imgui, panel = viewer.imgui, viewer.panel
    panel.before_frame(viewer.window.size)
    imgui.new_frame()
    panel.place(panel_labels(viewer.timeline is not None))
    expanded, _ = imgui.begin(TITLE)
    panel.seen()
    changes = {}
    if expanded:
        imgui.push_item_width(-panel.label_width)  # the widgets end where their labels fit
        changes = contents(viewer)
        imgui.pop_item_width()
    imgui.end()
    imgui.render()
    viewer.ui.render(imgui.get_draw_data())
    if changes:
        try:
            viewer.set_params(**changes)
        except SnowcoverError:
            pass  # a slider cannot leave its range; a typed value might: keep the last good


def contents(viewer) -> dict:
    """The open panel's widgets; the SnowParams changes made in them, as {name: value}."""
    imgui = viewer.imgui
    imgui.text_wrapped(f"{viewer.renderer.info['renderer']}")
    imgui.text_wrapped(f"{viewer.frame_ms:.1f} ms  ({1000.0 / max(viewer.frame_ms, 1e-3):.0f} fps)  "
                       f"sky maps made: {viewer.renderer.stats['sky']}")
    if viewer.timeline is not None:
        tl = viewer.timeline
        changed, t = imgui.slider_float(TIME, viewer.time_h, 0.0, tl.duration_h)
        if changed:
            viewer.set_time(t)
        _, viewer.playing = imgui.checkbox(PLAY, viewer.playing)
        if tl.snowfall is None:
            changed, rate = imgui.slider_float(RATE, tl.rate_m_per_h, 0.0, max(tl.rate_m_per_h * 4, 0.01))
            if changed:
                viewer.set_rate(rate)
        else:  # a keyed rate is the timeline's own
            imgui.text_wrapped(f"snowfall {tl.rate_at(viewer.time_h):.3g} m/h now (keyed)")
        imgui.text_wrapped(f"cover after {tl.cover_h:g} h of full exposure; "
                           f"{plural(viewer.fall.steps_taken if viewer.fall else 0, 'step')}")
        if tl.weather is not None or tl.melt is not None:
            imgui.text_wrapped(weather_line(tl, viewer.time_h))
    _, viewer.mode = imgui.combo(VIEW, viewer.mode, list(VIEW_MODES))
    _, viewer.paint = imgui.checkbox(PAINT, viewer.paint)
    auto_r = viewer.brush_radius is None
    radius = viewer.brush_radius_world()
    changed, radius = imgui.slider_float(RADIUS, radius, radius * 0.1 if auto_r else 1e-6,
                                         max(viewer.sky_map().view.extent) * 0.1)
    if changed:
        viewer.brush_radius = radius
    _, viewer.brush_strength = imgui.slider_float(STRENGTH, viewer.brush_strength, 0.0, 1.0)
    style = imgui.get_style()
    both = sum(imgui.calc_text_size(s).x + 2 * style.frame_padding.x for s in (CLEAR, SAVE)) + style.item_spacing.x
    beside = both <= imgui.get_content_region_avail().x  # the two buttons on one line where they fit
    if imgui.button(CLEAR):
        viewer.control[:] = 1.0
        viewer.renderer.engine.update_control(viewer.control)
    if beside:
        imgui.same_line()
    if imgui.button(SAVE):
        viewer.save_control("control.png")
    changes = {}
    for d in SnowParams.describe():
        changes.update(field(viewer, d))
    return changes


def weather_line(timeline, t: float) -> str:
    """The weather at ``t`` hours in a line: air, sun and shortwave (and the melt's model)."""
    w = timeline.weather_at(t)
    sun = (f"sun at {w.azimuth_deg % 360:.0f}° from north, {w.elevation_deg:.0f}° up" if w.sun_up
           else "sun below the horizon")
    melt = f"; {timeline.melt.model} melt" if timeline.melt is not None else ""
    return f"air {w.air_c:.1f} °C, {sun}, {w.shortwave_w_m2:.0f} W/m²{melt}"


def wind_angles(direction) -> tuple[float, float]:
    """(tilt from straight down, azimuth it blows towards), degrees, of a unit snow direction."""
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, -direction[1]))))
    az = math.degrees(math.atan2(direction[0], direction[2])) if tilt > 1e-6 else 0.0
    return tilt, az


def field(viewer, d) -> dict:
    """One SnowParams field's widget (``d``: an entry of SnowParams.describe()); the change made, as {name: value}."""
    imgui = viewer.imgui
    name, value = d["name"], getattr(viewer.params, d["name"])
    lo, hi = d["range"]
    if d["choices"]:
        items = list(d["choices"])
        changed, i = imgui.combo(name, items.index(value), items)
        return {name: items[i]} if changed else {}
    if isinstance(d["default"], bool):
        changed, v = imgui.checkbox(name, value)
        return {name: v} if changed else {}
    if name == "direction":
        # with a wind track the timeline's direction at this instant is drawn, not the default
        timed = viewer.timeline is not None and viewer.timeline.wind is not None
        tilt, az = wind_angles(viewer.timeline.direction(viewer.time_h, value) if timed else value)
        imgui.begin_disabled(timed)
        c1, tilt = imgui.slider_float(WIND[0], tilt, 0.0, WIND_TILT_MAX_DEG)
        c2, az = imgui.slider_float(WIND[1], az, -180.0, 180.0)
        imgui.end_disabled()
        if timed:
            imgui.text_wrapped(WIND_FROM_TIMELINE)
        elif c1 or c2:
            t, a = math.radians(tilt), math.radians(az)
            return {name: (math.sin(t) * math.sin(a), -math.cos(t), math.sin(t) * math.cos(a))}
        return {}
    if isinstance(d["default"], tuple):
        if "RGB" in d["unit"]:
            changed, v = imgui.color_edit3(name, list(value))
        else:
            changed, v = imgui.drag_float3(name, list(value), 0.01)
        return {name: tuple(v)} if changed else {}
    if name == "seed":
        changed, v = imgui.input_int(name, value)
        return {name: max(0, v)} if changed else {}
    if name == "map_size":
        sizes = sorted({256, 512, 1024, 2048, 4096, 8192, value})  # the current one too
        i = sizes.index(value)
        changed, i = imgui.combo(name, i, [str(s) for s in sizes])
        return {name: sizes[i]} if changed else {}
    if isinstance(d["default"], int):
        changed, v = imgui.slider_int(name, value, lo, hi)
        return {name: v} if changed else {}
    # floats; open-ended ones (None = automatic) get a checkbox and a scene-sized range
    span = AUTO_SPAN.get(name)
    if d["default"] is None:
        auto = value is None
        c1, auto = imgui.checkbox(AUTO.format(name), auto)
        if auto:
            return {name: None} if c1 else {}
        current = value if value is not None else auto_value(viewer.scene, viewer.params, name)
        c2, v = imgui.slider_float(name, current, 0.0, span * viewer.scene.radius * 2.0)
        return {name: v} if (c1 or c2) else {}
    top = hi if hi is not None else value * 4 + 1
    changed, v = imgui.slider_float(name, value, lo if lo is not None else 0.0, top)
    return {name: v} if changed else {}


def auto_value(scene, params, name) -> float:
    """The value an automatic (None) field resolves to for ``scene``, world units."""
    if name == "ring_radius":
        return derive.ring_radius(params, derive.sky_view(scene, params))
    if name == "thickness":
        return derive.thickness(scene, params.replace(displacement="method1"))
    return 1.0 / derive.noise_frequency(scene, params)


