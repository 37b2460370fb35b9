"""``snowcover lidar SCENE -o SWEEP --origin X,Y,Z``: a simulated LiDAR sweep of the snowy scene."""

from __future__ import annotations

import time
import warnings

from . import common

HELP = "a simulated LiDAR sweep of the snowy scene, labelled (.npz, .bin + .label, .ply, .las)"


def add_arguments(p) -> None:
    from ..lidar.sensors import SENSORS

    common.add_scene(p)
    p.add_argument("-o", "--output", required=True, metavar="SWEEP",
                   help="the sweep to write: .npz (world), .bin + .label beside it (KITTI / SemanticKITTI, "
                        "sensor frame), .ply or .las (world)")
    p.add_argument("--origin", required=True, type=common.vector, metavar="X,Y,Z",
                   help="where the sensor stands, world units, y up (a value that starts with a minus "
                        "sign: --origin=-3,1.8,0)")
    p.add_argument("--yaw", type=float, default=0.0, metavar="DEG",
                   help="the sensor's heading, degrees about +y, counter-clockwise seen from above "
                        "(0: its x axis forward along world +x; 90: along world -z)")
    p.add_argument("--sensor", default="vlp16", metavar="|".join(SENSORS) + "|FILE.toml",
                   help="a built-in sensor or a TOML file describing one (default vlp16)")
    p.add_argument("--labels", metavar="FILE.toml",
                   help="SemanticKITTI classes of the meshes (default = CLASS, [mesh] NAME = CLASS); "
                        "without it every surface is 0 unlabeled")
    p.add_argument("--no-snow", action="store_true",
                   help="the bare twin from the same pose: cast at the undisplaced meshes, every label "
                        "the surface's")
    common.add(p, "up", "unit", *common.SNOW, seed="seed of the snow's noise and of the range noise (default 0)")


def run(args) -> None:
    from ..errors import SnowcoverWarning
    from ..lidar import (Target, inside, read_labels, sensor_named, sensor_pose, sweep, write_sweep)
    from ..lidar.write import check_sweep_output
    from ..progress import plural

    out = sensor = pose = None

    def preflight():  # the cheap mistakes first, before the scene loads
        nonlocal out, sensor, pose
        out = check_sweep_output(args.output)
        pose = sensor_pose(args.origin, args.yaw)
        sensor = sensor_named(args.sensor)

    job = common.build(args, preflight)
    from ..errors import ParamError
    from ..splat.gaussians import is_splat_scene

    if is_splat_scene(job.scene):
        raise ParamError(f"{job.scene.source} is a splat: the LiDAR's rays meet triangles (a mesh of the scene, or "
                         "`snowcover drive` for recorded sweeps)")
    labels = read_labels(args.labels, [m.name for m in job.scene.meshes]) if args.labels else None
    if args.no_snow:
        transforms = job.timeline.transforms(job.scene, job.at) if job.timeline is not None else None
        target = Target.bare(job.scene, transforms, labels)
        notes = []
    else:
        from ..engine import Engine
        from ..export import snowy_meshes

        with Engine() as engine:  # no picture: the maps and the per-vertex snow alone
            instant = job.instant(engine)
            meshes = snowy_meshes(engine, job.scene, job.params, control=job.control, instant=instant)
            notes = job.notes(engine)
        target = Target(meshes, labels)
    ready = time.perf_counter() - job.simulated_s
    s = sweep(target, sensor, pose, seed=job.params.seed)
    enclosing = inside(s)
    if enclosing is not None:
        warnings.warn(f"--origin {','.join(f'{v:g}' for v in args.origin)} seems to be inside mesh {enclosing!r}: "
                      f"{s.back_face.mean():.0%} of the returns met the back of their faces", SnowcoverWarning,
                      stacklevel=2)
    written = write_sweep(s, out)
    what = "the bare scene" if args.no_snow else "the snowy scene"
    print(f"wrote {' and '.join(str(p) for p in written)} ({sensor.name} over {what}: {plural(s.rays, 'ray')}, "
          f"{plural(len(s), 'return')}; the cast {s.cast_s * 1e3:.1f} ms, {s.rays_per_s / 1e6:.1f} M rays/s on "
          f"Embree; {job.simulated()}{ready - job.loaded_at:.2f} s to load and make the surface, "
          f"{common.in_all():.2f} s in all)")
    print("\n".join([label_map(s, target, out.suffix.lower() == ".las"), *notes]))


def label_map(s, target, las: bool = False) -> str:
    """'labels: 111 accumulated-snow (WADS) 1,234 points; 0 unlabeled (SemanticKITTI) 567
    points' over every label the sweep can carry; with ``las`` the ASPRS classes too."""
    import numpy as np

    from ..lidar.labels import ACCUMULATED_SNOW, ASPRS_NAMES, asprs_class, class_name

    possible = [ACCUMULATED_SNOW] + sorted(set(int(v) for v in target.surface_label) - {ACCUMULATED_SNOW})
    counts = {int(k): int(c) for k, c in zip(*np.unique(s.label, return_counts=True))}
    text = "labels: " + "; ".join(f"{class_name(k)} {counts.get(k, 0):,} points" for k in possible)
    if las:
        classes = asprs_class(np.array(possible))
        text += "\nLAS classes: " + "; ".join(f"{k} -> {c} {ASPRS_NAMES.get(int(c), '')}"
                                               for k, c in zip(possible, classes))
    return text
