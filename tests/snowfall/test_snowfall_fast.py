"""A still in time (issue 25, 1b): ``Snowfall.run`` evaluates only the steps in which
something that shapes the snow changed (a mesh's matrix, the wind); the others carry the
epochs on in closed form. Each test runs the same snowfall twice, once through ``run`` and
once a ``step`` at a time, and compares the whole state."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import make_timeline
from snowcover import Renderer, SnowParams
from snowcover.demo import table_scene
from snowcover.geometry.refine import subdivide
from snowcover.snowfall.fall import Snowfall

SIZE = (64, 48)
#: Hours the snow falls in every test here (make_timeline's duration), and the step, hours.
UNTIL_H, STEP_H = 2.0, 0.02
#: A wind that holds straight down for the first hour and turns in the next tenth of an hour.
TURNING = [{"keys": [{"t_h": 0.0, "direction": [0, -1, 0]}, {"t_h": 1.0, "direction": [0, -1, 0]},
                     {"t_h": 1.1, "direction": [0.6, -0.8, 0]}]}]


@pytest.fixture(scope="module")
def r():
    renderer = Renderer(SIZE)
    yield renderer
    renderer.release()


def counted(renderer, monkeypatch) -> list:
    """Record every call of the renderer's per-vertex snow (one a step evaluated)."""
    calls, inner = [], renderer.engine.vertex_snow

    def spy(*args, **kwargs):
        calls.append(kwargs.get("pose"))
        return inner(*args, **kwargs)

    monkeypatch.setattr(renderer.engine, "vertex_snow", spy)
    return calls


def one_by_one(renderer, scene, timeline, params) -> Snowfall:
    """The snowfall stepped by ``step`` alone, on the grid ``run`` uses."""
    fall = Snowfall(scene, timeline, params)
    bounds = timeline.steps(UNTIL_H)
    for a, b in zip(bounds[:-1], bounds[1:]):
        fall.step(renderer, float(b - a))
    return fall


def changes(fall: Snowfall, timeline) -> int:
    """Steps whose end differs from the step before's in a mesh's matrix or the wind (the
    first step always counts), read from the timeline itself."""
    ends = timeline.steps(UNTIL_H)[1:]
    seen, count = None, 0
    for t in ends:
        pose, direction = fall.posed(float(t))
        now = ([None if m is None else np.asarray(m).tolist() for m in pose.transforms], list(direction))
        count += now != seen
        seen = now
    return count


def assert_same_state(fast: Snowfall, slow: Snowfall) -> None:
    assert fast.steps_taken == slow.steps_taken
    assert fast.t == pytest.approx(slow.t, abs=1e-12)
    for a, b in zip(fast.exposure_time(), slow.exposure_time()):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    for name in ("closed", "start", "fp", "variation"):
        for a, b in zip(getattr(fast, name), getattr(slow, name)):
            np.testing.assert_array_equal(a, b, err_msg=name)
    for a, b in zip(fast.limit, slow.limit):
        assert (a is None) == (b is None)
        if a is not None:
            np.testing.assert_array_equal(a, b)
    for a, b in zip(fast.error_bound(), slow.error_bound()):
        np.testing.assert_array_equal(a, b)


def test_a_still_scene_is_evaluated_once_over_a_hundred_steps(r, monkeypatch):
    scene = subdivide(table_scene(), 0.5)
    tl = make_timeline()
    slow = one_by_one(r, scene, tl, SnowParams())
    calls = counted(r, monkeypatch)
    fast = Snowfall(scene, tl, SnowParams())
    fast.run(r, UNTIL_H)
    assert fast.steps_taken == 100
    assert len(calls) == 1
    assert_same_state(fast, slow)
    assert np.concatenate(fast.exposure_time()).max() == pytest.approx(UNTIL_H)  # open ground: all of it


@pytest.mark.parametrize("what", ["a box that moves in the second hour", "a wind that turns in the second hour"])
def test_a_change_in_the_second_hour_gives_the_state_of_stepping_one_by_one(r, street, monkeypatch, what):
    scene, moving = street
    tl = moving if what.startswith("a box") else make_timeline(wind=TURNING)
    slow = one_by_one(r, scene, tl, SnowParams())
    calls = counted(r, monkeypatch)
    fast = Snowfall(scene, tl, SnowParams())
    fast.run(r, UNTIL_H)
    expected = changes(fast, tl)
    assert 1 < expected < fast.steps_taken // 4  # (the test's premise: a few steps change, most hold)
    assert len(calls) == expected
    assert_same_state(fast, slow)
    # the change reached the snow: some vertices began a new epoch in the second hour
    assert max(float(s.max()) for s in fast.start) > 1.0


@pytest.mark.gl
def test_the_per_vertex_pass_runs_as_often_as_the_pose_changes(street, monkeypatch):
    scene, tl = street
    renderer = Renderer(SIZE)
    try:
        before = renderer.stats["vertex_snow"]
        calls = counted(renderer, monkeypatch)
        fall = Snowfall(scene, tl, SnowParams())
        fall.run(renderer, UNTIL_H)
        made = renderer.stats["vertex_snow"] - before
    finally:
        renderer.release()
    assert made == len(calls) == changes(fall, tl)


def test_runs_that_stop_between_steps_give_the_state_of_one_run(r, street):
    """A frame between steps splits one; each run evaluates its first step again."""
    scene, tl = street
    whole = Snowfall(scene, tl, SnowParams())
    whole.run(r, UNTIL_H)
    parts = Snowfall(scene, tl, SnowParams())
    for until in (0.5, 1.05, 1.5, UNTIL_H):
        parts.run(r, until)
    grid = one_by_one(r, scene, tl, SnowParams())
    for a, b, c in zip(whole.exposure_time(), parts.exposure_time(), grid.exposure_time()):
        np.testing.assert_allclose(a, c, rtol=0, atol=1e-12)
    # the split at 1.05 h falls in the move (its f_p taken at 1.05 h, not 1.06 h): both
    # within their first-order bounds of the exact integral, so of each other
    for b, c, eb, ec in zip(parts.exposure_time(), grid.exposure_time(), parts.error_bound(), grid.error_bound()):
        assert np.all(np.abs(b - c) <= eb + ec + 1e-12)
    assert any(not np.array_equal(b, c) for b, c in zip(parts.exposure_time(), grid.exposure_time()))
