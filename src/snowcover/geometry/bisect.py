"""One round of conforming longest-edge bisection (Rivara), shared by ``--max-edge``
(refine.py) and the adaptive snow surface (snow/adapt.py).

A round is handed faces and the face-edges it is asked to cut. An edge is cut in every face
that has it (edges are geometric: vertices welded by bit-identical position, so both sides
of a hard edge, a UV seam or a crease cut together), and a face with a cut edge has its
longest edge cut too (the closure), so the result has no T-junctions and the displaced
snow cannot crack. Each face is split by its pattern of cut edges into 2, 3 or 4 children
that wind as it does. Vectorised in numpy; no GL.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scene import Mesh
from .creases import skirt_faces

#: Corner after each corner of a face: a face's edge k runs from corner k to corner _NEXT[k].
_NEXT = np.array([1, 2, 0])

#: Per-vertex arrays interpolated as unit vectors at a midpoint (the others as plain means).
UNIT_ATTRIBUTES = ("normal", "snow")


def edge_lengths(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m, 3) float64 length of each face's edge k (corner k -> k + 1), world units."""
    p = positions.astype(np.float64)
    e = p[faces[:, _NEXT]] - p[faces]
    return np.sqrt(np.einsum("fkc,fkc->fk", e, e))


class BelowResolution(ValueError):
    """A midpoint would round onto an end of its edge (float32 positions)."""


@dataclass
class Round:
    """What one round made: ``kids`` (k, 3) int64 faces, ``parent`` (k,) the index of the
    face each came from (in the faces handed in), ``ends`` (2, v) int64 the two ends of each
    new vertex's edge (the new vertices are the last v of ``verts``), and ``cut`` how many
    face-edges were cut."""

    kids: np.ndarray
    parent: np.ndarray
    ends: np.ndarray
    cut: int


def bisect_round(verts: dict, faces: np.ndarray, want_edges: np.ndarray | None = None,
                 want_faces: np.ndarray | None = None, lengths: np.ndarray | None = None,
                 budget: int | None = None) -> Round | None:
    """Cut ``faces`` (a, 3) int64 once where asked: ``want_edges`` (a, 3) bool, face-edges
    to cut; ``want_faces`` (a,) bool, faces whose longest edge to cut; then the closure.
    Every face that shares a cut edge must be among ``faces`` (a caller handing a subset
    makes sure of it). ``verts``: dict of per-vertex arrays, "pos" (n, 3) float32 and
    "group" (n,) int64 (the geometric vertex) required, "normal"/"snow" (unit vectors,
    renormalised at midpoints), anything else (n, k) float32 averaged; new vertices are
    appended to each, in place. ``lengths``: (a, 3) the face-edge lengths when known.
    Returns None where nothing is asked; raises BelowResolution where a midpoint rounds onto
    an end, and returns None before touching ``verts`` where the round would make more than
    ``budget`` faces."""
    if lengths is None:
        lengths = edge_lengths(verts["pos"], faces)
    a = len(faces)
    rows = np.arange(a)
    groups = int(verts["group"].max()) + 1 if len(verts["group"]) else 0
    g = verts["group"][faces]
    gkey = np.minimum(g, g[:, _NEXT]) * groups + np.maximum(g, g[:, _NEXT])
    ukey, first, ge = np.unique(gkey.ravel(), return_index=True, return_inverse=True)
    ge = ge.reshape(-1, 3)
    glen = lengths.ravel()[first]
    # longest edge of each face, in a total order (length, then key) both sides agree on
    rank = np.empty(len(ukey), np.int64)
    rank[np.lexsort((ukey, -glen))] = np.arange(len(ukey))
    longest = rank[ge].argmin(axis=1)
    marked = np.zeros(len(ukey), bool)
    if want_edges is not None:
        marked[ge[want_edges]] = True
    if want_faces is not None:
        marked[ge[rows, longest][want_faces]] = True
    if not marked.any():
        return None
    while True:  # closure: a face with a marked edge has its longest edge marked
        lg = ge[rows, longest][marked[ge].any(axis=1)]
        new = lg[~marked[lg]]
        if not len(new):
            break
        marked[new] = True
    fmark = marked[ge]  # (a, 3) per face-edge
    split = fmark.any(axis=1)
    cut = int(fmark.sum())
    if budget is not None and a + cut > budget:  # k cuts of a face -> k + 1 faces
        return None

    # midpoints: one vertex per vertex-index pair, one position per geometric edge
    n_vertices = len(verts["pos"])
    fa, fe = np.nonzero(fmark)
    va, vb = faces[fa, fe], faces[fa, _NEXT[fe]]
    _, vfirst, vinv = np.unique(np.minimum(va, vb) * n_vertices + np.maximum(va, vb),
                                return_index=True, return_inverse=True)
    i, j = va[vfirst], vb[vfirst]
    edge_of, mid_group = np.unique(ge[fa, fe][vfirst], return_inverse=True)
    at = first[edge_of]  # each geometric edge's first face-edge: its position's ends
    pa, pb = verts["pos"][faces.ravel()[at]], verts["pos"][faces.ravel()[(at // 3) * 3 + _NEXT[at % 3]]]
    mid = (0.5 * (pa.astype(np.float64) + pb)).astype(np.float32)
    if np.any(np.all(mid == pa, axis=1) | np.all(mid == pb, axis=1)):
        raise BelowResolution("a midpoint rounds onto an end of its edge")
    new_rows = {"pos": mid[mid_group], "group": groups + mid_group, **midpoints(verts, i, j, skip=("pos", "group"))}
    for name, values in new_rows.items():
        verts[name] = np.concatenate([verts[name], values])
    mid_of = np.full(faces.shape, -1, np.int64)  # (a, 3) midpoint vertex of each cut face-edge
    mid_of[fa, fe] = n_vertices + vinv

    # split by pattern, corners turned so the longest edge runs a -> b: cut a-b only -> 2
    # faces; a-b and b-c or c-a -> 3; all three -> 4 (a-b, then each half on its cut edge)
    turn = (longest[:, None] + np.arange(3)) % 3
    a_, b_, c_ = (faces[rows, turn[:, k]] for k in range(3))
    mab, mbc, mca = (mid_of[rows, turn[:, k]] for k in range(3))
    cut_bc, cut_ca = mbc >= 0, mca >= 0
    kids = np.stack([np.stack([a_, mab, np.where(cut_ca, mca, c_)], 1),  # the half at a
                     np.stack([mca, mab, c_], 1),                         # its part at c
                     np.stack([mab, b_, np.where(cut_bc, mbc, c_)], 1),   # the half at b
                     np.stack([mab, mbc, c_], 1)], 1)                     # its part at c
    kids = np.where(split[:, None, None], kids, faces[:, None, :])
    keep = np.stack([np.ones_like(split), split & cut_ca, split, split & cut_bc], 1)
    return Round(kids[keep], np.repeat(rows, keep.sum(axis=1)), np.stack([i, j]), cut)


def midpoints(verts: dict, i: np.ndarray, j: np.ndarray, skip=("group",)) -> dict:
    """Per-vertex arrays at the midpoints of the vertex pairs (i, j) (each (v,) int64), as a
    round makes them: positions (``pos``, float32 of the float64 mean: one position per
    geometric edge), unit vectors (UNIT_ATTRIBUTES) renormalised, the rest averaged; the
    names in ``skip`` left out."""
    out = {}
    for name, values in verts.items():
        if name in skip:
            continue
        mean = values[i].astype(np.float64) + values[j]
        if name in UNIT_ATTRIBUTES:
            length = np.linalg.norm(mean, axis=1, keepdims=True)  # 0: opposite ends, Mesh fills it in
            out[name] = (mean / np.where(length > 0, length, 1.0)).astype(values.dtype)
        else:
            out[name] = (0.5 * mean).astype(values.dtype)
    return out


def replay(mesh: Mesh, rounds: list, faces: np.ndarray) -> Mesh:
    """``mesh`` refined again as a run of rounds refined it, from what they left: ``rounds``,
    per round the (2, v) ends of the vertices it made (Round.ends, in order), and the
    refined ``faces``; bit for bit the mesh that run made (a saved snowfall's surface)."""
    verts = vertex_arrays(mesh)
    verts.pop("group")
    for ends in rounds:
        for name, values in midpoints(verts, ends[0], ends[1], skip=()).items():
            verts[name] = np.concatenate([verts[name], values])
    return mesh_from(verts, np.asarray(faces, np.int64), mesh)


def vertex_arrays(mesh: Mesh) -> dict:
    """The per-vertex arrays a round keeps of ``mesh`` (see bisect_round)."""
    verts = {"pos": mesh.positions, "normal": mesh.normals, "color": mesh.colors, "group": mesh.weld_group}
    for name, values in (("uv", mesh.uvs), ("snow", mesh.snow_normals)):
        if values is not None:
            verts[name] = values
    return verts


def mesh_from(verts: dict, faces: np.ndarray, like: Mesh) -> Mesh:
    """The Mesh of bisected ``verts`` (as bisect_round keeps them) and ``faces``, with the
    rest of ``like`` (texture, alpha cut-off, sides, unlit, name); a mesh split at its
    creases gets its skirts again."""
    out = Mesh(verts["pos"], faces, normals=verts["normal"], colors=verts["color"], uvs=verts.get("uv"),
               texture=like.texture, alpha_cutoff=like.alpha_cutoff, double_sided=like.double_sided,
               unlit=like.unlit, name=like.name, snow_normals=verts.get("snow"))
    if like.skirts is not None:  # the sides' steps along the split edges, found again
        out.skirts = skirt_faces(out)
        out.skirts.setflags(write=False)
    return out
