"""``snowcover export SCENE -o OUT``: the snow-covered scene as a mesh."""

from __future__ import annotations

import time

from ..errors import ParamError
from . import common

HELP = ("write the snow-covered scene as a mesh (.glb, .ply, .obj, .usd, .usda, .usdc, .usdz), or a splat as "
        "a splat (.ply, .spz, .glb)")


def add_arguments(p) -> None:
    common.add_scene(p)
    p.add_argument("-o", "--output", required=True,
                   help="mesh to write (.glb, .ply, .obj; USD: .usd, .usda, .usdc, .usdz); for a splat, "
                        "the snowy splat (.ply, .spz, .glb with KHR_gaussian_splatting)")
    common.add(p, "up", "unit")
    p.add_argument("--snow-only", action="store_true",
                   help="write the snow layer alone: a closed solid <name>_snow over each mesh that has snow "
                        "(a splat: the snow Gaussians alone)")
    p.add_argument("--bake", nargs="?", type=int, const=0, default=None, metavar="TEXELS",
                   help="bake the per-pixel snow into each mesh's texture (GLB, USD; an xatlas atlas for "
                        "meshes without uvs) instead of vertex colours, TEXELS a side (default: the "
                        "mesh's texture's size, else 1024); coverage textures go beside the file")
    p.add_argument("--write-up", choices=("y", "z"), default=None,
                   help="the up axis of the written file (default: --up); Blender's PLY importer "
                        "takes z as up")
    common.add(p, *common.SNOW)


def run(args) -> None:
    from .. import export, outputs
    from ..progress import plural

    from ..splat.gaussians import is_splat_scene
    from ..formats.splat import SPLAT_EXTENSIONS

    out = outputs.check_output(args.output, set(export.MESH_EXTENSIONS) | set(SPLAT_EXTENSIONS))
    if args.bake is not None and args.snow_only:  # before any work
        raise ParamError("--bake and --snow-only: the snow layer has no texture to bake into; give one")
    job = common.build(args)
    if is_splat_scene(job.scene):
        return export_splat(args, job, out)
    outputs.check_output(args.output, export.MESH_EXTENSIONS)
    from ..engine import Engine

    with Engine() as engine:  # no picture: the maps and the per-vertex snow alone
        instant = job.instant(engine)
        counts = export.export(engine, job.scene, out, job.params, control=job.control, snow_only=args.snow_only,
                               up=args.up, instant=instant, write_up=args.write_up, bake=args.bake)
        notes = job.notes(engine)
    done = time.perf_counter() - job.simulated_s  # the snowfall's steps are timed apart
    skirts = f", {counts['skirts']:,} of them the steps of the snow at creases" if counts["skirts"] else ""
    print(f"wrote {out} ({plural(counts['meshes'], 'mesh', 'meshes')}, {plural(counts['vertices'], 'vertex', 'vertices')}, "
          f"{plural(counts['triangles'], 'triangle')}{skirts}; {job.simulated()}{done - job.loaded_at:.2f} s to load "
          f"and export, {common.in_all():.2f} s in all)")
    print("\n".join(notes))
    if counts.get("baked"):
        print(f"wrote {counts['coverage']} (the snow coverage of {plural(counts['baked'], 'baked texture')})")


def export_splat(args, job, out) -> None:
    """``export`` of a splat: the snowy splat in the format ``out`` names (formats/splat.py)."""
    from .. import outputs
    from ..engine import Engine
    from ..splat.draw import snow
    from ..formats.splat import SPLAT_EXTENSIONS, write_splat

    outputs.check_output(out, SPLAT_EXTENSIONS)
    for option, given in (("--bake", args.bake is not None), ("--write-up", args.write_up is not None),
                          ("--timeline", getattr(args, "timeline", None) is not None)):
        if given:
            raise ParamError(f"{option} is for meshes: a splat is written in its own file's axes, snowed at one depth")
    with Engine() as engine:
        made = snow(engine, job.scene, job.params, job.control)
        counts = write_splat(job.scene, made, out, snow_only=args.snow_only)
    beside = f"; its coverage in {counts['sidecar']} (SPZ has no field for it)" if counts["sidecar"] else ""
    print(f"wrote {out} ({counts['gaussians']:,} Gaussians: {counts['input']:,} of the splat, {counts['snow']:,} of "
          f"snow{beside}; {time.perf_counter() - job.loaded_at:.2f} s to load, snow and write, "
          f"{common.in_all():.2f} s in all)")
    print(job.depth_line())
