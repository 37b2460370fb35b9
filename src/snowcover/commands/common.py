"""What the commands share: their options, declared once, and the one Job built from them.

A command names the options it honours (``add(parser, "seed", "control", ...)``) and
builds its Job with ``build(args)``: the scene (the file, or the demo scene without one
or for ``demo``; ``--up``, ``--max-edge``), the params (``--paper``, ``--params``, ``--seed``,
``--snow-dir``), the control map (``--control``), the timeline and its instant
(``--timeline``, ``--at``), the camera's orbit and the image size, checked once. Options a
command does not offer read as absent. Nothing heavy is imported here at module level:
``snowcover --help`` needs neither trimesh nor moderngl.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import dataclass

from ..builtin import DEMO_SCENE_NAME, load_scene
from ..errors import ParamError

#: Exit status for bad input, bad parameters, no GL, unwritable output.
EXIT_USER_ERROR = 2
#: What a scene argument may be.
SCENE_HELP = f"OBJ, PLY, STL, OFF, GLB or glTF file, or {DEMO_SCENE_NAME} for the built-in scene"
#: The orbit options, in the order they are offered.
ORBIT = ("azimuth", "elevation", "distance", "fov")


def _process_age() -> float:
    """Seconds since this process started (Python's own start-up and imports included),
    from Linux's /proc; elsewhere 0 (then the clock starts when the command line loads)."""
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


def start_clock() -> None:
    """A command begins: the first of a process counts from the process's start, a later
    one (tests, scripts) from now."""
    if _started[1]:
        _started[0] = time.perf_counter()
    _started[1] = True


def in_all() -> float:
    """Seconds since this command started."""
    return time.perf_counter() - _started[0]


# --- the option types ------------------------------------------------------------------------------
def size(text: str) -> tuple[int, int]:
    """'800x600' -> (800, 600)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 800x600, not {text!r}") from None
    return w, h


def vector(text: str) -> tuple[float, float, float]:
    """'0,-1,0' -> (0.0, -1.0, 0.0)."""
    try:
        v = tuple(float(c) for c in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers X,Y,Z, not {text!r}")
    return v


# --- the options, declared once ------------------------------------------------------------------
#: name -> (flags, argparse keywords). A command offers a subset with ``add``; ``help``
#: may be reworded per command (``add(p, "azimuth", azimuth="start azimuth ...")``).
OPTIONS = {
    "up": (("--up",), dict(choices=("y", "z"), default="y", help="the file's up axis (default y)")),
    "unit": (("--unit",), dict(default=None, metavar="UNIT",
                               help="the file's length unit: m, cm, mm, km, in, ft, or metres per unit (default: "
                                    "glTF's metres; OBJ, PLY, STL and OFF say none, and metres are assumed). "
                                    "The coordinates are kept; the default snow depth follows it")),
    "azimuth": (("--azimuth",), dict(type=float, default=None, metavar="DEG",
                                     help="camera angle about the vertical axis, from +z (default 35)")),
    "elevation": (("--elevation",), dict(type=float, default=None, metavar="DEG",
                                         help="camera angle above the horizon (default 25)")),
    "distance": (("--distance",), dict(type=float, default=None, metavar="M",
                                       help="camera distance from the scene centre (default: frame the scene)")),
    "fov": (("--fov",), dict(type=float, default=None, metavar="DEG", help="vertical field of view (default 40)")),
    "seed": (("--seed",), dict(type=int, default=None, help="noise seed (default 0)")),
    "params": (("--params",), dict(metavar="FILE.toml", help="SnowParams from a TOML file")),
    "paper": (("--paper",), dict(action="store_true",
                                 help="start from the paper's own set-up (SnowParams.paper(): 5 samples, cube-map "
                                      "normalisation, forward shading, per-vertex snow read back) instead of the "
                                      "defaults; --params and the other options apply on top")),
    "snow_dir": (("--snow-dir",), dict(type=vector, default=None, metavar="X,Y,Z",
                                       help="direction the snow falls (default 0,-1,0; tilt it for wind)")),
    "control": (("--control",), dict(metavar="FILE.png",
                                     help="grey image over the sky map (top = north, world -z) multiplying the exposure")),
    "max_edge": (("--max-edge",), dict(type=float, default=None, metavar="M",
                                       help="split only the faces with an edge longer than M world units, by "
                                            "longest-edge bisection, until none is longer (conforming: no T-junctions, "
                                            "so the snow does not crack), so coarse geometry can carry a snow edge")),
    "timeline": (("--timeline",), dict(metavar="T.toml",
                                       help="a snowfall: how long and fast it snows, what moves, the wind (see README)")),
    "at": (("--at",), dict(type=float, default=None, metavar="HOURS",
                           help="with --timeline: the instant to show, hours (default: its end)")),
}
#: The snow options, in the order they are offered.
SNOW = ("seed", "params", "paper", "snow_dir", "control", "max_edge", "timeline", "at")


def add(parser: argparse.ArgumentParser, *names: str, **helps: str) -> None:
    """Offer the shared options ``names`` (keys of OPTIONS), in that order."""
    for name in names:
        flags, kwargs = OPTIONS[name]
        parser.add_argument(*flags, **(kwargs | {"help": helps[name]} if name in helps else kwargs))


def add_scene(parser: argparse.ArgumentParser, optional: bool = False, demo: bool = False) -> None:
    """The scene argument; ``optional``: the demo scene without one (``demo``: say so)."""
    if optional:
        parser.add_argument("scene", nargs="?", help=SCENE_HELP + (" (default: the demo scene)" if demo else ""))
    else:
        parser.add_argument("scene", help=SCENE_HELP)


def add_size(parser: argparse.ArgumentParser, default: str, what: str) -> None:
    """--size WxH, ``what`` naming it in the help."""
    parser.add_argument("--size", type=size, default=size(default), metavar="WxH", help=f"{what} (default {default})")


# --- the job ---------------------------------------------------------------------------------------
@dataclass
class Job:
    """What a command works on, read and checked once from its options.

    scene: the Scene (the demo scene without a file); params: SnowParams; control:
    (h, w) float32 in [0, 1] or None; timeline: Timeline or None, and at: its instant,
    hours (None without one); orbit: the orbit options given (azimuth, elevation,
    distance, fov); size: (w, h) pixels, checked, or None for a command without --size;
    loaded_at: time.perf_counter() when the scene began to load; simulated_s and
    steps: seconds the snowfall's simulation took in ``instant`` and the steps it ran
    (0 until then, and without a timeline)."""

    scene: object
    params: object
    control: object
    timeline: object
    at: float | None
    orbit: dict
    size: tuple | None
    loaded_at: float
    simulated_s: float = 0.0
    steps: int = 0
    refinement: object = None  # a snowfall's snow.adapt.Refinement (``instant``)

    @property
    def aspect(self) -> float:
        return self.size[0] / self.size[1]

    def camera(self, timeline: bool = True):
        """The Camera: the timeline's camera at the instant (``timeline``), the orbit
        options over it; its complaints named as the options they came from."""
        keys = dict(self.timeline.camera_at(self.at)) if timeline and self.timeline is not None else {}
        keys.update(self.orbit)
        return orbit(self.scene, self.aspect, keys)

    def instant(self, engine):
        """The snowfall run from 0 to ``at`` on ``engine`` (engine.Engine; a progress bar on
        a terminal): its Instant for a renderer to draw; None without a timeline."""
        if self.timeline is None:
            return None
        from ..progress import bar
        from ..snowfall.fall import Snowfall

        t0 = time.perf_counter()
        fall = Snowfall(self.scene, self.timeline, self.params)
        steps = bar(len(self.timeline.steps(self.at)) - 1, "snowfall", "step")
        try:
            fall.run(engine, self.at, control=self.control, progress=lambda t: steps.update())
        finally:
            steps.close()
        instant = fall.instant()
        self.simulated_s, self.steps = time.perf_counter() - t0, fall.steps_taken
        self.refinement = fall.refinement
        return instant

    def depth_line(self) -> str:
        """How deep the snow is and where that came from, one line for the output
        (snow.derive.depth_line; a snowfall's: what its timeline has laid down by ``at``)."""
        if self.timeline is None:
            from ..snow.derive import depth_line

            return depth_line(self.scene, self.params)
        fallen = self.timeline.rate_m_per_h * self.timeline.snow_hours(self.at)
        return (f"snow depth {fallen:.4g} world units where open all along, at {self.at:g} h (the timeline's "
                f"snowfall, less what melted; SnowParams.thickness is not used)")

    def notes(self, engine) -> list[str]:
        """The lines a command that made snow prints after its own: the depth, and what the
        adaptive surface did (surface_line) where it did anything."""
        surface = self.surface_line(engine)
        return [self.depth_line()] + ([surface] if surface else [])

    def surface_line(self, engine) -> str | None:
        """What the adaptive snow surface of this job did, one line for the output (the
        snowfall's, or ``engine``'s last: engine.Engine.refinement); None with the surface
        as given."""
        if self.params.surface == "given":
            return None
        made = self.refinement if self.timeline is not None else engine.refinement
        return None if made is None else made.summary()

    def simulated(self) -> str:
        """How long the snowfall's simulation took, for a command's times ("1.20 s to
        simulate the snowfall (100 steps), "); "" without a timeline."""
        if self.timeline is None:
            return ""
        from ..progress import plural

        return f"{self.simulated_s:.2f} s to simulate the snowfall ({plural(self.steps, 'step')}), "


def build(args: argparse.Namespace, preflight=None) -> Job:
    """The Job of ``args``: the size checked first, then ``preflight()`` (the command's own
    cheap checks, such as its outputs), then the params, the control map, the scene and
    the timeline, in that order, so the first mistake is the one reported."""
    from ..snow.derive import check_image_size

    checked = check_image_size(args.size, "--size") if getattr(args, "size", None) is not None else None
    if preflight is not None:
        preflight()
    params = read_params(args)
    control = None
    if getattr(args, "control", None):
        from ..formats import load_control

        control = load_control(args.control)
    loaded_at = time.perf_counter()
    scene = read_scene(args)
    timeline, at = read_timeline(args, scene)
    given = {k: getattr(args, k) for k in ORBIT if getattr(args, k, None) is not None}
    return Job(scene, params, control, timeline, at, given, checked, loaded_at)


def read_params(args):
    """SnowParams from --paper, --params, --seed and --snow-dir (those the command offers)."""
    from ..params import SnowParams

    base = SnowParams.paper() if getattr(args, "paper", False) else SnowParams()
    params = SnowParams.from_toml(args.params, base) if getattr(args, "params", None) else base
    changes = {}
    if getattr(args, "seed", None) is not None:
        try:
            params.replace(seed=args.seed)
        except ParamError as e:
            raise ParamError(f"--seed {args.seed}: {e}") from None
        changes["seed"] = args.seed
    snow_dir = getattr(args, "snow_dir", None)
    if snow_dir is not None:
        try:
            params.replace(direction=snow_dir)
        except ParamError as e:
            raise ParamError(f"--snow-dir {','.join(f'{c:g}' for c in snow_dir)}: {e}") from None
        changes["direction"] = snow_dir
    return params.replace(**changes) if changes else params


def read_scene(args):
    """The scene file (--up, --unit), or the demo scene without one or for ``demo``;
    --max-edge splits its faces."""
    path = getattr(args, "scene", None)
    unit = getattr(args, "unit", None)
    if path is None:  # no scene given: the demo scene, whatever files lie here
        from ..demo import demo_scene

        if unit is not None:
            raise ParamError(f"--unit {unit}: the built-in scene is in metres; --unit tells a file's unit")
        scene = demo_scene()
    else:
        scene = load_scene(path, up=getattr(args, "up", "y"), unit=unit)
    max_edge = getattr(args, "max_edge", None)
    from ..splat.gaussians import is_splat_scene

    if max_edge is not None and is_splat_scene(scene):  # no faces to split
        raise ParamError(f"--max-edge splits a mesh's faces; {path} is a splat of Gaussians")
    if max_edge is not None:
        from ..geometry.refine import subdivide

        if not max_edge > 0:
            raise ParamError(f"--max-edge must be > 0 world units, not {max_edge}")
        scene = subdivide(scene, max_edge)
    return scene


def read_timeline(args, scene):
    """The --timeline, checked against the scene, and the --at instant (hours; default
    its end). (None, None) without one."""
    at = getattr(args, "at", None)
    if getattr(args, "timeline", None) is None:
        if at is not None:
            raise ParamError("--at needs --timeline T.toml")
        return None, None
    from ..snowfall.timeline import Timeline

    from ..splat.gaussians import is_splat_scene

    if is_splat_scene(scene):
        raise ParamError(f"--timeline: a snowfall runs on meshes; {scene.source} is a splat, snowed at one depth "
                         "(its params' thickness)")
    timeline = Timeline.read(args.timeline)
    timeline.check(scene)
    at = timeline.duration_h if at is None else at
    if not 0.0 <= at <= timeline.duration_h:
        raise ParamError(f"--at {at:g} is outside the timeline's [0, {timeline.duration_h:g}] hours")
    return timeline, at


def orbit(scene, aspect: float, keys: dict):
    """Camera.orbit, its complaints phrased as the command-line options they came from."""
    from ..camera import Camera

    try:
        return Camera.orbit(scene, aspect=aspect, **keys)
    except ParamError as e:
        raise ParamError(f"--{e}") from None
