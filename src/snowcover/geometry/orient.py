"""Consistent face winding for meshes whose faces disagree with their neighbours.

Scans and CAD exports often carry faces wound the other way from the faces around them.
Their normals then point into the surface: a roof that faces the sky gets no snow and is
shaded dark. :func:`orient` turns such faces so every connected piece is wound one way,
and chooses that way: outward for a closed piece (positive signed volume). An open piece
of a mesh whose faces disagree somewhere is wound so its side seen from outside faces
out (rays cast at it from the sky around it, visibility.py), where that view is
decisive; otherwise, as before, the way the file's normals point, or else the way most of
its area already faced.

Why the view only in meshes whose faces disagree: there the winding is known to be
broken, so neither it nor normals made from it can say which way is out (a scan whose
majority faced in came out inside out; a fragment of it may be inside out whole). A mesh
wound consistently throughout says what its maker meant (an inward courtyard made as one
sheet, a ceiling facing down under a roof), so it keeps its winding, casts no rays and
is left bit for bit, as trimesh's ``fix_normals`` keeps an open piece.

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

from . import visibility
from ..scene import weld

#: How an open piece is wound: "visibility" (the side seen from outside, in meshes whose
#: faces disagree; the vote for the rest and where Embree is missing) or "vote" (the
#: file's normals, else the majority of its area: the way before visibility).
OPEN_PIECE_RULES = ("visibility", "vote")


@dataclass
class Orientation:
    """What :func:`orient` did. faces: (m, 3) int64, the input's faces with some turned
    (row order kept); turned: how many were turned; two_sided: some piece cannot be
    oriented (shade the mesh from both sides); normals: (n, 3) float64, the normals given
    with those of the vertices whose faces were turned against them negated (the same
    array when none were; None when none were given); by_view: how many faces were wound
    as seen from outside (visibility.py) rather than by the vote."""

    faces: np.ndarray
    turned: int
    two_sided: bool
    normals: np.ndarray | None = None
    by_view: int = 0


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


def _seen_vote(p, faces, cross, piece, sign, probed, n, up):
    """(decisive (n,) bool, vote (n,) float) by piece label: the pieces of faces ``probed``
    (m,) bool that rays from outside see decisively one way (visibility.py), and their vote
    for the piece's "as is" winding (+: the side seen is the front of the faces kept)."""
    labels = np.unique(piece[probed])
    area = np.bincount(piece, weights=np.linalg.norm(cross, axis=1), minlength=n)
    labels = labels[np.argsort(-area[labels], kind="stable")][:visibility.MAX_PIECES]  # the largest
    seen = visibility.seen_from_outside(p, faces, piece, labels, up)
    hits = np.bincount(piece, weights=seen.front + seen.back, minlength=n)
    vote = np.bincount(piece, weights=sign * (seen.front - seen.back), minlength=n)
    decisive = np.zeros(n, bool)
    decisive[labels] = True
    decisive &= (hits >= visibility.MIN_HITS) & (np.abs(vote) >= visibility.DECISIVE_SHARE * hits)
    return decisive, vote


def orient(positions: np.ndarray, faces: np.ndarray, normals: np.ndarray | None = None,
           open_pieces: str = "visibility", up=visibility.SKY_UP) -> Orientation:
    """Wind every connected piece of a mesh consistently.

    positions: (n, 3) float; faces: (m, 3) int; normals: (n, 3) the file's vertex normals,
    or None; open_pieces: one of OPEN_PIECE_RULES; up: where the sky is (world y), or None
    for rays from the whole sphere (visibility.directions). Vertices at one position count as one
    (hard edges and UV seams do not cut a piece). Edges shared by more than two faces do
    not join pieces. Returns the faces unchanged (the same array) when every piece already
    agrees with itself and is wound as chosen below, so a clean mesh is left bit for bit
    (and casts no rays).

    Which way each piece is wound: closed pieces (no boundary edge) outward, by signed
    volume. In a mesh where some faces disagree with their neighbours, open pieces: the
    side rays from the sky see, where they see one side at least visibility.DECISIVE_SHARE
    more than the other (needs embreex; without it, or for open_pieces="vote", as the
    rest). The rest
    along the file's normals where given (the sum of each face's normal against its
    corners' normals), else as most of the piece's area already faced.
    """
    if open_pieces not in OPEN_PIECE_RULES:
        raise ValueError(f"open_pieces must be one of {OPEN_PIECE_RULES}, not {open_pieces!r}")
    faces = np.asarray(faces, dtype=np.int64)
    m = len(faces)
    if m == 0:
        return Orientation(faces, 0, False, normals)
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
    by_view = np.zeros(2 * m, bool)
    if open_pieces == "visibility":
        # a mesh whose faces disagree somewhere is broken: none of its open pieces' winding
        # can be trusted (a fragment may be inside out whole); a clean mesh casts no rays
        broken = (same & ~mobius[f]).any()
        probed = broken & ~closed_piece[piece] & ~mobius
        if probed.any() and not visibility.available():
            probed[:] = False  # without Embree: the vote, as before
        if probed.any():
            by_view, vote = _seen_vote(p, faces, cross, piece, sign, probed, 2 * m, up)
            total = np.where(by_view, vote, total)
    flip_piece = total < 0.0  # then the other component is the outward/agreeing one
    turn = (kept != piece) ^ flip_piece[piece]
    turn &= ~mobius
    two_sided = bool(mobius.any())
    n_view = int(by_view[piece].sum())
    if not turn.any():
        return Orientation(faces, 0, two_sided, normals, n_view)
    out = faces.copy()
    out[turn] = out[turn][:, ::-1]
    return Orientation(out, int(turn.sum()), two_sided, _turned_normals(normals, faces, cross, turn), n_view)


def _turned_normals(normals, faces, cross, turn):
    """The given ``normals`` (n, 3), or None, with a vertex's negated where its faces
    (``faces`` (m, 3), ``cross`` (m, 3) their normals as given) agreed with it as given
    (area-weighted sum of their normals · normal ≥ 0) and disagree once ``turn`` (m,) bool
    turned some: the normals follow a piece turned against them. The same array where no
    vertex changes (a file's normals that already disagreed are its own)."""
    if normals is None:
        return None
    given = np.asarray(normals, dtype=np.float64)
    n = len(given)
    corners = faces.ravel()

    def summed(c):
        return np.stack([np.bincount(corners, weights=np.repeat(c[:, k], 3), minlength=n) for k in range(3)], axis=1)

    before = np.einsum("ij,ij->i", summed(cross), given)
    after = np.einsum("ij,ij->i", summed(np.where(turn[:, None], -cross, cross)), given)
    negate = (before >= 0.0) & (after < 0.0)
    if not negate.any():
        return normals
    out = given.copy()
    out[negate] = -out[negate]
    return out
