"""Recorded drives, snowed: a LiDAR's sweeps and a camera's frames, calibrated and posed.

The face is ``read_drive(folder)`` -> ``Drive`` (log.py; each layout a module registered in
``LAYOUTS``: kitti.py). The steps are modules of their own: fuse.py (``fuse_drive``, the
static scene from the sweeps), snow.py (``snow_on_returns``, a sweep's returns on the snowy
surface), job.py and worker.py (``DriveJob``, ``DriveWorker``: what ``snowcover drive``
runs), record.py (``record``, ``street_drive``: a drive recorded from a scene). No GL at
import.
"""

from . import kitti  # noqa: F401  (registers the KITTI odometry / SemanticKITTI layout)
from .log import LAYOUTS, Drive, DriveFrame, read_drive

__all__ = ["LAYOUTS", "Drive", "DriveFrame", "read_drive"]
