"""The photo path's core: K's projection, the y-up world, unlit surfaces, the composite, the
command's bad input. Truth against rays is in test_photo_truth.py."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from PIL import Image

from helpers import assert_user_error, run
from snowcover import Mesh, Scene, SnowParams
from snowcover.camera import look_at
from snowcover.photo.camera import PhotoCamera, projection_from_K
from snowcover.photo.composite import fill_seams, snowy_photo
from snowcover.photo.rgbd import depth_mesh_pixels
from snowcover.photo.shot import make, world_from_camera
from test_photo_geometry import K, H, W, camera_to_world, floor, ray_cast_depth

EYE = np.array([0.0, 1.5, 0.0])
PITCH_DEG = 25.0          # the camera looks this far below the horizon
SLAB_Y = 0.6              # height of the slab over the floor, metres (its top seen 77° from its normal)


def test_projection_puts_each_point_on_its_pixel():
    k = np.array([[210.0, 0.0, 70.3], [0.0, 190.0, 40.8], [0.0, 0.0, 1.0]])  # off-centre, fx != fy
    size = (150, 90)
    rng = np.random.default_rng(3)
    rot = camera_to_world(10.0, 5.0)
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, (0.5, 1.0, 2.0)
    cam = PhotoCamera.from_pose(k, size, pose, near=0.1, far=100.0)
    cam_pts = np.column_stack([rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50), rng.uniform(2, 9, 50)])
    world = cam_pts @ rot.T + pose[:3, 3]
    clip = (cam.projection(size[0] / size[1]) @ cam.view() @ np.column_stack([world, np.ones(50)]).T).T
    ndc = clip[:, :2] / clip[:, 3:]
    u = (ndc[:, 0] + 1) / 2 * size[0] - 0.5     # back to OpenCV pixel coordinates
    v = (1 - ndc[:, 1]) / 2 * size[1] - 0.5
    uv = (cam_pts @ k.T)[:, :2] / cam_pts[:, 2:]
    assert np.allclose(np.column_stack([u, v]), uv, atol=1e-6)
    assert np.allclose(cam.camera_to_world(), pose, atol=1e-9)
    # the depth rows are any camera's: far and near map to +1 and -1
    m = projection_from_K(k, size, 0.1, 100.0)
    for z, ndc_z in ((-0.1, -1.0), (-100.0, 1.0)):
        p = m @ np.array([0.0, 0.0, z, 1.0])
        assert p[2] / p[3] == pytest.approx(ndc_z)


@pytest.mark.parametrize("up", [(0.0, -1.0, 0.0), (0.3, -0.9, -0.2), (0.0, -0.2, -1.0)])
def test_the_world_is_up_along_up_and_levelled_forward(up):
    r = world_from_camera(up)
    assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    assert np.allclose(r @ (np.asarray(up) / np.linalg.norm(up)), (0.0, 1.0, 0.0))
    fwd = r @ np.array([0.0, 0.0, 1.0])
    assert fwd[2] < 0 and abs(fwd[0]) < 1e-12          # forward looks along -z, no sideways turn
    if up == (0.0, -1.0, 0.0):
        assert np.allclose(r, np.diag([1.0, -1.0, -1.0]))


@pytest.fixture(scope="module")
def wall_and_floor():
    """RGB-D of a floor and a wall facing the camera (and a slab hanging over the floor),
    ray-cast; a noisy colour photo."""
    wall = trimesh.creation.box(extents=(40.0, 6.0, 0.2))
    wall.apply_translation((0.0, 3.0, -9.0))
    slab = trimesh.creation.box(extents=(1.6, 0.1, 1.0))
    slab.apply_translation((0.0, SLAB_Y, -4.0))
    rot = camera_to_world(PITCH_DEG)
    depth, world = ray_cast_depth(trimesh.util.concatenate([floor(), wall, slab]), rot, EYE)
    photo = np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)
    return depth, world, rot, photo


def draw(renderer, shot, **params):
    """The shot drawn at its own size by the session renderer (resized, then put back)."""
    size = renderer.size
    renderer.resize(shot.size)
    try:
        return fill_seams(renderer.render(shot.scene, shot.camera, SnowParams(thickness=0.0, **params)),
                          shot.depth)
    finally:
        renderer.resize(size)


def test_the_render_is_the_photo_pixel_for_pixel(wall_and_floor, renderer):
    depth, world, rot, photo = wall_and_floor
    up_cam = rot.T @ np.array([0.0, 1.0, 0.0])
    shot = make(photo, depth, K, up_cam)
    frame = draw(renderer, shot)
    seen = np.isfinite(depth)
    # every pixel the mesh has a vertex at is drawn (its seams filled by fill_seams), and
    # hardly anything else: pixels with depth but no cell (lines thinner than a cell) stay
    # bare, but for a corner of a silhouette the seam fill takes from its own surface
    _, pixel = depth_mesh_pixels(depth, K)
    meshed = np.zeros(H * W, bool)
    meshed[pixel] = True
    meshed = meshed.reshape(H, W)
    assert not np.any(meshed & ~frame.mask)
    assert np.count_nonzero(frame.mask & ~meshed) <= 1e-3 * H * W
    assert meshed.sum() > 0.99 * seen.sum()
    # the frame's depth along the axis is the photo's own depth, pixel for pixel
    err = np.abs(frame.depth - depth)[seen & frame.mask] / depth[seen & frame.mask]
    assert np.percentile(err, 99) < 1e-3
    # the up found for the world: the floor's normal is world +y
    floor_px = np.abs(world[..., 1]) < 1e-3
    ny = frame.normal[floor_px & frame.mask][:, 1]
    assert np.percentile(ny, 1) > 0.999 and ny.min() > 0.99    # (within 8° where it meets the wall)


def test_no_snow_leaves_the_photos_bytes_and_snow_lies_on_the_floor(wall_and_floor, renderer):
    depth, world, rot, photo = wall_and_floor
    shot = make(photo, depth, K, rot.T @ np.array([0.0, 1.0, 0.0]))
    frame = draw(renderer, shot)
    out = snowy_photo(frame, photo)
    bare = frame.snow == 0
    assert np.array_equal(out[bare], photo[bare])
    wall_px = (np.abs(world[..., 2] + 8.9) < 1e-3) & (world[..., 1] > 0.2)
    open_floor = (np.abs(world[..., 1]) < 1e-3) & (world[..., 2] > -3.0)
    assert frame.snow[wall_px].max() < 0.05                     # a vertical face gets none
    assert np.mean(frame.snow[open_floor] > 0.5) > 0.95
    assert np.mean(np.any(out[open_floor] != photo[open_floor], axis=-1)) > 0.95
    under = (np.abs(world[..., 1]) < 1e-3) & (np.abs(world[..., 0]) < 0.5) & (np.abs(world[..., 2] + 4.0) < 0.3)
    assert under.sum() > 10 and frame.snow[under].max() < 0.1   # the slab shelters the floor under it


def test_excluded_pixels_get_no_snow_and_block_no_sky(wall_and_floor, renderer):
    depth, world, rot, photo = wall_and_floor
    slab_px = (np.abs(world[..., 1] - SLAB_Y) < 0.1) & (world[..., 2] > -4.6)
    under = (np.abs(world[..., 1]) < 1e-3) & (np.abs(world[..., 0]) < 0.5) & (np.abs(world[..., 2] + 4.0) < 0.3)
    shot = make(photo, depth, K, rot.T @ np.array([0.0, 1.0, 0.0]), exclude=slab_px)
    frame = draw(renderer, shot)
    out = snowy_photo(frame, photo)
    assert slab_px.sum() > 10
    assert np.array_equal(out[slab_px], photo[slab_px]) and frame.snow[slab_px].max() == 0.0
    assert np.mean(frame.snow[under] > 0.5) > 0.9               # nothing over the floor any more


@pytest.mark.parametrize("shading", ["deferred", "forward"])
def test_an_unlit_surface_shows_its_colour_as_it_is(shading, renderer):
    colour = (0.7, 0.2, 0.05)
    wall = Mesh([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], [[0, 1, 2], [0, 2, 3]],
                colors=(*colour, 1.0), unlit=True)
    lit = Mesh(wall.positions, wall.faces, colors=(*colour, 1.0))
    cam = PhotoCamera.from_pose(np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]]), (64, 48),
                                np.linalg.inv(look_at((0, 0, 3), (0, 0, 0))) @ np.diag([1.0, -1.0, -1.0, 1.0]))
    size = renderer.size
    renderer.resize((64, 48))
    try:
        flat = renderer.render(Scene([wall]), cam, SnowParams(shading=shading))
        shaded = renderer.render(Scene([lit]), cam, SnowParams(shading=shading))
    finally:
        renderer.resize(size)
    inside = flat.mask
    assert inside.mean() > 0.3
    assert np.abs(flat.color[inside] - colour).max() < 0.01     # the vertical wall has no snow
    assert np.abs(shaded.color[inside] - colour).max() > 0.05   # the same wall lit is not its colour


# --- the command ------------------------------------------------------------------------------
@pytest.fixture()
def photo_files(tmp_path, wall_and_floor):
    depth, _, _, photo = wall_and_floor
    Image.fromarray(photo).save(tmp_path / "p.png")
    np.save(tmp_path / "d.npy", depth.astype(np.float32))
    (tmp_path / "K.json").write_text(json.dumps({"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}))
    return tmp_path


@pytest.mark.gl
def test_the_command_writes_the_snowy_photo_and_its_aovs(photo_files, capsys):
    d = photo_files
    rc, out, err = run(capsys, "photo", str(d / "p.png"), "--depth", str(d / "d.npy"), "--intrinsics",
                       str(d / "K.json"), "--up", "auto", "-o", str(d / "o.png"), "--aov", str(d / "aov"))
    assert rc in (0, None), err
    assert "up found:" in out and "to back-project" in out and "for the sky map" in out
    snowy = np.asarray(Image.open(d / "o.png"))
    snow = np.load(d / "aov" / "snow.npy")
    assert snowy.shape == (H, W, 3) and snow.shape == (H, W)
    assert np.load(d / "aov" / "normal.npy").shape == (H, W, 3)
    assert np.load(d / "aov" / "thickness.npy").max() == pytest.approx(0.05, rel=0.05)   # the photo's 5 cm
    mask = np.asarray(Image.open(d / "aov" / "mask.png"))
    assert np.array_equal(mask == 255, snow >= 0.5)
    photo = np.asarray(Image.open(d / "p.png"))
    assert np.array_equal(snowy[snow == 0], photo[snow == 0])
    cam = json.loads((d / "aov" / "camera.json").read_text())
    assert cam["up_auto"]["angle_deg"] == pytest.approx(PITCH_DEG, abs=1.0)


def _bad(capsys, d, *extra, needles):
    out = d / "o.png"
    rc, _, err = run(capsys, "photo", str(d / "p.png"), "--depth", str(d / "d.npy"), "-o", str(out), *extra)
    assert_user_error(rc, err, out, *needles)


def test_a_depth_of_another_size_is_one_line(photo_files, capsys):
    np.save(photo_files / "d.npy", np.ones((H, W + 1), np.float32))
    _bad(capsys, photo_files, "--fov", "50", needles=("d.npy", f"{W + 1}×{H}"))


def test_a_K_that_does_not_fit_is_one_line(photo_files, capsys):
    (photo_files / "K.json").write_text(json.dumps({"fx": 100, "fy": 100, "cx": 500, "cy": 60}))
    _bad(capsys, photo_files, "--intrinsics", str(photo_files / "K.json"), needles=("K.json", "principal point", "160×120"))


def test_an_all_empty_depth_is_one_line(photo_files, capsys):
    np.save(photo_files / "d.npy", np.zeros((H, W), np.float32))
    _bad(capsys, photo_files, "--fov", "50", needles=("d.npy", "no"))


def test_disparity_needs_its_calibration(photo_files, capsys):
    _bad(capsys, photo_files, "--fov", "50", "--disparity", "--focal", "100", needles=("--baseline",))


def test_an_exclusion_mask_of_another_size_is_one_line(photo_files, capsys):
    Image.fromarray(np.zeros((H, W + 3), np.uint8)).save(photo_files / "m.png")
    _bad(capsys, photo_files, "--fov", "50", "--exclude", str(photo_files / "m.png"), needles=("m.png", "mask"))


def test_the_lifted_snow_reaches_the_images_border(wall_and_floor, renderer):
    """Method 1 lifts the floor 5 cm: without the mesh continued past the border, the
    bottom rows would look under its lifted edge and show the bare photo."""
    depth, _, rot, photo = wall_and_floor
    shot = make(photo, depth, K, rot.T @ np.array([0.0, 1.0, 0.0]))
    size = renderer.size
    renderer.resize(shot.size)
    try:
        frame = fill_seams(renderer.render(shot.scene, shot.camera, SnowParams(thickness=0.05)), shot.depth)
    finally:
        renderer.resize(size)
    bottom = frame.snow[-4:]
    assert frame.mask[-4:].all() and np.mean(bottom > 0.5) > 0.95
    assert np.all(np.any(snowy_photo(frame, photo)[-4:] != photo[-4:], axis=-1).mean(axis=1) > 0.9)


def test_the_library_loads_a_photo_the_renderer_draws_like_any_scene(photo_files, renderer):
    import snowcover

    d = photo_files
    scene, camera = snowcover.photo.load(d / "p.png", d / "d.npy", d / "K.json", up="auto")
    assert isinstance(scene, snowcover.Scene) and camera.size == (W, H)
    size = renderer.size
    renderer.resize(camera.size)
    try:
        frame = renderer.render(scene, camera, snowcover.SnowParams(thickness=0.05))
    finally:
        renderer.resize(size)
    assert isinstance(frame, snowcover.Frame) and frame.size == (W, H)
    photo = np.asarray(Image.open(d / "p.png"))
    snowy = snowcover.photo.snowy_photo(frame, photo)
    assert np.array_equal(snowy[frame.snow == 0], photo[frame.snow == 0])
    assert frame.snow[frame.mask].mean() > 0.3                  # the floor is most of the picture
