"""The deferred passes' time against how much of the image is covered.

Run from the repository root:  .venv/bin/python docs/coverage_split.py [SIZE]
Uses the paper's bunny from ../shared/scenes when it is there, else the generated stand-in,
in the benchmark's scene, seen three ways: from so far away that almost nothing is covered,
as the benchmark's orbit sees it, and from close above so that every pixel is. Prints the
median geometry and resolve times (``Renderer.clock``) of 9 frames after 3 of warm-up.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from snowcover import SnowParams, load
from snowcover.bench import bench_scene, standin_mesh
from snowcover.camera import Camera
from snowcover.renderer import Renderer

BUNNY = Path(__file__).resolve().parents[2] / "shared" / "scenes" / "bunny_stanford_16k.ply"
WARM_UP, FRAMES = 3, 9  #: frames


def main():
    size = tuple(int(v) for v in (sys.argv[1] if len(sys.argv) > 1 else "600x600").split("x"))
    scene = bench_scene(load(BUNNY).meshes[0] if BUNNY.is_file() else standin_mesh())
    (lo, hi), aspect = scene.bounds, size[0] / size[1]
    centre, width = (lo + hi) / 2.0, float(np.max(hi - lo))
    views = {
        "far away": Camera.orbit(scene, azimuth=30, elevation=25, distance=200.0 * width, aspect=aspect),
        "benchmark view": Camera.orbit(scene, azimuth=30, elevation=25, aspect=aspect),
        "close above": Camera(eye=tuple(centre + (0.0, 0.3 * width, 0.0)),
                              target=tuple(centre + (0.05 * width, lo[1] - centre[1], 0.05 * width)),
                              fov=40.0, near=0.003 * width, far=10.0 * width),
    }
    renderer = Renderer(size)
    renderer.clock.on = True
    params = SnowParams()
    print(f"{renderer.info['renderer']} | {size[0]}x{size[1]} | milliseconds, median of {FRAMES} frames")
    print(f"{'view':16s} {'covered':>8s} {'geometry':>9s} {'resolve':>8s}")
    for name, camera in views.items():
        times = []
        for _ in range(WARM_UP + FRAMES):
            renderer.draw(scene, camera, params, write_aovs=False)
            renderer.read_image()
            times.append(dict(renderer.clock.ms))
        covered = renderer.render(scene, camera, params).mask.mean()
        geometry = np.median([t["geometry"] for t in times[WARM_UP:]])
        resolve = np.median([t["resolve"] for t in times[WARM_UP:]])
        print(f"{name:16s} {covered:8.2f} {geometry:9.2f} {resolve:8.2f}")


if __name__ == "__main__":
    main()
