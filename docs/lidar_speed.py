"""How fast `snowcover lidar` casts: one revolution of each built-in sensor over the snowy
demo scene, the cast alone (Embree through trimesh) and the whole sweep (the cast, the
hits' points, labels, depth and intensity), the median of RUNS each.

    .venv/bin/python docs/lidar_speed.py

Prints one line a sensor: rays, returns, the cast's median milliseconds and millions of
rays a second, the whole sweep's median milliseconds. The snowy surface (the displaced
demo scene merged into one Embree scene) is made once and reused, as the command does.
"""

from __future__ import annotations

import os
import statistics
import time

from snowcover import Engine, SnowParams
from snowcover.demo import demo_scene
from snowcover.export import snowy_meshes
from snowcover.lidar import SENSORS, Target, sensor_pose, sweep

#: Sweeps timed per sensor (the first, which warms the caches, is not counted).
RUNS = 9
#: Where the sensor stands over the demo scene, world units (y up), as in the README.
ORIGIN = (0.0, 1.8, 0.0)


def main() -> None:
    engine = Engine()  # no picture: no image size
    t0 = time.perf_counter()
    target = Target(snowy_meshes(engine, demo_scene(), SnowParams()))
    made = time.perf_counter() - t0
    engine.release()
    print(f"demo scene, snowy: {len(target.mesh.faces):,} triangles, surface made in {made:.2f} s; "
          f"{os.cpu_count()} cores; median of {RUNS} sweeps")
    pose = sensor_pose(ORIGIN)
    for name, sensor in SENSORS.items():
        sweep(target, sensor, pose)  # warm-up
        cast, whole, returns = [], [], 0
        for seed in range(RUNS):
            t = time.perf_counter()
            s = sweep(target, sensor, pose, seed=seed)
            whole.append(time.perf_counter() - t)
            cast.append(s.cast_s)
            returns = len(s)
        c = statistics.median(cast)
        print(f"{sensor.name:8s} {sensor.rays:>8,} rays {returns:>8,} returns: cast {c * 1e3:6.1f} ms "
              f"({sensor.rays / c / 1e6:4.1f} M rays/s), whole sweep {statistics.median(whole) * 1e3:6.1f} ms "
              f"({sensor.rays / statistics.median(whole) / 1e6:4.1f} M rays/s)")


if __name__ == "__main__":
    main()
