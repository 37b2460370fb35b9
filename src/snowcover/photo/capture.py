"""Multi-view captures read into views: cameras, poses, images and depth maps (issue 22,
`snowcover capture`).

Two formats:

COLMAP   a sparse model (cameras, images, and in COLMAP 3.12+ rigs and frames; binary .bin or
         text .txt), read by ``pycolmap.Reconstruction``. ``path`` is the capture folder
         holding ``sparse/0/`` or ``sparse/``, or the model folder itself; the images are in
         ``images/`` beside ``sparse/`` (or the folder ``images=`` names). A COLMAP dense
         workspace (what ``colmap image_undistorter`` writes: images/, sparse/, stereo/) is
         one too, and its ``stereo/depth_maps/<image>.geometric.bin`` (else
         ``.photometric.bin``) are the views' depth maps. Only registered images (with a
         pose) are views, sorted by name.
transforms  a ``transforms.json`` of nerfstudio or instant-ngp: intrinsics at the top and
         per frame (a frame's values win), ``frames[].file_path`` relative to the file's
         folder (instant-ngp's extensionless paths get the first of its image extensions
         that exists), ``transform_matrix`` camera-to-world in OpenGL/Blender camera axes (x
         right, y up, z back), ``depth_file_path`` (nerfstudio) or ``depth_path``
         (instant-ngp) per frame, ``integer_depth_scale`` (instant-ngp: world units per
         step of an integer depth). Views keep the file's order.

Conventions of every View: K in OpenCV's pixel convention, the top-left pixel's centre at
(0, 0) — COLMAP's and nerfstudio's/instant-ngp's cx, cy put it at (0.5, 0.5), so 0.5 px
comes off both; ``camera_to_world`` (4, 4) with OpenCV camera axes (x right, y down, z
forward), in the capture's world units and axes (not snowcover's y-up world: ``up`` says
where up is when the format says so). No GL here.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, ParamError
from ..formats.depth import check_intrinsics
from .undistort import COLMAP_PIXEL_CENTRE, SUPPORTED_MODELS, opencv_K, pycolmap_module

#: File a nerfstudio / instant-ngp capture is described in.
TRANSFORMS_NAME = "transforms.json"
#: COLMAP model folders tried under a capture folder, in order.
MODEL_FOLDERS = (Path("sparse") / "0", Path("sparse"))
#: A folder holding either of these is a COLMAP model.
MODEL_MARKERS = ("cameras.bin", "cameras.txt")
#: A COLMAP binary model's files; each starts with its record count, a little-endian uint64.
MODEL_BINARY_FILES = ("cameras.bin", "images.bin", "points3D.bin", "rigs.bin", "frames.bin")
COUNT_BYTES = 8
#: The image folder beside a COLMAP model's ``sparse/``.
IMAGE_FOLDER = "images"
#: COLMAP dense workspace's depth maps: folder, and the kinds tried in order (file
#: ``<image name>.<kind>.bin``).
COLMAP_DEPTH_FOLDER = Path("stereo") / "depth_maps"
COLMAP_DEPTH_KINDS = ("geometric", "photometric")
#: instant-ngp's image extensions, tried in order for a file_path without one.
NGP_IMAGE_EXTENSIONS = ("png", "jpg", "jpeg", "bmp", "gif", "tga", "pic", "pnm", "psd", "exr")
#: OpenGL camera axes (x right, y up, z back) -> OpenCV's (x right, y down, z forward),
#: multiplied on the right of a camera-to-world matrix.
OPENGL_TO_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])
#: World up of a transforms.json without an "up": +z, nerfstudio's documented world
#: convention and where instant-ngp's colmap2nerf.py turns the cameras' mean up.
TRANSFORMS_UP = (0.0, 0.0, 1.0)
#: Largest |RᵀR − I| entry of a pose's rotation (unitless): float32 JSON poses are ~1e-7
#: off; beyond this a matrix scales or shears and is no camera pose.
ROTATION_TOLERANCE = 1e-3
#: nerfstudio camera models whose distortion is k1..k4, p1, p2 (perspective ones).
PERSPECTIVE_MODELS = ("SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV")
#: instant-ngp keys of lenses other than OpenCV's perspective one.
NGP_OTHER_LENSES = ("is_fisheye", "ftheta_p0", "latlong", "equirectangular", "orthographic")


@dataclass(frozen=True, eq=False)
class View:
    """One photograph of a capture.

    name: the image's file name as the capture lists it. image_path: the file.
    size: (w, h) pixels of the image as stored (distorted). K: (3, 3) float64 intrinsics of
    the stored image, px, OpenCV convention (pixel (0, 0)'s centre at (0, 0)).
    model: "SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL" or "OPENCV" (COLMAP's names).
    distortion: the model's coefficients in COLMAP's order: () for pinholes, (k,) for
    SIMPLE_RADIAL, (k1, k2, p1, p2) for OPENCV. camera_to_world: (4, 4) float64, OpenCV
    camera axes (x right, y down, z forward) into the capture's world.
    depth_path: this view's depth map (z along the optical axis on the image's pixel grid),
    or None. Views compare by identity (their arrays have no single truth value).
    """

    name: str
    image_path: Path
    size: tuple[int, int]
    K: np.ndarray
    model: str
    distortion: tuple
    camera_to_world: np.ndarray
    depth_path: Path | None = None


@dataclass(frozen=True, eq=False)
class Capture:
    """A set of views in one world. kind: "colmap" or "transforms". root: the capture's
    folder. up: (3,) float64 unit world up where the file itself says (a transforms.json's
    "up"), else None. convention: (3,) the world up its tool documents where the file is
    silent (transforms.json: +z, TRANSFORMS_UP), None for COLMAP (its world has no up);
    ``twin.choose_up`` decides between them and the cameras. depth_scale: world units per
    step of the capture's integer depth maps when the file says (instant-ngp's
    integer_depth_scale), else None (``formats.depth.read_depth``'s millimetres)."""

    root: Path
    kind: str
    views: tuple[View, ...]
    up: np.ndarray | None
    depth_scale: float | None = None
    convention: np.ndarray | None = None


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.flags.writeable = False
    return a


def _image_size(path: Path) -> tuple[int, int]:
    """(w, h) px of an image file from its header; InputError when it is not one."""
    from ..formats.image import read_with_pillow

    return read_with_pillow(path, lambda im: (int(im.size[0]), int(im.size[1])))


def _check_pose(c2w: np.ndarray, source, name: str) -> np.ndarray:
    """(4, 4) camera-to-world, checked finite and rigid; InputError naming ``source``."""
    if c2w.shape != (4, 4):
        raise InputError(source, f"the pose of {name} is a {'×'.join(map(str, c2w.shape))} array, not a 4×4 matrix")
    if not np.isfinite(c2w).all():
        raise InputError(source, f"the pose of {name} is not a finite 4×4 matrix (NaN or infinity in it)")
    R = c2w[:3, :3]
    if not (np.abs(R.T @ R - np.eye(3)).max() <= ROTATION_TOLERANCE and np.allclose(c2w[3], (0, 0, 0, 1))):
        raise InputError(source, f"the pose of {name} is not a rotation and a translation")
    return _frozen(c2w)


def _missing_images(views_paths: list[Path], source) -> None:
    missing = [p for p in views_paths if not p.is_file()]
    if missing:
        more = f" (and {len(missing) - 1} more of {len(views_paths)})" if len(missing) > 1 else ""
        raise InputError(missing[0], f"image of {source} not found{more}")


# --- COLMAP -------------------------------------------------------------------------------------
def _colmap_root_and_images(model: Path, images) -> tuple[Path, Path]:
    """The capture folder (above ``sparse/``) and its image folder."""
    root = model.parent.parent if model.parent.name == "sparse" else model.parent if model.name == "sparse" else model
    if images is not None:
        folder = Path(images)
        if not folder.is_dir():
            raise InputError(folder, "the image folder given for the COLMAP model does not exist")
        return root, folder
    tried = [d / IMAGE_FOLDER for d in dict.fromkeys((root, model, model.parent))]
    for folder in tried:
        if folder.is_dir():
            return folder.parent, folder
    raise InputError(tried[0], "the COLMAP model's image folder is missing (pass images= to name another)")


def _check_binary_counts(model: Path) -> None:
    """A record count larger than the bytes after it means a file cut short or corrupt;
    COLMAP's reader would loop over that many records of nothing for minutes."""
    for name in MODEL_BINARY_FILES:
        f = model / name
        if f.is_file():
            size = f.stat().st_size
            with open(f, "rb") as fh:
                count = int.from_bytes(fh.read(COUNT_BYTES), "little")
            if size < COUNT_BYTES or count > size - COUNT_BYTES:
                raise InputError(f, f"cut short or corrupt: {size} bytes cannot hold the {count} records it counts")


def _read_colmap(model: Path, images) -> Capture:
    pycolmap = pycolmap_module(model)
    _check_binary_counts(model)
    try:
        rec = pycolmap.Reconstruction(str(model))
    except Exception as e:  # the binding maps COLMAP's C++ failures to ValueError, IndexError, MemoryError...
        first = (str(e).strip().splitlines() or [e.__class__.__name__])[0]
        raise InputError(model, f"cannot read the COLMAP model (corrupt or cut short?): {first}") from None
    root, image_dir = _colmap_root_and_images(model, images)
    posed = sorted((im for im in rec.images.values() if im.has_pose), key=lambda im: im.name)
    if not posed:
        raise InputError(model, "the COLMAP model has no registered images (none has a pose)")
    for camera_id, camera in rec.cameras.items():
        if camera.model.name not in SUPPORTED_MODELS:
            raise ParamError(f"{model}: camera {camera_id} uses COLMAP's {camera.model.name} model; snowcover reads "
                             f"{', '.join(SUPPORTED_MODELS)} (undistort with colmap image_undistorter first)")
    paths = [image_dir / im.name for im in posed]
    _missing_images(paths, f"the COLMAP model {model}")
    views = []
    for im, path in zip(posed, paths):
        camera = rec.cameras[im.camera_id]
        size = (int(camera.width), int(camera.height))
        stored = _image_size(path)
        if stored != size:
            raise InputError(path, f"the image is {stored[0]}×{stored[1]} pixels but its COLMAP camera "
                                   f"{im.camera_id} is {size[0]}×{size[1]}")
        K = check_intrinsics(opencv_K(camera), size, model)
        params = np.asarray(camera.params, dtype=np.float64)
        distortion = tuple(float(params[i]) for i in camera.extra_params_idxs())
        if not all(math.isfinite(d) for d in distortion):
            raise InputError(model, f"camera {im.camera_id}'s distortion holds NaN or infinity")
        c2w = np.eye(4)
        c2w[:3] = im.cam_from_world().inverse().matrix()
        depth = next((d for kind in COLMAP_DEPTH_KINDS
                      if (d := root / COLMAP_DEPTH_FOLDER / f"{im.name}.{kind}.bin").is_file()), None)
        views.append(View(im.name, path, size, _frozen(K), camera.model.name, distortion,
                          _check_pose(c2w, model, im.name), depth))
    return Capture(root, "colmap", tuple(views), None)


# --- transforms.json ----------------------------------------------------------------------------
def _number(doc: dict, key: str, source, where: str):
    """doc[key] as a finite float, None when absent; InputError when not a number."""
    if key not in doc:
        return None
    v = doc[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(source, f'{where}"{key}" must be a finite number, not {v!r}')
    return float(v)


def _focal(doc: dict, axis: str, resolution: int, source, where: str):
    """instant-ngp's order: <axis>_fov (degrees), fl_<axis> (px), camera_angle_<axis> (radians)."""
    fov = _number(doc, f"{axis}_fov", source, where)
    if fov is not None:
        return 0.5 * resolution / math.tan(math.radians(fov) / 2.0)
    fl = _number(doc, f"fl_{axis}", source, where)
    if fl is not None:
        return fl
    angle = _number(doc, f"camera_angle_{axis}", source, where)
    return None if angle is None else 0.5 * resolution / math.tan(angle / 2.0)


FOCAL_KEYS = ("x_fov", "y_fov", "fl_x", "fl_y", "camera_angle_x", "camera_angle_y")
DISTORTION_KEYS = ("k1", "k2", "k3", "k4", "p1", "p2")


def _frame_camera(top: dict, frame: dict, size: tuple[int, int], source, where: str):
    """(K, model, distortion) of one frame: its own intrinsics over the file's."""
    merged = {**top, **frame}
    focal_doc = frame if any(k in frame for k in FOCAL_KEYS) else top
    w, h = size
    fx, fy = _focal(focal_doc, "x", w, source, where), _focal(focal_doc, "y", h, source, where)
    if fx is None and fy is None:
        raise InputError(source, f"{where}no focal length: give fl_x/fl_y or camera_angle_x (radians)")
    fx, fy = fx if fx is not None else fy, fy if fy is not None else fx
    cx, cy = _number(merged, "cx", source, where), _number(merged, "cy", source, where)
    cx = w / 2.0 if cx is None else cx      # instant-ngp's default principal point: the centre
    cy = h / 2.0 if cy is None else cy
    model_name = merged.get("camera_model", "OPENCV")
    lens = next((k for k in NGP_OTHER_LENSES if merged.get(k, False)), None)
    if model_name not in PERSPECTIVE_MODELS or lens:
        name = f"the {model_name!r}" if model_name not in PERSPECTIVE_MODELS else f"instant-ngp's {lens!r}"
        raise ParamError(f"{source}: {where}{name} camera model is not supported; snowcover reads "
                         f"{', '.join(SUPPORTED_MODELS)}")
    if "distortion_params" in merged:   # nerfstudio: [k1, k2, k3, k4, p1, p2]
        values = merged["distortion_params"]
        if not (isinstance(values, list) and len(values) == len(DISTORTION_KEYS)):
            raise InputError(source, f'{where}"distortion_params" must be 6 numbers (k1, k2, k3, k4, p1, p2)')
        merged = {**merged, **dict(zip(DISTORTION_KEYS, values))}
    d = {k: _number(merged, k, source, where) or 0.0 for k in DISTORTION_KEYS}
    if d["k3"] or d["k4"]:
        raise ParamError(f"{source}: {where}k3/k4 distortion (COLMAP's FULL_OPENCV) is not supported; "
                         f"snowcover reads {', '.join(SUPPORTED_MODELS)}")
    # nerfstudio and instant-ngp put pixel centres at +0.5, as COLMAP does (nerfstudio's
    # colmap_to_json copies COLMAP's cx, cy; instant-ngp's default principal point is w / 2)
    K = np.array([[fx, 0.0, cx - COLMAP_PIXEL_CENTRE], [0.0, fy, cy - COLMAP_PIXEL_CENTRE], [0.0, 0.0, 1.0]])
    distortion = (d["k1"], d["k2"], d["p1"], d["p2"])
    model = "OPENCV" if any(distortion) else "PINHOLE"
    return check_intrinsics(K, size, source), model, distortion if model == "OPENCV" else ()


def _resolve(base: Path, name: str) -> Path:
    path = base / name
    if not path.suffix and not path.exists():
        for ext in NGP_IMAGE_EXTENSIONS:
            if path.with_suffix(f".{ext}").exists():
                return path.with_suffix(f".{ext}")
    return path


def _read_transforms(path: Path, images) -> Capture:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(path, f"cannot read the capture as JSON: {e}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("frames"), list):
        raise InputError(path, 'not a transforms.json: no "frames" list')
    if not doc["frames"]:
        raise InputError(path, 'the "frames" list is empty')
    base = Path(images) if images is not None else path.parent
    views, paths = [], []
    for i, frame in enumerate(doc["frames"]):
        if not isinstance(frame, dict) or not isinstance(frame.get("file_path"), str):
            raise InputError(path, f'frame {i} has no "file_path"')
        paths.append(_resolve(base, frame["file_path"]))
    _missing_images(paths, path)
    for i, (frame, image) in enumerate(zip(doc["frames"], paths)):
        where = f"frame {i} ({frame['file_path']}): "
        merged = {**doc, **frame}
        w, h = _number(merged, "w", path, where), _number(merged, "h", path, where)
        stored = _image_size(image)
        if w is not None and h is not None and (int(w), int(h)) != stored:
            raise InputError(image, f"the image is {stored[0]}×{stored[1]} pixels but {path.name} says "
                                    f"{int(w)}×{int(h)}")
        K, model, distortion = _frame_camera(doc, frame, stored, path, where)
        try:
            m = np.array(frame["transform_matrix"], dtype=np.float64)
        except (KeyError, TypeError, ValueError):
            raise InputError(path, f'{where}no "transform_matrix" of numbers') from None
        if m.shape == (3, 4):
            m = np.vstack([m, (0.0, 0.0, 0.0, 1.0)])
        c2w = _check_pose(m, path, frame["file_path"]) @ OPENGL_TO_OPENCV
        depth_name = frame.get("depth_file_path", frame.get("depth_path"))
        depth = (path.parent / depth_name) if isinstance(depth_name, str) else None
        views.append(View(frame["file_path"], image, stored, _frozen(K), model, distortion, _frozen(c2w), depth))
    up = None
    if "up" in doc:
        try:
            up = np.array(doc["up"], dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            raise InputError(path, f'"up" must be 3 numbers, not {doc.get("up")!r}') from None
        if not (np.isfinite(up).all() and np.linalg.norm(up) > 0):
            raise InputError(path, f'"up" must be a finite non-zero vector, not {up.tolist()}')
        up = _frozen(up / np.linalg.norm(up))
    scale = _number(doc, "integer_depth_scale", path, "")
    if scale is not None and scale <= 0:
        raise InputError(path, f'"integer_depth_scale" must be > 0, not {scale:g}')
    return Capture(path.parent, "transforms", tuple(views), up, scale, _frozen(TRANSFORMS_UP))


def read_capture(path, images=None) -> Capture:
    """A capture folder or file -> Capture.

    path: a transforms.json (any .json file) or a folder holding one; or a COLMAP capture
    folder (with ``sparse/0/`` or ``sparse/``) or model folder (cameras/images .bin or .txt).
    images: the image folder (COLMAP; default ``images/`` beside ``sparse/``) or the folder
    transforms.json's image paths are relative to (default the file's own; depth paths stay
    relative to the file's folder). Bad input is one
    InputError naming the file (or ParamError for an unsupported camera model): no model
    and no transforms.json, missing images, a JSON that is not one or lacks frames or
    intrinsics, poses with NaN.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(p, "no such file or folder")
    if p.is_file():
        if p.suffix.lower() == ".json":
            return _read_transforms(p, images)
        raise InputError(p, f"not a capture: expected a folder (COLMAP's sparse model) or a {TRANSFORMS_NAME}")
    if (p / TRANSFORMS_NAME).is_file():
        return _read_transforms(p / TRANSFORMS_NAME, images)
    for model in (p, *(p / m for m in MODEL_FOLDERS)):
        if any((model / marker).is_file() for marker in MODEL_MARKERS):
            return _read_colmap(model, images)
    raise InputError(p, f"no capture here: neither a COLMAP model (sparse/0/, sparse/ or cameras.bin/.txt) "
                        f"nor a {TRANSFORMS_NAME}")
