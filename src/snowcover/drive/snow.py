"""Snow on a real sweep: every return's beam cast on the snowy surface, in the sweep's order.

A return is the sensor's origin o, a unit direction d and a measured range r. Its beam is
cast twice with Embree (lidar.Target): against the fused surface without snow (distance
t_bare) and with it (t_snow, the snow's coverage f_p and depth at the hit). Where

- the return lies on the fused surface, |t_bare - r| <= ``on_surface`` (it is the static
  scene's, not a car that has since gone or a wall the fusion missed), and
- the snow is met first, t_snow < t_bare - MIN_RISE_M,

the return moves towards the sensor by what the snow adds along its beam, to r - (t_bare -
t_snow) (its own measured noise kept), takes the intensity of snow blended in by f_p
(lidar.SNOW_REFLECTIVITY times the cosine of the incidence on the snowy face, as
lidar.sweep gives a simulated return) and, where f_p >= lidar.SNOW_LABEL_THRESHOLD, the
class 111 (accumulated snow) with instance 0. Every other return keeps its position,
intensity, class and instance. One return out for each return in, in the same order. No GL
here.
"""

from __future__ import annotations

import numpy as np

from ..lidar import ACCUMULATED_SNOW, SNOW_LABEL_THRESHOLD, SNOW_REFLECTIVITY
from ..lidar.sweep import plane_hits, snow_at
from .kitti import CLASS_MASK, INSTANCE_SHIFT

#: A return moves only where the snow adds at least this along its beam, metres (below it,
#: the snowy and the bare surface are the same face to rounding).
MIN_RISE_M = 1e-3
#: A return lies on the fused surface where its range is within this many voxels of the
#: surface's distance along its beam, plus SURFACE_SIGMAS of the sensor's range noise.
SURFACE_VOXELS, SURFACE_SIGMAS = 2.0, 3.0


def surface_tolerance(voxel_m: float, sigma_m: float) -> float:
    """How far (metres) a return may lie from the fused surface along its beam and be its."""
    return SURFACE_VOXELS * voxel_m + SURFACE_SIGMAS * sigma_m


def _first(target, origin, d):
    """(t (n,) float64 distance to the first hit, inf on a miss; face (n,) int64, -1 on a miss;
    facing (n,) cosine against the face's normal)."""
    face, _ = target.cast(np.broadcast_to(origin, d.shape), d)
    t = np.full(len(d), np.inf)
    facing = np.zeros(len(d))
    hit = face >= 0
    if hit.any():
        th, fh = plane_hits(target, origin, d[hit], face[hit])
        t[hit], facing[hit] = np.where(th > 0, th, np.inf), fh
    return t, face, facing


def snow_on_returns(points, intensity, labels, sensor_to_world, bare, snowy, on_surface: float):
    """The snowy sweep of one frame.

    points: (n, 3) float32 returns in the sensor frame; intensity: (n,) float32; labels: (n,)
    uint32 (class | instance << 16) or None (every return 0 unlabeled); sensor_to_world:
    (4, 4) float64 into the world the targets are in; bare, snowy: lidar.Target of the fused
    surface without and with snow; on_surface: metres (``surface_tolerance``).

    Returns (points (n, 3) float32, intensity (n,) float32, labels (n,) uint32, moved (n,)
    bool, rise (n,) float32 metres each return came nearer along its beam, front (n,) bool:
    the return lies nearer than the fused surface along its beam by more than
    ``on_surface``, or has no surface behind it: something the fusion does not hold)."""
    p = np.asarray(points, np.float64)
    if not len(p):  # a sweep with no returns: nothing to cast
        empty = np.zeros(0, bool)
        return (np.zeros((0, 3), np.float32), np.zeros(0, np.float32), np.zeros(0, np.uint32), empty,
                np.zeros(0, np.float32), empty)
    r = np.linalg.norm(p, axis=1)
    ok = r > 0
    local = np.where(ok[:, None], p / np.where(ok, r, 1.0)[:, None], (1.0, 0.0, 0.0))
    pose = np.asarray(sensor_to_world, np.float64)
    d = local @ pose[:3, :3].T
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = pose[:3, 3]
    t_bare, _, _ = _first(bare, o, d)
    t_snow, face, facing = _first(snowy, o, d)
    with np.errstate(invalid="ignore"):  # inf - inf where a beam misses both
        rise = t_bare - t_snow
    moved = ok & (np.abs(t_bare - r) <= on_surface) & np.isfinite(t_snow) & (rise > MIN_RISE_M)
    labels = np.zeros(len(p), np.uint32) if labels is None else np.asarray(labels, np.uint32).copy()
    out_i = np.asarray(intensity, np.float32).copy()
    out_p = np.asarray(points, np.float32).copy()
    if moved.any():
        idx = np.flatnonzero(moved)
        fp, _, _, _ = snow_at(snowy, face[idx], o + d[idx] * t_snow[idx, None])
        new_r = r[idx] - rise[idx]
        out_p[idx] = (local[idx] * new_r[:, None]).astype(np.float32)
        snow_i = SNOW_REFLECTIVITY * np.abs(facing[idx])
        out_i[idx] = ((1.0 - fp) * out_i[idx] + fp * snow_i).astype(np.float32)
        snowed = idx[fp >= SNOW_LABEL_THRESHOLD]
        labels[snowed] = np.uint32(ACCUMULATED_SNOW)  # instance 0
    rise = np.where(moved, rise, 0.0).astype(np.float32)
    front = ok & (r < t_bare - on_surface)
    return out_p, out_i, labels, moved, rise, front


def classes(labels) -> np.ndarray:
    """(n,) the class of each .label entry (its lower 16 bits)."""
    return np.asarray(labels, np.uint32) & CLASS_MASK


def instances(labels) -> np.ndarray:
    """(n,) the instance of each .label entry (its upper 16 bits)."""
    return np.asarray(labels, np.uint32) >> INSTANCE_SHIFT
