"""Issue 34, item 5: what the snow surface costs. For each scene: the triangles before and
after the crease split and the adaptive refinement, the seconds of each (the refinement as
snow.adapt times itself; the occlusion map it reads is made first and not counted), and an
HDL-64E sweep over the refined, snowy target (the Target's Embree build and the sweep
itself apart). Run from the repository root:

    .venv/bin/python docs/coarse_speed.py [--repeat 3] > docs/coarse_speed.txt

The coarse scenes are demo/coarse.py's (their shelter lines cross big faces); the 100k
scenes are the demo split to about 100,000 triangles (--max-edge) and the paper's benchmark
scene with the 69k Stanford bunny (../shared/scenes; skipped without it). Medians of
``--repeat`` runs, each in a fresh engine (the crease split: the first run's, as it is
cached with the scene after it).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from snowcover import SnowParams
from snowcover.demo import coarse, demo_scene
from snowcover.engine import Engine
from snowcover.export import snowy_meshes
from snowcover.geometry.creases import snow_surface
from snowcover.geometry.refine import subdivide
from snowcover.lidar import SENSORS, Target, sensor_pose, sweep

BUNNY = Path(__file__).resolve().parents[2] / "shared" / "scenes" / "bunny_stanford_69k.obj"
#: The demo split so that it has about 100,000 triangles (metres).
DEMO_100K_EDGE_M = 0.26


def scenes():
    yield "demo", demo_scene()
    for name in ("atrium_scene", "carport_scene", "gable_scene", "boxes_scene"):
        yield name.removesuffix("_scene"), getattr(coarse, name)()
    yield "demo split to ~100k", subdivide(demo_scene(), DEMO_100K_EDGE_M)
    if BUNNY.is_file():
        from snowcover import load
        from snowcover.bench import bench_scene

        yield "bench scene, 69k bunnies", bench_scene(load(BUNNY).merged().meshes[0])


def measure(scene, params) -> dict:
    t0 = time.perf_counter()
    split = snow_surface(scene, params.crease_deg)
    crease_s = time.perf_counter() - t0
    with Engine() as engine:
        engine.sky_map(scene, params)  # (the map first: the refinement reads it, it is not its cost)
        surface = engine.snow_surface(scene, params)
        made = engine.refinement
        meshes = snowy_meshes(engine, scene, params)
    t1 = time.perf_counter()
    target = Target(meshes)
    t2 = time.perf_counter()
    lo, hi = scene.bounds
    origin = (lo + hi) / 2.0
    origin[1] = lo[1] + 1.8 * (1.0 if scene.radius > 5.0 else scene.radius / 5.0)
    s = sweep(target, SENSORS["hdl64"], sensor_pose(tuple(origin)))
    t3 = time.perf_counter()
    return {"before": scene.triangle_count, "split": split.triangle_count, "after": surface.triangle_count,
            "crease_s": crease_s, "adapt_s": made.seconds, "target_s": t2 - t1, "sweep_s": t3 - t2,
            "returns": len(s)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    params = SnowParams()
    print(f"{'scene':<26} {'triangles':>10} {'split':>8} {'adaptive':>9} {'ratio':>6} "
          f"{'creases s':>9} {'adapt s':>8} {'target s':>9} {'sweep s':>8}")
    for name, scene in scenes():
        runs = [measure(scene, params) for _ in range(args.repeat)]
        m = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        m["crease_s"] = runs[0]["crease_s"]  # (the split is cached with the scene after the first)
        print(f"{name:<26} {m['before']:>10,.0f} {m['split']:>8,.0f} {m['after']:>9,.0f} "
              f"{m['after'] / m['before']:>6.2f} {m['crease_s']:>9.3f} {m['adapt_s']:>8.3f} "
              f"{m['target_s']:>9.3f} {m['sweep_s']:>8.3f}")
    print(f"(medians of {args.repeat}; numpy {np.__version__})")


if __name__ == "__main__":
    main()
