"""Snow that builds up: the accumulated state of a snowfall between frames, and its step.

The paper draws one instant: f_p = f_e · f_inc against the occlusion map of that moment.
A snowfall integrates it. Each surface point gathers **exposure-time** A = ∫ f_p(t) dt
(hours of full exposure); its snow depth is D = r · A (r the timeline's rate, depth per
hour on open flat ground) and its coverage c = clamp(A / τ, 0, 1) (τ the exposure-time to
full cover). A static scene at T = τ is therefore the paper's frame exactly (c = f_p).

Storage: per vertex, in each mesh's own (object) space, so a mesh that moves carries its
snow with it — a car that stood in the open keeps its snow when it drives under a roof,
and the ground where it stood starts late. Per vertex rather than a texture of each mesh's
own, because it needs no UV atlas (most scanned and CAD meshes have none), it is what
method 1 displaces already, and it is exact where nothing moves (below). Its limit: where
the state varies between vertices, it is interpolated across faces, so the edge of the
patch a moved car left is as sharp as the ground's tessellation (``--max-edge``).

With a keyed rate r(t) (timeline.py), each hour counts r(t) / r, r the largest rate: A =
∫ f_p r(t) / r dt, so D = r A and c = clamp(D / (r τ)) still hold. With a [melt] table each
vertex also keeps the snow it lost (melt.py): D = r A − lost, and the renderer is handed
the exposure-time that depth stands for, A − lost / r, so coverage follows the melt.

The state is kept as epochs, so that constant exposure accumulates without rounding: per
vertex ``closed`` (exposure-time of finished epochs), ``start`` (W when the current epoch
began, W(t) = ∫ r / r dt the timeline's ``snow_hours``: t itself at a constant rate) and
``fp`` (its f_p); A(t) = closed + fp (W(t) - start). A step of dt evaluates f_p at
its end (so the frame drawn there reuses the per-vertex snow and occlusion map just made)
and starts a new epoch only at vertices whose f_p changed.

Drawing keeps the paper's per-pixel detail: the renderer shades A(p) = T f_p(p) + R, where
f_p(p) is the fragment's own f_p now and R = A_v - T f_p,v the per-vertex memory of how the
past differed from now, interpolated (0 where nothing ever changed). No GL here: an
engine (engine.Engine, or a Renderer for its engine) is handed in to ``step`` and ``run``
first, and a renderer draws an :class:`Instant`.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, ParamError
from ..geometry.creases import snow_surface
from .state import geometry_prints, saved_params, timeline_state
from .surface import arrays as surface_arrays, restore as restore_surface, start_surface
from .pose import Pose, shape_key, swept_points
from .timeline import Timeline

#: Version of the saved state's layout (``Snowfall.save``): 4 is kept per vertex of the snow
#: surface (surface.py), its refinement saved with it; 3 adds what melted (melt.py); 2 keeps
#: the params, the meshes' geometry and the timeline it was made with; 1 (before) kept the
#: meshes' names alone. Every one of them is read (3 and before: on the mesh as given).
STATE_VERSION = 4
READ_VERSIONS = (1, 2, 3, 4)


@dataclass(frozen=True)
class Instant:
    """What the renderer draws at one moment of a snowfall.

    elapsed_h: T, hours since the snow began; cover_h: τ; rate_m_per_h: r (a keyed
    rate's largest); direction: the snow's direction now; pose: where the meshes are;
    exposure_time: per mesh (n,) float64 A per vertex, hours (less what melted, A − lost / r);
    depth_limit: per mesh (n,) float64 the deepest snow each vertex has carried room for
    while snow reached it (its slope's holding depth and its support's width then), world
    units, or None (no limit); open_h: W(T), the exposure-time of a point open all along
    (None: T, a constant rate); melted: per mesh (n,) mm w.e. melted, sun: per mesh (n,)
    the sun visibility now in [0, 1], weather: weather.WeatherNow, all None without melt;
    surface: the Scene the arrays are per vertex of (its snowfall's snow surface,
    snowfall/surface.py), n its meshes' vertex counts."""

    elapsed_h: float
    cover_h: float
    rate_m_per_h: float
    direction: tuple
    pose: Pose
    exposure_time: tuple = field(repr=False)
    depth_limit: tuple | None = field(default=None, repr=False)
    open_h: float | None = None
    melted: tuple | None = field(default=None, repr=False)
    sun: tuple | None = field(default=None, repr=False)
    weather: object = None
    surface: object = field(default=None, repr=False)

    @property
    def open_hours(self) -> float:
        """W(T): what A = T f_p + R is shaded with (T itself at a constant rate)."""
        return self.elapsed_h if self.open_h is None else self.open_h


class Snowfall:
    """The accumulated snow of ``scene`` over ``timeline`` (state per vertex, per mesh).

    ``step(engine, dt)`` moves time on by dt hours; ``run(engine, until_h)`` steps to
    a time at the timeline's step_h (``engine``: an engine.Engine, or a Renderer for its
    engine); ``instant()`` is the state to draw now;
    ``save``/``load`` keep it in an .npz so a long simulation can resume: with the params
    it was made with, and only over the scene and timeline it was made on.
    """

    def __init__(self, scene, timeline: Timeline, params=None):
        from ..params import SnowParams

        timeline.check(scene)
        self.scene = scene
        self.timeline = timeline
        self.params = params or SnowParams()
        #: the scene the snow is made on: its meshes split at their creases, and with
        #: params.surface adaptive refined at the first step (surface.py); the state is per
        #: vertex of it, as the engine's per-vertex snow is
        self.surface = snow_surface(scene, self.params.crease_deg)
        self._rounds = [[] for _ in self.surface.meshes]  # how it was refined (surface.arrays)
        self._refined = self.params.surface == "given"
        #: what the refinement did (snow.adapt.Refinement), None before it or without one
        self.refinement = None
        self.t = 0.0
        self._sky_points = swept_points(scene, timeline)
        self._points_hash = None if self._sky_points is None else hash(self._sky_points.tobytes())
        self.steps_taken = 0
        self._fresh_state()

    def _fresh_state(self) -> None:
        """Every vertex of the surface at no snow yet."""
        n = [len(m.positions) for m in self.surface.meshes]
        self.closed = [np.zeros(k) for k in n]
        self.start = [np.zeros(k) for k in n]
        self.fp = [np.zeros(k) for k in n]
        self.variation = [np.zeros(k) for k in n]  # total variation of f_p over the steps
        # the deepest snow each vertex had room for while snow fell on it (None: unlimited):
        # snow that lies stays when the mesh moves under a roof, where the support probe
        # sees the roof and no longer the mesh
        self.limit = [None] * len(n)
        self.melt = None
        if self.timeline.melt is not None:
            from .melt import MeltState

            self.melt = MeltState(self.timeline.melt, n)

    def _refine(self, engine, control) -> None:
        """Before the first step: the surface refined where the snow changes across a face
        (surface.start_surface), the state made for its vertices."""
        if not self._refined and self.steps_taken == 0:
            self.surface, self._rounds, self.refinement = start_surface(engine, self, control)
            self._fresh_state()
        self._refined = True

    # --- the state ---------------------------------------------------------------------------
    def exposure_time(self, t: float | None = None) -> list:
        """Per mesh: (n,) float64 A of every vertex now (or at ``t`` hours, within the
        current epochs), hours: the snow that fell."""
        w = self.timeline.snow_hours(self.t if t is None else t)
        return [c + f * (w - s) for c, f, s in zip(self.closed, self.fp, self.start)]

    def lying(self) -> list:
        """Per mesh: (n,) float64 the exposure-time the snow that lies stands for, hours:
        A − lost / r (A without melt)."""
        a = self.exposure_time()
        r = self.timeline.rate_m_per_h
        if self.melt is None or not r > 0.0:
            return a
        return [np.maximum(x - lost / r, 0.0) for x, lost in zip(a, self.melt.lost)]

    def error_bound(self, dt: float | None = None) -> list:
        """Per mesh: (n,) the first-order bound on how far A may be from the exact integral,
        hours: a step takes f_p at its end, which is exact where f_p holds still and errs by
        at most dt times each change of f_p within a step (a shadow edge passing a vertex),
        so |A - ∫ f_p dt| <= dt · V, V the total variation of f_p seen over the steps.
        Halving dt therefore moves A by at most dt · V + dt / 2 · V = 1.5 dt · V."""
        dt = dt or self.timeline.step_h
        return [dt * v for v in self.variation]

    def depth(self) -> list:
        """Per mesh: (n,) float64 snow depth D = r A − lost of every vertex now, world units
        (before its room limits it)."""
        return [self.timeline.rate_m_per_h * a for a in self.lying()]

    def posed(self, t: float):
        """(Pose, direction) of the scene at ``t`` hours."""
        return (Pose(tuple(self.timeline.transforms(self.scene, t)), self._sky_points, self._points_hash),
                self.timeline.direction(t, self.params.direction))

    def instant(self) -> Instant:
        """What to draw now (hand it to ``Renderer.render(..., instant=)``)."""
        pose, direction = self.posed(self.t)
        limits = None if all(x is None for x in self.limit) else tuple(self.limit)
        melt = {}
        if self.melt is not None:
            melt = {"melted": tuple(self.melt.melted), "sun": tuple(self.melt.sun),
                    "weather": self.timeline.weather_at(self.t)}
        keyed = self.timeline.snowfall is not None
        return Instant(self.t, self.timeline.cover_h, self.timeline.rate_m_per_h, direction, pose,
                       tuple(self.lying()), limits, open_h=self.timeline.snow_hours(self.t) if keyed else None,
                       surface=self.surface, **melt)

    def __repr__(self) -> str:
        a = np.concatenate(self.lying()) if self.closed else np.zeros(0)
        deepest = self.timeline.rate_m_per_h * float(a.max()) if a.size else 0.0
        covered = float((a >= self.timeline.cover_h).mean()) if a.size else 0.0
        return (f"<Snowfall of {self.scene.source!r} at {self.t:g} h of {self.timeline.duration_h:g} h "
                f"({self.steps_taken:,} step{'s' if self.steps_taken != 1 else ''}): deepest snow {deepest:.3g} "
                f"world units, full cover on {covered:.0%} of {a.size:,} vertices>")

    # --- time ---------------------------------------------------------------------------------
    def step(self, engine, dt: float, control=None) -> None:
        """Accumulate dt hours: f_p of every vertex against the occlusion map of the step's
        end (the map is made again only if what it sees moved or the wind turned)."""
        from ..engine import as_engine

        if not dt > 0:
            raise ParamError(f"a step must be longer than 0 hours, not {dt}")
        engine = as_engine(engine)
        self._refine(engine, control)
        self._accumulate(engine, dt, control)
        self._melt(engine, dt)
        self.t += dt
        self.steps_taken += 1

    def _accumulate(self, engine, dt: float, control) -> None:
        """f_p of every vertex at the step's end, and new epochs where it changed."""
        pose, direction = self.posed(self.t + dt)
        params = self.params.replace(direction=direction)
        snow = engine.vertex_snow(self.scene, params, control, pose=pose, surface=self.surface)
        w = self.timeline.snow_hours(self.t)
        for k, vs in enumerate(snow):
            new = vs.snow.astype(np.float64)
            changed = new != self.fp[k]
            if changed.any():
                self.variation[k][changed] += np.abs(new[changed] - self.fp[k][changed]) * (self.steps_taken > 0)
                self.closed[k][changed] += self.fp[k][changed] * (w - self.start[k][changed])
                self.start[k][changed] = w
                self.fp[k][changed] = new[changed]
            if vs.limit is not None:  # room for snow, recorded where snow reaches
                if self.limit[k] is None:
                    self.limit[k] = np.zeros(len(new))
                reached = new > 0.0
                self.limit[k][reached] = np.maximum(self.limit[k][reached], vs.limit[reached])

    def _melt(self, engine, dt: float) -> None:
        """The melt of the step ending at t + dt (nothing without a [melt] table)."""
        if self.melt is None:
            return
        end = self.t + dt
        pose, _ = self.posed(end)
        fallen = [self.timeline.rate_m_per_h * a for a in self.exposure_time(end)]
        self.melt.step(engine, self.scene, self.params, pose, self.timeline.weather_at(end), dt, fallen, self.limit,
                       self.surface)

    #: Times this close to a step boundary count as on it, hours.
    GRID_EPS_H = 1e-9

    def run(self, engine, until_h: float, step_h: float | None = None, control=None, progress=None) -> None:
        """Step from now to ``until_h`` hours on the grid of ``step_h`` (default the
        timeline's): steps end at whole multiples of it, so stopping between them (for a
        frame) and going on gives the same steps as not stopping, but for the one split.

        A step that ends where the one before it ended in this run — every mesh at the same
        matrix and the snow falling the same way — is not evaluated: f_p is what it was, so
        the epochs carry on as they are (A = closed + fp (t - start) is closed-form) and the
        step costs no map, no per-vertex pass and no per-vertex work here; what it leaves
        is bit for bit what ``step`` would (which would find no vertex changed). The first
        step of every run is evaluated (the control or the engine may be new)."""
        from ..engine import as_engine

        engine = as_engine(engine)
        self._refine(engine, control)
        step_h = step_h or self.timeline.step_h
        if until_h < self.t - 1e-12:
            raise ParamError(f"the snowfall is at {self.t:g} h already; it cannot run back to {until_h:g} h")
        last = None  # what shaped f_p at the end of this run's last evaluated step
        while self.t < until_h - 1e-12:
            grid = (np.floor(self.t / step_h + self.GRID_EPS_H) + 1.0) * step_h
            dt = min(grid, until_h) - self.t
            shape = shape_key(*self.posed(self.t + dt))
            if shape != last:
                self._accumulate(engine, dt, control)
                last = shape
            # (else nothing that shapes the snow changed: only time goes on)
            self._melt(engine, dt)
            self.t += dt
            self.steps_taken += 1
            if progress is not None:
                progress(self.t)

    # --- saving -------------------------------------------------------------------------------
    def _fingerprint(self) -> np.ndarray:
        """What a saved state must match: each mesh's vertex count and name."""
        return np.array([f"{m.name}:{len(m.positions)}" for m in self.scene.meshes])

    def save(self, path) -> Path:
        """Write the state to an .npz (atomically): time, steps, per mesh the epochs, and
        what it was made with: the params (``SnowParams.to_dict``), a fingerprint of each
        mesh's geometry and the timeline's keys that shape the snow (``load`` checks them)."""
        from ..outputs import atomic_path, check_output

        path = check_output(path, {".npz"})
        arrays = {"version": np.array(STATE_VERSION), "t": np.array(self.t), "steps": np.array(self.steps_taken),
                  "meshes": self._fingerprint(), "geometry": geometry_prints(self.scene),
                  "timeline": np.array(json.dumps(timeline_state(self.timeline), sort_keys=True)),
                  "params": np.array(json.dumps(self.params.to_dict(), sort_keys=True))}
        arrays.update(surface_arrays(self.surface, self._rounds))
        for k in range(len(self.scene.meshes)):
            arrays[f"closed_{k}"], arrays[f"start_{k}"], arrays[f"fp_{k}"] = self.closed[k], self.start[k], self.fp[k]
            arrays[f"variation_{k}"] = self.variation[k]
            if self.limit[k] is not None:
                arrays[f"limit_{k}"] = self.limit[k]
        if self.melt is not None:
            arrays.update(self.melt.arrays())
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)
        return path

    @classmethod
    def load(cls, path, scene, timeline: Timeline, params=None) -> "Snowfall":
        """A snowfall resumed from ``save``, with the params it was saved with (``params``
        None) or with ``params``, which must equal them. The scene must have the meshes and
        geometry it was made on, and the timeline the same duration_h, rate_m_per_h,
        cover_h, step_h, moves, wind, snowfall, weather and melt (its camera may differ:
        state.TIMELINE_NOT_STATE). Any
        mismatch is an InputError naming the file and what differs. A state saved before
        these were kept (version 1) loads with a SnowcoverWarning: nothing can be checked,
        and its params are ``params`` or the defaults."""
        try:
            with np.load(path, allow_pickle=False) as npz:
                data = {name: npz[name] for name in npz.files}
            version = int(data["version"])
            if version not in READ_VERSIONS:
                raise InputError(path, f"a snowfall state of version {version}; this snowcover reads "
                                       f"versions {', '.join(map(str, READ_VERSIONS))}")
            fall = cls(scene, timeline, saved_params(path, data, scene, timeline, params))
            fall.t, fall.steps_taken = float(data["t"]), int(data["steps"])
            if fall.params.surface != "given" and (fall.steps_taken or "surface_faces_0" in data):
                fall.surface, fall._rounds = restore_surface(path, scene, fall.params, data)
                fall._refined = True
                fall._fresh_state()
            for k, mesh in enumerate(fall.surface.meshes):
                if len(data[f"closed_{k}"]) != len(mesh.positions):
                    raise InputError(path, f"was kept on another snow surface than mesh {mesh.name!r}'s here "
                                           f"({len(data[f'closed_{k}']):,} vertices there, {len(mesh.positions):,} here)")
                fall.closed[k] = data[f"closed_{k}"].astype(np.float64)
                fall.start[k] = data[f"start_{k}"].astype(np.float64)
                fall.fp[k] = data[f"fp_{k}"].astype(np.float64)
                fall.variation[k] = data[f"variation_{k}"].astype(np.float64)
                if f"limit_{k}" in data:
                    fall.limit[k] = data[f"limit_{k}"].astype(np.float64)
            if fall.melt is not None:
                fall.melt.restore(data)
        except FileNotFoundError:
            raise InputError(path, "file not found") from None
        except KeyError as e:
            raise InputError(path, f"not a snowfall state (no {e} array)") from e
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
            cause = "not an .npz numpy reads" if "pickle" in str(e) else e  # numpy's hint to unpickle misleads
            raise InputError(path, f"not a snowfall state: {cause}") from e
        return fall
