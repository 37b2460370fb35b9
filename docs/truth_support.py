"""Before/after tables of the support-width limit (issue 21 item 1), in markdown.

Run from the repository root:
    .venv/bin/python docs/truth_support.py [--base /tmp/base/src] [--bench 3]
It measures each tree of sources in a process of its own (before: ``--base``, a checkout of
the code before the change; after: this checkout's src/) and prints the tables side by
side: box tops as exporters write them, round bars from 2 cm to 2 m, the ash tree's twigs
and limbs (../shared/scenes, skipped when absent), a snowfall that parks a car under a
roof, and with ``--bench N`` the cost: N pairs of ``snowcover bench --variants full,moving
--sizes 600x600,900x900 --frames 20``, old and new taking turns.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "scenes"
ASH = SHARED / "tree_ez_ash_large_branches.ply"
CAR_M, GROUND_M = (1.6, 1.0, 1.0), 16.0     # the car and the ground it stands on
DIAMETERS_M = (0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0)
RATE_M_PER_H = 0.05                          # the snowfall's rate
QUIET = dict(exposure_noise=0.0, inclination_noise=0.0)


# --- scenes (public API only, so both trees run them) --------------------------------------------
def _ground(size):
    import trimesh
    from snowcover import Mesh, Scene
    from snowcover.geometry.refine import subdivide

    g = trimesh.creation.box(extents=(size, 0.1, size))
    g.apply_translation([0.0, -0.05, 0.0])
    return subdivide(Scene([Mesh(g.vertices, g.faces, name="ground")]), size / 8).meshes[0]


def _box(kind, at=(0.0, 0.0, 0.0)):
    import trimesh
    from snowcover import Mesh
    from snowcover.geometry.normals import AUTO_SMOOTH_DEG, FLAT_DEG, crease_normals

    b = trimesh.creation.box(extents=CAR_M)
    b.apply_translation(np.add(at, [0.0, CAR_M[1] / 2, 0.0]))
    if kind == "averaged":
        return Mesh(b.vertices, b.faces, normals=b.vertex_normals, name="box")
    v, f, crease = b.vertices, b.faces, FLAT_DEG
    if kind == "subdivided":
        for _ in range(3):
            v, f = trimesh.remesh.subdivide(v, f)
        crease = AUTO_SMOOTH_DEG
    source, faces, normals = crease_normals(v, f, crease)
    return Mesh(np.asarray(v)[source], faces, normals=normals, name="box")


def _bars():
    import trimesh
    from snowcover import Mesh, Scene

    meshes, z = [], -5.0
    for d in DIAMETERS_M:
        c = trimesh.creation.cylinder(radius=d / 2, height=3.0, sections=32)
        c.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        z += max(d, 0.3) / 2 + 0.4
        c.apply_translation([0.0, 2.0, z])
        z += max(d, 0.3) / 2
        meshes.append(Mesh(c.vertices, c.faces, name=f"bar {d:g}"))
    return Scene(meshes + [_ground(12.0)])


def _depth(vs, thickness):
    return thickness * np.linalg.norm(vs.offset, axis=1)


def _branch_diameters(path, positions):
    """The diameter of the EZ-Tree branch ring (vertices joined by consecutive indices)
    nearest each point."""
    import trimesh
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    raw = trimesh.load(path, process=False)
    v, f = np.asarray(raw.vertices), np.asarray(raw.faces)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = e[np.abs(e[:, 0] - e[:, 1]) == 1]
    k, ring = connected_components(coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(v),) * 2),
                                   directed=False)
    count = np.bincount(ring, minlength=k)
    centre = np.stack([np.bincount(ring, v[:, i], minlength=k) for i in range(3)], 1) / count[:, None]
    radius = np.bincount(ring, np.linalg.norm(v - centre[ring], axis=1), minlength=k) / count
    return 2.0 * radius[ring][cKDTree(v).query(positions)[1]]


# --- the figures of one tree of sources ----------------------------------------------------------
def figures() -> dict:
    import trimesh
    from snowcover import Mesh, Renderer, Scene, SnowParams, load
    from snowcover.snow import derive
    from snowcover.snowfall.fall import Snowfall
    from snowcover.snowfall.timeline import Timeline
    from snowcover.snow.skydata import sky_coordinates

    r = Renderer((64, 48))
    out = {"boxes": {}, "bars": {}}
    for kind in ("averaged", "flat", "subdivided"):
        scene = Scene([_box(kind), _ground(GROUND_M)])
        row = {}
        for support in ("paper", "width"):
            params = SnowParams(support=support, **QUIET)
            t = derive.thickness(scene, params)
            box, ground = r.engine.vertex_snow(scene, params)
            g = scene.meshes[1]
            open_depth = float(np.median(_depth(ground, t)[(np.abs(g.positions[:, 0]) > 4) & (g.normals[:, 1] > 0.99)]))
            m = scene.meshes[0]
            top = (m.positions[:, 1] > CAR_M[1] - 1e-4) & (m.normals[:, 1] > 0.5)
            d = _depth(box, t)[top]
            row[support] = {"min": float(d.min() / open_depth), "median": float(np.median(d) / open_depth),
                            "open_m": open_depth, "vertices": int(len(m.positions))}
        out["boxes"][kind] = row
    scene = _bars()
    params = SnowParams(**QUIET)
    t = derive.thickness(scene, params)
    out["bars_thickness_m"] = t
    for d, mesh, vs, p in zip(DIAMETERS_M, scene.meshes, r.engine.vertex_snow(scene, params),
                              r.engine.vertex_snow(scene, params.replace(support="paper"))):
        top = (mesh.normals[:, 1] > 0.9) & (vs.snow > 0.9)
        out["bars"][str(d)] = {"max_over_d": float(_depth(vs, t).max() / d),
                               "paper_max_over_d": float(_depth(p, t).max() / d),
                               "top_min_over_t": float(_depth(vs, t)[top].min() / t) if top.any() else None}
    # a snowfall: the car an hour in the open, then under a roof
    roof = trimesh.creation.box(extents=(3.0, 0.1, 3.0))
    roof.apply_translation([3.0, 2.5, 0.0])
    scene = Scene([_ground(12.0), _box("flat", at=(-3.0, 0.0, 0.0)), Mesh(roof.vertices, roof.faces, name="roof")])
    keys = [{"t_h": 0.0, "translate": [0, 0, 0]}, {"t_h": 1.0, "translate": [0, 0, 0]},
            {"t_h": 1.1, "translate": [6, 0, 0]}]
    tl = Timeline.from_dict({"duration_h": 2.0, "rate_m_per_h": RATE_M_PER_H, "cover_h": 0.5, "step_h": 0.02,
                             "move": [{"mesh": "box", "keys": keys}]})
    fall = Snowfall(scene, tl, SnowParams(**QUIET))
    fall.run(r.engine, 2.0)
    car = scene.meshes[1]
    top = (car.positions[:, 1] > CAR_M[1] - 1e-4) & (car.normals[:, 1] > 0.5)
    inst = fall.instant()
    depth = np.minimum(RATE_M_PER_H * inst.exposure_time[1], inst.depth_limit[1])[top]
    out["snowfall"] = {"min_m": float(depth.min()), "median_m": float(np.median(depth)), "open_m": RATE_M_PER_H}
    if ASH.is_file():
        out["ash"] = _ash(r, load(ASH), SnowParams, derive, sky_coordinates, trimesh)
    out["probe_ms"] = _probe_cost(r, SnowParams)
    r.release()
    return out


def _probe_cost(r, SnowParams, reps=12) -> dict:
    """Median CPU time of this thread (llvmpipe runs vertex shaders on it; other load on
    the machine counts less than in wall time) to make the bench scene's occlusion map and
    per-vertex snow again, with the support limit and without, taking turns."""
    import time

    from snowcover.bench import bench_scene, standin_mesh

    scene = bench_scene(standin_mesh())
    times = {"width": [], "paper": []}
    for k in range(reps + 1):
        for support in times:
            params = SnowParams(support=support)
            r.engine.invalidate_sky()
            start = time.thread_time()
            r.engine.vertex_snow(scene, params)
            r.ctx.finish()
            if k:  # the first round compiles
                times[support].append((time.thread_time() - start) * 1000.0)
    return {k: float(np.median(v)) for k, v in times.items()}


def _ash(r, scene, SnowParams, derive, sky_coordinates, trimesh) -> dict:
    mesh = scene.meshes[0]
    tm = trimesh.Trimesh(mesh.positions, mesh.faces, process=False)
    width = trimesh.proximity.thickness(tm, mesh.positions.astype(np.float64), normals=mesh.normals, method="ray")
    diameter = _branch_diameters(ASH, mesh.positions)
    out = {}
    for support in ("paper", "width"):
        params = SnowParams(support=support, slide="paper")
        t = derive.thickness(scene, params)
        vs = r.engine.vertex_snow(scene, params)[0]
        depth = _depth(vs, t)
        snowy = (vs.snow > 0.5) & np.isfinite(width) & (width > 0)
        ratio = depth[snowy] / width[snowy]
        sky = r.engine.sky_map(scene, params).data()
        coords = sky_coordinates(sky, mesh.positions.astype(np.float64))
        size = sky.depth.shape[0]
        texel = np.clip((coords[:, :2] * size).astype(int), 0, size - 1)
        off = np.abs(sky.depth[texel[:, 1], texel[:, 0]] - coords[:, 2]) * sky.depth_range
        seen = off <= 3 * max(sky.extent) / size  # within three texels of depth of what the sky sees
        limbs = seen & (vs.snow > 0.5) & (diameter >= t)
        kept = np.minimum(depth[limbs], t * vs.snow[limbs]) / (t * vs.snow[limbs])
        out[support] = {"thickness_m": t, "snowy": int(snowy.sum()), "median": float(np.median(ratio)),
                        "p95": float(np.percentile(ratio, 95)), "deeper": float(np.mean(ratio > 1.0)),
                        "limbs": int(limbs.sum()), "limbs_kept_median": float(np.median(kept)),
                        "limbs_kept_06": float(np.mean(kept >= 0.6))}
    return out


# --- the tables ------------------------------------------------------------------------------------
def _run(src: str) -> dict:
    env = dict(os.environ, PYTHONPATH=src)
    done = subprocess.run([sys.executable, __file__, "--figures"], env=env, capture_output=True, text=True,
                          check=True, cwd=ROOT)
    return json.loads(done.stdout.strip().splitlines()[-1])


def tables(before: dict, after: dict) -> None:
    print("### Box tops (a 1.6 x 1.0 x 1.0 m car on a 16 m ground, noise off): top depth / open ground's\n")
    print("| box as written | vertices | paper: min | before: min, median | after: min, median |")
    print("|---|---|---|---|---|")
    for kind, label in (("averaged", "8 shared, averaged normals"), ("flat", "24, flat normals"),
                        ("subdivided", "subdivided 3x, creased")):
        b, a = before["boxes"][kind], after["boxes"][kind]
        print(f"| {label} | {a['width']['vertices']} | {a['paper']['min']:.0%} | {b['width']['min']:.0%}, "
              f"{b['width']['median']:.0%} | {a['width']['min']:.0%}, {a['width']['median']:.0%} |")
    print(f"\nOpen ground: {after['boxes']['flat']['width']['open_m']:.3f} m (the scene's thickness).\n")
    t = after["bars_thickness_m"]
    print(f"### Round bars 3 m long, 2 m up (thickness T = {t:.3f} m, noise off)\n")
    print("| diameter | paper: deepest / d | before: deepest / d | after: deepest / d "
          "| before: top's shallowest / T | after: top's shallowest / T |")
    print("|---|---|---|---|---|---|")
    for d in DIAMETERS_M:
        b, a = before["bars"][str(d)], after["bars"][str(d)]
        f = lambda x: "-" if x is None else f"{x:.2f}"
        print(f"| {d:g} m | {a['paper_max_over_d']:.2f} | {b['max_over_d']:.2f} | {a['max_over_d']:.2f} "
              f"| {f(b['top_min_over_t'])} | {f(a['top_min_over_t'])} |")
    s_b, s_a = before["snowfall"], after["snowfall"]
    print(f"\n### Snow in time: the car an hour in the open, then under a roof (r x 1 h = {s_a['open_m']:.3f} m)\n")
    print("| | top's depth under the roof: min | median |\n|---|---|---|")
    print(f"| before | {s_b['min_m']:.4f} m | {s_b['median_m']:.4f} m |\n| after | {s_a['min_m']:.4f} m | "
          f"{s_a['median_m']:.4f} m |")
    pb, pa = before["probe_ms"], after["probe_ms"]
    print("\n### The probe's own cost: the bench scene's map and per-vertex snow made again (CPU ms of the "
          "drawing thread, medians of 12)\n")
    print("| | support = paper | support = width | the probe |\n|---|---|---|---|")
    for run, p in (("before", pb), ("after", pa)):
        print(f"| {run} | {p['paper']:.1f} | {p['width']:.1f} | +{p['width'] - p['paper']:.1f} |")
    if "ash" in after and "ash" in before:
        print("\n### The ash tree's branches (tree_ez_ash_large_branches.ply, slide = paper)\n")
        print("| run | support | thickness | vertices with snow | depth / width: median | 95th percentile "
              "| deeper than wide | limbs >= T seen from the sky | their depth / T f_p: median | share >= 0.6 |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for run, figs in (("before", before["ash"]), ("after", after["ash"])):
            for support in ("paper", "width"):
                f = figs[support]
                print(f"| {run} | {support} | {f['thickness_m']:.2f} m | {f['snowy']} | {f['median']:.2f} | "
                      f"{f['p95']:.2f} | {f['deeper']:.1%} | {f['limbs']} | {f['limbs_kept_median']:.2f} | "
                      f"{f['limbs_kept_06']:.0%} |")


def bench(pairs: int, base: str) -> None:
    argv = [sys.executable, "-m", "snowcover.cli", "bench", "--variants", "full,moving", "--sizes", "600x600,900x900",
            "--frames", "20", "--json"]
    runs = {"before": [], "after": []}
    for k in range(pairs):
        for name, src in (("before", base), ("after", str(ROOT / "src"))):
            path = Path(f"/tmp/truth_support_bench_{name}_{k}.json")
            subprocess.run(argv + [str(path)], env=dict(os.environ, PYTHONPATH=src), check=True, cwd=ROOT,
                           capture_output=True)
            runs[name].append({(r["size"], r["variant"]): r for r in json.loads(path.read_text())["results"]})
    print(f"\n### Cost: `snowcover bench --variants full,moving`, {pairs} pairs taking turns (medians)\n")
    print("| size | before: step ms | after: step ms | after / before | before: moving / full "
          "| after: moving / full |")
    print("|---|---|---|---|---|---|")
    for size in ("600x600", "900x900"):
        med = lambda name, v, key: float(np.median([r[(size, v)]["ms"][key] for r in runs[name]]))
        ratio = lambda name: float(np.median([r[(size, "moving")]["ms"]["frame"] / r[(size, "full")]["ms"]["frame"]
                                              for r in runs[name]]))
        b, a = med("before", "moving", "sky"), med("after", "moving", "sky")
        print(f"| {size} | {b:.1f} | {a:.1f} | {a / b:.2f} | {ratio('before'):.2f} | {ratio('after'):.2f} |")
    print("\n(step: one snowfall step of the moving variant, the occlusion map and every vertex's snow "
          "made again; `bench`'s 'sky' column.)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figures", action="store_true", help="print this tree's figures as JSON (internal)")
    ap.add_argument("--base", default="/tmp/base/src", help="the sources before the change")
    ap.add_argument("--bench", type=int, default=0, metavar="N", help="also N pairs of bench runs")
    args = ap.parse_args()
    if args.figures:
        print(json.dumps(figures()))
        return
    tables(_run(args.base), _run(str(ROOT / "src")))
    if args.bench:
        bench(args.bench, args.base)


if __name__ == "__main__":
    main()
