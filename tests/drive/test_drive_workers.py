"""Long drives: the frames in worker processes or on Ray come out byte for byte as in one
process, and a run killed part-way is finished by running it again."""

from __future__ import annotations

import json

import pytest

from helpers import run

pytest.importorskip("open3d", reason="the sweeps are fused by open3d's TSDF (the 'drive' extra)")
pytestmark = pytest.mark.gl

FRAMES = 6
OUTPUTS = ("velodyne", "labels", "image_2", "mask_2", "snow_2", "thickness_2")


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    from snowcover.drive.record import street_drive

    return street_drive(tmp_path_factory.mktemp("short") / "log", FRAMES, "vlp16", (160, 48), length_m=40.0)


def files(out) -> dict:
    return {f"{sub}/{p.name}": p.read_bytes() for sub in OUTPUTS for p in sorted((out / sub).iterdir())}


@pytest.fixture(scope="module")
def one_process(short_log, tmp_path_factory):
    import contextlib
    import io

    from snowcover import cli

    out = tmp_path_factory.mktemp("one") / "out"
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(["drive", str(short_log), "-o", str(out), "--aov"]) in (0, None)
    return out


def fused_already(one_process, out):
    """``out`` holding the one-process run's fused surface and key: the frames alone are made."""
    import shutil

    (out / ".snowcover" / "frames").mkdir(parents=True)
    for name in ("job.json", "surface.npz"):
        shutil.copy(one_process / ".snowcover" / name, out / ".snowcover" / name)
    return out


def test_two_workers_write_what_one_process_writes(short_log, one_process, tmp_path, capsys):
    out = tmp_path / "two"  # fused anew too: the same sweeps give the same surface
    rc, _, err = run(capsys, "drive", short_log, "-o", out, "--aov", "--workers", "2")
    assert rc in (0, None), err
    assert files(tmp_path / "two") == files(one_process)


def test_ray_writes_what_one_process_writes(short_log, one_process, tmp_path, capsys):
    pytest.importorskip("ray")
    out = fused_already(one_process, tmp_path / "ray")
    rc, _, err = run(capsys, "drive", short_log, "-o", out, "--aov", "--ray", "--workers", "2")
    assert rc in (0, None), err
    assert files(tmp_path / "ray") == files(one_process)


def test_a_killed_run_resumes_and_another_job_is_refused(short_log, one_process, tmp_path, capsys):
    import shutil

    out = tmp_path / "resumed"
    shutil.copytree(one_process, out)
    # killed after frame 2: frames 3-5 not written (their records last of all), a temporary file left
    for i in range(3, FRAMES):
        (out / ".snowcover" / "frames" / f"{i:06d}.json").unlink()
        for sub in OUTPUTS:
            (out / sub / f"{i:06d}{'.npy' if sub in ('snow_2', 'thickness_2') else '.png' if '_2' in sub else '.bin' if sub == 'velodyne' else '.label'}").unlink()
    (out / "velodyne" / ".000003.x1y2.bin").write_bytes(b"half")
    (out / ".snowcover" / "frames" / "000001.json").unlink()   # killed after its files, before its record
    rc, stdout, err = run(capsys, "drive", short_log, "-o", out, "--aov")
    assert rc in (0, None), err
    assert "4 made, 2 kept" in stdout and "read back (resumed)" in stdout
    assert files(out) == files(one_process) and not (out / "velodyne" / ".000003.x1y2.bin").exists()
    assert len(json.loads((out / "snow.json").read_text())["frames"]) == FRAMES
    rc, _, err = run(capsys, "drive", short_log, "-o", out, "--aov", "--snow-depth", "0.5")
    assert rc == 2 and "another drive or other options" in err


def test_the_fused_surface_is_the_same_whatever_order_open3d_extracts_it_in():
    import numpy as np

    from snowcover.drive.fuse import canonical

    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, (200, 3)).astype(np.float32)
    f = rng.integers(0, 200, (300, 3))
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    ref = canonical(p, f)
    for _ in range(3):  # the same triangles, the vertices listed twice over and shuffled, faces turned and shuffled
        order = rng.permutation(400)
        q = np.concatenate([p, p])[order]
        where = np.argsort(order)
        g = where[f + rng.integers(0, 2, f.shape) * 200]
        g = np.roll(g, rng.integers(0, 3), axis=1)[rng.permutation(len(g))]
        got = canonical(q, g)
        assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
    # the triangles themselves, wound as they were
    tri = lambda m: {tuple(np.roll(t, -int(np.argmin(t)))) for t in map(tuple, m[1])}  # noqa: E731
    assert len(tri(ref)) == len(ref[1])
    assert np.allclose(np.cross(*(ref[0][ref[1][:, 1:]] - ref[0][ref[1][:, :1]]).transpose(1, 0, 2)).sum(0),
                       np.cross(*(p[f[:, 1:]] - p[f[:, :1]]).transpose(1, 0, 2)).sum(0), atol=1e-4)


def test_a_timeline_snows_the_drive_as_deep_as_it_has_fallen(short_log, tmp_path, capsys):
    import numpy as np

    from snowcover.drive import kitti

    timeline = tmp_path / "t.toml"
    timeline.write_text("duration_h = 4.0\nrate_m_per_h = 0.05\ncover_h = 0.5\nstep_h = 0.25\n")
    out = tmp_path / "at4"
    rc, stdout, err = run(capsys, "drive", short_log, "-o", out, "--timeline", timeline, "--at", "4")
    assert rc in (0, None), err
    rises = []
    for i in range(FRAMES):
        a = kitti.read_sweep(short_log / "velodyne" / f"{i:06d}.bin")
        b = kitti.read_sweep(out / "velodyne" / f"{i:06d}.bin")
        moved = np.any(a != b, axis=1)
        rises.append(b[moved, 2] - a[moved, 2])                # the Velodyne's z is up
    depth = float(np.median(np.concatenate(rises)))
    assert json.loads((out / "snow.json").read_text())["snow_depth"] == "the timeline's snowfall at 4 h"
    # open ground gathers the rate × the hours it snowed: 20 cm after 4 h (not the default 25 cm)
    assert abs(depth - 0.20) < 0.02, depth
    bad = tmp_path / "moves.toml"
    bad.write_text(timeline.read_text() + '[[move]]\nmesh = "car"\nkeys = [{t_h = 0.0, translate = [0, 0, 0]}]\n')
    rc, _, err = run(capsys, "drive", short_log, "-o", tmp_path / "bad", "--timeline", bad)
    assert rc == 2 and "no mesh named 'car'" in err and not (tmp_path / "bad").exists()


def test_the_thickness_layer_is_the_depth_the_sweeps_rise_by(short_log, one_process):
    """thickness_2/ (the picture's snow depth) where a snow return lands is the height that return rose."""
    import numpy as np

    from snowcover.drive import kitti
    from snowcover.drive.log import read_drive
    from test_drive_street import project

    size = read_drive(short_log).size
    gaps = []
    for i in range(FRAMES):
        a = kitti.read_sweep(short_log / "velodyne" / f"{i:06d}.bin")
        b = kitti.read_sweep(one_process / "velodyne" / f"{i:06d}.bin")
        lb = kitti.read_label_file(one_process / "labels" / f"{i:06d}.label", len(b)) & kitti.CLASS_MASK
        thickness = np.load(one_process / "thickness_2" / f"{i:06d}.npy")
        u, v, inside = project(short_log, b[:, :3].astype(np.float64), size)
        snow = inside & (lb == 111) & (a[:, 2] < -1.5)     # snow on the ground (the Velodyne is 1.73 m up)
        gaps.append(thickness[v[snow], u[snow]] - (b[snow, 2] - a[snow, 2]))
    gaps = np.concatenate(gaps)
    assert len(gaps) > 500
    assert np.median(np.abs(gaps)) < 0.02 and np.mean(np.abs(gaps) < 0.05) > 0.9, np.percentile(gaps, [5, 50, 95])
