"""Every photo of a capture with its snowy twin and masks, here, in processes or on Ray.

A ``CaptureJob`` says what to make (picklable: it travels to worker processes and Ray
actors); each worker reads the capture and the mesh once, levels them (``twin.level``) and
draws the views it is handed with one renderer, so the occlusion map is made once per
worker and the snow is the same in every view. Output folder layout (NAME: the image's
name as the capture lists it, with .png):

    clean/NAME    the photo, undistorted the way COLMAP does (a pinhole's bytes as they are)
    snowy/NAME    its snowy twin
    mask/NAME     255 where the snow's coverage >= the mask threshold, else 0
    snow/NAME.npy, thickness/NAME.npy, normal/NAME.npy   with aov: coverage, depth (world
                  units), normals in the camera's OpenCV axes, float32
    capture.json  every view's size, K and pose as drawn, the up, the rotation, the params
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Unit

#: The per-view folders, in the order a view's files are written.
FOLDERS = ("clean", "snowy", "mask")
AOV_FOLDERS = ("snow", "thickness", "normal")
REPORT = "capture.json"
#: A given mesh whose depth, seen from the capture's own cameras, strays from their depth
#: maps by more than this share of the depth (median over the pixels both have; ratio) is
#: not the capture's mesh: another frame, another scale, another scene.
MESH_DEPTH_TOLERANCE = 0.05
#: Views with depth maps a given mesh is checked against (count): the first ones listed.
MESH_CHECK_VIEWS = 3
#: A capture's unit: COLMAP's reconstruction and a transforms.json fix no scale of their own.
CAPTURE_UNIT = Unit(1.0, "a capture's reconstruction fixes no scale: metres assumed")


@dataclass(frozen=True)
class CaptureJob:
    """What a capture run makes. root: the capture (``capture.read_capture``'s path);
    images: its images folder or None; mesh: the scene's mesh file, or None to fuse one
    from the views' depth maps (TSDF); up: (3,) world up or None (``twin.choose_up``);
    params: SnowParams; out: the output folder; aov: write the float layers too;
    mask_threshold: coverage in [0, 1] that mask/ marks; voxel: the TSDF voxel, world
    units, or None; unseen: without a mesh, what shelters beyond what the views saw
    (photo/unseen.py: "solid", "rays" or "none")."""

    root: str
    images: str | None
    mesh: str | None
    up: tuple | None
    params: object
    out: str
    aov: bool = False
    mask_threshold: float = 0.5
    voxel: float | None = None
    unseen: str = "solid"


def read_scene(job: CaptureJob):
    """(capture, scene in the capture's world): the mesh file, or the fused depth maps."""
    from ..formats import load
    from dataclasses import replace

    from ..scene import Scene
    from .capture import read_capture
    from .fuse import fuse_tsdf

    capture = read_capture(job.root, images=job.images)
    if job.mesh is not None:
        scene = load(job.mesh, up="y")  # in the capture's own frame: turned with the cameras, not alone
        if not scene.unit.known:
            scene.unit = replace(scene.unit, said=CAPTURE_UNIT.said)
    else:
        if not any(v.depth_path is not None for v in capture.views):
            raise InputError(job.root, "no --mesh given, and the capture has no depth maps to fuse one from")
        fused = fuse_tsdf(capture, voxel_size=job.voxel)
        behind = _views_shelter(capture, job.unseen)
        scene = Scene([fused], source=f"{job.root} (TSDF)", unit=CAPTURE_UNIT,
                      shelter=() if behind is None else (behind,))
    return capture, scene


def _views_shelter(capture, way: str):
    """The matter behind what the capture's views saw (unseen.views_shelter), in its world."""
    from .fuse import pinhole_rgbd
    from .unseen import views_shelter

    if way == "none":
        return None
    views = []
    for v in capture.views:
        if v.depth_path is not None:
            _, depth, K = pinhole_rgbd(v, capture.depth_scale)
            views.append((depth, K, np.asarray(v.camera_to_world, dtype=np.float64)))
    return views_shelter(views, way)


def check_mesh(worker: "ViewWorker", capture) -> float | None:
    """The median share (ratio) by which the given mesh's depth, drawn from up to
    MESH_CHECK_VIEWS of the capture's views (no displacement), strays from those views'
    own depth maps; None where no view has one. InputError naming the mesh beyond
    MESH_DEPTH_TOLERANCE, before anything is written."""
    from ..renderer import Renderer
    from .fuse import pinhole_rgbd

    views = [v for v in worker.twin.views if v.depth_path is not None][:MESH_CHECK_VIEWS]
    if not views:
        return None
    params = worker.job.params.replace(displacement="off")
    shares = []
    for view in views:
        _, depth, K = pinhole_rgbd(view, capture.depth_scale)
        size = (depth.shape[1], depth.shape[0])
        if worker.renderer is None:
            worker.renderer = Renderer(size)
        worker.renderer.resize(size)
        frame = worker.renderer.render(worker.twin.scene, worker.twin.camera(view, K, size), params)
        both = frame.mask & np.isfinite(depth) & (depth > 0)
        if both.any():
            shares.append(np.abs(frame.depth[both] - depth[both]) / depth[both])
    if not shares:
        raise InputError(worker.job.mesh, f"seen from the capture's cameras it covers none of the pixels their depth "
                                          f"maps have ({len(views)} views): it is not this capture's mesh")
    residual = float(np.median(np.concatenate(shares)))
    if residual > MESH_DEPTH_TOLERANCE:
        raise InputError(worker.job.mesh, f"seen from the capture's cameras it lies {residual:.0%} of the depth "
                                          f"(median) off their own depth maps ({len(views)} views; at most "
                                          f"{MESH_DEPTH_TOLERANCE:.0%}): is it in another frame or scale?")
    return residual


def name_of(view) -> Path:
    """The output file name of a view: its name as the capture lists it, as .png."""
    return Path(view.name).with_suffix(".png")


class ViewWorker:
    """One process's share of a capture: the level scene, one renderer; ``make_many(indices)``
    draws those views and writes their files, returning one record each."""

    def __init__(self, job: CaptureJob, scene_and_capture=None):
        from .twin import level

        self.job = job
        capture, scene = scene_and_capture or read_scene(job)
        self.twin = level(capture, scene, job.up)
        self.renderer = None

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.release()
            self.renderer = None

    def make_many(self, indices) -> list:
        return [self.view(i) for i in indices]

    def view(self, index: int) -> dict:
        """Draw view ``index`` and write its files; its record (name, size, K, seconds)."""
        from ..outputs import npy_writer, write_image
        from ..renderer import Renderer
        from .composite import camera_normals, snow_mask
        from .fuse import read_view_image
        from .twin import snow_over
        from .undistort import undistort

        t0 = time.perf_counter()
        view = self.twin.views[index]
        photo, K = undistort(view, read_view_image(view))
        size = (photo.shape[1], photo.shape[0])
        t1 = time.perf_counter()
        if self.renderer is None:
            self.renderer = Renderer(size)
        elif self.renderer.size != size:
            self.renderer.resize(size)
        camera = self.twin.camera(view, K, size)
        # (black behind the twin: a splat's edges let the background through, weighed in its colour)
        frame = self.renderer.render(self.twin.scene, camera, self.job.params.replace(background=(0.0, 0.0, 0.0)))
        snowy = snow_over(frame, photo)
        mask = (snow_mask(frame, self.job.mask_threshold) * 255).astype(np.uint8)
        t2 = time.perf_counter()
        out, name = Path(self.job.out), name_of(view)
        images = {"clean": photo, "snowy": snowy, "mask": mask}
        for folder in FOLDERS:
            path = out / folder / name
            path.parent.mkdir(parents=True, exist_ok=True)
            write_image(path, images[folder])
        if self.job.aov:
            rotation = camera.camera_to_world()[:3, :3]  # snowcover world <- camera axes
            layers = {"snow": np.where(frame.mask, frame.snow, 0.0), "thickness": np.where(frame.mask, frame.thickness, 0.0),
                      "normal": camera_normals(frame, rotation.T)}
            for folder in AOV_FOLDERS:
                path = (out / folder / name).with_suffix(".npy")
                path.parent.mkdir(parents=True, exist_ok=True)
                npy_writer(layers[folder])(path)
        t3 = time.perf_counter()
        return {"index": index, "name": view.name, "size": list(size), "K": np.asarray(K).tolist(),
                "camera_to_world": camera.camera_to_world().tolist(), "model": view.model,
                "snow_share": float(np.mean(frame.snow >= self.job.mask_threshold)),
                "seconds": {"read": t1 - t0, "draw": t2 - t1, "write": t3 - t2}}


def write_report(job: CaptureJob, twin, records: list) -> Path:
    """capture.json: the views as drawn (index order), the up and rotation, the params."""
    from ..outputs import atomic_path

    doc = {"capture": str(job.root), "mesh": job.mesh or "TSDF of the depth maps", "up_in_capture": twin.up.tolist(),
           "up_from": twin.up_said,
           "rotation_capture_to_world": twin.rotation.tolist(),
           "axes": "world: y up, the capture's units; camera_to_world in OpenCV camera axes (x right, y down, z forward)",
           "params": job.params.to_dict() if hasattr(job.params, "to_dict") else repr(job.params),
           "mask_threshold": job.mask_threshold, "views": sorted(records, key=lambda r: r["index"])}
    path = Path(job.out) / REPORT
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n")
    return path
