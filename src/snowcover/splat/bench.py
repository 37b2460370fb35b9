"""The splat benchmark (``snowcover bench --splat N``): a splat of N Gaussians sampled on
the porch scene (splat/make.py), its sky map and its snow timed, then frames at each
size, as read and snowy, with the sort's share. Each stage is timed ``rounds`` times and
the median kept (the first round compiles the programs, so at least two are run); a
frame is finished (its image read back) before its time is taken."""

from __future__ import annotations

import time

import numpy as np

#: Floaters added to the benchmark's splat (a share of its Gaussians); the fewest Gaussians
#: it is made of.
BENCH_FLOATERS, MIN_GAUSSIANS = 0.02, 100


def bench_splat(count: int, seed: int = 1):
    """A SplatScene of about ``count`` Gaussians on the porch scene (2 % floaters)."""
    import trimesh

    from ..demo.coarse import porch_scene
    from .make import splat_from_scene

    scene = porch_scene()
    area = sum(trimesh.Trimesh(m.positions, m.faces, process=False).area for m in scene.meshes)
    return splat_from_scene(scene, float(np.sqrt(area / (count / (1.0 + BENCH_FLOATERS)))), seed=seed,
                            floaters=BENCH_FLOATERS)


def _median(times: list) -> float:
    return float(np.median(times))


def run(renderer, count: int, sizes, frames: int, params, rounds: int = 3) -> dict:
    """Seconds per stage (medians), drawn by ``renderer`` (a Renderer, resized to each of
    ``sizes`` in turn): ``floaters``, ``upload``, ``sky_map`` (its ``sky_sort`` share),
    ``snow`` (every Gaussian's terms, the discs, the blend), and per size ``frame_clean``,
    ``frame_snowy`` with their ``sort`` shares, ``frames`` of each."""
    from ..camera import Camera, SkyView
    from ..passes import splat as splat_pass
    from . import draw
    from .sky import floaters, sky_map
    from .snow import snow_on

    scene = bench_splat(count)
    g = scene.gaussians
    out = {"gaussians": len(g), "rounds": max(rounds, 2), "map_size": params.map_size, "stages": {}, "sizes": {}}
    stage = {k: [] for k in ("floaters", "upload", "sky_map", "sky_sort", "snow")}
    r, engine = renderer, renderer.engine
    for _ in range(out["rounds"]):
        engine.cache.release()
        t0 = time.perf_counter()
        fl = floaters(g)
        t1 = time.perf_counter()
        buffers = draw._buffers(engine, "splat_gpu", g)
        engine.ctx.finish()
        t2 = time.perf_counter()
        view = SkyView.fit(g.means[~fl], params.direction)
        sky = sky_map(engine.kit, buffers, g, view, params.map_size, ~fl)
        t3 = time.perf_counter()
        m = np.asarray(view.matrix, np.float64)
        splat_pass.order(g.means.astype(np.float64) @ m[2, :3] + m[2, 3])
        t4 = time.perf_counter()
        snow_on(scene, sky, view, fl, params)
        t5 = time.perf_counter()
        for k, v in zip(stage, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)):
            stage[k].append(v)
    out["stages"] = {k: _median(v) for k, v in stage.items()}
    for size in sizes:
        r.resize(tuple(size))
        camera = Camera.orbit(scene, aspect=size[0] / size[1])
        row = {}
        for name, with_snow in (("clean", False), ("snowy", True)):
            r.image(scene, camera, params, snow=with_snow)  # warm: programs, the snow, uploads
            drawn = draw.snow(engine, scene, params).snowy if with_snow else g
            times, sorts = [], []
            for k in range(frames):
                cam = Camera.orbit(scene, azimuth=30.0 + 7.0 * k, aspect=size[0] / size[1])
                t0 = time.perf_counter()
                r.image(scene, cam, params, snow=with_snow)
                times.append(time.perf_counter() - t0)
                v = cam.for_image(scene, size[0] / size[1]).view()
                t1 = time.perf_counter()
                splat_pass.order(-(drawn.means.astype(np.float64) @ v[2, :3] + v[2, 3]), near=0.0)
                sorts.append(time.perf_counter() - t1)
            row[name] = {"seconds": _median(times), "sort": _median(sorts), "gaussians": len(drawn)}
        out["sizes"]["x".join(map(str, size))] = row
    return out


def table(report: dict) -> str:
    """The report as the lines the command prints."""
    s = report["stages"]
    lines = [f"splat of {report['gaussians']:,} Gaussians (median of {report['rounds']} rounds; sky map "
             f"{report['map_size']}² texels)",
             f"  sky: floaters {s['floaters']:.2f} s + upload {s['upload']:.2f} s + map {s['sky_map']:.2f} s "
             f"(its sort {s['sky_sort']:.2f} s) = {s['floaters'] + s['upload'] + s['sky_map']:.2f} s",
             f"  snow on every Gaussian, discs and blend: {s['snow']:.2f} s"]
    for size, row in report["sizes"].items():
        for name in ("clean", "snowy"):
            f = row[name]
            lines.append(f"  frame {size} {name:5s} ({f['gaussians']:,} Gaussians): {f['seconds']:.3f} s "
                         f"({1.0 / f['seconds']:.1f} fps), the sort {f['sort']:.3f} s ({f['sort'] / f['seconds']:.0%})")
    return "\n".join(lines)
