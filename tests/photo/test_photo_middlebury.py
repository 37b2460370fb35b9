"""Snow on a real RGB-D photograph: the Middlebury 2014 motorcycle (scikit-image's
``stereo_motorcycle``, 741×500, ground-truth disparity), through the photo path with
up found by RANSAC (issue 22 item 5).

Where snow must lie and where it must not was read off the photo (pixel boxes: rows, then
columns, top row first): the seat, the tank's top and the open floor hold snow; the side
cover under the seat and the rear tyre's side are vertical and hold none, and so does
every pixel whose normal is level to within the slide limit.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

skimage_data = pytest.importorskip("skimage.data", reason="the motorcycle is scikit-image's (the 'photo' extra)")

from helpers import run
from snowcover import SnowParams
from snowcover.formats.depth import depth_from_disparity
from snowcover.photo import shot as photo_shot
from snowcover.photo.edges import DepthSteps
from snowcover.photo.composite import DEFAULT_MASK_THRESHOLD, camera_normals, fill_seams, snowy_photo
from snowcover.renderer import Renderer

# The calibration of the down-sampled images, from stereo_motorcycle's docstring.
FOCAL_PX = 994.978                 # focal length, pixels
CX_PX, CY_PX = 311.193, 254.877    # principal point, pixels
DOFFS_PX = 31.086                  # the principal points' x difference, pixels
BASELINE_MM = 193.001              # stereo baseline, millimetres
MM = 0.001                         # metres per millimetre
K = np.array([[FOCAL_PX, 0.0, CX_PX], [0.0, FOCAL_PX, CY_PX], [0.0, 0.0, 1.0]])
SNOW_DEPTH_M = 0.05                # full-coverage snow depth, metres (the photo command's default)
PARAMS = SnowParams(thickness=SNOW_DEPTH_M)
#: The disparity's precision, as the photo command takes it for --disparity (edges.DepthSteps).
STEPS = DepthSteps(relative=0.0, disparity_fb=FOCAL_PX * BASELINE_MM * MM)
SNOWY = DEFAULT_MASK_THRESHOLD     # coverage at or above which a pixel is snow, [0, 1]

#: Boxes (row from, row to, column from, column to), pixels, read off the photo.
#: (The tank top's front, columns 400 to 430, lies under the handlebar and its cables: the
#: photo's unseen matter behind them, photo/unseen.py, shelters it.)
SNOWY_BOXES = {"seat": (165, 185, 170, 290), "tank top": (164, 178, 430, 468),
               "floor, front left": (400, 460, 20, 110), "floor, right": (300, 380, 700, 735)}
BARE_BOXES = {"side cover": (270, 300, 290, 330), "rear tyre's side": (280, 340, 125, 145)}
#: Share of a snowy box's pixels with coverage >= SNOWY, at least; mean coverage of a bare
#: box, at most ([0, 1] both).
MIN_SNOWY_SHARE, MAX_BARE_MEAN = 0.85, 0.05
#: A face steeper than the slide limit holds no snow (SnowParams.slide = repose), so a
#: normal within 90° - slide_limit_deg of level gets coverage 0, exactly.
STEEP_DEG = 90.0 - PARAMS.slide_limit_deg
#: Near-vertical faces, normal within this many degrees of level: what snow they get is
#: the thin cos θ of slopes of 70° to 75° and its noise; mean coverage at most NEAR_VERTICAL_MEAN.
NEAR_VERTICAL_DEG, NEAR_VERTICAL_MEAN = 20.0, 0.1
#: --up auto's answer: the floor's normal, this close (degrees) to the camera's -y, and
#: holding at least this share of the points below the horizon.
MAX_TILT_DEG, MIN_FLOOR_SHARE = 30.0, 0.4


@pytest.fixture(scope="module")
def motorcycle():
    """(image (500, 741, 3) uint8, disparity (500, 741) float32 px, inf where unknown, depth m)."""
    left, _, disparity = skimage_data.stereo_motorcycle()
    depth = depth_from_disparity(disparity, FOCAL_PX, BASELINE_MM, DOFFS_PX, unit_m=MM)
    return left, disparity, depth


@pytest.fixture(scope="module")
def drawn(motorcycle):
    image, _, depth = motorcycle
    shot = photo_shot.make(image, depth, K, up="auto", steps=STEPS)
    r = Renderer(shot.size)
    frame = fill_seams(r.render(shot.scene, shot.camera, PARAMS), shot.depth, shot.stride)   # as the command
    r.release()
    return shot, frame


def box(a: np.ndarray, rows_cols) -> np.ndarray:
    r0, r1, c0, c1 = rows_cols
    return a[r0:r1, c0:c1]


def test_depth_from_the_disparity_is_a_garage(motorcycle):
    image, disparity, depth = motorcycle
    assert image.shape == (500, 741, 3) and depth.shape == (500, 741)
    known = np.isfinite(depth)
    assert np.array_equal(known, np.isfinite(disparity))
    assert 0.85 < known.mean() < 1.0
    # Z = F B / (d + doffs): the bike 2 to 3 m away, the back wall within 5.5 m
    assert np.allclose(depth[known], FOCAL_PX * BASELINE_MM * MM / (disparity[known] + DOFFS_PX), rtol=1e-6)
    assert 2.0 < np.nanmin(depth) and np.nanmax(depth) < 5.5
    assert 2.0 < np.nanmedian(box(depth, SNOWY_BOXES["seat"])) < 3.0


@pytest.mark.gl
def test_up_is_found_from_the_floor(drawn):
    shot, _ = drawn
    share, tilt = shot.up_found
    assert tilt < MAX_TILT_DEG and share > MIN_FLOOR_SHARE
    assert math.degrees(math.acos(-shot.up[1])) == pytest.approx(tilt, abs=1e-6)
    # the floor in front is level in the photo's world: its normals are up
    floor = box(drawn[1].normal, SNOWY_BOXES["floor, front left"])
    assert np.median(floor[..., 1]) > math.cos(math.radians(3.0))


@pytest.mark.gl
@pytest.mark.parametrize("name", list(SNOWY_BOXES))
def test_snow_lies_on_the_seat_the_tank_and_the_floor(drawn, name):
    snow = box(drawn[1].snow, SNOWY_BOXES[name])
    assert np.mean(snow >= SNOWY) >= MIN_SNOWY_SHARE, (name, float(np.mean(snow >= SNOWY)))


@pytest.mark.gl
@pytest.mark.parametrize("name", list(BARE_BOXES))
def test_no_snow_on_the_vertical_side_cover_and_tyre(drawn, name):
    shot, frame = drawn
    snow = box(frame.snow, BARE_BOXES[name])
    assert box(frame.mask, BARE_BOXES[name]).mean() > 0.9      # it is drawn, and bare
    level = np.abs(box(camera_normals(frame, shot.rotation), BARE_BOXES[name]) @ shot.up)
    assert np.median(level) < math.sin(math.radians(NEAR_VERTICAL_DEG))   # it is vertical
    assert snow.mean() <= MAX_BARE_MEAN, (name, float(snow.mean()))


@pytest.mark.gl
def test_vertical_faces_hold_no_snow(drawn):
    shot, frame = drawn
    level = np.abs(frame.normal @ np.array([0.0, 1.0, 0.0]))   # |n · up|, world y up
    steep = frame.mask & (level < math.sin(math.radians(STEEP_DEG)))
    near = frame.mask & (level < math.sin(math.radians(NEAR_VERTICAL_DEG)))
    assert steep.mean() > 0.1                                   # the bike, the shelves, the walls
    print(f"\nmotorcycle: {steep.mean():.1%} of pixels within {STEEP_DEG:g}° of vertical, max coverage "
          f"{frame.snow[steep].max():.3f}; within {NEAR_VERTICAL_DEG:g}°: mean {frame.snow[near].mean():.3f}; "
          f"up {shot.up_found[1]:.1f}° from level, the floor {shot.up_found[0]:.0%} of the points below")
    assert frame.snow[steep].max() < 1e-3                       # (float rounding, not snow)
    assert frame.snow[near].mean() < NEAR_VERTICAL_MEAN
    # and the up-facing rest is mostly snowy, so the vertical ones are not bare by accident
    up_facing = frame.mask & (frame.normal[..., 1] > math.cos(math.radians(30.0)))
    assert np.mean(frame.snow[up_facing] >= SNOWY) > 0.7


@pytest.mark.gl
def test_the_snowy_photo_keeps_the_photo_where_no_snow_lies(motorcycle, drawn):
    image = motorcycle[0]
    frame = drawn[1]
    out = snowy_photo(frame, image)
    bare = frame.snow == 0.0
    assert 0.2 < bare.mean() < 0.8
    assert np.array_equal(out[bare], image[bare])
    assert np.mean(np.any(out[~bare] != image[~bare], axis=-1)) > 0.5


@pytest.mark.gl
def test_the_photo_command_writes_the_snowy_photo_and_its_aovs(tmp_path, capsys, motorcycle, drawn):
    image, disparity, _ = motorcycle
    Image.fromarray(image).save(tmp_path / "left.png")
    np.save(tmp_path / "disp.npy", disparity)
    (tmp_path / "K.json").write_text(json.dumps({"fx": FOCAL_PX, "fy": FOCAL_PX, "cx": CX_PX, "cy": CY_PX}))
    out, aov = tmp_path / "snowy.png", tmp_path / "aov"
    rc, stdout, err = run(capsys, "photo", tmp_path / "left.png", "--depth", tmp_path / "disp.npy",
                          "--disparity", "--focal", FOCAL_PX, "--baseline", BASELINE_MM * MM, "--doffs", DOFFS_PX,
                          "--intrinsics", tmp_path / "K.json", "--up", "auto", "--aov", aov, "-o", out)
    assert rc == 0, err
    assert "up found" in stdout and str(out) in stdout
    h, w = image.shape[:2]
    assert sorted(p.name for p in aov.iterdir()) == ["camera.json", "mask.png", "normal.npy", "snow.npy",
                                                     "thickness.npy"]
    snow, thickness, normal = (np.load(aov / f"{n}.npy") for n in ("snow", "thickness", "normal"))
    assert snow.shape == (h, w) and thickness.shape == (h, w) and normal.shape == (h, w, 3)
    assert snow.dtype == thickness.dtype == normal.dtype == np.float32
    with Image.open(aov / "mask.png") as m:
        mask = np.asarray(m)
    assert mask.shape == (h, w) and mask.dtype == np.uint8
    assert np.array_equal(mask == 255, snow >= SNOWY) and set(np.unique(mask)) <= {0, 255}
    assert 0.0 <= snow.min() and snow.max() <= 1.0 and thickness.max() <= SNOW_DEPTH_M * (1 + 1e-4)  # float32
    seen = np.linalg.norm(normal, axis=-1) > 0
    assert np.allclose(np.linalg.norm(normal[seen], axis=-1), 1.0, atol=1e-3)
    cam = json.loads((aov / "camera.json").read_text())
    assert np.allclose(cam["K"], K) and (cam["width"], cam["height"]) == (w, h)
    assert np.allclose(cam["up_camera"], drawn[0].up) and "up_auto" in cam
    # the command is the library: the same snow, the same picture
    shot, frame = drawn
    assert np.allclose(snow, np.where(frame.mask, frame.snow, 0.0), atol=1e-6)
    with Image.open(out) as o:
        assert np.array_equal(np.asarray(o.convert("RGB")), snowy_photo(frame, image))
