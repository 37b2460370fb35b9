"""``snowcover animate [SCENE] -o OUT``: a snowfall (or a turntable) as a video or frames."""

from __future__ import annotations

from . import common

HELP = "render a snowfall (or a turntable) to .mp4, .gif or a folder of PNGs"


def add_arguments(p) -> None:
    common.add_scene(p, optional=True, demo=True)
    p.add_argument("-o", "--output", required=True, help="out.mp4, out.gif, or a folder name for PNG frames")
    common.add(p, "up")
    common.add_size(p, "640x480", "frame size")
    p.add_argument("--frames", type=int, default=48, metavar="N", help="frames in all (default 48)")
    p.add_argument("--fps", type=int, default=12, help="frames a second of the video (default 12)")
    p.add_argument("--turntable", action="store_true",
                   help="spin the camera once round the scene over the frames (without --timeline: "
                        "a static snowy scene)")
    common.add(p, *common.ORBIT, azimuth="camera azimuth (default 35; a turntable starts there)")
    p.add_argument("--aov", metavar="DIR", help="also write every frame's intermediates into DIR/frame_NNNNN")
    # the whole timeline is run: no --at
    common.add(p, *(name for name in common.SNOW if name != "at"))


def run(args) -> None:
    from .. import outputs, video
    from ..progress import plural

    def preflight():
        if video.output_kind(args.output) == "frames":
            outputs.check_folder(args.output)
        else:
            outputs.check_output(args.output, {".mp4", ".gif"})
        if args.aov:
            outputs.check_folder(args.aov)

    job = common.build(args, preflight)
    job.camera(timeline=False)  # a bad camera is refused before any frame
    from ..renderer import Renderer

    renderer = Renderer(job.size)
    done = video.animate(job.scene, args.output, renderer, job.params, job.timeline, frames=args.frames,
                         fps=args.fps, turntable=args.turntable, orbit=job.orbit, aov=args.aov, control=job.control)
    timeline = job.timeline
    w, h = job.size
    what = f"{timeline.duration_h:g} h of snow in {done['steps']} steps" if timeline else "a turntable"
    print(f"wrote {args.output} ({plural(done['frames'], 'frame')} of {w}x{h} at {args.fps} fps, {what}; "
          f"{done['fps_rendered']:.1f} frames/s made on {renderer.info['renderer']}, {common.in_all():.1f} s in all)")
