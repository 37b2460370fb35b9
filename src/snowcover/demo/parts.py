"""What the built-in scenes are made of: their colours and the boxes, beams, prisms and
grids they are built from (world y up, metres, linear RGBA). Boxy parts get flat
(per-face) normals (``_flat``), so hard edges stay hard."""

from __future__ import annotations

import numpy as np
import trimesh

from ..scene import Mesh

UP = np.array([0.0, 1.0, 0.0])

# linear RGBA colours
C = {k: np.array(v + (1.0,), np.float32) for k, v in dict(
    grass=(0.10, 0.12, 0.04), soil=(0.14, 0.09, 0.04), wall=(0.66, 0.45, 0.23),
    roof=(0.23, 0.05, 0.03), brick=(0.33, 0.10, 0.06), door=(0.10, 0.05, 0.025),
    wood=(0.33, 0.19, 0.08), bark=(0.08, 0.055, 0.035), needles=(0.02, 0.08, 0.03),
    stone=(0.28, 0.28, 0.26), rock=(0.18, 0.18, 0.17), ball=(0.55, 0.12, 0.10)).items()}


def _rot(axis, deg: float) -> np.ndarray:
    """4x4 rotation by deg degrees about axis (right-handed)."""
    return trimesh.transformations.rotation_matrix(np.radians(deg), axis)


def _move(xyz) -> np.ndarray:
    """4x4 translation."""
    return trimesh.transformations.translation_matrix(xyz)


def _flat(tm: trimesh.Trimesh, color, name: str) -> Mesh:
    """Mesh with split vertices and per-face normals (hard edges)."""
    tri = tm.triangles.reshape(-1, 3)
    normals = np.repeat(tm.face_normals, 3, axis=0)
    return Mesh(tri, np.arange(len(tri)).reshape(-1, 3), normals, color, name=name)


def _box(extents, transform=None) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents, transform=transform)


def _span_box(lo, hi) -> trimesh.Trimesh:
    """Axis-aligned box between corners lo and hi."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return _box(hi - lo, _move((lo + hi) / 2))


def _beam(p0, p1, width: float, height: float) -> trimesh.Trimesh:
    """Box from p0 to p1 with a width x height cross-section, kept upright."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    ex = (p1 - p0) / np.linalg.norm(p1 - p0)
    ez = np.cross(ex, UP)
    ez /= np.linalg.norm(ez)
    m = np.eye(4)
    m[:3, :3] = np.column_stack([ex, np.cross(ez, ex), ez])
    m[:3, 3] = (p0 + p1) / 2
    return _box((np.linalg.norm(p1 - p0), height, width), m)


def _prism(profile, depth: float, transform) -> trimesh.Trimesh:
    """Convex CCW polygon in the xy plane extruded along z over +-depth/2."""
    p = np.asarray(profile, float)
    k = len(p)
    v = np.vstack([np.c_[p, np.full(k, -depth / 2)], np.c_[p, np.full(k, depth / 2)]])
    i = np.arange(k)
    j = (i + 1) % k
    sides = np.vstack([np.c_[i, j, j + k], np.c_[i, j + k, i + k]])
    fan = np.arange(1, k - 1)
    caps = np.vstack([np.c_[np.full(k - 2, k), fan + k, fan + k + 1], np.c_[np.zeros(k - 2), fan + 1, fan]])
    return trimesh.Trimesh(v, np.vstack([sides, caps]).astype(int), process=False).apply_transform(transform)


def _grid(size: float, cells: int, height) -> tuple[np.ndarray, np.ndarray]:
    """Square heightfield grid centred on the origin; faces wound so normals point up."""
    t = np.linspace(-size / 2, size / 2, cells + 1)
    x, z = np.meshgrid(t, t, indexing="ij")          # vertex (i, j) = x[i], z[j]
    pos = np.stack([x, height(x, z), z], axis=-1).reshape(-1, 3)
    v00 = (np.arange(cells)[:, None] * (cells + 1) + np.arange(cells)[None, :]).ravel()
    v10, v01, v11 = v00 + cells + 1, v00 + 1, v00 + cells + 2
    faces = np.vstack([np.c_[v00, v11, v10], np.c_[v00, v01, v11]])
    return pos, faces
