"""``snowcover view [SCENE]``: the interactive viewer (the demo scene without SCENE)."""

from __future__ import annotations

from ..errors import ParamError
from . import common

HELP = "open the interactive viewer (the demo scene without SCENE)"


def add_arguments(p) -> None:
    common.add_scene(p, optional=True)
    common.add(p, "up", "unit")
    common.add_size(p, "1280x800", "window size")
    common.add(p, *common.ORBIT, azimuth="start azimuth (default 35)")
    p.add_argument("--frames", type=int, default=None, metavar="N", help="render N frames, then exit")
    p.add_argument("--screenshot", metavar="FILE.png", help="with --frames: save the last frame")
    p.add_argument("--no-ui", action="store_true", help="hide the parameter panel")
    p.add_argument("--panel", choices=("auto", "open", "collapsed"), default="auto",
                   help="how the panel starts: open, collapsed to its title bar, or auto (collapsed where "
                        "it would take more than 40%% of the window's width); C collapses and opens it")
    p.add_argument("--headless", action="store_true",
                   help="with --frames: draw offscreen through EGL, no window (the default when "
                        "there is no display)")
    common.add(p, *common.SNOW)


def run(args) -> None:
    from .. import outputs

    def preflight():
        if args.screenshot:
            outputs.check_output(args.screenshot, outputs.IMAGE_EXTENSIONS)
            if args.frames is None:
                raise ParamError("--screenshot needs --frames N (press S in the window for screenshots)")
        if args.frames is not None and args.frames < 1:
            raise ParamError(f"--frames must be at least 1, not {args.frames}")
        if args.headless and args.frames is None:
            raise ParamError("--headless needs --frames N (a headless viewer draws a given number of frames)")

    job = common.build(args, preflight)
    job.camera(timeline=False)  # refuse a bad camera before the window
    from ..viewer.app import view  # the window toolkit loads only now

    shown = view(job.scene, job.params, job.size, job.control, frames=args.frames, screenshot=args.screenshot,
                 ui=not args.no_ui, headless=True if args.headless else None, timeline=job.timeline, at=job.at,
                 panel=args.panel, **job.orbit)
    where = f"{'offscreen' if shown['headless'] else 'in a window'} on {shown['renderer']}"
    times = f"{shown['frame_ms']:.1f} ms the last frame, {common.in_all():.2f} s in all"
    if not args.screenshot:  # nothing written: what was drawn, and the two times
        from ..progress import plural

        print(f"drew {plural(shown['frames'], 'frame')} {where}; {times}")
    else:
        w, h = shown["size"]
        print(f"wrote {args.screenshot} ({w}x{h}, frame {shown['frames']} of {args.frames}, "
              f"{'with' if not args.no_ui else 'without'} the panel, {where}; {times})")
    print(job.depth_line() + " at the start (the panel's slider changes it)")
