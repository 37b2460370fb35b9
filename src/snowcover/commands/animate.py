"""``snowcover animate [SCENE] -o OUT``: a snowfall (or a turntable) as a video or frames."""

from __future__ import annotations

import sys

from ..errors import ParamError
from . import common

HELP = ("render a snowfall (--timeline) or a turntable (--turntable, and the default without "
        "--timeline) to .mp4, .gif or a folder of PNGs")
#: Said on stderr when neither --timeline nor --turntable is given, before the first frame.
TURNTABLE_NOTE = ("snowcover: animate: neither --timeline nor --turntable given: making a turntable "
                  "of the snow as it lies (--timeline T.toml for a snowfall)")


def add_arguments(p) -> None:
    common.add_scene(p, optional=True, demo=True)
    p.add_argument("-o", "--output", required=True, help="out.mp4, out.gif, or a folder name for PNG frames")
    common.add(p, "up", "unit")
    common.add_size(p, "640x480", "frame size")
    p.add_argument("--frames", type=int, default=48, metavar="N", help="frames in all (default 48)")
    p.add_argument("--fps", type=int, default=12, help="frames a second of the video (default 12)")
    p.add_argument("--turntable", action="store_true",
                   help="spin the camera once round the scene over the frames (without --timeline: "
                        "a static snowy scene, which is also what animate makes with neither option)")
    common.add(p, *common.ORBIT, azimuth="camera azimuth (default 35; a turntable starts there)")
    p.add_argument("--aov", metavar="DIR", help="also write every frame's intermediates into DIR/frame_NNNNN")
    # the whole timeline is run: no --at
    common.add(p, *(name for name in common.SNOW if name != "at"))


def run(args) -> None:
    from .. import outputs, video
    from ..progress import plural

    def preflight():
        for flag, value, most in (("--frames", args.frames, video.MAX_FRAMES), ("--fps", args.fps, video.MAX_FPS)):
            if not 1 <= value <= most:
                raise ParamError(f"{flag} must be in [1, {most:,}], not {value}")
        if video.output_kind(args.output) == "frames":
            outputs.check_folder(args.output)
        else:
            outputs.check_output(args.output, {".mp4", ".gif"})
        if args.aov:
            outputs.check_folder(args.aov)

    job = common.build(args, preflight)
    job.camera(timeline=False)  # a bad camera is refused before any frame
    if job.timeline is None and not args.turntable:
        print(TURNTABLE_NOTE, file=sys.stderr)
    from ..renderer import Renderer

    renderer = Renderer(job.size)
    done = video.animate(job.scene, args.output, renderer, job.params, job.timeline, frames=args.frames,
                         fps=args.fps, turntable=args.turntable, orbit=job.orbit, aov=args.aov, control=job.control)
    timeline = job.timeline
    w, h = job.size
    if timeline:
        what = f"{timeline.duration_h:g} h of snow in {plural(done['steps'], 'step')}"
        what += ", the camera turning once round" if args.turntable else ""
    else:
        what = "a turntable of the snow as it lies"
    aov = f" and each frame's intermediates into {args.aov}/frame_NNNNN" if args.aov else ""
    print(f"wrote {args.output}{aov} ({plural(done['frames'], 'frame')} of {w}x{h} at {args.fps} fps, {what}; "
          f"{done['seconds']:.2f} s to make them ({done['fps_rendered']:.1f} frames/s"
          f"{', the snowfall included' if timeline else ''}) on {renderer.info['renderer']}, "
          f"{common.in_all():.2f} s in all)")
    print(job.depth_line())
