"""Snow on a splat: each Gaussian's terms, the snow Gaussians, the snowy splat.

A Gaussian is a receiver as a vertex is (snow/vertex.point_snow): its centre, its thin
axis turned to the sky as its normal, tested against the splat's occlusion map
(splat/sky.py) with the ring, the noise and the paper's f_p = f_e f_inc. Its own depth in
its surface (three sigmas along the snow's fall, and LAYER_TEXELS of the map) counts as
open, so the Gaussians of one surface do not shelter each other.

Where f_p reaches DISC_COVER a snow Gaussian is laid over it: a flat disc as wide as the
Gaussian, on its plane, f_p x the snow's depth above it (no deeper than its slope holds
and its support is wide, as a vertex's: snow.vertex.depth_limits), in the snow's colour lit by the
scene's light and varied by the noise. Thinner cover is blended into the Gaussian's own
colour: base colour mix(c, snow, f_p), the view-dependent terms scaled by 1 - f_p.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..snow.derive import derive
from ..snow.noise import noise_volume, octave_scalar_noise
from ..snow.skydata import SkyData
from ..snow.vertex import point_snow
from .gaussians import SH_C0, Gaussians

#: Where f_p reaches this, a snow Gaussian covers the Gaussian.
DISC_COVER = 0.5
#: A Gaussian's own depth in its surface, in its sigmas along the fall, counted as open ...
LAYER_SIGMAS = 3.0
#: ... and this many occlusion-map texels more (the map's own step) ...
LAYER_TEXELS = 2.0
#: A snow disc's long axes, in its Gaussian's long axes (a little wider: no gaps between).
DISC_WIDEN = 1.15
#: A snow disc's short axis, as a share of its long ones.
DISC_THIN_SHARE = 0.05
#: A snow disc's peak opacity.
DISC_OPACITY = 0.95
#: Directions round a Gaussian in which the map is probed, half the snow's depth out, to
#: tell whether its support may be narrower than the snow on it (then it is measured):
#: where fewer than SUPPORT_PROBES_ON of them lie on its plane. (A splat's map has holes
#: where its Gaussians leave gaps, up to a sixth of a sampled ground's texels: one probe in
#: a hole must not send a Gaussian of a wide surface to be measured.)
SUPPORT_PROBES, SUPPORT_PROBES_ON = 8, 4
#: How far out the probes are, as a share of the snow's depth on the Gaussian (its support
#: must be twice that wide: a disc as wide as the snow is deep).
SUPPORT_PROBE_SHARE = 0.5
#: The snow's brightness varies by this share with the noise (dimensionless), the noise read
#: at this many times the snow's own base frequency (finer grain than the cover's).
SNOW_NOISE_SHADE, SHADE_FREQUENCY = 0.12, 4.0


@dataclass
class SplatSnow:
    """The snow of one splat. Per input Gaussian, (n,) float32: exposure f_e,
    inclination f_inc, snow f_p (its coverage), floater (bool: it shelters nothing);
    ``sky``: the occlusion map (snow.skydata.SkyData), ``view`` its camera.SkyView;
    ``depth``: the snow's depth where f_p = 1, world units; ``rise``: (n,) float32 the
    snow's depth on each Gaussian, f_p x depth as far as its slope and its support hold it
    (world units); ``hosts``: (m,) int64 the input Gaussian each snow Gaussian lies on;
    ``snowy``: the input Gaussians, thin cover blended in and ``snow`` = f_p, then the m
    snow Gaussians (``snow`` = 1, ``rise`` up their hosts' normals), one Gaussians."""

    exposure: np.ndarray
    inclination: np.ndarray
    snow: np.ndarray
    floater: np.ndarray
    sky: SkyData
    view: object
    depth: float
    rise: np.ndarray
    hosts: np.ndarray
    snowy: Gaussians

    @property
    def added(self) -> int:
        """How many snow Gaussians."""
        return len(self.hosts)

    def terms(self) -> np.ndarray:
        """(n + m, 4) float32 per Gaussian of ``snowy``: f_p, f_e, f_inc, the snow's depth
        there (world units; -1 on a floater), what the frame's snow targets read."""
        fp = np.concatenate([self.snow, np.ones(self.added, np.float32)])
        fe = np.concatenate([self.exposure, self.exposure[self.hosts]])
        fi = np.concatenate([self.inclination, self.inclination[self.hosts]])
        thick = np.concatenate([np.where(self.floater, -1.0, self.rise), self.rise[self.hosts]])
        return np.stack([fp, fe, fi, thick], axis=1).astype(np.float32)


def _lift(gaussians, up: np.ndarray, texel_world: float) -> np.ndarray:
    """(n,) world units: each Gaussian's own depth in its surface (see the module)."""
    # sigma along up: |S R^T up|, each axis's length times its share of up
    along = np.linalg.norm((up.astype(np.float32) @ gaussians.axes) * gaussians.scales, axis=1)
    return LAYER_SIGMAS * along + LAYER_TEXELS * texel_world


def snow_color(params, normals: np.ndarray, shade_noise: np.ndarray) -> np.ndarray:
    """(n, 3) display (sRGB) values of snow with ``normals`` (n, 3) under the scene's light:
    snow_color x (ambient + light x max(n . l, 0)), varied by ``shade_noise`` (n,) in [0, 1]."""
    from ..srgb import linear_to_srgb

    light = np.asarray(params.light_direction, np.float64)
    light /= np.linalg.norm(light)
    lit = np.asarray(params.ambient) + np.asarray(params.light_color) * np.maximum(normals @ light, 0.0)[:, None]
    lit = lit * (1.0 - SNOW_NOISE_SHADE * (shade_noise[:, None] - 0.5))
    return linear_to_srgb(np.clip(np.asarray(params.snow_color) * lit, 0.0, 1.0))


def snow_on(scene, sky: SkyData, view, floater: np.ndarray, params, control=None) -> SplatSnow:
    """The snow of ``scene`` (splat.gaussians.SplatScene) under ``params``, from its
    occlusion map ``sky`` (made through ``view``, camera.SkyView, without the ``floater``
    Gaussians); ``control``: (h, w) in [0, 1] over the map, multiplying f_e, or None."""
    from ..passes.sky import ring_offsets

    g = scene.gaussians
    d = derive(scene, params, view)
    up = -np.asarray(params.direction, np.float64)
    size = sky.depth.shape[0]
    ring = ring_offsets(params.ring_samples, d.ring_reach, view.extent, size)
    normals = g.up_normals(up).astype(np.float64)
    volume = noise_volume(params.seed, params.noise_size)
    lift = _lift(g, up, max(view.extent) / size)
    fe, finc, fp = point_snow(g.means.astype(np.float64), normals, g.means, sky, params, ring, d.ring_reach,
                              volume, d.noise_frequency, control=control, lift=lift)
    fp = np.where(floater, 0.0, fp).astype(np.float32)  # (a floater is tested as any receiver: no snow lies on it)
    depth = d.thickness if d.thickness > 0 else 0.0
    rise = fp.astype(np.float64) * depth
    if d.limited and depth > 0:  # no deeper than its slope holds, nor its support is wide
        rise = np.minimum(rise, _limits(g.means, normals, rise, fp >= DISC_COVER, sky, view, params,
                                        scene.unit.metres))
    hosts = np.flatnonzero(fp >= DISC_COVER)
    shade = octave_scalar_noise(volume, g.means[hosts].astype(np.float64) * d.noise_frequency * SHADE_FREQUENCY,
                                params.noise_octaves)
    discs = _discs(g, hosts, normals[hosts], rise[hosts], snow_color(params, normals[hosts], shade))
    covered = _blend(g, fp, snow_color(params, normals, np.full(len(g), 0.5)))
    return SplatSnow(fe, finc, fp, floater, sky, view, depth, rise.astype(np.float32), hosts,
                     Gaussians.concatenate([covered, discs]))


class _Receivers:
    """What snow.vertex.depth_limits reads of a mesh: its points and their normals."""

    def __init__(self, positions, normals):
        self.positions, self.normals_for_snow = positions, normals


def _limits(means, normals, rise, hosting, sky, view, params, metres: float) -> np.ndarray:
    """(n,) world units: the deepest snow each Gaussian can carry, as a vertex's
    (snow.vertex.depth_limits: the slope's holding depth; the width of its support). The
    support is measured only for the Gaussians that get a snow disc (f_p >= DISC_COVER:
    ``rise`` >= DISC_COVER x the depth), and only where it may be narrower than the snow on
    them: where the map round one, ``rise`` / 2 out, leaves its plane in more than
    SUPPORT_PROBES - SUPPORT_PROBES_ON of SUPPORT_PROBES directions."""
    from ..snow.support import SUPPORT_FLAT_TEXELS, support_tolerance
    from ..snow.vertex import depth_limits, receiver_plane, sky_coordinates

    limit = np.full(len(means), np.inf)
    snowy = np.flatnonzero(rise > 0)
    if not len(snowy):
        return limit
    slope = depth_limits(_Receivers(means[snowy], normals[snowy]), params.replace(support="paper"), None,
                         metres=metres)
    if slope is not None:
        limit[snowy] = slope
    if params.support != "width":
        return limit
    snowy = snowy[hosting[snowy]]  # (``hosting``: (n,) bool, those that get a disc)
    size = sky.depth.shape[0]
    coords = sky_coordinates(sky, means[snowy].astype(np.float64))
    g, bias, texel = receiver_plane(sky, coords, normals[snowy], params)
    reach = SUPPORT_PROBE_SHARE * rise[snowy] / (max(view.extent) / size)  # texels
    flat = support_tolerance(view.extent, size, view.depth_range)  # (its own growth past SUPPORT_FLAT_TEXELS)
    tol = flat * np.maximum(1.0, reach / SUPPORT_FLAT_TEXELS) + bias
    on = np.zeros(len(snowy), np.int64)
    for a in np.linspace(0.0, 2.0 * np.pi, SUPPORT_PROBES, endpoint=False):
        off = np.rint(np.c_[np.cos(a) * reach, np.sin(a) * reach]).astype(np.int64)
        t = np.clip(texel + off, 0, size - 1)
        expect = coords[:, 2] + np.einsum("ij,ij->i", g, off / size)
        on += np.abs(sky.depth[t[:, 1], t[:, 0]] - expect) <= tol
    narrow = snowy[on < SUPPORT_PROBES_ON]
    if len(narrow):
        limit[narrow] = np.minimum(limit[narrow], depth_limits(_Receivers(means[narrow], normals[narrow]), params,
                                                               sky, metres=metres))
    return limit


def _discs(g: Gaussians, hosts: np.ndarray, normals: np.ndarray, rise: np.ndarray, colour: np.ndarray) -> Gaussians:
    """The snow Gaussians on ``hosts``: each host's rotation and long axes (DISC_WIDEN
    wider), DISC_THIN_SHARE of that thick, ``rise`` (m,) world units up its ``normals``
    (the host's snow depth)."""
    scales = g.scales[hosts].astype(np.float64)
    thin = np.argmin(scales, axis=1)
    long_axes = np.where(np.arange(3)[None, :] == thin[:, None], 0.0, scales).max(axis=1)
    scales = np.where(np.arange(3)[None, :] == thin[:, None], DISC_THIN_SHARE * long_axes[:, None],
                      scales * DISC_WIDEN)
    means = g.means[hosts] + normals * rise[:, None]
    dc = ((colour - 0.5) / SH_C0)[:, None, :]
    return Gaussians(means, scales, g.rotations[hosts], np.full(len(hosts), DISC_OPACITY), dc,
                     np.ones(len(hosts), np.float32))


def _blend(g: Gaussians, fp: np.ndarray, colour: np.ndarray) -> Gaussians:
    """The Gaussians with thin cover blended in (see the module); ``snow`` = fp."""
    f = fp.astype(np.float64)[:, None]
    base = g.base_colors().astype(np.float64)
    sh = g.sh.astype(np.float64).copy()
    covered = fp > 0  # (elsewhere the coefficients stay as read, bit for bit)
    sh[covered, 0] = (base[covered] * (1.0 - f[covered]) + colour[covered] * f[covered] - 0.5) / SH_C0
    sh[covered, 1:] *= (1.0 - f[covered])[:, :, None]
    return Gaussians(g.means, g.scales, g.rotations, g.opacities, sh, fp)
