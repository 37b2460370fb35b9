"""A recorded drive as data: frames of one LiDAR and one camera, calibrated, with poses.

Every layout a drive is recorded in (KITTI odometry / SemanticKITTI today: kitti.py) is
read into a :class:`Drive`, so what follows (the fusion, the snow, the output) never asks
which layout it came from. Layouts register in ``LAYOUTS`` (the formats' Registry type),
one module each; ``read_drive`` tries them in order, asking each whether a folder is its
own. No GL here.

Frames and axes: the log's world is its own (KITTI: the first camera's frame, x right, y
down, z forward); ``sensor_to_world`` (4, 4) float64 puts the LiDAR's points (KITTI's
Velodyne frame: x forward, y left, z up) into it; ``camera_to_world`` (4, 4) float64 puts
the camera's (OpenCV axes: x right, y down, z forward) there; K (3, 3) float64 px is the
camera's, top-left pixel centre at (0, 0). ``up`` (3,) is the world's up: the LiDAR's z.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..formats.registry import Registry

#: The layouts drives are read from, in the order they are tried. Each Format's ``read``
#: is ``read(folder: Path) -> Drive`` and its ``sniff`` ``sniff(folder: Path) -> bool``
#: (whether the folder is in that layout: its marker files are there).
LAYOUTS = Registry("drive")


@dataclass(frozen=True, eq=False)
class DriveFrame:
    """One instant of a drive. index: its number in the log (KITTI's NNNNNN); time: seconds;
    sweep: the LiDAR file; labels: its per-point labels file or None; image: the camera's
    file; sensor_to_world, camera_to_world: (4, 4) float64 (see the module)."""

    index: int
    time: float
    sweep: Path
    labels: Path | None
    image: Path
    sensor_to_world: np.ndarray
    camera_to_world: np.ndarray


@dataclass(frozen=True, eq=False)
class Drive:
    """A recorded drive. root: its folder; layout: the LAYOUTS kind it was read as;
    frames: in time order; K: (3, 3) float64 the camera's intrinsics, px; size: (w, h)
    of its images; up: (3,) float64 unit world up (the LiDAR's z, averaged over the
    frames); files: what the layout keeps beside the frames (name -> Path), copied as
    they are into the snowy drive; points: (n_frames,) int64 returns in each sweep; kept:
    where ``select`` took some frames, their places in the log (its files' lines), else None."""

    root: Path
    layout: str
    frames: tuple[DriveFrame, ...]
    K: np.ndarray
    size: tuple[int, int]
    up: np.ndarray
    files: dict
    points: np.ndarray
    kept: tuple | None = None

    def __len__(self) -> int:
        return len(self.frames)

    def __repr__(self) -> str:
        labelled = sum(f.labels is not None for f in self.frames)
        return (f"<Drive {self.root.name} ({self.layout}): {len(self.frames)} frames, "
                f"{int(self.points.sum()):,} returns, {self.size[0]}×{self.size[1]} images, "
                f"{labelled} labelled>")

    @property
    def labelled(self) -> bool:
        """Whether every frame has its labels."""
        return all(f.labels is not None for f in self.frames)


def select(drive: Drive, frames: str | None) -> Drive:
    """The drive's frames ``frames`` ("A:B": frame numbers A to B - 1 as the log numbers them;
    either end may be left out), or the whole drive for None. ParamError for a range that is
    not one or holds no frame."""
    from dataclasses import replace

    from ..errors import ParamError

    if frames is None:
        return drive
    try:
        a, b = (int(v) if v.strip() else None for v in frames.split(":"))
    except ValueError:
        raise ParamError(f"--frames must be A:B (frame numbers, either may be left out), not {frames!r}") from None
    keep = [i for i, f in enumerate(drive.frames) if (a is None or f.index >= a) and (b is None or f.index < b)]
    if not keep:
        first, last = drive.frames[0].index, drive.frames[-1].index
        raise ParamError(f"--frames {frames}: the drive's frames are {first} to {last}; none is in that range")
    return replace(drive, frames=tuple(drive.frames[i] for i in keep), points=drive.points[keep],
                   up=mean_up([drive.frames[i].sensor_to_world for i in keep]),
                   kept=tuple(keep))


def mean_up(poses) -> np.ndarray:
    """(3,) unit mean of the sensors' z axes in the world (``poses``: (4, 4) sensor-to-world)."""
    z = np.mean([np.asarray(p, np.float64)[:3, 2] for p in poses], axis=0)
    return z / np.linalg.norm(z)


def read_drive(path, layout: str | None = None) -> Drive:
    """The drive in folder ``path``, in ``layout`` (a LAYOUTS kind) or the first layout
    that takes the folder. InputError for a missing folder or one no layout takes."""
    folder = Path(path)
    if not folder.is_dir():
        raise InputError(folder, "no such folder (a drive is a folder: KITTI's velodyne/, image_2/, calib.txt, "
                                 "poses.txt, times.txt)" if not folder.exists() else "not a folder: a drive is one")
    if layout is not None:
        if layout not in LAYOUTS:
            raise InputError(folder, f"no drive layout {layout!r} (known: {', '.join(f.kind for f in LAYOUTS)})")
        return LAYOUTS[layout].read(folder)
    for fmt in LAYOUTS:
        if fmt.sniff(folder):
            return fmt.read(folder)
    expected = "; ".join(f"{f.name}: {f.expected}" for f in LAYOUTS)
    raise InputError(folder, f"not a drive in any layout snowcover reads ({expected})")
