"""The data-set spec: a TOML file naming scenes, cameras and snow, validated before any work.

Every sample is drawn from the spec and its index alone (``Spec.draw``): its random
generator is seeded with (spec seed, index), so any sample can be made again by itself,
on any machine, in any order, and gives the same bytes. No GL here.

    out = "winter_set"               # folder, relative to the spec file
    seed = 7
    size = [640, 480]
    count = 500
    scenes = ["scenes/*.glb", "street.obj"]
    unit = "cm"                      # the OBJ/PLY/STL scenes' unit (default: glTF's metres)
    [camera]                         # ranges [lo, hi] drawn uniformly, or single values
    azimuth = [0, 360]
    elevation = [10, 45]
    fov = [40, 60]
    [snow]                           # any SnowParams field: a value, or [lo, hi]
    ring_radius = [0.05, 0.2]
    direction_tilt_deg = [0, 20]     # wind tilt in [lo, hi], towards a uniform azimuth
    [[photos]]                       # RGB-D photographs too, or instead (dataset/photos.py)
    image = "street.png"             # (and depth = "street_depth.png", fov = 60)

Samples take the scenes, then the photos, in turn. A photo keeps its own camera and size.
"""

from __future__ import annotations

import glob
import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..camera import DEFAULT_AZIMUTH_DEG, DEFAULT_ELEVATION_DEG, DEFAULT_FOV_DEG, FOV_RANGE_DEG, ORBIT_KEY_RANGES
from ..builtin import DEMO_SCENE_NAME, is_demo_name
from ..errors import InputError, ParamError
from ..formats import SUPPORTED
from ..params import SnowParams, did_you_mean, read_toml, unknown_names
from ..scene import Unit
from .layout import output_keys, output_record

#: Coverage (f_p) at or above which a pixel is in the binary snow mask.
DEFAULT_MASK_THRESHOLD = 0.5
#: Largest image side and sample count a spec may ask for.
MAX_SIDE_PX = 16384
MAX_COUNT = 10_000_000
#: Camera keys and their (lo, hi) bounds; distance is in world units (None: framed).
CAMERA_KEYS = ORBIT_KEY_RANGES
CAMERA_DEFAULTS = {"azimuth": DEFAULT_AZIMUTH_DEG, "elevation": DEFAULT_ELEVATION_DEG, "fov": DEFAULT_FOV_DEG,
                   "distance": None}
#: The wind tilt key of [snow]: degrees from straight down, drawn with a uniform azimuth.
TILT_KEY = "direction_tilt_deg"
MAX_TILT_DEG = 80.0
TOP_KEYS = {"out", "seed", "size", "count", "scenes", "up", "unit", "mask_threshold", "camera", "snow", "poses",
            "photos", "lidar", "layers", "png_compress_level"}


@dataclass(frozen=True)
class Draw:
    """One sample, fully decided: everything ``sample.make`` needs, and nothing random left.

    index: the sample's number; scene: the scene file; camera: azimuth/elevation/fov (deg)
    and distance (world units or None) of an orbit, or ``pose``: a (4, 4) camera-to-world
    matrix (OpenGL axes: x right, y up, looking down -z) with ``fov``; params: the snow.
    A photo's sample: ``photo`` its PhotoSource, ``scene`` its image (the camera unused)."""

    index: int
    scene: str
    params: SnowParams
    azimuth: float = DEFAULT_AZIMUTH_DEG
    elevation: float = DEFAULT_ELEVATION_DEG
    fov: float = DEFAULT_FOV_DEG
    distance: float | None = None
    pose: tuple | None = None
    photo: object | None = None


@dataclass(frozen=True)
class Spec:
    """A validated data-set spec (``Spec.read``). Paths are absolute."""

    path: str
    out: str
    seed: int
    size: tuple
    count: int
    scenes: tuple
    up: str = "y"
    mask_threshold: float = DEFAULT_MASK_THRESHOLD
    camera: dict = field(default_factory=dict)   # key -> ("value", v) or ("range", lo, hi)
    snow: dict = field(default_factory=dict)     # field -> ("value", v), ("range", lo, hi) or ("choice", options)
    poses: tuple | None = None                   # ((4, 4) nested tuples, fov) per sample
    photos: tuple = ()                           # photo.source.PhotoSource per photo
    lidar: object = None                         # dataset.lidar.LidarSpec, or None
    layers: tuple | None = None                  # the sample files written (layout.LAYERS; None: all)
    png_compress_level: int | None = None        # zlib level 0-9 (None: layout.PNG_COMPRESS_LEVEL)
    unit: str | None = None                      # the scene files' length unit (formats.load; None: theirs)

    @property
    def sources(self) -> tuple:
        """What samples are drawn from, in turn: the scene files, then the photos' images."""
        return self.scenes + tuple(p.image for p in self.photos)

    # --- reading -----------------------------------------------------------------------------
    @classmethod
    def read(cls, path, out: str | None = None) -> "Spec":
        """Read and check a spec file; every mistake is one InputError naming the file and the
        key. ``out`` replaces the spec's output folder."""
        path = Path(path)
        data = read_toml(path)
        try:
            return cls._parse(path.resolve(), data, out)
        except ParamError as e:
            raise InputError(path, str(e)) from e

    @classmethod
    def _parse(cls, path: Path, data: dict, out) -> "Spec":
        unknown = set(data) - TOP_KEYS
        if unknown:
            raise ParamError(f"unknown key(s) {unknown_names(unknown, TOP_KEYS)}; a spec takes "
                             f"{', '.join(sorted(TOP_KEYS))}")
        base = path.parent
        if "out" not in data:
            raise ParamError("'out' is missing")
        if "scenes" not in data and "photos" not in data:
            raise ParamError("'scenes' is missing (scene files, or [[photos]] entries)")
        folder = Path(out) if out is not None else base / str(data["out"])
        seed = _int(data.get("seed", 0), "seed", 0, 2**63 - 1)
        size = data.get("size", [640, 480])
        if not (isinstance(size, list) and len(size) == 2):
            raise ParamError(f"size must be [width, height] pixels, not {size!r}")
        size = tuple(_int(v, "size", 1, MAX_SIDE_PX) for v in size)
        scenes = _scenes(base, data["scenes"]) if "scenes" in data else ()
        from .photos import from_spec

        photos = from_spec(base, data)
        lidar = _lidar(base, data, photos)
        up = data.get("up", "y")
        if up not in ("y", "z"):
            raise ParamError(f"up must be 'y' or 'z', not {up!r}")
        unit = Unit.checked(data.get("unit"), "unit")  # a bad one refused here, not at the first sample
        threshold = _number(data.get("mask_threshold", DEFAULT_MASK_THRESHOLD), "mask_threshold", 0.0, 1.0)
        camera = _camera(data.get("camera", {}))
        snow = _snow(data.get("snow", {}))
        poses = _poses(base, data["poses"]) if "poses" in data else None
        if poses is not None and camera:
            raise ParamError("give either [camera] ranges or poses, not both")
        count = data.get("count", len(poses) if poses is not None else len(photos) if not scenes else None)
        if count is None:
            raise ParamError("'count' is missing (how many samples)")
        count = _int(count, "count", 1, MAX_COUNT)
        if poses is not None and count > len(poses):
            raise ParamError(f"count is {count} but the poses file has {len(poses)} cameras")
        return cls(str(path), str(folder.resolve()), seed, size, count, scenes, up, threshold, camera, snow, poses,
                   photos, lidar, *output_keys(data), unit=unit)

    # --- drawing -----------------------------------------------------------------------------
    def rng(self, index: int) -> np.random.Generator:
        """The generator of sample ``index``: seeded with (spec seed, index) alone."""
        return np.random.default_rng(np.random.SeedSequence([self.seed, index]))

    def draw(self, index: int) -> Draw:
        """Sample ``index`` (0 <= index < count), decided: a pure function of the spec and
        the index. Scenes are taken in turn; the camera and snow from their ranges."""
        if not 0 <= index < self.count:
            raise ParamError(f"sample {index} is out of range [0, {self.count - 1}]")
        rng = self.rng(index)
        sources = self.sources
        scene = sources[index % len(sources)]
        cam = {k: _pick(rng, self.camera.get(k, ("value", CAMERA_DEFAULTS[k])), float) for k in CAMERA_KEYS}
        changes = {}
        for name, spec in self.snow.items():
            if name == TILT_KEY:
                continue
            default = next(f for f in fields(SnowParams) if f.name == name).default
            changes[name] = _pick(rng, spec, int if type(default) is int else float)
        if TILT_KEY in self.snow:
            tilt = math.radians(_pick(rng, self.snow[TILT_KEY], float))
            towards = rng.uniform(0.0, 2.0 * math.pi)
            changes["direction"] = (math.sin(tilt) * math.sin(towards), -math.cos(tilt),
                                    math.sin(tilt) * math.cos(towards))
        if "seed" not in self.snow:  # the noise differs from sample to sample, reproducibly
            changes["seed"] = int(rng.integers(0, 2**32))
        params = SnowParams(**changes)
        if index % len(sources) >= len(self.scenes):
            from ..photo.source import photo_params

            return Draw(index, scene, photo_params(params), photo=self.photos[index % len(sources) - len(self.scenes)])
        if self.poses is not None:
            matrix, fov = self.poses[index]
            return Draw(index, scene, params, fov=fov, pose=matrix)
        return Draw(index, scene, params, cam["azimuth"], cam["elevation"], cam["fov"], cam["distance"])

    def scene_name(self, path: str) -> str:
        """A scene file as records name it: relative to the spec's folder where it lies
        below it (so a set made from a moved checkout reads the same), else absolute."""
        try:
            return Path(path).relative_to(Path(self.path).parent).as_posix()
        except ValueError:
            return path

    def to_dict(self) -> dict:
        scenes = bool(self.scenes)  # (size and up are the scenes')
        return {"spec": self.path, "out": self.out, "seed": self.seed, "size": list(self.size) if scenes else None,
                "count": self.count, "scenes": [self.scene_name(p) for p in self.scenes],
                "up": self.up if scenes else None,
                **({"unit": self.unit} if self.unit is not None else {}),
                "mask_threshold": self.mask_threshold,
                "camera": {k: _plain(v) for k, v in self.camera.items()},
                "snow": {k: _plain(v) for k, v in self.snow.items()},
                "poses": None if self.poses is None else self.poses_digest(),
                **({"photos": self.photos_digest()} if self.photos else {}),
                **({"lidar": self.lidar.to_dict()} if self.lidar is not None else {}),
                **output_record(self)}

    def photos_digest(self) -> dict:
        """The photos as spec.json records them (``photos.digest``): how many, and a SHA-256."""
        from .photos import digest

        return digest(self.photos, Path(self.path).parent)

    def poses_digest(self) -> dict:
        """The cameras of a poses file, as the set records them: how many, and a SHA-256 of
        those its samples use (the first ``count``), so a set is never grown or resumed
        with cameras that were changed under it."""
        import hashlib

        used = json.dumps([[list(map(list, m)), fov] for m, fov in self.poses[:self.count]]).encode()
        return {"cameras": len(self.poses), "sha256": hashlib.sha256(used).hexdigest()}


# --- checks --------------------------------------------------------------------------------------
def _int(v, name, lo, hi) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ParamError(f"{name} must be a whole number in [{lo}, {hi}], not {v!r}")
    return v


def _number(v, name, lo, hi) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and lo <= v <= hi):
        raise ParamError(f"{name} must be a number in [{lo:g}, {hi:g}], not {v!r}")
    return float(v)


def _scenes(base: Path, patterns) -> tuple:
    if isinstance(patterns, str):
        patterns = [patterns]
    if not isinstance(patterns, list) or not patterns:
        raise ParamError("scenes must be a list of files or glob patterns")
    found = []
    for pattern in patterns:
        if not isinstance(pattern, str):
            raise ParamError(f"scenes: {pattern!r} is not a file name or pattern")
        if is_demo_name(pattern, base):  # the built-in scene, unless the spec's folder has a file named so
            found.append(DEMO_SCENE_NAME)
            continue
        full = pattern if Path(pattern).is_absolute() else str(base / pattern)
        matches = sorted(p for p in glob.glob(full, recursive=True) if Path(p).suffix.lower() in SUPPORTED)
        if not matches and pattern == DEMO_SCENE_NAME:  # a file named demo shadows the built-in scene
            raise ParamError(f"scenes: {pattern!r} is the file {base / pattern}, read instead of the built-in "
                             "scene, and it is no scene file: rename it")
        if not matches:
            raise ParamError(f"scenes: {pattern!r} matches no scene file ({', '.join(SUPPORTED)}) "
                             f"in {Path(full).parent}")
        found += [str(Path(p).resolve()) for p in matches]
    return tuple(dict.fromkeys(found))


def _range(v, name: str, lo, hi):
    """A value or a [lo, hi] range of numbers, each within the bounds: ("value", v) or
    ("range", lo, hi)."""
    if isinstance(v, list):
        if len(v) != 2:
            raise ParamError(f"{name} must be a number or a range [lo, hi], not {v!r}")
        a, b = (_number(x, name, lo, hi) for x in v)
        if a > b:
            raise ParamError(f"{name}: the range [{a:g}, {b:g}] runs backwards")
        return ("range", a, b)
    return ("value", _number(v, name, lo, hi))


def _plain(spec):
    """A tagged entry as the spec file wrote it (for records)."""
    return spec[1] if spec[0] == "value" else list(spec[1:]) if spec[0] == "range" else list(spec[1])


def _camera(table) -> dict:
    if not isinstance(table, dict):
        raise ParamError("[camera] must be a table")
    unknown = set(table) - set(CAMERA_KEYS)
    if unknown:
        raise ParamError(f"[camera]: unknown key(s) {unknown_names(unknown, CAMERA_KEYS)}; it takes "
                         f"{', '.join(CAMERA_KEYS)}")
    return {k: _range(v, f"camera.{k}", *CAMERA_KEYS[k]) for k, v in table.items()}


def _snow(table) -> dict:
    """Each [snow] key: a SnowParams field as a value, a [lo, hi] range (numbers; for a
    vector field, two vectors), or a list of choices (choice and true/false fields); every
    end of every range checked by SnowParams itself."""
    if not isinstance(table, dict):
        raise ParamError("[snow] must be a table")
    known = {f.name: f for f in fields(SnowParams)}
    out = {}
    for name, v in table.items():
        if name == TILT_KEY:
            out[name] = _range(v, f"snow.{name}", 0.0, MAX_TILT_DEG)
            continue
        if name not in known:
            raise ParamError(f"[snow]: unknown key {name!r}{did_you_mean(name, [*known, TILT_KEY])}; it takes "
                             f"any SnowParams field or {TILT_KEY}")
        if name == "direction" and TILT_KEY in table:
            raise ParamError(f"[snow]: give direction or {TILT_KEY}, not both")
        default = known[name].default
        choices = known[name].metadata["choices"]
        vector = isinstance(default, tuple)
        if isinstance(v, list) and (choices is not None or isinstance(default, bool)):
            if not v:
                raise ParamError(f"snow.{name}: an empty list of choices")
            for c in v:
                _check(name, c)
            out[name] = ("choice", tuple(v))
        elif isinstance(v, list) and (not vector or (len(v) == 2 and all(isinstance(x, list) for x in v))):
            if len(v) != 2:
                raise ParamError(f"snow.{name} must be a value or a range [lo, hi], not {v!r}")
            lo, hi = (tuple(x) if vector else x for x in v)
            _check(name, lo)
            _check(name, hi)
            if not vector and lo > hi:
                raise ParamError(f"snow.{name}: the range [{lo:g}, {hi:g}] runs backwards")
            out[name] = ("range", lo, hi)
        else:
            value = tuple(v) if isinstance(v, list) else v
            _check(name, value)
            out[name] = ("value", value)
    return out


def _check(name, value):
    try:
        SnowParams(**{name: value})
    except ParamError as e:
        raise ParamError(f"snow.{name}: {e}") from None


def _poses(base: Path, name) -> tuple:
    """A JSON list of {"camera_to_world": 4x4, "fov": degrees} (OpenGL axes: x right, y up,
    the camera looking down its -z)."""
    path = Path(name) if Path(str(name)).is_absolute() else base / str(name)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ParamError(f"poses: {path} not found") from None
    except (ValueError, UnicodeDecodeError) as e:
        raise ParamError(f"poses: {path} is not JSON ({e})") from None
    if not isinstance(data, list) or not data:
        raise ParamError(f"poses: {path} must hold a list of cameras")
    out = []
    for i, p in enumerate(data):
        try:
            m = np.asarray(p["camera_to_world"], dtype=np.float64)
            fov = float(p.get("fov", DEFAULT_FOV_DEG))
        except (KeyError, TypeError, ValueError):
            raise ParamError(f"poses: camera {i} needs camera_to_world (4x4) and fov (degrees)") from None
        if m.shape != (4, 4) or not np.all(np.isfinite(m)) or not FOV_RANGE_DEG[0] <= fov <= FOV_RANGE_DEG[1]:
            raise ParamError(f"poses: camera {i}: camera_to_world must be a finite 4x4 matrix and fov in "
                             f"[{FOV_RANGE_DEG[0]:g}, {FOV_RANGE_DEG[1]:g}]")
        out.append((tuple(map(tuple, m)), fov))
    return tuple(out)


def _lidar(base: Path, data: dict, photos: tuple):
    """The [lidar] table (dataset/lidar.py), for scenes only: a photo has no geometry
    beyond what its camera saw."""
    if "lidar" not in data:
        return None
    if photos:
        raise ParamError("[lidar] sweeps a scene's geometry, and a photo has none beyond what its camera saw: "
                         "give [lidar] with scenes only, or remove the [[photos]]")
    from .lidar import parse

    return parse(base, data["lidar"])


def _pick(rng: np.random.Generator, spec, kind):
    """Draw one value of a tagged entry: a range uniformly (whole numbers inclusive; a
    vector each component), a choice uniformly, a value as it is."""
    tag = spec[0]
    if tag == "value":
        return spec[1]
    if tag == "choice":
        return spec[1][int(rng.integers(len(spec[1])))]
    lo, hi = spec[1], spec[2]
    if isinstance(lo, tuple):
        return tuple(float(rng.uniform(a, b)) for a, b in zip(lo, hi))
    if kind is int:
        return int(rng.integers(int(lo), int(hi) + 1))
    return float(rng.uniform(lo, hi))
