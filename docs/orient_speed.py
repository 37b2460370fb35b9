"""Scans with broken winding: which way they come out, and how fast, against trimesh's fix_normals.

Run from the repository root:  .venv/bin/python docs/orient_speed.py
Prints markdown tables. Not a test: it measures. Needs ../shared/scenes and embreex.

"before" is ``orient(..., open_pieces="vote")``: the code before visibility.py (open pieces
along the file's normals, else the majority of their area), the same faces as the old
orient.py gives. "ours" is the default. trimesh's ``repair.fix_normals`` on a mesh that is
not watertight only makes the winding consistent, by a walk from one face of each piece,
so its outward is whichever side that face had. "facing out" is the share of the area
wound as in the undamaged file (whose outward fix_normals leaves as it is).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from snowcover.geometry import visibility
from snowcover.geometry.orient import orient

SCENES = Path(__file__).resolve().parents[2] / "shared" / "scenes"
SCANS = ("bunny_stanford_16k.ply", "bunny_stanford_69k.obj", "teapot_newell.obj", "armadillo_29k.obj",
         "terrain_mountain.obj")
DAMAGE = ("cut open, 60 % flipped", "split, patches flipped", "split, each piece's majority flipped",
          "split, one piece mostly inside out", "split, inside out throughout")
#: Holes cut (count, radius as a share of the bounding diagonal); bands cut along three
#: planes through the centre (half-width, share of the diagonal); patches flipped.
HOLES, HOLE_RADIUS, BAND = 12, 0.04, 0.006
PATCHES, PATCHES_FLIPPED = 160, 96
REPEATS = 3  # ours and before: the best of this many runs, seconds


def _scan(name):
    m = trimesh.load(SCENES / name, force="mesh")
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def _pieces(v, f):
    t = trimesh.Trimesh(v, f, process=False)
    t.merge_vertices()
    a, b = t.face_adjacency.T
    return connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(len(f), len(f))), directed=False)[1]


def damaged(name, kind, seed=3):
    """(vertices, clean faces, damaged faces): as tests/geometry/test_orient.py damages its scans."""
    rng = np.random.default_rng(seed)
    v, f = _scan(name)
    centre = v[f].mean(axis=1)
    diagonal = np.linalg.norm(v.max(axis=0) - v.min(axis=0))
    keep = cKDTree(centre[rng.choice(len(f), HOLES, replace=False)]).query(centre)[0] > HOLE_RADIUS * diagonal
    if kind != DAMAGE[0]:
        keep &= (np.abs(centre - v.mean(axis=0)) > BAND * diagonal).all(axis=1)
    f, centre = f[keep], centre[keep]
    if kind == DAMAGE[0]:
        flip = rng.random(len(f)) < 0.6
    elif kind == DAMAGE[1]:
        patch = cKDTree(centre[rng.choice(len(f), PATCHES, replace=False)]).query(centre)[1]
        flip = np.isin(patch, rng.choice(PATCHES, PATCHES_FLIPPED, replace=False))
    elif kind == DAMAGE[4]:
        flip = np.ones(len(f), bool)
    else:
        piece = _pieces(v, f)
        flip = rng.random(len(f)) < 0.7
        if kind == DAMAGE[3]:
            flip = (rng.random(len(f)) < 0.9) & (piece == np.bincount(piece).argmax())
    bad = f.copy()
    bad[flip] = bad[flip][:, ::-1]
    return v, f, bad


def facing(v, clean, faces, v_faces=None):
    """Share of the area whose faces face as in ``clean`` (the same rows)."""
    w = v if v_faces is None else v_faces
    a = np.cross(v[clean[:, 1]] - v[clean[:, 0]], v[clean[:, 2]] - v[clean[:, 0]])
    b = np.cross(w[faces[:, 1]] - w[faces[:, 0]], w[faces[:, 2]] - w[faces[:, 0]])
    area = np.linalg.norm(a, axis=1)
    return float(area[np.einsum("ij,ij->i", a, b) > 0].sum() / area.sum())


def best(fn):
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, min(times)


def scans_table():
    print("| scan | damage | faces | pieces | before: facing out, s | ours: facing out, s | "
          "trimesh fix_normals: facing out, s | ours vs fix_normals: same winding | ours faster |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in SCANS:
        if not (SCENES / name).is_file():
            continue
        for kind in DAMAGE:
            v, clean, bad = damaged(name, kind)
            ours, t_ours = best(lambda: orient(v, bad))
            before, t_before = best(lambda: orient(v, bad, open_pieces="vote"))
            t = trimesh.Trimesh(v, bad, process=False)
            t0 = time.perf_counter()
            trimesh.repair.fix_normals(t)
            t_trimesh = time.perf_counter() - t0
            tri = np.asarray(t.faces)
            print(f"| {name} | {kind} | {len(bad)} | {_pieces(v, bad).max() + 1} "
                  f"| {facing(v, clean, before.faces):.1%}, {t_before:.2f} | {facing(v, clean, ours.faces):.1%}, "
                  f"{t_ours:.2f} | {facing(v, clean, tri):.1%}, {t_trimesh:.2f} | {facing(v, ours.faces, tri):.1%} "
                  f"| {t_trimesh / t_ours:.1f}× |")


def _terrain(cells=24, size=6.0, bump=0.4):
    x = np.linspace(-size / 2, size / 2, cells + 1)
    gx, gz = np.meshgrid(x, x, indexing="ij")
    v = np.column_stack([gx.ravel(), (bump * np.sin(gx * 1.3) * np.cos(gz * 0.9)).ravel(), gz.ravel()])
    i = np.arange(cells)[:, None] * (cells + 1) + np.arange(cells)[None, :]
    a, b, c, d = i, i + cells + 1, i + cells + 2, i + 1
    return trimesh.Trimesh(v, np.concatenate([np.stack([a, d, b], -1).reshape(-1, 3),
                                              np.stack([b, d, c], -1).reshape(-1, 3)]), process=False)


def _shapes():
    """(name, trimesh mesh wound as meant, faces of it to turn, a tenth of the rest flipped)."""
    rng = np.random.default_rng(5)
    room = trimesh.creation.box(extents=(4.0, 3.0, 4.0)).subdivide().subdivide()
    room = trimesh.Trimesh(room.vertices, room.faces[room.triangles_center[:, 1] < 1.49][:, ::-1])
    s = trimesh.creation.icosphere(3)
    bowl = trimesh.Trimesh(s.vertices, s.faces[s.triangles_center[:, 1] < 0][:, ::-1])
    ground = _terrain(20, 4.0, 0.0)
    ground.vertices[:, 1] = 0.02 * np.sin(ground.vertices[:, 0] * 7.0) * np.cos(ground.vertices[:, 2] * 5.0)
    block = trimesh.creation.box(extents=(3.5, 1.0, 3.5))
    block.apply_translation([0.0, 0.6, 0.0])
    covered = trimesh.util.concatenate([ground, block])
    flat = _terrain(12, 6.0, 0.0)
    roof = trimesh.creation.box(extents=(3.0, 0.2, 6.0))
    roof.apply_translation([1.5, 2.5, 0.0])
    half_roofed = trimesh.util.concatenate([flat, roof])
    bunny = trimesh.load(SCENES / "bunny_stanford_69k.obj", force="mesh") if (SCENES / "bunny_stanford_69k.obj").is_file() else None
    out = [("open room wound facing in (floor up), 10 % flipped", room, 0.1, None),
           ("bowl, inside up, 10 % flipped", bowl, 0.1, None),
           ("terrain, 80 % flipped", _terrain(), 0.8, None),
           ("bumpy ground 80 % flipped under a box covering most of it", covered, 0.8, len(ground.faces)),
           ("flat ground 80 % flipped, half under a roof", half_roofed, 0.8, len(flat.faces))]
    if bunny is not None:
        c = bunny.triangles_center
        halves = trimesh.Trimesh(bunny.vertices, bunny.faces[np.abs(c[:, 1] - bunny.bounds.mean(axis=0)[1]) > 0.004])
        out.append(("bunny cut in two halves, 70 % flipped", halves, 0.7, None))
    for name, mesh, share, first in out:
        f = mesh.faces.copy()
        n = len(f) if first is None else first
        turn = rng.random(n) < share
        head = f[:n]
        head[turn] = head[turn][:, ::-1]
        yield name, mesh, f


def directions_table():
    print("| shape | before (vote) | sky, cosine-weighted (ours) | whole sphere, uniform |")
    print("|---|---|---|---|")
    for name, mesh, bad in _shapes():
        v, clean = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        cells = [facing(v, clean, orient(v, bad, open_pieces="vote").faces),
                 facing(v, clean, orient(v, bad).faces), facing(v, clean, orient(v, bad, up=None).faces)]
        print(f"| {name} | " + " | ".join(f"{c:.0%}" for c in cells) + " |")


def clean_table():
    print("| file (clean, as shipped) | faces | before, s | ours, s | faces turned (ours) |")
    print("|---|---|---|---|---|")
    for p in sorted(SCENES.iterdir()):
        if p.suffix.lower() not in (".obj", ".ply", ".glb"):
            continue
        for m in trimesh.load(p, force="scene").dump():
            v, f = np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.int64)
            ours, t_ours = best(lambda: orient(v, f))
            _, t_before = best(lambda: orient(v, f, open_pieces="vote"))
            label = p.name if len(trimesh.load(p, force="scene").geometry) == 1 else f"{p.name}: {m.metadata.get('name', '')}"
            print(f"| {label} | {len(f)} | {t_before:.3f} | {t_ours:.3f} | {ours.turned} |")


if __name__ == "__main__":
    if not SCENES.is_dir() or not visibility.available():
        raise SystemExit(f"needs {SCENES} and embreex (pip install 'snowcover[truth]')")
    print("### Damaged scans: facing out as the undamaged file, and seconds\n")
    scans_table()
    print("\n### Which directions the rays come from (share of the area facing as meant)\n")
    directions_table()
    print("\n### Clean files: nothing turned, no rays cast (seconds for orient alone)\n")
    clean_table()
