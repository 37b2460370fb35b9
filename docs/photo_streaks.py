"""The stereo motorcycle's snow before and after the depth model follows the surface (issue 35):
docs/images/photo_streaks.png, the tank and the floor under the bike, the way before
(--depth-model grid --unseen none) above the defaults.

Run from the repository root:  .venv/bin/python docs/photo_streaks.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image
from skimage.data import stereo_motorcycle

from snowcover import SnowParams
from snowcover.formats.depth import depth_from_disparity
from snowcover.photo.composite import fill_seams, snowy_photo
from snowcover.photo.edges import DepthSteps
from snowcover.photo.shot import make
from snowcover.renderer import Renderer

#: The calibration of the down-sampled images, from stereo_motorcycle's docstring: focal length,
#: principal point and doffs in pixels, baseline in metres.
FOCAL_PX, CX_PX, CY_PX, DOFFS_PX, BASELINE_M = 994.978, 311.193, 254.877, 31.086, 0.193001
#: (left, top, right, bottom) pixels of the crop: the tank, the seat and the floor under the bike.
CROP = (100, 130, 700, 470)
OUT = Path(__file__).resolve().parent / "images" / "photo_streaks.png"


def main() -> None:
    image, _, disparity = stereo_motorcycle()
    depth = depth_from_disparity(disparity, FOCAL_PX, BASELINE_M, DOFFS_PX)
    K = np.array([[FOCAL_PX, 0.0, CX_PX], [0.0, FOCAL_PX, CY_PX], [0.0, 0.0, 1.0]])
    steps = DepthSteps(relative=0.0, disparity_fb=FOCAL_PX * BASELINE_M)   # as the command takes --disparity
    rows = []
    with Renderer((image.shape[1], image.shape[0])) as r:
        for model, unseen in (("grid", "none"), ("surface", "solid")):
            shot = make(image, depth, K, "auto", model=model, unseen=unseen, steps=steps)
            frame = fill_seams(r.render(shot.scene, shot.camera, SnowParams(thickness=0.05)), shot.depth, shot.stride)
            rows.append(np.asarray(Image.fromarray(snowy_photo(frame, image)).crop(CROP)))
    Image.fromarray(np.concatenate(rows)).resize((CROP[2] - CROP[0], 2 * (CROP[3] - CROP[1]))).quantize(256).save(OUT, optimize=True)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
