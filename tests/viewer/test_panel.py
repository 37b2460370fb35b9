"""The viewer's panel fits its window: it covers a bounded share of it, every label shows
whole, it collapses to its title bar (C, the title bar's arrow, or from the start), and with a
timeline its wind sliders show the wind of that instant. Drawn offscreen through EGL."""

import math

import numpy as np
import pytest

from snowcover import demo_scene
from snowcover.demo import table_scene
from snowcover.errors import ParamError
from snowcover.snowfall.timeline import Timeline

#: The most of the window's pixels an open panel may cover on its own, as a share.
COVER_SHARE_MAX = 0.4
#: The rows a collapsed panel (its title bar) may reach down to, as a share of the window's height.
TITLE_BAR_SHARE_MAX = 0.1
#: A channel that differs by more than this between two screenshots shows the panel, 8-bit levels.
SHOWN_LEVELS = 2
#: Fewest widgets an open panel draws (one per SnowParams field and the panel's own, about 45).
WIDGETS_MIN = 30
#: A wind tilted by atan(0.3), about 17 degrees, halfway through the timeline (keys at 0 h and 2 h).
WIND = {"duration_h": 2, "rate_m_per_h": 0.1, "cover_h": 1, "step_h": 1,
        "wind": [{"keys": [{"t_h": 0, "direction": [0, -1, 0]}, {"t_h": 2, "direction": [0.6, -1, 0]}]}]}


class Recorder:
    """imgui as the panel calls it: after each widget, where the widget (with its label) ends
    and where the panel's window clips what it draws; and the values handed to each slider."""

    WIDGETS = {"slider_float", "slider_int", "combo", "checkbox", "button", "input_int", "color_edit3",
               "drag_float3", "text", "text_wrapped"}

    def __init__(self, imgui):
        self._imgui = imgui
        self.items = []  # (label, right edge, clip edge), pixels
        self.values = {}

    def __getattr__(self, name):
        f = getattr(self._imgui, name)
        if name not in self.WIDGETS:
            return f

        def call(*args, **kw):
            out = f(*args, **kw)
            im = self._imgui
            pos, size, style = im.get_window_pos(), im.get_window_size(), im.get_style()
            scrollbar = style.scrollbar_size if im.get_scroll_max_y() > 0 else 0.0
            # imgui's inner clip rectangle: the window less its scrollbar and half its padding
            clip = pos.x + size.x - scrollbar - max(math.trunc(style.window_padding.x * 0.5), style.window_border_size)
            self.items.append((args[0], im.get_item_rect_max().x, clip))
            if len(args) > 1:
                self.values[args[0]] = args[1]
            return out
        return call


@pytest.fixture
def viewer(monkeypatch):
    """Viewers with their panel, drawing offscreen through EGL."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    from snowcover.viewer import Viewer

    made = []

    def make(size, scene=None, **kw):
        v = Viewer(scene or demo_scene(), size=size, ui=True, headless=True, **kw)
        made.append(v)
        return v

    yield make
    for v in made:
        v.close()


def panel_pixels(v, frames=2) -> np.ndarray:
    """(h, w) bool: where the panel shows, from a screenshot with it against one without."""
    v.show_ui = False
    bare = v.frame(screenshot=True).astype(int)
    v.show_ui = True
    for _ in range(frames):
        shot = v.frame(screenshot=True).astype(int)
    return np.abs(shot - bare).max(axis=-1) > SHOWN_LEVELS


@pytest.mark.gl
@pytest.mark.parametrize("size", [(320, 240), (640, 480)])
def test_the_panel_covers_at_most_its_share_of_a_small_window(viewer, size):
    shown = panel_pixels(viewer(size))
    assert shown.any()  # the panel, or its title bar, is there
    assert shown.mean() <= COVER_SHARE_MAX


@pytest.mark.gl
@pytest.mark.parametrize("size, panel", [((640, 480), {}), ((1280, 800), {}), ((320, 240), {"panel": "open"})])
def test_every_label_shows_whole(viewer, size, panel):
    v = viewer(size, **panel)
    v.frame()
    v.imgui = rec = Recorder(v.imgui)
    v.frame()
    assert len(rec.items) >= WIDGETS_MIN
    cut = [(label, round(right - clip, 1)) for label, right, clip in rec.items if right > clip + 0.5]
    assert not cut, f"labels cut at {size}: {cut}"
    assert max(right for _, right, _ in rec.items) <= size[0]


def timeline_viewer(viewer) -> tuple:
    """A viewer of a timeline at 1 h (its wind tilted by atan(0.3)), and its recorded panel."""
    v = viewer((640, 480), scene=table_scene(), timeline=Timeline.from_dict(WIND), at=1.0)
    v.frame()
    v.imgui = rec = Recorder(v.imgui)
    v.frame()
    return v, rec


@pytest.mark.gl
def test_with_a_timeline_every_label_shows_whole(viewer):
    v, rec = timeline_viewer(viewer)
    cut = [label for label, right, clip in rec.items if right > clip + 0.5]
    assert "time (h)" in rec.values and not cut


@pytest.mark.gl
def test_with_a_timeline_the_wind_sliders_show_the_instants_wind(viewer):
    v, rec = timeline_viewer(viewer)
    (tilt, value), = [(k, x) for k, x in rec.values.items() if k.startswith("wind tilt")]
    (_, towards), = [(k, x) for k, x in rec.values.items() if k.startswith("wind towards")]
    assert value == pytest.approx(math.degrees(math.atan(0.3)), abs=0.01)  # 16.7 degrees, not 0
    assert towards == pytest.approx(90.0, abs=0.01)  # towards +x
    d = v.fall.instant().direction  # the snow the viewer draws falls that way too
    assert math.degrees(math.acos(-d[1])) == pytest.approx(value, abs=0.01)
    v.set_time(2.0)
    v.frame()
    assert rec.values[tilt] == pytest.approx(math.degrees(math.atan(0.6)), abs=0.01)


@pytest.mark.gl
def test_with_melt_the_panel_shows_the_air_and_the_sun_of_the_instant(viewer):
    day = {**WIND, "rate_m_per_h": 0.05, "melt": {},
           "weather": {"keys": [{"t_h": 0, "air_c": -2.0, "shortwave_w_m2": 0.0, "sun_azimuth_deg": 150,
                                 "sun_elevation_deg": 10}, {"t_h": 2, "air_c": 4.0, "shortwave_w_m2": 500.0,
                                                            "sun_azimuth_deg": 210, "sun_elevation_deg": 30}]}}
    v = viewer((640, 480), scene=table_scene(), timeline=Timeline.from_dict(day), at=1.0)
    v.frame()
    v.imgui = rec = Recorder(v.imgui)
    v.frame()
    lines = [label for label, _, _ in rec.items if isinstance(label, str) and label.startswith("air ")]
    assert lines == ["air 1.0 °C, sun at 180° from north, 20° up, 250 W/m²; etim melt"]
    assert not [label for label, right, clip in rec.items if right > clip + 0.5]


@pytest.mark.gl
def test_collapsed_shows_only_the_title_bar_and_c_opens_it(viewer):
    v = viewer((640, 480), panel="collapsed")
    rows = np.flatnonzero(panel_pixels(v).any(axis=1))
    assert rows.size and rows.max() < TITLE_BAR_SHARE_MAX * 480
    keys = v.window.keys
    v._on_key(keys.C, keys.ACTION_PRESS, None)
    assert panel_pixels(v).any(axis=1).sum() > 0.5 * 480  # open again: down the window
    v._on_key(keys.C, keys.ACTION_PRESS, None)
    rows = np.flatnonzero(panel_pixels(v).any(axis=1))
    assert rows.size and rows.max() < TITLE_BAR_SHARE_MAX * 480


@pytest.mark.gl
def test_the_title_bars_arrow_collapses_it_and_c_then_opens_it(viewer):
    v = viewer((640, 480))
    v.frame()
    assert not v.panel.collapsed
    x, y, _, _ = v.panel.rect
    style = v.imgui.get_style()
    ax, ay = int(x + style.frame_padding.x + v.panel.font_px / 2), int(y + style.frame_padding.y + v.panel.font_px / 2)
    v.ui.mouse_position_event(ax, ay, 0, 0)
    v.frame()
    v._on_press(ax, ay, v.window.mouse.left)
    v.frame()
    v._on_release(ax, ay, v.window.mouse.left)
    v.frame()  # the click is seen here, and the panel collapses as the next frame begins
    v.frame()
    assert v.panel.collapsed
    rows = np.flatnonzero(panel_pixels(v).any(axis=1))
    assert rows.max() < TITLE_BAR_SHARE_MAX * 480
    v.ui.mouse_position_event(ax, 400, 0, 0)  # away from the panel, so that the key reaches the viewer
    v._on_key(v.window.keys.C, v.window.keys.ACTION_PRESS, None)
    v.frame()
    assert not v.panel.collapsed


@pytest.mark.gl
def test_the_font_and_width_follow_the_window_within_bounds(viewer):
    from snowcover.viewer.panel import FONT_PX_MAX, FONT_PX_MIN, font_px_for

    assert font_px_for((160, 120)) == font_px_for((320, 240)) == FONT_PX_MIN
    assert font_px_for((7680, 4320)) == FONT_PX_MAX
    assert FONT_PX_MIN < font_px_for((1280, 800)) < font_px_for((2560, 1600)) <= FONT_PX_MAX
    small, large = viewer((640, 480)), viewer((1920, 1200))
    small.frame(), large.frame()
    assert large.panel.font_px > small.panel.font_px
    assert large.panel.width > small.panel.width
    assert large.panel.width / 1920 <= COVER_SHARE_MAX and small.panel.width / 640 <= COVER_SHARE_MAX


def test_an_unknown_panel_state_is_one_line_before_a_window_opens(viewer):
    with pytest.raises(ParamError, match="'shut'"):
        viewer((160, 120), panel="shut")


@pytest.mark.gl
def test_the_command_line_starts_the_panel_collapsed_or_open(tmp_path, capsys):
    """view --panel collapsed draws the title bar alone; --panel open the whole panel, even
    where auto would collapse it (a small window)."""
    from PIL import Image

    from snowcover.cli import main

    shots = {}
    for panel in ("collapsed", "open"):
        out = tmp_path / f"{panel}.png"
        assert main(["view", "--frames", "2", "--headless", "--size", "320x240", "--panel", panel,
                     "--screenshot", str(out)]) == 0
        shots[panel] = np.asarray(Image.open(out).convert("RGB")).astype(int)
    bare = tmp_path / "bare.png"
    assert main(["view", "--frames", "2", "--headless", "--size", "320x240", "--no-ui",
                 "--screenshot", str(bare)]) == 0
    plain = np.asarray(Image.open(bare).convert("RGB")).astype(int)
    covered = {k: (np.abs(v - plain).max(axis=2) > 8).mean() for k, v in shots.items()}
    assert covered["collapsed"] < 0.08 < covered["open"], covered
