"""snowcover: accumulated snow for any 3D scene (Ohlsson & Seipel 2004), headless or on a GPU.

    import snowcover
    scene = snowcover.load("scene.glb")
    camera = snowcover.Camera.orbit(scene, aspect=800 / 600)   # the image's width / height
    frame = snowcover.Renderer((800, 600)).render(scene, camera)
    frame.snow      # (600, 800) float32 in [0, 1]: where the snow lies

The public names are resolved when first used (a module ``__getattr__``), so that
``import snowcover`` loads neither moderngl nor trimesh: the renderer's GL and the file
readers come with ``Renderer`` and ``load``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

#: Public name -> the module (relative to this package) that defines it.
_PUBLIC = {
    "load": ".formats",
    "demo_scene": ".demo",
    "Scene": ".scene",
    "Mesh": ".scene",
    "Camera": ".camera",
    "SnowParams": ".params",
    "Renderer": ".renderer",
    "Engine": ".engine",
    "Frame": ".frame",
    "Snowfall": ".snowfall",
    "Timeline": ".snowfall",
    "SnowcoverError": ".errors",
    "__version__": "._version",
}

__all__ = ["load", "demo_scene", "Scene", "Mesh", "Camera", "SnowParams", "Renderer", "Engine", "Frame",
           "Snowfall", "Timeline", "SnowcoverError"]


#: Subpackages reached as attributes (``snowcover.photo.load``) without importing them first.
_SUBPACKAGES = ("photo",)


def __getattr__(name: str):
    if name in _SUBPACKAGES:
        return importlib.import_module(f".{name}", __name__)
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'snowcover' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value  # found once: later uses do not come here
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC) | set(_SUBPACKAGES))


if TYPE_CHECKING:  # what static tools see
    from ._version import __version__
    from .camera import Camera
    from .demo import demo_scene
    from .engine import Engine
    from .errors import SnowcoverError
    from .formats import load
    from .frame import Frame
    from .params import SnowParams
    from .renderer import Renderer
    from .scene import Mesh, Scene
    from .snowfall import Snowfall, Timeline
