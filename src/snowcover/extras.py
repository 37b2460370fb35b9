"""The optional parts, and the one way a missing one is said.

The base install draws, exports GLB, PLY and OBJ, and makes data sets; everything else
needs a package one of pyproject.toml's extras installs. Each such need is one row of
:data:`OPTIONAL` (what needs it, the module imported, the package, the extra), and every
site imports its package through :func:`require`, which raises one
:class:`~snowcover.errors.MissingExtra` naming the extra and what needs it (and the file,
where there is one). tests/test_extras.py holds the table to pyproject.toml.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass

from .errors import MissingExtra


@dataclass(frozen=True)
class Optional:
    """One need of an optional package. module: what is imported (its top-level name);
    package: the distribution pip installs, as pyproject.toml names it; extra: the extra
    that installs it (``snowcover[extra]``); what: what needs it, in a message; instead:
    what a user can do without it (None: nothing to say); loads: the module of another
    package that uses it, imported after it (None: ``module`` itself is used)."""

    module: str
    package: str
    extra: str
    what: str
    instead: str | None = None
    loads: str | None = None


#: Every optional need, by name.
OPTIONAL = {
    "validate": Optional("embreex", "embreex", "truth", "validate's rays to the sky (Embree)",
                         loads="trimesh.ray.ray_pyembree"),
    "lidar": Optional("embreex", "embreex", "lidar", "the LiDAR's rays (Embree)", loads="trimesh.ray.ray_pyembree"),
    "las": Optional("laspy", "laspy", "lidar", "writing LAS files"),
    "usd": Optional("pxr", "usd-core", "usd", "writing USD"),
    "mp4": Optional("imageio_ffmpeg", "imageio-ffmpeg", "video", "an MP4 (imageio's ffmpeg plugin)",
                    "or write a .gif, or a folder of PNGs"),
    "atlas": Optional("xatlas", "xatlas", "bake", "baking a mesh without a texture layout (an atlas)"),
    "ray": Optional("ray", "ray", "cluster", "--ray"),
    "exr": Optional("OpenEXR", "openexr", "photo", "reading OpenEXR depth"),
    "tiff": Optional("tifffile", "tifffile", "photo", "reading TIFF depth"),
    "up": Optional("skimage", "scikit-image", "photo", "finding up in a photo (RANSAC)"),
    "phone": Optional("pillow_heif", "pillow-heif", "photo", "reading a HEIF/HEIC photo and its depth"),
    "colmap": Optional("pycolmap", "pycolmap", "capture", "reading a camera capture"),
    "tsdf": Optional("open3d", "open3d-cpu", "capture", "TSDF fusion"),
    "drive": Optional("open3d", "open3d-cpu", "drive", "a drive's TSDF fusion"),
    "splat": Optional("gsply", "gsply", "splat", "reading and writing compressed PLY and SPZ splats"),
    "spz4": Optional("zstandard", "zstandard", "splat", "reading an SPZ 4 (NGSP) splat"),
    "viewer": Optional("moderngl_window", "moderngl-window", "view", "the viewer's window"),
    "panel": Optional("imgui_bundle", "imgui-bundle", "view", "the viewer's panel"),
}


def missing(name: str, path=None, cause: str | None = None) -> MissingExtra:
    """The MissingExtra of need ``name`` (a key of OPTIONAL), naming ``path`` if given;
    ``cause``: why an installed package did not load."""
    need = OPTIONAL[name]
    return MissingExtra(need.what, need.package, need.extra, path=path, cause=cause, instead=need.instead)


def require(name: str, path=None):
    """The module of need ``name`` (a key of OPTIONAL; its ``loads`` where it names one),
    imported; or its MissingExtra, naming ``path`` if given: not installed, or installed
    and not loading (a library of the system missing), said with the import's own words."""
    need = OPTIONAL[name]
    try:
        module = importlib.import_module(need.module)
        return module if need.loads is None else importlib.import_module(need.loads)
    except ImportError as e:
        installed = e.name != need.module and importlib.util.find_spec(need.module) is not None
        raise missing(name, path, cause=str(e) if installed else None) from e

