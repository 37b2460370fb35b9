"""The LiDAR sweep's files and command: .npz, .bin + .label (KITTI / SemanticKITTI), .ply and
.las read back as written, with the documented label map; ``--no-snow`` is the bare
sweep; a snowfall's instant; bad input is one line and exit status 2 with nothing written.
(What the returns are: test_lidar.py.)"""

import errno

import laspy
import numpy as np
import pytest
import trimesh

from helpers import RATE, assert_user_error, quiet_toml, run, street_files
from snowcover import Scene
from snowcover.demo import demo_scene
from snowcover.lidar import SENSORS, Target, sensor_pose, sweep, write_sweep
from snowcover.lidar import write as lidar_write
from snowcover.geometry.refine import subdivide
from test_lidar import GENERIC, STEEP, box, quad, snowy

#: A pose over the demo scene, and the same as the command line takes it.
ORIGIN = (0.0, 1.8, 0.0)
ORIGIN_ARG = "0,1.8,0"


@pytest.fixture(scope="module")
def labelled(r):
    """A sweep with three classes: snow-covered terrain (111), bare terrain under a roof
    (72) and the roof's underside (50)."""
    scene = subdivide(Scene([quad(30.0), box((12.0, 0.2, 12.0), (0.0, 3.1, 0.0), "roof")]), 1.0)
    s = sweep(snowy(r, scene, labels=[72, 50]), STEEP, sensor_pose(GENERIC, 0.37))
    assert set(np.unique(s.label)) == {50, 72, 111}
    return s


# --- the files -------------------------------------------------------------------------------
def test_the_bin_and_label_pair_is_kittis_layout_in_the_sensors_frame(labelled, tmp_path):
    written = write_sweep(labelled, tmp_path / "000000.bin")
    assert written == [tmp_path / "000000.bin", tmp_path / "000000.label"]
    xyzi = np.fromfile(tmp_path / "000000.bin", dtype="<f4").reshape(-1, 4)
    label = np.fromfile(tmp_path / "000000.label", dtype="<u4")
    assert len(xyzi) == len(label) == len(labelled)
    assert np.allclose(xyzi[:, :3], labelled.sensor_points(), atol=1e-5)
    assert np.array_equal(xyzi[:, 3], labelled.intensity)
    assert np.array_equal(label & 0xFFFF, labelled.label) and not np.any(label >> 16)
    # the sensor's frame: z up, so the ground is 2 m below the sensor (on bare ground)
    bare = labelled.label == 72
    assert np.allclose(xyzi[bare, 2], -2.0, atol=1e-4)


def test_the_las_file_keeps_the_asprs_classes_and_the_extra_dimensions(labelled, tmp_path):
    write_sweep(labelled, tmp_path / "s.las")
    las = laspy.read(tmp_path / "s.las")
    assert las.header.version.major == 1 and las.header.version.minor == 4 and las.header.point_format.id == 6
    assert len(las.points) == len(labelled)
    # z up: world (x, y, z) is LAS (x, -z, y), at 0.1 mm
    p = labelled.points.astype(np.float64)
    assert np.allclose(np.column_stack([las.x, las.y, las.z]), np.column_stack([p[:, 0], -p[:, 2], p[:, 1]]), atol=2e-4)
    classes = dict(zip(labelled.label.tolist(), np.asarray(las.classification).tolist()))
    assert classes == {111: 111, 72: 2, 50: 6}  # snow (user definable), Ground, Building
    assert np.array_equal(las.label, labelled.label) and np.array_equal(las.ring, labelled.ring)
    assert np.allclose(las.snow_depth, labelled.snow_depth) and np.array_equal(las.mesh, labelled.mesh)
    assert np.allclose(las.range, labelled.range)
    assert np.allclose(np.asarray(las.intensity) / 65535.0, labelled.intensity, atol=1e-5)


def test_the_ply_and_npz_files_hold_every_field(labelled, tmp_path):
    write_sweep(labelled, tmp_path / "s.ply")
    cloud = trimesh.load(tmp_path / "s.ply")
    assert np.allclose(cloud.vertices, labelled.points)
    raw = cloud.metadata["_ply_raw"]["vertex"]["data"]
    for name in ("intensity", "range", "azimuth", "snow_depth", "ring", "label", "mesh"):
        assert np.array_equal(np.asarray(raw[name]).ravel(), getattr(labelled, name)), name
    write_sweep(labelled, tmp_path / "s.npz")
    z = np.load(tmp_path / "s.npz")
    for name in ("points", "range", "ring", "azimuth", "intensity", "label", "snow_depth", "mesh", "sensor_to_world"):
        assert np.array_equal(z[name], getattr(labelled, name)), name
        assert z[name].dtype == getattr(labelled, name).dtype, name
    assert list(z["mesh_names"]) == ["ground", "roof"] and str(z["sensor"]) == "steep"


def test_a_failed_write_leaves_neither_file_of_the_pair(labelled, tmp_path, monkeypatch):
    def full_disk(sweep, tmp_bin, tmp_label):
        tmp_bin.write_bytes(b"half")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(lidar_write, "_kitti", full_disk)
    with pytest.raises(Exception, match="no space left"):
        write_sweep(labelled, tmp_path / "s.bin")
    assert list(tmp_path.iterdir()) == []


# --- the command -----------------------------------------------------------------------------
def test_no_snow_is_the_sweep_of_the_bare_scene(capsys, tmp_path):
    out = tmp_path / "bare.npz"
    rc, printed, err = run(capsys, "lidar", "demo", "-o", out, "--origin", ORIGIN_ARG, "--no-snow", "--seed", 3)
    assert rc == 0, err
    expected = sweep(Target.bare(demo_scene()), SENSORS["vlp16"], sensor_pose(ORIGIN), seed=3)
    z = np.load(out)
    for name in ("points", "range", "ring", "azimuth", "intensity", "label", "snow_depth", "mesh"):
        assert np.array_equal(z[name], getattr(expected, name)), name
    assert not np.any(z["label"] == 111) and not np.any(z["snow_depth"])
    assert "28,800 rays" in printed and f"{len(expected):,} returns" in printed and "M rays/s" in printed
    assert "labels: 111 accumulated-snow (WADS) 0 points; 0 unlabeled (SemanticKITTI)" in printed


@pytest.mark.gl
def test_the_command_writes_a_labelled_las_and_prints_the_label_map(capsys, tmp_path):
    labels = tmp_path / "labels.toml"
    labels.write_text('default = "building"\n[mesh]\nterrain = "terrain"\nfence = 51\n')
    out = tmp_path / "s.las"
    rc, printed, err = run(capsys, "lidar", "demo", "-o", out, "--origin", ORIGIN_ARG, "--sensor", "os1-64",
                           "--labels", labels, "--yaw", "30")
    assert rc == 0, err
    las = laspy.read(out)
    found = set(np.unique(las.label).tolist())
    assert {111, 72, 50} <= found <= {111, 72, 50, 51}
    assert set(np.asarray(las.classification)[np.asarray(las.label) == 111].tolist()) == {111}
    assert "111 accumulated-snow (WADS)" in printed and "72 terrain (SemanticKITTI)" in printed
    assert "LAS classes: 111 -> 111" in printed and "72 -> 2 Ground" in printed and "OS1-64" in printed


@pytest.mark.gl
def test_a_snowfalls_instant_lies_as_deep_as_it_fell(street, capsys, tmp_path):
    scene, tl = street
    src, timeline = street_files(scene, tl, tmp_path)
    common = ["--timeline", timeline, "--at", "2.0", "--origin=-1,1.2,0.3", "--params", quiet_toml(tmp_path)]
    rc, _, err = run(capsys, "lidar", src, "-o", tmp_path / "snow.npz", *common)
    assert rc == 0, err
    z = np.load(tmp_path / "snow.npz")
    names = list(z["mesh_names"])
    ground = z["mesh"] == names.index("ground")
    far = ground & (z["points"][:, 0] < -4.5)  # open ground it snowed on for the whole 2 h
    assert far.sum() > 50 and np.allclose(z["snow_depth"][far], RATE * 2.0, rtol=0.02)
    assert np.all(z["label"][far] == 111)
    rc, _, err = run(capsys, "lidar", src, "-o", tmp_path / "bare.npz", "--no-snow", *common)
    assert rc == 0, err
    bare = np.load(tmp_path / "bare.npz")
    on_box = bare["mesh"] == names.index("box")  # where the timeline has it at 2 h: under the roof
    assert on_box.sum() > 20 and np.all(np.abs(bare["points"][on_box, 0] - 3.0) < 0.5 + 0.15)  # + the noise
    assert not np.any(bare["label"] == 111)


def test_a_sensor_inside_a_mesh_is_a_warning(capsys, tmp_path):
    out = tmp_path / "s.npz"
    rc, _, err = run(capsys, "lidar", "demo", "-o", out, "--origin", "0,-3,0", "--no-snow")
    assert rc == 0 and out.exists()
    assert "warning" in err and "inside mesh 'terrain'" in err


# --- bad input -------------------------------------------------------------------------------
SENSOR_FILES = {
    "empty": ("", "is empty"),
    "no_beams": ("elevations_deg = []\ncolumns = 10\nmax_range_m = 10.0\n", "no beams"),
    "no_beam_keys": ("columns = 10\nmax_range_m = 10.0\n", "no beams"),
    "bad_range": ("elevations_deg = [0.0]\ncolumns = 10\nmax_range_m = -5.0\n", "max_range_m"),
    "bad_columns": ("elevations_deg = [0.0]\ncolumns = 0\nmax_range_m = 10.0\n", "columns"),
    "bad_angle": ("elevations_deg = [0.0, 120.0]\ncolumns = 10\nmax_range_m = 10.0\n", "elevations_deg[1]"),
    "nan": ("elevations_deg = [0.0]\ncolumns = 10\nmax_range_m = nan\n", "max_range_m"),
    "typo": ("elevations_deg = [0.0]\ncolumns = 10\nmax_range = 10.0\n", "did you mean max_range_m"),
}


def _bad_file(capsys, tmp_path, case, text, needle, *options):
    """``lidar demo`` with the file ``text`` given to ``options`` (its path last): one line naming it."""
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    out = tmp_path / "out" / "s.npz"
    out.parent.mkdir()
    rc, _, err = run(capsys, "lidar", "demo", "-o", out, "--origin", ORIGIN_ARG, *options, path)
    assert_user_error(rc, err, out, path.name, needle)


@pytest.mark.parametrize("case", sorted(SENSOR_FILES))
def test_a_bad_sensor_file_is_one_line(capsys, tmp_path, case):
    _bad_file(capsys, tmp_path, case, *SENSOR_FILES[case], "--sensor")


LABEL_FILES = {
    "unknown_mesh": ("[mesh]\nterain = 72\n", "did you mean terrain"),
    "snow_surface": ("default = 111\n", "snow's class"),
    "unknown_class": ('[mesh]\nterrain = "terain"\n', "no SemanticKITTI class"),
    "unknown_key": ("defalt = 0\n", "unknown key defalt"),
}


@pytest.mark.parametrize("case", sorted(LABEL_FILES))
def test_a_bad_labels_file_is_one_line(capsys, tmp_path, case):
    _bad_file(capsys, tmp_path, case, *LABEL_FILES[case], "--no-snow", "--labels")


@pytest.mark.parametrize("argv, needle", [
    (["--origin", "nan,1.8,0"], "--origin"),
    (["--origin", ORIGIN_ARG, "--yaw", "inf"], "--yaw"),
    (["--origin", ORIGIN_ARG, "--sensor", "vlp17"], "no such sensor"),
    (["--origin", ORIGIN_ARG, "--sensor", "missing.toml"], "file not found"),
])
def test_bad_options_are_one_line(capsys, tmp_path, argv, needle):
    out = tmp_path / "s.bin"
    rc, _, err = run(capsys, "lidar", "demo", "-o", out, *argv)
    assert_user_error(rc, err, out, needle)
    assert not (tmp_path / "s.label").exists()


def test_an_unknown_sweep_format_is_one_line(capsys, tmp_path):
    out = tmp_path / "s.xyz"
    rc, _, err = run(capsys, "lidar", "demo", "-o", out, "--origin", ORIGIN_ARG)
    assert_user_error(rc, err, out, ".xyz", ".las")
