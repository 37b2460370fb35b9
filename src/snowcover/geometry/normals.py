"""Normals for meshes whose file gives none: flat, or smooth within a crease angle.

A box stored without normals must not render rounded: smooth normals averaged across its
90° edges tilt its sides towards the sky, and snow runs down them. The glTF spec says a
client computes *flat* normals when a primitive has none; for OBJ, PLY, STL and OFF,
:func:`crease_normals` does what Blender's auto smooth does: faces meeting at an edge
sharper than the crease angle are shaded apart (the vertex is split along that edge),
faces meeting at a gentler one share a smooth normal. Area-weighted, as
``scene.vertex_normals``. It knows no GL.

The smooth groups are found in bulk: corners of faces (face, corner) are nodes, and two
faces across a shared edge that is not sharp join their corners at either end of it; the
connected components (scipy) are the smooth groups round each vertex.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..scene import weld

#: Crease angle for files without normals, degrees: Blender's auto smooth default. Faces
#: that meet at a sharper edge are shaded apart.
AUTO_SMOOTH_DEG = 30.0
#: glTF's rule for primitives without normals: flat shading (no edge is smooth, but
#: coplanar neighbours share their vertices).
FLAT_DEG = 0.0
#: Faces whose unit normals' dot product is within this of the crease angle's cosine
#: count as meeting at it (so coplanar faces are smooth even at a crease of 0°).
COPLANAR_COS = 1e-9


def _corner_angles(p: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(m, 3) float64: each face's angle at each corner, radians."""
    out = np.empty(f.shape)
    for k in range(3):
        u = p[f[:, (k + 1) % 3]] - p[f[:, k]]
        v = p[f[:, (k + 2) % 3]] - p[f[:, k]]
        out[:, k] = np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), np.einsum("ij,ij->i", u, v))
    return out


def smooth_corners(positions: np.ndarray, faces: np.ndarray, crease_deg: float):
    """The smooth groups round every vertex: (group, weighted). group: (3m,) int64, the
    smooth group of each face corner (face f's corner k is row 3f + k): corners round one
    vertex position whose faces meet within ``crease_deg`` degrees, across edges, share one;
    weighted: (groups, 3) float64, each group's face normals weighted by their corner angles
    (unnormalised; 0 for a group of degenerate faces). positions (n, 3), faces (m, 3) as
    for crease_normals; edges of three or more faces, and rims, are sharp."""
    f = np.asarray(faces, dtype=np.int64)
    m = len(f)
    p = np.asarray(positions, dtype=np.float64)
    unit = face_units(p, f)
    _, group = weld(p.astype(np.float32))
    w = group[f]
    # every edge once per face: (face, corner at its start, corner at its end)
    a, b = w.ravel(), w[:, [1, 2, 0]].ravel()
    corner_a = np.arange(3 * m)
    corner_b = (corner_a // 3) * 3 + (corner_a % 3 + 1) % 3
    n = int(w.max()) + 1 if m else 1
    key = np.minimum(a, b) * n + np.maximum(a, b)
    lo_corner = np.where(a < b, corner_a, corner_b)  # the corner at the edge's lower vertex
    hi_corner = np.where(a < b, corner_b, corner_a)
    order = np.argsort(key, kind="stable")
    key = key[order]
    start = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]])) if m else np.zeros(0, np.int64)
    count = np.diff(np.append(start, len(key)))
    pair = start[count == 2]
    e1, e2 = order[pair], order[pair + 1]  # the two face-edges of each manifold edge
    f1, f2 = e1 // 3, e2 // 3
    smooth = np.einsum("ij,ij->i", unit[f1], unit[f2]) >= np.cos(np.radians(crease_deg)) - COPLANAR_COS
    e1, e2 = e1[smooth], e2[smooth]
    rows = np.concatenate([lo_corner[e1], hi_corner[e1]])
    cols = np.concatenate([lo_corner[e2], hi_corner[e2]])
    graph = coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(3 * m, 3 * m))
    _, smooth_group = connected_components(graph, directed=False)
    acc = np.zeros((smooth_group.max() + 1 if m else 0, 3))
    np.add.at(acc, smooth_group, _corner_angles(p, f).reshape(-1, 1) * np.repeat(unit, 3, axis=0))
    return smooth_group.astype(np.int64), acc


def face_units(p: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(m, 3) float64 unit face normals of positions ``p`` (n, 3) and faces ``f`` (m, 3), as
    wound (0 for a face of no area)."""
    cross = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])  # 2 area * unit normal
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    return np.where(length > 0, cross / np.where(length > 0, length, 1.0), 0.0)


def crease_normals(positions: np.ndarray, faces: np.ndarray, crease_deg: float = AUTO_SMOOTH_DEG):
    """Normals smooth within ``crease_deg`` degrees and split across sharper edges.

    positions: (n, 3) float; faces: (m, 3) int, wound outward. Vertices at one position
    count as one when finding neighbours (a UV seam stays smooth), but every output vertex
    comes from one input vertex. Returns (source, faces, normals): source (k,) int64, the
    input vertex each output vertex copies (positions, colours, UVs); faces (m, 3) int64
    into the output vertices, same rows and winding; normals (k, 3) float32 unit.
    ``crease_deg`` 0 gives flat normals (coplanar neighbours still share a vertex).
    Edges of three or more faces, and rims, are sharp.
    """
    f = np.asarray(faces, dtype=np.int64)
    m = len(f)
    smooth_group, acc = smooth_corners(positions, f, crease_deg)
    normal = acc[smooth_group]
    nl = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.where(nl > 0, normal / np.where(nl > 0, nl, 1.0),
                      np.repeat(face_units(np.asarray(positions, dtype=np.float64), f), 3, axis=0))
    # one output vertex per (input vertex, smooth group)
    source = f.ravel()
    _, first, inverse = np.unique(source * (smooth_group.max() + 1) + smooth_group, return_index=True,
                                  return_inverse=True)
    return source[first], inverse.reshape(m, 3), normal[first].astype(np.float32)
