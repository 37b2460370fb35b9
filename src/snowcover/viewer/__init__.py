"""The interactive viewer: the same renderer and passes as ``snowcover render``, in a window.

    app.py     Viewer and ``view``: the orbit, the view modes, the snowfall's clock
    panel.py   the parameter panel (Dear ImGui), one widget per SnowParams field
    window.py  the window (moderngl-window on pyglet) or its headless EGL stand-in
    brush.py   the footprint brush (§8), pressing snow away into the control map
"""

from .app import Viewer, view

__all__ = ["Viewer", "view"]
