"""The interactive viewer.

Most tests draw through moderngl-window's headless window (a standalone EGL context): no
display, no X server. The few that need a real window and real input events from the window
system run under Xvfb (and xdotool), which .ci/run installs; without them they are skipped,
and the summary line names what did not run and why.
"""

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from snowcover import Camera, SnowParams, demo_scene
from snowcover.cli import main
from snowcover.demo import table_scene
from snowcover.geometry.refine import subdivide

SIZE = (160, 120)
NO_XVFB = "Xvfb is not installed, so the real-window tests did not run (apt-get install xvfb xdotool; .ci/run does)"
NO_XDOTOOL = "xdotool is not installed, so no input events were sent through X (apt-get install xdotool; .ci/run does)"


@pytest.fixture
def no_display(monkeypatch):
    """A machine without a window system, as CI's and most servers are."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)


@pytest.fixture(scope="module")
def display():
    """A virtual X display for the tests that need a real window."""
    xvfb = shutil.which("Xvfb")
    if not xvfb:
        pytest.skip(NO_XVFB)
    r, w = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(w), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    number = b""
    deadline = time.time() + 20
    while not number.endswith(b"\n") and time.time() < deadline:
        number += os.read(r, 16)
    os.close(r)
    old = os.environ.get("DISPLAY")
    os.environ["DISPLAY"] = f":{int(number)}"
    yield os.environ["DISPLAY"]
    proc.terminate()
    proc.wait(10)
    if old is None:
        os.environ.pop("DISPLAY", None)
    else:
        os.environ["DISPLAY"] = old


@pytest.fixture
def viewer(no_display):
    """Viewers drawing offscreen through EGL (no display needed)."""
    from snowcover.viewer import Viewer

    made = []

    def make(scene, **kw):
        v = Viewer(scene, size=SIZE, ui=kw.pop("ui", False), headless=True, **kw)
        made.append(v)
        return v

    yield make
    for v in made:
        v.close()


@pytest.mark.gl
def test_screenshot_after_30_frames_matches_render(no_display, tmp_path, capsys):
    shot, ref = tmp_path / "view.png", tmp_path / "render.png"
    assert main(["view", "--frames", "30", "--screenshot", str(shot), "--size", "160x120", "--no-ui"]) == 0
    assert main(["demo", "-o", str(ref), "--size", "160x120"]) == 0
    a = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    b = np.asarray(Image.open(ref).convert("RGB")).astype(int)
    diff = np.abs(a - b).max(axis=-1)
    assert a.shape == b.shape == (120, 160, 3)
    assert diff.mean() < 0.5 and np.mean(diff > 2) < 0.01


@pytest.mark.gl
def test_a_brush_stroke_lowers_the_snow_along_its_path_and_nowhere_else(viewer):
    scene = subdivide(table_scene(), 0.25)
    v = viewer(scene)
    v.brush_radius = 0.3
    params = SnowParams(displacement="off")
    cam = Camera.orbit(scene, elevation=70, aspect=SIZE[0] / SIZE[1])
    before = v.renderer.render(scene, cam, params, control=v.control)
    v.paint_stroke([(-4.0, 0.0, 3.0), (-1.5, 0.0, 3.0)])
    after = v.renderer.render(scene, cam, params, control=v.control)
    p = before.position
    dist = np.hypot(np.clip(p[..., 0], -4.0, -1.5) - p[..., 0], p[..., 2] - 3.0)
    on = before.mask & (np.nan_to_num(dist, nan=9) < 0.1)
    off = before.mask & (np.nan_to_num(dist, nan=0) > 0.45)
    assert on.sum() > 20 and off.sum() > 2000
    assert np.mean(after.snow[on]) < 0.5 * np.mean(before.snow[on])
    np.testing.assert_array_equal(after.snow[off], before.snow[off])


@pytest.mark.gl
def test_parameter_changes_reach_the_shader_without_a_new_occlusion_map(viewer):
    v = viewer(demo_scene())
    a = v.frame(screenshot=True)
    sky = v.renderer.stats["sky"]
    v.set_params(snow_color=(1.0, 0.6, 0.6), diffuse_distortion=2.0)
    b = v.frame(screenshot=True)
    assert np.mean(np.abs(a.astype(int) - b.astype(int)).max(axis=-1) > 10) > 0.1
    assert v.renderer.stats["sky"] == sky
    v.set_params(direction=(0.3, -1.0, 0.0))  # the map depends on this one
    v.frame()
    assert v.renderer.stats["sky"] == sky + 1


@pytest.mark.gl
def test_view_modes_show_the_intermediates(viewer):
    v = viewer(table_scene())
    shots = []
    for mode in range(7):
        v.mode = mode
        shots.append(v.frame(screenshot=True))
    grey = [s for s in shots[1:]]
    assert all(np.array_equal(s[..., 0], s[..., 1]) for s in grey)  # intermediates are grey
    assert len({s.tobytes() for s in shots}) == 7
    v._title_at = 0.0
    v.frame()
    assert "llvmpipe" in v.window.title or "GPU" in v.window.title or "NVIDIA" in v.window.title
    assert "fps" in v.window.title


@pytest.mark.gl
def test_mouse_and_keys_move_the_camera(viewer):
    v = viewer(table_scene(), ui=True)
    home = v.camera
    v.frame()
    v.window.mouse_states.left = True
    v._on_drag(80, 60, 30, 0)
    v.window.mouse_states.left = False
    assert v.camera.eye != home.eye and v.camera.target == home.target
    v._on_scroll(0, 3)
    assert v.orbit.distance < np.linalg.norm(np.subtract(home.eye, home.target))
    v.window.mouse_states.right = True
    v._on_drag(80, 60, 10, 10)
    v.window.mouse_states.right = False
    assert v.camera.target != home.target
    keys = v.window.keys
    v._on_key(keys.R, keys.ACTION_PRESS, None)
    assert v.camera.eye == pytest.approx(home.eye) and v.camera.target == pytest.approx(home.target)
    v._on_key(keys.NUMBER_3, keys.ACTION_PRESS, None)
    assert v.mode == 2
    v._on_key(keys.P, keys.ACTION_PRESS, None)
    assert v.paint


@pytest.mark.gl
def test_control_map_round_trips_through_a_png(viewer, tmp_path, capsys):
    scene = subdivide(table_scene(), 0.5)
    v = viewer(scene)
    v.brush_radius = 0.5
    v.paint_stroke([(-3.0, 0.0, -3.0), (3.0, 0.0, -3.0)])
    v.save_control(tmp_path / "control.png")
    out = tmp_path / "r.png"
    assert main(["render", "--control", str(tmp_path / "control.png"), "-o", str(out), "--size", "64x48",
                 "--aov", str(tmp_path / "aov"), _scene_file(scene, tmp_path)]) == 0
    pos = np.load(tmp_path / "aov" / "position.npy")
    exp = np.load(tmp_path / "aov" / "exposure.npy")
    # the painted strip (x in [-3, 3] along z = -3), inside its ends
    on = ((np.abs(np.nan_to_num(pos[..., 2], nan=9) + 3.0) < 0.15) & (np.abs(np.nan_to_num(pos[..., 1], nan=9)) < 0.3)
          & (np.abs(np.nan_to_num(pos[..., 0], nan=9)) < 2.5))
    assert on.sum() >= 2 and exp[on].mean() < 0.6


@pytest.mark.gl
def test_frames_and_a_screenshot_need_no_display(no_display, tmp_path, capsys):
    """The scripted viewer on a machine without X: it draws through EGL and says what it wrote."""
    shot = tmp_path / "shot.png"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "snowcover.cli", "view", "--frames", "3", "--screenshot", str(shot),
                        "--size", "64x48", "--no-ui"], env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert Image.open(shot).size == (64, 48)


@pytest.mark.parametrize("display, says", [(None, "DISPLAY is not set"), (":77", "cannot connect to display :77")])
def test_no_display_is_one_clear_line(display, says):
    """An interactive window (no --frames) needs a display; without one, one line says what to do."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    if display:
        env["DISPLAY"] = display  # no X server there
    r = subprocess.run([sys.executable, "-m", "snowcover.cli", "view"], env=env,
                       capture_output=True, text=True)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "xvfb-run" in lines[0] and says in lines[0] and "Traceback" not in r.stderr
    assert "--frames" in lines[0]  # the headless way is named too


# --- a real window under Xvfb ------------------------------------------------------------------
def test_a_real_window_shows_what_the_headless_one_draws(display, no_display, tmp_path):
    """pyglet's window on an X server and the EGL offscreen window give the same picture."""
    os.environ["DISPLAY"] = display  # no_display cleared it; this test wants the X server
    from snowcover.viewer import Viewer

    scene = demo_scene()
    shots = []
    for headless in (False, True):
        v = Viewer(scene, size=SIZE, ui=False, headless=headless)
        try:
            assert v.headless == headless
            for _ in range(3):
                shot = v.frame(screenshot=True)
            shots.append(shot.astype(int))
        finally:
            v.close()
    diff = np.abs(shots[0] - shots[1]).max(axis=-1)
    assert diff.mean() < 0.5 and np.mean(diff > 2) < 0.01


def _xdotool(*args):
    subprocess.run(["xdotool", *args], check=True, capture_output=True, timeout=20)


def _pump(v, frames=5):
    for _ in range(frames):
        v.frame()
        time.sleep(0.05)


def test_input_through_the_window_system_moves_the_camera_and_resizes(display, no_display):
    """Mouse, keys and a resize sent to the X server (xdotool) reach the viewer through pyglet."""
    if not shutil.which("xdotool"):
        pytest.skip(NO_XDOTOOL)
    os.environ["DISPLAY"] = display
    from snowcover.viewer import Viewer

    v = Viewer(table_scene(), size=SIZE, ui=False)
    try:
        _pump(v)
        wid = str(v.window._window._window)  # pyglet's xlib window: its X window id
        home = v.camera.eye
        _xdotool("mousemove", "--window", wid, "80", "60")
        _pump(v, 2)
        _xdotool("mousedown", "1")
        for x in range(85, 130, 5):
            _xdotool("mousemove", "--window", wid, str(x), "60")
            _pump(v, 1)
        _xdotool("mouseup", "1")
        _pump(v)
        assert v.camera.eye != pytest.approx(home)
        _xdotool("windowfocus", "--sync", wid)  # keys go to the focused window (no window manager)
        _xdotool("key", "3")
        _pump(v)
        assert v.mode == 2
        _xdotool("windowsize", wid, "200", "100")
        _pump(v, 10)
        assert v.renderer.size == tuple(v.window.buffer_size) == (200, 100)
    finally:
        v.close()


def test_a_resized_window_fits_the_panel_again(display, no_display):
    """Larger window, larger font and panel: both follow a resize sent through X."""
    if not shutil.which("xdotool"):
        pytest.skip(NO_XDOTOOL)
    os.environ["DISPLAY"] = display
    from snowcover.viewer import Viewer

    v = Viewer(table_scene(), size=(640, 480), ui=True)
    try:
        _pump(v)
        font, width = v.panel.font_px, v.panel.rect[2]
        _xdotool("windowsize", str(v.window._window._window), "1280", "800")
        _pump(v, 10)
        assert tuple(v.window.size) == (1280, 800)
        assert v.panel.font_px > font and v.panel.rect[2] > width
        assert v.panel.rect[3] > 0.9 * 800  # down the window again
    finally:
        v.close()


def _scene_file(scene, folder: Path) -> str:
    import trimesh

    path = folder / "scene.ply"
    trimesh.util.concatenate([trimesh.Trimesh(m.positions, m.faces, process=False) for m in scene.meshes]).export(path)
    return str(path)
