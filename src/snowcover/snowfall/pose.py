"""Where a snowfall's meshes are at a moment, and what of that shapes the snow."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .timeline import Timeline


@dataclass(frozen=True)
class Pose:
    """Where every mesh is: per mesh a (4, 4) rigid object-to-world matrix, or None where
    the file put it; sky_points (k, 3): what the occlusion map is fitted to (everywhere the
    meshes go over the snowfall, so its texels stay put while one moves), or None: the
    scene as it stands."""

    transforms: tuple
    sky_points: np.ndarray | None = field(default=None, compare=False, repr=False)
    #: hash of sky_points' bytes, when the maker knows it (a snowfall's are the same all along)
    points_hash: int | None = field(default=None, compare=False, repr=False)

    @property
    def key(self):
        """A hashable key of the pose (for the engine's caches)."""
        points = self.points_hash
        if points is None and self.sky_points is not None:
            points = hash(np.ascontiguousarray(self.sky_points).tobytes())
        return (tuple(None if t is None else np.asarray(t, np.float64).tobytes() for t in self.transforms), points)

    @property
    def still(self) -> bool:
        return all(t is None for t in self.transforms) and self.sky_points is None


def shape_key(pose: Pose, direction) -> tuple:
    """What f_p depends on that changes in time: each mesh's matrix (bytes, or None where
    it does not move) and the snow's direction (the sky points are the snowfall's own)."""
    return (tuple(None if m is None else np.asarray(m, np.float64).tobytes() for m in pose.transforms),
            tuple(float(c) for c in direction))


#: Most instants sampled to find everywhere the moving meshes go (for the sky map's fit).
SWEEP_SAMPLES = 512


def swept_points(scene, timeline: Timeline):
    """(k, 3) float64: every vertex of the meshes that stay, and the corners of each moving
    mesh's box at the timeline's keys and at SWEEP_SAMPLES instants between; None when
    nothing moves (the map is then fitted as for a single frame)."""
    moving = timeline.moving(scene)
    if not any(moving):
        return None
    times = set(np.linspace(0.0, timeline.duration_h, SWEEP_SAMPLES).tolist())
    for move in timeline.moves:
        times.update(move.track.times)
    still = [m.positions.astype(np.float64) for m, mv in zip(scene.meshes, moving) if not mv]
    corners = []
    for t in sorted(times):
        for m, mv, tr in zip(scene.meshes, moving, timeline.transforms(scene, t)):
            if mv:
                lo, hi = m.bounds
                box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
                corners.append(box @ tr[:3, :3].T + tr[:3, 3])
    return np.concatenate(still + corners)
