"""Issue 21 items 2 and 5, measured against rays to the sky: the exposure noise under high
shelter, and the blocker rim on lone curved models. Prints markdown tables and writes
docs/arcade_noise.png.

Run from the repository root:  .venv/bin/python docs/truth_exposure.py [--bench]

Before and after are switches of one tree, which give the code before issue 21 exactly
(the same figures): the paper's noise is ``exposure_noise_shape = "paper"``, the blocker
rim before is ``rim_receiver = "ignored", blocker_height = "mean"``. All at 320x240, 64
rays a pixel through the default 10° cone, llvmpipe, ``displacement = "off"`` (so the
points the rays start from are the file's). ``--bench`` also times ``snowcover bench
--variants full,rim_fixed --sizes 600x600,900x900 --frames 20``, the code before the issue
(PYTHONPATH=/tmp/base/src, or BEFORE=path) and the tree's src (or AFTER=path) taking
turns, three pairs.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from snowcover import Camera, Renderer, SnowParams, demo_scene
from snowcover.demo import arcade_scene, blocker_scene
from snowcover.snow.truth import SHELTER_EXPOSURE, SNOW_EXPOSURE, validate
from truth import scenes as rim_scenes  # the same scenes as docs/truth.py (docs/ is on the path)

SHARED = Path(__file__).resolve().parents[2] / "shared" / "scenes"
DOCS = Path(__file__).parent
SIZE, RAYS = (320, 240), 64
BELOW = dict(elevation=-89.0, azimuth=0.0, fov=50.0)  # the ground seen from under it
#: Two views along the floor under the gallery of arcade_scene: from the courtyard, and
#: from inside the gallery (docs/arcade_noise.png).
VIEWS = {"from the courtyard": Camera((-7.5, 1.7, -1.0), (6.0, 0.0, -5.0), 60.0),
         "inside the gallery": Camera((-7.5, 1.7, -5.0), (6.0, 0.0, -3.0), 60.0)}
PAPER_NOISE = {"exposure_noise_shape": "paper"}
BLOCKER_BEFORE = {"rim_receiver": "ignored", "blocker_height": "mean"}
#: Image size of each half of docs/arcade_noise.png, pixels.
PICTURE_SIZE = (360, 270)
BENCH = ["bench", "--variants", "full,rim_fixed", "--sizes", "600x600,900x900", "--frames", "20"]
BENCH_PAIRS = 3


def noise_table(r):
    """Item 2: the floor under a 4 m gallery (bare, and with a 4 m storey on it), seen along
    it from the courtyard and from inside; a pixel shows snow where f_e or f_p > 0.5 as
    rendered with the noise. The last column: the mean f_e with the noise less without it,
    over the floor's rim (0 < f_e < 1 without it)."""
    setups = [("noise off (the method)", {"exposure_noise": 0.0}),
              ("fixed ring, the paper's noise", {"rim": "fixed", **PAPER_NOISE}),
              ("blocker rim, the paper's noise (defaults before)", {**PAPER_NOISE, **BLOCKER_BEFORE}),
              ("fixed ring, centred noise", {"rim": "fixed"}),
              ("blocker rim, centred noise (defaults now)", {})]
    print("| gallery | view | set-up | sheltered floor shown snowy | sheltered floor correct | open floor snowy "
          "| rim floor: f_e moved by the noise |")
    print("|---|---|---|---|---|---|---|")
    for storey in (0.0, 4.0):
        scene = arcade_scene(4.0, storey)
        floor_id = [m.name for m in scene.meshes].index("floor")
        what = "bare" if storey == 0 else f"storey {storey:g} m on it"
        for view, cam in VIEWS.items():
            for label, change in setups:
                params = SnowParams(**change)
                v = validate(r, scene, cam, params, rays=RAYS)
                frame = r.render(scene, cam, params.replace(displacement="off"))
                floor = (frame.instance == floor_id) & ~np.isnan(v.reference)
                snowy = (frame.exposure > SNOW_EXPOSURE) | (frame.snow > SNOW_EXPOSURE)
                sheltered, open_ = floor & (v.reference < SHELTER_EXPOSURE), floor & (v.reference >= 1.0)
                rim = floor & (v.ours > 0.0) & (v.ours < 1.0)
                moved = (frame.exposure - v.ours)[rim].mean()
                print(f"| 4 m, {what} | {view} | {label} | {snowy[sheltered].mean():.1%} | "
                      f"{1 - snowy[sheltered].mean():.1%} | {snowy[open_].mean():.1%} | {moved:+.3f} |")
            sys.stdout.flush()


def seen_table(r):
    """validate's picture as seen (f_e with the noise) on the roofs and the demo scene."""
    print("\n| scene | noise | agreement as seen | sheltered (rays < 0.25) shown snowy | noise off |")
    print("|---|---|---|---|---|")
    scenes = [("demo scene", demo_scene(), {})] + [(f"roof {h:g} m up (ground from below)", blocker_scene(h), BELOW)
                                                   for h in (1.5, 4.0)]
    for name, scene, orbit in scenes:
        cam = Camera.orbit(scene, **orbit)
        for label, change in (("paper", PAPER_NOISE), ("centred", {})):
            f = validate(r, scene, cam, SnowParams(**change), rays=RAYS).figures
            print(f"| {name} | {label} | {f['seen']['agreement']:.1%} | {f['seen']['sheltered_shown_snowy']:.1%} | "
                  f"{f['sheltered_shown_snowy']:.1%} |")
        sys.stdout.flush()


def rim_table(r):
    """Item 5: the blocker rim against the fixed ring, before and after, per region."""
    rows = [("fixed", {"rim": "fixed"}), ("blocker, before", BLOCKER_BEFORE), ("blocker, after", {}),
            ("blocker, plane only", {"blocker_height": "mean"}), ("blocker, lowest only", {"rim_receiver": "ignored"})]
    print("\n| scene | rim | agreement | f_e MAE | open: share, MAE | sheltered: share, MAE | rim: share, MAE |")
    print("|---|---|---|---|---|---|---|")
    for name, scene, orbit in rim_scenes():  # docs/truth.py's scenes
        cam = Camera.orbit(scene, **orbit)
        lone = not name.startswith(("demo", "roof"))
        for label, change in rows if lone else rows[:3]:
            f = validate(r, scene, cam, SnowParams(displacement="off", **change), rays=RAYS).figures
            cells = [f"{f[k]['share']:.1%}, {f[k]['mae']:.3f}" for k in ("open", "sheltered", "rim")]
            print(f"| {name} | {label} | {f['agreement']:.1%} | {f['mae']:.4f} | " + " | ".join(cells) + " |")
        sys.stdout.flush()


def picture():
    """docs/arcade_noise.png: along the floor under a 4 m gallery with a storey on it, from
    inside it: the paper's noise with the blocker rim before (left, the defaults before) and
    the defaults now (right)."""
    r = Renderer(PICTURE_SIZE)
    scene = arcade_scene(4.0, 4.0)
    view = VIEWS["inside the gallery"]
    halves = [r.image(scene, view, SnowParams(**change)) for change in ({**PAPER_NOISE, **BLOCKER_BEFORE}, {})]
    r.release()
    path = DOCS / "arcade_noise.png"
    Image.fromarray(np.hstack(halves)).save(path, optimize=True)
    print(f"\n{path.name}: {path.stat().st_size / 1024:.0f} KB")


def bench():
    """Frame ms of full and rim_fixed, before (BEFORE or /tmp/base/src) and after (AFTER or
    the tree's src) taking turns, BENCH_PAIRS pairs; the after / before ratio of each pair,
    their mean, and full / rim_fixed within each run."""
    before = os.environ.get("BEFORE", "/tmp/base/src")
    after = os.environ.get("AFTER", str(Path(__file__).resolve().parents[1] / "src"))
    runs = {"before": [], "after": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(BENCH_PAIRS):
            for side, path in (("before", before), ("after", after)):
                out = Path(tmp) / f"{side}{i}.json"
                env = {**os.environ, "PYTHONPATH": path}
                subprocess.run([sys.executable, "-m", "snowcover.cli", *BENCH, "--json", str(out)], env=env,
                               check=True, capture_output=True)
                runs[side].append({(x["size"], x["variant"]): x["ms"]["frame"] for x in json.loads(out.read_text())["results"]})
    print("\n| size | variant | before, ms (3 runs) | after, ms (3 runs) | after / before, each pair | mean |")
    print("|---|---|---|---|---|---|")
    for key in runs["before"][0]:
        b = [run[key] for run in runs["before"]]
        a = [run[key] for run in runs["after"]]
        ratios = [x / y for x, y in zip(a, b)]
        print(f"| {key[0]} | {key[1]} | {', '.join(f'{v:.1f}' for v in b)} | {', '.join(f'{v:.1f}' for v in a)} | "
              f"{', '.join(f'{q:.2f}' for q in ratios)} | {np.mean(ratios):.2f} |")
    for size in sorted({k[0] for k in runs["before"][0]}):
        for side in ("before", "after"):
            q = [run[(size, "full")] / run[(size, "rim_fixed")] for run in runs[side]]
            print(f"\nfull / rim_fixed at {size}, {side}: {', '.join(f'{v:.2f}' for v in q)}", end="")
    print()


if __name__ == "__main__":
    renderer = Renderer(SIZE)
    noise_table(renderer)
    seen_table(renderer)
    rim_table(renderer)
    renderer.release()
    picture()
    if "--bench" in sys.argv:
        bench()
