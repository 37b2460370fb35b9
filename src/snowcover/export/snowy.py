"""One exported mesh, as the writers take it (formats/)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class SnowyMesh:
    """One exported mesh: displaced positions (n, 3) float32, faces (m, 3) int64, snow
    f_p (n,) float32 in [0, 1], colours (n, 4) float linear RGBA in [0, 1], name, and
    whether both sides show (glTF doubleSided). ``uvs`` (n, 2) and ``texture`` (h, w, 4)
    uint8 sRGB: a baked base colour (``--bake``), the colours then white; ``layer``: the
    snow alone (``--snow-only``), drawn in the snow's material; ``cutout``: without a baked
    texture, the input's alpha cut-out (a leaf card's outline), written as a white texture
    with that alpha, so glTF's MASK keeps the outline while the vertex colours give the colour."""

    positions: np.ndarray
    faces: np.ndarray
    snow: np.ndarray
    colors: np.ndarray
    name: str
    double_sided: bool = False
    normals: np.ndarray | None = None  # (n, 3) float32 unit; None: from the faces
    uvs: np.ndarray | None = None
    texture: np.ndarray | None = None
    alpha_cutoff: float | None = None
    layer: bool = False
    snow_color: tuple = (0.92, 0.92, 1.0)
    coverage: np.ndarray | None = None  # (h, w) uint8: the baked snow coverage, in the texture's layout
    cutout: np.ndarray | None = None    # (h, w) uint8: the input texture's alpha, cut out at alpha_cutoff
                                        # over ``uvs`` (the colour stays in the vertex colours)
    depth: np.ndarray | None = None     # (n,) float32: snow depth at each vertex, world units (how far
                                        # it moved: thickness x |offset|, an instant's depth); None: unknown
    skirts: int = 0                     # how many of ``faces`` (the last) close the snow's steps at creases
