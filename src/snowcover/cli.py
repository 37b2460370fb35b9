"""The command line: ``snowcover render | demo | export | view | bench``.

Every failure a user can cause (a SnowcoverError) is one line on stderr and exit
status 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .errors import InputError, ParamError, SnowcoverError
from .params import SnowParams
from .progress import plural
from .scene import Scene

def _process_age() -> float:
    """Seconds since this process started (Python's own start-up and imports included),
    from Linux's /proc; elsewhere 0 (then the clock starts when the command line loads)."""
    import os

    try:
        with open("/proc/self/stat", "rb") as f:
            start_ticks = int(f.read().rsplit(b")", 1)[1].split()[19])  # field 22: starttime
        with open("/proc/uptime", "rb") as f:
            uptime = float(f.read().split()[0])
        return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return 0.0


#: When this command started, for the "in all" time a command reports: the start of the
#: process for the first command of a process, the call of main() for any later one.
_started = [time.perf_counter() - _process_age(), False]


def _in_all() -> float:
    """Seconds since this command started."""
    return time.perf_counter() - _started[0]

#: Exit status for bad input, bad parameters, no GL, unwritable output.
EXIT_USER_ERROR = 2
#: Exit statuses when stopped by Ctrl-C (SIGINT) or SIGTERM: 128 + the signal's number.
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143
#: Options whose value may begin with a minus sign (a wind towards -x: --snow-dir -1,-1,0),
#: which argparse would otherwise take for an option.
SIGNED_VALUE_OPTIONS = ("--snow-dir", "--size", "--sizes")


class Terminated(BaseException):
    """SIGTERM arrived: unwinds like Ctrl-C, so temporary outputs are removed."""


def _join_signed_values(argv: list[str]) -> list[str]:
    """``--snow-dir -1,-1,0`` -> ``--snow-dir=-1,-1,0`` (argparse reads the latter)."""
    out, i = [], 0
    while i < len(argv):
        value = argv[i + 1] if i + 1 < len(argv) else ""
        if argv[i] in SIGNED_VALUE_OPTIONS and value[:1] == "-" and (value[1:2].isdigit() or value[1:2] == "."):
            out.append(f"{argv[i]}={value}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out
DEFAULT_SIZE = "960x640"


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 800x600, not {text!r}") from None
    return w, h


def _vector(text: str) -> tuple[float, float, float]:
    try:
        v = tuple(float(c) for c in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers X,Y,Z, not {text!r}")
    return v


def _snow_options(p: argparse.ArgumentParser):
    p.add_argument("--seed", type=int, default=None, help="noise seed (default 0)")
    p.add_argument("--params", metavar="FILE.toml", help="SnowParams from a TOML file")
    p.add_argument("--paper", action="store_true",
                   help="start from the paper's own set-up (SnowParams.paper(): 5 samples, cube-map "
                        "normalisation, forward shading, per-vertex snow read back) instead of the "
                        "defaults; --params and the other options apply on top")
    p.add_argument("--snow-dir", type=_vector, default=None, metavar="X,Y,Z",
                   help="direction the snow falls (default 0,-1,0; tilt it for wind)")
    p.add_argument("--control", metavar="FILE.png",
                   help="grey image over the sky map (top = north, world -z) multiplying the exposure")
    p.add_argument("--max-edge", type=float, default=None, metavar="M",
                   help="split only the faces with an edge longer than M world units, by "
                        "longest-edge bisection, until none is longer (conforming: no T-junctions, "
                        "so the snow does not crack), so coarse geometry can carry a snow edge")
    p.add_argument("--timeline", metavar="T.toml",
                   help="a snowfall: how long and fast it snows, what moves, the wind (see README)")
    p.add_argument("--at", type=float, default=None, metavar="HOURS",
                   help="with --timeline: the instant to show, hours (default: its end)")


#: Name of the image ``render`` writes without -o: the scene's name with this suffix, in
#: the current folder.
DEFAULT_RENDER_SUFFIX = "-snow.png"


def _orbit_options(p: argparse.ArgumentParser,
                   azimuth_help: str = "camera angle about the vertical axis, from +z (default 35)"):
    """The orbit of a command's camera: azimuth, elevation, distance, field of view."""
    p.add_argument("--azimuth", type=float, default=None, metavar="DEG", help=azimuth_help)
    p.add_argument("--elevation", type=float, default=None, metavar="DEG",
                   help="camera angle above the horizon (default 25)")
    p.add_argument("--distance", type=float, default=None, metavar="M",
                   help="camera distance from the scene centre (default: frame the scene)")
    p.add_argument("--fov", type=float, default=None, metavar="DEG", help="vertical field of view (default 40)")


def _camera_options(p: argparse.ArgumentParser):
    p.add_argument("-o", "--output", default=None,
                   help="image to write (.png, .jpg, .tif, .webp, .bmp; default: the scene's name "
                        f"+ {DEFAULT_RENDER_SUFFIX} in the current folder, demo.png for demo)")
    p.add_argument("--size", type=_size, default=_size(DEFAULT_SIZE), metavar="WxH",
                   help=f"image size in pixels (default {DEFAULT_SIZE})")
    _orbit_options(p)
    _snow_options(p)
    p.add_argument("--aov", metavar="DIR", help="also write snow, exposure, inclination, position, "
                                               "normal, depth and thickness (.npy), color.png and "
                                               "previews into DIR")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line like every other error."""

    def error(self, message):
        where = "" if self.prog == "snowcover" else f"{self.prog.removeprefix('snowcover ')}: "
        self.exit(EXIT_USER_ERROR, f"snowcover: error: {where}{message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="snowcover", description="Accumulated snow for any 3D scene.")
    parser.add_argument("--version", action="version", version=f"snowcover {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    # --debug is taken after the command too (snowcover render x.obj --debug); SUPPRESS
    # keeps a subcommand from resetting what was given before it
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the traceback of a failure (exit status still 2)")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add = sub.add_parser
    sub.add_parser = lambda *a, **k: _add(*a, parents=[common], **k)
    r = sub.add_parser("render", help="render a scene file with snow")
    r.add_argument("scene", help="OBJ, PLY, STL, OFF, GLB or glTF file")
    r.add_argument("--up", choices=("y", "z"), default="y", help="the file's up axis (default y)")
    _camera_options(r)
    e = sub.add_parser("export", help="write the snow-covered scene as a mesh (.glb, .ply, .obj)")
    e.add_argument("scene", help="OBJ, PLY, STL, OFF, GLB or glTF file")
    e.add_argument("-o", "--output", required=True, help="mesh to write (.glb, .ply, .obj)")
    e.add_argument("--up", choices=("y", "z"), default="y", help="the file's up axis (default y)")
    e.add_argument("--snow-only", action="store_true",
                   help="write the snow layer alone: a closed solid <name>_snow over each mesh that has snow")
    e.add_argument("--bake", nargs="?", type=int, const=0, default=None, metavar="TEXELS",
                   help="bake the per-pixel snow into each mesh's texture (GLB; an xatlas atlas for "
                        "meshes without uvs) instead of vertex colours, TEXELS a side (default: the "
                        "mesh's texture's size, else 1024); coverage textures go beside the file")
    e.add_argument("--write-up", choices=("y", "z"), default=None,
                   help="the up axis of the written file (default: --up); Blender's PLY importer "
                        "takes z as up")
    _snow_options(e)
    v = sub.add_parser("view", help="open the interactive viewer (the demo scene without SCENE)")
    v.add_argument("scene", nargs="?", help="OBJ, PLY, STL, OFF, GLB or glTF file")
    v.add_argument("--up", choices=("y", "z"), default="y", help="the file's up axis (default y)")
    v.add_argument("--size", type=_size, default=(1280, 800), metavar="WxH", help="window size (default 1280x800)")
    _orbit_options(v, "start azimuth (default 35)")
    v.add_argument("--frames", type=int, default=None, metavar="N", help="render N frames, then exit")
    v.add_argument("--screenshot", metavar="FILE.png", help="with --frames: save the last frame")
    v.add_argument("--no-ui", action="store_true", help="hide the parameter panel")
    v.add_argument("--headless", action="store_true",
                   help="with --frames: draw offscreen through EGL, no window (the default when "
                        "there is no display)")
    _snow_options(v)
    b = sub.add_parser("bench", help="time the paper's benchmark and its variants")
    b.add_argument("--mesh", help="model to use twice (default: a generated closed 16k-triangle stand-in)")
    b.add_argument("--sizes", default="600x600,900x900,1920x1080", help="image sizes, comma-separated (default 600x600,900x900,1920x1080)")
    b.add_argument("--frames", type=int, default=30, metavar="N", help="timed frames per variant (default 30)")
    b.add_argument("--rounds", type=int, default=None, metavar="R",
                   help="visit the variants in turn R times, frames split between them, so a drifting "
                        "machine slows all alike (default 3)")
    b.add_argument("--variants", help="only these variants, comma-separated (default: all)")
    b.add_argument("--json", metavar="FILE", help="also write every figure as JSON")
    b.add_argument("--params", metavar="FILE.toml", help="SnowParams of the full effect")
    ds = sub.add_parser("dataset", help="make a data set: snowy and clean images with every layer, "
                                        "from a TOML spec (resumable; processes or Ray)")
    ds.add_argument("spec", metavar="SPEC.toml", help="the spec: scenes, cameras, snow ranges (see README)")
    ds.add_argument("--workers", type=int, default=1, metavar="N",
                    help="worker processes (or Ray actors), each with its own GL context (default 1)")
    ds.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                    help="make the samples as Ray tasks: a local Ray without ADDRESS, or 'auto' / "
                         "'ray://HEAD:10001' for a cluster (pip install 'snowcover[cluster]')")
    ds.add_argument("--out", metavar="DIR", help="write the set here instead of the spec's out")
    ds.add_argument("--samples", metavar="LIST", help="only these sample indices, e.g. 0,5,10-19")
    va = sub.add_parser("validate", help="measure the snow's exposure against rays cast to the sky")
    va.add_argument("scene", nargs="?", help="OBJ, PLY, STL, OFF, GLB or glTF file (default: the demo scene)")
    va.add_argument("--up", choices=("y", "z"), default="y", help="the file's up axis (default y)")
    va.add_argument("--size", type=_size, default=(320, 240), metavar="WxH", help="view size (default 320x240)")
    _orbit_options(va)
    va.add_argument("--rays", type=int, default=64, metavar="N", help="rays per pixel through the cone (default 64)")
    va.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    va.add_argument("--out", metavar="DIR", help="write error.png, reference.png, ours.png, region.png, figures.json")
    _snow_options(va)
    a = sub.add_parser("animate", help="render a snowfall (or a turntable) to .mp4, .gif or a folder of PNGs")
    a.add_argument("scene", nargs="?", help="OBJ, PLY, STL, OFF, GLB or glTF file (default: the demo scene)")
    a.add_argument("-o", "--output", required=True, help="out.mp4, out.gif, or a folder name for PNG frames")
    a.add_argument("--up", choices=("y", "z"), default="y", help="the file's up axis (default y)")
    a.add_argument("--size", type=_size, default=(640, 480), metavar="WxH", help="frame size (default 640x480)")
    a.add_argument("--frames", type=int, default=48, metavar="N", help="frames in all (default 48)")
    a.add_argument("--fps", type=int, default=12, help="frames a second of the video (default 12)")
    a.add_argument("--turntable", action="store_true",
                   help="spin the camera once round the scene over the frames (without --timeline: "
                        "a static snowy scene)")
    _orbit_options(a, "camera azimuth (default 35; a turntable starts there)")
    a.add_argument("--aov", metavar="DIR", help="also write every frame's intermediates into DIR/frame_NNNNN")
    _snow_options(a)
    d = sub.add_parser("demo", help="render the built-in demo scene")
    _camera_options(d)
    d.set_defaults(output="demo.png")
    for action in d._actions:
        if action.dest == "output":
            action.required = False
    return parser


def _params(args):
    from .params import SnowParams

    base = SnowParams.paper() if args.paper else SnowParams()
    params = SnowParams.from_toml(args.params, base) if args.params else base
    changes = {}
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.snow_dir is not None:
        try:
            params.replace(direction=args.snow_dir)
        except ParamError as e:
            raise ParamError(f"--snow-dir {','.join(f'{c:g}' for c in args.snow_dir)}: {e}") from None
        changes["direction"] = args.snow_dir
    return params.replace(**changes) if changes else params


def load_control(path) -> np.ndarray:
    """A control map image -> (h, w) float32 in [0, 1] (grey level / 255), top row first."""
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found" if not path.exists() else "is not a file")
    try:
        with Image.open(path) as im:
            if im.mode in ("I;16", "I;16B", "I;16L", "I"):  # 16-bit greys keep their precision
                grey = np.clip(np.asarray(im, dtype=np.float32) / 65535.0, 0.0, 1.0)
            elif im.mode == "F":
                grey = np.clip(np.asarray(im, dtype=np.float32), 0.0, 1.0)
            else:
                grey = np.asarray(im.convert("L"), dtype=np.float32) / 255.0
    except (UnidentifiedImageError, OSError, ValueError) as e:
        raise InputError(path, f"cannot read the control image: {e}") from e
    return grey


def _orbit(scene, aspect, kwargs):
    """Camera.orbit, its complaints phrased as the command-line options they came from."""
    from .camera import Camera

    try:
        return Camera.orbit(scene, aspect=aspect, **kwargs)
    except ParamError as e:
        raise ParamError(f"--{e}") from None


def _scene(args, scene_path):
    if scene_path is None:
        from .demo import demo_scene

        scene = demo_scene()
    else:
        from .io import load

        scene = load(scene_path, up=args.up)
    if args.max_edge is not None:
        from .refine import subdivide

        if not args.max_edge > 0:
            raise ParamError(f"--max-edge must be > 0 world units, not {args.max_edge}")
        scene = subdivide(scene, args.max_edge)
    return scene


def _timeline(args, scene):
    """The --timeline of a command, checked against the scene, and the --at instant
    (hours; default its end). (None, None) without one."""
    if getattr(args, "timeline", None) is None:
        if getattr(args, "at", None) is not None:
            raise ParamError("--at needs --timeline T.toml")
        return None, None
    from .timeline import Timeline

    timeline = Timeline.read(args.timeline)
    timeline.check(scene)
    at = timeline.duration_h if getattr(args, "at", None) is None else args.at
    if not 0.0 <= at <= timeline.duration_h:
        raise ParamError(f"--at {at:g} is outside the timeline's [0, {timeline.duration_h:g}] hours")
    return timeline, at


def _instant(timeline, at, scene, renderer, params, control):
    """Snow from 0 to ``at`` hours at the timeline's step (a progress bar on a terminal)."""
    from .progress import bar
    from .snowfall import Snowfall

    fall = Snowfall(scene, timeline, params)
    steps = bar(len(timeline.steps(at)) - 1, "snowfall", "step")
    try:
        fall.run(renderer, at, control=control, progress=lambda t: steps.update())
    finally:
        steps.close()
    return fall.instant()


def _run_validate(args):
    import json

    from . import outputs, validate
    from .renderer import Renderer

    if args.json:
        outputs.check_output(args.json, {".json"})
    if args.out:
        outputs.check_folder(args.out)
    params = _params(args)
    scene = _scene(args, args.scene)
    orbit = {k: getattr(args, k) for k in ("azimuth", "elevation", "distance", "fov") if getattr(args, k) is not None}
    camera = _orbit(scene, args.size[0] / args.size[1], orbit)
    renderer = Renderer(args.size)
    v = validate.validate(scene, renderer, camera, params, rays=args.rays)
    f = v.figures
    print(f"{scene.source}: {f['pixels']:,} up-facing pixels, {f['rays_per_pixel']} rays each through a "
          f"{f['fall_spread_deg']:g}° cone; rim = {f['rim_mode']}")
    print(f"  agreement (snow / no snow) {f['agreement']:.1%}   f_e mean abs error {f['mae']:.4f}")
    for name in validate.REGIONS:
        r = f[name]
        print(f"  {name:9s} {r['share']:6.1%} of pixels   mean abs error {r['mae']:.4f}   bias {r['bias']:+.4f}")
    print(f"  outside the rim: mean abs error {f['outside_rim_mae']:.4f}")
    if args.json:
        with outputs.atomic_path(Path(args.json)) as tmp:
            tmp.write_text(json.dumps(f, indent=1))
        print(f"wrote {args.json}")
    if args.out:
        print(f"wrote {validate.write(v, args.out)}")


def _run_animate(args):
    from . import outputs, video
    from .renderer import MAX_IMAGE_SIDE, Renderer

    w, h = args.size
    if not (1 <= w <= MAX_IMAGE_SIDE and 1 <= h <= MAX_IMAGE_SIDE):
        raise ParamError(f"--size {w}x{h}: width and height must be in [1, {MAX_IMAGE_SIDE}] pixels")
    kind = video.output_kind(args.output)
    if kind == "frames":
        outputs.check_folder(args.output)
    else:
        outputs.check_output(args.output, {".mp4", ".gif"})
    if args.aov:
        outputs.check_folder(args.aov)
    if args.at is not None:
        raise ParamError("animate runs the whole timeline: --at is for render and export")
    params = _params(args)
    control = load_control(args.control) if args.control else None
    scene = _scene(args, args.scene)
    timeline, _ = _timeline(args, scene)
    orbit = {k: getattr(args, k) for k in ("azimuth", "elevation", "distance", "fov") if getattr(args, k) is not None}
    _orbit(scene, w / h, orbit)  # a bad camera is refused before any frame
    renderer = Renderer(args.size)
    done = video.animate(scene, args.output, renderer, params, timeline, frames=args.frames, fps=args.fps,
                         turntable=args.turntable, orbit=orbit, aov=args.aov, control=control)
    what = f"{timeline.duration_h:g} h of snow in {done['steps']} steps" if timeline else "a turntable"
    print(f"wrote {args.output} ({plural(done['frames'], 'frame')} of {w}x{h} at {args.fps} fps, {what}; "
          f"{done['fps_rendered']:.1f} frames/s made on {renderer.info['renderer']}, {_in_all():.1f} s in all)")


def _run_export(args):
    from . import export, outputs
    from .renderer import Renderer

    out = outputs.check_output(args.output, export.MESH_EXTENSIONS)
    params = _params(args)
    control = load_control(args.control) if args.control else None
    t0 = time.perf_counter()
    scene = _scene(args, args.scene)
    timeline, at = _timeline(args, scene)
    renderer = Renderer((1, 1))  # only the occlusion map is drawn
    instant = _instant(timeline, at, scene, renderer, params, control) if timeline else None
    if args.bake is not None and args.snow_only:
        raise ParamError("--bake and --snow-only: the snow layer has no texture to bake into; give one")
    counts = export.export(scene, out, renderer, params, control=control, snow_only=args.snow_only,
                           up=args.up, instant=instant, write_up=args.write_up, bake=args.bake)
    done = time.perf_counter()
    print(f"wrote {out} ({plural(counts['meshes'], 'mesh', 'meshes')}, {plural(counts['vertices'], 'vertex', 'vertices')}, "
          f"{plural(counts['triangles'], 'triangle')}; {done - t0:.2f} s to load and export, "
          f"{_in_all():.2f} s in all)")
    if counts.get("baked"):
        print(f"wrote {counts['coverage']} (the snow coverage of {plural(counts['baked'], 'baked texture')})")


def _run_view(args):
    from . import outputs
    from .renderer import MAX_IMAGE_SIDE

    if not all(1 <= v <= MAX_IMAGE_SIDE for v in args.size):
        raise ParamError(f"--size {args.size[0]}x{args.size[1]} is out of range [1, {MAX_IMAGE_SIDE}] pixels a side")

    if args.screenshot:
        outputs.check_output(args.screenshot, outputs.IMAGE_EXTENSIONS)
        if args.frames is None:
            raise ParamError("--screenshot needs --frames N (press S in the window for screenshots)")
    if args.frames is not None and args.frames < 1:
        raise ParamError(f"--frames must be at least 1, not {args.frames}")
    if args.headless and args.frames is None:
        raise ParamError("--headless needs --frames N (a headless viewer draws a given number of frames)")
    params = _params(args)
    control = load_control(args.control) if args.control else None
    scene = _scene(args, args.scene)
    orbit = {k: getattr(args, k) for k in ("azimuth", "elevation", "distance", "fov") if getattr(args, k) is not None}
    _orbit(scene, args.size[0] / args.size[1], orbit)  # refuse a bad camera before the window
    from .viewer import view  # the window toolkit loads only now

    timeline, at = _timeline(args, scene)
    shown = view(scene, params, args.size, control, frames=args.frames, screenshot=args.screenshot,
                 ui=not args.no_ui, headless=True if args.headless else None, timeline=timeline, at=at,
                 **orbit)
    if args.screenshot:
        w, h = shown["size"]
        print(f"wrote {args.screenshot} ({w}x{h}, frame {shown['frames']} of {args.frames}, "
              f"{'with' if not args.no_ui else 'without'} the panel, "
              f"{'offscreen' if shown['headless'] else 'in a window'} on {shown['renderer']}; "
              f"{shown['frame_ms']:.1f} ms the last frame, {_in_all():.2f} s in all)")


def _run_bench(args):
    import json

    from . import bench, outputs

    try:
        sizes = [_size(t) for t in args.sizes.split(",") if t.strip()]
    except argparse.ArgumentTypeError as e:
        raise ParamError(f"--sizes {args.sizes}: {e}") from None
    if not sizes or args.frames < 1:
        raise ParamError("--sizes needs at least one WxH and --frames at least 1")
    from .renderer import MAX_IMAGE_SIDE

    for w, h in sizes:  # all checked before the first one runs
        if not (1 <= w <= MAX_IMAGE_SIDE and 1 <= h <= MAX_IMAGE_SIDE):
            raise ParamError(f"--sizes {w}x{h}: width and height must be in [1, {MAX_IMAGE_SIDE}] pixels")
    rounds = bench.ROUNDS if args.rounds is None else args.rounds
    if rounds < 1:
        raise ParamError(f"--rounds must be at least 1, not {rounds}")
    if args.json:
        outputs.check_output(args.json, {".json"})
    full = SnowParams.from_toml(args.params) if args.params else SnowParams()
    if args.mesh:
        from .io import load

        model = load(args.mesh)
        if len(model.meshes) > 1:
            from .scene import Mesh
            model = Scene([Mesh(np.concatenate([m.positions for m in model.meshes]),
                                np.concatenate([m.faces + off for m, off in
                                                zip(model.meshes, np.cumsum([0] + [len(m.positions) for m in model.meshes[:-1]]))]))])
        mesh = model.meshes[0]
    else:
        mesh = bench.standin_mesh()
    scene = bench.bench_scene(mesh)
    scene.source = args.mesh or "<stand-in>"
    only = {n.strip() for n in args.variants.split(",") if n.strip()} if args.variants else None
    known = [v.name for v in bench.variants(full)]
    if only is not None and (not only or only - set(known)):
        raise ParamError(f"--variants: unknown {', '.join(sorted(only - set(known))) or '(none given)'}; "
                         f"choose from {', '.join(known)}")
    report = bench.run(scene, sizes, args.frames, full, only, rounds=rounds)
    print(bench.table(report))
    if args.json:
        with outputs.atomic_path(Path(args.json)) as tmp:
            tmp.write_text(json.dumps(report, indent=2))
        print(f"wrote {args.json}")


def _run_render(args, scene_path):
    from . import outputs
    from .renderer import MAX_IMAGE_SIDE, Renderer

    w, h = args.size
    if not (1 <= w <= MAX_IMAGE_SIDE and 1 <= h <= MAX_IMAGE_SIDE):
        raise ParamError(f"--size {w}x{h}: width and height must be in [1, {MAX_IMAGE_SIDE}] pixels")
    if args.output is None:  # render: named after the scene, in the current folder
        args.output = Path(scene_path).stem + DEFAULT_RENDER_SUFFIX
    out = outputs.check_output(args.output, outputs.IMAGE_EXTENSIONS)
    if args.aov:
        if Path(args.aov).resolve() == out.resolve():
            raise ParamError(f"--aov {args.aov} and -o {args.output} must be different paths")
        outputs.check_folder(args.aov)
    params = _params(args)
    control = load_control(args.control) if args.control else None
    scene = _scene(args, scene_path)
    timeline, at = _timeline(args, scene)
    cam_kwargs = dict(timeline.camera_at(at)) if timeline else {}
    cam_kwargs.update({k: v for k, v in (("azimuth", args.azimuth), ("elevation", args.elevation),
                                         ("distance", args.distance), ("fov", args.fov)) if v is not None})
    camera = _orbit(scene, args.size[0] / args.size[1], cam_kwargs)
    t0 = time.perf_counter()
    renderer = Renderer(args.size)
    instant = _instant(timeline, at, scene, renderer, params, control) if timeline else None
    if args.aov:  # every intermediate read back as float32 arrays
        frame = renderer.render(scene, camera, params, control=control, instant=instant)
        image = frame.image()
    else:  # the picture alone: an 8-bit target, a fraction of the memory and time
        image = renderer.image(scene, camera, params, control=control, instant=instant)
    elapsed = time.perf_counter() - t0
    if args.aov:
        outputs.write_aovs(args.aov, frame)
    outputs.write_image(out, image)
    print(f"wrote {out} ({args.size[0]}x{args.size[1]}, {plural(scene.triangle_count, 'triangle')}; "
          f"{elapsed:.2f} s to draw on {renderer.info['renderer']}, {_in_all():.2f} s in all)")


def _indices(text: str) -> list[int]:
    """'0,5,10-19' -> [0, 5, 10, ..., 19]."""
    out = []
    try:
        for part in (p.strip() for p in text.split(",") if p.strip()):
            a, _, b = part.partition("-")
            if b and int(b) < int(a):
                raise ParamError(f"--samples {text}: the range {part} runs backwards (write {b}-{a})")
            out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    except ValueError:
        raise ParamError(f"--samples {text}: give indices and ranges, like 0,5,10-19") from None
    if not out:
        raise ParamError(f"--samples {text!r}: no index given")
    return out


def _run_dataset(args) -> int:
    from .dataset import Spec, run

    spec = Spec.read(args.spec, out=args.out)
    samples = _indices(args.samples) if args.samples else None
    summary = run(spec, workers=args.workers, use_ray=args.ray is not None,
                  ray_address=None if args.ray in (None, "local") else args.ray, samples=samples)
    stages = summary["stage_seconds"]
    split = ", ".join(f"{k} {v / max(summary['made'], 1) * 1000:.0f} ms" for k, v in stages.items())
    print(f"wrote {spec.out}: {plural(summary['in_set'], 'sample')} of {spec.count} in the set; made "
          f"{summary['made']} now, {summary['skipped']} were there, {summary['failed']} failed; "
          f"{summary['samples_per_second']:.2f} samples/s with "
          f"{plural(args.workers, 'Ray actor' if args.ray is not None else 'worker')}"
          + (f" (a sample: {split})" if split else "") + f"; {_in_all():.1f} s in all")
    for error in summary["errors"]:
        print(f"snowcover: error: {error}", file=sys.stderr)
    return EXIT_USER_ERROR if summary["failed"] else 0


def main(argv=None) -> int:
    import signal
    import traceback

    if _started[1]:  # a later command in this process (tests, scripts): its clock starts now
        _started[0] = time.perf_counter()
    _started[1] = True
    parser = build_parser()
    args = parser.parse_args(_join_signed_values(list(sys.argv[1:] if argv is None else argv)))

    def show_warning(message, category, filename, lineno, file=None, line=None):
        print(f"snowcover: warning: {message}", file=sys.stderr)

    warnings.showwarning = show_warning

    def on_sigterm(signum, frame):
        raise Terminated()

    installed = _main_thread()
    if installed:
        previous = signal.getsignal(signal.SIGTERM)  # None: set outside Python
        signal.signal(signal.SIGTERM, on_sigterm)
    try:
        if args.command == "render":
            _run_render(args, args.scene)
        elif args.command == "demo":
            _run_render(args, None)
        elif args.command == "export":
            _run_export(args)
        elif args.command == "view":
            _run_view(args)
        elif args.command == "bench":
            _run_bench(args)
        elif args.command == "validate":
            _run_validate(args)
        elif args.command == "animate":
            _run_animate(args)
        elif args.command == "dataset":
            status = _run_dataset(args)
            if status:
                return status
    except SnowcoverError as e:
        if args.debug:
            traceback.print_exc()
        print(f"snowcover: error: {str(e).strip()}", file=sys.stderr)
        return EXIT_USER_ERROR
    except (KeyboardInterrupt, Terminated) as e:
        if args.debug:
            traceback.print_exc()
        stopped = isinstance(e, Terminated)
        print(f"snowcover: {'stopped by SIGTERM' if stopped else 'interrupted'}; nothing half-written was kept",
              file=sys.stderr)
        return EXIT_TERMINATED if stopped else EXIT_INTERRUPTED
    finally:
        if installed:
            signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)
    return 0


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


if __name__ == "__main__":
    sys.exit(main())
