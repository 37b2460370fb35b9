"""``snowcover validate [SCENE]``: the snow's exposure measured against rays cast to the sky.

It measures what ``render`` would draw: the params (``--paper``, ``--params``,
``--snow-dir``), the geometry (``--up``, ``--max-edge``), the instant of a snowfall
(``--timeline``, ``--at``: its pose, its wind and its camera keys) and the control map
(``--control``, multiplying both exposures). It measures the method with the noise off
and the picture a user sees with the noise on (the "as seen" line), whose noise
``--seed`` seeds (the method's figures do not depend on it), and then the products
against the picture from the same camera (snowcover.products).
"""

from __future__ import annotations

from ..errors import ParamError
from . import common

HELP = "measure the snow's exposure against rays cast to the sky"


def add_arguments(p) -> None:
    common.add_scene(p, optional=True, demo=True)
    common.add(p, "up", "unit")
    common.add_size(p, "320x240", "view size")
    common.add(p, *common.ORBIT)
    p.add_argument("--rays", type=int, default=64, metavar="N", help="rays per pixel through the cone (default 64)")
    p.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    p.add_argument("--out", metavar="DIR", help="write error.png, reference.png, ours.png, seen.png, region.png, figures.json")
    common.add(p, *common.SNOW)


def run(args) -> None:
    import json
    import time
    from pathlib import Path

    from .. import outputs, products
    from ..snow import truth

    def preflight():
        if args.rays < 1:
            raise ParamError(f"--rays must be at least 1, not {args.rays}")
        if args.json:
            outputs.check_output(args.json, {".json"})
        if args.out:
            outputs.check_folder(args.out)

    job = common.build(args, preflight)
    camera = job.camera()
    from ..renderer import Renderer

    t0 = time.perf_counter()
    renderer = Renderer(job.size)
    instant = job.instant(renderer.engine)  # the snowfall's steps, timed apart from the measuring
    from ..splat.gaussians import is_splat_scene

    if is_splat_scene(job.scene):  # rays meet the Gaussians as discs; the product is the snowy splat
        from ..splat import truth as splat_truth
        from ..splat.draw import snow

        made = snow(renderer.engine, job.scene, job.params, job.control)
        v = truth.validate(renderer, job.scene, camera, job.params, rays=args.rays, control=job.control,
                           against=splat_truth.discs(job.scene, ~made.floater), control_view=made.view)
        # (without depth: each snow disc lies on its Gaussian, so a pixel shows the Gaussian it covers)
        flat = job.params.replace(inclination_noise=0.0, displacement="off")
        frame = renderer.render(job.scene, camera, flat, control=job.control)
        made = snow(renderer.engine, job.scene, flat, job.control)
        v.figures["products"] = {"splat": splat_truth.export_agreement(frame, camera, job.scene, made)}
    else:
        v = truth.validate(renderer, job.scene, camera, job.params, rays=args.rays, control=job.control,
                           instant=instant)
        v.figures["products"] = products.products(renderer, job.scene, camera, job.params, control=job.control,
                                                  instant=instant)
    measured = time.perf_counter() - t0 - job.simulated_s
    for line in truth.report(v, job.scene.source) + products.report_lines(v.figures["products"]):
        print(line)
    print(job.depth_line())
    if args.json:
        with outputs.atomic_path(Path(args.json)) as tmp:
            tmp.write_text(json.dumps(v.figures, indent=1))
        print(f"wrote {args.json}")
    if args.out:
        print(f"wrote {truth.write(v, args.out)}")
    print(f"{job.simulated()}{measured:.2f} s to draw and cast the rays on {renderer.info['renderer']}, "
          f"{common.in_all():.2f} s in all")
