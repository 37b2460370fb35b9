"""Snow that melts: a timeline's [melt] table, the melt rate, and the melted snow per vertex.

The melt rate is a temperature-index model, in millimetres of water equivalent (w.e.) an hour:

    etim (Pellicciotti et al. 2005, J. Glaciol. 51(175), the enhanced temperature index):
        M = TF · T + SRF · (1 − α) · G      when T > TT, else 0
    degree_day:
        M = TF · T                          when T > TT, else 0

T the air temperature (°C), G the shortwave radiation the surface receives (W/m²), α the
snow's albedo, TT the threshold. A surface of normal n gets G = G_h · max(0, n·s) / sin(e)
where the sun (towards s, at elevation e) reaches it (the sun map), and nothing where it
does not: G_h, the weather's global radiation on level ground, is taken as all direct.
1 mm w.e. is 1 kg/m², so a snow of density ρ (kg/m³) loses M / ρ metres of depth an hour.

Each vertex keeps ``lost`` (depth taken away, world units: metres over the scene's unit) and ``melted`` (mm
w.e.), so its depth is D = r A − lost (fall.py), never below zero: a step melts at
most the snow there is. Where a vertex's room (its slope's holding depth, its support's
width) is less than r A, the snow beyond it had slid off already and is counted lost when
melt first acts there, so coverage follows the depth that lies: c = clamp(D / (r τ)).
No GL: the engine is handed in first for the sun map (``Engine.sun_visibility``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from ..errors import ParamError
from ..params import unknown_names
from .keys import number

MELT_MODELS = ("etim", "degree_day")
#: Pellicciotti et al. 2005's calibration (Haut Glacier d'Arolla): temperature factor, mm
#: w.e. per hour per °C; shortwave radiation factor, mm w.e. per hour per W/m²; threshold, °C.
ETIM_TF_MM_PER_H_C, ETIM_SRF_MM_M2_PER_H_W, ETIM_THRESHOLD_C = 0.05, 0.0094, 1.0
#: A degree-day factor for deep snowpacks (3-5 mm w.e. per °C per day; the middle), per hour.
DEGREE_DAY_TF_MM_PER_H_C = 4.0 / 24.0
#: Albedo of fresh snow; density of new snow, kg/m³.
FRESH_ALBEDO, NEW_SNOW_DENSITY_KG_M3 = 0.8, 150.0
#: The sun's disc is 0.53° across, so a shadow's edge is a penumbra as wide as the shadow
#: moves when the sun moves that much: the sun map is drawn again when the sun has moved its
#: own width since it was drawn (held, the edge stays within one penumbra's width), degrees.
SUN_REDRAW_DEG = 0.53
#: Texels per side of the sun map. Half the occlusion map's default: the sun is looked up
#: per vertex, so texels finer than the vertices buy nothing, and on llvmpipe a 2048² map
#: costs two and a half times a 1024² one (docs/melt.md).
SUN_MAP_SIZE = 1024
#: The most a surface square to the sun can receive: the solar constant, W/m² (bounds G_h /
#: sin e for a sun low over the horizon).
SOLAR_CONSTANT_W_M2 = 1361.0
#: Millimetres of water equivalent in a metre of snow depth per kg/m³ of density (1 mm
#: w.e. = 1 kg/m²).
MM_WE_PER_M_PER_KG_M3 = 1.0


@dataclass(frozen=True)
class MeltParams:
    """A [melt] table (see the module's docstring for the model); every field in its unit."""

    model: str = "etim"
    tf_mm_per_h_c: float = ETIM_TF_MM_PER_H_C
    srf_mm_m2_per_h_w: float = ETIM_SRF_MM_M2_PER_H_W
    threshold_c: float = ETIM_THRESHOLD_C
    albedo: float = FRESH_ALBEDO
    density_kg_m3: float = NEW_SNOW_DENSITY_KG_M3
    sun_redraw_deg: float = SUN_REDRAW_DEG
    sun_map_size: int = SUN_MAP_SIZE

    #: Each number field's range.
    RANGES = {"tf_mm_per_h_c": (0.0, 100.0), "srf_mm_m2_per_h_w": (0.0, 1.0), "threshold_c": (-50.0, 50.0),
              "albedo": (0.0, 1.0), "density_kg_m3": (1.0, 1000.0), "sun_redraw_deg": (0.0, 90.0)}

    @classmethod
    def read(cls, table) -> "MeltParams":
        """A [melt] table; a degree_day model's temperature factor defaults to
        DEGREE_DAY_TF_MM_PER_H_C. ParamError naming the field that is wrong."""
        if not isinstance(table, dict):
            raise ParamError("melt must be a [melt] table")
        names = {f.name for f in fields(cls)}
        unknown = set(table) - names
        if unknown:
            raise ParamError(f"melt: unknown key(s) {unknown_names(unknown, names)}; it takes "
                             f"{', '.join(f.name for f in fields(cls))}")
        model = table.get("model", "etim")
        if model not in MELT_MODELS:
            raise ParamError(f"melt: model must be one of {', '.join(MELT_MODELS)}, not {model!r}")
        if model == "degree_day" and "srf_mm_m2_per_h_w" in table:
            raise ParamError("melt: srf_mm_m2_per_h_w is the etim model's; a degree_day melt has no sun term")
        values = {"model": model}
        if model == "degree_day":
            values.update(tf_mm_per_h_c=DEGREE_DAY_TF_MM_PER_H_C, srf_mm_m2_per_h_w=0.0)
        for name, (lo, hi) in cls.RANGES.items():
            if name in table:
                values[name] = number(table[name], f"melt: {name}", lo, hi)
        if "sun_map_size" in table:
            size = table["sun_map_size"]
            if isinstance(size, bool) or not isinstance(size, int) or not 64 <= size <= 8192:
                raise ParamError(f"melt: sun_map_size must be a whole number of texels in [64, 8192], not {size!r}")
            values["sun_map_size"] = size
        return cls(**values)

    def to_dict(self) -> dict:
        return asdict(self)

    def rate(self, air_c: float, radiation_w_m2) -> np.ndarray:
        """(n,) float64 melt M, mm w.e. per hour: radiation_w_m2 (n,) what each surface
        receives (ignored by degree_day); zeros at or below the threshold."""
        g = np.asarray(radiation_w_m2, dtype=np.float64)
        if not air_c > self.threshold_c:
            return np.zeros(g.shape)
        m = self.tf_mm_per_h_c * air_c
        if self.model == "etim":
            m = m + self.srf_mm_m2_per_h_w * (1.0 - self.albedo) * g
        return np.maximum(m, 0.0) * np.ones(g.shape)

    def depth_m(self, melt_mm_we) -> np.ndarray:
        """Snow depth, metres, of ``melt_mm_we`` mm of water equivalent at this density."""
        return np.asarray(melt_mm_we, dtype=np.float64) / (self.density_kg_m3 * MM_WE_PER_M_PER_KG_M3)


def radiation(normals: np.ndarray, weather, visible: np.ndarray) -> np.ndarray:
    """(n,) float64 shortwave on each surface, W/m²: G_h · max(0, n·s) / sin(e) (at most the
    solar constant times max(0, n·s)) times its sun visibility ``visible`` (n,) in [0, 1];
    0 everywhere with the sun at or below the horizon. normals (n, 3) unit, world axes;
    ``weather``: weather.WeatherNow."""
    if not weather.sun_up or weather.shortwave_w_m2 <= 0.0:
        return np.zeros(len(normals))
    beam = min(weather.shortwave_w_m2 / math.sin(math.radians(weather.elevation_deg)), SOLAR_CONSTANT_W_M2)
    return beam * np.maximum(np.asarray(normals, np.float64) @ weather.sun, 0.0) * visible


def world_normals(mesh, model) -> np.ndarray:
    """(n, 3) float64 unit vertex normals of ``mesh`` in its pose ``model`` ((4, 4) or None)."""
    n = mesh.normals_for_snow.astype(np.float64)
    if model is not None:
        n = n @ np.asarray(model, dtype=np.float64)[:3, :3].T
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)


class MeltState:
    """What melted at every vertex of a snowfall's scene (per mesh, (n,) float64 each):
    ``lost`` depth, world units (metres); ``melted`` mm w.e.; ``sun`` the sun visibility in
    [0, 1] at the last step; ``sun_drawn`` (3,) the sun direction the sun map was last
    drawn for (None before), held until the sun has moved sun_redraw_deg from it."""

    ARRAYS = ("lost", "melted", "sun")

    def __init__(self, params: MeltParams, sizes: list):
        self.params = params
        self.lost = [np.zeros(k) for k in sizes]
        self.melted = [np.zeros(k) for k in sizes]
        self.sun = [np.zeros(k) for k in sizes]
        self.sun_drawn = None
        self._still_normals = {}  # per mesh index: world_normals of a mesh where the file put it

    def _normals(self, k: int, mesh, model) -> np.ndarray:
        """world_normals of mesh ``k``, kept for a mesh that stays (the same every step)."""
        if model is not None:
            return world_normals(mesh, model)
        if k not in self._still_normals:
            self._still_normals[k] = world_normals(mesh, None)
        return self._still_normals[k]

    def _drawn_sun(self, sun: np.ndarray) -> np.ndarray:
        """The direction to draw the sun map for: the last one while the sun stays within
        sun_redraw_deg of it."""
        if self.sun_drawn is not None:
            cos = float(np.clip(np.dot(self.sun_drawn, sun), -1.0, 1.0))
            if math.degrees(math.acos(cos)) <= self.params.sun_redraw_deg:
                return self.sun_drawn
        self.sun_drawn = np.asarray(sun, dtype=np.float64).copy()
        return self.sun_drawn

    def step(self, engine, scene, snow_params, pose, weather, dt: float, depth: list, limit: list,
             surface=None) -> None:
        """Melt dt hours in the weather at the step's end (``weather``: weather.WeatherNow;
        ``engine``: engine.Engine),
        the meshes where ``pose`` puts them. depth: per mesh (n,) r A, the snow that fell
        (world units); limit: per mesh (n,) room for it, or None (unlimited); all per vertex
        of ``surface`` (the snowfall's snow surface; None: the engine's for ``snow_params``)."""
        from ..engine import as_engine

        engine = as_engine(engine)
        surface = surface or engine.snow_surface(scene, snow_params, pose=pose)  # (the vertices of the state)
        transforms = pose.transforms if pose is not None else [None] * len(scene.meshes)
        if weather.sun_up:
            drawn = self._drawn_sun(weather.sun)
            lit = snow_params.replace(map_size=self.params.sun_map_size)
            self.sun = [np.asarray(v, dtype=np.float64)
                        for v in engine.sun_visibility(scene, lit, pose, tuple(drawn), surface)]
        else:
            self.sun = [np.zeros(len(m.positions)) for m in surface.meshes]
        if not weather.air_c > self.params.threshold_c:
            return
        for k, (mesh, model) in enumerate(zip(surface.meshes, transforms)):
            g = radiation(self._normals(k, mesh, model), weather, self.sun[k]) if self.params.model == "etim" else 0.0
            loss = self.params.depth_m(self.params.rate(weather.air_c, g * np.ones(len(mesh.positions)))) * dt
            loss = loss / scene.unit.metres  # (metres of snow, in the scene's world units)
            fallen = np.asarray(depth[k], dtype=np.float64)
            room = np.inf if limit[k] is None else limit[k]
            lies = np.maximum(np.minimum(fallen - self.lost[k], room), 0.0)
            taken = np.minimum(loss, lies)
            acted = taken > 0.0
            if limit[k] is not None and acted.any():  # what had slid off is gone where melt acts
                self.lost[k][acted] = np.maximum(self.lost[k][acted], fallen[acted] - limit[k][acted])
            self.lost[k] += taken
            self.melted[k] += taken * self.params.density_kg_m3 * MM_WE_PER_M_PER_KG_M3

    # --- saving -----------------------------------------------------------------------------
    def arrays(self) -> dict:
        """The state as named arrays for a snowfall's .npz."""
        out = {f"melt_{name}_{k}": a for name in self.ARRAYS for k, a in enumerate(getattr(self, name))}
        if self.sun_drawn is not None:
            out["melt_sun_drawn"] = self.sun_drawn
        return out

    def restore(self, data: dict) -> None:
        """Take the arrays ``arrays`` wrote (KeyError for one that is missing)."""
        for name in self.ARRAYS:
            setattr(self, name, [data[f"melt_{name}_{k}"].astype(np.float64) for k in range(len(self.lost))])
        drawn = data.get("melt_sun_drawn")
        self.sun_drawn = None if drawn is None else drawn.astype(np.float64)
