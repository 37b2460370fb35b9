"""The viewer's parameter panel (imgui): the snowfall's clock, the view mode, the
footprint brush, and one widget per SnowParams field, made from the fields' own metadata
(range, choices, unit), so a new field gets its widget without a line here."""

from __future__ import annotations

import math

from . import resolve
from .errors import SnowcoverError
from .params import SnowParams

#: What the viewer can show, in the panel's order: the snowy image, an intermediate, a map.
VIEW_MODES = ("final", "f_p", "f_e", "f_inc", "thickness", "occlusion map", "control map")

def draw_panel(viewer) -> None:
    """Draw the viewer's panel (imgui) and apply what the user changed in it."""
    imgui = viewer.imgui
    imgui.new_frame()
    imgui.set_next_window_pos(imgui.ImVec2(8, 8), imgui.Cond_.first_use_ever)
    imgui.set_next_window_size(imgui.ImVec2(340, 620), imgui.Cond_.first_use_ever)
    imgui.begin("snowcover")
    imgui.text(f"{viewer.renderer.info['renderer']}")
    imgui.text(f"{viewer.frame_ms:.1f} ms  ({1000.0 / max(viewer.frame_ms, 1e-3):.0f} fps)  "
               f"sky maps made: {viewer.renderer.stats['sky']}")
    if viewer.timeline is not None:
        tl = viewer.timeline
        changed, t = imgui.slider_float("time (h)", viewer.time_h, 0.0, tl.duration_h)
        if changed:
            viewer.set_time(t)
        _, viewer.playing = imgui.checkbox("play", viewer.playing)
        changed, rate = imgui.slider_float("snowfall (m/h)", tl.rate_m_per_h, 0.0, max(tl.rate_m_per_h * 4, 0.01))
        if changed:
            viewer.set_rate(rate)
        imgui.text(f"cover after {tl.cover_h:g} h of full exposure; {viewer.fall.steps_taken if viewer.fall else 0} steps")
    _, viewer.mode = imgui.combo("view", viewer.mode, list(VIEW_MODES))
    _, viewer.paint = imgui.checkbox("paint footprints (P)", viewer.paint)
    auto_r = viewer.brush_radius is None
    radius = viewer.brush_radius_world()
    changed, radius = imgui.slider_float("brush radius", radius, radius * 0.1 if auto_r else 1e-6,
                                         max(viewer.renderer.inputs.sky_map(viewer.scene, viewer.params).view.extent) * 0.1)
    if changed:
        viewer.brush_radius = radius
    _, viewer.brush_strength = imgui.slider_float("brush strength", viewer.brush_strength, 0.0, 1.0)
    if imgui.button("clear footprints"):
        viewer.control[:] = 1.0
        viewer.renderer.inputs.update_control(viewer.control)
    imgui.same_line()
    if imgui.button("save control.png"):
        viewer.save_control("control.png")
    changes = {}
    for d in SnowParams.describe():
        changes.update(field(viewer, d))
    imgui.end()
    imgui.render()
    viewer.ui.render(imgui.get_draw_data())
    if changes:
        try:
            viewer.set_params(**changes)
        except SnowcoverError:
            pass  # a slider cannot leave its range; a typed value might: keep the last good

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
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, -value[1]))))
        az = math.degrees(math.atan2(value[0], value[2])) if tilt > 1e-6 else 0.0
        c1, tilt = imgui.slider_float("wind tilt (deg)", tilt, 0.0, 80.0)
        c2, az = imgui.slider_float("wind towards (deg)", az, -180.0, 180.0)
        if c1 or c2:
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
    span = {"ring_radius": 0.1, "thickness": 0.1, "noise_tile": 2.0}.get(name)
    if d["default"] is None:
        auto = value is None
        c1, auto = imgui.checkbox(f"auto {name}", auto)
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
        return resolve.ring_radius(params, resolve.sky_view(scene, params))
    if name == "thickness":
        return resolve.thickness(scene, params.replace(displacement="method1"))
    return 1.0 / resolve.noise_frequency(scene, params)


