"""What one view cannot see (photo/unseen.py), the depth's own surface (photo/edges.py) and
depth that is wrong but looks right (formats/depth_sense.py).

Sheltered scenes are snowcover.demo's, drawn by the mesh path with a PhotoCamera: its depth
is the RGB-D photo, its snow the truth the photo path is measured against."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from PIL import Image

from helpers import assert_user_error, cv_look_at, mesh_and_photo_paths, run
from snowcover import SnowParams
from snowcover.demo import arcade_scene
from snowcover.demo.coarse import carport_scene, porch_scene
from snowcover.errors import InputError, SnowcoverWarning
from snowcover.formats.depth import read_depth, read_intrinsics
from snowcover.photo.edges import DepthSteps
from snowcover.photo.rgbd import depth_mesh_pixels
from snowcover.photo.shot import make

SIZE, FOCAL = (240, 160), 150.0
KS = np.array([[FOCAL, 0.0, (SIZE[0] - 1) / 2], [0.0, FOCAL, (SIZE[1] - 1) / 2], [0.0, 0.0, 1.0]])
QUIET = SnowParams(displacement="off", inclination_noise=0.0, exposure_noise=0.0, diffuse_distortion=0.0,
                   specular_distortion=0.0)
UP_FACING_COS = math.cos(math.radians(45.0))
EYE_M = 1.6


def shares(renderer, scene, m, unseen):
    """(share of the sheltered up-facing pixels the photo path leaves bare, share of the open
    ones it snows), the mesh path's snow sorting them."""
    truth, got = mesh_and_photo_paths(renderer, scene, m, KS, SIZE, QUIET, unseen=unseen)
    seen = truth.mask & got.mask & (truth.normal[..., 1] > UP_FACING_COS)
    sheltered, open_ = seen & (truth.snow < 0.5), seen & (truth.snow >= 0.5)
    assert sheltered.sum() > 200 and open_.sum() > 2000
    snowy = got.snow >= 0.5
    return float(np.mean(~snowy[sheltered])), float(np.mean(snowy[open_]))


#: (scene, eye (x, z) at EYE_M, target): seen from the open and from under the roof
VIEWS = {"arcade from the yard": (arcade_scene, (0.0, 4.0), (0.0, 2.0, -8.0)),
         "porch from the garden": (porch_scene, (2.0, 8.0), (0.0, 1.2, 0.0)),
         "carport from outside": (carport_scene, (5.0, 6.0), (0.0, 1.0, 0.0)),
         "porch from under it": (porch_scene, (-1.0, 0.8), (3.0, 1.6, 8.0))}


@pytest.mark.gl
@pytest.mark.parametrize("name", list(VIEWS))
def test_the_matter_behind_what_a_photo_sees_shelters_without_roofing_the_open(renderer, name):
    make_scene, (x, z), target = VIEWS[name]
    scene, m = make_scene(), cv_look_at((x, EYE_M, z), target)
    bare, snowy = shares(renderer, scene, m, "solid")
    bare_before, _ = shares(renderer, scene, m, "none")
    assert bare >= 0.85 and snowy >= 0.97, (bare, snowy)
    assert bare >= bare_before


@pytest.mark.gl
def test_along_the_rays_the_matter_roofs_the_ground_past_an_eave(renderer):
    """The first idea (along the view rays) roofs open ground past the eave of a roof seen
    from under it; against the normals it does not: why "solid" is the default."""
    scene, m = carport_scene(), cv_look_at((0.3, EYE_M, -1.5), (2.0, 1.8, 5.0))
    assert shares(renderer, scene, m, "solid")[1] > shares(renderer, scene, m, "rays")[1] + 0.05


def level_floor_depth(height_m: float = EYE_M, size=(240, 160), focal: float = FOCAL) -> np.ndarray:
    """(h, w) depth of a floor ``height_m`` below a level camera, NaN above the horizon."""
    w, h = size
    v = np.arange(h, dtype=np.float64)[:, None] - (h - 1) / 2
    with np.errstate(divide="ignore"):
        z = np.where(v > 0, height_m * focal / v, np.nan)
    return np.broadcast_to(z, (h, w)).copy()


@pytest.mark.parametrize("stride", [1, 2, 3, 4, 6])
def test_a_grazing_floor_is_never_cut_at_any_stride(stride):
    z = level_floor_depth()
    z[z > 60.0] = np.nan                       # out to 60 m: 88.5° from its normal
    mesh, _ = depth_mesh_pixels(z, KS, stride=stride)
    rows = np.arange(0, z.shape[0], stride)
    full = np.isfinite(z[rows][:, ::stride])
    cells = np.count_nonzero(full[:-1, :-1] & full[1:, :-1] & full[:-1, 1:] & full[1:, 1:])
    assert len(mesh.faces) == 2 * cells
    try:
        kept_before = len(depth_mesh_pixels(z, KS, stride=stride, model="grid")[0].faces)
    except InputError:                                     # (every cell cut)
        kept_before = 0
    if stride >= 3:
        assert kept_before < 0.97 * len(mesh.faces)       # the way before cut its far rows


def test_a_silhouette_a_few_per_cent_deep_is_still_cut():
    z = np.full((80, 120), 2.06)
    z[20:60, 30:90] = 2.0                        # a board 6 cm (3 %) before a wall
    mesh, _ = depth_mesh_pixels(z, np.array([[75.0, 0.0, 59.5], [0.0, 75.0, 39.5], [0.0, 0.0, 1.0]]))
    on_board = np.isclose(mesh.positions[:, 2], 2.0)
    assert not np.any(on_board[mesh.faces].any(1) & ~on_board[mesh.faces].all(1))


def test_quantised_disparity_makes_a_side_not_a_staircase():
    """A vertical cylinder 2.5 m off, its disparity rounded to quarter pixels (a stereo
    matcher's): the grid's own cells are treads and risers; the normals over the support
    are the cylinder's."""
    w, h, f, fb = 200, 160, 800.0, 800.0 * 0.2
    u = np.arange(w) - (w - 1) / 2
    x_ray = u / f
    r, cz = 0.6, 2.5                            # radius and centre depth, metres
    a = 1 + x_ray ** 2                          # (x_ray t)^2 + (t - cz)^2 = r^2, t = z
    disc = (2 * cz) ** 2 - 4 * a * (cz ** 2 - r ** 2)
    with np.errstate(invalid="ignore"):
        zc = (2 * cz - np.sqrt(disc)) / (2 * a)
    d = np.round(4.0 * fb / zc) / 4.0           # quarter-pixel disparities
    z = np.broadcast_to(fb / d, (h, w)).copy()
    k = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
    steps = DepthSteps(relative=0.0, disparity_fb=fb, disparity_px=0.25)
    side = np.isfinite(z)
    for model, most in (("surface", 0.05), ("grid", None)):
        mesh, pixel = depth_mesh_pixels(np.where(side, z, np.nan), k, model=model, steps=steps)
        p = mesh.positions.astype(np.float64)
        true_n = np.stack([p[:, 0], np.zeros(len(p)), p[:, 2] - cz], 1)
        true_n /= np.linalg.norm(true_n, axis=1, keepdims=True)
        err = np.degrees(np.arccos(np.clip(np.sum(mesh.normals * true_n, 1), -1, 1)))
        inner = np.abs(p[:, 0]) < 0.3                # away from the limbs
        if most is None:
            assert np.mean(err[inner] > 20) > 0.2    # the staircase the grid gives
        else:
            assert np.mean(err[inner] > 20) < most, np.mean(err[inner] > 20)


# --- depth that is wrong but looks right ----------------------------------------------------------

def test_millimetres_saved_as_float_are_warned_about(tmp_path):
    np.save(tmp_path / "d.npy", np.full((20, 30), 3500.0, np.float32))
    with pytest.warns(SnowcoverWarning, match=r"d\.npy.*--depth-scale 0\.001"):
        read_depth(tmp_path / "d.npy")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.nanmax(read_depth(tmp_path / "d.npy", depth_scale=0.001)) == pytest.approx(3.5)


def test_saturated_16_bit_depth_is_no_data_and_said(tmp_path):
    a = np.full((20, 30), 2000, np.uint16)
    a[:, :22] = 65535                             # 73 % saturated
    Image.fromarray(a).save(tmp_path / "d.png")
    with pytest.warns(SnowcoverWarning, match=r"73% of the pixels are 65535"):
        z = read_depth(tmp_path / "d.png")
    assert np.isnan(z[:, :22]).all() and np.allclose(z[:, 22:], 2.0)


def test_depth_beyond_any_camera_is_one_error(tmp_path):
    np.save(tmp_path / "d.npy", np.full((20, 30), 1e30, np.float32))
    with pytest.raises(InputError, match=r"every depth is beyond 100 km"):
        read_depth(tmp_path / "d.npy")


def test_a_typo_in_K_json_is_one_error_that_says_what_was_meant(tmp_path):
    (tmp_path / "K.json").write_text(json.dumps({"fx": 100, "fy": 100, "cx": 14.5, "cy": 9.5, "widht": 30}))
    with pytest.raises(InputError, match=r'unknown key "widht" \(did you mean "width"\?\)'):
        read_intrinsics(tmp_path / "K.json", (30, 20))


def test_a_K_made_for_another_image_size_is_warned_about(tmp_path):
    (tmp_path / "K.json").write_text(json.dumps({"fx": 500, "fy": 500, "cx": 319.5, "cy": 239.5}))
    with pytest.warns(SnowcoverWarning, match=r"another image size; it is the centre of a 640×480 image"):
        read_intrinsics(tmp_path / "K.json", (1280, 960))


def test_the_command_refuses_depth_beyond_any_camera_in_one_line(tmp_path, capsys):
    Image.fromarray(np.zeros((20, 30, 3), np.uint8)).save(tmp_path / "p.png")
    np.save(tmp_path / "d.npy", np.full((20, 30), 1e30, np.float32))
    out = tmp_path / "o.png"
    rc, _, err = run(capsys, "photo", str(tmp_path / "p.png"), "--depth", str(tmp_path / "d.npy"), "--fov", "50",
                     "-o", str(out))
    assert_user_error(rc, err, out, "d.npy", "every depth is beyond")


# --- --up auto with no ground in view ------------------------------------------------------------

@pytest.mark.gl
def test_a_model_photographed_with_no_ground_is_not_snowed_on_its_side(renderer):
    """A van-sized box alone (no ground), the camera level, a little above its roof: RANSAC's
    plane is its side; --up auto says so and draws with a level camera's up instead."""
    import trimesh
    from test_photo_geometry import K as K_SMALL, camera_to_world, ray_cast_depth

    van = trimesh.creation.box(extents=(4.0, 1.8, 2.0))
    van.apply_translation((0.0, 0.9, -5.0))
    rot = camera_to_world(12.0)
    depth, world = ray_cast_depth(van, rot, np.array([0.0, 2.4, 0.0]))
    photo = np.full(depth.shape + (3,), 128, np.uint8)
    with pytest.warns(SnowcoverWarning, match=r"found no ground.*give --up"):
        shot = make(photo, depth, K_SMALL, "auto")
    assert shot.up_rejected is not None and np.allclose(shot.up, (0.0, -1.0, 0.0))
    renderer.resize(shot.size)
    frame = renderer.render(shot.scene, shot.camera, QUIET)
    roof = np.abs(world[..., 1] - 1.8) < 1e-3
    side = np.abs(world[..., 2] + 4.0) < 1e-3
    assert roof.sum() > 100 and side.sum() > 100
    assert np.mean(frame.snow[roof & frame.mask] >= 0.5) > 0.9
    assert np.mean(frame.snow[side & frame.mask] >= 0.5) < 0.05       # (its top edge meets the roof)
