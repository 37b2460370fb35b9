"""The snow alone as a closed solid (``snowcover export --snow-only``): the displaced snowy
faces on top, the surface under them, walls round the rim and the steps at creases."""

from __future__ import annotations

import numpy as np

from ..geometry.creases import corner_caps, oriented_skirts
from .snowy import SnowyMesh

#: A face belongs to the snow layer of ``--snow-only`` when f_p exceeds this at all three
#: corners (the layer then has a positive thickness everywhere, also at its rim).
SNOW_LAYER_MIN = 0.02


def snow_layer(mesh, vs, thickness: float, snow_color, name: str) -> SnowyMesh | None:
    """The snow alone as a closed solid: the displaced snowy faces on top, the surface
    under them (reversed) below, and the two stitched along the layer's rim.

    The top has a vertex for each point the snow puts a position's copies at (each side of a
    crease at its own depth: Mesh.snow_weld_group), and where two snowy sides meet at
    different depths, the skirt between them (geometry.creases); the bottom has one vertex
    a position.
    So the solid is watertight wherever the snowy part of the surface is edge-manifold, and
    a crease between a snowy side and a bare one is the layer's rim."""

    f = mesh.faces.astype(np.int64)
    _, p_first, p_of = np.unique(mesh.weld_group, return_index=True, return_inverse=True)
    p_of = p_of.ravel()
    # the top: one vertex where the snow puts one point (a side's copies share one offset;
    # two sides lifted alike are one surface there)
    key = np.concatenate([p_of[:, None].astype(np.float64), vs.offset.astype(np.float64)], axis=1)
    _, s_first, s_of = np.unique(key, axis=0, return_index=True, return_inverse=True)
    s_of = s_of.ravel()
    ns, nb = len(s_first), len(p_first)
    fp = np.zeros(ns, np.float32)
    np.maximum.at(fp, s_of, vs.snow)
    offset = vs.offset[s_first]
    top_f, bottom_f = s_of[f], p_of[f]
    keep = np.all(fp[top_f] > SNOW_LAYER_MIN, axis=1)
    keep &= (bottom_f[:, 0] != bottom_f[:, 1]) & (bottom_f[:, 1] != bottom_f[:, 2]) & (bottom_f[:, 2] != bottom_f[:, 0])
    kept = _layer_faces(bottom_f, keep, nb)
    if kept is None:
        return None
    top, bottom = top_f[kept], bottom_f[kept]
    # the rim: edges one kept face has, by position; oriented as in their face
    ea = np.concatenate([bottom[:, 0], bottom[:, 1], bottom[:, 2]])
    eb = np.concatenate([bottom[:, 1], bottom[:, 2], bottom[:, 0]])
    ta = np.concatenate([top[:, 0], top[:, 1], top[:, 2]])
    tb = np.concatenate([top[:, 1], top[:, 2], top[:, 0]])
    _, edge_of, uses = np.unique(np.minimum(ea, eb) * nb + np.maximum(ea, eb), return_inverse=True, return_counts=True)
    rim = uses[edge_of.ravel()] == 1
    a, b, pa, pb = ta[rim], tb[rim], ea[rim] + ns, eb[rim] + ns
    walls = np.concatenate([np.stack([b, a, pa], 1), np.stack([b, pa, pb], 1)])
    skirts = oriented_skirts(top, bottom, caps=False)  # between snowy sides of a crease, in the top's vertices
    position_of = np.concatenate([p_of[s_first], np.arange(nb)])  # (the top's copies, the bottom's)
    caps = corner_caps(np.concatenate([walls, skirts]), position_of)  # where walls and skirts meet
    all_faces = np.concatenate([top, bottom[:, ::-1] + ns, walls, skirts, caps])
    positions = mesh.positions.astype(np.float64)
    verts = np.concatenate([positions[s_first] + thickness * offset, positions[p_first]]).astype(np.float32)
    used, remap = np.unique(all_faces, return_inverse=True)
    snow = np.concatenate([fp, np.zeros(nb, np.float32)])[used]
    colour = np.concatenate([np.tile(np.float32(snow_color), (len(used), 1)), np.ones((len(used), 1))], axis=1)
    uvs, cutout, cutoff = _cutout(mesh)  # a leaf card's layer keeps the card's outline
    if uvs is not None:
        uvs = np.concatenate([uvs[s_first], uvs[p_first]])[used]
    return SnowyMesh(verts[used], remap.reshape(-1, 3), snow, colour, name, layer=True,
                     snow_color=tuple(float(c) for c in snow_color), uvs=uvs, alpha_cutoff=cutoff,
                     cutout=cutout)


def open_edges(faces: np.ndarray) -> int:
    """How many edges of ``faces`` (m, 3) are not shared by exactly two faces (rim edges
    and edges of three or more faces): 0 for a closed surface."""
    f = np.asarray(faces, dtype=np.int64)
    if not len(f):
        return 0
    a, b = f.ravel(), f[:, [1, 2, 0]].ravel()
    n = int(f.max()) + 1
    _, counts = np.unique(np.minimum(a, b) * n + np.maximum(a, b), return_counts=True)
    return int(np.sum(counts != 2))


#: Rounds of trimming bow-tie rim vertices before a snow layer is given up on.
MAX_RIM_TRIMS = 32


def _rim(faces: np.ndarray) -> np.ndarray:
    """Edges used by one face of ``faces`` (m, 3), oriented as in that face: (k, 2)."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, idx, counts = np.unique(np.sort(edges, axis=1), axis=0, return_index=True, return_counts=True)
    return edges[idx[counts == 1]]


def _layer_faces(faces: np.ndarray, keep: np.ndarray, n: int) -> np.ndarray | None:
    """Which faces (``faces`` (m, 3) by position, ``keep`` (m,) the snowy ones) the layer
    keeps: the snowy faces less those at rim vertices where two snowy patches touch at one
    point (a bow-tie there would pinch the stitched sides into 4-face edges), dropped until
    none is left. (m,) bool, or None when nothing is left."""
    keep = keep.copy()
    for _ in range(MAX_RIM_TRIMS):
        if not keep.any():
            return None
        rim = _rim(faces[keep])
        degree = np.bincount(rim.ravel(), minlength=n)
        pinched = degree > 2
        if not pinched.any():
            return keep
        keep &= ~pinched[faces].any(axis=1)
    return None



def _cutout(mesh):
    """(uvs, alpha (h, w) uint8, cutoff) of a mesh cut out by its texture's alpha, else Nones."""
    if mesh.alpha_cutoff is None or mesh.texture is None or mesh.uvs is None:
        return None, None, None
    return mesh.uvs, np.ascontiguousarray(mesh.texture[..., 3]), mesh.alpha_cutoff
