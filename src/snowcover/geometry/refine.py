"""Conforming refinement of triangle meshes to a largest edge length (``--max-edge``).

Only faces with an edge longer than the limit are split, by longest-edge bisection with
closure (Rivara): an edge is split in every face that has it, so the result has no
T-junctions and the displaced snow cannot crack. Vectorised in numpy: the only Python
loop is over refinement rounds (each halves the longest edges once or twice).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..scene import Mesh, Scene
from .bisect import BelowResolution, bisect_round, edge_lengths, mesh_from, vertex_arrays

#: Most triangles one mesh may be subdivided into by ``subdivide`` (memory guard).
MAX_SUBDIVIDED_TRIANGLES = 8_000_000

#: Area of an equilateral triangle of edge 1 (unitless). No triangle whose edges are all
#: <= M has more area than EQUILATERAL_AREA * M**2, so a mesh's area divided by that is a
#: lower bound on the triangles it refines into.
EQUILATERAL_AREA = np.sqrt(3.0) / 4.0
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
    lengths = edge_lengths(mesh.positions, faces)
    active = (lengths > max_edge).any(axis=1)
    if not active.any():
        return mesh
    p = mesh.positions.astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]]),
                                axis=1).sum()
    if area / (EQUILATERAL_AREA * max_edge ** 2) > MAX_SUBDIVIDED_TRIANGLES:
        _too_many(source, mesh, max_edge)

    verts = vertex_arrays(mesh)  # "group": the geometric vertex of each; midpoints get new ones
    done_faces, done_roots = [faces[~active]], [np.flatnonzero(~active)]  # roots: input face index
    done_count = len(done_faces[0])
    act, roots, act_len = faces[active], np.flatnonzero(active), lengths[active]
    while len(act):
        # every face with a long edge is active, so the closure stays among them
        try:
            cut = bisect_round(verts, act, want_edges=act_len > max_edge, lengths=act_len,
                               budget=MAX_SUBDIVIDED_TRIANGLES - done_count)
        except BelowResolution:
            raise InputError(source, f"--max-edge {max_edge:g} is below the float32 resolution of "
                                     f"mesh {mesh.name!r}'s coordinates (world units)") from None
        if cut is None:
            _too_many(source, mesh, max_edge)
        kids, kid_roots = cut.kids, roots[cut.parent]
        kid_len = edge_lengths(verts["pos"], kids)
        long_ = (kid_len > max_edge).any(axis=1)
        done_faces.append(kids[~long_])
        done_roots.append(kid_roots[~long_])
        done_count += int((~long_).sum())
        act, roots, act_len = kids[long_], kid_roots[long_], kid_len[long_]

    order = np.argsort(np.concatenate(done_roots), kind="stable")
    return mesh_from(verts, np.concatenate(done_faces)[order], mesh)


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
    return scene.with_meshes([refine_mesh(m, max_edge, scene.source) for m in scene.meshes])
