"""The snowy photograph and its per-pixel outputs, from a frame drawn by the photo's camera.

A frame of a photo's scene (``shot.make``) drawn at the photo's size has one pixel per
photo pixel, and its colour is the paper's blend C = f_p C_s + (1 - f_p) C_n (§3.3) with
C_n the photo's own linear colour (the mesh is unlit). ``snowy_photo`` keeps the photo's
bytes exactly wherever f_p = 0 (no snow, no depth, excluded, the sky) and takes the
frame's colour elsewhere. No GL here.
"""

from __future__ import annotations

import json
import numpy as np

from ..errors import ParamError
from ..srgb import linear_to_srgb, to_uint8
from .rgbd import MAX_DEPTH_JUMP

#: Coverage f_p (in [0, 1]) at and above which mask.png marks a pixel as snow: the data
#: sets' default mask threshold.
DEFAULT_MASK_THRESHOLD = 0.5

#: The per-pixel outputs ``--aov`` writes, and what each holds.
AOV_FILES = {
    "snow.npy": "(h, w) float32 coverage f_p in [0, 1], 0 where there is no snow or no depth",
    "thickness.npy": "(h, w) float32 snow depth on the surface seen, metres (the depth's unit)",
    "mask.png": "(h, w) uint8 grey: 255 where the coverage is at least the mask threshold, else 0",
    "normal.npy": "(h, w, 3) float32 unit normal of the surface seen, in the camera's OpenCV axes "
                  "(x right, y down, z forward); 0 where nothing was seen",
    "camera.json": "K (3×3 px), the image size, up in camera axes, and world_from_camera (3×3)",
}


def _check(frame, image):
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] < 3 or img.dtype != np.uint8:
        raise ParamError(f"snowy_photo: the photo must be (h, w, 3) uint8, got {img.dtype} {img.shape}")
    if img.shape[:2] != frame.color.shape[:2]:
        raise ParamError(f"snowy_photo: the frame is {frame.size[0]}×{frame.size[1]} but the photo is "
                         f"{img.shape[1]}×{img.shape[0]}; draw it with the photo's camera at its size")
    return img[..., :3]


#: Passes of seam filling beyond the grid's stride: a seam is up to ``stride`` pixels wide
#: (the depth mesh's edge runs through the centres of every stride-th pixel); one more
#: pass catches its corners.
SEAM_EXTRA_PASSES = 1
#: The four neighbours a seam pixel may take its values from, (row, column) steps.
_NEIGHBOURS = ((-1, 0), (1, 0), (0, -1), (0, 1))


def fill_seams(frame, depth, stride: int = 1, max_jump: float = MAX_DEPTH_JUMP):
    """The frame with its seams filled: pixels that have depth but that no triangle covered.

    A depth mesh's outer edges run through the centres of its outermost pixels, which the
    rasteriser's fill rule then leaves out about half the time: a one-pixel seam along every
    silhouette and the image's border. Each such pixel takes every value of the frame from
    the 4-neighbour drawn nearest its own depth, if within ``max_jump`` (ratio) of it, so
    a seam is filled from its own surface, never across the silhouette (its depth AOV is
    its own). stride: the depth mesh's grid stride, pixels (``Shot.stride``). depth: (h, w)
    metres, NaN for no data (the photo's). Fills ``frame`` in place (a renderer's frame is
    its own copy) and returns it.
    """
    z = np.asarray(depth, dtype=np.float64)
    if z.shape != frame.mask.shape:
        raise ParamError(f"fill_seams: depth {z.shape} and frame {frame.mask.shape} differ in size")
    fields = {name: getattr(frame, name) for name in ("color", "mask", *frame.AOV_NAMES, "instance",
                                                    "exposure_time") if getattr(frame, name) is not None}
    mask, drawn_z = fields["mask"], frame.depth.astype(np.float64)
    h, w = z.shape
    for _ in range(int(stride) + SEAM_EXTRA_PASSES):
        need = np.flatnonzero(np.isfinite(z) & ~mask)   # (a few per cent of the pixels: work on those)
        if not len(need):
            break
        r, c = np.divmod(need, w)
        own = z.ravel()[need]
        best = np.full(len(need), np.inf)
        source = np.full(len(need), -1, np.int64)
        for dr, dc in _NEIGHBOURS:
            nb = np.clip(r + dr, 0, h - 1) * w + np.clip(c + dc, 0, w - 1)
            with np.errstate(invalid="ignore"):
                gap = np.abs(drawn_z.ravel()[nb] - own) / own
            ok = mask.ravel()[nb] & (gap <= max_jump) & (gap < best)
            best[ok], source[ok] = gap[ok], nb[ok]
        take = source >= 0
        if not take.any():
            break
        to, src = need[take], source[take]
        for a in fields.values():
            flat = a.reshape(h * w, *a.shape[2:])
            flat[to] = flat[src]
        fields["depth"].reshape(-1)[to] = own[take]  # its own depth; the rest is its neighbour's
        drawn_z.reshape(-1)[to] = own[take]
    return frame


def snowy_photo(frame, image) -> np.ndarray:
    """(h, w, 3) uint8 sRGB: the photo with the frame's snow on it.

    frame: a Frame of the photo's scene by its PhotoCamera (same size as ``image``);
    image: (h, w, 3) uint8 sRGB, the photo. Pixels with coverage 0 are the photo's bytes.
    """
    img = _check(frame, image)
    snowy = frame.snow > 0.0
    out = img.copy()
    out[snowy] = to_uint8(linear_to_srgb(frame.color[snowy]))
    return out


def snow_mask(frame, threshold: float = DEFAULT_MASK_THRESHOLD) -> np.ndarray:
    """(h, w) bool: coverage at least ``threshold`` (in [0, 1]) on a surface."""
    if not 0.0 <= threshold <= 1.0:
        raise ParamError(f"mask threshold must be in [0, 1], not {threshold}")
    return frame.mask & (frame.snow >= threshold)


def camera_normals(frame, rotation) -> np.ndarray:
    """(h, w, 3) float32 normals in camera axes: the frame's world normals turned back by
    ``rotation`` (3, 3), the shot's world_from_camera; 0 where nothing was seen."""
    n = frame.normal.astype(np.float64) @ np.asarray(rotation, dtype=np.float64)
    return np.where(frame.mask[..., None], n, 0.0).astype(np.float32)


def aov_writers(frame, shot, threshold: float = DEFAULT_MASK_THRESHOLD) -> dict:
    """The files of AOV_FILES as ``outputs.write_files`` writers."""
    from ..outputs import FAST_PNG_LEVEL, npy_writer, png_writer

    mask = (snow_mask(frame, threshold) * 255).astype(np.uint8)
    cam = {"K": shot.camera.intrinsics.tolist(), "width": shot.size[0], "height": shot.size[1],
           "up_camera": [float(v) for v in shot.up], "world_from_camera": shot.rotation.tolist(),
           "axes": "OpenCV camera axes: x right, y down, z forward; world: y up, metres"}
    if shot.up_found is not None:
        cam["up_auto"] = {"inlier_share": shot.up_found[0], "angle_deg": shot.up_found[1],
                          "not_the_ground": shot.up_rejected}
    text = json.dumps(cam, indent=1) + "\n"
    return {"snow.npy": npy_writer(np.where(frame.mask, frame.snow, 0.0)),
            "thickness.npy": npy_writer(np.where(frame.mask, frame.thickness, 0.0)),
            "mask.png": png_writer(mask, FAST_PNG_LEVEL),
            "normal.npy": npy_writer(camera_normals(frame, shot.rotation)),
            "camera.json": lambda path: path.write_text(text)}
