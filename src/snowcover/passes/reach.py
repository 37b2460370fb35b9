"""Which vertices a change of the occlusion map can reach: the per-vertex pass of a snowfall
step done again only where its answer can differ. No GL.

While a mesh moves, the map is redrawn only inside a rectangle (passes/sky.py's
``restore``: where the movers were and are). A still vertex reads the map at its own texel,
at the ring's offsets (and the blocker search, no farther) and, with SnowParams.support =
"width", at the support probe's discs round it; its noise, normal and control value do not
change. So a still vertex farther than that reach from the rectangle gets, bit for bit, the
answer it had: only the movers' vertices and those within reach of it are done again.
``PartialRedo`` is the record that makes it possible, kept between steps.
"""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass
class PartialRedo:
    """What the GPU's per-vertex pass last made, kept between a snowfall's steps.

    made: (the gl.resources.Key it was made for, per mesh (n, 4) float32 values), or None;
    texels: (what they were found for: the scene, the map's projection and size and which
    meshes move; per mesh (n, 2) texels of its vertices in the map, None for a mover), or None.
    """

    made: tuple | None = None
    texels: tuple | None = None

    def subsets(self, scene, pose, sky, ring, key, old, support: bool, drawn) -> list | None:
        """Per mesh, the vertices whose snow the map's last redraw can reach (None: every
        vertex of that mesh), or None where everything is to be done again: no snow held
        (``old``), nothing made on the GPU from the map that was drawn over, or something
        besides the map changed. key: the Key of the snow to make now; drawn: the sky's
        MapRedraw.drawn; support: whether the support probe reads the map too; ring: (k, 2)
        int texel offsets."""
        if old is None or self.made is None or pose is None or drawn is None or drawn[1] is None:
            return None
        made_key = self.made[0]
        if made_key.apart_from("sky") != key.apart_from("sky") or made_key.generation("sky") != drawn[0]:
            return None
        view, moving = sky.view, tuple(t is not None for t in pose.transforms)
        where = (id(scene), view.matrix.tobytes(), sky.size, moving)
        if self.texels is None or self.texels[0] != where:
            self.texels = (where, [None if mv else map_texels(view, sky.size, m.positions)
                                   for m, mv in zip(scene.meshes, moving)])
        reach = change_reach(ring, view, sky.size, support)
        return [None if texels is None else reached(texels, drawn[1], reach) for texels in self.texels[1]]

    def merge(self, key, subsets, values: list) -> list:
        """Every mesh's values in full (those ``subsets`` left out as they were made last,
        bit for bit), recorded as made for ``key``. Returns per mesh whether none of its
        vertices was done again."""
        kept = [False] * len(values)
        if subsets is not None:
            for k, some in enumerate(subsets):
                if some is not None:
                    kept[k] = len(some) == 0
                    full = self.made[1][k].copy()
                    full[some] = values[k]
                    values[k] = full
        self.made = (key, values)
        return kept

    def forget(self) -> None:
        """Nothing made on the GPU to build on (the read-back path made the last snow)."""
        self.made = None
