"""The README's LiDAR figure: one HDL-64E revolution over the demo scene seen from above,
coloured by label, the snowy scene beside its bare twin (``--no-snow``).

    .venv/bin/python docs/lidar_figure.py      # writes docs/images/lidar_demo.png

The demo's meshes are given SemanticKITTI classes (LABELS, as a ``--labels`` file would),
drawn in SemanticKITTI's own colours; accumulated snow (WADS' 111) is white. Points are
drawn lowest first, so a roof covers the ground under it, one square of POINT_PX each.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from snowcover import Engine, SnowParams
from snowcover.demo import demo_scene
from snowcover.export import snowy_meshes
from snowcover.lidar import SENSORS, Target, sensor_pose, sweep
from snowcover.lidar.labels import CLASSES

OUT = Path(__file__).resolve().parent / "images" / "lidar_demo.png"
#: Where the sensor stands, world units (y up), and its heading, degrees.
ORIGIN, YAW_DEG = (0.5, 1.8, 1.0), 0.0
#: The demo's meshes by SemanticKITTI class.
LABELS = {"terrain": "terrain", "house_walls": "building", "house_roof": "building", "chimney": "building",
          "door": "building", "steps": "building", "table": "other-object", "tree": "trunk",
          "conifer_trunk": "trunk", "conifer": "vegetation", "fence": "fence", "ramp_30deg": "other-structure",
          "board_60deg": "other-structure", "rock": "other-object", "ball": "other-object"}
#: SemanticKITTI's colour map (its semantic-kitti.yaml, there BGR), as RGB; snow white.
COLOURS = {72: (150, 240, 80), 50: (255, 200, 0), 99: (50, 255, 255), 71: (135, 60, 0), 70: (0, 175, 0),
           51: (255, 120, 50), 52: (255, 150, 0), 111: (255, 255, 255)}
#: The view: world x and z in [-HALF_M, HALF_M], PANEL_PX square a panel; each point a
#: square of POINT_PX; the background and text colours.
HALF_M, PANEL_PX, POINT_PX = 12.5, 560, 2
BACKGROUND, TEXT = (24, 26, 32), (230, 230, 235)
#: Height of the legend strip under the panels, pixels.
LEGEND_PX = 54


def panel(s, title: str) -> Image.Image:
    """One sweep seen from above: world +x to the right, world -z (north) up."""
    image = Image.new("RGB", (PANEL_PX, PANEL_PX), BACKGROUND)
    order = np.argsort(s.points[:, 1])  # lowest first
    p, label = s.points[order], s.label[order]
    scale = PANEL_PX / (2 * HALF_M)
    col = ((p[:, 0] + HALF_M) * scale).astype(int)
    row = ((p[:, 2] + HALF_M) * scale).astype(int)
    inside = (col >= 0) & (col < PANEL_PX - POINT_PX) & (row >= 0) & (row < PANEL_PX - POINT_PX)
    pixels = np.asarray(image).copy()
    rgb = np.array([COLOURS.get(int(k), (128, 128, 128)) for k in label], np.uint8)
    for dy in range(POINT_PX):
        for dx in range(POINT_PX):
            pixels[row[inside] + dy, col[inside] + dx] = rgb[inside]
    image = Image.fromarray(pixels)
    draw = ImageDraw.Draw(image)
    sx, sz = (ORIGIN[0] + HALF_M) * scale, (ORIGIN[2] + HALF_M) * scale
    draw.ellipse([sx - 5, sz - 5, sx + 5, sz + 5], outline=(255, 60, 60), width=2)
    draw.text((10, 8), title, fill=TEXT)
    return image


def legend(width: int) -> Image.Image:
    strip = Image.new("RGB", (width, LEGEND_PX), BACKGROUND)
    draw = ImageDraw.Draw(strip)
    x = 10
    for k, rgb in COLOURS.items():
        draw.rectangle([x, 12, x + 12, 24], fill=rgb)
        name = f"{k} {CLASSES[k]}"
        draw.text((x + 18, 12), name, fill=TEXT)
        x += 24 + int(draw.textlength(name))
    draw.text((10, 34), "red ring: the sensor (1.8 m up); labels: SemanticKITTI, 111 from WADS", fill=TEXT)
    return strip


def main() -> None:
    scene = demo_scene()
    number = {name: k for k, name in CLASSES.items()}
    labels = [number[LABELS[m.name]] for m in scene.meshes]
    with Engine() as engine:  # no picture: no image size
        snowy = Target(snowy_meshes(engine, scene, SnowParams()), labels)
    sensor, pose = SENSORS["hdl64"], sensor_pose(ORIGIN, YAW_DEG)
    with_snow, bare = sweep(snowy, sensor, pose), sweep(Target.bare(scene, labels=labels), sensor, pose)
    shares = f"{np.mean(with_snow.label == 111):.0%} of the returns accumulated snow"
    left = panel(with_snow, f"snowy: {len(with_snow):,} returns, {shares}")
    right = panel(bare, f"--no-snow: {len(bare):,} returns")
    figure = Image.new("RGB", (2 * PANEL_PX + 8, PANEL_PX + LEGEND_PX), BACKGROUND)
    figure.paste(left, (0, 0))
    figure.paste(right, (PANEL_PX + 8, 0))
    figure.paste(legend(figure.width), (0, PANEL_PX))
    OUT.parent.mkdir(exist_ok=True)
    figure.quantize(colors=64).save(OUT, optimize=True)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1024:.0f} KB; {sensor.name}, {len(with_snow):,} returns)")


if __name__ == "__main__":
    main()
