"""One process's share of a drive's frames: the snowy surface made once, each frame written.

A ``DriveWorker`` reads the drive and the fused surface (job.py), turns them y up together
(photo/twin.level: the drive's up, the LiDAR's z, to +y), makes the snow once on its own
GL context (the per-vertex snow of the surface, refined where the snow changes, or a
snowfall's instant) and builds two Embree targets: the surface bare and snowy. Each frame
is then its sweep's returns snowed (snow.py) and its camera image drawn through its
calibration with the same snow over the photo (twin.snow_over), written as::

    velodyne/NNNNNN.bin, labels/NNNNNN.label    the snowy sweep, one return per return in
    image_2/NNNNNN.png                           the snowy photo
    mask_2/NNNNNN.png                            255 where the snow's coverage >= the threshold
    snow_2/NNNNNN.npy, thickness_2/NNNNNN.npy    with aov: coverage in [0, 1], depth (m), float32
    .snowcover/frames/NNNNNN.json                the frame's record, written last

Every file is written whole or not at all. Frames are independent of each other and of
the worker that makes them, so the output is the same however many workers there are.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..lidar import ACCUMULATED_SNOW
from ..outputs import atomic_path
from . import kitti
from .job import DriveJob, frame_record_path, load_surface

MASKS, SNOW_AOV, THICKNESS_AOV = "mask_2", "snow_2", "thickness_2"


def level_drive(drive, mesh):
    """(twin, rotation (4, 4) drive world -> snowcover's y-up world): the drive as a
    capture of its camera frames (photo/capture.View) and its fused ``mesh``, levelled by
    the drive's up."""
    from ..photo.capture import Capture, View
    from ..photo.twin import level
    from ..scene import METRES, Scene

    views = tuple(View(f"{f.index:06d}.png", f.image, drive.size, drive.K, "PINHOLE", (), f.camera_to_world)
                  for f in drive.frames)
    capture = Capture(drive.root, "kitti", views, None)
    twin = level(capture, Scene([mesh], source=f"{drive.root} (fused)", unit=METRES), drive.up)
    rotation = np.eye(4)
    rotation[:3, :3] = twin.rotation
    return twin, rotation


class DriveWorker:
    """``make_many(indices)`` snows those frames of ``job`` and writes them; a record each."""

    def __init__(self, job: DriveJob):
        from ..lidar import Target
        from ..lidar.sensors import sensor_named
        from .log import read_drive, select

        self.job = job
        self.drive = select(read_drive(job.log), job.frames)
        self.twin, self.rotation = level_drive(self.drive, load_surface(job))
        self.sensor = sensor_named(job.sensor)
        self.renderer = None
        self.instant = self.control = None
        snowy = self._snow()
        self.bare = Target.bare(self.twin.scene)
        self.snowy = Target(snowy)
        self.surface_triangles = int(sum(len(m.faces) for m in snowy))

    def _snow(self):
        """The snowy meshes (export.snowy_meshes) on this worker's renderer's engine."""
        from ..export import snowy_meshes
        from ..renderer import Renderer

        self.renderer = Renderer(self.drive.size)
        engine, scene = self.renderer.engine, self.twin.scene
        if self.job.control is not None:
            from ..formats import load_control

            self.control = load_control(self.job.control)
        if self.job.timeline is not None:
            from ..snowfall.fall import Snowfall
            from ..snowfall.timeline import Timeline

            timeline = Timeline.read(self.job.timeline)
            fall = Snowfall(scene, timeline, self.job.params)
            fall.run(engine, timeline.duration_h if self.job.at is None else self.job.at, control=self.control)
            self.instant = fall.instant()
        return snowy_meshes(engine, scene, self.job.params, control=self.control, instant=self.instant)

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.release()
            self.renderer = None

    def make_many(self, indices) -> list:
        return [self.frame(i) for i in indices]

    def _behind_what_moved(self, frame, f, points, tolerance):
        """(the frame without snow where the sweep's returns off the fused surface stand in
        front of it (occlude.py), how many pixels that is)."""
        from dataclasses import replace

        from .occlude import in_front, window

        velodyne_to_camera = np.linalg.inv(np.asarray(f.camera_to_world)) @ np.asarray(f.sensor_to_world)
        cam = points.astype(np.float64) @ velodyne_to_camera[:3, :3].T + velodyne_to_camera[:3, 3]
        hide = in_front(cam, self.drive.K, self.drive.size, frame.depth, tolerance, window(self.sensor, self.drive.K))
        hide &= frame.snow > 0
        if not hide.any():
            return frame, 0
        keep = ~hide
        return replace(frame, snow=np.where(keep, frame.snow, 0.0).astype(frame.snow.dtype),
                       color=np.where(keep[..., None], frame.color, 0.0).astype(frame.color.dtype),
                       thickness=np.where(keep, frame.thickness, 0.0).astype(frame.thickness.dtype)), int(hide.sum())

    def frame(self, position: int) -> dict:
        """Snow frame ``position`` (its place in the drive) and write its files; its record."""
        from ..outputs import npy_writer, write_image
        from ..photo.composite import snow_mask
        from ..photo.fuse import read_view_image
        from ..photo.twin import snow_over
        from .snow import snow_on_returns, surface_tolerance

        t0 = time.perf_counter()
        f = self.drive.frames[position]
        xyzi = kitti.read_sweep(f.sweep)
        labels = kitti.read_label_file(f.labels, len(xyzi)) if f.labels is not None else None
        view = self.twin.views[position]
        photo = read_view_image(view)
        t1 = time.perf_counter()
        pose = self.rotation @ np.asarray(f.sensor_to_world, np.float64)
        tolerance = surface_tolerance(self.job.voxel, self.sensor.range_sigma_m)
        points, intensity, out_labels, moved, rise, front = snow_on_returns(
            xyzi[:, :3], xyzi[:, 3], labels, pose, self.bare, self.snowy, tolerance)
        t2 = time.perf_counter()
        camera = self.twin.camera(view, self.drive.K, self.drive.size)
        frame = self.renderer.render(self.twin.scene, camera, self.job.params, self.control, instant=self.instant)
        frame, hidden = self._behind_what_moved(frame, f, xyzi[front, :3], tolerance)
        snowy_photo = snow_over(frame, photo)
        mask = (snow_mask(frame, self.job.mask_threshold) * 255).astype(np.uint8)
        t3 = time.perf_counter()
        out, stem = Path(self.job.out), f"{f.index:06d}"
        for sub in (kitti.SWEEPS, kitti.LABELS, kitti.IMAGES, MASKS):
            (out / sub).mkdir(parents=True, exist_ok=True)
        bin_path, label_path = out / kitti.SWEEPS / f"{stem}.bin", out / kitti.LABELS / f"{stem}.label"
        with atomic_path(bin_path) as tmp_bin, atomic_path(label_path) as tmp_label:
            kitti.write_sweep_files(tmp_bin, tmp_label, np.column_stack([points, intensity]), out_labels)
        write_image(out / kitti.IMAGES / f"{stem}.png", snowy_photo)
        write_image(out / MASKS / f"{stem}.png", mask)
        if self.job.aov:
            for sub, layer in ((SNOW_AOV, frame.snow), (THICKNESS_AOV, frame.thickness)):
                (out / sub).mkdir(parents=True, exist_ok=True)
                path = out / sub / f"{stem}.npy"
                with atomic_path(path) as tmp:
                    npy_writer(np.where(frame.mask, layer, 0.0))(tmp)
        t4 = time.perf_counter()
        snowed = int(np.sum((out_labels & kitti.CLASS_MASK) == ACCUMULATED_SNOW))
        record = {"index": f.index, "time": f.time, "returns": int(len(points)), "moved": int(moved.sum()),
                  "snow_returns": snowed, "mean_rise_m": float(rise[moved].mean()) if moved.any() else 0.0,
                  "mask_share": float(np.mean(mask > 0)), "pixels_behind_what_moved": hidden,
                  "surface_triangles": self.surface_triangles,
                  "seconds": {"read": t1 - t0, "sweep": t2 - t1, "image": t3 - t2, "write": t4 - t3}}
        path = frame_record_path(self.job, f.index)
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(record) + "\n")
        return record
