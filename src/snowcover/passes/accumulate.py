"""The GPU side of a snowfall's instant: the per-vertex state handed to the surface pass.

A snowfall (snowfall/fall.py) keeps each vertex's exposure-time A. The surface pass shades
A(p) = T f_p(p) + R per fragment, R = A_v - T f_p,v interpolated (T: the instant's
``open_hours``, W(T) under a keyed rate), so the paper's detail
of this moment (the rim, the noise) stays per pixel while the past is remembered per
vertex. This uploads R / τ, and for method 1 the displacement by the depth D = r A along
the welded normals: ``lying`` makes it without GL, ``upload_instant`` writes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..snow.vertex import mesh_offsets


@dataclass(frozen=True)
class Lying:
    """The snow of a snowfall's instant, per vertex of every mesh (no GL).

    residuals: per mesh (n,) float32 R / τ, R = A − T f_p (the past's memory against now);
    depths: per mesh (n,) float64 the depth D = r A that lies, no deeper than the room the
    vertex had while the snow fell (its slope, its support), world units; deepest: the
    largest of them (0 where there is none)."""

    residuals: list
    depths: list
    deepest: float


def lying(instant, vertex_snow: list) -> Lying:
    """The Lying snow of ``instant`` (snowfall.Instant), given this moment's per-vertex snow
    (a list of VertexSnow for the instant's pose and direction: Engine.vertex_snow)."""
    t, tau, rate = instant.open_hours, instant.cover_h, instant.rate_m_per_h
    residuals, depths = [], []
    limits = instant.depth_limit or [None] * len(vertex_snow)
    for a, vs, limit in zip(instant.exposure_time, vertex_snow, limits):
        a = np.asarray(a, dtype=np.float64)
        residuals.append(((a - t * vs.snow.astype(np.float64)) / tau).astype(np.float32))
        limit = vs.limit if limit is None else limit  # the room it had while the snow fell
        depths.append(rate * a if limit is None else np.minimum(rate * a, limit))  # slope, support
    deepest = max((float(d.max()) for d in depths if len(d)), default=0.0)
    return Lying(residuals, depths, max(deepest, 0.0))


def upload_instant(gpu_scene, scene, snow: Lying, displace: bool) -> float:
    """Write R / τ of every vertex of every mesh, and with ``displace`` the offsets for D,
    uploaded as D / the deepest (the pass's thickness scales them back). Returns that
    thickness, world units (0 without ``displace`` or without depth)."""
    gpu_scene.write_residuals(snow.residuals)
    if not displace or snow.deepest <= 0.0:
        return 0.0
    deepest = snow.deepest
    gpu_scene.write_offsets([mesh_offsets(m, d / deepest)
                             for m, d in zip(scene.meshes, snow.depths)])
    return deepest
