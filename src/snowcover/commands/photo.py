"""``snowcover photo IMAGE --depth DEPTH``: geometry-true snow on an RGB-D photograph."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..errors import ParamError
from . import common

HELP = "put snow on a photograph with its depth map (RGB-D, or stereo disparity)"
#: Name of the image written without -o: the photo's name with this suffix, in the
#: current folder, as render does.
DEFAULT_PHOTO_SUFFIX = "-snow.png"


def up_value(text: str):
    """'auto' or 'X,Y,Z' in the camera's OpenCV axes."""
    return "auto" if text.strip().lower() == "auto" else common.vector(text)


def stride_value(text: str):
    """'auto' or a whole number."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number or auto, not {text!r}") from None


def labels(text: str) -> tuple[int, ...]:
    """'10,11' -> (10, 11)."""
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected whole numbers A,B,..., not {text!r}") from None


def add_arguments(p) -> None:
    p.add_argument("image", help="the photograph (PNG, JPEG, TIFF, HEIC, ... 8-bit colour); a phone's portrait photo "
                                 "(HEIC with a depth image, a Dynamic Depth or GDepth JPEG) brings its own depth")
    p.add_argument("--depth", metavar="DEPTH",
                   help="its depth map, z along the optical axis: .npy (metres), 16-bit PNG (millimetres), "
                        "OpenEXR, TIFF or PFM; 0, NaN and inf mean no data. With --disparity: a disparity map. "
                        "Leave it out for a photo that carries its own (its intrinsics then come from the file)")
    k = p.add_mutually_exclusive_group()
    k.add_argument("--intrinsics", metavar="K.json", help='pinhole intrinsics: {"fx", "fy", "cx", "cy"} or {"K": 3×3}, pixels')
    k.add_argument("--fov", type=float, metavar="DEG", help="vertical field of view instead, principal point at the centre")
    p.add_argument("--up", type=up_value, default="auto", metavar="X,Y,Z|auto",
                   help="up in the camera's axes (OpenCV: x right, y down, z forward; a level camera: 0,-1,0), "
                        "or auto: the normal of the ground plane found by RANSAC (default auto)")
    p.add_argument("--exclude", metavar="MASK", help="image of pixels that get no snow and block no sky "
                                                     "(non-zero = excluded; a label map with --exclude-labels)")
    p.add_argument("--exclude-labels", type=labels, metavar="A,B", help="--exclude is a label map: exclude these labels")
    p.add_argument("--depth-scale", type=float, metavar="M", help="metres per unit of the depth file "
                                                                  "(default: 0.001 for integer files, 1 for float)")
    p.add_argument("--disparity", action="store_true", help="--depth is a disparity map: Z = F·B / (d + D)")
    p.add_argument("--focal", type=float, metavar="PX", help="with --disparity: F, the focal length, pixels")
    p.add_argument("--baseline", type=float, metavar="M", help="with --disparity: B, the stereo baseline, metres")
    p.add_argument("--doffs", type=float, default=0.0, metavar="PX",
                   help="with --disparity: D, the principal points' x difference, pixels (Middlebury; default 0)")
    p.add_argument("--stride", type=stride_value, default="auto", metavar="N|auto",
                   help="back-project every N-th row and column (1: every pixel; auto, the default: the smallest "
                        "that keeps the mesh under 120k vertices, 3 for 1280x720); the outputs stay one value per pixel")
    p.add_argument("--max-depth", type=float, metavar="M", help="depths beyond M metres count as no data")
    p.add_argument("--unseen", choices=("solid", "rays", "none"), default="solid",
                   help="what shelters the photo beyond what it shows: solid (the default: every seen point "
                        "the front of matter reaching back as far again, against its normal, carved by what the "
                        "photo sees to be empty), rays (the same along the view rays) or none (the surface alone)")
    p.add_argument("--depth-model", choices=("surface", "grid"), default="surface",
                   help="surface (the default: the mesh is cut only where the depth's step is not what its "
                        "slope predicts, normals over the pixels the depth's precision calls for) or grid "
                        "(cut at a 5%% step, normals of the grid's own cells: the way before)")
    p.add_argument("-o", "--output", default=None,
                   help=f"snowy photo to write (default: the photo's name + {DEFAULT_PHOTO_SUFFIX} in the current folder)")
    p.add_argument("--aov", metavar="DIR", help="also write snow.npy, thickness.npy, mask.png, normal.npy and "
                                               "camera.json, one value per photo pixel, into DIR")
    common.add(p, "seed", "params", "paper", "snow_dir", "control", "timeline", "at")


def source(args):
    """The photo's files and options -> photo.source.PhotoSource (values checked)."""
    from ..photo.source import Disparity, PhotoSource

    if args.disparity:
        missing = [f"--{n}" for n in ("focal", "baseline") if getattr(args, n) is None]
        if missing:
            raise ParamError(f"--disparity needs {' and '.join(missing)}")
    elif args.focal is not None or args.baseline is not None:
        raise ParamError("--focal and --baseline go with --disparity")
    if args.depth is None and args.disparity:
        raise ParamError("--disparity needs --depth DISPARITY")
    if args.depth is not None and args.intrinsics is None and args.fov is None:
        raise ParamError("with --depth, give the intrinsics: --intrinsics K.json or --fov DEG")
    if args.exclude_labels and not args.exclude:
        raise ParamError("--exclude-labels needs --exclude LABELS.png")
    if args.stride != "auto" and args.stride < 1:
        raise ParamError(f"--stride must be a whole number >= 1 or auto, not {args.stride}")
    return PhotoSource(args.image, args.depth, intrinsics=args.intrinsics, fov=args.fov, up=args.up,
                       depth_scale=args.depth_scale,
                       disparity=Disparity(args.focal, args.baseline, args.doffs) if args.disparity else None,
                       exclude=args.exclude, exclude_labels=tuple(args.exclude_labels or ()), stride=args.stride,
                       max_depth=args.max_depth, unseen=args.unseen, depth_model=args.depth_model)


def run(args) -> None:
    from .. import outputs
    from ..photo.composite import aov_writers, snowy_photo
    from ..photo.source import draw, photo_params
    from ..progress import plural

    out = outputs.check_output(args.output or Path(args.image).stem + DEFAULT_PHOTO_SUFFIX,
                               outputs.IMAGE_EXTENSIONS)
    if args.aov:
        if Path(args.aov).resolve() == out.resolve():
            raise ParamError(f"--aov {args.aov} and -o {out} must be different paths")
        outputs.check_folder(args.aov)
    asked = common.read_params(args)
    params = photo_params(asked)  # 5 cm unless given
    control = None
    if args.control:
        from ..formats import load_control

        control = load_control(args.control)
    loaded_at = time.perf_counter()
    shot = source(args).read(params.seed)
    timeline, at = common.read_timeline(args, shot.scene)
    job = common.Job(shot.scene, params, control, timeline, at, {}, shot.size, loaded_at)
    for note in shot.notes:
        print(note)
    if shot.up_found is not None:
        share, angle = shot.up_found
        if shot.up_rejected is None:
            print(f"up found: {angle:.1f}° from a level camera's, the ground plane holding {share:.0%} "
                  f"of the points below the horizon (camera axes {','.join(f'{v:.3f}' for v in shot.up)})")
        else:
            print(f"up: a level camera's (0,-1,0); --up auto's plane was not the ground: {shot.up_rejected}")

    from ..renderer import Renderer

    t0 = time.perf_counter()
    renderer = Renderer(shot.size)
    instant = job.instant(renderer.engine)
    t1 = time.perf_counter()
    renderer.engine.surface_inputs(shot.scene, params, control, None if instant is None else instant.pose)
    renderer.ctx.finish()
    t2 = time.perf_counter()
    frame = draw(renderer, shot, params, control=control, instant=instant)
    snowy = snowy_photo(frame, shot.image)
    t3 = time.perf_counter()
    if args.aov:
        outputs.write_files(args.aov, aov_writers(frame, shot))
    outputs.write_image(out, snowy, png_level=outputs.FAST_PNG_LEVEL)
    t4 = time.perf_counter()
    w, h = shot.size
    split = (f"{shot.seconds['backproject'] + shot.seconds.get('up', 0.0):.2f} s to back-project, "
             f"{t1 - t0 - job.simulated_s + t2 - t1:.2f} s for the sky map, {t3 - t2:.2f} s to draw, "
             f"{t4 - t3:.2f} s to write")
    aov = f" and its snow, thickness, mask and normals into {args.aov}" if args.aov else ""
    print(f"wrote {out}{aov} ({w}x{h}, {plural(shot.scene.triangle_count, 'triangle')}; {job.simulated()}"
          f"{split} on {renderer.info['renderer']}; {common.in_all():.2f} s in all)")
    from ..photo.shot import PHOTO_SNOW_DEPTH_M
    from ..snow.derive import depth_line

    print(job.depth_line() if timeline is not None else
          depth_line(shot.scene, asked, PHOTO_SNOW_DEPTH_M, "a photo's default, a light fall"))
