"""`snowcover drive` on a recorded street (tests/drive/conftest.py): the road's returns open to
the sky rise by the snow's depth and become snow; under the canopy and the bridge they stay;
walls, cars and every other return keep what they were; the images' masks agree with the
sweeps; the output is the layout it came in, one return out per return in."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from drive_helpers import DEPTH_M, FRAMES
from snowcover.demo.street import BRIDGE_M, CANOPY_M, open_road, under_shelter
from snowcover.drive import kitti
from snowcover.drive.log import read_drive
from snowcover.drive.record import street_poses
from snowcover.params import SnowParams

pytest.importorskip("open3d", reason="the sweeps are fused by open3d's TSDF (the 'drive' extra)")
pytestmark = pytest.mark.gl

ROAD, WALL, MOVING_CAR, PARKED_CAR, SNOW = 40, 50, 252, 10, 111
#: The soft rim under a shelter's edge the method puts there on purpose (rim = blocker):
#: the highest shelter's height × tan(fall_spread_deg), plus the drive's ring radius (m).
RIM_M = max(CANOPY_M, BRIDGE_M) * math.tan(math.radians(SnowParams().fall_spread_deg)) + 0.3
#: Returns this far from the road's edge, a shelter or a car count as open (m).
OPEN_MARGIN_M = 0.5
FETCHED = Path(__file__).resolve().parents[1] / "data" / "fetched"


def frames(log, out):
    """Per frame: (input xyzi, output xyzi, input labels, output labels, world (y up) points in, out)."""
    poses = street_poses(FRAMES)
    for i in range(FRAMES):
        stem = f"{i:06d}"
        a = kitti.read_sweep(log / "velodyne" / f"{stem}.bin")
        b = kitti.read_sweep(out / "velodyne" / f"{stem}.bin")
        la = kitti.read_label_file(log / "labels" / f"{stem}.label", len(a))
        lb = kitti.read_label_file(out / "labels" / f"{stem}.label", len(b))
        R, t = poses[i][:3, :3], poses[i][:3, 3]
        yield i, a, b, la, lb, a[:, :3] @ R.T + t, b[:, :3] @ R.T + t


def project(log, xyz, size):
    """Pixels (u, v) and whether they are in the image, of Velodyne-frame points through calib.txt."""
    calib = kitti.read_calib(log / "calib.txt")
    cam0 = np.column_stack([xyz, np.ones(len(xyz))]) @ calib["Tr"].T
    uvw = cam0 @ calib["P2"].T
    with np.errstate(divide="ignore", invalid="ignore"):
        u, v = np.round(uvw[:, 0] / uvw[:, 2]).astype(np.int64), np.round(uvw[:, 1] / uvw[:, 2]).astype(np.int64)
    inside = (cam0[:, 2] > 0.5) & (u >= 0) & (v >= 0) & (u < size[0]) & (v < size[1])
    return u, v, inside


def test_every_return_comes_out_once_in_its_order_and_the_rest_is_untouched(snowy_street):
    log, out, _ = snowy_street
    for _, a, b, la, lb, wa, wb in frames(log, out):
        assert a.shape == b.shape
        moved = np.any(a[:, :3] != b[:, :3], axis=1)
        # a moved return stays on its beam, nearer the sensor
        ra, rb = np.linalg.norm(a[:, :3], axis=1), np.linalg.norm(b[:, :3], axis=1)
        cos = np.einsum("ij,ij->i", a[moved, :3], b[moved, :3]) / (ra[moved] * rb[moved])
        assert np.all(cos > 1 - 1e-6) and np.all(rb[moved] < ra[moved])
        # the others keep position, intensity, class and instance to the bit
        assert np.array_equal(a[~moved], b[~moved]) and np.array_equal(la[~moved], lb[~moved])
        # a return becomes snow only where it moved; snow has instance 0
        snow = (lb & kitti.CLASS_MASK) == SNOW
        assert not np.any(snow & ~moved) and np.all(lb[snow] >> kitti.INSTANCE_SHIFT == 0)


def test_open_road_rises_by_the_snow_and_is_labelled_snow(snowy_street):
    log, out, _ = snowy_street
    rise_ok, snow = [], []
    for _, a, b, la, lb, wa, wb in frames(log, out):
        road = ((la & kitti.CLASS_MASK) == ROAD) & open_road(wa[:, 0], wa[:, 2], OPEN_MARGIN_M)
        rise_ok.append(np.abs((wb[road, 1] - wa[road, 1]) - DEPTH_M) <= 0.15 * DEPTH_M)
        snow.append((lb[road] & kitti.CLASS_MASK) == SNOW)
    rise_ok, snow = np.concatenate(rise_ok), np.concatenate(snow)
    assert len(rise_ok) > 50_000
    assert rise_ok.mean() >= 0.90 and snow.mean() >= 0.90, (rise_ok.mean(), snow.mean())


def test_road_under_the_canopy_and_the_bridge_stays_bare_and_keeps_its_class(snowy_street):
    log, out, _ = snowy_street
    kept, blocked = [], []
    for _, a, b, la, lb, wa, wb in frames(log, out):
        under = ((la & kitti.CLASS_MASK) == ROAD) & under_shelter(wa[:, 0], wa[:, 2], RIM_M)
        # a grazing beam bound for the sheltered road may meet the open snow before the shelter's
        # edge: it then returns from there (rightly), and is no longer a return of the road under it
        still = under & under_shelter(wb[:, 0], wb[:, 2], RIM_M)
        kept.append(((wb[still, 1] - wa[still, 1]) <= 0.01) & (lb[still] == la[still]))
        blocked.append(~still[under])
    kept, blocked = np.concatenate(kept), np.concatenate(blocked)
    assert len(kept) > 5_000
    assert kept.mean() >= 0.95, kept.mean()
    assert blocked.mean() < 0.15, blocked.mean()


def test_walls_and_cars_keep_their_classes(snowy_street):
    log, out, _ = snowy_street
    walls, moving, parked = [], [], []
    for _, a, b, la, lb, wa, wb in frames(log, out):
        cls = la & kitti.CLASS_MASK
        wall = (cls == WALL) & (wa[:, 1] > 2 * DEPTH_M)     # above the snow piled at its foot
        walls.append(lb[wall] == la[wall])
        car = cls == MOVING_CAR
        moving.append(np.array_equal(lb[car], la[car]) and np.array_equal(a[car], b[car]))
        here = cls == PARKED_CAR
        parked.append(lb[here] & kitti.CLASS_MASK)
    assert np.concatenate(walls).mean() >= 0.99
    assert all(moving)  # not in the fused surface: its returns keep everything
    parked = np.concatenate(parked)
    # the parked car is in the fused surface: snow on its roof, its own class (and instance) on its sides
    assert set(np.unique(parked)) == {PARKED_CAR, SNOW} and 0.05 < np.mean(parked == SNOW) < 0.8


def test_the_masks_snow_the_open_road_not_the_sheltered_and_agree_with_the_sweeps(snowy_street):
    log, out, _ = snowy_street
    size = read_drive(log).size
    open_px, sheltered_px, snow_on_mask = [], [], []
    for i, a, b, la, lb, wa, wb in frames(log, out):
        mask = np.asarray(Image.open(out / "mask_2" / f"{i:06d}.png")) == 255
        road = (la & kitti.CLASS_MASK) == ROAD
        u, v, inside = project(log, a[:, :3].astype(np.float64), size)
        op = road & inside & open_road(wa[:, 0], wa[:, 2], OPEN_MARGIN_M)
        sh = road & inside & under_shelter(wa[:, 0], wa[:, 2], RIM_M) & under_shelter(wb[:, 0], wb[:, 2], RIM_M)
        open_px.append(mask[v[op], u[op]])
        sheltered_px.append(mask[v[sh], u[sh]])
        u, v, inside = project(log, b[:, :3].astype(np.float64), size)
        snow = ((lb & kitti.CLASS_MASK) == SNOW) & inside
        snow_on_mask.append(mask[v[snow], u[snow]])
    open_px, sheltered_px, snow_on_mask = map(np.concatenate, (open_px, sheltered_px, snow_on_mask))
    assert len(open_px) > 10_000 and len(sheltered_px) > 1_000
    assert open_px.mean() >= 0.90 and sheltered_px.mean() <= 0.10, (open_px.mean(), sheltered_px.mean())
    assert snow_on_mask.mean() >= 0.90, snow_on_mask.mean()


def test_the_car_that_drove_by_gets_no_snow_painted_over_it(snowy_street):
    """The fused surface has no moving car, so the road's snow behind it would be drawn over
    it; the frame's own returns in front of the surface keep the photo there."""
    log, out, _ = snowy_street
    size = read_drive(log).size
    on_car, seen = [], 0
    for i, a, b, la, lb, wa, wb in frames(log, out):
        mask = np.asarray(Image.open(out / "mask_2" / f"{i:06d}.png")) == 255
        u, v, inside = project(log, a[:, :3].astype(np.float64), size)
        car = ((la & kitti.CLASS_MASK) == MOVING_CAR) & inside
        on_car.append(mask[v[car], u[car]])
        seen += int(car.sum())
    assert seen > 500
    assert np.concatenate(on_car).mean() <= 0.10, np.concatenate(on_car).mean()


def test_the_output_is_the_layout_it_came_in_with_a_record(snowy_street):
    log, out, printed = snowy_street
    for name in ("calib.txt", "poses.txt", "times.txt"):
        assert (out / name).read_bytes() == (log / name).read_bytes()
    for sub in ("velodyne", "labels", "image_2", "mask_2"):
        assert len(list((out / sub).iterdir())) == FRAMES
    drive = read_drive(out)                                      # our own reader takes it as a drive
    assert len(drive) == FRAMES and drive.labelled
    doc = json.loads((out / "snow.json").read_text())
    assert doc["seed"] == 3 and doc["snow_depth"] == f"{DEPTH_M:g} m" and len(doc["frames"]) == FRAMES
    assert doc["fused_surface"]["triangles"] > 10_000 and doc["fused_surface"]["returns_left_out"] > 0
    assert sum(f["snow_returns"] for f in doc["frames"]) > 0 and "fused surface" in printed
    # the clean image is the photo wherever the snow is not
    for i in (0, FRAMES - 1):
        clean = np.asarray(Image.open(log / "image_2" / f"{i:06d}.png"))
        snowy = np.asarray(Image.open(out / "image_2" / f"{i:06d}.png"))
        mask = np.asarray(Image.open(out / "mask_2" / f"{i:06d}.png"))
        assert clean.shape == snowy.shape and 0.05 < (mask == 255).mean() < 0.95
        assert np.mean(np.abs(snowy.astype(int) - clean).sum(-1)[mask == 0] == 0) > 0.5


LASERSCAN = FETCHED / "semantic_kitti_laserscan.py"


@pytest.mark.skipif(not LASERSCAN.is_file(), reason="make fetches semantic-kitti-api's laserscan.py "
                                                    "(tests/data/fetched)")
def test_semantic_kitti_apis_own_reader_reads_the_snowy_sweeps(snowy_street):
    import importlib.util

    spec = importlib.util.spec_from_file_location("laserscan", LASERSCAN)
    laserscan = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(laserscan)
    log, out, _ = snowy_street
    colours = {k: (k % 7 * 30, k % 5 * 50, k % 3 * 80) for k in (0, 10, 40, 48, 50, 52, 111, 252)}
    for i in (0, FRAMES // 2):
        scan = laserscan.SemLaserScan(colours, project=True, H=64, W=1024, fov_up=16.6, fov_down=-16.6)
        scan.open_scan(str(out / "velodyne" / f"{i:06d}.bin"))
        scan.open_label(str(out / "labels" / f"{i:06d}.label"))
        ours = kitti.read_sweep(out / "velodyne" / f"{i:06d}.bin")
        assert np.array_equal(scan.points, ours[:, :3]) and np.array_equal(scan.remissions, ours[:, 3])
        assert np.array_equal(scan.sem_label, kitti.read_label_file(out / "labels" / f"{i:06d}.label",
                                                                   len(ours)) & kitti.CLASS_MASK)
        assert (scan.sem_label == SNOW).sum() > 100 and (scan.proj_sem_label == SNOW).sum() > 100
