"""validate sees through cut-outs (a leaf card's transparent texels let the rays on, as the
renderer lets the snow through), and reports the picture a user sees (the noise on) beside
the method (the noise off)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import snowcover.snow.rays as rays
from snowcover import Camera, Mesh, Renderer, Scene, SnowParams
from snowcover.cli import main
from snowcover.demo import blocker_scene
from snowcover.snow.rays import Sky, texture_alpha
from snowcover.snow.truth import reference_exposure, validate
from helpers import SHARED_SCENES

pytest.importorskip("embreex")

SIZE = (160, 120)
BELOW = dict(elevation=-89.0, azimuth=0.0, fov=50.0)  # the ground seen from under it
UP = (0.0, 1.0, 0.0)
CARD_HEIGHT = 2.0  # m, the card over the ground
CARD_HALF = 2.0  # m, the card spans x and z in [-2, 2]
SHARED = SHARED_SCENES


@pytest.fixture(scope="module")
def r():
    renderer = Renderer(SIZE)
    yield renderer
    renderer.release()


def _ground(half=4.0):
    return Mesh([[-half, 0, -half], [half, 0, -half], [half, 0, half], [-half, 0, half]], [[0, 2, 1], [0, 3, 2]],
                name="ground")


def _card(texture=None, alpha=1.0, height=CARD_HEIGHT, cutoff=0.5, name="card"):
    """A horizontal double-sided quad ``height`` over the origin, u along +x, v along +z."""
    s = CARD_HALF
    return Mesh([[-s, height, -s], [s, height, -s], [s, height, s], [-s, height, s]], [[0, 2, 1], [0, 3, 2]],
                colors=[0.2, 0.6, 0.2, alpha], uvs=[[0, 0], [1, 0], [1, 1], [0, 1]], texture=texture,
                alpha_cutoff=cutoff, double_sided=True, name=name)


def _half_clear(axis: str) -> np.ndarray:
    """(8, 8, 4) uint8 leaf texture: alpha 0 on the left columns (small u, world -x) for
    ``axis`` "u", on the top rows (large v, world +z) for "v"; 255 elsewhere."""
    tex = np.full((8, 8, 4), 90, np.uint8)
    tex[..., 3] = 255
    if axis == "u":
        tex[:, :4, 3] = 0
    else:
        tex[:4, :, 3] = 0
    return tex


def _exposure(scene, points, spread=10.0, rays=64, intersector=None):
    pts = np.asarray(points, np.float64)
    return reference_exposure(scene, pts, np.tile(UP, (len(pts), 1)), (0, -1, 0), spread, rays, intersector)


# the cone reaches 2 m * tan 10° = 0.35 m sideways at the card: points 0.5 m from its middle
# line or edge see one half only
UNDER_CLEAR = [[-1.5, 0, 0.0], [-1.0, 0, 1.0], [-0.5, 0, -1.0]]
UNDER_SOLID = [[1.5, 0, 0.0], [1.0, 0, 1.0], [0.5, 0, -1.0]]


def test_rays_go_on_through_the_clear_half_of_a_leaf_card():
    scene = Scene([_ground(), _card(_half_clear("u"))])
    np.testing.assert_array_equal(_exposure(scene, UNDER_CLEAR), 1.0)  # the old reference: 0 (a solid quad)
    np.testing.assert_array_equal(_exposure(scene, UNDER_SOLID), 0.0)
    assert _exposure(scene, [[0.0, 0.0, 0.0]])[0] == pytest.approx(0.5, abs=0.1)  # under the cut: half the cone


def test_the_texture_is_read_the_way_up_the_renderer_reads_it():
    """Rows at the image's top are large v (OpenGL), here world +z: the ground there is open."""
    scene = Scene([_ground(), _card(_half_clear("v"))])
    swap = lambda pts: [[z, 0, -x] for x, _, z in pts]  # -x -> +z
    np.testing.assert_array_equal(_exposure(scene, swap(UNDER_CLEAR)), 1.0)
    np.testing.assert_array_equal(_exposure(scene, swap(UNDER_SOLID)), 0.0)


def test_texture_alpha_is_bilinear_between_texel_centres_and_wraps():
    alpha = np.array([[0.0, 1.0], [0.5, 0.25]], np.float32)  # top row first
    uv = np.array([[0.25, 0.75], [0.75, 0.75], [0.25, 0.25], [0.5, 0.75], [0.25, 0.5], [1.25, 0.75], [0.0, 0.75]])
    np.testing.assert_allclose(texture_alpha(alpha, uv), [0.0, 1.0, 0.5, 0.5, 0.25, 0.0, 0.5])


def test_colour_alpha_alone_cuts_out_a_card_without_a_texture():
    faint = Scene([_ground(), _card(alpha=0.2)])
    solid = Scene([_ground(), _card(alpha=0.8)])
    assert _exposure(faint, [[0.0, 0.0, 0.0]])[0] == 1.0
    assert _exposure(solid, [[0.0, 0.0, 0.0]])[0] == 0.0
    opaque = Scene([_ground(), _card(alpha=0.2, cutoff=None)])  # no cutoff: opaque whatever its alpha
    assert _exposure(opaque, [[0.0, 0.0, 0.0]])[0] == 0.0


def test_a_ray_goes_on_through_many_cards_up_to_the_bound(monkeypatch):
    clear = np.zeros((4, 4, 4), np.uint8)  # alpha 0 everywhere
    cards = [_card(clear, height=1.0 + 0.5 * k, name=f"card{k}") for k in range(10)]
    scene = Scene([_ground(), *cards])
    sky = Sky(scene)
    assert _exposure(scene, [[0.0, 0.0, 0.0]], intersector=sky)[0] == 1.0 and sky.cut_short == 0
    monkeypatch.setattr(rays, "MAX_CUTOUT_CROSSINGS", 3)
    sky = Sky(scene)
    assert _exposure(scene, [[0.0, 0.0, 0.0]], rays=16, intersector=sky)[0] == 0.0 and sky.cut_short == 16


@pytest.mark.parametrize("axis", ["u", "v"])
def test_the_renderer_and_the_reference_agree_under_a_leaf_card(r, axis):
    """The sky pass cuts the card where the rays pass it: the same texels, the same way up."""
    scene = Scene([_ground(), _card(_half_clear(axis))])
    v = validate(r, scene, Camera.orbit(scene, **BELOW), SnowParams(rim="fixed"), rays=32)
    f = v.figures
    assert f["agreement"] > 0.97 and f["cut_short_rays"] == 0
    frame = r.render(scene, Camera.orbit(scene, **BELOW), SnowParams(rim="fixed", exposure_noise=0.0,
                                                                     displacement="off"))
    x, z = np.nan_to_num(frame.position[..., 0]), np.nan_to_num(frame.position[..., 2])
    across, along = (x, z) if axis == "u" else (-z, x)  # the clear half: across < 0
    inside = np.isfinite(v.reference) & (np.abs(along) < 1.5)
    clear = inside & (across > -1.6) & (across < -0.5)
    solid = inside & (across > 0.5) & (across < 1.6)
    assert clear.sum() > 200 and solid.sum() > 200
    np.testing.assert_array_equal(v.reference[clear], 1.0)  # open through the clear half
    np.testing.assert_array_equal(v.reference[solid], 0.0)
    assert np.mean(v.ours[clear] > 0.99) > 0.99 and np.mean(v.ours[solid] < 0.01) > 0.99  # the renderer too


@pytest.mark.skipif(not (SHARED / "tree_ez_ash_large.glb").is_file(), reason=f"no leafy ash tree in {SHARED}")
def test_the_leafy_tree_is_measured_through_its_leaves(r):
    """Leaf cards are 84 % clear texels: taken as solid quads the reference had 82 % of the
    tree sheltered and agreed on 68 %; seen through, shelter is the exception. (The tree's
    surface as given: the adaptive surface's refinement of its 150k leaf triangles took 45
    of this test's 46 s, and the reference's cut-outs do not depend on it.)"""
    from snowcover import load

    scene = load(SHARED / "tree_ez_ash_large.glb")
    f = validate(r, scene, Camera.orbit(scene), SnowParams(surface="given"), rays=16).figures
    assert f["sheltered"]["share"] < 0.3 and f["agreement"] > 0.8


# --- the picture a user sees: the noise on ------------------------------------------------------
def test_the_papers_noise_shows_snow_in_shelter_and_no_noise_none(r):
    """Under a 0.5 m bench the paper's fixed ring finds open samples past the cone's reach,
    and the paper's noise, added wherever the share is above 0, lifts some to snow."""
    scene = blocker_scene(0.5)
    cam = Camera.orbit(scene, **BELOW)
    noisy = validate(r, scene, cam, SnowParams.paper(exposure_noise=1.0), rays=32).figures
    quiet = validate(r, scene, cam, SnowParams.paper(exposure_noise=0.0), rays=32).figures
    assert noisy["shelter_share"] > 0.05 and noisy["shelter_share"] == quiet["shelter_share"]
    assert noisy["seen"]["sheltered_shown_snowy"] > 0.02 and noisy["seen"]["exposure_noise"] == 1.0
    assert quiet["seen"]["sheltered_shown_snowy"] == 0.0
    # the method's figures are measured with the noise off either way
    assert noisy["sheltered_shown_snowy"] == quiet["sheltered_shown_snowy"] == 0.0
    assert noisy["agreement"] == quiet["agreement"] == quiet["seen"]["agreement"]
    assert noisy["seen"]["agreement"] < noisy["agreement"]


def test_without_noise_the_seen_picture_is_the_method(r):
    scene = blocker_scene(1.5)
    v = validate(r, scene, Camera.orbit(scene, **BELOW), SnowParams(exposure_noise=0.0), rays=8)
    counted = np.isfinite(v.reference)
    np.testing.assert_array_equal(v.seen[counted], v.ours[counted])
    assert np.isnan(v.seen[~counted]).all()


@pytest.mark.gl
def test_the_command_reports_and_writes_the_seen_picture(tmp_path, capsys):
    out, figs = tmp_path / "val", tmp_path / "f.json"
    assert main(["validate", "--size", "96x64", "--rays", "8", "--out", str(out), "--json", str(figs)]) == 0
    said = capsys.readouterr().out.splitlines()
    seen = [line for line in said if line.startswith("  as seen (exposure noise 0.5): agreement")]
    assert len(seen) == 1 and "shown snowy" in seen[0]
    f = json.loads(figs.read_text())
    assert set(f["seen"]) == {"exposure_noise", "agreement", "mae", "sheltered_shown_snowy"}
    assert {"agreement", "mae", "open", "sheltered", "rim", "outside_rim_mae"} <= set(f)  # the old keys stay
    assert (out / "seen.png").is_file() and json.loads((out / "figures.json").read_text()) == f
