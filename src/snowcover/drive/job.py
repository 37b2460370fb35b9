"""What a drive's snow run makes, its key, and the fused surface it shares between workers.

A ``DriveJob`` (picklable: it travels to worker processes and Ray actors) says what to
make. ``prepare`` checks the output folder against the job (a folder made by another job
is refused; one made by this job is resumed: its fused surface is read back and its
finished frames kept), then fuses the sweeps once (fuse.py) into ``.snowcover/surface.npz``
inside the output, which every worker reads. The key of a job is derived from its fields
and from the log's files (their names, sizes and modification times), so a changed option
or a changed log never resumes an old run. No GL here.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..outputs import atomic_path
from .fuse import DEFAULT_MAX_RANGE_M, DEFAULT_MAX_TRIANGLES, DEFAULT_VOXEL_M, MOVING_CLASSES

#: The run's own files inside the output folder (KITTI's tools ignore a dot folder).
STATE = ".snowcover"
KEY_FILE, SURFACE_FILE, FRAMES = "job.json", "surface.npz", "frames"
#: What the key is made of beyond the job's fields: a change to this code's output.
KEY_VERSION = 1


@dataclass(frozen=True)
class DriveJob:
    """A snow run of a drive. log: the drive's folder; out: the output folder; sensor: a
    built-in sensor's name or a sensor TOML (the grid the sweeps are fused on); params:
    SnowParams; voxel, max_range: metres; max_triangles: the fused surface's most;
    exclude: classes left out of the fusion; timeline, at: a snowfall and its instant
    (hours) or None; control: a control map file or None; aov: write snow_2/,
    thickness_2/ (npy) too; mask_threshold: the coverage mask_2/ marks, in [0, 1]; frames:
    "A:B", the frames snowed (log.select), or None for all."""

    log: str
    out: str
    sensor: str
    params: object
    voxel: float = DEFAULT_VOXEL_M
    max_range: float = DEFAULT_MAX_RANGE_M
    max_triangles: int = DEFAULT_MAX_TRIANGLES
    exclude: tuple = MOVING_CLASSES
    timeline: str | None = None
    at: float | None = None
    control: str | None = None
    aov: bool = False
    mask_threshold: float = 0.5
    frames: str | None = None

    @property
    def state(self) -> Path:
        return Path(self.out) / STATE

    def key(self, drive) -> str:
        """The job's key (hex): its fields (the params as their dict), the files of the log
        and of the timeline, control map and sensor file it names."""
        fields = asdict(self)
        fields.pop("out")
        for name in ("log", "sensor", "timeline", "control"):  # however the paths were spelt
            if fields[name] is not None and Path(fields[name]).exists():
                fields[name] = str(Path(fields[name]).resolve())
        fields["params"] = self.params.to_dict()
        files = [p for f in drive.frames for p in (f.sweep, f.labels, f.image) if p is not None]
        files += list(drive.files.values()) + [Path(p) for p in (self.timeline, self.control, self.sensor)
                                               if p is not None and Path(p).is_file()]
        stamps = [(str(Path(p).resolve()), Path(p).stat().st_size, Path(p).stat().st_mtime_ns) for p in files]
        text = json.dumps({"version": KEY_VERSION, "job": fields, "files": stamps}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()


def frame_record_path(job: DriveJob, index: int) -> Path:
    return job.state / FRAMES / f"{index:06d}.json"


def done(job: DriveJob, index: int) -> bool:
    """Whether frame ``index`` is written (its record is written last)."""
    return frame_record_path(job, index).is_file()


def prepare(job: DriveJob, drive, sensor, progress=None) -> dict:
    """Make (or resume) the output folder and its fused surface; returns the fusion's report
    (fuse.fuse_drive's, read back when resumed, with "resumed": True). OutputError where the
    folder holds another job's output or files that are not a drive's."""
    out, state = Path(job.out), job.state
    if out.exists() and not out.is_dir():
        raise OutputError(out, "exists and is not a folder")
    key = job.key(drive)
    key_path = state / KEY_FILE
    if key_path.is_file():
        try:
            stored = json.loads(key_path.read_text(encoding="utf-8")).get("key")
        except (ValueError, UnicodeDecodeError, AttributeError):
            stored = None
        if stored != key:
            raise OutputError(out, "holds the snow of another drive or other options (its .snowcover/job.json "
                                   "differs): give another folder, or remove this one")
        report = load_report(job)
        if report is not None and (state / SURFACE_FILE).is_file():
            return {**report, "resumed": True}
    elif out.is_dir() and any(out.iterdir()):
        raise OutputError(out, "is not empty and holds no snowcover drive run: give an empty or new folder")
    from .fuse import fuse_drive

    mesh, report = fuse_drive(drive, sensor, job.voxel, job.max_range, job.max_triangles, job.exclude, progress)
    (state / FRAMES).mkdir(parents=True, exist_ok=True)
    with atomic_path(key_path) as tmp:
        tmp.write_text(json.dumps({"key": key}) + "\n")
    with atomic_path(state / SURFACE_FILE) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, positions=mesh.positions.astype(np.float32), faces=mesh.faces.astype(np.int64),
                     report=np.array(json.dumps(report)))
    return report


def load_report(job: DriveJob) -> dict | None:
    path = job.state / SURFACE_FILE
    if not path.is_file():
        return None
    with np.load(path) as data:
        return json.loads(str(data["report"]))


def load_surface(job: DriveJob):
    """The fused surface ``prepare`` saved: a Mesh in the drive's world."""
    from ..scene import Mesh

    with np.load(job.state / SURFACE_FILE) as data:
        return Mesh(positions=data["positions"], faces=data["faces"], name="fused")


def clear_stale(job: DriveJob) -> None:
    """Remove what a killed worker left half-written (temporary files of atomic writes)."""
    out = Path(job.out)
    for stale in out.glob("*/.*.*"):
        if stale.is_file():
            stale.unlink(missing_ok=True)
    for stale in (job.state / FRAMES).glob(".*.json"):
        stale.unlink(missing_ok=True)
