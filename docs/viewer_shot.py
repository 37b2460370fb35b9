"""Take docs/viewer.png: the viewer with its panel (run from the repository root; needs no
display: the screenshot of `snowcover view --frames N` includes the panel unless --no-ui)."""

from pathlib import Path

from snowcover import demo_scene
from snowcover.viewer import view

view(demo_scene(), size=(1100, 700), frames=3, screenshot=Path(__file__).parent / "viewer.png", ui=True,
     headless=True)
