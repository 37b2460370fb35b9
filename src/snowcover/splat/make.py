"""Splats made from meshes: flat Gaussians sampled on a scene's surfaces, as a capture's
trainer leaves them on a surface it has seen, with faint floaters in the air if asked.
For tests, benchmarks and the docs: a splat whose truth (the mesh) is known."""

from __future__ import annotations

import numpy as np

from ..scene import METRES
from .gaussians import SH_C0, Gaussians, SplatScene

#: A sampled Gaussian's two long axes, in sample spacings (one sigma): neighbours overlap.
SPREAD_SPACINGS = 0.6
#: Its short axis, as a share of the long ones: a flat disc.
THIN_SHARE = 0.05
#: Peak opacity of a surface's Gaussians.
SURFACE_OPACITY = 0.9
#: Floaters: peak opacity range, and their size in sample spacings (one sigma).
FLOATER_OPACITY = (0.05, 0.3)
FLOATER_SPACINGS = 1.5


def quaternions_from_z(normals: np.ndarray) -> np.ndarray:
    """(n, 4) float64 unit quaternions (w, x, y, z) turning +z onto each unit normal (n, 3)."""
    n = np.asarray(normals, np.float64)
    q = np.stack([1.0 + n[:, 2], -n[:, 1], n[:, 0], np.zeros(len(n))], axis=1)
    flip = q[:, 0] < 1e-9  # the normal is -z: half a turn about x
    q[flip] = (0.0, 1.0, 0.0, 0.0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def to_sh_dc(display_rgb: np.ndarray) -> np.ndarray:
    """(n, 1, 3) the SH DC coefficient of a view-independent colour (display values)."""
    return ((np.asarray(display_rgb, np.float64) - 0.5) / SH_C0)[:, None, :]


def splat_from_scene(scene, spacing: float, seed: int = 0, floaters: float = 0.0,
                     floater_opacity=FLOATER_OPACITY) -> SplatScene:
    """A splat of ``scene`` (a Scene of meshes): flat Gaussians SPREAD_SPACINGS x ``spacing``
    across, about one per spacing^2 of surface (area-weighted, seeded), in the meshes'
    colours (sRGB), the thin axis along the face normal; plus ``floaters`` (a share of the
    surface Gaussians' count) isolated, round Gaussians placed at random in the scene's
    box, of peak opacity uniform in ``floater_opacity`` (faint by default)."""
    import trimesh

    from ..srgb import linear_to_srgb

    rng = np.random.default_rng(seed)
    parts, colours = [], []
    for mesh in scene.meshes:
        tm = trimesh.Trimesh(mesh.positions, mesh.faces, process=False)
        count = max(int(round(tm.area / spacing ** 2)), 1)
        points, face = trimesh.sample.sample_surface(tm, count, seed=int(rng.integers(2 ** 31)))
        parts.append((points, tm.face_normals[face]))
        rgb = mesh.colors[mesh.faces[face, 0], :3] if mesh.colors is not None else np.full((count, 3), 0.5)
        colours.append(linear_to_srgb(np.clip(rgb, 0.0, 1.0)))
    means = np.concatenate([p for p, _ in parts])
    normals = np.concatenate([n for _, n in parts])
    n = len(means)
    long_axis = SPREAD_SPACINGS * spacing
    scales = np.tile([long_axis, long_axis, THIN_SHARE * long_axis], (n, 1))
    surface = Gaussians(means, scales, quaternions_from_z(normals), np.full(n, SURFACE_OPACITY),
                        to_sh_dc(np.concatenate(colours)))
    out = surface
    k = int(round(floaters * n))
    if k:
        lo, hi = scene.bounds
        where = rng.uniform(lo, hi, size=(k, 3))
        size = FLOATER_SPACINGS * spacing
        fl = Gaussians(where, np.full((k, 3), size), np.tile([1.0, 0, 0, 0], (k, 1)),
                       rng.uniform(*floater_opacity, size=k), to_sh_dc(np.full((k, 3), 0.8)))
        out = Gaussians.concatenate([surface, fl])
    return SplatScene(out, source=f"<splat of {scene.source}>", unit=getattr(scene, "unit", METRES))
