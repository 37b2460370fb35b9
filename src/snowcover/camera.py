"""Cameras: the viewer's perspective camera and the sky's parallel projection.

Matrices are (4, 4) float64, row-major, acting on column vectors (p' = M @ p);
:func:`gl_bytes` turns one into the column-major float32 bytes GLSL expects.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import SnowcoverWarning

#: Default vertical field of view, degrees.
DEFAULT_FOV_DEG = 40.0
#: Default orbit angles, degrees (azimuth about +y from +z; elevation above the horizon).
DEFAULT_AZIMUTH_DEG = 35.0
DEFAULT_ELEVATION_DEG = 25.0
#: Extra room around the bounding sphere when the distance frames the scene. Dimensionless.
FRAMING_MARGIN = 1.05
#: Image width / height an orbit is framed for until it is drawn (Camera.for_image).
DEFAULT_ASPECT = 1.5
#: Near plane as a share of the distance to the bounding sphere's near side. Dimensionless.
NEAR_FRACTION = 0.5
#: Sky map padding around the scene, as a share of its footprint, so the ring samples at
#: the scene's edge still land inside the map. Dimensionless.
SKY_PAD_FRACTION = 0.02


def gl_bytes(m: np.ndarray) -> bytes:
    """Column-major float32 bytes of a (4, 4) matrix, for a GLSL ``mat4`` uniform."""
    return np.ascontiguousarray(np.asarray(m, dtype=np.float32).T).tobytes()


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """World-to-view matrix: view space x right, y up, looking down -z."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    if abs(np.dot(f, up)) > 0.999:  # looking straight along up: pick another up
        up = np.array([0.0, 0.0, -1.0]) if abs(f[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection (clip z in [-w, w])."""
    t = 1.0 / math.tan(math.radians(fov_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = t / aspect, t
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(left, right, bottom, top, near, far) -> np.ndarray:
    """OpenGL parallel projection of the view-space box onto clip space."""
    m = np.eye(4)
    m[0, 0], m[0, 3] = 2.0 / (right - left), -(right + left) / (right - left)
    m[1, 1], m[1, 3] = 2.0 / (top - bottom), -(top + bottom) / (top - bottom)
    m[2, 2], m[2, 3] = -2.0 / (far - near), -(far + near) / (far - near)
    return m


#: Most vertices looked at when framing a scene (an even sample of larger scenes).
FRAMING_MAX_POINTS = 100_000


#: Field of view accepted, degrees; and the farthest camera, in scene radii.
FOV_RANGE_DEG = (1.0, 170.0)
#: Orbit keys a file may give (a data set's [camera], a timeline's [[camera]]) and their
#: (lo, hi) bounds: degrees, distance in world units.
ORBIT_KEY_RANGES = {"azimuth": (-3600.0, 3600.0), "elevation": (-89.0, 89.0), "fov": FOV_RANGE_DEG,
                    "distance": (1e-9, 1e12)}
MAX_DISTANCE_RADII = 1e6


def _check_orbit(azimuth, elevation, distance, fov, aspect, radius):
    from .errors import ParamError

    for name, v in (("azimuth", azimuth), ("elevation", elevation), ("aspect", aspect)):
        if not math.isfinite(v):
            raise ParamError(f"{name} must be a finite number, not {v}")
    if not aspect > 0:
        raise ParamError(f"aspect must be > 0, not {aspect}")
    if not (FOV_RANGE_DEG[0] <= fov <= FOV_RANGE_DEG[1]):
        raise ParamError(f"fov must be in [{FOV_RANGE_DEG[0]:g}, {FOV_RANGE_DEG[1]:g}] degrees, not {fov}")
    if distance is not None and not (0 < distance <= MAX_DISTANCE_RADII * radius):
        raise ParamError(f"distance must be > 0 and at most {MAX_DISTANCE_RADII:g} scene radii "
                         f"({MAX_DISTANCE_RADII * radius:g} world units), not {distance}")


def _framed_eye(points, offset, fov_deg, aspect) -> np.ndarray:
    """Where to put the eye, relative to the point the ``points`` (n, 3) are given
    relative to, so that looking along -``offset`` every point lies inside the frustum,
    the frame is as tight as it can be (the image's tighter axis touched, with
    FRAMING_MARGIN to spare) and the picture is centred on what is seen: the extreme rays
    on either side of the view axis make equal angles with it, on both axes.

    For a point p in view coordinates (x right, y up, z towards the camera) the eye
    (ex, ey, ez) sees it when |p_x - ex| <= t_h (ez - p_z) and |p_y - ey| <= t_v (ez - p_z),
    t the half-angle tangents. The nearest eye that sees every point on one axis is at
    ez = (A + B) / 2, A = max(p_z + p_x / t_h), B = max(p_z - p_x / t_h); the farther of
    the two axes' is taken, and then each axis is centred (``_centred``).
    """
    view = look_at(offset, np.zeros(3))[:3, :3]
    t_v = math.tan(math.radians(fov_deg) / 2.0) / FRAMING_MARGIN
    t_h = t_v * aspect
    local = np.asarray(points, dtype=np.float64) @ view.T
    x, y, z = local[:, 0], local[:, 1], local[:, 2]
    a, b = np.max(z + x / t_h), np.max(z - x / t_h)
    c, d = np.max(z + y / t_v), np.max(z - y / t_v)
    ez = max((a + b) / 2.0, (c + d) / 2.0, float(z.max()) + 1e-9)
    depth = ez - z  # > 0: every point in front of the eye
    return view.T @ np.array([_centred(x, depth), _centred(y, depth), ez])  # back to world axes


#: Bisection steps that centre the picture: on a sample of at most CENTRING_SAMPLE points
#: first (each step halves the error in the tangent), then on all points from there.
CENTRING_STEPS, CENTRING_FINE_STEPS, CENTRING_SAMPLE = 48, 16, 2048


def _centred(u: np.ndarray, depth: np.ndarray) -> float:
    """The eye's offset e along one image axis that centres points at offsets ``u`` and
    distances ``depth`` in front of it: the smallest half-angle tangent T for which some e
    has |u - e| <= T depth for every point, found by bisection; e is then where the two
    extreme rays meet the axis at equal angles."""
    def interval(t, uu, dd):
        return np.max(uu - t * dd), np.min(uu + t * dd)

    def bisect(lo, hi, uu, dd, steps):
        while interval(hi, uu, dd)[0] > interval(hi, uu, dd)[1]:
            lo, hi = hi, hi * 2.0 + 1e-12
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            left, right = interval(mid, uu, dd)
            lo, hi = (mid, hi) if left > right else (lo, mid)
        return lo, hi

    stride = max(1, len(u) // CENTRING_SAMPLE)
    lo, _ = bisect(0.0, 1.0, u[::stride], depth[::stride], CENTRING_STEPS)  # a sample needs less
    lo, hi = bisect(lo, lo * (1.0 + 1e-6) + 1e-12, u, depth, CENTRING_FINE_STEPS)
    left, right = interval(hi, u, depth)
    return 0.5 * (left + right)


#: Near plane when the camera is inside the scene's bounding sphere, as a share of the
#: far plane's distance (depth precision allows about 1e4 between them). Dimensionless.
NEAR_MIN_FRACTION = 1e-4


def fitted_clip(eye, scene) -> tuple[float, float]:
    """(near, far) planes, world units, that hold all of ``scene`` seen from ``eye``: far
    just past the bounding sphere's far side, near at NEAR_FRACTION of the way to its near
    side (NEAR_MIN_FRACTION of far from inside the sphere)."""
    d = float(np.linalg.norm(np.asarray(eye, dtype=np.float64) - scene.center))
    radius = scene.radius
    far = (d + radius) * FRAMING_MARGIN
    near = max((d - radius) * NEAR_FRACTION, far * NEAR_MIN_FRACTION)
    return near, far


def _warn_if_clipped_away(camera, scene):
    """Say so when clip planes a user set leave the whole scene outside them."""
    box = np.asarray(scene.bounds, dtype=np.float64)  # (2, 3)
    eye = np.asarray(camera.eye, dtype=np.float64)
    nearest = float(np.linalg.norm(np.clip(eye, box[0], box[1]) - eye))
    corners = np.array([[box[i, 0], box[j, 1], box[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    farthest = float(np.linalg.norm(corners - eye, axis=1).max())
    if camera.far is not None and nearest > camera.far:
        why = f"its far plane ({camera.far:g}) is nearer than all of the scene ({nearest:.4g} away at the nearest)"
    elif camera.near is not None and farthest < camera.near:
        why = f"its near plane ({camera.near:g}) is beyond all of the scene ({farthest:.4g} away at the farthest)"
    else:
        return
    warnings.warn(f"the camera will draw nothing: {why}; leave near and far unset to fit them to the scene",
                  SnowcoverWarning, stacklevel=4)


#: The world up of an orbit.
UP = (0.0, 1.0, 0.0)


@dataclass(frozen=True)
class _Framing:
    """What an orbit without an aspect was made from: the scene and angles to frame again,
    and (eye, target, near, far, up) as made, to tell whether it was changed since."""

    scene: object
    azimuth: float
    elevation: float
    distance: float | None
    made: tuple


@dataclass(frozen=True)
class Camera:
    """A perspective camera. eye/target in world units, fov in degrees (vertical).

    near/far: the clip planes, world units; None fits them to the scene when the camera
    is drawn (``for_image``), so a hand-made camera sees a scene of any size.
    """

    eye: tuple
    target: tuple
    fov: float = DEFAULT_FOV_DEG
    near: float | None = None
    far: float | None = None
    #: The world direction that shows as up in the image (with eye and target: the roll).
    up: tuple = (0.0, 1.0, 0.0)
    #: An orbit made without an image aspect: what it was made from, so that it is framed
    #: again for the image it is drawn in (``for_image``), as long as it is not changed.
    framing: "_Framing | None" = field(default=None, compare=False, repr=False)

    @classmethod
    def orbit(cls, scene, azimuth=DEFAULT_AZIMUTH_DEG, elevation=DEFAULT_ELEVATION_DEG,
              distance=None, fov=DEFAULT_FOV_DEG, aspect=None) -> "Camera":
        """Orbit the scene, looking at it from ``azimuth`` (about +y, from +z) and
        ``elevation`` (above the horizon), degrees.

        distance: world units from the bounding-box centre, looking at it; None frames the
        scene: the camera moves in until every vertex fits the image with FRAMING_MARGIN to
        spare, and sideways so the picture is centred on what is seen. aspect: the image's
        width / height; None frames it for the image it is drawn in (the renderer's size),
        until then for DEFAULT_ASPECT; it stays framed on ``scene`` whatever scene it draws.
        """
        fit_aspect = DEFAULT_ASPECT if aspect is None else aspect
        _check_orbit(azimuth, elevation, distance, fov, fit_aspect, scene.radius)
        center = scene.center
        az, el = math.radians(azimuth), math.radians(elevation)
        offset = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
        if distance is None:
            pts = scene.all_positions()
            pts = pts[:: max(1, len(pts) // FRAMING_MAX_POINTS)]
            eye = center + _framed_eye(pts - center, offset, fov, fit_aspect)
            # the target: on the view axis, level with the scene's centre along it
            target = eye - offset * float(np.dot(eye - center, offset))
        else:
            eye, target = center + distance * offset, center
        near, far = fitted_clip(eye, scene)
        eye, target = tuple(float(v) for v in eye), tuple(float(v) for v in target)
        framing = None if aspect is not None else _Framing(scene, azimuth, elevation, distance,
                                                           (eye, target, near, far, UP))
        return cls(eye, target, fov, near, far, framing=framing)

    @classmethod
    def from_matrix(cls, camera_to_world, fov=DEFAULT_FOV_DEG, near=None, far=None) -> "Camera":
        """A camera from its (4, 4) camera-to-world matrix in OpenGL axes (x right, y up,
        looking down -z), as data sets and DCC tools store them; fov vertical, degrees."""
        m = np.asarray(camera_to_world, dtype=np.float64)
        eye = m[:3, 3]
        return cls(tuple(eye), tuple(eye - m[:3, 2]), fov, near, far, up=tuple(m[:3, 1]))

    def to_matrix(self) -> np.ndarray:
        """(4, 4) camera-to-world matrix, OpenGL axes (x right, y up, looking down -z)."""
        return np.linalg.inv(self.view())

    def for_image(self, scene, aspect: float) -> "Camera":
        """This camera as drawn in an image of ``aspect`` (width / height) showing ``scene``:
        an orbit made without an aspect framed for it (around the scene the orbit was made
        for; once its eye, target, up or clip planes are changed it is a camera like any
        other), unset clip planes fitted to ``scene``."""
        f = self.framing
        if f is not None and (self.eye, self.target, self.near, self.far, self.up) == f.made:
            # as made: framed for this image, around the scene it was made for
            return Camera.orbit(f.scene, f.azimuth, f.elevation, f.distance, fov=self.fov, aspect=aspect)
        if self.near is not None or self.far is not None:
            _warn_if_clipped_away(self, scene)
        if self.near is None or self.far is None:
            near, far = fitted_clip(self.eye, scene)
            return replace(self, near=near if self.near is None else self.near,
                           far=far if self.far is None else self.far)
        return self

    def view(self) -> np.ndarray:
        return look_at(self.eye, self.target, self.up)

    def projection(self, aspect: float) -> np.ndarray:
        if self.near is None or self.far is None:
            raise ValueError("the clip planes are fitted to a scene: use camera.for_image(scene, aspect)")
        return perspective(self.fov, aspect, self.near, self.far)


@dataclass(frozen=True)
class SkyView:
    """The sky's parallel projection along the snow direction, fitted to the scene.

    ``matrix`` maps world points to clip space of the occlusion map; ``rotation`` (3, 3)
    turns world vectors into the sky view's axes (z towards the sky); ``extent`` is the
    (width, height) of the map's footprint in world units; ``depth_range`` the world
    distance covered by depth 0..1.
    """

    matrix: np.ndarray
    rotation: np.ndarray
    extent: tuple
    depth_range: float

    @classmethod
    def fit(cls, positions: np.ndarray, direction) -> "SkyView":
        """Fit tightly around ``positions`` (N, 3), looking along ``direction`` (3,)."""
        d = np.asarray(direction, dtype=np.float64)
        d /= np.linalg.norm(d)
        # the points as (3, n) rows: numpy reduces and multiplies those some twenty times
        # faster than the columns of an (n, 3) array (4 ms -> 0.3 ms at 25k points, every
        # sky map a snowfall's step draws), with the same values
        rows = np.ascontiguousarray(np.asarray(positions, dtype=np.float64).T)
        centre = (rows.min(axis=1) + rows.max(axis=1)) / 2.0
        # The map's "up" is world -z projected on the map plane (north stays at the top).
        view = look_at(centre - d, centre, up=(0.0, 0.0, -1.0))
        local = view[:3, :3] @ rows + view[:3, 3:4]
        lo, hi = local.min(axis=1), local.max(axis=1)
        size = hi - lo
        pad = SKY_PAD_FRACTION * max(size[0], size[1], 1e-9)
        depth_pad = pad + 1e-6 * max(abs(lo[2]), abs(hi[2]), 1.0)
        left, right = lo[0] - pad, hi[0] + pad
        bottom, top = lo[1] - pad, hi[1] + pad
        near, far = -hi[2] - depth_pad, -lo[2] + depth_pad
        proj = orthographic(left, right, bottom, top, near, far)
        return cls(proj @ view, view[:3, :3].copy(), (right - left, top - bottom), far - near)
