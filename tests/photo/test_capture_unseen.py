"""A capture fused from its depth maps (no mesh) has only what some view saw: the matter
behind each view's surface, carved by every view's free space (photo/unseen.py,
views_shelter), shelters the floor under an arcade's gallery whose ceiling, a little above
the eyes, the views graze at most. Depth ray cast by an independent tracer; the truth is
the mesh path. (Measured: the fused surface alone leaves 10 % of the sheltered floor
bare, with the matter behind it 99.3 %; the open floor 99.9 % snowy either way.)"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh
from PIL import Image

from helpers import cv_look_at, run
from snowcover import SnowParams
from snowcover.demo import arcade_scene
from snowcover.photo.camera import PhotoCamera
from snowcover.renderer import Renderer

pytest.importorskip("open3d", reason="the capture is fused by open3d's TSDF (the 'capture' extra)")
pytest.importorskip("embreex", reason="the depth is ray cast on Embree (the 'truth' extra)")

W, H, F = 200, 150, 140.0
K = np.array([[F, 0.0, (W - 1) / 2], [0.0, F, (H - 1) / 2], [0.0, 0.0, 1.0]])
#: eyes (x, z) at 1.6 m in the yard, all looking at the gallery (z in [-8, -4], ceiling 4 m up)
EYES = ((-4.0, 3.0), (0.0, 4.0), (4.0, 3.0), (2.0, 1.0))
TARGET = (0.0, 1.5, -7.0)
#: the gallery's ceiling, metres: a little above the eyes, so the views graze it at most
GALLERY_HEIGHT_M = 2.2


def make(root, scene):
    tm = trimesh.util.concatenate([trimesh.Trimesh(m.positions, m.faces, process=False) for m in scene.meshes])
    rows, cols = np.mgrid[0:H, 0:W]
    d_cam = np.stack([(cols - K[0, 2]) / F, (rows - K[1, 2]) / F, np.ones((H, W))], -1).reshape(-1, 3)
    frames, poses = [], []
    (root / "images").mkdir()
    (root / "depth").mkdir()
    for i, (x, z) in enumerate(EYES):
        c2w = cv_look_at((x, 1.6, z), TARGET)
        d_world = d_cam @ c2w[:3, :3].T
        loc, ray, _ = tm.ray.intersects_location(np.tile(c2w[:3, 3], (len(d_world), 1)), d_world,
                                                 multiple_hits=False)
        depth = np.zeros(H * W, np.float32)
        depth[ray] = (loc - c2w[:3, 3]) @ c2w[:3, 2]
        np.save(root / "depth" / f"{i}.npy", depth.reshape(H, W))
        Image.fromarray(np.full((H, W, 3), 128, np.uint8)).save(root / "images" / f"{i}.png")
        frames.append({"file_path": f"images/{i}.png", "depth_file_path": f"depth/{i}.npy",
                       "transform_matrix": (c2w @ np.diag([1.0, -1.0, -1.0, 1.0])).tolist()})
        poses.append(c2w)
    (root / "transforms.json").write_text(json.dumps({"fl_x": F, "fl_y": F, "cx": W / 2, "cy": H / 2, "w": W,
                                                      "h": H, "up": [0, 1, 0], "frames": frames}))
    return poses


@pytest.mark.gl
def test_the_matter_behind_the_views_shelters_a_fused_capture(tmp_path, capsys):
    scene = arcade_scene(height_m=GALLERY_HEIGHT_M)
    root = tmp_path / "cap"
    root.mkdir()
    poses = make(root, scene)
    (tmp_path / "flat.toml").write_text('displacement = "off"\ninclination_noise = 0.0\nexposure_noise = 0.0\n')
    params = SnowParams(displacement="off", inclination_noise=0.0, exposure_noise=0.0)
    shares = {}
    with Renderer((W, H)) as r:
        truths = [r.render(scene, PhotoCamera.from_pose(K, (W, H), m), params) for m in poses]
    for way in ("solid", "none"):
        out = tmp_path / way
        rc, _, err = run(capsys, "capture", str(root), "-o", str(out), "--aov", "--unseen", way,
                         "--params", str(tmp_path / "flat.toml"))
        assert rc in (0, None), err
        bare, snowy = [], []
        for i, truth in enumerate(truths):
            snow = np.load(out / "snow" / "images" / f"{i}.npy")
            up = truth.mask & (truth.normal[..., 1] > math.cos(math.radians(45))) & (snow >= 0) & \
                (np.linalg.norm(np.load(out / "normal" / "images" / f"{i}.npy"), axis=-1) > 0)
            bare.append(snow[up & (truth.snow < 0.5)] < 0.5)
            snowy.append(snow[up & (truth.snow >= 0.5)] >= 0.5)
        shares[way] = (float(np.mean(np.concatenate(bare))), float(np.mean(np.concatenate(snowy))))
    print(f"\nfused arcade: sheltered left bare, open snowed: {shares}")
    assert shares["none"][0] < 0.5, shares                       # the fused surface alone lacks the ceiling
    assert shares["solid"][0] >= 0.85 and shares["solid"][1] >= 0.97, shares
