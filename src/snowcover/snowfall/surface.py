"""The surface a snowfall's state is kept on.

A snowfall keeps its snow per vertex of one surface for its whole run: the scene split at
its creases (geometry/creases.py) and, with ``SnowParams.surface`` adaptive, refined where
the snow changes across a face (snow/adapt.py) against the occlusion maps of the moments
that shape it: its start and each key of a move or of the wind, up to MAX_SHAPES of them.
Where shelter moves between those keys (a mesh sliding across a big face), the surface
follows where it stood at the keys, not every place between. The refinement is made at
the first step and saved with the state (``arrays``), so a resumed snowfall gets the same
vertices on any machine (``restore``).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..geometry.bisect import replay
from ..geometry.creases import snow_surface
from .pose import shape_key

#: Most moments a snowfall's surface is refined against (its start, then keys spread over the run).
MAX_SHAPES = 8


def shape_times(fall) -> list:
    """The times (hours) whose occlusion maps the surface of ``fall`` (a Snowfall) is refined
    against: its start and every key of a move or the wind within the run, the same pose and
    direction once, at most MAX_SHAPES (evenly spread, the start kept)."""
    tl = fall.timeline
    times = {0.0}
    for track in [m.track for m in tl.moves] + ([tl.wind] if tl.wind is not None else []):
        times.update(float(t) for t in track.times if 0.0 <= t <= tl.duration_h)
    kept, seen = [], set()
    for t in sorted(times):
        key = shape_key(*fall.posed(t))
        if key not in seen:
            seen.add(key)
            kept.append(t)
    if len(kept) > MAX_SHAPES:
        kept = [kept[int(round(i))] for i in np.linspace(0, len(kept) - 1, MAX_SHAPES)]
    return kept


def start_surface(engine, fall, control=None):
    """(surface, rounds, refinement) of ``fall``: its crease-split scene refined against
    the maps of shape_times (each refinement refines the one before), per mesh the rounds
    that made it (geometry.bisect.replay), and what they did together (snow.adapt.Refinement);
    ``fall.params.surface`` given: the split scene, no rounds and None."""
    surface = snow_surface(fall.scene, fall.params.crease_deg)
    rounds = [[] for _ in surface.meshes]
    if fall.params.surface == "given":
        return surface, rounds, None
    together = None
    for t in shape_times(fall):
        pose, direction = fall.posed(t)
        before = surface
        surface = engine.refine(before, fall.scene, fall.params.replace(direction=direction), control, pose)
        made = engine.refinement
        together = made if together is None else together.then(made)
        if surface is not before:
            for k, more in enumerate(made.rounds):
                rounds[k] += more
    return surface, rounds, together


def arrays(surface, rounds) -> dict:
    """What ``restore`` needs of a refined surface, as .npz arrays: per refined mesh k its
    rounds' ends (surface_ends_k (2, v) int64, surface_rounds_k the counts) and faces."""
    out = {}
    for k, (mesh, made) in enumerate(zip(surface.meshes, rounds)):
        if made:
            out[f"surface_ends_{k}"] = np.concatenate(made, axis=1)
            out[f"surface_rounds_{k}"] = np.array([r.shape[1] for r in made], np.int64)
            out[f"surface_faces_{k}"] = mesh.faces.astype(np.int64)
    return out


def restore(path, scene, params, data: dict):
    """(surface, rounds) a saved state was kept on (``arrays``' in ``data``), from ``scene``
    split at ``params.crease_deg``; InputError naming ``path`` where they do not fit it."""
    base = snow_surface(scene, params.crease_deg)
    meshes, rounds = [], []
    for k, mesh in enumerate(base.meshes):
        if f"surface_ends_{k}" not in data:
            meshes.append(mesh)
            rounds.append([])
            continue
        ends, counts = data[f"surface_ends_{k}"].astype(np.int64), data[f"surface_rounds_{k}"].astype(np.int64)
        made = np.split(ends, np.cumsum(counts)[:-1], axis=1)
        n = len(mesh.positions) + int(counts.sum())
        faces = data[f"surface_faces_{k}"]
        bad = [r for i, r in enumerate(made) if r.size and r.max() >= len(mesh.positions) + int(counts[:i].sum())]
        if bad or (faces.size and (faces.min() < 0 or faces.max() >= n)):
            raise InputError(path, f"its snow surface does not fit mesh {mesh.name!r} of {scene.source}")
        meshes.append(replay(mesh, made, faces))
        rounds.append(made)
    surface = base if all(a is b for a, b in zip(meshes, base.meshes)) else scene.with_meshes(meshes)
    return surface, rounds
