"""Make the images in docs/ (run from the repository root: .venv/bin/python docs/make_images.py)."""

from pathlib import Path

import numpy as np
from PIL import Image

from snowcover import Camera, Renderer, SnowParams, demo_scene
from snowcover.demo import table_scene
from snowcover.geometry.refine import subdivide

DOCS = Path(__file__).parent


def method_comparison():
    """§4.1.2's floating snow: method 1 (left) and method 2 (right) at a table's sheltered edge."""
    scene = subdivide(table_scene(), 0.2)
    r = Renderer((480, 360))
    cam = Camera((2.6, 0.9, 1.6), (0.4, 0.1, 0.2), fov=50.0, near=0.05, far=30.0)
    images = [r.render(scene, cam, SnowParams(thickness=0.3, displacement=m)).image()
              for m in ("method1", "method2")]
    Image.fromarray(np.hstack(images)).save(DOCS / "method1_vs_method2.png")


def demo():
    r = Renderer((960, 640))
    scene = demo_scene()
    Image.fromarray(r.render(scene, Camera.orbit(scene, aspect=1.5)).image()).save(DOCS / "demo.png")


if __name__ == "__main__":
    method_comparison()
    demo()
