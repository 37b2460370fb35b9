"""The footprint brush (§8): stamps pressed into a control map, no GL."""

from __future__ import annotations

import numpy as np


def stamp(control: np.ndarray, view, world, radius: float, strength: float) -> None:
    """Press the snow away in ``control`` ((h, w) float32 in [0, 1], row 0 north, changed in
    place) in a round stamp of ``radius`` world units centred on ``world`` (3,), through the
    occlusion map's projection ``view`` (camera.SkyView): ``strength`` of it at the centre,
    a smooth fall-off to nothing at the radius."""
    uv = (view.matrix[:3, :3] @ np.asarray(world, dtype=np.float64) + view.matrix[:3, 3])[:2] * 0.5 + 0.5
    h, w = control.shape
    cx, cy = uv[0] * w, (1.0 - uv[1]) * h
    rx = radius / view.extent[0] * w
    ry = radius / view.extent[1] * h
    x0, x1 = int(max(cx - rx - 1, 0)), int(min(cx + rx + 2, w))
    y0, y1 = int(max(cy - ry - 1, 0)), int(min(cy + ry + 2, h))
    if x0 >= x1 or y0 >= y1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d2 = ((xx + 0.5 - cx) / rx) ** 2 + ((yy + 0.5 - cy) / ry) ** 2
    falloff = np.clip(1.0 - d2, 0.0, 1.0) ** 2  # smooth edge, zero outside the radius
    control[y0:y1, x0:x1] *= 1.0 - strength * falloff
