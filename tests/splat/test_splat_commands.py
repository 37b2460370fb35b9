"""A splat goes where a mesh goes: render (the ground under a table unsnowed), animate,
validate, view's frames, a data set of paired views with masks, and a capture's own
training views (a transforms.json beside the splat)."""

from __future__ import annotations

import contextlib
import io
import json
import re

import numpy as np
import pytest
from PIL import Image

from helpers import cv_look_at, dataset_spec
from snowcover import cli
from snowcover.camera import Camera
from snowcover.params import SnowParams
from snowcover.scene import Z_UP_TO_Y_UP

pytestmark = pytest.mark.gl


@pytest.fixture(scope="module")
def table_splat():
    from snowcover.demo.shapes import table_scene
    from snowcover.splat import splat_from_scene

    return splat_from_scene(table_scene(), 0.1, seed=4, floaters=0.01)


@pytest.fixture(scope="module")
def table_ply(table_splat, tmp_path_factory):
    from snowcover.formats.splat import write_splat

    path = tmp_path_factory.mktemp("table") / "table.ply"
    write_splat(table_splat, None, path)
    return path


def run(*argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = cli.main([str(a) for a in argv])
    return rc, out.getvalue()


def test_under_the_table_the_picture_has_no_snow(r, table_splat):
    """Seen from under the table's edge, the ground under its top is bare, the open ground
    snowy (the surface seen there: the snow discs, f_p x 0.25 m up), and the picture's snow
    depth that height."""
    r.resize((160, 120))
    cam = Camera((0.0, 0.75, 2.2), (0.0, 0.0, 0.0), 70.0)
    f = r.render(table_splat, cam, SnowParams())
    x, y, z = f.position[..., 0], f.position[..., 1], f.position[..., 2]
    ground = f.mask & (y < 0.3)
    # (the front edge left out: there the snow bank in front runs across the pixels' blend)
    under = ground & (np.abs(x) < 0.5) & (np.abs(z) < 0.35)
    open_ = ground & ((np.abs(x) > 1.6) | (np.abs(z) > 1.6))
    assert under.sum() > 150 and open_.sum() > 2000
    assert np.mean(f.snow[under] < 0.2) > 0.9 and np.median(y[under]) < 0.02  # the bare ground itself
    assert np.mean(f.snow[open_] > 0.8) > 0.9 and np.median(y[open_]) == pytest.approx(0.25, abs=0.02)
    # the picture's snow depth is the height its snow surface stands above the ground
    gap = np.abs(f.thickness[open_] - y[open_])
    assert np.median(gap) < 0.005 and np.mean(gap < 0.03) > 0.9


def test_render_animate_validate_and_view_take_a_splat(table_ply, tmp_path):
    rc, said = run("render", table_ply, "-o", tmp_path / "r.png", "--size", "96x64", "--aov", tmp_path / "aov")
    assert rc == 0 and re.search(r"[\d,]+ Gaussians", said) and (tmp_path / "aov" / "snow.npy").exists()
    assert np.load(tmp_path / "aov" / "snow.npy").max() > 0.9
    rc, _ = run("animate", table_ply, "-o", tmp_path / "a.gif", "--frames", "3", "--size", "64x48")
    assert rc == 0 and Image.open(tmp_path / "a.gif").n_frames == 3
    rc, said = run("validate", table_ply, "--size", "96x64", "--rays", "16")
    agree = re.search(r"agreement \(snow / no snow\) ([\d.]+)%", said)
    product = re.search(r"splat's per-Gaussian snow agrees with the picture on ([\d.]+)%", said)
    assert rc == 0 and float(agree.group(1)) >= 95 and float(product.group(1)) >= 95, said
    rc, _ = run("view", table_ply, "--frames", "2", "--screenshot", tmp_path / "v.png", "--size", "96x64", "--no-ui")
    # the viewer shows what render draws (the same default camera)
    shown = np.asarray(Image.open(tmp_path / "v.png").convert("RGB")).astype(int)
    rc2, _ = run("render", table_ply, "-o", tmp_path / "r2.png", "--size", "96x64")
    drawn = np.asarray(Image.open(tmp_path / "r2.png").convert("RGB")).astype(int)
    assert rc == rc2 == 0 and shown.shape == drawn.shape == (64, 96, 3)
    diff = np.abs(shown - drawn).max(axis=-1)
    assert diff.mean() < 1.0 and np.mean(diff > 3) < 0.02


def test_a_data_set_of_a_splat_pairs_clean_and_snowy_views_with_masks(table_ply, tmp_path):
    import shutil

    shutil.copy(table_ply, tmp_path / "table.ply")
    spec = dataset_spec(tmp_path, count=2, scenes='["table.ply"]')
    assert cli.main(["dataset", str(spec)]) == 0
    samples = sorted((tmp_path / "set").glob("samples/*"))
    assert len(samples) == 2
    for s in samples:
        record = json.loads((s / "record.json").read_text())
        assert record.get("status", "ok") != "failed"
        clean = np.asarray(Image.open(s / "clean.png")).astype(int)
        snowy = np.asarray(Image.open(s / "snowy.png")).astype(int)
        mask = np.asarray(Image.open(s / "mask.png")) > 0
        assert 0.05 < mask.mean() < 0.95
        # the snowy view is whiter where the mask says snow, the same elsewhere but for the background
        assert snowy[mask].mean() > clean[mask].mean() + 20


def test_a_capture_beside_its_splat_gives_its_training_views_snowy(table_splat, tmp_path):
    """A transforms.json of three level cameras round the table, in a z-up world, and the
    splat written in that world: capture levels both and snows each view."""
    from splat_helpers import write_in_axes

    root = tmp_path / "cap"
    (root / "images").mkdir(parents=True)
    write_in_axes(table_splat, root / "splat.ply", Z_UP_TO_Y_UP.T)  # y up -> z up
    w, h, fl = 96, 72, 80.0
    frames = []
    for i, a in enumerate(np.radians([20.0, 140.0, 260.0])):
        eye = np.array([5.0 * np.cos(a), 5.0 * np.sin(a), 2.5])  # z up
        c2w = cv_look_at(eye, (0.0, 0.0, 0.3), up=(0.0, 0.0, 1.0))
        Image.fromarray(np.full((h, w, 3), 90, np.uint8)).save(root / "images" / f"{i}.png")
        frames.append({"file_path": f"images/{i}.png", "transform_matrix": (c2w @ np.diag([1, -1, -1, 1.0])).tolist()})
    (root / "transforms.json").write_text(json.dumps({"fl_x": fl, "fl_y": fl, "cx": w / 2, "cy": h / 2, "w": w, "h": h,
                                                      "frames": frames}))
    rc, said = run("capture", root, "--mesh", root / "splat.ply", "-o", tmp_path / "out")
    assert rc == 0 and "Gaussians" in said
    up = json.loads((tmp_path / "out" / "capture.json").read_text())["up_in_capture"]
    np.testing.assert_allclose(up, [0, 0, 1], atol=1e-6)
    for i in range(3):
        clean, snowy, mask = (np.asarray(Image.open(tmp_path / "out" / k / "images" / f"{i}.png")).astype(int)
                              for k in ("clean", "snowy", "mask"))
        mask = mask > 0
        assert 0.2 < mask.mean() < 0.95
        assert snowy[mask].mean() > clean[mask].mean() + 60  # snow over the grey photo
        assert np.abs(snowy[~mask] - clean[~mask]).mean() < 15  # and little elsewhere
