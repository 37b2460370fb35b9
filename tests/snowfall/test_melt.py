"""Snow that melts (issue 24): the melt model against its closed forms, keyed snowfall and
weather, the sun map, the state saved mid-melt, and the paper's frame untouched without one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snowcover import Camera, Mesh, Scene, SnowParams
from snowcover.errors import ParamError
from snowcover.snowfall.melt import MeltParams, radiation
from snowcover.geometry.refine import subdivide
from snowcover.snowfall.fall import Snowfall
from snowcover.snowfall.timeline import Timeline
from snowcover.snowfall.weather import WeatherNow, sun_vector

#: The melt of the tests: Pellicciotti et al.'s factors, fresh snow, a light new snow.
TF, SRF, ALBEDO, RHO = 0.05, 0.0094, 0.8, 150.0
AIR_C, SHORTWAVE = 5.0, 500.0
#: A snowfall that stops after an hour: deep enough that nothing melts away in the tests.
SNOW = {"keys": [{"t_h": 0.0, "rate_m_per_h": 0.2}, {"t_h": 1.0, "rate_m_per_h": 0.2},
                 {"t_h": 1.0001, "rate_m_per_h": 0.0}]}


def quad(corners, name):
    return Mesh(np.asarray(corners, float), np.array([[0, 2, 1], [0, 3, 2]]), name=name)


def scene_normal(mesh):
    return mesh.normals[0]


def ground(half=6.0, y=0.0):
    return quad([[-half, y, -half], [half, y, -half], [half, y, half], [-half, y, half]], "ground")


def timeline(weather=None, melt=None, hours=3.0, step=0.25, **extra):
    data = {"duration_h": hours, "cover_h": 0.5, "step_h": step, "snowfall": SNOW, **extra}
    if weather is not None:
        data["weather"] = {"keys": weather if isinstance(weather, list) else [{"t_h": 0.0, **weather}]}
    if melt is not None:
        data["melt"] = melt
    return Timeline.from_dict(data)


def sunny(az=180.0, el=35.0, air=AIR_C, shortwave=SHORTWAVE):
    return {"air_c": air, "shortwave_w_m2": shortwave, "sun_azimuth_deg": az, "sun_elevation_deg": el}


def fallen_depth(fall, k):
    """r A of mesh k: the snow that fell (melt.py's D before what it lost)."""
    return fall.timeline.rate_m_per_h * fall.exposure_time()[k]


# --- the model against its closed forms ------------------------------------------------------------
def test_open_flat_ground_loses_exactly_m_an_hour_turned_to_depth(r):
    scene = subdivide(Scene([ground()], source="flat"), 1.0)
    tl = timeline(sunny(el=30.0), {})
    fall = Snowfall(scene, tl)
    fall.run(r, 3.0)
    m = TF * AIR_C + SRF * (1 - ALBEDO) * SHORTWAVE  # flat ground: G = G_h sin e / sin e
    np.testing.assert_allclose(fall.melt.melted[0], m * 3.0, rtol=1e-12)
    np.testing.assert_allclose(fall.melt.lost[0], m * 3.0 / RHO, rtol=1e-12)
    np.testing.assert_allclose(fall.depth()[0], fallen_depth(fall, 0) - m * 3.0 / RHO, rtol=1e-9)
    assert fall.melt.sun[0].min() == 1.0


def test_a_35_degree_roof_facing_a_35_degree_sun_gets_the_beam_on_it_and_the_other_side_none(r):
    rise = math.tan(math.radians(35.0)) * 2.0
    south = quad([[-3, rise, 0], [3, rise, 0], [3, 0, 2], [-3, 0, 2]], "south")   # faces up and +z, the south
    north = quad([[3, rise, 0], [-3, rise, 0], [-3, 0, -2], [3, 0, -2]], "north")
    assert scene_normal(south)[2] > 0 and scene_normal(north)[2] < 0
    scene = subdivide(Scene([south, north], source="gable"), 1.0)
    fall = Snowfall(scene, timeline(sunny(az=180.0, el=35.0), {}, hours=2.0))
    fall.run(r, 2.0)
    g = SHORTWAVE * math.cos(math.radians(20.0)) / math.sin(math.radians(35.0))  # incidence 55° - 35°
    np.testing.assert_allclose(fall.melt.melted[0], (TF * AIR_C + SRF * (1 - ALBEDO) * g) * 2.0, rtol=1e-6)
    np.testing.assert_allclose(fall.melt.melted[1], TF * AIR_C * 2.0, rtol=1e-6)


def test_ground_in_a_walls_sun_shadow_loses_only_the_temperature_term(r):
    wall = quad([[-3, 0, 0], [3, 0, 0], [3, 2, 0], [-3, 2, 0]], "wall")
    wall = Mesh(wall.positions, wall.faces, name="wall", double_sided=True)
    scene = subdivide(Scene([ground(), wall], source="wall"), 0.5)
    fall = Snowfall(scene, timeline(sunny(az=180.0, el=30.0), {}, hours=2.0))
    fall.run(r, 2.0)
    p = scene.meshes[0].positions
    shadow = 2.0 / math.tan(math.radians(30.0))  # the shadow falls north (-z) of the wall
    inside = (np.abs(p[:, 0]) < 2.0) & (p[:, 2] < -0.6) & (p[:, 2] > -shadow + 0.6)
    open_ = p[:, 2] > 0.6
    assert inside.sum() > 10 and open_.sum() > 10
    melted = fall.melt.melted[0]
    np.testing.assert_allclose(melted[inside], TF * AIR_C * 2.0, rtol=1e-9)
    np.testing.assert_allclose(melted[open_], (TF * AIR_C + SRF * (1 - ALBEDO) * SHORTWAVE) * 2.0, rtol=1e-9)
    assert fall.melt.sun[0][inside].max() == 0.0


def test_at_or_below_the_threshold_nothing_melts_and_the_frame_is_the_unmelted_one(r):
    scene = subdivide(Scene([ground()], source="flat"), 1.0)
    cold = Snowfall(scene, timeline(sunny(air=1.0), {"threshold_c": 1.0}))
    plain = Snowfall(scene, timeline(sunny(air=1.0)))
    for f in (cold, plain):
        f.run(r, 3.0)
    assert float(np.abs(cold.melt.melted[0]).max()) == 0.0
    np.testing.assert_array_equal(cold.depth()[0], plain.depth()[0])
    cam = Camera.orbit(scene, elevation=50)
    a, b = (r.render(scene, cam, SnowParams(), instant=f.instant()) for f in (cold, plain))
    assert a.image().tobytes() == b.image().tobytes()


def test_degree_day_has_no_sun_term_and_its_own_factor():
    m = MeltParams.read({"model": "degree_day"})
    assert m.tf_mm_per_h_c == pytest.approx(4.0 / 24.0)
    np.testing.assert_allclose(m.rate(6.0, np.array([0.0, 900.0])), [1.0, 1.0])
    with pytest.raises(ParamError, match="srf_mm_m2_per_h_w is the etim model"):
        MeltParams.read({"model": "degree_day", "srf_mm_m2_per_h_w": 0.01})


def test_snow_never_goes_below_zero_and_bare_ground_shows_no_snow(r):
    scene = subdivide(Scene([ground()], source="flat"), 1.0)
    fall = Snowfall(scene, timeline(sunny(air=20.0, shortwave=900.0, el=60.0), {}, hours=12.0, step=0.5))
    fall.run(r, 12.0)
    fell = fallen_depth(fall, 0)
    np.testing.assert_allclose(fall.depth()[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(fall.melt.melted[0], fell * RHO, rtol=1e-9)  # all of it, no more
    frame = r.render(scene, Camera.orbit(scene, elevation=50), SnowParams(), instant=fall.instant())
    assert float(frame.snow[frame.mask].max()) < 1e-5  # (float32 rounding of A - lost / r)
    assert float(frame.thickness.max()) < 1e-6


def test_coverage_follows_the_depth_that_lies_where_melt_has_acted(r):
    scene = subdivide(Scene([ground()], source="flat"), 1.0)
    fall = Snowfall(scene, timeline(sunny(air=10.0, shortwave=0.0), {"tf_mm_per_h_c": 0.4}, hours=4.0, step=0.5),
                    SnowParams(exposure_noise=0.0, inclination_noise=0.0))
    fall.run(r, 4.0)
    d_cover = fall.timeline.rate_m_per_h * fall.timeline.cover_h
    depth = fall.depth()[0]
    assert 0.0 < depth.mean() < d_cover  # part melted: no longer fully covered
    frame = r.render(scene, Camera.orbit(scene, elevation=60), SnowParams(exposure_noise=0.0, inclination_noise=0.0),
                     instant=fall.instant())
    np.testing.assert_allclose(np.median(frame.snow[frame.mask]), depth.mean() / d_cover, rtol=1e-3)


# --- state ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("turning", [True, False], ids=["sun turning", "sun held"])
def test_a_state_saved_and_loaded_mid_melt_goes_on_exactly(r, tmp_path, turning):
    """With a slab sliding by all along, so the sun map is drawn every step, from a layer of
    the still meshes made again each time the sun has moved its width."""
    wall = Mesh(quad([[-3, 0, 0], [3, 0, 0], [3, 2, 0], [-3, 2, 0]], "w").positions,
                np.array([[0, 2, 1], [0, 3, 2]]), name="wall", double_sided=True)
    slab = quad([[-0.5, 0.1, -2.0], [0.5, 0.1, -2.0], [0.5, 0.1, -1.0], [-0.5, 0.1, -1.0]], "slab")
    scene = subdivide(Scene([ground(), wall, slab], source="yard"), 0.75)
    move = [{"mesh": "slab", "keys": [{"t_h": 0.0, "translate": [-3, 0, 0]}, {"t_h": 6.0, "translate": [3, 0, 3]}]}]
    end = 240.0 if turning else 120.0
    day = [{"t_h": 0.0, **sunny(az=120.0, el=20.0, air=-1.0)}, {"t_h": 6.0, **sunny(az=end, el=20.0, air=6.0)}]
    tl = timeline(day, {}, hours=6.0, step=0.125, move=move)
    whole = Snowfall(scene, tl)
    made = r.engine.cache.made["sun_static"]
    whole.run(r, 6.0)
    layers = r.engine.cache.made["sun_static"] - made
    assert (layers > 10) if turning else (layers == 1)
    half = Snowfall(scene, tl)
    half.run(r, 3.25)  # on the step grid: stopped between steps, not within one
    again = Snowfall.load(half.save(tmp_path / "melt.npz"), scene, tl)
    again.run(r, 6.0)
    for name in ("lost", "melted", "sun"):
        for a, b in zip(getattr(whole.melt, name), getattr(again.melt, name)):
            np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(whole.melt.sun_drawn, again.melt.sun_drawn)
    assert float(whole.melt.melted[0].max()) > 0.0


def test_without_melt_a_constant_keyed_snowfall_is_the_constant_rates_frame(r, tables):
    scene = tables
    const = Timeline.from_dict({"duration_h": 0.5, "rate_m_per_h": 0.05, "cover_h": 0.5, "step_h": 0.25})
    keyed = Timeline.from_dict({"duration_h": 0.5, "cover_h": 0.5, "step_h": 0.25,
                                "snowfall": {"keys": [{"t_h": 0.0, "rate_m_per_h": 0.05}]}})
    assert keyed.snow_hours(0.5) == pytest.approx(0.5, rel=1e-15)
    cam = Camera.orbit(scene, elevation=40)
    frames = []
    for tl in (const, keyed):
        f = Snowfall(scene, tl)
        f.run(r, 0.5)
        frames.append(r.render(scene, cam, SnowParams(), instant=f.instant()))
    np.testing.assert_allclose(frames[0].snow, frames[1].snow, atol=1e-6)


def test_a_keyed_snowfall_stops_adding_where_its_rate_falls_to_zero(r):
    scene = subdivide(Scene([ground()], source="flat"), 2.0)
    fall = Snowfall(scene, timeline())
    fall.run(r, 1.0)
    at_one = fall.depth()[0].copy()
    fall.run(r, 3.0)
    np.testing.assert_allclose(fall.depth()[0], at_one, rtol=1e-3)  # the key's 0.36 s tail
    np.testing.assert_allclose(at_one, 0.2, rtol=1e-9)
    assert fall.timeline.rate_m_per_h == 0.2 and fall.timeline.rate_at(2.0) == 0.0


# --- the sun ------------------------------------------------------------------------------------------
def test_the_sun_stands_where_azimuth_and_elevation_say_north_is_minus_z():
    np.testing.assert_allclose(sun_vector(0.0, 0.0), [0, 0, -1], atol=1e-15)   # north
    np.testing.assert_allclose(sun_vector(90.0, 0.0), [1, 0, 0], atol=1e-15)   # east
    np.testing.assert_allclose(sun_vector(180.0, 90.0), [0, 1, 0], atol=1e-15)  # overhead


def test_a_sun_placed_by_date_follows_the_noaa_positions():
    """At the June solstice the sun culminates overhead at the Tropic of Cancer; at 46.8° N on
    1 February it culminates 26.2° up (90° - 46.8° - 17.1° declination), due south."""
    def at(date, time, lat, lon=0.0):
        tl = Timeline.from_dict({"duration_h": 1.0, "rate_m_per_h": 0.01, "cover_h": 0.5, "weather": {"keys": [
            {"t_h": 0.0, "date": date, "time": time, "latitude_deg": lat, "longitude_deg": lon}]}})
        return tl.weather_at(0.0)

    assert at("2026-06-21", "12:00:00", 23.44).elevation_deg == pytest.approx(90.0, abs=1.0)
    noon = at("2026-02-01", "12:00", 46.8, 9.8)  # local mean solar time, not the clock
    assert noon.elevation_deg == pytest.approx(26.2, abs=0.5)
    assert noon.azimuth_deg == pytest.approx(180.0, abs=4.0)  # the equation of time: -13.5 min
    assert at("2026-02-01", "06:00", 46.8).elevation_deg < 0.0


def test_radiation_is_the_beam_on_the_surface_bounded_by_the_solar_constant():
    w = WeatherNow(0.0, 600.0, sun_vector(180.0, 1.0), 180.0, 1.0)
    g = radiation(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]), w, np.ones(2))
    assert g[0] == pytest.approx(1361.0 * math.cos(math.radians(1.0)))  # not 600 / sin 1°
    assert g[1] == 0.0
    down = WeatherNow(0.0, 600.0, sun_vector(180.0, -5.0), 180.0, -5.0)
    assert radiation(np.array([[0.0, 1.0, 0.0]]), down, np.ones(1))[0] == 0.0


def test_the_gpu_and_read_back_sun_agree(r):
    wall = Mesh(quad([[-3, 0, 0], [3, 0, 0], [3, 2, 0], [-3, 2, 0]], "w").positions,
                np.array([[0, 2, 1], [0, 3, 2]]), name="wall", double_sided=True)
    scene = subdivide(Scene([ground(), wall], source="wall"), 0.5)
    sun = tuple(sun_vector(200.0, 25.0))
    gpu = r.engine.sun_visibility(scene, SnowParams(map_size=1024), None, sun)
    cpu = r.engine.sun_visibility(scene, SnowParams(map_size=1024, vertex_snow="readback"), None, sun)
    for a, b in zip(gpu, cpu):
        assert float(np.mean(a != b)) < 0.01
    assert 0.1 < float(np.mean(gpu[0] == 0.0)) < 0.5  # the wall's shadow


def test_melt_and_sun_are_drawn_per_pixel_in_the_frame(r, tmp_path):
    scene = subdivide(Scene([ground()], source="flat"), 1.0)
    fall = Snowfall(scene, timeline(sunny(el=30.0), {}, hours=2.0))
    fall.run(r, 2.0)
    frame = r.render(scene, Camera.orbit(scene, elevation=50), SnowParams(), instant=fall.instant())
    m = (TF * AIR_C + SRF * (1 - ALBEDO) * SHORTWAVE) * 2.0
    np.testing.assert_allclose(frame.melt[frame.mask], m, rtol=1e-5)
    assert float(frame.sun[frame.mask].min()) == pytest.approx(1.0, abs=1e-6)  # (interpolated in float32)
    assert float(frame.melt[~frame.mask].max()) == 0.0
    frame.save(tmp_path / "f.png", aovs=tmp_path / "aov")
    assert np.load(tmp_path / "aov" / "melt.npy").shape == frame.mask.shape
    assert (tmp_path / "aov" / "sun.npy").exists()


# --- what a timeline may say ------------------------------------------------------------------------
@pytest.mark.parametrize("data, message", [
    ({"rate_m_per_h": 0.1, "snowfall": SNOW}, "not both"),
    ({"snowfall": {"keys": [{"t_h": 0.0}]}}, "no key gives rate_m_per_h"),
    ({"rate_m_per_h": 0.1, "melt": {"albedo": 1.5}}, "melt: albedo = 1.5 is out of range"),
    ({"rate_m_per_h": 0.1, "melt": {"modle": "etim"}}, "modle (did you mean model?)"),
    ({"rate_m_per_h": 0.1, "melt": {"model": "energy"}}, "model must be one of etim, degree_day"),
    ({"rate_m_per_h": 0.1, "weather": {"keys": [{"t_h": 0, "air_c": 200}]}}, "air_c = 200 is out of range"),
    ({"rate_m_per_h": 0.1, "weather": {"keys": [{"t_h": 0, "date": "2026-02-01", "time": "7h",
                                                  "latitude_deg": 40}]}}, "time must be a time of day"),
    ({"rate_m_per_h": 0.1, "weather": {"keys": [{"t_h": 0, "date": "2026-02-01", "time": "07:00"}]}},
     "needs latitude_deg"),
    ({"rate_m_per_h": 0.1, "weather": {"keys": [{"t_h": 0, "date": "2026-02-01", "time": "07:00",
                                                  "latitude_deg": 40, "sun_elevation_deg": 20}]}}, "not sun_elevation_deg"),
])
def test_a_wrong_melt_or_weather_is_one_line_naming_it(data, message):
    with pytest.raises(ParamError) as e:
        Timeline.from_dict({"duration_h": 1.0, "cover_h": 0.5, **data})
    assert message in str(e.value)


def test_a_mover_melts_in_the_sun_where_it_goes_and_in_the_shade_where_it_stood(r):
    """A slab parked in a wall's shadow for an hour, then out in the sun for an hour."""
    wall = Mesh(quad([[-3, 0, 0], [3, 0, 0], [3, 2, 0], [-3, 2, 0]], "w").positions,
                np.array([[0, 2, 1], [0, 3, 2]]), name="wall", double_sided=True)
    slab = quad([[-0.5, 0.1, -2.0], [0.5, 0.1, -2.0], [0.5, 0.1, -1.0], [-0.5, 0.1, -1.0]], "slab")
    scene = subdivide(Scene([ground(), wall, slab], source="yard"), 0.5)
    move = [{"mesh": "slab", "keys": [{"t_h": 0.0, "translate": [0, 0, 0]}, {"t_h": 1.0, "translate": [0, 0, 0]},
                                      {"t_h": 1.0001, "translate": [0, 0, 4.5]}]}]
    fall = Snowfall(scene, timeline(sunny(az=180.0, el=30.0), {}, hours=2.0, move=move))
    fall.run(r, 2.0)
    shade, sun = TF * AIR_C, TF * AIR_C + SRF * (1 - ALBEDO) * SHORTWAVE
    np.testing.assert_allclose(fall.melt.melted[2], shade * 1.0 + sun * 1.0, rtol=1e-9)
    assert fall.melt.sun[2].min() == 1.0


def test_a_z_up_files_north_is_its_plus_y(tmp_path):
    """--up z: the file's +y is north, so a sun at azimuth 0 stands over the file's +y."""
    from snowcover.scene import Z_UP_TO_Y_UP

    north_in_file = np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(Z_UP_TO_Y_UP @ north_in_file, sun_vector(0.0, 0.0), atol=1e-15)


@pytest.mark.gl
def test_render_writes_melt_and_sun_and_a_bad_melt_is_one_line(capsys, tmp_path):
    from helpers import assert_user_error, run

    good = tmp_path / "melt.toml"
    good.write_text("duration_h = 2.0\ncover_h = 0.5\nstep_h = 0.5\nrate_m_per_h = 0.05\n"
                    "[[weather]]\nkeys = [{t_h = 0.0, air_c = 4.0, shortwave_w_m2 = 400, sun_azimuth_deg = 160, "
                    "sun_elevation_deg = 25}]\n[melt]\nmodel = \"etim\"\n")
    rc, out, err = run(capsys, "demo", "--timeline", good, "--size", "64x48", "-o", tmp_path / "d.png",
                       "--aov", tmp_path / "aov")
    assert rc == 0, err
    melt = np.load(tmp_path / "aov" / "melt.npy")
    sun = np.load(tmp_path / "aov" / "sun.npy")
    assert melt.shape == (48, 64) and float(melt.max()) > 0.0 and 0.0 < float(sun.mean()) <= 1.0
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace('model = "etim"', "albedo = 2"))
    rc, out, err = run(capsys, "demo", "--timeline", bad, "--size", "64x48", "-o", tmp_path / "e.png")
    assert_user_error(rc, err, tmp_path / "e.png", "bad.toml", "albedo = 2 is out of range")
