"""Make docs/snowfall_three_times.png and docs/snowfall.gif: a snowfall over the demo scene
with a cart that stands in the open for the first hour, then drives off.

Run from the repository root:  .venv/bin/python docs/snowfall_images.py
"""

from pathlib import Path

import numpy as np
import trimesh
from PIL import Image, ImageDraw

from snowcover import Camera, Mesh, Renderer, Scene, SnowParams, demo_scene
from snowcover.geometry.refine import subdivide
from snowcover.snowfall.fall import Snowfall
from snowcover.snowfall.timeline import Timeline
from snowcover.video import animate

DOCS = Path(__file__).parent
TIMELINE = {"duration_h": 3.0, "rate_m_per_h": 0.05, "cover_h": 1.0, "step_h": 0.05,
            "move": [{"mesh": "cart", "keys": [{"t_h": 0.0, "translate": [0, 0, 0]},
                                               {"t_h": 1.0, "translate": [0, 0, 0]},
                                               {"t_h": 1.15, "translate": [0, 0, 5.5]}]}]}
TIMES_H = (0.8, 1.4, 3.0)


def scene() -> Scene:
    """The demo scene, its terrain split finer (the cart's patch is as sharp as the ground's
    tessellation), and a cart: a box on the open ground east of the house."""
    demo = demo_scene()
    cart = trimesh.creation.box(extents=(1.6, 1.0, 2.6))
    cart.apply_translation([4.5, 0.9, -1.0])
    meshes = [subdivide(Scene([m]), 0.2).meshes[0] if m.name == "terrain" else m for m in demo.meshes]
    return Scene(meshes + [Mesh(cart.vertices, cart.faces, colors=(0.55, 0.1, 0.08, 1.0), name="cart")],
                 source="<demo + cart>")


def main():
    s = scene()
    timeline = Timeline.from_dict(TIMELINE)
    params = SnowParams()
    r = Renderer((480, 360))
    cam = Camera.orbit(s, azimuth=70, elevation=35)
    fall = Snowfall(s, timeline, params)
    images = []
    for t in TIMES_H:
        fall.run(r.engine, t)
        im = Image.fromarray(r.image(s, cam, params, instant=fall.instant()))
        ImageDraw.Draw(im).text((10, 8), f"{t:g} h", fill=(20, 20, 30))
        images.append(np.asarray(im))
    Image.fromarray(np.hstack(images)).save(DOCS / "snowfall_three_times.png")
    r.resize((320, 240))
    animate(s, DOCS / "snowfall.gif", r, params, timeline, frames=24, fps=8, orbit={"azimuth": 70, "elevation": 35})
    r.release()


if __name__ == "__main__":
    main()
