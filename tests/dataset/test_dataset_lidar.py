"""Data sets with a [lidar] table: each sample's sweep over its snow, its bare twin, the mount."""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import dataset_spec, run
from snowcover.dataset import Spec, run as make
from snowcover.dataset.run import SAMPLES

pytest.importorskip("embreex")

MOUNT = [0.0, 0.25, 0.0]   # metres above the camera, levelled
#: A sensor standing in the yard (helpers.dataset_scenes: 6 m ground, 1 m box), 1 m up.
IN_THE_YARD = 'sensor = "vlp16"\nmount = "world"\norigin = [-2.0, 1.0, 0.5]\n'


def lidar_spec(tmp_path, table=IN_THE_YARD, count=2):
    return dataset_spec(tmp_path, count=count, scenes='["yard.ply"]', extra="[lidar]\n" + table)


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lidarset")
    spec = Spec.read(lidar_spec(folder))
    summary = make(spec)
    return spec, summary


@pytest.fixture(scope="module")
def on_the_camera(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lidarcam")
    spec = Spec.read(lidar_spec(folder, f'sensor = "vlp16"\norigin = {MOUNT}\nbare = false\nheight = "eye"\n'))
    make(spec)
    return spec


def test_every_sample_has_its_sweep_and_bare_twin(made):
    spec, summary = made
    assert summary["made"] == 2 and summary["failed"] == 0 and "lidar" in summary["stage_seconds"]
    for i in range(2):
        folder = spec.out + f"/{SAMPLES}/{i:06d}"
        snowy, bare = np.load(f"{folder}/lidar.npz"), np.load(f"{folder}/lidar_bare.npz")
        record = json.loads(open(f"{folder}/record.json").read())["lidar"]
        assert record["points"] == len(snowy["points"]) and record["bare_points"] == len(bare["points"])
        assert record["snow_points"] > 100 and np.count_nonzero(bare["label"] == 111) == 0
        assert record["files"] == ["lidar.npz", "lidar_bare.npz"] and "accumulated-snow" in record["labels"]["111"]
        # the snow lifts the open ground: the same rays (ring, azimuth) meet it higher
        key = lambda s: s["ring"].astype(np.int64) * 100_000 + np.rint(s["azimuth"] * 100).astype(np.int64)
        common, a, b = np.intersect1d(key(snowy), key(bare), return_indices=True)
        on_snow = snowy["label"][a] == 111
        lift = snowy["points"][a][on_snow, 1] - bare["points"][b][on_snow, 1]
        assert on_snow.sum() > 100 and np.median(lift) > 0.0


@pytest.mark.gl
def test_the_sensor_rides_with_the_camera_level_above_it(on_the_camera):
    spec = on_the_camera
    for i in range(2):
        record = json.loads(open(spec.out + f"/{SAMPLES}/{i:06d}/record.json").read())
        s2w = np.array(record["lidar"]["sensor_to_world"])
        c2w = np.array(record["camera"]["camera_to_world"])       # OpenGL axes
        assert np.allclose(s2w[:3, 3], c2w[:3, 3] + MOUNT, atol=1e-9)  # at the eye, 25 cm up
        assert np.allclose(s2w[:3, :3] @ [0, 0, 1], [0, 1, 0], atol=1e-9)   # the sensor's z is world up
        forward = s2w[:3, :3] @ [1, 0, 0]                          # KITTI's x: the camera's heading
        heading = -c2w[:3, 2] * [1, 0, 1]
        assert np.allclose(forward, heading / np.linalg.norm(heading), atol=1e-9)
        # the extrinsics the record gives map the sensor's origin into the camera's OpenCV axes
        cam = np.array(record["lidar"]["camera_from_sensor"]) @ [0, 0, 0, 1]
        assert np.isclose(np.linalg.norm(cam[:3]), 0.25) and cam[1] < 0        # 25 cm above: OpenCV's -y side
        assert record["lidar"]["files"] == ["lidar.npz"]                      # bare = false


def test_a_second_run_makes_nothing_and_a_changed_lidar_is_refused(made, capsys):
    spec, _ = made
    again = make(Spec.read(spec.path))
    assert again["made"] == 0 and again["skipped"] == 2
    original = open(spec.path).read()
    open(spec.path, "w").write(original.replace("origin = [-2.0, 1.0, 0.5]", "origin = [-2.0, 1.5, 0.5]"))
    try:
        rc, _, err = run(capsys, "dataset", spec.path)
    finally:
        open(spec.path, "w").write(original)  # (the module's set is used on)
    assert rc == 2 and "lidar" in err


@pytest.mark.parametrize("table, needle", [('sensor = "vlp99"\n', "vlp99"), ('format = "xyz"\n', "format"),
                                           ('origin = [0, 1]\n', "origin"), ('mount = "roof"\n', "mount"),
                                           ('beams = 4\n', "beams")])
def test_a_bad_lidar_table_is_one_line(tmp_path, capsys, table, needle):
    path = lidar_spec(tmp_path, table)
    rc, _, err = run(capsys, "dataset", str(path))
    assert rc == 2 and len(err.strip().splitlines()) == 1 and needle in err and "spec.toml" in err


def test_lidar_with_photos_is_refused(tmp_path, capsys):
    from PIL import Image

    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(tmp_path / "p.png")
    np.save(tmp_path / "d.npy", np.ones((8, 8), np.float32))
    (tmp_path / "spec.toml").write_text('out = "set"\n[[photos]]\nimage = "p.png"\ndepth = "d.npy"\nfov = 50\n'
                                        '[lidar]\nsensor = "vlp16"\n')
    rc, _, err = run(capsys, "dataset", str(tmp_path / "spec.toml"))
    assert rc == 2 and "[lidar]" in err and "photo" in err and len(err.strip().splitlines()) == 1


def test_processes_and_ray_make_the_same_sweeps(made, tmp_path):
    """The same set on 2 worker processes and on 2 Ray actors: every sweep's arrays equal
    the in-process set's."""
    spec, _ = made
    for how, kwargs in (("processes", {"workers": 2}), ("ray", {"workers": 2, "use_ray": True})):
        other = Spec.read(spec.path, out=str(tmp_path / how))
        assert make(other, **kwargs)["made"] == 2
        for i in range(2):
            for name in ("lidar.npz", "lidar_bare.npz"):
                a = np.load(f"{spec.out}/{SAMPLES}/{i:06d}/{name}")
                b = np.load(f"{other.out}/{SAMPLES}/{i:06d}/{name}")
                assert set(a.files) == set(b.files)
                for k in a.files:
                    assert np.array_equal(a[k], b[k]), (how, name, k)


@pytest.mark.gl
def test_on_the_camera_the_sensor_stands_a_roof_above_the_ground_and_sees_the_scene(tmp_path):
    """The default height: a car roof's 1.73 m above the ground under the camera, or (a
    camera framing the yard from outside it) above the scene's lowest point, level with
    the scene, so every sweep meets it; at the eye of a camera looking down from above,
    a VLP-16 (15° down at most) can miss it."""
    spec = Spec.read(lidar_spec(tmp_path, 'sensor = "vlp16"\nbare = false\n', count=4))
    summary = make(spec)
    assert summary["lidar_empty"] == []
    for i in range(4):
        record = json.loads(open(spec.out + f"/{SAMPLES}/{i:06d}/record.json").read())
        s2w, c2w = np.array(record["lidar"]["sensor_to_world"]), np.array(record["camera"]["camera_to_world"])
        assert s2w[1, 3] == pytest.approx(1.73, abs=0.3)          # the yard's ground is y = 0 (+ its snow)
        assert np.allclose(s2w[[0, 2], 3], c2w[[0, 2], 3])        # under the camera
        assert record["lidar"]["points"] > 300


@pytest.mark.gl
def test_sweeps_with_no_returns_are_named_in_a_warning(tmp_path, capsys):
    path = lidar_spec(tmp_path, 'sensor = "vlp16"\nmount = "world"\norigin = [0.0, 1000.0, 0.0]\nbare = false\n')
    rc, _, err = run(capsys, "dataset", str(path))
    assert rc in (0, None), err
    assert "the LiDAR got no returns in 2 samples of 2 (samples 0, 1)" in err
