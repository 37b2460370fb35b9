"""Up from a photograph: the normal of the dominant plane below the camera, by RANSAC.

Points are in the camera's OpenCV axes (x right, y down, z forward, metres), so a level
camera's up is (0, -1, 0). The floor, road or ground is assumed to be the largest plane
among the points below the optical axis (y > 0, the lower half of the image). No GL.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError, ParamError

CAMERA_DOWN_UP = np.array([0.0, -1.0, 0.0])
"""A level camera's up in OpenCV camera axes; the angle reported is measured from it."""

RELATIVE_PLANE_TOLERANCE = 0.01
"""Default RANSAC inlier distance from the plane, as a share (ratio) of the points' median
distance from the camera: 1 cm at 1 m, 5 cm at 5 m — about the depth noise of consumer
RGB-D sensors and stereo at those ranges, and independent of the depth's unit."""

MIN_POINTS = 50
"""Fewest points below the optical axis a plane is fitted to (count)."""

MAX_POINTS = 5000
"""Points beyond this many (count) are subsampled, seeded, before RANSAC; the plane of a
floor is found as well from 5 000 points as from millions (the least-squares refit on
the inliers averages thousands), and each trial's residuals cost a quarter of 20 000's."""

RANSAC_TRIALS = 500
"""Default number of RANSAC trials (count); with a floor of 30 % inliers a 3-point sample
is all inliers with probability 0.027, so 500 trials all miss it with probability about 1e-6."""

#: --up auto's plane is taken for the ground only within this many degrees of a level
#: camera's up: a photo pitched more steeply (a floor shot from above) is rare, while the
#: side of a model photographed with no ground in view lies about 90° from it.
MAX_GROUND_TILT_DEG = 60.0
#: ... and only where it holds at least this share (ratio) of the points below the horizon.
MIN_GROUND_SHARE = 0.2

_DEGENERATE_RATIO = 1e-6
"""A sample whose second singular value is below this share of its first is collinear."""


class PlaneModel:
    """A plane n · p + d = 0, n unit length, fitted to (k, 3) points by least squares (the
    centroid and the smallest singular vector); the model class skimage's ransac draws."""

    def __init__(self, normal=None, offset: float = 0.0):
        self.normal = None if normal is None else np.asarray(normal, dtype=np.float64)
        self.offset = float(offset)

    def __bool__(self) -> bool:  # ransac skips a sample whose estimate is falsy
        return self.normal is not None

    def estimate(self, points) -> bool:
        """Fit to (k >= 3, 3) points; False for a collinear or non-finite sample."""
        p = np.asarray(points, dtype=np.float64)
        if len(p) < 3 or not np.all(np.isfinite(p)):
            return False
        centre = p.mean(axis=0)
        _, sv, vt = np.linalg.svd(p - centre, full_matrices=False)
        if len(sv) < 3 or sv[1] <= _DEGENERATE_RATIO * sv[0]:
            self.normal = None
            return False
        self.normal = vt[2] / np.linalg.norm(vt[2])
        self.offset = -float(self.normal @ centre)
        return True

    @classmethod
    def from_estimate(cls, points) -> "PlaneModel":
        model = cls()
        model.estimate(points)
        return model

    def residuals(self, points) -> np.ndarray:
        """(k,) float64 distances of (k, 3) points from the plane, same unit as the points."""
        return np.abs(np.asarray(points, dtype=np.float64) @ self.normal + self.offset)


def estimate_up(points, residual_threshold: float | None = None, seed: int = 0,
                max_trials: int = RANSAC_TRIALS, lower_only: bool = True,
                path="depth") -> tuple[np.ndarray, float, float]:
    """The up direction as the normal of the dominant plane, by seeded RANSAC.

    points: (..., 3) camera-axis points (x right, y down, z forward, metres), e.g.
        ``rgbd.backproject`` output; rows with NaN or inf are dropped.
    residual_threshold: inlier distance from the plane in the points' unit; None =
        ``RELATIVE_PLANE_TOLERANCE`` × the points' median distance from the camera.
    seed: RANSAC's random seed (the same points and seed give the same answer).
    lower_only: use only the points below the optical axis (y > 0), where the floor is.
    path: the file bad input is reported against.

    Returns (up, inlier_share, angle_deg): up is a (3,) float64 unit vector in camera axes,
    the plane's normal turned to the side the camera is on (about (0, -1, 0) for a level
    camera over a floor); inlier_share in [0, 1] is the share of the points used that lie
    on the plane; angle_deg in [0, 180] is the angle between up and (0, -1, 0).
    """
    from ..extras import require

    require("up")  # the photo extra; not needed to import this module
    from skimage.measure import ransac

    p = np.asarray(points, dtype=np.float64)
    if p.ndim < 1 or p.shape[-1] != 3:
        raise ParamError(f"estimate_up: points must be (..., 3), got shape {p.shape}")
    p = p.reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if lower_only:
        p = p[p[:, 1] > 0]
    where = "below the camera's optical axis" if lower_only else "with depth"
    if len(p) < MIN_POINTS:
        raise InputError(path, f"only {len(p)} points {where}; --up auto needs at least "
                               f"{MIN_POINTS} to find the ground (give --up X,Y,Z)")
    if not (isinstance(max_trials, (int, np.integer)) and max_trials >= 1):
        raise ParamError(f"estimate_up: max_trials must be a whole number >= 1, got {max_trials!r}")
    rng = np.random.default_rng(seed)
    if len(p) > MAX_POINTS:
        p = p[rng.choice(len(p), MAX_POINTS, replace=False)]
    if residual_threshold is None:
        tol = RELATIVE_PLANE_TOLERANCE * float(np.median(np.linalg.norm(p, axis=1)))
    else:
        tol = float(residual_threshold)
        if not (np.isfinite(tol) and tol > 0):
            raise ParamError(f"estimate_up: residual_threshold must be > 0, got {residual_threshold!r}")

    model, inliers = ransac(p, PlaneModel, min_samples=3, residual_threshold=tol,
                            max_trials=int(max_trials), rng=rng)
    if not model or inliers is None or not np.any(inliers):
        raise InputError(path, f"no plane found among the {len(p)} points {where} "
                               "(give --up X,Y,Z)")
    normal = model.normal
    if model.offset < 0:  # the camera (origin) on the positive side: n · 0 + d > 0
        normal = -normal
    angle = float(np.degrees(np.arccos(np.clip(normal @ CAMERA_DOWN_UP, -1.0, 1.0))))
    return normal, float(np.count_nonzero(inliers)) / len(p), angle


def not_the_ground(share: float, angle_deg: float) -> str | None:
    """Why a plane ``estimate_up`` found is not the ground (None where it may be): tilted
    more than MAX_GROUND_TILT_DEG from a level camera's up, or holding less than
    MIN_GROUND_SHARE of the points. share in [0, 1]; angle_deg in [0, 180]."""
    if angle_deg > MAX_GROUND_TILT_DEG:
        return f"it is {angle_deg:.1f}° from a level camera's up (more than {MAX_GROUND_TILT_DEG:g}°)"
    if share < MIN_GROUND_SHARE:
        return f"it holds {share:.0%} of the points below the horizon (less than {MIN_GROUND_SHARE:.0%})"
    return None
