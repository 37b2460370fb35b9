"""Snow on splats made from known scenes (flat Gaussians sampled on a porch, an arcade and a
tree, with floaters in the air), checked Gaussian by Gaussian against rays to the sky cast
at the meshes they were sampled from (splat_helpers.truth)."""

from __future__ import annotations

import numpy as np
import pytest

from splat_helpers import FLOATERS, SCENES, SPACING_M, truth
from snowcover.params import SnowParams
from snowcover.splat import splat_from_scene

pytestmark = pytest.mark.gl


@pytest.fixture(scope="module")
def engine():
    from snowcover.engine import Engine

    with Engine() as e:
        yield e


@pytest.fixture(scope="module", params=sorted(SCENES))
def snowed(request, engine):
    """(name, scene, splat, its snow, truth (up-facing, open, sheltered), the floaters' mask)."""
    from snowcover.splat.draw import snow

    scene = SCENES[request.param]()
    splat = splat_from_scene(scene, SPACING_M, seed=1, floaters=FLOATERS)
    made = snow(engine, splat, SnowParams())
    n = len(splat.gaussians)
    planted = np.zeros(n, bool)
    planted[n - int(round(FLOATERS * n / (1 + FLOATERS))):] = True  # make.py adds them last
    return request.param, scene, splat, made, truth(scene, splat, planted, SnowParams()), planted


def test_open_up_facing_gaussians_are_snowy_and_sheltered_ones_are_not(snowed):
    name, _, _, made, (facing, open_, sheltered), _ = snowed
    assert open_.sum() > 1000 and sheltered.sum() > 100, (name, open_.sum(), sheltered.sum())
    assert np.mean(made.snow[open_] >= 0.5) >= 0.95, name
    assert np.mean(made.snow[sheltered] >= 0.5) <= 0.05, name


def test_snow_gaussians_stand_on_open_surfaces_and_cover_them(snowed):
    from snowcover.snow.truth import reference_exposure

    name, scene, splat, made, (facing, open_, _), _ = snowed
    g = splat.gaussians
    assert made.added >= 0.5 * open_.sum()
    host = made.hosts
    up = np.array([0.0, 1.0, 0.0])
    exposure = reference_exposure(scene, g.means[host], g.up_normals(up)[host], (0, -1, 0), 10.0, 32)
    assert np.mean(exposure > 0.5) >= 0.95, name
    snowy = made.snowy
    added = snowy.take(np.arange(len(g), len(snowy)))
    rise = np.einsum("ij,ij->i", added.means - g.means[host], g.up_normals(up)[host])
    np.testing.assert_allclose(rise, made.rise[host], atol=1e-4)  # its snow depth up its normal
    assert np.all(made.rise <= made.snow * made.depth + 1e-6)
    assert np.all(added.snow == 1) and np.all(snowy.snow[: len(g)] == made.snow)


def test_floaters_are_found_and_shelter_nothing(snowed):
    name, _, splat, made, (facing, open_, _), planted = snowed
    assert np.mean(made.floater[planted]) >= 0.75 and not made.floater[~planted].any(), name
    assert not np.any(made.snow[made.floater] > 0)  # no snow lies on a floater
    # the open surface right under a floater is as snowy as the rest of the open surface
    g = splat.gaussians
    fl = g.means[planted]
    below = np.zeros(len(g), bool)
    for p, s in zip(fl, g.scales[planted].max(axis=1)):
        d = g.means - p
        below |= (np.hypot(d[:, 0], d[:, 2]) < 2 * s) & (d[:, 1] < 0)
    under = open_ & below
    assert under.sum() > 20, name
    assert np.mean(made.snow[under] >= 0.5) >= 0.95, name


def test_opaque_floaters_would_shelter_without_the_filter(engine, monkeypatch):
    """Isolated floaters as opaque as a surface: the filter keeps the open ground under them
    snowy; with the filter off they cast shelters (the test can fail)."""
    from snowcover.splat import draw

    scene = SCENES["tree"]()
    splat = splat_from_scene(scene, SPACING_M, seed=2, floaters=0.03, floater_opacity=(0.85, 0.95))
    _, open_, _ = truth(scene, splat, np.zeros(len(splat.gaussians), bool), SnowParams())
    g = splat.gaussians
    planted = np.arange(len(g)) >= len(g) - int(round(0.03 * len(g) / 1.03))
    below = np.zeros(len(g), bool)
    for p, s in zip(g.means[planted], g.scales[planted].max(axis=1)):
        d = g.means - p
        below |= (np.hypot(d[:, 0], d[:, 2]) < 0.5 * s) & (d[:, 1] < -0.5)
    under = open_ & below & ~planted
    with_filter = draw.snow(engine, splat, SnowParams())
    monkeypatch.setattr(draw, "floaters", lambda gaussians: np.zeros(len(gaussians), bool))
    engine.cache.release()
    without = draw.snow(engine, splat, SnowParams())
    engine.cache.release()
    assert under.sum() > 20
    assert np.mean(with_filter.snow[under] >= 0.5) >= 0.95
    assert np.mean(without.snow[under] >= 0.5) < 0.5


def test_the_same_seed_gives_the_same_snow_and_another_seed_other_noise(engine):
    from snowcover.splat.draw import snow

    splat = splat_from_scene(SCENES["tree"](), 0.2, seed=1)
    a = snow(engine, splat, SnowParams(seed=4))
    engine.cache.release()
    b = snow(engine, splat, SnowParams(seed=4))
    c = snow(engine, splat, SnowParams(seed=5))
    assert np.array_equal(a.snow, b.snow) and np.array_equal(a.snowy.sh, b.snowy.sh)
    assert not np.array_equal(a.snow, c.snow)


def test_a_slope_gets_about_its_cosine(engine):
    """A board tilted 60 degrees: its Gaussians' f_inc is cos 60 plus the noise's share."""
    from snowcover.demo.shapes import slope_scene
    from snowcover.splat.draw import snow

    splat = splat_from_scene(slope_scene(60.0), 0.1, seed=3)
    made = snow(engine, splat, SnowParams(inclination_noise=0.0, exposure_noise=0.0))
    n = splat.gaussians.up_normals((0, 1, 0))
    board = (n[:, 1] < 0.9) & (n[:, 1] > 0.1) & (splat.gaussians.means[:, 1] > 0.5)
    assert board.sum() > 200
    np.testing.assert_allclose(np.median(made.inclination[board]), np.cos(np.radians(60.0)), atol=0.02)


def test_snow_on_a_narrow_rail_is_no_deeper_than_the_rail_is_wide(engine):
    """As on a mesh (SnowParams.support = width): a 6 cm rail 1 m up carries about 6 cm of
    a 25 cm snow; the open ground round it the whole depth."""
    import trimesh

    from snowcover.scene import METRES, Mesh, Scene
    from snowcover.splat.draw import snow

    ground = trimesh.Trimesh([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]], [[0, 2, 1], [0, 3, 2]])
    rail = trimesh.creation.box(extents=(4.0, 0.06, 0.06))
    rail.apply_translation([0, 1.0, 0])
    scene = Scene([Mesh(ground.vertices, ground.faces, name="ground"), Mesh(rail.vertices, rail.faces, name="rail")],
                  unit=METRES)
    splat = splat_from_scene(scene, 0.02, seed=1)
    params = SnowParams(thickness=0.25, map_size=1024)
    made = snow(engine, splat, params)
    g = splat.gaussians
    up = g.up_normals((0, 1, 0))[:, 1] > 0.9
    top = up & (g.means[:, 1] > 1.02) & (np.abs(g.means[:, 0]) < 1.5)  # the rail's top, away from its ends
    open_ground = (g.means[:, 1] < 0.01) & (np.abs(g.means[:, 2]) > 1.0)
    assert top.sum() > 100 and np.mean(made.snow[top] >= 0.5) > 0.9
    assert np.median(made.rise[top]) < 0.09  # the rail's width (the search: within 19 %), not 0.25
    on_ground = open_ground & (made.snow > 0.9)
    np.testing.assert_allclose(made.rise[on_ground], made.snow[on_ground] * 0.25, rtol=1e-5)
    engine.cache.release()
    free = snow(engine, splat, params.replace(support="paper"))  # the paper's way: no support limit
    assert np.median(free.rise[top]) > 0.2


def test_a_splat_with_no_snow_draws_and_exports(engine, tmp_path):
    """A control map of zeros: no Gaussian is snowed, nothing is added, and the picture and
    the export still come out (--snow-only says there is nothing to write)."""
    from snowcover.errors import ParamError
    from snowcover.renderer import Renderer
    from snowcover.splat.draw import snow
    from snowcover.formats.splat import write_splat

    splat = splat_from_scene(SCENES["tree"](), 0.25, seed=1)
    zeros = np.zeros((8, 8), np.float32)
    made = snow(engine, splat, SnowParams(), zeros)
    assert made.added == 0 and not made.snow.any()
    with Renderer((64, 48), engine=engine) as r:
        f = r.render(splat, None, SnowParams(), control=zeros)
    assert f.mask.any() and not f.snow.any()
    assert write_splat(splat, made, tmp_path / "s.ply")["snow"] == 0
    with pytest.raises(ParamError, match="no snow Gaussians"):
        write_splat(splat, made, tmp_path / "only.ply", snow_only=True)
    assert not (tmp_path / "only.ply").exists()
