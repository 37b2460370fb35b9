"""snowcover: accumulated snow for any 3D scene (Ohlsson & Seipel 2004), headless or on a GPU.

    import snowcover
    scene = snowcover.load("scene.glb")
    camera = snowcover.Camera.orbit(scene, aspect=800 / 600)   # the image's width / height
    frame = snowcover.Renderer((800, 600)).render(scene, camera)
    frame.snow      # (600, 800) float32 in [0, 1]: where the snow lies
"""

from .camera import Camera
from .demo import demo_scene
from .errors import SnowcoverError
from .frame import Frame
from .io import load
from .params import SnowParams
from .renderer import Renderer
from .scene import Mesh, Scene

__all__ = ["load", "demo_scene", "Scene", "Mesh", "Camera", "SnowParams", "Renderer", "Frame",
           "SnowcoverError"]
__version__ = "0.1.0"
