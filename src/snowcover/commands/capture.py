"""``snowcover capture DIR --mesh MESH -o OUT``: every photo of a multi-view capture, snowy."""

from __future__ import annotations

import time
from pathlib import Path

from ..errors import ParamError
from . import common

HELP = "put the same snow on every photo of a capture (COLMAP, transforms.json) with its mesh"


def add_arguments(p) -> None:
    p.add_argument("capture", metavar="DIR", help="a COLMAP project (sparse/0 or a model folder, binary or text) "
                                                  "or a folder with a nerfstudio / instant-ngp transforms.json")
    p.add_argument("--mesh", metavar="MESH", help="the scene's mesh from the capture's own pipeline, in its frame "
                                                  "(OBJ, PLY, GLB, ...); without it, one is fused from the views' "
                                                  "depth maps (open3d TSDF)")
    p.add_argument("--images", metavar="DIR", help="the photos' folder (default: images/ beside the model)")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="folder for clean/, snowy/, mask/ and capture.json")
    p.add_argument("--up", type=common.vector, default=None, metavar="X,Y,Z",
                   help="up in the capture's world (default, in this order: the file's own \"up\"; the "
                        "direction the cameras' right axes are level about, where they face several ways; "
                        "transforms.json's convention, +z; the cameras' mean up axis)")
    p.add_argument("--unseen", choices=("solid", "rays", "none"), default="solid",
                   help="without --mesh: what shelters beyond what the views saw (solid, the default: the matter "
                        "behind each view's surface, carved by every view's free space; rays; none: the fused "
                        "surface alone)")
    p.add_argument("--aov", action="store_true", help="also write snow/, thickness/ and normal/ .npy per view")
    p.add_argument("--voxel", type=float, metavar="SIZE", help="TSDF voxel edge, world units (default: from the depths)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="worker processes (or Ray actors), each with its own GL context (default 1)")
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="draw the views on Ray: a local Ray without ADDRESS, or 'auto' / 'ray://HEAD:10001'")
    common.add(p, "seed", "params", "paper", "snow_dir")


def run(args) -> None:
    from .. import outputs, parallel
    from ..photo.views import CaptureJob, ViewWorker, check_mesh, read_scene, write_report
    from ..progress import bar, plural

    if args.workers < 1:
        raise ParamError(f"--workers must be at least 1, not {args.workers}")
    if args.voxel is not None and not args.voxel > 0:
        raise ParamError(f"--voxel must be > 0 world units, not {args.voxel}")
    outputs.check_folder(args.output)
    params = common.read_params(args)
    job = CaptureJob(str(args.capture), args.images, args.mesh, args.up, params, str(args.output), args.aov,
                     voxel=args.voxel, unseen=args.unseen)
    t0 = time.perf_counter()
    capture, scene = read_scene(job)  # every bad input is found here, before anything is written
    here = ViewWorker(job, (capture, scene))  # levels and checks the poses against the mesh
    if job.mesh is not None:
        check_mesh(here, capture)  # and the mesh against the capture's own depth maps
    t1 = time.perf_counter()
    todo = list(range(len(capture.views)))
    joined = parallel.join_ray(None if args.ray == "local" else args.ray) if args.ray is not None else False
    records = []
    steps = bar(len(todo), "views", "view")
    try:
        if args.workers == 1 and args.ray is None:  # this process: the scene read once already
            try:
                for i in todo:
                    records.append(here.view(i))
                    steps.update()
            finally:
                here.close()
        else:
            for record in parallel.execute(ViewWorker, (job,), todo, args.workers, args.ray is not None, "view"):
                records.append(record)
                steps.update()
    finally:
        steps.close()
        if joined:
            import ray

            ray.shutdown()
    write_report(job, here.twin, records)
    elapsed = time.perf_counter() - t1
    later = sorted(r["seconds"]["read"] + r["seconds"]["draw"] + r["seconds"]["write"] for r in records[1:])
    typical = f"; a view after the first {later[len(later) // 2]:.2f} s (median)" if later else ""
    print(f"wrote {Path(args.output)}: {plural(len(records), 'view')} of {scene.counted} "
          f"(clean/, snowy/, mask/{', snow/, thickness/, normal/' if args.aov else ''}); {t1 - t0:.2f} s to read, "
          f"{elapsed:.2f} s to draw and write{typical}; {common.in_all():.2f} s in all")
    from ..snow.derive import depth_line

    print(depth_line(scene, params))
    u = here.twin.up
    print(f"up in the capture's world: {u[0]:.3f},{u[1]:.3f},{u[2]:.3f}, from {here.twin.up_said}")
