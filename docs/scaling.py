"""Scaling sweep: frame time of the full effect against triangles and against pixels.

Run from the repository root:  .venv/bin/python docs/scaling.py  (needs matplotlib:
pip install 'snowcover[bench]'). Writes docs/scaling.csv and docs/scaling.png.
"""

from __future__ import annotations

import csv
from pathlib import Path

from snowcover import SnowParams
from snowcover.bench import Variant, bench_scene, standin_mesh, time_variant
from snowcover.renderer import Renderer

DOCS = Path(__file__).parent
TRIANGLES = (16_000, 64_000, 250_000, 1_000_000)   # in the whole scene's two models
PIXELS = ((600, 600), (900, 900), (1920, 1080), (3840, 2160))
FIXED_SIZE = (900, 900)
FIXED_TRIANGLES = 32_000
FRAMES = 10


def main():
    rows = []
    full = Variant("full", SnowParams())
    r = Renderer(FIXED_SIZE)
    for tri in TRIANGLES:
        scene = bench_scene(standin_mesh(tri // 2))
        res = time_variant(r, scene, full, FRAMES)
        rows.append(("triangles", scene.triangle_count, f"{FIXED_SIZE[0]}x{FIXED_SIZE[1]}", res.fps, res.ms["frame"]))
        print(rows[-1])
    scene = bench_scene(standin_mesh(FIXED_TRIANGLES // 2))
    for size in PIXELS:
        r.resize(size)
        res = time_variant(r, scene, full, FRAMES)
        rows.append(("pixels", scene.triangle_count, f"{size[0]}x{size[1]}", res.fps, res.ms["frame"]))
        print(rows[-1])
    with open(DOCS / "scaling.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["sweep", "triangles", "size", "fps", "frame_ms"])
        w.writerows(rows)
    plot(rows)


def plot(rows):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    t = [r for r in rows if r[0] == "triangles"]
    a.loglog([r[1] for r in t], [r[4] for r in t], "o-")
    a.set_xlabel("triangles in the scene")
    a.set_ylabel("frame time, ms")
    a.set_title(f"full effect at {t[0][2]}")
    p = [r for r in rows if r[0] == "pixels"]
    px = [int(s.split("x")[0]) * int(s.split("x")[1]) for s in (r[2] for r in p)]
    b.loglog(px, [r[4] for r in p], "o-")
    b.set_xlabel("pixels")
    b.set_title(f"full effect, {p[0][1]} triangles")
    for ax in (a, b):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(DOCS / "scaling.png", dpi=100)


if __name__ == "__main__":
    main()
