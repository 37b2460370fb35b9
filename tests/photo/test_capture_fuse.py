"""TSDF fusion of a capture's depth maps (photo/fuse.py), against depth ray cast here by an
independent tracer (trimesh's ray module) from a box on a ground plane whose surface is
known in closed form. One of the four cameras has a distorted (OPENCV) lens."""

from __future__ import annotations

import json

import numpy as np
import pycolmap
import pytest
import trimesh
from PIL import Image
from scipy.spatial import cKDTree

from helpers import cv_look_at
from snowcover.errors import InputError, ParamError
from snowcover.photo.capture import read_capture
from snowcover.photo.fuse import default_voxel_size, fuse_tsdf
from snowcover.srgb import srgb_to_linear

W, H, F = 160, 120, 120.0                 # image size (px) and focal length (px)
GROUND_Z = 0.013                          # the ground's height, m (off the voxel lattice)
BOX_HALF = np.array([0.5, 0.4, 0.3])      # half extents of the box on the ground, m
BOX_CENTRE = np.array([0.0, 0.0, GROUND_Z + BOX_HALF[2]])
GROUND_HALF = 1.5                         # the ground is a square of this half side, m
VOXEL = 0.037                             # m
RED, GREEN = (200, 40, 40), (40, 160, 40)  # the box's and the ground's colours, sRGB 8-bit
#: the distorted camera's lens (COLMAP OPENCV order: k1, k2, p1, p2)
LENS = (-0.2, 0.05, 0.002, -0.001)


def scene() -> trimesh.Trimesh:
    g = GROUND_HALF
    ground = trimesh.Trimesh([(-g, -g, GROUND_Z), (g, -g, GROUND_Z), (g, g, GROUND_Z), (-g, g, GROUND_Z)],
                             [(0, 1, 2), (0, 2, 3)])
    box = trimesh.creation.box(extents=2 * BOX_HALF)
    box.apply_translation(BOX_CENTRE)
    return trimesh.util.concatenate([ground, box])


def surface_distance(p: np.ndarray) -> np.ndarray:
    """(n,) distance, m, from points (n, 3) to the visible surface: the box's sides and top
    and the ground square outside the box's footprint."""
    d = np.abs(p - BOX_CENTRE) - BOX_HALF
    box = np.abs(np.linalg.norm(np.maximum(d, 0), axis=1) + np.minimum(d.max(axis=1), 0))
    xy = np.abs(p[:, :2])
    in_footprint = (xy < BOX_HALF[:2]).all(axis=1)
    d2 = np.where(in_footprint, (BOX_HALF[:2] - xy).min(axis=1),
                  np.linalg.norm(np.maximum(xy - GROUND_HALF, 0), axis=1))
    return np.minimum(box, np.hypot(p[:, 2] - GROUND_Z, d2))


def look_at(eye, target=BOX_CENTRE, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    return cv_look_at(eye, target, up)


def ray_cast(mesh, c2w, distortion=()):
    """(z-depth (H, W) float32 m, 0 where no hit; colour (H, W, 3) uint8) through each pixel
    centre of a camera of focal F at the image centre, OpenCV axes, optionally distorted."""
    cx, cy = (W - 1) / 2, (H - 1) / 2
    rows, cols = np.mgrid[0:H, 0:W].astype(np.float64)
    pix = np.stack([cols.ravel(), rows.ravel()], axis=1)
    if distortion:   # rays of the distorted pixels, through COLMAP's own lens model
        cam = pycolmap.Camera(model="OPENCV", width=W, height=H, params=[F, F, cx + 0.5, cy + 0.5, *distortion])
        xy = cam.cam_from_img(pix + 0.5)
    else:
        xy = (pix - (cx, cy)) / F
    d_world = np.c_[xy, np.ones(len(xy))] @ c2w[:3, :3].T
    eye = c2w[:3, 3]
    loc, ray, _ = mesh.ray.intersects_location(np.tile(eye, (len(d_world), 1)), d_world, multiple_hits=False)
    z = np.zeros(H * W, np.float32)
    z[ray] = (loc - eye) @ c2w[:3, 2]
    colour = np.zeros((H * W, 3), np.uint8)
    colour[ray] = np.where((loc[:, 2] > GROUND_Z + 1e-3)[:, None], RED, GREEN)
    return z.reshape(H, W), colour.reshape(H, W, 3)


def make_capture(root, world=np.eye(3), azimuths_deg=(30, 120, 210, 300)):
    """A transforms.json capture of four views around the box in ``root``, with depth: .npy
    metres, one PNG16 in millimetres, the last view through a distorted lens. ``world``:
    (3, 3) rotation the scene and cameras are written in (identity: z up, as nerfstudio's
    convention; Z_UP_TO_Y_UP: a y-up world, the file saying neither)."""
    mesh = scene()
    mesh.vertices = mesh.vertices @ np.asarray(world).T
    frames = []
    for i, a in enumerate(np.radians(azimuths_deg)):
        c2w = look_at(np.asarray(world) @ (2.6 * np.cos(a), 2.6 * np.sin(a), 2.0), np.asarray(world) @ BOX_CENTRE,
                      np.asarray(world) @ (0.0, 0.0, 1.0))
        distortion = LENS if i == 3 else ()
        z, colour = ray_cast(mesh, c2w, distortion)
        (root / "images").mkdir(exist_ok=True)
        (root / "depth").mkdir(exist_ok=True)
        Image.fromarray(colour).save(root / "images" / f"{i}.png")
        if i == 1:
            Image.fromarray(np.rint(z * 1000).astype(np.uint16)).save(root / "depth" / f"{i}.png")
        else:
            np.save(root / "depth" / f"{i}.npy", z)
        frame = {"file_path": f"images/{i}.png", "depth_file_path": f"depth/{i}.{'png' if i == 1 else 'npy'}",
                 "transform_matrix": (c2w @ np.diag([1.0, -1.0, -1.0, 1.0])).tolist()}
        frame.update(dict(zip(("k1", "k2", "p1", "p2"), distortion)))
        frames.append(frame)
    doc = {"fl_x": F, "fl_y": F, "cx": W / 2, "cy": H / 2, "w": W, "h": H, "frames": frames}
    (root / "transforms.json").write_text(json.dumps(doc))
    return root


@pytest.fixture(scope="module")
def capture_dir(tmp_path_factory):
    return make_capture(tmp_path_factory.mktemp("fuse"))


@pytest.fixture(scope="module")
def fused(capture_dir):
    return fuse_tsdf(read_capture(capture_dir), voxel_size=VOXEL)


def test_fused_surface_lies_on_the_true_surface(fused):
    p = fused.positions.astype(np.float64)
    assert len(p) > 1000
    assert surface_distance(p).max() < 2 * VOXEL
    assert np.median(surface_distance(p)) < 0.25 * VOXEL


def test_fused_mesh_covers_the_box_top_facing_up(fused):
    p = fused.positions.astype(np.float64)
    inset = BOX_HALF[:2] - 2 * VOXEL
    gx, gy = np.meshgrid(np.linspace(-inset[0], inset[0], 12), np.linspace(-inset[1], inset[1], 10))
    top = np.c_[gx.ravel(), gy.ravel(), np.full(gx.size, BOX_CENTRE[2] + BOX_HALF[2])]
    gap, _ = cKDTree(p).query(top)
    assert gap.max() < VOXEL
    on_top = (np.abs(p[:, :2]) < inset).all(axis=1) & (p[:, 2] > BOX_CENTRE[2])
    assert on_top.sum() > 100
    assert fused.normals[on_top, 2].min() > 0.9        # wound to face the cameras (up)
    # colours: the photos', as linear RGB
    np.testing.assert_allclose(np.median(fused.colors[on_top], axis=0),
                               [*srgb_to_linear(np.array(RED) / 255), 1.0], atol=0.02)
    ground = (np.abs(p[:, :2]) > BOX_HALF[:2] + 3 * VOXEL).any(axis=1) & (np.abs(p[:, :2]) < 1.2).all(axis=1)
    np.testing.assert_allclose(np.median(fused.colors[ground, :3], axis=0),
                               srgb_to_linear(np.array(GREEN) / 255), atol=0.02)
    assert fused.colors.dtype == np.float32


def test_default_voxel_and_max_depth(capture_dir, fused):
    cap = read_capture(capture_dir)
    voxel = default_voxel_size(cap.views)
    assert 0.01 < voxel < 0.2
    mesh = fuse_tsdf(cap)
    assert surface_distance(mesh.positions.astype(np.float64)).max() < 2 * voxel
    # depths beyond 2.8 m are left out: every vertex lies nearer than that along the
    # optical axis of some camera (within the truncation band), and far ground is gone
    near = fuse_tsdf(cap, voxel_size=VOXEL, max_depth=2.8)
    z = [(near.positions - v.camera_to_world[:3, 3]) @ v.camera_to_world[:3, 2] for v in cap.views]
    assert np.min(z, axis=0).max() < 2.8 + 2 * VOXEL
    assert len(near.positions) < 0.8 * len(fused.positions)


def test_fuse_bad_input(capture_dir, tmp_path):
    cap = read_capture(capture_dir)
    doc = json.loads((capture_dir / "transforms.json").read_text())
    for frame in doc["frames"]:
        del frame["depth_file_path"]
    (tmp_path / "images").symlink_to(capture_dir / "images")
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="none of the capture's 4 views has a depth map"):
        fuse_tsdf(read_capture(tmp_path))
    for bad in (0, -0.1, float("nan"), "fine"):
        with pytest.raises(ParamError, match="voxel_size must be a positive number"):
            fuse_tsdf(cap, voxel_size=bad)
    with pytest.raises(ParamError, match="max_depth"):
        fuse_tsdf(cap, max_depth=-1)
    with pytest.raises(InputError, match="no view has a depth to fuse"):
        fuse_tsdf(cap, voxel_size=VOXEL, max_depth=0.5)
    np.save(tmp_path / "small.npy", np.ones((10, 10), np.float32))
    doc["frames"][0]["depth_file_path"] = "small.npy"
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="small.npy: the depth is 10×10 pixels but the image is 160×120"):
        fuse_tsdf(read_capture(tmp_path), voxel_size=VOXEL)
