"""A splat's axes and encodings, shared by reading, writing and turning (no GL, nothing
of the package's own above it): quaternions turned, the 3DGS PLY properties, and what
writing back needs of the file a splat came from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

@dataclass
class SplatFile:
    """What writing a splat back needs of the file it came from.

    kind: "ply" (3DGS layout), "compressed ply" or "spz"; properties: (n,) structured
    array of the vertex element as read (every property, the file's order and types; for
    the other kinds the 3DGS properties gsply decoded); to_file: (3, 3) rotation from
    snowcover's world (y up) to the file's axes."""

    kind: str
    properties: np.ndarray
    to_file: np.ndarray


def turn_quaternions(q: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """(n, 4) float64 the unit quaternions ``q`` (w, x, y, z) turned by ``rotation`` (3, 3)
    (applied after them), by scipy's Rotation."""
    from scipy.spatial.transform import Rotation

    turned = Rotation.from_matrix(np.asarray(rotation, np.float64)) * Rotation.from_quat(np.asarray(q)[:, [1, 2, 3, 0]])
    return turned.as_quat()[:, [3, 0, 1, 2]]


def quaternion_of(rotation: np.ndarray) -> np.ndarray:
    """(4,) float64 the unit quaternion (w, x, y, z) of a (3, 3) rotation."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(rotation, np.float64)).as_quat()
    return np.array([w, x, y, z])


#: Opacities are kept this far from 0 and 1 before their logit (a finite number).
OPACITY_MARGIN = 1e-6


def _logit(p):
    p = np.clip(np.asarray(p, np.float64), OPACITY_MARGIN, 1.0 - OPACITY_MARGIN)
    return np.log(p / (1.0 - p))


def file_encoding(gaussians, to_file: np.ndarray) -> tuple:
    """(means, log scales, quaternions w first, logit opacities, sh) of world Gaussians in
    the file's axes (``to_file``: (3, 3) rotation world -> file)."""
    to_file = np.asarray(to_file, np.float64)
    means = gaussians.means.astype(np.float64) @ to_file.T
    q = gaussians.rotations.astype(np.float64)
    if not np.allclose(to_file, np.eye(3)):  # the reading's (and any later) turn undone
        q = turn_quaternions(q, to_file)
    return (means, np.log(gaussians.scales.astype(np.float64)), q, _logit(gaussians.opacities),
            gaussians.sh.astype(np.float64))


def ply_properties(means, log_scales, quats, logit_opacity, sh) -> np.ndarray:
    """(n,) structured float32 array of the 3DGS PLY properties, in their usual order."""
    n, k = len(means), sh.shape[1] - 1
    names = (["x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2"] + [f"f_rest_{i}" for i in range(3 * k)]
             + ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"])
    cols = [means, sh[:, 0], sh[:, 1:].transpose(0, 2, 1).reshape(n, 3 * k), logit_opacity[:, None],
            log_scales, quats]
    widths = (3, 3, 3 * k, 1, 3, 4)
    flat = np.concatenate([np.asarray(c, np.float32).reshape(n, w) for c, w in zip(cols, widths)], axis=1)
    out = np.empty(n, dtype=[(name, "<f4") for name in names])
    for i, name in enumerate(names):
        out[name] = flat[:, i]
    return out
