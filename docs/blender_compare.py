"""docs/blender_truck.png: the milk truck exported with --bake and rendered by Blender (its
stock glTF importer, Cycles, headless) beside snowcover's own render of about the same view.

Run from the repository root (needs blender on PATH and ../shared/scenes):
    .venv/bin/python docs/blender_compare.py
"""

import math
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from snowcover import Camera, Renderer, load
from snowcover.cli import main

ROOT = Path(__file__).resolve().parents[1]
TRUCK = ROOT.parent / "shared" / "scenes" / "CesiumMilkTruck.glb"
#: The Blender script's camera: centre + this direction (Blender's axes, z up) x 1.1 the
#: scene's diagonal; Blender's default lens (50 mm on a 36 mm sensor) at 480x360.
BLENDER_DIRECTION, BLENDER_DISTANCE, SIZE = (0.57, -0.82, 0.42), 1.1, (480, 360)


def main_():
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "truck.glb"
        main(["export", str(TRUCK), "-o", str(out), "--bake"])
        picture = Path(tmp) / "blender.png"
        subprocess.run(["blender", "-b", "--factory-startup", "--python", str(ROOT / "tests" / "clients" /
                        "blender_import.py"), "--", str(out), str(out) + ".json", str(picture)],
                       check=True, capture_output=True)
        blender = np.asarray(Image.open(picture).convert("RGB"))
    scene = load(TRUCK)
    lo, hi = scene.bounds
    centre, size = (lo + hi) / 2, float(np.linalg.norm(hi - lo))
    bx, by, bz = BLENDER_DIRECTION
    direction = np.array([bx, bz, -by])  # Blender (x, y, z) is (x, -z, y) here
    eye = centre + direction * size * BLENDER_DISTANCE
    fov = math.degrees(2 * math.atan(math.tan(math.atan(18 / 50)) * SIZE[1] / SIZE[0]))
    ours = Renderer(SIZE).image(scene, Camera(tuple(eye), tuple(centre), fov))
    Image.fromarray(np.hstack([ours, blender])).save(ROOT / "docs" / "blender_truck.png")


if __name__ == "__main__":
    main_()
