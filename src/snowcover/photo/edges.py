"""Where a depth map's surface runs on and which way it faces, from the depth's own steps.

Two questions a depth mesh asks of its grid, answered in inverse depth q = 1/z, which is
affine in the image over any plane (q = a u + b v + c), so a plane's q changes by the
same amount from pixel to pixel, however grazing the angle it is seen at:

- ``surface_edges``: does the surface run on across the edge between two neighbouring
  grid pixels? Yes where the step across it is what the slope on *both* sides predicts (a
  floor seen at 88° from its normal is one surface at any stride), or where the step is a
  small share of the depth (a crease, a corner); no at a silhouette, where the step is
  predicted by neither side's slope.
- ``support_normals``: each pixel's normal, taken over as many pixels as the depth's own
  precision calls for (``DepthSteps``): where one step of the depth (a disparity level, a
  millimetre of a 16-bit PNG) is a large share of a pixel's footprint, the normal of the
  neighbouring pixels is a staircase's tread or riser; across 2r pixels it is the surface's.

No GL here: numpy only. Shapes: q (gh, gw) float64 inverse depth, NaN without data; points
(gh, gw, 3) float64 in the camera's axes (x right, y down, z forward).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Largest share (ratio of the nearer pixel's inverse depth) by which the step across an
#: edge may differ from what the slope on each side predicts, for the edge to run on one
#: surface: twice a 1 % sensor noise's second difference, where a silhouette 3 % apart in
#: depth (6 cm at 2 m) is cut.
MAX_SLOPE_RESIDUAL = 0.02
#: A step this small a share of the depth joins the two pixels whatever the slopes say (a
#: crease, a corner, a one-pixel-wide part whose sides have no slope): ratio.
SMALL_STEP = 0.01
#: An edge whose step only one side's slope predicts is kept up to this relative depth step
#: (ratio; the cut of the grid model before, rgbd.MAX_DEPTH_JUMP): a strip of floor two
#: pixels high between the wall it meets and a silhouette, where a ramp of flying pixels
#: (a depth's blur across a silhouette) is cut where its steps exceed it.
ONE_SIDE_STEP = 0.05
#: Largest angle (degrees) one step of the depth may tilt a normal: where a pixel's
#: neighbours would tilt it more, its normal is taken over more pixels (support_normals).
MAX_STEP_TILT_DEG = 15.0
#: Radii tried for a normal's support, grid steps (each twice the last); the largest is
#: the most a normal is averaged over.
SUPPORT_RADII = (1, 2, 4, 8, 16, 32)
#: How far from a plane (ratio of the centre's inverse depth: the second difference over a
#: support's radius) the support's far pixels may lie and still be the centre's surface.
SUPPORT_BEND = 0.02
#: A disparity map's precision where nothing says it, pixels: the quarter pixel stereo
#: matchers' sub-pixel fits reach (SGM's output steps are 1/16 px, its error about 1/4).
DISPARITY_PRECISION_PX = 0.25
#: A float depth map's precision where nothing says it, as a share of the depth: a good
#: RGB-D sensor's 0.2 % (1 mm at 0.5 m, 4 mm at 2 m).
FLOAT_DEPTH_PRECISION = 0.002


@dataclass(frozen=True)
class DepthSteps:
    """The smallest change a depth map can record at depth z, metres:
    ``absolute + relative · z + z² / disparity_fb · disparity_px``.

    absolute: metres (one unit of an integer file: 0.001 for millimetres); relative: a
    share of the depth (a float file's noise); disparity_fb: focal (px) × baseline (m) of a
    disparity map, with disparity_px its precision in pixels (one level: d = fB/z, so one
    level is z²/fB metres)."""

    absolute: float = 0.0
    relative: float = FLOAT_DEPTH_PRECISION
    disparity_fb: float | None = None
    disparity_px: float = DISPARITY_PRECISION_PX

    def at(self, z: np.ndarray) -> np.ndarray:
        """(…) metres: one step of the depth at depths ``z`` (…) metres."""
        z = np.asarray(z, dtype=np.float64)
        step = self.absolute + self.relative * z
        if self.disparity_fb:
            step = step + z * z * self.disparity_px / self.disparity_fb
        return step

    @property
    def said(self) -> str:
        if self.disparity_fb:
            return f"a disparity's {self.disparity_px:g} px"
        if self.absolute:
            return f"{self.absolute * 1000:g} mm a unit of the file" + (
                f" + {self.relative:.2%} of the depth" if self.relative else "")
        return f"{self.relative:.2%} of the depth"


def _slope_ok(q, step, axis, bound):
    """((edges) bool, (edges) bool): whether the step across each edge along ``axis`` is what
    the slopes on both of its sides predict, within ``bound`` (an edge with no slope on a
    side judged by the other), and whether the slope on either side does."""
    n = q.shape[axis]
    take = lambda a, lo, hi: np.take(a, np.arange(lo, hi), axis=axis)  # noqa: E731
    before = np.full(step.shape, np.nan)
    after = np.full(step.shape, np.nan)
    idx = [slice(None)] * 2
    idx[axis] = slice(1, None)
    before[tuple(idx)] = take(step, 0, n - 2)     # the edge before it, on the first pixel's side
    idx[axis] = slice(0, -1)
    after[tuple(idx)] = take(step, 1, n - 1)      # the edge after it, on the second pixel's side
    with np.errstate(invalid="ignore"):
        near_before, near_after = np.abs(step - before) <= bound, np.abs(step - after) <= bound
    has_b, has_a = np.isfinite(before), np.isfinite(after)
    both = (near_before | ~has_b) & (near_after | ~has_a) & (has_b | has_a)
    return both, near_before | near_after


def surface_edges(q: np.ndarray, max_residual: float = MAX_SLOPE_RESIDUAL, small_step: float = SMALL_STEP,
                  max_step: float = ONE_SIDE_STEP) -> tuple[np.ndarray, np.ndarray]:
    """Which grid edges the surface runs across.

    q: (gh, gw) inverse depth, NaN without data. Returns (across, down): (gh, gw - 1) bool
    for the edge between columns j and j + 1, (gh - 1, gw) for rows i and i + 1. An edge
    runs on where both pixels have depth and its step is at most ``small_step`` of the
    nearer pixel's q, or it is what the slopes on both sides predict within ``max_residual``
    of it (see the module's docstring), or the slope on one side predicts it and it is at
    most ``max_step`` (a relative depth step: a strip of floor between a crease and a
    silhouette has a slope on one side only).
    """
    out = []
    for axis in (1, 0):
        a = np.take(q, np.arange(q.shape[axis] - 1), axis=axis)
        b = np.take(q, np.arange(1, q.shape[axis]), axis=axis)
        step = b - a
        near = np.fmax(a, b)  # the nearer pixel's inverse depth
        both, either = _slope_ok(q, step, axis, max_residual * near)
        with np.errstate(invalid="ignore"):
            ok = (np.abs(step) <= small_step * near) | both | (either & (np.abs(step) <= max_step * np.fmin(a, b)))
        out.append(ok & np.isfinite(step))
    return out[0], out[1]


def support_normals(points: np.ndarray, steps: DepthSteps, focal_px: float, stride: int = 1,
                    fallback: np.ndarray | None = None) -> np.ndarray:
    """(gh, gw, 3) float64 unit normals facing the camera, each over the support its depth's
    steps call for.

    points: (gh, gw, 3) float64 camera-axis points on a grid of ``stride`` pixels (NaN
    without data); steps: the depth's precision; focal_px: the focal length, pixels.
    At depth z a support of radius r grid steps spans 2 r · stride · z / f metres, so one
    step of the depth tilts its normal by about atan(step(z) · f / (2 r · stride · z));
    each pixel takes the smallest radius of SUPPORT_RADII that keeps that within
    MAX_STEP_TILT_DEG, or the largest whose four far pixels (left, right, up, down) lie
    on its surface (within SUPPORT_BEND of a plane through it), whichever is smaller.
    ``fallback``: (gh, gw, 3) normals where not even radius 1 is on one surface (the grid
    cells' own), else zero there.
    """
    p = np.asarray(points, dtype=np.float64)
    z = p[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.where(z > 0, 1.0 / z, np.nan)
        need = steps.at(z) * focal_px / (2.0 * stride * z * math.tan(math.radians(MAX_STEP_TILT_DEG)))
    gh, gw = q.shape
    out = np.zeros_like(p) if fallback is None else np.array(fallback, dtype=np.float64)
    done = np.zeros((gh, gw), bool)
    best = np.zeros_like(p)
    have = np.zeros((gh, gw), bool)
    for r in SUPPORT_RADII:
        if 2 * r >= min(gh, gw):
            break
        tangents = []
        ok = np.ones((gh, gw), bool)
        for axis in (1, 0):
            fwd, back = np.full_like(p, np.nan), np.full_like(p, np.nan)
            qf, qb = np.full_like(q, np.nan), np.full_like(q, np.nan)
            if axis == 1:
                fwd[:, :-r], back[:, r:], qf[:, :-r], qb[:, r:] = p[:, r:], p[:, :-r], q[:, r:], q[:, :-r]
            else:
                fwd[:-r], back[r:], qf[:-r], qb[r:] = p[r:], p[:-r], q[r:], q[:-r]
            with np.errstate(invalid="ignore"):
                ok &= np.abs(qf + qb - 2.0 * q) <= SUPPORT_BEND * q
            tangents.append(fwd - back)
        n = np.cross(tangents[1], tangents[0])  # down × right: towards the camera (-z)
        length = np.linalg.norm(n, axis=-1)
        with np.errstate(invalid="ignore"):  # a seen surface faces its camera: n · p < 0
            ok &= np.isfinite(length) & (length > 0) & ~done & (np.einsum("...i,...i->...", n, p) < 0)
        best[ok] = n[ok] / length[ok, None]
        have |= ok
        done |= ~ok | (need <= r)  # a pixel stops at its first failed radius, or at the one it needs
        if done.all():
            break
    out[have] = best[have]
    return out
