"""A colour key drawn into an image: swatches and their names in a strip below the picture,
so a figure says what its colours mean (validate's region.png). Pillow only, no GL."""

from __future__ import annotations

import math

import numpy as np

#: The key's layout, in pixels: a swatch's side, the gap from a swatch to its name, the
#: space between entries, the margin round the strip and the height of one row of entries.
SWATCH_PX, LABEL_GAP_PX, ENTRY_GAP_PX, MARGIN_PX, ROW_PX = 10, 4, 12, 4, 14
#: The strip's background and the colour of the names and the swatches' outlines (8-bit sRGB):
#: an outline, so a near-white swatch still shows on the white strip.
PAPER, INK = (255, 255, 255), (0, 0, 0)


def with_key(picture: np.ndarray, entries):
    """A PIL image: ``picture`` (H, W, 3) uint8 sRGB at the top left, and below it a key on
    white, a swatch and its name for each ``(name, (r, g, b))`` of ``entries``, the entries
    flowing left to right in rows as the width allows. Its size is (max(W, the widest entry),
    H + the key's height): the picture's own pixels are all kept, none drawn over."""
    from PIL import Image, ImageDraw, ImageFont

    h, w = picture.shape[:2]
    font = ImageFont.load_default()
    widths = [SWATCH_PX + LABEL_GAP_PX + math.ceil(font.getlength(name)) for name, _ in entries]
    width = max(w, max(widths) + 2 * MARGIN_PX)
    rows, x = [[]], MARGIN_PX
    for entry, entry_w in zip(entries, widths):  # a new row when the next entry would not fit
        if rows[-1] and x + entry_w > width - MARGIN_PX:
            rows.append([])
            x = MARGIN_PX
        rows[-1].append((entry, x))
        x += entry_w + ENTRY_GAP_PX
    image = Image.new("RGB", (width, h + 2 * MARGIN_PX + len(rows) * ROW_PX), PAPER)
    image.paste(Image.fromarray(np.ascontiguousarray(picture, np.uint8)), (0, 0))
    draw = ImageDraw.Draw(image)
    for i, row in enumerate(rows):
        y = h + MARGIN_PX + i * ROW_PX
        for (name, color), x in row:
            draw.rectangle([x, y, x + SWATCH_PX - 1, y + SWATCH_PX - 1], fill=tuple(color), outline=INK)
            draw.text((x + SWATCH_PX + LABEL_GAP_PX, y - 1), name, fill=INK, font=font)
    return image
