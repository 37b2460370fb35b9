"""A capture's up without --up (photo/twin.py: choose_up): a transforms.json written in a
z-up world (nerfstudio's convention) and the same capture written y up, the file saying
neither; the snow lands on what faces up in both."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from helpers import run
from snowcover.photo.capture import read_capture
from snowcover.photo.twin import choose_up
from snowcover.scene import Z_UP_TO_Y_UP

pytest.importorskip("open3d", reason="the capture is fused by open3d's TSDF (the 'capture' extra)")
from test_capture_fuse import make_capture  # noqa: E402

WORLDS = {"z up": np.eye(3), "y up": Z_UP_TO_Y_UP}


def angle_deg(a, b) -> float:
    return math.degrees(math.acos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))


@pytest.mark.parametrize("world", list(WORLDS))
def test_the_cameras_say_where_up_is_in_either_world(tmp_path, world):
    rot = WORLDS[world]
    up, said = choose_up(read_capture(make_capture(tmp_path, rot)))
    assert angle_deg(up, rot @ (0.0, 0.0, 1.0)) < 1.0 and said.startswith("the cameras'")


@pytest.mark.parametrize("world", list(WORLDS))
def test_cameras_facing_one_way_take_the_convention_only_where_it_is_up_for_them(tmp_path, world):
    rot = WORLDS[world]
    up, said = choose_up(read_capture(make_capture(tmp_path, rot, azimuths_deg=(30, 31, 32, 33))))
    assert angle_deg(up, rot @ (0.0, 0.0, 1.0)) < 45.0          # the mean up axis leans with the pitch
    assert said.startswith("transforms.json's convention") == (world == "z up")


def test_the_files_own_up_and_the_users_come_first(tmp_path):
    root = make_capture(tmp_path, Z_UP_TO_Y_UP)
    doc = json.loads((root / "transforms.json").read_text())
    doc["up"] = [0.0, 0.0, 1.0]                                   # wrong, but the file says so
    (root / "transforms.json").write_text(json.dumps(doc))
    cap = read_capture(root)
    assert choose_up(cap)[1] == "the file's \"up\"" and np.allclose(choose_up(cap)[0], (0, 0, 1))
    up, said = choose_up(cap, (0.0, 2.0, 0.0))
    assert np.allclose(up, (0, 1, 0)) and said == "--up"


@pytest.mark.gl
@pytest.mark.parametrize("world", list(WORLDS))
def test_a_capture_written_either_way_gets_its_snow_on_what_faces_up(tmp_path, capsys, world):
    rot = WORLDS[world]
    (tmp_path / "in").mkdir()
    root = make_capture(tmp_path / "in", rot)
    out = tmp_path / "out"
    rc, stdout, err = run(capsys, "capture", str(root), "-o", str(out), "--aov")
    assert rc in (0, None), err
    assert "up in the capture's world" in stdout and "from the cameras'" in stdout
    report = json.loads((out / "capture.json").read_text())
    assert angle_deg(report["up_in_capture"], rot @ (0.0, 0.0, 1.0)) < 1.0
    assert report["up_from"].startswith("the cameras'")
    snowy_up, snowy_side = [], []
    for record in report["views"]:
        name = record["name"].rsplit("/", 1)[-1].rsplit(".", 1)[0] + ".npy"
        snow, normal = np.load(out / "snow" / "images" / name), np.load(out / "normal" / "images" / name)
        c2w = np.array(record["camera_to_world"])            # snowcover's world: y up
        n_up = normal @ (c2w[:3, :3].T @ (0.0, 1.0, 0.0))     # each pixel's normal against up
        seen = np.linalg.norm(normal, axis=-1) > 0
        snowy_up.append(snow[seen & (n_up > math.cos(math.radians(20)))] >= 0.5)
        snowy_side.append(snow[seen & (np.abs(n_up) < math.sin(math.radians(20)))] >= 0.5)
    assert np.mean(np.concatenate(snowy_up)) > 0.9
    # (the top's snow, lifted, hangs over the sides' upper edge, and the fused box's edges are
    # round; with up wrong the sides facing the wrong up would be all snow, the top bare)
    assert np.mean(np.concatenate(snowy_side)) < 0.3


@pytest.mark.gl
@pytest.mark.parametrize("lift_m, ok", [(0.0, True), (0.4, False)])
def test_a_given_mesh_is_checked_against_the_captures_own_depth(tmp_path, capsys, lift_m, ok):
    from test_capture_fuse import scene

    root = make_capture(tmp_path)
    mesh = scene()
    mesh.apply_translation((0.0, 0.0, lift_m))                   # 0.4 m: a mesh in another frame
    mesh.export(tmp_path / "mesh.ply")
    out = tmp_path / "out"
    rc, _, err = run(capsys, "capture", str(root), "--mesh", str(tmp_path / "mesh.ply"), "-o", str(out))
    if ok:
        assert rc in (0, None), err
    else:
        from helpers import assert_user_error

        assert_user_error(rc, err, out, "mesh.ply", "off their own depth maps")
