"""Issue 25 item 2: the snow frame and the plain floor at 900², the code before and after the
receiver slope moved from the geometry pass to the resolve, each in its own process, taking
turns. Run from the repository root:

    git worktree add -f /tmp/base <commit before>
    .venv/bin/python docs/gbuffer_speed.py [--before /tmp/base/src] [--pairs 3] > docs/gbuffer_speed.txt

Each process times ``bench``'s ``full`` and ``plain`` variants (the bunny scene, 24 frames,
3 rounds) and prints one line: frame, geometry and resolve medians in ms.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BUNNY = ROOT.parent / "shared" / "scenes" / "bunny_stanford_16k.ply"

CHILD = """
import json, sys
from snowcover import bench
from snowcover.builtin import load_scene
mesh = load_scene(sys.argv[1]).merged().meshes[0]
scene = bench.bench_scene(mesh); scene.source = "bunny"
rep = bench.run(scene, [(900, 900)], 24, only={"full", "plain"}, rounds=3)
print(json.dumps({r["variant"]: r["ms"] for r in rep["results"]}))
"""


def side(src: str) -> dict:
    env = dict(os.environ, PYTHONPATH=src)
    out = subprocess.run([sys.executable, "-c", CHILD, str(BUNNY)], env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", default="/tmp/base/src")
    ap.add_argument("--pairs", type=int, default=3)
    args = ap.parse_args()
    print("900x900, bunny scene, bench full and plain (24 frames, 3 rounds), medians in ms")
    print(f"{'code':7} {'full':>7} {'geometry':>9} {'resolve':>8} {'plain':>7} {'full/plain':>11}")
    for _ in range(args.pairs):
        for name, src in (("before", args.before), ("after", str(ROOT / "src"))):
            ms = side(src)
            full, plain = ms["full"], ms["plain"]
            print(f"{name:7} {full['frame']:7.1f} {full['geometry']:9.1f} {full['resolve']:8.1f} "
                  f"{plain['frame']:7.1f} {full['frame'] / plain['frame']:11.2f}", flush=True)


if __name__ == "__main__":
    main()
