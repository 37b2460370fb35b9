"""Gaussian splats as scenes: read, snowed where the sky reaches, drawn, written back.

    read_splat(path, up)   a .ply (3DGS or PlayCanvas' compressed layout) or .spz file
    splat_from_scene(...)  flat Gaussians sampled on a mesh scene (a splat with a known truth)
    splat_snow(engine, scene, params) -> SplatSnow   each Gaussian's terms, the snow Gaussians

(the snowy splat is written as .ply, .spz or .glb by snowcover.formats.splat.write_splat)

A SplatScene goes where a Scene goes: Renderer.render draws it through the splat pass
(passes/splat.py), and the commands read it as they read a mesh file.
"""

from .gaussians import Gaussians, SplatScene, is_splat_scene
from .make import splat_from_scene
from .read import read_splat

__all__ = ["Gaussians", "SplatScene", "is_splat_scene", "read_splat", "splat_from_scene", "splat_snow"]


def __getattr__(name):
    if name == "splat_snow":  # (GL: loaded when asked for)
        from .draw import snow

        return snow
    raise AttributeError(name)
