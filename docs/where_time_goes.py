"""Where a frame's time goes: per pass, per shader stage, per piece of the snow.

Run from the repository root:  .venv/bin/python docs/where_time_goes.py [SIZE]
Uses the paper's bunny from ../shared/scenes when it is there, else the generated stand-in,
in the benchmark's scene and orbit. Every configuration is a public parameter set, timed
frame by frame in rotation (so drifts of a noisy machine hit them all alike), median of
all frames. Writes docs/where_time_goes.txt.

- "vertex stage" draws the same frame into a 1 x 1 image: every vertex is still shaded
  and every triangle set up, but almost no fragment is made. The rest of a pass is its
  fragment stage (rasterising, shading, writing).
- The snow's pieces are taken away one at a time with parameters: the ring
  (``ring_samples = 0``), two of the three noise octaves, the 2048² map (512² instead).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from snowcover import SnowParams, load
from snowcover.bench import bench_scene, standin_mesh
from snowcover.camera import Camera
from snowcover.renderer import Renderer

DOCS = Path(__file__).parent
BUNNY = Path(__file__).resolve().parents[2] / "shared" / "scenes" / "bunny_stanford_16k.ply"
ROUNDS = 12          # frames per configuration, taken in rotation
WARMUP = 2
FULL = SnowParams()
CONFIGS = {
    "full (deferred)": (FULL, True),
    "forward (the paper's pass)": (FULL.replace(shading="forward"), True),
    "plain floor": (FULL.replace(displacement="off"), False),
    "no ring (centre only)": (FULL.replace(ring_samples=0), True),
    "one noise octave": (FULL.replace(noise_octaves=1), True),
    "512² map": (FULL.replace(map_size=512), True),
}


def measure(renderer, scene, size):
    renderer.resize(size)
    renderer.clock.on = True
    cams = [Camera.orbit(scene, azimuth=30.0 + 7.0 * i, elevation=25.0, aspect=size[0] / size[1])
            for i in range(ROUNDS + WARMUP)]
    times = {name: {} for name in CONFIGS}
    for i, cam in enumerate(cams):
        for name, (params, snow) in CONFIGS.items():
            # (configurations with another map or per-vertex snow re-make it here, outside
            # the passes' marks; the frame is the sum of the passes and the read-back)
            renderer.draw(scene, cam, params, write_aovs=False, snow=snow)
            passes = dict(renderer.clock.ms)
            t = time.perf_counter()
            renderer.read_image()
            passes["readback"] = (time.perf_counter() - t) * 1000.0
            passes["frame"] = sum(passes.values())
            if i >= WARMUP:
                for k, v in passes.items():
                    times[name].setdefault(k, []).append(v)
    renderer.clock.on = False
    return {name: {k: float(np.median(v)) for k, v in parts.items()} for name, parts in times.items()}


def main():
    size = tuple(int(v) for v in (sys.argv[1] if len(sys.argv) > 1 else "600x600").split("x"))
    model = load(BUNNY).meshes[0] if BUNNY.exists() else standin_mesh()
    scene = bench_scene(model)
    renderer = Renderer(size)
    info = renderer.info
    # the occlusion maps and per-vertex snow of every configuration, made before timing
    for params, snow in CONFIGS.values():
        renderer.draw(scene, Camera.orbit(scene), params, write_aovs=False, snow=snow)
    tiny = measure(renderer, scene, (1, 1))
    full = measure(renderer, scene, size)
    lines = [f"{info['renderer']} | OpenGL {info['gl_version']} | scene: "
             f"{'Stanford bunny' if BUNNY.exists() else 'generated stand-in'} x 2 on a 96² ground, "
             f"{scene.triangle_count} triangles | {size[0]}x{size[1]} | median of {ROUNDS} frames each, "
             "configurations in rotation",
             "",
             f"{'configuration':<28} {'frame':>7} {'geometry':>9} {'resolve':>8} {'surface':>8} "
             f"{'vertex stage':>13} {'vs full':>8}"]
    base = full["full (deferred)"]["frame"]
    for name in CONFIGS:
        f, t = full[name], tiny[name]
        vertex = t.get("geometry", t.get("surface"))
        cells = [f"{f['frame']:7.2f}"]
        for k in ("geometry", "resolve", "surface"):
            cells.append(f"{f[k]:{9 if k == 'geometry' else 8}.2f}" if k in f else " " * (9 if k == "geometry" else 8))
        lines.append(f"{name:<28} {' '.join(cells)} {vertex:13.2f} {f['frame'] / base:8.2f}")
    lines += ["", "milliseconds; frame = the passes + the read-back of the 8-bit image; 'vertex stage': the "
              "geometry (or forward) pass of the same frame drawn into a 1 x 1 image"]
    text = "\n".join(lines)
    print(text)
    (DOCS / "where_time_goes.txt").write_text(text + "\n", encoding="utf-8")
    renderer.release()


if __name__ == "__main__":
    main()
