"""Shelter as the rays see it (issue 21 items 2 and 5): the exposure noise stays out of high
shelter, and the blocker rim keeps a receiver's own surface out of its blocker search.

The noise is centred on the exposure share (``exposure_noise_shape = "centred"``); the
blocker rim gives the receiver's own plane its share of the fall cone and searches only
the directions above it (``rim_receiver = "plane"``), its ring sized by the lowest
blocker found (``blocker_height = "lowest"``). Each is measured against rays to the sky
(snowcover.snow.truth); the paper's ways stay one switch away.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from snowcover import Camera, Mesh, Renderer, Scene, SnowParams, load
from snowcover.demo import C, UP, _flat, _grid, arcade_scene, blocker_scene, slope_scene
from snowcover.snow.truth import SHELTER_EXPOSURE, SNOW_EXPOSURE, cone_directions, figures, validate
from snowcover.snow.vertex import cone_above_plane
from helpers import SHARED_SCENES

SIZE = (160, 120)
SCENES = SHARED_SCENES
BELOW = dict(elevation=-89.0, azimuth=0.0, fov=50.0)  # the ground seen from under it
#: The view along the floor under the arcade's gallery, from inside the courtyard.
ALONG_THE_GALLERY = Camera((-7.5, 1.7, -1.0), (6.0, 0.0, -5.0), 60.0)
#: Most of the sheltered floor (rays' exposure < SHELTER_EXPOSURE) shown snowy (issue 21).
MOST_SHELTER_SHOWN_SNOWY = 0.03


@pytest.fixture(scope="module")
def r():
    renderer = Renderer(SIZE)
    yield renderer
    renderer.release()


def _mesh(tm: trimesh.Trimesh) -> Mesh:
    return Mesh(np.asarray(tm.vertices, np.float32), np.asarray(tm.faces, np.int32),
                np.asarray(tm.vertex_normals, np.float32))


def _ground(size: float = 8.0) -> Mesh:
    pos, faces = _grid(size, 32, lambda x, z: np.zeros_like(x))
    return Mesh(pos, faces, np.tile(UP, (len(pos), 1)), name="ground")


def _sphere(on_ground: bool) -> Scene:
    """A smooth unit sphere, resting on an 8 m ground or alone."""
    s = trimesh.creation.icosphere(4, radius=1.0)
    if on_ground:
        s.apply_translation((0.0, 1.0, 0.0))
    return Scene(([_ground()] if on_ground else []) + [_mesh(s)])


def _awning(height_m: float = 0.3, wall_m: float = 8.0, depth_m: float = 0.4) -> Scene:
    """A wall 3 m wide and ``wall_m`` tall standing on the ground (its face at z = 0) with a
    thin awning ``depth_m`` deep along it, ``height_m`` up."""
    wall = trimesh.creation.box((3.0, wall_m, 1.0))
    wall.apply_translation((0.0, wall_m / 2, -0.5))
    awning = trimesh.creation.box((3.0, 0.05, depth_m))
    awning.apply_translation((0.0, height_m, depth_m / 2))
    return Scene([_ground(), _flat(wall, C["wall"], "wall"), _flat(awning, C["wood"], "awning")])


#: The rim comparisons' params: no depth, and f_inc the cosine alone (every up-facing pixel counted).
FLAT = SnowParams(displacement="off", slide="paper")


def _regions(v) -> dict:
    """Each region's mean absolute error, every counted pixel once (a rim model is judged per
    pixel, whatever share of the snow its slope lets lie)."""
    ok = ~np.isnan(v.reference)
    f = figures(v.reference[ok], v.ours[ok])
    return {k: f[k]["mae"] for k in ("open", "sheltered", "rim")}


# --- item 2: the noise roughens the rim, it does not move it -----------------------------------
@pytest.mark.parametrize("storey_m", [0.0, 4.0])
def test_the_noise_keeps_snow_out_of_the_shelter_of_a_high_gallery(r, storey_m):
    """Under a gallery 4 m high (bare, and with a storey on it) seen along its floor, with
    the default noise, at most 3 % of the sheltered floor shows snow (f_e or f_p > 0.5, as
    rendered with the noise), and the open floor keeps its cover; the paper's noise, still
    one switch away, puts snow deep under the storey."""
    scene = arcade_scene(4.0, storey_m)
    floor_id = [m.name for m in scene.meshes].index("floor")

    def shown(params):
        v = validate(r, scene, ALONG_THE_GALLERY, params, rays=32)
        frame = r.render(scene, ALONG_THE_GALLERY, params.replace(displacement="off"))
        floor = (frame.instance == floor_id) & ~np.isnan(v.reference)
        snowy = (frame.exposure > SNOW_EXPOSURE) | (frame.snow > SNOW_EXPOSURE)
        sheltered, open_ = floor & (v.reference < SHELTER_EXPOSURE), floor & (v.reference >= 1.0)
        assert sheltered.sum() > 500 and open_.sum() > 500
        return snowy[sheltered].mean(), (frame.snow[open_] > SNOW_EXPOSURE).mean()

    in_shelter, in_the_open = shown(SnowParams())
    assert in_shelter <= MOST_SHELTER_SHOWN_SNOWY and in_the_open > 0.99, (in_shelter, in_the_open)
    if storey_m > 0:
        paper, _ = shown(SnowParams(exposure_noise_shape="paper"))
        assert paper > 0.1, paper


def test_the_centred_noise_stays_within_the_shares_distance_from_0_and_1(r):
    """Per pixel, f_e with the noise lies within exposure_noise × min(share, 1 − share) of
    the share (f_e without it), so open and fully sheltered ground keep theirs; over the rim
    it averages out (the rim stays put) yet roughens it. The paper's noise only adds."""
    scene = blocker_scene(4.0)
    cam = Camera.orbit(scene, **BELOW)
    base = SnowParams(displacement="off")
    for shape in ("centred", "paper"):
        params = base.replace(exposure_noise_shape=shape)
        share = r.render(scene, cam, params.replace(exposure_noise=0.0)).exposure
        frame = r.render(scene, cam, params)
        noisy, ground = frame.exposure, frame.mask & (share > 0.0)
        rim = ground & (share < 1.0)
        assert rim.sum() > 500
        moved = noisy - share
        if shape == "centred":
            bound = params.exposure_noise * np.minimum(share, 1.0 - share) + 1e-5
            assert np.all(np.abs(moved[ground]) <= bound[ground])
            assert abs(moved[rim].mean()) < 0.01 and moved[rim].std() > 0.01
        else:
            assert np.all(moved[ground] >= -1e-5) and moved[rim].mean() > 0.1
    assert SnowParams.paper().exposure_noise_shape == "paper"


# --- item 5: the receiver's own surface is no blocker -------------------------------------------
def test_the_share_of_the_cone_above_a_plane_is_exact():
    """cone_above_plane: 1 for a plane tilted less than 90° − spread, 1/2 for a wall, and
    between, the share of the cone's directions above the plane (a fine Fibonacci cone)."""
    for spread in (10.0, 30.0):
        d = cone_directions((0.0, 1.0, 0.0), spread, 100_000)
        tilts = np.array([0.0, 60.0, 90.0 - spread - 0.5, 82.0, 85.0, 88.0, 89.9])
        got = cone_above_plane(np.tan(np.radians(tilts)), spread)
        t = np.radians(tilts)
        want = [np.mean(d @ np.array([math.sin(a), math.cos(a), 0.0]) > 0) for a in t]
        np.testing.assert_allclose(got, want, atol=2e-3)
    assert cone_above_plane(np.array([1e6]), 10.0)[0] == pytest.approx(0.5, abs=1e-4)
    np.testing.assert_array_equal(cone_above_plane(np.array([1e3, 5.0]), 0.0), 1.0)


@pytest.mark.parametrize("tilt", [84.0, 86.0])
def test_a_face_near_vertical_sees_the_share_of_the_cone_above_it(r, tilt):
    """A board tilted 84° or 86° in the open: the rays find part of the 10° cone under its
    own plane, and so does the blocker rim (the paper's fixed ring, and the blocker rim
    with rim_receiver = ignored, call it open)."""
    scene = slope_scene(tilt)
    cam = Camera.orbit(scene, elevation=15.0, azimuth=0.0)
    n = np.array([0.0, math.cos(math.radians(tilt)), math.sin(math.radians(tilt))])
    expect = cone_above_plane(np.array([math.tan(math.radians(tilt))]), 10.0)[0]
    # (slide = paper: f_inc is the cosine alone, so a face past the slide limit is counted)
    v = validate(r, scene, cam, SnowParams(displacement="off", slide="paper"), rays=64)
    frame = r.render(scene, cam, SnowParams(displacement="off", exposure_noise=0.0))
    face = (frame.instance == 1) & (frame.normal @ n > 0.999) & ~np.isnan(v.reference)
    assert face.sum() > 300 and expect < 0.9
    assert abs(v.reference[face].mean() - expect) < 0.02
    assert np.mean(np.abs(v.ours[face] - expect) < 0.01) > 0.95
    ignored = validate(r, scene, cam, SnowParams(displacement="off", slide="paper", rim_receiver="ignored"), rays=8)
    assert np.mean(ignored.ours[face] == 1.0) > 0.95


def test_a_low_awning_on_a_tall_wall_keeps_its_shelter(r):
    """The ground under an awning 0.3 m up on an 8 m wall is sheltered by the awning: the
    ring follows the lowest blocker found (the awning), not the mean with the wall's top,
    whose ring would reach past the awning's edge into the open."""
    scene = _awning()
    cam = Camera.orbit(scene, **BELOW)
    frame = r.render(scene, cam, SnowParams(displacement="off", exposure_noise=0.0))
    p = frame.position
    under = (p[..., 2] > 0.02) & (p[..., 2] < 0.4) & (np.abs(p[..., 0]) < 1.4)
    for height, ok in (("lowest", True), ("mean", False)):
        v = validate(r, scene, cam, SnowParams(displacement="off", blocker_height=height), rays=32)
        counted = under & ~np.isnan(v.reference)
        sheltered = counted & (v.reference < SHELTER_EXPOSURE)
        assert sheltered.sum() > 100
        bare = np.mean(v.ours[sheltered] < SHELTER_EXPOSURE)
        assert (bare > 0.98 and np.abs(v.error[counted]).mean() < 0.05) == ok, (height, bare)


def _torus() -> Scene:
    """A smooth torus (radii 1 and 0.4 m) lying flat, alone."""
    t = trimesh.creation.torus(1.0, 0.4, major_sections=64, minor_sections=32)
    t.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (1, 0, 0)))
    return Scene([_mesh(t)])


@pytest.mark.parametrize("shape", ["sphere", "torus", "sphere on the ground"])
def test_on_a_lone_curved_shape_the_blocker_rim_is_no_worse_than_the_fixed_ring(r, shape):
    """A smooth sphere or torus: no region (open, sheltered, rim) is measured worse with the
    blocker rim than with the paper's fixed ring, and the rim much better. On the ground,
    the ground under the sphere's overhang is sheltered by its lower half, which the map
    does not see: the ring sized by the top lets a few of those pixels see a little sky."""
    scene = _torus() if shape == "torus" else _sphere(shape != "sphere")
    cam = Camera.orbit(scene)
    # every up-facing pixel (slide = paper: the flanks past 80° too, where the rims differ most)
    fixed, blocker = (_regions(validate(r, scene, cam, FLAT.replace(rim=rim), rays=32)) for rim in ("fixed", "blocker"))
    slack = {"sheltered": 0.01} if shape == "sphere on the ground" else {}
    assert all(blocker[k] <= fixed[k] + slack.get(k, 1e-3) for k in fixed), (blocker, fixed)
    assert blocker["rim"] < 0.8 * fixed["rim"], (blocker, fixed)


@pytest.mark.parametrize("name", ["teapot_newell.obj", "bunny_stanford_16k.ply", "CesiumMilkTruck.glb"])
def test_on_lone_scanned_models_the_blocker_rim_is_no_worse_than_the_fixed_ring(r, name):
    """The lone models of ../shared/scenes, whose rims are their own curved flanks: the
    blocker rim is measured no worse than the fixed ring in any region."""
    path = SCENES / name
    if not path.is_file():
        pytest.skip(f"{name} is not in ../shared/scenes")
    scene = load(path)
    cam = Camera.orbit(scene)
    # every up-facing pixel (slide = paper: the flanks past 80° too, where the rims differ most)
    fixed, blocker = (_regions(validate(r, scene, cam, FLAT.replace(rim=rim), rays=32)) for rim in ("fixed", "blocker"))
    assert all(blocker[k] <= fixed[k] for k in fixed), (blocker, fixed)


@pytest.mark.parametrize("change", [{}, {"exposure_noise_shape": "paper"}, {"blocker_height": "mean"}])
def test_the_gpu_and_cpu_per_vertex_snow_agree_where_the_receivers_plane_cuts_the_cone(r, change):
    """Method 1's per-vertex snow on the GPU and from the read-back map (the CPU twin of
    exposure.glsl) agree on a sphere on the ground, whose flanks near the equator see part
    of the cone, with either noise and either blocker height."""
    scene = _sphere(True)
    params = SnowParams(**change)
    gpu = r.engine.vertex_snow(scene, params.replace(vertex_snow="gpu"))
    cpu = r.engine.vertex_snow(scene, params.replace(vertex_snow="readback"))
    for a, b in zip(gpu, cpu):
        assert np.mean(np.abs(a.exposure - b.exposure) < 5e-3) > 0.995
    # the plane's share acts there (tilts of 83° to 89°): without it those vertices are open
    quiet = params.replace(vertex_snow="readback", exposure_noise=0.0)
    cut, whole = (r.engine.vertex_snow(scene, quiet.replace(rim_receiver=k))[1].exposure for k in ("plane", "ignored"))
    up = scene.meshes[1].normals[:, 1]
    steep = (up > math.cos(math.radians(89.0))) & (up < math.cos(math.radians(83.0)))
    assert steep.sum() > 20
    assert np.all(cut[steep] < whole[steep] - 0.02) and np.all(whole[steep] == 1.0)
