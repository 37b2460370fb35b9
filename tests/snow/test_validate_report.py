"""validate's report reads on its own: which sign of the bias is too much snow, and a
region.png whose key, drawn in the image, names its colours (as docs/truth.md does)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from snowcover.snow.truth import Validation, figures, report, write

#: region.png's colours as docs/truth.md names them (8-bit sRGB).
OPEN, SHELTERED, RIM, NOT_COUNTED = (235, 235, 245), (40, 40, 60), (230, 150, 40), (90, 90, 90)
#: Pixels of one colour a swatch of the key shows at least (a 10 px square, its outline off).
SWATCH_PIXELS = 50


def _validation(region: np.ndarray) -> Validation:
    """A Validation of the map ``region`` (H, W): open pixels shown a little under the rays
    (too little snow), rim pixels a lot over them (too much), sheltered ones exact."""
    ref = np.where(region == 0, 1.0, np.where(region == 1, 0.0, 0.5)).astype(np.float32)
    ours = np.where(region == 0, 0.9, np.where(region == 1, 0.0, 0.8)).astype(np.float32)
    counted = region >= 0
    ref[~counted], ours[~counted] = np.nan, np.nan
    f = figures(ref[counted], ours[counted])
    f.update(rays_per_pixel=8, fall_spread_deg=10.0, rim_mode="blocker", size=list(region.shape[::-1]))
    return Validation(f, ref, ours, ours - ref, region.astype(np.int8))


def _quarters(h: int, w: int) -> np.ndarray:
    region = np.full((h, w), -1, np.int8)
    region[: h // 2, : w // 2], region[: h // 2, w // 2:], region[h // 2:, : w // 2] = 0, 1, 2
    return region


def test_the_report_says_which_sign_of_the_bias_is_too_much_snow():
    lines = report(_validation(_quarters(20, 30)), "quarters.glb")
    assert any("+ is too much snow" in line and "- too little" in line for line in lines)
    by_region = {line.split()[0]: line for line in lines if "bias" in line and "of pixels" in line}
    assert by_region["open"].endswith("bias -0.1000 (too little snow)")
    assert by_region["rim"].endswith("bias +0.3000 (too much snow)")
    assert by_region["sheltered"].endswith("bias +0.0000 (none)")


@pytest.mark.parametrize("h, w", [(120, 160), (24, 32)])
def test_region_png_carries_a_key_of_its_colours(tmp_path, h, w):
    region = _quarters(h, w)
    write(_validation(region), tmp_path / "val")
    with Image.open(tmp_path / "val" / "region.png") as im:
        pixels = np.asarray(im.convert("RGB")).astype(int)
    palette = np.array([OPEN, SHELTERED, RIM, NOT_COUNTED])
    np.testing.assert_array_equal(pixels[:h, :w], palette[np.where(region < 0, 3, region)])  # the map, whole
    key = pixels[h:]
    assert len(key) > 0, "no key below the map"
    for color in palette:  # a swatch of every colour, even where the map is narrower than the key
        assert np.all(key == color, axis=-1).sum() >= SWATCH_PIXELS, color
    assert np.all(key < 80, axis=-1).sum() > SWATCH_PIXELS  # dark names next to them
    assert pixels.shape[1] >= w
