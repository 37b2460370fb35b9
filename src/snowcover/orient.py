"""Consistent face winding for meshes whose faces disagree with their neighbours.

Scans and CAD exports often carry faces wound the other way from the faces around them.
Their normals then point into the surface: a roof that faces the sky gets no snow and is
shaded dark. :func:`orient` turns such faces so every connected piece is wound one way:
outward for a closed piece (positive signed volume), and for an open piece the way the
file's normals point, or else the way most of its area already faced.

The work is one graph problem solved in bulk (no loop over faces): faces are nodes of a
doubled graph, with node (f, s) meaning "face f, turned if s = 1". Two faces across a
shared edge are joined keeping their turns equal when they run the edge in opposite
directions (consistent) and opposite when they run it the same way. The connected
components of that graph give each piece's two consistent orientations at once; a piece
where (f, 0) and (f, 1) fall in one component (a Möbius band) cannot be oriented.
trimesh's ``repair.fix_winding`` does the same by a Python breadth-first walk, about
15 s for 330k faces here; this takes a fraction of a second. It knows no GL.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .scene import weld


@dataclass
class Orientation:
    """What :func:`orient` did. faces: (m, 3) int64, the input's faces with some turned
    (row order kept); turned: how many were turned; two_sided: some piece cannot be
    oriented (shade the mesh from both sides)."""

    faces: np.ndarray
    turned: int
    two_sided: bool


def _edges(faces: np.ndarray):
    """The edges of ``faces`` (m, 3) int64, sorted once. Returns (f, g, same, open_face):
    the face pairs across every edge shared by exactly two faces, whether the two run it
    in the same direction (inconsistent winding), and (m,) bool: the face has an edge not
    shared by exactly two faces (a boundary or a non-manifold edge)."""
    m = len(faces)
    a = faces.ravel()
    b = faces[:, [1, 2, 0]].ravel()
    n = int(faces.max()) + 1
    key = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    key = key[order]
    face, forward = order // 3, (a < b)[order]
    start = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
    count = np.diff(np.append(start, len(key)))
    pair = start[count == 2]
    corner_count = np.empty(len(key), np.int64)
    corner_count[order] = np.repeat(count, count)
    open_face = (corner_count != 2).reshape(m, 3).any(axis=1)
    return face[pair], face[pair + 1], forward[pair] == forward[pair + 1], open_face


def orient(positions: np.ndarray, faces: np.ndarray, normals: np.ndarray | None = None) -> Orientation:
    """Wind every connected piece of a mesh consistently.

    positions: (n, 3) float; faces: (m, 3) int; normals: (n, 3) the file's vertex normals,
    or None. Vertices at one position count as one (hard edges and UV seams do not cut a
    piece). Edges shared by more than two faces do not join pieces. Returns the faces
    unchanged (the same array) when every piece already agrees with itself and is wound
    as chosen below, so a clean mesh is left bit for bit.

    Which way each piece is wound: closed pieces (no boundary edge) outward, by signed
    volume; open ones along the file's normals where given (the sum of each face's normal
    against its corners' normals), else as most of the piece's area already faced.
    """
    faces = np.asarray(faces, dtype=np.int64)
    m = len(faces)
    if m == 0:
        return Orientation(faces, 0, False)
    _, group = weld(positions)
    welded = group[faces]
    f, g, same, open_face = _edges(welded)
    # the doubled graph: node f (kept) and f + m (turned)
    keep_f = np.where(same, f + m, f)
    rows = np.concatenate([f, f + m, g, g + m])
    cols = np.concatenate([np.where(same, g + m, g), np.where(same, g, g + m), keep_f, np.where(same, f, f + m)])
    graph = coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(2 * m, 2 * m))
    _, label = connected_components(graph, directed=False)
    kept, turned_label = label[:m], label[m:]
    mobius = kept == turned_label
    # a piece = the pair of components {kept label, turned label}; name it by the smaller
    piece = np.minimum(kept, turned_label)
    # the orientation that keeps face f as it is: face f in component kept[f]; choose per
    # piece which of its two components is the "kept as is" one, by a score > 0
    p = np.asarray(positions, dtype=np.float64)
    v0, v1, v2 = p[faces[:, 0]], p[faces[:, 1]], p[faces[:, 2]]
    cross = np.cross(v1 - v0, v2 - v0)  # face normal * 2 area, as wound now
    closed_piece = np.ones(2 * m, bool)
    closed_piece[piece[open_face]] = False
    volume = np.einsum("ij,ij->i", v0, np.cross(v1, v2)) / 6.0
    if normals is not None:
        given = np.asarray(normals, dtype=np.float64)
        facing = np.einsum("ij,ij->i", cross, given[faces].sum(axis=1))
    else:
        facing = np.linalg.norm(cross, axis=1)  # area: "as it already faced"
    score = np.where(closed_piece[piece], volume, facing)
    # the score of the "as is" orientation of each piece: faces in the component kept[f]
    # count +score, faces whose kept label is the other component count -score
    sign = np.where(kept == piece, 1.0, -1.0)
    total = np.bincount(piece, weights=sign * score, minlength=2 * m)
    flip_piece = total < 0.0  # then the other component is the outward/agreeing one
    turn = (kept != piece) ^ flip_piece[piece]
    turn &= ~mobius
    two_sided = bool(mobius.any())
    if not turn.any():
        return Orientation(faces, 0, two_sided)
    out = faces.copy()
    out[turn] = out[turn][:, ::-1]
    return Orientation(out, int(turn.sum()), two_sided)
