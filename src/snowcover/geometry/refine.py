"""Conforming refinement of triangle meshes to a largest edge length (``--max-edge``).

Only faces with an edge longer than the limit are split, by longest-edge bisection with
closure (Rivara): an edge is split in every face that has it, so the result has no
T-junctions and the displaced snow cannot crack. Vectorised in numpy: the only Python
loop is over refinement rounds (each halves the longest edges once or twice).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..scene import Mesh, Scene, weld
from .creases import skirt_faces

#: Most triangles one mesh may be subdivided into by ``subdivide`` (memory guard).
MAX_SUBDIVIDED_TRIANGLES = 8_000_000

#: Area of an equilateral triangle of edge 1 (unitless). No triangle whose edges are all
#: <= M has more area than EQUILATERAL_AREA * M**2, so a mesh's area divided by that is a
#: lower bound on the triangles it refines into.
EQUILATERAL_AREA = np.sqrt(3.0) / 4.0
#: Corner after each corner of a face: a face's edge k runs from corner k to corner _NEXT[k].
_NEXT = np.array([1, 2, 0])


def _edge_lengths(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m, 3) float64 length of each face's edge k (corner k -> k + 1), world units."""
    p = positions.astype(np.float64)
    e = p[faces[:, _NEXT]] - p[faces]
    return np.sqrt(np.einsum("fkc,fkc->fk", e, e))


def refine_mesh(mesh: Mesh, max_edge: float, source: str = "<memory>") -> Mesh:
    """``mesh`` with every face that has an edge longer than ``max_edge`` world units split
    by longest-edge bisection until no edge is longer; conforming (no T-junctions).

    Input: a Mesh with n vertices and m faces; ``max_edge`` > 0, world units; ``source``
    names the file in errors. Output: a Mesh with n' >= n vertices and m' >= m faces, where

    - rows 0..n-1 of positions, normals, colours and UVs are the input's, bit for bit; new
      vertices are appended;
    - a face with no edge longer than ``max_edge`` is kept as it is (indices and winding),
      and a split face's children wind as it does; faces are in the order of the input
      face they come from;
    - whether an edge splits is decided on geometric edges (vertices welded by bit-identical
      position), so both sides of a hard edge or UV seam split together; each vertex-index
      pair gets its own midpoint vertex, at one position per geometric edge (so bit-identical
      on both sides), with the renormalised mean of its ends' normals and the mean of their
      colours and UVs;
    - texture, alpha_cutoff, double_sided, unlit and name are carried over; a mesh split at
      its creases (snow_normals) keeps its sides apart (each side's copies get their own
      midpoints, snow normals interpolated as the normals are) and gets its skirts again.

    Returns ``mesh`` itself when no edge is longer than ``max_edge``. Raises InputError
    (naming ``source`` and the mesh) when the result would have more than
    MAX_SUBDIVIDED_TRIANGLES faces (checked from the area before anything is allocated, and
    exactly before each round), or when ``max_edge`` is below the float32 resolution of the
    mesh's coordinates (a midpoint would round onto an end).
    """
    if not max_edge > 0:
        raise ValueError("max_edge must be > 0")
    faces = mesh.faces.astype(np.int64)
    if not len(faces):
        return mesh
    lengths = _edge_lengths(mesh.positions, faces)
    active = (lengths > max_edge).any(axis=1)
    if not active.any():
        return mesh
    p = mesh.positions.astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]]),
                                axis=1).sum()
    if area / (EQUILATERAL_AREA * max_edge ** 2) > MAX_SUBDIVIDED_TRIANGLES:
        _too_many(source, mesh, max_edge)

    _, group = weld(mesh.positions)  # geometric vertex of each vertex; midpoints get new ones
    verts = {"pos": mesh.positions, "normal": mesh.normals, "color": mesh.colors, "group": group}
    if mesh.uvs is not None:
        verts["uv"] = mesh.uvs
    if mesh.snow_normals is not None:
        verts["snow"] = mesh.snow_normals
    groups = int(group.max()) + 1
    done_faces, done_roots = [faces[~active]], [np.flatnonzero(~active)]  # roots: input face index
    done_count = len(done_faces[0])
    act, roots, act_len = faces[active], np.flatnonzero(active), lengths[active]
    while len(act):
        n_vertices, rows = len(verts["pos"]), np.arange(len(act))
        # geometric edges of the active faces (every face with a long edge is active)
        g = verts["group"][act]
        gkey = np.minimum(g, g[:, _NEXT]) * groups + np.maximum(g, g[:, _NEXT])
        ukey, first, ge = np.unique(gkey.ravel(), return_index=True, return_inverse=True)
        ge = ge.reshape(-1, 3)
        glen = act_len.ravel()[first]
        marked = glen > max_edge
        # longest edge of each face, in a total order (length, then key) both sides agree on
        rank = np.empty(len(ukey), np.int64)
        rank[np.lexsort((ukey, -glen))] = np.arange(len(ukey))
        longest = rank[ge].argmin(axis=1)
        while True:  # closure: a face with a marked edge has its longest edge marked
            lg = ge[rows, longest][marked[ge].any(axis=1)]
            new = lg[~marked[lg]]
            if not len(new):
                break
            marked[new] = True
        fmark = marked[ge]  # (a, 3) per face-edge
        split = fmark.any(axis=1)
        if done_count + len(act) + int(fmark.sum()) > MAX_SUBDIVIDED_TRIANGLES:  # k cuts -> k+1 faces
            _too_many(source, mesh, max_edge)

        # midpoints: one vertex per vertex-index pair, one position per geometric edge
        fa, fe = np.nonzero(fmark)
        va, vb = act[fa, fe], act[fa, _NEXT[fe]]
        _, vfirst, vinv = np.unique(np.minimum(va, vb) * n_vertices + np.maximum(va, vb),
                                    return_index=True, return_inverse=True)
        i, j = va[vfirst], vb[vfirst]
        edge_of, mid_group = np.unique(ge[fa, fe][vfirst], return_inverse=True)
        ends = act.ravel()[first[edge_of]], act.ravel()[(first[edge_of] // 3) * 3 + _NEXT[first[edge_of] % 3]]
        pa, pb = verts["pos"][ends[0]], verts["pos"][ends[1]]
        mid = (0.5 * (pa.astype(np.float64) + pb)).astype(np.float32)
        if np.any(np.all(mid == pa, axis=1) | np.all(mid == pb, axis=1)):
            raise InputError(source, f"--max-edge {max_edge:g} is below the float32 resolution of "
                                     f"mesh {mesh.name!r}'s coordinates (world units)")
        new_rows = {"pos": mid[mid_group], "group": groups + mid_group}
        for name in ("normal", "snow"):
            if name in verts:
                normal = verts[name][i].astype(np.float64) + verts[name][j]
                length = np.linalg.norm(normal, axis=1, keepdims=True)  # 0: opposite ends, Mesh fills it in
                new_rows[name] = (normal / np.where(length > 0, length, 1.0)).astype(np.float32)
        for name in ("color", "uv"):
            if name in verts:
                new_rows[name] = (0.5 * (verts[name][i].astype(np.float64) + verts[name][j])).astype(np.float32)
        verts = {k: np.concatenate([v, new_rows[k]]) for k, v in verts.items()}
        groups += len(edge_of)
        mid_of = np.full(act.shape, -1, np.int64)  # (a, 3) midpoint vertex of each cut face-edge
        mid_of[fa, fe] = n_vertices + vinv

        # split by pattern, corners turned so the longest edge runs a -> b: cut a-b only -> 2
        # faces; a-b and b-c or c-a -> 3; all three -> 4 (a-b, then each half on its cut edge)
        turn = (longest[:, None] + np.arange(3)) % 3
        a, b, c = (act[rows, turn[:, k]] for k in range(3))
        mab, mbc, mca = (mid_of[rows, turn[:, k]] for k in range(3))
        cut_bc, cut_ca = mbc >= 0, mca >= 0
        kids = np.stack([np.stack([a, mab, np.where(cut_ca, mca, c)], 1),  # the half at a
                         np.stack([mca, mab, c], 1),                       # its part at c
                         np.stack([mab, b, np.where(cut_bc, mbc, c)], 1),  # the half at b
                         np.stack([mab, mbc, c], 1)], 1)                   # its part at c
        kids = np.where(split[:, None, None], kids, act[:, None, :])
        keep = np.stack([np.ones_like(split), split & cut_ca, split, split & cut_bc], 1)
        kids, kid_roots = kids[keep], np.repeat(roots, keep.sum(axis=1))
        kid_len = _edge_lengths(verts["pos"], kids)
        long_ = (kid_len > max_edge).any(axis=1)
        done_faces.append(kids[~long_])
        done_roots.append(kid_roots[~long_])
        done_count += int((~long_).sum())
        act, roots, act_len = kids[long_], kid_roots[long_], kid_len[long_]

    order = np.argsort(np.concatenate(done_roots), kind="stable")
    out = Mesh(verts["pos"], np.concatenate(done_faces)[order], normals=verts["normal"],
               colors=verts["color"], uvs=verts.get("uv"), texture=mesh.texture,
               alpha_cutoff=mesh.alpha_cutoff, double_sided=mesh.double_sided, unlit=mesh.unlit,
               name=mesh.name, snow_normals=verts.get("snow"))
    if mesh.skirts is not None:  # the sides' steps along the split edges, found again
        out.skirts = skirt_faces(out)
        out.skirts.setflags(write=False)
    return out


def _too_many(source: str, mesh: Mesh, max_edge: float):
    raise InputError(source, f"--max-edge {max_edge:g} would split mesh {mesh.name!r} "
                             f"into more than {MAX_SUBDIVIDED_TRIANGLES:,} triangles")


def subdivide(scene: Scene, max_edge: float) -> Scene:
    """A copy of ``scene`` in which every face with an edge longer than ``max_edge`` world
    units is split (longest-edge bisection, conforming: no T-junctions crack the displaced
    snow) until no edge is longer; see :func:`refine_mesh`. Meshes with no such edge are
    kept as the same objects; normals, UVs and colours are interpolated at new vertices."""
    if not max_edge > 0:
        raise ValueError("max_edge must be > 0")
    return Scene([refine_mesh(m, max_edge, scene.source) for m in scene.meshes], source=scene.source)
