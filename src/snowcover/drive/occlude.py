"""What stands in front of the fused surface in a frame's image, told by the frame's own sweep.

The images are snowed by drawing the fused surface, which holds the static scene alone: a
car that drove by, a person, anything the fusion left out is not in it, so the snowy road
behind them would be painted over them. The frame's own sweep says where they are: its
returns that lie in front of the fused surface along their beams (drive/snow.py) are
projected into the camera (their depth along the camera's axis), and the nearest such
return a pixel gets is spread over the window a return covers in the image (a beam's share
of the picture: the firing's azimuth step across, the rings' widest gap down), as returns
are sparser than pixels. Where that depth lies nearer than the drawn surface by more than a
tolerance, something the surface lacks is in front: the photo is kept there. Only returns
off the surface are spread, so the road's own returns, whose depth changes fast from row to
row at a grazing angle, never hide the road. No GL here.
"""

from __future__ import annotations

import math

import numpy as np

#: Returns nearer than this to the camera are not projected, metres (the rig itself).
MIN_DEPTH_M = 0.5


def window(sensor, K) -> tuple[int, int]:
    """(rows, columns) pixels one return covers in an image of intrinsics K (3, 3): the widest
    gap between the sensor's rings down, its azimuth step across, each rounded up, plus one."""
    e = np.sort(np.asarray(sensor.elevations_deg, np.float64))
    gap = float(np.max(np.diff(e))) if len(e) > 1 else 1.0
    rows = int(math.ceil(K[1, 1] * math.tan(math.radians(gap)))) + 1
    cols = int(math.ceil(K[0, 0] * math.tan(math.radians(sensor.horizontal_resolution_deg)))) + 1
    return rows, cols


def _window_min(a: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """The least value of ``a`` (h, w) in the rows × cols window centred on each pixel (the
    window cut at the image's edges), one axis at a time."""
    for axis, n in ((0, rows), (1, cols)):
        out = a.copy()
        for k in range(1, n // 2 + 1):
            lead = [slice(None)] * 2
            lag = [slice(None)] * 2
            lead[axis], lag[axis] = slice(k, None), slice(None, -k)
            out[tuple(lag)] = np.minimum(out[tuple(lag)], a[tuple(lead)])
            out[tuple(lead)] = np.minimum(out[tuple(lead)], a[tuple(lag)])
        a = out
    return a


def in_front(points_camera: np.ndarray, K, size, depth: np.ndarray, tolerance: float, spread) -> np.ndarray:
    """(h, w) bool: where a return lies nearer than the drawn surface by more than
    ``tolerance`` metres. points_camera: (n, 3) the returns in front of the fused surface
    (drive/snow.py's ``front``), in the camera's OpenCV axes; K (3, 3);
    size (w, h); depth (h, w) the drawn surface's distance along the axis (inf: nothing);
    spread: (rows, columns) of ``window``."""
    w, h = size
    p = np.asarray(points_camera, np.float64)
    p = p[p[:, 2] > MIN_DEPTH_M]
    uvw = p @ np.asarray(K, np.float64).T
    u = np.round(uvw[:, 0] / uvw[:, 2]).astype(np.int64)
    v = np.round(uvw[:, 1] / uvw[:, 2]).astype(np.int64)
    ok = (u >= 0) & (v >= 0) & (u < w) & (v < h)
    nearest = np.full((h, w), np.inf)
    np.minimum.at(nearest, (v[ok], u[ok]), p[ok, 2])
    nearest = _window_min(nearest, *spread)
    return nearest < np.asarray(depth, np.float64) - tolerance
