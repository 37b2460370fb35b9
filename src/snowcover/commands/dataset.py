"""``snowcover dataset SPEC.toml``: a data set of snowy and clean images with every layer."""

from __future__ import annotations

import sys

from ..errors import ParamError
from . import common

HELP = ("make a data set: snowy and clean images with every layer, "
        "from a TOML spec (resumable; processes or Ray)")


def add_arguments(p) -> None:
    p.add_argument("spec", metavar="SPEC.toml", help="the spec: scenes, cameras, snow ranges (see README)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="worker processes (or Ray actors), each with its own GL context (default 1)")
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="make the samples as Ray tasks: a local Ray without ADDRESS, or 'auto' / "
                        "'ray://HEAD:10001' for a cluster (pip install 'snowcover[cluster]')")
    p.add_argument("--out", metavar="DIR", help="write the set here instead of the spec's out")
    p.add_argument("--samples", metavar="LIST", help="only these sample indices, e.g. 0,5,10-19")


def indices(text: str) -> list[int]:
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


#: Samples whose sweep came back empty that the warning names before "..." (count).
EMPTY_SWEEPS_LISTED = 8


def run(args) -> int:
    from ..dataset import Spec, run as make
    from ..progress import plural

    spec = Spec.read(args.spec, out=args.out)
    samples = indices(args.samples) if args.samples else None
    summary = make(spec, workers=args.workers, use_ray=args.ray is not None,
                   ray_address=None if args.ray in (None, "local") else args.ray, samples=samples)
    stages = summary["stage_seconds"]
    split = ", ".join(f"{k} {v / max(summary['made'], 1) * 1000:.0f} ms" for k, v in stages.items())
    print(f"wrote {spec.out}: {plural(summary['in_set'], 'sample')} of {spec.count} in the set; made "
          f"{summary['made']} now, {summary['skipped']} were there, {summary['failed']} failed; "
          f"{summary['samples_per_second']:.2f} samples/s with "
          f"{plural(args.workers, 'Ray actor' if args.ray is not None else 'worker')}"
          + (f" (a sample: {split})" if split else "") + f"; {common.in_all():.1f} s in all")
    depths = _depths(spec.out)
    if depths:
        print(depths[0] if len(depths) == 1 else
              f"{len(depths)} depths of snow over the set (each sample's record.json says its own, resolved.depth), "
              f"e.g. {depths[0]}")
    empty = summary.get("lidar_empty") or []
    if empty:
        import warnings

        from ..errors import SnowcoverWarning

        listed = ", ".join(map(str, empty[:EMPTY_SWEEPS_LISTED])) + (", ..." if len(empty) > EMPTY_SWEEPS_LISTED else "")
        warnings.warn(f"{spec.out}: the LiDAR got no returns in {plural(len(empty), 'sample')} of {summary['in_set']} "
                      f"(samples {listed}): nothing lies within its field of view and range from where [lidar] "
                      "puts it (see each sample's record.json, lidar.sensor_to_world)", SnowcoverWarning)
    for error in summary["errors"]:
        print(f"snowcover: error: {error}", file=sys.stderr)
    return common.EXIT_USER_ERROR if summary["failed"] else 0


def _depths(out) -> list[str]:
    """The distinct lines on the snow's depth in the set's records (resolved.depth), in order."""
    import json
    from pathlib import Path

    seen = {}
    for record in sorted(Path(out).glob("samples/*/record.json")):
        try:
            line = json.loads(record.read_text()).get("resolved", {}).get("depth")
        except (OSError, ValueError):
            continue
        if line:
            seen.setdefault(line, None)
    return list(seen)
