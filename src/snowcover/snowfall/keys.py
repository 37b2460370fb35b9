"""Keyed tracks: a quantity given at some instants, linear between them and held outside.

The timeline's tracks ([[move]], [[wind]], [[camera]], [[snowfall]]) and the weather's are
read here from their TOML tables; each key has a t_h and the fields its track allows. No GL.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParamError
from ..params import unknown_names

#: Longest duration, hours (a century of snow): no key lies later.
MAX_DURATION_H = 876_000.0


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


def number(v, name, lo, hi, open_low=False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ParamError(f"{name} must be a finite number, not {v!r}")
    if v < lo or (open_low and v <= lo) or v > hi:
        raise ParamError(f"{name} = {v!r} is out of range {'(' if open_low else '['}{lo:g}, {hi:g}]")
    return float(v)


def tables(v, name) -> list:
    if isinstance(v, dict):
        return [v]
    if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
        raise ParamError(f"{name} must be [[{name}]] tables")
    return v


def read_track(table: dict, where: str, allowed: dict, extra=(), ranges: dict | None = None) -> Track:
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
        t = number(key["t_h"], f"{where}: key {j} t_h", 0.0, MAX_DURATION_H)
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
            values[name].append([number(x, f"{where}: key {j} {name}", lo, hi) for x in v])
    return Track(tuple(times), {k: tuple(map(tuple, v)) for k, v in values.items()
                                if any(not math.isnan(x[0]) for x in v)})
