"""`snowcover capture`: one snow for every photo of a capture, at each photo's own pose."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from PIL import Image

from helpers import assert_user_error, cv_look_at, run

pycolmap = pytest.importorskip("pycolmap")

W, H = 96, 72
F = 80.0
BOX_TOP = 0.8            # metres above the ground (the capture's world is z up, as COLMAP's often is)
TARGET = np.array([0.0, 0.0, 0.3])


def look_at(eye, target=TARGET, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) camera-to-world, OpenCV axes, level about +z."""
    return cv_look_at(eye, target, up)


EYES = [(3.0, 0.0, 2.0), (0.0, 3.0, 2.0), (-3.0, 0.5, 2.5), (0.5, -3.0, 1.5)]
MODELS = [("PINHOLE", [F, F, W / 2, H / 2]), ("SIMPLE_PINHOLE", [F, W / 2, H / 2]),
          ("SIMPLE_RADIAL", [F, W / 2, H / 2, 0.02]), ("OPENCV", [F, F, W / 2, H / 2, 0.01, -0.005, 0.0, 0.0])]


def scene_mesh() -> trimesh.Trimesh:
    ground = trimesh.creation.box(extents=(8.0, 8.0, 0.1))
    ground.apply_translation((0, 0, -0.05))
    box = trimesh.creation.box(extents=(0.8, 0.8, BOX_TOP))
    box.apply_translation((0, 0, BOX_TOP / 2))
    return trimesh.util.concatenate([ground, box])


@pytest.fixture()
def capture(tmp_path):
    rec = pycolmap.Reconstruction()
    for i, ((model, params), eye) in enumerate(zip(MODELS, EYES)):
        rec.add_camera_with_trivial_rig(pycolmap.Camera(model=model, width=W, height=H, params=params,
                                                        camera_id=i + 1))
        rec.add_image_with_trivial_frame(pycolmap.Image(name=f"v{i}.png", camera_id=i + 1, image_id=i + 1),
                                         pycolmap.Rigid3d(np.linalg.inv(look_at(eye))[:3]))
    (tmp_path / "sparse" / "0").mkdir(parents=True)
    rec.write(str(tmp_path / "sparse" / "0"))
    (tmp_path / "images").mkdir()
    rng = np.random.default_rng(1)
    for i in range(len(MODELS)):
        Image.fromarray(rng.integers(40, 120, (H, W, 3), dtype=np.uint8)).save(tmp_path / "images" / f"v{i}.png")
    scene_mesh().export(tmp_path / "mesh.ply")
    return tmp_path


def project(record, world) -> tuple[int, int]:
    """Pixel (row, column) of a point of snowcover's world in a view of capture.json."""
    c2w, K = np.array(record["camera_to_world"]), np.array(record["K"])
    p = np.linalg.inv(c2w)[:3] @ np.append(world, 1.0)
    u, v = (K @ p)[:2] / p[2]
    return int(round(v)), int(round(u))


@pytest.mark.gl
def test_every_view_gets_its_twin_and_the_snow_is_one(capture, capsys):
    out = capture / "out"
    flat = capture / "flat.toml"   # no displacement: a box-top point is where the photo sees it
    flat.write_text('displacement = "off"\n')
    rc, text, err = run(capsys, "capture", str(capture), "--mesh", str(capture / "mesh.ply"), "-o", str(out), "--aov",
                        "--params", str(flat))
    assert rc in (0, None), err
    assert "4 views" in text and "a view after the first" in text
    report = json.loads((out / "capture.json").read_text())
    assert np.allclose(report["up_in_capture"], (0, 0, 1), atol=1e-6)   # the level cameras' up: +z
    for rec in report["views"]:
        name = rec["name"].replace(".png", "")
        for folder in ("clean", "snowy", "mask"):
            im = np.asarray(Image.open(out / folder / f"{name}.png"))
            assert im.shape[:2] == (rec["size"][1], rec["size"][0])
        snow = np.load(out / "snow" / f"{name}.npy")
        assert snow.shape == (rec["size"][1], rec["size"][0])
        clean = np.asarray(Image.open(out / "clean" / f"{name}.png"))
        snowy = np.asarray(Image.open(out / "snowy" / f"{name}.png"))
        assert np.array_equal(snowy[snow == 0], clean[snow == 0])          # no snow: the photo's bytes
        # the box top (world y up after levelling: the capture's z) has snow in every view,
        # the box's sides none, the same points alike in every view
        r, c = project(rec, (0.0, BOX_TOP, 0.0))
        assert snow[r, c] > 0.5
    pinhole = np.asarray(Image.open(capture / "images" / "v0.png"))
    assert np.array_equal(np.asarray(Image.open(out / "clean" / "v0.png")), pinhole)   # a pinhole is not warped
    a, b = report["views"][0], report["views"][1]
    points = [(x, BOX_TOP, z) for x in (-0.2, 0.0, 0.2) for z in (-0.2, 0.0, 0.2)]
    sa = np.load(out / "snow" / "v0.npy")
    sb = np.load(out / "snow" / "v1.npy")
    same = [abs(sa[project(a, p)] - sb[project(b, p)]) for p in points]
    assert max(same) < 0.05


@pytest.mark.gl
def test_workers_draw_the_same_files(capture, capsys):
    one, two = capture / "one", capture / "two"
    for out, workers in ((one, "1"), (two, "2")):
        rc, _, err = run(capsys, "capture", str(capture), "--mesh", str(capture / "mesh.ply"), "-o", str(out),
                         "--workers", workers)
        assert rc in (0, None), err
    for i in range(len(MODELS)):
        assert np.array_equal(np.asarray(Image.open(one / "snowy" / f"v{i}.png")),
                              np.asarray(Image.open(two / "snowy" / f"v{i}.png")))


def test_a_colmap_folder_without_its_images_is_one_line(capture, capsys):
    for p in (capture / "images").iterdir():
        p.unlink()
    (capture / "images").rmdir()
    out = capture / "out"
    rc, _, err = run(capsys, "capture", str(capture), "--mesh", str(capture / "mesh.ply"), "-o", str(out))
    assert_user_error(rc, err, out, "images")


def test_a_mesh_behind_every_camera_is_one_line(capture, capsys):
    m = scene_mesh()
    m.apply_translation((0.0, 0.0, 50.0))     # far above: the cameras look down past it... and away
    m.apply_scale(0.01)
    far = trimesh.creation.box(extents=(0.5, 0.5, 0.5))
    far.apply_translation((0.0, 0.0, 40.0))   # straight above every camera, none looks up there
    far.export(capture / "above.ply")
    out = capture / "out"
    rc, _, err = run(capsys, "capture", str(capture), "--mesh", str(capture / "above.ply"), "-o", str(out))
    assert_user_error(rc, err, out, "behind every one of the 4 cameras")


def test_no_mesh_and_no_depth_maps_is_one_line(capture, capsys):
    out = capture / "out"
    rc, _, err = run(capsys, "capture", str(capture), "-o", str(out))
    assert_user_error(rc, err, out, "no --mesh", "depth maps")


@pytest.mark.gl
def test_without_a_mesh_the_depth_maps_are_fused(tmp_path_factory, capsys):
    """A transforms.json capture with depth maps and no --mesh: the TSDF of its depths is the
    scene (test_capture_fuse.py has the fusion's own accuracy); the box top is snowy in the
    views that see it, its walls not."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "photo"))  # (run without tests/photo too)
    from test_capture_fuse import BOX_CENTRE, BOX_HALF, VOXEL, make_capture

    root = make_capture(tmp_path_factory.mktemp("fused"))
    out = root / "out"
    flat = root / "flat.toml"
    flat.write_text('displacement = "off"\n')
    rc, text, err = run(capsys, "capture", str(root), "-o", str(out), "--aov", "--voxel", str(VOXEL),
                        "--params", str(flat))
    assert rc in (0, None), err
    report = json.loads((out / "capture.json").read_text())
    assert report["mesh"].startswith("TSDF")
    top = (BOX_CENTRE[0], BOX_CENTRE[2] + BOX_HALF[2], -BOX_CENTRE[1])   # the box top's centre, y up
    for rec in report["views"]:
        snow = np.load(out / "snow" / rec["name"].replace(".png", ".npy"))
        assert snow[project(rec, top)] > 0.5
