"""Which vertices a change of the occlusion map can reach: the per-vertex pass of a snowfall
step done again only where its answer can differ. No GL.

While a mesh moves, the map is redrawn only inside a rectangle (passes/sky.py's
``restore``: where the movers were and are). A still vertex reads the map at its own texel,
at the ring's offsets (and the blocker search, no farther) and, with SnowParams.support =
"width", at the support probe's discs round it; its noise, normal and control value do not
change. So a still vertex farther than that reach from the rectangle gets, bit for bit, the
answer it had: only the movers' vertices and those within reach of it are done again.
"""

from __future__ import annotations

import numpy as np

from ..snow import support as sw
from ..snow.skydata import sky_coordinates

#: Texels added to every reach: the vertex's own texel is found by truncation, and a
#: rectangle is already a texel wider on every side (sky.footprint).
REACH_MARGIN_TEXELS = 2


def change_reach(ring: np.ndarray, view, size: int, support: bool) -> int:
    """Texels from a vertex's own texel that its per-vertex snow may read: the ring (``ring``
    (k, 2) int texel offsets; the blocker search and a scaled ring stay within it) and, with
    ``support``, the support probe (a disc up to the largest ring, centred up to as far)."""
    reach = int(np.abs(ring).max()) if len(ring) else 0
    if support:
        reach = max(reach, 2 * int(np.abs(sw.support_rings(view.extent, size)).max()))
    return reach + REACH_MARGIN_TEXELS


def map_texels(view, size: int, positions: np.ndarray) -> np.ndarray:
    """(n, 2) float64: where world points ``positions`` (n, 3) fall in a size² map (its
    projection ``view``: a SkyView), texels."""
    return sky_coordinates(view, positions)[:, :2] * size


def reached(texels: np.ndarray, rect: tuple, reach: int) -> np.ndarray:
    """(k,) int64 indices of the vertices at ``texels`` (n, 2) within ``reach`` texels of the
    rectangle ``rect`` (x0, y0, x1, y1); none for an empty rectangle."""
    x0, y0, x1, y1 = rect
    if x1 <= x0 or y1 <= y0:
        return np.zeros(0, np.int64)
    u, v = texels[:, 0], texels[:, 1]
    inside = (u >= x0 - reach) & (u < x1 + reach) & (v >= y0 - reach) & (v < y1 + reach)
    return np.flatnonzero(inside)
