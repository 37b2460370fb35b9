"""Issue 33 (the house's second step, behaviour unchanged): ``snowcover bench``'s ``full``,
``plain`` and ``moving`` variants, the code before and after, each in its own process,
taking turns. Run from the repository root:

    git worktree add -f /tmp/base <commit before>
    .venv/bin/python docs/house_bench.py [--before /tmp/base/src] [--after src] [--pairs 3] > docs/house_bench.txt

Each process runs ``snowcover bench --variants full,plain,moving --sizes 600x600,900x900``
(the generated 16k-triangle stand-in, 30 frames, 2 rounds) and prints one line per size:
the three variants' frame medians in ms; the last lines give each variant's after/before
ratio pair by pair.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = ("full", "plain", "moving")
SIZES = "600x600,900x900"
FRAMES = 30


def side(src: str) -> dict:
    """{(size, variant): frame ms} of one bench run of the code at ``src``."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.json"
        env = dict(os.environ, PYTHONPATH=src)
        subprocess.run([sys.executable, "-m", "snowcover", "bench", "--variants", ",".join(VARIANTS),
                        "--sizes", SIZES, "--frames", str(FRAMES), "--rounds", "2", "--json", str(out)],
                       env=env, capture_output=True, text=True, check=True)
        report = json.loads(out.read_text())
    return {(r["size"], r["variant"]): r["ms"]["frame"] for r in report["results"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", default="/tmp/base/src")
    ap.add_argument("--after", default=str(ROOT / "src"))
    ap.add_argument("--pairs", type=int, default=3)
    args = ap.parse_args()
    print(f"snowcover bench --variants {','.join(VARIANTS)} --sizes {SIZES} --frames {FRAMES} --rounds 2, "
          "frame medians in ms, before and after taking turns")
    print(f"{'code':7} {'size':8} " + " ".join(f"{v:>8}" for v in VARIANTS))
    pairs = []
    for _ in range(args.pairs):
        got = {}
        for name, src in (("before", args.before), ("after", args.after)):
            got[name] = side(src)
            for size in SIZES.split(","):
                print(f"{name:7} {size:8} " + " ".join(f"{got[name][(size, v)]:8.1f}" for v in VARIANTS), flush=True)
        pairs.append(got)
    print("after / before, pair by pair:")
    for size in SIZES.split(","):
        for v in VARIANTS:
            ratios = [p["after"][(size, v)] / p["before"][(size, v)] for p in pairs]
            print(f"  {size:8} {v:7} " + " ".join(f"{r:.3f}" for r in ratios)
                  + f"   median {statistics.median(ratios):.3f}, geometric mean {statistics.geometric_mean(ratios):.3f}")


if __name__ == "__main__":
    main()
