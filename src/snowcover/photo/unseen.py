"""What a single view cannot see: the matter behind its surface, as shelter for the sky map.

A photo's depth mesh is only the near face of what it shows. The ceiling of a gallery seen
through its arches, the roof over a porch seen from its floor, the slab of a balcony seen
edge on: none is in the mesh, so without them the floor under each is open to the sky.
``shelter`` takes every seen point as the front of solid matter and continues it away
from the camera as deep as its surface is seen to be large (the smaller of its runs along
the image's row and column: a thin bar is thin, a wall over arches as deep as it is tall),
at most as far again as the point is from the camera, then
carves away every part the photo itself shows to be empty: a point that projects onto a
pixel of sky (no depth), or lies in front of the surface that pixel sees, is in the free
space between the camera and a seen point. What is left lies behind the seen surface,
where the photo cannot look; the sky pass draws it (``Scene.shelter``) and nothing else.

Ways (``UNSEEN_WAYS``): "solid" continues each point against its normal (into the surface:
a ceiling upward, a wall away from its face); "rays" along its view ray (the first idea:
behind a ceiling's edge seen from below it roofs the open ground past the eave); "none"
the photo path before (the surface alone). No GL: numpy only.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..scene import Mesh

UNSEEN_WAYS = ("solid", "rays", "none")
#: The most matter reaches behind a seen point, as a share of its distance from the camera
#: (ratio), before the carving: unitless, so a photo in any unit gets the same shelter.
SHELTER_DEPTH_SHARE = 1.0
#: Samples along each point's continuation tested against the photo's free space (count):
#: the continuation stops before the first one in free space.
CARVE_SAMPLES = 16
#: A sample this share (ratio) of its depth behind the surface its pixel sees still counts
#: as on that surface (the depth's noise), not in front of it.
CARVE_MARGIN = 0.002


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """(k, 2) int64 the edges run by one face only, in their face's direction. faces: (m, 3)."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    key = np.sort(e, axis=1)
    n = int(f.max()) + 1 if len(f) else 0
    code = key[:, 0] * n + key[:, 1]
    _, inverse, counts = np.unique(code, return_inverse=True, return_counts=True)
    return e[counts[inverse.ravel()] == 1]


def seen_extent(positions, faces, grid) -> np.ndarray:
    """(n,) float64 how large each vertex's surface is seen to be: the smaller of the lengths
    (the points' unit, along the surface) of the runs of the mesh's edges through it along
    its grid row and along its grid column. A thin bar is as deep as it is thin, a wall
    above a row of arches as deep as it is tall. positions: (n, 3); faces: (m, 3); grid:
    (n, 2) int64 each vertex's (row, column) on the mesh's grid."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    p = np.asarray(positions, dtype=np.float64)
    g = np.asarray(grid, dtype=np.int64)
    f = np.asarray(faces, dtype=np.int64)
    e = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    out = []
    for along in (1, 0):  # a row's runs (columns change), then a column's (rows change)
        other = 1 - along
        d = g[e[:, 1]] - g[e[:, 0]]
        run = e[(d[:, other] == 0) & (np.abs(d[:, along]) == 1)]
        length = np.linalg.norm(p[run[:, 0]] - p[run[:, 1]], axis=1)
        # union the vertices joined by these edges (each run is a path on one grid line)
        n = len(p)
        graph = coo_matrix((np.ones(len(run)), (run[:, 0], run[:, 1])), shape=(n, n))
        _, label = connected_components(graph, directed=False)
        total = np.bincount(label[run[:, 0]], weights=length, minlength=label.max() + 1)
        out.append(total[label])
    return np.minimum(out[0], out[1])


def _seen_by(x, depth, K):
    """(inside (n,) bool, seen (n,) float64): which points x (n, 3), in a view's camera axes,
    fall inside its image, and the depth its pixel there sees (NaN: none)."""
    h, w = depth.shape
    fx, s, cx = K[0]
    fy, cy = K[1, 1], K[1, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.rint(fy * x[:, 1] / x[:, 2] + cy)
        c = np.rint(fx * x[:, 0] / x[:, 2] + s * x[:, 1] / x[:, 2] + cx)
    inside = (x[:, 2] > 0) & (r >= 0) & (r < h) & (c >= 0) & (c < w)
    seen = np.full(len(x), np.nan)
    seen[inside] = depth[r[inside].astype(np.int64), c[inside].astype(np.int64)]
    return inside, seen


def free_along(points, direction, reach, depth, K, others=()) -> np.ndarray:
    """(n,) float64 how far (the points' unit) each point may go along ``direction`` before
    it enters the free space a view saw: the last of CARVE_SAMPLES samples up to ``reach``
    before the first that projects onto a pixel of its own view without depth, or in front
    of the depth a pixel of any view sees. Samples outside an image are not known to be
    free there; other views' pixels without depth are not known to be free (holes).

    points, direction: (n, 3) the own view's camera axes (direction unit); reach: (n,) >= 0;
    depth: (h, w) metres, NaN without data (the own view's grid); K: (3, 3) pixels.
    others: (depth, K, M) of more views, M (4, 4) taking the own camera's axes to theirs."""
    views = [(np.asarray(depth, dtype=np.float64), np.asarray(K, dtype=np.float64), None, True)]
    views += [(np.asarray(d, dtype=np.float64), np.asarray(k, dtype=np.float64), np.asarray(m, dtype=np.float64),
               False) for d, k, m in others]
    go = np.zeros(len(points))
    alive = np.ones(len(points), bool)
    for i in range(1, CARVE_SAMPLES + 1):
        t = reach * (i / CARVE_SAMPLES)
        x = points + direction * t[:, None]
        free = np.zeros(len(points), bool)
        for z, k, m, own in views:
            xv = x if m is None else x @ m[:3, :3].T + m[:3, 3]
            inside, seen = _seen_by(xv, z, k)
            with np.errstate(invalid="ignore"):
                ahead = xv[:, 2] < seen * (1.0 - CARVE_MARGIN)
            free |= inside & (ahead | (own & ~np.isfinite(seen)))
        alive &= ~free
        go[alive] = t[alive]
        if not alive.any():
            break
    return go


def shelter(mesh: Mesh, depth, K, grid, way: str = "solid", share: float = SHELTER_DEPTH_SHARE,
            others=()) -> Mesh | None:
    """The matter behind ``mesh``'s surface that its photo does not show to be empty.

    mesh: the depth mesh in camera axes (x right, y down, z forward; normals facing the
    camera), as ``rgbd.depth_mesh_pixels`` makes it; depth: (h, w) metres, NaN without data,
    on the grid of ``K`` (3, 3) pixels; grid: (n, 2) int64 each vertex's (row, column) on
    the mesh's grid; way: one of UNSEEN_WAYS; share: how far behind at most, as a share of
    each point's distance; others: more views that carve it (``free_along``). Each point
    reaches back as far as its surface is seen to be large (``seen_extent``), at most
    ``share`` of its distance, then carved. Returns a Mesh in the same axes (the
    continuation's far face and the walls along the mesh's open edges), or None for "none"
    or where nothing is left after the carving.
    """
    if way == "none":
        return None
    p = mesh.positions.astype(np.float64)
    dist = np.linalg.norm(p, axis=1)
    if way == "rays":
        direction = p / np.maximum(dist, 1e-12)[:, None]
    else:
        direction = -mesh.normals_for_snow.astype(np.float64)
    reach = free_along(p, direction, np.minimum(share * dist, seen_extent(p, mesh.faces, grid)), depth, K, others)
    if not np.any(reach > 0):
        return None
    back = p + direction * reach[:, None]
    n = len(p)
    faces = mesh.faces.astype(np.int64)
    edges = boundary_edges(faces)
    a, b = edges[:, 0], edges[:, 1]
    walls = np.concatenate([np.stack([a, b + n, b], 1), np.stack([a, a + n, b + n], 1)])
    far = faces[:, ::-1] + n
    all_faces = np.concatenate([far, walls])
    deep = np.concatenate([reach, reach])[all_faces].max(axis=1) > 0  # a face of no depth shelters nothing
    return Mesh(np.concatenate([p, back]), all_faces[deep], name=f"{mesh.name} (unseen)")


#: Most grid vertices each view's depth mesh has when a capture's shelter is made (count).
CAPTURE_VIEW_VERTICES = 40_000


def views_shelter(views, way: str = "solid") -> Mesh | None:
    """The matter behind what a capture's views see, carved by every view's free space: a
    capture fused from its depth maps has only what some view saw.

    views: (depth (h, w) metres NaN without data, K (3, 3) pixels, camera_to_world (4, 4)
    OpenCV axes) of each view with a depth map. Returns one Mesh in the capture's world,
    or None for "none" or where nothing is left."""
    from .rgbd import depth_mesh_pixels

    if way == "none":
        return None
    positions, faces, count = [], [], 0
    world_to = [np.linalg.inv(np.asarray(m, dtype=np.float64)) for _, _, m in views]
    for i, (depth, K, c2w) in enumerate(views):
        h, w = depth.shape
        stride = max(1, int(np.ceil(np.sqrt(h * w / CAPTURE_VIEW_VERTICES))))
        if not np.isfinite(depth).any():
            continue
        try:
            mesh, pixel = depth_mesh_pixels(depth, K, stride=stride)
        except InputError:  # (no cell of this view has depth at its four corners)
            continue
        grid = np.stack(np.divmod(pixel, w), axis=1) // stride
        c2w = np.asarray(c2w, dtype=np.float64)
        others = [(d, k, world_to[j] @ c2w) for j, (d, k, _) in enumerate(views) if j != i]
        part = shelter(mesh, depth, K, grid, way, others=others)
        if part is None:
            continue
        positions.append(part.positions.astype(np.float64) @ c2w[:3, :3].T + c2w[:3, 3])
        faces.append(part.faces.astype(np.int64) + count)
        count += len(part.positions)
    if not faces:
        return None
    return Mesh(np.concatenate(positions), np.concatenate(faces), name="unseen")
