"""Issue 21's validate items, before and after: the reference seen through cut-outs (item 4)
and the picture a user sees, the noise on (item 2's validate half).

Run from the repository root:  .venv/bin/python docs/truth_validate.py [--before SRC]
"before" is the code at SRC (default /tmp/base/src, the tree before issue 21), "after" this
working tree; each side runs in a child process (``--side``) that prints one JSON row per
measurement, and this process prints the markdown tables. The after side also measures its
own method against a reference that takes cut-outs as solid (the switch: ``--solid``
rows), so a change elsewhere in the tree is not read as item 4's.
Every validate: 320x240, 64 rays a pixel through the 10° cone, llvmpipe, one run each.
Where the before code has no "seen" figures they are computed here the way validate now
computes them (f_e with the noise at the same up-facing pixels, no displacement).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "scenes"
SIZE = (320, 240)
RAYS = 64
SNOW = 0.5  # f_e at or above which a pixel is snowy (validate.SNOW_EXPOSURE)
SHELTER = 0.25  # reference under which a pixel is sheltered (validate.SHELTER_EXPOSURE)
BELOW = dict(elevation=-89.0, azimuth=0.0, fov=50.0)
GALLERY_HEIGHT_M, GALLERY_DEPTH_M, GALLERY_LENGTH_M = 4.0, 4.0, 20.0
EYE_HEIGHT_M = 1.6


def gallery():
    """A gallery roof GALLERY_HEIGHT_M up, GALLERY_DEPTH_M deep, along one side of a 24 m
    ground, and a camera at eye height under its edge looking along the floor."""
    import trimesh

    from snowcover import Camera, Mesh, Scene

    ground = trimesh.creation.box(extents=(24.0, 0.2, 24.0))
    ground.apply_translation([0.0, -0.1, 0.0])
    roof = trimesh.creation.box(extents=(GALLERY_LENGTH_M, 0.3, GALLERY_DEPTH_M))
    roof.apply_translation([0.0, GALLERY_HEIGHT_M + 0.15, 8.0])
    scene = Scene([Mesh(ground.vertices, ground.faces, name="ground"), Mesh(roof.vertices, roof.faces, name="roof")],
                  source="<gallery>")
    edge = 8.0 - GALLERY_DEPTH_M / 2
    cam = Camera((-9.0, EYE_HEIGHT_M, edge + 0.5), (9.0, 0.0, edge + 1.5), 50.0)
    return scene, cam


def cases():
    """(name, scene, camera) in order."""
    from snowcover import Camera, demo_scene, load
    from snowcover.demo import blocker_scene

    g, cam = gallery()
    yield "gallery 4 m up, from under its edge", g, cam
    s = blocker_scene(4.0)
    yield "roof 4 m up (ground from below)", s, Camera.orbit(s, **BELOW)
    s = demo_scene()
    yield "demo scene", s, Camera.orbit(s)
    for name in ("CesiumMilkTruck.glb", "tree_ez_ash_large_branches.ply", "tree_ez_ash_large.glb"):
        if (SHARED / name).is_file():
            s = load(SHARED / name)
            yield name, s, Camera.orbit(s)


def setups():
    from snowcover import SnowParams

    yield "defaults", SnowParams()
    yield "defaults, rim fixed", SnowParams(rim="fixed")
    yield "paper", SnowParams.paper()
    yield "defaults, noise off", SnowParams(exposure_noise=0.0)


def _seen(reference, shown):
    """validate.seen_figures' agreement and sheltered-shown-snowy for (k,) exposures."""
    agree = float(np.mean((reference >= SNOW) == (shown >= SNOW)))
    shelter = reference < SHELTER
    snowy = float(np.mean(shown[shelter] >= SNOW)) if shelter.any() else 0.0
    return {"agreement": agree, "sheltered_shown_snowy": snowy}


def side(solid: bool) -> None:
    """One JSON row per (scene, set-up) on stdout, with the code on sys.path."""
    import dataclasses
    import warnings

    warnings.simplefilter("ignore")
    from snowcover import Renderer, Scene
    from snowcover.snow import truth

    r = Renderer(SIZE)
    for name, scene, cam in cases():
        for label, params in setups():
            t = time.perf_counter()
            v = truth.validate(r, scene, cam, params, rays=RAYS)
            seconds = time.perf_counter() - t
            f = dict(v.figures)
            counted = ~np.isnan(v.reference)
            ref = v.reference[counted].astype(np.float64)
            if "seen" not in f:
                shown = r.render(scene, cam, params.replace(displacement="off")).exposure[counted]
                f["seen"] = _seen(ref, shown)
                f["sheltered_shown_snowy"] = _seen(ref, v.ours[counted])["sheltered_shown_snowy"]
                f["shelter_share"] = float(np.mean(ref < SHELTER))
            row = {"scene": name, "setup": label, "seconds": seconds, "figures": f}
            print(json.dumps(row), flush=True)
            cut = [m for m in scene.meshes if m.alpha_cutoff is not None]
            if solid and cut and label in ("defaults", "defaults, rim fixed"):
                quiet = params.replace(exposure_noise=0.0, displacement="off")
                frame = r.render(scene, cam, quiet)
                opaque = Scene([dataclasses.replace(m, alpha_cutoff=None) for m in scene.meshes])
                ref_solid = truth.reference_exposure(opaque, frame.position[counted], frame.normal[counted],
                                                     quiet.direction, quiet.fall_spread_deg, RAYS)
                fs = truth.figures(ref_solid, v.ours[counted])
                print(json.dumps({"scene": name, "setup": label, "solid": True, "figures": fs}), flush=True)
    r.release()


def run_side(src: Path, solid: bool) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=str(src))
    out = subprocess.run([sys.executable, __file__, "--side"] + (["--solid"] if solid else []), env=env,
                         capture_output=True, text=True, check=True, cwd=ROOT)
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def _cells(f):
    return [f"{f['agreement']:.1%}", f"{f['mae']:.4f}"] + [f"{f[k]['share']:.1%}, {f[k]['mae']:.3f}"
                                                       for k in ("open", "sheltered", "rim")]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--side", action="store_true", help="(internal) measure with the code on PYTHONPATH")
    ap.add_argument("--solid", action="store_true", help="(internal) also against cut-outs taken as solid")
    ap.add_argument("--before", default="/tmp/base/src", help="the code before (default /tmp/base/src)")
    a = ap.parse_args()
    if a.side:
        side(a.solid)
        return
    before = run_side(Path(a.before), solid=False)
    after = run_side(ROOT / "src", solid=True)
    key = lambda row: (row["scene"], row["setup"])
    b = {key(x): x for x in before}
    s = {key(x): x for x in after if x.get("solid")}
    n = {key(x): x for x in after if not x.get("solid")}

    print("### Item 4: the reference seen through cut-outs (the method: noise off)\n")
    print("| scene | rim | code | pixels | agreement | f_e MAE | open: share, MAE | sheltered: share, MAE | "
          "rim: share, MAE | rays cut short | validate s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for (scene, setup), row in n.items():
        if setup not in ("defaults", "defaults, rim fixed"):
            continue
        rim = row["figures"]["rim_mode"]
        variants = [("before", b.get((scene, setup))), ("after, cut-outs solid", s.get((scene, setup))), ("after", row)]
        for code, x in variants:
            if x is None:
                continue
            f = x["figures"]
            cut = f.get("cut_short_rays", "")
            secs = f"{x['seconds']:.1f}" if "seconds" in x else ""
            print(f"| {scene} | {rim} | {code} | {f['pixels']:,} | " + " | ".join(_cells(f)) + f" | {cut} | {secs} |")

    print("\n### Item 2: the method (noise off) and the picture a user sees (noise on)\n")
    print("Sheltered: pixels whose rays find less than a quarter of the sky (reference < 0.25); shown "
          "snowy: f_e >= 0.5.\n")
    print("| scene | set-up | code | agreement: method | agreement: seen | sheltered (< 0.25) | "
          "sheltered shown snowy: method | seen |")
    print("|---|---|---|---|---|---|---|---|")
    for (scene, setup), row in n.items():
        for code, x in (("before", b.get((scene, setup))), ("after", row)):
            if x is None:
                continue
            f = x["figures"]
            print(f"| {scene} | {setup} | {code} | {f['agreement']:.1%} | {f['seen']['agreement']:.1%} | "
                  f"{f['shelter_share']:.1%} | {f['sheltered_shown_snowy']:.1%} | "
                  f"{f['seen']['sheltered_shown_snowy']:.1%} |")


if __name__ == "__main__":
    main()
