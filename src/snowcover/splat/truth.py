"""What rays to the sky meet in a splat, for ``snowcover validate``, and the exported
snow against the picture.

A splat has no triangles for a ray to meet. ``discs`` stands each Gaussian that shelters
(not a floater: splat/sky.py) in as a flat quad on its two long axes, as wide as the
ellipse where its opacity reaches 1/2 (the map's own threshold: one Gaussian alone that
opaque blocks the sky there), with the ellipse's area. A ray passing between Gaussians
gets through, as light would between them.

``export_agreement``: each of the splat's own Gaussians that a camera's picture shows (its
mean at the picture's surface point) set beside that pixel: the ``snow`` the export writes
for it against the picture's f_p, both at SNOWY.
"""

from __future__ import annotations

import numpy as np

from ..passes.splat import MEDIAN_OPACITY
from ..scene import METRES, Mesh, Scene

#: A quad's half sides, in the ellipse's half axes at opacity 1/2: sqrt(pi) / 2, the same area.
AREA_SIDE = np.sqrt(np.pi) / 2.0
#: Coverage from which a Gaussian or a pixel counts as snowy (as the LiDAR's labels and the
#: data sets' masks take it: lidar.labels.SNOW_LABEL_THRESHOLD, dataset's mask_threshold).
SNOWY = 0.5
#: A Gaussian counts as shown by a pixel when its mean lies this close to the pixel's
#: surface point, in its own longest axes.
SHOWN_AXES = 1.0


def discs(scene, shelters: np.ndarray) -> Scene:
    """A Scene of one mesh: a quad per Gaussian of ``scene`` (a SplatScene) where
    ``shelters`` ((n,) bool) and its peak opacity reaches 1/2 (see the module)."""
    g = scene.gaussians
    o = g.opacities.astype(np.float64)
    keep = np.flatnonzero(shelters & (o > MEDIAN_OPACITY))
    reach = np.sqrt(2.0 * np.log(2.0 * o[keep]))  # sigmas out to opacity 1/2
    axes = g.axes[keep].astype(np.float64)
    scales = g.scales[keep].astype(np.float64)
    order = np.argsort(scales, axis=1)  # the two long axes: the last two
    rows = np.arange(len(keep))[:, None]
    long_axes = axes[rows, :, order[:, 1:]]  # (m, 2, 3)
    half = (scales[rows, order[:, 1:]] * (reach * AREA_SIDE)[:, None])[..., None] * long_axes
    c = g.means[keep].astype(np.float64)
    corners = np.stack([c - half[:, 0] - half[:, 1], c + half[:, 0] - half[:, 1], c + half[:, 0] + half[:, 1],
                        c - half[:, 0] + half[:, 1]], axis=1).reshape(-1, 3)
    base = 4 * np.arange(len(keep))[:, None]
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]]).astype(np.uint32)
    if not len(faces):
        from ..errors import InputError

        raise InputError(scene.source, "no Gaussian of the splat is opaque enough (peak opacity > 1/2) to meet a ray")
    return Scene([Mesh(corners, faces, name="gaussians")], source=f"{scene.source} (Gaussians as discs)",
                 unit=getattr(scene, "unit", METRES))


def export_agreement(frame, camera, scene, snow) -> dict:
    """The export's ``snow`` per Gaussian against the picture ``frame`` drawn through
    ``camera`` (see the module): ``shown`` (how many Gaussians a pixel shows), ``agreement``
    (the share where both say snow or both say none) and ``mae`` of the two."""
    g = scene.gaussians
    n = len(g)
    w, h = frame.size
    view, proj = camera.view(), camera.projection(w / h)
    p = np.c_[g.means.astype(np.float64), np.ones(n)] @ (proj @ view).T
    front = p[:, 3] > 0
    ndc = p[:, :2] / np.where(front, p[:, 3], 1.0)[:, None]
    col = np.floor((ndc[:, 0] + 1) / 2 * w).astype(np.int64)
    row = np.floor((1 - ndc[:, 1]) / 2 * h).astype(np.int64)
    inside = front & (col >= 0) & (col < w) & (row >= 0) & (row < h) & ~snow.floater
    k = np.flatnonzero(inside)
    k = k[frame.mask[row[k], col[k]]]
    near = np.linalg.norm(frame.position[row[k], col[k]] - g.means[k], axis=1) <= SHOWN_AXES * g.scales[k].max(axis=1)
    k = k[near]
    ours = snow.snow[k]
    picture = frame.snow[row[k], col[k]]
    agree = (ours >= SNOWY) == (picture >= SNOWY)
    return {"shown": int(len(k)), "agreement": float(agree.mean()) if len(k) else float("nan"),
            "mae": float(np.abs(ours - picture).mean()) if len(k) else float("nan")}
