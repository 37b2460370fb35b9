"""A timeline: how long it snows, how fast, what moves, how the wind turns, where the camera goes.

Read from TOML (``Timeline.read``), checked against a scene (``Timeline.check``), and
asked about any instant (``transforms``, ``direction``, ``camera``). Keys are linear in
time between them and held before the first and after the last. No GL here.

    duration_h = 2.0          # scene time, hours
    rate_m_per_h = 0.03       # snowfall: depth per hour on open, flat, fully exposed ground
    cover_h = 0.5             # tau: exposure-time to full cover
    step_h = 0.02             # simulation step (default: duration / DEFAULT_STEPS)
    [[move]]
    mesh = "Car"              # a mesh name of the scene
    keys = [{t_h = 0.0, translate = [0, 0, 0]},
            {t_h = 1.0, translate = [0, 0, 0]},
            {t_h = 1.2, translate = [6, 0, 0], rotate_deg = [0, 30, 0]}]
    [[wind]]
    keys = [{t_h = 0.0, direction = [0, -1, 0]}, {t_h = 2.0, direction = [0.3, -1, 0]}]
    [[camera]]
    keys = [{t_h = 0.0, azimuth = 20}, {t_h = 2.0, azimuth = 80, elevation = 30}]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .camera import ORBIT_KEY_RANGES
from .errors import InputError, ParamError
from .params import read_toml, unknown_names

#: Simulation steps over the whole duration when the timeline gives no step_h.
DEFAULT_STEPS = 100
#: Longest duration, hours (a century of snow); most steps a timeline may ask for.
MAX_DURATION_H = 876_000.0
MAX_STEPS = 1_000_000
#: What each kind of key may hold besides t_h.
MOVE_FIELDS = {"translate": 3, "rotate_deg": 3}
WIND_FIELDS = {"direction": 3}
CAMERA_FIELDS = {"azimuth": 1, "elevation": 1, "distance": 1, "fov": 1}
TOP_KEYS = {"duration_h", "rate_m_per_h", "cover_h", "step_h", "move", "wind", "camera"}


@dataclass(frozen=True)
class Track:
    """Keys of one quantity: times (k,) float64 hours, strictly increasing, and for each
    field its values (k, d) float64 (NaN where a key leaves that field out)."""

    times: tuple
    values: dict

    def at(self, t: float, name: str, default):
        """The field ``name`` at ``t`` hours: linear between the keys that give it, held
        outside them; ``default`` when no key gives it."""
        if name not in self.values:
            return default
        v = np.asarray(self.values[name], dtype=np.float64)
        times = np.asarray(self.times, dtype=np.float64)
        given = ~np.isnan(v[:, 0])
        if not given.any():
            return default
        times, v = times[given], v[given]
        out = np.array([np.interp(t, times, v[:, j]) for j in range(v.shape[1])])
        return out if len(out) > 1 else float(out[0])


@dataclass(frozen=True)
class Move:
    """A mesh that moves: its name and its track of translate (world units) and
    rotate_deg (Euler angles about x, then y, then z, degrees, about the mesh's rest
    bounding-box centre)."""

    mesh: str
    track: Track


@dataclass(frozen=True)
class Timeline:
    """A validated timeline (see the module's docstring)."""

    duration_h: float
    rate_m_per_h: float
    cover_h: float
    step_h: float
    moves: tuple = ()
    wind: Track | None = None
    camera: Track | None = None
    source: str = "<timeline>"

    #: Moved meshes a repr names before "...".
    REPR_MOVERS = 4

    def __repr__(self) -> str:
        steps = len(self.steps()) - 1
        names = [m.mesh for m in self.moves]
        shown = (", ".join(repr(n) for n in names[:self.REPR_MOVERS])
                 + (", ..." if len(names) > self.REPR_MOVERS else ""))
        moves = f"moves {shown}" if names else "nothing moves"
        tracks = "".join(f", {name} {len(t.times)} key{'s' if len(t.times) != 1 else ''}"
                         for name, t in (("wind", self.wind), ("camera", self.camera)) if t is not None)
        return (f"<Timeline {self.source!r}: {self.duration_h:g} h of snow at {self.rate_m_per_h:g} world units/h, "
                f"full cover after {self.cover_h:g} h, {steps:,} step{'s' if steps != 1 else ''} of "
                f"{self.step_h:g} h; {moves}{tracks}>")

    @classmethod
    def read(cls, path) -> "Timeline":
        path = Path(path)
        data = read_toml(path)
        try:
            return cls.from_dict(data, source=str(path))
        except ParamError as e:
            raise InputError(path, str(e)) from e

    @classmethod
    def from_dict(cls, data: dict, source: str = "<timeline>") -> "Timeline":
        unknown = set(data) - TOP_KEYS
        if unknown:
            raise ParamError(f"unknown key(s) {unknown_names(unknown, TOP_KEYS)}; a timeline takes "
                             f"{', '.join(sorted(TOP_KEYS))}")
        for key in ("duration_h", "rate_m_per_h", "cover_h"):
            if key not in data:
                raise ParamError(f"'{key}' is missing")
        duration = _number(data["duration_h"], "duration_h", 0.0, MAX_DURATION_H)
        rate = _number(data["rate_m_per_h"], "rate_m_per_h", 0.0, 1e6)
        cover = _number(data["cover_h"], "cover_h", 0.0, MAX_DURATION_H, open_low=True)
        step = data.get("step_h", duration / DEFAULT_STEPS if duration > 0 else 1.0)
        step = _number(step, "step_h", 0.0, MAX_DURATION_H, open_low=True)
        if duration / step > MAX_STEPS:
            raise ParamError(f"step_h {step:g} makes {duration / step:,.0f} steps; at most {MAX_STEPS:,}")
        moves = tuple(Move(_mesh(m, i), _track(m, f"move[{i}]", MOVE_FIELDS, ("mesh",)))
                      for i, m in enumerate(_tables(data.get("move", []), "move")))
        names = [m.mesh for m in moves]
        if len(set(names)) != len(names):
            raise ParamError(f"mesh {next(n for n in names if names.count(n) > 1)!r} is moved twice")
        winds = _tables(data.get("wind", []), "wind")
        cams = _tables(data.get("camera", []), "camera")
        if len(winds) > 1 or len(cams) > 1:
            raise ParamError("give one [[wind]] and one [[camera]] track at most (each with its keys)")
        wind = _track(winds[0], "wind", WIND_FIELDS) if winds else None
        if wind is not None:
            for d in np.asarray(wind.values.get("direction", np.zeros((0, 3)))):
                if not np.isnan(d).any() and not d[1] < 0:
                    raise ParamError(f"wind: direction [{', '.join(f'{x:g}' for x in d)}] must point "
                                     "downwards (negative y)")
        camera = _track(cams[0], "camera", CAMERA_FIELDS, ranges=ORBIT_KEY_RANGES) if cams else None
        return cls(duration, rate, cover, step, moves, wind, camera, source)

    # --- against a scene ---------------------------------------------------------------------
    def check(self, scene) -> None:
        """Every moved mesh must be a mesh of ``scene``, by name (one line naming it)."""
        names = [m.name for m in scene.meshes]
        for move in self.moves:
            if move.mesh not in names:
                shown = ", ".join(repr(n) for n in names[:12]) + (", ..." if len(names) > 12 else "")
                raise InputError(self.source, f"move: no mesh named {move.mesh!r} in {scene.source} "
                                              f"(its meshes: {shown})")

    def moving(self, scene) -> list[bool]:
        """Per mesh of ``scene``: whether the timeline moves it."""
        moved = {m.mesh for m in self.moves}
        return [m.name in moved for m in scene.meshes]

    def transforms(self, scene, t: float) -> list:
        """Per mesh of ``scene``: its (4, 4) float64 model matrix at ``t`` hours, or None
        for a mesh that does not move (its vertices are where the file put them)."""
        by_name = {m.mesh: m for m in self.moves}
        out = []
        for mesh in scene.meshes:
            move = by_name.get(mesh.name)
            out.append(None if move is None else
                       rigid(move.track.at(t, "translate", np.zeros(3)), move.track.at(t, "rotate_deg", np.zeros(3)),
                             mesh.bounds.mean(axis=0)))
        return out

    def direction(self, t: float, default) -> tuple:
        """The snow's direction at ``t`` (unit, downwards); ``default`` without a wind track."""
        if self.wind is None:
            return tuple(default)
        d = np.asarray(self.wind.at(t, "direction", np.asarray(default, dtype=np.float64)), dtype=np.float64)
        return tuple(d / np.linalg.norm(d))

    def camera_at(self, t: float) -> dict:
        """The camera keys at ``t``: any of azimuth, elevation, distance, fov (degrees, world
        units) the track gives."""
        if self.camera is None:
            return {}
        return {k: self.camera.at(t, k, None) for k in CAMERA_FIELDS if self.camera.at(t, k, None) is not None}

    def steps(self, until_h: float | None = None) -> np.ndarray:
        """Step boundaries (k + 1,) float64 hours from 0 to ``until_h`` (default the
        duration), step_h apart, the last step shortened to end exactly there."""
        end = self.duration_h if until_h is None else until_h
        n = max(1, int(math.ceil(end / self.step_h - 1e-9))) if end > 0 else 0
        return np.append(np.arange(n) * self.step_h, end) if n else np.zeros(1)


def rigid(translate, rotate_deg, pivot) -> np.ndarray:
    """(4, 4) float64: rotate by Euler angles (x, then y, then z, degrees) about ``pivot``,
    then translate (world units)."""
    rx, ry, rz = np.radians(np.asarray(rotate_deg, dtype=np.float64))
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    r = (np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]) @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
         @ np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]]))
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = np.asarray(pivot, dtype=np.float64) - r @ np.asarray(pivot, dtype=np.float64) + np.asarray(translate)
    return m


# --- checks --------------------------------------------------------------------------------------
def _number(v, name, lo, hi, open_low=False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ParamError(f"{name} must be a finite number, not {v!r}")
    if v < lo or (open_low and v <= lo) or v > hi:
        raise ParamError(f"{name} = {v!r} is out of range {'(' if open_low else '['}{lo:g}, {hi:g}]")
    return float(v)


def _tables(v, name) -> list:
    if isinstance(v, dict):
        return [v]
    if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
        raise ParamError(f"{name} must be [[{name}]] tables")
    return v


def _mesh(table: dict, i: int) -> str:
    name = table.get("mesh")
    if not isinstance(name, str) or not name:
        raise ParamError(f"move[{i}]: 'mesh' must name a mesh of the scene")
    return name


def _track(table: dict, where: str, allowed: dict, extra=(), ranges: dict | None = None) -> Track:
    unknown = set(table) - {"keys", *extra}
    if unknown:
        raise ParamError(f"{where}: unknown key(s) {unknown_names(unknown, {'keys', *extra})}")
    keys = table.get("keys")
    if not isinstance(keys, list) or not keys or not all(isinstance(k, dict) for k in keys):
        raise ParamError(f"{where}: 'keys' must be a list of {{t_h = ..., ...}}")
    times = []
    values = {name: [] for name in allowed}
    for j, key in enumerate(keys):
        if "t_h" not in key:
            raise ParamError(f"{where}: key {j} has no t_h")
        t = _number(key["t_h"], f"{where}: key {j} t_h", 0.0, MAX_DURATION_H)
        if times and t <= times[-1]:
            raise ParamError(f"{where}: keys out of order: t_h {t:g} after {times[-1]:g} (times must increase)")
        times.append(t)
        bad = set(key) - {"t_h", *allowed}
        if bad:
            raise ParamError(f"{where}: key {j}: unknown field(s) {unknown_names(bad, {'t_h', *allowed})}; "
                             f"it takes t_h, {', '.join(allowed)}")
        for name, size in allowed.items():
            v = key.get(name)
            if v is None:
                values[name].append([math.nan] * size)
                continue
            v = [v] if size == 1 and not isinstance(v, list) else v
            if not isinstance(v, list) or len(v) != size:
                raise ParamError(f"{where}: key {j}: {name} must be {size} number{'s' if size > 1 else ''}")
            lo, hi = (ranges or {}).get(name, (-1e12, 1e12))
            values[name].append([_number(x, f"{where}: key {j} {name}", lo, hi) for x in v])
    return Track(tuple(times), {k: tuple(map(tuple, v)) for k, v in values.items()
                                if any(not math.isnan(x[0]) for x in v)})
