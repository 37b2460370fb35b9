"""``snowcover drive LOG -o OUT``: a recorded drive's camera and LiDAR, snowed together."""

from __future__ import annotations

import json
import math
import time
import warnings
from pathlib import Path

from ..errors import ParamError
from . import common

#: The ring radius of a drive's snow where the params give none, metres: the soft rim under
#: a shelter's edge (rim = blocker widens it by the shelter's height × tan(fall_spread_deg)).
#: The default elsewhere, a share of the scene's extent, would grow with the drive's length.
DRIVE_RING_RADIUS_M = 0.3

HELP = "snow on a recorded drive (KITTI / SemanticKITTI layout): its sweeps and images, labelled, same layout out"


def add_arguments(p) -> None:
    from ..drive.fuse import DEFAULT_MAX_RANGE_M, DEFAULT_MAX_TRIANGLES, DEFAULT_VOXEL_M
    from ..lidar.sensors import SENSORS

    p.add_argument("log", metavar="LOG", help="the drive's sequence folder (velodyne/, image_2/, calib.txt, "
                                              "poses.txt, times.txt, and labels/ where it has them)")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="folder for the snowy drive, in the same layout, with mask_2/ and snow.json")
    p.add_argument("--snow-depth", type=float, default=None, metavar="M",
                   help="snow depth on open level ground, metres (default 0.25; with --timeline, its snowfall's)")
    p.add_argument("--sensor", default="auto", metavar="|".join(("auto",) + tuple(SENSORS)) + "|FILE.toml",
                   help="the LiDAR whose beam grid the sweeps are fused on (default auto: the built-in one whose "
                        "elevations fit the first sweep's with returns)")
    p.add_argument("--voxel", type=float, default=DEFAULT_VOXEL_M, metavar="M",
                   help=f"the fusion's voxel edge, metres (default {DEFAULT_VOXEL_M:g})")
    p.add_argument("--max-range", type=float, default=DEFAULT_MAX_RANGE_M, metavar="M",
                   help=f"returns farther than this are not fused, metres (default {DEFAULT_MAX_RANGE_M:g})")
    p.add_argument("--max-triangles", type=int, default=DEFAULT_MAX_TRIANGLES, metavar="N",
                   help=f"the fused surface is decimated to at most N triangles (default {DEFAULT_MAX_TRIANGLES:,})")
    p.add_argument("--moving", default=None, metavar="CLASSES",
                   help="SemanticKITTI classes left out of the fusion, comma separated, or 'none' (default: the "
                        "moving-* classes 252-259 and people 30-32)")
    p.add_argument("--frames", default=None, metavar="A:B",
                   help="only the frames numbered A to B - 1 (either may be left out): a long drive a part at a time")
    p.add_argument("--aov", action="store_true", help="also write snow_2/ and thickness_2/ .npy per frame")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="worker processes (or Ray actors) for the frames after the fusion (default 1)")
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="the frames on Ray: a local Ray without ADDRESS, or 'auto' / 'ray://HEAD:10001'")
    common.add(p, "seed", "params", "paper", "snow_dir", "control", "timeline", "at")


def _moving(text):
    from ..drive.fuse import MOVING_CLASSES
    from ..lidar.labels import CLASSES

    if text is None:
        return MOVING_CLASSES
    if text.strip().lower() == "none":
        return ()
    out = []
    for part in text.split(","):
        try:
            value = int(part)
        except ValueError:
            raise ParamError(f"--moving: {part.strip()!r} is not a class number (e.g. 252,254)") from None
        if value not in CLASSES:
            raise ParamError(f"--moving: {value} is not a SemanticKITTI class")
        out.append(value)
    return tuple(out)


def _check(args) -> None:
    if args.workers < 1:
        raise ParamError(f"--workers must be at least 1, not {args.workers}")
    for name, value in (("--voxel", args.voxel), ("--max-range", args.max_range)):
        if not (math.isfinite(value) and value > 0):
            raise ParamError(f"{name} must be a positive number of metres, not {value}")
    if args.max_triangles < 1000:
        raise ParamError(f"--max-triangles must be at least 1000, not {args.max_triangles}")
    if args.snow_depth is not None and not 0.0 <= args.snow_depth < 100.0:
        raise ParamError(f"--snow-depth must be in [0, 100) metres, not {args.snow_depth}")
    if args.snow_depth is not None and args.timeline:
        raise ParamError("--snow-depth and --timeline both say how deep the snow is: give one")


def run(args) -> None:
    from .. import outputs, parallel
    from ..drive.fuse import guess_sensor, overhead_warning
    from ..drive.job import DriveJob, clear_stale, done, prepare
    from ..drive.log import read_drive, select
    from ..drive.worker import DriveWorker
    from ..errors import SnowcoverWarning
    from ..lidar.sensors import sensor_named
    from ..progress import bar, plural

    _check(args)
    exclude = _moving(args.moving)
    params = common.read_params(args)
    if args.snow_depth is not None:
        params = params.replace(thickness=args.snow_depth)
    if params.ring_radius is None:  # a share of the map's extent is a share of the drive's length
        params = params.replace(ring_radius=DRIVE_RING_RADIUS_M)
    if args.control:
        from ..formats import load_control

        load_control(args.control)
    if args.timeline:
        from ..snowfall.timeline import Timeline

        timeline = Timeline.read(args.timeline)
        timeline.check(_fused_placeholder(args.log))  # a drive's scene is one mesh, "fused"
        if args.at is not None and not 0.0 <= args.at <= timeline.duration_h:
            raise ParamError(f"--at {args.at:g} is outside the timeline's [0, {timeline.duration_h:g}] hours")
    elif args.at is not None:
        raise ParamError("--at needs --timeline T.toml")
    drive = select(read_drive(args.log), args.frames)  # every bad file is found here, before anything is written
    if args.sensor == "auto":
        sensor, said = guess_sensor(drive)
    else:
        sensor, said = sensor_named(args.sensor), "--sensor"
    outputs.check_folder(args.output)
    sensor_key = args.sensor if args.sensor != "auto" else next(k for k, v in _sensors().items() if v is sensor)
    job = DriveJob(str(Path(args.log)), str(args.output), sensor_key, params, args.voxel, args.max_range,
                   args.max_triangles, exclude, args.timeline, args.at, args.control, args.aov, frames=args.frames)
    from ..engine import Engine

    with Engine():  # no GL on this machine is one line now, not after the fusion has written its state
        pass
    warning = overhead_warning(drive, sensor)
    if warning:
        warnings.warn(warning, SnowcoverWarning, stacklevel=2)
    t0 = time.perf_counter()
    steps = bar(len(drive), "fusion", "sweep")
    try:
        report = prepare(job, drive, sensor, progress=steps.update)
    finally:
        steps.close()
    clear_stale(job)
    _copy_files(drive, Path(args.output))
    coarse = sky_warning(job, params)
    if coarse:
        warnings.warn(coarse, SnowcoverWarning, stacklevel=2)
    t1 = time.perf_counter()
    todo = [i for i, f in enumerate(drive.frames) if not done(job, f.index)]
    joined = parallel.join_ray(None if args.ray == "local" else args.ray) if args.ray is not None and todo else False
    steps = bar(len(todo), "frames", "frame")
    try:
        if todo and args.workers == 1 and args.ray is None:
            worker = DriveWorker(job)
            try:
                for i in todo:
                    worker.frame(i)
                    steps.update()
            finally:
                worker.close()
        elif todo:
            for _ in parallel.execute(DriveWorker, (job,), todo, args.workers, args.ray is not None, "frame"):
                steps.update()
    finally:
        steps.close()
        if joined:
            import ray

            ray.shutdown()
    t2 = time.perf_counter()
    doc = write_summary(job, drive, sensor, said, report)
    snow = sum(r["snow_returns"] for r in doc["frames"])
    fused = "read back (resumed)" if report.get("resumed") else f"{t1 - t0:.2f} s"
    print(f"wrote {args.output}: {plural(len(drive), 'frame')} ({len(todo)} made, {len(drive) - len(todo)} kept), "
          f"{plural(int(drive.points.sum()), 'return')} of which {snow:,} on snow; the fused surface "
          f"{report['triangles']:,} triangles ({fused}), the frames {t2 - t1:.2f} s; {common.in_all():.2f} s in all")
    print(f"sensor: {sensor.name}, from {said}; snow depth {doc['snow_depth']}")


def _fused_placeholder(log):
    """A scene of one triangle named as the fused surface will be, to check a timeline against."""
    from ..scene import Mesh, Scene

    return Scene([Mesh([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], [[0, 1, 2]], name="fused")],
                 source=f"{log} (its fused surface)")


def _sensors():
    from ..lidar.sensors import SENSORS

    return SENSORS


def _copy_files(drive, out: Path) -> None:
    """calib.txt, poses.txt, times.txt into ``out`` as they are, or with the lines of the frames
    --frames kept (each file whole or not there)."""
    import shutil

    from ..outputs import atomic_path

    for name, path in drive.files.items():
        with atomic_path(out / name) as tmp:
            if drive.kept is None or name == "calib.txt":
                shutil.copyfile(path, tmp)
            else:
                lines = [line for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
                tmp.write_text("".join(lines[i] + "\n" for i in drive.kept))


#: A sky map texel wider than this, metres, loses shelters a few texels wide (a carport's
#: posts, a narrow canopy): the drive is then better snowed a part at a time.
SKY_TEXEL_WARN_M = 0.1


def sky_warning(job, params) -> str | None:
    """A line where the fused surface is so long that its sky map's texels exceed SKY_TEXEL_WARN_M."""
    import numpy as np

    from ..drive.job import load_surface

    p = np.asarray(load_surface(job).positions, np.float64)
    extent = float(np.max(p.max(axis=0) - p.min(axis=0)))
    texel = extent / params.map_size
    if texel <= SKY_TEXEL_WARN_M:
        return None
    return (f"the drive's fused surface spans {extent:.0f} m, so its sky map has {texel:.2f} m texels "
            f"(map_size {params.map_size}): shelters a few texels wide are lost; snow it a part at a time "
            "(--frames A:B) or raise map_size (--params)")


def write_summary(job, drive, sensor, said: str, report: dict) -> dict:
    """snow.json: the snow's depth and seed, the sensor, the fused surface, every frame's counts."""
    from ..drive.job import frame_record_path
    from ..outputs import atomic_path
    from ..snow.derive import DEFAULT_SNOW_DEPTH_M

    frames = []
    for f in drive.frames:
        path = frame_record_path(job, f.index)
        if path.is_file():
            frames.append(json.loads(path.read_text(encoding="utf-8")))
    depth = ("the timeline's snowfall" + (f" at {job.at:g} h" if job.at is not None else " at its end")
             if job.timeline else f"{job.params.thickness if job.params.thickness is not None else DEFAULT_SNOW_DEPTH_M:g} m")
    doc = {"log": str(drive.root), "layout": drive.layout, "snow_depth": depth, "seed": job.params.seed,
           "sensor": {"name": sensor.name, "from": said}, "up_in_log": [float(v) for v in drive.up],
           "fused_surface": {k: v for k, v in report.items() if k != "resumed"}, "mask_threshold": job.mask_threshold,
           "params": job.params.to_dict(), "frames": frames}
    if frames:  # the snow surface (refined where the snow changes), as the frames were made on it
        doc["fused_surface"]["snow_surface_triangles"] = frames[0].get("surface_triangles")
    with atomic_path(Path(job.out) / "snow.json") as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n")
    return doc
