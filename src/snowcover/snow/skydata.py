"""The occlusion map as the CPU reads it back, and where world points fall in it. No GL."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class SkyData:
    """What the CPU needs of an occlusion map.

    depth: (size, size) float32 in [0, 1], indexed [v_texel, u_texel] (GL order: row 0
    is the map's bottom, world +z). matrix/rotation/extent/depth_range: as SkyView.
    """

    depth: np.ndarray
    matrix: np.ndarray
    rotation: np.ndarray
    extent: tuple
    depth_range: float


def sky_coordinates(sky: SkyData, positions: np.ndarray) -> np.ndarray:
    """(n, 3) float64 map coordinates (u, v, depth), each in [0, 1] inside the map."""
    p = np.asarray(positions, dtype=np.float64)
    clip = p @ sky.matrix[:3, :3].T + sky.matrix[:3, 3]
    return clip * 0.5 + 0.5
