"""The weather of a timeline: air temperature, shortwave radiation and the sun, keyed in time.

A ``[[weather]]`` track is keyed like the others (linear between keys, held outside them):

    [[weather]]
    keys = [{t_h = 0.0, air_c = -2.0, shortwave_w_m2 = 0.0, sun_azimuth_deg = 180, sun_elevation_deg = 20},
            {t_h = 6.0, air_c = 3.0, shortwave_w_m2 = 600, sun_azimuth_deg = 200, sun_elevation_deg = 35}]

or, instead of the sun's two angles, where and when it stands (the keys' clock and place are
interpolated, and the sun computed at each instant, so it follows its true path between keys):

    keys = [{t_h = 0.0, date = 2026-02-01, time = 07:00:00, latitude_deg = 46.8, longitude_deg = 9.8},
            {t_h = 10.0, date = 2026-02-01, time = 17:00:00}]

Azimuth is degrees clockwise from north, elevation degrees above the horizon. snowcover's
world is y up with north −z and east +x (a z-up file read with ``--up z`` has north +y and
east +x, which its turn to y up makes −z and +x). ``time`` is local mean solar time at the
key's longitude unless ``utc_offset_h`` gives the clock's offset from UTC. The sun's place
from a date is the NOAA solar calculator's (Meeus' formulas, refraction included), as the
``astral`` package computes it. No GL here.
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParamError
from .keys import Track, number, read_track

#: The fields a weather key may hold besides t_h (each one number).
WEATHER_FIELDS = {"air_c": 1, "shortwave_w_m2": 1, "sun_azimuth_deg": 1, "sun_elevation_deg": 1}
#: Ranges of those fields: air °C (colder than any air on Earth, hotter than any), global
#: radiation W/m² (up to the solar constant), the sun's angles in degrees.
WEATHER_RANGES = {"air_c": (-100.0, 60.0), "shortwave_w_m2": (0.0, 1361.0),
                  "sun_azimuth_deg": (-720.0, 720.0), "sun_elevation_deg": (-90.0, 90.0)}
#: The fields a key gives to place the sun by date instead (date and time are TOML values or
#: ISO strings; the rest numbers).
PLACE_FIELDS = ("date", "time", "latitude_deg", "longitude_deg", "utc_offset_h")
#: Without a key that gives them: air 0 °C, no shortwave, the sun at the south at 30°.
DEFAULT_AIR_C, DEFAULT_SHORTWAVE_W_M2 = 0.0, 0.0
DEFAULT_SUN_AZIMUTH_DEG, DEFAULT_SUN_ELEVATION_DEG = 180.0, 30.0
#: Hours from which a key's clock is counted (its UTC instant as a number that interpolates).
CLOCK_EPOCH = dt.datetime(2000, 1, 1, tzinfo=dt.timezone.utc)
#: Degrees of longitude per hour of local mean solar time.
DEG_PER_SOLAR_HOUR = 15.0


@dataclass(frozen=True)
class WeatherNow:
    """The weather at one instant: air_c °C; shortwave_w_m2 the global radiation on a
    horizontal surface, W/m²; sun (3,) float64 unit vector towards the sun, world axes;
    azimuth_deg (clockwise from north) and elevation_deg (above the horizon) of the sun."""

    air_c: float
    shortwave_w_m2: float
    sun: np.ndarray
    azimuth_deg: float
    elevation_deg: float

    @property
    def sun_up(self) -> bool:
        return self.elevation_deg > 0.0


def sun_vector(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """(3,) float64 unit vector towards a sun at these angles in snowcover's world (y up,
    north −z, east +x)."""
    a, e = math.radians(azimuth_deg), math.radians(elevation_deg)
    return np.array([math.cos(e) * math.sin(a), math.sin(e), -math.cos(e) * math.cos(a)])


def solar_position(when: dt.datetime, latitude_deg: float, longitude_deg: float) -> tuple[float, float]:
    """(azimuth, elevation) of the sun in degrees at the aware datetime ``when`` seen from
    the latitude and longitude (degrees, north and east positive): astral's NOAA formulas."""
    from astral import Observer
    from astral.sun import azimuth, elevation

    place = Observer(latitude=latitude_deg, longitude=longitude_deg)
    return float(azimuth(place, when)), float(elevation(place, when))


@dataclass(frozen=True)
class Weather:
    """A validated [[weather]] track (see the module's docstring): ``track`` holds the
    numeric fields, with a key's date and time as ``clock_h`` (hours after CLOCK_EPOCH, UTC)
    and its place as ``latitude_deg`` and ``longitude_deg`` where keys give them."""

    track: Track

    @property
    def by_date(self) -> bool:
        """Whether the sun is placed by date and latitude (else by its two angles)."""
        return "clock_h" in self.track.values

    def at(self, t: float) -> WeatherNow:
        """The weather at ``t`` hours of the timeline."""
        tr = self.track
        air = tr.at(t, "air_c", DEFAULT_AIR_C)
        shortwave = tr.at(t, "shortwave_w_m2", DEFAULT_SHORTWAVE_W_M2)
        if self.by_date:
            when = CLOCK_EPOCH + dt.timedelta(hours=tr.at(t, "clock_h", 0.0))
            az, el = solar_position(when, tr.at(t, "latitude_deg", 0.0), tr.at(t, "longitude_deg", 0.0))
        else:
            az = tr.at(t, "sun_azimuth_deg", DEFAULT_SUN_AZIMUTH_DEG)
            el = tr.at(t, "sun_elevation_deg", DEFAULT_SUN_ELEVATION_DEG)
        return WeatherNow(float(air), float(shortwave), sun_vector(az, el), float(az), float(el))

    @classmethod
    def read(cls, table: dict) -> "Weather":
        """A [[weather]] table; ParamError naming the key and field that is wrong."""
        keys = table.get("keys") if isinstance(table, dict) else None
        if isinstance(keys, list) and any(isinstance(k, dict) and any(f in k for f in PLACE_FIELDS) for k in keys):
            table = {**table, "keys": [_placed(k, j) for j, k in enumerate(keys)]}
            fields = {"air_c": 1, "shortwave_w_m2": 1, "clock_h": 1, "latitude_deg": 1, "longitude_deg": 1}
            ranges = {**WEATHER_RANGES, "latitude_deg": (-90.0, 90.0), "longitude_deg": (-180.0, 180.0),
                      "clock_h": (-1e7, 1e7)}
        else:
            fields, ranges = WEATHER_FIELDS, WEATHER_RANGES
        track = read_track(table, "weather", fields, ranges=ranges)
        if "clock_h" in track.values and "latitude_deg" not in track.values:
            raise ParamError("weather: a sun placed by date needs latitude_deg in a key")
        return cls(track)


def _placed(key, j: int) -> dict:
    """A key that places the sun by date, its date, time and offset turned into clock_h."""
    if not isinstance(key, dict):
        return key
    angles = [f for f in ("sun_azimuth_deg", "sun_elevation_deg") if f in key]
    if angles:
        raise ParamError(f"weather: key {j}: give the sun by its angles or by date, time and latitude, "
                         f"not {angles[0]} with a date in the same track")
    key = dict(key)
    date, time = key.pop("date", None), key.pop("time", None)
    offset = key.pop("utc_offset_h", None)
    if (date is None) != (time is None):
        raise ParamError(f"weather: key {j}: give date and time together")
    if date is not None:
        day, clock = _date(date, j), _time(time, j)
        longitude = key.get("longitude_deg", 0.0)
        longitude = number(longitude, f"weather: key {j} longitude_deg", -180.0, 180.0)
        hours = (longitude / DEG_PER_SOLAR_HOUR if offset is None
                 else number(offset, f"weather: key {j} utc_offset_h", -14.0, 14.0))
        local = dt.datetime.combine(day, clock, tzinfo=dt.timezone.utc)
        key["clock_h"] = ((local - CLOCK_EPOCH).total_seconds() / 3600.0) - hours
    elif offset is not None:
        raise ParamError(f"weather: key {j}: utc_offset_h needs a date and time")
    return key


def _date(v, j: int) -> dt.date:
    if isinstance(v, dt.datetime):
        return v.date()
    if isinstance(v, dt.date):
        return v
    try:
        return dt.date.fromisoformat(str(v))
    except ValueError:
        raise ParamError(f"weather: key {j}: date must be a date such as 2026-02-01, not {v!r}") from None


def _time(v, j: int) -> dt.time:
    if isinstance(v, dt.time):
        return v.replace(tzinfo=None)
    try:
        return dt.time.fromisoformat(str(v)).replace(tzinfo=None)
    except ValueError:
        raise ParamError(f"weather: key {j}: time must be a time of day such as 07:30:00, not {v!r}") from None


#: The weather of a timeline without a [[weather]] track: every field at its default.
CALM = Weather.read({"keys": [{"t_h": 0.0}]})
