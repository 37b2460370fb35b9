"""Cameras frame what the image shows; the library's conveniences behave as documented.
(A renderer's release, pick and resize: test_lifecycle.py.)"""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from snowcover import Camera, Mesh, Scene, SnowParams
from snowcover.demo import table_scene


def _ndc(camera: Camera, aspect: float, points: np.ndarray) -> np.ndarray:
    clip = np.c_[points, np.ones(len(points))] @ (camera.projection(aspect) @ camera.view()).T
    return clip[:, :2] / clip[:, 3:4]


@pytest.mark.parametrize("aspect", [0.5, 1.0, 1.5, 2.5])
@pytest.mark.parametrize("azimuth, elevation", [(35, 25), (0, 60), (120, 10)])
def test_orbit_frames_tightly_and_centres_what_is_seen(aspect, azimuth, elevation):
    scene = table_scene()
    cam = Camera.orbit(scene, azimuth, elevation, aspect=aspect)
    xy = _ndc(cam, aspect, scene.all_positions().astype(np.float64))
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    assert np.all(lo >= -1.0) and np.all(hi <= 1.0)  # nothing cropped
    np.testing.assert_allclose((lo + hi) / 2.0, 0.0, atol=1e-6)  # centred on both axes
    assert np.max(hi) == pytest.approx(1.0 / 1.05, abs=1e-6)  # one axis touches, with the margin


def test_an_orbit_without_aspect_is_framed_for_the_image_it_is_drawn_in(session_renderer):
    """A portrait renderer does not crop a camera made without knowing its size."""
    scene = table_scene()
    r = session_renderer
    cam = Camera.orbit(scene, elevation=20)
    for size in ((60, 160), (160, 60)):
        r.resize(size)
        f = r.render(scene, cam, SnowParams(displacement="off"))
        cols, rows = np.flatnonzero(f.mask.any(axis=0)), np.flatnonzero(f.mask.any(axis=1))
        assert cols[0] > 0 and cols[-1] < size[0] - 1 and rows[0] > 0 and rows[-1] < size[1] - 1
        margin_x, margin_y = (cols[0], size[0] - 1 - cols[-1]), (rows[0], size[1] - 1 - rows[-1])
        assert abs(margin_x[0] - margin_x[1]) <= 2 and abs(margin_y[0] - margin_y[1]) <= 2


def test_a_hand_made_camera_sees_a_scene_of_any_size(session_renderer):
    """A 10 km ground seen from 4.6 km: the clip planes follow the scene when not given."""
    ground = Mesh([[-5000, 0, -5000], [5000, 0, -5000], [5000, 0, 5000], [-5000, 0, 5000]],
                  [[0, 2, 1], [0, 3, 2]])
    scene = Scene([ground])
    r = session_renderer
    r.resize((64, 48))
    cam = Camera(eye=(0.0, 3000.0, 3500.0), target=(0.0, 0.0, 0.0))
    f = r.render(scene, cam, SnowParams(displacement="off"))
    assert f.mask.mean() > 0.5
    fixed = Camera(eye=(0.0, 3000.0, 3500.0), target=(0.0, 0.0, 0.0), near=0.1, far=1000.0)
    with pytest.warns(UserWarning, match=r"draw nothing: its far plane \(1000\) is nearer than all of the scene"):
        blank = r.render(scene, fixed, SnowParams(displacement="off"))
    assert not blank.mask.any()  # as asked: too short, and said


def test_an_orbit_stays_framed_on_the_scene_it_was_made_for(session_renderer):
    """An orbit of the table alone, drawn with the whole scene, frames the table (as the
    same orbit made for the renderer's aspect does), not the ground around it."""
    whole = table_scene()
    table = Scene([whole.meshes[1]])
    r = session_renderer
    r.resize((120, 80))
    params = SnowParams(displacement="off")
    unsized = r.render(whole, Camera.orbit(table), params)
    sized = r.render(whole, Camera.orbit(table, aspect=1.5), params)
    np.testing.assert_array_equal(unsized.image(), sized.image())
    assert not np.array_equal(unsized.image(), r.render(whole, Camera.orbit(whole), params).image())


def test_a_changed_orbit_is_drawn_as_changed(session_renderer):
    """replace(orbit, eye=...) moves the camera: it is no longer framed again as an orbit."""
    from dataclasses import replace

    scene = table_scene()
    r = session_renderer
    r.resize((80, 60))
    cam = Camera.orbit(scene)
    above = replace(cam, eye=(0.0, 20.0, 0.01))
    params = SnowParams(displacement="off")
    depth = lambda f: float(np.median(f.depth[np.isfinite(f.depth)]))
    assert depth(r.render(scene, above, params)) > 1.5 * depth(r.render(scene, cam, params))


def test_frame_save_writes_what_image_gives(session_renderer, tmp_path):
    r = session_renderer
    r.resize((64, 48))
    f = r.render(table_scene())
    path = f.save(tmp_path / "f.png", aovs=tmp_path / "aov")
    assert path == tmp_path / "f.png"
    np.testing.assert_array_equal(np.asarray(Image.open(path)), f.image())
    assert (tmp_path / "aov" / "snow.npy").is_file()
    assert "Frame 64x48" in repr(f) and len(repr(f)) < 120
