"""Derived values: what the parameters mean for one scene, without a GPU.

SnowParams leaves a few values to the scene (``None``: automatic): the snow's thickness,
the ring's radius, the noise's tile. They follow from the scene's bounds, the params and
the sky's view (the occlusion map's projection, camera.SkyView), and nothing else, so the
renderer, export, the viewer, data sets and bench all ask here. No GL, no trimesh.
"""

from __future__ import annotations

import math

from ..errors import ParamError
from ..params import (AUTO_NOISE_TILE_FRACTION, AUTO_RING_RADIUS_FRACTION, AUTO_THICKNESS_FRACTION,
                     SnowParams)

#: Largest image side accepted, pixels (GL_MAX_RENDERBUFFER_SIZE is at least this on
#: every driver we target; llvmpipe allows 16384).
MAX_IMAGE_SIDE = 16384
#: Widest rim a blocker rim may reach, occlusion-map texels (its ring then samples this far out).
MAX_BLOCKER_RING_TEXELS = 128
#: Most GPU memory the §6 packed ring textures may take, bytes (RGBA float32 per block).
MAX_PACKED_RING_BYTES = 2 * 1024 ** 3
#: Shortest noise tile, world units (a zero tile would mean an infinite frequency).
MIN_NOISE_TILE = 1e-30


def check_image_size(size, what: str = "image size") -> tuple[int, int]:
    """(width, height) as ints, or a ParamError naming ``what`` when a side is outside
    [1, MAX_IMAGE_SIDE] pixels."""
    w, h = (int(v) for v in size)
    if not (1 <= w <= MAX_IMAGE_SIDE and 1 <= h <= MAX_IMAGE_SIDE):
        raise ParamError(f"{what} {w}x{h} is out of range [1, {MAX_IMAGE_SIDE}] pixels a side")
    return w, h


def check_limits(params: SnowParams) -> None:
    """Refuse, before any work, parameter combinations too big for the GPU's memory."""
    if params.packed_ring and params.ring_samples > 0:
        need = params.map_size ** 2 * 16 * ((params.ring_samples + 3) // 4)
        if need > MAX_PACKED_RING_BYTES:
            raise ParamError(f"packed_ring with map_size {params.map_size} and {params.ring_samples} "
                             f"ring samples needs {need / 1024 ** 3:.1f} GB of textures (limit "
                             f"{MAX_PACKED_RING_BYTES / 1024 ** 3:.0f} GB); use a smaller map or "
                             "fewer samples")


def sky_view(scene, params: SnowParams, pose=None):
    """The occlusion map's projection (camera.SkyView) along ``params.direction``, fitted to
    the scene's vertices, or to ``pose.sky_points`` (a snowfall's: everywhere its meshes go)."""
    from ..camera import SkyView

    points = scene.all_positions() if pose is None or pose.sky_points is None else pose.sky_points
    return SkyView.fit(points, params.direction)


def thickness(scene, params: SnowParams) -> float:
    """Snow depth where f_p = 1, world units: 0 without displacement, else params.thickness
    or AUTO_THICKNESS_FRACTION of the scene's radius."""
    if params.displacement == "off":
        return 0.0
    if params.thickness is not None:
        return params.thickness
    return AUTO_THICKNESS_FRACTION * scene.radius


def noise_frequency(scene, params: SnowParams) -> float:
    """Base-octave noise tiles per world unit: 1 / params.noise_tile, or of
    AUTO_NOISE_TILE_FRACTION of the scene's radius."""
    tile = params.noise_tile if params.noise_tile is not None else AUTO_NOISE_TILE_FRACTION * scene.radius
    return 1.0 / max(tile, MIN_NOISE_TILE)


def ring_radius(params: SnowParams, view) -> float:
    """The ring radius, world units: params.ring_radius, or AUTO_RING_RADIUS_FRACTION of the
    larger side of the occlusion map's footprint (``view``: its camera.SkyView)."""
    if params.ring_radius is not None:
        return params.ring_radius
    return AUTO_RING_RADIUS_FRACTION * max(view.extent)


def ring_reach(params: SnowParams, view) -> float:
    """World radius of the ring's offsets: the ring radius for the paper's fixed rim; for
    rim = blocker the widest rim searched: the scene's depth seen from the sky × tan(fall
    spread), at least the ring radius, at most MAX_BLOCKER_RING_TEXELS map texels."""
    radius = ring_radius(params, view)
    if params.rim != "blocker":
        return radius
    texel = max(view.extent) / params.map_size
    tall = view.depth_range * math.tan(math.radians(params.fall_spread_deg))
    return max(radius, min(tall, MAX_BLOCKER_RING_TEXELS * texel))


def resolved(scene, params: SnowParams, pose=None) -> dict:
    """Every derived value for ``scene``, world units: thickness, ring_radius, ring_reach,
    noise_frequency (tiles per world unit)."""
    view = sky_view(scene, params, pose)
    return {"thickness": thickness(scene, params), "ring_radius": ring_radius(params, view),
            "ring_reach": ring_reach(params, view), "noise_frequency": noise_frequency(scene, params)}
