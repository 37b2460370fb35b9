"""A drive recorded from a scene, in the KITTI layout: what the tests, the docs and anyone
without a log of their own drive through.

At each frame the scene (a function of time: things move) is swept by a simulated LiDAR
(lidar.sweep: the sensor's beams cast with Embree) and photographed by a camera on the
same rig (the renderer, without snow); the sweep's points in the Velodyne frame, their
classes and instances, the image, the calibration and the camera's poses are written as
kitti.py reads them. The rig is KITTI's: camera 0 ``CAMERA0_FROM_VELODYNE`` from the
LiDAR, camera 2 ``CAMERA2_OFFSET_M`` to its left. World y up (snowcover's); the log's
world is the first camera 0's frame, as KITTI's is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import kitti

#: Velodyne -> camera 0 (KITTI's axes: the camera's x right = -y, y down = -z, z forward =
#: x of the Velodyne; its centre 27 cm ahead of the LiDAR and 8 cm below, about where
#: KITTI's calibration puts them).
CAMERA0_FROM_VELODYNE = np.array([[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, -0.08], [1.0, 0.0, 0.0, -0.27],
                                  [0.0, 0.0, 0.0, 1.0]])
#: Camera 2 (colour, left) sits this far to the left of camera 0, metres (KITTI: 6 cm);
#: cameras 1 and 3 (right) CAMERA_BASELINE_M to the right of 0 and 2.
CAMERA2_OFFSET_M, CAMERA_BASELINE_M = 0.06, 0.54


def projections(K) -> dict:
    """P0..P3 (3, 4) of the rig's rectified cameras with intrinsics ``K``: P = K [I | b],
    b the camera's offset so that X_camera = X_camera0 + b."""
    K = np.asarray(K, np.float64)
    offsets = {"P0": 0.0, "P1": -CAMERA_BASELINE_M, "P2": CAMERA2_OFFSET_M, "P3": CAMERA2_OFFSET_M - CAMERA_BASELINE_M}
    return {k: K @ np.column_stack([np.eye(3), (b, 0.0, 0.0)]) for k, b in offsets.items()}


def record(out, scene_at, sensor_poses, times, sensor, K, size, labels: dict, instances: dict | None = None,
           seed: int = 0, renderer=None) -> Path:
    """Record a drive into folder ``out``: at each of ``times`` (seconds) the Scene
    ``scene_at(t)`` swept by ``sensor`` (lidar.Sensor) from ``sensor_poses`` ((4, 4) world
    sensor-to-world, y up) and photographed by camera 2 (K (3, 3) px, ``size`` (w, h)).
    labels: mesh name -> SemanticKITTI class (a mesh not named: 0); instances: mesh name ->
    instance id. Returns ``out``."""
    from ..lidar import Target, sweep
    from ..outputs import write_image
    from ..params import SnowParams
    from ..photo.camera import PhotoCamera
    from ..renderer import Renderer

    out = Path(out)
    for sub in (kitti.SWEEPS, kitti.LABELS, kitti.IMAGES):
        (out / sub).mkdir(parents=True, exist_ok=True)
    velodyne_from_camera0 = np.linalg.inv(CAMERA0_FROM_VELODYNE)
    camera0 = [np.asarray(p, np.float64) @ velodyne_from_camera0 for p in sensor_poses]
    log_from_world = np.linalg.inv(camera0[0])
    P = projections(K)
    camera2_in_0 = np.eye(4)
    camera2_in_0[0, 3] = -CAMERA2_OFFSET_M
    instances = instances or {}
    own = renderer is None
    renderer = renderer or Renderer(size)
    try:
        for i, (t, pose) in enumerate(zip(times, sensor_poses)):
            scene = scene_at(t)
            names = [m.name for m in scene.meshes]
            target = Target.bare(scene, labels=[labels.get(n, 0) for n in names])
            s = sweep(target, sensor, pose, seed=seed + i)
            instance = np.array([instances.get(n, 0) for n in names], np.uint32)[s.mesh]
            xyzi = np.column_stack([s.sensor_points(), s.intensity])
            kitti.write_sweep_files(out / kitti.SWEEPS / f"{i:06d}.bin", out / kitti.LABELS / f"{i:06d}.label",
                                    xyzi, s.label.astype(np.uint32) | (instance << kitti.INSTANCE_SHIFT))
            camera = PhotoCamera.from_pose(K, size, camera0[i] @ camera2_in_0)
            image = renderer.image(scene, camera, SnowParams(), snow=False)
            write_image(out / kitti.IMAGES / f"{i:06d}.png", image)
    finally:
        if own:
            renderer.release()
    kitti.write_calib(out / kitti.CALIB, P, CAMERA0_FROM_VELODYNE)
    kitti.write_poses(out / kitti.POSES, [log_from_world @ c for c in camera0])
    kitti.write_times(out / kitti.TIMES, times)
    return out


def street_drive(out, frames: int = 16, sensor="os1-64", size=(480, 144), length_m: float = 100.0,
                 seed: int = 0, renderer=None) -> Path:
    """The demo street (demo/street.py) driven down its right lane from x = 0 for
    ``length_m`` metres in ``frames`` frames at 10 Hz, the LiDAR 1.73 m up (KITTI's), into
    ``out``. sensor: a built-in name or a lidar.Sensor; size: the images' (w, h)."""
    from ..demo.street import STREET_INSTANCES, STREET_LABELS, street_scene
    from ..lidar import sensor_named

    sensor = sensor_named(sensor) if isinstance(sensor, str) else sensor
    poses = street_poses(frames, length_m)
    times = [i * FRAME_S for i in range(frames)]
    w, h = size
    focal = w * FOCAL_PER_WIDTH
    K = np.array([[focal, 0.0, (w - 1) / 2], [0.0, focal, (h - 1) / 2], [0.0, 0.0, 1.0]])
    return record(out, street_scene, poses, times, sensor, K, size, STREET_LABELS, STREET_INSTANCES, seed, renderer)


def street_poses(frames: int, length_m: float = 100.0) -> list:
    """(4, 4) world sensor-to-world of ``street_drive``'s frames: the right lane (the moving
    car's lane mirrored), SENSOR_HEIGHT_M up, facing +x, from x = 0 to ``length_m``."""
    from ..demo.street import MOVING_Z_M
    from ..lidar import sensor_pose

    return [sensor_pose((x, SENSOR_HEIGHT_M, -MOVING_Z_M)) for x in np.linspace(0.0, length_m, frames)]


#: The recorded rig's LiDAR height above the road, metres (KITTI's Velodyne: 1.73 m).
SENSOR_HEIGHT_M = 1.73
#: Seconds between frames (KITTI's 10 Hz).
FRAME_S = 0.1
#: The demo camera's focal length as a share of the image width (KITTI's: 721 px / 1242 px).
FOCAL_PER_WIDTH = 0.58
