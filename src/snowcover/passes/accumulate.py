"""The GPU side of a snowfall's instant: the per-vertex state handed to the surface pass.

A snowfall (snowfall.py) keeps each vertex's exposure-time A. The surface pass shades
A(p) = T f_p(p) + R per fragment, R = A_v - T f_p,v interpolated (T: the instant's
``open_hours``, W(T) under a keyed rate), so the paper's detail
of this moment (the rim, the noise) stays per pixel while the past is remembered per
vertex. This uploads R / τ, and for method 1 the displacement by the depth D = r A along
the welded normals, and says how deep the deepest snow is (the pass's thickness).
"""

from __future__ import annotations

import numpy as np

from ..snow.vertex import weld_offsets


def upload_instant(gpu_scene, scene, instant, vertex_snow: list, displace: bool) -> float:
    """Write R / τ (and, with ``displace``, the offsets for D) of every vertex of every
    mesh. vertex_snow: this moment's per-vertex snow (renderer.inputs.vertex_snow for the
    instant's pose and direction). Returns the largest depth D, world units (0 without
    ``displace``): offsets are uploaded as D / that, the thickness scales them back."""
    t, tau, rate = instant.open_hours, instant.cover_h, instant.rate_m_per_h
    residuals, depths = [], []
    limits = instant.depth_limit or [None] * len(vertex_snow)
    for a, vs, limit in zip(instant.exposure_time, vertex_snow, limits):
        a = np.asarray(a, dtype=np.float64)
        residuals.append(((a - t * vs.snow.astype(np.float64)) / tau).astype(np.float32))
        limit = vs.limit if limit is None else limit  # the room it had while the snow fell
        depths.append(rate * a if limit is None else np.minimum(rate * a, limit))  # slope, support
    gpu_scene.write_residuals(residuals)
    if not displace:
        return 0.0
    deepest = max((float(d.max()) for d in depths if len(d)), default=0.0)
    if deepest <= 0.0:
        return 0.0
    gpu_scene.write_offsets([weld_offsets(m.positions, m.normals.astype(np.float64), d / deepest, m.weld_group)
                             for m, d in zip(scene.meshes, depths)])
    return deepest
