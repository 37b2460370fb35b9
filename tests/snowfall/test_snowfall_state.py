"""A saved snowfall keeps what it was made with (issue 26 item 1): its params, the geometry
of its scene and the timeline's keys; ``Snowfall.load`` goes on with them, or refuses in
one line naming what differs. (The street scene is conftest.py's; save/load of the epochs
themselves, test_snowfall.py.)"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import make_timeline
from snowcover import Camera, Mesh, Scene, SnowParams
from snowcover.demo import table_scene
from snowcover.errors import InputError, SnowcoverWarning
from snowcover.geometry.refine import subdivide
from snowcover.snowfall.fall import Snowfall

#: The issue's run: a finer occlusion map than the default (texels per side).
ISSUE_MAP_SIZE = 1024
#: Where the run is stopped and saved, hours: on the step grid, in the middle of the box's slide.
HALF_H, END_H = 1.04, 2.0
#: A snow direction whose unit vector changes in its last bit when it is normalised again.
UNSTABLE_DIRECTION = (-0.52, -0.59, -0.26)


@pytest.fixture(scope="module")
def small():
    """A cheap snowfall to check refusals on: the tables, four steps of 0.5 h."""
    return subdivide(table_scene(), 0.5), make_timeline(step_h=0.5)


def _saved(small, path, params, until_h=1.0, renderer=None):
    scene, tl = small
    fall = Snowfall(scene, tl, params)
    fall.run(renderer, until_h)
    return fall.save(path)


def test_a_state_resumed_without_params_gives_the_uninterrupted_runs_pixels(r, street, tmp_path):
    """As docs/time.md shows it, load(path, scene, timeline): the issue saw 174 pixels differ,
    by up to 1.0 of snow, as it went on with the default map_size."""
    scene, tl = street
    params = SnowParams(map_size=ISSUE_MAP_SIZE)
    whole = Snowfall(scene, tl, params)
    whole.run(r, END_H)
    half = Snowfall(scene, tl, params)
    half.run(r, HALF_H)
    again = Snowfall.load(half.save(tmp_path / "state.npz"), scene, tl)
    assert again.params == params
    again.run(r, END_H)
    for a, b in zip(whole.exposure_time(), again.exposure_time()):
        np.testing.assert_array_equal(a, b)
    cam = Camera.orbit(scene, elevation=50)
    frames = [r.render(scene, cam, params, instant=f.instant()) for f in (whole, again)]
    assert int((frames[0].snow != frames[1].snow).sum()) == 0
    assert frames[0].image().tobytes() == frames[1].image().tobytes()


def test_params_that_differ_are_refused_in_one_line_naming_them(r, small, tmp_path):
    path = _saved(small, tmp_path / "state.npz", SnowParams(map_size=ISSUE_MAP_SIZE, seed=5), renderer=r)
    scene, tl = small
    with pytest.raises(InputError) as e:
        Snowfall.load(path, scene, tl, SnowParams(seed=5))
    message = str(e.value)
    assert message.startswith(str(path)) and "\n" not in message
    assert f"map_size {ISSUE_MAP_SIZE} there, {SnowParams().map_size} here" in message
    assert "seed" not in message  # only the fields that differ
    # the same params, passed again, are welcome
    assert Snowfall.load(path, scene, tl, SnowParams(map_size=ISSUE_MAP_SIZE, seed=5)).t == 1.0


def test_the_saved_params_come_back_bit_for_bit(r, small, tmp_path):
    """Vectors included: normalising a unit vector again can move its last bit (this
    direction's does; a third of random ones do), which would change the snow's direction."""
    params = SnowParams(direction=UNSTABLE_DIRECTION, light_direction=(-0.7, 0.45, 0.13), map_size=512,
                        exposure_noise=0.25)
    assert SnowParams().replace(**params.to_dict()).direction != params.direction  # the case is real
    path = _saved(small, tmp_path / "state.npz", params, renderer=r)
    loaded = Snowfall.load(path, *small)
    assert loaded.params == params and loaded.params.to_dict() == params.to_dict()


def test_another_timeline_is_refused_naming_its_keys_and_its_camera_may_differ(r, small, tmp_path):
    path = _saved(small, tmp_path / "state.npz", SnowParams(map_size=512), renderer=r)
    scene, _ = small
    windy = make_timeline(step_h=0.25, wind={"keys": [{"t_h": 0.0, "direction": [0.2, -1.0, 0.0]}]})
    with pytest.raises(InputError, match=r"another timeline than <timeline>: its step_h, wind differ$"):
        Snowfall.load(path, scene, windy)
    moving = make_timeline(step_h=0.5, move=[{"mesh": scene.meshes[1].name, "keys": [
        {"t_h": 0.0, "translate": [0, 0, 0]}, {"t_h": 2.0, "translate": [1, 0, 0]}]}])
    with pytest.raises(InputError, match=r"its move differs$"):
        Snowfall.load(path, scene, moving)
    filmed = make_timeline(step_h=0.5, camera={"keys": [{"t_h": 0.0, "azimuth": 90.0}]})
    assert Snowfall.load(path, scene, filmed).t == 1.0  # the camera only films the snow


def test_other_geometry_with_the_same_mesh_names_is_refused_naming_the_mesh(r, small, tmp_path):
    path = _saved(small, tmp_path / "state.npz", SnowParams(map_size=512), renderer=r)
    scene, tl = small
    moved = [Mesh(m.positions + np.float32([0.0, 0.25, 0.0]) if i == 1 else m.positions, m.faces, name=m.name)
             for i, m in enumerate(scene.meshes)]
    other = Scene(moved, source="<moved tables>")
    with pytest.raises(InputError, match=rf"other geometry than that of <moved tables> \(mesh "
                                         rf"{scene.meshes[1].name!r}\)"):
        Snowfall.load(path, other, tl)


def test_a_state_of_the_previous_release_loads_with_a_warning_that_its_params_are_the_defaults(
        r, small, tmp_path):
    """A version 1 file (the epochs and the mesh names alone) is still read: its params
    cannot be known, and the warning says so."""
    scene, tl = small
    # (kept per vertex of the mesh as given, as every state was before creases and the
    # adaptive surface)
    path = _saved(small, tmp_path / "state.npz", SnowParams(map_size=512, crease_deg=180.0, surface="given"),
                  renderer=r)
    with np.load(path) as data:
        old = {k: data[k] for k in data.files if k not in ("geometry", "timeline", "params")}
    old["version"] = np.array(1)
    np.savez(tmp_path / "old.npz", **old)
    with pytest.warns(SnowcoverWarning, match=r"old\.npz: an older snowfall state.*the default SnowParams\(\) "
                                              r"on the mesh as given"):
        fall = Snowfall.load(tmp_path / "old.npz", scene, tl)
    assert fall.params == SnowParams(crease_deg=180.0, surface="given") and fall.t == 1.0
    np.testing.assert_array_equal(fall.closed[0], old["closed_0"])
