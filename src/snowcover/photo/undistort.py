"""Lens distortion removed the way COLMAP's image undistorter removes it (issue 22, `snowcover capture`).

A distorted view (COLMAP's SIMPLE_RADIAL or OPENCV model) becomes a PINHOLE view: the new
camera is ``pycolmap.undistort_camera`` with COLMAP's default options (the largest pinhole
image without blank borders, its size scaled within [0.2, 2]), so width, height and
principal point are COLMAP's own; the pixels are warped by inverse mapping, each pixel
centre of the new image unprojected through the pinhole camera and projected through the
distorted one (pycolmap's ``cam_from_img`` / ``img_from_cam``), sampled bilinearly, black
(0) where the source point falls outside the image.

Which code warps: 8-bit grey and RGB images go through ``pycolmap.undistort_image`` (COLMAP's
``WarpImageBetweenCameras``). Everything else (RGBA, 16-bit, float images, depth maps) is
remapped here with the same mapping by ``scipy.ndimage.map_coordinates`` — COLMAP's Bitmap
holds 8-bit grey or RGB only — bilinear (order 1) or, for depth, nearest (order 0) so no
depth is invented between a foreground and a background. COLMAP warps at the source
resolution and rescales at the end; the remap samples the target grid directly, which
differs only by that final resampling's filter.

Pixel conventions: COLMAP puts the centre of the top-left pixel at (0.5, 0.5); snowcover's
K (OpenCV's) puts it at (0, 0). ``View.K`` is OpenCV's; the conversions are here.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParamError

#: Camera models snowcover reads (COLMAP's names); the first two have no distortion.
SUPPORTED_MODELS = ("SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "OPENCV")
PINHOLE_MODELS = ("SIMPLE_PINHOLE", "PINHOLE")
#: Distortion parameters per model, COLMAP's order (unitless coefficients of the
#: normalised image coordinates).
DISTORTION_NAMES = {"SIMPLE_PINHOLE": (), "PINHOLE": (), "SIMPLE_RADIAL": ("k",),
                    "OPENCV": ("k1", "k2", "p1", "p2")}
#: Image coordinate of the top-left pixel's centre in COLMAP's convention, px (OpenCV's is 0).
COLMAP_PIXEL_CENTRE = 0.5
#: Interpolation orders of ``scipy.ndimage.map_coordinates`` by name.
INTERPOLATION_ORDER = {"bilinear": 1, "nearest": 0}


def pycolmap_module(source):
    """The pycolmap module, or one MissingExtra naming ``source`` (extras.require)."""
    from ..extras import require

    return require("colmap", source)


def opencv_K(camera) -> np.ndarray:
    """(3, 3) float64 K in OpenCV's pixel convention (px) of a pycolmap Camera: its
    ``calibration_matrix()`` with the principal point moved by -0.5 px."""
    K = np.array(camera.calibration_matrix(), dtype=np.float64)
    K[0, 2] -= COLMAP_PIXEL_CENTRE
    K[1, 2] -= COLMAP_PIXEL_CENTRE
    return K


def colmap_params(model: str, K: np.ndarray, distortion) -> list[float]:
    """COLMAP's parameter list of ``model`` from an OpenCV-convention K (px) and the
    model's distortion coefficients (``DISTORTION_NAMES`` order)."""
    if model not in SUPPORTED_MODELS:
        raise ParamError(f"camera model {model!r} is not supported; snowcover reads {', '.join(SUPPORTED_MODELS)}")
    fx, fy = float(K[0, 0]), float(K[1, 1])
    cx, cy = float(K[0, 2]) + COLMAP_PIXEL_CENTRE, float(K[1, 2]) + COLMAP_PIXEL_CENTRE
    focal = [fx] if model in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL") else [fx, fy]
    dist = [float(d) for d in distortion]
    if len(dist) != len(DISTORTION_NAMES[model]):
        raise ParamError(f"camera model {model} has {len(DISTORTION_NAMES[model])} distortion parameters, "
                         f"got {len(dist)}")
    return focal + [cx, cy] + dist


def view_camera(view: "View"):
    """The view's camera as a pycolmap Camera (COLMAP's pixel convention)."""
    pycolmap = pycolmap_module(view.image_path)
    w, h = view.size
    return pycolmap.Camera(model=view.model, width=int(w), height=int(h),
                           params=colmap_params(view.model, view.K, view.distortion))


def undistorted_camera(view: "View"):
    """The PINHOLE pycolmap Camera COLMAP's undistorter makes of ``view`` (default
    ``UndistortCameraOptions``); the view's own camera when it is a pinhole already."""
    pycolmap = pycolmap_module(view.image_path)
    camera = view_camera(view)
    if view.model in PINHOLE_MODELS:
        return camera
    return pycolmap.undistort_camera(pycolmap.UndistortCameraOptions(), camera)


def _source_points(src, dst) -> np.ndarray:
    """(h', w', 2) float64 (row, column) in the source array (OpenCV convention) of each
    pixel centre of ``dst``'s image, NaN where the mapping fails."""
    w, h = int(dst.width), int(dst.height)
    cols, rows = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    img = np.stack([cols.ravel(), rows.ravel()], axis=1) + COLMAP_PIXEL_CENTRE
    normalised = dst.cam_from_img(img)
    uv = src.img_from_cam(np.column_stack([normalised, np.ones(len(normalised))]))
    uv = np.asarray(uv, dtype=np.float64) - COLMAP_PIXEL_CENTRE
    return uv[:, ::-1].reshape(h, w, 2)


def remap(image: np.ndarray, src, dst, order: int = 1) -> np.ndarray:
    """``image`` (h, w[, c]) seen by pycolmap Camera ``src`` warped into Camera ``dst``:
    (h', w'[, c]) of the input dtype (integers rounded and clipped to their range), 0
    outside the source. ``order``: 1 bilinear, 0 nearest."""
    from scipy.ndimage import map_coordinates

    rc = _source_points(src, dst)
    bad = ~np.isfinite(rc).all(axis=2)
    rc[bad] = -1e9  # far outside: map_coordinates gives cval there
    coords = [rc[..., 0], rc[..., 1]]
    a = np.asarray(image)
    planes = a[..., None] if a.ndim == 2 else a
    out = np.empty(rc.shape[:2] + (planes.shape[2],), dtype=np.float64)
    for c in range(planes.shape[2]):
        out[..., c] = map_coordinates(planes[..., c].astype(np.float64), coords, order=order,
                                      mode="constant", cval=0.0, prefilter=False)
    if np.issubdtype(a.dtype, np.integer):
        info = np.iinfo(a.dtype)
        out = np.clip(np.rint(out), info.min, info.max)
    out = out.astype(a.dtype)
    return out[..., 0] if a.ndim == 2 else out


def undistort(view: "View", image: np.ndarray, *, interpolation: str = "bilinear") -> tuple[np.ndarray, np.ndarray]:
    """Remove the lens distortion of ``view`` from ``image``, as COLMAP's undistorter does.

    image: (h, w) or (h, w, c) of any real dtype, the view's image as stored (``view.size``
    = (w, h)), or a depth map on the same pixel grid. interpolation: "bilinear" (images) or
    "nearest" (depth maps). Returns (undistorted image of the input dtype, (3, 3) float64
    pinhole K of it in OpenCV's convention, px); the undistorted size is COLMAP's (it may
    differ from the input's). Pinhole models return ``image`` itself and ``view.K``.
    """
    a = np.asarray(image)
    w, h = view.size
    if a.ndim not in (2, 3) or a.shape[:2] != (h, w):
        raise ParamError(f"undistort: {view.name} is {w}×{h} pixels; the image given has shape {a.shape}")
    if interpolation not in INTERPOLATION_ORDER:
        raise ParamError(f"undistort: interpolation must be one of {', '.join(INTERPOLATION_ORDER)}, "
                         f"not {interpolation!r}")
    if view.model in PINHOLE_MODELS:
        return image, np.array(view.K, dtype=np.float64)
    pycolmap = pycolmap_module(view.image_path)
    src = view_camera(view)
    options = pycolmap.UndistortCameraOptions()
    colmap_warp = (a.dtype == np.uint8 and interpolation == "bilinear"
                   and (a.ndim == 2 or a.shape[2] in (1, 3)))
    if colmap_warp:
        bitmap = pycolmap.Bitmap.from_array(np.ascontiguousarray(a))
        out_bitmap, dst = pycolmap.undistort_image(options, bitmap, src)
        out = out_bitmap.to_array()
        out = out.reshape(out.shape[0], out.shape[1], *a.shape[2:])
    else:
        dst = pycolmap.undistort_camera(options, src)
        out = remap(a, src, dst, INTERPOLATION_ORDER[interpolation])
    return out, opencv_K(dst)
