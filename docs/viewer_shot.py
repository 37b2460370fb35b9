"""Take docs/viewer.png: the viewer with its panel (run under a display, e.g. xvfb-run -a)."""

from pathlib import Path

from PIL import Image

from snowcover import demo_scene
from snowcover.viewer import Viewer

v = Viewer(demo_scene(), size=(1100, 700), ui=True)
for _ in range(3):
    v.frame()
v.draw_scene()
v._panel()
Image.fromarray(v.screenshot()).save(Path(__file__).parent / "viewer.png")
v.close()
