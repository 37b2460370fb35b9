"""A drive that is wrong gets one line naming the file and why, exit 2, and nothing written."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from helpers import run
from snowcover.drive import kitti
from snowcover.drive.record import CAMERA0_FROM_VELODYNE, projections

FRAMES = 3


def write_log(root, frames: int = FRAMES):
    """A small KITTI sequence: a flat ground of returns a frame, labels, 64×32 images."""
    rng = np.random.default_rng(0)
    for sub in ("velodyne", "labels", "image_2"):
        (root / sub).mkdir(parents=True)
    for i in range(frames):
        xy = rng.uniform(-20, 20, (500, 2))
        xyzi = np.column_stack([xy, np.full(500, -1.73), np.full(500, 0.3)]).astype(np.float32)
        kitti.write_sweep_files(root / "velodyne" / f"{i:06d}.bin", root / "labels" / f"{i:06d}.label", xyzi,
                                np.full(500, 40, np.uint32))
        Image.new("RGB", (64, 32), (90, 90, 90)).save(root / "image_2" / f"{i:06d}.png")
    K = np.array([[40.0, 0.0, 31.5], [0.0, 40.0, 15.5], [0.0, 0.0, 1.0]])
    kitti.write_calib(root / "calib.txt", projections(K), CAMERA0_FROM_VELODYNE)
    poses = []
    for i in range(frames):
        p = np.eye(4)
        p[2, 3] = i
        poses.append(p)
    kitti.write_poses(root / "poses.txt", poses)
    kitti.write_times(root / "times.txt", [0.1 * i for i in range(frames)])
    return root


def _break(root, how: str):
    if how == "no calib":
        (root / "calib.txt").unlink()
        return "calib.txt", "file not found"
    if how == "calib without Tr":
        text = (root / "calib.txt").read_text().splitlines()
        (root / "calib.txt").write_text("\n".join(line for line in text if not line.startswith("Tr")))
        return "calib.txt", "no Tr"
    if how == "poses short":
        lines = (root / "poses.txt").read_text().splitlines()
        (root / "poses.txt").write_text("\n".join(lines[:-1]) + "\n")
        return "poses.txt", "must count alike"
    if how == "times long":
        (root / "times.txt").write_text((root / "times.txt").read_text() + "9.9\n")
        return "times.txt", "must count alike"
    if how == "bin cut short":
        path = root / "velodyne" / "000001.bin"
        path.write_bytes(path.read_bytes()[:-6])
        return "000001.bin", "not a whole number of returns"
    if how == "label of another sweep":
        path = root / "labels" / "000002.label"
        path.write_bytes(path.read_bytes()[:-40])
        return "000002.label", "its sweep has 500 returns"
    if how == "missing image":
        (root / "image_2" / "000001.png").unlink()
        return "000001.png", "image not found"
    if how == "pose not rigid":
        lines = (root / "poses.txt").read_text().splitlines()
        lines[1] = " ".join(["2"] + lines[1].split()[1:])
        (root / "poses.txt").write_text("\n".join(lines) + "\n")
        return "poses.txt", "not a rotation"
    if how == "NaN in a sweep":
        path = root / "velodyne" / "000000.bin"
        a = np.fromfile(path, "<f4")
        a[5] = np.nan
        a.tofile(path)
        return "000000.bin", "NaN"
    raise AssertionError(how)


CASES = ["no calib", "calib without Tr", "poses short", "times long", "bin cut short", "label of another sweep",
         "missing image", "pose not rigid"]


@pytest.mark.parametrize("how", CASES)
def test_a_bad_drive_is_one_line_and_exit_2_with_nothing_written(tmp_path, capsys, how):
    log = write_log(tmp_path / "log")
    name, why = _break(log, how)
    out = tmp_path / "out"
    rc, stdout, err = run(capsys, "drive", log, "-o", out)
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2 and len(lines) == 1, err
    assert name in lines[0] and why in lines[0], lines[0]
    assert not out.exists()


@pytest.mark.gl  # the command makes sure of GL before it fuses
def test_nan_coordinates_are_found_before_anything_is_written(tmp_path, capsys):
    pytest.importorskip("open3d")
    log = write_log(tmp_path / "log")
    name, why = _break(log, "NaN in a sweep")
    out = tmp_path / "out"
    rc, _, err = run(capsys, "drive", log, "-o", out, "--sensor", "vlp16")
    assert rc == 2 and name in err and why in err and not out.exists()


@pytest.mark.parametrize("argv, said", [(["--workers", "0"], "--workers"), (["--voxel", "0"], "--voxel"),
                                        (["--snow-depth", "-1"], "--snow-depth"), (["--moving", "car"], "--moving"),
                                        (["--at", "2"], "--at needs --timeline"), (["--sensor", "hdl32"], "hdl32")])
def test_bad_options_are_one_line_too(tmp_path, capsys, argv, said):
    log = write_log(tmp_path / "log")
    rc, _, err = run(capsys, "drive", log, "-o", tmp_path / "out", *argv)
    assert rc == 2 and said in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_a_folder_that_is_no_drive(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    rc, _, err = run(capsys, "drive", tmp_path / "empty", "-o", tmp_path / "out")
    assert rc == 2 and "not a drive in any layout" in err and "KITTI" in err
    rc, _, err = run(capsys, "drive", tmp_path / "nowhere", "-o", tmp_path / "out")
    assert rc == 2 and "no such folder" in err


def test_no_gl_on_the_machine_is_one_line_before_the_fusion_writes_anything(tmp_path):
    from helpers import run_subprocess

    log = write_log(tmp_path / "log")
    out = tmp_path / "out"
    res = run_subprocess("drive", log, "-o", out, env={"__EGL_VENDOR_LIBRARY_FILENAMES": "/nonexistent.json",
                                                        "EGL_PLATFORM": "surfaceless"})
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert res.returncode == 2 and "EGL" in lines[-1] and len(lines) == 1, res.stderr
    assert not out.exists()


def test_what_real_logs_hold_is_read_as_it_is_meant(tmp_path):
    """Labels for some frames only, a sweep with no returns, a macOS ._ file beside the sweeps."""
    from snowcover.drive import read_drive
    from snowcover.drive.fuse import sweep_elevations

    log = write_log(tmp_path / "log")
    (log / "labels" / "000001.label").unlink()
    kitti.write_sweep_files(log / "velodyne" / "000000.bin", log / "labels" / "000000.label",
                            np.zeros((0, 4), np.float32), np.zeros(0, np.uint32))
    (log / "velodyne" / "._000000.bin").write_bytes(b"\x00" * 7)
    drive = read_drive(log)
    assert [f.labels is not None for f in drive.frames] == [True, False, True] and not drive.labelled
    assert list(drive.points) == [0, 500, 500]
    lo, hi = sweep_elevations(drive)                       # the first sweep with returns: the flat ground
    assert -90 < lo <= hi < 0


def test_frames_a_part_of_the_drive_and_its_files_lines(tmp_path):
    from snowcover.commands.drive import _copy_files
    from snowcover.drive import read_drive
    from snowcover.drive.log import select
    from snowcover.errors import ParamError

    log = write_log(tmp_path / "log", frames=5)
    part = select(read_drive(log), "1:3")
    assert [f.index for f in part.frames] == [1, 2] and part.kept == (1, 2) and list(part.points) == [500, 500]
    assert [f.index for f in select(read_drive(log), "3:").frames] == [3, 4]
    out = tmp_path / "out"
    out.mkdir()
    _copy_files(part, out)
    lines = (log / "poses.txt").read_text().splitlines()
    assert (out / "poses.txt").read_text().splitlines() == lines[1:3]
    assert (out / "times.txt").read_text().splitlines() == (log / "times.txt").read_text().splitlines()[1:3]
    assert (out / "calib.txt").read_bytes() == (log / "calib.txt").read_bytes()
    for bad in ("7:9", "a:b", "3"):
        with pytest.raises(ParamError):
            select(read_drive(log), bad)
