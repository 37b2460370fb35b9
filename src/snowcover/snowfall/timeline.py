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

A keyed snowfall instead of the constant rate_m_per_h, and weather and melt (weather.py, melt.py):

    [[snowfall]]
    keys = [{t_h = 0.0, rate_m_per_h = 0.05}, {t_h = 1.0, rate_m_per_h = 0.05}, {t_h = 1.0001, rate_m_per_h = 0}]
    [[weather]]
    keys = [{t_h = 0.0, air_c = -2.0}, {t_h = 6.0, air_c = 3.0, shortwave_w_m2 = 600}]
    [melt]
    model = "etim"

With a keyed rate r(t), exposure-time is weighted by it: A = ∫ f_p r(t) / r dt, r the
largest rate of the keys (``rate_m_per_h`` then), so depth is still D = r A and coverage
c = clamp(A / τ) = clamp(D / (r τ)): the depth that fully covers is r τ. A constant rate
weighs every hour 1, which is the paper's frame at τ exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..camera import ORBIT_KEY_RANGES
from ..errors import InputError, ParamError
from ..params import read_toml, unknown_names
from .keys import MAX_DURATION_H, Track, number, read_track, tables

#: Simulation steps over the whole duration when the timeline gives no step_h.
DEFAULT_STEPS = 100
#: Most steps a timeline may ask for (its longest duration is timeline_keys.MAX_DURATION_H).
MAX_STEPS = 1_000_000
#: What each kind of key may hold besides t_h.
MOVE_FIELDS = {"translate": 3, "rotate_deg": 3}
WIND_FIELDS = {"direction": 3}
CAMERA_FIELDS = {"azimuth": 1, "elevation": 1, "distance": 1, "fov": 1}
SNOWFALL_FIELDS = {"rate_m_per_h": 1}
#: Fastest snowfall, world units (metres) an hour.
MAX_RATE_M_PER_H = 1e6
TOP_KEYS = {"duration_h", "rate_m_per_h", "cover_h", "step_h", "move", "wind", "camera", "snowfall", "weather",
            "melt"}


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
    snowfall: Track | None = None   # a keyed rate (rate_m_per_h is then its largest)
    weather: object = None          # weather.Weather, or None
    melt: object = None             # melt.MeltParams, or None: no melt

    #: Moved meshes a repr names before "...".
    REPR_MOVERS = 4

    def __repr__(self) -> str:
        steps = len(self.steps()) - 1
        names = [m.mesh for m in self.moves]
        shown = (", ".join(repr(n) for n in names[:self.REPR_MOVERS])
                 + (", ..." if len(names) > self.REPR_MOVERS else ""))
        moves = f"moves {shown}" if names else "nothing moves"
        keyed = (("wind", self.wind), ("camera", self.camera),
                 ("weather", None if self.weather is None else self.weather.track))
        tracks = "".join(f", {name} {len(t.times)} key{'s' if len(t.times) != 1 else ''}"
                         for name, t in keyed if t is not None)
        tracks += f", {self.melt.model} melt" if self.melt is not None else ""
        rate = (f"at {self.rate_m_per_h:g} world units/h" if self.snowfall is None else
                f"keyed at up to {self.rate_m_per_h:g} world units/h")
        return (f"<Timeline {self.source!r}: {self.duration_h:g} h of snow {rate}, "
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
        falls = tables(data.get("snowfall", []), "snowfall")
        if falls and "rate_m_per_h" in data:
            raise ParamError("give a constant rate_m_per_h or a keyed [[snowfall]], not both")
        for key in ("duration_h", *(() if falls else ("rate_m_per_h",)), "cover_h"):
            if key not in data:
                raise ParamError(f"'{key}' is missing")
        duration = number(data["duration_h"], "duration_h", 0.0, MAX_DURATION_H)
        if len(falls) > 1:
            raise ParamError("give one [[snowfall]] track at most (with its keys)")
        snowfall = (read_track(falls[0], "snowfall", SNOWFALL_FIELDS, ranges={"rate_m_per_h": (0.0, MAX_RATE_M_PER_H)})
                    if falls else None)
        if snowfall is not None and "rate_m_per_h" not in snowfall.values:
            raise ParamError("snowfall: no key gives rate_m_per_h")
        rate = (max(r[0] for r in snowfall.values["rate_m_per_h"]) if snowfall is not None
                else number(data["rate_m_per_h"], "rate_m_per_h", 0.0, MAX_RATE_M_PER_H))
        cover = number(data["cover_h"], "cover_h", 0.0, MAX_DURATION_H, open_low=True)
        step = data.get("step_h", duration / DEFAULT_STEPS if duration > 0 else 1.0)
        step = number(step, "step_h", 0.0, MAX_DURATION_H, open_low=True)
        if duration / step > MAX_STEPS:
            raise ParamError(f"step_h {step:g} makes {duration / step:,.0f} steps; at most {MAX_STEPS:,}")
        moves = tuple(Move(_mesh(m, i), read_track(m, f"move[{i}]", MOVE_FIELDS, ("mesh",)))
                      for i, m in enumerate(tables(data.get("move", []), "move")))
        names = [m.mesh for m in moves]
        if len(set(names)) != len(names):
            raise ParamError(f"mesh {next(n for n in names if names.count(n) > 1)!r} is moved twice")
        winds = tables(data.get("wind", []), "wind")
        cams = tables(data.get("camera", []), "camera")
        if len(winds) > 1 or len(cams) > 1:
            raise ParamError("give one [[wind]] and one [[camera]] track at most (each with its keys)")
        wind = read_track(winds[0], "wind", WIND_FIELDS) if winds else None
        if wind is not None:
            for d in np.asarray(wind.values.get("direction", np.zeros((0, 3)))):
                if not np.isnan(d).any() and not d[1] < 0:
                    raise ParamError(f"wind: direction [{', '.join(f'{x:g}' for x in d)}] must point "
                                     "downwards (negative y)")
        camera = read_track(cams[0], "camera", CAMERA_FIELDS, ranges=ORBIT_KEY_RANGES) if cams else None
        weather, melt = _weather_and_melt(data)
        return cls(duration, rate, cover, step, moves, wind, camera, source, snowfall, weather, melt)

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

    def rate_at(self, t: float) -> float:
        """The snowfall's rate at ``t`` hours, world units an hour."""
        return self.rate_m_per_h if self.snowfall is None else float(self.snowfall.at(t, "rate_m_per_h", 0.0))

    def weather_at(self, t: float):
        """The weather at ``t`` hours (weather.WeatherNow; weather.py's defaults without a track)."""
        from .weather import CALM

        return (self.weather or CALM).at(t)

    def snow_hours(self, t: float) -> float:
        """W(t) = ∫ r(u) / r du from 0 to ``t``: the exposure-time a point open all along has
        gathered by then, hours (``t`` itself for a constant rate; 0 where no snow falls)."""
        if self.snowfall is None:
            return float(t)
        if not self.rate_m_per_h > 0.0 or t <= 0.0:
            return 0.0
        times = np.asarray(self.snowfall.times, dtype=np.float64)
        knots = np.concatenate([[0.0], times[(times > 0.0) & (times < t)], [t]])
        r = np.array([self.rate_at(k) for k in knots])
        return float(np.sum((r[1:] + r[:-1]) * np.diff(knots)) / 2.0 / self.rate_m_per_h)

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
def _weather_and_melt(data: dict) -> tuple:
    """The [[weather]] track (weather.Weather) and the [melt] table (melt.MeltParams), each
    None where the timeline has none; melt without weather melts in DEFAULT_AIR_C air."""
    from .melt import MeltParams
    from .weather import Weather

    skies = tables(data.get("weather", []), "weather")
    if len(skies) > 1:
        raise ParamError("give one [[weather]] track at most (with its keys)")
    weather = Weather.read(skies[0]) if skies else None
    melt = MeltParams.read(data["melt"]) if "melt" in data else None
    return weather, melt


def _mesh(table: dict, i: int) -> str:
    name = table.get("mesh")
    if not isinstance(name, str) or not name:
        raise ParamError(f"move[{i}]: 'mesh' must name a mesh of the scene")
    return name


