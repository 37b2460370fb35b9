"""``snowcover export SCENE -o OUT``: the snow-covered scene as a mesh."""

from __future__ import annotations

import time

from ..errors import ParamError
from . import common

HELP = "write the snow-covered scene as a mesh (.glb, .ply, .obj, .usd, .usda, .usdc, .usdz)"


def add_arguments(p) -> None:
    common.add_scene(p)
    p.add_argument("-o", "--output", required=True,
                   help="mesh to write (.glb, .ply, .obj; USD: .usd, .usda, .usdc, .usdz)")
    common.add(p, "up", "unit")
    p.add_argument("--snow-only", action="store_true",
                   help="write the snow layer alone: a closed solid <name>_snow over each mesh that has snow")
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

    out = outputs.check_output(args.output, export.MESH_EXTENSIONS)
    if args.bake is not None and args.snow_only:  # before any work
        raise ParamError("--bake and --snow-only: the snow layer has no texture to bake into; give one")
    job = common.build(args)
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
