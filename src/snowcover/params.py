"""SnowParams: every knob of the method, with its unit, range and the paper's default.

Each field's metadata carries ``unit``, ``range`` (inclusive bounds, None for open),
``paper`` (where in Ohlsson & Seipel 2004 it comes from) and ``help``. The dataclass is
frozen and validated on construction, so an object that exists is a valid one.
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from .errors import InputError, ParamError

#: Ring radius used when none is given, as a share of the scene's horizontal extent
#: (largest side of the occlusion map's footprint). Dimensionless.
AUTO_RING_RADIUS_FRACTION = 0.012
#: Snow depth where f_p = 1 when none is given, metres: a good winter's cover, whatever
#: the scene's size (turned into world units by the scene's unit, scene.Unit).
DEFAULT_SNOW_DEPTH_M = 0.25
#: World size of one tile of the base noise octave when none is given, as a share of
#: the scene's radius. Dimensionless.
AUTO_NOISE_TILE_FRACTION = 0.6


#: Where SnowParams() departs from the paper's own set-up (see SnowParams.paper).
PAPER_SETUP = {"ring_samples": 4, "cube_map_normalize": True, "shading": "forward",
               "vertex_snow": "readback", "rim": "fixed", "slide": "paper", "support": "paper",
               "exposure_noise_shape": "paper", "crease_deg": 180.0,
               "surface": "given"}
#: Snow-slide holding depth of a slope (Bernhardt & Schulz 2010, the SnowSlide model of
#: CHM: about 3.1 m at 30°, 1.1 m at 45°, 0.45 m at 60°, 0.15 m at 75°), fitted as
#: HOLD_AT_0_M · exp(-HOLD_PER_DEG · slope in degrees), metres (turned into world units by the scene's unit).
HOLD_AT_0_M, HOLD_PER_DEG = 23.3, 0.0673


#: rim = blocker: the ring's radius as a share of the cone's radius at the blocker's height.
#: A ring samples a circle, the cone a whole disc (of radius height × tan(fall spread));
#: three quarters of the way out, the ring's rim matched the rays' best (docs/truth.md).
RING_OF_CONE = 0.75
#: Cosines closer than this count as one (a fall-off band of 0°: a step at the limit).
MIN_SLIDE_BAND_COS = 1e-6


def slide_cosines(params) -> tuple[float, float]:
    """(cos of the limit angle, cos where the fade begins) of SnowParams.slide = repose."""
    limit = math.cos(math.radians(params.slide_limit_deg))
    start = math.cos(math.radians(max(params.slide_limit_deg - params.slide_falloff_deg, 0.0)))
    return limit, max(start, limit + MIN_SLIDE_BAND_COS)


def hold_depth(slope_deg):
    """The snow-slide holding depth of a slope of ``slope_deg`` degrees, metres: how deep
    snow can lie on it before it slides (HOLD_AT_0_M, HOLD_PER_DEG)."""
    import numpy as np

    return HOLD_AT_0_M * np.exp(-HOLD_PER_DEG * np.asarray(slope_deg, dtype=np.float64))


def read_toml(path) -> dict:
    """A TOML file as a dict; a missing, unreadable or invalid one is one InputError naming it."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(path, "file not found") from None
    except IsADirectoryError:
        raise InputError(path, "is a directory, not a TOML file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise InputError(path, f"not valid TOML: {e}") from e


#: How alike a misspelt key and a valid one must be to be offered as "did you mean"
#: (difflib's ratio, 0..1: 0.6 is its default; "ring_radious" vs "ring_radius" is 0.96).
DID_YOU_MEAN_CUTOFF = 0.6


def did_you_mean(name: str, known) -> str:
    """The hint for a misspelt ``name``: ' (did you mean ring_radius?)', the nearest of
    ``known`` (difflib.get_close_matches), or '' when none is near enough. For messages."""
    import difflib

    near = difflib.get_close_matches(str(name), sorted(str(k) for k in known), n=1, cutoff=DID_YOU_MEAN_CUTOFF)
    return f" (did you mean {near[0]}?)" if near else ""


def unknown_names(unknown, known) -> str:
    """The unknown keys, sorted and comma-separated, each followed by its nearest valid
    key where one is near: ``{"ring_radious", "x"}`` against the SnowParams fields ->
    "ring_radious (did you mean ring_radius?), x". For error messages."""
    return ", ".join(f"{name}{did_you_mean(name, known)}" for name in sorted(str(u) for u in unknown))


def _p(default, unit, lo=None, hi=None, paper="", help="", choices=None, reads=()):
    """A field: its default, unit, inclusive range, choices, where in the paper, help, and
    ``reads``: the cached GPU resources made from it (gl/resources.py derives their keys
    from this, so a field that changes what a resource holds remakes it)."""
    return field(
        default=default,
        metadata={"unit": unit, "range": (lo, hi), "paper": paper, "help": help, "choices": choices,
                  "reads": tuple(reads)},
    )


#: The cached resources a field may name in ``reads`` (gl/resources.py): the occlusion map,
#: the §6 packed ring, the noise volume, the normalisation cube map, method 1's per-vertex
#: snow, and the surface the snow is made on (the scene split at creases).
RESOURCES = ("sky", "ring", "noise", "cube", "vertex_snow", "surface")
#: RING: what the ring's samples are (the adaptive surface reads them too); VERTEX: method 1's snow.
RING, VERTEX = ("ring", "vertex_snow", "surface"), ("vertex_snow",)
#: Fields the adaptive snow surface's test reads besides the map and the ring (snow/adapt.py).
SHELTER = ("vertex_snow", "surface")


@functools.lru_cache(maxsize=None)
def _fields_read_by(cls, resource: str) -> tuple[str, ...]:
    if resource not in RESOURCES:
        raise ValueError(f"unknown resource {resource!r}; resources: {', '.join(RESOURCES)}")
    return tuple(f.name for f in fields(cls) if resource in f.metadata["reads"])


@dataclass(frozen=True)
class SnowParams:
    """All parameters of the snow.

    ``SnowParams()`` is the paper's method with the paper's values wherever it gives one,
    except four choices made by measurement of speed (docs/benchmarks.md), each one switch
    away: 9 samples (``ring_samples = 8``; the paper's fig. 4 shows 5), plain ``normalize()``
    (the paper used the cube map, §4.3), deferred shading (the paper shades forward) and
    method 1's per-vertex snow on the GPU (the paper reads the map back, §4.1.1); and four
    made by measurement against rays to the sky (docs/truth.md): a rim that follows the
    blocker (``rim``), snow that slides off steep faces (``slide``), depth no more than the
    support's width (``support``), and a noise that roughens the rim without moving it
    (``exposure_noise_shape``); and two for coarse meshes (docs/coarse-meshes.md): one snow
    value per side of a crease (``crease_deg``) and the surface refined where the snow
    changes across a face (``surface``). ``SnowParams.paper()`` gives the paper's own set-up.
    """

    # --- where snow comes from -------------------------------------------------------------
    direction: tuple = _p((0.0, -1.0, 0.0), "unit vector, world", paper="§4.1, §8 (wind tilt)",
                          help="direction the snow falls; straight down by default", reads=("sky",))
    # --- occlusion map and exposure f_e (§4.1) ---------------------------------------------
    map_size: int = _p(2048, "texels per side", 64, 8192, paper="§4.1",
                       help="resolution of the sky occlusion map", reads=("sky",))
    ring_samples: int = _p(8, "samples", 0, 32, paper="§4.1, fig. 4 (4: 5 samples in all)",
                           help="samples on the ring around the centre sample", reads=RING)
    ring_radius: float | None = _p(None, "world units", 0.0, 1e9, paper="§4.1",
                                   help="ring radius; sets the width of the soft rim "
                                        f"(None: {AUTO_RING_RADIUS_FRACTION:g} of the map's extent); "
                                        "with rim = blocker, the largest ring searched for blockers", reads=RING)
    rim: str = _p("blocker", "", choices=("blocker", "fixed"), paper="§4.1 (fixed)",
                  help="blocker: the ring grows with the height of what shelters the point (a "
                       "blocker search in the occlusion map, then a ring of that height × "
                       "tan(fall_spread_deg)), so snow reaches further under a high roof than a "
                       "low bench; fixed: the paper's ring of ring_radius everywhere", reads=RING)
    fall_spread_deg: float = _p(10.0, "degrees", 0.0, 45.0,
                                help="half-angle of the cone snow falls within round its direction "
                                     "(flakes drift): the rays of `snowcover validate`, and the "
                                     "blocker rim's growth with height", reads=RING)
    rim_receiver: str = _p("plane", "", choices=("plane", "ignored"),
                           help="rim = blocker: plane: the receiver's own plane stops the snow paths "
                                "under it (a face within fall_spread_deg of vertical sees part of the "
                                "cone, a wall half), and the ring and the blocker search leave out the "
                                "directions under it, so a curved flank is not its own blocker; "
                                "ignored: every sample counts and the cone is whole", reads=SHELTER)
    blocker_height: str = _p("lowest", "", choices=("lowest", "mean"),
                             help="rim = blocker: the height that sizes a point's ring: the lowest "
                                  "blocker the search finds above it (the first surface snow paths "
                                  "meet: a wheel's fender, not the van's roof), or the mean of those "
                                  "found (as soft shadows average theirs)", reads=SHELTER)
    exposure_noise: float = _p(0.5, "f_e units", 0.0, 1.0, paper="§4.1",
                               help="scale of f_e's noise (how it is added: exposure_noise_shape)", reads=VERTEX)
    exposure_noise_shape: str = _p("centred", "", choices=("centred", "paper"), paper="§4.1 (paper)",
                                   help="centred: the noise is exposure_noise × (2n − 1) × min(share, "
                                        "1 − share) round the exposure share, so it roughens the rim (as "
                                        "much as the paper's at its middle) without moving it, and leaves "
                                        "open ground and deep shelter as they are; paper: noise in [0, "
                                        "exposure_noise] added wherever the share is > 0, so a point that "
                                        "sees one ring sample in nine shows as snow", reads=VERTEX)
    depth_bias: float = _p(1.5, "occlusion-map texels of depth slope", 0.0, 64.0,
                           help="constant bias against acne, as the depth change over this many "
                                "texels of the receiver's slope, plus one depth step", reads=SHELTER)
    curvature_bias: float = _p(0.2, "world depth per world unit of ring radius", 0.0, 10.0,
                               help="extra bias for ring samples, so a surface that bends or "
                                    "kinks within the ring radius does not shade itself", reads=SHELTER)
    slope_bias: str = _p("derivatives", "", choices=("derivatives", "normal"), paper="§4.1",
                         help="how the receiver's depth slope under the ring is found: from "
                              "screen-space derivatives of the map coordinates (the paper's way, "
                              "exact per triangle), or from the interpolated normal (cheaper; "
                              "wrong where smooth normals round off hard edges)")
    # --- inclination f_inc (§3.1) ------------------------------------------------------------
    inclination_noise: float = _p(0.4, "f_inc units", 0.0, 1.0, paper="§3.1",
                                  help="largest noise n added to cos θ", reads=VERTEX)
    slide: str = _p("repose", "", choices=("repose", "paper"), paper="§3.1 (paper)",
                    help="repose: snow slides off steep faces: f_inc fades to 0 over the "
                         "slide_falloff_deg below slide_limit_deg, and the depth a slope holds is "
                         "capped by its angle (SnowSlide holding depths); paper: cos θ + n up to 90°", reads=SHELTER)
    slide_limit_deg: float = _p(80.0, "degrees", 45.0, 90.0,
                                help="faces steeper than this hold no snow (the SnowSlide holding "
                                     "depth is down to about 10 cm at 80°)", reads=SHELTER)
    slide_falloff_deg: float = _p(5.0, "degrees", 0.0, 45.0,
                                  help="the band below slide_limit_deg over which f_inc fades out, "
                                       "so no facet flickers", reads=SHELTER)
    # --- noise (§4.2) --------------------------------------------------------------------------
    seed: int = _p(0, "", 0, 2**32 - 1, paper="§4.2", help="seed of the random noise volume", reads=("noise", "vertex_snow"))
    noise_size: int = _p(64, "texels per side", 4, 256, paper="§4.2",
                         help="side of the 3D random texture", reads=("noise", "vertex_snow"))
    noise_octaves: int = _p(3, "octaves", 1, 8, paper="§4.2",
                            help="octaves summed, each double the frequency and half the amplitude", reads=VERTEX)
    noise_lookups: int = _p(1, "lookups", 1, 2, paper="§4.2, §3.2",
                            help="1: the paper's one noise vector per point, for f_inc, f_e and both "
                                 "normal distortions; 2: a second, offset lookup for f_e and the "
                                 "specular distortion (decorrelated; as many fetches again)", reads=VERTEX)
    noise_tile: float | None = _p(None, "world units", 1e-9, 1e12,
                                  help="world size of one tile of the base octave "
                                       f"(None: {AUTO_NOISE_TILE_FRACTION:g} of the scene radius)", reads=VERTEX)
    # --- thickness (§3.3, §4.1.1, §4.1.2) ----------------------------------------------------
    displacement: str = _p("method1", "", choices=("method1", "method2", "off"),
                           paper="§4.1.1, §4.1.2",
                           help="method1: per-vertex f_p from the occlusion map (see vertex_snow) "
                                "as an attribute; "
                                "method2: a second pass displaced by f_inc, blended by f_e; off", reads=VERTEX)
    vertex_snow: str = _p("gpu", "", choices=("gpu", "readback"), paper="§4.1.1",
                          help="method 1's per-vertex snow: computed by a vertex shader that reads "
                               "the map, or the paper's way: the map read back, the CPU finds "
                               "each vertex in it", reads=VERTEX)
    thickness: float | None = _p(None, "world units", 0.0, 1e9, paper="§3.3",
                                 help="snow depth where f_p = 1 "
                                      f"(None: {DEFAULT_SNOW_DEPTH_M:g} m in the scene's unit; where nothing "
                                           "says it, metres and at most 5 % of the scene's diagonal; a photo's: "
                                           "0.05 m)", reads=())
    crease_deg: float = _p(30.0, "degrees", 0.0, 180.0, paper="(180: the paper's, the mesh as given)",
                           help="where a vertex's faces meet at a sharper angle than this, each side "
                                "carries its own snow (inclination, support, depth, melt: a bare south "
                                "slope is not lifted by the north slope's snow at the ridge), and a "
                                "vertex whose file normal leans more than half this from its faces' "
                                "takes theirs for the snow (a box top's averaged corner); the file's "
                                "shading normals are kept; 180: the vertices and normals as given",
                           reads=SHELTER)
    surface: str = _p("adaptive", "", choices=("adaptive", "given"), paper="(given: the paper's)",
                      help="what every product made per vertex is made on (exports, LiDAR, method "
                           "1's displacement, thickness, a snowfall's state): adaptive splits the "
                           "faces where the snow changes across them (a shelter line over a big "
                           "floor triangle), down to four texels of the occlusion map; given: the "
                           "mesh as given (--max-edge refines it uniformly)", reads=SHELTER)
    support: str = _p("width", "", choices=("width", "paper"), paper="§6 (paper)",
                      help="width: snow is no deeper than the surface under it is wide, seen from "
                           "the sky (a twig carries a twig's worth, a roof its full depth); "
                           "paper: every part the same depth", reads=VERTEX)
    # --- snow shading (§3.2) -----------------------------------------------------------------
    diffuse_distortion: float = _p(0.4, "", 0.0, 4.0, paper="§3.2 (α = 0.4)",
                                   help="α for the diffuse normal N + α n − dE")
    specular_distortion: float = _p(0.8, "", 0.0, 4.0, paper="§3.2 (α = 0.8)",
                                    help="α for the specular normal (the same noise vector, or "
                                         "the second lookup's with noise_lookups = 2)")
    exposure_gradient: float = _p(6.0, "normal units per (f_e per pixel)", 0.0, 100.0,
                                  paper="§3.2 (dE)",
                                  help="scale of dE, the screen-space derivative of f_e")
    snow_color: tuple = _p((0.92, 0.92, 1.0), "linear RGB", 0.0, 1.0, paper="§3.2",
                           help="snow albedo: white with blue slightly raised")
    snow_specular: float = _p(0.35, "", 0.0, 1.0, help="Phong specular strength of snow")
    snow_shininess: float = _p(48.0, "Phong exponent", 1.0, 1024.0, help="glitter sharpness")
    # --- light (Phong, §3.2) -------------------------------------------------------------------
    light_direction: tuple = _p((-0.45, 0.8, 0.4), "vector towards the light, world",
                                help="direction towards the sun")
    light_color: tuple = _p((1.0, 0.97, 0.92), "linear RGB", 0.0, 16.0, help="sun colour")
    ambient: tuple = _p((0.32, 0.36, 0.42), "linear RGB", 0.0, 16.0,
                        help="sky light from above (halved on faces pointing down)")
    background: tuple = _p((0.62, 0.70, 0.80), "linear RGB", 0.0, 1.0, help="background colour")
    # --- control map (§8) ----------------------------------------------------------------------
    # (the map itself is data and is handed to the renderer; see Renderer.render)
    # --- performance tricks (§4.3, §6) -----------------------------------------------------
    cube_map_normalize: bool = _p(False, "", paper="§4.3",
                                  help="normalise through a lookup cube map instead of normalize()", reads=("cube",))
    cube_map_size: int = _p(64, "texels per side", 8, 1024, paper="§4.3 (64 or 128)",
                            help="face size of the normalisation cube map", reads=("cube",))
    packed_ring: bool = _p(False, "", paper="§6",
                           help="fetch four ring samples at once from an RGBA texture made with "
                                "the occlusion map", reads=("ring", "vertex_snow"))  # (how they are fetched)
    shading: str = _p("deferred", "", choices=("deferred", "forward"), paper="§5 (forward)",
                      help="deferred: a geometry pass stores position, normal, slope and albedo, "
                           "then one full-screen pass shades each pixel once; forward: the "
                           "paper's single pass, every fragment shaded as it is drawn (method 2 "
                           "and the plain floor are always forward)")

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            lo, hi = f.metadata["range"]
            choices = f.metadata["choices"]
            if choices is not None:
                if value not in choices:
                    raise ParamError(f"{f.name} must be one of {', '.join(choices)}, not {value!r}")
                continue
            if isinstance(f.default, bool):
                if not isinstance(value, bool):
                    raise ParamError(f"{f.name} must be true or false, not {value!r}")
                continue
            if isinstance(f.default, tuple):
                try:
                    vec = tuple(float(v) for v in value)
                except (TypeError, ValueError):
                    raise ParamError(f"{f.name} must be {len(f.default)} numbers, not {value!r}") from None
                if len(vec) != len(f.default):
                    raise ParamError(f"{f.name} must be {len(f.default)} numbers, not {value!r}")
                object.__setattr__(self, f.name, vec)
                items = vec
            elif value is None and f.default is None:
                continue
            else:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ParamError(f"{f.name} must be a number, not {value!r}")
                if isinstance(f.default, int) and not isinstance(f.default, bool):
                    if int(value) != value:
                        raise ParamError(f"{f.name} must be a whole number, not {value!r}")
                    object.__setattr__(self, f.name, int(value))
                else:
                    object.__setattr__(self, f.name, float(value))
                items = (value,)
            for v in items:
                if not math.isfinite(v):
                    raise ParamError(f"{f.name} must be finite, not {value!r}")
                if (lo is not None and v < lo) or (hi is not None and v > hi):
                    raise ParamError(f"{f.name} = {value!r} is out of range "
                                     f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"
                                     f"{' ' + f.metadata['unit'] if f.metadata['unit'] else ''}")
        for name in ("direction", "light_direction"):
            v = getattr(self, name)
            n = math.sqrt(sum(c * c for c in v))
            if n < 1e-9:
                raise ParamError(f"{name} must not be the zero vector")
            object.__setattr__(self, name, tuple(c / n for c in v))
        if self.direction[1] >= 0.0:
            raise ParamError(f"direction {self.direction} must point downwards (negative y)")

    # --- construction helpers -------------------------------------------------------------------
    @classmethod
    def paper(cls, **changes) -> "SnowParams":
        """The paper's own set-up, to compare with the defaults: the ring of fig. 4 (4
        samples around the centre), cube-map normalisation (§4.3), the single forward
        pass (§5), and method 1's per-vertex snow read back from the map (§4.1.1).
        ``changes`` are applied on top (validated)."""
        return cls().replace(**{**PAPER_SETUP, **changes})

    def replace(self, **changes) -> "SnowParams":
        """A copy with some fields changed (validated)."""
        known = {f.name for f in fields(self)}
        unknown = set(changes) - known
        if unknown:
            raise ParamError(f"unknown parameter(s): {unknown_names(unknown, known)}")
        return replace(self, **changes)

    @classmethod
    def from_toml(cls, path, base: "SnowParams | None" = None) -> "SnowParams":
        """Read parameters from a TOML file: top-level keys named as the fields
        (optionally inside a ``[snow]`` table), applied over ``base`` (default
        ``SnowParams()``). Unknown keys are an error."""
        path = Path(path)
        data = read_toml(path)
        if set(data) == {"snow"} and isinstance(data["snow"], dict):
            data = data["snow"]
        try:
            return (base or cls()).replace(**data)
        except ParamError as e:
            raise InputError(path, str(e)) from None

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def fields_read_by(cls, resource: str) -> tuple[str, ...]:
        """The names of the fields whose metadata says ``resource`` is made from them."""
        return _fields_read_by(cls, resource)

    def read_by(self, resource: str) -> tuple:
        """The values of the fields ``resource`` is made from (part of its cache key),
        kept on the object (it is frozen) after the first ask."""
        kept = self.__dict__.setdefault("_read_by", {})
        values = kept.get(resource)
        if values is None:
            values = kept[resource] = tuple(getattr(self, name) for name in self.fields_read_by(resource))
        return values

    @classmethod
    def describe(cls) -> list[dict]:
        """One dict per field: name, default, unit, range, paper, help (for docs and panels)."""
        return [{"name": f.name, "default": f.default, **f.metadata} for f in fields(cls)]
