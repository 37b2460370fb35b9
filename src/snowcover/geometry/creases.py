"""The surface the snow is made on: a mesh split at its creases for the snow's terms.

Exporters share a vertex between faces that meet at a sharp angle and give it one averaged
normal: the ridge of a gable roof, the corners of an eight-vertex box. A value made per
vertex is then one value for both sides: the ridge carries the north slope's snow down the
bare south slope (or the south's bareness up the north), and a box top's corners read an
inclination of about cos 55° from their averaged normals. Here the corners round each
vertex are sorted into sides, the faces that meet within ``crease_deg`` (as a crease
angle splits normals in Blender's auto smooth: ``normals.smooth_corners``); a vertex on two
sides is copied, one copy a side, and each copy's snow normal is the file's normal, unless
that leans more than half the crease angle from its side's faces: then theirs.

The copies keep the file's shading normals, positions, colours and UVs, so the picture is
lit as the file says; only the snow's terms read ``Mesh.snow_normals`` (inclination,
slope, support, the sun), and the copies of one side at one position move together
(``Mesh.snow_weld_group``), each side by its own depth, all of them in one direction
(``snow.vertex.weld_offsets``). Where two sides' depths differ, the step between them is
closed by ``Mesh.skirts``: a quad along each sharp edge between the sides' copies, of no
area until the snow lifts one side (a bare south slope stays where it is; the north slope's
snow ends in a face at the ridge). Meshes already split at their hard edges (flat-shaded
boxes) are sorted into sides the same way. No GL.
"""

from __future__ import annotations

import math
import weakref

import numpy as np

from ..scene import Mesh, Scene
from .normals import face_units, smooth_corners

#: The crease angle that leaves a mesh as given (the paper's way), degrees.
NO_CREASE_DEG = 180.0
#: Corner k of a face is followed by corner _NEXT[k].
_NEXT = np.array([1, 2, 0])

#: Scenes already split, per scene and crease angle (scenes are immutable).
_SPLIT: "weakref.WeakKeyDictionary[Scene, dict]" = weakref.WeakKeyDictionary()


def snow_split(mesh: Mesh, crease_deg: float) -> Mesh:
    """``mesh`` split at its creases for the snow (see the module's docstring): a new Mesh
    whose first n vertices are the input's, in their order (positions, shading normals,
    colours, UVs bit for bit), whose other copies, one per further side of a vertex, follow
    them, with ``snow_normals`` and ``skirts``; or ``mesh`` itself where no position holds
    two sides and every file normal stands within half of ``crease_deg`` (degrees) of its
    side's (smooth meshes), or for a ``crease_deg`` of 180, or a mesh that brings its own
    snow normals (a photograph's depth mesh, or one split already)."""
    if crease_deg >= NO_CREASE_DEG or not len(mesh.faces) or mesh.snow_normals is not None:
        return mesh
    f = mesh.faces.astype(np.int64)
    side, weighted = smooth_corners(mesh.positions, f, crease_deg)  # per corner
    length = np.linalg.norm(weighted, axis=1, keepdims=True)
    units = np.repeat(face_units(mesh.positions.astype(np.float64), f), 3, axis=0)
    side_normal = np.where(length[side] > 0, weighted[side] / np.where(length[side] > 0, length[side], 1.0), units)
    # one copy per (vertex, side), in the vertex's order: its first side keeps its index
    sides = int(side.max()) + 1
    _, at, inverse = np.unique(f.ravel() * sides + side, return_index=True, return_inverse=True)
    source = f.ravel()[at]
    first = np.concatenate([[True], source[1:] != source[:-1]])
    file_normals = mesh.normals[source].astype(np.float64)
    leans = np.einsum("ij,ij->i", file_normals, side_normal[at]) < math.cos(math.radians(crease_deg / 2.0))
    positions_sides = np.unique(mesh.weld_group[f.ravel()] * sides + side)
    two_sides = len(positions_sides) > len(np.unique(mesh.weld_group[f.ravel()]))  # a position on two sides
    if not two_sides and first.all() and not leans.any():
        return mesh
    n = len(mesh.positions)
    index = np.where(first, source, n + np.cumsum(~first) - 1)  # the other sides' copies after the n
    copies = source[~first]
    snow = np.concatenate([mesh.normals, mesh.normals[copies]])
    snow[index] = np.where(leans[:, None], side_normal[at], file_normals)
    pick = lambda a: None if a is None else np.concatenate([a, a[copies]])
    out = Mesh(pick(mesh.positions), index[inverse].reshape(-1, 3), pick(mesh.normals), pick(mesh.colors),
               pick(mesh.uvs), mesh.texture, mesh.alpha_cutoff, mesh.double_sided, mesh.name, mesh.unlit,
               snow_normals=snow)
    out.skirts = skirt_faces(out)
    out.skirts.setflags(write=False)
    return out


def skirt_faces(mesh: Mesh) -> np.ndarray:
    """(k, 3) uint32 faces closing the step between the two sides of every sharp edge of
    ``mesh`` (oriented_skirts over its vertices, their positions' groups and their sides'
    groups: Mesh.weld_group, Mesh.snow_weld_group): of no area while neither side is lifted."""
    f = mesh.faces.astype(np.int64)
    return oriented_skirts(f, mesh.weld_group[f], mesh.snow_weld_group[f]).astype(np.uint32)


def oriented_skirts(faces: np.ndarray, by_position: np.ndarray, sides: np.ndarray | None = None,
                    caps: bool = True) -> np.ndarray:
    """(k, 3) int64 faces over the vertices of ``faces`` (m, 3) that close the step along
    every edge two faces share by position (``by_position``: (m, 3) the corners' position
    groups) where their corners lie on different sides (``sides``: (m, 3) the corners' side
    groups; None: the vertices of ``faces`` themselves). Each edge gets the quad between the
    two faces' copies of its ends, wound so that it runs each face's edge the other way (a
    closed surface stays closed): two triangles, less one that would join two copies of one
    side (where the crease ends); with ``caps``, and the corner_caps where three or more
    sides meet."""
    sides = faces if sides is None else sides
    if not len(faces):
        return np.zeros((0, 3), np.int64)
    nxt = faces[:, _NEXT].ravel()
    a, b = faces.ravel(), nxt  # every face-edge: corner k -> k + 1
    pa, pb = by_position.ravel(), by_position[:, _NEXT].ravel()
    sa, sb = sides.ravel(), sides[:, _NEXT].ravel()
    count = int(max(pa.max(), pb.max())) + 1
    key = np.minimum(pa, pb) * count + np.maximum(pa, pb)
    order = np.argsort(key, kind="stable")
    k = key[order]
    start = np.flatnonzero(np.concatenate([[True], k[1:] != k[:-1]]))
    size = np.diff(np.append(start, len(k)))
    two = start[size == 2]
    e1, e2 = order[two], order[two + 1]  # the two face-edges of each edge two faces share
    same = pa[e1] == pa[e2]  # (face 2 runs the edge the same way: an inconsistent winding)
    x2, y2 = np.where(same, a[e2], b[e2]), np.where(same, b[e2], a[e2])  # its copies of a[e1], b[e1]
    sx2, sy2 = np.where(same, sa[e2], sb[e2]), np.where(same, sb[e2], sa[e2])
    at_a, at_b = sa[e1] != sx2, sb[e1] != sy2
    a1, b1 = a[e1], b[e1]
    quads = np.concatenate([np.stack([b1, a1, x2], 1)[at_a], np.stack([b1, x2, y2], 1)[at_b]])
    if not caps:
        return quads
    position_of = np.zeros(int(faces.max()) + 1, np.int64)
    position_of[faces.ravel()] = by_position.ravel()
    return np.concatenate([quads, corner_caps(quads, position_of)])


def corner_caps(faces: np.ndarray, position_of: np.ndarray) -> np.ndarray:
    """(k, 3) faces capping the corners ``faces`` (skirts, and a snow layer's walls) leave
    open where three or more sides meet at one position (``position_of``: each vertex's
    position group): their edges between vertices of one position, less the pairs that run
    both ways (two sides along a crease), close into a cycle there, filled by a fan run
    the other way."""
    if not len(faces):
        return np.zeros((0, 3), np.int64)
    u = faces.ravel()
    v = faces[:, _NEXT].ravel()
    vertical = position_of[u] == position_of[v]
    u, v = u[vertical], v[vertical]
    directed = set(zip(u.tolist(), v.tolist()))
    left = [(x, y) for x, y in directed if (y, x) not in directed]
    nxt = dict(left)
    caps, seen = [], set()
    for start in nxt:
        if start in seen:
            continue
        cycle, x = [start], nxt[start]
        while x != start and x in nxt and x not in seen and len(cycle) <= len(nxt):
            cycle.append(x)
            x = nxt[x]
        seen.update(cycle)
        if x != start or len(cycle) < 3:
            continue  # (an open chain: a surface that is not closed there; left as it is)
        ring = cycle[::-1]  # the cap runs each edge the other way
        caps += [(ring[0], ring[i], ring[i + 1]) for i in range(1, len(ring) - 1)]
    return np.array(caps, np.int64).reshape(-1, 3)


def snow_surface(scene: Scene, crease_deg: float) -> Scene:
    """The scene the snow is made on: every mesh ``snow_split`` (the scene itself where none
    splits). The same Scene object for the same scene and angle (made once, kept while the
    scene lives), so what is cached for it is found again."""
    held = _SPLIT.setdefault(scene, {})
    key = float(crease_deg)
    if key not in held:
        meshes = [snow_split(m, crease_deg) for m in scene.meshes]
        same = all(a is b for a, b in zip(meshes, scene.meshes))
        held[key] = None if same else scene.with_meshes(meshes)  # (None: never the key itself)
    return scene if held[key] is None else held[key]
