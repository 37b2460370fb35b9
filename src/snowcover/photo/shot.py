"""One RGB-D photograph as a Scene and its camera: the depth back-projected, turned y-up.

The world of a photo: the camera at the origin, y along the up direction (given, or
found by RANSAC), -z the camera's forward direction levelled, x to its right; metres (the
depth's unit). Its one mesh, ``photo``, is the depth mesh on the pixel grid
(``rgbd.depth_mesh_pixels``) with the photo as its texture and ``unlit`` set, so the
renderer draws the photo's own colour and the paper's snow blends over it; drawn by its
``PhotoCamera`` at the photo's size, render pixel (r, c) is photo pixel (r, c). Nothing
in the renderer knows it came from a photograph. No GL here.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, ParamError, SnowcoverWarning
from ..scene import Mesh, Scene, Unit
from .camera import PhotoCamera
from .rgbd import depth_mesh_pixels, extend_depth
from .unseen import UNSEEN_WAYS, shelter

#: Points --up auto fits the ground plane to: every AUTO_UP_STRIDE-th row and column
#: (pixels) of the depth, plenty for RANSAC (gravity.MAX_POINTS caps them anyway).
AUTO_UP_STRIDE = 4
#: Snow depth where coverage is full, metres, for a photo when the params leave it to the
#: scene: a light fall, 5 cm (a scene's 0.25 m would lift the photo's pixels visibly).
PHOTO_SNOW_DEPTH_M = 0.05
#: Most grid vertices ``stride="auto"`` gives a photo's mesh (count): the per-vertex snow
#: (method 1's, with its support search) costs about 3 µs a vertex on two CPU cores, so this
#: keeps it near a third of a second; every output stays one value per photo pixel.
PHOTO_MAX_VERTICES = 120_000
#: How far the depth mesh is continued past the image's bottom and side borders, as a
#: share of the image's larger side (unitless): method 1 lifts the surface along its
#: normal, so near the bottom the camera would see under the mesh's lifted edge (a bare
#: band about thickness · f / z pixels high, 22 px for the Middlebury motorcycle at 5 cm,
#: 3 % of its 741 px); the planes continued 4 % past it fill what the lift uncovers. A lift
#: moves the picture up, so nothing is uncovered at the top, and at the sides only the
#: perspective's slant: BORDER_SIDE_SHARE of the bottom's.
BORDER_PAD_FRACTION = 0.04
BORDER_SIDE_SHARE = 0.5
#: Shortest up vector accepted before it is normalised (unitless; it has no unit).
MIN_UP_LENGTH = 1e-9
#: The mesh's colour multiplies the texture: white keeps the photo as it is.
WHITE = (1.0, 1.0, 1.0, 1.0)
#: A photo's unit: its depth is read in metres (formats.depth.read_depth).
DEPTH_METRES = Unit(1.0, "a photo's depth is in metres", True)


def world_from_camera(up) -> np.ndarray:
    """(3, 3) float64 rotation taking camera-axis vectors (OpenCV: x right, y down, z
    forward) to the photo's world (y up, -z forward levelled, x right): its rows are the
    world's axes in camera axes. ``up``: (3,) the up direction in camera axes, any length.
    """
    y = np.asarray(up, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(y)) or np.linalg.norm(y) < MIN_UP_LENGTH:
        raise ParamError(f"up must be a finite, non-zero X,Y,Z in the camera's axes, not {tuple(y)}")
    y = y / np.linalg.norm(y)
    forward = np.array([0.0, 0.0, 1.0])
    level = forward - (forward @ y) * y
    if np.linalg.norm(level) < 1e-6:  # looking straight up or down: the image's top is north
        level = np.array([0.0, -1.0, 0.0]) - (np.array([0.0, -1.0, 0.0]) @ y) * y
    z = -level / np.linalg.norm(level)
    x = np.cross(y, z)
    return np.stack([x, y, z])


@dataclass
class Shot:
    """A photograph made ready to draw.

    scene: one mesh, ``photo`` (world units: metres, y up); camera: its PhotoCamera;
    image: (h, w, 3) uint8 sRGB, the photo; rotation: (3, 3) world_from_camera; up:
    (3,) unit up in camera axes; up_found: (inlier share in [0, 1], angle from a level
    camera's up in degrees) when up was found by RANSAC, else None; excluded: (h, w) bool
    pixels kept out, or None; depth: (h, w) float64 metres as meshed (NaN: no data,
    excluded or beyond max_depth), for composite.fill_seams; seconds: time taken per step
    ("backproject", "up", "unseen"); stride: the grid's stride, pixels; up_rejected: why
    the plane --up auto found was not taken for the ground (gravity.not_the_ground), a level
    camera's up drawn instead, or None; notes: where the depth and intrinsics came from,
    one line each, where the reader had something to say (a phone photo's own depth).
    """

    scene: Scene
    camera: PhotoCamera
    image: np.ndarray
    rotation: np.ndarray
    up: np.ndarray
    up_found: tuple | None = None
    excluded: np.ndarray | None = None
    depth: np.ndarray | None = None
    seconds: dict = field(default_factory=dict)
    stride: int = 1
    up_rejected: str | None = None
    notes: list = field(default_factory=list)

    @property
    def size(self) -> tuple[int, int]:
        """(w, h) pixels: the renderer's size that draws this photo pixel for pixel."""
        return self.camera.size


def auto_stride(size) -> int:
    """The smallest stride (>= 1) at which a (w, h) photo's grid has at most
    PHOTO_MAX_VERTICES vertices: 2 for 741 × 500, 3 for 1280 × 720, 5 for 1920 × 1080."""
    w, h = size
    stride = 1
    while math.ceil(w / stride) * math.ceil(h / stride) > PHOTO_MAX_VERTICES:
        stride += 1
    return stride


def make(image, depth, K, up="auto", *, exclude=None, stride="auto", max_jump: float | None = None,
         max_depth: float | None = None, seed: int = 0, depth_source="depth", unseen: str = "solid",
         model: str = "surface", steps=None) -> Shot:
    """Turn one RGB-D photograph into a Shot.

    image: (h, w, 3) or (h, w, 4) uint8 sRGB, top row first. depth: (h, w) z along the
    optical axis, metres, NaN/0/inf for no data (``formats.depth``'s output). K: (3, 3)
    intrinsics, pixels (checked by the caller against the size). up: (3,) in camera axes
    (a level camera's is (0, -1, 0)) or "auto" (RANSAC on the points below the optical
    axis, seeded by ``seed``). exclude: (h, w) bool, pixels that get no snow and block no
    sky. stride: back-project every stride-th row and column (>= 1), or "auto"
    (``auto_stride``: at most PHOTO_MAX_VERTICES vertices). max_depth: metres;
    farther depths count as no data (None: keep all). depth_source: the name bad depth
    is reported against.
    """
    from .gravity import CAMERA_DOWN_UP, estimate_up, not_the_ground

    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ParamError(f"photo: the image must be (h, w, 3) uint8, got {img.dtype} {img.shape}")
    h, w = img.shape[:2]
    if unseen not in UNSEEN_WAYS:
        raise ParamError(f"unseen must be one of {', '.join(UNSEEN_WAYS)}, not {unseen!r}")
    if stride == "auto":
        stride = auto_stride((w, h))
    z = np.array(depth, dtype=np.float64)
    if z.shape != (h, w):
        raise InputError(depth_source, f"depth is {z.shape[1]}×{z.shape[0]} pixels but the image is {w}×{h}")
    if max_depth is not None:
        if not (np.isfinite(max_depth) and max_depth > 0):
            raise ParamError(f"max depth must be a positive number of metres, not {max_depth}")
        z[z > max_depth] = np.nan
    if exclude is not None:
        ex = np.asarray(exclude, dtype=bool)
        if ex.shape != (h, w):
            raise ParamError(f"the exclusion mask is {ex.shape[1]}×{ex.shape[0]} pixels but the image is {w}×{h}")
        z[ex] = np.nan
    else:
        ex = None
    if not np.any(np.isfinite(z) & (z > 0)):
        raise InputError(depth_source, "no pixel has depth"
                         + (" outside the excluded ones" if ex is not None else "")
                         + (f" nearer than {max_depth:g} m" if max_depth is not None else ""))
    seconds = {}
    found = rejected = None
    t0 = time.perf_counter()
    if isinstance(up, str):
        if up != "auto":
            raise ParamError(f"up must be X,Y,Z or 'auto', not {up!r}")
        from .rgbd import backproject

        sub = backproject(z[::AUTO_UP_STRIDE, ::AUTO_UP_STRIDE], _strided_K(K, AUTO_UP_STRIDE), depth_source)
        up_vec, share, angle = estimate_up(sub, seed=seed, path=depth_source)
        found = (share, angle)
        rejected = not_the_ground(share, angle)
        if rejected is not None:  # no ground in view: a level camera's up, said
            warnings.warn(f"{depth_source}: --up auto found no ground: the plane found is not it ({rejected}); "
                          "drawn with a level camera's up instead: give --up X,Y,Z if the camera was tilted",
                          SnowcoverWarning, stacklevel=2)
            up_vec = CAMERA_DOWN_UP
        seconds["up"] = time.perf_counter() - t0
    else:
        up_vec = np.asarray(up, dtype=np.float64)
    rotation = world_from_camera(up_vec)
    t0 = time.perf_counter()
    def on_grid(share):  # pixels, a whole number of strides
        return int(stride) * math.ceil(share * BORDER_PAD_FRACTION * max(w, h) / int(stride))

    bottom, side = on_grid(1.0), on_grid(BORDER_SIDE_SHARE)
    k_pad = np.array(K, dtype=np.float64)
    k_pad[0, 2] += side
    mesh, pixel = depth_mesh_pixels(extend_depth(z, (0, bottom, side, side)), k_pad, stride=stride,
                                    max_jump=max_jump, path=depth_source, model=model, steps=steps)
    row, col = np.divmod(pixel, w + 2 * side)
    row, col = np.clip(row, 0, h - 1), np.clip(col - side, 0, w - 1)  # past the border: its edge's colour
    uvs = np.stack([(col + 0.5) / w, 1.0 - (row + 0.5) / h], axis=1)  # the photo's own pixels
    rgba = img if img.shape[2] == 4 else np.concatenate([img, np.full((h, w, 1), 255, np.uint8)], axis=2)
    rgba = rgba.copy()
    rgba[..., 3] = 255  # the photo's alpha is no cut-out
    normals = mesh.normals.astype(np.float64) @ rotation.T
    # its snow's normals are its own: the depth's creases are the steps of its measurement
    # (quantised disparity), not edges the snow stops at (geometry/creases.py leaves it so)
    world = Mesh(positions=mesh.positions.astype(np.float64) @ rotation.T, faces=mesh.faces, normals=normals,
                 colors=WHITE, uvs=uvs, texture=rgba, unlit=True, name="photo", snow_normals=normals)
    world.__dict__.update(closed=False, weld_group=mesh.weld_group,  # as rgbd.depth_mesh_pixels says
                          snow_weld_group=mesh.weld_group)
    seconds["backproject"] = time.perf_counter() - t0
    z[~(np.isfinite(z) & (z > 0))] = np.nan
    t0 = time.perf_counter()
    grid = np.stack(np.divmod(pixel, w + 2 * side), axis=1) // int(stride)
    behind = shelter(mesh, z, np.asarray(K, dtype=np.float64), grid, unseen)
    if behind is not None:
        behind = Mesh(behind.positions.astype(np.float64) @ rotation.T, behind.faces, name=behind.name)
        seconds["unseen"] = time.perf_counter() - t0
    pose = np.eye(4)
    pose[:3, :3] = rotation
    camera = PhotoCamera.from_pose(K, (w, h), pose)
    scene = Scene([world], source=str(depth_source), unit=DEPTH_METRES, shelter=() if behind is None else (behind,))
    return Shot(scene, camera, img[..., :3], rotation, rotation[1], found, ex, z, seconds, int(stride), rejected)


def _strided_K(K, stride: int) -> np.ndarray:
    """K of the image that keeps every ``stride``-th row and column (pixel centres at
    multiples of the stride): focal lengths and principal point divided by it."""
    k = np.array(K, dtype=np.float64)
    k[:2] /= stride
    return k


def read_image(path) -> np.ndarray:
    """An 8-bit photograph -> (h, w, 3) uint8 sRGB, top row first; InputError naming the file."""
    from ..formats.image import read_with_pillow

    p = Path(path)
    rgb = read_with_pillow(p, lambda im: np.asarray(im.convert("RGB")), "an image")
    if rgb.shape[0] < 2 or rgb.shape[1] < 2:
        raise InputError(p, f"the image is {rgb.shape[1]}×{rgb.shape[0]} pixels; need at least 2×2")
    return rgb


def load(image, depth, K, up="auto", *, exclude=None, stride="auto", depth_scale: float | None = None,
         max_depth: float | None = None, seed: int = 0) -> tuple[Scene, PhotoCamera]:
    """A photograph with its depth -> (scene, camera), for any renderer:

        scene, camera = snowcover.photo.load("street.png", "street_depth.png", "K.json", up="auto")
        frame = Renderer(camera.size).render(scene, camera, SnowParams(thickness=0.05))

    image: a file Pillow reads, or (h, w, 3) uint8. depth: a depth file
    (``formats.depth.read_depth``: .npy metres, PNG16 millimetres or ``depth_scale``, EXR,
    TIFF, PFM) or an (h, w) array in metres. K: a K.json path, or (3, 3) pixels. up:
    (3,) in the camera's OpenCV axes, or "auto". exclude: (h, w) bool or None. The
    frame's pixels are the photo's; ``composite.snowy_photo`` lays its snow over the
    photo so that where no snow lies the photo is unchanged.
    """
    from ..formats.depth import check_depth, check_intrinsics, read_depth, read_intrinsics

    img = read_image(image) if isinstance(image, (str, Path)) else np.asarray(image)
    if img.ndim != 3:
        raise ParamError(f"photo: the image must be (h, w, 3) uint8, got shape {img.shape}")
    size = (img.shape[1], img.shape[0])
    if isinstance(depth, (str, Path)):
        z, source = read_depth(depth, depth_scale=depth_scale, image_size=size), depth
    else:
        z, source = check_depth(np.asarray(depth, dtype=np.float32), "depth", size), "depth"
    k = read_intrinsics(K, size) if isinstance(K, (str, Path)) else check_intrinsics(K, size)
    shot = make(img, z, k, up, exclude=exclude, stride=stride, max_depth=max_depth, seed=seed,
                depth_source=source)
    return shot.scene, shot.camera
