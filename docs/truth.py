"""The validation tables of docs/truth.md, and docs/twigs.png.

Run from the repository root:  .venv/bin/python docs/truth.py
For the demo scene, rooves at three heights over a ground (made in code) and every mesh in
../shared/scenes: `validate` (320x240, 64 rays a pixel through a 10° cone) with the paper's
fixed ring and with the rim that follows the blocker, in one run. Then the ash tree's
branches: the displaced depth against the branch's width, the paper's way and with the
support limit, and a picture of both.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from snowcover import Camera, Renderer, SnowParams, demo_scene, load
from snowcover.snow import derive
from snowcover.demo import blocker_scene
from snowcover.snow.truth import validate

SHARED = Path(__file__).resolve().parents[2] / "shared" / "scenes"
DOCS = Path(__file__).parent
BELOW = dict(elevation=-89.0, azimuth=0.0, fov=50.0)


def scenes():
    yield "demo scene", demo_scene(), {}
    for h in (0.5, 1.5, 4.0):
        yield f"roof {h:g} m up (ground from below)", blocker_scene(h), BELOW
    if SHARED.is_dir():
        for p in sorted(SHARED.iterdir()):
            if p.suffix.lower() in (".obj", ".ply", ".glb"):
                yield p.name, load(p), {}


def table(rays=64):
    r = Renderer((320, 240))
    print("| scene | rim | agreement | f_e MAE | open: share, MAE | sheltered: share, MAE | rim: share, MAE |")
    print("|---|---|---|---|---|---|---|")
    for name, scene, orbit in scenes():
        cam = Camera.orbit(scene, **orbit)
        for rim in ("fixed", "blocker"):
            f = validate(r, scene, cam, SnowParams(rim=rim, displacement="off"), rays=rays).figures
            cells = [f"{f[k]['share']:.1%}, {f[k]['mae']:.3f}" for k in ("open", "sheltered", "rim")]
            print(f"| {name} | {rim} | {f['agreement']:.1%} | {f['mae']:.4f} | " + " | ".join(cells) + " |")
        sys.stdout.flush()
    r.release()


def twigs():
    path = SHARED / "tree_ez_ash_large_branches.ply"
    if not path.is_file():
        return
    scene = load(path)
    mesh = scene.meshes[0]
    r = Renderer((480, 480))
    tm = trimesh.Trimesh(mesh.positions, mesh.faces, process=False)
    width = trimesh.proximity.thickness(tm, mesh.positions.astype(np.float64), normals=mesh.normals,
                                        method="ray")  # straight through the branch: its width
    print("\n| support | thickness | vertices with snow | depth / width: median | 95th percentile | deeper than wide |")
    print("|---|---|---|---|---|---|")
    for support in ("paper", "width"):
        params = SnowParams(support=support, slide="paper")
        vs = r.engine.vertex_snow(scene, params)[0]
        t = derive.thickness(scene, params)
        depth = t * np.linalg.norm(vs.offset, axis=1)
        snowy = (vs.snow > 0.5) & np.isfinite(width) & (width > 0)
        ratio = depth[snowy] / width[snowy]
        print(f"| {support} | {t:.2f} m | {snowy.sum()} | {np.median(ratio):.2f} | {np.percentile(ratio, 95):.2f} | "
              f"{np.mean(ratio > 1.0):.1%} |")
    lo, hi = mesh.bounds
    target = (lo + hi) / 2 + np.array([0.0, 0.3, 0.0]) * (hi - lo)
    cam = Camera((target[0] + 30.0, target[1] + 22.0, target[2] + 30.0), tuple(target), 35.0)
    images = [r.image(scene, cam, SnowParams(support=s, slide="paper")) for s in ("paper", "width")]
    Image.fromarray(np.hstack(images)).save(DOCS / "twigs.png")
    r.release()


if __name__ == "__main__":
    table()
    twigs()
