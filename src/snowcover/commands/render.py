"""``snowcover render SCENE``: one image of a scene with snow (``demo`` shares it)."""

from __future__ import annotations

import time
from pathlib import Path

from ..errors import ParamError
from . import common

HELP = "render a scene file with snow"
#: Name of the image ``render`` writes without -o: the scene's name with this suffix, in
#: the current folder.
DEFAULT_RENDER_SUFFIX = "-snow.png"
DEFAULT_SIZE = "960x640"


def add_image_options(p) -> None:
    """What render and demo share: the image, its camera, the snow, the intermediates."""
    p.add_argument("-o", "--output", default=None,
                   help="image to write (.png, .jpg, .tif, .webp, .bmp; default: the scene's name "
                        f"+ {DEFAULT_RENDER_SUFFIX} in the current folder, demo.png for demo)")
    common.add_size(p, DEFAULT_SIZE, "image size in pixels")
    common.add(p, *common.ORBIT, *common.SNOW)
    p.add_argument("--aov", metavar="DIR", help="also write snow, exposure, inclination, position, "
                                               "normal, depth and thickness (.npy), color.png and "
                                               "previews into DIR")


def add_arguments(p) -> None:
    common.add_scene(p)
    common.add(p, "up", "unit")
    add_image_options(p)


def run(args) -> None:
    from .. import outputs

    if args.output is None:  # render: named after the scene, in the current folder
        args.output = Path(args.scene).stem + DEFAULT_RENDER_SUFFIX
    out = None

    def preflight():
        nonlocal out
        out = outputs.check_output(args.output, outputs.IMAGE_EXTENSIONS)
        if args.aov:
            if Path(args.aov).resolve() == out.resolve():
                raise ParamError(f"--aov {args.aov} and -o {args.output} must be different paths")
            outputs.check_folder(args.aov)

    job = common.build(args, preflight)
    camera = job.camera()
    from ..renderer import Renderer

    t0 = time.perf_counter()
    renderer = Renderer(job.size)
    instant = job.instant(renderer.engine)  # the snowfall's steps, timed apart from the drawing
    if args.aov:  # every intermediate read back as float32 arrays
        frame = renderer.render(job.scene, camera, job.params, control=job.control, instant=instant)
        image = frame.image()
    else:  # the picture alone: an 8-bit target, a fraction of the memory and time
        image = renderer.image(job.scene, camera, job.params, control=job.control, instant=instant)
    elapsed = time.perf_counter() - t0 - job.simulated_s
    if args.aov:
        outputs.write_aovs(args.aov, frame)
    outputs.write_image(out, image)
    w, h = job.size
    aov = f" and the intermediates into {args.aov}" if args.aov else ""
    print(f"wrote {out}{aov} ({w}x{h}, {job.scene.counted}; {job.simulated()}"
          f"{elapsed:.2f} s to draw on {renderer.info['renderer']}, {common.in_all():.2f} s in all)")
    notes = job.notes(renderer.engine)
    print("\n".join(notes))
