"""Snow per vertex, on the CPU, from the read-back occlusion map (§4.1.1, method 1).

The vertex shader of 2004 could not read textures, so the paper reads the map back,
finds each vertex in it and streams the result as a vertex attribute. This module is
that pre-processing step, in numpy: the same comparisons, biases and noise as
``gl/shaders/exposure.glsl`` and ``snow.glsl`` (with the receiver's slope taken from the
vertex normal, as a vertex has no screen-space derivatives). It knows no GL.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .noise import SECOND_LOOKUP_OFFSET, octave_scalar_noise
from ..scene import weld  # weld_offsets groups by it
from .skydata import SkyData, sky_coordinates
from .support import support_width

#: Largest receiver slope honoured, depth units per uv unit (as in exposure.glsl).
MAX_SLOPE_DEPTH_PER_UV = 64.0
#: Smallest |n.z| of a normal in sky space used for the slope (as in exposure.glsl).
MIN_SKY_NORMAL_Z = 1e-3
#: One step of the 24-bit occlusion map's depth, depth units.
DEPTH_STEP = 2.0 ** -24
#: Depth epsilon added to every comparison, in depth steps (rounding of the rasteriser).
DEPTH_EPSILON_STEPS = 64


@dataclass
class VertexSnow:
    """Per-vertex snow of one mesh. All (n,) float32 except offset (n, 3) float32.

    exposure f_e in [0, 1]; inclination f_inc in [0, 1 + noise]; snow f_p in [0, 1];
    offset: displacement for a thickness of one world unit (f_p times a direction of
    unit length, shared by vertices at the same position so hard edges do not crack).
    """

    exposure: np.ndarray
    inclination: np.ndarray
    snow: np.ndarray
    offset: np.ndarray
    #: (n,) float64 deepest snow each vertex can carry, world units (inf: no limit): the
    #: slope's holding depth and the width of what supports it (``depth_limits``; not
    #: measured, inf, where f_p = 0: there is no snow to limit).
    limit: np.ndarray | None = None


def cone_above_plane(rise: np.ndarray, spread_deg: float) -> np.ndarray:
    """(n,) float64 in [0.5, 1]: the share of the fall cone (half-angle ``spread_deg`` round
    the snow direction) above a receiver's own plane of world slope ``rise`` (n,), the
    tangent of its tilt: 1 unless the plane tilts past 90° − spread; then, exactly, the cap
    less the part a great circle c = 90° − tilt from its axis cuts off (as exposure.glsl)."""
    rise = np.asarray(rise, dtype=np.float64)
    a = np.radians(spread_deg)
    cut = rise * np.tan(a) > 1.0
    if not cut.any():
        return np.ones(len(rise))
    r = rise[cut]
    lost = (np.arccos(np.minimum(1.0 / np.sqrt(1.0 + r * r) / np.sin(a), 1.0))
            - np.cos(a) * np.arccos(np.minimum(1.0 / r / np.tan(a), 1.0)))
    out = np.ones(len(rise))
    out[cut] = np.clip(1.0 - lost / (np.pi * (1.0 - np.cos(a))), 0.5, 1.0)
    return out


def receiver_plane(sky: SkyData, coords: np.ndarray, normals: np.ndarray, params) -> tuple:
    """The receivers at map coordinates ``coords`` (n, 3) with normals (n, 3), as
    exposure.glsl sees them: (g (n, 2) float64 the plane's slope, depth units per uv unit;
    bias (n,) float64 depth units; texel (n, 2) int64 the map texel each falls in)."""
    size = sky.depth.shape[0]
    n = np.asarray(normals, dtype=np.float64) @ sky.rotation.T
    nz = np.maximum(np.abs(n[:, 2]), MIN_SKY_NORMAL_Z) * np.sign(n[:, 2] + 1e-9)
    per_view = np.array(sky.extent) / sky.depth_range
    g = np.clip(n[:, :2] * per_view / nz[:, None], -MAX_SLOPE_DEPTH_PER_UV, MAX_SLOPE_DEPTH_PER_UV)
    bias = params.depth_bias * np.abs(g).sum(axis=1) * (1.0 / size) + DEPTH_EPSILON_STEPS * DEPTH_STEP
    texel = np.clip((coords[:, :2] * size).astype(np.int64), 0, size - 1)
    return g, bias, texel


def centre_open(sky: SkyData, coords: np.ndarray, normals: np.ndarray, params) -> np.ndarray:
    """(n,) bool: whether the occlusion map's centre sample sees each receiver (the first
    test of exposure_share, without the ring)."""
    g, bias, texel = receiver_plane(sky, coords, normals, params)
    return sky.depth[texel[:, 1], texel[:, 0]] >= coords[:, 2] - bias


def exposure_share(sky: SkyData, coords: np.ndarray, normals: np.ndarray, ring: np.ndarray,
                   params, ring_radius: float) -> np.ndarray:
    """(n,) float64: share of open samples (centre + ring) as exposure.glsl computes it,
    the receiver's slope from the normal."""
    size = sky.depth.shape[0]
    texel_uv = 1.0 / size
    per_view = np.array(sky.extent) / sky.depth_range
    g, bias, texel = receiver_plane(sky, coords, normals, params)
    d = coords[:, 2]
    centre = sky.depth[texel[:, 1], texel[:, 0]]
    open_ = (centre >= d - bias).astype(np.float64)
    ring_bias = bias + params.curvature_bias * ring_radius / sky.depth_range
    scale, counted = np.ones(len(d)), np.full(len(d), len(ring) + 1.0)
    blocker = params.rim == "blocker" and len(ring)
    if blocker:  # as exposure.glsl: search, then scale the ring
        from ..params import RING_OF_CONE

        cone_tan = np.tan(np.radians(params.fall_spread_deg))
        plane, lowest = params.rim_receiver == "plane", params.blocker_height == "lowest"
        # how steeply each receiver's plane rises towards each ring direction (world / world)
        rise = [-(g @ (o * texel_uv)) / max(np.linalg.norm(o * texel_uv * per_view), 1e-30) for o in ring]
        blockers = (centre < d - bias).astype(np.float64)
        depth_sum = blockers * centre  # the sum, or the largest depth (the lowest blocker)
        for o, up in zip(ring, rise):
            searched = ~(plane & (up * cone_tan > 1.0))  # not a direction under the plane
            for reach in (1.0, 0.5):
                off = np.rint(o * reach)
                s_ = sky.depth[tuple(np.clip(texel + off.astype(np.int64), 0, size - 1)[:, ::-1].T)]
                blocks = searched & (s_ < d + (g @ (off * texel_uv)) - ring_bias)
                blockers += blocks
                depth_sum = np.where(blocks, np.maximum(depth_sum, s_) if lowest else depth_sum + s_, depth_sum)
        depth = depth_sum if lowest else depth_sum / np.maximum(blockers, 1.0)
        height = np.maximum(d - depth, 0.0) * sky.depth_range
        reach_texels = max(float(np.abs(ring).max()), 1.0)
        spread_tan = RING_OF_CONE * cone_tan
        scale = np.clip(height * spread_tan / max(ring_radius, 1e-30), min(1.0, 1.0 / reach_texels), 1.0)
        ring_bias = bias + (ring_bias - bias) * scale
        none = blockers == 0
        counted = np.ones(len(d))
    for k, o in enumerate(ring):
        off = np.rint(o[None, :] * scale[:, None]) if blocker else np.broadcast_to(o, (len(d), 2))
        t = np.clip(texel + off.astype(np.int64), 0, size - 1)
        receiver = d + np.einsum("ij,ij->i", g, off * texel_uv) - ring_bias
        is_open = sky.depth[t[:, 1], t[:, 0]] >= receiver
        if blocker:  # paths under the receiver's own plane are in cone_above_plane's share
            kept = ~(plane & (rise[k] * spread_tan > 1.0))
            counted += kept
            is_open &= kept
        open_ += is_open
    share = open_ / counted
    if blocker:
        cone = cone_above_plane(np.linalg.norm(g / per_view, axis=1), params.fall_spread_deg) if plane else 1.0
        share = np.where(none, 1.0, share) * cone
    return share


def noisy_exposure(share: np.ndarray, noise01: np.ndarray, params) -> np.ndarray:
    """(n,) f_e in [0, 1] before the control map: the share (n,) plus its noise (noise01
    (n,) in [0, 1]) as exposure.glsl's exposure_with_slope adds it: centred on the share,
    exposure_noise × (2 noise01 − 1) × min(share, 1 − share), or the paper's
    exposure_noise × noise01 wherever the share is > 0 (``exposure_noise_shape``)."""
    if params.exposure_noise_shape == "centred":
        return np.clip(share + params.exposure_noise * (2.0 * noise01 - 1.0) * np.minimum(share, 1.0 - share), 0.0, 1.0)
    return np.where(share > 0, np.clip(share + params.exposure_noise * noise01, 0.0, 1.0), 0.0)


def slide_fade(cos_up: np.ndarray, params) -> np.ndarray:
    """(n,) the factor on f_inc of SnowParams.slide = repose (as accumulation.glsl): 1 up
    to where the fade begins, 0 past the limit angle, a smoothstep between; 1 for 'paper'."""
    if params.slide != "repose":
        return np.ones_like(cos_up)
    from ..params import slide_cosines

    limit, start = slide_cosines(params)
    t = np.clip((cos_up - limit) / (start - limit), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def sample_control(control: np.ndarray | None, coords: np.ndarray) -> np.ndarray:
    """(n,) control-map values in [0, 1] at map coordinates, bilinear (row 0 = north = v 1)."""
    if control is None:
        return np.ones(len(coords))
    c = np.clip(np.asarray(control, dtype=np.float64), 0.0, 1.0)
    h, w = c.shape
    rows = (1.0 - coords[:, 1]) * h - 0.5
    cols = coords[:, 0] * w - 0.5
    return ndimage.map_coordinates(c, [rows, cols], order=1, mode="nearest")


def weld_offsets(positions: np.ndarray, normals: np.ndarray, snow: np.ndarray, group=None, sides=None) -> np.ndarray:
    """(n, 3) float32 unit-thickness offsets: vertices at one position move in one
    direction, their normals weighted by their f_p, and, on one side (``sides``: the
    vertices that move together, Mesh.snow_weld_group; None: every vertex at the position),
    by the largest f_p among them. ``group``: the vertices' positions' groups when known
    (Mesh.weld_group)."""
    if group is None:
        _, group = weld(positions)
    if sides is not None and not np.array_equal(sides, group):
        return _sided_offsets(normals, snow, group, sides)
    count = group.max() + 1 if len(group) else 0
    if count == len(group):  # no two vertices share a position: each is its own group
        weighted = normals * snow[:, None]  # (the same arithmetic as below, without the gathering)
        length = np.linalg.norm(weighted, axis=1, keepdims=True)
        direction = np.where(length > 1e-12, weighted / np.maximum(length, 1e-12), 0.0)
        return (direction * np.maximum(snow, 0.0)[:, None]).astype(np.float32)
    amount = np.zeros(count)
    np.maximum.at(amount, group, snow)
    weighted = normals * snow[:, None]
    direction = np.stack([np.bincount(group, weighted[:, k], minlength=count) for k in range(3)], axis=1)
    length = np.linalg.norm(direction, axis=1, keepdims=True)
    direction = np.where(length > 1e-12, direction / np.maximum(length, 1e-12), 0.0)
    return (direction * amount[:, None])[group].astype(np.float32)


def _sided_offsets(normals: np.ndarray, snow: np.ndarray, group: np.ndarray, sides: np.ndarray) -> np.ndarray:
    """weld_offsets where a position holds several sides: the direction per position, the
    amount per side (its largest f_p)."""
    amount = np.zeros(int(sides.max()) + 1)
    np.maximum.at(amount, sides, snow)
    weighted = normals * snow[:, None]
    count = int(group.max()) + 1
    direction = np.stack([np.bincount(group, weighted[:, k], minlength=count) for k in range(3)], axis=1)
    length = np.linalg.norm(direction, axis=1, keepdims=True)
    direction = np.where(length > 1e-12, direction / np.maximum(length, 1e-12), 0.0)
    return (direction[group] * amount[sides][:, None]).astype(np.float32)


def mesh_offsets(mesh, snow: np.ndarray) -> np.ndarray:
    """weld_offsets of ``mesh`` for per-vertex amounts ``snow`` (n,): along its snow normals,
    each side of a crease by its own amount (Mesh.snow_weld_group)."""
    return weld_offsets(mesh.positions, mesh.normals_for_snow.astype(np.float64), snow, mesh.weld_group,
                        mesh.snow_weld_group)


def vertex_snow(mesh, sky: SkyData, params, ring: np.ndarray, ring_radius: float,
                noise_volume: np.ndarray, noise_frequency: float, control=None, model=None) -> VertexSnow:
    """f_e, f_inc, f_p and the displacement offset of every vertex of ``mesh``; ``model``:
    its (4, 4) object-to-world pose (None: where the file put it). The noise is read in the
    mesh's own space, the offset is in it too."""
    world, normals = mesh.positions.astype(np.float64), mesh.normals_for_snow.astype(np.float64)
    if model is not None:
        model = np.asarray(model, dtype=np.float64)
        world = world @ model[:3, :3].T + model[:3, 3]
        normals = normals @ np.linalg.inv(model[:3, :3])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    fe, finc, fp = point_snow(world, normals, mesh.positions, sky, params, ring, ring_radius, noise_volume,
                              noise_frequency, control)
    return VertexSnow(fe, finc, fp, mesh_offsets(mesh, fp))


def point_snow(world: np.ndarray, normals: np.ndarray, noise_at: np.ndarray, sky: SkyData, params,
               ring: np.ndarray, ring_radius: float, noise_volume: np.ndarray, noise_frequency: float,
               control=None, lift: np.ndarray | None = None) -> tuple:
    """(f_e, f_inc, f_p), each (n,) float32, of receivers at ``world`` (n, 3) with unit
    ``normals`` (n, 3), the noise read at ``noise_at`` (n, 3; world units, scaled by
    ``noise_frequency``): what vertex_snow computes for a vertex, and the splat for a
    Gaussian. ``lift``: (n,) world units each receiver counts as nearer the sky than it
    is (a Gaussian's own depth in its surface), or None."""
    coords = sky_coordinates(sky, world)
    if lift is not None:
        coords[:, 2] -= np.asarray(lift, np.float64) / sky.depth_range
    p = np.asarray(noise_at, dtype=np.float64) * noise_frequency
    up = -np.asarray(params.direction, dtype=np.float64)
    c = normals @ up
    share = exposure_share(sky, coords, normals, ring, params, ring_radius)
    # the noise is only looked up where it can matter (the shader computes it everywhere)
    lit, open_ = c > 0, share > 0
    noise_a, noise_b = np.zeros(len(p)), np.zeros(len(p))
    if params.noise_lookups == 2:
        noise_a[lit] = octave_scalar_noise(noise_volume, p[lit], params.noise_octaves)
        noise_b[open_] = octave_scalar_noise(noise_volume, p[open_] + SECOND_LOOKUP_OFFSET, params.noise_octaves)
    else:  # the paper's one noise vector serves f_e too: looked up once where either needs it
        need = lit | open_
        noise_a[need] = octave_scalar_noise(noise_volume, p[need], params.noise_octaves)
        noise_b[open_] = noise_a[open_]
        noise_a[~lit] = 0.0
    fe = noisy_exposure(share, noise_b, params)
    fe = fe * sample_control(control, coords)
    finc = np.where(lit, c + params.inclination_noise * noise_a, 0.0) * slide_fade(c, params)
    fp = np.clip(fe * finc, 0.0, 1.0)
    return fe.astype(np.float32), finc.astype(np.float32), fp.astype(np.float32)


def sun_visibility(mesh, sky: SkyData, params, model=None) -> np.ndarray:
    """(n,) float64: 1 where the sun map ``sky`` (the sky pass drawn along the sun's light,
    ``params.direction``) sees a vertex of ``mesh`` in its pose ``model``, else 0: the
    map's single test with its biases, no fall cone (the sun is a point, not a cone)."""
    world, normals = posed(mesh, model)
    return exposure_share(sky, sky_coordinates(sky, world), normals, np.zeros((0, 2), np.int32), params, 0.0)


def posed(mesh, model=None) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) float64 world positions and (n, 3) snow normals (Mesh.normals_for_snow, not
    renormalised) of ``mesh`` in its pose ``model`` ((4, 4) rigid, or None: where the file
    put it)."""
    world, normals = mesh.positions.astype(np.float64), mesh.normals_for_snow.astype(np.float64)
    if model is not None:
        m = np.asarray(model, dtype=np.float64)
        world, normals = world @ m[:3, :3].T + m[:3, 3], normals @ np.linalg.inv(m[:3, :3])
    return world, normals


def depth_limits(mesh, params, sky: SkyData | None, model=None, width=None, where=None,
                 metres: float = 1.0) -> np.ndarray | None:
    """(n,) float64 the deepest snow each vertex of ``mesh`` (in its pose ``model``) can
    carry, world units: with slide = repose, the holding depth of its slope (metres, in
    world units of ``metres`` each: the scene's scene.Unit); with support = width, the width of the surface under it
    (``width``, (n,) world units, inf where unlimited, when the GPU measured it; else
    ``support.support_width`` of the read-back map ``sky`` at the vertices ``where``
    ((n,) bool, those with snow; None: all)). None when neither limits it."""
    from ..params import hold_depth

    if params.slide != "repose" and params.support != "width":
        return None
    world, normals = posed(mesh, model)
    up = -np.asarray(params.direction, dtype=np.float64)
    limit = np.full(len(world), np.inf)
    if params.slide == "repose":
        cos = np.clip(normals @ up / np.maximum(np.linalg.norm(normals, axis=1), 1e-30), -1.0, 1.0)
        limit = np.minimum(limit, np.where(cos > 0, hold_depth(np.degrees(np.arccos(cos))) / metres, 0.0))
    if params.support == "width" and width is not None:
        limit = np.minimum(limit, width)
    elif params.support == "width" and sky is not None:
        limit = np.minimum(limit, support_width(sky, world, normals, where))
    return limit


def limited(mesh, vs: VertexSnow, thickness: float, limit) -> VertexSnow:
    """``vs`` with its offsets for a snow of depth min(thickness f_p, limit) (f_p and the
    rest unchanged)."""
    if limit is None or thickness <= 0.0:
        return vs
    amount = np.minimum(vs.snow.astype(np.float64), limit / thickness)
    offset = mesh_offsets(mesh, amount)
    return VertexSnow(vs.exposure, vs.inclination, vs.snow, offset, limit)


def from_values(mesh, values: np.ndarray, offsets: bool = True) -> VertexSnow:
    """VertexSnow from (n, 3+) float32 (f_e, f_inc, f_p, …) computed elsewhere (the GPU);
    ``offsets`` False: no offsets yet (None), for a caller that limits the depth and welds
    them itself (``limited``)."""
    fe, finc, fp = (np.ascontiguousarray(values[:, k]) for k in range(3))
    offset = (mesh_offsets(mesh, fp.astype(np.float64))
              if offsets else None)
    return VertexSnow(fe, finc, fp, offset)
