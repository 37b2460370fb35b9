"""The support-width limit (SnowParams.support = width) follows the surface the snow lies on,
seen from the sky: box tops as exporters write them, round bars from twig to trunk, the ash
tree's limbs and twigs, and a snowfall that moves a car under a roof. (The twig-and-roof
scene and the GPU/CPU check on it are in test_truth.py.)"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from helpers import RATE, make_timeline
from snowcover import Mesh, Scene, SnowParams, load
from snowcover.snow import derive
from snowcover.params import DEFAULT_SNOW_DEPTH_M
from snowcover.geometry.normals import AUTO_SMOOTH_DEG, FLAT_DEG, crease_normals
from snowcover.geometry.refine import subdivide
from snowcover.snowfall.fall import Snowfall
from snowcover.snow.skydata import sky_coordinates
from helpers import SHARED_SCENES

SCENES = SHARED_SCENES
ASH = SCENES / "tree_ez_ash_large_branches.ply"
#: The ash's snow depth, a share of its radius (its file's unit is not metres).
TWIG_SNOW_SHARE = 0.015
#: No noise: open flat ground has f_p = 1 exactly, so depths compare sharply.
QUIET = dict(exposure_noise=0.0, inclination_noise=0.0)
#: The car of the issue: 1.6 x 1.0 x 1.0 m, on a 16 m ground (the scene's thickness 0.17 m).
CAR_M, GROUND_M = (1.6, 1.0, 1.0), 16.0


def _ground(size=GROUND_M, y=0.0):
    g = trimesh.creation.box(extents=(size, 0.1, size))
    g.apply_translation([0.0, y - 0.05, 0.0])
    return subdivide(Scene([Mesh(g.vertices, g.faces, name="ground")]), size / 8).meshes[0]


def _box_as_written(kind: str, extents=CAR_M, at=(0.0, 0.0, 0.0)) -> Mesh:
    """A box as files bring it: 8 shared vertices with averaged normals, 24 with flat
    normals, or subdivided three times and loaded without normals (creased at 30°)."""
    b = trimesh.creation.box(extents=extents)
    b.apply_translation(np.add(at, [0.0, extents[1] / 2, 0.0]))
    if kind == "averaged":
        return Mesh(b.vertices, b.faces, normals=b.vertex_normals, name="box")
    v, f, crease = b.vertices, b.faces, FLAT_DEG
    if kind == "subdivided":
        for _ in range(3):
            v, f = trimesh.remesh.subdivide(v, f)
        crease = AUTO_SMOOTH_DEG
    source, faces, normals = crease_normals(v, f, crease)
    return Mesh(np.asarray(v)[source], faces, normals=normals, name="box")


def _depth(vs, thickness):
    return thickness * np.linalg.norm(vs.offset, axis=1)


# --- box tops -------------------------------------------------------------------------------------
@pytest.mark.parametrize("path", ["gpu", "readback"])
@pytest.mark.parametrize("kind", ["averaged", "flat", "subdivided"])
def test_a_box_top_as_exporters_write_it_holds_the_open_grounds_depth_to_its_edges(r, kind, path):
    box = _box_as_written(kind)
    if kind == "flat":
        assert len(box.positions) == 24
    scene = Scene([box, _ground()])
    params = SnowParams(vertex_snow=path, **QUIET)
    t = derive.thickness(scene, params)
    assert t == pytest.approx(DEFAULT_SNOW_DEPTH_M)  # (metres assumed: a ground 12 m across)
    vs, ground = r.engine.vertex_snow(scene, params)
    surface = r.engine.snow_surface(scene, params)  # (the vertices the snow is per vertex of)
    box, g = surface.meshes
    far = (np.abs(g.positions[:, 0]) > 4.0) & (g.normals_for_snow[:, 1] > 0.99)
    open_depth = np.median(_depth(ground, t)[far])
    assert open_depth == pytest.approx(t, rel=1e-3)
    top = (box.positions[:, 1] > CAR_M[1] - 1e-4) & (box.normals_for_snow[:, 1] > 0.5)
    assert top.sum() >= 4
    # the limit leaves every top vertex, corners included, at least 90 % of the ground's depth
    assert vs.limit[top].min() >= 0.9 * open_depth
    # and so does the snow: the averaged box's corners take their inclination from the top's
    # own face (its crease split: geometry/creases.py), not from their normals leaning 54.7°
    assert _depth(vs, t)[top].min() >= 0.9 * open_depth
    if kind == "averaged":  # the paper's way (the mesh as given) keeps the file's leaning corners
        paper = r.engine.vertex_snow(scene, params.replace(crease_deg=180.0))[0]
        assert _depth(paper, t)[:8][box.positions[:8, 1] > CAR_M[1] - 1e-4].min() < 0.85 * open_depth


# --- round bars -----------------------------------------------------------------------------------
DIAMETERS_M = (0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0)


def _bars():
    """Horizontal cylinders of DIAMETERS_M, 3 m long, 2 m above a 12 m ground."""
    meshes, z = [], -5.0
    for d in DIAMETERS_M:
        c = trimesh.creation.cylinder(radius=d / 2, height=3.0, sections=32)
        c.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        z += max(d, 0.3) / 2 + 0.4
        c.apply_translation([0.0, 2.0, z])
        z += max(d, 0.3) / 2
        meshes.append(Mesh(c.vertices, c.faces, name=f"bar {d:g} m"))
    return Scene(meshes + [_ground(12.0)])


@pytest.mark.parametrize("path", ["gpu", "readback"])
def test_round_bars_hold_their_width_when_thin_and_the_full_depth_when_wide(r, path):
    scene = _bars()
    params = SnowParams(vertex_snow=path, **QUIET)
    t = derive.thickness(scene, params)
    limited = r.engine.vertex_snow(scene, params)
    paper = r.engine.vertex_snow(scene, params.replace(support="paper"))
    for d, mesh, vs, p in zip(DIAMETERS_M, r.engine.snow_surface(scene, params).meshes, limited, paper):
        if d < t:  # thin: no deeper than about its width (the paper's is a roof's load)
            assert _depth(p, t).max() > 1.2 * d
            assert _depth(vs, t).max() <= 1.2 * d, d
        else:  # wider than the snow is deep: the top holds at least 0.6 of the depth
            top = (mesh.normals_for_snow[:, 1] > 0.9) & (vs.snow > 0.9)
            assert top.sum() >= 6
            assert _depth(vs, t)[top].min() >= 0.6 * t, d


def test_the_gpu_and_the_cpu_measure_the_same_widths_on_boxes_and_bars(r):
    scene = Scene([_box_as_written("averaged", at=(-3.0, 0.0, 3.0)), _box_as_written("flat", at=(3.0, 0.0, 3.0))]
                  + _bars().meshes)
    params = SnowParams(**QUIET)
    gpu = np.concatenate([v.limit for v in r.engine.vertex_snow(scene, params)])
    cpu = np.concatenate([v.limit for v in r.engine.vertex_snow(scene, params.replace(vertex_snow="readback"))])
    finite = np.isfinite(gpu) & (gpu < 10.0)  # (the slope's holding depth alone is tens of metres)
    assert finite.sum() > 100
    same = np.isclose(gpu, cpu, rtol=1e-5) | (np.isinf(gpu) & np.isinf(cpu))
    assert same.mean() > 0.995


def test_vertices_without_snow_are_not_measured(r):
    scene = _bars()
    for vs in r.engine.vertex_snow(scene, SnowParams(slide="paper", **QUIET)):
        assert (vs.snow == 0).sum() > 10
        assert np.all(np.isinf(vs.limit[vs.snow == 0]))
        assert np.isfinite(vs.limit[vs.snow > 0]).any() or vs.snow.max() > 0


# --- snow in time ---------------------------------------------------------------------------------
def test_a_car_that_stood_an_hour_in_the_open_keeps_its_snow_under_a_roof(r):
    """The limit a snowfall records is the one it measured while the snow fell: a
    12-triangle car (flat normals) parked under a roof after an hour keeps r x 1 h."""
    roof = trimesh.creation.box(extents=(3.0, 0.1, 3.0))
    roof.apply_translation([3.0, 2.5, 0.0])
    scene = Scene([_ground(12.0), _box_as_written("flat", at=(-3.0, 0.0, 0.0)),
                   Mesh(roof.vertices, roof.faces, name="roof")], source="<car>")
    moves = [{"mesh": "box", "keys": [{"t_h": 0.0, "translate": [0, 0, 0]}, {"t_h": 1.0, "translate": [0, 0, 0]},
                                      {"t_h": 1.1, "translate": [6, 0, 0]}]}]
    params = SnowParams(**QUIET)
    fall = Snowfall(scene, make_timeline(move=moves), params)
    fall.run(r, 2.0)
    car = scene.meshes[1]
    top = (car.positions[:, 1] > CAR_M[1] - 1e-4) & (car.normals[:, 1] > 0.5)
    instant = fall.instant()
    assert np.all(instant.depth_limit[1][top] >= RATE * 1.0 * 0.9)
    # what it carries under the roof: the snow of its hour in the open
    depth = np.minimum(RATE * instant.exposure_time[1], instant.depth_limit[1])
    np.testing.assert_allclose(depth[top], RATE * 1.0, rtol=0.1)


# --- the ash tree's limbs and twigs --------------------------------------------------------------
def _branch_diameters(path: Path, positions: np.ndarray) -> np.ndarray:
    """(n,) the diameter of the branch under each point: EZ-Tree writes each branch as rings
    of vertices joined by consecutive indices; a ring's diameter is twice its mean radius."""
    raw = trimesh.load(path, process=False)
    v, f = np.asarray(raw.vertices), np.asarray(raw.faces)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = e[np.abs(e[:, 0] - e[:, 1]) == 1]
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(v), len(v)))
    k, ring = connected_components(graph, directed=False)
    count = np.bincount(ring, minlength=k)
    centre = np.stack([np.bincount(ring, v[:, i], minlength=k) for i in range(3)], 1) / count[:, None]
    radius = np.bincount(ring, np.linalg.norm(v - centre[ring], axis=1), minlength=k) / count
    return 2.0 * radius[ring][cKDTree(v).query(positions)[1]]


@pytest.mark.skipif(not ASH.is_file(), reason=f"no shared scene {ASH}")
def test_the_ash_trees_limbs_keep_their_snow_and_its_twigs_stay_thin(r):
    scene = load(ASH)
    mesh = scene.meshes[0]
    # the support alone, at the file's vertices, under snow deeper than the twigs are wide
    # (about one of the file's units: the tree is 96 units tall)
    params = SnowParams(slide="paper", surface="given", thickness=TWIG_SNOW_SHARE * scene.radius)
    t = derive.thickness(scene, params)
    vs = r.engine.vertex_snow(scene, params)[0]
    paper = r.engine.vertex_snow(scene, params.replace(support="paper"))[0]
    mesh = r.engine.snow_surface(scene, params).meshes[0]  # (what the snow is per vertex of)
    # limbs as wide as the snow is deep, where the sky sees them (a vertex under another
    # branch has no surface in the map to measure)
    sky = r.engine.sky_map(scene, params).data()
    coords = sky_coordinates(sky, mesh.positions.astype(np.float64))
    size = sky.depth.shape[0]
    texel = np.clip((coords[:, :2] * size).astype(int), 0, size - 1)
    off = np.abs(sky.depth[texel[:, 1], texel[:, 0]] - coords[:, 2]) * sky.depth_range
    seen = off <= 3.0 * max(sky.extent) / size
    diameter = _branch_diameters(ASH, mesh.positions)
    limbs = seen & (vs.snow > 0.5) & (diameter >= t)
    assert limbs.sum() > 50
    kept = np.minimum(vs.limit[limbs], t * vs.snow[limbs]) / (t * vs.snow[limbs])
    assert np.median(kept) >= 0.95 and np.mean(kept >= 0.6) >= 0.8
    # twigs (the figures of docs/truth.md): about as deep as they are wide, the paper's far deeper
    tm = trimesh.Trimesh(mesh.positions, mesh.faces, process=False)
    width = trimesh.proximity.thickness(tm, mesh.positions.astype(np.float64), normals=mesh.normals, method="ray")
    snowy = (vs.snow > 0.5) & np.isfinite(width) & (width > 0)
    ratio = _depth(vs, t)[snowy] / width[snowy]
    assert np.median(ratio) <= 1.1 and np.mean(ratio > 1.0) <= 0.4
    assert np.median(_depth(paper, t)[snowy] / width[snowy]) > 3.0
