"""Which side of a mesh's faces the sky sees: rays cast at each piece from above and around.

An open piece of a mesh (a scan with holes, a fragment of a surface) has no volume to say
which way is out, and when its faces disagree neither its winding nor normals made from it
can be trusted (a scan whose majority faced in came out inside out). Out is the side seen
from outside, so rays are cast at each piece from directions around it, from beyond the
mesh's bounds, and each ray's first hit counts for the side of the face it meets; the
piece is then wound so the side mostly seen faces out. This is the idea of MeshLab's
visibility-based re-orientation, with Embree (trimesh's ray module through ``embreex``)
instead of rendered views.

The directions are those of the sky: the hemisphere round world up, weighted by the cosine
to up (as an overcast sky lights a surface, and as snow falls). Directions from the whole
sphere would see the convex side of everything: the outside of a courtyard's walls more
than the floor they stand on, the underside of a ground that a house covers more than its
top. From the sky a terrain, a ground under a house and an open room are seen on the side
snow falls on, and a scan as from outside (docs/orient_speed.py measures both).

Every piece of the mesh stands in the way of the others' rays, so a fragment seen only
through a hole of a bigger surface is counted from inside. It knows no GL. Without
``embreex`` :func:`available` is False, and callers keep their own vote.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

#: Up in snowcover's world (y): the sky's rays come from around it.
SKY_UP = (0.0, 1.0, 0.0)
#: Rays cast at each piece probed, at most (more give no better vote) and at fewest.
MAX_RAYS_PER_PIECE, MIN_RAYS_PER_PIECE = 1024, 64
#: Rays cast at one mesh in all, shared among its pieces (each gets at least
#: MIN_RAYS_PER_PIECE, so a mesh of many pieces may cast more, up to MAX_PIECES of them).
RAY_BUDGET = 1 << 17
#: Pieces probed in one mesh, at most (the caller picks the largest; the rest keep its
#: vote): MIN_RAYS_PER_PIECE rays each is then about a million rays, about a second.
MAX_PIECES = 1 << 14
#: A piece's hits under this count say nothing (a face seen a few times), rays.
MIN_HITS = 24
#: The side seen must outweigh the other by this share of the piece's hits to decide,
#: (front - back) / (front + back), dimensionless in [0, 1]. From the sky a scan cut open,
#: a terrain, a ground under a house are seen 0.9 to 1.0 one way; an open room, a bowl, a
#: street between walls about evenly (-0.4 to 0.1), and they keep the caller's vote.
DECISIVE_SHARE = 0.5
#: Rays start this many bounding-box diagonals from the point they aim at: outside it.
START_DIAGONALS = 1.5
#: Seed of the aiming points and directions: a file loads the same way every time.
SEED = 0x5EE


@functools.cache
def available() -> bool:
    """Whether Embree can be used (extras.OPTIONAL's "validate": the truth extra installs
    embreex); without it, orient winds open pieces by their vote alone."""
    from ..errors import MissingExtra
    from ..extras import require

    try:
        require("validate")
    except MissingExtra:
        return False
    return True


@dataclass
class Seen:
    """How often each face was the first hit of a ray from outside. front, back: (m,) int64
    counts of rays that met the face's front (its normal as wound now towards the ray's
    origin) and its back; rays: how many were cast."""

    front: np.ndarray
    back: np.ndarray
    rays: int


def directions(rng: np.random.Generator, count: int, up=SKY_UP) -> np.ndarray:
    """(count, 3) float64 unit vectors towards where the rays come from: cosine-weighted
    over the hemisphere round ``up`` (a unit 3-vector), or uniform over the whole sphere
    for ``up=None``."""
    r, phi = rng.random(count), rng.uniform(0.0, 2.0 * np.pi, count)
    if up is None:
        z = 2.0 * r - 1.0
        s = np.sqrt(1.0 - z * z)
        return np.column_stack([s * np.cos(phi), s * np.sin(phi), z])
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(u, a)
    x /= np.linalg.norm(x)
    y = np.cross(u, x)
    s = np.sqrt(r)  # cosine-weighted: sin of the angle to up is sqrt of a uniform number
    local = np.column_stack([s * np.cos(phi), s * np.sin(phi), np.sqrt(1.0 - r)])
    return local @ np.stack([x, y, u])


def seen_from_outside(positions: np.ndarray, faces: np.ndarray, piece: np.ndarray,
                      probe: np.ndarray, up=SKY_UP) -> Seen:
    """Cast rays from outside at the pieces ``probe`` of a mesh and count the sides hit.

    positions: (n, 3) float, world (y up); faces: (m, 3) int, wound as they are now;
    piece: (m,) int label of each face's piece; probe: (k,) the labels to aim at; up: see
    :func:`directions`. Each probed piece gets RAY_BUDGET / k rays (within MIN_ and
    MAX_RAYS_PER_PIECE), each aimed at a point drawn uniformly over the piece's area; the
    whole mesh blocks them. Needs embreex (see :func:`available`)."""
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    p = np.asarray(positions, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    piece = np.asarray(piece, dtype=np.int64)
    probe = np.asarray(probe, dtype=np.int64)
    m = len(faces)
    v0, v1, v2 = p[faces[:, 0]], p[faces[:, 1]], p[faces[:, 2]]
    cross = np.cross(v1 - v0, v2 - v0)
    area = np.linalg.norm(cross, axis=1)
    per = int(np.clip(RAY_BUDGET // max(len(probe), 1), MIN_RAYS_PER_PIECE, MAX_RAYS_PER_PIECE))
    # the probed pieces' faces in piece order, and each piece's stretch of their summed area
    slot = np.full(int(piece.max()) + 1, -1, np.int64)
    slot[probe] = np.arange(len(probe))
    mine = np.flatnonzero(slot[piece] >= 0)
    order = mine[np.argsort(slot[piece[mine]], kind="stable")]
    cum = np.cumsum(area[order])
    totals = np.bincount(slot[piece[order]], weights=area[order], minlength=len(probe))
    starts = np.concatenate([[0.0], np.cumsum(totals)[:-1]])
    rng = np.random.default_rng(SEED)
    which = np.repeat(np.arange(len(probe)), per)
    target = starts[which] + rng.random(len(which)) * totals[which]
    face = order[np.minimum(np.searchsorted(cum, target, side="right"), len(order) - 1)]
    # a point uniform over the face: barycentric (1 - sqrt(r1), sqrt(r1)(1 - r2), sqrt(r1) r2)
    r1, r2 = np.sqrt(rng.random(len(face))), rng.random(len(face))
    point = (v0[face] * (1.0 - r1)[:, None] + v1[face] * (r1 * (1.0 - r2))[:, None]
             + v2[face] * (r1 * r2)[:, None])
    d = directions(rng, len(face), up)
    diagonal = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0))) or 1.0
    origins = point + d * (START_DIAGONALS * diagonal)
    hit = RayMeshIntersector(trimesh.Trimesh(p, faces, process=False)).intersects_first(origins, -d)
    ok = hit >= 0
    hit, d = hit[ok], d[ok]
    front = np.einsum("ij,ij->i", cross[hit], d) > 0.0  # the face's normal points back up the ray
    return Seen(np.bincount(hit[front], minlength=m), np.bincount(hit[~front], minlength=m), len(face))
