"""What a saved snowfall state was made with, and the checks ``Snowfall.load`` makes of it.

A state (fall.py) keeps its params, a fingerprint of each mesh's geometry and the
timeline's fields that shape the snow; loading it over anything else is an InputError
naming the file and what differs. No GL here.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from dataclasses import asdict, fields, is_dataclass

import numpy as np

from ..errors import InputError, ParamError, SnowcoverWarning
from .timeline import Move, Timeline, Track


# --- what a saved state was made with --------------------------------------------------------------
#: The timeline's fields a snowfall's state does not depend on (every other one it does): the
#: camera only films the snow, the source is where the timeline was read from.
TIMELINE_NOT_STATE = ("camera", "source")
#: Timeline fields named otherwise in its TOML (and so in a refusal).
TOML_NAMES = {"moves": "move"}
#: Most differing fields or meshes one refusal lists by name (the rest are counted).
MAX_NAMED = 6


def timeline_state(timeline: Timeline) -> dict:
    """Every field of the timeline but TIMELINE_NOT_STATE, named as in its TOML, as
    JSON-ready values (a track as its times and values, NaN where a key leaves a field out)."""
    def plain(v):
        if isinstance(v, Track):
            return {"times": list(v.times), "values": {k: [list(x) for x in xs] for k, xs in sorted(v.values.items())}}
        if isinstance(v, Move):
            return {"mesh": v.mesh, **plain(v.track)}
        if hasattr(v, "track"):  # weather.Weather
            return plain(v.track)
        if is_dataclass(v):  # melt.MeltParams
            return asdict(v)
        return [plain(x) for x in v] if isinstance(v, tuple) else v

    return {TOML_NAMES.get(f.name, f.name): plain(getattr(timeline, f.name)) for f in fields(timeline)
            if f.name not in TIMELINE_NOT_STATE}


def geometry_prints(scene) -> np.ndarray:
    """(meshes,) str: per mesh a SHA-256 of what its snow depends on: name, positions, faces,
    normals, two sides, and where it has cut-outs their cutoff, UVs and texture alpha (its
    colours do not count)."""
    prints = []
    for m in scene.meshes:
        h = hashlib.sha256(f"{m.name}|{m.double_sided}|{m.alpha_cutoff}".encode())
        parts = [m.positions, m.faces, m.normals]
        if m.alpha_cutoff is not None:
            parts += [a for a in (m.uvs, None if m.texture is None else m.texture[..., 3]) if a is not None]
        for a in parts:
            h.update(np.ascontiguousarray(a).tobytes())
        prints.append(h.hexdigest())
    return np.array(prints)


def _differing(saved: dict, now: dict) -> list:
    """The keys of either dict whose values differ (compared as JSON, so NaN equals NaN)."""
    return [k for k in sorted(set(saved) | set(now))
            if json.dumps(saved.get(k), sort_keys=True) != json.dumps(now.get(k), sort_keys=True)]


def _named(items: list) -> str:
    shown = ", ".join(items[:MAX_NAMED])
    return shown + (f" and {len(items) - MAX_NAMED} more" if len(items) > MAX_NAMED else "")


def _value(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return f"{v:g}" if isinstance(v, float) else json.dumps(v)


#: The snow surface of a state saved before its params named one: the mesh as given.
SURFACE_BEFORE = {"crease_deg": 180.0, "surface": "given"}


def saved_params(path, data: dict, scene, timeline: Timeline, params):
    """The SnowParams to resume with, after checking the scene and the timeline against the
    state ``data`` of ``path``; InputError naming what differs."""
    from ..params import SnowParams

    if list(data["meshes"]) != [f"{m.name}:{len(m.positions)}" for m in scene.meshes]:
        raise InputError(path, f"was saved for other meshes than those of {scene.source}")
    if int(data["version"]) == 1:  # version 1: snowcover before the state kept what it was made with
        warnings.warn(f"{path}: an older snowfall state, saved without its snow parameters, scene or "
                      f"timeline; resumed with {'the params passed' if params else 'the default SnowParams() on the mesh as given'}, "
                      "unchecked (save it again to keep them)", SnowcoverWarning, stacklevel=3)
        return SnowParams().replace(**SURFACE_BEFORE) if params is None else params
    moved = [m.name for m, a, b in zip(scene.meshes, data["geometry"], geometry_prints(scene)) if a != b]
    if moved:
        raise InputError(path, f"was saved for other geometry than that of {scene.source} "
                               f"(mesh{'es' if len(moved) > 1 else ''} {_named([repr(n) for n in moved])})")
    keys = _differing(json.loads(str(data["timeline"])), timeline_state(timeline))
    if keys:
        raise InputError(path, f"was saved over another timeline than {timeline.source}: its "
                               f"{_named(keys)} differ{'s' if len(keys) == 1 else ''}")
    saved = {**SURFACE_BEFORE, **json.loads(str(data["params"]))}  # (a state of before: the mesh as given)
    if params is not None:
        now = json.loads(json.dumps(params.to_dict()))
        fields = _differing(saved, now)
        if fields:
            said = [f"{k} {_value(saved.get(k))} there, {_value(now.get(k))} here" for k in fields]
            raise InputError(path, f"was saved with other snow parameters than those passed ({_named(said)}); "
                                   "leave params out to go on with its own")
        return params
    try:
        restored = SnowParams().replace(**saved)
    except ParamError as e:
        raise InputError(path, f"holds snow parameters this snowcover cannot use: {e}") from None
    for name, value in saved.items():  # vectors bit for bit: normalising a unit one again may move its last bit
        if isinstance(value, list):
            object.__setattr__(restored, name, tuple(float(x) for x in value))
    return restored
