"""What a single view cannot see, measured: RGB-D views made inside and under sheltered scenes.

Run from the repository root:  .venv/bin/python docs/photo_shelter.py [unseen ...]
For the atrium, the arcade and the carport (snowcover.demo), from cameras at eye height in
the open, under the galleries and under the roof: the mesh path draws the scene with a
PhotoCamera (its depth along the axis is the RGB-D photo's, its plain picture the photo),
and the photo path makes a Shot of that RGB-D with the true up and draws it. On the pixels
both see whose normal is within 45° of up, the mesh path's snow (coverage >= 0.5) sorts
them into sheltered and open; printed: the share of the sheltered ones the photo path leaves
bare, and the share of the open ones it snows. Displacement and the noise are off, so the
two compare the occlusion alone. ``unseen``: the ways to compare (default "solid none";
"before" is the way before: --depth-model grid --unseen none).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from snowcover import SnowParams
from snowcover.demo import arcade_scene
from snowcover.demo.coarse import atrium_scene, carport_scene, porch_scene
from snowcover.renderer import Renderer

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from helpers import cv_look_at, mesh_and_photo_paths  # noqa: E402  (the tests' own two-path drawing)

SIZE = (480, 320)
FOCAL_PX = 300.0
EYE_M = 1.6
UP_FACING_COS = math.cos(math.radians(45.0))
QUIET = dict(displacement="off", inclination_noise=0.0, exposure_noise=0.0, diffuse_distortion=0.0,
             specular_distortion=0.0)
#: (scene maker, name, eye (x, z) metres at EYE_M, target (x, y, z) metres)
VIEWS = (
    (atrium_scene, "atrium, from the middle, north", (0.0, 0.0), (0.0, 2.0, -8.0)),
    (atrium_scene, "atrium, from the middle, east", (2.0, 1.0), (12.0, 1.5, 0.0)),
    (atrium_scene, "atrium, corner to corner", (-6.0, 3.0), (10.0, 2.0, -7.0)),
    (atrium_scene, "atrium, under the south gallery", (1.0, 6.5), (-2.0, 2.2, -3.0)),
    (arcade_scene, "arcade, from the yard", (0.0, 4.0), (0.0, 2.0, -8.0)),
    (arcade_scene, "arcade, from the yard, aslant", (5.0, 2.0), (-4.0, 1.5, -6.0)),
    (carport_scene, "carport, from outside", (5.0, 6.0), (0.0, 1.0, 0.0)),
    (carport_scene, "carport, under it", (0.3, -1.5), (2.0, 1.8, 5.0)),
    (porch_scene, "porch, from the garden", (2.0, 8.0), (0.0, 1.2, 0.0)),
    (porch_scene, "porch, under it, looking out", (-1.0, 0.8), (3.0, 1.6, 8.0)),
    (porch_scene, "porch, under it, along the wall", (-2.5, 1.0), (4.0, 1.4, 1.5)),
)
#: Views whose shelter the photo cannot show (its roof out of the frame): a single view's limit.
SILENT = (
    (arcade_scene, "arcade, under the gallery", (-2.0, -6.5), (3.0, 2.2, 4.0)),
    (atrium_scene, "atrium, under the gallery, looking down", (1.0, 6.5), (-2.0, 0.5, -3.0)),
    (arcade_scene, "arcade, under the gallery, looking down", (-2.0, -6.5), (3.0, 0.5, 4.0)),
    (carport_scene, "carport, under it, looking down", (0.3, -1.5), (2.0, 0.3, 5.0)),
)


def compare(renderer, scene, m, params, unseen="solid"):
    """(bare share of the sheltered, snowy share of the open, sheltered count, open count)."""
    w, h = SIZE
    K = np.array([[FOCAL_PX, 0.0, (w - 1) / 2], [0.0, FOCAL_PX, (h - 1) / 2], [0.0, 0.0, 1.0]])
    way = dict(unseen="none", model="grid") if unseen == "before" else dict(unseen=unseen)
    truth, got = mesh_and_photo_paths(renderer, scene, m, K, SIZE, params, **way)
    seen = truth.mask & got.mask & (truth.normal[..., 1] > UP_FACING_COS)
    sheltered, open_ = seen & (truth.snow < 0.5), seen & (truth.snow >= 0.5)
    snowy = got.snow >= 0.5
    return (float(np.mean(~snowy[sheltered])) if sheltered.any() else float("nan"),
            float(np.mean(snowy[open_])) if open_.any() else float("nan"), int(sheltered.sum()), int(open_.sum()))


def main(ways) -> None:
    params = SnowParams(**QUIET)
    scenes = {}
    with Renderer(SIZE) as r:
        for make_scene, name, (x, z), target in VIEWS + SILENT:
            scene = scenes.setdefault(make_scene, make_scene())
            m = cv_look_at((x, EYE_M, z), target)
            for way in ways:
                bare, snowy, ns, no = compare(r, scene, m, params, way)
                print(f"{name:42s} {way:6s}: sheltered bare {bare:6.1%} of {ns:6,}, open snowy {snowy:6.1%} "
                      f"of {no:6,} up-facing pixels")


if __name__ == "__main__":
    main(sys.argv[1:] or ["solid", "none", "before"])
