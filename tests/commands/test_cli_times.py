"""What the commands say when they are done: every command its two times (the work itself
and "in all"), a snowfall's simulation timed apart from the drawing, the --aov folder named
in the wrote line; and the defaults said out loud: animate says it makes a turntable, a bad
--frames is named."""

from __future__ import annotations

import re
import time

import pytest

from helpers import CLI_SIZE as SIZE, assert_user_error, run

#: A simulation step made this much slower, seconds, so the test knows where it went.
SLOW_STEP_S = 0.75
#: A 1 h snowfall in 4 steps of 0.25 h.
TIMELINE = "duration_h = 1.0\nrate_m_per_h = 0.05\ncover_h = 0.5\nstep_h = 0.25\n"
STEPS = 4


def _seconds(out: str, what: str) -> float:
    """The number before ``what`` in a command's line: '0.12 s to draw' -> 0.12."""
    found = re.search(r"([0-9.]+) s " + re.escape(what), out)
    assert found, (what, out)
    return float(found.group(1))


@pytest.fixture
def timeline(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text(TIMELINE)
    return path


@pytest.mark.gl
def test_a_timeline_render_times_the_snowfall_apart_from_the_drawing(capsys, tmp_path, timeline, monkeypatch,
                                                                     box_glb):
    from snowcover.snowfall.fall import Snowfall

    plain = Snowfall.run

    def slow_run(self, *args, **kwargs):  # every step of the snowfall costs SLOW_STEP_S more
        before = self.steps_taken
        out = plain(self, *args, **kwargs)
        time.sleep(SLOW_STEP_S * (self.steps_taken - before))
        return out

    monkeypatch.setattr(Snowfall, "run", slow_run)
    for command in (["demo", "-o", tmp_path / "r.png", *SIZE], ["export", box_glb, "-o", tmp_path / "e.ply"]):
        rc, out, err = run(capsys, *command, "--timeline", timeline)
        assert rc == 0, err
        simulated = _seconds(out, f"to simulate the snowfall ({STEPS} steps)")
        work = _seconds(out, "to draw on" if command[0] == "demo" else "to load and export")
        assert simulated >= SLOW_STEP_S * STEPS > work  # the sleep is the simulation's, not the drawing's
        assert simulated + work <= _seconds(out, "in all")


@pytest.mark.gl
def test_without_a_timeline_no_simulation_is_mentioned(capsys, tmp_path):
    rc, out, err = run(capsys, "demo", "-o", tmp_path / "r.png", *SIZE)
    assert rc == 0 and "simulate" not in out and _seconds(out, "to draw on") <= _seconds(out, "in all")


@pytest.mark.gl
def test_validate_prints_its_two_times(capsys, tmp_path, timeline):
    pytest.importorskip("embreex")
    rc, out, err = run(capsys, "validate", *SIZE, "--rays", "4")
    assert rc == 0, err
    last = out.splitlines()[-1]
    assert _seconds(last, "to draw and cast the rays on") <= _seconds(last, "in all")
    rc, out, err = run(capsys, "validate", *SIZE, "--rays", "4", "--timeline", timeline)
    assert rc == 0 and f"to simulate the snowfall ({STEPS} steps)" in out.splitlines()[-1], err


@pytest.mark.gl
def test_bench_and_animate_print_their_two_times(capsys, tmp_path):
    rc, out, err = run(capsys, "bench", "--sizes", "32x32", "--frames", "1", "--rounds", "1", "--variants", "full")
    assert rc == 0, err
    assert _seconds(out, "to benchmark") <= _seconds(out, "in all")
    rc, out, err = run(capsys, "animate", "-o", tmp_path / "a", "--turntable", "--frames", "2", *SIZE)
    assert rc == 0, err
    assert _seconds(out, "to make them") <= _seconds(out, "in all")


@pytest.mark.gl
def test_view_without_a_screenshot_says_what_it_drew(capsys, monkeypatch):
    pytest.importorskip("moderngl_window")
    monkeypatch.delenv("DISPLAY", raising=False)
    rc, out, err = run(capsys, "view", "--frames", "2", "--headless", "--size", "96x64")
    assert rc == 0, err
    assert out.startswith("drew 2 frames offscreen on ") and "ms the last frame" in out and " s in all" in out


@pytest.mark.gl
def test_the_wrote_line_names_the_aov_folder(capsys, tmp_path):
    aov = tmp_path / "layers"
    rc, out, err = run(capsys, "demo", "-o", tmp_path / "r.png", "--aov", aov, *SIZE)
    assert rc == 0, err
    assert out.startswith(f"wrote {tmp_path / 'r.png'} and the intermediates into {aov} (")
    frames = tmp_path / "frames_aov"
    rc, out, err = run(capsys, "animate", "-o", tmp_path / "a.gif", "--turntable", "--frames", "2", "--aov", frames,
                       *SIZE)
    assert rc == 0, err
    assert f"and each frame's intermediates into {frames}/frame_NNNNN" in out


# --- the defaults, said ----------------------------------------------------------------------------
@pytest.mark.gl
def test_animate_says_it_makes_a_turntable(capsys, tmp_path, timeline):
    rc, out, err = run(capsys, "animate", "-o", tmp_path / "a", "--frames", "2", *SIZE)
    assert rc == 0
    line, = err.splitlines()
    assert "neither --timeline nor --turntable" in line and "making a turntable" in line
    assert "a turntable of the snow as it lies" in out
    for asked in (["--turntable"], ["--timeline", timeline]):  # asked for: nothing to say
        rc, out, err = run(capsys, "animate", "-o", tmp_path / f"b{len(asked)}", "--frames", "2", *asked, *SIZE)
        assert rc == 0 and err == ""


@pytest.mark.parametrize("argv, named", [
    (["animate", "-o", "{tmp}/a.gif", "--frames", "-3"], "--frames must be in [1, 100,000], not -3"),
    (["animate", "-o", "{tmp}/a.gif", "--fps", "0"], "--fps must be in [1, 240], not 0"),
    (["bench", "--frames", "-3"], "--frames must be at least 1, not -3"),
    (["validate", "--rays", "0"], "--rays must be at least 1, not 0"),
])
def test_a_bad_count_is_named(capsys, tmp_path, argv, named):
    argv = [a.format(tmp=tmp_path) for a in argv]
    rc, _, err = run(capsys, *argv)
    assert_user_error(rc, err, tmp_path / "a.gif", named)
