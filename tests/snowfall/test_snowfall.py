"""Snow in time: a snowfall's state, its step, moving meshes that keep their snow, output.
(The street scene is conftest.py's; a bad timeline, test_bad_inputs_cli.py.)"""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from PIL import Image

from helpers import RATE, TAU, make_timeline as _timeline, quiet_toml as _quiet_toml, street_files as _street_files
from snowcover import Camera, Renderer, SnowParams
from snowcover.cli import main
from snowcover.demo import table_scene
from snowcover.geometry.refine import subdivide
from snowcover.snowfall.fall import Snowfall
from snowcover.snowfall.timeline import Timeline


SIZE = (160, 120)


#: The paper's terms without their noise, so exposures are exact and comparisons sharp.
QUIET = partial(SnowParams, inclination_noise=0.0, exposure_noise=0.0, displacement="off")


@pytest.fixture(scope="module")
def r():
    renderer = Renderer(SIZE)
    yield renderer
    renderer.release()


# --- a static scene is the paper's frame, scaled in time ------------------------------------------
@pytest.mark.parametrize("steps", [1, 100])
def test_a_static_scene_gathers_r_t_fp(r, steps):
    scene = subdivide(table_scene(), 0.5)
    tl = _timeline(step_h=2.0 / steps)
    fall = Snowfall(scene, tl, SnowParams())
    fall.run(r, 2.0)
    assert fall.steps_taken == steps
    now = r.engine.vertex_snow(scene, SnowParams())
    for d, vs in zip(fall.depth(), now):
        np.testing.assert_allclose(d, RATE * 2.0 * vs.snow.astype(np.float64), rtol=1e-12, atol=1e-15)
    assert max(float(d.max()) for d in fall.depth()) > 0.05


@pytest.mark.parametrize("shading", ["deferred", "forward"])
@pytest.mark.parametrize("displacement", ["off", "method1"])
def test_at_tau_a_static_frame_is_the_papers_frame(r, shading, displacement):
    """c = clamp(A / τ) = f_p at T = τ, pixel for pixel; with method 1 and thickness r τ the
    displaced picture too."""
    scene = subdivide(table_scene(), 0.25)
    params = SnowParams(shading=shading, displacement=displacement, thickness=RATE * TAU)
    fall = Snowfall(scene, Timeline.from_dict({"duration_h": TAU, "rate_m_per_h": RATE, "cover_h": TAU,
                                               "step_h": TAU / 7}), params)
    fall.run(r, TAU)
    cam = Camera.orbit(scene, elevation=35, azimuth=20)
    paper, snowfall = r.render(scene, cam, params), r.render(scene, cam, params, instant=fall.instant())
    np.testing.assert_array_equal(snowfall.snow, paper.snow)
    np.testing.assert_array_equal(snowfall.color, paper.color)
    np.testing.assert_array_equal(snowfall.thickness, paper.thickness)
    on = paper.mask
    np.testing.assert_allclose(snowfall.exposure_time[on], TAU * paper.snow[on], rtol=1e-6, atol=1e-7)
    assert paper.snow[on].mean() > 0.3
    if displacement == "off":  # later, the partly exposed rim fills in: coverage only grows
        fall.run(r, 2 * TAU)
        later = r.render(scene, cam, params, instant=fall.instant())
        assert np.all(later.snow[on] >= paper.snow[on] - 1e-6)
        rim = on & (paper.snow > 0.05) & (paper.snow < 0.9)
        assert rim.sum() > 20
        np.testing.assert_allclose(later.snow[rim], np.minimum(2 * paper.snow[rim], 1.0), atol=1e-5)


# --- moving parts keep their snow -------------------------------------------------------------
def test_a_box_that_moves_under_a_roof_keeps_its_snow_and_leaves_a_patch(r, street):
    scene, tl = street
    fall = Snowfall(scene, tl, QUIET())
    fall.run(r, 1.0)
    a_open = [a.copy() for a in fall.exposure_time()]
    box, ground = fall.surface.meshes[1], fall.surface.meshes[0]  # (the state is per vertex of them)
    top = box.normals_for_snow[:, 1] > 0.99
    np.testing.assert_allclose(a_open[1][top], 1.0, rtol=1e-9)  # an hour of full exposure
    fall.run(r, 1.1)
    slid = fall.exposure_time()[1][top].copy()
    fall.run(r, 2.0)
    end = fall.exposure_time()
    # under the roof: its depth kept (within 1 %), and no new snow
    np.testing.assert_allclose(end[1][top], slid, rtol=0, atol=1e-12)
    assert np.all(np.abs(end[1][top] - 1.0) < 0.1)  # (the slide itself, 0.1 h, adds at most that)
    depth = [RATE * a for a in end]
    np.testing.assert_allclose(depth[1][top], RATE * 1.0, rtol=0.1)
    # the ground: where the box stood, snow from t_leave on only; the open ground all along
    p = ground.positions
    stood = (np.abs(p[:, 0] + 3) < 0.35) & (np.abs(p[:, 2]) < 0.35)
    open_ = (np.abs(p[:, 0] + 5) < 0.6) & (np.abs(p[:, 2]) < 2.0)
    assert stood.sum() > 4 and open_.sum() > 10
    np.testing.assert_allclose(end[0][open_], 2.0, rtol=1e-9)  # r T f_p, f_p = 1
    assert np.all((end[0][stood] >= 2.0 - 1.1 - 1e-9) & (end[0][stood] <= 2.0 - 1.0 + 1e-9))
    # what the renderer shows: a snowy box under the roof, the patch where it stood
    cam = Camera((3.0, 1.6, 6.0), (3.0, 1.0, 0.0), 40.0)  # under the roof's eave
    f = r.render(scene, cam, QUIET(), instant=fall.instant())
    box_top = f.mask & (f.instance == 1) & (f.normal[..., 1] > 0.9)
    assert box_top.sum() > 20 and f.snow[box_top].min() > 0.99  # A >= τ: full cover
    np.testing.assert_allclose(f.position[box_top][:, 0].mean(), 3.0, atol=0.3)  # it is under the roof


def test_a_box_under_the_roof_keeps_the_depth_it_carried_in(r, street):
    """With the support limit on (the default), the box's snow stays r x 1 h deep under the
    roof, in the thickness AOV and the instant's recorded limits."""
    scene, tl = street
    params = SnowParams(inclination_noise=0.0, exposure_noise=0.0)
    fall = Snowfall(scene, tl, params)
    fall.run(r, 2.0)
    instant = fall.instant()
    top = fall.surface.meshes[1].normals_for_snow[:, 1] > 0.99
    assert np.all(instant.depth_limit[1][top] >= RATE * 0.9)
    cam = Camera((3.0, 1.6, 6.0), (3.0, 1.0, 0.0), 40.0)
    f = r.render(scene, cam, params, instant=instant)
    # the top by where it is (y = 1 m and up): the box's 8 averaged corner normals shade its top
    # as a dome, but its snow takes the face's inclination, to the rim
    box_top = f.mask & (f.instance == 1) & (f.position[..., 1] > 0.98)
    assert box_top.sum() > 100
    np.testing.assert_allclose(np.median(f.thickness[box_top]), RATE * 1.0, rtol=0.1)


def test_halving_the_step_moves_a_by_less_than_the_stated_bound(r, street):
    scene, tl = street
    runs = {}
    for dt in (0.04, 0.02):
        fall = Snowfall(scene, tl, QUIET())
        fall.run(r, 2.0, step_h=dt)
        runs[dt] = fall
    coarse, fine = runs[0.04], runs[0.02]
    moved = 0
    # |A_dt - A_dt/2| <= dt V + dt/2 V, V the variation of f_p (as the finer or the coarser
    # run saw it: a shadow that passes a vertex between two step ends goes unseen by that run)
    for a, b, vc, vf in zip(coarse.exposure_time(), fine.exposure_time(), coarse.variation, fine.variation):
        diff = np.abs(a - b)
        assert np.all(diff <= 1.5 * 0.04 * np.maximum(vc, vf) + 1e-12)
        moved += int((diff > 1e-9).sum())
    assert moved > 10  # the box's passage really changed something


@pytest.mark.gl
def test_the_same_timeline_and_seed_give_the_same_bytes(street):
    scene, tl = street
    images = []
    for _ in range(2):
        with Renderer(SIZE) as fresh:
            fall = Snowfall(scene, tl, SnowParams(seed=3))
            fall.run(fresh, 1.5)
            images.append(fresh.image(scene, Camera.orbit(scene), SnowParams(seed=3), instant=fall.instant()))
    assert images[0].tobytes() == images[1].tobytes()


def test_a_state_saved_and_loaded_runs_on_as_if_never_stopped(r, street, tmp_path):
    scene, tl = street
    whole = Snowfall(scene, tl, QUIET())
    whole.run(r, 2.0)
    half = Snowfall(scene, tl, QUIET())
    half.run(r, 1.04)  # on the step grid, mid-slide
    path = half.save(tmp_path / "state.npz")
    again = Snowfall.load(path, scene, tl, QUIET())
    again.run(r, 2.0)
    for a, b in zip(whole.exposure_time(), again.exposure_time()):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(Exception, match="other meshes"):
        Snowfall.load(path, table_scene(), Timeline.from_dict({"duration_h": 1, "rate_m_per_h": 1, "cover_h": 1}))


# --- the timeline --------------------------------------------------------------------------------
def test_keys_are_linear_and_held(street):
    scene, tl = street
    box = scene.meshes[1]
    centre = box.bounds.mean(axis=0)
    for t, x in ((0.0, 0.0), (0.5, 0.0), (1.05, 3.0), (1.1, 6.0), (2.0, 6.0)):
        m = tl.transforms(scene, t)[1]
        np.testing.assert_allclose(m[:3, :3] @ centre + m[:3, 3] - centre, [x, 0, 0], atol=1e-12)
    assert tl.transforms(scene, 1.0)[0] is None  # the ground does not move
    wind = Timeline.from_dict({"duration_h": 2, "rate_m_per_h": 1, "cover_h": 1,
                               "wind": [{"keys": [{"t_h": 0, "direction": [0, -1, 0]},
                                                  {"t_h": 2, "direction": [1, -1, 0]}]}]})
    d = np.array(wind.direction(1.0, (0, -1, 0)))
    np.testing.assert_allclose(d, np.array([0.5, -1, 0]) / np.linalg.norm([0.5, -1, 0]))


# --- out: a still, an animation, the viewer (the export: test_export.py) -------------------------
@pytest.mark.gl
def test_render_at_an_instant_writes_coverage_depth_and_exposure_time(street, tmp_path, capsys):
    scene, tl = street
    src, timeline = _street_files(scene, tl, tmp_path)
    aov = tmp_path / "aov"
    assert main(["render", str(src), "--timeline", str(timeline), "--at", "1.5", "-o", str(tmp_path / "s.png"),
                 "--size", "96x64", "--aov", str(aov), "--params", _quiet_toml(tmp_path)]) == 0
    snow, hours = np.load(aov / "snow.npy"), np.load(aov / "exposure_time.npy")
    covered = snow > 0
    np.testing.assert_allclose(snow[covered], np.clip(hours[covered] / TAU, 0, 1), atol=1e-5)
    assert hours.max() == pytest.approx(1.5, abs=1e-3)  # open ground: 1.5 h of full exposure
    # with the noise on, where this moment's f_p differs from its vertices' (the rims of the
    # moving box's shadow), A stays within [0, T] all the same
    noisy = tmp_path / "noisy"
    assert main(["render", str(src), "--timeline", str(timeline), "--at", "1.5", "-o", str(tmp_path / "n.png"),
                 "--size", "192x128", "--aov", str(noisy)]) == 0
    hours = np.load(noisy / "exposure_time.npy")
    assert hours.min() >= 0.0 and hours.max() <= 1.5 + 1e-4
    assert main(["render", str(src), "--timeline", str(timeline), "--at", "3", "-o", str(tmp_path / "x.png")]) == 2
    assert "--at 3 is outside" in capsys.readouterr().err


@pytest.mark.gl
def test_animate_writes_aovs_into_a_new_folder_at_the_rate_asked(tmp_path, capsys):
    t = tmp_path / "t.toml"
    t.write_text("duration_h = 1.0\nrate_m_per_h = 0.05\ncover_h = 0.5\nstep_h = 0.1\n")
    out, aov = tmp_path / "a.gif", tmp_path / "aovs"
    assert main(["animate", "-o", str(out), "--timeline", str(t), "--frames", "3", "--fps", "5",
                 "--size", "48x32", "--aov", str(aov)]) == 0
    assert sorted(p.name for p in aov.iterdir()) == ["frame_00000", "frame_00001", "frame_00002"]
    assert (aov / "frame_00002" / "exposure_time.npy").is_file()
    with Image.open(out) as gif:
        assert gif.n_frames == 3 and gif.info["duration"] == 200  # 5 frames a second
    # a run refused up front makes no folder
    bad = tmp_path / "bad.gif"
    assert main(["animate", "-o", str(bad), "--timeline", str(tmp_path / "missing.toml"), "--aov",
                 str(tmp_path / "aovs2")]) == 2
    assert not (tmp_path / "aovs2").exists() and not bad.exists()


@pytest.mark.gl
@pytest.mark.parametrize("name", ["a.mp4", "a.gif", "frames"])
def test_animate_writes_every_frame(tmp_path, name, capsys):
    import imageio.v3 as iio

    t = tmp_path / "t.toml"
    t.write_text("duration_h = 1.0\nrate_m_per_h = 0.05\ncover_h = 0.5\nstep_h = 0.1\n")
    out = tmp_path / name
    assert main(["animate", "-o", str(out), "--timeline", str(t), "--frames", "5", "--size", "64x48"]) == 0
    assert "wrote" in capsys.readouterr().out
    if name == "frames":
        frames = [np.asarray(Image.open(p)) for p in sorted(out.iterdir())]
    else:
        frames = list(iio.imiter(out))
    assert len(frames) == 5 and frames[0].shape[:2] == (48, 64)
    # the snow builds up: the first frame (0 h) is bare, the last white
    bright = [np.asarray(f, dtype=float)[..., :3].mean() for f in frames]
    assert bright[-1] > bright[0] + 20
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.gl
def test_a_turntable_spins_round_a_static_scene(tmp_path):
    out = tmp_path / "frames"
    assert main(["animate", "-o", str(out), "--turntable", "--frames", "4", "--size", "64x48"]) == 0
    frames = [np.asarray(Image.open(p)).astype(int) for p in sorted(out.iterdir())]
    assert len({f.tobytes() for f in frames}) == 4


@pytest.mark.gl
def test_the_viewer_has_a_time_slider_and_plays(tmp_path, monkeypatch, street):
    monkeypatch.delenv("DISPLAY", raising=False)
    from snowcover.viewer import Viewer

    scene, tl = street
    v = Viewer(scene, QUIET(), size=SIZE, ui=False, headless=True, timeline=tl, at=0.1)
    try:
        early = v.frame(screenshot=True).astype(int)
        v.set_time(2.0)
        late = v.frame(screenshot=True).astype(int)
        assert late.mean() > early.mean() + 5  # more snow
        v.set_time(0.0)  # back in time: the snow falls again
        v.frame()
        assert v.fall.t == 0.0
        v.playing = True
        v.frame()
        v.frame()
        assert v.time_h > 0.0
        v.set_rate(RATE * 2)
        assert v.timeline.rate_m_per_h == RATE * 2
        v.playing = False
        v.mode = 5  # the occlusion map shown, and a brush that reads its projection
        v.frame()
        made = dict(v.renderer.stats)
        v.frame()
        v.brush_radius_world()
        # the same instant again: no map nor per-vertex snow made for another pose or wind
        assert v.renderer.stats["sky"] == made["sky"] and v.renderer.stats["vertex_snow"] == made["vertex_snow"]
    finally:
        v.close()


def test_the_occlusion_map_is_made_again_only_when_something_moves_and_only_where(r, street):
    """Made again only for the steps in which the box moves (the wind holds); and each map
    made by restoring only where the box was and drawing it where it is now equals the map
    drawn whole, to one depth step."""
    from snowcover.passes.sky import render_sky_map

    scene, tl = street
    # (on the surface as given: an adaptive one is refined first against the maps of the
    # moments that shape the snow, test_adapt.py)
    fall = Snowfall(scene, tl, QUIET(surface="given"))
    before = r.stats["sky"]
    fall.run(r, 1.0)
    still = r.stats["sky"] - before
    fall.run(r, 1.1)
    sliding = r.stats["sky"] - before - still
    fall.run(r, 2.0)
    assert still == 1 and sliding == 5 and r.stats["sky"] - before == 1 + 5  # parked: no new map
    for t in (1.02, 1.05, 1.08):
        pose, direction = fall.posed(t)
        made = r.engine.sky_map(scene, QUIET(), pose).read()
        whole = render_sky_map(r.kit, r.engine.gpu_scene(scene, pose), direction, QUIET().map_size,
                               fit_points=pose.sky_points)
        assert np.abs(made - whole.read()).max() <= 2.0 ** -24 + 1e-12
        whole.release()
