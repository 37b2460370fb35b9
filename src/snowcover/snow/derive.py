"""Derived values: what the parameters mean for one scene, without a GPU.

SnowParams leaves a few values to the scene (``None``: automatic): the snow's thickness,
the ring's radius, the noise's tile. They follow from the scene's bounds, the params and
the sky's view (the occlusion map's projection, camera.SkyView), and nothing else. A draw
makes them once, as a frozen :class:`Derived` (``derive``), and hands that to every maker
and pass; the functions below are its parts, for callers that want one value (the panel's
ranges, a data set's record). No GL, no trimesh.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ParamError
from ..params import (AUTO_NOISE_TILE_FRACTION, AUTO_RING_RADIUS_FRACTION, DEFAULT_SNOW_DEPTH_M,
                     SnowParams)

#: Largest image side accepted, pixels (GL_MAX_RENDERBUFFER_SIZE is at least this on
#: every driver we target; llvmpipe allows 16384).
MAX_IMAGE_SIDE = 16384
#: Widest rim a blocker rim may reach, occlusion-map texels (its ring then samples this far out).
MAX_BLOCKER_RING_TEXELS = 128
#: Shortest noise tile, world units (a zero tile would mean an infinite frequency).
MIN_NOISE_TILE = 1e-30


def check_image_size(size, what: str = "image size") -> tuple[int, int]:
    """(width, height) as ints, or a ParamError naming ``what`` when a side is outside
    [1, MAX_IMAGE_SIDE] pixels."""
    w, h = (int(v) for v in size)
    if not (1 <= w <= MAX_IMAGE_SIDE and 1 <= h <= MAX_IMAGE_SIDE):
        raise ParamError(f"{what} {w}x{h} is out of range [1, {MAX_IMAGE_SIDE}] pixels a side")
    return w, h


@dataclass(frozen=True)
class Derived:
    """What the params mean for one scene and one occlusion map, made once per draw.

    thickness: snow depth where f_p = 1, world units (0 without displacement);
    ring_radius: the ring's radius, world units; ring_reach: how far its offsets reach,
    world units (the radius, or a blocker rim's widest); noise_frequency: base-octave noise
    tiles per world unit; packed_ring: whether the ring's depths are packed four to a texel
    (§6: packed_ring asked, a ring to pack, the paper's fixed rim); rim_blocker: whether the
    ring follows the blocker's height (rim = "blocker" with a ring); limited: whether
    method 1's depth is limited by the slope or the support's width.
    """

    thickness: float
    ring_radius: float
    ring_reach: float
    noise_frequency: float
    packed_ring: bool
    rim_blocker: bool
    limited: bool

    @property
    def limit_depth(self) -> float | None:
        """The depth the slope and support limits compare with, world units, or None where
        they are off (then the thickness does not matter to the per-vertex snow)."""
        return self.thickness if self.limited else None


def derive(scene, params: SnowParams, view=None, pose=None) -> Derived:
    """The Derived values of ``scene`` under ``params``; ``view``: the occlusion map's
    projection (camera.SkyView; None: fitted here, as ``sky_view``, to ``pose``'s sky
    points or the scene)."""
    view = sky_view(scene, params, pose) if view is None else view
    ring = params.ring_samples > 0
    return Derived(thickness=thickness(scene, params), ring_radius=ring_radius(params, view),
                   ring_reach=ring_reach(params, view), noise_frequency=noise_frequency(scene, params),
                   packed_ring=params.packed_ring and ring and params.rim == "fixed",
                   rim_blocker=params.rim == "blocker" and ring,
                   limited=params.displacement != "off" and (params.slide == "repose" or params.support == "width"))


def sky_view(scene, params: SnowParams, pose=None):
    """The occlusion map's projection (camera.SkyView) along ``params.direction``, fitted to
    the scene's vertices, or to ``pose.sky_points`` (a snowfall's: everywhere its meshes go)."""
    from ..camera import SkyView

    points = scene.all_positions() if pose is None or pose.sky_points is None else pose.sky_points
    return SkyView.fit(points, params.direction)


#: Where nothing says a scene's unit, its default depth is at most this share of the scene's
#: bounding-box diagonal: 0.25 m would bury a model made at another scale (the Stanford
#: bunny is 0.15 units tall). A scene 5 units across or more keeps the 0.25 (a 4 m yard
#: does). Dimensionless.
UNSURE_DEPTH_SHARE = 0.05


def default_depth(scene, metres: float = DEFAULT_SNOW_DEPTH_M) -> tuple[float, bool]:
    """(the default depth in world units, whether it was capped): ``metres`` in the scene's
    unit (scene.Unit), at most UNSURE_DEPTH_SHARE of its diagonal where nothing says it."""
    depth = metres / scene.unit.metres
    cap = UNSURE_DEPTH_SHARE * 2.0 * scene.radius
    if scene.unit.known or depth <= cap:
        return depth, False
    return cap, True


def thickness(scene, params: SnowParams) -> float:
    """Snow depth where f_p = 1, world units: 0 without displacement, else params.thickness
    or the default_depth (DEFAULT_SNOW_DEPTH_M in the scene's unit)."""
    if params.displacement == "off":
        return 0.0
    if params.thickness is not None:
        return params.thickness
    return default_depth(scene)[0]


def depth_line(scene, params: SnowParams, default_m: float = DEFAULT_SNOW_DEPTH_M,
               default: str = "the default") -> str:
    """One line saying how deep the snow is where f_p = 1 and where that came from, for a
    command's output ("snow depth 0.25 m (the default; glTF is in metres by its
    specification)"). ``default_m``, ``default``: the depth, metres, and its name where the
    params leave it to the scene (a photo's is its own). Where the default was capped
    (default_depth), it says so and how to tell the unit."""
    if params.displacement == "off":
        return "snow depth 0 (displacement off: the snow is a colour, not a layer)"
    unit = scene.unit
    if params.thickness is not None:
        said = f"{params.thickness:g} world units"
        if unit.known:
            metres = f"{params.thickness * unit.metres:.4g} m"
            said = metres if unit.metres == 1.0 else f"{said} = {metres}"
        return f"snow depth {said} (SnowParams.thickness)"
    depth, capped = default_depth(scene, default_m)
    if capped:
        return (f"snow depth {depth:.3g} world units ({default} {default_m:g} m, capped at "
                f"{UNSURE_DEPTH_SHARE:.0%} of the scene's {2.0 * scene.radius:.3g} units across; {unit.said}; "
                "say --unit, or set thickness)")
    text = f"snow depth {default_m:g} m" + ("" if unit.metres == 1.0 else f" = {depth:.4g} world units")
    return text + f" ({default}; {unit.said})"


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
