"""The issue-3 peer comparison: export a ground plane and two 16k-triangle bunnies.

Run from the repository root:  .venv/bin/python docs/export_speed.py
Builds the scene file (a two-triangle ground, two Stanford bunnies from ../shared/scenes),
then times `snowcover export --max-edge 0.005` in fresh processes, median of 9, for both
sources of the per-vertex snow. Blender's Real Snow takes about 3.2 s on such a scene.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh

BUNNY = Path(__file__).resolve().parents[2] / "shared" / "scenes" / "bunny_stanford_16k.ply"
RUNS = 9


def scene_file(folder: Path) -> Path:
    b = trimesh.load(BUNNY, process=False)
    lo = b.bounds[0]
    other = b.copy()
    other.apply_translation((0.16, 0, 0))
    ground = trimesh.Trimesh([[-0.22, lo[1], -0.15], [0.28, lo[1], -0.15], [0.28, lo[1], 0.15], [-0.22, lo[1], 0.15]],
                             [[0, 2, 1], [0, 3, 2]], process=False)
    path = folder / "peer.glb"
    trimesh.Scene([b, other, ground]).export(path)
    return path


def median_seconds(args) -> float:
    times = []
    for _ in range(RUNS):
        out = subprocess.run([sys.executable, "-m", "snowcover.cli", *args], check=True, capture_output=True,
                             text=True).stdout
        times.append(float(re.search(r"([0-9.]+) s\)", out).group(1)))
    return float(np.median(times))


def main():
    with tempfile.TemporaryDirectory() as tmp:
        src = scene_file(Path(tmp))
        out = Path(tmp) / "snowy.glb"
        rb = Path(tmp) / "readback.toml"
        rb.write_text('vertex_snow = "readback"\n')
        base = ["export", str(src), "-o", str(out), "--max-edge", "0.005"]
        print(f"gpu vertex snow:      {median_seconds(base):.2f} s (median of {RUNS})")
        print(f"readback vertex snow: {median_seconds(base + ['--params', str(rb)]):.2f} s")
        print(f"no --max-edge:        {median_seconds(['export', str(src), '-o', str(out)]):.2f} s")


if __name__ == "__main__":
    main()
