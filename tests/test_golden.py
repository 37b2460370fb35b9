"""A few small golden images, compared with a tolerance (llvmpipe only).

Regenerate after an intended change of the look with
    SNOWCOVER_UPDATE_GOLDEN=1 .venv/bin/pytest tests/test_golden.py
and look at the new PNGs before committing them.
"""

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from snowcover import Camera, SnowParams, demo_scene
from snowcover.demo import slope_scene, table_scene
from snowcover.geometry.refine import subdivide

GOLDEN = Path(__file__).parent / "golden"
#: A pixel differs when any channel is off by more than this, 8-bit levels.
PIXEL_TOLERANCE = 6
#: Share of pixels allowed to differ (rasterisation and rounding across Mesa builds).
MAX_DIFFERING = 0.01

# The first four were made with the forward pass, before the deferred one existed: they
# pin that the forward path (the paper's) with two noise lookups did not change. The
# "_deferred" ones pin the defaults.
FORWARD = SnowParams(shading="forward", noise_lookups=2)
CASES = {
    "demo": (demo_scene, dict(), FORWARD),
    "demo_deferred": (demo_scene, dict(), SnowParams()),
    "table": (table_scene, dict(elevation=35.0, azimuth=20.0),
              FORWARD.replace(ring_radius=0.3, displacement="off")),
    "table_deferred": (table_scene, dict(elevation=35.0, azimuth=20.0),
                       SnowParams(ring_radius=0.3, displacement="off")),
    "table_method2": (lambda: subdivide(table_scene(), 0.25), dict(elevation=30.0, azimuth=20.0),
                      SnowParams(displacement="method2", thickness=0.25)),
    "slope45_wind": (lambda: slope_scene(45.0), dict(elevation=40.0),
                     FORWARD.replace(direction=(0.3, -1.0, 0.2), seed=11, cube_map_normalize=True)),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_golden(renderer, name):
    if "llvmpipe" not in renderer.info["renderer"]:
        pytest.skip("golden images are made with Mesa llvmpipe")
    make, orbit, params = CASES[name]
    scene = make()
    renderer.resize((128, 96))
    frame = renderer.render(scene, Camera.orbit(scene, aspect=128 / 96, **orbit), params)
    image = frame.image()
    path = GOLDEN / f"{name}.png"
    if os.environ.get("SNOWCOVER_UPDATE_GOLDEN") == "1":
        Image.fromarray(image).save(path)
    expected = np.asarray(Image.open(path).convert("RGB"))
    diff = np.abs(image.astype(int) - expected.astype(int)).max(axis=-1)
    assert np.mean(diff > PIXEL_TOLERANCE) <= MAX_DIFFERING, f"{name}: {np.mean(diff > PIXEL_TOLERANCE):.3%} differ"
