"""The viewer's window: moderngl-window on pyglet, or its headless EGL window.

Optional parts load here and fail with what to install; without a display the error says
how to draw without one.
"""

from __future__ import annotations

import os

from ..errors import GLError

DISPLAY_HINT = ("no display to open a window on: give --frames N --screenshot FILE to draw "
                "without one (through EGL), run it under a virtual display (xvfb-run -a "
                "snowcover view ...), or use 'snowcover render' for headless images")
#: The window classes of moderngl-window: a real window (pyglet), or an offscreen
#: framebuffer in a standalone EGL context, for scripted frames on a machine without a display.
WINDOW_CLASS = "moderngl_window.context.pyglet.Window"
HEADLESS_WINDOW_CLASS = "moderngl_window.context.headless.Window"


def _headless_keys():
    """moderngl-window's headless window names no keys; the viewer's own are given codes
    here so its handlers (and scripts driving them) work the same without a window system."""
    from moderngl_window.context.base import BaseKeys

    names = ["ESCAPE", "R", "F", "P", "H", "S", "C"] + [f"NUMBER_{i}" for i in range(1, 8)]
    return type("HeadlessKeys", (BaseKeys,), {n: i + 1 for i, n in enumerate(names)})


def has_display() -> bool:
    """Whether a window system is reachable by name (X11's DISPLAY or Wayland's)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_toolkit() -> None:
    """MissingExtra (extras.require) when moderngl-window or imgui-bundle is missing."""
    from ..extras import require

    require("viewer")
    require("panel")


def open_window(size, headless: bool):
    """A moderngl-window window of ``size`` (width, height) with an OpenGL 3.3 context:
    a real one (pyglet), or with ``headless`` an offscreen framebuffer in a standalone EGL
    context. GLError with what to do when neither can be had."""
    check_toolkit()
    import moderngl_window as mglw
    from moderngl_window.conf import settings

    settings.WINDOW.update({"class": HEADLESS_WINDOW_CLASS if headless else WINDOW_CLASS,
                            "gl_version": (3, 3), "size": tuple(size), "title": "snowcover",
                            "vsync": False, "resizable": True, "aspect_ratio": None,
                            "samples": 0, "backend": "egl" if headless else None})
    from ..gl.context import release_headless_current

    if not headless:
        release_headless_current()
    try:
        window = mglw.create_window_from_settings()
    except Exception as e:  # pyglet raises its own NoSuchDisplayException and friends
        if headless:
            from ..gl.context import NO_GL_HINT

            raise GLError(f"no OpenGL 3.3 context through EGL ({str(e).strip() or type(e).__name__}): "
                          f"{NO_GL_HINT}") from e
        text = str(e).strip() or type(e).__name__
        if "display" in text.lower() or "connect to" in text.lower():
            shown = os.environ.get("DISPLAY")  # pyglet's own text says "None" either way
            detail = f"cannot connect to display {shown}" if shown else "DISPLAY is not set"
            raise GLError(f"{DISPLAY_HINT} ({detail})") from e
        raise GLError(f"cannot open an OpenGL 3.3 window ({text}): {DISPLAY_HINT}") from e
    if headless:
        window.keys = _headless_keys()
    return window
