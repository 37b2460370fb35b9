"""Method 1's per-vertex snow as the engine makes it (§4.1.1): on the GPU (displace.py) or
from the read-back map (snow.vertex), then limited by slope and support.

The engine caches the result (its "vertex_snow" resource) and writes the offsets to the
GPU; this is the making.
"""

from __future__ import annotations

import numpy as np

from ..snow.noise import noise_volume
from ..snow.vertex import depth_limits, from_values, limited, vertex_snow
from .displace import gpu_vertex_snow


def make_vertex_snow(kit, redo, drawn, surface, gpu, params, control, pose, inputs, key, old) -> list:
    """Per mesh of ``surface`` (the snow surface; ``gpu`` its GpuScene, posed) a
    snow.vertex.VertexSnow. ``redo``: the engine's passes.reach.PartialRedo, which keeps
    the meshes a moving mesh's map change cannot reach as they were (``drawn``: the sky
    map's MapRedraw record; ``key``, ``old``: this and the held entry); ``inputs``: the
    draw's passes.surface.SurfaceInputs."""
    d, sky = inputs.derived, inputs.sky
    meshes = surface.meshes
    models = [None] * len(meshes) if pose is None else pose.transforms
    widths = [None] * len(meshes)
    measured = False  # whether the GPU measured the support widths
    kept = [False] * len(meshes)  # meshes whose snow the map's change cannot reach
    if params.vertex_snow == "gpu":
        measured = d.limited and params.support == "width"
        subsets = redo.subsets(surface, pose, sky, inputs.ring, key, old, measured, drawn)
        values = gpu_vertex_snow(kit, gpu, params, inputs, support=measured, subsets=subsets)
        kept = redo.merge(key, subsets, values)  # the rest as they were, bit for bit
        # (offsets welded once: by ``limited`` below where the depth is limited)
        weld = not (d.limited and d.thickness > 0.0)
        snow = [old[k] if kept[k] else from_values(m, v, weld) for k, (m, v) in enumerate(zip(meshes, values))]
        if measured:
            widths = [np.where(v[:, 3] < 0, np.inf, v[:, 3]).astype(np.float64) for v in values]
    else:
        redo.forget()
        volume = noise_volume(params.seed, params.noise_size)
        snow = [vertex_snow(m, sky.data(), params, inputs.ring, d.ring_reach, volume, d.noise_frequency, control,
                            model) for m, model in zip(meshes, models)]
    if d.limited:
        # the GPU measured the support widths; the read-back path measures them on the CPU
        data = sky.data() if params.support == "width" and not measured else None
        metres = surface.unit.metres  # (the slide's holding depths are metres)
        snow = [v if kept[k] else limited(m, v, d.thickness, depth_limits(m, params, data, model, w, where=v.snow > 0,
                                                                          metres=metres))
                for k, (m, v, model, w) in enumerate(zip(meshes, snow, models, widths))]
    return snow
