"""Meshes wound inconsistently (scans, CAD exports) load wound one way and get the same snow."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from snowcover import Camera, SnowParams
from snowcover.errors import SnowcoverWarning
from snowcover.formats import load
from snowcover.geometry.orient import orient
from helpers import SHARED_SCENES

SIZE = (160, 120)


def _terrain(cells=24, size=6.0):
    """An open heightfield patch: rolling hills, every face wound up (+y)."""
    x = np.linspace(-size / 2, size / 2, cells + 1)
    gx, gz = np.meshgrid(x, x, indexing="ij")
    gy = 0.4 * np.sin(gx * 1.3) * np.cos(gz * 0.9)
    v = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    i = np.arange(cells)[:, None] * (cells + 1) + np.arange(cells)[None, :]
    a, b, c, d = i, i + cells + 1, i + cells + 2, i + 1
    faces = np.concatenate([np.stack([a, d, b], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)])
    return trimesh.Trimesh(v, faces, process=False)


def _box_on_ground():
    box = trimesh.creation.box(extents=(1.0, 0.6, 1.4))
    box = box.subdivide().subdivide()
    box.apply_translation([0.0, 0.3, 0.0])
    ground = trimesh.Trimesh([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]], [[0, 2, 1], [0, 3, 2]])
    return box, ground


def _flip_a_third(mesh: trimesh.Trimesh, seed=1) -> trimesh.Trimesh:
    f = mesh.faces.copy()
    turn = np.random.default_rng(seed).permutation(len(f))[: len(f) // 3]
    f[turn] = f[turn][:, ::-1]
    return trimesh.Trimesh(mesh.vertices, f, process=False)


def _write(path, *meshes):
    """A PLY of the meshes, without normals (so the faces alone decide them)."""
    trimesh.util.concatenate(list(meshes)).export(path, include_attributes=False, vertex_normal=False)
    return path


def _frame(renderer, scene, **orbit):
    renderer.resize(SIZE)
    cam = Camera.orbit(scene, aspect=SIZE[0] / SIZE[1], **orbit)
    return renderer.render(scene, cam, SnowParams(displacement="off"))


@pytest.mark.parametrize("name", ["box", "terrain"])
def test_a_third_of_the_faces_flipped_gets_the_same_snow(renderer, tmp_path, name):
    if name == "box":
        parts = _box_on_ground()
        clean = _write(tmp_path / "clean.ply", *parts)
        flipped = _write(tmp_path / "flipped.ply", _flip_a_third(parts[0]), parts[1])
        turned_expected = len(parts[0].faces) // 3
    else:
        t = _terrain()
        clean = _write(tmp_path / "clean.ply", t)
        flipped = _write(tmp_path / "flipped.ply", _flip_a_third(t))
        turned_expected = len(t.faces) // 3
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = load(clean)  # a clean mesh: no warning
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        b = load(flipped)
    said = [str(w.message) for w in caught if issubclass(w.category, SnowcoverWarning)]
    assert len(said) == 1 and f"turned {turned_expected} of" in said[0] and "flipped.ply" in said[0]
    np.testing.assert_array_equal(a.meshes[0].normals, b.meshes[0].normals)
    assert a.meshes[0].closed == b.meshes[0].closed
    fa, fb = _frame(renderer, a, elevation=35), _frame(renderer, b, elevation=35)
    assert np.array_equal(fa.mask, fb.mask)
    up = fa.mask & (fa.normal[..., 1] > 0.5)
    assert up.sum() > 2000 and fa.snow[up].mean() > 0.5  # the check is about real snow
    diff = np.abs(fa.snow - fb.snow)
    assert diff.max() < 0.02 and diff.mean() < 1e-3


def test_the_flipped_mesh_without_the_fix_would_lose_its_snow(renderer, tmp_path):
    """What the fix is for: the same flipped faces taken as they are leave the box's top dark."""
    from snowcover import Mesh, Scene

    box, ground = _box_on_ground()
    bad = _flip_a_third(box)
    raw = Scene([Mesh(bad.vertices, bad.faces), Mesh(ground.vertices, ground.faces)])
    with pytest.warns(SnowcoverWarning, match="turned"):
        fixed = load(_write(tmp_path / "f.ply", bad, ground))
    fr, ff = _frame(renderer, raw, elevation=60), _frame(renderer, fixed, elevation=60)
    top = ff.mask & (np.abs(ff.position[..., 1] - 0.6) < 1e-3)
    assert top.sum() > 150
    assert ff.snow[top].mean() > 0.8 and fr.snow[top].mean() < ff.snow[top].mean() - 0.15


def test_a_clean_mesh_is_untouched_bit_for_bit():
    t = _terrain()
    o = orient(t.vertices, t.faces)
    assert o.turned == 0 and not o.two_sided and np.array_equal(o.faces, t.faces)
    box = trimesh.creation.box()
    assert orient(box.vertices, box.faces).turned == 0


def test_closed_pieces_wind_outward_open_pieces_follow_their_normals_or_majority():
    box = trimesh.creation.box()
    inward = orient(box.vertices, box.faces[:, ::-1])  # consistent, but inside out
    assert inward.turned == 12 and np.array_equal(inward.faces, box.faces)
    # two pieces in one mesh, one of them flipped as a whole and a third of the other
    sphere = trimesh.creation.icosphere(2)
    sphere.apply_translation([3, 0, 0])
    both = trimesh.util.concatenate([box, sphere])
    f = both.faces.copy()
    f[:12] = f[:12, ::-1]
    f[12::3] = f[12::3, ::-1]
    o = orient(both.vertices, f)
    np.testing.assert_array_equal(o.faces, both.faces)
    # an open patch wound all down: with upward normals given, it turns to them; without,
    # the majority (all of it) stays
    t = _terrain(cells=6)
    down = t.faces[:, ::-1]
    ups = np.tile([0.0, 1.0, 0.0], (len(t.vertices), 1))
    assert orient(t.vertices, down, ups).turned == len(down)
    assert orient(t.vertices, down).turned == 0


def test_a_mobius_band_is_shaded_from_both_sides(tmp_path):
    n = 24
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rows = []
    for w in (-0.3, 0.3):
        rows.append(np.column_stack([(1 + w * np.cos(t / 2)) * np.cos(t), w * np.sin(t / 2) + 1.0,
                                     (1 + w * np.cos(t / 2)) * np.sin(t)]))
    v = np.concatenate(rows)
    faces = []
    for i in range(n):
        j = (i + 1) % n
        a, b = i, n + i
        c, d = (j, n + j) if j else (n + j, j)  # the half twist joins the strip's ends swapped
        faces += [[a, c, b], [b, c, d]]
    path = tmp_path / "mobius.ply"
    trimesh.Trimesh(v, faces, process=False).export(path, include_attributes=False, vertex_normal=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load(path)
    assert scene.meshes[0].double_sided
    assert any("both sides" in str(w.message) for w in caught)


def test_big_meshes_orient_in_bulk():
    """No loop over faces: a 330k-face sphere with a third flipped comes back exactly."""
    s = trimesh.creation.icosphere(7)
    o = orient(s.vertices, _flip_a_third(s).faces)
    np.testing.assert_array_equal(o.faces, s.faces)


# --- open pieces wound as the sky sees them (visibility.py) -------------------------------------
SCENES = SHARED_SCENES
#: Scans for the visibility tests: (file, the least share of area that must face as it did).
SCANS = {"bunny_stanford_16k.ply": 0.99, "teapot_newell.obj": 0.99, "armadillo_29k.obj": 0.99}
DAMAGE = ("cut open, 60 % flipped", "split, patches flipped", "split, each piece's majority flipped",
          "split, one piece mostly inside out")


def _scan(name):
    if not (SCENES / name).is_file():
        pytest.skip(f"{name} is not in ../shared/scenes")
    m = trimesh.load(SCENES / name, force="mesh")
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def _pieces(v, f):
    """(m,) int: each face's connected piece (faces joined by edges, vertices welded)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    t = trimesh.Trimesh(v, f, process=False)
    t.merge_vertices()
    a, b = t.face_adjacency.T
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(f), len(f)))
    return connected_components(graph, directed=False)[1]


def _damaged(name, kind, seed=3):
    """A scan as a scanner or a careless export leaves it -> (vertices, clean faces, damaged):
    cut open (12 holes), or also split into pieces (bands cut along three planes) with
    faces flipped: random ones, patches (160 of them, 96 flipped), 70 % of each piece's, or
    90 % of its largest piece's. The clean faces face out as in the file."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    v, f = _scan(name)
    centre = v[f].mean(axis=1)
    diagonal = np.linalg.norm(v.max(axis=0) - v.min(axis=0))
    holes = centre[rng.choice(len(f), 12, replace=False)]
    keep = cKDTree(holes).query(centre)[0] > 0.04 * diagonal
    if kind != DAMAGE[0]:
        keep &= (np.abs(centre - v.mean(axis=0)) > 0.006 * diagonal).all(axis=1)
    f = f[keep]
    centre = centre[keep]
    if kind == DAMAGE[0]:
        flip = rng.random(len(f)) < 0.6
    elif kind == DAMAGE[1]:
        patch = cKDTree(centre[rng.choice(len(f), 160, replace=False)]).query(centre)[1]
        flip = np.isin(patch, rng.choice(160, 96, replace=False))
    else:
        piece = _pieces(v, f)
        flip = rng.random(len(f)) < 0.7
        if kind == DAMAGE[3]:
            flip = (rng.random(len(f)) < 0.9) & (piece == np.bincount(piece).argmax())
    bad = f.copy()
    bad[flip] = bad[flip][:, ::-1]
    return v, f, bad


def _facing_as(v, clean, faces):
    """The share of area whose faces face as in ``clean`` (same rows)."""
    def normals(f):
        return np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])

    a, b = normals(clean), normals(faces)
    area = np.linalg.norm(a, axis=1)
    return float(area[np.einsum("ij,ij->i", a, b) > 0].sum() / area.sum())


@pytest.mark.parametrize("kind", DAMAGE)
@pytest.mark.parametrize("name", sorted(SCANS))
def test_scans_cut_split_and_flipped_face_out_again(name, kind):
    """Each comes back facing out as the undamaged scan does (which trimesh's fix_normals
    leaves as it is: the outward it says); the vote alone (open_pieces="vote") chose the
    inside for much of it."""
    v, clean, bad = _damaged(name, kind)
    o = orient(v, bad)
    assert o.by_view > 0
    assert _facing_as(v, clean, o.faces) >= SCANS[name]
    assert _facing_as(v, clean, orient(v, bad, open_pieces="vote").faces) < 0.95  # what it was
    t = trimesh.Trimesh(v, clean, process=False)
    trimesh.repair.fix_normals(t)
    np.testing.assert_array_equal(t.faces, clean)


def test_a_scan_mostly_inside_out_gets_its_snow_back(renderer, tmp_path):
    """A scan 70 % inside out in every piece, loaded: the snow of its undamaged twin."""
    v, clean, bad = _damaged("bunny_stanford_16k.ply", DAMAGE[2])
    a = load(_write(tmp_path / "clean.ply", trimesh.Trimesh(v, clean, process=False)))
    with pytest.warns(SnowcoverWarning, match="turned"):
        b = load(_write(tmp_path / "scan.ply", trimesh.Trimesh(v, bad, process=False)))
    fa, fb = _frame(renderer, a, elevation=35), _frame(renderer, b, elevation=35)
    up = fa.mask & (fa.normal[..., 1] > 0.5)
    assert up.sum() > 1500 and fa.snow[up].mean() > 0.5
    assert fb.snow[up].mean() > 0.97 * fa.snow[up].mean()
    assert np.mean(np.abs(fa.snow - fb.snow)) < 0.01


def _sheet(cells=16, size=4.0, bump=0.02):
    """An open, slightly bumpy square sheet at y = 0 wound up (+y): a ground or a floor."""
    t = _terrain(cells, size)
    t.vertices[:, 1] = bump * np.sin(t.vertices[:, 0] * 7.0) * np.cos(t.vertices[:, 2] * 5.0)
    return t


def _flip(faces, share, seed=4):
    f = faces.copy()
    turn = np.random.default_rng(seed).random(len(f)) < share
    f[turn] = f[turn][:, ::-1]
    return f


def test_grounds_come_up_and_a_room_stays_a_room():
    """What the sky sees decides the open pieces of a mesh whose faces disagree: a terrain
    80 % flipped, and a ground under a box that covers most of it, come up (rays from the
    whole sphere see a covered ground from below); an open room wound facing in (its floor
    up), a tenth of it flipped, stays so, though from around one sees the backs of its
    walls; a flat ground 80 % flipped, half under a roof, comes up."""
    t = _terrain()
    o = orient(t.vertices, _flip(t.faces, 0.8))
    np.testing.assert_array_equal(o.faces, t.faces)
    assert orient(t.vertices, _flip(t.faces, 0.8), open_pieces="vote").turned < len(t.faces) // 2

    ground = _sheet()
    block = trimesh.creation.box(extents=(3.5, 1.0, 3.5))
    block.apply_translation([0.0, 0.6, 0.0])
    both = trimesh.util.concatenate([ground, block])
    f = both.faces.copy()
    f[: len(ground.faces)] = _flip(ground.faces, 0.8)
    np.testing.assert_array_equal(orient(both.vertices, f).faces, both.faces)
    assert not np.array_equal(orient(both.vertices, f, up=None).faces, both.faces)

    room = trimesh.creation.box(extents=(4.0, 3.0, 4.0)).subdivide().subdivide()
    room = trimesh.Trimesh(room.vertices, room.faces[room.triangles_center[:, 1] < 1.49][:, ::-1])
    inward = _flip(room.faces, 0.1)
    np.testing.assert_array_equal(orient(room.vertices, inward).faces, room.faces)

    flat = _terrain(cells=12)
    flat.vertices[:, 1] = 0.0
    roof = trimesh.creation.box(extents=(3.0, 0.2, 6.0))
    roof.apply_translation([1.5, 2.5, 0.0])  # over half of it
    both = trimesh.util.concatenate([flat, roof])
    f = both.faces.copy()
    f[: len(flat.faces)] = _flip(flat.faces, 0.8)
    np.testing.assert_array_equal(orient(both.vertices, f).faces, both.faces)


def test_a_mesh_wound_one_way_throughout_casts_no_rays(monkeypatch):
    """Consistent winding is the maker's word: an open scan wound inside out throughout is
    kept as it is (as trimesh's fix_normals keeps it), and no ray is cast."""
    from snowcover.geometry import visibility

    def no_rays(*args, **kwargs):
        raise AssertionError("rays cast at a consistently wound mesh")

    monkeypatch.setattr(visibility, "seen_from_outside", no_rays)
    v, clean, _ = _damaged("teapot_newell.obj", DAMAGE[1])
    o = orient(v, clean[:, ::-1])
    assert o.turned == 0 and o.by_view == 0
    assert orient(v, clean).turned == 0


def test_without_embree_open_pieces_keep_the_vote(monkeypatch):
    from snowcover.geometry import visibility

    v, clean, bad = _damaged("teapot_newell.obj", DAMAGE[2])
    vote = orient(v, bad, open_pieces="vote")
    assert not np.array_equal(orient(v, bad).faces, vote.faces)
    monkeypatch.setattr(visibility, "available", lambda: False)
    fallback = orient(v, bad)
    np.testing.assert_array_equal(fallback.faces, vote.faces)
    assert fallback.by_view == 0


def test_the_normals_given_follow_a_piece_turned_against_them():
    """A terrain 80 % flipped whose file normals were made from the flipped faces (pointing
    down where most faces do): the sky turns the faces up, and the normals with them; normals
    that already disagreed with their faces are the file's own and stay."""
    t = _terrain()
    bad = _flip(t.faces, 0.8)
    made = trimesh.Trimesh(t.vertices, bad, process=False).vertex_normals.copy()
    assert (made[:, 1] < 0).mean() > 0.5
    o = orient(t.vertices, bad, made)
    np.testing.assert_array_equal(o.faces, t.faces)
    assert (o.normals[:, 1] > 0).mean() > 0.95
    given = t.vertex_normals.copy()
    clean = orient(t.vertices, t.faces, given)  # nothing turned: the file's normals, the same array
    assert clean.turned == 0 and clean.normals is given


def test_the_sky_rays_come_from_above_weighted_by_their_cosine_and_repeat():
    """Rays from the hemisphere round up, as many from each part as its cosine to up says
    (mean cosine 2/3; uniform would give 1/2), the same ones every load."""
    from snowcover.geometry import visibility

    d = visibility.directions(np.random.default_rng(0), 20000)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert d[:, 1].min() >= 0.0 and abs(d[:, 1].mean() - 2.0 / 3.0) < 0.01
    tilted = visibility.directions(np.random.default_rng(0), 20000, up=(1.0, 0.0, 0.0))
    assert tilted[:, 0].min() >= 0.0 and abs(tilted[:, 0].mean() - 2.0 / 3.0) < 0.01
    sphere = visibility.directions(np.random.default_rng(0), 20000, up=None)
    assert abs(sphere.mean(axis=0)).max() < 0.02
    t = _terrain()
    bad = _flip(t.faces, 0.8)
    np.testing.assert_array_equal(orient(t.vertices, bad).faces, orient(t.vertices, bad).faces)
