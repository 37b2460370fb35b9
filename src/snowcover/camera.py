"""Cameras: the viewer's perspective camera and the sky's parallel projection.

Matrices are (4, 4) float64, row-major, acting on column vectors (p' = M @ p);
:func:`gl_bytes` turns one into the column-major float32 bytes GLSL expects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Default vertical field of view, degrees.
DEFAULT_FOV_DEG = 40.0
#: Default orbit angles, degrees (azimuth about +y from +z; elevation above the horizon).
DEFAULT_AZIMUTH_DEG = 35.0
DEFAULT_ELEVATION_DEG = 25.0
#: Extra room around the bounding sphere when the distance frames the scene. Dimensionless.
FRAMING_MARGIN = 1.05
#: Image width / height assumed when framing without a known image size.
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


def _framing_distance(points, offset, fov_deg, aspect) -> float:
    """Smallest distance along ``offset`` from which all ``points`` (n, 3), relative to
    the look-at point, lie inside the frustum, times FRAMING_MARGIN."""
    view = look_at(offset, np.zeros(3))[:3, :3]
    tan_v = math.tan(math.radians(fov_deg) / 2.0)
    tan_h = tan_v * aspect
    local = np.asarray(points, dtype=np.float64) @ view.T  # x right, y up, z towards the camera
    need = np.maximum(np.abs(local[:, 0]) / tan_h, np.abs(local[:, 1]) / tan_v) + local[:, 2]
    return FRAMING_MARGIN * max(float(need.max()), 1e-9)


@dataclass(frozen=True)
class Camera:
    """A perspective camera. eye/target in world units, fov in degrees (vertical)."""

    eye: tuple
    target: tuple
    fov: float = DEFAULT_FOV_DEG
    near: float = 0.1
    far: float = 1000.0

    @classmethod
    def orbit(cls, scene, azimuth=DEFAULT_AZIMUTH_DEG, elevation=DEFAULT_ELEVATION_DEG,
              distance=None, fov=DEFAULT_FOV_DEG, aspect=DEFAULT_ASPECT) -> "Camera":
        """Orbit the scene's bounding-box centre, looking at it.

        distance: world units; None moves in until every vertex fits the frame
        (``aspect`` = image width / height) with FRAMING_MARGIN to spare.
        """
        _check_orbit(azimuth, elevation, distance, fov, aspect, scene.radius)
        center, radius = scene.center, scene.radius
        az, el = math.radians(azimuth), math.radians(elevation)
        offset = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
        if distance is None:
            pts = scene.all_positions()
            pts = pts[:: max(1, len(pts) // FRAMING_MAX_POINTS)]
            distance = _framing_distance(pts - center, offset, fov, aspect)
        eye = center + distance * offset
        near = max((distance - radius) * NEAR_FRACTION, distance * 1e-4)
        far = distance + 2.0 * radius
        return cls(tuple(eye), tuple(center), fov, near, far)

    def view(self) -> np.ndarray:
        return look_at(self.eye, self.target)

    def projection(self, aspect: float) -> np.ndarray:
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
        pts = np.asarray(positions, dtype=np.float64)
        centre = (pts.min(axis=0) + pts.max(axis=0)) / 2.0
        # The map's "up" is world -z projected on the map plane (north stays at the top).
        view = look_at(centre - d, centre, up=(0.0, 0.0, -1.0))
        local = pts @ view[:3, :3].T + view[:3, 3]
        lo, hi = local.min(axis=0), local.max(axis=0)
        size = hi - lo
        pad = SKY_PAD_FRACTION * max(size[0], size[1], 1e-9)
        depth_pad = pad + 1e-6 * max(abs(lo[2]), abs(hi[2]), 1.0)
        left, right = lo[0] - pad, hi[0] + pad
        bottom, top = lo[1] - pad, hi[1] + pad
        near, far = -hi[2] - depth_pad, -lo[2] + depth_pad
        proj = orthographic(left, right, bottom, top, near, far)
        return cls(proj @ view, view[:3, :3].copy(), (right - left, top - bottom), far - near)
