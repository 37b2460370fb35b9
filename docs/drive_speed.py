"""How long a 100-frame drive of a 64-beam LiDAR takes to snow, the fusion and the frames apart.

    .venv/bin/python docs/drive_speed.py > docs/drive_speed.txt

The drive is the demo street recorded by snowcover's own caster (drive/record.py): a Velodyne
HDL-64E (2048 columns, 64 rings: about 130,000 returns a sweep, as KITTI's) and a KITTI-sized
camera (1242×375), 100 frames over 100 m. ``snowcover drive`` then runs in a process of its
own, once with one worker and once with two, each into a fresh folder (so each fuses anew).
Timings are this machine's, measured in one run of this script; compare them as ratios.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from snowcover.drive.record import street_drive

FRAMES, SIZE, SENSOR = 100, (1242, 375), "hdl64"


def snow(log: Path, out: Path, workers: int) -> tuple[float, dict]:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "snowcover", "drive", str(log), "-o", str(out), "--workers", str(workers)],
                   check=True, capture_output=True)
    return time.perf_counter() - t0, json.loads((out / "snow.json").read_text())


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        log = street_drive(Path(tmp) / "log", FRAMES, SENSOR, SIZE)
        recorded = time.perf_counter() - t0
        print(f"recorded {FRAMES} frames ({SENSOR}, {SIZE[0]}×{SIZE[1]} images) in {recorded:.1f} s")
        for workers in (1, 2):
            wall, doc = snow(log, Path(tmp) / f"out{workers}", workers)
            fused = doc["fused_surface"]
            stages = fused["seconds"]
            fusion = sum(stages.values())
            frames = doc["frames"]
            returns = sum(f["returns"] for f in frames)
            per = {k: statistics.median(f["seconds"][k] for f in frames) for k in frames[0]["seconds"]}
            print(f"\n--workers {workers}: {wall:.1f} s in all for {returns:,} returns")
            print(f"  fusion {fusion:.1f} s: " + ", ".join(f"{k} {v:.1f} s" for k, v in stages.items())
                  + f"; {fused['triangles_extracted']:,} triangles extracted, {fused['triangles']:,} kept")
            print(f"  after the fusion {wall - fusion:.1f} s (start-up, the snow surface, {FRAMES} frames, snow.json)")
            print("  a frame (median, one worker's own clock): " + ", ".join(f"{k} {v * 1e3:.0f} ms"
                                                                            for k, v in per.items()))


if __name__ == "__main__":
    main()
