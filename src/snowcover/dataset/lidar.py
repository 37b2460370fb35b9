"""A data set's LiDAR: each scene sample's sweep over its snow, the bare twin, and the mount.

    [lidar]
    sensor = "vlp16"           # vlp16 | hdl64 | os1-64, or a sensor FILE.toml (relative to the spec)
    mount = "camera"           # "camera": the origin below is in each sample's camera rig; "world": fixed
    origin = [0.0, 0.3, 0.0]   # metres; mount "camera": right, up, back of the camera, levelled
    height = 1.73              # mount "camera": metres above the ground under the camera ("eye": at its eye)
    yaw_deg = 0.0              # about world +y, on top of the camera's heading (mount "camera")
    format = "npz"             # npz | bin (KITTI .bin + .label) | ply | las
    bare = true                # also the sweep of the bare scene from the same pose

A car's LiDAR is mounted level, whatever the camera's pitch: with mount "camera" the
sensor stands under the camera's eye, ``height`` above the surface there (a ray straight
down; KITTI's Velodyne is 1.73 m up) or, where the camera frames the scene from outside
it, above the scene's lowest point, plus ``origin`` in the camera's levelled frame (its
heading, world up), facing the camera's heading turned by ``yaw_deg``. A data set's cameras
orbit above the scene, and a sensor at the eye itself (``height = "eye"``, the way before)
sees over it: a VLP-16 looks 15° down at most. The sample's sweep
is cast against the snowy surface ``export`` writes for the sample's own snow
(``export.snowy_meshes``), the bare twin against the undisplaced scene; each sample's range
noise is seeded by (spec seed, index). Photos have no geometry beyond what their camera
saw, so [lidar] is for scenes. No GL here (the worker's renderer is handed in).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ParamError, SnowcoverError
from ..params import unknown_names

KEYS = {"sensor", "mount", "origin", "yaw_deg", "format", "bare", "height"}
#: mount "camera": the sensor's default height above the ground under the camera, metres
#: (KITTI's Velodyne HDL-64E, on the car's roof).
DEFAULT_HEIGHT_M = 1.73
FORMATS = ("npz", "bin", "ply", "las")
MOUNTS = ("camera", "world")
#: The files a sweep adds to a sample (``ext``: the spec's format; a .bin brings its .label).
FILES = {"lidar.EXT": "the sweep over the snow (lidar/write.py's layout; .bin with its .label)",
         "lidar_bare.EXT": "the same sensor and pose over the bare scene (with bare = true)"}
#: Mixes a sample's index into the spec's seed for its range noise (a large odd number).
SEED_STRIDE = 1_000_003
#: Range noise seeds are taken modulo this (numpy's legacy seeds are 32-bit).
SEED_MODULUS = 2 ** 32


@dataclass(frozen=True)
class LidarSpec:
    """A validated [lidar] table: the Sensor, what the spec called it, the mount, the
    origin (3 metres), yaw in degrees, the file format, whether the bare twin is made, and
    (mount "camera") the height above the ground under the camera, metres, or "eye"."""

    sensor: object
    source: str
    mount: str
    origin: tuple
    yaw_deg: float
    format: str
    bare: bool
    height: float | str = DEFAULT_HEIGHT_M

    def to_dict(self) -> dict:
        return {"sensor": self.source, "mount": self.mount, "origin": list(self.origin), "yaw_deg": self.yaw_deg,
                "format": self.format, "bare": self.bare, "height": self.height}


def parse(base: Path, table) -> LidarSpec:
    """The [lidar] table, paths relative to ``base``; every mistake a ParamError."""
    from ..lidar.sensors import read_sensor, sensor_named

    if not isinstance(table, dict):
        raise ParamError("[lidar] must be a table")
    unknown = set(table) - KEYS
    if unknown:
        raise ParamError(f"[lidar]: unknown key(s) {unknown_names(unknown, KEYS)}; it takes {', '.join(sorted(KEYS))}")
    source = str(table.get("sensor", "vlp16"))
    try:
        sensor = read_sensor(base / source) if source.lower().endswith(".toml") else sensor_named(source)
    except SnowcoverError as e:
        raise ParamError(f"[lidar] sensor: {e}") from e
    mount = table.get("mount", "camera")
    if mount not in MOUNTS:
        raise ParamError(f"[lidar] mount must be one of {', '.join(MOUNTS)}, not {mount!r}")
    origin = table.get("origin", [0.0, 0.0, 0.0])
    if not (isinstance(origin, list) and len(origin) == 3 and all(isinstance(v, (int, float)) and
                                                                  not isinstance(v, bool) and math.isfinite(v)
                                                                  for v in origin)):
        raise ParamError(f"[lidar] origin must be [x, y, z] finite metres, not {origin!r}")
    yaw = table.get("yaw_deg", 0.0)
    if not (isinstance(yaw, (int, float)) and not isinstance(yaw, bool) and math.isfinite(yaw)):
        raise ParamError(f"[lidar] yaw_deg must be a finite number of degrees, not {yaw!r}")
    fmt = table.get("format", "npz")
    if fmt not in FORMATS:
        raise ParamError(f"[lidar] format must be one of {', '.join(FORMATS)}, not {fmt!r}")
    bare = table.get("bare", True)
    if not isinstance(bare, bool):
        raise ParamError(f"[lidar] bare must be true or false, not {bare!r}")
    height = table.get("height", DEFAULT_HEIGHT_M)
    if height != "eye" and not (isinstance(height, (int, float)) and not isinstance(height, bool)
                                and math.isfinite(height) and height >= 0):
        raise ParamError(f'[lidar] height must be metres >= 0 above the ground, or "eye", not {height!r}')
    return LidarSpec(sensor, source, mount, tuple(float(v) for v in origin), float(yaw), fmt, bare,
                     height if height == "eye" else float(height))


def ground_below(target, point) -> float | None:
    """World y of the first surface of ``target`` (lidar.sweep.Target) straight below
    ``point`` (3,), or None where there is none."""
    hits, _, _ = target.intersector.intersects_location(np.asarray([point], np.float64), [[0.0, -1.0, 0.0]],
                                                        multiple_hits=False)
    return float(hits[0, 1]) if len(hits) else None


def sensor_to_world(lidar: LidarSpec, camera, target=None) -> np.ndarray:
    """(4, 4) sensor-to-world of a sample whose camera is ``camera`` (snowcover.Camera);
    ``target``: what is below the camera (lidar.sweep.Target), for a height above the ground."""
    from ..lidar.sweep import sensor_pose

    if lidar.mount == "world":
        return sensor_pose(lidar.origin, lidar.yaw_deg)
    eye, target_point = np.asarray(camera.eye, np.float64), np.asarray(camera.target, np.float64)
    if lidar.height != "eye" and target is not None:
        ground = ground_below(target, eye)
        if ground is None:  # a camera framing the scene from outside it: the scene's lowest level
            ground = float(target.mesh.vertices[:, 1].min())
        eye = np.array([eye[0], ground + lidar.height, eye[2]])
    target = target_point
    forward = target - eye
    forward[1] = 0.0
    if np.linalg.norm(forward) < 1e-12:  # looking straight down or up: the camera's up is its heading
        forward = np.asarray(camera.up, np.float64).copy()
        forward[1] = 0.0
    forward /= max(np.linalg.norm(forward), 1e-12)
    up = np.array([0.0, 1.0, 0.0])
    right = np.cross(forward, up)
    x, y, z = lidar.origin
    origin = eye + x * right + y * up - z * forward
    heading_deg = math.degrees(math.atan2(-forward[2], forward[0]))  # sensor_pose's yaw 0 faces +x
    return sensor_pose(origin, heading_deg + lidar.yaw_deg)


def sample_seed(spec, index: int) -> int:
    """The range noise's seed of sample ``index``."""
    return (spec.seed * SEED_STRIDE + index) % SEED_MODULUS


def sweeps(worker, scene, params, camera, index: int) -> tuple[dict, dict, float]:
    """Sweep sample ``index`` of ``worker``'s spec: (writers {file name: write(path)} for the
    sample's folder, its record, seconds taken). The bare target of a scene is built once
    per worker and kept with it."""
    from ..export import snowy_meshes
    from ..lidar.labels import ACCUMULATED_SNOW, class_name
    from ..lidar.sweep import Target, sweep
    from ..lidar.write import write_sweep

    t0 = time.perf_counter()
    lidar = worker.spec.lidar
    seed = sample_seed(worker.spec, index)
    surface = Target(snowy_meshes(worker.renderer().engine, scene, params))
    pose = sensor_to_world(lidar, camera, surface)
    snowy = sweep(surface, lidar.sensor, pose, seed)
    made = {f"lidar.{lidar.format}": snowy}
    if lidar.bare:
        bare = worker.bare_targets.get(id(scene))
        if bare is None:
            bare = worker.bare_targets[id(scene)] = Target.bare(scene)
        made[f"lidar_bare.{lidar.format}"] = sweep(bare, lidar.sensor, pose, seed)
    c2w = camera.to_matrix() @ np.diag([1.0, -1.0, -1.0, 1.0])  # OpenGL -> OpenCV camera axes
    record = {"sensor": lidar.sensor.name, **lidar.to_dict(), "seed": seed, "sensor_to_world": pose.tolist(),
              "camera_from_sensor": (np.linalg.inv(c2w) @ pose).tolist(),
              "points": len(snowy), "snow_points": int(np.count_nonzero(snowy.label == ACCUMULATED_SNOW)),
              "files": sorted(made), "labels": {str(k): class_name(int(k)) for k in np.unique(snowy.label)}}
    if lidar.bare:
        record["bare_points"] = len(made[f"lidar_bare.{lidar.format}"])
    writers = {name: (lambda path, s=s: write_sweep(s, path)) for name, s in made.items()}
    return writers, record, time.perf_counter() - t0
