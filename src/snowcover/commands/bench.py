"""``snowcover bench``: the paper's benchmark and its variants, timed."""

from __future__ import annotations

import argparse
import time

from ..builtin import load_scene
from ..errors import ParamError
from . import common

HELP = "time the paper's benchmark and its variants"


def add_arguments(p) -> None:
    p.add_argument("--mesh", help="model to use twice, or demo for the built-in scene's meshes as one "
                                  "(default: a generated closed 16k-triangle stand-in)")
    p.add_argument("--sizes", default="600x600,900x900,1920x1080", help="image sizes, comma-separated (default 600x600,900x900,1920x1080)")
    p.add_argument("--frames", type=int, default=30, metavar="N", help="timed frames per variant (default 30)")
    p.add_argument("--rounds", type=int, default=None, metavar="R",
                   help="visit the variants in turn R times, frames split between them, so a drifting "
                        "machine slows all alike (default 3)")
    p.add_argument("--variants", help="only these variants, comma-separated (default: all)")
    p.add_argument("--json", metavar="FILE", help="also write every figure as JSON")
    p.add_argument("--splat", type=int, default=None, metavar="N",
                   help="time a splat of N Gaussians instead (sampled on the porch scene): its sky map, its "
                        "snow, and frames at --sizes as read and snowy, with the sort's share")
    common.add(p, "params", params="SnowParams of the full effect")


def run(args) -> None:
    from .. import bench, outputs
    from ..params import SnowParams
    from ..snow.derive import check_image_size

    try:
        sizes = [common.size(t) for t in args.sizes.split(",") if t.strip()]
    except argparse.ArgumentTypeError as e:
        raise ParamError(f"--sizes {args.sizes}: {e}") from None
    if not sizes:
        raise ParamError(f"--sizes {args.sizes!r}: give at least one WxH")
    if args.frames < 1:
        raise ParamError(f"--frames must be at least 1, not {args.frames}")
    for s in sizes:  # all checked before the first one runs
        check_image_size(s, "--sizes")
    rounds = bench.ROUNDS if args.rounds is None else args.rounds
    if rounds < 1:
        raise ParamError(f"--rounds must be at least 1, not {rounds}")
    if args.json:
        outputs.check_output(args.json, {".json"})
    full = SnowParams.from_toml(args.params) if args.params else SnowParams()
    if args.splat is not None:
        return _splat(args, sizes, rounds, full)
    if args.mesh:
        mesh = load_scene(args.mesh).merged().meshes[0]
    else:
        mesh = bench.standin_mesh()
    scene = bench.bench_scene(mesh)
    scene.source = args.mesh or "<stand-in>"
    only = {n.strip() for n in args.variants.split(",") if n.strip()} if args.variants else None
    known = [v.name for v in bench.variants(full)]
    if only is not None and (not only or only - set(known)):
        raise ParamError(f"--variants: unknown {', '.join(sorted(only - set(known))) or '(none given)'}; "
                         f"choose from {', '.join(known)}")
    t0 = time.perf_counter()
    report = bench.run(scene, sizes, args.frames, full, only, rounds=rounds)
    _report(args, bench.table(report), report, time.perf_counter() - t0)


def _report(args, table: str, report: dict, timed: float) -> None:
    """Print the table, write the JSON where --json asks, and say how long it took."""
    import json
    from pathlib import Path

    from .. import outputs

    print(table)
    if args.json:
        with outputs.atomic_path(Path(args.json)) as tmp:
            tmp.write_text(json.dumps(report, indent=2))
    wrote = f"wrote {args.json}; " if args.json else ""
    print(f"{wrote}{timed:.1f} s to benchmark, {common.in_all():.1f} s in all")


def _splat(args, sizes, rounds: int, params) -> None:
    """``bench --splat N``: splat/bench.py's figures."""
    from ..splat import bench as splat_bench

    if args.splat < splat_bench.MIN_GAUSSIANS:
        raise ParamError(f"--splat must be at least {splat_bench.MIN_GAUSSIANS} Gaussians, not {args.splat}")
    if args.mesh or args.variants:
        raise ParamError("--splat times a splat of its own: --mesh and --variants are for the mesh benchmark")
    from ..renderer import Renderer

    t0 = time.perf_counter()
    with Renderer(tuple(sizes[0])) as renderer:
        report = splat_bench.run(renderer, args.splat, sizes, args.frames, params, rounds)
    _report(args, splat_bench.table(report), report, time.perf_counter() - t0)
