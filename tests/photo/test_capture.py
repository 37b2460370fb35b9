"""Multi-view captures (photo/capture.py) and undistortion (photo/undistort.py), on tiny
captures written here: COLMAP models written by pycolmap itself (binary and text) and
transforms.json files, with cameras and poses whose projections are known."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pycolmap
import pytest
from PIL import Image

from helpers import cv_look_at
from snowcover.errors import InputError, ParamError
from snowcover.photo.capture import OPENGL_TO_OPENCV, View, read_capture
from snowcover.photo.undistort import undistort

W, H = 80, 60   # image size, pixels
#: COLMAP parameters (px; principal point in COLMAP's convention, pixel centres at +0.5)
CAMERAS = {
    "SIMPLE_PINHOLE": [90.0, 40.0, 30.0],
    "PINHOLE": [95.0, 105.0, 41.5, 29.0],
    "SIMPLE_RADIAL": [100.0, 40.5, 30.5, -0.3],
    "OPENCV": [98.0, 102.0, 39.0, 31.0, -0.25, 0.06, 0.004, -0.003],
}
TARGET = np.array([0.2, -0.1, 0.3])     # every camera looks at this world point


def look_at(eye, target=TARGET, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) camera-to-world in OpenCV camera axes, z-up world."""
    return cv_look_at(eye, target, up)


EYES = [(3.0, 0.5, 1.5), (-0.5, 2.5, 1.0), (-2.0, -2.0, 2.5), (1.0, -3.0, 0.5)]
POSES = [look_at(e) for e in EYES]


def save_png(path, size=(W, H), value=128):
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.full((size[1], size[0], 3), value, np.uint8)).save(path)


def colmap_capture(root, model_dir="sparse/0", text=False, with_images=True):
    """A COLMAP capture: one camera of each model, image i seen by camera i + 1 at POSES[i]."""
    rec = pycolmap.Reconstruction()
    for i, (model, params) in enumerate(CAMERAS.items()):
        rec.add_camera_with_trivial_rig(pycolmap.Camera(model=model, width=W, height=H, params=params,
                                                        camera_id=i + 1))
        cam_from_world = pycolmap.Rigid3d(np.linalg.inv(POSES[i])[:3])
        rec.add_image_with_trivial_frame(pycolmap.Image(name=f"view{i}.png", camera_id=i + 1, image_id=i + 1),
                                         cam_from_world)
    folder = root / model_dir
    folder.mkdir(parents=True, exist_ok=True)
    (rec.write_text if text else rec.write)(str(folder))
    if with_images:
        for i in range(len(CAMERAS)):
            save_png(root / "images" / f"view{i}.png")
    return rec


def camera_K(model, params) -> np.ndarray:
    """OpenCV-convention K of COLMAP parameters: the principal point 0.5 px up and left."""
    fx, fy, cx, cy = ([params[0], params[0], *params[1:3]] if model.startswith("SIMPLE")
                      else params[:4])
    return np.array([[fx, 0, cx - 0.5], [0, fy, cy - 0.5], [0, 0, 1]])


def distort(model, K, distortion, xy):
    """Pixels (OpenCV convention) of normalised camera points (x/z, y/z) through ``model``,
    with the camera models' formulas written out here (COLMAP's camera_models.h)."""
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    if model == "SIMPLE_RADIAL":
        (k,) = distortion
        xd, yd = x * (1 + k * r2), y * (1 + k * r2)
    else:
        k1, k2, p1, p2 = distortion
        radial = 1 + k1 * r2 + k2 * r2 * r2
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + 2 * p2 * x * y + p1 * (r2 + 2 * y * y)
    return np.stack([K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1)


def project(view, world):
    """Pinhole pixel (OpenCV) of world points through the view's K and camera_to_world."""
    cam = (np.linalg.inv(view.camera_to_world) @ np.c_[world, np.ones(len(world))].T)[:3].T
    assert (cam[:, 2] > 0).all()
    uv = (view.K @ (cam / cam[:, 2:]).T).T
    return uv[:, :2], cam


# --- COLMAP ------------------------------------------------------------------------------------
@pytest.mark.parametrize("text", [False, True], ids=["bin", "txt"])
@pytest.mark.parametrize("layout", ["capture", "sparse", "model"])
def test_colmap_cameras_and_poses_round_trip(tmp_path, text, layout):
    model_dir = "sparse" if layout == "sparse" else "sparse/0"
    rec = colmap_capture(tmp_path, model_dir, text)
    cap = read_capture(tmp_path / model_dir if layout == "model" else tmp_path)
    assert cap.kind == "colmap" and cap.up is None and cap.root == tmp_path
    assert [v.name for v in cap.views] == [f"view{i}.png" for i in range(4)]
    rng = np.random.default_rng(1)
    world = TARGET + rng.uniform(-0.3, 0.3, (20, 3))
    for i, (view, (model, params)) in enumerate(zip(cap.views, CAMERAS.items())):
        assert view.model == model and view.size == (W, H)
        assert view.image_path == tmp_path / "images" / view.name and view.depth_path is None
        np.testing.assert_allclose(view.camera_to_world, POSES[i], atol=1e-9)
        np.testing.assert_allclose(view.K, camera_K(model, params))
        n_focal = 1 if model.startswith("SIMPLE") else 2
        assert view.distortion == tuple(params[n_focal + 2:])
        # the target is on the optical axis: it lands on the principal point
        uv, _ = project(view, TARGET[None])
        np.testing.assert_allclose(uv[0], view.K[:2, 2], atol=1e-6)
        # every point lands where COLMAP itself projects it, less half a pixel
        expected = np.array([rec.images[i + 1].project_point(p) for p in world]) - 0.5
        uv, cam = project(view, world)
        if view.distortion:
            uv = distort(model, view.K, view.distortion, cam[:, :2] / cam[:, 2:])
        np.testing.assert_allclose(uv, expected, atol=1e-6)


def test_colmap_distortion_in_colmap_order(tmp_path):
    colmap_capture(tmp_path)
    views = read_capture(tmp_path).views
    assert [v.distortion for v in views] == [(), (), (-0.3,), (-0.25, 0.06, 0.004, -0.003)]
    np.testing.assert_allclose(views[1].K, [[95, 0, 41], [0, 105, 28.5], [0, 0, 1]])


def test_colmap_dense_workspace_depth_maps(tmp_path):
    colmap_capture(tmp_path, "sparse")
    depth_dir = tmp_path / "stereo" / "depth_maps"
    depth_dir.mkdir(parents=True)
    z = np.linspace(1.0, 3.0, W * H, dtype=np.float32).reshape(H, W)
    pycolmap.DepthMap.from_array(z, 1.0, 3.0).write(str(depth_dir / "view1.png.geometric.bin"))
    pycolmap.DepthMap.from_array(z, 1.0, 3.0).write(str(depth_dir / "view2.png.photometric.bin"))
    views = read_capture(tmp_path).views
    assert [v.depth_path and v.depth_path.name for v in views] == [
        None, "view1.png.geometric.bin", "view2.png.photometric.bin", None]
    from snowcover.photo.fuse import read_view_depth
    np.testing.assert_array_equal(read_view_depth(views[1]), z)


# --- transforms.json ---------------------------------------------------------------------------
def write_transforms(root, doc, images=("a.png",), size=(W, H)):
    for name in images:
        save_png(root / name, size)
    (root / "transforms.json").write_text(json.dumps(doc))


def test_transforms_opengl_axes_become_opencv(tmp_path):
    c2w_cv = POSES[2]
    c2w_gl = c2w_cv @ np.diag([1.0, -1.0, -1.0, 1.0])  # camera y up, z back (OpenGL/Blender)
    # the OpenGL camera looks down its -z: the target lies along -z_gl
    assert np.dot(TARGET - EYES[2], c2w_gl[:3, 2]) < 0
    write_transforms(tmp_path, {"fl_x": 70.0, "fl_y": 72.0, "cx": 40.0, "cy": 30.0, "w": W, "h": H,
                                "frames": [{"file_path": "a.png", "transform_matrix": c2w_gl.tolist()}]})
    cap = read_capture(tmp_path / "transforms.json")
    (view,) = cap.views
    assert cap.kind == "transforms" and view.model == "PINHOLE" and view.distortion == ()
    np.testing.assert_allclose(view.camera_to_world, c2w_cv, atol=1e-12)
    np.testing.assert_allclose(view.camera_to_world, c2w_gl @ OPENGL_TO_OPENCV)
    np.testing.assert_allclose(view.K, [[70, 0, 39.5], [0, 72, 29.5], [0, 0, 1]])
    uv, cam = project(view, np.array([TARGET, TARGET + 0.1 * c2w_cv[:3, 0]]))
    np.testing.assert_allclose(uv[0], (39.5, 29.5), atol=1e-9)     # on the axis
    assert uv[1, 0] > 39.5 + 1 and abs(uv[1, 1] - 29.5) < 1e-9      # camera right -> image right
    assert cap.up is None                                           # the file says no up
    np.testing.assert_allclose(cap.convention, (0, 0, 1))            # its tool's convention does


def test_transforms_as_nerfstudio_writes_a_colmap_model_read_the_same(tmp_path):
    """nerfstudio's colmap_to_json (keep_original_world_coordinate): cx, cy copied, the
    camera's y and z columns negated — both files must give the same views."""
    rec = colmap_capture(tmp_path / "colmap")
    frames = []
    for i, (model, p) in enumerate(CAMERAS.items()):
        K = camera_K(model, p)      # nerfstudio's parse_colmap_camera_params, written out
        n_focal = 1 if model.startswith("SIMPLE") else 2
        cam = dict(fl_x=K[0, 0], fl_y=K[1, 1], cx=K[0, 2] + 0.5, cy=K[1, 2] + 0.5,
                   **dict(zip(("k1", "k2", "p1", "p2"), p[n_focal + 2:])))
        c2w = np.eye(4)
        c2w[:3] = rec.images[i + 1].cam_from_world().inverse().matrix()
        c2w[0:3, 1:3] *= -1
        frames.append({"file_path": f"images/view{i}.png", "transform_matrix": c2w.tolist(), "w": W, "h": H,
                       **cam})
    (tmp_path / "colmap" / "transforms.json").write_text(json.dumps({"camera_model": "OPENCV", "frames": frames}))
    a = read_capture(tmp_path / "colmap" / "sparse" / "0").views
    b = read_capture(tmp_path / "colmap" / "transforms.json").views
    for va, vb in zip(a, b):
        np.testing.assert_allclose(vb.K, va.K, atol=1e-12)
        np.testing.assert_allclose(vb.camera_to_world, va.camera_to_world, atol=1e-12)
        assert vb.image_path == va.image_path
    assert [v.model for v in b] == ["PINHOLE", "PINHOLE", "OPENCV", "OPENCV"]
    assert b[2].distortion == (-0.3, 0.0, 0.0, 0.0)


def test_transforms_instant_ngp_fields(tmp_path):
    """camera_angle_x (radians), per-frame overrides, extensionless paths, depth_path,
    integer_depth_scale and "up"."""
    angle = 1.2
    pose = (POSES[0] @ np.diag([1.0, -1.0, -1.0, 1.0])).tolist()
    doc = {"camera_angle_x": angle, "integer_depth_scale": 0.0005, "up": [0, 2, 0], "k1": 0.0, "p2": 0.0,
           "frames": [{"file_path": "./train/r_0", "transform_matrix": pose, "depth_path": "depth/r_0.png"},
                      {"file_path": "train/r_1.png", "transform_matrix": pose, "fl_x": 50.0, "cx": 30.0,
                       "k1": -0.1, "p1": 0.01}]}
    write_transforms(tmp_path, doc, images=("train/r_0.png", "train/r_1.png"))
    cap = read_capture(tmp_path)
    v0, v1 = cap.views
    assert v0.name == "./train/r_0" and v0.image_path.name == "r_0.png"
    f = 0.5 * W / np.tan(angle / 2)
    np.testing.assert_allclose(v0.K, [[f, 0, W / 2 - 0.5], [0, f, H / 2 - 0.5], [0, 0, 1]])
    assert v0.model == "PINHOLE" and v0.depth_path == tmp_path / "depth" / "r_0.png"
    np.testing.assert_allclose(v1.K, [[50, 0, 29.5], [0, 50, H / 2 - 0.5], [0, 0, 1]])
    assert v1.model == "OPENCV" and v1.distortion == (-0.1, 0.0, 0.01, 0.0) and v1.depth_path is None
    np.testing.assert_allclose(cap.up, (0, 1, 0))
    assert cap.depth_scale == 0.0005


# --- undistortion ------------------------------------------------------------------------------
def blobs(points, size, sigma=1.2):
    """(h, w) float32 sum of Gaussian spots (peak 1) centred on pixels ``points`` (OpenCV)."""
    rows, cols = np.mgrid[0:size[1], 0:size[0]].astype(np.float64)
    img = np.zeros((size[1], size[0]))
    for u, v in points:
        img += np.exp(-((cols - u) ** 2 + (rows - v) ** 2) / (2 * sigma * sigma))
    return img.astype(np.float32)


def centroids(img, near, radius=4):
    rows, cols = np.mgrid[0:img.shape[0], 0:img.shape[1]].astype(np.float64)
    out = []
    for u, v in near:
        w = np.where((np.abs(cols - u) <= radius) & (np.abs(rows - v) <= radius), img.astype(np.float64), 0.0)
        w = np.clip(w - 0.05 * w.max(), 0, None)
        out.append(((w * cols).sum() / w.sum(), (w * rows).sum() / w.sum()))
    return np.array(out)


#: wide-angle lenses (normalised coordinates up to ±0.8), whose distortion moves points by pixels
WIDE = {"SIMPLE_RADIAL": [50.0, 40.5, 30.5, -0.2], "OPENCV": [52.0, 55.0, 39.0, 31.0, -0.15, 0.02, 0.004, -0.003]}


def wide_view(model) -> View:
    n_focal = 1 if model.startswith("SIMPLE") else 2
    return View("wide.png", Path("wide.png"), (W, H), camera_K(model, WIDE[model]), model,
                tuple(WIDE[model][n_focal + 2:]), np.eye(4))


@pytest.mark.parametrize("model", ["SIMPLE_RADIAL", "OPENCV"])
@pytest.mark.parametrize("kind", ["float", "rgb8"])
def test_undistorted_points_land_on_their_pinhole_pixels(model, kind):
    view = wide_view(model)
    xy = np.array([(x, y) for x in np.linspace(-0.55, 0.55, 5) for y in np.linspace(-0.4, 0.4, 3)])
    distorted = distort(model, view.K, view.distortion, xy)
    img = blobs(distorted, view.size)
    if kind == "rgb8":
        img = np.repeat(np.rint(img * 255).astype(np.uint8)[..., None], 3, axis=2)
    out, K = undistort(view, img)
    assert out.dtype == img.dtype and out.shape[2:] == img.shape[2:]
    assert out.shape[:2] != img.shape[:2]           # COLMAP's undistorter resizes
    assert K[0, 1] == 0 and K[2].tolist() == [0, 0, 1]
    expected = (K @ np.c_[xy, np.ones(len(xy))].T).T[:, :2]
    found = centroids(out if out.ndim == 2 else out[..., 0], expected)
    assert np.abs(found - expected).max() < 0.5
    # ... while in the distorted image the spots lie pixels away from the pinhole's
    assert np.abs(distorted - (view.K @ np.c_[xy, np.ones(len(xy))].T).T[:, :2]).max() > 2.0


def test_undistort_warps_as_colmap_for_every_dtype(tmp_path):
    """pycolmap's own warp (8-bit RGB) and the remap (float, 16-bit) give the same image."""
    colmap_capture(tmp_path)
    view = read_capture(tmp_path).views[3]
    rows, cols = np.mgrid[0:H, 0:W]
    rgb = np.dstack([cols * 3, rows * 4, (cols + rows) * 2]).astype(np.uint8)
    by_colmap, K1 = undistort(view, rgb)
    by_remap, K2 = undistort(view, rgb.astype(np.float32))
    wide, _ = undistort(view, rgb.astype(np.uint16) * 200)
    np.testing.assert_array_equal(K1, K2)
    assert np.abs(by_colmap - by_remap).max() <= 1.0
    assert np.abs(wide / 200.0 - by_remap).max() <= 0.51
    depth = rows.astype(np.float32) + 1
    near, _ = undistort(view, depth, interpolation="nearest")
    assert set(np.unique(near)) <= set(np.unique(depth)) | {0.0}


def test_undistort_leaves_pinhole_views_alone(tmp_path):
    colmap_capture(tmp_path)
    view = read_capture(tmp_path).views[1]
    img = np.zeros((H, W, 4), np.uint8)
    out, K = undistort(view, img)
    assert out is img
    np.testing.assert_array_equal(K, view.K)
    with pytest.raises(ParamError, match="80×60"):
        undistort(view, np.zeros((10, 10)))


# --- bad input ---------------------------------------------------------------------------------
def test_bad_folders(tmp_path):
    with pytest.raises(InputError, match="neither a COLMAP model .* nor a transforms.json"):
        read_capture(tmp_path)
    with pytest.raises(InputError, match="no such file"):
        read_capture(tmp_path / "nothing")
    colmap_capture(tmp_path / "a", with_images=False)
    with pytest.raises(InputError, match=r"a/images: the COLMAP model's image folder is missing"):
        read_capture(tmp_path / "a")
    colmap_capture(tmp_path / "b")
    (tmp_path / "b" / "images" / "view2.png").unlink()
    (tmp_path / "b" / "images" / "view3.png").unlink()
    with pytest.raises(InputError, match=r"view2.png: image of .* not found \(and 1 more of 4\)"):
        read_capture(tmp_path / "b")
    colmap_capture(tmp_path / "c")       # images= names another folder
    views = read_capture(tmp_path / "b", images=tmp_path / "c" / "images").views
    assert [v.image_path for v in views] == [tmp_path / "c" / "images" / f"view{i}.png" for i in range(4)]
    images_bin = tmp_path / "b" / "sparse" / "0" / "images.bin"
    whole = images_bin.read_bytes()
    images_bin.write_bytes(whole[:5])
    with pytest.raises(InputError, match=r"images.bin: cut short or corrupt: 5 bytes cannot hold"):
        read_capture(tmp_path / "b")
    images_bin.write_bytes(whole[:40])
    with pytest.raises(InputError, match=r"0: cannot read the COLMAP model \(corrupt or cut short\?\)"):
        read_capture(tmp_path / "b")


def test_unsupported_camera_models(tmp_path):
    rec = pycolmap.Reconstruction()
    rec.add_camera_with_trivial_rig(pycolmap.Camera(model="OPENCV_FISHEYE", width=W, height=H,
                                                    params=[90, 90, 40, 30, 0, 0, 0, 0], camera_id=1))
    rec.add_image_with_trivial_frame(pycolmap.Image(name="a.png", camera_id=1, image_id=1),
                                     pycolmap.Rigid3d(np.linalg.inv(POSES[0])[:3]))
    (tmp_path / "sparse").mkdir()
    rec.write(str(tmp_path / "sparse"))
    save_png(tmp_path / "images" / "a.png")
    with pytest.raises(ParamError, match="OPENCV_FISHEYE model; snowcover reads SIMPLE_PINHOLE, PINHOLE, "
                                         "SIMPLE_RADIAL, OPENCV"):
        read_capture(tmp_path)
    pose = np.eye(4).tolist()
    for extra, match in [({"camera_model": "OPENCV_FISHEYE"}, "'OPENCV_FISHEYE' camera model is not supported"),
                         ({"is_fisheye": True}, "instant-ngp's 'is_fisheye' camera model"),
                         ({"latlong": True}, "latlong"), ({"k3": 0.01}, "FULL_OPENCV")]:
        write_transforms(tmp_path, {"fl_x": 50, **extra, "frames": [{"file_path": "a.png", "transform_matrix": pose}]})
        with pytest.raises(ParamError, match=match):
            read_capture(tmp_path)


@pytest.mark.parametrize("doc, match", [
    ("{not json", "cannot read the capture as JSON"),
    ({"fl_x": 50}, 'no "frames" list'),
    ({"fl_x": 50, "frames": []}, '"frames" list is empty'),
    ({"frames": [{"file_path": "a.png", "transform_matrix": np.eye(4).tolist()}]}, "frame 0 .a.png.: no focal length"),
    ({"fl_x": "wide", "frames": [{"file_path": "a.png", "transform_matrix": np.eye(4).tolist()}]},
     '"fl_x" must be a finite number'),
    ({"fl_x": 50, "frames": [{"file_path": "a.png"}]}, 'no "transform_matrix"'),
    ({"fl_x": 50, "frames": [{"file_path": "a.png", "transform_matrix": [[1, 0, 0, float("nan")], [0, 1, 0, 0],
                                                                          [0, 0, 1, 0], [0, 0, 0, 1]]}]},
     "the pose of a.png is not a finite 4×4 matrix .NaN"),
    ({"fl_x": 50, "frames": [{"file_path": "a.png", "transform_matrix": [[1, 0, 0], [0, 1, 0]]}]}, "2×3 array"),
    ({"fl_x": 50, "frames": [{"file_path": "a.png", "transform_matrix": (2 * np.eye(4)).tolist()}]},
     "not a rotation and a translation"),
    ({"fl_x": 50, "frames": [{"file_path": "b.png", "transform_matrix": np.eye(4).tolist()}]}, "b.png: image of"),
    ({"fl_x": 50, "w": 81, "h": 60, "frames": [{"file_path": "a.png", "transform_matrix": np.eye(4).tolist()}]},
     "a.png: the image is 80×60 pixels but transforms.json says 81×60"),
])
def test_bad_transforms(tmp_path, doc, match):
    save_png(tmp_path / "a.png")
    (tmp_path / "transforms.json").write_text(doc if isinstance(doc, str) else json.dumps(doc))
    with pytest.raises(InputError, match=match) as e:
        read_capture(tmp_path)
    assert "\n" not in str(e.value)


def test_colmap_pose_with_nan_and_wrong_image_size(tmp_path):
    colmap_capture(tmp_path)
    save_png(tmp_path / "images" / "view1.png", size=(40, 30))
    with pytest.raises(InputError, match="view1.png: the image is 40×30 pixels but its COLMAP camera 2 is 80×60"):
        read_capture(tmp_path)
    rec = pycolmap.Reconstruction()
    rec.add_camera_with_trivial_rig(pycolmap.Camera(model="PINHOLE", width=W, height=H, params=[90, 90, 40, 30],
                                                    camera_id=1))
    bad = np.linalg.inv(POSES[0])[:3]
    bad[0, 3] = np.nan
    rec.add_image_with_trivial_frame(pycolmap.Image(name="view0.png", camera_id=1, image_id=1), pycolmap.Rigid3d(bad))
    rec.write(str(tmp_path / "sparse" / "0"))
    with pytest.raises(InputError, match="the pose of view0.png is not a finite 4×4 matrix"):
        read_capture(tmp_path)
