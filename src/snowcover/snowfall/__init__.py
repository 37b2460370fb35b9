"""Snow in time, no GL: a snowfall that builds up over a timeline and melts.

    fall.py      Snowfall: the per-vertex exposure-time, stepped against the engine's maps;
                 Pose and Instant, what the renderer draws at one moment
    timeline.py  Timeline: a TOML of moves, wind, keyed snowfall, weather and melt
    keys.py      keyed tracks, interpolated between keys and held outside them
    state.py     what a saved state must match (params, geometry, timeline)
    melt.py      the melt: Pellicciotti et al.'s enhanced temperature index, or degree-day
    weather.py   the air, the shortwave and the sun by its angles or by date and place
"""

from .fall import Instant, Pose, Snowfall
from .timeline import Timeline

__all__ = ["Snowfall", "Pose", "Instant", "Timeline"]
